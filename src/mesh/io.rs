//! Mesh files: OBJ, PLY (ascii + binary), OFF and STL in; OBJ and binary PLY out.
//!
//! Readers take the whole file as bytes ([`parse_obj`], [`parse_ply`], [`parse_off`],
//! [`parse_stl`], or [`parse_mesh`] with a [`MeshFormat`]); [`load_mesh`] picks the
//! reader by the file's extension (case-insensitive). Every reader produces an indexed
//! triangle [`Mesh`]: polygons are fan-triangulated (`v0, vi, vi+1`), several objects in
//! one file are merged, and the result is checked (every index in range, every
//! coordinate finite, at least one triangle). Bad input is an error that says what and,
//! where the format has lines, where; no input makes a reader panic.
//!
//! Writers: [`encode_obj`] / [`write_obj`] (text, `v`/`vn`/`f`) and
//! [`encode_ply_binary`] / [`write_ply_binary`] / [`write_ply_binary_to`] (binary
//! little-endian PLY). Both carry per-vertex normals when the mesh has them.
//!
//! The OBJ, OFF and STL parsers are written here (for line numbers in errors and full
//! control of the corner cases); PLY uses `ply-rs-bw`.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::{Mesh, MeshError};

/// The mesh file formats this module reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Wavefront OBJ (text).
    Obj,
    /// Stanford PLY: ascii, binary little-endian or binary big-endian.
    Ply,
    /// Geomview / Princeton OFF (text).
    Off,
    /// STL, ascii or binary.
    Stl,
}

impl MeshFormat {
    /// All readable formats, in the order a directory scan prefers them.
    pub const ALL: [MeshFormat; 4] = [
        MeshFormat::Obj,
        MeshFormat::Ply,
        MeshFormat::Off,
        MeshFormat::Stl,
    ];

    /// The usual file extension, lower case, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Off => "off",
            MeshFormat::Stl => "stl",
        }
    }

    /// The format of an extension (without the dot), case-insensitive.
    pub fn from_extension(ext: &str) -> Option<Self> {
        MeshFormat::ALL
            .into_iter()
            .find(|f| ext.eq_ignore_ascii_case(f.extension()))
    }

    /// The format of a path, by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        path.extension()
            .and_then(|e| e.to_str())
            .and_then(Self::from_extension)
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MeshFormat::Obj => "OBJ",
            MeshFormat::Ply => "PLY",
            MeshFormat::Off => "OFF",
            MeshFormat::Stl => "STL",
        })
    }
}

/// What is wrong with the content of a mesh file.
#[derive(Debug, thiserror::Error)]
pub enum MeshParseError {
    /// The text or binary layout does not follow the format.
    #[error("{format}{}: {message}", at_line(.line))]
    Syntax {
        format: MeshFormat,
        /// 1-based line, where the format has lines and the parser knows it.
        line: Option<usize>,
        message: String,
    },
    /// A face refers to a vertex the file does not have.
    #[error(
        "{format}{}: a face refers to vertex {index} but the file has {vertices} vertices",
        at_line(.line)
    )]
    IndexOutOfRange {
        format: MeshFormat,
        line: Option<usize>,
        /// The index as written in the file (1-based for OBJ, 0-based otherwise).
        index: i64,
        vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("{format}{}: vertex {vertex} has a non-finite coordinate", at_line(.line))]
    NonFinite {
        format: MeshFormat,
        line: Option<usize>,
        vertex: usize,
    },
    /// The file parsed but holds no triangle (no faces, or only points / lines).
    #[error("{format}: the file has no triangles")]
    NoTriangles { format: MeshFormat },
    /// More vertices than a `u32` index can address.
    #[error("{format}: {vertices} vertices are more than 32-bit indices can address")]
    TooManyVertices { format: MeshFormat, vertices: usize },
}

fn at_line(line: &Option<usize>) -> String {
    match line {
        Some(l) => format!(" line {l}"),
        None => String::new(),
    }
}

/// Errors loading or writing mesh files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshIoError {
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, source: io::Error },
    #[error(
        "{}: unknown mesh file extension (expected .obj, .ply, .off or .stl)",
        .path.display()
    )]
    UnknownExtension { path: PathBuf },
    #[error("{}: {source}", .path.display())]
    Parse {
        path: PathBuf,
        source: MeshParseError,
    },
    #[error("{}: refusing to write an invalid mesh: {source}", .path.display())]
    InvalidMesh { path: PathBuf, source: MeshError },
}

/// Loads a mesh file, choosing the reader by the extension (`.obj`, `.ply`, `.off`,
/// `.stl`, any case).
pub fn load_mesh(path: impl AsRef<Path>) -> Result<Mesh, MeshIoError> {
    let path = path.as_ref();
    let format = MeshFormat::from_path(path).ok_or_else(|| MeshIoError::UnknownExtension {
        path: path.to_path_buf(),
    })?;
    let bytes = std::fs::read(path).map_err(|source| MeshIoError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_mesh(&bytes, format).map_err(|source| MeshIoError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses the bytes of a mesh file of a known format.
pub fn parse_mesh(bytes: &[u8], format: MeshFormat) -> Result<Mesh, MeshParseError> {
    match format {
        MeshFormat::Obj => parse_obj(bytes),
        MeshFormat::Ply => parse_ply(bytes),
        MeshFormat::Off => parse_off(bytes),
        MeshFormat::Stl => parse_stl(bytes),
    }
}

// ---------------------------------------------------------------------------------------
// Shared helpers

/// Lines of a text file with their 1-based numbers (LF or CRLF endings; invalid UTF-8 is
/// replaced, which only matters inside names and comments).
fn text_lines(bytes: &[u8]) -> impl Iterator<Item = (usize, Cow<'_, str>)> {
    bytes.split(|&b| b == b'\n').enumerate().map(|(i, raw)| {
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        (i + 1, String::from_utf8_lossy(raw))
    })
}

/// The part of a line before a `#` comment.
fn strip_comment(line: &str) -> &str {
    match line.find('#') {
        Some(i) => &line[..i],
        None => line,
    }
}

fn syntax(format: MeshFormat, line: usize, message: impl Into<String>) -> MeshParseError {
    MeshParseError::Syntax {
        format,
        line: Some(line),
        message: message.into(),
    }
}

fn parse_coord(
    format: MeshFormat,
    line: usize,
    tok: &str,
    what: &str,
) -> Result<f32, MeshParseError> {
    tok.parse::<f32>()
        .map_err(|_| syntax(format, line, format!("{what}: {tok:?} is not a number")))
}

/// Fan-triangulates a polygon, appending to `out`.
#[inline]
fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for i in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[i], poly[i + 1]]);
    }
}

/// Final checks shared by all readers: vertex count, finite coordinates, triangles,
/// and normals that are usable (same count, finite) or dropped.
fn finish(
    format: MeshFormat,
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    mut normals: Vec<[f32; 3]>,
) -> Result<Mesh, MeshParseError> {
    if positions.len() > u32::MAX as usize {
        return Err(MeshParseError::TooManyVertices {
            format,
            vertices: positions.len(),
        });
    }
    if let Some(vertex) = positions
        .iter()
        .position(|p| p.iter().any(|v| !v.is_finite()))
    {
        return Err(MeshParseError::NonFinite {
            format,
            line: None,
            vertex,
        });
    }
    if triangles.is_empty() {
        return Err(MeshParseError::NoTriangles { format });
    }
    let n = positions.len() as u32;
    if let Some(t) = triangles.iter().find(|t| t.iter().any(|&v| v >= n)) {
        let index = *t.iter().max().expect("three indices") as i64;
        return Err(MeshParseError::IndexOutOfRange {
            format,
            line: None,
            index,
            vertices: positions.len(),
        });
    }
    if normals.len() != positions.len() || normals.iter().any(|m| m.iter().any(|v| !v.is_finite()))
    {
        normals.clear();
    }
    Ok(Mesh {
        positions,
        triangles,
        normals,
    })
}

