//! Multi-resolution shape synthesis (paper §7, `DESIGN.md` §5): the coarse 32³ DF the
//! 3D-EPN predicts is refined to 64³ and then 128³ by copying distances from the
//! retrieved database shapes (their [`Pyramid`]s).
//!
//! # Algorithm (one level, `dim` = 64 or 128)
//!
//! 1. Initialise the level by upsampling the previous estimate (`dim / 2`) trilinearly
//!    (distances doubled into this level's voxel units, clamped at [`TRUNCATION`]).
//! 2. The voxels to synthesize are those near the surface: their
//!    `(2·patch_radius + 1)³` neighbourhood holds a value below
//!    [`SynthesisOptions::band`] and one at or above [`ISO_LEVEL`] (with `band =
//!    ISO_LEVEL`, the paper's "the neighbourhood touches the isosurface").
//! 3. The feature of a voxel is its 5³ patch at this level plus the 3³ patch around its
//!    parent at the level below (weighted by [`SynthesisOptions::coarse_weight`]). The
//!    same features are computed for the near-surface voxels of every neighbour, and a
//!    PCA fitted on a sample of them projects all features to
//!    [`SynthesisOptions::pca_dims`] dimensions.
//! 4. The shapes are aligned (one object frame), so the match of a voxel is searched in
//!    a window of [`LevelOptions::window_radius`] voxels around the same position in
//!    each neighbour, minimising `‖feature distance‖² + position_weight · ‖offset‖²`.
//!    Where a neighbour has no surface at the voxel's position, its "empty" patch is a
//!    candidate too, so spurious surface can be removed.
//! 5. The voxel takes the matched neighbour voxel's distance at this level — or, with
//!    [`LevelOptions::vote_radius`] > 0, the mean of the values the matches of the
//!    voxels around it propose for it (each match copies a whole patch; overlapping
//!    patches vote).
//! 6. Steps 2–5 repeat [`LevelOptions::iterations`] times.
//!
//! With [`SynthesisOptions::blurred_passes`] = n, the first n passes compare the query's
//! (upsampled, hence smooth) patches with the neighbours' *upsampled coarse* levels
//! rather than with their sharp fine levels, and copies the sharp fine value of the
//! match (an image analogy: like is compared with like); the passes after them compare the
//! synthesized level with the neighbours' fine levels.
//!
//! Every output value is a copy or a mean of neighbour distances or of the upsampled
//! estimate, so it stays in `[0, TRUNCATION]`. The result does not depend on the number
//! of threads: every voxel is computed independently and reductions run in a fixed
//! order.

mod grids;
mod pca;
#[cfg(test)]
mod tests;

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::conventions::{ISO_LEVEL, TRUNCATION, linear_index, unlinear_index};
use crate::grid::{Grid, Pyramid};
use grids::{Padded, flagged, near_surface, upsample2};
use pca::Pca;

/// The levels [`synthesize_level`] produces.
pub const SYNTHESIS_LEVELS: [usize; 2] = [64, 128];
/// Largest number of PCA dimensions.
pub const MAX_PCA_DIMS: usize = 32;
/// Largest number of neighbour shapes.
pub const MAX_NEIGHBOURS: usize = 64;
/// Largest number of matches kept per voxel.
pub const MAX_MATCHES: usize = 16;
/// Query voxels projected and searched per parallel task.
const BLOCK: usize = 512;

/// Options of one synthesis level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LevelOptions {
    /// Synthesis passes (0: the level is the upsampled previous estimate).
    pub iterations: usize,
    /// Radius of the patch at this level (2: a 5³ patch). Also the radius of the
    /// near-surface test.
    pub patch_radius: usize,
    /// Step between the patch samples (1: every voxel of the patch; 2: every other voxel,
    /// a cheaper feature over the same extent).
    pub patch_stride: usize,
    /// Radius of the patch at the level below (1: a 3³ patch).
    pub coarse_radius: usize,
    /// Radius (Chebyshev, voxels of this level) of the search window around the same
    /// position in each neighbour.
    pub window_radius: usize,
    /// 0: a voxel takes its own match's value. r > 0: the mean of the values proposed by
    /// the matches of the synthesized voxels within `r` (each match copies its patch).
    pub vote_radius: usize,
    /// Matches kept per voxel (1: the best, as in the paper); their values are
    /// averaged, which hedges where the candidates disagree.
    pub matches: usize,
    /// Keep `matches` per neighbour (and average them all) instead of `matches` over
    /// all neighbours.
    pub per_neighbour: bool,
    /// Also synthesize the voxels near the surface of any neighbour (at the same
    /// position), not only those near the current estimate's surface.
    pub neighbour_band: bool,
    /// How the proposals for a voxel are combined.
    pub combine: Combine,
    /// Weight of the voxel's current value among its proposals (each weighs 1).
    pub self_weight: f32,
}

