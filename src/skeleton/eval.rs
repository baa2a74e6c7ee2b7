//! Scoring a skeleton against a reference rig (`autorig eval`).
//!
//! Metrics follow RigNet (Xu et al. 2020), every distance divided by the reference mesh's
//! bounding-box maximum dimension:
//! - **CD-J2J**: symmetric Chamfer distance between the two joint sets,
//!   ½(mean_{p∈P} min_{q∈Q} |p − q| + mean_{q∈Q} min_{p∈P} |q − p|);
//! - **CD-J2B**: the same between the joints of one skeleton and the bones (segments) of the
//!   other;
//! - **CD-B2B**: the same between points sampled along the bones (spacing 1/200 of the
//!   normalising length) and the other skeleton's bones.
//!
//! Besides: the error of every canonical joint present in both, the fraction of predicted
//! joints inside the reference mesh (generalised winding number > ½, which tolerates the holes
//! and separate parts of real characters), and, when both rigs carry weights
//! ([`evaluate_rigs`]), the skinning scores: per-vertex L1 distance between the weight vectors
//! and influence precision/recall ([`SkinScores`]). Vertices correspond by nearest position;
//! joints by name when the skeletons share their names, else by canonical name (each joint's
//! weight counted for its nearest canonical ancestor-or-self). When the reference has poses (the
//! gt files' `poses`), also the deformation error: the reference mesh posed with our weights
//! against the artist's ([`super::deformation`]).

pub use super::deformation::{Deformation, Pose};
use super::{Joint, Skeleton};
use crate::error::{Error, Result};
use std::path::Path;

/// A triangle mesh as (positions #V × 3, triangles #F × 3).
pub type BindMesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// A reference (or predicted) rig as read from a file: the skeleton, and the bind mesh when the
/// file has one.
#[derive(Clone, Debug)]
pub struct Rig {
    /// The joints.
    pub skeleton: Skeleton,
    /// Bind-pose mesh (positions, triangles), if present.
    pub mesh: Option<BindMesh>,
    /// The normalising length; computed from the mesh when the file does not state it.
    pub bbox_max_dim: Option<f64>,
    /// Skinning weights per mesh vertex, when the file has them: (joint index into
    /// `skeleton.joints`, weight) pairs.
    pub weights: Option<Weights>,
    /// The file's poses (a gt JSON's `poses`; none for a glTF), for the deformation error.
    pub poses: Vec<Pose>,
}

/// Skinning weights: for each vertex, its (joint index, weight) pairs.
pub type Weights = Vec<Vec<(u32, f32)>>;

#[derive(serde::Deserialize)]
struct RigJson {
    joints: Vec<Joint>,
    #[serde(default)]
    vertices: Option<Vec<[f32; 3]>>,
    #[serde(default)]
    triangles: Option<Vec<[u32; 3]>>,
    #[serde(default)]
    bbox_max_dim: Option<f64>,
    /// `{"<vertex>": [[joint, weight], ...]}` as in `../shared/data/gt`.
    #[serde(default)]
    weights: Option<std::collections::BTreeMap<String, Vec<(u32, f32)>>>,
    /// `[{clip, time, vertices, joints}, ...]` as in `../shared/data/gt`.
    #[serde(default)]
    poses: Option<Vec<PoseJson>>,
}

#[derive(serde::Deserialize)]
struct PoseJson {
    #[serde(default)]
    clip: Option<String>,
    #[serde(default)]
    time: Option<f64>,
    vertices: Vec<[f32; 3]>,
    #[serde(default)]
    joints: Option<Vec<[f32; 3]>>,
}

/// A JSON's poses, checked against its `nv` vertices and `nj` joints, the joints' positions
/// moved to their new places (`remap`: file index → new index).
fn read_poses(
    path: &Path,
    poses: Option<Vec<PoseJson>>,
    nv: usize,
    remap: &[usize],
) -> Result<Vec<Pose>> {
    let nj = remap.len();
    let mut out = Vec::new();
    for (k, p) in poses.unwrap_or_default().into_iter().enumerate() {
        if p.vertices.len() != nv {
            return Err(Error::parse(
                path,
                format!("pose {k} has {} vertices, the mesh {nv}", p.vertices.len()),
            ));
        }
        let file_joints = p.joints.unwrap_or_default();
        let joints = match file_joints.len() {
            0 => Vec::new(),
            n if n == nj => {
                let mut j = vec![[0.0; 3]; nj];
                for (i, q) in file_joints.into_iter().enumerate() {
                    j[remap[i]] = q;
                }
                j
            }
            n => {
                return Err(Error::parse(
                    path,
                    format!("pose {k} has {n} joint positions, the skeleton {nj} joints"),
                ))
            }
        };
        if p.vertices
            .iter()
            .chain(&joints)
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(Error::parse(
                path,
                format!("pose {k} has a non-finite position"),
            ));
        }
        out.push(Pose {
            clip: p.clip.unwrap_or_default(),
            time: p.time.unwrap_or(0.0),
            vertices: p.vertices,
            joints,
        });
    }
    Ok(out)
}

