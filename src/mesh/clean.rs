//! Cleaning: weld, drop degenerate/duplicate faces and unreferenced vertices, find components,
//! count boundary and non-manifold edges. The input mesh is never modified.
//!
//! - **Weld**: vertices with bit-identical positions (after +0/−0 folding) become one. glTF and
//!   STL split vertices at every seam or facet; welding restores the surface's connectivity.
//! - **Degenerate faces**: a face with a repeated vertex (after welding), or with zero area —
//!   `|e1 × e2| ≤ 1e-12 · max|e|²` in f64, i.e. collinear corners up to rounding — is dropped.
//!   Near-degenerate faces are kept; the Laplacian handles them (see `geometry::laplacian`).
//! - **Duplicate faces**: faces over the same three vertices (either winding) are kept once.
//! - **Winding**: faces are oriented consistently across every manifold edge (an edge of exactly
//!   two faces, which must run it in opposite directions), patch by patch; a closed patch that
//!   encloses a volume (|signed volume| > 0.01·area^1.5 about its centroid) is then turned
//!   outward; an open or flat one keeps the winding most of its faces had in the file (an open
//!   patch's volume sign says nothing: a mouth cavity's correct normals face its concave side). Inconsistent winding and inside-out scans otherwise change the normals
//!   (NCV), the inside tests and the visibility rays, and so the rig. Non-orientable patches
//!   keep the first orientation reached and are counted.
//! - **Components**: connected through shared vertices; numbered by decreasing vertex count.

use super::{Mesh, VertexOrigin};
use crate::union_find::UnionFind;
use rayon::prelude::*;
use rustc_hash::FxHashMap as HashMap;

/// Counts of what cleaning found and did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CleanReport {
    /// Vertices in the loaded mesh.
    pub vertices_in: usize,
    /// Triangles in the loaded mesh.
    pub triangles_in: usize,
    /// Vertices removed by welding (loaded vertices minus distinct positions).
    pub welded: usize,
    /// Faces dropped as degenerate (repeated vertex or zero area).
    pub degenerate_faces: usize,
    /// Faces dropped as duplicates of an earlier face.
    pub duplicate_faces: usize,
    /// Distinct vertices dropped because no kept face uses them.
    pub unreferenced_vertices: usize,
    /// Faces whose winding was reversed to agree with their neighbours (or to face outward).
    pub reoriented_faces: usize,
    /// Patches enclosing a volume that were inside out as a whole (all their faces reversed).
    pub inverted_patches: usize,
    /// Manifold edges whose two faces could not be made to agree (non-orientable surface).
    pub orientation_conflicts: usize,
    /// Vertices after cleaning.
    pub vertices: usize,
    /// Triangles after cleaning.
    pub triangles: usize,
    /// Topology of the loaded mesh, before cleaning (as the file has it).
    pub before: Topology,
    /// Topology after cleaning.
    pub after: Topology,
}

impl CleanReport {
    /// What cleaning changed, as short phrases for a summary line (empty when nothing).
    pub fn repairs(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut say = |n: usize, what: &str| {
            if n > 0 {
                out.push(format!("{n} {what}"));
            }
        };
        say(self.welded, "duplicate vertices welded");
        say(self.degenerate_faces, "degenerate faces dropped");
        say(self.duplicate_faces, "duplicate faces dropped");
        say(self.unreferenced_vertices, "unused vertices dropped");
        say(self.reoriented_faces, "faces re-wound");
        say(self.inverted_patches, "inside-out patches turned outward");
        say(
            self.orientation_conflicts,
            "non-orientable edges left as they are",
        );
        out
    }
}

/// Edge, vertex and component counts of a triangle list.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Topology {
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges with one incident face.
    pub boundary_edges: usize,
    /// Edges with three or more incident faces.
    pub non_manifold_edges: usize,
    /// Vertices whose incident faces form more than one fan (bow-ties, pinched cones).
    pub non_manifold_vertices: usize,
    /// Connected components through shared vertices (what later stages treat as one body).
    pub components: usize,
    /// Connected components of faces through shared edges (a non-manifold vertex joining two
    /// surfaces counts them as two here).
    pub edge_components: usize,
    /// Vertex count of each component, largest first (at most 16 listed).
    pub largest_components: Vec<usize>,
}

impl Topology {
    /// Counts the topology of `n` vertices and #F × 3 `triangles` (edges from a vertex to itself
    /// are ignored; unreferenced vertices are not components).
    pub fn of(n: usize, triangles: &[[u32; 3]]) -> Topology {
        Topology::of_sorted(n, triangles, &sorted_edges(triangles))
    }

