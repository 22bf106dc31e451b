//! A distance-field pyramid: the same object's unsigned DF at every synthesis level
//! ([`LEVELS`](crate::conventions::LEVELS): 32³, 64³, 128³), each in its own voxel units
//! and truncated at [`TRUNCATION`](crate::conventions::TRUNCATION).
//!
//! The shape database stores pyramids of its shapes; the synthesis stage reads the
//! pyramids of the retrieved neighbours.

use super::Grid;
use crate::conventions::{LEVELS, TRUNCATION};

/// The DF of one shape at 32³, 64³ and 128³ (index `l` holds `LEVELS[l]`³).
#[derive(Debug, Clone, PartialEq)]
pub struct Pyramid {
    levels: [Grid<f32>; 3],
}

/// Why a set of grids is not a pyramid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PyramidError {
    /// A level has the wrong dims.
    #[error("pyramid level {level} has dims {got:?}, expected {expected}³")]
    Dims {
        level: usize,
        got: [usize; 3],
        expected: usize,
    },
    /// A level holds a NaN, a negative distance or one beyond the truncation.
    #[error("pyramid level {level} ({dim}³) has an invalid distance {value} at voxel {index}")]
    Value {
        level: usize,
        dim: usize,
        index: usize,
        value: f32,
    },
}

/// Every level has its side of [`LEVELS`].
fn check_dims(levels: &[Grid<f32>; 3]) -> Result<(), PyramidError> {
    for (l, g) in levels.iter().enumerate() {
        let d = LEVELS[l];
        if g.dims() != [d, d, d] {
            return Err(PyramidError::Dims {
                level: l,
                got: g.dims(),
                expected: d,
            });
        }
    }
    Ok(())
}

impl Pyramid {
    /// Builds a pyramid from its three levels, coarse to fine; checks dims and that every
    /// distance is finite and within `[0, TRUNCATION]`.
    pub fn new(levels: [Grid<f32>; 3]) -> Result<Self, PyramidError> {
        check_dims(&levels)?;
        for (l, g) in levels.iter().enumerate() {
            let d = LEVELS[l];
            if let Some((i, &v)) = g
                .data()
                .iter()
                .enumerate()
                .find(|(_, v)| !(**v >= 0.0 && **v <= TRUNCATION))
            {
                return Err(PyramidError::Value {
                    level: l,
                    dim: d,
                    index: i,
                    value: v,
                });
            }
        }
        Ok(Self { levels })
    }

    /// [`Pyramid::new`] for levels whose values are known to be in `[0, TRUNCATION]`
    /// (the database decoder guarantees it): checks the dims only, not every value.
    pub(crate) fn from_checked_values(levels: [Grid<f32>; 3]) -> Result<Self, PyramidError> {
        check_dims(&levels)?;
        debug_assert!(
            levels
                .iter()
                .all(|g| g.data().iter().all(|v| (0.0..=TRUNCATION).contains(v)))
        );
        Ok(Self { levels })
    }

    /// The level with `dim` voxels per side (32, 64 or 128), if it is one of [`LEVELS`].
    pub fn level(&self, dim: usize) -> Option<&Grid<f32>> {
        LEVELS
            .iter()
            .position(|&d| d == dim)
            .map(|l| &self.levels[l])
    }

    /// All levels, coarse to fine.
    pub fn levels(&self) -> &[Grid<f32>; 3] {
        &self.levels
    }

    /// Consumes the pyramid, returning its levels coarse to fine.
    pub fn into_levels(self) -> [Grid<f32>; 3] {
        self.levels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grids(v: f32) -> [Grid<f32>; 3] {
        [Grid::cube(32, v), Grid::cube(64, v), Grid::cube(128, v)]
    }

    #[test]
    fn accepts_valid_levels_and_finds_them_by_dim() {
        let p = Pyramid::new(grids(1.5)).unwrap();
        assert_eq!(p.level(64).unwrap().dims(), [64, 64, 64]);
        assert!(p.level(48).is_none());
    }

    #[test]
    fn rejects_wrong_dims_and_bad_values() {
        let [a, _, c] = grids(1.0);
        let e = Pyramid::new([a, Grid::cube(63, 1.0), c]).unwrap_err();
        assert!(matches!(e, PyramidError::Dims { level: 1, .. }), "{e}");
        let mut g = grids(1.0);
        g[2].data_mut()[7] = f32::NAN;
        let e = Pyramid::new(g).unwrap_err();
        assert!(
            matches!(
                e,
                PyramidError::Value {
                    level: 2,
                    index: 7,
                    ..
                }
            ),
            "{e}"
        );
        let mut g = grids(1.0);
        g[0].data_mut()[0] = 3.5;
        assert!(Pyramid::new(g).is_err());
    }
}
