//! `autorig refine`: a larger test mesh by longest-edge bisection.

use super::args::parse_count;
use super::guard::guard_outputs;
use super::load::load;
use anyhow::Result;
use std::path::PathBuf;
use std::time::Instant;

/// `autorig refine`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file to refine.
    mesh: PathBuf,
    /// Vertex count of the result (e.g. 100000, 1m, 250k).
    #[arg(long, value_parser = parse_count)]
    vertices: usize,
    /// Output .ply file.
    #[arg(short, long)]
    output: PathBuf,
}

/// `autorig refine`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    guard_outputs(&[&a.mesh], &[&a.output], false)?;
    let mesh = load(g, &a.mesh)?;
    let c = autorig::mesh::clean::clean(&mesh);
    let t = Instant::now();
    let (p, f) = autorig::mesh::refine::refine_to(&c.positions, &c.triangles, a.vertices);
    autorig::output::write_atomic(&a.output, &autorig::output::ply_bytes(&p, &f))?;
    if !g.quiet {
        eprintln!(
            "{}: {} -> {} vertices, {} triangles in {:.2} s",
            a.output.display(),
            c.positions.len(),
            p.len(),
            f.len(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
