// kmeans_gather: the points and weights of one k-means run, gathered on the device from a table
// it already holds (the GPS embedding, #V × d row-major, and the vertex areas): for every
// t < n_points, points[t * d + j] = table[idx[t] * d + j] and weights[t] = area[idx[t]].
//
// One invocation per point t = gid.x + gid.y * num_workgroups.x * 64.
// Dispatch: ceil(n_points / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params   uniform     Params { n_points, d, k (unused), n_restarts (unused) }
//   1 idx      storage r   array<u32>, n_points
//   2 table    storage r   array<f32>, #V * d
//   3 area     storage r   array<f32>, #V
//   4 points   storage rw  array<f32>, n_points * d
//   5 weights  storage rw  array<f32>, n_points
// CPU twin: src/segment/kmeans.rs (`gather_cpu`).

struct Params {
    n_points: u32,
    d: u32,
    k: u32,
    n_restarts: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> idx: array<u32>;
@group(0) @binding(2) var<storage, read> table: array<f32>;
@group(0) @binding(3) var<storage, read> area: array<f32>;
@group(0) @binding(4) var<storage, read_write> points: array<f32>;
@group(0) @binding(5) var<storage, read_write> weights: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn kmeans_gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    if (t >= params.n_points) {
        return;
    }
    let v = idx[t];
    let d = params.d;
    for (var j = 0u; j < d; j = j + 1u) {
        points[t * d + j] = table[v * d + j];
    }
    weights[t] = area[v];
}
