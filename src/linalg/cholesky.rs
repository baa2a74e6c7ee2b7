//! Sparse Cholesky factorisation shared by the eigensolver (L + εM) and the bone-heat solve
//! (L + MH).

use super::Csr;
use crate::error::{Error, Result};
use std::sync::Arc;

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
            _ => Symbolic {
                inner: Arc::new(
                    factorize_symbolic_cholesky(
                        a.symbolic(),
                        faer::Side::Lower,
                        SymmetricOrdering::Amd,
                        Default::default(),
                    )
                    .map_err(|e| fail("symbolic", &e))?,
                ),
                pattern: Arc::new((pattern.0.to_vec(), pattern.1.to_vec())),
            },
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
