//! Bone-heat skinning weights (Baran & Popović 2007, "Automatic Rigging and Animation of 3D
//! Characters").
//!
//! For every joint j, the weights w_j solve the heat equilibrium
//!
//! ```text
//!     (L + M H) w_j = M H p_j
//! ```
//!
//! on the whole cleaned mesh: L the cotangent stiffness (#V × #V, positive semi-definite), M the
//! lumped mass (area per vertex), H_ii = c/d_i² with d_i the *facing distance* from vertex i to
//! its nearest bone, and p_j,i = 1 when that bone is j's (shared equally between bones at the
//! same distance). This is the paper's (−Δ + H) w = H p with Δ = M⁻¹L, multiplied by M to keep
//! the matrix symmetric; both terms are dimensionless, so the weights do not depend on the
//! mesh's scale.
//!
//! A joint's bone is the set of segments from it to its children, except a hand's: where the
//! children are fingers (`finger_fan`), one segment to the finger that best continues the
//! arm, as an armature's hand bone runs; a leaf joint (hand, head,
//! toes) gets a segment continuing its parent's direction to where that ray leaves the body
//! (half the parent bone's length if it never does), so the hand's vertices follow the hand
//! joint, not the forearm, and the whole head follows the head. That ray often stops short,
//! at an inner surface or the back of curled fingers, so each leaf's bone is then re-aimed at
//! the vertices nearest it (`aim_leaves`). A leaf joint outside the body marks where its
//! parent's bone ends and gets no bone of its own. Eyes (a mirrored pair of leaf
//! children, `eyes`) are the exception: an eye's bone is a point at its joint, and where the
//! joint sits alone inside a separate part (an eyeball) that part takes the eye alone and no
//! other vertex does (`eye_parts`). The head keeps its segments to the eyes, which hold the
//! face and mouth in front of a head joint at the neck.
//!
//! A root's segment mostly outside the body — the surface's generalized winding number ≤ ½ at
//! most of its sample points — is left out: an armature root on the floor whose bone runs up
//! between the legs to the pelvis is not a bone of the body, and the inner legs, which see it
//! through the gap, took its weights (m2m_sintel with its artist skeleton: the strongest bone
//! on the artist's body part for 88.5 % of the vertices with it, 94.1 % without).
//!
//! Facing distance (the idea of Blender's `heat_source_distance`): the Euclidean distance to a
//! bone divided by ½(1.001 + cos θ), θ between the vertex's outward normal and the direction
//! from the bone to the vertex. A bone behind the surface — the other leg seen from the inner
//! thigh, the torso seen from the inside of an arm — is up to 2 000 times farther, so no
//! visibility test decides which bone a vertex takes, and every vertex has heat: folds
//! (eyelids, between fingers), islands with no bone inside and scanned debris included, so the
//! system is positive definite. Normals are turned outward per connected component (by the
//! sign of its volume), so an inside-out part does not invert the rule. Measured with the
//! artist skeletons on the 15 dev models (L1 to the artist weights, mean): 0.499 with the
//! earlier rule (nearest bone *visible* by a ray cast, c = 2), 0.387 with the facing distance
//! (c = 4); the facing distance restricted to visible bones measured 0.429, so the ray cast now
//! only counts the vertices that do not see their bone (`unseen_vertices`,
//! `unseen_components`, for the report): the segment to the bone's nearest point is cast
//! against the vertex's own component through a BVH (`obvhs`). A vertex whose solved weights
//! all fall below the cut gets weight 1 on its nearest bone (`zero_vertices`).
//!
//! CPU path: one faer sparse Cholesky factorisation of L + MH, then one solve per joint (the
//! columns split across threads).
//!
//! Output: weights below 0.025 dropped and those up to 0.05 faded in (Blender's limits), the
//! `max_influences` (4) largest per vertex kept less the fifth's weight (so the cut is
//! continuous: two bones tied at the cut, mirrored ones at a midline vertex, do not make the
//! GPU's and the CPU's weights differ by the tied weight), renormalised to sum to 1.

use crate::linalg::pcg as gpu;
pub mod held;
pub mod transfer;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::linalg::cholesky::Cholesky;
use crate::linalg::Csr;
use crate::skeleton::Skeleton;
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// Parameters of [`bone_heat`].
#[derive(Clone, Debug)]
pub struct SkinParams {
    /// Influences kept per vertex (glTF's JOINTS_0/WEIGHTS_0 hold 4).
    pub max_influences: usize,
    /// The heat constant c of H = c/d², d the facing distance. Baran & Popović use c = 1 with
    /// Meyer's Laplacian (ours). Measured with `--skeleton` over the 15 dev models, mean L1 to
    /// the artist weights, c = 2 / 3 / 4 / 5 / 6: 0.418 / 0.395 / 0.387 / 0.391 / 0.396, and
    /// leave-one-out over the models picks 4 in every fold.
    pub heat: f64,
    /// Solved weights below this are dropped ...
    pub drop_below: f64,
    /// ... and those up to this fade in linearly (Blender's limits, 0.025 and 0.05).
    pub fade_below: f64,
    /// Keep the linear system in the result (for `rig --skin-system`, the peer benchmarks).
    pub keep_system: bool,
    /// The GPU solve's stopping rule.
    pub pcg: gpu::PcgParams,
}

impl Default for SkinParams {
    fn default() -> Self {
        SkinParams {
            max_influences: 4,
            heat: 4.0,
            drop_below: 0.025,
            fade_below: 0.05,
            keep_system: false,
            pcg: Default::default(),
        }
    }
}

/// One segment of a joint's bone.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    /// The joint whose weights this segment attracts.
    pub joint: usize,
    /// End points, in the mesh's space.
    pub a: DVec3,
    /// Second end point.
    pub b: DVec3,
    /// An eye's bone (one of two mirrored leaf children of a joint): a point at the joint,
    /// which attracts only the vertices of the separate part it sits in alone (an eyeball)
    /// where there is one.
    pub eye: bool,
}

