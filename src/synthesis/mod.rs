//! Multi-resolution shape synthesis (paper §7, `docs/design.md` §5): the coarse 32³ DF the
//! 3D-EPN predicts is refined to 64³ and then 128³ by copying distances from the
//! retrieved database shapes (their [`Pyramid`]s).
//!
//! # Algorithm (one level, `dim` = 64 or 128)
//!
//! 1. Initialise the level by upsampling the previous estimate (`dim / 2`) trilinearly
//!    (distances doubled into this level's voxel units, clamped at [`TRUNCATION`]).
//! 2. Select the voxels near the surface: their `(2·patch_radius + 1)³` neighbourhood
//!    holds a value below [`SynthesisOptions::band`] and one at or above [`ISO_LEVEL`]
//!    (with `band = ISO_LEVEL`: the paper's "the neighbourhood touches the
//!    isosurface"). With [`SynthesisOptions::neighbour_band`], the voxels near the
//!    surface of any neighbour (at the same position: the shapes share one object
//!    frame) are synthesized too, so that structure the estimate misses can come in.
//! 3. The feature of a voxel is its patch at this level
//!    ([`LevelOptions::patch_radius`]) plus the patch around its parent at the level
//!    below ([`LevelOptions::coarse_radius`], weighted by
//!    [`SynthesisOptions::coarse_weight`]). The same features are computed for the
//!    near-surface voxels of every neighbour; a PCA fitted on an even sample of them
//!    projects all features to [`SynthesisOptions::pca_dims`] dimensions.
//! 4. The shapes are aligned, so the matches of a voxel are searched in a window of
//!    [`LevelOptions::window_radius`] voxels around the same position in each
//!    neighbour, by `‖feature distance‖² + position_weight · ‖offset‖²`. Where a
//!    neighbour has no surface at the voxel's position, its flat "far" patch is a
//!    candidate too (with that neighbour's distance there as value), so surface can
//!    also be removed.
//! 5. The voxel's new value is the mean of the distances of its
//!    [`LevelOptions::matches`] best matches — kept per neighbour with
//!    [`SynthesisOptions::per_neighbour`] — and of its current value, weighted
//!    [`SynthesisOptions::estimate_weight`]. With [`LevelOptions::vote_radius`] > 0,
//!    each match copies its whole patch and the voxel averages everything the matches
//!    of the voxels around it propose (texture-optimisation style voting).
//! 6. Steps 2–5 repeat [`LevelOptions::iterations`] times.
//!
//! With [`SynthesisOptions::blurred_passes`] = n, the first n passes compare the
//! query's (upsampled, hence smooth) patches with the neighbours' *upsampled coarse*
//! levels rather than with their sharp fine levels, and copy the sharp fine value of
//! the match (an image analogy: like is compared with like); later passes compare the
//! synthesized level with the neighbours' fine levels.
//!
//! # Choices and measurements
//!
//! [`SynthesisOptions::paper`] is the paper's choice: the single most similar
//! neighbour voxel (over all neighbours) copied as is, 5³ + 3³ features, only near the
//! estimate's own surface, two passes. `Default` is what measured best on the
//! validation harness (`cargo bench --bench synthesis -- --sweep`: 24 scans of unseen
//! procedural shapes, 1–4 views, completed by the committed EPN, 3 neighbours from a
//! 128-shape database), judged both on the paper's ℓ1 at 128³ and on the isosurfaces
//! the pipeline meshes (F-score at 2 voxels against the ground truth's isosurface at the
//! same level, DF = 1 and the pipeline's DF = 2 at 128³):
//!
//! | 128³ result                      | ℓ1@128 | vs upsampled | F@2, DF=1 | F@2, DF=2 |
//! |----------------------------------|-------:|-------------:|----------:|----------:|
//! | EPN prediction upsampled         |  1.422 |              |     0.181 |     0.511 |
//! | `paper()`                        |  1.529 |        +7.5% |     0.381 |     0.471 |
//! | `Default`                        |  1.224 |       −14.0% |     0.509 |     0.646 |
//! | per-neighbour matches, weight 2  |  1.197 |       −15.8% |     0.238 |     0.547 |
//!
//! * The paper's choice is *worse* than the upsampling on the ℓ1: the EPN's surfaces
//!   are off by about two 128³ voxels, and a sharp copy at the wrong place costs more
//!   at the 3-voxel truncation than the blurry upsampling does. It does give a surface
//!   to mesh, which the upsampling hardly has (its distances rarely drop below 1).
//! * Synthesizing the neighbours' bands too is what lowers the ℓ1 (without it: +5%):
//!   structure the prediction misses comes from the priors.
//! * Averaging more matches (or every neighbour's, with a larger weight of the
//!   estimate) lowers the ℓ1 slightly further but blurs the field until the DF = 1
//!   isosurface falls apart (last row); 4 matches over all neighbours, compared like
//!   with like (blurred pass) on a coarse-weighted 3³ + 3³ feature, keep both.
//! * 3³ patches beat 5³ ones here (ℓ1 −6.6% with 5³), a window of 1 voxel is as good
//!   as 2 at half the cost, and PCA dimensions (4–12) and the position weight barely
//!   matter.
//!
//! # Faithfulness (docs/design.md §5a)
//!
//! [`synthesize_level_observed`] keeps what the scan observed at the level
//! ([`ObservedLevel`], from [`crate::observation`]): the upsampled estimate and every
//! pass's proposals go through [`ObservedLevel::constrain`] — observed free space stays
//! at the truncation, values in front of the observed surface stay within
//! [`SynthesisOptions::observed_tolerance`] of the observation, values behind it at most
//! the observed distance — so only the unknown part is synthesized. There, a proposal
//! that departs from the estimate by more than [`SynthesisOptions::max_departure`] is
//! dropped for the estimate (the neighbours disagree with the 3D-EPN: the estimate
//! wins). Voxels whose value the contract fixes whatever is proposed (observed free
//! space; with a zero tolerance the whole observed front side,
//! [`ObservedLevel::fixes`]) are not searched at all, and the neighbours' candidates
//! get features only within a search window of the voxels left open: the result is the
//! same, at a fraction of the cost where the scan saw much of the object. Tuned with
//! `shapecomplete eval --dataset VAL --limit 32 --synthesis JSON [--class-filter F]` on
//! a validation split (`shapecomplete-train dataset --seed 2001 --train-per-class 0
//! --test-per-class 3`: procedural shapes of a seed used for nothing else, never a test
//! split); the `final` row, surface metrics at 128³ (see
//! [`crate::quality`]):
//!
//! | constraint | fidelity | free viol. | F@1 | F@2 | chamfer | ℓ1@128 |
//! |------------|---------:|-----------:|----:|----:|--------:|-------:|
//! | none (before; all 144 scans)       | 0.66 | 0.36 | 0.305 | 0.550 | 1.739 | 1.181 |
//! | tolerance 0.5 (48 scans)           | 0.76 | 0    | 0.269 | 0.521 | 1.758 | 1.160 |
//! | tolerance 0.25 (48 scans)          | 0.97 | 0    | 0.265 | 0.545 | 1.741 | 1.160 |
//! | tolerance 0.15 (48 scans)          | 0.99 | 0    | 0.259 | 0.555 | 1.737 | 1.160 |
//! | tolerance 0.1                      | 0.99 | 0    | 0.257 | 0.558 | 1.735 | 1.167 |
//! | tolerance 0                        | 1.00 | 0    | 0.257 | 0.566 | 1.735 | 1.167 |
//! | tolerance 0, departure 1.0         | 1.00 | 0    | 0.266 | 0.565 | 1.705 | 1.213 |
//! | **tolerance 0, departure 1.5**     | 1.00 | 0    | 0.268 | 0.571 | 1.715 | 1.174 |
//! | … and estimate weight 0.5          | 1.00 | 0    | 0.274 | 0.574 | 1.705 | 1.192 |
//! | … and estimate weight 0            | 1.00 | 0    | 0.278 | 0.582 | 1.694 | 1.215 |
//!
//! (32 scans unless noted; the rows of 48 scans are a larger sample, compare within a
//! sample.) A tighter tolerance is better on every surface metric: the 32³ observation
//! is the best guess of where the surface is at 128³ too. The confidence rule lowers
//! the chamfer and raises the F-scores at a small ℓ1 cost; a lower estimate weight
//! trades more ℓ1 for a little more F-score, so the estimate weight stays 1. The
//! retrieval's class filter ([`crate::pipeline::ClassFilter`]) measured the same for
//! `predicted` and `mass:0.8` here (every validation scan was classified right) and
//! better than `any` (retrieval precision 1.000 vs 0.979, F@2 0.571 vs 0.565).
//!
//! The search window was measured again under the contract, on a fresh validation split
//! of today's generator (same command and seed, 32 scans; the rows above are of the
//! generator before its sub-types): at 128³ the same position alone (`window_radius` 0)
//! beats a window of 1 on every metric (ℓ1@128 1.224 vs 1.289, F@2 0.598 vs 0.587, F@1
//! 0.296 vs 0.279, chamfer 1.695 vs 1.721, fidelity 1.000 and no free-space violation
//! for both) and takes a third of the level's time less; at 64³ a window of 0 is worse
//! (ℓ1@128 1.279 with both levels at 0), so the default keeps 1 there.
//!
//! Every output value is a mean of neighbour distances and of the upsampled estimate,
//! so it stays in `[0, TRUNCATION]`. The result does not depend on the number of
//! threads: every voxel is computed independently and reductions run in a fixed order.

