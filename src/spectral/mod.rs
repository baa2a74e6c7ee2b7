//! The spectral core: the smallest eigenpairs of L φ = λ M φ and the GPS embedding.
//!
//! - [`eigs`] (CPU reference): shift-invert thick-restart Lanczos on a sparse Cholesky factor of
//!   L + εM (faer), in the M-inner product, with the null space of L (one constant vector per
//!   connected component) deflated exactly. Eigenvectors come out M-orthonormal.
//! - [`dense_eigs`] (oracle for small meshes): the dense symmetric eigendecomposition of
//!   M^{-1/2} L M^{-1/2}.
//! - [`gps`]: GPSᵢ(p) = φᵢ(p)/√λᵢ over the first d non-zero eigenpairs.

pub mod block;
pub mod gpu;
pub mod lanczos;
pub mod resident;

use crate::error::{Error, Result};
use crate::linalg::cholesky::Cholesky;
use crate::linalg::Csr;
use faer::Mat;
use lanczos::{KrylovBackend, LanczosInfo, LanczosParams};
use rayon::prelude::*;
use std::time::Instant;

/// Parameters of [`eigs`].
#[derive(Clone, Debug)]
pub struct EigenParams {
    /// Number of non-zero eigenpairs wanted (the zero modes of L are deflated, not counted).
    pub k: usize,
    /// Lanczos tolerance on the shift-inverted operator's Ritz residuals.
    pub tol: f64,
    /// Krylov subspace size (0 = automatic).
    pub subspace: usize,
    /// Vectors solved together per pass over the Cholesky factor (block Lanczos); the columns
    /// of a pass are solved on separate threads. Measured on 2 cores at 1M vertices: k = 10,
    /// block 1 needs 40 passes (9.3 s of iterations), block 2 25 passes of 2 (7.4 s); k = 30,
    /// 93 passes (25.7 s) against 63 of 2 (24.2 s). At 100k, k = 10: 0.86 s against 0.67 s.
    pub block: usize,
}

impl Default for EigenParams {
    fn default() -> Self {
        EigenParams {
            k: 20,
            tol: 1e-10,
            subspace: 0,
            block: 2,
        }
    }
}

/// Eigenpairs of L φ = λ M φ.
#[derive(Clone, Debug)]
pub struct Eigenpairs {
    /// k non-zero eigenvalues, ascending.
    pub values: Vec<f64>,
    /// k eigenvectors, each #V long, M-orthonormal.
    pub vectors: Vec<Vec<f64>>,
    /// Number of zero eigenvalues (connected components), deflated exactly.
    pub zero_modes: usize,
    /// The CPU path's Cholesky ordering and symbolic analysis, for a later factorisation of
    /// the same pattern (the bone heat's L + MH).
    pub symbolic: Option<crate::linalg::cholesky::Symbolic>,
    /// What was done.
    pub info: EigenInfo,
}

/// Facts about an eigen-solve.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EigenInfo {
    /// `"cpu shift-invert Lanczos (faer Cholesky)"` or the like.
    pub method: String,
    /// The shift ε of L + εM.
    pub shift: f64,
    /// Stored entries of the Cholesky factor.
    pub factor_nnz: usize,
    /// Per pair: ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖).
    pub residuals: Vec<f64>,
    /// Lanczos counters.
    pub lanczos: LanczosInfo,
    /// Seconds: factorisation (CPU path).
    pub factor_s: f64,
    /// Seconds: host f64 refinement (GPU path).
    pub refine_s: f64,
    /// Seconds: Lanczos iterations.
    pub iterate_s: f64,
}

/// Per-vertex component ids → the M-weighted projector onto the complement of the
/// component-constant vectors (the null space of L).
struct NullSpace {
    component: Vec<u32>,
    count: usize,
}

