//! Loaders: every format, on generated files with known contents and on the real data.

use crate::support::{data, shared, skip};
use autorig::mesh::{clean::clean, Format, Mesh, Units, UpAxis};
use std::io::Write;

fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::File::create(&p).unwrap().write_all(bytes).unwrap();
    p
}

/// A unit square as two triangles over 4 vertices, in PLY's binary encoding.
fn ply_binary(big: bool, strips: bool) -> Vec<u8> {
    let enc = if big {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let faces = if strips {
        "element tristrips 1\nproperty list int int vertex_indices\n"
    } else {
        "element face 1\nproperty list uchar int vertex_indices\n"
    };
    let mut b = format!(
        "ply\nformat {enc} 1.0\ncomment test\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n{faces}end_header\n"
    )
    .into_bytes();
    let f32b = |x: f32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    let i32b = |x: i32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for c in p {
            b.extend(f32b(c));
        }
        b.push(200);
    }
    if strips {
        // Strip 0 1 3 2: triangles (0,1,3) and (1,3,2)->(3,1,2) flipped; -1 restart, then a
        // degenerate stitch (2,2,0) that must be skipped.
        let s = [0, 1, 3, 2, -1, 2, 2, 0];
        b.extend(i32b(s.len() as i32));
        for i in s {
            b.extend(i32b(i));
        }
    } else {
        b.push(4);
        for i in [0, 1, 2, 3] {
            b.extend(i32b(i));
        }
    }
    b
}

#[test]
fn ply_binary_both_endians_faces_and_strips() {
    let dir = tempfile::tempdir().unwrap();
    for big in [false, true] {
        for strips in [false, true] {
            let p = write(&dir, "sq.ply", &ply_binary(big, strips));
            let m = Mesh::load(&p).unwrap();
            assert_eq!(m.positions.len(), 4);
            assert_eq!(m.positions[2], [1.0, 1.0, 0.0], "big={big}");
            assert_eq!(m.triangles.len(), 2, "big={big} strips={strips}");
            if strips {
                assert_eq!(m.triangles, vec![[0, 1, 3], [3, 1, 2]]);
            } else {
                assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
            }
            // Both encodings give a consistently wound square: normals point the same way.
            let c = clean(&m);
            assert_eq!(c.report.after.boundary_edges, 4);
            assert_eq!(c.report.after.non_manifold_edges, 0);
        }
    }
}

#[test]
fn ply_ascii() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\nelement face 1\r\nproperty list uchar uint vertex_indices\r\nend_header\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
    let m = Mesh::load(write(&dir, "t.PLY", text.as_bytes())).unwrap();
    assert_eq!(m.source.format, Format::Ply);
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert_eq!(m.source.units, Units::Unspecified);
}

#[test]
fn stl_ascii_and_binary_weld_to_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let (p, f) = autorig::testing::icosphere(1);
    let mut ascii = String::from("solid s\n");
    let mut bin = vec![0u8; 80];
    bin.extend((f.len() as u32).to_le_bytes());
    for t in &f {
        ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
        bin.extend([0u8; 12]);
        for &i in t {
            let v = p[i as usize];
            ascii.push_str(&format!("   vertex {:e} {:e} {:e}\n", v[0], v[1], v[2]));
            for c in v {
                bin.extend(c.to_le_bytes());
            }
        }
        ascii.push_str("  endloop\n endfacet\n");
        bin.extend([0u8; 2]);
    }
    ascii.push_str("endsolid s\n");
    // A binary file whose header starts with "solid" must still be read as binary.
    bin[..5].copy_from_slice(b"solid");
    for (name, bytes) in [("a.stl", ascii.into_bytes()), ("b.stl", bin)] {
        let m = Mesh::load(write(&dir, name, &bytes)).unwrap();
        assert_eq!(m.source.format, Format::Stl);
        assert_eq!(m.positions.len(), 3 * f.len(), "{name}");
        let c = clean(&m);
        assert_eq!(
            c.positions.len(),
            p.len(),
            "{name}: welded back to the sphere"
        );
        assert_eq!(c.report.after.boundary_edges, 0, "{name}");
        assert_eq!(c.report.after.components, 1, "{name}");
    }
}

