// lob_combine: Y[:, y0 + c] = (accumulate ? Y[:, y0 + c] : 0) + sum over k of
// X[:, x0 + k] C[k, c], f64, for c < n_out, k < n_in: the device LOBPCG's basis changes
// (S C, S U, X − X_old G).
//
// Blocks column-major with n_rows rows; C row-major n_in × n_out. One invocation per row,
// k summed in order. X and Y are different buffers.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_in, n_out, x0, y0, accumulate, _pad0, _pad1 }
//   1 x       storage r   array<f64>
//   2 coef    storage r   array<f64>, n_in * n_out
//   3 y       storage rw  array<f64>
// CPU twin: src/spectral/block.rs (`combine_cpu`).

struct Params {
    n_rows: u32,
    n_in: u32,
    n_out: u32,
    x0: u32,
    y0: u32,
    accumulate: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<f64>;
@group(0) @binding(2) var<storage, read> coef: array<f64>;
@group(0) @binding(3) var<storage, read_write> y: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_combine(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_out; c = c + 1u) {
        let at = (params.y0 + c) * n + i;
        var acc: f64 = 0.0lf;
        if (params.accumulate != 0u) {
            acc = y[at];
        }
        for (var k = 0u; k < params.n_in; k = k + 1u) {
            acc = acc + x[(params.x0 + k) * n + i] * coef[k * params.n_out + c];
        }
        y[at] = acc;
    }
}
