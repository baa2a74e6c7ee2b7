//! The bone-heat solve on the GPU: preconditioned conjugate gradients for every joint's column at
//! once, (L + D) W = B, in f32.
//!
//! Plain Jacobi sweeps (what the user first asked for) need O(n) sweeps on a large mesh; CG with
//! the Jacobi preconditioner is built from the same pieces (a pass over the matrix, a diagonal
//! scaling, vector updates) and needs O(√κ): 575 iterations on armadillo-100k. Meshes of 5 000
//! vertices and more add a coarse level to the preconditioner ([`CoarseLevel`]: z = D⁻¹r +
//! P (PᵀAP)⁻¹ Pᵀ r, a smoothed-aggregation coarse space with about n/12 unknowns, factorised
//! once on the host), which makes the count nearly independent of the mesh: 50 iterations on
//! the MakeHuman file, 38 on armadillo-100k, 44 on armadillo-1m. Each iteration is one
//! [`HEAT_SPMM`] pass over L shared by all columns, two per-column reductions ([`HEAT_DOT`]
//! then [`HEAT_REDUCE`]), and the element-wise updates [`PCG_STEP`], [`PCG_DIR`], with bind
//! groups built once; the scalars α and β stay on the device. With the coarse level, r comes
//! back to the host after [`PCG_STEP`] and the corrected z goes back before the next reduction
//! (two submissions per iteration); without it, `CHECK_EVERY` iterations go in one submission
//! and only r·r comes back to test the stopping rule ‖r‖ ≤ tol·‖b‖ for every column. The
//! reductions use serial partial sums instead of workgroup barrier trees, which lavapipe runs
//! slowly (25 CesiumMan iterations: 1.37 s with the tree, 0.87 s serial, both measured on a
//! loaded machine).
//!
//! Each kernel has a CPU twin doing the same f32 operations in the same order; [`solve`] with
//! `gpu = None` runs the identical iteration on the twins (the reference the parity tests
//! compare the device against). Columns are solved in batches so that no block exceeds the
//! adapter's storage-binding limit (lavapipe: 128 MiB, i.e. 1M vertices × 32 joints).

use crate::error::Result;
use crate::gpu::{Binding, GpuContext, KernelDesc};
use crate::linalg::Csr;
use rayon::prelude::*;

