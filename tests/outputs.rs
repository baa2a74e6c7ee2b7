//! Issue 21, done-when 2: the rig's outputs are byte-identical to those recorded before the
//! house was rebuilt (commit 9688c60). The table is the outputs' SHA-256; a change meant to
//! move a rig (a better skeleton, say) updates its rows in the same commit and says why.
//! Last updated with the continuous cut to four influences: every rig's weights moved.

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
                "15e00b7b563f8589f9710d6df2bc6a05e96ff6a02e00cc8b7391cff945a9bd1e",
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
                "c1a5104604b7d0a9b61d5668d40f0b216d26eade99cf7462f7e546966e06c000",
            ),
            (
                "rig.png",
                "45e9078a852decfa6cb404e57e433c437aee0563819958b03cf79d636d847f60",
            ),
        ],
    ),
    (
        "scans/armadillo.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "9253d8536d8137580f6644098cf71b2a9b465863930eb0eaa8bbc7dca8e89309",
            ),
            (
                "rig.png",
                "0547992cccd5cf960d14c8145d96de4f0d697ed343369b95916c6c0dfeb70beb",
            ),
        ],
    ),
    (
        "scans/ogre.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "32cb15adfeaece0f590fe55285439c1d98fc457b3d8123a6a2de0bd54bb5fa01",
            ),
            (
                "rig.png",
                "925dd714eb974bbdad8a70c328f7691fb49ab0387d6713dc6c0a1f7b095c4ea4",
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
            "7a957d614e4c81e65706897b7a751b48383537dcfea3e067df0662a62b5be056",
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
