//! The offline trainer (feature `train`): burn models on the pure-Rust CPU backend,
//! training loops, evaluation, ONNX export with a parity check, and the report.
//!
//! * [`models`]: the 3D-EPN variants and the classifier.
//! * [`data`]: dataset samples, random-shift augmentation, batches.
//! * [`training`]: [`training::train_epn`], [`training::train_classifier`].
//! * [`checkpoint`]: run directories (`run.json`, `model.bpk`, `optim.bpk`).
//! * [`onnx`]: graph construction, parity check, [`onnx::export_run`].
//! * [`evaluate`], [`report`], [`plot`]: test metrics, tables and loss curves.
//! * [`synthetic`]: a tiny synthetic dataset for tests and smoke runs.
//!
//! burn's `Tensor` and tract's `Tensor` never meet in one module: tract lives behind
//! [`crate::model`].

pub mod checkpoint;
pub mod classify;
pub mod data;
pub mod evaluate;
pub mod models;
pub mod onnx;
pub mod plot;
pub mod report;
pub mod synthetic;
pub mod training;
