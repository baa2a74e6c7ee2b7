// heat_reduce: stage 2 of heat_dot — out[c] = sum over g of partials[g * n_cols + c], in order
// of g, one invocation per column (at most 1024 partials each; no barriers, see heat_dot).
// Dispatch: ceil(n_cols / 64) workgroups of 64.
// Bindings (group 0):
//   0 params    uniform     Params { n_groups, n_cols, _pad0, _pad1 }
//   1 partials  storage r   array<f32>, n_groups * n_cols
//   2 out       storage rw  array<f32>, n_cols
// CPU twin: src/skin/gpu.rs (`dot_cpu`'s second stage).

struct Params {
    n_groups: u32,
    n_cols: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> partials: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn heat_reduce(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = gid.x;
    if (c >= params.n_cols) {
        return;
    }
    var acc = 0.0;
    for (var g = 0u; g < params.n_groups; g = g + 1u) {
        acc = acc + partials[g * params.n_cols + c];
    }
    out[c] = acc;
}
