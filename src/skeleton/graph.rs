//! The mesh's edge graph with Euclidean edge lengths, and Dijkstra distances on it (an
//! approximation of geodesic distance that is good enough to find extremities and to order
//! vertices along a limb).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Vertex adjacency (CSR) with edge lengths.
pub struct Graph {
    /// Row pointers, #V + 1.
    pub ptr: Vec<u32>,
    /// Neighbour ids.
    pub nbr: Vec<u32>,
    /// Edge lengths, aligned with `nbr`.
    pub len: Vec<f64>,
}

impl Graph {
    /// The edge graph of `triangles` over `positions`.
    pub fn new(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Graph {
        let adj = crate::mesh::topology::VertexNeighbours::build(positions.len(), triangles);
        let len = (0..positions.len())
            .flat_map(|a| adj.of(a as u32).iter().map(move |&b| (a, b as usize)))
            .map(|(a, b)| {
                let (p, q) = (positions[a], positions[b]);
                (0..3)
                    .map(|c| (p[c] as f64 - q[c] as f64).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let (ptr, nbr) = (adj.ptr, adj.idx);
        Graph { ptr, nbr, len }
    }

    /// Number of vertices.
    pub fn n(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Neighbours of `v` with edge lengths.
    pub fn edges(&self, v: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.ptr[v] as usize..self.ptr[v + 1] as usize;
        self.nbr[r.clone()]
            .iter()
            .zip(&self.len[r])
            .map(|(&u, &l)| (u as usize, l))
    }

    /// Shortest-path distances from `sources` through the vertices where `allowed` is true
    /// (all when `None`); unreachable vertices get +∞.
    pub fn dijkstra(&self, sources: &[usize], allowed: Option<&[bool]>) -> Vec<f64> {
        let mut d = vec![f64::INFINITY; self.n()];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            d[s] = 0.0;
            heap.push(Reverse((0u64, s)));
        }
        while let Some(Reverse((bits, v))) = heap.pop() {
            let dv = f64::from_bits(bits);
            if dv > d[v] {
                continue;
            }
            for (u, l) in self.edges(v) {
                if allowed.is_some_and(|a| !a[u]) {
                    continue;
                }
                let du = dv + l;
                if du < d[u] {
                    d[u] = du;
                    // Non-negative f64s order like their bit patterns.
                    heap.push(Reverse((du.to_bits(), u)));
                }
            }
        }
        d
    }
}
