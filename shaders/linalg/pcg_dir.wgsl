// pcg_dir: the next search direction for every column, p = z + beta p with
// beta = rz_new[c] / rz_old[c] (0 when rz_old[c] == 0).
//
// One invocation per row i, for every column c; entry t = c * n_rows + i (column-major blocks).
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params  uniform     Params { n_rows, n_cols, _pad0, _pad1 }
//   1 rz_new  storage r   array<f32>, n_cols
//   2 rz_old  storage r   array<f32>, n_cols
//   3 z       storage r   array<f32>, n_rows * n_cols
//   4 p       storage rw  array<f32>, n_rows * n_cols
// CPU twin: src/skin/gpu.rs (`dir_cpu`).

struct Params {
    n_rows: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rz_new: array<f32>;
@group(0) @binding(2) var<storage, read> rz_old: array<f32>;
@group(0) @binding(3) var<storage, read> z: array<f32>;
@group(0) @binding(4) var<storage, read_write> p: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn pcg_dir(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let t = c * n + i;
        var beta = 0.0;
        if (rz_old[c] != 0.0) {
            beta = rz_new[c] / rz_old[c];
        }
        p[t] = z[t] + beta * p[t];
    }
}
