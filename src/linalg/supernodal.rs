//! A supernodal triangular solve for faer's Cholesky factor, for the few right-hand sides the
//! eigensolver passes at a time, split across threads by subtrees of the elimination tree.
//!
//! Why not faer's own solve: the shift-invert Lanczos spends most of its time in solves with one
//! or two right-hand sides, and those are bound by reading the factor from memory (52.6M
//! entries = 421 MB, read twice per solve, at 1M vertices). faer 0.24's supernodal solve runs a
//! general dense kernel per supernode (most are a few columns wide), so one column took 0.185 s
//! against the 0.117 s that reading the factor twice costs at this machine's 7.2 GB/s per core,
//! and its parallel mode was slower than sequential (see BENCHMARKS.md). Here:
//!
//! - the right-hand sides are interleaved (row-major n × r, r ≤ 4), so each scattered or gathered
//!   row is one cache line and each factor entry is used r times per read;
//! - the supernodes are split into per-thread sets of whole subtrees of the supernodal
//!   elimination tree plus a small sequential "top" (the ancestors): the forward solve runs the
//!   subtrees in parallel, each thread collecting its updates to top rows in its own buffer, then
//!   the top; the backward solve runs the top, then the subtrees in parallel (they only read top
//!   rows). Both threads stream different parts of the factor, so a pass uses both cores'
//!   memory bandwidth.
//!
//! Shapes follow faer's supernodal layout: supernode s owns columns `start..start + w`; its values
//! are a column-major (w + p) × w block, the lower triangle of the diagonal block on top and the
//! p rows of its pattern (sorted, all ≥ start + w) below. The result equals faer's solve to
//! rounding (tested in `linalg::cholesky`'s tests and by every eigen-solve test).

// The kernels' loops over the R interleaved right-hand sides index several arrays in step.
#![allow(clippy::needless_range_loop)]

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use std::sync::Arc;

/// One supernode: first column, width, pattern offset and length, value offset.
#[derive(Clone, Copy, Debug)]
struct Node {
    start: u32,
    width: u32,
    pat: u32,
    pat_len: u32,
    val: u64,
    /// Pattern rows before this index lie in the supernode's own thread subtree; the rest are
    /// top rows (only meaningful for supernodes in a subtree).
    own: u32,
}

/// The solve plan of one factor: the supernodes in faer's order and their split into threads.
/// It holds the symbolic factor it was made for, so its row indices cannot be another's.
#[derive(Debug)]
pub struct Plan {
    symbolic: Arc<SymbolicCholesky<u32>>,
    n: usize,
    nodes: Vec<Node>,
    /// Per thread: ranges of supernode indices (whole subtrees, ascending).
    parts: Vec<Vec<std::ops::Range<usize>>>,
    /// Supernodes done by one thread after (forward) or before (backward) the parts, ascending.
    top: Vec<usize>,
    /// Row → index into the per-thread top buffers (u32::MAX for rows not in the top).
    top_index: Vec<u32>,
    top_rows: usize,
}

impl Plan {
    /// The plan for `symbolic`'s supernodes split into `threads` parts; `None` for a simplicial
    /// factor or when the structure is not the postordered, sorted one this solve relies on
    /// (faer's solve is used then).
    pub fn new(symbolic: Arc<SymbolicCholesky<u32>>, threads: usize) -> Option<Plan> {
        let SymbolicCholeskyRaw::Supernodal(sym) = symbolic.raw() else {
            return None;
        };
        let n = sym.nrows();
        let (mut nodes, owner) = supernodes(sym)?;
        let row_idx = sym.row_idx();
        let tree = Tree::new(&nodes, &owner, row_idx)?;
        let (parts, mut top) = split_threads(&tree, threads);
        mark_own_rows(&mut nodes, &parts, row_idx, sym.supernode_end());
        top.sort_unstable();
        let (top_index, top_rows) = index_top_rows(&nodes, &top, n);
        if !race_free(&nodes, &parts, &top, &top_index, row_idx) {
            return None;
        }
        Some(Plan {
            symbolic: symbolic.clone(),
            n,
            nodes,
            parts,
            top,
            top_index,
            top_rows,
        })
    }

