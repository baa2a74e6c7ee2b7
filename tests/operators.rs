//! Properties of the geometry operators on fixtures and random meshes, and an independent
//! dense oracle for the cotangent Laplacian.

use autorig::geometry::{laplacian_and_mass, normals};
use autorig::linalg::Csr;
use autorig::mesh::clean::edge_counts;
use autorig::mesh::refine::{refine_to, Soup};
use autorig::mesh::VertexFaces;
use autorig::rng::Rng;
use autorig::testing::{cylinder, icosphere, sphere_with_hole, two_spheres};
use proptest::prelude::*;

fn check_laplacian(name: &str, l: &Csr, mass: &[f64], closed_manifold: Option<usize>) {
    l.check().unwrap();
    let n = l.n;
    let scale = (0..n)
        .map(|i| l.get(i, i).abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    for i in 0..n {
        let (c, v) = l.row(i);
        // Row sums vanish: L·1 = 0.
        let s: f64 = v.iter().sum();
        assert!(s.abs() <= 1e-9 * scale, "{name}: row {i} sums to {s}");
        for (&j, &a) in c.iter().zip(v) {
            assert!(a.is_finite(), "{name}: L[{i},{j}] = {a}");
            let b = l.get(j as usize, i);
            assert!(
                (a - b).abs() <= 1e-12 * scale,
                "{name}: L not symmetric at ({i},{j})"
            );
            // The pattern is symmetric too: (j, i) is stored.
            assert!(l.row(j as usize).0.binary_search(&(i as u32)).is_ok());
        }
    }
    // xᵀLx ≥ 0 for random x.
    let mut rng = Rng(7);
    for _ in 0..8 {
        let x: Vec<f64> = (0..n).map(|_| rng.next_f32() as f64 * 2.0 - 1.0).collect();
        let mut y = vec![0.0; n];
        l.mul_vec(&x, &mut y);
        let q: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        let xx: f64 = x.iter().map(|a| a * a).sum();
        assert!(q >= -1e-10 * scale * xx, "{name}: xᵀLx = {q} < 0");
    }
    assert!(
        mass.iter().all(|&m| m > 0.0 && m.is_finite()),
        "{name}: mass positive"
    );
    if let Some(edges) = closed_manifold {
        assert_eq!(l.nnz(), n + 2 * edges, "{name}: nnz = V + 2E");
    }
}

fn check_normals(name: &str, (p, f): &Soup) {
    let vf = VertexFaces::build(p.len(), f);
    for (i, nrm) in normals::cpu(p, f, &vf).iter().enumerate() {
        let len = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
        assert!(
            (len - 1.0).abs() <= 1e-5 || len == 0.0,
            "{name}: normal {i} has length {len}"
        );
    }
}

fn jitter((mut p, f): Soup, amount: f32, seed: u64) -> Soup {
    let mut r = Rng(seed);
    for q in &mut p {
        for c in q.iter_mut() {
            *c += amount * (r.next_f32() - 0.5);
        }
    }
    (p, f)
}

#[test]
fn fixtures_satisfy_the_laplacian_properties() {
    let closed: Vec<(&str, Soup)> = vec![
        ("icosphere0", icosphere(0)),
        ("icosphere3", icosphere(3)),
        ("capped cylinder", cylinder(0.3, 2.0, 24, 12, true)),
        ("two spheres", two_spheres(2)),
        (
            "refined icosphere",
            refine_to(&icosphere(1).0, &icosphere(1).1, 5000),
        ),
    ];
    for (name, (p, f)) in &closed {
        let (l, m, info) = laplacian_and_mass(p, f);
        let (edges, boundary, nm) = edge_counts(f);
        assert_eq!((boundary, nm), (0, 0), "{name} is closed and manifold");
        check_laplacian(name, &l, &m, Some(edges));
        check_normals(name, &(p.clone(), f.clone()));
        assert_eq!(info.floored_faces, 0, "{name}: no slivers");
    }
    // With boundary: the properties hold, and nnz = V + 2E still counts each edge once per side.
    for (name, (p, f)) in [
        ("open cylinder", cylinder(0.5, 1.0, 16, 5, false)),
        ("sphere with hole", sphere_with_hole(3, 0.6)),
    ] {
        let (l, m, _) = laplacian_and_mass(&p, &f);
        let (edges, boundary, _) = edge_counts(&f);
        assert!(boundary > 0);
        check_laplacian(name, &l, &m, Some(edges));
    }
    // Sphere area converges to 4π.
    let (p, f) = icosphere(5);
    let (_, m, info) = laplacian_and_mass(&p, &f);
    let area: f64 = m.iter().sum();
    assert!(
        (area - 4.0 * std::f64::consts::PI).abs() < 0.01,
        "area {area}"
    );
    assert!((info.area - area).abs() < 1e-9);
}

/// Independent oracle: the cotangent weights from the angles (acos), summed into a dense matrix.
#[test]
fn laplacian_matches_a_dense_angle_based_oracle() {
    for (name, (p, f)) in [
        ("jittered icosphere", jitter(icosphere(2), 0.3, 11)),
        ("cylinder", cylinder(1.0, 3.0, 7, 4, true)),
    ] {
        let n = p.len();
        let mut dense = vec![vec![0f64; n]; n];
        for t in &f {
            for c in 0..3 {
                let (i, j, k) = (
                    t[c] as usize,
                    t[(c + 1) % 3] as usize,
                    t[(c + 2) % 3] as usize,
                );
                let v = |a: usize, b: usize| [0, 1, 2].map(|d| p[b][d] as f64 - p[a][d] as f64);
                let (a, b) = (v(k, i), v(k, j));
                let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
                let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                let nb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
                let angle = (dot / (na * nb)).clamp(-1.0, 1.0).acos();
                let w = 0.5 / angle.tan();
                dense[i][j] -= w;
                dense[j][i] -= w;
                dense[i][i] += w;
                dense[j][j] += w;
            }
        }
        let (l, _, _) = laplacian_and_mass(&p, &f);
        for (i, row) in dense.iter().enumerate() {
            for (j, &want) in row.iter().enumerate() {
                let got = l.get(i, j);
                assert!(
                    (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "{name}: L[{i},{j}] = {got}, oracle {want}"
                );
            }
        }
    }
}

#[test]
fn slivers_are_floored_not_infinite() {
    // A fan around a centre whose one triangle is a 1e-7-thin sliver, and one obtuse triangle.
    let p = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1e-7, 0.0],
        [-1.0, 0.5, 0.0],
        [0.0, -1.0, 0.0],
        [0.5, 0.0, 1.0],
    ];
    let f = vec![
        [0, 1, 2],
        [0, 2, 3],
        [0, 3, 4],
        [0, 4, 1],
        [1, 2, 5],
        [2, 3, 5],
        [3, 4, 5],
        [4, 1, 5],
    ];
    let (l, m, info) = laplacian_and_mass(&p, &f);
    assert!(info.floored_faces >= 1);
    assert!(
        info.negative_weights >= 1,
        "the obtuse angles give negative weights"
    );
    check_laplacian("sliver", &l, &m, None);
    let max = l.val.iter().fold(0f64, |a, &b| a.max(b.abs()));
    assert!(
        max <= 1.0 / (4.0 * autorig::geometry::laplacian::AREA_FLOOR) * 4.0,
        "{max}"
    );
}

