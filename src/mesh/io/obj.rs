//! Wavefront OBJ: the reader ([`parse_obj`]: `v`/`vn`/`f`, n-gons fanned, line numbers
//! in errors) and the writer ([`encode_obj`], [`write_obj`]). Imports: `mesh`.

use std::path::Path;

use super::{
    MeshFormat, MeshIoError, MeshParseError, fan, finish, has_vertex_normals, parse_coord,
    strip_comment, syntax, text_lines, write_encoded,
};
use crate::mesh::Mesh;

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

/// The mesh as OBJ text: `v` lines (`v x y z r g b` with the colour in `[0, 1]`, the
/// vertex-colour extension MeshLab, Open3D and Blender read, when the mesh has one
/// colour per vertex), `vn` lines when it has one normal per vertex, and `f` lines
/// (`a//a b//b c//c` with normals). Coordinates are written in Rust's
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
    if super::has_vertex_colors(mesh) {
        for (p, c) in mesh.positions.iter().zip(&mesh.colors) {
            let [r, g, b] = c.map(|v| f32::from(v) / 255.0);
            let _ = writeln!(s, "v {} {} {} {r} {g} {b}", p[0], p[1], p[2]);
        }
    } else {
        for p in &mesh.positions {
            let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
        }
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
    write_encoded(path.as_ref(), mesh, encode_obj)
}
