//! `autorig rig`: mesh → (proxy of a large mesh) → main body → eigenpairs → GPS → humanoid
//! skeleton; [`skin`] then weights every vertex.

use crate::error::{Error, Result};
use crate::mesh::proxy::{self, Proxy, ProxyParams};
use crate::mesh::Mesh;
use crate::skeleton::humanoid::{self, HumanoidParams, HumanoidReport};
use crate::skeleton::Skeleton;
use crate::spectral::{eigs, gps, EigenParams};
use std::path::Path;
use std::time::Instant;

/// How joints are found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Hierarchical seeded k-means in the GPS embedding (named joints, humanoid checks).
    #[default]
    Gps,
    /// The paper's NCV baseline: k-means on high-curvature-variation vertices (unnamed joints,
    /// no humanoid checks).
    Ncv,
}

/// Parameters of [`rig`].
#[derive(Clone, Debug)]
pub struct RigParams {
    /// Joint placement method.
    pub method: Method,
    /// Segmentation parameters (GPS dimensions, ...).
    pub humanoid: HumanoidParams,
    /// Write a rig even when the humanoid checks fail (it is flagged in the report).
    pub force: bool,
    /// A given skeleton (`--skeleton FILE`: joints in the mesh's space) used instead of
    /// extracting one; the string names its source for the report.
    pub skeleton: Option<(Skeleton, String)>,
    /// Rig a simplified copy of a large mesh and carry the results back
    /// ([`crate::mesh::proxy`]); `None` rigs every vertex as it is.
    pub proxy: Option<ProxyParams>,
}

impl Default for RigParams {
    fn default() -> Self {
        RigParams {
            method: Method::default(),
            humanoid: HumanoidParams::default(),
            force: false,
            skeleton: None,
            proxy: Some(ProxyParams::default()),
        }
    }
}

/// What `autorig rig --report` writes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RigReport {
    /// The input file.
    pub path: String,
    /// Skeleton method.
    pub method: String,
    /// Vertices of the main body rigged (the proxy's when there is one), and of the whole
    /// cleaned mesh.
    pub body_vertices: usize,
    /// All cleaned vertices.
    pub vertices: usize,
    /// The humanoid checks (GPS method).
    pub humanoid: Option<HumanoidReport>,
    /// The NCV method's figures.
    pub ncv: Option<crate::skeleton::ncv_method::NcvReport>,
    /// The skinning's figures (when weights were computed).
    pub skin: Option<crate::skin::SkinReport>,
    /// The eigen-solve's figures (GPS method): residuals, Lanczos counters, factor size.
    pub eigen: Option<crate::spectral::EigenInfo>,
    /// Seconds per step.
    pub timings_s: RigTimings,
    /// The process's peak resident memory in bytes when the report was written (Linux:
    /// `VmHWM` of /proc/self/status; absent elsewhere).
    pub peak_memory_bytes: Option<u64>,
    /// What cleaning found and repaired (welds, dropped faces, reversed windings, components).
    pub clean: crate::mesh::clean::CleanReport,
    /// The simplified copy the rig was made on, when the mesh was large enough for one.
    pub proxy: Option<crate::mesh::proxy::ProxyReport>,
}

/// Seconds per step of [`rig`] (and, filled in by the CLI, of loading and export).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RigTimings {
    /// Reading and parsing the file (set by the caller; [`rig`] leaves it 0).
    pub load: f64,
    /// Cleaning and main-body extraction.
    pub clean: f64,
    /// Simplifying a large mesh to its proxy (0 when there is none).
    pub proxy: f64,
    /// L and M.
    pub operators: f64,
    /// Eigen-solve.
    pub eigs: f64,
    /// Segmentation and joints.
    pub skeleton: f64,
    /// Skinning weights (operators of the whole mesh, heat, solve).
    pub skin: f64,
    /// Building and writing the output file (set by the caller).
    pub export: f64,
    /// Wall time of the whole command, start to report (set by the caller).
    pub total: f64,
}

