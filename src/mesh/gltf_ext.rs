//! The glTF extensions people publish with, turned into a plain glTF before anything else reads
//! the file:
//!
//! - `EXT_meshopt_compression` (gltfpack, gltf-transform): every compressed buffer view is decoded
//!   (meshoptimizer's vertex/index codecs and its OCTAHEDRAL / QUATERNION / EXPONENTIAL / COLOR
//!   filters) into the bytes its plain `byteOffset`/`byteLength`/`byteStride` describe, in the
//!   buffer it names (the "fallback" buffer, which has no data of its own), and the extension
//!   is removed from the JSON, which is then a valid uncompressed glTF;
//! - `KHR_mesh_quantization`: integer attributes, read by the loader's accessor reader; kept in
//!   the JSON (the accessors stay quantized);
//! - `EXT_texture_webp`, `KHR_texture_basisu`: textures are not decoded by this tool, only carried
//!   through; for the `gltf` crate's validation a texture whose only source is in one of these
//!   extensions is given that source;
//! - `KHR_draco_mesh_compression` when required: refused in one line (no Draco decoder here).

use crate::error::{Error, Result};
use serde_json::Value;
use std::path::Path;

/// Largest buffer (bytes) a file may declare before we allocate it (a decoded fallback buffer).
const MAX_BUFFER_BYTES: u64 = 1 << 31;

/// Extensions the loader handles itself, so the `gltf` crate need not know them.
const HANDLED: &[&str] = &[
    "EXT_meshopt_compression",
    "KHR_mesh_quantization",
    "EXT_texture_webp",
    "KHR_texture_basisu",
];

const MESHOPT: &str = "EXT_meshopt_compression";

/// A glTF file read and normalised.
pub(crate) struct Source {
    /// The document as the `gltf` crate sees it (validated).
    pub document: gltf::Document,
    /// Its buffers, loaded, with every compressed view decoded in place.
    pub buffers: Vec<gltf::buffer::Data>,
    /// The file's own JSON with `EXT_meshopt_compression` removed (the views describe the
    /// decoded bytes in `buffers`): what a writer starts from, so every extension and extra
    /// this crate does not model survives.
    pub json: Value,
}

/// The JSON chunk and the binary chunk (if any) of a `.gltf` or `.glb` file's bytes.
fn split(bytes: &[u8]) -> std::result::Result<(Vec<u8>, Option<Vec<u8>>), String> {
    if bytes.starts_with(b"glTF") {
        let glb =
            gltf::Glb::from_slice(bytes).map_err(|e| format!("not a valid glTF file: {e}"))?;
        Ok((glb.json.into_owned(), glb.bin.map(|b| b.into_owned())))
    } else {
        Ok((bytes.to_vec(), None))
    }
}

