//! The training dataset's on-disk layout: a directory with a `manifest.json` that lists,
//! per split, every shape's complete distance field (`.df`) and its partial scans
//! (`.sdf`), with paths relative to the directory.
//!
//! ```json
//! {"version": 1, "seed": 7, "resolution": 32, "classes": ["chair", "table"],
//!  "splits": {
//!    "train": [{"class": "chair", "model": "chair_000017",
//!               "df": "train/chair/chair_000017__0__.df",
//!               "scans": ["train/chair/chair_000017__0__.sdf",
//!                         "train/chair/chair_000017__1__.sdf"]}],
//!    "test": []}}
//! ```
//!
//! The grid files use the `.sdf` / `.df` layout of [`crate::grid::io`]. The class list's
//! order is the networks' class order (index = class id, the order of the classifier's
//! probabilities and of the EPN's class vector). This module only describes and validates
//! the layout; the generator (the `dataset` command) and the trainer's loaders build on it.
//!
//! [`merge`] joins whole datasets (each under its own `<k>/` folder); [`merge_shards`]
//! joins the shards of one sharded build (`dataset --shard I/N`, [`DatasetShard`]) into
//! the dataset a single build makes, file for file.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::temp_file;

/// File name of the manifest inside a dataset directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The manifest format version this crate reads and writes.
pub const MANIFEST_VERSION: u32 = 1;

/// A dataset manifest (see the module docs for the JSON layout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Format version, [`MANIFEST_VERSION`].
    pub version: u32,
    /// Seed the dataset was generated from (provenance; the trainer has its own seed).
    pub seed: u64,
    /// Voxels per side of every grid in the dataset (32 for the EPN).
    pub resolution: usize,
    /// Class names; a shape's class id is its index here.
    pub classes: Vec<String>,
    /// The train and test splits.
    pub splits: Splits,
    /// How the scans were made beyond the defaults (heading, floor); absent in older
    /// manifests and for the default (canonical heading, no floor).
    #[serde(default, skip_serializing_if = "SceneOptions::is_default")]
    pub scene: SceneOptions,
    /// The yaw (degrees about +y, see [`crate::heading`]) each model was turned by
    /// before it was fitted into the object frame, scanned and given its target DF, by
    /// model id; empty at the canonical heading.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub yaw_degrees: std::collections::BTreeMap<String, f32>,
    /// The sources of a merged dataset ([`merge`]); empty for a generated one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<MergedPart>,
}

/// The heading of the objects in a dataset's scans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeadingSampling {
    /// Every object at its canonical heading (front towards +z).
    #[default]
    Canonical,
    /// Every model turned by its own random yaw about +y (deterministic from the
    /// dataset seed and the model id; recorded in [`Manifest::yaw_degrees`]); its
    /// target DFs and all its scans share that yaw.
    Random,
}

impl HeadingSampling {
    /// Parses `canonical` or `random`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "canonical" => Some(Self::Canonical),
            "random" => Some(Self::Random),
            _ => None,
        }
    }
}

/// The scene a dataset's scans were made in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneOptions {
    /// The objects' heading.
    pub heading: HeadingSampling,
    /// A floor under the object was visible to the scanner
    /// ([`crate::scan::ScanOptions::floor`]); the target DFs hold the object alone.
    pub floor: bool,
}

impl SceneOptions {
    /// Canonical heading and no floor.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The splits of a dataset.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Splits {
    /// Shapes to train on (and the retrieval database of the evaluation).
    #[serde(default)]
    pub train: Vec<ShapeEntry>,
    /// Held-out shapes for evaluation.
    #[serde(default)]
    pub test: Vec<ShapeEntry>,
}

/// One shape: its complete DF and the partial scans made of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeEntry {
    /// Class name (one of [`Manifest::classes`]).
    pub class: String,
    /// Model id, unique within the dataset.
    pub model: String,
    /// Relative path of the complete (unsigned) distance field, `.df`.
    pub df: String,
    /// Relative path of the complete DF at 128³ (test shapes of datasets made since the
    /// synthesis evaluation; absent in older datasets and in the train split).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub df_hi: Option<String>,
    /// Relative paths of the partial scans (truncated signed distance fields), `.sdf`.
    pub scans: Vec<String>,
}

