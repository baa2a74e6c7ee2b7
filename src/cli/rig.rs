//! `autorig rig`: a mesh rigged by [`autorig::pipeline::rig`] and written as a skinned glTF
//! (or the skeleton as JSON), with its report, preview and clip.

use super::guard::{check_png, file_label, guard_outputs};
use super::load::{backend, load_timed, notices};
use super::spinner::Spinner;
use anyhow::Result;
use autorig::export::Names;
use autorig::output::write_atomic;
use autorig::pipeline::{Method, Progress, Rig, RigParams};
use std::path::{Path, PathBuf};

/// `autorig rig`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file, or a folder of them: then -o names the output folder, and --report and
    /// --preview folders for each file's report and picture (see --jobs, --shard, --ext).
    mesh: PathBuf,
    /// Output: .glb (the mesh skinned to the joint tree), .vrm (the same as a VRM 1.0
    /// avatar: humanoid bones, meta, stood at the origin facing +Z in metres) or .json (the
    /// skeleton alone).
    #[arg(short, long)]
    output: PathBuf,
    /// With a .vrm output: the VRM meta fields (JSON: name, authors, version, licence terms
    /// by their VRM 1.0 names) over the defaults (the input's name, authors ["unknown"], the
    /// most restrictive terms).
    #[arg(long, value_name = "FILE")]
    vrm_meta: Option<PathBuf>,
    /// Also write the report (checks, confidence, timings) as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Joint placement: gps (named humanoid joints) or ncv (the paper's baseline).
    #[arg(long, value_enum, default_value_t = Method::Gps)]
    method: Method,
    /// GPS dimensions for the segmentation (3 to 32).
    #[arg(long, default_value_t = 8)]
    dims: usize,
    /// Write the rig even when the mesh does not look like a humanoid (flagged in the
    /// report), and allow -o to be the input file (it is read in full first).
    #[arg(long)]
    force: bool,
    /// Use this skeleton (JSON as in ../shared/data/gt: joints with name, canonical, parent,
    /// position in the mesh's space; or a skinned .glb/.gltf) instead of extracting one. Its
    /// joints may come in any order and form several trees; the output keeps its order.
    #[arg(long, value_name = "FILE")]
    skeleton: Option<PathBuf>,
    /// Joint names in the .glb: vrm (default for an extracted skeleton), mixamo, or source
    /// (the skeleton's own; default with --skeleton).
    #[arg(long, value_enum)]
    names: Option<Names>,
    /// Meshes of more than twice N cleaned vertices are rigged on a simplified copy of
    /// about N (eigen-solve, skeleton, bone heat); the weights are interpolated back onto
    /// every vertex. 0 rigs every vertex as it is.
    #[arg(long, value_name = "N", default_value_t = autorig::mesh::proxy::DEFAULT_VERTICES)]
    proxy: usize,
    /// Also write the skinning's linear system (L + D) W = B to this folder as .npy files
    /// (A_indptr, A_indices, A_data: CSR; B: joints × vertices), for benches/peers (the
    /// proxy's system when there is one: see --proxy).
    #[arg(long, value_name = "DIR")]
    skin_system: Option<PathBuf>,
    /// GPU skinning: conjugate-gradient iterations at most (default 20000); a solve that
    /// stops short of its tolerance is redone on the CPU, with a notice
    #[arg(long, value_name = "N")]
    skin_iterations: Option<usize>,
    /// Also render a preview image (PNG): the mesh from the front and the side, coloured by
    /// body part, with the skeleton and the joint names.
    #[arg(long, value_name = "OUT.png")]
    preview: Option<PathBuf>,
    /// With --preview: colour by this joint's weights (a heat map) instead of by part.
    #[arg(long, value_name = "JOINT", requires = "preview")]
    weights: Option<String>,
    /// Also retarget this BVH clip onto the rig and write it into the .glb as an animation
    /// (as `autorig animate` does, at the clip's own frame rate).
    #[arg(long, value_name = "CLIP.bvh")]
    bvh: Option<PathBuf>,
    #[command(flatten)]
    batch: super::batch::BatchArgs,
}

