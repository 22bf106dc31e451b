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
//! metrics of [`crate::quality`] at 128³ in voxels of 128³, against the test shape's
//! **own mesh**, made again from its source ([`crate::datagen::regenerate`], checked by
//! reproducing the stored scan bit for bit; a library model needs
//! [`EvalSpec::mesh_library`]), or, where it cannot be made again, against the 128³
//! DF's isosurface at the mesh level (an offset shell; [`EvalReport::truth_mesh_scans`]
//! says how many scans had the mesh). Each method is scored on its mesh: `final` on
//! the mesh the completion returned ([`crate::pipeline::Completion::mesh`], whatever
//! level or sign the pipeline meshes it at), `epn-unet-class` on the returned coarse
//! mesh, `input-only` and `synth-only` (DFs, not answers of the pipeline) on their 128³
//! DF meshed at [`mesh_iso_level`]. The metrics:
//!
//! * `f1_1`, `f1_2`, `chamfer`: against the truth everywhere;
//! * `observed_precision`, `observed_recall`, `observed_chamfer`: the same at τ = 1,
//!   restricted to the voxels the scan observed (what the constraint keeps, measured
//!   against the object, not against the observation);
//! * `depth_within_half`, `depth_within_1`: the depth measurements themselves (the
//!   pixels of the reproduced frames back-projected, not the TSDF; at most
//!   [`crate::quality::SAMPLES`] of them, evenly strided; with a floor in the scene only
//!   those within 2 voxels of the true surface, which drops the floor) as the share
//!   within 0.5 and 1 voxel of the method's mesh;
//! * `ray_violation`: the share of the method's surface samples lying in front of a
//!   depth reading of some frame, by the ray test
//!   ([`crate::quality::points::ray_violation`], 1 voxel of tolerance; pixels without a
//!   reading are free when the scan carved them, i.e. without noise);
//! * `fidelity`, `free_violation`: **construction checks** of the contract, not
//!   faithfulness: they compare the output with the fused grid the observation
//!   constraint overwrote it with, so every constrained method scores 1 and 0 by
//!   construction.
//!
//! The depth metrics need the frames, so they exist only for scans that were
//! reproduced ([`EvalReport::depth_scans`]). The synthesis rows (`synth-only`, `final`)
//! run under the observation's constraint and the completer's retrieval class filter,
//! as the service does; `synth-only` without the confidence rule
//! ([`SynthesisOptions::max_departure`]), which needs an estimate.
//!
//! With [`EvalSpec::max_triangles`], each budget `N` adds a row `final@N`: the final
//! mesh simplified to `N` triangles as the service's `max_triangles` does
//! ([`crate::mesh::simplify`]), scored by the surface metrics on that mesh (no ℓ1: the
//! simplification changes the mesh, not the DF), and [`EvalReport::simplification`]
//! gives its triangle counts, errors and time.
//!
//! [`frames`] evaluates the API path instead (`eval --frames`): depth frames rendered
//! in several capture styles, fused by the capture stage, scored in world units.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::capture::FloorMode;
use crate::conventions::mesh_iso_level;
use crate::conventions::{COARSE_DIM, TRUNCATION};
use crate::datagen::{HIRES_DIM, Regenerated, regenerate};
use crate::dataset::{Manifest, Split, resolve};
use crate::grid::Grid;
use crate::grid::io::read_grid;
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes;
use crate::mesh::simplify::{Simplification, simplify};
use crate::metrics::{MeanByClass, argmax, try_l1_error};
use crate::pipeline::flow::{self, FlowInput, FlowOptions};
use crate::pipeline::{Completer, CompletionOptions, PartialScan, observed_level};
use crate::quality::points::{DepthView, ray_violation, share_within, subsample};
use crate::quality::{Reference, SurfaceIndex, SurfaceScores, sample_surface};
use crate::scan::VirtualScan;
use crate::sources::library::MeshLibrary;
use crate::synthesis::SynthesisOptions;

pub mod frames;
mod report;

pub use report::write_report;
use report::{write_files, write_table};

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
    /// Precision at τ = 1 of the output in the observed voxels.
    pub observed_precision: Option<f32>,
    /// Recall at τ = 1 of the truth in the observed voxels.
    pub observed_recall: Option<f32>,
    /// Chamfer distance in the observed voxels.
    pub observed_chamfer: Option<f32>,
    /// Share of the depth measurements within 0.5 voxel of the output.
    pub depth_within_half: Option<f32>,
    /// Share of the depth measurements within 1 voxel of the output.
    pub depth_within_1: Option<f32>,
    /// Share of the output surface in front of a depth reading (ray test; 0 is perfect).
    pub ray_violation: Option<f32>,
    /// Construction check: share of the observed surface (the fused grid's) within 2
    /// voxels of the output surface.
    pub fidelity: Option<f32>,
    /// Construction check: share of the output surface in the fused grid's free space.
    pub free_violation: Option<f32>,
    /// Scans evaluated.
    pub scans: usize,
}

