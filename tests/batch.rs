//! Issue 22, done-when 4: `autorig rig DIR -o OUTDIR` over a folder of good and broken meshes:
//! every good file rigged, each failure in the summary with its one-line error, exit 1; a second
//! run skips what is done; three shards cover each file exactly once.

use crate::support::{autorig, data, our_lines, report};
use serde_json::Value;
use std::path::Path;

/// A library: two good humanoids (one in a subfolder), a quadruped the checks refuse, a
/// truncated .glb, an .obj that is not one, and a file that is no mesh at all.
fn library(root: &Path) {
    let put = |rel: &str, bytes: &[u8]| {
        let p = root.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    };
    let cesium = std::fs::read(data("CesiumMan.glb")).unwrap();
    put("cesium.glb", &cesium);
    put(
        "people/makehuman.obj",
        &std::fs::read(data("makehuman-base.obj")).unwrap(),
    );
    put("animals/fox.glb", &std::fs::read(data("Fox.glb")).unwrap());
    put("broken/truncated.glb", &cesium[..4000]);
    put("broken/garbage.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 9\n");
    put("notes.txt", b"not a mesh");
}

fn summary(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// (file, status) for each row, in the summary's order.
fn statuses(s: &Value) -> Vec<(String, String)> {
    s["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["file"].as_str().unwrap().to_string(),
                r["status"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn a_folder_is_rigged_resumed_and_sharded() {
    let tmp = tempfile::tempdir().unwrap();
    let lib = tmp.path().join("lib");
    let out = tmp.path().join("out");
    library(&lib);
    let (l, o) = (lib.to_str().unwrap(), out.to_str().unwrap());

    let started = std::time::Instant::now();
    let (code, stdout, err) = autorig(&["--backend", "cpu", "rig", l, "-o", o, "--jobs", "2"]);
    let first_s = started.elapsed().as_secs_f64();
    assert_eq!(code, 1, "some files fail: {err}");
    let s = summary(&out.join("summary.json"));
    let want = [
        ("animals/fox.glb", "refused"),
        ("broken/garbage.obj", "failed"),
        ("broken/truncated.glb", "failed"),
        ("cesium.glb", "rigged"),
        ("people/makehuman.obj", "rigged"),
    ];
    let want: Vec<(String, String)> = want
        .iter()
        .map(|(f, s)| (f.to_string(), s.to_string()))
        .collect();
    assert_eq!(statuses(&s), want, "{s}");
    assert_eq!(s["counts"]["rigged"], 2);
    assert_eq!(s["counts"]["failed"], 2);
    assert_eq!(s["counts"]["refused"], 1);
    for r in s["files"].as_array().unwrap() {
        let file = r["file"].as_str().unwrap();
        match r["status"].as_str().unwrap() {
            "rigged" => {
                // CesiumMan's mitten hands have no fingers; MakeHuman's do (a finger base
                // on each hand).
                let joints = if file.starts_with("people/") { 23 } else { 21 };
                assert_eq!(r["joints"], joints, "{r}");
                assert!(r["confidence"].as_f64().unwrap() > 0.5, "{r}");
                assert!(r["error"].is_null(), "{r}");
                let output = out.join(r["output"].as_str().unwrap());
                assert!(output.is_file(), "{r}");
                crate::support::validate_gltf(file, &output);
            }
            _ => {
                // One line that names the file.
                let e = r["error"].as_str().unwrap();
                assert!(
                    !e.contains('\n') && e.contains(file.rsplit('/').next().unwrap()),
                    "{r}"
                );
                assert!(r["joints"].is_null(), "{r}");
                assert!(!out.join(r["output"].as_str().unwrap()).exists(), "{r}");
            }
        }
    }
    let fox = &s["files"][0];
    assert!(fox["confidence"].as_f64().unwrap() < 0.5, "{fox}");
    // Progress: one line per file on stderr, then the error line; the counts on stdout.
    let lines = our_lines(&err);
    assert_eq!(
        lines.iter().filter(|l| l.starts_with('[')).count(),
        5,
        "{err}"
    );
    assert!(
        lines
            .last()
            .unwrap()
            .starts_with("error: 3 of 5 files not rigged"),
        "{err}"
    );
    assert!(
        stdout.contains("5 files: 2 rigged, 0 skipped, 2 failed, 1 refused"),
        "{stdout}"
    );
    // The CSV has the same rows.
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows[0],
        "file,output,status,joints,confidence,seconds,error,warnings"
    );
    assert_eq!(rows.len(), 6, "{csv}");
    assert!(
        rows[4].starts_with("cesium.glb,cesium.glb,rigged,21,"),
        "{csv}"
    );

    // The second run skips what was rigged (its figures kept) and tries the others again;
    // quiet, it prints the error line alone.
    let (code, stdout, err) = autorig(&["--backend", "cpu", "-q", "rig", l, "-o", o]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(stdout, "");
    assert_eq!(our_lines(&err).len(), 1, "{err}");
    let again = summary(&out.join("summary.json"));
    let statuses_again: Vec<String> = statuses(&again).into_iter().map(|(_, s)| s).collect();
    assert_eq!(
        statuses_again,
        ["refused", "failed", "failed", "skipped", "skipped"]
    );
    assert_eq!(again["files"][3]["joints"], 21);

    // Three shards over the same output: each file in exactly one shard's summary.
    let mut seen = Vec::new();
    for i in 0..3 {
        let shard = format!("{i}/3");
        let (code, _, err) = autorig(&["--backend", "cpu", "rig", l, "-o", o, "--shard", &shard]);
        let s = summary(&out.join(format!("summary.shard-{i}-of-3.json")));
        assert_eq!(s["shard"], shard.as_str());
        let failed =
            s["counts"]["failed"].as_u64().unwrap() + s["counts"]["refused"].as_u64().unwrap();
        assert_eq!(code, if failed > 0 { 1 } else { 0 }, "{err}");
        seen.extend(statuses(&s).into_iter().map(|(f, _)| f));
    }
    seen.sort();
    let all: Vec<String> = want.iter().map(|(f, _)| f.clone()).collect();
    assert_eq!(seen, all, "every file in exactly one shard");
    report(&format!(
        "batch: 5 files (2 rigged, 1 refused, 2 broken) in {first_s:.1} s with --jobs 2; {:.1} s in all with the rerun and 3 shards",
        started.elapsed().as_secs_f64()
    ));
}

/// A folder's flags with a single file, the output folder being the input one, and a
/// folder with no meshes are refused in one line (exit 2) before any work.
#[test]
fn batch_requests_that_cannot_work_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = data("CesiumMan.glb");
    let (code, _, err) = autorig(&[
        "rig",
        mesh.to_str().unwrap(),
        "-o",
        tmp.path().join("x.glb").to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--jobs needs a folder"), "{err}");
    let d = tmp.path().to_str().unwrap();
    std::fs::write(tmp.path().join("a.obj"), "v 0 0 0\n").unwrap();
    let (code, _, err) = autorig(&["rig", d, "-o", d]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the output folder is the input folder"),
        "{err}"
    );
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = empty.to_str().unwrap();
    let (code, _, err) = autorig(&["rig", e, "-o", &format!("{d}/o")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no mesh files"), "{err}");
    assert!(
        !tmp.path().join("o").exists(),
        "a refused request creates no folder"
    );
    for bad in ["3/3", "x"] {
        let (code, _, err) = autorig(&["rig", d, "-o", &format!("{d}/o"), "--shard", bad]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("I/N"), "{err}");
    }
}