/// Reads a rig: a skeleton JSON (`autorig rig --skeleton-json`, or the ground-truth files of
/// `../shared/data/gt`), or a glTF/GLB with a skin (joint names mapped to canonical names by
/// [`canonical_name`]). The joints may come in any order and form a forest (several roots, as a
/// glTF skin may): they are read parents first ([`Skeleton::parents_first`], stable, each root
/// kept; the weights following).
pub fn load_rig(path: &Path) -> Result<Rig> {
    load_rig_and_order(path).map(|(rig, _)| rig)
}

/// [`load_rig`], and for each joint of the rig's skeleton (parents first) its index in the
/// file's own joint list, so that what is written can keep the file's order.
pub fn load_rig_and_order(path: &Path) -> Result<(Rig, Vec<usize>)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (rig, remap) = match ext.as_str() {
        "json" => load_json_rig(path)?,
        "glb" | "gltf" => load_gltf_rig(path)?,
        "fbx" => load_fbx_rig(path)?,
        _ => {
            return Err(Error::parse(
                path,
                "unknown rig format (expected .json, .glb, .gltf or .fbx)",
            ))
        }
    };
    rig.skeleton.validate(path)?;
    Ok((rig, super::inverse_permutation(&remap)))
}

/// A rig JSON, its joints sorted parents first; also `remap` (file index → new index).
fn load_json_rig(path: &Path) -> Result<(Rig, Vec<usize>)> {
    let parse = |m: String| Error::parse(path, m);
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let r: RigJson =
        serde_json::from_slice(&bytes).map_err(|e| parse(format!("not a rig JSON: {e}")))?;
    if let (Some(v), Some(t)) = (&r.vertices, &r.triangles) {
        if let Some(bad) = t.iter().flatten().find(|&&i| i as usize >= v.len()) {
            return Err(parse(format!(
                "triangle index {bad} out of range ({} vertices)",
                v.len()
            )));
        }
    }
    let nv = r.vertices.as_ref().map_or(0, Vec::len);
    let weights = match r.weights {
        Some(map) if !map.is_empty() => {
            let mut w = vec![Vec::new(); nv];
            for (v, list) in map {
                let i: usize = v.parse().ok().filter(|&i| i < nv).ok_or_else(|| {
                    parse(format!(
                        "weights for vertex '{v}', which the file does not have ({nv} vertices)"
                    ))
                })?;
                if let Some((j, _)) = list.iter().find(|(j, _)| *j as usize >= r.joints.len()) {
                    return Err(parse(format!(
                        "vertex {i} is weighted to joint {j}, which does not exist ({} joints)",
                        r.joints.len()
                    )));
                }
                w[i] = list;
            }
            Some(w)
        }
        _ => None,
    };
    // Joints in any order (issue 19): sorted parents first, the weights' joint indices
    // following.
    let (skeleton, remap) = Skeleton { joints: r.joints }
        .parents_first()
        .map_err(parse)?;
    let weights = weights.map(|w| remap_weights(w, &remap));
    let poses = read_poses(path, r.poses, nv, &remap)?;
    let rig = Rig {
        skeleton,
        mesh: r.vertices.zip(r.triangles),
        bbox_max_dim: r.bbox_max_dim,
        weights,
        poses,
    };
    Ok((rig, remap))
}

/// `weights` with every joint index `j` replaced by `remap[j]`.
pub fn remap_weights(weights: Weights, remap: &[usize]) -> Weights {
    weights
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|(j, x)| (remap[j as usize] as u32, x))
                .collect()
        })
        .collect()
}

/// Reads a skinned glTF/GLB: the first skin's joints (world positions, sorted parents first,
/// each root kept), the mesh and its bounding box, and the skin's weights where its primitives
/// carry them; also `remap` (skin slot → new index).
fn load_gltf_rig(path: &Path) -> Result<(Rig, Vec<usize>)> {
    let parse = |m: String| Error::parse(path, m);
    let (doc, buffers) = crate::mesh::gltf_load::open(path)?;
    let skin = doc
        .skins()
        .next()
        .ok_or_else(|| parse("the file has no skin (no skeleton to evaluate)".into()))?;
    let tree = node_tree(&doc);
    let joint_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let joints = skin_joints(&doc, &tree, &joint_nodes);
    let (skeleton, remap) = Skeleton { joints }.parents_first().map_err(parse)?;
    let mesh = crate::mesh::Mesh::load(path)?;
    let weights = skin_weights(&doc, &buffers, &skin, &mesh, &remap, joint_nodes.len());
    Ok((skinned_mesh_rig(skeleton, mesh, weights), remap))
}

