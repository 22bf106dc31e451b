//! Fine-level fusion, the mode of [`super::TsdfVolume::fine_fusion`] (the capture
//! stage's 64³ and 128³ levels, whose observation the answer keeps): a part thinner
//! than a voxel seen from both sides (a wing, a shelf, a lamp shade from above and
//! below) is kept as a part about a voxel thick instead of averaging away, and a
//! surface seen at a grazing angle keeps its place in the field.
//!
//! The running average of projective distances cannot hold such a part: a voxel
//! centre just above a plate is `+d` in front of it for the views from above and `−d`
//! behind it for the views from below, and the mean is 0 on both sides, with no sign
//! change to mesh; and the views from above also average their "behind" readings down
//! to the truncation into the free space below the plate, so the free space the other
//! views saw there is lost. Two rules fix it:
//!
//! 1. **A one-voxel band behind the surface** ([`BEHIND`]): a reading more than one
//!    voxel behind the surface leaves the voxel alone (as the scan convention counts
//!    `sdf ≤ −1` as unknown anyway, it said nothing known), instead of being averaged
//!    in down to the truncation.
//! 2. **Both sides seen, the part wins**: the volume keeps, per voxel, the lowest and
//!    the highest observation (in 1/[`STEPS`] voxel, as `i8`). A voxel that one view
//!    saw at least [`CONFLICT`] voxels in front of a surface and another at least as
//!    far behind one lies inside a part thinner than a voxel (a solid's own surface is
//!    seen from one side; its voxels are in front for every view or behind for every
//!    view, up to the sensor's noise), and takes the lowest observation (it is inside
//!    the part, by as much as the view from behind measured) instead of the mean.
//!
//! 3. **Distances square to the surface**: a projective distance (along the camera's
//!    z) overstates the distance to a surface seen at a grazing angle by `1/cos` of
//!    the angle between the ray and the surface's normal (4× at 15°: the underside of a
//!    sofa or a wing seen from a low camera), so the voxels just in front of such a
//!    surface say "no surface within a voxel or more" and those just behind it fall
//!    outside the band; the surface the camera saw is then left to the prediction. Each
//!    reading's distance is scaled by [`grazing_scales`]: `|n · (x, y, 1)|` for the
//!    pixel's ray `(x, y, 1)` and the unit normal `n` of the depth image there, which
//!    turns the z-difference into the distance to the surface's tangent plane; at
//!    least [`MIN_SCALE`], and 1 where the image gives no normal (a depth jump, an
//!    empty neighbour). A positive scale never moves a reading's zero crossing.
//!
//! Memory: two bytes per voxel beside the volume's six. The 32³ level, the EPN's input,
//! stays the plain average that every model was trained on.

/// Quantisation of the extremes: 1/32 voxel.
pub(super) const STEPS: f32 = 32.0;
/// The band behind the surface that a reading updates (voxel units).
pub(super) const BEHIND: f32 = 1.0;
/// Front and behind both at least this far (in 1/[`STEPS`] voxel: half a voxel) make
/// a voxel part of a thin part.
pub(super) const CONFLICT: i8 = 16;

/// The smallest scale of a reading's distance (a surface at about 76° from facing the
/// camera, or a noisy normal): keeps the band of a grazing surface at most 4× wider.
pub(super) const MIN_SCALE: f32 = 0.25;
/// How far a scaled distance may move from the projective one (voxel units): the
/// tangent plane is the surface only near the reading, so far in front of it (free
/// space) the distance stays the projective one less this. Chosen on the real
/// validation split (`eval --frames`, docs/eval.md): 1.5 and the unbounded scale gain
/// 0.002–0.01 of F@1 % but put more of the answer in front of the readings.
pub(super) const SLACK: f32 = 1.0;
/// Half the span of the depth image's central differences (pixels).
const SPAN: usize = 2;
/// Neighbours farther than this share of the depth per pixel of span are across a
/// depth jump (a step of 3 % per pixel: a surface at about 3.5° from the ray at the
/// Kinect's focal length, still a surface; beyond, an edge).
const JUMP_PER_PIXEL: f32 = 0.03;

