//! Issue 21, done-when 2: the rig's outputs are byte-identical to those recorded before the
//! house was rebuilt (commit 9688c60). The table is the outputs' SHA-256; a change meant to
//! move a rig (a better skeleton, say) updates its rows in the same commit and says why.
//! Updated with the crown as the centre of the head's farthest band (BENCHMARKS.md,
//! 2026-12-22, stop 34): every head joint moved a little, so every rig did (CesiumMan on the CPU
//! and on lavapipe, MakeHuman, armadillo, ogre; the last three had moved with the finger bases
//! just before). Last updated with the hips not below the crotch (2026-12-24, stop 37): the
//! armadillo's thigh roots rose to it (hips and legs 0.04–0.08 of its size), nothing else moved.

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
                "bd0cad56bb5a2e77787ae5c6623d771643338a86ab5a3c7efa8197c5dc6496d3",
            ),
            (
                "rig.png",
                "4b01e63eee6eebf6b27df03c8fdb9c1e140c7907754117dad6104dcc3f1553ba",
            ),
        ],
    ),
    (
        "makehuman-base.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "44838420ac70d58656535cfb51317425a49ec56dba85a0e764ceb3158e10e598",
            ),
            (
                "rig.png",
                "68c3c481744620d1940dcd7478267af79480f38f625834843a7adbde40d3bda1",
            ),
        ],
    ),
    (
        "scans/armadillo.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "d29b63f98d5981b5ec959818ee91d55bbd1b8ba967b25a6287beb8cb41893669",
            ),
            (
                "rig.png",
                "399251a940c62b93b34fa4cdba6e3ee2b5eb3be334ca8af93b800f8b7441445b",
            ),
        ],
    ),
    (
        "scans/ogre.obj",
        "cpu",
        &[
            (
                "rig.glb",
                "c5cf9b7124060e69f5a74f7073b71b6b61520c84ed45407c2ae413bcb5b94fac",
            ),
            (
                "rig.png",
                "8ba10866467df125cd0dbdfedcf13d75bab5992f749786136c19074073e1e8d2",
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
            "3906bd954e62c964779bdcd71c97fec1254a53acb2438d4992110561eb8afddd",
        ),
        (
            "rig.png",
            "685b6f8a46e32a81ad6c328369cd029633a2dbffc184a8d07d6be7efef9b4f47",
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
