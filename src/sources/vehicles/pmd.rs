//! 0 A.D.'s PMD meshes (`*.dae.cached.pmd`, the binary form the game converts its
//! COLLADA models into; versions 1–4): positions and triangles. Imports: `mesh`.
//!
//! Layout (little-endian): `PSMD`, version (u32), data size (u32); vertex count, then
//! (version 4) the texture-coordinate set count `t` (1 before); per vertex position
//! (3 f32), normal (3 f32), `t` UV pairs (2 f32 each), four bone ids (u8) and four
//! weights (f32); face count and three u16 indices per face; then bones and prop points
//! (not read). Skinned vertices are stored in the bind pose, which is taken as is.

use anyhow::{Result, bail};

use crate::mesh::Mesh;

/// Reads a PMD file's triangles. Errors name what is short or out of range.
pub fn parse_pmd(bytes: &[u8]) -> Result<Mesh> {
    let mut r = Cursor { bytes, pos: 0 };
    if r.take(4)? != b"PSMD" {
        bail!("PMD: not a PMD file (no PSMD magic)");
    }
    let version = r.u32()?;
    if !(1..=4).contains(&version) {
        bail!("PMD: version {version} (this reader knows 1 to 4)");
    }
    let _size = r.u32()?;
    let vertices = r.u32()? as usize;
    let uv_sets = if version >= 4 { r.u32()? as usize } else { 1 };
    if uv_sets > 16 {
        bail!("PMD: {uv_sets} texture-coordinate sets");
    }
    let stride = 12 + 12 + 8 * uv_sets + 4 + 16;
    if vertices.saturating_mul(stride) > bytes.len() {
        bail!(
            "PMD: the file ends before its {vertices} vertices ({} bytes)",
            bytes.len()
        );
    }
    let mut mesh = Mesh::new();
    mesh.positions.reserve(vertices);
    for i in 0..vertices {
        let v = r.take(stride)?;
        let f = |k: usize| f32::from_le_bytes(v[4 * k..4 * k + 4].try_into().unwrap());
        let p = [f(0), f(1), f(2)];
        if p.iter().any(|x| !x.is_finite()) {
            bail!("PMD: vertex {i} is not finite");
        }
        mesh.positions.push(p);
    }
    let faces = r.u32()? as usize;
    if faces.saturating_mul(6) > bytes.len() {
        bail!(
            "PMD: the file ends before its {faces} faces ({} bytes)",
            bytes.len()
        );
    }
    for i in 0..faces {
        let f = r.take(6)?;
        let t = [0, 1, 2].map(|k| u16::from_le_bytes([f[2 * k], f[2 * k + 1]]) as u32);
        if let Some(&bad) = t.iter().find(|&&v| v as usize >= vertices) {
            bail!("PMD: face {i} names vertex {bad} of {vertices}");
        }
        mesh.push_triangle(t[0], t[1], t[2]);
    }
    Ok(mesh)
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.bytes.len() - self.pos < n {
            bail!(
                "PMD: the file ends at byte {} ({n} more expected)",
                self.pos
            );
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A version-4 PMD with these positions, two UV sets and these faces.
    pub(crate) fn pmd(positions: &[[f32; 3]], faces: &[[u16; 3]]) -> Vec<u8> {
        let mut b = b"PSMD".to_vec();
        b.extend(4u32.to_le_bytes());
        b.extend(0u32.to_le_bytes());
        b.extend((positions.len() as u32).to_le_bytes());
        b.extend(2u32.to_le_bytes());
        for p in positions {
            for x in p.iter().chain(&[0.0, 1.0, 0.0, 0.5, 0.5, 0.25, 0.25]) {
                b.extend(x.to_le_bytes());
            }
            b.extend([0xff; 4]);
            b.extend([0u8; 16]);
        }
        b.extend((faces.len() as u32).to_le_bytes());
        for f in faces {
            for v in f {
                b.extend(v.to_le_bytes());
            }
        }
        b.extend(0u32.to_le_bytes()); // bones
        b.extend(0u32.to_le_bytes()); // prop points
        b
    }

    #[test]
    fn reads_positions_and_faces() {
        let b = pmd(
            &[
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 2.0, 0.0],
                [0.0, 0.0, 3.0],
            ],
            &[[0, 1, 2], [0, 2, 3]],
        );
        let m = parse_pmd(&b).unwrap();
        assert_eq!(m.positions[3], [0.0, 0.0, 3.0]);
        assert_eq!(m.positions[2], [0.0, 2.0, 0.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn rejects_bad_files() {
        assert!(
            parse_pmd(b"PSMX")
                .unwrap_err()
                .to_string()
                .contains("magic")
        );
        let b = pmd(&[[0.0; 3]; 3], &[[0, 1, 3]]);
        let e = parse_pmd(&b).unwrap_err().to_string();
        assert!(e.contains("face 0") && e.contains("vertex 3"), "{e}");
        let e = parse_pmd(&b[..40]).unwrap_err().to_string();
        assert!(e.contains("ends before its 3 vertices"), "{e}");
        let e = parse_pmd(&b[..b.len() - 12]).unwrap_err().to_string();
        assert!(e.contains("ends at byte"), "{e}");
        let mut v9 = b.clone();
        v9[4] = 9;
        assert!(
            parse_pmd(&v9)
                .unwrap_err()
                .to_string()
                .contains("version 9")
        );
    }
}
