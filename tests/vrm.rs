//! Issue 22, "VRM output": `rig -o avatar.vrm` writes a VRM 1.0 file (the `VRMC_vrm` extension:
//! specVersion 1.0, meta, the humanoid bones of the named joints) that the Khronos validator
//! accepts; the figure stands as VRM's T-pose rules ask (feet at Y = 0, facing +Z, hips above
//! the origin, metres); `--vrm-meta` overrides the meta defaults; a rig without the required
//! bones is refused in one line and writes nothing.

use crate::support::{autorig, data, report, rig_cpu, validate_gltf};
use crate::textured::glb_parts;
use serde_json::Value;
use std::collections::HashSet;
use std::path::Path;

/// The bones VRM 1.0 requires (vrm-specification, VRMC_vrm-1.0/humanoid.md).
pub const REQUIRED: [&str; 15] = [
    "hips",
    "spine",
    "head",
    "leftUpperArm",
    "leftLowerArm",
    "leftHand",
    "rightUpperArm",
    "rightLowerArm",
    "rightHand",
    "leftUpperLeg",
    "leftLowerLeg",
    "leftFoot",
    "rightUpperLeg",
    "rightLowerLeg",
    "rightFoot",
];

/// The world matrix (column-major 4 × 4) of every node of `doc`'s scene.
fn world_matrices(doc: &Value) -> Vec<[[f64; 4]; 4]> {
    let nodes = doc["nodes"].as_array().unwrap();
    let local = |n: &Value| -> [[f64; 4]; 4] {
        let v = |k: &str, d: &[f64]| -> Vec<f64> {
            n[k].as_array()
                .map(|a| a.iter().map(|x| x.as_f64().unwrap()).collect())
                .unwrap_or_else(|| d.to_vec())
        };
        if let Some(m) = n["matrix"].as_array() {
            let m: Vec<f64> = m.iter().map(|x| x.as_f64().unwrap()).collect();
            return std::array::from_fn(|c| std::array::from_fn(|r| m[4 * c + r]));
        }
        let t = v("translation", &[0.0; 3]);
        let [x, y, z, w] = v("rotation", &[0.0, 0.0, 0.0, 1.0])[..] else {
            panic!()
        };
        let s = v("scale", &[1.0; 3]);
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y + z * w),
                2.0 * (x * z - y * w),
            ],
            [
                2.0 * (x * y - z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z + x * w),
            ],
            [
                2.0 * (x * z + y * w),
                2.0 * (y * z - x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        let mut m = [[0.0; 4]; 4];
        for c in 0..3 {
            for k in 0..3 {
                m[c][k] = r[c][k] * s[c];
            }
        }
        m[3] = [t[0], t[1], t[2], 1.0];
        m
    };
    let mul = |a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]| {
        let mut m = [[0.0; 4]; 4];
        for c in 0..4 {
            for r in 0..4 {
                m[c][r] = (0..4).map(|k| a[k][r] * b[c][k]).sum();
            }
        }
        m
    };
    let mut world = vec![None; nodes.len()];
    let mut stack: Vec<(usize, [[f64; 4]; 4])> = doc["scenes"][0]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| {
            let i = n.as_u64().unwrap() as usize;
            (i, local(&nodes[i]))
        })
        .collect();
    while let Some((i, m)) = stack.pop() {
        assert!(world[i].is_none(), "node {i} reached twice");
        world[i] = Some(m);
        for c in nodes[i]["children"].as_array().into_iter().flatten() {
            let c = c.as_u64().unwrap() as usize;
            stack.push((c, mul(&m, &local(&nodes[c]))));
        }
    }
    world
        .into_iter()
        .map(|m| m.unwrap_or([[f64::NAN; 4]; 4]))
        .collect()
}

