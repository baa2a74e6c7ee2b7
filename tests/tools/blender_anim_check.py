"""Headless Blender check of an animated rig (issue 9): run as

    blender -b --factory-startup --python tests/tools/blender_anim_check.py -- ANIMATED.glb

Imports the file with Blender's glTF importer and checks that (1) there is one armature with an
action, (2) the action has rotation curves on at least 10 bones, (3) evaluated at 5 moments of
the action's range, the skinned mesh's vertices move (by more than 2% of its size between some
two moments) and the bones' world positions change. Prints one JSON line; exits non-zero on
failure.
"""
import json
import sys

import numpy

numpy.bool = bool  # Debian's numpy has no np.bool; Blender 3.4's glTF importer still uses it

import bpy  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
result = {"file": path, "armatures": len(arms)}
failures = []
if len(arms) != 1:
    failures.append("expected one armature")
else:
    arm = arms[0]
    action = arm.animation_data.action if arm.animation_data else None
    if action is None and bpy.data.actions:
        action = bpy.data.actions[0]
        arm.animation_data_create()
        arm.animation_data.action = action
    if action is None:
        failures.append("no action")
    else:
        bones = {c.data_path.split('"')[1] for c in action.fcurves if "rotation" in c.data_path and '"' in c.data_path}
        lo, hi = action.frame_range
        result.update({"action": action.name, "bones_rotated": len(bones), "frames": [lo, hi]})
        if len(bones) < 10:
            failures.append(f"only {len(bones)} bones have rotation curves")
        meshes = [o for o in bpy.data.objects if o.type == "MESH"]
        skinned = [m for m in meshes if any(md.type == "ARMATURE" for md in m.modifiers)]
        if not skinned:
            failures.append("no skinned mesh")
        else:
            me = skinned[0]
            moments = [lo + (hi - lo) * k / 4 for k in range(5)]
            shots, heads = [], []
            for f in moments:
                bpy.context.scene.frame_set(int(round(f)))
                bpy.context.view_layer.update()
                dg = bpy.context.evaluated_depsgraph_get()
                ev = me.evaluated_get(dg)
                m = ev.to_mesh()
                shots.append([tuple(me.matrix_world @ v.co) for v in m.vertices])
                ev.to_mesh_clear()
                heads.append([tuple(arm.matrix_world @ b.head) for b in arm.pose.bones])
            xs = [c for v in shots[0] for c in v]
            size = max(max(v[i] for v in shots[0]) - min(v[i] for v in shots[0]) for i in range(3))
            def moved(a, b):
                return max(max(abs(p[i] - q[i]) for i in range(3)) for p, q in zip(a, b))
            vmove = max(moved(shots[0], s) for s in shots[1:]) / size
            bmove = max(moved(heads[0], h) for h in heads[1:]) / size
            result.update({"vertex_motion": round(vmove, 4), "bone_motion": round(bmove, 4)})
            if vmove < 0.02:
                failures.append(f"vertices move by only {vmove:.4f} of the mesh size")
            if bmove < 0.02:
                failures.append(f"bones move by only {bmove:.4f} of the mesh size")
result["ok"] = not failures
result["failures"] = failures
print("BLENDER_ANIM " + json.dumps(result))
sys.stdout.flush()
sys.exit(0 if not failures else 1)
