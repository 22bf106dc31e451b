//! The shape database (paper §6, `docs/design.md` §4): the shape priors that synthesis
//! copies detail from. For every database shape it stores the exact truncated DF
//! pyramid at 32³, 64³ and 128³ (object frame, each level in its own voxel units,
//! truncated at 3 voxels), the shape's id and class, and the classifier embedding of its
//! complete 32³ DF; [`Database::nearest`] finds the shapes whose embeddings are nearest
//! to a query (the embedding of the 3D-EPN prediction).
//!
//! A database is a folder with two files:
//!
//! * `database.bin` — the pyramids, names and embeddings, opened by memory map
//!   ([`Database::open`] reads the header, the index, the names and the embeddings; a
//!   level is decoded only when asked for);
//! * `database.json` — the manifest ([`DbInfo`]): format version, build seed, shapes per
//!   class, classes, source (procedural generator or mesh-library path), the shape ids
//!   and classes, and the fingerprint of the classifier whose embeddings are stored, so
//!   the pipeline can refuse a database built with another classifier
//!   ([`Database::check_classifier`]). It is written last: a folder holds a database
//!   exactly when it has `database.json`.
//!
//! Databases are built by [`build`] (procedural shapes or a mesh library; parallel and
//! deterministic: the same spec gives the same bytes whatever the thread count) or, from
//! pyramids at hand, by a [`DatabaseWriter`]. Both write temporary files and rename them
//! into place, so an open [`Database`] keeps reading the file it mapped (the rename does
//! not touch the mapped inode), and a reader never sees a half-written file.
//!
//! A big build scales out over machines: [`build_shard`] (`build-db --shard I/N`, see
//! [`crate::shard`]) makes every `N`-th planned shape into a shard folder (a database of
//! its slice plus `shard.json`: which shard of how many, the build parameters, the plan
//! fingerprint and the plan index of every shape), and [`merge_shards`] (`merge-db`)
//! checks that all `N` shards of one plan are there and copies their level blobs and
//! embeddings back in plan order: `database.bin` and `database.json` are then the same
//! bytes as a single [`build`] with the same spec (nothing in either records a time, a
//! host or the output path).
//!
//! # `database.bin`, format version 1
//!
//! All integers little-endian. Sections, in this order, with no gaps:
//!
//! ```text
//! header (144 B) | level blobs | names table | embedding matrix | index table
//! ```
//!
//! **Header**
//!
//! | bytes   | field                                                             |
//! |---------|-------------------------------------------------------------------|
//! | 0..8    | magic `"SCDBPYR\0"`                                               |
//! | 8..12   | format version, u32 = 1                                           |
//! | 12..16  | header length, u32 = 144                                          |
//! | 16..20  | shape count `n`, u32                                              |
//! | 20..24  | level count, u32 = 3                                              |
//! | 24..36  | voxels per side of each level, 3 × u32 = 32, 64, 128              |
//! | 36..48  | brick edge of each level, 3 × u32 (0 = dense) = 0, 4, 4           |
//! | 48..52  | quantisation steps per voxel, u32 = 64                            |
//! | 52..56  | truncation code, u32 = 192 (codes `0..192` are distances)         |
//! | 56..60  | truncated code, u32 = 255                                         |
//! | 60..64  | embedding length `E`, u32 (1..=128)                               |
//! | 64..72  | classifier fingerprint, u64 (FNV-1a 64 of the `.onnx` bytes)      |
//! | 72..88  | data section offset, length (u64, u64)                            |
//! | 88..104 | names section offset, length (u64, u64)                           |
//! | 104..112| embedding section offset, u64 (length `n · E · 4`)                |
//! | 112..120| index section offset, u64 (length `n · 3 · 24`)                   |
//! | 120..128| file length, u64                                                  |
//! | 128..136| metadata checksum, u64 (see below)                                |
//! | 136..144| reserved, zero                                                    |
//!
//! **Quantisation**: a voxel's distance `v` (in voxels of its level) is stored as one
//! byte `round(64 · v)`; when that reaches 192 (`v ≥ 2.9921875`) the byte is 255 =
//! truncated, decoded as exactly 3. Decoded values are within 1/128 voxel of the
//! exact DF. Codes 192..=254 never occur; a file holding one is corrupt.
//!
//! **Level blobs**, for shape 0 level 0, shape 0 level 1, …, shape `n−1` level 2, each
//! directly after the previous one:
//!
//! * a dense level (brick edge 0, the 32³ level): `D³` codes, x fastest
//!   (`index = (z·D + y)·D + x`);
//! * a bricked level (edge `B` = 4 at 64³ and 128³, see [`format::WRITER_BRICKS`]
//!   for the measurements behind that choice): the level is cut into `(D/B)³` bricks, numbered x fastest over brick coordinates. First an occupancy bitmap of
//!   `ceil((D/B)³ / 8)` bytes (brick `b` is bit `b % 8` of byte `b / 8`; unused high
//!   bits zero), then, for every set bit in order, the brick's `B³` codes (x fastest
//!   within the brick). Bricks whose voxels are all truncated are not stored: the DF is
//!   3 voxels everywhere away from the surface, so only a shell of bricks around the
//!   surface takes space.
//!
//! **Names table**: per shape, `u16` length + UTF-8 id, then `u16` length + UTF-8 class
//! (both non-empty).
//!
//! **Embedding matrix**: `n × E` f32, row `i` the classifier embedding (L2-normalised)
//! of shape `i`'s complete 32³ DF.
//!
//! **Index table**: per shape and level (shape-major), a 24-byte record: blob offset
//! (u64, absolute), blob length (u32), stored bricks (u32; 0 for dense), blob checksum
//! (u64).
//!
//! **Checksums** (see [`format::Checksum`]: a word-wise multiply–xor hash, eight bytes a
//! step): each blob's checksum is verified when the level is decoded; the metadata
//! checksum covers header bytes `0..128`, the names table and the embedding matrix (each
//! zero-padded to a multiple of 8 bytes) and the index table, and is verified on open.
//!
//! **Checks on open**: magic, version, every fixed header field, the canonical section
//! layout ending exactly at the file's length (a truncated or extended file fails), the
//! metadata checksum, every index record (offsets in order, inside the data section,
//! lengths matching the level's layout and brick count), the names, finite embeddings,
//! and agreement with `database.json` (version, counts, ids, classes, classifier
//! fingerprint, file length, metadata checksum). Every failure is a [`DatabaseError`]
//! naming the file and what is wrong; none panics.
//!
//! # The k-NN index
//!
//! The embedding matrix is stored in `database.bin` (n · E · 4 bytes: 128 KiB for the
//! default 256 shapes) and the kiddo tree ([`kiddo::ImmutableKdTree`], exact queries) is
//! built from it on open: 0.04 ms for 256 embeddings of 128 dimensions, 0.9 ms for 4096,
//! 9 ms for 16384 (`cargo bench --bench database`). That is cheaper than reading back a
//! serialised tree (serde through JSON would store every coordinate as text, larger
//! than the matrix itself), and the file stays one self-checked unit with no second
//! index file that could go stale. Embeddings shorter than 128 are zero-padded to the
//! tree's 128 dimensions, which leaves Euclidean distances unchanged. (At 128
//! dimensions a k-d tree prunes little; a query over the default database takes about
//! as long as a brute-force scan, ~15 µs.)

