//! VRM 1.0 output: a rigged `.glb` with the `VRMC_vrm` extension (specVersion 1.0), as the
//! VRM Consortium's specification defines it (vrm-c/vrm-specification, `VRMC_vrm-1.0`).
//!
//! - `humanoid.humanBones`: every canonical joint that has a VRM bone (all of
//!   [`crate::skeleton::CANONICAL`] do; `chest → chest`, `left_upper_arm → leftUpperArm`, …)
//!   mapped to its joint node. The fifteen required bones must be there, each joint at most
//!   once, and each bone's nearest mapped ancestor must be the nearest mapped bone of its
//!   parent chain in the specification (`leftUpperArm` under `leftShoulder`, else under
//!   `chest`, …); otherwise [`human_bones`] refuses the rig.
//! - `meta`: [`Meta`], the specification's own defaults (the most restrictive licence terms),
//!   the name of the input file and `authors: ["unknown"]`, with the fields of a `--vrm-meta`
//!   JSON file on top (VRM's field names; unknown fields and bad values are refused).
//! - The T-pose rules ask for a figure at the origin, on the ground (Y = 0), facing +Z, in
//!   metres. The rig keeps the file's space (the mesh and its skin are as the file has them),
//!   so a non-joint node `root` above the joint tree carries the placement: the rotation that
//!   takes the rig's up (hips → head) to +Y and its left (right → left upper arm) to +X, both
//!   snapped to the nearest axis so an axis-aligned model stays axis-aligned; a scale to metres
//!   (1 for a file that declares metres; for one that declares no unit the power of ten that
//!   brings the figure nearest 1.7 m tall, with a notice); and the translation that puts the
//!   lowest vertex at Y = 0 and the hips above the origin. The skinned mesh nodes stay scene
//!   roots (glTF ignores their transforms) and follow the joints. The rest pose is the
//!   mesh's own: a figure that is not in a T-pose gets a notice, not a re-pose.

use crate::error::{Error, Result};
use crate::mesh::Units;
use crate::skeleton::Skeleton;
use glam::{DMat3, DQuat, DVec3};
use serde_json::{json, Map, Value};
use std::path::Path;

/// The licence document VRM 1.0 requires `meta.licenseUrl` to name.
pub const LICENSE_URL: &str = "https://vrm.dev/licenses/1.0/";

/// A row of [`HUMAN_BONES`]: VRM name, canonical joint, required, parent in the specification.
pub type HumanBone = (
    &'static str,
    Option<&'static str>,
    bool,
    Option<&'static str>,
);

/// One VRM humanoid bone this tool can map: its VRM name, the canonical joint that is it,
/// whether VRM 1.0 requires it, and its parent in the specification's tree (`None` for hips).
/// `upperChest` has no canonical joint; it is listed for the parent chains.
pub const HUMAN_BONES: &[HumanBone] = &[
    ("hips", Some("hips"), true, None),
    ("spine", Some("spine"), true, Some("hips")),
    ("chest", Some("chest"), false, Some("spine")),
    ("upperChest", None, false, Some("chest")),
    ("neck", Some("neck"), false, Some("upperChest")),
    ("head", Some("head"), true, Some("neck")),
    (
        "leftShoulder",
        Some("left_shoulder"),
        false,
        Some("upperChest"),
    ),
    (
        "leftUpperArm",
        Some("left_upper_arm"),
        true,
        Some("leftShoulder"),
    ),
    (
        "leftLowerArm",
        Some("left_lower_arm"),
        true,
        Some("leftUpperArm"),
    ),
    ("leftHand", Some("left_hand"), true, Some("leftLowerArm")),
    (
        "rightShoulder",
        Some("right_shoulder"),
        false,
        Some("upperChest"),
    ),
    (
        "rightUpperArm",
        Some("right_upper_arm"),
        true,
        Some("rightShoulder"),
    ),
    (
        "rightLowerArm",
        Some("right_lower_arm"),
        true,
        Some("rightUpperArm"),
    ),
    ("rightHand", Some("right_hand"), true, Some("rightLowerArm")),
    ("leftUpperLeg", Some("left_upper_leg"), true, Some("hips")),
    (
        "leftLowerLeg",
        Some("left_lower_leg"),
        true,
        Some("leftUpperLeg"),
    ),
    ("leftFoot", Some("left_foot"), true, Some("leftLowerLeg")),
    ("leftToes", Some("left_toes"), false, Some("leftFoot")),
    ("rightUpperLeg", Some("right_upper_leg"), true, Some("hips")),
    (
        "rightLowerLeg",
        Some("right_lower_leg"),
        true,
        Some("rightUpperLeg"),
    ),
    ("rightFoot", Some("right_foot"), true, Some("rightLowerLeg")),
    ("rightToes", Some("right_toes"), false, Some("rightFoot")),
];

