//! The preview's GPU rasterizer: a wgpu render pipeline (`shaders/preview/flat.wgsl`) drawing
//! the host-projected triangles into an offscreen RGBA8 target with a depth buffer, read back
//! row by row. No surface or window: it runs headless, on lavapipe too. Twin: `raster_cpu`.

use super::{ScreenTriangle, BACKGROUND};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// WGSL source of the flat-colour rasterizer.
pub const SHADER: &str = include_str!("../../shaders/preview/flat.wgsl");

/// The render (not compute) shaders: `(path, source, entry points)`, checked by
/// `tests/shaders.rs` beside [`crate::kernels::KERNELS`].
pub const RENDER_SHADERS: &[(&str, &str, &[&str])] =
    &[("shaders/preview/flat.wgsl", SHADER, &["vs_main", "fs_main"])];

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: f32,
    height: f32,
    _pad: [f32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    pos: [f32; 3],
    colour: [f32; 4],
}

/// The colour target's format.
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Rasterizes `tris` into a `width × height` RGBA8 image on `g`.
pub fn raster(g: &GpuContext, tris: &[ScreenTriangle], width: u32, height: u32) -> Result<Vec<u8>> {
    let device = &g.device;
    let max = g.limits.max_texture_dimension_2d;
    if width > max || height > max {
        return Err(Error::gpu(format!(
            "preview of {width}×{height} exceeds this adapter's {max}-pixel textures"
        )));
    }
    let vertices = screen_vertices(tris);
    let vbytes = (vertices.len() * std::mem::size_of::<Vertex>()) as u64;
    if vbytes > g.limits.max_buffer_size {
        return Err(Error::gpu(format!(
            "the preview's {vbytes}-byte vertex buffer exceeds this adapter's buffer limit"
        )));
    }
    g.check()?;
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let inputs = upload(g, &vertices, vbytes, width, height);
    let flat = flat_pipeline(device, &inputs.params);
    let targets = Targets::new(device, width, height);
    draw(g, &flat, &inputs.vertices, vertices.len() as u32, &targets);
    targets
        .readback
        .slice(..)
        .map_async(wgpu::MapMode::Read, |_| {});
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| Error::gpu(format!("preview: device poll failed: {e}")))?;
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(Error::gpu(format!("preview: {e}")));
    }
    if let Some(e) = pollster::block_on(oom.pop()) {
        return Err(Error::gpu(format!("preview: {e}")));
    }
    g.check()?;
    read_rows(&targets, width, height)
}

/// The triangles' corners as vertices, each with its triangle's colour in 0..=1.
fn screen_vertices(tris: &[ScreenTriangle]) -> Vec<Vertex> {
    tris.iter()
        .flat_map(|t| {
            let c = t.colour.map(|x| x as f32 / 255.0);
            t.corners.map(|p| Vertex { pos: p, colour: c })
        })
        .collect()
}

/// The draw's input buffers on the device.
struct Inputs {
    /// The vertices (at least 4 bytes).
    vertices: wgpu::Buffer,
    /// The [`Params`] uniform.
    params: wgpu::Buffer,
}

/// Uploads `vertices` (`vbytes` bytes) and the image size as a uniform.
fn upload(g: &GpuContext, vertices: &[Vertex], vbytes: u64, width: u32, height: u32) -> Inputs {
    let device = &g.device;
    let vbuf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("preview.vertices"),
        size: vbytes.max(4).next_multiple_of(4),
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    if !vertices.is_empty() {
        g.queue
            .write_buffer(&vbuf, 0, bytemuck::cast_slice(vertices));
    }
    let params = Params {
        width: width as f32,
        height: height as f32,
        _pad: [0.0; 2],
    };
    let ubuf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("preview.params"),
        size: std::mem::size_of::<Params>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    g.queue.write_buffer(&ubuf, 0, bytemuck::bytes_of(&params));
    Inputs {
        vertices: vbuf,
        params: ubuf,
    }
}

/// The flat-colour render pipeline and its bind group (the `params` uniform).
struct Flat {
    /// The pipeline.
    pipeline: wgpu::RenderPipeline,
    /// Group 0: the uniform.
    bind: wgpu::BindGroup,
}

/// Builds the flat-colour pipeline from [`SHADER`] and binds `params` to it.
fn flat_pipeline(device: &wgpu::Device, params: &wgpu::Buffer) -> Flat {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("preview.flat"),
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("preview"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("preview"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let pipeline = render_pipeline(device, &module, &layout);
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("preview"),
        layout: &bgl,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: params.as_entire_binding(),
        }],
    });
    Flat { pipeline, bind }
}

/// The render pipeline: `module`'s `vs_main`/`fs_main`, triangle lists without culling, a
/// less-than depth test writing Depth32Float, no blending into [`FORMAT`].
fn render_pipeline(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("preview.flat"),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// What the draw writes: the colour and depth targets and the buffer the image is read back
/// through.
struct Targets {
    /// The image's extent.
    size: wgpu::Extent3d,
    /// The colour target ([`FORMAT`]).
    target: wgpu::Texture,
    /// The depth buffer, kept alive with its view.
    _depth: wgpu::Texture,
    /// View of `target`.
    tview: wgpu::TextureView,
    /// View of the depth buffer.
    dview: wgpu::TextureView,
    /// Mappable copy of the target, `row` bytes per row.
    readback: wgpu::Buffer,
    /// Bytes per readback row (aligned).
    row: u32,
}

impl Targets {
    /// Targets for a `width × height` image.
    fn new(device: &wgpu::Device, width: u32, height: u32) -> Targets {
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("preview.target"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("preview.depth"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Depth32Float,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let tview = target.create_view(&Default::default());
        let dview = depth.create_view(&Default::default());
        let row = (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("preview.readback"),
            size: row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Targets {
            size,
            target,
            _depth: depth,
            tview,
            dview,
            readback,
            row,
        }
    }
}

/// Records and submits the draw of `count` vertices from `vbuf` (cleared to [`BACKGROUND`]
/// and depth 1) and the copy of the target into the readback buffer.
fn draw(g: &GpuContext, flat: &Flat, vbuf: &wgpu::Buffer, count: u32, t: &Targets) {
    let mut enc = g.encoder("preview");
    {
        let bg = BACKGROUND.map(|x| x as f64 / 255.0);
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("preview"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &t.tview,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: bg[0],
                        g: bg[1],
                        b: bg[2],
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.dview,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&flat.pipeline);
        pass.set_bind_group(0, &flat.bind, &[]);
        pass.set_vertex_buffer(0, vbuf.slice(..));
        pass.draw(0..count, 0..1);
    }
    enc.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &t.target,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &t.readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(t.row),
                rows_per_image: Some(t.size.height),
            },
        },
        t.size,
    );
    g.queue.submit([enc.finish()]);
}

/// The mapped readback buffer's `width × height` RGBA8 pixels, its row padding dropped.
fn read_rows(t: &Targets, width: u32, height: u32) -> Result<Vec<u8>> {
    let row = t.row;
    let view = t
        .readback
        .get_mapped_range(..)
        .map_err(|e| Error::gpu(format!("preview: readback failed: {e}")))?;
    let mut out = Vec::with_capacity((width * height * 4) as usize);
    for y in 0..height as usize {
        let start = y * row as usize;
        out.extend_from_slice(&view[start..start + width as usize * 4]);
    }
    Ok(out)
}
