//! Issue 7, done-when 2: malformed and hostile files. Each is given to `autorig rig`, which must
//! answer with one line on stderr naming the file, exit code 2 (bad input), write nothing, and
//! stay within a second of CPU time and 100 MiB of memory (measured for the child with `wait4`).

use crate::support::{autorig, data, our_lines};

struct Case {
    name: &'static str,
    bytes: Option<Vec<u8>>,
    /// Expected words in the message.
    says: &'static str,
}

/// The tetrahedron glTF of `fuzz/seeds/gltf` as JSON text with `{buffer}` standing for the
/// buffer object, so cases can change one thing at a time.
const TETRA: &str = r#"{"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"children": [1], "translation": [1, 0, 0]}, {"mesh": 0, "scale": [2, 2, 2]}], "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}], "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 1]}, {"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"}], "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 24}], "buffers": [{buffer}]}"#;
const TETRA_DATA: &str = r#"{"byteLength": 72, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAACAAEAAAABAAMAAAADAAIAAQACAAMA"}"#;

fn tetra_gltf(edit: impl Fn(String) -> String) -> Vec<u8> {
    edit(TETRA.replace("{buffer}", TETRA_DATA)).into_bytes()
}

/// A GLB container around `json` and `bin` (each padded to 4 bytes).
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    if !b.is_empty() {
        out.extend((b.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(b);
    }
    out
}

/// The tetrahedron's 72-byte buffer (4 f32 positions, 12 u16 indices).
fn tetra_bin() -> Vec<u8> {
    let mut b = Vec::new();
    for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]] {
        for c in p {
            b.extend(c.to_le_bytes());
        }
    }
    for i in [0u16, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3] {
        b.extend(i.to_le_bytes());
    }
    b
}

