//! `autorig rig DIR -o OUTDIR`: every mesh file under a folder rigged into another, one child
//! `autorig rig` process per file (as `bench` runs its rows: a crash, an abort or the
//! out-of-memory killer takes one file, never the run, and each file's memory goes back when it
//! ends), `--jobs` of them at a time, resumable, with a summary of every file.
//!
//! The per-file flags the user gave (`--force`, `--proxy`, `--method`, `--bvh`, …) are passed
//! to each child as they were typed, read back from the command line through clap, so every
//! flag of the single-file `rig` works here with the same meaning. `--report` and `--preview`
//! name folders here: each file's report and picture go there under its relative path.

use super::Global;
use anyhow::Result;
use autorig::mesh::library::{self, Shard};
use autorig::output::write_atomic;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The flags that only a folder input takes.
#[derive(clap::Args)]
pub struct BatchArgs {
    /// With a folder as input: rig this many files at a time, each in its own process
    /// (default 1; memory grows with it: each holds its own mesh).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// With a folder as input: rig only every N-th file of the sorted list, from the I-th
    /// (I in 0..N), and write summary.shard-I-of-N.json/.csv; N machines with I = 0..N-1
    /// rig the folder once between them (see docs/batch.md).
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// With a folder as input: the outputs' extension (default glb; json writes skeletons, vrm
    /// VRM 1.0 avatars).
    #[arg(long, value_name = "EXT")]
    ext: Option<String>,
}

/// The `rig` arguments the batch handles itself: everything else the user typed goes to each
/// child unchanged.
const OWN: &[&str] = &[
    "mesh", "output", "report", "preview", "jobs", "shard", "ext",
];

/// What became of one file.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
enum Status {
    Rigged,
    Skipped,
    Failed,
    Refused,
}

/// One row of the summary.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
struct Row {
    /// The input, relative to the input folder (`/`-separated).
    file: String,
    /// The output, relative to the output folder.
    output: String,
    status: Status,
    /// Joints in the written rig (a skipped file's from the previous summary, if any).
    joints: Option<usize>,
    /// The humanoid checks' confidence (a refused file's too; none for the NCV method or a
    /// given skeleton).
    confidence: Option<f64>,
    /// Wall time of the file's process.
    seconds: f64,
    /// The one-line error of a failed or refused file.
    error: Option<String>,
    /// The warnings of a rigged file (eigen-solves that stopped short, say).
    warnings: Vec<String>,
}

/// The summary file's contents.
#[derive(serde::Serialize, serde::Deserialize)]
struct Summary {
    input: String,
    output: String,
    shard: Option<String>,
    counts: Counts,
    files: Vec<Row>,
}

#[derive(serde::Serialize, serde::Deserialize, Default)]
struct Counts {
    files: usize,
    rigged: usize,
    skipped: usize,
    failed: usize,
    refused: usize,
}

/// One file to rig: its paths and what to run.
struct Job {
    rel: String,
    out_rel: String,
    input: PathBuf,
    output: PathBuf,
    report: PathBuf,
    preview: Option<PathBuf>,
}

impl BatchArgs {
    /// Refuses the folder-only flags with a single file.
    pub fn refuse_for_a_file(&self) -> Result<()> {
        for (given, flag) in [
            (self.jobs.is_some(), "--jobs"),
            (self.shard.is_some(), "--shard"),
            (self.ext.is_some(), "--ext"),
        ] {
            if given {
                return Err(autorig::Error::argument(format!(
                    "{flag} needs a folder as input (autorig rig DIR/ -o OUTDIR/)"
                ))
                .into());
            }
        }
        Ok(())
    }

