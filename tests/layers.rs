//! Issue 21: layers only point down. Reads every `crate::…` path in the library's sources (code,
//! not comments, not the unit tests at a file's end) and fails when a module names one above
//! it, so the crate has no import cycle between its modules and `gpu` names no kernel.

use std::path::{Path, PathBuf};

/// Rank of each top-level module: a module may use its own and lower ranks only.
const LAYERS: &[(&str, u32)] = &[
    ("error", 0),
    ("gpu", 1),
    ("output", 1),
    ("rng", 1),
    ("union_find", 1),
    ("params_layout", 1), // the macro behind gpu::ParamsLayout, exported at the crate root
    ("kernel_desc", 1),   // the macro behind gpu::KernelDesc, exported at the crate root
    ("mesh", 2),
    ("linalg", 3),
    ("geometry", 4),
    ("spectral", 5),
    ("segment", 6),
    ("skeleton", 7),
    ("skin", 8),
    ("export", 9),
    ("preview", 9),
    ("motion", 9),
    ("pipeline", 10),
    ("kernels", 11),
    ("testing", 11),
    // The crate root's re-exports, at their modules' layers.
    ("Error", 0),
    ("Result", 0),
    ("Mesh", 2),
    ("Operators", 4),
    ("rig", 10),
    ("Rig", 10),
    ("RigParams", 10),
    ("Backend", 10),
    ("BackendChoice", 10),
];

fn rank(module: &str) -> Option<u32> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|l| l.1)
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments and without its trailing `#[cfg(test)] mod …` block.
fn code(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let end = (0..lines.len())
        .find(|&i| {
            lines[i].trim() == "#[cfg(test)]"
                && lines
                    .get(i + 1)
                    .is_some_and(|l| l.trim_start().starts_with("mod "))
        })
        .unwrap_or(lines.len());
    lines[..end]
        .iter()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a piece of code names through `crate::`.
fn named(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + 7..];
        let name: String = after
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if name.is_empty() && after.starts_with('{') {
            // `use crate::{a, b::c}`: every name at the top of the group.
            let group = &after[1..after.find('}').unwrap_or(after.len())];
            for part in group.split(',') {
                let n: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !n.is_empty() {
                    out.push(n);
                }
            }
        } else if !name.is_empty() {
            out.push(name);
        }
        rest = after;
    }
    out
}

#[test]
fn layers_only_point_down() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    files.sort();
    let mut checked = 0;
    let mut violations = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        // The binary (main.rs and its cli/) sits above every library layer; lib.rs declares them.
        if matches!(module.as_str(), "main" | "cli" | "lib") {
            continue;
        }
        let own = rank(&module)
            .unwrap_or_else(|| panic!("{}: module {module} has no layer", rel.display()));
        let text = std::fs::read_to_string(f).unwrap();
        for used in named(&code(&text)) {
            if used == module {
                continue;
            }
            let Some(r) = rank(&used) else {
                violations.push(format!("{}: crate::{used} has no layer", rel.display()));
                continue;
            };
            if r >= own {
                violations.push(format!(
                    "{} (layer {own}) uses crate::{used} (layer {r})",
                    rel.display()
                ));
            }
        }
        checked += 1;
    }
    assert!(checked > 40, "read {checked} files");
    assert!(
        violations.is_empty(),
        "arrows that point up:\n{}",
        violations.join("\n")
    );
    crate::support::report(&format!(
        "layers: {checked} library files, every crate:: path points down"
    ));
}

#[test]
fn the_binary_is_a_thin_shell() {
    let main = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/main.rs");
    let n = std::fs::read_to_string(main).unwrap().lines().count();
    assert!(n <= 80, "src/main.rs has {n} lines");
}