// ---------------------------------------------------------------------------------------
// OBJ

const NO_NORMAL: u32 = u32::MAX;

#[derive(Default)]
struct ObjState {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Normal index per vertex (`NO_NORMAL` where none was given yet).
    vertex_normal: Vec<u32>,
    /// False once a face corner lacks a normal or refers to an unusable one.
    normals_usable: bool,
    /// True while every face corner names the normal with its vertex's own index (as
    /// [`encode_obj`] writes), so normals carry over to unreferenced vertices too.
    identity_normals: bool,
    /// Largest 0-based vertex / normal reference seen, with its line (checked at the end,
    /// so forward references are tolerated).
    max_vertex_ref: Option<(usize, usize)>,
    max_normal_ref: Option<(usize, usize)>,
    poly: Vec<u32>,
}

/// Parses a Wavefront OBJ file: `v` and `vn` records, `f` faces with `v`, `v/vt`,
/// `v//vn` or `v/vt/vn` corners (1-based, negative = relative to the end), n-gons
/// fanned, all objects and groups merged. Lines (`l`), points (`p`), texture
/// coordinates, materials and unknown statements are ignored; `\` continues a line.
/// Normals are kept when every face corner names one: vertex `i` gets normal `i` when
/// the file pairs them that way throughout (as [`encode_obj`] does), otherwise the
/// first normal named for it (and normals are dropped if a vertex gets none).
pub fn parse_obj(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    let mut st = ObjState {
        normals_usable: true,
        identity_normals: true,
        ..Default::default()
    };
    let mut pending = String::new();
    let mut pending_line = 0;
    for (no, text) in text_lines(bytes) {
        let text = text.trim_end();
        if let Some(head) = text.strip_suffix('\\') {
            if pending.is_empty() {
                pending_line = no;
            }
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        if pending.is_empty() {
            obj_statement(&mut st, no, text)?;
        } else {
            pending.push_str(text);
            let joined = std::mem::take(&mut pending);
            obj_statement(&mut st, pending_line, &joined)?;
        }
    }
    if !pending.is_empty() {
        let joined = std::mem::take(&mut pending);
        obj_statement(&mut st, pending_line, &joined)?;
    }

    const F: MeshFormat = MeshFormat::Obj;
    if let Some((index, line)) = st.max_vertex_ref
        && index >= st.positions.len()
    {
        return Err(MeshParseError::IndexOutOfRange {
            format: F,
            line: Some(line),
            index: index as i64 + 1,
            vertices: st.positions.len(),
        });
    }
    let mut normals = Vec::new();
    let normal_refs_ok = st.max_normal_ref.is_none_or(|(i, _)| i < st.normals.len());
    if st.normals_usable
        && normal_refs_ok
        && st.identity_normals
        && st.normals.len() == st.positions.len()
    {
        normals = st.normals;
    } else if st.normals_usable
        && normal_refs_ok
        && !st.normals.is_empty()
        && st.vertex_normal.len() == st.positions.len()
        && st.vertex_normal.iter().all(|&k| k != NO_NORMAL)
    {
        normals = st
            .vertex_normal
            .iter()
            .map(|&k| st.normals[k as usize])
            .collect();
    }
    finish(F, st.positions, st.triangles, normals)
}

fn obj_statement(st: &mut ObjState, line: usize, text: &str) -> Result<(), MeshParseError> {
    const F: MeshFormat = MeshFormat::Obj;
    let mut toks = strip_comment(text).split_ascii_whitespace();
    match toks.next() {
        Some("v") => {
            let p = obj_vec3(&mut toks, line, "vertex")?;
            if p.iter().any(|v| !v.is_finite()) {
                return Err(MeshParseError::NonFinite {
                    format: F,
                    line: Some(line),
                    vertex: st.positions.len(),
                });
            }
            st.positions.push(p);
        }
        Some("vn") => {
            let n = obj_vec3(&mut toks, line, "normal")?;
            st.normals.push(n);
        }
        Some("f") | Some("fo") => {
            st.poly.clear();
            for tok in toks {
                let mut parts = tok.split('/');
                let v = obj_index(
                    parts.next().unwrap_or(""),
                    st.positions.len(),
                    line,
                    "vertex",
                )?;
                let _vt = parts.next();
                let vn = match parts.next() {
                    Some(s) if !s.is_empty() => {
                        Some(obj_index(s, st.normals.len(), line, "normal")?)
                    }
                    _ => None,
                };
                if vn != Some(v) {
                    st.identity_normals = false;
                }
                if parts.next().is_some() {
                    return Err(syntax(
                        F,
                        line,
                        format!("face corner {tok:?} has more than three parts"),
                    ));
                }
                if v >= u32::MAX as usize {
                    // No file can define that many vertices (32-bit indices).
                    return Err(MeshParseError::IndexOutOfRange {
                        format: F,
                        line: Some(line),
                        index: v as i64 + 1,
                        vertices: st.positions.len(),
                    });
                }
                if st.max_vertex_ref.is_none_or(|(m, _)| v > m) {
                    st.max_vertex_ref = Some((v, line));
                }
                match vn {
                    Some(k) if v < st.positions.len() && k < u32::MAX as usize => {
                        if st.max_normal_ref.is_none_or(|(m, _)| k > m) {
                            st.max_normal_ref = Some((k, line));
                        }
                        if st.vertex_normal.len() < st.positions.len() {
                            st.vertex_normal.resize(st.positions.len(), NO_NORMAL);
                        }
                        if st.vertex_normal[v] == NO_NORMAL {
                            st.vertex_normal[v] = k as u32;
                        }
                    }
                    _ => st.normals_usable = false,
                }
                st.poly.push(v as u32);
            }
            if st.poly.len() < 3 {
                return Err(syntax(
                    F,
                    line,
                    format!(
                        "a face needs at least 3 vertices, this one has {}",
                        st.poly.len()
                    ),
                ));
            }
            fan(&st.poly, &mut st.triangles);
        }
        _ => {}
    }
    Ok(())
}

fn obj_vec3<'a>(
    toks: &mut impl Iterator<Item = &'a str>,
    line: usize,
    what: &str,
) -> Result<[f32; 3], MeshParseError> {
    let mut p = [0f32; 3];
    for (a, v) in p.iter_mut().enumerate() {
        let tok = toks.next().ok_or_else(|| {
            syntax(
                MeshFormat::Obj,
                line,
                format!("{what} has {a} coordinates, needs 3"),
            )
        })?;
        *v = parse_coord(MeshFormat::Obj, line, tok, what)?;
    }
    Ok(p)
}

/// A 1-based or negative (relative) OBJ index → 0-based. `count` is the number of
/// records defined so far (for negative indices).
fn obj_index(tok: &str, count: usize, line: usize, what: &str) -> Result<usize, MeshParseError> {
    const F: MeshFormat = MeshFormat::Obj;
    let i: i64 = tok.parse().map_err(|_| {
        syntax(
            F,
            line,
            format!("face {what} index {tok:?} is not an integer"),
        )
    })?;
    if i > 0 {
        Ok(i as usize - 1)
    } else if i < 0 {
        let k = count as i64 + i;
        if k < 0 {
            return Err(MeshParseError::IndexOutOfRange {
                format: F,
                line: Some(line),
                index: i,
                vertices: count,
            });
        }
        Ok(k as usize)
    } else {
        Err(syntax(
            F,
            line,
            format!("face {what} index 0 (OBJ indices start at 1)"),
        ))
    }
}

