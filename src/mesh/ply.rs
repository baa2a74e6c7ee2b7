//! Stanford PLY: ASCII, binary little- and big-endian; `face` lists (any polygon, fan-triangulated)
//! and `tristrips` lists (`-1` restarts a strip, orientation alternates, degenerate stitching
//! triangles are skipped). Vertex colours (`red`, `green`, `blue`, optional `alpha`, any type)
//! are kept for the output. Other elements and properties are parsed and ignored.
//!
//! Hand-written rather than taken from a crate because the available PLY crates neither read
//! triangle strips nor bound the counts a header claims before allocating for them.

use super::MAX_ELEMENTS;
use super::{fan, srgb_to_linear, Appearance, Format, Mesh};
use crate::error::{Error, Result};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    /// The value that stands for full intensity in a colour of this type (1 for floats).
    fn full_scale(self) -> f64 {
        match self {
            Scalar::I8 => 127.0,
            Scalar::U8 => 255.0,
            Scalar::I16 => 32767.0,
            Scalar::U16 => 65535.0,
            Scalar::I32 => 2147483647.0,
            Scalar::U32 => 4294967295.0,
            Scalar::F32 | Scalar::F64 => 1.0,
        }
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar {
        name: String,
        ty: Scalar,
    },
    List {
        name: String,
        count: Scalar,
        item: Scalar,
    },
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Le,
    Be,
}

/// A source of property values: ASCII tokens or binary bytes.
trait Values {
    fn next(&mut self, ty: Scalar) -> std::result::Result<f64, String>;
    fn remaining_bytes(&self) -> usize;
    /// The fewest bytes one value of `ty` can take (a digit in ASCII, its size in binary).
    fn min_bytes(&self, ty: Scalar) -> usize;
}

struct Ascii<'a> {
    text: &'a [u8],
    at: usize,
}

impl Values for Ascii<'_> {
    fn next(&mut self, _ty: Scalar) -> std::result::Result<f64, String> {
        let t = self.text;
        while self.at < t.len() && t[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        let start = self.at;
        while self.at < t.len() && !t[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        if start == self.at {
            return Err("file ends before all elements were read".into());
        }
        let tok = std::str::from_utf8(&t[start..self.at]).unwrap_or("?");
        tok.parse::<f64>().map_err(|_| {
            format!(
                "'{}' is not a number",
                tok.chars().take(20).collect::<String>()
            )
        })
    }
    fn remaining_bytes(&self) -> usize {
        self.text.len() - self.at
    }
    fn min_bytes(&self, _ty: Scalar) -> usize {
        1
    }
}

struct Binary<'a> {
    data: &'a [u8],
    at: usize,
    big: bool,
}

impl Values for Binary<'_> {
    fn next(&mut self, ty: Scalar) -> std::result::Result<f64, String> {
        let n = ty.size();
        let Some(b) = self.data.get(self.at..self.at + n) else {
            return Err(format!(
                "file is truncated: data ends at byte {} before all elements were read",
                self.data.len()
            ));
        };
        self.at += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.big {
            a[..n].reverse();
        }
        Ok(match ty {
            Scalar::I8 => a[0] as i8 as f64,
            Scalar::U8 => a[0] as f64,
            Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(a),
        })
    }
    fn remaining_bytes(&self) -> usize {
        self.data.len() - self.at
    }
    fn min_bytes(&self, ty: Scalar) -> usize {
        ty.size()
    }
}

pub(super) fn load(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let err = |m: String| Error::parse(path, m);
    let (encoding, elements, data) = parse_header(bytes).map_err(err)?;
    let mut body = Body::default();
    let mut notes = Vec::new();
    let result = match encoding {
        Encoding::Ascii => {
            let mut v = Ascii { text: data, at: 0 };
            read_body(&elements, &mut v, &mut body)
        }
        Encoding::Le | Encoding::Be => {
            let mut v = Binary {
                data,
                at: 0,
                big: encoding == Encoding::Be,
            };
            read_body(&elements, &mut v, &mut body)
        }
    };
    result.map_err(err)?;
    if elements.iter().any(|e| e.name == "tristrips") {
        notes.push("triangle strips decoded (stitching triangles skipped)".to_string());
    }
    let Body {
        positions,
        triangles,
        colors,
        file_faces,
    } = body;
    // Vertex colours are kept for the output: its vertices are the file's.
    let appearance = (!colors.is_empty()).then(|| Appearance {
        vertex: (0..positions.len() as u32).collect(),
        triangles: triangles.clone(),
        colors,
        ..Default::default()
    });
    let mut mesh = Mesh::single_part(path, Format::Ply, positions, triangles, file_faces, notes);
    mesh.appearance = appearance;
    Ok(mesh)
}

