//! `autorig bench`: the whole rig, end to end, on meshes of growing size, one table.
//!
//! Each mesh is a real scan refined by longest-edge bisection ([`autorig::mesh::refine::refine_to`]) to
//! the requested vertex count and cached as PLY in the work folder. Each (size, backend) runs as
//! its own child process — `autorig --backend B -q rig MESH -o OUT.glb --report R.json --force` —
//! so that its peak memory is its own (the child's `VmHWM`, in the report) and a crash or an
//! out-of-memory kill in one size does not take the table with it. The rows are read back from
//! the children's reports.

use autorig::{Error, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Parameters of [`run`].
#[derive(Clone, Debug)]
pub struct BenchParams {
    /// Vertex counts, ascending.
    pub sizes: Vec<usize>,
    /// Backends: `cpu`, `gpu`, `both`; `auto` means the CPU (lavapipe counts as an adapter, and
    /// its 1M-vertex rows take hours).
    pub backend: autorig::pipeline::BackendChoice,
    /// The mesh to refine; `None` picks, per size, the largest of [`default_bases`] that is
    /// not larger than the size.
    pub mesh: Option<PathBuf>,
    /// Where refined meshes, outputs and reports go.
    pub work: PathBuf,
    /// The children's `--proxy N` (0: every vertex rigged as it is).
    pub proxy: usize,
}

/// One row: a size on a backend.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    /// The refined mesh.
    pub mesh: String,
    /// The base mesh's name (file stem) it was refined from.
    pub base: String,
    /// Its vertex count.
    pub vertices: usize,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// Seconds: load, clean, operators, eigs, skeleton, skin, export, total (the child's own
    /// count, start to report).
    pub load_s: f64,
    /// See `load_s`.
    pub clean_s: f64,
    /// Simplifying to the proxy (0 without one).
    pub proxy_s: f64,
    /// Vertices of the proxy the rig was made on (`None`: every vertex).
    pub proxy_vertices: Option<usize>,
    /// See `load_s`.
    pub operators_s: f64,
    /// See `load_s`.
    pub eigs_s: f64,
    /// See `load_s`.
    pub skeleton_s: f64,
    /// See `load_s`.
    pub skin_s: f64,
    /// See `load_s`.
    pub export_s: f64,
    /// See `load_s`.
    pub total_s: f64,
    /// Wall time of the child process as seen from here (includes process start and exit).
    pub wall_s: f64,
    /// The child's peak resident memory, bytes.
    pub peak_memory_bytes: Option<u64>,
    /// Largest relative eigen-residual ‖Lφ − λMφ‖ / (|λ|·‖Mφ‖).
    pub eigen_residual_max: f64,
    /// Eigen-solve operator applications (Lanczos on the CPU, LOBPCG with its device PCG on the GPU).
    pub lanczos_applications: u64,
    /// The skinning solver (Cholesky, or the GPU's CG with its iterations).
    pub skin_solver: String,
    /// The skinning solve's largest relative residual.
    pub skin_residual_max: f64,
    /// GPU rows: the child report's `device` object in short.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<DeviceRow>,
}

/// A GPU row's device figures (from the child's `--report`, see `autorig::pipeline::DeviceReport`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceRow {
    /// Adapter name.
    pub adapter: String,
    /// Host → device bytes, all stages.
    pub upload_bytes: u64,
    /// Device → host bytes.
    pub download_bytes: u64,
    /// Compute dispatches.
    pub dispatches: u64,
    /// Bytes bound to the dispatches (the roofline model's traffic).
    pub bytes_moved: u64,
    /// A model: `bytes_moved` at an H100's 3.35 TB/s.
    pub modelled_h100_floor_s: f64,
    /// The stages that ran on the device (the others ran on the CPU).
    pub gpu_stages: Vec<String>,
    /// Their measured seconds, summed (upload and readback included).
    pub gpu_seconds: f64,
}

/// What [`run`] returns.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    /// The meshes the sizes were refined from.
    pub bases: Vec<String>,
    /// The rows, by size then backend.
    pub rows: Vec<BenchRow>,
    /// Per backend, between consecutive sizes of the same base: the exponent of total time.
    pub scaling: Vec<Scaling>,
}

/// How total time grows between two sizes: t ∝ n^exponent.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Scaling {
    /// Backend.
    pub backend: String,
    /// Smaller vertex count.
    pub from: usize,
    /// Larger vertex count.
    pub to: usize,
    /// log(t₂/t₁) / log(n₂/n₁) on the children's total seconds.
    pub exponent: f64,
}

