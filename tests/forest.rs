//! Issue 19: a given skeleton may be a forest (several roots: IK-driven feet as separate roots,
//! say) listed in any order. `rig --skeleton` rigs it parents first with each root kept, writes
//! the file's names and order back, and the glTF hangs the trees under one node that is not a
//! joint, so the skin has the common root glTF requires.

use crate::support::{autorig, data, report, rig_cpu, shared, validate_gltf};
use autorig::skeleton::eval::load_rig;
use autorig::skeleton::{Joint, Skeleton};
use std::path::{Path, PathBuf};

/// A skeleton JSON's joints in the file's order: (name, parent index or -1, position).
fn file_joints(path: &Path) -> Vec<(String, i64, [f32; 3])> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            let p = j["position"].as_array().unwrap();
            (
                j["name"].as_str().unwrap().to_string(),
                j["parent"].as_i64().unwrap_or(-1),
                std::array::from_fn(|k| p[k].as_f64().unwrap() as f32),
            )
        })
        .collect()
}

/// Writes `joints` (name, parent, position) as a skeleton JSON with canonical names.
fn write_joints(path: &Path, joints: &[(String, i64, [f32; 3])]) {
    let list: Vec<serde_json::Value> = joints
        .iter()
        .map(|(n, p, x)| {
            let canonical = autorig::skeleton::eval::canonical_name(n);
            serde_json::json!({"name": n, "canonical": canonical, "parent": p, "position": x})
        })
        .collect();
    std::fs::write(
        path,
        serde_json::to_vec(&serde_json::json!({ "joints": list })).unwrap(),
    )
    .unwrap();
}

/// CesiumMan's own skeleton (`rig -o own.json`), in `dir`.
fn own_skeleton(dir: &Path) -> PathBuf {
    let own = dir.join("own.json");
    rig_cpu(&data("CesiumMan.glb"), &own, &[]);
    own
}

/// `own` made a forest of three trees, in a shuffled order: the left foot detached as an IK
/// foot (a root, its toes below it) with its toes listed first, before it; the right toes
/// detached too, a lone root listed last (where the validator's common-root check looks).
fn forest_of(own: &Path, out: &Path) {
    let mut js = file_joints(own);
    let idx = |js: &[(String, i64, [f32; 3])], n: &str| js.iter().position(|j| j.0 == n).unwrap();
    let (lf, rt) = (idx(&js, "left_foot"), idx(&js, "right_toes"));
    js[lf].1 = -1;
    js[rt].1 = -1;
    for j in js.iter_mut() {
        if j.1 < 0 && j.0 != "hips" {
            j.0 = format!("IK_{}", j.0);
        }
    }
    assert_eq!(rt, js.len() - 1, "the right toes are the last joint");
    // Move the left toes to the front, renumbering the parents.
    let lt = idx(&js, "left_toes");
    let mut order: Vec<usize> = (0..js.len()).collect();
    order.remove(lt);
    order.insert(0, lt);
    let new_of = autorig::skeleton::inverse_permutation(&order);
    let shuffled: Vec<_> = order
        .iter()
        .map(|&o| {
            let (n, p, x) = js[o].clone();
            (n, if p < 0 { -1 } else { new_of[p as usize] as i64 }, x)
        })
        .collect();
    assert!(shuffled[0].1 > 0, "a child before its parent");
    write_joints(out, &shuffled);
}

