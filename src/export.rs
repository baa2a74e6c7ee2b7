//! glTF 2.0 binary (`.glb`) output: the cleaned mesh, the skeleton as a node hierarchy (joint
//! nodes with local translations, parents first) and, with weights, a glTF skin.
//!
//! Layout: one buffer holding positions (VEC3 f32, with the min/max glTF requires), indices
//! (u32) and, when skinned, JOINTS_0 (VEC4 u16), WEIGHTS_0 (VEC4 f32, each row summing to 1) and
//! the inverse bind matrices (MAT4 f32: the joints carry translations only, so each is a
//! translation by minus the joint's bind position); one mesh with one triangle primitive under
//! a root node "body" (with the skin); the joint tree under its root node; both in scene 0. A
//! forest (a given skeleton with several roots) hangs its trees under one node that is not a
//! joint, [`ARMATURE`], the skin's common root (glTF requires one).
//! Positions are written in the input's own space and units (glTF says metres; an OBJ in
//! decimetres stays in decimetres, and the report says so).

use crate::skeleton::Skeleton;
use serde_json::json;
use std::path::Path;

pub mod vrm;

/// The name of the node that holds a forest's joint trees (not a joint itself).
pub const ARMATURE: &str = "Armature";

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
                "fingers" => "HandMiddle1",
                other => other,
            };
            format!("mixamorig:{side}{base}")
        }
    }
}

/// The joint nodes of `skeleton` as glTF JSON (local translations, children numbered from
/// `first`, names in the `names` convention).
fn joint_nodes(skeleton: &Skeleton, first: usize, names: Names) -> Vec<serde_json::Value> {
    let js = &skeleton.joints;
    js.iter()
        .enumerate()
        .map(|(i, j)| {
            let local = match j.parent {
                Some(p) => std::array::from_fn::<f32, 3, _>(|c| j.position[c] - js[p].position[c]),
                None => j.position,
            };
            let children: Vec<usize> = (0..js.len())
                .filter(|&k| js[k].parent == Some(i))
                .map(|k| first + k)
                .collect();
            let name = joint_name(j.canonical.as_deref(), &j.name, names);
            let mut node = json!({"name": name, "translation": local});
            // Where the node's own name does not say its canonical name — a given skeleton's
            // "J_Bip_L_UpperArm_78" is left_upper_arm, and MakeHuman's "Spine1" is not the
            // chest a reader would take it for — the node's extras say it (null for none), so a
            // reader (our preview, eval, retargeting) knows the same joints.
            let c = j.canonical.as_deref();
            if crate::skeleton::eval::canonical_name(&name) != c {
                node["extras"] = json!({ "canonical": c });
            }
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            node
        })
        .collect()
}

/// Inverse bind matrices (MAT4 f32 bytes): joints carry translations only, so each is a
/// translation by minus the joint's bind position, after the mesh's `placement`.
fn inverse_binds(skeleton: &Skeleton, placement: glam::Mat4) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 * skeleton.joints.len());
    for j in &skeleton.joints {
        let m = glam::Mat4::from_translation(-glam::Vec3::from(j.position)) * placement;
        for x in m.to_cols_array() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out
}

/// The node the skin names as its skeleton root: the root joint's, or for a forest the
/// [`ARMATURE`] node, which [`scene_roots`] appends right after the joints.
fn skeleton_root(skeleton: &Skeleton, first_joint: usize) -> usize {
    match skeleton.roots()[..] {
        [_, _, ..] => first_joint + skeleton.joints.len(),
        ref one => first_joint + one.first().copied().unwrap_or(0),
    }
}

/// The joint tree's nodes for the scene's root list: the root joint's; for a forest (several
/// roots) a new [`ARMATURE`] node, pushed onto `nodes` (right after the joints, which start
/// at `first_joint`), whose children are the root joints.
fn scene_roots(
    nodes: &mut Vec<serde_json::Value>,
    skeleton: &Skeleton,
    first_joint: usize,
) -> Vec<usize> {
    let roots: Vec<usize> = skeleton.roots().iter().map(|&r| first_joint + r).collect();
    if roots.len() <= 1 {
        return roots;
    }
    debug_assert_eq!(nodes.len(), first_joint + skeleton.joints.len());
    nodes.push(json!({"name": ARMATURE, "children": roots}));
    vec![nodes.len() - 1]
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
    let surface = Surface {
        positions: positions.to_vec(),
        primitives: vec![Primitive {
            triangles: triangles.to_vec(),
            material: None,
        }],
        ..Default::default()
    };
    glb_surface(&surface, skeleton, weights, names)
}

