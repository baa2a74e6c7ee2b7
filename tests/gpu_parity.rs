//! GPU kernels against their CPU twins (and the f64 oracle), at sizes that straddle workgroup
//! boundaries. Each test reports its figures on stderr so the run shows they executed.

use crate::support::{gpu, report};
use autorig::geometry::{laplacian_and_mass, ncv, normals, normals_ncv_gpu, VertexFaces};
use autorig::linalg::spmv::{self, GpuCsr};
use autorig::linalg::Csr;
use autorig::testing::{icosphere, refine_to, Rng, Soup};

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