/// The output's first skin: its joints' node names in the skin's order, the node it names as
/// its skeleton, and for that node (name, is a joint, has a mesh, is an ancestor of every joint).
fn skin_of(glb: &Path) -> (Vec<String>, (String, bool, bool, bool)) {
    let doc = gltf::Gltf::open(glb).unwrap().document;
    let mut parent = vec![None; doc.nodes().len()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let skin = doc.skins().next().expect("a skin");
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let names = skin
        .joints()
        .map(|j| j.name().unwrap_or("").to_string())
        .collect();
    let top = skin.skeleton().expect("the skin names its skeleton root");
    let below = |mut n: usize| loop {
        if n == top.index() {
            return true;
        }
        match parent[n] {
            Some(p) => n = p,
            None => return false,
        }
    };
    let info = (
        top.name().unwrap_or("").to_string(),
        joints.contains(&top.index()),
        top.mesh().is_some(),
        joints.iter().all(|&j| below(j)),
    );
    (names, info)
}

/// Joint by joint (same order): names and parents equal, positions within `tol`.
fn assert_same_skeleton(a: &Skeleton, b: &Skeleton, tol: f32) {
    assert_eq!(a.joints.len(), b.joints.len());
    for (x, y) in a.joints.iter().zip(&b.joints) {
        assert_eq!((&x.name, x.parent), (&y.name, y.parent));
        assert!(
            (0..3).all(|k| (x.position[k] - y.position[k]).abs() <= tol),
            "{}: {:?} vs {:?}",
            x.name,
            x.position,
            y.position
        );
    }
}

/// Done-when of the `--skeleton` point: a three-root skeleton in a shuffled order rigs
/// CesiumMan (a glTF, written back whole); the skin lists the file's joints in the file's order
/// under a common non-joint root, reads back as the same forest (names, parents, positions),
/// carries weights on every root's tree, and passes the Khronos validator; the skeleton JSON
/// output is the given file.
#[test]
fn forest_skeleton_rigs_cesium_man_in_its_own_order() {
    let dir = tempfile::tempdir().unwrap();
    let own = own_skeleton(dir.path());
    let forest = dir.path().join("forest.json");
    forest_of(&own, &forest);
    let (glb, json) = (dir.path().join("forest.glb"), dir.path().join("out.json"));
    let f = forest.to_str().unwrap();
    rig_cpu(&data("CesiumMan.glb"), &glb, &["--skeleton", f]);
    rig_cpu(&data("CesiumMan.glb"), &json, &["--skeleton", f]);

    let given = file_joints(&forest);
    let (names, (top, top_is_joint, top_has_mesh, common)) = skin_of(&glb);
    let given_names: Vec<&str> = given.iter().map(|j| j.0.as_str()).collect();
    assert_eq!(names, given_names, "the skin keeps the file's order");
    assert_eq!(top, autorig::export::ARMATURE);
    assert!(
        !top_is_joint && !top_has_mesh && common,
        "a common non-joint root"
    );

    let read = load_rig(&forest).unwrap();
    let out = load_rig(&glb).unwrap();
    assert_eq!(read.skeleton.roots().len(), 3, "every root kept");
    assert_same_skeleton(&out.skeleton, &read.skeleton, 1e-5);
    let written = file_joints(&json);
    assert_eq!(written.len(), given.len());
    for (a, b) in written.iter().zip(&given) {
        assert_eq!((&a.0, a.1), (&b.0, b.1));
        assert!((0..3).all(|k| (a.2[k] - b.2[k]).abs() < 1e-6), "{}", a.0);
    }

    // Each tree moves part of the body: every root's tree is the strongest influence somewhere.
    let w = out.weights.expect("skinned");
    let sk = &out.skeleton;
    let tree_of = |mut j: usize| {
        while let Some(p) = sk.joints[j].parent {
            j = p;
        }
        j
    };
    let mut strongest = vec![0usize; sk.joints.len()];
    for row in &w {
        let s: f32 = row.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() < 1e-5, "{row:?}");
        let best = row.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap().0;
        strongest[tree_of(best as usize)] += 1;
    }
    for r in sk.roots() {
        report(&format!(
            "forest: tree of '{}' strongest on {} of {} vertices",
            sk.joints[r].name,
            strongest[r],
            w.len()
        ));
        assert!(strongest[r] > 0, "{} moves nothing", sk.joints[r].name);
    }
    validate_gltf("forest rig of CesiumMan", &glb);
}

