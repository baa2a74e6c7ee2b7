//! `autorig dims`: the paper's GPS dimension study ([`autorig::segment::dims`]).

use anyhow::Result;

/// `autorig dims`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file.
    mesh: std::path::PathBuf,
    /// Largest dimension (the reference).
    #[arg(long, default_value_t = 20)]
    max_d: usize,
    /// Segments per clustering (6: head, torso, two arms, two legs).
    #[arg(long, default_value_t = 6)]
    clusters: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// `autorig dims`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    let mesh = super::load::load(g, &a.mesh)?;
    if a.max_d < 1 || a.clusters < 1 {
        return Err(autorig::Error::argument("--max-d and --clusters must be ≥ 1").into());
    }
    let report = autorig::segment::dims::dimension_study(&a.mesh, &mesh, a.max_d, a.clusters)?;
    super::emit::emit_report(&report, a.json)
}
