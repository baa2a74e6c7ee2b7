// mg_inject: the first half of the V-cycle's prolongation (src/linalg/multigrid.rs):
// u[c * n_fine + i] = xc[c * n_coarse + agg[i]] (u = P0 xc).
// One invocation per fine row, every column.
// Dispatch: ceil(n_fine / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_fine, n_coarse, n_cols, mode }
//   1 agg     storage r   array<u32>, n_fine
//   2 xc      storage r   array<f32>, n_coarse * n_cols
//   3 u       storage rw  array<f32>, n_fine * n_cols
// CPU twin: src/linalg/multigrid.rs (`inject_cpu`).

struct Params {
    n_fine: u32,
    n_coarse: u32,
    n_cols: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> agg: array<u32>;
@group(0) @binding(2) var<storage, read> xc: array<f32>;
@group(0) @binding(3) var<storage, read_write> u: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn mg_inject(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_fine;
    if (i >= n) {
        return;
    }
    let a = agg[i];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        u[c * n + i] = xc[c * params.n_coarse + a];
    }
}
