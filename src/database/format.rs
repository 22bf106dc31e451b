//! The binary layout of `database.bin` (see the [module docs](super) for the
//! specification): header encoding and checking, quantisation, dense and bricked level
//! blobs, the names table and the checksums.
//!
//! Everything here is pure: functions take byte slices and return values or a
//! [`FormatError`] (what is wrong, without the file name; the caller adds it).

use crate::conventions::{LEVELS, TRUNCATION};
use crate::grid::Grid;

/// The first eight bytes of every database file.
pub const MAGIC: [u8; 8] = *b"SCDBPYR\0";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// Bytes of the fixed header.
pub const HEADER_LEN: usize = 144;
/// Offset of the metadata checksum in the header (the bytes before it are covered).
pub(crate) const CHECKSUM_AT: usize = 128;
/// Number of pyramid levels stored per shape.
pub const LEVEL_COUNT: usize = 3;
/// Quantisation steps per voxel: a stored code `c < TRUNCATION_CODE` is `c / 64` voxels.
pub const STEPS_PER_VOXEL: u32 = 64;
/// The first code that is not a distance: `TRUNCATION · STEPS_PER_VOXEL` = 192.
pub const TRUNCATION_CODE: u32 = (TRUNCATION as u32) * STEPS_PER_VOXEL;
/// The code of a truncated voxel (distance ≥ [`TRUNCATION`], decoded as exactly
/// [`TRUNCATION`]).
pub const TRUNCATED: u8 = 255;
/// Brick edge the writer uses per level (0 = dense): 32³ dense, 64³ and 128³ in 4³
/// bricks. Measured on the default database (`cargo bench --bench database`): 4³ bricks
/// store the 128³ level in ~155–162 KiB per shape against ~220–229 KiB for 8³ and
/// ~400 KiB for 16³, and decode as fast (~1.4 ms; filling the dense 8 MiB grid
/// dominates); at 64³, 38 KiB against 59 KiB for +0.04 ms.
pub const WRITER_BRICKS: [u32; LEVEL_COUNT] = [0, 4, 4];
/// Bytes of one index record: offset u64, length u32, bricks u32, checksum u64.
pub const RECORD_LEN: usize = 24;
/// The largest embedding length the file (and the k-d tree) holds.
pub const MAX_EMBEDDING_DIM: usize = 128;
/// The longest shape id or class name, in bytes.
pub const MAX_NAME_LEN: usize = u16::MAX as usize;

/// What is wrong with a file's bytes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FormatError {
    /// The bytes are not a database at all, or are damaged (the message says where).
    #[error("{0}")]
    Corrupt(String),
    /// A database of another format version.
    #[error("format version {found}, this build reads version {FORMAT_VERSION}")]
    Version {
        /// The version in the file.
        found: u32,
    },
}

fn corrupt(msg: impl Into<String>) -> FormatError {
    FormatError::Corrupt(msg.into())
}

/// FNV-1a, 64 bit, of `bytes` (the classifier fingerprint).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    Fnv1a64::new().update(bytes).finish()
}

/// Incremental FNV-1a 64 (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a64 {
    /// The hash of no bytes.
    pub fn new() -> Self {
        Fnv1a64(0xcbf2_9ce4_8422_2325)
    }

    /// Feeds `bytes`.
    pub fn update(mut self, bytes: &[u8]) -> Self {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    /// The hash so far.
    pub fn finish(self) -> u64 {
        self.0
    }
}

/// The checksum of stored blobs and of the metadata: a word-wise multiply–xor hash
/// (eight bytes per step, about eight times faster than byte-wise FNV-1a). Starting
/// from `h = 0xcbf29ce484222325 ^ len`, each little-endian u64 word `w` (the tail
/// zero-padded) does `h = (h.rotate_left(5) ^ w) · 0x9e3779b97f4a7c15`; the result is
/// `h ^ (h >> 32)`. Each step is a bijection of `h` for a fixed word, so any change of
/// a single word, and any change of length, changes the checksum.
#[derive(Debug, Clone, Copy)]
pub struct Checksum {
    h: u64,
}

