//! (L + D) X = B on the GPU, D diagonal: preconditioned conjugate gradients for many columns at
//! once, in f32. The bone-heat solve (every joint's column, D = MH) and the GPU eigensolver's
//! preconditioner (D = σM, [`crate::spectral::gpu`]) use it.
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
use crate::gpu::{Binding, Bound, GpuContext, Kernel, KernelDesc};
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
    path: "shaders/linalg/heat_spmm.wgsl",
    source: include_str!("../../shaders/linalg/heat_spmm.wgsl"),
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
    path: "shaders/linalg/heat_dot.wgsl",
    source: include_str!("../../shaders/linalg/heat_dot.wgsl"),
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
    path: "shaders/linalg/heat_reduce.wgsl",
    source: include_str!("../../shaders/linalg/heat_reduce.wgsl"),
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
    path: "shaders/linalg/pcg_step.wgsl",
    source: include_str!("../../shaders/linalg/pcg_step.wgsl"),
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
    path: "shaders/linalg/pcg_dir.wgsl",
    source: include_str!("../../shaders/linalg/pcg_dir.wgsl"),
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
    System::new(l, diag, p)?.solve(gpu, rhs, x0)
}

/// A system (L + diag(d)) X = B prepared for [`solve`]: its f32 entries, the Jacobi scaling and
/// the coarse level (factorised once), so that a caller solving it for many right-hand sides
/// (the GPU eigensolver's preconditioner, every LOBPCG step) prepares it once.
pub struct System<'a> {
    l: &'a Csr,
    diag: &'a [f64],
    p: PcgParams,
    val: Vec<f32>,
    d32: Vec<f32>,
    inv: Vec<f32>,
    coarse: Option<CoarseLevel>,
}

impl<'a> System<'a> {
    /// Prepares (L + diag(`diag`)) for [`System::solve`] with the stopping rule and limits `p`.
    pub fn new(l: &'a Csr, diag: &'a [f64], p: &PcgParams) -> Result<System<'a>> {
        let n = l.n;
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
        Ok(System {
            l,
            diag,
            p: p.clone(),
            val,
            d32,
            inv,
            coarse,
        })
    }

    /// [`solve`] of this system for `rhs` from `x0`.
    pub fn solve(
        &self,
        gpu: Option<&GpuContext>,
        rhs: &[f64],
        x0: &[f64],
    ) -> Result<(Vec<f64>, PcgInfo)> {
        let System {
            l,
            diag,
            ref p,
            ref val,
            ref d32,
            ref inv,
            ref coarse,
        } = *self;
        let n = l.n;
        let cols = rhs.len() / n.max(1);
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
                Some(g) => run_gpu(g, l, val, d32, inv, x, r, &bb, nc, p, coarse.as_ref())?,
                None => run_cpu(l, val, d32, inv, x, r, &bb, nc, p, coarse.as_ref()),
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

/// The device's iteration for one batch of `nc` columns from x and r = b − A x (host copies),
/// returning X, the iterations run and whether every column converged. With `coarse`, each
/// iteration sends r back for the host's coarse correction
/// ([`DeviceCg::iterate_two_level`]); without it, [`CHECK_EVERY`] iterations go in one
/// submission ([`DeviceCg::iterate_jacobi`]).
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
    let kernels = CgKernels::load(g)?;
    let buffers = CgBuffers::upload(
        g,
        l,
        CgStart {
            val,
            diag,
            inv,
            x: &x,
            r: &r,
            z: &z0,
        },
        nc,
    )?;
    let bindings = CgBindings::new(g, &kernels, &buffers);
    let cg = DeviceCg {
        g,
        k: kernels,
        b: buffers,
        bind: bindings,
        n,
        nc,
    };
    cg.init()?;
    match coarse {
        Some(cl) => cg.iterate_two_level(cl, r, inv, bb, p),
        None => cg.iterate_jacobi(bb, p),
    }
}

