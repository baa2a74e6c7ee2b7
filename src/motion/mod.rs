//! Motion data: BVH motion capture ([`bvh`]).

pub mod bvh;