impl Checksum {
    /// Starts a checksum over `total_len` bytes (fed in pieces whose lengths, except
    /// the last, are multiples of 8).
    pub fn new(total_len: usize) -> Self {
        Checksum {
            h: 0xcbf2_9ce4_8422_2325 ^ total_len as u64,
        }
    }

    /// Feeds `bytes`; every piece but the last must be a multiple of 8 bytes long.
    pub fn update(mut self, bytes: &[u8]) -> Self {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let w = u64::from_le_bytes(c.try_into().expect("8 bytes"));
            self.h = (self.h.rotate_left(5) ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut b = [0u8; 8];
            b[..rest.len()].copy_from_slice(rest);
            let w = u64::from_le_bytes(b);
            self.h = (self.h.rotate_left(5) ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
        self
    }

    /// The checksum.
    pub fn finish(self) -> u64 {
        self.h ^ (self.h >> 32)
    }
}

/// [`Checksum`] of one byte slice.
pub fn checksum(bytes: &[u8]) -> u64 {
    Checksum::new(bytes.len()).update(bytes).finish()
}

/// Quantises a distance in `[0, TRUNCATION]` voxels: `round(v · 64)`, and
/// [`TRUNCATED`] when that reaches 192 (v ≥ 2.9921875). Decoding
/// ([`dequantize`]) is within 1/128 voxel of `v`. Values above the truncation read as
/// truncated, negative values as 0; callers validate NaN away (a [`Pyramid`](crate::grid::Pyramid)
/// cannot hold one).
#[inline]
pub fn quantize(v: f32) -> u8 {
    let q = (v * STEPS_PER_VOXEL as f32).round();
    if q >= TRUNCATION_CODE as f32 {
        TRUNCATED
    } else if q > 0.0 {
        q as u8
    } else {
        0
    }
}

/// The distance of a code, or `None` for an unused code (192..=254).
#[inline]
pub fn dequantize(code: u8) -> Option<f32> {
    if (code as u32) < TRUNCATION_CODE {
        Some(code as f32 / STEPS_PER_VOXEL as f32)
    } else if code == TRUNCATED {
        Some(TRUNCATION)
    } else {
        None
    }
}

/// Decoding table: the distance of each code, NaN for unused codes.
fn decode_table() -> [f32; 256] {
    let mut t = [f32::NAN; 256];
    for (c, v) in t.iter_mut().enumerate() {
        if let Some(d) = dequantize(c as u8) {
            *v = d;
        }
    }
    t
}

/// The fixed header: everything needed to find and check the sections.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// Number of shapes.
    pub shape_count: u32,
    /// Voxels per side of each level, coarse to fine.
    pub level_dims: [u32; LEVEL_COUNT],
    /// Brick edge per level; 0 = dense.
    pub brick_edges: [u32; LEVEL_COUNT],
    /// Length of each stored embedding.
    pub embedding_dim: u32,
    /// FNV-1a 64 of the classifier `.onnx` whose embeddings are stored.
    pub classifier_fingerprint: u64,
    /// Offset and length of the level blobs (directly after the header).
    pub data_offset: u64,
    /// Bytes of level blobs.
    pub data_len: u64,
    /// Offset of the names table (after the data).
    pub names_offset: u64,
    /// Bytes of the names table.
    pub names_len: u64,
    /// Offset of the embedding matrix (`shape_count × embedding_dim` f32).
    pub embeddings_offset: u64,
    /// Offset of the index table (`shape_count × LEVEL_COUNT` records).
    pub index_offset: u64,
    /// Total file length.
    pub file_len: u64,
    /// [`Checksum`] of header bytes `0..128`, names, embeddings and index.
    pub meta_checksum: u64,
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(b[at..at + 2].try_into().expect("2 bytes"))
}

fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

impl Header {
    /// The header of a database of `shape_count` shapes whose sections have the given
    /// lengths, in the canonical order: header, data, names, embeddings, index. The
    /// checksum is left 0 (see [`Header::encode`]).
    pub fn layout(
        shape_count: u32,
        embedding_dim: u32,
        classifier_fingerprint: u64,
        data_len: u64,
        names_len: u64,
    ) -> Header {
        let data_offset = HEADER_LEN as u64;
        let names_offset = data_offset + data_len;
        let embeddings_offset = names_offset + names_len;
        let index_offset = embeddings_offset + shape_count as u64 * embedding_dim as u64 * 4;
        let file_len = index_offset + shape_count as u64 * (LEVEL_COUNT * RECORD_LEN) as u64;
        Header {
            shape_count,
            level_dims: LEVELS.map(|d| d as u32),
            brick_edges: WRITER_BRICKS,
            embedding_dim,
            classifier_fingerprint,
            data_offset,
            data_len,
            names_offset,
            names_len,
            embeddings_offset,
            index_offset,
            file_len,
            meta_checksum: 0,
        }
    }

