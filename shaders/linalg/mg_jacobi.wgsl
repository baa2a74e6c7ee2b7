// mg_jacobi: the multigrid V-cycle's ℓ1-Jacobi smoothing (src/linalg/multigrid.rs).
//
// Per entry t = c * n_fine + i (column-major): mode 0: x[t] = smoother[i] * b[t] (from zero);
// mode 1: x[t] += smoother[i] * (b[t] - y[t]) (y = A x). One invocation per row, every column.
// Dispatch: ceil(n_fine / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_fine, n_coarse, n_cols, mode }
//   1 smoother  storage r   array<f32>, n_fine
//   2 b       storage r   array<f32>, n_fine * n_cols
//   3 y       storage r   array<f32>, n_fine * n_cols
//   4 x       storage rw  array<f32>, n_fine * n_cols
// CPU twin: src/linalg/multigrid.rs (`jacobi_cpu`).

struct Params {
    n_fine: u32,
    n_coarse: u32,
    n_cols: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> smoother: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read> y: array<f32>;
@group(0) @binding(4) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn mg_jacobi(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_fine;
    if (i >= n) {
        return;
    }
    let s = smoother[i];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let t = c * n + i;
        if (params.mode == 0u) {
            x[t] = s * b[t];
        } else {
            x[t] = x[t] + s * (b[t] - y[t]);
        }
    }
}