/// Reads an FBX's own skin ([`crate::mesh::Mesh::load_fbx_with_skin`]): its bones at their bind-pose
/// positions (sorted parents first), the mesh as the loader places it, and each vertex's
/// weights; also `remap` (bone slot → new index).
fn load_fbx_rig(path: &Path) -> Result<(Rig, Vec<usize>)> {
    let parse = |m: String| Error::parse(path, m);
    let (mesh, skin) = crate::mesh::Mesh::load_fbx_with_skin(path)?;
    let skin =
        skin.ok_or_else(|| parse("the file has no skin (no skeleton to evaluate)".into()))?;
    let joints = skin
        .bones
        .iter()
        .map(|(name, parent, position)| Joint {
            canonical: canonical_name(name).map(str::to_string),
            name: name.clone(),
            parent: *parent,
            position: *position,
        })
        .collect();
    let (skeleton, remap) = Skeleton { joints }.parents_first().map_err(parse)?;
    let weighted = skin.weights.iter().any(Option::is_some);
    let weights = weighted.then(|| {
        mesh.origins
            .iter()
            .map(|o| {
                skin.weights
                    .get(o.part as usize)
                    .and_then(Option::as_ref)
                    .and_then(|w| w.get(o.index as usize))
                    .map(|row| {
                        row.iter()
                            .map(|&(j, w)| (remap[j as usize] as u32, w))
                            .collect()
                    })
                    .unwrap_or_default()
            })
            .collect()
    });
    Ok((skinned_mesh_rig(skeleton, mesh, weights), remap))
}

/// The rig of a loaded mesh file (glTF, FBX): its skeleton, mesh, bounding box and weights;
/// no poses.
fn skinned_mesh_rig(skeleton: Skeleton, mesh: crate::mesh::Mesh, weights: Option<Weights>) -> Rig {
    let (lo, hi) = mesh.bounding_box();
    let dim = (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max);
    Rig {
        skeleton,
        mesh: Some((mesh.positions, mesh.triangles)),
        bbox_max_dim: Some(dim),
        weights,
        poses: Vec::new(),
    }
}

/// For a skin's joints (`joint_nodes`, in the skin's order) and every node's parent
/// (`node_parent`): for each joint of the skeleton [`load_rig`] reads from that skin (parents
/// first, each root kept), its slot in the skin. The animation writer and reader
/// (`motion::gltf_anim`) pair a rig's joints with the skin's through it. Fails on a cycle.
pub fn skin_order(
    joint_nodes: &[usize],
    node_parent: &[Option<usize>],
) -> std::result::Result<Vec<usize>, String> {
    let joints = joint_parents(joint_nodes, node_parent)
        .into_iter()
        .enumerate()
        .map(|(i, parent)| Joint {
            name: format!("skin joint {i}"),
            canonical: None,
            parent,
            position: [0.0; 3],
        })
        .collect();
    let (_, remap) = Skeleton { joints }.parents_first()?;
    Ok(super::inverse_permutation(&remap))
}

/// For each joint of a skin (`joint_nodes`), its nearest ancestor node that is a joint too, as
/// a slot in the skin (`None` for a root). A parent cycle among the nodes ends the walk.
fn joint_parents(joint_nodes: &[usize], node_parent: &[Option<usize>]) -> Vec<Option<usize>> {
    let slot: std::collections::HashMap<usize, usize> = joint_nodes
        .iter()
        .enumerate()
        .map(|(i, &nd)| (nd, i))
        .collect();
    joint_nodes
        .iter()
        .map(|&nd| {
            let mut up = node_parent.get(nd).copied().flatten();
            for _ in 0..node_parent.len() {
                match up {
                    Some(p) if slot.contains_key(&p) => return Some(slot[&p]),
                    Some(p) => up = node_parent.get(p).copied().flatten(),
                    None => return None,
                }
            }
            None
        })
        .collect()
}

/// The node hierarchy of a glTF document, as far as the scenes reach.
struct NodeTree {
    /// World transform of each node (`None` for one no scene reaches).
    world: Vec<Option<glam::Mat4>>,
    /// Parent of each node.
    parent: Vec<Option<usize>>,
}

/// World transforms and parents of every node reachable from the scenes (depth-first; a node
/// reached twice keeps its first transform).
fn node_tree(doc: &gltf::Document) -> NodeTree {
    let n = doc.nodes().len();
    let mut world = vec![None::<glam::Mat4>; n];
    let mut parent = vec![None::<usize>; n];
    let mut stack: Vec<(gltf::Node, glam::Mat4)> = doc
        .scenes()
        .flat_map(|s| s.nodes().collect::<Vec<_>>())
        .map(|nd| (nd, glam::Mat4::IDENTITY))
        .collect();
    while let Some((node, up)) = stack.pop() {
        if world[node.index()].is_some() {
            continue;
        }
        let m = up * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        world[node.index()] = Some(m);
        for c in node.children() {
            parent[c.index()] = Some(node.index());
            stack.push((c, m));
        }
    }
    NodeTree { world, parent }
}