/// `autorig rig`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    if a.mesh.is_dir() {
        let (report, preview) = (a.report.as_deref(), a.preview.as_deref());
        return a.batch.run(g, &a.mesh, &a.output, report, preview);
    }
    a.batch.refuse_for_a_file()?;
    let started = std::time::Instant::now();
    let glb = check(a)?;
    let vrm = vrm_meta(a)?;
    // Read the clip first: a bad clip is refused before minutes of rigging.
    let clip = match &a.bvh {
        Some(b) => Some(autorig::motion::bvh::Bvh::load(b)?),
        None => None,
    };
    let mut inputs = vec![a.mesh.as_path()];
    inputs.extend(a.skeleton.as_deref());
    inputs.extend(a.bvh.as_deref());
    inputs.extend(a.vrm_meta.as_deref());
    let mut outputs = vec![a.output.as_path()];
    outputs.extend(a.report.as_deref());
    outputs.extend(a.preview.as_deref());
    guard_outputs(&inputs, &outputs, a.force)?;
    // A given skeleton is rigged parents first and written back in its file's order.
    let (given, order) = match &a.skeleton {
        Some(f) => {
            let (rig, order) = autorig::skeleton::eval::load_rig_and_order(f)?;
            if a.bvh.is_some() {
                autorig::motion::retarget::single_root(&rig.skeleton)
                    .map_err(|m| autorig::Error::parse(f, format!("--bvh: {m}")))?;
            }
            (Some((rig.skeleton, f.display().to_string())), Some(order))
        }
        None => (None, None),
    };
    // A given skeleton VRM cannot carry is refused before any work, naming its file.
    if let (Some(_), Some((s, _)), Some(file)) = (&vrm, &given, &a.skeleton) {
        autorig::export::vrm::human_bones(s)
            .map_err(|e| autorig::Error::parse(file, e.to_string()))?;
    }
    let names = a.names.unwrap_or(if given.is_some() {
        Names::Source
    } else {
        Names::Vrm
    });
    let spinner = Spinner::new(g.quiet);
    spinner.stage("loading");
    let (mesh, load_s) = load_timed(g, &a.mesh)?;
    // What the file carries but the output cannot (a missing texture, say).
    for n in mesh.appearance.iter().flat_map(|ap| &ap.notices) {
        if !g.quiet {
            spinner.0.suspend(|| eprintln!("notice: {n}"));
        }
    }
    let params = RigParams {
        method: a.method,
        humanoid: autorig::skeleton::humanoid::HumanoidParams {
            d: a.dims,
            ..Default::default()
        },
        force: a.force,
        skeleton: given,
        proxy: super::args::proxy_params(a.proxy)?,
        skin: glb.then(|| {
            let mut sp = autorig::skin::SkinParams {
                keep_system: a.skin_system.is_some(),
                ..Default::default()
            };
            if let Some(n) = a.skin_iterations {
                sp.pcg.max_iter = n;
            }
            sp
        }),
        device_eigen: g.backend == autorig::BackendChoice::Gpu,
    };
    let backend = backend(g)?;
    let mut r = autorig::pipeline::rig(&mesh, &params, backend.gpu.as_ref(), &spinner)?;
    r.report.timings_s.load = load_s;
    notices(g, &backend, &spinner);
    if let (Some(dir), Some(sys)) = (
        &a.skin_system,
        r.skinning.as_ref().and_then(|s| s.system.as_ref()),
    ) {
        write_skin_system(dir, sys)?;
    }
    let export_started = std::time::Instant::now();
    let bytes = if glb {
        spinner.stage("writing the glTF");
        match &vrm {
            Some(meta) => {
                let (bytes, notes) =
                    r.vrm_of(&mesh, names, order.as_deref(), meta)
                        .map_err(|e| match e {
                            autorig::Error::Argument(m) => {
                                autorig::Error::argument(format!("{}: {m}", a.output.display()))
                            }
                            e => e,
                        })?;
                r.report.warnings.extend(notes);
                bytes
            }
            None => r.glb_of(&mesh, names, order.as_deref())?,
        }
    } else {
        let skeleton = match &order {
            Some(slot) => std::borrow::Cow::Owned(r.skeleton.in_order(slot)),
            None => std::borrow::Cow::Borrowed(&r.skeleton),
        };
        serde_json::to_string_pretty(&*skeleton)?.into_bytes()
    };
    let bytes = match (&clip, &a.bvh) {
        (Some(c), Some(b)) => {
            use autorig::motion::retarget;
            spinner.stage("retargeting the clip");
            let map = retarget::map_joints(&r.skeleton, c, &[])?;
            let frames: Vec<usize> = (0..c.frames.len()).collect();
            let m = retarget::retarget(&r.skeleton, c, &map, &frames, false)?;
            autorig::motion::gltf_anim::add_animation(&bytes, &a.output, &m, &file_label(b))?
        }
        _ => bytes,
    };
    write_atomic(&a.output, &bytes)?;
    r.report.timings_s.export = export_started.elapsed().as_secs_f64();
    r.report.timings_s.total = started.elapsed().as_secs_f64();
    r.report.peak_memory_bytes = autorig::pipeline::peak_memory_bytes();
    if let Some(rp) = &a.report {
        write_atomic(rp, serde_json::to_string_pretty(&r.report)?.as_bytes())?;
    }
    // After the rig and its report: a failed picture costs neither.
    if let Some(pv) = &a.preview {
        spinner.stage("rendering the preview");
        let params = autorig::preview::PreviewParams {
            weights: a.weights.clone(),
            title: file_label(&a.mesh),
            ..Default::default()
        };
        let img = r.preview(&params, backend.gpu.as_ref())?;
        write_atomic(pv, &img.png()?)?;
        notices(g, &backend, &spinner);
    }
    spinner.0.finish_and_clear();
    for w in &r.report.warnings {
        eprintln!("warning: {w}");
    }
    if g.quiet {
        return Ok(());
    }
    super::emit::emit(&summary(a, &r))
}

