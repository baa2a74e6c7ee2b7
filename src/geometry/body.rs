//! The main body of a mesh with its operators: what the spectral commands start from.

use crate::error::Result;
use crate::mesh::body::{clean_checked, component, Submesh};
use crate::mesh::{clean::Cleaned, Mesh};
use std::path::Path;
use std::time::Instant;

/// The main body of a mesh with its operators: what every spectral command starts from.
pub struct MainBody {
    /// The cleaned mesh (all components).
    pub cleaned: Cleaned,
    /// Component 0 as its own mesh.
    pub body: Submesh,
    /// Its cotangent Laplacian.
    pub laplacian: crate::linalg::Csr,
    /// Its lumped masses.
    pub mass: Vec<f64>,
    /// Seconds to clean and extract the body.
    pub clean_s: f64,
    /// Seconds to assemble L and M.
    pub operators_s: f64,
}

/// Cleans `mesh` (read from `path`), extracts its largest component and assembles L and M there.
/// Fails with a message naming `path` when cleaning leaves no faces.
pub fn main_body(path: &Path, mesh: &Mesh) -> Result<MainBody> {
    let t = Instant::now();
    let cleaned = clean_checked(path, mesh)?;
    let body = component(&cleaned, 0);
    let clean_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (laplacian, mass, _) = super::laplacian_and_mass(&body.positions, &body.triangles);
    Ok(MainBody {
        cleaned,
        body,
        laplacian,
        mass,
        clean_s,
        operators_s: t.elapsed().as_secs_f64(),
    })
}