/// The bone segments of a skeleton (see the module docs). `exit(origin, direction)` is the
/// distance along the unit `direction` at which a ray from `origin` leaves the mesh, if it does.
pub fn segments(skeleton: &Skeleton, exit: impl Fn(DVec3, DVec3) -> Option<f64>) -> Vec<Segment> {
    let js = &skeleton.joints;
    let p = |i: usize| DVec3::from(js[i].position.map(f64::from));
    let mut kids: Vec<Vec<usize>> = vec![Vec::new(); js.len()];
    for (c, j) in js.iter().enumerate() {
        if let Some(q) = j.parent {
            kids[q].push(c);
        }
    }
    let eye = eyes(skeleton, &kids);
    let mut out = Vec::new();
    for i in 0..js.len() {
        if eye[i] {
            out.push(Segment {
                joint: i,
                a: p(i),
                b: p(i),
                eye: true,
            });
            continue;
        }
        let one;
        let children: &[usize] = match finger_fan(skeleton, &kids, i) {
            Some(best) => {
                one = [best];
                &one
            }
            None => &kids[i],
        };
        let mut any = false;
        for &c in children {
            if (p(c) - p(i)).length() > 0.0 {
                out.push(Segment {
                    joint: i,
                    a: p(i),
                    b: p(c),
                    eye: false,
                });
                any = true;
            }
        }
        if !any {
            // A leaf (or a joint whose children all sit on it): continue the parent's direction
            // to where that ray leaves the body (the crown, the finger tips, the toe tips), or
            // for half the parent bone where it does not.
            let tail = match js[i].parent {
                Some(q) if (p(i) - p(q)).length() > 0.0 => {
                    let dir = (p(i) - p(q)).normalize();
                    let len = exit(p(i), dir).unwrap_or(0.5 * (p(i) - p(q)).length());
                    p(i) + len * dir
                }
                _ => p(i),
            };
            out.push(Segment {
                joint: i,
                a: p(i),
                b: tail,
                eye: false,
            });
        }
    }
    out
}

/// Which joints are eyes: two leaf children of one joint that mirror each other, as far (within
/// 5 %) from that joint and from its parent, and apart. A leaf's bone otherwise continues its
/// parent's direction out of the body: from a head joint at the neck through an eye, that runs
/// up through the skull (anime_boy's eye bones took 5 300 of its head's vertices), and a
/// head's bone to its eyes ties with them at every face vertex nearest the eye. Artists weight
/// an eye bone with the eyeball alone, or nothing where the eyes are painted on. Clavicles and
/// thighs are mirrored children too, but not leaves; a hand and a foot are leaves of different
/// parents. `kids[k]` lists joint k's children.
fn eyes(skeleton: &Skeleton, kids: &[Vec<usize>]) -> Vec<bool> {
    let js = &skeleton.joints;
    let p = |k: usize| DVec3::from(js[k].position.map(f64::from));
    let near = |x: f64, y: f64| (x - y).abs() <= 0.05 * x.max(y);
    let mut eye = vec![false; js.len()];
    for (i, k) in kids.iter().enumerate() {
        let leaves: Vec<usize> = k.iter().copied().filter(|&c| kids[c].is_empty()).collect();
        for (a, &x) in leaves.iter().enumerate() {
            for &y in &leaves[a + 1..] {
                let (dx, dy) = ((p(x) - p(i)).length(), (p(y) - p(i)).length());
                let apart = (p(x) - p(y)).length();
                let from_parent = match js[i].parent {
                    Some(q) => near((p(x) - p(q)).length(), (p(y) - p(q)).length()),
                    None => true,
                };
                if dx > 0.0 && near(dx, dy) && from_parent && apart > 0.05 * dx.max(dy) {
                    eye[x] = true;
                    eye[y] = true;
                }
            }
        }
    }
    eye
}

/// Where joint `i`'s children are a hand's fingers, the one child its bone runs to, as an
/// armature's hand bone does (Blender's, and the Mesh2Motion rigs made with it): the child
/// that best continues the parent's direction. The palm's edges then take the finger roots'
/// bones, not the hand's. Fingers: two or more children that each start an unbranched chain
/// of two or more joints, and either four or more of them, or each chain (from `i` to its
/// leaf) shorter than `i`'s own bone. A chest's neck and arms, of which every chain is longer
/// than the chest's bone, and a head's eyes (leaves) are not fingers. Measured with the artist
/// skeletons on the 15 dev models (mean L1 0.384 → 0.367; BENCHMARKS.md, 2026-12-21).
/// `kids[k]` lists joint k's children.
fn finger_fan(skeleton: &Skeleton, kids: &[Vec<usize>], i: usize) -> Option<usize> {
    let js = &skeleton.joints;
    let p = |k: usize| DVec3::from(js[k].position.map(f64::from));
    let q = js[i].parent?;
    let bone = (p(i) - p(q)).length();
    if bone <= 0.0 {
        return None;
    }
    let up = (p(i) - p(q)) / bone;
    let fingers: Vec<usize> = kids[i]
        .iter()
        .copied()
        .filter(|&c| (p(c) - p(i)).length() > 0.0)
        .collect();
    if fingers.len() < 2 {
        return None;
    }
    // Each finger's chain length from i, or None where it branches or is a single joint.
    let chain = |c: usize| -> Option<f64> {
        let (mut k, mut joints, mut len) = (c, 1, (p(c) - p(i)).length());
        loop {
            match kids[k][..] {
                [] => return (joints >= 2).then_some(len),
                [n] => {
                    len += (p(n) - p(k)).length();
                    (k, joints) = (n, joints + 1);
                }
                _ => return None,
            }
        }
    };
    let lengths: Option<Vec<f64>> = fingers.iter().map(|&c| chain(c)).collect();
    let lengths = lengths?;
    if fingers.len() < 4 && lengths.iter().any(|&l| l >= bone) {
        return None;
    }
    fingers.into_iter().max_by(|&x, &y| {
        let cx = (p(x) - p(i)).normalize().dot(up);
        let cy = (p(y) - p(i)).normalize().dot(up);
        cx.total_cmp(&cy).then(y.cmp(&x))
    })
}

/// What the skinning did, for the report.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SkinReport {
    /// Joints that received weights, and bone segments used.
    pub joints: usize,
    /// Bone segments.
    pub segments: usize,
    /// Vertices weighted.
    pub vertices: usize,
    /// Vertices of the proxy the weights were solved on, when they were carried from one
    /// ([`crate::mesh::proxy`]); `None` when solved on every vertex. With a proxy, `vertices`
    /// counts the full mesh's weighted vertices and every other count here is the proxy's.
    pub proxy_vertices: Option<usize>,
    /// Connected components of the mesh.
    pub components: usize,
    /// Vertices that do not see their nearest bone (a fold, an island with no bone inside); they
    /// take its heat all the same (the facing distance decides, not visibility).
    pub unseen_vertices: usize,
    /// Components in which no vertex sees its nearest bone (islands with no bone inside, debris).
    pub unseen_components: usize,
    /// Vertices whose solved weights were all below the cut: weight 1 on the nearest bone.
    pub zero_vertices: usize,
    /// Largest relative residual ‖A w − b‖ / ‖b‖ over the joints' solves.
    pub relative_residual_max: f64,
    /// Solver used.
    pub solver: String,
    /// The GPU solve's iterations and batches, when it ran.
    pub pcg: Option<gpu::PcgInfo>,
    /// Why the GPU solve was not used although a GPU was given.
    pub gpu_note: Option<String>,
    /// Entries of the Cholesky factor.
    pub factor_nnz: usize,
    /// Whether the factorisation reused the eigensolver's ordering and symbolic analysis.
    pub ordering_reused: bool,
    /// Influences per vertex kept, and how many vertices had more before truncation.
    pub max_influences: usize,
    /// Vertices whose weights were truncated to `max_influences`.
    pub truncated_vertices: usize,
    /// Parts the file holds on a bone, given weight 1 on one joint ([`held`]).
    pub held: held::Held,
    /// Seconds: visibility and heat, factorisation, solves, truncation.
    pub timings_s: SkinTimings,
}

