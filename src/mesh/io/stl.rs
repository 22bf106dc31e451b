//! STL, ascii or binary: the reader ([`parse_stl`]; identical corners welded into
//! shared vertices). Imports: `mesh`.

use std::collections::HashMap;

use super::{MeshFormat, MeshParseError, fan, finish, parse_coord, syntax, text_lines};
use crate::mesh::Mesh;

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
