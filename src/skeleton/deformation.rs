//! The deformation error of predicted weights (`autorig eval`, issue 19): the reference mesh
//! posed with the reference's own poses (the gt files' `poses`) through the predicted weights,
//! against the same mesh posed with the artist's weights (the stored posed vertices): mean and
//! largest vertex distance, divided by the normalising length (RigNet's avg/max distance).
//!
//! The gt files store each pose's vertices and joint positions, not its joint transforms, so
//! the transforms are recovered from the artist's weights. The pose is linear blend skinning,
//! y_i = Σ_j w_ij (A_j x_i + t_j), linear in the (A_j, t_j): one least-squares fit over every
//! vertex (a 4J × 4J system shared by the three coordinates) gives them, with a faint pull
//! towards "the joint moved to its posed position without turning" so that a joint the
//! vertices do not pin down (unweighted, or weighted on a plane) is still defined.
//! [`Deformation::fit_residual_max`] says how far the artist's own weights through the fitted
//! transforms land from the stored vertices (≈ 0 when the stored pose is LBS of them).
//!
//! Vertices correspond as for the skinning scores (each reference vertex takes its nearest
//! predicted vertex's weights, applied at the reference vertex). Predicted joints pair with
//! reference joints by name, else by canonical name; the error is given only when every
//! predicted joint that carries weight has a partner.

use super::eval::{Rig, Weights};
use super::Skeleton;

/// One pose of a reference rig.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pose {
    /// The clip it comes from.
    pub clip: String,
    /// Seconds into the clip.
    pub time: f64,
    /// The posed mesh, in the bind mesh's vertex order.
    pub vertices: Vec<[f32; 3]>,
    /// The posed joint positions, in the skeleton's joint order (empty when not given).
    pub joints: Vec<[f32; 3]>,
}

/// The deformation error in one pose.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PoseError {
    /// The pose's clip.
    pub clip: String,
    /// Seconds into the clip.
    pub time: f64,
    /// Mean vertex distance / normalising length.
    pub mean: f64,
    /// Largest vertex distance / normalising length.
    pub max: f64,
}

/// The deformation error over the reference's poses.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Deformation {
    /// How predicted joints were paired with the reference's: `"name"` (the same joint names,
    /// a rig made with `--skeleton`) or `"name or canonical name"`.
    pub matched_by: String,
    /// Poses compared.
    pub poses: usize,
    /// Reference vertices per pose.
    pub vertices: usize,
    /// Mean over poses and vertices of |ours − artist's| / normalising length.
    pub mean: f64,
    /// Largest |ours − artist's| / normalising length over poses and vertices.
    pub max: f64,
    /// Largest distance of the artist's weights through the fitted joint transforms from the
    /// stored posed vertices, / normalising length: how well the transforms were recovered.
    pub fit_residual_max: f64,
    /// Per pose.
    pub per_pose: Vec<PoseError>,
}

/// An affine joint transform x ↦ A x + t, as the rows of [A | t].
type Affine = [[f64; 4]; 3];

