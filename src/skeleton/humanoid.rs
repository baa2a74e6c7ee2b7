//! Fully automatic humanoid skeleton from the GPS embedding (`--method gps`).
//!
//! 1. **Extremities.** Farthest-point sampling in GPS space (commute-time distance) gives eight
//!    tip candidates: on a humanoid, the head, the hands and the feet, and whatever else sticks
//!    out (ears, hair, a tail, a weapon). [`super::assign`] scores every choice of five and
//!    their roles against a humanoid prior — symmetric arms and legs, feet farthest from the
//!    head, hands and feet meeting at different junctions (a spine), no long branch left out,
//!    and the head above the feet when the file declares an up axis — and keeps the best. These
//!    tests use distances along the surface, so they hold in any pose.
//! 2. **Orientation.** Up points from the feet to the head; forward is where the toes point
//!    (each toe tip against the centroid of its foot), or, for feet without toes, across the
//!    body's left-right line (hand to hand, foot to foot), its sign voted by the weak toe
//!    direction and the file's declared front; left = up × forward, the VRM/glTF
//!    convention (a character facing +Z with +Y up has its left hand at +X). Once the joints
//!    stand (step 5), the facing is voted again ([`FacingCues`]): the toes across the shins, the
//!    knees and elbows where both bend the same way (knees forward, elbows back) and the
//!    declared front; where they say the other way, steps 3–5 run again in the turned frame.
//! 3. **Stage 1 segmentation**: area-weighted k-means in the first d GPS coordinates with six
//!    centres seeded at the five extremities and the geodesic centre (the vertex whose farthest
//!    extremity is nearest): head, torso, two arms, two legs. Each segment is then made
//!    connected (stray islands join the neighbouring segment).
//! 4. **Stage 2**: each limb into three by k-means in GPS space, seeded at 1/6, 1/2 and 5/6 of
//!    its geodesic length from the torso. An arm whose parts do not meet in order takes its
//!    wrist from the narrowest section past the hand (`wrist_constriction`); a hand whose
//!    level sets show fingers gets a finger base (`finger_base`).
//! 5. **Joints** at the centres of the cut loops between adjacent segments (shoulder, elbow,
//!    wrist, hip, knee, ankle, neck), which lie on the limb's axis; hips, spine, chest, head,
//!    shoulders (clavicles) and toes by proportions in the torso's own frame (the consensus of
//!    three artist conventions, see the constants below); any joint outside the volume is
//!    pushed to the middle of the body along the inward normal.
//! 6. **Confidence** from what a humanoid must satisfy (left/right limbs of similar length, legs
//!    at least as long as arms, a toe direction), so non-humanoid input is reported rather than
//!    rigged into nonsense.

use super::graph::Graph;
use super::{Joint, Skeleton};
use crate::error::Result;
use crate::gpu::GpuContext;
use crate::segment::kmeans;
use glam::DVec3;
use rayon::prelude::*;

/// Parameters of [`skeleton`].
#[derive(Clone, Debug)]
pub struct HumanoidParams {
    /// GPS dimensions used for the segmentation (the dimension study chose 4–8).
    pub d: usize,
    /// Lloyd iterations at most per k-means.
    pub max_iter: usize,
    /// A limb ends where its cross-section grows past this multiple of its median.
    pub root_jump: f64,
    /// Where one limb of a pair (arms, legs) measures, from its wrist or ankle to its root,
    /// less than this fraction of the other, it takes the other's length (see `split_limbs`).
    pub limb_symmetry: f64,
    /// Elbow: this fraction of the way from the wrist's level to the arm's root (in geodesic
    /// distance from the hand).
    pub elbow_at: f64,
    /// Knee: this fraction of the way from the ankle's level to the leg's root. All three
    /// reference skeletons put the knee below the midpoint (0.42 fits them).
    pub knee_at: f64,
    /// Chest: this far along the hips-to-neck line (artists: 0.40, 0.43, 0.86 on the three
    /// first reference rigs). Each dev rig's own best fraction ranges 0.27–0.80, and their
    /// leave-one-out medians are 0.362–0.367; that value lowers the dev-set named mean by
    /// 0.0003 but raises the pose runs' CesiumMan, mannequiny and q_zombie (BENCHMARKS.md,
    /// 2026-12-22, stop 33), so it is not the default.
    pub chest_at: f64,
    /// Head: this far from the neck to the crown (the centre of the head segment's part
    /// farthest from the neck; artists: 0.14, 0.22, 0.40). The dev rigs' own fractions range
    /// −0.34–0.42 (the skull's base or mid-skull, by convention), their leave-one-out medians
    /// 0.111–0.118; that value lowers the dev-set named mean by 0.0006 but takes MakeHuman's
    /// CD-J2J past its 0.022, so it is not the default.
    pub head_at: f64,
    /// Finger base (a hand with fingers): this fraction of the way from the wrist's level to
    /// the hand's tip. The dev rigs' artists put their middle (or index) finger's first joint
    /// at 0.34–0.66 of the way from the wrist to the farthest finger joint, median 0.52
    /// (BENCHMARKS.md, 2026-12-22, stop 34).
    pub fingers_at: f64,
    /// Toes: this fraction of the way from the ankle to the foot's tip. The dev rigs' artists
    /// put theirs at 0.25–1.00 of our ankle → tip line (CesiumMan 0.26, the others 0.46–1.00),
    /// leave-one-out medians 0.686–0.690; at 0.69 the dev-set named mean is the same (0.0327)
    /// and CesiumMan's CD-J2J goes 0.0227 → 0.0230 (BENCHMARKS.md, 2026-12-22, stop 34), so it
    /// is not the default.
    pub toes_at: f64,
}

impl Default for HumanoidParams {
    fn default() -> Self {
        HumanoidParams {
            d: 8,
            max_iter: 100,
            root_jump: 1.8,
            limb_symmetry: 0.9,
            elbow_at: 0.5,
            knee_at: 0.42,
            chest_at: 0.45,
            head_at: 0.25,
            fingers_at: 0.5,
            toes_at: 0.65,
        }
    }
}

// Torso and leg proportions: the consensus of three artist conventions measured on the
// reference rigs (CesiumMan's skeleton, and the MakeHuman body's CMU and Mixamo skeletons; the
// table is in ARCHITECTURE.md). Lengths are fractions of the pelvis-to-neck length.
/// The hip joints sit this many times farther apart than the centres of the thighs' cross-
/// sections where they leave the torso (artists: 1.5-1.7x).
const HIP_SPREAD: f64 = 1.5;
/// The pelvis (hips) joint sits this far above the midpoint of the hip joints (0.05-0.14).
const PELVIS_RISE: f64 = 0.1;
/// Spine: the centre of the torso's cross-section this far from the hips towards the neck.
const SPINE_AT: f64 = 0.2;
/// Clavicle (shoulder) joints: this far from the neck towards the arm's root, ...
const CLAVICLE_ALONG: f64 = 0.25;
/// ... then this far down the torso axis ...
const CLAVICLE_DROP: f64 = 0.08;
/// ... and this far to the front.
const CLAVICLE_FRONT: f64 = 0.06;

/// Stage-1 segment ids.
pub const SEGMENTS: [&str; 6] = [
    "head",
    "torso",
    "left_arm",
    "right_arm",
    "left_leg",
    "right_leg",
];
const HEAD: u32 = 0;
const TORSO: u32 = 1;

/// What [`skeleton`] found besides the skeleton.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HumanoidReport {
    /// 0 (not a humanoid, or a wrong rig) ..= 1. Below [`MIN_CONFIDENCE`] the input is refused
    /// unless the shortfall is `rig_doubt`'s: a humanoid whose rig may be wrong is written, with
    /// the reason.
    pub confidence: f64,
    /// The part of the confidence lost to evidence that the rig is wrong rather than that the
    /// mesh is not a humanoid (left and right bones of very different lengths, see
    /// [`BONE_ASYMMETRY`]); refusal looks at [`Self::structural_confidence`].
    pub rig_doubt: f64,
    /// The largest relative length difference between a left bone and its right twin (upper
    /// arm, forearm, thigh, shin).
    pub bone_asymmetry: f64,
    /// Why the confidence is what it is (each failed check, with its figure).
    pub reasons: Vec<String>,
    /// Vertex ids (of the main body) of head, left hand, right hand, left foot, right foot
    /// (with a proxy, of the full mesh's main body; `usize::MAX` for one outside it).
    pub extremities: [usize; 5],
    /// Their positions.
    pub extremity_positions: [[f32; 3]; 5],
    /// Up, forward and left unit vectors found.
    pub frame: [[f64; 3]; 3],
    /// cos of the angle between the found up and the file's declared up axis, if any.
    pub up_alignment: Option<f64>,
    /// Where the feet show no toes: the vote of the weak toe direction and the file's declared
    /// front that chose the first frame's facing, -1.5..=1.5 (in the final frame's sense). The
    /// final choice, and how sure it is, is [`Self::facing`].
    pub facing_vote: Option<f64>,
    /// The cues that decided which way the body faces, each along the forward found.
    pub facing: FacingCues,
    /// Geodesic head-to-hand distances (left, right) and head-to-foot (left, right).
    pub limb_lengths: [f64; 4],
    /// Surface area of each stage-1 segment (same order as [`SEGMENTS`]).
    pub segment_area: [f64; 6],
    /// Joints that were outside the mesh and were moved in.
    pub moved_inside: Vec<String>,
    /// The humanoid prior's penalty of the chosen head, hands and feet (0 for an ideal
    /// humanoid; [`super::assign`]) and the number of tip candidates it chose among.
    pub prior_penalty: f64,
    /// Tip candidates the roles were chosen among.
    pub tip_candidates: usize,
}

impl HumanoidReport {
    /// The confidence that the mesh is a humanoid, before the doubt about its rig: what a
    /// refusal looks at.
    pub fn structural_confidence(&self) -> f64 {
        self.confidence + self.rig_doubt
    }

    /// Lowers the structural confidence by `by` (at least to 0), the doubt about the rig kept
    /// within what is left.
    pub fn lower_structural(&mut self, by: f64) {
        let structural = (self.structural_confidence() - by).max(0.0);
        self.rig_doubt = self.rig_doubt.min(structural);
        self.confidence = structural - self.rig_doubt;
    }
}

/// The result of [`skeleton`]: skeleton, per-vertex stage-1 labels and stage-2 labels (0..3 along
/// each limb from the torso; 0 elsewhere), and the report.
pub struct Humanoid {
    /// The named joint tree.
    pub skeleton: Skeleton,
    /// #V stage-1 segment ids ([`SEGMENTS`]).
    pub segment: Vec<u32>,
    /// #V stage-2 part ids along the limbs.
    pub part: Vec<u32>,
    /// Checks and figures.
    pub report: HumanoidReport,
}

