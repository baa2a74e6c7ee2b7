//! The envelope of a character made of separate parts: one closed surface around all of them,
//! for the stages that need one body (the spectral embedding, the segmentation, the skeleton).
//!
//! Game characters, avatars and robots are built from pieces — a head, a torso, sleeves, hands,
//! shoes, hair cards, plates that only touch or overlap — and the largest connected piece is
//! then a fragment of the body (issue 18). The envelope is the boundary of the volume the pieces
//! enclose together, found on a voxel grid laid along the parts' principal axes (so the envelope
//! turns with the mesh: an axis-aligned grid moved the multi-part dev models' joints by up to 0.40
//! of their size under oblique rotations):
//!
//! 1. **surface voxels**: every triangle is sampled at half a voxel's spacing and the voxels it
//!    passes through are marked (the *wall*); parts that touch or overlap share voxels. The wall
//!    can be dilated by [`EnvelopeParams::closing`] voxels to bridge gaps between parts, but the
//!    default is 0: a closing also bridges a character's own limbs where they nearly touch
//!    (legs a few centimetres apart), and on the dev set every multi-part character's parts
//!    touch (m2m_male: named-joint error 0.098 with a closing of 1 voxel, 0.031 without);
//! 2. **outside**: a flood fill from the grid's border through voxels that are not wall;
//!    an outside voxel is taken back in when axis-aligned rays in all six directions meet the
//!    wall (the inside of a shell that is open somewhere — a body cut away under its clothes, a
//!    sleeve open at the wrist — would otherwise leak to the outside and leave a hollow skin);
//! 3. **closing**: the solid is eroded back by the same number of voxels (dilating the outside),
//!    so it is as thick as the character, not as the dilated wall; cavities left inside are
//!    filled; only the largest face-connected solid is kept (a prop far from the body is not
//!    part of the body: [`EnvelopeReport::detached_voxels`] counts what was dropped);
//! 4. **a manifold boundary**: voxels are added until no critical configuration is left (two
//!    voxels meeting only along an edge or at a corner), so the boundary faces form a closed
//!    2-manifold ("well-composed" sets, Latecki 1997); its faces (two triangles per voxel face,
//!    counter-clockwise seen from outside) are then smoothed by Taubin's λ|μ filter, which
//!    removes the staircase without shrinking the body.
//!
//! The envelope is only a surface to analyse: weights are still computed on the parts
//! themselves, and nothing of it is written to the output.

use std::collections::VecDeque;
use std::time::Instant;

/// Grid resolution and morphology of [`build`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct EnvelopeParams {
    /// Voxels along the longest side of the bounding box.
    pub resolution: usize,
    /// Dilation (then erosion) of the wall, in voxels: gaps between parts up to about twice this
    /// are bridged.
    pub closing: usize,
    /// Taubin smoothing passes (each a λ and a μ step).
    pub smoothing: usize,
}

impl Default for EnvelopeParams {
    fn default() -> Self {
        EnvelopeParams {
            resolution: 160,
            closing: 0,
            smoothing: 10,
        }
    }
}

/// What [`build`] found.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EnvelopeReport {
    /// Grid size in voxels (x, y, z), padding included.
    pub grid: [usize; 3],
    /// Edge of a voxel, in the mesh's units.
    pub voxel: f32,
    /// Solid voxels of the envelope.
    pub solid_voxels: usize,
    /// Solid voxels of pieces not connected to the body (dropped).
    pub detached_voxels: usize,
    /// Voxels added to make the boundary a manifold.
    pub manifold_fill: usize,
    /// Vertices and triangles of the envelope.
    pub vertices: usize,
    /// Triangles of the envelope.
    pub triangles: usize,
    /// Seconds to build it.
    pub seconds: f64,
}

/// A closed surface around every part of a mesh.
#[derive(Clone, Debug)]
pub struct Envelope {
    /// #V × 3, the mesh's units and axes.
    pub positions: Vec<[f32; 3]>,
    /// #F × 3, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Figures for the report.
    pub report: EnvelopeReport,
}

/// A dense voxel grid of flags.
struct Grid {
    dims: [usize; 3],
    cells: Vec<bool>,
}

