//! The `autorig` command line: parse, run, map the error to an exit code.

use anyhow::Result;
use autorig::pipeline::{select_backend, Backend, BackendChoice};
use autorig::rig::Progress;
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
    /// Refuse meshes with more vertices than this (a rig needs about 1.5 KiB of memory per
    /// vertex: the default, 16M, is about 24 GiB). Accepts 100k, 2m, ...
    #[arg(long, global = true, value_parser = parse_count, default_value = "16m")]
    max_vertices: usize,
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
    /// The smallest non-zero eigenpairs of L φ = λ M φ on the mesh's main body: eigenvalues,
    /// relative residuals ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖), iterations and time per step.
    Spectrum {
        /// Mesh file.
        mesh: PathBuf,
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
    },
    /// The paper's GPS dimension study: k-means segmentations of the main body for d = 1..=D
    /// GPS dimensions, each compared with d = D (area agreement, segment-centroid RMSE).
    Dims {
        /// Mesh file.
        mesh: PathBuf,
        /// Largest dimension (the reference).
        #[arg(long, default_value_t = 20)]
        max_d: usize,
        /// Segments per clustering (6: head, torso, two arms, two legs).
        #[arg(long, default_value_t = 6)]
        clusters: usize,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the main body's operators as numpy `.npy` files for other tools: positions (V×3 f32),
    /// triangles (F×3 u32), L in CSR (L_indptr, L_indices u32; L_data f64) and M (V f64).
    Operators {
        /// Mesh file.
        mesh: PathBuf,
        /// Output folder (created if missing).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Rig a humanoid mesh: a named skeleton inside the body and bone-heat skinning weights,
    /// written as a skinned glTF (.glb), or the skeleton alone as JSON. Refuses non-humanoid
    /// input unless --force.
    Rig {
        /// Mesh file.
        mesh: PathBuf,
        /// Output: .glb (the mesh skinned to the joint tree) or .json (the skeleton alone).
        #[arg(short, long)]
        output: PathBuf,
        /// Also write the report (checks, confidence, timings) as JSON here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Joint placement: gps (named humanoid joints) or ncv (the paper's baseline).
        #[arg(long, value_enum, default_value_t = autorig::rig::Method::Gps)]
        method: autorig::rig::Method,
        /// GPS dimensions for the segmentation (3 to 32).
        #[arg(long, default_value_t = 8)]
        dims: usize,
        /// Write the rig even when the mesh does not look like a humanoid (flagged in the
        /// report), and allow -o to be the input file (it is read in full first).
        #[arg(long)]
        force: bool,
        /// Use this skeleton (JSON as in ../shared/data/gt: joints with name, canonical, parent,
        /// position in the mesh's space) instead of extracting one.
        #[arg(long, value_name = "FILE")]
        skeleton: Option<PathBuf>,
        /// Joint names in the .glb: vrm (default for an extracted skeleton), mixamo, or source
        /// (the skeleton's own; default with --skeleton).
        #[arg(long, value_enum)]
        names: Option<autorig::export::Names>,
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
    },
    /// Retarget a BVH motion-capture clip onto a rigged .glb (CMU and Mixamo joint names, or a
    /// --map file) and write it with the clip as a glTF animation.
    Animate {
        /// The rig (.glb written by `autorig rig`).
        rig: PathBuf,
        /// The clip.
        #[arg(long)]
        bvh: PathBuf,
        /// Output .glb.
        #[arg(short, long)]
        output: PathBuf,
        /// Frames per second of the animation (default: the clip's own rate).
        #[arg(long)]
        fps: Option<f64>,
        /// Clip frames to use, A..B (0-based, B excluded; default: all).
        #[arg(long, value_parser = parse_range)]
        frames: Option<(usize, usize)>,
        /// A JSON object mapping rig joint names to clip joint names, over the built-in tables.
        #[arg(long, value_name = "FILE")]
        map: Option<PathBuf>,
        /// Pose on the spot: drop the root's translation and heading.
        #[arg(long)]
        in_place: bool,
    },
    /// Render a rig (a skinned .glb/.gltf, or a rig .json with its mesh) as a preview PNG: front
    /// and side views coloured by body part, the skeleton with its joint names, a legend.
    Preview {
        /// The rig file.
        rig: PathBuf,
        /// Output .png.
        #[arg(short, long)]
        output: PathBuf,
        /// Colour by this joint's weights (a heat map) instead of by body part.
        #[arg(long, value_name = "JOINT")]
        weights: Option<String>,
        /// Image width in pixels.
        #[arg(long, default_value_t = 1600)]
        width: u32,
        /// Image height in pixels.
        #[arg(long, default_value_t = 900)]
        height: u32,
        /// Draw the mesh only, without the skeleton.
        #[arg(long)]
        no_skeleton: bool,
        /// Draw the rig posed at this keyframe of its animation (see `autorig animate`).
        #[arg(long, value_name = "N")]
        frame: Option<usize>,
    },
    /// Score a skeleton against a reference rig: CD-J2J, CD-J2B, CD-B2B (RigNet, divided by the
    /// reference's bounding-box maximum dimension), per-named-joint error, joints inside.
    Eval {
        /// Predicted rig (.json from `autorig rig`, or a skinned .glb/.gltf).
        pred: PathBuf,
        /// Reference rig (a ground-truth .json with its mesh, or a skinned .glb/.gltf).
        reference: PathBuf,
        /// Print the scores as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Make a larger test mesh: clean MESH, then bisect its longest edges until it has exactly
    /// N vertices (conforming, angles bounded), and write it as binary PLY.
    Refine {
        /// Mesh file to refine.
        mesh: PathBuf,
        /// Vertex count of the result (e.g. 100000, 1m, 250k).
        #[arg(long, value_parser = parse_count)]
        vertices: usize,
        /// Output .ply file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Time the whole rig (load, clean, operators, eigen-solve, segmentation and skeleton,
    /// skinning, export) on a real scan refined to each size, one child process per size and
    /// backend (--backend cpu, gpu or both; auto = cpu); prints per-stage seconds, peak memory,
    /// residuals and iterations, and how the total grows with the size
    Bench {
        /// Vertex counts (comma-separated: 10k,100k,1m,2m)
        #[arg(long, default_value = "100k,1m", value_parser = autorig::bench::parse_sizes)]
        sizes: std::vec::Vec<usize>,
        /// The mesh to refine (default: ../shared/data/scans/armadillo.obj when present, else
        /// tests/data/CesiumMan.glb)
        #[arg(long)]
        mesh: Option<PathBuf>,
        /// Folder for the refined meshes, outputs and reports (kept between runs)
        #[arg(long, default_value = "bench-out/bench")]
        work: PathBuf,
        /// Print the report as JSON
        #[arg(long)]
        json: bool,
        /// The rigs' --proxy N: meshes of more than 2N vertices are rigged on a simplified copy
        /// of about N (0: every vertex)
        #[arg(long, value_name = "N", default_value_t = autorig::mesh::proxy::DEFAULT_VERTICES)]
        proxy: usize,
    },
}

/// `--proxy N`: 0 is off; otherwise at least [`autorig::mesh::proxy::MIN_VERTICES`].
fn proxy_params(n: usize) -> autorig::Result<Option<autorig::mesh::proxy::ProxyParams>> {
    use autorig::mesh::proxy::{ProxyParams, MIN_VERTICES};
    if n == 0 {
        return Ok(None);
    }
    if n < MIN_VERTICES {
        return Err(autorig::Error::argument(format!(
            "--proxy {n}: a proxy needs at least {MIN_VERTICES} vertices to carry the limbs \
             (0 rigs every vertex)"
        )));
    }
    Ok(Some(ProxyParams::with_vertices(n)))
}

/// Parses `A..B`.
fn parse_range(s: &str) -> std::result::Result<(usize, usize), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("'{s}' is not a range like 100..400"))?;
    let a: usize = a.trim().parse().map_err(|_| format!("'{s}': bad start"))?;
    let b: usize = b.trim().parse().map_err(|_| format!("'{s}': bad end"))?;
    if b <= a {
        return Err(format!("'{s}': the end must be after the start"));
    }
    Ok((a, b))
}

/// Parses `1000`, `100k`, `1m`, `2.5m`.
fn parse_count(s: &str) -> std::result::Result<usize, String> {
    let t = s.trim().to_ascii_lowercase();
    let (num, mul) = match t.chars().last() {
        Some('k') => (&t[..t.len() - 1], 1e3),
        Some('m') => (&t[..t.len() - 1], 1e6),
        _ => (&t[..], 1.0),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a count like 1000, 100k or 1m"))?;
    if !(v.is_finite() && v >= 3.0 / mul && v * mul <= autorig::mesh::MAX_ELEMENTS as f64) {
        return Err(format!("'{s}' is out of range"));
    }
    Ok((v * mul).round() as usize)
}

fn backend(cli: &Cli) -> Result<Backend> {
    let backend = select_backend(cli.backend)?;
    if let (Some(n), false) = (&backend.notice, cli.quiet) {
        eprintln!("notice: {n}");
    }
    Ok(backend)
}

/// Prints the GPU context's notices (fallbacks to the CPU, unused GPU results) above the spinner.
fn notices(cli: &Cli, backend: &Backend, spinner: &Spinner) {
    if let Some(g) = &backend.gpu {
        for n in g.take_notices() {
            if !cli.quiet {
                spinner.0.suspend(|| eprintln!("notice: {n}"));
            }
        }
    }
}

/// Retargets `bvh` onto the rig in `rig` (see `autorig::motion::retarget`).
fn animate(
    rig: &std::path::Path,
    bvh: &std::path::Path,
    fps: Option<f64>,
    frames: Option<(usize, usize)>,
    map: Option<&std::path::Path>,
    in_place: bool,
) -> Result<autorig::motion::retarget::Motion> {
    use autorig::motion::{bvh::Bvh, retarget};
    let loaded = autorig::skeleton::eval::load_rig(rig)?;
    let clip = Bvh::load(bvh)?;
    if clip.frames.is_empty() {
        return Err(autorig::Error::parse(bvh, "the clip has no frames").into());
    }
    let overrides: Vec<(String, String)> = match map {
        None => Vec::new(),
        Some(m) => {
            let text = std::fs::read_to_string(m).map_err(|e| autorig::Error::Io {
                path: m.to_path_buf(),
                message: format!("cannot read: {e}"),
            })?;
            let v: std::collections::BTreeMap<String, String> = serde_json::from_str(&text)
                .map_err(|e| {
                    autorig::Error::parse(m, format!("not a JSON object of joint names: {e}"))
                })?;
            v.into_iter().collect()
        }
    };
    let (a, b) = frames.unwrap_or((0, clip.frames.len()));
    if b > clip.frames.len() {
        return Err(autorig::Error::argument(format!(
            "--frames {a}..{b}: {} has {} frames",
            bvh.display(),
            clip.frames.len()
        ))
        .into());
    }
    let step = match fps {
        Some(f) if f > 0.0 && f.is_finite() => {
            ((1.0 / clip.frame_time) / f).round().max(1.0) as usize
        }
        Some(f) => {
            return Err(autorig::Error::argument(format!("--fps {f}: must be positive")).into())
        }
        None => 1,
    };
    let list: Vec<usize> = (a..b).step_by(step).collect();
    let jm = retarget::map_joints(&loaded.skeleton, &clip, &overrides)?;
    Ok(retarget::retarget(
        &loaded.skeleton,
        &clip,
        &jm,
        &list,
        in_place,
    )?)
}

/// Refuses a preview output that is not .png.
fn check_png(path: &std::path::Path) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(()),
        _ => Err(autorig::Error::argument(format!(
            "{}: previews are PNG images; name the file .png",
            path.display()
        ))
        .into()),
    }
}

