//! End-to-end speed benchmark of the completion pipeline (`shapecomplete bench`).
//!
//! Completes the bundled sample scans (the viewer's, [`crate::web::SAMPLES`]: one per
//! class family, generated deterministically from Test-range seeds of their own base)
//! round-robin with one [`Completer`], after a few warm-up runs, and reports the median,
//! 10th and 90th percentile of every stage and of the whole completion. Nothing here
//! measures quality: that is `shapecomplete eval`.
//!
//! `scripts/bench_profiles.sh` runs this command alternately with binaries of two
//! cargo profiles and prints the ratio of their medians (how the release profile was
//! chosen, see the README).

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::grid::Grid;
use crate::pipeline::{Completer, CompletionOptions, PartialScan, PipelineError, Stage};
use crate::web::{SAMPLES, generate_sample};

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchSpec {
    /// Measured completions (after the warm-up).
    pub runs: usize,
    /// Completions run first and not measured.
    pub warmup: usize,
    /// Resolution of the result: 32, 64 or 128.
    pub resolution: usize,
    /// Neighbours to retrieve.
    pub k: usize,
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self {
            runs: 30,
            warmup: 3,
            resolution: crate::conventions::LEVELS[2],
            k: 3,
        }
    }
}

/// Median and spread of one series, in milliseconds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub median_ms: f64,
    pub p10_ms: f64,
    pub p90_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

impl Summary {
    /// Summary of a non-empty series (`None` when empty).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        Some(Self {
            median_ms: quantile_sorted(&v, 0.5),
            p10_ms: quantile_sorted(&v, 0.1),
            p90_ms: quantile_sorted(&v, 0.9),
            min_ms: v[0],
            max_ms: v[v.len() - 1],
        })
    }
}

/// Linear-interpolated quantile `q` ∈ [0, 1] of a sorted, non-empty series (the
/// median of an even series is the mean of the two middle values).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// The result of [`run`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchReport {
    /// The cargo profile the binary was built with (from its target folder).
    pub profile: String,
    pub runs: usize,
    pub warmup: usize,
    pub resolution: usize,
    pub k: usize,
    /// Worker threads of the synthesis (rayon's global pool).
    pub threads: usize,
    /// Names of the sample scans, completed round-robin.
    pub samples: Vec<String>,
    /// Per stage, in pipeline order (stages that did not run at this resolution are
    /// left out).
    pub stages: Vec<(String, Summary)>,
    /// The whole `Completer::complete` call (wall clock, includes the work between
    /// stages).
    pub total: Summary,
}

impl BenchReport {
    /// A Markdown table of the report.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "profile `{}`, {} runs after {} warm-up, {}³, k = {}, {} threads, samples: {}\n\n\
             | stage | median ms | p10 | p90 |\n|---|---:|---:|---:|\n",
            self.profile,
            self.runs,
            self.warmup,
            self.resolution,
            self.k,
            self.threads,
            self.samples.join(", ")
        );
        for (name, t) in self
            .stages
            .iter()
            .map(|(n, t)| (n.as_str(), t))
            .chain([("total", &self.total)])
        {
            s.push_str(&format!(
                "| {name} | {:.1} | {:.1} | {:.1} |\n",
                t.median_ms, t.p10_ms, t.p90_ms
            ));
        }
        s
    }
}

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("--runs must be at least 1")]
    NoRuns,
    #[error("generating the sample scan {name}: {message}")]
    Sample { name: String, message: String },
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// The cargo profile this crate was built with: the name of the target sub-folder
/// (`release`, `debug`, or a custom profile's name), recorded by `build.rs`.
pub fn build_profile() -> &'static str {
    env!("SHAPECOMPLETE_BUILD_PROFILE")
}

/// The sample scans, generated (a few ms each).
pub fn sample_scans() -> Result<Vec<(String, Grid<f32>)>, BenchError> {
    SAMPLES
        .iter()
        .map(|s| {
            generate_sample(s)
                .map(|g| (s.name.to_string(), g))
                .map_err(|e| BenchError::Sample {
                    name: s.name.to_string(),
                    message: e.to_string(),
                })
        })
        .collect()
}

