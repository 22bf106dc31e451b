//! The training loops: Adam with step decay, random shift and scale augmentation, per-epoch
//! checkpoints and test evaluation, resumable runs and an optional time budget.
//!
//! Determinism: the weights come from the seeded device RNG, the epoch's order from
//! `Rng::derive(seed, [SHUFFLE, epoch])` and each sample's shift and scale from
//! `Rng::derive(seed, [SHIFT, epoch, position])`, so a resumed run sees exactly the batches
//! an uninterrupted one would have.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use burn::nn::loss::CrossEntropyLossConfig;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};

use super::checkpoint::{
    EpochRecord, LossKind, Network, RUN_FILE, RUN_FORMAT, RunState, TrainOptions, load_model,
    load_optimizer, save_tensors,
};
use super::classifier_source::{ClassifierSource, to_vec};
use super::data::{
    Augment, Batch, Sample, check_files, complete_samples, load_batch, permutation, random_augment,
    sample_input, scan_samples,
};
use super::models::{Classifier, ClassifierConfig, Epn, EpnConfig, EpnVariant, with_backend_rng};
use crate::conventions::{COARSE_DIM, log_to_df};
use crate::dataset::{Manifest, Split};
use crate::grid::Grid;
use crate::metrics::{argmax, l1_error};
use crate::model::{GRID_VOXELS, INPUT_LEN};
use crate::rng::Rng;

const SHUFFLE_KEY: u64 = 0x5348_5546;
const SHIFT_KEY: u64 = 0x5348_4946;

/// What to train an EPN with.
#[derive(Debug, Clone)]
pub struct EpnRun {
    /// Dataset directory.
    pub data: PathBuf,
    /// Run directory (checkpoints).
    pub out: PathBuf,
    /// Variant.
    pub variant: EpnVariant,
    /// Base width.
    pub width: usize,
    /// Hyper-parameters (`loss` must be set; `classifier` for the class variant).
    pub options: TrainOptions,
    /// Continue the run in `out`.
    pub resume: bool,
    /// Stop (with a checkpoint) after this many minutes of this session.
    pub max_minutes: Option<f64>,
    /// Show progress bars.
    pub progress: bool,
}

/// What to train a classifier with.
#[derive(Debug, Clone)]
pub struct ClassifierRun {
    /// Dataset directory.
    pub data: PathBuf,
    /// Run directory (checkpoints).
    pub out: PathBuf,
    /// Base width.
    pub width: usize,
    /// Embedding length.
    pub embedding_dim: usize,
    /// Hyper-parameters.
    pub options: TrainOptions,
    /// Continue the run in `out`.
    pub resume: bool,
    /// Stop (with a checkpoint) after this many minutes of this session.
    pub max_minutes: Option<f64>,
    /// Show progress bars.
    pub progress: bool,
}

/// The CPU training device (burn's pure-Rust `flex` backend with autodiff).
pub fn training_device() -> Device {
    Device::flex().autodiff()
}

/// The CPU inference device.
pub fn inference_device() -> Device {
    Device::flex()
}

fn tensor5(data: Vec<f32>, shape: [usize; 5], device: &Device) -> Tensor<5> {
    Tensor::from_data(TensorData::new(data, shape), device)
}

fn tensor2(data: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, shape), device)
}

/// The EPN's loss on a batch (loaded with targets); `class_probs` is `n × n_classes`
/// for the class variant.
pub fn epn_loss(
    model: &Epn,
    batch: &Batch,
    class_probs: Option<&[f32]>,
    kind: LossKind,
    device: &Device,
) -> Tensor<1> {
    let pred = epn_forward(model, batch, class_probs, device);
    loss_of(pred, batch, kind, device)
}

