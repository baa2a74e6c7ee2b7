//! Smoothed aggregation (Vaněk, Mandel & Brezina 1996): a coarse space for a sparse symmetric
//! matrix A, used as the coarse level of the GPU bone-heat solve's two-level preconditioner.
//!
//! 1. **Aggregation** of the matrix graph (Vaněk's greedy rule: a vertex whose neighbours are all
//!    free takes them as its aggregate; the rest join a neighbouring aggregate), repeated on the
//!    aggregate graph until the coarse space is small enough. Aggregates never cross a
//!    connected component.
//! 2. **Smoothed prolongation** P = (I − ω D⁻¹ A) P₀ (P₀ the aggregate indicator, D = diag A,
//!    ω = 2/3), which interpolates smoothly (for a Laplacian, P 1 = 1).
//! 3. **Galerkin coarse operator** Pᵀ A P.

use crate::linalg::Csr;
use rayon::prelude::*;

/// An n × nc sparse matrix in CSR form (rows = fine vertices).
pub struct Prolongation {
    /// Coarse dimension.
    pub nc: usize,
    /// Each fine row's aggregate (P₀'s one entry per row): P = (I − ω D⁻¹ A) P₀ with
    /// ω = [`OMEGA`], which is how the device applies P without storing it
    /// ([`crate::linalg::multigrid`]).
    pub agg: Vec<u32>,
    row_ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Prolongation {
    /// Fine rows.
    pub fn n(&self) -> usize {
        self.row_ptr.len() - 1
    }

    fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize;
        (&self.col[r.clone()], &self.val[r])
    }

    /// `P y` (#V long) for a coarse vector `y` (nc long), on the calling thread (callers
    /// parallelise over their several vectors).
    pub fn apply(&self, y: &[f64]) -> Vec<f64> {
        (0..self.n())
            .map(|i| {
                let (c, v) = self.row(i);
                c.iter().zip(v).map(|(&a, &p)| p * y[a as usize]).sum()
            })
            .collect()
    }

    /// `Pᵀ x` (nc long).
    pub fn restrict(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0f64; self.nc];
        for (i, &xi) in x.iter().enumerate() {
            let (c, v) = self.row(i);
            for (&a, &p) in c.iter().zip(v) {
                out[a as usize] += p * xi;
            }
        }
        out
    }
}

/// Greedy aggregation of a graph given as a CSR pattern: per vertex its aggregate id, and the
/// number of aggregates. Deterministic (vertices visited in order).
pub fn aggregate(row_ptr: &[u32], col: &[u32]) -> (Vec<u32>, usize) {
    let n = row_ptr.len() - 1;
    let nb = |i: usize| &col[row_ptr[i] as usize..row_ptr[i + 1] as usize];
    let mut agg = vec![u32::MAX; n];
    let mut count = 0u32;
    // Phase 1: roots whose whole neighbourhood is free.
    for i in 0..n {
        if agg[i] != u32::MAX || nb(i).iter().any(|&j| agg[j as usize] != u32::MAX) {
            continue;
        }
        agg[i] = count;
        for &j in nb(i) {
            agg[j as usize] = count;
        }
        count += 1;
    }
    // Phase 2: free vertices join a neighbour's phase-1 aggregate.
    let phase1 = agg.clone();
    for (i, a) in agg.iter_mut().enumerate() {
        if *a == u32::MAX {
            if let Some(&j) = nb(i).iter().find(|&&j| phase1[j as usize] != u32::MAX) {
                *a = phase1[j as usize];
            }
        }
    }
    // Phase 3: what is left (isolated vertices, or free pockets) forms its own aggregates.
    for i in 0..n {
        if agg[i] == u32::MAX {
            agg[i] = count;
            for &j in nb(i) {
                if agg[j as usize] == u32::MAX {
                    agg[j as usize] = count;
                }
            }
            count += 1;
        }
    }
    (agg, count as usize)
}

