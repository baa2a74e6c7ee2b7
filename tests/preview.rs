//! Issue 8, done-when 1: previews of CesiumMan and the MakeHuman body show the part colours,
//! every joint inside the silhouette, and the names; the GPU render (lavapipe in CI) and its
//! CPU twin agree.

use crate::support::{autorig, data, our_lines, report};
use autorig::preview::{render, Image, PreviewParams, BACKGROUND, JOINT, PARTS};
use autorig::RigParams;

/// The rig of a bundled mesh on the CPU, and its skinning weights.
fn rigged(name: &str) -> (autorig::Rig, autorig::skin::VertexWeights) {
    let path = data(name);
    let mesh = autorig::Mesh::load(&path).unwrap();
    let r = autorig::rig(&mesh, &RigParams::default(), None, &()).unwrap();
    let w = r.weights().expect("the default rig skins").clone();
    (r, w)
}

/// Pixels of the two views (above the legend band).
fn view_pixels(img: &Image) -> impl Iterator<Item = (u32, u32, [u8; 4])> + '_ {
    let h = img.height - 64;
    (44..h).flat_map(move |y| (0..img.width).map(move |x| (x, y, img.pixel(x, y))))
}

/// Whether `px` is `base` shaded by some factor in [0.3, 1] (the renderer's Lambert term).
fn shade_of(px: [u8; 4], base: [u8; 3]) -> bool {
    let s = (px[0] as f64 + px[1] as f64 + px[2] as f64)
        / (base[0] as f64 + base[1] as f64 + base[2] as f64);
    (0.3..=1.01).contains(&s) && (0..3).all(|i| (px[i] as f64 - base[i] as f64 * s).abs() <= 2.5)
}

fn check(name: &str, img: &Image, bare: &Image) -> String {
    // Every part colour covers a visible area.
    let mut counts = [0usize; 6];
    for (_, _, px) in view_pixels(bare) {
        for (k, (_, c)) in PARTS.iter().take(6).enumerate() {
            if shade_of(px, *c) {
                counts[k] += 1;
            }
        }
    }
    for (k, n) in counts.iter().enumerate() {
        assert!(*n >= 300, "{name}: part '{}' covers {n} pixels", PARTS[k].0);
    }
    // Joint pixels lie inside the silhouette of the mesh drawn alone.
    let (mut joint, mut inside) = (0usize, 0usize);
    for (x, y, px) in view_pixels(img) {
        if px == JOINT {
            joint += 1;
            if bare.pixel(x, y) != BACKGROUND {
                inside += 1;
            }
        }
    }
    let frac = inside as f64 / joint.max(1) as f64;
    assert!(
        joint >= 21 * 2 * 30,
        "{name}: {joint} joint pixels for 21 joints in 2 views"
    );
    assert!(
        frac >= 0.9,
        "{name}: {:.1}% of joint pixels inside the silhouette",
        frac * 100.0
    );
    // Names: light text pixels in the front view that the bare render does not have.
    let text = view_pixels(img)
        .filter(|&(x, _, px)| x < img.width / 2 && px == [236, 239, 244, 255])
        .count();
    assert!(text >= 21 * 100, "{name}: {text} text pixels for 21 names");
    format!(
        "{name}: parts {counts:?} px, {joint} joint px ({:.1}% inside the silhouette), {text} text px",
        frac * 100.0
    )
}

#[test]
fn previews_show_part_colours_every_joint_inside_and_the_names() {
    let gpu = crate::support::gpu("previews (GPU render)");
    let mut lines = Vec::new();
    for name in ["CesiumMan.glb", "makehuman-base.obj"] {
        let (r, w) = rigged(name);
        let (p, f) = (&r.cleaned.positions, &r.cleaned.triangles);
        let params = PreviewParams::default();
        let bare_params = PreviewParams {
            skeleton: false,
            ..Default::default()
        };
        let cpu = render(p, f, &r.skeleton, Some(&w), &params, None).unwrap();
        let cpu_bare = render(p, f, &r.skeleton, Some(&w), &bare_params, None).unwrap();
        assert_eq!((cpu.width, cpu.height), (1600, 900));
        lines.push(check(&format!("{name} (cpu)"), &cpu, &cpu_bare));
        if let Some(g) = gpu {
            let img = render(p, f, &r.skeleton, Some(&w), &params, Some(g)).unwrap();
            let bare = render(p, f, &r.skeleton, Some(&w), &bare_params, Some(g)).unwrap();
            assert_ne!(img.backend, "cpu", "rendered on the device");
            lines.push(check(&format!("{name} ({})", img.backend), &img, &bare));
            // The twins agree (the footer names the backend, so it is left out).
            let same = view_pixels(&bare)
                .filter(|&(x, y, px)| px == cpu_bare.pixel(x, y))
                .count();
            let total = (bare.width * (bare.height - 64 - 44)) as usize;
            let agree = same as f64 / total as f64;
            assert!(
                agree >= 0.995,
                "{name}: GPU and CPU renders agree on {:.3}%",
                agree * 100.0
            );
            lines.push(format!(
                "{name}: GPU = CPU on {:.3}% of view pixels",
                agree * 100.0
            ));
        }
    }
    report(&format!("previews: {}", lines.join("; ")));
}