fn bone(name: &str) -> &'static HumanBone {
    HUMAN_BONES
        .iter()
        .find(|b| b.0 == name)
        .expect("a bone of the table")
}

/// The VRM humanoid bones of `skeleton`: (VRM bone name, joint index), in [`HUMAN_BONES`]'
/// order; an error naming what is wrong when VRM 1.0 cannot carry the rig (a required bone
/// missing, one joint twice, a bone under the wrong parent).
pub fn human_bones(skeleton: &Skeleton) -> Result<Vec<(&'static str, usize)>> {
    let refuse = |m: String| Error::argument(format!("cannot write VRM 1.0: {m}"));
    let mut map: Vec<(&'static str, usize)> = Vec::new();
    for &(vrm, canonical, _, _) in HUMAN_BONES {
        let Some(c) = canonical else { continue };
        let found: Vec<usize> = (0..skeleton.joints.len())
            .filter(|&j| skeleton.joints[j].canonical.as_deref() == Some(c))
            .collect();
        match found[..] {
            [] => {}
            [j] => map.push((vrm, j)),
            _ => {
                let names: Vec<&str> = found
                    .iter()
                    .map(|&j| skeleton.joints[j].name.as_str())
                    .collect();
                return Err(refuse(format!(
                    "joints {} are all {c} (a VRM bone maps to one joint)",
                    names.join(", ")
                )));
            }
        }
    }
    let missing: Vec<&str> = HUMAN_BONES
        .iter()
        .filter(|b| b.2 && !map.iter().any(|m| m.0 == b.0))
        .map(|b| b.0)
        .collect();
    if !missing.is_empty() {
        return Err(refuse(format!(
            "the rig has no joint for the required humanoid bone{} {} (a named humanoid \
             skeleton has them: --method gps, or a --skeleton with canonical names)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", ")
        )));
    }
    let joint_of = |vrm: &str| map.iter().find(|m| m.0 == vrm).map(|m| m.1);
    for &(vrm, j) in &map {
        // The nearest mapped bone up the specification's chain …
        let mut want = bone(vrm).3;
        while let Some(p) = want {
            if joint_of(p).is_some() {
                break;
            }
            want = bone(p).3;
        }
        // … must be the nearest mapped joint up the rig's tree.
        let mut up = skeleton.joints[j].parent;
        let mut have = None;
        while let Some(p) = up {
            if let Some(m) = map.iter().find(|m| m.1 == p) {
                have = Some(m.0);
                break;
            }
            up = skeleton.joints[p].parent;
        }
        if have != want {
            return Err(refuse(format!(
                "joint {} ({vrm}) lies under {} in the rig, where VRM puts it under {}",
                skeleton.joints[j].name,
                have.unwrap_or("no humanoid bone"),
                want.unwrap_or("no humanoid bone")
            )));
        }
    }
    Ok(map)
}

/// `VRMC_vrm.meta`: the model's name, authors and licence terms.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    fields: Map<String, Value>,
}

/// The `meta` fields a `--vrm-meta` file may set, with their kinds (VRM 1.0 `meta.md`);
/// `thumbnailImage` (an image index) is not among them.
const META_FIELDS: &[(&str, Kind)] = &[
    ("name", Kind::Text),
    ("version", Kind::Text),
    ("authors", Kind::Texts),
    ("copyrightInformation", Kind::Text),
    ("contactInformation", Kind::Text),
    ("references", Kind::Texts),
    ("thirdPartyLicenses", Kind::Text),
    ("licenseUrl", Kind::One(LICENSE_URL)),
    (
        "avatarPermission",
        Kind::Choice(&["onlyAuthor", "onlySeparatelyLicensedPerson", "everyone"]),
    ),
    ("allowExcessivelyViolentUsage", Kind::Flag),
    ("allowExcessivelySexualUsage", Kind::Flag),
    (
        "commercialUsage",
        Kind::Choice(&["personalNonProfit", "personalProfit", "corporation"]),
    ),
    ("allowPoliticalOrReligiousUsage", Kind::Flag),
    ("allowAntisocialOrHateUsage", Kind::Flag),
    ("creditNotation", Kind::Choice(&["required", "unnecessary"])),
    ("allowRedistribution", Kind::Flag),
    (
        "modification",
        Kind::Choice(&[
            "prohibited",
            "allowModification",
            "allowModificationRedistribution",
        ]),
    ),
    ("otherLicenseUrl", Kind::Text),
];

