//! Meshes as loaded from a file, and the cleaning that every later stage runs on.
//!
//! Shapes and conventions (libigl style):
//! - `positions`: #V × 3 `f32`, in the file's scene units (see [`SourceInfo::units`]); glTF node
//!   transforms are applied, so a glTF mesh is in scene space.
//! - `triangles`: #F × 3 `u32` indices into `positions`, winding as stored in the file.
//! - `origins`: #V entries: for every vertex, the part of the file and the vertex index inside it,
//!   so results can be written back onto the original asset.
//!
//! [`Mesh::load`] reads a file; [`clean::clean`] welds, drops degenerate faces and unreferenced
//! vertices, finds components and counts boundary/non-manifold edges, returning a [`clean::Cleaned`]
//! whose `raw_to_clean` maps every loaded vertex to its cleaned vertex.

pub mod body;
pub mod clean;
pub mod envelope;
mod fbx;
pub use fbx::{FbxSkin, PartWeights};
pub(crate) mod gltf_ext;
pub(crate) mod gltf_load;
pub mod library;
mod obj;
mod off;
mod ply;
pub mod proxy;
pub mod refine;
mod stl;
pub mod topology;

pub use topology::VertexFaces;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// File formats we read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Wavefront OBJ (polygons are fan-triangulated; groups are kept).
    Obj,
    /// glTF 2.0 JSON with external or embedded buffers.
    Gltf,
    /// glTF 2.0 binary container.
    Glb,
    /// Stanford PLY, ASCII or binary (little/big endian), faces or triangle strips.
    Ply,
    /// STL, ASCII or binary.
    Stl,
    /// OFF (Object File Format), ASCII, as Pinocchio and CGAL data come (polygons are
    /// fan-triangulated).
    Off,
    /// Autodesk FBX, binary or ASCII (read by ufbx; axes and unit converted to +Y up, metres;
    /// polygons triangulated; one part per mesh instance).
    Fbx,
}

impl Format {
    /// The format named by a path's extension (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "obj" => Format::Obj,
            "gltf" => Format::Gltf,
            "glb" => Format::Glb,
            "ply" => Format::Ply,
            "stl" => Format::Stl,
            "off" => Format::Off,
            "fbx" => Format::Fbx,
            _ => return None,
        })
    }
}

/// Length unit of the positions, as the file declares it. Nothing is guessed: formats that
/// declare no unit report [`Units::Unspecified`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// glTF 2.0 specifies metres; FBX is converted to them from its declared unit.
    Meters,
    /// The format carries no unit (OBJ, PLY, STL, OFF).
    Unspecified,
}

/// Up axis as the file declares it, plus an estimate that is labelled as one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +Y is up (declared by glTF 2.0; FBX is converted to it from its declared axes).
    PlusY,
    /// The format declares no up axis.
    Unspecified,
}

impl UpAxis {
    /// The declared (up, front) unit vectors: glTF's +Y up with the asset facing +Z (FBX is
    /// converted to the same), or `None` when nothing is declared.
    pub fn axes(self) -> Option<([f64; 3], [f64; 3])> {
        match self {
            UpAxis::PlusY => Some(([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])),
            UpAxis::Unspecified => None,
        }
    }
}

/// One part of the source file that contributed vertices: a glTF primitive instance (node ×
/// mesh × primitive), or the whole file for the other formats.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Part {
    /// Human name: `node 'Body' / mesh 0 / primitive 1`, or the file's name.
    pub name: String,
    /// glTF node index (None for non-glTF files).
    pub node: Option<usize>,
    /// glTF mesh index.
    pub mesh: Option<usize>,
    /// glTF primitive index inside the mesh.
    pub primitive: Option<usize>,
    /// Vertices this part contributed (in its own numbering).
    pub vertices: usize,
    /// The transform applied to its positions (glTF: the node's world transform, or for a
    /// skinned mesh its bind placement, joint world × inverse bind matrix), column-major.
    #[serde(skip)]
    pub placement: Option<[f32; 16]>,
    /// For a mesh the file does not skin but hangs under a joint of one of its skins (a
    /// robot's plate, a helmet, a prop in a hand): that joint's name, the nearest such
    /// ancestor. The file moves the part rigidly with that bone; the skinning keeps it so
    /// ([`crate::skin::held`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_by: Option<String>,
}

