//! Skinning benchmark (issue 5): bone heat on the CPU path (visibility + one Cholesky
//! factorisation of L + MH + one solve per joint) on the Armadillo scan refined to 100k and 1M
//! vertices, with the 21-joint skeleton autorig extracts from the scan itself (`--force`: the
//! scan is not a humanoid, but its skeleton has the size of one). Needs ../shared/data; without
//! it the benchmark says so and does nothing.
//!
//! `cargo bench --bench skin`

use autorig::mesh::refine::refine_to;
use autorig::mesh::{clean::clean, Mesh};
use autorig::skin::{bone_heat, SkinMesh, SkinParams};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scan = root.join("../shared/data/scans/armadillo.obj");
    if !scan.exists() {
        eprintln!("skin bench: ../shared/data/scans/armadillo.obj is not here; skipped");
        return;
    }
    let mesh = Mesh::load(&scan).expect("the scan loads");
    let params = autorig::RigParams {
        force: true,
        skin: None,
        ..Default::default()
    };
    let skeleton = autorig::rig(&mesh, &params, None, &())
        .expect("a forced rig")
        .skeleton;
    let base = clean(&mesh);
    let mut group = c.benchmark_group("skin");
    group.sample_size(10);
    for (n, tag) in [(100_000usize, "100k"), (1_000_000, "1m")] {
        let (p, f) = refine_to(&base.positions, &base.triangles, n);
        let (l, m, _) = autorig::geometry::laplacian_and_mass(&p, &f);
        let comp = vec![0u32; p.len()];
        let sm = SkinMesh {
            positions: &p,
            triangles: &f,
            laplacian: &l,
            mass: &m,
            component: &comp,
            symbolic: None,
        };
        group.bench_with_input(
            BenchmarkId::new(
                format!("bone_heat-cpu-{}joints", skeleton.joints.len()),
                tag,
            ),
            &sm,
            |b, sm| b.iter(|| bone_heat(sm, &skeleton, &SkinParams::default(), None).unwrap()),
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