impl Grid {
    fn new(dims: [usize; 3]) -> Grid {
        Grid {
            dims,
            cells: vec![false; dims[0] * dims[1] * dims[2]],
        }
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    fn coords(&self, i: usize) -> [usize; 3] {
        let x = i % self.dims[0];
        let y = (i / self.dims[0]) % self.dims[1];
        [x, y, i / (self.dims[0] * self.dims[1])]
    }

    fn get(&self, c: [usize; 3]) -> bool {
        self.cells[self.index(c)]
    }

    /// The 6 face neighbours of cell `i` that lie in the grid.
    fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let c = self.coords(i);
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        (0..3).flat_map(move |k| {
            let down = (c[k] > 0).then(|| i - stride[k]);
            let up = (c[k] + 1 < self.dims[k]).then(|| i + stride[k]);
            down.into_iter().chain(up)
        })
    }

    /// Chebyshev dilation by `r` cells (a separable running maximum per axis).
    fn dilate(&mut self, r: usize) {
        if r == 0 {
            return;
        }
        for k in 0..3 {
            let mut out = self.cells.clone();
            for i in 0..self.cells.len() {
                if !self.cells[i] {
                    continue;
                }
                let c = self.coords(i);
                let lo = c[k].saturating_sub(r);
                let hi = (c[k] + r).min(self.dims[k] - 1);
                for v in lo..=hi {
                    let mut d = c;
                    d[k] = v;
                    out[self.index(d)] = true;
                }
            }
            self.cells = out;
        }
    }

    /// The cells reachable from the grid's border through cells where `open` is true
    /// (6-connected).
    fn reach_from_border(&self, open: impl Fn(usize) -> bool) -> Vec<bool> {
        let mut seen = vec![false; self.cells.len()];
        let mut queue = VecDeque::new();
        for (i, s) in seen.iter_mut().enumerate() {
            let c = self.coords(i);
            let border = (0..3).any(|k| c[k] == 0 || c[k] + 1 == self.dims[k]);
            if border && open(i) {
                *s = true;
                queue.push_back(i);
            }
        }
        while let Some(i) = queue.pop_front() {
            for j in self.neighbours(i) {
                if !seen[j] && open(j) {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
        seen
    }

    /// Cells from which a ray along each of the six axis directions meets a set cell.
    fn enclosed(&self) -> Vec<bool> {
        let mut hits = vec![0u8; self.cells.len()];
        for k in 0..3 {
            let len = self.dims[k];
            let stride = [1, self.dims[0], self.dims[0] * self.dims[1]][k];
            for start in 0..self.cells.len() {
                if self.coords(start)[k] != 0 {
                    continue;
                }
                let mut seen = false;
                for s in 0..len {
                    let i = start + s * stride;
                    seen |= self.cells[i];
                    hits[i] |= u8::from(seen) << (2 * k);
                }
                seen = false;
                for s in (0..len).rev() {
                    let i = start + s * stride;
                    seen |= self.cells[i];
                    hits[i] |= u8::from(seen) << (2 * k + 1);
                }
            }
        }
        hits.iter().map(|&h| h == 0b11_1111).collect()
    }
}

/// The envelope of every triangle of `positions`/`triangles` (see the module docs); `None`
/// when there is nothing to enclose (no triangles, a flat or empty bounding box) or the
/// boundary has fewer than 4 vertices.
pub fn build(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    p: &EnvelopeParams,
) -> Option<Envelope> {
    let t = Instant::now();
    if triangles.is_empty() || p.resolution < 4 {
        return None;
    }
    // The grid is laid along the parts' principal axes, so the envelope turns with the mesh.
    let frame = Frame::of(positions);
    let local: Vec<[f32; 3]> = positions.iter().map(|&q| frame.to_local(q)).collect();
    let positions = &local[..];
    let (lo, hi) = super::bounding_box(positions);
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max);
    if !(extent > 0.0 && extent.is_finite()) {
        return None;
    }
    let h = extent / p.resolution as f32;
    let pad = p.closing + 2;
    let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / h).ceil() as usize + 1 + 2 * pad);
    let origin = [0, 1, 2].map(|k| lo[k] - pad as f32 * h);
    let mut wall = Grid::new(dims);
    rasterize(&mut wall, positions, triangles, origin, h);
    wall.dilate(p.closing);
    let mut solid = solid_of(&wall, p.closing);
    let detached_voxels = keep_largest(&mut solid);
    let manifold_fill = make_well_composed(&mut solid);
    let (mut vertices, tris) = boundary(&solid, origin, h);
    if vertices.len() < 4 {
        return None;
    }
    taubin(&mut vertices, &tris, p.smoothing);
    for v in vertices.iter_mut() {
        *v = frame.to_world(*v);
    }
    let report = EnvelopeReport {
        grid: dims,
        voxel: h,
        solid_voxels: solid.cells.iter().filter(|&&s| s).count(),
        detached_voxels,
        manifold_fill,
        vertices: vertices.len(),
        triangles: tris.len(),
        seconds: t.elapsed().as_secs_f64(),
    };
    Some(Envelope {
        positions: vertices,
        triangles: tris,
        report,
    })
}

