//! What the scan observed, at any level of the synthesis pyramid: the faithfulness
//! contract's data (docs/design.md §5a).
//!
//! An [`ObservedLevel`] holds, for every voxel of a level (`dim`³, 32, 64 or 128), its
//! [`VoxelState`] and the observed unsigned distance in voxels of that level, clamped at
//! [`TRUNCATION`]. It is built from a TSDF observed at the same or a coarser resolution
//! ([`ObservedLevel::from_tsdf`]):
//!
//! * at the TSDF's own resolution, a voxel is known when `sdf > KNOWN_THRESHOLD`
//!   ([`crate::conventions::is_known`]); [`VoxelState::Front`] when `sdf ≥ 0` (observed
//!   free space, or the surface itself), [`VoxelState::Behind`] when `−1 < sdf < 0` (just
//!   behind an observed surface); its distance is `min(|sdf|, 3)`;
//! * at a finer level (`factor = dim / observed_dim`), a voxel is unknown when the
//!   observed voxel containing its centre is unknown; otherwise its signed value is the
//!   trilinear interpolation of the *known* observed voxels around it (weights
//!   renormalised over them, each `sdf` clamped to `[−3, 3]`), its state the sign of
//!   that value, its distance `min(|value| · factor, 3)`.
//!
//! What the contract asks of a completed DF `d` at a level, voxel by voxel:
//!
//! * **observed free space** ([`ObservedLevel::is_free`]: `Front` with distance at the
//!   truncation): `d = TRUNCATION`, so no surface can be meshed there;
//! * **near the observed surface, in front of it** (`Front`, distance below the
//!   truncation): `|d − observed| ≤ tolerance`, the tolerance in voxels of the level
//!   scaled by the factor (a 32³ TSDF says where its surface is only to a fraction of a
//!   32³ voxel);
//! * **behind the observed surface** (`Behind`): `d ≤ observed + tolerance` (the surface
//!   seen is at most that far; a back side the camera did not see may be nearer);
//! * **unknown**: free for the synthesis to decide.
//!
//! [`ObservedLevel::constrain`] applies exactly this; the metrics in [`crate::quality`]
//! measure how well an answer keeps it.
//!
//! The scan itself ([`PartialScan`], `scan.rs`) lives here too, so that every stage
//! (capture, heading, synthesis, pipeline) can take it without importing the pipeline.
//! Imports: `grid`, `mesh`, `conventions`.

use rayon::prelude::*;

use crate::conventions::{TRUNCATION, is_known};
use crate::grid::Grid;

mod scan;
pub use scan::{PartialScan, observed_level, observed_surface};

/// State of one voxel of an [`ObservedLevel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum VoxelState {
    /// Never observed.
    Unknown = 0,
    /// Observed free space or the observed surface (`sdf ≥ 0`).
    Front = 1,
    /// Just behind an observed surface (`−1 < sdf < 0`).
    Behind = 2,
}

/// Errors building an [`ObservedLevel`].
#[derive(Debug, thiserror::Error)]
pub enum ObservationError {
    /// The TSDF is not a cube, or the level is not a multiple of it.
    #[error(
        "an observation of {observed:?} voxels cannot give a level of {dim}³ (it must be a cube whose side divides {dim})"
    )]
    Dims { observed: [usize; 3], dim: usize },
    /// A scan is malformed (the caller's fault): the message names the field.
    #[error("{0}")]
    Invalid(String),
}

