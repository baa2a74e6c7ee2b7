//! The cotangent Laplacian L and the lumped mass matrix M.
//!
//! Conventions (written down, as libigl and geometry-central do):
//! - **L = D − W**, symmetric positive semidefinite: `L_ij = −w_ij` for every mesh edge (i, j),
//!   `L_ii = Σ_j w_ij`, with `w_ij = ½ (cot α_ij + cot β_ij)` summed over the (one or two, or more
//!   at non-manifold edges) faces that share the edge. Every edge is stored, even when its weight
//!   is exactly 0, so the pattern is the 1-ring: nnz = V + 2E.
//! - **M is lumped barycentric**: `M_ii = Σ_{f ∋ i} A_f / 3`, always positive on a cleaned mesh.
//!   (Voronoi/mixed lumping is more accurate on good meshes but needs special cases for obtuse
//!   triangles; scans are full of those, so we keep the robust choice.)
//! - **Near-degenerate triangles**: the cotangents of a face are computed as
//!   `cot θ_i = (|e_j|² + |e_k|² − |e_i|²) / (4 A')` with the area floored at
//!   `A' = max(A, ε·(|e_0|² + |e_1|² + |e_2|²))`, ε = [`AREA_FLOOR`]. Flooring scales the face's three
//!   cotangents by the same factor A/A' ≤ 1, so each face's element matrix stays positive
//!   semidefinite (its cotangents keep `Σ cot θ_i cot θ_j = (A/A')² ≥ 0`), L stays PSD and
//!   symmetric with zero row sums, and no weight exceeds 1/(4ε) in magnitude: no infinities, no
//!   NaN. Clamping each cotangent separately would not keep L PSD. The floor only touches faces
//!   whose smallest angle is below ≈ 4ε radians (≈ 0.02°). Obtuse angles give negative
//!   cotangents, which are kept (they are the correct FEM stiffness).

use super::super::linalg::Csr;
use rayon::prelude::*;

/// ε of the area floor (see the module docs).
pub const AREA_FLOOR: f64 = 1e-4;

/// What assembly noticed.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LaplacianInfo {
    /// Faces whose area was floored (near-degenerate slivers).
    pub floored_faces: usize,
    /// Off-diagonal entries with a positive value, i.e. negative edge weights (obtuse angles).
    pub negative_weights: usize,
    /// Total surface area (Σ M_ii).
    pub area: f64,
}

/// Per-face quantities: half-cotangent weight of the edge opposite each corner, and true area.
struct FaceWeights {
    half_cot: [f64; 3],
    area: f64,
    floored: bool,
}

fn face_weights(p: &[[f32; 3]], t: [u32; 3]) -> FaceWeights {
    let v = |i: u32| {
        let q = p[i as usize];
        [q[0] as f64, q[1] as f64, q[2] as f64]
    };
    let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
    let d = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let e0 = d(c, b); // opposite corner 0
    let e1 = d(a, c); // opposite corner 1
    let e2 = d(b, a); // opposite corner 2
    let n2 = |e: [f64; 3]| e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let (l0, l1, l2) = (n2(e0), n2(e1), n2(e2));
    let x = [
        e2[1] * (-e1[2]) - e2[2] * (-e1[1]),
        e2[2] * (-e1[0]) - e2[0] * (-e1[2]),
        e2[0] * (-e1[1]) - e2[1] * (-e1[0]),
    ];
    let area = 0.5 * n2(x).sqrt();
    let floor = AREA_FLOOR * (l0 + l1 + l2);
    let (area_eff, floored) = if area < floor {
        (floor, true)
    } else {
        (area, false)
    };
    let k = 1.0 / (8.0 * area_eff); // ½ · 1/(4A')
    FaceWeights {
        half_cot: [(l1 + l2 - l0) * k, (l2 + l0 - l1) * k, (l0 + l1 - l2) * k],
        area,
        floored,
    }
}

/// Rows are processed in blocks of this many, in parallel.
const BLOCK: usize = 8192;