fn parse_header(bytes: &[u8]) -> std::result::Result<(Encoding, Vec<Element>, &[u8]), String> {
    if !bytes.starts_with(b"ply") {
        return Err("not a PLY file (does not start with 'ply')".into());
    }
    let end = find(bytes, b"end_header").ok_or("PLY header has no 'end_header'")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "PLY header is not text")?;
    let mut body_start = end + b"end_header".len();
    // The header ends with "end_header" and one line break (\n or \r\n).
    if bytes.get(body_start) == Some(&b'\r') {
        body_start += 1;
    }
    if bytes.get(body_start) == Some(&b'\n') {
        body_start += 1;
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for (lineno, line) in header.lines().enumerate().skip(1) {
        let words: Vec<&str> = line.split_whitespace().collect();
        let bad = || {
            format!(
                "PLY header line {}: cannot read '{}'",
                lineno + 1,
                line.trim()
            )
        };
        match words.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                encoding = Some(match words.get(1).copied() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::Le,
                    Some("binary_big_endian") => Encoding::Be,
                    _ => return Err(bad()),
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) = (words.get(1), words.get(2)) else {
                    return Err(bad());
                };
                let count: u64 = count.parse().map_err(|_| bad())?;
                if count > MAX_ELEMENTS as u64 {
                    return Err(format!(
                        "PLY header declares {count} '{name}' elements, more than the {MAX_ELEMENTS} this tool accepts"
                    ));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count: count as usize,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or_else(bad)?;
                let prop = if words.get(1) == Some(&"list") {
                    let (Some(c), Some(i), Some(n)) = (words.get(2), words.get(3), words.get(4))
                    else {
                        return Err(bad());
                    };
                    Property::List {
                        name: n.to_string(),
                        count: Scalar::parse(c).ok_or_else(bad)?,
                        item: Scalar::parse(i).ok_or_else(bad)?,
                    }
                } else {
                    let (Some(t), Some(n)) = (words.get(1), words.get(2)) else {
                        return Err(bad());
                    };
                    Property::Scalar {
                        name: n.to_string(),
                        ty: Scalar::parse(t).ok_or_else(bad)?,
                    }
                };
                el.props.push(prop);
            }
            Some(_) => return Err(bad()),
        }
    }
    let encoding = encoding.ok_or("PLY header has no 'format' line")?;
    Ok((encoding, elements, &bytes[body_start..]))
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// What the body of a PLY file holds: positions, triangles, and per-vertex colours (linear
/// RGBA, decoded from the file's sRGB values; empty when the vertices have none).
#[derive(Default)]
struct Body {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    colors: Vec<[f32; 4]>,
    file_faces: usize,
}

/// The vertex element's colour properties: (red, green, blue, alpha) indices and types.
fn color_props(el: &Element) -> Option<[Option<(usize, Scalar)>; 4]> {
    let find = |names: &[&str]| {
        el.props.iter().enumerate().find_map(|(k, p)| match p {
            Property::Scalar { name, ty } if names.contains(&name.as_str()) => Some((k, *ty)),
            _ => None,
        })
    };
    let c = [
        find(&["red", "diffuse_red", "r"]),
        find(&["green", "diffuse_green", "g"]),
        find(&["blue", "diffuse_blue", "b"]),
        find(&["alpha", "diffuse_alpha", "a"]),
    ];
    (c[0].is_some() && c[1].is_some() && c[2].is_some()).then_some(c)
}

