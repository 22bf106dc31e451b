//! Run directories: what a training run writes after every epoch (and when its time
//! budget runs out), so that it can be resumed, exported and reported on.
//!
//! ```text
//! OUT/run.json    RunState: network shape, classes, dataset, options, progress, history
//! OUT/model.bpk   model parameters incl. batch-norm running statistics (burnpack)
//! OUT/optim.bpk   Adam state (burnpack)
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::temp_file;

use super::models::{Classifier, ClassifierConfig, Epn, EpnConfig, with_backend_rng};

/// The run description file.
pub const RUN_FILE: &str = "run.json";
/// The model parameters.
pub const MODEL_FILE: &str = "model.bpk";
/// The optimizer state.
pub const OPTIM_FILE: &str = "optim.bpk";
/// Version of the `run.json` layout.
pub const RUN_FORMAT: u32 = 1;

/// Which network a run trains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Network {
    /// A 3D-EPN.
    Epn(EpnConfig),
    /// A 3D classifier.
    Classifier(ClassifierConfig),
}

impl Network {
    /// A short label: the EPN variant name or `classifier`.
    pub fn label(&self) -> &'static str {
        match self {
            Network::Epn(c) => c.variant.name(),
            Network::Classifier(_) => "classifier",
        }
    }
}

/// The EPN's training loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// L1 on the voxels unknown in the input (the paper).
    MaskedL1,
    /// Smooth L1 (β = 1) on all voxels (the original code).
    SmoothL1,
}

impl LossKind {
    /// The flag value: `masked-l1` or `smooth-l1`.
    pub fn name(self) -> &'static str {
        match self {
            LossKind::MaskedL1 => "masked-l1",
            LossKind::SmoothL1 => "smooth-l1",
        }
    }
}

/// Training hyper-parameters (fixed for a run; `epochs` may grow on resume).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    /// Epochs to train in total.
    pub epochs: usize,
    /// Batch size.
    pub batch: usize,
    /// Initial Adam learning rate.
    pub lr: f64,
    /// Halve the learning rate every this many epochs (0: never).
    pub lr_step: usize,
    /// Seed of the weights, the shuffling and the augmentation.
    pub seed: u64,
    /// Largest random shift (voxels, per axis) of the augmentation (0: off).
    pub max_shift: i32,
    /// Largest relative scale jitter of the augmentation (0.1: the object scaled by
    /// 0.9–1.1 about the grid's centre; 0: off). Runs from before it read as 0.
    #[serde(default)]
    pub max_scale: f32,
    /// EPN loss (`None` for the classifier).
    pub loss: Option<LossKind>,
    /// The classifier that supplies the class vector (`epn-unet-class`): an ONNX file or
    /// a classifier run directory.
    pub classifier: Option<String>,
}

impl TrainOptions {
    /// The learning rate of an epoch: `lr · 0.5^(epoch / lr_step)`.
    pub fn lr_at(&self, epoch: usize) -> f64 {
        if self.lr_step == 0 {
            self.lr
        } else {
            self.lr * 0.5f64.powi((epoch / self.lr_step) as i32)
        }
    }
}

/// One finished epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch index (0-based).
    pub epoch: usize,
    /// Learning rate used.
    pub lr: f64,
    /// Mean training loss of the epoch's steps.
    pub train_loss: f32,
    /// Loss on the test split (no augmentation), if it has samples.
    pub test_loss: Option<f32>,
    /// Test metric: mean ℓ1@32³ (EPN) or partial-scan accuracy (classifier).
    pub test_metric: Option<f32>,
    /// Training samples per second over the epoch.
    pub samples_per_second: f32,
    /// Optimizer steps done at the end of the epoch.
    #[serde(default)]
    pub steps: usize,
}

