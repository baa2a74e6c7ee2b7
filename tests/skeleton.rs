//! Skeleton extraction and evaluation: `autorig rig` on the acceptance meshes against the
//! artist rigs, the metrics on hand-made skeletons, and the refusal of non-humanoid input.

use crate::support::{autorig, data, eval_json, our_lines, report, rig_cpu, shared};
use autorig::skeleton::eval::{canonical_name, evaluate, winding_number, Rig};
use autorig::skeleton::{Joint, Skeleton};

fn joint(name: &str, parent: Option<usize>, p: [f32; 3]) -> Joint {
    Joint {
        name: name.into(),
        canonical: canonical_name(name).map(str::to_string),
        parent,
        position: p,
    }
}

fn chain(offset: [f32; 3]) -> Skeleton {
    let o = offset;
    Skeleton {
        joints: vec![
            joint("hips", None, [o[0], o[1], o[2]]),
            joint("spine", Some(0), [o[0], 1.0 + o[1], o[2]]),
            joint("head", Some(1), [o[0], 2.0 + o[1], o[2]]),
        ],
    }
}

#[test]
fn metrics_are_zero_on_identical_skeletons_and_scale_with_a_shift() {
    let reference = Rig {
        skeleton: chain([0.0; 3]),
        mesh: None,
        bbox_max_dim: Some(4.0),
        weights: None,
        poses: Vec::new(),
    };
    let same = evaluate(&chain([0.0; 3]), &reference);
    assert_eq!(
        (same.cd_j2j, same.cd_j2b, same.cd_b2b, same.named_mean),
        (0.0, 0.0, 0.0, 0.0)
    );
    // Shifted sideways by 0.4: every joint and bone point is 0.4 from the other skeleton.
    let moved = evaluate(&chain([0.4, 0.0, 0.0]), &reference);
    for v in [
        moved.cd_j2j,
        moved.cd_j2b,
        moved.cd_b2b,
        moved.named_mean,
        moved.named_max,
    ] {
        assert!((v - 0.1).abs() < 1e-6, "{v}");
    }
    // Shifted along the chain by 0.5: joints miss by 0.5 (J2J), but lie on the other's bones
    // except the ends (J2B: one of three joints each way is 0.5 off).
    let along = evaluate(&chain([0.0, 0.5, 0.0]), &reference);
    assert!((along.cd_j2j - 0.125).abs() < 1e-6, "{}", along.cd_j2j);
    assert!(
        (along.cd_j2b - 0.5 / 3.0 / 4.0).abs() < 1e-6,
        "{}",
        along.cd_j2b
    );
    assert_eq!(along.named.len(), 3);
    assert!(along.missing.is_empty());
}

#[test]
fn winding_number_tells_inside_from_outside() {
    let (p, f) = autorig::testing::icosphere(2);
    assert!((winding_number([0.1, 0.2, 0.0], &p, &f) - 1.0).abs() < 1e-6);
    assert!(winding_number([1.5, 0.0, 0.0], &p, &f).abs() < 1e-6);
    // Open surface (a hole): still about 1 deep inside.
    let (p, f) = autorig::testing::sphere_with_hole(2, 0.8);
    assert!(winding_number([0.0, 0.0, 0.0], &p, &f) > 0.8);
}

#[test]
fn joint_names_map_to_canonical_ones() {
    for (name, c) in [
        ("left_upper_arm", Some("left_upper_arm")),
        ("leftUpperArm", Some("left_upper_arm")),
        ("mixamorig:LeftForeArm", Some("left_lower_arm")),
        ("mixamorig:RightUpLeg", Some("right_upper_leg")),
        ("Spine1", Some("chest")),
        ("Skeleton_torso_joint_1", None),
    ] {
        assert_eq!(canonical_name(name), c, "{name}");
    }
}

/// Rigs `mesh` with the CLI and scores it against the ground truth `gt`; returns the scores.
fn rig_and_eval(mesh: &std::path::Path, gt: &std::path::Path) -> serde_json::Value {
    rig_and_eval_with(mesh, gt, &[])
}

/// [`rig_and_eval`] with extra `rig` arguments (e.g. `--method ncv`).
fn rig_and_eval_with(
    mesh: &std::path::Path,
    gt: &std::path::Path,
    extra: &[&str],
) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rig.json");
    rig_cpu(mesh, &out, extra);
    eval_json(&out, gt)
}

fn check_targets(name: &str, s: &serde_json::Value, j2j_max: f64) {
    let f = |k: &str| s[k].as_f64().unwrap();
    report(&format!(
        "rig {name}: {} joints, CD-J2J {:.4}, CD-J2B {:.4}, CD-B2B {:.4}, named mean {:.4} (max {:.4}), inside {:.0}%",
        s["predicted_joints"],
        f("cd_j2j"),
        f("cd_j2b"),
        f("cd_b2b"),
        f("named_mean"),
        f("named_max"),
        100.0 * f("inside_fraction")
    ));
    assert!(s["predicted_joints"].as_u64().unwrap() >= 15);
    assert!(f("cd_j2j") <= j2j_max, "{name}: CD-J2J {}", f("cd_j2j"));
    assert!(
        f("named_mean") <= 0.05,
        "{name}: named mean {}",
        f("named_mean")
    );
    assert_eq!(f("inside_fraction"), 1.0, "{name}: every joint inside");
    assert!(
        s["missing"].as_array().unwrap().is_empty(),
        "{name}: {}",
        s["missing"]
    );
}

#[test]
fn rig_cesium_man_against_the_artist_skeleton() {
    let Some(gt) = shared("gt/CesiumMan.json") else {
        report("SKIPPED rig_cesium_man_against_the_artist_skeleton: ../shared/data/gt is not here");
        return;
    };
    let s = rig_and_eval(&data("CesiumMan.glb"), &gt);
    check_targets("CesiumMan", &s, 0.035);
}