    /// Rigs every mesh file under `dir` into `out`; `reports` and `previews` are folders
    /// for each file's report and picture. Errs (exit 1) when any file failed or was refused.
    pub fn run(
        &self,
        g: &Global,
        dir: &Path,
        out: &Path,
        reports: Option<&Path>,
        previews: Option<&Path>,
    ) -> Result<()> {
        let forwarded = forwarded_flags()?;
        let ext = self.ext.as_deref().unwrap_or("glb").trim_start_matches('.');
        let jobs = self.jobs.unwrap_or(1);
        if jobs == 0 {
            return Err(autorig::Error::argument("--jobs must be at least 1").into());
        }
        check_folders(dir, out, reports, previews)?;
        let mut exclude = vec![out.to_path_buf()];
        exclude.extend(reports.map(Path::to_path_buf));
        exclude.extend(previews.map(Path::to_path_buf));
        let all = library::mesh_files(dir, &exclude)?;
        if all.is_empty() {
            return Err(autorig::Error::argument(format!(
                "{}: no mesh files in this folder or below it (.obj .gltf .glb .ply .stl .off .fbx)",
                dir.display()
            ))
            .into());
        }
        create_folders(out, reports, previews)?;
        let outs = library::output_paths(&all, ext);
        let (files, outs) = match self.shard {
            Some(s) => (s.take(all), s.take(outs)),
            None => (all, outs),
        };
        let temp = tempfile::tempdir()?;
        let list: Vec<Job> = files
            .iter()
            .zip(&outs)
            .enumerate()
            .map(|(k, (f, o))| Job {
                rel: library::slash_text(f),
                out_rel: library::slash_text(o),
                input: dir.join(f),
                output: out.join(o),
                report: reports.map_or_else(
                    || temp.path().join(format!("{k}.json")),
                    |r| r.join(o.with_extension("report.json")),
                ),
                preview: previews.map(|p| p.join(o.with_extension("png"))),
            })
            .collect();

        let stem = match self.shard {
            Some(s) => format!("summary.shard-{}-of-{}", s.index, s.count),
            None => "summary".to_string(),
        };
        let previous = previous_rows(&out.join(format!("{stem}.json")));
        let mut rows: Vec<Option<Row>> = vec![None; list.len()];
        let mut todo = Vec::new();
        for (k, j) in list.iter().enumerate() {
            let mut wanted = vec![j.output.clone()];
            if reports.is_some() {
                wanted.push(j.report.clone());
            }
            wanted.extend(j.preview.clone());
            if library::up_to_date(&j.input, &wanted) {
                let before = previous.get(&j.rel);
                rows[k] = Some(Row {
                    file: j.rel.clone(),
                    output: j.out_rel.clone(),
                    status: Status::Skipped,
                    joints: before.and_then(|r| r.joints),
                    confidence: before.and_then(|r| r.confidence),
                    seconds: 0.0,
                    error: None,
                    warnings: Vec::new(),
                });
            } else {
                todo.push(k);
            }
        }
        if !g.quiet {
            let shard = self
                .shard
                .map_or_else(String::new, |s| format!(" (shard {s})"));
            eprintln!(
                "{} files{shard}: {} up to date (skipped: each output is newer than its input), {} to rig, {} at a time",
                list.len(),
                list.len() - todo.len(),
                todo.len(),
                jobs.min(todo.len().max(1))
            );
        }
        let child = Child::new(g, jobs, forwarded)?;
        let done = std::sync::atomic::AtomicUsize::new(0);
        let next = std::sync::atomic::AtomicUsize::new(0);
        let results = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|s| {
            for _ in 0..jobs.min(todo.len()) {
                s.spawn(|| loop {
                    let t = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&k) = todo.get(t) else { break };
                    let row = child.rig(&list[k]);
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    if !g.quiet {
                        eprintln!("[{n}/{}] {}", todo.len(), progress_line(&row));
                    }
                    results
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((k, row));
                });
            }
        });
        for (k, row) in results.into_inner().unwrap_or_else(|e| e.into_inner()) {
            rows[k] = Some(row);
        }
        let rows: Vec<Row> = rows.into_iter().flatten().collect();
        let summary = summarise(dir, out, self.shard, rows);
        let json_path = out.join(format!("{stem}.json"));
        let csv_path = out.join(format!("{stem}.csv"));
        write_atomic(
            &json_path,
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        write_atomic(&csv_path, csv(&summary.files).as_bytes())?;
        let c = &summary.counts;
        if !g.quiet {
            super::emit::emit(&format!(
                "{} files: {} rigged, {} skipped, {} failed, {} refused; summary in {} and {}\n",
                c.files,
                c.rigged,
                c.skipped,
                c.failed,
                c.refused,
                json_path.display(),
                csv_path.display()
            ))?;
        }
        if c.failed + c.refused > 0 {
            // Not an autorig::Error: the batch ran to its end, exit code 1.
            anyhow::bail!(
                "{} of {} files not rigged ({} failed, {} refused): see {}",
                c.failed + c.refused,
                c.files,
                c.failed,
                c.refused,
                json_path.display()
            );
        }
        Ok(())
    }
}

/// The output folder is not the input one, and the output, report and preview folders are
/// folders where they exist (nothing is created before the request is known to be good).
fn check_folders(
    dir: &Path,
    out: &Path,
    reports: Option<&Path>,
    previews: Option<&Path>,
) -> Result<()> {
    for p in [Some(out), reports, previews].into_iter().flatten() {
        if p.exists() && !p.is_dir() {
            return Err(autorig::Error::argument(format!(
                "{}: with a folder as input, -o, --report and --preview name folders, and this is a file",
                p.display()
            ))
            .into());
        }
    }
    if let (Ok(d), Ok(o)) = (std::fs::canonicalize(dir), std::fs::canonicalize(out)) {
        if d == o {
            return Err(autorig::Error::argument(format!(
                "{}: the output folder is the input folder; choose another -o (the outputs would \
                 be read as inputs next time)",
                out.display()
            ))
            .into());
        }
    }
    Ok(())
}

