//! Vertex-to-face incidence, which cleaning, normals, NCV and the proxy walk, and vertex-to-vertex
//! adjacency, which the skeleton's edge graph and the envelope's smoothing walk.

/// Vertex → incident faces, in CSR form: faces of vertex `v` are `idx[ptr[v]..ptr[v+1]]`,
/// ascending.
#[derive(Clone, Debug)]
pub struct VertexFaces {
    /// n + 1 offsets.
    pub ptr: Vec<u32>,
    /// 3·#F face indices.
    pub idx: Vec<u32>,
}

impl VertexFaces {
    /// The faces at vertex `v`.
    pub fn of(&self, v: u32) -> &[u32] {
        &self.idx[self.ptr[v as usize] as usize..self.ptr[v as usize + 1] as usize]
    }

    /// Builds the incidence lists of `n` vertices from #F × 3 triangles (counting sort).
    pub fn build(n: usize, triangles: &[[u32; 3]]) -> VertexFaces {
        let mut ptr = vec![0u32; n + 1];
        for t in triangles {
            for &v in t {
                ptr[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        let mut fill = ptr.clone();
        let mut idx = vec![0u32; 3 * triangles.len()];
        for (f, t) in triangles.iter().enumerate() {
            for &v in t {
                let at = &mut fill[v as usize];
                idx[*at as usize] = f as u32;
                *at += 1;
            }
        }
        VertexFaces { ptr, idx }
    }
}

/// Vertex → edge neighbours, in CSR form: the neighbours of vertex `v` are
/// `idx[ptr[v]..ptr[v+1]]`, ascending, each once.
#[derive(Clone, Debug)]
pub struct VertexNeighbours {
    /// n + 1 offsets.
    pub ptr: Vec<u32>,
    /// 2·#E neighbour ids.
    pub idx: Vec<u32>,
}

impl VertexNeighbours {
    /// The neighbours of vertex `v`.
    pub fn of(&self, v: u32) -> &[u32] {
        &self.idx[self.ptr[v as usize] as usize..self.ptr[v as usize + 1] as usize]
    }

    /// Builds the adjacency of `n` vertices from the edges of #F × 3 triangles.
    pub fn build(n: usize, triangles: &[[u32; 3]]) -> VertexNeighbours {
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 6);
        for t in triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                edges.push((a, b));
                edges.push((b, a));
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let mut ptr = vec![0u32; n + 1];
        for &(a, _) in &edges {
            ptr[a as usize + 1] += 1;
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        VertexNeighbours {
            ptr,
            idx: edges.iter().map(|e| e.1).collect(),
        }
    }
}