    /// [`Topology::of`] given the triangles' [`sorted_edges`].
    fn of_sorted(n: usize, triangles: &[[u32; 3]], sorted: &[(u64, u32)]) -> Topology {
        let (edges, boundary_edges, non_manifold_edges) = count_runs(sorted);
        let edge_components = edge_components_of(triangles.len(), sorted);
        let (component, sizes) = components(n, triangles);
        let mut used = vec![false; n];
        for t in triangles {
            for &i in t {
                used[i as usize] = true;
            }
        }
        let mut counted = vec![false; sizes.len()];
        for (v, &c) in component.iter().enumerate() {
            if used[v] {
                counted[c as usize] = true;
            }
        }
        let sizes: Vec<usize> = sizes
            .into_iter()
            .zip(counted)
            .filter_map(|(s, c)| c.then_some(s))
            .collect();
        Topology {
            edges,
            boundary_edges,
            non_manifold_edges,
            non_manifold_vertices: non_manifold_vertices(n, triangles),
            components: sizes.len(),
            edge_components,
            largest_components: sizes.into_iter().take(16).collect(),
        }
    }
}

/// A cleaned mesh and the maps between it and the loaded one.
#[derive(Clone, Debug)]
pub struct Cleaned {
    /// #V × 3 positions.
    pub positions: Vec<[f32; 3]>,
    /// #F × 3 vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// For every loaded vertex, its cleaned vertex, or `u32::MAX` if it was dropped.
    pub raw_to_clean: Vec<u32>,
    /// For every cleaned vertex, the source location of the first loaded vertex welded into it.
    pub origins: Vec<VertexOrigin>,
    /// For every cleaned triangle, the loaded triangle it came from.
    pub triangle_source: Vec<u32>,
    /// #V component id per vertex (0 = the largest component).
    pub component: Vec<u32>,
    /// What was found and done.
    pub report: CleanReport,
}

/// Cleans `mesh` (see the module docs for what that means).
pub fn clean(mesh: &Mesh) -> Cleaned {
    let nv_in = mesh.positions.len();
    let mut before_edges = sorted_edges(&mesh.triangles);
    let before = Topology::of_sorted(nv_in, &mesh.triangles, &before_edges);
    // Weld by exact position.
    let mut first: HashMap<[u32; 3], u32> =
        HashMap::with_capacity_and_hasher(nv_in, Default::default());
    let mut weld_of = Vec::with_capacity(nv_in);
    let mut welded_pos: Vec<[f32; 3]> = Vec::with_capacity(nv_in);
    let mut welded_origin: Vec<VertexOrigin> = Vec::with_capacity(nv_in);
    for (i, p) in mesh.positions.iter().enumerate() {
        let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
        let next = welded_pos.len() as u32;
        let w = *first.entry(key).or_insert(next);
        if w == next {
            welded_pos.push(*p);
            welded_origin.push(mesh.origins[i]);
        }
        weld_of.push(w);
    }
    drop(first);
    if welded_pos.len() < nv_in {
        // Cleaning changes the triangles: the loaded ones' edges are not needed again.
        before_edges = Vec::new();
    }

    // Drop degenerate and duplicate faces.
    let mut report = CleanReport {
        vertices_in: nv_in,
        triangles_in: mesh.triangles.len(),
        welded: nv_in - welded_pos.len(),
        before,
        ..Default::default()
    };
    let welded_tris: Vec<[u32; 3]> = mesh
        .triangles
        .par_iter()
        .map(|t| t.map(|i| weld_of[i as usize]))
        .collect();
    let degenerate: Vec<bool> = welded_tris
        .par_iter()
        .map(|&t| t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || zero_area(&welded_pos, t))
        .collect();
    let (mut triangles, triangle_source) = keep_faces(&welded_tris, &degenerate, &mut report);
    drop(welded_tris);

    // Drop unreferenced vertices, keeping order.
    let new_index = renumber(welded_pos.len(), &mut triangles);
    let (positions, origins) = compact(&new_index, &welded_pos, &welded_origin);
    report.unreferenced_vertices = welded_pos.len() - positions.len();
    let raw_to_clean = weld_of.iter().map(|&w| new_index[w as usize]).collect();
    // Cleaning that changed nothing leaves the triangles as loaded: orient from their sorted
    // edges instead of sorting them again.
    let unchanged = report.welded == 0
        && report.degenerate_faces == 0
        && report.duplicate_faces == 0
        && report.unreferenced_vertices == 0;
    if !unchanged {
        before_edges = Vec::new();
    }
    let half = if unchanged {
        directed(&triangles, before_edges)
    } else {
        half_edges(&triangles)
    };
    let o = orient_half_edges(&positions, &mut triangles, half);
    report.reoriented_faces = o.reoriented;
    report.inverted_patches = o.inverted_patches;
    report.orientation_conflicts = o.conflicts;

    // Cleaning that changed nothing leaves the topology as it was.
    report.after = if unchanged {
        report.before.clone()
    } else {
        Topology::of(positions.len(), &triangles)
    };
    let (component, _) = components(positions.len(), &triangles);
    report.vertices = positions.len();
    report.triangles = triangles.len();
    Cleaned {
        positions,
        triangles,
        raw_to_clean,
        origins,
        triangle_source,
        component,
        report,
    }
}

