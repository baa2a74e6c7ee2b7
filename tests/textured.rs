//! Issue 22, "keep what the input carries": a textured OBJ (tests/data/textured-human.obj with
//! its MTL and PNG) rigs to a .glb that keeps the file's texture coordinates, normals and
//! materials, with the texture embedded, on the file's own vertices (split at the seams, each
//! weighted as its welded vertex); the validator and Blender accept it; the preview is the
//! untextured rig's. PLY and OBJ vertex colours become COLOR_0.

use crate::support::{autorig, data, report, rig_cpu, validate_gltf};
use serde_json::Value;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The JSON and BIN chunks of a GLB file.
pub fn glb_parts(path: &Path) -> (Value, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..4], b"glTF", "{}", path.display());
    let u = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    let jlen = u(12);
    let doc: Value = serde_json::from_slice(&b[20..20 + jlen]).unwrap();
    let at = 20 + jlen;
    let bin = if at + 8 <= b.len() {
        b[at + 8..at + 8 + u(at)].to_vec()
    } else {
        Vec::new()
    };
    (doc, bin)
}

/// The bytes of buffer view `v`.
fn view<'a>(doc: &Value, bin: &'a [u8], v: usize) -> &'a [u8] {
    let bv = &doc["bufferViews"][v];
    let off = bv["byteOffset"].as_u64().unwrap_or(0) as usize;
    &bin[off..off + bv["byteLength"].as_u64().unwrap() as usize]
}

/// Accessor `a` (tightly packed f32, u16 or u32 components) as rows of f64.
fn rows(doc: &Value, bin: &[u8], a: usize) -> Vec<Vec<f64>> {
    let acc = &doc["accessors"][a];
    let n = acc["count"].as_u64().unwrap() as usize;
    let width = match acc["type"].as_str().unwrap() {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        t => panic!("{t}"),
    };
    let bytes = view(doc, bin, acc["bufferView"].as_u64().unwrap() as usize);
    let off = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let (size, read): (usize, fn(&[u8]) -> f64) = match acc["componentType"].as_u64().unwrap() {
        5126 => (4, |b| f32::from_le_bytes(b.try_into().unwrap()) as f64),
        5123 => (2, |b| u16::from_le_bytes(b.try_into().unwrap()) as f64),
        5125 => (4, |b| u32::from_le_bytes(b.try_into().unwrap()) as f64),
        c => panic!("component type {c}"),
    };
    (0..n)
        .map(|i| {
            (0..width)
                .map(|k| {
                    let at = off + (i * width + k) * size;
                    read(&bytes[at..at + size])
                })
                .collect()
        })
        .collect()
}

/// The fixture's distinct face corners (v, vt, vn) and distinct `v` used, counted from its
/// text: what the output must keep apart and what a weld would merge them into.
fn fixture_corners() -> (usize, usize) {
    let text = std::fs::read_to_string(data("textured-human.obj")).unwrap();
    let mut corners = HashSet::new();
    let mut vs = HashSet::new();
    for l in text.lines() {
        if let Some(rest) = l.strip_prefix("f ") {
            for c in rest.split_whitespace() {
                corners.insert(c.to_string());
                vs.insert(c.split('/').next().unwrap().to_string());
            }
        }
    }
    (corners.len(), vs.len())
}

/// The fixture rigged once (CPU) with its preview, in the test target's scratch folder, and
/// the same mesh with no MTL, UVs or normals ("untextured"), rigged with its preview.
struct Rigs {
    glb: PathBuf,
    preview: PathBuf,
    plain_glb: PathBuf,
    plain_preview: PathBuf,
}

fn rigs() -> &'static Rigs {
    static R: OnceLock<Rigs> = OnceLock::new();
    R.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("textured");
        let plain_dir = dir.join("plain");
        std::fs::create_dir_all(&plain_dir).unwrap();
        let r = Rigs {
            glb: dir.join("textured.glb"),
            preview: dir.join("textured.png"),
            plain_glb: plain_dir.join("plain.glb"),
            plain_preview: plain_dir.join("plain.png"),
        };
        let obj = data("textured-human.obj");
        rig_cpu(&obj, &r.glb, &["--preview", r.preview.to_str().unwrap()]);
        // The same file name (the preview's title), without what the file carries beyond
        // its shape.
        let text = std::fs::read_to_string(&obj).unwrap();
        let plain: Vec<String> = text
            .lines()
            .filter(|l| {
                !["mtllib", "usemtl", "vt ", "vn "]
                    .iter()
                    .any(|t| l.starts_with(t))
            })
            .map(|l| match l.strip_prefix("f ") {
                Some(rest) => {
                    let vs: Vec<&str> = rest
                        .split_whitespace()
                        .map(|c| c.split('/').next().unwrap())
                        .collect();
                    format!("f {}", vs.join(" "))
                }
                None => l.to_string(),
            })
            .collect();
        let plain_obj = plain_dir.join("textured-human.obj");
        std::fs::write(&plain_obj, plain.join("\n") + "\n").unwrap();
        rig_cpu(
            &plain_obj,
            &r.plain_glb,
            &["--preview", r.plain_preview.to_str().unwrap()],
        );
        r
    })
}

