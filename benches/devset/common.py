"""What the dev-set sweeps (`rotations.py`, `poses.py`) share: where the data and the binary
are, running it, and writing a gt mesh as an OBJ with a gt file to score it against."""
import json, os, subprocess

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
data = os.environ.get("DEVSET_DATA", os.path.join(root, "..", "shared", "data"))
binary = os.environ.get("AUTORIG_BIN", os.path.join(root, "target", "release", "autorig"))


def run(args):
    return subprocess.run([binary] + args, capture_output=True, text=True)


def write_case(gt, vertices, joints, obj, gt_path):
    """`gt`'s triangles over `vertices` as an OBJ (no declared axes) at `obj`, and at `gt_path`
    a copy of `gt` with those vertices, its joints at `joints` (same order) and no poses."""
    with open(obj, "w") as f:
        for v in vertices:
            f.write("v %.7g %.7g %.7g\n" % tuple(v))
        for t in gt["triangles"]:
            f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))
    case = dict(gt)
    case["vertices"] = vertices
    case["joints"] = [dict(j, position=p) for j, p in zip(gt["joints"], joints)]
    case["poses"] = []
    json.dump(case, open(gt_path, "w"))
