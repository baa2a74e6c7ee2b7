"""Headless Blender check that a rigged textured .glb shows its texture (issue 22): run as

    blender -b --factory-startup --python tests/tools/blender_texture_check.py -- RIG.glb

Imports the file with Blender's own glTF importer and checks that the skinned mesh has a UV
layer and custom normals, that one of its materials feeds an Image Texture node into the
Principled BSDF's Base Color, and that the image is packed (embedded) with pixels that are not
all one colour. Prints one JSON line and exits non-zero on failure.
"""
import json
import sys

import numpy

numpy.bool = bool  # Debian's numpy has no np.bool; Blender 3.4's glTF importer still uses it

import bpy  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
result = {"file": path, "meshes": len(meshes)}
failures = []
if len(meshes) != 1:
    failures.append("expected one mesh object")
else:
    me = meshes[0]
    result["vertices"] = len(me.data.vertices)
    result["uv_layers"] = len(me.data.uv_layers)
    result["custom_normals"] = bool(me.data.has_custom_normals)
    if not me.data.uv_layers:
        failures.append("no UV layer")
    if not me.data.has_custom_normals:
        failures.append("no custom normals (the file's NORMAL)")
    textured = []
    for slot in me.material_slots:
        mat = slot.material
        if mat is None or not mat.use_nodes:
            continue
        for link in mat.node_tree.links:
            if (
                link.from_node.type == "TEX_IMAGE"
                and link.to_node.type == "BSDF_PRINCIPLED"
                and link.to_socket.name == "Base Color"
                and link.from_node.image is not None
            ):
                img = link.from_node.image
                px = numpy.array(img.pixels[:]).reshape(-1, 4)[:, :3]
                textured.append({
                    "material": mat.name,
                    "image": img.name,
                    "size": list(img.size),
                    "packed": img.packed_file is not None,
                    "distinct_rgb": int(len(numpy.unique(numpy.round(px * 255), axis=0))),
                })
    result["materials"] = [s.material.name for s in me.material_slots if s.material]
    result["textured"] = textured
    if not textured:
        failures.append("no material has an image texture on its Base Color")
    for t in textured:
        if not t["packed"]:
            failures.append(f"image {t['image']} is not embedded in the file")
        if t["size"][0] == 0 or t["distinct_rgb"] < 2:
            failures.append(f"image {t['image']} has no picture")
result["failures"] = failures
print("BLENDER_TEXTURE " + json.dumps(result))
sys.exit(1 if failures else 0)
