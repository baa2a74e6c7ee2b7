//! glTF 2.0 (`.gltf` with external or data-URI buffers, `.glb`): every triangle primitive of every
//! mesh node of the default scene (or the first scene), with the node's world transform applied,
//! so the mesh is in scene space (metres, +Y up, as glTF specifies).
//!
//! Each primitive instance (node × primitive) is one [`Part`]; a vertex's [`VertexOrigin`] is the
//! part and the vertex index inside that primitive, which is what export needs to write weights
//! back onto the original asset. Accessors are bounds-checked before reading, and the node graph
//! is walked with a visited set, so a hostile file is refused rather than read out of bounds.

use super::gltf_ext;
use super::{Format, Mesh, Part, SceneBuilder, VertexOrigin, MAX_ELEMENTS};
use crate::error::{Error, Result};
use glam::{Mat4, Vec3};
use std::path::Path;

pub(super) fn load(bytes: &[u8], format: Format, path: &Path) -> Result<Mesh> {
    // The gltf crate (1.4) panics on some malformed files (found by fuzzing; each is refused by
    // `precheck` first). Should another slip through, it is caught here and refused in one line.
    match crate::error::quiet_catch(|| load_checked(bytes, format, path)) {
        Ok(r) => r,
        Err(_) => Err(Error::parse(
            path,
            "not a valid glTF file (the glTF parser failed on it)",
        )),
    }
}

/// Opens a glTF/GLB file the guarded way (the pre-check, validation, buffers; a parser panic
/// refused in one line): for readers of rigs, which need the document itself.
pub(crate) fn open(path: &Path) -> Result<(gltf::Document, Vec<gltf::buffer::Data>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let err = |m: String| Error::parse(path, m);
    match crate::error::quiet_catch(|| document_and_buffers(&bytes, path)) {
        Ok(r) => r,
        Err(_) => Err(err(
            "not a valid glTF file (the glTF parser failed on it)".into()
        )),
    }
}

/// Refuses what the gltf crate's own validation or readers would panic on: a primitive naming an
/// accessor that does not exist (its POSITION min/max check indexes unchecked), indices that
/// are not unsigned integers (its index reader has `unreachable!()`), and buffer URIs whose
/// percent-encoding is not UTF-8 (its import `unwrap`s the decoding).
fn precheck(root: &gltf::json::Root) -> std::result::Result<(), String> {
    use gltf::json::accessor::{ComponentType, GenericComponentType};
    use gltf::json::validation::Checked;
    let accessor = |i: usize, what: &str| {
        root.accessors.get(i).ok_or_else(|| {
            format!(
                "{what} names accessor {i}, but the file has {}",
                root.accessors.len()
            )
        })
    };
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (k, prim) in mesh.primitives.iter().enumerate() {
            let at = format!("mesh {m} / primitive {k}");
            for index in prim.attributes.values() {
                accessor(index.value(), &at)?;
            }
            if let Some(index) = &prim.indices {
                let a = accessor(index.value(), &at)?;
                match a.component_type {
                    Checked::Valid(GenericComponentType(
                        ComponentType::U8 | ComponentType::U16 | ComponentType::U32,
                    )) => {}
                    _ => {
                        return Err(format!(
                            "{at}: indices accessor {} is not of an unsigned integer type",
                            index.value()
                        ))
                    }
                }
            }
            for target in prim.targets.iter().flatten() {
                for index in [&target.positions, &target.normals, &target.tangents]
                    .into_iter()
                    .flatten()
                {
                    accessor(index.value(), &format!("{at} morph target"))?;
                }
            }
        }
    }
    for (b, buffer) in root.buffers.iter().enumerate() {
        if let Some(uri) = &buffer.uri {
            if !uri.contains(':') && !percent_decodes_to_utf8(uri) {
                return Err(format!(
                    "buffer {b}: its URI is not valid percent-encoded UTF-8"
                ));
            }
        }
    }
    Ok(())
}

fn percent_decodes_to_utf8(s: &str) -> bool {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = |c: u8| (c as char).to_digit(16);
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    std::str::from_utf8(&out).is_ok()
}

