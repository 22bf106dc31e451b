//! Training-pair generation: procedural shapes (or a mesh library) → virtual scans
//! (partial `.sdf`) + exact distance fields (`.df`), laid out like the original 3D-EPN
//! data (`<split>/<class>/<model>__<traj>__.sdf`, `<model>__0__.df`) with a
//! `manifest.json` ([`crate::dataset::Manifest`]).
//!
//! Splits are disjoint by construction: every procedural model's seed comes from
//! [`model_seed`], whose ranges for train, test and the database never overlap.
//!
//! A mesh library with a fixed split ([`crate::sources::split`], the real library of
//! `shapecomplete-train import-catalog`) is scanned one part at a time
//! ([`DatasetSpec::library_part`]): `database` models go to the train split, `validation`
//! or `test` models to the test split (with their 128³ targets, for `eval`), with the
//! same trajectories as every other dataset. Such a library is refused without a part,
//! so its validation and test models never end up in a training split.
//!
//! The scans come from a [`Scanner`]: the virtual scanner ([`VirtualScanner`]) by
//! default, or the service's capture stage (`capture_sim::CaptureScanner`, above this
//! module: `dataset --capture-mix`), whose scans may carry their own target (the exact
//! DF in the capture's frame) and their conditions ([`generate_dataset_by`]).
//!
//! [`generate_dataset_shard`] makes one slice of the same job list (`dataset --shard
//! I/N`, see [`crate::shard`]); [`crate::dataset::merge_shards`] joins the slices.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::conventions::CLASSES;
use crate::dataset::{
    CaptureMix, DatasetShard, HeadingSampling, Manifest, SHARD_FILE, SHARD_VERSION, ScanConditions,
    SceneOptions, ShapeEntry, ShardFailure, ShardModel,
};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::shard::Shard;
use crate::sources::library::{LibraryEntry, MeshLibrary};
use crate::sources::split::{LibraryPart, SPLIT_FILE, SplitFile, part_of};
use crate::{geometry, grid, scan, shapes};

/// Which set a procedural model belongs to. Each owns a disjoint seed range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeedRange {
    Train,
    Test,
    /// Shapes of the retrieval database (never in a train or test split).
    Database,
}

/// Models per range and base seed; a range holds this many models.
pub const RANGE_SPAN: u64 = 1 << 20;

/// The generator seed of model `index` of `range` for a dataset seed `base`:
/// `base · 2²² + range · 2²⁰ + index`. Distinct (range, index) never collide for the
/// same base, and bases never overlap while `index < 2²⁰`.
pub fn model_seed(base: u64, range: SeedRange, index: u64) -> u64 {
    assert!(
        index < RANGE_SPAN,
        "model index {index} exceeds the seed range"
    );
    let r = match range {
        SeedRange::Train => 0,
        SeedRange::Test => 1,
        SeedRange::Database => 2,
    };
    base.wrapping_mul(4 * RANGE_SPAN) + r * RANGE_SPAN + index
}

/// Resolution of the extra target written for test shapes (`<model>__0__.128.df`).
pub const HIRES_DIM: usize = 128;

