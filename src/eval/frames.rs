//! `eval --frames`: the API path evaluated. For each test shape of a dataset, its own
//! mesh is made again ([`crate::datagen::regenerate`]), placed in a metric world (the
//! object cube of [`crate::scan::ScanOptions`], 1 m side, y up) and rendered into depth
//! frames by the project's renderer ([`crate::scan::virtual_scan`]: its trajectory,
//! Kinect-like intrinsics scaled to the asked size, Kinect noise, a floor) in each
//! [`CaptureStyle`] ([`crate::capture_sim::render`], as the capture-stage training
//! pairs are made); the frames go through the capture stage the server uses
//! ([`crate::capture::capture`]: floor, box, fusion at 32³/64³/128³) and the one flow
//! ([`crate::pipeline::flow::run`]), and the answer comes back in world units.
//!
//! Scored in world units against the true mesh, with `D` the diagonal of the object's
//! bounding box, per style × method × class (and `all`):
//!
//! * `f_1pct`, `f_2pct`: F-score at τ = 1 % and 2 % of `D` (precision: samples of the
//!   answer within τ of the truth; recall: samples of the truth within τ of the answer);
//! * `precision_1pct`, `recall_1pct`: the two halves of `f_1pct`, to tell an answer
//!   that adds surface the truth lacks (precision) from one that misses the truth's
//!   (recall);
//! * `chamfer`: symmetric chamfer distance in world units, distances capped at
//!   [`CAP_OF_DIAGONAL`] × `D`;
//! * `observed_within_1pct`: share of the observed points (the input points below)
//!   within 1 % of `D` of the answer;
//! * `ray_violation`: share of the answer's samples in front of a depth reading by the
//!   ray test ([`crate::quality::points::ray_violation`], tolerance 1 % of `D`; pixels
//!   without a reading count as free only where the capture stage carved them).
//!
//! Per style ([`StyleSummary`]) the share of captures whose most probable class is the
//! shape's, and of those whose empty pixels the capture stage took for free space
//! (the styles that name no policy send the default, `auto`).
//!
//! The methods ([`FRAME_METHODS`]): `input-points`, the raw input (every depth reading
//! back-projected, inside the box the capture used (given, or estimated) and not on the
//! floor the capture removed), scored the same way as a baseline (its
//! `observed_within_1pct` is 1 by construction); `epn-unet-class`, the coarse 32³ answer
//! meshed ([`CompletionOptions::include_coarse`]); `final`, the answer's mesh.
//!
//! Samples: [`crate::quality::SAMPLES`] per surface or point set (the input points
//! evenly strided; their recall looks at all of them).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{check_database, check_virtual_scans, median, round_robin, write_table};
use crate::capture::EmptyMode;
use crate::capture_sim::{BoxChoice, Conditions, SimulatedCapture};
use crate::conventions::COARSE_DIM;
use crate::datagen::{name_hash, regenerate};
use crate::dataset::{Manifest, Split, resolve};
use crate::grid::io::read_grid;
use crate::mesh::Mesh;
use crate::metrics::MeanByClass;
use crate::pipeline::flow::{self, FlowInput, FlowOptions};
use crate::pipeline::{Completer, CompletionOptions};
use crate::quality::points::{
    DepthView, PointIndex, chamfer, fscore, ray_violation, share_within, subsample,
};
use crate::quality::{SAMPLES, SurfaceIndex, sample_surface, spurious_components};
use crate::scan::{Intrinsics, NoiseModel, ScanOptions};
use crate::sources::library::MeshLibrary;

/// The distances of the chamfer are capped at this share of the diagonal.
pub const CAP_OF_DIAGONAL: f32 = 0.05;

/// The methods of the frames table, in order.
pub const FRAME_METHODS: [&str; 3] = ["input-points", "epn-unet-class", "final"];