/// The deformation error of `pred`'s weights against `reference`'s poses (see the module
/// docs), or why there is none. `near` gives each reference vertex's predicted vertex; `dim` is
/// the normalising length; `by_name` says the two skeletons have the same joint names.
pub fn deformation(
    pred: &Rig,
    reference: &Rig,
    near: &[usize],
    dim: f64,
    by_name: bool,
) -> Result<Deformation, String> {
    if reference.poses.is_empty() {
        return Err("the reference has no poses".into());
    }
    let (Some(pw), Some(rw), Some((rv, _))) = (&pred.weights, &reference.weights, &reference.mesh)
    else {
        return Err("a rig without weights or mesh".into());
    };
    let map = joint_map(&pred.skeleton, &reference.skeleton, by_name);
    check_coverage(&pred.skeleton, &map, near.iter().map(|&p| &pw[p][..]))?;
    let (lo, hi) = crate::mesh::bounding_box(rv);
    let centre: [f64; 3] = std::array::from_fn(|c| 0.5 * (lo[c] as f64 + hi[c] as f64));
    let s = (0..3)
        .map(|c| (hi[c] - lo[c]) as f64)
        .fold(0.0, f64::max)
        .max(1e-30);
    let unit = |p: [f32; 3]| -> [f64; 3] { std::array::from_fn(|c| (p[c] as f64 - centre[c]) / s) };
    let x: Vec<[f64; 3]> = rv.iter().map(|&p| unit(p)).collect();
    let norm = s / if dim > 0.0 { dim } else { 1.0 };
    let bind = &reference.skeleton.joints;
    let fit = PoseFit::new(&x, rw, bind.len())?;
    let (mut total, mut worst, mut fit_worst) = (0.0, 0f64, 0f64);
    let mut per_pose = Vec::with_capacity(reference.poses.len());
    for pose in &reference.poses {
        let y: Vec<[f64; 3]> = pose.vertices.iter().map(|&p| unit(p)).collect();
        let moved: Vec<[f64; 3]> = (0..bind.len())
            .map(|j| match pose.joints.get(j) {
                Some(q) => std::array::from_fn(|c| (q[c] - bind[j].position[c]) as f64 / s),
                None => [0.0; 3],
            })
            .collect();
        let t = fit.transforms(&y, &moved);
        let (mut sum, mut max) = (0.0, 0f64);
        for (r, &p) in near.iter().enumerate() {
            let ours = blend(&t, x[r], pw[p].iter().map(|&(j, w)| (map[j as usize], w)));
            let art = blend(&t, x[r], rw[r].iter().map(|&(j, w)| (Some(j as usize), w)));
            let e = distance(ours, y[r]) * norm;
            sum += e;
            max = max.max(e);
            fit_worst = fit_worst.max(distance(art, y[r]) * norm);
        }
        total += sum;
        worst = worst.max(max);
        per_pose.push(PoseError {
            clip: pose.clip.clone(),
            time: pose.time,
            mean: sum / near.len().max(1) as f64,
            max,
        });
    }
    Ok(Deformation {
        matched_by: if by_name {
            "name"
        } else {
            "name or canonical name"
        }
        .into(),
        poses: reference.poses.len(),
        vertices: near.len(),
        mean: total / (near.len() * reference.poses.len()).max(1) as f64,
        max: worst,
        fit_residual_max: fit_worst,
        per_pose,
    })
}

/// For each predicted joint, the reference joint of the same name, else (unless `by_name`) the
/// one of the same canonical name.
fn joint_map(pred: &Skeleton, reference: &Skeleton, by_name: bool) -> Vec<Option<usize>> {
    let rj = &reference.joints;
    pred.joints
        .iter()
        .map(|j| {
            rj.iter().position(|r| r.name == j.name).or_else(|| {
                let c = j.canonical.as_deref().filter(|_| !by_name)?;
                rj.iter().position(|r| r.canonical.as_deref() == Some(c))
            })
        })
        .collect()
}

/// Fails, naming them, when predicted joints that carry weight in `rows` have no partner.
fn check_coverage<'a>(
    pred: &Skeleton,
    map: &[Option<usize>],
    rows: impl Iterator<Item = &'a [(u32, f32)]>,
) -> Result<(), String> {
    let mut missing = vec![false; map.len()];
    for row in rows {
        for &(j, w) in row {
            if w > 0.0 && map[j as usize].is_none() {
                missing[j as usize] = true;
            }
        }
    }
    let names: Vec<&str> = (0..map.len())
        .filter(|&j| missing[j])
        .map(|j| pred.joints[j].name.as_str())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    let more = match names.len() {
        n if n > 5 => format!(" and {} more", n - 5),
        _ => String::new(),
    };
    Err(format!(
        "{} weighted joint(s) of the prediction have no reference joint of the same name or \
         canonical name ({}{more})",
        names.len(),
        names[..names.len().min(5)].join(", ")
    ))
}

