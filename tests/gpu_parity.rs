//! GPU kernels against their CPU twins (and the f64 oracle), at sizes that straddle workgroup
//! boundaries. Each test reports its figures on stderr so the run shows they executed.

use crate::support::{eval_json, gpu, report, rig_on, shared};
use autorig::geometry::{laplacian_and_mass, ncv, normals, normals_ncv_gpu};
use autorig::linalg::spmv::{self, GpuCsr};
use autorig::linalg::Csr;
use autorig::mesh::refine::{refine_to, Soup};
use autorig::mesh::VertexFaces;
use autorig::rng::Rng;
use autorig::testing::icosphere;

fn mesh_with(n: usize) -> Soup {
    if n == 3 {
        return (
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0, 1, 2]],
        );
    }
    let (p, f) = icosphere(0);
    let (mut p, f) = refine_to(&p, &f, n);
    // Bumps, so NCV is not uniform.
    for (i, q) in p.iter_mut().enumerate() {
        let s = 1.0 + 0.1 * ((i as f32) * 0.37).sin();
        *q = q.map(|c| c * s);
    }
    (p, f)
}

#[test]
fn normals_and_ncv_match_the_cpu_twins() {
    let Some(g) = gpu("normals_and_ncv_match_the_cpu_twins") else {
        return;
    };
    for n in [3usize, 63, 64, 65, 1000, 100_000] {
        let (p, f) = mesh_with(n);
        assert_eq!(p.len(), n);
        let (l, _, _) = laplacian_and_mass(&p, &f);
        let vf = VertexFaces::build(n, &f);
        let (gn, gc) = normals_ncv_gpu(g, &p, &f, &vf, &l).unwrap();
        let cn = normals::cpu(&p, &f, &vf);
        let cc = ncv::cpu(&cn, &l.row_ptr, &l.col);
        let dn = gn
            .iter()
            .zip(&cn)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0f32, f32::max);
        let dc = gc
            .iter()
            .zip(&cc)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        report(&format!(
            "gpu parity [{}]: normals+ncv n={n}: max |Δnormal| {dn:.2e}, max |Δncv| {dc:.2e}",
            g.info.name
        ));
        assert!(dn <= 1e-5, "n={n}: normals differ by {dn}");
        assert!(dc <= 1e-5, "n={n}: NCV differs by {dc}");
    }
}

fn rel_err(a: &[f32], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(&x, &y)| (x as f64 - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den.max(1e-300)).sqrt()
}

fn check_spmv(g: &autorig::gpu::GpuContext, label: &str, l: &Csr) {
    let mut r = Rng(l.n as u64);
    let x: Vec<f32> = (0..l.n).map(|_| r.next_f32() * 2.0 - 1.0).collect();
    let vals = l.values_f32();
    let dev = GpuCsr::upload(g, &l.row_ptr, &l.col, &vals).unwrap();
    let y = dev.mul(g, &x).unwrap();
    let mut twin = vec![0f32; l.n];
    spmv::cpu(&l.row_ptr, &l.col, &vals, &x, &mut twin);
    let mut oracle = vec![0f64; l.n];
    l.mul_vec(
        &x.iter().map(|&v| v as f64).collect::<Vec<_>>(),
        &mut oracle,
    );
    let e_oracle = rel_err(&y, &oracle);
    let e_twin = rel_err(&y, &twin.iter().map(|&v| v as f64).collect::<Vec<_>>());
    report(&format!(
        "gpu parity [{}]: spmv {label} n={} nnz={}: rel err vs f64 oracle {e_oracle:.2e}, vs twin {e_twin:.2e}",
        g.info.name,
        l.n,
        l.nnz()
    ));
    assert!(e_oracle <= 1e-5, "{label}: {e_oracle}");
    assert!(e_twin <= 1e-6, "{label}: {e_twin}");
}

#[test]
fn spmv_matches_twin_and_oracle() {
    let Some(g) = gpu("spmv_matches_twin_and_oracle") else {
        return;
    };
    for n in [3usize, 63, 64, 65, 1000, 100_000, 300_000] {
        let (p, f) = mesh_with(n);
        let (l, _, _) = laplacian_and_mass(&p, &f);
        check_spmv(g, "laplacian", &l);
    }
}

#[test]
fn spmv_dispatch_spills_into_y_beyond_65535_workgroups() {
    let Some(g) = gpu("spmv_dispatch_spills_into_y_beyond_65535_workgroups") else {
        return;
    };
    // 4.2M rows need 65 625 workgroups of 64: more than one dimension holds.
    let n = 4_200_000usize;
    assert!(autorig::gpu::workgroups(n, 64)[1] > 1);
    let mut row_ptr = vec![0u32];
    let mut col = Vec::with_capacity(3 * n);
    let mut val = Vec::with_capacity(3 * n);
    for i in 0..n {
        for j in [i.wrapping_sub(1), i, i + 1] {
            if j < n {
                col.push(j as u32);
                val.push(if j == i {
                    2.0
                } else {
                    -1.0 + (i % 7) as f64 * 0.01
                });
            }
        }
        row_ptr.push(col.len() as u32);
    }
    check_spmv(
        g,
        "tridiagonal",
        &Csr {
            n,
            row_ptr,
            col,
            val,
        },
    );
}

fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut r = Rng(seed);
    (0..n).map(|_| r.next_f32() * 2.0 - 1.0).collect()
}

fn max_rel(a: &[f32], b: &[f32]) -> f32 {
    let scale = b.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-30);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, f32::max)
        / scale
}

#[test]
fn mdot_reduces_on_the_device_like_its_twin() {
    let Some(g) = gpu("mdot_reduces_on_the_device_like_its_twin") else {
        return;
    };
    for (n, b) in [
        (1usize, 1usize),
        (255, 2),
        (256, 8),
        (257, 3),
        (65_537, 8),
        (1_000_000, 4),
        (3_000_000, 1),
    ] {
        let x = noise(n * b, 11 + n as u64);
        let y = noise(n, 12 + n as u64);
        let w: Vec<f32> = noise(n, 13).iter().map(|v| v.abs() + 0.1).collect();
        let (xb, yb, wb) = (
            g.storage_from("x", &x).unwrap(),
            g.storage_from("y", &y).unwrap(),
            g.storage_from("w", &w).unwrap(),
        );
        let got = autorig::linalg::mdot::run(g, &xb, &yb, &wb, n, b).unwrap();
        let twin = autorig::linalg::mdot::cpu(&x, &y, &w, b);
        // f64 oracle, and the scale that rounding is relative to (Σ|terms|).
        let mut worst_twin = 0f64;
        let mut worst_oracle = 0f64;
        for c in 0..b {
            let (mut exact, mut abs) = (0f64, 0f64);
            for i in 0..n {
                let t = x[i * b + c] as f64 * y[i] as f64 * w[i] as f64;
                exact += t;
                abs += t.abs();
            }
            worst_twin = worst_twin.max((got[c] - twin[c]).abs() as f64 / abs);
            worst_oracle = worst_oracle.max((got[c] as f64 - exact).abs() / abs);
        }
        report(&format!(
            "gpu parity [{}]: mdot n={n} cols={b}: |Δ| vs twin {worst_twin:.2e}, vs f64 {worst_oracle:.2e} (relative to Σ|terms|)",
            g.info.name
        ));
        assert!(worst_twin <= 1e-6 && worst_oracle <= 1e-6, "n={n} b={b}");
    }
}

#[test]
fn block_axpy_matches_its_twin() {
    let Some(g) = gpu("block_axpy_matches_its_twin") else {
        return;
    };
    for (n, n_in, n_out, beta) in [
        (1usize, 1usize, 1usize, 0.0f32),
        (63, 8, 1, 1.0),
        (64, 30, 8, -0.5),
        (65, 1, 1, 2.0),
        (100_000, 16, 4, 1.0),
    ] {
        let x = noise(n * n_in, 21);
        let coef = noise(n_in * n_out, 22);
        let y0 = noise(n * n_out, 23);
        let (xb, cb, yb) = (
            g.storage_from("x", &x).unwrap(),
            g.storage_from("coef", &coef).unwrap(),
            g.storage_from("y", &y0).unwrap(),
        );
        let mut enc = g.encoder("block_axpy");
        autorig::linalg::block_axpy::record(g, &mut enc, &xb, &cb, &yb, n, n_in, n_out, beta)
            .unwrap();
        let got = g
            .submit_and_read::<f32>("block_axpy", enc, &[(&yb, n * n_out)])
            .unwrap()
            .remove(0);
        let mut twin = y0.clone();
        autorig::linalg::block_axpy::cpu(&x, n_in, &coef, n_out, beta, &mut twin);
        let e = max_rel(&got, &twin);
        report(&format!(
            "gpu parity [{}]: block_axpy n={n} {n_in}->{n_out} beta={beta}: max rel |Δ| vs twin {e:.2e}",
            g.info.name
        ));
        assert!(e <= 1e-6, "n={n}: {e}");
    }
}

