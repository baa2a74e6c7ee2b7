//! The crate's one k-means. Batched Lloyd iterations ([`lloyd`]): the assignment and update
//! steps for several restarts at once, as WGSL kernels
//! (`shaders/segment/kmeans_{assign,update,finish}.wgsl`) with CPU twins that do the same f32
//! operations in the same order, and a driver that runs either. [`kmeans`] seeds the restarts
//! by k-means++ and keeps the one of lowest inertia (the dimension study, the NCV baseline);
//! the humanoid skeleton seeds its own centres and calls [`lloyd`].
//!
//! Layouts: `points` #N × d row-major f32; `weights` #N f32; `centres` R × k × d row-major
//! (restart-major); `labels` R × #N.

use crate::error::{Error, Result};
use crate::gpu::{Binding, GpuContext, KernelDesc};
use crate::rng::Rng;
use rayon::prelude::*;

/// Params shared by both kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Points.
    pub n_points: u32,
    /// Coordinates per point (≤ [`MAX_D`]).
    pub d: u32,
    /// Centres per restart.
    pub k: u32,
    /// Restarts in the batch.
    pub n_restarts: u32,
}

/// Params of the update step's two kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct UpdateParams {
    /// Points.
    pub n_points: u32,
    /// Coordinates per point (≤ [`MAX_D`]).
    pub d: u32,
    /// Centres per restart.
    pub k: u32,
    /// Restarts in the batch.
    pub n_restarts: u32,
    /// Blocks of [`BLOCK`] points.
    pub n_blocks: u32,
    /// Padding to 32 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// Largest dimension the update kernel's shared memory holds.
pub const MAX_D: usize = 32;

/// Points per block of the update step's partial sums (`kmeans_update.wgsl`'s `BLOCK`), so
/// that a thread's loops stay short: a single strided pass over all points disagreed with the
/// twin on lavapipe from about 500k points (300k agreed, 500k did not), consistent with
/// llvmpipe's limit of 65 535 loop iterations per invocation.
pub const BLOCK: usize = 4096;

/// `kmeans_assign.wgsl`.
pub const ASSIGN: KernelDesc = crate::kernel_desc!("segment", "kmeans_assign", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("points"),
        Binding::read("centres"),
        Binding::read_write("labels"),
        Binding::read_write("best"),
    ],
    params: crate::params_layout!("Params", Params, [n_points, d, k, n_restarts]),
});

/// `kmeans_update.wgsl`.
pub const UPDATE: KernelDesc = crate::kernel_desc!("segment", "kmeans_update", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("points"),
        Binding::read("weights"),
        Binding::read("labels"),
        Binding::read_write("partials"),
    ],
    params: crate::params_layout!(
        "UpdateParams",
        UpdateParams,
        [n_points, d, k, n_restarts, n_blocks, _pad0, _pad1, _pad2]
    ),
});

/// `kmeans_finish.wgsl`.
pub const FINISH: KernelDesc = crate::kernel_desc!("segment", "kmeans_finish", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("partials"),
        Binding::read_write("centres"),
    ],
    params: crate::params_layout!(
        "UpdateParams",
        UpdateParams,
        [n_points, d, k, n_restarts, n_blocks, _pad0, _pad1, _pad2]
    ),
});

/// `kmeans_gather.wgsl`: a run's points and weights taken from tables on the device.
pub const GATHER: KernelDesc = crate::kernel_desc!("segment", "kmeans_gather", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("idx"),
        Binding::read("table"),
        Binding::read("area"),
        Binding::read_write("points"),
        Binding::read_write("weights"),
    ],
    params: crate::params_layout!("Params", Params, [n_points, d, k, n_restarts]),
});

/// CPU twin of `kmeans_gather`: the rows `idx` of `table` (#V × d) and their weights.
pub fn gather_cpu(idx: &[u32], table: &[f32], d: usize, area: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let points = idx
        .iter()
        .flat_map(|&v| table[v as usize * d..(v as usize + 1) * d].iter().copied())
        .collect();
    let weights = idx.iter().map(|&v| area[v as usize]).collect();
    (points, weights)
}

