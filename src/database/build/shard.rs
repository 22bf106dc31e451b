//! A build spread over machines: [`build_shard`] makes one shard of the plan (every
//! `N`-th planned shape, a database of that slice plus `shard.json`) and
//! [`merge_shards`] checks that all `N` shards of one plan are there and copies their
//! stored shapes back in plan order, which gives the bytes of a single build. Imports
//! `model` (the classifier) and `shard`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::plan::{library_problems, plan, plan_fingerprint, plan_meta, plan_parameters};
use super::writer::{DatabaseWriter, DbMeta, EncodedShape, write_atomically};
use super::{BuildReport, BuildSpec, finish_build, invalid, make_jobs};
use crate::database::{Database, DatabaseError, DbInfo, DbSource};
use crate::model::ClassifierModel;
use crate::shard::Shard;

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
/// same bytes (`database.bin` and `database.json`) as [`build`](super::build()) with the
/// same spec, classifier and library.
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
