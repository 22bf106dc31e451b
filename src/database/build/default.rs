//! The default database, the one the image ships and the service builds on its first
//! start: [`DEFAULT_PER_CLASS`] procedural shapes of every class with seed
//! [`DEFAULT_SEED`] ([`BuildSpec::default_in`]), plus a mesh library's database part
//! when one is given ([`default_spec`]); [`ensure_default`] builds it where a folder
//! holds no database. Imports `model` (the classifier).

use std::path::{Path, PathBuf};

use super::writer::remove_stale_temp_files;
use super::{BuildSpec, build};
use crate::database::{DatabaseError, MANIFEST_FILE, fingerprint_file};
use crate::model::ClassifierModel;

/// Shapes per class of the default database.
pub const DEFAULT_PER_CLASS: usize = 32;
/// Seed of the default database.
pub const DEFAULT_SEED: u64 = 1;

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

/// Removes the temporary files that killed builds left in `dir`
/// ([`remove_stale_temp_files`]), then builds the default database
/// ([`BuildSpec::default_in`]) in `dir` with the classifier at `classifier_path` when
/// `dir` holds none (no `database.json`: the manifest is renamed last, so its absence
/// means "not built"); returns whether it built one. With `library`, the default database also holds that mesh library's
/// models ([`BuildSpec::with_procedural`]; of a library with a fixed split, its
/// database part: the real library of `shapecomplete-train import-catalog`). An
/// existing database is left alone, whatever it holds: opening it
/// ([`Database::open`](crate::database::Database::open)) checks it, and
/// [`check_classifier`](crate::database::Database::check_classifier) whether it matches.
pub fn ensure_default(
    dir: impl AsRef<Path>,
    classifier_path: impl AsRef<Path>,
    library: Option<&Path>,
    tick: &(dyn Fn() + Sync),
) -> Result<bool, DatabaseError> {
    let dir = dir.as_ref();
    // A build killed before its renames (kill -9, an OOM kill, a lost node; this
    // service's first start or a `build-db` over an existing database) leaves its
    // temporary files: they go on every start, each logged.
    remove_stale_temp_files(dir);
    let manifest = dir.join(MANIFEST_FILE);
    let exists = manifest.try_exists().map_err(|source| DatabaseError::Io {
        path: manifest.clone(),
        source,
    })?;
    if exists {
        return Ok(false);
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
