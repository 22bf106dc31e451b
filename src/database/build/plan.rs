//! What a build makes: the [`BuildSpec`], the plan it expands into (the procedural
//! seeds and the chosen library models, in file order), the manifest parameters of that
//! plan and its fingerprint, which ties the shards of one build together. Imports
//! `conventions`, `datagen` (the database seed range), `dataset` (a test split to leave
//! out), `mesh` (the library and its fixed split), `model` (the embedding length), `rng`
//! and `shard`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::invalid;
use super::writer::DbMeta;
use crate::conventions::{CLASSES, class_id};
use crate::database::{DatabaseError, DbSource, FORMAT_VERSION};
use crate::datagen::{RANGE_SPAN, SeedRange, model_seed};
use crate::model::ClassifierModel;
use crate::sources::library::{LibraryEntry, MeshLibrary};

/// Procedural shape `i` of class id `c` uses index `c · CLASS_SEED_STRIDE + i` of the
/// database seed range, so classes never share a seed.
pub const CLASS_SEED_STRIDE: u64 = RANGE_SPAN / CLASSES.len() as u64;

/// The generator seed of procedural database shape `i` of class id `class_id` for the
/// build seed `seed`: [`model_seed`]`(seed, SeedRange::Database, class_id · 2¹⁷ + i)`.
/// The database range is disjoint from every train and test split, and a database
/// with more shapes per class extends one with fewer (same seeds first).
pub fn procedural_seed(seed: u64, class_id: usize, i: usize) -> u64 {
    model_seed(
        seed,
        SeedRange::Database,
        class_id as u64 * CLASS_SEED_STRIDE + i as u64,
    )
}

/// What [`build`](super::build()) makes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildSpec {
    /// Database folder (created if missing; an existing database there is replaced).
    pub out: PathBuf,
    /// Shapes per class (a mesh library class with fewer models gives all it has).
    pub per_class: usize,
    /// Build seed: procedural seeds, and the choice of library models.
    pub seed: u64,
    /// Use the meshes of this library (`<class>/<model>.{obj,ply,off,stl}`) instead of
    /// the procedural generator.
    pub mesh_library: Option<PathBuf>,
    /// Restrict to these classes (default: all built-in classes, or all library
    /// classes). The database lists them in the generator's class order
    /// ([`CLASSES`]), or sorted by name for a library, whatever the order given.
    pub classes: Option<Vec<String>>,
    /// Library models to leave out, as `(class, model id)` pairs: typically a dataset's
    /// test split ([`test_models_of`]), so that an evaluation never retrieves the very
    /// shape it is completing. Procedural databases draw their seeds from a range no
    /// dataset uses, so there is nothing to leave out there and this is ignored.
    pub exclude: Vec<(String, String)>,
    /// With a mesh library: also `per_class` procedural shapes of every built-in class
    /// (the library's classes must be built-in ones); the database lists the built-in
    /// classes in the generator's order.
    pub with_procedural: bool,
}

/// The `(class, model id)` pairs of the test split of the dataset in `dir` (for
/// [`BuildSpec::exclude`]).
pub fn test_models_of(dir: &Path) -> Result<Vec<(String, String)>, DatabaseError> {
    let m = crate::dataset::Manifest::load(dir)
        .map_err(|e| DatabaseError::Build(format!("reading the dataset {}: {e}", dir.display())))?;
    Ok(m.split(crate::dataset::Split::Test)
        .iter()
        .map(|e| (e.class.clone(), e.model.clone()))
        .collect())
}

/// Where a planned shape comes from.
#[derive(Debug, Clone)]
pub(super) enum Source {
    Procedural { class_id: usize, seed: u64 },
    Library(LibraryEntry),
}

/// One planned shape: its id, class and source.
#[derive(Debug, Clone)]
pub(super) struct Job {
    pub(super) id: String,
    pub(super) class: String,
    pub(super) source: Source,
}

/// The shapes of a build in file order, its classes and source, and the library they
/// are loaded from.
pub(super) struct Plan {
    pub(super) jobs: Vec<Job>,
    pub(super) classes: Vec<String>,
    pub(super) library: Option<MeshLibrary>,
    pub(super) source: DbSource,
    /// Library models left out by [`BuildSpec::exclude`].
    pub(super) excluded: usize,
}