/// [`ObservedLevel::constrain`] of a voxel in state `s` at observed distance `o`, with
/// the tolerance `tol` in voxels of the level: every case computed and one selected, so
/// that a whole level's loop ([`ObservedLevel::constrain_all`]) runs without branches.
#[inline(always)]
fn constrained(s: VoxelState, o: f32, v: f32, tol: f32) -> f32 {
    // `f32::clamp` to `[lo, hi]` (`lo <= hi`: `o` is within `[0, TRUNCATION]`).
    let (lo, hi) = ((o - tol).max(0.0), (o + tol).min(TRUNCATION));
    let mut clamped = v;
    if clamped < lo {
        clamped = lo;
    }
    if clamped > hi {
        clamped = hi;
    }
    let front = if o >= TRUNCATION { TRUNCATION } else { clamped };
    let behind = v.min(o + tol);
    match s {
        VoxelState::Unknown => v,
        VoxelState::Front => front,
        VoxelState::Behind => behind,
    }
}

/// What the scan observed at one level; see the module docs.
#[derive(Debug, Clone)]
pub struct ObservedLevel {
    dim: usize,
    /// `dim / observed_dim`: 1 when the level itself was observed.
    factor: usize,
    state: Vec<VoxelState>,
    /// Observed distance, voxels of this level, in `[0, TRUNCATION]` (0 where unknown).
    dist: Vec<f32>,
}

impl ObservedLevel {
    /// The observation `sdf` (a cube TSDF in its own voxel units, the conventions of
    /// [`crate::conventions`]) seen at `dim` voxels per side (`dim` a multiple of its
    /// side).
    pub fn from_tsdf(sdf: &Grid<f32>, dim: usize) -> Result<Self, ObservationError> {
        let dims = sdf.dims();
        let d0 = dims[0];
        if dims != [d0; 3] || d0 == 0 || dim < d0 || dim % d0 != 0 {
            return Err(ObservationError::Dims {
                observed: dims,
                dim,
            });
        }
        let factor = dim / d0;
        let n = dim * dim * dim;
        let mut state = vec![VoxelState::Unknown; n];
        let mut dist = vec![0.0f32; n];
        let data = sdf.data();
        let signed = |v: f32| v.clamp(-TRUNCATION, TRUNCATION);
        if factor == 1 {
            for (i, &v) in data.iter().enumerate() {
                if is_known(v) {
                    state[i] = if v >= 0.0 {
                        VoxelState::Front
                    } else {
                        VoxelState::Behind
                    };
                    dist[i] = v.abs().min(TRUNCATION);
                }
            }
            return Ok(Self {
                dim,
                factor,
                state,
                dist,
            });
        }
        // Per axis: the two observed voxels around each fine centre and the weight of
        // the second (as `Grid::sample_trilinear`, clamped to the border), and the
        // observed voxel holding the centre.
        let axis: Vec<(usize, usize, f32, usize)> = (0..dim)
            .map(|x| {
                let p = (x as f32 + 0.5) / factor as f32;
                let c = (p - 0.5).clamp(0.0, (d0 - 1) as f32);
                let i0 = c.floor() as usize;
                (i0, (i0 + 1).min(d0 - 1), c - c.floor(), x / factor)
            })
            .collect();
        let at = |x: usize, y: usize, z: usize| data[(z * d0 + y) * d0 + x];
        // Fast path: a fine voxel's eight interpolation corners lie in the 3×3×3 block
        // of observed voxels around the one holding its centre. Where that whole block
        // is known and at least `TRUNCATION / factor` in front of the surface, the
        // interpolated value is too (a convex combination), so every fine voxel of the
        // observed voxel is observed free space at the truncation. Most of an
        // observation is such space; this skips its interpolation.
        let far = TRUNCATION / factor as f32;
        let clear: Vec<bool> = (0..d0 * d0 * d0)
            .into_par_iter()
            .map(|i| {
                let (x, y, z) = (i % d0, (i / d0) % d0, i / (d0 * d0));
                let span = |c: usize| c.saturating_sub(1)..=(c + 1).min(d0 - 1);
                span(z).all(|zi| {
                    span(y).all(|yi| {
                        span(x).all(|xi| {
                            let v = at(xi, yi, zi);
                            is_known(v) && v >= far
                        })
                    })
                })
            })
            .collect();
        let plane = dim * dim;
        // Per fine plane, block by block of the observed voxels holding the centres:
        // an unknown block is left unknown, a clear one filled, the others interpolated.
        state
            .par_chunks_mut(plane)
            .zip(dist.par_chunks_mut(plane))
            .enumerate()
            .for_each(|(z, (state, dist))| {
                let (z0, z1, tz, zc) = axis[z];
                for yc in 0..d0 {
                    for xc in 0..d0 {
                        let own = at(xc, yc, zc);
                        if !is_known(own) {
                            continue;
                        }
                        let xs = xc * factor..(xc + 1) * factor;
                        if clear[(zc * d0 + yc) * d0 + xc] {
                            for y in yc * factor..(yc + 1) * factor {
                                state[y * dim..][xs.clone()].fill(VoxelState::Front);
                                dist[y * dim..][xs.clone()].fill(TRUNCATION);
                            }
                            continue;
                        }
                        for y in yc * factor..(yc + 1) * factor {
                            let (y0, y1, ty, _) = axis[y];
                            for x in xs.clone() {
                                let (x0, x1, tx, _) = axis[x];
                                let mut sum = 0.0f32;
                                let mut wsum = 0.0f32;
                                for (zi, wz) in [(z0, 1.0 - tz), (z1, tz)] {
                                    for (yi, wy) in [(y0, 1.0 - ty), (y1, ty)] {
                                        for (xi, wx) in [(x0, 1.0 - tx), (x1, tx)] {
                                            let v = at(xi, yi, zi);
                                            let w = wx * wy * wz;
                                            if w > 0.0 && is_known(v) {
                                                sum += w * signed(v);
                                                wsum += w;
                                            }
                                        }
                                    }
                                }
                                let s = if wsum > 0.0 { sum / wsum } else { signed(own) };
                                let i = y * dim + x;
                                state[i] = if s >= 0.0 {
                                    VoxelState::Front
                                } else {
                                    VoxelState::Behind
                                };
                                dist[i] = (s.abs() * factor as f32).min(TRUNCATION);
                            }
                        }
                    }
                }
            });
        Ok(Self {
            dim,
            factor,
            state,
            dist,
        })
    }

