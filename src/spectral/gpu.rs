//! The GPU eigensolver: LOBPCG from prolongated coarse pairs, preconditioned on the device.
//!
//! The first device solver ran Chebyshev-filtered Lanczos in f32 on the device with a host f64
//! polish: the filter's degree grows with √(λ_max/λ₁) (9e4 on CesiumMan, 1.3e7 on the MakeHuman
//! body), which took degree-254 filters and over 300 s on lavapipe for a 17k-vertex scan. This
//! one ([`eigs_gpu`]) needs few operator applications whatever that ratio: the start is the
//! coarse space's own eigenvectors, and the preconditioner is an approximate inverse of the
//! operator (multigrid-preconditioned PCG on the device), so LOBPCG converges in a handful of
//! steps (7 on CesiumMan and on the armadillo scan, 8 on the MakeHuman body, measured with the
//! converged pairs locked). The Rayleigh–Ritz steps and the residuals are f64 — on the device
//! where it has f64 shaders ([`super::resident`]), on the host otherwise (this module's
//! `lobpcg`, also the reference the resident iteration follows step for step); f32 on the
//! device limits only how good the preconditioner is, not the accuracy.

use super::lanczos::LanczosInfo;
use super::{residuals, EigenInfo, EigenParams, Eigenpairs};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::linalg::Csr;
use faer::Mat;
use std::time::Instant;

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

/// SVQB's coefficients for the Gram matrix `g` = SᵀMS of a block S: S·C is M-orthonormal,
/// the directions of `g` below 1e-12 of its largest eigenvalue (columns numerically dependent
/// on the others) dropped.
pub(super) fn svqb_coefficients(g: &Mat<f64>) -> Mat<f64> {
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
    Mat::from_fn(g.ncols(), keep.len(), |i, j| {
        d[i] * u[(i, keep[j])] / ev[keep[j]].sqrt()
    })
}

/// M-orthonormal basis of the columns of `s` (SVQB, twice): columns that are numerically
/// dependent on the others are dropped.
fn m_orthonormalize(s: &Mat<f64>, mass: &[f64]) -> Mat<f64> {
    let mut s = s.clone();
    for _ in 0..2 {
        let ms = Mat::from_fn(s.nrows(), s.ncols(), |i, j| mass[i] * s[(i, j)]);
        let g = s.transpose() * &ms;
        s = &s * svqb_coefficients(&g);
    }
    s
}

