//! Sparse matrices and the kernels that the eigensolver and the skinning solver share.

pub mod csr;
pub mod spmv;

pub use csr::Csr;
