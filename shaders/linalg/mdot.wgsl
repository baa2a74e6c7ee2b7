// mdot: weighted inner products of a block with a vector, stage 1 of 2 (per-workgroup partials).
//
// For every column c of the block X (n_rows × n_cols ≤ 8, row-major) computes
// sum_i X[i, c] * y[i] * w[i]: the M-inner products <X_c, y>_M with w = diag(M).
// One workgroup g covers rows [g * 256 * per_thread, (g + 1) * 256 * per_thread): thread t adds
// rows g*256*per_thread + s*256 + t for s < per_thread, then the 256 thread sums are reduced in
// workgroup memory by halving strides (128, 64, ..., 1); thread 0 writes partials[g * n_cols + c].
// Stage 2 is mdot_reduce.wgsl.
// Dispatch: n_groups = ceil(n_rows / (256 * per_thread)) workgroups of 256 (≤ 65535, in x).
// Bindings (group 0):
//   0 params    uniform     Params { n_rows, n_cols (1..=8), per_thread, n_groups }
//   1 x         storage r   array<f32>, n_rows * n_cols
//   2 y         storage r   array<f32>, n_rows
//   3 w         storage r   array<f32>, n_rows
//   4 partials  storage rw  array<f32>, n_groups * n_cols
// CPU twin: src/linalg/mdot.rs (`cpu`, same grouping and reduction order).

struct Params {
    n_rows: u32,
    n_cols: u32,
    per_thread: u32,
    n_groups: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> y: array<f32>;
@group(0) @binding(3) var<storage, read> w: array<f32>;
@group(0) @binding(4) var<storage, read_write> partials: array<f32>;

var<workgroup> scratch: array<f32, 2048>;

@compute @workgroup_size(256, 1, 1)
fn mdot(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = wid.x;
    let b = params.n_cols;
    var acc: array<f32, 8>;
    let start = g * 256u * params.per_thread;
    for (var s = 0u; s < params.per_thread; s = s + 1u) {
        let i = start + s * 256u + lid;
        if (i < params.n_rows) {
            let yw = y[i] * w[i];
            for (var c = 0u; c < b; c = c + 1u) {
                acc[c] = acc[c] + x[i * b + c] * yw;
            }
        }
    }
    for (var c = 0u; c < 8u; c = c + 1u) {
        scratch[lid * 8u + c] = acc[c];
    }
    workgroupBarrier();
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            for (var c = 0u; c < 8u; c = c + 1u) {
                scratch[lid * 8u + c] = scratch[lid * 8u + c] + scratch[(lid + stride) * 8u + c];
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u && g < params.n_groups) {
        for (var c = 0u; c < b; c = c + 1u) {
            partials[g * b + c] = scratch[c];
        }
    }
}
