//! Preview images of a rig: the mesh from the front and from the side, shaded by body part (or,
//! with [`PreviewParams::weights`], by one joint's weights as a heat map), the skeleton on top as
//! bones and joints with their names, a legend, 1600 × 900 by default.
//!
//! The host projects every triangle into pixel space once ([`Scene`]); a rasterizer draws them
//! with a depth test — on the GPU with a wgpu render pipeline (`shaders/preview/flat.wgsl`,
//! [`gpu::raster`]) or on the CPU ([`raster_cpu`], its twin: same pixel centres, same flat
//! colours); the overlay (skeleton, names, legend) is drawn on the CPU on either. Works with no
//! display and on lavapipe; with no adapter the CPU twin draws the same picture.

pub mod gpu;
pub mod text;

use crate::error::{Error, Result};
use crate::skeleton::{is_arm, Skeleton};
use glam::DVec3;

/// What to draw.
#[derive(Clone, Debug)]
pub struct PreviewParams {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Colour by this joint's weights (its name or canonical name) instead of by body part.
    pub weights: Option<String>,
    /// Draw the skeleton (bones, joints, names) over the mesh.
    pub skeleton: bool,
    /// A caption for the top left (the file name, say).
    pub title: String,
}

impl Default for PreviewParams {
    fn default() -> Self {
        PreviewParams {
            width: 1600,
            height: 900,
            weights: None,
            skeleton: true,
            title: String::new(),
        }
    }
}

/// An RGBA8 image, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 4` bytes, RGBA.
    pub rgba: Vec<u8>,
    /// What rasterized the mesh ("cpu" or the adapter's name).
    pub backend: String,
}

impl Image {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// PNG bytes (8-bit RGBA).
    pub fn png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc
                .write_header()
                .map_err(|e| Error::numerical(format!("PNG encoding failed: {e}")))?;
            w.write_image_data(&self.rgba)
                .map_err(|e| Error::numerical(format!("PNG encoding failed: {e}")))?;
        }
        Ok(out)
    }
}

/// Background colour of the views.
pub const BACKGROUND: [u8; 4] = [34, 38, 46, 255];
/// Joint disc colour (only joints use it, so tests can find them).
pub const JOINT: [u8; 4] = [255, 214, 0, 255];
/// Bone line colour.
pub const BONE: [u8; 4] = [250, 250, 250, 255];

/// Body parts and their colours, in legend order.
pub const PARTS: [(&str, [u8; 3]); 7] = [
    ("head", [231, 111, 81]),
    ("torso", [42, 157, 143]),
    ("left arm", [233, 196, 106]),
    ("right arm", [138, 177, 125]),
    ("left leg", [87, 117, 180]),
    ("right leg", [178, 102, 178]),
    ("other", [150, 150, 150]),
];

/// The body part of a canonical joint name (index into [`PARTS`]).
pub fn part_of(canonical: &str) -> usize {
    match canonical {
        "neck" | "head" => 0,
        "hips" | "spine" | "chest" => 1,
        // The shoulders are drawn with their arm (the scores count them as torso).
        c if c.starts_with("left_") && (is_arm(c) || c.ends_with("shoulder")) => 2,
        c if c.starts_with("right_") && (is_arm(c) || c.ends_with("shoulder")) => 3,
        c if c.starts_with("left_") => 4,
        c if c.starts_with("right_") => 5,
        _ => 6,
    }
}

/// The part of every joint: its own canonical name's, else its nearest named ancestor's.
fn joint_parts(s: &Skeleton) -> Vec<usize> {
    let mut parts = vec![6; s.joints.len()];
    for (i, j) in s.joints.iter().enumerate() {
        parts[i] = match (&j.canonical, j.parent) {
            (Some(c), _) => part_of(c),
            (None, Some(p)) if p < i => parts[p],
            _ => 6,
        };
    }
    parts
}

/// One projected triangle: three (x, y, depth) corners in pixels (depth 0 = nearest, 1 =
/// farthest) and its flat RGBA colour.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct ScreenTriangle {
    /// Corners: x right, y down, depth.
    pub corners: [[f32; 3]; 3],
    /// RGBA in 0..=255.
    pub colour: [u8; 4],
}

