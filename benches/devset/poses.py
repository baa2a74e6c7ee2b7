#!/usr/bin/env python3
"""Issue 18, done-when 3 (and the runs done-when 4 calibrates on): every baked pose of the dev
models that carry animation clips, rigged independently and scored against the posed artist
joints.

    benches/devset/poses.py                     # every gt model with poses; table to stdout and
                                                # bench-out/poses/table.md (+ .json)
    MODELS="CesiumMan q_zombie" benches/devset/poses.py
    AUTORIG_BIN=path/to/autorig DEVSET_DATA=../shared/data  (defaults)

Each pose of a gt file (`poses`: the bind mesh posed by linear blend skinning with the artist
weights, and the posed joints) is written as an OBJ (no declared axes, like
`rotations.py`), rigged without --force, and scored by `autorig eval` against a copy of the gt
file whose vertices and joints are the pose's. The bind pose is run the same way, for
reference. Per model: poses rigged, the mean and worst named-joint error over the rigged ones
(divided by the bind mesh's bbox max dimension, as every dev-set figure), the joint count of
every rig (one topology), and how each rig's confidence sits against its error: a rig is wrong
when CD-J2J > 0.06 or the named error > 0.08 (issue 18 done-when 4), and should then report a
confidence below 0.5.
"""
import json, os, sys, tempfile

from common import data, root, run, write_case

out_dir = os.path.join(root, "bench-out", "poses")

WRONG_CD, WRONG_NAMED, CONFIDENT = 0.06, 0.08, 0.5


def one(gt, name, vertices, joints, tmp):
    """Rig one pose; its row."""
    obj, gt_path = os.path.join(tmp, f"{name}.obj"), os.path.join(tmp, f"{name}.json")
    write_case(gt, vertices, joints, obj, gt_path)
    rig, report = os.path.join(tmp, f"{name}.rig.json"), os.path.join(tmp, f"{name}.report.json")
    r = run(["--backend", "cpu", "--quiet", "rig", obj, "-o", rig, "--report", report])
    row = {"pose": name, "rigged": r.returncode == 0,
           "reason": r.stderr.strip().splitlines()[-1].replace(tmp + os.sep, "")
           if r.returncode else None}
    try:
        rep = json.load(open(report))
        h = rep.get("humanoid") or {}
        row["confidence"] = h.get("confidence")
        row["evidence"] = {k: h.get(k) for k in ("reasons", "up_alignment", "facing_vote", "facing", "limb_lengths",
                                                 "segment_area", "prior_penalty")}
    except (OSError, ValueError):
        row["confidence"] = None
    if r.returncode == 0:
        e = run(["eval", rig, gt_path, "--json"])
        ev = json.loads(e.stdout) if e.returncode == 0 else {}
        row["named_mean"] = ev.get("named_mean")
        row["cd_j2j"] = ev.get("cd_j2j")
        joints = json.load(open(rig))["joints"]
        row["joints"] = len(joints)
        row["rig"] = {j["name"]: j["position"] for j in joints}
    return row


def model_rows(model, tmp):
    gt = json.load(open(os.path.join(data, "gt", model + ".json")))
    rows = [one(gt, f"{model}-bind", gt["vertices"], [j["position"] for j in gt["joints"]], tmp)]
    for i, p in enumerate(gt.get("poses") or []):
        rows.append(one(gt, f"{model}-pose{i}", p["vertices"], p["joints"], tmp))
        rows[-1]["clip"] = p.get("clip")
        rows[-1]["time"] = p.get("time")
    return rows


def wrong(r):
    return (r.get("cd_j2j") or 0) > WRONG_CD or (r.get("named_mean") or 0) > WRONG_NAMED


def main():
    models = os.environ.get("MODELS", "").split() or sorted(
        f[:-5] for f in os.listdir(os.path.join(data, "gt"))
        if f.endswith(".json") and json.load(open(os.path.join(data, "gt", f))).get("poses"))
    os.makedirs(out_dir, exist_ok=True)
    table = {}
    lines = ["| model | poses rigged | named mean (rigged poses) | worst named mean | bind pose named | joints per rig | wrong rigs (conf ≥ 0.5) | right rigs (conf < 0.5) | a refusal |",
             "|---|---|---|---|---|---|---|---|---|"]
    every = []
    with tempfile.TemporaryDirectory() as tmp:
        for model in models:
            print("poses:", model, file=sys.stderr)
            rows = model_rows(model, tmp)
            table[model] = rows
            every += rows
            poses = rows[1:]
            ok = [r for r in poses if r["rigged"] and r.get("named_mean") is not None]
            mean = sum(r["named_mean"] for r in ok) / len(ok) if ok else None
            worst = max((r["named_mean"] for r in ok), default=None)
            counts = sorted({r["joints"] for r in rows if r.get("joints")})
            rigged = [r for r in rows if r["rigged"] and r.get("named_mean") is not None]
            bad_conf = sum(1 for r in rigged if wrong(r) and (r["confidence"] or 0) >= CONFIDENT)
            bad = sum(1 for r in rigged if wrong(r))
            shy = sum(1 for r in rigged if not wrong(r) and (r["confidence"] or 0) < CONFIDENT)
            good = len(rigged) - bad
            refusal = next((r["reason"] for r in rows if not r["rigged"]), "")
            f4 = lambda x: "–" if x is None else f"{x:.4f}"
            lines.append(
                f"| {model} | {len(ok)} of {len(poses)} | {f4(mean)} | {f4(worst)} | "
                f"{f4(rows[0].get('named_mean'))} | {', '.join(map(str, counts))} | "
                f"{bad} ({bad_conf}) | {good} ({shy}) | {(refusal or '')[:80].replace('|', '/')} |")
    rigged = [r for r in every if r["rigged"] and r.get("named_mean") is not None]
    posed = [r for m in table.values() for r in m[1:] if r["rigged"] and r.get("named_mean") is not None]
    calibrated = sum(1 for r in rigged if wrong(r) == ((r["confidence"] or 0) < CONFIDENT))
    summary = (f"\n{len(posed)} of {sum(len(m) - 1 for m in table.values())} poses rigged, named mean "
               f"{sum(r['named_mean'] for r in posed) / max(len(posed), 1):.4f}; "
               f"confidence on the right side of 0.5 for {calibrated} of {len(rigged)} rigs "
               f"(bind poses included; refused runs not counted).\n")
    md = "\n".join(lines) + "\n" + summary
    open(os.path.join(out_dir, "table.md"), "w").write(md)
    json.dump(table, open(os.path.join(out_dir, "table.json"), "w"), indent=1)
    print(md)


if __name__ == "__main__":
    main()
