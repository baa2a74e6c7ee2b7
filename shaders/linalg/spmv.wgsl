// spmv: y = A x for a CSR matrix A (f32 values, u32 indices).
//
// One invocation computes one row: y[i] = sum_k val[k] * x[col[k]] for k in row_ptr[i]..row_ptr[i+1],
// accumulated in f32 in storage order.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y when above 65535
// (row = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params   uniform     Params { n_rows, _pad0..2 }
//   1 row_ptr  storage r   array<u32>, n_rows + 1
//   2 col      storage r   array<u32>, nnz
//   3 val      storage r   array<f32>, nnz
//   4 x        storage r   array<f32>, n_rows
//   5 y        storage rw  array<f32>, n_rows
// CPU twin: src/linalg/spmv.rs (`cpu`).

struct Params {
    n_rows: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> val: array<f32>;
@group(0) @binding(4) var<storage, read> x: array<f32>;
@group(0) @binding(5) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn spmv(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_rows) {
        return;
    }
    var acc = 0.0;
    for (var k = row_ptr[i]; k < row_ptr[i + 1u]; k = k + 1u) {
        acc = acc + val[k] * x[col[k]];
    }
    y[i] = acc;
}
