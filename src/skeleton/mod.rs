//! Skeletons: joints with canonical humanoid names, a parent tree (a forest for some given
//! skeletons), positions in the mesh's space; their JSON form; and their evaluation against a
//! reference rig ([`eval`]).

pub mod assign;
pub mod deformation;
pub mod eval;
pub mod graph;
pub mod humanoid;
pub mod ncv_method;

use crate::error::{Error, Result};
use std::path::Path;

/// The canonical humanoid joints (the names of `../shared/data/gt`, VRM-like).
pub const CANONICAL: [&str; 21] = [
    "hips",
    "spine",
    "chest",
    "neck",
    "head",
    "left_shoulder",
    "left_upper_arm",
    "left_lower_arm",
    "left_hand",
    "right_shoulder",
    "right_upper_arm",
    "right_lower_arm",
    "right_hand",
    "left_upper_leg",
    "left_lower_leg",
    "left_foot",
    "left_toes",
    "right_upper_leg",
    "right_lower_leg",
    "right_foot",
    "right_toes",
];

/// Joints autorig adds beyond [`CANONICAL`] where the body has them: the bases of the fingers
/// (the knuckles) of hands with separate fingers, one bone for all of a hand's fingers (written
/// `leftFingers` with VRM names, Mixamo's `LeftHandMiddle1`; a BVH clip's CMU `LeftFingerBase`
/// drives it). VRM's humanoid has no bone for all fingers, so a VRM leaves it out of the
/// humanoid map. The gt rigs do not name them, so no score compares them by name.
pub const FINGERS: [&str; 2] = ["left_fingers", "right_fingers"];

/// Every canonical name: [`CANONICAL`], then [`FINGERS`].
pub fn canonical_names() -> impl Iterator<Item = &'static str> {
    CANONICAL.into_iter().chain(FINGERS)
}

/// Whether canonical joint `name` is on an arm below the shoulder: upper and lower arm, hand,
/// finger base.
pub fn is_arm(name: &str) -> bool {
    name.ends_with("arm") || name.ends_with("hand") || name.ends_with("fingers")
}

/// Whether `name` is one of [`canonical_names`].
pub fn is_canonical(name: &str) -> bool {
    canonical_names().any(|c| c == name)
}

/// One joint: the origin of its bone (the bone's head) in bind pose.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Joint {
    /// Name as written to files.
    pub name: String,
    /// One of [`CANONICAL`] or [`FINGERS`], or `None` for a joint with no canonical
    /// counterpart.
    pub canonical: Option<String>,
    /// Index of the parent joint; `None` (JSON −1 or null) for the root.
    #[serde(with = "parent_index")]
    pub parent: Option<usize>,
    /// Position, in the mesh's space.
    pub position: [f32; 3],
}

/// A joint forest: usually one tree (one root), but a given skeleton may have several roots (a
/// glTF skin's IK-driven feet, say). Parents come before their children, so joint 0 is a root.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Skeleton {
    /// The joints, parents first.
    pub joints: Vec<Joint>,
}

mod parent_index {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(p: &Option<usize>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_i64(p.map_or(-1, |v| v as i64))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
        let v: Option<i64> = Option::deserialize(d)?;
        Ok(v.and_then(|v| usize::try_from(v).ok()))
    }
}

impl Skeleton {
    /// Joint positions in f64, in joint order (the mesh's space).
    pub fn positions_f64(&self) -> Vec<glam::DVec3> {
        self.joints
            .iter()
            .map(|j| glam::DVec3::from(j.position.map(f64::from)))
            .collect()
    }

    /// Bones as (parent position, child position) segments.
    pub fn bones(&self) -> Vec<([f32; 3], [f32; 3])> {
        self.joints
            .iter()
            .filter_map(|j| j.parent.map(|p| (self.joints[p].position, j.position)))
            .collect()
    }

    /// The joint with canonical name `c`.
    pub fn canonical(&self, c: &str) -> Option<&Joint> {
        self.joints
            .iter()
            .find(|j| j.canonical.as_deref() == Some(c))
    }

    /// The roots (joints without a parent), in joint order.
    pub fn roots(&self) -> Vec<usize> {
        (0..self.joints.len())
            .filter(|&i| self.joints[i].parent.is_none())
            .collect()
    }