/// Parses, pre-checks ([`precheck`]) and validates the document, then loads its buffers
/// (relative to `path`'s folder), compressed views decoded ([`gltf_ext::read`]). Not guarded
/// against parser panics: callers wrap it.
fn document_and_buffers(
    bytes: &[u8],
    path: &Path,
) -> Result<(gltf::Document, Vec<gltf::buffer::Data>)> {
    let s = gltf_ext::read(bytes, path, precheck)?;
    Ok((s.document, s.buffers))
}

/// The file at `path` read the guarded way, with its normalised JSON (for writers that edit
/// the input: [`gltf_ext::Source::json`]).
pub(crate) fn read_source(path: &Path) -> Result<gltf_ext::Source> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    match crate::error::quiet_catch(|| gltf_ext::read(&bytes, path, precheck)) {
        Ok(r) => r,
        Err(_) => Err(Error::parse(
            path,
            "not a valid glTF file (the glTF parser failed on it)",
        )),
    }
}

fn load_checked(bytes: &[u8], format: Format, path: &Path) -> Result<Mesh> {
    let err = |m: String| Error::parse(path, m);
    let (document, buffers) = document_and_buffers(bytes, path)?;

    let mut out = SceneBuilder::default();
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let mut visited = vec![false; document.nodes().len()];
    match scene {
        Some(scene) => {
            // World transforms first: a skinned mesh is placed by its joints, which may sit
            // anywhere in the tree.
            let mut worlds = vec![None::<Mat4>; document.nodes().len()];
            let mut stack: Vec<(gltf::Node, Mat4)> =
                scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
            let mut steps = 0usize;
            while let Some((node, up)) = stack.pop() {
                steps += 1;
                if worlds[node.index()].is_some() || steps > 4 * worlds.len() + 16 {
                    continue;
                }
                let m = up * Mat4::from_cols_array_2d(&node.transform().matrix());
                worlds[node.index()] = Some(m);
                stack.extend(node.children().map(|c| (c, m)));
            }
            let mut joints = vec![false; document.nodes().len()];
            for j in document.skins().flat_map(|s| s.joints()) {
                joints[j.index()] = true;
            }
            let ctx = Walk {
                buffers: &buffers,
                worlds: &worlds,
                joints: &joints,
            };
            for node in scene.nodes() {
                walk(&node, Mat4::IDENTITY, None, &ctx, &mut visited, &mut out).map_err(err)?;
            }
        }
        None => {
            // No scene: take every mesh once, untransformed.
            out.notes
                .push("file has no scene: meshes read without node transforms".into());
            for mesh in document.meshes() {
                add_mesh(&mesh, None, Mat4::IDENTITY, None, &buffers, &mut out).map_err(err)?;
            }
        }
    }
    if out.positions.is_empty() {
        return Err(err("glTF scene contains no triangle meshes".into()));
    }
    let (file_vertices, file_faces) = (out.positions.len(), out.triangles.len());
    Ok(out.into_mesh(path, format, file_vertices, file_faces))
}

struct Walk<'a> {
    buffers: &'a [gltf::buffer::Data],
    /// World transform of every node reachable from the scene.
    worlds: &'a [Option<Mat4>],
    /// Whether each node is a joint of some skin.
    joints: &'a [bool],
}

/// Where a skinned mesh is in its bind pose: joint world × inverse bind matrix, when every joint
/// agrees on it (glTF ignores a skinned node's own transform). `None` when the file has no
/// inverse bind matrices or the joints disagree (a posed skin), and the node's transform is
/// used instead.
fn bind_transform(skin: &gltf::Skin, ctx: &Walk) -> Option<Mat4> {
    let reader = skin.reader(|b| ctx.buffers.get(b.index()).map(|d| &d.0[..]));
    let ibms: Vec<[[f32; 4]; 4]> = reader.read_inverse_bind_matrices()?.collect();
    let mut first: Option<Mat4> = None;
    for (j, ibm) in skin.joints().zip(&ibms) {
        let m = (*ctx.worlds.get(j.index())?)? * Mat4::from_cols_array_2d(ibm);
        match first {
            None => first = Some(m),
            Some(f) => {
                let scale = f.to_cols_array().iter().fold(1f32, |a, x| a.max(x.abs()));
                if !f.abs_diff_eq(m, 1e-4 * scale) {
                    return None;
                }
            }
        }
    }
    first.filter(|m| m.is_finite())
}