/// Which split of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Split {
    /// The training split.
    Train,
    /// The test split.
    Test,
}

impl Split {
    /// The split's name in the manifest.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
        }
    }
}

/// Errors reading, writing or validating a manifest.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The manifest file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The manifest is not valid JSON of the expected shape.
    #[error("{path}: not a valid dataset manifest: {source}")]
    Json {
        /// The file.
        path: String,
        /// The parse error.
        source: serde_json::Error,
    },
    /// The manifest parsed but its content is inconsistent.
    #[error("invalid dataset manifest: {0}")]
    Invalid(String),
}

impl Manifest {
    /// An empty manifest (no shapes yet) for `classes` at `resolution`.
    pub fn new(seed: u64, resolution: usize, classes: Vec<String>) -> Self {
        Manifest {
            version: MANIFEST_VERSION,
            seed,
            resolution,
            classes,
            splits: Splits::default(),
            scene: SceneOptions::default(),
            yaw_degrees: Default::default(),
            parts: Vec::new(),
        }
    }

    /// Reads and validates `dir/manifest.json`.
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let path = dir.as_ref().join(MANIFEST_FILE);
        let name = path.display().to_string();
        let text = std::fs::read_to_string(&path).map_err(|source| DatasetError::Io {
            path: name.clone(),
            source,
        })?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|source| DatasetError::Json { path: name, source })?;
        manifest.validate()?;
        Ok(manifest)
    }

    /// Validates and writes `dir/manifest.json` (pretty-printed, through a temporary
    /// file and a rename, [`crate::temp_file`]), creating `dir`.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), DatasetError> {
        self.validate()?;
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let text = serde_json::to_string_pretty(self).expect("manifest serialises");
        temp_file::write_atomically(dir, MANIFEST_FILE, text.as_bytes())
            .map_err(io(&dir.join(MANIFEST_FILE)))
    }

    /// Checks the version, the resolution, the class list (non-empty, unique names),
    /// every entry's class, unique model ids and that every path is relative and stays
    /// inside the dataset directory.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let bad = |m: String| Err(DatasetError::Invalid(m));
        if self.version != MANIFEST_VERSION {
            return bad(format!(
                "version {} is not supported (this build reads version {MANIFEST_VERSION})",
                self.version
            ));
        }
        if self.resolution == 0 || self.resolution > crate::grid::io::MAX_DIM as usize {
            return bad(format!("resolution {} is out of range", self.resolution));
        }
        if self.classes.is_empty() {
            return bad("the class list is empty".into());
        }
        let mut names = BTreeSet::new();
        for c in &self.classes {
            if c.is_empty() || !names.insert(c.as_str()) {
                return bad(format!("class name {c:?} is empty or listed twice"));
            }
        }
        if self.scene.heading == HeadingSampling::Canonical && !self.yaw_degrees.is_empty() {
            return bad("yaw_degrees: given for a dataset at the canonical heading".into());
        }
        let mut models = BTreeSet::new();
        for split in [Split::Train, Split::Test] {
            for (i, e) in self.split(split).iter().enumerate() {
                let at = || format!("splits.{}[{i}] ({})", split.name(), e.model);
                if !names.contains(e.class.as_str()) {
                    return bad(format!(
                        "{}: class {:?} is not in the class list",
                        at(),
                        e.class
                    ));
                }
                if e.model.is_empty() || !models.insert(e.model.as_str()) {
                    return bad(format!("{}: model id is empty or used twice", at()));
                }
                if let Some(y) = self.yaw_degrees.get(&e.model)
                    && !y.is_finite()
                {
                    return bad(format!("yaw_degrees.{}: must be finite, got {y}", e.model));
                }
                for p in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
                    if !is_inside_relative(p) {
                        return bad(format!(
                            "{}: path {p:?} must be relative and stay inside the dataset",
                            at()
                        ));
                    }
                }
            }
        }
        if let Some(m) = self
            .yaw_degrees
            .keys()
            .find(|m| !models.contains(m.as_str()))
        {
            return bad(format!("yaw_degrees.{m}: no such model in the splits"));
        }
        Ok(())
    }

    /// The yaw (degrees) model `model` was turned by; 0 at the canonical heading.
    pub fn yaw_of(&self, model: &str) -> f32 {
        self.yaw_degrees.get(model).copied().unwrap_or(0.0)
    }

    /// The entries of a split.
    pub fn split(&self, split: Split) -> &[ShapeEntry] {
        match split {
            Split::Train => &self.splits.train,
            Split::Test => &self.splits.test,
        }
    }

    /// Mutable entries of a split (for generators).
    pub fn split_mut(&mut self, split: Split) -> &mut Vec<ShapeEntry> {
        match split {
            Split::Train => &mut self.splits.train,
            Split::Test => &mut self.splits.test,
        }
    }

    /// The class id of a class name.
    pub fn class_index(&self, name: &str) -> Option<usize> {
        self.classes.iter().position(|c| c == name)
    }

    /// Number of partial scans in a split.
    pub fn scan_count(&self, split: Split) -> usize {
        self.split(split).iter().map(|e| e.scans.len()).sum()
    }
}

