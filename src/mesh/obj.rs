//! Wavefront OBJ through `tobj`, keeping the file's own vertex numbering.
//!
//! `tobj` renumbers vertices per group in first-use order, which loses the link to the file's
//! `v` records that export and evaluation need. To get it back exactly, every `v x y z` record is
//! handed to `tobj` as `v x y z r g 0`, a vertex colour that encodes the record's index
//! (`index = r·4096 + g`, exact in f32 for any count this tool accepts); `tobj` carries the colour
//! through its renumbering, and we read the index back. A vertex used by several groups becomes
//! one vertex again, so the loaded mesh has the file's topology. Unreferenced `v` records are
//! counted in `file_vertices` but are not part of the mesh. A record's own colour
//! (`v x y z r g b`) is read aside before the tag replaces it.
//!
//! For the output ([`Appearance`]) the loader also keeps the file's corners: one output vertex
//! per distinct (vertex, `vt`, `vn`), so texture and normal seams stay split however the rig's
//! working copy welds, and each face's material from the `mtllib` libraries (read relative to
//! the OBJ; `map_Kd` relative to its library). A library or texture that cannot be read is a
//! notice, not an error.

use super::{
    fan, srgb_to_linear, Appearance, Format, Material, Mesh, Part, SourceInfo, Texture, Units,
    UpAxis, VertexOrigin, MAX_ELEMENTS, NO_MATERIAL,
};
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    if bytes.contains(&0) {
        return Err(Error::parse(
            path,
            "not a text OBJ file (contains NUL bytes)",
        ));
    }
    let tagged = tag_vertices(bytes, path)?;
    let (file_vertices, face_records) = (tagged.vertices, tagged.faces);
    if file_vertices == 0 {
        return Err(Error::parse(path, "contains no vertices (no `v` records)"));
    }
    let opts = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let folder = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    // tobj takes the library loader as a `Fn`.
    let libraries = std::cell::RefCell::new(Libraries::default());
    let mut reader = std::io::Cursor::new(tagged.text);
    let (models, materials) = tobj::load_obj_buf(&mut reader, &opts, |lib| {
        libraries.borrow_mut().load(&folder, lib)
    })
    .map_err(|e| Error::parse(path, format!("not a valid OBJ file: {e}")))?;
    let libraries = libraries.into_inner();
    // A library that failed is a notice already; the faces are kept without its materials.
    let materials = materials.unwrap_or_default();

    let mut positions = Vec::new();
    let mut origins = Vec::new();
    let mut of_record: HashMap<u32, u32> = HashMap::new();
    let mut triangles = Vec::new();
    let mut triangle_groups = Vec::new();
    let mut groups = Vec::new();
    let mut polygons = 0usize;
    let mut corners = Corners::new(
        models.iter().any(|m| !m.mesh.texcoords.is_empty()),
        models.iter().any(|m| !m.mesh.normals.is_empty()),
    );
    let mut out_triangles = Vec::new();
    let mut triangle_material = Vec::new();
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
        // The output corner of the model's corner `c` (its index in `m.indices`).
        let mut corner = |c: usize| {
            let v = map(&m.indices[c]);
            corners.of(v, m, c)
        };
        let arities: Vec<usize> = if m.face_arities.is_empty() {
            vec![3; m.indices.len() / 3]
        } else {
            m.face_arities.iter().map(|&a| a as usize).collect()
        };
        let mut at = 0usize;
        let mut face = Vec::new();
        let mut out_face = Vec::new();
        for arity in arities {
            if at + arity > m.indices.len() {
                return Err(Error::parse(path, "face index list is truncated"));
            }
            polygons += 1;
            face.clear();
            face.extend(m.indices[at..at + arity].iter().map(map));
            out_face.clear();
            out_face.extend((at..at + arity).map(&mut corner));
            at += arity;
            fan(&face, &mut triangles);
            fan(&out_face, &mut out_triangles);
        }
        let added = triangles.len() - before;
        triangle_groups.extend(std::iter::repeat_n(g as u32, added));
        let material = m
            .material_id
            .filter(|&i| i < materials.len())
            .map_or(NO_MATERIAL, |i| i as u32);
        triangle_material.extend(std::iter::repeat_n(material, added));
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
    let mut notices = libraries.notices;
    let colors = tagged.colors.map(|c| {
        let (colors, note) = vertex_colors(&c, &origins);
        notes.extend(note);
        colors
    });
    let uses_materials = triangle_material.iter().any(|&m| m != NO_MATERIAL);
    // A library that could not be read is kept as a notice for the user to see, even when
    // nothing else is kept.
    let keep = corners.any() || colors.is_some() || uses_materials || !notices.is_empty();
    let appearance = keep.then(|| {
        let materials: Vec<Material> = materials
            .iter()
            .map(|m| material(m, &libraries.folders, &folder, &mut notices))
            .collect();
        let (vertex, texcoords, normals) = corners.finish(&positions, &triangles, &out_triangles);
        Appearance {
            vertex,
            texcoords,
            normals,
            colors: colors.unwrap_or_default(),
            triangles: out_triangles,
            triangle_material: if uses_materials {
                triangle_material
            } else {
                Vec::new()
            },
            materials: if uses_materials {
                materials
            } else {
                Vec::new()
            },
            notices: Vec::new(),
        }
    });
    let appearance = appearance.map(|mut a| {
        notes.extend(notices.iter().cloned());
        a.notices = notices;
        a
    });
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
                held_by: None,
            }],
            notes,
        },
        positions,
        triangles,
        origins,
        groups,
        triangle_groups,
        appearance,
    })
}