/// An orthonormal frame at the vertices' centroid along their principal axes (largest variance
/// first), each axis signed so the vertices' third moment along it is positive and the frame
/// right-handed: it turns and moves with the mesh.
struct Frame {
    centre: glam::DVec3,
    /// Rows: the axes.
    axes: [glam::DVec3; 3],
}

impl Frame {
    fn of(positions: &[[f32; 3]]) -> Frame {
        use glam::DVec3;
        let v = |q: [f32; 3]| DVec3::from(q.map(f64::from));
        let n = positions.len().max(1) as f64;
        let centre = positions.iter().map(|&q| v(q)).sum::<DVec3>() / n;
        let mut c = [[0f64; 3]; 3];
        for &q in positions {
            let d = v(q) - centre;
            for (i, row) in c.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x += d[i] * d[j] / n;
                }
            }
        }
        let (values, vectors) = jacobi3(c);
        let mut order = [0, 1, 2];
        order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
        let mut axes = order.map(|k| DVec3::from(vectors[k]).normalize_or_zero());
        for a in axes.iter_mut().take(2) {
            let skew: f64 = positions
                .iter()
                .map(|&q| (v(q) - centre).dot(*a).powi(3))
                .sum();
            if skew < 0.0 {
                *a = -*a;
            }
        }
        axes[2] = axes[0].cross(axes[1]);
        if axes
            .iter()
            .any(|a| !a.is_finite() || a.length_squared() < 0.5)
        {
            axes = [DVec3::X, DVec3::Y, DVec3::Z];
        }
        Frame { centre, axes }
    }

    fn to_local(&self, q: [f32; 3]) -> [f32; 3] {
        let d = glam::DVec3::from(q.map(f64::from)) - self.centre;
        self.axes.map(|a| a.dot(d) as f32)
    }

    fn to_world(&self, q: [f32; 3]) -> [f32; 3] {
        let w = self.centre
            + self.axes[0] * f64::from(q[0])
            + self.axes[1] * f64::from(q[1])
            + self.axes[2] * f64::from(q[2]);
        [w.x as f32, w.y as f32, w.z as f32]
    }
}

/// Eigenvalues and eigenvectors (as rows) of a symmetric 3 × 3 matrix by cyclic Jacobi
/// rotations.
fn jacobi3(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * scale.max(f64::MIN_POSITIVE) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = 0.5 * (a[q][q] - a[p][p]) / a[p][q];
            let sign = if theta >= 0.0 { 1.0 } else { -1.0 };
            let t = sign / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // Columns of v are the eigenvectors; return them as rows.
    let vectors = [0, 1, 2].map(|k| [v[0][k], v[1][k], v[2][k]]);
    ([a[0][0], a[1][1], a[2][2]], vectors)
}

/// Marks every voxel a triangle passes through (samples at most half a voxel apart).
fn rasterize(
    wall: &mut Grid,
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    origin: [f32; 3],
    h: f32,
) {
    let cell = |q: [f32; 3]| {
        [0, 1, 2]
            .map(|k| (((q[k] - origin[k]) / h).floor().max(0.0) as usize).min(wall.dims[k] - 1))
    };
    for t in triangles {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let len = |u: [f32; 3], v: [f32; 3]| {
            ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt()
        };
        let longest = len(a, b).max(len(b, c)).max(len(c, a));
        let n = ((2.0 * longest / h).ceil() as usize).max(1);
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                let q = [0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]));
                let idx = wall.index(cell(q));
                wall.cells[idx] = true;
            }
        }
    }
}

/// The closed solid: not reachable from outside around the (dilated) wall, or enclosed by it in
/// all six axis directions; then eroded by `closing` and with its cavities filled.
fn solid_of(wall: &Grid, closing: usize) -> Grid {
    let reached = wall.reach_from_border(|i| !wall.cells[i]);
    let enclosed = wall.enclosed();
    let mut outside = Grid::new(wall.dims);
    for i in 0..reached.len() {
        outside.cells[i] = reached[i] && !enclosed[i];
    }
    outside.dilate(closing);
    // Empty cells not connected to the border are cavities: solid.
    let open = outside.reach_from_border(|i| outside.cells[i]);
    Grid {
        dims: wall.dims,
        cells: open.iter().map(|&o| !o).collect(),
    }
}

