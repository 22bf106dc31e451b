//! The yaw search of the heading stage ([`estimate_heading`]): the candidate yaws
//! (bins from the observed surface's face direction, [`face_yaw`], or from 0, then an
//! optional refinement), their scores (the classifier's top probability, or the EPN's
//! agreement with the observation) and the box scale of a candidate. See the module
//! docs of [`crate::heading`] for the frames and what was measured.

use rayon::prelude::*;

use super::{HeadingError, HeadingModels, HeadingTransform, transform_tsdf, yaw_point};
use crate::conventions::{FRAME_SIZE, TRUNCATION, is_known};
use crate::grid::Grid;
use crate::observation::PartialScan;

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
    /// Start the bins at the observed surface's face direction ([`face_yaw`]) instead
    /// of at 0: for objects whose faces stand on the box (most furniture), the true yaw
    /// is then one of four bins already.
    pub align: bool,
    /// With `align`: a face direction within this many radians of the box axes is
    /// taken as the axes (0: never), so the bins are exact quarter turns and the
    /// grids turn by a permutation ([`super::turn_quarters`]: no resampling error, a
    /// few ms instead of tens at 128³). The 32³ gradients give the face direction of
    /// an axis-aligned object only to within a few degrees.
    pub snap: f32,
}

/// The default [`HeadingSearch::snap`], in degrees.
pub const DEFAULT_SNAP_DEGREES: f32 = 4.0;

impl Default for HeadingSearch {
    fn default() -> Self {
        HeadingSearch {
            bins: 4,
            refine: 0,
            epn_top: 0,
            scale: true,
            align: true,
            snap: DEFAULT_SNAP_DEGREES.to_radians(),
        }
    }
}

impl HeadingSearch {
    /// The search until 2026-12-24: 16 bins from yaw 0 and two refinement steps (20
    /// classifier runs), for comparison (`--heading-bins 16 --heading-refine 2
    /// --heading-align false`).
    pub const FULL: HeadingSearch = HeadingSearch {
        bins: 16,
        refine: 2,
        epn_top: 0,
        scale: true,
        align: false,
        snap: 0.0,
    };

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
        if !(self.snap.is_finite() && (0.0..=std::f32::consts::FRAC_PI_4).contains(&self.snap)) {
            return Err(HeadingError::InvalidInput(format!(
                "heading.snap: must be between 0 and 45 degrees, got {} degrees",
                self.snap.to_degrees()
            )));
        }
        Ok(())
    }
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
    /// The classifier's class probabilities on the scan turned into the winner's
    /// canonical frame (what the classify stage would compute again).
    pub probabilities: Vec<f32>,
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

/// One candidate yaw, scored.
struct Scored {
    yaw: f32,
    score: f32,
    probabilities: Vec<f32>,
}

/// The dominant horizontal direction of the observed surface's normals, modulo a
/// quarter turn, as a yaw in `[0, π/2)`: an object whose faces are parallel to its
/// canonical box (a cabinet, a sofa, a chair's seat and back) and that stands turned by
/// `R_y(yaw)` gives `yaw mod π/2`. The normals are the TSDF's gradients at the observed
/// surface (`|sdf| < 1.5`; one-sided where a neighbour is unknown or truncated), each
/// weighted by its squared horizontal length (horizontal faces count little), averaged
/// as `4φ` angles (a quarter-turn symmetric mean). 0 when nothing was observed.
pub fn face_yaw(sdf: &Grid<f32>) -> f32 {
    let [dx, dy, dz] = sdf.dims();
    let usable = |v: f32| is_known(v) && v.abs() < TRUNCATION - 1e-3;
    // The derivative along one axis at a voxel from its two neighbours (either may be
    // missing: outside the grid, unknown or truncated).
    let derivative = |v: f32, m: Option<f32>, p: Option<f32>| -> Option<f32> {
        match (m.filter(|&m| usable(m)), p.filter(|&p| usable(p))) {
            (Some(m), Some(p)) => Some(0.5 * (p - m)),
            (None, Some(p)) => Some(p - v),
            (Some(m), None) => Some(v - m),
            (None, None) => None,
        }
    };
    let (mut c, mut s) = (0.0f64, 0.0f64);
    for z in 0..dz {
        for y in 0..dy {
            for x in 0..dx {
                let v = *sdf.get(x, y, z);
                if !(is_known(v) && v.abs() < 1.5) {
                    continue;
                }
                let at = |x: usize, y: usize, z: usize| *sdf.get(x, y, z);
                let gx = derivative(
                    v,
                    (x > 0).then(|| at(x - 1, y, z)),
                    (x + 1 < dx).then(|| at(x + 1, y, z)),
                );
                let gz = derivative(
                    v,
                    (z > 0).then(|| at(x, y, z - 1)),
                    (z + 1 < dz).then(|| at(x, y, z + 1)),
                );
                let (Some(gx), Some(gz)) = (gx, gz) else {
                    continue;
                };
                let w = f64::from(gx * gx + gz * gz);
                if w < 1e-6 {
                    continue;
                }
                let phi = f64::from(gz).atan2(f64::from(gx));
                c += w * (4.0 * phi).cos();
                s += w * (4.0 * phi).sin();
            }
        }
    }
    if c == 0.0 && s == 0.0 {
        return 0.0;
    }
    // A canonical face normal at angle φ₀ (in x–z, from +x towards +z) turned by
    // R_y(yaw) lies at φ₀ − yaw, and φ₀ is a multiple of π/2.
    let quarter = std::f32::consts::FRAC_PI_2;
    ((-(s.atan2(c) / 4.0)) as f32).rem_euclid(quarter) % quarter
}

