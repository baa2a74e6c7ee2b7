//! The working proxy of a large mesh: a simplified copy on which the spectral embedding, the
//! skeleton and the bone heat are computed, and the maps that carry the results back.
//!
//! The GPS embedding, the segmentation and the joints describe a body's coarse shape; the bone
//! heat's weights are smooth functions of it. Neither needs a million vertices, and every stage
//! of the rig costs at least linear time in them. So a cleaned mesh with more than
//! [`ProxyParams::min_vertices`] vertices is simplified to about [`ProxyParams::vertices`] by
//! meshoptimizer's edge collapse (quadric error, topology kept, `Regularize` for even triangles:
//! the cotangent Laplacian of slivers is badly conditioned), the rig is made on that copy, and:
//!
//! - joints are points in space: they need no map;
//! - per-vertex labels go to each full vertex from its *seed*: the nearest kept vertex in edge
//!   hops on the full mesh (a breadth-first search from every kept vertex at once, so a label
//!   never crosses to a part of the body that only touches in space);
//! - weights are interpolated at each full vertex's closest point on the proxy triangles around
//!   its seed (two rings), then cut to the influence limit and renormalised.
//!
//! meshoptimizer keeps a subset of the vertices (its output indexes the input's vertex buffer),
//! so a kept vertex gets its own proxy weights exactly. Simplification stops early when the
//! next collapse would move the surface by more than [`ProxyParams::max_error`] of the mesh's
//! extent; the proxy then has more vertices than asked for.
//!
//! Shapes: `seed` is #V (full cleaned vertices) → proxy vertex, `u32::MAX` where a full
//! component has no kept vertex (meshoptimizer removed it); those vertices take the weights of
//! the nearest proxy vertex in space.

use super::clean::{simplified, Cleaned};
use crate::geometry::{closest_on_triangle, VertexFaces};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// When and how far to simplify.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ProxyParams {
    /// Vertices the proxy aims for.
    pub vertices: usize,
    /// Meshes with at most this many cleaned vertices are rigged as they are.
    pub min_vertices: usize,
    /// Largest surface deviation a collapse may cause, relative to the mesh's extent.
    pub max_error: f32,
}

impl Default for ProxyParams {
    fn default() -> Self {
        ProxyParams {
            vertices: DEFAULT_VERTICES,
            min_vertices: 2 * DEFAULT_VERTICES,
            max_error: 0.01,
        }
    }
}

impl ProxyParams {
    /// Whether a cleaned mesh of `n` vertices gets a proxy.
    pub fn applies(&self, n: usize) -> bool {
        n > self.min_vertices.max(self.vertices)
    }

    /// A proxy of `vertices` vertices for meshes of more than twice that.
    pub fn with_vertices(vertices: usize) -> ProxyParams {
        ProxyParams {
            vertices,
            min_vertices: 2 * vertices,
            ..Default::default()
        }
    }
}

/// The default proxy size.
pub const DEFAULT_VERTICES: usize = 25_000;

/// The smallest proxy size `--proxy` accepts (besides 0, off): fewer vertices cannot carry the
/// body's limbs through the segmentation.
pub const MIN_VERTICES: usize = 1_000;

/// A simplified copy of a cleaned mesh and the map from the full mesh onto it.
#[derive(Clone, Debug)]
pub struct Proxy {
    /// The proxy, cleaned (its own components, largest first).
    pub cleaned: Cleaned,
    /// #V(full): the proxy vertex each full vertex takes its labels from (see the module docs).
    pub seed: Vec<u32>,
    /// #V(proxy): the full vertex each proxy vertex is (they share the position).
    pub full_vertex: Vec<u32>,
    /// The proxy component the rig is made on: the one most of the full main body's vertices
    /// are seeded in (simplification can change which component is the largest).
    pub body_component: u32,
    /// Figures for the report.
    pub report: ProxyReport,
}

/// What the simplification did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ProxyReport {
    /// Vertices of the full cleaned mesh.
    pub full_vertices: usize,
    /// Triangles of the full cleaned mesh.
    pub full_triangles: usize,
    /// Vertices of the proxy.
    pub vertices: usize,
    /// Triangles of the proxy.
    pub triangles: usize,
    /// meshoptimizer's error estimate: the largest surface deviation, relative to the extent.
    pub relative_error: f32,
    /// Full vertices whose component lost every vertex (weights from the nearest proxy vertex).
    pub unseeded_vertices: usize,
    /// Seconds to simplify, clean the copy and find the seeds.
    pub seconds: f64,
}

