//! Which of the extremity candidates are the head, the hands and the feet: every choice of
//! five candidates and their roles is scored against a humanoid prior, and the best is kept.
//!
//! The candidates are the tips the farthest-point sampling found (more than five: hair
//! strands, ears, a tail, hood strings or a weapon are tips too). The prior is intrinsic, from
//! surface distances between the tips, so it holds in any pose; the file's declared up axis,
//! when there is one, adds one extrinsic term. The terms (each 0 for an ideal humanoid):
//!
//! - **symmetry**: the two hands, and the two feet, equally far from the head (measured from
//!   the point of the head's cap that fits best, as the sampled tip of a round head may lie
//!   off its midline);
//! - **legs last**: the feet are the tips farthest from the head;
//! - **hands apart**: hand to hand at least half of foot to foot;
//! - **a spine**: in the tree the five tips span, the hands and the feet meet at different
//!   junctions (shoulders and pelvis): the quartet hands | feet has an inner edge at least a
//!   tenth of the height long (a tree metric's four-point condition);
//! - **a torso**: along the head's paths, the hands' part (at the shoulders) at least 0.15 of
//!   the height nearer the head than the feet's (at the pelvis). Unlike the spine's inner
//!   edge it does not subtract the shoulders' and hips' widths, which on a short, wide torso
//!   (q_robot) leave no inner edge at all; unlike "legs last" it holds where the arms are as
//!   long as the legs, and it tells a hand and a foot paired as "the hands" (their paths part
//!   at the chest, as the other pair's do) from the true pairs;
//! - **upright**: the head above the feet along the declared up axis (when declared);
//! - **feet lowest**: along the declared up axis, no foot above a hand (by more than a tenth
//!   of the body's extent): a file that declares up is in its rest pose, where the feet are
//!   the lowest tips (a T-posed robot with big hands has arms as long as its legs along the
//!   surface, and the intrinsic terms alone took a hand for a foot);
//! - **coverage**: no candidate left out is a long branch of its own (a real limb left out
//!   while an ear or a strand of hair was taken).

use glam::DVec3;

/// The roles found: indices into the candidate list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roles {
    /// The head.
    pub head: usize,
    /// The hands (not yet left and right).
    pub hands: [usize; 2],
    /// The feet (not yet left and right).
    pub feet: [usize; 2],
}

/// [`assign`]'s choice and its penalty (0 for an ideal humanoid; see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Assignment {
    /// The roles.
    pub roles: Roles,
    /// The summed penalty terms.
    pub penalty: f64,
}

/// Penalty weights of the prior's terms.
const W_ORDER: f64 = 2.0;
const W_GAP: f64 = 2.0;
const W_SPINE: f64 = 2.0;
const W_UPRIGHT: f64 = 2.0;
const W_LOWEST: f64 = 2.0;
/// How far (in the five tips' extent along the declared up axis) a foot may be above
/// a hand before the feet-lowest term counts: a crouch with the hands on the ground.
const LOW_SLACK: f64 = 0.1;
const W_COVERAGE: f64 = 1.0;
const W_TORSO: f64 = 2.0;
/// How much nearer the head (in heights) the hands' paths part than the feet's, at least
/// (a torso's length; a person's is about a third of the height). 0.1, 0.15 and 0.2 change no
/// right rig of the dev set's files, OBJ binds and pose runs; from 0.15 q_robot's bind as OBJ
/// (arms as long as its legs) gets its roles right.
const MIN_TORSO: f64 = 0.15;
/// The spine's inner edge, in heights, below which the split hands | feet is penalised.
const MIN_SPINE: f64 = 0.1;
/// The branch length, in heights, a left-out candidate may have (an ear, a nose, a tail tip).
const FREE_BRANCH: f64 = 0.15;

