"""Eigen-solve side by side: `autorig spectrum --backend cpu` against SciPy's `eigsh` in
shift-invert mode, default (SuperLU inside eigsh) and with a CHOLMOD factor passed as OPinv.

Usage: spectrum.py AUTORIG_BINARY K[,K...] MESH [MESH ...]

Same matrices on both sides (`autorig operators` exports the main body's L and M; not timed),
same number of non-zero eigenpairs (eigsh is asked for k + 1 to include the zero mode), same
shift (σ = −1e-6 / area) and the same tolerance (1e-10). SciPy's times include its factorisation;
autorig's are its `factor` + `iterate` seconds (L and M assembly excluded on both sides).
Each figure is one run; the eigenvalues of all three are compared so the work is the same.
"""
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh

TOL = 1e-10


def load_ops(binary, mesh):
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([binary, "--quiet", "operators", mesh, "-o", d], check=True)
        L = sp.csr_matrix((np.load(f"{d}/L_data.npy"), np.load(f"{d}/L_indices.npy"),
                           np.load(f"{d}/L_indptr.npy")))
        m = np.load(f"{d}/M.npy")
    return L.tocsc(), m


def main():
    binary, ks, meshes = sys.argv[1], [int(k) for k in sys.argv[2].split(",")], sys.argv[3:]
    try:
        from sksparse.cholmod import cholesky
        cholmod = f"scikit-sparse {version('scikit-sparse')}"
    except ImportError:
        cholesky, cholmod = None, "unavailable"
    print(f"# {platform.node()}, {os.cpu_count()} cores, scipy {version('scipy')}, "
          f"CHOLMOD: {cholmod}, {time.strftime('%Y-%m-%d')}")
    print(f"{'mesh':<22} {'V':>8} {'k':>3} {'scipy default s':>16} {'scipy+CHOLMOD s':>16} "
          f"{'autorig s':>10} {'vs default':>11} {'vs CHOLMOD':>11} {'max rel diff':>13}")
    for mesh in meshes:
        L, m = load_ops(binary, mesh)
        M = sp.diags(m).tocsc()
        sigma = -1e-6 / m.sum()
        for k in ks:
            t = time.perf_counter()
            v_default = np.sort(eigsh(L, k=k + 1, M=M, sigma=sigma, which="LM", tol=TOL,
                                      return_eigenvectors=False))[1:]
            t_default = time.perf_counter() - t
            t_chol, v_chol = float("nan"), None
            if cholesky is not None:
                t = time.perf_counter()
                factor = cholesky((L - sigma * M).tocsc())
                opinv = LinearOperator(L.shape, matvec=factor, dtype=np.float64)
                v_chol = np.sort(eigsh(L, k=k + 1, M=M, sigma=sigma, which="LM", tol=TOL,
                                       OPinv=opinv, return_eigenvectors=False))[1:]
                t_chol = time.perf_counter() - t
            out = subprocess.run([binary, "--backend", "cpu", "--quiet", "spectrum", mesh,
                                  "-k", str(k), "--json"], check=True, capture_output=True,
                                 text=True).stdout
            r = json.loads(out)
            t_ours = r["timings_s"]["factor"] + r["timings_s"]["iterate"]
            ours = np.array(r["eigenvalues"])
            diff = np.max(np.abs(ours - v_default) / v_default)
            if v_chol is not None:
                diff = max(diff, np.max(np.abs(ours - v_chol) / v_chol))
            print(f"{os.path.basename(mesh):<22} {L.shape[0]:>8} {k:>3} {t_default:>16.2f} "
                  f"{t_chol:>16.2f} {t_ours:>10.2f} {t_default / t_ours:>10.1f}x "
                  f"{t_chol / t_ours:>10.1f}x {diff:>13.1e}", flush=True)


if __name__ == "__main__":
    main()
