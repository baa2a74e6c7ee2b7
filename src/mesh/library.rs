//! A folder of mesh files as a batch sees it: the files [`Mesh::load`](super::Mesh::load)
//! reads, found recursively in one deterministic order; the slice of that order one shard
//! takes; the other files each one reads (a `.gltf`'s buffers and images, an `.obj`'s material
//! libraries), whose times say whether an output is still newer than everything it came from.

use super::Format;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The mesh files under `dir` (every format [`Format::from_path`] names), recursively, as
/// paths relative to `dir`, sorted by their `/`-separated text so every machine lists them in
/// the same order. Entries whose name starts with `.` (`.git`, editors' and our own temporary
/// files) are passed over, and so is every folder in `exclude` (an output folder inside
/// `dir`). Links to files are listed; links to folders are not followed (no cycles). An
/// unreadable folder is an error naming it.
pub fn mesh_files(dir: &Path, exclude: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let excluded: Vec<PathBuf> = exclude
        .iter()
        .filter_map(|p| std::fs::canonicalize(p).ok())
        .collect();
    let mut found = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let here = dir.join(&rel);
        if std::fs::canonicalize(&here).is_ok_and(|c| excluded.contains(&c)) {
            continue;
        }
        let entries = std::fs::read_dir(&here).map_err(|e| Error::Io {
            path: here.clone(),
            message: format!("cannot list the folder: {e}"),
        })?;
        for entry in entries {
            let entry = entry.map_err(|e| Error::Io {
                path: here.clone(),
                message: format!("cannot list the folder: {e}"),
            })?;
            let name = entry.file_name();
            if name.to_string_lossy().starts_with('.') {
                continue;
            }
            let kind = entry.file_type().map_err(|e| Error::io(entry.path(), &e))?;
            let child = rel.join(&name);
            if kind.is_dir() {
                stack.push(child);
            } else if Format::from_path(&child).is_some()
                && (kind.is_file() || entry.path().is_file())
            {
                found.push(child);
            }
        }
    }
    found.sort_by_cached_key(|p| slash_text(p));
    Ok(found)
}

/// `rel` with `/` between its components, whatever the platform's separator.
pub fn slash_text(rel: &Path) -> String {
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// Each input's output path relative to the output folder: the input's relative path with
/// extension `ext`. Inputs that would share one (`a/b.obj` and `a/b.ply`) keep their own
/// extension before it from the second on, in `files`' order: `a/b.glb`, `a/b.ply.glb`.
pub fn output_paths(files: &[PathBuf], ext: &str) -> Vec<PathBuf> {
    let mut taken = std::collections::HashSet::new();
    files
        .iter()
        .map(|f| {
            let plain = f.with_extension(ext);
            if taken.insert(slash_text(&plain).to_lowercase()) {
                return plain;
            }
            let own = f.extension().map_or_else(String::new, |e| {
                format!("{}.", e.to_string_lossy().to_ascii_lowercase())
            });
            let kept = f.with_extension(format!("{own}{ext}"));
            taken.insert(slash_text(&kept).to_lowercase());
            kept
        })
        .collect()
}

/// One of `count` shards of a sorted list: it takes the items at positions `index`,
/// `index + count`, `index + 2·count`, … (`index` in `0..count`), so `count` shards together
/// take every item exactly once and need no coordinator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard's position, from 0.
    pub index: usize,
    /// How many shards share the list.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with `0 ≤ I < N`.
    fn from_str(s: &str) -> std::result::Result<Shard, String> {
        let bad = || format!("'{s}': a shard is I/N with I in 0..N (0/4 to 3/4 for four shards)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// This shard's items of `items`, in their order.
    pub fn take<T>(&self, items: Vec<T>) -> Vec<T> {
        items
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, x)| x)
            .collect()
    }
}

/// The files `path` reads besides itself, as far as its own text names them: a `.gltf`'s
/// buffers and images (relative URIs, not `data:`), an `.obj`'s `mtllib` files. A file that
/// cannot be read or parsed names none (loading it will say what is wrong).
pub fn sidecars(path: &Path) -> Vec<PathBuf> {
    let dir = path.parent().unwrap_or(Path::new(""));
    match Format::from_path(path) {
        Some(Format::Gltf) => {
            let Ok(bytes) = std::fs::read(path) else {
                return Vec::new();
            };
            let Ok(json) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
                return Vec::new();
            };
            ["buffers", "images"]
                .iter()
                .filter_map(|k| json.get(k)?.as_array())
                .flatten()
                .filter_map(|item| item.get("uri")?.as_str())
                .filter(|uri| !uri.starts_with("data:") && !uri.contains("://"))
                .map(|uri| dir.join(percent_decoded(uri)))
                .collect()
        }
        Some(Format::Obj) => {
            let Ok(bytes) = std::fs::read(path) else {
                return Vec::new();
            };
            String::from_utf8_lossy(&bytes)
                .lines()
                .filter_map(|l| l.trim_start().strip_prefix("mtllib"))
                .filter(|rest| rest.starts_with(char::is_whitespace))
                .flat_map(|rest| rest.split_whitespace())
                .map(|name| dir.join(name))
                .collect()
        }
        _ => Vec::new(),
    }
}