/// A face direction in `[0, π/2)` within `snap` of the box axes (0 or π/2) → 0.
fn snap_to_axes(face: f32, snap: f32) -> f32 {
    let quarter = std::f32::consts::FRAC_PI_2;
    if face.min(quarter - face) <= snap {
        0.0
    } else {
        face
    }
}

/// Estimates the heading of a partial 32³ scan by a search over yaws scored by the
/// given models (see the module docs); the candidates of one round are scored in
/// parallel. Fails when the search is invalid or a model fails.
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
    let tau = std::f32::consts::TAU;
    let transform_of = |yaw: f32| {
        let quarter = std::f32::consts::FRAC_PI_2;
        let k = (yaw / quarter).round();
        if (yaw - k * quarter).abs() <= super::QUARTER_TURN_EPS {
            // A quarter turn keeps the box's sides (permuted): scale 1, exactly.
            return HeadingTransform {
                yaw: (k.rem_euclid(4.0)) * quarter,
                scale: 1.0,
            };
        }
        HeadingTransform {
            yaw: yaw.rem_euclid(tau),
            scale: if search.scale {
                scale_for(&points, yaw)
            } else {
                1.0
            },
        }
    };
    let turned = |yaw: f32| transform_tsdf(sdf, &transform_of(yaw));
    let by_classifier = |yaw: f32| -> Result<Scored, HeadingError> {
        let (probabilities, _) = models.classifier.classify(&turned(yaw), false)?;
        let score = probabilities.iter().copied().fold(0.0, f32::max);
        Ok(Scored {
            yaw,
            score,
            probabilities,
        })
    };
    let by_epn = |yaw: f32| -> Result<Scored, HeadingError> {
        let g = turned(yaw);
        let (probabilities, _) = models.classifier.classify(&g, false)?;
        // An EPN without a class input ignores the probabilities.
        let raw = models.epn.predict(&g, &probabilities)?;
        Ok(Scored {
            yaw,
            score: -observation_disagreement(&g, &raw),
            probabilities,
        })
    };
    let round = |yaws: Vec<f32>,
                 f: &(dyn Fn(f32) -> Result<Scored, HeadingError> + Sync)|
     -> Result<Vec<Scored>, HeadingError> { yaws.into_par_iter().map(f).collect() };
    let offset = if search.align {
        snap_to_axes(face_yaw(sdf), search.snap)
    } else {
        0.0
    };
    let step = tau / search.bins as f32;
    let mut candidates = Vec::with_capacity(search.bins + search.epn_top + 2 * search.refine);
    let mut scored = round(
        (0..search.bins).map(|b| offset + b as f32 * step).collect(),
        &by_classifier,
    )?;
    candidates.extend(scored.iter().map(|s| (s.yaw.rem_euclid(tau), s.score)));
    let use_epn = search.epn_top > 0;
    let score: &(dyn Fn(f32) -> Result<Scored, HeadingError> + Sync) =
        if use_epn { &by_epn } else { &by_classifier };
    if use_epn {
        scored.sort_by(|a, b| b.score.total_cmp(&a.score));
        scored.truncate(search.epn_top);
        scored = round(scored.iter().map(|s| s.yaw).collect(), &by_epn)?;
        candidates.extend(scored.iter().map(|s| (s.yaw.rem_euclid(tau), s.score)));
    }
    // The first of equal scores wins (the order tried, whatever the threads).
    let mut best = scored
        .into_iter()
        .reduce(|a, b| if b.score > a.score { b } else { a })
        .expect("at least one bin");
    let mut delta = step / 2.0;
    for _ in 0..search.refine {
        let pair = round(vec![best.yaw - delta, best.yaw + delta], score)?;
        for s in pair {
            candidates.push((s.yaw.rem_euclid(tau), s.score));
            if s.score > best.score {
                best = s;
            }
        }
        delta /= 2.0;
    }
    let t = transform_of(best.yaw);
    Ok(HeadingEstimate {
        yaw: t.yaw,
        scale: t.scale,
        score: best.score,
        candidates,
        probabilities: best.probabilities,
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
