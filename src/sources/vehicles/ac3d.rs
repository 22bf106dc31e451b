//! AC3D (`.ac`, the `AC3Db` text format of CRRCSim's aircraft): the object tree with
//! each object's `loc` and `rot` applied, every polygon surface fanned into triangles,
//! line surfaces and see-through surfaces left out. Imports: `mesh`.
//!
//! The parts read: `MATERIAL` lines (only their `trans` value), `OBJECT` blocks with
//! `name`, `data`, `texture`, `texrep`, `texoff`, `crease`, `url`, `rot`, `loc`,
//! `numvert`, `numsurf` (`SURF`, `mat`, `refs`) and `kids`. A child's vertices are in
//! its parent's frame: `p_parent = p · R + loc` with `R` the nine `rot` numbers read
//! row by row (a row vector times the matrix, as plib, CRRCSim's loader, applies it).
//! A surface is kept when its type (the low four bits of `SURF`) is 0 (polygon; 1 and
//! 2 are lines) and its material's transparency is below [`SEE_THROUGH`] (CRRCSim's
//! spinning-propeller discs are such surfaces: a scanner does not see them).

use anyhow::{Context, Result, bail};

use crate::mesh::Mesh;

/// Surfaces whose material has `trans` at or above this are left out.
pub const SEE_THROUGH: f32 = 0.5;

/// Reads an AC3D file into one mesh in the file's root frame. Errors give the line.
pub fn parse_ac3d(bytes: &[u8]) -> Result<Mesh> {
    let mut r = Lines::new(bytes);
    let (no, first) = r.next_line().context("AC3D: the file is empty")?;
    if !first.starts_with("AC3D") {
        bail!("AC3D line {no}: expected the AC3D header, found {first:?}");
    }
    let mut materials: Vec<f32> = Vec::new();
    let mut mesh = Mesh::new();
    let identity = Frame {
        rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        loc: [0.0; 3],
    };
    while let Some((no, line)) = r.next_line() {
        let mut w = line.split_ascii_whitespace();
        match w.next() {
            Some("MATERIAL") => materials.push(material_trans(line)),
            Some("OBJECT") => read_object(&mut r, &materials, &identity, &mut mesh)?,
            Some(other) => bail!("AC3D line {no}: unexpected {other:?} at the top level"),
            None => {}
        }
    }
    mesh.validate().context("AC3D: invalid mesh")?;
    Ok(mesh)
}

/// A frame: `p_root = p · rot + loc`.
#[derive(Clone, Copy)]
struct Frame {
    rot: [[f32; 3]; 3],
    loc: [f32; 3],
}

impl Frame {
    fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let m = &self.rot;
        [0, 1, 2].map(|j| p[0] * m[0][j] + p[1] * m[1][j] + p[2] * m[2][j] + self.loc[j])
    }

    /// The frame of a child given in this frame by `rot`, `loc`.
    fn then(&self, rot: [[f32; 3]; 3], loc: [f32; 3]) -> Frame {
        let mut out = [[0f32; 3]; 3];
        for (i, row) in rot.iter().enumerate() {
            for j in 0..3 {
                out[i][j] = (0..3).map(|k| row[k] * self.rot[k][j]).sum();
            }
        }
        Frame {
            rot: out,
            loc: self.apply(loc),
        }
    }
}

/// The `trans` value of a `MATERIAL` line (0 when it has none).
fn material_trans(line: &str) -> f32 {
    let words: Vec<&str> = line.split_ascii_whitespace().collect();
    words
        .iter()
        .position(|w| *w == "trans")
        .and_then(|i| words.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0)
}

