//! A smoothed-aggregation multigrid V-cycle: the PCG's preconditioner ([`super::pcg`]) that runs
//! entirely on the device.
//!
//! The first two-level preconditioner (Jacobi + one aggregation level solved by a host Cholesky)
//! sent r to the host and the corrected z back every iteration: at 1M vertices × 21 joints,
//! 84 MB each way per iteration. This one recurses instead: each level is smoothed aggregation
//! of the one above ([`crate::linalg::aggregation`]), down to a coarsest level of at most
//! [`COARSEST`] unknowns whose inverse is stored dense, so a preconditioner application is a
//! fixed list of dispatches with nothing crossing the bus. Per level (A = Aₗ, D its diagonal,
//! S = ℓ1-Jacobi, 1 / Σⱼ|aᵢⱼ|, which is convergent without a damping estimate):
//!
//! ```text
//! x = S b                              pre-smoothing from zero       mg_jacobi (mode 0)
//! res = b − A x;  u = ω D⁻¹ res        residual                      heat_spmm, mg_resid
//! b' = P₀ᵀ (res − A u)  = Pᵀ res       restriction                   heat_spmm, mg_restrict
//! x' = V(b')  (dense inverse at the coarsest level)                  mg_dense
//! u = P₀ x';  x += u − ω D⁻¹ A u  = P x'   prolongation               mg_inject, heat_spmm, mg_correct
//! x += S (b − A x)                     post-smoothing                heat_spmm, mg_jacobi (mode 1)
//! ```
//!
//! P = (I − ω D⁻¹ A) P₀ is applied through A and the aggregate index, never stored, and the
//! coarse operators are the Galerkin Pᵀ A P of that same P, so the cycle is a symmetric
//! positive definite operator (same smoother before and after, restriction the transpose of
//! prolongation) and plain PCG stays valid. Each kernel has a CPU twin doing the same f32
//! operations in the same order ([`vcycle_cpu`] runs the whole cycle on them).

use crate::error::{Error, Result};
use crate::gpu::{Binding, Bound, GpuContext, Kernel, KernelDesc};
use crate::linalg::aggregation::{galerkin, prolongation, OMEGA};
use crate::linalg::pcg::{spmm_cpu, BlockParams, HEAT_SPMM};
use crate::linalg::Csr;
use rayon::prelude::*;

/// Levels with at most this many unknowns are solved by a stored dense inverse (at most
/// 150² f32, 90 kB).
pub const COARSEST: usize = 150;
/// Levels at most (the coarsening stalls before this on any mesh seen).
const MAX_LEVELS: usize = 12;

/// Params of the `mg_*` kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MgParams {
    /// Rows of the finer level (of the coarsest, for `mg_dense`).
    pub n_fine: u32,
    /// Rows of the coarser level.
    pub n_coarse: u32,
    /// Columns.
    pub n_cols: u32,
    /// `mg_jacobi`: 0 starts from x = 0, 1 updates x.
    pub mode: u32,
}

macro_rules! mg_kernel {
    ($id:ident, $name:literal, [$($b:expr),* $(,)?]) => {
        #[doc = concat!("`", $name, "` (see the module's table).")]
        pub const $id: KernelDesc = crate::kernel_desc!("linalg", $name, {
            workgroup_size: 64,
            bindings: &[Binding::uniform("params"), $($b),*],
            params: crate::params_layout!("Params", MgParams, [n_fine, n_coarse, n_cols, mode]),
        });
    };
}

mg_kernel!(
    MG_JACOBI,
    "mg_jacobi",
    [
        Binding::read("smoother"),
        Binding::read("b"),
        Binding::read("y"),
        Binding::read_write("x"),
    ]
);
mg_kernel!(
    MG_RESID,
    "mg_resid",
    [
        Binding::read("pinv"),
        Binding::read("b"),
        Binding::read("y"),
        Binding::read_write("res"),
        Binding::read_write("u"),
    ]
);
mg_kernel!(
    MG_RESTRICT,
    "mg_restrict",
    [
        Binding::read("members_ptr"),
        Binding::read("members"),
        Binding::read("res"),
        Binding::read("v"),
        Binding::read_write("bc"),
    ]
);
mg_kernel!(
    MG_INJECT,
    "mg_inject",
    [
        Binding::read("agg"),
        Binding::read("xc"),
        Binding::read_write("u"),
    ]
);
mg_kernel!(
    MG_CORRECT,
    "mg_correct",
    [
        Binding::read("pinv"),
        Binding::read("u"),
        Binding::read("v"),
        Binding::read_write("x"),
    ]
);
mg_kernel!(
    MG_DENSE,
    "mg_dense",
    [
        Binding::read("inv"),
        Binding::read("b"),
        Binding::read_write("x"),
    ]
);