/// How the values proposed for a voxel are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Combine {
    /// The (weighted) mean.
    Mean,
    /// The (weighted) median: the ℓ1-optimal choice.
    Median,
}

impl Default for LevelOptions {
    fn default() -> Self {
        LevelOptions {
            iterations: 2,
            patch_radius: 2,
            patch_stride: 1,
            coarse_radius: 1,
            window_radius: 2,
            vote_radius: 0,
            matches: 1,
            per_neighbour: false,
            neighbour_band: false,
            combine: Combine::Mean,
            self_weight: 0.0,
        }
    }
}

impl LevelOptions {
    fn validate(&self, dim: usize) -> Result<(), SynthesisError> {
        let bad = |m: String| Err(SynthesisError::InvalidOptions(format!("level {dim}: {m}")));
        if self.iterations > 16 {
            return bad(format!("iterations must be at most 16, got {}", self.iterations));
        }
        if self.patch_radius == 0 || self.patch_radius > 4 {
            return bad(format!("patch_radius must be 1..=4, got {}", self.patch_radius));
        }
        if self.patch_stride == 0 || self.patch_stride > self.patch_radius {
            return bad(format!(
                "patch_stride must be 1..=patch_radius, got {}",
                self.patch_stride
            ));
        }
        if self.coarse_radius > 3 {
            return bad(format!("coarse_radius must be at most 3, got {}", self.coarse_radius));
        }
        if self.window_radius > 8 {
            return bad(format!("window_radius must be at most 8, got {}", self.window_radius));
        }
        if self.vote_radius > 2 {
            return bad(format!("vote_radius must be at most 2, got {}", self.vote_radius));
        }
        if !(self.self_weight.is_finite() && self.self_weight >= 0.0) {
            return bad(format!("self_weight must be finite and >= 0, got {}", self.self_weight));
        }
        if self.matches == 0 || self.matches > MAX_MATCHES {
            return bad(format!("matches must be 1..={MAX_MATCHES}, got {}", self.matches));
        }
        Ok(())
    }
}

/// Options of the synthesis. `Default` is the configuration measured best on the
/// validation harness (`cargo bench --bench synthesis`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthesisOptions {
    /// The 32³ → 64³ level.
    pub level64: LevelOptions,
    /// The 64³ → 128³ level.
    pub level128: LevelOptions,
    /// Dimensions kept by the PCA (1..=[`MAX_PCA_DIMS`]).
    pub pca_dims: usize,
    /// Neighbour features the PCA is fitted on (evenly spaced over all near-surface
    /// neighbour voxels).
    pub pca_samples: usize,
    /// Weight of the coarse patch's values in the feature.
    pub coarse_weight: f32,
    /// Weight of the squared offset (voxels of the level) added to the squared feature
    /// distance of a candidate.
    pub position_weight: f32,
    /// Near-surface test: a voxel is synthesized when its neighbourhood holds a value
    /// below `band` and one at or above [`ISO_LEVEL`]. `band = ISO_LEVEL` is the paper's
    /// test; larger values widen the band outwards.
    pub band: f32,
    /// Passes (from the first) that compare the query with the neighbours' upsampled
    /// coarse levels instead of their fine levels (see the module docs).
    pub blurred_passes: usize,
    /// Keep every synthesized value consistent with the previous (coarser) estimate:
    /// a DF is 1-Lipschitz, so a fine voxel at distance δ (fine voxels) from a coarse
    /// voxel centre of distance d_c lies within `2·d_c ± δ`; values are clamped to the
    /// tightest such bounds over the 8 nearest coarse voxels, widened by this slack.
    /// `None` leaves values unconstrained.
    pub consistency_slack: Option<f32>,
    /// Worker threads; 0 runs in the caller's rayon pool.
    pub threads: usize,
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        SynthesisOptions {
            level64: LevelOptions::default(),
            level128: LevelOptions {
                iterations: 1,
                ..LevelOptions::default()
            },
            pca_dims: 12,
            pca_samples: 2048,
            coarse_weight: 1.0,
            position_weight: 0.5,
            band: ISO_LEVEL,
            blurred_passes: 0,
            consistency_slack: None,
            threads: 0,
        }
    }
}

impl SynthesisOptions {
    /// The options of level `dim` (64 or 128).
    pub fn level(&self, dim: usize) -> Option<&LevelOptions> {
        match dim {
            64 => Some(&self.level64),
            128 => Some(&self.level128),
            _ => None,
        }
    }

