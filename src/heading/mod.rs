//! The heading stage: completes an object standing at any rotation about the gravity
//! axis (+y) with networks and a database that know only the canonical heading.
//!
//! ```text
//! PartialScan (scan frame) ─► estimate_heading ─► HeadingTransform (yaw, scale)
//!     ─► to_canonical ─► [classify … synthesize … mesh] ─► restore ─► Completion (scan frame)
//! ```
//!
//! # Frames
//!
//! A scan arrives in its own object frame: the client's axis-aligned box (or the
//! scanner's) fitted into the cube `[0, 32]³`, y up, but the object's front anywhere
//! about y. The canonical frame is the one the networks were trained in (front towards
//! +z). A [`HeadingTransform`] maps the scan frame into the canonical one about the
//! cube's vertical centre axis `C = (16, ·, 16)`:
//!
//! `canonical = C + scale · R_y(−yaw) (scan − C)` (and `y` scaled about 16 too),
//!
//! where `R_y(θ)` turns `(x, z)` by `θ` about +y (`x' = x cos θ + z sin θ`,
//! `z' = −x sin θ + z cos θ`): an object turned by `R_y(yaw)` from its canonical
//! heading comes back to it. `scale` compensates the box: a box fitted to the turned
//! object is larger than the canonical one (up to √2 at 45° for a square footprint),
//! so the object looks smaller in the scan frame than the networks know it. It is
//! estimated as the ratio of the largest side of the observed surface's bounding box
//! in the scan frame to the same in the candidate canonical frame (exact for a fully
//! observed object; clamped to `[1/√2, √2]`).
//!
//! # Estimation
//!
//! [`estimate_heading`] (`search.rs`) searches the yaw: [`HeadingSearch::bins`] bins
//! over the full turn, starting at the observed surface's face direction
//! ([`face_yaw`]: the TSDF's horizontal gradients at the surface, averaged modulo a
//! quarter turn) with [`HeadingSearch::align`], else at 0; then an optional
//! refinement around the best one (half and quarter bin steps). The default is 4
//! aligned bins, no refinement: furniture stands on its box, so the true yaw is one of
//! the four face directions, and 4 classifier runs replace 20
//! ([`HeadingSearch::FULL`] is the search before). A candidate is scored by turning the
//! TSDF into its canonical frame ([`transform_tsdf`]) and running the committed
//! classifier, the candidates of a round in parallel: the score is its top class
//! probability ([`HeadingScore::Classifier`]), and the winner's probabilities are the
//! classify stage's answer (the same grid); optionally the best
//! [`HeadingSearch::epn_top`] bins are re-ranked by the agreement of the EPN's raw
//! output with the observed voxels ([`HeadingScore::Epn`]).
//!
//! # Quarter turns are exact
//!
//! A transform of `k` quarter turns without a scale
//! ([`HeadingTransform::quarter_turns`]) maps voxel centres onto voxel centres: grids
//! turn by a permutation ([`turn_quarters`]), bit for bit, at 128³ in a few ms. The
//! search makes such transforms wherever it can: a candidate yaw at a multiple of 90°
//! takes scale 1 (a quarter turn keeps the box's sides, permuted), and with
//! [`HeadingSearch::align`] a face direction within [`HeadingSearch::snap`] (4°) of
//! the box axes counts as the axes, so an object standing square in its box (most TSDF
//! requests, the virtual scanner's scans, the benchmark's samples) is turned and turned
//! back without any resampling error and for almost no time.
//!
//! # Resampling and faithfulness
//!
//! Other grids are turned by trilinear resampling. A TSDF keeps its conventions: only finite
//! corners are interpolated (their weights renormalised), a voxel whose finite corners
//! weigh less than one half stays unknown (−∞), and distances are scaled by `scale`
//! (truncated values stay at the truncation). An 8³ output brick whose samples all read
//! one uniform source region (free space, unknown, far from any surface: most of a 128³
//! grid) takes its value whole, bit for bit what each sample gives. The completed DFs
//! are turned back the
//! same way (outside the source cube reads as the truncation), then held to the original
//! scan's observation at their own level, as in the canonical frame: the 32³ DF takes
//! the observed distances back ([`crate::model::compose_prediction`]); the final DF is
//! constrained by the observation contract ([`crate::observation::ObservedLevel`], the
//! synthesis' tolerance), from the scan's own observation at that level when it has one,
//! else its 32³ TSDF resampled. The final mesh is made again from that DF in the scan's
//! frame, so what the scan saw is in it where the scan saw it (a mesh made in the
//! canonical frame and turned back vertex by vertex carries the resampling error of the
//! turned scan: fidelity 0.935 and 1.9% of the surface in observed free space on the
//! real validation split at random yaw with the shell mesh; with the signed answer, on
//! the turned sofa of the test `the_heading_stage_keeps_what_a_turned_scan_saw`,
//! fidelity 0.878 against 0.973, 0.8% against 0 in observed free space, F-score@1
//! 0.444 against 0.471; so it is not done). The coarse and neighbour meshes are turned back exactly
//! (vertex by vertex); the input mesh is taken from the original scan.
//!
//! # Measured (README "Any heading" has the full table and commands)
//!
//! Fresh procedural test splits (seed 31, 24 shapes, 48 scans), committed models:
//!
//! | scans | stage | classification | retrieval p@3 | EPN ℓ1@32³ | final ℓ1@128³ |
//! | --- | --- | ---: | ---: | ---: | ---: |
//! | canonical | off | 1.000 | 0.958 | 0.565 | 1.229 |
//! | canonical | estimate | 0.875 | 0.854 | 0.597 | 1.225 |
//! | random yaw | off | 0.646 | 0.542 | 0.705 | 1.435 |
//! | random yaw | estimate | 0.833 | 0.812 | 0.598 | 1.225 |
//!
//! The search was chosen on a validation split (seed 41): the classifier score beat
//! the EPN re-ranking (classification at random yaw 0.854 vs 0.667), the scale
//! estimate helps (0.792 without), 16 bins beat 8 (0.812) and equal 24 (bins from 0;
//! the table above is that search, [`HeadingSearch::FULL`]). The stage is on by
//! default ([`HeadingMode::Estimate`]: a scanning app rarely knows the object's
//! front); callers who know it pass [`HeadingMode::Canonical`]
//! (`Completer::with_heading` in `crate::pipeline`, `--heading canonical`).
//! Classification and retrieval at random yaw stay >10% below canonical with the
//! committed (canonical-only) classifier: that needs retraining with random yaw.
//! Known weakness: front/back of nearly symmetric classes (cars, airplanes) is
//! often half a turn off (the test `estimates_a_known_yaw` shows both).
//!
//! Resampling error (tests): a TSDF turned by 0.6 rad and back keeps 99.7% of its
//! known and 99.8% of its unknown voxels inside the cylinder a turn keeps in the cube,
//! with a mean |Δsdf| of 0.085 voxels at the observed surface; a DF turned and scaled
//! (2.2 rad, 0.9) and back differs by 0.16 voxels on average within 2 voxels of the
//! surface. The observed voxels of the answer's 32³ DF are exactly the original
//! observation's distances (they are put back after the turn).

