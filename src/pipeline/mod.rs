//! The rig: the stage chain from a loaded mesh to a skeleton and skinning weights, and the
//! backend it runs on ([`backend`]).
//!
//! [`rig`] is the whole chain, one call per stage, each returning the plain value the next
//! takes: clean → working copy (the proxy of a large mesh) → main body and its operators →
//! joints (a given skeleton, the NCV baseline, or the GPS method: eigen-solve, embedding,
//! humanoid skeleton) → bone-heat weights of every vertex. Export, previews and motion take the
//! [`Rig`] it returns.

pub mod backend;

pub use backend::{select_backend, Backend, BackendChoice};

use crate::error::{Error, Result};
use crate::geometry::NearestGrid;
use crate::gpu::GpuContext;
use crate::linalg::{cholesky::Symbolic, Csr};
use crate::mesh::body::{clean_checked, component, Submesh};
use crate::mesh::clean::Cleaned;
use crate::mesh::envelope::{self, EnvelopeParams, EnvelopeReport};
use crate::mesh::proxy::{self, Proxy, ProxyParams};
use crate::mesh::Mesh;
use crate::skeleton::humanoid::{self, HumanoidParams, HumanoidReport};
use crate::skeleton::Skeleton;
use crate::skin::{SkinParams, Skinning, VertexWeights};
use crate::spectral::{eigs, gps, EigenInfo, EigenParams};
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

/// Parameters of [`rig`]: everything the command line sets.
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
    /// Bone-heat skinning of every vertex; `None` finds the skeleton only.
    pub skin: Option<SkinParams>,
    /// With a GPU context: the eigen-solve on the device too ([`crate::spectral::gpu`]), as
    /// `--backend gpu` asks. Off by default: `--backend auto` keeps it on the CPU until a
    /// real GPU has been measured against the CPU path.
    pub device_eigen: bool,
}

