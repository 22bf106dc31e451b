//! `shapecomplete-train bench-train`: the trainer's throughput, for comparing it with
//! other frameworks on the same network (`scripts/train_speed.sh`, docs/trainer-speed.md).
//!
//! A network of the committed model's kind (the EPN: `epn-unet-class`, smooth-ℓ1; or the
//! classifier: cross-entropy) at a given width, on the training device, trained with Adam
//! for `warmup` untimed and `steps` timed steps of [`train_step`], the training loops' own
//! step, on random batches of the real shapes (`[B, 2, 32³]` input, `[B, 8]` class
//! probabilities, `[B, 1, 32³]` target): two batches made up front and alternated, so
//! that no data loading is timed. The result is the median samples/s and the median of
//! each phase (forward, backward, optimizer), optionally on a rayon pool of its own size.

use std::time::Duration;

use anyhow::{Context, Result, bail};
use burn::module::{ModuleVisitor, Param};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::checkpoint::{LossKind, load_optimizer};
use super::data::Batch;
use super::models::{ClassifierConfig, EpnConfig, EpnVariant, with_backend_rng};
use super::training::{StepTimes, classifier_loss, epn_loss, train_step, training_device};
use crate::conventions::{CLASSES, TRUNCATION, df_to_log};
use crate::model::{GRID_VOXELS, INPUT_LEN};
use crate::rng::Rng;

/// Learning rate of the timed steps (the trainer's default).
const LR: f64 = 1e-3;
/// The classifier's embedding length (`train-classifier`'s default).
const EMBEDDING_DIM: usize = 128;

/// Which network `bench-train` times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchNetwork {
    /// The EPN, variant `epn-unet-class`, smooth-ℓ1 loss (the committed `epn.onnx`'s).
    Epn,
    /// The classifier, cross-entropy loss.
    Classifier,
}

/// What to time.
#[derive(Debug, Clone)]
pub struct TrainBenchSpec {
    /// The network.
    pub network: BenchNetwork,
    /// Base channel width.
    pub width: usize,
    /// Batch size (at least 2: batch norm).
    pub batch: usize,
    /// Untimed steps first.
    pub warmup: usize,
    /// Timed steps.
    pub steps: usize,
    /// Worker threads (a rayon pool of this size); `None`: rayon's global pool
    /// (`RAYON_NUM_THREADS`, else one per core).
    pub threads: Option<usize>,
    /// Seed of the weights and the random batches.
    pub seed: u64,
}

/// One timed step's phases, in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMs {
    /// The loss (forward pass, read back).
    pub forward: f64,
    /// The backward pass.
    pub backward: f64,
    /// Adam's update.
    pub optimizer: f64,
    /// The whole step.
    pub total: f64,
}

/// `bench-train`'s result (the JSON that `scripts/train_speed.py` writes too).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainBenchReport {
    /// The framework and backend.
    pub framework: String,
    /// `epn` or `classifier`.
    pub network: BenchNetwork,
    /// The EPN's variant (`None` for the classifier).
    pub variant: Option<EpnVariant>,
    /// The loss.
    pub loss: String,
    /// Base channel width.
    pub width: usize,
    /// Batch size.
    pub batch: usize,
    /// Untimed steps.
    pub warmup: usize,
    /// Timed steps.
    pub steps: usize,
    /// Worker threads.
    pub threads: usize,
    /// Trainable parameters (without the batch norms' running statistics).
    pub parameters: usize,
    /// Median over the timed steps of batch / step time.
    pub median_samples_per_second: f64,
    /// Median step time.
    pub median_step_ms: f64,
    /// Median forward time.
    pub median_forward_ms: f64,
    /// Median backward time.
    pub median_backward_ms: f64,
    /// Median optimizer time.
    pub median_optimizer_ms: f64,
    /// Every timed step.
    pub steps_ms: Vec<StepMs>,
}

impl TrainBenchReport {
    /// One line for people.
    pub fn summary(&self) -> String {
        format!(
            "{} {} width {} batch {}, {} threads, {} parameters: {:.1} samples/s \
             (step {:.0} ms: forward {:.0}, backward {:.0}, optimizer {:.0}; median of {} steps)",
            self.framework,
            self.variant.map_or("classifier", |v| v.name()),
            self.width,
            self.batch,
            self.threads,
            self.parameters,
            self.median_samples_per_second,
            self.median_step_ms,
            self.median_forward_ms,
            self.median_backward_ms,
            self.median_optimizer_ms,
            self.steps
        )
    }
}

