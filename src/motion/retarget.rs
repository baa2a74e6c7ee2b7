//! Retargeting a BVH clip onto a rig by rotations, rest poses aligned.
//!
//! 1. **Names.** Each rig joint takes the BVH joint of the same name if there is one (a rig with
//!    CMU names, like MakeHuman's), else the BVH joint whose canonical name (from the CMU and
//!    Mixamo tables, [`canonical_of`]) equals the rig joint's, else an entry of an override map.
//! 2. **Facing.** The clip's body frame (up: hips → head; left: right → left upper leg, at rest)
//!    is rotated onto the rig's, so a clip recorded facing +Z drives a rig facing anywhere.
//! 3. **Rest poses.** For every mapped joint with children, the rotation taking the rig's rest
//!    bone direction (mean direction to its children) onto the clip's rest direction (its
//!    children's offsets; CMU's rest is a T-pose, rigs are often A-posed).
//! 4. **Frames.** A mapped joint's world orientation is the clip joint's posed world orientation
//!    times that correction; an unmapped joint follows its parent. Local rotations (what a glTF
//!    node animates) are parent⁻¹ · own. The root's translation is the clip root's displacement
//!    from the first frame, scaled by the ratio of the rig's leg length to the clip's.
//!
//! The same recipe posed the MakeHuman body for the pose study (issue 4), where it reproduces the
//! ground-truth file's stored CMU frames to 3% of the bounding box.

use super::bvh::Bvh;
use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use glam::{DMat3, DQuat, DVec3};

/// The canonical joint a CMU or Mixamo BVH joint name stands for (`mixamorig:` prefixes and
/// case are ignored).
pub fn canonical_of(bvh_name: &str) -> Option<&'static str> {
    let n = bvh_name
        .rsplit(':')
        .next()
        .unwrap_or(bvh_name)
        .to_ascii_lowercase();
    Some(match n.as_str() {
        "hips" => "hips",
        // CMU: LowerBack → Spine → Spine1; Mixamo: Spine → Spine1 → Spine2.
        "lowerback" => "spine",
        "spine" => "chest",
        "neck" => "neck",
        "head" => "head",
        "leftshoulder" => "left_shoulder",
        "leftarm" => "left_upper_arm",
        "leftforearm" => "left_lower_arm",
        "lefthand" => "left_hand",
        // CMU's finger base is at the knuckles, as is Mixamo's middle finger's first joint.
        "leftfingerbase" | "lefthandmiddle1" => "left_fingers",
        "rightshoulder" => "right_shoulder",
        "rightarm" => "right_upper_arm",
        "rightforearm" => "right_lower_arm",
        "righthand" => "right_hand",
        "rightfingerbase" | "righthandmiddle1" => "right_fingers",
        "leftupleg" => "left_upper_leg",
        "leftleg" => "left_lower_leg",
        "leftfoot" => "left_foot",
        "lefttoebase" => "left_toes",
        "rightupleg" => "right_upper_leg",
        "rightleg" => "right_lower_leg",
        "rightfoot" => "right_foot",
        "righttoebase" => "right_toes",
        _ => return None,
    })
}

/// Refuses a forest: the retarget moves one root (joint 0) by the clip's root motion and hangs
/// every other joint below it, so a second root (an IK-driven foot, say) would float with the
/// hips instead of following its leg. The message names the roots.
pub fn single_root(skeleton: &Skeleton) -> std::result::Result<(), String> {
    let roots = skeleton.roots();
    if roots.len() <= 1 {
        return Ok(());
    }
    let names: Vec<String> = roots
        .iter()
        .map(|&r| format!("'{}'", skeleton.joints[r].name))
        .collect();
    Err(format!(
        "the skeleton has {} roots ({}); retargeting a BVH clip needs a single root",
        roots.len(),
        names.join(", ")
    ))
}