mod build;
pub mod format;
#[cfg(test)]
mod tests;

pub use build::{
    BuildReport, BuildSpec, CLASS_SEED_STRIDE, DEFAULT_PER_CLASS, DEFAULT_SEED, DatabaseWriter,
    DbMeta, DbShardInfo, FailedJob, SHARD_FILE, SHARD_VERSION, ShapeRecord, ShardMergeReport,
    ShardReport, build, build_shard, default_spec, ensure_default, merge_shards, planned_shapes,
    procedural_seed, remove_stale_temp_files, test_models_of,
};

use std::fs::File;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use memmap2::Mmap;
use serde::{Deserialize, Serialize};

use crate::conventions::LEVELS;
use crate::grid::{Grid, Pyramid};
use format::{FormatError, Header, LEVEL_COUNT, MAX_EMBEDDING_DIM, Record};

pub use format::FORMAT_VERSION;

/// File name of the pyramids, names and embeddings in a database folder.
pub const DATA_FILE: &str = "database.bin";
/// File name of the manifest in a database folder.
pub const MANIFEST_FILE: &str = "database.json";

/// Why a database could not be built, opened or read.
#[derive(Debug, thiserror::Error)]
pub enum DatabaseError {
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// `database.bin` is damaged or not a database.
    #[error("{}: corrupt shape database: {what}", .path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The database has a format version this build does not read.
    #[error("{}: shape database format version {found}, this build reads version {expected}; rebuild it with `shapecomplete build-db`", .path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// The version found.
        found: u32,
        /// The version this build reads.
        expected: u32,
    },
    /// `database.json` is invalid or disagrees with `database.bin`.
    #[error("{}: {what}", .path.display())]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A query embedding has the wrong length.
    #[error("query embedding has {got} values, the database's embeddings have {expected}")]
    EmbeddingDim {
        /// The database's embedding length.
        expected: usize,
        /// The query's length.
        got: usize,
    },
    /// A query embedding holds NaN or an infinity.
    #[error("query embedding value {index} is not finite")]
    NonFinite {
        /// The first bad position.
        index: usize,
    },
    /// A shape index beyond the database.
    #[error("shape index {index} is out of range: the database has {len} shapes")]
    ShapeIndex {
        /// The index asked for.
        index: usize,
        /// Number of shapes.
        len: usize,
    },
    /// A level that is not stored.
    #[error("the database stores levels {LEVELS:?}, not {dim}³")]
    Level {
        /// The dim asked for.
        dim: usize,
    },
    /// The database was built with another classifier than the one in use.
    #[error("{}: the database's embeddings come from a classifier with fingerprint {database:016x}, but the classifier in use has {classifier:016x}; rebuild the database with this classifier (`shapecomplete build-db`)", .path.display())]
    ClassifierMismatch {
        /// The database folder.
        path: PathBuf,
        /// The fingerprint recorded in the database.
        database: u64,
        /// The fingerprint of the classifier in use.
        classifier: u64,
    },
    /// A build spec or writer input is invalid.
    #[error("{0}")]
    Invalid(String),
    /// A shape could not be generated, loaded, measured or classified during a build.
    #[error("{0}")]
    Build(String),
}

