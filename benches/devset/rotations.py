#!/usr/bin/env python3
"""Issue 18, done-when 2: each dev model written as OBJ (no declared axes) under the 24
axis-aligned rotations and 3 oblique ones, rigged without --force, scored against its gt joints
rotated the same way.

    benches/devset/rotations.py                 # every gt model; table to stdout and
                                                # bench-out/rotations/table.md (+ .json)
    MODELS="CesiumMan q_zombie" benches/devset/rotations.py
    AUTORIG_BIN=path/to/autorig DEVSET_DATA=../shared/data  (defaults)

The mesh is the gt file's own bind-pose `vertices` / `triangles` (the artist's mesh, every part),
so no loader is involved; the gt joints are rotated with it. Per model: rotations rigged of 27,
and over the rigged ones the mean and worst named-joint error (divided by the bbox max dimension),
and the worst distance of a named joint from where the unrotated OBJ put it (rotated back).
"""
import itertools, json, math, os, sys, tempfile

from common import data, root, run, write_case

out_dir = os.path.join(root, "bench-out", "rotations")


def axis_rotations():
    """The 24 proper rotations that map axes to axes (signed permutation matrices, det +1)."""
    rots = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = [[0.0] * 3 for _ in range(3)]
            for r in range(3):
                m[r][perm[r]] = float(signs[r])
            det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                   - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                   + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
            if det > 0:
                rots.append(m)
    return rots


def axis_angle(axis, deg):
    n = math.sqrt(sum(a * a for a in axis))
    x, y, z = (a / n for a in axis)
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    C = 1 - c
    return [[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C]]


def rotations():
    rs = [("axes%02d" % i, m) for i, m in enumerate(axis_rotations())]
    rs += [("oblique-a", axis_angle((1, 1, 0), 35)), ("oblique-b", axis_angle((0, 1, 1), 130)),
           ("oblique-c", axis_angle((1, -2, 3), 250))]
    return rs


def apply(m, p):
    return [sum(m[r][k] * p[k] for k in range(3)) for r in range(3)]


def model_rows(model, tmp):
    gt = json.load(open(os.path.join(data, "gt", model + ".json")))
    rows = []
    base = None
    for name, m in [("identity", [[1, 0, 0], [0, 1, 0], [0, 0, 1]])] + rotations():
        obj = os.path.join(tmp, f"{model}-{name}.obj")
        gt_path = os.path.join(tmp, f"{model}-{name}.json")
        write_case(gt, [apply(m, v) for v in gt["vertices"]],
                   [apply(m, j["position"]) for j in gt["joints"]], obj, gt_path)
        rig = os.path.join(tmp, f"{model}-{name}.rig.json")
        r = run(["--backend", "cpu", "--quiet", "rig", obj, "-o", rig])
        row = {"rotation": name, "rigged": r.returncode == 0,
               "reason": r.stderr.strip().splitlines()[-1] if r.returncode else None}
        if r.returncode == 0:
            e = run(["eval", rig, gt_path, "--json"])
            ev = json.loads(e.stdout) if e.returncode == 0 else {}
            row["named_mean"] = ev.get("named_mean")
            row["cd_j2j"] = ev.get("cd_j2j")
            # Named joints rotated back (m is orthonormal: its transpose inverts it).
            mt = [[m[c][r] for c in range(3)] for r in range(3)]
            joints = {j["name"]: apply(mt, j["position"]) for j in json.load(open(rig))["joints"]}
            row["joints"] = joints
            if name == "identity":
                base = joints
        rows.append(row)
    dim = gt["bbox_max_dim"]
    for row in rows:
        if base and row.get("joints"):
            common = [k for k in base if k in row["joints"]]
            row["shift"] = max((math.dist(base[k], row["joints"][k]) for k in common),
                               default=None)
            if row["shift"] is not None:
                row["shift"] /= dim
        row.pop("joints", None)
    return rows


def main():
    models = os.environ.get("MODELS", "").split() or sorted(
        f[:-5] for f in os.listdir(os.path.join(data, "gt")) if f.endswith(".json"))
    os.makedirs(out_dir, exist_ok=True)
    table = {}
    lines = ["| model | rigged of 27 | named mean (rigged) | worst named mean | worst shift from the unrotated OBJ rig | a refusal |",
             "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for model in models:
            print("rotations:", model, file=sys.stderr)
            rows = model_rows(model, tmp)
            table[model] = rows
            rot = [r for r in rows if r["rotation"] != "identity"]
            ok = [r for r in rot if r["rigged"] and r.get("named_mean") is not None]
            mean = sum(r["named_mean"] for r in ok) / len(ok) if ok else None
            worst = max((r["named_mean"] for r in ok), default=None)
            shift = max((r["shift"] for r in ok if r.get("shift") is not None), default=None)
            refusal = next((r["reason"] for r in rot if not r["rigged"]), "")
            f4 = lambda x: "–" if x is None else f"{x:.4f}"
            lines.append(f"| {model} | {len(ok)} | {f4(mean)} | {f4(worst)} | {f4(shift)} | "
                         f"{(refusal or '')[:90].replace('|', '/')} |")
    md = "\n".join(lines) + "\n"
    open(os.path.join(out_dir, "table.md"), "w").write(md)
    json.dump(table, open(os.path.join(out_dir, "table.json"), "w"), indent=1)
    print(md)


if __name__ == "__main__":
    main()