/// Runs `spec.warmup + spec.runs` completions round-robin over the samples; `tick` is
/// called after each.
pub fn run(
    completer: &Completer,
    spec: &BenchSpec,
    tick: &dyn Fn(),
) -> Result<BenchReport, BenchError> {
    if spec.runs == 0 {
        return Err(BenchError::NoRuns);
    }
    let opts = CompletionOptions {
        resolution: spec.resolution,
        k: spec.k,
        ..Default::default()
    };
    opts.validate()?;
    let samples = sample_scans()?;
    let scans: Vec<PartialScan> = samples
        .iter()
        .map(|(_, g)| PartialScan::new(g.clone(), None))
        .collect::<Result<_, _>>()?;
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); Stage::ALL.len()];
    let mut totals = Vec::with_capacity(spec.runs);
    for i in 0..spec.warmup + spec.runs {
        let scan = &scans[i % scans.len()];
        let start = Instant::now();
        let done = completer.complete(scan, &opts)?;
        let total = start.elapsed().as_secs_f64() * 1e3;
        if i >= spec.warmup {
            totals.push(total);
            for t in &done.timings {
                if let Some(j) = Stage::ALL.iter().position(|s| *s == t.stage) {
                    per_stage[j].push(t.millis);
                }
            }
        }
        tick();
    }
    let stages = Stage::ALL
        .iter()
        .zip(&per_stage)
        .filter_map(|(s, v)| Summary::of(v).map(|t| (s.name().to_string(), t)))
        .collect();
    Ok(BenchReport {
        profile: build_profile().to_string(),
        runs: spec.runs,
        warmup: spec.warmup,
        resolution: spec.resolution,
        k: spec.k,
        threads: rayon::current_num_threads(),
        samples: samples.into_iter().map(|(n, _)| n).collect(),
        stages,
        total: Summary::of(&totals).expect("runs >= 1"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&v, 0.5), 2.5);
        assert_eq!(quantile_sorted(&v, 0.0), 1.0);
        assert_eq!(quantile_sorted(&v, 1.0), 4.0);
        assert!((quantile_sorted(&v, 0.1) - 1.3).abs() < 1e-12);
        let s = Summary::of(&[5.0, 1.0, 3.0]).unwrap();
        assert_eq!((s.median_ms, s.min_ms, s.max_ms), (3.0, 1.0, 5.0));
        assert!(Summary::of(&[]).is_none());
    }

    #[test]
    fn runs_the_samples_and_summarises_every_stage() {
        use crate::model::{ClassifierModel, EpnModel};
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
        let completer = Completer::from_parts(
            ClassifierModel::load(dir.join(crate::pipeline::CLASSIFIER_FILE)).unwrap(),
            EpnModel::load(dir.join(crate::pipeline::EPN_FILE)).unwrap(),
            None,
        )
        .unwrap();
        let spec = BenchSpec {
            runs: 2,
            warmup: 1,
            resolution: 32,
            k: 3,
        };
        let ticks = std::sync::atomic::AtomicUsize::new(0);
        let r = run(&completer, &spec, &|| {
            ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(ticks.into_inner(), 3);
        assert_eq!(r.samples.len(), SAMPLES.len());
        // At 32³ without a database: no retrieval, no synthesis.
        let names: Vec<&str> = r.stages.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["classify", "predict", "mesh"]);
        for (_, t) in &r.stages {
            assert!(t.min_ms > 0.0 && t.min_ms <= t.median_ms && t.median_ms <= t.max_ms);
        }
        let stage_sum: f64 = r.stages.iter().map(|(_, t)| t.min_ms).sum();
        assert!(r.total.max_ms >= stage_sum, "{r:?}");
        assert!(r.to_markdown().contains("| total |"));
        let no_runs = BenchSpec {
            runs: 0,
            ..spec.clone()
        };
        assert!(matches!(
            run(&completer, &no_runs, &|| {}),
            Err(BenchError::NoRuns)
        ));
        let bad = BenchSpec {
            resolution: 48,
            ..spec
        };
        assert!(matches!(
            run(&completer, &bad, &|| {}),
            Err(BenchError::Pipeline(_))
        ));
    }

    #[test]
    fn profile_is_recorded() {
        let p = build_profile();
        assert!(!p.is_empty() && !p.contains('/'), "{p:?}");
    }
}