/// A mesh as [`glb_surface`] writes it: vertices with their attributes, and triangles grouped
/// into primitives by material. Texture coordinates are glTF's (origin at the top left).
#[derive(Clone, Debug, Default)]
pub struct Surface {
    /// #V × 3 positions.
    pub positions: Vec<[f32; 3]>,
    /// #V unit normals, or empty.
    pub normals: Vec<[f32; 3]>,
    /// #V texture coordinates (TEXCOORD_0), or empty.
    pub texcoords: Vec<[f32; 2]>,
    /// #V linear RGBA colours (COLOR_0; written as VEC3 when every alpha is 1), or empty.
    pub colors: Vec<[f32; 4]>,
    /// The triangle lists, one glTF primitive each, sharing the vertices.
    pub primitives: Vec<Primitive>,
    /// The materials the primitives name.
    pub materials: Vec<crate::mesh::Material>,
}

/// One primitive of a [`Surface`].
#[derive(Clone, Debug, Default)]
pub struct Primitive {
    /// #F × 3 vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Index into [`Surface::materials`], or `None` for glTF's default material.
    pub material: Option<usize>,
}

impl Surface {
    /// The surface the output writes for a loaded mesh with an [`Appearance`](crate::mesh::Appearance):
    /// the file's corners (split at texture and normal seams) with their attributes, the
    /// triangles that survived cleaning (`cleaned.triangle_source`), wound as the cleaned mesh
    /// winds them, one primitive per material used (in the file's material order, triangles
    /// without one last). Returns the surface and, per vertex, its cleaned vertex (for its
    /// weights). Unused corners are left out; V is flipped to glTF's convention.
    pub fn of_appearance(
        mesh: &crate::mesh::Mesh,
        a: &crate::mesh::Appearance,
        cleaned: &crate::mesh::clean::Cleaned,
    ) -> (Surface, Vec<u32>) {
        use crate::mesh::NO_MATERIAL;
        let clean_of = |k: u32| cleaned.raw_to_clean[a.vertex[k as usize] as usize];
        let mut by_material: std::collections::BTreeMap<u32, Vec<[u32; 3]>> = Default::default();
        for (t, &src) in cleaned.triangles.iter().zip(&cleaned.triangle_source) {
            let corners = a.triangles[src as usize];
            let mapped = corners.map(clean_of);
            let same = (0..3).any(|r| (0..3).all(|i| mapped[(i + r) % 3] == t[i]));
            let corners = if same {
                corners
            } else {
                [corners[0], corners[2], corners[1]]
            };
            let m = a
                .triangle_material
                .get(src as usize)
                .copied()
                .unwrap_or(NO_MATERIAL);
            by_material.entry(m).or_default().push(corners);
        }
        // Keep the corners the triangles use, in their order.
        let mut new_index = vec![u32::MAX; a.vertex.len()];
        let mut kept = Vec::new();
        for tris in by_material.values() {
            for &k in tris.iter().flatten() {
                if new_index[k as usize] == u32::MAX {
                    new_index[k as usize] = 0;
                }
            }
        }
        for (k, slot) in new_index.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = kept.len() as u32;
                kept.push(k);
            }
        }
        let pick = |v: &[[f32; 3]]| -> Vec<[f32; 3]> { kept.iter().map(|&k| v[k]).collect() };
        let positions: Vec<[f32; 3]> = kept
            .iter()
            .map(|&k| mesh.positions[a.vertex[k] as usize])
            .collect();
        let normals = if a.normals.is_empty() {
            Vec::new()
        } else {
            pick(&a.normals)
        };
        let texcoords = kept
            .iter()
            .filter(|_| !a.texcoords.is_empty())
            .map(|&k| [a.texcoords[k][0], 1.0 - a.texcoords[k][1]])
            .collect();
        let colors = kept
            .iter()
            .filter(|_| !a.colors.is_empty())
            .map(|&k| a.colors[a.vertex[k] as usize])
            .collect();
        let mut materials = Vec::new();
        let primitives = by_material
            .into_iter()
            .map(|(m, tris)| Primitive {
                triangles: tris
                    .into_iter()
                    .map(|t| t.map(|k| new_index[k as usize]))
                    .collect(),
                material: a.materials.get(m as usize).map(|mat| {
                    materials.push(mat.clone());
                    materials.len() - 1
                }),
            })
            .collect();
        let clean: Vec<u32> = kept.iter().map(|&k| clean_of(k as u32)).collect();
        (
            Surface {
                positions,
                normals,
                texcoords,
                colors,
                primitives,
                materials,
            },
            clean,
        )
    }
}

