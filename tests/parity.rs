//! Issue 22, done-when 2: an FBX character and an OFF mesh rig like their OBJ copies (the
//! same joints within 1e-4 of the bounding box). The FBX is `tests/data/makehuman-base.fbx`,
//! Blender 3.4's export of `makehuman-base.obj` (`tests/tools/blender_obj_to_fbx.py`: +Y up
//! declared, centimetres with a unit scale factor of 100, one mesh in the OBJ's vertex order);
//! the OFF copy is written here from the OBJ's own vertex and polygon lines.

use crate::support::{data, report, skeleton_only};
use autorig::Mesh;
use std::path::Path;

/// The OBJ's `v` and `f` lines as an OFF file: the same vertices, the same polygons (quads
/// stay quads, for the OFF loader to fan), nothing else.
fn obj_as_off(obj: &Path) -> String {
    let text = std::fs::read_to_string(obj).unwrap();
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("v") => verts.push(w.take(3).collect::<Vec<_>>().join(" ")),
            Some("f") => {
                let idx: Vec<String> = w
                    .map(|c| {
                        let i: i64 = c.split('/').next().unwrap().parse().unwrap();
                        assert!(i > 0, "the fixture uses positive indices");
                        (i - 1).to_string()
                    })
                    .collect();
                faces.push(format!("{} {}", idx.len(), idx.join(" ")));
            }
            _ => {}
        }
    }
    format!(
        "OFF\n# makehuman-base.obj's vertices and polygons\n{} {} 0\n{}\n{}\n",
        verts.len(),
        faces.len(),
        verts.join("\n"),
        faces.join("\n")
    )
}

/// The largest side of the box around `positions`.
fn extent(positions: &[[f32; 3]]) -> f64 {
    let (lo, hi) = autorig::mesh::bounding_box(positions);
    (0..3).map(|i| (hi[i] - lo[i]) as f64).fold(0.0, f64::max)
}

/// Each file record's position (`None` for a record no face uses) and the triangles as
/// record triples.
type ByRecord = (Vec<Option<[f32; 3]>>, Vec<[u32; 3]>);

/// The mesh by file record (its vertices' [`autorig::mesh::VertexOrigin`]s), the triangles in
/// the mesh's order.
fn by_record(m: &Mesh) -> ByRecord {
    assert!(m.origins.iter().all(|o| o.part == 0), "one part");
    let n = m
        .origins
        .iter()
        .map(|o| o.index as usize + 1)
        .max()
        .unwrap_or(0);
    let mut positions = vec![None; n];
    for (o, p) in m.origins.iter().zip(&m.positions) {
        positions[o.index as usize] = Some(*p);
    }
    let record = |v: u32| m.origins[v as usize].index;
    let triangles = m
        .triangles
        .iter()
        .map(|t| [record(t[0]), record(t[1]), record(t[2])])
        .collect();
    (positions, triangles)
}

#[test]
fn fbx_and_off_copies_rig_to_the_same_joints_as_the_obj() {
    let obj = data("makehuman-base.obj");
    let dir = tempfile::tempdir().unwrap();
    let off = dir.path().join("makehuman-base.off");
    std::fs::write(&off, obj_as_off(&obj)).unwrap();
    let base = Mesh::load(&obj).unwrap();
    let size = extent(&base.positions);
    for copy in [off, data("makehuman-base.fbx")] {
        let name = copy.file_name().unwrap().to_string_lossy().into_owned();
        let m = Mesh::load(&copy).unwrap();
        // The axes a file declares are input to the rig (the FBX declares up and front, the
        // OBJ and OFF nothing): the reference is the OBJ given the copy's declared axes.
        let mut declared = base.clone();
        declared.source.up_axis = m.source.up_axis;
        let reference = autorig::rig(&declared, &skeleton_only(), None, &()).unwrap();
        // The same vertices and triangles, matched through each vertex's record in its file
        // (the OBJ loader numbers vertices by first use, the OFF and FBX ones in file order).
        assert_eq!(m.positions.len(), base.positions.len(), "{name}");
        let (a, b) = (by_record(&m), by_record(&base));
        let first = a.1.iter().zip(&b.1).position(|(x, y)| x != y);
        assert!(
            first.is_none() && a.1.len() == b.1.len(),
            "{name}: {} triangles, the OBJ {}; the first that differs (as file records): \
             #{first:?}: {:?} vs {:?}",
            a.1.len(),
            b.1.len(),
            first.map(|k| a.1[k]),
            first.map(|k| b.1[k]),
        );
        let moved =
            a.0.iter()
                .zip(&b.0)
                .map(|(p, q)| {
                    let (Some(p), Some(q)) = (p, q) else {
                        panic!("{name}: a file record only one of the meshes uses")
                    };
                    (0..3)
                        .map(|i| (p[i] - q[i]).abs() as f64)
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
        let r = autorig::rig(&m, &skeleton_only(), None, &()).unwrap();
        let names: Vec<&str> = r.skeleton.joints.iter().map(|j| j.name.as_str()).collect();
        let want: Vec<&str> = reference
            .skeleton
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, want, "{name}: joint names");
        let worst = r
            .skeleton
            .joints
            .iter()
            .zip(&reference.skeleton.joints)
            .map(|(a, b)| {
                let d: f64 = (0..3)
                    .map(|i| ((a.position[i] - b.position[i]) as f64).powi(2))
                    .sum();
                d.sqrt() / size
            })
            .fold(0.0, f64::max);
        report(&format!(
            "{name} vs makehuman-base.obj: vertices within {:.1e} of the box, joints within {worst:.1e} ({} joints)",
            moved / size,
            names.len()
        ));
        assert!(worst <= 1e-4, "{name}: a joint {worst:.2e} of the box away");
    }
}