#[test]
fn rig_makehuman_body_against_the_artist_skeleton() {
    let Some(gt) = shared("gt/makehuman_cmu.json") else {
        report(
            "SKIPPED rig_makehuman_body_against_the_artist_skeleton: ../shared/data/gt is not here",
        );
        return;
    };
    let s = rig_and_eval(&data("makehuman-base.obj"), &gt);
    check_targets("MakeHuman body", &s, 0.03);
}

/// A third joint convention on the same body: MakeHuman's Mixamo skeleton (`rig.mixamo.json`,
/// joint heads at the mean of a joint cube or of listed vertices of `base.obj`). The torso
/// proportions are a consensus of this, the CMU skeleton and CesiumMan's, so this keeps the
/// consensus honest (measured: CD-J2J 0.0202, named mean 0.0189).
#[test]
fn rig_makehuman_body_against_its_mixamo_skeleton() {
    let (Some(rig), Some(obj), Some(gt)) = (
        shared("makehuman/rig.mixamo.json"),
        shared("makehuman/base.obj"),
        shared("gt/makehuman_cmu.json"),
    ) else {
        report(
            "SKIPPED rig_makehuman_body_against_its_mixamo_skeleton: ../shared/data is not here",
        );
        return;
    };
    let (mut verts, mut groups) = (
        Vec::new(),
        std::collections::HashMap::<String, Vec<usize>>::new(),
    );
    let mut group = String::new();
    for line in std::fs::read_to_string(obj).unwrap().lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => verts.push(
                it.take(3)
                    .map(|x| x.parse::<f64>().unwrap())
                    .collect::<Vec<_>>(),
            ),
            Some("g") | Some("o") => group = it.next().unwrap_or_default().to_string(),
            Some("f") => groups
                .entry(group.clone())
                .or_default()
                .extend(it.map(|t| t.split('/').next().unwrap().parse::<usize>().unwrap() - 1)),
            _ => {}
        }
    }
    let bones: serde_json::Value = serde_json::from_slice(&std::fs::read(rig).unwrap()).unwrap();
    let bones = bones["bones"].as_object().unwrap();
    let head = |b: &serde_json::Value| -> [f64; 3] {
        let h = &b["head"];
        let mut idx: Vec<usize> = match h["strategy"].as_str().unwrap() {
            "CUBE" => groups[h["cube_name"].as_str().unwrap()].clone(),
            _ => serde_json::from_value(h["vertex_indices"].clone()).unwrap(),
        };
        idx.sort_unstable();
        idx.dedup();
        let mut p = [0.0; 3];
        for &i in &idx {
            for k in 0..3 {
                p[k] += verts[i][k] / idx.len() as f64;
            }
        }
        p
    };
    // Body joints only (no fingers), parents first.
    let keep: Vec<&String> = bones
        .keys()
        .filter(|n| {
            !["Index", "Middle", "Pinky", "Ring", "Thumb"]
                .iter()
                .any(|f| n.contains(f))
        })
        .collect();
    let mut order: Vec<&String> = Vec::new();
    while order.len() < keep.len() {
        for n in &keep {
            let parent = bones[n.as_str()]["parent"].as_str();
            let ready = parent.is_none_or(|p| {
                !keep.iter().any(|k| k.as_str() == p) || order.iter().any(|o| o.as_str() == p)
            });
            if ready && !order.contains(n) {
                order.push(n);
            }
        }
    }
    let joints: Vec<serde_json::Value> = order
        .iter()
        .map(|n| {
            let parent = bones[n.as_str()]["parent"].as_str();
            serde_json::json!({
                "name": n,
                "canonical": canonical_name(n),
                "parent": parent.and_then(|p| order.iter().position(|o| o.as_str() == p)).map_or(-1, |i| i as i64),
                "position": head(&bones[n.as_str()]),
            })
        })
        .collect();
    let mut reference: serde_json::Value =
        serde_json::from_slice(&std::fs::read(gt).unwrap()).unwrap();
    reference["joints"] = serde_json::Value::Array(joints);
    reference["poses"] = serde_json::Value::Array(vec![]);
    reference["weights"] = serde_json::json!({});
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("makehuman_mixamo.json");
    std::fs::write(&path, reference.to_string()).unwrap();
    let s = rig_and_eval(&data("makehuman-base.obj"), &path);
    check_targets("MakeHuman body (Mixamo skeleton)", &s, 0.025);
    assert!(s["named_mean"].as_f64().unwrap() <= 0.025, "{s}");
}