    /// Checks every option.
    pub fn validate(&self) -> Result<(), SynthesisError> {
        self.level64.validate(64)?;
        self.level128.validate(128)?;
        let bad = |m: String| Err(SynthesisError::InvalidOptions(m));
        if self.pca_dims == 0 || self.pca_dims > MAX_PCA_DIMS {
            return bad(format!(
                "pca_dims must be 1..={MAX_PCA_DIMS}, got {}",
                self.pca_dims
            ));
        }
        if self.pca_samples < 2 * self.pca_dims.max(16) {
            return bad(format!(
                "pca_samples must be at least {}, got {}",
                2 * self.pca_dims.max(16),
                self.pca_samples
            ));
        }
        if !(self.coarse_weight.is_finite() && self.coarse_weight >= 0.0) {
            return bad(format!("coarse_weight must be finite and >= 0, got {}", self.coarse_weight));
        }
        if !(self.position_weight.is_finite() && self.position_weight >= 0.0) {
            return bad(format!(
                "position_weight must be finite and >= 0, got {}",
                self.position_weight
            ));
        }
        if !(self.band.is_finite() && self.band > 0.0 && self.band <= TRUNCATION) {
            return bad(format!("band must be in (0, {TRUNCATION}], got {}", self.band));
        }
        if let Some(sl) = self.consistency_slack
            && !(sl.is_finite() && sl >= 0.0)
        {
            return bad(format!("consistency_slack must be finite and >= 0, got {sl}"));
        }
        if self.threads > 256 {
            return bad(format!("threads must be at most 256, got {}", self.threads));
        }
        Ok(())
    }
}

/// What one level did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelStats {
    /// Voxels per side of the level.
    pub dim: usize,
    /// Voxels synthesized in the last pass (near the surface).
    pub active_voxels: usize,
    /// Voxels whose final value differs from the upsampled initialisation.
    pub changed_voxels: usize,
    /// Passes run (fewer than asked when a pass changed nothing).
    pub iterations: usize,
    /// Wall time of the level, milliseconds.
    pub millis: f64,
}

/// The synthesized levels.
#[derive(Debug, Clone)]
pub struct Synthesis {
    /// The DF at 64³ (64³ voxel units).
    pub df64: Grid<f32>,
    /// The DF at 128³ (128³ voxel units): the one to mesh.
    pub df128: Grid<f32>,
    /// Per level, coarse to fine.
    pub stats: Vec<LevelStats>,
}

/// Why a synthesis could not run.
#[derive(thiserror::Error, Debug)]
pub enum SynthesisError {
    /// The requested level is not 64 or 128.
    #[error("synthesis level must be 64 or 128, got {0}")]
    Level(usize),
    /// The previous estimate does not have half the level's resolution.
    #[error("the previous estimate has dims {got:?}, expected {expected}³")]
    PreviousDims {
        /// Dims of the grid passed.
        got: [usize; 3],
        /// Voxels per side expected.
        expected: usize,
    },
    /// No neighbour shapes were given.
    #[error("synthesis needs at least one neighbour shape")]
    NoNeighbours,
    /// More than [`MAX_NEIGHBOURS`] neighbours.
    #[error("synthesis takes at most {MAX_NEIGHBOURS} neighbour shapes, got {0}")]
    TooManyNeighbours(usize),
    /// The previous estimate holds a NaN or a negative distance.
    #[error("the previous estimate has an invalid distance {value} at voxel {index}")]
    InvalidDistance {
        /// Linear index of the voxel.
        index: usize,
        /// The value.
        value: f32,
    },
    /// An option is out of range.
    #[error("invalid synthesis options: {0}")]
    InvalidOptions(String),
    /// The worker pool could not be built.
    #[error("cannot build the synthesis thread pool: {0}")]
    ThreadPool(String),
}

/// Synthesizes one level: `previous` is the current estimate at `dim / 2` (the EPN
/// output for 64, the synthesized 64³ for 128; distances above the truncation are
/// clamped), `neighbours` give their pyramids; returns the DF at `dim` (64 or 128) and
/// what the level did.
pub fn synthesize_level(
    previous: &Grid<f32>,
    neighbours: &[&Pyramid],
    dim: usize,
    opts: &SynthesisOptions,
) -> Result<(Grid<f32>, LevelStats), SynthesisError> {
    opts.validate()?;
    let level = opts.level(dim).ok_or(SynthesisError::Level(dim))?;
    let coarse = dim / 2;
    if previous.dims() != [coarse; 3] {
        return Err(SynthesisError::PreviousDims {
            got: previous.dims(),
            expected: coarse,
        });
    }
    check_neighbours(neighbours)?;
    if let Some((index, &value)) = previous
        .data()
        .iter()
        .enumerate()
        .find(|(_, v)| !(**v >= 0.0))
    {
        return Err(SynthesisError::InvalidDistance { index, value });
    }
    in_pool(opts.threads, || {
        run_level(previous, neighbours, dim, level, opts)
    })
}

/// Both levels: 32³ → 64³ → 128³ from the coarse prediction `coarse32` (32³).
pub fn synthesize(
    coarse32: &Grid<f32>,
    neighbours: &[&Pyramid],
    opts: &SynthesisOptions,
) -> Result<Synthesis, SynthesisError> {
    let (df64, s64) = synthesize_level(coarse32, neighbours, 64, opts)?;
    let (df128, s128) = synthesize_level(&df64, neighbours, 128, opts)?;
    Ok(Synthesis {
        df64,
        df128,
        stats: vec![s64, s128],
    })
}