/// Keeps the largest face-connected solid component; returns the number of solid voxels
/// dropped.
fn keep_largest(solid: &mut Grid) -> usize {
    let mut label = vec![u32::MAX; solid.cells.len()];
    let mut sizes: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for s in 0..solid.cells.len() {
        if !solid.cells[s] || label[s] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        label[s] = id;
        stack.push(s);
        while let Some(i) = stack.pop() {
            size += 1;
            for j in solid.neighbours(i) {
                if solid.cells[j] && label[j] == u32::MAX {
                    label[j] = id;
                    stack.push(j);
                }
            }
        }
        sizes.push(size);
    }
    let Some(best) = (0..sizes.len()).max_by_key(|&c| (sizes[c], usize::MAX - c)) else {
        return 0;
    };
    for (i, cell) in solid.cells.iter_mut().enumerate() {
        *cell = *cell && label[i] == best as u32;
    }
    sizes.iter().sum::<usize>() - sizes[best]
}

/// Adds voxels until no 2×2 square holds two diagonal solids with two empties and no 2×2×2
/// block holds exactly two antipodal voxels of one kind; returns how many were added.
fn make_well_composed(solid: &mut Grid) -> usize {
    let [nx, ny, nz] = solid.dims;
    let mut added = 0;
    for _pass in 0..64 {
        let mut changed = 0;
        for z in 0..nz.saturating_sub(1) {
            for y in 0..ny.saturating_sub(1) {
                for x in 0..nx.saturating_sub(1) {
                    changed += fix_block(solid, [x, y, z]);
                }
            }
        }
        added += changed;
        if changed == 0 {
            break;
        }
    }
    added
}

/// Fixes the critical configurations of the 2×2×2 block at `c`; returns voxels added.
fn fix_block(solid: &mut Grid, c: [usize; 3]) -> usize {
    let at = |o: usize| [c[0] + (o & 1), c[1] + ((o >> 1) & 1), c[2] + (o >> 2)];
    let cells: [usize; 8] = std::array::from_fn(|o| solid.index(at(o)));
    let set = |s: &Grid| -> [bool; 8] { cells.map(|i| s.cells[i]) };
    let mut added = 0;
    let fill = |s: &mut Grid, o: usize, added: &mut usize| {
        if !s.cells[cells[o]] {
            s.cells[cells[o]] = true;
            *added += 1;
        }
    };
    // Edge-critical squares: the block's six faces as (corner, its diagonal, the other two).
    const SQUARES: [[usize; 4]; 6] = [
        [0, 3, 1, 2],
        [4, 7, 5, 6],
        [0, 5, 1, 4],
        [2, 7, 3, 6],
        [0, 6, 2, 4],
        [1, 7, 3, 5],
    ];
    for q in SQUARES {
        let s = set(solid);
        if s[q[0]] == s[q[1]] && s[q[2]] == s[q[3]] && s[q[0]] != s[q[2]] {
            let (e0, e1) = if s[q[0]] { (q[2], q[3]) } else { (q[0], q[1]) };
            fill(solid, e0, &mut added);
            fill(solid, e1, &mut added);
        }
    }
    let s = set(solid);
    let count = s.iter().filter(|&&b| b).count();
    if count == 2 || count == 6 {
        let kind = count == 2;
        if let Some(o) = (0..4).find(|&o| s[o] == kind && s[7 - o] == kind) {
            if kind {
                // Two solids meeting at a corner: join them along an edge path.
                for k in [o ^ 1, o ^ 1 ^ 2] {
                    fill(solid, k, &mut added);
                }
            } else {
                fill(solid, o, &mut added);
                fill(solid, 7 - o, &mut added);
            }
        }
    }
    added
}