fn read_body(
    elements: &[Element],
    v: &mut dyn Values,
    body: &mut Body,
) -> std::result::Result<(), String> {
    let Body {
        positions,
        triangles,
        colors,
        file_faces,
    } = body;
    let mut corners: Vec<i64> = Vec::new();
    let mut seen_vertex = false;
    for el in elements {
        // Every record takes at least one byte (binary) or one token: a count larger than the
        // bytes left cannot be real, so refuse it before reserving anything.
        let min_record = el
            .props
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => v.min_bytes(*ty),
                Property::List { count, .. } => v.min_bytes(*count),
            })
            .sum::<usize>()
            .max(1);
        if el.count.saturating_mul(min_record) > v.remaining_bytes() {
            return Err(format!(
                "header declares {} '{}' elements but the file is too short to hold them",
                el.count, el.name
            ));
        }
        match el.name.as_str() {
            "vertex" => {
                seen_vertex = true;
                let idx = |n: &str| {
                    el.props
                        .iter()
                        .position(|p| matches!(p, Property::Scalar { name, .. } if name == n))
                };
                let (Some(ix), Some(iy), Some(iz)) = (idx("x"), idx("y"), idx("z")) else {
                    return Err("vertex element lacks x, y or z".into());
                };
                let color = color_props(el);
                positions.reserve(el.count);
                if color.is_some() {
                    colors.reserve(el.count);
                }
                for _ in 0..el.count {
                    let mut p = [0f32; 3];
                    let mut rgba = [1f32; 4];
                    for (k, prop) in el.props.iter().enumerate() {
                        let vals = read_prop(prop, v, &mut corners)?;
                        if let Some(x) = vals {
                            if k == ix {
                                p[0] = x as f32;
                            } else if k == iy {
                                p[1] = x as f32;
                            } else if k == iz {
                                p[2] = x as f32;
                            }
                            for (c, slot) in color.iter().flatten().enumerate() {
                                if let Some((at, ty)) = slot {
                                    if *at == k {
                                        let x = (x / ty.full_scale()).clamp(0.0, 1.0) as f32;
                                        rgba[c] = if c < 3 { srgb_to_linear(x) } else { x };
                                    }
                                }
                            }
                        }
                    }
                    positions.push(p);
                    if color.is_some() {
                        colors.push(rgba);
                    }
                }
            }
            "face" | "tristrips" => {
                let strips = el.name == "tristrips";
                let list = el.props.iter().position(|p| {
                    matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index")
                });
                let Some(list) = list else {
                    return Err(format!("'{}' element has no vertex_indices list", el.name));
                };
                if !strips {
                    triangles.reserve(el.count);
                }
                let mut scratch = Vec::new();
                let mut fan_corners: Vec<u32> = Vec::new();
                for f in 0..el.count {
                    for (k, prop) in el.props.iter().enumerate() {
                        if k == list {
                            read_prop(prop, v, &mut corners)?;
                        } else {
                            read_prop(prop, v, &mut scratch)?;
                        }
                    }
                    if strips {
                        *file_faces += decode_strip(&corners, triangles)?;
                    } else {
                        if corners.len() < 3 {
                            return Err(format!("face {f} has fewer than 3 corners"));
                        }
                        fan_corners.clear();
                        for &c in &corners {
                            fan_corners.push(to_index(c)?);
                        }
                        fan(&fan_corners, triangles);
                        *file_faces += 1;
                    }
                }
            }
            _ => {
                let mut scratch = Vec::new();
                for _ in 0..el.count {
                    for prop in &el.props {
                        read_prop(prop, v, &mut scratch)?;
                    }
                }
            }
        }
    }
    if !seen_vertex {
        return Err("PLY file has no vertex element".into());
    }
    Ok(())
}

/// Reads one property; a scalar's value is returned, a list's items land in `list`.
fn read_prop(
    prop: &Property,
    v: &mut dyn Values,
    list: &mut Vec<i64>,
) -> std::result::Result<Option<f64>, String> {
    match prop {
        Property::Scalar { ty, .. } => Ok(Some(v.next(*ty)?)),
        Property::List { count, item, .. } => {
            let n = v.next(*count)?;
            if !(0.0..=MAX_ELEMENTS as f64).contains(&n) || n.fract() != 0.0 {
                return Err(format!("invalid list length {n}"));
            }
            let n = n as usize;
            if n.saturating_mul(v.min_bytes(*item)) > v.remaining_bytes() {
                return Err(format!("list of {n} items runs past the end of the file"));
            }
            list.clear();
            for _ in 0..n {
                let x = v.next(*item)?;
                if x.fract() != 0.0 || x.abs() > u32::MAX as f64 {
                    return Err(format!("invalid vertex index {x}"));
                }
                list.push(x as i64);
            }
            Ok(None)
        }
    }
}

fn to_index(c: i64) -> std::result::Result<u32, String> {
    u32::try_from(c).map_err(|_| format!("invalid vertex index {c}"))
}

/// Decodes one strip list (with `-1` restarts) into triangles; returns how many were kept.
fn decode_strip(strip: &[i64], out: &mut Vec<[u32; 3]>) -> std::result::Result<usize, String> {
    let mut kept = 0;
    for run in strip.split(|&i| i < 0) {
        for k in 0..run.len().saturating_sub(2) {
            let (a, b, c) = (
                to_index(run[k])?,
                to_index(run[k + 1])?,
                to_index(run[k + 2])?,
            );
            if a == b || b == c || a == c {
                continue;
            }
            out.push(if k % 2 == 0 { [a, b, c] } else { [b, a, c] });
            kept += 1;
        }
    }
    Ok(kept)
}