#[derive(Clone, Copy)]
enum Kind {
    Text,
    Texts,
    Flag,
    Choice(&'static [&'static str]),
    One(&'static str),
}

impl Meta {
    /// The defaults: `name` as given (the input file's stem), `authors: ["unknown"]`, VRM's
    /// licence URL and the specification's default (most restrictive) licence terms, written
    /// out so a reader need not know them.
    pub fn defaults(name: &str) -> Meta {
        let name = if name.trim().is_empty() {
            "avatar"
        } else {
            name
        };
        let v = json!({
            "name": name,
            "authors": ["unknown"],
            "licenseUrl": LICENSE_URL,
            "avatarPermission": "onlyAuthor",
            "allowExcessivelyViolentUsage": false,
            "allowExcessivelySexualUsage": false,
            "commercialUsage": "personalNonProfit",
            "allowPoliticalOrReligiousUsage": false,
            "allowAntisocialOrHateUsage": false,
            "creditNotation": "required",
            "allowRedistribution": false,
            "modification": "prohibited",
        });
        Meta {
            fields: v.as_object().expect("an object").clone(),
        }
    }

    /// These defaults with the fields of the JSON object in `path` on top; a field VRM 1.0's
    /// `meta` does not have, or a value of the wrong kind, is refused naming the file.
    pub fn with_file(mut self, path: &Path) -> Result<Meta> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        let bad = |m: String| Error::parse(path, m);
        let v: Value = serde_json::from_slice(&bytes)
            .map_err(|e| bad(format!("not a JSON file of VRM meta fields: {e}")))?;
        let Value::Object(given) = v else {
            return Err(bad("expected a JSON object of VRM meta fields".into()));
        };
        for (k, x) in given {
            let Some(&(_, kind)) = META_FIELDS.iter().find(|f| f.0 == k) else {
                let known: Vec<&str> = META_FIELDS.iter().map(|f| f.0).collect();
                return Err(bad(format!(
                    "`{k}` is not a VRM 1.0 meta field this tool writes (expected {})",
                    known.join(", ")
                )));
            };
            let ok = match kind {
                Kind::Text => x
                    .as_str()
                    .is_some_and(|s| k != "name" || !s.trim().is_empty()),
                Kind::Texts => x.as_array().is_some_and(|a| {
                    a.iter().all(Value::is_string)
                        && (k != "authors"
                            || a.iter()
                                .any(|s| s.as_str().is_some_and(|s| !s.trim().is_empty())))
                }),
                Kind::Flag => x.is_boolean(),
                Kind::Choice(c) => x.as_str().is_some_and(|s| c.contains(&s)),
                Kind::One(u) => x.as_str() == Some(u),
            };
            if !ok {
                let want = match kind {
                    Kind::Text if k == "name" => "a non-empty string".to_string(),
                    Kind::Text => "a string".to_string(),
                    Kind::Texts if k == "authors" => {
                        "a list of strings, at least one not empty".to_string()
                    }
                    Kind::Texts => "a list of strings".to_string(),
                    Kind::Flag => "true or false".to_string(),
                    Kind::Choice(c) => format!("one of {}", c.join(", ")),
                    Kind::One(u) => {
                        format!("{u} (VRM 1.0's licence; name another in otherLicenseUrl)")
                    }
                };
                return Err(bad(format!("`{k}` must be {want}, not {x}")));
            }
            self.fields.insert(k, x);
        }
        Ok(self)
    }

    /// The `meta` object as written.
    pub fn json(&self) -> Value {
        Value::Object(self.fields.clone())
    }
}

/// Where the figure goes in VRM's model space: `p' = scale · rotation · p + translation`.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Unit quaternion (x, y, z, w), a rotation by a multiple of 90° about the axes.
    pub rotation: [f64; 4],
    /// Uniform scale to metres.
    pub scale: f64,
    /// Translation (metres, after the rotation and scale).
    pub translation: [f64; 3],
    /// What the user should know (a guessed unit; a rest pose that is not a T-pose).
    pub notices: Vec<String>,
}