mod grids;
mod matching;
mod pca;
#[cfg(test)]
mod tests;

use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::conventions::{ISO_LEVEL, TRUNCATION};
use crate::grid::{Grid, Pyramid};
use crate::observation::{ObservedLevel, VoxelState};
use grids::{dilate_mask, near_surface, union_sorted, upsample2};
use matching::{Layout, Search, Window, build_candidates};

/// The levels [`synthesize_level`] produces.
pub const SYNTHESIS_LEVELS: [usize; 2] = [64, 128];
/// Largest number of PCA dimensions.
pub const MAX_PCA_DIMS: usize = 32;
/// Largest number of neighbour shapes.
pub const MAX_NEIGHBOURS: usize = 16;
/// Largest number of matches kept per voxel (over all neighbours, or per neighbour).
pub const MAX_MATCHES: usize = 16;

/// Largest number of matches kept per voxel when voting.
pub const MAX_VOTE_SLOTS: usize = 64;

/// Options of one synthesis level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LevelOptions {
    /// Synthesis passes (0: the level is the upsampled previous estimate).
    pub iterations: usize,
    /// Radius of the patch at this level (1: a 3³ patch, 2: the paper's 5³). Also the
    /// radius of the near-surface test.
    pub patch_radius: usize,
    /// Step between the patch samples (1: every voxel of the patch; 2: every other voxel,
    /// a cheaper feature over the same extent).
    pub patch_stride: usize,
    /// Radius of the patch at the level below (1: the paper's 3³ patch).
    pub coarse_radius: usize,
    /// Radius (Chebyshev, voxels of this level) of the search window around the same
    /// position in each neighbour (0: that voxel only).
    pub window_radius: usize,
    /// Matches kept per voxel (per neighbour with
    /// [`SynthesisOptions::per_neighbour`]); their distances are averaged.
    pub matches: usize,
    /// 0: a voxel combines its own matches. r > 0: each match copies its patch, and a
    /// voxel combines what the matches of the synthesized voxels within `r` propose.
    pub vote_radius: usize,
}

