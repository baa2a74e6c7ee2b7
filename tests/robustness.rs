//! Issue 7: the fuzz corpus, every shared mesh, SIGKILL at random moments, determinism, any
//! scale / offset / up-axis, GPU faults, and the guards around outputs.

use crate::support::{autorig, data, our_lines, report, shared};
use std::path::{Path, PathBuf};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

/// Done-when 1: every committed fuzz input (seeds, the minimised corpus, and the inputs that
/// once crashed a loader) runs through the same routine as the fuzz targets without a panic.
#[test]
fn fuzz_corpus_and_regressions_load_without_panicking() {
    use autorig::mesh::Format;
    let mut count = 0;
    let mut loaded = 0;
    for kind in ["seeds", "corpus", "regressions"] {
        for (target, formats) in [
            ("obj", [Format::Obj, Format::Obj]),
            ("ply", [Format::Ply, Format::Ply]),
            ("stl", [Format::Stl, Format::Stl]),
            ("off", [Format::Off, Format::Off]),
            ("fbx", [Format::Fbx, Format::Fbx]),
            ("gltf", [Format::Gltf, Format::Glb]),
        ] {
            let dir = fuzz_dir().join(kind).join(target);
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let bytes = std::fs::read(e.path()).unwrap();
                // The gltf target picks the container by the magic, as the fuzz target does.
                let format = if bytes.starts_with(b"glTF") {
                    formats[1]
                } else {
                    formats[0]
                };
                let r =
                    std::panic::catch_unwind(|| autorig::testing::exercise_loader(&bytes, format));
                match r {
                    Ok(Ok(_)) => loaded += 1,
                    Ok(Err(msg)) => assert!(
                        !msg.contains('\n'),
                        "{}: multi-line error {msg:?}",
                        e.path().display()
                    ),
                    Err(_) => panic!("{} panics the {target} loader", e.path().display()),
                }
                count += 1;
            }
        }
    }
    assert!(count >= 10, "only {count} fuzz inputs found");
    assert!(loaded >= 10, "the seeds load ({loaded} of {count})");
    report(&format!(
        "fuzz corpus: {count} inputs, {loaded} load, none panics"
    ));
}

