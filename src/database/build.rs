//! Building databases: [`build`] (procedural shapes or a mesh library → exact DF
//! pyramids → classifier embeddings) and the lower-level [`DatabaseWriter`].

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::format::{self, Header, LEVEL_COUNT, MAX_EMBEDDING_DIM, MAX_NAME_LEN, Record};
use super::{
    DATA_FILE, Database, DatabaseError, DbEntry, DbInfo, DbSource, FORMAT_VERSION, MANIFEST_FILE,
    fingerprint_file,
};
use crate::conventions::{CLASSES, LEVELS, class_id};
use crate::datagen::{RANGE_SPAN, SeedRange, model_seed};
use crate::grid::Pyramid;
use crate::model::ClassifierModel;
use crate::shard::Shard;
use crate::sources::library::{LibraryEntry, MeshLibrary};
use crate::{geometry, shapes};
use serde::{Deserialize, Serialize};

/// Shapes per class of the default database.
pub const DEFAULT_PER_CLASS: usize = 32;
/// Seed of the default database.
pub const DEFAULT_SEED: u64 = 1;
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

/// What [`build`] makes.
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

impl BuildSpec {
    /// The default database in `out`: [`DEFAULT_PER_CLASS`] procedural shapes of every
    /// class, seed [`DEFAULT_SEED`].
    pub fn default_in(out: impl Into<PathBuf>) -> Self {
        BuildSpec {
            out: out.into(),
            per_class: DEFAULT_PER_CLASS,
            seed: DEFAULT_SEED,
            mesh_library: None,
            classes: None,
            exclude: Vec::new(),
            with_procedural: false,
        }
    }
}

/// The result of [`build`].
#[derive(Debug, Clone)]
pub struct BuildReport {
    /// The manifest written (shapes, classes, fingerprint, file length, skipped).
    pub info: DbInfo,
    /// Path of `database.bin`.
    pub data_path: PathBuf,
    /// Path of `database.json`.
    pub manifest_path: PathBuf,
    /// Library models left out because [`BuildSpec::exclude`] names them.
    pub excluded: usize,
}

#[derive(Debug, Clone)]
enum Source {
    Procedural { class_id: usize, seed: u64 },
    Library(LibraryEntry),
}

#[derive(Debug, Clone)]
struct Job {
    id: String,
    class: String,
    source: Source,
}

struct Plan {
    jobs: Vec<Job>,
    classes: Vec<String>,
    library: Option<MeshLibrary>,
    source: DbSource,
    /// Library models left out by [`BuildSpec::exclude`].
    excluded: usize,
}