/// A node's canonical joint name from its extras (`{"canonical": "left_upper_arm"}`, or null
/// for none, as [`crate::export`] writes it where the node's name does not say it): `None`
/// where the extras do not say, `Some(None)` for null or a name [`super::is_canonical`] does not
/// know.
fn extras_canonical(node: &gltf::Node<'_>) -> Option<Option<String>> {
    let raw = node.extras().as_ref()?;
    let v: serde_json::Value = serde_json::from_str(raw.get()).ok()?;
    let c = v.get("canonical")?;
    Some(
        c.as_str()
            .filter(|c| super::is_canonical(c))
            .map(str::to_string),
    )
}

/// The skin's joints, in the skin's order: node name, canonical name, world position (the
/// node's local transform where no scene reaches it), and as parent the nearest ancestor node
/// that is a joint too ([`joint_parents`]).
fn skin_joints(doc: &gltf::Document, tree: &NodeTree, joint_nodes: &[usize]) -> Vec<Joint> {
    let parents = joint_parents(joint_nodes, &tree.parent);
    joint_nodes
        .iter()
        .zip(parents)
        .map(|(&nd, parent)| {
            let node = doc.nodes().nth(nd).expect("joint node exists");
            let name = node.name().unwrap_or("").to_string();
            let m = tree.world[nd]
                .unwrap_or_else(|| glam::Mat4::from_cols_array_2d(&node.transform().matrix()));
            Joint {
                canonical: extras_canonical(&node)
                    .unwrap_or_else(|| canonical_name(&name).map(str::to_string)),
                name,
                parent,
                position: m.w_axis.truncate().to_array(),
            }
        })
        .collect()
}

/// Per vertex of `mesh` (the loader's order), the weights of the primitives skinned by `skin`
/// or by another skin over the same joints in the same order (JOINTS_0 / WEIGHTS_0, joint
/// indices through `remap`; a vertex of another part gets none), or `None` when no part has
/// them. `joint_count` is the skin's joint count. A multi-part character has a skin per part
/// node (each with its own inverse bind matrices, autorig's export among them): all of them
/// count.
fn skin_weights(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    skin: &gltf::Skin,
    mesh: &crate::mesh::Mesh,
    remap: &[usize],
    joint_count: usize,
) -> Option<Weights> {
    let per_part: Vec<Option<Weights>> = mesh
        .source
        .parts
        .iter()
        .map(|part| part_weights(doc, buffers, skin, part, remap, joint_count))
        .collect();
    per_part.iter().any(Option::is_some).then(|| {
        mesh.origins
            .iter()
            .map(|o| {
                per_part[o.part as usize]
                    .as_ref()
                    .map(|w| w[o.index as usize].clone())
                    .unwrap_or_default()
            })
            .collect()
    })
}

/// One part's weights, in its own vertex order: `None` unless its node is skinned by `skin` (or
/// by a skin over the same joint nodes in the same order) and its primitive has JOINTS_0 and
/// WEIGHTS_0 for every vertex. Keeps the positive weights of joints inside the skin
/// (`joint_count`), their indices mapped through `remap`.
fn part_weights(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    skin: &gltf::Skin,
    part: &crate::mesh::Part,
    remap: &[usize],
    joint_count: usize,
) -> Option<Weights> {
    let prim = part
        .node
        .and_then(|nd| doc.nodes().nth(nd))
        .filter(|nd| {
            nd.skin().is_some_and(|s| {
                s.index() == skin.index()
                    || s.joints()
                        .map(|j| j.index())
                        .eq(skin.joints().map(|j| j.index()))
            })
        })
        .zip(part.mesh.zip(part.primitive))
        .and_then(|(_, (m, p))| doc.meshes().nth(m)?.primitives().nth(p));
    prim.and_then(|prim| {
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let js: Vec<[u16; 4]> = reader.read_joints(0)?.into_u16().collect();
        let ws: Vec<[f32; 4]> = reader.read_weights(0)?.into_f32().collect();
        (js.len() == part.vertices && ws.len() == part.vertices).then(|| {
            js.iter()
                .zip(&ws)
                .map(|(j, w)| {
                    (0..4)
                        .filter(|&k| w[k] > 0.0 && (j[k] as usize) < joint_count)
                        .map(|k| (remap[j[k] as usize] as u32, w[k]))
                        .collect()
                })
                .collect()
        })
    })
}