impl Default for LevelOptions {
    fn default() -> Self {
        LevelOptions {
            iterations: 1,
            patch_radius: 1,
            patch_stride: 1,
            coarse_radius: 1,
            window_radius: 1,
            matches: 4,
            vote_radius: 0,
        }
    }
}

impl LevelOptions {
    fn validate(&self, dim: usize) -> Result<(), SynthesisError> {
        let bad = |m: String| Err(SynthesisError::InvalidOptions(format!("level {dim}: {m}")));
        if self.iterations > 8 {
            return bad(format!(
                "iterations must be at most 8, got {}",
                self.iterations
            ));
        }
        if self.patch_radius == 0 || self.patch_radius > 3 {
            return bad(format!(
                "patch_radius must be 1..=3, got {}",
                self.patch_radius
            ));
        }
        if self.patch_stride == 0 || self.patch_stride > self.patch_radius {
            return bad(format!(
                "patch_stride must be 1..=patch_radius, got {}",
                self.patch_stride
            ));
        }
        if self.coarse_radius > 2 {
            return bad(format!(
                "coarse_radius must be at most 2, got {}",
                self.coarse_radius
            ));
        }
        if self.window_radius > 4 {
            return bad(format!(
                "window_radius must be at most 4, got {}",
                self.window_radius
            ));
        }
        if self.matches == 0 || self.matches > MAX_MATCHES {
            return bad(format!(
                "matches must be 1..={MAX_MATCHES}, got {}",
                self.matches
            ));
        }
        if self.vote_radius > 2 {
            return bad(format!(
                "vote_radius must be at most 2, got {}",
                self.vote_radius
            ));
        }
        Ok(())
    }
}

