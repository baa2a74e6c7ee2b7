//! Issue 22, done-when 5: a real web client. three.js in headless Chromium
//! (`tests/tools/web_check.py` driving `tests/tools/web_check.html`) loads the rigged CesiumMan
//! and the animated MakeHuman, finds the SkinnedMesh and its bones, plays the clip for a second,
//! checks that the skinned vertices moved and none became NaN, and fails on any console warning
//! or error. The check needs `AUTORIG_CHROMIUM` (the browser) and `AUTORIG_WEB_MODULES` (a
//! `node_modules` folder with npm's `three` and `@pixiv/three-vrm`), which `.ci/run` sets;
//! without `AUTORIG_CHROMIUM` the tests say they were skipped, and with it set they fail
//! rather than skip when the browser cannot run.

use crate::support::{autorig, data, report, rig_cpu, shared};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The browser and the npm modules, or `None` (reported as a skip) when `AUTORIG_CHROMIUM`
/// is not set. With it set, a missing `AUTORIG_WEB_MODULES` is a failure.
pub fn web_client(test: &str) -> Option<(PathBuf, PathBuf)> {
    let Ok(chromium) = std::env::var("AUTORIG_CHROMIUM") else {
        report(&format!(
            "SKIPPED {test}: set AUTORIG_CHROMIUM to a Chromium binary and AUTORIG_WEB_MODULES \
             to a node_modules folder with three and @pixiv/three-vrm"
        ));
        return None;
    };
    let modules = std::env::var("AUTORIG_WEB_MODULES").unwrap_or_else(|_| {
        panic!("{test}: AUTORIG_CHROMIUM is set but AUTORIG_WEB_MODULES is not")
    });
    Some((PathBuf::from(chromium), PathBuf::from(modules)))
}

/// Runs the three.js page on each model (`vrm`: with three-vrm's `VRMLoaderPlugin`), saving
/// screenshots into `shots`: the exit status and one JSON object per model (the page's
/// figures, its console warnings and errors). Panics when the browser could not be driven.
pub fn web_check(
    client: &(PathBuf, PathBuf),
    models: &[&Path],
    vrm: bool,
    shots: &Path,
) -> (bool, Vec<Value>) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tools/web_check.py");
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(script)
        .arg("--chromium")
        .arg(&client.0)
        .arg("--modules")
        .arg(&client.1)
        .arg("--shots")
        .arg(shots);
    if vrm {
        cmd.arg("--vrm");
    }
    let out = cmd.args(models).output().expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_ne!(
        out.status.code(),
        Some(2),
        "the web check could not drive the browser: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Value> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("WEB "))
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(lines.len(), models.len(), "one line per model: {stdout}");
    (out.status.success(), lines)
}

/// Where the screenshots stay after the run (the test's temporary folder goes).
fn shots() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("web")
}

/// The figures every rigged model must show in three.js.
fn assert_plays(v: &Value, joints: u64) {
    let f = v["file"].as_str().unwrap();
    assert_eq!(v["title"], "done", "{f}: {v}");
    assert_eq!(
        v["console"],
        serde_json::json!([]),
        "{f}: warnings or errors"
    );
    assert_eq!(v["skinned_meshes"], 1, "{f}: {v}");
    assert_eq!(v["bones"], joints, "{f}: {v}");
    assert_eq!(v["nan_vertices"], 0, "{f}: {v}");
    let n = v["vertices"].as_u64().unwrap();
    assert!(
        v["moved_vertices"].as_u64().unwrap() * 2 > n,
        "{f}: most vertices move: {v}"
    );
    assert!(v["max_move_rel"].as_f64().unwrap() > 0.02, "{f}: {v}");
    assert!(
        v["covered_pixels_rel"].as_f64().unwrap() > 0.02,
        "{f}: the rendered frame shows the model: {v}"
    );
}