#[test]
fn obj_polygons_groups_negative_indices_and_file_numbering() {
    let dir = tempfile::tempdir().unwrap();
    // v 1 is unused; the quad uses negative (relative) indices; two groups share vertex 2.
    let text = "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng first\nf -4 -3 -2 -1\ng second\nv 2 0 0\nf 3 6 4\n";
    let m = Mesh::load(write(&dir, "g.obj", text.as_bytes())).unwrap();
    assert_eq!(m.source.file_vertices, 6);
    assert_eq!(m.source.file_faces, 2);
    assert_eq!(m.groups, vec!["first", "second"]);
    assert_eq!(m.triangles.len(), 3);
    assert_eq!(m.triangle_groups, vec![0, 0, 1]);
    // Five referenced vertices, each once, each knowing its file record.
    assert_eq!(m.positions.len(), 5);
    let mut records: Vec<u32> = m.origins.iter().map(|o| o.index).collect();
    records.sort();
    assert_eq!(records, vec![1, 2, 3, 4, 5]);
    for (p, o) in m.positions.iter().zip(&m.origins) {
        let expect = [
            [9.0, 9.0, 9.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 0.0, 0.0],
        ][o.index as usize];
        assert_eq!(*p, expect);
    }
    // The shared vertex (file record 2) is one vertex: the two groups are one component.
    let c = clean(&m);
    assert_eq!(c.report.before.components, 1);
}

#[test]
fn gltf_node_transforms_are_applied() {
    let dir = tempfile::tempdir().unwrap();
    // One triangle, instanced by a node translated by (10, 0, 0) under a parent scaled by 2.
    let json = one_triangle_gltf(
        r#""nodes":[{"scale":[2,2,2],"children":[1]},{"translation":[10,0,0],"mesh":0,"name":"tri"}]"#,
    );
    let m = Mesh::load(write(&dir, "t.gltf", json.as_bytes())).unwrap();
    assert_eq!(m.source.units, Units::Meters);
    assert_eq!(m.source.up_axis, UpAxis::PlusY);
    assert_eq!(
        m.positions,
        vec![[20.0, 0.0, 0.0], [22.0, 0.0, 0.0], [20.0, 2.0, 0.0]]
    );
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert_eq!(m.source.parts[0].node, Some(1));
    assert_eq!(m.groups, vec!["tri"]);
}

#[test]
fn gltf_meshes_hung_on_a_joint_are_held_by_it() {
    let dir = tempfile::tempdir().unwrap();
    // An armature node (not a joint) above joint "Hips" → its child "Spine"; a plate hangs
    // under "Spine" through a plain group node, a second plate under the armature, and the
    // skinned body beside them.
    let json = one_triangle_gltf(
        r#""nodes":[{"name":"Armature","children":[1,5,4]},{"name":"Hips","children":[2]},
                 {"name":"Spine","children":[3]},{"name":"group","children":[6]},
                 {"name":"Body","mesh":0,"skin":0},{"name":"Loose","mesh":0},{"name":"Plate","mesh":0}],
        "skins":[{"joints":[1,2]}]"#,
    );
    let m = Mesh::load(write(&dir, "t.gltf", json.as_bytes())).unwrap();
    let held: Vec<(Option<usize>, Option<&str>)> = m
        .source
        .parts
        .iter()
        .map(|p| (p.node, p.held_by.as_deref()))
        .collect();
    assert_eq!(held.len(), 3);
    assert!(held.contains(&(Some(6), Some("Spine"))), "{held:?}");
    assert!(
        held.contains(&(Some(5), None)),
        "not under a joint: {held:?}"
    );
    assert!(held.contains(&(Some(4), None)), "skinned: {held:?}");
}

/// A glTF (JSON, its buffer in a data URI) of one triangle, mesh 0, with the given `nodes`
/// (and whatever else, such as `skins`) members; scene 0 holds node 0.
fn one_triangle_gltf(nodes: &str) -> String {
    let mut bin = Vec::new();
    for c in [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bin.extend(c.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend(i.to_le_bytes());
    }
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        {nodes},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        bin.len(),
        base64_uri::encode(&bin)
    )
}

/// Minimal base64 for the data URI above (no dependency for one test).
mod base64_uri {
    pub fn encode(b: &[u8]) -> String {
        const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for c in b.chunks(3) {
            let n = (c[0] as u32) << 16
                | (*c.get(1).unwrap_or(&0) as u32) << 8
                | *c.get(2).unwrap_or(&0) as u32;
            for k in 0..4 {
                if k <= c.len() {
                    s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    s.push('=');
                }
            }
        }
        s
    }
}