/// One database shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DbEntry {
    /// Shape id: `<class>_<seed>` for procedural shapes (seed zero-padded to 10 digits),
    /// the model id for a mesh library.
    pub id: String,
    /// Class name.
    pub class: String,
}

/// Where the database shapes came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DbSource {
    /// The built-in procedural generator ([`crate::shapes`]), seeds from the
    /// [`Database`](crate::datagen::SeedRange::Database) range.
    Procedural,
    /// A mesh library on disk ([`crate::sources::library::MeshLibrary`]).
    MeshLibrary {
        /// The library root, as given to the build.
        path: String,
    },
    /// Procedural shapes of every class plus the models of a mesh library (of a library
    /// with a fixed split, its `database` part only).
    ProceduralAndLibrary {
        /// The library root, as given to the build.
        path: String,
    },
    /// Pyramids given to a [`DatabaseWriter`] directly.
    Custom {
        /// Free-form description.
        description: String,
    },
}

/// The manifest (`database.json`) of a database.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DbInfo {
    /// Format version of `database.bin` ([`FORMAT_VERSION`]).
    pub version: u32,
    /// Build seed.
    pub seed: u64,
    /// Shapes asked for per class (a mesh library may have fewer).
    pub per_class: usize,
    /// The classes in the database.
    pub classes: Vec<String>,
    /// Where the shapes came from.
    pub source: DbSource,
    /// FNV-1a 64 of the classifier `.onnx` that computed the embeddings
    /// ([`fingerprint_file`]); written as 16 hex digits.
    #[serde(with = "hex_u64")]
    pub classifier_fingerprint: u64,
    /// Length of each embedding.
    pub embedding_dim: usize,
    /// Voxels per side of the stored levels.
    pub levels: Vec<usize>,
    /// Length of `database.bin` in bytes.
    pub file_len: u64,
    /// The metadata checksum of `database.bin` (ties the manifest to its file).
    #[serde(with = "hex_u64")]
    pub meta_checksum: u64,
    /// The shapes, in file order.
    pub shapes: Vec<DbEntry>,
    /// Library meshes that were skipped (could not be loaded or measured), with the
    /// reason.
    #[serde(default)]
    pub skipped: Vec<String>,
}

mod hex_u64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{v:016x}"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        let s = String::deserialize(d)?;
        u64::from_str_radix(&s, 16)
            .map_err(|e| serde::de::Error::custom(format!("{s:?} is not a 64-bit hex number: {e}")))
    }
}

/// One k-NN result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Shape index in the database.
    pub index: usize,
    /// Euclidean distance between the query and the shape's embedding.
    pub distance: f32,
}

/// FNV-1a 64 of a file's bytes, read in chunks (the classifier fingerprint).
pub fn fingerprint_file(path: impl AsRef<Path>) -> std::io::Result<u64> {
    use std::io::Read;
    let mut f = File::open(path.as_ref())?;
    let mut h = format::Fnv1a64::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            return Ok(h.finish());
        }
        h = h.update(&buf[..n]);
    }
}