    /// The header's bytes. `meta_checksum` is written as given.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..8].copy_from_slice(&MAGIC);
        put_u32(&mut b, 8, FORMAT_VERSION);
        put_u32(&mut b, 12, HEADER_LEN as u32);
        put_u32(&mut b, 16, self.shape_count);
        put_u32(&mut b, 20, LEVEL_COUNT as u32);
        for l in 0..LEVEL_COUNT {
            put_u32(&mut b, 24 + 4 * l, self.level_dims[l]);
            put_u32(&mut b, 36 + 4 * l, self.brick_edges[l]);
        }
        put_u32(&mut b, 48, STEPS_PER_VOXEL);
        put_u32(&mut b, 52, TRUNCATION_CODE);
        put_u32(&mut b, 56, TRUNCATED as u32);
        put_u32(&mut b, 60, self.embedding_dim);
        put_u64(&mut b, 64, self.classifier_fingerprint);
        put_u64(&mut b, 72, self.data_offset);
        put_u64(&mut b, 80, self.data_len);
        put_u64(&mut b, 88, self.names_offset);
        put_u64(&mut b, 96, self.names_len);
        put_u64(&mut b, 104, self.embeddings_offset);
        put_u64(&mut b, 112, self.index_offset);
        put_u64(&mut b, 120, self.file_len);
        put_u64(&mut b, CHECKSUM_AT, self.meta_checksum);
        // 136..144 reserved, zero.
        b
    }

    /// The metadata checksum of a database: header bytes `0..128`, then the names
    /// table, the embedding matrix and the index table.
    pub fn compute_checksum(
        header: &[u8; HEADER_LEN],
        names: &[u8],
        embeddings: &[u8],
        index: &[u8],
    ) -> u64 {
        // Pieces fed one after the other; all but the last are padded to 8 bytes so
        // the word boundaries of each piece are its own.
        let pad = |n: usize| n.div_ceil(8) * 8;
        let total = CHECKSUM_AT + pad(names.len()) + pad(embeddings.len()) + index.len();
        let mut c = Checksum::new(total).update(&header[..CHECKSUM_AT]);
        for piece in [names, embeddings] {
            let whole = piece.len() / 8 * 8;
            c = c.update(&piece[..whole]);
            if whole < piece.len() {
                let mut tail = [0u8; 8];
                tail[..piece.len() - whole].copy_from_slice(&piece[whole..]);
                c = c.update(&tail);
            }
        }
        c.update(index).finish()
    }

