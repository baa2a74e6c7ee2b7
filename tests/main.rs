//! Integration tests, compiled as one binary (see DESIGN: one link instead of many).

mod backend;
mod batch;
mod bench;
mod cli;
mod devset;
mod forest;
mod gpu_parity;
mod layers;
mod loaders;
mod malformed;
mod motion;
mod operators;
mod outputs;
mod parity;
mod poses;
mod preview;
mod proxy;
mod robustness;
mod shaders;
mod skeleton;
mod skin;
mod spectral;
mod support;
mod textured;
mod vrm;
mod web;