/// Everything about a run except its tensors (`run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// [`RUN_FORMAT`].
    pub format: u32,
    /// The network and its shape.
    pub network: Network,
    /// Class names (index = class id), from the dataset.
    pub classes: Vec<String>,
    /// The dataset directory the run trains on (absolute when it could be resolved).
    pub data_dir: String,
    /// Hyper-parameters.
    pub options: TrainOptions,
    /// The next epoch to run.
    pub next_epoch: usize,
    /// The next batch of `next_epoch` (non-zero when a time budget stopped the run
    /// mid-epoch).
    pub next_batch: usize,
    /// Optimizer steps done.
    pub steps: usize,
    /// Finished epochs.
    pub history: Vec<EpochRecord>,
    /// The loss of every step, in order.
    pub step_losses: Vec<f32>,
    /// Sum of the losses of the current, unfinished epoch's steps (for its mean).
    #[serde(default)]
    pub partial_epoch_loss: f64,
    /// Seconds spent training, over all sessions.
    pub seconds: f64,
}

impl RunState {
    /// Whether all `options.epochs` epochs are done.
    pub fn finished(&self) -> bool {
        self.next_epoch >= self.options.epochs
    }

    /// Reads `dir/run.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let p = dir.join(RUN_FILE);
        let text = std::fs::read_to_string(&p)
            .with_context(|| format!("{} (is this a training run directory?)", p.display()))?;
        let s: RunState = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a valid run file", p.display()))?;
        if s.format != RUN_FORMAT {
            bail!(
                "{}: run format {} is not supported (expected {RUN_FORMAT})",
                p.display(),
                s.format
            );
        }
        Ok(s)
    }

    /// Writes `dir/run.json` (via a temporary file and a rename, [`crate::temp_file`]).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        temp_file::write_atomically(dir, RUN_FILE, text.as_bytes())
            .with_context(|| format!("writing {}", dir.join(RUN_FILE).display()))
    }

    /// The dataset directory as a path.
    pub fn data_path(&self) -> PathBuf {
        PathBuf::from(&self.data_dir)
    }
}

/// Saves model and optimizer of a run (the caller saves the [`RunState`] after).
pub fn save_tensors<M: Module>(dir: &Path, model: &M, optim: &ModuleOptimizer) -> Result<()> {
    // burn's `RunningState` (batch-norm statistics) keeps each thread's latest update
    // pending until it is synchronised, and a record reads the synchronised value only;
    // `valid()` synchronises the shared state in place.
    let _ = model.valid();
    let mp = dir.join(MODEL_FILE);
    model
        .clone()
        .save_file(&mp)
        .map_err(|e| anyhow::anyhow!("{}: {e}", mp.display()))?;
    let op = dir.join(OPTIM_FILE);
    optim
        .save(&op)
        .map_err(|e| anyhow::anyhow!("{}: {e}", op.display()))?;
    Ok(())
}

/// Loads parameters from `dir/model.bpk` into `model`.
pub fn load_model<M: Module>(dir: &Path, model: M) -> Result<M> {
    let p = dir.join(MODEL_FILE);
    model
        .try_load_file(&p)
        .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
}

/// A fresh Adam optimizer (β = 0.9, 0.999), or the run's saved state when `dir` has one.
pub fn load_optimizer(dir: Option<&Path>) -> Result<ModuleOptimizer> {
    let optim = AdamConfig::new().with_epsilon(1e-8).init();
    match dir {
        Some(d) => {
            let p = d.join(OPTIM_FILE);
            optim
                .load(&p)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
        }
        None => Ok(optim),
    }
}

/// Loads a trained EPN run (parameters on `device`).
pub fn load_epn(dir: &Path, device: &Device) -> Result<(RunState, Epn)> {
    let state = RunState::load(dir)?;
    let Network::Epn(cfg) = state.network else {
        bail!(
            "{} is a {} run, not an EPN run",
            dir.display(),
            state.network.label()
        );
    };
    let model = load_model(dir, with_backend_rng(|| cfg.init(device)))?;
    Ok((state, model))
}

/// Loads a trained classifier run (parameters on `device`).
pub fn load_classifier(dir: &Path, device: &Device) -> Result<(RunState, Classifier)> {
    let state = RunState::load(dir)?;
    let Network::Classifier(cfg) = state.network else {
        bail!(
            "{} is a {} run, not a classifier run",
            dir.display(),
            state.network.label()
        );
    };
    let model = load_model(dir, with_backend_rng(|| cfg.init(device)))?;
    Ok((state, model))
}