/// The columns of [`QualityRow`] after the ℓ1, in order, with their titles.
pub const SURFACE_METRICS: [(&str, &str); 11] = [
    ("f1_1", "F-score at τ = 1 voxel"),
    ("f1_2", "F-score at τ = 2 voxels"),
    ("chamfer", "chamfer distance (voxels, clamped at 3)"),
    (
        "observed_precision",
        "precision at τ = 1 voxel in the observed voxels",
    ),
    (
        "observed_recall",
        "recall at τ = 1 voxel in the observed voxels",
    ),
    (
        "observed_chamfer",
        "chamfer distance in the observed voxels (voxels, clamped at 3)",
    ),
    (
        "depth_within_half",
        "depth measurements within 0.5 voxel of the output (1 is perfect)",
    ),
    (
        "depth_within_1",
        "depth measurements within 1 voxel of the output (1 is perfect)",
    ),
    (
        "ray_violation",
        "output surface in front of a depth reading, ray test (0 is perfect)",
    ),
    (
        "fidelity",
        "construction check: fused grid's surface kept within 2 voxels (1 by construction when constrained)",
    ),
    (
        "free_violation",
        "construction check: output surface in the fused grid's free space (0 by construction when constrained)",
    ),
];

impl QualityRow {
    /// A metric by its name in [`SURFACE_METRICS`] (or `l1_32`, `l1_128`).
    pub fn metric(&self, name: &str) -> Option<f32> {
        match name {
            "l1_32" => self.l1_32,
            "l1_128" => self.l1_128,
            _ => self.surface().into_iter().find(|(k, _)| *k == name)?.1,
        }
    }

    /// The values of [`SURFACE_METRICS`], in order.
    fn surface(&self) -> [(&'static str, Option<f32>); 11] {
        let v = [
            self.f1_1,
            self.f1_2,
            self.chamfer,
            self.observed_precision,
            self.observed_recall,
            self.observed_chamfer,
            self.depth_within_half,
            self.depth_within_1,
            self.ray_violation,
            self.fidelity,
            self.free_violation,
        ];
        std::array::from_fn(|i| (SURFACE_METRICS[i].0, v[i]))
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
    /// Scans scored against the test shape's own mesh (the rest against the 128³ DF's
    /// isosurface at the mesh level).
    pub truth_mesh_scans: usize,
    /// Scans whose depth frames were reproduced (the depth and ray metrics).
    pub depth_scans: usize,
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
    /// The mesh library a library dataset was made from (its models' own meshes are
    /// the truth); procedural models are made again without it.
    pub mesh_library: Option<PathBuf>,
}

/// The test scans to evaluate: `(shape index, scan index)`, round-robin over classes so
/// that a limit keeps every class.
fn plan(manifest: &Manifest, limit: Option<usize>) -> Vec<(usize, usize)> {
    round_robin(manifest, limit, |si, e| {
        (0..e.scans.len()).map(|k| (si, k)).collect()
    })
}

/// The items `items` gives each test shape (index, entry), taken round-robin over the
/// classes (so that a limit keeps every class), at most `limit`, sorted.
fn round_robin<T: Copy + Ord>(
    manifest: &Manifest,
    limit: Option<usize>,
    items: impl Fn(usize, &crate::dataset::ShapeEntry) -> Vec<T>,
) -> Vec<T> {
    let test = manifest.split(Split::Test);
    let mut by_class: BTreeMap<usize, Vec<T>> = BTreeMap::new();
    for (si, e) in test.iter().enumerate() {
        let c = manifest.class_index(&e.class).unwrap_or(usize::MAX);
        by_class.entry(c).or_default().extend(items(si, e));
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

/// Refuses a completer whose database holds test models of the dataset at `dir`.
/// Refuses a test split made by the capture stage (`dataset --capture-mix`): its scans
/// cannot be made again from their trajectories, and each is in the frame its capture
/// chose; evaluate on a virtual scanner's split (`eval --frames` runs the capture stage
/// itself).
fn check_virtual_scans(test: &[crate::dataset::ShapeEntry], dir: &Path) -> Result<()> {
    if let Some(e) = test.iter().find(|e| !e.conditions.is_empty()) {
        bail!(
            "{}: test shape {} was scanned by the capture stage (dataset --capture-mix); \
             evaluate on a dataset made without --capture-mix",
            dir.display(),
            e.model
        );
    }
    Ok(())
}

fn check_database(
    completer: &Completer,
    test: &[crate::dataset::ShapeEntry],
    dir: &Path,
) -> Result<()> {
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
                dir.display(),
                overlap[..overlap.len().min(3)].join(", "),
                if overlap.len() > 3 { ", …" } else { "" },
                dir.display()
            );
        }
    }
    Ok(())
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
    surface: [MeanByClass; 11],
}

impl Sums {
    fn new() -> Self {
        Self {
            l1_32: MeanByClass::new(),
            l1_128: MeanByClass::new(),
            surface: std::array::from_fn(|_| MeanByClass::new()),
        }
    }