/// Done-when 5: the rigged CesiumMan (bones bent) and the MakeHuman body animated with the CMU
/// clip (one second played) load in three.js with no warning and deform; the VRM mode reads a
/// plain .glb as "no VRM" with the same skin.
#[test]
fn three_js_plays_the_rigged_cesium_man_and_the_animated_makehuman() {
    const TEST: &str = "three_js_plays_the_rigged_cesium_man_and_the_animated_makehuman";
    let Some(client) = web_client(TEST) else {
        return;
    };
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report(&format!("SKIPPED {TEST}: ../shared/data is not here"));
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let cesium = dir.path().join("cesium_rigged.glb");
    rig_cpu(&data("CesiumMan.glb"), &cesium, &[]);
    let rigged = dir.path().join("makehuman_rigged.glb");
    rig_cpu(&data("makehuman-base.obj"), &rigged, &[]);
    let animated = dir.path().join("makehuman_animated.glb");
    let (code, _, err) = autorig(&[
        "animate",
        rigged.to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
        "-o",
        animated.to_str().unwrap(),
        "--fps",
        "30",
    ]);
    assert_eq!(code, 0, "{err}");

    let started = std::time::Instant::now();
    let (ok, lines) = web_check(&client, &[&cesium, &animated], false, &shots());
    for v in &lines {
        report(&format!("three.js: {v}"));
    }
    assert!(ok, "{lines:?}");
    assert_plays(&lines[0], 21);
    assert_plays(&lines[1], 23); // MakeHuman: two finger bases
    assert!(
        lines[1]["animations"].as_u64().unwrap() >= 1,
        "{}",
        lines[1]
    );
    assert!(lines[1]["clip"]["duration_s"].as_f64().unwrap() > 1.0);
    assert_eq!(lines[1]["motion"], "played 1 s of the first clip");

    // The VRM mode (three-vrm's loader plugin) on a plain glTF: no VRM, the same skin.
    let (ok, vrm) = web_check(&client, &[&cesium], true, &shots());
    report(&format!("three-vrm on a plain .glb: {}", vrm[0]));
    assert!(ok, "{vrm:?}");
    assert_eq!(vrm[0]["vrm"], Value::Null, "{}", vrm[0]);
    assert_plays(&vrm[0], 21);
    report(&format!(
        "three.js checks: {:.1} s for 3 pages in 2 browser runs; screenshots in {}",
        started.elapsed().as_secs_f64(),
        shots().display()
    ));
}

/// The check can fail: a glTF that three.js's loader warns about (a POSITION accessor without
/// its required min/max) and that holds no skin is reported with the warning and a failure.
#[test]
fn three_js_check_fails_on_a_loader_warning() {
    let Some(client) = web_client("three_js_check_fails_on_a_loader_warning") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // One triangle, its buffer a sidecar .bin, its POSITION accessor without min and max.
    let bytes: Vec<u8> = [0f32, 0., 0., 1., 0., 0., 0., 1., 0.]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    std::fs::write(dir.path().join("triangle.bin"), bytes).unwrap();
    let gltf = r#"{"asset":{"version":"2.0"},
        "scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "buffers":[{"byteLength":36,"uri":"triangle.bin"}]}"#;
    let path = dir.path().join("no_bounds.gltf");
    std::fs::write(&path, gltf).unwrap();
    let (ok, lines) = web_check(&client, &[&path], false, dir.path());
    report(&format!("three.js on a warned-about file: {}", lines[0]));
    assert!(!ok);
    let console = lines[0]["console"].to_string();
    assert!(console.contains("Missing min/max properties"), "{console}");
    assert!(
        lines[0]["error"]
            .as_str()
            .unwrap()
            .contains("no SkinnedMesh"),
        "{}",
        lines[0]
    );
}

/// The joints of a .glb/.vrm's first skin.
fn skin_joints(path: &Path) -> u64 {
    let (doc, _) = crate::textured::glb_parts(path);
    doc["skins"][0]["joints"].as_array().unwrap().len() as u64
}

/// Done-when 3, the browser half: the rigged CesiumMan written as `-o x.vrm` loads in
/// three-vrm (`VRMLoaderPlugin`) as a VRM 1.0 with every required humanoid bone, and deforms
/// like the .glb.
#[test]
fn three_vrm_finds_every_required_humanoid_bone_in_the_vrm_output() {
    const TEST: &str = "three_vrm_finds_every_required_humanoid_bone_in_the_vrm_output";
    let Some(client) = web_client(TEST) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let vrm = dir.path().join("cesium_rigged.vrm");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "-q",
        "rig",
        data("CesiumMan.glb").to_str().unwrap(),
        "-o",
        vrm.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (ok, lines) = web_check(&client, &[&vrm], true, &shots());
    let v = &lines[0];
    report(&format!("three-vrm on the .vrm output: {v}"));
    assert!(ok, "{v}");
    assert_plays(v, skin_joints(&vrm));
    assert_eq!(v["vrm"]["meta_version"], "1", "a VRM 1.0 file: {v}");
    let found: Vec<&str> = v["vrm"]["found"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_str().unwrap())
        .collect();
    let missing: Vec<&str> = crate::vrm::REQUIRED
        .iter()
        .copied()
        .filter(|b| !found.contains(b))
        .collect();
    assert!(
        missing.is_empty(),
        "required humanoid bones missing: {missing:?}: {v}"
    );
}
