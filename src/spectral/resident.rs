//! The device-resident LOBPCG: the same iteration as the host one in [`super::gpu`], with the
//! search space [X, W, P], L·S, the residuals and the Ritz vectors held on the device in f64
//! ([`super::block`]'s kernels, `SHADER_F64`). What crosses the bus per step is small: the
//! Gram matrices (SᵀMS twice for SVQB, SᵀLS for Rayleigh–Ritz, XₒₗₐᵀMX for the update
//! direction; at most 40 × 40 f64) come back, their coefficient matrices go up, and the
//! preconditioner's PCG reads its right-hand sides from the residual block and writes its
//! solutions into the basis without leaving the device. At the end the Ritz vectors and the
//! GPS embedding come back.
//!
//! On an adapter without f64 shaders [`super::gpu::eigs_gpu`] runs the host iteration, which
//! sends the residual block up every step.

use super::block::{self, GramMode};
use crate::error::{Error, Result};
use crate::gpu::{GpuContext, Kernel};
use crate::linalg::aggregation::Prolongation;
use crate::linalg::pcg;
use crate::linalg::Csr;
use faer::Mat;
use std::sync::Arc;

/// Whether the resident iteration's blocks (n × (2p + k) f64, from `p` start vectors) and its
/// preconditioner's k columns fit the adapter's storage binding.
pub fn fits(g: &GpuContext, n: usize, p: usize, k: usize, system: &pcg::System<'_>) -> bool {
    (n * (2 * p + k) * 8) as u64 <= g.max_binding_bytes() && k <= system.batch_columns(g)
}

/// Columns `first .. first + count` of a block: (buffer, first, count).
type Span<'a> = (&'a wgpu::Buffer, usize, usize);

/// The kernels.
struct Kernels {
    spmm: Arc<Kernel>,
    gram: Arc<Kernel>,
    reduce: Arc<Kernel>,
    combine: Arc<Kernel>,
    resid: Arc<Kernel>,
    cast_up: Arc<Kernel>,
    cast_down: Arc<Kernel>,
    shift: Arc<Kernel>,
    prolong: Arc<Kernel>,
    gps: Arc<Kernel>,
}

/// The operator and the work blocks on the device.
pub struct Device<'g> {
    g: &'g GpuContext,
    k: Kernels,
    n: usize,
    row_ptr: Arc<wgpu::Buffer>,
    col: Arc<wgpu::Buffer>,
    hi: Arc<wgpu::Buffer>,
    lo: Arc<wgpu::Buffer>,
    mass: Arc<wgpu::Buffer>,
    total_mass: f64,
}

/// What the resident iteration returns.
pub struct Outcome {
    /// The k lowest Ritz values, ascending.
    pub values: Vec<f64>,
    /// Their vectors (M-orthonormal), read back.
    pub vectors: Vec<Vec<f64>>,
    /// LOBPCG steps.
    pub steps: usize,
    /// PCG iterations × columns on the device (operator applications of the preconditioner).
    pub pcg_applications: usize,
    /// L·S products × columns of the Rayleigh–Ritz (on the device).
    pub rr_applications: usize,
    /// The GPS embedding (#V × k, row-major f32) computed on the device and its buffer.
    pub gps: (Vec<f32>, Arc<wgpu::Buffer>),
}

