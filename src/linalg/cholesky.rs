//! Sparse Cholesky factorisation shared by the eigensolver (L + εM) and the bone-heat solve
//! (L + MH).

use super::Csr;
use crate::error::{Error, Result};
use std::sync::Arc;

/// Rows per parallel block of the copies into and out of the planned solve.
const ROWS: usize = 4096;

/// A sparse Cholesky factor (faer, AMD ordering) of a symmetric positive definite matrix.
///
/// AMD was measured against a geometric nested dissection (median-plane separators from the
/// vertex positions) on the Armadillo refined to 100k vertices: the dissection's factor had
/// 3.3× the fill (12.4M against 3.8M entries) and made the solve 1.7× slower, so it was dropped.
pub struct Cholesky {
    symbolic: Symbolic,
    values: Vec<f64>,
}

/// The fill-reducing ordering and symbolic analysis of one sparsity pattern (AMD, elimination
/// tree, supernodes), shareable between factorisations of matrices with that pattern: the
/// eigensolver's L + εM and the bone heat's L + MH on the same mesh. At 1M vertices this part is
/// 2.7–2.9 s of a 5.3 s factorisation.
#[derive(Clone)]
pub struct Symbolic {
    inner: Arc<faer::sparse::linalg::cholesky::SymbolicCholesky<u32>>,
    /// The threaded supernodal solve's plan (`None` for a simplicial factor).
    plan: Option<Arc<super::supernodal::Plan>>,
    /// The pattern it was computed for (row offsets, columns), to refuse another.
    pattern: Arc<(Vec<u32>, Vec<u32>)>,
}

impl std::fmt::Debug for Symbolic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Symbolic {{ n: {}, nnz(A): {}, nnz(L): {} }}",
            self.pattern.0.len().saturating_sub(1),
            self.pattern.1.len(),
            self.inner.len_val()
        )
    }
}

