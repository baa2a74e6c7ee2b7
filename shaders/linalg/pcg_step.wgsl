// pcg_step: one conjugate-gradient update for every column of the bone-heat system at once.
//
// One invocation per row i, for every column c; per entry t = c * n_rows + i (column-major):
//   alpha = rz[c] / pap[c]   (0 when pap[c] <= 0 or rz[c] == 0: a converged column stays put)
//   x[t] += alpha * p[t];  r[t] -= alpha * ap[t];  z[t] = r[t] * inv_diag[i]   (Jacobi)
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params    uniform     Params { n_rows, n_cols, _pad0, _pad1 }
//   1 rz        storage r   array<f32>, n_cols   (r·z of the current residual)
//   2 pap       storage r   array<f32>, n_cols   (p·Ap)
//   3 p         storage r   array<f32>, n_rows * n_cols
//   4 ap        storage r   array<f32>, n_rows * n_cols
//   5 inv_diag  storage r   array<f32>, n_rows
//   6 x         storage rw  array<f32>, n_rows * n_cols
//   7 r         storage rw  array<f32>, n_rows * n_cols
//   8 z         storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/skin/gpu.rs (`step_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rz: array<f32>;
@group(0) @binding(2) var<storage, read> pap: array<f32>;
@group(0) @binding(3) var<storage, read> p: array<f32>;
@group(0) @binding(4) var<storage, read> ap: array<f32>;
@group(0) @binding(5) var<storage, read> inv_diag: array<f32>;
@group(0) @binding(6) var<storage, read_write> x: array<f32>;
@group(0) @binding(7) var<storage, read_write> r: array<f32>;
@group(0) @binding(8) var<storage, read_write> z: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn pcg_step(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    let s = inv_diag[i];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let t = c * n + i;
        var alpha = 0.0;
        if (pap[c] > 0.0 && rz[c] != 0.0) {
            alpha = rz[c] / pap[c];
        }
        x[t] = x[t] + alpha * p[t];
        let rt = r[t] - alpha * ap[t];
        r[t] = rt;
        z[t] = rt * s;
    }
}
