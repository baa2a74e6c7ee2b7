//! Rigs the bundled CesiumMan with the one-call API and prints the skeleton.
//!
//! `cargo run --release --example rig_sample [MESH]` — writes `rig_sample.glb` and
//! `rig_sample.png` into the current folder.

fn main() -> Result<(), autorig::Error> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/CesiumMan.glb").into());
    let mesh = autorig::Mesh::load(&path)?;
    let rig = autorig::rig(&mesh, &autorig::RigParams::default(), None, &())?;
    println!(
        "{path}: {} vertices, {} joints",
        rig.positions().len(),
        rig.skeleton.joints.len()
    );
    println!("{:<18} {:<18} position", "joint", "parent");
    for j in &rig.skeleton.joints {
        let parent = j
            .parent
            .map_or("-", |p| rig.skeleton.joints[p].name.as_str());
        println!(
            "{:<18} {:<18} ({:>7.3}, {:>7.3}, {:>7.3})",
            j.name, parent, j.position[0], j.position[1], j.position[2]
        );
    }
    if let Some(h) = &rig.report.humanoid {
        println!("confidence {:.2}", h.confidence);
    }
    autorig::output::write_atomic(
        std::path::Path::new("rig_sample.glb"),
        &rig.glb(autorig::export::Names::Vrm),
    )?;
    let picture = rig.preview(
        &autorig::preview::PreviewParams {
            title: "rig_sample".into(),
            ..Default::default()
        },
        None,
    )?;
    autorig::output::write_atomic(std::path::Path::new("rig_sample.png"), &picture.png()?)?;
    println!("wrote rig_sample.glb and rig_sample.png");
    Ok(())
}