/// Orthographic views of the body: where each view's pixels go and how 3D maps into them.
struct View {
    right: DVec3,
    up: DVec3,
    toward: DVec3,
    /// Pixel centre of the view and pixels per unit.
    centre: [f64; 2],
    mid: DVec3,
    scale: f64,
}

impl View {
    fn project(&self, p: DVec3) -> [f64; 3] {
        let q = p - self.mid;
        [
            self.centre[0] + q.dot(self.right) * self.scale,
            self.centre[1] - q.dot(self.up) * self.scale,
            q.dot(self.toward),
        ]
    }
}

/// The body's axes from its skeleton: (up, character's left, forward); the file's +Y / +X / +Z
/// when the skeleton has no canonical names to tell.
fn body_axes(s: &Skeleton) -> (DVec3, DVec3, DVec3) {
    let at = |c: &str| {
        s.canonical(c)
            .map(|j| DVec3::from(j.position.map(f64::from)))
    };
    let up = match (at("head"), at("hips")) {
        (Some(h), Some(p)) if (h - p).length() > 0.0 => (h - p).normalize(),
        _ => DVec3::Y,
    };
    let lateral = match (at("left_upper_arm"), at("right_upper_arm")) {
        (Some(l), Some(r)) => {
            let d = l - r;
            let d = d - up * d.dot(up);
            if d.length() > 0.0 {
                d.normalize()
            } else {
                DVec3::X
            }
        }
        _ => {
            let d = DVec3::X - up * up.x;
            if d.length() > 1e-6 {
                d.normalize()
            } else {
                DVec3::Z
            }
        }
    };
    let mut forward = lateral.cross(up).normalize();
    // The toes point forward: trust them over the arms' handedness.
    if let (Some(t), Some(f)) = (at("left_toes"), at("left_foot")) {
        if (t - f).dot(forward) < 0.0 {
            forward = -forward;
        }
    }
    (up, lateral, forward)
}

/// The mesh projected into the front and side views, ready to rasterize, plus the overlay's
/// joint positions per view.
pub struct Scene {
    /// Triangles of both views.
    pub triangles: Vec<ScreenTriangle>,
    /// Joint pixel positions (x, y) in the front view, then in the side view.
    pub joints: [Vec<[f64; 2]>; 2],
    /// Legend entries (name, colour) for the parts present, or the heat map's ends.
    pub legend: Vec<(String, [u8; 3])>,
    /// Captions of the two views and where they go (x of the view's left edge).
    pub captions: [(String, f64); 2],
}

/// Heat-map colour of a weight in [0, 1] (dark blue → cyan → yellow → red).
pub fn heat(w: f32) -> [u8; 3] {
    const STOPS: [(f32, [f32; 3]); 5] = [
        (0.0, [30.0, 40.0, 110.0]),
        (0.25, [40.0, 120.0, 200.0]),
        (0.5, [60.0, 200.0, 170.0]),
        (0.75, [240.0, 210.0, 60.0]),
        (1.0, [220.0, 50.0, 40.0]),
    ];
    let w = w.clamp(0.0, 1.0);
    for k in 1..STOPS.len() {
        let (t1, c1) = STOPS[k];
        if w <= t1 {
            let (t0, c0) = STOPS[k - 1];
            let f = (w - t0) / (t1 - t0);
            return [0, 1, 2].map(|i| (c0[i] + (c1[i] - c0[i]) * f).round() as u8);
        }
    }
    [220, 50, 40]
}

