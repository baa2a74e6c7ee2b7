//! `autorig spectrum`: the smallest eigenpairs of the cleaned mesh's main body.

use crate::error::{Error, Result};
use crate::geometry::laplacian_and_mass;
use crate::mesh::{clean::Cleaned, Mesh};
use crate::spectral::{eigs, EigenInfo, EigenParams};
use std::fmt;
use std::path::Path;
use std::time::Instant;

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
    let (laplacian, mass, _) = laplacian_and_mass(&body.positions, &body.triangles);
    Ok(MainBody {
        cleaned,
        body,
        laplacian,
        mass,
        clean_s,
        operators_s: t.elapsed().as_secs_f64(),
    })
}

/// Cleans `mesh` (read from `path`); fails with a message naming `path` when cleaning leaves no
/// faces.
pub fn clean_checked(path: &Path, mesh: &Mesh) -> Result<Cleaned> {
    let cleaned = crate::mesh::clean::clean(mesh);
    if cleaned.triangles.is_empty() {
        return Err(Error::InvalidMesh {
            path: path.to_path_buf(),
            message: "no faces left after dropping degenerate ones".into(),
        });
    }
    Ok(cleaned)
}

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
/// With `gpu`, the device eigensolver ([`crate::spectral::gpu::eigs_gpu`]) is used.
pub fn spectrum(
    path: &Path,
    mesh: &Mesh,
    load: f64,
    params: &EigenParams,
    gpu: Option<&crate::gpu::GpuContext>,
) -> Result<SpectrumReport> {
    let MainBody {
        cleaned,
        body,
        laplacian: l,
        mass: m,
        clean_s: clean,
        operators_s: operators,
    } = main_body(path, mesh)?;
    let e = crate::gpu::with_fallback(
        gpu,
        "the eigen-solve",
        |g| crate::spectral::gpu::eigs_gpu(g, &l, &m, params),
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