/// One source of a merged dataset ([`merge`]), recorded in the merged manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MergedPart {
    /// The source directory as given.
    pub source: String,
    /// The folder inside the merged dataset that holds the source's files.
    pub prefix: String,
    /// The source's dataset seed.
    pub seed: u64,
    /// How the source's scans were made.
    #[serde(default)]
    pub scene: SceneOptions,
    /// Training shapes taken from it.
    pub train: usize,
    /// Test shapes taken from it.
    pub test: usize,
}

/// What [`merge`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// Files hard-linked into the merged dataset.
    pub linked: usize,
    /// Files copied (the source is on another file system).
    pub copied: usize,
    /// Model ids renamed because an earlier source used them (`<id>~<k>`).
    pub renamed: usize,
}

/// Merges dataset directories into `out` (which must be new or empty): each source's
/// files go to `out/<k>/...` (hard links where the file system allows, copies
/// otherwise), its train and test entries to the merged splits, in source order. The
/// sources must share the resolution. The class list is the first source's (its order
/// is the networks' class order: put a dataset with every class first), with the
/// classes it lacks appended in the order the later sources list them. A model id an earlier source already used is renamed
/// `<id>~<k>`; yaws keep their model. The merged [`Manifest::scene`] is random heading
/// if any source is, floor if any source has one; [`Manifest::parts`] records each
/// source. The merged seed is the first source's.
pub fn merge(sources: &[PathBuf], out: &Path) -> Result<(Manifest, MergeReport), DatasetError> {
    if sources.is_empty() {
        return Err(DatasetError::Invalid(
            "merge: no source datasets given".into(),
        ));
    }
    if out.exists() {
        let mut entries = std::fs::read_dir(out).map_err(io(out))?;
        if entries.next().is_some() {
            return Err(DatasetError::Invalid(format!(
                "merge: {} exists and is not empty",
                out.display()
            )));
        }
    }
    let loaded = sources
        .iter()
        .map(|s| Manifest::load(s).map(|m| (s, m)))
        .collect::<Result<Vec<_>, _>>()?;
    let first = &loaded[0].1;
    let mut merged = Manifest::new(first.seed, first.resolution, first.classes.clone());
    let mut report = MergeReport {
        linked: 0,
        copied: 0,
        renamed: 0,
    };
    let mut used = BTreeSet::new();
    for (k, (src, m)) in loaded.iter().enumerate() {
        if m.resolution != first.resolution {
            return Err(DatasetError::Invalid(format!(
                "merge: {} has resolution {}, but {} has {} (sources must agree)",
                src.display(),
                m.resolution,
                loaded[0].0.display(),
                first.resolution
            )));
        }
        for c in &m.classes {
            if !merged.classes.contains(c) {
                merged.classes.push(c.clone());
            }
        }
        let prefix = k.to_string();
        let mut place = |rel: &str| -> Result<String, DatasetError> {
            let from = resolve(src, rel);
            let to = out.join(&prefix).join(rel);
            if link_or_copy(&from, &to)? {
                report.linked += 1;
            } else {
                report.copied += 1;
            }
            Ok(format!("{prefix}/{rel}"))
        };
        for split in [Split::Train, Split::Test] {
            for e in m.split(split) {
                let mut model = e.model.clone();
                if used.contains(&model) {
                    model = format!("{}~{k}", e.model);
                    report.renamed += 1;
                }
                used.insert(model.clone());
                let entry = ShapeEntry {
                    class: e.class.clone(),
                    model: model.clone(),
                    df: place(&e.df)?,
                    df_hi: e.df_hi.as_deref().map(&mut place).transpose()?,
                    scans: e.scans.iter().map(|s| place(s)).collect::<Result<_, _>>()?,
                };
                if let Some(y) = m.yaw_degrees.get(&e.model) {
                    merged.yaw_degrees.insert(model, *y);
                }
                merged.split_mut(split).push(entry);
            }
        }
        if m.scene.heading == HeadingSampling::Random {
            merged.scene.heading = HeadingSampling::Random;
        }
        merged.scene.floor |= m.scene.floor;
        merged.parts.push(MergedPart {
            source: src.display().to_string(),
            prefix,
            seed: m.seed,
            scene: m.scene,
            train: m.splits.train.len(),
            test: m.splits.test.len(),
        });
    }
    merged.save(out)?;
    Ok((merged, report))
}