/// Done-when 1: TEXCOORD_0 and NORMAL on every primitive, one primitive per material, the
/// texture embedded byte for byte and referenced by its material, PBR factors from the MTL,
/// every file corner kept (no merge across the UV seams) and the seam copies weighted alike;
/// the validator gives 0 errors and 0 warnings.
#[test]
fn a_textured_obj_keeps_its_uvs_normals_and_texture() {
    let r = rigs();
    let (doc, bin) = glb_parts(&r.glb);
    let prims = doc["meshes"][0]["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 2, "one primitive per material: {prims:?}");
    let attrs = &prims[0]["attributes"];
    for p in prims {
        for a in ["POSITION", "NORMAL", "TEXCOORD_0", "JOINTS_0", "WEIGHTS_0"] {
            assert!(p["attributes"][a].is_u64(), "{a} missing: {p}");
        }
        assert_eq!(p["attributes"], *attrs, "the primitives share the vertices");
    }
    // Materials: skin (textured; Ns 90 → roughness 1 − √0.09 = 0.7) and hair (Kd; black Ks).
    let mats = doc["materials"].as_array().unwrap();
    let by_name = |n: &str| {
        mats.iter()
            .find(|m| m["name"] == n)
            .unwrap_or_else(|| panic!("no material {n}: {mats:?}"))
    };
    let skin = &by_name("skin")["pbrMetallicRoughness"];
    let hair = &by_name("hair")["pbrMetallicRoughness"];
    assert!(
        (skin["roughnessFactor"].as_f64().unwrap() - 0.7).abs() < 1e-6,
        "{skin}"
    );
    assert_eq!(skin["metallicFactor"], 0.0);
    assert_eq!(hair["roughnessFactor"], 1.0);
    let kd: Vec<f64> = hair["baseColorFactor"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (got, want) in kd.iter().zip([0.25, 0.15, 0.08, 1.0]) {
        assert!((got - want).abs() < 1e-6, "hair Kd: {kd:?}");
    }
    assert!(hair.get("baseColorTexture").is_none());
    let tex = skin["baseColorTexture"]["index"].as_u64().unwrap() as usize;
    let img = doc["textures"][tex]["source"].as_u64().unwrap() as usize;
    let image = &doc["images"][img];
    assert_eq!(image["mimeType"], "image/png");
    assert!(image.get("uri").is_none(), "embedded, not referenced");
    let png = std::fs::read(data("textured-human.png")).unwrap();
    let embedded = view(&doc, &bin, image["bufferView"].as_u64().unwrap() as usize);
    assert!(embedded == png.as_slice(), "the PNG is embedded as it is");
    for (p, m) in prims.iter().zip(["skin", "hair"]) {
        let k = p["material"].as_u64().unwrap() as usize;
        assert_eq!(
            mats[k]["name"], m,
            "primitives in the file's material order"
        );
    }

    // Every file corner is an output vertex: UV seams are not merged.
    let (corners, file_vertices) = fixture_corners();
    let pos = rows(&doc, &bin, attrs["POSITION"].as_u64().unwrap() as usize);
    let uv = rows(&doc, &bin, attrs["TEXCOORD_0"].as_u64().unwrap() as usize);
    let nrm = rows(&doc, &bin, attrs["NORMAL"].as_u64().unwrap() as usize);
    let joints = rows(&doc, &bin, attrs["JOINTS_0"].as_u64().unwrap() as usize);
    let weights = rows(&doc, &bin, attrs["WEIGHTS_0"].as_u64().unwrap() as usize);
    assert_eq!(
        pos.len(),
        corners,
        "one output vertex per distinct (v, vt, vn)"
    );
    assert!(corners > file_vertices, "the fixture has seams");
    assert!(uv
        .iter()
        .flatten()
        .all(|&t| (-1e-6..=1.0 + 1e-6).contains(&t)));
    for n in &nrm {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-4, "unit normals: {n:?}");
    }
    // The copies of one file vertex (same position) carry the same weights.
    let mut first: HashMap<[u64; 3], usize> = HashMap::new();
    let mut copies = 0;
    for (i, p) in pos.iter().enumerate() {
        let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
        match first.get(&key) {
            Some(&j) => {
                copies += 1;
                assert_eq!(
                    (&joints[i], &weights[i]),
                    (&joints[j], &weights[j]),
                    "vertex {i}"
                );
            }
            None => {
                first.insert(key, i);
            }
        }
        let s: f64 = weights[i].iter().sum();
        assert!((s - 1.0).abs() < 1e-5, "weights of {i} sum to {s}");
    }
    assert_eq!(
        first.len(),
        file_vertices,
        "positions are the file's vertices"
    );
    report(&format!(
        "textured-human: {} output vertices for {file_vertices} file vertices ({copies} seam \
         copies), {} triangles in {} primitives, {} materials, texture {} bytes embedded",
        pos.len(),
        prims
            .iter()
            .map(
                |p| doc["accessors"][p["indices"].as_u64().unwrap() as usize]["count"]
                    .as_u64()
                    .unwrap()
                    / 3
            )
            .sum::<u64>(),
        prims.len(),
        mats.len(),
        png.len()
    ));
    validate_gltf("the textured OBJ rig", &r.glb);
}

/// Done-when 1: the preview and the joints are the untextured rig's (the rig never reads what
/// the file carries beyond its shape).
#[test]
fn the_textured_rig_is_the_untextured_one() {
    let r = rigs();
    let a = std::fs::read(&r.preview).unwrap();
    let b = std::fs::read(&r.plain_preview).unwrap();
    assert!(
        a == b,
        "preview PNGs differ ({} vs {} bytes)",
        a.len(),
        b.len()
    );
    let joints = |p: &Path| -> Vec<(String, Value)> {
        let (doc, _) = glb_parts(p);
        let skin = &doc["skins"][0]["joints"];
        skin.as_array()
            .unwrap()
            .iter()
            .map(|j| {
                let n = &doc["nodes"][j.as_u64().unwrap() as usize];
                (
                    n["name"].as_str().unwrap().to_string(),
                    n["translation"].clone(),
                )
            })
            .collect()
    };
    let (ja, jb) = (joints(&r.glb), joints(&r.plain_glb));
    assert!(ja.len() >= 17);
    assert_eq!(ja, jb, "the same joints");
    let (plain, _) = glb_parts(&r.plain_glb);
    assert!(plain["meshes"][0]["primitives"][0]["attributes"]
        .get("TEXCOORD_0")
        .is_none());
    report(&format!(
        "textured-human: preview {} bytes, identical to the untextured rig's; {} joints identical",
        a.len(),
        ja.len()
    ));
}

/// Done-when 1: Blender's importer shows the texture on the material (an Image Texture node
/// on the Principled BSDF's Base Color, packed, with a picture) and reads the UVs and normals.
#[test]
fn blender_shows_the_texture_of_a_textured_obj_rig() {
    let r = rigs();
    let Some((ok, line)) =
        crate::support::blender("blender_texture_check.py", &r.glb, "BLENDER_TEXTURE ")
    else {
        report("SKIPPED blender_shows_the_texture_of_a_textured_obj_rig: set AUTORIG_BLENDER");
        return;
    };
    report(&format!("blender texture import: {line}"));
    assert!(ok, "{line}");
    assert!(line.contains("textured-human.png"), "{line}");
}

/// A capped cylinder along +Y and a two-joint skeleton for it (no humanoid checks: a given
/// skeleton), for the vertex-colour tests.
fn tube(dir: &Path) -> (Vec<[f32; 3]>, Vec<[u32; 3]>, PathBuf) {
    let (p, f) = autorig::testing::cylinder(0.2, 2.0, 12, 9, true);
    let skel = dir.join("tube.json");
    std::fs::write(
        &skel,
        r#"{"joints": [
            {"name": "a", "canonical": null, "parent": -1, "position": [0, 0.1, 0]},
            {"name": "b", "canonical": null, "parent": 0, "position": [0, 1.0, 0]}]}"#,
    )
    .unwrap();
    (p, f, skel)
}

