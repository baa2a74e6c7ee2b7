//! Segmentation in the GPS embedding: the one k-means ([`kmeans`]: batched Lloyd steps as GPU
//! kernels with CPU twins, k-means++ restarts) and the paper's GPS dimension study ([`dims`]).

pub mod dims;
pub mod kmeans;
