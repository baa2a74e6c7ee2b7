//! `spmv`: sparse matrix × vector, y = A x. GPU kernel `shaders/linalg/spmv.wgsl` and its CPU
//! twin [`cpu`], which performs the same f32 operations in the same order. The f64 oracle is
//! [`Csr::mul_vec`](super::Csr::mul_vec).

use crate::error::Result;
use crate::gpu::{Binding, GpuContext, KernelDesc};

/// Params of `spmv.wgsl` (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Number of rows.
    pub n_rows: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = crate::kernel_desc!("linalg", "spmv", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("val"),
        Binding::read("x"),
        Binding::read_write("y"),
    ],
    params: crate::params_layout!("Params", Params, [n_rows, _pad0, _pad1, _pad2]),
});

/// CPU twin: `y = A x` in f32, each row accumulated in storage order.
///
/// `row_ptr`: n + 1 offsets; `col`, `val`: nnz; `x`, `y`: n.
pub fn cpu(row_ptr: &[u32], col: &[u32], val: &[f32], x: &[f32], y: &mut [f32]) {
    use rayon::prelude::*;
    assert_eq!(row_ptr.len(), y.len() + 1, "row_ptr has n + 1 entries");
    y.par_iter_mut().enumerate().for_each(|(i, yi)| {
        let mut acc = 0.0f32;
        for k in row_ptr[i] as usize..row_ptr[i + 1] as usize {
            acc += val[k] * x[col[k] as usize];
        }
        *yi = acc;
    });
}

/// A CSR matrix resident on the device, ready for repeated products.
pub struct GpuCsr {
    /// Rows.
    pub n: usize,
    row_ptr: wgpu::Buffer,
    col: wgpu::Buffer,
    val: wgpu::Buffer,
}

impl GpuCsr {
    /// Uploads `row_ptr`, `col` and f32 `val`.
    pub fn upload(gpu: &GpuContext, row_ptr: &[u32], col: &[u32], val: &[f32]) -> Result<GpuCsr> {
        assert_eq!(col.len(), val.len(), "col and val have nnz entries");
        Ok(GpuCsr {
            n: row_ptr.len() - 1,
            row_ptr: gpu.storage_from("spmv.row_ptr", row_ptr)?,
            col: gpu.storage_from("spmv.col", col)?,
            val: gpu.storage_from("spmv.val", val)?,
        })
    }

    /// The device arrays `(row_ptr, col, val)`, for other kernels over the same matrix.
    pub fn buffers(&self) -> (&wgpu::Buffer, &wgpu::Buffer, &wgpu::Buffer) {
        (&self.row_ptr, &self.col, &self.val)
    }

    /// Records `y = A x` into `encoder`; `x` and `y` are device buffers of n f32.
    pub fn record(
        &self,
        gpu: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) -> Result<()> {
        let k = gpu.kernel(&KERNEL)?;
        let params = gpu.uniform(
            "spmv.params",
            &Params {
                n_rows: self.n as u32,
                ..Default::default()
            },
        )?;
        gpu.dispatch(
            encoder,
            &k,
            &[&params, &self.row_ptr, &self.col, &self.val, x, y],
            self.n,
        );
        Ok(())
    }

    /// Uploads `x`, computes `A x` on the device and reads it back.
    pub fn mul(&self, gpu: &GpuContext, x: &[f32]) -> Result<Vec<f32>> {
        assert_eq!(x.len(), self.n, "x has n entries");
        let xb = gpu.storage_from("spmv.x", x)?;
        let yb = gpu.storage_zeroed::<f32>("spmv.y", self.n)?;
        let mut enc = gpu.encoder("spmv");
        self.record(gpu, &mut enc, &xb, &yb)?;
        Ok(gpu
            .submit_and_read::<f32>("spmv", enc, &[(&yb, self.n)])?
            .remove(0))
    }
}