    /// Parses and checks the header of a file of `file_len` bytes whose first bytes are
    /// `b`: magic, version, the fixed fields (level count, dims, quantisation), the
    /// brick edges, the embedding length, and the canonical section layout ending at
    /// the end of the file.
    pub fn decode(b: &[u8], file_len: u64) -> Result<Header, FormatError> {
        if b.len() < 8 || b[0..8] != MAGIC {
            return Err(corrupt(
                "not a shapecomplete database (wrong magic bytes at the start)",
            ));
        }
        if b.len() < 12 {
            return Err(corrupt(format!(
                "file is {} bytes, too short for a header",
                b.len()
            )));
        }
        let version = get_u32(b, 8);
        if version != FORMAT_VERSION {
            return Err(FormatError::Version { found: version });
        }
        if b.len() < HEADER_LEN {
            return Err(corrupt(format!(
                "file is {} bytes, shorter than the {HEADER_LEN}-byte header (truncated)",
                b.len()
            )));
        }
        let expect = |at: usize, what: &str, want: u32| -> Result<(), FormatError> {
            let got = get_u32(b, at);
            if got != want {
                return Err(corrupt(format!(
                    "header field {what} is {got}, expected {want}"
                )));
            }
            Ok(())
        };
        expect(12, "header length", HEADER_LEN as u32)?;
        expect(20, "level count", LEVEL_COUNT as u32)?;
        expect(48, "steps per voxel", STEPS_PER_VOXEL)?;
        expect(52, "truncation code", TRUNCATION_CODE)?;
        expect(56, "truncated code", TRUNCATED as u32)?;
        let mut level_dims = [0u32; LEVEL_COUNT];
        let mut brick_edges = [0u32; LEVEL_COUNT];
        for l in 0..LEVEL_COUNT {
            level_dims[l] = get_u32(b, 24 + 4 * l);
            brick_edges[l] = get_u32(b, 36 + 4 * l);
            if level_dims[l] as usize != LEVELS[l] {
                return Err(corrupt(format!(
                    "level {l} has {} voxels per side, expected {}",
                    level_dims[l], LEVELS[l]
                )));
            }
            let e = brick_edges[l];
            if e != 0 && (e > level_dims[l] || level_dims[l] % e != 0) {
                return Err(corrupt(format!(
                    "level {l} ({}³) has brick edge {e}, which does not divide it",
                    level_dims[l]
                )));
            }
        }
        if b[136..HEADER_LEN].iter().any(|&v| v != 0) {
            return Err(corrupt("reserved header bytes are not zero"));
        }
        let h = Header {
            shape_count: get_u32(b, 16),
            level_dims,
            brick_edges,
            embedding_dim: get_u32(b, 60),
            classifier_fingerprint: get_u64(b, 64),
            data_offset: get_u64(b, 72),
            data_len: get_u64(b, 80),
            names_offset: get_u64(b, 88),
            names_len: get_u64(b, 96),
            embeddings_offset: get_u64(b, 104),
            index_offset: get_u64(b, 112),
            file_len: get_u64(b, 120),
            meta_checksum: get_u64(b, CHECKSUM_AT),
        };
        if h.embedding_dim == 0 || h.embedding_dim as usize > MAX_EMBEDDING_DIM {
            return Err(corrupt(format!(
                "embedding length {} is out of range (1..={MAX_EMBEDDING_DIM})",
                h.embedding_dim
            )));
        }
        if h.file_len != file_len {
            return Err(corrupt(format!(
                "header says the file is {} bytes but it is {file_len} (truncated or extended)",
                h.file_len
            )));
        }
        // The canonical layout, computed with checked arithmetic from the counts.
        let n = h.shape_count as u64;
        let emb_len = n
            .checked_mul(h.embedding_dim as u64 * 4)
            .ok_or_else(|| corrupt("section sizes overflow"))?;
        let idx_len = n * (LEVEL_COUNT * RECORD_LEN) as u64;
        let sections = [
            ("data", h.data_offset, h.data_len),
            ("names", h.names_offset, h.names_len),
            ("embeddings", h.embeddings_offset, emb_len),
            ("index", h.index_offset, idx_len),
        ];
        let mut at = HEADER_LEN as u64;
        for (what, off, len) in sections {
            if off != at {
                return Err(corrupt(format!(
                    "{what} section starts at byte {off}, expected {at}"
                )));
            }
            at = off
                .checked_add(len)
                .filter(|&end| end <= file_len)
                .ok_or_else(|| {
                    corrupt(format!(
                        "{what} section (bytes {off}..+{len}) runs past the end of the {file_len}-byte file"
                    ))
                })?;
        }
        if at != file_len {
            return Err(corrupt(format!(
                "sections end at byte {at} but the file is {file_len} bytes"
            )));
        }
        Ok(h)
    }

