//! The paper's evaluation (Table 1 and 2, docs/design.md §2) of the whole pipeline on a
//! dataset's test split:
//!
//! * `input-only`: the input's distances where observed, the truncation elsewhere;
//! * `synth-only`: the synthesis applied to the input directly (neighbours retrieved
//!   by the embedding of the partial scan), no 3D-EPN;
//! * `epn-unet-class`: the 3D-EPN's completion, upsampled to 128³;
//! * `final`: the 3D-EPN's completion refined by the synthesis to 128³.
//!
//! For each, the ℓ1 error at 32³ and at 128³ (known/unknown looked up at `voxel / 4`),
//! per class and over all shapes. The synthesis rows have no 32³ value: the synthesis
//! works at 64³ and 128³, and a 128³ DF truncated at 3 of its voxels holds only 0.75
//! voxels of 32³, so resampling it to 32³ would measure the truncation, not the shape
//! (their 32³ level is the input's, respectively the 3D-EPN's). Also the
//! classification accuracy of the partial scans, the top-k retrieval precision of the
//! completed scans, and the median time of every pipeline stage.
//!
//! Every scan first goes through the floor stage the service runs on a TSDF request
//! ([`crate::capture::tsdf_floor`], [`EvalSpec::floor`], remove by default); the metrics
//! (their observation and the ℓ1's unknown voxels included) are taken on the scan it
//! leaves, as the service's contract is.
//!
//! Beside the ℓ1 (which looks at unknown voxels only), every method gets the surface
//! metrics of [`crate::quality`] at 128³, against the test shape's 128³ DF and the
//! scan's observation (docs/design.md §5a): `fidelity` (the observed surface kept),
//! `free_violation` (surface in observed free space), `f1_1`, `f1_2` and `chamfer`.
//! The synthesis rows (`synth-only`, `final`) run under the observation's constraint
//! and the completer's retrieval class filter, as the service does; `synth-only` without
//! the confidence rule ([`SynthesisOptions::max_departure`]), which needs an estimate.
//!
//! With [`EvalSpec::max_triangles`], each budget `N` adds a row `final@N`: the final
//! mesh simplified to `N` triangles as the service's `max_triangles` does
//! ([`crate::mesh::simplify`]), scored by the surface metrics on that mesh (no ℓ1: the
//! simplification changes the mesh, not the DF), and [`EvalReport::simplification`]
//! gives its triangle counts, errors and time.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::capture::FloorMode;
use crate::conventions::mesh_iso_level;
use crate::conventions::{COARSE_DIM, TRUNCATION};
use crate::datagen::HIRES_DIM;
use crate::dataset::{Manifest, Split, resolve};
use crate::grid::Grid;
use crate::grid::io::read_grid;
use crate::mesh::simplify::{Simplification, simplify};
use crate::metrics::{MeanByClass, argmax, try_l1_error};
use crate::pipeline::flow::{self, FlowInput, FlowOptions};
use crate::pipeline::{Completer, CompletionOptions, PartialScan, Stage, observed_level};
use crate::quality::{Reference, SurfaceScores};
use crate::synthesis::SynthesisOptions;

/// The methods of the quality table, in order.
pub const METHODS: [&str; 4] = ["input-only", "synth-only", "epn-unet-class", "final"];

/// One row of the quality table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QualityRow {
    /// One of [`METHODS`].
    pub method: String,
    /// A class name or `all`.
    pub class: String,
    /// ℓ1 at 32³ (voxels of 32³).
    pub l1_32: Option<f32>,
    /// ℓ1 at 128³ (voxels of 128³).
    pub l1_128: Option<f32>,
    /// F-score at τ = 1 voxel of 128³ ([`crate::quality`]).
    pub f1_1: Option<f32>,
    /// F-score at τ = 2 voxels of 128³.
    pub f1_2: Option<f32>,
    /// Symmetric chamfer distance, voxels of 128³, clamped at the truncation.
    pub chamfer: Option<f32>,
    /// Share of the observed surface within 2 voxels of the output surface (1 is perfect).
    pub fidelity: Option<f32>,
    /// Share of the output surface in observed free space (0 is perfect).
    pub free_violation: Option<f32>,
    /// Scans evaluated.
    pub scans: usize,
}

