// lob_resid: the Ritz residuals R[:, c] = LX[:, c] − θ[c] M X[:, c] in f64, M = diag(mass).
//
// Blocks column-major with n_rows rows, n_cols columns. One invocation per row.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, _pad0, _pad1 }
//   1 theta   storage r   array<f64>, n_cols
//   2 mass    storage r   array<f64>, n_rows
//   3 lx      storage r   array<f64>, n_rows * n_cols
//   4 x       storage r   array<f64>, n_rows * n_cols
//   5 r       storage rw  array<f64>, n_rows * n_cols
// CPU twin: src/spectral/block.rs (`resid_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> theta: array<f64>;
@group(0) @binding(2) var<storage, read> mass: array<f64>;
@group(0) @binding(3) var<storage, read> lx: array<f64>;
@group(0) @binding(4) var<storage, read> x: array<f64>;
@group(0) @binding(5) var<storage, read_write> r: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_resid(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let at = c * n + i;
        r[at] = lx[at] - theta[c] * mass[i] * x[at];
    }
}
