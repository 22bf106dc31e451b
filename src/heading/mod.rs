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
//! [`estimate_heading`] searches the yaw: every bin of [`HeadingSearch::bins`], then a
//! refinement around the best one (half and quarter bin steps). A candidate is scored
//! by turning the TSDF into its canonical frame ([`transform_tsdf`]) and running the
//! committed classifier: the score is its top class probability
//! ([`HeadingScore::Classifier`]); optionally the best [`HeadingSearch::epn_top`]
//! bins are re-ranked by the agreement of the EPN's raw output with the observed
//! voxels ([`HeadingScore::Epn`]).
//!
//! # Resampling and faithfulness
//!
//! Grids are turned by trilinear resampling. A TSDF keeps its conventions: only finite
//! corners are interpolated (their weights renormalised), a voxel whose finite corners
//! weigh less than one half stays unknown (−∞), and distances are scaled by `scale`
//! (truncated values stay at the truncation). The completed DFs are turned back the
//! same way (outside the source cube reads as the truncation), then held to the original
//! scan's observation at their own level, as in the canonical frame: the 32³ DF takes
//! the observed distances back ([`crate::model::compose_prediction`]); the final DF is
//! constrained by the observation contract ([`crate::observation::ObservedLevel`], the
//! synthesis' tolerance), from the scan's own observation at that level when it has one,
//! else its 32³ TSDF resampled. The final mesh is made again from that DF in the scan's
//! frame, so what the scan saw is in it where the scan saw it (a mesh turned back from
//! the canonical frame would carry the resampling error of the turned scan: fidelity
//! 0.935 and 1.9% of the surface in observed free space on the real validation split at
//! random yaw, before this). The coarse and neighbour meshes are turned back exactly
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
//! estimate helps (0.792 without), 16 bins beat 8 (0.812) and equal 24. Because the
//! stage costs accuracy at the canonical heading (and ~20 classifier runs plus the
//! 128³ turn back), [`HeadingMode::Canonical`] stays the default; callers whose scans
//! come at any heading turn it on (`Completer::with_heading` in `crate::pipeline`, `--heading estimate`).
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

use crate::conventions::{COARSE_DIM, FRAME_SIZE, TRUNCATION, UNKNOWN, is_known};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::model::{ClassifierModel, EpnModel, ModelError, compose_prediction};
use crate::observation::{ObservationError, PartialScan, observed_level};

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

/// The parts of a completion that [`restore`] turns back into the scan's frame (the
/// pipeline's `Completion` lends them; this stage does not know that type).
pub struct TurnedAnswer<'a> {
    /// Resolution of `df` (32, 64 or 128).
    pub resolution: usize,
    /// The final DF at `resolution`.
    pub df: &'a mut Grid<f32>,
    /// The EPN's 32³ DF.
    pub coarse_df: &'a mut Grid<f32>,
    /// The neighbours' meshes, when asked for. (The answer's own meshes are made
    /// after the turn, from the turned DFs and the original scan: see the pipeline.)
    pub neighbour_meshes: Vec<&'a mut Mesh>,
}

/// Whether a completion estimates the object's heading first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeadingMode {
    /// The scan is at the canonical heading (front towards +z): no heading stage.
    #[default]
    Canonical,
    /// Estimate the yaw ([`estimate_heading`]), complete in the canonical frame and
    /// turn the answer back into the scan's frame.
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

/// How a candidate heading is scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingScore {
    /// The classifier's top probability on the turned scan (one classifier run).
    Classifier,
    /// The negated mean |EPN raw output − observation| (in `ln(df + 1)`) over the
    /// observed voxels within the band (one classifier and one EPN run).
    Epn,
}

/// The search of [`estimate_heading`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingSearch {
    /// Yaw bins over the full turn (at least 1; 1 = no search).
    pub bins: usize,
    /// Refinement steps around the best bin (each halves the step: ±bin/2, ±bin/4, …).
    pub refine: usize,
    /// Bins re-ranked by the EPN score (0: the classifier alone decides).
    pub epn_top: usize,
    /// Estimate the box scale ([`HeadingTransform::scale`]); off: scale 1.
    pub scale: bool,
}

impl Default for HeadingSearch {
    fn default() -> Self {
        HeadingSearch {
            bins: 16,
            refine: 2,
            epn_top: 0,
            scale: true,
        }
    }
}