/// Seconds per step of [`bone_heat`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SkinTimings {
    /// Normals, BVH build, nearest bone per vertex by the facing distance.
    pub heat: f64,
    /// Cholesky factorisation of L + MH.
    pub factor: f64,
    /// One solve per joint.
    pub solve: f64,
    /// Truncation and renormalisation.
    pub finish: f64,
    /// Interpolating a proxy's weights onto the full mesh (0 without a proxy).
    pub transfer: f64,
}

/// Per-vertex weights: up to `max_influences` (joint, weight) pairs, weights descending,
/// summing to 1.
pub type VertexWeights = Vec<Vec<(u32, f32)>>;

/// Skinning weights and the report.
#[derive(Clone, Debug)]
pub struct Skinning {
    /// #V lists of (joint index into the skeleton, weight).
    pub weights: VertexWeights,
    /// Figures.
    pub report: SkinReport,
    /// The system solved, when [`SkinParams::keep_system`] asked for it.
    pub system: Option<HeatSystem>,
}

/// The bone-heat system A W = B with A = L + D, D = c·M·H on the diagonal, B (#V × #joints,
/// column-major: joint j's right-hand side is `rhs[j·#V..(j+1)·#V]`).
#[derive(Clone, Debug)]
pub struct HeatSystem {
    /// A = L + D.
    pub matrix: Csr,
    /// Right-hand sides, one column per joint.
    pub rhs: Vec<f64>,
}

fn closest_on_segment(p: DVec3, s: &Segment) -> (f64, DVec3) {
    let ab = s.b - s.a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - s.a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = s.a + t * ab;
    ((p - q).length(), q)
}

/// The nearest bone of every vertex by the facing distance: (heat H_ii, the joints sharing it).
struct Heat {
    h: Vec<f64>,
    joints: Vec<Vec<u32>>,
    /// Whether the vertex sees that bone (a straight segment inside its own component).
    seen: Vec<bool>,
}

/// The mesh's triangles in a BVH, for ray casts.
struct Caster {
    tris: Vec<obvhs::triangle::Triangle>,
    /// Connected component of each triangle.
    part: Vec<u32>,
    bvh: obvhs::cwbvh::CwBvh,
}

impl Caster {
    fn new(positions: &[[f32; 3]], triangles: &[[u32; 3]], component: &[u32]) -> Caster {
        let tris: Vec<obvhs::triangle::Triangle> = triangles
            .iter()
            .map(|t| {
                // Start every triangle at its lowest index (a rotation: the winding is kept), so
                // the intersection's rounding, and with it a ray grazing an edge, does not depend
                // on which corner the file listed first (measured: rotating every face of the
                // MakeHuman body changed 17 vertices' visibility and weights by up to 0.12).
                let r = if t[1] < t[0] && t[1] < t[2] {
                    1
                } else if t[2] < t[0] && t[2] < t[1] {
                    2
                } else {
                    0
                };
                let t = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
                let v = |i: u32| glam::Vec3A::from(positions[i as usize]);
                obvhs::triangle::Triangle {
                    v0: v(t[0]),
                    v1: v(t[1]),
                    v2: v(t[2]),
                }
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            obvhs::BvhBuildParams::fast_build(),
            &mut std::time::Duration::default(),
        );
        let part = triangles.iter().map(|t| component[t[0] as usize]).collect();
        Caster { tris, part, bvh }
    }

    /// Whether the open segment (o + t·dir, t in (t0, t1)) misses every triangle of component
    /// `part`. Other components do not block: eyes, teeth or a joint helper inside a head do
    /// not hide the head's bone from the head's own surface.
    fn clear(&self, o: glam::Vec3A, dir: glam::Vec3A, t0: f32, t1: f32, part: u32) -> bool {
        let ray = obvhs::ray::Ray::new(o, dir, t0, t1);
        self.bvh.ray_traverse_miss(ray, |r, id| {
            let k = self.bvh.primitive_indices[id] as usize;
            if self.part[k] == part {
                self.tris[k].intersect(r)
            } else {
                f32::INFINITY
            }
        })
    }

    /// The nearest hit along the ray, beyond `t0`.
    fn first_hit(&self, o: glam::Vec3A, dir: glam::Vec3A, t0: f32) -> Option<f32> {
        let ray = obvhs::ray::Ray::new(o, dir, t0, f32::INFINITY);
        let mut hit = obvhs::ray::RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut hit, |r, id| {
                self.tris[self.bvh.primitive_indices[id] as usize].intersect(r)
            })
            .then_some(hit.t)
    }
}