fn v3(p: [f32; 3]) -> DVec3 {
    DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// The first index whose value is within [`TIE`] (relative) of the largest finite one: a
/// farthest-point sample that does not depend on rounding. A mirror-symmetric body has mirror
/// vertices at the same GPS distance up to the eigensolver's rounding, which a rotation of the
/// file changes (q_alien's feet, 506 and 1007, 1e-9 apart); the lower index is taken either way.
fn argmax(x: &[f64]) -> usize {
    let top = x
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = TIE * top.abs();
    x.iter()
        .position(|&v| v.is_finite() && v >= top - tol)
        .unwrap_or(0)
}

/// Relative tolerance within which farthest-point distances tie ([`argmax`]).
const TIE: f64 = 1e-6;

/// Vertex areas (a third of each adjacent triangle).
fn vertex_areas(p: &[[f32; 3]], t: &[[u32; 3]]) -> Vec<f64> {
    let mut a = vec![0f64; p.len()];
    for f in t {
        let [x, y, z] = f.map(|i| v3(p[i as usize]));
        let area = 0.5 * (y - x).cross(z - x).length();
        for &i in f {
            a[i as usize] += area / 3.0;
        }
    }
    a
}

/// Makes every label's vertices connected: keeps, per label, the component that holds its seed
/// (`seeds[label]`), and hands the rest to neighbouring labels (breadth-first from the kept
/// parts). Only vertices where `allowed` is true take part (all when `None`).
fn make_connected(g: &Graph, labels: &mut [u32], seeds: &[usize], allowed: Option<&[bool]>) {
    let n = labels.len();
    let ok = |v: usize| allowed.is_none_or(|a| a[v]);
    let mut keep = vec![false; n];
    for (l, &s) in seeds.iter().enumerate() {
        if labels[s] != l as u32 || keep[s] {
            continue;
        }
        let mut stack = vec![s];
        keep[s] = true;
        while let Some(v) = stack.pop() {
            for (u, _) in g.edges(v) {
                if ok(u) && !keep[u] && labels[u] == l as u32 {
                    keep[u] = true;
                    stack.push(u);
                }
            }
        }
    }
    let mut queue: std::collections::VecDeque<usize> = (0..n).filter(|&v| keep[v]).collect();
    while let Some(v) = queue.pop_front() {
        for (u, _) in g.edges(v) {
            if ok(u) && !keep[u] {
                keep[u] = true;
                labels[u] = labels[v];
                queue.push_back(u);
            }
        }
    }
}

/// Area-weighted k-means on a subset of the GPS points with given initial centres (vertex ids);
/// returns labels for the subset, in the order of `subset`. Runs the batched Lloyd kernels on
/// `gpu`, or their CPU twins (the same f32 arithmetic, so both paths rig alike).
fn seeded_kmeans(
    gpu: Option<&GpuContext>,
    b: &Body<'_>,
    subset: &[usize],
    seeds: &[usize],
    max_iter: usize,
) -> Result<Vec<u32>> {
    let (gps, d) = (b.gps, b.d);
    let idx: Vec<u32> = subset.iter().map(|&v| v as u32).collect();
    let centres: Vec<f32> = seeds
        .iter()
        .flat_map(|&v| gps[v * d..v * d + d].iter().copied())
        .collect();
    let run = |g: Option<&GpuContext>| {
        kmeans::lloyd_subset(g, gps, d, &b.area32, &idx, seeds.len(), &centres, max_iter)
    };
    Ok(crate::gpu::with_fallback(gpu, "k-means", |g| run(Some(g)), || run(None))?.labels)
}

/// Length-weighted centre of the edges between label `a` and label `b` (the cut loop), if any.
fn cut_centre(g: &Graph, pos: &[[f32; 3]], labels: &[u32], a: u32, b: u32) -> Option<DVec3> {
    let (mut sum, mut w) = (DVec3::ZERO, 0.0);
    for v in 0..g.n() {
        if labels[v] != a {
            continue;
        }
        for (u, l) in g.edges(v) {
            if labels[u] == b {
                sum += l * 0.5 * (v3(pos[v]) + v3(pos[u]));
                w += l;
            }
        }
    }
    (w > 0.0).then(|| sum / w)
}

/// The main body as every stage reads it: its geometry, edge graph, vertex areas and GPS
/// coordinates (#V × d, row-major).
struct Body<'a> {
    positions: &'a [[f32; 3]],
    triangles: &'a [[u32; 3]],
    gps: &'a [f32],
    d: usize,
    g: Graph,
    area: Vec<f64>,
    /// The areas in f32, k-means' weights (one table for every run, so the device keeps one).
    area32: Vec<f32>,
}

impl<'a> Body<'a> {
    /// Builds the edge graph and the vertex areas of the mesh.
    fn new(positions: &'a [[f32; 3]], triangles: &'a [[u32; 3]], gps: &'a [f32], d: usize) -> Self {
        let g = Graph::new(positions, triangles);
        let area = vertex_areas(positions, triangles);
        let area32 = area.iter().map(|&a| a as f32).collect();
        Body {
            positions,
            triangles,
            gps,
            d,
            g,
            area,
            area32,
        }
    }

    /// Vertex count.
    fn n(&self) -> usize {
        self.positions.len()
    }
}

/// The running verdict of the humanoid checks: the confidence (from 1, each failed check takes
/// its share off) and the reasons, in the order the stages found them.
#[derive(Clone)]
struct Verdict {
    confidence: f64,
    reasons: Vec<String>,
}

/// The output of step 1 (module docs): the five extremities and which is which.
struct Extremities {
    /// Vertex ids of the five points, in sampling order.
    ext: Vec<usize>,
    /// The surface (edge-graph) distance field from each of them.
    fields: Vec<Vec<f64>>,
    /// Index (into `ext`) of the head.
    head: usize,
    /// Indices of the feet (the two farthest from the head), not yet left/right.
    feet: [usize; 2],
    /// Indices of the hands, not yet left/right.
    hands: [usize; 2],
    /// The prior's penalty of this choice ([`super::assign`]).
    penalty: f64,
    /// The candidates it was chosen among.
    candidates: usize,
}

impl Extremities {
    /// Surface distance from extremity `i` to extremity `j`.
    fn pair(&self, i: usize, j: usize) -> f64 {
        self.fields[i][self.ext[j]]
    }
}

/// The output of step 2: the body's frame and the extremities told left from right.
#[derive(Clone, Copy)]
struct Frame {
    /// Midpoint of the feet.
    mid_feet: DVec3,
    /// Unit vector from the feet to the head.
    up: DVec3,
    /// Feet-to-head distance.
    height: f64,
    /// Unit forward vector (where the toes point).
    fwd: DVec3,
    /// The summed toe directions ([`toe_direction`], not normalised).
    toes: DVec3,
    /// Where the toes did not decide forward: the vote that chose its sign
    /// ([`facing_without_toes`]), from -1.5 to 1.5; near 0 the facing is a guess.
    facing_vote: Option<f64>,
    /// up × forward.
    left: DVec3,
    /// Indices into [`Extremities::ext`] of head, left hand, right hand, left foot, right foot.
    order: [usize; 5],
    /// Their vertex ids.
    extremities: [usize; 5],
}

impl Frame {
    /// The same frame facing the other way: forward and left reversed, and the hands and feet
    /// named from the other side.
    fn turned(&self) -> Frame {
        let [head, lh, rh, lf, rf] = self.order;
        let order = [head, rh, lh, rf, lf];
        let [eh, elh, erh, elf, erf] = self.extremities;
        Frame {
            fwd: -self.fwd,
            left: -self.left,
            order,
            extremities: [eh, erh, elh, erf, elf],
            facing_vote: self.facing_vote.map(|v| -v),
            ..*self
        }
    }
}

/// The geodesic limb lengths and the file's up axis as the humanoid checks measured them.
struct Checks {
    /// Head to left and right hand.
    arm: [f64; 2],
    /// Head to left and right foot.
    leg: [f64; 2],
    /// cos of the angle between the found up and the declared one, if any.
    up_alignment: Option<f64>,
}

/// The output of step 3, the stage-1 segmentation.
struct Stage1 {
    /// #V segment ids ([`SEGMENTS`]).
    segment: Vec<u32>,
    /// Surface area of each segment.
    segment_area: [f64; 6],
    /// The geodesic centre (the vertex whose farthest extremity is nearest).
    centre: usize,
    /// The crotch: the vertex midway between the feet along the surface (the pelvis's seed).
    crotch: usize,
}

/// A limb's root (shoulder/hip), middle (elbow/knee) and end (wrist/ankle) joints, where found.
type LimbJoints = [Option<DVec3>; 3];

/// The output of step 4, the stage-2 split of the limbs.
struct Stage2 {
    /// #V part ids along the limbs (0..3 from the torso; 0 elsewhere).
    part: Vec<u32>,
    /// Joints of left arm, right arm, left leg, right leg.
    limb_joints: Vec<LimbJoints>,
    /// The left and right hands' finger bases, where the hands have fingers (`finger_base`).
    fingers: [Option<DVec3>; 2],
}

/// One stage-1 limb's vertices.
struct Limb {
    /// Its vertex ids, ascending.
    verts: Vec<usize>,
    /// #V membership mask.
    in_limb: Vec<bool>,
    /// Its vertices with a torso neighbour (the cut to the torso).
    roots: Vec<usize>,
}

/// The torso's frame and the joints placed in it by proportions.
struct Torso {
    /// Centre of the head's cut to the torso.
    neck: DVec3,
    /// The pelvis joint.
    hips: DVec3,
    /// The spine joint.
    spine: DVec3,
    /// Unit pelvis-to-neck axis.
    axis: DVec3,
    /// Facing direction, orthogonal to the axis.
    front: DVec3,
    /// Pelvis-to-neck length.
    torso_len: f64,
    /// The head segment's vertex farthest from the neck.
    crown: DVec3,
    /// Left arm's root (upper arm joint).
    l_sh: DVec3,
    /// Right arm's root.
    r_sh: DVec3,
    /// Left hip joint.
    l_hip: DVec3,
    /// Right hip joint.
    r_hip: DVec3,
}

/// A joint to create: name, parent's name, position.
type NamedJoint = (&'static str, Option<&'static str>, DVec3);

/// Below this confidence a rig is refused (unless forced), and a character of parts is tried
/// again on its envelope.
pub const MIN_CONFIDENCE: f64 = 0.5;

/// The axes a file declares ([`crate::mesh::UpAxis::axes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeclaredAxes {
    /// Up.
    pub up: [f64; 3],
    /// Where the asset faces.
    pub front: [f64; 3],
}

/// Rigs the main body (`positions`, `triangles`, its eigenpairs' GPS coordinates `gps`, #V × d
/// row-major). The k-means steps run on `gpu` when given (else their CPU twins). `declared`
/// holds the file's axes where the format states them (glTF: +Y up, facing +Z): a head-to-feet
/// axis far from up means the body is not standing, as for a quadruped; the front is a weak
/// vote for feet without toes (many files face elsewhere).
pub fn skeleton(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    gps: &[f32],
    d: usize,
    declared: Option<DeclaredAxes>,
    p: &HumanoidParams,
    gpu: Option<&GpuContext>,
) -> Result<Humanoid> {
    let body = Body::new(positions, triangles, gps, d);
    let mut verdict = Verdict {
        confidence: 1.0,
        reasons: Vec::new(),
    };
    let declared_up = declared.map(|a| a.up);
    let x = find_extremities(
        &body,
        declared_up.map(|u| DVec3::from(u).normalize_or_zero()),
    );
    let front = declared.map(|a| DVec3::from(a.front).normalize_or_zero());
    let mut frame = orient(&body, &x, front, &mut verdict);
    let before = verdict.clone();
    let mut built = rig_in_frame(&body, &x, &frame, declared_up, p, gpu, &mut verdict)?;
    let mut facing = facing_cues(&body, &x, &frame, front, &built);
    if facing.says_turn() {
        // The limbs' bends outvote the toes: the body faces the other way, and its left is
        // the other side. Everything after the frame is found again in the turned one.
        let turned = frame.turned();
        let mut again = before;
        let rebuilt = rig_in_frame(&body, &x, &turned, declared_up, p, gpu, &mut again)?;
        let mut cues = facing_cues(&body, &x, &turned, front, &rebuilt);
        cues.turned = true;
        (frame, built, verdict, facing) = (turned, rebuilt, again, cues);
    }
    let Built {
        checks,
        s1,
        s2,
        named,
    } = built;
    let mut joints = joint_tree(&named);
    let moved_inside = move_inside(&mut joints, positions, triangles);
    let (bone_asymmetry, worst_bone) = bone_asymmetry(&joints);
    let confidence = verdict.confidence.clamp(0.0, 1.0);
    let mut rig_doubt = 0.0;
    if bone_asymmetry > BONE_ASYMMETRY {
        rig_doubt = RIG_DOUBT.min(confidence);
        verdict.reasons.push(format!(
            "the left and right {worst_bone} differ in length by {:.0}%: the rig may be wrong",
            100.0 * bone_asymmetry
        ));
    }
    // Where neither leg's parts show an ankle, each foot and knee is placed by proportion on
    // the straight line from the hip to the toe tip, right only on straight legs
    // (mannequiny's gt poses 3 and 7, a crouch and a run, as OBJ: named 0.125 and 0.113).
    if s2.limb_joints[2][2].is_none() && s2.limb_joints[3][2].is_none() {
        rig_doubt = RIG_DOUBT.min(confidence);
        verdict.reasons.push(
            "neither leg shows its ankle: the knees and feet are placed by proportion and the \
             rig may be wrong"
                .into(),
        );
    }
    // Where the facing cues together come to less than one unit (a toe direction of 1 % of
    // the height) and the file declares no front, left and right are a guess (q_alien's
    // pose1 written as OBJ: vote 0.56, benches/devset/poses.py).
    if facing.vote() < WEAK_FACING && front.is_none() {
        rig_doubt = RIG_DOUBT.min(confidence);
        verdict.reasons.push(format!(
            "the toes, knees and elbows barely say which way the body faces (vote {:.2}) and \
             the file declares no front: left and right may be swapped",
            facing.vote()
        ));
    }
    let Frame {
        up,
        fwd,
        left,
        extremities,
        facing_vote,
        ..
    } = frame;
    Ok(Humanoid {
        skeleton: Skeleton { joints },
        segment: s1.segment,
        part: s2.part,
        report: HumanoidReport {
            confidence: confidence - rig_doubt,
            rig_doubt,
            bone_asymmetry,
            reasons: verdict.reasons,
            extremities,
            extremity_positions: extremities.map(|v| positions[v]),
            frame: [up.to_array(), fwd.to_array(), left.to_array()],
            up_alignment: checks.up_alignment,
            facing_vote,
            facing,
            limb_lengths: [checks.arm[0], checks.arm[1], checks.leg[0], checks.leg[1]],
            segment_area: s1.segment_area,
            moved_inside,
            prior_penalty: x.penalty,
            tip_candidates: x.candidates,
        },
    })
}