/// Reads one object after its `OBJECT` line (the kids too), appending its surfaces.
fn read_object(r: &mut Lines, materials: &[f32], parent: &Frame, mesh: &mut Mesh) -> Result<()> {
    let mut rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut loc = [0f32; 3];
    let mut verts: Vec<[f32; 3]> = Vec::new();
    // Surfaces are placed once the object's frame is known (rot/loc may follow them in
    // hand-written files; AC3D writes them first).
    let mut polys: Vec<Vec<u32>> = Vec::new();
    loop {
        let Some((no, line)) = r.next_line() else {
            bail!("AC3D: the file ends inside an object (no `kids` line)");
        };
        let mut w = line.split_ascii_whitespace();
        let key = w.next().unwrap_or("");
        let nums = |w: std::str::SplitAsciiWhitespace, n: usize| -> Result<Vec<f32>> {
            let v: Vec<f32> = w
                .take(n)
                .map(|t| t.parse::<f32>())
                .collect::<Result<_, _>>()
                .map_err(|_| anyhow::anyhow!("AC3D line {no}: {key}: not a number"))?;
            if v.len() != n || v.iter().any(|x| !x.is_finite()) {
                bail!("AC3D line {no}: {key} needs {n} finite numbers");
            }
            Ok(v)
        };
        match key {
            "name" | "texture" | "texrep" | "texoff" | "crease" | "url" | "subdiv" | "hidden"
            | "locked" | "folded" => {}
            "data" => {
                let n: usize = w
                    .next()
                    .and_then(|t| t.parse().ok())
                    .with_context(|| format!("AC3D line {no}: data needs a length"))?;
                r.skip_bytes(n);
            }
            "rot" => {
                let v = nums(w, 9)?;
                rot = [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]];
            }
            "loc" => {
                let v = nums(w, 3)?;
                loc = [v[0], v[1], v[2]];
            }
            "numvert" => {
                let n = count(w.next(), no, "numvert")?;
                verts.reserve(n);
                for _ in 0..n {
                    let (vno, vl) = r
                        .next_line()
                        .context("AC3D: the file ends in a vertex list")?;
                    let v: Vec<f32> = vl
                        .split_ascii_whitespace()
                        .take(3)
                        .map(|t| t.parse::<f32>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| {
                            anyhow::anyhow!("AC3D line {vno}: a vertex is not 3 numbers")
                        })?;
                    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                        bail!("AC3D line {vno}: a vertex needs 3 finite numbers");
                    }
                    verts.push([v[0], v[1], v[2]]);
                }
            }
            "numsurf" => {
                let n = count(w.next(), no, "numsurf")?;
                for _ in 0..n {
                    if let Some(p) = read_surface(r, materials, verts.len())? {
                        polys.push(p);
                    }
                }
            }
            "kids" => {
                let n = count(w.next(), no, "kids")?;
                let frame = parent.then(rot, loc);
                let base = mesh.positions.len() as u32;
                mesh.positions.extend(verts.iter().map(|&p| frame.apply(p)));
                for p in &polys {
                    for i in 1..p.len() - 1 {
                        mesh.push_triangle(base + p[0], base + p[i], base + p[i + 1]);
                    }
                }
                for _ in 0..n {
                    let (kno, kl) = r.next_line().context("AC3D: the file ends before a kid")?;
                    if !kl.starts_with("OBJECT") {
                        bail!("AC3D line {kno}: expected OBJECT (a kid), found {kl:?}");
                    }
                    read_object(r, materials, &frame, mesh)?;
                }
                return Ok(());
            }
            "" => {}
            other => bail!("AC3D line {no}: unknown object field {other:?}"),
        }
    }
}

/// One `SURF` block: the polygon's vertex indices, or `None` for a line or see-through
/// surface or a polygon of fewer than three corners.
fn read_surface(r: &mut Lines, materials: &[f32], verts: usize) -> Result<Option<Vec<u32>>> {
    let (no, line) = r
        .next_line()
        .context("AC3D: the file ends in a surface list")?;
    let mut w = line.split_ascii_whitespace();
    if w.next() != Some("SURF") {
        bail!("AC3D line {no}: expected SURF, found {line:?}");
    }
    let flags = w
        .next()
        .and_then(parse_flags)
        .with_context(|| format!("AC3D line {no}: SURF needs its flags (0x..)"))?;
    let mut mat = None;
    let (rno, refs) = loop {
        let (lno, l) = r.next_line().context("AC3D: the file ends in a surface")?;
        let mut w = l.split_ascii_whitespace();
        match w.next() {
            Some("mat") => {
                mat = Some(count(w.next(), lno, "mat")?);
            }
            Some("refs") => break (lno, count(w.next(), lno, "refs")?),
            _ => bail!("AC3D line {lno}: expected mat or refs, found {l:?}"),
        }
    };
    let mut idx = Vec::with_capacity(refs);
    for _ in 0..refs {
        let (ino, il) = r
            .next_line()
            .context("AC3D: the file ends in a refs list")?;
        let i = count(il.split_ascii_whitespace().next(), ino, "a surface ref")?;
        if i >= verts {
            bail!("AC3D line {ino}: vertex {i} of {verts} (refs of line {rno})");
        }
        idx.push(i as u32);
    }
    let polygon = flags & 0xf == 0;
    let see_through = mat
        .and_then(|m| materials.get(m))
        .is_some_and(|&t| t >= SEE_THROUGH);
    Ok((polygon && !see_through && idx.len() >= 3).then_some(idx))
}

fn parse_flags(s: &str) -> Option<u32> {
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

fn count(word: Option<&str>, no: usize, what: &str) -> Result<usize> {
    word.and_then(|t| t.parse().ok())
        .with_context(|| format!("AC3D line {no}: {what} needs a count"))
}

/// Non-blank lines of the file with their 1-based numbers (ISO-8859-1 as chars).
struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
    buf: String,
}