/// CPU twin of `mg_jacobi`: x = S b (mode 0) or x += S (b − y) (mode 1), per column of n rows.
pub fn jacobi_cpu(mode: u32, smooth: &[f32], b: &[f32], y: &[f32], x: &mut [f32]) {
    let n = smooth.len();
    x.par_iter_mut().enumerate().for_each(|(t, xt)| {
        let s = smooth[t % n];
        *xt = if mode == 0 {
            s * b[t]
        } else {
            *xt + s * (b[t] - y[t])
        };
    });
}

/// CPU twin of `mg_resid`: res = b − y, u = pinv · res.
pub fn resid_cpu(pinv: &[f32], b: &[f32], y: &[f32], res: &mut [f32], u: &mut [f32]) {
    let n = pinv.len();
    res.par_iter_mut()
        .zip(u.par_iter_mut())
        .enumerate()
        .for_each(|(t, (rt, ut))| {
            let r = b[t] - y[t];
            *rt = r;
            *ut = pinv[t % n] * r;
        });
}

/// CPU twin of `mg_restrict`: `bc[a]` = Σ over a's members i, in order, of `res[i] − v[i]`.
pub fn restrict_cpu(
    members_ptr: &[u32],
    members: &[u32],
    n: usize,
    res: &[f32],
    v: &[f32],
    bc: &mut [f32],
) {
    let nc = members_ptr.len() - 1;
    bc.par_iter_mut().enumerate().for_each(|(t, out)| {
        let (c, a) = (t / nc, t % nc);
        let mut acc = 0f32;
        for &i in &members[members_ptr[a] as usize..members_ptr[a + 1] as usize] {
            let s = c * n + i as usize;
            acc += res[s] - v[s];
        }
        *out = acc;
    });
}

/// CPU twin of `mg_inject`: `u[i] = xc[agg[i]]`.
pub fn inject_cpu(agg: &[u32], nc: usize, xc: &[f32], u: &mut [f32]) {
    let n = agg.len();
    u.par_iter_mut().enumerate().for_each(|(t, ut)| {
        let (c, i) = (t / n, t % n);
        *ut = xc[c * nc + agg[i] as usize];
    });
}

/// CPU twin of `mg_correct`: x += u − pinv · v.
pub fn correct_cpu(pinv: &[f32], u: &[f32], v: &[f32], x: &mut [f32]) {
    let n = pinv.len();
    x.par_iter_mut().enumerate().for_each(|(t, xt)| {
        *xt += u[t] - pinv[t % n] * v[t];
    });
}

/// CPU twin of `mg_dense`: x = inv · b per column (inv row-major, nc × nc).
pub fn dense_cpu(inv: &[f32], nc: usize, b: &[f32], x: &mut [f32]) {
    x.par_iter_mut().enumerate().for_each(|(t, xt)| {
        let (c, i) = (t / nc, t % nc);
        let mut acc = 0f32;
        for j in 0..nc {
            acc += inv[i * nc + j] * b[c * nc + j];
        }
        *xt = acc;
    });
}

/// A level's operator in the kernels' form: CSR pattern, f32 values and an extra diagonal
/// (A = val + diag(diag)).
pub struct LevelOp {
    /// Rows.
    pub n: usize,
    /// CSR row offsets.
    pub row_ptr: Vec<u32>,
    /// CSR columns.
    pub col: Vec<u32>,
    /// f32 values.
    pub val: Vec<f32>,
    /// The extra diagonal (zero on the coarse levels, whose Galerkin operator holds it).
    pub diag: Vec<f32>,
}