/// Options of the synthesis. `Default` is the configuration measured best on the
/// validation harness (`cargo bench --bench synthesis`); [`SynthesisOptions::paper`]
/// is the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthesisOptions {
    /// The 32³ → 64³ level.
    pub level64: LevelOptions,
    /// The 64³ → 128³ level. Its default differs from [`LevelOptions::default`]
    /// (`window_radius` 0); a `level128` object given in JSON takes its missing fields
    /// from `LevelOptions::default`, so name `window_radius` there to keep 0.
    pub level128: LevelOptions,
    /// Dimensions kept by the PCA (1..=[`MAX_PCA_DIMS`]).
    pub pca_dims: usize,
    /// Neighbour features the PCA is fitted on (evenly spaced over all near-surface
    /// neighbour voxels).
    pub pca_samples: usize,
    /// Weight of the coarse patch's values in the feature (0: no coarse patch).
    pub coarse_weight: f32,
    /// Weight of the squared offset (voxels of the level) added to the squared feature
    /// distance of a candidate.
    pub position_weight: f32,
    /// Near-surface test: a voxel is synthesized when its neighbourhood holds a value
    /// below `band` and one at or above [`ISO_LEVEL`]. `band = ISO_LEVEL` is the paper's
    /// test; larger values widen the band outwards.
    pub band: f32,
    /// Also synthesize the voxels near the surface of any neighbour.
    pub neighbour_band: bool,
    /// Keep [`LevelOptions::matches`] matches per neighbour (rather than over all
    /// neighbours), so that every neighbour has its say.
    pub per_neighbour: bool,
    /// Weight of a voxel's current value in the mean with its matches' distances (each
    /// match weighs 1; 0: the matches alone decide, as in the paper).
    pub estimate_weight: f32,
    /// Passes (from the first) that compare the query with the neighbours' upsampled
    /// coarse levels instead of their fine levels (see the module docs).
    pub blurred_passes: usize,
    /// Keep the observation a level is synthesized with (the faithfulness contract);
    /// `false` ignores it (the synthesis before the contract, for comparison).
    pub faithful: bool,
    /// How far (voxels of the observation's own resolution) a synthesized value may
    /// depart from the observed distance in front of an observed surface (see
    /// [`crate::observation`]); applies only to a level synthesized with an observation.
    pub observed_tolerance: f32,
    /// Confidence of the copy in unknown space: where the neighbours' proposal departs
    /// from the estimate (the upsampled previous level) by more than this (voxels of the
    /// level), the neighbours disagree with the 3D-EPN and the estimate is kept. 0: off.
    pub max_departure: f32,
    /// Worker threads; 0 runs in the caller's rayon pool.
    pub threads: usize,
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        SynthesisOptions {
            level64: LevelOptions::default(),
            // At 128³ the same position alone (window 0) measured better than a window
            // of 1 on the validation split, at a third of the level's time (module docs).
            level128: LevelOptions {
                window_radius: 0,
                ..LevelOptions::default()
            },
            pca_dims: 8,
            pca_samples: 2048,
            coarse_weight: 5.0,
            position_weight: 0.5,
            band: ISO_LEVEL,
            neighbour_band: true,
            per_neighbour: false,
            estimate_weight: 1.0,
            blurred_passes: 1,
            faithful: true,
            observed_tolerance: 0.0,
            max_departure: 1.5,
            threads: 0,
        }
    }
}

