//! Training-pair generation: procedural shapes (or a mesh library) → virtual scans
//! (partial `.sdf`) + exact distance fields (`.df`), laid out like the original 3D-EPN
//! data (`<split>/<class>/<model>__<traj>__.sdf`, `<model>__0__.df`) with a
//! `manifest.json` ([`crate::dataset::Manifest`]).
//!
//! Splits are disjoint by construction: every procedural model's seed comes from
//! [`model_seed`], whose ranges for train, test and the database never overlap.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::conventions::CLASSES;
use crate::dataset::{Manifest, ShapeEntry};
use crate::mesh::Mesh;
use crate::mesh::library::{LibraryEntry, MeshLibrary};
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

/// The number of models [`generate_dataset`] will make (for a progress bar).
pub fn planned_models(spec: &DatasetSpec) -> Result<usize> {
    Ok(plan_jobs(spec)?.len())
}

/// Generates the dataset in parallel, calling `tick` once per finished model. Library
/// models that fail to load are skipped (and listed); a procedural one failing is an
/// error.
pub fn generate_dataset(spec: &DatasetSpec, tick: &(dyn Fn() + Sync)) -> Result<Generated> {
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
    let results: Vec<Result<(&'static str, ShapeEntry)>> = jobs
        .par_iter()
        .map(|job| {
            let r = make_model(spec, job, library.as_ref());
            tick();
            r.map(|e| (job.split, e))
        })
        .collect();
    let classes: Vec<String> = match &library {
        Some(l) => l.classes().to_vec(),
        None => CLASSES.iter().map(|s| s.to_string()).collect(),
    };
    let mut manifest = Manifest::new(spec.seed, spec.resolution, classes);
    let mut skipped = Vec::new();
    for r in results {
        match r {
            Ok(("train", e)) => manifest.splits.train.push(e),
            Ok((_, e)) => manifest.splits.test.push(e),
            Err(e) if spec.mesh_library.is_some() => skipped.push(format!("{e:#}")),
            Err(e) => return Err(e),
        }
    }
    manifest.validate()?;
    manifest.save(&spec.out)?;
    Ok(Generated { manifest, skipped })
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
            // `test_per_class` go to test, the next `train_per_class` to train.
            let lib = MeshLibrary::open(root)?;
            for class in lib.classes() {
                let mut entries: Vec<LibraryEntry> =
                    lib.entries_of(class).into_iter().cloned().collect();
                let mut rng = crate::rng::Rng::derive(spec.seed, &[0x11b]);
                for i in (1..entries.len()).rev() {
                    let j = rng.int(0, i as i64) as usize;
                    entries.swap(i, j);
                }
                let (test, rest) = entries.split_at(spec.test_per_class.min(entries.len()));
                let train = &rest[..spec.train_per_class.min(rest.len())];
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

fn make_model(spec: &DatasetSpec, job: &Job, library: Option<&MeshLibrary>) -> Result<ShapeEntry> {
    let mesh: Mesh = match &job.source {
        Source::Procedural { class, seed } => shapes::generate(class, *seed)?,
        Source::Library(e) => library.expect("library opened").load(e)?,
    };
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
    let mut scans = Vec::with_capacity(spec.trajectories);
    let model_key = name_hash(&job.model);
    for t in 0..spec.trajectories {
        let opts = scan::ScanOptions {
            views: trajectory_views(t),
            seed: crate::rng::Rng::derive(model_key, &[spec.seed, t as u64]).next_u64(),
            resolution: spec.resolution,
            noise: spec.noise.then(scan::NoiseModel::default),
            ..Default::default()
        };
        let s = scan::virtual_scan(&mesh, &opts)
            .with_context(|| format!("scanning {} trajectory {t}", job.model))?;
        let rel = dir_rel.join(format!("{}__{t}__.sdf", job.model));
        grid::io::write_grid(spec.out.join(&rel), &s.sdf)?;
        scans.push(rel.to_string_lossy().into_owned());
    }
    Ok(ShapeEntry {
        class: job.class.clone(),
        model: job.model.clone(),
        df: df_rel.to_string_lossy().into_owned(),
        df_hi,
        scans,
    })
}

/// FNV-1a of a model id: trajectory seeds depend on the model, not on its position in
/// the job list.
fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
