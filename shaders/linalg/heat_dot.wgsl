// heat_dot: per-column inner products sum_i A[i, c] * B[i, c] of two column-major blocks
// (n_rows × n_cols), stage 1 of 2: partial sums. Stage 2 is linalg/mdot_reduce.wgsl.
//
// Invocation t = c * n_groups + g sums rows [g * chunk, min((g + 1) * chunk, n_rows)) of column
// c in order and writes partials[g * n_cols + c] (mdot_reduce's layout). No workgroup memory and
// no barriers: on lavapipe a barrier-tree reduction per workgroup cost ~8 ms per dispatch.
// Dispatch: ceil(n_groups * n_cols / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params    uniform     Params { n_rows, n_cols, chunk, n_groups }
//   1 a         storage r   array<f32>, n_rows * n_cols
//   2 b         storage r   array<f32>, n_rows * n_cols
//   3 partials  storage rw  array<f32>, n_groups * n_cols
// CPU twin: src/skin/gpu.rs (`dot_cpu`, same chunks and order).

struct Params {
    n_rows: u32,
    n_cols: u32,
    chunk: u32,
    n_groups: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read_write> partials: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn heat_dot(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    if (t >= params.n_groups * params.n_cols) {
        return;
    }
    let c = t / params.n_groups;
    let g = t - c * params.n_groups;
    let n = params.n_rows;
    let start = g * params.chunk;
    let end = min(start + params.chunk, n);
    var acc = 0.0;
    for (var i = start; i < end; i = i + 1u) {
        acc = acc + a[c * n + i] * b[c * n + i];
    }
    partials[g * params.n_cols + c] = acc;
}