/// The rig of a mesh and its report.
pub struct Rigged {
    /// Joints in the mesh's space.
    pub skeleton: Skeleton,
    /// Figures and checks.
    pub report: RigReport,
    /// The main body's stage-1 segment per vertex (for previews and tests; with a proxy, each
    /// vertex takes its seed's segment, [`Proxy::labels`]; `u32::MAX` where it has none).
    pub segment: Vec<u32>,
    /// The whole cleaned mesh (what the export writes; the main body is its component 0).
    pub cleaned: crate::mesh::clean::Cleaned,
    /// The simplified copy the skeleton was made on and [`skin`] weights, if any.
    pub proxy: Option<Proxy>,
    /// The eigensolver's Cholesky analysis of the main body's L, which [`skin`] reuses when
    /// the body is the whole mesh it weights (the same pattern).
    pub symbolic: Option<crate::linalg::cholesky::Symbolic>,
}

/// Told as each stage of [`rig_with_progress`] starts, with a short human name ("eigen-solve");
/// the CLI shows it as a spinner. `()` ignores it.
pub trait Progress {
    /// A stage begins.
    fn stage(&self, name: &str);
}

impl Progress for () {
    fn stage(&self, _: &str) {}
}

/// Fewer vertices than this in the main body cannot carry a skeleton: refused before any stage.
pub const MIN_BODY_VERTICES: usize = 50;

/// Rigs `mesh` (read from `path`); the k-means steps run on `gpu` if given. Fails, naming `path`, when the humanoid checks fail and
/// `force` is off.
pub fn rig(
    path: &Path,
    mesh: &Mesh,
    p: &RigParams,
    gpu: Option<&crate::gpu::GpuContext>,
) -> Result<Rigged> {
    rig_with_progress(path, mesh, p, gpu, &())
}