    /// Voxels per side.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// This level with its voxels rearranged: `states` and `distances` get this level's
    /// per-voxel states and distances (linear order, x fastest) and return them in the
    /// new order, the same for both. The rearrangement must map the level onto itself as
    /// a rigid symmetry of the cube does (a quarter turn about the vertical axis: the
    /// heading stage's exact turns), so the result is what observing the rearranged TSDF
    /// gives, without interpolating it again.
    pub fn rearranged(
        &self,
        states: impl FnOnce(&[VoxelState]) -> Vec<VoxelState>,
        distances: impl FnOnce(&[f32]) -> Vec<f32>,
    ) -> Self {
        let (state, dist) = (states(&self.state), distances(&self.dist));
        assert!(
            state.len() == self.state.len() && dist.len() == self.dist.len(),
            "a rearrangement keeps the level's {}³ voxels",
            self.dim
        );
        Self {
            dim: self.dim,
            factor: self.factor,
            state,
            dist,
        }
    }

    /// `dim / observed_dim` (1: this level was observed itself).
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// The state of voxel `i` (linear index).
    pub fn state(&self, i: usize) -> VoxelState {
        self.state[i]
    }

    /// The observed distance at voxel `i` (voxels of this level; 0 where unknown).
    pub fn distance(&self, i: usize) -> f32 {
        self.dist[i]
    }

    /// Voxel `i` was observed as empty: in front of every surface seen, at least the
    /// truncation away from it.
    pub fn is_free(&self, i: usize) -> bool {
        self.state[i] == VoxelState::Front && self.dist[i] >= TRUNCATION
    }

    /// Number of known voxels.
    pub fn known_count(&self) -> usize {
        self.state
            .iter()
            .filter(|&&s| s != VoxelState::Unknown)
            .count()
    }