/// CPU twin of `kmeans_assign`: (labels, squared distance to the chosen centre), R × #N.
pub fn assign_cpu(points: &[f32], d: usize, centres: &[f32], k: usize) -> (Vec<u32>, Vec<f32>) {
    let n = points.len() / d;
    let r = centres.len() / (k * d);
    let out: Vec<(u32, f32)> = (0..r * n)
        .into_par_iter()
        .map(|item| {
            let (ri, i) = (item / n, item % n);
            let (mut best_d, mut best_c) = (f32::MAX, 0u32);
            for c in 0..k {
                let base = (ri * k + c) * d;
                let mut acc = 0f32;
                for j in 0..d {
                    let e = points[i * d + j] - centres[base + j];
                    acc += e * e;
                }
                if acc < best_d {
                    best_d = acc;
                    best_c = c as u32;
                }
            }
            (best_c, best_d)
        })
        .collect();
    out.into_iter().unzip()
}

/// CPU twin of `kmeans_update` then `kmeans_finish` (in place on `centres`): per block of
/// [`BLOCK`] points the 64 strided partial sums and their pairwise tree, then per coordinate the
/// blocks added in order.
pub fn update_cpu(
    points: &[f32],
    d: usize,
    weights: &[f32],
    labels: &[u32],
    k: usize,
    centres: &mut [f32],
) {
    let n = weights.len();
    let stride = MAX_D + 1;
    let nb = n.div_ceil(BLOCK).max(1);
    centres
        .par_chunks_mut(d)
        .enumerate()
        .for_each(|(rc, centre)| {
            let (r, c) = (rc / k, (rc % k) as u32);
            let mut blocks = vec![0f32; nb * stride];
            let mut partial = vec![0f32; 64 * stride];
            for (b, out) in blocks.chunks_mut(stride).enumerate() {
                partial.iter_mut().for_each(|x| *x = 0.0);
                let end = ((b + 1) * BLOCK).min(n);
                for t in 0..64 {
                    let mut i = b * BLOCK + t;
                    while i < end {
                        if labels[r * n + i] == c {
                            let w = weights[i];
                            for j in 0..d {
                                partial[t * stride + j] += w * points[i * d + j];
                            }
                            partial[t * stride + MAX_D] += w;
                        }
                        i += 64;
                    }
                }
                let mut s = 32;
                while s > 0 {
                    for t in 0..s {
                        for j in 0..stride {
                            partial[t * stride + j] += partial[(t + s) * stride + j];
                        }
                    }
                    s /= 2;
                }
                out.copy_from_slice(&partial[..stride]);
            }
            for (j, cj) in centre.iter_mut().enumerate() {
                let (mut sum, mut w) = (0f32, 0f32);
                for blk in blocks.chunks(stride) {
                    sum += blk[j];
                    w += blk[MAX_D];
                }
                if w > 0.0 {
                    *cj = sum / w;
                }
            }
        });
}

/// The result of [`lloyd`]: per restart, labels and centres, and the iterations run.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// R × #N labels.
    pub labels: Vec<u32>,
    /// R × k × d centres.
    pub centres: Vec<f32>,
    /// R weighted inertias Σ wᵢ ‖xᵢ − c(i)‖² (f64 sums of the kernels' f32 distances).
    pub inertia: Vec<f64>,
    /// Lloyd iterations until no label changed in any restart (or the cap).
    pub iterations: usize,
}

fn inertia(best: &[f32], weights: &[f32], r: usize) -> Vec<f64> {
    let n = weights.len();
    (0..r)
        .map(|ri| {
            best[ri * n..ri * n + n]
                .iter()
                .zip(weights)
                .map(|(&e, &w)| e as f64 * w as f64)
                .sum()
        })
        .collect()
}