/// For every rig joint, its BVH joint (or `None`). The rig must have a single root
/// ([`single_root`]).
pub fn map_joints(
    skeleton: &Skeleton,
    bvh: &Bvh,
    overrides: &[(String, String)],
) -> Result<Vec<Option<usize>>> {
    single_root(skeleton).map_err(Error::argument)?;
    let mut map: Vec<Option<usize>> = skeleton
        .joints
        .iter()
        .map(|j| {
            bvh.joint(&j.name).or_else(|| {
                let c = j.canonical.as_deref()?;
                bvh.joints
                    .iter()
                    .position(|b| canonical_of(&b.name) == Some(c))
            })
        })
        .collect();
    for (ours, theirs) in overrides {
        let j = skeleton
            .joints
            .iter()
            .position(|j| &j.name == ours || j.canonical.as_deref() == Some(ours))
            .ok_or_else(|| Error::argument(format!("joint map: the rig has no joint '{ours}'")))?;
        let b = bvh.joint(theirs).ok_or_else(|| {
            Error::argument(format!("joint map: the clip has no joint '{theirs}'"))
        })?;
        map[j] = Some(b);
    }
    if map.first().copied().flatten().is_none() {
        return Err(Error::argument(format!(
            "the clip has no joint for the rig's root '{}' (give a joint map)",
            skeleton.joints.first().map_or("", |j| j.name.as_str())
        )));
    }
    Ok(map)
}

/// A retargeted clip: per frame, every rig joint's local rotation and the root's translation.
#[derive(Clone, Debug)]
pub struct Motion {
    /// Seconds of each frame from the start.
    pub times: Vec<f64>,
    /// `[frame][joint]` local rotations (relative to the parent's frame; the rest is identity).
    pub local: Vec<Vec<DQuat>>,
    /// `[frame][joint]` world positions of the joints (for previews and checks).
    pub positions: Vec<Vec<DVec3>>,
    /// `[frame]` root position (the rest position plus the scaled clip displacement).
    pub root: Vec<DVec3>,
    /// Rig joints driven by a clip joint.
    pub mapped: usize,
    /// The clip-to-rig length scale of the root translation.
    pub scale: f64,
    /// The rotation taking the clip's axes onto the rig's (its facing alignment).
    pub align: DMat3,
}

/// Rest positions of the BVH joints (all rotations identity).
fn bvh_rest(bvh: &Bvh) -> Vec<DVec3> {
    let mut p = vec![DVec3::ZERO; bvh.joints.len()];
    for (i, j) in bvh.joints.iter().enumerate() {
        p[i] = match j.parent {
            Some(q) => p[q] + j.offset,
            None => j.offset,
        };
    }
    p
}

/// An orthonormal body frame (left, up, forward) from an up and a left direction.
fn frame(up: DVec3, left: DVec3) -> Option<DMat3> {
    let up = up.try_normalize()?;
    let left = (left - up * left.dot(up)).try_normalize()?;
    Some(DMat3::from_cols(left, up, left.cross(up)))
}

/// Retargets `bvh`'s frames `frames` (indices into the clip) onto `skeleton`. `in_place` drops
/// the root's translation and its turning about the up axis (heading), so the character poses
/// on the spot facing its rest direction — the ground truth's convention for MakeHuman's poses.
pub fn retarget(
    skeleton: &Skeleton,
    bvh: &Bvh,
    map: &[Option<usize>],
    frames: &[usize],
    in_place: bool,
) -> Result<Motion> {
    let bind = skeleton.positions_f64();
    let rest = bvh_rest(bvh);
    let facing = facing_alignment(skeleton, bvh, &rest);
    let align = facing.align;
    let corr = rest_corrections(skeleton, bvh, map, &bind, align);
    let scale = leg_scale(skeleton, bvh, &rest);
    let root_b = map[0].expect("map_joints checked the root");
    let (_, p0) = bvh.pose(*frames.first().unwrap_or(&0));
    let start = p0[root_b];
    let mut out = Motion {
        times: Vec::with_capacity(frames.len()),
        local: Vec::with_capacity(frames.len()),
        positions: Vec::with_capacity(frames.len()),
        root: Vec::with_capacity(frames.len()),
        mapped: map.iter().filter(|m| m.is_some()).count(),
        scale,
        align,
    };
    let setup = Setup {
        map,
        bind: &bind,
        corr: &corr,
        align,
        scale,
        root_b,
        start,
        in_place,
    };
    let first = *frames.first().unwrap_or(&0);
    for &f in frames {
        if f >= bvh.frames.len() {
            return Err(Error::argument(format!(
                "frame {f}: the clip has {} frames",
                bvh.frames.len()
            )));
        }
        let (rot, pos) = bvh.pose(f);
        let heading = if in_place {
            undo_heading(rot[root_b], &facing)
        } else {
            DMat3::IDENTITY
        };
        let (local, at) = pose_frame(skeleton, &setup, heading, &rot, &pos);
        out.times.push((f - first) as f64 * bvh.frame_time);
        out.root.push(at[0]);
        out.local.push(local);
        out.positions.push(at);
    }
    Ok(out)
}