/// A file's name for captions.
fn file_label(path: &std::path::Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Loads a mesh, refusing one with more vertices than `--max-vertices` before any stage
/// allocates for it (the loaders themselves hold a few bytes per byte of file).
fn load(cli: &Cli, path: &std::path::Path) -> Result<Mesh> {
    let mesh = Mesh::load(path)?;
    if mesh.positions.len() > cli.max_vertices {
        return Err(autorig::Error::InvalidMesh {
            path: path.to_path_buf(),
            message: format!(
                "{} vertices, more than --max-vertices {} (about 1.5 KiB of memory per vertex); \
                 raise the limit to go on",
                mesh.positions.len(),
                cli.max_vertices
            ),
        }
        .into());
    }
    Ok(mesh)
}

/// Refuses an output path that is one of the inputs (or another output of the same run), so a
/// run never overwrites what it reads; `force` allows overwriting the input.
fn guard_outputs(
    inputs: &[&std::path::Path],
    outputs: &[&std::path::Path],
    force: bool,
) -> Result<()> {
    // The file itself when it exists, else its folder's canonical path joined with its name, so
    // `out.glb` and `./out.glb` are one file before either exists.
    let canon = |p: &std::path::Path| {
        std::fs::canonicalize(p).ok().or_else(|| {
            let dir = match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => std::path::Path::new("."),
            };
            Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
        })
    };
    let same = |a: &std::path::Path, b: &std::path::Path| match (canon(a), canon(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    };
    for (k, o) in outputs.iter().enumerate() {
        for i in inputs {
            if !force && same(i, o) {
                return Err(autorig::Error::argument(format!(
                    "{}: the output would overwrite the input; choose another -o (or --force)",
                    o.display()
                ))
                .into());
            }
        }
        for o2 in &outputs[..k] {
            if same(o, o2) {
                return Err(autorig::Error::argument(format!(
                    "{}: named as two outputs of the same run",
                    o.display()
                ))
                .into());
            }
        }
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match &cli.command {
        Command::Info { mesh: path, json } => {
            let t = Instant::now();
            let mesh = load(&cli, path)?;
            let load = t.elapsed().as_secs_f64();
            let backend = backend(&cli)?;
            let report = autorig::info::info(path, &mesh, load, backend.gpu.as_ref())?;
            notices(&cli, &backend, &Spinner::new(true));
            emit_report(&report, *json)?;
        }
        Command::Spectrum {
            mesh: path,
            k,
            block,
            json,
        } => {
            let t = Instant::now();
            let mesh = load(&cli, path)?;
            let load = t.elapsed().as_secs_f64();
            // The GPU eigensolver runs when asked for; `auto` keeps the CPU path, which is
            // faster on every machine measured so far (see BENCHMARKS.md).
            let backend = if cli.backend == BackendChoice::Gpu {
                Some(self::backend(&cli)?)
            } else {
                None
            };
            let params = autorig::spectral::EigenParams {
                k: *k,
                block: (*block).max(1),
                ..Default::default()
            };
            let gpu = backend.as_ref().and_then(|b| b.gpu.as_ref());
            let report = autorig::spectrum::spectrum(path, &mesh, load, &params, gpu)?;
            emit_report(&report, *json)?;
        }
        Command::Dims {
            mesh: path,
            max_d,
            clusters,
            json,
        } => {
            let mesh = load(&cli, path)?;
            if *max_d < 1 || *clusters < 1 {
                return Err(autorig::Error::argument("--max-d and --clusters must be ≥ 1").into());
            }
            let report = autorig::dims::dimension_study(path, &mesh, *max_d, *clusters)?;
            emit_report(&report, *json)?;
        }
        Command::Operators { mesh: path, output } => {
            use autorig::output::{npy_bytes, write_atomic};
            let mesh = load(&cli, path)?;
            let autorig::spectrum::MainBody {
                body,
                laplacian: l,
                mass: m,
                ..
            } = autorig::spectrum::main_body(path, &mesh)?;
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
            if !cli.quiet {
                eprintln!(
                    "{}: main body of {} vertices, L with {} non-zeros",
                    output.display(),
                    n,
                    l.nnz()
                );
            }
        }
        Command::Rig {
            mesh: path,
            output,
            report,
            method,
            dims,
            force,
            skeleton,
            names,
            skin_system,
            proxy,
            skin_iterations,
            preview,
            weights,
            bvh,
        } => {
            use autorig::output::write_atomic;
            let started = std::time::Instant::now();
            if *dims < 3 {
                return Err(autorig::Error::argument(
                    "--dims must be at least 3 (six segments need it)",
                )
                .into());
            }
            let glb = match output.extension().and_then(|e| e.to_str()) {
                Some(e) if e.eq_ignore_ascii_case("glb") => true,
                Some(e) if e.eq_ignore_ascii_case("json") => false,
                _ => {
                    return Err(autorig::Error::argument(format!(
                        "{}: unknown output format (expected .glb or .json)",
                        output.display()
                    ))
                    .into())
                }
            };
            if !glb && skin_system.is_some() {
                return Err(autorig::Error::argument(
                    "--skin-system needs a .glb output (the skeleton JSON has no weights)",
                )
                .into());
            }
            if bvh.is_some() && !glb {
                return Err(autorig::Error::argument(
                    "--bvh writes an animation into the rig: it needs a .glb output",
                )
                .into());
            }
            // Read the clip first: a bad clip is refused before minutes of rigging.
            let clip = match bvh {
                Some(b) => Some(autorig::motion::bvh::Bvh::load(b)?),
                None => None,
            };
            let mut inputs = vec![path.as_path()];
            inputs.extend(skeleton.as_deref());
            inputs.extend(bvh.as_deref());
            let mut outputs = vec![output.as_path()];
            outputs.extend(report.as_deref());
            outputs.extend(preview.as_deref());
            if let Some(pv) = preview {
                check_png(pv)?;
            }
            if let Some(wj) = weights {
                if !glb {
                    return Err(autorig::Error::argument(
                        "--weights colours by skinning weights: it needs a .glb output",
                    )
                    .into());
                }
                let known = |n: &str| {
                    autorig::skeleton::CANONICAL.iter().any(|c| {
                        *c == n
                            || [autorig::export::Names::Vrm, autorig::export::Names::Mixamo]
                                .iter()
                                .any(|&nm| autorig::export::joint_name(Some(c), c, nm) == n)
                    })
                };
                let given = skeleton.is_some();
                if !given && !known(wj) {
                    return Err(autorig::Error::argument(format!(
                        "--weights {wj}: not a joint of an extracted rig (use a canonical name \
                         such as left_upper_arm)"
                    ))
                    .into());
                }
            }
            guard_outputs(&inputs, &outputs, *force)?;
            let given = match skeleton {
                Some(f) => {
                    let rig = autorig::skeleton::eval::load_rig(f)?;
                    Some((rig.skeleton, f.display().to_string()))
                }
                None => None,
            };
            let names = names.unwrap_or(if given.is_some() {
                autorig::export::Names::Source
            } else {
                autorig::export::Names::Vrm
            });
            let spinner = Spinner::new(cli.quiet);
            spinner.stage("loading");
            let t = std::time::Instant::now();
            let mesh = load(&cli, path)?;
            let load_s = t.elapsed().as_secs_f64();
            let params = autorig::rig::RigParams {
                method: *method,
                humanoid: autorig::skeleton::humanoid::HumanoidParams {
                    d: *dims,
                    ..Default::default()
                },
                force: *force,
                skeleton: given,
                proxy: proxy_params(*proxy)?,
            };
            let backend = backend(&cli)?;
            let mut r = autorig::rig::rig_with_progress(
                path,
                &mesh,
                &params,
                backend.gpu.as_ref(),
                &spinner,
            )?;
            r.report.timings_s.load = load_s;
            notices(&cli, &backend, &spinner);
            let mut export_started = std::time::Instant::now();
            let mut skin_weights: Option<autorig::skin::VertexWeights> = None;
            let bytes = if glb {
                let mut sp = autorig::skin::SkinParams {
                    keep_system: skin_system.is_some(),
                    ..Default::default()
                };
                if let Some(n) = skin_iterations {
                    sp.pcg.max_iter = *n;
                }
                spinner.stage("skinning (bone heat)");
                let s = autorig::rig::skin(&mut r, &sp, backend.gpu.as_ref())?;
                skin_weights = Some(s.weights.clone());
                notices(&cli, &backend, &spinner);
                if let (Some(dir), Some(sys)) = (skin_system, &s.system) {
                    write_skin_system(dir, sys)?;
                }
                export_started = std::time::Instant::now();
                spinner.stage("writing the glTF");
                match mesh.source.format {
                    // glTF in, glTF out: the asset itself, with the rig added.
                    autorig::mesh::Format::Gltf | autorig::mesh::Format::Glb => {
                        autorig::export::rewrite_gltf(
                            &mesh,
                            &r.cleaned.raw_to_clean,
                            &r.skeleton,
                            &s.weights,
                            names,
                        )?
                    }
                    _ => autorig::export::glb(
                        &r.cleaned.positions,
                        &r.cleaned.triangles,
                        &r.skeleton,
                        Some(&s.weights),
                        names,
                    ),
                }
            } else {
                serde_json::to_string_pretty(&r.skeleton)?.into_bytes()
            };
            let bytes = match (&clip, bvh) {
                (Some(c), Some(b)) => {
                    use autorig::motion::retarget;
                    spinner.stage("retargeting the clip");
                    let map = retarget::map_joints(&r.skeleton, c, &[])?;
                    let frames: Vec<usize> = (0..c.frames.len()).collect();
                    let m = retarget::retarget(&r.skeleton, c, &map, &frames, false)?;
                    autorig::motion::gltf_anim::add_animation(&bytes, output, &m, &file_label(b))?
                }
                _ => bytes,
            };
            write_atomic(output, &bytes)?;
            r.report.timings_s.export = export_started.elapsed().as_secs_f64();
            r.report.timings_s.total = started.elapsed().as_secs_f64();
            r.report.peak_memory_bytes = autorig::rig::peak_memory_bytes();
            if let Some(rp) = report {
                write_atomic(rp, serde_json::to_string_pretty(&r.report)?.as_bytes())?;
            }
            // After the rig and its report: a failed picture costs neither.
            if let Some(pv) = preview {
                spinner.stage("rendering the preview");
                let params = autorig::preview::PreviewParams {
                    weights: weights.clone(),
                    title: file_label(path),
                    ..Default::default()
                };
                let img = autorig::preview::render(
                    &r.cleaned.positions,
                    &r.cleaned.triangles,
                    &r.skeleton,
                    skin_weights.as_deref(),
                    &params,
                    backend.gpu.as_ref(),
                )?;
                write_atomic(pv, &img.png()?)?;
                notices(&cli, &backend, &spinner);
            }
            spinner.0.finish_and_clear();
            if !cli.quiet {
                let checks = match &r.report.humanoid {
                    Some(h) if h.reasons.is_empty() => format!("confidence {:.2}", h.confidence),
                    Some(h) => format!("confidence {:.2} ({})", h.confidence, h.reasons.join("; ")),
                    None if r.report.ncv.is_some() => {
                        "unnamed joints, no humanoid checks (NCV method)".into()
                    }
                    None => "given skeleton".into(),
                };
                let checks = match &r.report.skin {
                    Some(k) => match k.proxy_vertices {
                        None => format!(
                            "{checks}; weights on {} vertices ({} see no bone: nearest-bone heat), solve residual {:.1e}",
                            k.vertices, k.unseen_vertices + k.zero_vertices, k.relative_residual_max
                        ),
                        Some(pv) => format!(
                            "{checks}; weights on {} vertices, interpolated from a {pv}-vertex proxy ({} of its vertices see no bone: nearest-bone heat), solve residual {:.1e}",
                            k.vertices, k.unseen_vertices + k.zero_vertices, k.relative_residual_max
                        ),
                    },
                    None => match &r.report.proxy {
                        Some(x) => format!("{checks}; skeleton from a {}-vertex proxy", x.vertices),
                        None => checks,
                    },
                };
                let repairs = r.report.clean.repairs();
                let repairs = if repairs.is_empty() {
                    String::new()
                } else {
                    format!("; repaired: {}", repairs.join(", "))
                };
                eprintln!(
                    "{}: {} joints, {checks}{repairs}",
                    output.display(),
                    r.skeleton.joints.len()
                );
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
                eprintln!("  time: {}; total {:.2} s", stages.join(", "), t.total);
                if let Some(pv) = preview {
                    eprintln!("  preview: {}", pv.display());
                }
            }
        }
        Command::Animate {
            rig,
            bvh,
            output,
            fps,
            frames,
            map,
            in_place,
        } => {
            guard_outputs(&[rig, bvh], &[output], false)?;
            let motion = animate(rig, bvh, *fps, *frames, map.as_deref(), *in_place)?;
            let glb = std::fs::read(rig).map_err(|e| autorig::Error::Io {
                path: rig.clone(),
                message: format!("cannot read: {e}"),
            })?;
            let name = file_label(bvh);
            let out = autorig::motion::gltf_anim::add_animation(&glb, rig, &motion, &name)?;
            autorig::output::write_atomic(output, &out)?;
            if !cli.quiet {
                eprintln!(
                    "{}: {} frames ({:.2} s) of {} on {} of {} joints, root motion scaled by {:.4}",
                    output.display(),
                    motion.times.len(),
                    motion.times.last().copied().unwrap_or(0.0),
                    name,
                    motion.mapped,
                    motion.local.first().map_or(0, Vec::len),
                    motion.scale
                );
            }
        }
        Command::Preview {
            rig,
            output,
            weights,
            width,
            height,
            no_skeleton,
            frame,
        } => {
            guard_outputs(&[rig], &[output], false)?;
            check_png(output)?;
            let loaded = autorig::skeleton::eval::load_rig(rig)?;
            let Some((positions, triangles)) = &loaded.mesh else {
                return Err(autorig::Error::InvalidMesh {
                    path: rig.clone(),
                    message: "the rig has no mesh to draw (a skeleton-only .json); preview the \
                              .glb, or rig with -o OUT.glb"
                        .into(),
                }
                .into());
            };
            let backend = backend(&cli)?;
            let mut title = file_label(rig);
            let posed = match frame {
                None => None,
                Some(f) => {
                    let (local, root, count) = autorig::motion::gltf_anim::read_pose(rig, *f)?;
                    let w = loaded.weights.as_deref().ok_or_else(|| {
                        autorig::Error::argument("--frame needs a rig with skinning weights")
                    })?;
                    title = format!("{title}, keyframe {f} of {count}");
                    Some(autorig::motion::gltf_anim::pose(
                        positions,
                        &loaded.skeleton,
                        w,
                        &local,
                        root,
                    ))
                }
            };
            let (positions, skeleton) = match &posed {
                Some((v, s)) => (v, s),
                None => (positions, &loaded.skeleton),
            };
            let params = autorig::preview::PreviewParams {
                width: *width,
                height: *height,
                weights: weights.clone(),
                skeleton: !no_skeleton,
                title,
            };
            let img = autorig::preview::render(
                positions,
                triangles,
                skeleton,
                loaded.weights.as_deref(),
                &params,
                backend.gpu.as_ref(),
            )?;
            notices(&cli, &backend, &Spinner::new(true));
            autorig::output::write_atomic(output, &img.png()?)?;
            if !cli.quiet {
                eprintln!(
                    "{}: {}×{} preview of {} joints (rendered on {})",
                    output.display(),
                    img.width,
                    img.height,
                    loaded.skeleton.joints.len(),
                    img.backend
                );
            }
        }
        Command::Eval {
            pred,
            reference,
            json,
        } => {
            use autorig::skeleton::eval::{evaluate_rigs, load_rig};
            let p = load_rig(pred)?;
            let r = load_rig(reference)?;
            let s = evaluate_rigs(&p, &r);
            if *json {
                emit(&format!("{}\n", serde_json::to_string_pretty(&s)?))?;
            } else {
                let mut t = format!(
                    "{} against {}\n  joints      {} predicted, {} reference\n  CD-J2J      {:.4}\n  CD-J2B      {:.4}\n  CD-B2B      {:.4}\n",
                    pred.display(),
                    reference.display(),
                    s.predicted_joints,
                    s.reference_joints,
                    s.cd_j2j,
                    s.cd_j2b,
                    s.cd_b2b
                );
                t += &format!(
                    "  named       {} matched, mean {:.4}, max {:.4}\n",
                    s.named.len(),
                    s.named_mean,
                    s.named_max
                );
                for e in &s.named {
                    t += &format!("    {:<18} {:.4}\n", e.name, e.error);
                }
                if !s.missing.is_empty() {
                    t += &format!("  missing     {}\n", s.missing.join(", "));
                }
                if let Some(f) = s.inside_fraction {
                    t += &format!("  inside      {:.0}% of predicted joints\n", 100.0 * f);
                }
                match &s.skin {
                    Some(k) => {
                        t += &format!(
                            "  skinning    L1 {:.4} per vertex, largest entry difference {:.1e}, influence precision {:.3} / recall {:.3} (weights ≥ {}, joints matched by {}, {} vertices)\n",
                            k.l1_mean, k.max_abs_diff, k.precision, k.recall, k.threshold, k.matched_by, k.vertices
                        );
                        let top: Vec<String> = k
                            .l1_by_joint
                            .iter()
                            .take(5)
                            .map(|(n, x)| format!("{n} {x:.3}"))
                            .collect();
                        t += &format!("    largest shares of L1: {}\n", top.join(", "));
                    }
                    None => match (p.weights.is_some(), r.weights.is_some()) {
                        (true, true) => t += "  skinning    not scored: the two skeletons share neither joint names nor canonical names\n",
                        (true, false) | (false, true) => t += "  skinning    not scored: only one of the two rigs has weights\n",
                        (false, false) => {}
                    },
                }
                emit(&t)?;
            }
        }
        Command::Bench {
            sizes,
            mesh,
            work,
            json,
            proxy,
        } => {
            proxy_params(*proxy)?;
            let exe = std::env::current_exe()?;
            let report = autorig::bench::run(
                &exe,
                &autorig::bench::BenchParams {
                    sizes: sizes.clone(),
                    backend: cli.backend,
                    mesh: mesh.clone(),
                    work: work.clone(),
                    proxy: *proxy,
                },
                !cli.quiet,
            )?;
            emit_report(&report, *json)?;
        }
        Command::Refine {
            mesh: path,
            vertices,
            output,
        } => {
            guard_outputs(&[path], &[output], false)?;
            let mesh = load(&cli, path)?;
            let c = autorig::mesh::clean::clean(&mesh);
            let t = Instant::now();
            let (p, f) = autorig::testing::refine_to(&c.positions, &c.triangles, *vertices);
            autorig::output::write_atomic(output, &autorig::output::ply_bytes(&p, &f))?;
            if !cli.quiet {
                eprintln!(
                    "{}: {} -> {} vertices, {} triangles in {:.2} s",
                    output.display(),
                    c.positions.len(),
                    p.len(),
                    f.len(),
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
    Ok(())
}

/// The stage spinner on stderr: hidden with `--quiet`, and by indicatif when stderr is not a
/// terminal.
struct Spinner(indicatif::ProgressBar);

impl Spinner {
    fn new(quiet: bool) -> Spinner {
        if quiet {
            return Spinner(indicatif::ProgressBar::hidden());
        }
        let pb =
            indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}") {
            pb.set_style(style);
        }
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        Spinner(pb)
    }
}

impl autorig::rig::Progress for Spinner {
    fn stage(&self, name: &str) {
        self.0.set_message(name.to_string());
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        // An error on the way out must not leave a half-drawn line above its message.
        self.0.finish_and_clear();
    }
}

/// Prints a report as pretty JSON or as its text form.
fn emit_report<R: serde::Serialize + std::fmt::Display>(report: &R, json: bool) -> Result<()> {
    if json {
        emit(&format!("{}\n", serde_json::to_string_pretty(report)?))
    } else {
        emit(&report.to_string())
    }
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
    let result = run(cli);
    // Diagnostics and tests: the process's own peak resident memory (VmHWM), which a parent's
    // `wait4` cannot give exactly (a child's maximum includes the parent's memory at the fork).
    if let Some(f) = std::env::var_os("AUTORIG_PEAK_MEMORY_FILE") {
        if let Some(b) = autorig::rig::peak_memory_bytes() {
            let _ = std::fs::write(f, format!("{b}\n"));
        }
    }
    if let Err(e) = result {
        let code = e
            .downcast_ref::<autorig::Error>()
            .map_or(1, autorig::Error::exit_code);
        eprintln!("error: {e}");
        std::process::exit(code);
    }
}

/// `rig --skin-system DIR`: A = L + D as CSR and B, as .npy files.
fn write_skin_system(dir: &std::path::Path, sys: &autorig::skin::HeatSystem) -> anyhow::Result<()> {
    use autorig::output::{npy_bytes, write_atomic};
    std::fs::create_dir_all(dir).map_err(|e| autorig::Error::Io {
        path: dir.to_path_buf(),
        message: format!("cannot create folder: {e}"),
    })?;
    let a = &sys.matrix;
    let n = a.n;
    write_atomic(&dir.join("A_indptr.npy"), &npy_bytes(&[n + 1], &a.row_ptr))?;
    write_atomic(&dir.join("A_indices.npy"), &npy_bytes(&[a.nnz()], &a.col))?;
    write_atomic(&dir.join("A_data.npy"), &npy_bytes(&[a.nnz()], &a.val))?;
    write_atomic(
        &dir.join("B.npy"),
        &npy_bytes(&[sys.rhs.len() / n, n], &sys.rhs),
    )?;
    Ok(())
}