/// Lloyd's iterations for R restarts at once from `centres` (R × k × d): on `gpu` with the two
/// kernels, or with their CPU twins when `gpu` is `None`. Both give the same result up to exact
/// ties in distance (a fused multiply-add on the device can round a tie the other way).
pub fn lloyd(
    gpu: Option<&GpuContext>,
    points: &[f32],
    d: usize,
    weights: &[f32],
    k: usize,
    centres: &[f32],
    max_iter: usize,
) -> Result<Batch> {
    let n = weights.len();
    assert_eq!(points.len(), n * d, "points are #N × d");
    if !(1..=MAX_D).contains(&d) {
        return Err(Error::numerical(format!(
            "k-means in {d} dimensions: the kernels take 1 to {MAX_D}"
        )));
    }
    assert!(
        k >= 1 && centres.len() % (k * d) == 0,
        "centres are R × k × d"
    );
    let r = centres.len() / (k * d);
    let Some(gpu) = gpu else {
        let mut c = centres.to_vec();
        let (mut labels, mut best) = assign_cpu(points, d, &c, k);
        let mut iterations = 0;
        for _ in 0..max_iter {
            iterations += 1;
            update_cpu(points, d, weights, &labels, k, &mut c);
            let (next, b) = assign_cpu(points, d, &c, k);
            let changed = next != labels;
            (labels, best) = (next, b);
            if !changed {
                break;
            }
        }
        return Ok(Batch {
            inertia: inertia(&best, weights, r),
            labels,
            centres: c,
            iterations,
        });
    };
    let pts = gpu.storage_from("kmeans.points", points)?;
    let w = gpu.storage_from("kmeans.weights", weights)?;
    lloyd_device(gpu, &pts, &w, weights, d, k, centres, max_iter)
}

/// [`lloyd`] for the rows `subset` of `table` (#V × d, row-major) weighted by `area` (#V):
/// on the device the table and the areas are bound where it holds them already
/// ([`GpuContext::storage_shared`]: the GPS embedding the device eigensolver left there) and
/// only the indices go up; the points are gathered there (`kmeans_gather`).
#[allow(clippy::too_many_arguments)]
pub fn lloyd_subset(
    gpu: Option<&GpuContext>,
    table: &[f32],
    d: usize,
    area: &[f32],
    subset: &[u32],
    k: usize,
    centres: &[f32],
    max_iter: usize,
) -> Result<Batch> {
    let gpu = match gpu {
        Some(g) if (1..=MAX_D).contains(&d) => g,
        // The twins (or the kernels' own refusal of d) on points gathered here.
        _ => {
            let (points, weights) = gather_cpu(subset, table, d, area);
            return lloyd(gpu, &points, d, &weights, k, centres, max_iter);
        }
    };
    // The host keeps only the weights (for the inertia); the points are gathered on the device.
    let weights: Vec<f32> = subset.iter().map(|&v| area[v as usize]).collect();
    let n = subset.len();
    let table_b = gpu.storage_shared("gps", table)?;
    let area_b = gpu.storage_shared("area", area)?;
    let idx = gpu.storage_from("kmeans.subset", subset)?;
    let pts = gpu.storage_zeroed::<f32>("kmeans.points", n * d)?;
    let w = gpu.storage_zeroed::<f32>("kmeans.weights", n)?;
    let params = gpu.uniform(
        "kmeans.gather",
        &Params {
            n_points: n as u32,
            d: d as u32,
            k: k as u32,
            n_restarts: 1,
        },
    )?;
    let kg = gpu.kernel(&GATHER)?;
    let mut enc = gpu.encoder("kmeans.gather");
    gpu.dispatch(
        &mut enc,
        &kg,
        &[&params, &idx, &table_b, &area_b, &pts, &w],
        n,
    );
    gpu.submit_wait(enc)?;
    lloyd_device(gpu, &pts, &w, &weights, d, k, centres, max_iter)
}