/// Checks the arguments before any work; returns whether the output is a .glb.
fn check(a: &Args) -> Result<bool> {
    if a.dims < 3 {
        return Err(
            autorig::Error::argument("--dims must be at least 3 (six segments need it)").into(),
        );
    }
    let glb = match a.output.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("vrm") => true,
        Some(e) if e.eq_ignore_ascii_case("json") => false,
        _ => {
            return Err(autorig::Error::argument(format!(
                "{}: unknown output format (expected .glb, .vrm or .json)",
                a.output.display()
            ))
            .into())
        }
    };
    if !glb && a.skin_system.is_some() {
        return Err(autorig::Error::argument(
            "--skin-system needs a .glb output (the skeleton JSON has no weights)",
        )
        .into());
    }
    if a.bvh.is_some() && !glb {
        return Err(autorig::Error::argument(
            "--bvh writes an animation into the rig: it needs a .glb output",
        )
        .into());
    }
    if let Some(pv) = &a.preview {
        check_png(pv)?;
    }
    if let Some(wj) = &a.weights {
        if !glb {
            return Err(autorig::Error::argument(
                "--weights colours by skinning weights: it needs a .glb output",
            )
            .into());
        }
        let known = |n: &str| {
            autorig::skeleton::canonical_names().any(|c| {
                c == n
                    || [Names::Vrm, Names::Mixamo]
                        .iter()
                        .any(|&nm| autorig::export::joint_name(Some(c), c, nm) == n)
            })
        };
        if a.skeleton.is_none() && !known(wj) {
            return Err(autorig::Error::argument(format!(
                "--weights {wj}: not a joint of an extracted rig (use a canonical name \
                 such as left_upper_arm)"
            ))
            .into());
        }
    }
    Ok(glb)
}

/// With a .vrm output, its meta (the defaults under `--vrm-meta`'s fields), read before any
/// work; `None` for other outputs. Refuses what a VRM cannot be.
fn vrm_meta(a: &Args) -> Result<Option<autorig::export::vrm::Meta>> {
    let is_vrm = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vrm"));
    let refuse = |m: &str| Err(autorig::Error::argument(m.to_string()).into());
    if !is_vrm {
        return match a.vrm_meta {
            Some(_) => refuse("--vrm-meta describes a VRM avatar: it needs a .vrm output"),
            None => Ok(None),
        };
    }
    if a.method == Method::Ncv && a.skeleton.is_none() {
        return refuse("--method ncv gives unnamed joints: a .vrm needs the named humanoid joints of --method gps");
    }
    if a.bvh.is_some() {
        return refuse(
            "--bvh writes an animation, which VRM 1.0 does not use: write a .glb for it",
        );
    }
    let stem = a
        .mesh
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let meta = autorig::export::vrm::Meta::defaults(&stem);
    Ok(Some(match &a.vrm_meta {
        Some(f) => meta.with_file(f)?,
        None => meta,
    }))
}