/// Runs the benchmark (on a rayon pool of `spec.threads` workers when given).
pub fn bench_train(spec: &TrainBenchSpec) -> Result<TrainBenchReport> {
    if spec.width == 0 {
        bail!("--width must be positive");
    }
    if spec.batch < 2 {
        bail!("--batch must be at least 2 (batch norm)");
    }
    if spec.steps == 0 {
        bail!("--steps must be at least 1");
    }
    match spec.threads {
        Some(0) => bail!("--threads must be at least 1"),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .context("starting the thread pool")?
            .install(|| run(spec)),
        None => run(spec),
    }
}

fn run(spec: &TrainBenchSpec) -> Result<TrainBenchReport> {
    let device = training_device();
    let n_classes = CLASSES.len();
    let batches = [0, 1].map(|k| random_batch(spec.batch, n_classes, spec.seed, k));
    let seeded = |seed: u64| {
        device.seed(seed);
        &device
    };
    let (variant, loss, times, parameters) = match spec.network {
        BenchNetwork::Epn => {
            let config = EpnConfig {
                variant: EpnVariant::UnetClass,
                width: spec.width,
                n_classes,
            };
            let model = with_backend_rng(|| config.init(seeded(spec.seed)));
            let parameters = trainable_parameters(&model);
            let times = time_steps(model, spec, |m, i| {
                let (b, probs) = &batches[i % 2];
                epn_loss(m, b, Some(probs), LossKind::SmoothL1, &device)
            })?;
            (Some(config.variant), "smooth-l1", times, parameters)
        }
        BenchNetwork::Classifier => {
            let config = ClassifierConfig {
                width: spec.width,
                embedding_dim: EMBEDDING_DIM,
                n_classes,
            };
            let model = with_backend_rng(|| config.init(seeded(spec.seed)));
            let parameters = trainable_parameters(&model);
            let times = time_steps(model, spec, |m, i| {
                classifier_loss(m, &batches[i % 2].0, &device).0
            })?;
            (None, "cross-entropy", times, parameters)
        }
    };
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let steps_ms: Vec<StepMs> = times
        .iter()
        .map(|t| StepMs {
            forward: ms(t.forward),
            backward: ms(t.backward),
            optimizer: ms(t.optimizer),
            total: ms(t.forward + t.backward + t.optimizer),
        })
        .collect();
    let median_of = |f: fn(&StepMs) -> f64| median(steps_ms.iter().map(f).collect());
    Ok(TrainBenchReport {
        framework: "burn 0.22.1 flex".into(),
        network: spec.network,
        variant,
        loss: loss.into(),
        width: spec.width,
        batch: spec.batch,
        warmup: spec.warmup,
        steps: spec.steps,
        threads: rayon::current_num_threads(),
        parameters,
        median_samples_per_second: median(
            steps_ms
                .iter()
                .map(|s| spec.batch as f64 / (s.total / 1e3))
                .collect(),
        ),
        median_step_ms: median_of(|s| s.total),
        median_forward_ms: median_of(|s| s.forward),
        median_backward_ms: median_of(|s| s.backward),
        median_optimizer_ms: median_of(|s| s.optimizer),
        steps_ms,
    })
}

/// The trainable parameters of `model`: the optimizer's targets, without the batch
/// norms' running statistics that burn's `num_params` counts too (PyTorch's
/// `parameters()` leaves them out, being buffers).
fn trainable_parameters<M: Module>(model: &M) -> usize {
    struct Count(usize);
    impl ModuleVisitor for Count {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let t = param.val();
            if t.is_require_grad() {
                self.0 += t.shape().num_elements();
            }
        }
    }
    let mut count = Count(0);
    model.visit(&mut count);
    count.0
}

/// `spec.warmup + spec.steps` steps of `loss` (called with the step's index); the timed
/// steps' phases.
fn time_steps<M: Module>(
    mut model: M,
    spec: &TrainBenchSpec,
    loss: impl Fn(&M, usize) -> Tensor<1>,
) -> Result<Vec<StepTimes>> {
    let mut optim = load_optimizer(None)?;
    let mut times = Vec::with_capacity(spec.steps);
    for i in 0..spec.warmup + spec.steps {
        let (stepped, _, t) = train_step(model, &mut optim, LR, |m| Ok(loss(m, i)))
            .with_context(|| format!("step {i}"))?;
        model = stepped;
        if i >= spec.warmup {
            times.push(t);
        }
    }
    Ok(times)
}

