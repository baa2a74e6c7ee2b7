//! Issue 21, done-when 2: the rig's outputs are byte-identical to those recorded before the
//! house was rebuilt (commit 9688c60). The table is the outputs' SHA-256; a change meant to
//! move a rig (a better skeleton, say) updates its rows in the same commit and says why.

use crate::support::{data, report, shared};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// (mesh, backend, output file → SHA-256).
type Case = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

const CASES: &[Case] = &[
    (
        "CesiumMan.glb",
        "cpu",
        &[
            (
                "rig.glb",
                "adb4fbabf67a5efdc42aebe6e429bb0e2584a032c2fdebdae482e9e75da1a40f",
            ),
            (
                "rig.png",
                "6ff9733e59eed0cec52bae92ebd42280761b3053029c9bdc1ddd1ea34b535b51",
            ),
        ],
    ),
    (
        "makehuman-base.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "0e8c936ecc99429f36082e120715728aeb43c7ec71c10b761704f8a1451c619f",
            ),
            (
                "rig.png",
                "6b71dc18863c51aa33f4407459ff45ed0f3a21ffa502cbe94ae398a7197ec16f",
            ),
        ],
    ),
    (
        "scans/armadillo.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "4d3d3483142c5e4ad1b07dc6c422f474d776d86c6cc19b0f3d6e488117945e5b",
            ),
            (
                "rig.png",
                "f07af0d428d296fdbeef08fb4b94149273193f3137864922ab250857a1f5dce6",
            ),
        ],
    ),
    (
        "scans/ogre.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "b0acd8936001f66abb52bef5b172d2b6b35f0afb0a896b937400fbd41031e930",
            ),
            (
                "rig.png",
                "77e63a81281db078430cfb2697c3cdeb11bea4b8ece7d144c2708cac5f3a361d",
            ),
        ],
    ),
];

/// CesiumMan on the GPU (lavapipe, where the hashes were recorded).
const GPU_CASE: Case = (
    "CesiumMan.glb",
    "gpu",
    &[
        (
            "rig.glb",
            "d16c552a876fcb26815bf9c2c21565e96459070f8692be10606593647426b5a9",
        ),
        (
            "rig.png",
            "054c241be80ac8adee14d2b69cbaee28699e68f5977e561b52a66100450bd6d1",
        ),
    ],
);

fn mesh_path(name: &str) -> Option<PathBuf> {
    if name.contains('/') {
        shared(name)
    } else {
        Some(data(name))
    }
}

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Rigs one case with `rig MESH -o rig.glb --preview rig.png` and returns the differences.
fn check(case: &Case) -> Vec<String> {
    let (name, backend, files) = case;
    let Some(mesh) = mesh_path(name) else {
        report(&format!("SKIPPED outputs: {name} (no ../shared/data)"));
        return Vec::new();
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rig.glb");
    let png = dir.path().join("rig.png");
    let (code, _, err) = crate::support::autorig(&[
        "--backend",
        backend,
        "-q",
        "rig",
        mesh.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{name} on {backend}: {err}");
    let mut bad = Vec::new();
    for (file, want) in *files {
        let got = sha256(&dir.path().join(file));
        if got != *want {
            bad.push(format!(
                "{name} on {backend}: {file} is {got}, recorded {want}"
            ));
        }
    }
    report(&format!(
        "outputs: {name} on {backend}: {}",
        if bad.is_empty() {
            "byte-identical to the recorded rig"
        } else {
            "DIFFERENT"
        }
    ));
    bad
}

#[test]
fn cpu_rigs_are_byte_identical_to_the_recorded_ones() {
    let bad: Vec<String> = CASES.iter().flat_map(check).collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_lavapipe_rig_is_byte_identical_to_the_recorded_one() {
    let Some(g) = crate::support::gpu("the_lavapipe_rig_is_byte_identical_to_the_recorded_one")
    else {
        return;
    };
    if !g.info.name.contains("llvmpipe") {
        report(&format!(
            "SKIPPED the_lavapipe_rig_is_byte_identical_to_the_recorded_one: recorded on llvmpipe, this adapter is {}",
            g.info.name
        ));
        return;
    }
    let bad = check(&GPU_CASE);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
