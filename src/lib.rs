//! # autorig
//!
//! Turns a humanoid mesh into an animation-ready rig: a skeleton of named joints inside the body
//! and smooth skinning weights, written as glTF 2.0. In one call:
//!
//! ```no_run
//! let mesh = autorig::Mesh::load("tests/data/CesiumMan.glb")?;
//! let rig = autorig::rig(&mesh, &autorig::RigParams::default())?;
//! println!("{} joints", rig.skeleton.joints.len());
//! std::fs::write("rigged.glb", rig.glb(autorig::export::Names::Vrm))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The pipeline is a chain of stages, each producing a plain value that the next consumes, and
//! each callable on its own (`examples/stages.rs` runs them one by one; see `ARCHITECTURE.md`):
//!
//! ```text
//! Mesh::load            file → Mesh (positions #V×3 f32, triangles #F×3 u32, the file's units)
//! mesh::clean::clean    Mesh → Cleaned (welded, degenerate/duplicate faces dropped, re-wound,
//!                       components; maps back to the file's vertices)
//! mesh::proxy::build    Cleaned → a simplified copy of a large mesh (Proxy) that the stages
//!                       below run on, and the maps that carry joints and weights back
//! Operators::build      positions, triangles → cotangent Laplacian L (#V×#V CSR, f64),
//!                       lumped mass M (#V), normals, NCV
//! spectral::eigs        L, M → the smallest non-zero eigenpairs of L φ = λ M φ
//! spectral::gps         eigenpairs → GPS embedding (#V × d, φ_i / √λ_i)
//! skeleton::humanoid    GPS → hierarchical k-means segments → named joints (Skeleton)
//! skin::bone_heat       mesh, Skeleton → weights (#V lists of (joint, weight), summing to 1)
//! export::glb           mesh, Skeleton, weights → .glb bytes
//! preview::render       mesh, Skeleton, weights → a picture (RGBA, PNG)
//! ```
//!
//! Each compute stage has a WGSL kernel under `shaders/<stage>/` and a CPU twin in the Rust
//! module of the same stem; [`gpu::KERNELS`] lists them. The CPU path is the reference the GPU is
//! checked against, and it runs everywhere: with no GPU adapter, [`pipeline::select_backend`]
//! falls back to it with a notice.

#![deny(missing_docs)]

pub mod bench;
pub mod dims;
pub mod error;
pub mod export;
pub mod geometry;
pub mod gpu;
pub mod info;
pub mod linalg;
pub mod mesh;
pub mod motion;
pub mod output;
pub mod pipeline;
pub mod preview;
pub mod rig;
pub mod segment;
pub mod skeleton;
pub mod skin;
pub mod spectral;
pub mod spectrum;
pub mod testing;
pub mod union_find;

pub use error::{Error, Result};
pub use geometry::Operators;
pub use mesh::Mesh;
pub use rig::{rig_mesh as rig, Rig, RigParams};
