//! # autorig
//!
//! Turns a humanoid mesh into an animation-ready rig. The pipeline is a chain of stages, each
//! producing a plain value that the next consumes (see `ARCHITECTURE.md`):
//!
//! ```text
//! file -> mesh::Mesh::load -> mesh::clean::clean -> geometry::Operators::build -> ...
//! ```
//!
//! Each compute stage has a WGSL kernel under `shaders/<stage>/` and a CPU twin in the Rust
//! module of the same stem; [`gpu::KERNELS`] lists them. The CPU path is the reference the GPU is
//! checked against, and it runs everywhere: with no GPU adapter, [`pipeline::select_backend`]
//! falls back to it with a notice.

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