/// The boundary faces of the solid (two triangles per face between a solid and an empty voxel,
/// counter-clockwise seen from the empty side) over the grid's corner points.
fn boundary(solid: &Grid, origin: [f32; 3], h: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let [nx, ny, _] = solid.dims;
    let corner_index = |c: [usize; 3]| (c[2] * (ny + 1) + c[1]) * (nx + 1) + c[0];
    let mut map: rustc_hash::FxHashMap<usize, u32> = Default::default();
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut vertex = |c: [usize; 3], positions: &mut Vec<[f32; 3]>| -> u32 {
        *map.entry(corner_index(c)).or_insert_with(|| {
            positions.push([0, 1, 2].map(|k| origin[k] + c[k] as f32 * h));
            (positions.len() - 1) as u32
        })
    };
    for i in 0..solid.cells.len() {
        if !solid.cells[i] {
            continue;
        }
        let c = solid.coords(i);
        for k in 0..3 {
            // The two in-plane axes, ordered so (u, v, k) is right-handed.
            let (u, v) = ((k + 1) % 3, (k + 2) % 3);
            for up in [false, true] {
                let mut n = c;
                let inside = if up {
                    n[k] += 1;
                    n[k] < solid.dims[k] && solid.get(n)
                } else {
                    c[k] > 0 && {
                        n[k] -= 1;
                        solid.get(n)
                    }
                };
                if inside {
                    continue;
                }
                let mut base = c;
                base[k] += usize::from(up);
                let at = |du: usize, dv: usize| {
                    let mut q = base;
                    q[u] += du;
                    q[v] += dv;
                    q
                };
                let mut quad = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
                if !up {
                    quad.reverse();
                }
                let q = quad.map(|x| vertex(x, &mut positions));
                triangles.push([q[0], q[1], q[2]]);
                triangles.push([q[0], q[2], q[3]]);
            }
        }
    }
    (positions, triangles)
}

