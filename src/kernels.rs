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
    &crate::segment::kmeans::ASSIGN,
    &crate::segment::kmeans::UPDATE,
    &crate::segment::kmeans::FINISH,
    &crate::segment::kmeans::GATHER,
    &crate::linalg::pcg::HEAT_SPMM,
    &crate::linalg::pcg::HEAT_DOT,
    &crate::linalg::pcg::HEAT_REDUCE,
    &crate::linalg::pcg::PCG_STEP,
    &crate::linalg::pcg::PCG_DIR,
    &crate::linalg::pcg::HEAT_START,
    &crate::linalg::multigrid::MG_JACOBI,
    &crate::linalg::multigrid::MG_RESID,
    &crate::linalg::multigrid::MG_RESTRICT,
    &crate::linalg::multigrid::MG_INJECT,
    &crate::linalg::multigrid::MG_CORRECT,
    &crate::linalg::multigrid::MG_DENSE,
    &crate::spectral::block::LOB_SPMM,
    &crate::spectral::block::LOB_GRAM,
    &crate::spectral::block::LOB_GRAM_REDUCE,
    &crate::spectral::block::LOB_COMBINE,
    &crate::spectral::block::LOB_RESID,
    &crate::spectral::block::LOB_CAST_UP,
    &crate::spectral::block::LOB_CAST_DOWN,
    &crate::spectral::block::LOB_SHIFT,
    &crate::spectral::block::LOB_PROLONG,
    &crate::spectral::block::LOB_GPS,
];
