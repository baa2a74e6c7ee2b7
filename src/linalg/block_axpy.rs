//! `block_axpy`: Y = βY + X C for row-major blocks X (n × n_in), Y (n × n_out) and a small
//! row-major C (n_in × n_out). GPU kernel `shaders/linalg/block_axpy.wgsl`; CPU twin [`cpu`].

use crate::error::Result;
use crate::gpu::{Binding, GpuContext, KernelDesc};
use rayon::prelude::*;

/// Params of `block_axpy.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Rows.
    pub n_rows: u32,
    /// Columns of X (rows of C).
    pub n_in: u32,
    /// Columns of Y and C.
    pub n_out: u32,
    /// β.
    pub beta: f32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = crate::kernel_desc!("linalg", "block_axpy", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("x"),
        Binding::read("coef"),
        Binding::read_write("y"),
    ],
    params: crate::params_layout!("Params", Params, [n_rows, n_in, n_out, beta]),
});

/// CPU twin: the same f32 operations in the same order.
pub fn cpu(x: &[f32], n_in: usize, coef: &[f32], n_out: usize, beta: f32, y: &mut [f32]) {
    assert_eq!(coef.len(), n_in * n_out, "C is n_in × n_out");
    y.par_chunks_mut(n_out).enumerate().for_each(|(i, yi)| {
        let xi = &x[i * n_in..i * n_in + n_in];
        for (c, out) in yi.iter_mut().enumerate() {
            let mut acc = beta * *out;
            for k in 0..n_in {
                acc += xi[k] * coef[k * n_out + c];
            }
            *out = acc;
        }
    });
}

/// Records `Y = βY + X C` into `encoder`; `coef` is a device buffer of n_in × n_out f32.
#[allow(clippy::too_many_arguments)]
pub fn record(
    gpu: &GpuContext,
    encoder: &mut wgpu::CommandEncoder,
    x: &wgpu::Buffer,
    coef: &wgpu::Buffer,
    y: &wgpu::Buffer,
    n_rows: usize,
    n_in: usize,
    n_out: usize,
    beta: f32,
) -> Result<()> {
    let k = gpu.kernel(&KERNEL)?;
    let params = gpu.uniform(
        "block_axpy.params",
        &Params {
            n_rows: n_rows as u32,
            n_in: n_in as u32,
            n_out: n_out as u32,
            beta,
        },
    )?;
    gpu.dispatch(encoder, &k, &[&params, x, coef, y], n_rows);
    Ok(())
}