/// The EPN loss of a prediction `[n, 1, 32, 32, 32]` against a batch's targets:
/// masked L1 = Σ mask·|pred − target| / Σ mask (mask = unknown in the input);
/// smooth L1 = mean over all voxels of `0.5·min(d, 1)² + max(d − 1, 0)`, `d = |pred − target|`.
pub fn loss_of(pred: Tensor<5>, batch: &Batch, kind: LossKind, device: &Device) -> Tensor<1> {
    let n = batch.n;
    let d = COARSE_DIM;
    let target = tensor5(batch.target.clone(), [n, 1, d, d, d], device);
    let diff = (pred - target).abs();
    match kind {
        LossKind::MaskedL1 => {
            let mask = tensor5(batch.unknown.clone(), [n, 1, d, d, d], device);
            (diff * mask.clone()).sum() / mask.sum().clamp_min(1.0)
        }
        LossKind::SmoothL1 => {
            let small = diff.clone().clamp_max(1.0);
            (small.clone() * small)
                .mul_scalar(0.5)
                .add(diff.sub_scalar(1.0).clamp_min(0.0))
                .mean()
        }
    }
}

/// The EPN's raw output `[n, 1, 32, 32, 32]` for a batch.
pub fn epn_forward(
    model: &Epn,
    batch: &Batch,
    class_probs: Option<&[f32]>,
    device: &Device,
) -> Tensor<5> {
    let n = batch.n;
    let d = COARSE_DIM;
    let input = tensor5(batch.input.clone(), [n, 2, d, d, d], device);
    let probs = if model.config.variant.has_class_input() {
        let p = class_probs.expect("class probabilities for the class variant");
        Some(tensor2(p.to_vec(), [n, model.config.n_classes], device))
    } else {
        None
    };
    model.forward(input, probs)
}

/// The classifier's cross-entropy on a batch and its logits.
pub fn classifier_loss(
    model: &Classifier,
    batch: &Batch,
    device: &Device,
) -> (Tensor<1>, Tensor<2>) {
    let n = batch.n;
    let d = COARSE_DIM;
    let input = tensor5(batch.input.clone(), [n, 2, d, d, d], device);
    let out = model.forward(input);
    let labels: Vec<i64> = batch.classes.iter().map(|&c| c as i64).collect();
    let targets = Tensor::<1, Int>::from_data(TensorData::new(labels, [n]), device);
    let loss = CrossEntropyLossConfig::new()
        .init(device)
        .forward(out.logits.clone(), targets);
    (loss, out.logits)
}

fn bar(len: usize, prefix: String, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:28}] {pos}/{len} {msg} (eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(prefix);
    pb
}

/// Opens a run: a fresh state (refusing to overwrite one) or the saved one (checking
/// that the requested network and options match).
fn open_run(out: &Path, resume: bool, fresh: RunState) -> Result<(RunState, bool)> {
    let exists = out.join(RUN_FILE).exists();
    if !resume {
        if exists {
            bail!(
                "{} already holds a run: pass --resume to continue it, or choose another --out",
                out.display()
            );
        }
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        return Ok((fresh, false));
    }
    if !exists {
        bail!(
            "--resume: {} holds no run ({RUN_FILE} missing)",
            out.display()
        );
    }
    let mut saved = RunState::load(out)?;
    if saved.network != fresh.network {
        bail!(
            "--resume: the run in {} trains {:?}, not {:?}",
            out.display(),
            saved.network,
            fresh.network
        );
    }
    let (a, b) = (&saved.options, &fresh.options);
    if a.batch != b.batch
        || a.lr != b.lr
        || a.lr_step != b.lr_step
        || a.seed != b.seed
        || a.loss != b.loss
        || a.max_shift != b.max_shift
        || a.max_scale != b.max_scale
    {
        bail!("--resume: the options differ from the run's ({a:?}); only --epochs may change");
    }
    if saved.classes != fresh.classes {
        bail!("--resume: the dataset's classes differ from the run's");
    }
    saved.options.epochs = b.epochs;
    // The dataset may have moved; the run continues on (and exports from) the given one.
    saved.data_dir = fresh.data_dir;
    Ok((saved, true))
}

