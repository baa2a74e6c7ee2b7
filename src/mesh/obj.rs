//! Wavefront OBJ through `tobj`, keeping the file's own vertex numbering.
//!
//! `tobj` renumbers vertices per group in first-use order, which loses the link to the file's
//! `v` records that export and evaluation need. To get it back exactly, every `v x y z` record is
//! handed to `tobj` as `v x y z r g 0`, a vertex colour that encodes the record's index
//! (`index = r·4096 + g`, exact in f32 for any count this tool accepts); `tobj` carries the colour
//! through its renumbering, and we read the index back. A vertex used by several groups becomes
//! one vertex again, so the loaded mesh has the file's topology. Unreferenced `v` records are
//! counted in `file_vertices` but are not part of the mesh.

use super::{fan, Format, Mesh, Part, SourceInfo, Units, UpAxis, VertexOrigin, MAX_ELEMENTS};
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    if bytes.contains(&0) {
        return Err(Error::parse(
            path,
            "not a text OBJ file (contains NUL bytes)",
        ));
    }
    let (tagged, file_vertices, face_records) = tag_vertices(bytes, path)?;
    if file_vertices == 0 {
        return Err(Error::parse(path, "contains no vertices (no `v` records)"));
    }
    let opts = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::Cursor::new(tagged);
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| Error::parse(path, format!("not a valid OBJ file: {e}")))?;

    let mut positions = Vec::new();
    let mut origins = Vec::new();
    let mut of_record: HashMap<u32, u32> = HashMap::new();
    let mut triangles = Vec::new();
    let mut triangle_groups = Vec::new();
    let mut groups = Vec::new();
    let mut polygons = 0usize;
    for (g, model) in models.iter().enumerate() {
        let m = &model.mesh;
        if m.vertex_color.len() != m.positions.len() {
            return Err(Error::parse(
                path,
                "vertex records could not be matched to faces",
            ));
        }
        let local: Vec<u32> = m
            .positions
            .chunks_exact(3)
            .zip(m.vertex_color.chunks_exact(3))
            .map(|(p, c)| {
                let record = c[0] as u32 * 4096 + c[1] as u32;
                *of_record.entry(record).or_insert_with(|| {
                    positions.push([p[0], p[1], p[2]]);
                    origins.push(VertexOrigin {
                        part: 0,
                        index: record,
                    });
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        groups.push(model.name.clone());
        let before = triangles.len();
        let map = |i: &u32| local.get(*i as usize).copied().unwrap_or(u32::MAX);
        if m.face_arities.is_empty() {
            for t in m.indices.chunks_exact(3) {
                triangles.push([map(&t[0]), map(&t[1]), map(&t[2])]);
            }
            polygons += m.indices.len() / 3;
        } else {
            let mut at = 0usize;
            let mut corners = Vec::new();
            for &arity in &m.face_arities {
                let arity = arity as usize;
                let Some(face) = m.indices.get(at..at + arity) else {
                    return Err(Error::parse(path, "face index list is truncated"));
                };
                at += arity;
                polygons += 1;
                corners.clear();
                corners.extend(face.iter().map(map));
                fan(&corners, &mut triangles);
            }
        }
        triangle_groups.extend(std::iter::repeat_n(g as u32, triangles.len() - before));
    }
    let mut notes = Vec::new();
    if polygons != face_records {
        notes.push(format!(
            "{face_records} `f` records, {polygons} polygons kept (lines and points are ignored)"
        ));
    }
    let unreferenced = file_vertices - positions.len();
    if unreferenced > 0 {
        notes.push(format!("{unreferenced} `v` records are used by no face"));
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Mesh {
        source: SourceInfo {
            path: path.to_path_buf(),
            format: Format::Obj,
            file_vertices,
            file_faces: polygons,
            units: Units::Unspecified,
            up_axis: UpAxis::Unspecified,
            parts: vec![Part {
                name,
                node: None,
                mesh: None,
                primitive: None,
                vertices: file_vertices,
                placement: None,
            }],
            notes,
        },
        positions,
        triangles,
        origins,
        groups,
        triangle_groups,
    })
}

/// Rewrites every `v` record as `v x y z r g 0` with its index encoded in `r`, `g`; returns the
/// rewritten text, the number of `v` records and of `f` records.
fn tag_vertices(bytes: &[u8], path: &Path) -> Result<(Vec<u8>, usize, usize)> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| Error::parse(path, format!("not a text OBJ file: {e}")))?;
    let mut out = Vec::with_capacity(bytes.len() + bytes.len() / 4);
    let mut vertices = 0usize;
    let mut faces = 0usize;
    for (lineno, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed
            .strip_prefix("v ")
            .or_else(|| trimmed.strip_prefix("v\t"))
        {
            let mut it = rest.split_whitespace();
            let (Some(x), Some(y), Some(z)) = (it.next(), it.next(), it.next()) else {
                return Err(Error::parse(
                    path,
                    format!("line {}: vertex record needs 3 numbers", lineno + 1),
                ));
            };
            if vertices >= MAX_ELEMENTS {
                return Err(Error::parse(path, "more vertices than this tool accepts"));
            }
            let _ = writeln!(
                out,
                "v {x} {y} {z} {} {} 0",
                vertices / 4096,
                vertices % 4096
            );
            vertices += 1;
        } else {
            if trimmed.starts_with("f ") || trimmed.starts_with("f\t") {
                faces += 1;
            }
            out.extend_from_slice(line.as_bytes());
            out.push(b'\n');
        }
    }
    Ok((out, vertices, faces))
}