    /// The value the contract allows at voxel `i` for a proposed value `v` (distances in
    /// voxels of this level): see the module docs. `tolerance` is in voxels of the
    /// observation's own resolution (so `tolerance · factor` voxels of this level).
    #[inline]
    pub fn constrain(&self, i: usize, v: f32, tolerance: f32) -> f32 {
        constrained(
            self.state[i],
            self.dist[i],
            v,
            tolerance * self.factor as f32,
        )
    }

    /// Whether the contract fixes voxel `i` whatever is proposed:
    /// [`ObservedLevel::constrain`] with `tolerance` returns the same value for every
    /// proposal (observed free space, and with a zero tolerance the whole observed front
    /// side). The synthesis does not search such voxels.
    #[inline]
    pub fn fixes(&self, i: usize, tolerance: f32) -> bool {
        self.state[i] == VoxelState::Front && (tolerance <= 0.0 || self.dist[i] >= TRUNCATION)
    }

    /// Per voxel (linear index): [`ObservedLevel::fixes`] with `tolerance`.
    pub fn fixed_mask(&self, tolerance: f32) -> Vec<bool> {
        (0..self.state.len())
            .into_par_iter()
            .map(|i| self.fixes(i, tolerance))
            .collect()
    }

    /// Applies [`ObservedLevel::constrain`] to a whole level.
    pub fn constrain_all(&self, values: &mut [f32], tolerance: f32) {
        assert_eq!(values.len(), self.state.len(), "a level of {}³", self.dim);
        const CHUNK: usize = 1 << 14;
        let tol = tolerance * self.factor as f32;
        values
            .par_chunks_mut(CHUNK)
            .zip(self.state.par_chunks(CHUNK))
            .zip(self.dist.par_chunks(CHUNK))
            .for_each(|((values, states), dists)| {
                for ((v, &s), &o) in values.iter_mut().zip(states).zip(dists) {
                    *v = constrained(s, o, *v, tol);
                }
            });
    }

    /// The observed distances as a grid for meshing the observed surface: the observed
    /// distance where `Front`, the truncation elsewhere (unknown and behind voxels count
    /// as far, so only the side the camera saw is meshed). Use it with
    /// [`ObservedLevel::cell_front`] to drop the sheet this leaves at the border of the
    /// observation.
    pub fn front_distance_grid(&self) -> Grid<f32> {
        let data = self
            .state
            .iter()
            .zip(&self.dist)
            .map(|(&s, &d)| {
                if s == VoxelState::Front {
                    d
                } else {
                    TRUNCATION
                }
            })
            .collect();
        Grid::from_vec([self.dim; 3], data).expect("dim³ values")
    }

    /// The 8 voxel centres around `p` (continuous voxel coordinates of this level, centres
    /// at `i + 0.5`) that a trilinear interpolation at `p` uses, clamped to the border.
    fn cell(&self, p: [f32; 3]) -> [[usize; 2]; 3] {
        let mut c = [[0usize; 2]; 3];
        for a in 0..3 {
            let q = (p[a] - 0.5).clamp(0.0, (self.dim - 1) as f32);
            let i0 = q.floor() as usize;
            c[a] = [i0, (i0 + 1).min(self.dim - 1)];
        }
        c
    }

    fn all_corners(&self, p: [f32; 3], f: impl Fn(usize) -> bool) -> bool {
        let [xs, ys, zs] = self.cell(p);
        zs.iter().all(|&z| {
            ys.iter()
                .all(|&y| xs.iter().all(|&x| f((z * self.dim + y) * self.dim + x)))
        })
    }

    /// Every voxel around `p` is `Front` (observed, in front of the surface seen).
    pub fn cell_front(&self, p: [f32; 3]) -> bool {
        self.all_corners(p, |i| self.state[i] == VoxelState::Front)
    }