/// Appends `data` to `bin` (4-aligned) as a buffer view (with `target`, if any) pushed onto
/// `views`; returns the view's index.
fn append_view(
    bin: &mut Vec<u8>,
    views: &mut Vec<serde_json::Value>,
    data: &[u8],
    target: Option<u32>,
) -> usize {
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()});
    if let Some(t) = target {
        v["target"] = json!(t);
    }
    bin.extend_from_slice(data);
    views.push(v);
    views.len() - 1
}

/// Little-endian bytes of `f32` rows.
fn f32_bytes<const N: usize>(rows: &[[f32; N]]) -> Vec<u8> {
    rows.iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect()
}

/// The GLB bytes of `surface` and `skeleton`; with `weights` (per vertex of the surface, up to
/// 4 (joint, weight) pairs summing to 1) the mesh is skinned to the joints. A surface of one
/// material-less primitive and positions only is written exactly as [`glb`] always wrote it.
pub fn glb_surface(
    surface: &Surface,
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    names: Names,
) -> Vec<u8> {
    let positions = &surface.positions;
    let first_tris: &[[u32; 3]] = surface
        .primitives
        .first()
        .map_or(&[], |p| p.triangles.as_slice());
    let mut bin: Vec<u8> = f32_bytes(positions);
    let idx_offset = bin.len();
    for t in first_tris {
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
        json!({"bufferView": 1, "componentType": 5125, "count": first_tris.len() * 3, "type": "SCALAR"}),
    ];
    let mut attributes = json!({"POSITION": 0});
    let mut skins = Vec::new();
    if let Some(w) = weights {
        assert_eq!(w.len(), positions.len(), "one weight list per vertex");
        let mut jb = Vec::with_capacity(8 * w.len());
        let mut wb = Vec::with_capacity(16 * w.len());
        for list in w {
            for k in 0..4 {
                let (j, x) = list.get(k).copied().unwrap_or((0, 0.0));
                jb.extend_from_slice(&(j as u16).to_le_bytes());
                wb.extend_from_slice(&x.to_le_bytes());
            }
        }
        let v = append_view(&mut bin, &mut views, &jb, Some(34962));
        accessors.push(json!({"bufferView": v, "componentType": 5123,
                              "count": positions.len(), "type": "VEC4"}));
        let v = append_view(&mut bin, &mut views, &wb, Some(34962));
        accessors.push(json!({"bufferView": v, "componentType": 5126,
                              "count": positions.len(), "type": "VEC4"}));
        attributes["JOINTS_0"] = json!(accessors.len() - 2);
        attributes["WEIGHTS_0"] = json!(accessors.len() - 1);
        let ib = inverse_binds(skeleton, glam::Mat4::IDENTITY);
        let v = append_view(&mut bin, &mut views, &ib, None);
        accessors.push(json!({"bufferView": v, "componentType": 5126,
                              "count": js.len(), "type": "MAT4"}));
        skins.push(json!({
            "inverseBindMatrices": accessors.len() - 1,
            "joints": (0..js.len()).map(|i| first_joint + i).collect::<Vec<_>>(),
            "skeleton": skeleton_root(skeleton, first_joint),
        }));
        nodes[0]["skin"] = json!(0);
    }
    let n = positions.len();
    if !surface.normals.is_empty() {
        assert_eq!(surface.normals.len(), n, "one normal per vertex");
        let v = append_view(
            &mut bin,
            &mut views,
            &f32_bytes(&surface.normals),
            Some(34962),
        );
        accessors.push(json!({"bufferView": v, "componentType": 5126, "count": n, "type": "VEC3"}));
        attributes["NORMAL"] = json!(accessors.len() - 1);
    }
    if !surface.texcoords.is_empty() {
        assert_eq!(
            surface.texcoords.len(),
            n,
            "one texture coordinate per vertex"
        );
        let v = append_view(
            &mut bin,
            &mut views,
            &f32_bytes(&surface.texcoords),
            Some(34962),
        );
        accessors.push(json!({"bufferView": v, "componentType": 5126, "count": n, "type": "VEC2"}));
        attributes["TEXCOORD_0"] = json!(accessors.len() - 1);
    }
    if !surface.colors.is_empty() {
        assert_eq!(surface.colors.len(), n, "one colour per vertex");
        let opaque = surface.colors.iter().all(|c| c[3] == 1.0);
        let bytes = if opaque {
            let rgb: Vec<[f32; 3]> = surface.colors.iter().map(|c| [c[0], c[1], c[2]]).collect();
            f32_bytes(&rgb)
        } else {
            f32_bytes(&surface.colors)
        };
        let v = append_view(&mut bin, &mut views, &bytes, Some(34962));
        let ty = if opaque { "VEC3" } else { "VEC4" };
        accessors.push(json!({"bufferView": v, "componentType": 5126, "count": n, "type": ty}));
        attributes["COLOR_0"] = json!(accessors.len() - 1);
    }
    let mut primitives = Vec::new();
    for (k, p) in surface.primitives.iter().enumerate() {
        let indices = if k == 0 {
            1
        } else {
            let bytes: Vec<u8> = p
                .triangles
                .iter()
                .flatten()
                .flat_map(|i| i.to_le_bytes())
                .collect();
            let v = append_view(&mut bin, &mut views, &bytes, Some(34963));
            accessors.push(json!({"bufferView": v, "componentType": 5125,
                                  "count": p.triangles.len() * 3, "type": "SCALAR"}));
            accessors.len() - 1
        };
        let mut prim = json!({"attributes": attributes, "indices": indices, "mode": 4});
        if let Some(m) = p.material {
            prim["material"] = json!(m);
        }
        primitives.push(prim);
    }
    let (materials, textures, images) = material_json(&surface.materials, &mut bin, &mut views);
    nodes.extend(joint_nodes(skeleton, first_joint, names));
    let roots: Vec<usize> = std::iter::once(0)
        .chain(scene_roots(&mut nodes, skeleton, first_joint))
        .collect();
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("autorig ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": [{"name": "body", "primitives": primitives}],
        "buffers": [{"byteLength": bin.len().next_multiple_of(4)}],
        "bufferViews": views,
        "accessors": accessors,
    });
    if !skins.is_empty() {
        doc["skins"] = json!(skins);
    }
    if !materials.is_empty() {
        doc["materials"] = json!(materials);
    }
    if !images.is_empty() {
        doc["images"] = json!(images);
        doc["textures"] = json!(textures);
        doc["samplers"] =
            json!([{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]);
    }
    pack_glb(&doc, bin)
}