/// The columns of [`QualityRow`] after the ℓ1, in order, with their titles.
pub const SURFACE_METRICS: [(&str, &str); 5] = [
    (
        "fidelity",
        "fidelity: observed surface kept within 2 voxels (1 is perfect)",
    ),
    (
        "free_violation",
        "free_violation: output surface in observed free space (0 is perfect)",
    ),
    ("f1_1", "F-score at τ = 1 voxel"),
    ("f1_2", "F-score at τ = 2 voxels"),
    ("chamfer", "chamfer distance (voxels, clamped at 3)"),
];

impl QualityRow {
    /// A metric by its name in [`SURFACE_METRICS`] (or `l1_32`, `l1_128`).
    pub fn metric(&self, name: &str) -> Option<f32> {
        match name {
            "l1_32" => self.l1_32,
            "l1_128" => self.l1_128,
            "f1_1" => self.f1_1,
            "f1_2" => self.f1_2,
            "chamfer" => self.chamfer,
            "fidelity" => self.fidelity,
            "free_violation" => self.free_violation,
            _ => None,
        }
    }
}

/// Accuracy per class and overall.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Accuracy {
    /// Over all scans.
    pub all: f32,
    /// Per class.
    pub per_class: BTreeMap<String, f32>,
}

/// The evaluation's result (the JSON of `shapecomplete eval`).
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Dataset directory.
    pub dataset: String,
    /// Test scans evaluated.
    pub scans: usize,
    /// Test shapes they belong to.
    pub shapes: usize,
    /// Shapes in the retrieval database.
    pub database_shapes: usize,
    /// Neighbours retrieved per scan.
    pub k: usize,
    /// The quality table.
    pub rows: Vec<QualityRow>,
    /// Classification accuracy of the partial scans.
    pub classification: Accuracy,
    /// Fraction of the k retrieved neighbours of the completed scan in its true class.
    pub retrieval: Accuracy,
    /// Median wall time per stage of the `final` pipeline, plus `total` (and `floor`,
    /// the floor stage, when it ran; not part of `total`).
    pub timing_ms: BTreeMap<String, f64>,
    /// Per budget of [`EvalSpec::max_triangles`], what the simplification did.
    pub simplification: Vec<SimplificationStats>,
    /// The floor policy the scans were completed with (`remove` or `keep`).
    pub floor: String,
    /// Scans in which a floor was found and removed.
    pub floors_removed: usize,
}

/// What the simplification of the final meshes to one budget did, over the scans.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimplificationStats {
    /// The budget (the row `final@N`).
    pub max_triangles: usize,
    /// The error bound (relative to the mesh's extent).
    pub max_error: f32,
    /// Median triangles of the final mesh.
    pub median_triangles_before: f64,
    /// Median triangles after the simplification.
    pub median_triangles_after: f64,
    /// Median error, relative to the extent.
    pub median_error: f64,
    /// Share of the scans whose mesh fits the budget (the rest stopped at the bound).
    pub reached: f32,
    /// Median time of the simplification (ms).
    pub median_ms: f64,
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalSpec {
    /// Dataset directory (with `manifest.json`).
    pub dataset: PathBuf,
    /// At most this many test scans, taken round-robin over the classes.
    pub limit: Option<usize>,
    /// Neighbours per scan.
    pub k: usize,
    /// Triangle budgets: one row `final@N` each (see the module docs).
    pub max_triangles: Vec<usize>,
    /// The simplification's error bound (`None`: the budget is a cap, as the service's).
    pub max_simplify_error: Option<f32>,
    /// The floor policy for the scans, as the service applies it to a TSDF request
    /// ([`crate::capture::tsdf_floor`]; the service's default is
    /// [`FloorMode::Remove`]).
    pub floor: FloorMode,
}

