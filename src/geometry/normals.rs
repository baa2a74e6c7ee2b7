//! `normals`: area-weighted vertex normals. GPU kernel `shaders/geometry/normals.wgsl`; CPU twin
//! [`cpu`] (same f32 operations, same face order).

use crate::gpu::{Binding, KernelDesc};
use crate::mesh::VertexFaces;
use rayon::prelude::*;

/// Params of `normals.wgsl`.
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
pub const KERNEL: KernelDesc = crate::kernel_desc!("geometry", "normals", {
    workgroup_size: 64,
    bindings: &[
        Binding::uniform("params"),
        Binding::read("positions"),
        Binding::read("triangles"),
        Binding::read("vf_ptr"),
        Binding::read("vf_idx"),
        Binding::read_write("normals_out"),
    ],
    params: crate::params_layout!("Params", Params, [n_vertices, _pad0, _pad1, _pad2]),
});

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// CPU twin: unit area-weighted normal per vertex (0 where the incident faces cancel).
///
/// `positions`: #V × 3; `triangles`: #F × 3; `vf`: [`crate::mesh::VertexFaces`] of the same mesh.
pub fn cpu(positions: &[[f32; 3]], triangles: &[[u32; 3]], vf: &VertexFaces) -> Vec<[f32; 3]> {
    (0..positions.len())
        .into_par_iter()
        .map(|i| {
            let mut s = [0f32; 3];
            for &f in &vf.idx[vf.ptr[i] as usize..vf.ptr[i + 1] as usize] {
                let t = triangles[f as usize];
                let pa = positions[t[0] as usize];
                let c = cross(
                    sub(positions[t[1] as usize], pa),
                    sub(positions[t[2] as usize], pa),
                );
                s = [s[0] + c[0], s[1] + c[1], s[2] + c[2]];
            }
            let l2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
            if l2 > 0.0 {
                let l = l2.sqrt();
                [s[0] / l, s[1] / l, s[2] / l]
            } else {
                [0.0; 3]
            }
        })
        .collect()
}