/// What takes a smoothing level to the next one.
pub struct Transfer {
    /// ℓ1-Jacobi smoother 1 / Σⱼ |aᵢⱼ|.
    pub smooth: Vec<f32>,
    /// ω / aᵢᵢ (0 where aᵢᵢ ≤ 0): the prolongation's smoothing.
    pub pinv: Vec<f32>,
    /// Each row's aggregate on the next level.
    pub agg: Vec<u32>,
    /// The aggregates' members (CSR): row offsets.
    pub members_ptr: Vec<u32>,
    /// The aggregates' members, ascending within each.
    pub members: Vec<u32>,
}

/// The hierarchy below a fine operator A = L + diag(d): a [`Transfer`] per smoothing level, the
/// operators of the smoothing levels below the finest, and the coarsest level's dense inverse.
pub struct Hierarchy {
    /// Transfers of levels 0 … m−1 (level 0 is the fine operator, which the caller holds).
    pub transfers: Vec<Transfer>,
    /// Operators of levels 1 … m−1.
    pub ops: Vec<LevelOp>,
    /// Unknowns of the coarsest level m.
    pub coarsest: usize,
    /// Its inverse, row-major f32.
    pub inv: Vec<f32>,
}

impl LevelOp {
    /// A borrowed view.
    pub fn view(&self) -> OpRef<'_> {
        OpRef {
            row_ptr: &self.row_ptr,
            col: &self.col,
            val: &self.val,
            diag: &self.diag,
        }
    }
}

/// A level's operator, borrowed: A = val + diag(diag) on the CSR pattern.
#[derive(Clone, Copy)]
pub struct OpRef<'a> {
    /// CSR row offsets.
    pub row_ptr: &'a [u32],
    /// CSR columns.
    pub col: &'a [u32],
    /// f32 values.
    pub val: &'a [f32],
    /// The extra diagonal.
    pub diag: &'a [f32],
}

impl Hierarchy {
    /// Builds the hierarchy of A = `l` + diag(`d`) (symmetric positive definite).
    pub fn new(l: &Csr, d: &[f64]) -> Result<Hierarchy> {
        let mut a = l.with_diagonal(d);
        let (mut transfers, mut ops) = (Vec::new(), Vec::new());
        loop {
            let p = prolongation(&a, a.n);
            let next = galerkin(&a, &p);
            transfers.push(transfer(&a, &p.agg, p.nc));
            let stalled = next.n * 10 > a.n * 9;
            a = next;
            if a.n <= COARSEST || stalled || transfers.len() >= MAX_LEVELS {
                break;
            }
            ops.push(LevelOp {
                n: a.n,
                row_ptr: a.row_ptr.clone(),
                col: a.col.clone(),
                val: a.values_f32(),
                diag: vec![0f32; a.n],
            });
        }
        let nc = a.n;
        let dense = faer::Mat::<f64>::from_fn(nc, nc, |i, j| a.get(i, j));
        let llt = dense.llt(faer::Side::Lower).map_err(|_| {
            Error::numerical("multigrid: the coarsest level is not positive definite")
        })?;
        use faer::linalg::solvers::DenseSolveCore;
        let inv = llt.inverse();
        Ok(Hierarchy {
            transfers,
            ops,
            coarsest: nc,
            inv: (0..nc * nc).map(|t| inv[(t / nc, t % nc)] as f32).collect(),
        })
    }

    /// Unknowns per level, finest first (the fine level's from `n`).
    pub fn sizes(&self, n: usize) -> Vec<usize> {
        let mut s = vec![n];
        s.extend(self.ops.iter().map(|o| o.n));
        s.push(self.coarsest);
        s
    }
}

fn transfer(a: &Csr, agg: &[u32], nc: usize) -> Transfer {
    let n = a.n;
    let smooth = (0..n)
        .map(|i| {
            let s: f64 = a.row(i).1.iter().map(|v| v.abs()).sum();
            if s > 0.0 {
                (1.0 / s) as f32
            } else {
                0.0
            }
        })
        .collect();
    let pinv = (0..n)
        .map(|i| {
            let d = a.get(i, i);
            if d > 0.0 {
                (OMEGA / d) as f32
            } else {
                0.0
            }
        })
        .collect();
    let mut count = vec![0u32; nc + 1];
    for &g in agg {
        count[g as usize + 1] += 1;
    }
    for k in 0..nc {
        count[k + 1] += count[k];
    }
    let mut fill = count.clone();
    let mut members = vec![0u32; n];
    for (i, &g) in agg.iter().enumerate() {
        members[fill[g as usize] as usize] = i as u32;
        fill[g as usize] += 1;
    }
    Transfer {
        smooth,
        pinv,
        agg: agg.to_vec(),
        members_ptr: count,
        members,
    }
}

