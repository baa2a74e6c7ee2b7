//! The dev set (issue 18): every character of `tests/devset.tsv` rigs or is refused as the
//! table says, and a rig scores within the table's bounds against its artist skeleton.

use crate::support::{autorig, eval_json, report, shared};

/// One row of `tests/devset.tsv`.
struct Expectation {
    model: String,
    mesh: String,
    /// `Some((cd_j2j_max, named_mean_max))` for a model that must rig, `None` for one that
    /// must be refused.
    rig: Option<(f64, f64)>,
}

fn expectations() -> Vec<Expectation> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/devset.tsv");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(f.len(), 5, "{}: bad row {l:?}", path.display());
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
            }
        })
        .collect()
}

#[test]
fn every_dev_model_rigs_or_is_refused_as_the_table_says() {
    let rows = expectations();
    assert!(rows.len() >= 15, "the table lists the whole dev set");
    let mut failures = Vec::new();
    for e in &rows {
        let (Some(mesh), Some(gt)) = (shared(&e.mesh), shared(&format!("gt/{}.json", e.model)))
        else {
            report(&format!(
                "SKIPPED devset {}: ../shared/data is not here",
                e.model
            ));
            continue;
        };
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("rig.glb");
        let (code, _, err) = autorig(&[
            "--backend",
            "cpu",
            "--quiet",
            "rig",
            mesh.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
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
