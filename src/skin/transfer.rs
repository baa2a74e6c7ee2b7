//! Skinning weights carried from the working proxy of a large mesh back to every vertex of the
//! full mesh ([`crate::mesh::proxy`]): interpolated at each vertex's closest point on the proxy
//! triangles around its seed.

use super::VertexWeights;
use crate::geometry::closest_on_triangle;
use crate::mesh::clean::Cleaned;
use crate::mesh::proxy::Proxy;
use crate::mesh::VertexFaces;
use glam::DVec3;
use rayon::prelude::*;

/// Weights per full vertex of `full` from weights per proxy vertex of `proxy` (see the
/// module docs of [`crate::mesh::proxy`]):
/// at most `max_influences` per vertex, descending, summing to 1. A full vertex at a proxy
/// vertex gets its weights unchanged. Blending corners with different influences leaves
/// small tails below the solve's cut (0.025); they are kept: cutting them again moved the
/// weights away from the full-resolution solve's (armadillo-100k, L1 per vertex to the
/// full rig 0.0285 kept, 0.0327 cut).
pub fn weights(
    proxy: &Proxy,
    full: &Cleaned,
    weights: &VertexWeights,
    max_influences: usize,
) -> VertexWeights {
    let pc = &proxy.cleaned;
    let vt = VertexFaces::build(pc.positions.len(), &pc.triangles);
    let f64s = |p: [f32; 3]| p.map(f64::from);
    let v3 = |p: [f32; 3]| DVec3::from(f64s(p));
    // Only for vertices of components the simplification removed (eyelashes, scan dust).
    let grid = (proxy.report.unseeded_vertices > 0 && !pc.positions.is_empty())
        .then(|| crate::geometry::NearestGrid::new(&pc.positions));
    let nearest_vertex = |p: [f64; 3]| grid.as_ref().map_or(0, |g| g.nearest(p));
    full.positions
        .par_iter()
        .zip(&proxy.seed)
        .map(|(&pv, &s)| {
            let p = f64s(pv);
            let s = if s == u32::MAX {
                return weights[nearest_vertex(p)].clone();
            } else {
                s
            };
            // The closest point on the triangles at the seed; where it falls on the ring's
            // outer edges (the seed's own coordinate 0), on those within two rings.
            let closest = |cand: &[u32]| {
                let mut best = (f64::INFINITY, 0u32, [1.0, 0.0, 0.0]);
                for &f in cand {
                    let t = pc.triangles[f as usize];
                    let (q, bary) = closest_on_triangle(
                        DVec3::from(p),
                        v3(pc.positions[t[0] as usize]),
                        v3(pc.positions[t[1] as usize]),
                        v3(pc.positions[t[2] as usize]),
                    );
                    let d = (DVec3::from(p) - q).length_squared();
                    if d < best.0 {
                        best = (d, f, bary);
                    }
                }
                best
            };
            let mut best = closest(vt.of(s));
            let at_seed = |b: &(f64, u32, [f64; 3])| {
                let t = pc.triangles[b.1 as usize];
                (0..3).any(|k| t[k] == s && b.2[k] > 0.0)
            };
            if best.0 > 0.0 && !at_seed(&best) {
                let mut ring: Vec<u32> = Vec::with_capacity(64);
                for &f in vt.of(s) {
                    for &c in &pc.triangles[f as usize] {
                        ring.extend_from_slice(vt.of(c));
                    }
                }
                ring.sort_unstable();
                ring.dedup();
                best = closest(&ring);
            }
            if best.0 == f64::INFINITY {
                return weights[s as usize].clone();
            }
            let t = pc.triangles[best.1 as usize];
            if let Some(k) = (0..3).find(|&k| best.2[k] == 1.0) {
                // At a proxy vertex (a kept vertex among them): its weights as they are.
                return weights[t[k] as usize].clone();
            }
            let mut acc: Vec<(u32, f64)> = Vec::with_capacity(12);
            for k in 0..3 {
                if best.2[k] <= 0.0 {
                    continue;
                }
                for &(j, w) in &weights[t[k] as usize] {
                    match acc.iter_mut().find(|e| e.0 == j) {
                        Some(e) => e.1 += best.2[k] * f64::from(w),
                        None => acc.push((j, best.2[k] * f64::from(w))),
                    }
                }
            }
            acc.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            acc.truncate(max_influences.max(1));
            acc.retain(|e| e.1 > 0.0);
            if acc.is_empty() {
                return weights[t[0] as usize].clone();
            }
            super::normalised(&acc)
        })
        .collect()
}