/// Params shared by the element-wise kernels and the matrix product.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BlockParams {
    /// Rows (vertices).
    pub n_rows: u32,
    /// Columns (joints in this batch).
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Params of `heat_dot.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DotParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns.
    pub n_cols: u32,
    /// Rows per partial sum.
    pub chunk: u32,
    /// Partial sums per column.
    pub n_groups: u32,
}

/// `heat_spmm`: Y = (L + diag(d)) X, column-major blocks, one invocation per row.
pub const HEAT_SPMM: KernelDesc = KernelDesc {
    name: "heat_spmm",
    path: "shaders/skin/heat_spmm.wgsl",
    source: include_str!("../../shaders/skin/heat_spmm.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("val"),
        Binding::read("diag"),
        Binding::read("x"),
        Binding::read_write("y"),
    ],
    params: crate::params_layout!("Params", BlockParams, [n_rows, n_cols, _pad0, _pad1]),
};

/// `heat_dot`: per-column partial inner products.
pub const HEAT_DOT: KernelDesc = KernelDesc {
    name: "heat_dot",
    path: "shaders/skin/heat_dot.wgsl",
    source: include_str!("../../shaders/skin/heat_dot.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("a"),
        Binding::read("b"),
        Binding::read_write("partials"),
    ],
    params: crate::params_layout!("Params", DotParams, [n_rows, n_cols, chunk, n_groups]),
};

/// Params of `heat_reduce.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ReduceParams {
    /// Partials per column.
    pub n_groups: u32,
    /// Columns.
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// `heat_reduce`: the per-column totals of `heat_dot`'s partials.
pub const HEAT_REDUCE: KernelDesc = KernelDesc {
    name: "heat_reduce",
    path: "shaders/skin/heat_reduce.wgsl",
    source: include_str!("../../shaders/skin/heat_reduce.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("partials"),
        Binding::read_write("out"),
    ],
    params: crate::params_layout!("Params", ReduceParams, [n_groups, n_cols, _pad0, _pad1]),
};

/// `pcg_step`: x += αp, r −= αAp, z = r / diag(A).
pub const PCG_STEP: KernelDesc = KernelDesc {
    name: "pcg_step",
    path: "shaders/skin/pcg_step.wgsl",
    source: include_str!("../../shaders/skin/pcg_step.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("rz"),
        Binding::read("pap"),
        Binding::read("p"),
        Binding::read("ap"),
        Binding::read("inv_diag"),
        Binding::read_write("x"),
        Binding::read_write("r"),
        Binding::read_write("z"),
    ],
    params: crate::params_layout!("Params", BlockParams, [n_rows, n_cols, _pad0, _pad1]),
};

/// `pcg_dir`: p = z + βp.
pub const PCG_DIR: KernelDesc = KernelDesc {
    name: "pcg_dir",
    path: "shaders/skin/pcg_dir.wgsl",
    source: include_str!("../../shaders/skin/pcg_dir.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("rz_new"),
        Binding::read("rz_old"),
        Binding::read("z"),
        Binding::read_write("p"),
    ],
    params: crate::params_layout!("Params", BlockParams, [n_rows, n_cols, _pad0, _pad1]),
};

/// Partial sums per column in `heat_dot` at most; chunks grow instead.
const MAX_GROUPS: usize = 1024;

/// `(chunk, n_groups)` for `n` rows: chunks of at least 64 rows.
pub fn dot_grouping(n: usize) -> (usize, usize) {
    let chunk = n.div_ceil(MAX_GROUPS).max(64);
    (chunk, n.div_ceil(chunk).max(1))
}

/// CPU twin of `heat_spmm`.
pub fn spmm_cpu(row_ptr: &[u32], col: &[u32], val: &[f32], diag: &[f32], x: &[f32], y: &mut [f32]) {
    let n = diag.len();
    y.par_iter_mut().enumerate().for_each(|(t, out)| {
        let (c, i) = (t / n, t % n);
        let base = c * n;
        let mut acc = 0f32;
        for k in row_ptr[i] as usize..row_ptr[i + 1] as usize {
            acc += val[k] * x[base + col[k] as usize];
        }
        *out = acc + diag[i] * x[t];
    });
}

/// CPU twin of `heat_dot` then `heat_reduce`: the n_cols inner products.
pub fn dot_cpu(a: &[f32], b: &[f32], n: usize, n_cols: usize) -> Vec<f32> {
    let (chunk, groups) = dot_grouping(n);
    let mut partials = vec![0f32; groups * n_cols];
    partials
        .par_chunks_mut(n_cols)
        .enumerate()
        .for_each(|(g, row)| {
            for (c, out) in row.iter_mut().enumerate() {
                let mut acc = 0f32;
                for i in g * chunk..((g + 1) * chunk).min(n) {
                    acc += a[c * n + i] * b[c * n + i];
                }
                *out = acc;
            }
        });
    (0..n_cols)
        .map(|c| {
            let mut acc = 0f32;
            for g in 0..groups {
                acc += partials[g * n_cols + c];
            }
            acc
        })
        .collect()
}

/// CPU twin of `pcg_step`.
#[allow(clippy::too_many_arguments)]
pub fn step_cpu(
    rz: &[f32],
    pap: &[f32],
    p: &[f32],
    ap: &[f32],
    inv_diag: &[f32],
    x: &mut [f32],
    r: &mut [f32],
    z: &mut [f32],
) {
    let n = inv_diag.len();
    x.par_iter_mut()
        .zip(r.par_iter_mut())
        .zip(z.par_iter_mut())
        .enumerate()
        .for_each(|(t, ((xt, rt), zt))| {
            let (c, i) = (t / n, t % n);
            let alpha = if pap[c] > 0.0 && rz[c] != 0.0 {
                rz[c] / pap[c]
            } else {
                0.0
            };
            *xt += alpha * p[t];
            *rt -= alpha * ap[t];
            *zt = *rt * inv_diag[i];
        });
}

/// CPU twin of `pcg_dir`.
pub fn dir_cpu(rz_new: &[f32], rz_old: &[f32], z: &[f32], p: &mut [f32]) {
    let n = z.len() / rz_new.len().max(1);
    p.par_iter_mut().enumerate().for_each(|(t, pt)| {
        let c = t / n;
        let beta = if rz_old[c] != 0.0 {
            rz_new[c] / rz_old[c]
        } else {
            0.0
        };
        *pt = z[t] + beta * *pt;
    });
}

/// Stopping rule and limits of [`solve`].
#[derive(Clone, Debug)]
pub struct PcgParams {
    /// Stop when ‖r‖ ≤ tol·‖b‖ for every column (the recurrence's residual, f32).
    pub tol: f64,
    /// Iterations at most.
    pub max_iter: usize,
    /// Meshes with at least this many vertices get the two-level preconditioner
    /// ([`CoarseLevel`]); smaller ones (and 0 = never) plain Jacobi.
    pub coarse_from: usize,
}

impl Default for PcgParams {
    fn default() -> Self {
        PcgParams {
            tol: 1e-5,
            max_iter: 20_000,
            coarse_from: 5_000,
        }
    }
}

/// The coarse level of the two-level preconditioner z = D⁻¹ r + P (Pᵀ A P)⁻¹ Pᵀ r (additive, so
/// symmetric positive definite like A): a smoothed-aggregation coarse space
/// ([`crate::linalg::aggregation`]) and a Cholesky factor of its Galerkin operator, applied on
/// the host between device iterations. Jacobi alone leaves the smooth error, which CG needs
/// O(√κ) ∝ O(mesh resolution) iterations to remove; the coarse space removes it. One level of
/// aggregation (about n/12 unknowns) was measured against two (about n/130) on the CPU twins:
/// armadillo-100k 38 against 110 iterations (plain Jacobi: 575), armadillo-1m 44 against 131.
pub struct CoarseLevel {
    p: crate::linalg::aggregation::Prolongation,
    llt: crate::linalg::cholesky::Cholesky,
}

impl CoarseLevel {
    /// For A = L + diag(d): one level of aggregation.
    pub fn new(l: &Csr, d: &[f64]) -> Result<CoarseLevel> {
        use crate::linalg::aggregation::{galerkin, prolongation};
        let a = l.with_diagonal(d);
        let p = prolongation(&a, a.n);
        let ac = galerkin(&a, &p);
        let zero = vec![0f64; ac.n];
        let llt =
            crate::linalg::cholesky::Cholesky::with_diagonal(&ac, &zero, "the coarse heat system")?;
        Ok(CoarseLevel { p, llt })
    }

    /// Coarse unknowns.
    pub fn size(&self) -> usize {
        self.p.nc
    }

    /// z += P (Pᵀ A P)⁻¹ Pᵀ r for each of the `nc` column-major columns of `r` (n rows each).
    pub fn correct(&self, r: &[f32], z: &mut [f32], nc: usize) {
        let n = self.p.n();
        let cols: Vec<Vec<f64>> = (0..nc)
            .into_par_iter()
            .map(|c| {
                let rc: Vec<f64> = r[c * n..(c + 1) * n].iter().map(|&v| v as f64).collect();
                self.p.restrict(&rc)
            })
            .collect();
        let mut m = faer::Mat::<f64>::from_fn(self.p.nc, nc, |i, c| cols[c][i]);
        self.llt.solve(m.as_mut());
        z.par_chunks_mut(n).enumerate().for_each(|(c, zc)| {
            let y: Vec<f64> = m.col(c).iter().copied().collect();
            for (zi, v) in zc.iter_mut().zip(self.p.apply(&y)) {
                *zi += v as f32;
            }
        });
    }
}

/// What [`solve`] did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PcgInfo {
    /// Where it ran: the adapter's name, or "cpu twins".
    pub device: String,
    /// Iterations of the slowest batch.
    pub iterations: usize,
    /// Columns per batch (the storage-binding limit).
    pub batch_columns: usize,
    /// Whether every column met the tolerance.
    pub converged: bool,
    /// Seconds of the whole device solve (uploads, iterations, read-back).
    pub seconds: f64,
    /// Unknowns of the two-level preconditioner's coarse space (0: plain Jacobi).
    pub coarse_unknowns: usize,
}

