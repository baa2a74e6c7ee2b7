//! The f64 block kernels of the device-resident LOBPCG ([`super::gpu`]), for adapters with
//! `SHADER_F64` ([`crate::gpu::GpuContext::f64`]), each with its CPU twin.
//!
//! Blocks are column-major with n rows (column c of a block is `c·n .. (c + 1)·n`); a kernel
//! names the columns it reads and writes by offsets, so one buffer holds the whole search
//! space [X, W, P]. L's values are two f32 arrays, v = f64(hi) + f64(lo) (48 significant bits,
//! 4e-15 relative): hi is the f32 L the PCG preconditioner already binds
//! ([`crate::linalg::pcg`]), so the f64 operator costs 4 more bytes a non-zero, not 8.
//!
//! | kernel | computes |
//! |---|---|
//! | `lob_spmm` | Y = L X |
//! | `lob_gram`, `lob_gram_reduce` | G = Aᵀ W B (W = 1, M or M²; A may be the constant; or only diag G) |
//! | `lob_combine` | Y = (Y) + X C, C small |
//! | `lob_resid` | R = LX − M X Θ |
//! | `lob_cast_down`, `lob_cast_up` | f64 columns → f32 PCG right-hand sides, and back |
//! | `lob_shift` | Y[:, c] −= s\[c\] (the zero mode's removal) |
//! | `lob_prolong` | Y = P C, the coarse start prolongated |
//! | `lob_gps` | the GPS embedding, row-major f32 |

use crate::gpu::{Binding, KernelDesc};

/// Params of `lob_spmm`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SpmmParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns computed.
    pub n_cols: u32,
    /// First column of X read.
    pub x0: u32,
    /// First column of Y written.
    pub y0: u32,
}

/// Params of `lob_resid`, `lob_cast_down` and `lob_gps`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ColsParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns.
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Params of `lob_cast_up` and `lob_shift`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct OffsetParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns.
    pub n_cols: u32,
    /// First column of Y written.
    pub y0: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
}

/// Params of `lob_gram`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GramParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns of A.
    pub na: u32,
    /// Columns of B.
    pub nb: u32,
    /// First column of A.
    pub a0: u32,
    /// First column of B.
    pub b0: u32,
    /// Rows per partial sum.
    pub chunk: u32,
    /// Partial sums per entry.
    pub n_groups: u32,
    /// Weight (bits 0-1: 1, M, M²), A constant (4), diagonal only (8), lower triangle only
    /// (16): [`GramMode`].
    pub mode: u32,
}

/// Params of `lob_gram_reduce`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ReduceParams {
    /// Entries.
    pub pairs: u32,
    /// Partial sums per entry.
    pub n_groups: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Params of `lob_combine`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CombineParams {
    /// Rows.
    pub n_rows: u32,
    /// Columns of X combined (rows of C).
    pub n_in: u32,
    /// Columns of Y written (columns of C).
    pub n_out: u32,
    /// First column of X.
    pub x0: u32,
    /// First column of Y.
    pub y0: u32,
    /// 1: Y += X C; 0: Y = X C.
    pub accumulate: u32,
    /// Padding to 32 bytes.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Params of `lob_prolong`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ProlongParams {
    /// Fine rows.
    pub n_rows: u32,
    /// Coarse rows.
    pub n_coarse: u32,
    /// Columns.
    pub n_cols: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
}

/// `lob_gram`'s mode: the weight and the shape of G.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GramMode {
    /// Power of the mass in the weight: 0, 1 or 2.
    pub mass_power: u32,
    /// A is the constant vector (one column).
    pub ones: bool,
    /// Only the diagonal (A and B the same width).
    pub diag: bool,
    /// Only the lower triangle b ≤ a (a symmetric G; the entries above are left zero).
    pub lower: bool,
}

impl GramMode {
    /// The `mode` word of [`GramParams`].
    pub fn bits(self) -> u32 {
        (self.mass_power & 3)
            | if self.ones { 4 } else { 0 }
            | if self.diag { 8 } else { 0 }
            | if self.lower { 16 } else { 0 }
    }

