//! Sparse matrices and the kernels that the eigensolver and the skinning solver share.

pub mod aggregation;
pub mod block_axpy;
pub mod cholesky;
pub mod csr;
pub mod mdot;
pub mod mdot_reduce;
pub mod multigrid;
pub mod pcg;
pub mod spmv;
pub mod supernodal;

pub use csr::Csr;

/// The vectors cut into `rows`-row blocks, grouped by block: `out[b]` holds block b of every
/// vector, in order, so a parallel loop over blocks touches each vector's rows once (the
/// eigensolver's vector kernels and the planned solve's copies use it).
pub fn row_blocks_mut(vs: &mut [Vec<f64>], rows: usize) -> Vec<Vec<&mut [f64]>> {
    let n = vs.first().map_or(0, Vec::len);
    let mut blocks: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(rows)).map(|_| Vec::new()).collect();
    for v in vs.iter_mut() {
        for (b, ch) in v.chunks_mut(rows).enumerate() {
            blocks[b].push(ch);
        }
    }
    blocks
}
