//! The pose study of issue 4: the MakeHuman body posed from the CMU clip with the artist weights
//! (linear blend skinning), rigged independently in every pose.
//!
//! Retargeting follows the gt file's own recipe (its `notes`): each artist bone takes the BVH
//! bone's posed world orientation, corrected by the rest-direction offset (BVH T-pose against
//! the base mesh's A-pose); root translation and heading (yaw) are dropped. The bake is checked
//! against the 8 frames the gt file stores (vertex RMS 3.1% of the bounding box: close, not
//! identical, since the recipe's details are not documented) before it is used for 24 others.

use crate::support::{report, shared};
use autorig::motion::bvh::Bvh;
use autorig::skeleton::eval::{evaluate, Rig};
use autorig::skeleton::{Joint, Skeleton};
use glam::{DMat3, DQuat, DVec3};

pub(crate) struct Character {
    bind: Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    pub(crate) joints: Vec<Joint>,
    /// Per vertex: (joint, weight).
    weights: Vec<Vec<(usize, f64)>>,
    pub(crate) bbox: f64,
    gt_frames: Vec<(usize, Vec<[f32; 3]>)>,
}

pub(crate) fn load() -> Option<(Character, Bvh)> {
    let gt_path = shared("gt/makehuman_cmu.json")?;
    let bvh = Bvh::load(&shared("cmu-mocap/01_01.bvh")?).unwrap();
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(gt_path).unwrap()).unwrap();
    let bind: Vec<[f64; 3]> = serde_json::from_value(gt["vertices"].clone()).unwrap();
    let tris: Vec<[u32; 3]> = serde_json::from_value(gt["triangles"].clone()).unwrap();
    let joints: Vec<Joint> = serde_json::from_value(gt["joints"].clone()).unwrap();
    let mut weights = vec![Vec::new(); bind.len()];
    for (v, list) in gt["weights"].as_object().unwrap() {
        let v: usize = v.parse().unwrap();
        for pair in list.as_array().unwrap() {
            weights[v].push((
                pair[0].as_u64().unwrap() as usize,
                pair[1].as_f64().unwrap(),
            ));
        }
    }
    // The stored frames, with their BVH frame numbers from the notes.
    let notes = gt["notes"].to_string();
    let list = &notes[notes.find("frames [").unwrap() + 8..];
    let numbers: Vec<usize> = list[..list.find(']').unwrap()]
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let gt_frames = numbers
        .into_iter()
        .zip(gt["poses"].as_array().unwrap())
        .map(|(f, p)| (f, serde_json::from_value(p["vertices"].clone()).unwrap()))
        .collect();
    Some((
        Character {
            bind: bind.into_iter().map(DVec3::from).collect(),
            tris,
            joints,
            weights,
            bbox: gt["bbox_max_dim"].as_f64().unwrap(),
            gt_frames,
        },
        bvh,
    ))
}

/// The rest-direction corrections: for each artist joint, the rotation taking its bind bone
/// direction (mean direction to its children) onto the BVH joint's rest direction.
pub(crate) fn corrections(c: &Character, bvh: &Bvh, map: &[Option<usize>]) -> Vec<DMat3> {
    let n = c.joints.len();
    (0..n)
        .map(|j| {
            let kids: Vec<usize> = (0..n).filter(|&k| c.joints[k].parent == Some(j)).collect();
            let (Some(bj), false) = (map[j], kids.is_empty()) else {
                return DMat3::IDENTITY;
            };
            let p = DVec3::from(c.joints[j].position.map(f64::from));
            let mut dm = DVec3::ZERO;
            let mut db = DVec3::ZERO;
            for &k in &kids {
                dm += (DVec3::from(c.joints[k].position.map(f64::from)) - p).normalize_or_zero();
            }
            for (bk, b) in bvh.joints.iter().enumerate() {
                if b.parent == Some(bj) && b.offset.length() > 1e-9 {
                    db += b.offset.normalize();
                }
                let _ = bk;
            }
            if dm.length() < 1e-9 || db.length() < 1e-9 {
                return DMat3::IDENTITY;
            }
            DMat3::from_quat(DQuat::from_rotation_arc(dm.normalize(), db.normalize()))
        })
        .collect()
}

