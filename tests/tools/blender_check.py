"""Headless Blender import check of a rigged .glb (issue 5): run as

    blender -b --factory-startup --python tests/tools/blender_check.py -- RIG.glb

Imports the file with Blender's own glTF importer and checks that (1) there is exactly one
armature and a mesh parented to it with an Armature modifier, (2) every deforming bone has a
non-empty vertex group, (3) rotating the left upper-arm bone by 60 degrees moves the left arm's
vertices and leaves the right arm's where they were (and the same for the right arm). Prints
one JSON line and exits non-zero on failure.
"""
import json
import sys

import numpy

numpy.bool = bool  # Debian's numpy has no np.bool; Blender 3.4's glTF importer still uses it

import bpy  # noqa: E402
from mathutils import Euler  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
result = {"file": path, "armatures": len(arms), "meshes": len(meshes)}
failures = []
if len(arms) != 1 or not meshes:
    failures.append("expected one armature and a mesh")
else:
    arm = arms[0]
    skinned = [m for m in meshes if any(md.type == "ARMATURE" and md.object == arm for md in m.modifiers)]
    if not skinned:
        failures.append("no mesh has an Armature modifier on the armature")
    else:
        me = skinned[0]
        counts = {g.name: 0 for g in me.vertex_groups}
        for v in me.data.vertices:
            for g in v.groups:
                if g.weight > 0:
                    counts[me.vertex_groups[g.group].name] += 1
        bones = [b.name for b in arm.data.bones if b.use_deform]
        empty = [b for b in bones if counts.get(b, 0) == 0]
        result["bones"] = len(bones)
        result["empty_groups"] = empty
        if empty:
            failures.append(f"bones without weighted vertices: {empty}")

        def evaluated():
            bpy.context.view_layer.update()
            dg = bpy.context.evaluated_depsgraph_get()
            ev = me.evaluated_get(dg)
            m = ev.to_mesh()
            co = [me.matrix_world @ v.co for v in m.vertices]
            ev.to_mesh_clear()
            return co

        def find(*keys):
            for b in arm.pose.bones:
                n = b.name.lower().replace("_", "").replace(":", "")
                if all(k in n for k in keys):
                    return b
            return None

        rest = evaluated()
        for side, other in (("left", "right"), ("right", "left")):
            bone = find(side, "upper", "arm") or find(side, "arm")
            obone = find(other, "upper", "arm") or find(other, "arm")
            if bone is None or obone is None:
                failures.append(f"no {side}/{other} upper-arm bones")
                continue
            group = lambda name: {  # noqa: E731
                v.index for v in me.data.vertices
                for g in v.groups if me.vertex_groups[g.group].name == name and g.weight > 0.5
            }
            mine, theirs = group(bone.name), group(obone.name)
            bone.rotation_mode = "XYZ"
            bone.rotation_euler = Euler((1.047, 0, 0))
            posed = evaluated()
            bone.rotation_euler = Euler((0, 0, 0))
            moved = lambda ids: max((posed[i] - rest[i]).length for i in ids) if ids else 0.0  # noqa: E731
            diag = max((max(c[k] for c in rest) - min(c[k] for c in rest)) for k in range(3))
            result[f"{side}_arm_moved"] = moved(mine) / diag
            result[f"{other}_arm_moved_by_{side}"] = moved(theirs) / diag
            if not mine or moved(mine) < 0.01 * diag:
                failures.append(f"rotating {bone.name} does not move its vertices")
            if moved(theirs) > 1e-4 * diag:
                failures.append(f"rotating {bone.name} moves the {other} arm")
result["failures"] = failures
print("BLENDER_CHECK " + json.dumps(result))
sys.exit(1 if failures else 0)