/// The built-in class ids a procedural build makes (all, or the spec's list).
fn procedural_class_ids(spec: &BuildSpec) -> Result<Vec<usize>, DatabaseError> {
    if spec.per_class as u64 > CLASS_SEED_STRIDE {
        return Err(invalid(format!(
            "at most {CLASS_SEED_STRIDE} procedural shapes per class, asked for {}",
            spec.per_class
        )));
    }
    let ids: Vec<usize> = match &spec.classes {
        None => (0..CLASSES.len()).collect(),
        Some(list) => {
            let mut ids = Vec::new();
            for c in list {
                let id = class_id(c).ok_or_else(|| {
                    invalid(format!(
                        "unknown class {c:?}: the generator has {}",
                        CLASSES.join(", ")
                    ))
                })?;
                ids.push(id);
            }
            ids.sort_unstable();
            ids.dedup();
            ids
        }
    };
    if ids.is_empty() {
        return Err(invalid("the class list is empty"));
    }
    Ok(ids)
}

/// `per_class` procedural shapes of each class in `ids`.
fn procedural_jobs(spec: &BuildSpec, ids: &[usize]) -> Vec<Job> {
    let mut jobs = Vec::new();
    for &c in ids {
        for i in 0..spec.per_class {
            let seed = procedural_seed(spec.seed, c, i);
            jobs.push(Job {
                id: format!("{}_{seed:010}", CLASSES[c]),
                class: CLASSES[c].to_string(),
                source: Source::Procedural { class_id: c, seed },
            });
        }
    }
    jobs
}