type Tree = ImmutableKdTree<f32, MAX_EMBEDDING_DIM>;

/// An open shape database: the memory-mapped `database.bin` plus its manifest and the
/// k-NN tree over the embeddings. `Send + Sync`; levels are decoded on demand.
pub struct Database {
    dir: PathBuf,
    bin: PathBuf,
    map: Mmap,
    header: Header,
    index: Vec<[Record; LEVEL_COUNT]>,
    info: DbInfo,
    embeddings: Vec<f32>,
    tree: Option<Tree>,
}

impl std::fmt::Debug for Database {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Database")
            .field("dir", &self.dir)
            .field("shapes", &self.info.shapes.len())
            .field("embedding_dim", &self.info.embedding_dim)
            .field("file_len", &self.header.file_len)
            .finish()
    }
}

impl Database {
    /// Opens the database in folder `dir`: reads and checks `database.json`, maps
    /// `database.bin` and checks it (see the module docs), and builds the k-NN tree.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, DatabaseError> {
        let dir = dir.as_ref().to_path_buf();
        let manifest_path = dir.join(MANIFEST_FILE);
        let bin = dir.join(DATA_FILE);
        let text = std::fs::read_to_string(&manifest_path).map_err(|source| DatabaseError::Io {
            path: manifest_path.clone(),
            source,
        })?;
        let mf = |what: String| DatabaseError::Manifest {
            path: manifest_path.clone(),
            what,
        };
        let info: DbInfo = serde_json::from_str(&text)
            .map_err(|e| mf(format!("not a valid database manifest: {e}")))?;
        if info.version != FORMAT_VERSION {
            return Err(DatabaseError::Version {
                path: manifest_path,
                found: info.version,
                expected: FORMAT_VERSION,
            });
        }
        let file = File::open(&bin).map_err(|source| DatabaseError::Io {
            path: bin.clone(),
            source,
        })?;
        // SAFETY: the map is read-only, and the file is never modified in place: builds
        // write a new file and rename it over the old one, which leaves this mapping's
        // inode untouched. Every read is bounds-checked against the map's length.
        let map = unsafe { Mmap::map(&file) }.map_err(|source| DatabaseError::Io {
            path: bin.clone(),
            source,
        })?;
        let corrupt = |e: FormatError| match e {
            FormatError::Corrupt(what) => DatabaseError::Corrupt {
                path: bin.clone(),
                what,
            },
            FormatError::Version { found } => DatabaseError::Version {
                path: bin.clone(),
                found,
                expected: FORMAT_VERSION,
            },
        };
        let BinContents {
            header,
            index,
            names,
            embeddings,
        } = decode_bin(&map).map_err(corrupt)?;
        let dim = header.embedding_dim as usize;

