//! `spmm`: Y = A X for a block of up to [`MAX_COLS`] vectors in one pass over A (the Krylov
//! solvers' multi-vector product). GPU kernel `shaders/linalg/spmm.wgsl`; CPU twin [`cpu`].
//! Blocks are row-major: `X[j, c] = x[j * n_cols + c]`.

use crate::error::Result;
use crate::gpu::{Binding, GpuContext, KernelDesc};
use rayon::prelude::*;

/// Most vectors per block.
pub const MAX_COLS: usize = 8;

/// Params of `spmm.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Rows of A.
    pub n_rows: u32,
    /// Vectors in the block (1..=8).
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = KernelDesc {
    name: "spmm",
    path: "shaders/linalg/spmm.wgsl",
    source: include_str!("../../shaders/linalg/spmm.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("val"),
        Binding::read("x"),
        Binding::read_write("y"),
    ],
    params: crate::params_layout!("Params", Params, [n_rows, n_cols, _pad0, _pad1]),
};

/// CPU twin: the same f32 accumulation order as the kernel.
pub fn cpu(row_ptr: &[u32], col: &[u32], val: &[f32], x: &[f32], n_cols: usize, y: &mut [f32]) {
    assert!((1..=MAX_COLS).contains(&n_cols), "1..=8 vectors per block");
    y.par_chunks_mut(n_cols).enumerate().for_each(|(i, yi)| {
        let mut acc = [0f32; MAX_COLS];
        for k in row_ptr[i] as usize..row_ptr[i + 1] as usize {
            let a = val[k];
            let base = col[k] as usize * n_cols;
            for c in 0..n_cols {
                acc[c] += a * x[base + c];
            }
        }
        yi.copy_from_slice(&acc[..n_cols]);
    });
}

/// Records `Y = A X` into `encoder`. `a` is the device CSR (see `spmv::GpuCsr`).
pub fn record(
    gpu: &GpuContext,
    encoder: &mut wgpu::CommandEncoder,
    a: &super::spmv::GpuCsr,
    x: &wgpu::Buffer,
    y: &wgpu::Buffer,
    n_cols: usize,
) -> Result<()> {
    assert!((1..=MAX_COLS).contains(&n_cols), "1..=8 vectors per block");
    let k = gpu.kernel(&KERNEL)?;
    let params = gpu.uniform(
        "spmm.params",
        &Params {
            n_rows: a.n as u32,
            n_cols: n_cols as u32,
            ..Default::default()
        },
    )?;
    let (row_ptr, col, val) = a.buffers();
    gpu.dispatch(encoder, &k, &[&params, row_ptr, col, val, x, y], a.n);
    Ok(())
}