fn names(json: &Value, key: &str) -> Vec<String> {
    json[key]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

fn remove_name(json: &mut Value, key: &str, name: &str) {
    if let Some(a) = json.get_mut(key).and_then(Value::as_array_mut) {
        a.retain(|v| v.as_str() != Some(name));
        if a.is_empty() {
            json.as_object_mut().expect("root object").remove(key);
        }
    }
}

/// Removes `ext` from `v`'s `extensions` object (and the object when it becomes empty).
fn remove_extension(v: &mut Value, ext: &str) -> Option<Value> {
    let obj = v.as_object_mut()?;
    let exts = obj.get_mut("extensions")?.as_object_mut()?;
    let out = exts.remove(ext);
    if exts.is_empty() {
        obj.remove("extensions");
    }
    out
}

/// Reads and normalises a glTF/GLB file's bytes (`path` for messages and external buffers).
/// `precheck` runs on the parsed root before the `gltf` crate validates it. Not guarded
/// against parser panics: callers wrap it.
pub(crate) fn read(
    bytes: &[u8],
    path: &Path,
    precheck: impl Fn(&gltf::json::Root) -> std::result::Result<(), String>,
) -> Result<Source> {
    let err = |m: String| Error::parse(path, m);
    let (text, mut blob) = split(bytes).map_err(err)?;
    let mut json: Value =
        serde_json::from_slice(&text).map_err(|e| err(format!("not a valid glTF file: {e}")))?;
    if !json.is_object() {
        return Err(err(
            "not a valid glTF file: the JSON is not an object".into()
        ));
    }
    let required = names(&json, "extensionsRequired");
    if required.iter().any(|e| e == "KHR_draco_mesh_compression") {
        return Err(err(
            "its meshes are Draco-compressed (KHR_draco_mesh_compression), which is not supported; \
             decompress the file first"
                .into(),
        ));
    }

    // The compressed views (index, extension object), taken out of the JSON.
    let mut compressed: Vec<(usize, Value)> = Vec::new();
    if let Some(views) = json.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for (i, v) in views.iter_mut().enumerate() {
            if let Some(ext) = remove_extension(v, MESHOPT) {
                compressed.push((i, ext));
            }
        }
    }
    let mut fallback = Vec::new();
    if let Some(buffers) = json.get_mut("buffers").and_then(Value::as_array_mut) {
        for (i, b) in buffers.iter_mut().enumerate() {
            if let Some(ext) = remove_extension(b, MESHOPT) {
                if ext["fallback"].as_bool() == Some(true) && b.get("uri").is_none() {
                    fallback.push(i);
                }
            }
        }
    }
    remove_name(&mut json, "extensionsUsed", MESHOPT);
    remove_name(&mut json, "extensionsRequired", MESHOPT);

    // What the gltf crate validates: our extensions taken off the required list, and textures
    // whose source is only in a texture extension given that source.
    let mut for_crate = json.clone();
    for name in HANDLED {
        remove_name(&mut for_crate, "extensionsRequired", name);
    }
    if let Some(textures) = for_crate.get_mut("textures").and_then(Value::as_array_mut) {
        for t in textures {
            if t.get("source").is_none() {
                let src = ["EXT_texture_webp", "KHR_texture_basisu"]
                    .iter()
                    .find_map(|e| t["extensions"][e]["source"].as_u64());
                if let Some(s) = src {
                    t["source"] = Value::from(s);
                }
            }
        }
    }
    let root: gltf::json::Root = serde_json::from_value(for_crate)
        .map_err(|e| err(format!("not a valid glTF file: {e}")))?;
    precheck(&root).map_err(|m| err(format!("not a valid glTF file: {m}")))?;
    let document =
        gltf::Document::from_json(root).map_err(|e| err(format!("not a valid glTF file: {e}")))?;

    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let i = buffer.index();
        let len = buffer.length() as u64;
        let data = if fallback.contains(&i) {
            if len > MAX_BUFFER_BYTES {
                return Err(err(format!(
                    "buffer {i} declares {len} bytes, more than the {MAX_BUFFER_BYTES} this tool accepts"
                )));
            }
            gltf::buffer::Data(vec![0; (len as usize).next_multiple_of(4)])
        } else {
            let d =
                gltf::buffer::Data::from_source_and_blob(buffer.source(), path.parent(), &mut blob)
                    .map_err(|e| err(format!("cannot load glTF buffers: {e}")))?;
            if (d.len() as u64) < len {
                return Err(err(format!(
                    "cannot load glTF buffers: buffer {i} holds {} bytes but declares {len}",
                    d.len()
                )));
            }
            d
        };
        buffers.push(data);
    }
    for (view, ext) in &compressed {
        decode_view(ext, &json["bufferViews"][*view], &mut buffers)
            .map_err(|m| err(format!("buffer view {view} ({MESHOPT}): {m}")))?;
    }
    Ok(Source {
        document,
        buffers,
        json,
    })
}