/// Creates the output, report and preview folders where they are missing.
fn create_folders(out: &Path, reports: Option<&Path>, previews: Option<&Path>) -> Result<()> {
    for p in [Some(out), reports, previews].into_iter().flatten() {
        std::fs::create_dir_all(p).map_err(|e| autorig::Error::Io {
            path: p.to_path_buf(),
            message: format!("cannot create folder: {e}"),
        })?;
    }
    Ok(())
}

/// The flags the user typed for `rig` that are not the batch's own, as they were typed, for
/// each child: read back from the process's command line with clap.
fn forwarded_flags() -> Result<Vec<OsString>> {
    use clap::CommandFactory;
    let cmd = super::Cli::command();
    let m = cmd.clone().try_get_matches_from(std::env::args_os())?;
    let (Some(rig), Some(sub)) = (cmd.find_subcommand("rig"), m.subcommand_matches("rig")) else {
        return Ok(Vec::new());
    };
    if sub.value_source("skin_system") == Some(clap::parser::ValueSource::CommandLine) {
        return Err(autorig::Error::argument(
            "--skin-system writes one file's linear system: it takes a single mesh, not a folder",
        )
        .into());
    }
    let mut out = Vec::new();
    for arg in rig.get_arguments() {
        let id = arg.get_id().as_str();
        if OWN.contains(&id) || sub.value_source(id) != Some(clap::parser::ValueSource::CommandLine)
        {
            continue;
        }
        let Some(long) = arg.get_long() else { continue };
        if arg.get_action().takes_values() {
            for v in sub.get_raw(id).into_iter().flatten() {
                out.push(OsString::from(format!("--{long}")));
                out.push(v.to_os_string());
            }
        } else {
            out.push(OsString::from(format!("--{long}")));
        }
    }
    // A clip every file would fail on is refused once, before any work.
    if let Some(bvh) = sub.get_raw("bvh").and_then(|mut v| v.next()) {
        autorig::motion::bvh::Bvh::load(Path::new(bvh))?;
    }
    Ok(out)
}

/// How each file's process is started.
struct Child {
    exe: PathBuf,
    globals: Vec<OsString>,
    forwarded: Vec<OsString>,
    /// RAYON_NUM_THREADS for each child when several run at once and the user set none.
    threads: Option<String>,
}

impl Child {
    fn new(g: &Global, jobs: usize, forwarded: Vec<OsString>) -> Result<Child> {
        use clap::ValueEnum;
        let exe = std::env::current_exe().map_err(|e| autorig::Error::Io {
            path: PathBuf::from("autorig"),
            message: format!("cannot find the running executable: {e}"),
        })?;
        let backend = g
            .backend
            .to_possible_value()
            .map_or_else(|| "auto".to_string(), |v| v.get_name().to_string());
        let globals = [
            "--backend",
            &backend,
            "--max-vertices",
            &g.max_vertices.to_string(),
            "-q",
        ]
        .map(OsString::from)
        .to_vec();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = (jobs > 1 && std::env::var_os("RAYON_NUM_THREADS").is_none())
            .then(|| (cores / jobs).max(1).to_string());
        Ok(Child {
            exe,
            globals,
            forwarded,
            threads,
        })
    }

    /// Rigs one file in a child process; the row says what came of it.
    fn rig(&self, j: &Job) -> Row {
        let started = std::time::Instant::now();
        let mut row = Row {
            file: j.rel.clone(),
            output: j.out_rel.clone(),
            status: Status::Failed,
            joints: None,
            confidence: None,
            seconds: 0.0,
            error: None,
            warnings: Vec::new(),
        };
        for p in [Some(&j.output), Some(&j.report), j.preview.as_ref()]
            .into_iter()
            .flatten()
        {
            if let Some(parent) = p.parent() {
                if let Err(e) = std::fs::create_dir_all(parent) {
                    row.error = Some(format!("{}: cannot create folder: {e}", parent.display()));
                    return row;
                }
            }
        }
        let mut cmd = std::process::Command::new(&self.exe);
        cmd.args(&self.globals)
            .arg("rig")
            .arg(&j.input)
            .arg("-o")
            .arg(&j.output)
            .arg("--report")
            .arg(&j.report);
        if let Some(p) = &j.preview {
            cmd.arg("--preview").arg(p);
        }
        cmd.args(&self.forwarded).stdin(std::process::Stdio::null());
        if let Some(t) = &self.threads {
            cmd.env("RAYON_NUM_THREADS", t);
        }
        let out = cmd.output();
        row.seconds = started.elapsed().as_secs_f64();
        let out = match out {
            Ok(o) => o,
            Err(e) => {
                row.error = Some(format!("{}: cannot start: {e}", self.exe.display()));
                return row;
            }
        };
        let stderr = String::from_utf8_lossy(&out.stderr);
        row.warnings = stderr
            .lines()
            .filter_map(|l| l.strip_prefix("warning: "))
            .map(str::to_string)
            .collect();
        if out.status.success() {
            row.status = Status::Rigged;
            row.joints = joints_in(&j.output);
            row.confidence = std::fs::read(&j.report)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v["humanoid"]["confidence"].as_f64());
            return row;
        }
        let error = stderr
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("error: "))
            .map(str::to_string)
            .unwrap_or_else(|| ended(out.status));
        // The pipeline's refusal of a mesh that does not look like a humanoid.
        if let Some(rest) = error.split(": not a humanoid (confidence ").nth(1) {
            row.status = Status::Refused;
            row.confidence = rest.split([':', ')']).next().and_then(|c| c.parse().ok());
        }
        row.error = Some(error);
        row
    }
}

