"""The whole pipeline side by side: `autorig rig` against the equivalent Python pipeline a
researcher would write, and Blender's Automatic Weights, on the same mesh and skeleton.

Usage: pipeline.py AUTORIG_BINARY MESH.ply [MESH.ply ...]

For each mesh (binary PLY as `autorig refine` writes it), in one run:

1. autorig: `--backend cpu rig MESH -o X.glb --report R.json --force`; its stage times are the
   report's `timings_s` (load, clean, proxy, operators, eigs, skeleton, skin, export, total) and
   `skin.timings_s`. By default a mesh of more than 50 000 vertices is rigged on a simplified
   copy of about 25 000 (`--proxy`); the same command with `--proxy 0` (every vertex, as the
   Python pipeline does) is timed too and printed below the table. A run with `-o SKEL.json`
   (untimed) writes the default rig's skeleton, which the Python pipeline and Blender then skin,
   so all of them skin the same bones.
2. Python, in this process, each stage timed with time.perf_counter: the PLY read with numpy
   (no weld: the PLY is already clean); igl.cotmatrix + igl.massmatrix(BARYCENTRIC), L = -cot;
   SciPy eigsh(L, k = 9, M, sigma = -1e-6 / area, which = 'LM', tol = 1e-10) in its default
   shift-invert (SuperLU), the zero mode dropped; GPS = phi_i / sqrt(lambda_i) (8 dims);
   scikit-learn KMeans(6, n_init = 1) on the GPS rows weighted by vertex mass, then KMeans(3)
   inside each of the 4 largest-extent clusters other than the torso (the largest by area) --
   the hierarchical segmentation, whose cost (not its quality) is what is measured; bone heat on
   autorig's skeleton: the same bone segments autorig and skin_blender.py use (joint -> each
   child; a leaf continues its parent's direction to where igl.ray_mesh_intersect leaves the
   mesh, half the parent bone if it does not), each vertex's nearest segment by point-segment
   distance d (vectorised numpy, in chunks), H_ii = 2 m_i / d^2, one CHOLMOD factorisation of
   L + H (scikit-sparse) and one solve with a column per joint for (L + H) W = H P; then the 4
   largest weights per vertex kept and renormalised (numpy argpartition).
   The Python pipeline casts NO visibility rays (autorig's heat step ray-casts every vertex's
   path to its bone through a BVH) and writes NO glTF, so the comparison favours Python. Module
   imports are not timed.
3. Blender (3.4, `blender -b`, or AUTORIG_BLENDER): skin_blender.py as it is, on a rig JSON of
   the mesh and autorig's joints; the time is its `parent_set(type='ARMATURE_AUTO')` call.
   BLENDER_TIMEOUT seconds (default 1800) before it is reported as "timeout"; Blender's
   "Bone Heat Weighting: failed" message, when printed, is reported.

Each figure is one run. The ratios are Python (or Blender) seconds over autorig's.
"""
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh
from sklearn.cluster import KMeans

from laplacian import read_ply  # this folder's binary PLY reader

here = os.path.dirname(os.path.abspath(__file__))
K = 8            # GPS dimensions (non-zero eigenpairs), as autorig
TOL = 1e-10
HEAT = 2.0       # c of H = c m / d^2, as autorig
INFLUENCES = 4
CHUNK = 32768    # vertices per distance chunk (CHUNK x segments x 3 doubles per temporary)
BLENDER_TIMEOUT = float(os.environ.get("BLENDER_TIMEOUT", "1800"))


def ours(binary, mesh, d):
    rep = os.path.join(d, "report.json")
    full = os.path.join(d, "report-full.json")
    skel = os.path.join(d, "skeleton.json")
    subprocess.run([binary, "--backend", "cpu", "-q", "rig", mesh, "-o", os.path.join(d, "rig.glb"),
                    "--report", rep, "--force"], check=True)
    subprocess.run([binary, "--backend", "cpu", "-q", "rig", mesh, "-o", os.path.join(d, "full.glb"),
                    "--report", full, "--force", "--proxy", "0"], check=True)
    subprocess.run([binary, "--backend", "cpu", "-q", "rig", mesh, "-o", skel, "--force"], check=True)
    return json.load(open(rep)), json.load(open(full)), skel