use rayon::prelude::*;

use crate::conventions::{COARSE_DIM, FRAME_SIZE, TRUNCATION, UNKNOWN};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::model::{ClassifierModel, EpnModel, ModelError, compose_prediction};
use crate::observation::{ObservationError, ObservedLevel, PartialScan, observed_level};

mod search;
pub use search::{HeadingEstimate, HeadingScore, HeadingSearch, estimate_heading, face_yaw};

/// Errors of the heading stage. [`HeadingError::InvalidInput`] is the caller's fault.
#[derive(Debug, thiserror::Error)]
pub enum HeadingError {
    /// The search or the scan is invalid: the message names the field.
    #[error("{0}")]
    InvalidInput(String),
    /// A model failed to run.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The scan's observation could not be read at a level.
    #[error(transparent)]
    Observation(#[from] ObservationError),
    /// Anything else (a transform that is not finite).
    #[error("{0}")]
    Internal(String),
}

/// The models the heading stage scores candidate yaws with: the classifier (its top
/// probability) and, for [`HeadingScore::Epn`], the EPN. The pipeline hands its own.
#[derive(Clone, Copy)]
pub struct HeadingModels<'a> {
    /// The committed classifier.
    pub classifier: &'a ClassifierModel,
    /// The committed EPN.
    pub epn: &'a EpnModel,
}