/// The rig joint with canonical name `c`'s bind position.
fn rig_at(skeleton: &Skeleton, c: &str) -> Option<DVec3> {
    skeleton
        .canonical(c)
        .map(|j| DVec3::from(j.position.map(f64::from)))
}

/// The rest position (from `rest`) of the clip joint standing for canonical joint `c`.
fn clip_at(bvh: &Bvh, rest: &[DVec3], c: &str) -> Option<DVec3> {
    bvh.joints
        .iter()
        .position(|b| canonical_of(&b.name) == Some(c))
        .map(|i| rest[i])
}

/// The clip's body frame turned onto the rig's.
struct Facing {
    /// The rotation taking the clip's axes onto the rig's (identity when either body frame is
    /// unknown).
    align: DMat3,
    /// The clip's up axis (+Y without a clip body frame).
    clip_up: DVec3,
    /// The clip's forward axis (+Z without a clip body frame).
    clip_fwd: DVec3,
}

/// The facing alignment from the body frames (up: hips → head; left: right → left upper leg)
/// of the rig and of the clip at rest (`rest`).
fn facing_alignment(skeleton: &Skeleton, bvh: &Bvh, rest: &[DVec3]) -> Facing {
    let canon = |c: &str| rig_at(skeleton, c);
    let bvh_at = |c: &str| clip_at(bvh, rest, c);
    let rig_frame = match (
        canon("hips"),
        canon("head"),
        canon("left_upper_leg"),
        canon("right_upper_leg"),
    ) {
        (Some(h), Some(t), Some(l), Some(r)) => frame(t - h, l - r),
        _ => None,
    };
    let clip_frame = match (
        bvh_at("hips"),
        bvh_at("head"),
        bvh_at("left_upper_leg"),
        bvh_at("right_upper_leg"),
    ) {
        (Some(h), Some(t), Some(l), Some(r)) => frame(t - h, l - r),
        _ => None,
    };
    let align = match (rig_frame, clip_frame) {
        (Some(a), Some(b)) => a * b.transpose(),
        _ => DMat3::IDENTITY,
    };
    let (clip_up, clip_fwd) = clip_frame.map_or((DVec3::Y, DVec3::Z), |b| (b.y_axis, b.z_axis));
    Facing {
        align,
        clip_up,
        clip_fwd,
    }
}

/// Per rig joint, in the rig's axes, the rotation taking its rest bone direction (mean
/// direction to its children, from `bind`) onto its clip joint's (its children's offsets,
/// turned by `align`); identity for unmapped joints and where either direction is zero.
fn rest_corrections(
    skeleton: &Skeleton,
    bvh: &Bvh,
    map: &[Option<usize>],
    bind: &[DVec3],
    align: DMat3,
) -> Vec<DMat3> {
    let n = skeleton.joints.len();
    let kids: Vec<Vec<usize>> = (0..n)
        .map(|j| {
            (0..n)
                .filter(|&k| skeleton.joints[k].parent == Some(j))
                .collect()
        })
        .collect();
    (0..n)
        .map(|j| {
            let Some(b) = map[j] else {
                return DMat3::IDENTITY;
            };
            let dm: DVec3 = kids[j]
                .iter()
                .map(|&k| (bind[k] - bind[j]).normalize_or_zero())
                .sum();
            let db: DVec3 = bvh
                .joints
                .iter()
                .filter(|c| c.parent == Some(b) && c.offset.length() > 1e-9)
                .map(|c| align * c.offset.normalize())
                .sum();
            match (dm.try_normalize(), db.try_normalize()) {
                (Some(a), Some(c)) => DMat3::from_quat(DQuat::from_rotation_arc(a, c)),
                _ => DMat3::IDENTITY,
            }
        })
        .collect()
}

