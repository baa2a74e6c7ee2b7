//! Procedural fixtures for tests, benchmarks and fuzz targets: compiled for the crate's own unit
//! tests and with the `testing` feature (which the integration tests, benches and fuzz targets
//! enable), never in the normal build.
//!
//! All fixtures return `(positions #V × 3, triangles #F × 3)` with outward (counter-clockwise)
//! winding where the surface is closed.

use crate::mesh::refine::Soup;
use std::collections::HashMap;

/// Unit icosphere: the icosahedron subdivided `level` times (10·4^level + 2 vertices), closed
/// and manifold.
pub fn icosphere(level: u32) -> Soup {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut p: Vec<[f32; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        (p, f) = midpoint_subdivide(&p, &f);
    }
    for q in &mut p {
        let l = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        *q = [q[0] / l, q[1] / l, q[2] / l];
    }
    (p, f)
}

/// Splits every triangle into four at its edge midpoints (shared midpoints, so the result stays
/// conforming).
pub fn midpoint_subdivide(p: &[[f32; 3]], f: &[[u32; 3]]) -> Soup {
    let mut p = p.to_vec();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut out = Vec::with_capacity(4 * f.len());
    for t in f {
        let mut m = [0u32; 3];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            m[k] = *mid.entry(key).or_insert_with(|| {
                let (pa, pb) = (p[a as usize], p[b as usize]);
                p.push([
                    (pa[0] + pb[0]) * 0.5,
                    (pa[1] + pb[1]) * 0.5,
                    (pa[2] + pb[2]) * 0.5,
                ]);
                (p.len() - 1) as u32
            });
        }
        out.push([t[0], m[0], m[2]]);
        out.push([m[0], t[1], m[1]]);
        out.push([m[2], m[1], t[2]]);
        out.push([m[0], m[1], m[2]]);
    }
    (p, out)
}

/// Open cylinder along +Y (radius `r`, height `h`) with `segments` around and `rings` edge loops;
/// two boundary loops. With `capped`, each end is closed by a fan around a centre vertex.
pub fn cylinder(r: f32, h: f32, segments: u32, rings: u32, capped: bool) -> Soup {
    assert!(
        segments >= 3 && rings >= 2,
        "cylinder needs ≥ 3 segments and ≥ 2 rings"
    );
    let mut p = Vec::new();
    for j in 0..rings {
        let y = h * j as f32 / (rings - 1) as f32;
        for i in 0..segments {
            let a = std::f32::consts::TAU * i as f32 / segments as f32;
            p.push([r * a.cos(), y, -r * a.sin()]);
        }
    }
    let mut f = Vec::new();
    let idx = |i: u32, j: u32| j * segments + i % segments;
    for j in 0..rings - 1 {
        for i in 0..segments {
            f.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            f.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    if capped {
        let bottom = p.len() as u32;
        p.push([0.0, 0.0, 0.0]);
        let top = p.len() as u32;
        p.push([0.0, h, 0.0]);
        for i in 0..segments {
            f.push([bottom, idx(i + 1, 0), idx(i, 0)]);
            f.push([top, idx(i, rings - 1), idx(i + 1, rings - 1)]);
        }
    }
    (p, f)
}

/// Two disjoint icospheres (the second one shifted by 3 along x): a two-component mesh.
pub fn two_spheres(level: u32) -> Soup {
    let (mut p, mut f) = icosphere(level);
    let n = p.len() as u32;
    let (q, g) = icosphere(level);
    p.extend(q.iter().map(|v| [v[0] + 3.0, v[1], v[2]]));
    f.extend(g.iter().map(|t| t.map(|i| i + n)));
    (p, f)
}

/// An icosphere with every face whose centroid has z > `cut` removed: a mesh with a hole
/// (boundary loop). Unreferenced vertices are dropped.
pub fn sphere_with_hole(level: u32, cut: f32) -> Soup {
    let (p, f) = icosphere(level);
    let keep: Vec<[u32; 3]> = f
        .into_iter()
        .filter(|t| t.iter().map(|&i| p[i as usize][2]).sum::<f32>() / 3.0 <= cut)
        .collect();
    compact(&p, &keep)
}

/// Drops vertices no triangle uses, renumbering in order.
pub fn compact(p: &[[f32; 3]], f: &[[u32; 3]]) -> Soup {
    let mut map = vec![u32::MAX; p.len()];
    let mut q = Vec::new();
    for t in f {
        for &i in t {
            if map[i as usize] == u32::MAX {
                map[i as usize] = q.len() as u32;
                q.push(p[i as usize]);
            }
        }
    }
    (q, f.iter().map(|t| t.map(|i| map[i as usize])).collect())
}

/// Runs one loader on `bytes` the way `autorig info` would (parse, validate, clean) and returns
/// the one-line error or the cleaned vertex count. Shared by the fuzz targets (`fuzz/`) and the
/// corpus regression test, so both exercise exactly the same code; a panic anywhere inside is
/// the bug they look for.
pub fn exercise_loader(bytes: &[u8], format: crate::mesh::Format) -> Result<usize, String> {
    let name = match format {
        crate::mesh::Format::Obj => "fuzz.obj",
        crate::mesh::Format::Gltf => "fuzz.gltf",
        crate::mesh::Format::Glb => "fuzz.glb",
        crate::mesh::Format::Ply => "fuzz.ply",
        crate::mesh::Format::Stl => "fuzz.stl",
        crate::mesh::Format::Off => "fuzz.off",
        crate::mesh::Format::Fbx => "fuzz.fbx",
    };
    // A path that exists nowhere, so a .gltf's external buffer URIs resolve to nothing.
    let path = std::path::Path::new("/nonexistent-autorig-fuzz").join(name);
    let mesh = crate::Mesh::from_bytes(bytes, format, &path).map_err(|e| e.to_string())?;
    let cleaned = crate::mesh::clean::clean(&mesh);
    Ok(cleaned.positions.len())
}

/// The graph Laplacian of a w × h grid (4-neighbour, so w × 1 is a path): degree on the
/// diagonal, −1 per edge, singular (constants in the kernel). A sparse SPD test matrix once a
/// shift is added, for the linear-algebra tests.
pub fn grid_laplacian(w: usize, h: usize) -> crate::linalg::Csr {
    let n = w * h;
    let (mut row_ptr, mut col, mut val) = (vec![0u32], Vec::new(), Vec::new());
    for i in 0..n {
        let (x, y) = (i % w, i / w);
        let mut nb = Vec::with_capacity(5);
        if y > 0 {
            nb.push(i - w);
        }
        if x > 0 {
            nb.push(i - 1);
        }
        nb.push(i);
        if x + 1 < w {
            nb.push(i + 1);
        }
        if y + 1 < h {
            nb.push(i + w);
        }
        let deg = nb.len() as f64 - 1.0;
        for j in nb {
            col.push(j as u32);
            val.push(if j == i { deg } else { -1.0 });
        }
        row_ptr.push(col.len() as u32);
    }
    crate::linalg::Csr {
        n,
        row_ptr,
        col,
        val,
    }
}
