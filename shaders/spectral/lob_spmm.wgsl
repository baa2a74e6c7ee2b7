// lob_spmm: Y = L X in f64 for the device LOBPCG, L's values held as two f32 arrays
// (v = f64(hi) + f64(lo): hi is the f32 L the PCG binds, lo the rounding error, 48 bits in all).
//
// Blocks are column-major with n_rows rows: X[i, c] = x[c * n_rows + i]. One invocation computes
// row i of columns y0 .. y0 + n_cols of Y from columns x0 .. x0 + n_cols of X, summing the
// row's entries in CSR order.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535
// (i = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params   uniform     Params { n_rows, n_cols, x0, y0 }
//   1 row_ptr  storage r   array<u32>, n_rows + 1
//   2 col      storage r   array<u32>, nnz
//   3 hi       storage r   array<f32>, nnz
//   4 lo       storage r   array<f32>, nnz
//   5 x        storage r   array<f64>
//   6 y        storage rw  array<f64>
// CPU twin: src/spectral/block.rs (`spmm_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    x0: u32,
    y0: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> hi: array<f32>;
@group(0) @binding(4) var<storage, read> lo: array<f32>;
@group(0) @binding(5) var<storage, read> x: array<f64>;
@group(0) @binding(6) var<storage, read_write> y: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_spmm(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    let k0 = row_ptr[i];
    let k1 = row_ptr[i + 1u];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let xb = (params.x0 + c) * n;
        var acc: f64 = 0.0lf;
        for (var k = k0; k < k1; k = k + 1u) {
            acc = acc + (f64(hi[k]) + f64(lo[k])) * x[xb + col[k]];
        }
        y[(params.y0 + c) * n + i] = acc;
    }
}