/// How the depth frames of one capture are made and sent. Styles that name no
/// empty-pixel policy send the default, `auto` ([`crate::capture::empty`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum CaptureStyle {
    /// The object alone, exact depth, default settings (empty pixels `auto`), box
    /// given.
    AloneAuto,
    /// The object alone, exact depth, pixels without a reading unknown, box given.
    AloneUnknown,
    /// The object alone, exact depth, pixels without a reading free, box given.
    AloneFree,
    /// On a floor (removed by the capture stage), exact depth, box given.
    Floor,
    /// The object alone with Kinect noise and a real sensor's strays (flying pixels,
    /// outliers: [`NoiseModel::kinect_with_strays`]), empty pixels unknown, box given.
    Noisy,
    /// On a floor, exact depth, no box: the capture stage estimates it.
    EstimatedBox,
    /// The object alone, exact depth, no box, default settings.
    AloneEstimated,
}

impl CaptureStyle {
    /// Every style, in order.
    pub const ALL: [CaptureStyle; 7] = [
        Self::AloneAuto,
        Self::AloneUnknown,
        Self::AloneFree,
        Self::Floor,
        Self::Noisy,
        Self::EstimatedBox,
        Self::AloneEstimated,
    ];

    /// The style's name (`--styles`).
    pub fn name(self) -> &'static str {
        match self {
            Self::AloneAuto => "alone-auto",
            Self::AloneUnknown => "alone-unknown",
            Self::AloneFree => "alone-free",
            Self::Floor => "floor",
            Self::Noisy => "noisy",
            Self::EstimatedBox => "estimated-box",
            Self::AloneEstimated => "alone-estimated",
        }
    }

    fn floor(self) -> bool {
        matches!(self, Self::Floor | Self::EstimatedBox)
    }

    fn empty(self) -> EmptyMode {
        match self {
            Self::AloneFree => EmptyMode::Free,
            Self::AloneUnknown | Self::Noisy => EmptyMode::Unknown,
            _ => EmptyMode::Auto,
        }
    }

    fn boxed(self) -> bool {
        !matches!(self, Self::EstimatedBox | Self::AloneEstimated)
    }
}

impl std::str::FromStr for CaptureStyle {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|x| x.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|x| x.name()).collect();
                format!("unknown capture style {s:?} (one of {})", names.join(", "))
            })
    }
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct FramesSpec {
    /// Dataset directory (with `manifest.json`): its test shapes are the objects.
    pub dataset: PathBuf,
    /// At most this many test shapes, taken round-robin over the classes.
    pub limit: Option<usize>,
    /// The capture styles (each shape is captured in every one).
    pub styles: Vec<CaptureStyle>,
    /// Depth frames per capture.
    pub views: usize,
    /// Image size: Kinect intrinsics (640×480, f = 525) scaled to it.
    pub width: usize,
    pub height: usize,
    /// Neighbours per completion.
    pub k: usize,
    /// Resolution of the answer (32, 64 or 128).
    pub resolution: usize,
    /// The mesh library a library dataset was made from.
    pub mesh_library: Option<PathBuf>,
    /// Keep the weak observations as seen surface ([`crate::capture::CaptureSpec::keep_weak`]).
    pub keep_weak: bool,
}

/// One row of the frames table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FramesRow {
    /// A [`CaptureStyle`] name.
    pub style: String,
    /// One of [`FRAME_METHODS`].
    pub method: String,
    /// A class name or `all`.
    pub class: String,
    /// F-score at τ = 1 % of the diagonal.
    pub f_1pct: Option<f32>,
    /// F-score at τ = 2 % of the diagonal.
    pub f_2pct: Option<f32>,
    /// Chamfer distance (world units, capped at [`CAP_OF_DIAGONAL`] of the diagonal).
    pub chamfer: Option<f32>,
    /// Share of the answer's samples within 1 % of the diagonal of the truth.
    pub precision_1pct: Option<f32>,
    /// Share of the truth's samples within 1 % of the diagonal of the answer.
    pub recall_1pct: Option<f32>,
    /// Share of the observed points within 1 % of the diagonal of the answer.
    pub observed_within_1pct: Option<f32>,
    /// Share of the answer in front of a depth reading (ray test; 0 is perfect).
    pub ray_violation: Option<f32>,
    /// Captures scored.
    pub scans: usize,
}