/// Per pixel of a frame's [`super::fusion_row::pixel_depths`] (`depths`, metres, with
/// its extra last entry), the scale of its readings' distances (rule 3 of the module
/// docs); the extra entry 1.
pub(super) fn grazing_scales(depths: &[f32], intr: &super::camera::Intrinsics) -> Vec<f32> {
    use rayon::prelude::*;
    let (width, height) = (intr.width, intr.height);
    let (fx, fy, cx, cy) = (intr.fx, intr.fy, intr.cx, intr.cy);
    let mut out = vec![1.0f32; depths.len()];
    let ok = |a: f32, b: f32| a.is_finite() && b.is_finite();
    let point = |u: usize, v: usize| {
        let d = depths[v * width + u];
        [d * (u as f32 - cx) / fx, d * (v as f32 - cy) / fy, d]
    };
    out[..width * height]
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(v, row)| {
            for u in 0..width {
                let d = depths[v * width + u];
                if !d.is_finite() {
                    continue;
                }
                let limit = JUMP_PER_PIXEL * d;
                // A central difference where both sides are on the surface, else the
                // one-sided one with the side that is; none when neither is.
                let tangent = |a: Option<(usize, usize)>, b: Option<(usize, usize)>| {
                    let near = |q: Option<(usize, usize)>| {
                        q.filter(|&(qu, qv)| {
                            let e = depths[qv * width + qu];
                            ok(e, d) && (e - d).abs() <= limit * SPAN as f32
                        })
                    };
                    let (a, b) = (
                        near(a).map(|(x, y)| point(x, y)),
                        near(b).map(|(x, y)| point(x, y)),
                    );
                    let c = point(u, v);
                    match (a, b) {
                        (Some(a), Some(b)) => Some(crate::vec3::sub(b, a)),
                        (Some(a), None) => Some(crate::vec3::sub(c, a)),
                        (None, Some(b)) => Some(crate::vec3::sub(b, c)),
                        (None, None) => None,
                    }
                };
                let left = u.checked_sub(SPAN).map(|x| (x, v));
                let right = (u + SPAN < width).then_some((u + SPAN, v));
                let up = v.checked_sub(SPAN).map(|y| (u, y));
                let down = (v + SPAN < height).then_some((u, v + SPAN));
                let (Some(tu), Some(tv)) = (tangent(left, right), tangent(up, down)) else {
                    continue;
                };
                let n = crate::vec3::cross(tu, tv);
                let len = crate::vec3::norm(n);
                if !(len > 0.0) {
                    continue;
                }
                let ray = [(u as f32 - cx) / fx, (v as f32 - cy) / fy, 1.0];
                let s = (crate::vec3::dot(n, ray) / len).abs();
                row[u] = s.max(MIN_SCALE);
            }
        });
    out
}

/// The lowest and highest observation of every voxel, in 1/[`STEPS`] voxel.
#[derive(Debug, Clone)]
pub(super) struct Extremes {
    pub lo: Vec<i8>,
    pub hi: Vec<i8>,
}

impl Extremes {
    pub(super) fn new(n: usize) -> Self {
        Extremes {
            lo: vec![i8::MAX; n],
            hi: vec![i8::MIN; n],
        }
    }

    pub(super) fn reset(&mut self) {
        self.lo.fill(i8::MAX);
        self.hi.fill(i8::MIN);
    }

    /// The value of voxel `i` whose running mean is `mean` (see the module docs).
    #[inline]
    pub(super) fn resolve(&self, i: usize, mean: f32) -> f32 {
        let lo = self.lo[i];
        if self.hi[i] >= CONFLICT && lo <= -CONFLICT {
            f32::from(lo) / STEPS
        } else {
            mean
        }
    }
}

/// An observation (voxel units, within `[−BEHIND, truncation]`) in 1/[`STEPS`] voxel,
/// rounded half up: shifted positive so that the truncating conversion (one SSE2
/// instruction; `f32::round` is a library call without SSE4.1) is the floor.
#[inline]
pub(super) fn quantize(obs: f32) -> i8 {
    (((obs * STEPS + 128.5) as i32) - 128).clamp(-127, 127) as i8
}

