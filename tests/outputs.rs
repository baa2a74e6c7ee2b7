//! Issue 21, done-when 2: the rig's outputs are byte-identical to those recorded before the
//! house was rebuilt (commit 9688c60). The table is the outputs' SHA-256; a change meant to
//! move a rig (a better skeleton, say) updates its rows in the same commit and says why.
//! Last updated with the finger bases (BENCHMARKS.md, 2026-12-22, stop 34): MakeHuman's hands,
//! the armadillo's and the ogre's claws have fingers and gain a joint each (and the weights
//! around it); CesiumMan's mittens do not, and its files did not move.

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
                "0018f56dc5d800b0b38ccaf814ef2557e6a435e63074497f29fa113338d5300d",
            ),
            (
                "rig.png",
                "f34c860c3c51bee0e23012e87a1d06c276fd73e4f43b6c806bc29d86d484ccd1",
            ),
        ],
    ),
    (
        "makehuman-base.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "441238f3c93e07b43f35986a3e5c51edebbbeac88d202d4ebfc397b06d8d3bf0",
            ),
            (
                "rig.png",
                "1930b4c8b4edb6e97f63893d8a5f62bca4125bd8069fffa358a265f9929b3ed1",
            ),
        ],
    ),
    (
        "scans/armadillo.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "c8b6554a1223724eafad38840ecd1f93d5d8b60c4a6bd915f692f65bc70cf2a2",
            ),
            (
                "rig.png",
                "7c11dd8c9ddefa6d3f9cee1ca9da89ecd410f3a69c46aa6dbfb3b612f2b3852e",
            ),
        ],
    ),
    (
        "scans/ogre.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "b57d5ecde06e05efbf7ec650cc26ab327d60b6bbc991be866965030f3e427cb6",
            ),
            (
                "rig.png",
                "2ddbb0151569b150c638e4918d5374b6d12d492f50c7cdec2d19516b18411e19",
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
            "c032f5d8ffaa910f34cd292ffc6facae95d34d49c77a23c8d1922adf4c463ef0",
        ),
        (
            "rig.png",
            "9af275bbdaf0e4019e4532dacbb7ed9301d4235595cf968f3441e686a219ab86",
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