    /// Checks the forest: at least one joint, parents before children (so joint 0 is a root;
    /// any number of roots), finite positions, known canonical names used at most once. `path`
    /// names the file in the error.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |m: String| Error::Parse {
            path: path.to_path_buf(),
            message: m,
        };
        if self.joints.is_empty() {
            return Err(bad("the skeleton has no joints".into()));
        }
        let mut seen = std::collections::HashSet::new();
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                if p >= i {
                    return Err(bad(format!(
                        "joint {i} ('{}') has parent {p}, which does not come before it",
                        j.name
                    )));
                }
            }
            if j.position.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("joint '{}' has a non-finite position", j.name)));
            }
            if let Some(c) = &j.canonical {
                if !is_canonical(c) {
                    return Err(bad(format!(
                        "joint '{}': unknown canonical name '{c}'",
                        j.name
                    )));
                }
                if !seen.insert(c.clone()) {
                    return Err(bad(format!("canonical name '{c}' is used twice")));
                }
            }
        }
        Ok(())
    }

    /// The joints reordered parents first, in a stable order: a joint keeps its place unless its
    /// parent comes after it, in which case it moves to just after its parent (its own delayed
    /// children after it). A skeleton that is already parents first comes back unchanged. Also
    /// returns, for each old joint index, its new index. Fails (a message naming the joint) on a
    /// parent index that does not exist or a cycle.
    pub fn parents_first(&self) -> std::result::Result<(Skeleton, Vec<usize>), String> {
        let js = &self.joints;
        let n = js.len();
        if let Some((i, j, p)) = js
            .iter()
            .enumerate()
            .find_map(|(i, j)| j.parent.filter(|&p| p >= n).map(|p| (i, j, p)))
        {
            return Err(format!(
                "joint {i} ('{}') has parent {p}, which does not exist ({n} joints)",
                j.name
            ));
        }
        let mut placed = vec![false; n];
        let mut waiting: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut order = Vec::with_capacity(n);
        for (i, j) in js.iter().enumerate() {
            match j.parent {
                Some(p) if !placed[p] => waiting[p].push(i),
                _ => {
                    let mut stack = vec![i];
                    while let Some(k) = stack.pop() {
                        placed[k] = true;
                        order.push(k);
                        stack.extend(std::mem::take(&mut waiting[k]).into_iter().rev());
                    }
                }
            }
        }
        if let Some(i) = (0..n).find(|&i| !placed[i]) {
            return Err(format!(
                "joint {i} ('{}') is in a parent cycle (it is not below any root)",
                js[i].name
            ));
        }
        let mut remap = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            remap[old] = new;
        }
        let joints = order
            .iter()
            .map(|&old| {
                let mut j = js[old].clone();
                j.parent = j.parent.map(|p| remap[p]);
                j
            })
            .collect();
        Ok((Skeleton { joints }, remap))
    }

    /// The joints moved to other places: joint `i` goes to `slot[i]` (a permutation of
    /// `0..n`), parent indices following. With `slot` the `remap` of [`Skeleton::parents_first`]
    /// this sorts; with its inverse it puts a sorted skeleton back in its file's order.
    pub fn in_order(&self, slot: &[usize]) -> Skeleton {
        assert_eq!(slot.len(), self.joints.len(), "one slot per joint");
        let mut joints = self.joints.clone();
        for (i, j) in self.joints.iter().enumerate() {
            let mut j = j.clone();
            j.parent = j.parent.map(|p| slot[p]);
            joints[slot[i]] = j;
        }
        Skeleton { joints }
    }
}

/// The inverse of a permutation: `inverse(p)[p[i]] = i`.
pub fn inverse_permutation(p: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; p.len()];
    for (i, &x) in p.iter().enumerate() {
        inv[x] = i;
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>) -> Joint {
        Joint {
            name: name.into(),
            canonical: None,
            parent,
            position: [0.0; 3],
        }
    }

    /// A forest given child-first is sorted with each root kept, and `in_order` with the
    /// inverse of the remap gives the file's order back exactly.
    #[test]
    fn a_forest_sorts_parents_first_and_goes_back_to_its_order() {
        // The file lists toe before its parent ik_foot, a second root beside hips.
        let file = Skeleton {
            joints: vec![
                joint("toe", Some(2)),
                joint("hips", None),
                joint("ik_foot", None),
                joint("spine", Some(1)),
            ],
        };
        let (sorted, remap) = file.parents_first().unwrap();
        let names: Vec<&str> = sorted.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["hips", "ik_foot", "toe", "spine"]);
        assert_eq!(sorted.roots(), [0, 1]);
        assert_eq!(sorted.joints[2].parent, Some(1));
        assert_eq!(sorted.joints[3].parent, Some(0));
        sorted.validate(Path::new("forest.json")).unwrap();
        assert_eq!(file.in_order(&remap), sorted);
        assert_eq!(sorted.in_order(&inverse_permutation(&remap)), file);
    }
}