/// The test scans to evaluate: `(shape index, scan index)`, round-robin over classes so
/// that a limit keeps every class.
fn plan(manifest: &Manifest, limit: Option<usize>) -> Vec<(usize, usize)> {
    let test = manifest.split(Split::Test);
    let mut by_class: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for (si, e) in test.iter().enumerate() {
        let c = manifest.class_index(&e.class).unwrap_or(usize::MAX);
        let list = by_class.entry(c).or_default();
        for k in 0..e.scans.len() {
            list.push((si, k));
        }
    }
    let mut out = Vec::new();
    let mut cursor = vec![0usize; by_class.len()];
    loop {
        let mut any = false;
        for (ci, list) in by_class.values().enumerate() {
            if cursor[ci] < list.len() {
                out.push(list[cursor[ci]]);
                cursor[ci] += 1;
                any = true;
            }
        }
        if !any || limit.is_some_and(|l| out.len() >= l) {
            break;
        }
    }
    if let Some(l) = limit {
        out.truncate(l);
    }
    out.sort_unstable();
    out
}

/// Number of scans [`evaluate`] will run (for a progress bar).
pub fn planned_scans(spec: &EvalSpec) -> Result<usize> {
    let m = Manifest::load(&spec.dataset)?;
    Ok(plan(&m, spec.limit).len())
}

/// The test models (`class/model`) that are also shapes of the database (same class and
/// id): an evaluation with them would retrieve the ground truth itself.
pub fn database_overlap(
    test: &[crate::dataset::ShapeEntry],
    database: &[crate::database::DbEntry],
) -> Vec<String> {
    let db: std::collections::HashSet<(&str, &str)> = database
        .iter()
        .map(|e| (e.class.as_str(), e.id.as_str()))
        .collect();
    test.iter()
        .filter(|e| db.contains(&(e.class.as_str(), e.model.as_str())))
        .map(|e| format!("{}/{}", e.class, e.model))
        .collect()
}