/// Σ w T_j(x) / Σ w over the `(joint, weight)` pairs (a joint of `None` is skipped); `x` itself
/// when no weight is left.
fn blend(t: &[Affine], x: [f64; 3], pairs: impl Iterator<Item = (Option<usize>, f32)>) -> [f64; 3] {
    let (mut out, mut total) = ([0.0; 3], 0.0);
    for (j, w) in pairs {
        let Some(m) = j.and_then(|j| t.get(j)) else {
            continue;
        };
        let w = w as f64;
        for c in 0..3 {
            out[c] += w * (m[c][0] * x[0] + m[c][1] * x[1] + m[c][2] * x[2] + m[c][3]);
        }
        total += w;
    }
    if total > 0.0 {
        out.map(|v| v / total)
    } else {
        x
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt()
}

/// Most artist-weighted joints the pose fit takes (its normal matrix is 4J × 4J, dense).
pub const MAX_FITTED_JOINTS: usize = 512;

/// The least-squares fit of one reference's pose transforms, y_i ≈ Σ_j w_ij (A_j x_i + t_j) over
/// its vertices (`x` bind, the artist's weights), with a proximal pull λ‖(A_j, t_j) − prior‖²
/// (λ a millionth of the normal matrix's mean diagonal) repeated (up to [`PROXIMAL_STEPS`]
/// times) from the prior (I, the joint's displacement), each step's answer the next one's prior: directions
/// the vertices determine converge to the least-squares fit (the pull's bias shrinks by
/// λ/(σ + λ) a step), directions they do not keep the first prior. The normal matrix depends on
/// the bind pose only, so it is factored once for every pose. Joints without artist weight are
/// not fitted: they keep the prior.
struct PoseFit<'a> {
    x: &'a [[f64; 3]],
    weights: &'a Weights,
    /// Per joint, its unknowns' block in the system (`None`: not weighted, not fitted).
    slot: Vec<Option<usize>>,
    /// The Cholesky factor of the normal matrix plus λ I (n × n, row-major, lower triangle).
    l: Vec<f64>,
    n: usize,
    lambda: f64,
}

impl<'a> PoseFit<'a> {
    /// The factored system for the bind vertices `x` and the artist's `weights` over `nj`
    /// joints, or why not (too many weighted joints).
    fn new(x: &'a [[f64; 3]], weights: &'a Weights, nj: usize) -> Result<Self, String> {
        let mut slot = vec![None; nj];
        let mut fitted = 0;
        for &(j, _) in weights.iter().flatten().filter(|p| p.1 != 0.0) {
            if let Some(s @ None) = slot.get_mut(j as usize) {
                *s = Some(fitted);
                fitted += 1;
            }
        }
        if fitted > MAX_FITTED_JOINTS {
            return Err(format!(
                "the reference has {fitted} weighted joints; fitting its pose transforms takes at \
                 most {MAX_FITTED_JOINTS}"
            ));
        }
        let n = 4 * fitted;
        let mut fit = PoseFit {
            x,
            weights,
            slot,
            l: vec![0.0; n * n],
            n,
            lambda: 0.0,
        };
        let mut phi = Vec::new();
        for i in 0..x.len() {
            fit.design_row(i, &mut phi);
            for &(p, u) in &phi {
                for &(q, v) in &phi {
                    fit.l[p * n + q] += u * v;
                }
            }
        }
        let trace: f64 = (0..n).map(|i| fit.l[i * n + i]).sum();
        fit.lambda = (1e-6 * trace / n.max(1) as f64).max(1e-12);
        for p in 0..n {
            fit.l[p * n + p] += fit.lambda;
        }
        cholesky_factor(&mut fit.l, n);
        Ok(fit)
    }

    /// Vertex `i`'s row of the design matrix, as (unknown, value) pairs, into `phi`.
    fn design_row(&self, i: usize, phi: &mut Vec<(usize, f64)>) {
        phi.clear();
        let xi = self.x[i];
        let h = [xi[0], xi[1], xi[2], 1.0];
        for &(j, w) in self.weights[i].iter().filter(|p| p.1 != 0.0) {
            if let Some(Some(s)) = self.slot.get(j as usize) {
                phi.extend((0..4).map(|k| (4 * s + k, w as f64 * h[k])));
            }
        }
    }