/// How a process that printed no error ended.
fn ended(status: std::process::ExitStatus) -> String {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        match status.signal() {
            Some(9) => return "killed (signal 9: out of memory?)".to_string(),
            Some(s) => return format!("killed by signal {s}"),
            None => {}
        }
    }
    format!(
        "exited with status {} and no message",
        status.code().unwrap_or(-1)
    )
}

/// The number of joints in a written rig: a glTF's (.glb, .gltf, .vrm) first skin, or a
/// skeleton JSON's joints.
fn joints_in(path: &Path) -> Option<usize> {
    let bytes = std::fs::read(path).ok()?;
    let json = if bytes.starts_with(b"glTF") && bytes.len() >= 20 {
        let len = u32::from_le_bytes(bytes[12..16].try_into().ok()?) as usize;
        bytes.get(20..20 + len)?
    } else {
        &bytes[..]
    };
    let v: serde_json::Value = serde_json::from_slice(json).ok()?;
    v["skins"][0]["joints"]
        .as_array()
        .or_else(|| v["joints"].as_array())
        .map(Vec::len)
}

/// The previous summary's rows by file, for the figures of files skipped this time.
fn previous_rows(path: &Path) -> std::collections::HashMap<String, Row> {
    std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice::<Summary>(&b).ok())
        .map(|s| {
            s.files
                .into_iter()
                .filter(|r| matches!(r.status, Status::Rigged | Status::Skipped))
                .map(|r| (r.file.clone(), r))
                .collect()
        })
        .unwrap_or_default()
}

/// One progress line on stderr.
fn progress_line(r: &Row) -> String {
    match r.status {
        Status::Rigged => {
            let conf = r
                .confidence
                .map_or_else(String::new, |c| format!(", confidence {c:.2}"));
            let joints = r
                .joints
                .map_or_else(String::new, |n| format!(": {n} joints"));
            let warn = match r.warnings.len() {
                0 => String::new(),
                n => format!(" ({n} warnings: {})", r.warnings.join("; ")),
            };
            format!(
                "rigged {} -> {}{joints}{conf}, {:.1} s{warn}",
                r.file, r.output, r.seconds
            )
        }
        _ => format!(
            "{} {} ({:.1} s): {}",
            if r.status == Status::Refused {
                "refused"
            } else {
                "failed"
            },
            r.file,
            r.seconds,
            r.error.as_deref().unwrap_or("")
        ),
    }
}

fn summarise(dir: &Path, out: &Path, shard: Option<Shard>, files: Vec<Row>) -> Summary {
    let mut counts = Counts {
        files: files.len(),
        ..Default::default()
    };
    for r in &files {
        *match r.status {
            Status::Rigged => &mut counts.rigged,
            Status::Skipped => &mut counts.skipped,
            Status::Failed => &mut counts.failed,
            Status::Refused => &mut counts.refused,
        } += 1;
    }
    Summary {
        input: dir.display().to_string(),
        output: out.display().to_string(),
        shard: shard.map(|s| s.to_string()),
        counts,
        files,
    }
}

/// The rows as CSV (RFC 4180: a field with a comma, quote or line break is quoted).
fn csv(rows: &[Row]) -> String {
    fn field(s: &str) -> String {
        if s.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    }
    let mut text = String::from("file,output,status,joints,confidence,seconds,error,warnings\n");
    for r in rows {
        let status = serde_json::to_value(r.status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let cells = [
            field(&r.file),
            field(&r.output),
            status,
            r.joints.map_or_else(String::new, |n| n.to_string()),
            r.confidence.map_or_else(String::new, |c| format!("{c:.4}")),
            format!("{:.3}", r.seconds),
            field(r.error.as_deref().unwrap_or("")),
            field(&r.warnings.join(" | ")),
        ];
        text += &cells.join(",");
        text.push('\n');
    }
    text
}
