//! glTF 2.0 binary (`.glb`) output: the cleaned mesh and the skeleton as a node hierarchy (joint
//! nodes with local translations, parents first). Skinning (a `skin`, JOINTS_0/WEIGHTS_0) comes
//! with the skinning stage.
//!
//! Layout: one buffer holding positions (VEC3 f32, with the min/max glTF requires) then indices
//! (u32); one mesh with one triangle primitive under a node "body"; the joint tree under its
//! root node; both in scene 0. Positions are written in the input's own space and units (glTF
//! says metres; an OBJ in decimetres stays in decimetres, and the report says so).

use crate::skeleton::Skeleton;
use serde_json::json;

/// The GLB bytes for `positions`/`triangles` and `skeleton`.
pub fn glb(positions: &[[f32; 3]], triangles: &[[u32; 3]], skeleton: &Skeleton) -> Vec<u8> {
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
    for (i, j) in js.iter().enumerate() {
        let local = match j.parent {
            Some(p) => std::array::from_fn::<f32, 3, _>(|c| j.position[c] - js[p].position[c]),
            None => j.position,
        };
        let children: Vec<usize> = (0..js.len())
            .filter(|&k| js[k].parent == Some(i))
            .map(|k| first_joint + k)
            .collect();
        let mut node = json!({"name": j.name, "translation": local});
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
    let doc = json!({
        "asset": {"version": "2.0", "generator": concat!("autorig ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": [{"name": "body", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": idx_offset, "target": 34962},
            {"buffer": 0, "byteOffset": idx_offset, "byteLength": bin.len() - idx_offset, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": positions.len(), "type": "VEC3",
             "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR"}
        ]
    });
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
