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
//!    CesiumMan, 1.3e7 on the MakeHuman body), far above 1e-4. So the k Ritz vectors are read
//!    back once and refined on the host in f64: damped smoothing x ← x − Ax/b (which removes the
//!    rounding noise, a high-frequency signal, and barely touches the low modes), then an
//!    M-orthonormal Rayleigh–Ritz with L, repeated until the residuals are small.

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
        let placeholder = gpu.uniform("cheb.params", &cheb_step::Params::default());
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
        self.first_step = self
            .gpu
            .uniform("cheb.first", &params(-1.0 / e, c / e, 0.0));
        self.next_step = self
            .gpu
            .uniform("cheb.next", &params(-2.0 / e, 2.0 * c / e, -1.0));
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
        let mut r = crate::testing::Rng(seed);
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

/// Host f64 refinement of a subspace: smoothing steps x ← x − M⁻¹Lx/b, M-orthonormalisation and
/// Rayleigh–Ritz, until every relative residual is ≤ `tol` (or `max_steps`). Returns
/// (values ascending, vectors, smoothing steps).
fn refine(
    l: &Csr,
    mass: &[f64],
    b: f64,
    mut x: Vec<Vec<f64>>,
    k: usize,
    tol: f64,
    max_steps: usize,
) -> (Vec<f64>, Vec<Vec<f64>>, usize) {
    let n = l.n;
    let mut steps = 0;
    let mut y = vec![0f64; n];
    loop {
        // M-orthonormalise (modified Gram–Schmidt in f64) and Rayleigh–Ritz with L.
        for i in 0..x.len() {
            for j in 0..i {
                let c: f64 = (0..n).map(|t| x[i][t] * x[j][t] * mass[t]).sum();
                let (head, tail) = x.split_at_mut(i);
                for t in 0..n {
                    tail[0][t] -= c * head[j][t];
                }
            }
            let nrm: f64 = (0..n)
                .map(|t| x[i][t] * x[i][t] * mass[t])
                .sum::<f64>()
                .sqrt();
            x[i].iter_mut().for_each(|v| *v /= nrm.max(1e-300));
        }
        let lx: Vec<Vec<f64>> = x
            .iter()
            .map(|v| {
                let mut o = vec![0f64; n];
                l.mul_vec(v, &mut o);
                o
            })
            .collect();
        let p = x.len();
        let h = Mat::<f64>::from_fn(p, p, |i, j| (0..n).map(|t| x[i][t] * lx[j][t]).sum());
        let eig = h
            .self_adjoint_eigen(faer::Side::Lower)
            .expect("small symmetric eigenproblem");
        let (s, u) = (eig.S().column_vector(), eig.U());
        let vals: Vec<f64> = (0..k).map(|i| s[i]).collect();
        let vecs: Vec<Vec<f64>> = (0..k)
            .map(|i| {
                (0..n)
                    .map(|t| (0..p).map(|j| u[(j, i)] * x[j][t]).sum())
                    .collect()
            })
            .collect();
        let res = residuals(l, mass, &vals, &vecs);
        if res.iter().all(|&r| r <= tol) || steps >= max_steps {
            return (vals, vecs, steps);
        }
        // 25 smoothing steps on every vector of the subspace.
        for v in x.iter_mut() {
            for _ in 0..25 {
                l.mul_vec(v, &mut y);
                for t in 0..n {
                    v[t] -= y[t] / (mass[t] * b);
                }
            }
        }
        steps += 25;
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
        let degree = ((12.0 / t).ceil() as usize).clamp(4, 2000);
        backend.set_filter(cut, b, degree);
        let params = LanczosParams {
            k: k + 2,
            tol: 1e-5,
            ..Default::default()
        };
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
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
        }));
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
        let (values, vectors, steps) = refine(l, mass, b, host, k, 1e-5, 4000);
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
            info: EigenInfo {
                method: format!(
                    "gpu ({}): Chebyshev-filtered Lanczos in f32 (degree {degree}, cut {cut:.3e}, bound {b:.3e}), then {steps} host f64 smoothing steps and Rayleigh–Ritz",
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