// ---------------------------------------------------------------------------------------
// OFF

/// Parses an OFF file: an optional `[ST][C][N]OFF` keyword line (also glued to the
/// counts, `OFF490 518 0`, as in ModelNet), the counts line `vertices faces [edges]`,
/// one vertex per line (`x y z`, then normals for `NOFF`, colours ignored), one face per
/// line (`n i0 … i(n-1)`, colours ignored, n-gons fanned). `#` starts a comment; blank
/// lines are skipped. 4D, n-dimensional and binary OFF are rejected.
pub fn parse_off(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    const F: MeshFormat = MeshFormat::Off;
    let mut lines = text_lines(bytes).filter_map(|(no, text)| {
        let t = strip_comment(&text).trim();
        if t.is_empty() {
            None
        } else {
            Some((no, t.to_string()))
        }
    });

    let Some((first_no, first)) = lines.next() else {
        return Err(MeshParseError::Syntax {
            format: F,
            line: None,
            message: "the file is empty".into(),
        });
    };
    let mut toks: Vec<&str> = first.split_ascii_whitespace().collect();
    let mut has_normals = false;
    let counts_line;
    let counts_text;
    let upper = toks[0].to_ascii_uppercase();
    if let Some(pos) = upper.find("OFF") {
        let prefix = &toks[0][..pos];
        let suffix = &toks[0][pos + 3..];
        if prefix.contains('4') || prefix.contains('n') {
            return Err(syntax(
                F,
                first_no,
                format!("{:?}: only 3D OFF is supported", toks[0]),
            ));
        }
        if !prefix
            .chars()
            .all(|c| matches!(c, 'S' | 'T' | 'C' | 'N' | 's' | 't' | 'c'))
        {
            return Err(syntax(
                F,
                first_no,
                format!("{:?} is not an OFF keyword", toks[0]),
            ));
        }
        has_normals = prefix.contains('N');
        let mut rest: Vec<&str> = Vec::new();
        if !suffix.is_empty() {
            rest.push(suffix);
        }
        rest.extend_from_slice(&toks[1..]);
        if rest
            .first()
            .is_some_and(|t| t.eq_ignore_ascii_case("BINARY"))
        {
            return Err(syntax(F, first_no, "binary OFF is not supported"));
        }
        if rest.is_empty() {
            let Some((no, text)) = lines.next() else {
                return Err(syntax(F, first_no, "the file ends before the counts line"));
            };
            counts_line = no;
            counts_text = text;
            toks = counts_text.split_ascii_whitespace().collect();
        } else {
            counts_line = first_no;
            toks = rest;
        }
    } else if toks[0].parse::<u64>().is_ok() {
        counts_line = first_no;
    } else {
        return Err(syntax(
            F,
            first_no,
            format!(
                "expected the OFF keyword or a counts line, found {:?}",
                toks[0]
            ),
        ));
    }

    let count = |i: usize, what: &str| -> Result<usize, MeshParseError> {
        let tok = toks.get(i).ok_or_else(|| {
            syntax(
                F,
                counts_line,
                format!("the counts line lacks the number of {what}"),
            )
        })?;
        tok.parse::<usize>().map_err(|_| {
            syntax(
                F,
                counts_line,
                format!("number of {what} {tok:?} is not a count"),
            )
        })
    };
    let nv = count(0, "vertices")?;
    let nf = count(1, "faces")?;
    if nv > u32::MAX as usize {
        return Err(MeshParseError::TooManyVertices {
            format: F,
            vertices: nv,
        });
    }

    // A vertex line has at least 6 bytes ("0 0 0\n"), a face line at least 8.
    let mut positions = Vec::with_capacity(nv.min(bytes.len() / 6));
    let mut normals = Vec::with_capacity(if has_normals {
        nv.min(bytes.len() / 12)
    } else {
        0
    });
    let mut normals_ok = has_normals;
    for k in 0..nv {
        let (no, text) = lines.next().ok_or_else(|| MeshParseError::Syntax {
            format: F,
            line: None,
            message: format!("the file ends after {k} of {nv} vertices"),
        })?;
        let t: Vec<&str> = text.split_ascii_whitespace().collect();
        if t.len() < 3 {
            return Err(syntax(
                F,
                no,
                format!("vertex {k} has {} coordinates, needs 3", t.len()),
            ));
        }
        let mut p = [0f32; 3];
        for a in 0..3 {
            p[a] = parse_coord(F, no, t[a], "vertex")?;
        }
        if p.iter().any(|v| !v.is_finite()) {
            return Err(MeshParseError::NonFinite {
                format: F,
                line: Some(no),
                vertex: k,
            });
        }
        positions.push(p);
        if normals_ok {
            let n: Option<Vec<f32>> = t
                .get(3..6)
                .map(|s| s.iter().filter_map(|v| v.parse().ok()).collect());
            match n {
                Some(n) if n.len() == 3 => normals.push([n[0], n[1], n[2]]),
                _ => normals_ok = false,
            }
        }
    }
    if !normals_ok {
        normals.clear();
    }

    let mut triangles = Vec::with_capacity(nf.min(bytes.len() / 8));
    let mut poly = Vec::new();
    for k in 0..nf {
        let (no, text) = lines.next().ok_or_else(|| MeshParseError::Syntax {
            format: F,
            line: None,
            message: format!("the file ends after {k} of {nf} faces"),
        })?;
        let mut t = text.split_ascii_whitespace();
        let n_tok = t.next().unwrap_or("");
        let n: usize = n_tok
            .parse()
            .map_err(|_| syntax(F, no, format!("face vertex count {n_tok:?} is not a count")))?;
        if n < 3 {
            return Err(syntax(
                F,
                no,
                format!("a face needs at least 3 vertices, this one has {n}"),
            ));
        }
        poly.clear();
        for j in 0..n {
            let tok = t
                .next()
                .ok_or_else(|| syntax(F, no, format!("face says {n} vertices but lists {j}")))?;
            let i: i64 = tok.parse().map_err(|_| {
                syntax(
                    F,
                    no,
                    format!("face vertex index {tok:?} is not an integer"),
                )
            })?;
            if i < 0 || i as u64 >= nv as u64 {
                return Err(MeshParseError::IndexOutOfRange {
                    format: F,
                    line: Some(no),
                    index: i,
                    vertices: nv,
                });
            }
            poly.push(i as u32);
        }
        fan(&poly, &mut triangles);
    }
    finish(F, positions, triangles, normals)
}

// ---------------------------------------------------------------------------------------
// STL

/// Parses an STL file, ascii or binary. A file is binary when its size matches the
/// triangle count in its header (`84 + 50·n` bytes, trailing bytes tolerated when it
/// does not start with `solid`), ascii when it starts with `solid`. Identical corner
/// positions are welded into shared vertices; the facet normals are ignored.
pub fn parse_stl(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    const F: MeshFormat = MeshFormat::Stl;
    let binary_size = (bytes.len() >= 84).then(|| {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        (n, 84 + 50 * n)
    });
    let starts_solid = {
        let head = &bytes[..bytes.len().min(64)];
        let start = head
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(head.len());
        head[start..].len() >= 5 && head[start..start + 5].eq_ignore_ascii_case(b"solid")
    };
    match binary_size {
        Some((n, size)) if size == bytes.len() as u64 => {
            return parse_stl_binary(bytes, n as usize);
        }
        Some((n, size)) if size < bytes.len() as u64 && !starts_solid => {
            return parse_stl_binary(bytes, n as usize);
        }
        _ => {}
    }
    if starts_solid {
        return parse_stl_ascii(bytes).map_err(|e| match binary_size {
            // Binary files whose 80-byte header starts with "solid" exist; if the size is
            // off too, say both.
            Some((n, size)) if bytes[..bytes.len().min(1024)].contains(&0) => {
                MeshParseError::Syntax {
                    format: F,
                    line: None,
                    message: format!(
                        "neither valid ascii STL ({e}) nor binary STL (the header says {n} \
                     triangles, {size} bytes, but the file has {})",
                        bytes.len()
                    ),
                }
            }
            _ => e,
        });
    }
    match binary_size {
        Some((n, size)) => Err(MeshParseError::Syntax {
            format: F,
            line: None,
            message: format!(
                "binary STL header says {n} triangles ({size} bytes) but the file has {} bytes \
                 (truncated?), and it is not ascii STL (no leading \"solid\")",
                bytes.len()
            ),
        }),
        None => Err(MeshParseError::Syntax {
            format: F,
            line: None,
            message: format!(
                "{} bytes are neither ascii STL (no leading \"solid\") nor binary STL \
                 (shorter than the 84-byte header)",
                bytes.len()
            ),
        }),
    }
}

