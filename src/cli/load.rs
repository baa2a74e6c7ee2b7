//! Loading a mesh under `--max-vertices`, choosing the backend, and printing its notices.

use super::spinner::Spinner;
use super::Global;
use anyhow::Result;
use autorig::pipeline::{select_backend, Backend};
use autorig::Mesh;
use std::path::Path;

/// Loads a mesh, refusing one with more vertices than `--max-vertices` before any stage
/// allocates for it (the loaders themselves hold a few bytes per byte of file).
pub fn load(g: &Global, path: &Path) -> Result<Mesh> {
    let mesh = Mesh::load(path)?;
    if mesh.positions.len() > g.max_vertices {
        return Err(autorig::Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!(
                "{} vertices, more than --max-vertices {} (about 1.5 KiB of memory per vertex); \
                 raise the limit to go on",
                mesh.positions.len(),
                g.max_vertices
            ),
        }
        .into());
    }
    Ok(mesh)
}

/// [`load`], and the seconds it took.
pub fn load_timed(g: &Global, path: &Path) -> Result<(Mesh, f64)> {
    let t = std::time::Instant::now();
    let mesh = load(g, path)?;
    Ok((mesh, t.elapsed().as_secs_f64()))
}

/// The backend `--backend` asks for, its notice printed (unless `--quiet`).
pub fn backend(g: &Global) -> Result<Backend> {
    let backend = select_backend(g.backend)?;
    if let (Some(n), false) = (&backend.notice, g.quiet) {
        eprintln!("notice: {n}");
    }
    Ok(backend)
}

/// Prints the GPU context's notices (fallbacks to the CPU, unused GPU results) above the spinner.
pub fn notices(g: &Global, backend: &Backend, spinner: &Spinner) {
    if let Some(gpu) = &backend.gpu {
        for n in gpu.take_notices() {
            if !g.quiet {
                spinner.0.suspend(|| eprintln!("notice: {n}"));
            }
        }
    }
}
