//! Sparse Cholesky factorisation shared by the eigensolver (L + εM) and the bone-heat solve
//! (L + MH).

use super::Csr;
use crate::error::{Error, Result};

/// A sparse Cholesky factor (faer, AMD ordering) of a symmetric positive definite matrix.
///
/// AMD was measured against a geometric nested dissection (median-plane separators from the
/// vertex positions) on the Armadillo refined to 100k vertices: the dissection's factor had
/// 3.3× the fill (12.4M against 3.8M entries) and made the solve 1.7× slower, so it was dropped.
pub struct Cholesky {
    symbolic: faer::sparse::linalg::cholesky::SymbolicCholesky<u32>,
    values: Vec<f64>,
}

impl Cholesky {
    /// Factorises `a` (full symmetric pattern, CSC = CSR); `what` names the matrix in errors.
    pub fn new(a: faer::sparse::SparseColMatRef<'_, u32, f64>, what: &str) -> Result<Cholesky> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
        let fail = |step: &str, e: &dyn std::fmt::Debug| {
            Error::numerical(format!(
                "Cholesky factorisation of {what} failed ({step}): {e:?}"
            ))
        };
        let symbolic = factorize_symbolic_cholesky(
            a.symbolic(),
            faer::Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(|e| fail("symbolic", &e))?;
        let mut values = Vec::new();
        values
            .try_reserve_exact(symbolic.len_val())
            .map_err(|_| Error::numerical("not enough memory for the Cholesky factor"))?;
        values.resize(symbolic.len_val(), 0.0);
        let par = faer::get_global_parallelism();
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| Error::numerical("not enough memory for the factorisation workspace"))?;
        symbolic
            .factorize_numeric_llt(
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

    /// Solves in place for every column of `rhs`, the columns split across the rayon threads.
    ///
    /// Each thread runs faer's *sequential* supernodal solve on its own columns. Measured on 2
    /// cores at 1M vertices (52.6M-entry factor): one column 0.185 s; two threads with one
    /// column each 0.212 s; faer's own parallel solve took 3.6 s for 2 columns. A multi-column
    /// sequential solve amortises the pass over the factor (0.29 s for 2, 0.38 s for 4).
    pub fn solve(&self, rhs: faer::MatMut<'_, f64>) {
        let threads = rayon::current_num_threads().max(1);
        self.solve_split(rhs, threads);
    }

    /// Entries of the factor.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Factorises the CSR matrix `a` (symmetric, full pattern, diagonal stored) with `diag`
    /// added to its diagonal.
    pub fn with_diagonal(a: &Csr, diag: &[f64], what: &str) -> Result<Cholesky> {
        let a = a.with_diagonal(diag);
        // CSR of a symmetric matrix = CSC of the same matrix.
        let sym =
            faer::sparse::SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.row_ptr, None, &a.col);
        Cholesky::new(faer::sparse::SparseColMatRef::new(sym, &a.val), what)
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
                .solve_in_place_scratch::<f64>(rhs.ncols(), par),
        );
        faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic, &self.values)
            .solve_in_place_with_conj(faer::Conj::No, rhs, par, MemStack::new(&mut mem));
    }
}