/// [`rig`], telling `progress` as each stage starts.
pub fn rig_with_progress(
    path: &Path,
    mesh: &Mesh,
    p: &RigParams,
    gpu: Option<&crate::gpu::GpuContext>,
    progress: &dyn Progress,
) -> Result<Rigged> {
    progress.stage("cleaning");
    let t = Instant::now();
    let cleaned = crate::spectrum::clean_checked(path, mesh)?;
    let clean_s = t.elapsed().as_secs_f64();
    let proxy = p
        .proxy
        .as_ref()
        .filter(|pp| pp.applies(cleaned.positions.len()))
        .and_then(|pp| {
            progress.stage(&format!(
                "simplifying {} vertices to about {}",
                cleaned.positions.len(),
                pp.vertices
            ));
            proxy::build(&cleaned, pp)
        });
    let proxy_s = proxy.as_ref().map_or(0.0, |x| x.report.seconds);
    progress.stage("main body, L and M");
    let t = Instant::now();
    let work = proxy.as_ref().map_or(&cleaned, |x| &x.cleaned);
    let body = crate::spectrum::component(work, proxy.as_ref().map_or(0, |x| x.body_component));
    let (laplacian, mass, _) =
        crate::geometry::laplacian::laplacian_and_mass(&body.positions, &body.triangles);
    let operators_s = t.elapsed().as_secs_f64();
    let report = |method: String, humanoid, ncv, eigen, timings_s: RigTimings| RigReport {
        path: path.display().to_string(),
        method,
        body_vertices: body.positions.len(),
        vertices: cleaned.positions.len(),
        humanoid,
        ncv,
        skin: None,
        eigen,
        timings_s: RigTimings {
            clean: clean_s,
            proxy: proxy_s,
            operators: operators_s,
            ..timings_s
        },
        peak_memory_bytes: None,
        clean: cleaned.report.clone(),
        proxy: proxy.as_ref().map(|x| x.report.clone()),
    };
    // The stage-1 segments of the full main body, from the rigged body's.
    let full_segments = |segment: &[u32]| -> Vec<u32> {
        match &proxy {
            None => segment.to_vec(),
            Some(x) => {
                let mut of_work = vec![u32::MAX; work.positions.len()];
                for (i, &v) in body.vertices.iter().enumerate() {
                    of_work[v as usize] = segment[i];
                }
                let all = x.labels(&of_work, u32::MAX);
                (0..cleaned.positions.len())
                    .filter(|&v| cleaned.component[v] == 0)
                    .map(|v| all[v])
                    .collect()
            }
        }
    };
    if let Some((skeleton, source)) = &p.skeleton {
        let report = report(
            format!("given skeleton ({source})"),
            None,
            None,
            None,
            RigTimings::default(),
        );
        let segment = full_segments(&vec![0; body.positions.len()]);
        return Ok(Rigged {
            skeleton: skeleton.clone(),
            report,
            segment,
            cleaned,
            proxy,
            symbolic: None,
        });
    }
    if body.positions.len() < MIN_BODY_VERTICES {
        return Err(Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!(
                "the main body has {} vertices: too small to rig (at least {MIN_BODY_VERTICES} \
                 are needed to place {} joints)",
                body.positions.len(),
                crate::skeleton::ncv_method::JOINTS
            ),
        });
    }
    if p.method == Method::Ncv {
        progress.stage("NCV joints");
        let t = Instant::now();
        let (skeleton, ncv) =
            crate::skeleton::ncv_method::rig(&body.positions, &body.triangles, &laplacian);
        let report = report(
            format!(
                "ncv ({} joints, k-means on vertices above the mean NCV)",
                crate::skeleton::ncv_method::JOINTS
            ),
            None,
            Some(ncv),
            None,
            RigTimings {
                skeleton: t.elapsed().as_secs_f64(),
                ..Default::default()
            },
        );
        let segment = full_segments(&vec![0; body.positions.len()]);
        return Ok(Rigged {
            skeleton,
            report,
            segment,
            cleaned,
            proxy,
            symbolic: None,
        });
    }
    let d = p.humanoid.d.max(1);
    progress.stage(&format!(
        "eigen-solve ({d} pairs, {} vertices)",
        body.positions.len()
    ));
    let t = Instant::now();
    let e = eigs(
        &laplacian,
        &mass,
        &EigenParams {
            k: d,
            ..Default::default()
        },
    )
    .map_err(|e| Error::InvalidMesh {
        path: path.to_path_buf(),
        message: format!("the eigen-solve failed: {e}"),
    })?;
    let eigs_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let g = gps(&e, d);
    let declared_up = match mesh.source.up_axis {
        crate::mesh::UpAxis::PlusY => Some([0.0, 1.0, 0.0]),
        crate::mesh::UpAxis::Unspecified => None,
    };
    progress.stage("segmentation and joints");
    let mut h = humanoid::rig(
        &body.positions,
        &body.triangles,
        &g,
        d,
        declared_up,
        &p.humanoid,
        gpu,
    )?;
    let skeleton_s = t.elapsed().as_secs_f64();
    if let Some(x) = &proxy {
        // The report's extremities are main-body vertex ids: the full mesh's.
        for e in h.report.extremities.iter_mut() {
            let v = x.full_vertex[body.vertices[*e] as usize] as usize;
            *e = if cleaned.component.get(v) == Some(&0) {
                cleaned.component[..v].iter().filter(|&&c| c == 0).count()
            } else {
                usize::MAX
            };
        }
    }
    if h.report.confidence < 0.5 && !p.force {
        return Err(Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!(
                "not a humanoid (confidence {:.2}: {}); --force writes the rig anyway",
                h.report.confidence,
                h.report.reasons.join("; ")
            ),
        });
    }
    let report = report(
        format!(
            "gps (d = {d}, hierarchical seeded k-means on {})",
            gpu.filter(|g| g.healthy())
                .map_or("the CPU".to_string(), |g| g.info.name.clone())
        ),
        Some(h.report),
        None,
        Some(e.info.clone()),
        RigTimings {
            eigs: eigs_s,
            skeleton: skeleton_s,
            ..Default::default()
        },
    );
    let segment = full_segments(&h.segment);
    Ok(Rigged {
        skeleton: h.skeleton,
        report,
        segment,
        cleaned,
        proxy,
        symbolic: e.symbolic,
    })
}