/// The number of views of trajectory `traj` (0-based): the six trajectories per model
/// range from a single view to a long arc, so partialness varies as in the paper.
pub fn trajectory_views(traj: usize) -> usize {
    const VIEWS: [usize; 6] = [1, 2, 3, 4, 6, 9];
    VIEWS[traj % VIEWS.len()]
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetSpec {
    pub out: PathBuf,
    pub train_per_class: usize,
    pub test_per_class: usize,
    pub trajectories: usize,
    pub seed: u64,
    pub resolution: usize,
    /// Use this mesh library instead of the procedural generator.
    pub mesh_library: Option<PathBuf>,
    /// Simulate sensor noise in the scans.
    pub noise: bool,
    /// Scan only this part of the mesh library's fixed split
    /// ([`crate::sources::split::part_of`]): `Database` → the train split (at most
    /// `train_per_class` per class), `Validation` / `Test` → the test split (at most
    /// `test_per_class` per class). Required for a library with a `split.json`.
    pub library_part: Option<LibraryPart>,
}

/// Where a model comes from.
#[derive(Debug, Clone)]
enum Source {
    Procedural { class: &'static str, seed: u64 },
    Library(LibraryEntry),
}

#[derive(Debug, Clone)]
struct Job {
    split: &'static str,
    class: String,
    model: String,
    source: Source,
}

/// The result of [`generate_dataset`].
#[derive(Debug)]
pub struct Generated {
    /// The manifest, also written to `out/manifest.json`.
    pub manifest: Manifest,
    /// Library models that could not be loaded or scanned, with the reason.
    pub skipped: Vec<String>,
}

/// One partial scan of a model, as a [`Scanner`] made it.
#[derive(Debug, Clone)]
pub struct MadeScan {
    /// The partial scan (TSDF) at the dataset's resolution.
    pub sdf: Grid<f32>,
    /// The exact DF of the true mesh in the frame `sdf` is in, when that is not the
    /// model's own object frame (then its target is the model's `df`).
    pub target: Option<Grid<f32>>,
    /// The conditions it was made under, to record per scan.
    pub conditions: Option<ScanConditions>,
}

/// How the partial scans of a model are made: the virtual scanner
/// ([`VirtualScanner`], the default) or the service's capture stage
/// (`capture_sim::CaptureScanner`, `dataset --capture-mix`), which sits above this
/// module.
pub trait Scanner: Sync {
    /// The capture mix recorded in the manifest (`None`: the virtual scanner's scans).
    fn mix(&self) -> Option<CaptureMix>;
    /// Scan `t` of a model: `mesh` in the object frame (after its heading),
    /// `model_key` the [`name_hash`] of its id, `seed` the dataset's seed.
    fn scan(
        &self,
        mesh: &Mesh,
        model_key: u64,
        seed: u64,
        t: usize,
        resolution: usize,
    ) -> Result<MadeScan>;
}

/// The virtual scanner of [`scan::virtual_scan`] along trajectory `t`
/// ([`trajectory_views`] views), background carved free, with Kinect noise and a
/// floor when asked.
#[derive(Debug, Clone, Copy)]
pub struct VirtualScanner {
    pub noise: bool,
    pub floor: bool,
}

impl Scanner for VirtualScanner {
    fn mix(&self) -> Option<CaptureMix> {
        None
    }

    fn scan(
        &self,
        mesh: &Mesh,
        model_key: u64,
        seed: u64,
        t: usize,
        resolution: usize,
    ) -> Result<MadeScan> {
        let opts = trajectory_scan_options(model_key, seed, t, resolution, self.noise, self.floor);
        Ok(MadeScan {
            sdf: scan::virtual_scan(mesh, &opts)?.sdf,
            target: None,
            conditions: None,
        })
    }
}

/// The number of models [`generate_dataset`] will make (for a progress bar).
pub fn planned_models(spec: &DatasetSpec) -> Result<usize> {
    Ok(plan_jobs(spec)?.len())
}

/// Generates the dataset in parallel, calling `tick` once per finished model. Library
/// models that fail to load are skipped (and listed); a procedural one failing is an
/// error. Objects at the canonical heading, no floor: [`generate_dataset_with`] for
/// other scenes.
pub fn generate_dataset(spec: &DatasetSpec, tick: &(dyn Fn() + Sync)) -> Result<Generated> {
    generate_dataset_with(spec, &SceneOptions::default(), tick)
}

/// The yaw (degrees, in `[0, 360)`) of model `model` in a dataset of seed `seed` at a
/// random heading: deterministic from both, independent of the job order.
pub fn model_yaw_degrees(seed: u64, model: &str) -> f32 {
    let mut rng = crate::rng::Rng::derive(name_hash(model), &[seed, 0x0079_6177]);
    rng.range(0.0, 360.0) % 360.0
}

/// [`generate_dataset`] in a given scene: with [`HeadingSampling::Random`] every model
/// is turned about +y by [`model_yaw_degrees`] (about its box centre) and fitted into
/// the object frame again before its target DFs and scans are made, as a client's
/// axis-aligned box would fit it; the yaw is recorded in
/// [`Manifest::yaw_degrees`]. With `floor`, the scans see a floor under the object
/// ([`scan::ScanOptions::floor`]); the targets hold the object alone.
pub fn generate_dataset_with(
    spec: &DatasetSpec,
    scene: &SceneOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Generated> {
    let scanner = VirtualScanner {
        noise: spec.noise,
        floor: scene.floor,
    };
    generate_dataset_by(spec, scene, &scanner, tick)
}

/// [`generate_dataset_with`] with the scans made by `scanner` (its mix, if any, in
/// [`Manifest::capture`]; each scan's conditions and own target in its entry).
pub fn generate_dataset_by(
    spec: &DatasetSpec,
    scene: &SceneOptions,
    scanner: &dyn Scanner,
    tick: &(dyn Fn() + Sync),
) -> Result<Generated> {
    let (jobs, library, classes) = prepare(spec)?;
    let results: Vec<Result<(&'static str, ShapeEntry, Option<f32>)>> = jobs
        .par_iter()
        .map(|job| {
            let r = make_model(spec, scene, scanner, job, library.as_ref());
            tick();
            r.map(|(e, yaw)| (job.split, e, yaw))
        })
        .collect();
    let mut manifest = Manifest::new(spec.seed, spec.resolution, classes);
    manifest.scene = *scene;
    manifest.capture = scanner.mix();
    let mut skipped = Vec::new();
    for r in results {
        if let Ok((_, e, Some(yaw))) = &r {
            manifest.yaw_degrees.insert(e.model.clone(), *yaw);
        }
        match r {
            Ok(("train", e, _)) => manifest.splits.train.push(e),
            Ok((_, e, _)) => manifest.splits.test.push(e),
            Err(e) if spec.mesh_library.is_some() => skipped.push(format!("{e:#}")),
            Err(e) => return Err(e),
        }
    }
    manifest.validate()?;
    manifest.save(&spec.out)?;
    Ok(Generated { manifest, skipped })
}

/// Checks the spec, plans the jobs, creates the output folder and opens the library;
/// returns the jobs, the library and the manifest's class list.
fn prepare(spec: &DatasetSpec) -> Result<(Vec<Job>, Option<MeshLibrary>, Vec<String>)> {
    if spec.trajectories == 0 {
        bail!("--trajectories must be at least 1");
    }
    if !crate::conventions::LEVELS.contains(&spec.resolution) {
        bail!("resolution must be one of {:?}", crate::conventions::LEVELS);
    }
    let jobs = plan_jobs(spec)?;
    std::fs::create_dir_all(&spec.out)
        .with_context(|| format!("creating {}", spec.out.display()))?;
    let library = match &spec.mesh_library {
        Some(p) => Some(MeshLibrary::open(p)?),
        None => None,
    };
    let classes: Vec<String> = match &library {
        Some(l) => l.classes().to_vec(),
        None => CLASSES.iter().map(|s| s.to_string()).collect(),
    };
    Ok((jobs, library, classes))
}

/// Generates shard `shard` of the dataset of `spec` into `spec.out`: the planned models
/// `j` with `j mod N = I` ([`Shard::owns`]), their files at the paths a single build
/// gives them, then `shard.json` ([`DatasetShard`], written last through a rename; an
/// old one is removed first). No `manifest.json`: join all `N` shards with
/// [`crate::dataset::merge_shards`], which gives the dataset a single
/// [`generate_dataset_with`] makes. A shard may be empty (more shards than models).
pub fn generate_dataset_shard(
    spec: &DatasetSpec,
    scene: &SceneOptions,
    scanner: &dyn Scanner,
    shard: Shard,
    tick: &(dyn Fn() + Sync),
) -> Result<DatasetShard> {
    let (jobs, library, classes) = prepare(spec)?;
    let record = spec.out.join(SHARD_FILE);
    match std::fs::remove_file(&record) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("removing {}", record.display())),
    }
    let mut parameters = vec![
        format!(
            "kind=dataset, manifest {}",
            crate::dataset::MANIFEST_VERSION
        ),
        format!("built_by=shapecomplete {}", env!("CARGO_PKG_VERSION")),
        format!("seed={}", spec.seed),
        format!("train_per_class={}", spec.train_per_class),
        format!("test_per_class={}", spec.test_per_class),
        format!("trajectories={}", spec.trajectories),
        format!("resolution={}", spec.resolution),
        format!("noise={}", spec.noise),
        format!(
            "mesh_library={}",
            spec.mesh_library
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        ),
        format!(
            "split={}",
            spec.library_part.map(|p| p.to_string()).unwrap_or_default()
        ),
        format!(
            "scene={}",
            serde_json::to_string(scene).expect("scene serialises")
        ),
        format!("classes={}", classes.join(",")),
        format!("planned={}", jobs.len()),
    ];
    let mix = scanner.mix();
    if let Some(m) = &mix {
        parameters.push(format!(
            "capture={}",
            serde_json::to_string(m).expect("the mix serialises")
        ));
    }
    let job_lines = jobs.iter().map(|j| match &j.source {
        Source::Procedural { seed, .. } => {
            format!("{}\t{}\t{}\tprocedural {seed}", j.split, j.class, j.model)
        }
        Source::Library(e) => format!(
            "{}\t{}\t{}\t{} {}",
            j.split,
            j.class,
            j.model,
            e.path.display(),
            std::fs::metadata(&e.path)
                .map(|m| m.len())
                .unwrap_or(u64::MAX)
        ),
    });
    let plan = format!(
        "{:016x}",
        crate::shard::plan_fingerprint(parameters.iter().cloned().chain(job_lines))
    );
    let mine: Vec<(usize, &Job)> = jobs
        .iter()
        .enumerate()
        .filter(|(j, _)| shard.owns(*j))
        .collect();
    let results: Vec<Result<(ShapeEntry, Option<f32>)>> = mine
        .par_iter()
        .map(|(_, job)| {
            let r = make_model(spec, scene, scanner, job, library.as_ref());
            tick();
            r
        })
        .collect();
    let mut models = Vec::new();
    let mut failed = Vec::new();
    for ((j, job), r) in mine.iter().zip(results) {
        match r {
            Ok((entry, yaw_degrees)) => models.push(ShardModel {
                job: *j,
                split: job.split.to_string(),
                entry,
                yaw_degrees,
            }),
            Err(e) if spec.mesh_library.is_some() => failed.push(ShardFailure {
                job: *j,
                why: format!("{e:#}"),
            }),
            Err(e) => return Err(e),
        }
    }
    let out = DatasetShard {
        version: SHARD_VERSION,
        shard,
        plan,
        parameters,
        planned: jobs.len(),
        seed: spec.seed,
        resolution: spec.resolution,
        classes,
        capture: mix,
        scene: *scene,
        models,
        failed,
    };
    out.save(&spec.out)?;
    Ok(out)
}

/// The models to make, in a deterministic order.
fn plan_jobs(spec: &DatasetSpec) -> Result<Vec<Job>> {
    let mut jobs = Vec::new();
    let splits = [
        ("train", spec.train_per_class, SeedRange::Train),
        ("test", spec.test_per_class, SeedRange::Test),
    ];
    match &spec.mesh_library {
        None => {
            if let Some(p) = spec.library_part {
                bail!("a library split ({p}) needs a mesh library (--mesh-library)");
            }
            for (split, n, range) in splits {
                for class in CLASSES {
                    for i in 0..n as u64 {
                        let seed = model_seed(spec.seed, range, i);
                        jobs.push(Job {
                            split,
                            class: class.to_string(),
                            model: format!("{class}_{seed:010}"),
                            source: Source::Procedural { class, seed },
                        });
                    }
                }
            }
        }
        Some(root) => {
            // Library models are split per class by a deterministic shuffle: the first
            // `test_per_class` go to test, the next `train_per_class` to train. With a
            // library part, only that part's models are taken, all into one split.
            let lib = MeshLibrary::open(root)?;
            let has_split = SplitFile::load(root)?.is_some();
            if has_split && spec.library_part.is_none() {
                bail!(
                    "mesh library {} has a fixed split ({SPLIT_FILE}): choose the part to scan \
                     with --split database|validation|test (validation and test models are \
                     never trained on)",
                    root.display()
                );
            }
            for class in lib.classes() {
                let mut entries: Vec<LibraryEntry> = lib
                    .entries_of(class)
                    .iter()
                    .filter(|e| spec.library_part.is_none_or(|p| part_of(&e.model_id) == p))
                    .cloned()
                    .collect();
                let mut rng = crate::rng::Rng::derive(spec.seed, &[0x11b]);
                for i in (1..entries.len()).rev() {
                    let j = rng.int(0, i as i64) as usize;
                    entries.swap(i, j);
                }
                let (n_test, n_train) = match spec.library_part {
                    None => (spec.test_per_class, spec.train_per_class),
                    Some(LibraryPart::Database) => (0, spec.train_per_class),
                    Some(_) => (spec.test_per_class, 0),
                };
                let (test, rest) = entries.split_at(n_test.min(entries.len()));
                let train = &rest[..n_train.min(rest.len())];
                for (split, set) in [("train", train), ("test", test)] {
                    for e in set {
                        jobs.push(Job {
                            split,
                            class: e.class.clone(),
                            model: e.model_id.clone(),
                            source: Source::Library(e.clone()),
                        });
                    }
                }
            }
        }
    }
    Ok(jobs)
}

/// Makes one model's files; returns its entry and its yaw (degrees) when turned.
fn make_model(
    spec: &DatasetSpec,
    scene: &SceneOptions,
    scanner: &dyn Scanner,
    job: &Job,
    library: Option<&MeshLibrary>,
) -> Result<(ShapeEntry, Option<f32>)> {
    let yaw = match scene.heading {
        HeadingSampling::Canonical => None,
        HeadingSampling::Random => Some(model_yaw_degrees(spec.seed, &job.model)),
    };
    let mesh = model_mesh(&job.source, yaw, library, &job.model)?;
    let dir_rel = Path::new(job.split).join(&job.class);
    let dir = spec.out.join(&dir_rel);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    // Test shapes also get their 128³ target, for the evaluation of the synthesis.
    let hires = job.split == "test" && spec.resolution < HIRES_DIM;
    let levels: Vec<usize> = if hires {
        vec![spec.resolution, HIRES_DIM]
    } else {
        vec![spec.resolution]
    };
    let mut dfs = geometry::exact_df_levels(&mesh, &levels)?;
    let df_hi = if hires {
        let g = dfs.pop().expect("two levels");
        let rel = dir_rel.join(format!("{}__0__.{HIRES_DIM}.df", job.model));
        grid::io::write_grid(spec.out.join(&rel), &g)?;
        Some(rel.to_string_lossy().into_owned())
    } else {
        None
    };
    let df = dfs.pop().expect("one level");
    let df_rel = dir_rel.join(format!("{}__0__.df", job.model));
    grid::io::write_grid(spec.out.join(&df_rel), &df)?;
    let df_rel = df_rel.to_string_lossy().into_owned();
    let mut scans = Vec::with_capacity(spec.trajectories);
    let (mut targets, mut conditions) = (Vec::new(), Vec::new());
    let model_key = name_hash(&job.model);
    for t in 0..spec.trajectories {
        let made = scanner
            .scan(&mesh, model_key, spec.seed, t, spec.resolution)
            .with_context(|| format!("scanning {} trajectory {t}", job.model))?;
        let rel = dir_rel.join(format!("{}__{t}__.sdf", job.model));
        grid::io::write_grid(spec.out.join(&rel), &made.sdf)?;
        scans.push(rel.to_string_lossy().into_owned());
        targets.push(match made.target {
            Some(g) => {
                let rel = dir_rel.join(format!("{}__{t}__.target.df", job.model));
                grid::io::write_grid(spec.out.join(&rel), &g)?;
                Some(rel.to_string_lossy().into_owned())
            }
            None => None,
        });
        conditions.extend(made.conditions);
    }
    // Per-scan targets only when some scan has its own; the others point at `df`.
    let scan_targets = if targets.iter().any(Option::is_some) {
        targets
            .into_iter()
            .map(|t| t.unwrap_or_else(|| df_rel.clone()))
            .collect()
    } else {
        Vec::new()
    };
    if !conditions.is_empty() && conditions.len() != scans.len() {
        bail!(
            "{}: the scanner recorded conditions for only some scans",
            job.model
        );
    }
    let entry = ShapeEntry {
        class: job.class.clone(),
        model: job.model.clone(),
        df: df_rel,
        df_hi,
        scans,
        scan_targets,
        conditions,
    };
    Ok((entry, yaw))
}

/// The mesh of a model in the object frame, as its targets and scans are made from it:
/// generated or loaded, then (with a `yaw`, degrees) turned about +y and fitted into the
/// object frame again. `name` is for the error message.
fn model_mesh(
    source: &Source,
    yaw: Option<f32>,
    library: Option<&MeshLibrary>,
    name: &str,
) -> Result<Mesh> {
    let mut mesh: Mesh = match source {
        Source::Procedural { class, seed } => shapes::generate(class, *seed)?,
        Source::Library(e) => library
            .with_context(|| format!("{name}: a library model needs its mesh library"))?
            .load(e)?,
    };
    if let Some(yaw) = yaw {
        mesh.rotate_yaw(yaw.to_radians());
        mesh.normalize_to_object_frame()
            .with_context(|| format!("fitting {name} after turning it"))?;
    }
    Ok(mesh)
}

/// The scan options of trajectory `t` of a model (`model_key` = [`name_hash`] of its id)
/// in a dataset of seed `seed`.
fn trajectory_scan_options(
    model_key: u64,
    seed: u64,
    t: usize,
    resolution: usize,
    noise: bool,
    floor: bool,
) -> scan::ScanOptions {
    scan::ScanOptions {
        views: trajectory_views(t),
        seed: crate::rng::Rng::derive(model_key, &[seed, t as u64]).next_u64(),
        resolution,
        noise: noise.then(scan::NoiseModel::default),
        floor,
        ..Default::default()
    }
}

/// A test (or train) model of a dataset made again from its source: its mesh in the
/// object frame and, per trajectory, the scan options that made its scans. Only
/// [`regenerate`] makes one, and only when the stored scan it checks is reproduced.
#[derive(Debug, Clone)]
pub struct Regenerated {
    /// The model's mesh in the object frame (the truth its targets were computed from).
    pub mesh: Mesh,
    /// Whether the scans were made with sensor noise (found by reproducing them).
    pub noise: bool,
    /// The dataset seed and scene the model's scans were made with.
    pub seed: u64,
    pub scene: SceneOptions,
    /// [`name_hash`] of the model's original id (before a merge renamed it).
    model_key: u64,
}

impl Regenerated {
    /// The virtual scan of trajectory `t` as the dataset made it (frames kept), when
    /// it reproduces `stored` (the scan's grid as read from the dataset) bit for bit.
    pub fn reproduce(
        &self,
        t: usize,
        stored: &crate::grid::Grid<f32>,
    ) -> Result<Option<scan::VirtualScan>> {
        let opts = trajectory_scan_options(
            self.model_key,
            self.seed,
            t,
            stored.dims()[0],
            self.noise,
            self.scene.floor,
        );
        let s = scan::virtual_scan(&self.mesh, &opts)?;
        let same = s.sdf.dims() == stored.dims()
            && s.sdf
                .data()
                .iter()
                .zip(stored.data())
                .all(|(a, b)| a.to_bits() == b.to_bits());
        Ok(same.then_some(s))
    }
}

/// Makes test entry `entry` of the dataset `manifest` again from its source (a
/// procedural model from the seed in its id, `<class>_<seed>`; a library model from
/// `library` by its id), with the heading it was turned by, and checks it by
/// reproducing its scan `check_scan` (index into `entry.scans`) against `stored`, that
/// scan's grid as read from the dataset: with and without sensor noise, the one that
/// reproduces it bit for bit wins, and comes back with the model. `Ok(None)` when
/// neither does (or the source is not at hand): the model cannot be regenerated
/// faithfully.
pub fn regenerate(
    manifest: &Manifest,
    entry: &ShapeEntry,
    library: Option<&MeshLibrary>,
    check_scan: usize,
    stored: &crate::grid::Grid<f32>,
) -> Result<Option<(Regenerated, scan::VirtualScan)>> {
    // A merged dataset: the part whose folder holds the entry's files has its seed and
    // scene, and a renamed id (`<id>~<k>`) its original name.
    let part = manifest
        .parts
        .iter()
        .find(|p| entry.df.starts_with(&format!("{}/", p.prefix)));
    let (seed, scene) = part.map_or((manifest.seed, manifest.scene), |p| (p.seed, p.scene));
    let original = match part {
        Some(p) => entry
            .model
            .strip_suffix(&format!("~{}", p.prefix))
            .unwrap_or(&entry.model),
        None => &entry.model,
    };
    let procedural = CLASSES
        .iter()
        .find(|c| **c == entry.class)
        .and_then(|class| {
            let digits = original.strip_prefix(&format!("{class}_"))?;
            (digits.len() == 10 && digits.bytes().all(|b| b.is_ascii_digit()))
                .then(|| digits.parse().ok())
                .flatten()
                .map(|seed| Source::Procedural { class, seed })
        });
    let source = match (procedural, library) {
        (Some(s), _) => s,
        (None, Some(lib)) => match lib
            .entries_of(&entry.class)
            .iter()
            .find(|e| e.model_id == original)
        {
            Some(e) => Source::Library(e.clone()),
            None => return Ok(None),
        },
        (None, None) => return Ok(None),
    };
    let yaw = manifest.yaw_degrees.get(&entry.model).copied();
    let mesh = model_mesh(&source, yaw, library, &entry.model)?;
    let mut r = Regenerated {
        mesh,
        noise: false,
        seed,
        scene,
        model_key: name_hash(original),
    };
    for noise in [false, true] {
        r.noise = noise;
        if let Some(s) = r.reproduce(check_scan, stored)? {
            return Ok(Some((r, s)));
        }
    }
    Ok(None)
}

/// FNV-1a of a model id: trajectory seeds depend on the model, not on its position in
/// the job list.
pub fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_spec(out: &Path, seed: u64) -> DatasetSpec {
        DatasetSpec {
            out: out.to_path_buf(),
            train_per_class: 0,
            test_per_class: 1,
            trajectories: 1,
            seed,
            resolution: 32,
            mesh_library: None,
            noise: false,
            library_part: None,
        }
    }

    fn read(dir: &Path, rel: &str) -> crate::grid::Grid<f32> {
        grid::io::read_grid(dir.join(rel)).unwrap()
    }

    #[test]
    fn random_heading_turns_scans_and_targets_alike_and_records_the_yaw() {
        let tmp = tempfile::tempdir().unwrap();
        let (canon, turned) = (tmp.path().join("c"), tmp.path().join("r"));
        let g0 = generate_dataset(&small_spec(&canon, 5), &|| {}).unwrap();
        let scene = SceneOptions {
            heading: HeadingSampling::Random,
            floor: false,
        };
        let g1 = generate_dataset_with(&small_spec(&turned, 5), &scene, &|| {}).unwrap();
        assert!(g0.manifest.yaw_degrees.is_empty());
        let m = Manifest::load(&turned).unwrap();
        assert_eq!(m, g1.manifest);
        assert_eq!(m.scene, scene);
        assert_eq!(m.yaw_degrees.len(), m.splits.test.len());
        let mut differ = 0;
        for (e0, e1) in g0.manifest.splits.test.iter().zip(&m.splits.test) {
            assert_eq!(e0.model, e1.model);
            let yaw = m.yaw_of(&e1.model);
            assert!((0.0..360.0).contains(&yaw));
            assert_eq!(yaw, model_yaw_degrees(5, &e1.model));
            let (df0, df1) = (read(&canon, &e0.df), read(&turned, &e1.df));
            if df0
                .data()
                .iter()
                .zip(df1.data())
                .any(|(a, b)| (a - b).abs() > 1.0)
            {
                differ += 1;
            }
            // Scan and target agree: the observed surface lies on the target's surface.
            let sdf = read(&turned, &e1.scans[0]);
            let (mut near, mut n) = (0, 0);
            for (&s, &d) in sdf.data().iter().zip(df1.data()) {
                if crate::conventions::is_known(s) && s.abs() < 0.5 {
                    n += 1;
                    near += (d < 1.5) as usize;
                }
            }
            // (A thin lamp seen edge-on shows only ~20 surface voxels.)
            assert!(
                n >= 10 && near as f32 > 0.95 * n as f32,
                "{}: {near}/{n}",
                e1.model
            );
        }
        // Yaws are spread, so (nearly) every turned target differs from its canonical one.
        assert!(differ >= 6, "{differ} of 8 targets changed");
        let mut yaws: Vec<f32> = m.yaw_degrees.values().copied().collect();
        yaws.sort_by(f32::total_cmp);
        assert!(yaws.last().unwrap() - yaws[0] > 90.0, "{yaws:?}");
    }

    #[test]
    fn a_floor_shows_in_the_scan_but_not_in_the_target() {
        let tmp = tempfile::tempdir().unwrap();
        let (plain, floor) = (tmp.path().join("p"), tmp.path().join("f"));
        let g0 = generate_dataset(&small_spec(&plain, 6), &|| {}).unwrap();
        let scene = SceneOptions {
            heading: HeadingSampling::Canonical,
            floor: true,
        };
        let g1 = generate_dataset_with(&small_spec(&floor, 6), &scene, &|| {}).unwrap();
        assert!(Manifest::load(&floor).unwrap().scene.floor);
        for (e0, e1) in g0.manifest.splits.test.iter().zip(&g1.manifest.splits.test) {
            // The target is the object alone, the same with or without the floor.
            assert_eq!(read(&plain, &e0.df).data(), read(&floor, &e1.df).data());
            let df = read(&floor, &e1.df);
            // Observed surface far from the object: the floor's slab.
            let far_surface = |sdf: &crate::grid::Grid<f32>| {
                sdf.data()
                    .iter()
                    .zip(df.data())
                    .filter(|&(&s, &d)| {
                        crate::conventions::is_known(s) && s.abs() < 1.0 && d >= 2.5
                    })
                    .count()
            };
            let (a, b) = (
                far_surface(&read(&plain, &e0.scans[0])),
                far_surface(&read(&floor, &e1.scans[0])),
            );
            assert!(
                a < 10,
                "{}: {a} far surface voxels without a floor",
                e0.model
            );
            assert!(b > 100, "{}: only {b} floor voxels", e1.model);
            // ... and it is horizontal: one or two layers of y.
            let sdf = read(&floor, &e1.scans[0]);
            let mut ys = std::collections::BTreeSet::new();
            for z in 0..32 {
                for y in 0..32 {
                    for x in 0..32 {
                        let s = *sdf.get(x, y, z);
                        if crate::conventions::is_known(s)
                            && s.abs() < 1.0
                            && *df.get(x, y, z) >= 2.5
                        {
                            ys.insert(y);
                        }
                    }
                }
            }
            assert!(ys.len() <= 2, "{}: floor voxels at y {ys:?}", e1.model);
        }
    }

    #[test]
    fn a_test_model_is_made_again_and_checked_by_its_scan() {
        let tmp = tempfile::tempdir().unwrap();
        let scene = SceneOptions {
            heading: HeadingSampling::Random,
            floor: false,
        };
        let g = generate_dataset_with(&small_spec(tmp.path(), 8), &scene, &|| {}).unwrap();
        let m = &g.manifest;
        let (a, b) = (&m.splits.test[0], &m.splits.test[1]);
        let scan_a = read(tmp.path(), &a.scans[0]);
        let (r, s) = regenerate(m, a, None, 0, &scan_a)
            .unwrap()
            .expect("made again");
        assert!(!r.noise && r.seed == 8 && s.frames.len() == trajectory_views(0));
        // The same mesh as the targets were computed from (turned by its yaw).
        let df = geometry::exact_df_levels(&r.mesh, &[32])
            .unwrap()
            .pop()
            .unwrap();
        assert_eq!(df.data(), read(tmp.path(), &a.df).data());
        assert!(r.reproduce(0, &scan_a).unwrap().is_some());
        // Another model's scan is not reproduced; neither is a model of unknown source.
        let scan_b = read(tmp.path(), &b.scans[0]);
        assert!(regenerate(m, a, None, 0, &scan_b).unwrap().is_none());
        let mut unknown = a.clone();
        unknown.model = "not-a-seed".into();
        assert!(regenerate(m, &unknown, None, 0, &scan_a).unwrap().is_none());
    }

    #[test]
    fn seed_ranges_are_disjoint() {
        let mut seen = std::collections::HashSet::new();
        for base in 0..3 {
            for r in [SeedRange::Train, SeedRange::Test, SeedRange::Database] {
                for i in [0, 1, 5000, RANGE_SPAN - 1] {
                    assert!(seen.insert(model_seed(base, r, i)));
                }
            }
        }
    }
}