/// The aggregate graph: aggregates adjacent when any of their vertices are (CSR pattern,
/// self-loops included).
fn coarse_graph(row_ptr: &[u32], col: &[u32], agg: &[u32], nc: usize) -> (Vec<u32>, Vec<u32>) {
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); nc];
    for (i, &a) in agg.iter().enumerate() {
        members[a as usize].push(i as u32);
    }
    let rows: Vec<Vec<u32>> = members
        .par_iter()
        .map(|m| {
            let mut r: Vec<u32> = m
                .iter()
                .flat_map(|&i| {
                    col[row_ptr[i as usize] as usize..row_ptr[i as usize + 1] as usize]
                        .iter()
                        .map(|&j| agg[j as usize])
                })
                .collect();
            r.sort_unstable();
            r.dedup();
            r
        })
        .collect();
    let mut ptr = Vec::with_capacity(nc + 1);
    ptr.push(0u32);
    let mut out = Vec::new();
    for r in rows {
        out.extend_from_slice(&r);
        ptr.push(out.len() as u32);
    }
    (ptr, out)
}

/// The damping ω of the prolongation's smoothing step P = (I − ω D⁻¹ A) P₀.
pub const OMEGA: f64 = 2.0 / 3.0;

/// The smoothed-aggregation prolongation of `l` down to about `target` coarse unknowns
/// (aggregation repeated on the aggregate graph while above the target, but never to below a
/// third of it; at least one level).
pub fn prolongation(l: &Csr, target: usize) -> Prolongation {
    let n = l.n;
    let (mut agg, mut nc) = aggregate(&l.row_ptr, &l.col);
    let (mut gp, mut gc) = coarse_graph(&l.row_ptr, &l.col, &agg, nc);
    while nc > target {
        let (a2, n2) = aggregate(&gp, &gc);
        if n2 * 10 > nc * 9 || n2 * 3 < target {
            break; // no longer coarsening, or far below the target
        }
        for a in agg.iter_mut() {
            *a = a2[*a as usize];
        }
        let g2 = coarse_graph(&gp, &gc, &a2, n2);
        gp = g2.0;
        gc = g2.1;
        nc = n2;
    }
    // P = (I − ω D⁻¹ L) P₀, row by row.
    let rows: Vec<Vec<(u32, f64)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (c, v) = l.row(i);
            let d = l.get(i, i);
            let mut r: Vec<(u32, f64)> = vec![(agg[i], 1.0)];
            if d > 0.0 {
                for (&j, &x) in c.iter().zip(v) {
                    r.push((agg[j as usize], -OMEGA * x / d));
                }
            }
            let mut out = merge_sorted(r);
            out.retain(|e| e.1 != 0.0);
            out
        })
        .collect();
    let mut row_ptr = Vec::with_capacity(n + 1);
    row_ptr.push(0u32);
    let (mut col, mut val) = (Vec::new(), Vec::new());
    for r in rows {
        for (a, x) in r {
            col.push(a);
            val.push(x);
        }
        row_ptr.push(col.len() as u32);
    }
    Prolongation {
        nc,
        agg,
        row_ptr,
        col,
        val,
    }
}

/// Sparse-row entries (column, value) sorted by column, duplicates summed.
fn merge_sorted(mut r: Vec<(u32, f64)>) -> Vec<(u32, f64)> {
    r.sort_unstable_by_key(|e| e.0);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(r.len());
    for (a, x) in r {
        match out.last_mut() {
            Some(last) if last.0 == a => last.1 += x,
            _ => out.push((a, x)),
        }
    }
    out
}

