// normals: area-weighted vertex normals.
//
// One invocation computes one vertex i: s = sum over incident faces f (in vertex_faces order) of
// cross(p[b] - p[a], p[c] - p[a]) for f = (a, b, c) — twice the face area times its unit normal —
// then normals[i] = s / |s|, or 0 when |s| = 0 (incident faces cancel).
// Dispatch: ceil(n_vertices / 64) workgroups of 64, spilling into y above 65535
// (i = gid.x + gid.y * num_workgroups.x * 64).
// Bindings (group 0):
//   0 params     uniform     Params { n_vertices, _pad0..2 }
//   1 positions  storage r   array<f32>, 3 per vertex (x, y, z)
//   2 triangles  storage r   array<u32>, 3 per face
//   3 vf_ptr     storage r   array<u32>, n_vertices + 1 offsets into vf_idx
//   4 vf_idx     storage r   array<u32>, incident faces of each vertex, ascending
//   5 normals_out storage rw  array<f32>, 3 per vertex
// CPU twin: src/geometry/normals.rs (`cpu`).

struct Params {
    n_vertices: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
@group(0) @binding(2) var<storage, read> triangles: array<u32>;
@group(0) @binding(3) var<storage, read> vf_ptr: array<u32>;
@group(0) @binding(4) var<storage, read> vf_idx: array<u32>;
@group(0) @binding(5) var<storage, read_write> normals_out: array<f32>;

fn position(v: u32) -> vec3<f32> {
    return vec3<f32>(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
}

@compute @workgroup_size(64, 1, 1)
fn normals(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= params.n_vertices) {
        return;
    }
    var s = vec3<f32>(0.0, 0.0, 0.0);
    for (var k = vf_ptr[i]; k < vf_ptr[i + 1u]; k = k + 1u) {
        let f = vf_idx[k];
        let pa = position(triangles[3u * f]);
        let pb = position(triangles[3u * f + 1u]);
        let pc = position(triangles[3u * f + 2u]);
        s = s + cross(pb - pa, pc - pa);
    }
    let l2 = dot(s, s);
    var n = vec3<f32>(0.0, 0.0, 0.0);
    if (l2 > 0.0) {
        n = s / sqrt(l2);
    }
    normals_out[3u * i] = n.x;
    normals_out[3u * i + 1u] = n.y;
    normals_out[3u * i + 2u] = n.z;
}