/// The canonical name of a joint name from common conventions: autorig's own (`left_upper_arm`),
/// VRM (`leftUpperArm`), Mixamo (`mixamorig:LeftForeArm`). `None` when it is none of them.
pub fn canonical_name(name: &str) -> Option<&'static str> {
    let base = name.rsplit([':', '|']).next().unwrap_or(name);
    let key: String = base
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect::<String>()
        .to_ascii_lowercase();
    if let Some(c) = super::canonical_names().find(|c| c.replace('_', "") == key) {
        return Some(c);
    }
    const MIXAMO: [(&str, &str); 19] = [
        ("spine1", "chest"),
        ("leftshoulder", "left_shoulder"),
        ("leftarm", "left_upper_arm"),
        ("leftforearm", "left_lower_arm"),
        ("lefthand", "left_hand"),
        ("rightshoulder", "right_shoulder"),
        ("rightarm", "right_upper_arm"),
        ("rightforearm", "right_lower_arm"),
        ("righthand", "right_hand"),
        ("leftupleg", "left_upper_leg"),
        ("leftleg", "left_lower_leg"),
        ("leftfoot", "left_foot"),
        ("lefttoebase", "left_toes"),
        ("rightupleg", "right_upper_leg"),
        ("rightleg", "right_lower_leg"),
        ("rightfoot", "right_foot"),
        ("righttoebase", "right_toes"),
        ("hips", "hips"),
        ("head", "head"),
    ];
    MIXAMO.iter().find(|(k, _)| *k == key).map(|(_, c)| *c)
}

/// One canonical joint's error.
#[derive(Clone, Debug, serde::Serialize)]
pub struct NamedError {
    /// Canonical name.
    pub name: String,
    /// |predicted − reference| / normalising length.
    pub error: f64,
}

/// The scores of a skeleton against a reference.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Scores {
    /// Joints in the prediction and in the reference.
    pub predicted_joints: usize,
    /// Joints in the reference.
    pub reference_joints: usize,
    /// The normalising length (reference bounding-box maximum dimension).
    pub bbox_max_dim: f64,
    /// RigNet's joint-to-joint Chamfer distance.
    pub cd_j2j: f64,
    /// Joint-to-bone Chamfer distance.
    pub cd_j2b: f64,
    /// Bone-to-bone Chamfer distance.
    pub cd_b2b: f64,
    /// Per canonical joint present in both.
    pub named: Vec<NamedError>,
    /// Mean of `named` (NaN when no names match).
    pub named_mean: f64,
    /// Largest of `named`.
    pub named_max: f64,
    /// Canonical names of the reference missing from the prediction.
    pub missing: Vec<String>,
    /// Fraction of predicted joints inside the reference mesh (None without a mesh).
    pub inside_fraction: Option<f64>,
    /// Skinning scores, when both rigs have weights and meshes ([`evaluate_rigs`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skin: Option<SkinScores>,
}

/// How close predicted skinning weights are to the reference's.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SkinScores {
    /// How joints were matched: `"name"` when the two skeletons have the same joint names
    /// (a rig made with `--skeleton`), else `"canonical"`: every joint's weight goes to its
    /// nearest ancestor-or-self with a canonical name, and those are compared.
    pub matched_by: String,
    /// Reference vertices compared (each with the nearest predicted vertex).
    pub vertices: usize,
    /// Farthest vertex correspondence, divided by the normalising length (0 on the same mesh).
    pub max_vertex_offset: f64,
    /// Mean over vertices of Σ_joints |w_pred − w_ref| (0 = identical, 2 = disjoint).
    pub l1_mean: f64,
    /// Largest |w_pred − w_ref| of any vertex and joint (group): the per-entry difference
    /// between two backends' rigs of one mesh.
    pub max_abs_diff: f64,
    /// Influence precision: of the (vertex, joint) pairs with predicted weight ≥ `threshold`,
    /// the fraction that also have reference weight ≥ `threshold`.
    pub precision: f64,
    /// Influence recall: of the reference pairs ≥ `threshold`, the fraction predicted.
    pub recall: f64,
    /// The influence threshold.
    pub threshold: f64,
    /// Each joint's (or canonical group's) share of `l1_mean`, largest first.
    pub l1_by_joint: Vec<(String, f64)>,
    /// Of the reference vertices, the fraction whose strongest predicted joint is on the same
    /// body part (head, torso, either arm, either leg: [`body_part`]) as their strongest
    /// reference joint (issue 19: no vertex weighted by a bone of another body part).
    pub part_agreement: f64,
    /// Where the body parts disagree: (the artist's part, ours, share of the reference
    /// vertices), largest first; an unweighted vertex counts as ours `"none"`.
    pub part_disagreement: Vec<(String, String, f64)>,
    /// The deformation error in the reference's poses ([`super::deformation`]), when the
    /// reference has poses and every weighted predicted joint has a partner.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deformation: Option<Deformation>,
    /// Why there is no deformation error, when there is none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deformation_absent: Option<String>,
}

