//! The offline trainer (feature `train`): burn models on the pure-Rust CPU backend,
//! training loops, evaluation, ONNX export with a parity check, and the report.
//!
//! * [`models`]: the 3D-EPN variants and the classifier.
//! * [`data`]: dataset samples, random-shift augmentation, batches.
//! * [`training`]: [`training::train_epn`], [`training::train_classifier`].
//! * [`checkpoint`]: run directories (`run.json`, `model.bpk`, `optim.bpk`).
//! * [`classifier_source`]: a classifier to run while training and evaluating (an
//!   exported ONNX file or a classifier run directory).
//! * [`onnx`]: graph construction, parity check, [`onnx::export_run`].
//! * [`evaluate`], [`report`], [`plot`]: test metrics, tables and loss curves.
//! * [`synthetic`]: a tiny synthetic dataset for tests and smoke runs.
//! * [`throughput`]: `bench-train`, the training step's samples/s on random batches.
//! * [`catalog`]: Sweet Home 3D catalogs → a real-mesh library with its fixed split
//!   (re-exported from [`crate::sources::catalog`], feature `catalog`).
//!
//! burn's `Tensor` and tract's `Tensor` never meet in one module: tract lives behind
//! [`crate::model`].
//!
//! # Workflow (`shapecomplete-train`, built with `--features train`)
//!
//! ```text
//! shapecomplete-train train-classifier --data DATA --out runs/cls --width 16 --epochs 20
//! shapecomplete-train export --checkpoint runs/cls --out models/classifier.onnx
//! shapecomplete-train train-epn --data DATA --variant epn-unet-class \
//!     --classifier models/classifier.onnx --out runs/epn-unet-class --width 16 --epochs 40
//! shapecomplete-train export --checkpoint runs/epn-unet-class --out models/epn.onnx
//! shapecomplete-train report --data DATA --runs runs/cls runs/epn-unet-class --out report
//! ```
//!
//! Every training command checkpoints after each epoch; `--max-minutes M` stops early
//! with a checkpoint and `--resume` continues a run exactly where it stopped (also in
//! the middle of an epoch), with the same result as an uninterrupted run.

pub use crate::sources::catalog;
pub mod checkpoint;
pub mod classifier_source;
pub mod data;
pub mod evaluate;
pub mod models;
pub mod onnx;
pub mod plot;
pub mod report;
pub mod synthetic;
pub mod throughput;
pub mod training;