impl Default for RigParams {
    fn default() -> Self {
        RigParams {
            method: Method::default(),
            humanoid: HumanoidParams::default(),
            force: false,
            skeleton: None,
            proxy: Some(ProxyParams::default()),
            skin: Some(SkinParams::default()),
            device_eigen: false,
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
    /// The envelope of all parts, when the joints were found on it (a character of separate
    /// parts whose largest one failed the humanoid checks).
    pub envelope: Option<EnvelopeReport>,
    /// Each surface the joints were looked for on, when there was more than one.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub surfaces: Vec<Candidate>,
    /// What the user should know although the rig was written (an eigen-solve that stopped
    /// short of its tolerance, say).
    pub warnings: Vec<String>,
    /// The device's part, when the rig was given a GPU context.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<DeviceReport>,
}

/// The device's part in a rig ([`RigReport::device`]): each compute stage with the backend
/// it ran on and its device traffic ([`crate::gpu::Traffic`]), and the modelled floor of the
/// device time.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceReport {
    /// The adapter's name.
    pub adapter: String,
    /// wgpu's device type (`DiscreteGpu`, `IntegratedGpu`, `Cpu` for a software adapter, …).
    pub device_type: String,
    /// The compute stages in the order they ran; `backend` "cpu" for those without a device
    /// twin in the rig yet and for fallbacks.
    pub stages: Vec<crate::gpu::StageUse>,
    /// The stages' traffic summed.
    pub total: crate::gpu::Traffic,
    /// A model, not a measurement: `total.bytes_moved` at an H100's memory bandwidth
    /// ([`crate::gpu::H100_BYTES_PER_S`]), the least time the device stages could take there.
    pub modelled_h100_floor_s: f64,
    /// The bytes of the positions, triangles, L and M of every mesh whose operators the run
    /// assembled ([`crate::gpu::operator_bytes`]): the body's, and the skinned mesh's where it
    /// is another.
    pub input_bytes: u64,
    /// `total.upload_bytes / input_bytes`.
    pub upload_ratio: f64,
}

impl DeviceReport {
    /// The report of `g`'s stage log (taken).
    fn take(g: &GpuContext) -> DeviceReport {
        let stages = g.take_stage_uses();
        let mut total = crate::gpu::Traffic::default();
        for s in &stages {
            total += s.traffic;
        }
        let input_bytes = g.take_input();
        DeviceReport {
            adapter: g.info.name.clone(),
            device_type: format!("{:?}", g.info.device_type),
            stages,
            modelled_h100_floor_s: total.bytes_moved as f64 / crate::gpu::H100_BYTES_PER_S,
            upload_ratio: total.upload_bytes as f64 / input_bytes.max(1) as f64,
            input_bytes,
            total,
        }
    }
}

/// Seconds per step of [`rig`] (and, filled in by the caller, of loading and export).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RigTimings {
    /// Reading and parsing the file (set by the caller; [`rig`] leaves it 0).
    pub load: f64,
    /// Cleaning and main-body extraction.
    pub clean: f64,
    /// Simplifying a large mesh to its proxy (0 when there is none).
    pub proxy: f64,
    /// L and M (with the envelope's construction when the joints are found on one).
    pub operators: f64,
    /// The surface tried first when the joints were then found on another (its L, M,
    /// eigen-solve and skeleton).
    pub surfaces: f64,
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

/// Told as each stage of [`rig`] starts, with a short human name ("eigen-solve"); the CLI
/// shows it as a spinner. `()` ignores it.
pub trait Progress {
    /// A stage begins.
    fn stage(&self, name: &str);
}

impl Progress for () {
    fn stage(&self, _: &str) {}
}

/// Fewer vertices than this in the main body cannot carry a skeleton: refused before any stage.
pub const MIN_BODY_VERTICES: usize = 50;

/// A finished rig: the cleaned mesh, its skeleton, its skinning weights and the report — what
/// [`rig`] returns and [`Rig::glb`] writes.
pub struct Rig {
    /// Joints in the mesh's space, parents first.
    pub skeleton: Skeleton,
    /// The skinning: per vertex of `cleaned`, up to `max_influences` (joint index into
    /// `skeleton.joints`, weight) pairs summing to 1, its figures, and the system solved when
    /// [`SkinParams::keep_system`] asked for it; `None` when [`RigParams::skin`] was `None`.
    pub skinning: Option<Skinning>,
    /// Checks, confidence, counts and seconds per stage (what `rig --report` writes).
    pub report: RigReport,
    /// The main body's stage-1 segment per vertex (for previews and tests; with a proxy, each
    /// vertex takes its seed's segment, [`Proxy::labels`]; `u32::MAX` where it has none).
    pub segment: Vec<u32>,
    /// The whole cleaned mesh (what the export writes; the main body is its component 0).
    pub cleaned: Cleaned,
    /// The simplified copy the skeleton was made on and the weights solved on, if any.
    pub proxy: Option<Proxy>,
    /// The eigensolver's Cholesky analysis of the main body's L, which the skinning reuses when
    /// the body is the whole mesh it weights (the same pattern).
    symbolic: Option<Symbolic>,
    /// The main body's L and M when the body is the whole working mesh (one component): the
    /// skinning's operators, assembled once.
    body_operators: Option<(Csr, Vec<f64>)>,
    /// Per source part, the joint the file holds it on ([`crate::mesh::Part::held_by`]).
    held: Vec<Option<String>>,
}

/// Rigs `mesh`: cleaning, the working copy of a large mesh, the main body's operators, the
/// joints and, when `p.skin` asks for them, the weights of every vertex. Compute stages run on
/// `gpu` when one is given ([`select_backend`] chooses it; each stage falls back to its CPU twin
/// on a GPU fault, see [`crate::gpu::with_fallback`]); `progress` is told as each stage starts. Errors name
/// `mesh.source.path`; a mesh that does not look like a standing humanoid is refused unless
/// `p.force`.
///
/// ```no_run
/// let mesh = autorig::Mesh::load("tests/data/CesiumMan.glb")?;
/// let rig = autorig::rig(&mesh, &autorig::RigParams::default(), None, &())?;
/// for j in &rig.skeleton.joints {
///     println!("{} at {:?}", j.name, j.position);
/// }
/// std::fs::write("rigged.glb", rig.glb(autorig::export::Names::Vrm))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn rig(
    mesh: &Mesh,
    p: &RigParams,
    gpu: Option<&GpuContext>,
    progress: &dyn Progress,
) -> Result<Rig> {
    let path = mesh.source.path.as_path();
    let (cleaned, clean_s) = clean(path, mesh, progress)?;
    let proxy = working_copy(&cleaned, p.proxy.as_ref(), progress);
    let body = crate::gpu::cpu_stage(gpu, OPERATORS_STAGE, || {
        main_body(&cleaned, proxy.as_ref(), progress)
    });
    count_input(gpu, &body);
    let (body, joints) = body_and_joints(path, mesh, &cleaned, body, p, gpu, progress)?;
    let mut rig = assemble(mesh, cleaned, clean_s, proxy, body, joints);
    if let Some(sp) = &p.skin {
        progress.stage("skinning (bone heat)");
        rig.skin(sp, gpu)?;
    }
    rig.report.device = gpu.map(DeviceReport::take);
    Ok(rig)
}

/// The device report's name for the host's assembly of L and M (the main body's, and the
/// envelope's when it is tried).
const OPERATORS_STAGE: &str = "operators (L, M)";

