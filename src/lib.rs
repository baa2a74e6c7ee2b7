//! # autorig
//!
//! Turns a humanoid mesh into an animation-ready rig: a skeleton of named joints inside the body
//! and smooth skinning weights, written as glTF 2.0. In one call:
//!
//! ```no_run
//! let mesh = autorig::Mesh::load("tests/data/CesiumMan.glb")?;
//! let rig = autorig::rig(&mesh, &autorig::RigParams::default(), None, &())?;
//! println!("{} joints", rig.skeleton.joints.len());
//! std::fs::write("rigged.glb", rig.glb(autorig::export::Names::Vrm))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The pipeline ([`pipeline::rig`], re-exported as [`rig`]) is a chain of stages, each producing a
//! plain value that the next consumes, and each callable on its own (`examples/stages.rs` runs
//! them one by one; see `ARCHITECTURE.md`):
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
//! module of the same stem; [`kernels::KERNELS`] lists them. The CPU path is the reference the GPU
//! is checked against, and it runs everywhere: without a hardware GPU adapter,
//! [`pipeline::select_backend`] chooses it, with a notice.
//!
//! Layers only point down (a test reads the `use crate::…` lines): the base (`error`, `gpu`,
//! `output`, `rng`, `union_find`) → `mesh` → `linalg` → `geometry` → `spectral` → `segment` →
//! `skeleton` → `skin` → `export`, `preview`, `motion` → `pipeline` → `kernels`; the command line
//! lives in the binary.

#![deny(missing_docs)]

pub mod error;
pub mod export;
pub mod geometry;
pub mod gpu;
pub mod kernels;
pub mod linalg;
pub mod mesh;
pub mod motion;
pub mod output;
pub mod pipeline;
pub mod preview;
pub mod rng;
pub mod segment;
pub mod skeleton;
pub mod skin;
pub mod spectral;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod union_find;

pub use error::{Error, Result};
pub use geometry::Operators;
pub use mesh::Mesh;
pub use pipeline::{rig, Backend, BackendChoice, Rig, RigParams};
