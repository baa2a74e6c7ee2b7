//! The inventory of every WGSL compute kernel, above the stages that define them (so `gpu`, the
//! plumbing below every stage, names none of them). The shader test (`tests/shaders.rs`) checks
//! each against its parsed WGSL; the preview's render shaders are listed by
//! [`crate::preview::gpu::RENDER_SHADERS`].

use crate::gpu::KernelDesc;

/// Every compute kernel in the crate.
pub const KERNELS: &[&KernelDesc] = &[
    &crate::geometry::normals::KERNEL,
    &crate::geometry::ncv::KERNEL,
    &crate::linalg::spmv::KERNEL,
    &crate::linalg::mdot::KERNEL,
    &crate::linalg::mdot_reduce::KERNEL,
    &crate::linalg::block_axpy::KERNEL,
    &crate::spectral::cheb_step::KERNEL,
    &crate::segment::kmeans::ASSIGN,
    &crate::segment::kmeans::UPDATE,
    &crate::segment::kmeans::FINISH,
    &crate::skin::gpu::HEAT_SPMM,
    &crate::skin::gpu::HEAT_DOT,
    &crate::skin::gpu::HEAT_REDUCE,
    &crate::skin::gpu::PCG_STEP,
    &crate::skin::gpu::PCG_DIR,
];