/// The plain-mesh writer (`export::glb`, used for OBJ/PLY/STL/OFF inputs) with a two-root
/// skeleton listed child first: the same common root, read back as given, valid; a one-root
/// skeleton gets no extra node.
#[test]
fn forest_in_the_plain_mesh_writer() {
    let dir = tempfile::tempdir().unwrap();
    let positions = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let triangles = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let j = |name: &str, parent: Option<usize>, p: [f32; 3]| Joint {
        name: name.into(),
        canonical: None,
        parent,
        position: p,
    };
    let forest = Skeleton {
        joints: vec![
            j("tip", Some(2), [0.0, 0.0, 0.9]),
            j("base", None, [0.1, 0.1, 0.1]),
            j("ik", None, [0.2, 0.2, 0.5]),
        ],
    };
    let weights = vec![
        vec![(1, 1.0)],
        vec![(1, 0.5), (2, 0.5)],
        vec![(2, 1.0)],
        vec![(0, 0.75), (2, 0.25)],
    ];
    for (name, sk, extra) in [
        ("forest", forest.clone(), true),
        (
            "tree",
            {
                let mut t = forest.clone();
                t.joints[2].parent = Some(1);
                t
            },
            false,
        ),
    ] {
        let bytes = autorig::export::glb(
            &positions,
            &triangles,
            &sk,
            Some(&weights),
            autorig::export::Names::Source,
        );
        let path = dir.path().join(format!("{name}.glb"));
        std::fs::write(&path, bytes).unwrap();
        let (names, (top, top_is_joint, _, common)) = skin_of(&path);
        assert_eq!(names, ["tip", "base", "ik"], "{name}");
        assert!(common, "{name}");
        assert_eq!(top == autorig::export::ARMATURE, extra, "{name}: {top}");
        assert_eq!(top_is_joint, !extra, "{name}");
        let read = load_rig(&path).unwrap();
        let (sorted, remap) = sk.parents_first().unwrap();
        assert_same_skeleton(&read.skeleton, &sorted, 1e-6);
        let w = read.weights.unwrap();
        for (v, row) in weights.iter().enumerate() {
            let want: Vec<(u32, f32)> = row
                .iter()
                .map(|&(j, x)| (remap[j as usize] as u32, x))
                .collect();
            assert_eq!(w[v], want, "{name}: vertex {v}");
        }
        validate_gltf(&format!("plain-mesh {name}"), &path);
    }
}

const ONE_JOINT_BVH: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition \
     Yposition Zposition Zrotation Yrotation Xrotation\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\n\
     MOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 0 0 0 0\n";

