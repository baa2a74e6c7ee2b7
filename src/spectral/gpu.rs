//! The GPU eigensolver: Chebyshev-filtered Lanczos on the device in f32, then a host f64
//! refinement.
//!
//! 1. On the device, the Lanczos driver ([`super::lanczos`]) runs on T = p(A), A = M⁻¹L, where
//!    p is the Chebyshev polynomial of degree d that is bounded by 1 on [a, b] and grows fast
//!    below a: the wanted low eigenvalues get the largest p(λ). b bounds the spectrum
//!    (Gershgorin: maxᵢ Σⱼ|Lᵢⱼ|/Mᵢ); a comes from Weyl's law (λⱼ ≈ 4πj/area), doubled, and is
//!    doubled again if the result shows λ_k too close to it. Vectors stay on the device: the
//!    filter is d `cheb_step` dispatches, inner products are `mdot` with an on-device reduction,
//!    updates are `block_axpy`; only the small Gram–Schmidt coefficients come back.
//! 2. f32 vectors limit the relative residual to about ε₃₂·λ_max/λ (measured λ_max/λ₁: 9e4 on
//!    CesiumMan, 1.3e7 on the MakeHuman body), far above 1e-4. So the k + 2 Ritz vectors are
//!    read back once and polished on the host in f64 by LOBPCG with a Jacobi (diag L)
//!    preconditioner (`refine`): the device's error is rounding noise, largest on the vertices
//!    with tiny mass, which the diagonal scaling removes locally in a few steps (16 on
//!    CesiumMan, 0.3 s; the global smoothing x ← x − M⁻¹Lx/λ_max used before took 3 025 steps).

use super::cheb_step;
use super::lanczos::{self, KrylovBackend, LanczosParams};
use super::{residuals, EigenInfo, EigenParams, Eigenpairs};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::linalg::{block_axpy, mdot, spmv::GpuCsr, Csr};
use faer::Mat;
use std::time::Instant;

/// The filtered operator on the device.
struct FilteredGpu<'a> {
    gpu: &'a GpuContext,
    n: usize,
    a: GpuCsr,
    inv_mass: wgpu::Buffer,
    mass: wgpu::Buffer,
    ones: wgpu::Buffer,
    /// Every entry −1/ΣM: deflation adds this times ⟨1, x⟩_M without a readback.
    neg_inv_total: wgpu::Buffer,
    /// Filter degree, and the `cheb_step` params of its first and of its later steps.
    degree: usize,
    first_step: wgpu::Buffer,
    next_step: wgpu::Buffer,
}

impl<'a> FilteredGpu<'a> {
    /// Uploads L (f32), M, 1/M and the constant vectors once; [`Self::set_filter`] chooses the
    /// polynomial.
    fn new(gpu: &'a GpuContext, l: &Csr, mass: &[f64]) -> Result<Self> {
        let n = l.n;
        let total: f64 = mass.iter().sum();
        let inv: Vec<f32> = mass.iter().map(|&m| (1.0 / m) as f32).collect();
        let m32: Vec<f32> = mass.iter().map(|&m| m as f32).collect();
        let placeholder = gpu.uniform("cheb.params", &cheb_step::Params::default())?;
        Ok(FilteredGpu {
            gpu,
            n,
            a: GpuCsr::upload(gpu, &l.row_ptr, &l.col, &l.values_f32())?,
            inv_mass: gpu.storage_from("inv_mass", &inv)?,
            mass: gpu.storage_from("mass", &m32)?,
            ones: gpu.storage_from("ones", &vec![1f32; n])?,
            neg_inv_total: gpu.storage_from("neg_inv_total", &vec![(-1.0 / total) as f32; n])?,
            degree: 1,
            first_step: placeholder.clone(),
            next_step: placeholder,
        })
    }

    /// The Chebyshev filter of degree `degree` for the interval [cut, b]: with centre c and
    /// half-width e, y₁ = (c x − A x)/e and y_{j+1} = 2(c y_j − A y_j)/e − y_{j−1}.
    fn set_filter(&mut self, cut: f64, b: f64, degree: usize) {
        let (c, e) = ((b + cut) / 2.0, (b - cut) / 2.0);
        let params = |alpha: f64, beta: f64, gamma: f32| cheb_step::Params {
            n_rows: self.n as u32,
            alpha: alpha as f32,
            beta: beta as f32,
            gamma,
        };
        self.first_step = Self::must(
            self.gpu
                .uniform("cheb.first", &params(-1.0 / e, c / e, 0.0)),
        );
        self.next_step = Self::must(
            self.gpu
                .uniform("cheb.next", &params(-2.0 / e, 2.0 * c / e, -1.0)),
        );
        self.degree = degree;
    }