impl Cholesky {
    /// Factorises `a` (full symmetric pattern, CSC = CSR, the pattern also given as `pattern`
    /// = (row offsets, columns)), reusing `prior`'s analysis when it was made for this pattern;
    /// `what` names the matrix in errors.
    fn new(
        a: faer::sparse::SparseColMatRef<'_, u32, f64>,
        pattern: (&[u32], &[u32]),
        prior: Option<&Symbolic>,
        what: &str,
    ) -> Result<Cholesky> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
        let fail = |step: &str, e: &dyn std::fmt::Debug| {
            Error::numerical(format!(
                "Cholesky factorisation of {what} failed ({step}): {e:?}"
            ))
        };
        let symbolic = match prior {
            Some(s) if s.pattern.0 == pattern.0 && s.pattern.1 == pattern.1 => s.clone(),
            _ => {
                let inner = factorize_symbolic_cholesky(
                    a.symbolic(),
                    faer::Side::Lower,
                    SymmetricOrdering::Amd,
                    Default::default(),
                )
                .map_err(|e| fail("symbolic", &e))?;
                let inner = Arc::new(inner);
                let plan =
                    super::supernodal::Plan::new(inner.clone(), rayon::current_num_threads())
                        .map(Arc::new);
                Symbolic {
                    inner,
                    plan,
                    pattern: Arc::new((pattern.0.to_vec(), pattern.1.to_vec())),
                }
            }
        };
        let mut values = Vec::new();
        let sym = &*symbolic.inner;
        values
            .try_reserve_exact(sym.len_val())
            .map_err(|_| Error::numerical("not enough memory for the Cholesky factor"))?;
        values.resize(sym.len_val(), 0.0);
        let par = faer::get_global_parallelism();
        let mut mem = MemBuffer::try_new(
            sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| Error::numerical("not enough memory for the factorisation workspace"))?;
        sym.factorize_numeric_llt(
            &mut values,
            a,
            faer::Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| fail("numeric", &e))?;
        Ok(Cholesky { symbolic, values })
    }

    /// Solves in place for every column of `rhs`: up to 4 columns through the threaded
    /// supernodal solve ([`super::supernodal`]); more split across the rayon threads, each
    /// running faer's sequential solve on its columns. Measured on 2 cores at 1M vertices
    /// (52.6M-entry factor): faer, one column 0.185 s, two threads with one column each
    /// 0.212 s, 2 and 4 columns in one sequential solve 0.29 s and 0.38 s (its own parallel
    /// solve: 3.6 s for 2); the planned solve, 1, 2 and 4 columns 0.078, 0.096 and 0.14 s.
    pub fn solve(&self, rhs: faer::MatMut<'_, f64>) {
        // Up to 4 columns: the planned solve. More (the bone heat's one per joint): faer's
        // multi-column solve, the columns split between threads, was faster at 1M vertices
        // for 21 columns (1.20–1.26 s against 1.38–1.49 s for groups of 4 through the plan).
        if let Some(plan) = self.symbolic.plan.as_ref().filter(|_| rhs.ncols() <= 4) {
            self.solve_planned(plan, rhs);
            return;
        }
        let threads = rayon::current_num_threads().max(1);
        self.solve_split(rhs, threads);
    }

    /// The factor's fill-reducing ordering as (forward, inverse): row i of the factor is row
    /// `forward[i]` of the matrix, and `inverse[forward[i]] = i`. `None`: the identity.
    pub fn permutation(&self) -> Option<(&[u32], &[u32])> {
        self.symbolic.inner.perm().map(|p| p.arrays())
    }

    /// `A⁻¹ diag(scale) xⱼ` for each vector, with the vectors, `scale` and the results all in the
    /// factor's order ([`Cholesky::permutation`]): the shift-invert operator of a solver that
    /// keeps its vectors in that order, so no pass gathers through the permutation. The vectors
    /// are scaled into the planned solve's interleaved buffer and copied back out, in parallel.
    pub fn solve_in_factor_order(&self, xs: &[&[f64]], scale: &[f64]) -> Vec<Vec<f64>> {
        use rayon::prelude::*;
        let n = scale.len();
        let Some(plan) = &self.symbolic.plan else {
            // faer's solve, in the matrix's order.
            let fwd = self.permutation().map(|p| p.0);
            let at = |i: usize| fwd.map_or(i, |f| f[i] as usize);
            let mut rhs = faer::Mat::<f64>::zeros(n, xs.len());
            for (j, x) in xs.iter().enumerate() {
                for i in 0..n {
                    rhs[(at(i), j)] = scale[i] * x[i];
                }
            }
            self.solve(rhs.as_mut());
            return (0..xs.len())
                .map(|j| (0..n).map(|i| rhs[(at(i), j)]).collect())
                .collect();
        };
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(xs.len());
        let mut x = Vec::new();
        for group in xs.chunks(4) {
            let r = group.len();
            x.clear();
            x.resize(n * r, 0.0);
            x.par_chunks_mut(r * ROWS)
                .enumerate()
                .for_each(|(blk, ch)| {
                    let o = blk * ROWS;
                    for (q, row) in ch.chunks_exact_mut(r).enumerate() {
                        for (v, src) in row.iter_mut().zip(group) {
                            *v = scale[o + q] * src[o + q];
                        }
                    }
                });
            plan.solve_columns(r, &self.values, &mut x);
            let mut cols: Vec<Vec<f64>> = (0..r).map(|_| vec![0f64; n]).collect();
            super::row_blocks_mut(&mut cols, ROWS)
                .into_par_iter()
                .enumerate()
                .for_each(|(blk, mut chs)| {
                    let o = blk * ROWS;
                    for (j, ch) in chs.iter_mut().enumerate() {
                        for (q, v) in ch.iter_mut().enumerate() {
                            *v = x[(o + q) * r + j];
                        }
                    }
                });
            out.extend(cols);
        }
        out
    }

    /// faer's solve (columns split across threads), for tests against [`Cholesky::solve`].
    pub fn solve_faer(&self, rhs: faer::MatMut<'_, f64>) {
        let threads = rayon::current_num_threads().max(1);
        self.solve_split(rhs, threads);
    }

    /// [`Cholesky::solve`] with the supernodes split for `threads` threads (however many rayon
    /// has), for tests of the split; `false` for a simplicial factor (nothing solved).
    pub fn solve_split_for(&self, threads: usize, rhs: faer::MatMut<'_, f64>) -> bool {
        match super::supernodal::Plan::new(self.symbolic.inner.clone(), threads) {
            Some(plan) => {
                self.solve_planned(&plan, rhs);
                true
            }
            None => false,
        }
    }

    /// The supernodal solve of [`super::supernodal`], up to 4 columns at a time.
    fn solve_planned(&self, plan: &super::supernodal::Plan, mut rhs: faer::MatMut<'_, f64>) {
        use faer::reborrow::{Reborrow, ReborrowMut};
        use rayon::prelude::*;
        let n = rhs.nrows();
        let (fwd, inv) = match self.permutation() {
            Some((f, i)) => (Some(f), Some(i)),
            None => (None, None),
        };
        let mut col = 0;
        let mut x = Vec::new();
        while col < rhs.ncols() {
            let r = (rhs.ncols() - col).min(4);
            x.clear();
            x.resize(n * r, 0.0);
            {
                let src = rhs.rb();
                x.par_chunks_mut(r * ROWS)
                    .enumerate()
                    .for_each(|(blk, ch)| {
                        for (q, row) in ch.chunks_exact_mut(r).enumerate() {
                            let i = blk * ROWS + q;
                            let from = fwd.map_or(i, |f| f[i] as usize);
                            for (j, v) in row.iter_mut().enumerate() {
                                *v = src[(from, col + j)];
                            }
                        }
                    });
            }
            plan.solve_columns(r, &self.values, &mut x);

            for j in 0..r {
                let mut dst = rhs.rb_mut().col_mut(col + j);
                match dst.rb_mut().try_as_col_major_mut() {
                    Some(d) => {
                        d.as_slice_mut()
                            .par_chunks_mut(ROWS)
                            .enumerate()
                            .for_each(|(blk, ch)| {
                                for (q, v) in ch.iter_mut().enumerate() {
                                    let i = blk * ROWS + q;
                                    *v = x[inv.map_or(i, |p| p[i] as usize) * r + j];
                                }
                            })
                    }
                    None => {
                        for i in 0..n {
                            dst[i] = x[inv.map_or(i, |p| p[i] as usize) * r + j];
                        }
                    }
                }
            }
            col += r;
        }
    }

    /// Entries of the factor.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Factorises the CSR matrix `a` (symmetric, full pattern, diagonal stored) with `diag`
    /// added to its diagonal.
    pub fn with_diagonal(a: &Csr, diag: &[f64], what: &str) -> Result<Cholesky> {
        Cholesky::with_diagonal_reusing(a, diag, None, what)
    }

    /// [`Cholesky::with_diagonal`], reusing `prior`'s ordering and symbolic analysis when it was
    /// made for `a`'s pattern (else computing them afresh).
    pub fn with_diagonal_reusing(
        a: &Csr,
        diag: &[f64],
        prior: Option<&Symbolic>,
        what: &str,
    ) -> Result<Cholesky> {
        let a = a.with_diagonal(diag);
        // CSR of a symmetric matrix = CSC of the same matrix.
        let sym =
            faer::sparse::SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.row_ptr, None, &a.col);
        Cholesky::new(
            faer::sparse::SparseColMatRef::new(sym, &a.val),
            (&a.row_ptr, &a.col),
            prior,
            what,
        )
    }

    /// The ordering and symbolic analysis, to factorise another matrix of the same pattern.
    pub fn symbolic(&self) -> Symbolic {
        self.symbolic.clone()
    }

    /// Whether this factor reused a given analysis (for reports).
    pub fn shares(&self, s: &Symbolic) -> bool {
        Arc::ptr_eq(&self.symbolic.inner, &s.inner)
    }

    fn solve_split(&self, rhs: faer::MatMut<'_, f64>, threads: usize) {
        use faer::dyn_stack::{MemBuffer, MemStack};
        if threads > 1 && rhs.ncols() > 1 {
            let mid = rhs.ncols() * (threads / 2) / threads;
            let mid = mid.clamp(1, rhs.ncols() - 1);
            let (a, b) = rhs.split_at_col_mut(mid);
            let ta = threads / 2;
            rayon::join(
                || self.solve_split(a, ta),
                || self.solve_split(b, threads - ta),
            );
            return;
        }
        let par = faer::Par::Seq;
        let mut mem = MemBuffer::new(
            self.symbolic
                .inner
                .solve_in_place_scratch::<f64>(rhs.ncols(), par),
        );
        faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic.inner, &self.values)
            .solve_in_place_with_conj(faer::Conj::No, rhs, par, MemStack::new(&mut mem));
    }
}