/// The parts of a completion made in the canonical frame that [`restore`] turns back
/// into the scan's frame (the pipeline's `Completion` lends them; this stage does not
/// know that type).
pub struct TurnedAnswer<'a> {
    /// Resolution of the final DF (32, 64 or 128).
    pub resolution: usize,
    /// The final DF at `resolution`.
    pub df: &'a Grid<f32>,
    /// The EPN's 32³ DF (turned back always: 32³ costs little).
    pub coarse_df: &'a mut Grid<f32>,
    /// The neighbours' meshes, when asked for.
    pub neighbour_meshes: Vec<&'a mut Mesh>,
    /// What the canonical scan observed at `resolution`, which the synthesis held `df`
    /// to, when the pipeline has it: after an exact quarter turn the original's
    /// observation is this one turned back (no second upsampling of the scan, and `df`
    /// needs no second constraint pass).
    pub observed: Option<&'a ObservedLevel>,
}

/// A scan turned into its canonical frame by [`canonicalize`].
#[derive(Debug, Clone)]
pub struct Canonical {
    /// The scan in the canonical frame of `transform` ([`scan_to_canonical`]).
    pub scan: PartialScan,
    /// The estimated transform.
    pub transform: HeadingTransform,
    /// The classifier's class probabilities on `scan` (the search ran it there).
    pub probabilities: Vec<f32>,
}

/// Whether a completion estimates the object's heading first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeadingMode {
    /// The scan is at the canonical heading (front towards +z): no heading stage (for
    /// callers who know the object's front).
    Canonical,
    /// Estimate the yaw ([`estimate_heading`]), complete in the canonical frame and
    /// turn the answer back into the scan's frame (the default: a scanning app rarely
    /// knows the object's front).
    #[default]
    Estimate,
}

impl HeadingMode {
    /// Parses `canonical` or `estimate`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "canonical" => Some(Self::Canonical),
            "estimate" => Some(Self::Estimate),
            _ => None,
        }
    }

    /// The mode's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Canonical => "canonical",
            Self::Estimate => "estimate",
        }
    }
}

/// The similarity about the cube's vertical centre axis that maps a scan's frame into
/// the canonical frame (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingTransform {
    /// The object's yaw in the scan frame (radians, `[0, 2π)`): the scan frame is the
    /// canonical one turned by `R_y(yaw)`.
    pub yaw: f32,
    /// Canonical size / scan-frame size.
    pub scale: f32,
}

impl HeadingTransform {
    /// No turn, no scale.
    pub const IDENTITY: HeadingTransform = HeadingTransform {
        yaw: 0.0,
        scale: 1.0,
    };

    /// Whether this maps every point to itself.
    pub fn is_identity(&self) -> bool {
        self.yaw == 0.0 && self.scale == 1.0
    }

    /// `Some(k)` when this is `k` exact quarter turns (`k` in `0..4`) without a scale:
    /// the yaw within [`QUARTER_TURN_EPS`] of `k · π/2` and the scale exactly 1. Such a
    /// transform maps voxel centres onto voxel centres, so grids turn by a permutation
    /// ([`turn_quarters`]): bit for bit, no resampling error, and in a few milliseconds
    /// at 128³.
    pub fn quarter_turns(&self) -> Option<u8> {
        if self.scale != 1.0 || !self.yaw.is_finite() {
            return None;
        }
        let q = self.yaw / std::f32::consts::FRAC_PI_2;
        let k = q.round();
        ((q - k).abs() * std::f32::consts::FRAC_PI_2 <= QUARTER_TURN_EPS)
            .then(|| (k as i64).rem_euclid(4) as u8)
    }