#[test]
fn refine_to_hits_the_target_and_stays_conforming() {
    let (p, f) = icosphere(1);
    for target in [42, 43, 100, 1000, 4321] {
        let (q, g) = refine_to(&p, &f, target);
        assert_eq!(q.len(), target.max(p.len()));
        let (edges, boundary, nm) = edge_counts(&g);
        assert_eq!(
            (boundary, nm),
            (0, 0),
            "target {target}: still closed and manifold"
        );
        // Euler characteristic of a sphere.
        assert_eq!(q.len() as i64 - edges as i64 + g.len() as i64, 2);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_jittered_spheres(level in 0u32..4, amount in 0.0f32..0.6, seed in any::<u64>()) {
        let (p, f) = jitter(icosphere(level), amount, seed);
        let (l, m, _) = laplacian_and_mass(&p, &f);
        let (edges, _, _) = edge_counts(&f);
        check_laplacian("jittered sphere", &l, &m, Some(edges));
        check_normals("jittered sphere", &(p, f));
    }

    #[test]
    fn random_triangle_soups(nv in 3usize..60, nf in 1usize..120, seed in any::<u64>()) {
        // Arbitrary (non-manifold, self-intersecting) triangles over random points.
        let mut r = Rng(seed);
        let p: Vec<[f32; 3]> = (0..nv).map(|_| [r.next_f32(), r.next_f32(), r.next_f32()]).collect();
        let mut f = Vec::new();
        while f.len() < nf {
            let t = [0, 1, 2].map(|_| ((r.next_f32() * nv as f32) as u32).min(nv as u32 - 1));
            if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                f.push(t);
            }
        }
        let (q, g) = autorig::testing::compact(&p, &f);
        let (l, m, _) = laplacian_and_mass(&q, &g);
        check_laplacian("soup", &l, &m, None);
        check_normals("soup", &(q, g));
    }

    #[test]
    fn random_cylinders(seg in 3u32..40, rings in 2u32..20, r in 0.01f32..10.0, h in 0.01f32..10.0) {
        let (p, f) = cylinder(r, h, seg, rings, true);
        let (l, m, _) = laplacian_and_mass(&p, &f);
        let (edges, b, nm) = edge_counts(&f);
        prop_assert_eq!((b, nm), (0, 0));
        check_laplacian("cylinder", &l, &m, Some(edges));
    }
}
