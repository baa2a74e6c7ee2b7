//! `autorig info`: what a mesh file holds before and after cleaning, with time per step.

use autorig::geometry::{Operators, OperatorsInfo};
use autorig::gpu::GpuContext;
use autorig::mesh::{
    self,
    clean::{CleanReport, Topology},
    Mesh, Part, Units, UpAxis,
};
use autorig::Result;
use std::fmt;
use std::path::Path;
use std::time::Instant;

/// Everything `autorig info` reports (serialised as its `--json` output).
#[derive(Clone, Debug, serde::Serialize)]
pub struct InfoReport {
    /// The file.
    pub path: String,
    /// Its format.
    pub format: mesh::Format,
    /// Declared unit.
    pub units: Units,
    /// Declared up axis.
    pub up_axis: UpAxis,
    /// Vertex count as stored in the file.
    pub file_vertices: usize,
    /// Face count as stored (polygons, or strip triangles).
    pub file_faces: usize,
    /// Triangles after triangulation, before cleaning.
    pub loaded_triangles: usize,
    /// Groups found (OBJ groups, glTF nodes/meshes).
    pub groups: Vec<String>,
    /// The file's parts (glTF primitive instances).
    pub parts: Vec<Part>,
    /// Cleaning counts.
    pub cleaned: CleanReport,
    /// Bounding box minimum corner (cleaned mesh).
    pub bbox_min: [f32; 3],
    /// Bounding box maximum corner.
    pub bbox_max: [f32; 3],
    /// Bounding box size.
    pub bbox_size: [f32; 3],
    /// Operators (L, M, normals, NCV).
    pub operators: OperatorsInfo,
    /// Seconds per step: load, clean, operators.
    pub timings_s: Timings,
    /// Loader notes.
    pub notes: Vec<String>,
}

/// Seconds per step.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Timings {
    /// Reading and parsing the file.
    pub load: f64,
    /// Cleaning.
    pub clean: f64,
    /// L, M, normals and NCV.
    pub operators: f64,
}

/// Cleans `mesh` (loaded from `path` in `load` seconds) and builds its operators, timing each
/// step. Loading is the caller's, so a bad file fails before any GPU is opened.
pub fn info(path: &Path, mesh: &Mesh, load: f64, gpu: Option<&GpuContext>) -> Result<InfoReport> {
    let t = Instant::now();
    let cleaned = mesh::clean::clean(mesh);
    let clean = t.elapsed().as_secs_f64();
    if cleaned.triangles.is_empty() {
        return Err(autorig::Error::InvalidMesh {
            path: path.to_path_buf(),
            message: "no faces left after dropping degenerate ones".into(),
        });
    }
    let t = Instant::now();
    let ops = Operators::build(&cleaned.positions, &cleaned.triangles, gpu)?;
    let operators = t.elapsed().as_secs_f64();
    let (lo, hi) = mesh::bounding_box(&cleaned.positions);
    Ok(InfoReport {
        path: path.display().to_string(),
        format: mesh.source.format,
        units: mesh.source.units,
        up_axis: mesh.source.up_axis,
        file_vertices: mesh.source.file_vertices,
        file_faces: mesh.source.file_faces,
        loaded_triangles: mesh.triangles.len(),
        groups: mesh.groups.clone(),
        parts: mesh.source.parts.clone(),
        cleaned: cleaned.report,
        bbox_min: lo,
        bbox_max: hi,
        bbox_size: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        operators: ops.info,
        timings_s: Timings {
            load,
            clean,
            operators,
        },
        notes: mesh.source.notes.clone(),
    })
}

impl fmt::Display for InfoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let units = match self.units {
            Units::Meters => "metres",
            Units::Unspecified => "units not declared",
        };
        let up = match self.up_axis {
            UpAxis::PlusY => "+Y up",
            UpAxis::Unspecified => "up axis not declared",
        };
        let c = &self.cleaned;
        writeln!(f, "{}  ({:?}, {units}, {up})", self.path, self.format)?;
        writeln!(
            f,
            "  file        {} vertices, {} faces ({} triangles)",
            self.file_vertices, self.file_faces, self.loaded_triangles
        )?;
        if self.parts.len() > 1 || !self.groups.is_empty() {
            writeln!(
                f,
                "  parts       {} parts, {} groups",
                self.parts.len(),
                self.groups.len()
            )?;
        }
        writeln!(
            f,
            "  cleaned     {} vertices, {} triangles (welded {}, degenerate {}, duplicate {}, unreferenced {})",
            c.vertices, c.triangles, c.welded, c.degenerate_faces, c.duplicate_faces, c.unreferenced_vertices
        )?;
        let topo = |t: &Topology| {
            let sizes: Vec<String> = t.largest_components.iter().map(|s| s.to_string()).collect();
            format!(
                "{} components ({} through edges; vertices: {}{}); {} edges: {} boundary, {} non-manifold; {} non-manifold vertices",
                t.components,
                t.edge_components,
                sizes.join(", "),
                if t.components > sizes.len() { ", ..." } else { "" },
                t.edges,
                t.boundary_edges,
                t.non_manifold_edges,
                t.non_manifold_vertices
            )
        };
        writeln!(f, "  before      {}", topo(&c.before))?;
        writeln!(f, "  after       {}", topo(&c.after))?;
        let v = |a: [f32; 3]| format!("({:.4}, {:.4}, {:.4})", a[0], a[1], a[2]);
        writeln!(
            f,
            "  bbox        min {} max {} size {}",
            v(self.bbox_min),
            v(self.bbox_max),
            v(self.bbox_size)
        )?;
        let o = &self.operators;
        writeln!(
            f,
            "  operators   L nnz {}, area {:.6}, floored faces {}, negative weights {}, NCV mean {:.5} [normals/NCV: {}]",
            o.nnz, o.laplacian.area, o.laplacian.floored_faces, o.laplacian.negative_weights, o.ncv_mean, o.normals_ncv_backend
        )?;
        let t = &self.timings_s;
        writeln!(
            f,
            "  time        load {:.3} s, clean {:.3} s, operators {:.3} s (L+M {:.3} s, normals+NCV {:.3} s)",
            t.load, t.clean, t.operators, o.laplacian_mass_s, o.normals_ncv_s
        )?;
        for n in &self.notes {
            writeln!(f, "  note        {n}")?;
        }
        Ok(())
    }
}

/// `autorig info`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (.obj .gltf .glb .ply .stl .off .fbx).
    mesh: std::path::PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// `autorig info`.
pub fn run(g: &super::Global, a: &Args) -> anyhow::Result<()> {
    let (mesh, load) = super::load::load_timed(g, &a.mesh)?;
    let backend = super::load::backend(g)?;
    let report = info(&a.mesh, &mesh, load, backend.gpu.as_ref())?;
    super::load::notices(g, &backend, &super::spinner::Spinner::new(true));
    super::emit::emit_report(&report, a.json)
}
