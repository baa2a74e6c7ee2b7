//! `autorig operators`: the main body's operators as `.npy` files for other tools.

use anyhow::Result;
use autorig::output::{npy_bytes, write_atomic};
use std::path::PathBuf;

/// `autorig operators`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file.
    mesh: PathBuf,
    /// Output folder (created if missing).
    #[arg(short, long)]
    output: PathBuf,
}

/// `autorig operators`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    let mesh = super::load::load(g, &a.mesh)?;
    let autorig::geometry::MainBody {
        body,
        laplacian: l,
        mass: m,
        ..
    } = autorig::geometry::main_body(&a.mesh, &mesh)?;
    let output = &a.output;
    std::fs::create_dir_all(output).map_err(|e| autorig::Error::Io {
        path: output.clone(),
        message: format!("cannot create folder: {e}"),
    })?;
    let flat_p: Vec<f32> = body.positions.iter().flatten().copied().collect();
    let flat_t: Vec<u32> = body.triangles.iter().flatten().copied().collect();
    let n = l.n;
    write_atomic(&output.join("positions.npy"), &npy_bytes(&[n, 3], &flat_p))?;
    write_atomic(
        &output.join("triangles.npy"),
        &npy_bytes(&[body.triangles.len(), 3], &flat_t),
    )?;
    write_atomic(
        &output.join("L_indptr.npy"),
        &npy_bytes(&[n + 1], &l.row_ptr),
    )?;
    write_atomic(
        &output.join("L_indices.npy"),
        &npy_bytes(&[l.nnz()], &l.col),
    )?;
    write_atomic(&output.join("L_data.npy"), &npy_bytes(&[l.nnz()], &l.val))?;
    write_atomic(&output.join("M.npy"), &npy_bytes(&[n], &m))?;
    if !g.quiet {
        eprintln!(
            "{}: main body of {} vertices, L with {} non-zeros",
            output.display(),
            n,
            l.nnz()
        );
    }
    Ok(())
}