    /// Entries of G (the partial sums per chunk) for an A of `na` and a B of `nb` columns.
    pub fn pairs(self, na: usize, nb: usize) -> usize {
        if self.diag {
            na
        } else {
            na * nb
        }
    }

    /// `lob_gram`'s invocations over `groups` row chunks: one per tile of [`GRAM_TILE`]
    /// entries of a row of G.
    pub fn threads(self, na: usize, nb: usize, groups: usize) -> usize {
        let tiles = if self.diag { 1 } else { nb.div_ceil(GRAM_TILE) };
        groups * na * tiles
    }
}

/// Entries of a row of G one `lob_gram` invocation sums (its `TILE`).
pub const GRAM_TILE: usize = 16;

macro_rules! lob_kernel {
    ($id:ident, $name:literal, $params:ty, [$($f:ident),*], [$($b:expr),* $(,)?]) => {
        #[doc = concat!("`", $name, "` (see the module's table).")]
        pub const $id: KernelDesc = crate::kernel_desc!("spectral", $name, {
            workgroup_size: 64,
            bindings: &[Binding::uniform("params"), $($b),*],
            params: crate::params_layout!("Params", $params, [$($f),*]),
        });
    };
}

lob_kernel!(
    LOB_SPMM,
    "lob_spmm",
    SpmmParams,
    [n_rows, n_cols, x0, y0],
    [
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("hi"),
        Binding::read("lo"),
        Binding::read("x"),
        Binding::read_write("y"),
    ]
);
lob_kernel!(
    LOB_GRAM,
    "lob_gram",
    GramParams,
    [n_rows, na, nb, a0, b0, chunk, n_groups, mode],
    [
        Binding::read("a"),
        Binding::read("b"),
        Binding::read("mass"),
        Binding::read_write("partials"),
    ]
);
lob_kernel!(
    LOB_GRAM_REDUCE,
    "lob_gram_reduce",
    ReduceParams,
    [pairs, n_groups, _pad0, _pad1],
    [Binding::read("partials"), Binding::read_write("out")]
);
lob_kernel!(
    LOB_COMBINE,
    "lob_combine",
    CombineParams,
    [n_rows, n_in, n_out, x0, y0, accumulate, _pad0, _pad1],
    [
        Binding::read("x"),
        Binding::read("coef"),
        Binding::read_write("y"),
    ]
);
lob_kernel!(
    LOB_RESID,
    "lob_resid",
    ColsParams,
    [n_rows, n_cols, _pad0, _pad1],
    [
        Binding::read("theta"),
        Binding::read("mass"),
        Binding::read("lx"),
        Binding::read("x"),
        Binding::read_write("r"),
    ]
);
lob_kernel!(
    LOB_CAST_UP,
    "lob_cast_up",
    OffsetParams,
    [n_rows, n_cols, y0, _pad0],
    [Binding::read("x"), Binding::read_write("y")]
);
lob_kernel!(
    LOB_CAST_DOWN,
    "lob_cast_down",
    ColsParams,
    [n_rows, n_cols, _pad0, _pad1],
    [
        Binding::read("idx"),
        Binding::read("x"),
        Binding::read_write("y"),
    ]
);
lob_kernel!(
    LOB_SHIFT,
    "lob_shift",
    OffsetParams,
    [n_rows, n_cols, y0, _pad0],
    [Binding::read("s"), Binding::read_write("y")]
);
lob_kernel!(
    LOB_PROLONG,
    "lob_prolong",
    ProlongParams,
    [n_rows, n_coarse, n_cols, _pad0],
    [
        Binding::read("row_ptr"),
        Binding::read("col"),
        Binding::read("hi"),
        Binding::read("lo"),
        Binding::read("agg"),
        Binding::read("coarse"),
        Binding::read_write("y"),
    ]
);
lob_kernel!(
    LOB_GPS,
    "lob_gps",
    ColsParams,
    [n_rows, n_cols, _pad0, _pad1],
    [
        Binding::read("scale"),
        Binding::read("x"),
        Binding::read_write("y"),
    ]
);

