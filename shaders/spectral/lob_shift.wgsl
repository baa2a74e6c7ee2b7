// lob_shift: Y[:, y0 + c] −= s[c] (f64): removes each column's M-mean, the Laplacian's zero
// mode, from the LOBPCG's start and search directions.
//
// Blocks column-major with n_rows rows. One invocation per row.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, y0, _pad0 }
//   1 s       storage r   array<f64>, n_cols
//   2 y       storage rw  array<f64>
// CPU twin: src/spectral/block.rs (`shift_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    y0: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> s: array<f64>;
@group(0) @binding(2) var<storage, read_write> y: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_shift(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let at = (params.y0 + c) * n + i;
        y[at] = y[at] - s[c];
    }
}
