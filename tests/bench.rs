//! `autorig bench` end to end on a small size (the large sizes are for BENCHMARKS.md).

use crate::support::{autorig, data};

#[test]
fn bench_rigs_each_size_and_reads_back_its_report() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    let mesh = data("CesiumMan.glb");
    let (code, out, err) = autorig(&[
        "--backend",
        "cpu",
        "bench",
        "--sizes",
        "3k,6k",
        "--mesh",
        mesh.to_str().unwrap(),
        "--work",
        work.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, n) in rows.iter().zip([3000, 6000]) {
        assert_eq!(r["vertices"], n, "{r}");
        assert_eq!(r["backend"], "cpu");
        let stages = [
            "load_s",
            "clean_s",
            "operators_s",
            "eigs_s",
            "skeleton_s",
            "skin_s",
            "export_s",
        ];
        let sum: f64 = stages.iter().map(|k| r[k].as_f64().unwrap()).sum();
        let total = r["total_s"].as_f64().unwrap();
        assert!(stages.iter().all(|k| r[k].as_f64().unwrap() >= 0.0), "{r}");
        assert!(
            eigs_positive(r) && sum <= total * 1.001 + 1e-3,
            "stages {sum} within total {total}: {r}"
        );
        assert!(r["wall_s"].as_f64().unwrap() >= total, "{r}");
        assert!(r["eigen_residual_max"].as_f64().unwrap() < 1e-4, "{r}");
        assert!(r["lanczos_applications"].as_u64().unwrap() > 0, "{r}");
        if cfg!(target_os = "linux") {
            let mem = r["peak_memory_bytes"].as_u64().unwrap();
            assert!(mem > 1 << 20 && mem < 4 << 30, "{r}");
        }
    }
    // The rigs themselves were written.
    assert!(work.join("CesiumMan-3k-cpu.glb").is_file());
    assert!(work.join("CesiumMan-6k-cpu.glb").is_file());
    let s = &v["scaling"].as_array().unwrap()[0];
    assert_eq!(s["from"], 3000);
    assert_eq!(s["to"], 6000);
    assert!(s["exponent"].as_f64().unwrap().is_finite());
}

fn eigs_positive(r: &serde_json::Value) -> bool {
    r["eigs_s"].as_f64().unwrap() > 0.0
}

#[test]
fn bench_refuses_a_size_below_the_mesh() {
    let mesh = data("CesiumMan.glb");
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = autorig(&[
        "bench",
        "--sizes",
        "1k",
        "--mesh",
        mesh.to_str().unwrap(),
        "--work",
        dir.path().to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    let lines = crate::support::our_lines(&err);
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("CesiumMan.glb") && lines[0].contains("below the base mesh"),
        "{err}"
    );
}
