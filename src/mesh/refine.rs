//! Longest-edge bisection to a chosen vertex count: how `autorig refine` and `autorig bench`
//! turn a real scan into a larger mesh.

use std::collections::{BinaryHeap, HashMap};

/// A mesh as two arrays: positions #V × 3, triangles #F × 3.
pub type Soup = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// Refines a mesh to exactly `target` vertices by repeatedly bisecting its longest edge
/// (Rivara's longest-edge bisection: every face sharing the edge is split, so the mesh stays
/// conforming and angles stay bounded). This is how benchmarks turn a real scan into a
/// larger mesh of a chosen size. Returns the input unchanged if it already has ≥ `target`.
pub fn refine_to(p: &[[f32; 3]], f: &[[u32; 3]], target: usize) -> Soup {
    let mut p = p.to_vec();
    let mut f = f.to_vec();
    if p.len() >= target {
        return (p, f);
    }
    p.reserve(target - p.len());
    f.reserve(2 * (target - p.len()));
    let key = |a: u32, b: u32| ((a.min(b) as u64) << 32) | a.max(b) as u64;
    let mut edge_faces: HashMap<u64, Vec<u32>> = HashMap::with_capacity(3 * target);
    for (fi, t) in f.iter().enumerate() {
        for k in 0..3 {
            edge_faces
                .entry(key(t[k], t[(k + 1) % 3]))
                .or_default()
                .push(fi as u32);
        }
    }
    /// Heap entry: squared length (total order via `total_cmp`), then the edge key.
    #[derive(PartialEq)]
    struct E(f32, u64);
    impl Eq for E {}
    impl PartialOrd for E {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for E {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&o.0).then(self.1.cmp(&o.1))
        }
    }
    let len2 = |p: &[[f32; 3]], a: u32, b: u32| {
        let (x, y) = (p[a as usize], p[b as usize]);
        (x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)
    };
    let mut heap: BinaryHeap<E> = edge_faces
        .keys()
        .map(|&k| E(len2(&p, (k >> 32) as u32, k as u32), k))
        .collect();
    while p.len() < target {
        let Some(E(_, k)) = heap.pop() else { break };
        let Some(faces) = edge_faces.remove(&k) else {
            continue; // already split
        };
        let (a, b) = ((k >> 32) as u32, k as u32);
        let (pa, pb) = (p[a as usize], p[b as usize]);
        let m = p.len() as u32;
        p.push([
            (pa[0] + pb[0]) * 0.5,
            (pa[1] + pb[1]) * 0.5,
            (pa[2] + pb[2]) * 0.5,
        ]);
        let mut am = Vec::new();
        let mut mb = Vec::new();
        for fi in faces {
            let t = f[fi as usize];
            // Rotate so the split edge is (t0, t1) in the face's own winding.
            let r = (0..3)
                .find(|&r| key(t[r], t[(r + 1) % 3]) == k)
                .expect("face lists its edge");
            let (x, y, c) = (t[r], t[(r + 1) % 3], t[(r + 2) % 3]);
            let new = f.len() as u32;
            f[fi as usize] = [x, m, c];
            f.push([m, y, c]);
            // Edge (y, c) now belongs to the new face instead of fi.
            if let Some(list) = edge_faces.get_mut(&key(y, c)) {
                for e in list.iter_mut() {
                    if *e == fi {
                        *e = new;
                    }
                }
            }
            edge_faces.entry(key(m, c)).or_default().extend([fi, new]);
            if x == a {
                am.push(fi);
                mb.push(new);
            } else {
                am.push(new);
                mb.push(fi);
            }
            heap.push(E(len2(&p, m, c), key(m, c)));
        }
        edge_faces.insert(key(a, m), am);
        edge_faces.insert(key(m, b), mb);
        heap.push(E(len2(&p, a, m), key(a, m)));
        heap.push(E(len2(&p, m, b), key(m, b)));
    }
    (p, f)
}