    fn add_surface(&mut self, class: &str, s: &SurfaceScores, d: Option<&DepthScores>) {
        let values = [
            Some(s.f1_1),
            Some(s.f1_2),
            Some(s.chamfer),
            Some(s.observed_precision),
            Some(s.observed_recall),
            Some(s.observed_chamfer),
            d.map(|d| d.within_half),
            d.map(|d| d.within_1),
            d.map(|d| d.ray_violation),
            Some(s.fidelity),
            Some(s.free_violation),
        ];
        for (m, v) in self.surface.iter_mut().zip(values) {
            if let Some(v) = v {
                m.add(class, v);
            }
        }
    }
}

/// The depth frames of a reproduced scan as measurements, in voxels of 128³.
struct Measured<'a> {
    /// Back-projected readings (voxels of 128³), at most [`crate::quality::SAMPLES`].
    points: Vec<[f32; 3]>,
    views: Vec<DepthView<'a>>,
    /// The world box of the scan's cube (origin, side).
    origin: [f32; 3],
    side: f32,
}

/// What the depth frames say of one output mesh.
struct DepthScores {
    within_half: f32,
    within_1: f32,
    ray_violation: f32,
}

impl<'a> Measured<'a> {
    /// The reproduced scan's frames; with a floor in the scene, only the readings within
    /// 2 voxels of the truth (`truth`, 128³ voxels) count as the object's. The scanner
    /// carves the rays that hit nothing, so pixels without a reading are free space,
    /// unless noise dropped readings (`noise`): then they count as unknown.
    fn new(scan: &'a VirtualScan, truth: &SurfaceIndex, floor: bool, noise: bool) -> Result<Self> {
        let (origin, size) = scan.world_box;
        let side = size[0];
        let to_voxels = |p: [f32; 3]| -> [f32; 3] {
            std::array::from_fn(|a| (p[a] - origin[a]) / side * HIRES_DIM as f32)
        };
        let views = scan
            .frames
            .iter()
            .map(|f| DepthView::new(f.intrinsics, f.pose, &f.depth, !noise))
            .collect::<Result<Vec<_>, _>>()?;
        let inside = |p: &[f32; 3]| p.iter().all(|v| (0.0..=HIRES_DIM as f32).contains(v));
        let all: Vec<[f32; 3]> = views
            .iter()
            .flat_map(|v| v.points())
            .map(to_voxels)
            .filter(inside)
            .filter(|&p| !floor || truth.distance(p) <= 2.0)
            .collect();
        Ok(Self {
            points: subsample(&all, crate::quality::SAMPLES),
            views,
            origin,
            side,
        })
    }

    /// The scores of an output mesh in voxels of 128³.
    fn score(&self, mesh: &Mesh) -> DepthScores {
        let index = SurfaceIndex::new(mesh, TRUNCATION);
        let d = index.distances(&self.points);
        let world: Vec<[f32; 3]> = sample_surface(mesh, crate::quality::SAMPLES, 0x7a75_5eed)
            .into_iter()
            .map(|p| std::array::from_fn(|a| self.origin[a] + p[a] / HIRES_DIM as f32 * self.side))
            .collect();
        DepthScores {
            within_half: share_within(&d, 0.5),
            within_1: share_within(&d, 1.0),
            ray_violation: ray_violation(&world, &self.views, self.side / HIRES_DIM as f32),
        }
    }
}