/// The output corners of an OBJ file: one per distinct (loaded vertex, texture coordinate,
/// normal), numbered in first-use order.
struct Corners {
    /// Whether the file has any texture coordinates / normals.
    uv: bool,
    normal: bool,
    /// (loaded vertex, texture coordinate bits, normal bits) → output vertex.
    index: HashMap<(u32, [u32; 2], [u32; 3]), u32>,
    vertex: Vec<u32>,
    texcoords: Vec<[f32; 2]>,
    normals: Vec<[f32; 3]>,
}

impl Corners {
    fn new(uv: bool, normal: bool) -> Corners {
        Corners {
            uv,
            normal,
            index: HashMap::new(),
            vertex: Vec::new(),
            texcoords: Vec::new(),
            normals: Vec::new(),
        }
    }

    /// Whether there is anything beyond positions to keep.
    fn any(&self) -> bool {
        self.uv || self.normal
    }

    /// The output vertex of loaded vertex `v` at corner `c` of tobj mesh `m` (`u32::MAX` for an
    /// invalid `v`, which validation refuses).
    fn of(&mut self, v: u32, m: &tobj::Mesh, c: usize) -> u32 {
        if v == u32::MAX {
            return u32::MAX;
        }
        let uv = m
            .texcoord_indices
            .get(c)
            .and_then(|&t| m.texcoords.get(2 * t as usize..2 * t as usize + 2))
            .map_or([0.0; 2], |t| [t[0], t[1]]);
        // A corner without a normal (or with a zero one) gets its faces' normal later.
        let n = m
            .normal_indices
            .get(c)
            .and_then(|&t| m.normals.get(3 * t as usize..3 * t as usize + 3))
            .map(|n| [n[0], n[1], n[2]])
            .and_then(unit)
            .unwrap_or([f32::NAN; 3]);
        let key = (v, uv.map(f32::to_bits), n.map(f32::to_bits));
        let next = self.vertex.len() as u32;
        let k = *self.index.entry(key).or_insert(next);
        if k == next {
            self.vertex.push(v);
            self.texcoords.push(uv);
            self.normals.push(n);
        }
        k
    }

