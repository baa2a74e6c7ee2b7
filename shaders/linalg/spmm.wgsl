// spmm: Y = A X for a CSR matrix A and a block X of n_cols ≤ 8 vectors, sharing one pass over A.
//
// One invocation computes one row i: for each stored a = A[i, j], acc[c] += a * X[j, c] for every
// column c; then Y[i, c] = acc[c]. Blocks are row-major: X[j, c] = x[j * n_cols + c].
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535
// (row = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params   uniform     Params { n_rows, n_cols (1..=8), _pad0, _pad1 }
//   1 row_ptr  storage r   array<u32>, n_rows + 1
//   2 col      storage r   array<u32>, nnz
//   3 val      storage r   array<f32>, nnz
//   4 x        storage r   array<f32>, n_rows * n_cols
//   5 y        storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/linalg/spmm.rs (`cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> val: array<f32>;
@group(0) @binding(4) var<storage, read> x: array<f32>;
@group(0) @binding(5) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn spmm(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_rows) {
        return;
    }
    let b = params.n_cols;
    var acc: array<f32, 8>;
    for (var k = row_ptr[i]; k < row_ptr[i + 1u]; k = k + 1u) {
        let a = val[k];
        let base = col[k] * b;
        for (var c = 0u; c < b; c = c + 1u) {
            acc[c] = acc[c] + a * x[base + c];
        }
    }
    for (var c = 0u; c < b; c = c + 1u) {
        y[i * b + c] = acc[c];
    }
}