fn invalid(msg: impl Into<String>) -> DatabaseError {
    DatabaseError::Invalid(msg.into())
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

fn plan(spec: &BuildSpec) -> Result<Plan, DatabaseError> {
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

/// The number of shapes [`build`] will try to make (for a progress bar).
pub fn planned_shapes(spec: &BuildSpec) -> Result<usize, DatabaseError> {
    Ok(plan(spec)?.jobs.len())
}

/// Builds the database of `spec` into `spec.out`: for every planned shape its exact DF
/// pyramid ([`geometry::exact_df_levels`] at 32³, 64³, 128³) and the embedding of its
/// 32³ DF by `classifier` (whose `.onnx` has fingerprint `classifier_fingerprint`, see
/// [`fingerprint_file`]). Shapes are made in parallel (rayon) and written in plan
/// order, so the files are the same bytes for the same spec and classifier whatever
/// the thread count. `tick` is called once per finished shape.
///
/// Procedural shape `i` of class `c` uses the generator seed [`procedural_seed`]`(seed, c,
/// i)` and gets the id `<class>_<seed:010>`. Library meshes are fitted into the object
/// frame; those that cannot be loaded or measured are skipped and listed in
/// [`DbInfo::skipped`] (a procedural shape failing is an error).
pub fn build(
    spec: &BuildSpec,
    classifier: &ClassifierModel,
    classifier_fingerprint: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<BuildReport, DatabaseError> {
    let plan = plan(spec)?;
    let made = make_jobs(
        spec,
        &plan,
        Shard::WHOLE,
        classifier,
        classifier_fingerprint,
        tick,
    )?;
    let mut skipped = library_problems(&plan);
    skipped.extend(made.failed.into_iter().map(|f| f.why));
    finish_build(made.writer, skipped, &spec.out, plan.excluded, false)
}

/// The library's problems found on opening it (the first entries of
/// [`DbInfo::skipped`]).
fn library_problems(plan: &Plan) -> Vec<String> {
    plan.library
        .iter()
        .flat_map(|l| l.problems())
        .map(|(p, why)| format!("{}: {why}", p.display()))
        .collect()
}

/// The shapes of one shard made and written (not finished yet).
struct Made {
    writer: DatabaseWriter,
    /// Plan index of every shape written, in order.
    jobs: Vec<usize>,
    /// The library shapes that failed, in plan order.
    failed: Vec<FailedJob>,
}

/// Makes the jobs of `shard` (in parallel, written in plan order).
fn make_jobs(
    spec: &BuildSpec,
    plan: &Plan,
    shard: Shard,
    classifier: &ClassifierModel,
    classifier_fingerprint: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<Made, DatabaseError> {
    let mut writer = DatabaseWriter::create(
        &spec.out,
        plan_meta(spec, plan, classifier, classifier_fingerprint),
    )?;
    let mine: Vec<(usize, &Job)> = plan
        .jobs
        .iter()
        .enumerate()
        .filter(|(j, _)| shard.owns(*j))
        .collect();
    let mut jobs = Vec::new();
    let mut failed = Vec::new();
    let chunk = (4 * rayon::current_num_threads()).max(16);
    for batch in mine.chunks(chunk) {
        let made: Vec<Result<EncodedShape, DatabaseError>> = batch
            .par_iter()
            .map(|(_, job)| {
                let r = make_shape(job, plan.library.as_ref(), classifier);
                tick();
                r
            })
            .collect();
        for ((j, _), r) in batch.iter().zip(made) {
            match r {
                Ok(e) => {
                    writer.push_encoded(e)?;
                    jobs.push(*j);
                }
                Err(e) if plan.library.is_some() => failed.push(FailedJob {
                    job: *j,
                    why: e.to_string(),
                }),
                Err(e) => return Err(e),
            }
        }
    }
    Ok(Made {
        writer,
        jobs,
        failed,
    })
}

fn plan_meta(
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

/// Refuses an empty database (unless `allow_empty`: a shard), records `skipped` and
/// finishes the writer.
fn finish_build(
    mut writer: DatabaseWriter,
    skipped: Vec<String>,
    out: &Path,
    excluded: usize,
    allow_empty: bool,
) -> Result<BuildReport, DatabaseError> {
    if writer.is_empty() && !allow_empty {
        return Err(DatabaseError::Build(format!(
            "no shape could be built ({} skipped): {}",
            skipped.len(),
            skipped.first().map(String::as_str).unwrap_or("")
        )));
    }
    writer.set_skipped(skipped);
    let info = writer.finish()?;
    Ok(BuildReport {
        info,
        data_path: out.join(DATA_FILE),
        manifest_path: out.join(MANIFEST_FILE),
        excluded,
    })
}

/// File name of a database shard's record ([`DbShardInfo`]), written last.
pub const SHARD_FILE: &str = "shard.json";
/// The version of [`DbShardInfo`] this build reads and writes.
pub const SHARD_VERSION: u32 = 1;

/// A planned shape that could not be made (a library mesh that failed to load or
/// measure), with the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailedJob {
    /// Its index in the plan.
    pub job: usize,
    /// Why (the line [`DbInfo::skipped`] gets).
    pub why: String,
}

/// `shard.json` of a database shard folder ([`build_shard`]). Beside it, the folder
/// holds `database.bin` + `database.json` of the shard's slice (a valid database of
/// those shapes; the service should be pointed at the merged one).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DbShardInfo {
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// Which shard of how many (0-based).
    pub shard: Shard,
    /// The plan fingerprint ([`crate::shard::plan_fingerprint`] of `parameters` and
    /// the whole job list), 16 hex digits: shards merge only with their own plan.
    pub plan: String,
    /// The build parameters, one `name=value` a line: the build seed, shapes per
    /// class, classes, source (library path), classifier fingerprint and embedding
    /// length, and the crate version.
    pub parameters: Vec<String>,
    /// Shapes planned in the whole build (all shards).
    pub planned: usize,
    /// The plan index of each shape of this shard's `database.bin`, in file order.
    pub jobs: Vec<usize>,
    /// This shard's planned shapes that could not be made.
    #[serde(default)]
    pub failed: Vec<FailedJob>,
    /// The library's problems found on opening it (the same in every shard).
    #[serde(default)]
    pub problems: Vec<String>,
    /// Library models left out by [`BuildSpec::exclude`] (in the whole build).
    pub excluded: usize,
    /// The metadata checksum of this shard's `database.bin` (16 hex digits): ties the
    /// record to its database.
    pub meta_checksum: String,
}

/// The result of [`build_shard`].
#[derive(Debug, Clone)]
pub struct ShardReport {
    /// The shard's database (its slice).
    pub build: BuildReport,
    /// What `shard.json` records.
    pub shard: DbShardInfo,
}

/// The parameters and the job lines that make up a plan's fingerprint.
fn plan_parameters(plan: &Plan, meta: &DbMeta) -> Vec<String> {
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

fn plan_fingerprint(plan: &Plan, parameters: &[String]) -> String {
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

/// Builds shard `shard` of the database of `spec` into `spec.out`: the planned shapes
/// `j` with `j mod N = I` ([`Shard::owns`]), as a database of that slice, then
/// `shard.json` ([`DbShardInfo`], written last and atomically: a folder holds a
/// finished shard exactly when it has one; an old one is removed first). A shard may
/// be empty (more shards than shapes). Merge all `N` shards with [`merge_shards`].
pub fn build_shard(
    spec: &BuildSpec,
    shard: Shard,
    classifier: &ClassifierModel,
    classifier_fingerprint: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<ShardReport, DatabaseError> {
    let plan = plan(spec)?;
    let meta = plan_meta(spec, &plan, classifier, classifier_fingerprint);
    let parameters = plan_parameters(&plan, &meta);
    let fingerprint = plan_fingerprint(&plan, &parameters);
    let record = spec.out.join(SHARD_FILE);
    match std::fs::remove_file(&record) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(DatabaseError::Io {
                path: record,
                source,
            });
        }
    }
    let made = make_jobs(spec, &plan, shard, classifier, classifier_fingerprint, tick)?;
    let problems = library_problems(&plan);
    let mut skipped = problems.clone();
    skipped.extend(made.failed.iter().map(|f| f.why.clone()));
    let build = finish_build(made.writer, skipped, &spec.out, plan.excluded, true)?;
    let info = DbShardInfo {
        version: SHARD_VERSION,
        shard,
        plan: fingerprint,
        parameters,
        planned: plan.jobs.len(),
        jobs: made.jobs,
        failed: made.failed,
        problems,
        excluded: plan.excluded,
        meta_checksum: format!("{:016x}", build.info.meta_checksum),
    };
    let mut json = serde_json::to_string_pretty(&info).expect("shard record serialises");
    json.push('\n');
    write_atomically(&spec.out, SHARD_FILE, json.as_bytes())?;
    Ok(ShardReport { build, shard: info })
}

/// Writes `dir/name` through a synced temporary file and a rename.
fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), DatabaseError> {
    let tmp = temp_path(dir, name);
    let write = || -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, dir.join(name))
    };
    write().map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        DatabaseError::Io {
            path: dir.join(name),
            source,
        }
    })?;
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// What [`merge_shards`] did.
#[derive(Debug, Clone)]
pub struct ShardMergeReport {
    /// The merged database's manifest.
    pub info: DbInfo,
    /// The shard count `N`.
    pub shards: usize,
    /// Library models the build left out ([`BuildSpec::exclude`]).
    pub excluded: usize,
}