#[test]
fn rig_preview_and_preview_command_write_pngs_and_refuse_bad_requests() {
    let dir = tempfile::tempdir().unwrap();
    let (glb, png) = (dir.path().join("c.glb"), dir.path().join("c.png"));
    let cesium = data("CesiumMan.glb");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        cesium.to_str().unwrap(),
        "-o",
        glb.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "a PNG");
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = dec.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (1600, 900));
    // The heat map of one joint from the .glb.
    let heat = dir.path().join("heat.png");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "preview",
        glb.to_str().unwrap(),
        "-o",
        heat.to_str().unwrap(),
        "--weights",
        "left_upper_arm",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(heat.exists());
    for (args, says) in [
        (vec!["--weights", "no_such_joint"], "no such joint"),
        (vec!["--width", "10"], "preview size"),
    ] {
        let out = dir.path().join("bad.png");
        let mut a = vec![
            "--backend",
            "cpu",
            "preview",
            glb.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        a.extend(args);
        let (code, _, err) = autorig(&a);
        let lines = our_lines(&err);
        assert_eq!(code, 2, "{err}");
        assert!(lines.len() == 1 && lines[0].contains(says), "{lines:?}");
        assert!(!out.exists());
    }
    let (code, _, err) = autorig(&[
        "preview",
        glb.to_str().unwrap(),
        "-o",
        dir.path().join("x.jpg").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
}

/// Small pictures with long names, joints far outside the mesh, and hostile rig files: the
/// preview finishes quickly or refuses in one line; it never panics or hangs.
#[test]
fn preview_survives_small_sizes_long_names_far_joints_and_hostile_rigs() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("c.glb");
    crate::support::rig_cpu(&data("CesiumMan.glb"), &glb, &[]);
    let small = dir.path().join("small.png");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "preview",
        glb.to_str().unwrap(),
        "-o",
        small.to_str().unwrap(),
        "--width",
        "320",
        "--height",
        "240",
    ]);
    assert_eq!(code, 0, "{err}");
    // A hand-made rig: a long joint name, a joint 10^5 units away, a mesh in metres.
    let rig = serde_json::json!({
        "joints": [
            {"name": "root_with_a_very_long_namespaced_name:Hips_0000000000000000000000", "canonical": null, "parent": -1, "position": [0.0, 1.0, 0.0]},
            {"name": "far", "canonical": null, "parent": 0, "position": [100000.0, 1.0, 0.0]}
        ],
        "vertices": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]],
        "triangles": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    });
    let rj = dir.path().join("far.json");
    std::fs::write(&rj, serde_json::to_vec(&rig).unwrap()).unwrap();
    let out = dir.path().join("far.png");
    let t = std::time::Instant::now();
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "preview",
        rj.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("panicked"));
    report(&format!(
        "preview of a rig with a joint 1e5 away: {:.2} s",
        t.elapsed().as_secs_f64()
    ));
    // Hostile glTF files (the fuzz regressions) are refused in one line by preview and eval.
    let reg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/gltf");
    for e in std::fs::read_dir(reg).unwrap().flatten() {
        let bytes = std::fs::read(e.path()).unwrap();
        let ext = if bytes.starts_with(b"glTF") {
            "glb"
        } else {
            "gltf"
        };
        let f = dir.path().join(format!("hostile.{ext}"));
        std::fs::write(&f, &bytes).unwrap();
        let (fs, os) = (f.to_str().unwrap(), out.to_str().unwrap());
        for cmd in [vec!["preview", fs, "-o", os], vec!["eval", fs, fs]] {
            let (code, _, err) = autorig(&cmd);
            let lines = our_lines(&err);
            assert_eq!(code, 2, "{cmd:?}: {err}");
            assert!(
                lines.len() == 1 && !err.contains("panicked"),
                "{cmd:?}: {lines:?}"
            );
        }
    }
}