/// The process's peak resident memory (bytes), where the OS tells it (Linux `VmHWM`).
pub fn peak_memory_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Bone-heat weights for the rig's skeleton on the whole cleaned mesh (every component, not
/// only the main body): solved there, or on the proxy (every component of it) and
/// interpolated onto every vertex ([`Proxy::weights`]); the report gains the skinning figures.
pub fn skin(
    r: &mut Rigged,
    p: &crate::skin::SkinParams,
    gpu: Option<&crate::gpu::GpuContext>,
) -> Result<crate::skin::Skinning> {
    let t = Instant::now();
    let c = r.proxy.as_ref().map_or(&r.cleaned, |x| &x.cleaned);
    let (l, mass, _) = crate::geometry::laplacian::laplacian_and_mass(&c.positions, &c.triangles);
    let mesh = crate::skin::SkinMesh {
        positions: &c.positions,
        triangles: &c.triangles,
        laplacian: &l,
        mass: &mass,
        component: &c.component,
        symbolic: r.symbolic.as_ref(),
    };
    let mut s = crate::skin::bone_heat(&mesh, &r.skeleton, p, gpu)?;
    if let Some(x) = &r.proxy {
        let t = Instant::now();
        s.weights = x.weights(&r.cleaned, &s.weights, p.max_influences);
        s.report.proxy_vertices = Some(s.report.vertices);
        s.report.vertices = s.weights.len();
        s.report.timings_s.transfer = t.elapsed().as_secs_f64();
    }
    r.report.timings_s.skin = t.elapsed().as_secs_f64();
    r.report.skin = Some(s.report.clone());
    Ok(s)
}

/// A finished rig: the cleaned mesh, its skeleton and its skinning weights — what
/// [`crate::rig()`] returns and [`Rig::glb`] writes.
#[derive(Clone, Debug)]
pub struct Rig {
    /// #V × 3 positions of the cleaned mesh (the file's units and axes).
    pub positions: Vec<[f32; 3]>,
    /// #F × 3 vertex indices into `positions`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The joints, parents first, positions in the mesh's space.
    pub skeleton: Skeleton,
    /// Per vertex of `positions`: up to 4 (joint index into `skeleton.joints`, weight) pairs
    /// summing to 1.
    pub weights: crate::skin::VertexWeights,
    /// Checks, confidence, counts and seconds per stage (what `rig --report` writes).
    pub report: RigReport,
}

impl Rig {
    /// The rig as a binary glTF 2.0 (`.glb`): the mesh skinned to a node tree of the joints,
    /// named by `names` (VRM's by default in the CLI).
    pub fn glb(&self, names: crate::export::Names) -> Vec<u8> {
        crate::export::glb(
            &self.positions,
            &self.triangles,
            &self.skeleton,
            Some(&self.weights),
            names,
        )
    }

    /// A preview picture of the rig (see [`crate::preview`]), drawn on the CPU.
    pub fn preview(&self, p: &crate::preview::PreviewParams) -> Result<crate::preview::Image> {
        crate::preview::render(
            &self.positions,
            &self.triangles,
            &self.skeleton,
            Some(&self.weights),
            p,
            None,
        )
    }
}

/// Rigs a loaded mesh on the CPU: cleaning, operators, eigenpairs, GPS, the humanoid skeleton
/// and bone-heat skinning (the stages of [`rig`] then [`skin`], which take a GPU context when
/// one is wanted); a mesh of more than twice `p.proxy`'s vertices is rigged on a simplified
/// copy and its weights interpolated back ([`crate::mesh::proxy`]). Errors name `mesh.source.path`; a mesh that does not look like a standing
/// humanoid is refused unless `p.force`.
///
/// ```no_run
/// let mesh = autorig::Mesh::load("tests/data/CesiumMan.glb")?;
/// let rig = autorig::rig(&mesh, &autorig::RigParams::default())?;
/// for j in &rig.skeleton.joints {
///     println!("{} at {:?}", j.name, j.position);
/// }
/// std::fs::write("rigged.glb", rig.glb(autorig::export::Names::Vrm))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn rig_mesh(mesh: &Mesh, p: &RigParams) -> Result<Rig> {
    let path = mesh.source.path.clone();
    let mut r = rig(&path, mesh, p, None)?;
    let s = skin(&mut r, &crate::skin::SkinParams::default(), None)?;
    Ok(Rig {
        positions: r.cleaned.positions,
        triangles: r.cleaned.triangles,
        skeleton: r.skeleton,
        weights: s.weights,
        report: r.report,
    })
}