/// glTF materials, textures and images for `materials`; each distinct texture file is
/// embedded once, as it is (a buffer view with its MIME type).
fn material_json(
    materials: &[crate::mesh::Material],
    bin: &mut Vec<u8>,
    views: &mut Vec<serde_json::Value>,
) -> (
    Vec<serde_json::Value>,
    Vec<serde_json::Value>,
    Vec<serde_json::Value>,
) {
    let mut images: Vec<serde_json::Value> = Vec::new();
    let mut textures: Vec<serde_json::Value> = Vec::new();
    let mut seen: Vec<&crate::mesh::Texture> = Vec::new();
    let out = materials
        .iter()
        .map(|m| {
            let mut pbr = json!({
                "baseColorFactor": m.base_color,
                "metallicFactor": m.metallic,
                "roughnessFactor": m.roughness,
            });
            if let Some(t) = &m.texture {
                let index = match seen.iter().position(|s| *s == t) {
                    Some(i) => i,
                    None => {
                        let v = append_view(bin, views, &t.bytes, None);
                        images.push(json!({"name": t.name, "bufferView": v, "mimeType": t.mime}));
                        textures.push(json!({"source": images.len() - 1, "sampler": 0}));
                        seen.push(t);
                        textures.len() - 1
                    }
                };
                pbr["baseColorTexture"] = json!({"index": index});
            }
            let mut mat = json!({"name": m.name, "pbrMetallicRoughness": pbr});
            if m.base_color[3] < 1.0 {
                mat["alphaMode"] = json!("BLEND");
            }
            mat
        })
        .collect();
    (out, textures, images)
}