/// Reads `dir/shard.json`.
fn load_shard(dir: &Path) -> Result<DbShardInfo, DatabaseError> {
    let path = dir.join(SHARD_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(DatabaseError::Build(format!(
                "{} is not a finished database shard: it has no {SHARD_FILE} (build it with \
                 `shapecomplete build-db --shard I/N`; a shard whose build was interrupted has \
                 none, rerun it)",
                dir.display()
            )));
        }
        Err(source) => return Err(DatabaseError::Io { path, source }),
    };
    let info: DbShardInfo = serde_json::from_str(&text).map_err(|e| DatabaseError::Manifest {
        path: path.clone(),
        what: format!("not a valid database shard record: {e}"),
    })?;
    if info.version != SHARD_VERSION {
        return Err(DatabaseError::Manifest {
            path,
            what: format!(
                "shard record version {}, this build reads version {SHARD_VERSION}",
                info.version
            ),
        });
    }
    Ok(info)
}

/// Merges the shard folders of one sharded build ([`build_shard`], all `N`, in any
/// order) into the database folder `out`: checks that they are complete (every shard
/// `0..N` once, one plan, each holding exactly its own planned shapes, each
/// `database.bin` intact and matching its record), then writes the shapes in plan
/// order, copying their stored level blobs and embeddings unchanged. The result has the
/// same bytes (`database.bin` and `database.json`) as [`build`] with the same spec,
/// classifier and library.
pub fn merge_shards(out: &Path, shard_dirs: &[PathBuf]) -> Result<ShardMergeReport, DatabaseError> {
    if shard_dirs.is_empty() {
        return Err(invalid("merge-db: no shard folders given"));
    }
    let records = shard_dirs
        .iter()
        .map(|d| load_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    let order = crate::shard::check_folders(
        shard_dirs,
        records
            .iter()
            .map(|r| (r.shard, r.plan.as_str(), r.parameters.as_slice())),
    )
    .map_err(|e| invalid(format!("merge-db: {e}")))?;
    if let Ok(o) = out.canonicalize()
        && let Some(d) = shard_dirs
            .iter()
            .find(|d| d.canonicalize().is_ok_and(|d| d == o))
    {
        return Err(invalid(format!(
            "merge-db: the output {} is one of the shards ({}); merge into a new folder",
            out.display(),
            d.display()
        )));
    }
    let first = &records[order[0]];
    let n = first.shard.count;
    let mut dbs = Vec::with_capacity(n);
    for &k in &order {
        let (dir, r) = (&shard_dirs[k], &records[k]);
        let db = Database::open(dir)?;
        let bad = |what: String| DatabaseError::Manifest {
            path: dir.join(SHARD_FILE),
            what,
        };
        if r.meta_checksum != format!("{:016x}", db.info().meta_checksum) {
            return Err(bad(format!(
                "describes a database.bin with checksum {}, but the folder's has {:016x} (the \
                 shard was rebuilt or changed after its record was written: rebuild it)",
                r.meta_checksum,
                db.info().meta_checksum
            )));
        }
        if r.planned != first.planned || r.problems != first.problems {
            return Err(bad(format!(
                "disagrees with shard {} on the plan ({} planned shapes, {} library problems \
                 vs {} and {})",
                first.shard,
                r.planned,
                r.problems.len(),
                first.planned,
                first.problems.len()
            )));
        }
        if r.jobs.len() != db.len() {
            return Err(bad(format!(
                "lists {} shapes, its database holds {}",
                r.jobs.len(),
                db.len()
            )));
        }
        let mut done: Vec<usize> = r
            .jobs
            .iter()
            .chain(r.failed.iter().map(|f| &f.job))
            .copied()
            .collect();
        done.sort_unstable();
        let want: Vec<usize> = (0..r.planned).filter(|&j| r.shard.owns(j)).collect();
        if done != want || !r.jobs.windows(2).all(|w| w[0] < w[1]) {
            return Err(bad(format!(
                "shard {} must hold planned shapes {} of {} (every {n}-th from {}), in order; \
                 its record lists others",
                r.shard,
                want.len(),
                r.planned,
                r.shard.index
            )));
        }
        fn other(a: &DbInfo) -> (u64, usize, &[String], &DbSource, u64, usize) {
            (
                a.seed,
                a.per_class,
                &a.classes,
                &a.source,
                a.classifier_fingerprint,
                a.embedding_dim,
            )
        }
        if let Some(d0) = dbs.first()
            && other(db.info()) != other(Database::info(d0))
        {
            return Err(bad(format!(
                "its database's parameters (seed, per class, classes, source, classifier) \
                 differ from shard {}'s",
                first.shard
            )));
        }
        dbs.push(db);
    }
    let info0 = dbs[0].info();
    let mut writer = DatabaseWriter::create(
        out,
        DbMeta {
            seed: info0.seed,
            per_class: info0.per_class,
            classes: info0.classes.clone(),
            source: info0.source.clone(),
            classifier_fingerprint: info0.classifier_fingerprint,
            embedding_dim: info0.embedding_dim,
        },
    )?;
    let mut skipped = first.problems.clone();
    let mut next_shape = vec![0usize; n];
    for j in 0..first.planned {
        let s = j % n;
        let (r, db) = (&records[order[s]], &dbs[s]);
        if r.jobs.get(next_shape[s]) == Some(&j) {
            let i = next_shape[s];
            next_shape[s] += 1;
            writer.push_encoded(stored_shape(db, i)?)?;
        } else {
            // Checked above: a job that is not stored is among the failed ones.
            let f =
                r.failed.iter().find(|f| f.job == j).ok_or_else(|| {
                    invalid(format!("merge-db: planned shape {j} is in no shard"))
                })?;
            skipped.push(f.why.clone());
        }
    }
    let excluded = first.excluded;
    let report = finish_build(writer, skipped, out, excluded, false)?;
    Ok(ShardMergeReport {
        info: report.info,
        shards: n,
        excluded,
    })
}

/// Shape `i` of `db` as stored (level blobs and embedding), ready to append.
fn stored_shape(db: &Database, i: usize) -> Result<EncodedShape, DatabaseError> {
    let e = db.entry(i).ok_or(DatabaseError::ShapeIndex {
        index: i,
        len: db.len(),
    })?;
    let level = |l: usize| db.raw_level(i, l).map(|(b, n)| (b.to_vec(), n));
    Ok(EncodedShape {
        id: e.id.clone(),
        class: e.class.clone(),
        blobs: [level(0)?, level(1)?, level(2)?],
        embedding: db.embedding(i).expect("index checked").to_vec(),
    })
}

fn make_shape(
    job: &Job,
    library: Option<&MeshLibrary>,
    classifier: &ClassifierModel,
) -> Result<EncodedShape, DatabaseError> {
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        DatabaseError::Build(format!("{} ({}): {what}: {e}", job.id, job.class))
    };
    let mesh = match &job.source {
        Source::Procedural { class_id, seed } => {
            shapes::generate_class(*class_id, *seed).map_err(|e| fail("generating", &e))?
        }
        Source::Library(entry) => library
            .expect("library plan has a library")
            .load(entry)
            .map_err(|e| fail("loading", &e))?,
    };
    let levels =
        geometry::exact_df_levels(&mesh, &LEVELS).map_err(|e| fail("distance field", &e))?;
    let levels: [_; LEVEL_COUNT] = levels.try_into().expect("three levels asked for");
    let pyramid = Pyramid::new(levels).map_err(|e| fail("distance field", &e))?;
    let (_, embedding) = classifier
        .classify(&pyramid.levels()[0], true)
        .map_err(|e| fail("classifier", &e))?;
    encode_shape(&ShapeRecord {
        id: job.id.clone(),
        class: job.class.clone(),
        pyramid,
        embedding,
    })
}