/// Decodes one compressed view (`ext`: its extension object, `plain`: the view's own fields)
/// into the buffer the view names.
fn decode_view(
    ext: &Value,
    plain: &Value,
    buffers: &mut [gltf::buffer::Data],
) -> std::result::Result<(), String> {
    let field = |v: &Value, k: &str| -> std::result::Result<u64, String> {
        v[k].as_u64().ok_or_else(|| format!("no valid {k}"))
    };
    let src_buffer = field(ext, "buffer")? as usize;
    let src_offset = ext["byteOffset"].as_u64().unwrap_or(0);
    let src_len = field(ext, "byteLength")?;
    let stride = field(ext, "byteStride")?;
    let count = field(ext, "count")?;
    let mode = ext["mode"].as_str().unwrap_or("");
    let filter = ext["filter"].as_str().unwrap_or("NONE");
    let dst_buffer = field(plain, "buffer")? as usize;
    let dst_offset = plain["byteOffset"].as_u64().unwrap_or(0);
    let dst_len = field(plain, "byteLength")?;

    let need = count
        .checked_mul(stride)
        .filter(|&n| n <= MAX_BUFFER_BYTES)
        .ok_or("count × byteStride is too large")?;
    if need > dst_len {
        return Err(format!(
            "decodes to {need} bytes, more than the view's byteLength {dst_len}"
        ));
    }
    match mode {
        "ATTRIBUTES" if stride % 4 == 0 && (4..=256).contains(&stride) => {}
        "TRIANGLES" if count % 3 != 0 => {
            return Err("TRIANGLES count is not a multiple of 3".into())
        }
        "TRIANGLES" | "INDICES" if stride == 2 || stride == 4 => {}
        "ATTRIBUTES" | "TRIANGLES" | "INDICES" => {
            return Err(format!("byteStride {stride} is not valid for mode {mode}"))
        }
        _ => return Err(format!("unknown mode '{mode}'")),
    }
    let src = buffers
        .get(src_buffer)
        .ok_or_else(|| format!("names buffer {src_buffer}, which does not exist"))?;
    let src = src
        .0
        .get(src_offset as usize..src_offset.saturating_add(src_len) as usize)
        .ok_or_else(|| format!("its compressed bytes run past the end of buffer {src_buffer}"))?;
    // Decoded into u32 words, so the filters see aligned 16- and 32-bit components.
    let mut words = vec![0u32; (need as usize).div_ceil(4)];
    let out: &mut [u8] = &mut bytemuck::cast_slice_mut::<u32, u8>(&mut words)[..need as usize];
    let (n, s) = (count as usize, stride as usize);
    // SAFETY: `out` holds exactly `n × s` bytes; meshoptimizer's decoders bounds-check the
    // encoded input (they are documented as safe for untrusted data) and write at most
    // `n × s` bytes; the filters read and write `n` elements of `s` bytes in place.
    let rc = unsafe {
        use meshopt::ffi;
        let dst = out.as_mut_ptr().cast();
        match mode {
            "ATTRIBUTES" => ffi::meshopt_decodeVertexBuffer(dst, n, s, src.as_ptr(), src.len()),
            "TRIANGLES" => ffi::meshopt_decodeIndexBuffer(dst, n, s, src.as_ptr(), src.len()),
            _ => ffi::meshopt_decodeIndexSequence(dst, n, s, src.as_ptr(), src.len()),
        }
    };
    if rc != 0 {
        return Err(format!(
            "the compressed data is corrupt (decoder error {rc})"
        ));
    }
    if mode == "ATTRIBUTES" {
        let dst = out.as_mut_ptr().cast();
        match filter {
            "NONE" => {}
            // SAFETY: as above; each filter's stride rule is checked first.
            "OCTAHEDRAL" if s == 4 || s == 8 => unsafe {
                meshopt::ffi::meshopt_decodeFilterOct(dst, n, s)
            },
            "QUATERNION" if s == 8 => unsafe { meshopt::ffi::meshopt_decodeFilterQuat(dst, n, s) },
            "EXPONENTIAL" => unsafe { meshopt::ffi::meshopt_decodeFilterExp(dst, n, s) },
            "COLOR" if s == 4 || s == 8 => unsafe {
                meshopt::ffi::meshopt_decodeFilterColor(dst, n, s)
            },
            "OCTAHEDRAL" | "QUATERNION" | "COLOR" => {
                return Err(format!("byteStride {s} is not valid for filter {filter}"))
            }
            other => return Err(format!("unknown filter '{other}'")),
        }
    }
    let dst = buffers
        .get_mut(dst_buffer)
        .ok_or_else(|| format!("names buffer {dst_buffer}, which does not exist"))?;
    let slot = dst
        .0
        .get_mut(dst_offset as usize..dst_offset.saturating_add(need) as usize)
        .ok_or_else(|| format!("runs past the end of buffer {dst_buffer}"))?;
    slot.copy_from_slice(out);
    Ok(())
}
