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
//!   its seed (two rings), then cut to the influence limit and renormalised
//!   ([`crate::skin::transfer`]).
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
use super::VertexFaces;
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
    let seed = seeds(full, &kept, &cleaned);
    let unseeded_vertices = seed.iter().filter(|&&s| s == u32::MAX).count();
    let mut full_vertex = vec![u32::MAX; cleaned.positions.len()];
    for (k, &v) in kept.iter().enumerate() {
        let c = cleaned.raw_to_clean[k];
        if c != u32::MAX {
            full_vertex[c as usize] = v;
        }
    }
    let (body_component, body_vertices) = body_component(full, &cleaned, &seed)?;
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

/// Full vertex → proxy vertex: each kept vertex its own, then outwards along the full mesh's
/// edges (multi-source breadth-first search); `u32::MAX` where a component kept no vertex.
fn seeds(full: &Cleaned, kept: &[u32], cleaned: &Cleaned) -> Vec<u32> {
    let n = full.positions.len();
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
    seed
}

/// The body: the proxy component holding the seeds of most of the full main body (lowest id on
/// ties), and its vertex count; `None` when the proxy has no component.
fn body_component(full: &Cleaned, cleaned: &Cleaned, seed: &[u32]) -> Option<(u32, usize)> {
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
    Some((body_component, body_vertices))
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
}