/// Iterations between convergence checks (one read-back of n_cols floats).
const CHECK_EVERY: usize = 25;

/// Solves (L + diag(d)) X = B for the column-major `rhs` (n × n_cols) from the start `x0` (same
/// shape), on `gpu` or, with `None`, on the kernels' CPU twins. Returns X in f64.
pub fn solve(
    gpu: Option<&GpuContext>,
    l: &Csr,
    diag: &[f64],
    rhs: &[f64],
    x0: &[f64],
    p: &PcgParams,
) -> Result<(Vec<f64>, PcgInfo)> {
    let n = l.n;
    let cols = rhs.len() / n.max(1);
    let val: Vec<f32> = l.val.iter().map(|&v| v as f32).collect();
    let d32: Vec<f32> = diag.iter().map(|&v| v as f32).collect();
    let inv: Vec<f32> = (0..n)
        .map(|i| {
            let (c, v) = l.row(i);
            let k = c.binary_search(&(i as u32)).expect("diagonal stored");
            (1.0 / (v[k] + diag[i])) as f32
        })
        .collect();
    let coarse = if p.coarse_from > 0 && n >= p.coarse_from {
        Some(CoarseLevel::new(l, diag)?)
    } else {
        None
    };
    let limit = gpu.map_or(u64::MAX, |g| g.max_binding_bytes());
    let coarse_unknowns = coarse.as_ref().map_or(0, CoarseLevel::size);
    let batch = ((limit / (4 * n.max(1) as u64)) as usize).clamp(1, cols.max(1));
    let mut out = vec![0f64; rhs.len()];
    let mut info = PcgInfo {
        device: gpu.map_or("cpu twins".into(), |g| g.info.name.clone()),
        batch_columns: batch,
        converged: true,
        coarse_unknowns,
        ..Default::default()
    };
    let mut c0 = 0;
    while c0 < cols {
        let nc = batch.min(cols - c0);
        let b: Vec<f32> = rhs[c0 * n..(c0 + nc) * n]
            .iter()
            .map(|&v| v as f32)
            .collect();
        let x: Vec<f32> = x0[c0 * n..(c0 + nc) * n]
            .iter()
            .map(|&v| v as f32)
            .collect();
        // r = b − A x0 in f64 on the host (once).
        let mut r = vec![0f32; nc * n];
        let mut ax = vec![0f64; n];
        for c in 0..nc {
            let (x0c, bc) = (
                &x0[(c0 + c) * n..(c0 + c + 1) * n],
                &rhs[(c0 + c) * n..(c0 + c + 1) * n],
            );
            l.mul_vec(x0c, &mut ax);
            for i in 0..n {
                r[c * n + i] = (bc[i] - ax[i] - diag[i] * x0c[i]) as f32;
            }
        }
        let bb: Vec<f64> = (0..nc)
            .map(|c| {
                b[c * n..(c + 1) * n]
                    .iter()
                    .map(|&v| (v as f64).powi(2))
                    .sum()
            })
            .collect();
        let (xs, iters, ok) = match gpu {
            Some(g) => run_gpu(g, l, &val, &d32, &inv, x, r, &bb, nc, p, coarse.as_ref())?,
            None => run_cpu(l, &val, &d32, &inv, x, r, &bb, nc, p, coarse.as_ref()),
        };
        for (o, v) in out[c0 * n..(c0 + nc) * n].iter_mut().zip(&xs) {
            *o = *v as f64;
        }
        info.iterations = info.iterations.max(iters);
        info.converged &= ok;
        c0 += nc;
    }
    Ok((out, info))
}

