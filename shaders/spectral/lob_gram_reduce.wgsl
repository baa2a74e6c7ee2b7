// lob_gram_reduce: stage 2 of lob_gram, out[q] = sum over g of partials[g * pairs + q], in
// order of g (f64).
// Dispatch: ceil(pairs / 64) workgroups of 64.
// Bindings (group 0):
//   0 params    uniform     Params { pairs, n_groups, _pad0, _pad1 }
//   1 partials  storage r   array<f64>, n_groups * pairs
//   2 out       storage rw  array<f64>, pairs
// CPU twin: src/spectral/block.rs (`gram_cpu`).

struct Params {
    pairs: u32,
    n_groups: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> partials: array<f64>;
@group(0) @binding(2) var<storage, read_write> out: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_gram_reduce(@builtin(global_invocation_id) gid: vec3<u32>) {
    let q = gid.x;
    if (q >= params.pairs) {
        return;
    }
    var acc: f64 = 0.0lf;
    for (var g = 0u; g < params.n_groups; g = g + 1u) {
        acc = acc + partials[g * params.pairs + q];
    }
    out[q] = acc;
}
