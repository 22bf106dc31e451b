//! shapecomplete: completes partial 3D scans into high-resolution meshes with a 3D
//! Encoder-Predictor CNN and shape-prior synthesis (Dai, Qi, Nießner, CVPR 2017).
//!
//! Each pipeline stage is a module with typed input and output; see `docs/design.md` §7.

pub mod bench;
pub mod capture;
pub mod capture_sim;
pub mod cli;
pub mod conventions;
pub mod database;
pub mod datagen;
pub mod dataset;
pub mod eval;
pub mod geometry;
pub mod grid;
pub mod heading;
pub mod mesh;
pub mod metrics;
pub mod model;
pub mod observation;
pub mod pipeline;
pub mod preview;
pub mod quality;
pub mod rng;
pub mod scan;
pub mod server;
pub mod shapes;
pub mod shard;
pub mod sources;
pub mod surface;
pub mod synthesis;
pub mod temp_file;
#[cfg(feature = "train")]
pub mod train;
pub mod vec3;
pub mod web;