struct LoopCtx<'a> {
    out: &'a Path,
    device: Device,
    deadline: Option<Instant>,
    progress: bool,
}

/// A fresh run state: nothing trained yet.
fn fresh_state(
    network: Network,
    manifest: &Manifest,
    data: &Path,
    options: TrainOptions,
) -> RunState {
    RunState {
        format: RUN_FORMAT,
        network,
        classes: manifest.classes.clone(),
        data_dir: abs_string(data),
        options,
        next_epoch: 0,
        next_batch: 0,
        steps: 0,
        history: Vec::new(),
        step_losses: Vec::new(),
        partial_epoch_loss: 0.0,
        seconds: 0.0,
    }
}

/// What one training session of a run (EPN or classifier) runs with.
struct Session<'a> {
    out: &'a Path,
    resumed: bool,
    max_minutes: Option<f64>,
    progress: bool,
}

impl<'a> Session<'a> {
    fn new(out: &'a Path, resumed: bool, max_minutes: Option<f64>, progress: bool) -> Self {
        Session {
            out,
            resumed,
            max_minutes,
            progress,
        }
    }

    /// Seeds `device`, initialises the model with `init` (the run's saved weights and
    /// optimizer state when resumed) and runs [`run_loop`] over `train` (`.1`: load the
    /// targets too). `step` gets the loaded batch, its sample positions and the training
    /// device; `test` the model and the batch size.
    fn train<M: Module>(
        &self,
        state: &mut RunState,
        device: &Device,
        init: impl FnOnce(&Device) -> M,
        train: (&[Sample], bool),
        mut step: impl FnMut(&M, &Batch, &[usize], &Device) -> Result<Tensor<1>>,
        mut test: impl FnMut(&M, usize) -> Result<(Option<f32>, Option<f32>)>,
    ) -> Result<()> {
        let mut model = with_backend_rng(|| {
            device.seed(state.options.seed);
            init(device)
        });
        let optim = if self.resumed {
            model = load_model(self.out, model)?;
            load_optimizer(Some(self.out))?
        } else {
            load_optimizer(None)?
        };
        let ctx = LoopCtx {
            out: self.out,
            device: device.clone(),
            deadline: deadline(self.max_minutes)?,
            progress: self.progress,
        };
        let (samples, with_target) = train;
        let batch = state.options.batch;
        run_loop(
            &ctx,
            state,
            model,
            optim,
            samples.len(),
            |m, idx, augs| {
                let refs: Vec<&Sample> = idx.iter().map(|&i| &samples[i]).collect();
                let b = load_batch(&refs, augs, with_target)?;
                step(m, &b, idx, &ctx.device)
            },
            |m| test(m, batch),
        )?;
        Ok(())
    }
}

/// How long each phase of one [`train_step`] took.
#[derive(Debug, Clone, Copy)]
pub struct StepTimes {
    /// The loss (forward pass, read back).
    pub forward: Duration,
    /// The backward pass and the gradients' collection.
    pub backward: Duration,
    /// Adam's update.
    pub optimizer: Duration,
}

/// One optimisation step as every training loop (and `bench-train`) takes it: `loss` of
/// `model` (the forward pass) read back, refused when not finite (before the backward
/// pass), its gradients, Adam's update at `lr`. Returns the updated model, the loss and
/// the phases' times.
pub fn train_step<M: Module>(
    model: M,
    optim: &mut ModuleOptimizer,
    lr: f64,
    loss: impl FnOnce(&M) -> Result<Tensor<1>>,
) -> Result<(M, f32, StepTimes)> {
    let t0 = Instant::now();
    let loss = loss(&model)?;
    let value: f32 = loss.clone().into_scalar();
    if !value.is_finite() {
        bail!("the loss became {value}: training diverged");
    }
    let t1 = Instant::now();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    let t2 = Instant::now();
    let model = optim.step(lr, model, grads);
    let times = StepTimes {
        forward: t1 - t0,
        backward: t2 - t1,
        optimizer: t2.elapsed(),
    };
    Ok((model, value, times))
}

