//! Shared test helpers: fixture paths, the GPU-or-skip rule, visible reporting.

use autorig::gpu::GpuContext;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// `tests/data/<name>`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// `../shared/data/<rel>` if the shared data folder exists beside the checkout (callers report
/// themselves skipped otherwise). Under `AUTORIG_REQUIRE_DATA=1` (CI, where the data is
/// present) a missing file is a failure instead of a skip.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    if !p.exists() && std::env::var("AUTORIG_REQUIRE_DATA").as_deref() == Ok("1") {
        panic!("AUTORIG_REQUIRE_DATA=1 but {} is missing", p.display());
    }
    p.exists().then_some(p)
}

/// Writes a line to the real stderr, bypassing libtest's capture, so that skips and GPU
/// parity figures are visible in every test run.
pub fn report(line: &str) {
    let mut e = std::io::stderr().lock();
    let _ = writeln!(e, "{line}");
}

/// Reports a test as skipped, visibly, and returns `None`. Under `AUTORIG_REQUIRE_GPU=1` a
/// missing GPU is a failure instead.
pub fn skip<T>(test: &str, why: &str) -> Option<T> {
    report(&format!("SKIPPED {test}: {why}"));
    None
}

/// The shared GPU context, or `None` (reported as a skip) when there is no adapter.
/// With `AUTORIG_REQUIRE_GPU=1` a missing adapter panics, so CI can never skip GPU tests.
pub fn gpu(test: &str) -> Option<&'static GpuContext> {
    static CTX: OnceLock<Result<GpuContext, String>> = OnceLock::new();
    match CTX.get_or_init(|| GpuContext::new().map_err(|e| e.to_string())) {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("AUTORIG_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("{test}: AUTORIG_REQUIRE_GPU=1 but no GPU is usable: {e}");
            }
            skip(test, &format!("no GPU adapter ({e})"))
        }
    }
}

/// Rig parameters for the skeleton alone (no skinning): the default method, proxy and checks.
pub fn skeleton_only() -> autorig::RigParams {
    autorig::RigParams {
        skin: None,
        ..Default::default()
    }
}

/// Runs the `autorig` binary with `args`; returns (exit code, stdout, stderr).
pub fn autorig(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
        .args(args)
        .output()
        .expect("autorig binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Stderr's lines. (Drivers' own complaints, such as Mesa's about `XDG_RUNTIME_DIR`, are not
/// filtered: the binary must not let them through.)
pub fn our_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().collect()
}

/// Runs the Khronos glTF validator on `path` when `AUTORIG_GLTF_VALIDATOR` names the Node
/// wrapper (`.ci/run` sets it) and asserts 0 errors and 0 warnings; otherwise says it did not run.
pub fn validate_gltf(what: &str, path: &Path) {
    match std::env::var("AUTORIG_GLTF_VALIDATOR") {
        Ok(script) => {
            let out = std::process::Command::new("node")
                .arg(&script)
                .arg(path)
                .output()
                .expect("node runs");
            let text = String::from_utf8_lossy(&out.stdout);
            report(&format!("glTF validator on {what}: {text}"));
            assert!(
                out.status.success() && text.contains("\"warnings\":0"),
                "{what}: {text}"
            );
        }
        Err(_) => report(&format!(
            "{what}: Khronos validator not run (set AUTORIG_GLTF_VALIDATOR)"
        )),
    }
}

/// `autorig --backend cpu rig MESH -o OUT EXTRA…`, asserting it succeeds.
pub fn rig_cpu(mesh: &Path, out: &Path, extra: &[&str]) {
    rig_on("cpu", mesh, out, extra)
}

/// `autorig --backend BACKEND rig MESH -o OUT EXTRA…`, asserting it succeeds.
pub fn rig_on(backend: &str, mesh: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "--backend",
        backend,
        "rig",
        mesh.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = autorig(&args);
    assert_eq!(code, 0, "{err}");
}

/// `autorig eval PRED REF --json`, asserting it succeeds; the scores.
pub fn eval_json(pred: &Path, reference: &Path) -> serde_json::Value {
    let (code, json, err) = autorig(&[
        "eval",
        pred.to_str().unwrap(),
        reference.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&json).unwrap()
}

/// Runs `tests/tools/SCRIPT` in headless Blender on `file` when `AUTORIG_BLENDER` names the
/// binary (CI sets it): returns (success, the script's `TAG {...}` line), or `None` when Blender
/// is not configured (the caller reports the skip).
pub fn blender(script: &str, file: &Path, tag: &str) -> Option<(bool, String)> {
    let blender = std::env::var("AUTORIG_BLENDER").ok()?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/tools")
        .join(script);
    let out = std::process::Command::new(blender)
        .args(["-b", "--factory-startup", "--python"])
        .arg(&script)
        .arg("--")
        .arg(file)
        .output()
        .expect("blender runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with(tag)).map_or_else(
        || format!("no {tag} line: {}", String::from_utf8_lossy(&out.stderr)),
        str::to_string,
    );
    Some((out.status.success(), line))
}