def bone_segments(joints, V, F):
    """autorig's (and skin_blender.py's) bone ends: a segment from each joint to each child not
    on it; a leaf continues its parent's direction to where the ray leaves the mesh."""
    pos = np.array([j["position"] for j in joints], dtype=np.float64)
    diag = np.linalg.norm(V.max(0) - V.min(0))
    a, b, owner = [], [], []
    for i, j in enumerate(joints):
        kids = [c for c, k in enumerate(joints) if k["parent"] == i and np.linalg.norm(pos[c] - pos[i]) > 0]
        for c in kids:
            a.append(pos[i]); b.append(pos[c]); owner.append(i)
        if not kids:
            p, tail = j["parent"], pos[i]
            if p >= 0 and np.linalg.norm(pos[i] - pos[p]) > 0:
                up = (pos[i] - pos[p]) / np.linalg.norm(pos[i] - pos[p])
                hit = igl.ray_mesh_intersect(pos[i] + 1e-6 * diag * up, up, V, F, True)
                length = hit[0][1] + 1e-6 * diag if hit else 0.5 * np.linalg.norm(pos[i] - pos[p])
                tail = pos[i] + length * up
            a.append(pos[i]); b.append(tail); owner.append(i)
    return np.array(a), np.array(b), np.array(owner), diag


def python_pipeline(path, joints):
    t, s = {}, {}
    t0 = time.perf_counter()

    c = time.perf_counter()
    V, F = read_ply(path)
    t["load"] = time.perf_counter() - c

    c = time.perf_counter()
    L = (-igl.cotmatrix(V, F)).tocsc()
    m = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_BARYCENTRIC).diagonal()
    M = sp.diags(m).tocsc()
    t["operators"] = time.perf_counter() - c

    c = time.perf_counter()
    lam, phi = eigsh(L, k=K + 1, M=M, sigma=-1e-6 / m.sum(), which="LM", tol=TOL)
    order = np.argsort(lam)[1:]
    lam, phi = lam[order], phi[:, order]
    t["eigs"] = time.perf_counter() - c

    c = time.perf_counter()
    gps = phi / np.sqrt(lam)
    top = KMeans(n_clusters=6, n_init=1, random_state=0).fit(gps, sample_weight=m).labels_
    area = np.bincount(top, weights=m, minlength=6)
    torso = int(np.argmax(area))
    extent = [np.linalg.norm(np.ptp(V[top == k], axis=0)) if k != torso else -1 for k in range(6)]
    for k in np.argsort(extent)[::-1][:4]:
        rows = np.flatnonzero(top == k)
        if len(rows) >= 3:
            KMeans(n_clusters=3, n_init=1, random_state=0).fit(gps[rows], sample_weight=m[rows])
    t["segmentation"] = time.perf_counter() - c

    # Bone heat on autorig's skeleton.
    c = time.perf_counter()
    A, B, owner, diag = bone_segments(joints, V, F)
    D = B - A
    dd = np.maximum((D * D).sum(1), 1e-300)
    n, nj = len(V), len(joints)
    d2 = np.empty(n)
    nearest = np.empty(n, dtype=np.int64)
    for lo in range(0, n, CHUNK):
        PA = V[lo:lo + CHUNK, None, :] - A[None]                       # (chunk, segments, 3)
        u = np.clip(np.einsum("vsk,sk->vs", PA, D) / dd, 0.0, 1.0)
        PA -= u[..., None] * D
        e = np.einsum("vsk,vsk->vs", PA, PA)
        k = np.argmin(e, axis=1)
        nearest[lo:lo + CHUNK] = k
        d2[lo:lo + CHUNK] = e[np.arange(len(k)), k]
    h = HEAT * m / np.maximum(d2, 1e-12 * diag * diag)
    rhs = np.zeros((n, nj), order="F")
    rhs[np.arange(n), owner[nearest]] = h
    system = (L + sp.diags(h)).tocsc()
    s["heat"] = time.perf_counter() - c

    from sksparse.cholmod import cholesky
    c = time.perf_counter()
    factor = cholesky(system)
    s["factor"] = time.perf_counter() - c
    c = time.perf_counter()
    W = factor(rhs)
    s["solve"] = time.perf_counter() - c

    c = time.perf_counter()
    idx = np.argpartition(-W, INFLUENCES - 1, axis=1)[:, :INFLUENCES]
    w = np.maximum(np.take_along_axis(W, idx, axis=1), 0.0)
    w /= np.maximum(w.sum(1, keepdims=True), 1e-300)
    s["finish"] = time.perf_counter() - c

    t["skin"] = sum(s.values())
    t["total"] = time.perf_counter() - t0
    residual = np.abs(system @ W - rhs).max() / np.abs(rhs).max()
    return t, s, {"vertices": n, "segments": len(A), "eigenvalues": lam, "residual": residual}