/// The clip-to-rig length scale: the rig's leg length (hip → knee → ankle) over the clip's at
/// rest (`rest`); 1 when either is unknown.
fn leg_scale(skeleton: &Skeleton, bvh: &Bvh, rest: &[DVec3]) -> f64 {
    let canon = |c: &str| rig_at(skeleton, c);
    let bvh_at = |c: &str| clip_at(bvh, rest, c);
    // Leg length: hip → knee → ankle, on both.
    let leg = |p: &dyn Fn(&str) -> Option<DVec3>| -> Option<f64> {
        Some(
            (p("left_lower_leg")? - p("left_upper_leg")?).length()
                + (p("left_foot")? - p("left_lower_leg")?).length(),
        )
    };
    match (leg(&canon), leg(&bvh_at)) {
        (Some(a), Some(b)) if b > 0.0 => a / b,
        _ => 1.0,
    }
}

/// The rotation undoing the clip root's heading (`root_rot`'s turn of the clip's forward axis
/// about its up axis); identity when the forward axis points straight up or down.
fn undo_heading(root_rot: DMat3, facing: &Facing) -> DMat3 {
    let (clip_up, clip_fwd) = (facing.clip_up, facing.clip_fwd);
    let fwd = root_rot * clip_fwd;
    let flat = fwd - clip_up * fwd.dot(clip_up);
    match flat.try_normalize() {
        Some(d) => {
            let yaw = clip_fwd.cross(d).dot(clip_up).atan2(clip_fwd.dot(d));
            DMat3::from_axis_angle(clip_up, -yaw)
        }
        None => DMat3::IDENTITY,
    }
}

/// What every frame's pose is computed from.
struct Setup<'a> {
    /// Rig joint → clip joint.
    map: &'a [Option<usize>],
    /// The rig's bind positions.
    bind: &'a [DVec3],
    /// Per rig joint, the rest correction ([`rest_corrections`]).
    corr: &'a [DMat3],
    /// The facing alignment.
    align: DMat3,
    /// The clip-to-rig length scale of the root translation.
    scale: f64,
    /// The clip joint driving the rig's root.
    root_b: usize,
    /// That clip joint's position in the first frame.
    start: DVec3,
    /// Drop the root's translation.
    in_place: bool,
}

/// One frame: every rig joint's local rotation and world position, from the clip's world
/// rotations `rot` and positions `pos` at that frame (`heading` undoing the root's turn, or
/// identity).
fn pose_frame(
    skeleton: &Skeleton,
    s: &Setup,
    heading: DMat3,
    rot: &[DMat3],
    pos: &[DVec3],
) -> (Vec<DQuat>, Vec<DVec3>) {
    let n = skeleton.joints.len();
    let (align, bind, root_b) = (s.align, s.bind, s.root_b);
    let mut world = vec![DMat3::IDENTITY; n];
    let mut local = vec![DQuat::IDENTITY; n];
    let mut at = vec![DVec3::ZERO; n];
    for j in 0..n {
        let parent = skeleton.joints[j].parent;
        let pw = parent.map_or(DMat3::IDENTITY, |p| world[p]);
        world[j] = match s.map[j] {
            Some(b) => align * heading * rot[b] * align.transpose() * s.corr[j],
            None => pw,
        };
        local[j] = DQuat::from_mat3(&(pw.transpose() * world[j])).normalize();
        at[j] = match parent {
            None if s.in_place => bind[j],
            None => bind[j] + align * (pos[root_b] - s.start) * s.scale,
            Some(p) => at[p] + pw * (bind[j] - bind[p]),
        };
    }
    (local, at)
}