/// The five kernels of the device iteration.
struct CgKernels {
    spmm: std::sync::Arc<Kernel>,
    dot: std::sync::Arc<Kernel>,
    reduce: std::sync::Arc<Kernel>,
    step: std::sync::Arc<Kernel>,
    dir: std::sync::Arc<Kernel>,
}

impl CgKernels {
    /// [`HEAT_SPMM`], [`HEAT_DOT`], [`HEAT_REDUCE`], [`PCG_STEP`] and [`PCG_DIR`] on `g`.
    fn load(g: &GpuContext) -> Result<CgKernels> {
        Ok(CgKernels {
            spmm: g.kernel(&HEAT_SPMM)?,
            dot: g.kernel(&HEAT_DOT)?,
            reduce: g.kernel(&HEAT_REDUCE)?,
            step: g.kernel(&PCG_STEP)?,
            dir: g.kernel(&PCG_DIR)?,
        })
    }
}

/// The host data a batch's device iteration starts from (f32, column-major blocks).
struct CgStart<'a> {
    /// L's values.
    val: &'a [f32],
    /// The diagonal d of A = L + diag(d).
    diag: &'a [f32],
    /// 1 / diag(A).
    inv: &'a [f32],
    /// The start x.
    x: &'a [f32],
    /// r = b − A x.
    r: &'a [f32],
    /// The preconditioned residual z, also the first direction p.
    z: &'a [f32],
}

/// The device buffers of one batch.
struct CgBuffers {
    row_ptr: wgpu::Buffer,
    col: wgpu::Buffer,
    val: wgpu::Buffer,
    diag: wgpu::Buffer,
    inv: wgpu::Buffer,
    x: wgpu::Buffer,
    r: wgpu::Buffer,
    z: wgpu::Buffer,
    p: wgpu::Buffer,
    ap: wgpu::Buffer,
    /// `heat_dot`'s partial sums.
    partials: wgpu::Buffer,
    /// r·z of the current and of the next residual (they swap every iteration).
    rz: [wgpu::Buffer; 2],
    pap: wgpu::Buffer,
    rr: wgpu::Buffer,
    /// [`BlockParams`].
    block: wgpu::Buffer,
    /// [`DotParams`].
    dot: wgpu::Buffer,
    /// [`ReduceParams`].
    reduce: wgpu::Buffer,
}

impl CgBuffers {
    /// Uploads L's pattern and the `start` data, and makes the scratch buffers and the params
    /// for `nc` columns.
    fn upload(g: &GpuContext, l: &Csr, start: CgStart<'_>, nc: usize) -> Result<CgBuffers> {
        let n = l.n;
        let row_ptr = g.storage_from("heat.row_ptr", &l.row_ptr)?;
        let col = g.storage_from("heat.col", &l.col)?;
        let val = g.storage_from("heat.val", start.val)?;
        let diag = g.storage_from("heat.diag", start.diag)?;
        let inv = g.storage_from("heat.inv_diag", start.inv)?;
        let x = g.storage_from("heat.x", start.x)?;
        let r = g.storage_from("heat.r", start.r)?;
        let z = g.storage_from("heat.z", start.z)?;
        let p = g.storage_from("heat.p", start.z)?;
        let ap = g.storage_zeroed::<f32>("heat.ap", nc * n)?;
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
        let dot = g.uniform(
            "heat.dot",
            &DotParams {
                n_rows: n as u32,
                n_cols: nc as u32,
                chunk: chunk as u32,
                n_groups: groups as u32,
            },
        )?;
        let reduce = g.uniform(
            "heat.reduce",
            &ReduceParams {
                n_groups: groups as u32,
                n_cols: nc as u32,
                ..Default::default()
            },
        )?;
        Ok(CgBuffers {
            row_ptr,
            col,
            val,
            diag,
            inv,
            x,
            r,
            z,
            p,
            ap,
            partials,
            rz,
            pap,
            rr,
            block,
            dot,
            reduce,
        })
    }
}