/// Steps 3–5 in a frame: the checks on the extremities, the stage-1 segmentation, the limbs'
/// parts, the neck, the torso and the named joints. `verdict` takes their reasons.
fn rig_in_frame(
    body: &Body,
    x: &Extremities,
    frame: &Frame,
    declared_up: Option<[f64; 3]>,
    p: &HumanoidParams,
    gpu: Option<&GpuContext>,
    verdict: &mut Verdict,
) -> Result<Built> {
    let positions = body.positions;
    let checks = humanoid_checks(x, frame, declared_up, verdict);
    if x.penalty >= LOOSE_PRIOR {
        verdict.confidence -= x.penalty.min(0.5);
        verdict.reasons.push(format!(
            "the head, hands and feet fit a humanoid's only loosely (prior penalty {:.2})",
            x.penalty
        ));
    }
    let mut s1 = segment_body(body, x, frame, p.max_iter, gpu)?;
    let s2 = split_limbs(body, x, frame, &s1, p, gpu, verdict)?;
    let tips = frame.extremities.map(|v| v3(positions[v]));
    let arm_roots = [s2.limb_joints[0][0], s2.limb_joints[1][0]];
    // The neck's sections are across the declared up axis (a file that declares one is in
    // its rest pose), else across the axis from the body's geodesic centre to the head tip.
    let head_axis = declared_up
        .map(|u| DVec3::from(u).normalize_or_zero())
        .filter(|u| *u != DVec3::ZERO)
        .unwrap_or_else(|| (tips[0] - v3(positions[s1.centre])).normalize_or_zero());
    neck_constriction(body, &mut s1.segment, tips[0], head_axis, arm_roots);
    let torso = torso_joints(body, &s1.segment, frame, &s2.limb_joints, &tips, verdict);
    let named = named_joints(&torso, &s2, &tips, p);
    Ok(Built {
        checks,
        s1,
        s2,
        named,
    })
}

/// What [`rig_in_frame`] found.
struct Built {
    checks: Checks,
    s1: Stage1,
    s2: Stage2,
    named: Vec<NamedJoint>,
}

/// Which way the body faces, cue by cue: each is signed along the forward direction found
/// (positive: it agrees) and in units of 1 % of the feet-to-head height.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FacingCues {
    /// The feet's toe direction: each foot's tip against the centroid of the surface near it,
    /// taken across up. 1 or more chose the first frame's facing.
    pub toes: f64,
    /// The same with each foot's direction taken across its shin rather than across up: a
    /// leg that ends in a point has none, however its shin leans.
    pub toes_off_shin: f64,
    /// The file's declared front (its cosine with the forward found), where it declares one.
    pub front: Option<f64>,
    /// How far the knees sit in front of the hip-to-ankle lines (knees bend forward), mean of
    /// the two legs.
    pub knees: f64,
    /// How far the elbows sit behind the shoulder-to-wrist lines (elbows bend backward), mean
    /// of the two arms.
    pub elbows: f64,
    /// Whether the bends turned the body round from the facing the toes chose.
    pub turned: bool,
}

/// The toes' vote saturates at this many units (3 % of the height): longer feet are no
/// surer.
const TOES_VOTE: f64 = 3.0;

/// Weight of the bend the knees and the elbows agree on (the smaller of the two, in units,
/// where both bend the anatomical way or both the other) against the toes: limbs that agree on
/// 0.4 % of the height outvote toes that point the other way. One cue alone does not count: a
/// knee at its section's centre sits a unit or two either side of the hip-to-ankle line on
/// straight legs (anime_boy, q_robot), and arms raised behind the head bend forward.
const BEND_VOTE: f64 = 8.0;

/// The bend (in units) the knees and elbows must agree on to outvote toes that saturate
/// ([`TOES_VOTE`]): a knee sits a unit or so either side of its hip-to-ankle line on straight
/// legs. The armadillo scan's toes point 3.7 units forward while its knees and raised arms
/// agreed on 0.87 the other way once its hips sat at the crotch (the thighs' roots 0.52 →
/// 0.62 along the feet's fields), and it turned round (2026-12-24). Weaker toes still yield to
/// any agreeing bend (q_alien's pointed feet: 0.4–1.6 units, its bends 0.14–1.0).
const CLEAR_BEND: f64 = 1.0;

/// A facing vote below this (one unit, the toe direction that counts as toes) is a guess.
const WEAK_FACING: f64 = 1.0;

/// Weight of a declared front (its cosine with the forward found).
const FRONT_VOTE: f64 = 1.0;

impl FacingCues {
    /// The cues' vote for the forward found: the toes across the shins (at most 3 either
    /// way), 8 times the bend the knees and elbows agree on (the smaller of the two where
    /// their signs agree and, against toes that saturate, it reaches one unit; else 0)
    /// and the declared front's cosine. Below 0 they say the body
    /// faces the other way; below 1, with no declared front, the facing is a guess.
    pub fn vote(&self) -> f64 {
        // Against toes that saturate, a bend within the knees' scatter on straight legs does
        // not count.
        let least = if self.toes_off_shin.abs() >= TOES_VOTE {
            CLEAR_BEND
        } else {
            0.0
        };
        let agreed = self.knees.abs().min(self.elbows.abs());
        let bend = if self.knees.signum() == self.elbows.signum() && agreed >= least {
            self.knees.signum() * agreed
        } else {
            0.0
        };
        self.toes_off_shin.clamp(-TOES_VOTE, TOES_VOTE)
            + BEND_VOTE * bend
            + FRONT_VOTE * self.front.unwrap_or(0.0)
    }

    /// Whether the cues together say the body faces the other way.
    fn says_turn(&self) -> bool {
        self.vote() < 0.0
    }
}

/// The facing cues of the joints `built` in `frame`.
fn facing_cues(
    b: &Body,
    x: &Extremities,
    frame: &Frame,
    front: Option<DVec3>,
    built: &Built,
) -> FacingCues {
    let unit = 0.01 * frame.height.max(f64::MIN_POSITIVE);
    let at = |name: &str| {
        built
            .named
            .iter()
            .find(|j| j.0 == name)
            .map_or(DVec3::ZERO, |j| j.2)
    };
    let axis = (at("neck") - at("hips")).normalize_or(frame.up);
    let fwd = (frame.fwd - frame.fwd.dot(axis) * axis).normalize_or(frame.fwd);
    let bend = |side: &str, limb: [&str; 3]| {
        let [root, mid, end] = limb.map(|j| at(&format!("{side}_{j}")));
        (mid - 0.5 * (root + end)).dot(fwd) / unit
    };
    let both = |limb: [&str; 3]| 0.5 * (bend("left", limb) + bend("right", limb));
    let shin = |foot: usize| {
        let side = if foot == frame.order[3] {
            "left"
        } else {
            "right"
        };
        let (knee, ankle) = (
            at(&format!("{side}_lower_leg")),
            at(&format!("{side}_foot")),
        );
        (knee - ankle).normalize_or(frame.up)
    };
    FacingCues {
        toes: frame.toes.dot(frame.fwd) / unit,
        toes_off_shin: toes_across(b, x, shin, frame.height).dot(fwd) / unit,
        front: front.map(|f| f.dot(frame.fwd)),
        knees: both(["upper_leg", "lower_leg", "foot"]),
        elbows: -both(["upper_arm", "lower_arm", "hand"]),
        turned: false,
    }
}

/// Step 1 (module docs), extremities: farthest-point sampling in GPS space, where Euclidean
/// distance is the (truncated) commute-time distance: global, so a few stretched triangles of a
/// skinned pose do not make a point "far" as they do for edge-graph distances. [`CANDIDATES`]
/// tips are sampled (candidates within [`SAME_TIP`] of an earlier one along the surface are
/// the same tip and dropped), and [`super::assign`] picks the head, the hands and the feet among
/// them against a humanoid prior, with the file's declared `up` when there is one.
fn find_extremities(b: &Body, up: Option<DVec3>) -> Extremities {
    let (n, d, gps) = (b.n(), b.d, b.gps);
    let gdist = |a: usize, b: usize| -> f64 {
        (0..d)
            .map(|j| (gps[a * d + j] as f64 - gps[b * d + j] as f64).powi(2))
            .sum::<f64>()
    };
    let from0: Vec<f64> = (0..n).map(|v| gdist(0, v)).collect();
    let mut ext = vec![argmax(&from0)];
    let mut mind: Vec<f64> = (0..n).map(|v| gdist(ext[0], v)).collect();
    while ext.len() < CANDIDATES.min(n) {
        let e = argmax(&mind);
        ext.push(e);
        for (v, m) in mind.iter_mut().enumerate() {
            *m = m.min(gdist(e, v));
        }
    }
    let mut fields: Vec<Vec<f64>> = ext.par_iter().map(|&e| b.g.dijkstra(&[e], None)).collect();
    // The first five are kept; a later candidate close to an earlier one is the same tip.
    let span = (0..5.min(ext.len()))
        .flat_map(|i| (0..5.min(ext.len())).map(move |j| (i, j)))
        .map(|(i, j)| fields[i][ext[j]])
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let keep: Vec<usize> = (0..ext.len())
        .filter(|&c| {
            c < 5
                || (0..c)
                    .all(|e| fields[e][ext[c]].is_nan() || fields[e][ext[c]] >= SAME_TIP * span)
        })
        .collect();
    ext = keep.iter().map(|&c| ext[c]).collect();
    fields = keep
        .iter()
        .map(|&c| std::mem::take(&mut fields[c]))
        .collect();
    let dist: Vec<Vec<f64>> = fields
        .iter()
        .map(|f| ext.iter().map(|&v| f[v]).collect())
        .collect();
    let pos: Vec<DVec3> = ext.iter().map(|&v| v3(b.positions[v])).collect();
    // Each candidate's cap (see HEAD_CAP): up to CAP_POINTS of its vertices, each as its
    // distances to every candidate.
    let caps: Vec<Vec<Vec<f64>>> = fields
        .iter()
        .map(|f| {
            let r = HEAD_CAP * span;
            let mut near: Vec<usize> = (0..n).filter(|&v| f[v] <= r).collect();
            near.sort_by(|&a, &b| f[a].total_cmp(&f[b]).then(a.cmp(&b)));
            let step = near.len().div_ceil(CAP_POINTS).max(1);
            near.into_iter()
                .step_by(step)
                .map(|v| fields.iter().map(|g| g[v]).collect())
                .collect()
        })
        .collect();
    let assignment = super::assign::assign(&dist, &pos, up, &caps);
    let roles = assignment.map_or(
        super::assign::Roles {
            head: 0,
            hands: [3, 4],
            feet: [1, 2],
        },
        |a| a.roles,
    );
    // The chosen five in sampling order, with their roles as indices into that order.
    let mut chosen: Vec<usize> = [
        roles.head,
        roles.hands[0],
        roles.hands[1],
        roles.feet[0],
        roles.feet[1],
    ]
    .into_iter()
    .filter(|&c| c < ext.len())
    .collect();
    chosen.sort_unstable();
    chosen.dedup();
    let at = |c: usize| chosen.iter().position(|&x| x == c).unwrap_or(0);
    Extremities {
        ext: chosen.iter().map(|&c| ext[c]).collect(),
        head: at(roles.head),
        feet: roles.feet.map(at),
        hands: roles.hands.map(at),
        penalty: assignment.map_or(f64::INFINITY, |a| a.penalty),
        candidates: ext.len(),
        fields: chosen
            .iter()
            .map(|&c| std::mem::take(&mut fields[c]))
            .collect(),
    }
}

/// The cosine between the head-to-feet axis and the declared up axis below which a body is not
/// standing (37°): a crouch or a stride tilts it by 20° at most, a quadruped's head-to-hind-feet
/// axis by 60° (Fox: cos 0.51). On the dev set the humanoids measure 0.94–1.00.
const MIN_UPRIGHT: f64 = 0.8;

/// A prior penalty ([`super::assign`]) from which the confidence drops by the penalty (at most
/// 0.5).
const LOOSE_PRIOR: f64 = 0.1;

/// Extremity candidates sampled (the five tips of a humanoid and as many others: ears, hair,
/// a tail, a weapon).
const CANDIDATES: usize = 8;

/// The head's cap: the surface within this fraction of the first five tips' largest surface
/// distance from a candidate. The prior scores a candidate as the head at the point of its cap
/// that fits best, not only at the sampled tip: on a round head (q_alien's helmet) the
/// farthest point lands anywhere on the crown, off the midline, and the hands then seem to lie
/// at different distances. A hand's or a foot's cap reaches every other tip through its wrist
/// or ankle, so moving within it changes nothing.
const HEAD_CAP: f64 = 0.1;

/// Points of each cap tried (evenly spaced by distance from the tip).
const CAP_POINTS: usize = 48;

/// A candidate closer than this fraction of the first five's largest surface distance to an
/// earlier candidate is the same tip (a thumb beside the fingers).
const SAME_TIP: f64 = 0.08;