#[cfg(test)]
mod tests {
    use super::Cholesky;
    use crate::linalg::Csr;
    use faer::Mat;

    fn grid(side: usize) -> Csr {
        crate::testing::grid_laplacian(side, side)
    }

    #[test]
    fn solve_in_factor_order_solves_the_permuted_system_planned_or_not() {
        let mut planned = 0;
        for side in [6usize, 160] {
            let a = grid(side);
            let n = a.n;
            let llt = Cholesky::with_diagonal(&a, &vec![1e-3; n], "grid").unwrap();
            planned += llt.symbolic.plan.is_some() as usize;
            let mut rng = crate::rng::Rng(11);
            let xs: Vec<Vec<f64>> = (0..3)
                .map(|_| (0..n).map(|_| rng.next_f32() as f64 - 0.5).collect())
                .collect();
            let scale: Vec<f64> = (0..n).map(|_| 0.5 + rng.next_f32() as f64).collect();
            let refs: Vec<&[f64]> = xs.iter().map(Vec::as_slice).collect();
            let ys = llt.solve_in_factor_order(&refs, &scale);
            let fwd: Vec<usize> = match llt.permutation() {
                Some((f, _)) => f.iter().map(|&i| i as usize).collect(),
                None => (0..n).collect(),
            };
            for (x, y) in xs.iter().zip(&ys) {
                // Back to the matrix's order: factor row i is matrix row fwd[i].
                let (mut ym, mut bm) = (vec![0.0; n], vec![0.0; n]);
                for i in 0..n {
                    ym[fwd[i]] = y[i];
                    bm[fwd[i]] = scale[i] * x[i];
                }
                let mut ay = vec![0.0; n];
                a.mul_vec(&ym, &mut ay);
                let r = (0..n)
                    .map(|i| (ay[i] + 1e-3 * ym[i] - bm[i]).abs())
                    .fold(0.0, f64::max);
                assert!(r < 1e-10, "side {side}: residual {r:e}");
            }
        }
        assert_eq!(
            planned, 1,
            "the small grid should be simplicial, the large one planned"
        );
    }