/// The sRGB-decoded linear value of an 8-bit component.
fn linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// PLY `red green blue` (uchar) and OBJ `v x y z r g b` (0–1) vertex colours become COLOR_0
/// (linear, VEC3 when opaque) on the file's vertices; the validator accepts both.
#[test]
fn vertex_colours_become_color_0() {
    let dir = tempfile::tempdir().unwrap();
    let (p, f, skel) = tube(dir.path());
    let rgb = |i: usize| [(i * 20 % 256) as u8, 128, (255 - i * 7 % 256) as u8];
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        p.len(),
        f.len()
    );
    for (i, v) in p.iter().enumerate() {
        let c = rgb(i);
        ply += &format!("{} {} {} {} {} {}\n", v[0], v[1], v[2], c[0], c[1], c[2]);
    }
    let mut obj = String::new();
    for (i, v) in p.iter().enumerate() {
        let c = rgb(i).map(|x| x as f32 / 255.0);
        obj += &format!("v {} {} {} {} {} {}\n", v[0], v[1], v[2], c[0], c[1], c[2]);
    }
    for t in &f {
        ply += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    for (name, text) in [("tube.ply", ply), ("tube.obj", obj)] {
        let mesh = dir.path().join(name);
        std::fs::write(&mesh, text).unwrap();
        let glb = dir.path().join(format!("{name}.glb"));
        rig_cpu(&mesh, &glb, &["--skeleton", skel.to_str().unwrap()]);
        let (doc, bin) = glb_parts(&glb);
        let attrs = &doc["meshes"][0]["primitives"][0]["attributes"];
        let a = attrs["COLOR_0"].as_u64().expect("COLOR_0") as usize;
        assert_eq!(
            doc["accessors"][a]["type"], "VEC3",
            "opaque colours as VEC3"
        );
        let col = rows(&doc, &bin, a);
        let pos = rows(&doc, &bin, attrs["POSITION"].as_u64().unwrap() as usize);
        assert_eq!(col.len(), p.len(), "{name}: the file's vertices");
        let mut worst = 0f64;
        for (c, q) in col.iter().zip(&pos) {
            // Each output vertex is a file vertex (the tube has no duplicate positions).
            let i = p
                .iter()
                .position(|v| (0..3).all(|k| v[k] as f64 == q[k]))
                .expect("a file vertex");
            for (got, want) in c.iter().zip(rgb(i)) {
                worst = worst.max((got - linear(want)).abs());
            }
        }
        assert!(worst < 1e-5, "{name}: colours off by {worst}");
        report(&format!(
            "{name}: COLOR_0 on {} vertices, max error vs the file's sRGB decoded {worst:.1e}",
            col.len()
        ));
        validate_gltf(&format!("the vertex-coloured {name} rig"), &glb);
    }
}

