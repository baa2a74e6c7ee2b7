// mg_correct: the second half of the V-cycle's prolongation (src/linalg/multigrid.rs):
// x[t] += u[t] - pinv[i] * v[t] (u = P0 xc, v = A u: x += P xc).
// One invocation per row, every column (t = c * n_fine + i).
// Dispatch: ceil(n_fine / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_fine, n_coarse, n_cols, mode }
//   1 pinv    storage r   array<f32>, n_fine
//   2 u       storage r   array<f32>, n_fine * n_cols
//   3 v       storage r   array<f32>, n_fine * n_cols
//   4 x       storage rw  array<f32>, n_fine * n_cols
// CPU twin: src/linalg/multigrid.rs (`correct_cpu`).

struct Params {
    n_fine: u32,
    n_coarse: u32,
    n_cols: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pinv: array<f32>;
@group(0) @binding(2) var<storage, read> u: array<f32>;
@group(0) @binding(3) var<storage, read> v: array<f32>;
@group(0) @binding(4) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn mg_correct(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_fine;
    if (i >= n) {
        return;
    }
    let s = pinv[i];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let t = c * n + i;
        x[t] = x[t] + (u[t] - s * v[t]);
    }
}