#[test]
fn cesium_man_welds_uv_seams_into_one_closed_body() {
    let m = Mesh::load(data("CesiumMan.glb")).unwrap();
    assert_eq!(m.source.file_vertices, 3273);
    assert_eq!(m.source.file_faces, 4672);
    let c = clean(&m);
    assert!(c.positions.len() < 3273, "seams are welded");
    assert_eq!(c.report.after.components, 1);
    assert_eq!(c.report.after.boundary_edges, 0);
    // Every loaded vertex maps to a cleaned vertex at the same position.
    for (i, &k) in c.raw_to_clean.iter().enumerate() {
        assert_eq!(m.positions[i], c.positions[k as usize]);
    }
    // Node transforms applied: standing in +Y, feet at 0, about 1.5 m tall (the artist rig's
    // hips are at y = 0.679 in the same space).
    let (lo, hi) = m.bounding_box();
    assert!(
        lo[1].abs() < 1e-3 && (hi[1] - 1.5065).abs() < 1e-3,
        "{lo:?} {hi:?}"
    );
}

#[test]
fn makehuman_keeps_file_numbering_and_groups() {
    let m = Mesh::load(data("makehuman-base.obj")).unwrap();
    assert_eq!(m.source.file_vertices, 19158);
    assert_eq!(m.source.file_faces, 18486);
    assert_eq!(m.groups[0], "body");
    // The body group uses exactly OBJ records 0..13380.
    let body: std::collections::BTreeSet<u32> = m
        .triangles
        .iter()
        .zip(&m.triangle_groups)
        .filter(|(_, &g)| g == 0)
        .flat_map(|(t, _)| t.iter().map(|&i| m.origins[i as usize].index))
        .collect();
    assert_eq!(body.len(), 13380);
    assert_eq!(*body.iter().next_back().unwrap(), 13379);
}

/// Counts from `../shared/data/MANIFEST.md` (the data's own description): every mesh there
/// loads and agrees with them.
#[test]
fn every_shared_mesh_loads_with_its_manifest_counts() {
    let cases: &[(&str, usize, usize)] = &[
        ("cesium-man/CesiumMan.glb", 3273, 4672),
        ("fox/Fox.glb", 1728, 576),
        ("makehuman/base.obj", 19158, 18486),
        ("scans/armadillo.obj", 43243, 86482),
        ("scans/lucy.ply", 49987, 99970),
        ("scans/igea.ply", 134345, 268686),
        ("scans/ogre.obj", 62194, 124008),
        ("nonmanifold/test_nm.obj", 114, 170),
        ("nonmanifold/non_manifold_wrap.obj", 10, 12),
        ("humanoids/godot_robot.glb", 1396, 1911),
        ("humanoids/m2m_bunny.glb", 3241, 5262),
        ("humanoids/m2m_male.glb", 7399, 13757),
        ("humanoids/m2m_sintel.glb", 25413, 41306),
        ("humanoids/m2m_zombie.glb", 1029, 1604),
        ("humanoids/mannequiny.glb", 10366, 13932),
        ("humanoids/q_alien.glb", 9852, 4898),
        ("humanoids/q_female_dress.glb", 3800, 1786),
        ("humanoids/q_robot.glb", 7064, 3238),
        ("humanoids/q_zombie.glb", 6068, 2116),
        // The FBX originals of the four above: FBX vertices (shared across UV seams) and
        // polygons (mostly quads), as ufbx reads them.
        ("humanoids/q_alien.fbx", 2468, 2511),
        ("humanoids/q_female_dress.fbx", 903, 1022),
        ("humanoids/q_robot.fbx", 1822, 2010),
        ("humanoids/q_zombie.fbx", 1054, 2116),
        // gltfpack output: EXT_meshopt_compression, KHR_mesh_quantization.
        ("humanoids/valid_asian_m2_milit.glb", 32034, 58724),
        ("humanoids/valid_black_f1_medi.glb", 32044, 58724),
    ];
    let Some(root) = shared("") else {
        return skip(
            "every_shared_mesh_loads_with_its_manifest_counts",
            "../shared/data absent",
        )
        .unwrap_or(());
    };
    // Every mesh file there is in the table.
    let mut listed = 0;
    for dir in std::fs::read_dir(&root).unwrap() {
        let dir = dir.unwrap().path();
        if !dir.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            if Format::from_path(&f).is_some() {
                let rel = f
                    .strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                assert!(
                    cases.iter().any(|c| c.0 == rel),
                    "{rel} missing from the table"
                );
                listed += 1;
            }
        }
    }
    assert_eq!(listed, cases.len());
    for &(rel, v, f) in cases {
        let m = Mesh::load(root.join(rel)).unwrap();
        assert_eq!(m.source.file_vertices, v, "{rel} vertices");
        assert_eq!(m.source.file_faces, f, "{rel} faces");
    }
    // The ogre's messiness as the manifest describes it: 45 components, 236 boundary edges,
    // 4 degenerate faces (before cleaning).
    let c = clean(&Mesh::load(root.join("scans/ogre.obj")).unwrap());
    assert_eq!(c.report.before.edge_components, 45);
    assert_eq!(c.report.before.boundary_edges, 236);
    assert_eq!(c.report.degenerate_faces, 4);
    // The small non-manifold wrap has an edge shared by four faces.
    let c = clean(&Mesh::load(root.join("nonmanifold/non_manifold_wrap.obj")).unwrap());
    assert_eq!(c.report.after.non_manifold_edges, 1);
}

