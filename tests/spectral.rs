//! The CPU eigensolver against the dense oracle and against known spectra.

use crate::support::{data, report};
use autorig::geometry::laplacian_and_mass;
use autorig::mesh::{clean::clean, Mesh};
use autorig::spectral::{dense_eigs, eigs, gps, EigenParams};
use autorig::testing::{icosphere, sphere_with_hole, two_spheres};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn sphere_spectrum_is_l_times_l_plus_one() {
    let (p, f) = icosphere(4); // 2562 vertices
    let (l, m, _) = laplacian_and_mass(&p, &f);
    let e = eigs(
        &l,
        &m,
        &EigenParams {
            k: 15,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(e.zero_modes, 1);
    assert!(e.info.lanczos.converged);
    // Spherical harmonics: λ = l(l+1) with multiplicity 2l+1 (discretisation error ~1%).
    let expect: Vec<f64> = (1..=3)
        .flat_map(|l| std::iter::repeat_n((l * (l + 1)) as f64, 2 * l + 1))
        .collect();
    for (got, want) in e.values.iter().zip(&expect) {
        assert!(rel(*got, *want) < 0.02, "{got} vs {want}");
    }
    for r in &e.info.residuals {
        assert!(*r <= 1e-6, "residual {r}");
    }
    assert!(
        e.info.lanczos.orthogonality_loss < 1e-8,
        "{}",
        e.info.lanczos.orthogonality_loss
    );
    // GPS: #V × d, the first coordinate is φ₁/√λ₁.
    let g = gps(&e, 10);
    assert_eq!(g.len(), p.len() * 10);
    assert!((g[0] as f64 - e.vectors[0][0] / e.values[0].sqrt()).abs() < 1e-6);
}

#[test]
fn lanczos_matches_the_dense_oracle_on_cesium_man() {
    let c = clean(&Mesh::load(data("CesiumMan.glb")).unwrap());
    let (l, m, _) = laplacian_and_mass(&c.positions, &c.triangles);
    let e = eigs(&l, &m, &EigenParams::default()).unwrap();
    let (dv, _) = dense_eigs(&l, &m);
    assert!(dv[0].abs() < 1e-8 * dv[1], "one zero mode");
    let worst = e
        .values
        .iter()
        .zip(&dv[1..])
        .map(|(a, b)| rel(*a, *b))
        .fold(0.0, f64::max);
    let max_res = e.info.residuals.iter().copied().fold(0.0, f64::max);
    report(&format!(
        "spectral: CesiumMan k=20 vs dense oracle: max rel err {worst:.2e}, max residual {max_res:.2e}, {} applications, {} restarts",
        e.info.lanczos.applications, e.info.lanczos.restarts
    ));
    assert!(worst <= 1e-9, "eigenvalues agree with the oracle: {worst}");
    assert!(max_res <= 1e-8);
}

#[test]
fn two_components_give_two_zero_modes_and_both_spectra() {
    let (p, f) = two_spheres(3);
    let (l, m, _) = laplacian_and_mass(&p, &f);
    let e = eigs(
        &l,
        &m,
        &EigenParams {
            k: 6,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(e.zero_modes, 2);
    // Each sphere contributes λ ≈ 2 three times: six in all.
    for v in &e.values {
        assert!(rel(*v, 2.0) < 0.03, "{v}");
    }
}

#[test]
fn a_mesh_with_a_boundary_has_neumann_eigenpairs() {
    let (p, f) = sphere_with_hole(3, 0.7);
    let (l, m, _) = laplacian_and_mass(&p, &f);
    let e = eigs(
        &l,
        &m,
        &EigenParams {
            k: 8,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(e.zero_modes, 1);
    let (dv, _) = dense_eigs(&l, &m);
    for (a, b) in e.values.iter().zip(&dv[1..]) {
        assert!(rel(*a, *b) < 1e-9, "{a} vs {b}");
    }
}

/// SciPy's eigsh (an independent implementation: ARPACK + SuperLU) on the same operators,
/// committed as data by `benches/peers/eigsh_reference.py`.
#[test]
fn eigenvalues_agree_with_scipy_eigsh() {
    for (file, reference) in [
        ("CesiumMan.glb", "eigsh/CesiumMan.json"),
        ("makehuman-base.obj", "eigsh/makehuman-base.json"),
    ] {
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(data(reference)).unwrap()).unwrap();
        let want: Vec<f64> = r["eigenvalues"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let c = clean(&Mesh::load(data(file)).unwrap());
        let body = autorig::mesh::body::component(&c, 0);
        assert_eq!(body.positions.len() as u64, r["vertices"].as_u64().unwrap());
        let (l, m, _) = laplacian_and_mass(&body.positions, &body.triangles);
        let e = eigs(
            &l,
            &m,
            &EigenParams {
                k: want.len(),
                ..Default::default()
            },
        )
        .unwrap();
        let worst = e
            .values
            .iter()
            .zip(&want)
            .map(|(a, b)| rel(*a, *b))
            .fold(0.0, f64::max);
        report(&format!(
            "spectral: {file} vs SciPy eigsh: max rel diff {worst:.2e} over {} pairs",
            want.len()
        ));
        assert!(worst <= 1e-5, "{file}: {worst}");
    }
}

/// The block driver (several vectors per operator pass) finds the same pairs.
#[test]
fn block_lanczos_agrees_with_single_vector_lanczos() {
    let c = clean(&Mesh::load(data("CesiumMan.glb")).unwrap());
    let (l, m, _) = laplacian_and_mass(&c.positions, &c.triangles);
    let one = eigs(
        &l,
        &m,
        &EigenParams {
            k: 12,
            block: 1,
            ..Default::default()
        },
    )
    .unwrap();
    for block in [2, 3, 5] {
        let e = eigs(
            &l,
            &m,
            &EigenParams {
                k: 12,
                block,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(e.info.lanczos.converged);
        assert!(e.info.lanczos.passes < e.info.lanczos.applications);
        for (a, b) in e.values.iter().zip(&one.values) {
            assert!(rel(*a, *b) < 1e-10, "block {block}: {a} vs {b}");
        }
        // Lanczos stops once its Ritz estimates meet tol = 1e-10 (of the shift-inverted
        // operator); in ‖Lφ − λMφ‖/(λ‖Mφ‖) that is 1.7e-9 (block 1) to 1.8e-8 (block 5) here.
        assert!(e.info.residuals.iter().all(|&r| r < 1e-7), "block {block}");
    }
}

#[test]
fn dimension_study_reports_every_d_and_agrees_with_itself_at_d_max() {
    let mesh = Mesh::load(data("CesiumMan.glb")).unwrap();
    let r = autorig::segment::dims::dimension_study(&data("CesiumMan.glb"), &mesh, 12, 6).unwrap();
    assert_eq!(r.rows.len(), 12);
    let last = r.rows.last().unwrap();
    assert!((last.agreement - 1.0).abs() < 1e-12 && last.centroid_rmse == 0.0);
    assert!(r.chosen_d >= 1 && r.chosen_d <= 12);
    // One GPS coordinate cannot separate six parts as well as twelve do.
    assert!(r.rows[0].agreement < 0.9, "{:?}", r.rows[0]);
    report(&format!("dims: CesiumMan chosen d = {}", r.chosen_d));
}

/// Eigenvector spans, cluster by cluster: Lanczos against the dense oracle, on a mesh with
/// degenerate eigenvalues (the sphere's multiplets 3, 5, 7) and on CesiumMan.
#[test]
fn eigenvector_spans_agree_with_the_dense_oracle() {
    use autorig::spectral::{clusters, principal_angles};
    let sphere = icosphere(3);
    let cesium = {
        let c = clean(&Mesh::load(data("CesiumMan.glb")).unwrap());
        (c.positions, c.triangles)
    };
    for (name, (p, f), k, gap) in [
        ("sphere", sphere, 15, 1e-2),
        ("CesiumMan", cesium, 20, 1e-3),
    ] {
        let (l, m, _) = laplacian_and_mass(&p, &f);
        let e = eigs(
            &l,
            &m,
            &EigenParams {
                k,
                ..Default::default()
            },
        )
        .unwrap();
        let (dv, dvec) = dense_eigs(&l, &m);
        // Normalise the oracle's vectors in the M-inner product (they are, up to rounding).
        let dvec: Vec<Vec<f64>> = dvec[1..=k].to_vec();
        let groups = clusters(&dv[1..=k], gap);
        if name == "sphere" {
            let sizes: Vec<usize> = groups.iter().map(|g| g.len()).collect();
            assert_eq!(sizes, vec![3, 5, 7], "the sphere's multiplets");
        }
        let angles = principal_angles(&e.vectors, &dvec, &m, &groups);
        let worst = angles.iter().copied().fold(0.0, f64::max);
        report(&format!(
            "spectral: {name}: {} eigenvalue clusters, largest principal angle vs dense oracle {worst:.2e} rad",
            groups.len()
        ));
        assert!(worst <= 1e-6, "{name}: {angles:?}");
    }
}