/// Parses `10k`, `100k`, `1m`, `2M`, `250000` (a comma-separated list).
pub fn parse_sizes(s: &str) -> std::result::Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let lower = part.to_ascii_lowercase();
        let (num, mul) = match lower.chars().last() {
            Some('k') => (&lower[..lower.len() - 1], 1e3),
            Some('m') => (&lower[..lower.len() - 1], 1e6),
            _ => (lower.as_str(), 1.0),
        };
        let v: f64 = num
            .parse()
            .map_err(|_| format!("size '{part}' is not a number like 100k or 1m"))?;
        let n = (v * mul).round();
        if !(4.0..=50e6).contains(&n) {
            return Err(format!("size '{part}' is outside 4 .. 50m vertices"));
        }
        out.push(n as usize);
    }
    if out.is_empty() {
        return Err("no sizes given".into());
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// `100k`, `1m`, `2.5m`, `12345`.
pub fn size_label(n: usize) -> String {
    if n >= 1_000_000 && n % 100_000 == 0 {
        let m = n as f64 / 1e6;
        format!("{}m", trim(m))
    } else if n >= 1000 && n % 100 == 0 {
        format!("{}k", trim(n as f64 / 1e3))
    } else {
        n.to_string()
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.1}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

/// The default base meshes that are here: the Armadillo scan (43 243 vertices) when
/// `../shared/data` is, and the bundled CesiumMan (2 338) for sizes below the scan's.
pub fn default_bases() -> Vec<PathBuf> {
    [
        "../shared/data/scans/armadillo.obj",
        "tests/data/CesiumMan.glb",
    ]
    .iter()
    .map(PathBuf::from)
    .filter(|p| p.is_file())
    .collect()
}

/// Runs the bench with the `autorig` executable `exe`; `progress` prints a line per row on
/// stderr as it finishes.
pub fn run(exe: &Path, p: &BenchParams, progress: bool) -> Result<BenchReport> {
    let candidates = match &p.mesh {
        Some(m) => vec![m.clone()],
        None => default_bases(),
    };
    if candidates.is_empty() {
        return Err(Error::Io {
            path: "../shared/data/scans/armadillo.obj".into(),
            message: "no base mesh (neither it nor tests/data/CesiumMan.glb is here); \
                      pass --mesh FILE"
                .into(),
        });
    }
    std::fs::create_dir_all(&p.work).map_err(|e| Error::io(&p.work, &e))?;
    // Each candidate cleaned once: (path, stem, cleaned).
    let mut bases = Vec::new();
    for path in &candidates {
        let mesh = autorig::mesh::Mesh::load(path)?;
        let cleaned = autorig::mesh::clean::clean(&mesh);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mesh".into());
        bases.push((path.clone(), stem, cleaned));
    }
    use autorig::pipeline::BackendChoice;
    let backends: &[&str] = match p.backend {
        BackendChoice::Auto | BackendChoice::Cpu => &["cpu"],
        BackendChoice::Gpu => &["gpu"],
        BackendChoice::Both => &["cpu", "gpu"],
    };
    let mut rows = Vec::new();
    let mut used = Vec::new();
    for &size in &p.sizes {
        // The largest base that bisection can refine to this size.
        let Some((base, stem, cleaned)) = bases
            .iter()
            .filter(|b| b.2.positions.len() <= size)
            .max_by_key(|b| b.2.positions.len())
        else {
            let (path, _, c) = &bases[0];
            return Err(Error::InvalidMesh {
                path: path.clone(),
                message: format!(
                    "size {} is below the base mesh's {} vertices (bisection only refines); \
                     pass a smaller --mesh or larger sizes",
                    size_label(size),
                    c.positions.len()
                ),
            });
        };
        let have = cleaned.positions.len();
        if !used.contains(&base.display().to_string()) {
            used.push(base.display().to_string());
        }
        let file = p
            .work
            .join(format!("{stem}-{have}-{}.ply", size_label(size)));
        if !file.is_file() {
            let (pos, tri) =
                autorig::mesh::refine::refine_to(&cleaned.positions, &cleaned.triangles, size);
            autorig::output::write_atomic(&file, &autorig::output::ply_bytes(&pos, &tri))?;
        }
        for &b in backends {
            let mut row = child_rig(exe, p, &file, size, stem, b)?;
            row.base = stem.clone();
            if progress {
                eprintln!(
                    "bench: {} on {b}: {:.2} s",
                    file.file_name().unwrap_or_default().to_string_lossy(),
                    row.total_s
                );
            }
            rows.push(row);
        }
    }
    let mut scaling = Vec::new();
    for &b in backends {
        let r: Vec<&BenchRow> = rows.iter().filter(|r| r.backend == b).collect();
        for w in r.windows(2).filter(|w| w[0].base == w[1].base) {
            scaling.push(Scaling {
                backend: b.into(),
                from: w[0].vertices,
                to: w[1].vertices,
                exponent: (w[1].total_s / w[0].total_s).ln()
                    / (w[1].vertices as f64 / w[0].vertices as f64).ln(),
            });
        }
    }
    Ok(BenchReport {
        bases: used,
        rows,
        scaling,
    })
}

/// One row: `exe` rigs the refined mesh `file` (of `size` vertices, from base `stem`) on
/// `backend` as a child process, and the row is read back from its report.
fn child_rig(
    exe: &Path,
    p: &BenchParams,
    file: &Path,
    size: usize,
    stem: &str,
    b: &str,
) -> Result<BenchRow> {
    let out = p.work.join(format!("{stem}-{}-{b}.glb", size_label(size)));
    let rep = p.work.join(format!("{stem}-{}-{b}.json", size_label(size)));
    let _ = std::fs::remove_file(&rep);
    let t = std::time::Instant::now();
    let status = Command::new(exe)
        .args(["--backend", b, "-q", "rig"])
        .arg(file)
        .arg("-o")
        .arg(&out)
        .arg("--report")
        .arg(&rep)
        .arg("--force")
        .arg("--proxy")
        .arg(p.proxy.to_string())
        .status()
        .map_err(|e| Error::io(exe, &e))?;
    let wall_s = t.elapsed().as_secs_f64();
    if !status.success() {
        return Err(Error::numerical(format!(
            "{}: the {b} rig failed ({status})",
            file.display()
        )));
    }
    let text = std::fs::read_to_string(&rep).map_err(|e| Error::io(&rep, &e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::numerical(format!("{}: unreadable report ({e})", rep.display())))?;
    Ok(row_from_report(file, b, wall_s, &v))
}

fn row_from_report(file: &Path, backend: &str, wall_s: f64, v: &serde_json::Value) -> BenchRow {
    let f = |path: &[&str]| -> f64 {
        let mut x = v;
        for k in path {
            x = &x[*k];
        }
        x.as_f64().unwrap_or(f64::NAN)
    };
    let max = |x: &serde_json::Value| -> f64 {
        x.as_array()
            .map(|a| a.iter().filter_map(|e| e.as_f64()).fold(0.0, f64::max))
            .unwrap_or(f64::NAN)
    };
    BenchRow {
        base: String::new(),
        mesh: file
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        vertices: v["vertices"].as_u64().unwrap_or(0) as usize,
        backend: backend.into(),
        load_s: f(&["timings_s", "load"]),
        clean_s: f(&["timings_s", "clean"]),
        proxy_s: f(&["timings_s", "proxy"]),
        proxy_vertices: v["proxy"]["vertices"].as_u64().map(|n| n as usize),
        operators_s: f(&["timings_s", "operators"]),
        eigs_s: f(&["timings_s", "eigs"]),
        skeleton_s: f(&["timings_s", "skeleton"]),
        skin_s: f(&["timings_s", "skin"]),
        export_s: f(&["timings_s", "export"]),
        total_s: f(&["timings_s", "total"]),
        wall_s,
        peak_memory_bytes: v["peak_memory_bytes"].as_u64(),
        eigen_residual_max: max(&v["eigen"]["residuals"]),
        lanczos_applications: v["eigen"]["lanczos"]["applications"].as_u64().unwrap_or(0),
        skin_solver: v["skin"]["solver"].as_str().unwrap_or("").to_string(),
        skin_residual_max: f(&["skin", "relative_residual_max"]),
        device: device_row(&v["device"]),
    }
}

fn device_row(d: &serde_json::Value) -> Option<DeviceRow> {
    let total = |k: &str| d["total"][k].as_u64().unwrap_or(0);
    let on_gpu = || {
        d["stages"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|s| s["backend"] == "gpu")
    };
    Some(DeviceRow {
        adapter: d["adapter"].as_str()?.to_string(),
        upload_bytes: total("upload_bytes"),
        download_bytes: total("download_bytes"),
        dispatches: total("dispatches"),
        bytes_moved: total("bytes_moved"),
        modelled_h100_floor_s: d["modelled_h100_floor_s"].as_f64().unwrap_or(f64::NAN),
        gpu_stages: on_gpu()
            .filter_map(|s| s["stage"].as_str().map(str::to_string))
            .collect(),
        gpu_seconds: on_gpu().filter_map(|s| s["seconds"].as_f64()).sum(),
    })
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "autorig bench: {} refined by longest-edge bisection",
            self.bases.join(", ")
        )?;
        writeln!(
            f,
            "| mesh | vertices | backend | load | clean | proxy | operators | eigs | skeleton | skin | export | total | peak memory | eigen residual | operator applications | skin solve |"
        )?;
        writeln!(
            f,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )?;
        for r in &self.rows {
            let mem = r
                .peak_memory_bytes
                .map_or("—".into(), |b| format!("{:.0} MiB", b as f64 / 1048576.0));
            writeln!(
                f,
                "| {} | {} | {} | {:.2} s | {:.2} s | {} | {:.2} s | {:.2} s | {:.2} s | {:.2} s | {:.2} s | **{:.2} s** | {} | {:.1e} | {} | {} (residual {:.1e}) |",
                r.mesh,
                r.vertices,
                r.backend,
                r.load_s,
                r.clean_s,
                match r.proxy_vertices {
                    Some(n) => format!("{:.2} s ({n} vertices)", r.proxy_s),
                    None => "—".into(),
                },
                r.operators_s,
                r.eigs_s,
                r.skeleton_s,
                r.skin_s,
                r.export_s,
                r.total_s,
                mem,
                r.eigen_residual_max,
                r.lanczos_applications,
                r.skin_solver,
                r.skin_residual_max
            )?;
        }
        let gpu_rows: Vec<_> = self
            .rows
            .iter()
            .filter_map(|r| r.device.as_ref().map(|d| (r, d)))
            .collect();
        if !gpu_rows.is_empty() {
            writeln!(
                f,
                "\nDevice traffic of the GPU rows; the H100 floor is a model (bytes moved at 3.35 TB/s), not a measurement:"
            )?;
            writeln!(
                f,
                "| mesh | adapter | stages on the device | upload | download | dispatches | bytes moved | modelled H100 floor | measured device stages |"
            )?;
            writeln!(f, "|---|---|---|---|---|---|---|---|---|")?;
            let mib = |b: u64| format!("{:.1} MiB", b as f64 / 1048576.0);
            for (r, d) in gpu_rows {
                writeln!(
                    f,
                    "| {} | {} | {} | {} | {} | {} | {} | {:.2} ms | {:.2} s |",
                    r.mesh,
                    d.adapter,
                    d.gpu_stages.join(", "),
                    mib(d.upload_bytes),
                    mib(d.download_bytes),
                    d.dispatches,
                    mib(d.bytes_moved),
                    d.modelled_h100_floor_s * 1e3,
                    d.gpu_seconds
                )?;
            }
        }
        for s in &self.scaling {
            writeln!(
                f,
                "scaling ({}): {} → {} vertices: total time ∝ n^{:.2}",
                s.backend, s.from, s.to, s.exponent
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_print() {
        assert_eq!(
            parse_sizes("1m, 10k,100K,2M").unwrap(),
            vec![10_000, 100_000, 1_000_000, 2_000_000]
        );
        assert_eq!(parse_sizes("250000").unwrap(), vec![250_000]);
        assert!(parse_sizes("ten").is_err());
        assert!(parse_sizes("").is_err());
        assert!(parse_sizes("1").is_err());
        assert_eq!(size_label(10_000), "10k");
        assert_eq!(size_label(2_500_000), "2.5m");
        assert_eq!(size_label(1_000_000), "1m");
        assert_eq!(size_label(12_345), "12345");
    }
}

/// `autorig bench`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Vertex counts (comma-separated: 10k,100k,1m,2m)
    #[arg(long, default_value = "100k,1m", value_parser = parse_sizes)]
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
}

/// `autorig bench`.
pub fn run_command(g: &super::Global, a: &Args) -> anyhow::Result<()> {
    super::args::proxy_params(a.proxy)?;
    let exe = std::env::current_exe()?;
    let report = run(
        &exe,
        &BenchParams {
            sizes: a.sizes.clone(),
            backend: g.backend,
            mesh: a.mesh.clone(),
            work: a.work.clone(),
            proxy: a.proxy,
        },
        !g.quiet,
    )?;
    super::emit::emit_report(&report, a.json)
}
