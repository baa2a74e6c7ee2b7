// mg_restrict: the V-cycle's restriction (src/linalg/multigrid.rs): for each aggregate a and
// column c, bc[c * n_coarse + a] = sum over a's members i (in order) of
// res[c * n_fine + i] - v[c * n_fine + i], i.e. P0^T (res - A omega D^-1 res) = P^T res.
// One invocation per aggregate, every column.
// Dispatch: ceil(n_coarse / 64) workgroups of 64, spilling into y above 65535.
// Bindings (group 0):
//   0 params       uniform     Params { n_fine, n_coarse, n_cols, mode }
//   1 members_ptr  storage r   array<u32>, n_coarse + 1
//   2 members      storage r   array<u32>, n_fine
//   3 res          storage r   array<f32>, n_fine * n_cols
//   4 v            storage r   array<f32>, n_fine * n_cols
//   5 bc           storage rw  array<f32>, n_coarse * n_cols
// CPU twin: src/linalg/multigrid.rs (`restrict_cpu`).

struct Params {
    n_fine: u32,
    n_coarse: u32,
    n_cols: u32,
    mode: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> members_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> members: array<u32>;
@group(0) @binding(3) var<storage, read> res: array<f32>;
@group(0) @binding(4) var<storage, read> v: array<f32>;
@group(0) @binding(5) var<storage, read_write> bc: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn mg_restrict(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let a = gid.x + gid.y * nwg.x * 64u;
    let nc = params.n_coarse;
    if (a >= nc) {
        return;
    }
    let n = params.n_fine;
    let k0 = members_ptr[a];
    let k1 = members_ptr[a + 1u];
    for (var c = 0u; c < params.n_cols; c = c + 1u) {
        var acc = 0.0;
        for (var k = k0; k < k1; k = k + 1u) {
            let s = c * n + members[k];
            acc = acc + (res[s] - v[s]);
        }
        bc[c * nc + a] = acc;
    }
}