    /// Bytes of the embedding matrix.
    pub fn embeddings_len(&self) -> u64 {
        self.shape_count as u64 * self.embedding_dim as u64 * 4
    }

    /// Bytes of the index table.
    pub fn index_len(&self) -> u64 {
        self.shape_count as u64 * (LEVEL_COUNT * RECORD_LEN) as u64
    }
}

/// Where one level of one shape is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record {
    /// Absolute byte offset of the blob.
    pub offset: u64,
    /// Blob length in bytes.
    pub len: u32,
    /// Number of stored bricks (0 for a dense level).
    pub bricks: u32,
    /// [`checksum`] of the blob.
    pub checksum: u64,
}

impl Record {
    /// The record's 24 bytes.
    pub fn encode(&self) -> [u8; RECORD_LEN] {
        let mut b = [0u8; RECORD_LEN];
        put_u64(&mut b, 0, self.offset);
        put_u32(&mut b, 8, self.len);
        put_u32(&mut b, 12, self.bricks);
        put_u64(&mut b, 16, self.checksum);
        b
    }

    fn decode(b: &[u8]) -> Record {
        Record {
            offset: get_u64(b, 0),
            len: get_u32(b, 8),
            bricks: get_u32(b, 12),
            checksum: get_u64(b, 16),
        }
    }
}

/// The geometry of one level's storage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LevelLayout {
    /// Voxels per side.
    pub dim: usize,
    /// Brick edge; 0 = dense.
    pub brick: usize,
}

impl LevelLayout {
    /// Bricks per side (1 for a dense level).
    pub fn bricks_per_side(&self) -> usize {
        self.dim.checked_div(self.brick).unwrap_or(1)
    }

    /// Number of bricks in the level (0 for a dense level).
    pub fn brick_count(&self) -> usize {
        if self.brick == 0 {
            0
        } else {
            self.bricks_per_side().pow(3)
        }
    }

    /// Bytes of the brick-occupancy bitmap.
    pub fn bitmap_len(&self) -> usize {
        self.brick_count().div_ceil(8)
    }

    /// Bytes of one brick.
    pub fn brick_len(&self) -> usize {
        self.brick.pow(3)
    }

    /// Blob length for `bricks` stored bricks.
    pub fn blob_len(&self, bricks: usize) -> usize {
        if self.brick == 0 {
            self.dim.pow(3)
        } else {
            self.bitmap_len() + bricks * self.brick_len()
        }
    }
}

/// Encodes one level (values in `[0, TRUNCATION]`): the dense codes, or the occupancy
/// bitmap followed by the codes of every brick that has a non-truncated voxel. Returns
/// the blob and the number of stored bricks.
pub fn encode_level(grid: &Grid<f32>, layout: LevelLayout) -> (Vec<u8>, u32) {
    let d = layout.dim;
    debug_assert_eq!(grid.dims(), [d, d, d]);
    let codes: Vec<u8> = grid.data().iter().map(|&v| quantize(v)).collect();
    if layout.brick == 0 {
        return (codes, 0);
    }
    let e = layout.brick;
    let nb = layout.bricks_per_side();
    let mut bitmap = vec![0u8; layout.bitmap_len()];
    let mut bricks = Vec::new();
    let mut stored = 0u32;
    let mut buf = vec![0u8; layout.brick_len()];
    for bz in 0..nb {
        for by in 0..nb {
            for bx in 0..nb {
                let mut k = 0;
                let mut any = false;
                for z in bz * e..(bz + 1) * e {
                    for y in by * e..(by + 1) * e {
                        let row = (z * d + y) * d + bx * e;
                        let src = &codes[row..row + e];
                        any |= src.iter().any(|&c| c != TRUNCATED);
                        buf[k..k + e].copy_from_slice(src);
                        k += e;
                    }
                }
                if any {
                    let b = (bz * nb + by) * nb + bx;
                    bitmap[b / 8] |= 1 << (b % 8);
                    bricks.extend_from_slice(&buf);
                    stored += 1;
                }
            }
        }
    }
    bitmap.extend_from_slice(&bricks);
    (bitmap, stored)
}

