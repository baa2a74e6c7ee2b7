//! OFF (Object File Format, ASCII), the format of the Pinocchio and CGAL data sets: an `OFF`
//! header (or `COFF` / `NOFF` / `CNOFF` / `STOFF`..., whose extra vertex columns — colours,
//! normals, texture coordinates — are ignored), `#` comments anywhere, a counts line
//! `vertices faces edges`, the vertices, then faces `n i1 … in` (n ≥ 3, fanned into triangles;
//! colour values after the indices are ignored). The counts may share the header's line.
//! Binary OFF and `4OFF` / `nOFF` (other dimensions) are refused.

use super::MAX_ELEMENTS;
use super::{check_count, fan, Format, Mesh};
use crate::error::{Error, Result};
use std::path::Path;

/// The file's lines that hold tokens, with their numbers, `#` comments removed.
struct Tokens<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines().enumerate(),
        }
    }

    /// The next line that has tokens: its number (1-based) and the tokens.
    fn next_line(&mut self) -> Option<(usize, std::str::SplitWhitespace<'a>)> {
        for (i, l) in self.lines.by_ref() {
            let code = l.split('#').next().unwrap_or("");
            if !code.trim().is_empty() {
                return Some((i + 1, code.split_whitespace()));
            }
        }
        None
    }
}

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let err = |m: String| Error::parse(path, m);
    let text = std::str::from_utf8(bytes)
        .map_err(|_| err("not an ASCII OFF file (binary OFF is not supported)".into()))?;
    let mut tok = Tokens::new(text);
    let (nv, nf) = counts(text, &mut tok, path)?;
    let positions = vertices(&mut tok, nv, path)?;
    let (triangles, polygons) = faces(&mut tok, nv, nf, path)?;
    if let Some((l, _)) = tok.next_line() {
        return Err(err(format!(
            "line {l}: data after the {nv} vertices and {nf} faces the counts line declares"
        )));
    }
    let mut notes = Vec::new();
    if polygons > 0 {
        notes.push(format!("{polygons} polygons fan-triangulated"));
    }
    Ok(Mesh::single_part(
        path,
        Format::Off,
        positions,
        triangles,
        nf,
        notes,
    ))
}

/// The header and the counts line: the vertex and face counts, checked against the file's size.
fn counts(text: &str, tok: &mut Tokens<'_>, path: &Path) -> Result<(usize, usize)> {
    let err = |m: String| Error::parse(path, m);
    let (line, mut words) = tok
        .next_line()
        .ok_or_else(|| err("not an OFF file (no header)".into()))?;
    let header = words.next().unwrap_or("");
    if header
        .strip_suffix("OFF")
        .is_none_or(|p| !p.chars().all(|c| "STCN".contains(c)))
    {
        return Err(err(format!(
            "line {line}: not an OFF file (the header is '{header}', expected OFF, COFF, NOFF, ...)"
        )));
    }
    if words.clone().next() == Some("BINARY") {
        return Err(err(format!(
            "line {line}: binary OFF is not supported (only ASCII OFF)"
        )));
    }
    // The counts: on the header's line or the next one with tokens.
    let rest: Vec<&str> = words.collect();
    let (cline, counts) = if rest.is_empty() {
        let (l, w) = tok
            .next_line()
            .ok_or_else(|| err("file ends before the counts line".into()))?;
        (l, w.collect::<Vec<_>>())
    } else {
        (line, rest)
    };
    let count = |k: usize, what: &str| -> Result<u64> {
        counts
            .get(k)
            .and_then(|t| t.parse::<u64>().ok())
            .ok_or_else(|| {
                err(format!(
                    "line {cline}: the counts line needs the number of {what} (a whole number)"
                ))
            })
    };
    let nv = check_count(path, "vertices", count(0, "vertices")?, MAX_ELEMENTS)?;
    let nf = check_count(path, "faces", count(1, "faces")?, MAX_ELEMENTS)?;
    // Every vertex and face takes at least one line of the file: a count beyond what the file
    // could hold is refused before anything is allocated for it.
    let lines = text.lines().count();
    if nv.saturating_add(nf) > lines {
        return Err(err(format!(
            "declares {nv} vertices and {nf} faces, but the file has only {lines} lines"
        )));
    }
    Ok((nv, nf))
}

/// The `nv` vertex lines.
fn vertices(tok: &mut Tokens<'_>, nv: usize, path: &Path) -> Result<Vec<[f32; 3]>> {
    let err = |m: String| Error::parse(path, m);
    let mut positions = Vec::with_capacity(nv);
    for v in 0..nv {
        let (l, mut w) = tok.next_line().ok_or_else(|| {
            err(format!(
                "file ends after {v} of the {nv} vertices it declares"
            ))
        })?;
        let mut p = [0f32; 3];
        for c in &mut p {
            *c = w
                .next()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| err(format!("line {l}: vertex {v} needs 3 numbers")))?;
        }
        positions.push(p);
    }
    Ok(positions)
}

/// The `nf` face lines, fanned into triangles; also the number of polygons (more than 3
/// corners) among them.
fn faces(
    tok: &mut Tokens<'_>,
    nv: usize,
    nf: usize,
    path: &Path,
) -> Result<(Vec<[u32; 3]>, usize)> {
    let err = |m: String| Error::parse(path, m);
    let mut triangles = Vec::with_capacity(nf);
    let mut polygons = 0usize;
    let mut corners: Vec<u32> = Vec::new();
    for f in 0..nf {
        let (l, mut w) = tok
            .next_line()
            .ok_or_else(|| err(format!("file ends after {f} of the {nf} faces it declares")))?;
        let n: usize = w.next().and_then(|t| t.parse().ok()).ok_or_else(|| {
            err(format!(
                "line {l}: face {f} must start with its number of vertices"
            ))
        })?;
        if n < 3 {
            return Err(err(format!(
                "line {l}: face {f} has {n} vertices, a face needs at least 3"
            )));
        }
        corners.clear();
        for _ in 0..n {
            let i: u64 = w.next().and_then(|t| t.parse().ok()).ok_or_else(|| {
                err(format!(
                    "line {l}: face {f} declares {n} vertices but lists fewer indices"
                ))
            })?;
            if i >= nv as u64 {
                return Err(err(format!(
                    "line {l}: face {f} refers to vertex {i}, but there are only {nv} vertices"
                )));
            }
            corners.push(i as u32);
        }
        if n > 3 {
            polygons += 1;
        }
        fan(&corners, &mut triangles);
        if triangles.len() > MAX_ELEMENTS {
            return Err(err("more faces than this tool accepts".into()));
        }
    }
    Ok((triangles, polygons))
}
