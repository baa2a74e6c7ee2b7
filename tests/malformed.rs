//! Malformed inputs: each gives one line on stderr naming the file, exit code 2, no panic.

use crate::support::{autorig, data, our_lines};

struct Case {
    name: &'static str,
    bytes: Option<Vec<u8>>,
    /// Expected words in the message.
    says: &'static str,
}

fn cases() -> Vec<Case> {
    let cesium = std::fs::read(data("CesiumMan.glb")).unwrap();
    let mut garbage = Vec::new();
    let mut r = autorig::testing::Rng(99);
    for _ in 0..4096 {
        garbage.push((r.next_f32() * 256.0) as u8);
    }
    let c = |name, bytes: &[u8], says| Case {
        name,
        bytes: Some(bytes.to_vec()),
        says,
    };
    vec![
        c("empty.obj", b"", "empty"),
        c("empty.glb", b"", "empty"),
        c("truncated.glb", &cesium[..cesium.len() / 3], "glTF"),
        c("header-only.glb", &cesium[..12], "glTF"),
        c("garbage.glb", &garbage, "glTF"),
        c("garbage.ply", &garbage, "PLY"),
        c("garbage.obj", &garbage, "OBJ"),
        c("garbage.stl", &garbage, "STL"),
        c("broken.gltf", b"{\"asset\": {\"version\": \"2.0\"", "glTF"),
        c("nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        c(
            "inf.stl",
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex inf 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n",
            "non-finite",
        ),
        c("out-of-range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "OBJ"),
        c(
            "out-of-range.ply",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
            "only 3 vertices",
        ),
        c(
            "huge-count.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 1099511627776\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
            "1099511627776",
        ),
        c(
            "truncated.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00\x00\x00",
            "too short",
        ),
        c("no-faces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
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
        c("negative.obj", b"v 0 0 0\nf -5 -6 -7\n", "OBJ"),
        Case { name: "missing.obj", bytes: None, says: "no such file" },
        Case { name: "a-directory.obj", bytes: None, says: "directory" },
        c("mesh.xyz", b"v 0 0 0\n", "unknown mesh format"),
        c("no-extension", b"v 0 0 0\n", "unknown mesh format"),
    ]
}

#[test]
fn malformed_inputs_fail_with_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("a-directory.obj")).unwrap();
    let cases = cases();
    assert!(cases.len() >= 10);
    for case in &cases {
        let path = dir.path().join(case.name);
        if let Some(b) = &case.bytes {
            std::fs::write(&path, b).unwrap();
        }
        let before: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        let (code, stdout, stderr) = autorig(&["info", path.to_str().unwrap()]);
        let lines = our_lines(&stderr);
        assert_eq!(code, 2, "{}: exit code (stderr: {stderr})", case.name);
        assert!(
            !stderr.contains("panicked"),
            "{}: panicked: {stderr}",
            case.name
        );
        assert_eq!(lines.len(), 1, "{}: one line, got {lines:?}", case.name);
        let line = lines[0];
        assert!(line.starts_with("error: "), "{}: {line}", case.name);
        assert!(
            line.contains(case.name),
            "{}: names the file: {line}",
            case.name
        );
        assert!(
            line.contains(case.says),
            "{}: says '{}': {line}",
            case.name,
            case.says
        );
        assert!(stdout.is_empty(), "{}: nothing on stdout", case.name);
        let after: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(before.len(), after.len(), "{}: no file written", case.name);
    }
}
