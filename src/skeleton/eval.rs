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
//! Besides: the error of every canonical joint present in both, and the fraction of predicted
//! joints inside the reference mesh (generalised winding number > ½, which tolerates the holes
//! and separate parts of real characters).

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
}

#[derive(serde::Deserialize)]
struct RigJson {
    joints: Vec<Joint>,
    #[serde(default)]
    vertices: Option<Vec<[f32; 3]>>,
    #[serde(default)]
    triangles: Option<Vec<[u32; 3]>>,
    #[serde(default)]
    bbox_max_dim: Option<f64>,
}

/// Reads a rig: a skeleton JSON (`autorig rig --skeleton-json`, or the ground-truth files of
/// `../shared/data/gt`), or a glTF/GLB with a skin (joint names mapped to canonical names by
/// [`canonical_name`]).
pub fn load_rig(path: &Path) -> Result<Rig> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let parse = |m: String| Error::Parse {
        path: path.to_path_buf(),
        message: m,
    };
    let rig = match ext.as_str() {
        "json" => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
            let r: RigJson = serde_json::from_slice(&bytes)
                .map_err(|e| parse(format!("not a rig JSON: {e}")))?;
            if let (Some(v), Some(t)) = (&r.vertices, &r.triangles) {
                if let Some(bad) = t.iter().flatten().find(|&&i| i as usize >= v.len()) {
                    return Err(parse(format!(
                        "triangle index {bad} out of range ({} vertices)",
                        v.len()
                    )));
                }
            }
            Rig {
                skeleton: Skeleton { joints: r.joints },
                mesh: r.vertices.zip(r.triangles),
                bbox_max_dim: r.bbox_max_dim,
            }
        }
        "glb" | "gltf" => load_gltf_rig(path)?,
        _ => {
            return Err(parse(
                "unknown rig format (expected .json, .glb or .gltf)".into(),
            ))
        }
    };
    rig.skeleton.validate(path)?;
    Ok(rig)
}

fn load_gltf_rig(path: &Path) -> Result<Rig> {
    let parse = |m: String| Error::Parse {
        path: path.to_path_buf(),
        message: m,
    };
    let (doc, _buffers, _) =
        gltf::import(path).map_err(|e| parse(format!("cannot read glTF: {e}")))?;
    let skin = doc
        .skins()
        .next()
        .ok_or_else(|| parse("the file has no skin (no skeleton to evaluate)".into()))?;
    // World transforms of every node reachable from the scenes.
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
    let joint_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let slot: std::collections::HashMap<usize, usize> = joint_nodes
        .iter()
        .enumerate()
        .map(|(i, &nd)| (nd, i))
        .collect();
    let mut joints: Vec<Joint> = joint_nodes
        .iter()
        .map(|&nd| {
            let node = doc.nodes().nth(nd).expect("joint node exists");
            let name = node.name().unwrap_or("").to_string();
            let m = world[nd]
                .unwrap_or_else(|| glam::Mat4::from_cols_array_2d(&node.transform().matrix()));
            let mut up = parent[nd];
            while let Some(p) = up {
                if slot.contains_key(&p) {
                    break;
                }
                up = parent[p];
            }
            Joint {
                canonical: canonical_name(&name).map(str::to_string),
                name,
                parent: up.map(|p| slot[&p]),
                position: m.w_axis.truncate().to_array(),
            }
        })
        .collect();
    // Order parents before children (glTF does not require it).
    let order =
        topological(&joints).ok_or_else(|| parse("the skin's joints form a cycle".into()))?;
    let remap: Vec<usize> = {
        let mut r = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            r[old] = new;
        }
        r
    };
    joints = order
        .iter()
        .map(|&old| {
            let mut j = joints[old].clone();
            j.parent = j.parent.map(|p| remap[p]);
            j
        })
        .collect();
    // Several roots (a skin without a common parent): keep the first, hang the others on it.
    let mut seen_root = false;
    for j in joints.iter_mut() {
        if j.parent.is_none() {
            if seen_root {
                j.parent = Some(0);
            }
            seen_root = true;
        }
    }
    let mesh = crate::mesh::Mesh::load(path)?;
    let (lo, hi) = mesh.bounding_box();
    let dim = (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max);
    Ok(Rig {
        skeleton: Skeleton { joints },
        mesh: Some((mesh.positions, mesh.triangles)),
        bbox_max_dim: Some(dim),
    })
}

fn topological(joints: &[Joint]) -> Option<Vec<usize>> {
    let n = joints.len();
    let mut children = vec![Vec::new(); n];
    let mut roots = Vec::new();
    for (i, j) in joints.iter().enumerate() {
        match j.parent {
            Some(p) => children[p].push(i),
            None => roots.push(i),
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut stack: Vec<usize> = roots.into_iter().rev().collect();
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
        if order.len() > n {
            return None;
        }
    }
    (order.len() == n).then_some(order)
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
    if let Some(c) = super::CANONICAL.iter().find(|c| c.replace('_', "") == key) {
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
    }
}
