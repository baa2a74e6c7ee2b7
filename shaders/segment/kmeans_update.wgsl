// kmeans_update: the update step of Lloyd's k-means, batched over restarts. Each centre becomes
// the weighted mean of the points assigned to it; a centre with no weight keeps its position.
//
// One workgroup of 64 per (restart, centre): wg = wid.x + wid.y * num_workgroups.x,
// r = wg / k, c = wg % k. Thread t sums w·x over points t, t + 64, t + 128, ... whose label is
// c (in that order, f32), then the 64 partial sums are reduced pairwise in shared memory
// (stride 32, 16, ..., 1), then centre = sum / weight.
// Layouts as in kmeans_assign: points[i * d + j], weights[i], labels[r * n + i],
// centres[(r * k + c) * d + j]. d ≤ 32.
// Dispatch: n_restarts * k workgroups, spilling into y above 65535.
// Bindings (group 0):
//   0 params   uniform     Params { n_points, d, k, n_restarts }
//   1 points   storage r   array<f32>, n_points * d
//   2 weights  storage r   array<f32>, n_points
//   3 labels   storage r   array<u32>, n_restarts * n_points
//   4 centres  storage rw  array<f32>, n_restarts * k * d
// CPU twin: src/segment/kmeans_gpu.rs (`update_cpu`).

struct Params {
    n_points: u32,
    d: u32,
    k: u32,
    n_restarts: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> points: array<f32>;
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var<storage, read> labels: array<u32>;
@group(0) @binding(4) var<storage, read_write> centres: array<f32>;

// 64 threads × (32 coordinates + the weight).
var<workgroup> partial: array<f32, 2112>;

@compute @workgroup_size(64, 1, 1)
fn kmeans_update(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let wg = wid.x + wid.y * nwg.x;
    let in_range = wg < params.n_restarts * params.k;
    let r = wg / max(params.k, 1u);
    let c = wg % max(params.k, 1u);
    let t = lid.x;
    let stride = 33u;
    for (var j = 0u; j < stride; j = j + 1u) {
        partial[t * stride + j] = 0.0;
    }
    if (in_range) {
        for (var i = t; i < params.n_points; i = i + 64u) {
            if (labels[r * params.n_points + i] == c) {
                let w = weights[i];
                for (var j = 0u; j < params.d; j = j + 1u) {
                    partial[t * stride + j] = partial[t * stride + j] + w * points[i * params.d + j];
                }
                partial[t * stride + 32u] = partial[t * stride + 32u] + w;
            }
        }
    }
    workgroupBarrier();
    for (var s = 32u; s > 0u; s = s / 2u) {
        if (t < s) {
            for (var j = 0u; j < stride; j = j + 1u) {
                partial[t * stride + j] = partial[t * stride + j] + partial[(t + s) * stride + j];
            }
        }
        workgroupBarrier();
    }
    if (in_range && t == 0u) {
        let w = partial[32u];
        if (w > 0.0) {
            for (var j = 0u; j < params.d; j = j + 1u) {
                centres[(r * params.k + c) * params.d + j] = partial[j] / w;
            }
        }
    }
}