fn check_neighbours(neighbours: &[&Pyramid]) -> Result<(), SynthesisError> {
    if neighbours.is_empty() {
        return Err(SynthesisError::NoNeighbours);
    }
    if neighbours.len() > MAX_NEIGHBOURS {
        return Err(SynthesisError::TooManyNeighbours(neighbours.len()));
    }
    Ok(())
}

fn in_pool<R: Send>(
    threads: usize,
    f: impl FnOnce() -> Result<R, SynthesisError> + Send,
) -> Result<R, SynthesisError> {
    if threads == 0 {
        return f();
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SynthesisError::ThreadPool(e.to_string()))?
        .install(f)
}

/// Where the values of a feature come from, relative to the voxel (fine) and to its
/// parent (coarse), as offsets into padded grids.
struct Layout {
    fine: Vec<isize>,
    coarse: Vec<isize>,
    coarse_weight: f32,
    pad_fine: usize,
}

impl Layout {
    fn new(level: &LevelOptions, coarse_weight: f32, fine_side: usize, coarse_side: usize) -> Self {
        let rel = |side: usize, d: [isize; 3]| (d[2] * side as isize + d[1]) * side as isize + d[0];
        let r = level.patch_radius as isize;
        let steps: Vec<isize> = (-r..=r).step_by(level.patch_stride).collect();
        let mut fine = Vec::new();
        for &dz in &steps {
            for &dy in &steps {
                for &dx in &steps {
                    fine.push(rel(fine_side, [dx, dy, dz]));
                }
            }
        }
        let rc = level.coarse_radius as isize;
        let mut coarse = Vec::new();
        if coarse_weight > 0.0 {
            for dz in -rc..=rc {
                for dy in -rc..=rc {
                    for dx in -rc..=rc {
                        coarse.push(rel(coarse_side, [dx, dy, dz]));
                    }
                }
            }
        }
        Layout {
            fine,
            coarse,
            coarse_weight,
            pad_fine: level.patch_radius,
        }
    }

    fn len(&self) -> usize {
        self.fine.len() + self.coarse.len()
    }

    /// The feature of fine voxel `v` (coordinates) into `out`.
    #[inline]
    fn gather(&self, fine: &Padded, coarse: &Padded, v: [usize; 3], out: &mut [f32]) {
        let bf = fine.at(v[0], v[1], v[2]) as isize;
        let bc = coarse.at(v[0] / 2, v[1] / 2, v[2] / 2) as isize;
        let (f, c) = (fine.data(), coarse.data());
        let (of, oc) = out.split_at_mut(self.fine.len());
        for (o, &off) in of.iter_mut().zip(&self.fine) {
            *o = f[(bf + off) as usize];
        }
        for (o, &off) in oc.iter_mut().zip(&self.coarse) {
            *o = self.coarse_weight * c[(bc + off) as usize];
        }
    }
}

/// The candidates of one neighbour at one level.
struct NeighbourCandidates<'a> {
    /// The neighbour's DF at this level: the values copied.
    values: &'a [f32],
    /// Whether each voxel is near the surface (has a feature).
    near: Vec<bool>,
    /// Padded by the window radius: 0, or 1 + the index of the voxel's feature.
    index: Vec<u32>,
    /// Projected features, `stride` values each.
    feats: Vec<f32>,
}

/// All neighbours' candidates at one level, with their PCA.
struct CandidateSet<'a> {
    pca: Pca,
    neighbours: Vec<NeighbourCandidates<'a>>,
    /// The projection of a patch far from any surface.
    empty: Vec<f32>,
}

/// One search window: offsets sorted by their position penalty.
struct Window {
    /// Offset in the padded index grid.
    padded: Vec<isize>,
    /// Offset in the unpadded grid.
    linear: Vec<isize>,
    /// `position_weight · ‖offset‖²`.
    penalty: Vec<f32>,
    pad: usize,
    side: usize,
}

impl Window {
    fn new(dim: usize, radius: usize, weight: f32) -> Self {
        let side = dim + 2 * radius;
        let r = radius as isize;
        let mut all = Vec::new();
        for dz in -r..=r {
            for dy in -r..=r {
                for dx in -r..=r {
                    let pen = weight * (dx * dx + dy * dy + dz * dz) as f32;
                    all.push((pen, [dx, dy, dz]));
                }
            }
        }
        // Stable: ties keep the z-y-x order.
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let s = side as isize;
        let d = dim as isize;
        Window {
            padded: all.iter().map(|(_, o)| (o[2] * s + o[1]) * s + o[0]).collect(),
            linear: all.iter().map(|(_, o)| (o[2] * d + o[1]) * d + o[0]).collect(),
            penalty: all.iter().map(|(p, _)| *p).collect(),
            pad: radius,
            side,
        }
    }