/// The input-only baseline: observed distances, the truncation where unknown.
pub fn input_only(sdf: &Grid<f32>) -> Grid<f32> {
    sdf.map(|&v| {
        if crate::conventions::is_known(v) {
            crate::conventions::input_distance(v)
        } else {
            TRUNCATION
        }
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

struct Sums {
    l1_32: MeanByClass,
    l1_128: MeanByClass,
    /// In the order of [`SURFACE_METRICS`].
    surface: [MeanByClass; 5],
}

impl Sums {
    fn new() -> Self {
        Self {
            l1_32: MeanByClass::new(),
            l1_128: MeanByClass::new(),
            surface: std::array::from_fn(|_| MeanByClass::new()),
        }
    }

    fn add_surface(&mut self, class: &str, s: &SurfaceScores) {
        let values = [s.fidelity, s.free_violation, s.f1_1, s.f1_2, s.chamfer];
        for (m, v) in self.surface.iter_mut().zip(values) {
            m.add(class, v);
        }
    }
}

/// Evaluates the pipeline on the dataset's test split; `tick` is called per scan.
pub fn evaluate(completer: &Completer, spec: &EvalSpec, tick: &dyn Fn()) -> Result<EvalReport> {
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
    if let Some(db) = completer.database() {
        let overlap = database_overlap(test, db.entries());
        if !overlap.is_empty() {
            bail!(
                "the database {} holds {} of the {} test models of {} ({}{}): retrieval \
                 would find the very shape being completed; build one without them \
                 (`shapecomplete build-db --exclude-test-of {} …`)",
                db.dir().display(),
                overlap.len(),
                test.len(),
                spec.dataset.display(),
                overlap[..overlap.len().min(3)].join(", "),
                if overlap.len() > 3 { ", …" } else { "" },
                spec.dataset.display()
            );
        }
    }
    // As the service does: a bound given wins over the budget, else the budget is a cap.
    let budgets = spec
        .max_triangles
        .iter()
        .map(|&n| match spec.max_simplify_error {
            Some(e) => Simplification::new(n, e),
            None => Simplification::cap(n),
        })
        .collect::<Result<Vec<_>, _>>()
        .context("--max-triangles / --max-simplify-error")?;
    let methods: Vec<String> = METHODS
        .iter()
        .map(|m| m.to_string())
        .chain(budgets.iter().map(|b| format!("final@{}", b.max_triangles)))
        .collect();
    // Per budget: triangles before, after, error, reached (0/1), milliseconds.
    let mut simplified: Vec<[Vec<f64>; 5]> = budgets.iter().map(|_| Default::default()).collect();
    let jobs = plan(&manifest, spec.limit);
    let dir = spec.dataset.as_path();
    let mut sums: Vec<Sums> = methods.iter().map(|_| Sums::new()).collect();
    let mut class_hits = MeanByClass::new();
    let mut retrieval = MeanByClass::new();
    let mut times: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
    let mut shapes = std::collections::BTreeSet::new();
    let mut floors_removed = 0usize;
    let opts = CompletionOptions {
        resolution: HIRES_DIM,
        k: spec.k,
        ..Default::default()
    };

    // synth-only starts from the input alone: there is no 3D-EPN estimate whose
    // disagreement with the neighbours could mean anything, so the confidence rule is off.
    let synth_only = SynthesisOptions {
        max_departure: 0.0,
        ..completer.synthesis_options().clone()
    };
    let mut current: Option<(usize, Grid<f32>, Grid<f32>)> = None;
    for &(si, k) in &jobs {
        let entry = &test[si];
        if current.as_ref().map(|c| c.0) != Some(si) {
            let gt32 = read_grid(resolve(dir, &entry.df))?;
            let hi = entry.df_hi.as_ref().with_context(|| {
                format!(
                    "{}: test shape {} has no 128³ target (df_hi); regenerate the dataset \
                     with this version of `shapecomplete-train dataset`",
                    dir.display(),
                    entry.model
                )
            })?;
            let gt128 = read_grid(resolve(dir, hi))?;
            check_dims(&gt32, COARSE_DIM, &entry.df)?;
            check_dims(&gt128, HIRES_DIM, hi)?;
            current = Some((si, gt32, gt128));
            shapes.insert(si);
        }
        let (_, gt32, gt128) = current.as_ref().expect("loaded");
        let sdf_path = &entry.scans[k];
        let sdf = read_grid(resolve(dir, sdf_path))?;
        let scan = PartialScan::new(sdf, None).with_context(|| format!("{sdf_path}"))?;
        // The service's own flow (floor stage, then the full pipeline, timed): everything
        // below (metrics and their observation included) sees the scan its floor stage
        // leaves.
        let input = FlowInput::Scan {
            scan,
            floor: spec.floor,
        };
        let t0 = Instant::now();
        let finished = flow::run(completer, input, &opts, FlowOptions::default(), &mut |_| {})?;
        let elapsed = t0.elapsed().as_secs_f64() * 1e3;
        let floor_millis = finished
            .timings
            .iter()
            .find(|(n, _)| *n == "floor")
            .map(|t| t.1);
        if let Some(ms) = floor_millis {
            times.entry("floor").or_default().push(ms);
        }
        let total = elapsed - floor_millis.unwrap_or(0.0);
        floors_removed += usize::from(finished.tsdf_floor.is_some());
        let scan = finished.scan;
        let done = finished.completion;
        let sdf = scan.sdf();
        let class = entry.class.as_str();
        let observed = observed_level(&scan, HIRES_DIM)?;
        let reference = Reference::new(gt128, &observed, mesh_iso_level(HIRES_DIM));
        let mut record = |m: usize, p32: Option<&Grid<f32>>, p128: &Grid<f32>| -> Result<()> {
            if let Some(p32) = p32
                && let Some(v) = try_l1_error(sdf, gt32, p32)?
            {
                sums[m].l1_32.add(class, v);
            }
            if let Some(v) = try_l1_error(sdf, gt128, p128)? {
                sums[m].l1_128.add(class, v);
            }
            sums[m].add_surface(class, &reference.score(p128, &observed));
            Ok(())
        };
        let up = |g: &Grid<f32>| g.resample_distance([HIRES_DIM; 3], TRUNCATION);

        // input-only
        let inp = input_only(sdf);
        record(0, Some(&inp), &up(&inp))?;

        // synth-only: retrieval by the partial scan's embedding, synthesis on the input.
        let (partial_probs, partial_embedding) = completer.classify(sdf)?;
        let nn = completer.retrieve_filtered(
            &partial_embedding,
            spec.k,
            &partial_probs,
            completer.class_filter(),
        )?;
        let (s128, _) =
            completer.synthesize_with_options(&inp, &nn, HIRES_DIM, Some(&scan), &synth_only)?;
        record(1, None, &s128)?;

        // epn-unet-class and final (the full pipeline above).
        record(2, Some(&done.coarse_df), &up(&done.coarse_df))?;
        record(3, None, &done.df)?;
        for (j, budget) in budgets.iter().enumerate() {
            let t0 = Instant::now();
            let (mut mesh, r) = simplify(&done.mesh, budget)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            // The object frame to voxels of 128³ (a power of two: exact).
            let to_voxels = HIRES_DIM as f32 / COARSE_DIM as f32;
            for p in &mut mesh.positions {
                *p = p.map(|v| v * to_voxels);
            }
            sums[METHODS.len() + j].add_surface(class, &reference.score_mesh(&mesh, &observed));
            let s = &mut simplified[j];
            s[0].push(r.triangles_before as f64);
            s[1].push(r.triangles_after as f64);
            s[2].push(f64::from(r.error));
            s[3].push(if r.reached { 1.0 } else { 0.0 });
            s[4].push(ms);
        }

        let probs: Vec<f32> = done.class_probabilities.iter().map(|(_, p)| *p).collect();
        let predicted = argmax(&probs).map(|i| done.class_probabilities[i].0.as_str());
        class_hits.add(class, if predicted == Some(class) { 1.0 } else { 0.0 });
        if !done.neighbours.is_empty() {
            let same = done.neighbours.iter().filter(|n| n.class == class).count();
            retrieval.add(class, same as f32 / done.neighbours.len() as f32);
        }
        for t in &done.timings {
            times.entry(t.stage.name()).or_default().push(t.millis);
        }
        times.entry("total").or_default().push(total);
        tick();
    }

    let mut rows = Vec::new();
    let classes: Vec<String> = manifest
        .classes
        .iter()
        .filter(|c| sums[0].l1_128.class_mean(c).is_some() || sums[0].l1_32.class_mean(c).is_some())
        .cloned()
        .collect();
    for (m, name) in methods.iter().enumerate() {
        let count = |c: Option<&str>| -> usize {
            match c {
                // Every scored scan has the surface metrics (the ℓ1 can be missing).
                Some(c) => sums[m].surface[0]
                    .per_class()
                    .iter()
                    .find(|(n, _, _)| n == c)
                    .map_or(0, |x| x.2),
                None => sums[m].surface[0].count(),
            }
        };
        let row = |c: Option<&str>| {
            let get = |mean: &MeanByClass| match c {
                Some(c) => mean.class_mean(c),
                None => mean.overall(),
            };
            let surface = |k: usize| get(&sums[m].surface[k]);
            QualityRow {
                method: name.to_string(),
                class: c.unwrap_or("all").to_string(),
                l1_32: get(&sums[m].l1_32),
                l1_128: get(&sums[m].l1_128),
                fidelity: surface(0),
                free_violation: surface(1),
                f1_1: surface(2),
                f1_2: surface(3),
                chamfer: surface(4),
                scans: count(c),
            }
        };
        for c in &classes {
            rows.push(row(Some(c)));
        }
        rows.push(row(None));
    }
    let accuracy = |m: &MeanByClass| Accuracy {
        all: m.overall().unwrap_or(f32::NAN),
        per_class: m.per_class().into_iter().map(|(c, v, _)| (c, v)).collect(),
    };
    Ok(EvalReport {
        dataset: dir.display().to_string(),
        scans: jobs.len(),
        shapes: shapes.len(),
        database_shapes: completer.info().database_shapes,
        k: spec.k,
        rows,
        classification: accuracy(&class_hits),
        retrieval: accuracy(&retrieval),
        timing_ms: times
            .into_iter()
            .map(|(k, v)| (k.to_string(), median(v)))
            .collect(),
        simplification: budgets
            .iter()
            .zip(simplified)
            .map(
                |(b, [before, after, error, reached, ms])| SimplificationStats {
                    max_triangles: b.max_triangles,
                    max_error: b.max_error,
                    median_triangles_before: median(before),
                    median_triangles_after: median(after),
                    median_error: median(error),
                    reached: (reached.iter().sum::<f64>() / reached.len().max(1) as f64) as f32,
                    median_ms: median(ms),
                },
            )
            .collect(),
        floor: spec.floor.name().to_string(),
        floors_removed,
    })
}

fn check_dims(g: &Grid<f32>, d: usize, path: &str) -> Result<()> {
    if g.dims() != [d, d, d] {
        bail!("{path}: expected a {d}³ distance field, got {:?}", g.dims());
    }
    Ok(())
}

impl EvalReport {
    /// The row of `method` and `class`.
    pub fn row(&self, method: &str, class: &str) -> Option<&QualityRow> {
        self.rows
            .iter()
            .find(|r| r.method == method && r.class == class)
    }

    /// The report as Markdown tables.
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write;
        let f = |v: Option<f32>| v.map_or("–".to_string(), |v| format!("{v:.3}"));
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Evaluation\n\nDataset `{}`: {} test scans of {} shapes; database of {} shapes; k = {}; \
             floor {} (found and removed in {} scans).\n",
            self.dataset,
            self.scans,
            self.shapes,
            self.database_shapes,
            self.k,
            self.floor,
            self.floors_removed
        );
        let mut classes: Vec<&str> = Vec::new();
        let mut methods: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !classes.contains(&r.class.as_str()) {
                classes.push(&r.class);
            }
            if !methods.contains(&r.method.as_str()) {
                methods.push(&r.method);
            }
        }
        let _ = writeln!(
            s,
            "Surface metrics at 128³ in voxels of 128³, on the isosurfaces at the pipeline's \
             mesh level (output, truth and observed surface alike; see `quality` in the \
             code docs).\n"
        );
        let mut tables = vec![
            ("ℓ1 at 128³ (voxels of 128³)".to_string(), "l1_128"),
            ("ℓ1 at 32³ (voxels of 32³)".to_string(), "l1_32"),
        ];
        tables.extend(SURFACE_METRICS.iter().map(|(k, t)| (t.to_string(), *k)));
        for (title, pick) in tables {
            let _ = writeln!(s, "## {title}\n");
            let _ = write!(s, "| method |");
            for c in &classes {
                let _ = write!(s, " {c} |");
            }
            let _ = write!(s, "\n|---|");
            for _ in &classes {
                let _ = write!(s, "---:|");
            }
            let _ = writeln!(s);
            for m in &methods {
                let _ = write!(s, "| {m} |");
                for c in &classes {
                    let v = self.row(m, c).and_then(|r| r.metric(pick));
                    let _ = write!(s, " {} |", f(v));
                }
                let _ = writeln!(s);
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s, "## Classification and retrieval\n");
        let _ = writeln!(
            s,
            "| | all | {} |",
            self.classification
                .per_class
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(
            s,
            "|---|---:|{}",
            "---:|".repeat(self.classification.per_class.len())
        );
        for (name, a) in [
            ("classification (partial scan)", &self.classification),
            ("retrieval precision@k (completed scan)", &self.retrieval),
        ] {
            let _ = write!(s, "| {name} | {:.3} |", a.all);
            for c in self.classification.per_class.keys() {
                let _ = write!(
                    s,
                    " {} |",
                    a.per_class.get(c).map_or("–".into(), |v| format!("{v:.3}"))
                );
            }
            let _ = writeln!(s);
        }
        if !self.simplification.is_empty() {
            let _ = writeln!(
                s,
                "\n## Simplification (rows final@N)\n\n| budget | error bound | triangles \
                 before (p50) | after (p50) | error p50 (of the extent) | reached | ms p50 |\n\
                 |---:|---:|---:|---:|---:|---:|---:|"
            );
            for x in &self.simplification {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.0} | {:.0} | {:.4} | {:.0}% | {:.1} |",
                    x.max_triangles,
                    x.max_error,
                    x.median_triangles_before,
                    x.median_triangles_after,
                    x.median_error,
                    100.0 * x.reached,
                    x.median_ms
                );
            }
        }
        let _ = writeln!(s, "\n## Median time per stage (ms)\n");
        let _ = writeln!(s, "| stage | p50 ms |\n|---|---:|");
        let order: Vec<&str> = ["floor"]
            .into_iter()
            .chain(Stage::ALL.iter().map(|s| s.name()))
            .chain(["total"])
            .collect();
        for k in order {
            if let Some(v) = self.timing_ms.get(k) {
                let _ = writeln!(s, "| {k} | {v:.1} |");
            }
        }
        s
    }
}