/// The axis-aligned unit vector nearest `v` among those not along `not`'s axis.
fn snap(v: DVec3, not: Option<usize>) -> (usize, DVec3) {
    let a = v.to_array();
    let k = (0..3)
        .filter(|&k| Some(k) != not)
        .max_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
        .expect("an axis");
    let mut out = [0.0; 3];
    out[k] = if a[k] < 0.0 { -1.0 } else { 1.0 };
    (k, DVec3::from_array(out))
}

/// The [`Placement`] of a rig with these bones (from [`human_bones`]), joints and mesh
/// `positions` (the rig's space), whose file declared `units`.
pub fn placement(
    skeleton: &Skeleton,
    bones: &[(&str, usize)],
    positions: &[[f32; 3]],
    units: Units,
) -> Placement {
    let at = |vrm: &str| {
        let j = bones
            .iter()
            .find(|b| b.0 == vrm)
            .expect("a required bone")
            .1;
        DVec3::from_array(skeleton.joints[j].position.map(f64::from))
    };
    let (up_axis, up) = snap(at("head") - at("hips"), None);
    let (_, left) = snap(at("leftUpperArm") - at("rightUpperArm"), Some(up_axis));
    // VRM 1.0: +Y up, facing +Z, so the figure's left is +X (left × up = front).
    let front = left.cross(up);
    let rot = DMat3::from_cols(left, up, front).transpose();
    let q = DQuat::from_mat3(&rot).normalize();
    let mut notices = Vec::new();
    let (lo, hi) = positions
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let y = (rot * DVec3::from_array(p.map(f64::from))).y;
            (lo.min(y), hi.max(y))
        });
    let height = if hi > lo { hi - lo } else { 0.0 };
    let scale = match units {
        Units::Meters => 1.0,
        Units::Unspecified => {
            // The power of ten nearest a 1.7 m figure; the file does not say.
            let k = if height > 0.0 {
                (1.7f64 / height).log10().round().clamp(-6.0, 6.0)
            } else {
                0.0
            };
            let s = 10f64.powi(k as i32);
            let unit = match k as i32 {
                0 => "metres".to_string(),
                -1 => "decimetres".to_string(),
                -2 => "centimetres".to_string(),
                -3 => "millimetres".to_string(),
                _ => format!("units of {:e} m", 1.0 / s),
            };
            notices.push(format!(
                "VRM: the file declares no unit; the figure ({height:.4} units tall) is read \
                 as {unit} (scale {s}) to stand {:.2} m tall",
                height * s
            ));
            s
        }
    };
    let hips = rot * at("hips") * scale;
    let translation = [-hips.x, -lo * scale, -hips.z];
    // VRM's rest pose is a T-pose: the arms level.
    let tilt = |a: &str, b: &str| {
        let d = rot * (at(b) - at(a));
        (d.y.abs() / d.length().max(1e-12)).asin().to_degrees()
    };
    let arms = tilt("leftUpperArm", "leftHand").max(tilt("rightUpperArm", "rightHand"));
    if arms > 25.0 {
        notices.push(format!(
            "VRM: the arms are {arms:.0}° off horizontal; VRM expects a T-pose rest pose, and \
             the rig's rest pose is the mesh's own"
        ));
    }
    Placement {
        rotation: [q.x, q.y, q.z, q.w],
        scale,
        translation,
        notices,
    }
}

