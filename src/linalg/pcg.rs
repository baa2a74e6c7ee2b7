//! (L + D) X = B on the GPU, D diagonal: preconditioned conjugate gradients for many columns at
//! once, in f32. The bone-heat solve (every joint's column, D = MH) and the GPU eigensolver's
//! preconditioner (D = σM, [`crate::spectral::gpu`]) use it.
//!
//! Plain Jacobi sweeps (what the user first asked for) need O(n) sweeps on a large mesh; CG with
//! the Jacobi preconditioner is built from the same pieces (a pass over the matrix, a diagonal
//! scaling, vector updates) and needs O(√κ): 575 iterations on armadillo-100k. Meshes of 5 000
//! vertices and more (the eigensolver's preconditioner: 2 000) are preconditioned by a
//! smoothed-aggregation multigrid V-cycle instead ([`crate::linalg::multigrid`]), which makes
//! the count nearly independent of the mesh: 32 iterations on the MakeHuman file and on the
//! armadillo scan (the earlier two-level preconditioner with a host-side coarse solve: 50 on
//! the MakeHuman file). Each iteration is one [`HEAT_SPMM`] pass over L shared by all columns,
//! two per-column reductions ([`HEAT_DOT`] then [`HEAT_REDUCE`]), the element-wise updates
//! [`PCG_STEP`], [`PCG_DIR`] and the V-cycle's dispatches, with bind groups built once; the
//! scalars α and β stay on the device, and nothing crosses the bus between the convergence
//! checks (every `CHECK_EVERY` iterations with Jacobi, `MG_CHECK_EVERY` with multigrid: r·r,
//! n_cols floats, comes back to test ‖r‖ ≤ tol·‖b‖ for every column). The bone heat's start
//! (x₀ the nearest-bone indicator, B = MH X₀) is built on the device from each vertex's bone
//! list ([`HEAT_START`], [`Indicator`]), and a [`System`] keeps the operator, the hierarchy and
//! the buffers on the device between solves. The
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
use crate::linalg::multigrid::{vcycle_cpu, FineBuffers, Hierarchy, MgDevice, OpRef, Work};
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
pub const HEAT_SPMM: KernelDesc = crate::kernel_desc!("linalg", "heat_spmm", {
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
});

/// `heat_dot`: per-column partial inner products.
pub const HEAT_DOT: KernelDesc = crate::kernel_desc!("linalg", "heat_dot", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("a"),
        Binding::read("b"),
        Binding::read_write("partials"),
    ],
    params: crate::params_layout!("Params", DotParams, [n_rows, n_cols, chunk, n_groups]),
});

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
pub const HEAT_REDUCE: KernelDesc = crate::kernel_desc!("linalg", "heat_reduce", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("partials"),
        Binding::read_write("out"),
    ],
    params: crate::params_layout!("Params", ReduceParams, [n_groups, n_cols, _pad0, _pad1]),
});

/// `pcg_step`: x += αp, r −= αAp, z = r / diag(A).
pub const PCG_STEP: KernelDesc = crate::kernel_desc!("linalg", "pcg_step", {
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
});

/// `pcg_dir`: p = z + βp.
pub const PCG_DIR: KernelDesc = crate::kernel_desc!("linalg", "pcg_dir", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("rz_new"),
        Binding::read("rz_old"),
        Binding::read("z"),
        Binding::read_write("p"),
    ],
    params: crate::params_layout!("Params", BlockParams, [n_rows, n_cols, _pad0, _pad1]),
});

/// Params of `heat_start.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct StartParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns of this batch.
    pub n_cols: u32,
    /// The batch's first column.
    pub c0: u32,
    /// 0: x₀; 1: r₀ = d x₀ − A x₀.
    pub mode: u32,
}

/// `heat_start`: the start x₀ and r₀ = b − A x₀ from each row's listed columns
/// ([`System::solve_indicator`]).
pub const HEAT_START: KernelDesc = crate::kernel_desc!("linalg", "heat_start", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("ptr"),
        Binding::read("cols"),
        Binding::read("diag"),
        Binding::read("y"),
        Binding::read_write("x"),
        Binding::read_write("r"),
    ],
    params: crate::params_layout!("Params", StartParams, [n_rows, n_cols, c0, mode]),
});