/// A random batch like the trainer's: per voxel `min(|sdf|, 3)` and a ±1 known flag,
/// a target `ln(df + 1)` of a df in `[0, 3]`, random classes; with class probabilities
/// that sum to 1 (`n × n_classes`).
fn random_batch(n: usize, n_classes: usize, seed: u64, key: u64) -> (Batch, Vec<f32>) {
    let mut rng = Rng::derive(seed, &[0x4245_4E43, key]);
    let mut input = Vec::with_capacity(n * INPUT_LEN);
    let mut unknown = Vec::with_capacity(n * GRID_VOXELS);
    for _ in 0..n {
        input.extend((0..GRID_VOXELS).map(|_| rng.range(0.0, TRUNCATION)));
        for _ in 0..GRID_VOXELS {
            let known = rng.chance(0.5);
            input.push(if known { 1.0 } else { -1.0 });
            unknown.push(if known { 0.0 } else { 1.0 });
        }
    }
    let target = (0..n * GRID_VOXELS)
        .map(|_| df_to_log(rng.range(0.0, TRUNCATION)))
        .collect();
    let classes = (0..n)
        .map(|_| rng.int(0, n_classes as i64 - 1) as usize)
        .collect();
    let mut probs = Vec::with_capacity(n * n_classes);
    for _ in 0..n {
        let row: Vec<f32> = (0..n_classes).map(|_| rng.normal().exp()).collect();
        let sum: f32 = row.iter().sum();
        probs.extend(row.iter().map(|p| p / sum));
    }
    let batch = Batch {
        n,
        input,
        target,
        unknown,
        classes,
    };
    (batch, probs)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tiny_bench_reports_positive_throughput_and_its_shape() {
        for network in [BenchNetwork::Epn, BenchNetwork::Classifier] {
            let spec = TrainBenchSpec {
                network,
                width: 2,
                batch: 2,
                warmup: 1,
                steps: 2,
                threads: Some(1),
                seed: 3,
            };
            let r = bench_train(&spec).unwrap();
            assert_eq!(r.threads, 1);
            assert_eq!((r.steps, r.steps_ms.len()), (2, 2));
            assert!(r.median_samples_per_second > 0.0, "{r:?}");
            let t = r.steps_ms[0];
            assert!((t.total - (t.forward + t.backward + t.optimizer)).abs() < 1e-9);
            assert!(t.forward > 0.0 && t.backward > 0.0);
            assert_eq!(r.variant.is_some(), network == BenchNetwork::Epn);
        }
        // Width 2 EPN: the parameter count of the layer table (docs in models.rs).
        let epn = bench_train(&TrainBenchSpec {
            network: BenchNetwork::Epn,
            width: 2,
            batch: 2,
            warmup: 0,
            steps: 1,
            threads: None,
            seed: 1,
        })
        .unwrap();
        assert_eq!(epn.parameters, epn_parameters(2, CLASSES.len()));
        for bad in [
            (0, 2, 1, Some(1)),
            (2, 1, 1, None),
            (2, 2, 0, None),
            (2, 2, 1, Some(0)),
        ] {
            let spec = TrainBenchSpec {
                network: BenchNetwork::Epn,
                width: bad.0,
                batch: bad.1,
                warmup: 0,
                steps: bad.2,
                threads: bad.3,
                seed: 1,
            };
            assert!(bench_train(&spec).unwrap_err().to_string().contains("--"));
        }
    }

    /// Parameters of `epn-unet-class` at width `w`, counted by hand from the layer table:
    /// conv `cin·cout·4³ + cout`, batch norm `2·c`, linear `i·o + o`.
    fn epn_parameters(w: usize, nc: usize) -> usize {
        let conv = |i: usize, o: usize| i * o * 64 + o;
        let bn = |c: usize| 2 * c;
        let lin = |i: usize, o: usize| i * o + o;
        conv(2, w)
            + conv(w, 2 * w)
            + bn(2 * w)
            + conv(2 * w, 4 * w)
            + bn(4 * w)
            + conv(4 * w, 8 * w)
            + bn(8 * w)
            + lin(8 * w + nc, 8 * w)
            + lin(8 * w, 8 * w)
            + conv(16 * w, 4 * w)
            + bn(4 * w)
            + conv(8 * w, 2 * w)
            + bn(2 * w)
            + conv(4 * w, w)
            + bn(w)
            + conv(2 * w, 1)
    }
}