/// Projects the mesh and the skeleton into the two views of a `p.width × p.height` image.
/// `weights`: per vertex (joint, weight) pairs, when the rig has them (part colours then follow
/// each vertex's strongest joint; without them, its nearest joint).
pub fn scene(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    p: &PreviewParams,
) -> Result<Scene> {
    check_scene_input(positions, triangles, skeleton, weights, p)?;
    let pos: Vec<DVec3> = positions
        .iter()
        .map(|v| DVec3::from(v.map(f64::from)))
        .collect();
    let colours = vertex_colours(&pos, skeleton, weights, p)?;
    let layout = fit_views(positions, &pos, skeleton, p);
    let tris = project_triangles(&layout, triangles, &pos, &colours);
    let joints = [0, 1].map(|k| {
        skeleton
            .joints
            .iter()
            .map(|j| {
                let s = layout.views[k].project(DVec3::from(j.position.map(f64::from)));
                [s[0], s[1]]
            })
            .collect()
    });
    let legend = legend_entries(p, triangles, &colours);
    Ok(Scene {
        triangles: tris,
        joints,
        legend,
        captions: [
            ("front".into(), 0.0),
            ("side (character's left)".into(), layout.view_w),
        ],
    })
}

/// Refuses what [`scene`] cannot draw: no triangles, a triangle past the vertices, weights not
/// one list per vertex, a non-finite position, an image size outside 320×240 to 8192×8192.
fn check_scene_input(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    p: &PreviewParams,
) -> Result<()> {
    if positions.is_empty() || triangles.is_empty() {
        return Err(Error::argument(
            "nothing to draw: the rig's mesh has no triangles",
        ));
    }
    if let Some(t) = triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= positions.len()))
    {
        return Err(Error::argument(format!(
            "the rig's mesh has a triangle {t:?} past its {} vertices",
            positions.len()
        )));
    }
    if let Some(w) = weights.filter(|w| w.len() != positions.len()) {
        return Err(Error::argument(format!(
            "the rig has weights for {} vertices, its mesh {}",
            w.len(),
            positions.len()
        )));
    }
    if !positions.iter().flatten().all(|c| c.is_finite())
        || !skeleton
            .joints
            .iter()
            .flat_map(|j| j.position)
            .all(|c| c.is_finite())
    {
        return Err(Error::argument("the rig has a non-finite position"));
    }
    if p.width < 320 || p.height < 240 || p.width > 8192 || p.height > 8192 {
        return Err(Error::argument(format!(
            "preview size {}×{}: use 320×240 to 8192×8192",
            p.width, p.height
        )));
    }
    Ok(())
}

/// Every vertex's colour: with `p.weights`, the heat of that joint's weight; else its body
/// part's colour.
fn vertex_colours(
    pos: &[DVec3],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    p: &PreviewParams,
) -> Result<Vec<[u8; 3]>> {
    match &p.weights {
        Some(name) => weight_colours(name, skeleton, weights),
        None => Ok(part_colours(pos, skeleton, weights)),
    }
}

/// The heat-map colour of every vertex's weight for the joint called (or canonically named)
/// `name`.
fn weight_colours(
    name: &str,
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
) -> Result<Vec<[u8; 3]>> {
    let Some(j) = skeleton
        .joints
        .iter()
        .position(|j| j.name == name || j.canonical.as_deref() == Some(name))
    else {
        let names: Vec<&str> = skeleton.joints.iter().map(|j| j.name.as_str()).collect();
        return Err(Error::argument(format!(
            "--weights {name}: no such joint (the rig has {})",
            names.join(", ")
        )));
    };
    let Some(w) = weights else {
        return Err(Error::argument(
            "--weights needs a rig with skinning weights (a .glb)",
        ));
    };
    Ok(w.iter()
        .map(|vw| {
            heat(
                vw.iter()
                    .find(|(k, _)| *k as usize == j)
                    .map_or(0.0, |(_, x)| *x),
            )
        })
        .collect())
}

/// The body-part colour of every vertex: the part of its strongest joint (with `weights`), else
/// of its nearest joint.
fn part_colours(
    pos: &[DVec3],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
) -> Vec<[u8; 3]> {
    let nj = skeleton.joints.len();
    let parts = joint_parts(skeleton);
    let jp = skeleton.positions_f64();
    (0..pos.len())
        .map(|v| {
            let strongest = weights.and_then(|w| {
                w.get(v)?
                    .iter()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(j, _)| *j as usize)
            });
            let j = strongest.filter(|&j| j < nj).or_else(|| {
                (0..nj).min_by(|&a, &b| {
                    jp[a]
                        .distance_squared(pos[v])
                        .total_cmp(&jp[b].distance_squared(pos[v]))
                })
            });
            PARTS[j.map_or(6, |j| parts[j])].1
        })
        .collect()
}

