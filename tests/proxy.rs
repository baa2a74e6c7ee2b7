//! The working proxy (issue 6): a large mesh rigged on a simplified copy keeps the full rig's
//! joints and weights closely, every full vertex gets weights, a kept vertex gets its proxy
//! vertex's weights exactly, and small meshes or `proxy: None` are rigged as they are.

use crate::support::{data, report};
use autorig::mesh::proxy::ProxyParams;
use autorig::skin::SkinParams;
use autorig::Mesh;
use autorig::{rig, RigParams};

fn bbox_diag(p: &[[f32; 3]]) -> f32 {
    let (lo, hi) = autorig::mesh::bounding_box(p);
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt()
}

#[test]
fn a_proxy_rig_stays_close_to_the_full_rig() {
    let path = data("makehuman-base.obj");
    let mesh = Mesh::load(&path).unwrap();
    let mut full = rig(
        &mesh,
        &RigParams {
            proxy: None,
            skin: None,
            ..Default::default()
        },
        None,
        &(),
    )
    .unwrap();
    assert!(full.proxy.is_none() && full.report.proxy.is_none());
    let mut small = rig(
        &mesh,
        &RigParams {
            proxy: Some(ProxyParams::with_vertices(8000)),
            skin: None,
            ..Default::default()
        },
        None,
        &(),
    )
    .unwrap();
    let pr = small
        .report
        .proxy
        .clone()
        .expect("19k vertices > 2 x 8000: a proxy");
    assert!(
        (7000..=9500).contains(&pr.vertices),
        "proxy of {} vertices",
        pr.vertices
    );
    assert_eq!(pr.full_vertices, full.cleaned.positions.len());
    // The body's 154 components include eyelashes and teeth of a few vertices each, some of
    // which the simplification removes: their vertices take the nearest proxy vertex's weights.
    assert!(
        pr.unseeded_vertices * 100 <= pr.full_vertices,
        "{} unseeded",
        pr.unseeded_vertices
    );
    assert_eq!(small.segment.len(), full.segment.len());
    let diag = bbox_diag(&full.cleaned.positions);
    let mut worst = 0f32;
    for (a, b) in full.skeleton.joints.iter().zip(&small.skeleton.joints) {
        assert_eq!(a.name, b.name);
        let d = (0..3)
            .map(|k| (a.position[k] - b.position[k]).powi(2))
            .sum::<f32>()
            .sqrt();
        worst = worst.max(d / diag);
    }
    let p = SkinParams::default();
    let wf = full.skin(&p, None).unwrap().weights.clone();
    let s = small.skin(&p, None).unwrap().clone();
    let ws = s.weights;
    assert_eq!(ws.len(), wf.len());
    assert_eq!(s.report.proxy_vertices, Some(pr.vertices));
    let nj = full.skeleton.joints.len();
    let dense = |l: &[(u32, f32)]| {
        let mut d = vec![0f64; nj];
        for &(j, w) in l {
            d[j as usize] += f64::from(w);
        }
        d
    };
    let mut l1 = 0f64;
    for (v, (a, b)) in wf.iter().zip(&ws).enumerate() {
        let sum: f64 = b.iter().map(|e| f64::from(e.1)).sum();
        assert!((sum - 1.0).abs() <= 1e-6, "vertex {v}: {b:?}");
        assert!(!b.is_empty() && b.len() <= p.max_influences);
        assert!(b.windows(2).all(|w| w[0].1 >= w[1].1), "vertex {v}: {b:?}");
        let (da, db) = (dense(a), dense(b));
        l1 += da.iter().zip(&db).map(|(x, y)| (x - y).abs()).sum::<f64>();
    }
    l1 /= wf.len() as f64;
    report(&format!(
        "proxy: MakeHuman body {} -> {} vertices ({} in removed components; error {:.1e}, {:.2} s); joints within {worst:.4} of the diagonal of the full rig's; weights L1 {l1:.4} per vertex",
        pr.full_vertices, pr.vertices, pr.unseeded_vertices, pr.relative_error, pr.seconds
    ));
    assert!(worst <= 0.02, "a joint moved {worst} of the diagonal");
    assert!(l1 <= 0.1, "weights L1 {l1} per vertex from the full rig's");
}