    /// Share of the factor's values handled sequentially (the top), for reports and tuning.
    pub fn top_share(&self) -> f64 {
        let size = |s: usize| {
            let nd = &self.nodes[s];
            ((nd.width + nd.pat_len) as f64) * nd.width as f64
        };
        let all: f64 = (0..self.nodes.len()).map(size).sum();
        self.top.iter().map(|&s| size(s)).sum::<f64>() / all.max(1.0)
    }

    /// [`Plan::solve`] for `r` interleaved columns, 1 ≤ r ≤ 4 (the kernels are specialised per r).
    pub fn solve_columns(&self, r: usize, values: &[f64], x: &mut [f64]) {
        match r {
            1 => self.solve::<1>(values, x),
            2 => self.solve::<2>(values, x),
            3 => self.solve::<3>(values, x),
            4 => self.solve::<4>(values, x),
            _ => panic!("the planned solve takes 1 to 4 columns at a time, not {r}"),
        }
    }

    /// Solves L Lᵀ x = b in place for the interleaved right-hand sides `x` (row-major n × R)
    /// already in the factor's (permuted) order; `values` are the factor's numeric values.
    pub fn solve<const R: usize>(&self, values: &[f64], x: &mut [f64]) {
        let SymbolicCholeskyRaw::Supernodal(sym) = self.symbolic.raw() else {
            unreachable!("plans are made for supernodal factors only")
        };
        assert_eq!(x.len(), self.n * R, "right-hand sides of the wrong size");
        assert_eq!(values.len(), sym.len_val(), "values of another factor");
        let row_idx = sym.row_idx();
        let ptr = SendPtr(x.as_mut_ptr());
        // Forward, subtrees in parallel; updates to top rows go to per-thread buffers.
        let bufs: Vec<Vec<f64>> = {
            use rayon::prelude::*;
            self.parts
                .par_iter()
                .map(|part| {
                    let mut buf = vec![0f64; self.top_rows * R];
                    let mut tmp = Vec::new();
                    for range in part {
                        for s in range.clone() {
                            // SAFETY: the parts own disjoint subtrees; each writes only its own
                            // subtree's rows of x and its own top buffer.
                            unsafe {
                                self.forward::<R>(
                                    s,
                                    row_idx,
                                    values,
                                    ptr,
                                    &mut tmp,
                                    Some(&mut buf),
                                );
                            }
                        }
                    }
                    buf
                })
                .collect()
        };
        // Top rows are numbered along the sorted top supernodes' columns.
        for buf in &bufs {
            let mut t = 0usize;
            for &s in &self.top {
                let nd = &self.nodes[s];
                for r in nd.start as usize..(nd.start + nd.width) as usize {
                    for j in 0..R {
                        x[r * R + j] -= buf[t * R + j];
                    }
                    t += 1;
                }
            }
        }
        let ptr = SendPtr(x.as_mut_ptr());
        let mut tmp = Vec::new();
        for &s in &self.top {
            // SAFETY: one thread.
            unsafe { self.forward::<R>(s, row_idx, values, ptr, &mut tmp, None) };
        }
        // Backward: the top, then the subtrees in parallel (they read top rows only).
        for &s in self.top.iter().rev() {
            // SAFETY: one thread.
            unsafe { self.backward::<R>(s, row_idx, values, ptr, &mut tmp) };
        }
        {
            use rayon::prelude::*;
            self.parts.par_iter().for_each(|part| {
                let mut tmp = Vec::new();
                for range in part.iter().rev() {
                    for s in range.clone().rev() {
                        // SAFETY: each part writes only its own subtree's rows.
                        unsafe { self.backward::<R>(s, row_idx, values, ptr, &mut tmp) };
                    }
                }
            });
        }
    }