    /// The transforms of the pose whose vertices are `y`, every joint's prior translation
    /// `moved`.
    fn transforms(&self, y: &[[f64; 3]], moved: &[[f64; 3]]) -> Vec<Affine> {
        let n = self.n;
        let prior = |j: usize| -> Affine {
            std::array::from_fn(|c| {
                std::array::from_fn(|k| {
                    if k == 3 {
                        moved[j][c]
                    } else {
                        (k == c) as u8 as f64
                    }
                })
            })
        };
        let mut b = vec![[0.0; 3]; n];
        let mut phi = Vec::new();
        for (i, yi) in y.iter().enumerate() {
            self.design_row(i, &mut phi);
            for &(p, u) in &phi {
                for c in 0..3 {
                    b[p][c] += u * yi[c];
                }
            }
        }
        let mut sol = vec![[0.0; 3]; n];
        for (j, s) in self.slot.iter().enumerate() {
            if let Some(s) = s {
                let m = prior(j);
                for k in 0..4 {
                    sol[4 * s + k] = std::array::from_fn(|c| m[c][k]);
                }
            }
        }
        for _ in 0..PROXIMAL_STEPS {
            let mut rhs: Vec<[f64; 3]> = (0..n)
                .map(|p| std::array::from_fn(|c| b[p][c] + self.lambda * sol[p][c]))
                .collect();
            cholesky_solve(&self.l, &mut rhs, n);
            let change = (0..n)
                .flat_map(|p| (0..3).map(move |c| (p, c)))
                .map(|(p, c)| (rhs[p][c] - sol[p][c]).abs())
                .fold(0.0, f64::max);
            sol = rhs;
            if change < PROXIMAL_TOLERANCE {
                break;
            }
        }
        (0..moved.len())
            .map(|j| match self.slot[j] {
                Some(s) => std::array::from_fn(|c| std::array::from_fn(|k| sol[4 * s + k][c])),
                None => prior(j),
            })
            .collect()
    }
}

/// Most proximal steps of [`PoseFit`]: the steps stop once no unknown moves by more than
/// [`PROXIMAL_TOLERANCE`] (in units of the bounding box). Four steps left the fit 1e-3 of the
/// box off the Quaternius poses (weakly pinned joints still half-way to the prior); at this
/// tolerance every dev-set pose is reproduced to < 1e-6.
const PROXIMAL_STEPS: usize = 200;

/// See [`PROXIMAL_STEPS`].
const PROXIMAL_TOLERANCE: f64 = 1e-10;

/// Overwrites the lower triangle of `a` (n × n symmetric positive definite, row-major) with
/// its Cholesky factor L.
fn cholesky_factor(a: &mut [f64], n: usize) {
    for j in 0..n {
        let d = (a[j * n + j] - (0..j).map(|k| a[j * n + k].powi(2)).sum::<f64>()).max(1e-300);
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let s: f64 = (0..j).map(|k| a[i * n + k] * a[j * n + k]).sum();
            a[i * n + j] = (a[i * n + j] - s) / d;
        }
    }
}