/// Step 2, orientation: up from the feet to the head, forward where the toes point (see
/// [`toe_direction`]), left = up × forward; the hands and feet sorted into left and right. A
/// body without a toe direction is noted in `verdict`'s reasons.
fn orient(b: &Body, x: &Extremities, front: Option<DVec3>, verdict: &mut Verdict) -> Frame {
    let pe = |i: usize| v3(b.positions[x.ext[i]]);
    let mid_feet = 0.5 * (pe(x.feet[0]) + pe(x.feet[1]));
    let up = (pe(x.head) - mid_feet).normalize_or_zero();
    let height = (pe(x.head) - mid_feet).length();
    let toes = toe_direction(b, x, up, height);
    if toes.length() < 0.01 * height {
        verdict
            .reasons
            .push("the feet show no forward direction (toes)".into());
    }
    let (fwd, facing_vote) = if toes.length() >= 0.01 * height {
        (toes / toes.length(), None)
    } else {
        let (fwd, vote) = facing_without_toes(b, x, up, toes, height, front);
        (fwd, Some(vote))
    };
    let left = up.cross(fwd).normalize_or_zero();
    let side = |i: usize| (pe(i) - mid_feet).dot(left);
    let [(lh, lf), (rh, rf)] = sides(x, side);
    let order = [x.head, lh, rh, lf, rf];
    Frame {
        mid_feet,
        up,
        height,
        fwd,
        toes,
        facing_vote,
        left,
        order,
        extremities: order.map(|i| x.ext[i]),
    }
}

/// The hands and feet as (left hand, left foot) and (right hand, right foot), given each
/// tip's offset along the frame's left (`side`). A hand goes with the foot it is nearer along
/// the surface (the pairing with the smaller summed distance): its path runs down its own
/// side of the torso, the other one across it, and that holds in any pose — arms crossed
/// or clapping, legs striding past each other — where the tips' offsets do not. The pair
/// whose hand and foot lie farther left together is the left one.
fn sides(x: &Extremities, side: impl Fn(usize) -> f64) -> [(usize, usize); 2] {
    let ([h0, h1], [f0, f1]) = (x.hands, x.feet);
    let straight = x.pair(h0, f0) + x.pair(h1, f1);
    let crossed = x.pair(h0, f1) + x.pair(h1, f0);
    let [a, b] = if straight <= crossed {
        [(h0, f0), (h1, f1)]
    } else {
        [(h0, f1), (h1, f0)]
    };
    if side(a.0) + side(a.1) >= side(b.0) + side(b.1) {
        [a, b]
    } else {
        [b, a]
    }
}

/// Forward for a body whose feet show no toes: perpendicular to up and to the body's left-right
/// line (hand to hand and foot to foot, signs aligned: in any standing pose the limbs come in
/// left-right pairs), its sign voted by the weak toe direction `toes` (weight up to 1 as it
/// nears the 1 % of `height` a toe direction needs) and the file's declared `front` (weight
/// 0.5); + on a tie. Also the vote (its magnitude: how sure the sign is).
fn facing_without_toes(
    b: &Body,
    x: &Extremities,
    up: DVec3,
    toes: DVec3,
    height: f64,
    front: Option<DVec3>,
) -> (DVec3, f64) {
    let pe = |i: usize| v3(b.positions[x.ext[i]]);
    let flat = |v: DVec3| v - v.dot(up) * up;
    let hands = flat(pe(x.hands[0]) - pe(x.hands[1]));
    let mut feet = flat(pe(x.feet[0]) - pe(x.feet[1]));
    if feet.dot(hands) < 0.0 {
        feet = -feet;
    }
    let lateral = (hands + feet).normalize_or_zero();
    let axis = up.cross(lateral).normalize_or_zero();
    if axis == DVec3::ZERO {
        return (up.any_orthonormal_vector(), 0.0);
    }
    let toe_vote = toes.dot(axis) / (0.01 * height).max(f64::MIN_POSITIVE);
    let front_vote = front.map_or(0.0, |f| 0.5 * f.dot(axis));
    let vote = toe_vote.clamp(-1.0, 1.0) + front_vote;
    (if vote < 0.0 { -axis } else { axis }, vote)
}

/// The summed toe directions (not normalised): for each foot, its tip against the area-weighted
/// centroid of the surface within a tenth of the `height` of it, made orthogonal to `up`.
fn toe_direction(b: &Body, x: &Extremities, up: DVec3, height: f64) -> DVec3 {
    toes_across(b, x, |_| up, height)
}

/// [`toe_direction`] with each foot's tip direction made orthogonal to `axis(foot)` (`foot`
/// an index into [`Extremities::ext`]) instead of one up.
fn toes_across(b: &Body, x: &Extremities, axis: impl Fn(usize) -> DVec3, height: f64) -> DVec3 {
    let (positions, area) = (b.positions, &b.area);
    let mut fwd = DVec3::ZERO;
    for &f in &x.feet {
        let up = axis(f);
        let r = 0.1 * height;
        let (mut c, mut w) = (DVec3::ZERO, 0.0);
        for v in 0..b.n() {
            if x.fields[f][v] < r {
                c += area[v] * v3(positions[v]);
                w += area[v];
            }
        }
        if w > 0.0 {
            let dir = v3(positions[x.ext[f]]) - c / w;
            fwd += dir - dir.dot(up) * up;
        }
    }
    fwd
}

/// Step 6's checks on the extremities (the rest are the segmentation's): left and right limbs
/// of similar length, hands farther apart than half the feet, a toe direction, and the found up
/// near the file's `declared_up`. Each failure lowers `verdict`'s confidence.
fn humanoid_checks(
    x: &Extremities,
    f: &Frame,
    declared_up: Option<[f64; 3]>,
    verdict: &mut Verdict,
) -> Checks {
    let [head_i, lh, rh, lf, rf] = f.order;
    let arm = [x.pair(head_i, lh), x.pair(head_i, rh)];
    let leg = [x.pair(head_i, lf), x.pair(head_i, rf)];
    let asym = |x: [f64; 2]| (x[0] - x[1]).abs() / (0.5 * (x[0] + x[1])).max(1e-30);
    let Verdict {
        confidence,
        reasons,
    } = verdict;
    if asym(arm) > 0.15 {
        *confidence -= 0.35;
        reasons.push(format!(
            "the two arms differ in length by {:.0}%",
            100.0 * asym(arm)
        ));
    }
    if asym(leg) > 0.15 {
        *confidence -= 0.35;
        reasons.push(format!(
            "the two legs differ in length by {:.0}%",
            100.0 * asym(leg)
        ));
    }
    let hand_gap = x.pair(f.order[1], f.order[2]);
    let foot_gap = x.pair(f.order[3], f.order[4]);
    if hand_gap < 0.5 * foot_gap {
        *confidence -= 0.35;
        reasons.push(format!(
            "hand to hand ({hand_gap:.3}) is much shorter than foot to foot ({foot_gap:.3})"
        ));
    }
    if f.toes.length() < 0.01 * f.height {
        *confidence -= 0.2;
    }
    let up_alignment = declared_up.map(|u| f.up.dot(DVec3::from(u).normalize_or_zero()));
    if let Some(c) = up_alignment {
        if c < MIN_UPRIGHT {
            *confidence -= 0.6;
            reasons.push(format!(
                "the head-to-feet axis is {:.0}° from the file's up axis: not standing upright",
                c.clamp(-1.0, 1.0).acos().to_degrees()
            ));
        }
    }
    Checks {
        arm,
        leg,
        up_alignment,
    }
}

/// Step 3, stage-1 segmentation: six segments by seeded k-means in GPS space (head, torso,
/// arms, legs), each made connected. The torso gets three centres (chest: midway between the
/// hands; pelvis: midway between the feet; the geodesic centre), merged afterwards: with one,
/// the head's and the limbs' cells take the shoulders and the upper chest.
fn segment_body(
    b: &Body,
    x: &Extremities,
    f: &Frame,
    max_iter: usize,
    gpu: Option<&GpuContext>,
) -> Result<Stage1> {
    let n = b.n();
    let centre = geodesic_centre(&x.fields, n);
    let chest = midway(&x.fields, n, f.order[1], f.order[2]);
    let crotch = midway(&x.fields, n, f.order[3], f.order[4]);
    let e = f.extremities;
    let seeds = [e[0], centre, e[1], e[2], e[3], e[4], chest, crotch];
    let all: Vec<usize> = (0..n).collect();
    let mut segment = seeded_kmeans(gpu, b, &all, &seeds, max_iter)?;
    for l in segment.iter_mut() {
        if *l >= 6 {
            *l = TORSO;
        }
    }
    let seeds = &seeds[..6];
    make_connected(&b.g, &mut segment, seeds, None);
    let mut segment_area = [0f64; 6];
    for v in 0..n {
        segment_area[segment[v] as usize] += b.area[v];
    }
    Ok(Stage1 {
        segment,
        segment_area,
        centre,
        crotch,
    })
}

/// The vertex (of `0..n`) whose farthest extremity, by the distance `fields`, is nearest.
fn geodesic_centre(fields: &[Vec<f64>], n: usize) -> usize {
    (0..n)
        .min_by(|&a, &b| {
            let fa = fields.iter().map(|f| f[a]).fold(0.0, f64::max);
            let fb = fields.iter().map(|f| f[b]).fold(0.0, f64::max);
            fa.total_cmp(&fb)
        })
        .expect("non-empty mesh")
}

/// The vertex (of `0..n`) midway between extremities `a` and `b` (indices into `fields`):
/// equally far from both, and near both.
fn midway(fields: &[Vec<f64>], n: usize, a: usize, b: usize) -> usize {
    (0..n)
        .min_by(|&u, &v| {
            let cost = |x: usize| (fields[a][x] - fields[b][x]).abs() + fields[a][x] + fields[b][x];
            cost(u).total_cmp(&cost(v))
        })
        .expect("non-empty mesh")
}

/// Step 4, stage 2: each limb into three along its length ([`limb_parts`]), and its joints
/// from the parts ([`limb_joints_from_parts`]). A limb that does not meet the torso is reported
/// in `verdict` and keeps only the centre of its cut to the torso, if any.
fn split_limbs(
    b: &Body,
    x: &Extremities,
    f: &Frame,
    s1: &Stage1,
    p: &HumanoidParams,
    gpu: Option<&GpuContext>,
    verdict: &mut Verdict,
) -> Result<Stage2> {
    let segment = &s1.segment;
    // Limb k's (0..4: left arm, right arm, left leg, right leg) extremity's distance field.
    let field_of = |k: usize| &x.fields[f.order[k + 1]];
    let mut part = vec![0u32; b.n()];
    let mut limb_joints: Vec<LimbJoints> = Vec::new();
    // Per limb: its wrist/ankle level of its extremity's distance field and its length from
    // there to its root, where the root was found.
    let mut levels: Vec<Option<(f64, f64)>> = Vec::new();
    for limb in 2..6u32 {
        let l = limb_vertices(b, segment, limb);
        let root_joint = cut_centre(&b.g, b.positions, segment, limb, TORSO);
        if l.roots.is_empty() || l.verts.len() < 3 {
            verdict.reasons.push(format!(
                "the {} does not meet the torso",
                SEGMENTS[limb as usize]
            ));
            verdict.confidence -= 0.5;
            limb_joints.push([root_joint, None, None]);
            levels.push(None);
            continue;
        }
        let lab = limb_parts(b, &l, p.max_iter, gpu)?;
        for &v in &l.verts {
            part[v] = lab[v];
        }
        let field = field_of(limb as usize - 2);
        let (joints, found) =
            limb_joints_from_parts(b, &lab, field, root_joint, s1.centre, limb, p);
        limb_joints.push(joints);
        levels.push(found);
    }
    // Left and right limbs are as long as each other, measured along the surface from the
    // wrist/ankle (intrinsic, so in any pose), so a limb takes its twin's length from its own
    // end:
    // - where its root came out much nearer its end than the twin's: the cross-section jump
    //   that stopped it was not the torso — a coat's hem, a sleeve's cuff, a belt touching the
    //   thigh. On the dev set (2026-12-22) the ratio is 0.93–1.00 for every pair whose roots
    //   are both right, and 0.82 for q_zombie's legs (the right one stopped at its coat's hem:
    //   right upper leg 0.175 off, 0.072 after; named mean 0.063 → 0.053);
    // - where its parts gave no root at all (no ankle cut where the stage-1 segment is only the
    //   shin and foot, the thigh left in the torso: q_zombie's `ZombieBite`). Its end is then
    //   its own where it has one, else at the twin's level from its own tip.
    for pair in [[0usize, 1], [2, 3]] {
        // The limb that takes its twin's length, and the twin's end level and length.
        let (k, (t_twin, long)) = match pair.map(|k| levels[k]) {
            [Some(a), Some(c)] if a.1.min(c.1) < p.limb_symmetry * a.1.max(c.1) => {
                if a.1 < c.1 {
                    (pair[0], c)
                } else {
                    (pair[1], a)
                }
            }
            [None, Some(c)] => (pair[0], c),
            [Some(a), None] => (pair[1], a),
            _ => continue,
        };
        let field = field_of(k);
        let t_end = match (levels[k], limb_joints[k][2]) {
            (Some((t, _)), _) => t,
            (None, Some(e)) => field[nearest_vertex(b.positions, e)],
            (None, None) => t_twin,
        };
        // A limb without a root of its own needs a section at its end level too.
        let end = levels[k]
            .is_none()
            .then(|| contour(b.positions, b.triangles, field, t_end));
        let t_root = t_end + long;
        let (lr, cr) = contour(b.positions, b.triangles, field, t_root);
        if lr <= 0.0 || end.is_some_and(|(le, _)| le <= 0.0) {
            continue;
        }
        if let (None, Some((_, ce))) = (limb_joints[k][2], end) {
            limb_joints[k][2] = Some(ce);
        }
        limb_joints[k][0] = Some(cr);
        limb_joints[k][1] = limb_mid(b, field, t_end, t_root, k as u32 + 2, p);
        levels[k] = Some((t_end, long));
    }
    // A leg's root is not below the crotch: the vertex midway between the feet along the
    // surface, whose level on a foot's field is where that leg's sections stop being the
    // leg's alone. A long coat or a skirt hem over the thighs (q_zombie's coat in its
    // walking poses: the sections jump at the hem, on both legs, so neither takes the other's
    // length) stops the search below it. Where neither leg found a root their stage-1 cuts
    // stand: m2m_bunny's two crotch levels differ by 6 %, and hips placed at them made its
    // thighs differ by 53 %.
    for k in [2usize, 3] {
        let field = field_of(k);
        let (Some((t_end, long)), t_crotch) = (levels[k], field[s1.crotch]) else {
            continue;
        };
        if t_end + long >= t_crotch {
            continue;
        }
        let (l, c) = contour(b.positions, b.triangles, field, t_crotch);
        if l <= 0.0 {
            continue;
        }
        limb_joints[k][0] = Some(c);
        limb_joints[k][1] = limb_mid(b, field, t_end, t_crotch, k as u32 + 2, p);
        levels[k] = Some((t_end, t_crotch - t_end));
    }
    // The left limb's root is left of the right one's. Where the cuts between the limbs'
    // segments and the torso cross over (a low-poly robot's hip plates: each leg's segment
    // reached round the crotch to the other side), the roots are swapped back, so the thigh
    // bones do not cross.
    for [l, r] in [[0usize, 1], [2, 3]] {
        if let (Some(a), Some(c)) = (limb_joints[l][0], limb_joints[r][0]) {
            if (a - c).dot(f.left) < 0.0 {
                limb_joints[l][0] = Some(c);
                limb_joints[r][0] = Some(a);
            }
        }
    }
    // Both hands have fingers or neither, as long as each other's: where one hand's level sets
    // do not show them (the fingers held together, a fist, a hand whose wrist was not found),
    // its finger base is as far from its tip along the surface as the other's.
    let base: Vec<Option<(f64, DVec3)>> = (0..2)
        .map(|k| {
            let (t_end, _) = levels[k]?;
            finger_base(b.positions, b.triangles, field_of(k), t_end, p.fingers_at)
        })
        .collect();
    let fingers = [0, 1].map(|k| match (base[k], base[1 - k]) {
        (Some((_, c)), _) => Some(c),
        (None, Some((t, _))) => {
            let (l, c) = contour(b.positions, b.triangles, field_of(k), t);
            (l > 0.0).then_some(c)
        }
        _ => None,
    });
    Ok(Stage2 {
        part,
        limb_joints,
        fingers,
    })
}