/// L's values split for the device: hi = f32(v), lo = f32(v − hi).
pub fn split_values(val: &[f64]) -> (Vec<f32>, Vec<f32>) {
    val.iter()
        .map(|&v| {
            let hi = v as f32;
            (hi, (v - hi as f64) as f32)
        })
        .unzip()
}

/// Rows per partial sum of `lob_gram` and the number of partials, for n rows.
pub fn gram_grouping(n: usize) -> (usize, usize) {
    let chunk = 256;
    (chunk, n.div_ceil(chunk).max(1))
}

/// The CSR operator as the kernels see it.
#[derive(Clone, Copy)]
pub struct SplitCsr<'a> {
    /// Row offsets.
    pub row_ptr: &'a [u32],
    /// Columns.
    pub col: &'a [u32],
    /// f32(v).
    pub hi: &'a [f32],
    /// f32(v − hi).
    pub lo: &'a [f32],
}

impl SplitCsr<'_> {
    fn n(&self) -> usize {
        self.row_ptr.len() - 1
    }
    fn entries(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        (self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize)
            .map(|k| (self.col[k] as usize, self.hi[k] as f64 + self.lo[k] as f64))
    }
}

/// Twin of `lob_spmm`.
pub fn spmm_cpu(l: SplitCsr<'_>, x: &[f64], y: &mut [f64], n_cols: usize, x0: usize, y0: usize) {
    let n = l.n();
    for c in 0..n_cols {
        let xb = &x[(x0 + c) * n..(x0 + c + 1) * n];
        for i in 0..n {
            let mut acc = 0f64;
            for (j, v) in l.entries(i) {
                acc += v * xb[j];
            }
            y[(y0 + c) * n + i] = acc;
        }
    }
}

/// Twin of `lob_gram` + `lob_gram_reduce`: G (na × nb row-major, or its diagonal; with
/// `mode.lower` the entries above the diagonal are zero).
#[allow(clippy::too_many_arguments)]
pub fn gram_cpu(
    n: usize,
    a: &[f64],
    a0: usize,
    na: usize,
    b: &[f64],
    b0: usize,
    nb: usize,
    mass: &[f64],
    mode: GramMode,
) -> Vec<f64> {
    let (chunk, groups) = gram_grouping(n);
    let pairs = mode.pairs(na, nb);
    let mut out = vec![0f64; pairs];
    let mut partials = vec![0f64; pairs * groups];
    for g in 0..groups {
        for q in 0..pairs {
            let (ia, ib) = if mode.diag { (q, q) } else { (q / nb, q % nb) };
            if mode.lower && ib > ia {
                continue;
            }
            let mut acc = 0f64;
            for i in g * chunk..((g + 1) * chunk).min(n) {
                let av = if mode.ones { 1.0 } else { a[(a0 + ia) * n + i] };
                let w = match mode.mass_power {
                    1 => mass[i],
                    2 => mass[i] * mass[i],
                    _ => 1.0,
                };
                acc += av * w * b[(b0 + ib) * n + i];
            }
            partials[g * pairs + q] = acc;
        }
    }
    for (q, o) in out.iter_mut().enumerate() {
        for g in 0..groups {
            *o += partials[g * pairs + q];
        }
    }
    out
}

/// Twin of `lob_combine`.
#[allow(clippy::too_many_arguments)]
pub fn combine_cpu(
    n: usize,
    x: &[f64],
    x0: usize,
    n_in: usize,
    coef: &[f64],
    y: &mut [f64],
    y0: usize,
    n_out: usize,
    accumulate: bool,
) {
    for i in 0..n {
        for c in 0..n_out {
            let at = (y0 + c) * n + i;
            let mut acc = if accumulate { y[at] } else { 0.0 };
            for k in 0..n_in {
                acc += x[(x0 + k) * n + i] * coef[k * n_out + c];
            }
            y[at] = acc;
        }
    }
}