def blender(binary_blender, mesh_path, joints, d):
    """skin_blender.py as it is, on a rig JSON of this mesh and these joints."""
    V, F = read_ply(mesh_path)
    rig = os.path.join(d, "blender-rig.json")
    with open(rig, "w") as f:
        json.dump({"vertices": V.tolist(), "triangles": F.tolist(), "joints": joints}, f)
    del V, F
    out = os.path.join(d, "blender-out.json")
    c = time.perf_counter()
    try:
        r = subprocess.run([binary_blender, "-b", "--factory-startup", "--python",
                            os.path.join(here, "skin_blender.py"), "--", rig, out],
                           capture_output=True, text=True, timeout=BLENDER_TIMEOUT)
    except subprocess.TimeoutExpired:
        return {"status": f"timeout (> {BLENDER_TIMEOUT:.0f} s)", "seconds": float("nan"),
                "wall": time.perf_counter() - c}
    wall = time.perf_counter() - c
    log = r.stdout + r.stderr
    failed = "Bone Heat Weighting: failed" in log
    mt = re.search(r"blender: automatic weights ([0-9.eE+-]+) s, (\d+) vertices without weights", log)
    if r.returncode != 0 or not mt:
        tail = "\n".join(l for l in log.splitlines() if "XDG_RUNTIME_DIR" not in l)[-2000:]
        print(f"blender failed (exit {r.returncode}):\n{tail}", file=sys.stderr)
        return {"status": "error", "seconds": float("nan"), "wall": wall}
    status = "ok"
    if failed:
        status = "Bone Heat Weighting: failed to find solution for one or more bones"
    return {"status": status, "seconds": float(mt.group(1)), "unweighted": int(mt.group(2)),
            "wall": wall}


def fmt(x):
    return "—" if x is None or x != x else f"{x:.3f} s"


def proxy_label(rep):
    p = rep.get("proxy")
    if not p:
        return "proxy (none: every vertex rigged)"
    return (f"proxy (simplified to {p['vertices']} vertices; eigs, skeleton and skin run there, "
            f"weights interpolated back)")


def ratio(a, b):
    return "—" if a is None or b is None or a != a or b != b or b <= 0 else f"{a / b:.1f}×"