/// The GPU eigensolver against the CPU reference on the main body of `path` (issue 20,
/// done-when 3): k = 10, every pair's relative residual ≤ 1e-5, eigenvalues within 1e-6
/// relative of the CPU path's, and the spans of matching eigenvalue clusters.
///
/// `resident`: the whole iteration on the device (f64 shaders), or the host's Rayleigh–Ritz.
fn check_eigensolver(
    g: &autorig::gpu::GpuContext,
    name: &str,
    path: &std::path::Path,
    resident: bool,
) {
    use autorig::spectral::{clusters, eigs, gpu::eigs_gpu_with, principal_angles, EigenParams};
    let mesh = autorig::Mesh::load(path).unwrap();
    let body = autorig::geometry::main_body(path, &mesh).unwrap();
    let (l, m) = (&body.laplacian, &body.mass);
    let p = EigenParams {
        k: 10,
        ..Default::default()
    };
    let cpu = eigs(l, m, &p).unwrap();
    let t = std::time::Instant::now();
    let dev = eigs_gpu_with(g, l, m, &p, resident).unwrap();
    assert_eq!(
        dev.info.method.contains("resident on the device"),
        resident && g.f64,
        "{name}: {}",
        dev.info.method
    );
    let secs = t.elapsed().as_secs_f64();
    let rel = cpu
        .values
        .iter()
        .zip(&dev.values)
        .map(|(a, b)| (a - b).abs() / a)
        .fold(0.0, f64::max);
    let res = dev.info.residuals.iter().copied().fold(0.0, f64::max);
    let groups = clusters(&cpu.values, 1e-3);
    let angle = principal_angles(&dev.vectors, &cpu.vectors, m, &groups)
        .into_iter()
        .fold(0.0, f64::max);
    report(&format!(
        "gpu parity [{}]: eigensolver {name} ({} vertices) k=10: max rel Δλ {rel:.2e}, max residual {res:.2e}, largest principal angle {angle:.2e} rad; {} operator applications, device {:.1} s, total {secs:.1} s; {}",
        g.info.name, l.n, dev.info.lanczos.applications, dev.info.iterate_s, dev.info.method
    ));
    assert_eq!(dev.values.len(), 10, "{name}");
    assert!(rel <= 1e-6 && res <= 1e-5 && angle <= 1e-2, "{name}");
}

#[test]
fn gpu_eigensolver_matches_the_cpu_on_cesium_man() {
    let Some(g) = gpu("gpu_eigensolver_matches_the_cpu_on_cesium_man") else {
        return;
    };
    let path = crate::support::data("CesiumMan.glb");
    check_eigensolver(g, "CesiumMan", &path, true);
    check_eigensolver(g, "CesiumMan (host Rayleigh–Ritz)", &path, false);
}

#[test]
fn gpu_eigensolver_matches_the_cpu_on_the_makehuman_body() {
    let name = "gpu_eigensolver_matches_the_cpu_on_the_makehuman_body";
    let Some(g) = gpu(name) else { return };
    check_eigensolver(
        g,
        "MakeHuman body",
        &crate::support::data("makehuman-base.obj"),
        true,
    );
}

#[test]
fn gpu_eigensolver_matches_the_cpu_on_the_armadillo() {
    let name = "gpu_eigensolver_matches_the_cpu_on_the_armadillo";
    let Some(g) = gpu(name) else { return };
    let Some(path) = crate::support::shared("scans/armadillo.obj") else {
        report(&format!(
            "SKIPPED {name}: ../shared/data/scans/armadillo.obj is not here"
        ));
        return;
    };
    check_eigensolver(g, "Armadillo", &path, true);
}

/// GPS-like points: a few blobs in d dimensions, with area-like weights.
fn blobs(n: usize, d: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut r = autorig::rng::Rng(seed);
    let mut pts = Vec::with_capacity(n * d);
    for i in 0..n {
        let blob = (i % 5) as f32;
        for j in 0..d {
            pts.push(blob * ((j % 3) as f32 - 1.0) + 0.6 * (r.next_f32() - 0.5));
        }
    }
    let w = (0..n).map(|_| 0.5 + r.next_f32()).collect();
    (pts, w)
}

/// k-means++-like starting centres for `restarts` restarts: k distinct points each.
fn starts(pts: &[f32], d: usize, k: usize, restarts: usize, seed: u64) -> Vec<f32> {
    let n = pts.len() / d;
    let mut r = autorig::rng::Rng(seed);
    let mut c = Vec::new();
    for _ in 0..restarts * k {
        let i = (r.next_f32() * n as f32) as usize % n;
        c.extend_from_slice(&pts[i * d..i * d + d]);
    }
    c
}

