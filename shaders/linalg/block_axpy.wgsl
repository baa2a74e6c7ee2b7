// block_axpy: Y = beta * Y + X C for blocks X (n_rows × n_in) and Y (n_rows × n_out) and a small
// coefficient matrix C (n_in × n_out): the Krylov solvers' subtract (w -= V c), scale and
// combine (V Y) steps in one kernel.
//
// One invocation computes one row i: for each output column c,
// Y[i, c] = beta * Y[i, c] + sum_k X[i, k] * C[k, c], summed over k in order.
// Blocks are row-major (X[i, k] = x[i * n_in + k]); C is row-major (C[k, c] = coef[k * n_out + c]).
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535
// (row = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_in, n_out, beta (f32) }
//   1 x       storage r   array<f32>, n_rows * n_in
//   2 coef    storage r   array<f32>, n_in * n_out
//   3 y       storage rw  array<f32>, n_rows * n_out
// CPU twin: src/linalg/block_axpy.rs (`cpu`).

struct Params {
    n_rows: u32,
    n_in: u32,
    n_out: u32,
    beta: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> coef: array<f32>;
@group(0) @binding(3) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn block_axpy(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_rows) {
        return;
    }
    for (var c = 0u; c < params.n_out; c = c + 1u) {
        var acc = params.beta * y[i * params.n_out + c];
        for (var k = 0u; k < params.n_in; k = k + 1u) {
            acc = acc + x[i * params.n_in + k] * coef[k * params.n_out + c];
        }
        y[i * params.n_out + c] = acc;
    }
}