/// Writes the report as JSON to `path` (and Markdown to `markdown` if given).
pub fn write_report(report: &EvalReport, json: &Path, markdown: Option<&Path>) -> Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    std::fs::write(json, text).with_context(|| format!("writing {}", json.display()))?;
    if let Some(md) = markdown {
        std::fs::write(md, report.to_markdown())
            .with_context(|| format!("writing {}", md.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{CLASSIFIER_FILE, CompleterConfig};

    #[test]
    fn test_models_in_the_database_are_found() {
        use crate::database::DbEntry;
        use crate::dataset::ShapeEntry;
        let entry = |class: &str, model: &str| ShapeEntry {
            class: class.into(),
            model: model.into(),
            df: String::new(),
            df_hi: None,
            scans: Vec::new(),
        };
        let test = [entry("chair", "a"), entry("table", "b"), entry("lamp", "c")];
        let db = [
            DbEntry {
                id: "b".into(),
                class: "table".into(),
            },
            DbEntry {
                id: "a".into(),
                class: "sofa".into(),
            },
        ];
        assert_eq!(database_overlap(&test, &db), ["table/b"]);
        assert!(database_overlap(&test, &[]).is_empty());
    }

    #[test]
    fn plan_is_round_robin_and_limited() {
        let mut m = Manifest::new(1, 32, vec!["a".into(), "b".into()]);
        for (c, n) in [("a", 3), ("b", 1)] {
            m.splits.test.push(crate::dataset::ShapeEntry {
                class: c.into(),
                model: format!("{c}0"),
                df: format!("{c}.df"),
                df_hi: None,
                scans: (0..n).map(|i| format!("{c}{i}.sdf")).collect(),
            });
        }
        assert_eq!(plan(&m, None).len(), 4);
        // A limit of 2 keeps one scan of each class.
        assert_eq!(plan(&m, Some(2)), vec![(0, 0), (1, 0)]);
    }

    #[test]
    fn evaluates_a_small_test_split() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        let spec = crate::datagen::DatasetSpec {
            out: data.clone(),
            train_per_class: 0,
            test_per_class: 1,
            trajectories: 1,
            seed: 91,
            resolution: 32,
            mesh_library: None,
            noise: false,
            library_part: None,
        };
        crate::datagen::generate_dataset(&spec, &|| {}).unwrap();
        let models = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
        let classifier = crate::model::ClassifierModel::load(models.join(CLASSIFIER_FILE)).unwrap();
        let fp = crate::database::fingerprint_file(models.join(CLASSIFIER_FILE)).unwrap();
        let db = dir.path().join("db");
        let bspec = crate::database::BuildSpec {
            per_class: 2,
            ..crate::database::BuildSpec::default_in(&db)
        };
        crate::database::build(&bspec, &classifier, fp, &|| {}).unwrap();
        let c = Completer::open(&CompleterConfig {
            models_dir: models,
            database_dir: db,
        })
        .unwrap();
        let spec = EvalSpec {
            dataset: data,
            limit: Some(4),
            k: 3,
            max_triangles: vec![3000],
            max_simplify_error: None,
            floor: FloorMode::Remove,
        };
        assert_eq!(planned_scans(&spec).unwrap(), 4);
        let r = evaluate(&c, &spec, &|| {}).unwrap();
        assert_eq!(r.scans, 4);
        let all = |m: &str| r.row(m, "all").unwrap().clone();
        // The 3D-EPN is far better than the input alone at 32³, and the synthesis rows
        // have 128³ values only.
        assert!(all("epn-unet-class").l1_32.unwrap() < 0.7 * all("input-only").l1_32.unwrap());
        assert!(all("final").l1_32.is_none() && all("final").l1_128.is_some());
        assert!(all("final").l1_128.unwrap() < all("input-only").l1_128.unwrap());
        assert!(r.timing_ms.contains_key("synthesize_128") && r.timing_ms.contains_key("total"));
        // The surface metrics are there for every method; the constrained final answer
        // keeps the observation.
        for m in METHODS {
            let row = all(m);
            for (k, _) in SURFACE_METRICS {
                let v = row.metric(k).unwrap_or_else(|| panic!("{m}: no {k}"));
                assert!(v.is_finite() && v >= 0.0, "{m} {k} = {v}");
            }
        }
        // (The input alone, upsampled with unknown voxels as far, loses the observed
        // surface next to the unknown: its fidelity is low.)
        assert!(all("final").fidelity.unwrap() > 0.9, "{:?}", all("final"));
        assert!(all("final").fidelity.unwrap() > all("input-only").fidelity.unwrap());
        assert!(
            all("final").free_violation.unwrap() < 0.02,
            "{:?}",
            all("final")
        );
        assert!(all("final").f1_2.unwrap() > all("input-only").f1_2.unwrap());
        // The simplified meshes: scored on the surface only, close to the full ones.
        let small = all("final@3000");
        assert!(small.l1_128.is_none() && small.scans == 4);
        assert!(
            small.f1_2.unwrap() > all("final").f1_2.unwrap() - 0.1,
            "{small:?} vs {:?}",
            all("final")
        );
        let [stats] = r.simplification.as_slice() else {
            panic!("{:?}", r.simplification)
        };
        assert_eq!(stats.max_triangles, 3000);
        assert!(stats.median_triangles_before > 3000.0, "{stats:?}");
        assert!(
            stats.median_triangles_after <= 3000.0 || stats.reached < 1.0,
            "{stats:?}"
        );
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["rows"].as_array().unwrap().len(), 5 * 5);
        let md = r.to_markdown();
        assert!(md.contains("| final |") && md.contains("fidelity"), "{md}");
        assert!(
            md.contains("| final@3000 |") && md.contains("## Simplification"),
            "{md}"
        );
        // A dataset without 128³ targets is refused with a reason.
        let mut m = Manifest::load(&spec.dataset).unwrap();
        for e in &mut m.splits.test {
            e.df_hi = None;
        }
        m.save(&spec.dataset).unwrap();
        let e = evaluate(&c, &spec, &|| {}).unwrap_err();
        assert!(format!("{e:#}").contains("128³ target"), "{e:#}");
    }
}