/// A simplification of a cleaned mesh, as a [`Cleaned`] (`origins`: per vertex of
/// `positions`): vertices are distinct and faces consistently wound already, so only faces that
/// became degenerate or duplicate are dropped (then unreferenced vertices) and components
/// found; nothing is welded or re-wound, and the report's topology is left empty. The maps are
/// to the given lists.
pub fn simplified(
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    origins: Vec<VertexOrigin>,
) -> Cleaned {
    let nv_in = positions.len();
    let mut report = CleanReport {
        vertices_in: nv_in,
        triangles_in: triangles.len(),
        ..Default::default()
    };
    let degenerate: Vec<bool> = triangles
        .par_iter()
        .map(|&t| t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || zero_area(&positions, t))
        .collect();
    let (mut kept, triangle_source) = keep_faces(&triangles, &degenerate, &mut report);
    let new_index = renumber(nv_in, &mut kept);
    let (out_positions, out_origins) = compact(&new_index, &positions, &origins);
    report.unreferenced_vertices = nv_in - out_positions.len();
    let (component, _) = components(out_positions.len(), &kept);
    report.vertices = out_positions.len();
    report.triangles = kept.len();
    Cleaned {
        positions: out_positions,
        triangles: kept,
        raw_to_clean: new_index,
        origins: out_origins,
        triangle_source,
        component,
        report,
    }
}

/// The faces of `tris` that are neither `degenerate` nor a repeat of an earlier face over the
/// same three vertices (either winding), with the index of each in `tris`; counts both kinds.
fn keep_faces(
    tris: &[[u32; 3]],
    degenerate: &[bool],
    report: &mut CleanReport,
) -> (Vec<[u32; 3]>, Vec<u32>) {
    let mut seen: HashMap<[u32; 3], ()> =
        HashMap::with_capacity_and_hasher(tris.len(), Default::default());
    let mut kept = Vec::with_capacity(tris.len());
    let mut source = Vec::with_capacity(tris.len());
    for (f, &t) in tris.iter().enumerate() {
        if degenerate[f] {
            report.degenerate_faces += 1;
            continue;
        }
        let mut key = t;
        key.sort_unstable();
        if seen.insert(key, ()).is_some() {
            report.duplicate_faces += 1;
            continue;
        }
        kept.push(t);
        source.push(f as u32);
    }
    (kept, source)
}

/// Renumbers the `n` vertices that `triangles` use, in order, and rewrites `triangles`; the
/// map (#n, `u32::MAX` for an unused vertex).
fn renumber(n: usize, triangles: &mut [[u32; 3]]) -> Vec<u32> {
    let mut new_index = vec![u32::MAX; n];
    for t in triangles.iter() {
        for &i in t {
            new_index[i as usize] = 0;
        }
    }
    let mut next = 0u32;
    for slot in new_index.iter_mut() {
        if *slot == 0 {
            *slot = next;
            next += 1;
        }
    }
    for t in triangles.iter_mut() {
        *t = t.map(|i| new_index[i as usize]);
    }
    new_index
}

/// The positions and origins of the vertices [`renumber`] kept, in their new order.
fn compact(
    new_index: &[u32],
    positions: &[[f32; 3]],
    origins: &[VertexOrigin],
) -> (Vec<[f32; 3]>, Vec<VertexOrigin>) {
    let kept = new_index.iter().filter(|&&k| k != u32::MAX).count();
    let (mut p, mut o) = (Vec::with_capacity(kept), Vec::with_capacity(kept));
    for (v, &k) in new_index.iter().enumerate() {
        if k != u32::MAX {
            p.push(positions[v]);
            o.push(origins[v]);
        }
    }
    (p, o)
}