/// The vertices of stage-1 segment `limb`, and those of them on its cut to the torso.
fn limb_vertices(b: &Body, segment: &[u32], limb: u32) -> Limb {
    let verts: Vec<usize> = (0..b.n()).filter(|&v| segment[v] == limb).collect();
    let mut in_limb = vec![false; b.n()];
    for &v in &verts {
        in_limb[v] = true;
    }
    let roots: Vec<usize> = verts
        .iter()
        .copied()
        .filter(|&v| b.g.edges(v).any(|(u, _)| segment[u] == TORSO))
        .collect();
    Limb {
        verts,
        in_limb,
        roots,
    }
}

/// Splits a limb into three parts by k-means in GPS space, seeded at 1/6, 1/2 and 5/6 of its
/// geodesic length from the torso cut (measured inside the limb); strays join a neighbouring
/// part. Returns #V part ids (0..3 from the torso; `u32::MAX` outside the limb).
fn limb_parts(
    b: &Body,
    limb: &Limb,
    max_iter: usize,
    gpu: Option<&GpuContext>,
) -> Result<Vec<u32>> {
    let (n, verts, in_limb) = (b.n(), &limb.verts, &limb.in_limb);
    let t = b.g.dijkstra(&limb.roots, Some(in_limb));
    let tmax = verts
        .iter()
        .map(|&v| t[v])
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let seed_at = |frac: f64| {
        *verts
            .iter()
            .min_by(|&&a, &&b| {
                (t[a] - frac * tmax)
                    .abs()
                    .total_cmp(&(t[b] - frac * tmax).abs())
            })
            .expect("non-empty limb")
    };
    let sub_seeds = [seed_at(1.0 / 6.0), seed_at(0.5), seed_at(5.0 / 6.0)];
    let sub = seeded_kmeans(gpu, b, verts, &sub_seeds, max_iter)?;
    let mut lab = vec![u32::MAX; n];
    for (i, &v) in verts.iter().enumerate() {
        lab[v] = sub[i];
    }
    // Connectivity inside the limb: strays go to a neighbouring part.
    let mut local = lab.clone();
    for v in 0..n {
        if !in_limb[v] {
            local[v] = u32::MAX - 1;
        }
    }
    make_connected(&b.g, &mut local, &sub_seeds, Some(in_limb));
    for &v in verts {
        lab[v] = local[v];
    }
    Ok(lab)
}

/// A limb's joints from its parts `lab`: the wrist/ankle from the stage-2 cut; the limb's root
/// (shoulder/hip) where the cross-sections of the extremity's distance `field` stop being the
/// limb's ([`limb_root`], searched to a quarter past the level of the geodesic `centre`);
/// elbow/knee between them. Where that fails, the cut to the torso (`root_joint`) and the first
/// stage-2 cut.
/// Also the wrist/ankle level and the length from it to the root, where the root was found.
fn limb_joints_from_parts(
    b: &Body,
    lab: &[u32],
    field: &[f64],
    root_joint: Option<DVec3>,
    centre: usize,
    limb: u32,
    p: &HumanoidParams,
) -> (LimbJoints, Option<(f64, f64)>) {
    let (positions, triangles) = (b.positions, b.triangles);
    let level_at = |q: DVec3| field[nearest_vertex(positions, q)];
    let end = match cut_centre(&b.g, positions, lab, 1, 2) {
        Some(e) => Some((level_at(e), e)),
        None if limb < 4 => wrist_constriction(positions, triangles, field, field[centre]),
        None => None,
    };
    let fallback = |end| [root_joint, cut_centre(&b.g, positions, lab, 0, 1), end];
    let Some((t_end, e)) = end else {
        return (fallback(None), None);
    };
    match limb_root(
        positions,
        triangles,
        field,
        t_end,
        field[centre],
        p.root_jump,
    ) {
        Some((t_root, c)) => {
            let mid = limb_mid(b, field, t_end, t_root, limb, p);
            ([Some(c), mid, Some(e)], Some((t_end, t_root - t_end)))
        }
        None => (fallback(Some(e)), None),
    }
}

/// An arm's wrist where its stage-2 cut failed (a cartoon hand as long as the forearm, a
/// stubby sleeved arm: the k-means parts do not follow the arm's joints), from the sections
/// of the hand's distance `field` between the tip and `t_centre`, the body's geodesic centre:
/// the widest section in the distal half is the hand's, the narrowest between it and three
/// quarters of the way is the wrist's, if it is distinctly narrower ([`NECK_NARROWER`], the
/// neck's rule), and the joint sits where the hand begins: the last section towards the tip
/// that has not grown [`NECK_BASE_GROWTH`] times past the narrowest. Returns (level, centre
/// of that section).
///
/// Only for a failed cut: on the arms whose cut exists the cut is as near the artists' wrist
/// or nearer (dev set, 2026-12-22: q_robot's mittens are wider at the wrist than the hand).
/// Not for legs: across a foot the sections of the toes' field do not narrow at the ankle.
fn wrist_constriction(
    pos: &[[f32; 3]],
    tris: &[[u32; 3]],
    field: &[f64],
    t_centre: f64,
) -> Option<(f64, DVec3)> {
    let steps = 160;
    let levels: Vec<f64> = (1..=steps)
        .map(|i| t_centre * i as f64 / steps as f64)
        .collect();
    let sections = contours(pos, tris, field, &levels);
    let len = |i: usize| sections[i].0;
    let hand = widest(len, 0..steps / 2).filter(|&i| len(i) > 0.0)?;
    let wrist = narrowest(len, hand..3 * steps / 4)?;
    if len(wrist) >= NECK_NARROWER * len(hand) {
        return None;
    }
    let mut k = wrist;
    while k > hand && len(k - 1) > 0.0 && len(k - 1) <= NECK_BASE_GROWTH * len(wrist) {
        k -= 1;
    }
    Some((levels[k], sections[k].1))
}

/// A hand's finger base, from the level sets of its tip's distance `field` between the tip and
/// the wrist's level `t_end`: where some level crosses the hand in [`FINGER_LOOPS`] or more
/// loops the hand has fingers, and their base (the knuckles) is the centre of the section
/// `fingers_at` of the way from the wrist to the tip. Returns that level and centre; `None` for
/// a hand without separate fingers (a mitten, a mitten with a thumb, a low-poly block).
///
/// Where the fingers merge into the palm in the level sets is not the knuckles on every hand:
/// fingers held together merge late (mannequiny, m2m_male's envelope: at the wrist), so the
/// level sets only say whether there are fingers, and a proportion says where they begin.
fn finger_base(
    pos: &[[f32; 3]],
    tris: &[[u32; 3]],
    field: &[f64],
    t_end: f64,
    fingers_at: f64,
) -> Option<(f64, DVec3)> {
    let steps = 48;
    let levels: Vec<f64> = (1..steps)
        .map(|i| t_end * i as f64 / steps as f64)
        .collect();
    if !levels
        .iter()
        .any(|&t| loops(tris, field, t) >= FINGER_LOOPS)
    {
        return None;
    }
    let t = (1.0 - fingers_at) * t_end;
    let (l, c) = contour(pos, tris, field, t);
    (l > 0.0).then_some((t, c))
}

/// A hand whose tip's level sets cross it in this many loops somewhere has fingers: three
/// fingers side by side (a mitten with a thumb makes two).
const FINGER_LOOPS: usize = 3;

/// The elbow or knee: the centre of the limb's cross-section `knee_at` / `elbow_at` of the way
/// from the wrist/ankle level `t_end` to the root level `t_root` of the extremity's distance
/// `field`.
fn limb_mid(
    b: &Body,
    field: &[f64],
    t_end: f64,
    t_root: f64,
    limb: u32,
    p: &HumanoidParams,
) -> Option<DVec3> {
    let f = if limb >= 4 { p.knee_at } else { p.elbow_at };
    let (l, m) = contour(
        b.positions,
        b.triangles,
        field,
        t_end + f * (t_root - t_end),
    );
    (l > 0.0).then_some(m)
}

/// The vertex nearest to `q` (the first of equals).
fn nearest_vertex(positions: &[[f32; 3]], q: DVec3) -> usize {
    (0..positions.len())
        .min_by(|&a, &b| {
            (v3(positions[a]) - q)
                .length_squared()
                .total_cmp(&(v3(positions[b]) - q).length_squared())
        })
        .expect("non-empty mesh")
}

/// `a + t (b − a)`.
fn lerp(a: DVec3, b: DVec3, t: f64) -> DVec3 {
    a + t * (b - a)
}

