// mg_dense: the V-cycle's coarsest level (src/linalg/multigrid.rs): x = inv b per column, inv
// the level's stored inverse (row-major n_coarse x n_coarse):
// x[c * n + i] = sum over j in order of inv[i * n + j] * b[c * n + j].
// One invocation per row, every column.
// Dispatch: ceil(n_coarse / 64) workgroups of 64.
// Bindings (group 0):
//   0 params  uniform     Params { n_fine, n_coarse, n_cols, mode }   (n_fine = n_coarse = n)
//   1 inv     storage r   array<f32>, n * n
//   2 b       storage r   array<f32>, n * n_cols
//   3 x       storage rw  array<f32>, n * n_cols
// CPU twin: src/linalg/multigrid.rs (`dense_cpu`).

struct Params {
    n_fine: u32,
    n_coarse: u32,
    n_cols: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> inv: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn mg_dense(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_coarse;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        var acc = 0.0;
        for (var j = 0u; j < n; j = j + 1u) {
            acc = acc + inv[i * n + j] * b[c * n + j];
        }
        x[c * n + i] = acc;
    }
}