/// Assembles the cotangent Laplacian L (#V × #V CSR) and the lumped barycentric mass diagonal
/// M (#V, area units) of a mesh. `positions`: #V × 3; `triangles`: #F × 3, every vertex used by at
/// least one face (a cleaned mesh), no repeated vertex within a face.
pub fn laplacian_and_mass(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> (Csr, Vec<f64>, LaplacianInfo) {
    let n = positions.len();
    assert!(
        n < u32::MAX as usize && 6 * triangles.len() + n < u32::MAX as usize,
        "mesh too large for u32 CSR indices"
    );
    let faces: Vec<FaceWeights> = triangles
        .par_iter()
        .map(|&t| face_weights(positions, t))
        .collect();
    let (mass, start) = mass_and_row_starts(n, triangles, &faces);
    let mut buckets = scatter_edges(triangles, &faces, start);
    let unique = merge_rows(n, &mut buckets);
    let (csr, negative_weights) = assemble(n, &buckets, &unique);
    let info = LaplacianInfo {
        floored_faces: faces.iter().filter(|f| f.floored).count(),
        negative_weights,
        area: mass.iter().sum(),
    };
    (csr, mass, info)
}

/// The lumped masses (a third of each face's area per corner) and the row starts of the edge
/// buckets (#V + 1 prefix sums, 2 entries per corner).
fn mass_and_row_starts(
    n: usize,
    triangles: &[[u32; 3]],
    faces: &[FaceWeights],
) -> (Vec<f64>, Vec<usize>) {
    // Mass and per-row entry counts (2 per corner).
    let mut mass = vec![0f64; n];
    let mut start = vec![0usize; n + 1];
    for (t, f) in triangles.iter().zip(faces) {
        for &v in t {
            mass[v as usize] += f.area / 3.0;
            start[v as usize + 1] += 2;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    (mass, start)
}

/// Every corner's two (column, half-cotangent) pairs, bucketed by row: row i's entries are
/// `cols[start[i]..start[i + 1]]`, `vals[..]` alike, unsorted and with repeated columns.
struct Buckets {
    start: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

/// Scatters the faces' (column, weight) pairs into each row's bucket, rows starting at `start`
/// (from [`mass_and_row_starts`]).
fn scatter_edges(triangles: &[[u32; 3]], faces: &[FaceWeights], start: Vec<usize>) -> Buckets {
    // Scatter (column, weight) pairs into each row's bucket.
    let total = start[start.len() - 1];
    let mut cols = vec![0u32; total];
    let mut vals = vec![0f64; total];
    let mut fill = start.clone();
    for (t, f) in triangles.iter().zip(faces) {
        for c in 0..3 {
            let (i, j, k) = (t[c], t[(c + 1) % 3], t[(c + 2) % 3]);
            // Edge (i, j) is opposite corner k; edge (i, k) is opposite corner j.
            let at = &mut fill[i as usize];
            cols[*at] = j;
            vals[*at] = f.half_cot[(c + 2) % 3];
            cols[*at + 1] = k;
            vals[*at + 1] = f.half_cot[(c + 1) % 3];
            *at += 2;
        }
    }
    Buckets { start, cols, vals }
}

/// Sorts and merges each of the `n` buckets in place (blocks of [`BLOCK`] rows in parallel):
/// the distinct columns per row, which then lead their buckets.
fn merge_rows(n: usize, buckets: &mut Buckets) -> Vec<u32> {
    let Buckets { start, cols, vals } = buckets;
    let start = &start[..];
    // Sort and merge each bucket in place; record the distinct count per row.
    let mut unique = vec![0u32; n];
    let mut jobs = Vec::new();
    let (mut c_rest, mut v_rest, mut u_rest) = (&mut cols[..], &mut vals[..], &mut unique[..]);
    let mut row = 0;
    while row < n {
        let end = (row + BLOCK).min(n);
        let len = start[end] - start[row];
        let (c, cr) = c_rest.split_at_mut(len);
        let (v, vr) = v_rest.split_at_mut(len);
        let (u, ur) = u_rest.split_at_mut(end - row);
        jobs.push((row, c, v, u));
        (c_rest, v_rest, u_rest) = (cr, vr, ur);
        row = end;
    }
    jobs.into_par_iter().for_each(|(row0, c, v, u)| {
        let base = start[row0];
        for (r, ur) in u.iter_mut().enumerate() {
            let lo = start[row0 + r] - base;
            let hi = start[row0 + r + 1] - base;
            *ur = merge_bucket(&mut c[lo..hi], &mut v[lo..hi]) as u32;
        }
    });
    unique
}

/// The final CSR L = D − W from the merged buckets (`unique` distinct entries leading each),
/// the diagonal (the row's weight sum) inserted in column order; and the count of negative
/// edge weights.
fn assemble(n: usize, buckets: &Buckets, unique: &[u32]) -> (Csr, usize) {
    // Final CSR with the diagonal inserted in column order.
    let mut row_ptr = vec![0u32; n + 1];
    for i in 0..n {
        row_ptr[i + 1] = row_ptr[i] + unique[i] + 1;
    }
    let nnz = row_ptr[n] as usize;
    let mut col = vec![0u32; nnz];
    let mut val = vec![0f64; nnz];
    let negative_weights = {
        let mut jobs = Vec::new();
        let (mut c_rest, mut v_rest) = (&mut col[..], &mut val[..]);
        let mut row = 0;
        while row < n {
            let end = (row + BLOCK).min(n);
            let len = (row_ptr[end] - row_ptr[row]) as usize;
            let (c, cr) = c_rest.split_at_mut(len);
            let (v, vr) = v_rest.split_at_mut(len);
            jobs.push((row, end, c, v));
            (c_rest, v_rest) = (cr, vr);
            row = end;
        }
        jobs.into_par_iter()
            .map(|(r0, r1, c, v)| fill_rows(buckets, unique, r0..r1, c, v))
            .sum()
    };
    let csr = Csr {
        n,
        row_ptr,
        col,
        val,
    };
    (csr, negative_weights)
}

/// Writes rows `rows` of L into `c`, `v` (their CSR entries, contiguous): each row's merged
/// bucket negated, with the diagonal Σ w_ij placed before the first column past i. Returns the
/// count of negative weights among them.
fn fill_rows(
    buckets: &Buckets,
    unique: &[u32],
    rows: std::ops::Range<usize>,
    c: &mut [u32],
    v: &mut [f64],
) -> usize {
    let Buckets { start, cols, vals } = buckets;
    let mut negative = 0usize;
    let mut at = 0;
    for i in rows {
        let src = start[i]..start[i] + unique[i] as usize;
        let (bc, bv) = (&cols[src.clone()], &vals[src]);
        let diag: f64 = bv.iter().sum();
        let mut placed = false;
        for (&j, &w) in bc.iter().zip(bv) {
            if !placed && j as usize > i {
                c[at] = i as u32;
                v[at] = diag;
                at += 1;
                placed = true;
            }
            c[at] = j;
            v[at] = -w;
            negative += (w < 0.0) as usize;
            at += 1;
        }
        if !placed {
            c[at] = i as u32;
            v[at] = diag;
            at += 1;
        }
    }
    negative
}

/// Sorts a row bucket by column and sums duplicate columns; the distinct entries end up at the
/// front. Buckets are small (2 × valence), so insertion sort wins.
fn merge_bucket(c: &mut [u32], v: &mut [f64]) -> usize {
    for a in 1..c.len() {
        let (kc, kv) = (c[a], v[a]);
        let mut b = a;
        while b > 0 && c[b - 1] > kc {
            c[b] = c[b - 1];
            v[b] = v[b - 1];
            b -= 1;
        }
        c[b] = kc;
        v[b] = kv;
    }
    let mut w = 0;
    for r in 0..c.len() {
        if w > 0 && c[w - 1] == c[r] {
            v[w - 1] += v[r];
        } else {
            c[w] = c[r];
            v[w] = v[r];
            w += 1;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_bucket_sorts_and_sums_duplicates() {
        let mut c = vec![5, 2, 5, 9, 2, 1];
        let mut v = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let k = merge_bucket(&mut c, &mut v);
        assert_eq!(&c[..k], &[1, 2, 5, 9]);
        assert_eq!(&v[..k], &[6.0, 7.0, 4.0, 4.0]);
    }

    #[test]
    fn equilateral_triangle_weights() {
        // cot 60° = 1/√3; each edge of a lone triangle gets half of it.
        let s = 3f32.sqrt() / 2.0;
        let (l, m, info) = laplacian_and_mass(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, s, 0.0]],
            &[[0, 1, 2]],
        );
        let w = 0.5 / 3f64.sqrt();
        assert!((l.get(0, 1) + w).abs() < 1e-7 && (l.get(0, 0) - 2.0 * w).abs() < 1e-7);
        assert!((m[0] - (s as f64) / 6.0).abs() < 1e-7);
        assert_eq!(info.floored_faces, 0);
    }
}