impl SynthesisOptions {
    /// The paper's synthesis (§7): 5³ + 3³ features, the single most similar neighbour
    /// voxel's distance copied as is, only near the estimate's own surface, two passes
    /// per level (a window of 2 voxels stands in for the global search).
    pub fn paper() -> Self {
        let level = LevelOptions {
            iterations: 2,
            patch_radius: 2,
            patch_stride: 1,
            coarse_radius: 1,
            window_radius: 2,
            matches: 1,
            vote_radius: 0,
        };
        SynthesisOptions {
            level64: level.clone(),
            level128: level,
            pca_dims: 12,
            coarse_weight: 1.0,
            neighbour_band: false,
            per_neighbour: false,
            estimate_weight: 0.0,
            blurred_passes: 0,
            ..Self::default()
        }
    }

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
        let min_samples = 2 * self.pca_dims.max(16);
        if self.pca_samples < min_samples || self.pca_samples > 1 << 20 {
            return bad(format!(
                "pca_samples must be {min_samples}..={}, got {}",
                1 << 20,
                self.pca_samples
            ));
        }
        for (name, v) in [
            ("coarse_weight", self.coarse_weight),
            ("position_weight", self.position_weight),
            ("estimate_weight", self.estimate_weight),
            ("observed_tolerance", self.observed_tolerance),
            ("max_departure", self.max_departure),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.band.is_finite() && self.band > 0.0 && self.band <= TRUNCATION) {
            return bad(format!(
                "band must be in (0, {TRUNCATION}], got {}",
                self.band
            ));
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
    /// Voxels synthesized in the last pass (near the surface and not fixed by the
    /// observation).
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
    /// The observation given for a level is of another level.
    #[error("the observation is of {got}³, the level {expected}³")]
    ObservedDims { got: usize, expected: usize },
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
    synthesize_level_observed(previous, neighbours, dim, opts, None)
}

/// [`synthesize_level`] under the faithfulness contract (docs/design.md §5a): with an
/// `observed` level (what the scan saw at `dim`, [`ObservedLevel`]), the initial
/// estimate and every pass are constrained to it ([`ObservedLevel::constrain`] with
/// [`SynthesisOptions::observed_tolerance`]): observed free space stays free, the
/// observed surface stays where it was seen, and only the unknown part (and the
/// tolerance band in front of the surface seen) is synthesized.
pub fn synthesize_level_observed(
    previous: &Grid<f32>,
    neighbours: &[&Pyramid],
    dim: usize,
    opts: &SynthesisOptions,
    observed: Option<&ObservedLevel>,
) -> Result<(Grid<f32>, LevelStats), SynthesisError> {
    opts.validate()?;
    if let Some(o) = observed
        && o.dim() != dim
    {
        return Err(SynthesisError::ObservedDims {
            got: o.dim(),
            expected: dim,
        });
    }
    let level = opts.level(dim).ok_or(SynthesisError::Level(dim))?;
    let coarse = dim / 2;
    if previous.dims() != [coarse; 3] {
        return Err(SynthesisError::PreviousDims {
            got: previous.dims(),
            expected: coarse,
        });
    }
    check_neighbours(neighbours)?;
    let slots = level.matches
        * if opts.per_neighbour {
            neighbours.len()
        } else {
            1
        };
    if level.vote_radius > 0 && slots > MAX_VOTE_SLOTS {
        return Err(SynthesisError::InvalidOptions(format!(
            "level {dim}: voting keeps at most {MAX_VOTE_SLOTS} matches per voxel, got {slots}"
        )));
    }
    if let Some((index, &value)) = previous
        .data()
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_nan() || **v < 0.0)
    {
        return Err(SynthesisError::InvalidDistance { index, value });
    }
    let observed = observed.filter(|_| opts.faithful);
    in_pool(opts.threads, || {
        Ok(run_level(
            previous, neighbours, dim, level, opts, observed, true,
        ))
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

type LevelResult = (Grid<f32>, LevelStats);

fn run_level(
    previous: &Grid<f32>,
    neighbours: &[&Pyramid],
    dim: usize,
    level: &LevelOptions,
    opts: &SynthesisOptions,
    observed: Option<&ObservedLevel>,
    skip_fixed: bool,
) -> LevelResult {
    let start = Instant::now();
    let coarse = dim / 2;
    let prev: Vec<f32> = previous.data().iter().map(|v| v.min(TRUNCATION)).collect();
    let mut cur = upsample2(&prev, coarse, TRUNCATION);
    if let Some(o) = observed {
        o.constrain_all(&mut cur, opts.observed_tolerance);
    }
    // `cur` starts as the (constrained) upsampled estimate; the voxels a pass changes
    // keep their initial value here (ascending by voxel).
    let mut initial: Vec<(u32, f32)> = Vec::new();
    // The final say on a proposed value `v` of voxel `i` whose initial estimate is
    // `init`: the estimate where the neighbours disagree with it too much (unknown
    // space only), then the observation.
    let decide = |i: usize, v: f32, init: f32| -> f32 {
        let unknown = observed.is_none_or(|o| o.state(i) == VoxelState::Unknown);
        if unknown {
            if opts.max_departure > 0.0 && (v - init).abs() > opts.max_departure {
                init
            } else {
                v
            }
        } else {
            observed.map_or(v, |o| o.constrain(i, v, opts.observed_tolerance))
        }
    };
    let mut stats = LevelStats {
        dim,
        active_voxels: 0,
        changed_voxels: 0,
        iterations: 0,
        millis: 0.0,
    };
    let finish = |data: Vec<f32>, initial: &[(u32, f32)], mut stats: LevelStats| {
        stats.changed_voxels = initial
            .iter()
            .filter(|&&(i, v)| data[i as usize] != v)
            .count();
        stats.millis = start.elapsed().as_secs_f64() * 1e3;
        (Grid::from_vec([dim; 3], data).expect("dim³ values"), stats)
    };
    if level.iterations == 0 {
        return finish(cur, &initial, stats);
    }
    let prepared = start.elapsed();
    let layout = Layout::new(dim, level, opts.coarse_weight);
    let window = Window::new(dim, level.window_radius, opts.position_weight);
    fn level_of<'p>(p: &&'p Pyramid, d: usize) -> &'p [f32] {
        p.level(d).expect("a pyramid holds every level").data()
    }
    // Voxels the observation fixes whatever is proposed are not searched, and the
    // neighbours' candidates are only featured within a window of the others (the
    // result is the same; with voting, every voxel's matches count, so all are).
    let fixing = observed
        .filter(|_| skip_fixed && level.vote_radius == 0)
        .map(|o| move |i: usize| o.fixes(i, opts.observed_tolerance));
    // With a window, the voxels within it of an open one, as a mask.
    let open_near = fixing.filter(|_| level.window_radius > 0).map(|fixes| {
        let open: Vec<bool> = (0..dim * dim * dim)
            .into_par_iter()
            .map(|i| !fixes(i))
            .collect();
        dilate_mask(&open, dim, level.window_radius)
    });
    let needed = |i: u32| match (&open_near, &fixing) {
        (Some(m), _) => m[i as usize],
        (None, Some(fixes)) => !fixes(i as usize),
        (None, None) => true,
    };
    let nb_fine: Vec<&[f32]> = neighbours.iter().map(|p| level_of(p, dim)).collect();
    let nb_coarse: Vec<&[f32]> = neighbours.iter().map(|p| level_of(p, coarse)).collect();
    // Candidates whose features read their fine part from `feature_fine`.
    let build = |feature_fine: &[&[f32]]| {
        build_candidates(
            feature_fine,
            &nb_coarse,
            &nb_fine,
            &layout,
            level,
            opts,
            &needed,
        )
    };
    let sharp = (level.iterations > opts.blurred_passes)
        .then(|| build(&nb_fine))
        .flatten();
    let blurred = (opts.blurred_passes > 0)
        .then(|| {
            let t0 = Instant::now();
            let up: Vec<Vec<f32>> = nb_coarse
                .iter()
                .map(|g| upsample2(g, coarse, TRUNCATION))
                .collect();
            tracing::debug!(
                dim,
                upsample_ms = t0.elapsed().as_secs_f64() * 1e3,
                "synthesis blurred neighbours"
            );
            let refs: Vec<&[f32]> = up.iter().map(|v| v.as_slice()).collect();
            build(&refs)
        })
        .flatten();
    let candidates = start.elapsed() - prepared;
    let (mut band_time, mut search_time) = (Duration::ZERO, Duration::ZERO);
    for pass in 0..level.iterations {
        let set = match (&blurred, &sharp) {
            (Some(b), _) if pass < opts.blurred_passes => b,
            (_, Some(s)) => s,
            (Some(b), None) => b,
            // No neighbour has any surface at this level: nothing to copy from.
            (None, None) => break,
        };
        let t0 = Instant::now();
        let own = near_surface(&cur, dim, level.patch_radius, opts.band, ISO_LEVEL);
        let mut ids = if opts.neighbour_band {
            let mut lists: Vec<&[u32]> = vec![&own];
            lists.extend(set.neighbours.iter().map(|c| c.near.as_slice()));
            union_sorted(&lists)
        } else {
            own
        };
        if let Some(fixes) = &fixing {
            ids.retain(|&i| !fixes(i as usize));
        }
        stats.active_voxels = ids.len();
        stats.iterations = pass + 1;
        band_time += t0.elapsed();
        let t0 = Instant::now();
        let search = Search {
            set,
            layout: &layout,
            window: &window,
            matches: level.matches,
            per_neighbour: opts.per_neighbour,
            estimate_weight: opts.estimate_weight,
            vote_radius: level.vote_radius,
        };
        let values = search.run(&ids, &cur, &prev);
        // Both ascending: the initial values of voxels an earlier pass changed.
        let mut known = initial.iter().peekable();
        let mut first_changes = Vec::new();
        let mut changed = 0usize;
        for (&i, &v) in ids.iter().zip(&values) {
            while known.next_if(|&&(k, _)| k < i).is_some() {}
            let before = cur[i as usize];
            let earlier = known.peek().filter(|&&&(k, _)| k == i).map(|&&(_, v0)| v0);
            let v = decide(i as usize, v, earlier.unwrap_or(before));
            if before != v {
                if earlier.is_none() {
                    first_changes.push((i, before));
                }
                cur[i as usize] = v;
                changed += 1;
            }
        }
        initial = merge_by_voxel(initial, first_changes);
        search_time += t0.elapsed();
        if changed == 0 {
            break;
        }
    }
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    tracing::debug!(
        dim,
        active = stats.active_voxels,
        prepare_ms = ms(prepared),
        candidates_ms = ms(candidates),
        band_ms = ms(band_time),
        search_ms = ms(search_time),
        "synthesis level"
    );
    finish(cur, &initial, stats)
}

/// Two lists of `(voxel, value)` ascending by voxel, with no voxel in both, merged.
fn merge_by_voxel(a: Vec<(u32, f32)>, b: Vec<(u32, f32)>) -> Vec<(u32, f32)> {
    if a.is_empty() {
        return b;
    }
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut a, mut b) = (a.into_iter().peekable(), b.into_iter().peekable());
    loop {
        let next = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) if x.0 < y.0 => a.next(),
            (Some(_), Some(_)) => b.next(),
            (Some(_), None) => a.next(),
            (None, Some(_)) => b.next(),
            (None, None) => return out,
        };
        out.extend(next);
    }
}
