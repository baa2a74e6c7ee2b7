"""Skinning side by side: autorig's bone heat against Blender's Automatic Weights, both on the
artist skeleton of each ground-truth rig, scored against the artist weights by `autorig eval`
(per-vertex L1, influence precision / recall at weight >= 0.01, the share of vertices whose
strongest bone is on the artist's body part, and the deformation error in the gt poses: mean
vertex distance over the bounding box, where the rig has poses).

Usage: skin.py AUTORIG_BINARY OUT_DIR GT.json [GT.json ...]

For each rig: its bind mesh is written as an OBJ; autorig rigs it with `--skeleton GT.json`
(`--backend cpu`); Blender 3.4 (`blender -b`, benches/peers/skin_blender.py) builds the same
mesh (welded) and an armature with the same bone ends and runs Automatic Weights. Times are
autorig's skinning stage (from its report) and Blender's `parent_set` call.
"""
import json
import os
import shutil
import subprocess
import sys

here = os.path.dirname(os.path.abspath(__file__))


def score(binary, pred, gt):
    out = subprocess.run([binary, "eval", pred, gt, "--json"], check=True, capture_output=True, text=True)
    # None when the prediction carries no weights (Blender's Automatic Weights can fail on
    # every vertex: "Bone Heat Weighting: failed to find solution for one or more bones").
    return json.loads(out.stdout).get("skin")


def scores(s):
    """The figures the table shows, from `autorig eval --json`'s `skin`."""
    d = s.get("deformation")
    return {"l1": s["l1_mean"], "precision": s["precision"], "recall": s["recall"],
            "part": s.get("part_agreement"), "deformation": d["mean"] if d else None}


def cell(x, fmt):
    return "–" if x is None else fmt % x


def main():
    binary, out_dir, rigs = sys.argv[1], sys.argv[2], sys.argv[3:]
    os.makedirs(out_dir, exist_ok=True)
    blender = shutil.which("blender")
    rows = []
    for gt in rigs:
        name = os.path.splitext(os.path.basename(gt))[0]
        rig = json.load(open(gt))
        obj = os.path.join(out_dir, f"{name}.obj")
        with open(obj, "w") as f:
            for v in rig["vertices"]:
                f.write("v %r %r %r\n" % tuple(v))
            for t in rig["triangles"]:
                f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))
        ours = os.path.join(out_dir, f"{name}.autorig.glb")
        report = os.path.join(out_dir, f"{name}.autorig.report.json")
        subprocess.run([binary, "--backend", "cpu", "--quiet", "rig", obj, "--skeleton", gt,
                        "-o", ours, "--report", report], check=True)
        ours_s = json.load(open(report))["timings_s"]["skin"]
        a = score(binary, ours, gt)
        row = {"rig": name, "vertices": len(rig["vertices"]), "joints": len(rig["joints"]),
               "autorig": dict(scores(a), seconds=ours_s)}
        if blender:
            bl = os.path.join(out_dir, f"{name}.blender.json")
            subprocess.run([blender, "-b", "--factory-startup", "--python",
                            os.path.join(here, "skin_blender.py"), "--", gt, bl],
                           check=True, capture_output=True)
            b = score(binary, bl, gt)
            info = json.load(open(bl))["blender"]
            row["blender"] = {"seconds": info["automatic_weights_s"], "version": info["version"],
                              "vertices_without_weights": info["vertices_without_weights"]}
            if b:
                row["blender"].update(scores(b))
        rows.append(row)
    print("| rig | vertices | joints | autorig L1 | Blender L1 | autorig same part | Blender same part | "
          "autorig deformation | Blender deformation | autorig precision / recall | "
          "Blender precision / recall | autorig skinning | Blender Automatic Weights |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        a, b = r["autorig"], r.get("blender")
        if b and "l1" in b:
            bl = (f"{b['l1']:.3f}", cell(b["part"], "%.3f"), cell(b["deformation"], "%.4f"),
                  f"{b['precision']:.3f} / {b['recall']:.3f}", f"{b['seconds']:.2f} s")
        elif b:
            bl = (f"no weights ({b['vertices_without_weights']} vertices without)", "–", "–", "–",
                  f"{b['seconds']:.2f} s")
        else:
            bl = ("n/a (no blender)",) * 5
        print(f"| {r['rig']} | {r['vertices']} | {r['joints']} | {a['l1']:.3f} | {bl[0]} | "
              f"{cell(a['part'], '%.3f')} | {bl[1]} | {cell(a['deformation'], '%.4f')} | {bl[2]} | "
              f"{a['precision']:.3f} / {a['recall']:.3f} | {bl[3]} | {a['seconds']:.2f} s | {bl[4]} |")
    json.dump(rows, open(os.path.join(out_dir, "skin.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