impl<'a> Lines<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Lines {
            bytes,
            pos: 0,
            line: 0,
            buf: String::new(),
        }
    }

    fn next_line(&mut self) -> Option<(usize, &str)> {
        loop {
            if self.pos >= self.bytes.len() {
                return None;
            }
            let rest = &self.bytes[self.pos..];
            let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
            self.pos += end + 1;
            self.line += 1;
            let raw = &rest[..end];
            if raw.iter().all(|b| b.is_ascii_whitespace()) {
                continue;
            }
            self.buf = raw.iter().map(|&b| b as char).collect();
            return Some((self.line, self.buf.trim()));
        }
    }

    /// Skips the `n` bytes of a `data` block (and the rest of its last line).
    fn skip_bytes(&mut self, n: usize) {
        let start = self.pos;
        let mut end = (start + n).min(self.bytes.len());
        self.line += self.bytes[start..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        if end > start && self.bytes[end - 1] == b'\n' {
            // The count took the line's end too.
            self.pos = end;
            return;
        }
        while end < self.bytes.len() && self.bytes[end] != b'\n' {
            end += 1;
        }
        if end < self.bytes.len() {
            end += 1;
            self.line += 1;
        }
        self.pos = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Two objects under the world: a square (two triangles after the fan) moved by loc,
    // and a group turned by rot holding a triangle; plus a line surface and a
    // see-through surface that are left out.
    const TWO_OBJECTS: &str = "AC3Db
MATERIAL \"solid\" rgb 1 1 1  amb 0.2 0.2 0.2  emis 0 0 0  spec 0 0 0  shi 10  trans 0
MATERIAL \"disc\" rgb 1 1 1  amb 0.2 0.2 0.2  emis 0 0 0  spec 0 0 0  shi 10  trans 0.7
OBJECT world
kids 2
OBJECT poly
name \"square\"
data 8
Mesh.001
loc 10 0 0
numvert 4
0 0 0
1 0 0
1 1 0
0 1 0
numsurf 3
SURF 0x10
mat 0
refs 4
0 0 0
1 1 0
2 1 1
3 0 1
SURF 0x12
mat 0
refs 2
0 0 0
2 1 1
SURF 0x10
mat 1
refs 3
0 0 0
1 1 0
2 1 1
kids 0
OBJECT group
name \"turned\"
rot 0 1 0 -1 0 0 0 0 1
loc 0 0 5
kids 1
OBJECT poly
name \"tri\"
loc 1 0 0
numvert 3
0 0 0
0 2 0
0 0 3
numsurf 1
SURF 0x20
refs 3
0 0 0
1 0 0
2 0 0
kids 0
";

    #[test]
    fn objects_transforms_and_left_out_surfaces() {
        let m = parse_ac3d(TWO_OBJECTS.as_bytes()).unwrap();
        assert_eq!(m.triangle_count(), 3, "a fanned square + a triangle");
        // The square, moved by loc (10, 0, 0).
        assert_eq!(m.positions[0], [10.0, 0.0, 0.0]);
        assert_eq!(m.positions[2], [11.0, 1.0, 0.0]);
        assert_eq!(m.triangles[0], [0, 1, 2]);
        assert_eq!(m.triangles[1], [0, 2, 3]);
        // The triangle: its own loc (1,0,0) in the group's frame, the group's rot
        // (row vector times the matrix: x -> y, y -> -x) and loc (0, 0, 5).
        let t = m.triangles[2];
        let p = |i: usize| m.positions[t[i] as usize];
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(close(p(0), [0.0, 1.0, 5.0]), "{:?}", p(0));
        assert!(close(p(1), [-2.0, 1.0, 5.0]), "{:?}", p(1));
        assert!(close(p(2), [0.0, 1.0, 8.0]), "{:?}", p(2));
    }

    #[test]
    fn broken_files_name_the_line() {
        assert!(parse_ac3d(b"").unwrap_err().to_string().contains("empty"));
        let e = parse_ac3d(b"OBJECT world\nkids 0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("header"), "{e}");
        let bad_ref = "AC3Db\nOBJECT poly\nnumvert 1\n0 0 0\nnumsurf 1\nSURF 0x10\nrefs 3\n0 0 0\n1 0 0\n2 0 0\nkids 0\n";
        let e = parse_ac3d(bad_ref.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("line 9") && e.contains("vertex 1 of 1"), "{e}");
        let short = "AC3Db\nOBJECT poly\nnumvert 2\n0 0 0\n";
        let e = parse_ac3d(short.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("vertex list"), "{e}");
        let nan = "AC3Db\nOBJECT poly\nloc 0 nan 0\nkids 0\n";
        let e = parse_ac3d(nan.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("loc"), "{e}");
        let unknown = "AC3Db\nOBJECT poly\nwobble 1\nkids 0\n";
        let e = parse_ac3d(unknown.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("wobble"), "{e}");
    }
}