/// Skinning scores of `autorig eval`: zero against itself, the exact L1 of a known change, and
/// joint matching by canonical name when the names differ.
#[test]
fn eval_scores_skinning_weights() {
    let Some(gt) = shared("gt/makehuman_cmu.json") else {
        report("SKIPPED eval_scores_skinning_weights: ../shared/data/gt is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let score = |pred: &std::path::Path| eval_json(pred, &gt)["skin"].clone();
    let same = score(&gt);
    assert_eq!(same["matched_by"], "name");
    assert_eq!(same["l1_mean"].as_f64(), Some(0.0));
    assert_eq!(same["precision"].as_f64(), Some(1.0));
    assert_eq!(same["recall"].as_f64(), Some(1.0));

    // Every vertex bound to the root alone: L1 = 2 (1 − w_root) per vertex.
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&gt).unwrap()).unwrap();
    let nv = v["vertices"].as_array().unwrap().len();
    let root = v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .position(|j| j["parent"] == -1)
        .unwrap();
    let (mut expected, mut rooted_prec) = (0.0, 0usize);
    let mut rooted = serde_json::Map::new();
    for i in 0..nv {
        let w_root: f64 = v["weights"][i.to_string()]
            .as_array()
            .map(|l| {
                l.iter()
                    .filter(|p| p[0] == root)
                    .map(|p| p[1].as_f64().unwrap())
                    .sum()
            })
            .unwrap_or(0.0);
        let total: f64 = v["weights"][i.to_string()]
            .as_array()
            .map(|l| l.iter().map(|p| p[1].as_f64().unwrap()).sum())
            .unwrap_or(0.0);
        expected += (1.0 - w_root) + (total - w_root);
        rooted_prec += (w_root >= 0.01) as usize;
        rooted.insert(i.to_string(), serde_json::json!([[root, 1.0]]));
    }
    expected /= nv as f64;
    let mut r = v.clone();
    r["weights"] = serde_json::Value::Object(rooted);
    let p = dir.path().join("rooted.json");
    std::fs::write(&p, r.to_string()).unwrap();
    let rooted = score(&p);
    let l1 = rooted["l1_mean"].as_f64().unwrap();
    assert!((l1 - expected).abs() < 1e-4, "{l1} vs {expected}");
    let precision = rooted["precision"].as_f64().unwrap();
    // (A weight of exactly 0.01 is just below it in f32: allow a vertex or two.)
    assert!(
        (precision - rooted_prec as f64 / nv as f64).abs() <= 2.0 / nv as f64,
        "{precision} vs {rooted_prec}/{nv}"
    );
    assert!(rooted["recall"].as_f64().unwrap() < 0.5);

    // Other joint names, same canonical names and weights: matched by canonical name, L1 0.
    for j in v["joints"].as_array_mut().unwrap() {
        let name = format!("other:{}", j["name"].as_str().unwrap());
        j["name"] = serde_json::Value::String(name);
    }
    let p = dir.path().join("renamed.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let renamed = score(&p);
    assert_eq!(renamed["matched_by"], "canonical");
    assert!(renamed["l1_mean"].as_f64().unwrap() < 1e-6, "{renamed}");

    // A finger base the reference does not name (autorig's `left_fingers`, child of the
    // hand) holding the hand's weights: its vertices are still on the left arm.
    let joints = v["joints"].as_array().unwrap().clone();
    let hand = joints
        .iter()
        .position(|j| j["canonical"] == "left_hand")
        .unwrap();
    let mut fingers = joints[hand].clone();
    fingers["name"] = "other:fingers".into();
    fingers["canonical"] = "left_fingers".into();
    fingers["parent"] = hand.into();
    v["joints"].as_array_mut().unwrap().push(fingers);
    let (mut moved, id) = (0usize, joints.len());
    for (_, l) in v["weights"].as_object_mut().unwrap().iter_mut() {
        for pair in l.as_array_mut().unwrap() {
            if pair[0] == hand {
                pair[0] = id.into();
                moved += 1;
            }
        }
    }
    assert!(moved > 0);
    v["poses"] = serde_json::json!([]);
    let p = dir.path().join("fingers.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let with_fingers = score(&p);
    assert_eq!(
        with_fingers["part_agreement"].as_f64(),
        Some(1.0),
        "{with_fingers}"
    );
    report(&format!("eval skinning: all weights on the root scores L1 {l1:.4} (expected {expected:.4}), recall {}", rooted["recall"]));
}

/// Issue 19, the deformation error of `eval`: CesiumMan rigged with its artist skeleton and
/// posed in the gt file's 8 poses with our weights, against the same poses with the artist's
/// (the stored vertices): a small figure, per pose and overall, on the human-readable line too.
/// The artist's own weights score 0, also when paired by canonical name; our own skeleton,
/// whose shoulders CesiumMan's 19 joints do not have, gets the reason instead; a pose with a
/// vertex missing is refused in one line naming the file.
#[test]
fn eval_reports_the_deformation_error_in_the_gt_poses() {
    let Some(gt) = shared("gt/CesiumMan.json") else {
        report("SKIPPED eval_reports_the_deformation_error: ../shared/data/gt is not here");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("skel.glb");
    rig_cpu(
        &data("CesiumMan.glb"),
        &glb,
        &["--skeleton", gt.to_str().unwrap()],
    );
    let s = eval_json(&glb, &gt);
    let d = &s["skin"]["deformation"];
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(d["matched_by"], "name", "{s}");
    assert_eq!(
        (d["poses"].as_u64(), d["vertices"].as_u64()),
        (Some(8), Some(3273))
    );
    let (mean, max) = (f(d, "mean"), f(d, "max"));
    assert!(f(d, "fit_residual_max") < 1e-5, "{d}");
    assert!(mean > 1e-4 && mean < 0.01 && max > mean && max < 0.2, "{d}");
    let per: Vec<&serde_json::Value> = d["per_pose"].as_array().unwrap().iter().collect();
    assert_eq!(per.len(), 8);
    let per_mean = per.iter().map(|p| f(p, "mean")).sum::<f64>() / 8.0;
    let per_max = per.iter().map(|p| f(p, "max")).fold(0.0, f64::max);
    assert!((per_mean - mean).abs() < 1e-12 && per_max == max, "{d}");
    let (code, text, err) = autorig(&["eval", glb.to_str().unwrap(), gt.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains(&format!("deformation mean {mean:.4}, max {max:.4}")),
        "{text}"
    );
    report(&format!(
        "deformation error, CesiumMan with its artist skeleton: mean {mean:.4}, max {max:.4} \
         over 8 poses (fit residual {:.1e})",
        f(d, "fit_residual_max")
    ));

    let own = eval_json(&gt, &gt);
    let d = &own["skin"]["deformation"];
    assert!(f(d, "mean") < 1e-7 && f(d, "max") < 1e-5, "{d}");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&gt).unwrap()).unwrap();
    let mut renamed = v.clone();
    for j in renamed["joints"].as_array_mut().unwrap() {
        let name = format!("other:{}", j["name"].as_str().unwrap());
        j["name"] = serde_json::Value::String(name);
    }
    let p = dir.path().join("renamed.json");
    std::fs::write(&p, renamed.to_string()).unwrap();
    let d = &eval_json(&p, &gt)["skin"]["deformation"];
    assert_eq!(d["matched_by"], "name or canonical name", "{d}");
    assert!(f(d, "mean") < 1e-7, "{d}");

    let ours = dir.path().join("own.glb");
    rig_cpu(&data("CesiumMan.glb"), &ours, &[]);
    let k = &eval_json(&ours, &gt)["skin"];
    assert!(k["deformation"].is_null(), "{k}");
    let why = k["deformation_absent"].as_str().unwrap();
    assert!(
        why.contains("leftShoulder") && why.contains("rightShoulder"),
        "{why}"
    );

    v["poses"][0]["vertices"].as_array_mut().unwrap().pop();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let (code, _, err) = autorig(&["eval", glb.to_str().unwrap(), bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(our_lines(&err).len(), 1, "{err}");
    assert!(
        err.contains("bad.json") && err.contains("pose 0 has 3272 vertices"),
        "{err}"
    );
}

#[test]
fn a_fox_is_refused_as_not_a_humanoid_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.json");
    let p = data("Fox.glb");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let lines = our_lines(&err);
    assert_eq!(code, 2, "{err}");
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("error: ")
            && lines[0].contains("Fox.glb")
            && lines[0].contains("not a humanoid"),
        "{err}"
    );
    assert!(!out.exists(), "no output on refusal");
    // --force writes it, flagged.
    let rep = dir.path().join("fox-report.json");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--force",
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    let c = r["humanoid"]["confidence"].as_f64().unwrap();
    assert!(c < 0.5, "confidence {c}");
    report(&format!(
        "rig Fox: refused; forced rig has confidence {c:.2}: {}",
        r["humanoid"]["reasons"]
    ));
}

#[test]
fn eval_rejects_a_malformed_rig_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(
        &bad,
        br#"{"joints": [{"name": "a", "canonical": null, "parent": 3, "position": [0,0,0]}]}"#,
    )
    .unwrap();
    let (code, _, err) = autorig(&["eval", bad.to_str().unwrap(), bad.to_str().unwrap()]);
    let lines = our_lines(&err);
    assert_eq!(code, 2, "{err}");
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("bad.json") && lines[0].contains("parent"),
        "{err}"
    );
}