/// The V-cycle on the twins: x = V(b) for `nc` column-major columns, with `fine` the level-0
/// operator.
pub fn vcycle_cpu(h: &Hierarchy, fine: OpRef<'_>, b: &[f32], x: &mut [f32], nc: usize) {
    vcycle_level(h, 0, fine, b, x, nc);
}

fn vcycle_level(h: &Hierarchy, l: usize, op: OpRef<'_>, b: &[f32], x: &mut [f32], nc: usize) {
    let t = &h.transfers[l];
    let n = op.diag.len();
    let nn = nc * n;
    let next = h.ops.get(l).map_or(h.coarsest, |o| o.n);
    let (mut y, mut res, mut u, mut v) = (
        vec![0f32; nn],
        vec![0f32; nn],
        vec![0f32; nn],
        vec![0f32; nn],
    );
    let spmm = |x: &[f32], y: &mut [f32]| spmm_cpu(op.row_ptr, op.col, op.val, op.diag, x, y);
    jacobi_cpu(0, &t.smooth, b, &y, x);
    spmm(x, &mut y);
    resid_cpu(&t.pinv, b, &y, &mut res, &mut u);
    spmm(&u, &mut v);
    let mut bc = vec![0f32; nc * next];
    restrict_cpu(&t.members_ptr, &t.members, n, &res, &v, &mut bc);
    let mut xc = vec![0f32; nc * next];
    match h.ops.get(l) {
        Some(o) => vcycle_level(h, l + 1, o.view(), &bc, &mut xc, nc),
        None => dense_cpu(&h.inv, next, &bc, &mut xc),
    }
    inject_cpu(&t.agg, next, &xc, &mut u);
    spmm(&u, &mut v);
    correct_cpu(&t.pinv, &u, &v, x);
    spmm(x, &mut y);
    jacobi_cpu(1, &t.smooth, b, &y, x);
}

/// One dispatch: kernel, bind group, invocations.
pub type Work<'a> = (&'a Kernel, &'a Bound, usize);

/// The hierarchy on the device for `nc` columns, bound to the fine level's buffers: a fixed
/// list of dispatches ([`MgDevice::work`]) computes x = V(b).
pub struct MgDevice {
    kernels: [std::sync::Arc<Kernel>; 7],
    /// Per smoothing level: (invocations of row kernels, of the restriction) and its bind
    /// groups: jacobi0, spmm x→y, resid, spmm u→v, restrict, inject, correct, jacobi1.
    levels: Vec<(usize, usize, [Bound; 8])>,
    dense: (usize, Bound),
    _buffers: (Vec<wgpu::Buffer>, Vec<std::sync::Arc<wgpu::Buffer>>),
}

/// The fine level's device buffers the cycle reads and writes.
pub struct FineBuffers<'a> {
    /// L's CSR offsets, columns, f32 values, and the extra diagonal.
    pub row_ptr: &'a wgpu::Buffer,
    /// Columns.
    pub col: &'a wgpu::Buffer,
    /// Values.
    pub val: &'a wgpu::Buffer,
    /// Extra diagonal.
    pub diag: &'a wgpu::Buffer,
    /// The right-hand side b (n × nc).
    pub b: &'a wgpu::Buffer,
    /// The result x (n × nc).
    pub x: &'a wgpu::Buffer,
}