/// Step 5, joints of the torso: the neck at the head's cut (a head that does not meet the torso is
/// reported in `verdict`), the arm roots and hip cuts from the limbs' joints, and from them the
/// torso's own frame and the joints placed by proportions. Lengths are in units of the
/// pelvis-to-neck length, directions in the torso's frame (its axis and the facing direction),
/// so they bend with the body in any pose. `tips` are the extremities' positions.
fn torso_joints(
    b: &Body,
    segment: &[u32],
    f: &Frame,
    limb_joints: &[LimbJoints],
    tips: &[DVec3; 5],
    verdict: &mut Verdict,
) -> Torso {
    let (mid_feet, height, up) = (f.mid_feet, f.height, f.up);
    // A head segment that does not meet the torso leaves no neck, only a guess from the height:
    // that alone takes the rig below `MIN_CONFIDENCE` (a limb that does not meet it keeps its
    // cut's centre and its twin, so it takes half).
    let neck = cut_centre(&b.g, b.positions, segment, HEAD, TORSO).unwrap_or_else(|| {
        verdict
            .reasons
            .push("the head does not meet the torso".into());
        verdict.confidence -= 0.6;
        mid_feet + 0.85 * height * up
    });
    let get = |limb: usize, j: usize, fallback: DVec3| limb_joints[limb][j].unwrap_or(fallback);
    let l_sh = get(0, 0, neck);
    let r_sh = get(1, 0, neck);
    let l_hip_cut = get(2, 0, mid_feet + 0.5 * height * up);
    let r_hip_cut = get(3, 0, mid_feet + 0.5 * height * up);
    let pelvis = 0.5 * (l_hip_cut + r_hip_cut);
    let torso_len = (neck - pelvis).length();
    let axis = (neck - pelvis).normalize_or(up);
    let front = (f.fwd - f.fwd.dot(axis) * axis).normalize_or(f.fwd);
    // The hip joints sit lateral of the thigh's cross-section centre where it leaves the
    // torso (artists: 1.5-1.7x the spread); the pelvis joint a tenth of the torso above them.
    let mut l_hip = pelvis + HIP_SPREAD * (l_hip_cut - pelvis);
    let mut r_hip = pelvis + HIP_SPREAD * (r_hip_cut - pelvis);
    // ... and within the artists' range of the pelvis's width (HIP_WIDTH): a leg's cut that
    // reaches round the crotch (q_alien's two hips at its centre) or a fat thigh's (m2m_bunny)
    // does not put them there.
    let lateral = (f.left - f.left.dot(axis) * axis).normalize_or_zero();
    if let Some(width) = pelvis_width(b, segment, pelvis, axis, lateral) {
        let spread = (l_hip - r_hip).dot(lateral);
        let want = spread.clamp(HIP_WIDTH[0] * width, HIP_WIDTH[1] * width);
        if want != spread {
            let push = 0.5 * (want - spread) * lateral;
            l_hip += push;
            r_hip -= push;
        }
    }
    let hips = pelvis + PELVIS_RISE * torso_len * axis;
    let spine = torso_medial(b, segment, hips, neck, axis, torso_len, SPINE_AT);
    Torso {
        neck,
        hips,
        spine,
        axis,
        front,
        torso_len,
        crown: crown(b, segment, neck).unwrap_or_else(|| tips[0]),
        l_sh,
        r_sh,
        l_hip,
        r_hip,
    }
}

/// The hip joints' spread as a fraction of the pelvis's width (`pelvis_width`) is kept within
/// these bounds: the artists' range on the dev set is 0.36–0.87 (m2m_zombie to q_robot,
/// median 0.56; the gt bind meshes cut at the artists' hip height). At 0.35–0.9 the dev-set
/// named mean goes 0.0323 → 0.0319 (q_alien 0.0531 → 0.0480, m2m_bunny 0.0448 → 0.0441, no
/// model's named error worse; q_alien's CD-J2J 0.0321 → 0.0347, its hips no longer match the
/// artist's central joints); at 0.4–0.8 to 0.0317 but the pose runs' confidence is on the
/// right side for one run fewer (BENCHMARKS.md, 2026-12-22, stop 34).
const HIP_WIDTH: [f64; 2] = [0.35, 0.9];

/// The width along `lateral` of the body's section through `pelvis` across `axis`, arms left
/// out (an A-pose's hands hang beside the hips).
fn pelvis_width(
    b: &Body,
    segment: &[u32],
    pelvis: DVec3,
    axis: DVec3,
    lateral: DVec3,
) -> Option<f64> {
    // Segments 2 and 3 are the arms (SEGMENTS).
    let field = plane_field(b, segment, pelvis, axis, |s| s != 2 && s != 3);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for tri in b.triangles {
        for p in crossing_points(b.positions, tri, &field, 0.0)
            .into_iter()
            .flatten()
        {
            let x = (p - pelvis).dot(lateral);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (hi > lo).then_some(hi - lo)
}

/// Step 5's neck, from the head's shape. The k-means cut between head and torso falls where
/// the GPS embedding puts it, which on a head as large as the torso (a cartoon, a helmet) is
/// halfway up the head. The head and torso are cut by planes across the unit `axis` (towards
/// the head), from the head tip `top` down to the arms' roots; below
/// the head's widest section (at or above the cut) the narrowest one is the neck's. Where it
/// lies below the cut and is distinctly narrower than the cut's section ([`NECK_NARROWER`]),
/// the cut moves down to the neck's base, where the sections have grown
/// [`NECK_BASE_GROWTH`] times past the narrowest (the artists' neck joint sits there, at the
/// top of the shoulders): the head segment becomes the head and torso vertices above that
/// plane, the torso the rest, and the neck joint is the new cut's centre. Nothing moves when
/// either arm root is missing; a cut already at or below the narrowest section stays.
fn neck_constriction(
    b: &Body,
    segment: &mut [u32],
    top: DVec3,
    axis: DVec3,
    arm_roots: [Option<DVec3>; 2],
) {
    let [Some(l), Some(r)] = arm_roots else {
        return;
    };
    let Some(cut) = cut_centre(&b.g, b.positions, segment, HEAD, TORSO) else {
        return;
    };
    let level_at = |p: DVec3| (top - p).dot(axis);
    let t_max = level_at(l).min(level_at(r));
    let t_cut = level_at(cut);
    if !(t_max > t_cut && t_cut > 0.0) {
        return;
    }
    let field = plane_field(b, segment, top, -axis, |s| s == HEAD || s == TORSO);
    let steps = 120;
    let levels: Vec<f64> = (1..steps)
        .map(|i| t_max * i as f64 / steps as f64)
        .collect();
    let sections = contours(b.positions, b.triangles, &field, &levels);
    let len = |i: usize| sections[i].0;
    let Some(widest) = widest(len, 0..levels.partition_point(|&t| t <= t_cut)) else {
        return;
    };
    let Some(neck) = narrowest(len, widest..levels.len()) else {
        return;
    };
    let at_cut = contour(b.positions, b.triangles, &field, t_cut).0;
    let narrowest = sections[neck].0;
    let t = if levels[neck] > t_cut && narrowest < NECK_NARROWER * at_cut {
        (neck..levels.len())
            .find(|&i| sections[i].0 > NECK_BASE_GROWTH * narrowest)
            .map_or(t_max, |i| levels[i])
    } else if neck == widest && loops(b.triangles, &field, 0.5 * t_cut) >= 2 {
        // The head segment is things that stick out of the head (a bunny's ears: two loops
        // halfway down it), and the sections grow from them down to the arms: the head has no
        // neck, and its joint is at the shoulders.
        t_max
    } else {
        return;
    };
    for v in 0..b.n() {
        if field[v].is_finite() {
            segment[v] = if field[v] < t { HEAD } else { TORSO };
        }
    }
}

/// The number of closed curves (or open ones, on a surface with holes) the level set
/// {`field` = `t`} makes on the mesh: crossing triangles joined across the edges the level
/// crosses, counted.
fn loops(tris: &[[u32; 3]], field: &[f64], t: f64) -> usize {
    let crosses = |a: u32, b: u32| {
        let (fa, fb) = (field[a as usize], field[b as usize]);
        fa.is_finite() && fb.is_finite() && (fa < t) != (fb < t)
    };
    let mut sets = crate::union_find::UnionFind::new(tris.len());
    let mut first: std::collections::HashMap<(u32, u32), u32> = Default::default();
    let mut crossing = vec![false; tris.len()];
    for (k, tri) in tris.iter().enumerate() {
        for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
            if crosses(a, b) {
                crossing[k] = true;
                let other = *first.entry((a.min(b), a.max(b))).or_insert(k as u32);
                sets.union(other, k as u32);
            }
        }
    }
    (0..tris.len() as u32)
        .filter(|&k| crossing[k as usize] && sets.find(k) == k)
        .count()
}

/// The neck moves to the narrowest section below the head only where that section is
/// narrower than this fraction of the k-means cut's.
const NECK_NARROWER: f64 = 0.9;

/// The neck's base: where the sections below the narrowest have grown to this multiple of it.
/// On the dev set the artists' neck joints sit where it has grown 1.1-3.3x; 1.2, 1.3
/// and 1.4 give the same dev-set means within 0.0003 (BENCHMARKS.md, 2026-12-22).
const NECK_BASE_GROWTH: f64 = 1.3;

/// The crown: the area-weighted centre of the head segment's vertices at least
/// [`CROWN_BAND`] of the farthest one's distance from the `neck` (the GPS extremity can be the
/// chin or the face), if the head has vertices. A band, not the farthest vertex alone: on a
/// head with two equally far ends (godot_robot's barrel) the farthest vertex is either end, and
/// which one changed with the input's rotation (the head joint 0.13 of the box apart).
fn crown(b: &Body, segment: &[u32], neck: DVec3) -> Option<DVec3> {
    let head: Vec<usize> = (0..b.n()).filter(|&v| segment[v] == HEAD).collect();
    let dist = |v: usize| (v3(b.positions[v]) - neck).length();
    let far = head.iter().map(|&v| dist(v)).fold(0.0, f64::max);
    let (mut c, mut w) = (DVec3::ZERO, 0.0);
    for &v in head.iter().filter(|&&v| dist(v) >= CROWN_BAND * far) {
        c += b.area[v] * v3(b.positions[v]);
        w += b.area[v];
    }
    if w > 0.0 {
        Some(c / w)
    } else {
        let v = head
            .into_iter()
            .max_by(|&u, &v| dist(u).total_cmp(&dist(v)))?;
        Some(v3(b.positions[v]))
    }
}

/// The crown's band: the head vertices this fraction of the farthest one's distance from the
/// neck or farther. On the dev set 0.95, 0.9 and 0.8 give named means 0.0323, 0.0323, 0.0322
/// (0.0327 with the farthest vertex alone; BENCHMARKS.md, 2026-12-22, stop 34).
const CROWN_BAND: f64 = 0.95;

/// The centre of the torso's cross-section at height `t` (in torso lengths from `hips` along
/// `axis`), on the hips-to-neck line when there is none.
fn torso_medial(
    b: &Body,
    segment: &[u32],
    hips: DVec3,
    neck: DVec3,
    axis: DVec3,
    torso_len: f64,
    t: f64,
) -> DVec3 {
    let torso_field: Vec<f64> = (0..b.n())
        .map(|v| {
            if segment[v] == TORSO {
                (v3(b.positions[v]) - hips).dot(axis) / torso_len
            } else {
                f64::INFINITY
            }
        })
        .collect();
    match contour(b.positions, b.triangles, &torso_field, t) {
        (l, c) if l > 0.0 => c,
        _ => lerp(hips, neck, t),
    }
}

impl Torso {
    /// A clavicle (shoulder) joint for the arm rooted at `arm_root`: beside the neck, a little
    /// below and in front of it.
    fn clavicle(&self, arm_root: DVec3) -> DVec3 {
        lerp(self.neck, arm_root, CLAVICLE_ALONG) - CLAVICLE_DROP * self.torso_len * self.axis
            + CLAVICLE_FRONT * self.torso_len * self.front
    }
}

/// Step 5, the named skeleton: the torso's joints, the limbs' joints where found (else by
/// proportion between the limb's root and its extremity's position in `tips`), the toes, and
/// the finger bases where the hands have fingers. Parents are listed before their children.
fn named_joints(t: &Torso, s2: &Stage2, tips: &[DVec3; 5], p: &HumanoidParams) -> Vec<NamedJoint> {
    let limb_joints = &s2.limb_joints;
    let get = |limb: usize, j: usize, fallback: DVec3| limb_joints[limb][j].unwrap_or(fallback);
    let tip = |i: usize| tips[i];
    let (neck, hips, l_sh, r_sh, l_hip, r_hip) = (t.neck, t.hips, t.l_sh, t.r_sh, t.l_hip, t.r_hip);
    let l_ankle = get(2, 2, lerp(l_hip, tip(3), 0.9));
    let r_ankle = get(3, 2, lerp(r_hip, tip(4), 0.9));
    let mut named = vec![
        ("hips", None, hips),
        ("spine", Some("hips"), t.spine),
        ("chest", Some("spine"), lerp(hips, neck, p.chest_at)),
        ("neck", Some("chest"), neck),
        ("head", Some("neck"), lerp(neck, t.crown, p.head_at)),
        ("left_shoulder", Some("chest"), t.clavicle(l_sh)),
        ("left_upper_arm", Some("left_shoulder"), l_sh),
        (
            "left_lower_arm",
            Some("left_upper_arm"),
            get(0, 1, lerp(l_sh, tip(1), 0.45)),
        ),
        (
            "left_hand",
            Some("left_lower_arm"),
            get(0, 2, lerp(l_sh, tip(1), 0.8)),
        ),
        ("right_shoulder", Some("chest"), t.clavicle(r_sh)),
        ("right_upper_arm", Some("right_shoulder"), r_sh),
        (
            "right_lower_arm",
            Some("right_upper_arm"),
            get(1, 1, lerp(r_sh, tip(2), 0.45)),
        ),
        (
            "right_hand",
            Some("right_lower_arm"),
            get(1, 2, lerp(r_sh, tip(2), 0.8)),
        ),
        ("left_upper_leg", Some("hips"), l_hip),
        (
            "left_lower_leg",
            Some("left_upper_leg"),
            get(2, 1, lerp(l_hip, tip(3), 0.5)),
        ),
        ("left_foot", Some("left_lower_leg"), l_ankle),
        (
            "left_toes",
            Some("left_foot"),
            lerp(l_ankle, tip(3), p.toes_at),
        ),
        ("right_upper_leg", Some("hips"), r_hip),
        (
            "right_lower_leg",
            Some("right_upper_leg"),
            get(3, 1, lerp(r_hip, tip(4), 0.5)),
        ),
        ("right_foot", Some("right_lower_leg"), r_ankle),
        (
            "right_toes",
            Some("right_foot"),
            lerp(r_ankle, tip(4), p.toes_at),
        ),
    ];
    for (name, parent, at) in [
        ("left_fingers", "left_hand", s2.fingers[0]),
        ("right_fingers", "right_hand", s2.fingers[1]),
    ] {
        if let Some(at) = at {
            named.push((name, Some(parent), at));
        }
    }
    named
}

/// The joint list of `named` (parents listed first), with canonical names and f32 positions.
fn joint_tree(named: &[NamedJoint]) -> Vec<Joint> {
    let mut joints: Vec<Joint> = Vec::with_capacity(named.len());
    for (name, parent, at) in named {
        let parent = parent.map(|pn| {
            joints
                .iter()
                .position(|j| j.name == pn)
                .expect("parents are listed first")
        });
        joints.push(Joint {
            name: name.to_string(),
            canonical: Some(name.to_string()),
            parent,
            position: at.as_vec3().to_array(),
        });
    }
    joints
}

/// Above this relative difference between a left bone's length and its right twin's the rig
/// is doubted ([`HumanoidReport::rig_doubt`]). A body's left and right bones are equally long in
/// every pose, so a large difference means a joint is misplaced: a limb's segment that stops
/// at the knee, legs merged by the envelope. Over the 67 rigs of the dev models' bind and baked
/// poses (`benches/devset/poses.py`, 2026-12-22), wrong rigs (CD-J2J above 0.06 or named
/// error above 0.08) are on the wrong side of 0.25 in 4 of 29 and right ones in 6 of 38 (0.20
/// and 0.25 separate as well as any threshold tried, 0.15–0.35).
pub const BONE_ASYMMETRY: f64 = 0.25;

/// What a doubted rig loses of its confidence: enough to put a rig of full confidence below
/// 0.5.
const RIG_DOUBT: f64 = 0.6;

/// The largest relative length difference of the left and right upper arms, forearms, thighs
/// and shins of a named skeleton, and that bone pair's name (0 and "" without them).
fn bone_asymmetry(joints: &[Joint]) -> (f64, &'static str) {
    let at = |name: &str| {
        joints
            .iter()
            .find(|j| j.name == name)
            .map(|j| v3(j.position))
    };
    let mut worst = (0.0, "");
    for (a, b, what) in [
        ("upper_arm", "lower_arm", "upper arms"),
        ("lower_arm", "hand", "forearms"),
        ("upper_leg", "lower_leg", "thighs"),
        ("lower_leg", "foot", "shins"),
    ] {
        let len =
            |side: &str| Some((at(&format!("{side}_{a}"))? - at(&format!("{side}_{b}"))?).length());
        if let (Some(l), Some(r)) = (len("left"), len("right")) {
            let d = (l - r).abs() / l.max(r).max(f64::MIN_POSITIVE);
            if d > worst.0 {
                worst = (d, what);
            }
        }
    }
    worst
}

/// Points tried along a bone by [`move_inside`].
const BONE_STEPS: usize = 20;

/// Moves every joint outside the mesh to the middle of the body ([`push_inside`]); returns the
/// names of those moved, in joint order. Each joint's test reads the whole mesh (a winding
/// number over every triangle): joints in parallel, applied in order. A push farther than the
/// joint's own bone went through a hole (an eye socket, the mouth of a head without its eyes
/// and teeth: valid_asian_m2_milit's head went 0.6 m down into the chest); such a joint goes
/// instead to the first point inside on its bone towards its parent, or stays.
fn move_inside(
    joints: &mut [Joint],
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> Vec<String> {
    let mut moved_inside = Vec::new();
    let inside: Vec<Option<[f32; 3]>> = joints
        .par_iter()
        .map(|j| {
            let q = push_inside(j.position, positions, triangles)?;
            let Some(parent) = j.parent.map(|k| v3(joints[k].position)) else {
                return Some(q);
            };
            let p = v3(j.position);
            let bone = (parent - p).length();
            if (v3(q) - p).length() <= bone {
                return Some(q);
            }
            (1..=BONE_STEPS).find_map(|k| {
                let r = lerp(p, parent, k as f64 / BONE_STEPS as f64)
                    .as_vec3()
                    .to_array();
                (super::eval::winding_number(r, positions, triangles) > 0.5).then_some(r)
            })
        })
        .collect();
    for (j, q) in joints.iter_mut().zip(inside) {
        if let Some(q) = q {
            j.position = q;
            moved_inside.push(j.name.clone());
        }
    }
    moved_inside
}

/// Moves every joint that lies outside all of the parts into the nearest one; returns the names
/// of those moved, in joint order. `part` is each vertex's part (its connected component).
/// Inside a part means a winding number of magnitude above ½ for that part's triangles alone,
/// so a part wound inside out, or a shell around the body, neither hides nor cancels another;
/// the push ([`push_inside`] on the nearest part, its faces turned outward by the sign of its
/// enclosed volume) puts the joint in the middle of that part behind its nearest surface point.
/// Where that fails (an open shell such as a hood, with no surface behind the nearest point, or
/// a push that lands outside the part) the next nearest part is tried.
pub fn move_inside_parts(
    joints: &mut [Joint],
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    part: &[u32],
) -> Vec<String> {
    let parts = part.iter().copied().max().map_or(0, |m| m as usize + 1);
    let mut by_part: Vec<Vec<[u32; 3]>> = vec![Vec::new(); parts];
    for t in triangles {
        by_part[part[t[0] as usize] as usize].push(*t);
    }
    // Each part's faces turned outward: a negative enclosed volume flips them.
    for tris in by_part.iter_mut() {
        let volume: f64 = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| v3(positions[i as usize]));
                a.dot(b.cross(c))
            })
            .sum();
        if volume < 0.0 {
            for t in tris.iter_mut() {
                t.swap(1, 2);
            }
        }
    }
    let moved: Vec<Option<[f32; 3]>> = joints
        .par_iter()
        .map(|j| {
            let inside = by_part
                .iter()
                .any(|tris| super::eval::winding_number(j.position, positions, tris).abs() > 0.5);
            if inside {
                return None;
            }
            let q = v3(j.position);
            // Parts by their distance to the joint; the nearest one the push lands inside (an
            // open shell, a hood, may have no surface behind its nearest point).
            let mut near: Vec<(f64, usize)> = by_part
                .iter()
                .enumerate()
                .filter(|(_, tris)| !tris.is_empty())
                .map(|(c, tris)| {
                    let d = tris
                        .iter()
                        .map(|t| {
                            let [a, b, cc] = t.map(|i| v3(positions[i as usize]));
                            let (s, _) = crate::geometry::closest_on_triangle(q, a, b, cc);
                            (s - q).length_squared()
                        })
                        .fold(f64::INFINITY, f64::min);
                    (d, c)
                })
                .collect();
            near.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            near.iter().find_map(|&(_, c)| {
                push_to_middle(j.position, positions, &by_part[c])
                    .filter(|&r| super::eval::winding_number(r, positions, &by_part[c]).abs() > 0.5)
            })
        })
        .collect();
    let mut names = Vec::new();
    for (j, m) in joints.iter_mut().zip(moved) {
        if let Some(q) = m {
            j.position = q;
            names.push(j.name.clone());
        }
    }
    names
}