/// Rigs every skinned frame stored in a gt file (the character posed by linear blend skinning
/// with the artist weights) and scores it against the posed artist joints. Returns, per frame,
/// (CD-J2J, mean named error, max named error, canonical names in tree order with parents).
#[allow(clippy::type_complexity)]
fn rig_gt_poses(file: &str) -> Option<Vec<(f64, f64, f64, Vec<(String, Option<usize>)>)>> {
    let frames = rig_gt_frames(file, |i| i > 0)?;
    Some(frames.into_iter().map(|f| f.0).collect())
}

/// [`rig_gt_poses`] on the frames `keep` chooses (0 is the bind pose, 1.. the gt poses), each
/// with its rig's facing cues.
#[allow(clippy::type_complexity)]
fn rig_gt_frames(
    file: &str,
    keep: impl Fn(usize) -> bool,
) -> Option<
    Vec<(
        (f64, f64, f64, Vec<(String, Option<usize>)>),
        autorig::skeleton::humanoid::FacingCues,
    )>,
> {
    let path = shared(&format!("gt/{file}"))?;
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let tris: Vec<[u32; 3]> = serde_json::from_value(gt["triangles"].clone()).unwrap();
    let mut joints: Vec<Joint> = serde_json::from_value(gt["joints"].clone()).unwrap();
    let bind = serde_json::json!({
        "vertices": gt["vertices"],
        "joints": joints.iter().map(|j| j.position).collect::<Vec<_>>(),
    });
    let mut out = Vec::new();
    let frames = std::iter::once(&bind).chain(gt["poses"].as_array().unwrap());
    for (_, pose) in frames.enumerate().filter(|(i, _)| keep(*i)) {
        let verts: Vec<[f32; 3]> = serde_json::from_value(pose["vertices"].clone()).unwrap();
        let posed: Vec<[f32; 3]> = serde_json::from_value(pose["joints"].clone()).unwrap();
        let rig = rig_obj(
            verts
                .iter()
                .map(|v| format!("v {} {} {}", v[0], v[1], v[2])),
            &tris,
        );
        for (j, p) in joints.iter_mut().zip(&posed) {
            j.position = *p;
        }
        let reference = Rig {
            skeleton: Skeleton {
                joints: joints.clone(),
            },
            mesh: Some((verts, tris.clone())),
            bbox_max_dim: gt["bbox_max_dim"].as_f64(),
            weights: None,
            poses: Vec::new(),
        };
        let s = evaluate(&rig.skeleton, &reference);
        assert_eq!(
            s.inside_fraction,
            Some(1.0),
            "{file}: every joint inside the posed mesh"
        );
        let topology = rig
            .skeleton
            .joints
            .iter()
            .map(|j| (j.canonical.clone().unwrap_or_default(), j.parent))
            .collect();
        let facing = rig.report.humanoid.as_ref().unwrap().facing;
        out.push(((s.cd_j2j, s.named_mean, s.named_max, topology), facing));
    }
    Some(out)
}