/// A URI path with its `%XX` escapes decoded (glTF URIs are percent-encoded).
fn percent_decoded(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut k = 0;
    while k < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (
            b[k],
            b.get(k + 1).and_then(|&c| hex(c)),
            b.get(k + 2).and_then(|&c| hex(c)),
        ) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                k += 3;
            }
            (c, _, _) => {
                out.push(c);
                k += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Whether every one of `outputs` exists and was modified after `input` and each of its
/// [`sidecars`] (a missing input or sidecar counts as changed: the file is rigged again).
pub fn up_to_date(input: &Path, outputs: &[PathBuf]) -> bool {
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let mut newest_input = match mtime(input) {
        Some(t) => t,
        None => return false,
    };
    for s in sidecars(input) {
        match mtime(&s) {
            Some(t) => newest_input = newest_input.max(t),
            None => return false,
        }
    }
    outputs
        .iter()
        .all(|o| mtime(o).is_some_and(|t| t > newest_input))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path, text: &str) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }

    #[test]
    fn files_are_found_recursively_sorted_without_hidden_or_excluded_folders() {
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        for f in [
            "b.obj",
            "a/z.GLB",
            "a/c.gltf",
            "a/c.bin",
            "a/tex.png",
            "A.off",
            "readme.txt",
            ".hidden/x.obj",
            ".x.ply",
            "out/old.glb",
            "deep/er/f.fbx",
        ] {
            touch(&r.join(f), "x");
        }
        let files = mesh_files(r, &[r.join("out")]).unwrap();
        let text: Vec<String> = files.iter().map(|p| slash_text(p)).collect();
        assert_eq!(
            text,
            ["A.off", "a/c.gltf", "a/z.GLB", "b.obj", "deep/er/f.fbx"]
        );
        // Twice the same list; an unreadable folder is named.
        assert_eq!(mesh_files(r, &[r.join("out")]).unwrap(), files);
        let e = mesh_files(&r.join("missing"), &[]).unwrap_err().to_string();
        assert!(e.contains("missing") && e.contains("cannot list"), "{e}");
    }

    #[test]
    fn shards_take_every_item_exactly_once() {
        let items: Vec<usize> = (0..10).collect();
        for n in 1..=12 {
            let mut all: Vec<usize> = (0..n)
                .flat_map(|i| Shard { index: i, count: n }.take(items.clone()))
                .collect();
            all.sort();
            assert_eq!(all, items, "{n} shards");
        }
        assert_eq!(Shard { index: 1, count: 3 }.take(items), [1, 4, 7]);
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["3/3", "0/0", "1", "a/2", "-1/2", "1/2/3"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("I/N"), "{bad}: {e}");
        }
        assert_eq!(Shard { index: 0, count: 4 }.to_string(), "0/4");
    }

    #[test]
    fn outputs_that_would_collide_keep_their_input_extension() {
        let files: Vec<PathBuf> = ["a/b.obj", "a/b.ply", "a/c.glb", "d.OBJ"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let out: Vec<String> = output_paths(&files, "glb")
            .iter()
            .map(|p| slash_text(p))
            .collect();
        assert_eq!(out, ["a/b.glb", "a/b.ply.glb", "a/c.glb", "d.glb"]);
    }

    #[test]
    fn an_output_is_up_to_date_only_when_newer_than_the_file_and_its_sidecars() {
        let d = tempfile::tempdir().unwrap();
        let g = d.path().join("m.gltf");
        touch(
            &g,
            r#"{"buffers":[{"uri":"m%20data.bin"},{"uri":"data:application/octet-stream;base64,AA=="}],
               "images":[{"uri":"tex/skin.png"}]}"#,
        );
        touch(&d.path().join("m data.bin"), "x");
        touch(&d.path().join("tex/skin.png"), "x");
        assert_eq!(
            sidecars(&g),
            [d.path().join("m data.bin"), d.path().join("tex/skin.png")]
        );
        let obj = d.path().join("o.obj");
        touch(&obj, "mtllib o.mtl extra.mtl\nmtllibx no.mtl\nv 0 0 0\n");
        assert_eq!(
            sidecars(&obj),
            [d.path().join("o.mtl"), d.path().join("extra.mtl")]
        );

        let out = d.path().join("m.glb");
        assert!(!up_to_date(&g, std::slice::from_ref(&out)), "no output yet");
        let later = |p: &Path, secs: u64| {
            let t = std::time::SystemTime::now() + std::time::Duration::from_secs(secs);
            std::fs::File::options()
                .write(true)
                .open(p)
                .unwrap()
                .set_modified(t)
                .unwrap();
        };
        touch(&out, "x");
        later(&out, 10);
        assert!(up_to_date(&g, std::slice::from_ref(&out)));
        // A changed sidecar makes the output stale, as a changed file does.
        later(&d.path().join("tex/skin.png"), 20);
        assert!(!up_to_date(&g, std::slice::from_ref(&out)));
        later(&out, 30);
        assert!(up_to_date(&g, std::slice::from_ref(&out)));
        // Every requested output must be there.
        assert!(!up_to_date(&g, &[out.clone(), d.path().join("m.png")]));
    }
}