    /// Scan frame → canonical frame (object-frame units).
    pub fn to_canonical(&self, p: [f32; 3]) -> [f32; 3] {
        let c = FRAME_SIZE / 2.0;
        let q = yaw_point(p, -self.yaw);
        [
            c + self.scale * (q[0] - c),
            c + self.scale * (q[1] - c),
            c + self.scale * (q[2] - c),
        ]
    }

    /// Canonical frame → scan frame.
    pub fn to_scan(&self, p: [f32; 3]) -> [f32; 3] {
        let c = FRAME_SIZE / 2.0;
        let q = [
            c + (p[0] - c) / self.scale,
            c + (p[1] - c) / self.scale,
            c + (p[2] - c) / self.scale,
        ];
        yaw_point(q, self.yaw)
    }

    /// Fails unless the yaw is finite and the scale positive and finite.
    fn check(&self) -> Result<(), HeadingError> {
        if !(self.yaw.is_finite() && self.scale.is_finite() && self.scale > 0.0) {
            return Err(HeadingError::Internal(format!(
                "heading transform must be finite with a positive scale, got {self:?}"
            )));
        }
        Ok(())
    }
}

/// Turns `p` (object frame) by `R_y(yaw)` about the cube's vertical centre axis.
pub use crate::mesh::yaw_point;

/// How far (radians) a yaw may be from a multiple of π/2 and still count as that many
/// exact quarter turns ([`HeadingTransform::quarter_turns`]): float rounding only.
pub const QUARTER_TURN_EPS: f32 = 1e-5;

/// A cube grid turned by `k` quarter turns `R_y(k · π/2)` about its vertical centre
/// axis: output voxel `(x, y, z)` holds the source voxel whose centre `R_y(−k · π/2)`
/// maps it to. In doubled centred coordinates `c = 2i + 1 − d` (odd integers) the map
/// is an integer rotation, so every value is copied exactly (a TSDF's unknown voxels
/// stay unknown, distances keep their bits): what trilinear resampling gives in exact
/// arithmetic, without its rounding, its unknown-corner rule or its cost.
pub fn turn_quarters(grid: &Grid<f32>, k: u8) -> Grid<f32> {
    let dims = grid.dims();
    assert_eq!(
        dims[0], dims[2],
        "turn_quarters needs a square x-z footprint"
    );
    if k % 4 == 0 {
        return grid.clone();
    }
    Grid::from_vec(dims, turn_slice(grid.data(), dims, k)).expect("same dims")
}

/// The values of a grid of `dims` (square x-z footprint, x fastest) turned as
/// [`turn_quarters`] turns the grid.
fn turn_slice<T: Copy + Send + Sync>(data: &[T], dims: [usize; 3], k: u8) -> Vec<T> {
    if k % 4 == 0 || data.is_empty() {
        return data.to_vec();
    }
    let source = quarter_turn_source(dims, k);
    let plane = dims[0] * dims[1];
    let mut out = vec![data[0]; data.len()];
    out.par_chunks_mut(plane).enumerate().for_each(|(z, slab)| {
        for x in 0..dims[0] {
            let (sx, sz) = source(x, z);
            let column = sz * plane + sx;
            for y in 0..dims[1] {
                slab[y * dims[0] + x] = data[column + y * dims[0]];
            }
        }
    });
    out
}

/// The source column `(x, z)` of output column `(x, z)` of [`turn_quarters`] by `k`.
fn quarter_turn_source(dims: [usize; 3], k: u8) -> impl Fn(usize, usize) -> (usize, usize) + Sync {
    let d = dims[0] as i64;
    // The source of output centre p is R_y(−k·π/2) p (about the centre): with
    // (cos, sin) of −k·π/2, x_src = x cos + z sin, z_src = −x sin + z cos.
    let (co, si) = [(1i64, 0i64), (0, -1), (-1, 0), (0, 1)][(k % 4) as usize];
    move |x, z| {
        let (cx, cz) = (2 * x as i64 + 1 - d, 2 * z as i64 + 1 - d);
        (
            ((cx * co + cz * si + d - 1) / 2) as usize,
            ((-cx * si + cz * co + d - 1) / 2) as usize,
        )
    }
}