/// The Galerkin coarse operator Pᵀ L P (CSR, symmetric, diagonal stored).
pub fn galerkin(l: &Csr, p: &Prolongation) -> Csr {
    let n = l.n;
    let nc = p.nc;
    // Q = L P, row by row.
    let q: Vec<Vec<(u32, f64)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (c, v) = l.row(i);
            let mut r: Vec<(u32, f64)> = Vec::new();
            for (&j, &x) in c.iter().zip(v) {
                let (pc, pv) = p.row(j as usize);
                r.extend(pc.iter().zip(pv).map(|(&a, &y)| (a, x * y)));
            }
            merge_sorted(r)
        })
        .collect();
    // Pᵀ as lists of (fine row, weight) per coarse column.
    let mut pt: Vec<Vec<(u32, f64)>> = vec![Vec::new(); nc];
    for i in 0..n {
        let (c, v) = p.row(i);
        for (&a, &x) in c.iter().zip(v) {
            pt[a as usize].push((i as u32, x));
        }
    }
    let rows: Vec<Vec<(u32, f64)>> = pt
        .par_iter()
        .map_init(
            || (vec![0f64; nc], vec![false; nc], Vec::<u32>::new()),
            |(acc, seen, touched), col| {
                for &(i, w) in col {
                    for &(b, x) in &q[i as usize] {
                        if !seen[b as usize] {
                            seen[b as usize] = true;
                            touched.push(b);
                        }
                        acc[b as usize] += w * x;
                    }
                }
                touched.sort_unstable();
                let row: Vec<(u32, f64)> = touched
                    .iter()
                    .map(|&b| (b, std::mem::take(&mut acc[b as usize])))
                    .collect();
                for &b in touched.iter() {
                    seen[b as usize] = false;
                }
                touched.clear();
                row
            },
        )
        .collect();
    let mut row_ptr = Vec::with_capacity(nc + 1);
    row_ptr.push(0u32);
    let (mut col, mut val) = (Vec::new(), Vec::new());
    for (a, r) in rows.into_iter().enumerate() {
        // Symmetrise the round-off and make sure the diagonal is stored.
        let mut has_diag = false;
        for (b, x) in r {
            has_diag |= b as usize == a;
            col.push(b);
            val.push(x);
        }
        if !has_diag {
            let at = row_ptr[a] as usize
                + col[row_ptr[a] as usize..]
                    .iter()
                    .take_while(|&&b| (b as usize) < a)
                    .count();
            col.insert(at, a as u32);
            val.insert(at, 0.0);
        }
        row_ptr.push(col.len() as u32);
    }
    let mut c = Csr {
        n: nc,
        row_ptr,
        col,
        val,
    };
    let sym: Vec<f64> = (0..nc)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (cc, vv) = c.row(i);
            cc.iter()
                .zip(vv)
                .map(|(&j, &x)| 0.5 * (x + c.get(j as usize, i)))
                .collect::<Vec<f64>>()
        })
        .collect();
    c.val = sym;
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1-D path graph Laplacian on n vertices.
    fn path(n: usize) -> Csr {
        crate::testing::grid_laplacian(n, 1)
    }

    #[test]
    fn aggregates_cover_every_vertex_and_constants_survive() {
        let l = path(1000);
        let p = prolongation(&l, 100);
        assert!(p.nc <= 340 && p.nc >= 20, "coarse size {}", p.nc);
        // P 1 = 1 and (Pᵀ L P) 1 = 0.
        let one = p.apply(&vec![1.0; p.nc]);
        assert!(one.iter().all(|&x| (x - 1.0).abs() < 1e-12));
        let lc = galerkin(&l, &p);
        lc.check().unwrap();
        let mut y = vec![0.0; lc.n];
        lc.mul_vec(&vec![1.0; lc.n], &mut y);
        assert!(y.iter().all(|&x| x.abs() < 1e-12), "coarse L 1 = 0");
        // Symmetric, and equal to Pᵀ (L (P e_b)) on a column.
        let b = lc.n / 2;
        let mut e = vec![0.0; lc.n];
        e[b] = 1.0;
        let pe = p.apply(&e);
        let mut lpe = vec![0.0; l.n];
        l.mul_vec(&pe, &mut lpe);
        let col = p.restrict(&lpe);
        for (a, &x) in col.iter().enumerate() {
            assert!((lc.get(a, b) - x).abs() < 1e-12);
            assert!((lc.get(a, b) - lc.get(b, a)).abs() < 1e-12);
        }
    }
}