/// The level set {field = t} on the mesh (piecewise linear): its length and length-weighted
/// centroid. Along a limb it is the cross-section loop; where the limb meets the torso its
/// length jumps.
fn contour(pos: &[[f32; 3]], tris: &[[u32; 3]], field: &[f64], t: f64) -> (f64, DVec3) {
    contours(pos, tris, field, &[t])[0]
}

/// [`contour`] at each of the ascending `levels`, in one pass over the triangles: each
/// triangle is visited only at the levels it crosses (min f < t ≤ max f), in triangle order,
/// so the sums are those of one pass per level. On a 1M-vertex mesh the 121 levels of a limb
/// took 121 passes over 2M triangles before.
fn contours(
    pos: &[[f32; 3]],
    tris: &[[u32; 3]],
    field: &[f64],
    levels: &[f64],
) -> Vec<(f64, DVec3)> {
    let mut acc = vec![(0.0, DVec3::ZERO); levels.len()];
    for tri in tris {
        let f = tri.map(|i| field[i as usize]);
        if !f.iter().all(|x| x.is_finite()) {
            continue;
        }
        let (mn, mx) = (f[0].min(f[1]).min(f[2]), f[0].max(f[1]).max(f[2]));
        let first = levels.partition_point(|&t| t <= mn);
        for (i, &t) in levels.iter().enumerate().skip(first) {
            if t > mx {
                break;
            }
            if let Some((l, m)) = crossing(pos, tri, field, t) {
                acc[i].0 += l;
                acc[i].1 += l * 0.5 * m;
            }
        }
    }
    acc.into_iter()
        .map(|(len, c)| (len, if len > 0.0 { c / len } else { DVec3::ZERO }))
        .collect()
}

/// The piece of {field = t} inside one triangle: its length and the sum of its two end points
/// (twice its midpoint), if it crosses.
fn crossing(pos: &[[f32; 3]], tri: &[u32; 3], field: &[f64], t: f64) -> Option<(f64, DVec3)> {
    let [p, q] = crossing_points(pos, tri, field, t)?;
    Some(((q - p).length(), p + q))
}

/// The two end points of the piece of {field = t} inside one triangle, if it crosses.
fn crossing_points(pos: &[[f32; 3]], tri: &[u32; 3], field: &[f64], t: f64) -> Option<[DVec3; 2]> {
    let f = tri.map(|i| field[i as usize]);
    if !f.iter().all(|x| x.is_finite()) {
        return None;
    }
    let mut pts = [DVec3::ZERO; 2];
    let mut k = 0;
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        let (fa, fb) = (f[a], f[b]);
        if (fa < t) != (fb < t) && k < 2 {
            let s = (t - fa) / (fb - fa);
            let (pa, pb) = (v3(pos[tri[a] as usize]), v3(pos[tri[b] as usize]));
            pts[k] = pa + s * (pb - pa);
            k += 1;
        }
    }
    (k == 2).then_some(pts)
}

