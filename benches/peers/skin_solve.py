"""The bone-heat solve side by side: autorig's CPU skinning solve against SciPy on the same
linear system, (L + D) W = B with one column per joint.

Usage: skin_solve.py AUTORIG_BINARY MESH [MESH ...]

autorig rigs each mesh (`--backend cpu rig MESH -o X.glb --force --skin-system DIR --proxy 0`:
every vertex, no simplified copy), which writes the system it solved; its time is the report's factor + solve seconds (the heat and visibility
step, which the Python pipeline would also need, is not counted on either side). SciPy: CHOLMOD
(scikit-sparse) factorisation + one solve with all columns, and SciPy's default sparse LU
(`scipy.sparse.linalg.factorized`, SuperLU) + one solve per column. The solutions are compared.
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import factorized


def main():
    binary, meshes = sys.argv[1], sys.argv[2:]
    try:
        from sksparse.cholmod import cholesky
    except ImportError:
        cholesky = None
    print("| mesh | V | joints | autorig factor + solves | SciPy + CHOLMOD | SciPy factorized (SuperLU) | vs CHOLMOD | vs factorized | max abs diff |")
    print("|---|---|---|---|---|---|---|---|---|")
    for mesh in meshes:
        with tempfile.TemporaryDirectory() as d:
            rep = os.path.join(d, "report.json")
            subprocess.run([binary, "--backend", "cpu", "--quiet", "rig", mesh, "-o",
                            os.path.join(d, "rig.glb"), "--force", "--report", rep,
                            "--skin-system", d, "--proxy", "0"], check=True)
            r = json.load(open(rep))["skin"]
            ours = r["timings_s"]["factor"] + r["timings_s"]["solve"]
            A = sp.csr_matrix((np.load(f"{d}/A_data.npy"), np.load(f"{d}/A_indices.npy"),
                               np.load(f"{d}/A_indptr.npy"))).tocsc()
            B = np.ascontiguousarray(np.load(f"{d}/B.npy").T)
        n, k = B.shape
        t = time.perf_counter()
        if cholesky is not None:
            X = cholesky(A)(B)
            t_chol = time.perf_counter() - t
        else:
            X, t_chol = None, float("nan")
        t = time.perf_counter()
        solve = factorized(A)
        Y = np.column_stack([solve(B[:, j]) for j in range(k)])
        t_lu = time.perf_counter() - t
        diff = float(np.abs(X - Y).max()) if X is not None else float("nan")
        print(f"| {os.path.basename(mesh)} | {n} | {k} | {ours:.2f} s | {t_chol:.2f} s | {t_lu:.2f} s | "
              f"{t_chol / ours:.1f}× | {t_lu / ours:.1f}× | {diff:.1e} |")


if __name__ == "__main__":
    main()