    /// Every voxel around `p` is observed free space ([`ObservedLevel::is_free`]): a
    /// surface at `p` contradicts the observation.
    pub fn cell_free(&self, p: [f32; 3]) -> bool {
        self.all_corners(p, |i| self.is_free(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::UNKNOWN;

    /// A wall at x = 10 (32³ voxels) seen from −x: free in front (distance x − 10
    /// clamped), just behind it known up to 1 voxel, unknown beyond.
    fn wall32() -> Grid<f32> {
        let mut g = Grid::cube(32, UNKNOWN);
        for z in 0..32 {
            for y in 0..32 {
                for x in 0..32 {
                    let s = 10.0 - (x as f32 + 0.5);
                    *g.get_mut(x, y, z) = if s > -1.0 { s.min(3.0) } else { UNKNOWN };
                }
            }
        }
        g
    }

    #[test]
    fn same_resolution_states_and_distances() {
        let o = ObservedLevel::from_tsdf(&wall32(), 32).unwrap();
        assert_eq!(o.factor(), 1);
        let i = |x: usize| (5 * 32 + 5) * 32 + x;
        assert_eq!(o.state(i(2)), VoxelState::Front);
        assert!(o.is_free(i(2)));
        assert_eq!(o.state(i(9)), VoxelState::Front);
        assert!((o.distance(i(9)) - 0.5).abs() < 1e-6);
        assert_eq!(o.state(i(10)), VoxelState::Behind);
        assert_eq!(o.state(i(11)), VoxelState::Unknown);
        assert_eq!(o.known_count(), 11 * 32 * 32);
    }

    #[test]
    fn upsampled_level_puts_the_surface_where_the_scan_saw_it() {
        let o = ObservedLevel::from_tsdf(&wall32(), 128).unwrap();
        assert_eq!(o.factor(), 4);
        // The wall is at x = 40 in 128³ voxels: the voxel centred at 38.5 is 1.5 in front.
        let i = |x: usize| (20 * 128 + 20) * 128 + x;
        assert_eq!(o.state(i(38)), VoxelState::Front);
        assert!(
            (o.distance(i(38)) - 1.5).abs() < 1e-4,
            "{}",
            o.distance(i(38))
        );
        assert_eq!(o.state(i(41)), VoxelState::Behind);
        assert!((o.distance(i(41)) - 1.5).abs() < 1e-4);
        assert!(o.is_free(i(30)));
        assert!(!o.is_free(i(38)));
        // The voxels whose observed 32³ voxel is unknown stay unknown.
        assert_eq!(o.state(i(44)), VoxelState::Unknown);
        assert_eq!(o.state(i(100)), VoxelState::Unknown);
    }

    #[test]
    fn constraint_keeps_free_space_free_and_the_surface_in_place() {
        let o = ObservedLevel::from_tsdf(&wall32(), 128).unwrap();
        let i = |x: usize| (20 * 128 + 20) * 128 + x;
        // Free space: whatever is proposed, no surface.
        assert_eq!(o.constrain(i(30), 0.0, 0.25), TRUNCATION);
        // In front of the surface: within 0.25 · 4 = 1 voxel of the observation.
        assert!((o.constrain(i(38), 0.0, 0.25) - 0.5).abs() < 1e-4);
        assert!((o.constrain(i(38), 3.0, 0.25) - 2.5).abs() < 1e-4);
        assert!((o.constrain(i(38), 1.7, 0.25) - 1.7).abs() < 1e-6);
        // Behind: at most the observed distance plus the tolerance, nearer is allowed.
        assert!((o.constrain(i(41), 3.0, 0.25) - 2.5).abs() < 1e-4);
        assert_eq!(o.constrain(i(41), 0.2, 0.25), 0.2);
        // Unknown: untouched.
        assert_eq!(o.constrain(i(60), 0.7, 0.25), 0.7);
        let mut all = vec![0.0f32; 128 * 128 * 128];
        o.constrain_all(&mut all, 0.25);
        assert_eq!(all[i(30)], TRUNCATION);
        assert_eq!(all[i(60)], 0.0);
    }

    /// The interpolation of the module docs, voxel by voxel, with no fast path.
    fn reference(sdf: &Grid<f32>, dim: usize, x: usize, y: usize, z: usize) -> (VoxelState, f32) {
        let d0 = sdf.dims()[0];
        let f = dim / d0;
        let at = |x: usize, y: usize, z: usize| sdf.data()[(z * d0 + y) * d0 + x];
        if !is_known(at(x / f, y / f, z / f)) {
            return (VoxelState::Unknown, 0.0);
        }
        let corners = |q: usize| {
            let c = ((q as f32 + 0.5) / f as f32 - 0.5).clamp(0.0, (d0 - 1) as f32);
            let i0 = c.floor() as usize;
            [
                (i0, 1.0 - (c - c.floor())),
                ((i0 + 1).min(d0 - 1), c - c.floor()),
            ]
        };
        let (mut sum, mut wsum) = (0.0f32, 0.0f32);
        for (zi, wz) in corners(z) {
            for (yi, wy) in corners(y) {
                for (xi, wx) in corners(x) {
                    let v = at(xi, yi, zi);
                    let w = wx * wy * wz;
                    if w > 0.0 && is_known(v) {
                        sum += w * v.clamp(-TRUNCATION, TRUNCATION);
                        wsum += w;
                    }
                }
            }
        }
        let s = sum / wsum;
        let state = if s >= 0.0 {
            VoxelState::Front
        } else {
            VoxelState::Behind
        };
        (state, (s.abs() * f as f32).min(TRUNCATION))
    }

    #[test]
    fn fast_free_space_path_matches_the_interpolation_everywhere() {
        // A sphere of radius 5 (16³ voxels) seen from −x: known in front of its surface
        // and up to one voxel behind it, unknown beyond; free space far from it.
        let mut g = Grid::cube(16, UNKNOWN);
        for z in 0..16 {
            for y in 0..16 {
                for x in 0..16 {
                    let p = [
                        x as f32 + 0.5 - 8.0,
                        y as f32 + 0.5 - 8.0,
                        z as f32 + 0.5 - 8.0,
                    ];
                    let s = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 5.0;
                    let seen = p[0] < 0.0 || s > 1.0;
                    *g.get_mut(x, y, z) = if seen && s > -1.0 {
                        s.min(3.0)
                    } else {
                        UNKNOWN
                    };
                }
            }
        }
        for dim in [32, 64] {
            let o = ObservedLevel::from_tsdf(&g, dim).unwrap();
            let mut free = 0;
            for z in 0..dim {
                for y in 0..dim {
                    for x in 0..dim {
                        let i = (z * dim + y) * dim + x;
                        let (state, d) = reference(&g, dim, x, y, z);
                        assert_eq!(o.state(i), state, "{dim}: {x} {y} {z}");
                        assert!((o.distance(i) - d).abs() < 1e-5, "{dim}: {x} {y} {z}");
                        free += usize::from(o.is_free(i));
                    }
                }
            }
            assert!(free > dim * dim * dim / 4, "{dim}: {free} free voxels");
        }
    }

    #[test]
    fn cells_and_bad_dims() {
        let o = ObservedLevel::from_tsdf(&wall32(), 128).unwrap();
        assert!(o.cell_free([20.0, 50.0, 50.0]));
        assert!(o.cell_front([38.0, 50.0, 50.0]));
        assert!(!o.cell_free([38.0, 50.0, 50.0]));
        assert!(!o.cell_front([41.0, 50.0, 50.0]));
        assert!(ObservedLevel::from_tsdf(&Grid::cube(32, 1.0), 48).is_err());
        assert!(ObservedLevel::from_tsdf(&Grid::cube(64, 1.0), 32).is_err());
        assert!(ObservedLevel::from_tsdf(&Grid::new([32, 32, 16], 1.0), 64).is_err());
    }
}