/// The columns of [`FramesRow`], in order, with their titles.
pub const FRAME_METRICS: [(&str, &str); 7] = [
    ("f_1pct", "F-score at 1 % of the diagonal"),
    ("f_2pct", "F-score at 2 % of the diagonal"),
    (
        "chamfer",
        "chamfer distance (world units, capped at 5 % of the diagonal)",
    ),
    (
        "precision_1pct",
        "precision at 1 % of the diagonal: answer within it of the truth",
    ),
    (
        "recall_1pct",
        "recall at 1 % of the diagonal: truth within it of the answer",
    ),
    (
        "observed_within_1pct",
        "observed points within 1 % of the diagonal of the answer (1 is perfect)",
    ),
    (
        "ray_violation",
        "answer in front of a depth reading, ray test (0 is perfect)",
    ),
];

impl FramesRow {
    /// A metric by its name in [`FRAME_METRICS`].
    pub fn metric(&self, name: &str) -> Option<f32> {
        match name {
            "f_1pct" => self.f_1pct,
            "f_2pct" => self.f_2pct,
            "chamfer" => self.chamfer,
            "precision_1pct" => self.precision_1pct,
            "recall_1pct" => self.recall_1pct,
            "observed_within_1pct" => self.observed_within_1pct,
            "ray_violation" => self.ray_violation,
            _ => None,
        }
    }
}

/// The result of [`evaluate_frames`] (the JSON of `shapecomplete eval --frames`).
#[derive(Debug, Clone, Serialize)]
pub struct FramesReport {
    /// Dataset directory.
    pub dataset: String,
    /// Test shapes evaluated.
    pub shapes: usize,
    /// Captures scored (shapes × styles, less the failures).
    pub scans: usize,
    /// Styles, in order.
    pub styles: Vec<String>,
    /// Frames per capture, and their size.
    pub views: usize,
    pub width: usize,
    pub height: usize,
    /// Resolution of the answers.
    pub resolution: usize,
    /// Neighbours per completion; shapes in the database.
    pub k: usize,
    pub database_shapes: usize,
    /// The table.
    pub rows: Vec<FramesRow>,
    /// Median milliseconds per style of the capture stage (`<style>/capture`) and of
    /// the completion (`<style>/complete`).
    pub timing_ms: BTreeMap<String, f64>,
    /// Per style: the class answers and what the empty pixels were taken for.
    pub per_style: Vec<StyleSummary>,
    /// Captures that failed (style, model, why); they are not in the rows.
    pub failures: Vec<String>,
}

/// What one style's captures came to beyond the surface scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StyleSummary {
    /// A [`CaptureStyle`] name.
    pub style: String,
    /// Captures scored.
    pub captures: usize,
    /// Share whose most probable class is the shape's.
    pub class_correct: f32,
    /// Share whose empty pixels the capture stage carved as free (the rest unknown).
    pub empty_free: f32,
    /// Mean share of the sampled readings outside the box (the `auto` rule's measure).
    pub background_share: f32,
    /// Mean number of pieces of the final mesh the truth lacks (no vertex within 2 % of
    /// the diagonal of it: specks, ghost parts), per capture.
    pub spurious_components: f32,
    /// Mean number of voxels the capture stage turned unknown as weak observations at
    /// 128³ (0 with `--keep-weak`), per capture.
    pub weak_voxels: f32,
}

/// Per style, the sums behind its [`StyleSummary`].
#[derive(Default)]
struct Tally {
    captures: usize,
    right: usize,
    free: usize,
    background: f64,
    spurious: usize,
    weak: usize,
}

/// One scored capture: the scores of each of [`FRAME_METHODS`] and what the
/// completion and the capture stage decided.
struct Scored {
    scores: [Scores; 3],
    class: String,
    free: bool,
    background_share: f32,
    spurious: usize,
    weak_voxels: usize,
}