/// LOBPCG for the k lowest non-zero pairs of L φ = λ M φ, in f64 on the host, from the columns
/// of `start` (#V × p, p ≥ k, kept M-orthogonal to the constant): each step, the Rayleigh–Ritz
/// of L in span{X, W, P} with W = T(LX − MXΘ) (`precond` is T; the mesh is connected: its one
/// zero mode, the constant, is projected out of W) and P the previous update, until the k
/// lowest relative residuals are ≤ `tol` or `max_steps` steps. Returns (values ascending,
/// vectors, steps).
fn lobpcg(
    l: &Csr,
    mass: &[f64],
    start: Mat<f64>,
    k: usize,
    tol: f64,
    max_steps: usize,
    precond: &mut dyn FnMut(&Mat<f64>) -> Result<Mat<f64>>,
) -> Result<(Vec<f64>, Vec<Vec<f64>>, usize)> {
    let n = l.n;
    let total: f64 = mass.iter().sum();
    let deflate = |w: &mut Mat<f64>| {
        for j in 0..w.ncols() {
            let c: f64 = (0..n).map(|i| mass[i] * w[(i, j)]).sum::<f64>() / total;
            for i in 0..n {
                w[(i, j)] -= c;
            }
        }
    };
    let p = start.ncols();
    let mut basis = start;
    deflate(&mut basis);
    let mut prev: Option<Mat<f64>> = None;
    let mut steps = 0;
    loop {
        // Rayleigh–Ritz in the current search space.
        let s = m_orthonormalize(&basis, mass);
        let ls = apply_l(l, &s);
        let h = s.transpose() * &ls;
        let eig = h
            .self_adjoint_eigen(faer::Side::Lower)
            .map_err(|_| Error::numerical("LOBPCG: the Rayleigh–Ritz eigenproblem failed"))?;
        let (ev, u) = (eig.S().column_vector(), eig.U());
        let take = p.min(s.ncols());
        let u_p = Mat::from_fn(s.ncols(), take, |i, j| u[(i, j)]);
        let xs = &s * &u_p;
        let lxs = &ls * &u_p;
        let theta: Vec<f64> = (0..take).map(|j| ev[j]).collect();
        let r = Mat::from_fn(n, take, |i, j| {
            lxs[(i, j)] - theta[j] * mass[i] * xs[(i, j)]
        });
        // ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖) of each Ritz pair, from the residual block (as
        // `super::residuals` measures it, without another product with L).
        let wanted = k.min(take);
        let res: Vec<f64> = (0..wanted)
            .map(|j| {
                let r2: f64 = r.col(j).iter().map(|x| x * x).sum();
                let m2: f64 = (0..n).map(|i| (mass[i] * xs[(i, j)]).powi(2)).sum();
                r2.sqrt() / (theta[j].abs() * m2.sqrt()).max(1e-300)
            })
            .collect();
        if (wanted == k && res.iter().all(|&x| x <= tol)) || steps >= max_steps {
            let vecs = (0..wanted)
                .map(|j| xs.col(j).iter().copied().collect())
                .collect();
            return Ok((theta[..wanted].to_vec(), vecs, steps));
        }
        steps += 1;
        // The update direction: the part of the new X that did not come from the old X.
        if steps > 1 {
            let old = basis.subcols(0, take);
            let mx = Mat::from_fn(n, take, |i, j| mass[i] * xs[(i, j)]);
            prev = Some(&xs - old * (old.transpose() * &mx));
        }
        // Soft locking: only the wanted pairs not yet converged get a search direction (the
        // device solves for those columns only; converged and guard pairs stay in X).
        // Measured on the MakeHuman body: 7 steps instead of 6, and 32 % fewer columns sent.
        let active: Vec<usize> = (0..wanted).filter(|&j| res[j] > tol).collect();
        let r_active = Mat::from_fn(n, active.len(), |i, c| r[(i, active[c])]);
        let mut w = precond(&r_active)?;
        deflate(&mut w);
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

/// Conjugate-gradient iterations per application of the device preconditioner, at most.
const PRECOND_ITERATIONS: usize = 30;
/// Its stopping rule: ‖r‖ ≤ this × ‖b‖ per column (an approximate inverse is all LOBPCG needs).
const PRECOND_TOL: f64 = 1e-2;

/// The k smallest non-zero eigenpairs of L φ = λ M φ, the device doing the operator work:
///
/// 1. **start**: the pairs of the Galerkin problem on a smoothed-aggregation coarse space
///    (`linalg::aggregation`, about n/12 unknowns: Pᵀ L P with the lumped mass Pᵀ M), solved on
///    the host by the CPU path; k + extra vectors, prolongated to the mesh;
/// 2. **LOBPCG** in f64, preconditioned by T ≈ (L + σM)⁻¹ with σ half the coarse λ₁: a few
///    multigrid-preconditioned PCG iterations on the device in f32 for all the unconverged
///    columns at once ([`crate::linalg::pcg::System`]) — an approximate inverse makes the step
///    count independent of λ_max/λ₁, which the Chebyshev filter's degree was not, and f32 is
///    enough for a preconditioner while the f64 residuals set the accuracy. Where the adapter
///    has f64 shaders the whole iteration stays on the device ([`super::resident`]: the start
///    is prolongated there, and only Gram matrices and their coefficients cross the bus);
///    elsewhere the basis, the Rayleigh–Ritz and the residuals are on the host and each step
///    sends the residual block up.
///
/// `l`, `mass` as for [`super::eigs`]; the mesh must be connected (the spectral stage embeds
/// the main body). `info.lanczos.applications` counts operator applications (SpMV × vectors):
/// the device's PCG iterations × columns plus the Rayleigh–Ritz products.
pub fn eigs_gpu(gpu: &GpuContext, l: &Csr, mass: &[f64], p: &EigenParams) -> Result<Eigenpairs> {
    eigs_gpu_with(gpu, l, mass, p, true)
}

/// [`eigs_gpu`], with the resident iteration only where `resident` asks for it (and the
/// adapter allows it): the parity tests run both.
pub fn eigs_gpu_with(
    gpu: &GpuContext,
    l: &Csr,
    mass: &[f64],
    p: &EigenParams,
    resident: bool,
) -> Result<Eigenpairs> {
    use crate::linalg::aggregation::{galerkin, prolongation};
    use crate::linalg::pcg;
    let n = l.n;
    let k = p.k;
    let block = k + (k / 2).max(4);
    if n <= block + 1 {
        return Err(Error::numerical(format!(
            "cannot compute {k} eigenpairs of a mesh with {n} vertices on the GPU"
        )));
    }
    let t0 = Instant::now();
    let pr = prolongation(l, (n / 12).max(4 * block));
    let lc = galerkin(l, &pr);
    let mc = pr.restrict(mass);
    let coarse = super::eigs(
        &lc,
        &mc,
        &EigenParams {
            k: block.min(pr.nc.saturating_sub(2)),
            tol: 1e-8,
            ..Default::default()
        },
    )?;
    let start_s = t0.elapsed().as_secs_f64();
    let sigma = 0.5 * coarse.values[0];
    let shift: Vec<f64> = mass.iter().map(|&m| sigma * m).collect();
    let params = pcg::PcgParams {
        tol: PRECOND_TOL,
        max_iter: PRECOND_ITERATIONS,
        coarse_from: 2_000,
    };
    let system = pcg::System::new(l, &shift, &params)?;
    let (mut device_applications, mut host_applications, mut device_s) = (0usize, 0usize, 0.0);
    let p_start = coarse.vectors.len();
    let resident_ok = resident && gpu.f64 && super::resident::fits(gpu, n, p_start, k, &system);
    let (values, vectors, steps, where_) = if resident_ok {
        let t = Instant::now();
        let dev = super::resident::Device::new(gpu, l, mass)?;
        let out = dev.lobpcg(&pr, &coarse.vectors, k, 1e-5, 200, &system)?;
        device_s += t.elapsed().as_secs_f64();
        device_applications += out.pcg_applications + out.rr_applications;
        // The GPS embedding the device made, kept there for k-means when it is bit for bit
        // the host's `gps` of the vectors read back (what the pipeline computes from them).
        let host = super::gps_of(&out.values, &out.vectors, k);
        let (made, buffer) = out.gps;
        let kept = made == host;
        if kept {
            gpu.adopt_shared(bytemuck::cast_slice(&made).to_vec(), buffer);
        }
        let where_ = format!(
            "the whole iteration resident on the device in f64 (the GPS embedding {})",
            if kept {
                "kept there"
            } else {
                "recomputed on the host"
            }
        );
        (out.values, out.vectors, out.steps, where_)
    } else {
        let cols: Vec<Vec<f64>> = coarse.vectors.iter().map(|y| pr.apply(y)).collect();
        let start = Mat::from_fn(n, cols.len(), |i, j| cols[j][i]);
        let mut precond = |r: &Mat<f64>| -> Result<Mat<f64>> {
            let t = Instant::now();
            let nc = r.ncols();
            let rhs: Vec<f64> = (0..nc).flat_map(|j| r.col(j).iter().copied()).collect();
            let x0 = vec![0f64; rhs.len()];
            let (w, info) = system.solve(Some(gpu), &rhs, &x0)?;
            device_applications += info.iterations * nc;
            host_applications += 3 * nc; // LX, MX for the residual and the Rayleigh–Ritz of W
            device_s += t.elapsed().as_secs_f64();
            Ok(Mat::from_fn(n, nc, |i, j| w[j * n + i]))
        };
        let (values, vectors, steps) = lobpcg(l, mass, start, k, 1e-5, 200, &mut precond)?;
        let why = if !resident {
            "asked for"
        } else if gpu.f64 {
            "its blocks exceed the storage binding"
        } else {
            "no f64 shaders"
        };
        (
            values,
            vectors,
            steps,
            format!("Rayleigh–Ritz in f64 on the host ({why})"),
        )
    };
    let res = residuals(l, mass, &values, &vectors);
    let converged = res.iter().all(|&r| r <= 1e-5);
    let total_s = t0.elapsed().as_secs_f64();
    Ok(Eigenpairs {
        values,
        vectors,
        zero_modes: 1,
        symbolic: None,
        info: EigenInfo {
            method: format!(
                "gpu ({}): LOBPCG from {} prolongated coarse pairs ({} coarse unknowns, {start_s:.2} s), {steps} steps preconditioned by (L + σM)⁻¹ ≈ at most {PRECOND_ITERATIONS} multigrid-preconditioned PCG iterations on the device ({device_s:.2} s), {where_}",
                gpu.info.name,
                p_start,
                pr.nc,
            ),
            shift: sigma,
            factor_nnz: 0,
            residuals: res,
            lanczos: LanczosInfo {
                applications: device_applications + host_applications,
                passes: steps,
                block,
                converged,
                ..Default::default()
            },
            factor_s: start_s,
            refine_s: total_s - start_s - device_s,
            iterate_s: device_s,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::laplacian::laplacian_and_mass;

    /// LOBPCG with a Jacobi preconditioner recovers f64-accurate pairs from f32-rounded, noisy
    /// vectors on a mesh made ill-conditioned on purpose (a few vertices pushed next to a
    /// neighbour), where the noise sits on the tiny-mass vertices.
    #[test]
    fn lobpcg_reaches_f64_residuals_from_noisy_f32_vectors() {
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
        let n = l.n;
        let diag: Vec<f64> = (0..n).map(|i| l.get(i, i)).collect();
        let mut jacobi = |r: &Mat<f64>| -> Result<Mat<f64>> {
            Ok(Mat::from_fn(n, r.ncols(), |i, j| r[(i, j)] / diag[i]))
        };
        let start = Mat::from_fn(n, x.len(), |i, j| x[j][i]);
        let (got, v, steps) = lobpcg(&l, &mass, start, k, 1e-7, 200, &mut jacobi).unwrap();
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
            "lobpcg: residual {first:.1e} -> {worst:.1e} in {steps} steps, λmax/λ1 {ratio:.1e}"
        );
    }
}