/// Welds STL corners with identical coordinates into one vertex.
#[derive(Default)]
struct Welder {
    map: HashMap<[u32; 3], u32>,
    positions: Vec<[f32; 3]>,
}

impl Welder {
    fn vertex(&mut self, p: [f32; 3]) -> u32 {
        // +0.0 and -0.0 are the same point.
        let key = p.map(|v| if v == 0.0 { 0u32 } else { v.to_bits() });
        *self.map.entry(key).or_insert_with(|| {
            self.positions.push(p);
            (self.positions.len() - 1) as u32
        })
    }
}

fn parse_stl_binary(bytes: &[u8], n: usize) -> Result<Mesh, MeshParseError> {
    const F: MeshFormat = MeshFormat::Stl;
    let mut w = Welder::default();
    let mut triangles = Vec::with_capacity(n);
    for (k, rec) in bytes[84..84 + 50 * n].chunks_exact(50).enumerate() {
        let f = |o: usize| f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
        let mut t = [0u32; 3];
        for (c, slot) in t.iter_mut().enumerate() {
            let o = 12 + 12 * c;
            let p = [f(o), f(o + 4), f(o + 8)];
            if p.iter().any(|v| !v.is_finite()) {
                return Err(MeshParseError::Syntax {
                    format: F,
                    line: None,
                    message: format!("binary triangle {k} has a non-finite coordinate"),
                });
            }
            *slot = w.vertex(p);
        }
        triangles.push(t);
    }
    finish(F, w.positions, triangles, Vec::new())
}

fn parse_stl_ascii(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    const F: MeshFormat = MeshFormat::Stl;
    let mut w = Welder::default();
    let mut triangles = Vec::new();
    let mut poly: Vec<u32> = Vec::new();
    let mut in_loop: Option<usize> = None;
    for (no, text) in text_lines(bytes) {
        let mut t = text.split_ascii_whitespace();
        let Some(kw) = t.next() else { continue };
        match kw.to_ascii_lowercase().as_str() {
            "solid" | "endsolid" | "facet" | "endfacet" => {
                if in_loop.is_some() {
                    return Err(syntax(
                        F,
                        no,
                        format!("{kw:?} inside an outer loop (missing endloop)"),
                    ));
                }
            }
            "outer" => {
                if in_loop.is_some() {
                    return Err(syntax(F, no, "outer loop inside an outer loop"));
                }
                in_loop = Some(no);
                poly.clear();
            }
            "vertex" => {
                if in_loop.is_none() {
                    return Err(syntax(F, no, "vertex outside an outer loop"));
                }
                let mut p = [0f32; 3];
                for (a, v) in p.iter_mut().enumerate() {
                    let tok = t.next().ok_or_else(|| {
                        syntax(F, no, format!("vertex has {a} coordinates, needs 3"))
                    })?;
                    *v = parse_coord(F, no, tok, "vertex")?;
                }
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(MeshParseError::NonFinite {
                        format: F,
                        line: Some(no),
                        vertex: w.positions.len(),
                    });
                }
                poly.push(w.vertex(p));
            }
            "endloop" => {
                if in_loop.take().is_none() {
                    return Err(syntax(F, no, "endloop without outer loop"));
                }
                if poly.len() < 3 {
                    return Err(syntax(
                        F,
                        no,
                        format!(
                            "a facet needs at least 3 vertices, this one has {}",
                            poly.len()
                        ),
                    ));
                }
                fan(&poly, &mut triangles);
            }
            _ => {
                return Err(syntax(
                    F,
                    no,
                    format!("unexpected {kw:?} (not an ascii STL keyword)"),
                ));
            }
        }
    }
    if let Some(no) = in_loop {
        return Err(syntax(F, no, "the file ends inside this outer loop"));
    }
    finish(F, w.positions, triangles, Vec::new())
}

// ---------------------------------------------------------------------------------------
// PLY

mod ply {
    use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};

    /// A PLY vertex: position and optional normal, from any scalar type.
    #[derive(Default)]
    pub(super) struct Vertex {
        pub p: [f64; 3],
        pub n: [f64; 3],
    }

    impl Vertex {
        fn slot(&mut self, name: &str) -> Option<&mut f64> {
            Some(match name {
                "x" => &mut self.p[0],
                "y" => &mut self.p[1],
                "z" => &mut self.p[2],
                "nx" => &mut self.n[0],
                "ny" => &mut self.n[1],
                "nz" => &mut self.n[2],
                _ => return None,
            })
        }

        fn set(&mut self, name: &str, v: f64) -> PropertyAccessResult {
            match self.slot(name) {
                Some(s) => {
                    *s = v;
                    PropertyAccessResult::Set
                }
                None => PropertyAccessResult::Ignored,
            }
        }
    }

    impl PropertyAccess for Vertex {
        fn new() -> Self {
            Self::default()
        }
        fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
            let v = match property {
                Property::Char(v) => f64::from(v),
                Property::UChar(v) => f64::from(v),
                Property::Short(v) => f64::from(v),
                Property::UShort(v) => f64::from(v),
                Property::Int(v) => f64::from(v),
                Property::UInt(v) => f64::from(v),
                Property::Float(v) => f64::from(v),
                Property::Double(v) => v,
                _ => {
                    return if self.slot(name).is_some() {
                        PropertyAccessResult::UnsupportedType
                    } else {
                        PropertyAccessResult::Ignored
                    };
                }
            };
            self.set(name, v)
        }
        fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
            self.set(name, f64::from(v))
        }
        fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
            self.set(name, v)
        }
    }

    /// A PLY face: its vertex index list, from any integer list type.
    #[derive(Default)]
    pub(super) struct Face {
        pub indices: Vec<i64>,
    }

    fn is_index_list(name: &str) -> bool {
        name == "vertex_indices" || name == "vertex_index"
    }

    impl PropertyAccess for Face {
        fn new() -> Self {
            Self::default()
        }
        fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
            if !is_index_list(name) {
                return PropertyAccessResult::Ignored;
            }
            self.indices = match property {
                Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
                Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
                Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
                Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
                Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
                Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
                _ => return PropertyAccessResult::UnsupportedType,
            };
            PropertyAccessResult::Set
        }
    }

    /// An element this reader does not use (edges, materials, …): read and dropped.
    pub(super) struct Ignored;

    impl PropertyAccess for Ignored {
        fn new() -> Self {
            Ignored
        }
    }
}

