// lob_cast_up: Y[:, y0 + c] = f64(X[:, c]): the f32 PCG solution into the f64 LOBPCG basis.
//
// Blocks column-major with n_rows rows, n_cols columns of X. One invocation per row.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, y0, _pad0 }
//   1 x       storage r   array<f32>, n_rows * n_cols
//   2 y       storage rw  array<f64>
// CPU twin: src/spectral/block.rs (`cast_up_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    y0: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read_write> y: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_cast_up(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        y[(params.y0 + c) * n + i] = f64(x[c * n + i]);
    }
}