impl MgDevice {
    /// Uploads `h` (transfers, coarse operators, dense inverse) and binds it to `fine` (n rows)
    /// for `nc` columns.
    pub fn new(
        g: &GpuContext,
        h: &Hierarchy,
        n: usize,
        fine: FineBuffers<'_>,
        nc: usize,
    ) -> Result<MgDevice> {
        let kernels = [
            g.kernel(&MG_JACOBI)?,
            g.kernel(&HEAT_SPMM)?,
            g.kernel(&MG_RESID)?,
            g.kernel(&MG_RESTRICT)?,
            g.kernel(&MG_INJECT)?,
            g.kernel(&MG_CORRECT)?,
            g.kernel(&MG_DENSE)?,
        ];
        let [jac, spmm, resid, restrict, inject, correct, dense] = &kernels;
        let sizes = h.sizes(n);
        let mut keep: Vec<wgpu::Buffer> = Vec::new();
        // Per level: b and x (level 0: the caller's), then the coarser level's.
        let mut bx: Vec<(wgpu::Buffer, wgpu::Buffer)> = Vec::new();
        for (l, &nl) in sizes.iter().enumerate().skip(1) {
            bx.push((
                g.storage_zeroed::<f32>(&format!("mg.b{l}"), nl * nc)?,
                g.storage_zeroed::<f32>(&format!("mg.x{l}"), nl * nc)?,
            ));
        }
        let mut levels = Vec::new();
        // The patterns and the aggregates depend on L's pattern alone, so two systems on one
        // mesh (the eigensolver's preconditioner and the bone heat) share them on the device.
        let mut shared: Vec<std::sync::Arc<wgpu::Buffer>> = Vec::new();
        let mut ops: Vec<[std::sync::Arc<wgpu::Buffer>; 4]> = Vec::new();
        for o in &h.ops {
            ops.push([
                g.storage_shared("mg.row_ptr", &o.row_ptr)?,
                g.storage_shared("mg.col", &o.col)?,
                std::sync::Arc::new(g.storage_from("mg.val", &o.val)?),
                std::sync::Arc::new(g.storage_zeroed::<f32>("mg.diag", o.n)?),
            ]);
        }
        for (l, t) in h.transfers.iter().enumerate() {
            let (nl, nx) = (sizes[l], sizes[l + 1]);
            let params = |mode: u32| {
                g.uniform(
                    "mg.params",
                    &MgParams {
                        n_fine: nl as u32,
                        n_coarse: nx as u32,
                        n_cols: nc as u32,
                        mode,
                    },
                )
            };
            let (p0, p1) = (params(0)?, params(1)?);
            let block = g.uniform(
                "mg.block",
                &BlockParams {
                    n_rows: nl as u32,
                    n_cols: nc as u32,
                    ..Default::default()
                },
            )?;
            let smooth = g.storage_from("mg.smooth", &t.smooth)?;
            let pinv = g.storage_from("mg.pinv", &t.pinv)?;
            let agg = g.storage_shared("mg.agg", &t.agg)?;
            let mptr = g.storage_shared("mg.members_ptr", &t.members_ptr)?;
            let mem = g.storage_shared("mg.members", &t.members)?;
            let y = g.storage_zeroed::<f32>("mg.y", nl * nc)?;
            let res = g.storage_zeroed::<f32>("mg.res", nl * nc)?;
            let u = g.storage_zeroed::<f32>("mg.u", nl * nc)?;
            let v = g.storage_zeroed::<f32>("mg.v", nl * nc)?;
            let [rp, cl, vl, dg] = match l {
                0 => [fine.row_ptr, fine.col, fine.val, fine.diag],
                _ => {
                    let o = &ops[l - 1];
                    [&*o[0], &*o[1], &*o[2], &*o[3]]
                }
            };
            let (b, x) = match l {
                0 => (fine.b, fine.x),
                _ => (&bx[l - 1].0, &bx[l - 1].1),
            };
            let (bc, xc) = (&bx[l].0, &bx[l].1);
            let groups = [
                g.bind(jac, &[&p0, &smooth, b, &y, x]),
                g.bind(spmm, &[&block, rp, cl, vl, dg, x, &y]),
                g.bind(resid, &[&p0, &pinv, b, &y, &res, &u]),
                g.bind(spmm, &[&block, rp, cl, vl, dg, &u, &v]),
                g.bind(restrict, &[&p0, &mptr, &mem, &res, &v, bc]),
                g.bind(inject, &[&p0, &agg, xc, &u]),
                g.bind(correct, &[&p0, &pinv, &u, &v, x]),
                g.bind(jac, &[&p1, &smooth, b, &y, x]),
            ];
            levels.push((nl, nx, groups));
            keep.extend([p0, p1, block, smooth, pinv, y, res, u, v]);
            shared.extend([agg, mptr, mem]);
        }
        let m = h.coarsest;
        let dp = g.uniform(
            "mg.dense",
            &MgParams {
                n_fine: m as u32,
                n_coarse: m as u32,
                n_cols: nc as u32,
                mode: 0,
            },
        )?;
        let inv = g.storage_from("mg.inv", &h.inv)?;
        let (cb, cx) = &bx[bx.len() - 1];
        let dense_bound = g.bind(dense, &[&dp, &inv, cb, cx]);
        keep.extend([dp, inv]);
        for o in ops {
            shared.extend(o);
        }
        for (b, x) in bx {
            keep.extend([b, x]);
        }
        Ok(MgDevice {
            kernels,
            levels,
            dense: (m, dense_bound),
            _buffers: (keep, shared),
        })
    }