/// Solves L Lᵀ x = `b` in place (`l` from [`cholesky_factor`]), in a fixed order.
fn cholesky_solve(l: &[f64], b: &mut [[f64; 3]], n: usize) {
    for i in 0..n {
        let mut s = [0.0; 3];
        for k in 0..i {
            let f = l[i * n + k];
            s = std::array::from_fn(|c| s[c] + f * b[k][c]);
        }
        b[i] = std::array::from_fn(|c| (b[i][c] - s[c]) / l[i * n + i]);
    }
    for i in (0..n).rev() {
        let mut s = [0.0; 3];
        for k in i + 1..n {
            let f = l[k * n + i];
            s = std::array::from_fn(|c| s[c] + f * b[k][c]);
        }
        b[i] = std::array::from_fn(|c| (b[i][c] - s[c]) / l[i * n + i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn joint(name: &str, canonical: &str, parent: Option<usize>, p: [f32; 3]) -> Joint {
        Joint {
            name: name.into(),
            canonical: Some(canonical.into()),
            parent,
            position: p,
        }
    }

    /// Four non-coplanar offsets, each 0.5 from the z axis through its joint.
    const OFFSETS: [[f32; 3]; 4] = [
        [0.5, 0.0, 0.0],
        [0.0, 0.5, 0.0],
        [-0.5, 0.0, 0.5],
        [0.0, -0.5, -0.5],
    ];

    /// Two joints (hips at the origin, spine at x = 2), four vertices rigidly on each; the
    /// bounding box is 3 long. `pose` maps a vertex near the spine to its posed place (the
    /// hips stay); the pose's joints say the spine did not move, so the fit's pull is towards
    /// the identity.
    fn reference(pose: impl Fn([f32; 3]) -> [f32; 3]) -> Rig {
        let near_hips = OFFSETS.to_vec();
        let near_spine: Vec<[f32; 3]> = OFFSETS.iter().map(|d| [2.0 + d[0], d[1], d[2]]).collect();
        let vertices: Vec<[f32; 3]> = near_hips.iter().chain(&near_spine).copied().collect();
        let posed = near_hips
            .iter()
            .copied()
            .chain(near_spine.iter().map(|&v| pose(v)))
            .collect();
        Rig {
            skeleton: Skeleton {
                joints: vec![
                    joint("Hips", "hips", None, [0.0; 3]),
                    joint("Spine", "spine", Some(0), [2.0, 0.0, 0.0]),
                ],
            },
            weights: Some((0..8).map(|v| vec![((v >= 4) as u32, 1.0)]).collect()),
            mesh: Some((vertices, vec![[0, 1, 2]])),
            bbox_max_dim: Some(3.0),
            poses: vec![Pose {
                clip: "turn".into(),
                time: 0.0,
                vertices: posed,
                joints: vec![[0.0; 3], [2.0, 0.0, 0.0]],
            }],
        }
    }

    /// A half turn about the z axis through the spine moves each of its vertices by 1 (twice
    /// its 0.5 from the axis); the vertices near the hips do not move. Weights all on the hips
    /// leave the spine's four vertices 1 away and the hips' 0: mean 4 · 1 / 8 / 3 = 1/6, max
    /// 1/3. The artist's own weights give 0, though the fit's pull pointed at the identity.
    #[test]
    fn a_half_turn_with_the_wrong_bone_moves_each_vertex_by_its_known_distance() {
        let r = reference(|v| [4.0 - v[0], -v[1], v[2]]);
        let near: Vec<usize> = (0..8).collect();
        let own = deformation(&r, &r, &near, 3.0, true).unwrap();
        assert!(own.mean < 1e-9 && own.max < 1e-9, "{own:?}");
        assert!(own.fit_residual_max < 1e-9, "{own:?}");
        let mut pred = r.clone();
        pred.weights = Some(vec![vec![(0, 1.0)]; 8]);
        let d = deformation(&pred, &r, &near, 3.0, true).unwrap();
        assert!((d.mean - 1.0 / 6.0).abs() < 1e-9, "{d:?}");
        assert!((d.max - 1.0 / 3.0).abs() < 1e-9, "{d:?}");
        assert_eq!((d.poses, d.vertices, d.per_pose.len()), (1, 8, 1));
    }

    /// The spine's vertices lifted by 1 in z. Weights swapped (the hips' vertices on the spine,
    /// the spine's on the hips) move every vertex by 1 from where the artist's put it: mean and
    /// max 1/3. The predicted joints have other names and the same canonical names; a weighted
    /// joint with neither has no deformation error, and the reason names it.
    #[test]
    fn swapped_weights_under_a_lift_and_joints_paired_by_canonical_name() {
        let r = reference(|v| [v[0], v[1], v[2] + 1.0]);
        let mut pred = r.clone();
        for (j, name) in pred.skeleton.joints.iter_mut().zip(["pelvis", "back"]) {
            j.name = name.into();
        }
        pred.weights = Some((0..8).map(|v| vec![((v < 4) as u32, 1.0)]).collect());
        let near: Vec<usize> = (0..8).collect();
        let d = deformation(&pred, &r, &near, 3.0, false).unwrap();
        assert!((d.mean - 1.0 / 3.0).abs() < 1e-9, "{d:?}");
        assert!((d.max - 1.0 / 3.0).abs() < 1e-9, "{d:?}");
        assert_eq!(d.matched_by, "name or canonical name");
        pred.skeleton.joints[1].canonical = Some("chest".into());
        let e = deformation(&pred, &r, &near, 3.0, false).unwrap_err();
        assert!(e.contains("back"), "{e}");
        let mut still = r.clone();
        still.poses.clear();
        let e = deformation(&r, &still, &near, 3.0, true).unwrap_err();
        assert!(e.contains("no poses"), "{e}");
    }
}