/// What [`orient`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Orientation {
    /// Faces reversed.
    pub reoriented: usize,
    /// Patches enclosing a volume turned outward as a whole.
    pub inverted_patches: usize,
    /// Manifold edges left inconsistent (non-orientable patches).
    pub conflicts: usize,
}

/// Orients `triangles` consistently (see the module docs): patches are the faces connected
/// through manifold edges; within one, faces are flipped so that every shared edge is run in
/// opposite directions; a closed patch enclosing a volume with negative signed volume is
/// reversed, an open or flat one keeps its majority winding.
pub fn orient(positions: &[[f32; 3]], triangles: &mut [[u32; 3]]) -> Orientation {
    let half = half_edges(triangles);
    orient_half_edges(positions, triangles, half)
}

/// Half-edges keyed by their undirected edge, sorted; `forward` when they run low → high index.
fn half_edges(triangles: &[[u32; 3]]) -> Vec<(u64, u32, bool)> {
    let mut half: Vec<(u64, u32, bool)> = triangles
        .par_iter()
        .enumerate()
        .flat_map_iter(|(f, t)| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b) as u64) << 32 | a.max(b) as u64;
                (key, f as u32, a < b)
            })
        })
        .collect();
    half.par_sort_unstable();
    half
}

/// [`half_edges`] from the [`sorted_edges`] of the same triangles (none degenerate): the same
/// list, without sorting again.
fn directed(triangles: &[[u32; 3]], sorted: Vec<(u64, u32)>) -> Vec<(u64, u32, bool)> {
    sorted
        .into_par_iter()
        .map(|(key, f)| {
            let (lo, hi) = ((key >> 32) as u32, key as u32);
            let t = triangles[f as usize];
            let forward = (0..3).any(|k| t[k] == lo && t[(k + 1) % 3] == hi);
            (key, f, forward)
        })
        .collect()
}

/// [`orient`] given the triangles' [`half_edges`].
fn orient_half_edges(
    positions: &[[f32; 3]],
    triangles: &mut [[u32; 3]],
    half: Vec<(u64, u32, bool)>,
) -> Orientation {
    let nf = triangles.len();
    let (adjacency, open) = FaceAdjacency::new(nf, half);
    let mut out = Orientation::default();
    let mut flip: Vec<Option<bool>> = vec![None; nf];
    let mut queue = Vec::new();
    let mut patch = Vec::new();
    for root in 0..nf {
        if flip[root].is_some() {
            continue;
        }
        let conflicts2 = grow_patch(root, &adjacency, &mut flip, &mut queue, &mut patch);
        out.conflicts += conflicts2 / 2;
        let (reverse_all, encloses) = patch_winding(positions, triangles, &patch, &flip, &open);
        if reverse_all && encloses {
            out.inverted_patches += 1;
        }
        for &f in &patch {
            let r = flip[f as usize] == Some(true);
            if r != reverse_all {
                let t = &mut triangles[f as usize];
                t.swap(1, 2);
                out.reoriented += 1;
            }
        }
    }
    out
}

/// Face adjacency across manifold edges, CSR: face f's neighbours are
/// `adj[start[f]..start[f + 1]]`, each with whether the shared edge runs the same direction in
/// both (then their flip parities differ).
struct FaceAdjacency {
    start: Vec<u32>,
    adj: Vec<(u32, bool)>,
}

impl FaceAdjacency {
    /// The adjacency of `nf` faces from their sorted [`half_edges`], and per face whether it
    /// has an edge that is not shared by exactly two half-edges (a border or non-manifold edge).
    fn new(nf: usize, half: Vec<(u64, u32, bool)>) -> (FaceAdjacency, Vec<bool>) {
        // Face adjacency across manifold edges: (neighbour, same direction ⇒ flip parity differs).
        let mut degree = vec![0u32; nf + 1];
        let mut open = vec![false; nf];
        let mut pairs: Vec<(u32, u32, bool)> = Vec::with_capacity(half.len() / 2);
        let mut i = 0;
        while i < half.len() {
            let mut j = i + 1;
            while j < half.len() && half[j].0 == half[i].0 {
                j += 1;
            }
            if j - i == 2 {
                let ((_, f, df), (_, g, dg)) = (half[i], half[i + 1]);
                if f != g {
                    pairs.push((f, g, df == dg));
                    degree[f as usize] += 1;
                    degree[g as usize] += 1;
                }
            } else {
                for h in &half[i..j] {
                    open[h.1 as usize] = true;
                }
            }
            i = j;
        }
        drop(half);
        let mut start = vec![0u32; nf + 1];
        for f in 0..nf {
            start[f + 1] = start[f] + degree[f];
        }
        let mut fill = start.clone();
        let mut adj = vec![(0u32, false); start[nf] as usize];
        for &(f, g, same) in &pairs {
            adj[fill[f as usize] as usize] = (g, same);
            fill[f as usize] += 1;
            adj[fill[g as usize] as usize] = (f, same);
            fill[g as usize] += 1;
        }
        (FaceAdjacency { start, adj }, open)
    }

