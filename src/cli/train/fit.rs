//! `shapecomplete-train train-classifier` and `train-epn`: the training flags (the
//! shared [`Common`] ones and each network's), turned into a training run, and the
//! run's state printed at the end. Imports `train::training`, `train::checkpoint` and
//! `train::models`.

use std::path::{Path, PathBuf};

use anyhow::Result;

use crate::train::checkpoint::{LossKind, RunState, TrainOptions};
use crate::train::models::EpnVariant;
use crate::train::training;

/// The flags both trainings share.
#[derive(clap::Args)]
pub struct Common {
    /// Dataset directory (with manifest.json).
    #[arg(long)]
    pub data: PathBuf,
    /// Run directory for checkpoints (created; must not hold a run unless --resume).
    #[arg(long)]
    pub out: PathBuf,
    /// Base channel width.
    #[arg(long, default_value_t = 16)]
    pub width: usize,
    /// Epochs in total (may be raised when resuming).
    #[arg(long, default_value_t = 20)]
    pub epochs: usize,
    /// Batch size (at least 2: batch norm).
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Initial Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Halve the learning rate every this many epochs (0: constant).
    #[arg(long, default_value_t = 20)]
    pub lr_step: usize,
    /// Largest random shift of the augmentation, in voxels per axis (0: off).
    #[arg(long, default_value_t = 2)]
    pub max_shift: i32,
    /// Largest relative scale jitter of the augmentation: each sample's scan and target
    /// scaled about the grid's centre by a factor in 1 − S ..= 1 + S, as a box fit that
    /// is off by that much would (0: off; e.g. 0.1).
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub scale_jitter: f32,
    /// Seed of weights, shuffling and augmentation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Stop with a checkpoint after this many minutes (resume later with --resume).
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

impl Common {
    /// The training options of these flags (with the EPN's loss and classifier).
    fn options(&self, loss: Option<LossKind>, classifier: Option<&PathBuf>) -> TrainOptions {
        TrainOptions {
            epochs: self.epochs,
            batch: self.batch,
            lr: self.lr,
            lr_step: self.lr_step,
            seed: self.seed,
            max_shift: self.max_shift,
            max_scale: self.scale_jitter,
            loss,
            classifier: classifier.map(|p| p.display().to_string()),
        }
    }
}

/// The flags of `train-classifier`.
#[derive(clap::Args)]
pub struct TrainClassifierArgs {
    #[command(flatten)]
    pub common: Common,
    /// Embedding length.
    #[arg(long, default_value_t = 128)]
    pub embedding: usize,
}

/// The flags of `train-epn`.
#[derive(clap::Args)]
pub struct TrainEpnArgs {
    #[command(flatten)]
    pub common: Common,
    /// Network variant: epn, epn-unet or epn-unet-class.
    #[arg(long, value_parser = parse_variant, default_value = "epn-unet-class")]
    pub variant: EpnVariant,
    /// Classifier for the class vector (epn-unet-class): an exported .onnx file or a
    /// classifier run directory.
    #[arg(long)]
    pub classifier: Option<PathBuf>,
    /// Loss: masked-l1 (unknown voxels, the paper) or smooth-l1 (all voxels).
    #[arg(long, value_parser = parse_loss, default_value = "masked-l1")]
    pub loss: LossKind,
}

fn parse_variant(s: &str) -> Result<EpnVariant, String> {
    EpnVariant::parse(s)
        .ok_or_else(|| format!("unknown variant {s:?}: use epn, epn-unet or epn-unet-class"))
}

fn parse_loss(s: &str) -> Result<LossKind, String> {
    match s {
        "masked-l1" => Ok(LossKind::MaskedL1),
        "smooth-l1" => Ok(LossKind::SmoothL1),
        _ => Err(format!("unknown loss {s:?}: use masked-l1 or smooth-l1")),
    }
}

/// Runs `train-classifier` and prints the run's state.
pub fn run_classifier(a: &TrainClassifierArgs) -> Result<()> {
    let c = &a.common;
    let run = training::ClassifierRun {
        data: c.data.clone(),
        out: c.out.clone(),
        width: c.width,
        embedding_dim: a.embedding,
        options: c.options(None, None),
        resume: c.resume,
        max_minutes: c.max_minutes,
        progress: !c.quiet,
    };
    let s = training::train_classifier(&run)?;
    print_state(&s, &c.out);
    Ok(())
}

/// Runs `train-epn` and prints the run's state.
pub fn run_epn(a: &TrainEpnArgs) -> Result<()> {
    let c = &a.common;
    if a.classifier.is_some() && !a.variant.has_class_input() {
        eprintln!(
            "note: --classifier is only used by epn-unet-class; ignored for {}",
            a.variant
        );
    }
    let run = training::EpnRun {
        data: c.data.clone(),
        out: c.out.clone(),
        variant: a.variant,
        width: c.width,
        options: c.options(Some(a.loss), a.classifier.as_ref()),
        resume: c.resume,
        max_minutes: c.max_minutes,
        progress: !c.quiet,
    };
    let s = training::train_epn(&run)?;
    print_state(&s, &c.out);
    Ok(())
}

fn print_state(s: &RunState, out: &Path) {
    let last = s.history.last();
    println!(
        "{}: {}/{} epochs, {} steps, {:.0} s{}{}; run directory {}",
        s.network.label(),
        s.history.len(),
        s.options.epochs,
        s.steps,
        s.seconds,
        last.map(|r| format!(", train loss {:.4}", r.train_loss))
            .unwrap_or_default(),
        last.and_then(|r| r.test_metric)
            .map(|m| format!(", test metric {m:.4}"))
            .unwrap_or_default(),
        out.display()
    );
    if !s.finished() {
        println!("not finished: continue with --resume");
    }
}