fn converged(rr: &[f32], bb: &[f64], tol: f64) -> bool {
    rr.iter()
        .zip(bb)
        .all(|(&r, &b)| (r as f64) <= tol * tol * b || b == 0.0)
}

#[allow(clippy::too_many_arguments)]
fn run_cpu(
    l: &Csr,
    val: &[f32],
    diag: &[f32],
    inv: &[f32],
    mut x: Vec<f32>,
    mut r: Vec<f32>,
    bb: &[f64],
    nc: usize,
    p: &PcgParams,
    coarse: Option<&CoarseLevel>,
) -> (Vec<f32>, usize, bool) {
    let n = l.n;
    let mut z: Vec<f32> = r.iter().enumerate().map(|(t, &v)| v * inv[t % n]).collect();
    if let Some(cl) = coarse {
        cl.correct(&r, &mut z, nc);
    }
    let mut dir = z.clone();
    let mut ap = vec![0f32; nc * n];
    let mut rz = dot_cpu(&r, &z, n, nc);
    let every = if coarse.is_some() { 1 } else { CHECK_EVERY };
    for it in 0..p.max_iter {
        if it % every == 0 && converged(&dot_cpu(&r, &r, n, nc), bb, p.tol) {
            return (x, it, true);
        }
        spmm_cpu(&l.row_ptr, &l.col, val, diag, &dir, &mut ap);
        let pap = dot_cpu(&dir, &ap, n, nc);
        step_cpu(&rz, &pap, &dir, &ap, inv, &mut x, &mut r, &mut z);
        if let Some(cl) = coarse {
            cl.correct(&r, &mut z, nc);
        }
        let rz_new = dot_cpu(&r, &z, n, nc);
        dir_cpu(&rz_new, &rz, &z, &mut dir);
        rz = rz_new;
    }
    let ok = converged(&dot_cpu(&r, &r, n, nc), bb, p.tol);
    (x, p.max_iter, ok)
}

