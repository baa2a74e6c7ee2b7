// kmeans_update: the update step of Lloyd's k-means, batched over restarts, stage 1 of 2:
// weighted partial sums per block of BLOCK = 4096 points. Stage 2 (kmeans_finish.wgsl) adds the
// blocks up in order and divides.
//
// One workgroup of 64 per (restart, centre, block): wg = wid.x + wid.y * num_workgroups.x,
// rc = wg / n_blocks, b = wg % n_blocks, r = rc / k, c = rc % k. Thread t sums w·x and w over
// the points b * BLOCK + t, + 64, + 128, ... of the block whose label is c (in that order, f32),
// then the 64 partial sums are reduced pairwise in shared memory (stride 32, 16, ..., 1) and
// written to partials[(rc * n_blocks + b) * 33 + j] (j < 32: coordinates, j = 32: weight).
// Blocks keep every invocation's loops short: a thread striding over all points disagreed with
// the twin on lavapipe from about 500k points (300k agreed), consistent with llvmpipe's limit
// of 65 535 loop iterations per invocation.
// Layouts as in kmeans_assign: points[i * d + j], weights[i], labels[r * n + i]. d ≤ 32.
// Dispatch: n_restarts * k * n_blocks workgroups, spilling into y above 65535.
// Bindings (group 0):
//   0 params    uniform     UpdateParams { n_points, d, k, n_restarts, n_blocks, _pad0..2 }
//   1 points    storage r   array<f32>, n_points * d
//   2 weights   storage r   array<f32>, n_points
//   3 labels    storage r   array<u32>, n_restarts * n_points
//   4 partials  storage rw  array<f32>, n_restarts * k * n_blocks * 33
// CPU twin: src/segment/kmeans_gpu.rs (`update_cpu`).

struct UpdateParams {
    n_points: u32,
    d: u32,
    k: u32,
    n_restarts: u32,
    n_blocks: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: UpdateParams;
@group(0) @binding(1) var<storage, read> points: array<f32>;
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var<storage, read> labels: array<u32>;
@group(0) @binding(4) var<storage, read_write> partials: array<f32>;

// 64 threads × (32 coordinates + the weight).
var<workgroup> partial: array<f32, 2112>;

const BLOCK: u32 = 4096u;

@compute @workgroup_size(64, 1, 1)
fn kmeans_update(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let wg = wid.x + wid.y * nwg.x;
    let nb = max(params.n_blocks, 1u);
    let in_range = wg < params.n_restarts * params.k * nb;
    let rc = wg / nb;
    let b = wg % nb;
    let r = rc / max(params.k, 1u);
    let c = rc % max(params.k, 1u);
    let t = lid.x;
    let stride = 33u;
    for (var j = 0u; j < stride; j = j + 1u) {
        partial[t * stride + j] = 0.0;
    }
    if (in_range) {
        let end = min((b + 1u) * BLOCK, params.n_points);
        for (var i = b * BLOCK + t; i < end; i = i + 64u) {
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
    if (in_range && t < stride) {
        partials[(rc * nb + b) * stride + t] = partial[t];
    }
}
