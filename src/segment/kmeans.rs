//! k-means (Lloyd's algorithm) with deterministic k-means++ seeding and restarts.
//!
//! `points`: #N × d `f32`, row-major; `weights`: #N non-negative (vertex areas, say).
//! Returns labels (#N, in 0..k), centres (k × d row-major) and the weighted inertia.

use crate::testing::Rng;
use rayon::prelude::*;

/// Parameters of [`kmeans`].
#[derive(Clone, Debug)]
pub struct KmeansParams {
    /// Clusters.
    pub k: usize,
    /// Independent seedings; the lowest inertia wins.
    pub restarts: usize,
    /// Lloyd iterations at most per restart.
    pub max_iter: usize,
    /// Seed of the k-means++ sampling.
    pub seed: u64,
}

impl Default for KmeansParams {
    fn default() -> Self {
        KmeansParams {
            k: 6,
            restarts: 8,
            max_iter: 100,
            seed: 1,
        }
    }
}

/// A clustering.
#[derive(Clone, Debug)]
pub struct Clustering {
    /// #N cluster ids.
    pub labels: Vec<u32>,
    /// k × d centres, row-major.
    pub centres: Vec<f32>,
    /// Σ wᵢ ‖xᵢ − c(i)‖².
    pub inertia: f64,
    /// Lloyd iterations of the winning restart.
    pub iterations: usize,
}

fn dist2(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Nearest centre of every point (ties to the lower index): the assignment step.
pub fn assign(points: &[f32], d: usize, centres: &[f32]) -> Vec<u32> {
    points
        .par_chunks(d)
        .map(|p| {
            let mut best = (f32::INFINITY, 0u32);
            for (c, centre) in centres.chunks(d).enumerate() {
                let e = dist2(p, centre);
                if e < best.0 {
                    best = (e, c as u32);
                }
            }
            best.1
        })
        .collect()
}

/// Weighted means of the clusters (an empty cluster keeps its old centre): the update step.
pub fn update(points: &[f32], weights: &[f64], d: usize, labels: &[u32], centres: &mut [f32]) {
    let k = centres.len() / d;
    let mut sum = vec![0f64; k * d];
    let mut w = vec![0f64; k];
    for ((p, &l), &wi) in points.chunks(d).zip(labels).zip(weights) {
        let l = l as usize;
        w[l] += wi;
        for j in 0..d {
            sum[l * d + j] += wi * p[j] as f64;
        }
    }
    for c in 0..k {
        if w[c] > 0.0 {
            for j in 0..d {
                centres[c * d + j] = (sum[c * d + j] / w[c]) as f32;
            }
        }
    }
}

/// Clusters `points` (see the module docs).
pub fn kmeans(points: &[f32], d: usize, weights: &[f64], p: &KmeansParams) -> Clustering {
    let n = points.len() / d;
    assert_eq!(weights.len(), n, "one weight per point");
    assert!(n >= p.k && p.k > 0, "need at least k points");
    let mut best: Option<Clustering> = None;
    let mut rng = Rng(p.seed);
    for _ in 0..p.restarts.max(1) {
        // k-means++: the next centre is drawn with probability ∝ w·D².
        let first = (rng.next_f32() * n as f32) as usize % n;
        let mut centres: Vec<f32> = points[first * d..first * d + d].to_vec();
        let mut d2: Vec<f32> = points
            .par_chunks(d)
            .map(|x| dist2(x, &centres[..d]))
            .collect();
        while centres.len() < p.k * d {
            let total: f64 = d2.iter().zip(weights).map(|(&a, &w)| a as f64 * w).sum();
            let mut target = rng.next_f32() as f64 * total;
            let mut pick = n - 1;
            for (i, (&a, &w)) in d2.iter().zip(weights).enumerate() {
                target -= a as f64 * w;
                if target <= 0.0 {
                    pick = i;
                    break;
                }
            }
            let c = points[pick * d..pick * d + d].to_vec();
            d2.par_iter_mut()
                .zip(points.par_chunks(d))
                .for_each(|(e, x)| *e = e.min(dist2(x, &c)));
            centres.extend(c);
        }
        let mut labels = assign(points, d, &centres);
        let mut iterations = 0;
        for _ in 0..p.max_iter {
            iterations += 1;
            update(points, weights, d, &labels, &mut centres);
            let next = assign(points, d, &centres);
            let changed = next != labels;
            labels = next;
            if !changed {
                break;
            }
        }
        let inertia: f64 = points
            .chunks(d)
            .zip(&labels)
            .zip(weights)
            .map(|((x, &l), &w)| w * dist2(x, &centres[l as usize * d..l as usize * d + d]) as f64)
            .sum();
        if best.as_ref().is_none_or(|b| inertia < b.inertia) {
            best = Some(Clustering {
                labels,
                centres,
                inertia,
                iterations,
            });
        }
    }
    best.expect("at least one restart")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_separated_blobs_deterministically() {
        let mut r = Rng(3);
        let centres = [[0.0f32, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let mut pts = Vec::new();
        for c in &centres {
            for _ in 0..50 {
                pts.push(c[0] + r.next_f32() - 0.5);
                pts.push(c[1] + r.next_f32() - 0.5);
            }
        }
        let w = vec![1.0; 150];
        let p = KmeansParams {
            k: 3,
            ..Default::default()
        };
        let a = kmeans(&pts, 2, &w, &p);
        let b = kmeans(&pts, 2, &w, &p);
        assert_eq!(a.labels, b.labels, "deterministic for a seed");
        for blob in 0..3 {
            let l = &a.labels[blob * 50..blob * 50 + 50];
            assert!(l.iter().all(|&x| x == l[0]), "blob {blob} is one cluster");
        }
        assert!(a.inertia < 150.0 * 0.5);
    }

    #[test]
    fn assignment_breaks_ties_to_the_lower_centre() {
        let labels = assign(&[0.0, 0.0], 2, &[1.0, 0.0, -1.0, 0.0]);
        assert_eq!(labels, vec![0]);
    }
}