#[test]
fn kmeans_kernels_match_their_twins() {
    let Some(g) = gpu("kmeans_kernels_match_their_twins") else {
        return;
    };
    use autorig::segment::kmeans::{
        assign_cpu, lloyd, update_cpu, UpdateParams, ASSIGN, BLOCK, FINISH, UPDATE,
    };
    // The last case passes lavapipe's 65 535 loop iterations per invocation for a kernel that
    // strides over all points (the first update kernel did, and disagreed from ~500k points).
    for &(n, d, k, restarts) in &[
        (1000usize, 8usize, 6usize, 4usize),
        (13380, 8, 8, 8),
        (70000, 4, 3, 2),
        (600_000, 8, 4, 1),
    ] {
        let (pts, w) = blobs(n, d, n as u64);
        let c0 = starts(&pts, d, k, restarts, 7);
        // One assignment step.
        let (cpu_lab, cpu_best) = assign_cpu(&pts, d, &c0, k);
        let kas = g.kernel(&ASSIGN).unwrap();
        let params = g
            .uniform(
                "p",
                &autorig::segment::kmeans::Params {
                    n_points: n as u32,
                    d: d as u32,
                    k: k as u32,
                    n_restarts: restarts as u32,
                },
            )
            .unwrap();
        let bp = g.storage_from("pts", &pts).unwrap();
        let bc = g.storage_from("c", &c0).unwrap();
        let bl = g.storage_zeroed::<u32>("l", restarts * n).unwrap();
        let bb = g.storage_zeroed::<f32>("b", restarts * n).unwrap();
        let mut enc = g.encoder("assign");
        g.dispatch(&mut enc, &kas, &[&params, &bp, &bc, &bl, &bb], restarts * n);
        let gpu_lab = g
            .submit_and_read::<u32>("l", enc, &[(&bl, restarts * n)])
            .unwrap()
            .remove(0);
        // Labels may differ only where two centres are (nearly) equally far: count those.
        let mut differ = 0;
        for item in 0..restarts * n {
            if gpu_lab[item] != cpu_lab[item] {
                let (ri, i) = (item / n, item % n);
                let dist = |c: u32| -> f32 {
                    (0..d)
                        .map(|j| (pts[i * d + j] - c0[(ri * k + c as usize) * d + j]).powi(2))
                        .sum()
                };
                let (a, b) = (dist(gpu_lab[item]), dist(cpu_lab[item]));
                assert!(
                    (a - b).abs() <= 1e-5 * a.max(b).max(1e-30),
                    "n={n}: item {item} is no tie: {a} vs {b}"
                );
                differ += 1;
            }
        }
        let _ = cpu_best;
        // One update step from the same labels.
        let mut cpu_c = c0.clone();
        update_cpu(&pts, d, &w, &cpu_lab, k, &mut cpu_c);
        let (kup, kfin) = (g.kernel(&UPDATE).unwrap(), g.kernel(&FINISH).unwrap());
        let nb = n.div_ceil(BLOCK);
        let uparams = g
            .uniform(
                "up",
                &UpdateParams {
                    n_points: n as u32,
                    d: d as u32,
                    k: k as u32,
                    n_restarts: restarts as u32,
                    n_blocks: nb as u32,
                    ..Default::default()
                },
            )
            .unwrap();
        let bw = g.storage_from("w", &w).unwrap();
        let blab = g.storage_from("lab", &cpu_lab).unwrap();
        let bc2 = g.storage_from("c2", &c0).unwrap();
        let bpart = g
            .storage_zeroed::<f32>("partials", restarts * k * nb * 33)
            .unwrap();
        let mut enc = g.encoder("update");
        g.dispatch(
            &mut enc,
            &kup,
            &[&uparams, &bp, &bw, &blab, &bpart],
            restarts * k * nb * 64,
        );
        g.dispatch(&mut enc, &kfin, &[&uparams, &bpart, &bc2], restarts * k * d);
        let gpu_c = g
            .submit_and_read::<f32>("c2", enc, &[(&bc2, restarts * k * d)])
            .unwrap()
            .remove(0);
        let centre_err = gpu_c
            .iter()
            .zip(&cpu_c)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
            .fold(0f32, f32::max);
        assert!(centre_err <= 1e-5, "n={n}: centre error {centre_err}");
        // Whole Lloyd runs.
        let on_gpu = lloyd(Some(g), &pts, d, &w, k, &c0, 50).unwrap();
        let on_cpu = lloyd(None, &pts, d, &w, k, &c0, 50).unwrap();
        let same = on_gpu
            .labels
            .iter()
            .zip(&on_cpu.labels)
            .filter(|(a, b)| a == b)
            .count();
        let rel = on_gpu
            .inertia
            .iter()
            .zip(&on_cpu.inertia)
            .map(|(a, b)| (a - b).abs() / b.max(1e-30))
            .fold(0f64, f64::max);
        report(&format!(
            "gpu parity [{}]: kmeans n={n} d={d} k={k} restarts={restarts}: assign {differ} tie flips, update max rel err {centre_err:.1e}; Lloyd {} vs {} iterations, {}/{} labels equal, inertia rel diff {rel:.1e}",
            g.info.name, on_gpu.iterations, on_cpu.iterations, same, restarts * n
        ));
        assert_eq!(on_gpu.labels, on_cpu.labels, "n={n}: Lloyd runs agree");
        assert!(rel <= 1e-5);
    }
}

/// The whole GPS rig on the device's k-means kernels equals the rig on their CPU twins.
#[test]
fn rig_on_the_gpu_equals_the_rig_on_the_cpu_twins() {
    let Some(g) = gpu("rig_on_the_gpu_equals_the_rig_on_the_cpu_twins") else {
        return;
    };
    for name in ["CesiumMan.glb", "makehuman-base.obj"] {
        let path = crate::support::data(name);
        let mesh = autorig::Mesh::load(&path).unwrap();
        let p = crate::support::skeleton_only();
        let on_gpu = autorig::rig(&mesh, &p, Some(g), &()).unwrap();
        let on_cpu = autorig::rig(&mesh, &p, None, &()).unwrap();
        assert_eq!(on_gpu.segment, on_cpu.segment, "{name}: segments");
        assert_eq!(on_gpu.skeleton, on_cpu.skeleton, "{name}: joints");
        report(&format!(
            "gpu parity [{}]: rig {name}: {} joints, segments and joints identical to the CPU twins",
            g.info.name,
            on_gpu.skeleton.joints.len()
        ));
    }
}

