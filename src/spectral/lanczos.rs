//! Thick-restart Lanczos (Krylov–Schur for self-adjoint operators), written once over a small
//! backend trait so the same driver runs on the CPU reference and on other backends.
//!
//! The driver finds the `k` largest eigenvalues θ of an operator T that is self-adjoint in an
//! inner product ⟨·,·⟩ supplied by the backend (for the shift-invert eigenproblem,
//! T = (L + εM)⁻¹M with the M-inner product, so the largest θ are the smallest λ = 1/θ − ε).
//! Orthogonality is kept by full reorthogonalisation (classical Gram–Schmidt, twice where
//! needed), and its loss is measured and reported as max |VᵀMV − I|.

use faer::Mat;
use std::time::Instant;

/// The operations the driver needs; vectors stay wherever the backend keeps them.
pub trait KrylovBackend {
    /// A vector of the backend (host `Vec<f64>`, a device buffer, ...).
    type Vector;
    /// Dimension.
    fn n(&self) -> usize;
    /// A deterministic pseudo-random start vector (already deflated is not required).
    fn start(&mut self, seed: u64) -> Self::Vector;
    /// `T xᵢ` for each vector of the block (one pass over the operator for all of them).
    fn apply(&mut self, x: &[&Self::Vector]) -> Vec<Self::Vector>;
    /// Removes the known invariant subspace (e.g. the null space of L) from `x`, in place.
    fn deflate(&mut self, x: &mut Self::Vector);
    /// ⟨vᵢ, w⟩ for every basis vector (one pass over `w`).
    fn dots(&mut self, basis: &[Self::Vector], w: &Self::Vector) -> Vec<f64>;
    /// `w ← w − Σ cᵢ vᵢ`.
    fn subtract(&mut self, basis: &[Self::Vector], c: &[f64], w: &mut Self::Vector);
    /// `x ← a·x`.
    fn scale(&mut self, a: f64, x: &mut Self::Vector);
    /// The vectors `V·Y[:, j]` for each column j of `y` (`y` is #basis × p).
    fn combine(&mut self, basis: &[Self::Vector], y: &Mat<f64>) -> Vec<Self::Vector>;
    /// The Gram matrix ⟨vᵢ, vⱼ⟩ of a few vectors (to measure their loss of orthogonality).
    fn gram(&mut self, vs: &[Self::Vector]) -> Mat<f64> {
        let rows: Vec<Vec<f64>> = vs.iter().map(|w| self.dots(vs, w)).collect();
        Mat::from_fn(vs.len(), vs.len(), |i, j| rows[j][i])
    }
    /// Classical Gram–Schmidt twice: `w ← (I − VVᵀM)² w`; returns the summed coefficients of
    /// both passes and ‖w‖ afterwards. A backend may fuse the passes (the CPU one reads the basis
    /// three times instead of four, in cache-sized row blocks).
    fn reorthogonalize(&mut self, basis: &[Self::Vector], w: &mut Self::Vector) -> (Vec<f64>, f64) {
        let mut c = self.dots(basis, w);
        self.subtract(basis, &c, w);
        let c2 = self.dots(basis, w);
        self.subtract(basis, &c2, w);
        for (a, d) in c.iter_mut().zip(&c2) {
            *a += d;
        }
        let beta = self.dots(std::slice::from_ref(w), w)[0].max(0.0).sqrt();
        (c, beta)
    }
    /// Classical Gram–Schmidt twice for a whole block: `wᵢ ← (I − VVᵀM)² wᵢ` for every `wᵢ`
    /// (against `basis` only, not against each other); returns each `wᵢ`'s summed
    /// coefficients (of the passes it ran). A backend may read the basis once per pass for the
    /// whole block, and skip the second pass where it measures that the first left nothing that
    /// matters (the CPU one does both: two or three reads of the basis per block instead of three
    /// per vector; the second pass runs where a component above 1e-12 of a vector is left).
    fn orthogonalize_block(
        &mut self,
        basis: &[Self::Vector],
        ws: &mut [Self::Vector],
    ) -> Vec<Vec<f64>> {
        ws.iter_mut()
            .map(|w| {
                let mut c = self.dots(basis, w);
                self.subtract(basis, &c, w);
                let c2 = self.dots(basis, w);
                self.subtract(basis, &c2, w);
                for (a, d) in c.iter_mut().zip(&c2) {
                    *a += d;
                }
                c
            })
            .collect()
    }
}

