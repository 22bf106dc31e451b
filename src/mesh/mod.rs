//! Indexed triangle meshes: the [`Mesh`] type, its file formats ([`MeshFormat`], one file
//! per format in [`io`]), marching cubes ([`isosurface`]), and simplification and the
//! GPU-friendly vertex order ([`simplify`]). Geometry only: the offline mesh sources
//! (library, split, catalog) live in `sources/`. Imports: `grid`, `conventions`,
//! `vec3`.

pub mod color;
pub mod format;
pub mod io;
pub mod isosurface;
pub mod simplify;

pub use format::MeshFormat;
pub use io::glb;

use crate::conventions::{FRAME_SIZE, ObjectFrame};
use crate::vec3::{cross, sub};

/// An indexed triangle mesh: positions and triangles (counter-clockwise seen from
/// outside where the source has an orientation), with optional per-vertex normals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex normals; empty or `positions.len()` long.
    pub normals: Vec<[f32; 3]>,
    /// Per-vertex colours (sRGB, 8 bits per channel, as images store them); empty or
    /// `positions.len()` long. Only a capture with colour images gives them
    /// ([`color`]); the writers add them to PLY, OBJ, GLB and USDZ when present.
    pub colors: Vec<[u8; 3]>,
}

impl Mesh {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Adds a vertex, returning its index.
    pub fn push_vertex(&mut self, p: [f32; 3]) -> u32 {
        self.positions.push(p);
        (self.positions.len() - 1) as u32
    }

    pub fn push_triangle(&mut self, a: u32, b: u32, c: u32) {
        self.triangles.push([a, b, c]);
    }

    /// Appends another mesh (its normals and colours are dropped unless both have
    /// them).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        let keep_normals = self.normals.len() == self.positions.len()
            && other.normals.len() == other.positions.len();
        let keep_colors = self.colors.len() == self.positions.len()
            && other.colors.len() == other.positions.len();
        self.positions.extend_from_slice(&other.positions);
        if keep_normals {
            self.normals.extend_from_slice(&other.normals);
        } else {
            self.normals.clear();
        }
        if keep_colors {
            self.colors.extend_from_slice(&other.colors);
        } else {
            self.colors.clear();
        }
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    /// The three corners of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [[f32; 3]; 3] {
        let t = self.triangles[i];
        [
            self.positions[t[0] as usize],
            self.positions[t[1] as usize],
            self.positions[t[2] as usize],
        ]
    }

    /// Axis-aligned bounding box of the vertices used by triangles, or `None` when the
    /// mesh has no triangles.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &v in t {
                let p = self.positions[v as usize];
                for a in 0..3 {
                    min[a] = min[a].min(p[a]);
                    max[a] = max[a].max(p[a]);
                }
            }
        }
        if self.triangles.is_empty() {
            None
        } else {
            Some((min, max))
        }
    }

    /// Applies `f` to every position (normals are dropped: recompute them; colours are
    /// kept).
    pub fn transform(&mut self, mut f: impl FnMut([f32; 3]) -> [f32; 3]) {
        for p in &mut self.positions {
            *p = f(*p);
        }
        self.normals.clear();
    }

    /// Turns the mesh (object frame) by `R_y(radians)` about the cube's vertical centre
    /// axis (normals are recomputed when the mesh had them, colours kept). `R_y(90°)` turns +x into −z
    /// (right-handed about +y).
    pub fn rotate_yaw(&mut self, radians: f32) {
        let had_normals = !self.normals.is_empty();
        self.transform(|p| yaw_point(p, radians));
        if had_normals {
            self.compute_normals();
        }
    }

    /// The frame that fits this mesh's bounding box into the object cube
    /// (see [`crate::conventions`]).
    pub fn fit_frame(&self) -> Option<ObjectFrame> {
        let (min, max) = self.bounds()?;
        ObjectFrame::fit_box(min, max)
    }

    /// Moves the mesh into the object frame (bounding box fitted with the 3-voxel margin,
    /// centred, y up) and returns the frame used. Fails on an empty or degenerate mesh.
    pub fn normalize_to_object_frame(&mut self) -> Result<ObjectFrame, MeshError> {
        let frame = self.fit_frame().ok_or(MeshError::Degenerate)?;
        self.transform(|p| frame.to_object(p));
        Ok(frame)
    }

    /// Area-weighted per-vertex normals.
    pub fn compute_normals(&mut self) {
        let mut n = vec![[0f32; 3]; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = [
                self.positions[t[0] as usize],
                self.positions[t[1] as usize],
                self.positions[t[2] as usize],
            ];
            let f = cross(sub(b, a), sub(c, a));
            for &v in t {
                let m = &mut n[v as usize];
                m[0] += f[0];
                m[1] += f[1];
                m[2] += f[2];
            }
        }
        for m in &mut n {
            let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
            if l > 0.0 {
                *m = [m[0] / l, m[1] / l, m[2] / l];
            } else {
                *m = [0.0, 1.0, 0.0];
            }
        }
        self.normals = n;
    }

    /// The area of triangle `i`.
    pub fn triangle_area(&self, i: usize) -> f32 {
        let [a, b, c] = self.triangle(i);
        let f = cross(sub(b, a), sub(c, a));
        0.5 * (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        (0..self.triangles.len())
            .map(|i| self.triangle_area(i))
            .sum()
    }

    /// Checks that every index is in range and every position finite.
    pub fn validate(&self) -> Result<(), MeshError> {
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            return Err(MeshError::NonFinite { vertex: i });
        }
        let n = self.positions.len() as u32;
        if let Some((i, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&v| v >= n))
        {
            return Err(MeshError::IndexOutOfRange {
                triangle: i,
                index: *t.iter().max().unwrap(),
                vertices: n as usize,
            });
        }
        if !self.normals.is_empty() && self.normals.len() != self.positions.len() {
            return Err(MeshError::NormalCount {
                normals: self.normals.len(),
                vertices: self.positions.len(),
            });
        }
        if !self.colors.is_empty() && self.colors.len() != self.positions.len() {
            return Err(MeshError::ColorCount {
                colors: self.colors.len(),
                vertices: self.positions.len(),
            });
        }
        Ok(())
    }
}

