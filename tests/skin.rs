//! Bone-heat skinning (issue 5): the weights' invariants on a synthetic tube, scores against the
//! artist weights with the artist skeleton given, every vertex of a 44-component scan weighted,
//! and the skinned glTF imported by Blender.

use crate::support::{data, eval_json, report, rig_cpu, shared};
use autorig::skeleton::{Joint, Skeleton};
use autorig::skin::{bone_heat, segments, SkinMesh, SkinParams};

fn joint(name: &str, parent: Option<usize>, position: [f32; 3]) -> Joint {
    Joint {
        name: name.into(),
        canonical: None,
        parent,
        position,
    }
}

/// Bone-heat weights for skeleton `s` on the mesh (`p`, `t`) with components `comp`, default
/// parameters, on the CPU.
fn heat(p: &[[f32; 3]], t: &[[u32; 3]], comp: &[u32], s: &Skeleton) -> autorig::skin::Skinning {
    let (l, m, _) = autorig::geometry::laplacian::laplacian_and_mass(p, t);
    let mesh = SkinMesh {
        positions: p,
        triangles: t,
        laplacian: &l,
        mass: &m,
        component: comp,
        symbolic: None,
    };
    bone_heat(&mesh, s, &SkinParams::default(), None).unwrap()
}

/// A closed tube along +x from 0 to `len`, radius `r`, `rings` × `around` vertices plus two caps.
fn tube(len: f32, r: f32, rings: usize, around: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for i in 0..rings {
        let x = len * i as f32 / (rings - 1) as f32;
        for k in 0..around {
            let a = std::f32::consts::TAU * k as f32 / around as f32;
            p.push([x, r * a.cos(), r * a.sin()]);
        }
    }
    let (c0, c1) = (p.len() as u32, p.len() as u32 + 1);
    p.push([0.0, 0.0, 0.0]);
    p.push([len, 0.0, 0.0]);
    let mut t = Vec::new();
    let at = |i: usize, k: usize| (i * around + k % around) as u32;
    for i in 0..rings - 1 {
        for k in 0..around {
            t.push([at(i, k), at(i, k + 1), at(i + 1, k + 1)]);
            t.push([at(i, k), at(i + 1, k + 1), at(i + 1, k)]);
        }
    }
    for k in 0..around {
        t.push([c0, at(0, k + 1), at(0, k)]);
        t.push([c1, at(rings - 1, k), at(rings - 1, k + 1)]);
    }
    (p, t)
}

#[test]
fn bone_segments_follow_the_children_and_leaves_continue_their_parent() {
    let s = Skeleton {
        joints: vec![
            joint("root", None, [0.0, 0.0, 0.0]),
            joint("a", Some(0), [0.0, 1.0, 0.0]),
            joint("b", Some(0), [1.0, 0.0, 0.0]),
            joint("tip", Some(1), [0.0, 2.0, 0.0]),
        ],
    };
    // No mesh to leave: the leaf runs on for half its parent bone.
    let segs = segments(&s, |_, _| None);
    let of = |j: usize| segs.iter().filter(|g| g.joint == j).count();
    assert_eq!((of(0), of(1), of(2), of(3)), (2, 1, 1, 1));
    let tip = segs.iter().find(|g| g.joint == 3).unwrap();
    assert!((tip.b - glam::DVec3::new(0.0, 2.5, 0.0)).length() < 1e-12);
    // With a surface 0.3 beyond the tip, the leaf ends there.
    let segs = segments(&s, |_, _| Some(0.3));
    let tip = segs.iter().find(|g| g.joint == 3).unwrap();
    assert!((tip.b - glam::DVec3::new(0.0, 2.3, 0.0)).length() < 1e-12);
}

