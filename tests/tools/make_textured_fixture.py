"""Makes tests/data/textured-human.{obj,mtl,png} (issue 22): a small textured humanoid, the
MakeHuman base mesh's `body` group decimated, with its own UVs and normals, two materials and a
generated PNG texture. Run from the repository root as

    blender -b --factory-startup --python tests/tools/make_textured_fixture.py

Blender reads tests/data/makehuman-base.obj, keeps the `body` group (its UV layout, MakeHuman's),
decimates it to about 1 300 vertices (collapse, UV seams kept) and writes OBJ with UVs and
normals. The script then shortens the numbers (4 decimals for v and vt, 3 for vn), puts the
faces above the neck under a second, untextured material `hair` (Kd only), and writes the MTL
and the texture: 128 x 128 RGB, an 8 x 8 checker of two tints with a red-to-blue gradient in V,
so a wrong V flip or a missing texture is visible.
"""
import os
import struct
import sys
import zlib

import bpy

DATA = os.path.join(os.getcwd(), "tests", "data")
SRC = os.path.join(DATA, "makehuman-base.obj")
OUT = os.path.join(DATA, "textured-human")

# The `body` group alone, its v and vt records renumbered (Blender 3.4's OBJ importer cannot
# split by group).
src_v, src_vt, body_faces, group = [], [], [], None
with open(SRC) as f:
    for line in f:
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            src_v.append(w[1:4])
        elif w[0] == "vt":
            src_vt.append(w[1:3])
        elif w[0] == "g":
            group = w[1] if len(w) > 1 else None
        elif w[0] == "f" and group == "body":
            body_faces.append([tuple(int(x) - 1 for x in c.split("/")[:2]) for c in w[1:]])
v_new, vt_new = {}, {}
for face in body_faces:
    for vi, ti in face:
        v_new.setdefault(vi, len(v_new))
        vt_new.setdefault(ti, len(vt_new))
body_obj = OUT + ".body.obj"
with open(body_obj, "w") as f:
    for vi in v_new:
        f.write("v " + " ".join(src_v[vi]) + "\n")
    for ti in vt_new:
        f.write("vt " + " ".join(src_vt[ti]) + "\n")
    for face in body_faces:
        f.write("f " + " ".join(f"{v_new[a] + 1}/{vt_new[b] + 1}" for a, b in face) + "\n")
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=body_obj)
os.remove(body_obj)
body = [o for o in bpy.data.objects if o.type == "MESH"]
if len(body) != 1:
    sys.exit(f"expected one mesh object, found {[o.name for o in bpy.data.objects]}")
body = body[0]
bpy.context.view_layer.objects.active = body
body.select_set(True)
mod = body.modifiers.new("decimate", "DECIMATE")
mod.decimate_type = "COLLAPSE"
mod.ratio = 0.1
bpy.ops.object.modifier_apply(modifier=mod.name)
bpy.ops.object.shade_smooth()
tmp = OUT + ".blender.obj"
bpy.ops.wm.obj_export(
    filepath=tmp,
    export_selected_objects=True,
    export_uv=True,
    export_normals=True,
    export_materials=False,
    export_triangulated_mesh=False,
    forward_axis="NEGATIVE_Z",
    up_axis="Y",
)


def short(tag, words, digits):
    return tag + " " + " ".join(f"{float(w):.{digits}f}" for w in words)


vs, lines, faces = [], [], []
with open(tmp) as f:
    for line in f:
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            vs.append([float(x) for x in w[1:4]])
            lines.append(short("v", w[1:4], 4))
        elif w[0] == "vt":
            lines.append(short("vt", w[1:3], 4))
        elif w[0] == "vn":
            lines.append(short("vn", w[1:4], 3))
        elif w[0] == "f":
            faces.append(w[1:])
os.remove(tmp)
ys = [v[1] for v in vs]
lo, hi = min(ys), max(ys)
neck = lo + 0.87 * (hi - lo)


def above(face):
    idx = [int(c.split("/")[0]) - 1 for c in face]
    return sum(vs[i][1] for i in idx) / len(idx) > neck


skin = [f for f in faces if not above(f)]
hair = [f for f in faces if above(f)]
with open(OUT + ".obj", "w") as f:
    f.write("# textured-human: MakeHuman hm08 `body` group (CC0), decimated;\n")
    f.write("# made by tests/tools/make_textured_fixture.py\n")
    f.write("mtllib textured-human.mtl\no body\n")
    f.write("\n".join(lines) + "\n")
    for name, group in (("skin", skin), ("hair", hair)):
        f.write(f"usemtl {name}\n")
        for face in group:
            f.write("f " + " ".join(face) + "\n")
with open(OUT + ".mtl", "w") as f:
    f.write("# textured-human materials\n")
    f.write("newmtl skin\nKd 1.0 1.0 1.0\nKs 0.2 0.2 0.2\nNs 90\nd 1.0\nillum 2\n")
    f.write("map_Kd textured-human.png\n")
    f.write("newmtl hair\nKd 0.25 0.15 0.08\nKs 0.0 0.0 0.0\nNs 10\nd 1.0\nillum 1\n")

N = 128
rows = []
for y in range(N):
    row = bytearray([0])
    for x in range(N):
        light = ((x // 16) + (y // 16)) % 2 == 0
        t = y / (N - 1)
        base = (230, 190, 160) if light else (170, 120, 100)
        r = int(base[0] * (1 - 0.5 * t))
        b = int(base[2] * (0.5 + 0.5 * t))
        row += bytes((r, base[1], b))
    rows.append(bytes(row))


def chunk(kind, data):
    c = kind + data
    return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)


png = b"\x89PNG\r\n\x1a\n"
png += chunk(b"IHDR", struct.pack(">IIBBBBB", N, N, 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(b"".join(rows), 9))
png += chunk(b"IEND", b"")
with open(OUT + ".png", "wb") as f:
    f.write(png)
print(f"textured-human: {len(vs)} vertices, {len(skin)} skin faces, {len(hair)} hair faces")