/// A mesh in the object frame (`[0, 32]³`) in voxels of 128³ (a power of two: exact).
fn to_hires(mut mesh: Mesh) -> Mesh {
    let f = HIRES_DIM as f32 / COARSE_DIM as f32;
    for p in &mut mesh.positions {
        *p = p.map(|v| v * f);
    }
    mesh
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
    check_virtual_scans(test, &spec.dataset)?;
    check_database(completer, test, &spec.dataset)?;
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
    let (mut truth_mesh_scans, mut depth_scans) = (0usize, 0usize);
    let opts = CompletionOptions {
        resolution: HIRES_DIM,
        k: spec.k,
        include_coarse: true,
        include_df: true,
        ..Default::default()
    };
    let library = match &spec.mesh_library {
        Some(p) => Some(MeshLibrary::open(p)?),
        None => None,
    };

    // synth-only starts from the input alone: there is no 3D-EPN estimate whose
    // disagreement with the neighbours could mean anything, so the confidence rule is off.
    let synth_only = SynthesisOptions {
        max_departure: 0.0,
        ..completer.synthesis_options().clone()
    };
    // The shape being evaluated: index, 32³ and 128³ DFs, the model made again (if it
    // could be) with its mesh in voxels of 128³ and that mesh's index.
    struct Current {
        si: usize,
        gt32: Grid<f32>,
        gt128: Grid<f32>,
        truth: Option<(Regenerated, Mesh, SurfaceIndex)>,
    }
    let mut current: Option<Current> = None;
    for &(si, k) in &jobs {
        let entry = &test[si];
        let sdf_path = &entry.scans[k];
        let sdf = read_grid(resolve(dir, sdf_path))?;
        // The first scan of a shape also checks the model made again.
        let mut reproduced: Option<VirtualScan> = None;
        if current.as_ref().map(|c| c.si) != Some(si) {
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
            let truth = regenerate(&manifest, entry, library.as_ref(), k, &sdf)
                .with_context(|| format!("making {} again", entry.model))?
                .map(|(r, scan)| {
                    reproduced = Some(scan);
                    let mesh = to_hires(r.mesh.clone());
                    let index = SurfaceIndex::new(&mesh, TRUNCATION);
                    (r, mesh, index)
                });
            current = Some(Current {
                si,
                gt32,
                gt128,
                truth,
            });
            shapes.insert(si);
        }
        let Current {
            gt32, gt128, truth, ..
        } = current.as_ref().expect("loaded");
        if reproduced.is_none()
            && let Some((r, _, _)) = truth
        {
            reproduced = r.reproduce(k, &sdf)?;
        }
        let scan = PartialScan::new(sdf, None).with_context(|| sdf_path.clone())?;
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
        let iso = mesh_iso_level(HIRES_DIM);
        let reference = match truth {
            Some((_, mesh, _)) => Reference::from_mesh(mesh, &observed, iso),
            None => Reference::new(gt128, &observed, iso),
        };
        truth_mesh_scans += usize::from(reference.is_exact());
        let measured = match (&reproduced, truth) {
            (Some(vs), Some((r, _, index))) => {
                Some(Measured::new(vs, index, r.scene.floor, r.noise)?)
            }
            _ => None,
        };
        depth_scans += usize::from(measured.is_some());
        let mut record = |m: usize,
                          p32: Option<&Grid<f32>>,
                          p128: Option<&Grid<f32>>,
                          mesh: &Mesh|
         -> Result<()> {
            if let Some(p32) = p32
                && let Some(v) = try_l1_error(sdf, gt32, p32)?
            {
                sums[m].l1_32.add(class, v);
            }
            if let Some(p128) = p128
                && let Some(v) = try_l1_error(sdf, gt128, p128)?
            {
                sums[m].l1_128.add(class, v);
            }
            let depth = measured.as_ref().map(|d| d.score(mesh));
            sums[m].add_surface(
                class,
                &reference.score_mesh(mesh, &observed),
                depth.as_ref(),
            );
            Ok(())
        };
        let up = |g: &Grid<f32>| g.resample_distance([HIRES_DIM; 3], TRUNCATION);

        // input-only
        let inp = input_only(sdf);
        let inp128 = up(&inp);
        record(0, Some(&inp), Some(&inp128), &marching_cubes(&inp128, iso))?;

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
        record(1, None, Some(&s128), &marching_cubes(&s128, iso))?;

        // epn-unet-class and final (the full pipeline above), on the meshes it returned
        // (object frame: a dataset scan has no world box).
        let coarse = done
            .coarse_mesh
            .clone()
            .context("the completion returned no coarse mesh")?;
        record(
            2,
            Some(&done.coarse_df),
            Some(&up(&done.coarse_df)),
            &to_hires(coarse),
        )?;
        let final_df = done
            .df
            .as_ref()
            .context("the completion returned no final DF")?;
        record(3, None, Some(final_df), &to_hires(done.mesh.clone()))?;
        for (j, budget) in budgets.iter().enumerate() {
            let t0 = Instant::now();
            let (mesh, r) = simplify(&done.mesh, budget)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            record(METHODS.len() + j, None, None, &to_hires(mesh))?;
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
                f1_1: surface(0),
                f1_2: surface(1),
                chamfer: surface(2),
                observed_precision: surface(3),
                observed_recall: surface(4),
                observed_chamfer: surface(5),
                depth_within_half: surface(6),
                depth_within_1: surface(7),
                ray_violation: surface(8),
                fidelity: surface(9),
                free_violation: surface(10),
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
        truth_mesh_scans,
        depth_scans,
    })
}

fn check_dims(g: &Grid<f32>, d: usize, path: &str) -> Result<()> {
    if g.dims() != [d, d, d] {
        bail!("{path}: expected a {d}³ distance field, got {:?}", g.dims());
    }
    Ok(())
}

#[cfg(test)]
mod tests;