    #[inline]
    fn at(&self, v: [usize; 3]) -> usize {
        ((v[2] + self.pad) * self.side + v[1] + self.pad) * self.side + v[0] + self.pad
    }
}

/// Builds the candidates of every neighbour. `feature_fine[n]` is the grid the fine
/// part of neighbour `n`'s features is read from (its fine level, or its upsampled
/// coarse level for a blurred pass); `values[n]` is its fine level.
#[allow(clippy::too_many_arguments)]
fn build_candidates<'a>(
    feature_fine: &[&[f32]],
    values: &[&'a [f32]],
    coarse: &[Padded],
    dim: usize,
    layout: &Layout,
    window: &Window,
    level: &LevelOptions,
    opts: &SynthesisOptions,
) -> Option<CandidateSet<'a>> {
    let n = layout.len();
    let padded: Vec<Padded> = feature_fine
        .iter()
        .map(|g| Padded::new(g, dim, layout.pad_fine, TRUNCATION))
        .collect();
    let near: Vec<Vec<bool>> = feature_fine
        .iter()
        .map(|g| near_surface(g, dim, level.patch_radius, opts.band, ISO_LEVEL))
        .collect();
    let lists: Vec<Vec<u32>> = near.iter().map(|m| flagged(m)).collect();
    let total: usize = lists.iter().map(|l| l.len()).sum();
    let samples = opts.pca_samples.min(total);
    if samples < 2 {
        return None;
    }
    // Evenly spaced over the concatenated lists.
    let mut starts = Vec::with_capacity(lists.len());
    let mut acc = 0usize;
    for l in &lists {
        starts.push(acc);
        acc += l.len();
    }
    let mut sample_feats = vec![0.0f32; samples * n];
    sample_feats
        .par_chunks_mut(n)
        .enumerate()
        .for_each(|(s, out)| {
            let g = (s as u128 * total as u128 / samples as u128) as usize;
            let nb = starts.partition_point(|&st| st <= g) - 1;
            let v = unlinear_index([dim; 3], lists[nb][g - starts[nb]] as usize);
            layout.gather(&padded[nb], &coarse[nb], v, out);
        });
    let pca = Pca::fit(&sample_feats, n, opts.pca_dims)?;
    let stride = pca.stride();
    let mut neighbours = Vec::with_capacity(lists.len());
    for (nb, (list, near)) in lists.iter().zip(near).enumerate() {
        let mut feats = vec![0.0f32; list.len() * stride];
        feats
            .par_chunks_mut(BLOCK * stride)
            .zip(list.par_chunks(BLOCK))
            .for_each_init(Vec::new, |buf, (out, ids)| {
                buf.resize(ids.len() * n, 0.0);
                for (f, &i) in buf.chunks_exact_mut(n).zip(ids) {
                    let v = unlinear_index([dim; 3], i as usize);
                    layout.gather(&padded[nb], &coarse[nb], v, f);
                }
                pca.project(buf, out);
            });
        let mut index = vec![0u32; window.side * window.side * window.side];
        for (k, &i) in list.iter().enumerate() {
            index[window.at(unlinear_index([dim; 3], i as usize))] = k as u32 + 1;
        }
        neighbours.push(NeighbourCandidates {
            values: values[nb],
            near,
            index,
            feats,
        });
    }
    // The feature of a voxel far from any surface: flat patches at the truncation.
    let mut far = vec![TRUNCATION; layout.fine.len()];
    far.extend(std::iter::repeat_n(layout.coarse_weight * TRUNCATION, layout.coarse.len()));
    let mut empty = vec![0.0f32; stride];
    pca.project(&far, &mut empty);
    Some(CandidateSet {
        pca,
        neighbours,
        empty,
    })
}