/// Every mesh file under `../shared/data` (when present).
fn shared_meshes() -> Vec<PathBuf> {
    let Some(root) = shared("") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if autorig::mesh::Format::from_path(&p).is_some() {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Done-when 3: every mesh in ../shared/data rigs, or is refused with a one-line reason (exit 2);
/// nothing panics.
#[test]
fn every_shared_mesh_rigs_or_is_refused_with_a_reason() {
    let meshes = shared_meshes();
    if meshes.is_empty() {
        crate::support::skip::<()>("every_shared_mesh", "../shared/data is not here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut rigged = Vec::new();
    let mut refused = Vec::new();
    for (i, m) in meshes.iter().enumerate() {
        let out = dir.path().join(format!("{i}.glb"));
        let (code, stdout, stderr) = autorig(&[
            "--backend",
            "cpu",
            "rig",
            m.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let name = m.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !stderr.contains("panicked") && !stdout.contains("panicked"),
            "{name}: {stderr}"
        );
        let lines = our_lines(&stderr);
        match code {
            0 => {
                assert!(out.exists(), "{name}: exit 0 without output");
                autorig::skeleton::eval::load_rig(&out).expect("the rig reads back");
                rigged.push(name);
            }
            2 => {
                assert_eq!(lines.len(), 1, "{name}: one line: {lines:?}");
                assert!(lines[0].starts_with("error: ") && lines[0].contains(&name));
                assert!(!out.exists(), "{name}: refused but wrote");
                refused.push(format!("{name} ({})", lines[0]));
            }
            c => panic!("{name}: exit {c}: {stderr}"),
        }
    }
    report(&format!(
        "shared meshes: rigged {}: {}; refused {}: {}",
        rigged.len(),
        rigged.join(", "),
        refused.len(),
        refused.join("; ")
    ));
    assert!(rigged.len() >= 4, "the humanoids rig");
}

/// Done-when 4: SIGKILL at moments spread over a run (and a few random ones) never leaves a
/// partial output: the file is absent, the older file, or exactly what a complete run writes.
#[test]
fn sigkill_during_rig_never_leaves_a_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = data("makehuman-base.obj");
    let reference = dir.path().join("reference.glb");
    let args = |out: &Path| {
        vec![
            "--backend".to_string(),
            "cpu".into(),
            "--quiet".into(),
            "rig".into(),
            mesh.to_str().unwrap().into(),
            "-o".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let t = std::time::Instant::now();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
        .args(args(&reference))
        .status()
        .unwrap();
    assert!(status.success());
    let full = t.elapsed().as_secs_f64();
    let want = std::fs::read(&reference).unwrap();
    let old = b"an older file the user had".to_vec();
    let mut rng = autorig::rng::Rng(7);
    let mut moments: Vec<f64> = [0.02, 0.1, 0.3, 0.5, 0.7, 0.85, 0.95, 0.99, 1.01, 1.2, 1.5]
        .iter()
        .map(|f| f * full)
        .collect();
    moments.extend((0..4).map(|_| rng.next_f32() as f64 * full));
    let mut outcomes = [0usize; 3]; // absent, old kept, new complete
    for (k, at) in moments.iter().enumerate() {
        let out = dir.path().join(format!("out-{k}.glb"));
        let with_old = k % 2 == 1;
        if with_old {
            std::fs::write(&out, &old).unwrap();
        }
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
            .args(args(&out))
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(*at));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        match std::fs::read(&out) {
            Err(_) => {
                assert!(!with_old, "kill at {at:.2} s removed the older file");
                outcomes[0] += 1;
            }
            Ok(b) if b == old => outcomes[1] += 1,
            Ok(b) => {
                assert!(
                    b == want,
                    "kill at {at:.2} s left a partial or different file"
                );
                outcomes[2] += 1;
            }
        }
    }
    // A later run in the same folder removes what the killed runs left behind.
    let last = dir.path().join("after.glb");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
        .args(args(&last))
        .status()
        .unwrap();
    assert!(status.success());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "stale temporaries: {leftovers:?}");
    report(&format!(
        "SIGKILL: {} kills over a {full:.2} s run: {} absent, {} older file kept, {} complete",
        moments.len(),
        outcomes[0],
        outcomes[1],
        outcomes[2]
    ));
}

/// Done-when 5: the same input and options give byte-identical .glb files, on the CPU and
/// (when there is an adapter) on the GPU.
#[test]
fn rigging_twice_gives_byte_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut backends = vec!["cpu"];
    if crate::support::gpu("rigging_twice_gives_byte_identical_files (gpu)").is_some() {
        backends.push("gpu");
    }
    for backend in backends {
        for mesh in ["makehuman-base.obj", "CesiumMan.glb"] {
            let runs: Vec<Vec<u8>> = (0..2)
                .map(|k| {
                    let out = dir.path().join(format!("{backend}-{k}.glb"));
                    let (code, _, err) = autorig(&[
                        "--backend",
                        backend,
                        "rig",
                        data(mesh).to_str().unwrap(),
                        "-o",
                        out.to_str().unwrap(),
                    ]);
                    assert_eq!(code, 0, "{err}");
                    std::fs::read(&out).unwrap()
                })
                .collect();
            assert!(runs[0] == runs[1], "{mesh} on {backend}: two runs differ");
        }
    }
}

/// Scale (1e-3, 1e4), a far offset, up along ±Y, Z or X and an oblique rotation: the mesh rigs
/// with the same joints, mapped back, as the original (PLY declares no up axis, so nothing is
/// assumed). The full sweep over the dev set is `benches/devset/rotations.py`.
#[test]
fn any_scale_offset_and_up_axis_rig_to_the_same_joints() {
    /// 30° about x then 45° about y (`sign` 1), or its inverse (`sign` −1).
    fn oblique(p: [f64; 3], sign: f64) -> [f64; 3] {
        let (a, b) = (sign * 30f64.to_radians(), sign * 45f64.to_radians());
        let rx = |p: [f64; 3]| {
            [
                p[0],
                a.cos() * p[1] - a.sin() * p[2],
                a.sin() * p[1] + a.cos() * p[2],
            ]
        };
        let ry = |p: [f64; 3]| {
            [
                b.cos() * p[0] + b.sin() * p[2],
                p[1],
                -b.sin() * p[0] + b.cos() * p[2],
            ]
        };
        if sign > 0.0 {
            ry(rx(p))
        } else {
            rx(ry(p))
        }
    }
    let mesh = autorig::Mesh::load(data("CesiumMan.glb")).unwrap();
    let c = autorig::mesh::clean::clean(&mesh);
    let (lo, hi) = autorig::mesh::bounding_box(&c.positions);
    let diag = (0..3).map(|i| hi[i] - lo[i]).fold(0f32, f32::max) as f64;
    type Map = fn([f64; 3]) -> [f64; 3];
    let variants: [(&str, Map, Map, f64); 8] = [
        ("plain", |p| p, |q| q, 1e-6),
        (
            "z-up",
            |p| [p[0], -p[2], p[1]],
            |q| [q[0], q[2], -q[1]],
            1e-6,
        ),
        (
            "x-up",
            |p| [p[1], -p[0], p[2]],
            |q| [-q[1], q[0], q[2]],
            1e-6,
        ),
        (
            "upside-down",
            |p| [p[0], -p[1], -p[2]],
            |q| [q[0], -q[1], -q[2]],
            1e-6,
        ),
        (
            "millimetre",
            |p| p.map(|c| c * 1e-3),
            |q| q.map(|c| c * 1e3),
            1e-5,
        ),
        (
            "ten-km",
            |p| p.map(|c| c * 1e4),
            |q| q.map(|c| c * 1e-4),
            1e-5,
        ),
        // An oblique rotation (30° about x, then 45° about y): positions round differently,
        // so within issue 18's 1% of the body rather than bit for bit.
        ("oblique", |p| oblique(p, 1.0), |q| oblique(q, -1.0), 1e-2),
        // f32 positions 10 km away keep ~1 mm: joints within 1% of the body.
        (
            "offset",
            |p| [p[0] + 1e4, p[1] - 3e3, p[2] + 5e3],
            |q| [q[0] - 1e4, q[1] + 3e3, q[2] - 5e3],
            1e-2,
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    let joints = |name: &str, map: Map| {
        let p: Vec<[f32; 3]> = c
            .positions
            .iter()
            .map(|v| map(v.map(|x| x as f64)).map(|x| x as f32))
            .collect();
        let file = dir.path().join(format!("{name}.ply"));
        std::fs::write(&file, autorig::output::ply_bytes(&p, &c.triangles)).unwrap();
        let out = dir.path().join(format!("{name}.json"));
        crate::support::rig_cpu(&file, &out, &[]);
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        v["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| {
                let q: Vec<f64> = j["position"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                (j["name"].as_str().unwrap().to_string(), [q[0], q[1], q[2]])
            })
            .collect::<Vec<_>>()
    };
    let base = joints("base", |p| p);
    let mut line = Vec::new();
    for (name, fwd, back, tol) in variants {
        let js = joints(name, fwd);
        assert_eq!(js.len(), base.len(), "{name}: joint count");
        let mut worst = 0f64;
        for ((n0, p0), (n1, p1)) in base.iter().zip(&js) {
            assert_eq!(n0, n1, "{name}: joint names");
            let q = back(*p1);
            for i in 0..3 {
                worst = worst.max((q[i] - p0[i]).abs() / diag);
            }
        }
        assert!(worst <= tol, "{name}: joints {worst:.2e} of the body apart");
        line.push(format!("{name} {worst:.1e}"));
    }
    report(&format!(
        "transformed CesiumMan, worst joint offset / height: {}",
        line.join(", ")
    ));
}

/// GPU faults (a lost device, a binding limit exceeded) fall back to the CPU with a notice and
/// give the CPU's rig; under `--backend gpu` they fail with exit 3 and no output.
#[test]
fn gpu_faults_fall_back_to_the_cpu_or_fail_clearly_under_backend_gpu() {
    let Some(g) = crate::support::gpu("gpu_faults_fall_back") else {
        return;
    };
    // `auto` opens a software adapter (lavapipe in CI) only when it is named.
    let adapter = g.info.name.clone();
    let dir = tempfile::tempdir().unwrap();
    let mesh = data("CesiumMan.glb");
    let run = |backend: &str, env: (&str, &str), out: &Path| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
            .args(["--backend", backend, "rig", mesh.to_str().unwrap(), "-o"])
            .arg(out)
            .env(env.0, env.1)
            .env("WGPU_ADAPTER_NAME", &adapter)
            .output()
            .unwrap();
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let cpu = dir.path().join("cpu.glb");
    assert_eq!(run("cpu", ("AUTORIG_NONE", ""), &cpu).0, 0);
    for (env, says) in [
        (("AUTORIG_GPU_FAULT", "lost"), "invalid"),
        (("AUTORIG_GPU_MAX_BINDING", "4096"), "storage binding limit"),
    ] {
        let out = dir.path().join("auto.glb");
        let (code, err) = run("auto", env, &out);
        assert_eq!(code, 0, "{env:?}: {err}");
        let notices: Vec<&str> = our_lines(&err)
            .into_iter()
            .filter(|l| l.starts_with("notice: the GPU failed"))
            .collect();
        assert_eq!(notices.len(), 1, "{env:?}: one notice: {err}");
        assert!(notices[0].contains(says), "{env:?}: {}", notices[0]);
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&cpu).unwrap(),
            "{env:?}: the fallback rig equals the CPU's"
        );
        let strict = dir.path().join("strict.glb");
        let (code, err) = run("gpu", env, &strict);
        let lines = our_lines(&err);
        assert_eq!(code, 3, "{env:?}: {err}");
        assert_eq!(lines.len(), 1, "{env:?}: {lines:?}");
        assert!(lines[0].starts_with("error: GPU: ") && lines[0].contains(says));
        assert!(!strict.exists());
    }
}

/// -o naming the input is refused (exit 2, input untouched) unless --force; stale temporaries
/// of dead processes are removed by the next write, live ones are left alone.
#[test]
fn outputs_never_overwrite_the_input_and_stale_temporaries_go() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("CesiumMan.glb");
    std::fs::copy(data("CesiumMan.glb"), &input).unwrap();
    let original = std::fs::read(&input).unwrap();
    let p = input.to_str().unwrap();
    let (code, _, err) = autorig(&["--backend", "cpu", "rig", p, "-o", p]);
    assert_eq!(code, 2, "{err}");
    let lines = our_lines(&err);
    assert!(
        lines.len() == 1 && lines[0].contains("overwrite the input"),
        "{lines:?}"
    );
    assert!(
        std::fs::read(&input).unwrap() == original,
        "input untouched"
    );
    // The same file under another spelling.
    let other = format!("{}/./CesiumMan.glb", dir.path().display());
    let (code, _, _) = autorig(&["--backend", "cpu", "rig", p, "-o", &other]);
    assert_eq!(code, 2);
    let (code, _, _) = autorig(&["--backend", "cpu", "rig", p, "-o", "x.glb", "--report", p]);
    assert_eq!(code, 2, "--report onto the input");
    // Stale temporaries: one no process holds (a killed run's), one held by a live writer (this
    // test, with the writer's lock).
    let stale = dir.path().join(".autorig-4194305-abc.tmp");
    let live = dir
        .path()
        .join(format!(".autorig-{}-abc.tmp", std::process::id()));
    std::fs::write(&stale, b"partial").unwrap();
    std::fs::write(&live, b"in progress").unwrap();
    let held = std::fs::File::open(&live).unwrap();
    {
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a descriptor this test owns.
        let r = unsafe { libc::flock(held.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        assert_eq!(r, 0);
    }
    let (code, _, err) = autorig(&["--backend", "cpu", "rig", p, "-o", p, "--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::read(&input).unwrap() != original,
        "--force rewrote the input"
    );
    autorig::skeleton::eval::load_rig(&input).expect("a complete rig");
    assert!(!stale.exists(), "the dead process's temporary is removed");
    assert!(live.exists(), "a live writer's temporary is kept");
    drop(held);
    // Two outputs that are one file before either exists.
    let o = dir.path().join("o.glb");
    let o2 = format!("{}/./o.glb", dir.path().display());
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        p,
        "-o",
        o.to_str().unwrap(),
        "--report",
        &o2,
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(!o.exists());
}

/// Messy copies of the MakeHuman body — faces wound at random, the whole body inside out,
/// every face's corners rotated, and duplicate / degenerate / unwelded faces with a stray
/// speck — rig exactly as the clean body does, and the report says what was repaired.
#[test]
fn messy_copies_rig_like_the_clean_mesh_and_say_what_was_repaired() {
    let mesh = autorig::Mesh::load(data("makehuman-base.obj")).unwrap();
    let c = autorig::mesh::clean::clean(&mesh);
    let (p, f) = (c.positions.clone(), c.triangles.clone());
    let mut rng = autorig::rng::Rng(3);
    let mixed: Vec<[u32; 3]> = f
        .iter()
        .map(|t| {
            if rng.next_f32() < 0.3 {
                [t[2], t[1], t[0]]
            } else {
                *t
            }
        })
        .collect();
    let inside_out: Vec<[u32; 3]> = f.iter().map(|t| [t[0], t[2], t[1]]).collect();
    let rotated: Vec<[u32; 3]> = f.iter().map(|t| [t[1], t[2], t[0]]).collect();
    let (mut mp, mut mf) = (p.clone(), f.clone());
    for t in mf.iter_mut().take(2000) {
        // Unwelded: these faces get their own copies of their corners.
        *t = t.map(|i| {
            mp.push(p[i as usize]);
            mp.len() as u32 - 1
        });
    }
    mf.extend(f.iter().step_by(10).copied()); // duplicates
    mf.extend(f.iter().take(50).map(|t| [t[0], t[0], t[1]])); // degenerate
    let s = mp.len() as u32;
    mp.extend([[5.0, 5.0, 5.0], [5.01, 5.0, 5.0], [5.0, 5.01, 5.0]]); // a speck
    mf.push([s, s + 1, s + 2]);
    let dir = tempfile::tempdir().unwrap();
    let rig = |name: &str, p: &[[f32; 3]], f: &[[u32; 3]]| {
        let file = dir.path().join(format!("{name}.ply"));
        std::fs::write(&file, autorig::output::ply_bytes(p, f)).unwrap();
        let (out, rep) = (
            dir.path().join(format!("{name}.glb")),
            dir.path().join(format!("{name}.json")),
        );
        crate::support::rig_cpu(&file, &out, &["--report", rep.to_str().unwrap()]);
        let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
        (out, r["clean"].clone())
    };
    let (plain, _) = rig("plain", &p, &f);
    let mut line = Vec::new();
    for (name, p, f, expect) in [
        ("mixed", &p, &mixed, "reoriented_faces"),
        ("inside-out", &p, &inside_out, "inverted_patches"),
        ("rotated", &p, &rotated, ""),
        ("messy", &mp, &mf, "duplicate_faces"),
    ] {
        let (out, clean) = rig(name, p, f);
        if !expect.is_empty() {
            assert!(clean[expect].as_u64().unwrap() > 0, "{name}: {clean}");
        }
        let s = crate::support::eval_json(&out, &plain);
        let joints = s["named_max"].as_f64().unwrap();
        let weights = s["skin"]["max_abs_diff"].as_f64().unwrap();
        assert!(joints <= 1e-6, "{name}: joints {joints:.2e} apart");
        assert!(weights <= 1e-3, "{name}: weights {weights:.2e} apart");
        let key = if expect.is_empty() {
            "reoriented_faces"
        } else {
            expect
        };
        line.push(format!(
            "{name}: joints {joints:.0e}, weights {weights:.0e} ({key} {})",
            clean[key]
        ));
    }
    assert_eq!(
        rig("messy-again", &mp, &mf).1["welded"].as_u64(),
        Some(6000),
        "the unwelded corners are welded"
    );
    report(&format!("messy MakeHuman copies: {}", line.join("; ")));
}