/// Records one observation of a voxel.
#[inline]
pub(super) fn record(lo: &mut i8, hi: &mut i8, obs: f32) {
    let q = quantize(obs);
    *lo = (*lo).min(q);
    *hi = (*hi).max(q);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::camera::{Intrinsics, Pose};
    use crate::scan::depth::DepthFrame;
    use crate::scan::fusion::TsdfVolume;
    use crate::scan::fusion::tests::{plane_hit, render_analytic};

    /// A frame of a plane square to the camera `dist` metres away: every pixel reads
    /// `dist` (z-depth).
    fn flat(intr: &Intrinsics, dist: f32) -> DepthFrame {
        let z = vec![dist; intr.pixel_count()];
        DepthFrame::from_metres(intr.width, intr.height, &z, 10000.0, 6.0).unwrap()
    }

    /// The column of voxels (16, 16, ·) of a 32³ unit cube after views of a plate at
    /// z = 0.49 (0.18 voxel above the centre of voxel 15), three from above and one
    /// from below.
    fn plate_column(fine: bool) -> Vec<f32> {
        let mut vol = TsdfVolume::new([0.0; 3], [1.0; 3], [32; 3], 3.0).unwrap();
        if fine {
            vol.fine_fusion();
        }
        let intr = Intrinsics::kinect();
        let plate = 0.49;
        let mut view = |eye_z: f32| {
            let pose =
                Pose::look_at([0.5, 0.5, eye_z], [0.5, 0.5, plate], [0.0, 1.0, 0.0]).unwrap();
            vol.integrate(&flat(&intr, (eye_z - plate).abs()), &intr, &pose)
                .unwrap();
        };
        for _ in 0..3 {
            view(2.0);
        }
        view(-1.0);
        let g = vol.to_sdf_grid();
        (0..32).map(|k| *g.get(16, 16, k)).collect()
    }

    #[test]
    fn a_plate_thinner_than_a_voxel_seen_from_both_sides_is_kept_with_the_space_around_it() {
        let c = plate_column(true);
        // Voxel 15 (0.18 below the plate) is on it (the views from above and below
        // disagree by less than half a voxel: the mean); voxel 16 (0.82 above) was
        // seen 0.82 in front from above and 0.82 behind from below: inside the part.
        assert!((c[16] + 0.82).abs() < 0.05, "{c:?}");
        assert!(c[15].abs() < 0.2, "{c:?}");
        // The free space on both sides is what the views in front of it measured.
        assert!(
            (c[14] - 1.18).abs() < 0.05 && (c[17] - 1.82).abs() < 0.05,
            "{c:?}"
        );
        assert!(c[..14].iter().chain(&c[18..]).all(|&v| v >= 2.0), "{c:?}");
        // One part: a single run of voxels at or below zero (voxel 15 is the mean of
        // three views from above, 0.18 behind, and one from below), a sign change
        // either side.
        let inside: Vec<usize> = (0..32).filter(|&k| c[k] <= 0.0).collect();
        assert_eq!(inside, [15, 16], "{c:?}");

        // The plain average thickens the plate into the free space below it: the
        // views from above average their readings 1.18 and 2.18 voxels behind the
        // plate with what the view from below measured there (1.18 and 2.18 in
        // front), so voxel 14 comes out inside and voxel 13 unknown (≤ −1).
        let plain = plate_column(false);
        assert!(plain[14] < 0.0 && plain[13] <= -1.0, "{plain:?}");
    }

    /// A 32³ unit cube with a plane through its centre whose normal is 70° from the
    /// direction to the camera (seen at a grazing 20°), one view; per voxel near the
    /// image centre, its fused value and its signed distance to the plane (voxels).
    fn grazing_plane(fine: bool) -> Vec<(f32, f32)> {
        let mut vol = TsdfVolume::new([0.0; 3], [1.0; 3], [32; 3], 3.0).unwrap();
        if fine {
            vol.fine_fusion();
        }
        let intr = Intrinsics::kinect();
        let (c, eye) = ([0.5f32; 3], [0.5, 0.5, 2.0]);
        let a = 70f32.to_radians();
        let n = [a.sin(), 0.0, a.cos()];
        let pose = Pose::look_at(eye, c, [0.0, 1.0, 0.0]).unwrap();
        let frame = render_analytic(&intr, &pose, 10000.0, plane_hit(c, n));
        vol.integrate(&frame, &intr, &pose).unwrap();
        let g = vol.to_sdf_grid();
        let mut out = Vec::new();
        for k in 0..32 {
            for j in 12..20 {
                for i in 12..20 {
                    let p = vol.voxel_center(i, j, k);
                    let e = crate::vec3::dot(n, crate::vec3::sub(p, c)) * 32.0;
                    out.push((*g.get(i, j, k), e));
                }
            }
        }
        out
    }

    #[test]
    fn a_surface_seen_at_a_grazing_angle_keeps_the_voxels_just_behind_it() {
        // Just behind the plane (0.1 to 0.5 voxel): the tangent-plane distance.
        let fine = grazing_plane(true);
        let behind: Vec<_> = fine
            .iter()
            .filter(|(_, e)| (-0.5..-0.1).contains(e))
            .collect();
        assert!(behind.len() > 20, "{}", behind.len());
        for (v, e) in &behind {
            assert!((v - e).abs() < 0.1, "{v} at {e}");
        }
        // And just in front of it, no longer the projective distance, 2.9× as far.
        for (v, e) in fine.iter().filter(|(_, e)| (0.1..0.5).contains(e)) {
            assert!((v - e).abs() < 0.1, "{v} at {e}");
        }
        // The projective distance puts those from 0.4 voxel behind beyond −1:
        // unknown by the scan convention, so the seen surface has no inside there.
        let plain = grazing_plane(false);
        let deep: Vec<_> = plain
            .iter()
            .filter(|(_, e)| (-0.5..-0.4).contains(e))
            .collect();
        assert!(
            deep.len() > 10 && deep.iter().all(|(v, _)| *v <= -1.0),
            "{deep:?}"
        );
    }

    #[test]
    fn extremes_resolve_only_when_both_sides_are_far_enough() {
        let mut e = Extremes::new(3);
        for (i, obs) in [(0, 0.3), (0, -0.4), (1, 0.6), (1, -0.7), (2, 3.0)] {
            let (lo, hi) = (&mut e.lo[i], &mut e.hi[i]);
            record(lo, hi, obs);
        }
        assert_eq!(e.resolve(0, -0.05), -0.05);
        assert!((e.resolve(1, -0.05) + 0.6875).abs() < 1e-6);
        assert_eq!(e.resolve(2, 3.0), 3.0);
        e.reset();
        assert_eq!((e.lo[1], e.hi[1]), (i8::MAX, i8::MIN));
    }
}