    /// Face f's neighbours and whether each shared edge runs the same direction in both.
    fn of(&self, f: u32) -> &[(u32, bool)] {
        &self.adj[self.start[f as usize] as usize..self.start[f as usize + 1] as usize]
    }
}

/// Collects the patch of the unvisited face `root` into `patch` (cleared first; `queue` is
/// scratch), giving each of its faces the flip that agrees with `root` kept as it is. Returns
/// the inconsistent manifold edges counted from both faces (twice each).
fn grow_patch(
    root: usize,
    adjacency: &FaceAdjacency,
    flip: &mut [Option<bool>],
    queue: &mut Vec<u32>,
    patch: &mut Vec<u32>,
) -> usize {
    flip[root] = Some(false);
    queue.clear();
    patch.clear();
    queue.push(root as u32);
    let mut conflicts2 = 0usize; // each conflicting edge is seen from both faces
    while let Some(f) = queue.pop() {
        patch.push(f);
        let ff = flip[f as usize].unwrap();
        for &(g, same) in adjacency.of(f) {
            let want = ff ^ same;
            match flip[g as usize] {
                None => {
                    flip[g as usize] = Some(want);
                    queue.push(g);
                }
                Some(w) if w != want => conflicts2 += 1,
                Some(_) => {}
            }
        }
    }
    conflicts2
}

/// Whether to reverse the whole `patch` as `flip` would orient it, and whether it encloses a
/// volume (closed, none of its faces `open`, with a signed volume that is not negligible): an
/// enclosing patch turns outward, any other keeps its majority winding.
fn patch_winding(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    patch: &[u32],
    flip: &[Option<bool>],
    open: &[bool],
) -> (bool, bool) {
    let flipped = patch
        .iter()
        .filter(|&&f| flip[f as usize] == Some(true))
        .count();
    let closed = patch.iter().all(|&f| !open[f as usize]);
    let (vol, area) = signed_volume_and_area(positions, triangles, patch, flip);
    let encloses = closed && vol.abs() > 0.01 * area.powf(1.5);
    let reverse_all = if encloses {
        vol < 0.0
    } else {
        2 * flipped > patch.len()
    };
    (reverse_all, encloses)
}

/// Signed volume and area of `patch` as `flip` would orient it, about its centroid: outward
/// gives a positive volume for a closed patch; a flat closed one (a two-sided sheet) has none
/// to speak of.
fn signed_volume_and_area(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    patch: &[u32],
    flip: &[Option<bool>],
) -> (f64, f64) {
    let corner = |f: u32, i: usize| positions[triangles[f as usize][i] as usize].map(f64::from);
    let mut centre = [0f64; 3];
    for &f in patch {
        for i in 0..3 {
            let q = corner(f, i);
            for k in 0..3 {
                centre[k] += q[k];
            }
        }
    }
    centre = centre.map(|c| c / (3 * patch.len()) as f64);
    let (mut vol, mut area) = (0f64, 0f64);
    for &f in patch {
        let p = |i: usize| {
            let q = corner(f, i);
            [q[0] - centre[0], q[1] - centre[1], q[2] - centre[2]]
        };
        let (a, b, c) = (p(0), p(1), p(2));
        let cross = |u: [f64; 3], v: [f64; 3]| {
            [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ]
        };
        let bc = cross(b, c);
        let det = a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2];
        vol += if flip[f as usize] == Some(true) {
            -det
        } else {
            det
        } / 6.0;
        let e = cross(
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
        );
        area += (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() / 2.0;
    }
    (vol, area)
}