/// The device iterations of [`lloyd`] on points and weights already there (`weights` is the
/// host's copy, for the inertia).
#[allow(clippy::too_many_arguments)]
fn lloyd_device(
    gpu: &GpuContext,
    pts: &wgpu::Buffer,
    w: &wgpu::Buffer,
    weights: &[f32],
    d: usize,
    k: usize,
    centres: &[f32],
    max_iter: usize,
) -> Result<Batch> {
    let n = weights.len();
    let r = centres.len() / (k * d);
    let (ka, ku, kf) = (
        gpu.kernel(&ASSIGN)?,
        gpu.kernel(&UPDATE)?,
        gpu.kernel(&FINISH)?,
    );
    let nb = n.div_ceil(BLOCK).max(1);
    let uparams = gpu.uniform(
        "kmeans.update_params",
        &UpdateParams {
            n_points: n as u32,
            d: d as u32,
            k: k as u32,
            n_restarts: r as u32,
            n_blocks: nb as u32,
            ..Default::default()
        },
    )?;
    let partials = gpu.storage_zeroed::<f32>("kmeans.partials", r * k * nb * (MAX_D + 1))?;
    let params = gpu.uniform(
        "kmeans.params",
        &Params {
            n_points: n as u32,
            d: d as u32,
            k: k as u32,
            n_restarts: r as u32,
        },
    )?;
    let cen = gpu.storage_from("kmeans.centres", centres)?;
    let lab = gpu.storage_zeroed::<u32>("kmeans.labels", r * n)?;
    let best = gpu.storage_zeroed::<f32>("kmeans.best", r * n)?;
    let mut enc = gpu.encoder("kmeans.assign");
    gpu.dispatch(&mut enc, &ka, &[&params, pts, &cen, &lab, &best], r * n);
    let mut labels = gpu
        .submit_and_read::<u32>("kmeans.labels", enc, &[(&lab, r * n)])?
        .remove(0);
    let mut iterations = 0;
    for _ in 0..max_iter {
        iterations += 1;
        let mut enc = gpu.encoder("kmeans.step");
        gpu.dispatch(
            &mut enc,
            &ku,
            &[&uparams, pts, w, &lab, &partials],
            r * k * nb * 64,
        );
        gpu.dispatch(&mut enc, &kf, &[&uparams, &partials, &cen], r * k * d);
        gpu.dispatch(&mut enc, &ka, &[&params, pts, &cen, &lab, &best], r * n);
        let next = gpu
            .submit_and_read::<u32>("kmeans.labels", enc, &[(&lab, r * n)])?
            .remove(0);
        let changed = next != labels;
        labels = next;
        if !changed {
            break;
        }
    }
    let enc = gpu.encoder("kmeans.read");
    let mut out =
        gpu.submit_and_read::<f32>("kmeans.result", enc, &[(&cen, r * k * d), (&best, r * n)])?;
    let best_h = out
        .pop()
        .ok_or_else(|| Error::gpu("kmeans: missing readback"))?;
    let centres_h = out
        .pop()
        .ok_or_else(|| Error::gpu("kmeans: missing readback"))?;
    Ok(Batch {
        inertia: inertia(&best_h, weights, r),
        labels,
        centres: centres_h,
        iterations,
    })
}

/// Parameters of [`kmeans`].
#[derive(Clone, Debug)]
pub struct KmeansParams {
    /// Clusters.
    pub k: usize,
    /// Independent seedings; the lowest inertia wins.
    pub restarts: usize,
    /// Lloyd iterations at most per restart.
    pub max_iter: usize,
    /// Seed of the k-means++ sampling.
    pub seed: u64,
}

impl Default for KmeansParams {
    fn default() -> Self {
        KmeansParams {
            k: 6,
            restarts: 8,
            max_iter: 100,
            seed: 1,
        }
    }
}

/// A clustering.
#[derive(Clone, Debug)]
pub struct Clustering {
    /// #N cluster ids.
    pub labels: Vec<u32>,
    /// k × d centres, row-major.
    pub centres: Vec<f32>,
    /// Σ wᵢ ‖xᵢ − c(i)‖².
    pub inertia: f64,
    /// Lloyd iterations of the winning restart.
    pub iterations: usize,
}