/// The bind groups of the iteration, built once. rz ping-pongs between two buffers: `step` and
/// `dir` are indexed by the one holding the current residual's r·z (`cur`), `red_rz` by the one
/// it writes.
struct CgBindings {
    dot_rz: Bound,
    dot_rr: Bound,
    dot_pap: Bound,
    /// The reduction of r·z into `rz[0]`, `rz[1]`.
    red_rz: [Bound; 2],
    red_rr: Bound,
    red_pap: Bound,
    spmm: Bound,
    /// The step with α from `rz[0]`, `rz[1]`.
    step: [Bound; 2],
    /// The direction update with β = `rz[1]` / `rz[0]`, then `rz[0]` / `rz[1]`.
    dir: [Bound; 2],
}

impl CgBindings {
    /// Binds `b`'s buffers to the kernels `k`.
    fn new(g: &GpuContext, k: &CgKernels, b: &CgBuffers) -> CgBindings {
        let bg = |k: &Kernel, b: &[&wgpu::Buffer]| g.bind(k, b);
        let red = |out: &wgpu::Buffer| bg(&k.reduce, &[&b.reduce, &b.partials, out]);
        let dot_rz = bg(&k.dot, &[&b.dot, &b.r, &b.z, &b.partials]);
        let dot_rr = bg(&k.dot, &[&b.dot, &b.r, &b.r, &b.partials]);
        let dot_pap = bg(&k.dot, &[&b.dot, &b.p, &b.ap, &b.partials]);
        let red_rz = [red(&b.rz[0]), red(&b.rz[1])];
        let red_rr = red(&b.rr);
        let red_pap = red(&b.pap);
        let spmm = bg(
            &k.spmm,
            &[&b.block, &b.row_ptr, &b.col, &b.val, &b.diag, &b.p, &b.ap],
        );
        let step = [0, 1].map(|i| {
            bg(
                &k.step,
                &[
                    &b.block, &b.rz[i], &b.pap, &b.p, &b.ap, &b.inv, &b.x, &b.r, &b.z,
                ],
            )
        });
        let dir = [
            bg(&k.dir, &[&b.block, &b.rz[1], &b.rz[0], &b.z, &b.p]),
            bg(&k.dir, &[&b.block, &b.rz[0], &b.rz[1], &b.z, &b.p]),
        ];
        CgBindings {
            dot_rz,
            dot_rr,
            dot_pap,
            red_rz,
            red_rr,
            red_pap,
            spmm,
            step,
            dir,
        }
    }
}

/// One batch's iteration on the device: `nc` columns of `n` rows.
struct DeviceCg<'a> {
    g: &'a GpuContext,
    k: CgKernels,
    b: CgBuffers,
    bind: CgBindings,
    n: usize,
    nc: usize,
}

/// One dispatch: kernel, bind group, invocations.
type Work<'a> = (&'a Kernel, &'a Bound, usize);