/// The two views laid out in the image, and the depth range they share.
struct Layout {
    /// Front, then side.
    views: Vec<View>,
    /// The body's (nearest, farthest) extent along the views' `toward` axes.
    depth: (f64, f64),
    /// Width of one view (half the image).
    view_w: f64,
}

/// Lays out the front and side views: one scale for both, fitting the larger extent of the
/// body (`pos`, `positions` as f64) into its half of the image, each view centred on the body.
fn fit_views(
    positions: &[[f32; 3]],
    pos: &[DVec3],
    skeleton: &Skeleton,
    p: &PreviewParams,
) -> Layout {
    let (up, lateral, forward) = body_axes(skeleton);
    // Front: the camera in front, looking back; screen right = the character's left. Side: the
    // camera at the character's left, screen right = its back.
    let bases = [(lateral, up, forward), (-forward, up, lateral)];
    // One scale for both views, fitting the larger extent into its half of the image.
    let (lo, hi) = crate::mesh::bounding_box(positions);
    let mid = DVec3::new(
        (lo[0] + hi[0]) as f64 / 2.0,
        (lo[1] + hi[1]) as f64 / 2.0,
        (lo[2] + hi[2]) as f64 / 2.0,
    );
    let top = 44.0; // caption band
    let bottom = 64.0; // legend band
    let (w, h) = (p.width as f64, p.height as f64);
    let view_w = w / 2.0;
    let view_h = h - top - bottom;
    let mut scale = f64::INFINITY;
    let mut depth = (f64::INFINITY, f64::NEG_INFINITY);
    // Each view's projected extents, once: they set the common scale and centre the view (the
    // body's axes need not be the bounding box's).
    let mut extents = Vec::with_capacity(bases.len());
    for &(r, u, t) in &bases {
        let (mut x, mut y) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for q in pos {
            let d = *q - mid;
            let (a, b, c) = (d.dot(r), d.dot(u), d.dot(t));
            x = (x.0.min(a), x.1.max(a));
            y = (y.0.min(b), y.1.max(b));
            depth = (depth.0.min(c), depth.1.max(c));
        }
        let ex = (x.1 - x.0).max(1e-30);
        let ey = (y.1 - y.0).max(1e-30);
        scale = scale.min(0.86 * view_w / ex).min(0.92 * view_h / ey);
        extents.push((x, y));
    }
    let views: Vec<View> = bases
        .iter()
        .zip(&extents)
        .enumerate()
        .map(|(k, (&(right, up, toward), &(x, y)))| View {
            right,
            up,
            toward,
            centre: [view_w * (k as f64 + 0.5), top + view_h / 2.0],
            mid: mid + right * (x.0 + x.1) / 2.0 + up * (y.0 + y.1) / 2.0,
            scale,
        })
        .collect();
    Layout {
        views,
        depth,
        view_w,
    }
}

/// Every triangle projected into each view of `layout` (all of the first view's, then the
/// second's), flat-shaded by its normal against the view direction.
fn project_triangles(
    layout: &Layout,
    triangles: &[[u32; 3]],
    pos: &[DVec3],
    colours: &[[u8; 3]],
) -> Vec<ScreenTriangle> {
    let depth = layout.depth;
    let span = (depth.1 - depth.0).max(1e-30);
    let mut tris = Vec::with_capacity(triangles.len() * 2);
    for view in &layout.views {
        for t in triangles {
            let c = t.map(|i| pos[i as usize]);
            let n = (c[1] - c[0]).cross(c[2] - c[0]);
            let shade = if n.length() > 0.0 {
                0.32 + 0.68 * n.normalize().dot(view.toward).abs()
            } else {
                0.32
            };
            let base = colours[t[0] as usize];
            let colour = [
                (base[0] as f64 * shade).round() as u8,
                (base[1] as f64 * shade).round() as u8,
                (base[2] as f64 * shade).round() as u8,
                255,
            ];
            let corners = c.map(|q| {
                let s = view.project(q);
                // Depth 0 nearest the camera (which looks along −toward).
                [
                    s[0] as f32,
                    s[1] as f32,
                    (0.001 + 0.998 * (depth.1 - s[2]) / span) as f32,
                ]
            });
            tris.push(ScreenTriangle { corners, colour });
        }
    }
    tris
}

