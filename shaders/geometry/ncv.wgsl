// ncv: normal-change variation per vertex (Cheng et al. 2011; de Belen & Atienza 2016, Eq. 1).
//
// One invocation computes one vertex i over its 1-ring N(i) (the off-diagonal columns of row i of
// the Laplacian's CSR pattern): ncv[i] = sum_{j in N(i)} (1 - n_i . n_j) / (2 m), m = |N(i)|;
// ncv[i] = 0 for a vertex without neighbours.
// Dispatch: ceil(n_vertices / 64) workgroups of 64, spilling into y above 65535
// (i = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params   uniform     Params { n_vertices, _pad0..2 }
//   1 normals  storage r   array<f32>, 3 per vertex (unit or zero)
//   2 row_ptr  storage r   array<u32>, n_vertices + 1
//   3 col      storage r   array<u32>, nnz (the diagonal entry is skipped)
//   4 ncv_out  storage rw  array<f32>, n_vertices
// CPU twin: src/geometry/ncv.rs (`cpu`).

struct Params {
    n_vertices: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(3) var<storage, read> col: array<u32>;
@group(0) @binding(4) var<storage, read_write> ncv_out: array<f32>;

fn normal(v: u32) -> vec3<f32> {
    return vec3<f32>(normals[3u * v], normals[3u * v + 1u], normals[3u * v + 2u]);
}

@compute @workgroup_size(64, 1, 1)
fn ncv(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_vertices) {
        return;
    }
    let ni = normal(i);
    var acc = 0.0;
    var m = 0u;
    for (var k = row_ptr[i]; k < row_ptr[i + 1u]; k = k + 1u) {
        let j = col[k];
        if (j == i) {
            continue;
        }
        acc = acc + (1.0 - dot(ni, normal(j)));
        m = m + 1u;
    }
    var v = 0.0;
    if (m > 0u) {
        v = acc / (2.0 * f32(m));
    }
    ncv_out[i] = v;
}
