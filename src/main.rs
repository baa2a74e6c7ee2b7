//! The `autorig` command line: parse, run, map the error to an exit code.

use anyhow::Result;
use autorig::pipeline::{select_backend, Backend, BackendChoice};
use autorig::Mesh;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Instant;

/// Automatic rigging of humanoid meshes.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    /// Compute backend: auto = GPU if an adapter exists, else CPU with a notice.
    #[arg(long, global = true, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// No progress output or notices on stderr.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Counts before and after cleaning, components, boundary and non-manifold edges, bounding
    /// box, operator facts and time per step.
    Info {
        /// Mesh file (.obj .gltf .glb .ply .stl).
        mesh: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn backend(cli: &Cli) -> Result<Backend> {
    let backend = select_backend(cli.backend)?;
    if let (Some(n), false) = (&backend.notice, cli.quiet) {
        eprintln!("notice: {n}");
    }
    Ok(backend)
}

fn run(cli: Cli) -> Result<()> {
    match &cli.command {
        Command::Info { mesh: path, json } => {
            let t = Instant::now();
            let mesh = Mesh::load(path)?;
            let load = t.elapsed().as_secs_f64();
            let backend = backend(&cli)?;
            let report = autorig::info::info(path, &mesh, load, backend.gpu.as_ref())?;
            if *json {
                emit(&format!("{}\n", serde_json::to_string_pretty(&report)?))?;
            } else {
                emit(&report.to_string())?;
            }
        }
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`autorig info x | head`) ends output quietly.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        let code = e
            .downcast_ref::<autorig::Error>()
            .map_or(1, autorig::Error::exit_code);
        eprintln!("error: {e}");
        std::process::exit(code);
    }
}
