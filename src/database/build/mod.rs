//! Building databases: [`build`] (procedural shapes or a mesh library → exact DF
//! pyramids → classifier embeddings) and the lower-level [`DatabaseWriter`]. The parts:
//! `plan.rs` (what a build makes: the spec, the planned shapes, the plan's
//! fingerprint), `shard.rs` (a build spread over machines, and the merge of its
//! shards), `writer.rs` (`database.bin` and `database.json` written atomically) and
//! `default.rs` (the default database). This file makes the planned shapes: generated
//! or loaded, their exact DF pyramids and embeddings. Imports `conventions`, `grid`,
//! `geometry`, `shapes`, `mesh`, `model` and `shard` (and, through the plan, `datagen`,
//! `dataset` and `rng`).

mod default;
mod plan;
mod shard;
mod writer;

pub use default::{DEFAULT_PER_CLASS, DEFAULT_SEED, default_spec, ensure_default};
pub use plan::{BuildSpec, CLASS_SEED_STRIDE, planned_shapes, procedural_seed, test_models_of};
pub use shard::{
    DbShardInfo, FailedJob, SHARD_FILE, SHARD_VERSION, ShardMergeReport, ShardReport, build_shard,
    merge_shards,
};
pub use writer::{DatabaseWriter, DbMeta, ShapeRecord, remove_stale_temp_files};

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::format::LEVEL_COUNT;
use super::{DATA_FILE, DatabaseError, DbInfo, MANIFEST_FILE};
use crate::conventions::LEVELS;
use crate::grid::Pyramid;
use crate::model::ClassifierModel;
use crate::shard::Shard;
use crate::sources::library::MeshLibrary;
use crate::{geometry, shapes};
use plan::{Job, Plan, Source, library_problems, plan, plan_meta};
use writer::{EncodedShape, encode_shape};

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

fn invalid(msg: impl Into<String>) -> DatabaseError {
    DatabaseError::Invalid(msg.into())
}

/// Builds the database of `spec` into `spec.out`: for every planned shape its exact DF
/// pyramid ([`geometry::exact_df_levels`] at 32³, 64³, 128³) and the embedding of its
/// 32³ DF by `classifier` (whose `.onnx` has fingerprint `classifier_fingerprint`, see
/// [`fingerprint_file`](super::fingerprint_file)). Shapes are made in parallel (rayon)
/// and written in plan order, so the files are the same bytes for the same spec and
/// classifier whatever the thread count. `tick` is called once per finished shape.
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
