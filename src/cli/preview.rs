//! `autorig preview`: a rig drawn as a PNG.

use super::guard::{check_png, file_label, guard_outputs};
use super::load::{backend, notices};
use super::spinner::Spinner;
use anyhow::Result;
use std::path::PathBuf;

/// `autorig preview`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// The rig file.
    rig: PathBuf,
    /// Output .png.
    #[arg(short, long)]
    output: PathBuf,
    /// Colour by this joint's weights (a heat map) instead of by body part.
    #[arg(long, value_name = "JOINT")]
    weights: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1600)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 900)]
    height: u32,
    /// Draw the mesh only, without the skeleton.
    #[arg(long)]
    no_skeleton: bool,
    /// Draw the rig posed at this keyframe of its animation (see `autorig animate`).
    #[arg(long, value_name = "N")]
    frame: Option<usize>,
}

/// `autorig preview`.
pub fn run(g: &super::Global, a: &Args) -> Result<()> {
    guard_outputs(&[&a.rig], &[&a.output], false)?;
    check_png(&a.output)?;
    let loaded = autorig::skeleton::eval::load_rig(&a.rig)?;
    let Some((positions, triangles)) = &loaded.mesh else {
        return Err(autorig::Error::InvalidMesh {
            path: a.rig.clone(),
            message: "the rig has no mesh to draw (a skeleton-only .json); preview the \
                      .glb, or rig with -o OUT.glb"
                .into(),
        }
        .into());
    };
    let backend = backend(g)?;
    let mut title = file_label(&a.rig);
    let posed = match a.frame {
        None => None,
        Some(f) => {
            let (local, root, count) = autorig::motion::gltf_anim::read_pose(&a.rig, f)?;
            let w = loaded.weights.as_deref().ok_or_else(|| {
                autorig::Error::argument("--frame needs a rig with skinning weights")
            })?;
            title = format!("{title}, keyframe {f} of {count}");
            Some(autorig::motion::gltf_anim::pose(
                positions,
                &loaded.skeleton,
                w,
                &local,
                root,
            ))
        }
    };
    let (positions, skeleton) = match &posed {
        Some((v, s)) => (v, s),
        None => (positions, &loaded.skeleton),
    };
    let params = autorig::preview::PreviewParams {
        width: a.width,
        height: a.height,
        weights: a.weights.clone(),
        skeleton: !a.no_skeleton,
        title,
    };
    let img = autorig::preview::render(
        positions,
        triangles,
        skeleton,
        loaded.weights.as_deref(),
        &params,
        backend.gpu.as_ref(),
    )?;
    notices(g, &backend, &Spinner::new(true));
    autorig::output::write_atomic(&a.output, &img.png()?)?;
    if !g.quiet {
        eprintln!(
            "{}: {}×{} preview of {} joints (rendered on {})",
            a.output.display(),
            img.width,
            img.height,
            loaded.skeleton.joints.len(),
            img.backend
        );
    }
    Ok(())
}