/// The input glTF/GLB written back with the rig: every node, mesh, primitive, material,
/// texture, image (external images embedded) and extension kept; the skinned primitives gain
/// JOINTS_0/WEIGHTS_0 (replacing any the file had); our joint tree is added to the scene; every
/// node with a skinned mesh becomes a root node with an identity transform (glTF ignores a
/// skinned node's transform and the validator warns about one) and gets its own skin whose
/// inverse bind matrices fold in the node's former world transform, so the bind pose is
/// exactly what the file showed. The input's own skins and animations are dropped: they drove
/// the old joints, which stay in the file as plain nodes.
///
/// `mesh` is the file as loaded (`Mesh::load`), `raw_to_clean` maps its vertices to the rows
/// of `weights` (the cleaned mesh's), `u32::MAX` for dropped vertices (given the root joint).
pub fn rewrite_gltf(
    mesh: &crate::mesh::Mesh,
    raw_to_clean: &[u32],
    skeleton: &Skeleton,
    weights: &[Vec<(u32, f32)>],
    names: Names,
) -> crate::Result<Vec<u8>> {
    let path = &mesh.source.path;
    let SourceGltf {
        document,
        buffers,
        mut doc,
    } = read_source_gltf(path)?;
    let mut bin = merge_buffers(&mut doc, &buffers);
    embed_images(&mut doc, &mut bin, path)?;
    let tree = node_tree(&document);
    let joints = add_joint_tree(&mut doc, skeleton, document.nodes().len(), names);
    let rig = RigWeights {
        skeleton,
        weights,
        raw_to_clean,
        joints,
    };
    let node_skin = skin_parts(&mut doc, &mut bin, &mesh.source.parts, &rig, &tree.world);
    reroot_skinned_nodes(&mut doc, &node_skin, &tree.parent, joints.scene);
    if doc["skins"].as_array().is_some_and(Vec::is_empty) {
        doc.as_object_mut().expect("root").remove("skins");
    }
    doc["buffers"] = json!([{"byteLength": bin.len().next_multiple_of(4)}]);
    doc["asset"]["generator"] = json!(concat!("autorig ", env!("CARGO_PKG_VERSION")));
    Ok(pack_glb(&doc, bin))
}

/// A glTF/GLB file as [`rewrite_gltf`] starts from it.
struct SourceGltf {
    /// The file as the `gltf` crate reads it (for the node tree).
    document: gltf::Document,
    /// Its buffers, loaded (compressed views decoded).
    buffers: Vec<gltf::buffer::Data>,
    /// The file's own JSON text as a tree, so extensions and extras this crate does not model
    /// survive (`EXT_meshopt_compression` removed: its views are written decoded).
    doc: serde_json::Value,
}

/// Reads the glTF/GLB file at `path`: its document, its buffers and its JSON, as the loader
/// reads them.
fn read_source_gltf(path: &Path) -> crate::Result<SourceGltf> {
    let s = crate::mesh::gltf_load::read_source(path)?;
    Ok(SourceGltf {
        document: s.document,
        buffers: s.buffers,
        doc: s.json,
    })
}

/// One binary chunk: the file's `buffers` back to back (8-aligned), `doc`'s views re-pointed
/// into it (buffer 0); `doc` gets empty `bufferViews` and `accessors` arrays where it had none.
fn merge_buffers(doc: &mut serde_json::Value, buffers: &[gltf::buffer::Data]) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut base = Vec::new();
    for b in buffers {
        while bin.len() % 8 != 0 {
            bin.push(0);
        }
        base.push(bin.len());
        bin.extend_from_slice(&b.0);
    }
    if let Some(views) = doc["bufferViews"].as_array_mut() {
        for v in views {
            let b = v["buffer"].as_u64().unwrap_or(0) as usize;
            let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(base.get(b).copied().unwrap_or(0) + off);
        }
    }
    if !doc["bufferViews"].is_array() {
        doc["bufferViews"] = json!([]);
    }
    if !doc["accessors"].is_array() {
        doc["accessors"] = json!([]);
    }
    bin
}

/// Appends `data` to `bin` (8-aligned) and a view of it (with `target`, if any) to `doc`'s
/// `bufferViews`; returns the new view's index.
fn push_view(
    doc: &mut serde_json::Value,
    bin: &mut Vec<u8>,
    data: &[u8],
    target: Option<u32>,
) -> usize {
    while bin.len() % 8 != 0 {
        bin.push(0);
    }
    let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()});
    if let Some(t) = target {
        v["target"] = json!(t);
    }
    bin.extend_from_slice(data);
    let views = doc["bufferViews"]
        .as_array_mut()
        .expect("bufferViews exists");
    views.push(v);
    views.len() - 1
}

