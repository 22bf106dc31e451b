//! Datasets joined: [`merge`] (whole datasets side by side, each under its own `<k>/`)
//! and [`merge_shards`] (the shards of one `dataset --shard I/N` build, [`DatasetShard`],
//! into the dataset a single build makes, file for file).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::*;
use crate::temp_file;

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
/// `<id>~<k>`; yaws keep their model, scans their conditions and targets, and the
/// merged [`Manifest::capture`] is the first capture-stage source's mix. The merged
/// [`Manifest::scene`] is random heading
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
                let df = place(&e.df)?;
                // A scan whose target is the shape's DF keeps pointing at it.
                let scan_targets = e
                    .scan_targets
                    .iter()
                    .map(|t| if *t == e.df { Ok(df.clone()) } else { place(t) })
                    .collect::<Result<_, _>>()?;
                let entry = ShapeEntry {
                    class: e.class.clone(),
                    model: model.clone(),
                    df,
                    df_hi: e.df_hi.as_deref().map(&mut place).transpose()?,
                    scans: e.scans.iter().map(|s| place(s)).collect::<Result<_, _>>()?,
                    scan_targets,
                    conditions: e.conditions.clone(),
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
        if merged.capture.is_none() {
            merged.capture = m.capture.clone();
        }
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
    /// The merged manifest's capture mix (`dataset --capture-mix`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture: Option<CaptureMix>,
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
    merged.capture = first.capture.clone();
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
                let mut files: Vec<&String> = std::iter::once(&e.df)
                    .chain(&e.df_hi)
                    .chain(&e.scans)
                    .chain(&e.scan_targets)
                    .collect();
                files.sort_unstable();
                files.dedup();
                for rel in files {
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