        // The manifest must describe this very file.
        if info.file_len != header.file_len || info.meta_checksum != header.meta_checksum {
            return Err(mf(format!(
                "describes a database.bin of {} bytes with checksum {:016x}, but {} has {} bytes and checksum {:016x} (the two files come from different builds)",
                info.file_len,
                info.meta_checksum,
                bin.display(),
                header.file_len,
                header.meta_checksum
            )));
        }
        if info.classifier_fingerprint != header.classifier_fingerprint
            || info.embedding_dim != dim
            || info.levels != LEVELS
        {
            return Err(mf(format!(
                "classifier fingerprint, embedding length or levels disagree with {}",
                bin.display()
            )));
        }
        if info.shapes.len() != names.len() {
            return Err(mf(format!(
                "lists {} shapes, {} holds {}",
                info.shapes.len(),
                bin.display(),
                names.len()
            )));
        }
        for (i, (e, (id, class))) in info.shapes.iter().zip(&names).enumerate() {
            if &e.id != id || &e.class != class {
                return Err(mf(format!(
                    "shape {i} is {}/{} here but {class}/{id} in {}",
                    e.class,
                    e.id,
                    bin.display()
                )));
            }
        }
        let tree = build_tree(&embeddings, dim).map_err(|what| DatabaseError::Corrupt {
            path: bin.clone(),
            what,
        })?;
        Ok(Database {
            dir,
            bin,
            map,
            header,
            index,
            info,
            embeddings,
            tree,
        })
    }

    /// The folder the database was opened from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.info.shapes.len()
    }

    /// Whether the database has no shapes.
    pub fn is_empty(&self) -> bool {
        self.info.shapes.is_empty()
    }

    /// Shape `i`'s id and class.
    pub fn entry(&self, i: usize) -> Option<&DbEntry> {
        self.info.shapes.get(i)
    }

    /// All shapes, in file order.
    pub fn entries(&self) -> &[DbEntry] {
        &self.info.shapes
    }

    /// The index of the shape with id `id` (the first, if a library repeats an id in
    /// two classes).
    pub fn find(&self, id: &str) -> Option<usize> {
        self.info.shapes.iter().position(|e| e.id == id)
    }

    /// The manifest.
    pub fn info(&self) -> &DbInfo {
        &self.info
    }

    /// Length of `database.bin` in bytes.
    pub fn file_len(&self) -> u64 {
        self.header.file_len
    }

    /// Bytes that level `dim`³ of shape `i` takes in the file.
    pub fn level_bytes(&self, i: usize, dim: usize) -> Option<usize> {
        let l = LEVELS.iter().position(|&d| d == dim)?;
        self.index.get(i).map(|row| row[l].len as usize)
    }

    /// Shape `i`'s stored embedding.
    pub fn embedding(&self, i: usize) -> Option<&[f32]> {
        let d = self.info.embedding_dim;
        self.embeddings.get(i * d..(i + 1) * d)
    }

    /// Fails unless the embeddings were computed by the classifier with fingerprint
    /// `fingerprint` ([`fingerprint_file`] of its `.onnx`).
    pub fn check_classifier(&self, fingerprint: u64) -> Result<(), DatabaseError> {
        if self.info.classifier_fingerprint != fingerprint {
            return Err(DatabaseError::ClassifierMismatch {
                path: self.dir.clone(),
                database: self.info.classifier_fingerprint,
                classifier: fingerprint,
            });
        }
        Ok(())
    }

    /// The `k` shapes whose embeddings are nearest to `embedding` (Euclidean), nearest
    /// first (ties by index); fewer when the database is smaller. Exact (k-d tree).
    pub fn nearest(&self, embedding: &[f32], k: usize) -> Result<Vec<Hit>, DatabaseError> {
        let dim = self.info.embedding_dim;
        if embedding.len() != dim {
            return Err(DatabaseError::EmbeddingDim {
                expected: dim,
                got: embedding.len(),
            });
        }
        if let Some(index) = embedding.iter().position(|v| !v.is_finite()) {
            return Err(DatabaseError::NonFinite { index });
        }
        let (Some(tree), Some(k)) = (&self.tree, NonZeroUsize::new(k.min(self.len()))) else {
            return Ok(Vec::new());
        };
        let mut q = [0f32; MAX_EMBEDDING_DIM];
        q[..dim].copy_from_slice(embedding);
        let mut hits: Vec<Hit> = tree
            .query(&q)
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|r| Hit {
                index: r.item as usize,
                distance: r.distance.max(0.0).sqrt(),
            })
            .collect();
        hits.sort_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.index.cmp(&b.index))
        });
        Ok(hits)
    }

    /// Decodes level `dim`³ (32, 64 or 128) of shape `i` into an f32 DF (voxel units of
    /// that level, truncated at 3). Verifies the blob's checksum.
    pub fn level(&self, i: usize, dim: usize) -> Result<Grid<f32>, DatabaseError> {
        let l = LEVELS
            .iter()
            .position(|&d| d == dim)
            .ok_or(DatabaseError::Level { dim })?;
        self.decode(i, l)
    }

    /// Decodes the whole pyramid of shape `i`. The decoder already guarantees every
    /// value to be in `[0, 3]`, so [`Pyramid::new`]'s re-check of every value (about
    /// 2.5 ms for the 2.4 M voxels, twice the decode itself) is skipped; the dims are
    /// still checked.
    pub fn pyramid(&self, i: usize) -> Result<Pyramid, DatabaseError> {
        let levels = self.levels(i)?;
        Pyramid::from_checked_values(levels).map_err(|e| DatabaseError::Corrupt {
            path: self.bin.clone(),
            what: format!("shape {i}: {e}"),
        })
    }

    /// Decodes all levels of shape `i` (32³, 64³, 128³): the grids of
    /// [`pyramid`](Self::pyramid), whose values the decoder already guarantees to be in
    /// `[0, 3]`, without [`Pyramid::new`]'s scan.
    pub fn levels(&self, i: usize) -> Result<[Grid<f32>; LEVEL_COUNT], DatabaseError> {
        let (l0, (l1, l2)) = rayon::join(
            || self.decode(i, 0),
            || rayon::join(|| self.decode(i, 1), || self.decode(i, 2)),
        );
        Ok([l0?, l1?, l2?])
    }

    fn decode(&self, i: usize, l: usize) -> Result<Grid<f32>, DatabaseError> {
        let (blob, bricks) = self.raw_level(i, l)?;
        let layout = self.header.layouts()[l];
        format::decode_level(blob, layout, bricks).map_err(|e| DatabaseError::Corrupt {
            path: self.bin.clone(),
            what: format!("shape {i} ({}): {e}", self.info.shapes[i].id),
        })
    }

    /// The stored bytes of shape `i`'s level `l` (its checksum verified) and its brick
    /// count: what [`merge_shards`] copies into the merged file unchanged.
    pub(crate) fn raw_level(&self, i: usize, l: usize) -> Result<(&[u8], u32), DatabaseError> {
        let row = self.index.get(i).ok_or(DatabaseError::ShapeIndex {
            index: i,
            len: self.len(),
        })?;
        let r = row[l];
        let layout = self.header.layouts()[l];
        // Bounds were checked on open; `get` keeps this panic-free regardless.
        let blob = self
            .map
            .get(r.offset as usize..r.offset as usize + r.len as usize)
            .ok_or_else(|| DatabaseError::Corrupt {
                path: self.bin.clone(),
                what: format!("shape {i} level {}³ lies outside the file", layout.dim),
            })?;
        let sum = format::checksum(blob);
        if sum != r.checksum {
            return Err(DatabaseError::Corrupt {
                path: self.bin.clone(),
                what: format!(
                    "shape {i} ({}) level {}³: checksum mismatch (stored {:016x}, computed {sum:016x})",
                    self.info.shapes[i].id, layout.dim, r.checksum
                ),
            });
        }
        Ok((blob, r.bricks))
    }
}

