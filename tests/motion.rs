//! Issue 9: the CMU clip retargeted onto generated rigs, as glTF animations that validate and
//! play in Blender.

use crate::support::{autorig, data, report, rig_cpu, shared};

/// Done-when 1: the clip on the rigged CesiumMan and MakeHuman body gives .glb files with no
/// validator errors, whose action moves the armature in Blender's importer.
#[test]
fn cmu_clip_on_generated_rigs_validates_and_plays_in_blender() {
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report("SKIPPED cmu_clip_on_generated_rigs: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for name in ["CesiumMan.glb", "makehuman-base.obj"] {
        let rig = dir.path().join(format!("{name}.rig.glb"));
        rig_cpu(&data(name), &rig, &[]);
        let out = dir.path().join(format!("{name}.anim.glb"));
        let (code, _, err) = autorig(&[
            "animate",
            rig.to_str().unwrap(),
            "--bvh",
            clip.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--fps",
            "30",
        ]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(
            err.contains("on 21 of 21 joints"),
            "{name}: every joint driven: {err}"
        );
        crate::support::validate_gltf(&format!("{name} animated"), &out);
        // The animation reads back through the gltf crate: one channel per joint and the root.
        let g = gltf::Gltf::open(&out).unwrap();
        let anim = g.animations().last().expect("an animation");
        assert_eq!(
            anim.channels().count(),
            22,
            "{name}: 21 rotations + root translation"
        );
        if let Ok(blender) = std::env::var("AUTORIG_BLENDER") {
            let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/tools/blender_anim_check.py");
            let o = std::process::Command::new(blender)
                .args(["-b", "--factory-startup", "--python"])
                .arg(&script)
                .arg("--")
                .arg(&out)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&o.stdout);
            let line = text
                .lines()
                .find(|l| l.starts_with("BLENDER_ANIM "))
                .unwrap_or("no BLENDER_ANIM line");
            report(&format!("blender animation, {name}: {line}"));
            assert!(o.status.success(), "{line}");
        } else {
            report("SKIPPED blender animation check: set AUTORIG_BLENDER to a Blender binary");
        }
    }
}

/// Bad requests to `animate` are refused in one line with exit 2.
#[test]
fn animate_refuses_bad_requests() {
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report("SKIPPED animate_refuses_bad_requests: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("c.glb");
    rig_cpu(&data("CesiumMan.glb"), &rig, &[]);
    let map = dir.path().join("map.json");
    std::fs::write(&map, r#"{"hips": "NoSuchJoint"}"#).unwrap();
    for (extra, says) in [
        (vec!["--frames", "10..5"], "end must be after"),
        (vec!["--frames", "0..99999"], "frames"),
        (vec!["--fps=0"], "must be positive"),
        (vec!["--map", map.to_str().unwrap()], "NoSuchJoint"),
    ] {
        let out = dir.path().join("o.glb");
        let mut a = vec![
            "animate",
            rig.to_str().unwrap(),
            "--bvh",
            clip.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        a.extend(extra.iter().copied());
        let (code, _, err) = autorig(&a);
        let lines = crate::support::our_lines(&err);
        assert_eq!(code, 2, "{extra:?}: {err}");
        // Our errors are one line; clap's own (a value it cannot parse) add a usage hint.
        assert!(
            lines[0].starts_with("error: ") && lines[0].contains(says),
            "{extra:?}: {lines:?}"
        );
        assert!(!out.exists());
    }
    // A mesh that is not a rig.
    let (code, _, err) = autorig(&[
        "animate",
        data("makehuman-base.obj").to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
        "-o",
        dir.path().join("x.glb").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
}