/// CPU twin of `heat_start` mode 0: x₀ for columns `c0 .. c0 + nc`.
pub fn start_x_cpu(ind: &Indicator<'_>, diag: &[f32], c0: usize, nc: usize) -> Vec<f32> {
    let n = diag.len();
    let mut x = vec![0f32; n * nc];
    for i in 0..n {
        let list = &ind.cols[ind.ptr[i] as usize..ind.ptr[i + 1] as usize];
        if diag[i] > 0.0 && !list.is_empty() {
            let v = 1.0 / list.len() as f32;
            for &j in list {
                let j = j as usize;
                if j >= c0 && j < c0 + nc {
                    x[(j - c0) * n + i] = v;
                }
            }
        }
    }
    x
}

/// CPU twin of `heat_start` mode 1: r = d x − y.
pub fn start_r_cpu(diag: &[f32], x: &[f32], y: &[f32]) -> Vec<f32> {
    let n = diag.len();
    x.iter()
        .zip(y)
        .enumerate()
        .map(|(t, (&xt, &yt))| diag[t % n] * xt - yt)
        .collect()
}

/// A start and right-hand side given compactly, as the bone heat has them: row i lists the
/// columns `cols[ptr[i] .. ptr[i + 1]]` (its nearest bones, kᵢ of them); x₀ = 1/kᵢ there where
/// dᵢ > 0 (0 elsewhere) and B = diag(d) X₀, so the device builds both from 8 bytes a row
/// instead of receiving two n × columns blocks.
pub struct Indicator<'a> {
    /// Row offsets into `cols` (n + 1).
    pub ptr: &'a [u32],
    /// The listed columns.
    pub cols: &'a [u32],
    /// Columns in all.
    pub n_cols: usize,
}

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
    /// Meshes with at least this many vertices get the multigrid preconditioner
    /// ([`crate::linalg::multigrid`]); smaller ones (and 0 = never) plain Jacobi.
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
    /// Unknowns of the multigrid preconditioner's first coarse level (0: plain Jacobi).
    pub coarse_unknowns: usize,
    /// Unknowns of every multigrid level, finest first (empty: plain Jacobi).
    pub levels: Vec<usize>,
}