    fn coef(&self, values: &[f32]) -> Result<wgpu::Buffer> {
        self.gpu.storage_from("coef", values)
    }

    fn must<T>(r: Result<T>) -> T {
        // The trait has no error channel: device failures surface as a panic caught by
        // `eigs_gpu`, which turns them into Error::Gpu.
        r.unwrap_or_else(|e| std::panic::panic_any(e.to_string()))
    }
}

impl KrylovBackend for FilteredGpu<'_> {
    type Vector = wgpu::Buffer;

    fn n(&self) -> usize {
        self.n
    }

    fn start(&mut self, seed: u64) -> wgpu::Buffer {
        let mut r = crate::rng::Rng(seed);
        let v: Vec<f32> = (0..self.n).map(|_| r.next_f32() - 0.5).collect();
        Self::must(self.gpu.storage_from("v", &v))
    }

    fn apply(&mut self, xs: &[&wgpu::Buffer]) -> Vec<wgpu::Buffer> {
        let g = self.gpu;
        let k = Self::must(g.kernel(&cheb_step::KERNEL));
        let (row_ptr, col, val) = self.a.buffers();
        xs.iter()
            .map(|x| {
                let bufs: Vec<wgpu::Buffer> = (0..3)
                    .map(|_| Self::must(g.storage_zeroed::<f32>("cheb", self.n)))
                    .collect();
                let mut enc = g.encoder("cheb");
                let step = |enc: &mut wgpu::CommandEncoder,
                            x: &wgpu::Buffer,
                            prev: &wgpu::Buffer,
                            out: &wgpu::Buffer,
                            first: bool| {
                    let p = if first {
                        &self.first_step
                    } else {
                        &self.next_step
                    };
                    g.dispatch(
                        enc,
                        &k,
                        &[p, row_ptr, col, val, &self.inv_mass, x, prev, out],
                        self.n,
                    );
                };
                step(&mut enc, x, &self.ones, &bufs[0], true);
                // Rotation: (prev, cur) → next, over the three buffers and the input.
                let mut prev_idx: Option<usize> = None; // None = the input x
                let mut cur = 0usize;
                for _ in 1..self.degree {
                    let next = (0..3).find(|&i| i != cur && Some(i) != prev_idx).unwrap();
                    let prev_buf: &wgpu::Buffer = match prev_idx {
                        Some(i) => &bufs[i],
                        None => x,
                    };
                    step(&mut enc, &bufs[cur], prev_buf, &bufs[next], false);
                    prev_idx = Some(cur);
                    cur = next;
                }
                g.queue.submit([enc.finish()]);
                bufs.into_iter().nth(cur).unwrap()
            })
            .collect()
    }

    fn deflate(&mut self, x: &mut wgpu::Buffer) {
        // x ← x − (⟨1, x⟩_M / ΣM)·1, all on the device: the inner product lands in `mean` and
        // is the coefficient of the constant vector −1/ΣM.
        let g = self.gpu;
        let mean = Self::must(g.storage_zeroed::<f32>("deflate.mean", 1));
        let mut enc = g.encoder("deflate");
        Self::must(mdot::record(
            g, &mut enc, &self.ones, x, &self.mass, self.n, 1, &mean, 0,
        ));
        Self::must(block_axpy::record(
            g,
            &mut enc,
            &self.neg_inv_total,
            &mean,
            x,
            self.n,
            1,
            1,
            1.0,
        ));
        g.queue.submit([enc.finish()]);
    }

    fn dots(&mut self, basis: &[wgpu::Buffer], w: &wgpu::Buffer) -> Vec<f64> {
        let g = self.gpu;
        let out = Self::must(g.storage_zeroed::<f32>("dots", basis.len()));
        let mut enc = g.encoder("dots");
        for (i, v) in basis.iter().enumerate() {
            Self::must(mdot::record(
                g, &mut enc, v, w, &self.mass, self.n, 1, &out, i,
            ));
        }
        let r = Self::must(g.submit_and_read::<f32>("dots", enc, &[(&out, basis.len())]));
        r[0].iter().map(|&x| x as f64).collect()
    }

    fn subtract(&mut self, basis: &[wgpu::Buffer], c: &[f64], w: &mut wgpu::Buffer) {
        let g = self.gpu;
        let mut enc = g.encoder("subtract");
        for (v, &ci) in basis.iter().zip(c) {
            let coef = Self::must(self.coef(&[-ci as f32]));
            Self::must(block_axpy::record(
                g, &mut enc, v, &coef, w, self.n, 1, 1, 1.0,
            ));
        }
        g.queue.submit([enc.finish()]);
    }

    fn scale(&mut self, a: f64, x: &mut wgpu::Buffer) {
        let g = self.gpu;
        let coef = Self::must(self.coef(&[0.0]));
        let mut enc = g.encoder("scale");
        Self::must(block_axpy::record(
            g, &mut enc, &self.ones, &coef, x, self.n, 0, 1, a as f32,
        ));
        g.queue.submit([enc.finish()]);
    }

    fn combine(&mut self, basis: &[wgpu::Buffer], y: &Mat<f64>) -> Vec<wgpu::Buffer> {
        let g = self.gpu;
        (0..y.ncols())
            .map(|c| {
                let out = Self::must(g.storage_zeroed::<f32>("combine", self.n));
                let mut enc = g.encoder("combine");
                for (i, v) in basis.iter().enumerate() {
                    let coef = Self::must(self.coef(&[y[(i, c)] as f32]));
                    Self::must(block_axpy::record(
                        g, &mut enc, v, &coef, &out, self.n, 1, 1, 1.0,
                    ));
                }
                g.queue.submit([enc.finish()]);
                out
            })
            .collect()
    }
}

