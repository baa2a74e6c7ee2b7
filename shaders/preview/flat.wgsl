// Preview rasterizer: triangles already projected by the host into pixel space (x right, y down,
// depth in [0, 1]) with one flat colour per triangle. The CPU twin is `preview::raster_cpu`.

struct Params {
    width: f32,
    height: f32,
    _pad0: f32,
    _pad1: f32,
}

@group(0) @binding(0) var<uniform> params: Params;

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) colour: vec4<f32>,
}

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
}

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var o: VsOut;
    let x = v.pos.x / params.width * 2.0 - 1.0;
    let y = 1.0 - v.pos.y / params.height * 2.0;
    o.clip = vec4<f32>(x, y, v.pos.z, 1.0);
    o.colour = v.colour;
    return o;
}

@fragment
fn fs_main(@location(0) colour: vec4<f32>) -> @location(0) vec4<f32> {
    return colour;
}