/// The skeleton-only rig of an OBJ (no declared axes) made of `vertices` (each a `v x y z`
/// line, written as the caller wants it rounded) and `triangles`.
fn rig_obj(vertices: impl Iterator<Item = String>, triangles: &[[u32; 3]]) -> autorig::Rig {
    let mut obj = String::new();
    for v in vertices {
        obj += &v;
        obj.push('\n');
    }
    for t in triangles {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let name = std::path::Path::new("posed.obj");
    let mesh = autorig::Mesh::from_bytes(obj.as_bytes(), autorig::mesh::Format::Obj, name).unwrap();
    autorig::rig(&mesh, &crate::support::skeleton_only(), None, &()).unwrap()
}

/// One gt frame of `file` (0: the bind pose, i: pose i − 1) rigged as OBJ, its figures
/// reported: (CD-J2J, named mean, worst named joint). `None`, reported as skipped for `test`,
/// without ../shared/data/gt.
fn one_gt_frame(test: &str, file: &str, frame: usize) -> Option<(f64, f64, f64)> {
    let Some(rigs) = rig_gt_frames(file, |i| i == frame) else {
        report(&format!("SKIPPED {test}: ../shared/data/gt is not here"));
        return None;
    };
    let ((j2j, named, max, _), _) = &rigs[0];
    report(&format!(
        "{file} frame {frame}: CD-J2J {j2j:.4}, named mean {named:.4}, worst joint {max:.4}"
    ));
    Some((*j2j, *named, *max))
}

/// Which way a body faces where its toes mislead (issue 18): q_alien's legs end in points, and
/// q_female_dress's second gt pose (`Female_Death`: kneeling, its feet flat behind it) has toes
/// that point backwards, both written as OBJ (no declared front). Their knees and elbows, which bend
/// forward and backward, turn them round (measured: named mean 0.050 and 0.037; 0.234 and 0.165
/// mirrored).
#[test]
fn a_body_whose_toes_mislead_faces_the_way_its_knees_and_elbows_bend() {
    for (file, frame) in [("q_alien.json", 0), ("q_female_dress.json", 2)] {
        let Some(rigs) = rig_gt_frames(file, |i| i == frame) else {
            report(&format!("SKIPPED a_body_whose_toes_mislead_faces_the_way_its_knees_and_elbows_bend ({file}): ../shared/data/gt is not here"));
            continue;
        };
        let ((_, named, _, _), facing) = &rigs[0];
        report(&format!(
            "{file} frame {frame}: named mean {named:.4}, facing {facing:?}"
        ));
        assert!(*named < 0.06, "{file} frame {frame}: named mean {named}");
        assert!(facing.vote() > 0.0, "{file}: {facing:?}");
        assert!(
            facing.knees + facing.elbows > 0.0,
            "{file}: the limbs bend the anatomical way in the rig's frame: {facing:?}"
        );
    }
}

/// Pose invariance on the gt files' skinned frames (8 per character). On the MakeHuman body the
/// bounds are issue 4's pose targets (measured: CD-J2J ≤ 0.027, mean ≤ 0.025, worst joint
/// 0.058); on CesiumMan they are regression bounds at what the method achieves (CD-J2J ≤ 0.029,
/// mean ≤ 0.039, worst joint 0.113: its chest, which this artist puts far higher than the other
/// two conventions the torso proportions follow).
#[test]
fn posed_characters_rig_to_the_same_topology_and_places() {
    for (file, bounds) in [
        ("CesiumMan.json", (0.035, 0.04, 0.12)),
        ("makehuman_cmu.json", (0.03, 0.03, 0.06)),
    ] {
        let Some(frames) = rig_gt_poses(file) else {
            report(&format!("SKIPPED posed_characters_rig_to_the_same_topology_and_places ({file}): ../shared/data/gt is not here"));
            continue;
        };
        let first = &frames[0].3;
        let (mut j2j, mut mean, mut max) = (0f64, 0f64, 0f64);
        for (a, b, c, topo) in &frames {
            assert_eq!(topo, first, "{file}: same topology in every pose");
            (j2j, mean, max) = (j2j.max(*a), mean.max(*b), max.max(*c));
        }
        report(&format!(
            "rig posed {file}: {} frames, worst CD-J2J {j2j:.4}, worst mean named error {mean:.4}, worst joint {max:.4}",
            frames.len()
        ));
        assert!(
            j2j <= bounds.0 && mean <= bounds.1 && max <= bounds.2,
            "{file}: {j2j} {mean} {max}"
        );
    }
}

/// The paper's NCV baseline runs on the same meshes; GPS beats it on CD-J2J there (the paper's
/// robustness claim, measured rather than repeated).
#[test]
fn ncv_method_rigs_the_same_meshes_and_gps_beats_it() {
    for (mesh, gt) in [
        ("CesiumMan.glb", "gt/CesiumMan.json"),
        ("makehuman-base.obj", "gt/makehuman_cmu.json"),
    ] {
        let Some(gt) = shared(gt) else {
            report("SKIPPED ncv_method_rigs_the_same_meshes_and_gps_beats_it: ../shared/data/gt is not here");
            return;
        };
        let m = data(mesh);
        let ncv = rig_and_eval_with(&m, &gt, &["--method", "ncv"]);

        let gps = rig_and_eval(&m, &gt);
        let (n, g) = (
            ncv["cd_j2j"].as_f64().unwrap(),
            gps["cd_j2j"].as_f64().unwrap(),
        );
        report(&format!(
            "rig {mesh}: NCV method CD-J2J {n:.4} CD-J2B {:.4} CD-B2B {:.4}, inside {:.0}%; GPS CD-J2J {g:.4}",
            ncv["cd_j2b"].as_f64().unwrap(),
            ncv["cd_b2b"].as_f64().unwrap(),
            100.0 * ncv["inside_fraction"].as_f64().unwrap()
        ));
        assert_eq!(ncv["predicted_joints"], 21);
        assert_eq!(ncv["inside_fraction"].as_f64().unwrap(), 1.0);
        assert!(n <= 0.05, "{mesh}: NCV CD-J2J {n}");
        assert!(g < n, "{mesh}: GPS {g} vs NCV {n}");
    }
}

/// `rig -o X.glb` on a glTF writes the asset back with the rig: the file's vertices, UVs,
/// normals, material and texture, one skin (the file's own replaced) whose joint nodes sit at
/// the skeleton's joints, weights summing to 1. With `AUTORIG_GLTF_VALIDATOR` naming a Node
/// script around the Khronos validator (`validateBytes`, exit 1 on errors, as in
/// `../shared/NOTES.md`), the file must also pass it with no warnings.
#[test]
fn rig_writes_a_glb_with_the_joint_tree() {
    let dir = tempfile::tempdir().unwrap();
    let (glb, json) = (dir.path().join("rig.glb"), dir.path().join("rig.json"));
    let m = data("CesiumMan.glb");
    for out in [&glb, &json] {
        rig_cpu(&m, out, &[]);
    }
    let skel: Skeleton = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let (doc, buffers, _) = gltf::import(&glb).unwrap();
    let scene = doc.default_scene().unwrap();
    let mut found = 0;
    let mut stack: Vec<(gltf::Node, glam::Vec3)> =
        scene.nodes().map(|n| (n, glam::Vec3::ZERO)).collect();
    while let Some((node, base)) = stack.pop() {
        let at = base + glam::Vec3::from(node.transform().decomposed().0);
        let vrm = |j: &autorig::skeleton::Joint| {
            autorig::export::joint_name(
                j.canonical.as_deref(),
                &j.name,
                autorig::export::Names::Vrm,
            )
        };
        if let Some(j) = skel
            .joints
            .iter()
            .find(|j| Some(vrm(j).as_str()) == node.name())
        {
            assert!(
                (at - glam::Vec3::from(j.position)).length() < 1e-5,
                "{}",
                j.name
            );
            found += 1;
        }
        if let Some(mesh) = node.mesh() {
            let prim = mesh.primitives().next().unwrap();
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            // The asset itself: the file's 3 273 vertices (UV seams unwelded), its UVs and
            // normals, not the 2 338-vertex cleaned mesh.
            assert_eq!(reader.read_positions().unwrap().count(), 3273);
            assert_eq!(reader.read_indices().unwrap().into_u32().count(), 3 * 4672);
            assert!(reader.read_tex_coords(0).is_some() && reader.read_normals().is_some());
            assert!(prim.material().index().is_some(), "the material is kept");
            let skin = node.skin().expect("the mesh is skinned");
            assert_eq!(skin.joints().count(), skel.joints.len());
            let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
            assert_eq!(weights.len(), 3273);
            for w in &weights {
                let s: f32 = w.iter().sum();
                assert!(
                    (s - 1.0).abs() < 1e-6 && w.iter().all(|&x| x >= 0.0),
                    "{w:?}"
                );
            }
        }
        stack.extend(node.children().map(|c| (c, at)));
    }
    assert_eq!(found, skel.joints.len(), "every joint is a node");
    assert_eq!(doc.textures().count(), 1, "the texture is kept");
    assert_eq!(doc.images().count(), 1);
    assert_eq!(doc.skins().count(), 1, "the file's own skin is replaced");
    crate::support::validate_gltf("rig.glb", &glb);
}

/// The joints of a skeleton JSON, each `(name, parent name, position)`, for comparing two
/// skeletons whatever their joint order.
fn joint_tree(s: &Skeleton) -> Vec<(String, Option<String>, [f32; 3])> {
    let mut t: Vec<_> = s
        .joints
        .iter()
        .map(|j| {
            (
                j.name.clone(),
                j.parent.map(|p| s.joints[p].name.clone()),
                j.position,
            )
        })
        .collect();
    t.sort_by(|a, b| a.0.cmp(&b.0));
    t
}

/// Issue 19: `--skeleton` takes joints in any order (the Quaternius ground truths list an IK
/// foot before its shin). The rig's own skeleton, reversed (every child before its parent) and
/// renamed, skins CesiumMan; the output has the given names, the same tree and positions.
#[test]
fn skeleton_in_any_order_rigs_and_keeps_its_names() {
    let dir = tempfile::tempdir().unwrap();
    let own = dir.path().join("own.json");
    rig_cpu(&data("CesiumMan.glb"), &own, &[]);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&own).unwrap()).unwrap();
    let joints = v["joints"].as_array().unwrap();
    let n = joints.len();
    let reversed: Vec<serde_json::Value> = joints
        .iter()
        .rev()
        .map(|j| {
            let mut j = j.clone();
            j["name"] = format!("Bone_{}", j["name"].as_str().unwrap()).into();
            let p = j["parent"].as_i64().unwrap();
            j["parent"] = if p < 0 { -1 } else { n as i64 - 1 - p }.into();
            j
        })
        .collect();
    assert!(reversed[0]["parent"].as_i64().unwrap() > 0, "a child first");
    let given = dir.path().join("reversed.json");
    std::fs::write(
        &given,
        serde_json::to_vec(&serde_json::json!({ "joints": reversed })).unwrap(),
    )
    .unwrap();
    let glb = dir.path().join("skinned.glb");
    rig_cpu(
        &data("CesiumMan.glb"),
        &glb,
        &["--skeleton", given.to_str().unwrap()],
    );
    let out = autorig::skeleton::eval::load_rig(&glb).unwrap();
    let read = autorig::skeleton::eval::load_rig(&given).unwrap();
    let tree = joint_tree(&out.skeleton);
    assert_eq!(tree.len(), n);
    assert!(tree.iter().all(|(name, _, _)| name.starts_with("Bone_")));
    for ((a, pa, xa), (b, pb, xb)) in tree.iter().zip(joint_tree(&read.skeleton).iter()) {
        assert_eq!((a, pa), (b, pb));
        assert!(
            (0..3).all(|k| (xa[k] - xb[k]).abs() < 1e-5),
            "{a}: {xa:?} {xb:?}"
        );
    }
    assert!(out.weights.is_some(), "skinned");
    // The reversed file scores as the same skeleton as the original.
    let s = eval_json(&given, &own);
    assert!(s["cd_j2j"].as_f64().unwrap() < 1e-6, "{s}");
}