/// Weight below which a joint does not count as an influence in [`SkinScores`].
pub const INFLUENCE_THRESHOLD: f64 = 0.01;

/// [`evaluate`] plus the skinning scores when both rigs carry weights and meshes.
pub fn evaluate_rigs(pred: &Rig, reference: &Rig) -> Scores {
    let mut s = evaluate(&pred.skeleton, reference);
    s.skin = skin_scores(pred, reference, s.bbox_max_dim);
    s
}

/// Per joint, the group it is compared in: its own index when matching by name, else its nearest
/// canonical ancestor-or-self (`groups` names them).
fn joint_groups(sk: &Skeleton, by_name: bool, groups: &mut Vec<String>) -> Vec<usize> {
    let id = |g: &str, groups: &mut Vec<String>| match groups.iter().position(|x| x == g) {
        Some(i) => i,
        None => {
            groups.push(g.to_string());
            groups.len() - 1
        }
    };
    (0..sk.joints.len())
        .map(|i| {
            if by_name {
                return id(&sk.joints[i].name, groups);
            }
            let mut k = Some(i);
            while let Some(j) = k {
                if let Some(c) = &sk.joints[j].canonical {
                    return id(c, groups);
                }
                k = sk.joints[j].parent;
            }
            id("(no canonical ancestor)", groups)
        })
        .collect()
}

/// The body part of a canonical joint: `head`, `torso` (hips, spine, chest, neck, the
/// shoulders), `left arm` / `right arm` (upper and lower arm, hand), `left leg` / `right leg`
/// (upper and lower leg, foot, toes). A joint without a canonical ancestor-or-self (an armature
/// root above the hips) counts as torso.
pub fn body_part(canonical: Option<&str>) -> &'static str {
    let Some(c) = canonical else { return "torso" };
    let arm = super::is_arm(c);
    match c {
        "head" => "head",
        _ if c.ends_with("shoulder") => "torso",
        _ if c.starts_with("left_") => {
            if arm {
                "left arm"
            } else {
                "left leg"
            }
        }
        _ if c.starts_with("right_") => {
            if arm {
                "right arm"
            } else {
                "right leg"
            }
        }
        _ => "torso",
    }
}

/// [`body_part`] of joint `j` of `sk`: that of its nearest canonical ancestor-or-self.
fn joint_body_part(sk: &Skeleton, j: usize) -> &'static str {
    let mut k = Some(j);
    while let Some(i) = k {
        if let Some(c) = &sk.joints[i].canonical {
            return body_part(Some(c));
        }
        k = sk.joints[i].parent;
    }
    body_part(None)
}