#[allow(clippy::too_many_arguments)]
fn run_gpu(
    g: &GpuContext,
    l: &Csr,
    val: &[f32],
    diag: &[f32],
    inv: &[f32],
    x: Vec<f32>,
    r: Vec<f32>,
    bb: &[f64],
    nc: usize,
    p: &PcgParams,
    coarse: Option<&CoarseLevel>,
) -> Result<(Vec<f32>, usize, bool)> {
    let n = l.n;
    let mut z0: Vec<f32> = r.iter().enumerate().map(|(t, &v)| v * inv[t % n]).collect();
    if let Some(cl) = coarse {
        cl.correct(&r, &mut z0, nc);
    }
    let r_host = r.clone();
    let inv_host: &[f32] = inv;
    let (k_spmm, k_dot, k_red, k_step, k_dir) = (
        g.kernel(&HEAT_SPMM)?,
        g.kernel(&HEAT_DOT)?,
        g.kernel(&HEAT_REDUCE)?,
        g.kernel(&PCG_STEP)?,
        g.kernel(&PCG_DIR)?,
    );
    let row_ptr = g.storage_from("heat.row_ptr", &l.row_ptr)?;
    let col = g.storage_from("heat.col", &l.col)?;
    let val = g.storage_from("heat.val", val)?;
    let diag = g.storage_from("heat.diag", diag)?;
    let inv = g.storage_from("heat.inv_diag", inv)?;
    let xb = g.storage_from("heat.x", &x)?;
    let rb = g.storage_from("heat.r", &r)?;
    let zb = g.storage_from("heat.z", &z0)?;
    let pb = g.storage_from("heat.p", &z0)?;
    let apb = g.storage_zeroed::<f32>("heat.ap", nc * n)?;
    let (chunk, groups) = dot_grouping(n);
    let partials = g.storage_zeroed::<f32>("heat.partials", groups * nc)?;
    let rz = [
        g.storage_zeroed::<f32>("heat.rz0", nc)?,
        g.storage_zeroed::<f32>("heat.rz1", nc)?,
    ];
    let pap = g.storage_zeroed::<f32>("heat.pap", nc)?;
    let rr = g.storage_zeroed::<f32>("heat.rr", nc)?;
    let block = g.uniform(
        "heat.block",
        &BlockParams {
            n_rows: n as u32,
            n_cols: nc as u32,
            ..Default::default()
        },
    )?;
    let dotp = g.uniform(
        "heat.dot",
        &DotParams {
            n_rows: n as u32,
            n_cols: nc as u32,
            chunk: chunk as u32,
            n_groups: groups as u32,
        },
    )?;
    let redp = g.uniform(
        "heat.reduce",
        &ReduceParams {
            n_groups: groups as u32,
            n_cols: nc as u32,
            ..Default::default()
        },
    )?;
    let elems = n * nc;
    let dot_threads = groups * nc;
    // Bind groups built once; rz ping-pongs between two buffers.
    let bg = |k: &crate::gpu::Kernel, b: &[&wgpu::Buffer]| g.bind(k, b);
    let red = |out: &wgpu::Buffer| bg(&k_red, &[&redp, &partials, out]);
    let dot_rz = bg(&k_dot, &[&dotp, &rb, &zb, &partials]);
    let dot_rr = bg(&k_dot, &[&dotp, &rb, &rb, &partials]);
    let dot_pap = bg(&k_dot, &[&dotp, &pb, &apb, &partials]);
    let red_rz = [red(&rz[0]), red(&rz[1])];
    let red_rr = red(&rr);
    let red_pap = red(&pap);
    let spmm = bg(&k_spmm, &[&block, &row_ptr, &col, &val, &diag, &pb, &apb]);
    let step = [
        bg(
            &k_step,
            &[&block, &rz[0], &pap, &pb, &apb, &inv, &xb, &rb, &zb],
        ),
        bg(
            &k_step,
            &[&block, &rz[1], &pap, &pb, &apb, &inv, &xb, &rb, &zb],
        ),
    ];
    let dir = [
        bg(&k_dir, &[&block, &rz[1], &rz[0], &zb, &pb]),
        bg(&k_dir, &[&block, &rz[0], &rz[1], &zb, &pb]),
    ];
    let mut enc = g.encoder("heat.init");
    g.pass(
        &mut enc,
        "heat.init",
        &[(&k_dot, &dot_rz, dot_threads), (&k_red, &red_rz[0], nc)],
    );
    g.submit_wait(enc)?;
    let mut cur = 0;
    let mut it = 0;
    if let Some(cl) = coarse {
        // Two-level: every iteration, r comes back, the host adds the coarse correction to
        // z = D⁻¹r and sends z over; the rest stays on the device. The stopping rule is tested
        // on the host's copy of r (the twins' r·r, so both paths stop alike).
        let mut r = r_host;
        loop {
            if converged(&dot_cpu(&r, &r, n, nc), bb, p.tol) {
                break;
            }
            if it >= p.max_iter {
                let out =
                    g.submit_and_read::<f32>("bone-heat CG", g.encoder("heat.x"), &[(&xb, elems)])?;
                return Ok((out.into_iter().next().unwrap_or_default(), it, false));
            }
            let mut enc = g.encoder("heat.step");
            g.pass(
                &mut enc,
                "heat.step",
                &[
                    (&*k_spmm, &spmm, n),
                    (&*k_dot, &dot_pap, dot_threads),
                    (&*k_red, &red_pap, nc),
                    (&*k_step, &step[cur], n),
                ],
            );
            r = g
                .submit_and_read::<f32>("bone-heat CG", enc, &[(&rb, elems)])?
                .into_iter()
                .next()
                .unwrap_or_default();
            let mut z: Vec<f32> = r
                .iter()
                .enumerate()
                .map(|(t, &v)| v * inv_host[t % n])
                .collect();
            cl.correct(&r, &mut z, nc);
            g.queue.write_buffer(&zb, 0, bytemuck::cast_slice(&z));
            let mut enc = g.encoder("heat.dir");
            g.pass(
                &mut enc,
                "heat.dir",
                &[
                    (&*k_dot, &dot_rz, dot_threads),
                    (&*k_red, &red_rz[1 - cur], nc),
                    (&*k_dir, &dir[cur], n),
                ],
            );
            g.submit_wait(enc)?;
            cur = 1 - cur;
            it += 1;
        }
        let out = g.submit_and_read::<f32>("bone-heat CG", g.encoder("heat.x"), &[(&xb, elems)])?;
        return Ok((out.into_iter().next().unwrap_or_default(), it, true));
    }
    drop(r_host);
    loop {
        let mut enc = g.encoder("heat.check");
        g.pass(
            &mut enc,
            "heat.check",
            &[(&k_dot, &dot_rr, dot_threads), (&k_red, &red_rr, nc)],
        );
        let back = g.submit_and_read::<f32>("bone-heat CG", enc, &[(&rr, nc)])?;
        if converged(&back[0], bb, p.tol) {
            break;
        }
        if it >= p.max_iter {
            let out =
                g.submit_and_read::<f32>("bone-heat CG", g.encoder("heat.x"), &[(&xb, elems)])?;
            return Ok((out.into_iter().next().unwrap_or_default(), it, false));
        }
        let mut work = Vec::new();
        for _ in 0..CHECK_EVERY.min(p.max_iter - it) {
            // rz[cur] holds r·z of the current residual; the new one goes to rz[1 - cur].
            work.extend_from_slice(&[
                (&*k_spmm, &spmm, n),
                (&*k_dot, &dot_pap, dot_threads),
                (&*k_red, &red_pap, nc),
                (&*k_step, &step[cur], n),
                (&*k_dot, &dot_rz, dot_threads),
                (&*k_red, &red_rz[1 - cur], nc),
                (&*k_dir, &dir[cur], n),
            ]);
            cur = 1 - cur;
            it += 1;
        }
        let mut enc = g.encoder("heat.iterations");
        g.pass(&mut enc, "heat.iterations", &work);
        g.submit_wait(enc)?;
    }
    let out = g.submit_and_read::<f32>("bone-heat CG", g.encoder("heat.x"), &[(&xb, elems)])?;
    Ok((out.into_iter().next().unwrap_or_default(), it, true))
}