/// An observed level turned by `k` quarter turns as [`turn_quarters`] turns a grid.
pub fn turn_observed_quarters(observed: &ObservedLevel, k: u8) -> ObservedLevel {
    if k % 4 == 0 {
        return observed.clone();
    }
    let dims = [observed.dim(); 3];
    observed.rearranged(|s| turn_slice(s, dims, k), |d| turn_slice(d, dims, k))
}

/// Maps a mesh with `f`, a similarity whose rotation is `R_y(yaw)`: normals (when
/// present) are turned by that rotation rather than recomputed.
fn map_mesh(mesh: &mut Mesh, yaw: f32, f: impl Fn([f32; 3]) -> [f32; 3]) {
    let c = FRAME_SIZE / 2.0;
    let normals: Vec<[f32; 3]> = mesh
        .normals
        .iter()
        .map(|&n| {
            let q = yaw_point([n[0] + c, n[1], n[2] + c], yaw);
            [q[0] - c, q[1], q[2] - c]
        })
        .collect();
    mesh.transform(f);
    mesh.normals = normals;
}

/// Turns a TSDF (partial-scan convention) by `R_y(yaw)` about the cube's vertical
/// centre axis, keeping unknown voxels unknown (see the module docs).
pub fn rotate_tsdf_yaw(grid: &Grid<f32>, yaw: f32) -> Grid<f32> {
    // Turning by R(yaw) reads the source at R(−yaw): the scan → canonical map of a
    // transform with that yaw.
    let t = HeadingTransform { yaw, scale: 1.0 };
    if let Some(k) = t.quarter_turns() {
        return turn_quarters(grid, k);
    }
    resample(grid, &Affine::of(|p| t.to_canonical(p)), 1.0, Kind::Tsdf)
}

/// A TSDF in the scan frame → the canonical frame of `t` (same dims; distances in the
/// grid's voxels, scaled).
pub fn transform_tsdf(grid: &Grid<f32>, t: &HeadingTransform) -> Grid<f32> {
    if let Some(k) = t.quarter_turns() {
        // Scan → canonical turns the grid by R_y(−yaw).
        return turn_quarters(grid, (4 - k) % 4);
    }
    resample(grid, &Affine::of(|p| t.to_scan(p)), t.scale, Kind::Tsdf)
}

/// A complete (unsigned, truncated) DF in the canonical frame of `t` → the scan frame.
pub fn untransform_df(df: &Grid<f32>, t: &HeadingTransform) -> Grid<f32> {
    if let Some(k) = t.quarter_turns() {
        return turn_quarters(df, k);
    }
    resample(
        df,
        &Affine::of(|p| t.to_canonical(p)),
        1.0 / t.scale,
        Kind::Df,
    )
}

/// An affine map of the object frame, `q = m · p + b`, read off a function that is one.
struct Affine {
    m: [[f32; 3]; 3],
    b: [f32; 3],
}

impl Affine {
    fn of(f: impl Fn([f32; 3]) -> [f32; 3]) -> Self {
        let b = f([0.0; 3]);
        let mut m = [[0.0f32; 3]; 3];
        for col in 0..3 {
            let mut e = [0.0f32; 3];
            e[col] = 1.0;
            let q = f(e);
            for row in 0..3 {
                m[row][col] = q[row] - b[row];
            }
        }
        Affine { m, b }
    }

    #[inline]
    fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let m = &self.m;
        [
            m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + self.b[0],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + self.b[1],
            m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + self.b[2],
        ]
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// Partial-scan TSDF: unknown corners left out, unknown when they weigh over ½.
    Tsdf,
    /// Unsigned DF in `[0, 3]`, outside the cube at the truncation.
    Df,
}

/// Edge of the bricks [`resample`] skips whole (voxels).
const BRICK: usize = 8;

/// Per brick of [`BRICK`]³ source voxels, the value all of them hold when they hold one
/// (bit for bit: free space at the truncation, unknown at −∞, a DF far from any surface).
struct UniformBricks {
    counts: [usize; 3],
    bits: Vec<Option<u32>>,
}

