//! Nearest-point queries over a point set.

/// Points bucketed in a uniform grid (cells of the largest extent / ∛n), for nearest-point
/// queries.
pub struct NearestGrid<'a> {
    points: &'a [[f32; 3]],
    lo: [f64; 3],
    cell: f64,
    dims: [i64; 3],
    cells: rustc_hash::FxHashMap<[i64; 3], Vec<u32>>,
}

impl<'a> NearestGrid<'a> {
    /// `points` must not be empty.
    pub fn new(points: &'a [[f32; 3]]) -> NearestGrid<'a> {
        let (lo, hi) = crate::mesh::bounding_box(points);
        let (lo, hi) = (lo.map(f64::from), hi.map(f64::from));
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max).max(1e-30);
        let cell = extent / (points.len() as f64).cbrt().max(1.0);
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / cell) as i64 + 1);
        let mut g = NearestGrid {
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
    pub fn nearest(&self, p: [f64; 3]) -> usize {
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
        let g = NearestGrid::new(&pts);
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
