//! The box estimation of the capture stage: points sampled from the frames, their
//! typical spacing, the centre of the views, and the object's box fitted around the
//! cluster nearest that centre ([`super::cluster`]) when the client named none.
//! Imports `scan` (cameras) and `conventions`.

use super::input::{CaptureError, CaptureSpec, Prepared, WorldBox};
use super::{FloorPlane, cluster};
use crate::conventions::ObjectFrame;
use crate::scan::Intrinsics;

/// Without a client box: the object's frame and its box in the client's world (the
/// observed bounds, before the 3-voxel margin), from the sample `points` above the
/// floor: the cluster nearest the centre of the views, standing on the floor when one
/// was found.
pub(super) fn estimate_box(
    spec: &CaptureSpec,
    prepared: &[Prepared],
    points: &[[f32; 3]],
    floor: Option<&FloorPlane>,
    spacing: f32,
) -> Result<(ObjectFrame, WorldBox), CaptureError> {
    let intr = &spec.intrinsics;
    let above: Vec<[f32; 3]> = match floor {
        Some(pl) => points
            .iter()
            .copied()
            .filter(|p| p[1] > pl.height + pl.tolerance)
            .collect(),
        None => points.to_vec(),
    };
    if above.len() < 16 {
        return Err(CaptureError::Frames(format!(
            "the frames have {} depth readings{}, too few to estimate the box \
             from; name it in box",
            above.len(),
            if floor.is_some() {
                " above the floor"
            } else {
                ""
            }
        )));
    }
    let centre = views_centre(intr, prepared).unwrap_or_else(|| mean(&above));
    let (mut lo, hi) = cluster::object_bounds(&above, centre, spacing);
    if let Some(pl) = floor {
        // The object stands on the floor: its bottom is the plane, not the
        // lowest point kept above the removal tolerance.
        if lo[1] - pl.height < 3.0 * pl.tolerance + 2.0 * spacing {
            lo[1] = pl.height;
        }
    }
    let frame = ObjectFrame::fit_box(lo, hi).ok_or_else(|| {
        CaptureError::Frames(format!(
            "the observed points span a degenerate box {lo:?}..{hi:?}; name it in box"
        ))
    })?;
    let b = WorldBox::from_corners(lo, hi).map(|p| spec.up.from_y_up(p));
    Ok((frame, b))
}

/// Points per frame sampled for the floor and box estimation.
pub const SAMPLES_PER_FRAME: usize = 40_000;

/// The back-projected readings of a frame on a regular pixel lattice (about
/// [`SAMPLES_PER_FRAME`] of them), in the y-up world.
pub(super) fn sample_points(intr: &Intrinsics, f: &Prepared) -> Vec<[f32; 3]> {
    let n = intr.pixel_count();
    let stride = sample_stride(n);
    let mut out = Vec::with_capacity(n / (stride * stride) + 1);
    for v in (0..intr.height).step_by(stride) {
        for u in (0..intr.width).step_by(stride) {
            if let Some(z) = f.depth.metres(u, v) {
                out.push(
                    f.pose
                        .transform_point(intr.unproject(u as f32, v as f32, z)),
                );
            }
        }
    }
    out
}

fn sample_stride(pixels: usize) -> usize {
    ((pixels as f64 / SAMPLES_PER_FRAME as f64).sqrt().ceil() as usize).max(1)
}

/// Typical spacing of neighbouring sample points (metres): the pixel footprint at the
/// median depth times the sampling stride.
pub(super) fn sample_spacing(intr: &Intrinsics, frames: &[Prepared], points: &[[f32; 3]]) -> f32 {
    // Median camera distance of the samples (from the nearest camera centre is close
    // enough for a scale estimate: use the first frame's).
    let eyes: Vec<[f32; 3]> = frames.iter().map(|f| f.pose.translation()).collect();
    let mut d: Vec<f32> = points
        .iter()
        .step_by((points.len() / 2000).max(1))
        .map(|p| {
            eyes.iter()
                .map(|e| {
                    let q = [p[0] - e[0], p[1] - e[1], p[2] - e[2]];
                    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()
                })
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    if d.is_empty() {
        return 0.01;
    }
    let mid = d.len() / 2;
    let med = *d.select_nth_unstable_by(mid, f32::total_cmp).1;
    let f = 0.5 * (intr.fx + intr.fy);
    sample_stride(intr.pixel_count()) as f32 * med / f
}

/// The point nearest to every camera's optical axis (least squares), pulled slightly
/// towards the points the central pixels see, so that parallel axes (one view) still
/// give a point at the observed depth.
fn views_centre(intr: &Intrinsics, frames: &[Prepared]) -> Option<[f32; 3]> {
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    let mut mean = [0.0f64; 3];
    let mut m = 0usize;
    let (cu, cv) = (intr.cx.round() as i64, intr.cy.round() as i64);
    let r = (intr.width.min(intr.height) / 10).max(1) as i64;
    for f in frames {
        let e = f.pose.translation();
        let d = f.pose.forward();
        for i in 0..3 {
            for j in 0..3 {
                let proj = if i == j { 1.0 } else { 0.0 } - d[i] as f64 * d[j] as f64;
                a[i][j] += proj;
                b[i] += proj * e[j] as f64;
            }
        }
        // Median depth of the central readings.
        let mut zs = Vec::new();
        for v in (cv - r).max(0)..(cv + r).min(intr.height as i64) {
            for u in (cu - r).max(0)..(cu + r).min(intr.width as i64) {
                if let Some(z) = f.depth.metres(u as usize, v as usize) {
                    zs.push(z);
                }
            }
        }
        if !zs.is_empty() {
            let mid = zs.len() / 2;
            let z = *zs.select_nth_unstable_by(mid, f32::total_cmp).1;
            for i in 0..3 {
                mean[i] += (e[i] + d[i] * z) as f64;
            }
            m += 1;
        }
    }
    if m == 0 {
        return None;
    }
    let eps = 0.05 * frames.len() as f64;
    for i in 0..3 {
        mean[i] /= m as f64;
        a[i][i] += eps;
        b[i] += eps * mean[i];
    }
    let x = solve3(a, b)?;
    Some([x[0] as f32, x[1] as f32, x[2] as f32])
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !(d.abs() > 1e-12) {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}

fn mean(points: &[[f32; 3]]) -> [f32; 3] {
    let mut s = [0.0f64; 3];
    for p in points {
        for a in 0..3 {
            s[a] += p[a] as f64;
        }
    }
    let n = points.len().max(1) as f64;
    [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
}
