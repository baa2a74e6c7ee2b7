//! The `autorig` binary: `info` in text and JSON, backends.

use crate::support::{autorig, data, our_lines, report};

#[test]
fn info_json_is_valid_and_has_the_counts() {
    let p = data("CesiumMan.glb");
    let (code, out, err) = autorig(&["--backend", "cpu", "info", "--json", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("valid JSON");
    assert_eq!(v["file_vertices"], 3273);
    assert_eq!(v["file_faces"], 4672);
    assert_eq!(v["format"], "glb");
    assert_eq!(v["units"], "meters");
    assert_eq!(v["cleaned"]["after"]["components"], 1);
    assert_eq!(v["cleaned"]["after"]["boundary_edges"], 0);
    let welded = v["cleaned"]["vertices"].as_u64().unwrap();
    assert!(welded < 3273);
    // nnz = V + 2E on this closed manifold body.
    let e = v["cleaned"]["after"]["edges"].as_u64().unwrap();
    assert_eq!(v["operators"]["nnz"].as_u64().unwrap(), welded + 2 * e);
    for step in ["load", "clean", "operators"] {
        assert!(v["timings_s"][step].as_f64().unwrap() >= 0.0);
    }
    assert_eq!(v["operators"]["normals_ncv_backend"], "cpu");
}

#[test]
fn info_text_reports_before_and_after() {
    let p = data("makehuman-base.obj");
    let (code, out, err) = autorig(&["--backend", "cpu", "info", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("19158 vertices, 18486 faces"), "{out}");
    assert!(out.contains("before") && out.contains("after") && out.contains("bbox"));
    assert!(out.contains("time"));
}

#[test]
fn auto_backend_uses_the_gpu_or_says_why_not() {
    let p = data("Fox.glb");
    let (code, out, err) = autorig(&["info", "--json", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let backend = v["operators"]["normals_ncv_backend"]
        .as_str()
        .unwrap()
        .to_string();
    if backend == "cpu" {
        let notice = our_lines(&err);
        assert!(
            notice
                .iter()
                .any(|l| l.starts_with("notice: ") && l.contains("CPU")),
            "falls back with a notice: {err}"
        );
        report("auto backend: no adapter, fell back to the CPU with a notice");
    } else {
        report(&format!("auto backend: ran on {backend}"));
    }
    // --backend gpu runs on any adapter, software ones included, or fails with exit code 3 and
    // one line.
    let (code, out, err) = autorig(&["--backend", "gpu", "info", "--json", p.to_str().unwrap()]);
    if code == 0 {
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_ne!(v["operators"]["normals_ncv_backend"], "cpu", "{out}");
    } else {
        assert_eq!(code, 3, "{err}");
        assert_eq!(our_lines(&err).len(), 1, "{err}");
    }
}