/// Turns `p` (object frame) by `R_y(yaw)` about the cube's vertical centre axis
/// (`R_y(90°)` turns +x into −z); the one rotation [`Mesh::rotate_yaw`] and the heading
/// stage use.
pub fn yaw_point(p: [f32; 3], yaw: f32) -> [f32; 3] {
    let c = FRAME_SIZE / 2.0;
    let (s, co) = yaw.sin_cos();
    let (x, z) = (p[0] - c, p[2] - c);
    [c + x * co + z * s, p[1], c - x * s + z * co]
}

/// Whether every undirected edge is used by exactly two triangles, once in each
/// direction (watertight, edge-manifold, consistently oriented). Gives the number of
/// edges. For tests.
#[cfg(test)]
pub(crate) fn closed_and_oriented(m: &Mesh) -> Result<usize, String> {
    let mut directed: std::collections::HashMap<(u32, u32), usize> =
        std::collections::HashMap::new();
    for t in &m.triangles {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return Err(format!("degenerate indices {t:?}"));
        }
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        if n != 1 {
            return Err(format!("directed edge {a}->{b} used {n} times"));
        }
        if directed.get(&(b, a)) != Some(&1) {
            return Err(format!("edge {a}-{b} is a border or flips orientation"));
        }
    }
    Ok(directed.len() / 2)
}

/// The triangles as corner positions (bit patterns), each rotated to start at its
/// smallest corner (winding kept), sorted: equal for meshes with the same triangle set
/// whatever the vertex numbering and triangle order. For tests.
#[cfg(test)]
pub(crate) fn triangle_set(m: &Mesh) -> Vec<[[u32; 3]; 3]> {
    let mut v: Vec<[[u32; 3]; 3]> = (0..m.triangle_count())
        .map(|i| {
            let c = m.triangle(i).map(|p| p.map(f32::to_bits));
            let r = (0..3).min_by_key(|&k| c[k]).unwrap_or(0);
            [c[r], c[(r + 1) % 3], c[(r + 2) % 3]]
        })
        .collect();
    v.sort_unstable();
    v
}

/// Errors about a mesh's content.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("mesh has no triangles or a zero-size bounding box")]
    Degenerate,
    #[error("mesh vertex {vertex} has a non-finite coordinate")]
    NonFinite { vertex: usize },
    #[error("mesh triangle {triangle} refers to vertex {index} but there are only {vertices}")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("mesh has {normals} normals for {vertices} vertices")]
    NormalCount { normals: usize, vertices: usize },
    #[error("mesh has {colors} colours for {vertices} vertices")]
    ColorCount { colors: usize, vertices: usize },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_fits_the_cube() {
        let mut m = Mesh::new();
        let a = m.push_vertex([10.0, 0.0, 0.0]);
        let b = m.push_vertex([12.0, 1.0, 0.0]);
        let c = m.push_vertex([10.0, 0.0, 4.0]);
        m.push_triangle(a, b, c);
        m.normalize_to_object_frame().unwrap();
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo[2] - 3.0).abs() < 1e-5 && (hi[2] - 29.0).abs() < 1e-5);
        assert!(((lo[0] + hi[0]) / 2.0 - 16.0).abs() < 1e-5);
        assert!(
            (m.area() - 0.5 * (1.0f32 * 1.0 + 2.0 * 2.0f32).sqrt() * 4.0 * 6.5 * 6.5).abs() < 1e-2
        );
        m.triangles.push([0, 1, 7]);
        assert!(m.validate().is_err());
    }
}