pub(super) fn plan(spec: &BuildSpec) -> Result<Plan, DatabaseError> {
    if spec.per_class == 0 {
        return Err(invalid("shapes per class must be at least 1"));
    }
    match &spec.mesh_library {
        None => {
            let ids = procedural_class_ids(spec)?;
            Ok(Plan {
                jobs: procedural_jobs(spec, &ids),
                classes: ids.iter().map(|&c| CLASSES[c].to_string()).collect(),
                library: None,
                source: DbSource::Procedural,
                excluded: 0,
            })
        }
        Some(root) => {
            let lib = MeshLibrary::open(root).map_err(|e| DatabaseError::Build(e.to_string()))?;
            let classes: Vec<String> = match &spec.classes {
                None => lib.classes().to_vec(),
                // A mixed build: the listed classes the library has (the generator
                // makes the others).
                Some(list) if spec.with_procedural => lib
                    .classes()
                    .iter()
                    .filter(|c| list.contains(c))
                    .cloned()
                    .collect(),
                Some(list) => {
                    let mut out: Vec<String> = Vec::new();
                    for c in list {
                        if !lib.classes().contains(c) {
                            return Err(invalid(format!(
                                "class {c:?} has no models in mesh library {} (it has: {})",
                                root.display(),
                                lib.classes().join(", ")
                            )));
                        }
                        if !out.contains(c) {
                            out.push(c.clone());
                        }
                    }
                    out.sort();
                    out
                }
            };
            if classes.is_empty() && !spec.with_procedural {
                return Err(invalid(format!(
                    "mesh library {} has no models",
                    root.display()
                )));
            }
            // A library with a fixed split (the real library): its database part only;
            // validation and test models never go into a retrieval database.
            let split = crate::sources::split::SplitFile::load(root)
                .map_err(|e| DatabaseError::Build(e.to_string()))?;
            let database_part = |e: &LibraryEntry| {
                split.is_none()
                    || crate::sources::split::part_of(&e.model_id)
                        == crate::sources::split::LibraryPart::Database
            };
            let exclude: HashSet<(&str, &str)> = spec
                .exclude
                .iter()
                .map(|(c, m)| (c.as_str(), m.as_str()))
                .collect();
            let mut excluded = 0usize;
            let mut jobs = Vec::new();
            for (ci, class) in classes.iter().enumerate() {
                // Without the excluded models, a deterministic shuffle per class, then
                // the first `per_class`.
                let mut entries: Vec<LibraryEntry> = lib.entries_of(class).to_vec();
                let before = entries.len();
                entries.retain(|e| !exclude.contains(&(e.class.as_str(), e.model_id.as_str())));
                excluded += before - entries.len();
                entries.retain(database_part);
                let mut rng = crate::rng::Rng::derive(spec.seed, &[0xdb, ci as u64]);
                for i in (1..entries.len()).rev() {
                    let j = rng.int(0, i as i64) as usize;
                    entries.swap(i, j);
                }
                entries.truncate(spec.per_class);
                for e in entries {
                    jobs.push(Job {
                        id: e.model_id.clone(),
                        class: e.class.clone(),
                        source: Source::Library(e),
                    });
                }
            }
            let path = root.display().to_string();
            if spec.with_procedural {
                let ids = procedural_class_ids(spec)?;
                if let Some(c) = classes
                    .iter()
                    .find(|c| class_id(c).is_none_or(|id| !ids.contains(&id)))
                {
                    return Err(invalid(format!(
                        "mesh library class {c:?} is not one of the procedural classes built \
                         ({}); a mixed database needs the library's classes among them \
                         (restrict them with --classes)",
                        ids.iter()
                            .map(|&i| CLASSES[i])
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
                let mut all = procedural_jobs(spec, &ids);
                all.extend(jobs);
                return Ok(Plan {
                    jobs: all,
                    classes: ids.iter().map(|&c| CLASSES[c].to_string()).collect(),
                    source: DbSource::ProceduralAndLibrary { path },
                    library: Some(lib),
                    excluded,
                });
            }
            Ok(Plan {
                jobs,
                classes,
                source: DbSource::MeshLibrary { path },
                library: Some(lib),
                excluded,
            })
        }
    }
}

/// The number of shapes [`build`](super::build()) will try to make (for a progress bar).
pub fn planned_shapes(spec: &BuildSpec) -> Result<usize, DatabaseError> {
    Ok(plan(spec)?.jobs.len())
}

/// The library's problems found on opening it (the first entries of
/// [`DbInfo::skipped`](crate::database::DbInfo::skipped)).
pub(super) fn library_problems(plan: &Plan) -> Vec<String> {
    plan.library
        .iter()
        .flat_map(|l| l.problems())
        .map(|(p, why)| format!("{}: {why}", p.display()))
        .collect()
}

pub(super) fn plan_meta(
    spec: &BuildSpec,
    plan: &Plan,
    classifier: &ClassifierModel,
    classifier_fingerprint: u64,
) -> DbMeta {
    DbMeta {
        seed: spec.seed,
        per_class: spec.per_class,
        classes: plan.classes.clone(),
        source: plan.source.clone(),
        classifier_fingerprint,
        embedding_dim: classifier.embedding_dim(),
    }
}

/// The parameters and the job lines that make up a plan's fingerprint.
pub(super) fn plan_parameters(plan: &Plan, meta: &DbMeta) -> Vec<String> {
    vec![
        format!("kind=database, format {FORMAT_VERSION}"),
        format!("built_by=shapecomplete {}", env!("CARGO_PKG_VERSION")),
        format!("seed={}", meta.seed),
        format!("per_class={}", meta.per_class),
        format!("classes={}", meta.classes.join(",")),
        format!(
            "source={}",
            serde_json::to_string(&meta.source).expect("source serialises")
        ),
        format!(
            "classifier_fingerprint={:016x}",
            meta.classifier_fingerprint
        ),
        format!("embedding_dim={}", meta.embedding_dim),
        format!("planned={}", plan.jobs.len()),
    ]
}

pub(super) fn plan_fingerprint(plan: &Plan, parameters: &[String]) -> String {
    let problems = library_problems(plan);
    let jobs = plan.jobs.iter().map(|j| match &j.source {
        Source::Procedural { class_id, seed } => {
            format!("{}\t{}\tprocedural {class_id} {seed}", j.class, j.id)
        }
        // The mesh file's path and length: a library that differs between the shards'
        // machines (another copy, a changed file) makes another plan.
        Source::Library(e) => format!(
            "{}\t{}\t{} {}",
            j.class,
            j.id,
            e.path.display(),
            std::fs::metadata(&e.path)
                .map(|m| m.len())
                .unwrap_or(u64::MAX)
        ),
    });
    let parts = parameters
        .iter()
        .cloned()
        .chain(problems.into_iter().map(|p| format!("problem {p}")))
        .chain(jobs);
    format!("{:016x}", crate::shard::plan_fingerprint(parts))
}