/// Parameters of [`lanczos`].
#[derive(Clone, Debug)]
pub struct LanczosParams {
    /// Wanted eigenpairs (largest θ).
    pub k: usize,
    /// Krylov subspace size before a restart; 0 picks max(2k + 1, k + 20) rounded up to whole
    /// blocks.
    pub subspace: usize,
    /// Vectors the operator is applied to at once (block Lanczos); 1 is plain Lanczos. Larger
    /// blocks make fewer passes over the operator (for a Cholesky factor, fewer reads of it).
    pub block: usize,
    /// Converged when the residual estimate ‖C y‖ ≤ tol·|θ|.
    pub tol: f64,
    /// Give up after this many restarts.
    pub max_restarts: usize,
    /// Seed of the start vectors.
    pub seed: u64,
}

impl Default for LanczosParams {
    fn default() -> Self {
        LanczosParams {
            k: 20,
            subspace: 0,
            block: 1,
            tol: 1e-10,
            max_restarts: 200,
            seed: 0x5eed,
        }
    }
}

/// What [`lanczos`] did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LanczosInfo {
    /// Operator applications (vectors, not blocks).
    pub applications: usize,
    /// Block applications (passes over the operator).
    pub passes: usize,
    /// Block size.
    pub block: usize,
    /// Restarts.
    pub restarts: usize,
    /// Whether all k pairs met the tolerance.
    pub converged: bool,
    /// Largest |⟨vᵢ, vⱼ⟩ − δᵢⱼ| over the returned vectors (loss of orthogonality).
    pub orthogonality_loss: f64,
    /// Seconds applying the operator (for shift-invert: the Cholesky solves). A device backend
    /// only queues its work here; its time shows up where results are read back (the dots), so
    /// the split between these three is meaningful for the CPU backend only.
    pub apply_s: f64,
    /// Seconds in deflation and Gram–Schmidt.
    pub orthogonalize_s: f64,
    /// Seconds in restarts and in forming the returned vectors (`combine`, Rayleigh–Ritz).
    pub restart_s: f64,
}

/// The k largest eigenpairs of the backend's operator: θ descending, and their vectors.
///
/// Block Krylov–Schur: the basis grows one vector per operator application, `T vⱼ` orthogonalised
/// against every basis vector so far becomes `v_{j+b}`; the b applications of a block share one
/// pass. The projected matrix H = VᵀMTV is read off the Gram–Schmidt coefficients; rows past m
/// couple the basis to the b newest vectors and give each Ritz pair's residual.
pub fn lanczos<B: KrylovBackend>(
    b: &mut B,
    p: &LanczosParams,
) -> (Vec<f64>, Vec<B::Vector>, LanczosInfo) {
    let n = b.n();
    let bs = p.block.max(1);
    let k = p.k.min(n.saturating_sub(1)).max(1);
    let mut m = if p.subspace == 0 {
        (2 * k + 1).max(k + 20)
    } else {
        p.subspace
    }
    .max(k + bs + 1);
    m = m.div_ceil(bs) * bs;
    m = m.min(n.saturating_sub(bs)).max(k + 1);
    let mut info = LanczosInfo {
        block: bs,
        ..Default::default()
    };
    let mut basis: Vec<B::Vector> = Vec::with_capacity(m + bs);
    // H is (m + bs) × m: column j holds T vⱼ's coefficients.
    let mut h = Mat::<f64>::zeros(m + bs, m);
    for s in 0..bs {
        let mut v = b.start(p.seed.wrapping_add(s as u64));
        b.deflate(&mut v);
        orthonormalize(b, &basis, &mut v, p.seed.wrapping_add(1000 + s as u64));
        basis.push(v);
    }
    let mut kept = 0usize;
    loop {
        // Expand: columns j = kept.. m-1, a block at a time.
        let mut j = basis.len() - bs;
        while j < m {
            let hi = (j + bs).min(m);
            let t = Instant::now();
            let mut ws = {
                let refs: Vec<&B::Vector> = basis[j..hi].iter().collect();
                b.apply(&refs)
            };
            info.apply_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            info.applications += hi - j;
            info.passes += 1;
            for w in ws.iter_mut() {
                b.deflate(w);
            }
            // Against the basis so far, the whole block at once; then each vector against the
            // ones this block has added before it.
            let old = basis.len();
            let c_old = b.orthogonalize_block(&basis, &mut ws);
            for ((col, mut w), mut c) in (j..hi).zip(ws).zip(c_old) {
                let (c_new, beta) = b.reorthogonalize(&basis[old..], &mut w);
                c.extend(c_new);
                for (i, &ci) in c.iter().enumerate() {
                    // Columns of kept Ritz vectors are diagonal; their couplings to the vectors
                    // that follow them are read in the first block after a restart.
                    if i >= kept || col < kept + bs {
                        h[(i, col)] = ci;
                    }
                }
                let scale_ref = c[col].abs().max(1e-300);
                if beta <= 1e-13 * scale_ref {
                    // (Near-)invariant subspace: continue with a fresh random direction.
                    let mut r = b.start(p.seed.wrapping_add(7 + info.applications as u64));
                    b.deflate(&mut r);
                    orthonormalize(
                        b,
                        &basis,
                        &mut r,
                        p.seed.wrapping_add(info.applications as u64),
                    );
                    basis.push(r);
                } else {
                    h[(basis.len(), col)] = beta;
                    b.scale(1.0 / beta, &mut w);
                    basis.push(w);
                }
            }
            j = hi;
            info.orthogonalize_s += t.elapsed().as_secs_f64();
            // Converged before the basis is full (a good start vector, or an easy spectrum):
            // stop here rather than expanding to m and restarting.
            if j < m && j >= k + bs {
                let (theta, u, resid) = ritz(&h, j, bs);
                if (0..k).all(|i| resid[i] <= p.tol * theta[i].abs()) {
                    info.converged = true;
                    return finish(b, &basis[..j], &u, &theta, k, info);
                }
            }
        }
        let t = Instant::now();
        let (theta, u, resid) = ritz(&h, m, bs);
        let done = (0..k).all(|i| resid[i] <= p.tol * theta[i].abs());
        if done || info.restarts >= p.max_restarts {
            info.converged = done;
            return finish(b, &basis[..m], &u, &theta, k, info);
        }
        // Thick restart: keep the wanted Ritz vectors and a few more; the bs newest vectors
        // (the residual directions) continue the expansion.
        info.restarts += 1;
        let keep = (k + (m - k) / 2).min(m - bs);
        let y = Mat::from_fn(m, keep, |r, c| u[(r, c)]);
        let mut next = b.combine(&basis[..m], &y);
        next.extend(basis.drain(m..));
        basis = next;
        h = Mat::zeros(m + bs, m);
        for c in 0..keep {
            h[(c, c)] = theta[c];
        }
        kept = keep;
        info.restart_s += t.elapsed().as_secs_f64();
    }
}

