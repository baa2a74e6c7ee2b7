// lob_cast_down: Y[:, c] = f32(X[:, idx[c]]): the LOBPCG's unconverged residual columns, as the
// f32 right-hand sides of the device PCG.
//
// Blocks column-major with n_rows rows; Y has n_cols columns. One invocation per row.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, _pad0, _pad1 }
//   1 idx     storage r   array<u32>, n_cols
//   2 x       storage r   array<f64>
//   3 y       storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/spectral/block.rs (`cast_down_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> idx: array<u32>;
@group(0) @binding(2) var<storage, read> x: array<f64>;
@group(0) @binding(3) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn lob_cast_down(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        y[c * n + i] = f32(x[idx[c] * n + i]);
    }
}
