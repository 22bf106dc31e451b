//! The support plane under the object: a horizontal layer (perpendicular to up, y in
//! the capture's y-up world) found on the back-projected points.
//!
//! The heights of the candidate points (all points, or with a client box only those
//! around it: within half the box's size of it horizontally, from half its height
//! below it to its top) are histogrammed in 1 cm bins. The floor candidate is the
//! lowest *dense* layer (3 adjacent bins holding at least 3 % of the points and three
//! times the typical occupied bin), moved up to its local peak; its height is the median of the points within 2 bins of it and
//! its tolerance three robust standard deviations of those heights (1.4826 · MAD),
//! between 1 and 5 cm. The candidate is accepted as a floor only when
//!
//! * it is a plane, not a line (its points spread at least 3 tolerances in both
//!   horizontal directions: the slice of a wall does not),
//! * at most 2 % of the points lie below it (a chair seat has its legs below it),
//! * every camera is above it,
//! * its horizontal extent (2–98 % bounds) covers at least 1.3 times the horizontal
//!   extent of the points above it (a floor reaches past the object standing on it;
//!   a lamp's base or a table top does not reach past the rest of the object).
//!
//! The floor is assumed horizontal (perpendicular to `up`, as gravity-aligned worlds
//! give it); a tilted support is not found.

use super::{FloorReport, UpAxis, WorldBox};

/// Height bin of the histogram (metres).
pub const BIN: f32 = 0.01;

/// Share of the candidate points a dense layer holds (in 3 bins).
pub const DENSE_SHARE: f32 = 0.03;

/// Largest share of the candidate points allowed below a floor.
pub const MAX_BELOW_SHARE: f32 = 0.02;

/// How much wider (area of the horizontal bounds) a floor is than what stands on it.
pub const MIN_AREA_RATIO: f32 = 1.3;

/// A detected floor in the y-up world: the plane `y = height`; points with
/// `y ≤ height + tolerance` are floor (or below it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPlane {
    pub height: f32,
    pub tolerance: f32,
}

impl FloorPlane {
    /// The report in the client's world (`up · p = height` on the plane).
    pub fn report(&self, up: UpAxis, removed_points: usize) -> FloorReport {
        FloorReport {
            normal: up.vector(),
            offset: -self.height,
            height: self.height,
            tolerance: self.tolerance,
            removed_points,
            changed_voxels: 0,
        }
    }
}