    /// Forward step of supernode s: x_s ← L_ss⁻¹ x_s, then x_p ← x_p − L_ps x_s over its
    /// pattern p (top rows into `buf` when given).
    ///
    /// # Safety
    /// `x` points to n × R values; no other thread touches the rows this supernode writes.
    #[inline]
    unsafe fn forward<const R: usize>(
        &self,
        s: usize,
        row_idx: &[u32],
        values: &[f64],
        x: SendPtr,
        tmp: &mut Vec<f64>,
        buf: Option<&mut Vec<f64>>,
    ) {
        let nd = self.nodes[s];
        let (w, p) = (nd.width as usize, nd.pat_len as usize);
        let rows = w + p;
        let vals = &values[nd.val as usize..nd.val as usize + rows * w];
        let x0 = x.0.add(nd.start as usize * R);
        let xs = std::slice::from_raw_parts_mut(x0, w * R);
        tmp.clear();
        tmp.resize(p * R, 0.0);
        for c in 0..w {
            let col = &vals[c * rows..(c + 1) * rows];
            let mut xc = [0f64; R];
            for j in 0..R {
                xc[j] = xs[c * R + j] / col[c];
                xs[c * R + j] = xc[j];
            }
            for r in c + 1..w {
                for j in 0..R {
                    xs[r * R + j] -= col[r] * xc[j];
                }
            }
            for (t, &l) in tmp.chunks_exact_mut(R).zip(&col[w..]) {
                for j in 0..R {
                    t[j] += l * xc[j];
                }
            }
        }
        let pat = &row_idx[nd.pat as usize..nd.pat as usize + p];
        let own = match buf {
            Some(_) => nd.own as usize,
            None => p,
        };
        for (&r, t) in pat[..own].iter().zip(tmp.chunks_exact(R)) {
            let xr = x.0.add(r as usize * R);
            for j in 0..R {
                *xr.add(j) -= t[j];
            }
        }
        if let Some(buf) = buf {
            for (&r, t) in pat[own..].iter().zip(tmp[own * R..].chunks_exact(R)) {
                let b = self.top_index[r as usize] as usize * R;
                for j in 0..R {
                    buf[b + j] += t[j];
                }
            }
        }
    }

    /// Backward step of supernode s: x_s ← L_ssᵀ⁻¹ (x_s − L_psᵀ x_p).
    ///
    /// # Safety
    /// As for [`Plan::forward`]; the pattern rows are final.
    #[inline]
    unsafe fn backward<const R: usize>(
        &self,
        s: usize,
        row_idx: &[u32],
        values: &[f64],
        x: SendPtr,
        tmp: &mut Vec<f64>,
    ) {
        let nd = self.nodes[s];
        let (w, p) = (nd.width as usize, nd.pat_len as usize);
        let rows = w + p;
        let vals = &values[nd.val as usize..nd.val as usize + rows * w];
        let pat = &row_idx[nd.pat as usize..nd.pat as usize + p];
        tmp.clear();
        for &r in pat {
            let xr = x.0.add(r as usize * R);
            for j in 0..R {
                tmp.push(*xr.add(j));
            }
        }
        let x0 = x.0.add(nd.start as usize * R);
        let xs = std::slice::from_raw_parts_mut(x0, w * R);
        for c in (0..w).rev() {
            let col = &vals[c * rows..(c + 1) * rows];
            let mut acc = [[0f64; R]; 4];
            let (chunks, rest) = (col[w..].chunks_exact(4), col[w..].len() % 4);
            let mut ti = tmp.chunks_exact(4 * R);
            for l4 in chunks {
                let t4 = ti.next().unwrap_or(&[]);
                for (q, &l) in l4.iter().enumerate() {
                    for j in 0..R {
                        acc[q][j] += l * t4[q * R + j];
                    }
                }
            }
            let base = p - rest;
            for q in 0..rest {
                let l = col[w + base + q];
                for j in 0..R {
                    acc[0][j] += l * tmp[(base + q) * R + j];
                }
            }
            for r in c + 1..w {
                for j in 0..R {
                    acc[1][j] += col[r] * xs[r * R + j];
                }
            }
            for j in 0..R {
                let sum = acc[0][j] + acc[1][j] + acc[2][j] + acc[3][j];
                xs[c * R + j] = (xs[c * R + j] - sum) / col[c];
            }
        }
    }
}