fn skin_scores(pred: &Rig, reference: &Rig, dim: f64) -> Option<SkinScores> {
    let (pw, rw) = (pred.weights.as_ref()?, reference.weights.as_ref()?);
    let (pv, rv) = (&pred.mesh.as_ref()?.0, &reference.mesh.as_ref()?.0);
    if pw.len() != pv.len() || rw.len() != rv.len() || pv.is_empty() || rv.is_empty() {
        return None;
    }
    fn names(s: &Skeleton) -> Vec<&str> {
        let mut v: Vec<&str> = s.joints.iter().map(|j| j.name.as_str()).collect();
        v.sort_unstable();
        v
    }
    let by_name = names(&pred.skeleton) == names(&reference.skeleton);
    let has_canonical = |s: &Skeleton| s.joints.iter().any(|j| j.canonical.is_some());
    let comparable =
        by_name || (has_canonical(&pred.skeleton) && has_canonical(&reference.skeleton));
    if !comparable {
        return None;
    }
    let mut groups = Vec::new();
    let gp = joint_groups(&pred.skeleton, by_name, &mut groups);
    let gr = joint_groups(&reference.skeleton, by_name, &mut groups);
    // Each group's body part: the reference joints' where the group has one, else (a
    // predicted canonical group the reference lacks) its own.
    let mut group_part: Vec<&'static str> = groups
        .iter()
        .map(|g| body_part(Some(g.as_str()).filter(|g| super::is_canonical(g))))
        .collect();
    for (j, &g) in gr.iter().enumerate() {
        group_part[g] = joint_body_part(&reference.skeleton, j);
    }
    let mut same_part = 0usize;
    let mut confused: std::collections::BTreeMap<(&str, &str), usize> = Default::default();
    let near = nearest_vertices(rv, pv);
    let norm = if dim > 0.0 { dim } else { 1.0 };
    let (mut l1, mut offset, mut worst) = (0.0, 0f64, 0f64);
    let (mut both, mut npred, mut nref) = (0usize, 0usize, 0usize);
    let t = INFLUENCE_THRESHOLD;
    let mut by_group = vec![0f64; groups.len()];
    let mut a = vec![0f64; groups.len()];
    let mut b = vec![0f64; groups.len()];
    for (r, &p) in near.iter().enumerate() {
        offset = offset.max(dist(rv[r], pv[p]) / norm);
        a.iter_mut().for_each(|x| *x = 0.0);
        b.iter_mut().for_each(|x| *x = 0.0);
        for &(j, w) in &pw[p] {
            a[gp[j as usize]] += w as f64;
        }
        for &(j, w) in &rw[r] {
            b[gr[j as usize]] += w as f64;
        }
        // An unweighted vertex agrees with nothing.
        let strongest = |w: &[f64]| {
            (0..w.len())
                .max_by(|&i, &k| w[i].total_cmp(&w[k]))
                .filter(|&i| w[i] > 0.0)
        };
        match (strongest(&a), strongest(&b)) {
            (Some(x), Some(y)) if group_part[x] == group_part[y] => same_part += 1,
            (x, Some(y)) => {
                *confused
                    .entry((group_part[y], x.map_or("none", |x| group_part[x])))
                    .or_default() += 1
            }
            _ => {}
        }
        for (g, (x, y)) in a.iter().zip(&b).enumerate() {
            l1 += (x - y).abs();
            worst = worst.max((x - y).abs());
            by_group[g] += (x - y).abs();
            npred += (*x >= t) as usize;
            nref += (*y >= t) as usize;
            both += (*x >= t && *y >= t) as usize;
        }
    }
    let ratio = |k: usize, n: usize| if n > 0 { k as f64 / n as f64 } else { 1.0 };
    let deformed = super::deformation::deformation(pred, reference, &near, dim, by_name);
    Some(SkinScores {
        matched_by: if by_name { "name" } else { "canonical" }.into(),
        vertices: rv.len(),
        max_vertex_offset: offset,
        l1_mean: l1 / rv.len() as f64,
        max_abs_diff: worst,
        precision: ratio(both, npred),
        recall: ratio(both, nref),
        threshold: t,
        l1_by_joint: {
            let mut v: Vec<(String, f64)> = groups
                .iter()
                .zip(&by_group)
                .map(|(g, &x)| (g.clone(), x / rv.len() as f64))
                .collect();
            v.sort_by(|a, b| b.1.total_cmp(&a.1));
            v
        },
        part_agreement: same_part as f64 / rv.len() as f64,
        part_disagreement: {
            let mut v: Vec<(String, String, f64)> = confused
                .into_iter()
                .map(|((r, p), k)| (r.into(), p.into(), k as f64 / rv.len() as f64))
                .collect();
            v.sort_by(|a, b| b.2.total_cmp(&a.2));
            v
        },
        deformation_absent: deformed.as_ref().err().cloned(),
        deformation: deformed.ok(),
    })
}