/// `L·Xⱼ` for every column of `x`.
fn apply_l(l: &Csr, x: &Mat<f64>) -> Mat<f64> {
    use rayon::prelude::*;
    let cols: Vec<Vec<f64>> = (0..x.ncols())
        .into_par_iter()
        .map(|j| {
            let xj: Vec<f64> = x.col(j).iter().copied().collect();
            let mut o = vec![0f64; l.n];
            l.mul_vec(&xj, &mut o);
            o
        })
        .collect();
    Mat::from_fn(l.n, x.ncols(), |i, j| cols[j][i])
}

/// M-orthonormal basis of the columns of `s` (SVQB, twice): columns that are numerically
/// dependent on the others are dropped.
fn m_orthonormalize(s: &Mat<f64>, mass: &[f64]) -> Mat<f64> {
    let mut s = s.clone();
    for _ in 0..2 {
        let ms = Mat::from_fn(s.nrows(), s.ncols(), |i, j| mass[i] * s[(i, j)]);
        let g = s.transpose() * &ms;
        let d: Vec<f64> = (0..g.ncols())
            .map(|i| 1.0 / g[(i, i)].max(1e-300).sqrt())
            .collect();
        let gs = Mat::from_fn(g.nrows(), g.ncols(), |i, j| d[i] * g[(i, j)] * d[j]);
        let eig = gs
            .self_adjoint_eigen(faer::Side::Lower)
            .expect("small symmetric eigenproblem");
        let (ev, u) = (eig.S().column_vector(), eig.U());
        let top = (0..ev.nrows()).map(|i| ev[i]).fold(0.0, f64::max);
        let keep: Vec<usize> = (0..ev.nrows()).filter(|&i| ev[i] > 1e-12 * top).collect();
        let c = Mat::from_fn(s.ncols(), keep.len(), |i, j| {
            d[i] * u[(i, keep[j])] / ev[keep[j]].sqrt()
        });
        s = &s * &c;
    }
    s
}