/// Taubin λ|μ smoothing (λ = 0.5, μ = −0.53) with uniform weights over each vertex's edge
/// neighbours.
fn taubin(positions: &mut [[f32; 3]], triangles: &[[u32; 3]], passes: usize) {
    let n = positions.len();
    let adj = super::topology::VertexNeighbours::build(n, triangles);
    let step = |positions: &mut [[f32; 3]], factor: f32| {
        let old = positions.to_vec();
        for v in 0..n {
            let nb = adj.of(v as u32);
            if nb.is_empty() {
                continue;
            }
            let mut mean = [0f32; 3];
            for &u in nb {
                for k in 0..3 {
                    mean[k] += old[u as usize][k];
                }
            }
            for k in 0..3 {
                let m = mean[k] / nb.len() as f32;
                positions[v][k] = old[v][k] + factor * (m - old[v][k]);
            }
        }
    };
    for _ in 0..passes {
        step(positions, 0.5);
        step(positions, -0.53);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positions and triangles.
    type Soup = (Vec<[f32; 3]>, Vec<[u32; 3]>);

    /// A closed axis-aligned box as 12 triangles, outward-facing.
    fn cube(lo: [f32; 3], hi: [f32; 3]) -> Soup {
        let p: Vec<[f32; 3]> = (0..8)
            .map(|i| [0, 1, 2].map(|k| if (i >> k) & 1 == 1 { hi[k] } else { lo[k] }))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (p, t)
    }

    fn merged(parts: &[Soup]) -> Soup {
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for (pp, tt) in parts {
            let o = p.len() as u32;
            p.extend_from_slice(pp);
            t.extend(tt.iter().map(|f| f.map(|v| v + o)));
        }
        (p, t)
    }

    /// Every edge of a closed 2-manifold is used once in each direction.
    fn assert_closed_manifold(t: &[[u32; 3]]) {
        let mut e: Vec<(u32, u32)> = t
            .iter()
            .flat_map(|f| (0..3).map(move |k| (f[k], f[(k + 1) % 3])))
            .collect();
        e.sort_unstable();
        let len = e.len();
        e.dedup();
        assert_eq!(e.len(), len, "a directed edge is used twice");
        for &(a, b) in &e {
            assert!(e.binary_search(&(b, a)).is_ok(), "edge {a}-{b} has no twin");
        }
    }

    fn volume(p: &[[f32; 3]], t: &[[u32; 3]]) -> f64 {
        t.iter()
            .map(|f| {
                let [a, b, c] = f.map(|v| glam::DVec3::from(p[v as usize].map(f64::from)));
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn overlapping_boxes_become_one_closed_body() {
        // A bar pushed into a box, as a limb into a torso: one envelope, no inner walls.
        let (p, t) = merged(&[
            cube([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
            cube([0.8, 0.2, 0.2], [2.0, 0.8, 0.8]),
        ]);
        let e = build(&p, &t, &EnvelopeParams::default()).unwrap();
        assert_closed_manifold(&e.triangles);
        let (_, sizes) = crate::mesh::clean::components(e.positions.len(), &e.triangles);
        assert_eq!(sizes.len(), 1);
        let v = volume(&e.positions, &e.triangles);
        assert!((v - 1.36).abs() < 0.12, "volume {v}");
    }

    #[test]
    fn a_closing_bridges_a_seam() {
        // Two boxes 0.05 apart (more than two voxels of 2/96): two bodies without a closing,
        // one with a closing of two voxels.
        let (p, t) = merged(&[
            cube([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
            cube([1.05, 0.2, 0.2], [2.0, 0.8, 0.8]),
        ]);
        let open = build(&p, &t, &EnvelopeParams::default()).unwrap();
        assert!(open.report.detached_voxels > 0);
        let params = EnvelopeParams {
            closing: 2,
            ..Default::default()
        };
        let e = build(&p, &t, &params).unwrap();
        assert_closed_manifold(&e.triangles);
        let (c, sizes) = crate::mesh::clean::components(e.positions.len(), &e.triangles);
        assert_eq!(sizes.len(), 1, "{c:?}");
        let v = volume(&e.positions, &e.triangles);
        // 1 + 0.36 × 0.95 plus the bridged seam; the grid follows the principal axes, which
        // the off-centre bar tilts, so faces are rounded out by up to a voxel (area 8.4 × 2/96).
        assert!(v > 1.3 && v < 1.34 + 0.18, "volume {v}");
        assert_eq!(e.report.detached_voxels, 0);
    }

    #[test]
    fn a_far_part_is_detached() {
        let (p, t) = merged(&[
            cube([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
            cube([1.9, 0.0, 0.0], [2.0, 0.1, 0.1]),
        ]);
        let e = build(&p, &t, &EnvelopeParams::default()).unwrap();
        assert_closed_manifold(&e.triangles);
        assert!(e.report.detached_voxels > 0);
        let (lo, hi) = crate::mesh::bounding_box(&e.positions);
        assert!(hi[0] < 1.2 && lo[0] > -0.2, "{lo:?} {hi:?}");
    }

    #[test]
    fn an_open_shell_is_filled() {
        // A box without its top face under a floating lid: the flood fill enters the box by
        // its open top, but rays from its inside meet a wall in all six directions.
        let (p, mut t) = cube([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        t.retain(|f| !f.iter().all(|&v| p[v as usize][2] == 1.0));
        let (lid_p, lid_t) = cube([0.0, 0.0, 1.3], [1.0, 1.0, 1.35]);
        let (p, t) = merged(&[(p, t), (lid_p, lid_t)]);
        let e = build(&p, &t, &EnvelopeParams::default()).unwrap();
        assert_closed_manifold(&e.triangles);
        let v = volume(&e.positions, &e.triangles);
        assert!(v > 0.85, "the box's inside is solid: volume {v}");
    }

    #[test]
    fn jacobi_diagonalises_a_symmetric_matrix() {
        let a = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        let (values, vectors) = jacobi3(a);
        for k in 0..3 {
            let v = vectors[k];
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * v[j]).sum();
                assert!((av - values[k] * v[i]).abs() < 1e-12, "A v = λ v");
            }
        }
    }

    #[test]
    fn the_envelope_turns_with_the_mesh() {
        // A bar and a box at an oblique angle: the envelope of the rotated mesh is the rotated
        // envelope (the grid follows the principal axes).
        let (p, t) = merged(&[
            cube([0.0, 0.0, 0.0], [1.0, 1.0, 2.0]),
            cube([0.8, 0.2, 0.2], [3.0, 0.6, 0.7]),
        ]);
        let rot = glam::DQuat::from_axis_angle(glam::DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        let turned: Vec<[f32; 3]> = p
            .iter()
            .map(|&q| {
                let r = rot * glam::DVec3::from(q.map(f64::from));
                [r.x as f32, r.y as f32, r.z as f32]
            })
            .collect();
        let a = build(&p, &t, &EnvelopeParams::default()).unwrap();
        let b = build(&turned, &t, &EnvelopeParams::default()).unwrap();
        assert_eq!(a.positions.len(), b.positions.len());
        for (x, y) in a.positions.iter().zip(&b.positions) {
            let r = rot * glam::DVec3::from(x.map(f64::from));
            let d = (r - glam::DVec3::from(y.map(f64::from))).length();
            assert!(d < 1e-4, "{d}");
        }
    }

    #[test]
    fn degenerate_input_gives_none() {
        assert!(build(&[[0.0; 3]; 3], &[[0, 1, 2]], &EnvelopeParams::default()).is_none());
        assert!(build(&[], &[], &EnvelopeParams::default()).is_none());
    }
}