fn tetra_glb(edit: impl Fn(String) -> String) -> Vec<u8> {
    glb(
        &edit(TETRA.replace("{buffer}", r#"{"byteLength": 72}"#)),
        &tetra_bin(),
    )
}

const PLY_HEAD: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

fn cases() -> Vec<Case> {
    let cesium = std::fs::read(data("CesiumMan.glb")).unwrap();
    let fbx_box = std::fs::read(data("box2.fbx")).unwrap();
    let no_objects = fbx_box.windows(9).position(|w| w == b"\nObjects:").unwrap();
    let mut fbx_binary = b"Kaydara FBX Binary  \0\x1a\0".to_vec();
    fbx_binary.extend(7400u32.to_le_bytes());
    fbx_binary.extend([0x40, 0, 0, 0, 0, 0, 0, 0]);
    let mut garbage = Vec::new();
    let mut r = autorig::rng::Rng(99);
    for _ in 0..4096 {
        garbage.push((r.next_f32() * 256.0) as u8);
    }
    let c = |name, bytes: &[u8], says| Case {
        name,
        bytes: Some(bytes.to_vec()),
        says,
    };
    let owned = |name, bytes: Vec<u8>, says| Case {
        name,
        bytes: Some(bytes),
        says,
    };
    let mut deep = "[".repeat(100_000);
    deep.insert_str(0, "{\"asset\": ");
    vec![
        c("empty.obj", b"", "empty"),
        c("empty.glb", b"", "empty"),
        c("empty.ply", b"", "empty"),
        c("empty.stl", b"", "empty"),
        c("truncated.glb", &cesium[..cesium.len() / 3], "glTF"),
        c("header-only.glb", &cesium[..12], "glTF"),
        c("garbage.glb", &garbage, "glTF"),
        c("garbage.gltf", &garbage, "glTF"),
        c("garbage.ply", &garbage, "PLY"),
        c("garbage.obj", &garbage, "OBJ"),
        c("garbage.stl", &garbage, "STL"),
        c("broken.gltf", b"{\"asset\": {\"version\": \"2.0\"", "glTF"),
        c("nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        c("overflow.obj", b"v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        c(
            "inf.stl",
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex inf 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n",
            "non-finite",
        ),
        c(
            "truncated-ascii.stl",
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0",
            "vertex needs 3 numbers",
        ),
        c("out-of-range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "OBJ"),
        c("huge-index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 1099511627776\n", "OBJ"),
        c("negative.obj", b"v 0 0 0\nf -5 -6 -7\n", "OBJ"),
        c("no-faces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
        c("binary-as.obj", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01", "OBJ"),
        c(
            "degenerate.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 1\nf 2 2 3\nf 1 2 2\n",
            "no faces left",
        ),
        c(
            "one-triangle.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            "too small",
        ),
        owned(
            "out-of-range.ply",
            format!("{PLY_HEAD}0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").into_bytes(),
            "only 3 vertices",
        ),
        owned(
            "negative-index.ply",
            format!("{PLY_HEAD}0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n").into_bytes(),
            "invalid vertex index -1",
        ),
        c(
            "huge-count.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 1099511627776\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
            "1099511627776",
        ),
        c(
            "huge-list.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\xff\xff\xff\xff",
            "invalid list length 4294967295",
        ),
        c(
            "truncated.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00\x00\x00",
            "too short",
        ),
        c(
            "middle-endian.ply",
            b"ply\nformat binary_middle_endian 1.0\nelement vertex 0\nend_header\n",
            "PLY",
        ),
        c(
            "no-end-header.ply",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
            "PLY",
        ),
        c(
            "wrong-count.stl",
            &{
                let mut b = vec![0u8; 80];
                b.extend(1_000_000_000u32.to_le_bytes());
                b.extend([0u8; 50]);
                b
            },
            "declares 1000000000 facets",
        ),
        owned(
            "accessor-2e31.glb",
            tetra_glb(|j| j.replace(r#""count": 4,"#, r#""count": 2147483648,"#)),
            "claims 2147483648 elements",
        ),
        owned(
            "accessor-2e31.gltf",
            tetra_gltf(|j| j.replace(r#""count": 12,"#, r#""count": 2147483648,"#)),
            "claims 2147483648 elements",
        ),
        owned(
            "self-child.gltf",
            tetra_gltf(|j| j.replace(r#""children": [1]"#, r#""children": [0, 1]"#)),
            "not a tree",
        ),
        owned(
            "node-cycle.glb",
            tetra_glb(|j| {
                j.replace(
                    r#"{"mesh": 0, "scale": [2, 2, 2]}"#,
                    r#"{"mesh": 0, "children": [0]}"#,
                )
            }),
            "not a tree",
        ),
        owned(
            "view-past-buffer.glb",
            tetra_glb(|j| j.replace(r#""byteOffset": 48, "byteLength": 24"#, r#""byteOffset": 48, "byteLength": 2400"#)),
            "runs past the end of buffer 0",
        ),
        owned(
            "index-out-of-range.glb",
            glb(&TETRA.replace("{buffer}", r#"{"byteLength": 72}"#), &{
                let mut b = tetra_bin();
                let n = b.len();
                b[n - 2..].copy_from_slice(&999u16.to_le_bytes());
                b
            }),
            "index 999 is out of range",
        ),
        owned(
            "missing-buffer.gltf",
            TETRA
                .replace("{buffer}", r#"{"byteLength": 72, "uri": "no-such-file.bin"}"#)
                .into_bytes(),
            "glTF",
        ),
        owned(
            "bad-base64.gltf",
            TETRA
                .replace(
                    "{buffer}",
                    r#"{"byteLength": 72, "uri": "data:application/octet-stream;base64,!!!!"}"#,
                )
                .into_bytes(),
            "glTF",
        ),
        owned(
            "no-meshes.glb",
            glb(r#"{"asset": {"version": "2.0"}, "scenes": [{"nodes": []}]}"#, b""),
            "glTF",
        ),
        owned(
            "version-1.glb",
            {
                let mut b = tetra_glb(|j| j);
                b[4] = 1;
                b
            },
            "glTF",
        ),
        owned(
            "chunk-past-end.glb",
            {
                let mut b = tetra_glb(|j| j);
                b[12..16].copy_from_slice(&0x7fff_fff0u32.to_le_bytes());
                b
            },
            "glTF",
        ),
        owned("deep-nesting.gltf", deep.into_bytes(), "glTF"),
        owned(
            "draco.gltf",
            tetra_gltf(|j| {
                j.replacen(
                    r#""asset""#,
                    r#""extensionsUsed": ["KHR_draco_mesh_compression"], "extensionsRequired": ["KHR_draco_mesh_compression"], "asset""#,
                    1,
                )
            }),
            "Draco-compressed (KHR_draco_mesh_compression), which is not supported",
        ),
        owned(
            "meshopt-corrupt.glb",
            tetra_glb(|j| {
                j.replacen(
                    r#"{"buffer": 0, "byteOffset": 0, "byteLength": 48}"#,
                    r#"{"buffer": 0, "byteOffset": 0, "byteLength": 48, "byteStride": 12, "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteOffset": 48, "byteLength": 24, "byteStride": 12, "count": 4, "mode": "ATTRIBUTES"}}}"#,
                    1,
                )
            }),
            "EXT_meshopt_compression",
        ),
        c("empty.off", b"", "empty"),
        c("garbage.off", &garbage, "OFF"),
        c("truncated.off", b"OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n", "declares 4 vertices and 2 faces, but the file has only 5 lines"),
        c("truncated-face.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "lists fewer indices"),
        c("out-of-range.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n", "only 3 vertices"),
        c("absurd-counts.off", b"OFF\n4000000000 1 0\n0 0 0\n", "more than"),
        c("counts-past-file.off", b"OFF\n1000000 1 0\n0 0 0\n", "only 3 lines"),
        c("extra-data.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", "data after"),
        c("bad-header.off", b"PLY\n3 1 0\n", "not an OFF file"),
        c("empty.fbx", b"", "empty"),
        c("garbage.fbx", &garbage, "not a valid FBX file"),
        c("truncated.fbx", &fbx_box[..fbx_box.len() / 2], "FBX"),
        c("truncated-binary.fbx", &fbx_binary, "not a valid FBX file"),
        c("no-meshes.fbx", &fbx_box[..no_objects], "FBX scene contains no polygon meshes"),
        Case { name: "missing.obj", bytes: None, says: "no such file" },
        Case { name: "a-directory.obj", bytes: None, says: "directory" },
        c("mesh.xyz", b"v 0 0 0\n", "unknown mesh format"),
        c("no-extension", b"v 0 0 0\n", "unknown mesh format"),
    ]
}

/// Runs `autorig` with `args` as a child and returns (exit code, stdout, stderr, CPU seconds
/// from `wait4`, peak resident bytes as the child measured itself: VmHWM).
// The child is reaped by `wait4` itself, which `Child::wait` cannot replace (it gives no usage).
#[allow(clippy::zombie_processes)]
fn run_measured(args: &[&str]) -> (i32, String, String, f64, u64) {
    use std::io::Read;
    let peak = tempfile::NamedTempFile::new().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_autorig"))
        .args(args)
        .env("AUTORIG_PEAK_MEMORY_FILE", peak.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("autorig runs");
    let (mut out, mut err) = (String::new(), String::new());
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let mut status = 0;
    // SAFETY: plain libc call on our own child's pid with valid out-pointers.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let cpu = secs(usage.ru_utime) + secs(usage.ru_stime);
    let mem = std::fs::read_to_string(peak.path())
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .expect("the child wrote its peak memory");
    (code, out, err, cpu, mem)
}

#[test]
fn hostile_files_fail_fast_with_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("a-directory.obj")).unwrap();
    let cases = cases();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    let (mut worst_cpu, mut worst_mem) = (0f64, 0u64);
    let mut failures = Vec::new();
    for case in &cases {
        let path = dir.path().join(case.name);
        if let Some(b) = &case.bytes {
            std::fs::write(&path, b).unwrap();
        }
        let out = dir.path().join("out.glb");
        let before: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        let (code, stdout, stderr, cpu, mem) = run_measured(&[
            "--backend",
            "cpu",
            "rig",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let lines = our_lines(&stderr);
        let line = lines.first().copied().unwrap_or("");
        let after: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        let checks = [
            (code == 2, format!("exit code {code}")),
            (!stderr.contains("panicked"), "panicked".to_string()),
            (lines.len() == 1, format!("{} lines", lines.len())),
            (line.starts_with("error: "), "no 'error: '".into()),
            (line.contains(case.name), "does not name the file".into()),
            (
                line.contains(case.says),
                format!("does not say '{}'", case.says),
            ),
            (stdout.is_empty(), "wrote to stdout".into()),
            (
                before.len() == after.len() && !out.exists(),
                "wrote a file".into(),
            ),
            (cpu < 1.0, format!("{cpu:.2} s of CPU")),
            (mem < 100 << 20, format!("{} MiB peak", mem >> 20)),
        ];
        for (ok, what) in checks {
            if !ok {
                failures.push(format!("{}: {what}: {stderr}", case.name));
            }
        }
        worst_cpu = worst_cpu.max(cpu);
        worst_mem = worst_mem.max(mem);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    crate::support::report(&format!(
        "hostile files: {} cases, worst {:.3} s CPU, {} MiB peak",
        cases.len(),
        worst_cpu,
        worst_mem >> 20
    ));
}

#[test]
fn info_on_malformed_files_gives_the_same_one_line_errors() {
    // `info` shares the loaders; spot-check that it answers alike.
    let dir = tempfile::tempdir().unwrap();
    for case in cases().iter().filter(|c| c.bytes.is_some()).step_by(5) {
        let path = dir.path().join(case.name);
        std::fs::write(&path, case.bytes.as_ref().unwrap()).unwrap();
        let (code, _, stderr) = autorig(&["--backend", "cpu", "info", path.to_str().unwrap()]);
        let lines = our_lines(&stderr);
        if case.says == "no faces left" || case.says == "too small" {
            continue; // loadable: `info` reports them, only `rig` refuses
        }
        assert_eq!(code, 2, "{}: {stderr}", case.name);
        assert_eq!(lines.len(), 1, "{}: {lines:?}", case.name);
        assert!(lines[0].contains(case.says), "{}: {}", case.name, lines[0]);
    }
}