/// Checks a .vrm file's VRM 1.0 structure; returns its `VRMC_vrm` object and each required
/// bone's world position.
fn check_vrm(path: &Path) -> (Value, Vec<(&'static str, [f64; 3])>) {
    let (doc, _) = glb_parts(path);
    assert!(
        doc["extensionsUsed"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e == "VRMC_vrm"),
        "extensionsUsed names VRMC_vrm"
    );
    let vrm = doc["extensions"]["VRMC_vrm"].clone();
    assert_eq!(vrm["specVersion"], "1.0");
    let meta = &vrm["meta"];
    assert!(!meta["name"].as_str().unwrap().is_empty());
    assert!(meta["authors"]
        .as_array()
        .unwrap()
        .iter()
        .any(|a| !a.as_str().unwrap().is_empty()));
    assert_eq!(meta["licenseUrl"], "https://vrm.dev/licenses/1.0/");
    let bones = vrm["humanoid"]["humanBones"].as_object().unwrap();
    let n_nodes = doc["nodes"].as_array().unwrap().len();
    let joints: HashSet<u64> = doc["skins"][0]["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_u64().unwrap())
        .collect();
    let mut seen = HashSet::new();
    for (name, b) in bones {
        let node = b["node"].as_u64().unwrap_or_else(|| panic!("{name}: {b}"));
        assert!(
            (node as usize) < n_nodes,
            "{name}: node {node} of {n_nodes}"
        );
        assert!(
            joints.contains(&node),
            "{name}: node {node} is a joint of the skin"
        );
        assert!(
            seen.insert(node),
            "{name}: node {node} is another bone's too"
        );
        assert_eq!(
            doc["nodes"][node as usize]["name"], *name,
            "VRM joint names"
        );
    }
    let world = world_matrices(&doc);
    let at: Vec<(&str, [f64; 3])> = REQUIRED
        .iter()
        .map(|&b| {
            let node = bones
                .get(b)
                .unwrap_or_else(|| panic!("required bone {b} missing: {bones:?}"))["node"]
                .as_u64()
                .unwrap() as usize;
            let m = world[node];
            (b, [m[3][0], m[3][1], m[3][2]])
        })
        .collect();
    (vrm, at)
}

/// Done-when 3 (the validator part) and the T-pose rules: CesiumMan as a VRM 1.0 with a
/// `--vrm-meta` file: every required bone a distinct joint node, the meta fields given (and
/// the defaults for the others), the validator clean, the figure upright on Y = 0 facing +Z
/// with its hips above the origin.
#[test]
fn a_rig_is_written_as_a_vrm_1_0_avatar() {
    let dir = tempfile::tempdir().unwrap();
    let meta = dir.path().join("meta.json");
    std::fs::write(
        &meta,
        r#"{"name": "Cesium Man", "version": "2", "authors": ["Cesium"],
            "copyrightInformation": "CC BY 4.0, Cesium", "creditNotation": "required"}"#,
    )
    .unwrap();
    let out = dir.path().join("cesium.vrm");
    rig_cpu(
        &data("CesiumMan.glb"),
        &out,
        &["--vrm-meta", meta.to_str().unwrap()],
    );
    let (vrm, at) = check_vrm(&out);
    let m = &vrm["meta"];
    assert_eq!(m["name"], "Cesium Man");
    assert_eq!(m["version"], "2");
    assert_eq!(m["authors"], serde_json::json!(["Cesium"]));
    assert_eq!(m["avatarPermission"], "onlyAuthor", "the default stays");
    assert_eq!(m["commercialUsage"], "personalNonProfit");
    let pos = |b: &str| at.iter().find(|x| x.0 == b).unwrap().1;
    let (hips, head) = (pos("hips"), pos("head"));
    let (lh, rh) = (pos("leftHand"), pos("rightHand"));
    let (lf, rf) = (pos("leftFoot"), pos("rightFoot"));
    assert!(
        head[1] - hips[1] > 0.2,
        "upright: hips {hips:?}, head {head:?}"
    );
    assert!(
        hips[0].abs() < 1e-6 && hips[2].abs() < 1e-6,
        "hips above the origin: {hips:?}"
    );
    assert!(
        lh[0] > 0.2 && rh[0] < -0.2,
        "left hand at +X (facing +Z): {lh:?} {rh:?}"
    );
    assert!(
        lf[1] >= 0.0 && rf[1] >= 0.0 && lf[1] < 0.2,
        "on the ground: {lf:?} {rf:?}"
    );
    assert!(
        (1.0..2.5).contains(&(head[1] + 0.1)),
        "metres: head at {head:?}"
    );
    report(&format!(
        "cesium.vrm: {} humanoid bones (15 required); hips {hips:.3?}, head {head:.3?}, \
         left hand {lh:.3?}, feet {lf:.3?} {rf:.3?}",
        vrm["humanoid"]["humanBones"].as_object().unwrap().len()
    ));
    validate_gltf("the CesiumMan VRM", &out);
}

/// An OBJ declares no unit: the textured fixture (MakeHuman's decimetres) is stood in metres
/// by a power of ten, with a notice saying so, and keeps its texture in the .vrm.
#[test]
fn an_obj_without_units_is_scaled_to_metres() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("human.vrm");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        data("textured-human.obj").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("declares no unit") && err.contains("decimetres"),
        "{err}"
    );
    let (vrm, at) = check_vrm(&out);
    assert_eq!(vrm["meta"]["name"], "textured-human", "the default name");
    assert_eq!(vrm["meta"]["authors"], serde_json::json!(["unknown"]));
    let head = at.iter().find(|x| x.0 == "head").unwrap().1;
    assert!((1.0..2.2).contains(&head[1]), "metres: head at {head:?}");
    let (doc, _) = glb_parts(&out);
    assert!(doc["images"].as_array().is_some_and(|i| i.len() == 1));
    report(&format!("human.vrm: head at {head:.3?} m"));
    validate_gltf("the textured OBJ VRM", &out);
}