impl DeviceCg<'_> {
    /// Invocations of `heat_dot`.
    fn dot_threads(&self) -> usize {
        dot_grouping(self.n).1 * self.nc
    }

    /// rz[0] = r·z of the start.
    fn init(&self) -> Result<()> {
        let (g, k, bind) = (self.g, &self.k, &self.bind);
        let mut enc = g.encoder("heat.init");
        g.pass(
            &mut enc,
            "heat.init",
            &[
                (&k.dot, &bind.dot_rz, self.dot_threads()),
                (&k.reduce, &bind.red_rz[0], self.nc),
            ],
        );
        g.submit_wait(enc)
    }

    /// x += αp, r −= αAp, z = D⁻¹r with rz[`cur`] holding the current r·z: A p, p·Ap, the step.
    fn step_work(&self, cur: usize) -> [Work<'_>; 4] {
        let (k, bind) = (&self.k, &self.bind);
        [
            (&*k.spmm, &bind.spmm, self.n),
            (&*k.dot, &bind.dot_pap, self.dot_threads()),
            (&*k.reduce, &bind.red_pap, self.nc),
            (&*k.step, &bind.step[cur], self.n),
        ]
    }

    /// The new r·z into rz[1 − `cur`] and p = z + βp.
    fn dir_work(&self, cur: usize) -> [Work<'_>; 3] {
        let (k, bind) = (&self.k, &self.bind);
        [
            (&*k.dot, &bind.dot_rz, self.dot_threads()),
            (&*k.reduce, &bind.red_rz[1 - cur], self.nc),
            (&*k.dir, &bind.dir[cur], self.n),
        ]
    }

    /// X read back.
    fn read_x(&self) -> Result<Vec<f32>> {
        let g = self.g;
        let out = g.submit_and_read::<f32>(
            "bone-heat CG",
            g.encoder("heat.x"),
            &[(&self.b.x, self.n * self.nc)],
        )?;
        Ok(out.into_iter().next().unwrap_or_default())
    }

    /// Two-level: every iteration, r comes back, the host adds `cl`'s coarse correction to
    /// z = D⁻¹r (`inv_host`) and sends z over; the rest stays on the device. The stopping rule
    /// is tested on the host's copy of r (`r`, the start's; the twins' r·r, so both paths stop
    /// alike).
    fn iterate_two_level(
        &self,
        cl: &CoarseLevel,
        mut r: Vec<f32>,
        inv_host: &[f32],
        bb: &[f64],
        p: &PcgParams,
    ) -> Result<(Vec<f32>, usize, bool)> {
        let (g, n, nc) = (self.g, self.n, self.nc);
        let mut cur = 0;
        let mut it = 0;
        loop {
            if converged(&dot_cpu(&r, &r, n, nc), bb, p.tol) {
                break;
            }
            if it >= p.max_iter {
                return Ok((self.read_x()?, it, false));
            }
            let mut enc = g.encoder("heat.step");
            g.pass(&mut enc, "heat.step", &self.step_work(cur));
            r = g
                .submit_and_read::<f32>("bone-heat CG", enc, &[(&self.b.r, n * nc)])?
                .into_iter()
                .next()
                .unwrap_or_default();
            let mut z: Vec<f32> = r
                .iter()
                .enumerate()
                .map(|(t, &v)| v * inv_host[t % n])
                .collect();
            cl.correct(&r, &mut z, nc);
            g.write(&self.b.z, 0, &z);
            let mut enc = g.encoder("heat.dir");
            g.pass(&mut enc, "heat.dir", &self.dir_work(cur));
            g.submit_wait(enc)?;
            cur = 1 - cur;
            it += 1;
        }
        Ok((self.read_x()?, it, true))
    }

    /// Jacobi only: [`CHECK_EVERY`] iterations per submission, then r·r comes back for the
    /// stopping rule.
    fn iterate_jacobi(&self, bb: &[f64], p: &PcgParams) -> Result<(Vec<f32>, usize, bool)> {
        let (g, k, bind, nc) = (self.g, &self.k, &self.bind, self.nc);
        let mut cur = 0;
        let mut it = 0;
        loop {
            let mut enc = g.encoder("heat.check");
            g.pass(
                &mut enc,
                "heat.check",
                &[
                    (&k.dot, &bind.dot_rr, self.dot_threads()),
                    (&k.reduce, &bind.red_rr, nc),
                ],
            );
            let back = g.submit_and_read::<f32>("bone-heat CG", enc, &[(&self.b.rr, nc)])?;
            if converged(&back[0], bb, p.tol) {
                break;
            }
            if it >= p.max_iter {
                return Ok((self.read_x()?, it, false));
            }
            let mut work = Vec::new();
            for _ in 0..CHECK_EVERY.min(p.max_iter - it) {
                // rz[cur] holds r·z of the current residual; the new one goes to rz[1 - cur].
                work.extend_from_slice(&self.step_work(cur));
                work.extend_from_slice(&self.dir_work(cur));
                cur = 1 - cur;
                it += 1;
            }
            let mut enc = g.encoder("heat.iterations");
            g.pass(&mut enc, "heat.iterations", &work);
            g.submit_wait(enc)?;
        }
        Ok((self.read_x()?, it, true))
    }
}