/// Iterations between convergence checks (one read-back of n_cols floats) with Jacobi.
const CHECK_EVERY: usize = 25;
/// The same with the multigrid preconditioner, which converges in tens of iterations.
const MG_CHECK_EVERY: usize = 4;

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
/// the multigrid hierarchy (built once), and the device state of the last solve, so that a
/// caller solving it for many right-hand sides (the GPU eigensolver's preconditioner, every
/// LOBPCG step) uploads the operator and the hierarchy once.
pub struct System<'a> {
    l: &'a Csr,
    diag: &'a [f64],
    p: PcgParams,
    val: Vec<f32>,
    d32: Vec<f32>,
    inv: Vec<f32>,
    mg: Option<Hierarchy>,
    device: std::cell::RefCell<Option<DeviceCg>>,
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
        let mg = if p.coarse_from > 0 && n >= p.coarse_from {
            Some(Hierarchy::new(l, diag)?)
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
            mg,
            device: Default::default(),
        })
    }

    fn fine(&self) -> OpRef<'_> {
        OpRef {
            row_ptr: &self.l.row_ptr,
            col: &self.l.col,
            val: &self.val,
            diag: &self.d32,
        }
    }

    /// [`solve`] of this system for `rhs` from `x0`.
    pub fn solve(
        &self,
        gpu: Option<&GpuContext>,
        rhs: &[f64],
        x0: &[f64],
    ) -> Result<(Vec<f64>, PcgInfo)> {
        let (l, diag) = (self.l, self.diag);
        let n = l.n;
        let cols = rhs.len() / n.max(1);
        let (mut out, mut info) = self.plan(gpu, cols);
        let mut c0 = 0;
        while c0 < cols {
            let nc = info.batch_columns.min(cols - c0);
            let b: Vec<f32> = rhs[c0 * n..(c0 + nc) * n]
                .iter()
                .map(|&v| v as f32)
                .collect();
            let x0c = &x0[c0 * n..(c0 + nc) * n];
            let x: Vec<f32> = x0c.iter().map(|&v| v as f32).collect();
            // r = b − A x0 in f64 on the host (once; r = b from a zero start).
            let zero_start = x0c.iter().all(|&v| v == 0.0);
            let r: Vec<f32> = if zero_start {
                b.clone()
            } else {
                let mut r = vec![0f32; nc * n];
                let mut ax = vec![0f64; n];
                for c in 0..nc {
                    let (xc, bc) = (
                        &x0c[c * n..(c + 1) * n],
                        &rhs[(c0 + c) * n..(c0 + c + 1) * n],
                    );
                    l.mul_vec(xc, &mut ax);
                    for i in 0..n {
                        r[c * n + i] = (bc[i] - ax[i] - diag[i] * xc[i]) as f32;
                    }
                }
                r
            };
            let bb: Vec<f64> = (0..nc)
                .map(|c| {
                    b[c * n..(c + 1) * n]
                        .iter()
                        .map(|&v| (v as f64).powi(2))
                        .sum()
                })
                .collect();
            let (xs, iters, ok) = match gpu {
                Some(g) => {
                    let x = (!zero_start).then_some(&x[..]);
                    self.run_gpu(g, Start::Host { x, r: &r }, &bb, nc)?
                }
                None => self.run_cpu(x, r, &bb, nc),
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

    /// [`solve`] of this system from the compact start `ind` (x₀ and B = diag(d) X₀ built from
    /// it where the solve runs: on the device, from 8 bytes a row).
    pub fn solve_indicator(
        &self,
        gpu: Option<&GpuContext>,
        ind: &Indicator<'_>,
    ) -> Result<(Vec<f64>, PcgInfo)> {
        let l = self.l;
        let n = l.n;
        let cols = ind.n_cols;
        let (mut out, mut info) = self.plan(gpu, cols);
        let mut c0 = 0;
        while c0 < cols {
            let nc = info.batch_columns.min(cols - c0);
            // ‖b‖² per column, b = d x₀: straight from the lists (x₀ is built where it runs).
            let mut bb = vec![0f64; nc];
            for i in 0..n {
                let list = &ind.cols[ind.ptr[i] as usize..ind.ptr[i + 1] as usize];
                if self.d32[i] > 0.0 && !list.is_empty() {
                    let b = (self.d32[i] * (1.0 / list.len() as f32)) as f64;
                    for &j in list
                        .iter()
                        .filter(|&&j| (c0..c0 + nc).contains(&(j as usize)))
                    {
                        bb[j as usize - c0] += b * b;
                    }
                }
            }
            let (xs, iters, ok) = match gpu {
                Some(g) => self.run_gpu(g, Start::Indicator { ind, c0 }, &bb, nc)?,
                None => {
                    let x = start_x_cpu(ind, &self.d32, c0, nc);
                    let mut y = vec![0f32; n * nc];
                    spmm_cpu(&l.row_ptr, &l.col, &self.val, &self.d32, &x, &mut y);
                    let r = start_r_cpu(&self.d32, &x, &y);
                    self.run_cpu(x, r, &bb, nc)
                }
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

    /// The output and the info of a solve of `cols` columns, before the batches run.
    fn plan(&self, gpu: Option<&GpuContext>, cols: usize) -> (Vec<f64>, PcgInfo) {
        let n = self.l.n;
        let levels = self.mg.as_ref().map_or(Vec::new(), |h| h.sizes(n));
        let batch = gpu
            .map_or(usize::MAX, |g| self.batch_columns(g))
            .clamp(1, cols.max(1));
        let info = PcgInfo {
            device: gpu.map_or("cpu twins".into(), |g| g.info.name.clone()),
            batch_columns: batch,
            converged: true,
            coarse_unknowns: levels.get(1).copied().unwrap_or(0),
            levels,
            ..Default::default()
        };
        (vec![0f64; n * cols], info)
    }

    /// z = M⁻¹ r on the twins: the V-cycle, or Jacobi.
    fn precondition_cpu(&self, r: &[f32], z: &mut [f32], nc: usize) {
        let n = self.l.n;
        match &self.mg {
            Some(h) => vcycle_cpu(h, self.fine(), r, z, nc),
            None => {
                for (t, zt) in z.iter_mut().enumerate() {
                    *zt = r[t] * self.inv[t % n];
                }
            }
        }
    }

    fn run_cpu(
        &self,
        mut x: Vec<f32>,
        mut r: Vec<f32>,
        bb: &[f64],
        nc: usize,
    ) -> (Vec<f32>, usize, bool) {
        let (l, p, val, d32, inv) = (self.l, &self.p, &self.val, &self.d32, &self.inv);
        let n = l.n;
        let mut z = vec![0f32; nc * n];
        self.precondition_cpu(&r, &mut z, nc);
        let mut dir = z.clone();
        let mut ap = vec![0f32; nc * n];
        let mut rz = dot_cpu(&r, &z, n, nc);
        let every = self.check_every();
        for it in 0..p.max_iter {
            if it % every == 0 && converged(&dot_cpu(&r, &r, n, nc), bb, p.tol) {
                return (x, it, true);
            }
            spmm_cpu(&l.row_ptr, &l.col, val, d32, &dir, &mut ap);
            let pap = dot_cpu(&dir, &ap, n, nc);
            step_cpu(&rz, &pap, &dir, &ap, inv, &mut x, &mut r, &mut z);
            if self.mg.is_some() {
                self.precondition_cpu(&r, &mut z, nc);
            }
            let rz_new = dot_cpu(&r, &z, n, nc);
            dir_cpu(&rz_new, &rz, &z, &mut dir);
            rz = rz_new;
        }
        let ok = converged(&dot_cpu(&r, &r, n, nc), bb, p.tol);
        (x, p.max_iter, ok)
    }

    /// The device's iteration for one batch of `nc` columns from x (`None`: zero) and
    /// r = b − A x, returning X, the iterations run and whether every column converged. The
    /// operator, the hierarchy and the work buffers stay on the device for the next solve with
    /// as many columns; per solve only r (and a non-zero start x) go up.
    fn run_gpu(
        &self,
        g: &GpuContext,
        start: Start<'_>,
        bb: &[f64],
        nc: usize,
    ) -> Result<(Vec<f32>, usize, bool)> {
        let n = self.l.n;
        self.run_device(g, start, bb, nc, |cg| Ok(cg.read_x(g)?[..nc * n].to_vec()))
    }

    /// The device iteration for one batch of `nc` columns from `start`, then `finish` on its
    /// buffers (reading X back, or handing it to the caller's kernels). A solve of fewer
    /// columns than the last one runs in its buffers, the extra columns zero (and converged
    /// from the start): the operator and the hierarchy stay put.
    fn run_device<R>(
        &self,
        g: &GpuContext,
        start: Start<'_>,
        bb: &[f64],
        nc: usize,
        finish: impl FnOnce(&DeviceCg) -> Result<R>,
    ) -> Result<(R, usize, bool)> {
        let mut cache = self.device.borrow_mut();
        if cache.as_ref().is_none_or(|d| d.nc < nc) {
            *cache = None;
            *cache = Some(DeviceCg::new(g, self, nc)?);
        }
        let cg = cache.as_ref().expect("just made");
        cg.start(g, start, nc)?;
        let mut bb = bb.to_vec();
        bb.resize(cg.nc, 0.0);
        let (it, ok) = cg.iterate(g, &bb, &self.p, self.check_every())?;
        Ok((finish(cg)?, it, ok))
    }

    /// Iterations between convergence checks.
    fn check_every(&self) -> usize {
        if self.mg.is_some() {
            MG_CHECK_EVERY
        } else {
            CHECK_EVERY
        }
    }

    /// A solve that stays on the device: `fill` records the writing of the f32 right-hand
    /// sides (`nc` columns, column-major) into the buffer it is given, the iteration runs from
    /// x = 0, and `take` records the reading of the f32 solution from the buffer it is given;
    /// nothing crosses the bus but the convergence checks. `bb` is ‖b‖² per column. The
    /// columns must fit one batch ([`System::batch_columns`]). The device LOBPCG's
    /// preconditioner ([`crate::spectral::gpu`]).
    pub fn solve_resident(
        &self,
        g: &GpuContext,
        nc: usize,
        bb: &[f64],
        fill: &dyn Fn(&mut wgpu::CommandEncoder, &wgpu::Buffer),
        take: &dyn Fn(&mut wgpu::CommandEncoder, &wgpu::Buffer),
    ) -> Result<PcgInfo> {
        let (_, mut info) = self.plan(Some(g), nc);
        if nc > info.batch_columns {
            return Err(crate::error::Error::gpu(format!(
                "a resident solve of {nc} columns exceeds the {}-column batch",
                info.batch_columns
            )));
        }
        let ((), it, ok) = self.run_device(g, Start::Device { fill }, bb, nc, |cg| {
            let mut enc = g.encoder("heat.take");
            take(&mut enc, &cg.b.x);
            g.submit_wait(enc)
        })?;
        info.iterations = it;
        info.converged = ok;
        Ok(info)
    }

    /// Columns one device batch holds at most (the adapter's storage-binding limit over 4n).
    pub fn batch_columns(&self, g: &GpuContext) -> usize {
        (g.max_binding_bytes() / (4 * self.l.n.max(1) as u64)) as usize
    }
}

/// Where a batch's device iteration starts from.
enum Start<'a> {
    /// x (`None`: zero) and r = b − A x computed on the host.
    Host { x: Option<&'a [f32]>, r: &'a [f32] },
    /// The compact start, for columns `c0 ..` of the batch.
    Indicator { ind: &'a Indicator<'a>, c0: usize },
    /// x = 0 and r = b written by the caller's commands into r.
    Device {
        fill: &'a dyn Fn(&mut wgpu::CommandEncoder, &wgpu::Buffer),
    },
}

fn converged(rr: &[f32], bb: &[f64], tol: f64) -> bool {
    rr.iter()
        .zip(bb)
        .all(|(&r, &b)| (r as f64) <= tol * tol * b || b == 0.0)
}

/// The six kernels of the device iteration.
struct CgKernels {
    start: std::sync::Arc<Kernel>,
    spmm: std::sync::Arc<Kernel>,
    dot: std::sync::Arc<Kernel>,
    reduce: std::sync::Arc<Kernel>,
    step: std::sync::Arc<Kernel>,
    dir: std::sync::Arc<Kernel>,
}

impl CgKernels {
    /// [`HEAT_START`], [`HEAT_SPMM`], [`HEAT_DOT`], [`HEAT_REDUCE`], [`PCG_STEP`] and
    /// [`PCG_DIR`] on `g`.
    fn load(g: &GpuContext) -> Result<CgKernels> {
        Ok(CgKernels {
            start: g.kernel(&HEAT_START)?,
            spmm: g.kernel(&HEAT_SPMM)?,
            dot: g.kernel(&HEAT_DOT)?,
            reduce: g.kernel(&HEAT_REDUCE)?,
            step: g.kernel(&PCG_STEP)?,
            dir: g.kernel(&PCG_DIR)?,
        })
    }
}

/// The device buffers of one batch.
struct CgBuffers {
    /// L's pattern and f32 values, shared with any other system on the same L
    /// ([`GpuContext::storage_shared`]: the eigensolver's and the heat solve's on one mesh).
    row_ptr: std::sync::Arc<wgpu::Buffer>,
    col: std::sync::Arc<wgpu::Buffer>,
    val: std::sync::Arc<wgpu::Buffer>,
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
    /// Uploads the system's operator and makes the vectors, the scratch buffers and the params
    /// for `nc` columns.
    fn new(g: &GpuContext, s: &System<'_>, nc: usize) -> Result<CgBuffers> {
        let l = s.l;
        let n = l.n;
        let row_ptr = g.storage_shared("L.row_ptr", &l.row_ptr)?;
        let col = g.storage_shared("L.col", &l.col)?;
        let val = g.storage_shared("L.val", &s.val)?;
        let diag = g.storage_from("heat.diag", &s.d32)?;
        // With multigrid the V-cycle overwrites `pcg_step`'s z = D⁻¹r: D⁻¹ is not sent.
        let inv = match s.mg {
            Some(_) => g.storage_zeroed::<f32>("heat.inv_diag", n)?,
            None => g.storage_from("heat.inv_diag", &s.inv)?,
        };
        let vector = |name: &str| g.storage_zeroed::<f32>(name, nc * n);
        let (x, r, z, p, ap) = (
            vector("heat.x")?,
            vector("heat.r")?,
            vector("heat.z")?,
            vector("heat.p")?,
            vector("heat.ap")?,
        );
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
            &[
                &b.block,
                &*b.row_ptr,
                &*b.col,
                &*b.val,
                &b.diag,
                &b.p,
                &b.ap,
            ],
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

/// A system's iteration on the device for `nc` columns of `n` rows: kernels, buffers, bind
/// groups and the multigrid cycle bound to them, kept between solves.
struct DeviceCg {
    k: CgKernels,
    b: CgBuffers,
    bind: CgBindings,
    pre: DevicePrecond,
    n: usize,
    nc: usize,
}

/// The preconditioner on the device.
enum DevicePrecond {
    /// The V-cycle z = M⁻¹ r, run after every step (it overwrites `pcg_step`'s z = D⁻¹ r).
    Multigrid(MgDevice),
    /// Jacobi: `pcg_step` computes z = D⁻¹ r itself; this is the start's z₀ (`mg_jacobi`
    /// mode 0 with D⁻¹ as the smoother), its kernel and bind group (which holds its params).
    Jacobi(std::sync::Arc<Kernel>, Bound),
}

impl DevicePrecond {
    /// z = M⁻¹ r, as dispatches.
    fn work(&self, n: usize) -> Vec<Work<'_>> {
        match self {
            DevicePrecond::Multigrid(mg) => mg.work(),
            DevicePrecond::Jacobi(k, bound) => vec![(&**k, bound, n)],
        }
    }
}

impl DeviceCg {
    fn new(g: &GpuContext, s: &System<'_>, nc: usize) -> Result<DeviceCg> {
        let n = s.l.n;
        let k = CgKernels::load(g)?;
        let b = CgBuffers::new(g, s, nc)?;
        let bind = CgBindings::new(g, &k, &b);
        let pre = match &s.mg {
            Some(h) => DevicePrecond::Multigrid(MgDevice::new(
                g,
                h,
                n,
                FineBuffers {
                    row_ptr: &b.row_ptr,
                    col: &b.col,
                    val: &b.val,
                    diag: &b.diag,
                    b: &b.r,
                    x: &b.z,
                },
                nc,
            )?),
            None => {
                let kj = g.kernel(&crate::linalg::multigrid::MG_JACOBI)?;
                let params = g.uniform(
                    "heat.jacobi0",
                    &crate::linalg::multigrid::MgParams {
                        n_fine: n as u32,
                        n_coarse: 0,
                        n_cols: nc as u32,
                        mode: 0,
                    },
                )?;
                let bound = g.bind(&kj, &[&params, &b.inv, &b.r, &b.ap, &b.z]);
                DevicePrecond::Jacobi(kj, bound)
            }
        };
        Ok(DeviceCg {
            k,
            b,
            bind,
            pre,
            n,
            nc,
        })
    }

    /// Invocations of `heat_dot`.
    fn dot_threads(&self) -> usize {
        dot_grouping(self.n).1 * self.nc
    }

    /// Sets x and r from `start` (the host's, or built on the device), then z = M⁻¹ r (the
    /// V-cycle, or Jacobi), p = z and rz[0] = r·z.
    fn start(&self, g: &GpuContext, start: Start<'_>, used: usize) -> Result<()> {
        let (k, bind, b) = (&self.k, &self.bind, &self.b);
        let (n, nc) = (self.n, self.nc);
        let mut enc = g.encoder("heat.start");
        let mut made: Vec<Bound> = Vec::new();
        let mut keep: Vec<wgpu::Buffer> = Vec::new();
        let start_k = &k.start;
        match start {
            Start::Host { x, r } => {
                // The columns past `used` are zero: cleared on the device, not sent. (Queue
                // writes land before the encoder's commands run, so only what is not written
                // is cleared.)
                let tail = (n * used * 4) as u64;
                match x {
                    Some(x) => {
                        g.write(&b.x, 0, x);
                        enc.clear_buffer(&b.x, tail, None);
                    }
                    None => enc.clear_buffer(&b.x, 0, None),
                }
                g.write(&b.r, 0, r);
                enc.clear_buffer(&b.r, tail, None);
            }
            Start::Device { fill } => {
                enc.clear_buffer(&b.x, 0, None);
                enc.clear_buffer(&b.r, 0, None);
                fill(&mut enc, &b.r);
            }
            Start::Indicator { ind, c0 } => {
                let ptr = g.storage_from("heat.start_ptr", ind.ptr)?;
                let cols = g.storage_from("heat.start_cols", ind.cols)?;
                let params = |mode| {
                    g.uniform(
                        "heat.start",
                        &StartParams {
                            n_rows: n as u32,
                            n_cols: nc as u32,
                            c0: c0 as u32,
                            mode,
                        },
                    )
                };
                let (p0, p1) = (params(0)?, params(1)?);
                made.push(g.bind(start_k, &[&p0, &ptr, &cols, &b.diag, &b.ap, &b.x, &b.r]));
                made.push(g.bind(
                    &k.spmm,
                    &[
                        &b.block,
                        &*b.row_ptr,
                        &*b.col,
                        &*b.val,
                        &b.diag,
                        &b.x,
                        &b.ap,
                    ],
                ));
                made.push(g.bind(start_k, &[&p1, &ptr, &cols, &b.diag, &b.ap, &b.x, &b.r]));
                keep.extend([ptr, cols, p0, p1]);
            }
        }
        let mut work: Vec<Work<'_>> = Vec::new();
        if let [x0, ax0, r0] = &made[..] {
            work.extend([(&**start_k, x0, n), (&*k.spmm, ax0, n), (&**start_k, r0, n)]);
        }
        work.extend(self.pre.work(n));
        work.extend([
            (&*k.dot, &bind.dot_rz, self.dot_threads()),
            (&*k.reduce, &bind.red_rz[0], nc),
        ]);
        g.pass(&mut enc, "heat.start", &work);
        let bytes = (n * nc * 4) as u64;
        enc.copy_buffer_to_buffer(&b.z, 0, &b.p, 0, bytes);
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
    fn read_x(&self, g: &GpuContext) -> Result<Vec<f32>> {
        let out = g.submit_and_read::<f32>(
            "bone-heat CG",
            g.encoder("heat.x"),
            &[(&self.b.x, self.n * self.nc)],
        )?;
        Ok(out.into_iter().next().unwrap_or_default())
    }

    /// `every` iterations per submission — with multigrid, each followed by the V-cycle that
    /// overwrites z = D⁻¹r with M⁻¹r — then r·r comes back for the stopping rule. Nothing else
    /// crosses the bus until X is read.
    fn iterate(
        &self,
        g: &GpuContext,
        bb: &[f64],
        p: &PcgParams,
        every: usize,
    ) -> Result<(usize, bool)> {
        let (k, bind, nc) = (&self.k, &self.bind, self.nc);
        let cycle = match &self.pre {
            DevicePrecond::Multigrid(mg) => mg.work(),
            DevicePrecond::Jacobi(..) => Vec::new(),
        };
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
                return Ok((it, false));
            }
            let mut work = Vec::new();
            for _ in 0..every.min(p.max_iter - it) {
                // rz[cur] holds r·z of the current residual; the new one goes to rz[1 - cur].
                work.extend_from_slice(&self.step_work(cur));
                work.extend_from_slice(&cycle);
                work.extend_from_slice(&self.dir_work(cur));
                cur = 1 - cur;
                it += 1;
            }
            let mut enc = g.encoder("heat.iterations");
            g.pass(&mut enc, "heat.iterations", &work);
            g.submit_wait(enc)?;
        }
        Ok((it, true))
    }
}
