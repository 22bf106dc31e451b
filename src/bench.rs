//! End-to-end speed benchmark of the completion pipeline (`shapecomplete bench`).
//!
//! Completes the bundled sample scans (the viewer's, [`crate::web::SAMPLES`]: one per
//! class family, generated deterministically from Test-range seeds of their own base)
//! round-robin with one [`Completer`], after a few warm-up runs, and reports the median,
//! 10th and 90th percentile of every stage and of the whole completion. With
//! `frames > 0` the input is depth frames of the same shapes on a floor instead
//! ([`sample_frames`]), and the capture stage ([`crate::capture`]) is timed too: as a
//! whole, its estimation part, its fusion per frame at each level, the floor's
//! readings dropped from the frames (`capture_floor_drop`) and the volumes turned
//! into the scan's grids with the weak-observation filter (`capture_finish`). With
//! `simplify` budgets, the simplification of each completion's final mesh to each
//! budget ([`crate::mesh::simplify::simplify`], what `max_triangles` runs in the
//! `optimize` stage) is timed after the completion, with its share of the whole
//! completion's median. Nothing here measures quality: that is `shapecomplete eval`.
//!
//! `scripts/bench_profiles.sh` runs this command alternately with binaries of two
//! cargo profiles and prints the ratio of their medians (how the release profile was
//! chosen, see the README).

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::grid::Grid;
use crate::mesh::simplify::{Simplification, simplify};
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
    /// 0: complete the sample TSDFs. N > 0: complete from N depth frames (640×480,
    /// Kinect intrinsics) of each sample's shape standing on a floor, no box: the
    /// capture stage (floor, box estimation, fusion at 32³, 64³ and 128³) is timed as
    /// part of every completion.
    pub frames: usize,
    /// Triangle budgets: each measured completion's final mesh is also simplified to
    /// each (default error bound) and timed (see the module docs).
    pub simplify: Vec<usize>,
    /// Every sample turned by this yaw about the up axis first (degrees; 0: the
    /// samples at their canonical heading): a TSDF sample is turned by
    /// [`crate::heading::rotate_tsdf_yaw`], a framed sample's shape before it is
    /// rendered. An arbitrary yaw shows the heading stage's cost where its grids turn
    /// by resampling, a multiple of 90° where they turn by a permutation.
    pub yaw_degrees: f32,
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self {
            runs: 30,
            warmup: 3,
            resolution: crate::conventions::LEVELS[2],
            k: 3,
            frames: 0,
            simplify: Vec::new(),
            yaw_degrees: 0.0,
        }
    }
}

/// Median and spread of one series, in milliseconds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub median_ms: f64,
    pub p10_ms: f64,
    pub p90_ms: f64,
    #[serde(default)]
    pub p99_ms: f64,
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
            p99_ms: quantile_sorted(&v, 0.99),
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
    /// Depth frames per completion (0: TSDF input).
    #[serde(default)]
    pub frames: usize,
    /// Worker threads of the synthesis (rayon's global pool).
    pub threads: usize,
    /// The completer's heading stage: `canonical`, or `estimate` with its search.
    #[serde(default)]
    pub heading: String,
    /// The yaw every sample was turned by first ([`BenchSpec::yaw_degrees`]).
    #[serde(default)]
    pub yaw_degrees: f32,
    /// Names of the sample scans, completed round-robin.
    pub samples: Vec<String>,
    /// Per stage, in pipeline order (stages that did not run at this resolution are
    /// left out).
    pub stages: Vec<(String, Summary)>,
    /// The whole `Completer::complete` call (wall clock, includes the work between
    /// stages).
    pub total: Summary,
    /// Per budget of [`BenchSpec::simplify`], the simplification of the final mesh.
    #[serde(default)]
    pub simplify: Vec<SimplifyBench>,
}

/// The simplification of the completions' meshes to one budget.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SimplifyBench {
    /// The budget.
    pub max_triangles: usize,
    /// Its time.
    pub time: Summary,
    /// Median simplification time over median whole completion time.
    pub share_of_total: f64,
    /// Median triangles of the final mesh before.
    pub median_triangles_before: f64,
    /// Median triangles after.
    pub median_triangles_after: f64,
    /// Median error, relative to the mesh's extent.
    pub median_error: f64,
    /// Completions whose mesh fit the budget (the others stopped at the error bound).
    pub reached: usize,
}