/// Embeds `doc`'s external images (files beside `path`, the glTF file) into `bin`: a .glb has
/// no folder next to it.
fn embed_images(doc: &mut serde_json::Value, bin: &mut Vec<u8>, path: &Path) -> crate::Result<()> {
    use crate::error::Error;
    let n_images = doc["images"].as_array().map_or(0, Vec::len);
    for i in 0..n_images {
        let uri = doc["images"][i]["uri"].as_str().map(str::to_string);
        if let Some(uri) = uri.filter(|u| !u.starts_with("data:")) {
            let file = path.parent().unwrap_or(Path::new(".")).join(&uri);
            let data = std::fs::read(&file).map_err(|e| Error::io(&file, &e))?;
            let lower = uri.to_ascii_lowercase();
            let mime = if lower.ends_with(".png") {
                "image/png"
            } else if lower.ends_with(".webp") {
                "image/webp"
            } else if lower.ends_with(".ktx2") {
                "image/ktx2"
            } else {
                "image/jpeg"
            };
            let view = push_view(doc, bin, &data, None);
            let img = &mut doc["images"][i];
            img.as_object_mut().expect("image object").remove("uri");
            img["bufferView"] = json!(view);
            img["mimeType"] = json!(mime);
        }
    }
    Ok(())
}

/// The node hierarchy of a glTF file's default scene, as the loader computed it.
struct NodeTree {
    /// World transform of every node (identity for nodes outside the scene).
    world: Vec<glam::Mat4>,
    /// Parent of every node (`None` for roots and nodes outside the scene).
    parent: Vec<Option<usize>>,
}

/// World transforms and parents of `document`'s nodes (its default scene, else its first).
fn node_tree(document: &gltf::Document) -> NodeTree {
    let n_nodes = document.nodes().len();
    let mut world = vec![glam::Mat4::IDENTITY; n_nodes];
    let mut parent = vec![None::<usize>; n_nodes];
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let mut stack: Vec<(gltf::Node, glam::Mat4)> = scene
        .iter()
        .flat_map(|s| s.nodes())
        .map(|n| (n, glam::Mat4::IDENTITY))
        .collect();
    while let Some((node, up)) = stack.pop() {
        let m = up * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        world[node.index()] = m;
        for c in node.children() {
            parent[c.index()] = Some(node.index());
            stack.push((c, m));
        }
    }
    NodeTree { world, parent }
}

/// Where our joint tree went in the output document.
#[derive(Clone, Copy, Debug)]
struct JointPlacement {
    /// Node index of the first joint (joint `i` is node `first_joint + i`).
    first_joint: usize,
    /// Index of the skeleton's first root joint (dropped vertices are weighted to it).
    root: usize,
    /// The node the skins name as their skeleton: the root joint's, or a forest's
    /// [`ARMATURE`] node.
    skeleton_node: usize,
    /// The scene the joint tree (and the skinned nodes) are roots of.
    scene: usize,
}

/// Appends `skeleton`'s joint nodes to `doc`'s `n_nodes` nodes and makes its root joint a root
/// of the document's scene (creating a scene if there is none); a forest's root joints go under
/// a new [`ARMATURE`] node instead, which becomes the scene root.
fn add_joint_tree(
    doc: &mut serde_json::Value,
    skeleton: &Skeleton,
    n_nodes: usize,
    names: Names,
) -> JointPlacement {
    let first_joint = n_nodes;
    let nodes = doc["nodes"].as_array_mut().expect("nodes");
    nodes.extend(joint_nodes(skeleton, first_joint, names));
    let tops = scene_roots(nodes, skeleton, first_joint);
    let root = skeleton.roots().first().copied().unwrap_or(0);
    let scene_index = doc["scene"].as_u64().unwrap_or(0) as usize;
    if !doc["scenes"].is_array() || doc["scenes"].as_array().is_some_and(Vec::is_empty) {
        doc["scenes"] = json!([{"nodes": []}]);
    }
    for top in tops {
        add_root(doc, scene_index, top);
    }
    JointPlacement {
        first_joint,
        root,
        skeleton_node: skeleton_root(skeleton, first_joint),
        scene: scene_index,
    }
}

/// Makes `node` a root node of `doc`'s scene `scene_index` (once).
fn add_root(doc: &mut serde_json::Value, scene_index: usize, node: usize) {
    let s = &mut doc["scenes"][scene_index];
    if !s["nodes"].is_array() {
        s["nodes"] = json!([]);
    }
    let list = s["nodes"].as_array_mut().expect("scene nodes");
    if !list.iter().any(|x| x.as_u64() == Some(node as u64)) {
        list.push(json!(node));
    }
}

