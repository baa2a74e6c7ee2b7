//! Segmentation in the GPS embedding: k-means with k-means++ restarts (the CPU reference used
//! by the dimension study and the skeleton), and batched Lloyd steps as GPU kernels with CPU
//! twins ([`kmeans_gpu`]).

pub mod kmeans;
pub mod kmeans_gpu;
