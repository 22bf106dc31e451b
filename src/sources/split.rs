//! The fixed split of a real mesh library into a database part, a validation part and a
//! test part (`split.json` at the library root).
//!
//! Which part a model belongs to is a pure function of its model id
//! ([`part_of`]): a 64-bit FNV-1a hash of `"shapecomplete-split-v1/" + model id`,
//! finalised by SplitMix64, taken modulo 10 — 0–5 is [`LibraryPart::Database`] (60 %),
//! 6–7 [`LibraryPart::Validation`] (20 %), 8–9 [`LibraryPart::Test`] (20 %). The rule
//! does not depend on the other models, so adding a model to a library never moves
//! another one between parts, and the same id is in the same part in every library.
//!
//! * **database**: the only part that may be trained on or put into a retrieval
//!   database;
//! * **validation**: never trained on; scanned (`shapecomplete-train dataset
//!   --mesh-library LIB --split validation`) for `eval` and tuning;
//! * **test**: never trained on and not used for tuning; kept for the final numbers.
//!
//! The importer (`crate::sources::catalog`, feature `catalog`) writes `split.json` with
//! every model's part next to the `<class>/<model>.obj` files; [`SplitFile::load`]
//! reads it back and checks it against the rule, so a hand-edited file is caught.
//! Imports: nothing of the crate.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// File name of the split description at a library root.
pub const SPLIT_FILE: &str = "split.json";
/// Version of the split rule and of the `split.json` layout.
pub const SPLIT_VERSION: u32 = 1;
/// The rule, in words (also written into `split.json`).
pub const SPLIT_RULE: &str = "part = splitmix64(fnv1a64(\"shapecomplete-split-v1/\" + model id)) mod 10: 0-5 database, 6-7 validation, 8-9 test";

/// One of the three parts of a real library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LibraryPart {
    /// May be trained on and put into a retrieval database.
    Database,
    /// Never trained on; for evaluation while tuning.
    Validation,
    /// Never trained on, never tuned on.
    Test,
}

impl LibraryPart {
    /// All parts, in order.
    pub const ALL: [LibraryPart; 3] = [
        LibraryPart::Database,
        LibraryPart::Validation,
        LibraryPart::Test,
    ];

    /// The part's name (`database`, `validation`, `test`).
    pub fn name(self) -> &'static str {
        match self {
            LibraryPart::Database => "database",
            LibraryPart::Validation => "validation",
            LibraryPart::Test => "test",
        }
    }

    /// Parses a part name; the error lists the valid names.
    pub fn parse(s: &str) -> Result<LibraryPart, String> {
        LibraryPart::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown library split {s:?}: use database, validation or test"))
    }
}

impl std::fmt::Display for LibraryPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

fn fnv1a64(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The part of a model, by its id (see the module docs for the rule).
pub fn part_of(model_id: &str) -> LibraryPart {
    let h = splitmix64(fnv1a64(
        b"shapecomplete-split-v1/"
            .iter()
            .copied()
            .chain(model_id.bytes()),
    ));
    match h % 10 {
        0..=5 => LibraryPart::Database,
        6 | 7 => LibraryPart::Validation,
        _ => LibraryPart::Test,
    }
}

/// One model of `split.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitModel {
    /// Class folder.
    pub class: String,
    /// Model id (the file stem).
    pub model: String,
    /// Its part ([`part_of`] of `model`).
    pub part: LibraryPart,
    /// Where it came from (e.g. the catalog id), for people.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// The content of `split.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitFile {
    /// [`SPLIT_VERSION`].
    pub version: u32,
    /// [`SPLIT_RULE`], for people reading the file.
    pub rule: String,
    /// Models per class and part: `counts[class][part] = n`.
    pub counts: BTreeMap<String, BTreeMap<LibraryPart, usize>>,
    /// Every model, sorted by class, then model id.
    pub models: Vec<SplitModel>,
}