/// The bone-heat CG kernels against their CPU twins on a small system, and the whole GPU
/// skinning against the CPU Cholesky path (issue 5, done-when 2: ≤ 1e-3 per weight entry) on
/// CesiumMan and the MakeHuman body.
#[test]
fn skin_pcg_kernels_match_their_twins() {
    let Some(g) = gpu("skin_pcg_kernels_match_their_twins") else {
        return;
    };
    use autorig::linalg::pcg::{solve, PcgParams};
    let (pos, tri) = autorig::testing::icosphere(3);
    let (l, m, _) = autorig::geometry::laplacian::laplacian_and_mass(&pos, &tri);
    let n = l.n;
    let cols = 5;
    let diag: Vec<f64> = (0..n).map(|i| m[i] * (1.0 + (i % 7) as f64)).collect();
    let rhs: Vec<f64> = (0..n * cols)
        .map(|t| {
            if (t / n + t % n) % 5 == 0 {
                diag[t % n]
            } else {
                0.0
            }
        })
        .collect();
    let x0 = vec![0.0; n * cols];
    // Plain Jacobi, then the two-level preconditioner (forced on at this size).
    for (what, coarse_from) in [("Jacobi", 0), ("two-level", 1)] {
        let p = PcgParams {
            tol: 1e-6,
            max_iter: 2000,
            coarse_from,
        };
        let (xg, ig) = solve(Some(g), &l, &diag, &rhs, &x0, &p).unwrap();
        let (xc, ic) = solve(None, &l, &diag, &rhs, &x0, &p).unwrap();
        let worst = xg
            .iter()
            .zip(&xc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        report(&format!(
            "skin CG ({what}, coarse {}): device {} iterations, twins {} iterations, max |Δx| {worst:.2e} ({})",
            ig.coarse_unknowns,
            ig.iterations,
            ic.iterations,
            if worst == 0.0 {
                "bit-identical"
            } else {
                "not bit-identical"
            }
        ));
        assert!(ig.converged && ic.converged);
        assert_eq!(ig.coarse_unknowns > 0, coarse_from > 0);
        assert!(ig.iterations.abs_diff(ic.iterations) <= 25, "{ig:?} {ic:?}");
        assert!(worst <= 1e-5, "{worst}");
    }
}

#[test]
fn gpu_skinning_matches_the_cpu() {
    let Some(g) = gpu("gpu_skinning_matches_the_cpu") else {
        return;
    };
    for (name, mesh) in [
        ("CesiumMan", crate::support::data("CesiumMan.glb")),
        ("MakeHuman body", crate::support::data("makehuman-base.obj")),
    ] {
        let m = autorig::Mesh::load(&mesh).unwrap();
        let mut r = autorig::rig(&m, &crate::support::skeleton_only(), None, &()).unwrap();
        let t = std::time::Instant::now();
        let cpu = r.skin(&Default::default(), None).unwrap().clone();
        let cpu_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let dev = r.skin(&Default::default(), Some(g)).unwrap().clone();
        let gpu_s = t.elapsed().as_secs_f64();
        let nj = r.skeleton.joints.len();
        let dense = |w: &[Vec<(u32, f32)>]| -> Vec<f32> {
            let mut d = vec![0f32; w.len() * nj];
            for (v, list) in w.iter().enumerate() {
                for &(j, x) in list {
                    d[v * nj + j as usize] = x;
                }
            }
            d
        };
        let (a, b) = (dense(&cpu.weights), dense(&dev.weights));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        let pcg = dev.report.pcg.clone().expect("the GPU solve ran");
        report(&format!(
            "skin {name}: GPU ({} iterations, residual {:.1e}, {gpu_s:.2} s) vs CPU ({:.1e}, {cpu_s:.2} s): max |Δw| {worst:.1e}",
            pcg.iterations, dev.report.relative_residual_max, cpu.report.relative_residual_max
        ));
        assert!(pcg.converged, "{name}: {pcg:?}");
        assert!(worst <= 1e-3, "{name}: max |Δw| {worst}");
    }
}

/// A dispatch of `desc` over `threads` with `params` and `bufs`, then `out` (len elements) read.
fn run_kernel<P: bytemuck::Pod, T: bytemuck::Pod>(
    g: &autorig::gpu::GpuContext,
    desc: &'static autorig::gpu::KernelDesc,
    params: &P,
    bufs: &[&wgpu::Buffer],
    threads: usize,
    out: (&wgpu::Buffer, usize),
) -> Vec<T> {
    let k = g.kernel(desc).unwrap();
    let u = g.uniform(desc.name, params).unwrap();
    let mut all = vec![&u];
    all.extend_from_slice(bufs);
    let mut enc = g.encoder(desc.name);
    g.dispatch(&mut enc, &k, &all, threads);
    g.submit_and_read::<T>(desc.name, enc, &[out])
        .unwrap()
        .remove(0)
}

fn worst_f64(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0f64, |m, x| m.max(x.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// The resident LOBPCG's f64 block kernels (`shaders/spectral/lob_*.wgsl`) and k-means'
/// gather against their CPU twins, on a Laplacian whose row count is no multiple of the
/// workgroup or of the Gram chunk.
#[test]
fn lobpcg_block_kernels_match_their_twins() {
    let name = "lobpcg_block_kernels_match_their_twins";
    let Some(g) = gpu(name) else { return };
    if !g.f64 {
        report(&format!(
            "SKIPPED {name}: {} has no f64 shaders",
            g.info.name
        ));
        return;
    }
    use autorig::spectral::block::*;
    let (p, f) = mesh_with(5_000);
    let (l, m, _) = laplacian_and_mass(&p, &f);
    let n = l.n;
    let (hi, lo) = split_values(&l.val);
    let split = SplitCsr {
        row_ptr: &l.row_ptr,
        col: &l.col,
        hi: &hi,
        lo: &lo,
    };
    let f64s = |cols: usize, seed: u64| -> Vec<f64> {
        noise(n * cols, seed)
            .iter()
            .map(|&v| v as f64 * 1.5 + 0.25)
            .collect()
    };
    let up = |name: &str, d: &[f64]| g.storage_from(name, d).unwrap();
    let (rp, cl) = (
        g.storage_from("row_ptr", &l.row_ptr).unwrap(),
        g.storage_from("col", &l.col).unwrap(),
    );
    let (hb, lb) = (
        g.storage_from("hi", &hi).unwrap(),
        g.storage_from("lo", &lo).unwrap(),
    );
    let mb = up("mass", &m);
    let mut lines = Vec::new();

    // lob_spmm: columns 1..4 of a 5-column block into columns 2..5 of another.
    let x = f64s(5, 31);
    let xb = up("x", &x);
    let yb = g.storage_zeroed::<f64>("y", n * 6).unwrap();
    let pr = SpmmParams {
        n_rows: n as u32,
        n_cols: 3,
        x0: 1,
        y0: 2,
    };
    let got: Vec<f64> = run_kernel(
        g,
        &LOB_SPMM,
        &pr,
        &[&rp, &cl, &hb, &lb, &xb, &yb],
        n,
        (&yb, n * 6),
    );
    let mut twin = vec![0f64; n * 6];
    spmm_cpu(split, &x, &mut twin, 3, 1, 2);
    let e = worst_f64(&got, &twin);
    lines.push(format!("spmm {e:.1e}"));
    assert!(e <= 1e-13, "lob_spmm {e}");

    // lob_gram + lob_gram_reduce: every mode, and rows of G wider than one 16-entry tile.
    let a = f64s(20, 32);
    let ab = up("a", &a);
    let wide = f64s(20, 38);
    let wb = up("wide", &wide);
    let gk = g.kernel(&LOB_GRAM).unwrap();
    let rk = g.kernel(&LOB_GRAM_REDUCE).unwrap();
    let (chunk, groups) = gram_grouping(n);
    let mode = |mass_power, ones, diag, lower| GramMode {
        mass_power,
        ones,
        diag,
        lower,
    };
    for (mode, na, nb, a0, b0, wide_b) in [
        (
            mode(1, false, false, false),
            3usize,
            4usize,
            1usize,
            0usize,
            false,
        ),
        (mode(0, false, false, false), 4, 2, 0, 3, false),
        (mode(2, false, true, false), 3, 3, 1, 2, false),
        (mode(1, true, false, false), 1, 5, 0, 0, false),
        (mode(1, false, false, true), 18, 18, 1, 1, true),
        (mode(0, false, false, false), 5, 19, 2, 1, true),
    ] {
        let (bbuf, bdata) = if wide_b { (&wb, &wide) } else { (&xb, &x) };
        let pairs = mode.pairs(na, nb);
        let partials = g.storage_zeroed::<f64>("partials", groups * pairs).unwrap();
        let out = g.storage_zeroed::<f64>("out", pairs).unwrap();
        let gp = GramParams {
            n_rows: n as u32,
            na: na as u32,
            nb: nb as u32,
            a0: a0 as u32,
            b0: b0 as u32,
            chunk: chunk as u32,
            n_groups: groups as u32,
            mode: mode.bits(),
        };
        let rpar = ReduceParams {
            pairs: pairs as u32,
            n_groups: groups as u32,
            ..Default::default()
        };
        let (u1, u2) = (
            g.uniform("gram", &gp).unwrap(),
            g.uniform("reduce", &rpar).unwrap(),
        );
        let mut enc = g.encoder("gram");
        g.dispatch(
            &mut enc,
            &gk,
            &[&u1, &ab, bbuf, &mb, &partials],
            mode.threads(na, nb, groups),
        );
        g.dispatch(&mut enc, &rk, &[&u2, &partials, &out], pairs);
        let got = g
            .submit_and_read::<f64>("gram", enc, &[(&out, pairs)])
            .unwrap()
            .remove(0);
        let twin = gram_cpu(n, &a, a0, na, bdata, b0, nb, &m, mode);
        let e = worst_f64(&got, &twin);
        lines.push(format!(
            "gram (M^{}, ones {}, diag {}, lower {}, {na}x{nb}) {e:.1e}",
            mode.mass_power, mode.ones, mode.diag, mode.lower
        ));
        assert!(e <= 1e-13, "lob_gram {mode:?}: {e}");
    }

    // lob_combine, overwriting and accumulating.
    let coef: Vec<f64> = noise(4 * 3, 33).iter().map(|&v| v as f64).collect();
    for accumulate in [false, true] {
        let y0 = f64s(5, 34);
        let yb = up("y", &y0);
        let cp = CombineParams {
            n_rows: n as u32,
            n_in: 4,
            n_out: 3,
            x0: 1,
            y0: 2,
            accumulate: accumulate as u32,
            ..Default::default()
        };
        let cb = up("coef", &coef);
        let got: Vec<f64> = run_kernel(g, &LOB_COMBINE, &cp, &[&xb, &cb, &yb], n, (&yb, n * 5));
        let mut twin = y0.clone();
        combine_cpu(n, &x, 1, 4, &coef, &mut twin, 2, 3, accumulate);
        let e = worst_f64(&got, &twin);
        lines.push(format!("combine(acc {accumulate}) {e:.1e}"));
        assert!(e <= 1e-14, "lob_combine {e}");
    }

    // lob_resid, lob_shift, the casts.
    let theta = [0.5f64, 2.0, 7.25];
    let tb = up("theta", &theta);
    let rb = g.storage_zeroed::<f64>("r", n * 3).unwrap();
    let cols3 = ColsParams {
        n_rows: n as u32,
        n_cols: 3,
        ..Default::default()
    };
    let got: Vec<f64> = run_kernel(
        g,
        &LOB_RESID,
        &cols3,
        &[&tb, &mb, &ab, &xb, &rb],
        n,
        (&rb, n * 3),
    );
    let mut twin = vec![0f64; n * 3];
    resid_cpu(&theta, &m, &a[..3 * n], &x[..3 * n], &mut twin);
    let e = worst_f64(&got, &twin);
    lines.push(format!("resid {e:.1e}"));
    assert!(e <= 1e-15, "lob_resid {e}");

    let shift = [0.125f64, -3.0];
    let sb = up("s", &shift);
    let yb = up("y", &x);
    let op = OffsetParams {
        n_rows: n as u32,
        n_cols: 2,
        y0: 3,
        ..Default::default()
    };
    let got: Vec<f64> = run_kernel(g, &LOB_SHIFT, &op, &[&sb, &yb], n, (&yb, n * 5));
    let mut twin = x.clone();
    shift_cpu(n, &shift, &mut twin, 3);
    assert_eq!(got, twin, "lob_shift");

    let idx = [4u32, 0, 2];
    let ib = g.storage_from("idx", &idx).unwrap();
    let db = g.storage_zeroed::<f32>("down", n * 3).unwrap();
    let got: Vec<f32> = run_kernel(g, &LOB_CAST_DOWN, &cols3, &[&ib, &xb, &db], n, (&db, n * 3));
    assert_eq!(got, cast_down_cpu(n, &idx, &x), "lob_cast_down");
    let yb = up("y", &x);
    let op = OffsetParams {
        n_rows: n as u32,
        n_cols: 3,
        y0: 1,
        ..Default::default()
    };
    let got: Vec<f64> = run_kernel(g, &LOB_CAST_UP, &op, &[&db, &yb], n, (&yb, n * 5));
    let mut twin = x.clone();
    cast_up_cpu(n, &cast_down_cpu(n, &idx, &x), &mut twin, 1);
    assert_eq!(got, twin, "lob_cast_up");

    // lob_prolong against the twin (which the unit tests hold to the stored prolongation).
    let pr = autorig::linalg::aggregation::prolongation(&l, n / 12);
    let coarse: Vec<f64> = noise(pr.nc * 3, 35).iter().map(|&v| v as f64).collect();
    let (agg, cb) = (
        g.storage_from("agg", &pr.agg).unwrap(),
        up("coarse", &coarse),
    );
    let yb = g.storage_zeroed::<f64>("y", n * 3).unwrap();
    let pp = ProlongParams {
        n_rows: n as u32,
        n_coarse: pr.nc as u32,
        n_cols: 3,
        ..Default::default()
    };
    let got: Vec<f64> = run_kernel(
        g,
        &LOB_PROLONG,
        &pp,
        &[&rp, &cl, &hb, &lb, &agg, &cb, &yb],
        n,
        (&yb, n * 3),
    );
    let e = worst_f64(&got, &prolong_cpu(split, &pr.agg, pr.nc, &coarse));
    lines.push(format!("prolong {e:.1e}"));
    assert!(e <= 1e-13, "lob_prolong {e}");

    // lob_gps: bit for bit the host's embedding (the device keeps its copy for k-means only
    // when it is).
    let vals = [0.5f64, 3.0, 11.0];
    let e = autorig::spectral::Eigenpairs {
        values: vals.to_vec(),
        vectors: (0..3).map(|c| x[c * n..(c + 1) * n].to_vec()).collect(),
        zero_modes: 1,
        symbolic: None,
        info: Default::default(),
    };
    let scale: Vec<f64> = vals.iter().map(|l| 1.0 / l.sqrt()).collect();
    let scb = up("scale", &scale);
    let ob = g.storage_zeroed::<f32>("gps", n * 3).unwrap();
    let got: Vec<f32> = run_kernel(g, &LOB_GPS, &cols3, &[&scb, &xb, &ob], n, (&ob, n * 3));
    assert_eq!(got, autorig::spectral::gps(&e, 3), "lob_gps");

    // kmeans_gather.
    use autorig::segment::kmeans::{gather_cpu, Params, GATHER};
    let d = 3;
    let table = noise(n * d, 36);
    let area: Vec<f32> = noise(n, 37).iter().map(|v| v.abs()).collect();
    let subset: Vec<u32> = (0..n as u32).filter(|v| v % 3 != 1).rev().collect();
    let k = g.kernel(&GATHER).unwrap();
    let (sb, tb, ab) = (
        g.storage_from("idx", &subset).unwrap(),
        g.storage_from("table", &table).unwrap(),
        g.storage_from("area", &area).unwrap(),
    );
    let (pb, wb) = (
        g.storage_zeroed::<f32>("points", subset.len() * d).unwrap(),
        g.storage_zeroed::<f32>("weights", subset.len()).unwrap(),
    );
    let u = g
        .uniform(
            "gather",
            &Params {
                n_points: subset.len() as u32,
                d: d as u32,
                k: 1,
                n_restarts: 1,
            },
        )
        .unwrap();
    let mut enc = g.encoder("gather");
    g.dispatch(&mut enc, &k, &[&u, &sb, &tb, &ab, &pb, &wb], subset.len());
    let mut back = g
        .submit_and_read::<f32>(
            "gather",
            enc,
            &[(&pb, subset.len() * d), (&wb, subset.len())],
        )
        .unwrap();
    let (tp, tw) = gather_cpu(&subset, &table, d, &area);
    assert_eq!(back.remove(0), tp, "kmeans_gather points");
    assert_eq!(back.remove(0), tw, "kmeans_gather weights");

    report(&format!(
        "gpu parity [{}]: LOBPCG block kernels on {n} rows, max rel |Δ| vs twin: {}; shift, casts, gps and kmeans_gather bit-identical",
        g.info.name,
        lines.join(", ")
    ));
}

/// Issue 19, done-when 5: with the artist skeletons of dev rigs (`rig --skeleton GT.json`), the
/// GPU heat solve's weights match the CPU Cholesky's within 1e-3 per entry. Mirrored bones tie
/// at midline vertices (m2m_bunny's clavicles, q_robot's hips and abdomen), where a truncation
/// to four influences that ranked the tied ones picked differently on the two (0.17 apart)
/// before it was made continuous. The small dev rigs, so lavapipe takes seconds.
#[test]
fn gpu_skinning_matches_the_cpu_on_dev_rigs_with_their_artist_skeletons() {
    let name = "gpu_skinning_matches_the_cpu_on_dev_rigs_with_their_artist_skeletons";
    if gpu(name).is_none() {
        return;
    }
    for (model, mesh) in [
        ("m2m_bunny", "humanoids/m2m_bunny.glb"),
        ("q_robot", "humanoids/q_robot.glb"),
        ("godot_robot", "humanoids/godot_robot.glb"),
        ("m2m_zombie", "humanoids/m2m_zombie.glb"),
    ] {
        let (Some(mesh), Some(gt)) = (shared(mesh), shared(&format!("gt/{model}.json"))) else {
            report(&format!("SKIPPED {name}: ../shared/data is not here"));
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let rig = |backend: &str| {
            let out = dir.path().join(format!("{backend}.glb"));
            let skeleton = ["--quiet", "--skeleton", gt.to_str().unwrap()];
            rig_on(backend, &mesh, &out, &skeleton);
            out
        };
        let (cpu, dev) = (rig("cpu"), rig("gpu"));
        let worst = eval_json(&dev, &cpu)["skin"]["max_abs_diff"]
            .as_f64()
            .unwrap();
        report(&format!(
            "skin {model} with its artist skeleton: GPU vs CPU max |Δw| {worst:.1e}"
        ));
        assert!(worst <= 1e-3, "{model}: max |Δw| {worst}");
    }
}