/// Decodes one level blob (already length- and checksum-checked by the caller) into a
/// dense DF. Fails on an unused code or a bitmap whose population is not `bricks`.
pub fn decode_level(
    blob: &[u8],
    layout: LevelLayout,
    bricks: u32,
) -> Result<Grid<f32>, FormatError> {
    let table = decode_table();
    let d = layout.dim;
    if blob.len() != layout.blob_len(bricks as usize) {
        return Err(corrupt(format!(
            "level {d}³ blob is {} bytes, expected {}",
            blob.len(),
            layout.blob_len(bricks as usize)
        )));
    }
    let bad_code = |c: u8| corrupt(format!("level {d}³ holds the unused code {c}"));
    if layout.brick == 0 {
        let mut out = Vec::with_capacity(blob.len());
        let mut ok = true;
        for &c in blob {
            let v = table[c as usize];
            ok &= !v.is_nan();
            out.push(v);
        }
        if !ok {
            let c = *blob
                .iter()
                .find(|&&c| dequantize(c).is_none())
                .expect("bad code");
            return Err(bad_code(c));
        }
        return Ok(Grid::from_vec([d; 3], out).expect("dense level size"));
    }
    let (bitmap, data) = blob.split_at(layout.bitmap_len());
    let count: u32 = bitmap.iter().map(|b| b.count_ones()).sum();
    let extra = layout.brick_count() % 8;
    if count != bricks || (extra != 0 && bitmap[bitmap.len() - 1] >> extra != 0) {
        return Err(corrupt(format!(
            "level {d}³ brick bitmap marks {count} bricks, the index says {bricks}"
        )));
    }
    let mut grid = Grid::cube(d, TRUNCATION);
    let e = layout.brick;
    let nb = layout.bricks_per_side();
    let out = grid.data_mut();
    let mut bricks_iter = data.chunks_exact(layout.brick_len());
    let mut ok = true;
    for (byte_i, &byte) in bitmap.iter().enumerate() {
        let mut bits = byte;
        while bits != 0 {
            let b = byte_i * 8 + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let src = bricks_iter.next().expect("bitmap population checked");
            let (bx, by, bz) = (b % nb, (b / nb) % nb, b / (nb * nb));
            let mut k = 0;
            for z in bz * e..(bz + 1) * e {
                for y in by * e..(by + 1) * e {
                    let row = (z * d + y) * d + bx * e;
                    for (o, &c) in out[row..row + e].iter_mut().zip(&src[k..k + e]) {
                        let v = table[c as usize];
                        ok &= !v.is_nan();
                        *o = v;
                    }
                    k += e;
                }
            }
        }
    }
    if !ok {
        let c = *data
            .iter()
            .find(|&&c| dequantize(c).is_none())
            .expect("bad code");
        return Err(bad_code(c));
    }
    Ok(grid)
}