/// Issue 18: gltfpack's output (`EXT_meshopt_compression`, `KHR_mesh_quantization`,
/// `EXT_texture_webp`) loads with the ground truth's vertex counts, and every vertex lies where
/// the ground truth's bind pose has it, within the quantization error.
#[test]
fn meshopt_quantized_avatars_load_at_their_ground_truth_positions() {
    for (name, count) in [
        ("valid_black_f1_medi", 32044usize),
        ("valid_asian_m2_milit", 32034),
    ] {
        let (Some(glb), Some(gt)) = (
            shared(&format!("humanoids/{name}.glb")),
            shared(&format!("gt/{name}.json")),
        ) else {
            return skip(
                "meshopt_quantized_avatars_load_at_their_ground_truth_positions",
                "../shared/data absent",
            )
            .unwrap_or(());
        };
        let m = Mesh::load(&glb).unwrap();
        assert_eq!(m.source.file_vertices, count, "{name}");
        let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(gt).unwrap()).unwrap();
        let verts = gt["vertices"].as_array().unwrap();
        assert_eq!(verts.len(), count, "{name} ground truth");
        let scale = gt["bbox_max_dim"].as_f64().unwrap();
        let mut worst = 0f64;
        for (p, v) in m.positions.iter().zip(verts) {
            for k in 0..3 {
                let d = (p[k] as f64 - v[k].as_f64().unwrap()).abs();
                worst = worst.max(d);
            }
        }
        crate::support::report(&format!(
            "{name}: {} vertices, max position error {worst:.2e} (bbox {scale:.3})",
            m.positions.len()
        ));
        assert!(worst < 1e-4 * scale, "{name}: max error {worst}");
        assert!(clean(&m).positions.len() > 1000);
    }
}

