//! Thick-restart Lanczos (Krylov–Schur for self-adjoint operators), written once over a small
//! backend trait so the same driver runs on the CPU reference and on other backends.
//!
//! The driver finds the `k` largest eigenvalues θ of an operator T that is self-adjoint in an
//! inner product ⟨·,·⟩ supplied by the backend (for the shift-invert eigenproblem,
//! T = (L + εM)⁻¹M with the M-inner product, so the largest θ are the smallest λ = 1/θ − ε).
//! Orthogonality is kept by full reorthogonalisation (classical Gram–Schmidt, twice), and its loss
//! is measured and reported as max |VᵀMV − I|.

use faer::Mat;

/// The operations the driver needs; vectors stay wherever the backend keeps them.
pub trait KrylovBackend {
    /// A vector of the backend (host `Vec<f64>`, a device buffer, ...).
    type Vector;
    /// Dimension.
    fn n(&self) -> usize;
    /// A deterministic pseudo-random start vector (already deflated is not required).
    fn start(&mut self, seed: u64) -> Self::Vector;
    /// `y = T x`.
    fn apply(&mut self, x: &Self::Vector) -> Self::Vector;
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
}

/// Parameters of [`lanczos`].
#[derive(Clone, Debug)]
pub struct LanczosParams {
    /// Wanted eigenpairs (largest θ).
    pub k: usize,
    /// Krylov subspace size before a restart (≥ k + 2); 0 picks max(2k + 1, k + 20).
    pub ncv: usize,
    /// Converged when the residual estimate |β·yₘ| ≤ tol·|θ|.
    pub tol: f64,
    /// Give up after this many restarts.
    pub max_restarts: usize,
    /// Seed of the start vector.
    pub seed: u64,
}

impl Default for LanczosParams {
    fn default() -> Self {
        LanczosParams {
            k: 20,
            ncv: 0,
            tol: 1e-10,
            max_restarts: 200,
            seed: 0x5eed,
        }
    }
}

/// What [`lanczos`] did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LanczosInfo {
    /// Operator applications.
    pub applications: usize,
    /// Restarts.
    pub restarts: usize,
    /// Whether all k pairs met the tolerance.
    pub converged: bool,
    /// Largest |⟨vᵢ, vⱼ⟩ − δᵢⱼ| over the final basis (loss of orthogonality).
    pub orthogonality_loss: f64,
}

/// The k largest eigenpairs of the backend's operator: θ descending, and their vectors.
pub fn lanczos<B: KrylovBackend>(
    b: &mut B,
    p: &LanczosParams,
) -> (Vec<f64>, Vec<B::Vector>, LanczosInfo) {
    let n = b.n();
    let k = p.k.min(n.saturating_sub(1)).max(1);
    let m = if p.ncv == 0 {
        (2 * k + 1).max(k + 20)
    } else {
        p.ncv
    }
    .max(k + 2)
    .min(n);
    let mut info = LanczosInfo::default();
    let mut basis: Vec<B::Vector> = Vec::with_capacity(m + 1);
    let mut h = Mat::<f64>::zeros(m, m);
    let mut v = b.start(p.seed);
    b.deflate(&mut v);
    normalize(b, &mut v, &[]);
    basis.push(v);
    let mut kept = 0usize; // basis vectors carried over from the last restart
    let mut beta_last = 0.0;
    loop {
        // Expand from `kept` (or 0) to m.
        for j in basis.len() - 1..m {
            let mut w = b.apply(&basis[j]);
            info.applications += 1;
            b.deflate(&mut w);
            let mut c = b.dots(&basis, &w);
            b.subtract(&basis, &c, &mut w);
            let c2 = b.dots(&basis, &w);
            b.subtract(&basis, &c2, &mut w);
            for (a, d) in c.iter_mut().zip(&c2) {
                *a += d;
            }
            for (i, &ci) in c.iter().enumerate() {
                if i >= kept || i == j {
                    h[(i, j)] = ci;
                    h[(j, i)] = ci;
                } else if j == kept {
                    // The arrow row of a thick restart: couplings to the kept Ritz vectors.
                    h[(i, j)] = ci;
                    h[(j, i)] = ci;
                }
            }
            let beta = b.dots(std::slice::from_ref(&w), &w)[0].max(0.0).sqrt();
            if j + 1 < m {
                h[(j + 1, j)] = beta;
                h[(j, j + 1)] = beta;
            }
            beta_last = beta;
            if beta <= 1e-14 * c[j].abs().max(1e-300) {
                // Invariant subspace found: restart the direction randomly.
                let mut r = b.start(p.seed.wrapping_add(info.applications as u64));
                b.deflate(&mut r);
                let cr = b.dots(&basis, &r);
                b.subtract(&basis, &cr, &mut r);
                normalize(b, &mut r, &[]);
                if j + 1 < m {
                    h[(j + 1, j)] = 0.0;
                    h[(j, j + 1)] = 0.0;
                }
                beta_last = 0.0;
                basis.push(r);
            } else {
                b.scale(1.0 / beta, &mut w);
                basis.push(w);
            }
        }
        // Rayleigh–Ritz on the m × m projection.
        let eig = h
            .self_adjoint_eigen(faer::Side::Lower)
            .expect("small symmetric eigenproblem");
        let (s, u) = (eig.S().column_vector(), eig.U());
        // Descending θ.
        let order: Vec<usize> = (0..m).rev().collect();
        let theta: Vec<f64> = order.iter().map(|&i| s[i]).collect();
        let resid: Vec<f64> = order
            .iter()
            .map(|&i| (beta_last * u[(m - 1, i)]).abs())
            .collect();
        let done = (0..k).all(|i| resid[i] <= p.tol * theta[i].abs());
        if done || info.restarts >= p.max_restarts {
            info.converged = done;
            let mut y = Mat::<f64>::zeros(m, k);
            for (c, &i) in order.iter().take(k).enumerate() {
                for r in 0..m {
                    y[(r, c)] = u[(r, i)];
                }
            }
            let vecs = b.combine(&basis[..m], &y);
            let g: Vec<Vec<f64>> = vecs.iter().map(|w| b.dots(&vecs, w)).collect();
            info.orthogonality_loss = g
                .iter()
                .enumerate()
                .flat_map(|(i, row)| {
                    row.iter()
                        .enumerate()
                        .map(move |(j, &x)| (x - if i == j { 1.0 } else { 0.0 }).abs())
                })
                .fold(0.0, f64::max);
            return (theta[..k].to_vec(), vecs, info);
        }
        // Thick restart: keep the wanted Ritz vectors plus a few more, then the residual
        // direction (the last basis vector) continues the expansion.
        info.restarts += 1;
        let keep = (k + (m - k) / 2).min(m - 1);
        let mut y = Mat::<f64>::zeros(m, keep);
        for (c, &i) in order.iter().take(keep).enumerate() {
            for r in 0..m {
                y[(r, c)] = u[(r, i)];
            }
        }
        let mut next = b.combine(&basis[..m], &y);
        let residual_dir = basis.pop().expect("basis has m + 1 vectors");
        next.push(residual_dir);
        basis = next;
        h = Mat::zeros(m, m);
        for c in 0..keep {
            h[(c, c)] = theta[c];
        }
        kept = keep;
    }
}

fn normalize<B: KrylovBackend>(b: &mut B, v: &mut B::Vector, _basis: &[B::Vector]) {
    let nrm = b.dots(std::slice::from_ref(v), v)[0].max(1e-300).sqrt();
    b.scale(1.0 / nrm, v);
}