/// A gt-style JSON with a child before its parent: read parents first, already-ordered joints
/// keeping their places, the weights following their joints; a parent cycle is refused with one
/// line naming the problem; several roots (a forest) are read with each root kept.
#[test]
fn skeleton_json_is_read_parents_first_with_its_weights() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, joints: serde_json::Value| {
        let p = dir.path().join(name);
        let v = serde_json::json!({
            "vertices": [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
            "triangles": [[0, 1, 2]],
            "joints": joints,
            "weights": {"0": [[0, 1.0]], "1": [[1, 0.25], [2, 0.75]], "2": [[3, 1.0]]},
        });
        std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
        p
    };
    let j = |name: &str, parent: i64| serde_json::json!({"name": name, "canonical": null, "parent": parent, "position": [0.0, 0.0, 0.0]});
    // foot (0) hangs from shin (3); shin from hips (1); spine (2) from hips.
    let p = write(
        "shuffled.json",
        serde_json::json!([j("foot", 3), j("hips", -1), j("spine", 1), j("shin", 1)]),
    );
    let rig = autorig::skeleton::eval::load_rig(&p).unwrap();
    let names: Vec<&str> = rig
        .skeleton
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names, ["hips", "spine", "shin", "foot"]);
    let parents: Vec<Option<usize>> = rig.skeleton.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(0), Some(2)]);
    let w = rig.weights.unwrap();
    let named = |v: usize| -> Vec<(&str, f32)> {
        w[v].iter().map(|&(k, x)| (names[k as usize], x)).collect()
    };
    assert_eq!(named(0), [("foot", 1.0)]);
    assert_eq!(named(1), [("hips", 0.25), ("spine", 0.75)]);
    assert_eq!(named(2), [("shin", 1.0)]);

    let cycle = write(
        "cycle.json",
        serde_json::json!([j("a", -1), j("b", 2), j("c", 1), j("d", 0)]),
    );
    let e = autorig::skeleton::eval::load_rig(&cycle)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cycle") && !e.contains('\n'), "{e}");
    let two = write(
        "two-roots.json",
        serde_json::json!([j("d", 3), j("a", -1), j("b", 1), j("c", -1)]),
    );
    let rig = autorig::skeleton::eval::load_rig(&two).unwrap();
    let tree: Vec<(&str, Option<usize>)> = rig
        .skeleton
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.parent))
        .collect();
    assert_eq!(
        tree,
        [("a", None), ("b", Some(0)), ("c", None), ("d", Some(2))]
    );
    assert_eq!(rig.skeleton.roots(), [0, 2]);
}

