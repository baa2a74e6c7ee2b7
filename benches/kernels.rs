//! Kernel benchmarks, CPU and GPU side by side: L + M assembly, normals + NCV, SpMV, on meshes of
//! about 10k, 100k and 1M vertices made by refining real meshes (CesiumMan for 10k; the
//! Armadillo scan from ../shared/data for 100k and 1M when present, else CesiumMan).
//! GPU timings wait for the device to finish (submit + poll), with data already resident.
//! On this project's CI machine the GPU is lavapipe (a CPU rasteriser): label figures so.
//!
//! `cargo bench --bench kernels` (all), `cargo bench --bench kernels -- spmv` (one group).

use autorig::geometry::{laplacian_and_mass, ncv, normals};
use autorig::gpu::GpuContext;
use autorig::linalg::spmv::{self, GpuCsr};
use autorig::mesh::refine::refine_to;
use autorig::mesh::VertexFaces;
use autorig::mesh::{clean::clean, Mesh};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;

struct BenchMesh {
    label: String,
    p: Vec<[f32; 3]>,
    f: Vec<[u32; 3]>,
}

fn meshes() -> Vec<BenchMesh> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let load = |p: &Path| {
        let c = clean(&Mesh::load(p).expect("bench mesh loads"));
        (c.positions, c.triangles)
    };
    let cesium = load(&root.join("tests/data/CesiumMan.glb"));
    let scan_path = root.join("../shared/data/scans/armadillo.obj");
    let scan = scan_path.exists().then(|| load(&scan_path));
    let mut out = Vec::new();
    for (n, tag) in [(10_000usize, "10k"), (100_000, "100k"), (1_000_000, "1m")] {
        let (name, base) = match (&scan, n > 43_243) {
            (Some(s), true) => ("armadillo", s),
            _ => ("cesium", &cesium),
        };
        let (p, f) = refine_to(&base.0, &base.1, n);
        out.push(BenchMesh {
            label: format!("{name}-{tag}"),
            p,
            f,
        });
    }
    out
}

fn bench(c: &mut Criterion) {
    let meshes = meshes();
    let gpu = GpuContext::new().ok();
    match &gpu {
        Some(g) => eprintln!("GPU: {}", g.describe()),
        None => eprintln!("GPU: none (GPU benchmarks skipped)"),
    }
    let gpu_tag = |g: &GpuContext| {
        if g.info.name.contains("llvmpipe") {
            "gpu-lavapipe".to_string()
        } else {
            "gpu".to_string()
        }
    };

    let mut group = c.benchmark_group("laplacian_mass");
    group.sample_size(10);
    for m in &meshes {
        group.throughput(Throughput::Elements(m.p.len() as u64));
        group.bench_with_input(BenchmarkId::new("cpu", &m.label), m, |b, m| {
            b.iter(|| laplacian_and_mass(&m.p, &m.f))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("normals_ncv");
    group.sample_size(10);
    for m in &meshes {
        let (l, _, _) = laplacian_and_mass(&m.p, &m.f);
        let vf = VertexFaces::build(m.p.len(), &m.f);
        group.throughput(Throughput::Elements(m.p.len() as u64));
        group.bench_with_input(BenchmarkId::new("cpu", &m.label), m, |b, m| {
            b.iter(|| {
                let n = normals::cpu(&m.p, &m.f, &vf);
                ncv::cpu(&n, &l.row_ptr, &l.col)
            })
        });
        if let Some(g) = &gpu {
            // Upload, both kernels and readback: what the pipeline pays.
            group.bench_with_input(BenchmarkId::new(gpu_tag(g), &m.label), m, |b, m| {
                b.iter(|| autorig::geometry::normals_ncv_gpu(g, &m.p, &m.f, &vf, &l).unwrap())
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("spmv");
    group.sample_size(20);
    for m in &meshes {
        let (l, _, _) = laplacian_and_mass(&m.p, &m.f);
        let vals = l.values_f32();
        let x: Vec<f32> = (0..l.n).map(|i| (i as f32 * 0.1).sin()).collect();
        let mut y = vec![0f32; l.n];
        group.throughput(Throughput::Elements(l.nnz() as u64));
        group.bench_function(BenchmarkId::new("cpu", &m.label), |b| {
            b.iter(|| spmv::cpu(&l.row_ptr, &l.col, &vals, &x, &mut y))
        });
        if let Some(g) = &gpu {
            let dev = GpuCsr::upload(g, &l.row_ptr, &l.col, &vals).unwrap();
            let xb = g.storage_from("x", &x).unwrap();
            let yb = g.storage_zeroed::<f32>("y", l.n).unwrap();
            group.bench_function(BenchmarkId::new(gpu_tag(g), &m.label), |b| {
                b.iter(|| {
                    let mut enc = g.encoder("spmv");
                    dev.record(g, &mut enc, &xb, &yb).unwrap();
                    g.submit_wait(enc).unwrap();
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
