//! Closest points on triangles (Ericson, Real-Time Collision Detection, 5.1.5), in f64.

use glam::DVec3;

/// The point of triangle (a, b, c) closest to `p`, and its barycentric coordinates (weights of
/// a, b, c, summing to 1). A degenerate triangle (no area, so no interior region) gives its
/// corner nearest to `p`.
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if denom <= 0.0 || !denom.is_finite() {
        let d = [ap, bp, cp].map(|e| e.length_squared());
        let k = (0..3).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap_or(0);
        let mut bary = [0.0; 3];
        bary[k] = 1.0;
        return ([a, b, c][k], bary);
    }
    let inv = 1.0 / denom;
    let (v, w) = (vb * inv, vc * inv);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        // Above the interior: the foot of the perpendicular.
        let (q, w) = closest_on_triangle(DVec3::new(0.25, 0.25, 2.0), a, b, c);
        assert!((w[0] - 0.5).abs() < 1e-12 && (w[1] - 0.25).abs() < 1e-12);
        assert!((q - DVec3::new(0.25, 0.25, 0.0)).length() < 1e-12);
        // Beyond a corner, beyond an edge.
        assert_eq!(
            closest_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c).1,
            [1.0, 0.0, 0.0]
        );
        let (q, w) = closest_on_triangle(DVec3::new(1.0, 1.0, 0.0), a, b, c);
        assert!((w[1] - 0.5).abs() < 1e-12 && (w[2] - 0.5).abs() < 1e-12);
        assert!((q - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-12);
        // A degenerate triangle: the nearest corner.
        let (q, w) = closest_on_triangle(DVec3::new(2.0, 0.1, 0.0), a, b, 2.0 * b);
        assert_eq!((q, w), (2.0 * b, [0.0, 0.0, 1.0]));
    }
}
