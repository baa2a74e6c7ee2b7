// mdot_reduce: stage 2 of mdot — sums the per-workgroup partials of each column.
//
// Workgroup c (one per column) sums partials[g * n_cols + c] over g: thread t adds g = t, t + 256,
// ...; the 256 sums are reduced in workgroup memory by halving strides; thread 0 writes out[c].
// Dispatch: n_cols workgroups of 256.
// Bindings (group 0):
//   0 params    uniform     Params { n_groups, n_cols, _pad0, _pad1 }
//   1 partials  storage r   array<f32>, n_groups * n_cols
//   2 out       storage rw  array<f32>, n_cols
// CPU twin: src/linalg/mdot_reduce.rs (`cpu`, same order).

struct Params {
    n_groups: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> partials: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

var<workgroup> scratch: array<f32, 256>;

@compute @workgroup_size(256, 1, 1)
fn mdot_reduce(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let c = wid.x;
    var acc = 0.0;
    if (c < params.n_cols) {
        for (var g = lid; g < params.n_groups; g = g + 256u) {
            acc = acc + partials[g * params.n_cols + c];
        }
    }
    scratch[lid] = acc;
    workgroupBarrier();
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            scratch[lid] = scratch[lid] + scratch[lid + stride];
        }
        workgroupBarrier();
    }
    if (lid == 0u && c < params.n_cols) {
        out[c] = scratch[0];
    }
}