/// Retargeting a BVH clip needs a single root: `rig --bvh` with a forest is refused before any
/// work, in one line naming the skeleton file, and writes nothing; `animate` on a forest rig is
/// refused naming the rig.
#[test]
fn a_forest_is_refused_for_retargeting_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let own = own_skeleton(dir.path());
    let forest = dir.path().join("forest.json");
    forest_of(&own, &forest);
    let clip = dir.path().join("one.bvh");
    std::fs::write(&clip, ONE_JOINT_BVH).unwrap();
    let out = dir.path().join("anim.glb");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        data("CesiumMan.glb").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--skeleton",
        forest.to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
    ]);
    assert!(code != 0 && code != 101, "{code}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("forest.json") && err.contains("3 roots") && err.contains("single root"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");

    let glb = dir.path().join("forest.glb");
    rig_cpu(
        &data("CesiumMan.glb"),
        &glb,
        &["--skeleton", forest.to_str().unwrap()],
    );
    let (code, _, err) = autorig(&[
        "animate",
        glb.to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(code != 0 && code != 101, "{code}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("forest.glb") && err.contains("3 roots"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}

/// A skeleton given child-first is written in its own order, and the animation follows the
/// joints, not the slots: `rig --bvh` with CesiumMan's skeleton reversed poses every joint where
/// the same skeleton in parents-first order does.
#[test]
fn a_skeleton_in_its_own_order_animates_as_the_sorted_one() {
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report("SKIPPED a_skeleton_in_its_own_order_animates: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let own = own_skeleton(dir.path());
    let js = file_joints(&own);
    let n = js.len() as i64;
    let reversed: Vec<_> = js
        .iter()
        .rev()
        .map(|(name, p, x)| (name.clone(), if *p < 0 { -1 } else { n - 1 - p }, *x))
        .collect();
    let rev = dir.path().join("reversed.json");
    write_joints(&rev, &reversed);
    let c = clip.to_str().unwrap();
    let (a, b) = (dir.path().join("a.glb"), dir.path().join("b.glb"));
    rig_cpu(
        &data("CesiumMan.glb"),
        &a,
        &["--skeleton", own.to_str().unwrap(), "--bvh", c],
    );
    rig_cpu(
        &data("CesiumMan.glb"),
        &b,
        &["--skeleton", rev.to_str().unwrap(), "--bvh", c],
    );
    let (names, _) = skin_of(&b);
    let rev_names: Vec<&str> = reversed.iter().map(|j| j.0.as_str()).collect();
    assert_eq!(names, rev_names, "written in the given order");
    let posed = |glb: &Path, k: usize| {
        let rig = load_rig(glb).unwrap();
        let (local, root, _) = autorig::motion::gltf_anim::read_pose(glb, k).unwrap();
        let (mesh, _) = rig.mesh.clone().unwrap();
        let w = rig.weights.clone().unwrap();
        let (_, s) = autorig::motion::gltf_anim::pose(&mesh, &rig.skeleton, &w, &local, root);
        s
    };
    let mut worst = 0f32;
    for k in [0, 400, 1200] {
        let (pa, pb) = (posed(&a, k), posed(&b, k));
        for ja in &pa.joints {
            let jb = pb.joints.iter().find(|j| j.name == ja.name).unwrap();
            let d = (0..3)
                .map(|i| (ja.position[i] - jb.position[i]).powi(2))
                .sum::<f32>()
                .sqrt();
            worst = worst.max(d);
        }
    }
    report(&format!(
        "reversed skeleton animated: joints at most {worst:.2e} from the sorted one's"
    ));
    assert!(worst < 1e-4, "{worst}");
}

/// A given skeleton whose names say nothing of the body ("J_Bip_L_UpperArm_78" style) keeps its
/// canonical names in the written file (node extras), so `eval`, `preview` and retargeting read
/// the same humanoid back: the preview's front view faces the character, left on the right.
#[test]
fn opaque_joint_names_keep_their_canonical_names_in_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let own = own_skeleton(dir.path());
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&own).unwrap()).unwrap();
    let mut v = v;
    for (k, j) in v["joints"].as_array_mut().unwrap().iter_mut().enumerate() {
        j["name"] = serde_json::json!(format!("J_{k:02}"));
    }
    let given = dir.path().join("opaque.json");
    std::fs::write(&given, serde_json::to_vec(&v).unwrap()).unwrap();
    let glb = dir.path().join("opaque.glb");
    rig_cpu(
        &data("CesiumMan.glb"),
        &glb,
        &["--skeleton", given.to_str().unwrap()],
    );
    let back = load_rig(&glb).unwrap().skeleton;
    let want: Vec<(String, Option<String>)> = v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            (
                j["name"].as_str().unwrap().to_string(),
                j["canonical"].as_str().map(str::to_string),
            )
        })
        .collect();
    let got: Vec<(String, Option<String>)> = back
        .joints
        .iter()
        .map(|j| (j.name.clone(), j.canonical.clone()))
        .collect();
    assert!(
        want.iter().any(|(_, c)| c.is_some()),
        "the own skeleton has canonical names"
    );
    assert_eq!(
        got, want,
        "names and canonical names read back from the file"
    );
    report("forest: opaque joint names keep their canonical names through the .glb");
}
