//! The command line: the global flags, one module per command (its clap arguments, its work,
//! its printing) and the concerns they share (loading with notices, output guarding, the
//! spinner, stdout).

mod animate;
mod args;
mod batch;
mod bench;
mod dims;
mod emit;
mod eval;
mod guard;
mod info;
mod load;
mod operators;
mod preview;
mod refine;
mod rig;
mod spectrum;
mod spinner;

use anyhow::Result;
use autorig::pipeline::BackendChoice;
use clap::{Parser, Subcommand};

/// Automatic rigging of humanoid meshes.
#[derive(Parser)]
#[command(version, about)]
pub struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

/// The flags every command takes.
#[derive(clap::Args)]
pub struct Global {
    /// Compute backend: auto = a hardware GPU adapter if there is one, else the CPU path (a
    /// software adapter such as llvmpipe only with gpu); the notice says which and why.
    #[arg(long, global = true, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// No progress output or notices on stderr.
    #[arg(long, short, global = true)]
    quiet: bool,
    /// Refuse meshes with more vertices than this (a rig needs about 1.5 KiB of memory per
    /// vertex: the default, 16M, is about 24 GiB). Accepts 100k, 2m, ...
    #[arg(long, global = true, value_parser = args::parse_count, default_value = "16m")]
    max_vertices: usize,
}

#[derive(Subcommand)]
enum Command {
    /// Counts before and after cleaning, components, boundary and non-manifold edges, bounding
    /// box, operator facts and time per step.
    Info(info::Args),
    /// The smallest non-zero eigenpairs of L φ = λ M φ on the mesh's main body: eigenvalues,
    /// relative residuals ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖), iterations and time per step.
    Spectrum(spectrum::Args),
    /// The paper's GPS dimension study: k-means segmentations of the main body for d = 1..=D
    /// GPS dimensions, each compared with d = D (area agreement, segment-centroid RMSE).
    Dims(dims::Args),
    /// Write the main body's operators as numpy `.npy` files for other tools: positions (V×3 f32),
    /// triangles (F×3 u32), L in CSR (L_indptr, L_indices u32; L_data f64) and M (V f64).
    Operators(operators::Args),
    /// Rig a humanoid mesh: a named skeleton inside the body and bone-heat skinning weights,
    /// written as a skinned glTF (.glb), or the skeleton alone as JSON. Refuses non-humanoid
    /// input unless --force.
    Rig(rig::Args),
    /// Retarget a BVH motion-capture clip onto a rigged .glb (CMU and Mixamo joint names, or a
    /// --map file) and write it with the clip as a glTF animation.
    Animate(animate::Args),
    /// Render a rig (a skinned .glb/.gltf, or a rig .json with its mesh) as a preview PNG: front
    /// and side views coloured by body part, the skeleton with its joint names, a legend.
    Preview(preview::Args),
    /// Score a skeleton against a reference rig: CD-J2J, CD-J2B, CD-B2B (RigNet, divided by the
    /// reference's bounding-box maximum dimension), per-named-joint error, joints inside.
    Eval(eval::Args),
    /// Make a larger test mesh: clean MESH, then bisect its longest edges until it has exactly
    /// N vertices (conforming, angles bounded), and write it as binary PLY.
    Refine(refine::Args),
    /// Time the whole rig (load, clean, operators, eigen-solve, segmentation and skeleton,
    /// skinning, export) on a real scan refined to each size, one child process per size and
    /// backend (--backend cpu, gpu or both; auto = cpu); prints per-stage seconds, peak memory,
    /// residuals and iterations, and how the total grows with the size
    Bench(bench::Args),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    let g = &cli.global;
    match &cli.command {
        Command::Info(a) => info::run(g, a),
        Command::Spectrum(a) => spectrum::run(g, a),
        Command::Dims(a) => dims::run(g, a),
        Command::Operators(a) => operators::run(g, a),
        Command::Rig(a) => rig::run(g, a),
        Command::Animate(a) => animate::run(g, a),
        Command::Preview(a) => preview::run(g, a),
        Command::Eval(a) => eval::run(a),
        Command::Refine(a) => refine::run(g, a),
        Command::Bench(a) => bench::run_command(g, a),
    }
}