/// `glb` (a rig [`super::glb_surface`] or [`super::rewrite_gltf`] wrote for `skeleton`, whose
/// first skin lists the joints in `skeleton`'s order) as a VRM 1.0 file: the `VRMC_vrm`
/// extension and the [`Placement`] root node added, the binary chunk unchanged. `positions` is
/// the rig's mesh (for the ground and the height), `units` what its file declared. Returns
/// the bytes and the placement's notices.
pub fn from_glb(
    glb: &[u8],
    skeleton: &Skeleton,
    positions: &[[f32; 3]],
    units: Units,
    meta: &Meta,
) -> Result<(Vec<u8>, Vec<String>)> {
    let bones = human_bones(skeleton)?;
    let (mut doc, bin) = super::split_glb(glb).ok_or_else(|| {
        Error::numerical("VRM: the rig's own glTF could not be read back (a bug)")
    })?;
    let joint_nodes: Vec<usize> = doc["skins"][0]["joints"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_u64())
                .map(|x| x as usize)
                .collect()
        })
        .unwrap_or_default();
    if joint_nodes.len() != skeleton.joints.len() {
        return Err(Error::argument(
            "cannot write VRM 1.0: the rig has no skin (VRM is a skinned avatar)",
        ));
    }
    let place = placement(skeleton, &bones, positions, units);
    // The placement node holds every scene root but the skinned meshes (glTF ignores their
    // transforms, and they follow the joints).
    let scene = doc["scene"].as_u64().unwrap_or(0) as usize;
    let roots: Vec<usize> = doc["scenes"][scene]["nodes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_u64())
                .map(|x| x as usize)
                .collect()
        })
        .unwrap_or_default();
    let (skinned, held): (Vec<usize>, Vec<usize>) = roots
        .into_iter()
        .partition(|&n| doc["nodes"][n].get("skin").is_some());
    let nodes = doc["nodes"].as_array_mut().expect("nodes");
    let mut root = json!({"name": "root", "children": held});
    let [x, y, z, w] = place.rotation;
    if [x, y, z] != [0.0; 3] {
        root["rotation"] = json!([x, y, z, w]);
    }
    if place.scale != 1.0 {
        root["scale"] = json!([place.scale, place.scale, place.scale]);
    }
    if place.translation.iter().any(|&t| t != 0.0) {
        root["translation"] = json!(place.translation);
    }
    nodes.push(root);
    let root_node = nodes.len() - 1;
    let mut scene_nodes = skinned;
    scene_nodes.push(root_node);
    doc["scenes"][scene]["nodes"] = json!(scene_nodes);
    let human: Map<String, Value> = bones
        .iter()
        .map(|&(vrm, j)| (vrm.to_string(), json!({"node": joint_nodes[j]})))
        .collect();
    let used = doc
        .as_object_mut()
        .expect("root")
        .entry("extensionsUsed")
        .or_insert_with(|| json!([]));
    if let Some(list) = used.as_array_mut() {
        if !list.iter().any(|e| e == "VRMC_vrm") {
            list.push(json!("VRMC_vrm"));
        }
    }
    let ext = doc
        .as_object_mut()
        .expect("root")
        .entry("extensions")
        .or_insert_with(|| json!({}));
    ext["VRMC_vrm"] = json!({
        "specVersion": "1.0",
        "meta": meta.json(),
        "humanoid": {"humanBones": human},
    });
    Ok((super::pack_glb(&doc, bin), place.notices))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    /// A T-posed humanoid facing +Z (its left at +X), 1.8 units tall, hips at (0, 1, 0).
    fn figure() -> Skeleton {
        let mut joints: Vec<Joint> = Vec::new();
        let add = |c: &str, parent: Option<&str>, p: [f32; 3], js: &mut Vec<Joint>| {
            let parent = parent.map(|n| js.iter().position(|j| j.name == n).unwrap());
            js.push(Joint {
                name: c.into(),
                canonical: Some(c.into()),
                parent,
                position: p,
            });
        };
        let list: &[(&str, Option<&str>, [f32; 3])] = &[
            ("hips", None, [0.0, 1.0, 0.0]),
            ("spine", Some("hips"), [0.0, 1.1, 0.0]),
            ("chest", Some("spine"), [0.0, 1.3, 0.0]),
            ("neck", Some("chest"), [0.0, 1.5, 0.0]),
            ("head", Some("neck"), [0.0, 1.6, 0.0]),
            ("left_upper_arm", Some("chest"), [0.2, 1.45, 0.0]),
            ("left_lower_arm", Some("left_upper_arm"), [0.5, 1.45, 0.0]),
            ("left_hand", Some("left_lower_arm"), [0.75, 1.45, 0.0]),
            ("right_upper_arm", Some("chest"), [-0.2, 1.45, 0.0]),
            (
                "right_lower_arm",
                Some("right_upper_arm"),
                [-0.5, 1.45, 0.0],
            ),
            ("right_hand", Some("right_lower_arm"), [-0.75, 1.45, 0.0]),
            ("left_upper_leg", Some("hips"), [0.1, 0.95, 0.0]),
            ("left_lower_leg", Some("left_upper_leg"), [0.1, 0.5, 0.0]),
            ("left_foot", Some("left_lower_leg"), [0.1, 0.1, 0.0]),
            ("right_upper_leg", Some("hips"), [-0.1, 0.95, 0.0]),
            ("right_lower_leg", Some("right_upper_leg"), [-0.1, 0.5, 0.0]),
            ("right_foot", Some("right_lower_leg"), [-0.1, 0.1, 0.0]),
        ];
        for (c, p, at) in list {
            add(c, *p, *at, &mut joints);
        }
        Skeleton { joints }
    }

    #[test]
    fn a_plus_z_figure_in_metres_is_only_grounded() {
        let s = figure();
        let bones = human_bones(&s).unwrap();
        assert_eq!(bones.len(), 17);
        let p = placement(
            &s,
            &bones,
            &[[0.0, 0.02, 0.0], [0.0, 1.82, 0.0]],
            Units::Meters,
        );
        assert_eq!(p.rotation, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(p.scale, 1.0);
        assert!((p.translation[1] + 0.02).abs() < 1e-6, "{p:?}");
        assert!(p.notices.is_empty(), "{:?}", p.notices);
    }

    #[test]
    fn a_z_up_figure_facing_minus_y_in_centimetres_is_turned_and_scaled() {
        // (x, y, z) → (x, −z, y) · 100: Z up, facing −Y, left still +X, centimetres.
        let mut s = figure();
        for j in &mut s.joints {
            let [x, y, z] = j.position;
            j.position = [100.0 * x, -100.0 * z, 100.0 * y];
        }
        let bones = human_bones(&s).unwrap();
        let pos = [[0.0, 0.0, 2.0], [0.0, 0.0, 182.0]];
        let p = placement(&s, &bones, &pos, Units::Unspecified);
        assert_eq!(p.scale, 0.01);
        let q = DQuat::from_xyzw(p.rotation[0], p.rotation[1], p.rotation[2], p.rotation[3]);
        let placed = |v: [f32; 3]| {
            q * DVec3::from_array(v.map(f64::from)) * p.scale + DVec3::from_array(p.translation)
        };
        let head = placed(s.joints[4].position);
        let hand = placed(s.joints[7].position);
        let hips = placed(s.joints[0].position);
        assert!(
            (head - DVec3::new(0.0, 1.58, 0.0)).length() < 1e-5,
            "{head}"
        );
        assert!(hand.x > 0.7, "left hand at +X: {hand}");
        assert!(hips.x.abs() < 1e-9 && hips.z.abs() < 1e-9);
        assert!(placed(pos[0]).y.abs() < 1e-9, "grounded");
        assert_eq!(p.notices.len(), 1, "{:?}", p.notices);
        assert!(p.notices[0].contains("centimetres"), "{}", p.notices[0]);
    }

    #[test]
    fn a_rig_without_a_required_bone_is_refused_naming_it() {
        let mut s = figure();
        s.joints[7].canonical = None; // left_hand
        let e = human_bones(&s).unwrap_err().to_string();
        assert!(e.contains("leftHand") && !e.contains("rightHand"), "{e}");
    }

    #[test]
    fn a_bone_under_the_wrong_parent_is_refused() {
        let mut s = figure();
        s.joints[13].parent = Some(0); // left_foot under hips, not left_lower_leg
        let e = human_bones(&s).unwrap_err().to_string();
        assert!(e.contains("leftFoot") && e.contains("leftLowerLeg"), "{e}");
    }

    #[test]
    fn meta_files_override_and_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("meta.json");
        std::fs::write(
            &f,
            r#"{"name": "Ann", "authors": ["B. C."], "commercialUsage": "corporation"}"#,
        )
        .unwrap();
        let m = Meta::defaults("x").with_file(&f).unwrap().json();
        assert_eq!(m["name"], "Ann");
        assert_eq!(m["authors"][0], "B. C.");
        assert_eq!(m["commercialUsage"], "corporation");
        assert_eq!(m["licenseUrl"], LICENSE_URL);
        for bad in [
            r#"{"nmae": "Ann"}"#,
            r#"{"authors": []}"#,
            r#"{"commercialUsage": "free"}"#,
            r#"{"licenseUrl": "https://example.com"}"#,
            r#"["name"]"#,
        ] {
            std::fs::write(&f, bad).unwrap();
            let e = Meta::defaults("x").with_file(&f).unwrap_err().to_string();
            assert!(e.contains("meta.json"), "{bad}: {e}");
        }
    }
}
