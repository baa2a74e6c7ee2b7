//! Output guarding: no run overwrites what it reads, previews are PNG.

use anyhow::Result;

/// Refuses a preview output that is not .png.
pub fn check_png(path: &std::path::Path) -> Result<()> {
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
pub fn file_label(path: &std::path::Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Refuses an output path that is one of the inputs (or another output of the same run), so a
/// run never overwrites what it reads; `force` allows overwriting the input.
pub fn guard_outputs(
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
