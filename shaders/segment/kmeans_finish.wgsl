// kmeans_finish: the update step of Lloyd's k-means, stage 2 of 2. Each centre coordinate
// becomes the sum of its blocks' partial sums (kmeans_update.wgsl) over the sum of their
// weights, both added in block order (f32); a centre with no weight keeps its position.
//
// One invocation per (restart, centre, coordinate): item = gid.x + gid.y * num_workgroups.x * 64,
// rc = item / d, j = item % d.
// Dispatch: ceil(n_restarts * k * d / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params    uniform     UpdateParams { n_points, d, k, n_restarts, n_blocks, _pad0..2 }
//   1 partials  storage r   array<f32>, n_restarts * k * n_blocks * 33
//   2 centres   storage rw  array<f32>, n_restarts * k * d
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
@group(0) @binding(1) var<storage, read> partials: array<f32>;
@group(0) @binding(2) var<storage, read_write> centres: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn kmeans_finish(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let item = gid.x + gid.y * nwg.x * 64u;
    let d = max(params.d, 1u);
    if (item >= params.n_restarts * params.k * d) {
        return;
    }
    let rc = item / d;
    let j = item % d;
    var sum = 0.0;
    var w = 0.0;
    for (var b = 0u; b < params.n_blocks; b = b + 1u) {
        let base = (rc * params.n_blocks + b) * 33u;
        sum = sum + partials[base + j];
        w = w + partials[base + 32u];
    }
    if (w > 0.0) {
        centres[rc * d + j] = sum / w;
    }
}
