//! `ncv`: normal-change variation (de Belen & Atienza 2016, Eq. 1, after Cheng et al. 2011):
//! NCV(i) = Σ_{j∈N(i)} (1 − nᵢ·nⱼ) / (2m), m = |N(i)|. It is 0 on flat regions and grows where the
//! surface bends (up to 1 where neighbouring normals are opposite). GPU kernel
//! `shaders/geometry/ncv.wgsl`; CPU twin [`cpu`].

use crate::gpu::{Binding, KernelDesc};
use rayon::prelude::*;

/// Params of `ncv.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Number of vertices.
    pub n_vertices: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// The kernel's description (bindings in order).
pub const KERNEL: KernelDesc = crate::kernel_desc!("geometry", "ncv", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("normals"),
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read_write("ncv_out"),
    ],
    params: crate::params_layout!("Params", Params, [n_vertices, _pad0, _pad1, _pad2]),
});

/// CPU twin. `normals`: #V × 3 unit (or zero) normals; `row_ptr`/`col`: a CSR pattern whose
/// off-diagonal columns of row i are the 1-ring of vertex i (the Laplacian's pattern).
pub fn cpu(normals: &[[f32; 3]], row_ptr: &[u32], col: &[u32]) -> Vec<f32> {
    assert_eq!(
        row_ptr.len(),
        normals.len() + 1,
        "row_ptr has #V + 1 entries"
    );
    (0..normals.len())
        .into_par_iter()
        .map(|i| {
            let ni = normals[i];
            let mut acc = 0f32;
            let mut m = 0u32;
            for &j in &col[row_ptr[i] as usize..row_ptr[i + 1] as usize] {
                if j as usize == i {
                    continue;
                }
                let nj = normals[j as usize];
                acc += 1.0 - (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]);
                m += 1;
            }
            if m > 0 {
                acc / (2.0 * m as f32)
            } else {
                0.0
            }
        })
        .collect()
}