/// `holder`: the name of the nearest joint above `node` ([`Part::held_by`]).
fn walk(
    node: &gltf::Node,
    parent: Mat4,
    holder: Option<&str>,
    ctx: &Walk,
    visited: &mut [bool],
    out: &mut SceneBuilder,
) -> std::result::Result<(), String> {
    let i = node.index();
    if std::mem::replace(&mut visited[i], true) {
        return Err(format!(
            "node {i} is reached twice: the node graph is not a tree (cycle or shared child)"
        ));
    }
    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if !world.is_finite() {
        return Err(format!("node {i} has a non-finite transform"));
    }
    let own;
    let holder = if ctx.joints[i] {
        own = node
            .name()
            .map_or_else(|| format!("node {i}"), str::to_string);
        Some(own.as_str())
    } else {
        holder
    };
    if let Some(mesh) = node.mesh() {
        let skin = node.skin();
        let placed = skin
            .as_ref()
            .and_then(|s| bind_transform(s, ctx))
            .unwrap_or(world);
        let held_by = holder.filter(|_| skin.is_none());
        add_mesh(&mesh, Some(node), placed, held_by, ctx.buffers, out)?;
    }
    for child in node.children() {
        walk(&child, world, holder, ctx, visited, out)?;
    }
    Ok(())
}

fn add_mesh(
    mesh: &gltf::Mesh,
    node: Option<&gltf::Node>,
    world: Mat4,
    held_by: Option<&str>,
    buffers: &[gltf::buffer::Data],
    out: &mut SceneBuilder,
) -> std::result::Result<(), String> {
    let flip = world.determinant() < 0.0;
    for prim in mesh.primitives() {
        let label = format!(
            "{}mesh {}{} / primitive {}",
            node.map(|n| format!(
                "node {}{} / ",
                n.index(),
                n.name().map(|s| format!(" '{s}'")).unwrap_or_default()
            ))
            .unwrap_or_default(),
            mesh.index(),
            mesh.name().map(|s| format!(" '{s}'")).unwrap_or_default(),
            prim.index()
        );
        use gltf::mesh::Mode;
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            out.notes.push(format!(
                "{label}: skipped ({mode:?} primitives have no faces)"
            ));
            continue;
        }
        let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
            out.notes.push(format!("{label}: skipped (no POSITION)"));
            continue;
        };
        check_accessor(&pos_acc, buffers).map_err(|e| format!("{label}: POSITION {e}"))?;
        if let Some(idx) = prim.indices() {
            check_accessor(&idx, buffers).map_err(|e| format!("{label}: indices {e}"))?;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let pos = read_vec3(&pos_acc, buffers).map_err(|e| format!("{label}: POSITION {e}"))?;
        let base = out.positions.len();
        let part = out.parts.len() as u32;
        let n_before = out.positions.len();
        for (k, p) in pos.into_iter().enumerate() {
            let q = world.transform_point3(Vec3::from(p));
            out.positions.push(q.to_array());
            out.origins.push(VertexOrigin {
                part,
                index: k as u32,
            });
        }
        let nv = out.positions.len() - n_before;
        if out.positions.len() > MAX_ELEMENTS {
            return Err("more vertices than this tool accepts".into());
        }
        let indices: Vec<u32> = match reader.read_indices() {
            Some(ix) => ix.into_u32().collect(),
            None => (0..nv as u32).collect(),
        };
        if let Some(&bad) = indices.iter().find(|&&i| i as usize >= nv) {
            return Err(format!(
                "{label}: index {bad} is out of range for {nv} vertices"
            ));
        }
        let tri = |a: u32, b: u32, c: u32| {
            let (a, b, c) = (a + base as u32, b + base as u32, c + base as u32);
            if flip {
                [a, c, b]
            } else {
                [a, b, c]
            }
        };
        let before = out.triangles.len();
        match mode {
            Mode::Triangles => {
                for t in indices.chunks_exact(3) {
                    out.triangles.push(tri(t[0], t[1], t[2]));
                }
            }
            Mode::TriangleStrip => {
                for k in 0..indices.len().saturating_sub(2) {
                    let (a, b, c) = (indices[k], indices[k + 1], indices[k + 2]);
                    out.triangles.push(if k % 2 == 0 {
                        tri(a, b, c)
                    } else {
                        tri(b, a, c)
                    });
                }
            }
            _ => {
                for k in 1..indices.len().saturating_sub(1) {
                    out.triangles
                        .push(tri(indices[0], indices[k], indices[k + 1]));
                }
            }
        }
        let group = out.groups.len() as u32;
        out.groups.push(
            node.and_then(|n| n.name())
                .or(mesh.name())
                .map(str::to_string)
                .unwrap_or_else(|| label.clone()),
        );
        out.triangle_groups
            .extend(std::iter::repeat_n(group, out.triangles.len() - before));
        out.parts.push(Part {
            name: label,
            node: node.map(|n| n.index()),
            mesh: Some(mesh.index()),
            primitive: Some(prim.index()),
            vertices: nv,
            placement: Some(world.to_cols_array()),
            held_by: held_by.map(str::to_string),
        });
    }
    Ok(())
}