impl BenchReport {
    /// A Markdown table of the report.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "profile `{}`, {} runs after {} warm-up, {}³, k = {}, {}, {} threads, heading {}, \
             samples turned by {}°: {}\n\n\
             | stage | median ms | p10 | p90 | p99 |\n|---|---:|---:|---:|---:|\n",
            self.profile,
            self.runs,
            self.warmup,
            self.resolution,
            self.k,
            if self.frames == 0 {
                "TSDF input".to_string()
            } else {
                format!("{} depth frames 640×480 in", self.frames)
            },
            self.threads,
            self.heading,
            self.yaw_degrees,
            self.samples.join(", ")
        );
        for (name, t) in self
            .stages
            .iter()
            .map(|(n, t)| (n.as_str(), t))
            .chain([("total", &self.total)])
        {
            s.push_str(&format!(
                "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
                t.median_ms, t.p10_ms, t.p90_ms, t.p99_ms
            ));
        }
        if !self.simplify.is_empty() {
            s.push_str(
                "\n| simplify to | median ms | p10 | p90 | of total | triangles before → \
                 after (p50) | error p50 | reached |\n|---:|---:|---:|---:|---:|---|---:|---:|\n",
            );
            for b in &self.simplify {
                s.push_str(&format!(
                    "| {} | {:.1} | {:.1} | {:.1} | {:.1}% | {:.0} → {:.0} | {:.4} | {}/{} |\n",
                    b.max_triangles,
                    b.time.median_ms,
                    b.time.p10_ms,
                    b.time.p90_ms,
                    100.0 * b.share_of_total,
                    b.median_triangles_before,
                    b.median_triangles_after,
                    b.median_error,
                    b.reached,
                    self.runs
                ));
            }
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
    #[error("capture: {0}")]
    Capture(#[from] crate::capture::CaptureError),
    #[error("--frames must be at most {max}, got {got}")]
    TooManyFrames { max: usize, got: usize },
    #[error("--simplify: {0}")]
    Simplify(#[from] crate::mesh::simplify::SimplifyError),
}

/// Largest `frames` of a [`BenchSpec`].
pub const MAX_BENCH_FRAMES: usize = 16;

/// Depth frames (640×480, Kinect intrinsics, millimetres) of a sample's shape, its
/// object cube mapped to [−0.5, 0.5]³ m, standing on a 5 m floor, from `n` cameras on a
/// circle 1.6 m away and 0.8 m above the centre.
pub fn sample_frames(
    sample: &crate::web::Sample,
    n: usize,
    yaw_degrees: f32,
) -> Result<
    (
        crate::capture::CaptureSpec,
        Vec<crate::capture::CaptureFrame>,
    ),
    BenchError,
> {
    use crate::capture::{CaptureFrame, CaptureSpec, Depth};
    use crate::scan::{DepthRenderer, Intrinsics, Pose};
    let fail = |e: &dyn std::fmt::Display| BenchError::Sample {
        name: sample.name.to_string(),
        message: e.to_string(),
    };
    let mut mesh =
        crate::shapes::generate(sample.class, sample.shape_seed()).map_err(|e| fail(&e))?;
    mesh.rotate_yaw(yaw_degrees.to_radians());
    mesh.transform(|p| {
        [
            (p[0] - 16.0) / 32.0,
            (p[1] - 16.0) / 32.0,
            (p[2] - 16.0) / 32.0,
        ]
    });
    let y = mesh.bounds().map_or(-0.4, |(lo, _)| lo[1]);
    let q = [
        mesh.push_vertex([-2.5, y, -2.5]),
        mesh.push_vertex([2.5, y, -2.5]),
        mesh.push_vertex([2.5, y, 2.5]),
        mesh.push_vertex([-2.5, y, 2.5]),
    ];
    mesh.push_triangle(q[0], q[1], q[2]);
    mesh.push_triangle(q[0], q[2], q[3]);
    let r = DepthRenderer::new(&mesh).map_err(|e| fail(&e))?;
    let intr = Intrinsics::kinect();
    let frames = (0..n)
        .map(|i| {
            let a = 0.4 + i as f32 * 0.8;
            let pose = Pose::look_at(
                [1.6 * a.sin(), 0.8, 1.6 * a.cos()],
                [0.0; 3],
                [0.0, 1.0, 0.0],
            )
            .map_err(|e| fail(&e))?;
            let f = r.render(&intr, &pose, 1000.0, 6.0).map_err(|e| fail(&e))?;
            Ok(CaptureFrame {
                depth: Depth::Raw(f.depth),
                pose,
                color: None,
            })
        })
        .collect::<Result<Vec<_>, BenchError>>()?;
    let spec = CaptureSpec {
        depth_max: 6.0,
        ..CaptureSpec::new(intr)
    };
    Ok((spec, frames))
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

/// The completer's heading stage in words: `canonical`, or `estimate (B bins from
/// the face direction|from 0, R refinement steps)`.
pub fn describe_heading(completer: &Completer) -> String {
    match completer.heading() {
        (crate::heading::HeadingMode::Canonical, _) => "canonical".to_string(),
        (mode, s) => format!(
            "{} ({} bins from {}, {} refinement steps{})",
            mode.name(),
            s.bins,
            if s.align { "the face direction" } else { "0" },
            s.refine,
            if s.epn_top > 0 {
                format!(", {} re-ranked by the EPN", s.epn_top)
            } else {
                String::new()
            }
        ),
    }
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
    let budgets = spec
        .simplify
        .iter()
        .map(|&n| Simplification::cap(n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| BenchError::Simplify(e.into()))?;
    // Per budget: milliseconds, triangles before, after, error, reached (0/1).
    let mut simplified: Vec<[Vec<f64>; 5]> = budgets.iter().map(|_| Default::default()).collect();
    if spec.frames > MAX_BENCH_FRAMES {
        return Err(BenchError::TooManyFrames {
            max: MAX_BENCH_FRAMES,
            got: spec.frames,
        });
    }
    let samples = sample_scans()?;
    let scans: Vec<PartialScan> = samples
        .iter()
        .map(|(_, g)| {
            let g = match spec.yaw_degrees {
                0.0 => g.clone(),
                yaw => crate::heading::rotate_tsdf_yaw(g, yaw.to_radians()),
            };
            PartialScan::new(g, None).map_err(PipelineError::from)
        })
        .collect::<Result<_, _>>()?;
    let framed = if spec.frames > 0 {
        SAMPLES
            .iter()
            .map(|s| sample_frames(s, spec.frames, spec.yaw_degrees))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    // Capture series: the whole stage, its estimation part, and per frame each level.
    const CAPTURE_SERIES: [&str; 7] = [
        "capture",
        "capture_estimate",
        "fuse_32_per_frame",
        "fuse_64_per_frame",
        "fuse_128_per_frame",
        "capture_floor_drop",
        "capture_finish",
    ];
    let mut capture_series: Vec<Vec<f64>> = vec![Vec::new(); CAPTURE_SERIES.len()];
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); Stage::ALL.len()];
    let mut totals = Vec::with_capacity(spec.runs);
    for i in 0..spec.warmup + spec.runs {
        let start = Instant::now();
        let captured = match framed.get(i % framed.len().max(1)) {
            Some((cs, frames)) => Some(crate::capture::capture(cs, frames, None)?),
            None => None,
        };
        let scan = match &captured {
            Some(c) => &c.scan,
            None => &scans[i % scans.len()],
        };
        let done = completer.complete(scan, &opts)?;
        let total = start.elapsed().as_secs_f64() * 1e3;
        if i >= spec.warmup {
            if let Some(c) = &captured {
                let t = &c.timings;
                capture_series[0].push(t.total);
                capture_series[1].push(t.estimate);
                capture_series[5].push(t.floor_drop);
                capture_series[6].push(t.finish);
                for (level, ms) in &t.fuse {
                    if let Some(j) = [32, 64, 128].iter().position(|l| l == level) {
                        capture_series[2 + j].push(ms / spec.frames as f64);
                    }
                }
            }
            totals.push(total);
            for (b, series) in budgets.iter().zip(&mut simplified) {
                let t0 = Instant::now();
                let (_, r) = simplify(&done.mesh, b)?;
                series[0].push(t0.elapsed().as_secs_f64() * 1e3);
                series[1].push(r.triangles_before as f64);
                series[2].push(r.triangles_after as f64);
                series[3].push(f64::from(r.error));
                series[4].push(if r.reached { 1.0 } else { 0.0 });
            }
            for t in &done.timings {
                if let Some(j) = Stage::ALL.iter().position(|s| *s == t.stage) {
                    per_stage[j].push(t.millis);
                }
            }
        }
        tick();
    }
    let stages = CAPTURE_SERIES
        .iter()
        .copied()
        .zip(&capture_series)
        .chain(Stage::ALL.iter().map(|s| s.name()).zip(&per_stage))
        .filter_map(|(s, v)| Summary::of(v).map(|t| (s.to_string(), t)))
        .collect();
    let total = Summary::of(&totals).expect("runs >= 1");
    Ok(BenchReport {
        profile: build_profile().to_string(),
        runs: spec.runs,
        warmup: spec.warmup,
        resolution: spec.resolution,
        k: spec.k,
        frames: spec.frames,
        threads: rayon::current_num_threads(),
        heading: describe_heading(completer),
        yaw_degrees: spec.yaw_degrees,
        samples: samples.into_iter().map(|(n, _)| n).collect(),
        stages,
        simplify: budgets
            .iter()
            .zip(&simplified)
            .filter_map(|(b, [ms, before, after, error, reached])| {
                let time = Summary::of(ms)?;
                let med = |v: &[f64]| Summary::of(v).map_or(f64::NAN, |s| s.median_ms);
                Some(SimplifyBench {
                    max_triangles: b.max_triangles,
                    share_of_total: time.median_ms / total.median_ms,
                    time,
                    median_triangles_before: med(before),
                    median_triangles_after: med(after),
                    median_error: med(error),
                    reached: reached.iter().filter(|&&r| r > 0.0).count(),
                })
            })
            .collect(),
        total,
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
            frames: 0,
            simplify: vec![150],
            yaw_degrees: 0.0,
        };
        let ticks = std::sync::atomic::AtomicUsize::new(0);
        let r = run(&completer, &spec, &|| {
            ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(ticks.into_inner(), 3);
        assert_eq!(r.samples.len(), SAMPLES.len());
        // At 32³ without a database: no retrieval, no synthesis.
        // The heading stage is on by default.
        assert!(r.heading.starts_with("estimate ("), "{}", r.heading);
        let names: Vec<&str> = r.stages.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "heading",
                "classify",
                "predict",
                "heading_restore",
                "mesh",
                "optimize"
            ]
        );
        let [b] = r.simplify.as_slice() else {
            panic!("{:?}", r.simplify)
        };
        assert_eq!(b.max_triangles, 150);
        assert!(
            b.median_triangles_before > 150.0 && b.time.min_ms > 0.0,
            "{b:?}"
        );
        assert!(b.median_triangles_after <= 150.0 || b.reached < 2, "{b:?}");
        assert!(r.to_markdown().contains("| simplify to |"));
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
            ..spec.clone()
        };
        assert!(matches!(
            run(&completer, &bad, &|| {}),
            Err(BenchError::Pipeline(_))
        ));
        // Turned samples: the heading stage turns them back by resampling.
        let turned = BenchSpec {
            runs: 1,
            warmup: 0,
            yaw_degrees: 30.0,
            ..spec.clone()
        };
        let r = run(&completer, &turned, &|| {}).unwrap();
        assert_eq!(r.yaw_degrees, 30.0);
        assert!(r.to_markdown().contains("samples turned by 30°"));
        // From depth frames: the capture stage is timed per level, with its floor drop
        // and its finish.
        let framed = BenchSpec {
            runs: 1,
            warmup: 0,
            frames: 1,
            ..spec
        };
        let r = run(&completer, &framed, &|| {}).unwrap();
        let names: Vec<&str> = r.stages.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "capture",
                "capture_estimate",
                "fuse_32_per_frame",
                "fuse_64_per_frame",
                "fuse_128_per_frame",
                "capture_floor_drop",
                "capture_finish",
                "heading",
                "classify",
                "predict",
                "heading_restore",
                "mesh",
                "optimize"
            ]
        );
        assert!(r.to_markdown().contains("1 depth frames 640×480 in"));
    }

    #[test]
    fn profile_is_recorded() {
        let p = build_profile();
        assert!(!p.is_empty() && !p.contains('/'), "{p:?}");
    }
}
