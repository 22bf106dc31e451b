//! Mesh files: OBJ, PLY (ascii + binary), OFF and STL in; OBJ, binary PLY, GLB and USDZ
//! out.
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
//! little-endian PLY). Both carry per-vertex normals when the mesh has them. GLB output
//! is [`glb`], USDZ output (AR Quick Look, RealityKit) [`usdz`].
//!
//! One file per format (`obj.rs`, `ply.rs`, `off.rs`, `stl.rs`, [`glb`], [`usdz`]); this file
//! holds the entry points that pick a reader, the errors, and the helpers the readers
//! share. The OBJ, OFF and STL parsers are written here (for line numbers in errors and
//! full control of the corner cases); PLY uses `ply-rs-bw`. Imports: `mesh`.

use std::borrow::Cow;
use std::io;
use std::path::{Path, PathBuf};

pub use super::MeshFormat;
use super::{Mesh, MeshError};

pub mod glb;
mod obj;
mod off;
mod ply;
mod stl;
pub mod usdz;

pub use obj::{encode_obj, parse_obj, write_obj};
pub use off::parse_off;
pub use ply::{encode_ply_binary, parse_ply, write_ply_binary, write_ply_binary_to};
pub use stl::parse_stl;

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
    /// The format is one this crate writes but does not read (GLB, USDZ).
    #[error("{format}: this format is written, not read")]
    NotReadable { format: MeshFormat },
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
    let format = MeshFormat::from_path(path)
        .filter(|f| f.can_read())
        .ok_or_else(|| MeshIoError::UnknownExtension {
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

/// Parses the bytes of a mesh file of a known format ([`MeshParseError::NotReadable`]
/// for GLB and USDZ, which are only written).
pub fn parse_mesh(bytes: &[u8], format: MeshFormat) -> Result<Mesh, MeshParseError> {
    match format {
        MeshFormat::Obj => parse_obj(bytes),
        MeshFormat::Ply => parse_ply(bytes),
        MeshFormat::Off => parse_off(bytes),
        MeshFormat::Stl => parse_stl(bytes),
        MeshFormat::Glb | MeshFormat::Usdz => Err(MeshParseError::NotReadable { format }),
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
        colors: Vec::new(),
    })
}

/// Checks the mesh ([`Mesh::validate`]) before it is written to `path`.
fn check_before_writing(path: &Path, mesh: &Mesh) -> Result<(), MeshIoError> {
    mesh.validate().map_err(|source| MeshIoError::InvalidMesh {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a file of `encode(mesh)` after checking the mesh; errors name the file.
fn write_encoded(
    path: &Path,
    mesh: &Mesh,
    encode: fn(&Mesh) -> Vec<u8>,
) -> Result<(), MeshIoError> {
    check_before_writing(path, mesh)?;
    std::fs::write(path, encode(mesh)).map_err(|source| MeshIoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(crate) fn has_vertex_normals(mesh: &Mesh) -> bool {
    !mesh.normals.is_empty() && mesh.normals.len() == mesh.positions.len()
}

/// Whether the mesh has one colour per vertex (what the writers add).
pub(crate) fn has_vertex_colors(mesh: &Mesh) -> bool {
    !mesh.colors.is_empty() && mesh.colors.len() == mesh.positions.len()
}

/// An 8-bit sRGB colour as linear RGB in `[0, 1]` (the IEC 61966-2-1 curve): what glTF's
/// `COLOR_0` and USD's `displayColor` hold.
pub fn srgb_to_linear(c: [u8; 3]) -> [f32; 3] {
    c.map(|v| {
        let s = f32::from(v) / 255.0;
        if s <= 0.04045 {
            s / 12.92
        } else {
            ((s + 0.055) / 1.055).powf(2.4)
        }
    })
}

/// The inverse of [`srgb_to_linear`], rounded to 8 bits.
pub fn linear_to_srgb(c: [f32; 3]) -> [u8; 3] {
    c.map(|l| {
        let l = l.clamp(0.0, 1.0);
        let s = if l <= 0.003_130_8 {
            l * 12.92
        } else {
            1.055 * l.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}

/// A tetrahedron with outward (counter-clockwise) faces, for the writers' tests.
#[cfg(test)]
pub(crate) fn test_tetra() -> Mesh {
    let mut m = Mesh::new();
    for p in [
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 3.0, 0.0],
        [0.0, 0.0, -4.0],
    ] {
        m.push_vertex(p);
    }
    m.push_triangle(0, 2, 1);
    m.push_triangle(0, 1, 3);
    m.push_triangle(0, 3, 2);
    m.push_triangle(1, 2, 3);
    m
}

/// A file writer refuses an invalid mesh, naming the file, and writes `encode`'s bytes
/// of a valid one.
#[cfg(test)]
pub(crate) fn check_writer(
    write: fn(&Path, &Mesh) -> Result<(), MeshIoError>,
    encode: fn(&Mesh) -> Vec<u8>,
    extension: &str,
) {
    let dir = tempfile::tempdir().unwrap();
    let mut m = test_tetra();
    m.triangles.push([0, 1, 9]);
    let bad = format!("bad.{extension}");
    let err = write(&dir.path().join(&bad), &m).unwrap_err().to_string();
    assert!(err.contains(&bad) && err.contains("vertex 9"), "{err}");
    let ok = dir.path().join(format!("ok.{extension}"));
    write(&ok, &test_tetra()).unwrap();
    assert_eq!(std::fs::read(ok).unwrap(), encode(&test_tetra()));
}

/// A unit vector (glTF requires unit normals, USD expects them); degenerate input
/// becomes +y.
fn unit_normal(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l.is_finite() && l > 1e-12 {
        [v[0] / l, v[1] / l, v[2] / l]
    } else {
        [0.0, 1.0, 0.0]
    }
}

#[cfg(test)]
mod tests;