impl NullSpace {
    fn from_pattern(l: &Csr) -> NullSpace {
        let n = l.n;
        let mut sets = crate::union_find::UnionFind::new(n);
        for i in 0..n {
            for &j in l.row(i).0 {
                sets.union(i as u32, j);
            }
        }
        let mut id = vec![u32::MAX; n];
        let mut count = 0u32;
        let mut component = vec![0u32; n];
        for (i, c) in component.iter_mut().enumerate() {
            let r = sets.find(i as u32) as usize;
            if id[r] == u32::MAX {
                id[r] = count;
                count += 1;
            }
            *c = id[r];
        }
        NullSpace {
            component,
            count: count as usize,
        }
    }

    /// x ← x − Σ_c (⟨1_c, x⟩_M / ⟨1_c, 1_c⟩_M) 1_c.
    fn project(&self, mass: &[f64], x: &mut [f64]) {
        if self.count == 1 {
            // One component (the usual body): two parallel passes.
            let (num, den) = x
                .par_chunks(ROWS)
                .zip(mass.par_chunks(ROWS))
                .map(|(xc, mc)| {
                    xc.iter()
                        .zip(mc)
                        .fold((0f64, 0f64), |(a, b), (&xi, &m)| (a + m * xi, b + m))
                })
                .collect::<Vec<_>>()
                .into_iter()
                .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
            let c = num / den;
            x.par_iter_mut().for_each(|xi| *xi -= c);
            return;
        }
        let mut num = vec![0f64; self.count];
        let mut den = vec![0f64; self.count];
        for ((&c, &m), &xi) in self.component.iter().zip(mass).zip(x.iter()) {
            num[c as usize] += m * xi;
            den[c as usize] += m;
        }
        for (xi, &c) in x.iter_mut().zip(&self.component) {
            *xi -= num[c as usize] / den[c as usize];
        }
    }
}

/// CPU backend: T = (L + εM)⁻¹ M, M-inner product, vectors on the host in f64 — all in the
/// Cholesky factor's order (masses and components permuted once, the eigenvectors permuted back
/// at the end), so the solves read and write their vectors sequentially.
struct ShiftInvertCpu<'a> {
    llt: Cholesky,
    mass: &'a [f64],
    null: NullSpace,
}