/// An OFF file with the same vertices and faces as an OBJ (CesiumMan's cleaned mesh, with a
/// quad and an n-gon, comments and a COFF colour column) loads to the same positions and
/// triangles.
#[test]
fn off_loads_like_the_obj_it_was_written_from() {
    let c = clean(&Mesh::load(data("CesiumMan.glb")).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let mut obj = String::new();
    let mut off = format!(
        "OFF\n# CesiumMan, cleaned\n{} {} 0\n",
        c.positions.len(),
        c.triangles.len() + 1
    );
    for p in &c.positions {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        off += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &c.triangles {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        off += &format!("3 {} {} {}  # a comment\n", t[0], t[1], t[2]);
    }
    // A pentagon over the first five vertices (fanned the same way by both loaders).
    obj += "f 1 2 3 4 5\n";
    off += "5 0 1 2 3 4 255 0 0\n";
    let from_obj = Mesh::load(write(&dir, "m.obj", obj.as_bytes())).unwrap();
    let from_off = Mesh::load(write(&dir, "m.off", off.as_bytes())).unwrap();
    assert_eq!(from_off.source.format, Format::Off);
    assert_eq!(from_off.source.file_vertices, c.positions.len());
    assert_eq!(from_off.source.file_faces, c.triangles.len() + 1);
    assert_eq!(from_off.positions, from_obj.positions);
    assert_eq!(from_off.positions, c.positions);
    assert_eq!(from_off.triangles, from_obj.triangles);
    assert_eq!(from_off.triangles.len(), c.triangles.len() + 3);

    // COFF / NOFF: extra vertex columns ignored; counts on the header line.
    let coff = "COFF\n4 2 0\n0 0 0 1 0 0 1\n1 0 0 1 0 0 1\n1 1 0 1 0 0 1\n0 1 0 1 0 0 1\n3 0 1 2\n3 0 2 3\n";
    let noff = "NOFF 4 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n4 0 1 2 3\n";
    let a = Mesh::load(write(&dir, "c.off", coff.as_bytes())).unwrap();
    let b = Mesh::load(write(&dir, "n.off", noff.as_bytes())).unwrap();
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(a.triangles, b.triangles);
}

/// Signed volume of the triangles whose vertices all satisfy `keep` (positive for a closed
/// surface wound outwards).
fn signed_volume(m: &Mesh, keep: impl Fn(u32) -> bool) -> f64 {
    let p = |i: u32| m.positions[i as usize].map(f64::from);
    m.triangles
        .iter()
        .filter(|t| t.iter().all(|&i| keep(i)))
        .map(|t| {
            let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum()
}

/// The hand-written ASCII FBX (`tests/data/box2.fbx`: a 2 × 3 × 4 cm box, Z up, centimetres,
/// instanced twice, the second instance mirrored in X): metres and +Y up come out, each
/// instance is one part and group, quads are triangulated, and the mirrored one is re-wound so
/// both enclose their volume outwards.
#[test]
fn fbx_is_converted_to_metres_y_up_one_part_per_instance() {
    let m = Mesh::load(data("box2.fbx")).unwrap();
    let s = &m.source;
    assert_eq!(s.format, Format::Fbx);
    assert_eq!((s.units, s.up_axis), (Units::Meters, UpAxis::PlusY));
    assert_eq!((s.file_vertices, s.file_faces), (16, 12));
    assert_eq!((m.positions.len(), m.triangles.len()), (16, 24));
    assert_eq!(s.parts.len(), 2);
    assert_eq!(m.groups, ["Left", "Mirror"]);
    assert_eq!(m.triangle_groups.len(), 24);
    assert!(m.origins[8..].iter().all(|o| o.part == 1));
    assert_eq!(m.origins[9].index, 1);
    let (lo, hi) = m.bounding_box();
    let want = ([-0.12, 0.0, -0.03], [0.12, 0.04, 0.0]);
    for k in 0..3 {
        // Height (file Z) becomes +Y; the file's Y depth is +-Z depending on its front axis.
        let (wlo, whi) = if k == 2 && lo[2] > -0.015 {
            (0.0, 0.03)
        } else {
            (want.0[k], want.1[k])
        };
        assert!(
            (lo[k] - wlo).abs() < 1e-6 && (hi[k] - whi).abs() < 1e-6,
            "axis {k}: {lo:?} {hi:?}"
        );
    }
    for part in 0..2u32 {
        let v = signed_volume(&m, |i| m.origins[i as usize].part == part);
        assert!((v - 24e-6).abs() < 1e-9, "part {part}: volume {v}");
    }
    let c = clean(&m);
    assert_eq!(c.positions.len(), 16);
    assert_eq!(c.report.after.components, 2);
}

/// The Quaternius characters' FBX loads like the GLB Blender converted it to: the same welded
/// vertex count and the same bounding box (within 1% of its size): Blender's FBX import applies
/// the same axis and unit conversion.
#[test]
fn fbx_characters_load_like_their_blender_glb() {
    for name in ["q_robot", "q_female_dress"] {
        let (Some(fbx), Some(glb)) = (
            shared(&format!("humanoids/{name}.fbx")),
            shared(&format!("humanoids/{name}.glb")),
        ) else {
            return skip(
                "fbx_characters_load_like_their_blender_glb",
                "no shared data",
            )
            .unwrap_or(());
        };
        let (a, b) = (Mesh::load(&fbx).unwrap(), Mesh::load(&glb).unwrap());
        let (ca, cb) = (clean(&a), clean(&b));
        assert_eq!(
            ca.positions.len(),
            cb.positions.len(),
            "{name}: welded vertices"
        );
        let (alo, ahi) = a.bounding_box();
        let (blo, bhi) = b.bounding_box();
        let size = (0..3).map(|k| bhi[k] - blo[k]).fold(0f32, f32::max);
        for k in 0..3 {
            assert!(
                (alo[k] - blo[k]).abs() < 0.01 * size && (ahi[k] - bhi[k]).abs() < 0.01 * size,
                "{name} axis {k}: fbx {alo:?}..{ahi:?}, glb {blo:?}..{bhi:?}"
            );
        }
    }
}