/// Everything a [`DatabaseWriter`] needs besides the shapes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DbMeta {
    /// Build seed (recorded in the manifest).
    pub seed: u64,
    /// Shapes per class asked for (recorded in the manifest).
    pub per_class: usize,
    /// The classes; every shape's class must be one of them.
    pub classes: Vec<String>,
    /// Where the shapes come from.
    pub source: DbSource,
    /// FNV-1a 64 of the classifier `.onnx` that computed the embeddings.
    pub classifier_fingerprint: u64,
    /// Length of every embedding (1..=128).
    pub embedding_dim: usize,
}

/// One shape to write: id, class, DF pyramid and classifier embedding.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeRecord {
    /// Shape id (non-empty, at most 65535 bytes).
    pub id: String,
    /// Class name (one of [`DbMeta::classes`]).
    pub class: String,
    /// The exact DF pyramid.
    pub pyramid: Pyramid,
    /// The classifier embedding of the 32³ level.
    pub embedding: Vec<f32>,
}

/// A shape quantised and encoded, ready to append.
#[derive(Debug)]
pub(crate) struct EncodedShape {
    id: String,
    class: String,
    blobs: [(Vec<u8>, u32); LEVEL_COUNT],
    embedding: Vec<f32>,
}

fn encode_shape(rec: &ShapeRecord) -> Result<EncodedShape, DatabaseError> {
    for (what, s) in [("id", &rec.id), ("class", &rec.class)] {
        if s.is_empty() || s.len() > MAX_NAME_LEN {
            return Err(invalid(format!(
                "shape {what} {s:?} must be 1..={MAX_NAME_LEN} bytes"
            )));
        }
    }
    if let Some(i) = rec.embedding.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "shape {}: embedding value {i} is not finite",
            rec.id
        )));
    }
    let blobs = std::array::from_fn(|l| {
        let layout = format::LevelLayout {
            dim: LEVELS[l],
            brick: format::WRITER_BRICKS[l] as usize,
        };
        format::encode_level(&rec.pyramid.levels()[l], layout)
    });
    Ok(EncodedShape {
        id: rec.id.clone(),
        class: rec.class.clone(),
        blobs,
        embedding: rec.embedding.clone(),
    })
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn temp_path(dir: &Path, name: &str) -> PathBuf {
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// A temporary file untouched for this long is stale whoever wrote it (a build writes
/// its data file continuously and renames both files within seconds of the last write).
const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(3600);

/// The writer's process id if `file_name` is one of [`temp_path`]'s names.
fn temp_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let rest = [DATA_FILE, MANIFEST_FILE, SHARD_FILE]
        .iter()
        .find_map(|n| rest.strip_prefix(n)?.strip_prefix('.'))?;
    let (pid, n) = rest.split_once('.')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Removes the temporary files that a build killed before its rename left in `dir`: those
/// of a process that no longer runs on this machine (Linux: no `/proc/<pid>`), and any
/// untouched for [`STALE_TEMP_AGE`] (a writer on another machine sharing the folder).
/// Returns how many were removed; a folder that cannot be listed removes nothing.
pub fn remove_stale_temp_files(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let proc_fs = Path::new("/proc/self").exists();
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temp_owner) else {
            continue;
        };
        let dead =
            proc_fs && pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists();
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > STALE_TEMP_AGE);
        if (dead || old) && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Writes a database folder shape by shape: `database.bin` goes to a temporary file
