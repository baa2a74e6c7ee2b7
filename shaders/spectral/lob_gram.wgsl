// lob_gram: partial sums of the small matrix G = Aᵀ W B in f64 (the device LOBPCG's Gram and
// Rayleigh–Ritz matrices), stage 1 of 2: one partial per (row chunk, entry).
//
// A is columns a0 .. a0 + na and B columns b0 .. b0 + nb of column-major blocks with n_rows
// rows. mode bits 0-1 pick the weight W = diag(w): 0 → 1, 1 → mass, 2 → mass²; bit 2 (4): A is
// the constant vector (na = 1); bit 3 (8): only the diagonal G[q, q] (na = nb, `pairs` = na);
// bit 4 (16): only the lower triangle b ≤ a (G symmetric: the caller mirrors it; the entries
// above the diagonal are not written).
// Entry (a, b) of chunk g sums rows g * chunk .. min((g + 1) * chunk, n_rows) in order into
// partials[g * pairs + q], q = a * nb + b (pairs = na * nb; with bit 3, q = a, pairs = na).
// One invocation computes a tile of up to 16 entries of one row a of G: it reads A[i, a] and
// the weight once per row i and B[i, b] once per entry (the first version read all three per
// entry). Invocation t: g = t / (na * tiles), then a and the tile, tiles = ceil(nb / 16)
// (bit 3: one tile of the one entry b = a).
// Dispatch: ceil(n_groups * na * tiles / 64) workgroups of 64, spilling into y above 65535.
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

const TILE: u32 = 16u;

@compute @workgroup_size(64, 1, 1)
fn lob_gram(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    let diag = (params.mode & 8u) != 0u;
    let lower = (params.mode & 16u) != 0u;
    var tiles = (params.nb + TILE - 1u) / TILE;
    var pairs = params.na * params.nb;
    if (diag) {
        tiles = 1u;
        pairs = params.na;
    }
    let items = params.na * tiles;
    if (t >= items * params.n_groups) {
        return;
    }
    let g = t / items;
    let ia = (t % items) / tiles;
    let tile = (t % items) % tiles;
    // The tile's entries b0t .. b1t of row ia.
    var b0t = tile * TILE;
    var b1t = min(b0t + TILE, params.nb);
    if (diag) {
        b0t = ia;
        b1t = ia + 1u;
    }
    if (lower) {
        b1t = min(b1t, ia + 1u);
    }
    if (b0t >= b1t) {
        return;
    }
    let n = params.n_rows;
    let ones = (params.mode & 4u) != 0u;
    let weight = params.mode & 3u;
    let abase = (params.a0 + ia) * n;
    let start = g * params.chunk;
    let end = min(start + params.chunk, n);
    var acc: array<f64, 16>;
    for (var j = 0u; j < TILE; j = j + 1u) {
        acc[j] = 0.0lf;
    }
    let width = b1t - b0t;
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
        let aw = av * w;
        for (var j = 0u; j < width; j = j + 1u) {
            acc[j] = acc[j] + aw * b[(params.b0 + b0t + j) * n + i];
        }
    }
    for (var j = 0u; j < width; j = j + 1u) {
        var q = ia * params.nb + b0t + j;
        if (diag) {
            q = ia;
        }
        partials[g * pairs + q] = acc[j];
    }
}
