// lob_gram: partial sums of the small matrix G = Aᵀ W B in f64 (the device LOBPCG's Gram and
// Rayleigh–Ritz matrices), stage 1 of 2: one partial per (row chunk, entry).
//
// A is columns a0 .. a0 + na and B columns b0 .. b0 + nb of column-major blocks with n_rows
// rows. mode bits 0-1 pick the weight W = diag(w): 0 → 1, 1 → mass, 2 → mass²; bit 2 (4): A is
// the constant vector (na = 1); bit 3 (8): only the diagonal G[q, q] (na = nb, `pairs` = na).
// Entry q of pairs = na × nb (row-major: a = q / nb, b = q % nb) of chunk g sums rows
// g * chunk .. min((g + 1) * chunk, n_rows) in order into partials[g * pairs + q].
// Dispatch: ceil(n_groups * pairs / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params    uniform     Params { n_rows, na, nb, a0, b0, chunk, n_groups, mode }
//   1 a         storage r   array<f64>
//   2 b         storage r   array<f64>
//   3 mass      storage r   array<f64>, n_rows
//   4 partials  storage rw  array<f64>, n_groups * pairs
// CPU twin: src/spectral/block.rs (`gram_cpu`). Stage 2: lob_gram_reduce.wgsl.

struct Params {
    n_rows: u32,
    na: u32,
    nb: u32,
    a0: u32,
    b0: u32,
    chunk: u32,
    n_groups: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> a: array<f64>;
@group(0) @binding(2) var<storage, read> b: array<f64>;
@group(0) @binding(3) var<storage, read> mass: array<f64>;
@group(0) @binding(4) var<storage, read_write> partials: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_gram(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    let diag = (params.mode & 8u) != 0u;
    var pairs = params.na * params.nb;
    if (diag) {
        pairs = params.na;
    }
    if (t >= pairs * params.n_groups) {
        return;
    }
    let g = t / pairs;
    let q = t % pairs;
    var ia = q / params.nb;
    var ib = q % params.nb;
    if (diag) {
        ia = q;
        ib = q;
    }
    let n = params.n_rows;
    let ones = (params.mode & 4u) != 0u;
    let weight = params.mode & 3u;
    let abase = (params.a0 + ia) * n;
    let bbase = (params.b0 + ib) * n;
    let start = g * params.chunk;
    let end = min(start + params.chunk, n);
    var acc: f64 = 0.0lf;
    for (var i = start; i < end; i = i + 1u) {
        var av: f64 = 1.0lf;
        if (!ones) {
            av = a[abase + i];
        }
        var w: f64 = 1.0lf;
        if (weight == 1u) {
            w = mass[i];
        } else if (weight == 2u) {
            w = mass[i] * mass[i];
        }
        acc = acc + av * w * b[bbase + i];
    }
    partials[g * pairs + q] = acc;
}