/// that [`finish`](Self::finish) completes and renames into place, then
/// `database.json` likewise. Dropping an unfinished writer removes its temporary file.
pub struct DatabaseWriter {
    dir: PathBuf,
    tmp: PathBuf,
    file: Option<BufWriter<File>>,
    meta: DbMeta,
    names: Vec<u8>,
    embeddings: Vec<u8>,
    index: Vec<u8>,
    shapes: Vec<DbEntry>,
    seen: HashSet<(String, String)>,
    data_len: u64,
    skipped: Vec<String>,
}

impl std::fmt::Debug for DatabaseWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatabaseWriter")
            .field("dir", &self.dir)
            .field("shapes", &self.shapes.len())
            .finish()
    }
}

impl DatabaseWriter {
    /// Starts a database in folder `dir` (created if missing).
    pub fn create(dir: impl AsRef<Path>, meta: DbMeta) -> Result<Self, DatabaseError> {
        let dir = dir.as_ref().to_path_buf();
        if meta.embedding_dim == 0 || meta.embedding_dim > MAX_EMBEDDING_DIM {
            return Err(invalid(format!(
                "embedding length {} is out of range (the database holds 1..={MAX_EMBEDDING_DIM})",
                meta.embedding_dim
            )));
        }
        if meta.classes.is_empty() {
            return Err(invalid("the class list is empty"));
        }
        std::fs::create_dir_all(&dir).map_err(|source| DatabaseError::Io {
            path: dir.clone(),
            source,
        })?;
        let tmp = temp_path(&dir, DATA_FILE);
        let io = |source| DatabaseError::Io {
            path: tmp.clone(),
            source,
        };
        let mut file = BufWriter::with_capacity(1 << 20, File::create(&tmp).map_err(io)?);
        file.write_all(&[0u8; format::HEADER_LEN]).map_err(io)?;
        Ok(DatabaseWriter {
            dir,
            tmp,
            file: Some(file),
            meta,
            names: Vec::new(),
            embeddings: Vec::new(),
            index: Vec::new(),
            shapes: Vec::new(),
            seen: HashSet::new(),
            data_len: 0,
            skipped: Vec::new(),
        })
    }

