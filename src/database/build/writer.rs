//! Writing a database folder: [`DatabaseWriter`] appends shapes (quantised and encoded
//! level blobs, names, embeddings) to a temporary `database.bin` and
//! [`finish`](DatabaseWriter::finish) completes it, syncs it and renames it into place,
//! then `database.json` likewise; [`write_atomically`] does the same for a small file
//! (`shard.json`), and [`remove_stale_temp_files`] clears what a killed build left. Every
//! temporary is a [`TempFile`] (its naming and the rule for stale ones are
//! `crate::temp_file`'s). Imports `grid` (the pyramid of a shape), `conventions` and
//! `temp_file`.

use std::collections::HashSet;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::invalid;
use super::shard::SHARD_FILE;
use crate::conventions::LEVELS;
use crate::database::format::{self, Header, LEVEL_COUNT, MAX_EMBEDDING_DIM, MAX_NAME_LEN, Record};
use crate::database::{
    DATA_FILE, DatabaseError, DbEntry, DbInfo, DbSource, FORMAT_VERSION, MANIFEST_FILE,
};
use crate::grid::Pyramid;
use crate::temp_file::{self, TempFile};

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
    pub(super) id: String,
    pub(super) class: String,
    pub(super) blobs: [(Vec<u8>, u32); LEVEL_COUNT],
    pub(super) embedding: Vec<f32>,
}

pub(super) fn encode_shape(rec: &ShapeRecord) -> Result<EncodedShape, DatabaseError> {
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

/// Writes `dir/name` through a synced temporary file and a rename
/// ([`temp_file::write_atomically`]).
pub(super) fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), DatabaseError> {
    temp_file::write_atomically(dir, name, bytes).map_err(|source| DatabaseError::Io {
        path: dir.join(name),
        source,
    })
}

/// The files of a database folder that are written through temporaries.
const TEMP_NAMES: [&str; 3] = [DATA_FILE, MANIFEST_FILE, SHARD_FILE];

/// Removes the temporary files that builds killed before their renames left in `dir`
/// (those of `database.bin`, `database.json` and `shard.json` whose writer is gone:
/// [`temp_file`] says how that is told, and logs each) and returns how many it removed.
/// A folder that cannot be listed removes nothing.
pub fn remove_stale_temp_files(dir: &Path) -> usize {
    temp_file::remove_stale(dir, &TEMP_NAMES)
}

/// Writes a database folder shape by shape: `database.bin` goes to a temporary file
/// that [`finish`](Self::finish) completes and renames into place, then
/// `database.json` likewise. Dropping an unfinished writer removes its temporary file.
pub struct DatabaseWriter {
    dir: PathBuf,
    /// The temporary `database.bin`, its path kept for messages.
    tmp: PathBuf,
    file: Option<BufWriter<TempFile>>,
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
        // A build killed before its renames left temporaries here: remove them first.
        remove_stale_temp_files(&dir);
        let temp = TempFile::create(&dir, DATA_FILE).map_err(|source| DatabaseError::Io {
            path: dir.join(DATA_FILE),
            source,
        })?;
        let tmp = temp.path().to_path_buf();
        let io = |source| DatabaseError::Io {
            path: tmp.clone(),
            source,
        };
        let mut file = BufWriter::with_capacity(1 << 20, temp);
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
        let written = file.as_file().metadata().map_err(io)?.len();
        if written != header.file_len {
            return Err(DatabaseError::Build(format!(
                "{}: wrote {written} bytes, the layout needs {}",
                tmp.display(),
                header.file_len
            )));
        }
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
        // The manifest is written before and renamed after the data file: without it
        // the folder holds no database, so a build killed in between is rebuilt.
        let json_io = |source| DatabaseError::Io {
            path: self.dir.join(MANIFEST_FILE),
            source,
        };
        let mut manifest = TempFile::create(&self.dir, MANIFEST_FILE).map_err(json_io)?;
        manifest.write_all(json.as_bytes()).map_err(json_io)?;
        file.persist().map_err(|source| DatabaseError::Io {
            path: self.dir.join(DATA_FILE),
            source,
        })?;
        manifest.persist().map_err(json_io)?;
        Ok(info)
    }
}