fn zero_area(p: &[[f32; 3]], t: [u32; 3]) -> bool {
    let v = |i: u32| p[i as usize].map(f64::from);
    let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
    let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let e3 = [c[0] - b[0], c[1] - b[1], c[2] - b[2]];
    let x = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    let n2 = |e: [f64; 3]| e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let lmax = n2(e1).max(n2(e2)).max(n2(e3));
    n2(x).sqrt() <= 1e-12 * lmax
}

/// `(distinct edges, boundary edges, non-manifold edges)` of a triangle list.
pub fn edge_counts(triangles: &[[u32; 3]]) -> (usize, usize, usize) {
    count_runs(&sorted_edges(triangles))
}

/// Every (undirected edge key, face) pair of a triangle list, sorted by key (edges from a
/// vertex to itself skipped).
fn sorted_edges(triangles: &[[u32; 3]]) -> Vec<(u64, u32)> {
    let mut keys: Vec<(u64, u32)> = triangles
        .par_iter()
        .enumerate()
        .flat_map_iter(|(f, t)| {
            [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
                .into_iter()
                .filter(|(a, b)| a != b)
                .map(move |(a, b)| (((a.min(b) as u64) << 32) | a.max(b) as u64, f as u32))
        })
        .collect();
    keys.par_sort_unstable();
    keys
}

fn count_runs(keys: &[(u64, u32)]) -> (usize, usize, usize) {
    let (mut edges, mut boundary, mut non_manifold) = (0, 0, 0);
    let mut i = 0;
    while i < keys.len() {
        let mut j = i + 1;
        while j < keys.len() && keys[j].0 == keys[i].0 {
            j += 1;
        }
        edges += 1;
        match j - i {
            1 => boundary += 1,
            2 => {}
            _ => non_manifold += 1,
        }
        i = j;
    }
    (edges, boundary, non_manifold)
}

/// Component id per vertex (0 = largest) and the component sizes, largest first.
pub fn components(n: usize, triangles: &[[u32; 3]]) -> (Vec<u32>, Vec<usize>) {
    let mut sets = UnionFind::new(n);
    for t in triangles {
        sets.union(t[0], t[1]);
        sets.union(t[1], t[2]);
    }
    let mut root_size: HashMap<u32, usize> = HashMap::default();
    let roots: Vec<u32> = (0..n as u32).map(|v| sets.find(v)).collect();
    for &r in &roots {
        *root_size.entry(r).or_default() += 1;
    }
    let mut order: Vec<(u32, usize)> = root_size.into_iter().collect();
    // Largest first; ties by the lowest root vertex, so the numbering is deterministic.
    order.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut id_of: HashMap<u32, u32> =
        HashMap::with_capacity_and_hasher(order.len(), Default::default());
    for (k, (r, _)) in order.iter().enumerate() {
        id_of.insert(*r, k as u32);
    }
    let ids = roots.iter().map(|r| id_of[r]).collect();
    (ids, order.into_iter().map(|(_, s)| s).collect())
}

/// Vertices whose incident faces split into more than one fan (faces around a vertex are in one
/// fan when they connect through edges at that vertex).
pub fn non_manifold_vertices(n: usize, triangles: &[[u32; 3]]) -> usize {
    let vf = super::VertexFaces::build(n, triangles);
    (0..n)
        .into_par_iter()
        .filter(|&v| {
            let faces = &vf.idx[vf.ptr[v] as usize..vf.ptr[v + 1] as usize];
            if faces.len() < 2 {
                return false;
            }
            // Union-find over the incident faces, joined through shared other vertices.
            let mut fans = UnionFind::new(faces.len());
            let mut owner: Vec<(u32, u32)> = Vec::with_capacity(2 * faces.len());
            for (k, &f) in faces.iter().enumerate() {
                for &w in &triangles[f as usize] {
                    if w as usize != v {
                        owner.push((w, k as u32));
                    }
                }
            }
            owner.sort_unstable();
            for pair in owner.windows(2) {
                if pair[0].0 == pair[1].0 {
                    fans.union(pair[0].1, pair[1].1);
                }
            }
            fans.count() > 1
        })
        .count()
}

/// Components of faces connected through shared edges.
pub fn edge_components(triangles: &[[u32; 3]]) -> usize {
    edge_components_of(triangles.len(), &sorted_edges(triangles))
}

fn edge_components_of(n_faces: usize, keys: &[(u64, u32)]) -> usize {
    let mut sets = UnionFind::new(n_faces);
    for w in keys.windows(2) {
        if w[0].0 == w[1].0 {
            sets.union(w[0].1, w[1].1);
        }
    }
    sets.count()
}
