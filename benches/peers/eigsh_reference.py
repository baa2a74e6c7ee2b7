"""Reference eigenvalues from an independent tool (SciPy's ARPACK `eigsh`), committed as test data.

Usage: eigsh_reference.py AUTORIG_BINARY OUT_DIR MESH [MESH ...]

For each mesh, `autorig operators` writes the main body's cotangent Laplacian L and lumped mass M;
SciPy then solves L φ = λ M φ in shift-invert mode (sigma slightly below 0, so L − σM is positive
definite), keeps the first 20 non-zero eigenvalues and writes them with the versions used.
`tests/spectral.rs` checks autorig's CPU eigensolver against these numbers (≤ 1e-5 relative).
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

K = 20


def main():
    binary, out_dir, meshes = sys.argv[1], sys.argv[2], sys.argv[3:]
    os.makedirs(out_dir, exist_ok=True)
    for mesh in meshes:
        with tempfile.TemporaryDirectory() as d:
            subprocess.run([binary, "--quiet", "operators", mesh, "-o", d], check=True)
            L = sp.csr_matrix((np.load(f"{d}/L_data.npy"), np.load(f"{d}/L_indices.npy"),
                               np.load(f"{d}/L_indptr.npy")))
            m = np.load(f"{d}/M.npy")
        M = sp.diags(m)
        sigma = -1e-6 / m.sum()
        vals, _ = eigsh(L.tocsc(), k=K + 1, M=M.tocsc(), sigma=sigma, which="LM", tol=1e-12)
        vals = np.sort(vals)
        assert abs(vals[0]) < 1e-8 * vals[1], "one zero mode (connected main body)"
        name = os.path.splitext(os.path.basename(mesh))[0]
        out = {
            "mesh": os.path.basename(mesh),
            "what": "first 20 non-zero eigenvalues of L phi = lambda M phi on the main body "
                    "(autorig's cotangent L and barycentric M, exported by `autorig operators`)",
            "tool": f"scipy {scipy.__version__} eigsh (ARPACK, shift-invert sigma={sigma:.3e}, tol=1e-12), "
                    f"numpy {np.__version__}",
            "script": "benches/peers/eigsh_reference.py",
            "vertices": int(L.shape[0]),
            "eigenvalues": [float(v) for v in vals[1:]],
        }
        path = os.path.join(out_dir, f"{name}.json")
        with open(path, "w") as f:
            json.dump(out, f, indent=1)
            f.write("\n")
        print(f"{path}: {L.shape[0]} vertices, lambda_1 = {vals[1]:.6e}, lambda_20 = {vals[-1]:.6e}")


if __name__ == "__main__":
    main()
