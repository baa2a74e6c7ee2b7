"""Blender's Automatic Weights (bone heat) on a rig given as a ground-truth-format JSON.

Run inside Blender:
    blender -b --factory-startup --python skin_blender.py -- RIG.json OUT.json

RIG.json: `vertices`, `triangles`, `joints` ({name, parent, position}) as in ../shared/data/gt.
The mesh is built directly (no importer), welded by exact position as autorig welds it (so UV
seams do not cut Blender's heat diffusion: the stronger baseline), and the armature gets one bone
per joint: head at the joint; tail at its child (the one continuing the parent's direction when
there are several), or for a leaf along the parent's direction to where that ray leaves the mesh
(half the parent bone when it does not) -- the same bone ends autorig uses. Then
`parent_set(type='ARMATURE_AUTO')`. OUT.json repeats the rig with Blender's weights (each
vertex's groups normalised to sum 1; vertices Blender left without any group are listed) and the
seconds Automatic Weights took.
"""
import json
import sys
import time

import bpy
from mathutils import Vector
from mathutils.bvhtree import BVHTree

rig_path, out_path = sys.argv[sys.argv.index("--") + 1:][:2]
rig = json.load(open(rig_path))
verts = [tuple(v) for v in rig["vertices"]]
tris = [tuple(t) for t in rig["triangles"]]
joints = rig["joints"]

# Weld by exact position.
index, welded, remap = {}, [], []
for v in verts:
    if v not in index:
        index[v] = len(welded)
        welded.append(v)
    remap.append(index[v])
faces = [tuple(remap[i] for i in t) for t in tris]
faces = [f for f in faces if len(set(f)) == 3]

bpy.ops.wm.read_factory_settings(use_empty=True)
me = bpy.data.meshes.new("body")
me.from_pydata(welded, [], faces)
me.update()
body = bpy.data.objects.new("body", me)
bpy.context.collection.objects.link(body)
tree = BVHTree.FromPolygons(welded, faces)

pos = [Vector(j["position"]) for j in joints]
children = [[c for c, k in enumerate(joints) if k["parent"] == i] for i in range(len(joints))]


def tail(i):
    p = joints[i]["parent"]
    kids = [c for c in children[i] if (pos[c] - pos[i]).length > 0]
    up = (pos[i] - pos[p]).normalized() if p >= 0 and (pos[i] - pos[p]).length > 0 else None
    if kids:
        if up is None:
            return pos[max(kids, key=lambda c: (pos[c] - pos[i]).length)]
        return pos[max(kids, key=lambda c: (pos[c] - pos[i]).normalized().dot(up))]
    if up is not None:
        hit = tree.ray_cast(pos[i] + up * 1e-6, up)
        length = (hit[3] if hit[0] is not None else 0.5 * (pos[i] - pos[p]).length)
        return pos[i] + up * length
    return pos[i] + Vector((0, 0, 1e-3))


arm = bpy.data.armatures.new("rig")
arm_ob = bpy.data.objects.new("rig", arm)
bpy.context.collection.objects.link(arm_ob)
bpy.context.view_layer.objects.active = arm_ob
bpy.ops.object.mode_set(mode="EDIT")
bones = []
for i, j in enumerate(joints):
    b = arm.edit_bones.new(j["name"])
    b.head = pos[i]
    t = tail(i)
    b.tail = t if (t - pos[i]).length > 1e-9 else pos[i] + Vector((0, 0, 1e-3))
    bones.append(b)
for i, j in enumerate(joints):
    if j["parent"] >= 0:
        bones[i].parent = bones[j["parent"]]
bpy.ops.object.mode_set(mode="OBJECT")

bpy.ops.object.select_all(action="DESELECT")
body.select_set(True)
arm_ob.select_set(True)
bpy.context.view_layer.objects.active = arm_ob
t0 = time.perf_counter()
bpy.ops.object.parent_set(type="ARMATURE_AUTO")
seconds = time.perf_counter() - t0

names = {g.index: g.name for g in body.vertex_groups}
jid = {j["name"]: i for i, j in enumerate(joints)}
per_welded = []
for v in me.vertices:
    ws = [(jid[names[g.group]], g.weight) for g in v.groups if g.weight > 0]
    s = sum(w for _, w in ws)
    per_welded.append([[j, w / s] for j, w in ws] if s > 0 else [])
weights = {str(i): per_welded[remap[i]] for i in range(len(verts)) if per_welded[remap[i]]}
out = dict(rig)
out["weights"] = weights
out["poses"] = []
out["blender"] = {
    "version": bpy.app.version_string,
    "automatic_weights_s": seconds,
    "vertices_without_weights": len(verts) - len(weights),
    "welded_vertices": len(welded),
}
json.dump(out, open(out_path, "w"))
print(f"blender: automatic weights {seconds:.2f} s, {len(verts) - len(weights)} vertices without weights")