/// A VEC3 accessor's elements as `f32`: float, or integer (`KHR_mesh_quantization`: byte or
/// short, signed or not, normalized or not). The accessor has passed [`check_accessor`].
fn read_vec3(
    acc: &gltf::Accessor,
    buffers: &[gltf::buffer::Data],
) -> std::result::Result<Vec<[f32; 3]>, String> {
    use gltf::accessor::{DataType, Dimensions};
    if acc.dimensions() != Dimensions::Vec3 {
        return Err(format!("accessor {} is not VEC3", acc.index()));
    }
    let view = acc.view().ok_or("has no buffer view")?;
    let data = &buffers
        .get(view.buffer().index())
        .ok_or("names a missing buffer")?
        .0;
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem).max(elem);
    let start = view.offset() + acc.offset();
    let norm = acc.normalized();
    let ty = acc.data_type();
    let comp = |b: &[u8]| -> f32 {
        match ty {
            DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            DataType::I8 => {
                let x = b[0] as i8 as f32;
                if norm {
                    (x / 127.0).max(-1.0)
                } else {
                    x
                }
            }
            DataType::U8 => {
                let x = b[0] as f32;
                if norm {
                    x / 255.0
                } else {
                    x
                }
            }
            DataType::I16 => {
                let x = i16::from_le_bytes([b[0], b[1]]) as f32;
                if norm {
                    (x / 32767.0).max(-1.0)
                } else {
                    x
                }
            }
            DataType::U16 => {
                let x = u16::from_le_bytes([b[0], b[1]]) as f32;
                if norm {
                    x / 65535.0
                } else {
                    x
                }
            }
            DataType::U32 => f32::NAN,
        }
    };
    if ty == DataType::U32 {
        return Err(format!(
            "accessor {} is of type unsigned int, which glTF does not allow here",
            acc.index()
        ));
    }
    let cs = ty.size();
    (0..acc.count())
        .map(|k| {
            let at = start + k * stride;
            let e = data
                .get(at..at + elem)
                .ok_or_else(|| format!("accessor {} runs past its buffer", acc.index()))?;
            Ok([comp(e), comp(&e[cs..]), comp(&e[2 * cs..])])
        })
        .collect()
}

/// Refuses an accessor whose claimed extent does not fit its buffer view and buffer.
fn check_accessor(
    acc: &gltf::Accessor,
    buffers: &[gltf::buffer::Data],
) -> std::result::Result<(), String> {
    let count = acc.count();
    if count > MAX_ELEMENTS {
        return Err(format!(
            "accessor {} claims {count} elements, more than the {MAX_ELEMENTS} this tool accepts",
            acc.index()
        ));
    }
    if acc.sparse().is_some() {
        return Err(format!(
            "accessor {} is sparse, which is not supported",
            acc.index()
        ));
    }
    let Some(view) = acc.view() else {
        return Err(format!("accessor {} has no buffer view", acc.index()));
    };
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem).max(elem);
    let need = if count == 0 {
        0
    } else {
        acc.offset() as u128 + stride as u128 * (count as u128 - 1) + elem as u128
    };
    if need > view.length() as u128 {
        return Err(format!(
            "accessor {} needs {need} bytes but its buffer view holds {}",
            acc.index(),
            view.length()
        ));
    }
    let buf_len = buffers
        .get(view.buffer().index())
        .map(|d| d.0.len())
        .unwrap_or(0);
    if view.offset() as u128 + view.length() as u128 > buf_len as u128 {
        return Err(format!(
            "buffer view {} runs past the end of buffer {} ({buf_len} bytes)",
            view.index(),
            view.buffer().index()
        ));
    }
    Ok(())
}
