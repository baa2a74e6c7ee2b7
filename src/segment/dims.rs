//! The paper's GPS dimension study, reproduced: how the segmentation changes as the embedding
//! dimension d grows, so d is chosen by measurement.
//!
//! For each d = 1..=d_max, the main body is clustered into `clusters` segments by k-means in the
//! first d GPS coordinates (area-weighted), and compared with the clustering at d_max: the
//! area fraction whose (optimally matched) segment agrees, and the RMSE of the segments' 3D
//! centroids — the paper's "system output", where joints come from — divided by the bounding
//! box diagonal.

use super::kmeans::{kmeans, Clustering, KmeansParams};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::spectral::{eigs, gps, EigenParams};
use std::fmt;
use std::path::Path;

/// One row of the study.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DimsRow {
    /// GPS dimension.
    pub d: usize,
    /// Area fraction whose matched segment equals the d_max segmentation's.
    pub agreement: f64,
    /// RMSE of matched segment centroids against d_max, divided by the bbox diagonal.
    pub centroid_rmse: f64,
}

/// The whole study (the `--json` output of `autorig dims`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct DimsReport {
    /// The file.
    pub path: String,
    /// Vertices of the main body.
    pub vertices: usize,
    /// Segments per clustering.
    pub clusters: usize,
    /// Largest dimension (the reference).
    pub d_max: usize,
    /// One row per d.
    pub rows: Vec<DimsRow>,
    /// Smallest d from which every larger d agrees on ≥ 99% of the area.
    pub chosen_d: usize,
}

/// Runs the study on `mesh`'s main body.
pub fn dimension_study(
    path: &Path,
    mesh: &Mesh,
    d_max: usize,
    clusters: usize,
) -> Result<DimsReport> {
    let crate::geometry::MainBody {
        body,
        laplacian: l,
        mass: m,
        ..
    } = crate::geometry::main_body(path, mesh)?;
    let e = eigs(
        &l,
        &m,
        &EigenParams {
            k: d_max,
            ..Default::default()
        },
    )
    .map_err(|e| Error::InvalidMesh {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let full = gps(&e, d_max);
    let n = body.positions.len();
    let cluster_at = |d: usize| -> Result<Clustering> {
        let pts: Vec<f32> = (0..n)
            .flat_map(|i| full[i * d_max..i * d_max + d].iter().copied())
            .collect();
        kmeans(
            None,
            &pts,
            d,
            &m,
            &KmeansParams {
                k: clusters,
                ..Default::default()
            },
        )
        .map_err(|e| Error::InvalidMesh {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    let reference = cluster_at(d_max)?;
    let (lo, hi) = crate::mesh::bounding_box(&body.positions);
    let diag = ((0..3)
        .map(|k| (hi[k] - lo[k]) as f64)
        .map(|x| x * x)
        .sum::<f64>())
    .sqrt();
    let centroids = |labels: &[u32]| -> Vec<[f64; 3]> {
        let mut s = vec![[0f64; 4]; clusters];
        for ((p, &lab), &w) in body.positions.iter().zip(labels).zip(&m) {
            let c = &mut s[lab as usize];
            for k in 0..3 {
                c[k] += w * p[k] as f64;
            }
            c[3] += w;
        }
        s.iter()
            .map(|c| [0, 1, 2].map(|k| c[k] / c[3].max(1e-300)))
            .collect()
    };
    let ref_c = centroids(&reference.labels);
    let total: f64 = m.iter().sum();
    let mut rows = Vec::new();
    for d in 1..=d_max {
        let c = if d == d_max {
            reference.clone()
        } else {
            cluster_at(d)?
        };
        let mut overlap = vec![vec![0f64; clusters]; clusters];
        for ((&a, &b), &w) in c.labels.iter().zip(&reference.labels).zip(&m) {
            overlap[a as usize][b as usize] += w;
        }
        let perm = best_matching(&overlap);
        let agreement = (0..clusters).map(|a| overlap[a][perm[a]]).sum::<f64>() / total;
        let cc = centroids(&c.labels);
        let rmse = ((0..clusters)
            .map(|a| {
                (0..3)
                    .map(|k| (cc[a][k] - ref_c[perm[a]][k]).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / clusters as f64)
            .sqrt()
            / diag;
        rows.push(DimsRow {
            d,
            agreement,
            centroid_rmse: rmse,
        });
    }
    let chosen_d = (1..=d_max)
        .find(|&d| rows[d - 1..].iter().all(|r| r.agreement >= 0.99))
        .unwrap_or(d_max);
    Ok(DimsReport {
        path: path.display().to_string(),
        vertices: n,
        clusters,
        d_max,
        rows,
        chosen_d,
    })
}

/// The permutation π maximising Σ overlap[a][π(a)] (exhaustive up to 8 clusters, greedy above).
fn best_matching(overlap: &[Vec<f64>]) -> Vec<usize> {
    let k = overlap.len();
    if k > 8 {
        let mut used = vec![false; k];
        return (0..k)
            .map(|a| {
                let b = (0..k)
                    .filter(|&b| !used[b])
                    .max_by(|&x, &y| overlap[a][x].total_cmp(&overlap[a][y]))
                    .unwrap();
                used[b] = true;
                b
            })
            .collect();
    }
    fn go(
        a: usize,
        o: &[Vec<f64>],
        used: &mut [bool],
        cur: &mut Vec<usize>,
        best: &mut (f64, Vec<usize>),
        acc: f64,
    ) {
        if a == o.len() {
            if acc > best.0 {
                *best = (acc, cur.clone());
            }
            return;
        }
        for b in 0..o.len() {
            if !used[b] {
                used[b] = true;
                cur.push(b);
                go(a + 1, o, used, cur, best, acc + o[a][b]);
                cur.pop();
                used[b] = false;
            }
        }
    }
    let mut best = (f64::NEG_INFINITY, Vec::new());
    go(
        0,
        overlap,
        &mut vec![false; k],
        &mut Vec::new(),
        &mut best,
        0.0,
    );
    best.1
}

impl fmt::Display for DimsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: GPS dimension study, {} vertices, k-means into {} segments, reference d = {}",
            self.path, self.vertices, self.clusters, self.d_max
        )?;
        writeln!(f, "   d  agreement  centroid RMSE / bbox diagonal")?;
        for r in &self.rows {
            writeln!(
                f,
                "  {:>2}  {:>8.2}%  {:.4}",
                r.d,
                100.0 * r.agreement,
                r.centroid_rmse
            )?;
        }
        writeln!(
            f,
            "  chosen d = {} (from there on every d agrees with d = {} on ≥ 99% of the area)",
            self.chosen_d, self.d_max
        )
    }
}