impl HeadingSearch {
    /// Checks the search; the message names the field.
    pub fn validate(&self) -> Result<(), HeadingError> {
        if self.bins == 0 || self.bins > 360 {
            return Err(HeadingError::InvalidInput(format!(
                "heading.bins: must be between 1 and 360, got {}",
                self.bins
            )));
        }
        if self.refine > 8 {
            return Err(HeadingError::InvalidInput(format!(
                "heading.refine: must be at most 8, got {}",
                self.refine
            )));
        }
        if self.epn_top > self.bins {
            return Err(HeadingError::InvalidInput(format!(
                "heading.epn_top: must be at most bins ({}), got {}",
                self.bins, self.epn_top
            )));
        }
        Ok(())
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
    resample(grid, &Affine::of(|p| t.to_canonical(p)), 1.0, Kind::Tsdf)
}

/// A TSDF in the scan frame → the canonical frame of `t` (same dims; distances in the
/// grid's voxels, scaled).
pub fn transform_tsdf(grid: &Grid<f32>, t: &HeadingTransform) -> Grid<f32> {
    if t.is_identity() {
        return grid.clone();
    }
    resample(grid, &Affine::of(|p| t.to_scan(p)), t.scale, Kind::Tsdf)
}

/// A complete (unsigned, truncated) DF in the canonical frame of `t` → the scan frame.
pub fn untransform_df(df: &Grid<f32>, t: &HeadingTransform) -> Grid<f32> {
    if t.is_identity() {
        return df.clone();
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
    Tsdf,
    Df,
}

/// Resamples a cube grid: output voxel centre `p` (object frame) reads the source at
/// `source(p)`; values are multiplied by `unit` (truncated ones kept at ±truncation).
fn resample(grid: &Grid<f32>, source: &Affine, unit: f32, kind: Kind) -> Grid<f32> {
    let dims = grid.dims();
    let d = dims[0];
    let to_voxel = d as f32 / FRAME_SIZE;
    let plane = dims[0] * dims[1];
    let mut out = vec![0.0f32; grid.len()];
    out.par_chunks_mut(plane).enumerate().for_each(|(z, slab)| {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let p = [
                    (x as f32 + 0.5) / to_voxel,
                    (y as f32 + 0.5) / to_voxel,
                    (z as f32 + 0.5) / to_voxel,
                ];
                let q = source.apply(p);
                let v = [q[0] * to_voxel, q[1] * to_voxel, q[2] * to_voxel];
                slab[y * dims[0] + x] = sample(grid, v, unit, kind);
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

/// The result of [`estimate_heading`].
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingEstimate {
    /// The estimated yaw (radians, `[0, 2π)`).
    pub yaw: f32,
    /// The estimated box scale ([`HeadingTransform::scale`]).
    pub scale: f32,
    /// The winning candidate's score (higher is better).
    pub score: f32,
    /// Every candidate scored: `(yaw, score)`, in the order tried (bins, then the
    /// refinement). Classifier scores for the bins, EPN scores where re-ranked.
    pub candidates: Vec<(f32, f32)>,
}

impl HeadingEstimate {
    /// The transform into the canonical frame.
    pub fn transform(&self) -> HeadingTransform {
        HeadingTransform {
            yaw: self.yaw,
            scale: self.scale,
        }
    }
}

/// Observed surface points of a 32³ TSDF (voxel centres with `|sdf| < 1`, known), in
/// the object frame.
fn surface_points(sdf: &Grid<f32>) -> Vec<[f32; 3]> {
    let [dx, dy, dz] = sdf.dims();
    let unit = FRAME_SIZE / dx as f32;
    let mut pts = Vec::new();
    for z in 0..dz {
        for y in 0..dy {
            for x in 0..dx {
                let v = *sdf.get(x, y, z);
                if is_known(v) && v.abs() < 1.0 {
                    pts.push([
                        (x as f32 + 0.5) * unit,
                        (y as f32 + 0.5) * unit,
                        (z as f32 + 0.5) * unit,
                    ]);
                }
            }
        }
    }
    pts
}

fn largest_side(pts: impl Iterator<Item = [f32; 3]>) -> Option<f32> {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut any = false;
    for p in pts {
        any = true;
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    any.then(|| (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f32::max))
}

/// The box scale of a candidate yaw (see the module docs).
fn scale_for(points: &[[f32; 3]], yaw: f32) -> f32 {
    let scan = largest_side(points.iter().copied());
    let canon = largest_side(points.iter().map(|&p| yaw_point(p, -yaw)));
    match (scan, canon) {
        (Some(s), Some(c)) if s > 1.0 && c > 1.0 => {
            (s / c).clamp(std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::SQRT_2)
        }
        _ => 1.0,
    }
}

/// Estimates the heading of a partial 32³ scan by a search over yaws scored by the
/// given models (see the module docs). Fails when the search is invalid or a model
/// fails.
pub fn estimate_heading(
    models: HeadingModels<'_>,
    scan: &PartialScan,
    search: &HeadingSearch,
) -> Result<HeadingEstimate, HeadingError> {
    search.validate()?;
    let sdf = scan.sdf();
    let points = if search.scale {
        surface_points(sdf)
    } else {
        Vec::new()
    };
    let transform_of = |yaw: f32| HeadingTransform {
        yaw: yaw.rem_euclid(std::f32::consts::TAU),
        scale: if search.scale {
            scale_for(&points, yaw)
        } else {
            1.0
        },
    };
    let turned = |yaw: f32| transform_tsdf(sdf, &transform_of(yaw));
    let classifier_score = |yaw: f32| -> Result<f32, HeadingError> {
        let (probs, _) = models.classifier.classify(&turned(yaw), false)?;
        Ok(probs.iter().copied().fold(0.0, f32::max))
    };
    let epn_score = |yaw: f32| -> Result<f32, HeadingError> {
        let g = turned(yaw);
        let (probs, _) = models.classifier.classify(&g, false)?;
        // An EPN without a class input ignores the probabilities.
        let raw = models.epn.predict(&g, &probs)?;
        Ok(-observation_disagreement(&g, &raw))
    };
    let step = std::f32::consts::TAU / search.bins as f32;
    let mut candidates = Vec::with_capacity(search.bins + 2 * search.refine);
    let mut scored: Vec<(f32, f32)> = Vec::with_capacity(search.bins);
    for b in 0..search.bins {
        let yaw = b as f32 * step;
        let s = classifier_score(yaw)?;
        candidates.push((yaw, s));
        scored.push((yaw, s));
    }
    let use_epn = search.epn_top > 0;
    let score: &dyn Fn(f32) -> Result<f32, HeadingError> = if use_epn {
        &epn_score
    } else {
        &classifier_score
    };
    if use_epn {
        scored.sort_by(|a, b| b.1.total_cmp(&a.1));
        scored.truncate(search.epn_top);
        for c in &mut scored {
            c.1 = epn_score(c.0)?;
            candidates.push(*c);
        }
    }
    let mut best = *scored
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one bin");
    let mut delta = step / 2.0;
    for _ in 0..search.refine {
        let centre = best.0;
        for yaw in [centre - delta, centre + delta] {
            let s = score(yaw)?;
            candidates.push((yaw.rem_euclid(std::f32::consts::TAU), s));
            if s > best.1 {
                best = (yaw, s);
            }
        }
        delta /= 2.0;
    }
    let t = transform_of(best.0);
    Ok(HeadingEstimate {
        yaw: t.yaw,
        scale: t.scale,
        score: best.1,
        candidates,
    })
}

/// Mean |raw − observed| in `ln(df + 1)` over the known voxels where either is inside
/// the evaluation band (the EPN's agreement with the observation).
fn observation_disagreement(sdf: &Grid<f32>, raw: &Grid<f32>) -> f32 {
    let band = crate::conventions::EVAL_BAND;
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for (&s, &p) in sdf.data().iter().zip(raw.data()) {
        if !is_known(s) {
            continue;
        }
        let o = crate::conventions::input_distance(s);
        if o < band || p < band {
            sum +=
                (crate::conventions::df_to_log(o) - crate::conventions::df_to_log(p)).abs() as f64;
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    (sum / n as f64) as f32
}

/// The heading stage's first half: with [`HeadingMode::Estimate`], the estimated
/// transform and the scan turned into its canonical frame; `None` with
/// [`HeadingMode::Canonical`].
pub fn canonicalize(
    models: HeadingModels<'_>,
    scan: &PartialScan,
    mode: HeadingMode,
    search: &HeadingSearch,
) -> Result<Option<(PartialScan, HeadingTransform)>, HeadingError> {
    match mode {
        HeadingMode::Canonical => Ok(None),
        HeadingMode::Estimate => {
            let t = estimate_heading(models, scan, search)?.transform();
            Ok(Some((scan_to_canonical(scan, &t)?, t)))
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

/// Turns a completion made in the canonical frame of `t` (from
/// [`scan_to_canonical`], so its meshes are in the object frame) back into the frame
/// of `original`: DFs resampled, then held to the original observation at their own
/// level (the 32³ one by [`compose_prediction`], the final one by the observation
/// contract with `observed_tolerance`, as the synthesis holds it: the scan's own
/// surface where it saw one, no surface in space it saw empty), and the neighbours'
/// meshes turned exactly and mapped into the scan's world frame when it has one. The
/// answer's own meshes are made afterwards from these DFs and the original scan (so
/// they keep what the scan saw in the scan's frame, where a canonical mesh would carry
/// the resampling error of the turned scan).
pub fn restore(
    answer: TurnedAnswer<'_>,
    original: &PartialScan,
    t: &HeadingTransform,
    observed_tolerance: f32,
) -> Result<(), HeadingError> {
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
    let df = if answer.resolution > COARSE_DIM {
        let mut df = untransform_df(answer.df, t);
        let observed = observed_level(original, answer.resolution)?;
        observed.constrain_all(df.data_mut(), observed_tolerance);
        df
    } else {
        answer.coarse_df.clone()
    };
    *answer.df = df;
    for m in answer.neighbour_meshes {
        map_mesh(m, t.yaw, to_world);
    }
    Ok(())
}

#[cfg(test)]
mod tests;