/// Unit vertex normals (the normalised sum of the unit normals of the faces around each vertex),
/// each connected component turned outward: flipped where its signed volume about its own
/// centroid is negative (an inside-out file, or one inside-out part). Not
/// [`crate::geometry::normals::cpu`]'s area weighting: with it the dev set's mean L1 measured
/// 0.394 against 0.387 (BENCHMARKS.md, 2026-12-21).
fn outward_normals(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    component: &[u32],
) -> Vec<DVec3> {
    let p = |i: u32| DVec3::from(positions[i as usize].map(f64::from));
    let ncomp = component.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut centroid = vec![(DVec3::ZERO, 0usize); ncomp];
    for (i, &c) in component.iter().enumerate() {
        centroid[c as usize].0 += p(i as u32);
        centroid[c as usize].1 += 1;
    }
    let centroid: Vec<DVec3> = centroid
        .iter()
        .map(|&(sum, k)| sum / k.max(1) as f64)
        .collect();
    let mut volume = vec![0f64; ncomp];
    let mut n = vec![DVec3::ZERO; positions.len()];
    for t in triangles {
        let c = component[t[0] as usize] as usize;
        let (a, b, d) = (
            p(t[0]) - centroid[c],
            p(t[1]) - centroid[c],
            p(t[2]) - centroid[c],
        );
        volume[c] += a.dot(b.cross(d));
        let f = (b - a).cross(d - a).normalize_or_zero();
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.iter()
        .zip(component)
        .map(|(v, &c)| {
            let v = v.normalize_or_zero();
            if volume[c as usize] < 0.0 {
                -v
            } else {
                v
            }
        })
        .collect()
}

/// Blender's distance from a surface point to a bone (`heat_source_distance` in its bone heat):
/// the Euclidean distance `d` divided by ½(1.001 + cos θ), θ between the vertex's outward
/// normal and the direction from the bone's nearest point to the vertex. A bone the surface
/// faces away from (cos θ = 1) keeps its distance; one on the far side of the surface — the
/// other leg seen from the inner thigh, the torso seen from the inside of an arm — is 2 000
/// times farther.
fn facing_distance(d: f64, away: DVec3, normal: DVec3) -> f64 {
    if d > 0.0 {
        d / (0.5 * (away.dot(normal) / d + 1.001))
    } else {
        0.0
    }
}

fn nearest_heat(
    positions: &[[f32; 3]],
    normals: &[DVec3],
    component: &[u32],
    caster: Option<&Caster>,
    segs: &[Segment],
    part: &[Option<u32>],
    diag: f64,
) -> Heat {
    // Rays start and stop this far from their ends, so the vertex's own faces do not count.
    let eps = 1e-6 * diag;
    let per_vertex: Vec<(f64, Vec<u32>, bool)> = positions
        .par_iter()
        .zip(component)
        .zip(normals)
        .map(|((&pv, &part_of), &normal)| {
            let p = DVec3::from(pv.map(f64::from));
            let mine = held_part(part, part_of);
            let cand: Vec<(f64, DVec3, u32)> = segs
                .iter()
                .zip(part)
                .filter(|(_, c)| **c == mine)
                .map(|(s, _)| {
                    let (d, q) = closest_on_segment(p, s);
                    (facing_distance(d, p - q, normal), q, s.joint as u32)
                })
                .collect();
            let &(d, q, _) = cand
                .iter()
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .expect("a skeleton has a bone");
            let mut js: Vec<u32> = cand
                .iter()
                .filter(|c| c.0 <= d * (1.0 + 1e-9) + 1e-300)
                .map(|c| c.2)
                .collect();
            js.sort_unstable();
            js.dedup();
            // Whether the vertex sees that bone (for the report): the straight segment to its
            // nearest point misses the vertex's own component. Not cast without a caster.
            let e = (q - p).length();
            let seen = e <= 2.0 * eps
                || caster.is_none_or(|c| {
                    c.clear(
                        glam::Vec3A::from(pv),
                        ((q - p) / e).as_vec3a(),
                        eps as f32,
                        (e - eps) as f32,
                        part_of,
                    )
                });
            (1.0 / (d * d).max(1e-12 * diag * diag), js, seen)
        })
        .collect();
    let mut heat = Heat {
        h: Vec::with_capacity(positions.len()),
        joints: Vec::with_capacity(positions.len()),
        seen: Vec::with_capacity(positions.len()),
    };
    for (h, j, s) in per_vertex {
        heat.h.push(h);
        heat.joints.push(j);
        heat.seen.push(s);
    }
    heat
}

/// The mesh the weights are computed on.
#[derive(Clone, Copy, Debug)]
pub struct SkinMesh<'a> {
    /// #V × 3 positions (every vertex used by a triangle).
    pub positions: &'a [[f32; 3]],
    /// #F × 3 vertex indices.
    pub triangles: &'a [[u32; 3]],
    /// Cotangent stiffness L (#V × #V).
    pub laplacian: &'a Csr,
    /// Lumped masses (#V, area units).
    pub mass: &'a [f64],
    /// Connected component per vertex (0-based ids).
    pub component: &'a [u32],
    /// An earlier Cholesky analysis (the eigensolver's, from [`crate::spectral::Eigenpairs`]):
    /// reused when it was made for `laplacian`'s pattern, which saves the fill-reducing
    /// ordering.
    pub symbolic: Option<&'a crate::linalg::cholesky::Symbolic>,
}

/// Bone-heat weights for `skeleton` on `mesh`. With `gpu` the linear solve runs there
/// ([`gpu::solve`]); a failure falls back to the CPU Cholesky and says so in the report.
pub fn bone_heat(
    mesh: &SkinMesh<'_>,
    skeleton: &Skeleton,
    p: &SkinParams,
    gpu: Option<&GpuContext>,
) -> Result<Skinning> {
    let SkinMesh {
        positions,
        laplacian: l,
        mass,
        symbolic,
        ..
    } = *mesh;
    let n = positions.len();
    let nj = skeleton.joints.len();
    let t = Instant::now();
    let bones = bones_and_heat(mesh, skeleton);
    let heat_s = t.elapsed().as_secs_f64();
    let (mh, rhs) = heat_terms(n, nj, p.heat, mass, &bones.heat);
    let (ptr, cols) = nearest_lists(&bones.heat.joints);
    let start = gpu::Indicator {
        ptr: &ptr,
        cols: &cols,
        n_cols: nj,
    };
    let solved = solve_heat(l, &mh, &rhs, &start, symbolic, p, gpu)?;
    let relative_residual_max = max_relative_residual(l, &mh, &rhs, &solved.w, nj);
    let t = Instant::now();
    let finished = finish_weights(&solved.w, n, nj, p, |i| {
        nearest_joint(positions[i], mesh.component[i], &bones.segs, &bones.part)
    });
    let finish_s = t.elapsed().as_secs_f64();
    let system = p.keep_system.then(|| HeatSystem {
        matrix: l.with_diagonal(&mh),
        rhs,
    });
    Ok(Skinning {
        system,
        weights: finished.weights,
        report: SkinReport {
            joints: nj,
            segments: bones.segs.len(),
            vertices: n,
            proxy_vertices: None,
            components: bones.components,
            unseen_vertices: bones.unseen_vertices,
            unseen_components: bones.unseen_components,
            zero_vertices: finished.zero_vertices,
            relative_residual_max,
            solver: solved.solver,
            pcg: solved.pcg,
            gpu_note: solved.gpu_note,
            factor_nnz: solved.factor_nnz,
            ordering_reused: solved.ordering_reused,
            max_influences: finished.max_influences,
            truncated_vertices: finished.truncated_vertices,
            held: held::Held::default(),
            timings_s: SkinTimings {
                heat: heat_s,
                factor: solved.factor_s,
                solve: solved.solve_s,
                finish: finish_s,
                transfer: 0.0,
            },
        },
    })
}

/// A skeleton's bone segments on a mesh and the heat they give its vertices (see the module
/// docs), with the visibility counts for the report.
struct Bones {
    /// The bone segments ([`segments`]).
    segs: Vec<Segment>,
    /// Per segment, the part an eye's bone holds ([`eye_parts`]).
    part: Vec<Option<u32>>,
    /// Per vertex: the nearest bone's heat and joints.
    heat: Heat,
    /// Connected components of the mesh.
    components: usize,
    /// Vertices that do not see their nearest bone.
    unseen_vertices: usize,
    /// Components in which no vertex sees its nearest bone.
    unseen_components: usize,
}

