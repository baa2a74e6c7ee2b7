//! FBX (binary or ASCII, as Mixamo, Unity asset packs and Blender write it) through the ufbx C
//! library (the `ufbx` crate).
//!
//! ufbx converts the file's declared axes and unit to glTF's (+Y up, +Z front, metres), so the
//! mesh comes out in the same space as a glTF of the same scene, and Blender's FBX importer
//! shows it there too. Every mesh instance (a node with a mesh) is one [`Part`]: the mesh's own
//! vertices placed by the node's geometry-to-world transform (for a skinned mesh, its bind
//! placement as the file stores it; the skin itself is ignored), polygons triangulated by ufbx
//! (ear clipping, so concave faces stay inside), winding reversed under a mirroring transform.
//! A vertex's [`VertexOrigin`] is the part and the vertex index inside that FBX mesh.
//!
//! Nodes are placed in the file's bind pose where it has one, as Blender's importer does: a
//! node listed in a bind pose takes that world matrix, any other its parent's bind placement
//! times its own local transform. A rigid part parented to a bone thus sits where the bone's
//! rest pose puts it, not where the bone's stored (often animated) transform does.

use super::{Format, Mesh, Part, SceneBuilder, VertexOrigin, MAX_ELEMENTS};
use crate::error::{Error, Result};
use std::path::Path;

/// Memory ufbx may use while reading one file (hostile headers are refused beyond it).
const MEMORY_LIMIT: usize = 4 << 30;

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let scene = read_scene(bytes).map_err(|m| Error::parse(path, m))?;
    mesh_of(&scene, &bind_worlds(&scene), path)
}

/// [`load`] and [`FbxSkin`] of the file from one parse.
pub(super) fn load_with_skin(bytes: &[u8], path: &Path) -> Result<(Mesh, Option<FbxSkin>)> {
    let scene = read_scene(bytes).map_err(|m| Error::parse(path, m))?;
    let worlds = bind_worlds(&scene);
    Ok((mesh_of(&scene, &worlds, path)?, skin(&scene, &worlds)))
}

/// The mesh of a parsed scene, its nodes placed at `worlds` ([`bind_worlds`]).
fn mesh_of(scene: &ufbx::Scene, worlds: &[ufbx::Matrix], path: &Path) -> Result<Mesh> {
    let err = |m: String| Error::parse(path, m);
    let mut out = Builder::default();
    let bones = bone_nodes(scene);
    for (node, world) in scene.nodes.iter().zip(worlds) {
        if let Some(mesh) = &node.mesh {
            let placed = ufbx::matrix_mul(world, &node.geometry_to_node);
            let held_by = mesh
                .skin_deformers
                .is_empty()
                .then(|| bone_above(scene, node, &bones))
                .flatten()
                .map(|b| scene.nodes[b].element.name.to_string());
            add_instance(node, mesh, &placed, held_by, &mut out).map_err(err)?;
        }
    }
    if out.scene.triangles.is_empty() {
        return Err(err("FBX scene contains no polygon meshes".into()));
    }
    out.scene.notes.push(declared_space(&scene.settings));
    let (file_vertices, file_faces) = (out.file_vertices, out.file_faces);
    Ok(out
        .scene
        .into_mesh(path, Format::Fbx, file_vertices, file_faces))
}

/// Parses the file with ufbx, converting to +Y up, +Z front, metres; animation, embedded
/// textures and external files are not read. The error is ufbx's description in one line.
fn read_scene(bytes: &[u8]) -> std::result::Result<ufbx::SceneRoot, String> {
    use ufbx::{CoordinateAxes, CoordinateAxis};
    let limits = || ufbx::AllocatorOpts {
        memory_limit: MEMORY_LIMIT,
        ..Default::default()
    };
    let opts = ufbx::LoadOpts {
        temp_allocator: limits(),
        result_allocator: limits(),
        ignore_animation: true,
        ignore_embedded: true,
        load_external_files: false,
        target_axes: CoordinateAxes {
            right: CoordinateAxis::PositiveX,
            up: CoordinateAxis::PositiveY,
            front: CoordinateAxis::PositiveZ,
        },
        target_unit_meters: 1.0,
        file_format: ufbx::FileFormat::Fbx,
        no_format_from_content: true,
        no_format_from_extension: true,
        ..Default::default()
    };
    ufbx::load_memory(bytes, opts).map_err(|e| {
        let what = e.description.as_ref().replace(['\n', '\r'], " ");
        format!("not a valid FBX file ({})", what.trim())
    })
}

