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
    // CesiumMan's 21 joints; MakeHuman's hands have fingers, so a finger base each (the clip's
    // LeftFingerBase and RightFingerBase drive them).
    for (name, joints) in [("CesiumMan.glb", 21), ("makehuman-base.obj", 23)] {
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
            err.contains(&format!("on {joints} of {joints} joints")),
            "{name}: every joint driven: {err}"
        );
        crate::support::validate_gltf(&format!("{name} animated"), &out);
        // The animation reads back through the gltf crate: one channel per joint and the root.
        let g = gltf::Gltf::open(&out).unwrap();
        let anim = g.animations().last().expect("an animation");
        assert_eq!(
            anim.channels().count(),
            joints + 1,
            "{name}: {joints} rotations + root translation"
        );
        match crate::support::blender("blender_anim_check.py", &out, "BLENDER_ANIM ") {
            Some((ok, line)) => {
                report(&format!("blender animation, {name}: {line}"));
                assert!(ok, "{line}");
            }
            None => {
                report("SKIPPED blender animation check: set AUTORIG_BLENDER to a Blender binary")
            }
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

/// Done-when 2: on the MakeHuman body rigged with its own artist skeleton (`--skeleton`), our
/// retarget (in place, as the ground truth poses are) puts every joint within 0.05 of the
/// bounding box of where MakeHuman's CMU skeleton goes under the same clip (the ground truth's
/// recipe, `tests/poses.rs`, which reproduces its stored frames), at 10 frames over the clip.
#[test]
fn retarget_onto_the_artist_skeleton_matches_makehumans_own_cmu_pose() {
    let (Some((c, bvh)), Some(gt)) = (crate::poses::load(), shared("gt/makehuman_cmu.json")) else {
        report("SKIPPED retarget_onto_the_artist_skeleton: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("mh-artist.glb");
    rig_cpu(
        &data("makehuman-base.obj"),
        &glb,
        &["--skeleton", gt.to_str().unwrap()],
    );
    let rig = autorig::skeleton::eval::load_rig(&glb).unwrap();
    let map = autorig::motion::retarget::map_joints(&rig.skeleton, &bvh, &[]).unwrap();
    let frames: Vec<usize> = (0..10)
        .map(|i| 150 + i * (bvh.frames.len() - 300) / 9)
        .collect();
    let ours =
        autorig::motion::retarget::retarget(&rig.skeleton, &bvh, &map, &frames, true).unwrap();
    let ref_map: Vec<Option<usize>> = c.joints.iter().map(|j| bvh.joint(&j.name)).collect();
    let corr = crate::poses::corrections(&c, &bvh, &ref_map);
    let (mut worst, mut worst_joint, mut sum, mut count) = (0f64, String::new(), 0f64, 0usize);
    for (k, &f) in frames.iter().enumerate() {
        let (_, reference) = crate::poses::bake(&c, &bvh, &ref_map, &corr, f);
        for (j, joint) in c.joints.iter().enumerate() {
            let ours_j = rig
                .skeleton
                .joints
                .iter()
                .position(|r| r.name == joint.name)
                .expect("the rig keeps the artist's joint names");
            let d = (ours.positions[k][ours_j] - glam::DVec3::from(reference[j].map(f64::from)))
                .length()
                / c.bbox;
            sum += d;
            count += 1;
            if d > worst {
                worst = d;
                worst_joint = format!("{} at frame {f}", joint.name);
            }
        }
    }
    report(&format!(
        "retarget onto the artist skeleton vs MakeHuman's CMU pose, 10 frames: mean {:.4}, worst {worst:.4} ({worst_joint}) of the bbox",
        sum / count as f64
    ));
    assert!(
        worst <= 0.05,
        "worst joint {worst:.4} of the bbox ({worst_joint})"
    );
}

/// Done-when 3's check: `preview --frame N` poses the rig from the animation stored in the file
/// — the joints land where the retarget put them — and four moments of the clip differ.
#[test]
fn preview_frames_show_the_stored_animation() {
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report("SKIPPED preview_frames_show_the_stored_animation: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("c.glb");
    rig_cpu(&data("CesiumMan.glb"), &rig, &[]);
    let anim = dir.path().join("c-anim.glb");
    let (code, _, err) = autorig(&[
        "animate",
        rig.to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
        "-o",
        anim.to_str().unwrap(),
        "--fps",
        "30",
    ]);
    assert_eq!(code, 0, "{err}");
    let loaded = autorig::skeleton::eval::load_rig(&rig).unwrap();
    let bvh = autorig::motion::bvh::Bvh::load(&clip).unwrap();
    let map = autorig::motion::retarget::map_joints(&loaded.skeleton, &bvh, &[]).unwrap();
    let step = ((1.0 / bvh.frame_time) / 30.0).round() as usize;
    let frames: Vec<usize> = (0..bvh.frames.len()).step_by(step).collect();
    let motion =
        autorig::motion::retarget::retarget(&loaded.skeleton, &bvh, &map, &frames, false).unwrap();
    let (mesh, _) = loaded.mesh.clone().unwrap();
    let weights = loaded.weights.clone().unwrap();
    let mut pictures = Vec::new();
    let mut worst_angle = 0f64;
    for k in [0, frames.len() / 3, 2 * frames.len() / 3, frames.len() - 1] {
        let (local, root, count) = autorig::motion::gltf_anim::read_pose(&anim, k).unwrap();
        assert_eq!(count, frames.len());
        let (_, posed) =
            autorig::motion::gltf_anim::pose(&mesh, &loaded.skeleton, &weights, &local, root);
        let worst = posed
            .joints
            .iter()
            .zip(&motion.positions[k])
            .map(|(a, b)| (glam::DVec3::from(a.position.map(f64::from)) - *b).length())
            .fold(0f64, f64::max);
        assert!(
            worst < 1e-4,
            "keyframe {k}: stored pose {worst:.2e} from the retarget"
        );
        // Arms and legs point where the clip's do at that moment (in the rig's axes).
        let (_, clip_pos) = bvh.pose(frames[k]);
        for (a, b) in [
            ("left_upper_arm", "left_lower_arm"),
            ("left_lower_arm", "left_hand"),
            ("right_upper_arm", "right_lower_arm"),
            ("right_lower_arm", "right_hand"),
            ("left_upper_leg", "left_lower_leg"),
            ("left_lower_leg", "left_foot"),
            ("right_upper_leg", "right_lower_leg"),
            ("right_lower_leg", "right_foot"),
        ] {
            let at = |s: &autorig::skeleton::Skeleton, c: &str| {
                glam::DVec3::from(s.canonical(c).unwrap().position.map(f64::from))
            };
            let ours = (at(&posed, b) - at(&posed, a)).normalize();
            let cj = |c: &str| {
                bvh.joints
                    .iter()
                    .position(|j| autorig::motion::retarget::canonical_of(&j.name) == Some(c))
                    .unwrap()
            };
            let theirs = (motion.align * (clip_pos[cj(b)] - clip_pos[cj(a)])).normalize();
            let angle = ours.dot(theirs).clamp(-1.0, 1.0).acos().to_degrees();
            worst_angle = worst_angle.max(angle);
            assert!(
                angle < 15.0,
                "keyframe {k}: {a} → {b} is {angle:.1}° off the clip's"
            );
        }
        let png = dir.path().join(format!("frame-{k}.png"));
        let (code, _, err) = autorig(&[
            "--backend",
            "cpu",
            "preview",
            anim.to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
            "--frame",
            &k.to_string(),
        ]);
        assert_eq!(code, 0, "{err}");
        pictures.push(std::fs::read(&png).unwrap());
    }
    for i in 1..pictures.len() {
        assert!(pictures[i] != pictures[0], "moment {i} looks like moment 0");
    }
    report(&format!(
        "preview frames: 4 moments, limb directions at most {worst_angle:.2}° from the clip's"
    ));
}

/// `rig --bvh` rigs and animates in one go: the same animation as `rig` then `animate`.
#[test]
fn rig_with_bvh_animates_in_one_go() {
    let Some(clip) = shared("cmu-mocap/01_01.bvh") else {
        report("SKIPPED rig_with_bvh_animates_in_one_go: ../shared/data is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (one, rig, two) = (
        dir.path().join("one.glb"),
        dir.path().join("rig.glb"),
        dir.path().join("two.glb"),
    );
    rig_cpu(
        &data("CesiumMan.glb"),
        &one,
        &["--bvh", clip.to_str().unwrap()],
    );
    rig_cpu(&data("CesiumMan.glb"), &rig, &[]);
    let (code, _, err) = autorig(&[
        "animate",
        rig.to_str().unwrap(),
        "--bvh",
        clip.to_str().unwrap(),
        "-o",
        two.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    crate::support::validate_gltf("rig --bvh", &one);
    // The same poses (the two-step path reads the joints back from the file, in f32).
    for k in [0, 500, 1500] {
        let (a, ra, na) = autorig::motion::gltf_anim::read_pose(&one, k).unwrap();
        let (b, rb, nb) = autorig::motion::gltf_anim::read_pose(&two, k).unwrap();
        assert_eq!(na, nb, "keyframes");
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| p.dot(*q).abs())
            .fold(1f64, f64::min);
        assert!(
            worst > 1.0 - 1e-9,
            "keyframe {k}: rotations differ ({worst})"
        );
        let (ra, rb) = (ra.unwrap(), rb.unwrap());
        assert!((ra - rb).length() < 1e-4, "keyframe {k}: root {ra} vs {rb}");
    }
}