#[test]
fn bone_heat_on_a_tube_is_normalised_local_and_scale_free() {
    let run = |scale: f32| {
        let (p, t) = tube(3.0, 0.3, 61, 24);
        let p: Vec<[f32; 3]> = p.iter().map(|q| q.map(|x| x * scale)).collect();
        let s = Skeleton {
            joints: vec![
                joint("j0", None, [0.2 * scale, 0.0, 0.0]),
                joint("j1", Some(0), [1.5 * scale, 0.0, 0.0]),
                joint("j2", Some(1), [2.5 * scale, 0.0, 0.0]),
            ],
        };
        let sk = heat(&p, &t, &vec![0u32; p.len()], &s);
        (p, sk)
    };
    let (p, sk) = run(1.0);
    assert_eq!(sk.report.unseen_vertices, 0, "{:?}", sk.report);
    assert!(sk.report.relative_residual_max < 1e-8);
    let w_of = |v: usize, j: u32| sk.weights[v].iter().find(|x| x.0 == j).map_or(0.0, |x| x.1);
    for (v, list) in sk.weights.iter().enumerate() {
        let s: f32 = list.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() <= 1e-6, "vertex {v}: sum {s}");
        assert!(!list.is_empty() && list.len() <= 4);
        assert!(list.iter().all(|x| x.1 > 0.0));
        // Each stretch of the tube belongs to the bone running through it.
        let x = p[v][0];
        if (0.3..1.2).contains(&x) {
            assert!(w_of(v, 0) > 0.6, "x {x}: {list:?}");
        }
        if (1.8..2.2).contains(&x) {
            assert!(w_of(v, 1) > 0.6, "x {x}: {list:?}");
        }
        if x > 2.8 {
            assert!(w_of(v, 2) > 0.6, "x {x}: {list:?}");
        }
    }
    // j1's weight rises and falls smoothly along the tube (one ring: vertex 24 i + 0), up to a
    // wobble of < 0.005 on its plateau (measured 0.0043).
    let profile: Vec<f32> = (0..61).map(|i| w_of(24 * i, 1)).collect();
    let peak = profile
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    assert!(profile[..=peak].windows(2).all(|w| w[1] >= w[0] - 0.005));
    assert!(profile[peak..].windows(2).all(|w| w[1] <= w[0] + 0.005));
    // The same tube a thousand times smaller gets the same weights.
    let (_, small) = run(1e-3);
    for (a, b) in sk.weights.iter().zip(&small.weights) {
        for (x, y) in a.iter().zip(b) {
            assert_eq!(x.0, y.0);
            assert!((x.1 - y.1).abs() < 1e-3, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn a_leaf_joint_outside_the_body_takes_no_weight() {
    // A tube to x = 3 whose last bone ends in a marker 0.3 beyond its cap (an armature's tail,
    // a Mixamo *_End joint): the cap belongs to j2, not to the marker.
    let (p, t) = tube(3.0, 0.3, 61, 24);
    let s = Skeleton {
        joints: vec![
            joint("j0", None, [0.2, 0.0, 0.0]),
            joint("j1", Some(0), [1.5, 0.0, 0.0]),
            joint("j2", Some(1), [2.5, 0.0, 0.0]),
            joint("end", Some(2), [3.3, 0.0, 0.0]),
        ],
    };
    let sk = heat(&p, &t, &vec![0u32; p.len()], &s);
    assert_eq!(sk.report.segments, 3, "the marker has no bone of its own");
    for (v, list) in sk.weights.iter().enumerate() {
        assert!(
            list.iter().all(|x| x.0 != 3),
            "vertex {v} at {:?}: {list:?}",
            p[v]
        );
        if p[v][0] > 2.8 {
            assert!(list[0].0 == 2 && list[0].1 > 0.9, "vertex {v}: {list:?}");
        }
    }
}

#[test]
fn an_eyeball_moves_with_its_eye_and_the_face_with_the_head() {
    // A head (unit sphere) with two eyeballs inside it, separate parts, one eye joint in each;
    // the head joint low in the sphere, its crown above.
    let (hp, ht) = autorig::testing::icosphere(3);
    let (ep, et) = autorig::testing::icosphere(2);
    let (mut p, mut t) = (hp.clone(), ht.clone());
    let mut comp = vec![0u32; hp.len()];
    let eyes = [[0.3f32, 0.2, 0.7], [-0.3, 0.2, 0.7]];
    for (k, c) in eyes.iter().enumerate() {
        let base = p.len() as u32;
        p.extend(
            ep.iter()
                .map(|q| [0.15 * q[0] + c[0], 0.15 * q[1] + c[1], 0.15 * q[2] + c[2]]),
        );
        t.extend(et.iter().map(|f| f.map(|i| i + base)));
        comp.extend(std::iter::repeat_n(k as u32 + 1, ep.len()));
    }
    let s = Skeleton {
        joints: vec![
            joint("head", None, [0.0, -0.5, 0.0]),
            joint("crown", Some(0), [0.0, 0.8, 0.0]),
            joint("eye_l", Some(0), eyes[0]),
            joint("eye_r", Some(0), eyes[1]),
        ],
    };
    let segs = segments(&s, |_, _| None);
    for j in [2, 3] {
        let eye: Vec<_> = segs.iter().filter(|g| g.joint == j).collect();
        assert!(
            eye.len() == 1 && eye[0].eye && eye[0].a == eye[0].b,
            "{eye:?}"
        );
    }
    let sk = heat(&p, &t, &comp, &s);
    for (v, list) in sk.weights.iter().enumerate() {
        match comp[v] {
            0 => assert!(list.iter().all(|x| x.0 < 2), "head vertex {v}: {list:?}"),
            c => assert_eq!(list, &vec![(c + 1, 1.0)], "eyeball vertex {v}"),
        }
    }
}

/// Writes a gt rig's bind mesh as an OBJ.
fn gt_obj(gt: &std::path::Path, out: &std::path::Path) {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(gt).unwrap()).unwrap();
    let mut s = String::new();
    for p in v["vertices"].as_array().unwrap() {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in v["triangles"].as_array().unwrap() {
        let i = |k: usize| t[k].as_u64().unwrap() + 1;
        s += &format!("f {} {} {}\n", i(0), i(1), i(2));
    }
    std::fs::write(out, s).unwrap();
}

/// Issue 5, done-when 1: with the artist skeleton given, the L1 distance to the artist weights
/// is no worse than Blender's Automatic Weights on the same skeleton and mesh. Blender 3.4 here
/// (benches/peers/skin.py, same bone ends): 0.230 on CesiumMan, 0.780 on the MakeHuman body;
/// autorig measured 0.198 and 0.673 (facing-distance heat, c = 4, BENCHMARKS.md 2026-12-21).
#[test]
fn skinning_with_the_artist_skeleton_is_no_worse_than_blender() {
    for (file, blender) in [("CesiumMan.json", 0.230), ("makehuman_cmu.json", 0.780)] {
        let Some(gt) = shared(&format!("gt/{file}")) else {
            report("SKIPPED skinning_with_the_artist_skeleton_is_no_worse_than_blender: ../shared/data/gt is not here");
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let (obj, glb) = (dir.path().join("body.obj"), dir.path().join("rig.glb"));
        gt_obj(&gt, &obj);
        rig_cpu(&obj, &glb, &["--skeleton", gt.to_str().unwrap()]);
        let s = eval_json(&glb, &gt);
        let skin = &s["skin"];
        assert_eq!(
            skin["matched_by"], "name",
            "{file}: the given joints keep their names"
        );
        let l1 = skin["l1_mean"].as_f64().unwrap();
        report(&format!(
            "skin {file} with the artist skeleton: L1 {l1:.4} (Blender here {blender}), precision {:.3}, recall {:.3}",
            skin["precision"].as_f64().unwrap(),
            skin["recall"].as_f64().unwrap()
        ));
        assert!(l1 <= blender, "{file}: L1 {l1} against Blender's {blender}");
    }
}

/// Issue 5, done-when 3: every vertex of the ogre scan (44 components once cleaned) gets weights
/// summing to 1 ± 1e-6, and the report counts the vertices that fell back.
#[test]
fn every_vertex_of_a_many_component_scan_gets_weights() {
    let Some(ogre) = shared("scans/ogre.obj") else {
        report("SKIPPED every_vertex_of_a_many_component_scan_gets_weights: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (glb, rep) = (dir.path().join("ogre.glb"), dir.path().join("report.json"));
    rig_cpu(&ogre, &glb, &["--report", rep.to_str().unwrap()]);
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    let skin = &r["skin"];
    let rig = autorig::skeleton::eval::load_rig(&glb).unwrap();
    let w = rig.weights.expect("the glb is skinned");
    assert_eq!(w.len() as u64, skin["vertices"].as_u64().unwrap());
    for (v, list) in w.iter().enumerate() {
        let s: f64 = list.iter().map(|x| x.1 as f64).sum();
        assert!((s - 1.0).abs() <= 1e-6, "vertex {v}: {list:?}");
    }
    report(&format!(
        "skin ogre: {} vertices in {} components all weighted; {} hidden from their nearest bone, {} components with no vertex seeing one, {} zero-weight fallbacks",
        w.len(),
        skin["components"],
        skin["unseen_vertices"],
        skin["unseen_components"],
        skin["zero_vertices"]
    ));
    assert!(skin["components"].as_u64().unwrap() > 40);
    crate::support::validate_gltf("the ogre rig", &glb);
}

/// Issue 5, done-when 4: Blender's own glTF importer reads the rig (one armature, a vertex group
/// for every bone, rotating one upper arm moves that arm and not the other). Runs where
/// AUTORIG_BLENDER names the Blender binary (CI sets it); otherwise reports itself skipped.
#[test]
fn blender_imports_the_rigged_glb() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("cesium.glb");
    let m = data("CesiumMan.glb");
    rig_cpu(&m, &glb, &[]);
    let Some((ok, line)) = crate::support::blender("blender_check.py", &glb, "BLENDER_CHECK ")
    else {
        report("SKIPPED blender_imports_the_rigged_glb: set AUTORIG_BLENDER to a Blender binary");
        return;
    };
    report(&format!("blender import: {line}"));
    assert!(ok, "{line}");
}

/// Writes a GLB of two tube parts, each under its own node (the second translated along +x to
/// continue the first), so the rig is written with one skin per part node.
fn two_part_glb(path: &std::path::Path) -> usize {
    let (p, t) = tube(1.0, 0.1, 12, 10);
    let mut bin = Vec::new();
    for v in &p {
        for c in v {
            bin.extend(c.to_le_bytes());
        }
    }
    let pos_len = bin.len();
    for tri in &t {
        for i in tri {
            bin.extend(i.to_le_bytes());
        }
    }
    let idx_len = bin.len() - pos_len;
    let (lo, hi) = ([0.0, -0.1, -0.1], [1.0, 0.1, 0.1]);
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "first", "mesh": 0},
            {"name": "second", "mesh": 0, "translation": [1.0, 0.0, 0.0]}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": p.len(), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": t.len() * 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": pos_len},
            {"buffer": 0, "byteOffset": pos_len, "byteLength": idx_len}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    let mut js = serde_json::to_vec(&json).unwrap();
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend(((12 + 8 + js.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend((js.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&js);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin);
    std::fs::write(path, glb).unwrap();
    2 * p.len()
}

/// Issue 19: a character made of parts is written with a skin per part node; reading the rig
/// back (`autorig eval`, `preview --weights`) takes the weights of every part, not only of the
/// first skin's: each vertex's weights sum to 1, and the far end of the second part follows
/// the last joint.
#[test]
fn the_weights_of_every_part_are_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, skel, out) = (
        dir.path().join("two.glb"),
        dir.path().join("skel.json"),
        dir.path().join("rig.glb"),
    );
    let vertices = two_part_glb(&mesh);
    let joints = serde_json::json!({"joints": [
        {"name": "a", "canonical": null, "parent": -1, "position": [0.0, 0.0, 0.0]},
        {"name": "b", "canonical": null, "parent": 0, "position": [1.0, 0.0, 0.0]},
        {"name": "c", "canonical": null, "parent": 1, "position": [2.0, 0.0, 0.0]}
    ]});
    std::fs::write(&skel, serde_json::to_vec(&joints).unwrap()).unwrap();
    rig_cpu(&mesh, &out, &["--skeleton", skel.to_str().unwrap()]);
    let (doc, _) = crate::textured::glb_parts(&out);
    assert_eq!(
        doc["skins"].as_array().unwrap().len(),
        2,
        "a skin per part node"
    );
    let rig = autorig::skeleton::eval::load_rig(&out).unwrap();
    let w = rig.weights.expect("the glb is skinned");
    assert_eq!(w.len(), vertices);
    for (v, list) in w.iter().enumerate() {
        let s: f64 = list.iter().map(|x| x.1 as f64).sum();
        assert!((s - 1.0).abs() <= 1e-5, "vertex {v}: {list:?}");
    }
    let (pos, _) = rig.mesh.expect("the mesh");
    let names: Vec<&str> = rig
        .skeleton
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    let on = |v: usize| -> Vec<&str> { w[v].iter().map(|x| names[x.0 as usize]).collect() };
    let by_x = |a: &usize, b: &usize| pos[*a][0].total_cmp(&pos[*b][0]);
    let (near, far) = (
        (0..pos.len()).min_by(by_x).unwrap(),
        (0..pos.len()).max_by(by_x).unwrap(),
    );
    // The first part's near end follows the bone a → b alone; the second part's far end has
    // nothing of it.
    assert_eq!(on(near), ["a"], "{:?}", w[near]);
    assert!(
        !on(far).contains(&"a") && !on(far).is_empty(),
        "{:?}",
        w[far]
    );
    let e = eval_json(&out, &out);
    assert_eq!(e["skin"]["l1_mean"].as_f64(), Some(0.0), "{}", e["skin"]);
    report(&format!(
        "two-part rig: {} skins, all {} vertices weighted when read back",
        doc["skins"].as_array().unwrap().len(),
        w.len()
    ));
}

/// Issue 19, done-when 2's measure: `part_agreement` is the share of vertices whose strongest
/// joint is on the artist's body part. The canonical joints fall into the six parts, and a rig
/// that gives one of two arm vertices to the other arm agrees on half of them.
#[test]
fn body_part_agreement_counts_vertices_weighted_across_parts() {
    use autorig::skeleton::eval::{body_part, evaluate_rigs, Rig};
    let mut parts: Vec<&str> = autorig::skeleton::CANONICAL
        .iter()
        .map(|c| body_part(Some(c)))
        .collect();
    parts.sort();
    parts.dedup();
    assert_eq!(
        parts,
        [
            "head",
            "left arm",
            "left leg",
            "right arm",
            "right leg",
            "torso"
        ]
    );
    assert_eq!(body_part(Some("left_shoulder")), "torso");
    assert_eq!(body_part(Some("right_hand")), "right arm");
    assert_eq!(body_part(Some("left_toes")), "left leg");
    let named = |name: &str, canonical: &str, parent: Option<usize>, x: f32| Joint {
        name: name.into(),
        canonical: Some(canonical.into()),
        parent,
        position: [x, 1.0, 0.0],
    };
    let skeleton = Skeleton {
        joints: vec![
            named("hips", "hips", None, 0.0),
            named("l", "left_upper_arm", Some(0), 1.0),
            named("r", "right_upper_arm", Some(0), -1.0),
        ],
    };
    let mesh = Some((
        vec![[1.5f32, 1.0, 0.0], [-1.5, 1.0, 0.0]],
        vec![[0u32, 1, 0]],
    ));
    let rig = |w: Vec<Vec<(u32, f32)>>| Rig {
        skeleton: skeleton.clone(),
        mesh: mesh.clone(),
        bbox_max_dim: Some(3.0),
        weights: Some(w),
        poses: Vec::new(),
    };
    let reference = rig(vec![vec![(1, 1.0)], vec![(2, 1.0)]]);
    let pred = rig(vec![vec![(1, 0.9), (2, 0.1)], vec![(1, 0.6), (2, 0.4)]]);
    let s = evaluate_rigs(&pred, &reference).skin.unwrap();
    assert!(
        (s.part_agreement - 0.5).abs() < 1e-12,
        "{}",
        s.part_agreement
    );
    let s = evaluate_rigs(&reference, &reference).skin.unwrap();
    assert_eq!(s.part_agreement, 1.0);
}
