//! Dense 3D grids (x fastest, see [`crate::conventions`]) and resampling between
//! pyramid levels.

pub mod io;
pub mod pyramid;
pub(crate) mod rows;
pub use pyramid::Pyramid;

use crate::conventions::linear_index;

/// A dense 3D grid of values, `dims = [X, Y, Z]`, x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid<T> {
    dims: [usize; 3],
    data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid of `dims` filled with `value`.
    pub fn new(dims: [usize; 3], value: T) -> Self {
        Grid {
            dims,
            data: vec![value; dims[0] * dims[1] * dims[2]],
        }
    }

    /// A cube grid with `dim` voxels per side.
    pub fn cube(dim: usize, value: T) -> Self {
        Self::new([dim, dim, dim], value)
    }

    /// Applies `f` to every value.
    pub fn map<U, F: FnMut(&T) -> U>(&self, f: F) -> Grid<U> {
        Grid {
            dims: self.dims,
            data: self.data.iter().map(f).collect(),
        }
    }
}

impl<T> Grid<T> {
    /// Wraps `data` (x fastest). Fails when its length is not `X·Y·Z`.
    pub fn from_vec(dims: [usize; 3], data: Vec<T>) -> Result<Self, GridError> {
        let n = dims[0]
            .checked_mul(dims[1])
            .and_then(|v| v.checked_mul(dims[2]))
            .ok_or(GridError::TooLarge(dims))?;
        if data.len() != n {
            return Err(GridError::LengthMismatch {
                dims,
                len: data.len(),
            });
        }
        Ok(Grid { dims, data })
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    pub fn data(&self) -> &[T] {
        &self.data
    }

    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Linear index of `(x, y, z)`.
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        debug_assert!(x < self.dims[0] && y < self.dims[1] && z < self.dims[2]);
        linear_index(self.dims, x, y, z)
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize, z: usize) -> &T {
        &self.data[self.index(x, y, z)]
    }

    #[inline]
    pub fn get_mut(&mut self, x: usize, y: usize, z: usize) -> &mut T {
        let i = self.index(x, y, z);
        &mut self.data[i]
    }

    /// The value at signed coordinates, or `None` outside the grid.
    #[inline]
    pub fn get_checked(&self, x: isize, y: isize, z: isize) -> Option<&T> {
        if x < 0 || y < 0 || z < 0 {
            return None;
        }
        let (x, y, z) = (x as usize, y as usize, z as usize);
        if x >= self.dims[0] || y >= self.dims[1] || z >= self.dims[2] {
            return None;
        }
        Some(&self.data[linear_index(self.dims, x, y, z)])
    }

    /// The grid moved by `shift` voxels (`out[p] = self[p − shift]`), `pad` where the
    /// source falls outside.
    pub fn shifted(&self, shift: [isize; 3], pad: T) -> Grid<T>
    where
        T: Clone,
    {
        if shift == [0, 0, 0] {
            return self.clone();
        }
        let d = self.dims;
        let mut out = Grid::new(d, pad);
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let src = (
                        x as isize - shift[0],
                        y as isize - shift[1],
                        z as isize - shift[2],
                    );
                    if let Some(v) = self.get_checked(src.0, src.1, src.2) {
                        *out.get_mut(x, y, z) = v.clone();
                    }
                }
            }
        }
        out
    }

    /// Whether all three dims are equal.
    pub fn is_cube(&self) -> bool {
        self.dims[0] == self.dims[1] && self.dims[1] == self.dims[2]
    }
}

impl Grid<f32> {
    /// Trilinear sample at continuous voxel coordinates (voxel centres at `i + 0.5`),
    /// clamped to the border.
    pub fn sample_trilinear(&self, p: [f32; 3]) -> f32 {
        let mut i0 = [0usize; 3];
        let mut i1 = [0usize; 3];
        let mut t = [0f32; 3];
        for a in 0..3 {
            let max = (self.dims[a] - 1) as f32;
            let c = (p[a] - 0.5).clamp(0.0, max);
            let f = c.floor();
            i0[a] = f as usize;
            i1[a] = (i0[a] + 1).min(self.dims[a] - 1);
            t[a] = c - f;
        }
        let v = |x: usize, y: usize, z: usize| *self.get(x, y, z);
        let c00 = v(i0[0], i0[1], i0[2]) * (1.0 - t[0]) + v(i1[0], i0[1], i0[2]) * t[0];
        let c10 = v(i0[0], i1[1], i0[2]) * (1.0 - t[0]) + v(i1[0], i1[1], i0[2]) * t[0];
        let c01 = v(i0[0], i0[1], i1[2]) * (1.0 - t[0]) + v(i1[0], i0[1], i1[2]) * t[0];
        let c11 = v(i0[0], i1[1], i1[2]) * (1.0 - t[0]) + v(i1[0], i1[1], i1[2]) * t[0];
        let c0 = c00 * (1.0 - t[1]) + c10 * t[1];
        let c1 = c01 * (1.0 - t[1]) + c11 * t[1];
        c0 * (1.0 - t[2]) + c1 * t[2]
    }

    /// Trilinear resampling of a distance field to `dims`, covering the same box.
    /// Distances are rescaled to the new grid's voxel units (a DF at 32³ upsampled to
    /// 64³ has its values doubled); `truncation` clamps the result.
    pub fn resample_distance(&self, dims: [usize; 3], truncation: f32) -> Grid<f32> {
        let f = [
            self.dims[0] as f32 / dims[0] as f32,
            self.dims[1] as f32 / dims[1] as f32,
            self.dims[2] as f32 / dims[2] as f32,
        ];
        let unit = dims[0] as f32 / self.dims[0] as f32;
        let mut out = Grid::new(dims, 0.0f32);
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let p = [
                        (x as f32 + 0.5) * f[0],
                        (y as f32 + 0.5) * f[1],
                        (z as f32 + 0.5) * f[2],
                    ];
                    *out.get_mut(x, y, z) = (self.sample_trilinear(p) * unit).min(truncation);
                }
            }
        }
        out
    }
}

/// Errors building grids.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("grid data has {len} values but dims {dims:?} need their product")]
    LengthMismatch { dims: [usize; 3], len: usize },
    #[error("grid dims {0:?} are too large")]
    TooLarge([usize; 3]),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_len_and_indexes_x_fastest() {
        assert!(Grid::from_vec([2, 2, 2], vec![0.0f32; 7]).is_err());
        let g = Grid::from_vec([2, 3, 4], (0..24).map(|v| v as f32).collect()).unwrap();
        assert_eq!(*g.get(1, 0, 0), 1.0);
        assert_eq!(*g.get(0, 1, 0), 2.0);
        assert_eq!(*g.get(0, 0, 1), 6.0);
        assert_eq!(g.get_checked(-1, 0, 0), None);
        assert_eq!(g.get_checked(0, 3, 0), None);
    }

    #[test]
    fn resample_scales_distances() {
        // A linear ramp in x (distance in voxels from the plane x = 0).
        let mut g = Grid::cube(8, 0.0f32);
        for z in 0..8 {
            for y in 0..8 {
                for x in 0..8 {
                    *g.get_mut(x, y, z) = x as f32 + 0.5;
                }
            }
        }
        let up = g.resample_distance([16, 16, 16], 100.0);
        // Interior voxels: the plane is at 0, fine voxel centre at x+0.5 fine units.
        for x in 2..14 {
            assert!((up.get(x, 3, 3) - (x as f32 + 0.5)).abs() < 1e-4, "x={x}");
        }
    }
}