/// The best roles for `dist` (#K × #K surface distances between the candidates, K ≥ 5) at
/// `positions` (#K), with the file's declared `up` when there is one. `caps[c]` (empty, or one
/// list per candidate) holds other points near candidate `c`, each as its distances to the K
/// candidates: a candidate taken as the head is scored at whichever of its tip and those
/// points fits best (a round head's sampled tip may lie off its midline). Ties go to the first
/// choice in order (candidates in sampling order).
pub fn assign(
    dist: &[Vec<f64>],
    positions: &[DVec3],
    up: Option<DVec3>,
    caps: &[Vec<Vec<f64>>],
) -> Option<Assignment> {
    let k = dist.len();
    if k < 5 {
        return None;
    }
    let d = |a: usize, b: usize| 0.5 * (dist[a][b] + dist[b][a]);
    let mut best: Option<Assignment> = None;
    for chosen in subsets(k, 5) {
        for h in 0..5 {
            let head = chosen[h];
            let rest: Vec<usize> = (0..5).filter(|&i| i != h).map(|i| chosen[i]).collect();
            for (fa, fb) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
                let feet = [rest[fa], rest[fb]];
                let hands: Vec<usize> = (0..4)
                    .filter(|&i| i != fa && i != fb)
                    .map(|i| rest[i])
                    .collect();
                let roles = Roles {
                    head,
                    hands: [hands[0], hands[1]],
                    feet,
                };
                // The head tip itself, or the point of its cap that fits best.
                let mut penalty = self::penalty(&d, k, &chosen, roles, positions, up);
                for row in caps.get(head).into_iter().flatten() {
                    let at = |a: usize, b: usize| match (a == head, b == head) {
                        (true, true) => 0.0,
                        (true, false) => row[b],
                        (false, true) => row[a],
                        (false, false) => d(a, b),
                    };
                    penalty = penalty.min(self::penalty(&at, k, &chosen, roles, positions, up));
                }
                if best.is_none_or(|b| penalty < b.penalty) {
                    best = Some(Assignment { roles, penalty });
                }
            }
        }
    }
    best
}

/// The prior's summed penalty for `roles` (module docs).
fn penalty(
    d: &impl Fn(usize, usize) -> f64,
    k: usize,
    chosen: &[usize],
    r: Roles,
    positions: &[DVec3],
    up: Option<DVec3>,
) -> f64 {
    let Roles { head, hands, feet } = r;
    let arm = [d(head, hands[0]), d(head, hands[1])];
    let leg = [d(head, feet[0]), d(head, feet[1])];
    let height = 0.5 * (leg[0] + leg[1]);
    if height.is_nan() || height <= 0.0 {
        return f64::INFINITY;
    }
    let asym = |x: [f64; 2]| (x[0] - x[1]).abs() / (0.5 * (x[0] + x[1])).max(1e-30);
    let order = (arm[0].max(arm[1]) - leg[0].min(leg[1])).max(0.0) / height;
    let hand_gap = d(hands[0], hands[1]);
    let foot_gap = d(feet[0], feet[1]);
    let gap = (0.5 * foot_gap - hand_gap).max(0.0) / height;
    let cross = (d(hands[0], feet[0]) + d(hands[1], feet[1]))
        .min(d(hands[0], feet[1]) + d(hands[1], feet[0]));
    let spine = 0.5 * (cross - hand_gap - foot_gap) / height;
    // Where, along the head's paths, the hands' and the feet's paths part (the shoulders and
    // the pelvis), in heights from the head.
    let shoulders = 0.5 * (arm[0] + arm[1] - hand_gap) / height;
    let pelvis = 0.5 * (leg[0] + leg[1] - foot_gap) / height;
    let torso = (shoulders - pelvis + MIN_TORSO).max(0.0);
    let upright = up.map_or(0.0, |u| {
        let mid = 0.5 * (positions[feet[0]] + positions[feet[1]]);
        let c = (positions[head] - mid).normalize_or_zero().dot(u);
        (0.5 - c).max(0.0)
    });
    let lowest = up.map_or(0.0, |u| {
        let s = |i: usize| positions[i].dot(u);
        let foot_top = s(feet[0]).max(s(feet[1]));
        let hand_bottom = s(hands[0]).min(s(hands[1]));
        let tips = [head, hands[0], hands[1], feet[0], feet[1]].map(s);
        let extent = tips.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
            - tips.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let extent = extent.max(f64::MIN_POSITIVE);
        ((foot_top - hand_bottom) / extent - LOW_SLACK).max(0.0)
    });
    let coverage = (0..k)
        .filter(|c| !chosen.contains(c))
        .map(|c| {
            let mut branch = f64::INFINITY;
            for (i, &a) in chosen.iter().enumerate() {
                for &b in &chosen[i + 1..] {
                    branch = branch.min(0.5 * (d(c, a) + d(c, b) - d(a, b)));
                }
            }
            branch / height
        })
        .fold(0.0, f64::max);
    asym(arm)
        + asym(leg)
        + W_ORDER * order
        + W_GAP * gap
        + W_SPINE * (MIN_SPINE - spine).max(0.0)
        + W_TORSO * torso
        + W_UPRIGHT * upright
        + W_LOWEST * lowest
        + W_COVERAGE * (coverage - FREE_BRANCH).max(0.0)
}