def main():
    binary, meshes = sys.argv[1], sys.argv[2:]
    bl = os.environ.get("AUTORIG_BLENDER") or shutil.which("blender")
    bl_version = "not found"
    if bl:
        v = subprocess.run([bl, "--version"], capture_output=True, text=True).stdout.split("\n")
        bl_version = next((l for l in v if l.startswith("Blender")), "?").strip()
    print(f"# {platform.node()}, {os.cpu_count()} cores, numpy {np.__version__}, scipy {version('scipy')}, "
          f"scikit-learn {version('scikit-learn')}, libigl {version('libigl')}, "
          f"scikit-sparse {version('scikit-sparse')} (CHOLMOD), {bl_version}, {time.strftime('%Y-%m-%d')}")
    print("# Python pipeline: no visibility ray casts in its bone heat (autorig's skin stage has "
          "them) and no glTF written -- the comparison favours Python.")
    for mesh in meshes:
        with tempfile.TemporaryDirectory() as d:
            rep, full, skel = ours(binary, mesh, d)
            joints = json.load(open(skel))["joints"]
            py, py_skin, info = python_pipeline(mesh, joints)
            b = blender(bl, mesh, joints, d) if bl else {"status": "no blender", "seconds": float("nan")}
        o, os_ = rep["timings_s"], rep["skin"]["timings_s"]
        name = os.path.basename(mesh)
        print(f"\n### {name}: {info['vertices']} vertices, {len(joints)} joints, "
              f"{info['segments']} bone segments\n")
        print("| stage | autorig | Python pipeline | Python / autorig |")
        print("|---|---|---|---|")
        rows = [
            ("load", o["load"], py["load"]),
            ("clean (weld, components)", o["clean"], None),
            (proxy_label(rep), o.get("proxy", 0.0), None),
            ("operators (L, M)", o["operators"], py["operators"]),
            (f"eigs ({K} pairs; Python: eigsh SuperLU shift-invert)", o["eigs"], py["eigs"]),
            ("skeleton (Python: GPS + hierarchical KMeans only)", o["skeleton"], py["segmentation"]),
            ("skin", o["skin"], py["skin"]),
            ("&nbsp;&nbsp;heat (autorig: with visibility rays; Python: none)", os_["heat"], py_skin["heat"]),
            ("&nbsp;&nbsp;factor (Python: CHOLMOD)", os_["factor"], py_skin["factor"]),
            ("&nbsp;&nbsp;solve (all joints)", os_["solve"], py_skin["solve"]),
            (f"&nbsp;&nbsp;finish (top {INFLUENCES}, renormalise)", os_["finish"], py_skin["finish"]),
            ("&nbsp;&nbsp;interpolation onto every vertex (autorig's proxy)", os_.get("transfer", 0.0), None),
            ("export glTF (Python: none)", o["export"], None),
            ("**total**", o["total"], py["total"]),
        ]
        for label, a, p in rows:
            print(f"| {label} | {fmt(a)} | {fmt(p)} | {ratio(p, a)} |")
        print(f"\nEnd to end: Python pipeline / autorig = **{ratio(py['total'], o['total'])}**.\n")
        of = full["timings_s"]
        print(f"autorig `--proxy 0` (every vertex, as the Python pipeline): total {fmt(of['total'])} "
              f"(eigs {fmt(of['eigs'])}, skeleton {fmt(of['skeleton'])}, skin {fmt(of['skin'])}); "
              f"Python / autorig = **{ratio(py['total'], of['total'])}**; "
              f"Blender / autorig skin = {ratio(b['seconds'], of['skin'])}.\n")
        print("| skinning on autorig's skeleton | seconds | / autorig skin |")
        print("|---|---|---|")
        print(f"| autorig skin stage (heat with visibility + factor + solve + finish"
              f"{' on the proxy + interpolation' if rep.get('proxy') else ''}) | {fmt(o['skin'])} | 1.0× |")
        print(f"| Python: heat (no visibility) + CHOLMOD factor + solve + top {INFLUENCES} | "
              f"{fmt(py['skin'])} | {ratio(py['skin'], o['skin'])} |")
        extra = f"; {b['unweighted']} vertices without weights" if "unweighted" in b else ""
        wall = f"; Blender wall {b['wall']:.1f} s" if "wall" in b else ""
        print(f"| Blender Automatic Weights ({b['status']}{extra}{wall}) | {fmt(b['seconds'])} | "
              f"{ratio(b['seconds'], o['skin'])} |")
        print(f"\nPython check: heat system relative residual {info['residual']:.1e}; "
              f"eigenvalues {np.array2string(info['eigenvalues'], precision=4, max_line_width=200)}",
              flush=True)


if __name__ == "__main__":
    main()