/// Clusters `points` (#N × d, row-major) with weights (#N, non-negative: vertex areas, say):
/// `p.restarts` deterministic k-means++ seedings (the next centre drawn with probability ∝
/// w·D²), Lloyd's iterations for all of them at once on `gpu` or the CPU twins ([`lloyd`]),
/// and the restart of lowest weighted inertia (the first on a tie). Fails when d is outside
/// the kernels' 1..=[`MAX_D`].
pub fn kmeans(
    gpu: Option<&GpuContext>,
    points: &[f32],
    d: usize,
    weights: &[f64],
    p: &KmeansParams,
) -> Result<Clustering> {
    let n = weights.len();
    assert_eq!(points.len(), n * d, "points are #N × d");
    assert!(n >= p.k && p.k > 0, "need at least k points");
    let restarts = p.restarts.max(1);
    let mut rng = Rng(p.seed);
    let mut centres: Vec<f32> = Vec::with_capacity(restarts * p.k * d);
    for _ in 0..restarts {
        centres.extend(plus_plus(points, d, weights, p.k, &mut rng));
    }
    let w32: Vec<f32> = weights.iter().map(|&w| w as f32).collect();
    let batch = lloyd(gpu, points, d, &w32, p.k, &centres, p.max_iter)?;
    let best = (0..restarts)
        .min_by(|&a, &b| {
            batch.inertia[a]
                .total_cmp(&batch.inertia[b])
                .then(a.cmp(&b))
        })
        .expect("at least one restart");
    let kd = p.k * d;
    Ok(Clustering {
        labels: batch.labels[best * n..best * n + n].to_vec(),
        centres: batch.centres[best * kd..best * kd + kd].to_vec(),
        inertia: batch.inertia[best],
        iterations: batch.iterations,
    })
}

/// k-means++ seeding of `k` centres (k × d): the first uniformly, each next one with
/// probability ∝ w·D² (D the distance to the nearest centre so far).
fn plus_plus(points: &[f32], d: usize, weights: &[f64], k: usize, rng: &mut Rng) -> Vec<f32> {
    let n = weights.len();
    let dist2 =
        |a: &[f32], b: &[f32]| -> f32 { a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum() };
    let first = (rng.next_f32() * n as f32) as usize % n;
    let mut centres: Vec<f32> = points[first * d..first * d + d].to_vec();
    let mut d2: Vec<f32> = points
        .par_chunks(d)
        .map(|x| dist2(x, &centres[..d]))
        .collect();
    while centres.len() < k * d {
        let total: f64 = d2.iter().zip(weights).map(|(&a, &w)| a as f64 * w).sum();
        let mut target = rng.next_f32() as f64 * total;
        let mut pick = n - 1;
        for (i, (&a, &w)) in d2.iter().zip(weights).enumerate() {
            target -= a as f64 * w;
            if target <= 0.0 {
                pick = i;
                break;
            }
        }
        let c = points[pick * d..pick * d + d].to_vec();
        d2.par_iter_mut()
            .zip(points.par_chunks(d))
            .for_each(|(e, x)| *e = e.min(dist2(x, &c)));
        centres.extend(c);
    }
    centres
}

#[cfg(test)]
mod kmeans_tests {
    use super::*;

    #[test]
    fn recovers_separated_blobs_deterministically() {
        let mut r = Rng(3);
        let centres = [[0.0f32, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let mut pts = Vec::new();
        for c in &centres {
            for _ in 0..50 {
                pts.push(c[0] + r.next_f32() - 0.5);
                pts.push(c[1] + r.next_f32() - 0.5);
            }
        }
        let w = vec![1.0; 150];
        let p = KmeansParams {
            k: 3,
            ..Default::default()
        };
        let a = kmeans(None, &pts, 2, &w, &p).unwrap();
        let b = kmeans(None, &pts, 2, &w, &p).unwrap();
        assert_eq!(a.labels, b.labels, "deterministic for a seed");
        for blob in 0..3 {
            let l = &a.labels[blob * 50..blob * 50 + 50];
            assert!(l.iter().all(|&x| x == l[0]), "blob {blob} is one cluster");
        }
        assert!(a.inertia < 150.0 * 0.5);
    }

    #[test]
    fn assignment_breaks_ties_to_the_lower_centre() {
        let (labels, _) = assign_cpu(&[0.0, 0.0], 2, &[1.0, 0.0, -1.0, 0.0], 2);
        assert_eq!(labels, vec![0]);
    }
}