    /// The output vertices (loaded vertex, texture coordinates, unit normals; the lists the
    /// file lacks empty); a missing normal is its loaded vertex's area-weighted face normal.
    fn finish(
        self,
        positions: &[[f32; 3]],
        triangles: &[[u32; 3]],
        out_triangles: &[[u32; 3]],
    ) -> (Vec<u32>, Vec<[f32; 2]>, Vec<[f32; 3]>) {
        let mut normals = self.normals;
        if self.normal && normals.iter().any(|n| n[0].is_nan()) {
            let mut acc = vec![[0f64; 3]; positions.len()];
            for t in triangles {
                let Some(p) = t
                    .iter()
                    .map(|&i| positions.get(i as usize).map(|p| p.map(f64::from)))
                    .collect::<Option<Vec<_>>>()
                else {
                    continue;
                };
                let (a, b) = (sub(p[1], p[0]), sub(p[2], p[0]));
                let n = [
                    a[1] * b[2] - a[2] * b[1],
                    a[2] * b[0] - a[0] * b[2],
                    a[0] * b[1] - a[1] * b[0],
                ];
                for &i in t {
                    for k in 0..3 {
                        acc[i as usize][k] += n[k];
                    }
                }
            }
            for (k, n) in normals.iter_mut().enumerate() {
                if n[0].is_nan() {
                    let a = acc[self.vertex[k] as usize].map(|x| x as f32);
                    *n = unit(a).unwrap_or([0.0, 0.0, 1.0]);
                }
            }
        }
        debug_assert_eq!(out_triangles.len(), triangles.len());
        (
            self.vertex,
            if self.uv { self.texcoords } else { Vec::new() },
            if self.normal { normals } else { Vec::new() },
        )
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `n` scaled to unit length, or `None` when it has none (zero or not finite).
fn unit(n: [f32; 3]) -> Option<[f32; 3]> {
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    (len.is_finite() && len > 1e-12).then(|| n.map(|x| x / len))
}

/// The loaded vertices' linear RGBA colours from the file's per-record `v x y z r g b`
/// colours (`NaN` for a record without one, written white); values above 1 are read as
/// 0–255 (some writers use that range), with a note.
fn vertex_colors(
    records: &[[f32; 3]],
    origins: &[VertexOrigin],
) -> (Vec<[f32; 4]>, Option<String>) {
    let max = records
        .iter()
        .flatten()
        .filter(|c| c.is_finite())
        .fold(0f32, |m, &c| m.max(c));
    let scale = if max > 1.0 { 255.0 } else { 1.0 };
    let colors = origins
        .iter()
        .map(|o| {
            let c = records
                .get(o.index as usize)
                .copied()
                .unwrap_or([f32::NAN; 3]);
            if c[0].is_nan() {
                [1.0; 4]
            } else {
                let l = c.map(|x| srgb_to_linear(x / scale));
                [l[0], l[1], l[2], 1.0]
            }
        })
        .collect();
    let note = (scale > 1.0).then(|| "vertex colours above 1: read as 0–255".to_string());
    (colors, note)
}

/// The material libraries an OBJ file names, read relative to it: a library that cannot be
/// read is a notice, not an error (the faces are kept without its materials).
#[derive(Default)]
struct Libraries {
    /// The folders of the libraries read (their textures are relative to them).
    folders: Vec<PathBuf>,
    /// One line per library that could not be read.
    notices: Vec<String>,
}

impl Libraries {
    fn load(&mut self, folder: &Path, lib: &Path) -> tobj::MTLLoadResult {
        let file = folder.join(lib);
        let bytes = match std::fs::read(&file) {
            Ok(b) => b,
            Err(e) => {
                self.notices.push(format!(
                    "material library {} cannot be read ({e}): written without its materials",
                    file.display()
                ));
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        let result = tobj::load_mtl_buf(&mut std::io::Cursor::new(bytes));
        match &result {
            Ok(_) => self
                .folders
                .push(file.parent().unwrap_or(folder).to_path_buf()),
            Err(e) => self.notices.push(format!(
                "material library {} is not valid ({e}): written without its materials",
                file.display()
            )),
        }
        result
    }
}

/// A glTF metallic-roughness material from an MTL one: `Kd` (and `d`, or `Tr`) the base colour
/// factor, `map_Kd` its texture; `Pm`/`Pr` (the PBR extension) when given, else metallic 0 and
/// a roughness from `Ns` (1 − √(Ns/1000), Blender's mapping) or 1 with a black `Ks` or no `Ns`.
fn material(
    m: &tobj::Material,
    folders: &[PathBuf],
    obj_folder: &Path,
    notices: &mut Vec<String>,
) -> Material {
    let param = |k: &str| {
        m.unknown_param
            .get(k)
            .and_then(|v| v.trim().parse::<f32>().ok())
            .filter(|x| x.is_finite())
    };
    let kd = m.diffuse.unwrap_or([1.0; 3]).map(|c| c.clamp(0.0, 1.0));
    let alpha = m
        .dissolve
        .or_else(|| param("Tr").map(|t| 1.0 - t))
        .filter(|x| x.is_finite())
        .unwrap_or(1.0)
        .clamp(0.0, 1.0);
    let black_ks = m.specular.is_some_and(|s| s.iter().all(|&c| c <= 0.0));
    let roughness = param("Pr").unwrap_or_else(|| match m.shininess {
        Some(ns) if ns.is_finite() && !black_ks => 1.0 - (ns.clamp(0.0, 1000.0) / 1000.0).sqrt(),
        _ => 1.0,
    });
    let texture = m
        .diffuse_texture
        .as_deref()
        .and_then(|t| texture(&m.name, t, folders, obj_folder, notices));
    Material {
        name: m.name.clone(),
        base_color: [kd[0], kd[1], kd[2], alpha],
        metallic: param("Pm").unwrap_or(0.0).clamp(0.0, 1.0),
        roughness: roughness.clamp(0.0, 1.0),
        texture,
    }
}

/// The texture a `map_Kd` statement names (its options skipped), read from the folders of the
/// material libraries, then the OBJ's; a missing file or one that is neither PNG nor JPEG is a
/// notice.
fn texture(
    material: &str,
    statement: &str,
    folders: &[PathBuf],
    obj_folder: &Path,
    notices: &mut Vec<String>,
) -> Option<Texture> {
    let name = map_file_name(statement).replace('\\', "/");
    let candidates: Vec<PathBuf> = folders
        .iter()
        .map(PathBuf::as_path)
        .chain(std::iter::once(obj_folder))
        .map(|f| f.join(&name))
        .collect();
    let Some((file, bytes)) = candidates
        .iter()
        .find_map(|f| std::fs::read(f).ok().map(|b| (f, b)))
    else {
        notices.push(format!(
            "material '{material}': texture {} not found: written untextured",
            candidates[0].display()
        ));
        return None;
    };
    let Some(mime) = Texture::mime_of(&bytes) else {
        notices.push(format!(
            "material '{material}': texture {} is neither PNG nor JPEG (all glTF carries): \
             written untextured",
            file.display()
        ));
        return None;
    };
    Some(Texture {
        name: Path::new(&name)
            .file_name()
            .map_or_else(|| name.clone(), |n| n.to_string_lossy().into_owned()),
        mime,
        bytes,
    })
}

/// The file name of a texture map statement's arguments (`-s 1 1 1 -bm 0.5 skin.png` gives
/// `skin.png`; a name may contain spaces).
fn map_file_name(args: &str) -> String {
    let words: Vec<&str> = args.split_whitespace().collect();
    let mut at = 0;
    while at < words.len() && words[at].starts_with('-') && words[at].len() > 1 {
        let numbers = match words[at] {
            "-o" | "-s" | "-t" => 3,
            "-mm" => 2,
            _ => 1,
        };
        at += 1;
        // `-o`, `-s`, `-t` take one to three numbers; the others a fixed count of values.
        let mut taken = 0;
        while taken < numbers && at < words.len() {
            let is_number = words[at].parse::<f32>().is_ok();
            if numbers == 3 && taken > 0 && !is_number {
                break;
            }
            at += 1;
            taken += 1;
        }
    }
    words[at.min(words.len())..].join(" ")
}

/// An OBJ file's text with every `v` record tagged, and what was counted on the way.
struct Tagged {
    /// The rewritten text.
    text: Vec<u8>,
    /// `v` records.
    vertices: usize,
    /// `f` records.
    faces: usize,
    /// Per `v` record, its own `r g b` colour (`NaN` where it has none), when any has one.
    colors: Option<Vec<[f32; 3]>>,
}

/// Rewrites every `v` record as `v x y z r g 0` with its index encoded in `r`, `g`; a record's
/// own colour (`v x y z r g b`) is kept aside, as tobj would have read it.
fn tag_vertices(bytes: &[u8], path: &Path) -> Result<Tagged> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| Error::parse(path, format!("not a text OBJ file: {e}")))?;
    let mut out = Vec::with_capacity(bytes.len() + bytes.len() / 4);
    let mut vertices = 0usize;
    let mut faces = 0usize;
    let mut colors: Vec<[f32; 3]> = Vec::new();
    let mut colored = false;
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
            let extra: Vec<&str> = it.collect();
            let color = match extra[..] {
                [r, g, b] => match (r.parse::<f32>(), g.parse::<f32>(), b.parse::<f32>()) {
                    (Ok(r), Ok(g), Ok(b)) if [r, g, b].iter().all(|c| c.is_finite()) => {
                        Some([r, g, b])
                    }
                    _ => None,
                },
                _ => None,
            };
            colored |= color.is_some();
            colors.push(color.unwrap_or([f32::NAN; 3]));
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
    Ok(Tagged {
        text: out,
        vertices,
        faces,
        colors: colored.then_some(colors),
    })
}
