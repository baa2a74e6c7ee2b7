//! The dev set (issue 18): every character of `tests/devset.tsv` rigs or is refused as the
//! table says, and a rig scores within the table's bounds against its artist skeleton; and
//! with the artist skeleton given, the weights score within the table's skinning bounds.

use crate::support::{autorig, eval_json, report, shared};

/// One row of `tests/devset.tsv`.
struct Expectation {
    model: String,
    mesh: String,
    /// `Some((cd_j2j_max, named_mean_max))` for a model that must rig, `None` for one that
    /// must be refused.
    rig: Option<(f64, f64)>,
    /// Skinning with the artist skeleton given: (L1 max, same-body-part share min, deformation
    /// error max where the gt has poses).
    skin: (f64, f64, Option<f64>),
}

fn expectations() -> Vec<Expectation> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/devset.tsv");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(f.len(), 8, "{}: bad row {l:?}", path.display());
            let bound = |s: &str| s.parse::<f64>().unwrap();
            Expectation {
                model: f[0].into(),
                mesh: f[1].into(),
                rig: match f[2] {
                    "rig" => Some((bound(f[3]), bound(f[4]))),
                    "refuse" => None,
                    other => panic!(
                        "{}: outcome {other:?} is neither rig nor refuse",
                        path.display()
                    ),
                },
                skin: (bound(f[5]), bound(f[6]), (f[7] != "-").then(|| bound(f[7]))),
            }
        })
        .collect()
}

/// Rigs `e`'s mesh (`--backend cpu`, with `extra` arguments) into a temporary `.glb`: the
/// folder (kept alive by the caller), the output, the exit code and stderr, and the gt file;
/// `None` (reported as skipped) without ../shared/data.
fn rig_dev(
    e: &Expectation,
    what: &str,
    extra: &[&str],
) -> Option<(
    tempfile::TempDir,
    std::path::PathBuf,
    i32,
    String,
    std::path::PathBuf,
)> {
    let (Some(mesh), Some(gt)) = (shared(&e.mesh), shared(&format!("gt/{}.json", e.model))) else {
        report(&format!(
            "SKIPPED devset {what}{}: ../shared/data is not here",
            e.model
        ));
        return None;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rig.glb");
    let mut args = vec!["--backend", "cpu", "--quiet", "rig", mesh.to_str().unwrap()];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", out.to_str().unwrap()]);
    let (code, _, err) = autorig(&args);
    Some((dir, out, code, err, gt))
}

#[test]
fn every_dev_model_rigs_or_is_refused_as_the_table_says() {
    let rows = expectations();
    assert!(rows.len() >= 15, "the table lists the whole dev set");
    let mut failures = Vec::new();
    for e in &rows {
        let Some((_dir, out, code, err, gt)) = rig_dev(e, "", &[]) else {
            continue;
        };
        match (e.rig, code) {
            (Some((j2j_max, named_max)), 0) => {
                let s = eval_json(&out, &gt);
                let (j2j, named) = (
                    s["cd_j2j"].as_f64().unwrap(),
                    s["named_mean"].as_f64().unwrap(),
                );
                report(&format!(
                    "devset {}: CD-J2J {j2j:.4} (≤ {j2j_max}), named mean {named:.4} (≤ {named_max})",
                    e.model
                ));
                if j2j > j2j_max || named > named_max {
                    failures.push(format!(
                        "{}: CD-J2J {j2j:.4} > {j2j_max} or named mean {named:.4} > {named_max}",
                        e.model
                    ));
                }
            }
            (Some(_), _) => failures.push(format!("{}: refused: {}", e.model, err.trim())),
            (None, 0) => failures.push(format!(
                "{}: rigs, but the table says refused (update tests/devset.tsv)",
                e.model
            )),
            (None, _) => {
                let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
                report(&format!(
                    "devset {}: refused ({})",
                    e.model,
                    lines.join(" | ")
                ));
                if lines.len() != 1 || !lines[0].starts_with("error: ") || out.exists() {
                    failures.push(format!(
                        "{}: a refusal is one error line and no output, got {err:?}",
                        e.model
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Issue 19: with the artist skeleton given (`rig --skeleton GT.json`, the model's own file), the
/// weights are within the table's bounds: L1 to the artist's, the share of vertices whose
/// strongest bone is on the artist's body part, and the deformation error in the gt poses.
#[test]
fn every_dev_model_skins_within_the_table_with_its_artist_skeleton() {
    let mut failures = Vec::new();
    for e in &expectations() {
        let gt = shared(&format!("gt/{}.json", e.model));
        let skeleton = gt
            .as_ref()
            .map_or(String::new(), |g| g.display().to_string());
        let Some((_dir, out, code, err, gt)) = rig_dev(e, "skin ", &["--skeleton", &skeleton])
        else {
            continue;
        };
        if code != 0 {
            failures.push(format!("{}: --skeleton refused: {}", e.model, err.trim()));
            continue;
        }
        let k = &eval_json(&out, &gt)["skin"];
        let (l1_max, part_min, deform_max) = e.skin;
        let l1 = k["l1_mean"].as_f64().unwrap();
        let part = k["part_agreement"].as_f64().unwrap();
        let deform = k["deformation"]["mean"].as_f64();
        report(&format!(
            "devset skin {}: L1 {l1:.4} (≤ {l1_max}), same body part {part:.4} (≥ {part_min}), \
             deformation {deform:?} (≤ {deform_max:?})",
            e.model
        ));
        if l1 > l1_max || part < part_min {
            failures.push(format!(
                "{}: L1 {l1:.4} > {l1_max} or same body part {part:.4} < {part_min}",
                e.model
            ));
        }
        match (deform, deform_max) {
            (Some(d), Some(max)) if d > max => {
                failures.push(format!("{}: deformation {d:.4} > {max}", e.model))
            }
            (None, Some(_)) => failures.push(format!("{}: no deformation error", e.model)),
            (Some(_), None) => failures.push(format!(
                "{}: scored a deformation error, the table has none (update tests/devset.tsv)",
                e.model
            )),
            _ => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