    /// Number of shapes written so far.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// Whether no shape was written yet.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Records skipped inputs in the manifest.
    pub fn set_skipped(&mut self, skipped: Vec<String>) {
        self.skipped = skipped;
    }

    /// Quantises and appends one shape.
    pub fn push(&mut self, shape: &ShapeRecord) -> Result<(), DatabaseError> {
        let e = encode_shape(shape)?;
        self.push_encoded(e)
    }

    pub(crate) fn push_encoded(&mut self, e: EncodedShape) -> Result<(), DatabaseError> {
        if e.embedding.len() != self.meta.embedding_dim {
            return Err(invalid(format!(
                "shape {}: embedding has {} values, the database's have {}",
                e.id,
                e.embedding.len(),
                self.meta.embedding_dim
            )));
        }
        if !self.meta.classes.contains(&e.class) {
            return Err(invalid(format!(
                "shape {}: class {:?} is not one of the database's classes {:?}",
                e.id, e.class, self.meta.classes
            )));
        }
        if !self.seen.insert((e.class.clone(), e.id.clone())) {
            return Err(invalid(format!(
                "shape {} of class {} is already in the database",
                e.id, e.class
            )));
        }
        if self.shapes.len() >= u32::MAX as usize {
            return Err(invalid("too many shapes for one database"));
        }
        let file = self.file.as_mut().expect("writer not finished");
        let tmp = &self.tmp;
        for (blob, bricks) in &e.blobs {
            let rec = Record {
                offset: format::HEADER_LEN as u64 + self.data_len,
                len: u32::try_from(blob.len()).expect("a level blob is at most 2 MiB"),
                bricks: *bricks,
                checksum: format::checksum(blob),
            };
            file.write_all(blob).map_err(|source| DatabaseError::Io {
                path: tmp.clone(),
                source,
            })?;
            self.data_len += blob.len() as u64;
            self.index.extend_from_slice(&rec.encode());
        }
        format::encode_names(&mut self.names, &e.id, &e.class);
        for v in &e.embedding {
            self.embeddings.extend_from_slice(&v.to_le_bytes());
        }
        self.shapes.push(DbEntry {
            id: e.id,
            class: e.class,
        });
        Ok(())
    }