/// The bones of `skeleton` (leaf bones cast to where they leave `mesh`) and each vertex's
/// nearest bone by the facing distance; whether it sees that bone is ray-cast through a BVH of
/// the mesh's triangles.
fn bones_and_heat(mesh: &SkinMesh<'_>, skeleton: &Skeleton) -> Bones {
    let SkinMesh {
        positions,
        triangles,
        component,
        ..
    } = *mesh;
    let (lo, hi) = crate::mesh::bounding_box(positions);
    let diag = (0..3)
        .map(|a| ((hi[a] - lo[a]) as f64).powi(2))
        .sum::<f64>()
        .sqrt()
        .max(1e-30);
    let caster = Caster::new(positions, triangles, component);
    let mut segs = segments(skeleton, |o, dir| {
        caster
            .first_hit(o.as_vec3a(), dir.as_vec3a(), (1e-6 * diag) as f32)
            .map(f64::from)
    });
    // A root's bone mostly outside the body is an armature bone, not one of the body's: a root
    // on the floor whose bone runs up between the legs to the pelvis. Heat from it would pull
    // the inner legs, which see it through the gap, onto it. Outside: the generalized winding
    // number of the surface (robust to the holes of a body cut away under its clothes; its sign
    // ignored, for an inside-out file) ≤ ½ at most of the segment's sample points. Kept when it
    // is all there is.
    let parts = by_component(triangles, component);
    let outside = |s: &Segment| {
        let inside = (0..INSIDE_SAMPLES)
            .filter(|&k| {
                let t = (k as f64 + 0.5) / INSIDE_SAMPLES as f64;
                let q = s.a + t * (s.b - s.a);
                inside_parts(q.as_vec3().to_array(), positions, &parts)
            })
            .count();
        2 * inside < INSIDE_SAMPLES
    };
    // A leaf joint outside the body is a marker of where its parent's bone ends (an armature's
    // tail, Mixamo's `*_End`, the VALID avatars' finger tips): 43 of the 47 leaves outside the
    // dev set's bind meshes have no artist weight. Its own bone would run on through the air
    // from there and take the tip's vertices, which the parent's bone, reaching it, holds.
    let mut leaf = vec![true; skeleton.joints.len()];
    for j in &skeleton.joints {
        if let Some(q) = j.parent {
            leaf[q] = false;
        }
    }
    let tip_outside = |s: &Segment| {
        leaf[s.joint]
            && !s.eye
            && skeleton.joints[s.joint].parent.is_some()
            && !inside_parts(skeleton.joints[s.joint].position, positions, &parts)
    };
    let kept: Vec<Segment> = segs
        .iter()
        .filter(|s| skeleton.joints[s.joint].parent.is_some() || !outside(s))
        .filter(|s| !tip_outside(s))
        .copied()
        .collect();
    if !kept.is_empty() {
        segs = kept;
    }
    let part = eye_parts(positions, skeleton, &segs, &parts);
    let normals = outward_normals(positions, triangles, component);
    let first = nearest_heat(positions, &normals, component, None, &segs, &part, diag);
    aim_leaves(&mut segs, skeleton, &leaf, positions, &first);
    let heat = nearest_heat(
        positions,
        &normals,
        component,
        Some(&caster),
        &segs,
        &part,
        diag,
    );
    let unseen_vertices = heat.seen.iter().filter(|&&s| !s).count();
    let ncomp = parts.len();
    let mut lit = vec![false; ncomp];
    for (i, &c) in component.iter().enumerate() {
        lit[c as usize] |= heat.seen[i];
    }
    let unseen_components = lit.iter().filter(|&&x| !x).count();
    Bones {
        segs,
        part,
        heat,
        components: ncomp,
        unseen_vertices,
        unseen_components,
    }
}

/// A leaf joint this close to the nearest vertex, relative to its parent bone, sits in a thin
/// shell (a hair card's tip): its bone is not re-aimed ([`aim_leaves`]). Mean L1 with the artist
/// skeletons on the 15 dev models: 0.3024 at 0.01, 0.02 and 0.03, 0.3116 at 0.1 (makehuman's
/// fingers left as cast), 0.306 at 0.05.
const AIM_MIN_DEPTH: f64 = 0.02;

/// A leaf's bone is not re-aimed more than 120° from its cast direction ([`aim_leaves`]):
/// beyond that its region lies back towards its parent. MakeHuman's head region lies 88.5° off
/// on its devset mesh and 91° on its gt bind mesh, so a bound at 90° re-aimed one and not the
/// other (L1 0.356 against 0.582). Mean L1 on the dev set at 60° / 90° / 120° / no bound:
/// 0.3229 / 0.3024 / 0.3025 / 0.3120 (godot_robot 0.578 → 0.551 and q_robot 0.720 → 0.748 from
/// 90° to 120°).
const AIM_MIN_COS: f64 = -0.5;

/// Leaf bones aimed where their part of the body goes. A leaf's bone continues its parent's
/// direction to where that ray first leaves the mesh, which is often far short of the part it
/// holds: a head's ray stops at the inside of a helmet (q_alien's ran 0.03 of a 1.3 head), a
/// hand's at the back of curled fingers (makehuman's ran 0.26 along fingers 0.92 long, 57° off).
/// From the first nearest-bone pass (`first`), each leaf's region — the vertices whose only
/// nearest bone is the leaf's, less strays beyond twice their median distance from the joint —
/// sets the bone: from the joint towards the region's centroid (within [`AIM_MIN_COS`]), as
/// long as the region's 90th-percentile extent that way. Leaves with fewer than three such
/// vertices, and leaves in thin shells ([`AIM_MIN_DEPTH`]), keep their cast bone. Measured with
/// the artist skeletons on the dev set (mean L1 0.3315 → 0.3025; BENCHMARKS.md, 2026-12-22).
fn aim_leaves(
    segs: &mut [Segment],
    skeleton: &Skeleton,
    leaf: &[bool],
    positions: &[[f32; 3]],
    first: &Heat,
) {
    let js = &skeleton.joints;
    let at = |p: &[f32; 3]| DVec3::from(p.map(f64::from));
    let mut region: Vec<Vec<DVec3>> = vec![Vec::new(); js.len()];
    for (nearest, p) in first.joints.iter().zip(positions) {
        if let [j] = nearest[..] {
            region[j as usize].push(at(p));
        }
    }
    for s in segs.iter_mut() {
        let Some(q) = js[s.joint].parent else {
            continue;
        };
        if s.eye || !leaf[s.joint] {
            continue;
        }
        let bone = (s.a - at(&js[q].position)).length();
        if bone <= 0.0 || region[s.joint].len() < 3 {
            continue;
        }
        let depth = positions
            .iter()
            .map(|p| (at(p) - s.a).length())
            .fold(f64::INFINITY, f64::min);
        if depth < AIM_MIN_DEPTH * bone {
            continue;
        }
        let mut dist: Vec<f64> = region[s.joint]
            .iter()
            .map(|v| (*v - s.a).length())
            .collect();
        dist.sort_by(f64::total_cmp);
        let reach = 2.0 * dist[dist.len() / 2];
        let kept: Vec<DVec3> = region[s.joint]
            .iter()
            .copied()
            .filter(|v| (*v - s.a).length() <= reach)
            .collect();
        if kept.len() < 3 {
            continue;
        }
        let centroid = kept.iter().copied().sum::<DVec3>() / kept.len() as f64;
        let Some(dir) = (centroid - s.a).try_normalize() else {
            continue;
        };
        if (s.b - s.a).normalize_or_zero().dot(dir) < AIM_MIN_COS {
            continue;
        }
        let mut extent: Vec<f64> = kept.iter().map(|v| (*v - s.a).dot(dir)).collect();
        extent.sort_by(f64::total_cmp);
        let len = extent[extent.len() * 9 / 10];
        if len > 0.0 {
            s.b = s.a + len * dir;
        }
    }
}