/// The signed distance of every vertex from the plane through `origin` across the unit `axis`,
/// for the vertices whose stage-1 segment `keep` accepts (infinite, so no level crosses them,
/// for the others).
fn plane_field(
    b: &Body,
    segment: &[u32],
    origin: DVec3,
    axis: DVec3,
    keep: impl Fn(u32) -> bool,
) -> Vec<f64> {
    (0..b.n())
        .map(|v| {
            if keep(segment[v]) {
                (v3(b.positions[v]) - origin).dot(axis)
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// Of the sections `lens` (lengths by level) in `range`, the widest, and the narrowest of the
/// non-empty ones (the first of equals for the narrowest, the last for the widest).
fn widest(lens: impl Fn(usize) -> f64, range: std::ops::Range<usize>) -> Option<usize> {
    range.max_by(|&i, &j| lens(i).total_cmp(&lens(j)))
}

/// See [`widest`].
fn narrowest(lens: impl Fn(usize) -> f64, range: std::ops::Range<usize>) -> Option<usize> {
    range
        .filter(|&i| lens(i) > 0.0)
        .min_by(|&i, &j| lens(i).total_cmp(&lens(j)))
}

/// Steps (of the 120 from the wrist or ankle to the geodesic centre) the search for a limb's
/// root goes on past the centre's level. On the envelope of a crouching character of parts
/// (mannequiny's gt poses) the legs' sections grow only gradually (0.34 to 0.55 from knee to
/// centre) and the jump at the thigh's junction lies past the centre's level, so the hips fell
/// back on the stage-1 cut, at the knees. 30, 60 and 120 steps measured the same; where a
/// root is found before the centre nothing changes.
const ROOT_PAST_CENTRE: usize = 30;

/// Where a limb meets the torso, walking the level sets of the extremity's distance field from
/// `t_end` (the wrist or ankle level) outwards, in 120 steps to `t_max` (the geodesic centre's
/// level) and [`ROOT_PAST_CENTRE`] beyond: the last level before the cross-section's length
/// exceeds `jump` times the median of the limb's sections so far. Returns (level, centre of
/// that section).
fn limb_root(
    pos: &[[f32; 3]],
    tris: &[[u32; 3]],
    field: &[f64],
    t_end: f64,
    t_max: f64,
    jump: f64,
) -> Option<(f64, DVec3)> {
    let steps = 120;
    let h = (t_max - t_end) / steps as f64;
    if h <= 0.0 {
        return None;
    }
    let mut lens: Vec<f64> = Vec::new();
    let mut last = None;
    let levels: Vec<f64> = (0..=steps + ROOT_PAST_CENTRE)
        .map(|i| t_end + i as f64 * h)
        .collect();
    for (&t, (l, c)) in levels.iter().zip(contours(pos, tris, field, &levels)) {
        if l <= 0.0 {
            continue;
        }
        if lens.len() >= 5 {
            let mut sorted = lens.clone();
            sorted.sort_by(f64::total_cmp);
            let median = sorted[sorted.len() / 2];
            if l > jump * median {
                return last;
            }
        }
        lens.push(l);
        last = Some((t, c));
    }
    None
}

/// If `p` is outside the surface (winding number ≤ ½), the middle of the body behind the
/// nearest surface point: along the inward normal there, halfway to the next surface crossing.
/// `None` when `p` is already inside.
pub fn push_inside(
    p: [f32; 3],
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> Option<[f32; 3]> {
    if super::eval::winding_number(p, positions, triangles) > 0.5 {
        return None;
    }
    push_to_middle(p, positions, triangles)
}

/// [`push_inside`] for a joint already known to be outside: the middle of the body behind the
/// nearest surface point, `None` when the inward ray meets no surface.
fn push_to_middle(p: [f32; 3], positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Option<[f32; 3]> {
    let q = v3(p);
    // Nearest triangle.
    let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::ZERO);
    for t in triangles {
        let [a, b, c] = t.map(|i| v3(positions[i as usize]));
        let (s, _) = crate::geometry::closest_on_triangle(q, a, b, c);
        let dd = (s - q).length_squared();
        if dd < best.0 {
            let nrm = (b - a).cross(c - a).normalize_or_zero();
            best = (dd, s, nrm);
        }
    }
    let (_, s, nrm) = best;
    let inward = -nrm;
    let origin = s + 1e-6 * inward;
    let mut hit = f64::INFINITY;
    for t in triangles {
        let [a, b, c] = t.map(|i| v3(positions[i as usize]));
        if let Some(h) = ray_triangle(origin, inward, a, b, c) {
            if h > 1e-9 && h < hit {
                hit = h;
            }
        }
    }
    if !hit.is_finite() {
        return None;
    }
    Some((origin + 0.5 * hit * inward).as_vec3().to_array())
}

/// Möller–Trumbore: distance along `dir` to the triangle, if hit.
fn ray_triangle(o: DVec3, dir: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let pv = dir.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-18 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(e1);
    let v = dir.dot(qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(qv) * inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, position: [f32; 3]) -> Joint {
        Joint {
            name: name.into(),
            canonical: None,
            parent: None,
            position,
        }
    }

    /// A body (unit sphere, outward) inside a shell wound inside out (radius 2, like a helper
    /// garment the cleaner left inverted), and a separate part (a sphere at x = 5): a joint in
    /// the body, one between body and shell and one in the separate part stay; one outside
    /// everything, beside the separate part, is moved into it.
    #[test]
    fn joints_outside_every_part_move_into_the_nearest_and_no_part_cancels_another() {
        let (sp, sf) = crate::testing::icosphere(3);
        let (mut pos, mut tris, mut part) = (Vec::new(), Vec::new(), Vec::new());
        for (c, (scale, at, inverted)) in
            [(1.0f32, 0.0f32, false), (2.0, 0.0, true), (0.5, 5.0, false)]
                .into_iter()
                .enumerate()
        {
            let base = pos.len() as u32;
            pos.extend(
                sp.iter()
                    .map(|p| [p[0] * scale + at, p[1] * scale, p[2] * scale]),
            );
            part.extend(std::iter::repeat_n(c as u32, sp.len()));
            tris.extend(sf.iter().map(|t| {
                let t = t.map(|i| i + base);
                if inverted {
                    [t[0], t[2], t[1]]
                } else {
                    t
                }
            }));
        }
        // Summed over the parts, the inverted shell cancels the body at its centre.
        let summed = super::super::eval::winding_number([0.0; 3], &pos, &tris);
        assert!(summed.abs() < 0.5, "{summed}");
        let mut joints = vec![
            joint("in_body", [0.1, 0.2, 0.0]),
            joint("between", [1.5, 0.0, 0.0]),
            joint("in_part", [5.1, 0.0, 0.0]),
            joint("outside", [5.0, 0.8, 0.0]),
        ];
        let before: Vec<[f32; 3]> = joints.iter().map(|j| j.position).collect();
        let moved = move_inside_parts(&mut joints, &pos, &tris, &part);
        assert_eq!(moved, vec!["outside".to_string()]);
        for (j, b) in joints.iter().zip(&before).take(3) {
            assert_eq!(j.position, *b, "{}", j.name);
        }
        let q = joints[3].position;
        let r = ((q[0] - 5.0).powi(2) + q[1].powi(2) + q[2].powi(2)).sqrt();
        assert!(
            r < 0.45,
            "moved to {q:?}, {r} from the separate part's centre"
        );
    }

    /// A joint just above the top of a tall closed tube, its parent inside below it: the push
    /// from the top cap's inward normal would run to the far cap and put the joint in the
    /// middle of the tube, 5 units away on a bone of 1.1; it goes to the first point inside
    /// on its bone instead.
    #[test]
    fn a_joint_is_not_pushed_farther_than_its_bone() {
        let (pos, tris) = crate::testing::cylinder(0.5, 10.0, 16, 20, true);
        let mut joints = vec![
            joint("neck", [0.0, 9.0, 0.0]),
            joint("head", [0.0, 10.1, 0.0]),
        ];
        joints[1].parent = Some(0);
        let moved = move_inside(&mut joints, &pos, &tris);
        assert_eq!(moved, vec!["head".to_string()]);
        let y = joints[1].position[1];
        assert!(y > 9.0 && y < 10.0, "head moved to y = {y}");
        assert_eq!(joints[0].position, [0.0, 9.0, 0.0]);
    }

    /// A body of revolution about +Y: a torso (radius 0.5) up to y = 1.5, a neck (0.15) from
    /// 1.6 to 1.85 and a head (a sphere of radius 0.6 about y = 2.4) wider than the neck, with
    /// closed ends; `segment` labels HEAD above `cut_y` and TORSO below.
    fn headed_column(cut_y: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<u32>) {
        let radius = |y: f32| -> f32 {
            if y < 1.5 {
                0.5
            } else if y < 1.6 {
                0.5 - 3.5 * (y - 1.5)
            } else if y < 1.85 {
                0.15
            } else {
                (0.36 - (y - 2.4) * (y - 2.4)).max(0.0).sqrt().max(0.02)
            }
        };
        let (pos, tris) = column(radius);
        let segment = pos
            .iter()
            .map(|p| if p[1] > cut_y { HEAD } else { TORSO })
            .collect();
        (pos, tris, segment)
    }

    /// A closed surface of revolution about +Y from y = 0 to y = 3 with the given radius at
    /// each height (119 rings of 48 vertices, and a pole at each end).
    fn column(radius: impl Fn(f32) -> f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let (rings, around) = (119, 48);
        let mut pos = vec![[0.0, 0.0, 0.0]];
        for k in 1..=rings {
            let y = 3.0 * k as f32 / (rings + 1) as f32;
            let r = radius(y);
            for a in 0..around {
                let th = std::f32::consts::TAU * a as f32 / around as f32;
                pos.push([r * th.cos(), y, r * th.sin()]);
            }
        }
        pos.push([0.0, 3.0, 0.0]);
        let at = |k: u32, a: u32| 1 + k * around + a % around;
        let mut tris = Vec::new();
        for a in 0..around {
            tris.push([0, at(0, a + 1), at(0, a)]);
            for k in 0..rings - 1 {
                tris.push([at(k, a), at(k, a + 1), at(k + 1, a + 1)]);
                tris.push([at(k, a), at(k + 1, a + 1), at(k + 1, a)]);
            }
            let last = pos.len() as u32 - 1;
            tris.push([last, at(rings - 1, a), at(rings - 1, a + 1)]);
        }
        (pos, tris)
    }

    /// An arm hanging from y = 3 with its hand's tip at y = 0 (the tip's distance field is the
    /// height): a hand widest at 0.3 and a wrist from 0.6 to 0.8, narrower than the forearm,
    /// gives a wrist at the hand's side of the narrowest section; a cone widening all the way
    /// from the tip gives none.
    #[test]
    fn a_failed_arm_finds_its_wrist_at_the_constriction() {
        let arm = |y: f32| -> f32 {
            if y < 0.6 {
                0.1 + 0.2 * (std::f32::consts::PI * y / 0.6).sin()
            } else if y < 0.8 {
                0.1
            } else {
                0.1 + 0.05 * (y - 0.8)
            }
        };
        let (pos, tris) = column(arm);
        let height: Vec<f64> = pos.iter().map(|p| p[1] as f64).collect();
        let (t, c) = wrist_constriction(&pos, &tris, &height, 3.0).expect("a wrist");
        // The narrowest sections run from 0.6 to 0.8; the hand's side of them is where the
        // sections have not grown 1.3x: the level at 0.58 (levels are 3/160 apart).
        assert!((0.56..0.595).contains(&t), "wrist level {t}");
        assert!(c.x.abs() < 1e-3 && c.z.abs() < 1e-3, "on the axis: {c}");
        let (pos, tris) = column(|y| 0.05 + 0.1 * y);
        let height: Vec<f64> = pos.iter().map(|p| p[1] as f64).collect();
        assert_eq!(wrist_constriction(&pos, &tris, &height, 3.0), None);
    }

    /// Three fingers side by side (three columns) are a hand with fingers, and the finger base
    /// sits `fingers_at` of the way from the wrist's level to the tip, in the middle of them;
    /// one column (a mitten) has none.
    #[test]
    fn a_hand_with_fingers_gets_a_finger_base() {
        let (pos, tris) = column(|_| 0.1);
        let n = pos.len() as u32;
        let (mut three, mut tris3) = (Vec::new(), Vec::new());
        for (k, dx) in [-0.5f32, 0.0, 0.5].into_iter().enumerate() {
            three.extend(pos.iter().map(|p| [p[0] + dx, p[1], p[2]]));
            tris3.extend(tris.iter().map(|t| t.map(|i| i + k as u32 * n)));
        }
        let height = |p: &[[f32; 3]]| p.iter().map(|p| p[1] as f64).collect::<Vec<f64>>();
        let (t, c) = finger_base(&three, &tris3, &height(&three), 2.0, 0.5).expect("fingers");
        assert!((t - 1.0).abs() < 1e-12, "level {t}");
        assert!(
            (c - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-3,
            "centre {c}"
        );
        assert_eq!(finger_base(&pos, &tris, &height(&pos), 2.0, 0.5), None);
    }

    /// A cut halfway up a head wider than its neck moves down to the neck's base; a cut already
    /// at the neck or below it stays.
    #[test]
    fn a_cut_inside_the_head_moves_down_to_the_neck_base() {
        let arms = [
            Some(DVec3::new(0.5, 1.4, 0.0)),
            Some(DVec3::new(-0.5, 1.4, 0.0)),
        ];
        let top = DVec3::new(0.0, 3.0, 0.0);
        for (cut_y, moves) in [(2.4, true), (1.7, false), (1.55, false)] {
            let (pos, tris, mut segment) = headed_column(cut_y);
            let gps = vec![0f32; pos.len()];
            let body = Body::new(&pos, &tris, &gps, 1);
            let before = cut_centre(&body.g, &pos, &segment, HEAD, TORSO).unwrap();
            neck_constriction(&body, &mut segment, top, DVec3::Y, arms);
            let after = cut_centre(&body.g, &pos, &segment, HEAD, TORSO).unwrap();
            if moves {
                assert!(
                    (1.5..1.62).contains(&after.y),
                    "cut at {cut_y}: the neck's base is at 1.59, the cut went to {after}"
                );
            } else {
                assert!(
                    (after - before).length() < 1e-9,
                    "cut at {cut_y} should stay, went from {before} to {after}"
                );
            }
        }
    }

    /// Two columns side by side cut across their axis make two loops, one column one, a level
    /// above both none.
    #[test]
    fn a_level_set_counts_its_loops() {
        let (pos, tris, _) = headed_column(0.0);
        let n = pos.len() as u32;
        let mut two = pos.clone();
        two.extend(pos.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
        let mut tris2 = tris.clone();
        tris2.extend(tris.iter().map(|t| t.map(|i| i + n)));
        let height = |p: &[[f32; 3]]| p.iter().map(|p| p[1] as f64).collect::<Vec<f64>>();
        assert_eq!(loops(&tris, &height(&pos), 1.0), 1);
        assert_eq!(loops(&tris2, &height(&two), 1.0), 2);
        assert_eq!(loops(&tris2, &height(&two), 2.4), 2);
        assert_eq!(loops(&tris2, &height(&two), 3.5), 0);
    }
}
