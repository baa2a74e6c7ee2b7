//! Sparse matrices and the kernels that the eigensolver and the skinning solver share.

pub mod aggregation;
pub mod block_axpy;
pub mod cholesky;
pub mod csr;
pub mod mdot;
pub mod mdot_reduce;
pub mod spmm;
pub mod spmv;
pub mod supernodal;

pub use csr::Csr;