/// Issue 22: an FBX's own skin is readable by `autorig eval` as a reference rig — its bones at
/// their bind-pose positions and its clusters' weights (Quaternius' zombie, whose ground truth
/// was extracted from the same rig: the same joints and weights); a file without a skin is
/// refused in one line.
#[test]
fn eval_reads_an_fbx_skin_as_a_reference_rig() {
    let Some(fbx) = crate::support::shared("humanoids/q_zombie.fbx") else {
        crate::support::report(
            "SKIPPED eval_reads_an_fbx_skin_as_a_reference_rig: ../shared/data is not here",
        );
        return;
    };
    let gt = crate::support::shared("gt/q_zombie.json").unwrap();
    let e = crate::support::eval_json(&fbx, &gt);
    let (cd, l1) = (
        e["cd_j2j"].as_f64().unwrap(),
        e["skin"]["l1_mean"].as_f64().unwrap(),
    );
    assert_eq!(e["predicted_joints"], e["reference_joints"], "{e}");
    assert!(cd < 1e-4 && l1 < 1e-3, "CD-J2J {cd:.1e}, skin L1 {l1:.1e}");
    let (code, _, err) = crate::support::autorig(&[
        "eval",
        crate::support::data("box2.fbx").to_str().unwrap(),
        gt.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("box2.fbx") && err.contains("no skin"), "{err}");
    crate::support::report(&format!(
        "eval of q_zombie.fbx's own skin against its gt: CD-J2J {cd:.1e}, skin L1 {l1:.1e}"
    ));
}

/// A crouching character of parts (mannequiny's first gt pose, `air_jump_anticipation`, as
/// OBJ, rigged on the envelope of its parts): its legs' sections grow only gradually up to the
/// geodesic centre's level, and the hips are found past it rather than at the knees, where
/// the stage-1 cut put them (measured: named mean 0.025; 0.087 when the search stopped at the
/// centre).
#[test]
fn a_crouching_character_of_parts_finds_its_hips_above_the_knees() {
    let Some((_, named, max)) = one_gt_frame(
        "a_crouching_character_of_parts_finds_its_hips_above_the_knees",
        "mannequiny.json",
        1,
    ) else {
        return;
    };
    assert!(named < 0.04 && max < 0.1, "named {named}, worst {max}");
}

/// A limb whose parts give no root takes its twin's length along the surface (issue 18):
/// q_zombie's second gt pose (`ZombieBite`, as OBJ) has its left thigh in the torso's stage-1
/// segment, so the leg's parts were the shin and foot alone, with no ankle cut, and its hip
/// fell back on the segment's cut at the knee (measured: named mean 0.047; 0.087 before, left
/// upper leg 0.41 off).
#[test]
fn a_limb_without_a_root_takes_its_twins_length() {
    let Some((_, named, max)) = one_gt_frame(
        "a_limb_without_a_root_takes_its_twins_length",
        "q_zombie.json",
        2,
    ) else {
        return;
    };
    assert!(named < 0.06 && max < 0.2, "named {named}, worst {max}");
}

/// A round head's sampled tip off its midline (issue 18): q_alien's first gt pose
/// (`Alien_Clapping`, as OBJ) samples its helmet's crown far down the back, where the hands
/// lie 2.61 and 3.04 from it along the surface; the prior then took a hand for the head and
/// the feet for hands (CD-J2J 0.074, named mean 0.325). Scored at the point of the crown's cap
/// that fits best, the helmet is the head (measured: CD-J2J 0.038, named mean 0.124; the rest
/// is its facing, which its pointed feet leave mirrored: 0.162 since the hands go with the feet
/// along the surface, when the hands, right before, went mirrored with the feet).
#[test]
fn a_round_head_is_the_head_though_its_sampled_tip_is_off_the_midline() {
    let Some((j2j, named, _)) = one_gt_frame(
        "a_round_head_is_the_head_though_its_sampled_tip_is_off_the_midline",
        "q_alien.json",
        1,
    ) else {
        return;
    };
    assert!(j2j < 0.05 && named < 0.2, "CD-J2J {j2j}, named {named}");
}

/// The hands' paths part nearer the head than the feet's (issue 18): q_robot written as OBJ
/// (no declared up) has arms as long as its legs along the surface and a torso so short and
/// wide that the spine's four-point test sees no spine at all, so the prior paired a hand
/// with a foot as "the hands" (named mean 0.197). The torso term (the shoulders at least
/// 0.15 of the height nearer the head than the pelvis, along the head's paths) gives it its
/// roles (measured: named mean 0.070, CD-J2J 0.046; the mixed roles had CD-J2J 0.04 too, so
/// the names are what this checks).
#[test]
fn a_robot_with_arms_as_long_as_its_legs_keeps_its_hands_apart_from_its_feet() {
    let Some((j2j, named, _)) = one_gt_frame(
        "a_robot_with_arms_as_long_as_its_legs_keeps_its_hands_apart_from_its_feet",
        "q_robot.json",
        0,
    ) else {
        return;
    };
    assert!(j2j < 0.06 && named < 0.1, "CD-J2J {j2j}, named {named}");
}

/// A hand goes with the foot it is nearer along the surface (issue 18): in q_zombie's fourth gt
/// pose (as OBJ, a leap: one hand raised high, the other held before the face) the toes barely
/// point, the body's left is found askew, and along it the feet came out in the other order
/// than the hands: one side's arm with the other side's leg (named mean 0.106). Paired along
/// the surface — a hand's path to its own foot runs down its side of the torso, the other one
/// across it — the sides are whole (measured: named mean 0.035, CD-J2J 0.044).
#[test]
fn a_hand_is_on_the_side_of_the_foot_it_is_nearer_along_the_surface() {
    let Some((j2j, named, _)) = one_gt_frame(
        "a_hand_is_on_the_side_of_the_foot_it_is_nearer_along_the_surface",
        "q_zombie.json",
        4,
    ) else {
        return;
    };
    assert!(j2j < 0.06 && named < 0.06, "CD-J2J {j2j}, named {named}");
}

/// A leg's root is not below the crotch (issue 18): in q_zombie's first gt pose (as OBJ, a
/// walk) its coat hangs over both thighs and both legs' sections jump at its hem, so neither
/// leg could take the other's length and the hips sat at the hem (named mean 0.048, the legs'
/// doubt lowering a right rig's confidence to 0.40). Lifted to the level of the point midway
/// between the feet (measured: named mean 0.029, confidence 1.00).
#[test]
fn a_coat_over_the_thighs_does_not_pull_the_hips_down_to_its_hem() {
    let Some((_, named, max)) = one_gt_frame(
        "a_coat_over_the_thighs_does_not_pull_the_hips_down_to_its_hem",
        "q_zombie.json",
        1,
    ) else {
        return;
    };
    assert!(named < 0.04, "named {named}, worst {max}");
}

/// A rotated file rigs to the same joints though its farthest-point samples tie (issue 18,
/// done-when 2): q_alien's bind written as OBJ, and again rotated 35° about (1, 1, 0). Its
/// mirror vertices lie at the same GPS distance up to the eigensolver's rounding, which the
/// rotation changes, and the rotated file's sampling took the other twin (its helmet's tip
/// another vertex, the neck 0.32 units away: 0.096 of the bounding box). Ties within 1e-6
/// go to the lower index (measured: every joint within 1.3e-7 of the box; 0.096 without).
#[test]
fn a_rotated_file_rigs_to_the_same_joints_though_its_samples_tie() {
    let name = "a_rotated_file_rigs_to_the_same_joints_though_its_samples_tie";
    let Some(path) = shared("gt/q_alien.json") else {
        report(&format!("SKIPPED {name}: ../shared/data/gt is not here"));
        return;
    };
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let verts: Vec<[f64; 3]> = serde_json::from_value(gt["vertices"].clone()).unwrap();
    let tris: Vec<[u32; 3]> = serde_json::from_value(gt["triangles"].clone()).unwrap();
    // Rodrigues' rotation, 35° about (1, 1, 0).
    let (k, a) = ([0.5f64.sqrt(), 0.5f64.sqrt(), 0.0], 35f64.to_radians());
    let (c, s) = (a.cos(), a.sin());
    let r = |i: usize, j: usize| {
        let cross = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
        (if i == j { c } else { 0.0 }) + s * cross[i][j] + (1.0 - c) * k[i] * k[j]
    };
    let turn = |p: [f64; 3], back: bool| -> [f64; 3] {
        std::array::from_fn(|i| {
            (0..3)
                .map(|j| if back { r(j, i) } else { r(i, j) } * p[j])
                .sum()
        })
    };
    // Seven significant digits, as `benches/devset/rotations.py` writes them.
    let rig = |vs: &[[f64; 3]]| {
        rig_obj(
            vs.iter()
                .map(|v| format!("v {:.6e} {:.6e} {:.6e}", v[0], v[1], v[2])),
            &tris,
        )
        .skeleton
        .joints
    };
    let straight = rig(&verts);
    let turned = rig(&verts.iter().map(|&p| turn(p, false)).collect::<Vec<_>>());
    let size = (0..3)
        .map(|i| {
            let (lo, hi) = verts.iter().fold((f64::MAX, f64::MIN), |(lo, hi), v| {
                (lo.min(v[i]), hi.max(v[i]))
            });
            hi - lo
        })
        .fold(0.0, f64::max);
    assert_eq!(straight.len(), turned.len());
    let worst = straight
        .iter()
        .zip(&turned)
        .map(|(a, b)| {
            assert_eq!(a.name, b.name);
            let back = turn(b.position.map(f64::from), true);
            let d: f64 = (0..3)
                .map(|i| (back[i] - a.position[i] as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            (d / size, a.name.clone())
        })
        .fold((0.0, String::new()), |m, x| if x.0 > m.0 { x } else { m });
    report(&format!(
        "q_alien bind as OBJ, rotated 35° about (1, 1, 0): worst joint {} {:.1e} of the box",
        worst.1, worst.0
    ));
    assert!(
        worst.0 < 0.01,
        "{} moved {:.4} of the box",
        worst.1,
        worst.0
    );
}
