//! `autorig eval`: a rig scored against a reference rig.

use super::emit::emit;
use anyhow::Result;
use std::path::PathBuf;

/// `autorig eval`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Predicted rig (.json from `autorig rig`, or a skinned .glb/.gltf).
    pred: PathBuf,
    /// Reference rig (a ground-truth .json with its mesh, or a skinned .glb/.gltf).
    reference: PathBuf,
    /// Print the scores as JSON.
    #[arg(long)]
    json: bool,
}

/// The deformation line of the human-readable scores: the figures, or why there are none.
fn deformation_line(k: &autorig::skeleton::eval::SkinScores) -> String {
    match (&k.deformation, &k.deformation_absent) {
        (Some(d), _) => format!(
            "  deformation mean {:.4}, max {:.4} of the bbox over {} poses of the reference (its \
             vertices posed with our weights against the artist's; joints matched by {}; the \
             artist's weights through the fitted joint transforms land within {:.1e})\n",
            d.mean, d.max, d.poses, d.matched_by, d.fit_residual_max
        ),
        (None, Some(why)) => format!("  deformation not scored: {why}\n"),
        (None, None) => String::new(),
    }
}

/// `autorig eval`.
pub fn run(a: &Args) -> Result<()> {
    use autorig::skeleton::eval::{evaluate_rigs, load_rig};
    let p = load_rig(&a.pred)?;
    let r = load_rig(&a.reference)?;
    let s = evaluate_rigs(&p, &r);
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&s)?))?;
    } else {
        let mut t = format!(
            "{} against {}\n  joints      {} predicted, {} reference\n  CD-J2J      {:.4}\n  CD-J2B      {:.4}\n  CD-B2B      {:.4}\n",
            a.pred.display(),
            a.reference.display(),
            s.predicted_joints,
            s.reference_joints,
            s.cd_j2j,
            s.cd_j2b,
            s.cd_b2b
        );
        t += &format!(
            "  named       {} matched, mean {:.4}, max {:.4}\n",
            s.named.len(),
            s.named_mean,
            s.named_max
        );
        for e in &s.named {
            t += &format!("    {:<18} {:.4}\n", e.name, e.error);
        }
        if !s.missing.is_empty() {
            t += &format!("  missing     {}\n", s.missing.join(", "));
        }
        if let Some(f) = s.inside_fraction {
            t += &format!("  inside      {:.0}% of predicted joints\n", 100.0 * f);
        }
        match &s.skin {
            Some(k) => {
                t += &format!(
                    "  skinning    L1 {:.4} per vertex, largest entry difference {:.1e}, influence precision {:.3} / recall {:.3} (weights ≥ {}, joints matched by {}, {} vertices)\n",
                    k.l1_mean, k.max_abs_diff, k.precision, k.recall, k.threshold, k.matched_by, k.vertices
                );
                let top: Vec<String> = k
                    .l1_by_joint
                    .iter()
                    .take(5)
                    .map(|(n, x)| format!("{n} {x:.3}"))
                    .collect();
                t += &format!("    largest shares of L1: {}\n", top.join(", "));
                let off: Vec<String> = k
                    .part_disagreement
                    .iter()
                    .take(3)
                    .map(|(r, p, x)| format!("{r} taken by {p} {:.1}%", 100.0 * x))
                    .collect();
                t += &format!(
                    "  body part   {:.1}% of vertices have their strongest bone on the artist's{}\n",
                    100.0 * k.part_agreement,
                    if off.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", off.join(", "))
                    }
                );
                t += &deformation_line(k);
            }
            None => match (p.weights.is_some(), r.weights.is_some()) {
                (true, true) => t += "  skinning    not scored: the two skeletons share neither joint names nor canonical names\n",
                (true, false) | (false, true) => t += "  skinning    not scored: only one of the two rigs has weights\n",
                (false, false) => {}
            },
        }
        emit(&t)?;
    }
    Ok(())
}