/// For every point of `from`, the index of the nearest point of `to` (a uniform grid over `to`;
/// identical meshes map to themselves).
pub fn nearest_vertices(from: &[[f32; 3]], to: &[[f32; 3]]) -> Vec<usize> {
    if from.len() == to.len() && from.iter().zip(to).all(|(a, b)| a == b) {
        return (0..from.len()).collect();
    }
    let (lo, hi) = crate::mesh::bounding_box(to);
    let extent = (0..3)
        .map(|a| (hi[a] - lo[a]) as f64)
        .fold(0.0, f64::max)
        .max(1e-30);
    let cells = (to.len() as f64).cbrt().ceil().clamp(1.0, 256.0) as i64;
    let h = extent / cells as f64;
    let key = |p: [f32; 3]| -> [i64; 3] {
        [0, 1, 2].map(|a| (((p[a] - lo[a]) as f64 / h).floor() as i64).clamp(0, cells - 1))
    };
    let mut grid: std::collections::HashMap<[i64; 3], Vec<usize>> = Default::default();
    for (i, &p) in to.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    from.iter()
        .map(|&p| {
            let c = key(p);
            let (mut best, mut bd) = (0usize, f64::INFINITY);
            for ring in 0..=cells {
                // Everything within `ring - 1` cells has been seen; stop once the best found
                // is nearer than any unseen cell can be.
                if bd.is_finite() && bd <= ((ring - 1).max(0) as f64 * h).powi(2) {
                    break;
                }
                for dx in -ring..=ring {
                    for dy in -ring..=ring {
                        for dz in -ring..=ring {
                            if dx.abs().max(dy.abs()).max(dz.abs()) != ring {
                                continue;
                            }
                            let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                                continue;
                            };
                            for &i in list {
                                let d = dist(p, to[i]).powi(2);
                                if d < bd {
                                    (best, bd) = (i, d);
                                }
                            }
                        }
                    }
                }
            }
            best
        })
        .collect()
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f64 {
    (0..3)
        .map(|i| (a[i] as f64 - b[i] as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Distance from `p` to the segment [a, b].
pub fn point_segment(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> f64 {
    let (p, a, b) = (
        glam::DVec3::from(p.map(f64::from)),
        glam::DVec3::from(a.map(f64::from)),
        glam::DVec3::from(b.map(f64::from)),
    );
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + t * ab - p).length()
}

fn mean_min<T>(from: &[T], d: impl Fn(&T) -> f64) -> f64 {
    if from.is_empty() {
        return f64::NAN;
    }
    from.iter().map(d).sum::<f64>() / from.len() as f64
}

fn to_bones(s: &Skeleton) -> Vec<([f32; 3], [f32; 3])> {
    let b = s.bones();
    if b.is_empty() {
        // A single joint: a degenerate bone, so that distances to it are defined.
        s.joints.iter().map(|j| (j.position, j.position)).collect()
    } else {
        b
    }
}

fn samples(bones: &[([f32; 3], [f32; 3])], step: f64) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    for &(a, b) in bones {
        let n = ((dist(a, b) / step).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f32 / n as f32;
            out.push(std::array::from_fn(|c| a[c] + t * (b[c] - a[c])));
        }
    }
    out
}

/// Generalised winding number of the closed-or-not triangle set at `p` (1 inside a closed,
/// outward-oriented surface, 0 outside).
pub fn winding_number(p: [f32; 3], positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> f64 {
    let p = glam::DVec3::from(p.map(f64::from));
    let mut total = 0.0;
    for t in triangles {
        let [a, b, c] = t.map(|i| glam::DVec3::from(positions[i as usize].map(f64::from)) - p);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        total += 2.0 * num.atan2(den);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// Scores `pred` against `reference` (see the module docs).
pub fn evaluate(pred: &Skeleton, reference: &Rig) -> Scores {
    let r = &reference.skeleton;
    let dim = reference.bbox_max_dim.unwrap_or_else(|| {
        let pts: Vec<[f32; 3]> = match &reference.mesh {
            Some((v, _)) => v.clone(),
            None => r.joints.iter().map(|j| j.position).collect(),
        };
        let (lo, hi) = crate::mesh::bounding_box(&pts);
        (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max)
    });
    let norm = if dim > 0.0 { dim } else { 1.0 };
    let pj: Vec<[f32; 3]> = pred.joints.iter().map(|j| j.position).collect();
    let rj: Vec<[f32; 3]> = r.joints.iter().map(|j| j.position).collect();
    let (pb, rb) = (to_bones(pred), to_bones(r));
    let nearest_joint = |set: &[[f32; 3]]| {
        let set = set.to_vec();
        move |p: &[f32; 3]| {
            set.iter()
                .map(|&q| dist(*p, q))
                .fold(f64::INFINITY, f64::min)
        }
    };
    let nearest_bone = |set: &[([f32; 3], [f32; 3])]| {
        let set = set.to_vec();
        move |p: &[f32; 3]| {
            set.iter()
                .map(|&(a, b)| point_segment(*p, a, b))
                .fold(f64::INFINITY, f64::min)
        }
    };
    let cd_j2j = 0.5 * (mean_min(&pj, nearest_joint(&rj)) + mean_min(&rj, nearest_joint(&pj)));
    let cd_j2b = 0.5 * (mean_min(&pj, nearest_bone(&rb)) + mean_min(&rj, nearest_bone(&pb)));
    let step = norm / 200.0;
    let (ps, rs) = (samples(&pb, step), samples(&rb, step));
    let cd_b2b = 0.5 * (mean_min(&ps, nearest_bone(&rb)) + mean_min(&rs, nearest_bone(&pb)));
    let mut named = Vec::new();
    let mut missing = Vec::new();
    for j in &r.joints {
        let Some(c) = &j.canonical else { continue };
        match pred.canonical(c) {
            Some(q) => named.push(NamedError {
                name: c.clone(),
                error: dist(q.position, j.position) / norm,
            }),
            None => missing.push(c.clone()),
        }
    }
    let named_mean = if named.is_empty() {
        f64::NAN
    } else {
        named.iter().map(|e| e.error).sum::<f64>() / named.len() as f64
    };
    let named_max = named.iter().map(|e| e.error).fold(f64::NAN, f64::max);
    let inside_fraction = reference.mesh.as_ref().map(|(v, t)| {
        let inside = pj
            .iter()
            .filter(|&&p| winding_number(p, v, t) > 0.5)
            .count();
        inside as f64 / pj.len().max(1) as f64
    });
    Scores {
        predicted_joints: pj.len(),
        reference_joints: rj.len(),
        bbox_max_dim: dim,
        cd_j2j: cd_j2j / norm,
        cd_j2b: cd_j2b / norm,
        cd_b2b: cd_b2b / norm,
        named,
        named_mean,
        named_max,
        missing,
        inside_fraction,
        skin: None,
    }
}
