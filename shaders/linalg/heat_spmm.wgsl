// heat_spmm: Y = (A + diag(d)) X for the bone-heat system, one column per joint.
//
// Blocks are column-major: X[i, c] = x[c * n_rows + i]. One invocation computes row i for every
// column c: acc = sum over the stored a = A[i, j] of a * X[j, c] in CSR order, then
// Y[i, c] = acc + d[i] * X[i, c] (a thread per entry cost lavapipe 3x more invocations' overhead).
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535
// (i = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params   uniform     Params { n_rows, n_cols, _pad0, _pad1 }
//   1 row_ptr  storage r   array<u32>, n_rows + 1
//   2 col      storage r   array<u32>, nnz
//   3 val      storage r   array<f32>, nnz
//   4 diag     storage r   array<f32>, n_rows
//   5 x        storage r   array<f32>, n_rows * n_cols
//   6 y        storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/skin/gpu.rs (`spmm_cpu`).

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
@group(0) @binding(4) var<storage, read> diag: array<f32>;
@group(0) @binding(5) var<storage, read> x: array<f32>;
@group(0) @binding(6) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn heat_spmm(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    let k0 = row_ptr[i];
    let k1 = row_ptr[i + 1u];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let base = c * n;
        var acc = 0.0;
        for (var k = k0; k < k1; k = k + 1u) {
            acc = acc + val[k] * x[base + col[k]];
        }
        y[base + i] = acc + diag[i] * x[base + i];
    }
}