/// Rayleigh–Ritz on the symmetrised leading j × j block of H: (θ descending, their vectors as
/// the columns of U in the same order, each pair's residual estimate ‖H[j..j+bs, ..j] y‖).
fn ritz(h: &Mat<f64>, j: usize, bs: usize) -> (Vec<f64>, Mat<f64>, Vec<f64>) {
    let hm = Mat::<f64>::from_fn(j, j, |r, c| if r <= c { h[(r, c)] } else { h[(c, r)] });
    let eig = hm
        .self_adjoint_eigen(faer::Side::Upper)
        .expect("small symmetric eigenproblem");
    let (s, u) = (eig.S().column_vector(), eig.U());
    let theta: Vec<f64> = (0..j).rev().map(|i| s[i]).collect();
    let u = Mat::from_fn(j, j, |r, c| u[(r, j - 1 - c)]);
    let resid: Vec<f64> = (0..j)
        .map(|i| {
            (j..j + bs)
                .map(|r| (0..j).map(|c| h[(r, c)] * u[(c, i)]).sum::<f64>().powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    (theta, u, resid)
}

/// The k wanted Ritz vectors V·U[:, ..k] and the loss of orthogonality among them.
fn finish<B: KrylovBackend>(
    b: &mut B,
    basis: &[B::Vector],
    u: &Mat<f64>,
    theta: &[f64],
    k: usize,
    mut info: LanczosInfo,
) -> (Vec<f64>, Vec<B::Vector>, LanczosInfo) {
    let t = Instant::now();
    let y = Mat::from_fn(basis.len(), k, |r, c| u[(r, c)]);
    let vecs = b.combine(basis, &y);
    let g = b.gram(&vecs);
    info.orthogonality_loss = (0..k)
        .flat_map(|i| (0..k).map(move |j| (i, j)))
        .map(|(i, j)| (g[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs())
        .fold(0.0, f64::max);
    info.restart_s += t.elapsed().as_secs_f64();
    (theta[..k].to_vec(), vecs, info)
}

/// Orthogonalises `v` against `basis` (twice) and normalises it; a vector that vanishes is
/// replaced by a fresh random one.
fn orthonormalize<B: KrylovBackend>(b: &mut B, basis: &[B::Vector], v: &mut B::Vector, seed: u64) {
    for attempt in 0..4u64 {
        for _ in 0..2 {
            if !basis.is_empty() {
                let c = b.dots(basis, v);
                b.subtract(basis, &c, v);
            }
        }
        let nrm = b.dots(std::slice::from_ref(v), v)[0].max(0.0).sqrt();
        if nrm > 1e-12 {
            b.scale(1.0 / nrm, v);
            return;
        }
        *v = b.start(seed.wrapping_add(31 * (attempt + 1)));
        b.deflate(v);
    }
}
