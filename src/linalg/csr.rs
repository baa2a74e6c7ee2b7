//! Compressed sparse row matrices.

use rayon::prelude::*;

/// A square sparse matrix in CSR form, with `u32` indices so the arrays upload to the GPU as
/// they are.
///
/// - `row_ptr`: (n + 1) offsets; row `i` is `row_ptr[i]..row_ptr[i+1]` of `col`/`val`.
/// - `col`: nnz column indices, strictly increasing within each row.
/// - `val`: nnz values (f64; [`Csr::values_f32`] gives the GPU's copy).
#[derive(Clone, Debug, PartialEq)]
pub struct Csr {
    /// Number of rows (= columns).
    pub n: usize,
    /// Row offsets, length n + 1.
    pub row_ptr: Vec<u32>,
    /// Column indices, length nnz.
    pub col: Vec<u32>,
    /// Values, length nnz.
    pub val: Vec<f64>,
}

impl Csr {
    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.col.len()
    }

    /// Columns and values of row `i`.
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize;
        (&self.col[r.clone()], &self.val[r])
    }

    /// The stored value at `(i, j)`, or 0.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (c, v) = self.row(i);
        c.binary_search(&(j as u32)).map(|k| v[k]).unwrap_or(0.0)
    }

    /// `y = A x` in f64, rows in parallel.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n, "x has n entries");
        assert_eq!(y.len(), self.n, "y has n entries");
        y.par_iter_mut().enumerate().for_each(|(i, yi)| {
            let (c, v) = self.row(i);
            *yi = c.iter().zip(v).map(|(&j, &a)| a * x[j as usize]).sum();
        });
    }

    /// A copy with `d` added to the diagonal (every diagonal entry must be stored).
    pub fn with_diagonal(&self, d: &[f64]) -> Csr {
        assert_eq!(d.len(), self.n, "one diagonal entry per row");
        let mut a = self.clone();
        for (i, &di) in d.iter().enumerate() {
            let (c, _) = self.row(i);
            let k =
                c.binary_search(&(i as u32)).expect("diagonal stored") + self.row_ptr[i] as usize;
            a.val[k] += di;
        }
        a
    }

    /// The values rounded to f32, for the GPU.
    pub fn values_f32(&self) -> Vec<f32> {
        self.val.iter().map(|&v| v as f32).collect()
    }

    /// Checks the structural invariants (offsets monotone, columns in range and sorted).
    pub fn check(&self) -> Result<(), String> {
        if self.row_ptr.len() != self.n + 1 || self.row_ptr[0] != 0 {
            return Err("row_ptr must have n + 1 entries starting at 0".into());
        }
        if *self.row_ptr.last().unwrap() as usize != self.col.len()
            || self.col.len() != self.val.len()
        {
            return Err("row_ptr[n], col and val lengths disagree".into());
        }
        for i in 0..self.n {
            if self.row_ptr[i] > self.row_ptr[i + 1] {
                return Err(format!("row_ptr decreases at row {i}"));
            }
            let (c, _) = self.row(i);
            if c.windows(2).any(|w| w[0] >= w[1]) || c.iter().any(|&j| j as usize >= self.n) {
                return Err(format!("row {i} has unsorted or out-of-range columns"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Csr;

    #[test]
    fn get_check_and_mul_vec() {
        // [[2, -1, 0], [-1, 2, -1], [0, -1, 2]]
        let a = Csr {
            n: 3,
            row_ptr: vec![0, 2, 5, 7],
            col: vec![0, 1, 0, 1, 2, 1, 2],
            val: vec![2.0, -1.0, -1.0, 2.0, -1.0, -1.0, 2.0],
        };
        a.check().unwrap();
        assert_eq!(a.get(1, 2), -1.0);
        assert_eq!(a.get(0, 2), 0.0);
        let mut y = vec![0.0; 3];
        a.mul_vec(&[1.0, 2.0, 3.0], &mut y);
        assert_eq!(y, vec![0.0, 0.0, 4.0]);
        let mut bad = a.clone();
        bad.col.swap(0, 1);
        assert!(bad.check().is_err());
    }
}