/// Cleans `mesh`; fails when nothing is left. Returns the seconds it took.
fn clean(path: &Path, mesh: &Mesh, progress: &dyn Progress) -> Result<(Cleaned, f64)> {
    progress.stage("cleaning");
    let t = Instant::now();
    let cleaned = clean_checked(path, mesh)?;
    Ok((cleaned, t.elapsed().as_secs_f64()))
}

/// The simplified copy of a mesh large enough for `p` to apply to ([`proxy::build`]).
fn working_copy(
    cleaned: &Cleaned,
    p: Option<&ProxyParams>,
    progress: &dyn Progress,
) -> Option<Proxy> {
    p.filter(|pp| pp.applies(cleaned.positions.len()))
        .and_then(|pp| {
            progress.stage(&format!(
                "simplifying {} vertices to about {}",
                cleaned.positions.len(),
                pp.vertices
            ));
            proxy::build(cleaned, pp)
        })
}

/// The surface the joints are found on — the main body of the working mesh, or the envelope of
/// all its parts — with its cotangent Laplacian and lumped mass.
struct Body {
    /// The body as its own mesh, with its vertices' ids in the working mesh (none for an
    /// envelope, whose vertices are not the mesh's).
    mesh: Submesh,
    /// The envelope's figures when the body is one ([`crate::mesh::envelope`]).
    envelope: Option<EnvelopeReport>,
    /// A low-poly body refined for the analysis ([`LOW_POLY_VERTICES`]): its vertex count
    /// before, whose vertices are the refined mesh's first ones (`mesh.vertices` lists only
    /// those).
    refined: Option<usize>,
    laplacian: Csr,
    mass: Vec<f64>,
    /// Seconds to extract the body and assemble L and M.
    seconds: f64,
}

/// Counts `body`'s operator inputs on `gpu` ([`DeviceReport::input_bytes`]).
fn count_input(gpu: Option<&GpuContext>, body: &Body) {
    if let Some(g) = gpu {
        g.add_input(crate::gpu::operator_bytes(
            body.mesh.positions.len(),
            body.mesh.triangles.len(),
            body.laplacian.nnz(),
        ));
    }
}

/// The working mesh's main body (the proxy's component that holds the full main body's seeds,
/// or the cleaned mesh's component 0) and its L and M.
fn main_body(cleaned: &Cleaned, proxy: Option<&Proxy>, progress: &dyn Progress) -> Body {
    progress.stage("main body, L and M");
    let t = Instant::now();
    let work = proxy.map_or(cleaned, |x| &x.cleaned);
    let mut mesh = component(work, proxy.map_or(0, |x| x.body_component));
    let original = mesh.positions.len();
    let refined = (original < LOW_POLY_VERTICES).then(|| {
        let (positions, triangles) =
            crate::mesh::refine::refine_to(&mesh.positions, &mesh.triangles, LOW_POLY_TARGET);
        (mesh.positions, mesh.triangles) = (positions, triangles);
        original
    });
    let (laplacian, mass, _) =
        crate::geometry::laplacian::laplacian_and_mass(&mesh.positions, &mesh.triangles);
    Body {
        mesh,
        envelope: None,
        refined,
        laplacian,
        mass,
        seconds: t.elapsed().as_secs_f64(),
    }
}

/// A main body of fewer vertices is refined to [`LOW_POLY_TARGET`] by longest-edge bisection
/// for the analysis ([`crate::mesh::refine`]): a low-poly figure's thin limbs have too few
/// vertices to be split into three parts each. The output keeps the original vertices.
pub const LOW_POLY_VERTICES: usize = 2_000;

/// The vertex count a low-poly body is refined to.
pub const LOW_POLY_TARGET: usize = 8_000;

/// Whether a cleaned mesh is made of separate parts that matter: more than one component, the
/// others holding at least [`PARTS_SHARE`] of the vertices (scan dust and eyelashes do not).
fn has_parts(cleaned: &Cleaned) -> bool {
    let others = cleaned.component.iter().filter(|&&c| c != 0).count();
    others as f64 >= PARTS_SHARE * cleaned.positions.len() as f64 && others > 0
}

/// The share of vertices outside the largest component above which a mesh counts as made of
/// parts (`has_parts`).
pub const PARTS_SHARE: f64 = 0.02;