/// A material library or texture that cannot be read costs the output its material, not the
/// rig: the run succeeds, says so, and writes the UVs.
#[test]
fn a_missing_texture_is_a_notice() {
    let dir = tempfile::tempdir().unwrap();
    let (p, f, skel) = tube(dir.path());
    let mut obj = String::from("mtllib tube.mtl\nusemtl paint\n");
    for v in &p {
        obj += &format!(
            "v {} {} {}\nvt {} {}\n",
            v[0],
            v[1],
            v[2],
            v[0] + 0.5,
            v[1] / 2.0
        );
    }
    for t in &f {
        let c = t.map(|i| format!("{0}/{0}", i + 1));
        obj += &format!("f {} {} {}\n", c[0], c[1], c[2]);
    }
    let mesh = dir.path().join("tube.obj");
    std::fs::write(&mesh, obj).unwrap();
    std::fs::write(
        dir.path().join("tube.mtl"),
        "newmtl paint\nKd 1 0 0\nmap_Kd gone.png\n",
    )
    .unwrap();
    let glb = dir.path().join("tube.glb");
    let (code, _, err) = autorig(&[
        "--backend",
        "cpu",
        "rig",
        mesh.to_str().unwrap(),
        "-o",
        glb.to_str().unwrap(),
        "--skeleton",
        skel.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("gone.png"),
        "the missing texture is named: {err}"
    );
    let (doc, _) = glb_parts(&glb);
    let prim = &doc["meshes"][0]["primitives"][0];
    assert!(prim["attributes"]["TEXCOORD_0"].is_u64());
    let m = prim["material"].as_u64().unwrap() as usize;
    assert!(doc["materials"][m]["pbrMetallicRoughness"]
        .get("baseColorTexture")
        .is_none());
    assert!(doc.get("images").is_none());
    validate_gltf("the OBJ rig with a missing texture", &glb);
}