/// Finds the floor under the points (see the module docs); `eyes` are the camera
/// centres, `near` the client's box (y-up world), `spacing` the typical distance of
/// neighbouring points (unused by the test itself, kept for the bin size of very sparse
/// samples).
pub fn detect_floor(
    points: &[[f32; 3]],
    eyes: &[[f32; 3]],
    near: Option<&WorldBox>,
    spacing: f32,
) -> Option<FloorPlane> {
    let cand: Vec<[f32; 3]> = match near {
        Some(b) => {
            let hi = b.max();
            points
                .iter()
                .copied()
                .filter(|p| {
                    (p[0] - b.origin[0]) >= -0.5 * b.size[0]
                        && (p[0] - hi[0]) <= 0.5 * b.size[0]
                        && (p[2] - b.origin[2]) >= -0.5 * b.size[2]
                        && (p[2] - hi[2]) <= 0.5 * b.size[2]
                        && p[1] >= b.origin[1] - 0.5 * b.size[1]
                        && p[1] <= hi[1]
                })
                .collect()
        }
        None => points.to_vec(),
    };
    let n = cand.len();
    if n < 200 {
        return None;
    }
    let (ylo, yhi) = cand
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
            (a.min(p[1]), b.max(p[1]))
        });
    let mut bin = BIN.max(0.25 * spacing.min(0.04));
    if (yhi - ylo) / bin > 200_000.0 {
        bin = (yhi - ylo) / 200_000.0;
    }
    let nb = ((yhi - ylo) / bin) as usize + 1;
    let mut hist = vec![0u32; nb];
    for p in &cand {
        hist[(((p[1] - ylo) / bin) as usize).min(nb - 1)] += 1;
    }
    let smooth = |i: usize| -> u32 {
        let a = if i > 0 { hist[i - 1] } else { 0 };
        let c = if i + 1 < nb { hist[i + 1] } else { 0 };
        a + hist[i] + c
    };
    // A dense layer is also a peak: well above the typical occupied bin (a vertical
    // wall spreads its points evenly over the heights).
    let mut occupied: Vec<u32> = (0..nb).map(smooth).filter(|&c| c > 0).collect();
    let mid = occupied.len() / 2;
    let typical = *occupied.select_nth_unstable(mid).1;
    let thr = ((DENSE_SHARE * n as f32) as u32).max(30).max(3 * typical);
    let mut i = (0..nb).find(|&i| smooth(i) >= thr)?;
    while i + 1 < nb && smooth(i + 1) > smooth(i) {
        i += 1;
    }
    let h0 = ylo + (i as f32 + 0.5) * bin;
    let mut layer: Vec<f32> = cand
        .iter()
        .map(|p| p[1])
        .filter(|y| (y - h0).abs() <= 2.0 * bin)
        .collect();
    let height = median(&mut layer)?;
    let mut dev: Vec<f32> = layer.iter().map(|y| (y - height).abs()).collect();
    let sigma = 1.4826 * median(&mut dev)?;
    let tol = (3.0 * sigma).clamp(bin, 0.05);
    let below = cand
        .iter()
        .filter(|p| p[1] < height - tol - 2.0 * bin)
        .count();
    if below as f32 > MAX_BELOW_SHARE * n as f32 {
        return None;
    }
    if eyes.iter().any(|e| e[1] <= height + 3.0 * tol) {
        return None;
    }
    let flat: Vec<[f32; 3]> = cand
        .iter()
        .copied()
        .filter(|p| (p[1] - height).abs() <= tol)
        .collect();
    let above: Vec<[f32; 3]> = cand
        .iter()
        .copied()
        .filter(|p| p[1] > height + tol + 2.0 * bin)
        .collect();
    // A plane, not a line: the layer spreads in both horizontal directions.
    if thinnest_spread(&flat) < 3.0 * tol {
        return None;
    }
    let layer_area = xz_area(&flat)?;
    if !above.is_empty()
        && let Some(a) = xz_area(&above)
        && layer_area < MIN_AREA_RATIO * a
    {
        return None;
    }
    Some(FloorPlane {
        height,
        tolerance: tol,
    })
}

/// The standard deviation of the points' x, z along their least-spread horizontal
/// direction.
fn thinnest_spread(points: &[[f32; 3]]) -> f32 {
    if points.len() < 3 {
        return 0.0;
    }
    let n = points.len() as f64;
    let (mut mx, mut mz) = (0.0f64, 0.0f64);
    for p in points {
        mx += p[0] as f64;
        mz += p[2] as f64;
    }
    mx /= n;
    mz /= n;
    let (mut sxx, mut sxz, mut szz) = (0.0f64, 0.0f64, 0.0f64);
    for p in points {
        let (x, z) = (p[0] as f64 - mx, p[2] as f64 - mz);
        sxx += x * x;
        sxz += x * z;
        szz += z * z;
    }
    let (sxx, sxz, szz) = (sxx / n, sxz / n, szz / n);
    let tr = sxx + szz;
    let det = sxx * szz - sxz * sxz;
    let lo = 0.5 * tr - (0.25 * tr * tr - det).max(0.0).sqrt();
    lo.max(0.0).sqrt() as f32
}

pub(super) fn median(v: &mut [f32]) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f32::total_cmp).1)
}

/// The 2–98 % bounds of the points along axis `a` (`None` for fewer than 10 points).
pub(super) fn bounds(points: &[[f32; 3]], a: usize) -> Option<(f32, f32)> {
    if points.len() < 10 {
        return None;
    }
    let mut v: Vec<f32> = points.iter().map(|p| p[a]).collect();
    let k = v.len() / 50;
    let last = v.len() - 1;
    let lo = *v.select_nth_unstable_by(k, f32::total_cmp).1;
    let hi = *v.select_nth_unstable_by(last - k, f32::total_cmp).1;
    Some((lo, hi))
}

/// Area of the 2–98 % bounds of the points in x and z (units²; each side at least
/// [`BIN`]).
pub(super) fn xz_area(points: &[[f32; 3]]) -> Option<f32> {
    let span = |a: usize| bounds(points, a).map(|(lo, hi)| (hi - lo).max(BIN));
    Some(span(0)? * span(2)?)
}
