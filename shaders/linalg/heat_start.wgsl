// heat_start: the bone-heat CG's start on the device from a compact description
// (src/linalg/pcg.rs, `System::solve_indicator`): row i lists k_i columns (its nearest bones);
// x0 = 1/k_i in those columns where d[i] > 0 (else 0), b = d * x0, so r0 = b - A x0.
// mode 0: x[c * n + i] = x0 for the batch's columns c0 .. c0 + n_cols.
// mode 1: r[t] = d[i] * x[t] - y[t], with y = A x0 from heat_spmm.
// One invocation per row, every column of the batch.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, c0, mode }
//   1 ptr     storage r   array<u32>, n_rows + 1
//   2 cols    storage r   array<u32>, ptr[n_rows]
//   3 diag    storage r   array<f32>, n_rows
//   4 y       storage r   array<f32>, n_rows * n_cols
//   5 x       storage rw  array<f32>, n_rows * n_cols
//   6 r       storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/linalg/pcg.rs (`start_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    c0: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> ptr: array<u32>;
@group(0) @binding(2) var<storage, read> cols: array<u32>;
@group(0) @binding(3) var<storage, read> diag: array<f32>;
@group(0) @binding(4) var<storage, read> y: array<f32>;
@group(0) @binding(5) var<storage, read_write> x: array<f32>;
@group(0) @binding(6) var<storage, read_write> r: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn heat_start(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    let nc = params.n_cols;
    if (params.mode == 0u) {
        for (var c = 0u; c < nc; c = c + 1u) {
            x[c * n + i] = 0.0;
        }
        let k0 = ptr[i];
        let k1 = ptr[i + 1u];
        if (diag[i] > 0.0 && k1 > k0) {
            let v = 1.0 / f32(k1 - k0);
            for (var k = k0; k < k1; k = k + 1u) {
                let j = cols[k];
                if (j >= params.c0 && j < params.c0 + nc) {
                    x[(j - params.c0) * n + i] = v;
                }
            }
        }
    } else {
        let d = diag[i];
        for (var c = 0u; c < nc; c = c + 1u) {
            let t = c * n + i;
            r[t] = d * x[t] - y[t];
        }
    }
}
