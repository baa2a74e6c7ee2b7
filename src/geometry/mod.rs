//! Geometry operators on a cleaned mesh: vertex normals, NCV, the cotangent Laplacian and the
//! lumped mass matrix. Normals and NCV run as GPU kernels when a [`GpuContext`] is given (their
//! CPU twins otherwise); L and M are assembled on the CPU, where they are needed by the CPU
//! eigensolver and are uploaded once for the GPU paths.

pub mod body;
pub mod closest;
pub mod laplacian;
pub mod ncv;
pub mod nearest;
pub mod normals;

use crate::error::Result;
use crate::gpu::GpuContext;
use crate::linalg::Csr;
use crate::mesh::VertexFaces;
pub use body::{main_body, MainBody};
pub use closest::closest_on_triangle;
pub use laplacian::{laplacian_and_mass, LaplacianInfo};
pub use nearest::NearestGrid;
use std::time::Instant;

/// The operators of one mesh.
#[derive(Clone, Debug)]
pub struct Operators {
    /// #V × 3 unit area-weighted vertex normals (0 where incident faces cancel).
    pub normals: Vec<[f32; 3]>,
    /// #V NCV values in [0, 1].
    pub ncv: Vec<f32>,
    /// #V × #V cotangent Laplacian, L = D − W, PSD.
    pub laplacian: Csr,
    /// #V lumped barycentric mass (area units).
    pub mass: Vec<f64>,
    /// What was done and how long it took.
    pub info: OperatorsInfo,
}

/// Timings and facts from [`Operators::build`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct OperatorsInfo {
    /// `"cpu"` or the GPU adapter's description, for normals and NCV.
    pub normals_ncv_backend: String,
    /// Seconds to assemble L and M.
    pub laplacian_mass_s: f64,
    /// Seconds for normals and NCV (upload and readback included on the GPU).
    pub normals_ncv_s: f64,
    /// Stored entries of L.
    pub nnz: usize,
    /// Assembly notes.
    pub laplacian: LaplacianInfo,
    /// Mean NCV (the candidate threshold of the NCV method).
    pub ncv_mean: f64,
}

impl Operators {
    /// Builds all operators of a cleaned mesh (`positions` #V × 3, `triangles` #F × 3, every vertex
    /// referenced). With `gpu`, normals and NCV run on the device.
    pub fn build(
        positions: &[[f32; 3]],
        triangles: &[[u32; 3]],
        gpu: Option<&GpuContext>,
    ) -> Result<Operators> {
        let t = Instant::now();
        let (laplacian, mass, linfo) = laplacian_and_mass(positions, triangles);
        let laplacian_mass_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let vf = VertexFaces::build(positions.len(), triangles);
        let (normals, ncv, backend) = crate::gpu::with_fallback(
            gpu,
            "normals and NCV",
            |g| {
                let (n, c) = normals_ncv_gpu(g, positions, triangles, &vf, &laplacian)?;
                Ok((n, c, g.describe()))
            },
            || {
                let n = normals::cpu(positions, triangles, &vf);
                let c = ncv::cpu(&n, &laplacian.row_ptr, &laplacian.col);
                Ok((n, c, "cpu".to_string()))
            },
        )?;
        let normals_ncv_s = t.elapsed().as_secs_f64();
        let ncv_mean = ncv.iter().map(|&x| x as f64).sum::<f64>() / ncv.len().max(1) as f64;
        Ok(Operators {
            info: OperatorsInfo {
                normals_ncv_backend: backend,
                laplacian_mass_s,
                normals_ncv_s,
                nnz: laplacian.nnz(),
                laplacian: linfo,
                ncv_mean,
            },
            normals,
            ncv,
            laplacian,
            mass,
        })
    }
}

/// Runs the `normals` then the `ncv` kernel in one submission and reads both back.
/// `laplacian` supplies the 1-ring pattern.
pub fn normals_ncv_gpu(
    gpu: &GpuContext,
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    vf: &VertexFaces,
    laplacian: &Csr,
) -> Result<(Vec<[f32; 3]>, Vec<f32>)> {
    let n = positions.len();
    let kn = gpu.kernel(&normals::KERNEL)?;
    let kc = gpu.kernel(&ncv::KERNEL)?;
    let pos = gpu.storage_from("normals.positions", positions)?;
    let tri = gpu.storage_from("normals.triangles", triangles)?;
    let vf_ptr = gpu.storage_from("normals.vf_ptr", &vf.ptr)?;
    let vf_idx = gpu.storage_from("normals.vf_idx", &vf.idx)?;
    let nrm = gpu.storage_zeroed::<f32>("normals.normals", 3 * n)?;
    let row_ptr = gpu.storage_from("ncv.row_ptr", &laplacian.row_ptr)?;
    let col = gpu.storage_from("ncv.col", &laplacian.col)?;
    let out = gpu.storage_zeroed::<f32>("ncv.ncv", n)?;
    let pn = gpu.uniform(
        "normals.params",
        &normals::Params {
            n_vertices: n as u32,
            ..Default::default()
        },
    )?;
    let pc = gpu.uniform(
        "ncv.params",
        &ncv::Params {
            n_vertices: n as u32,
            ..Default::default()
        },
    )?;
    let mut enc = gpu.encoder("normals+ncv");
    gpu.dispatch(&mut enc, &kn, &[&pn, &pos, &tri, &vf_ptr, &vf_idx, &nrm], n);
    gpu.dispatch(&mut enc, &kc, &[&pc, &nrm, &row_ptr, &col, &out], n);
    let mut r = gpu.submit_and_read::<f32>("normals+ncv", enc, &[(&nrm, 3 * n), (&out, n)])?;
    let ncv = r.pop().unwrap();
    let flat = r.pop().unwrap();
    let normals = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok((normals, ncv))
}
