//! `autorig spectrum`: the smallest eigenpairs of the cleaned mesh's main body.

use autorig::geometry::{main_body, MainBody};
use autorig::mesh::Mesh;
use autorig::spectral::{eigs, EigenInfo, EigenParams};
use autorig::{Error, Result};
use std::fmt;
use std::path::Path;

/// What `autorig spectrum` reports (its `--json` output).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SpectrumReport {
    /// The file.
    pub path: String,
    /// Vertices after cleaning.
    pub vertices: usize,
    /// Components after cleaning.
    pub components: usize,
    /// Vertices of the embedded main body (component 0).
    pub embedded_vertices: usize,
    /// Vertices in the other components, which are not embedded.
    pub other_vertices: usize,
    /// Non-zero eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// Solver facts (residuals, iterations, shift, timings).
    pub solver: EigenInfo,
    /// Zero eigenvalues of the main body (1: it is connected).
    pub zero_modes: usize,
    /// Seconds per step.
    pub timings_s: SpectrumTimings,
}

/// Seconds per step.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SpectrumTimings {
    /// Load.
    pub load: f64,
    /// Clean and extract the main body.
    pub clean: f64,
    /// L and M.
    pub operators: f64,
    /// Factorisation.
    pub factor: f64,
    /// Lanczos.
    pub iterate: f64,
    /// Host refinement (GPU path).
    pub refine: f64,
}

/// Computes the spectrum of `mesh`'s main body (loaded from `path` in `load` seconds) with the
/// solver parameters `params`.
/// With `gpu`, the device eigensolver ([`autorig::spectral::gpu::eigs_gpu`]) is used.
pub fn spectrum(
    path: &Path,
    mesh: &Mesh,
    load: f64,
    params: &EigenParams,
    gpu: Option<&autorig::gpu::GpuContext>,
) -> Result<SpectrumReport> {
    let MainBody {
        cleaned,
        body,
        laplacian: l,
        mass: m,
        clean_s: clean,
        operators_s: operators,
    } = main_body(path, mesh)?;
    let e = autorig::gpu::with_fallback(
        gpu,
        "the eigen-solve",
        |g| autorig::spectral::gpu::eigs_gpu(g, &l, &m, params),
        || {
            eigs(&l, &m, params).map_err(|e| Error::InvalidMesh {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        },
    )?;
    Ok(SpectrumReport {
        path: path.display().to_string(),
        vertices: cleaned.positions.len(),
        components: cleaned.report.after.components,
        embedded_vertices: body.positions.len(),
        other_vertices: cleaned.positions.len() - body.positions.len(),
        eigenvalues: e.values,
        zero_modes: e.zero_modes,
        timings_s: SpectrumTimings {
            load,
            clean,
            operators,
            factor: e.info.factor_s,
            iterate: e.info.iterate_s,
            refine: e.info.refine_s,
        },
        solver: e.info,
    })
}

impl fmt::Display for SpectrumReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.path)?;
        writeln!(
            f,
            "  body        {} of {} vertices embedded (component 0 of {}); {} vertices in other components not embedded",
            self.embedded_vertices, self.vertices, self.components, self.other_vertices
        )?;
        if self.solver.factor_nnz > 0 {
            writeln!(
                f,
                "  solver      {} (shift ε = {:.3e}, AMD ordering, factor nnz {})",
                self.solver.method, self.solver.shift, self.solver.factor_nnz
            )?;
        } else {
            writeln!(f, "  solver      {}", self.solver.method)?;
        }
        let l = &self.solver.lanczos;
        writeln!(
            f,
            "  iterations  {} operator applications in {} passes (block {}), {} restarts, converged: {}, orthogonality loss {:.1e}",
            l.applications, l.passes, l.block, l.restarts, l.converged, l.orthogonality_loss
        )?;
        writeln!(f, "  zero modes  {}", self.zero_modes)?;
        writeln!(f, "     i  eigenvalue         rel. residual")?;
        for (i, (v, r)) in self
            .eigenvalues
            .iter()
            .zip(&self.solver.residuals)
            .enumerate()
        {
            writeln!(f, "  {:>4}  {:<17.10e}  {:.2e}", i + 1, v, r)?;
        }
        let t = &self.timings_s;
        writeln!(
            f,
            "  time        load {:.3} s, clean {:.3} s, L+M {:.3} s, factor {:.3} s, Lanczos {:.3} s, refine {:.3} s",
            t.load, t.clean, t.operators, t.factor, t.iterate, t.refine
        )?;
        if self.solver.factor_nnz > 0 {
            // CPU path only: a device backend's queued work is timed where it is read back.
            writeln!(
                f,
                "  Lanczos     operator {:.3} s, orthogonalisation {:.3} s, restarts {:.3} s",
                l.apply_s, l.orthogonalize_s, l.restart_s
            )?;
        }
        Ok(())
    }
}

/// `autorig spectrum`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file.
    mesh: std::path::PathBuf,
    /// Number of non-zero eigenpairs.
    #[arg(short, long, default_value_t = 20)]
    k: usize,
    /// Vectors solved together per pass over the Cholesky factor (block Lanczos), each on
    /// its own thread (CPU path).
    #[arg(long, default_value_t = 2)]
    block: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// `autorig spectrum`.
pub fn run(g: &super::Global, a: &Args) -> anyhow::Result<()> {
    let (mesh, load) = super::load::load_timed(g, &a.mesh)?;
    // The GPU eigensolver runs when asked for; `auto` keeps the CPU path, which is faster on
    // every machine measured so far (see BENCHMARKS.md).
    let backend = if g.backend == autorig::pipeline::BackendChoice::Gpu {
        Some(super::load::backend(g)?)
    } else {
        None
    };
    let params = EigenParams {
        k: a.k,
        block: a.block.max(1),
        ..Default::default()
    };
    let gpu = backend.as_ref().and_then(|b| b.gpu.as_ref());
    let report = spectrum(&a.mesh, &mesh, load, &params, gpu)?;
    super::emit::emit_report(&report, a.json)
}