/// The supernodes of `sym` in faer's order (`own` still 0) and the supernode owning each column;
/// `None` when a pattern is not sorted or reaches into its own columns.
fn supernodes(sym: &SymbolicSupernodalCholesky<u32>) -> Option<(Vec<Node>, Vec<u32>)> {
    let ns = sym.n_supernodes();
    let n = sym.nrows();
    let begin = sym.supernode_begin();
    let end = sym.supernode_end();
    let cp_row = sym.col_ptr_for_row_idx();
    let cp_val = sym.col_ptr_for_val();
    let mut nodes = Vec::with_capacity(ns);
    let mut owner = vec![0u32; n];
    for s in 0..ns {
        let (b, e) = (begin[s] as usize, end[s] as usize);
        let pattern = sym.supernode(s).pattern();
        if pattern.windows(2).any(|w| w[0] >= w[1])
            || pattern.first().is_some_and(|&r| (r as usize) < e)
        {
            return None;
        }
        owner[b..e].fill(s as u32);
        nodes.push(Node {
            start: b as u32,
            width: (e - b) as u32,
            pat: cp_row[s],
            pat_len: pattern.len() as u32,
            val: cp_val[s] as u64,
            own: 0,
        });
    }
    Some((nodes, owner))
}

/// The supernodal elimination tree, postordered: each subtree is a contiguous range of
/// supernodes.
struct Tree {
    /// First supernode of each subtree: the subtree of s is `first[s]..=s`.
    first: Vec<usize>,
    /// Work of each subtree (its supernodes' values plus pattern rows).
    work: Vec<f64>,
    /// Children of each supernode.
    children: Vec<Vec<usize>>,
    /// Supernodes without a parent.
    roots: Vec<usize>,
}

impl Tree {
    /// The tree of `nodes` (the parent owns the first pattern row; `owner` maps a column to its
    /// supernode, `row_idx` is the factor's row indices); `None` when it is not postordered.
    fn new(nodes: &[Node], owner: &[u32], row_idx: &[u32]) -> Option<Tree> {
        let ns = nodes.len();
        // Supernodal elimination tree: the parent owns the first pattern row.
        let parent: Vec<usize> = nodes
            .iter()
            .map(|nd| {
                if nd.pat_len == 0 {
                    usize::MAX
                } else {
                    owner[row_idx[nd.pat as usize] as usize] as usize
                }
            })
            .collect();
        // Postorder check: every subtree is the contiguous range first[s]..=s.
        let mut first: Vec<usize> = (0..ns).collect();
        let mut size = vec![1usize; ns];
        let mut work: Vec<f64> = nodes
            .iter()
            .map(|nd| ((nd.width + nd.pat_len) as f64) * nd.width as f64 + nd.pat_len as f64)
            .collect();
        for s in 0..ns {
            let p = parent[s];
            if p != usize::MAX {
                if p <= s {
                    return None;
                }
                first[p] = first[p].min(first[s]);
                size[p] += size[s];
                work[p] += work[s];
            }
        }
        if (0..ns).any(|s| s + 1 - first[s] != size[s]) {
            return None;
        }
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); ns];
        let mut roots = Vec::new();
        for s in 0..ns {
            match parent[s] {
                usize::MAX => roots.push(s),
                p => children[p].push(s),
            }
        }
        Some(Tree {
            first,
            work,
            children,
            roots,
        })
    }
}

/// Splits `tree` into `threads` parts of whole subtrees (per part, ascending ranges of
/// supernodes) and the top (the supernodes moved out of them, unsorted): the heaviest subtree's
/// root moves to the top until the subtrees pack into near-equal parts, or the top grows too
/// big.
fn split_threads(tree: &Tree, threads: usize) -> (Vec<Vec<std::ops::Range<usize>>>, Vec<usize>) {
    let Tree {
        first,
        work,
        children,
        roots,
    } = tree;
    let threads = threads.max(1);
    let total: f64 = roots.iter().map(|&r| work[r]).sum();
    // Move the heaviest subtree's root to the top until the subtrees pack into `threads`
    // near-equal parts (largest first into the lightest part), or the top grows too big.
    let mut frontier = roots.clone();
    let mut top = Vec::new();
    let mut top_work = 0.0;
    let mut best = pack(&frontier, work, threads);
    while threads > 1 && best.1 > 0.02 * total && top_work < 0.2 * total {
        let Some((i, _)) = frontier
            .iter()
            .enumerate()
            .max_by(|a, b| work[*a.1].total_cmp(&work[*b.1]))
        else {
            break;
        };
        let r = frontier.swap_remove(i);
        top.push(r);
        top_work += work[r] - children[r].iter().map(|&c| work[c]).sum::<f64>();
        frontier.extend(&children[r]);
        best = pack(&frontier, work, threads);
    }
    let parts: Vec<Vec<std::ops::Range<usize>>> = best
        .0
        .into_iter()
        .map(|mut rs| {
            rs.sort_unstable();
            rs.into_iter().map(|r| first[r]..r + 1).collect()
        })
        .collect();
    (parts, top)
}