/// Number of captures [`evaluate_frames`] will run (for a progress bar).
pub fn planned_captures(spec: &FramesSpec) -> Result<usize> {
    let m = Manifest::load(&spec.dataset)?;
    Ok(shapes_of(&m, spec.limit).len() * spec.styles.len())
}

fn shapes_of(m: &Manifest, limit: Option<usize>) -> Vec<usize> {
    round_robin(m, limit, |si, _| vec![si])
}

/// The scores of one method on one capture, in the order of [`FRAME_METRICS`].
type Scores = [f32; 7];

/// The truth of one shape in the world, prepared for scoring.
struct Truth {
    samples: Vec<[f32; 3]>,
    index: SurfaceIndex,
    diagonal: f32,
}

impl Truth {
    fn new(mesh: &Mesh) -> Result<Self> {
        let (lo, hi) = mesh.bounds().context("the true mesh is empty")?;
        let diagonal = crate::vec3::norm(crate::vec3::sub(hi, lo));
        Ok(Self {
            samples: sample_surface(mesh, SAMPLES, 0x7e57_5eed),
            index: SurfaceIndex::new(mesh, CAP_OF_DIAGONAL * diagonal),
            diagonal,
        })
    }

    /// Scores an output given by its samples and its distance function.
    fn score(
        &self,
        samples: &[[f32; 3]],
        to_output: &dyn Fn(&[[f32; 3]]) -> Vec<f32>,
        observed: &[[f32; 3]],
        views: &[DepthView<'_>],
    ) -> Scores {
        let tau = tau_of(self);
        let to_truth = self.index.distances(samples);
        let to_out = to_output(&self.samples);
        [
            fscore(&to_truth, &to_out, tau),
            fscore(&to_truth, &to_out, 2.0 * tau),
            chamfer(&to_truth, &to_out, CAP_OF_DIAGONAL * self.diagonal),
            share_within(&to_output(observed), tau),
            ray_violation(samples, views, tau),
            share_within(&to_truth, tau),
            share_within(&to_out, tau),
        ]
    }

    fn score_mesh(&self, mesh: &Mesh, observed: &[[f32; 3]], views: &[DepthView<'_>]) -> Scores {
        let index = SurfaceIndex::new(mesh, CAP_OF_DIAGONAL * self.diagonal);
        let samples = sample_surface(mesh, SAMPLES, 0x0c7e_5eed);
        self.score(&samples, &|p| index.distances(p), observed, views)
    }
}

/// τ of the F-score at 1 %: 1 % of the truth's diagonal.
fn tau_of(truth: &Truth) -> f32 {
    0.01 * truth.diagonal
}

/// The Kinect intrinsics scaled to `width × height`.
pub fn scaled_kinect(width: usize, height: usize) -> Intrinsics {
    let k = Intrinsics::kinect();
    Intrinsics {
        width,
        height,
        fx: k.fx * width as f32 / k.width as f32,
        fy: k.fy * height as f32 / k.height as f32,
        cx: 0.5 * (width as f32 - 1.0),
        cy: 0.5 * (height as f32 - 1.0),
    }
}

/// Evaluates the API path on the dataset's test shapes; `tick` is called per capture.
pub fn evaluate_frames(
    completer: &Completer,
    spec: &FramesSpec,
    tick: &dyn Fn(),
) -> Result<FramesReport> {
    if spec.styles.is_empty() {
        bail!("--styles: at least one capture style is needed");
    }
    let manifest = Manifest::load(&spec.dataset)?;
    if manifest.resolution != COARSE_DIM {
        bail!(
            "{}: the dataset's resolution is {}, the pipeline needs {COARSE_DIM}",
            spec.dataset.display(),
            manifest.resolution
        );
    }
    let test = manifest.split(Split::Test);
    if test.is_empty() {
        bail!("{}: the dataset has no test split", spec.dataset.display());
    }
    check_virtual_scans(test, &spec.dataset)?;
    check_database(completer, test, &spec.dataset)?;
    let intrinsics = scaled_kinect(spec.width, spec.height);
    intrinsics
        .validate()
        .context("--width / --height: not a usable image size")?;
    let options = CompletionOptions {
        resolution: spec.resolution,
        k: spec.k,
        include_coarse: true,
        ..Default::default()
    };
    options.validate().context("--resolution / --k")?;
    let library = match &spec.mesh_library {
        Some(p) => Some(MeshLibrary::open(p)?),
        None => None,
    };
    let dir = spec.dataset.as_path();
    // Per (style, method): the metrics' means by class.
    let mut sums: BTreeMap<(CaptureStyle, usize), [MeanByClass; 7]> = BTreeMap::new();
    let mut times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut failures = Vec::new();
    // Per style: captures, classes right, empty pixels free, sums of background
    // shares, spurious pieces and weak voxels.
    let mut summary: BTreeMap<CaptureStyle, Tally> = BTreeMap::new();
    let (mut shapes, mut scans) = (0usize, 0usize);
    for si in shapes_of(&manifest, spec.limit) {
        let entry = &test[si];
        let first = entry
            .scans
            .first()
            .with_context(|| format!("test shape {} has no scan", entry.model))?;
        let stored = read_grid(resolve(dir, first))?;
        let Some((regenerated, _)) = regenerate(&manifest, entry, library.as_ref(), 0, &stored)?
        else {
            failures.push(format!(
                "*/{}: its mesh cannot be made again (a library model needs --mesh-library)",
                entry.model
            ));
            for _ in &spec.styles {
                tick();
            }
            continue;
        };
        shapes += 1;
        for &style in &spec.styles {
            let scan_opts = ScanOptions {
                views: spec.views,
                seed: name_hash(&entry.model) ^ 0xf4a3_e5ca_fe00_0001,
                resolution: COARSE_DIM,
                noise: (style == CaptureStyle::Noisy).then(NoiseModel::kinect_with_strays),
                intrinsics,
                keep_frames: true,
                fraction_samples: 1,
                floor: style.floor(),
                ..Default::default()
            };
            let result = capture_and_score(
                completer,
                &regenerated.mesh,
                &scan_opts,
                style,
                &options,
                spec.keep_weak,
                &mut times,
            );
            tick();
            match result {
                Ok(scored) => {
                    scans += 1;
                    let t = summary.entry(style).or_default();
                    t.captures += 1;
                    t.right += (scored.class == entry.class) as usize;
                    t.free += scored.free as usize;
                    t.background += scored.background_share as f64;
                    t.spurious += scored.spurious;
                    t.weak += scored.weak_voxels;
                    for (m, values) in scored.scores.iter().enumerate() {
                        let s = sums
                            .entry((style, m))
                            .or_insert_with(|| std::array::from_fn(|_| MeanByClass::new()));
                        for (mean, &v) in s.iter_mut().zip(values) {
                            mean.add(&entry.class, v);
                        }
                    }
                }
                Err(e) => failures.push(format!("{}/{}: {e:#}", style.name(), entry.model)),
            }
        }
    }
    let classes: Vec<String> = manifest
        .classes
        .iter()
        .filter(|c| sums.values().any(|s| s[0].class_mean(c).is_some()))
        .cloned()
        .collect();
    let mut rows = Vec::new();
    for (&(style, m), s) in &sums {
        for c in classes.iter().map(Some).chain([None]) {
            let get = |mean: &MeanByClass| match c {
                Some(c) => mean.class_mean(c),
                None => mean.overall(),
            };
            let count = match c {
                Some(c) => s[0]
                    .per_class()
                    .into_iter()
                    .find(|(n, _, _)| n == c)
                    .map_or(0, |x| x.2),
                None => s[0].count(),
            };
            rows.push(FramesRow {
                style: style.name().to_string(),
                method: FRAME_METHODS[m].to_string(),
                class: c.map_or("all", |c| c.as_str()).to_string(),
                f_1pct: get(&s[0]),
                f_2pct: get(&s[1]),
                chamfer: get(&s[2]),
                precision_1pct: get(&s[5]),
                recall_1pct: get(&s[6]),
                observed_within_1pct: get(&s[3]),
                ray_violation: get(&s[4]),
                scans: count,
            });
        }
    }
    Ok(FramesReport {
        dataset: dir.display().to_string(),
        shapes,
        scans,
        styles: spec.styles.iter().map(|s| s.name().to_string()).collect(),
        views: spec.views,
        width: spec.width,
        height: spec.height,
        resolution: spec.resolution,
        k: spec.k,
        database_shapes: completer.info().database_shapes,
        rows,
        timing_ms: times.into_iter().map(|(k, v)| (k, median(v))).collect(),
        per_style: summary
            .into_iter()
            .map(|(style, t)| {
                let n = t.captures as f32;
                StyleSummary {
                    style: style.name().to_string(),
                    captures: t.captures,
                    class_correct: t.right as f32 / n,
                    empty_free: t.free as f32 / n,
                    background_share: (t.background / n as f64) as f32,
                    spurious_components: t.spurious as f32 / n,
                    weak_voxels: t.weak as f32 / n,
                }
            })
            .collect(),
        failures,
    })
}

/// Renders, captures, completes and scores one shape in one style.
fn capture_and_score(
    completer: &Completer,
    object_mesh: &Mesh,
    scan_opts: &ScanOptions,
    style: CaptureStyle,
    options: &CompletionOptions,
    keep_weak: bool,
    times: &mut BTreeMap<String, Vec<f64>>,
) -> Result<Scored> {
    let conditions = Conditions {
        empty: style.empty(),
        boxed: if style.boxed() {
            BoxChoice::Given
        } else {
            BoxChoice::Estimated
        },
        ..Conditions::new(scan_opts.clone())
    };
    let SimulatedCapture {
        rendered,
        spec,
        frames,
        world_mesh,
        ..
    } = crate::capture_sim::render(object_mesh, &conditions)?;
    let spec = crate::capture::CaptureSpec { keep_weak, ..spec };
    let truth = Truth::new(&world_mesh)?;
    let t0 = Instant::now();
    let capture = crate::capture::capture(&spec, &frames, None).context("capture")?;
    let capture_ms = t0.elapsed().as_secs_f64() * 1e3;
    let empty = capture.empty;
    let free = empty.applied == EmptyMode::Free;
    let t0 = Instant::now();
    let done = flow::run(
        completer,
        FlowInput::Captured(capture),
        options,
        FlowOptions::default(),
        &mut |_| {},
    )
    .context("completion")?;
    let complete_ms = t0.elapsed().as_secs_f64() * 1e3;
    times
        .entry(format!("{}/capture", style.name()))
        .or_default()
        .push(capture_ms);
    times
        .entry(format!("{}/complete", style.name()))
        .or_default()
        .push(complete_ms);
    let views = rendered
        .frames
        .iter()
        .map(|f| DepthView::new(f.intrinsics, f.pose, &f.depth, free))
        .collect::<Result<Vec<_>, _>>()?;
    // The input points: every reading inside the capture's box, off the floor it removed.
    let boxed = spec.world_box.or(done.estimated_box).context("no box")?;
    let hi = boxed.max();
    let inside = |p: &[f32; 3]| (0..3).all(|a| p[a] >= boxed.origin[a] && p[a] <= hi[a]);
    let off_floor = |p: &[f32; 3]| {
        done.floor
            .as_ref()
            .is_none_or(|f| crate::vec3::dot(f.normal, *p) + f.offset > f.tolerance)
    };
    let input: Vec<[f32; 3]> = views
        .iter()
        .flat_map(|v| v.points())
        .filter(|p| inside(p) && off_floor(p))
        .collect();
    let observed = subsample(&input, SAMPLES);
    let cap = CAP_OF_DIAGONAL * truth.diagonal;
    let points = PointIndex::new(&input, cap).map_err(anyhow::Error::msg)?;
    let raw = truth.score(&observed, &|p| points.distances(p), &observed, &views);
    let coarse = done
        .completion
        .coarse_mesh
        .as_ref()
        .context("the completion returned no coarse mesh")?;
    let epn = truth.score_mesh(coarse, &observed, &views);
    let fin = truth.score_mesh(&done.completion.mesh, &observed, &views);
    let spurious = spurious_components(&done.completion.mesh, &truth.index, 2.0 * tau_of(&truth));
    let weak_voxels = done
        .weak
        .iter()
        .filter(|w| w.level == 128)
        .map(|w| w.voxels)
        .sum();
    Ok(Scored {
        scores: [raw, epn, fin],
        class: done.completion.class.clone(),
        free,
        background_share: empty.background_share,
        spurious,
        weak_voxels,
    })
}

impl FramesReport {
    /// The row of `style`, `method` and `class`.
    pub fn row(&self, style: &str, method: &str, class: &str) -> Option<&FramesRow> {
        self.rows
            .iter()
            .find(|r| r.style == style && r.method == method && r.class == class)
    }

    /// The report as Markdown: a summary over all classes (style × method rows, one
    /// column per metric), then one table per metric by class.
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Evaluation of the API path (eval --frames)\n\nDataset `{}`: {} test shapes, \
             {} captures ({} views of {}×{} each), styles {}; answers at {}³, k = {}, \
             database of {} shapes. Scored in world units against the true mesh; τ and caps \
             relative to the diagonal of the object's bounding box (see `eval::frames` in \
             the code docs).\n",
            self.dataset,
            self.shapes,
            self.scans,
            self.views,
            self.width,
            self.height,
            self.styles.join(", "),
            self.resolution,
            self.k,
            self.database_shapes
        );
        let labels: Vec<String> = self
            .styles
            .iter()
            .flat_map(|st| FRAME_METHODS.iter().map(move |m| format!("{st} / {m}")))
            .collect();
        let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
        let cell = |label: &str, class: &str, metric: &str| {
            let (st, m) = label.split_once(" / ")?;
            self.row(st, m, class)?.metric(metric)
        };
        let metrics: Vec<&str> = FRAME_METRICS.iter().map(|m| m.0).collect();
        write_table(
            &mut s,
            "All classes",
            "style / method",
            &labels,
            &metrics,
            |label, metric| cell(label, "all", metric),
        );
        let mut classes: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !classes.contains(&r.class.as_str()) {
                classes.push(&r.class);
            }
        }
        for (metric, title) in FRAME_METRICS {
            write_table(
                &mut s,
                title,
                "style / method",
                &labels,
                &classes,
                |l, c| cell(l, c, metric),
            );
        }
        if !self.per_style.is_empty() {
            let _ = writeln!(
                s,
                "## Class, empty pixels and strays per style\n\n| style | captures | class \
                 correct | empty pixels free | background share | spurious pieces | weak \
                 voxels at 128³ |\n|---|---:|---:|---:|---:|---:|---:|"
            );
            for t in &self.per_style {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.1} % | {:.0} % | {:.2} % | {:.2} | {:.1} |",
                    t.style,
                    t.captures,
                    100.0 * t.class_correct,
                    100.0 * t.empty_free,
                    100.0 * t.background_share,
                    t.spurious_components,
                    t.weak_voxels
                );
            }
            let _ = writeln!(s);
        }
        if !self.timing_ms.is_empty() {
            let _ = writeln!(s, "## Median time (ms)\n\n| step | p50 ms |\n|---|---:|");
            for (k, v) in &self.timing_ms {
                let _ = writeln!(s, "| {k} | {v:.0} |");
            }
        }
        if !self.failures.is_empty() {
            let _ = writeln!(s, "\n## Failed captures\n");
            for f in &self.failures {
                let _ = writeln!(s, "- {f}");
            }
        }
        s
    }

    /// Writes the report as JSON to `json` (and Markdown to `markdown` if given).
    pub fn write(&self, json: &std::path::Path, markdown: Option<&std::path::Path>) -> Result<()> {
        super::write_files(self, &self.to_markdown(), json, markdown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(side: f32, at: [f32; 3]) -> Mesh {
        let mut m = Mesh::new();
        for i in 0..8u32 {
            let c = |b: u32| if i & b != 0 { side } else { 0.0 };
            m.push_vertex([at[0] + c(1), at[1] + c(2), at[2] + c(4)]);
        }
        for t in [
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ] {
            m.push_triangle(t[0], t[1], t[2]);
        }
        m
    }

    #[test]
    fn a_mesh_scores_perfectly_against_itself_and_a_shifted_copy_does_not() {
        let truth_mesh = cube(1.0, [0.0; 3]);
        let truth = Truth::new(&truth_mesh).unwrap();
        assert!((truth.diagonal - 3f32.sqrt()).abs() < 1e-5);
        let s = truth.score_mesh(&truth_mesh, &[], &[]);
        assert!(s[0] > 0.999 && s[1] > 0.999 && s[2] < 1e-3, "{s:?}");
        assert!(s[5] > 0.999 && s[6] > 0.999, "{s:?}");
        // No observed points, no views: nothing within, nothing violated.
        assert_eq!((s[3], s[4]), (0.0, 0.0));
        // Shifted along x by 1.5 % of the diagonal: the ±x faces are 1.5 % away, so
        // F@1 % drops, F@2 % does not (the other faces slide within themselves).
        let d = 0.015 * truth.diagonal;
        let moved = cube(1.0, [d, 0.0, 0.0]);
        let s = truth.score_mesh(&moved, &[], &[]);
        assert!(s[0] < 0.8 && s[0] > 0.5, "{s:?}");
        // A third of each surface (the ±x faces) is out of τ, both ways.
        assert!(
            (0.5..0.8).contains(&s[5]) && (0.5..0.8).contains(&s[6]),
            "{s:?}"
        );
        assert!(s[1] > 0.99, "{s:?}");
        // Observed points on the truth's face x = 0 are 1.5 % from the moved cube.
        let obs: Vec<[f32; 3]> = (0..10).map(|i| [0.0, 0.1 * i as f32, 0.5]).collect();
        let s = truth.score_mesh(&moved, &obs, &[]);
        assert_eq!(s[3], 0.0);
        assert_eq!(truth.score_mesh(&truth_mesh, &obs, &[])[3], 1.0);
    }

    #[test]
    fn a_piece_away_from_the_truth_is_spurious_and_the_truth_itself_is_not() {
        let truth_mesh = cube(1.0, [0.0; 3]);
        let truth = Truth::new(&truth_mesh).unwrap();
        let tol = 0.02 * truth.diagonal;
        assert_eq!(spurious_components(&truth_mesh, &truth.index, tol), 0);
        let mut specked = truth_mesh.clone();
        specked.append(&cube(0.02, [0.5, 0.5, 1.3]));
        specked.append(&cube(0.02, [-0.4, 0.2, 0.2]));
        // A piece with vertices on the truth (across the cube's face) is not spurious.
        specked.append(&cube(0.1, [0.99, 0.5, 0.5]));
        assert_eq!(spurious_components(&specked, &truth.index, tol), 2);
    }

    #[test]
    fn styles_parse_by_name() {
        for s in CaptureStyle::ALL {
            assert_eq!(s.name().parse::<CaptureStyle>(), Ok(s));
        }
        let e = "sideways".parse::<CaptureStyle>().unwrap_err();
        assert!(
            e.contains("alone-unknown") && e.contains("estimated-box"),
            "{e}"
        );
        let k = scaled_kinect(640, 480);
        assert_eq!(k, Intrinsics::kinect());
        let half = scaled_kinect(320, 240);
        assert_eq!((half.fx, half.cx, half.cy), (262.5, 159.5, 119.5));
    }
}
