// cheb_step: one step of a Chebyshev three-term recurrence on A = M^{-1} L.
//
// One invocation computes one row i:
//   out[i] = alpha * inv_mass[i] * (sum_k val[k] * x[col[k]]) + beta * x[i] + gamma * prev[i]
// (the row sum in storage order), so that y_{j+1} = 2(cI - A) y_j / e - y_{j-1} is one dispatch.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535
// (row = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params    uniform     Params { n_rows, alpha, beta, gamma }
//   1 row_ptr   storage r   array<u32>, n_rows + 1
//   2 col       storage r   array<u32>, nnz
//   3 val       storage r   array<f32>, nnz (L)
//   4 inv_mass  storage r   array<f32>, n_rows (1 / M_ii)
//   5 x         storage r   array<f32>, n_rows
//   6 prev      storage r   array<f32>, n_rows
//   7 out       storage rw  array<f32>, n_rows
// CPU twin: src/spectral/cheb_step.rs (`cpu`).

struct Params {
    n_rows: u32,
    alpha: f32,
    beta: f32,
    gamma: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> val: array<f32>;
@group(0) @binding(4) var<storage, read> inv_mass: array<f32>;
@group(0) @binding(5) var<storage, read> x: array<f32>;
@group(0) @binding(6) var<storage, read> prev: array<f32>;
@group(0) @binding(7) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn cheb_step(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_rows) {
        return;
    }
    var acc = 0.0;
    for (var k = row_ptr[i]; k < row_ptr[i + 1u]; k = k + 1u) {
        acc = acc + val[k] * x[col[k]];
    }
    out[i] = params.alpha * inv_mass[i] * acc + params.beta * x[i] + params.gamma * prev[i];
}