/// The legend: with `p.weights`, the heat map's ends; else the body parts the triangles show.
fn legend_entries(
    p: &PreviewParams,
    triangles: &[[u32; 3]],
    colours: &[[u8; 3]],
) -> Vec<(String, [u8; 3])> {
    match &p.weights {
        Some(name) => vec![
            (format!("{name}: weight 0"), heat(0.0)),
            ("0.5".to_string(), heat(0.5)),
            ("1".to_string(), heat(1.0)),
        ],
        None => {
            let mut present = [false; 7];
            for t in triangles {
                let c = colours[t[0] as usize];
                if let Some(k) = PARTS.iter().position(|(_, pc)| *pc == c) {
                    present[k] = true;
                }
            }
            PARTS
                .iter()
                .zip(present)
                .filter(|(_, on)| *on)
                .map(|((n, c), _)| (n.to_string(), *c))
                .collect()
        }
    }
}

/// The CPU rasterizer, twin of [`gpu::raster`]: a pixel is covered when its centre is inside the
/// triangle (edges included), the nearest depth wins, the flat colour is written.
pub fn raster_cpu(tris: &[ScreenTriangle], width: u32, height: u32) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let mut rgba = BACKGROUND.repeat(w * h);
    let mut zbuf = vec![1.0f32; w * h]; // the GPU's depth clear value
    for t in tris {
        let [a, b, c] = t.corners;
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area == 0.0 || !area.is_finite() {
            continue;
        }
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as isize).min(w as isize - 1);
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as isize).min(h as isize - 1);
        if x1 < 0 || y1 < 0 {
            continue;
        }
        let edge = |p: [f32; 3], q: [f32; 3], x: f32, y: f32| {
            (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0])
        };
        for y in y0..=y1 as usize {
            let py = y as f32 + 0.5;
            for x in x0..=x1 as usize {
                let px = x as f32 + 0.5;
                let (w0, w1, w2) = (edge(b, c, px, py), edge(c, a, px, py), edge(a, b, px, py));
                let inside = if area > 0.0 {
                    w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
                } else {
                    w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
                };
                if !inside {
                    continue;
                }
                let z = (w0 * a[2] + w1 * b[2] + w2 * c[2]) / area;
                let i = y * w + x;
                if z < zbuf[i] {
                    zbuf[i] = z;
                    rgba[i * 4..i * 4 + 4].copy_from_slice(&t.colour);
                }
            }
        }
    }
    rgba
}

/// Renders the preview: rasterizes the scene (on `gpu` when given and healthy, else on the
/// CPU; a GPU fault falls back with a notice, see [`crate::gpu::with_fallback`]) and draws the
/// skeleton, the names, the captions and the legend over it.
pub fn render(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    skeleton: &Skeleton,
    weights: Option<&[Vec<(u32, f32)>]>,
    p: &PreviewParams,
    gpu: Option<&crate::gpu::GpuContext>,
) -> Result<Image> {
    let s = scene(positions, triangles, skeleton, weights, p)?;
    let (rgba, backend) = crate::gpu::with_fallback(
        gpu,
        "the preview render",
        |g| {
            Ok((
                gpu::raster(g, &s.triangles, p.width, p.height)?,
                g.info.name.clone(),
            ))
        },
        || {
            Ok((
                raster_cpu(&s.triangles, p.width, p.height),
                "cpu".to_string(),
            ))
        },
    )?;
    let mut img = Image {
        width: p.width,
        height: p.height,
        rgba,
        backend,
    };
    overlay(&mut img, &s, skeleton, p);
    Ok(img)
}