/// Runs epochs until done or out of time; checkpoints after every epoch and on timeout.
fn run_loop<M: Module>(
    ctx: &LoopCtx,
    state: &mut RunState,
    mut model: M,
    mut optim: ModuleOptimizer,
    n_train: usize,
    mut step: impl FnMut(&M, &[usize], &[Augment]) -> Result<Tensor<1>>,
    mut test: impl FnMut(&M) -> Result<(Option<f32>, Option<f32>)>,
) -> Result<M> {
    let o = state.options.clone();
    if n_train < 2 {
        bail!("the training split has {n_train} samples; batch norm needs at least 2");
    }
    if o.batch < 2 {
        bail!("--batch must be at least 2 (batch norm)");
    }
    if !(0.0..0.5).contains(&o.max_scale) {
        bail!(
            "--scale-jitter {}: must be at least 0 and below 0.5 (a relative scale)",
            o.max_scale
        );
    }
    let per_epoch = (n_train / o.batch).max(1);
    while state.next_epoch < o.epochs {
        let epoch = state.next_epoch;
        let lr = o.lr_at(epoch);
        let perm = permutation(
            n_train,
            &mut Rng::derive(o.seed, &[SHUFFLE_KEY, epoch as u64]),
        );
        let pb = bar(
            per_epoch,
            format!("epoch {}/{}", epoch + 1, o.epochs),
            ctx.progress,
        );
        pb.set_position(state.next_batch as u64);
        let t0 = Instant::now();
        let mut done = 0usize;
        for b in state.next_batch..per_epoch {
            let start = b * o.batch;
            let idx = &perm[start..(start + o.batch).min(n_train)];
            let augs: Vec<Augment> = (0..idx.len())
                .map(|k| {
                    let key = [SHIFT_KEY, epoch as u64, (start + k) as u64];
                    random_augment(&mut Rng::derive(o.seed, &key), o.max_shift, o.max_scale)
                })
                .collect();
            let (stepped, value, _) = train_step(model, &mut optim, lr, |m| step(m, idx, &augs))
                .with_context(|| format!("epoch {epoch}, batch {b}"))?;
            model = stepped;
            state.steps += 1;
            state.step_losses.push(value);
            state.partial_epoch_loss += value as f64;
            state.next_batch = b + 1;
            done += idx.len();
            let rate = done as f64 / t0.elapsed().as_secs_f64().max(1e-9);
            pb.set_message(format!(
                "loss {value:.4} | {rate:.1} samples/s | lr {lr:.1e}"
            ));
            pb.inc(1);
            if b + 1 < per_epoch && ctx.deadline.is_some_and(|d| Instant::now() >= d) {
                state.seconds += t0.elapsed().as_secs_f64();
                save_tensors(ctx.out, &model, &optim)?;
                state.save(ctx.out)?;
                pb.abandon_with_message(format!(
                    "time budget reached after batch {}; resume with --resume",
                    b + 1
                ));
                return Ok(model);
            }
        }
        let secs = t0.elapsed().as_secs_f64();
        state.seconds += secs;
        pb.finish_and_clear();
        let (test_loss, test_metric) = test(&model.valid())?;
        let rec = EpochRecord {
            epoch,
            lr,
            train_loss: (state.partial_epoch_loss / per_epoch as f64) as f32,
            test_loss,
            test_metric,
            samples_per_second: (done as f64 / secs.max(1e-9)) as f32,
            steps: state.steps,
        };
        if ctx.progress {
            eprintln!(
                "epoch {}/{}: train loss {:.4}, test loss {}, test metric {}, {:.1} samples/s",
                epoch + 1,
                o.epochs,
                rec.train_loss,
                fmt_opt(rec.test_loss),
                fmt_opt(rec.test_metric),
                rec.samples_per_second
            );
        }
        state.history.push(rec);
        state.next_epoch = epoch + 1;
        state.next_batch = 0;
        state.partial_epoch_loss = 0.0;
        save_tensors(ctx.out, &model, &optim)?;
        state.save(ctx.out)?;
        if ctx.deadline.is_some_and(|d| Instant::now() >= d) && !state.finished() {
            if ctx.progress {
                eprintln!("time budget reached; resume with --resume");
            }
            break;
        }
    }
    Ok(model)
}

