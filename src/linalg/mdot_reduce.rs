//! `mdot_reduce`: stage 2 of [`mdot`](super::mdot) — one workgroup per column sums that column's
//! per-workgroup partials. GPU kernel `shaders/linalg/mdot_reduce.wgsl`; CPU twin [`cpu`].

use super::mdot::{tree, THREADS};
use crate::gpu::{Binding, KernelDesc};

/// Params of `mdot_reduce.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Partials per column.
    pub n_groups: u32,
    /// Columns.
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = crate::kernel_desc!("linalg", "mdot_reduce", {
    workgroup_size: THREADS as u32,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("partials"),
        Binding::read_write("out"),
    ],
    params: crate::params_layout!("Params", Params, [n_groups, n_cols, _pad0, _pad1]),
});

/// CPU twin: per column, thread t sums partials t, t + 256, ...; then the halving-stride tree.
pub fn cpu(partials: &[f32], n_cols: usize) -> Vec<f32> {
    let groups = partials.len() / n_cols;
    (0..n_cols)
        .map(|c| {
            let mut s = [0f32; THREADS];
            for (t, st) in s.iter_mut().enumerate() {
                let mut g = t;
                while g < groups {
                    *st += partials[g * n_cols + c];
                    g += THREADS;
                }
            }
            tree(s)
        })
        .collect()
}