/// Parses a PLY file (ascii, binary little-endian or binary big-endian): the `vertex`
/// element's `x`, `y`, `z` (any scalar type; `nx`, `ny`, `nz` kept as normals when all
/// three are present) and the `face` element's `vertex_indices` or `vertex_index` list
/// (any integer type; n-gons fanned). Other elements and properties are skipped.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    use ply_rs_bw::parser::{Parser, Reader};
    use ply_rs_bw::ply::PropertyType;
    const F: MeshFormat = MeshFormat::Ply;
    let invalid = |message: String| MeshParseError::Syntax {
        format: F,
        line: None,
        message,
    };

    if !bytes.starts_with(b"ply") {
        return Err(invalid(
            "not a PLY file (it does not start with \"ply\")".into(),
        ));
    }
    let mut reader = Reader::new(bytes);
    let header = Parser::<ply::Ignored>::new()
        .read_header(&mut reader)
        .map_err(|e| invalid(format!("bad header: {e}")))?;

    let vdef = header
        .elements
        .get("vertex")
        .ok_or_else(|| invalid("the header has no \"vertex\" element".into()))?;
    for axis in ["x", "y", "z"] {
        match vdef.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(invalid(format!(
                    "vertex property {axis:?} is a list, expected a number"
                )));
            }
            None => {
                return Err(invalid(format!(
                    "the vertex element has no {axis:?} property"
                )));
            }
        }
    }
    let has_normals = ["nx", "ny", "nz"].iter().all(|n| {
        matches!(
            vdef.properties.get(*n).map(|p| &p.data_type),
            Some(PropertyType::Scalar(_))
        )
    });
    let fdef = header.elements.get("face").ok_or_else(|| {
        invalid("the header has no \"face\" element (a point cloud is not a mesh)".into())
    })?;
    let list = fdef
        .properties
        .get("vertex_indices")
        .or_else(|| fdef.properties.get("vertex_index"))
        .ok_or_else(|| invalid("the face element has no \"vertex_indices\" list".into()))?;
    if !matches!(list.data_type, PropertyType::List(..)) {
        return Err(invalid(format!(
            "face property {:?} is not a list",
            list.name
        )));
    }

    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for (name, def) in &header.elements {
        let read_err =
            |e: ply_rs_bw::parser::ParseError| invalid(format!("reading element {name:?}: {e}"));
        match name.as_str() {
            "vertex" => {
                vertices = Parser::<ply::Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
            "face" => {
                faces = Parser::<ply::Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
            _ => {
                Parser::<ply::Ignored>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
        }
    }

    let nv = vertices.len();
    let mut positions = Vec::with_capacity(nv);
    for (k, v) in vertices.iter().enumerate() {
        let p = v.p.map(|c| c as f32);
        if p.iter().any(|c| !c.is_finite()) {
            return Err(MeshParseError::NonFinite {
                format: F,
                line: None,
                vertex: k,
            });
        }
        positions.push(p);
    }
    let normals = if has_normals {
        vertices.iter().map(|v| v.n.map(|c| c as f32)).collect()
    } else {
        Vec::new()
    };
    drop(vertices);

    let mut triangles = Vec::with_capacity(faces.len());
    let mut poly = Vec::new();
    for (k, f) in faces.iter().enumerate() {
        if f.indices.len() < 3 {
            return Err(invalid(format!(
                "face {k} has {} vertices, needs at least 3",
                f.indices.len()
            )));
        }
        poly.clear();
        for &i in &f.indices {
            if i < 0 || i as u64 >= nv as u64 {
                return Err(MeshParseError::IndexOutOfRange {
                    format: F,
                    line: None,
                    index: i,
                    vertices: nv,
                });
            }
            poly.push(i as u32);
        }
        fan(&poly, &mut triangles);
    }
    finish(F, positions, triangles, normals)
}

// ---------------------------------------------------------------------------------------
// Writers

/// The mesh as OBJ text: `v` lines, `vn` lines when the mesh has one normal per vertex,
/// and `f` lines (`a//a b//b c//c` with normals). Coordinates are written in Rust's
/// shortest round-trip form, so reading the file back gives the same `f32`s.
///
/// The mesh should pass [`Mesh::validate`]; [`write_obj`] checks that.
pub fn encode_obj(mesh: &Mesh) -> Vec<u8> {
    use std::fmt::Write as _;
    let with_normals = has_vertex_normals(mesh);
    let mut s = String::with_capacity(mesh.positions.len() * 36 + mesh.triangles.len() * 24 + 64);
    let _ = writeln!(
        s,
        "# shapecomplete mesh: {} vertices, {} triangles",
        mesh.positions.len(),
        mesh.triangles.len()
    );
    for p in &mesh.positions {
        let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
    }
    if with_normals {
        for n in &mesh.normals {
            let _ = writeln!(s, "vn {} {} {}", n[0], n[1], n[2]);
        }
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| u64::from(v) + 1);
        if with_normals {
            let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
        } else {
            let _ = writeln!(s, "f {a} {b} {c}");
        }
    }
    s.into_bytes()
}

/// Writes the mesh as an OBJ file (see [`encode_obj`]). Fails on an invalid mesh or an
/// I/O error, naming the file.
pub fn write_obj(path: impl AsRef<Path>, mesh: &Mesh) -> Result<(), MeshIoError> {
    let path = path.as_ref();
    mesh.validate().map_err(|source| MeshIoError::InvalidMesh {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, encode_obj(mesh)).map_err(|source| MeshIoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The mesh as a binary little-endian PLY: `float x y z` (and `float nx ny nz` when the
/// mesh has one normal per vertex), faces as `list uchar int vertex_indices`.
///
/// The mesh should pass [`Mesh::validate`]; [`write_ply_binary`] checks that.
pub fn encode_ply_binary(mesh: &Mesh) -> Vec<u8> {
    let per_vertex = if has_vertex_normals(mesh) { 24 } else { 12 };
    let mut out =
        Vec::with_capacity(256 + mesh.positions.len() * per_vertex + mesh.triangles.len() * 13);
    write_ply_binary_to(&mut out, mesh).expect("writing to a Vec cannot fail");
    out
}

/// Writes the mesh as a binary little-endian PLY (see [`encode_ply_binary`]) to any
/// writer (wrap files in a `BufWriter`).
pub fn write_ply_binary_to<W: Write>(writer: &mut W, mesh: &Mesh) -> io::Result<()> {
    let with_normals = has_vertex_normals(mesh);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment shapecomplete\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        mesh.positions.len()
    );
    if with_normals {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    header.push_str(&format!(
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.triangles.len()
    ));
    writer.write_all(header.as_bytes())?;
    let mut buf = Vec::with_capacity(64 * 1024);
    for (i, p) in mesh.positions.iter().enumerate() {
        for v in p {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        if with_normals {
            for v in &mesh.normals[i] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        if buf.len() >= 60 * 1024 {
            writer.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.triangles {
        buf.push(3);
        for v in t {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        if buf.len() >= 60 * 1024 {
            writer.write_all(&buf)?;
            buf.clear();
        }
    }
    writer.write_all(&buf)?;
    writer.flush()
}

/// Writes the mesh as a binary little-endian PLY file. Fails on an invalid mesh or an
/// I/O error, naming the file.
pub fn write_ply_binary(path: impl AsRef<Path>, mesh: &Mesh) -> Result<(), MeshIoError> {
    let path = path.as_ref();
    mesh.validate().map_err(|source| MeshIoError::InvalidMesh {
        path: path.to_path_buf(),
        source,
    })?;
    let io_err = |source| MeshIoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io_err)?;
    let mut w = io::BufWriter::new(file);
    write_ply_binary_to(&mut w, mesh).map_err(io_err)?;
    w.into_inner()
        .map_err(|e| io_err(e.into_error()))?
        .sync_all()
        .map_err(io_err)
}

pub(crate) fn has_vertex_normals(mesh: &Mesh) -> bool {
    !mesh.normals.is_empty() && mesh.normals.len() == mesh.positions.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn approx(a: [f32; 3], b: [f32; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6)
    }

    // ----- OBJ -----

    #[test]
    fn obj_polygons_negative_indices_objects_and_continuations() {
        let text = "# a comment\r\n\
            mtllib x.mtl\r\n\
            o first\r\n\
            v 0 0 0\r\n\
            v 1 0 0 # trailing comment\r\n\
            v 1 1 0\r\n\
            v 0 1 0\r\n\
            vt 0 0\r\n\
            f 1/1 2/1 3/1 4/1\r\n\
            o second\r\n\
            g part\r\n\
            v 0 0 2.5\r\n\
            v 1 0 2.5\r\n\
            v 0 1 \\\r\n\
            2.5\r\n\
            usemtl red\r\n\
            f -3 -2 -1\r\n\
            l 1 2\r\n\
            p 3\r\n";
        let m = parse_obj(text.as_bytes()).unwrap();
        assert_eq!(m.vertex_count(), 7);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6]]);
        assert!(approx(m.positions[6], [0.0, 1.0, 2.5]));
        assert!(m.normals.is_empty());
    }

    #[test]
    fn obj_normals_are_kept_when_every_corner_has_one() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3/5/2\n";
        let m = parse_obj(text.as_bytes()).unwrap();
        assert_eq!(
            m.normals,
            vec![[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
        );
        let partial = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3\n";
        assert!(parse_obj(partial.as_bytes()).unwrap().normals.is_empty());
    }

    #[test]
    fn obj_errors_say_what_and_where() {
        let err = |t: &str| parse_obj(t.as_bytes()).unwrap_err();
        let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
        assert!(
            matches!(
                e,
                MeshParseError::IndexOutOfRange {
                    line: Some(5),
                    index: 9,
                    vertices: 3,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("line 5"), "{e}");
        let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n");
        assert!(
            matches!(
                e,
                MeshParseError::IndexOutOfRange {
                    line: Some(4),
                    index: 99999999999,
                    ..
                }
            ),
            "{e}"
        );
        let e = err("v 0 0 0\nv 1 0 0\nf -1 -2 -3\n");
        assert!(
            matches!(
                e,
                MeshParseError::IndexOutOfRange {
                    line: Some(3),
                    index: -3,
                    ..
                }
            ),
            "{e}"
        );
        let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
        assert!(
            e.to_string().contains("line 4") && e.to_string().contains("index 0"),
            "{e}"
        );
        let e = err("v 0 0 0\nv 1 zero 0\n");
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("\"zero\""),
            "{e}"
        );
        let e = err("v 0 0 0\nv 1 0\n");
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = err("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
        assert!(
            matches!(
                e,
                MeshParseError::NonFinite {
                    line: Some(2),
                    vertex: 1,
                    ..
                }
            ),
            "{e}"
        );
        let e = err("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n");
        assert!(matches!(e, MeshParseError::NonFinite { .. }), "{e}");
        let e = err("v 0 0 0\nv 1 0 0\nf 1 2\n");
        assert!(e.to_string().contains("at least 3"), "{e}");
        let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n");
        assert!(matches!(e, MeshParseError::NoTriangles { .. }), "{e}");
        assert!(matches!(err(""), MeshParseError::NoTriangles { .. }));
        let e = err("v 0 0 0\nf 1/2/3/4 1 1\n");
        assert!(e.to_string().contains("line 2"), "{e}");
    }

    // ----- PLY -----

    const PLY_ASCII: &str = "ply\n\
        format ascii 1.0\n\
        comment made by hand\n\
        element vertex 5\n\
        property float x\n\
        property double y\n\
        property float z\n\
        property uchar red\n\
        element face 2\n\
        property list uchar uint vertex_indices\n\
        property int flags\n\
        element edge 1\n\
        property int vertex1\n\
        property int vertex2\n\
        end_header\n\
        0 0 0 255\n\
        1 0 0 0\n\
        1 1 0.5 0\n\
        0 1 0.25 0\n\
        0.5 0.5 3 0\n\
        4 0 1 2 3 7\n\
        3 0 1 4 0\n\
        0 1\n";

    #[test]
    fn ply_ascii_with_extra_properties_and_elements() {
        let m = parse_ply(PLY_ASCII.as_bytes()).unwrap();
        assert_eq!(m.vertex_count(), 5);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
        assert!(approx(m.positions[3], [0.0, 1.0, 0.25]));
        assert!(approx(m.positions[4], [0.5, 0.5, 3.0]));
        assert!(m.normals.is_empty());
    }

    /// A binary PLY built by hand: 4 double vertices with normals, a quad as
    /// `list <count> <index> <name>`.
    fn binary_ply(big_endian: bool, count_ty: &str, index_ty: &str, name: &str) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = format!(
            "ply\nformat {format} 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
             property double z\nproperty float nx\nproperty float ny\nproperty float nz\n\
             element face 1\nproperty list {count_ty} {index_ty} {name}\nend_header\n"
        )
        .into_bytes();
        let pts = [
            [0.0f64, 0.0, 1.5],
            [2.0, 0.0, 1.5],
            [2.0, 3.0, 1.5],
            [0.0, 3.0, 1.5],
        ];
        for p in pts {
            for v in p {
                b.extend_from_slice(&if big_endian {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            for v in [0.0f32, 0.0, 1.0] {
                b.extend_from_slice(&if big_endian {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
        }
        let int = |v: u32, ty: &str| -> Vec<u8> {
            let (le, be): (Vec<u8>, Vec<u8>) = match ty {
                "uchar" | "char" => (vec![v as u8], vec![v as u8]),
                "ushort" | "short" => (
                    (v as u16).to_le_bytes().to_vec(),
                    (v as u16).to_be_bytes().to_vec(),
                ),
                _ => (v.to_le_bytes().to_vec(), v.to_be_bytes().to_vec()),
            };
            if big_endian { be } else { le }
        };
        b.extend(int(4, count_ty));
        for i in [0, 1, 2, 3] {
            b.extend(int(i, index_ty));
        }
        b
    }

    #[test]
    fn ply_binary_both_endiannesses_any_int_types() {
        for (be, ct, it, name) in [
            (false, "uchar", "int", "vertex_indices"),
            (true, "uchar", "int", "vertex_indices"),
            (false, "int", "uint", "vertex_index"),
            (true, "ushort", "short", "vertex_index"),
            (false, "uchar", "uchar", "vertex_indices"),
        ] {
            let m = parse_ply(&binary_ply(be, ct, it, name))
                .unwrap_or_else(|e| panic!("{be} {ct} {it}: {e}"));
            assert_eq!(m.vertex_count(), 4);
            assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
            assert_eq!(m.positions[2], [2.0, 3.0, 1.5]);
            assert_eq!(m.normals, vec![[0.0, 0.0, 1.0]; 4]);
        }
    }

    #[test]
    fn ply_errors() {
        let err = |b: &[u8]| parse_ply(b).unwrap_err().to_string();
        let points = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                      property float z\nend_header\n0 0 0\n";
        assert!(err(points.as_bytes()).contains("no \"face\" element"));
        let no_z = PLY_ASCII.replace("property float z\n", "");
        assert!(err(no_z.as_bytes()).contains("\"z\""));
        let bad_index = PLY_ASCII.replace("3 0 1 4 0", "3 0 1 5 0");
        let e = parse_ply(bad_index.as_bytes()).unwrap_err();
        assert!(
            matches!(
                e,
                MeshParseError::IndexOutOfRange {
                    index: 5,
                    vertices: 5,
                    ..
                }
            ),
            "{e}"
        );
        let short = PLY_ASCII.replace("0.5 0.5 3 0\n", "");
        assert!(err(short.as_bytes()).starts_with("PLY"));
        let nan = PLY_ASCII.replace("0.5 0.5 3 0", "0.5 nan 3 0");
        assert!(
            err(nan.as_bytes()).contains("Line 20"),
            "ascii NaN is a syntax error"
        );
        let mut nan = binary_ply(false, "uchar", "int", "vertex_indices");
        let body = nan.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let second_vertex_z = body + 36 + 16;
        nan[second_vertex_z..second_vertex_z + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        let e = parse_ply(&nan).unwrap_err();
        assert!(
            matches!(e, MeshParseError::NonFinite { vertex: 1, .. }),
            "{e}"
        );
        assert!(err(b"plyx").contains("PLY"));
        assert!(err(b"not a ply").contains("does not start with"));
        let bin = binary_ply(false, "uchar", "int", "vertex_indices");
        for cut in [bin.len() - 1, bin.len() - 5, bin.len() / 2, 200] {
            assert!(parse_ply(&bin[..cut]).is_err(), "cut at {cut}");
        }
        let huge = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n\
                    property float y\nproperty float z\nelement face 4000000000\n\
                    property list uchar int vertex_indices\nend_header\n\x00\x00";
        assert!(parse_ply(huge.as_bytes()).is_err());
    }

    // ----- OFF -----

    #[test]
    fn off_variants() {
        let text = "OFF\n# a cube corner\n\n4 2 0\n0 0 0\n1 0 0 # c\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n3 0 1 3\n";
        let m = parse_off(text.as_bytes()).unwrap();
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        // No keyword, counts on the first line.
        let m = parse_off(b"3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        // ModelNet's glued header, CRLF, colours on vertices.
        let m =
            parse_off(b"OFF3 1 0\r\n0 0 0 1 1 1\r\n1 0 0 1 1 1\r\n0 -1.5e1 0 1 1 1\r\n3 2 1 0\r\n")
                .unwrap();
        assert_eq!(m.triangles, vec![[2, 1, 0]]);
        assert_eq!(m.positions[2], [0.0, -15.0, 0.0]);
        assert!(m.normals.is_empty());
        // Keyword and counts on one line; normals from NOFF.
        let m = parse_off(b"NOFF 3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n").unwrap();
        assert_eq!(m.normals, vec![[0.0, 0.0, 1.0]; 3]);
        let m = parse_off(b"COFF\n3 1 0\n0 0 0 9 9 9 9\n1 0 0 9 9 9 9\n0 1 0 9 9 9 9\n3 0 1 2\n")
            .unwrap();
        assert!(m.normals.is_empty());
    }

    #[test]
    fn off_errors() {
        let err = |t: &str| parse_off(t.as_bytes()).unwrap_err();
        let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
        assert!(
            matches!(
                e,
                MeshParseError::IndexOutOfRange {
                    line: Some(6),
                    index: 3,
                    vertices: 3,
                    ..
                }
            ),
            "{e}"
        );
        let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n");
        assert!(e.to_string().contains("after 2 of 3 vertices"), "{e}");
        let e = err("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert!(e.to_string().contains("after 1 of 2 faces"), "{e}");
        let e = err("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
        assert!(e.to_string().contains("line 4"), "{e}");
        let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
        assert!(
            e.to_string().contains("line 6") && e.to_string().contains("lists 3"),
            "{e}"
        );
        assert!(err("4OFF\n1 0 0\n0 0 0 0\n").to_string().contains("3D"));
        assert!(err("OFF BINARY\n").to_string().contains("binary"));
        assert!(err("hello\n").to_string().contains("OFF keyword"));
        assert!(matches!(
            err("OFF\n0 0 0\n"),
            MeshParseError::NoTriangles { .. }
        ));
        assert!(err("OFF\n").to_string().contains("counts"));
        assert!(err("").to_string().contains("empty"));
        let e = err("OFF\n4000000000 4000000000 0\n0 0 0\n");
        assert!(e.to_string().contains("vertices"), "{e}");
        let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n");
        assert!(
            matches!(
                e,
                MeshParseError::NonFinite {
                    line: Some(5),
                    vertex: 2,
                    ..
                }
            ),
            "{e}"
        );
    }

    // ----- STL -----

    const STL_ASCII: &str = "solid square\n\
          facet normal 0 0 1\n\
            outer loop\n\
              vertex 0 0 0\n\
              vertex 1 0 0\n\
              vertex 1 1 0\n\
            endloop\n\
          endfacet\n\
          facet normal 0 0 1\n\
            outer loop\n\
              vertex 0 0 0\n\
              vertex 1 1 0\n\
              vertex 0 1 -0\n\
            endloop\n\
          endfacet\n\
        endsolid square\n\
        solid second\n\
          facet normal 0 0 0\n\
            outer loop\n\
              vertex 0 0 0\n\
              vertex 1 0 0\n\
              vertex 0 0 1e1\n\
            endloop\n\
          endfacet\n\
        endsolid second\n";

    fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b[..header.len()].copy_from_slice(header);
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend_from_slice(&[0u8; 12]);
            for p in t {
                for v in p {
                    b.extend_from_slice(&v.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    #[test]
    fn stl_ascii_welds_and_merges_solids() {
        let m = parse_stl(STL_ASCII.as_bytes()).unwrap();
        assert_eq!(m.triangle_count(), 3);
        assert_eq!(m.vertex_count(), 5, "shared corners welded (0 and -0 too)");
        assert_eq!(m.triangles[0], [0, 1, 2]);
        assert_eq!(m.triangles[1], [0, 2, 3]);
        assert_eq!(m.positions[4], [0.0, 0.0, 10.0]);
    }

    #[test]
    fn stl_binary_also_with_a_solid_header() {
        let tris = [
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
            [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.5]],
        ];
        for header in [&b"binary stl"[..], &b"solid but actually binary"[..]] {
            let b = binary_stl(header, &tris);
            let m = parse_stl(&b).unwrap();
            assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
            assert_eq!(m.positions[3], [0.0, 1.0, 0.5]);
            // Truncated binary files are errors, with the sizes in the message.
            for cut in [b.len() - 1, b.len() - 50, 100, 84, 83, 10] {
                let e = parse_stl(&b[..cut]).unwrap_err().to_string();
                assert!(e.starts_with("STL"), "{e}");
            }
        }
        let e = parse_stl(&binary_stl(b"x", &tris)[..120])
            .unwrap_err()
            .to_string();
        assert!(e.contains("2 triangles") && e.contains("120 bytes"), "{e}");
        // Trailing bytes after a binary body are tolerated.
        let mut b = binary_stl(b"x", &tris);
        b.extend_from_slice(&[0; 7]);
        assert_eq!(parse_stl(&b).unwrap().triangle_count(), 2);
        let mut nan = binary_stl(b"x", &tris);
        nan[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(
            parse_stl(&nan)
                .unwrap_err()
                .to_string()
                .contains("non-finite")
        );
        assert!(matches!(
            parse_stl(&binary_stl(b"x", &[])).unwrap_err(),
            MeshParseError::NoTriangles { .. }
        ));
    }

    #[test]
    fn stl_ascii_errors_have_lines() {
        let e = parse_stl(
            STL_ASCII
                .replace("vertex 1 1 0\n", "vertex 1 one 0\n")
                .as_bytes(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("line 6"), "{e}");
        let e = parse_stl(STL_ASCII.replacen("endloop\n", "", 1).as_bytes()).unwrap_err();
        assert!(
            e.to_string().contains("line 7") && e.to_string().contains("endloop"),
            "{e}"
        );
        let e = parse_stl(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        let e = parse_stl(
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nendloop\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("at least 3"), "{e}");
        let e = parse_stl(b"solid x\nbanana\n").unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("banana"),
            "{e}"
        );
        assert!(matches!(
            parse_stl(b"solid x\nendsolid x\n").unwrap_err(),
            MeshParseError::NoTriangles { .. }
        ));
        assert!(
            parse_stl(b"hello")
                .unwrap_err()
                .to_string()
                .contains("neither")
        );
    }

    // ----- Writers and round trips -----

    fn random_mesh(seed: u64, normals: bool) -> Mesh {
        let mut rng = Rng::new(seed);
        let mut m = Mesh::new();
        let n = rng.int(3, 200) as u32;
        for _ in 0..n {
            m.push_vertex([
                rng.range(-1e3, 1e3),
                rng.normal() * 1e-3,
                rng.range(0.0, 32.0),
            ]);
        }
        for _ in 0..rng.int(1, 400) {
            let t = [0, 1, 2].map(|_| rng.int(0, n as i64 - 1) as u32);
            m.push_triangle(t[0], t[1], t[2]);
        }
        if normals {
            m.normals = (0..n)
                .map(|_| [rng.normal(), rng.normal(), rng.normal()])
                .collect();
        }
        m
    }

    #[test]
    fn obj_writer_round_trips_exactly() {
        for seed in 0..20 {
            let m = random_mesh(seed, seed % 2 == 0);
            let back = parse_obj(&encode_obj(&m)).unwrap();
            assert_eq!(back, m, "seed {seed}");
        }
    }

    #[test]
    fn ply_writer_round_trips_exactly() {
        for seed in 0..20 {
            let m = random_mesh(seed, seed % 2 == 1);
            let bytes = encode_ply_binary(&m);
            let back = parse_ply(&bytes).unwrap();
            assert_eq!(back, m, "seed {seed}");
            // Binary size: header + 12 (or 24) bytes per vertex + 13 per triangle.
            let header = bytes
                .windows(11)
                .position(|w| w == b"end_header\n")
                .unwrap()
                + 11;
            let per_vertex = if m.normals.is_empty() { 12 } else { 24 };
            assert_eq!(
                bytes.len(),
                header + per_vertex * m.vertex_count() + 13 * m.triangle_count()
            );
        }
    }

    #[test]
    fn files_load_by_extension_and_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let m = random_mesh(7, true);
        let obj = dir.path().join("a.OBJ");
        write_obj(&obj, &m).unwrap();
        assert_eq!(load_mesh(&obj).unwrap(), m);
        let ply = dir.path().join("b.ply");
        write_ply_binary(&ply, &m).unwrap();
        assert_eq!(load_mesh(&ply).unwrap(), m);
        let mut via_writer = Vec::new();
        write_ply_binary_to(&mut via_writer, &m).unwrap();
        assert_eq!(via_writer, std::fs::read(&ply).unwrap());
        let off = dir.path().join("c.Off");
        std::fs::write(&off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(load_mesh(&off).unwrap().triangle_count(), 1);
        let stl = dir.path().join("d.stl");
        std::fs::write(&stl, STL_ASCII).unwrap();
        assert_eq!(load_mesh(&stl).unwrap().triangle_count(), 3);

        let e = load_mesh(dir.path().join("x.fbx")).unwrap_err().to_string();
        assert!(
            e.contains("x.fbx") && e.contains("unknown mesh file extension"),
            "{e}"
        );
        let e = load_mesh(dir.path().join("noext")).unwrap_err();
        assert!(matches!(e, MeshIoError::UnknownExtension { .. }));
        let e = load_mesh(dir.path().join("missing.obj"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.obj"), "{e}");
        let bad = dir.path().join("bad.obj");
        std::fs::write(&bad, "v 0 0 0\nf 1 1 7\n").unwrap();
        let e = load_mesh(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.obj") && e.contains("OBJ line 2"), "{e}");

        let mut invalid = m.clone();
        invalid.triangles.push([0, 0, 10_000]);
        let e = write_obj(dir.path().join("inv.obj"), &invalid)
            .unwrap_err()
            .to_string();
        assert!(e.contains("inv.obj") && e.contains("invalid"), "{e}");
        assert!(write_ply_binary(dir.path().join("inv.ply"), &invalid).is_err());
        assert!(write_obj(dir.path().join("no/such/dir.obj"), &m).is_err());
    }

    #[test]
    fn formats_by_extension() {
        assert_eq!(
            MeshFormat::from_path(Path::new("a/b.PlY")),
            Some(MeshFormat::Ply)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("a/b.stl")),
            Some(MeshFormat::Stl)
        );
        assert_eq!(MeshFormat::from_path(Path::new("a/obj")), None);
        assert_eq!(MeshFormat::from_extension("OFF"), Some(MeshFormat::Off));
        for f in MeshFormat::ALL {
            assert_eq!(MeshFormat::from_extension(f.extension()), Some(f));
        }
    }

    // ----- Garbage never panics -----

    fn samples() -> Vec<(MeshFormat, Vec<u8>)> {
        let m = random_mesh(3, true);
        vec![
            (MeshFormat::Obj, encode_obj(&m)),
            (MeshFormat::Ply, encode_ply_binary(&m)),
            (MeshFormat::Ply, PLY_ASCII.as_bytes().to_vec()),
            (
                MeshFormat::Ply,
                binary_ply(true, "ushort", "short", "vertex_index"),
            ),
            (
                MeshFormat::Off,
                b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 1 3\n".to_vec(),
            ),
            (MeshFormat::Stl, STL_ASCII.as_bytes().to_vec()),
            (
                MeshFormat::Stl,
                binary_stl(
                    b"solid",
                    &[[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]; 3],
                ),
            ),
        ]
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut rng = Rng::new(99);
        for round in 0..400 {
            let len = rng.int(0, 600) as usize;
            let mut bytes: Vec<u8> = (0..len).map(|_| rng.int(0, 255) as u8).collect();
            // Give some inputs a plausible start so the parsers get past the magic.
            match round % 5 {
                1 => bytes
                    .splice(
                        0..0,
                        b"ply\nformat binary_little_endian 1.0\n".iter().copied(),
                    )
                    .for_each(drop),
                2 => bytes
                    .splice(0..0, b"OFF\n3 1 0\n".iter().copied())
                    .for_each(drop),
                3 => bytes
                    .splice(0..0, b"solid x\n".iter().copied())
                    .for_each(drop),
                4 => bytes
                    .splice(0..0, b"v 1 2 3\nf ".iter().copied())
                    .for_each(drop),
                _ => {}
            }
            for f in MeshFormat::ALL {
                if let Ok(m) = parse_mesh(&bytes, f) {
                    m.validate().unwrap();
                    assert!(!m.is_empty());
                }
            }
        }
    }

    #[test]
    fn truncated_and_corrupted_files_never_panic() {
        let mut rng = Rng::new(5);
        for (f, bytes) in samples() {
            assert!(parse_mesh(&bytes, f).is_ok(), "{f} sample parses");
            let step = (bytes.len() / 150).max(1);
            for cut in (0..bytes.len()).step_by(step) {
                if let Ok(m) = parse_mesh(&bytes[..cut], f) {
                    m.validate().unwrap();
                }
            }
            for _ in 0..150 {
                let mut b = bytes.clone();
                for _ in 0..rng.int(1, 8) {
                    let i = rng.int(0, b.len() as i64 - 1) as usize;
                    b[i] = rng.int(0, 255) as u8;
                }
                if let Ok(m) = parse_mesh(&b, f) {
                    m.validate().unwrap();
                }
            }
        }
        // Binary formats: every strict prefix is an error.
        let ply = encode_ply_binary(&random_mesh(4, false));
        for cut in (0..ply.len()).step_by(7) {
            assert!(parse_ply(&ply[..cut]).is_err(), "cut {cut}");
        }
    }
}