/// File name of a dataset shard's record ([`DatasetShard`]), written last.
pub const SHARD_FILE: &str = "shard.json";
/// The version of [`DatasetShard`] this build reads and writes.
pub const SHARD_VERSION: u32 = 1;

/// `shard.json` of a dataset shard folder (`shapecomplete-train dataset --shard I/N`):
/// the shard's models, with their files at the paths a single build gives them (a shard
/// folder has no `manifest.json`: it is not a dataset until merged with
/// [`merge_shards`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetShard {
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// Which shard of how many (0-based).
    pub shard: crate::shard::Shard,
    /// The plan fingerprint ([`crate::shard::plan_fingerprint`] of `parameters` and the
    /// whole job list), 16 hex digits.
    pub plan: String,
    /// The generator's parameters, one `name=value` a line.
    pub parameters: Vec<String>,
    /// Models planned in the whole build (all shards).
    pub planned: usize,
    /// The merged manifest's seed.
    pub seed: u64,
    /// The merged manifest's resolution.
    pub resolution: usize,
    /// The merged manifest's class list.
    pub classes: Vec<String>,
    /// The merged manifest's scene.
    #[serde(default)]
    pub scene: SceneOptions,
    /// This shard's models, in plan order.
    pub models: Vec<ShardModel>,
    /// This shard's planned models that could not be made.
    #[serde(default)]
    pub failed: Vec<ShardFailure>,
}

/// One model of a [`DatasetShard`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardModel {
    /// Its index in the plan.
    pub job: usize,
    /// `train` or `test`.
    pub split: String,
    /// Its manifest entry (paths relative to the shard folder, the same as in the
    /// merged dataset).
    pub entry: ShapeEntry,
    /// Its yaw at a random heading.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_degrees: Option<f32>,
}

/// A planned model of a shard that could not be made (a library mesh), with the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardFailure {
    /// Its index in the plan.
    pub job: usize,
    /// Why.
    pub why: String,
}

