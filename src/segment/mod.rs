//! Segmentation in the GPS embedding. So far: k-means (the CPU reference, used by the dimension
//! study); the GPU assignment/update kernels and the automatic hierarchical segmentation come
//! with the skeleton stage.

pub mod kmeans;