/// Packs the subtrees rooted at `frontier` into `threads` bins, largest first into the lightest
/// bin: the bins' roots and the spread between the heaviest and the lightest bin's work.
fn pack(frontier: &[usize], work: &[f64], threads: usize) -> (Vec<Vec<usize>>, f64) {
    let mut order = frontier.to_vec();
    order.sort_by(|&a, &b| work[b].total_cmp(&work[a]).then(a.cmp(&b)));
    let mut bins = vec![(0.0f64, Vec::new()); threads];
    for r in order {
        let lightest = (0..threads)
            .min_by(|&a, &b| bins[a].0.total_cmp(&bins[b].0))
            .unwrap_or(0);
        bins[lightest].0 += work[r];
        bins[lightest].1.push(r);
    }
    let hi = bins.iter().map(|b| b.0).fold(0.0, f64::max);
    let lo = bins.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
    (bins.into_iter().map(|b| b.1).collect(), hi - lo)
}

/// Sets `own` of every supernode in a part: the count of its pattern rows inside its subtree
/// (below the subtree root's end column, `end` being faer's supernode ends).
fn mark_own_rows(
    nodes: &mut [Node],
    parts: &[Vec<std::ops::Range<usize>>],
    row_idx: &[u32],
    end: &[u32],
) {
    for part in parts {
        for range in part {
            let root = range.end - 1;
            let limit = end[root];
            for s in range.clone() {
                let nd = &mut nodes[s];
                let pat = &row_idx[nd.pat as usize..(nd.pat + nd.pat_len) as usize];
                nd.own = pat.partition_point(|&r| r < limit) as u32;
            }
        }
    }
}

/// Row → index into the top buffers for the columns of the (sorted) `top` supernodes
/// (u32::MAX elsewhere), and the number of top rows.
fn index_top_rows(nodes: &[Node], top: &[usize], n: usize) -> (Vec<u32>, usize) {
    let mut top_index = vec![u32::MAX; n];
    let mut top_rows = 0usize;
    for &s in top {
        let nd = &nodes[s];
        for c in nd.start..nd.start + nd.width {
            top_index[c as usize] = top_rows as u32;
            top_rows += 1;
        }
    }
    (top_index, top_rows)
}

/// What rules out races, checked rather than assumed: a subtree's pattern rows past its own are
/// top rows, and a top supernode's pattern rows are all top rows.
fn race_free(
    nodes: &[Node],
    parts: &[Vec<std::ops::Range<usize>>],
    top: &[usize],
    top_index: &[u32],
    row_idx: &[u32],
) -> bool {
    let pattern = |nd: &Node| &row_idx[nd.pat as usize..(nd.pat + nd.pat_len) as usize];
    for part in parts {
        for range in part {
            for nd in &nodes[range.clone()] {
                if pattern(nd)[nd.own as usize..]
                    .iter()
                    .any(|&r| top_index[r as usize] == u32::MAX)
                {
                    return false;
                }
            }
        }
    }
    !top.iter().any(|&s| {
        pattern(&nodes[s])
            .iter()
            .any(|&r| top_index[r as usize] == u32::MAX)
    })
}

#[derive(Clone, Copy)]
struct SendPtr(*mut f64);
// SAFETY: used only as documented at each use (disjoint rows per thread).
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}