impl UniformBricks {
    fn new(grid: &Grid<f32>) -> Self {
        let dims = grid.dims();
        let counts = dims.map(|d| d.div_ceil(BRICK));
        let per_slab = counts[0] * counts[1];
        let mut bits = vec![None; per_slab * counts[2]];
        bits.par_chunks_mut(per_slab)
            .enumerate()
            .for_each(|(bz, slab)| {
                for by in 0..counts[1] {
                    for bx in 0..counts[0] {
                        let first = grid.get(bx * BRICK, by * BRICK, bz * BRICK).to_bits();
                        let same = (bz * BRICK..((bz + 1) * BRICK).min(dims[2])).all(|z| {
                            (by * BRICK..((by + 1) * BRICK).min(dims[1])).all(|y| {
                                (bx * BRICK..((bx + 1) * BRICK).min(dims[0]))
                                    .all(|x| grid.get(x, y, z).to_bits() == first)
                            })
                        });
                        slab[by * counts[0] + bx] = same.then_some(first);
                    }
                }
            });
        UniformBricks { counts, bits }
    }

    /// Whether every source voxel a trilinear sample inside the continuous voxel box
    /// `[lo, hi]` (centres at `i + 0.5`) reads lies in the grid and holds one value.
    fn uniform_over(&self, dims: [usize; 3], lo: [f32; 3], hi: [f32; 3]) -> bool {
        let mut range = [(0usize, 0usize); 3];
        for a in 0..3 {
            // A margin for the rounding of the per-voxel coordinates.
            let first = (lo[a] - 0.5 - 1e-3).floor();
            let last = (hi[a] - 0.5 + 1e-3).floor() + 1.0;
            if !(first >= 0.0 && last < dims[a] as f32) {
                return false;
            }
            range[a] = (first as usize / BRICK, last as usize / BRICK);
        }
        let mut value = None;
        for bz in range[2].0..=range[2].1 {
            for by in range[1].0..=range[1].1 {
                for bx in range[0].0..=range[0].1 {
                    let b = self.bits[(bz * self.counts[1] + by) * self.counts[0] + bx];
                    match (b, value) {
                        (None, _) => return false,
                        (Some(b), None) => value = Some(b),
                        (Some(b), Some(v)) if b != v => return false,
                        _ => {}
                    }
                }
            }
        }
        true
    }
}

/// Resamples a cube grid: output voxel centre `p` (object frame) reads the source at
/// `source(p)`; values are multiplied by `unit` (truncated ones kept at ±truncation).
/// An output brick whose samples all read one uniform source region (free space,
/// unknown, far from the surface: most of a 128³ grid) takes that region's value
/// whole, which is what each of its samples would give.
fn resample(grid: &Grid<f32>, source: &Affine, unit: f32, kind: Kind) -> Grid<f32> {
    let dims = grid.dims();
    let d = dims[0];
    let to_voxel = d as f32 / FRAME_SIZE;
    let plane = dims[0] * dims[1];
    let at = |x: usize, y: usize, z: usize| {
        let p = [
            (x as f32 + 0.5) / to_voxel,
            (y as f32 + 0.5) / to_voxel,
            (z as f32 + 0.5) / to_voxel,
        ];
        source.apply(p).map(|c| c * to_voxel)
    };
    let bricks = UniformBricks::new(grid);
    let mut out = vec![0.0f32; grid.len()];
    out.par_chunks_mut(plane * BRICK)
        .enumerate()
        .for_each(|(bz, slab)| {
            let zs = bz * BRICK..((bz + 1) * BRICK).min(dims[2]);
            for y0 in (0..dims[1]).step_by(BRICK) {
                let ys = y0..(y0 + BRICK).min(dims[1]);
                for x0 in (0..dims[0]).step_by(BRICK) {
                    let xs = x0..(x0 + BRICK).min(dims[0]);
                    // The source box of the brick: an affine map's extremes are at the
                    // images of the brick's corner voxels.
                    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                    for c in 0..8 {
                        let q = at(
                            if c & 1 == 0 { xs.start } else { xs.end - 1 },
                            if c & 2 == 0 { ys.start } else { ys.end - 1 },
                            if c & 4 == 0 { zs.start } else { zs.end - 1 },
                        );
                        for a in 0..3 {
                            lo[a] = lo[a].min(q[a]);
                            hi[a] = hi[a].max(q[a]);
                        }
                    }
                    let whole = bricks
                        .uniform_over(dims, lo, hi)
                        .then(|| sample(grid, at(x0, y0, zs.start), unit, kind));
                    for z in zs.clone() {
                        for y in ys.clone() {
                            let row = &mut slab[(z - zs.start) * plane + y * dims[0]..];
                            for x in xs.clone() {
                                row[x] = match whole {
                                    Some(v) => v,
                                    None => sample(grid, at(x, y, z), unit, kind),
                                };
                            }
                        }
                    }
                }
            }
        });
    Grid::from_vec(dims, out).expect("same dims")
}