impl KrylovBackend for ShiftInvertCpu<'_> {
    type Vector = Vec<f64>;
    fn n(&self) -> usize {
        self.mass.len()
    }
    fn start(&mut self, seed: u64) -> Vec<f64> {
        let mut r = crate::rng::Rng(seed);
        (0..self.n()).map(|_| r.next_f32() as f64 - 0.5).collect()
    }
    fn apply(&mut self, x: &[&Vec<f64>]) -> Vec<Vec<f64>> {
        let xs: Vec<&[f64]> = x.iter().map(|v| v.as_slice()).collect();
        self.llt.solve_in_factor_order(&xs, self.mass)
    }
    fn deflate(&mut self, x: &mut Vec<f64>) {
        self.null.project(self.mass, x);
    }
    fn dots(&mut self, basis: &[Vec<f64>], w: &Vec<f64>) -> Vec<f64> {
        blocked_dots(basis, self.mass, w)
    }
    fn subtract(&mut self, basis: &[Vec<f64>], c: &[f64], w: &mut Vec<f64>) {
        w.par_chunks_mut(ROWS).enumerate().for_each(|(blk, ch)| {
            let (o, len) = (blk * ROWS, ch.len());
            for (v, &ci) in basis.iter().zip(c) {
                for (x, &vi) in ch.iter_mut().zip(&v[o..o + len]) {
                    *x -= ci * vi;
                }
            }
        });
    }
    fn scale(&mut self, a: f64, x: &mut Vec<f64>) {
        x.par_iter_mut().for_each(|v| *v *= a);
    }
    fn combine(&mut self, basis: &[Vec<f64>], y: &Mat<f64>) -> Vec<Vec<f64>> {
        // Row blocks outermost, so each basis vector is read from memory once for all outputs;
        // each block is a small dense product (ROWS × #basis)·Y done by faer's matmul (a restart
        // at k = 30 is 61 × 45 columns: an axpy per pair was compute-bound, 0.9 s at 1M).
        let n = self.n();
        let (m, p) = (y.nrows(), y.ncols());
        let mut out: Vec<Vec<f64>> = (0..p).map(|_| vec![0f64; n]).collect();
        crate::linalg::row_blocks_mut(&mut out, ROWS)
            .into_par_iter()
            .enumerate()
            .for_each(|(blk, mut chs)| {
                let (o, len) = (blk * ROWS, chs[0].len());
                let a = Mat::<f64>::from_fn(len, m, |r, i| basis[i][o + r]);
                let mut c = Mat::<f64>::zeros(len, p);
                faer::linalg::matmul::matmul(
                    c.as_mut(),
                    faer::Accum::Replace,
                    a.as_ref(),
                    y.as_ref(),
                    1.0,
                    faer::Par::Seq,
                );
                for (j, ch) in chs.iter_mut().enumerate() {
                    ch.copy_from_slice(c.col(j).try_as_col_major().expect("contiguous").as_slice());
                }
            });
        out
    }
    fn gram(&mut self, vs: &[Vec<f64>]) -> Mat<f64> {
        // VᵀMV in one pass over the vectors, a dense product per row block.
        let n = self.n();
        let k = vs.len();
        let mass = self.mass;
        (0..n.div_ceil(ROWS))
            .into_par_iter()
            .map(|blk| {
                let o = blk * ROWS;
                let len = ROWS.min(n - o);
                let a = Mat::<f64>::from_fn(len, k, |r, i| vs[i][o + r]);
                let ma = Mat::<f64>::from_fn(len, k, |r, i| mass[o + r] * vs[i][o + r]);
                let mut g = Mat::<f64>::zeros(k, k);
                faer::linalg::matmul::matmul(
                    g.as_mut(),
                    faer::Accum::Replace,
                    a.transpose(),
                    ma.as_ref(),
                    1.0,
                    faer::Par::Seq,
                );
                g
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold(Mat::<f64>::zeros(k, k), |a, b| a + b)
    }
    fn orthogonalize_block(&mut self, basis: &[Vec<f64>], ws: &mut [Vec<f64>]) -> Vec<Vec<f64>> {
        // The same three passes as `reorthogonalize`, each reading the basis once for the whole
        // block; the norms come after the driver's within-block step.
        if basis.is_empty() {
            return vec![Vec::new(); ws.len()];
        }
        let mass = self.mass;
        let nb = basis.len();
        let mut c = multi_pass(basis, mass, ws, None, true);
        for ci in c.iter_mut() {
            ci.truncate(nb);
        }
        let mut c2 = multi_pass(basis, mass, ws, Some(&c), true);
        // What the first pass left, relative to each vector's norm after it: the second pass
        // only runs where that is above SECOND_PASS_LEVEL.
        let level = c2
            .iter()
            .map(|d| {
                let nrm = d[nb].max(0.0).sqrt().max(1e-300);
                d[..nb].iter().fold(0f64, |a, x| a.max(x.abs())) / nrm
            })
            .fold(0f64, f64::max);
        if level > SECOND_PASS_LEVEL {
            for d in c2.iter_mut() {
                d.truncate(nb);
            }
            multi_pass(basis, mass, ws, Some(&c2), false);
            for (a, d) in c.iter_mut().zip(&c2) {
                for (x, y) in a.iter_mut().zip(d) {
                    *x += y;
                }
            }
        }
        c
    }
    fn reorthogonalize(&mut self, basis: &[Vec<f64>], w: &mut Vec<f64>) -> (Vec<f64>, f64) {
        // Three passes over the basis instead of four: dots; subtract fused with the second
        // pass's dots (a row block of w is updated, then dotted while it is in cache); subtract
        // fused with the norm.
        let mass = self.mass;
        let mut c = blocked_dots(basis, mass, w);
        let c2 = subtract_then_dots(basis, mass, &c, w, false);
        let nrm2 = subtract_then_dots(basis, mass, &c2[..basis.len()], w, true);
        for (a, d) in c.iter_mut().zip(&c2) {
            *a += d;
        }
        (c, nrm2[0].max(0.0).sqrt())
    }
}

/// Rows per block of the CPU backend's vector kernels (a block of ~30 basis vectors stays in
/// L2 cache). Reductions collect the blocks' partial sums in block order and add them up
/// sequentially, so a result does not depend on how rayon split the work: two runs give the
/// same bits (rayon's `reduce` combines in an order that depends on work stealing).
const ROWS: usize = 4096;

/// Classical Gram–Schmidt's second pass runs only when the first left a component above this
/// fraction of the vector's norm along some basis vector (measured, in the pass that subtracts
/// the first pass's coefficients, so skipping costs nothing).
const SECOND_PASS_LEVEL: f64 = 1e-12;

/// ⟨vᵢ, w⟩_M for every basis vector, one pass over the basis in row blocks.
fn blocked_dots(basis: &[Vec<f64>], mass: &[f64], w: &[f64]) -> Vec<f64> {
    let nb = basis.len();
    w.par_chunks(ROWS)
        .enumerate()
        .map(|(blk, ch)| {
            let o = blk * ROWS;
            let mw: Vec<f64> = ch.iter().zip(&mass[o..]).map(|(a, m)| a * m).collect();
            basis
                .iter()
                .map(|v| dot(&v[o..o + ch.len()], &mw))
                .collect::<Vec<f64>>()
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(vec![0f64; nb], |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
            a
        })
}

/// One pass over the basis in row blocks for a block of vectors `ws`: first (with `c`)
/// `w ← w − Σᵢ c[w]ᵢ vᵢ` for each w, then (with `dots`) ⟨vᵢ, w⟩_M for every i and w, returned
/// per w (empty without `dots`).
fn multi_pass(
    basis: &[Vec<f64>],
    mass: &[f64],
    ws: &mut [Vec<f64>],
    c: Option<&[Vec<f64>]>,
    dots: bool,
) -> Vec<Vec<f64>> {
    let (nb, nw) = (basis.len(), ws.len());
    let blocks = crate::linalg::row_blocks_mut(ws, ROWS);
    // Per w: its nb dots with the basis, then ⟨w, w⟩_M.
    let stride = nb + 1;
    let nout = if dots { nw * stride } else { 0 };
    let flat = blocks
        .into_par_iter()
        .enumerate()
        .map(|(blk, mut chs)| {
            let (o, len) = (blk * ROWS, chs[0].len());
            if let Some(c) = c {
                for (i, v) in basis.iter().enumerate() {
                    let vb = &v[o..o + len];
                    for (cw, ch) in c.iter().zip(chs.iter_mut()) {
                        let ci = cw[i];
                        for (x, &vi) in ch.iter_mut().zip(vb) {
                            *x -= ci * vi;
                        }
                    }
                }
            }
            let mut out = vec![0f64; nout];
            if dots {
                let mws: Vec<Vec<f64>> = chs
                    .iter()
                    .map(|ch| ch.iter().zip(&mass[o..]).map(|(a, m)| a * m).collect())
                    .collect();
                for (i, v) in basis.iter().enumerate() {
                    let vb = &v[o..o + len];
                    for (wi, mw) in mws.iter().enumerate() {
                        out[wi * stride + i] = dot(vb, mw);
                    }
                }
                for (wi, (mw, ch)) in mws.iter().zip(&chs).enumerate() {
                    out[wi * stride + nb] = dot(ch, mw);
                }
            }
            out
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(vec![0f64; nout], |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
            a
        });
    if dots {
        flat.chunks(stride).map(<[f64]>::to_vec).collect()
    } else {
        vec![Vec::new(); nw]
    }
}

/// `w ← w − Σ cᵢ vᵢ`, then either ⟨vᵢ, w⟩_M for every i or (`norm_only`) just ⟨w, w⟩_M,
/// in one pass over the basis.
fn subtract_then_dots(
    basis: &[Vec<f64>],
    mass: &[f64],
    c: &[f64],
    w: &mut [f64],
    norm_only: bool,
) -> Vec<f64> {
    let nout = if norm_only { 1 } else { basis.len() };
    w.par_chunks_mut(ROWS)
        .enumerate()
        .map(|(blk, ch)| {
            let (o, len) = (blk * ROWS, ch.len());
            for (v, &ci) in basis.iter().zip(c) {
                for (x, &vi) in ch.iter_mut().zip(&v[o..o + len]) {
                    *x -= ci * vi;
                }
            }
            let mw: Vec<f64> = ch.iter().zip(&mass[o..]).map(|(a, m)| a * m).collect();
            if norm_only {
                vec![dot(ch, &mw)]
            } else {
                basis
                    .iter()
                    .map(|v| dot(&v[o..o + ch.len()], &mw))
                    .collect()
            }
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(vec![0f64; nout], |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
            a
        })
}

/// Dot product in 8 independent lanes, so the compiler can vectorise it.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Relative residual ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖) of each pair.
pub fn residuals(l: &Csr, mass: &[f64], values: &[f64], vectors: &[Vec<f64>]) -> Vec<f64> {
    values
        .iter()
        .zip(vectors)
        .map(|(&lam, phi)| {
            let mut lp = vec![0f64; l.n];
            l.mul_vec(phi, &mut lp);
            let (mut r2, mut m2) = (0f64, 0f64);
            for i in 0..l.n {
                let mp = mass[i] * phi[i];
                r2 += (lp[i] - lam * mp).powi(2);
                m2 += mp * mp;
            }
            r2.sqrt() / (lam.abs() * m2.sqrt()).max(1e-300)
        })
        .collect()
}

/// The k smallest non-zero eigenpairs of L φ = λ M φ on the CPU (see the module docs).
/// `l`: #V × #V cotangent Laplacian; `mass`: #V lumped masses.
pub fn eigs(l: &Csr, mass: &[f64], p: &EigenParams) -> Result<Eigenpairs> {
    let n = l.n;
    assert_eq!(mass.len(), n, "one mass per vertex");
    let null = NullSpace::from_pattern(l);
    if n <= null.count + p.k {
        return Err(Error::numerical(format!(
            "cannot compute {} eigenpairs of a mesh with {n} vertices and {} components",
            p.k, null.count
        )));
    }
    // ε: small against the low spectrum (λ₁ ~ 1/area), so the wanted λ map to well-separated
    // large θ = 1/(λ + ε), yet L + εM is safely positive definite.
    let area: f64 = mass.iter().sum();
    let shift = 1e-6 / area.max(1e-300);
    let t = Instant::now();
    let diag: Vec<f64> = mass.iter().map(|&m| shift * m).collect();
    let llt = Cholesky::with_diagonal(l, &diag, "L + εM")?;
    let factor_nnz = llt.nnz();
    let factor_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    // The solver works in the factor's order.
    let (fwd, inv): (Option<Vec<u32>>, Option<Vec<u32>>) = match llt.permutation() {
        Some((f, i)) => (Some(f.to_vec()), Some(i.to_vec())),
        None => (None, None),
    };
    let mass_p: Vec<f64> = match &fwd {
        Some(f) => f.iter().map(|&j| mass[j as usize]).collect(),
        None => mass.to_vec(),
    };
    let null = NullSpace {
        component: match &fwd {
            Some(f) => f.iter().map(|&j| null.component[j as usize]).collect(),
            None => null.component,
        },
        count: null.count,
    };
    let mut backend = ShiftInvertCpu {
        llt,
        mass: &mass_p,
        null,
    };
    let (theta, vectors, linfo) = lanczos::lanczos(
        &mut backend,
        &LanczosParams {
            k: p.k,
            subspace: p.subspace,
            block: p.block,
            tol: p.tol,
            ..Default::default()
        },
    );
    let vectors: Vec<Vec<f64>> = match &inv {
        Some(inv) => vectors
            .into_par_iter()
            .map(|v| inv.iter().map(|&i| v[i as usize]).collect())
            .collect(),
        None => vectors,
    };
    let iterate_s = t.elapsed().as_secs_f64();
    // θ descending ⇒ λ ascending.
    let values: Vec<f64> = theta.iter().map(|&t| 1.0 / t - shift).collect();
    let res = residuals(l, mass, &values, &vectors);
    Ok(Eigenpairs {
        zero_modes: backend.null.count,
        symbolic: Some(backend.llt.symbolic()),
        info: EigenInfo {
            method: "cpu: shift-invert thick-restart Lanczos on a faer sparse Cholesky factor, threaded supernodal solves"
                .into(),
            shift,
            factor_nnz,
            residuals: res,
            lanczos: linfo,
            factor_s,
            refine_s: 0.0,
            iterate_s,
        },
        values,
        vectors,
    })
}

/// Oracle for small meshes: all eigenpairs of M^{-1/2} L M^{-1/2} (dense, f64), mapped back to
/// φ = M^{-1/2} ψ. Returns (λ ascending, φ columns); zero modes included.
pub fn dense_eigs(l: &Csr, mass: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = l.n;
    let s: Vec<f64> = mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let a = Mat::<f64>::from_fn(n, n, |i, j| l.get(i, j) * s[i] * s[j]);
    let e = a
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("dense symmetric eigendecomposition");
    let vals: Vec<f64> = (0..n).map(|i| e.S().column_vector()[i]).collect();
    let vecs = (0..n)
        .map(|j| (0..n).map(|i| e.U()[(i, j)] * s[i]).collect())
        .collect();
    (vals, vecs)
}

/// GPS embedding (Rustamov 2007): #V × d, row-major, GPSᵢ(p) = φᵢ(p)/√λᵢ for the first d
/// non-zero eigenpairs.
pub fn gps(e: &Eigenpairs, d: usize) -> Vec<f32> {
    gps_of(&e.values, &e.vectors, d)
}

/// [`gps`] of eigenvalues and their vectors not (yet) in an [`Eigenpairs`].
pub fn gps_of(values: &[f64], vectors: &[Vec<f64>], d: usize) -> Vec<f32> {
    let d = d.min(values.len());
    let n = vectors.first().map_or(0, Vec::len);
    let mut out = vec![0f32; n * d];
    for (i, (lam, phi)) in values.iter().zip(vectors).take(d).enumerate() {
        let s = 1.0 / lam.sqrt();
        for (p, &x) in phi.iter().enumerate() {
            out[p * d + i] = (x * s) as f32;
        }
    }
    out
}

/// Groups of consecutive eigenvalues closer than `gap` relative to each other
/// (`λᵢ₊₁ − λᵢ ≤ gap·λᵢ₊₁`): within such a group the eigenvectors are only defined up to a
/// rotation, so solvers are compared on the spans of groups, not on single vectors.
pub fn clusters(values: &[f64], gap: f64) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=values.len() {
        if i == values.len() || values[i] - values[i - 1] > gap * values[i].abs() {
            out.push(start..i);
            start = i;
        }
    }
    out
}

/// For each group, the largest principal angle (radians) between span{aᵢ} and span{bᵢ} in the
/// M-inner product. Both sets must be M-orthonormal (#V each). Computed from the sine side,
/// sin θ_max = ‖(I − B BᵀM) A‖_M, which stays accurate for tiny angles.
pub fn principal_angles(
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    mass: &[f64],
    groups: &[std::ops::Range<usize>],
) -> Vec<f64> {
    let mdot = |x: &[f64], y: &[f64]| -> f64 {
        x.iter().zip(y).zip(mass).map(|((p, q), m)| p * q * m).sum()
    };
    groups
        .iter()
        .map(|g| {
            let residual: Vec<Vec<f64>> = g
                .clone()
                .map(|i| {
                    let mut r = a[i].clone();
                    for j in g.clone() {
                        let c = mdot(&b[j], &a[i]);
                        for (rv, bv) in r.iter_mut().zip(&b[j]) {
                            *rv -= c * bv;
                        }
                    }
                    r
                })
                .collect();
            let c = residual.len();
            let gram = Mat::<f64>::from_fn(c, c, |p, q| mdot(&residual[p], &residual[q]));
            let top = gram
                .self_adjoint_eigenvalues(faer::Side::Lower)
                .map(|v| v.last().copied().unwrap_or(0.0))
                .unwrap_or(f64::NAN);
            top.max(0.0).sqrt().min(1.0).asin()
        })
        .collect()
}
