//! STL, binary and ASCII. Each facet brings three corners of its own; cleaning welds them.
//!
//! A file is binary when its size is exactly 84 + 50·n for the facet count n in its header
//! (many binary files begin with the word "solid", so the first bytes cannot decide).

use super::MAX_ELEMENTS;
use super::{check_count, Format, Mesh};
use crate::error::{Error, Result};
use std::path::Path;

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let binary_count = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let positions = match binary_count {
        Some(n) if 84 + 50 * n == bytes.len() as u64 => read_binary(bytes, n, path)?,
        _ if bytes.trim_ascii_start().starts_with(b"solid") => read_ascii(bytes, path)?,
        Some(n) => {
            return Err(Error::parse(
                path,
                format!(
                    "binary STL header declares {n} facets ({} bytes) but the file has {} bytes",
                    84 + 50 * n,
                    bytes.len()
                ),
            ))
        }
        None => {
            return Err(Error::parse(
                path,
                "not an STL file (too short for a header)",
            ))
        }
    };
    let n = positions.len();
    let triangles = (0..(n / 3) as u32)
        .map(|f| [3 * f, 3 * f + 1, 3 * f + 2])
        .collect();
    Ok(Mesh::single_part(
        path,
        Format::Stl,
        positions,
        triangles,
        n / 3,
        Vec::new(),
    ))
}

fn read_binary(bytes: &[u8], n: u64, path: &Path) -> Result<Vec<[f32; 3]>> {
    let n = check_count(path, "facets", n, MAX_ELEMENTS / 3)?;
    let mut out = Vec::with_capacity(3 * n);
    for rec in bytes[84..].chunks_exact(50) {
        for c in 0..3 {
            let at = 12 + 12 * c;
            let f = |k: usize| {
                let b = &rec[at + 4 * k..at + 4 * k + 4];
                f32::from_le_bytes([b[0], b[1], b[2], b[3]])
            };
            out.push([f(0), f(1), f(2)]);
        }
    }
    Ok(out)
}

fn read_ascii(bytes: &[u8], path: &Path) -> Result<Vec<[f32; 3]>> {
    let text = std::str::from_utf8(bytes)
        .map_err(|_| Error::parse(path, "ASCII STL is not valid text"))?;
    let mut out = Vec::new();
    let mut in_loop = 0usize;
    for (lineno, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("vertex") => {
                let mut c = [0f32; 3];
                for x in &mut c {
                    *x = w.next().and_then(|t| t.parse().ok()).ok_or_else(|| {
                        Error::parse(path, format!("line {}: vertex needs 3 numbers", lineno + 1))
                    })?;
                }
                out.push(c);
                in_loop += 1;
                if out.len() > MAX_ELEMENTS {
                    return Err(Error::parse(path, "more vertices than this tool accepts"));
                }
            }
            Some("endloop") => {
                if in_loop != 3 {
                    return Err(Error::parse(
                        path,
                        format!(
                            "line {}: facet has {in_loop} vertices, STL facets have 3",
                            lineno + 1
                        ),
                    ));
                }
                in_loop = 0;
            }
            _ => {}
        }
    }
    if in_loop != 0 {
        return Err(Error::parse(path, "file is truncated inside a facet"));
    }
    Ok(out)
}
