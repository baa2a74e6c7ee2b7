//! `mdot`: M-weighted inner products `⟨X_c, y⟩_M = Σᵢ X[i,c]·y[i]·w[i]` of a block (≤ 8 columns)
//! with one vector, reduced on the device in two stages: `shaders/linalg/mdot.wgsl`
//! (per-workgroup partials) then `mdot_reduce.wgsl`. CPU twin [`cpu`] follows the same grouping
//! and reduction order; [`run`] records both stages and reads back only the n_cols results.

use super::mdot_reduce;
use crate::error::Result;
use crate::gpu::{Binding, GpuContext, KernelDesc};

/// Threads per workgroup (the reduction width).
pub const THREADS: usize = 256;
/// Workgroups at most; rows per thread grow instead.
pub const MAX_GROUPS: usize = 1024;

/// Params of `mdot.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Rows.
    pub n_rows: u32,
    /// Columns of the block (1..=8).
    pub n_cols: u32,
    /// Rows per thread.
    pub per_thread: u32,
    /// Workgroups.
    pub n_groups: u32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = crate::kernel_desc!("linalg", "mdot", {
    workgroup_size: THREADS as u32,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("x"),
        Binding::read("y"),
        Binding::read("w"),
        Binding::read_write("partials"),
    ],
    params: crate::params_layout!("Params", Params, [n_rows, n_cols, per_thread, n_groups]),
});

/// `(per_thread, n_groups)` for `n` rows.
pub fn grouping(n: usize) -> (usize, usize) {
    let per_thread = n.div_ceil(THREADS * MAX_GROUPS).max(1);
    (per_thread, n.div_ceil(THREADS * per_thread).max(1))
}

/// Reduces 256 values by halving strides, as both kernels do.
pub(crate) fn tree(mut s: [f32; THREADS]) -> f32 {
    let mut stride = THREADS / 2;
    while stride > 0 {
        for t in 0..stride {
            s[t] += s[t + stride];
        }
        stride /= 2;
    }
    s[0]
}

/// CPU twin of stage 1: the partials, `n_groups × n_cols`.
pub fn cpu_partials(x: &[f32], y: &[f32], w: &[f32], n_cols: usize) -> Vec<f32> {
    let n = y.len();
    let (per_thread, groups) = grouping(n);
    let mut out = vec![0f32; groups * n_cols];
    for g in 0..groups {
        let mut acc = vec![[0f32; 8]; THREADS];
        for (t, a) in acc.iter_mut().enumerate() {
            for s in 0..per_thread {
                let i = g * THREADS * per_thread + s * THREADS + t;
                if i < n {
                    let yw = y[i] * w[i];
                    for c in 0..n_cols {
                        a[c] += x[i * n_cols + c] * yw;
                    }
                }
            }
        }
        for c in 0..n_cols {
            let mut col = [0f32; THREADS];
            for t in 0..THREADS {
                col[t] = acc[t][c];
            }
            out[g * n_cols + c] = tree(col);
        }
    }
    out
}

/// CPU twin of both stages: the n_cols inner products.
pub fn cpu(x: &[f32], y: &[f32], w: &[f32], n_cols: usize) -> Vec<f32> {
    mdot_reduce::cpu(&cpu_partials(x, y, w, n_cols), n_cols)
}

/// Records both stages for the block `x` (n × n_cols), vector `y` and weights `w`; the n_cols
/// results land in `out` starting at element `offset`.
#[allow(clippy::too_many_arguments)]
pub fn record(
    gpu: &GpuContext,
    enc: &mut wgpu::CommandEncoder,
    x: &wgpu::Buffer,
    y: &wgpu::Buffer,
    w: &wgpu::Buffer,
    n: usize,
    n_cols: usize,
    out: &wgpu::Buffer,
    offset: usize,
) -> Result<()> {
    assert!((1..=8).contains(&n_cols), "1..=8 columns");
    let (per_thread, groups) = grouping(n);
    let k1 = gpu.kernel(&KERNEL)?;
    let k2 = gpu.kernel(&mdot_reduce::KERNEL)?;
    let partials = gpu.storage_zeroed::<f32>("mdot.partials", groups * n_cols)?;
    let result = gpu.storage_zeroed::<f32>("mdot.out", n_cols)?;
    let p1 = gpu.uniform(
        "mdot.params",
        &Params {
            n_rows: n as u32,
            n_cols: n_cols as u32,
            per_thread: per_thread as u32,
            n_groups: groups as u32,
        },
    )?;
    let p2 = gpu.uniform(
        "mdot_reduce.params",
        &mdot_reduce::Params {
            n_groups: groups as u32,
            n_cols: n_cols as u32,
            ..Default::default()
        },
    )?;
    gpu.dispatch(enc, &k1, &[&p1, x, y, w, &partials], groups * THREADS);
    gpu.dispatch(enc, &k2, &[&p2, &partials, &result], n_cols * THREADS);
    enc.copy_buffer_to_buffer(&result, 0, out, (4 * offset) as u64, (4 * n_cols) as u64);
    Ok(())
}

/// Both stages for one block, submitted, with only the n_cols results read back.
pub fn run(
    gpu: &GpuContext,
    x: &wgpu::Buffer,
    y: &wgpu::Buffer,
    w: &wgpu::Buffer,
    n: usize,
    n_cols: usize,
) -> Result<Vec<f32>> {
    let out = gpu.storage_zeroed::<f32>("mdot.results", n_cols)?;
    let mut enc = gpu.encoder("mdot");
    record(gpu, &mut enc, x, y, w, n, n_cols, &out, 0)?;
    Ok(gpu
        .submit_and_read::<f32>("mdot", enc, &[(&out, n_cols)])?
        .remove(0))
}
