//! Parts the file holds on a bone ([`crate::mesh::Part::held_by`]): a mesh the file does not
//! skin but hangs under one of its joints — a robot's plates, a helmet, a sword in a hand. The
//! file moves such a part rigidly with that bone, and its author meant it so; heat would blend
//! the part across the bones near it and bend a plate at a joint it never crossed.
//!
//! Each held part takes weight 1 on one joint: the skeleton's joint of the same name when it
//! has one (a `--skeleton` from the same file), else the joint that already holds most of the
//! part's weight. A held part with half of the mesh's vertices or more is not treated so: a
//! body left unskinned under its armature is the character, not a prop, and bends.

use super::VertexWeights;
use crate::mesh::VertexOrigin;
use crate::skeleton::Skeleton;

/// How many parts and vertices [`hold`] made rigid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Held {
    /// Parts given weight 1 on one joint.
    pub parts: usize,
    /// Their vertices.
    pub vertices: usize,
}

/// Gives every vertex of a held part weight 1 on the part's joint (see the module docs).
/// `weights` and `origins` run over the same vertices; `held` is per source part
/// ([`crate::mesh::SourceInfo::parts`], indexed by [`VertexOrigin::part`]).
pub fn hold(
    weights: &mut VertexWeights,
    origins: &[VertexOrigin],
    held: &[Option<String>],
    skeleton: &Skeleton,
) -> Held {
    let mut out = Held::default();
    if weights.len() != origins.len() || !held.iter().any(Option::is_some) {
        return out;
    }
    let nj = skeleton.joints.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); held.len()];
    for (v, o) in origins.iter().enumerate() {
        if let Some(m) = members.get_mut(o.part as usize) {
            m.push(v);
        }
    }
    for (name, vs) in held.iter().zip(&members) {
        let Some(name) = name else { continue };
        if vs.is_empty() || 2 * vs.len() >= weights.len() {
            continue;
        }
        let named = skeleton.joints.iter().position(|j| &j.name == name);
        let target = named.unwrap_or_else(|| {
            let mut sum = vec![0.0f64; nj];
            for &v in vs {
                for &(j, w) in &weights[v] {
                    sum[j as usize] += f64::from(w);
                }
            }
            // The first of equal sums: deterministic.
            (0..nj).fold(0, |b, j| if sum[j] > sum[b] { j } else { b })
        });
        for &v in vs {
            weights[v] = vec![(target as u32, 1.0)];
        }
        out.parts += 1;
        out.vertices += vs.len();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn skeleton(names: &[&str]) -> Skeleton {
        Skeleton {
            joints: names
                .iter()
                .enumerate()
                .map(|(i, n)| Joint {
                    name: n.to_string(),
                    canonical: None,
                    parent: i.checked_sub(1),
                    position: [0.0, i as f32, 0.0],
                })
                .collect(),
        }
    }

    fn origin(part: u32) -> VertexOrigin {
        VertexOrigin { part, index: 0 }
    }

    #[test]
    fn a_held_part_takes_its_named_joint_else_its_strongest() {
        let s = skeleton(&["hips", "spine", "head"]);
        // Part 0 the body (skinned), part 1 held by "head", part 2 held by a joint the
        // skeleton does not have.
        let origins = [0, 0, 0, 0, 0, 1, 1, 2, 2].map(origin);
        let blend = vec![(1, 0.6), (0, 0.4)];
        let mut w: VertexWeights = vec![blend.clone(); origins.len()];
        w[8] = vec![(2, 0.7), (1, 0.3)];
        let held = [None, Some("head".to_string()), Some("Bone.004".to_string())];
        let h = hold(&mut w, &origins, &held, &s);
        assert_eq!(
            h,
            Held {
                parts: 2,
                vertices: 4
            }
        );
        assert!(
            w[..5].iter().all(|x| *x == blend),
            "the skinned body is untouched"
        );
        assert_eq!(w[5], vec![(2, 1.0)]);
        assert_eq!(w[6], vec![(2, 1.0)]);
        // Sums over part 2: spine 0.6 + 0.3, hips 0.4, head 0.7: the spine.
        assert_eq!(w[7], vec![(1, 1.0)]);
        assert_eq!(w[8], vec![(1, 1.0)]);
    }

    #[test]
    fn a_held_part_with_half_the_vertices_still_bends() {
        let s = skeleton(&["hips", "spine"]);
        let origins = [0, 0, 1, 1].map(origin);
        let blend = vec![(1, 0.5), (0, 0.5)];
        let mut w: VertexWeights = vec![blend.clone(); 4];
        let held = [None, Some("spine".to_string())];
        assert_eq!(hold(&mut w, &origins, &held, &s), Held::default());
        assert!(w.iter().all(|x| *x == blend));
    }
}