/// For each segment, the separate part an eye's bone holds (the connected component whose
/// surface has the eye joint inside, winding number > ½, and no other joint inside): that
/// part's vertices take the eye alone, and no other vertex does. `None` for the other bones,
/// and for an eye in no such part (painted eyes, a joint in the head itself), whose point then
/// competes with the other bones as any bone does.
fn eye_parts(
    positions: &[[f32; 3]],
    skeleton: &Skeleton,
    segs: &[Segment],
    parts: &[Vec<[u32; 3]>],
) -> Vec<Option<u32>> {
    if !segs.iter().any(|s| s.eye) {
        return vec![None; segs.len()];
    }
    let ncomp = parts.len();
    let inside = |p: [f32; 3], c: usize| {
        crate::skeleton::eval::winding_number(p, positions, &parts[c]).abs() > 0.5
    };
    segs.iter()
        .map(|s| {
            if !s.eye {
                return None;
            }
            let at = skeleton.joints[s.joint].position;
            (0..ncomp)
                .filter(|&c| inside(at, c))
                .find(|&c| {
                    skeleton
                        .joints
                        .iter()
                        .enumerate()
                        .all(|(k, j)| k == s.joint || !inside(j.position, c))
                })
                .map(|c| c as u32)
        })
        .collect()
}

/// The triangles of each connected component (`component` per vertex).
fn by_component(triangles: &[[u32; 3]], component: &[u32]) -> Vec<Vec<[u32; 3]>> {
    let ncomp = component.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut parts: Vec<Vec<[u32; 3]>> = vec![Vec::new(); ncomp];
    for t in triangles {
        parts[component[t[0] as usize] as usize].push(*t);
    }
    parts
}

/// Whether `p` is inside the body: the generalized winding numbers of the components, each
/// taken unsigned, sum to more than ½. Unsigned per component, so a part wound inside out, or
/// a messy file whose cleaning turned some patches the other way, counts as the same solid
/// (the whole surface's signed sum put MakeHuman's head joint outside its inside-out copy).
fn inside_parts(p: [f32; 3], positions: &[[f32; 3]], parts: &[Vec<[u32; 3]>]) -> bool {
    parts
        .iter()
        .map(|t| crate::skeleton::eval::winding_number(p, positions, t).abs())
        .sum::<f64>()
        > 0.5
}

/// The part (component `of`) when an eye's bone holds it (`part`, per segment, from
/// [`eye_parts`]): its vertices take that bone alone, and the bones of `None` only serve the
/// other vertices. A vertex takes the segments whose part equals this.
fn held_part(part: &[Option<u32>], of: u32) -> Option<u32> {
    part.contains(&Some(of)).then_some(of)
}

/// Points along a bone segment tested for being inside the body (see [`bones_and_heat`]).
const INSIDE_SAMPLES: usize = 9;

/// The joint of the bone segment nearest to the vertex at `position` in component `of`, visible
/// or not (an eye's bone only in the part it holds).
fn nearest_joint(position: [f32; 3], of: u32, segs: &[Segment], part: &[Option<u32>]) -> u32 {
    let q = DVec3::from(position.map(f64::from));
    let mine = held_part(part, of);
    segs.iter()
        .zip(part)
        .filter(|(_, c)| **c == mine)
        .map(|(s, _)| (closest_on_segment(q, s).0, s.joint as u32))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("a skeleton has a joint")
        .1
}

/// Each vertex's nearest bones as one CSR list (row offsets, joints): the compact start of the
/// device's heat solve ([`gpu::Indicator`]).
fn nearest_lists(joints: &[Vec<u32>]) -> (Vec<u32>, Vec<u32>) {
    let mut ptr = Vec::with_capacity(joints.len() + 1);
    ptr.push(0u32);
    let mut cols = Vec::new();
    for js in joints {
        cols.extend_from_slice(js);
        ptr.push(cols.len() as u32);
    }
    (ptr, cols)
}

/// The system's heat terms for `n` vertices and `nj` joints: the diagonal MH (c·M_ii·H_ii,
/// c = `heat_c`) and the right-hand sides B, column-major (#V × #joints): joint j's heat where
/// j's bone is the nearest, shared equally between the bones at the same distance.
fn heat_terms(n: usize, nj: usize, heat_c: f64, mass: &[f64], heat: &Heat) -> (Vec<f64>, Vec<f64>) {
    let mh: Vec<f64> = (0..n).map(|i| heat_c * mass[i] * heat.h[i]).collect();
    // B, column-major (#V × #joints): joint j's heat where j's bone is the nearest.
    let mut rhs = vec![0f64; n * nj];
    for i in 0..n {
        let js = &heat.joints[i];
        for &j in js {
            rhs[j as usize * n + i] = mh[i] / js.len() as f64;
        }
    }
    (mh, rhs)
}

/// The solved system (L + MH) W = B and how it was solved, for the report.
struct Solved {
    /// W, column-major (#V × #joints).
    w: Vec<f64>,
    /// Seconds of the factorisation (0 on the GPU).
    factor_s: f64,
    /// Seconds of the solves.
    solve_s: f64,
    /// Entries of the Cholesky factor (0 on the GPU).
    factor_nnz: usize,
    /// The solver, in words.
    solver: String,
    /// The GPU solve's figures, when it ran (also when it fell short and the CPU answered).
    pcg: Option<gpu::PcgInfo>,
    /// Why the GPU solve was not used although a GPU was given.
    gpu_note: Option<String>,
    /// Whether the factorisation reused the given symbolic analysis.
    ordering_reused: bool,
}

