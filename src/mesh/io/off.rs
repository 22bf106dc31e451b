//! Geomview / Princeton OFF: the reader ([`parse_off`]). Imports: `mesh`.

use super::{
    MeshFormat, MeshParseError, fan, finish, parse_coord, strip_comment, syntax, text_lines,
};
use crate::mesh::Mesh;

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
