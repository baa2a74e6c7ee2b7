// kmeans_assign: the assignment step of Lloyd's k-means, batched over restarts. For every point
// i and restart r, the nearest of the restart's k centres (squared Euclidean distance summed
// over the d coordinates in order; ties go to the lower centre index).
//
// One invocation per (restart, point): item = gid.x + gid.y * num_workgroups.x * 64,
// r = item / n_points, i = item % n_points.
// Layouts (row-major): points[i * d + j]; centres[(r * k + c) * d + j]; labels[r * n + i];
// best[r * n + i] = the squared distance to the chosen centre.
// Dispatch: ceil(n_points * n_restarts / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params   uniform     Params { n_points, d, k, n_restarts }
//   1 points   storage r   array<f32>, n_points * d
//   2 centres  storage r   array<f32>, n_restarts * k * d
//   3 labels   storage rw  array<u32>, n_restarts * n_points
//   4 best     storage rw  array<f32>, n_restarts * n_points
// CPU twin: src/segment/kmeans_gpu.rs (`assign_cpu`).

struct Params {
    n_points: u32,
    d: u32,
    k: u32,
    n_restarts: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> points: array<f32>;
@group(0) @binding(2) var<storage, read> centres: array<f32>;
@group(0) @binding(3) var<storage, read_write> labels: array<u32>;
@group(0) @binding(4) var<storage, read_write> best: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn kmeans_assign(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let item = gid.x + gid.y * nwg.x * 64u;
    if (item >= params.n_points * params.n_restarts) {
        return;
    }
    let r = item / params.n_points;
    let i = item % params.n_points;
    var best_d = 3.402823e38;
    var best_c = 0u;
    for (var c = 0u; c < params.k; c = c + 1u) {
        let base = (r * params.k + c) * params.d;
        var acc = 0.0;
        for (var j = 0u; j < params.d; j = j + 1u) {
            let e = points[i * params.d + j] - centres[base + j];
            acc = acc + e * e;
        }
        if (acc < best_d) {
            best_d = acc;
            best_c = c;
        }
    }
    labels[item] = best_c;
    best[item] = best_d;
}