    /// The dispatches of one V-cycle, x = V(b), in order.
    pub fn work(&self) -> Vec<Work<'_>> {
        let [jac, spmm, resid, restrict, inject, correct, dense] = &self.kernels;
        let mut down = Vec::new();
        let mut up = Vec::new();
        for (nl, nx, b) in &self.levels {
            let nl = *nl;
            down.extend([
                (&**jac, &b[0], nl),
                (&**spmm, &b[1], nl),
                (&**resid, &b[2], nl),
                (&**spmm, &b[3], nl),
                (&**restrict, &b[4], *nx),
            ]);
            up.push([
                (&**inject, &b[5], nl),
                (&**spmm, &b[3], nl),
                (&**correct, &b[6], nl),
                (&**spmm, &b[1], nl),
                (&**jac, &b[7], nl),
            ]);
        }
        down.push((&**dense, &self.dense.1, self.dense.0));
        for u in up.into_iter().rev() {
            down.extend(u);
        }
        down
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The V-cycle on the twins is a symmetric operator and reduces the error of A x = b as a
    /// stationary iteration (x ← x + V(b − A x)) on a grid Laplacian + shift.
    #[test]
    fn vcycle_is_symmetric_and_contracts() {
        let l = crate::testing::grid_laplacian(60, 50);
        let n = l.n;
        let d: Vec<f64> = (0..n).map(|i| 1e-3 * (1.0 + (i % 7) as f64)).collect();
        let h = Hierarchy::new(&l, &d).unwrap();
        assert!(h.transfers.len() >= 2, "levels {:?}", h.sizes(n));
        let fine = LevelOp {
            n,
            row_ptr: l.row_ptr.clone(),
            col: l.col.clone(),
            val: l.values_f32(),
            diag: d.iter().map(|&v| v as f32).collect(),
        };
        let mut rng = crate::rng::Rng(3);
        let a: Vec<f32> = (0..n).map(|_| rng.next_f32() - 0.5).collect();
        let b: Vec<f32> = (0..n).map(|_| rng.next_f32() - 0.5).collect();
        let (mut va, mut vb) = (vec![0f32; n], vec![0f32; n]);
        vcycle_cpu(&h, fine.view(), &a, &mut va, 1);
        vcycle_cpu(&h, fine.view(), &b, &mut vb, 1);
        let dot = |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| (p * q) as f64).sum::<f64>();
        let (ab, ba) = (dot(&b, &va), dot(&a, &vb));
        assert!(
            (ab - ba).abs() <= 1e-4 * ab.abs().max(ba.abs()),
            "{ab} vs {ba}"
        );
        assert!(dot(&a, &va) > 0.0 && dot(&b, &vb) > 0.0, "positive");
        // Stationary iteration: ‖r‖ drops by a fixed factor per cycle.
        let mut x = vec![0f32; n];
        let mut r = b.clone();
        let norm = |v: &[f32]| dot(v, v).sqrt();
        let r0 = norm(&r);
        for _ in 0..10 {
            let mut z = vec![0f32; n];
            vcycle_cpu(&h, fine.view(), &r, &mut z, 1);
            for (xi, zi) in x.iter_mut().zip(&z) {
                *xi += zi;
            }
            let mut ax = vec![0f32; n];
            spmm_cpu(&fine.row_ptr, &fine.col, &fine.val, &fine.diag, &x, &mut ax);
            for i in 0..n {
                r[i] = b[i] - ax[i];
            }
        }
        let ratio = norm(&r) / r0;
        assert!(
            ratio < 1e-2,
            "10 cycles reduced the residual by {ratio:.1e} only"
        );
    }
}