/// Where a loaded vertex came from: `part` indexes [`SourceInfo::parts`], `index` is the vertex's
/// index inside that part (for OBJ and PLY/STL the file's own 0-based vertex number).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexOrigin {
    /// Index into [`SourceInfo::parts`].
    pub part: u32,
    /// Vertex index inside the part.
    pub index: u32,
}

/// What the file said about itself.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SourceInfo {
    /// The file read.
    pub path: PathBuf,
    /// Its format.
    pub format: Format,
    /// Vertex count as stored in the file (OBJ `v` records, PLY `vertex` elements, glTF vertices
    /// summed over the primitive instances, STL 3 per facet, OFF its declared count).
    pub file_vertices: usize,
    /// Face count as stored (polygons before triangulation; for PLY strips, the strip triangles).
    pub file_faces: usize,
    /// Declared length unit.
    pub units: Units,
    /// Declared up axis.
    pub up_axis: UpAxis,
    /// The parts that contributed vertices.
    pub parts: Vec<Part>,
    /// Notes from the loader (skipped non-triangle primitives, polygons triangulated, ...).
    pub notes: Vec<String>,
}

/// A triangle mesh as loaded (not yet cleaned).
#[derive(Clone, Debug)]
pub struct Mesh {
    /// #V × 3 vertex positions, scene units.
    pub positions: Vec<[f32; 3]>,
    /// #F × 3 vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// #V source locations of the vertices.
    pub origins: Vec<VertexOrigin>,
    /// Group names (OBJ `g`/`o`, glTF node or mesh names); may be empty.
    pub groups: Vec<String>,
    /// #F group index per triangle (into `groups`), or empty when there are no groups.
    pub triangle_groups: Vec<u32>,
    /// What the file declared.
    pub source: SourceInfo,
    /// What the file carries beyond its shape (texture coordinates, normals, materials, vertex
    /// colours), kept for the output; `None` when it has none of them or its loader keeps none
    /// (the glTF input is written back from the file itself). The rig never reads it.
    pub appearance: Option<Appearance>,
}

/// A file's surface attributes as the output writes them. Its vertices are the file's own
/// corners: a loaded vertex on a texture or normal seam appears once per distinct (texture
/// coordinate, normal) pair, each mapping back to it through [`Appearance::vertex`] (and through
/// `Cleaned::raw_to_clean` to the rig's vertex, for its weights).
#[derive(Clone, Debug, Default)]
pub struct Appearance {
    /// Per output vertex: the loaded vertex (index into [`Mesh::positions`]) it is a copy of.
    pub vertex: Vec<u32>,
    /// Per output vertex: its texture coordinate as the file stores it (OBJ: V up, origin at
    /// the bottom left), or empty when the file has none.
    pub texcoords: Vec<[f32; 2]>,
    /// Per output vertex: its unit normal, or empty when the file has none (a zero or missing
    /// normal where others are given is replaced by the area-weighted normal of its faces).
    pub normals: Vec<[f32; 3]>,
    /// Per loaded vertex (index as [`Mesh::positions`]): its linear RGBA colour (the file's
    /// sRGB values decoded), or empty when the file has none.
    pub colors: Vec<[f32; 4]>,
    /// Per loaded triangle (parallel to [`Mesh::triangles`], same winding): its corners as
    /// output vertices.
    pub triangles: Vec<[u32; 3]>,
    /// Per loaded triangle: its material (index into `materials`), or [`NO_MATERIAL`]; empty
    /// when the file has no materials.
    pub triangle_material: Vec<u32>,
    /// The materials the triangles use, in the file's order.
    pub materials: Vec<Material>,
    /// What could not be kept (a missing material library or texture, an image format glTF
    /// cannot carry), one line each; also among [`SourceInfo::notes`].
    pub notices: Vec<String>,
}

/// [`Appearance::triangle_material`] of a triangle with no material.
pub const NO_MATERIAL: u32 = u32::MAX;