/// Host f64 refinement of a subspace by LOBPCG with a Jacobi preconditioner: each step, the
/// Rayleigh–Ritz of L in span{X, W, P} (W = D⁻¹(LX − MXΘ), D = diag L, P the previous update),
/// until the k lowest relative residuals are ≤ `tol` or `max_steps` steps. The diagonal
/// preconditioner is what makes this work where the f32 device vectors stop: their error is
/// rounding noise concentrated on the few vertices with tiny mass and large stiffness, which
/// D⁻¹ scales down locally, while a global step (1/λ_max) barely moves the rest.
/// Returns (values ascending, vectors, steps).
fn refine(
    l: &Csr,
    mass: &[f64],
    x: Vec<Vec<f64>>,
    k: usize,
    tol: f64,
    max_steps: usize,
) -> (Vec<f64>, Vec<Vec<f64>>, usize) {
    let n = l.n;
    let diag: Vec<f64> = (0..n)
        .map(|i| {
            let (c, v) = l.row(i);
            let d = c
                .iter()
                .zip(v)
                .find(|(&j, _)| j as usize == i)
                .map_or(0.0, |(_, &v)| v);
            d.max(1e-300)
        })
        .collect();
    let total: f64 = mass.iter().sum();
    let p = x.len();
    let mut basis = Mat::from_fn(n, p, |i, j| x[j][i]);
    let mut prev: Option<Mat<f64>> = None;
    let mut steps = 0;
    loop {
        // Rayleigh–Ritz in the current search space.
        let s = m_orthonormalize(&basis, mass);
        let ls = apply_l(l, &s);
        let h = s.transpose() * &ls;
        let eig = h
            .self_adjoint_eigen(faer::Side::Lower)
            .expect("small symmetric eigenproblem");
        let (ev, u) = (eig.S().column_vector(), eig.U());
        let take = p.min(s.ncols());
        let u_p = Mat::from_fn(s.ncols(), take, |i, j| u[(i, j)]);
        let xs = &s * &u_p;
        let lxs = &ls * &u_p;
        let theta: Vec<f64> = (0..take).map(|j| ev[j]).collect();
        let vecs: Vec<Vec<f64>> = (0..k)
            .map(|j| xs.col(j).iter().copied().collect())
            .collect();
        let res = residuals(l, mass, &theta[..k], &vecs);
        if res.iter().all(|&r| r <= tol) || steps >= max_steps {
            return (theta[..k].to_vec(), vecs, steps);
        }
        steps += 1;
        // The update direction: the part of the new X that did not come from the old X.
        if steps > 1 {
            let old = basis.subcols(0, take);
            let mx = Mat::from_fn(n, take, |i, j| mass[i] * xs[(i, j)]);
            prev = Some(&xs - old * (old.transpose() * &mx));
        }
        let mut w = Mat::from_fn(n, take, |i, j| {
            (lxs[(i, j)] - theta[j] * mass[i] * xs[(i, j)]) / diag[i]
        });
        // Keep the search space M-orthogonal to the constant (the zero mode, deflated).
        for j in 0..take {
            let c: f64 = (0..n).map(|i| mass[i] * w[(i, j)]).sum::<f64>() / total;
            for i in 0..n {
                w[(i, j)] -= c;
            }
        }
        let mut cols = take + w.ncols() + prev.as_ref().map_or(0, |q| q.ncols());
        cols = cols.min(n);
        let mut next = Mat::<f64>::zeros(n, cols);
        next.subcols_mut(0, take).copy_from(&xs);
        next.subcols_mut(take, w.ncols()).copy_from(&w);
        if let Some(q) = &prev {
            let c = q.ncols().min(cols - take - w.ncols());
            next.subcols_mut(take + w.ncols(), c)
                .copy_from(q.subcols(0, c));
        }
        basis = next;
    }
}