/// What [`decode_bin`] reads from the bytes of a `database.bin`.
pub(crate) struct BinContents {
    pub(crate) header: Header,
    pub(crate) index: Vec<[Record; LEVEL_COUNT]>,
    pub(crate) names: Vec<(String, String)>,
    pub(crate) embeddings: Vec<f32>,
}

/// Checks and parses the bytes of a whole `database.bin` (header, metadata checksum,
/// index, names, embeddings; the level blobs are left for [`Database::level`]). Every
/// section is bounds-checked against `bytes` before it is read, and nothing is
/// allocated beyond what the file's own length allows.
pub(crate) fn decode_bin(bytes: &[u8]) -> Result<BinContents, FormatError> {
    let header = Header::decode(bytes, bytes.len() as u64)?;
    let section = |off: u64, len: u64| &bytes[off as usize..(off + len) as usize];
    let names_b = section(header.names_offset, header.names_len);
    let emb_b = section(header.embeddings_offset, header.embeddings_len());
    let index_b = section(header.index_offset, header.index_len());
    let head: &[u8; format::HEADER_LEN] = bytes[..format::HEADER_LEN]
        .try_into()
        .expect("header length checked");
    let sum = Header::compute_checksum(head, names_b, emb_b, index_b);
    if sum != header.meta_checksum {
        return Err(FormatError::Corrupt(format!(
            "metadata checksum mismatch (stored {:016x}, computed {sum:016x}): the header, names, embeddings or index are damaged",
            header.meta_checksum
        )));
    }
    let index = format::decode_index(index_b, &header)?;
    let names = format::decode_names(names_b, header.shape_count as usize)?;
    let embeddings = format::decode_embeddings(emb_b, header.embedding_dim as usize)?;
    Ok(BinContents {
        header,
        index,
        names,
        embeddings,
    })
}

/// The k-d tree over the (zero-padded) embeddings; `None` for an empty database.
pub(crate) fn build_tree(embeddings: &[f32], dim: usize) -> Result<Option<Tree>, String> {
    if embeddings.is_empty() {
        return Ok(None);
    }
    let points: Vec<[f32; MAX_EMBEDDING_DIM]> = embeddings
        .chunks_exact(dim)
        .map(|row| {
            let mut p = [0f32; MAX_EMBEDDING_DIM];
            p[..dim].copy_from_slice(row);
            p
        })
        .collect();
    Tree::new_from_slice(&points)
        .map(Some)
        .map_err(|e| format!("cannot build the embedding index: {e}"))
}