/// The proxy of the cleaned mesh `full`, or `None` when `full` is small enough to rig as it
/// is ([`ProxyParams::applies`]), or the simplification could not remove a fifth of its
/// vertices, or it left the body fewer than [`MIN_VERTICES`] / 2 vertices.
pub fn build(full: &Cleaned, p: &ProxyParams) -> Option<Proxy> {
    let n = full.positions.len();
    if !p.applies(n) {
        return None;
    }
    let t = Instant::now();
    let indices: Vec<u32> = full.triangles.iter().flatten().copied().collect();
    let adapter =
        meshopt::VertexDataAdapter::new(bytemuck::cast_slice(&full.positions), 12, 0).ok()?;
    let mut error = 0f32;
    // meshoptimizer counts indices; a closed surface has about two triangles per vertex.
    let target = (2 * p.vertices * 3).min(indices.len());
    let kept_indices = meshopt::simplify(
        &indices,
        &adapter,
        target,
        p.max_error,
        meshopt::SimplifyOptions::Regularize,
        Some(&mut error),
    );
    let mut local = vec![u32::MAX; n];
    let mut kept: Vec<u32> = Vec::new();
    for &i in &kept_indices {
        if local[i as usize] == u32::MAX {
            local[i as usize] = kept.len() as u32;
            kept.push(i);
        }
    }
    if kept.len() * 5 > n * 4 || kept_indices.is_empty() {
        return None;
    }
    let cleaned = simplified(
        kept.iter().map(|&v| full.positions[v as usize]).collect(),
        kept_indices
            .chunks_exact(3)
            .map(|t| {
                [
                    local[t[0] as usize],
                    local[t[1] as usize],
                    local[t[2] as usize],
                ]
            })
            .collect(),
        kept.iter().map(|&v| full.origins[v as usize]).collect(),
    );
    // Full vertex → proxy vertex for the kept ones, then outwards along the full mesh's edges.
    let mut seed = vec![u32::MAX; n];
    let mut frontier: Vec<u32> = Vec::with_capacity(kept.len());
    for (k, &v) in kept.iter().enumerate() {
        let c = cleaned.raw_to_clean[k];
        if c != u32::MAX {
            seed[v as usize] = c;
            frontier.push(v);
        }
    }
    let vf = VertexFaces::build(n, &full.triangles);
    let mut next = Vec::new();
    while !frontier.is_empty() {
        // Level by level; within a level the first frontier vertex to reach a vertex wins,
        // in the order meshoptimizer (deterministically) listed the kept vertices.
        for &v in &frontier {
            let s = seed[v as usize];
            for &f in vf.of(v) {
                for &u in &full.triangles[f as usize] {
                    if seed[u as usize] == u32::MAX {
                        seed[u as usize] = s;
                        next.push(u);
                    }
                }
            }
        }
        std::mem::swap(&mut frontier, &mut next);
        next.clear();
    }
    let unseeded_vertices = seed.iter().filter(|&&s| s == u32::MAX).count();
    let mut full_vertex = vec![u32::MAX; cleaned.positions.len()];
    for (k, &v) in kept.iter().enumerate() {
        let c = cleaned.raw_to_clean[k];
        if c != u32::MAX {
            full_vertex[c as usize] = v;
        }
    }
    // The body: the proxy component holding the seeds of most of the full main body (lowest id
    // on ties); it must keep enough vertices to rig.
    let mut votes = vec![
        0usize;
        cleaned
            .component
            .iter()
            .max()
            .map_or(0, |&c| c as usize + 1)
    ];
    for (v, &s) in seed.iter().enumerate() {
        if full.component[v] == 0 && s != u32::MAX {
            votes[cleaned.component[s as usize] as usize] += 1;
        }
    }
    let body_component = (0..votes.len()).max_by_key(|&c| (votes[c], usize::MAX - c))? as u32;
    let body_vertices = cleaned
        .component
        .iter()
        .filter(|&&c| c == body_component)
        .count();
    if body_vertices < MIN_VERTICES / 2 {
        return None;
    }
    let report = ProxyReport {
        full_vertices: n,
        full_triangles: full.triangles.len(),
        vertices: cleaned.positions.len(),
        triangles: cleaned.triangles.len(),
        relative_error: error,
        unseeded_vertices,
        seconds: t.elapsed().as_secs_f64(),
    };
    Some(Proxy {
        cleaned,
        seed,
        full_vertex,
        body_component,
        report,
    })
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
        let (lo, hi) = super::bounding_box(points);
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

impl Proxy {
    /// Per full vertex: the label of its seed (`labels` is per proxy vertex); `missing` where
    /// the vertex has none.
    pub fn labels<T: Copy + Send + Sync>(&self, labels: &[T], missing: T) -> Vec<T> {
        self.seed
            .par_iter()
            .map(|&s| {
                if s == u32::MAX {
                    missing
                } else {
                    labels[s as usize]
                }
            })
            .collect()
    }

    /// Weights per full vertex of `full` from weights per proxy vertex (see the module docs):
    /// at most `max_influences` per vertex, descending, summing to 1. A full vertex at a proxy
    /// vertex gets its weights unchanged. Blending corners with different influences leaves
    /// small tails below the solve's cut (0.025); they are kept: cutting them again moved the
    /// weights away from the full-resolution solve's (armadillo-100k, L1 per vertex to the
    /// full rig 0.0285 kept, 0.0327 cut).
    pub fn weights(
        &self,
        full: &Cleaned,
        weights: &crate::skin::VertexWeights,
        max_influences: usize,
    ) -> crate::skin::VertexWeights {
        let pc = &self.cleaned;
        let vt = VertexFaces::build(pc.positions.len(), &pc.triangles);
        let f64s = |p: [f32; 3]| p.map(f64::from);
        let v3 = |p: [f32; 3]| DVec3::from(f64s(p));
        // Only for vertices of components the simplification removed (eyelashes, scan dust).
        let grid = (self.report.unseeded_vertices > 0 && !pc.positions.is_empty())
            .then(|| Grid::new(&pc.positions));
        let nearest_vertex = |p: [f64; 3]| grid.as_ref().map_or(0, |g| g.nearest(p));
        full.positions
            .par_iter()
            .zip(&self.seed)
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
                crate::skin::normalised(&acc)
            })
            .collect()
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