    #[test]
    fn planned_solve_matches_faer_for_every_split_and_column_count() {
        let a = grid(160);
        let n = a.n;
        let llt = Cholesky::with_diagonal(&a, &vec![1e-3; n], "grid").unwrap();
        assert!(
            llt.symbolic.plan.is_some(),
            "a 25 600-unknown grid should get a supernodal factor and a plan"
        );
        let mut rng = crate::rng::Rng(7);
        for cols in [1usize, 2, 3, 4, 5, 9] {
            let b = Mat::<f64>::from_fn(n, cols, |_, _| rng.next_f32() as f64 - 0.5);
            let mut want = b.clone();
            llt.solve_faer(want.as_mut());
            for threads in [1usize, 2, 3, 8] {
                let mut got = b.clone();
                assert!(llt.solve_split_for(threads, got.as_mut()));
                let err = (&got - &want).norm_max() / want.norm_max();
                assert!(err < 1e-12, "{cols} columns, {threads} threads: {err:e}");
            }
            let mut got = b.clone();
            llt.solve(got.as_mut());
            // The solve itself: A x = b.
            for j in 0..cols {
                let x: Vec<f64> = got.col(j).iter().copied().collect();
                let mut ax = vec![0.0; n];
                a.mul_vec(&x, &mut ax);
                let r = (0..n)
                    .map(|i| (ax[i] + 1e-3 * x[i] - b[(i, j)]).abs())
                    .fold(0.0, f64::max);
                assert!(r < 1e-10, "residual {r:e}");
            }
        }
    }
}