/// Bakes BVH frame `f`: posed vertices and posed joint positions.
pub(crate) fn bake(
    c: &Character,
    bvh: &Bvh,
    map: &[Option<usize>],
    corr: &[DMat3],
    f: usize,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let (rot, _) = bvh.pose(f);
    let root = map[0].expect("the root maps");
    let fwd = rot[root] * DVec3::Z;
    let heading = DMat3::from_rotation_y(-fwd.x.atan2(fwd.z));
    let n = c.joints.len();
    let mut world = vec![DMat3::IDENTITY; n];
    let mut pos = vec![DVec3::ZERO; n];
    let bindp: Vec<DVec3> = c
        .joints
        .iter()
        .map(|j| DVec3::from(j.position.map(f64::from)))
        .collect();
    for j in 0..n {
        let r = match map[j] {
            Some(b) => heading * rot[b] * corr[j],
            None => c.joints[j].parent.map_or(DMat3::IDENTITY, |p| world[p]),
        };
        world[j] = r;
        pos[j] = match c.joints[j].parent {
            None => bindp[j],
            Some(p) => pos[p] + world[p] * (bindp[j] - bindp[p]),
        };
    }
    let verts = c
        .bind
        .iter()
        .zip(&c.weights)
        .map(|(&v, ws)| {
            let mut o = DVec3::ZERO;
            let mut total = 0.0;
            for &(j, w) in ws {
                o += w * (pos[j] + world[j] * (v - bindp[j]));
                total += w;
            }
            let o = if total > 0.0 { o / total } else { v };
            o.as_vec3().to_array()
        })
        .collect();
    (verts, pos.iter().map(|p| p.as_vec3().to_array()).collect())
}

