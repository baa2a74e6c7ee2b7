//! Issue 20, done-when 1: on a machine whose only adapter is a software one (lavapipe), the
//! default backend is the CPU path, said in one notice line; `--backend gpu` still uses the
//! software adapter; no driver noise reaches stderr in any command; `--report` says which
//! stage ran where and what it moved.

use crate::support::{data, report};
use autorig::gpu::GpuContext;

/// Runs the binary without `XDG_RUNTIME_DIR` (Mesa complains on stderr without it).
fn run(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
        .args(args)
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .expect("autorig binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Whether every adapter this machine has is the CPU emulating a GPU (or there is none).
fn software_only() -> bool {
    match GpuContext::new() {
        Ok(g) => g.info.device_type == wgpu::DeviceType::Cpu,
        Err(_) => true,
    }
}

#[test]
fn the_default_backend_is_the_cpu_without_a_hardware_gpu() {
    if !software_only() {
        report(
            "SKIPPED the_default_backend_is_the_cpu_without_a_hardware_gpu: a hardware GPU is here",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.glb");
    let rep = dir.path().join("r.json");
    let cesium = data("CesiumMan.glb");
    let (code, stdout, err) = run(&[
        "rig",
        cesium.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "stderr is one notice line: {err}");
    assert!(
        lines[0].starts_with("notice:") && lines[0].contains("using the CPU path"),
        "{err}"
    );
    // The command's summary is its output, on stdout.
    let out_s = out.display().to_string();
    assert!(
        stdout.starts_with(&out_s) && stdout.contains("  time:"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    // The frame and the cues that chose the facing, as the report has them: CesiumMan faces
    // by its toes and its bent knees and elbows agree.
    let facing = &v["humanoid"]["facing"];
    let frame_line = stdout
        .lines()
        .find(|l| l.starts_with("  frame: up ("))
        .unwrap_or("");
    assert!(
        frame_line.contains(&format!("knees {:+.1}", facing["knees"].as_f64().unwrap()))
            && facing["toes_off_shin"].as_f64().unwrap() > 1.0
            && facing["knees"].as_f64().unwrap() > 0.0
            && facing["elbows"].as_f64().unwrap() > 0.0
            && facing["turned"] == false,
        "{stdout}\n{facing}"
    );
    assert!(
        v["method"].as_str().unwrap().contains("on the CPU"),
        "{}",
        v["method"]
    );
    report(&format!("default backend: {}", lines[0]));
}

#[test]
fn backend_gpu_uses_a_software_adapter_and_no_driver_noise_leaks() {
    let Some(g) =
        crate::support::gpu("backend_gpu_uses_a_software_adapter_and_no_driver_noise_leaks")
    else {
        return;
    };
    let name = g.info.name.clone();
    let cesium = data("CesiumMan.glb");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.glb");
    let rep = dir.path().join("r.json");
    let (code, _, err) = run(&[
        "--backend",
        "gpu",
        "-q",
        "rig",
        cesium.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.is_empty(), "--quiet leaves stderr empty: {err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    assert!(
        v["method"].as_str().unwrap().contains(&name),
        "{}",
        v["method"]
    );
    // The report's device object: the adapter, each compute stage with its backend and its
    // traffic, the totals and the modelled floor (issue 20).
    let d = &v["device"];
    assert_eq!(d["adapter"].as_str(), Some(name.as_str()), "{d}");
    let stages = d["stages"].as_array().expect("device.stages");
    let stage = |s: &str| {
        stages
            .iter()
            .find(|x| x["stage"] == s)
            .unwrap_or_else(|| panic!("no stage {s} in {d}"))
    };
    for s in ["k-means", "bone-heat solve"] {
        let x = stage(s);
        assert_eq!(x["backend"], "gpu", "{x}");
        for f in [
            "upload_bytes",
            "download_bytes",
            "dispatches",
            "bytes_moved",
        ] {
            assert!(x[f].as_u64().unwrap() > 0, "{s}: {f} {x}");
        }
    }
    // --backend gpu puts the eigen-solve on the device too; L and M are assembled on the host.
    assert_eq!(stage("eigen-solve")["backend"], "gpu");
    assert_eq!(stage("operators (L, M)")["backend"], "cpu");
    // The same rig as the CPU path's: joints within 1e-3 of the bounding box, weights within
    // 1e-3 per entry (issue 20, done-when 2, on CesiumMan).
    let cpu_out = dir.path().join("cpu.glb");
    crate::support::rig_cpu(&cesium, &cpu_out, &[]);
    let e = crate::support::eval_json(&out, &cpu_out);
    let joints = e["cd_j2j"].as_f64().unwrap();
    let weights = e["skin"]["max_abs_diff"].as_f64().unwrap();
    assert!(
        joints <= 1e-3 && weights <= 1e-3,
        "joints {joints:.1e}, weights {weights:.1e}"
    );
    let sum = |f: &str| stages.iter().map(|x| x[f].as_u64().unwrap()).sum::<u64>();
    for f in [
        "upload_bytes",
        "download_bytes",
        "dispatches",
        "bytes_moved",
    ] {
        assert_eq!(d["total"][f].as_u64(), Some(sum(f)), "total.{f}");
    }
    let floor = d["modelled_h100_floor_s"].as_f64().unwrap();
    assert!(
        (floor - sum("bytes_moved") as f64 / 3.35e12).abs() <= 1e-12 + 1e-9 * floor,
        "{floor}"
    );
    // Every command that opens a device, without --quiet: nothing on stderr but our notices.
    for args in [
        vec!["--backend", "gpu", "info", cesium.to_str().unwrap()],
        vec![
            "--backend",
            "gpu",
            "spectrum",
            "-k",
            "3",
            cesium.to_str().unwrap(),
        ],
        vec!["info", cesium.to_str().unwrap()],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        for l in err.lines() {
            assert!(
                l.starts_with("notice:"),
                "{args:?}: driver noise on stderr: {l}"
            );
        }
    }
    if g.info.device_type == wgpu::DeviceType::Cpu {
        let e = GpuContext::hardware()
            .err()
            .expect("a software adapter is refused");
        assert!(e.to_string().contains("software"), "{e}");
    }
    report(&format!(
        "--backend gpu ran on {name}; no driver noise on stderr; device traffic {}; against the CPU rig: CD-J2J {joints:.1e}, weights max |Δ| {weights:.1e}",
        d["total"]
    ));
}

/// Issue 20, done-when 2: `rig --backend gpu --proxy 0` on the MakeHuman file and on the
/// armadillo scan runs every compute stage on the device — only the assembly of L and M stays
/// on the host — and gives the CPU path's rig: joints within 1e-3 of the bounding box, weights
/// within 1e-3 per entry. Uploads are compared with the bytes of positions, triangles, L and M
/// (`device.input_bytes`): both stay within 1.5× (measured on lavapipe: MakeHuman 0.99×, the
/// armadillo 1.35×). That needs the resident LOBPCG's f64 shaders; on an adapter without them
/// the LOBPCG sends each step's residual block (2.7× on the armadillo) and the armadillo's
/// ratio is only printed.
#[test]
fn the_whole_rig_runs_on_the_device_and_matches_the_cpu() {
    let Some(g) = crate::support::gpu("the_whole_rig_runs_on_the_device_and_matches_the_cpu")
    else {
        return;
    };
    let mut meshes = vec![("MakeHuman", data("makehuman-base.obj"), Some(1.5))];
    match crate::support::shared("scans/armadillo.obj") {
        Some(p) => meshes.push(("armadillo", p, g.f64.then_some(1.5))),
        None => report("SKIPPED the armadillo: ../shared/data/scans/armadillo.obj is not here"),
    }
    for (name, mesh, bound) in meshes {
        let dir = tempfile::tempdir().unwrap();
        let (out, rep, cpu) = (
            dir.path().join("gpu.glb"),
            dir.path().join("r.json"),
            dir.path().join("cpu.glb"),
        );
        let args = ["--proxy", "0", "--force"];
        let mut cmd = vec!["--backend", "gpu", "-q", "rig", mesh.to_str().unwrap()];
        cmd.extend(args);
        cmd.extend([
            "-o",
            out.to_str().unwrap(),
            "--report",
            rep.to_str().unwrap(),
        ]);
        let (code, _, err) = run(&cmd);
        assert_eq!(code, 0, "{name}: {err}");
        crate::support::rig_cpu(&mesh, &cpu, &args);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
        let d = &v["device"];
        for s in d["stages"].as_array().unwrap() {
            let want = if s["stage"] == "operators (L, M)" {
                "cpu"
            } else {
                "gpu"
            };
            assert_eq!(s["backend"], want, "{name}: {s}");
        }
        let e = crate::support::eval_json(&out, &cpu);
        let joints = e["cd_j2j"].as_f64().unwrap();
        let weights = e["skin"]["max_abs_diff"].as_f64().unwrap();
        assert!(
            joints <= 1e-3 && weights <= 1e-3,
            "{name}: joints {joints:.1e}, weights {weights:.1e}"
        );
        let (up, input) = (
            d["total"]["upload_bytes"].as_u64().unwrap(),
            d["input_bytes"].as_u64().unwrap(),
        );
        let ratio = d["upload_ratio"].as_f64().unwrap();
        assert!((ratio - up as f64 / input as f64).abs() < 1e-9, "{ratio}");
        if let Some(b) = bound {
            assert!(
                ratio <= b,
                "{name}: uploads {up} bytes, {ratio:.2}× the input {input}"
            );
        }
        report(&format!(
            "whole rig on {}: {name} --proxy 0, stages {}, against the CPU rig CD-J2J {joints:.1e}, weights max |Δ| {weights:.1e}; uploads {up} bytes = {ratio:.2}× the {input} bytes of positions, triangles, L and M",
            g.info.name,
            d["stages"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| format!("{} {}", s["stage"].as_str().unwrap(), s["backend"].as_str().unwrap()))
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
}