/// The heat solve's name in the device report ([`GpuContext::take_stage_uses`]).
const HEAT_STAGE: &str = "bone-heat solve";

/// Solves (L + diag(`mh`)) W = B (`rhs`, `nj` columns) on a healthy `gpu` when one is given and
/// its solve converges, else with the CPU Cholesky (reusing `symbolic` when it fits).
fn solve_heat(
    l: &Csr,
    mh: &[f64],
    rhs: &[f64],
    start: &gpu::Indicator<'_>,
    symbolic: Option<&crate::linalg::cholesky::Symbolic>,
    p: &SkinParams,
    gpu: Option<&GpuContext>,
) -> Result<Solved> {
    let mut gpu_note = None;
    let mut pcg = None;
    let (t0, before) = (std::time::Instant::now(), gpu.map(|g| g.traffic()));
    if let Some(g) = gpu.filter(|g| g.healthy()) {
        match solve_on_gpu(g, l, mh, start, p)? {
            GpuOutcome::Solved(solved) => {
                let traffic = g.traffic().since(before.unwrap_or_default());
                g.record_stage(HEAT_STAGE, "gpu", traffic, t0.elapsed());
                return Ok(solved);
            }
            GpuOutcome::Declined { note, pcg: info } => {
                gpu_note = Some(note);
                pcg = info;
            }
        }
    }
    let mut solved = solve_on_cpu(l, mh, rhs, start.n_cols, symbolic)?;
    if let (Some(g), Some(b)) = (gpu, before) {
        g.record_stage(HEAT_STAGE, "cpu", g.traffic().since(b), t0.elapsed());
    }
    solved.gpu_note = gpu_note;
    solved.pcg = pcg;
    Ok(solved)
}

/// What the GPU solve gave.
enum GpuOutcome {
    /// Converged weights.
    Solved(Solved),
    /// The CPU must answer: why, and the CG's figures when it ran short of the tolerance.
    Declined {
        note: String,
        pcg: Option<gpu::PcgInfo>,
    },
}

/// [`gpu::solve`] of (L + diag(`mh`)) W = B on `g`, all joints at once, from the nearest-bone
/// indicator. A device fault hands the GPU context back to the CPU ([`GpuContext::fall_back`],
/// whose error is returned); other failures and a solve short of the tolerance are declined
/// with a notice.
fn solve_on_gpu(
    g: &GpuContext,
    l: &Csr,
    mh: &[f64],
    start: &gpu::Indicator<'_>,
    p: &SkinParams,
) -> Result<GpuOutcome> {
    let t = Instant::now();
    // From the nearest-bone indicator (the solution where the heat dominates), which the
    // device builds from each vertex's nearest bones, as it does B = MH X₀.
    let solved = gpu::System::new(l, mh, &p.pcg).and_then(|s| s.solve_indicator(Some(g), start));
    match solved {
        Ok((w, mut info)) => {
            info.seconds = t.elapsed().as_secs_f64();
            if !info.converged {
                // Weights short of the tolerance are not what was asked for.
                let note = format!(
                    "the GPU's CG stopped at {} iterations ({:.1} s) short of the \
                     tolerance {:.0e}; solved on the CPU",
                    info.iterations, info.seconds, p.pcg.tol
                );
                g.notice(note.clone());
                Ok(GpuOutcome::Declined {
                    note,
                    pcg: Some(info),
                })
            } else {
                let pre = match info.levels.len() {
                    0 => "Jacobi-preconditioned CG".to_string(),
                    _ => format!(
                        "CG preconditioned by a smoothed-aggregation multigrid V-cycle (levels {})",
                        info.levels
                            .iter()
                            .map(|n| n.to_string())
                            .collect::<Vec<_>>()
                            .join(" → ")
                    ),
                };
                let solver = format!(
                    "gpu ({}): {pre}, {} iterations, all joints at once",
                    info.device, info.iterations
                );
                Ok(GpuOutcome::Solved(Solved {
                    w,
                    factor_s: 0.0,
                    solve_s: t.elapsed().as_secs_f64(),
                    factor_nnz: 0,
                    solver,
                    pcg: Some(info),
                    gpu_note: None,
                    ordering_reused: false,
                }))
            }
        }
        Err(e @ Error::Gpu(_)) => {
            let note = format!("GPU solve failed ({e}); solved on the CPU");
            g.fall_back("the bone-heat solve", e)?;
            Ok(GpuOutcome::Declined { note, pcg: None })
        }
        // Not a device fault (the coarsest level's factorisation, say): the CPU solve is
        // the reference, so it answers instead, with a notice.
        Err(e) => {
            let note = format!("the GPU solve could not run ({e}); solved on the CPU");
            g.notice(note.clone());
            Ok(GpuOutcome::Declined { note, pcg: None })
        }
    }
}

/// (L + diag(`mh`)) W = B (`rhs`, `nj` columns) by one faer sparse Cholesky factorisation,
/// reusing `symbolic` when it was made for L's pattern, then one solve per joint.
fn solve_on_cpu(
    l: &Csr,
    mh: &[f64],
    rhs: &[f64],
    nj: usize,
    symbolic: Option<&crate::linalg::cholesky::Symbolic>,
) -> Result<Solved> {
    let n = mh.len();
    let t = Instant::now();
    let chol = Cholesky::with_diagonal_reusing(l, mh, symbolic, "L + MH (bone heat)")?;
    let ordering_reused = symbolic.is_some_and(|s| chol.shares(s));
    let factor_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut w = faer::Mat::<f64>::zeros(n, nj);
    for j in 0..nj {
        for i in 0..n {
            w[(i, j)] = rhs[j * n + i];
        }
    }
    chol.solve(w.as_mut());
    let w: Vec<f64> = (0..nj)
        .flat_map(|j| w.col(j).iter().copied().collect::<Vec<_>>())
        .collect();
    Ok(Solved {
        w,
        factor_s,
        solve_s: t.elapsed().as_secs_f64(),
        factor_nnz: chol.nnz(),
        solver: "cpu: faer sparse Cholesky of L + MH, one solve per joint".to_string(),
        pcg: None,
        gpu_note: None,
        ordering_reused,
    })
}

/// The largest relative residual ‖(L + diag(`mh`)) w − b‖ / ‖b‖ over the `nj` joints' columns,
/// in f64 (columns with b = 0 skipped).
fn max_relative_residual(l: &Csr, mh: &[f64], rhs: &[f64], w: &[f64], nj: usize) -> f64 {
    let n = mh.len();
    // Residuals ‖(L + MH) w − b‖ / ‖b‖ per joint, in f64.
    let mut aw = vec![0f64; n];
    let mut relative_residual_max = 0f64;
    for j in 0..nj {
        let (col, b) = (&w[j * n..(j + 1) * n], &rhs[j * n..(j + 1) * n]);
        l.mul_vec(col, &mut aw);
        let (mut r2, mut b2) = (0.0, 0.0);
        for i in 0..n {
            r2 += (aw[i] + mh[i] * col[i] - b[i]).powi(2);
            b2 += b[i] * b[i];
        }
        if b2 > 0.0 {
            relative_residual_max = relative_residual_max.max((r2 / b2).sqrt());
        }
    }
    relative_residual_max
}