    /// Writes the names, embeddings, index and header, syncs the file and renames it to
    /// `database.bin`, then writes `database.json` the same way. Returns the manifest.
    pub fn finish(mut self) -> Result<DbInfo, DatabaseError> {
        let mut file = self.file.take().expect("writer not finished");
        let tmp = self.tmp.clone();
        let io = |source| DatabaseError::Io {
            path: tmp.clone(),
            source,
        };
        let mut header = Header::layout(
            self.shapes.len() as u32,
            self.meta.embedding_dim as u32,
            self.meta.classifier_fingerprint,
            self.data_len,
            self.names.len() as u64,
        );
        let head = header.encode();
        header.meta_checksum =
            Header::compute_checksum(&head, &self.names, &self.embeddings, &self.index);
        file.write_all(&self.names).map_err(io)?;
        file.write_all(&self.embeddings).map_err(io)?;
        file.write_all(&self.index).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        file.write_all(&header.encode()).map_err(io)?;
        let file = file.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        let written = file.metadata().map_err(io)?.len();
        if written != header.file_len {
            return Err(DatabaseError::Build(format!(
                "{}: wrote {written} bytes, the layout needs {}",
                tmp.display(),
                header.file_len
            )));
        }
        drop(file);
        let info = DbInfo {
            version: FORMAT_VERSION,
            seed: self.meta.seed,
            per_class: self.meta.per_class,
            classes: self.meta.classes.clone(),
            source: self.meta.source.clone(),
            classifier_fingerprint: self.meta.classifier_fingerprint,
            embedding_dim: self.meta.embedding_dim,
            levels: LEVELS.to_vec(),
            file_len: header.file_len,
            meta_checksum: header.meta_checksum,
            shapes: std::mem::take(&mut self.shapes),
            skipped: std::mem::take(&mut self.skipped),
        };
        let mut json = serde_json::to_string_pretty(&info).expect("manifest serialises");
        json.push('\n');
        let tmp_json = temp_path(&self.dir, MANIFEST_FILE);
        let write_json = || -> std::io::Result<()> {
            let mut f = File::create(&tmp_json)?;
            f.write_all(json.as_bytes())?;
            f.sync_all()
        };
        if let Err(source) = write_json() {
            let _ = std::fs::remove_file(&tmp_json);
            return Err(DatabaseError::Io {
                path: tmp_json,
                source,
            });
        }
        let bin = self.dir.join(DATA_FILE);
        std::fs::rename(&self.tmp, &bin).map_err(|source| {
            let _ = std::fs::remove_file(&tmp_json);
            DatabaseError::Io {
                path: bin.clone(),
                source,
            }
        })?;
        let manifest = self.dir.join(MANIFEST_FILE);
        std::fs::rename(&tmp_json, &manifest).map_err(|source| {
            let _ = std::fs::remove_file(&tmp_json);
            DatabaseError::Io {
                path: manifest.clone(),
                source,
            }
        })?;
        // Make the renames durable; some filesystems cannot sync a folder, which only
        // weakens durability after a crash, so that is not an error.
        if let Ok(d) = File::open(&self.dir) {
            let _ = d.sync_all();
        }
        Ok(info)
    }
}