/// One trilinear sample at continuous voxel coordinates (centres at `i + 0.5`).
fn sample(grid: &Grid<f32>, v: [f32; 3], unit: f32, kind: Kind) -> f32 {
    let dims = grid.dims();
    let mut i0 = [0isize; 3];
    let mut t = [0f32; 3];
    for a in 0..3 {
        let c = v[a] - 0.5;
        let f = c.floor();
        i0[a] = f as isize;
        t[a] = c - f;
    }
    // Fast path: every corner inside and finite (most voxels).
    if (0..3).all(|a| i0[a] >= 0 && ((i0[a] + 1) as usize) < dims[a]) {
        let (x, y, z) = (i0[0] as usize, i0[1] as usize, i0[2] as usize);
        let v = |dx: usize, dy: usize, dz: usize| *grid.get(x + dx, y + dy, z + dz);
        let c = [
            v(0, 0, 0),
            v(1, 0, 0),
            v(0, 1, 0),
            v(1, 1, 0),
            v(0, 0, 1),
            v(1, 0, 1),
            v(0, 1, 1),
            v(1, 1, 1),
        ];
        if c.iter().all(|v| v.is_finite()) {
            let lx = |a: f32, b: f32| a + (b - a) * t[0];
            let c0 = lx(c[0], c[1]) + (lx(c[2], c[3]) - lx(c[0], c[1])) * t[1];
            let c1 = lx(c[4], c[5]) + (lx(c[6], c[7]) - lx(c[4], c[5])) * t[1];
            let val = c0 + (c1 - c0) * t[2];
            return match kind {
                Kind::Tsdf => scale_truncated(val, unit),
                Kind::Df => scale_truncated(val.clamp(0.0, TRUNCATION), unit).max(0.0),
            };
        }
    }
    let mut acc = 0.0f32;
    let mut weight = 0.0f32;
    for corner in 0..8 {
        let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let mut w = 1.0f32;
        let mut idx = [0isize; 3];
        for a in 0..3 {
            idx[a] = i0[a] + o[a] as isize;
            w *= if o[a] == 1 { t[a] } else { 1.0 - t[a] };
        }
        if w == 0.0 {
            continue;
        }
        let inside = (0..3).all(|a| idx[a] >= 0 && (idx[a] as usize) < dims[a]);
        let value = if inside {
            Some(*grid.get(idx[0] as usize, idx[1] as usize, idx[2] as usize))
        } else {
            None
        };
        match (kind, value) {
            (Kind::Tsdf, Some(val)) if val.is_finite() => {
                acc += w * val;
                weight += w;
            }
            (Kind::Tsdf, _) => {}
            (Kind::Df, Some(val)) => {
                acc += w * val.clamp(0.0, TRUNCATION);
                weight += w;
            }
            (Kind::Df, None) => {
                acc += w * TRUNCATION;
                weight += w;
            }
        }
    }
    match kind {
        Kind::Tsdf => {
            if weight < 0.5 {
                return UNKNOWN;
            }
            let val = acc / weight;
            scale_truncated(val, unit)
        }
        Kind::Df => scale_truncated(acc / weight.max(1e-12), unit).max(0.0),
    }
}