impl DatasetShard {
    /// Reads `dir/shard.json`.
    pub fn load(dir: &Path) -> Result<Self, DatasetError> {
        let path = dir.join(SHARD_FILE);
        let name = path.display().to_string();
        let text = std::fs::read_to_string(&path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                DatasetError::Invalid(format!(
                    "{} is not a finished dataset shard: it has no {SHARD_FILE} (make it with \
                     `shapecomplete-train dataset --shard I/N`; a shard whose build was \
                     interrupted has none, rerun it)",
                    dir.display()
                ))
            } else {
                DatasetError::Io {
                    path: name.clone(),
                    source,
                }
            }
        })?;
        let shard: DatasetShard =
            serde_json::from_str(&text).map_err(|source| DatasetError::Json {
                path: name.clone(),
                source,
            })?;
        if shard.version != SHARD_VERSION {
            return Err(DatasetError::Invalid(format!(
                "{name}: shard record version {}, this build reads version {SHARD_VERSION}",
                shard.version
            )));
        }
        Ok(shard)
    }

    /// Writes `dir/shard.json` through a temporary file and a rename
    /// ([`crate::temp_file`]).
    pub fn save(&self, dir: &Path) -> Result<(), DatasetError> {
        let mut text = serde_json::to_string_pretty(self).expect("shard record serialises");
        text.push('\n');
        temp_file::write_atomically(dir, SHARD_FILE, text.as_bytes())
            .map_err(io(&dir.join(SHARD_FILE)))
    }
}

/// What [`merge_shards`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardMergeReport {
    /// The shard count `N`.
    pub shards: usize,
    /// Files hard-linked into the merged dataset.
    pub linked: usize,
    /// Files copied (the shard is on another file system).
    pub copied: usize,
    /// The planned models that failed, in plan order, with the reason.
    pub skipped: Vec<String>,
}

/// Merges the `N` shard folders of one sharded dataset build (all of them, in any
/// order) into `out` (new or empty): checks that they are complete (every shard `0..N`
/// once, one plan, each holding exactly its own planned models), places every file at
/// the same relative path (hard links where the file system allows, copies otherwise)
/// and writes the manifest with the models in plan order. `out` then holds the same
/// `manifest.json` and files as a single `dataset` build with the same arguments.
pub fn merge_shards(
    shards: &[PathBuf],
    out: &Path,
) -> Result<(Manifest, ShardMergeReport), DatasetError> {
    let invalid = |m: String| DatasetError::Invalid(format!("merge --shards: {m}"));
    if shards.is_empty() {
        return Err(invalid("no shard folders given".into()));
    }
    if out.exists() && std::fs::read_dir(out).map_err(io(out))?.next().is_some() {
        return Err(invalid(format!(
            "{} exists and is not empty",
            out.display()
        )));
    }
    let records = shards
        .iter()
        .map(|d| DatasetShard::load(d))
        .collect::<Result<Vec<_>, _>>()?;
    let order = crate::shard::check_folders(
        shards,
        records
            .iter()
            .map(|r| (r.shard, r.plan.as_str(), r.parameters.as_slice())),
    )
    .map_err(invalid)?;
    let first = &records[order[0]];
    let n = first.shard.count;
    for &k in &order {
        let r = &records[k];
        if (r.planned, r.seed, r.resolution, &r.classes, r.scene)
            != (
                first.planned,
                first.seed,
                first.resolution,
                &first.classes,
                first.scene,
            )
        {
            return Err(invalid(format!(
                "{} disagrees with shard {} on the planned models, seed, resolution, classes \
                 or scene",
                shards[k].display(),
                first.shard
            )));
        }
        let mut done: Vec<usize> = r
            .models
            .iter()
            .map(|m| m.job)
            .chain(r.failed.iter().map(|f| f.job))
            .collect();
        done.sort_unstable();
        let want: Vec<usize> = (0..r.planned).filter(|&j| r.shard.owns(j)).collect();
        if done != want || !r.models.windows(2).all(|w| w[0].job < w[1].job) {
            return Err(invalid(format!(
                "{}: shard {} must hold planned models {} of {} (every {n}-th from {}), in \
                 order; its record lists others",
                shards[k].display(),
                r.shard,
                want.len(),
                r.planned,
                r.shard.index
            )));
        }
    }
    let mut merged = Manifest::new(first.seed, first.resolution, first.classes.clone());
    merged.scene = first.scene;
    let mut report = ShardMergeReport {
        shards: n,
        linked: 0,
        copied: 0,
        skipped: Vec::new(),
    };
    let mut next = vec![0usize; n];
    for j in 0..first.planned {
        let s = j % n;
        let (src, r) = (&shards[order[s]], &records[order[s]]);
        match r.models.get(next[s]) {
            Some(m) if m.job == j => {
                next[s] += 1;
                let split = match m.split.as_str() {
                    "train" => Split::Train,
                    "test" => Split::Test,
                    other => {
                        return Err(invalid(format!(
                            "{}: model {} has split {other:?} (train or test)",
                            src.display(),
                            m.entry.model
                        )));
                    }
                };
                let e = &m.entry;
                for rel in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
                    if !is_inside_relative(rel) {
                        return Err(invalid(format!(
                            "{}: path {rel:?} must be relative and stay inside the shard",
                            src.display()
                        )));
                    }
                    let (from, to) = (resolve(src, rel), resolve(out, rel));
                    if link_or_copy(&from, &to)? {
                        report.linked += 1;
                    } else {
                        report.copied += 1;
                    }
                }
                if let Some(y) = m.yaw_degrees {
                    merged.yaw_degrees.insert(e.model.clone(), y);
                }
                merged.split_mut(split).push(e.clone());
            }
            _ => {
                let f = r
                    .failed
                    .iter()
                    .find(|f| f.job == j)
                    .ok_or_else(|| invalid(format!("planned model {j} is in no shard")))?;
                report.skipped.push(f.why.clone());
            }
        }
    }
    merged.save(out)?;
    Ok((merged, report))
}