/// Parses the index table: `shape_count` rows of [`LEVEL_COUNT`] records, checking that
/// every blob lies inside the data section, blobs follow each other without overlap in
/// (shape, level) order, and each length matches its level's layout and brick count.
pub fn decode_index(
    bytes: &[u8],
    header: &Header,
) -> Result<Vec<[Record; LEVEL_COUNT]>, FormatError> {
    let layouts = header.layouts();
    let n = header.shape_count as usize;
    debug_assert_eq!(bytes.len() as u64, header.index_len());
    let data_end = header.data_offset + header.data_len;
    let mut at = header.data_offset;
    let mut rows = Vec::with_capacity(n);
    for i in 0..n {
        let mut row = [Record {
            offset: 0,
            len: 0,
            bricks: 0,
            checksum: 0,
        }; LEVEL_COUNT];
        for (l, slot) in row.iter_mut().enumerate() {
            let p = (i * LEVEL_COUNT + l) * RECORD_LEN;
            let r = Record::decode(&bytes[p..p + RECORD_LEN]);
            let dim = layouts[l].dim;
            if r.offset != at {
                return Err(corrupt(format!(
                    "index: shape {i} level {dim}³ starts at byte {}, expected {at} (bad offset)",
                    r.offset
                )));
            }
            if r.bricks as usize > layouts[l].brick_count() {
                return Err(corrupt(format!(
                    "index: shape {i} level {dim}³ claims {} bricks, the level has {}",
                    r.bricks,
                    layouts[l].brick_count()
                )));
            }
            let want = layouts[l].blob_len(r.bricks as usize);
            if r.len as usize != want {
                return Err(corrupt(format!(
                    "index: shape {i} level {dim}³ is {} bytes, expected {want} for {} bricks",
                    r.len, r.bricks
                )));
            }
            let end = r.offset + r.len as u64;
            if end > data_end {
                return Err(corrupt(format!(
                    "index: shape {i} level {dim}³ (bytes {}..{end}) runs past the data section (ends at {data_end})",
                    r.offset
                )));
            }
            at = end;
            *slot = r;
        }
        rows.push(row);
    }
    if at != data_end {
        return Err(corrupt(format!(
            "index: blobs end at byte {at} but the data section ends at {data_end}"
        )));
    }
    Ok(rows)
}

impl Header {
    /// The storage layout of each level.
    pub fn layouts(&self) -> [LevelLayout; LEVEL_COUNT] {
        std::array::from_fn(|l| LevelLayout {
            dim: self.level_dims[l] as usize,
            brick: self.brick_edges[l] as usize,
        })
    }
}

/// Appends one (id, class) pair to a names table: u16 length + UTF-8 bytes, twice.
pub fn encode_names(out: &mut Vec<u8>, id: &str, class: &str) {
    for s in [id, class] {
        out.extend_from_slice(&(s.len() as u16).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }
}

/// Parses a names table of `n` (id, class) pairs; it must be consumed exactly, and
/// every name must be non-empty UTF-8.
pub fn decode_names(bytes: &[u8], n: usize) -> Result<Vec<(String, String)>, FormatError> {
    let mut at = 0usize;
    let mut out = Vec::with_capacity(n);
    let mut take = |i: usize, what: &str| -> Result<String, FormatError> {
        if at + 2 > bytes.len() {
            return Err(corrupt(format!(
                "names table ends inside the {what} of shape {i}"
            )));
        }
        let len = get_u16(bytes, at) as usize;
        at += 2;
        if len == 0 || at + len > bytes.len() {
            return Err(corrupt(format!(
                "names table: the {what} of shape {i} has a bad length {len}"
            )));
        }
        let s = std::str::from_utf8(&bytes[at..at + len])
            .map_err(|_| corrupt(format!("names table: the {what} of shape {i} is not UTF-8")))?;
        at += len;
        Ok(s.to_string())
    };
    for i in 0..n {
        let id = take(i, "id")?;
        let class = take(i, "class")?;
        out.push((id, class));
    }
    if at != bytes.len() {
        return Err(corrupt(format!(
            "names table has {} bytes left over after {n} shapes",
            bytes.len() - at
        )));
    }
    Ok(out)
}

/// Parses the embedding matrix (`n × dim` little-endian f32, all finite).
pub fn decode_embeddings(bytes: &[u8], dim: usize) -> Result<Vec<f32>, FormatError> {
    let v: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(corrupt(format!(
            "embedding of shape {} has a non-finite value",
            i / dim
        )));
    }
    Ok(v)
}