/// A rig VRM cannot carry (a given skeleton without hands and feet) is refused before any work
/// in one line naming the skeleton file and the missing bones, and no file is written; so is
/// a bad --vrm-meta file and --vrm-meta without a .vrm output.
#[test]
fn a_rig_without_the_required_bones_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let skel = dir.path().join("torso.json");
    std::fs::write(
        &skel,
        r#"{"joints": [
            {"name": "h", "canonical": "hips", "parent": -1, "position": [0, 0.9, 0]},
            {"name": "s", "canonical": "spine", "parent": 0, "position": [0, 1.1, 0]},
            {"name": "c", "canonical": "head", "parent": 1, "position": [0, 1.6, 0]}]}"#,
    )
    .unwrap();
    let out = dir.path().join("torso.vrm");
    let m = data("CesiumMan.glb");
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec!["--backend", "cpu", "rig", m.to_str().unwrap()];
        args.extend_from_slice(&["-o", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        autorig(&args)
    };
    let (code, _, err) = run(&["--skeleton", skel.to_str().unwrap()], &out);
    assert!(code != 0 && code != 101, "{code}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("torso.json") && err.contains("leftHand") && err.contains("rightFoot"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");

    let meta = dir.path().join("meta.json");
    std::fs::write(&meta, r#"{"name": "x", "avatarPermission": "anyone"}"#).unwrap();
    let (code, _, err) = run(&["--vrm-meta", meta.to_str().unwrap()], &out);
    assert!(code != 0 && code != 101, "{code}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("meta.json") && err.contains("avatarPermission"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");

    let glb = dir.path().join("x.glb");
    let (code, _, err) = run(&["--vrm-meta", meta.to_str().unwrap()], &glb);
    assert!(
        code != 0 && code != 101 && err.contains(".vrm"),
        "{code}: {err}"
    );
    assert!(!glb.exists());
}
