//! `cheb_step`: one step of the Chebyshev recurrence on A = M⁻¹L,
//! `out = α·M⁻¹(L x) + β·x + γ·prev`. GPU kernel `shaders/spectral/cheb_step.wgsl`; CPU twin
//! [`cpu`]. A filter of degree d is d dispatches with the buffers rotating.

use crate::gpu::{Binding, KernelDesc};
use rayon::prelude::*;

/// Params of `cheb_step.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Rows.
    pub n_rows: u32,
    /// α.
    pub alpha: f32,
    /// β.
    pub beta: f32,
    /// γ.
    pub gamma: f32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = KernelDesc {
    name: "cheb_step",
    path: "shaders/spectral/cheb_step.wgsl",
    source: include_str!("../../shaders/spectral/cheb_step.wgsl"),
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("val"),
        Binding::read("inv_mass"),
        Binding::read("x"),
        Binding::read("prev"),
        Binding::read_write("out"),
    ],
    params: crate::params_layout!("Params", Params, [n_rows, alpha, beta, gamma]),
};

/// CPU twin: the same f32 operations in the same order.
#[allow(clippy::too_many_arguments)]
pub fn cpu(
    row_ptr: &[u32],
    col: &[u32],
    val: &[f32],
    inv_mass: &[f32],
    x: &[f32],
    prev: &[f32],
    (alpha, beta, gamma): (f32, f32, f32),
    out: &mut [f32],
) {
    out.par_iter_mut().enumerate().for_each(|(i, o)| {
        let mut acc = 0f32;
        for k in row_ptr[i] as usize..row_ptr[i + 1] as usize {
            acc += val[k] * x[col[k] as usize];
        }
        *o = alpha * inv_mass[i] * acc + beta * x[i] + gamma * prev[i];
    });
}
