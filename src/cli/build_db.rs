//! `shapecomplete build-db`: the shape database (or one shard of it) built from
//! procedural shapes and/or a mesh library, indexed by the classifier's embeddings.
//! Imports `database`, `model` (the classifier), `pipeline` (`CLASSIFIER_FILE`) and
//! `shard`.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::progress;
use crate::database;
use crate::pipeline::CLASSIFIER_FILE;
use crate::shard::Shard;

/// The flags of `build-db`.
#[derive(clap::Args, Debug)]
pub struct BuildDbArgs {
    /// Output folder (an existing database there is replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Shapes per class.
    #[arg(long, default_value_t = database::DEFAULT_PER_CLASS)]
    pub per_class: usize,
    /// Build seed.
    #[arg(long, default_value_t = database::DEFAULT_SEED)]
    pub seed: u64,
    /// Use the meshes of this library (<class>/<model>.{obj,ply,off,stl}) instead of
    /// the procedural generator (with --with-procedural: besides it). Your own
    /// library: one folder per class of meshes, fronts towards +z, y up (see
    /// `shapecomplete-train import-catalog`); a library with a split.json gives its
    /// database part only.
    #[arg(long)]
    pub mesh_library: Option<PathBuf>,
    /// With --mesh-library: also --per-class procedural shapes of every class (the
    /// default database's mix: procedural shapes plus the real library's database
    /// part).
    #[arg(long, requires = "mesh_library")]
    pub with_procedural: bool,
    /// Only these classes (comma separated; default: all).
    #[arg(long, value_delimiter = ',')]
    pub classes: Option<Vec<String>>,
    /// Leave out the library models of this dataset's test split (so that
    /// `eval` on it never retrieves the shape it completes; `eval` refuses a
    /// database holding test models).
    #[arg(long)]
    pub exclude_test_of: Option<PathBuf>,
    /// Folder with classifier.onnx (its embeddings index the database).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Build only shard I of N (0-based, e.g. 0/3; I = JOB_COMPLETION_INDEX of an
    /// Indexed Job): every N-th planned shape from the I-th, into OUT as a shard
    /// (its slice + shard.json). Join all N with `merge-db`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
}

impl BuildDbArgs {
    /// The build's spec (reads the test split of `--exclude-test-of`).
    pub fn spec(&self) -> Result<database::BuildSpec> {
        Ok(database::BuildSpec {
            out: self.out.clone(),
            per_class: self.per_class,
            seed: self.seed,
            mesh_library: self.mesh_library.clone(),
            classes: self.classes.clone(),
            exclude: match &self.exclude_test_of {
                Some(d) => database::test_models_of(d)?,
                None => Vec::new(),
            },
            with_procedural: self.with_procedural,
        })
    }
}

/// Runs `build-db`: the whole database, or with `--shard` one shard of it.
pub fn run(a: &BuildDbArgs) -> Result<()> {
    let spec = &a.spec()?;
    let classifier_path = a.models.join(CLASSIFIER_FILE);
    let classifier = crate::model::ClassifierModel::load(&classifier_path)
        .with_context(|| format!("loading the classifier {}", classifier_path.display()))?;
    let fingerprint = database::fingerprint_file(&classifier_path)
        .with_context(|| format!("reading {}", classifier_path.display()))?;
    let planned = database::planned_shapes(spec)?;
    let start = std::time::Instant::now();
    if let Some(shard) = a.shard {
        let pb = progress(shard.share(planned) as u64, "build-db");
        let r = database::build_shard(spec, shard, &classifier, fingerprint, &|| pb.inc(1))?;
        pb.finish();
        eprintln!(
            "wrote shard {shard} to {}: {} of the {planned} planned shapes ({} skipped), {:.1} s; \
             merge all {} shards with `shapecomplete merge-db --out DIR SHARD_DIR...`",
            spec.out.display(),
            r.shard.jobs.len(),
            r.shard.failed.len(),
            start.elapsed().as_secs_f64(),
            shard.count
        );
        return Ok(());
    }
    let pb = progress(planned as u64, "build-db");
    let report = database::build(spec, &classifier, fingerprint, &|| pb.inc(1))?;
    pb.finish();
    let info = &report.info;
    for s in &info.skipped {
        eprintln!("skipped {s}");
    }
    if !spec.exclude.is_empty() {
        eprintln!(
            "left out {} library models named by --exclude-test-of ({} listed)",
            report.excluded,
            spec.exclude.len()
        );
    }
    eprintln!(
        "wrote {} shapes of {} classes ({} skipped) to {}: {:.1} MiB ({:.0} KiB per shape), {:.1} s",
        info.shapes.len(),
        info.classes.len(),
        info.skipped.len(),
        spec.out.display(),
        info.file_len as f64 / (1 << 20) as f64,
        info.file_len as f64 / 1024.0 / info.shapes.len() as f64,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
