//! Adds a retargeted [`Motion`] to a rigged `.glb` as a glTF animation: one sampler per joint
//! rotation (LINEAR, quaternions) and one for the root's translation, on the nodes of the file's
//! first skin. Everything else in the file (materials, textures, other animations) is kept.

use super::retarget::Motion;
use crate::error::{Error, Result};
use serde_json::{json, Value};
use std::path::Path;

/// The JSON and BIN chunks of a GLB.
fn split(bytes: &[u8], path: &Path) -> Result<(Value, Vec<u8>)> {
    let bad = |m: &str| Error::parse(path, format!("not a GLB this tool can animate: {m}"));
    if bytes.len() < 20 || &bytes[..4] != b"glTF" {
        return Err(bad("no GLB header"));
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    let jlen = u32_at(12);
    if &bytes[16..20] != b"JSON" || 20 + jlen > bytes.len() {
        return Err(bad("no JSON chunk"));
    }
    let json: Value =
        serde_json::from_slice(&bytes[20..20 + jlen]).map_err(|e| bad(&e.to_string()))?;
    let mut bin = Vec::new();
    let at = 20 + jlen;
    if at + 8 <= bytes.len() {
        let blen = u32_at(at);
        if &bytes[at + 4..at + 8] == b"BIN\0" && at + 8 + blen <= bytes.len() {
            bin = bytes[at + 8..at + 8 + blen].to_vec();
        }
    }
    Ok((json, bin))
}

fn join(mut json: Value, mut bin: Vec<u8>) -> Vec<u8> {
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    if let Some(b) = json["buffers"].get_mut(0) {
        b["byteLength"] = json!(bin.len());
    }
    let mut j = serde_json::to_vec(&json).expect("JSON");
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

/// Appends `data` to `bin` as a new buffer view and accessor; returns the accessor index.
fn push_accessor(
    json: &mut Value,
    bin: &mut Vec<u8>,
    data: &[f32],
    kind: &str,
    count: usize,
    minmax: Option<(f32, f32)>,
) -> usize {
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let offset = bin.len();
    for x in data {
        bin.extend(x.to_le_bytes());
    }
    let views = json["bufferViews"].as_array_mut().expect("bufferViews");
    views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len() * 4}));
    let view = views.len() - 1;
    let mut acc = json!({"bufferView": view, "componentType": 5126, "count": count, "type": kind});
    if let Some((lo, hi)) = minmax {
        acc["min"] = json!([lo]);
        acc["max"] = json!([hi]);
    }
    let accs = json["accessors"].as_array_mut().expect("accessors");
    accs.push(acc);
    accs.len() - 1
}

/// Every node's parent in a glTF JSON (`None` for a node no other node lists as a child).
fn node_parents(json: &Value) -> Vec<Option<usize>> {
    let nodes = json["nodes"].as_array().map_or(&[][..], Vec::as_slice);
    let mut parent = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in n["children"].as_array().into_iter().flatten() {
            if let Some(p) = c.as_u64().and_then(|c| parent.get_mut(c as usize)) {
                *p = Some(i);
            }
        }
    }
    parent
}

/// `glb` with `motion` added as an animation called `name` on its first skin's joint nodes
/// (which must be the rig's joints, carrying translations only — as `autorig rig` writes
/// them). The motion's joints are in the order `load_rig` reads the skin (parents first,
/// [`crate::skeleton::eval::skin_order`]), which need not be the skin's own.
pub fn add_animation(glb: &[u8], path: &Path, motion: &Motion, name: &str) -> Result<Vec<u8>> {
    let (mut json, mut bin) = split(glb, path)?;
    let bad = |m: String| Error::parse(path, m);
    let slots: Vec<usize> = json["skins"][0]["joints"]
        .as_array()
        .ok_or_else(|| bad("the file has no skin to animate (rig it first)".into()))?
        .iter()
        .map(|v| v.as_u64().unwrap_or(u64::MAX) as usize)
        .collect();
    let order = crate::skeleton::eval::skin_order(&slots, &node_parents(&json)).map_err(bad)?;
    // The joint nodes in the rig's order: joints[0] is the root the translation moves.
    let joints: Vec<usize> = order.iter().map(|&k| slots[k]).collect();
    let n = motion.local.first().map_or(0, Vec::len);
    if joints.len() != n {
        return Err(bad(format!(
            "its skin has {} joints, the motion {n}",
            joints.len()
        )));
    }
    for &nd in &joints {
        let node = &json["nodes"][nd];
        if node.is_null() {
            return Err(bad(format!("skin joint node {nd} does not exist")));
        }
        if node.get("rotation").is_some()
            || node.get("scale").is_some()
            || node.get("matrix").is_some()
        {
            return Err(bad(format!(
                "joint node {nd} has a rest rotation or scale; animate takes rigs written by autorig"
            )));
        }
    }
    if json["bufferViews"].is_null() {
        json["bufferViews"] = json!([]);
    }
    if json["accessors"].is_null() {
        json["accessors"] = json!([]);
    }
    if json["buffers"].as_array().is_none_or(|b| b.is_empty()) {
        json["buffers"] = json!([{"byteLength": 0}]);
    }
    let frames = motion.times.len();
    let times: Vec<f32> = motion.times.iter().map(|&t| t as f32).collect();
    let t_acc = push_accessor(
        &mut json,
        &mut bin,
        &times,
        "SCALAR",
        frames,
        Some((times[0], *times.last().unwrap())),
    );
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    for (j, &nd) in joints.iter().enumerate() {
        let q: Vec<f32> = motion
            .local
            .iter()
            .flat_map(|f| {
                let r = f[j];
                [r.x as f32, r.y as f32, r.z as f32, r.w as f32]
            })
            .collect();
        let a = push_accessor(&mut json, &mut bin, &q, "VEC4", frames, None);
        samplers.push(json!({"input": t_acc, "output": a, "interpolation": "LINEAR"}));
        channels.push(
            json!({"sampler": samplers.len() - 1, "target": {"node": nd, "path": "rotation"}}),
        );
    }
    let root: Vec<f32> = motion
        .root
        .iter()
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let a = push_accessor(&mut json, &mut bin, &root, "VEC3", frames, None);
    samplers.push(json!({"input": t_acc, "output": a, "interpolation": "LINEAR"}));
    channels.push(json!({"sampler": samplers.len() - 1, "target": {"node": joints[0], "path": "translation"}}));
    if !json["animations"].is_array() {
        json["animations"] = json!([]);
    }
    json["animations"]
        .as_array_mut()
        .expect("animations")
        .push(json!({"name": name, "samplers": samplers, "channels": channels}));
    Ok(join(json, bin))
}