/// The rig written into the file: the skeleton, the cleaned mesh's weights, the map from the
/// loaded vertices to the cleaned ones, and where the joints went.
struct RigWeights<'a> {
    /// The skeleton.
    skeleton: &'a Skeleton,
    /// Per cleaned vertex, up to 4 (joint, weight) pairs.
    weights: &'a [Vec<(u32, f32)>],
    /// Loaded vertex → cleaned vertex (`u32::MAX` for dropped ones).
    raw_to_clean: &'a [u32],
    /// The joint nodes in the output.
    joints: JointPlacement,
}

/// Drops `doc`'s own skins and animations, then per loaded part writes JOINTS_0/WEIGHTS_0 and
/// per mesh node a skin (its inverse binds after the node's placement, from `world`); a mesh
/// shared by several nodes is copied so each instance has its own weights. Returns each
/// skinned node's skin index.
fn skin_parts(
    doc: &mut serde_json::Value,
    bin: &mut Vec<u8>,
    parts: &[crate::mesh::Part],
    rig: &RigWeights,
    world: &[glam::Mat4],
) -> std::collections::BTreeMap<usize, usize> {
    let obj = doc.as_object_mut().expect("root object");
    obj.remove("skins");
    obj.remove("animations");
    doc["skins"] = json!([]);
    let mut offset = 0usize;
    let mut mesh_owner: std::collections::HashMap<usize, usize> = Default::default();
    let mut node_skin: std::collections::BTreeMap<usize, usize> = Default::default();
    for part in parts {
        let range = offset..offset + part.vertices;
        offset += part.vertices;
        let (Some(nd), Some(mi), Some(pi)) = (part.node, part.mesh, part.primitive) else {
            continue;
        };
        let mi = output_mesh(doc, &mut mesh_owner, nd, mi);
        let (jb, wb) = weight_bytes(range, rig);
        set_weight_attributes(doc, bin, (mi, pi), &jb, &wb, part.vertices);
        if let std::collections::btree_map::Entry::Vacant(e) = node_skin.entry(nd) {
            let placed = part
                .placement
                .map_or(world[nd], |m| glam::Mat4::from_cols_array(&m));
            e.insert(add_skin(doc, bin, rig.skeleton, placed, rig.joints));
        }
    }
    node_skin
}

/// The mesh node `nd` draws in the output in place of mesh `mi`: `mi` itself for its first
/// node (recorded in `mesh_owner`), else a copy (made once, the node re-pointed to it).
fn output_mesh(
    doc: &mut serde_json::Value,
    mesh_owner: &mut std::collections::HashMap<usize, usize>,
    nd: usize,
    mi: usize,
) -> usize {
    match mesh_owner.get(&mi) {
        Some(&owner) if owner != nd => {
            let current = doc["nodes"][nd]["mesh"].as_u64().unwrap_or(mi as u64) as usize;
            if current == mi {
                let copy = doc["meshes"][mi].clone();
                let meshes = doc["meshes"].as_array_mut().expect("meshes");
                meshes.push(copy);
                let new = meshes.len() - 1;
                doc["nodes"][nd]["mesh"] = json!(new);
                new
            } else {
                current
            }
        }
        _ => {
            mesh_owner.insert(mi, nd);
            mi
        }
    }
}

/// JOINTS_0 (VEC4 u16) and WEIGHTS_0 (VEC4 f32) bytes for the loaded vertices `range`: each
/// vertex's cleaned row of weights, or the root joint alone for a dropped vertex.
fn weight_bytes(range: std::ops::Range<usize>, rig: &RigWeights) -> (Vec<u8>, Vec<u8>) {
    let root = rig.joints.root;
    let mut jb = Vec::with_capacity(8 * range.len());
    let mut wb = Vec::with_capacity(16 * range.len());
    for v in range {
        let c = rig.raw_to_clean.get(v).copied().unwrap_or(u32::MAX);
        let fallback = [(root as u32, 1.0f32)];
        let list: &[(u32, f32)] = match rig.weights.get(c as usize) {
            Some(l) if c != u32::MAX && !l.is_empty() => l,
            _ => &fallback,
        };
        for k in 0..4 {
            let (j, w) = list.get(k).copied().unwrap_or((0, 0.0));
            jb.extend_from_slice(&(j as u16).to_le_bytes());
            wb.extend_from_slice(&w.to_le_bytes());
        }
    }
    (jb, wb)
}