/// Twin of `lob_resid`.
pub fn resid_cpu(theta: &[f64], mass: &[f64], lx: &[f64], x: &[f64], r: &mut [f64]) {
    let n = mass.len();
    for (c, &t) in theta.iter().enumerate() {
        for (i, &mi) in mass.iter().enumerate() {
            let at = c * n + i;
            r[at] = lx[at] - t * mi * x[at];
        }
    }
}

/// Twin of `lob_cast_up`.
pub fn cast_up_cpu(n: usize, x: &[f32], y: &mut [f64], y0: usize) {
    for (t, &v) in x.iter().enumerate() {
        y[y0 * n + t] = v as f64;
    }
}

/// Twin of `lob_cast_down`.
pub fn cast_down_cpu(n: usize, idx: &[u32], x: &[f64]) -> Vec<f32> {
    idx.iter()
        .flat_map(|&c| {
            x[c as usize * n..(c as usize + 1) * n]
                .iter()
                .map(|&v| v as f32)
        })
        .collect()
}

/// Twin of `lob_shift`.
pub fn shift_cpu(n: usize, s: &[f64], y: &mut [f64], y0: usize) {
    for (c, &sc) in s.iter().enumerate() {
        for v in &mut y[(y0 + c) * n..(y0 + c + 1) * n] {
            *v -= sc;
        }
    }
}

/// Twin of `lob_prolong`: the `n_cols` coarse columns (n_coarse each, column-major) prolongated.
pub fn prolong_cpu(l: SplitCsr<'_>, agg: &[u32], n_coarse: usize, coarse: &[f64]) -> Vec<f64> {
    let n = l.n();
    let n_cols = coarse.len() / n_coarse.max(1);
    let omega = crate::linalg::aggregation::OMEGA;
    let mut y = vec![0f64; n * n_cols];
    for i in 0..n {
        let d = l
            .entries(i)
            .filter(|&(j, _)| j == i)
            .map(|(_, v)| v)
            .last()
            .unwrap_or(0.0);
        for c in 0..n_cols {
            let t = |j: usize| coarse[c * n_coarse + agg[j] as usize];
            let mut out = t(i);
            if d > 0.0 {
                let mut acc = 0f64;
                for (j, v) in l.entries(i) {
                    acc += v * t(j);
                }
                out -= omega * acc / d;
            }
            y[c * n + i] = out;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_values_keep_48_bits() {
        let vals = [1.0 / 3.0, -2.5e-7, 12345.678901234567, 0.0];
        let (hi, lo) = split_values(&vals);
        for (k, &v) in vals.iter().enumerate() {
            let back = hi[k] as f64 + lo[k] as f64;
            assert!((back - v).abs() <= 4e-15 * v.abs(), "{v}: {back}");
        }
    }

    #[test]
    fn the_prolongation_twin_is_the_stored_prolongation() {
        let (p, f) = crate::testing::icosphere(3);
        let (l, _, _) = crate::geometry::laplacian::laplacian_and_mass(&p, &f);
        let pr = crate::linalg::aggregation::prolongation(&l, l.n / 12);
        let (hi, lo) = split_values(&l.val);
        let split = SplitCsr {
            row_ptr: &l.row_ptr,
            col: &l.col,
            hi: &hi,
            lo: &lo,
        };
        let coarse: Vec<f64> = (0..2 * pr.nc)
            .map(|t| ((t * 7919) % 101) as f64 - 50.0)
            .collect();
        let got = prolong_cpu(split, &pr.agg, pr.nc, &coarse);
        for c in 0..2 {
            let want = pr.apply(&coarse[c * pr.nc..(c + 1) * pr.nc]);
            for i in 0..l.n {
                let e = (got[c * l.n + i] - want[i]).abs();
                assert!(
                    e <= 1e-12 * (1.0 + want[i].abs()),
                    "row {i}: {} vs {}",
                    got[c * l.n + i],
                    want[i]
                );
            }
        }
    }
}