/// The envelope of every part of the cleaned mesh as the body ([`crate::mesh::envelope`]),
/// with its L and M; `None` when there is no envelope to build.
fn envelope_body(cleaned: &Cleaned, progress: &dyn Progress) -> Option<Body> {
    progress.stage("envelope of the parts, L and M");
    let t = Instant::now();
    let e = envelope::build(
        &cleaned.positions,
        &cleaned.triangles,
        &EnvelopeParams::default(),
    )?;
    let (laplacian, mass, _) =
        crate::geometry::laplacian::laplacian_and_mass(&e.positions, &e.triangles);
    Some(Body {
        mesh: Submesh {
            positions: e.positions,
            triangles: e.triangles,
            vertices: Vec::new(),
        },
        envelope: Some(e.report),
        refined: None,
        laplacian,
        mass,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// The joints on the main body; for a character of several parts whose main body fails (the
/// humanoid checks, or too small to rig), also on the envelope of all its parts, keeping the
/// more confident of the two. A result below [`humanoid::MIN_CONFIDENCE`] is refused unless
/// `p.force`. The report lists each surface tried.
fn body_and_joints(
    path: &Path,
    mesh: &Mesh,
    cleaned: &Cleaned,
    body: Body,
    p: &RigParams,
    gpu: Option<&GpuContext>,
    progress: &dyn Progress,
) -> Result<(Body, Joints)> {
    let mut first = joints(path, mesh, &body, p, gpu, progress);
    if let Err(e @ Error::Gpu(_)) = first {
        // A device fault under --backend gpu (strict) fails the run: it is not a reason to try
        // the envelope, which would then run on the CPU and hide the fault.
        return Err(e);
    }
    let parts = has_parts(cleaned);
    let share = extent(&body.mesh.positions) / extent(&cleaned.positions).max(f64::MIN_POSITIVE);
    if let Some(h) = first.as_mut().ok().and_then(|j| j.humanoid.as_mut()) {
        // Only a character of parts has fragments: scan dust far from the body does not make
        // the body one.
        if parts && share < MIN_EXTENT_SHARE {
            // A structural doubt: it comes off the confidence a refusal looks at.
            h.lower_structural(0.6);
            h.reasons.push(format!(
                "the largest part spans {:.0}% of the character's extent (a fragment of a \
                 character made of parts)",
                100.0 * share
            ));
        }
    }
    let confidence = |j: &Joints| j.humanoid.as_ref().map_or(1.0, |h| h.confidence);
    let weak = first
        .as_ref()
        .map_or(true, |j| confidence(j) < humanoid::MIN_CONFIDENCE);
    let mut tried = vec![Candidate::of("main body", &body, &first)];
    let mut best = (body, first);
    if weak && p.skeleton.is_none() && p.method == Method::Gps && parts {
        if let Some(env) =
            crate::gpu::cpu_stage(gpu, OPERATORS_STAGE, || envelope_body(cleaned, progress))
        {
            count_input(gpu, &env);
            let second = joints(path, mesh, &env, p, gpu, progress);
            tried.push(Candidate::of("envelope of all parts", &env, &second));
            let better = match (&best.1, &second) {
                (Err(_), Ok(_)) => true,
                // The more confident; at equal confidence (both 0, say) the one with less
                // doubt about the body itself.
                (Ok(a), Ok(b)) => {
                    let structural = |j: &Joints| {
                        j.humanoid
                            .as_ref()
                            .map_or(1.0, HumanoidReport::structural_confidence)
                    };
                    (confidence(b), structural(b)) > (confidence(a), structural(a))
                }
                _ => false,
            };
            if better {
                let spent =
                    best.0.seconds + best.1.as_ref().map_or(0.0, |j| j.eigs_s + j.skeleton_s);
                best = (
                    env,
                    second.map(|j| Joints {
                        surfaces_s: spent,
                        ..j
                    }),
                );
            }
        }
    }
    let (body, joints) = best;
    let mut joints = joints?;
    if parts && p.skeleton.is_none() {
        // Joints found on the envelope (or on one part) may sit in the volume the parts enclose
        // but outside every part (between the legs under a skirt): moved into the nearest part.
        let moved = humanoid::move_inside_parts(
            &mut joints.skeleton.joints,
            &cleaned.positions,
            &cleaned.triangles,
            &cleaned.component,
        );
        if let Some(h) = joints.humanoid.as_mut() {
            for m in moved {
                if !h.moved_inside.contains(&m) {
                    h.moved_inside.push(m);
                }
            }
        }
    }
    if let Some(h) = joints.humanoid.as_ref() {
        if h.structural_confidence() < humanoid::MIN_CONFIDENCE && !p.force {
            return Err(Error::InvalidMesh {
                path: path.to_path_buf(),
                // Rounded down, so a refusal never reads 0.50 (the threshold).
                message: format!(
                    "not a humanoid (confidence {:.2}: {}); --force writes the rig anyway",
                    (h.structural_confidence() * 100.0).floor() / 100.0,
                    h.reasons.join("; ")
                ),
            });
        }
    }
    if tried.len() > 1 {
        joints.surfaces = tried;
    }
    Ok((body, joints))
}

/// When the mesh has parts (`has_parts`), a main body whose bounding-box diagonal is below
/// this share of the whole mesh's is a fragment (a limb, a head, a torso shell): its rig loses
/// 0.6 of its confidence, so the envelope is tried.
pub const MIN_EXTENT_SHARE: f64 = 0.9;

/// The diagonal of the bounding box of `positions`.
fn extent(positions: &[[f32; 3]]) -> f64 {
    let (lo, hi) = crate::mesh::bounding_box(positions);
    (0..3)
        .map(|k| f64::from(hi[k] - lo[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// One surface the joints were looked for on (the report's `surfaces`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Candidate {
    /// "main body" or "envelope of all parts".
    pub surface: String,
    /// Its vertices.
    pub vertices: usize,
    /// The humanoid confidence found there, when the joint stage ran to the end.
    pub confidence: Option<f64>,
    /// Why the joint stage failed there, when it did.
    pub error: Option<String>,
}

impl Candidate {
    fn of(surface: &str, body: &Body, joints: &Result<Joints>) -> Candidate {
        Candidate {
            surface: surface.into(),
            vertices: body.mesh.positions.len(),
            confidence: joints
                .as_ref()
                .ok()
                .and_then(|j| j.humanoid.as_ref().map(|h| h.confidence)),
            error: joints.as_ref().err().map(|e| e.to_string()),
        }
    }
}

/// What the joint stage found, whichever method found it.
struct Joints {
    skeleton: Skeleton,
    /// The report's method line.
    method: String,
    /// Stage-1 segment per body vertex (all 0 without a segmentation).
    segment: Vec<u32>,
    humanoid: Option<HumanoidReport>,
    ncv: Option<crate::skeleton::ncv_method::NcvReport>,
    eigen: Option<EigenInfo>,
    symbolic: Option<Symbolic>,
    eigs_s: f64,
    skeleton_s: f64,
    /// The surfaces tried when there was more than one ([`body_and_joints`]).
    surfaces: Vec<Candidate>,
    /// Seconds spent on the surface tried first when another was kept.
    surfaces_s: f64,
}

/// The joints: the given skeleton, the NCV baseline's, or the GPS method's.
fn joints(
    path: &Path,
    mesh: &Mesh,
    body: &Body,
    p: &RigParams,
    gpu: Option<&GpuContext>,
    progress: &dyn Progress,
) -> Result<Joints> {
    let n = body.mesh.positions.len();
    // A refined low-poly body is judged by the vertices it had.
    let original = body.refined.unwrap_or(n);
    let unsegmented = |skeleton, method, ncv, skeleton_s| Joints {
        skeleton,
        method,
        segment: vec![0; n],
        humanoid: None,
        ncv,
        eigen: None,
        symbolic: None,
        eigs_s: 0.0,
        skeleton_s,
        surfaces: Vec::new(),
        surfaces_s: 0.0,
    };
    if let Some((skeleton, source)) = &p.skeleton {
        let method = format!("given skeleton ({source})");
        return Ok(unsegmented(skeleton.clone(), method, None, 0.0));
    }
    if original < MIN_BODY_VERTICES {
        return Err(Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!(
                "the main body has {original} vertices: too small to rig (at least {MIN_BODY_VERTICES} \
                 are needed to place {} joints)",
                crate::skeleton::ncv_method::JOINTS
            ),
        });
    }
    if p.method == Method::Ncv {
        progress.stage("NCV joints");
        let t = Instant::now();
        let m = &body.mesh;
        let (skeleton, ncv) =
            crate::skeleton::ncv_method::skeleton(&m.positions, &m.triangles, &body.laplacian);
        let method = format!(
            "ncv ({} joints, k-means on vertices above the mean NCV)",
            crate::skeleton::ncv_method::JOINTS
        );
        return Ok(unsegmented(
            skeleton,
            method,
            Some(ncv),
            t.elapsed().as_secs_f64(),
        ));
    }
    gps_joints(path, mesh, body, p, gpu, progress)
}

/// The GPS method: the smallest eigenpairs, the embedding, the humanoid skeleton (with its
/// confidence; [`body_and_joints`] refuses a weak one).
fn gps_joints(
    path: &Path,
    mesh: &Mesh,
    body: &Body,
    p: &RigParams,
    gpu: Option<&GpuContext>,
    progress: &dyn Progress,
) -> Result<Joints> {
    let d = p.humanoid.d.max(1);
    progress.stage(&format!(
        "eigen-solve ({d} pairs, {} vertices)",
        body.mesh.positions.len()
    ));
    let t = Instant::now();
    let ep = EigenParams {
        k: d,
        ..Default::default()
    };
    let (l, m) = (&body.laplacian, &body.mass);
    let on_cpu = || eigs(l, m, &ep);
    let e = match gpu.filter(|_| p.device_eigen) {
        Some(g) => crate::gpu::with_fallback(
            Some(g),
            "eigen-solve",
            |g| crate::spectral::gpu::eigs_gpu(g, l, m, &ep),
            on_cpu,
        ),
        None => crate::gpu::cpu_stage(gpu, "eigen-solve", on_cpu),
    }
    .map_err(|e| match e {
        e @ Error::Gpu(_) => e,
        e => Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!("the eigen-solve failed: {e}"),
        },
    })?;
    let eigs_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let g = gps(&e, d);
    let declared = mesh
        .source
        .up_axis
        .axes()
        .map(|(up, front)| humanoid::DeclaredAxes { up, front });
    progress.stage("segmentation and joints");
    let h = humanoid::skeleton(
        &body.mesh.positions,
        &body.mesh.triangles,
        &g,
        d,
        declared,
        &p.humanoid,
        gpu,
    )?;
    let skeleton_s = t.elapsed().as_secs_f64();
    let method = format!(
        "gps (d = {d}, hierarchical seeded k-means on {})",
        gpu.filter(|g| g.healthy())
            .map_or("the CPU".to_string(), |g| g.info.name.clone())
    );
    Ok(Joints {
        skeleton: h.skeleton,
        method,
        segment: h.segment,
        humanoid: Some(h.report),
        ncv: None,
        eigen: Some(e.info),
        // The skinning reuses the analysis of the main body's pattern, never an envelope's.
        symbolic: e
            .symbolic
            .filter(|_| body.envelope.is_none() && body.refined.is_none()),
        eigs_s,
        skeleton_s,
        surfaces: Vec::new(),
        surfaces_s: 0.0,
    })
}

/// The rig without weights: the report, and what the body's results are on the full mesh
/// (stage-1 segments, the extremities' vertex ids).
fn assemble(
    mesh: &Mesh,
    cleaned: Cleaned,
    clean_s: f64,
    proxy: Option<Proxy>,
    body: Body,
    mut joints: Joints,
) -> Rig {
    let mut warnings = Vec::new();
    if let Some(e) = joints.eigen.as_ref().filter(|e| !e.lanczos.converged) {
        let worst = e.residuals.iter().copied().fold(0.0, f64::max);
        warnings.push(format!(
            "the eigen-solve stopped short of its tolerance after {} restarts (largest \
             relative residual {worst:.1e}); the joints may be off",
            e.lanczos.restarts
        ));
    }
    let segment = if body.envelope.is_some() {
        envelope_results(&cleaned, &body.mesh, &mut joints)
    } else {
        main_body_results(
            &cleaned,
            proxy.as_ref(),
            &body.mesh,
            body.refined,
            &mut joints,
        )
    };
    let work = proxy.as_ref().map_or(&cleaned, |x| &x.cleaned);
    let whole = body.mesh.positions.len() == work.positions.len()
        && body.mesh.triangles.len() == work.triangles.len();
    let report = RigReport {
        path: mesh.source.path.display().to_string(),
        method: joints.method,
        body_vertices: body.mesh.positions.len(),
        vertices: cleaned.positions.len(),
        humanoid: joints.humanoid,
        ncv: joints.ncv,
        skin: None,
        eigen: joints.eigen,
        timings_s: RigTimings {
            clean: clean_s,
            proxy: proxy.as_ref().map_or(0.0, |x| x.report.seconds),
            operators: body.seconds,
            surfaces: joints.surfaces_s,
            eigs: joints.eigs_s,
            skeleton: joints.skeleton_s,
            ..Default::default()
        },
        peak_memory_bytes: None,
        clean: cleaned.report.clone(),
        proxy: proxy.as_ref().map(|x| x.report.clone()),
        envelope: body.envelope,
        surfaces: joints.surfaces,
        warnings,
        device: None,
    };
    Rig {
        skeleton: joints.skeleton,
        skinning: None,
        report,
        segment,
        cleaned,
        proxy,
        symbolic: joints.symbolic,
        body_operators: whole.then_some((body.laplacian, body.mass)),
        held: mesh
            .source
            .parts
            .iter()
            .map(|x| x.held_by.clone())
            .collect(),
    }
}

/// The stage-1 segments of the full main body, from the rigged body's, and the report's
/// extremities as the full mesh's main-body vertex ids.
fn main_body_results(
    cleaned: &Cleaned,
    proxy: Option<&Proxy>,
    body: &Submesh,
    refined: Option<usize>,
    joints: &mut Joints,
) -> Vec<u32> {
    if let Some(n) = refined {
        // The refined body's first `n` vertices are the original ones.
        joints.segment.truncate(n);
        if let Some(h) = joints.humanoid.as_mut() {
            snap_extremities(h, &body.positions[..n], |e| e < n);
        }
    }
    let segment = &joints.segment;
    match proxy {
        None => segment.to_vec(),
        Some(x) => {
            if let Some(h) = joints.humanoid.as_mut() {
                for e in h.extremities.iter_mut() {
                    let v = x.full_vertex[body.vertices[*e] as usize] as usize;
                    *e = if cleaned.component.get(v) == Some(&0) {
                        cleaned.component[..v].iter().filter(|&&c| c == 0).count()
                    } else {
                        usize::MAX
                    };
                }
            }
            let mut of_work = vec![u32::MAX; x.cleaned.positions.len()];
            for (i, &v) in body.vertices.iter().enumerate() {
                of_work[v as usize] = joints.segment[i];
            }
            let all = x.labels(&of_work, u32::MAX);
            (0..cleaned.positions.len())
                .filter(|&v| cleaned.component[v] == 0)
                .map(|v| all[v])
                .collect()
        }
    }
}

/// The same for joints found on an envelope: each vertex of the full main body takes the
/// segment of its nearest envelope vertex, and each extremity is the main-body vertex nearest
/// to the envelope's.
fn envelope_results(cleaned: &Cleaned, envelope: &Submesh, joints: &mut Joints) -> Vec<u32> {
    let main: Vec<[f32; 3]> = (0..cleaned.positions.len())
        .filter(|&v| cleaned.component[v] == 0)
        .map(|v| cleaned.positions[v])
        .collect();
    if let Some(h) = joints.humanoid.as_mut() {
        snap_extremities(h, &main, |_| false);
    }
    let grid = NearestGrid::new(&envelope.positions);
    main.iter()
        .map(|p| joints.segment[grid.nearest(p.map(f64::from))])
        .collect()
}

/// Each of the report's extremities that `keep` rejects becomes the index of the point of
/// `points` nearest to its position (`usize::MAX` when there are none).
fn snap_extremities(h: &mut HumanoidReport, points: &[[f32; 3]], keep: impl Fn(usize) -> bool) {
    let grid = (!points.is_empty()).then(|| NearestGrid::new(points));
    for (e, p) in h.extremities.iter_mut().zip(&h.extremity_positions) {
        if !keep(*e) {
            *e = grid
                .as_ref()
                .map_or(usize::MAX, |g| g.nearest(p.map(f64::from)));
        }
    }
}

impl Rig {
    /// Bone-heat weights for the rig's skeleton on the whole cleaned mesh (every component, not
    /// only the main body): solved there, or on the proxy (every component of it) and
    /// interpolated onto every vertex ([`crate::skin::transfer`]). Sets [`Rig::skinning`] and
    /// the report's skinning figures; [`rig`] calls it when [`RigParams::skin`] is set, and it
    /// can be called again with other parameters or another backend.
    pub fn skin(&mut self, p: &SkinParams, gpu: Option<&GpuContext>) -> Result<&Skinning> {
        let t = Instant::now();
        let c = self.proxy.as_ref().map_or(&self.cleaned, |x| &x.cleaned);
        let assembled;
        let (l, mass) = match &self.body_operators {
            // One component: the body's L and M are the whole mesh's, in the same order.
            Some((l, m)) => (l, m.as_slice()),
            None => {
                assembled =
                    crate::geometry::laplacian::laplacian_and_mass(&c.positions, &c.triangles);
                if let Some(g) = gpu {
                    g.add_input(crate::gpu::operator_bytes(
                        c.positions.len(),
                        c.triangles.len(),
                        assembled.0.nnz(),
                    ));
                }
                (&assembled.0, assembled.1.as_slice())
            }
        };
        let mesh = crate::skin::SkinMesh {
            positions: &c.positions,
            triangles: &c.triangles,
            laplacian: l,
            mass,
            component: &c.component,
            symbolic: self.symbolic.as_ref(),
        };
        let mut s: Skinning = crate::skin::bone_heat(&mesh, &self.skeleton, p, gpu)?;
        if let Some(x) = &self.proxy {
            let t = Instant::now();
            s.weights =
                crate::skin::transfer::weights(x, &self.cleaned, &s.weights, p.max_influences);
            s.report.proxy_vertices = Some(s.report.vertices);
            s.report.vertices = s.weights.len();
            s.report.timings_s.transfer = t.elapsed().as_secs_f64();
        }
        s.report.held = crate::skin::held::hold(
            &mut s.weights,
            &self.cleaned.origins,
            &self.held,
            &self.skeleton,
        );
        self.report.timings_s.skin = t.elapsed().as_secs_f64();
        self.report.skin = Some(s.report.clone());
        Ok(self.skinning.insert(s))
    }

    /// The skinning weights, per vertex of [`Rig::cleaned`], when the rig has them.
    pub fn weights(&self) -> Option<&VertexWeights> {
        self.skinning.as_ref().map(|s| &s.weights)
    }

    /// #V × 3 positions of the cleaned mesh (the file's units and axes).
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.cleaned.positions
    }

    /// #F × 3 vertex indices into [`Rig::positions`], counter-clockwise seen from outside.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.cleaned.triangles
    }

    /// The rig as a binary glTF 2.0 (`.glb`) of the cleaned mesh, skinned to a node tree of the
    /// joints named by `names` (VRM's by default in the CLI); unskinned when the rig has no
    /// weights.
    pub fn glb(&self, names: crate::export::Names) -> Vec<u8> {
        crate::export::glb(
            self.positions(),
            self.triangles(),
            &self.skeleton,
            self.weights().map(Vec::as_slice),
            names,
        )
    }

    /// The rig written into the file it was made from: a glTF input keeps its own asset
    /// (materials, textures, UVs) with the skin added ([`crate::export::rewrite_gltf`]); other
    /// formats give [`Rig::glb`]. `mesh` is the loaded mesh [`rig`] was given. With `order`
    /// (for each joint of [`Rig::skeleton`], its place in the file: a given skeleton's own
    /// order, from [`crate::skeleton::eval::load_rig_and_order`]) the joints are written in
    /// that order; without it, in the skeleton's.
    pub fn glb_of(
        &self,
        mesh: &Mesh,
        names: crate::export::Names,
        order: Option<&[usize]>,
    ) -> Result<Vec<u8>> {
        let (skeleton, weights) = match order {
            Some(slot) => (
                std::borrow::Cow::Owned(self.skeleton.in_order(slot)),
                self.weights()
                    .map(|w| crate::skeleton::eval::remap_weights(w.clone(), slot))
                    .map(std::borrow::Cow::Owned),
            ),
            None => (
                std::borrow::Cow::Borrowed(&self.skeleton),
                self.weights().map(std::borrow::Cow::Borrowed),
            ),
        };
        match (mesh.source.format, weights) {
            (crate::mesh::Format::Gltf | crate::mesh::Format::Glb, Some(w)) => {
                crate::export::rewrite_gltf(mesh, &self.cleaned.raw_to_clean, &skeleton, &w, names)
            }
            // What the file carries beyond its shape is written on the file's own vertices
            // (split at UV and normal seams), each weighted as its cleaned vertex.
            (_, w) => Ok(match &mesh.appearance {
                Some(a) => {
                    let (surface, clean) =
                        crate::export::Surface::of_appearance(mesh, a, &self.cleaned);
                    let w = w.map(|w| -> Vec<_> {
                        clean.iter().map(|&c| w[c as usize].clone()).collect()
                    });
                    crate::export::glb_surface(&surface, &skeleton, w.as_deref(), names)
                }
                None => crate::export::glb(
                    self.positions(),
                    self.triangles(),
                    &skeleton,
                    w.as_deref().map(Vec::as_slice),
                    names,
                ),
            }),
        }
    }

    /// The rig as a VRM 1.0 avatar ([`crate::export::vrm`]): [`Rig::glb_of`] with the
    /// `VRMC_vrm` extension (the humanoid bones of the named joints, `meta`) and a root node
    /// that stands the figure as VRM asks (+Y up, facing +Z, metres, feet at Y = 0, hips above
    /// the origin). Returns the bytes and what the user should know (a guessed unit, a rest
    /// pose that is not a T-pose). Fails, writing nothing, when a required bone is missing.
    pub fn vrm_of(
        &self,
        mesh: &Mesh,
        names: crate::export::Names,
        order: Option<&[usize]>,
        meta: &crate::export::vrm::Meta,
    ) -> Result<(Vec<u8>, Vec<String>)> {
        let skeleton = match order {
            Some(slot) => std::borrow::Cow::Owned(self.skeleton.in_order(slot)),
            None => std::borrow::Cow::Borrowed(&self.skeleton),
        };
        // The bone map first: a rig VRM cannot carry costs no export.
        crate::export::vrm::human_bones(&skeleton)?;
        let glb = self.glb_of(mesh, names, order)?;
        crate::export::vrm::from_glb(&glb, &skeleton, self.positions(), mesh.source.units, meta)
    }

    /// A preview picture of the rig (see [`crate::preview`]), drawn on `gpu` or the CPU.
    pub fn preview(
        &self,
        p: &crate::preview::PreviewParams,
        gpu: Option<&GpuContext>,
    ) -> Result<crate::preview::Image> {
        crate::preview::render(
            self.positions(),
            self.triangles(),
            &self.skeleton,
            self.weights().map(Vec::as_slice),
            p,
            gpu,
        )
    }
}

/// The process's peak resident memory (bytes), where the OS tells it (Linux `VmHWM`).
pub fn peak_memory_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
