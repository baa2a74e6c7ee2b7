//! Motion: BVH clips ([`bvh`]), retargeting them onto a rig ([`retarget`]) and writing the
//! result as a glTF animation ([`gltf_anim`]).

pub mod bvh;
pub mod gltf_anim;
pub mod retarget;
