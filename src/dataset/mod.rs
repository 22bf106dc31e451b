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
//! A dataset made by the service's capture stage (`dataset --capture-mix`) also records
//! the mix of capture conditions ([`Manifest::capture`]) and, per scan, the conditions
//! it was made under ([`ShapeEntry::conditions`]) and its target in the frame the
//! capture stage gave it ([`ShapeEntry::scan_targets`]).
//!
//! [`merge`] joins whole datasets (each under its own `<k>/` folder); [`merge_shards`]
//! joins the shards of one sharded build (`dataset --shard I/N`, [`DatasetShard`]) into
//! the dataset a single build makes, file for file.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::temp_file;

mod conditions;
mod merge;
pub use conditions::{BoxKind, CameraKind, CaptureMix, EmptyKind, NoiseKind, ScanConditions};
pub use merge::{
    DatasetShard, MergeReport, SHARD_FILE, SHARD_VERSION, ShardFailure, ShardMergeReport,
    ShardModel, merge, merge_shards,
};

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
    /// The capture conditions' mix of a dataset made by the capture stage
    /// (`dataset --capture-mix`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture: Option<CaptureMix>,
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
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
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
    /// Per scan (in the order of `scans`), the relative path of its target: the exact
    /// DF of the true mesh in the frame the scan is in (`df` itself where that is the
    /// canonical frame). Empty: every scan's target is `df`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scan_targets: Vec<String>,
    /// Per scan, the capture conditions it was made under (`dataset --capture-mix`);
    /// empty for the virtual scanner's scans.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub conditions: Vec<ScanConditions>,
}

impl ShapeEntry {
    /// The relative path of scan `i`'s target ([`ShapeEntry::scan_targets`], or `df`).
    pub fn target_of(&self, i: usize) -> &str {
        self.scan_targets.get(i).unwrap_or(&self.df)
    }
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
            capture: None,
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
                for (name, list) in [
                    ("scan_targets", e.scan_targets.len()),
                    ("conditions", e.conditions.len()),
                ] {
                    if list != 0 && list != e.scans.len() {
                        return bad(format!(
                            "{}: {name} has {list} entries for {} scans",
                            at(),
                            e.scans.len()
                        ));
                    }
                }
                let paths = std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans);
                for p in paths.chain(&e.scan_targets) {
                    if !is_inside_relative(p) {
                        return bad(format!(
                            "{}: path {p:?} must be relative and stay inside the dataset",
                            at()
                        ));
                    }
                }
            }
        }
        if let Some(mix) = &self.capture {
            mix.validate().map_err(DatasetError::Invalid)?;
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
mod tests;
