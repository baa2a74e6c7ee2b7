//! Runs the pipeline one stage at a time on a bundled mesh, printing what each stage hands to
//! the next: load → clean → operators → eigenpairs → GPS → humanoid skeleton → bone heat →
//! glTF. `cargo run --release --example stages [MESH]` (the MakeHuman body by default).

use autorig::mesh::clean::clean;
use autorig::skin::{bone_heat, SkinMesh, SkinParams};
use autorig::spectral::{eigs, gps, EigenParams};

fn main() -> Result<(), autorig::Error> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/makehuman-base.obj").into()
    });
    let t = std::time::Instant::now();
    let mesh = autorig::Mesh::load(&path)?;
    println!(
        "load       {} vertices, {} triangles as the file has them",
        mesh.positions.len(),
        mesh.triangles.len()
    );

    let cleaned = clean(&mesh);
    println!(
        "clean      {} vertices, {} triangles, {} components; repaired: {}",
        cleaned.positions.len(),
        cleaned.triangles.len(),
        cleaned.report.after.components,
        cleaned.report.repairs().join(", ")
    );

    // The body is the largest component (component 0); the stages below run on its vertices.
    // (`autorig::rig` also weights the smaller components — eyes, teeth, specks — from it.)
    let keep: Vec<bool> = cleaned.component.iter().map(|&c| c == 0).collect();
    let mut index = vec![u32::MAX; cleaned.positions.len()];
    let mut positions = Vec::new();
    for (v, p) in cleaned.positions.iter().enumerate() {
        if keep[v] {
            index[v] = positions.len() as u32;
            positions.push(*p);
        }
    }
    let triangles: Vec<[u32; 3]> = cleaned
        .triangles
        .iter()
        .filter(|t| keep[t[0] as usize])
        .map(|t| t.map(|i| index[i as usize]))
        .collect();

    let ops = autorig::Operators::build(&positions, &triangles, None)?;
    println!(
        "operators  L: {}×{} with {} non-zeros; total area {:.4}; mean NCV {:.4}",
        ops.laplacian.n,
        ops.laplacian.n,
        ops.laplacian.nnz(),
        ops.mass.iter().sum::<f64>(),
        ops.info.ncv_mean
    );

    let d = 8;
    let e = eigs(
        &ops.laplacian,
        &ops.mass,
        &EigenParams {
            k: d,
            ..Default::default()
        },
    )?;
    println!(
        "eigs       λ₁..λ₈ = {:?}",
        e.values
            .iter()
            .map(|l| format!("{l:.4e}"))
            .collect::<Vec<_>>()
    );

    let embedding = gps(&e, d);
    println!("gps        {} × {d} embedding", embedding.len() / d);

    let h = autorig::skeleton::humanoid::skeleton(
        &positions,
        &triangles,
        &embedding,
        d,
        Some(autorig::skeleton::humanoid::DeclaredAxes {
            up: [0.0, 1.0, 0.0],
            front: [0.0, 0.0, 1.0],
        }),
        &Default::default(),
        None,
    )?;
    println!(
        "skeleton   {} joints, confidence {:.2}",
        h.skeleton.joints.len(),
        h.report.confidence
    );
    for j in &h.skeleton.joints {
        println!(
            "             {:<16} ({:>7.3}, {:>7.3}, {:>7.3})",
            j.name, j.position[0], j.position[1], j.position[2]
        );
    }

    let component = vec![0u32; positions.len()];
    let skin = bone_heat(
        &SkinMesh {
            positions: &positions,
            triangles: &triangles,
            laplacian: &ops.laplacian,
            mass: &ops.mass,
            component: &component,
            symbolic: e.symbolic.as_ref(),
        },
        &h.skeleton,
        &SkinParams::default(),
        None,
    )?;
    println!(
        "skin       weights on {} vertices, largest solve residual {:.1e}",
        skin.weights.len(),
        skin.report.relative_residual_max
    );

    let glb = autorig::export::glb(
        &positions,
        &triangles,
        &h.skeleton,
        Some(&skin.weights),
        autorig::export::Names::Vrm,
    );
    autorig::output::write_atomic(std::path::Path::new("stages.glb"), &glb)?;
    println!(
        "export     stages.glb, {} bytes; {:.2} s in all",
        glb.len(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