/// The note on what the file declared (ufbx keeps the original axes and unit in the settings)
/// and what it was converted to.
fn declared_space(settings: &ufbx::SceneSettings) -> String {
    let unit = settings.unit_meters;
    let unit = if unit.is_finite() && unit > 0.0 {
        format!("1 unit = {unit} m")
    } else {
        "no unit".to_string()
    };
    let name = |a: ufbx::CoordinateAxis| match a {
        ufbx::CoordinateAxis::PositiveX => "+X",
        ufbx::CoordinateAxis::NegativeX => "-X",
        ufbx::CoordinateAxis::PositiveY => "+Y",
        ufbx::CoordinateAxis::NegativeY => "-Y",
        ufbx::CoordinateAxis::PositiveZ => "+Z",
        ufbx::CoordinateAxis::NegativeZ => "-Z",
        ufbx::CoordinateAxis::Unknown => "?",
    };
    let axes = &settings.axes;
    format!(
        "file declares {unit}, {} up, {} front; converted to metres, +Y up, +Z front",
        name(axes.up),
        name(axes.front)
    )
}

/// Every node's world transform in the bind pose (indexed like `scene.nodes`): the matrix of
/// the first bind pose that lists the node, else the parent's bind world × the node's own
/// node-to-parent (parents are placed first: nodes are visited by depth).
fn bind_worlds(scene: &ufbx::Scene) -> Vec<ufbx::Matrix> {
    let n = scene.nodes.len();
    let mut bind: Vec<Option<ufbx::Matrix>> = vec![None; n];
    for pose in scene.poses.iter().filter(|p| p.is_bind_pose) {
        for bp in pose.bone_poses.iter() {
            if let Some(slot) = bind.get_mut(bp.bone_node.element.typed_id as usize) {
                slot.get_or_insert(bp.bone_to_world);
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| scene.nodes[i].node_depth);
    let mut world: Vec<Option<ufbx::Matrix>> = vec![None; n];
    for i in order {
        let node = &scene.nodes[i];
        let parent = node
            .parent
            .as_ref()
            .and_then(|p| world.get(p.element.typed_id as usize).copied().flatten());
        world[i] = Some(match (bind[i], parent) {
            (Some(m), _) => m,
            (None, Some(p)) => ufbx::matrix_mul(&p, &node.node_to_parent),
            (None, None) => node.node_to_world,
        });
    }
    world
        .into_iter()
        .zip(scene.nodes.iter())
        .map(|(w, node)| w.unwrap_or(node.node_to_world))
        .collect()
}

#[derive(Default)]
struct Builder {
    scene: SceneBuilder,
    file_vertices: usize,
    file_faces: usize,
}

/// The affine `m` as a column-major 4 × 4.
fn column_major(m: &ufbx::Matrix) -> [f64; 16] {
    [
        m.m00, m.m10, m.m20, 0.0, m.m01, m.m11, m.m21, 0.0, m.m02, m.m12, m.m22, 0.0, m.m03, m.m13,
        m.m23, 1.0,
    ]
}

/// One node × mesh instance: its vertices placed in the world by `placed`, its polygons triangulated.
fn add_instance(
    node: &ufbx::Node,
    mesh: &ufbx::Mesh,
    placed: &ufbx::Matrix,
    held_by: Option<String>,
    out: &mut Builder,
) -> std::result::Result<(), String> {
    let label = format!(
        "node {} '{}' / mesh {} '{}'",
        node.element.typed_id, node.element.name, mesh.element.typed_id, mesh.element.name
    );
    let m = column_major(placed);
    if !m.iter().all(|x| x.is_finite()) {
        return Err(format!("{label}: non-finite node transform"));
    }
    let nv = mesh.vertices.len();
    if out.scene.positions.len() + nv > MAX_ELEMENTS {
        return Err("more vertices than this tool accepts".into());
    }
    let base = out.scene.positions.len() as u32;
    let part = out.scene.parts.len() as u32;
    for (k, v) in mesh.vertices.iter().enumerate() {
        let p = [v.x, v.y, v.z];
        let q: [f32; 3] = std::array::from_fn(|r| {
            (m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]) as f32
        });
        out.scene.positions.push(q);
        out.scene.origins.push(VertexOrigin {
            part,
            index: k as u32,
        });
    }
    let flip = ufbx::matrix_determinant(placed) < 0.0;
    let before = out.scene.triangles.len();
    let skipped = triangulate(mesh, base, flip, out).map_err(|e| format!("{label}: {e}"))?;
    if skipped > 0 {
        out.scene.notes.push(format!(
            "{label}: {skipped} point or line faces skipped (no area)"
        ));
    }
    let group = out.scene.groups.len() as u32;
    let name = [&node.element.name, &mesh.element.name]
        .into_iter()
        .find(|s| !s.is_empty())
        .map(|s| s.to_string())
        .unwrap_or_else(|| label.clone());
    out.scene.groups.push(name);
    out.scene.triangle_groups.extend(std::iter::repeat_n(
        group,
        out.scene.triangles.len() - before,
    ));
    out.file_vertices += nv;
    out.file_faces += mesh.faces.len();
    out.scene.parts.push(Part {
        name: label,
        node: Some(node.element.typed_id as usize),
        mesh: Some(mesh.element.typed_id as usize),
        primitive: None,
        vertices: nv,
        placement: Some(m.map(|x| x as f32)),
        held_by,
    });
    Ok(())
}

/// Triangulates every face of `mesh` into `out.scene.triangles` (vertex indices offset by `base`,
/// reversed when `flip`); returns how many faces had fewer than 3 corners and were skipped.
fn triangulate(
    mesh: &ufbx::Mesh,
    base: u32,
    flip: bool,
    out: &mut Builder,
) -> std::result::Result<usize, String> {
    let nv = mesh.vertices.len();
    let mut corners = vec![0u32; 3 * mesh.max_face_triangles.max(2)];
    let mut skipped = 0usize;
    for face in mesh.faces.iter() {
        if face.num_indices < 3 {
            skipped += 1;
            continue;
        }
        let end = face.index_begin as usize + face.num_indices as usize;
        if end > mesh.vertex_indices.len()
            || (face.num_indices as usize).saturating_sub(2) > mesh.max_face_triangles
        {
            return Err("a face's corners are out of range".into());
        }
        let n = if face.num_indices == 4 {
            // Quads split along corner 0-2, as Blender's tessellation does (ufbx would pick
            // the shorter diagonal): the same triangles as Blender's own export of the file.
            let b = face.index_begin;
            corners[..6].copy_from_slice(&[b, b + 1, b + 2, b, b + 2, b + 3]);
            2
        } else {
            mesh.triangulate_face(&mut corners, *face) as usize
        };
        for t in corners[..3 * n].chunks_exact(3) {
            let mut tri = [0u32; 3];
            for (slot, &c) in tri.iter_mut().zip(t) {
                let v = *mesh
                    .vertex_indices
                    .get(c as usize)
                    .ok_or("a face corner is out of range")?;
                if v as usize >= nv {
                    return Err(format!("a face refers to vertex {v} of {nv}"));
                }
                *slot = base + v;
            }
            if flip {
                tri.swap(1, 2);
            }
            out.scene.triangles.push(tri);
        }
        if out.scene.triangles.len() > MAX_ELEMENTS {
            return Err("more faces than this tool accepts".into());
        }
    }
    Ok(skipped)
}

/// The skin an FBX file carries (ignored for rigging, read by `autorig eval` as a reference):
/// every bone node a skin cluster names, with its nearest bone ancestor and its bind-pose world
/// position, and per [`Part`] of the loaded mesh (in its order) the weights of its vertices — a
/// skinned mesh's from its clusters (each vertex's normalised to sum to 1), a rigid mesh under
/// a bone's weight 1 on that bone.
pub struct FbxSkin {
    /// (name, parent index into this list, bind-pose world position).
    pub bones: Vec<(String, Option<usize>, [f32; 3])>,
    /// Per part: `None` when its mesh has no skin, else per vertex of the part its (bone,
    /// weight) pairs.
    pub weights: Vec<Option<PartWeights>>,
}

/// Per vertex of one part, its (bone index into [`FbxSkin::bones`], weight) pairs.
pub type PartWeights = Vec<Vec<(u32, f32)>>;

/// Per node of the scene, whether a skin cluster names it as its bone.
fn bone_nodes(scene: &ufbx::Scene) -> Vec<bool> {
    let mut is_bone = vec![false; scene.nodes.len()];
    for node in scene.nodes.iter() {
        for d in node.mesh.iter().flat_map(|m| m.skin_deformers.iter()) {
            for c in d.clusters.iter() {
                if let Some(b) = &c.bone_node {
                    is_bone[b.element.typed_id as usize] = true;
                }
            }
        }
    }
    is_bone
}

/// The nearest strict ancestor of `node` that [`bone_nodes`] marks, as a node index.
fn bone_above(scene: &ufbx::Scene, node: &ufbx::Node, is_bone: &[bool]) -> Option<usize> {
    let mut up = node.parent.as_ref().map(|p| p.element.typed_id as usize);
    while let Some(p) = up {
        if is_bone[p] {
            return Some(p);
        }
        up = scene.nodes[p]
            .parent
            .as_ref()
            .map(|q| q.element.typed_id as usize);
    }
    None
}

/// [`FbxSkin`] of a parsed scene placed at `worlds`; `None` when no mesh has a skin deformer.
fn skin(scene: &ufbx::Scene, worlds: &[ufbx::Matrix]) -> Option<FbxSkin> {
    let is_bone = bone_nodes(scene);
    if !is_bone.iter().any(|&b| b) {
        return None;
    }
    // Bones in node order; each one's parent is its nearest ancestor that is a bone.
    let slot: Vec<Option<usize>> = {
        let mut k = 0;
        is_bone
            .iter()
            .map(|&b| {
                b.then(|| {
                    k += 1;
                    k - 1
                })
            })
            .collect()
    };
    let mut bones = Vec::new();
    for (i, node) in scene.nodes.iter().enumerate() {
        if !is_bone[i] {
            continue;
        }
        let mut parent = None;
        let mut up = node.parent.as_ref().map(|p| p.element.typed_id as usize);
        while let Some(p) = up {
            if let Some(s) = slot[p] {
                parent = Some(s);
                break;
            }
            up = scene.nodes[p]
                .parent
                .as_ref()
                .map(|q| q.element.typed_id as usize);
        }
        let w = &worlds[i];
        let name = node.element.name.to_string();
        bones.push((name, parent, [w.m03 as f32, w.m13 as f32, w.m23 as f32]));
    }
    let mut weights = Vec::new();
    for node in scene.nodes.iter() {
        let Some(mesh) = &node.mesh else { continue };
        let mut per: Vec<Vec<(u32, f32)>> = vec![Vec::new(); mesh.vertices.len()];
        let mut any = false;
        for d in mesh.skin_deformers.iter() {
            for c in d.clusters.iter() {
                let Some(b) = c
                    .bone_node
                    .as_ref()
                    .and_then(|b| slot[b.element.typed_id as usize])
                else {
                    continue;
                };
                for (&v, &w) in c.vertices.iter().zip(c.weights.iter()) {
                    if let Some(row) = per.get_mut(v as usize) {
                        if w > 0.0 {
                            row.push((b as u32, w as f32));
                            any = true;
                        }
                    }
                }
            }
        }
        for row in per.iter_mut() {
            let s: f32 = row.iter().map(|x| x.1).sum();
            if s > 0.0 {
                row.iter_mut().for_each(|x| x.1 /= s);
            }
        }
        if !any {
            // A rigid part parented to a bone (a robot's plate, a prop in a hand) moves with
            // that bone: weight 1 on its nearest bone ancestor.
            if let Some(b) = bone_above(scene, node, &is_bone).and_then(|p| slot[p]) {
                per.iter_mut().for_each(|row| *row = vec![(b as u32, 1.0)]);
                any = true;
            }
        }
        weights.push(any.then_some(per));
    }
    Some(FbxSkin { bones, weights })
}