/// A material as the output writes it (glTF metallic-roughness terms).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Its name in the file.
    pub name: String,
    /// Linear RGBA base colour factor (multiplies the texture, as OBJ's `Kd` multiplies
    /// `map_Kd`).
    pub base_color: [f32; 4],
    /// Metallic factor in [0, 1].
    pub metallic: f32,
    /// Roughness factor in [0, 1].
    pub roughness: f32,
    /// The base colour texture, if the file names one that could be read.
    pub texture: Option<Texture>,
}

/// An image file, embedded in the output as it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// The file's name (for the image's name in the output).
    pub name: String,
    /// `image/png` or `image/jpeg`, from the bytes' signature.
    pub mime: &'static str,
    /// The file's bytes.
    pub bytes: Vec<u8>,
}

impl Texture {
    /// The glTF image MIME type of `bytes` (PNG or JPEG, by signature), or `None` for any other
    /// format (glTF 2.0 carries no other without an extension).
    pub fn mime_of(bytes: &[u8]) -> Option<&'static str> {
        if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some("image/png")
        } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
            Some("image/jpeg")
        } else {
            None
        }
    }
}

/// The linear value of an sRGB-encoded colour component in [0, 1].
pub fn srgb_to_linear(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A scene-space mesh as the glTF and FBX loaders assemble it, part by part: both place every
/// instance in the scene (metres, +Y up) and record where each vertex came from.
#[derive(Default)]
pub(crate) struct SceneBuilder {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub origins: Vec<VertexOrigin>,
    pub groups: Vec<String>,
    pub triangle_groups: Vec<u32>,
    pub parts: Vec<Part>,
    pub notes: Vec<String>,
}

impl SceneBuilder {
    /// The mesh read from `path`, in metres with +Y up; `file_vertices` / `file_faces` as the
    /// file counts them.
    pub fn into_mesh(
        self,
        path: &Path,
        format: Format,
        file_vertices: usize,
        file_faces: usize,
    ) -> Mesh {
        Mesh {
            positions: self.positions,
            triangles: self.triangles,
            origins: self.origins,
            groups: self.groups,
            triangle_groups: self.triangle_groups,
            source: SourceInfo {
                path: path.to_path_buf(),
                format,
                file_vertices,
                file_faces,
                units: Units::Meters,
                up_axis: UpAxis::PlusY,
                parts: self.parts,
                notes: self.notes,
            },
            appearance: None,
        }
    }
}

/// Largest vertex or face count any loader accepts before allocating (guards hostile headers).
pub const MAX_ELEMENTS: usize = 1 << 28;

impl Mesh {
    /// A mesh of one part read from `path` (PLY, STL, OFF): every vertex its own origin in
    /// file order, no groups, no declared units or axes; `file_faces` as the file counts them.
    pub(crate) fn single_part(
        path: &Path,
        format: Format,
        positions: Vec<[f32; 3]>,
        triangles: Vec<[u32; 3]>,
        file_faces: usize,
        notes: Vec<String>,
    ) -> Mesh {
        let n = positions.len();
        Mesh {
            origins: (0..n as u32)
                .map(|index| VertexOrigin { part: 0, index })
                .collect(),
            positions,
            triangles,
            groups: Vec::new(),
            triangle_groups: Vec::new(),
            source: SourceInfo {
                path: path.to_path_buf(),
                format,
                file_vertices: n,
                file_faces,
                units: Units::Unspecified,
                up_axis: UpAxis::Unspecified,
                parts: vec![Part {
                    name: path
                        .file_name()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    node: None,
                    mesh: None,
                    primitive: None,
                    vertices: n,
                    placement: None,
                    held_by: None,
                }],
                notes,
            },
            appearance: None,
        }
    }

    /// Reads a mesh file, choosing the loader from the extension (`.obj .gltf .glb .ply .stl .off
    /// .fbx`).
    ///
    /// The result is validated: every coordinate finite, every index in range, at least one
    /// triangle. Errors name the file and the problem in one line.
    pub fn load(path: impl AsRef<Path>) -> Result<Mesh> {
        let path = path.as_ref();
        let format = Format::from_path(path).ok_or_else(|| Error::UnknownFormat {
            path: path.to_path_buf(),
        })?;
        if path.is_dir() {
            return Err(Error::Io {
                path: path.to_path_buf(),
                message: "is a directory, not a mesh file".into(),
            });
        }
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        Self::from_bytes(&bytes, format, path)
    }

    /// An FBX file's mesh ([`Mesh::load`]) and the skin it carries ([`FbxSkin`]: its bones
    /// and, per part of the mesh, their weights; `None` when no mesh in it is skinned), from
    /// one read and one parse. Rigging ignores the skin; `autorig eval` reads it as a reference
    /// rig.
    pub fn load_fbx_with_skin(path: &Path) -> Result<(Mesh, Option<FbxSkin>)> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        if bytes.is_empty() {
            return Err(Error::parse(path, "file is empty"));
        }
        let (mesh, skin) = fbx::load_with_skin(&bytes, path)?;
        mesh.validate()?;
        Ok((mesh, skin))
    }

    /// Parses a mesh from bytes already in memory; `path` is used for messages and, for `.gltf`,
    /// to resolve external buffers relative to it.
    pub fn from_bytes(bytes: &[u8], format: Format, path: &Path) -> Result<Mesh> {
        if bytes.is_empty() {
            return Err(Error::parse(path, "file is empty"));
        }
        let mesh = match format {
            Format::Obj => obj::load(bytes, path)?,
            Format::Gltf | Format::Glb => gltf_load::load(bytes, format, path)?,
            Format::Ply => ply::load(bytes, path)?,
            Format::Stl => stl::load(bytes, path)?,
            Format::Off => off::load(bytes, path)?,
            Format::Fbx => fbx::load(bytes, path)?,
        };
        mesh.validate()?;
        Ok(mesh)
    }

    /// Checks the invariants every later stage relies on.
    pub fn validate(&self) -> Result<()> {
        let path = &self.source.path;
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(Error::parse(
                path,
                format!(
                    "vertex {i} has a non-finite coordinate ({:?})",
                    self.positions[i]
                ),
            ));
        }
        let n = self.positions.len() as u64;
        if let Some((f, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as u64 >= n))
        {
            return Err(Error::parse(
                path,
                format!("face {f} refers to vertex {t:?}, but there are only {n} vertices"),
            ));
        }
        if self.triangles.is_empty() {
            return Err(Error::parse(path, "contains no faces"));
        }
        assert_eq!(
            self.origins.len(),
            self.positions.len(),
            "one origin per vertex"
        );
        assert!(
            self.triangle_groups.is_empty() || self.triangle_groups.len() == self.triangles.len(),
            "triangle_groups is empty or has one entry per triangle"
        );
        if let Some(a) = &self.appearance {
            let nv = a.vertex.len();
            assert!(
                a.triangles.len() == self.triangles.len()
                    && a.triangles.iter().flatten().all(|&k| (k as usize) < nv)
                    && a.vertex.iter().all(|&v| (v as u64) < n)
                    && (a.texcoords.is_empty() || a.texcoords.len() == nv)
                    && (a.normals.is_empty() || a.normals.len() == nv)
                    && (a.colors.is_empty() || a.colors.len() == self.positions.len())
                    && (a.triangle_material.is_empty()
                        || a.triangle_material.len() == self.triangles.len()),
                "the appearance matches the mesh"
            );
        }
        Ok(())
    }

    /// Axis-aligned bounding box `(min, max)` of the positions.
    pub fn bounding_box(&self) -> ([f32; 3], [f32; 3]) {
        bounding_box(&self.positions)
    }
}

/// Axis-aligned bounding box `(min, max)` of #V × 3 positions (`([0;3],[0;3])` when empty).
pub fn bounding_box(positions: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    if positions.is_empty() {
        return ([0.0; 3], [0.0; 3]);
    }
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// A fixed-size guard for counts read from file headers: refuses a count that cannot fit before
/// anything is allocated for it.
pub(crate) fn check_count(path: &Path, what: &str, count: u64, max: usize) -> Result<usize> {
    if count > max as u64 {
        return Err(Error::parse(
            path,
            format!("declares {count} {what}, more than the {max} this tool accepts"),
        ));
    }
    Ok(count as usize)
}

/// Fan-triangulates one polygon of `n ≥ 3` corners given as indices, pushing the triangles.
pub(crate) fn fan(corners: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..corners.len().saturating_sub(1) {
        out.push([corners[0], corners[k], corners[k + 1]]);
    }
}