/// The k smallest non-zero eigenpairs of L φ = λ M φ with the device doing the Krylov work (see
/// the module docs). `l`, `mass` as for [`super::eigs`]; the mesh must be connected (the
/// spectral stage embeds the main body).
pub fn eigs_gpu(gpu: &GpuContext, l: &Csr, mass: &[f64], p: &EigenParams) -> Result<Eigenpairs> {
    let n = l.n;
    let k = p.k;
    let area: f64 = mass.iter().sum();
    let b = (0..n)
        .map(|i| l.row(i).1.iter().map(|v| v.abs()).sum::<f64>() / mass[i])
        .fold(0.0, f64::max);
    let extra = (k / 2).max(5);
    let mut cut = 2.0 * 4.0 * std::f64::consts::PI * (k + extra) as f64 / area;
    let t0 = Instant::now();
    let mut backend = FilteredGpu::new(gpu, l, mass)?;
    for _attempt in 0..4 {
        let t = ((b + cut) / (b - cut)).acosh();
        // Capped: past a few hundred steps a stronger filter costs more device time than the
        // Lanczos restarts it saves, and the host polish absorbs the rest. Measured on the
        // MakeHuman body (uncapped degree > 2000): cap 2000 → 251 s on the device, 400 → 158 s,
        // 150 → 241 s, all meeting the residual target.
        let degree = ((12.0 / t).ceil() as usize).clamp(4, 400);
        backend.set_filter(cut, b, degree);
        let params = LanczosParams {
            k: k + 2,
            tol: 1e-5,
            ..Default::default()
        };
        let run = crate::error::quiet_catch(|| {
            let (_, vecs, info) = lanczos::lanczos(&mut backend, &params);
            let host: Result<Vec<Vec<f64>>> = vecs
                .iter()
                .map(|v| {
                    let enc = gpu.encoder("readback");
                    gpu.submit_and_read::<f32>("ritz", enc, &[(v, n)])
                        .map(|r| r[0].iter().map(|&x| x as f64).collect())
                })
                .collect();
            (host, info)
        });
        let (host, linfo) = match run {
            Ok((h, i)) => (h?, i),
            Err(e) => {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .unwrap_or_else(|| "device failure".into());
                return Err(Error::Gpu(msg));
            }
        };
        let iterate_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (values, vectors, steps) = refine(l, mass, host, k, 1e-5, 500);
        let refine_s = t1.elapsed().as_secs_f64();
        if values[k - 1] > 0.8 * cut {
            cut *= 2.0; // the filter's cut was too low for the wanted pairs: widen and redo
            continue;
        }
        let res = residuals(l, mass, &values, &vectors);
        return Ok(Eigenpairs {
            values,
            vectors,
            zero_modes: 1,
            symbolic: None,
            info: EigenInfo {
                method: format!(
                    "gpu ({}): Chebyshev-filtered Lanczos in f32 (degree {degree}, cut {cut:.3e}, bound {b:.3e}), then {steps} host f64 Jacobi-preconditioned LOBPCG steps",
                    gpu.info.name
                ),
                shift: 0.0,
                factor_nnz: 0,
                residuals: res,
                lanczos: linfo,
                factor_s: 0.0,
                refine_s,
                iterate_s,
            },
        });
    }
    Err(Error::numerical(
        "GPU eigensolver: the filter cut could not be placed above the wanted eigenvalues",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::laplacian::laplacian_and_mass;

    /// The host polish recovers f64-accurate pairs from f32-rounded, noisy vectors on a mesh
    /// made ill-conditioned on purpose (a few vertices pushed next to a neighbour), where the
    /// noise sits on the tiny-mass vertices as it does after the device solve.
    #[test]
    fn refine_reaches_f64_residuals_from_noisy_f32_vectors() {
        let (mut p, f) = crate::testing::icosphere(3);
        for a in [20usize, 100, 300, 500] {
            // Move vertex a 99.9% of the way towards one of its neighbours.
            let nb = f.iter().find(|t| t.contains(&(a as u32))).unwrap();
            let o = nb.iter().map(|&v| v as usize).find(|&v| v != a).unwrap();
            let (pa, po) = (p[a], p[o]);
            p[a] = std::array::from_fn(|c| po[c] + 0.001 * (pa[c] - po[c]));
        }
        let (l, mass, _) = laplacian_and_mass(&p, &f);
        let (vals, vecs) = crate::spectral::dense_eigs(&l, &mass);
        let ratio = vals[vals.len() - 1] / vals[1];
        assert!(
            ratio > 1e5,
            "fixture should be ill-conditioned, λmax/λ1 = {ratio:.1e}"
        );
        let k = 10;
        let mut rng = crate::rng::Rng(7);
        // k + 2 vectors: exact ones mixed a little, rounded to f32, plus f32-level noise.
        let x: Vec<Vec<f64>> = (1..k + 3)
            .map(|j| {
                (0..l.n)
                    .map(|i| {
                        let mix = 1e-3 * vecs[j % (k + 2) + 1][i];
                        let v = (vecs[j][i] + mix) as f32;
                        (v * (1.0 + 1e-6 * (rng.next_f32() - 0.5))) as f64
                    })
                    .collect()
            })
            .collect();
        let before = crate::spectral::residuals(&l, &mass, &vals[1..k + 1], &x[..k]);
        let (got, v, steps) = refine(&l, &mass, x, k, 1e-7, 200);
        let after = crate::spectral::residuals(&l, &mass, &got, &v);
        for i in 0..k {
            let rel = (got[i] - vals[i + 1]).abs() / vals[i + 1];
            assert!(
                rel < 1e-10,
                "λ{}: {} vs {} ({rel:.1e})",
                i + 1,
                got[i],
                vals[i + 1]
            );
        }
        let worst = after.iter().cloned().fold(0.0, f64::max);
        let first = before.iter().cloned().fold(0.0, f64::max);
        assert!(
            worst <= 1e-7,
            "residual {worst:.1e} after {steps} steps (from {first:.1e})"
        );
        eprintln!(
            "refine: residual {first:.1e} -> {worst:.1e} in {steps} steps, λmax/λ1 {ratio:.1e}"
        );
    }
}