/// Writes `jb`/`wb` (for `count` vertices) as views and accessors and makes them primitive
/// `(mesh, primitive)`'s JOINTS_0/WEIGHTS_0, dropping any JOINTS_n/WEIGHTS_n it had.
fn set_weight_attributes(
    doc: &mut serde_json::Value,
    bin: &mut Vec<u8>,
    (mesh, primitive): (usize, usize),
    jb: &[u8],
    wb: &[u8],
    count: usize,
) {
    let jv = push_view(doc, bin, jb, Some(34962));
    let wv = push_view(doc, bin, wb, Some(34962));
    let accessors = doc["accessors"].as_array_mut().expect("accessors");
    accessors
        .push(json!({"bufferView": jv, "componentType": 5123, "count": count, "type": "VEC4"}));
    accessors
        .push(json!({"bufferView": wv, "componentType": 5126, "count": count, "type": "VEC4"}));
    let (ja, wa) = (accessors.len() - 2, accessors.len() - 1);
    let attrs = &mut doc["meshes"][mesh]["primitives"][primitive]["attributes"];
    if let Some(a) = attrs.as_object_mut() {
        a.retain(|k, _| !(k.starts_with("JOINTS_") || k.starts_with("WEIGHTS_")));
    }
    attrs["JOINTS_0"] = json!(ja);
    attrs["WEIGHTS_0"] = json!(wa);
}

/// Adds a skin over the joint nodes whose inverse bind matrices follow `placed` (the mesh
/// node's former world transform); returns its index in `doc`'s `skins`.
fn add_skin(
    doc: &mut serde_json::Value,
    bin: &mut Vec<u8>,
    skeleton: &Skeleton,
    placed: glam::Mat4,
    joints: JointPlacement,
) -> usize {
    let js = &skeleton.joints;
    let ib = inverse_binds(skeleton, placed);
    let iv = push_view(doc, bin, &ib, None);
    let accessors = doc["accessors"].as_array_mut().expect("accessors");
    accessors
        .push(json!({"bufferView": iv, "componentType": 5126, "count": js.len(), "type": "MAT4"}));
    let ia = accessors.len() - 1;
    let skins = doc["skins"].as_array_mut().expect("skins");
    skins.push(json!({
        "inverseBindMatrices": ia,
        "joints": (0..js.len()).map(|i| joints.first_joint + i).collect::<Vec<_>>(),
        "skeleton": joints.skeleton_node,
    }));
    skins.len() - 1
}

/// Skinned nodes (`node_skin`: node → skin) become roots of scene `scene_index` with identity
/// transforms and their own skin, taken out of their `parent`'s children.
fn reroot_skinned_nodes(
    doc: &mut serde_json::Value,
    node_skin: &std::collections::BTreeMap<usize, usize>,
    parent: &[Option<usize>],
    scene_index: usize,
) {
    for (&nd, &skin) in node_skin {
        let node = doc["nodes"][nd].as_object_mut().expect("node object");
        for k in ["matrix", "translation", "rotation", "scale"] {
            node.remove(k);
        }
        node.insert("skin".into(), json!(skin));
        if let Some(p) = parent[nd] {
            if let Some(ch) = doc["nodes"][p]["children"].as_array_mut() {
                ch.retain(|c| c.as_u64() != Some(nd as u64));
                if ch.is_empty() {
                    doc["nodes"][p]
                        .as_object_mut()
                        .expect("node")
                        .remove("children");
                }
            }
        }
        add_root(doc, scene_index, nd);
    }
}

/// The JSON document and binary chunk of a GLB this module wrote (`None` for other bytes).
fn split_glb(bytes: &[u8]) -> Option<(serde_json::Value, Vec<u8>)> {
    let u32_at = |o: usize| {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
    };
    if bytes.get(..4) != Some(b"glTF") || bytes.get(16..20) != Some(b"JSON") {
        return None;
    }
    let jlen = u32_at(12)?;
    let doc = serde_json::from_slice(bytes.get(20..20 + jlen)?).ok()?;
    let at = 20 + jlen;
    let bin = match u32_at(at) {
        Some(blen) if bytes.get(at + 4..at + 8) == Some(b"BIN\0") => {
            bytes.get(at + 8..at + 8 + blen)?.to_vec()
        }
        _ => Vec::new(),
    };
    Some((doc, bin))
}

/// A GLB container around `doc` and `bin`.
fn pack_glb(doc: &serde_json::Value, mut bin: Vec<u8>) -> Vec<u8> {
    let mut text = serde_json::to_vec(doc).expect("JSON of plain values");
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