/// The pose stored at keyframe `frame` of the file's last animation: every skin joint's local
/// rotation (identity where the animation has none), in the order `load_rig` reads the skin
/// (parents first, [`crate::skeleton::eval::skin_order`]), and the root joint's translation
/// (`None` when not animated); also the number of keyframes.
pub fn read_pose(
    path: &Path,
    frame: usize,
) -> Result<(Vec<glam::DQuat>, Option<glam::DVec3>, usize)> {
    let (doc, buffers) = crate::mesh::gltf_load::open(path)?;
    let bad = |m: String| Error::parse(path, m);
    let skin = doc
        .skins()
        .next()
        .ok_or_else(|| bad("the file has no skin".into()))?;
    let slots: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let mut node_parent = vec![None; doc.nodes().len()];
    for n in doc.nodes() {
        for c in n.children() {
            node_parent[c.index()] = Some(n.index());
        }
    }
    let order = crate::skeleton::eval::skin_order(&slots, &node_parent).map_err(bad)?;
    let joints: Vec<usize> = order.iter().map(|&k| slots[k]).collect();
    let anim = doc
        .animations()
        .last()
        .ok_or_else(|| bad("the file has no animation (see `autorig animate`)".into()))?;
    let mut local = vec![glam::DQuat::IDENTITY; joints.len()];
    let mut root = None;
    let mut frames = 0usize;
    for ch in anim.channels() {
        let node = ch.target().node().index();
        let reader = ch.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let count = reader.read_inputs().map_or(0, |i| i.count());
        frames = frames.max(count);
        let Some(slot) = joints.iter().position(|&j| j == node) else {
            continue;
        };
        if frame >= count {
            return Err(Error::argument(format!(
                "--frame {frame}: the animation has {count} keyframes"
            )));
        }
        match reader.read_outputs() {
            Some(gltf::animation::util::ReadOutputs::Rotations(r)) => {
                if let Some(q) = r.into_f32().nth(frame) {
                    local[slot] =
                        glam::DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64)
                            .normalize();
                }
            }
            Some(gltf::animation::util::ReadOutputs::Translations(mut t)) if slot == 0 => {
                root = t.nth(frame).map(|p| glam::DVec3::from(p.map(f64::from)));
            }
            _ => {}
        }
    }
    Ok((local, root, frames))
}

/// Poses a rig: joint world rotations from `local` down the tree, the root (joint 0) at `root`
/// (or its bind position; a forest's other roots stay at theirs), and the mesh by linear blend skinning. Returns the posed vertices and the
/// skeleton with posed joint positions.
pub fn pose(
    positions: &[[f32; 3]],
    skeleton: &crate::skeleton::Skeleton,
    weights: &[Vec<(u32, f32)>],
    local: &[glam::DQuat],
    root: Option<glam::DVec3>,
) -> (Vec<[f32; 3]>, crate::skeleton::Skeleton) {
    use glam::{DMat3, DVec3};
    let n = skeleton.joints.len();
    let bind = skeleton.positions_f64();
    let mut world = vec![DMat3::IDENTITY; n];
    let mut at = vec![DVec3::ZERO; n];
    for j in 0..n {
        let l = DMat3::from_quat(local.get(j).copied().unwrap_or_default());
        match skeleton.joints[j].parent {
            Some(p) if p < j => {
                world[j] = world[p] * l;
                at[j] = at[p] + world[p] * (bind[j] - bind[p]);
            }
            _ => {
                world[j] = l;
                at[j] = root.filter(|_| j == 0).unwrap_or(bind[j]);
            }
        }
    }
    let verts = positions
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let p = DVec3::from(p.map(f64::from));
            let ws = weights.get(v).map_or(&[][..], |w| &w[..]);
            let total: f64 = ws.iter().map(|&(_, w)| w as f64).sum();
            if total <= 0.0 {
                return p.as_vec3().to_array();
            }
            let mut o = DVec3::ZERO;
            for &(j, w) in ws {
                let j = (j as usize).min(n - 1);
                o += w as f64 * (at[j] + world[j] * (p - bind[j]));
            }
            (o / total).as_vec3().to_array()
        })
        .collect();
    let mut posed = skeleton.clone();
    for (j, p) in posed.joints.iter_mut().zip(&at) {
        j.position = p.as_vec3().to_array();
    }
    (verts, posed)
}