impl Drop for DatabaseWriter {
    fn drop(&mut self) {
        // After a successful finish the file was renamed away and this is a no-op.
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Builds the default database ([`BuildSpec::default_in`]) in `dir` with the classifier
/// at `classifier_path` when `dir` holds none (no `database.json`); returns whether it
/// built one. With `library`, the default database also holds that mesh library's
/// models ([`BuildSpec::with_procedural`]; of a library with a fixed split, its
/// database part: the real library of `shapecomplete-train import-catalog`). An
/// existing database is left alone, whatever it holds: opening it
/// ([`Database::open`](super::Database::open)) checks it, and
/// [`check_classifier`](super::Database::check_classifier) whether it matches.
pub fn ensure_default(
    dir: impl AsRef<Path>,
    classifier_path: impl AsRef<Path>,
    library: Option<&Path>,
    tick: &(dyn Fn() + Sync),
) -> Result<bool, DatabaseError> {
    let dir = dir.as_ref();
    let manifest = dir.join(MANIFEST_FILE);
    let exists = manifest.try_exists().map_err(|source| DatabaseError::Io {
        path: manifest.clone(),
        source,
    })?;
    if exists {
        return Ok(false);
    }
    // A build killed before its renames (kill -9, a lost node) leaves only temporary
    // files: the manifest is renamed last, so its absence means "not built".
    let stale = remove_stale_temp_files(dir);
    if stale > 0 {
        tracing::info!(dir = %dir.display(), removed = stale, "removed the temporary files of an interrupted database build");
    }
    let path = classifier_path.as_ref();
    let classifier =
        ClassifierModel::load(path).map_err(|e| DatabaseError::Build(e.to_string()))?;
    let fingerprint = fingerprint_file(path).map_err(|source| DatabaseError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    build(&default_spec(dir, library), &classifier, fingerprint, tick)?;
    Ok(true)
}

/// The spec [`ensure_default`] builds: [`BuildSpec::default_in`], plus `library`'s
/// models when given.
pub fn default_spec(dir: &Path, library: Option<&Path>) -> BuildSpec {
    BuildSpec {
        mesh_library: library.map(Path::to_path_buf),
        with_procedural: library.is_some(),
        ..BuildSpec::default_in(dir)
    }
}