/// `value · unit`, clamped to ±truncation; values at the truncation stay there.
fn scale_truncated(value: f32, unit: f32) -> f32 {
    if value.abs() >= TRUNCATION - 1e-4 {
        return value.clamp(-TRUNCATION, TRUNCATION);
    }
    (value * unit).clamp(-TRUNCATION, TRUNCATION)
}

/// The heading stage's first half: with [`HeadingMode::Estimate`], the estimated
/// transform, the scan turned into its canonical frame and the classifier's answer
/// there; `None` with [`HeadingMode::Canonical`].
pub fn canonicalize(
    models: HeadingModels<'_>,
    scan: &PartialScan,
    mode: HeadingMode,
    search: &HeadingSearch,
) -> Result<Option<Canonical>, HeadingError> {
    match mode {
        HeadingMode::Canonical => Ok(None),
        HeadingMode::Estimate => {
            let e = estimate_heading(models, scan, search)?;
            let transform = e.transform();
            Ok(Some(Canonical {
                scan: scan_to_canonical(scan, &transform)?,
                transform,
                probabilities: e.probabilities,
            }))
        }
    }
}

/// A scan in the canonical frame of `t`: the TSDF and every fine observation turned.
pub fn scan_to_canonical(
    scan: &PartialScan,
    t: &HeadingTransform,
) -> Result<PartialScan, HeadingError> {
    t.check()?;
    let mut out = PartialScan::new(transform_tsdf(scan.sdf(), t), None)?;
    for dim in crate::conventions::LEVELS[1..].iter().copied() {
        if let Some(g) = scan.observation(dim) {
            out = out.with_observation(transform_tsdf(g, t))?;
        }
    }
    Ok(out)
}

/// Turns a completion made in the canonical frame of `t` (from [`scan_to_canonical`],
/// so its meshes are in the object frame) back into the frame of `original`: DFs
/// resampled, then held to the original observation at their own level (the 32³ one by
/// [`compose_prediction`], the final one by the observation contract with
/// `observed_tolerance`, as the synthesis holds it: the scan's own surface where it saw
/// one, no surface in space it saw empty), and the neighbours' meshes turned exactly
/// and mapped into the scan's world frame when it has one. Returns the final DF in the
/// scan's frame and the original observation at its level: the answer's own meshes are
/// made from them (a mesh made in the canonical frame and turned back carries the
/// resampling error of the turned scan: measured on a turned sofa at 128³, fidelity
/// 0.878 against 0.973 and 0.8% of the surface in observed free space against 0, the
/// test `the_heading_stage_keeps_what_a_turned_scan_saw`).
pub fn restore(
    answer: TurnedAnswer<'_>,
    original: &PartialScan,
    t: &HeadingTransform,
    observed_tolerance: f32,
) -> Result<(Grid<f32>, ObservedLevel), HeadingError> {
    t.check()?;
    let frame = original.frame().copied();
    let to_world = |p: [f32; 3]| {
        let q = t.to_scan(p);
        match &frame {
            Some(f) => f.to_world(q),
            None => q,
        }
    };
    let coarse = untransform_df(answer.coarse_df, t);
    *answer.coarse_df = compose_prediction(original.sdf(), &coarse)?;
    let exact = t.quarter_turns().zip(answer.observed);
    let (df, observed) = match exact {
        Some((k, o)) if answer.resolution > COARSE_DIM && o.dim() == answer.resolution => {
            // The synthesis held the canonical DF to the canonical observation, which is
            // the original's turned exactly: turning both back keeps that hold.
            // (Canonical → scan turns by R_y(yaw): `k` quarter turns, as untransform_df.)
            (untransform_df(answer.df, t), turn_observed_quarters(o, k))
        }
        _ => {
            let observed = observed_level(original, answer.resolution)?;
            let df = if answer.resolution > COARSE_DIM {
                let mut df = untransform_df(answer.df, t);
                observed.constrain_all(df.data_mut(), observed_tolerance);
                df
            } else {
                answer.coarse_df.clone()
            };
            (df, observed)
        }
    };
    for m in answer.neighbour_meshes {
        map_mesh(m, t.yaw, to_world);
    }
    Ok((df, observed))
}

#[cfg(test)]
mod tests;
