//! glTF 2.0 binary (`.glb`) output: the cleaned mesh, the skeleton as a node hierarchy (joint
//! nodes with local translations, parents first) and, with weights, a glTF skin.
//!
//! Layout: one buffer holding positions (VEC3 f32, with the min/max glTF requires), indices
//! (u32) and, when skinned, JOINTS_0 (VEC4 u16), WEIGHTS_0 (VEC4 f32, each row summing to 1) and
//! the inverse bind matrices (MAT4 f32: the joints carry translations only, so each is a
//! translation by minus the joint's bind position); one mesh with one triangle primitive under
//! a root node "body" (with the skin); the joint tree under its root node; both in scene 0.
//! Positions are written in the input's own space and units (glTF says metres; an OBJ in
//! decimetres stays in decimetres, and the report says so).

use crate::skeleton::Skeleton;
use serde_json::json;

/// Joint names written to the file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Names {
    /// VRM humanoid bone names (`hips`, `leftUpperArm`, ...) for canonical joints.
    #[default]
    Vrm,
    /// Mixamo's (`mixamorig:Hips`, `mixamorig:LeftArm`, ...) for canonical joints.
    Mixamo,
    /// The skeleton's own joint names, unchanged.
    Source,
}

/// The name of a canonical joint in a naming convention (`Source` keeps `fallback`).
pub fn joint_name(canonical: Option<&str>, fallback: &str, names: Names) -> String {
    let Some(c) = canonical else {
        return fallback.to_string();
    };
    match names {
        Names::Source => fallback.to_string(),
        Names::Vrm => {
            let mut out = String::new();
            let mut up = false;
            for ch in c.chars() {
                if ch == '_' {
                    up = true;
                } else if up {
                    out.extend(ch.to_uppercase());
                    up = false;
                } else {
                    out.push(ch);
                }
            }
            out
        }
        Names::Mixamo => {
            let (side, rest) = match c.split_once('_') {
                Some(("left", r)) => ("Left", r),
                Some(("right", r)) => ("Right", r),
                _ => ("", c),
            };
            let base = match rest {
                "hips" => "Hips",
                "spine" => "Spine",
                "chest" => "Spine1",
                "neck" => "Neck",
                "head" => "Head",
                "shoulder" => "Shoulder",
                "upper_arm" => "Arm",
                "lower_arm" => "ForeArm",
                "hand" => "Hand",
                "upper_leg" => "UpLeg",
                "lower_leg" => "Leg",
                "foot" => "Foot",
                "toes" => "ToeBase",
                other => other,
            };
            format!("mixamorig:{side}{base}")
        }
    }
}

/// The GLB bytes for `positions`/`triangles` and `skeleton`; with `weights` (per vertex, up to
/// 4 (joint, weight) pairs summing to 1) the mesh is skinned to the joints.
pub fn glb(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    names: Names,
) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    for p in positions {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let idx_offset = bin.len();
    for t in triangles {
        for i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let (lo, hi) = crate::mesh::bounding_box(positions);
    let mut nodes = vec![json!({"name": "body", "mesh": 0})];
    let first_joint = nodes.len();
    let js = &skeleton.joints;
    let mut views = vec![
        json!({"buffer": 0, "byteOffset": 0, "byteLength": idx_offset, "target": 34962}),
        json!({"buffer": 0, "byteOffset": idx_offset, "byteLength": bin.len() - idx_offset, "target": 34963}),
    ];
    let mut accessors = vec![
        json!({"bufferView": 0, "componentType": 5126, "count": positions.len(), "type": "VEC3",
               "min": lo, "max": hi}),
        json!({"bufferView": 1, "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR"}),
    ];
    let mut attributes = json!({"POSITION": 0});
    let mut skins = Vec::new();
    if let Some(w) = weights {
        assert_eq!(w.len(), positions.len(), "one weight list per vertex");
        let view = |bin: &Vec<u8>, start: usize, target: Option<u32>| {
            let mut v = json!({"buffer": 0, "byteOffset": start, "byteLength": bin.len() - start});
            if let Some(t) = target {
                v["target"] = json!(t);
            }
            v
        };
        let start = bin.len();
        for list in w {
            for k in 0..4 {
                let j = list.get(k).map_or(0, |x| x.0) as u16;
                bin.extend_from_slice(&j.to_le_bytes());
            }
        }
        views.push(view(&bin, start, Some(34962)));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5123,
                              "count": positions.len(), "type": "VEC4"}));
        let start = bin.len();
        for list in w {
            for k in 0..4 {
                let x = list.get(k).map_or(0.0, |x| x.1);
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
        views.push(view(&bin, start, Some(34962)));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5126,
                              "count": positions.len(), "type": "VEC4"}));
        attributes["JOINTS_0"] = json!(accessors.len() - 2);
        attributes["WEIGHTS_0"] = json!(accessors.len() - 1);
        let start = bin.len();
        for j in js {
            let m = glam::Mat4::from_translation(-glam::Vec3::from(j.position));
            for x in m.to_cols_array() {
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
        views.push(view(&bin, start, None));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5126,
                              "count": js.len(), "type": "MAT4"}));
        let root = js.iter().position(|j| j.parent.is_none()).unwrap_or(0);
        skins.push(json!({
            "inverseBindMatrices": accessors.len() - 1,
            "joints": (0..js.len()).map(|i| first_joint + i).collect::<Vec<_>>(),
            "skeleton": first_joint + root,
        }));
        nodes[0]["skin"] = json!(0);
    }
    for (i, j) in js.iter().enumerate() {
        let local = match j.parent {
            Some(p) => std::array::from_fn::<f32, 3, _>(|c| j.position[c] - js[p].position[c]),
            None => j.position,
        };
        let children: Vec<usize> = (0..js.len())
            .filter(|&k| js[k].parent == Some(i))
            .map(|k| first_joint + k)
            .collect();
        let name = joint_name(j.canonical.as_deref(), &j.name, names);
        let mut node = json!({"name": name, "translation": local});
        if !children.is_empty() {
            node["children"] = json!(children);
        }
        nodes.push(node);
    }
    let roots: Vec<usize> = std::iter::once(0)
        .chain(
            js.iter()
                .enumerate()
                .filter(|(_, j)| j.parent.is_none())
                .map(|(i, _)| first_joint + i),
        )
        .collect();
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("autorig ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": [{"name": "body", "primitives": [{"attributes": attributes, "indices": 1, "mode": 4}]}],
        "buffers": [{"byteLength": bin.len().next_multiple_of(4)}],
        "bufferViews": views,
        "accessors": accessors,
    });
    if !skins.is_empty() {
        doc["skins"] = json!(skins);
    }
    let mut text = serde_json::to_vec(&doc).expect("JSON of plain values");
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
