//! `autorig animate`: a BVH clip retargeted onto a rig, written as a glTF animation.

use super::args::parse_range;
use super::guard::{file_label, guard_outputs};
use anyhow::Result;
use std::path::PathBuf;

/// `autorig animate`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// The rig (.glb written by `autorig rig`).
    rig: PathBuf,
    /// The clip.
    #[arg(long)]
    bvh: PathBuf,
    /// Output .glb.
    #[arg(short, long)]
    output: PathBuf,
    /// Frames per second of the animation (default: the clip's own rate).
    #[arg(long)]
    fps: Option<f64>,
    /// Clip frames to use, A..B (0-based, B excluded; default: all).
    #[arg(long, value_parser = parse_range)]
    frames: Option<(usize, usize)>,
    /// A JSON object mapping rig joint names to clip joint names, over the built-in tables.
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// Pose on the spot: drop the root's translation and heading.
    #[arg(long)]
    in_place: bool,
}

/// `autorig animate`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    guard_outputs(&[&a.rig, &a.bvh], &[&a.output], false)?;
    let motion = animate(
        &a.rig,
        &a.bvh,
        a.fps,
        a.frames,
        a.map.as_deref(),
        a.in_place,
    )?;
    let glb = std::fs::read(&a.rig).map_err(|e| autorig::Error::Io {
        path: a.rig.clone(),
        message: format!("cannot read: {e}"),
    })?;
    let name = file_label(&a.bvh);
    let out = autorig::motion::gltf_anim::add_animation(&glb, &a.rig, &motion, &name)?;
    autorig::output::write_atomic(&a.output, &out)?;
    if !g.quiet {
        eprintln!(
            "{}: {} frames ({:.2} s) of {} on {} of {} joints, root motion scaled by {:.4}",
            a.output.display(),
            motion.times.len(),
            motion.times.last().copied().unwrap_or(0.0),
            name,
            motion.mapped,
            motion.local.first().map_or(0, Vec::len),
            motion.scale
        );
    }
    Ok(())
}

/// Retargets `bvh` onto the rig in `rig` (see `autorig::motion::retarget`).
fn animate(
    rig: &std::path::Path,
    bvh: &std::path::Path,
    fps: Option<f64>,
    frames: Option<(usize, usize)>,
    map: Option<&std::path::Path>,
    in_place: bool,
) -> Result<autorig::motion::retarget::Motion> {
    use autorig::motion::{bvh::Bvh, retarget};
    let loaded = autorig::skeleton::eval::load_rig(rig)?;
    retarget::single_root(&loaded.skeleton).map_err(|m| autorig::Error::parse(rig, m))?;
    let clip = Bvh::load(bvh)?;
    if clip.frames.is_empty() {
        return Err(autorig::Error::parse(bvh, "the clip has no frames").into());
    }
    let overrides: Vec<(String, String)> = match map {
        None => Vec::new(),
        Some(m) => {
            let text = std::fs::read_to_string(m).map_err(|e| autorig::Error::Io {
                path: m.to_path_buf(),
                message: format!("cannot read: {e}"),
            })?;
            let v: std::collections::BTreeMap<String, String> = serde_json::from_str(&text)
                .map_err(|e| {
                    autorig::Error::parse(m, format!("not a JSON object of joint names: {e}"))
                })?;
            v.into_iter().collect()
        }
    };
    let (a, b) = frames.unwrap_or((0, clip.frames.len()));
    if b > clip.frames.len() {
        return Err(autorig::Error::argument(format!(
            "--frames {a}..{b}: {} has {} frames",
            bvh.display(),
            clip.frames.len()
        ))
        .into());
    }
    let step = match fps {
        Some(f) if f > 0.0 && f.is_finite() => {
            ((1.0 / clip.frame_time) / f).round().max(1.0) as usize
        }
        Some(f) => {
            return Err(autorig::Error::argument(format!("--fps {f}: must be positive")).into())
        }
        None => 1,
    };
    let list: Vec<usize> = (a..b).step_by(step).collect();
    let jm = retarget::map_joints(&loaded.skeleton, &clip, &overrides)?;
    Ok(retarget::retarget(
        &loaded.skeleton,
        &clip,
        &jm,
        &list,
        in_place,
    )?)
}
