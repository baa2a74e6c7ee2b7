//! The cleaned mesh the stages work on, and its main body (component 0, the largest).

use super::clean::Cleaned;
use super::Mesh;
use crate::error::{Error, Result};
use std::path::Path;

/// The triangles of one component, renumbered: positions, triangles, and for each new vertex
/// its index in the cleaned mesh.
pub struct Submesh {
    /// #V' × 3.
    pub positions: Vec<[f32; 3]>,
    /// #F' × 3.
    pub triangles: Vec<[u32; 3]>,
    /// #V' cleaned-mesh vertex indices.
    pub vertices: Vec<u32>,
}

/// Extracts component `c` (0 = the largest) of a cleaned mesh.
pub fn component(cleaned: &Cleaned, c: u32) -> Submesh {
    let mut map = vec![u32::MAX; cleaned.positions.len()];
    let mut vertices = Vec::new();
    for (v, &id) in cleaned.component.iter().enumerate() {
        if id == c {
            map[v] = vertices.len() as u32;
            vertices.push(v as u32);
        }
    }
    let triangles = cleaned
        .triangles
        .iter()
        .filter(|t| cleaned.component[t[0] as usize] == c)
        .map(|t| t.map(|i| map[i as usize]))
        .collect();
    Submesh {
        positions: vertices
            .iter()
            .map(|&v| cleaned.positions[v as usize])
            .collect(),
        triangles,
        vertices,
    }
}

/// Cleans `mesh` (read from `path`); fails with a message naming `path` when cleaning leaves no
/// faces.
pub fn clean_checked(path: &Path, mesh: &Mesh) -> Result<Cleaned> {
    let cleaned = super::clean::clean(mesh);
    if cleaned.triangles.is_empty() {
        return Err(Error::InvalidMesh {
            path: path.to_path_buf(),
            message: "no faces left after dropping degenerate ones".into(),
        });
    }
    Ok(cleaned)
}
