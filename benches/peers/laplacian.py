"""Cotangent Laplacian + lumped mass assembly: autorig (CPU path) vs libigl, side by side.

Usage: laplacian.py AUTORIG_BINARY MESH.ply [MESH.ply ...]

Both sides assemble from the same binary PLY (written by `autorig refine`); file reading is not
timed. libigl: igl.cotmatrix + igl.massmatrix(BARYCENTRIC), the same lumping autorig uses. autorig:
the in-process `laplacian_mass_s` that `autorig info --json` reports. Each figure is the best of
REPEATS runs.
"""
import json
import os
import platform
import subprocess
import sys
import time
from importlib.metadata import version

import igl
import numpy as np

REPEATS = int(os.environ.get("REPEATS", "3"))


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().split("\n")
    assert "format binary_little_endian 1.0" in header, "binary little-endian PLY expected"
    nv = int(next(l for l in header if l.startswith("element vertex")).split()[2])
    nf = int(next(l for l in header if l.startswith("element face")).split()[2])
    v = np.frombuffer(data, dtype="<f4", count=3 * nv, offset=end).reshape(nv, 3)
    rec = np.dtype([("n", "u1"), ("i", "<u4", (3,))])
    f = np.frombuffer(data, dtype=rec, count=nf, offset=end + 12 * nv)
    assert (f["n"] == 3).all()
    return v.astype(np.float64), f["i"].astype(np.int64)


def best(fn):
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    binary, meshes = sys.argv[1], sys.argv[2:]
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, libigl {version('libigl')}, numpy {np.__version__}, "
          f"{time.strftime('%Y-%m-%d')}")
    print(f"{'mesh':<24} {'vertices':>9} {'libigl L+M s':>13} {'autorig L+M s':>14} {'speedup':>8}")
    for path in meshes:
        v, f = read_ply(path)
        t_igl = best(lambda: (igl.cotmatrix(v, f), igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_BARYCENTRIC)))
        ours = []
        for _ in range(REPEATS):
            out = subprocess.run([binary, "--backend", "cpu", "--quiet", "info", "--json", path],
                                 check=True, capture_output=True, text=True).stdout
            ours.append(json.loads(out)["operators"]["laplacian_mass_s"])
        t_ours = min(ours)
        print(f"{os.path.basename(path):<24} {len(v):>9} {t_igl:>13.3f} {t_ours:>14.3f} {t_igl / t_ours:>7.1f}x")


if __name__ == "__main__":
    main()