impl<'g> Device<'g> {
    /// Loads the kernels and uploads L (split into hi + lo f32: hi is shared with the PCG's
    /// f32 L) and M. Fails with [`Error::Gpu`] without f64 shaders.
    pub fn new(g: &'g GpuContext, l: &Csr, mass: &[f64]) -> Result<Device<'g>> {
        if !g.f64 {
            return Err(Error::gpu(format!(
                "{} has no f64 shaders: the resident LOBPCG cannot run",
                g.info.name
            )));
        }
        let kernel = |d| g.kernel(d);
        let k = Kernels {
            spmm: kernel(&block::LOB_SPMM)?,
            gram: kernel(&block::LOB_GRAM)?,
            reduce: kernel(&block::LOB_GRAM_REDUCE)?,
            combine: kernel(&block::LOB_COMBINE)?,
            resid: kernel(&block::LOB_RESID)?,
            cast_up: kernel(&block::LOB_CAST_UP)?,
            cast_down: kernel(&block::LOB_CAST_DOWN)?,
            shift: kernel(&block::LOB_SHIFT)?,
            prolong: kernel(&block::LOB_PROLONG)?,
            gps: kernel(&block::LOB_GPS)?,
        };
        let (hi, lo) = block::split_values(&l.val);
        Ok(Device {
            g,
            k,
            n: l.n,
            row_ptr: g.storage_shared("L.row_ptr", &l.row_ptr)?,
            col: g.storage_shared("L.col", &l.col)?,
            hi: g.storage_shared("L.val", &hi)?,
            lo: g.storage_shared("L.val_lo", &lo)?,
            mass: g.storage_shared("M", mass)?,
            total_mass: mass.iter().sum(),
        })
    }

    /// A zeroed f64 block of `cols` columns.
    fn block(&self, label: &str, cols: usize) -> Result<wgpu::Buffer> {
        self.g.storage_zeroed::<f64>(label, self.n * cols.max(1))
    }

    /// Records one dispatch of `kernel` over `threads` invocations with `params` first.
    fn run<P: bytemuck::Pod>(
        &self,
        enc: &mut wgpu::CommandEncoder,
        kernel: &Kernel,
        params: &P,
        buffers: &[&wgpu::Buffer],
        threads: usize,
    ) -> Result<()> {
        let u = self.g.uniform(kernel.desc.name, params)?;
        let mut all: Vec<&wgpu::Buffer> = vec![&u];
        all.extend_from_slice(buffers);
        self.g.dispatch(enc, kernel, &all, threads);
        Ok(())
    }

    fn cols(&self, n_cols: usize) -> block::ColsParams {
        block::ColsParams {
            n_rows: self.n as u32,
            n_cols: n_cols as u32,
            ..Default::default()
        }
    }

    /// Y[:, y0 ..] = L X[:, x0 ..], `n_cols` columns.
    fn spmm(
        &self,
        enc: &mut wgpu::CommandEncoder,
        x: &wgpu::Buffer,
        x0: usize,
        n_cols: usize,
        y: &wgpu::Buffer,
        y0: usize,
    ) -> Result<()> {
        let p = block::SpmmParams {
            n_rows: self.n as u32,
            n_cols: n_cols as u32,
            x0: x0 as u32,
            y0: y0 as u32,
        };
        let bufs = [&*self.row_ptr, &*self.col, &*self.hi, &*self.lo, x, y];
        self.run(enc, &self.k.spmm, &p, &bufs, self.n)
    }

    /// The Gram matrices `specs` (A's columns, B's columns, mode) computed in one submission
    /// and read back (each na × nb row-major, or its diagonal).
    fn grams(&self, specs: &[(Span<'_>, Span<'_>, GramMode)]) -> Result<Vec<Vec<f64>>> {
        let g = self.g;
        let (chunk, groups) = block::gram_grouping(self.n);
        let mut enc = g.encoder("lobpcg.gram");
        let mut outs = Vec::new();
        for &((a, a0, na), (b, b0, nb), mode) in specs {
            let pairs = mode.pairs(na, nb);
            let partials = g.storage_zeroed::<f64>("lobpcg.partials", groups * pairs)?;
            let out = g.storage_zeroed::<f64>("lobpcg.gram", pairs)?;
            let p = block::GramParams {
                n_rows: self.n as u32,
                na: na as u32,
                nb: nb as u32,
                a0: a0 as u32,
                b0: b0 as u32,
                chunk: chunk as u32,
                n_groups: groups as u32,
                mode: mode.bits(),
            };
            self.run(
                &mut enc,
                &self.k.gram,
                &p,
                &[a, b, &self.mass, &partials],
                mode.threads(na, nb, groups),
            )?;
            let rp = block::ReduceParams {
                pairs: pairs as u32,
                n_groups: groups as u32,
                ..Default::default()
            };
            self.run(&mut enc, &self.k.reduce, &rp, &[&partials, &out], pairs)?;
            outs.push((out, pairs));
        }
        let reads: Vec<(&wgpu::Buffer, usize)> = outs.iter().map(|(b, p)| (b, *p)).collect();
        g.submit_and_read::<f64>("device LOBPCG", enc, &reads)
    }

    /// One Gram matrix as a na × nb matrix; `symmetric` (A and B the same columns, or G known
    /// to be symmetric): only the lower triangle is computed and it is mirrored.
    fn gram(&self, a: Span<'_>, b: Span<'_>, mass_power: u32, symmetric: bool) -> Result<Mat<f64>> {
        let mode = GramMode {
            mass_power,
            ones: false,
            diag: false,
            lower: symmetric,
        };
        let v = self.grams(&[(a, b, mode)])?.remove(0);
        let (na, nb) = (a.2, b.2);
        Ok(Mat::from_fn(na, nb, |i, j| {
            if symmetric && j > i {
                v[j * nb + i]
            } else {
                v[i * nb + j]
            }
        }))
    }

    /// Y[:, y0 .. y0 + C.ncols] = (Y +) X[:, x0 .. x0 + C.nrows] C.
    #[allow(clippy::too_many_arguments)]
    fn combine(
        &self,
        enc: &mut wgpu::CommandEncoder,
        x: &wgpu::Buffer,
        x0: usize,
        c: &Mat<f64>,
        y: &wgpu::Buffer,
        y0: usize,
        accumulate: bool,
    ) -> Result<()> {
        let coef: Vec<f64> = (0..c.nrows())
            .flat_map(|i| (0..c.ncols()).map(move |j| c[(i, j)]))
            .collect();
        let cb = self.g.storage_from("lobpcg.coef", &coef)?;
        let p = block::CombineParams {
            n_rows: self.n as u32,
            n_in: c.nrows() as u32,
            n_out: c.ncols() as u32,
            x0: x0 as u32,
            y0: y0 as u32,
            accumulate: accumulate as u32,
            ..Default::default()
        };
        self.run(enc, &self.k.combine, &p, &[x, &cb, y], self.n)
    }

    /// Removes the M-mean (the constant, L's zero mode) from columns y0 .. y0 + n_cols of y.
    fn deflate(&self, y: &wgpu::Buffer, y0: usize, n_cols: usize) -> Result<()> {
        if n_cols == 0 {
            return Ok(());
        }
        let mode = GramMode {
            mass_power: 1,
            ones: true,
            diag: false,
            lower: false,
        };
        let sums = self.grams(&[((y, 0, 1), (y, y0, n_cols), mode)])?.remove(0);
        let s: Vec<f64> = sums.iter().map(|v| v / self.total_mass).collect();
        let sb = self.g.storage_from("lobpcg.shift", &s)?;
        let p = block::OffsetParams {
            n_rows: self.n as u32,
            n_cols: n_cols as u32,
            y0: y0 as u32,
            ..Default::default()
        };
        let mut enc = self.g.encoder("lobpcg.deflate");
        self.run(&mut enc, &self.k.shift, &p, &[&sb, y], self.n)?;
        self.g.submit_wait(enc)
    }

    fn copy_cols(
        &self,
        enc: &mut wgpu::CommandEncoder,
        from: &wgpu::Buffer,
        f0: usize,
        to: &wgpu::Buffer,
        t0: usize,
        n_cols: usize,
    ) {
        let col = (self.n * 8) as u64;
        if n_cols > 0 {
            enc.copy_buffer_to_buffer(
                from,
                f0 as u64 * col,
                to,
                t0 as u64 * col,
                n_cols as u64 * col,
            );
        }
    }

    /// LOBPCG for the k lowest non-zero pairs, from the coarse vectors `coarse` (each `pr.nc`
    /// long) prolongated on the device, with the device PCG of `system` as the preconditioner:
    /// the iteration of [`super::gpu`]'s host `lobpcg`, step for step.
    #[allow(clippy::too_many_arguments)]
    pub fn lobpcg(
        &self,
        pr: &Prolongation,
        coarse: &[Vec<f64>],
        k: usize,
        tol: f64,
        max_steps: usize,
        system: &pcg::System<'_>,
    ) -> Result<Outcome> {
        let (g, n) = (self.g, self.n);
        let p = coarse.len();
        let cap = p + k + p;
        if !fits(g, n, p, k, system) {
            return Err(Error::gpu(format!(
                "the resident LOBPCG's {cap}-column f64 blocks exceed this adapter's storage binding"
            )));
        }
        let s = [self.block("lobpcg.s0", cap)?, self.block("lobpcg.s1", cap)?];
        let ls = self.block("lobpcg.ls", cap)?;
        let x = self.block("lobpcg.x", p)?;
        let lx = self.block("lobpcg.lx", p)?;
        let xprev = self.block("lobpcg.xprev", p)?;
        let r = self.block("lobpcg.r", p)?;
        let dir = self.block("lobpcg.p", p)?;
        // The start: P times the coarse vectors, without the constant.
        let flat: Vec<f64> = coarse.iter().flatten().copied().collect();
        let cb = g.storage_from("lobpcg.coarse", &flat)?;
        let agg = g.storage_shared("lobpcg.agg", &pr.agg)?;
        let mut enc = g.encoder("lobpcg.start");
        let pp = block::ProlongParams {
            n_rows: n as u32,
            n_coarse: pr.nc as u32,
            n_cols: p as u32,
            ..Default::default()
        };
        let bufs = [
            &*self.row_ptr,
            &*self.col,
            &*self.hi,
            &*self.lo,
            &agg,
            &cb,
            &s[0],
        ];
        self.run(&mut enc, &self.k.prolong, &pp, &bufs, n)?;
        g.submit_wait(enc)?;
        self.deflate(&s[0], 0, p)?;

        let (mut cur, mut m, mut steps) = (0usize, p, 0usize);
        let (mut pcg_applications, mut rr_applications) = (0usize, 0usize);
        loop {
            // Rayleigh–Ritz in the current search space: SVQB twice, then L S and Sᵀ L S.
            for _ in 0..2 {
                let gm = self.gram((&s[cur], 0, m), (&s[cur], 0, m), 1, true)?;
                let c = super::gpu::svqb_coefficients(&gm);
                let mut enc = g.encoder("lobpcg.svqb");
                self.combine(&mut enc, &s[cur], 0, &c, &s[1 - cur], 0, false)?;
                g.submit_wait(enc)?;
                cur = 1 - cur;
                m = c.ncols();
            }
            let mut enc = g.encoder("lobpcg.ls");
            self.spmm(&mut enc, &s[cur], 0, m, &ls, 0)?;
            g.submit_wait(enc)?;
            rr_applications += m;
            let h = self.gram((&s[cur], 0, m), (&ls, 0, m), 0, true)?;
            let eig = h
                .self_adjoint_eigen(faer::Side::Lower)
                .map_err(|_| Error::numerical("LOBPCG: the Rayleigh–Ritz eigenproblem failed"))?;
            let (ev, u) = (eig.S().column_vector(), eig.U());
            let take = p.min(m);
            let u_p = Mat::from_fn(m, take, |i, j| u[(i, j)]);
            let theta: Vec<f64> = (0..take).map(|j| ev[j]).collect();
            let tb = g.storage_from("lobpcg.theta", &theta)?;
            let mut enc = g.encoder("lobpcg.ritz");
            self.combine(&mut enc, &s[cur], 0, &u_p, &x, 0, false)?;
            self.combine(&mut enc, &ls, 0, &u_p, &lx, 0, false)?;
            self.run(
                &mut enc,
                &self.k.resid,
                &self.cols(take),
                &[&tb, &self.mass, &lx, &x, &r],
                n,
            )?;
            g.submit_wait(enc)?;
            // ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖) of each wanted Ritz pair.
            let wanted = k.min(take);
            let diag = |mass_power| GramMode {
                mass_power,
                ones: false,
                diag: true,
                lower: false,
            };
            let norms = self.grams(&[
                ((&r, 0, wanted), (&r, 0, wanted), diag(0)),
                ((&x, 0, wanted), (&x, 0, wanted), diag(2)),
            ])?;
            let res: Vec<f64> = (0..wanted)
                .map(|j| norms[0][j].sqrt() / (theta[j].abs() * norms[1][j].sqrt()).max(1e-300))
                .collect();
            if (wanted == k && res.iter().all(|&v| v <= tol)) || steps >= max_steps {
                return self.finish(
                    &x,
                    &theta[..wanted],
                    steps,
                    pcg_applications,
                    rr_applications,
                );
            }
            steps += 1;
            let nxt = 1 - cur;
            // The update direction: the part of the new X that did not come from the old X.
            let mut prev_cols = 0;
            if steps > 1 {
                let gp = self.gram((&xprev, 0, take), (&x, 0, take), 1, false)?;
                let neg = Mat::from_fn(take, take, |i, j| -gp[(i, j)]);
                let mut enc = g.encoder("lobpcg.dir");
                self.copy_cols(&mut enc, &x, 0, &dir, 0, take);
                self.combine(&mut enc, &xprev, 0, &neg, &dir, 0, true)?;
                g.submit_wait(enc)?;
                prev_cols = take;
            }
            // W = T(R) for the wanted pairs not yet converged, solved on the device straight
            // from R into the next basis.
            let active: Vec<u32> = (0..wanted)
                .filter(|&j| res[j] > tol)
                .map(|j| j as u32)
                .collect();
            let na = active.len();
            if na > 0 {
                let idx = g.storage_from("lobpcg.active", &active)?;
                let bb: Vec<f64> = active.iter().map(|&j| norms[0][j as usize]).collect();
                let down = g.uniform("lob_cast_down", &self.cols(na))?;
                let up = g.uniform(
                    "lob_cast_up",
                    &block::OffsetParams {
                        n_rows: n as u32,
                        n_cols: na as u32,
                        y0: take as u32,
                        ..Default::default()
                    },
                )?;
                let fill = |enc: &mut wgpu::CommandEncoder, rhs: &wgpu::Buffer| {
                    g.dispatch(enc, &self.k.cast_down, &[&down, &idx, &r, rhs], n);
                };
                let take_x = |enc: &mut wgpu::CommandEncoder, sol: &wgpu::Buffer| {
                    g.dispatch(enc, &self.k.cast_up, &[&up, sol, &s[nxt]], n);
                };
                let info = system.solve_resident(g, na, &bb, &fill, &take_x)?;
                pcg_applications += info.iterations * na;
                self.deflate(&s[nxt], take, na)?;
            }
            let mut enc = g.encoder("lobpcg.basis");
            self.copy_cols(&mut enc, &x, 0, &s[nxt], 0, take);
            let c = prev_cols.min(cap - take - na);
            self.copy_cols(&mut enc, &dir, 0, &s[nxt], take + na, c);
            self.copy_cols(&mut enc, &x, 0, &xprev, 0, take);
            g.submit_wait(enc)?;
            cur = nxt;
            m = take + na + c;
        }
    }

    /// Reads back the Ritz vectors and makes the GPS embedding on the device.
    fn finish(
        &self,
        x: &wgpu::Buffer,
        theta: &[f64],
        steps: usize,
        pcg_applications: usize,
        rr_applications: usize,
    ) -> Result<Outcome> {
        let (g, n, k) = (self.g, self.n, theta.len());
        let scale: Vec<f64> = theta.iter().map(|l| 1.0 / l.sqrt()).collect();
        let sb = g.storage_from("lobpcg.scale", &scale)?;
        let gps = Arc::new(g.storage_zeroed::<f32>("gps", n * k)?);
        let mut enc = g.encoder("lobpcg.gps");
        self.run(&mut enc, &self.k.gps, &self.cols(k), &[&sb, x, &gps], n)?;
        let host_gps = g
            .submit_and_read::<f32>("device LOBPCG", enc, &[(&gps, n * k)])?
            .remove(0);
        let flat = g
            .submit_and_read::<f64>("device LOBPCG", g.encoder("lobpcg.x"), &[(x, n * k)])?
            .remove(0);
        Ok(Outcome {
            values: theta.to_vec(),
            vectors: flat.chunks(n).map(<[f64]>::to_vec).collect(),
            steps,
            pcg_applications,
            rr_applications,
            gps: (host_gps, gps),
        })
    }
}