fn overlay(img: &mut Image, s: &Scene, skeleton: &Skeleton, p: &PreviewParams) {
    let mut c = text::Canvas::new(img);
    let white = [236, 239, 244, 255];
    let mut taken = 0.0; // right end of what the top line already holds
    if !p.title.is_empty() {
        c.text(12.0, 12.0, &p.title, 2, white);
        taken = 12.0 + text::width(&p.title, 2) + 24.0;
    }
    for (cap, x) in &s.captions {
        let w = text::width(cap, 2);
        let at = (x + (p.width as f64 / 2.0 - w) / 2.0).max(taken);
        c.text(at, 12.0, cap, 2, [180, 190, 205, 255]);
        taken = at + w + 24.0;
    }
    c.line(
        p.width as f64 / 2.0,
        44.0,
        p.width as f64 / 2.0,
        p.height as f64 - 64.0,
        1.0,
        [70, 76, 88, 255],
    );
    if p.skeleton {
        for (k, joints) in s.joints.iter().enumerate() {
            for (i, j) in skeleton.joints.iter().enumerate() {
                if let Some(pi) = j.parent {
                    let (a, b) = (joints[pi], joints[i]);
                    c.line(a[0], a[1], b[0], b[1], 4.5, [20, 22, 28, 255]);
                    c.line(a[0], a[1], b[0], b[1], 2.5, BONE);
                }
            }
            for q in joints {
                c.disc(q[0], q[1], 6.5, [20, 22, 28, 255]);
                c.disc(q[0], q[1], 4.5, JOINT);
            }
            if k == 0 {
                // Names in the front view: left of the body's midline to the left, else right.
                let mid = p.width as f64 / 4.0;
                let mut placed: Vec<[f64; 4]> = Vec::new();
                for (i, j) in skeleton.joints.iter().enumerate() {
                    let q = joints[i];
                    let w = text::width(&j.name, 2);
                    let left = q[0] < mid - 4.0;
                    let mut x = if left { q[0] - 12.0 - w } else { q[0] + 12.0 };
                    let mut y = q[1] - 8.0;
                    if !(q[0].abs() < 1e6 && q[1].abs() < 1e6) {
                        continue; // far off the image: no label
                    }
                    x = x.clamp(4.0, (p.width as f64 / 2.0 - w - 4.0).max(4.0));
                    // Move down past labels already placed where this one would overlap (each
                    // step passes one of them, so at most that many steps).
                    for _ in 0..=placed.len() {
                        match placed
                            .iter()
                            .find(|r| x < r[2] && x + w > r[0] && y < r[3] && y + 16.0 > r[1])
                        {
                            Some(r) => y = r[3] + 1.0,
                            None => break,
                        }
                    }
                    c.label(x, y, &j.name, 2, white);
                    placed.push([x, y, x + w, y + 16.0]);
                }
            }
        }
    }
    // Legend.
    let y = p.height as f64 - 44.0;
    let mut x = 16.0;
    for (name, col) in &s.legend {
        c.rect(x, y, 24.0, 24.0, [col[0], col[1], col[2], 255]);
        x += 32.0;
        c.text(x, y + 4.0, name, 2, white);
        x += text::width(name, 2) + 28.0;
    }
    if p.skeleton {
        c.disc(x + 12.0, y + 12.0, 6.5, [20, 22, 28, 255]);
        c.disc(x + 12.0, y + 12.0, 4.5, JOINT);
        c.text(x + 28.0, y + 4.0, "joint", 2, white);
        x += 28.0 + text::width("joint", 2) + 28.0;
        c.line(x, y + 12.0, x + 28.0, y + 12.0, 2.5, BONE);
        c.text(x + 36.0, y + 4.0, "bone", 2, white);
    }
    let by = format!("rendered on {}", img_backend(&c));
    let bw = text::width(&by, 1);
    c.text(
        p.width as f64 - bw - 12.0,
        p.height as f64 - 16.0,
        &by,
        1,
        [120, 128, 140, 255],
    );
}

fn img_backend(c: &text::Canvas) -> String {
    c.backend().to_string()
}