/// The weights kept per vertex, and the counts for the report.
struct Finished {
    /// Per vertex: the kept (joint, weight) pairs, normalised.
    weights: VertexWeights,
    /// Influences kept per vertex at most.
    max_influences: usize,
    /// Vertices that had more influences before truncation.
    truncated_vertices: usize,
    /// Vertices whose weights were all cut: weight 1 on `nearest`'s joint.
    zero_vertices: usize,
}

/// Each vertex's weights from the solved `w` (column-major, `n` × `nj`): the cut and fade of
/// `p`, the `p.max_influences` largest kept, renormalised; a vertex left with none gets weight 1
/// on `nearest(vertex)`.
fn finish_weights(
    w: &[f64],
    n: usize,
    nj: usize,
    p: &SkinParams,
    nearest: impl Fn(usize) -> u32,
) -> Finished {
    let k = p.max_influences.max(1);
    let mut truncated_vertices = 0;
    let mut zero_vertices = 0;
    let mut weights: VertexWeights = Vec::with_capacity(n);
    for i in 0..n {
        let (lo, hi) = (p.drop_below, p.fade_below.max(p.drop_below));
        let mut list: Vec<(u32, f64)> = (0..nj)
            .map(|j| (j as u32, w[j * n + i]))
            .filter(|&(_, x)| x >= lo)
            .map(|(j, x)| (j, if x < hi { (x - lo) * hi / (hi - lo) } else { x }))
            .filter(|&(_, x)| x > 0.0)
            .collect();
        list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        if list.len() > k {
            // Every kept influence less the first cut one's weight, so the truncation is
            // continuous: where the last kept and the first cut tie (a midline vertex between
            // two mirrored bones) the one that ranks first gets no weight, and the order among
            // the kept does not matter, so a solve that differs in the last digits (the
            // GPU's) gives the same weights.
            truncated_vertices += 1;
            let next = list[k].1;
            list.truncate(k);
            list.iter_mut().for_each(|e| e.1 -= next);
            list.retain(|e| e.1 > 0.0);
        }
        let sum: f64 = list.iter().map(|x| x.1).sum();
        if sum.is_nan() || sum <= 0.0 {
            list = vec![(nearest(i), 1.0)];
            zero_vertices += 1;
        }
        weights.push(normalised(&list));
    }
    Finished {
        weights,
        max_influences: k,
        truncated_vertices,
        zero_vertices,
    }
}

/// f32 weights summing to 1 in f32 arithmetic (the largest absorbs the rounding).
pub(crate) fn normalised(list: &[(u32, f64)]) -> Vec<(u32, f32)> {
    let sum: f64 = list.iter().map(|x| x.1).sum();
    let mut out: Vec<(u32, f32)> = list.iter().map(|&(j, x)| (j, (x / sum) as f32)).collect();
    let rest: f32 = out[1..].iter().map(|x| x.1).sum();
    out[0].1 = 1.0 - rest;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn skeleton(joints: &[(&str, Option<usize>, [f32; 3])]) -> Skeleton {
        Skeleton {
            joints: joints
                .iter()
                .map(|&(name, parent, position)| Joint {
                    name: name.into(),
                    canonical: None,
                    parent,
                    position,
                })
                .collect(),
        }
    }

    /// The bones from joint `j`: their far ends.
    fn ends_of(sk: &Skeleton, j: usize) -> Vec<[f32; 3]> {
        segments(sk, |_, _| None)
            .iter()
            .filter(|s| s.joint == j)
            .map(|s| s.b.as_vec3().to_array())
            .collect()
    }

    #[test]
    fn a_hand_with_fingers_has_one_bone_to_the_middle_finger() {
        // Forearm along −x; four fingers of two joints each fanning out from the wrist at x = 1.
        let mut j = vec![
            ("elbow", None, [2.0, 0.0, 0.0]),
            ("wrist", Some(0), [1.0, 0.0, 0.0]),
        ];
        for z in [-0.06f32, -0.03, 0.0, 0.04] {
            j.push(("root", Some(1), [0.7, 0.0, z]));
            j.push(("tip", Some(j.len() - 1), [0.6, 0.0, z]));
        }
        let sk = skeleton(&j);
        assert_eq!(ends_of(&sk, 1), vec![[0.7, 0.0, 0.0]]);
        // Three fingers as long as the forearm: not a hand.
        let sk = skeleton(&[
            ("hips", None, [0.0, 0.0, 0.0]),
            ("chest", Some(0), [0.0, 1.0, 0.0]),
            ("neck", Some(1), [0.0, 1.3, 0.0]),
            ("head", Some(2), [0.0, 1.6, 0.0]),
            ("l_arm", Some(1), [0.3, 1.0, 0.0]),
            ("l_hand", Some(4), [1.3, 1.0, 0.0]),
            ("r_arm", Some(1), [-0.3, 1.0, 0.0]),
            ("r_hand", Some(6), [-1.3, 1.0, 0.0]),
        ]);
        assert_eq!(
            ends_of(&sk, 1).len(),
            3,
            "the chest keeps its neck and both arms"
        );
        // Mirrored arms and hands, but no two leaves of one joint: no eyes.
        assert!(segments(&sk, |_, _| None).iter().all(|s| !s.eye));
    }

    #[test]
    fn a_head_keeps_a_bone_to_each_eye_and_an_eye_is_a_point() {
        // Eyes are leaves, not chains: the head's bones stay one per child.
        let sk = skeleton(&[
            ("neck", None, [0.0, 0.0, 0.0]),
            ("head", Some(0), [0.0, 1.0, 0.0]),
            ("eye_l", Some(1), [0.1, 1.2, 0.1]),
            ("eye_r", Some(1), [-0.1, 1.2, 0.1]),
        ]);
        assert_eq!(ends_of(&sk, 1).len(), 2);
        // Each eye's own bone is a point at the eye, not a ray on up through the skull.
        let segs = segments(&sk, |_, _| Some(1.0));
        for j in [2, 3] {
            let eye: Vec<&Segment> = segs.iter().filter(|s| s.joint == j).collect();
            assert!(
                eye.len() == 1 && eye[0].eye && eye[0].a == eye[0].b,
                "{eye:?}"
            );
        }
        assert!(segs.iter().filter(|s| s.joint < 2).all(|s| !s.eye));
    }
}