/// Every `m`-element subset of `0..k`, in lexicographic order.
fn subsets(k: usize, m: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut cur: Vec<usize> = (0..m).collect();
    if m > k {
        return out;
    }
    loop {
        out.push(cur.clone());
        let Some(i) = (0..m).rev().find(|&i| cur[i] < k - m + i) else {
            return out;
        };
        cur[i] += 1;
        for j in i + 1..m {
            cur[j] = cur[j - 1] + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tips of a stick figure standing along +Y, and their distances through its tree: head
    /// 0.3 above the shoulders, arms 0.7 from the shoulders, spine 0.5, legs 0.9.
    fn figure(extra: &[(DVec3, usize, f64)]) -> (Vec<Vec<f64>>, Vec<DVec3>) {
        // Junctions: 0 shoulders (0, 1.4, 0), 1 pelvis (0, 0.9, 0).
        let junction = [DVec3::new(0.0, 1.4, 0.0), DVec3::new(0.0, 0.9, 0.0)];
        let mut tips: Vec<(DVec3, usize, f64)> = vec![
            (DVec3::new(0.0, 1.7, 0.0), 0, 0.3),
            (DVec3::new(0.7, 1.4, 0.0), 0, 0.7),
            (DVec3::new(-0.7, 1.4, 0.0), 0, 0.7),
            (DVec3::new(0.1, 0.0, 0.0), 1, 0.9),
            (DVec3::new(-0.1, 0.0, 0.0), 1, 0.9),
        ];
        tips.extend_from_slice(extra);
        let spine = (junction[0] - junction[1]).length();
        let dist = tips
            .iter()
            .map(|a| {
                tips.iter()
                    .map(|b| {
                        if std::ptr::eq(a, b) {
                            0.0
                        } else if a.1 == b.1 {
                            a.2 + b.2
                        } else {
                            a.2 + b.2 + spine
                        }
                    })
                    .collect()
            })
            .collect();
        (dist, tips.iter().map(|t| t.0).collect())
    }

    #[test]
    fn a_stick_figure_gets_its_roles() {
        let (dist, pos) = figure(&[]);
        let a = assign(&dist, &pos, None, &[]).unwrap();
        assert_eq!(a.roles.head, 0);
        let mut hands = a.roles.hands;
        hands.sort();
        let mut feet = a.roles.feet;
        feet.sort();
        assert_eq!((hands, feet), ([1, 2], [3, 4]));
        assert!(a.penalty < 1e-9, "{}", a.penalty);
    }

    #[test]
    fn a_tail_is_left_out_and_the_limbs_kept() {
        // A tail off the pelvis (0.2) and a short horn off the shoulders (0.1): the five tips
        // are still the head and the limbs.
        let (dist, pos) = figure(&[
            (DVec3::new(0.0, 0.8, -0.2), 1, 0.2),
            (DVec3::new(0.0, 1.5, 0.1), 0, 0.1),
        ]);
        let a = assign(&dist, &pos, Some(DVec3::Y), &[]).unwrap();
        assert_eq!(a.roles.head, 0);
        let (mut hands, mut feet) = (a.roles.hands, a.roles.feet);
        hands.sort();
        feet.sort();
        assert_eq!((hands, feet), ([1, 2], [3, 4]));
    }

    #[test]
    fn standing_upside_down_against_the_declared_up_axis_is_penalised() {
        let (dist, pos) = figure(&[]);
        let flipped: Vec<DVec3> = pos.iter().map(|p| DVec3::new(p.x, -p.y, p.z)).collect();
        let d = |a: usize, b: usize| dist[a][b];
        let roles = Roles {
            head: 0,
            hands: [1, 2],
            feet: [3, 4],
        };
        let chosen = [0, 1, 2, 3, 4];
        let upright = penalty(&d, 5, &chosen, roles, &pos, Some(DVec3::Y));
        let flipped = penalty(&d, 5, &chosen, roles, &flipped, Some(DVec3::Y));
        assert!(upright < 1e-9, "{upright}");
        // cos = −1: 2 × (0.5 + 1); and the feet, now at the top, 1.4 of the 1.7 extent above
        // the hands, less the slack, twice.
        let lowest = 2.0 * (1.4 / 1.7 - LOW_SLACK);
        assert!((flipped - 3.0 - lowest).abs() < 1e-9, "{flipped}");
    }

    /// A T-posed figure whose arms are as long as its legs along the surface: the intrinsic
    /// terms cannot tell a hand from a foot, the declared up axis can.
    #[test]
    fn with_a_declared_up_a_hand_is_not_taken_for_a_foot() {
        let (dist, pos) = figure(&[]);
        let d = |a: usize, b: usize| dist[a][b];
        let chosen = [0, 1, 2, 3, 4];
        let right = Roles {
            head: 0,
            hands: [1, 2],
            feet: [3, 4],
        };
        let swapped = Roles {
            head: 0,
            hands: [1, 3],
            feet: [2, 4],
        };
        let p = |r: Roles, up| penalty(&d, 5, &chosen, r, &pos, up);
        assert!(p(right, Some(DVec3::Y)) < 1e-9);
        // The hand at 1.4 taken for a foot while a foot at 0 is a hand: 1.4 of the 1.7
        // extent, less the slack, twice.
        let lowest = 2.0 * (1.4 / 1.7 - LOW_SLACK);
        assert!(
            (p(swapped, Some(DVec3::Y)) - p(swapped, None) - lowest).abs() < 1e-9,
            "{} {}",
            p(swapped, Some(DVec3::Y)),
            p(swapped, None)
        );
    }

    /// A round head's sampled tip off the midline: 0.2 nearer one hand than the other (arms
    /// 0.9 and 1.1). Scored at that tip the symmetry term costs 0.2; a point of its cap on the midline is as far
    /// from both hands, and the figure scores as the ideal one.
    #[test]
    fn a_round_heads_tip_is_scored_at_the_point_of_its_cap_that_fits() {
        let (mut dist, pos) = figure(&[]);
        for (hand, by) in [(1, -0.1), (2, 0.1)] {
            dist[0][hand] += by;
            dist[hand][0] += by;
        }
        let tip = assign(&dist, &pos, None, &[]).unwrap();
        assert_eq!(tip.roles.head, 0);
        assert!((tip.penalty - 0.2).abs() < 1e-9, "{}", tip.penalty);
        let (ideal, _) = figure(&[]);
        let mut caps = vec![Vec::new(); 5];
        caps[0] = vec![dist[0].clone(), ideal[0].clone()];
        let cap = assign(&dist, &pos, None, &caps).unwrap();
        assert_eq!(cap.roles, tip.roles);
        assert!(cap.penalty < 1e-12, "{}", cap.penalty);
    }

    #[test]
    fn subsets_are_all_there() {
        assert_eq!(subsets(8, 5).len(), 56);
        assert_eq!(subsets(5, 5), vec![vec![0, 1, 2, 3, 4]]);
        assert!(subsets(4, 5).is_empty());
    }
}
