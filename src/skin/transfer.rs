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
        .then(|| Grid::new(&pc.positions));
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

/// Points bucketed in a uniform grid (cells of the largest extent / ∛n), for nearest-point
/// queries.
struct Grid<'a> {
    points: &'a [[f32; 3]],
    lo: [f64; 3],
    cell: f64,
    dims: [i64; 3],
    cells: rustc_hash::FxHashMap<[i64; 3], Vec<u32>>,
}

impl<'a> Grid<'a> {
    /// `points` must not be empty.
    fn new(points: &'a [[f32; 3]]) -> Grid<'a> {
        let (lo, hi) = crate::mesh::bounding_box(points);
        let (lo, hi) = (lo.map(f64::from), hi.map(f64::from));
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max).max(1e-30);
        let cell = extent / (points.len() as f64).cbrt().max(1.0);
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / cell) as i64 + 1);
        let mut g = Grid {
            points,
            lo,
            cell,
            dims,
            cells: Default::default(),
        };
        for (i, p) in points.iter().enumerate() {
            let c = g.cell_of(p.map(f64::from));
            g.cells.entry(c).or_default().push(i as u32);
        }
        g
    }

    fn cell_of(&self, p: [f64; 3]) -> [i64; 3] {
        [0, 1, 2]
            .map(|k| (((p[k] - self.lo[k]) / self.cell).floor() as i64).clamp(0, self.dims[k] - 1))
    }

    /// The index of the point nearest to `p` (lowest index on ties): shells of cells around
    /// `p`'s until the next shell is farther than the best point found.
    fn nearest(&self, p: [f64; 3]) -> usize {
        let c = self.cell_of(p);
        let mut best = (f64::INFINITY, 0usize);
        let reach = self.dims.iter().copied().max().unwrap_or(1);
        for r in 0..=reach {
            // Every point in shell r or beyond is at least (r - 1) cells away.
            if best.0.is_finite() && ((r - 1).max(0) as f64 * self.cell).powi(2) > best.0 {
                break;
            }
            // The shell's cells only: all of z on its x and y faces, z = ±r inside them.
            for dx in -r..=r {
                for dy in -r..=r {
                    let side = dx.abs() == r || dy.abs() == r;
                    let zs: Vec<i64> = if side {
                        (-r..=r).collect()
                    } else if r > 0 {
                        vec![-r, r]
                    } else {
                        vec![0]
                    };
                    for dz in zs {
                        let Some(list) = self.cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                            continue;
                        };
                        for &i in list {
                            let q = self.points[i as usize];
                            let d: f64 = (0..3).map(|k| (p[k] - f64::from(q[k])).powi(2)).sum();
                            if d < best.0 || (d == best.0 && (i as usize) < best.1) {
                                best = (d, i as usize);
                            }
                        }
                    }
                }
            }
        }
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_finds_the_nearest_point() {
        let mut rng = 12345u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 11) as f64 / (1u64 << 53) as f64) as f32
        };
        let pts: Vec<[f32; 3]> = (0..500)
            .map(|_| [next(), 2.0 * next(), 0.5 * next()])
            .collect();
        let g = Grid::new(&pts);
        for _ in 0..200 {
            let p = [3.0 * next() - 1.0, 3.0 * next() - 0.5, next() - 0.25].map(f64::from);
            let d = |i: usize| {
                (0..3)
                    .map(|k| (p[k] - f64::from(pts[i][k])).powi(2))
                    .sum::<f64>()
            };
            let brute = (0..pts.len())
                .min_by(|&i, &j| d(i).total_cmp(&d(j)))
                .unwrap();
            assert_eq!(d(g.nearest(p)), d(brute), "query {p:?}");
        }
    }
}