fn fmt_opt(v: Option<f32>) -> String {
    v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "-".into())
}

fn load_manifest(data: &Path) -> Result<Manifest> {
    let m = Manifest::load(data)?;
    if m.resolution != COARSE_DIM {
        bail!(
            "{}: resolution {}, the networks train at 32³",
            data.display(),
            m.resolution
        );
    }
    Ok(m)
}

fn abs_string(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

fn deadline(max_minutes: Option<f64>) -> Result<Option<Instant>> {
    match max_minutes {
        None => Ok(None),
        Some(m) if m.is_finite() && m > 0.0 => {
            Ok(Some(Instant::now() + Duration::from_secs_f64(m * 60.0)))
        }
        Some(m) => bail!("--max-minutes must be positive, got {m}"),
    }
}

/// Computes the class probabilities of `samples` (unshifted partial inputs).
pub fn class_vectors(
    source: &ClassifierSource,
    samples: &[Sample],
    progress: bool,
) -> Result<Vec<f32>> {
    let pb = bar(samples.len(), "class vectors".into(), progress);
    let mut out = Vec::with_capacity(samples.len() * source.n_classes());
    for chunk in samples.chunks(16) {
        let inputs: Vec<Vec<f32>> = chunk
            .iter()
            .map(|s| sample_input(s, Augment::NONE))
            .collect::<Result<_>>()?;
        for (p, _) in source.classify(&inputs)? {
            out.extend_from_slice(&p);
        }
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    Ok(out)
}

fn gather_rows(table: &[f32], width: usize, rows: &[usize]) -> Vec<f32> {
    rows.iter()
        .flat_map(|&r| table[r * width..(r + 1) * width].iter().copied())
        .collect()
}

/// Evaluates an EPN (inference mode) on samples: mean loss and mean ℓ1@32³ over the
/// samples that have an evaluated voxel.
pub fn epn_test(
    model: &Epn,
    samples: &[Sample],
    class_probs: Option<&[f32]>,
    kind: LossKind,
    batch: usize,
    device: &Device,
) -> Result<(Option<f32>, Option<f32>)> {
    if samples.is_empty() {
        return Ok((None, None));
    }
    let nc = model.config.n_classes;
    let (mut loss_sum, mut l1_sum, mut l1_n, mut batches) = (0.0f64, 0.0f64, 0usize, 0usize);
    let positions: Vec<usize> = (0..samples.len()).collect();
    for chunk in positions.chunks(batch.max(1)) {
        let refs: Vec<&Sample> = chunk.iter().map(|&i| &samples[i]).collect();
        let b = load_batch(&refs, &vec![Augment::NONE; refs.len()], true)?;
        let probs = class_probs.map(|p| gather_rows(p, nc, chunk));
        let pred = epn_forward(model, &b, probs.as_deref(), device);
        let pv = to_vec(pred.clone())?;
        let loss = loss_of(pred, &b, kind, device);
        loss_sum += loss.into_scalar::<f32>() as f64;
        batches += 1;
        for k in 0..b.n {
            let flags = b.input[k * INPUT_LEN + GRID_VOXELS..(k + 1) * INPUT_LEN].to_vec();
            let gt: Vec<f32> = b.target[k * GRID_VOXELS..(k + 1) * GRID_VOXELS]
                .iter()
                .map(|&v| log_to_df(v))
                .collect();
            let pr: Vec<f32> = pv[k * GRID_VOXELS..(k + 1) * GRID_VOXELS]
                .iter()
                .map(|&v| log_to_df(v))
                .collect();
            let g = |v| Grid::from_vec([COARSE_DIM; 3], v).expect("32³");
            if let Some(e) = l1_error(&g(flags), &g(gt), &g(pr)) {
                l1_sum += e as f64;
                l1_n += 1;
            }
        }
    }
    Ok((
        Some((loss_sum / batches as f64) as f32),
        (l1_n > 0).then(|| (l1_sum / l1_n as f64) as f32),
    ))
}

/// Evaluates a classifier (inference mode) on samples: mean cross-entropy and accuracy.
pub fn classifier_test(
    model: &Classifier,
    samples: &[Sample],
    batch: usize,
    device: &Device,
) -> Result<(Option<f32>, Option<f32>)> {
    if samples.is_empty() {
        return Ok((None, None));
    }
    let (mut loss_sum, mut correct, mut batches) = (0.0f64, 0usize, 0usize);
    for chunk in samples.chunks(batch.max(1)) {
        let refs: Vec<&Sample> = chunk.iter().collect();
        let b = load_batch(&refs, &vec![Augment::NONE; refs.len()], false)?;
        let (loss, logits) = classifier_loss(model, &b, device);
        loss_sum += loss.into_scalar::<f32>() as f64;
        batches += 1;
        let l = to_vec(logits)?;
        let nc = l.len() / b.n;
        for k in 0..b.n {
            if argmax(&l[k * nc..(k + 1) * nc]) == Some(b.classes[k]) {
                correct += 1;
            }
        }
    }
    Ok((
        Some((loss_sum / batches as f64) as f32),
        Some(correct as f32 / samples.len() as f32),
    ))
}

/// Trains (or resumes training) a 3D-EPN; returns the run's final state.
pub fn train_epn(run: &EpnRun) -> Result<RunState> {
    let manifest = load_manifest(&run.data)?;
    let kind = run.options.loss.context("the EPN needs a loss (--loss)")?;
    if run.width == 0 {
        bail!("--width must be positive");
    }
    let n_classes = manifest.classes.len();
    let config = EpnConfig {
        variant: run.variant,
        width: run.width,
        n_classes,
    };
    let mut options = run.options.clone();
    if run.variant.has_class_input() {
        let c = options.classifier.as_deref().context(
            "the epn-unet-class variant needs --classifier (an ONNX file or a classifier run directory)",
        )?;
        options.classifier = Some(abs_string(Path::new(c)));
    } else {
        options.classifier = None;
    }
    let fresh = fresh_state(Network::Epn(config), &manifest, &run.data, options);
    let (mut state, resumed) = open_run(&run.out, run.resume, fresh)?;
    let train = scan_samples(&manifest, &run.data, Split::Train);
    let test = scan_samples(&manifest, &run.data, Split::Test);
    check_files(&train)?;
    check_files(&test)?;

    let device = training_device();
    let idev = inference_device();
    let (train_probs, test_probs) = if run.variant.has_class_input() {
        let path = PathBuf::from(state.options.classifier.as_deref().expect("set above"));
        let (source, names) = ClassifierSource::load(&path, &idev)?;
        if source.n_classes() != n_classes {
            bail!(
                "the classifier has {} classes, the dataset {n_classes}",
                source.n_classes()
            );
        }
        if let Some(names) = names
            && names != manifest.classes
        {
            bail!(
                "the classifier's classes {names:?} differ from the dataset's {:?}",
                manifest.classes
            );
        }
        (
            Some(class_vectors(&source, &train, run.progress)?),
            Some(class_vectors(&source, &test, run.progress)?),
        )
    } else {
        (None, None)
    };

    Session::new(&run.out, resumed, run.max_minutes, run.progress).train(
        &mut state,
        &device,
        |d| config.init(d),
        (&train, true),
        |m, b, idx, d| {
            let probs = train_probs.as_ref().map(|p| gather_rows(p, n_classes, idx));
            Ok(epn_loss(m, b, probs.as_deref(), kind, d))
        },
        |m, batch| epn_test(m, &test, test_probs.as_deref(), kind, batch, &idev),
    )?;
    Ok(state)
}

/// Trains (or resumes training) the 3D classifier on partial scans and complete shapes
/// together; returns the run's final state.
pub fn train_classifier(run: &ClassifierRun) -> Result<RunState> {
    let manifest = load_manifest(&run.data)?;
    if run.width == 0 || run.embedding_dim == 0 {
        bail!("--width and --embedding must be positive");
    }
    let config = ClassifierConfig {
        width: run.width,
        embedding_dim: run.embedding_dim,
        n_classes: manifest.classes.len(),
    };
    let mut options = run.options.clone();
    options.loss = None;
    options.classifier = None;
    let fresh = fresh_state(Network::Classifier(config), &manifest, &run.data, options);
    let (mut state, resumed) = open_run(&run.out, run.resume, fresh)?;
    let mut train = scan_samples(&manifest, &run.data, Split::Train);
    train.extend(complete_samples(&manifest, &run.data, Split::Train));
    let test = scan_samples(&manifest, &run.data, Split::Test);
    check_files(&train)?;
    check_files(&test)?;

    let device = training_device();
    let idev = inference_device();
    Session::new(&run.out, resumed, run.max_minutes, run.progress).train(
        &mut state,
        &device,
        |d| config.init(d),
        (&train, false),
        |m, b, _, d| Ok(classifier_loss(m, b, d).0),
        |m, batch| classifier_test(m, &test, batch, &idev),
    )?;
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::checkpoint::load_epn;
    use crate::train::synthetic::write_synthetic_dataset;

    fn opts(epochs: usize) -> TrainOptions {
        TrainOptions {
            epochs,
            batch: 2,
            lr: 1e-3,
            lr_step: 1,
            seed: 5,
            max_shift: 2,
            max_scale: 0.0,
            loss: Some(LossKind::MaskedL1),
            classifier: None,
        }
    }

    fn run(data: &Path, out: PathBuf, epochs: usize) -> EpnRun {
        EpnRun {
            data: data.to_path_buf(),
            out,
            variant: EpnVariant::Unet,
            width: 2,
            options: opts(epochs),
            resume: false,
            max_minutes: None,
            progress: false,
        }
    }

    fn weights(dir: &Path) -> Vec<f32> {
        let (_, m) = load_epn(dir, &inference_device()).unwrap();
        let mut v = to_vec(m.enc2.conv.weight.val()).unwrap();
        v.extend(to_vec(m.dec3.bn.as_ref().unwrap().running_var.value()).unwrap());
        v
    }

    #[test]
    fn runs_are_deterministic_and_resume_exactly() {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("data");
        write_synthetic_dataset(&data, 4, [2, 1], 1).unwrap(); // 6 training scans: 3 batches

        let a = train_epn(&run(&data, tmp.path().join("a"), 2)).unwrap();
        assert_eq!(a.steps, 6);
        assert_eq!(a.history.len(), 2);
        assert!(a.finished());
        assert_eq!(a.history[1].lr, 5e-4);
        let b = train_epn(&run(&data, tmp.path().join("b"), 2)).unwrap();
        assert_eq!(a.step_losses, b.step_losses, "same seed, different losses");
        assert_eq!(
            weights(&tmp.path().join("a")),
            weights(&tmp.path().join("b"))
        );

        // Interrupted by the time budget after every batch, then resumed to the end.
        let c_dir = tmp.path().join("c");
        let mut r = run(&data, c_dir.clone(), 2);
        r.max_minutes = Some(1e-9);
        let s = train_epn(&r).unwrap();
        assert_eq!((s.next_epoch, s.next_batch, s.steps), (0, 1, 1));
        assert_eq!(RunState::load(&c_dir).unwrap(), s);
        r.resume = true;
        let mut sessions = 1;
        while !RunState::load(&c_dir).unwrap().finished() {
            train_epn(&r).unwrap();
            sessions += 1;
            assert!(sessions < 20);
        }
        let c = RunState::load(&c_dir).unwrap();
        assert!(sessions >= 4, "{sessions} sessions");
        assert_eq!(c.step_losses, a.step_losses);
        assert_eq!(
            c.history.iter().map(|h| h.train_loss).collect::<Vec<_>>(),
            a.history.iter().map(|h| h.train_loss).collect::<Vec<_>>()
        );
        assert_eq!(weights(&c_dir), weights(&tmp.path().join("a")));

        // Resume with more epochs continues; a different seed or variant is refused.
        let mut more = run(&data, tmp.path().join("a"), 3);
        more.resume = true;
        let m = train_epn(&more).unwrap();
        assert_eq!((m.history.len(), m.steps), (3, 9));
        let mut bad = more.clone();
        bad.options.seed = 6;
        assert!(
            train_epn(&bad)
                .unwrap_err()
                .to_string()
                .contains("options differ")
        );
        let mut bad = more.clone();
        bad.variant = EpnVariant::Plain;
        assert!(
            train_epn(&bad)
                .unwrap_err()
                .to_string()
                .contains("--resume")
        );
        // A fresh run never overwrites one.
        let e = train_epn(&run(&data, tmp.path().join("a"), 3))
            .unwrap_err()
            .to_string();
        assert!(e.contains("already holds a run"), "{e}");
        let mut missing = run(&data, tmp.path().join("nothing"), 1);
        missing.resume = true;
        assert!(
            train_epn(&missing)
                .unwrap_err()
                .to_string()
                .contains("holds no run")
        );
        // The class variant needs a classifier.
        let mut cls = run(&data, tmp.path().join("cls"), 1);
        cls.variant = EpnVariant::UnetClass;
        assert!(
            train_epn(&cls)
                .unwrap_err()
                .to_string()
                .contains("--classifier")
        );
    }

    #[test]
    fn losses_match_hand_computed_values() {
        let device = inference_device();
        let v = GRID_VOXELS;
        // One sample: target 0 everywhere, unknown mask on the first 10 voxels.
        let mut unknown = vec![0.0f32; v];
        unknown[..10].iter_mut().for_each(|u| *u = 1.0);
        let batch = Batch {
            n: 1,
            input: vec![0.0; INPUT_LEN],
            target: vec![0.0; v],
            unknown,
            classes: vec![0],
        };
        // Prediction: 2 on the masked voxels, 0.5 elsewhere.
        let mut p = vec![0.5f32; v];
        p[..10].iter_mut().for_each(|x| *x = 2.0);
        let pred = || tensor5(p.clone(), [1, 1, 32, 32, 32], &device);
        let masked: f32 = loss_of(pred(), &batch, LossKind::MaskedL1, &device).into_scalar();
        assert!((masked - 2.0).abs() < 1e-6, "{masked}");
        let smooth: f32 = loss_of(pred(), &batch, LossKind::SmoothL1, &device).into_scalar();
        // 10 voxels at d = 2 → 1.5; the rest at d = 0.5 → 0.125.
        let expect = (10.0 * 1.5 + (v - 10) as f64 * 0.125) / v as f64;
        assert!(
            (smooth as f64 - expect).abs() < 1e-5,
            "{smooth} vs {expect}"
        );
        assert_eq!(opts(1).lr_at(3), 1e-3 / 8.0);
        assert_eq!(
            TrainOptions {
                lr_step: 0,
                ..opts(1)
            }
            .lr_at(50),
            1e-3
        );
    }
}