#[inline(always)]
fn dist<const K: usize>(a: &[f32], b: &[f32]) -> f32 {
    let a: &[f32; K] = a[..K].try_into().expect("K values");
    let b: &[f32; K] = b[..K].try_into().expect("K values");
    let mut acc = [0.0f32; 4];
    for c in 0..K / 4 {
        for l in 0..4 {
            let d = a[4 * c + l] - b[4 * c + l];
            acc[l] += d * d;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// A match: the neighbour and the linear index of its voxel.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Match {
    neighbour: u32,
    voxel: u32,
}

impl Match {
    const NONE: Match = Match {
        neighbour: u32::MAX,
        voxel: 0,
    };

    fn is_some(&self) -> bool {
        self.neighbour != u32::MAX
    }
}

/// Inserts a candidate strictly better than the worst kept, keeping the order (earlier
/// candidates win ties).
#[inline]
fn insert(best: &mut [Match], best_d: &mut [f32], d: f32, cand: Match) {
    let mut k = best.len() - 1;
    while k > 0 && best_d[k - 1] > d {
        best_d[k] = best_d[k - 1];
        best[k] = best[k - 1];
        k -= 1;
    }
    best_d[k] = d;
    best[k] = cand;
}

/// The `best.len()` best candidates for the projected query feature `q` of voxel `v`,
/// best first (unfilled slots stay [`Match::NONE`]).
#[inline]
fn search<const K: usize>(
    q: &[f32],
    v: [usize; 3],
    dim: usize,
    set: &CandidateSet,
    window: &Window,
    best_all: &mut [Match],
    best_d_all: &mut [f32],
    per_neighbour: bool,
) {
    best_all.fill(Match::NONE);
    best_d_all.fill(f32::INFINITY);
    let m = if per_neighbour {
        best_all.len() / set.neighbours.len()
    } else {
        best_all.len()
    };
    let vi = linear_index([dim; 3], v[0], v[1], v[2]);
    let base = window.at(v);
    for (ni, c) in set.neighbours.iter().enumerate() {
        let (best, best_d) = if per_neighbour {
            (
                &mut best_all[ni * m..(ni + 1) * m],
                &mut best_d_all[ni * m..(ni + 1) * m],
            )
        } else {
            (&mut best_all[..], &mut best_d_all[..])
        };
        if !c.near[vi] {
            let d = dist::<K>(q, &set.empty);
            if d < best_d[m - 1] {
                insert(
                    best,
                    best_d,
                    d,
                    Match {
                        neighbour: ni as u32,
                        voxel: vi as u32,
                    },
                );
            }
        }
        for k in 0..window.penalty.len() {
            let pen = window.penalty[k];
            if pen >= best_d[m - 1] {
                break;
            }
            let id = c.index[(base as isize + window.padded[k]) as usize];
            if id == 0 {
                continue;
            }
            let f = &c.feats[(id as usize - 1) * K..];
            let d = pen + dist::<K>(q, f);
            if d < best_d[m - 1] {
                insert(
                    best,
                    best_d,
                    d,
                    Match {
                        neighbour: ni as u32,
                        voxel: (vi as isize + window.linear[k]) as u32,
                    },
                );
            }
        }
    }
}

/// Scratch buffers of one parallel task.
#[derive(Default)]
struct Scratch {
    feats: Vec<f32>,
    proj: Vec<f32>,
    dists: Vec<f32>,
}

/// Projects and matches the query voxels `ids` of the current estimate into `out`
/// (`matches` per voxel).
#[allow(clippy::too_many_arguments)]
fn match_block<const K: usize>(
    ids: &[u32],
    out: &mut [Match],
    scratch: &mut Scratch,
    cur: &Padded,
    prev: &Padded,
    dim: usize,
    layout: &Layout,
    set: &CandidateSet,
    window: &Window,
    per_neighbour: bool,
) {
    let n = layout.len();
    let m = out.len() / ids.len();
    scratch.feats.resize(ids.len() * n, 0.0);
    scratch.proj.resize(ids.len() * K, 0.0);
    scratch.dists.resize(m, 0.0);
    for (f, &i) in scratch.feats.chunks_exact_mut(n).zip(ids) {
        layout.gather(cur, prev, unlinear_index([dim; 3], i as usize), f);
    }
    set.pca.project(&scratch.feats, &mut scratch.proj);
    for ((&i, q), o) in ids
        .iter()
        .zip(scratch.proj.chunks_exact(K))
        .zip(out.chunks_exact_mut(m))
    {
        let v = unlinear_index([dim; 3], i as usize);
        search::<K>(q, v, dim, set, window, o, &mut scratch.dists, per_neighbour);
    }
}

/// The `m` best matches of every query voxel `ids` (`m` consecutive entries each).
#[allow(clippy::too_many_arguments)]
fn match_all(
    ids: &[u32],
    m: usize,
    cur: &Padded,
    prev: &Padded,
    dim: usize,
    layout: &Layout,
    set: &CandidateSet,
    window: &Window,
    per_neighbour: bool,
) -> Vec<Match> {
    let mut out = vec![Match::NONE; ids.len() * m];
    macro_rules! run {
        ($k:literal) => {
            out.par_chunks_mut(BLOCK * m)
                .zip(ids.par_chunks(BLOCK))
                .for_each_init(Scratch::default, |scratch, (o, chunk)| {
                    match_block::<$k>(
                        chunk,
                        o,
                        scratch,
                        cur,
                        prev,
                        dim,
                        layout,
                        set,
                        window,
                        per_neighbour,
                    )
                })
        };
    }
    match set.pca.stride() {
        4 => run!(4),
        8 => run!(8),
        12 => run!(12),
        16 => run!(16),
        20 => run!(20),
        24 => run!(24),
        28 => run!(28),
        32 => run!(32),
        s => unreachable!("PCA stride {s} is a multiple of 4 up to {MAX_PCA_DIMS}"),
    }
    out
}

/// Combines the proposals for one voxel with its current value (weight `self_weight`;
/// proposals weigh 1): their weighted mean, or their weighted median.
fn combine(vals: &mut [f32], current: f32, self_weight: f32, median: bool) -> f32 {
    if vals.is_empty() {
        return current;
    }
    let v = if median {
        vals.sort_unstable_by(|a, b| a.total_cmp(b));
        let total = vals.len() as f32 + self_weight;
        let half = 0.5 * total;
        // Walk the sorted proposals, the current value inserted at its rank.
        let mut acc = 0.0f32;
        let mut placed = self_weight == 0.0;
        let mut out = vals[vals.len() - 1];
        for &x in vals.iter() {
            if !placed && current <= x {
                acc += self_weight;
                placed = true;
                if acc >= half {
                    out = current;
                    break;
                }
            }
            acc += 1.0;
            if acc >= half {
                out = x;
                break;
            }
        }
        if !placed && acc < half {
            out = current;
        }
        out
    } else {
        let sum: f32 = vals.iter().sum();
        (sum + self_weight * current) / (vals.len() as f32 + self_weight)
    };
    v.clamp(0.0, TRUNCATION)
}

/// The new values of the query voxels `ids` from their matches (`m` per voxel): the
/// values the matches of the query voxels within `vote_radius` propose (each match
/// copies its patch, so the match `w` of `u` proposes the value at `w + (v − u)` for
/// `v`), combined with the current value (see [`combine`]).
#[allow(clippy::too_many_arguments)]
fn apply_matches(
    ids: &[u32],
    matches: &[Match],
    m: usize,
    set: &CandidateSet,
    cur: &[f32],
    dim: usize,
    level: &LevelOptions,
) -> Vec<f32> {
    let value = |mt: &Match, t: usize| set.neighbours[mt.neighbour as usize].values[t];
    let median = level.combine == Combine::Median;
    if level.vote_radius == 0 {
        return ids
            .par_iter()
            .zip(matches.par_chunks(m))
            .map_init(Vec::new, |buf, (&i, ms)| {
                buf.clear();
                buf.extend(
                    ms.iter()
                        .filter(|mt| mt.is_some())
                        .map(|mt| value(mt, mt.voxel as usize)),
                );
                combine(buf, cur[i as usize], level.self_weight, median)
            })
            .collect();
    }
    // Slot of each query voxel's matches (1 + position in `ids`, 0 = not a query).
    let mut slot = vec![0u32; dim * dim * dim];
    for (k, &i) in ids.iter().enumerate() {
        slot[i as usize] = k as u32 + 1;
    }
    let r = level.vote_radius as isize;
    let d = dim as isize;
    ids.par_iter()
        .map_init(Vec::new, |buf, &i| {
            buf.clear();
            let v = unlinear_index([dim; 3], i as usize);
            for dz in -r..=r {
                for dy in -r..=r {
                    for dx in -r..=r {
                        let u = [v[0] as isize + dx, v[1] as isize + dy, v[2] as isize + dz];
                        if u.iter().any(|&c| c < 0 || c >= d) {
                            continue;
                        }
                        let s = slot[((u[2] * d + u[1]) * d + u[0]) as usize];
                        if s == 0 {
                            continue;
                        }
                        let ms = &matches[(s as usize - 1) * m..][..m];
                        for mt in ms.iter().filter(|mt| mt.is_some()) {
                            let w = unlinear_index([dim; 3], mt.voxel as usize);
                            let t = [w[0] as isize - dx, w[1] as isize - dy, w[2] as isize - dz];
                            if t.iter().any(|&c| c < 0 || c >= d) {
                                continue;
                            }
                            buf.push(value(mt, ((t[2] * d + t[1]) * d + t[0]) as usize));
                        }
                    }
                }
            }
            combine(buf, cur[i as usize], level.self_weight, median)
        })
        .collect()
}

/// Clamps `value`, synthesized for fine voxel `i`, to the bounds the `coarse`³
/// previous estimate `prev` implies (see [`SynthesisOptions::consistency_slack`]).
fn consistent(value: f32, prev: &[f32], coarse: usize, i: usize, slack: f32) -> f32 {
    let dim = 2 * coarse;
    let v = unlinear_index([dim; 3], i);
    // Per axis: the parent (0.5 fine voxels away) and the coarse voxel on the side of
    // the fine voxel (1.5 away), where it exists.
    let mut axes = [[(0usize, 0.0f32); 2]; 3];
    let mut counts = [1usize; 3];
    for a in 0..3 {
        let c = v[a] / 2;
        axes[a][0] = (c, 0.5);
        let other = if v[a] % 2 == 0 { c.checked_sub(1) } else { Some(c + 1) };
        if let Some(o) = other.filter(|&o| o < coarse) {
            axes[a][1] = (o, 1.5);
            counts[a] = 2;
        }
    }
    let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
    for &(z, dz) in &axes[2][..counts[2]] {
        for &(y, dy) in &axes[1][..counts[1]] {
            for &(x, dx) in &axes[0][..counts[0]] {
                let d = 2.0 * prev[linear_index([coarse; 3], x, y, z)];
                let delta = (dx * dx + dy * dy + dz * dz).sqrt();
                lo = lo.max(d - delta);
                if d < 2.0 * TRUNCATION {
                    hi = hi.min(d + delta);
                }
            }
        }
    }
    value.max(lo - slack).min(hi + slack).clamp(0.0, TRUNCATION)
}

fn run_level(
    previous: &Grid<f32>,
    neighbours: &[&Pyramid],
    dim: usize,
    level: &LevelOptions,
    opts: &SynthesisOptions,
) -> Result<(Grid<f32>, LevelStats), SynthesisError> {
    let start = Instant::now();
    let coarse = dim / 2;
    let prev: Vec<f32> = previous.data().iter().map(|v| v.min(TRUNCATION)).collect();
    let init = upsample2(&prev, coarse, TRUNCATION);
    let mut stats = LevelStats {
        dim,
        active_voxels: 0,
        changed_voxels: 0,
        iterations: 0,
        millis: 0.0,
    };
    let finish = |data: Vec<f32>, mut stats: LevelStats, init: &[f32]| {
        stats.changed_voxels = data.iter().zip(init).filter(|(a, b)| a != b).count();
        stats.millis = start.elapsed().as_secs_f64() * 1e3;
        (Grid::from_vec([dim; 3], data).expect("dim³ values"), stats)
    };
    if level.iterations == 0 {
        let out = init.clone();
        return Ok(finish(out, stats, &init));
    }
    let fine_side = dim + 2 * level.patch_radius;
    let coarse_side = coarse + 2 * level.coarse_radius;
    let layout = Layout::new(level, opts.coarse_weight, fine_side, coarse_side);
    let window = Window::new(dim, level.window_radius, opts.position_weight);
    let prev_padded = Padded::new(&prev, coarse, level.coarse_radius, TRUNCATION);
    let nb_fine: Vec<&[f32]> = neighbours
        .iter()
        .map(|p| p.level(dim).expect("pyramids hold 64 and 128").data())
        .collect();
    let nb_coarse: Vec<Padded> = neighbours
        .iter()
        .map(|p| {
            let g = p.level(coarse).expect("pyramids hold 32 and 64");
            Padded::new(g.data(), coarse, level.coarse_radius, TRUNCATION)
        })
        .collect();
    let sharp = if level.iterations > opts.blurred_passes {
        build_candidates(&nb_fine, &nb_fine, &nb_coarse, dim, &layout, &window, level, opts)
    } else {
        None
    };
    let blurred = if opts.blurred_passes > 0 {
        let up: Vec<Vec<f32>> = neighbours
            .iter()
            .map(|p| upsample2(p.level(coarse).expect("level").data(), coarse, TRUNCATION))
            .collect();
        let refs: Vec<&[f32]> = up.iter().map(|v| v.as_slice()).collect();
        build_candidates(&refs, &nb_fine, &nb_coarse, dim, &layout, &window, level, opts)
    } else {
        None
    };
    if sharp.is_none() && blurred.is_none() {
        // No neighbour has any surface at this level: nothing to copy from.
        let out = init.clone();
        return Ok(finish(out, stats, &init));
    }
    let mut cur = init.clone();
    for pass in 0..level.iterations {
        let set = match (&blurred, &sharp) {
            (Some(b), _) if pass < opts.blurred_passes => b,
            (_, Some(s)) => s,
            (Some(b), None) => b,
            (None, None) => unreachable!("checked above"),
        };
        let cur_padded = Padded::new(&cur, dim, level.patch_radius, TRUNCATION);
        let mut mask = near_surface(&cur, dim, level.patch_radius, opts.band, ISO_LEVEL);
        if level.neighbour_band {
            for c in &set.neighbours {
                mask.par_iter_mut()
                    .zip(&c.near)
                    .for_each(|(a, &b)| *a |= b);
            }
        }
        let ids = flagged(&mask);
        stats.active_voxels = ids.len();
        stats.iterations = pass + 1;
        let m = if level.per_neighbour {
            level.matches * neighbours.len()
        } else {
            level.matches
        };
        let matches = match_all(
            &ids,
            m,
            &cur_padded,
            &prev_padded,
            dim,
            &layout,
            set,
            &window,
            level.per_neighbour,
        );
        let mut values = apply_matches(&ids, &matches, m, set, &cur, dim, level);
        if let Some(slack) = opts.consistency_slack {
            values
                .par_iter_mut()
                .zip(&ids)
                .for_each(|(v, &i)| *v = consistent(*v, &prev, coarse, i as usize, slack));
        }
        let mut changed = 0usize;
        for (&i, &v) in ids.iter().zip(&values) {
            if cur[i as usize] != v {
                cur[i as usize] = v;
                changed += 1;
            }
        }
        if changed == 0 {
            break;
        }
    }
    Ok(finish(cur, stats, &init))
}
