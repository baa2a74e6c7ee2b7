// lob_prolong: Y = P C in f64, the LOBPCG's start: the coarse eigenvectors C (n_coarse × n_cols,
// column-major) prolongated by the smoothed aggregation P = (I − ω D⁻¹ L) P₀, P₀ the
// aggregate indicator (agg[i] is row i's aggregate), D = diag L, ω = 2/3 — applied through L
// and agg, never stored. L's values are f64(hi) + f64(lo), as in lob_spmm.
//
// Row i: t(j, c) = C[agg[j], c]; Y[i, c] = t(i, c) − ω / L_ii · sum over the row's entries of
// L_ij t(j, c) (CSR order) when L_ii > 0, else t(i, c). One invocation per row.
// Dispatch: ceil(n_rows / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params   uniform     Params { n_rows, n_coarse, n_cols, _pad0 }
//   1 row_ptr  storage r   array<u32>, n_rows + 1
//   2 col      storage r   array<u32>, nnz
//   3 hi       storage r   array<f32>, nnz
//   4 lo       storage r   array<f32>, nnz
//   5 agg      storage r   array<u32>, n_rows
//   6 coarse   storage r   array<f64>, n_coarse * n_cols
//   7 y        storage rw  array<f64>, n_rows * n_cols
// CPU twin: src/spectral/block.rs (`prolong_cpu`).

struct Params {
    n_rows: u32,
    n_coarse: u32,
    n_cols: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> hi: array<f32>;
@group(0) @binding(4) var<storage, read> lo: array<f32>;
@group(0) @binding(5) var<storage, read> agg: array<u32>;
@group(0) @binding(6) var<storage, read> coarse: array<f64>;
@group(0) @binding(7) var<storage, read_write> y: array<f64>;

@compute @workgroup_size(64, 1, 1)
fn lob_prolong(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    let n = params.n_rows;
    if (i >= n) {
        return;
    }
    let k0 = row_ptr[i];
    let k1 = row_ptr[i + 1u];
    var d: f64 = 0.0lf;
    for (var k = k0; k < k1; k = k + 1u) {
        if (col[k] == i) {
            d = f64(hi[k]) + f64(lo[k]);
        }
    }
    let omega: f64 = 2.0lf / 3.0lf;
    let nc = params.n_coarse;
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        let base = c * nc;
        var out = coarse[base + agg[i]];
        if (d > 0.0lf) {
            var acc: f64 = 0.0lf;
            for (var k = k0; k < k1; k = k + 1u) {
                acc = acc + (f64(hi[k]) + f64(lo[k])) * coarse[base + agg[col[k]]];
            }
            out = out - omega * acc / d;
        }
        y[c * n + i] = out;
    }
}