/// The error of an I/O operation on `path`, for `map_err`.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.display().to_string();
    move |source| DatasetError::Io { path, source }
}

/// Hard-links `from` to `to` (creating its folder), or copies it where no link can be
/// made (another file system); returns whether it linked.
fn link_or_copy(from: &Path, to: &Path) -> Result<bool, DatasetError> {
    if let Some(parent) = to.parent() {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    if std::fs::hard_link(from, to).is_ok() {
        return Ok(true);
    }
    std::fs::copy(from, to).map_err(io(from))?;
    Ok(false)
}

/// The absolute path of a manifest-relative path.
pub fn resolve(dir: impl AsRef<Path>, relative: &str) -> PathBuf {
    dir.as_ref().join(relative)
}

fn is_inside_relative(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Manifest {
        let mut m = Manifest::new(7, 32, vec!["chair".into(), "table".into()]);
        m.splits.train.push(ShapeEntry {
            class: "chair".into(),
            model: "chair_000017".into(),
            df: "train/chair/chair_000017__0__.df".into(),
            df_hi: None,
            scans: vec![
                "train/chair/chair_000017__0__.sdf".into(),
                "train/chair/chair_000017__1__.sdf".into(),
            ],
        });
        m.splits.test.push(ShapeEntry {
            class: "table".into(),
            model: "table_000001".into(),
            df: "test/table/table_000001__0__.df".into(),
            df_hi: Some("test/table/table_000001__0__.128.df".into()),
            scans: vec!["test/table/table_000001__0__.sdf".into()],
        });
        m
    }

    #[test]
    fn parses_the_documented_layout() {
        let text = r#"{"version": 1, "seed": 3, "resolution": 32, "classes": ["chair"],
            "splits": {"train": [{"class": "chair", "model": "chair_000017",
              "df": "train/chair/chair_000017__0__.df",
              "scans": ["train/chair/chair_000017__0__.sdf"]}], "test": []}}"#;
        let m: Manifest = serde_json::from_str(text).unwrap();
        m.validate().unwrap();
        assert_eq!(m.seed, 3);
        assert_eq!(m.split(Split::Train)[0].scans.len(), 1);
        assert_eq!(m.class_index("chair"), Some(0));
        assert_eq!(m.scan_count(Split::Test), 0);
    }

    #[test]
    fn round_trips_through_a_directory() {
        let dir = tempfile::tempdir().unwrap();
        let m = sample();
        m.save(dir.path()).unwrap();
        let back = Manifest::load(dir.path()).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.scan_count(Split::Train), 2);
        assert_eq!(
            resolve(dir.path(), &back.splits.test[0].df),
            dir.path().join("test/table/table_000001__0__.df")
        );
    }

    #[test]
    fn rejects_inconsistent_manifests() {
        let mut m = sample();
        m.splits.train[0].class = "lamp".into();
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("not in the class list")
        );
        let mut m = sample();
        m.splits.test[0].model = "chair_000017".into();
        assert!(m.validate().unwrap_err().to_string().contains("used twice"));
        let mut m = sample();
        m.splits.train[0].scans[0] = "../outside.sdf".into();
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("inside the dataset")
        );
        let mut m = sample();
        m.splits.train[0].df = "/abs/a.df".into();
        assert!(m.validate().is_err());
        let mut m = sample();
        m.version = 2;
        assert!(m.validate().unwrap_err().to_string().contains("version 2"));
        let mut m = sample();
        m.classes.push("chair".into());
        assert!(m.validate().is_err());
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            Manifest::load(dir.path()),
            Err(DatasetError::Io { .. })
        ));
        std::fs::write(dir.path().join(MANIFEST_FILE), "{\"version\": 1}").unwrap();
        let e = Manifest::load(dir.path()).unwrap_err();
        assert!(
            e.to_string().contains("not a valid dataset manifest"),
            "{e}"
        );
    }

    #[test]
    fn merges_datasets_into_one() {
        let root = tempfile::tempdir().unwrap();
        let a = root.path().join("a");
        let b = root.path().join("b");
        for (dir, m) in [(&a, sample()), (&b, sample())] {
            m.save(dir).unwrap();
            for e in m.splits.train.iter().chain(&m.splits.test) {
                for p in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
                    let f = dir.join(p);
                    std::fs::create_dir_all(f.parent().unwrap()).unwrap();
                    std::fs::write(&f, format!("{}:{p}", dir.display())).unwrap();
                }
            }
        }
        let mut mb = Manifest::load(&b).unwrap();
        mb.scene.floor = true;
        mb.seed = 9;
        mb.save(&b).unwrap();
        let out = root.path().join("m");
        let (m, r) = merge(&[a.clone(), b.clone()], &out).unwrap();
        assert_eq!(r.renamed, 2, "b's two model ids collide with a's");
        assert_eq!(
            r.linked + r.copied,
            12,
            "3 files per entry, 2 entries per source"
        );
        assert_eq!(m.splits.train.len(), 2);
        assert_eq!(m.splits.test.len(), 2);
        assert_eq!(m.splits.train[1].model, "chair_000017~1");
        assert!(m.scene.floor);
        assert_eq!(m.parts.len(), 2);
        assert_eq!(
            (m.parts[1].seed, m.parts[1].train, m.parts[1].test),
            (9, 1, 1)
        );
        let back = Manifest::load(&out).unwrap();
        assert_eq!(back, m);
        let f = resolve(&out, &back.splits.test[1].scans[0]);
        assert_eq!(
            std::fs::read_to_string(f).unwrap(),
            format!("{}:test/table/table_000001__0__.sdf", b.display())
        );
        // Not into a non-empty folder; sources must agree on the resolution; the class
        // list keeps the first source's order and appends what it lacks.
        assert!(
            merge(&[a.clone()], &out)
                .unwrap_err()
                .to_string()
                .contains("not empty")
        );
        let mut mc = sample();
        mc.classes = vec!["lamp".into(), "table".into(), "chair".into()];
        let c = root.path().join("c");
        mc.save(&c).unwrap();
        for e in mc.splits.train.iter().chain(&mc.splits.test) {
            for p in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
                let f = c.join(p);
                std::fs::create_dir_all(f.parent().unwrap()).unwrap();
                std::fs::write(&f, "x").unwrap();
            }
        }
        let (m, _) = merge(&[a.clone(), c.clone()], &root.path().join("m2")).unwrap();
        assert_eq!(m.classes, ["chair", "table", "lamp"]);
        mc.resolution = 64;
        mc.save(&c).unwrap();
        let e = merge(&[a, c], &root.path().join("m3")).unwrap_err();
        assert!(e.to_string().contains("resolution 64"), "{e}");
    }
}
