//! The paper's NCV method (`--method ncv`), kept as the baseline the GPS method is measured
//! against: vertices whose normal-curvature variation (NCV, Cheng et al. 2011) is above the mean
//! are joint candidates; area-weighted k-means on their positions gives k joints (k = 21, the
//! canonical humanoid joint count); joints outside the volume are moved in; bones join them by a
//! Euclidean minimum spanning tree rooted at the joint nearest the body's centroid. The method
//! has no notion of body parts, so its joints carry no canonical names.

use super::humanoid::push_inside;
use super::{Joint, Skeleton};
use crate::geometry::{ncv, normals};
use crate::linalg::Csr;
use crate::mesh::VertexFaces;
use crate::segment::kmeans::{kmeans, KmeansParams};

/// Joints the NCV method places.
pub const JOINTS: usize = 21;

/// What [`skeleton`] found besides the skeleton.
#[derive(Clone, Debug, serde::Serialize)]
pub struct NcvReport {
    /// Mean NCV over the body.
    pub ncv_mean: f64,
    /// Vertices above the mean (the candidates).
    pub candidates: usize,
    /// Joints that were outside the mesh and were moved in.
    pub moved_inside: usize,
}

/// Rigs the main body (`positions`, `triangles`, its Laplacian `l` for the 1-ring pattern) by
/// the NCV method.
pub fn skeleton(positions: &[[f32; 3]], triangles: &[[u32; 3]], l: &Csr) -> (Skeleton, NcvReport) {
    let vf = VertexFaces::build(positions.len(), triangles);
    let nrm = normals::cpu(positions, triangles, &vf);
    let curv = ncv::cpu(&nrm, &l.row_ptr, &l.col);
    let mean = curv.iter().map(|&c| c as f64).sum::<f64>() / curv.len().max(1) as f64;
    let mut area = vec![0f64; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| glam::Vec3::from(positions[i as usize]));
        let ar = 0.5 * (b - a).cross(c - a).length() as f64;
        for &i in t {
            area[i as usize] += ar / 3.0;
        }
    }
    let cand: Vec<usize> = (0..positions.len())
        .filter(|&v| curv[v] as f64 > mean)
        .collect();
    let k = JOINTS.min(cand.len().max(1));
    let pts: Vec<f32> = cand.iter().flat_map(|&v| positions[v]).collect();
    let w: Vec<f64> = cand.iter().map(|&v| area[v].max(1e-30)).collect();
    let centres = if cand.len() >= k && k > 0 {
        kmeans(
            None,
            &pts,
            3,
            &w,
            &KmeansParams {
                k,
                ..Default::default()
            },
        )
        .expect("3 dimensions are within the k-means kernels' limit")
        .centres
    } else {
        positions.iter().take(1).flatten().copied().collect()
    };
    let mut at: Vec<[f32; 3]> = centres.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let mut moved = 0;
    for p in at.iter_mut() {
        if let Some(q) = push_inside(*p, positions, triangles) {
            *p = q;
            moved += 1;
        }
    }
    (
        spanning_tree(&at, positions),
        NcvReport {
            ncv_mean: mean,
            candidates: cand.len(),
            moved_inside: moved,
        },
    )
}

/// Prim's minimum spanning tree over the joints, rooted at the one nearest the centroid of
/// `positions`, listed parents first.
fn spanning_tree(at: &[[f32; 3]], positions: &[[f32; 3]]) -> Skeleton {
    let n = at.len();
    let c = positions
        .iter()
        .fold(glam::Vec3::ZERO, |s, p| s + glam::Vec3::from(*p))
        / positions.len().max(1) as f32;
    let d = |a: usize, b: usize| glam::Vec3::from(at[a]).distance(glam::Vec3::from(at[b]));
    let root = (0..n)
        .min_by(|&a, &b| {
            glam::Vec3::from(at[a])
                .distance(c)
                .total_cmp(&glam::Vec3::from(at[b]).distance(c))
        })
        .unwrap_or(0);
    let mut order = vec![root];
    let mut parent_of = vec![None; n];
    let mut best: Vec<(f32, usize)> = (0..n).map(|v| (d(root, v), root)).collect();
    let mut done = vec![false; n];
    done[root] = true;
    while order.len() < n {
        let v = (0..n)
            .filter(|&v| !done[v])
            .min_by(|&a, &b| best[a].0.total_cmp(&best[b].0))
            .expect("a vertex left");
        done[v] = true;
        parent_of[v] = Some(best[v].1);
        order.push(v);
        for u in 0..n {
            if !done[u] && d(v, u) < best[u].0 {
                best[u] = (d(v, u), v);
            }
        }
    }
    let slot: Vec<usize> = {
        let mut s = vec![0; n];
        for (i, &v) in order.iter().enumerate() {
            s[v] = i;
        }
        s
    };
    Skeleton {
        joints: order
            .iter()
            .enumerate()
            .map(|(i, &v)| Joint {
                name: format!("ncv_joint_{i}"),
                canonical: None,
                parent: parent_of[v].map(|p| slot[p]),
                position: at[v],
            })
            .collect(),
    }
}