/// The frame found and the cues that chose which way the body faces (the report's
/// `humanoid.frame` and `humanoid.facing`), as one line of the summary.
fn facing_line(h: &autorig::skeleton::humanoid::HumanoidReport) -> String {
    let v = |a: [f64; 3]| format!("({:.2}, {:.2}, {:.2})", a[0], a[1], a[2]);
    let f = &h.facing;
    let front = f
        .front
        .map_or(String::new(), |c| format!(", declared front {c:+.2}"));
    let turned = if f.turned {
        ", turned round from the toes' first choice"
    } else {
        ""
    };
    format!(
        "  frame: up {}, forward {}, left {}; facing cues (% of the height, along forward): toes \
         across the shins {:+.1}, knees {:+.1}, elbows {:+.1}{front}; vote {:+.1}{turned}\n",
        v(h.frame[0]),
        v(h.frame[1]),
        v(h.frame[2]),
        f.toes_off_shin,
        f.knees,
        f.elbows,
        f.vote()
    )
}

/// The summary on stdout: joints, checks, skinning and repairs; the frame and its facing cues;
/// seconds per stage; the preview.
fn summary(a: &Args, r: &Rig) -> String {
    let checks = match &r.report.humanoid {
        Some(h) if h.reasons.is_empty() => format!("confidence {:.2}", h.confidence),
        Some(h) => format!("confidence {:.2} ({})", h.confidence, h.reasons.join("; ")),
        None if r.report.ncv.is_some() => "unnamed joints, no humanoid checks (NCV method)".into(),
        None => "given skeleton".into(),
    };
    let checks = match &r.report.skin {
        Some(k) => match k.proxy_vertices {
            None => format!(
                "{checks}; weights on {} vertices ({} hidden from their nearest bone, {} given it outright), solve residual {:.1e}",
                k.vertices, k.unseen_vertices, k.zero_vertices, k.relative_residual_max
            ),
            Some(pv) => format!(
                "{checks}; weights on {} vertices, interpolated from a {pv}-vertex proxy ({} of its vertices hidden from their nearest bone, {} given it outright), solve residual {:.1e}",
                k.vertices, k.unseen_vertices, k.zero_vertices, k.relative_residual_max
            ),
        },
        None => match &r.report.proxy {
            Some(x) => format!("{checks}; skeleton from a {}-vertex proxy", x.vertices),
            None => checks,
        },
    };
    let checks = match r.report.skin.as_ref().map(|k| k.held) {
        Some(h) if h.parts > 0 => format!(
            "{checks}; {} parts the file hangs on a bone kept rigid on it ({} vertices)",
            h.parts, h.vertices
        ),
        _ => checks,
    };
    let repairs = r.report.clean.repairs();
    let repairs = if repairs.is_empty() {
        String::new()
    } else {
        format!("; repaired: {}", repairs.join(", "))
    };
    let mut text = format!(
        "{}: {} joints, {checks}{repairs}\n",
        a.output.display(),
        r.skeleton.joints.len()
    );
    if let Some(h) = &r.report.humanoid {
        text += &facing_line(h);
    }
    let t = &r.report.timings_s;
    let stages = [
        ("load", t.load),
        ("clean", t.clean),
        ("proxy", t.proxy),
        ("operators", t.operators),
        ("eigen-solve", t.eigs),
        ("skeleton", t.skeleton),
        ("skinning", t.skin),
        ("export", t.export),
    ];
    let stages: Vec<String> = stages
        .iter()
        .filter(|(_, s)| *s > 0.0)
        .map(|(n, s)| format!("{n} {s:.2} s"))
        .collect();
    text += &format!("  time: {}; total {:.2} s\n", stages.join(", "), t.total);
    if let Some(pv) = &a.preview {
        text += &format!("  preview: {}\n", pv.display());
    }
    text
}

/// `rig --skin-system DIR`: A = L + D as CSR and B, as .npy files.
fn write_skin_system(dir: &Path, sys: &autorig::skin::HeatSystem) -> Result<()> {
    use autorig::output::npy_bytes;
    std::fs::create_dir_all(dir).map_err(|e| autorig::Error::Io {
        path: dir.to_path_buf(),
        message: format!("cannot create folder: {e}"),
    })?;
    let m = &sys.matrix;
    let n = m.n;
    write_atomic(&dir.join("A_indptr.npy"), &npy_bytes(&[n + 1], &m.row_ptr))?;
    write_atomic(&dir.join("A_indices.npy"), &npy_bytes(&[m.nnz()], &m.col))?;
    write_atomic(&dir.join("A_data.npy"), &npy_bytes(&[m.nnz()], &m.val))?;
    write_atomic(
        &dir.join("B.npy"),
        &npy_bytes(&[sys.rhs.len() / n, n], &sys.rhs),
    )?;
    Ok(())
}