/// Errors reading or checking `split.json`.
#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a valid split file: {source}")]
    Json {
        path: String,
        source: serde_json::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl SplitFile {
    /// The split of these `(class, model id, source)` models by [`part_of`].
    pub fn new(models: impl IntoIterator<Item = (String, String, Option<String>)>) -> SplitFile {
        let mut list: Vec<SplitModel> = models
            .into_iter()
            .map(|(class, model, source)| SplitModel {
                part: part_of(&model),
                class,
                model,
                source,
            })
            .collect();
        list.sort_by(|a, b| (&a.class, &a.model).cmp(&(&b.class, &b.model)));
        let mut counts: BTreeMap<String, BTreeMap<LibraryPart, usize>> = BTreeMap::new();
        for m in &list {
            let c = counts.entry(m.class.clone()).or_default();
            for p in LibraryPart::ALL {
                c.entry(p).or_insert(0);
            }
            *c.entry(m.part).or_default() += 1;
        }
        SplitFile {
            version: SPLIT_VERSION,
            rule: SPLIT_RULE.to_string(),
            counts,
            models: list,
        }
    }

    /// Writes `<root>/split.json` (pretty-printed).
    pub fn save(&self, root: &Path) -> Result<(), SplitError> {
        let path = root.join(SPLIT_FILE);
        let text = serde_json::to_string_pretty(self).expect("a split file serialises");
        std::fs::write(&path, text + "\n").map_err(|source| SplitError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads `<root>/split.json` if there is one (`Ok(None)` when the library has none),
    /// and checks the version and that every model's part follows the rule.
    pub fn load(root: &Path) -> Result<Option<SplitFile>, SplitError> {
        let path = root.join(SPLIT_FILE);
        let name = path.display().to_string();
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(SplitError::Io { path: name, source }),
        };
        let file: SplitFile = serde_json::from_str(&text).map_err(|source| SplitError::Json {
            path: name.clone(),
            source,
        })?;
        if file.version != SPLIT_VERSION {
            return Err(SplitError::Invalid {
                path: name,
                message: format!(
                    "version {} (this build reads version {SPLIT_VERSION})",
                    file.version
                ),
            });
        }
        if let Some(m) = file.models.iter().find(|m| m.part != part_of(&m.model)) {
            return Err(SplitError::Invalid {
                path: name,
                message: format!(
                    "model {:?} is listed in part {} but the split rule puts it in {}",
                    m.model,
                    m.part,
                    part_of(&m.model)
                ),
            });
        }
        Ok(Some(file))
    }

    /// The part of a listed model, or `None` when the file does not list it.
    pub fn part(&self, class: &str, model: &str) -> Option<LibraryPart> {
        self.models
            .iter()
            .find(|m| m.class == class && m.model == model)
            .map(|m| m.part)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_fixed_by_the_id_and_roughly_60_20_20() {
        // Fixed values: changing the rule must be a conscious, versioned change.
        let ids: Vec<String> = (0..2000).map(|i| format!("model-{i}")).collect();
        let mut n = [0usize; 3];
        for id in &ids {
            let p = part_of(id);
            assert_eq!(p, part_of(id));
            n[LibraryPart::ALL.iter().position(|q| *q == p).unwrap()] += 1;
        }
        assert!((1100..1300).contains(&n[0]), "{n:?}");
        assert!((330..470).contains(&n[1]), "{n:?}");
        assert!((330..470).contains(&n[2]), "{n:?}");
        assert_eq!(fnv1a64(*b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(
            LibraryPart::parse("validation"),
            Ok(LibraryPart::Validation)
        );
        assert!(
            LibraryPart::parse("train")
                .unwrap_err()
                .contains("database")
        );
    }

    #[test]
    fn split_file_round_trips_and_rejects_a_moved_model() {
        let dir = tempfile::tempdir().unwrap();
        let models: Vec<(String, String, Option<String>)> = (0..20)
            .map(|i| {
                (
                    "chair".to_string(),
                    format!("c{i}"),
                    Some(format!("cat#{i}")),
                )
            })
            .collect();
        let f = SplitFile::new(models);
        assert_eq!(f.models.len(), 20);
        let total: usize = f.counts["chair"].values().sum();
        assert_eq!(total, 20);
        assert!(SplitFile::load(dir.path()).unwrap().is_none());
        f.save(dir.path()).unwrap();
        let back = SplitFile::load(dir.path()).unwrap().unwrap();
        assert_eq!(back, f);
        assert_eq!(back.part("chair", "c3"), Some(part_of("c3")));
        assert_eq!(back.part("chair", "nope"), None);

        let mut bad = f.clone();
        let m = &mut bad.models[0];
        m.part = if m.part == LibraryPart::Test {
            LibraryPart::Database
        } else {
            LibraryPart::Test
        };
        bad.save(dir.path()).unwrap();
        let err = SplitFile::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("split rule") && err.contains("c0"), "{err}");
        std::fs::write(dir.path().join(SPLIT_FILE), "{").unwrap();
        assert!(
            SplitFile::load(dir.path())
                .unwrap_err()
                .to_string()
                .contains("not a valid split file")
        );
    }
}