#[test]
fn baked_cmu_poses_match_the_stored_frames_and_rig_to_the_same_skeleton() {
    let Some((c, bvh)) = load() else {
        report("SKIPPED baked_cmu_poses_match_the_stored_frames_and_rig_to_the_same_skeleton: ../shared/data is not here");
        return;
    };
    let map: Vec<Option<usize>> = c.joints.iter().map(|j| bvh.joint(&j.name)).collect();
    let corr = corrections(&c, &bvh, &map);
    // 1. The bake reproduces the gt file's 8 frames.
    let mut worst = 0f64;
    for (f, stored) in &c.gt_frames {
        let (v, _) = bake(&c, &bvh, &map, &corr, *f);
        let rms = (v
            .iter()
            .zip(stored)
            .map(|(a, b)| {
                (0..3)
                    .map(|k| (a[k] - b[k]) as f64)
                    .map(|d| d * d)
                    .sum::<f64>()
            })
            .sum::<f64>()
            / v.len() as f64)
            .sqrt()
            / c.bbox;
        worst = worst.max(rms);
    }
    report(&format!(
        "pose bake: {} of {} artist joints found in the BVH; vertex RMS against the gt file's {} frames ≤ {worst:.2e} of the bbox",
        map.iter().filter(|m| m.is_some()).count(),
        map.len(),
        c.gt_frames.len()
    ));
    // Measured 3.06e-2 in every stored frame: the recipe is the gt file's, but its details (how
    // joints with several children and the heading are corrected) are not documented, so the
    // bake is a close retarget, not a bit-exact replay.
    assert!(
        worst <= 0.04,
        "bake differs from the stored frames: {worst}"
    );
    // 2. 24 poses across the clip, each rigged on its own.
    let frames: Vec<usize> = (0..24)
        .map(|i| 100 + i * (bvh.frames.len() - 200) / 23)
        .collect();
    let mut per_joint: std::collections::BTreeMap<String, f64> = Default::default();
    let (mut means, mut topo0) = (Vec::new(), None);
    for &f in &frames {
        let (verts, posed) = bake(&c, &bvh, &map, &corr, f);
        let mut obj = String::new();
        for v in &verts {
            obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
        }
        for t in &c.tris {
            obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        let name = std::path::Path::new("baked.obj");
        let mesh =
            autorig::Mesh::from_bytes(obj.as_bytes(), autorig::mesh::Format::Obj, name).unwrap();
        let rig = autorig::rig(&mesh, &crate::support::skeleton_only(), None, &()).unwrap();
        let topo: Vec<(Option<String>, Option<usize>)> = rig
            .skeleton
            .joints
            .iter()
            .map(|j| (j.canonical.clone(), j.parent))
            .collect();
        match &topo0 {
            None => topo0 = Some(topo),
            Some(t) => assert_eq!(t, &topo, "frame {f}: same topology"),
        }
        let mut js = c.joints.clone();
        for (j, p) in js.iter_mut().zip(&posed) {
            j.position = *p;
        }
        let s = evaluate(
            &rig.skeleton,
            &Rig {
                skeleton: Skeleton { joints: js },
                mesh: Some((verts, c.tris.clone())),
                bbox_max_dim: Some(c.bbox),
                weights: None,
                poses: Vec::new(),
            },
        );
        assert_eq!(s.inside_fraction, Some(1.0), "frame {f}: joints inside");
        for e in &s.named {
            let w = per_joint.entry(e.name.clone()).or_default();
            *w = w.max(e.error);
        }
        means.push(s.named_mean);
    }
    let mean = means.iter().sum::<f64>() / means.len() as f64;
    let worst_mean = means.iter().cloned().fold(0.0, f64::max);
    let (wj, wv) = per_joint.iter().max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
    let over: Vec<String> = per_joint
        .iter()
        .filter(|(_, &e)| e > 0.06)
        .map(|(n, e)| format!("{n} {e:.3}"))
        .collect();
    report(&format!(
        "pose study (MakeHuman body, {} CMU frames): mean named error {mean:.4} (worst frame {worst_mean:.4}), worst joint {wj} {wv:.4}; joints above 0.06 somewhere: [{}]",
        frames.len(),
        over.join(", ")
    ));
    // Issue 4's targets: mean ≤ 0.03, every named joint ≤ 0.06 in every pose (measured: mean
    // 0.0225, worst joint the spine at 0.056).
    assert!(mean <= 0.03 && *wv <= 0.06, "mean {mean}, worst {wj} {wv}");
}

const TINY: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 0 0
";

#[test]
fn bvh_forward_kinematics_on_a_two_joint_chain() {
    let b = Bvh::parse(TINY, std::path::Path::new("tiny.bvh")).unwrap();
    assert_eq!(b.joints.len(), 2);
    assert_eq!((b.frames.len(), b.frame_time), (2, 0.5));
    let (_, rest) = b.pose(0);
    assert!((rest[1] - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
    // Frame 1: root moved to (1, 2, 3) and turned 90° about z, so the arm points along +y.
    let (rot, pos) = b.pose(1);
    assert!((pos[0] - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
    assert!(
        (pos[1] - DVec3::new(1.0, 3.0, 3.0)).length() < 1e-12,
        "{:?}",
        pos[1]
    );
    assert!((rot[1] * DVec3::X - DVec3::Y).length() < 1e-12);
}

#[test]
fn malformed_bvh_files_are_refused_with_the_line() {
    let cases = [
        (
            TINY.replace("Frames: 2", "Frames: 3"),
            "'Frames: 3' but 2 frames follow",
        ),
        (
            TINY.replace("0 0 0 0 0 0 0 0 0\n", "0 0 0\n"),
            "frame has 3 values",
        ),
        (
            TINY.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"),
            "CHANNELS says 4",
        ),
        (
            TINY.replace("Xrotation\n  JOINT", "Wrotation\n  JOINT"),
            "unknown channel",
        ),
        (
            TINY[..TINY.find("MOTION").unwrap()].to_string(),
            "ends before MOTION",
        ),
        (
            TINY.replace("OFFSET 1 0 0\n    CHANNELS", "OFFSET 1 nan 0\n    CHANNELS"),
            "OFFSET",
        ),
        ("garbage".to_string(), "unexpected"),
    ];
    for (text, want) in cases {
        let e = Bvh::parse(&text, std::path::Path::new("bad.bvh"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.bvh") && e.contains(want),
            "{e} (wanted '{want}')"
        );
    }
}