#[test]
fn a_kept_vertex_gets_its_proxy_vertex_weights() {
    let path = data("makehuman-base.obj");
    let mesh = Mesh::load(&path).unwrap();
    let cleaned = autorig::mesh::clean::clean(&mesh);
    let px = autorig::mesh::proxy::build(&cleaned, &ProxyParams::with_vertices(4000)).unwrap();
    // Weights that name each proxy vertex (two influences, as a solve leaves them): a kept
    // vertex must get exactly its own, bit for bit.
    let own: autorig::skin::VertexWeights = (0..px.cleaned.positions.len() as u32)
        .map(|v| vec![(v, 0.7), (v + 1_000_000, 0.3)])
        .collect();
    let w = autorig::skin::transfer::weights(&px, &cleaned, &own, 4);
    // Proxy vertex k is the full vertex at the same position (cleaned positions are distinct).
    let at: std::collections::HashMap<[u32; 3], usize> = cleaned
        .positions
        .iter()
        .enumerate()
        .map(|(v, p)| (p.map(f32::to_bits), v))
        .collect();
    for (k, p) in px.cleaned.positions.iter().enumerate() {
        let v = at[&p.map(f32::to_bits)];
        assert_eq!(px.seed[v], k as u32, "kept vertex {v}");
        assert_eq!(w[v], own[k], "kept vertex {v}");
    }
    // Below the threshold there is no proxy.
    assert!(autorig::mesh::proxy::build(&cleaned, &ProxyParams::with_vertices(10_000)).is_none());
}

/// The body the proxy rigs is the one the full mesh would: the proxy component holding the
/// seeds of the full mesh's largest component, even where simplification makes another
/// component the proxy's largest (a smooth sphere larger than the body loses more vertices).
#[test]
fn the_proxy_rigs_the_full_mesh_s_main_body() {
    let body = Mesh::load(data("makehuman-base.obj")).unwrap();
    let cb = autorig::mesh::clean::clean(&body);
    let (sp, sf) = autorig::testing::icosphere(3);
    let (sp, sf) = autorig::mesh::refine::refine_to(&sp, &sf, 25_000);
    let mut mesh = body.clone();
    let off = mesh.positions.len() as u32;
    mesh.positions.extend(
        sp.iter()
            .map(|p| [p[0] * 3.0 + 20.0, p[1] * 3.0, p[2] * 3.0]),
    );
    mesh.triangles.extend(sf.iter().map(|t| t.map(|i| i + off)));
    mesh.origins
        .extend((0..sp.len() as u32).map(|index| autorig::mesh::VertexOrigin { part: 0, index }));
    mesh.triangle_groups.clear();
    let full = autorig::mesh::clean::clean(&mesh);
    // The sphere is the full mesh's component 0.
    assert_eq!(full.component[off as usize], 0);
    assert!(cb.positions.len() < sp.len());
    let px = autorig::mesh::proxy::build(&full, &ProxyParams::with_vertices(12_000)).unwrap();
    let c = px.body_component;
    let mut n = 0;
    for (k, &pc) in px.cleaned.component.iter().enumerate() {
        if pc == c {
            let v = px.full_vertex[k] as usize;
            assert_eq!(
                full.component[v], 0,
                "proxy vertex {k} of the body is not the sphere's"
            );
            n += 1;
        }
    }
    report(&format!(
        "proxy body: component {c} of the proxy ({n} vertices), the full mesh's largest (the sphere, {} vertices)",
        sp.len()
    ));
}

#[test]
fn a_tiny_proxy_is_refused() {
    let m = data("CesiumMan.glb");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.glb");
    let (code, _, err) = crate::support::autorig(&[
        "--backend",
        "cpu",
        "rig",
        m.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--proxy",
        "20",
    ]);
    let lines = crate::support::our_lines(&err);
    assert_eq!(code, 2, "{err}");
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains("--proxy 20"), "{err}");
    assert!(!out.exists());
}
