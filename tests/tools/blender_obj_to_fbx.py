# Writes an OBJ as a binary FBX with Blender, as a user's Blender export would, for the FBX
# parity test (tests/parity.rs): one mesh, the OBJ's vertices in their order, the file
# declaring +Y up and its unit (1 Blender unit = 1 m, which Blender's FBX writes as centimetres
# with a unit scale factor of 100).
#
#   blender -b --factory-startup --python blender_obj_to_fbx.py -- IN.obj OUT.fbx
#
# Prints `OBJ_TO_FBX {json}` (vertex and face counts as Blender read them) and exits non-zero
# on failure.
import json
import sys

import bpy

src, dst = sys.argv[sys.argv.index("--") + 1:][:2]
try:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # The OBJ's own axes (+Y up, -Z forward) into Blender's Z up; one object, no splitting,
    # so the vertices keep the file's order.
    bpy.ops.import_scene.obj(filepath=src, split_mode="OFF", axis_forward="-Z", axis_up="Y")
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if len(meshes) != 1:
        raise RuntimeError(f"expected one mesh object, got {len(meshes)}")
    m = meshes[0].data
    bpy.ops.export_scene.fbx(
        filepath=dst,
        object_types={"MESH"},
        axis_forward="-Z",
        axis_up="Y",
        apply_unit_scale=True,
        apply_scale_options="FBX_SCALE_NONE",
        use_mesh_modifiers=False,
        mesh_smooth_type="OFF",
        bake_anim=False,
        path_mode="STRIP",
        embed_textures=False,
    )
    print("OBJ_TO_FBX " + json.dumps({"vertices": len(m.vertices), "faces": len(m.polygons)}))
except Exception as e:  # noqa: BLE001 - one line for the test
    print("OBJ_TO_FBX " + json.dumps({"error": str(e)}))
    sys.exit(1)
