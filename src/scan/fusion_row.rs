//! The inner loop of [`super::fusion::TsdfVolume`]'s integration: one row of voxels
//! (fixed `j`, `k`; `i` in the frustum-clipped span) projected into the frame and
//! updated, four voxels at a time with SSE2 on x86-64 (part of that architecture's
//! baseline), one at a time elsewhere and for images of more than 2²⁴ pixels. Both
//! paths do the same IEEE operations in the same order as the scalar definition, so
//! they give the same bits (tested against a voxel-by-voxel reference in
//! `scan::tests`).
//!
//! Per voxel `i` of a row whose voxel 0 is at camera-space `b`: `z = b.z + i·step.z`,
//! `u = (b.x + i·step.x)·fx·(1/z) + cx + ½` (and `v` alike), the nearest pixel
//! `⌊v⌋·width + ⌊u⌋` when `z > 0` and the pixel is in the image; the pixel's entry `d`
//! in the frame's [`pixel_depths`] gives `sdf = (d − z)·(1/unit)`, and the voxel is
//! updated with `min(sdf, truncation)` when `sdf ≥ −behind` (the truncation, or one
//! voxel in the thin-part mode, whose extremes it records: [`super::fine`]) and (for a free ray,
//! `d = +∞`) `z ≤ depth_max`: `t ← (t·w + obs)·(1/(w + 1))`, `w ← min(w + 1, cap)`.

use super::depth::{DepthFrame, max_valid_raw};
use super::fusion::EmptyPixels;

/// A frame's per-pixel depths as the fusion reads them (row-major, plus one entry for
/// voxels outside the image): a reading's metres (`raw · (1 / depth_scale)`), `+∞`
/// where the ray is free up to `depth_max` (an empty pixel carved as free), `−∞` where
/// nothing is known (an empty pixel left unknown; the extra entry).
pub(super) fn pixel_depths(frame: &DepthFrame, empty: EmptyPixels<'_>) -> Vec<f32> {
    let inv_scale = 1.0 / frame.depth_scale;
    let max_raw = max_valid_raw(frame.depth_scale, frame.depth_max);
    let mut out = Vec::with_capacity(frame.depth.len() + 1);
    out.extend(frame.depth.iter().enumerate().map(|(p, &raw)| {
        if raw != 0 && raw <= max_raw {
            raw as f32 * inv_scale
        } else {
            let free = match empty {
                EmptyPixels::Unknown => false,
                EmptyPixels::Free => true,
                EmptyPixels::FreeWhere(m) => m[p],
            };
            if free {
                f32::INFINITY
            } else {
                f32::NEG_INFINITY
            }
        }
    }));
    out.push(f32::NEG_INFINITY);
    out
}

/// What one frame's projection into one volume needs, per row the same.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowSetup {
    /// Camera-space step per voxel along x.
    pub step: [f32; 3],
    pub fx: f32,
    pub fy: f32,
    /// `cx + ½`, `cy + ½` (nearest pixel by truncation).
    pub cu: f32,
    pub cv: f32,
    pub width: usize,
    pub height: usize,
    pub inv_unit: f32,
    pub truncation: f32,
    /// Readings farther than this behind the surface leave a voxel alone (voxel units).
    pub behind: f32,
    /// With grazing-angle scales: how far a scaled distance may move from the
    /// projective one (voxel units).
    pub slack: f32,
    pub depth_max: f32,
    pub max_weight: u16,
}

/// Counts of one row (or slice) for [`super::fusion::FrameStats`].
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RowCounts {
    pub in_frustum: usize,
    pub occluded: usize,
    pub updated: usize,
    pub near_surface: usize,
}

/// What a row reads per pixel: [`pixel_depths`], and in the fine-level mode the scales
/// of the readings' distances ([`super::fine::grazing_scales`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Table<'a> {
    pub depths: &'a [f32],
    pub scales: Option<&'a [f32]>,
}

/// The thin-part extremes (lowest, highest) of a row's voxels, when the volume keeps
/// them.
pub(super) type RowExtremes<'a> = Option<(&'a mut [i8], &'a mut [i8])>;

/// Fuses the voxels `i0, i0 + 1, …` of one row (`tsdf` and `weight` are their slots,
/// `ext` their extremes) whose voxel 0 lies at camera-space `b`; `depths` is
/// [`pixel_depths`].
#[allow(clippy::too_many_arguments)]
pub(super) fn fuse_row(
    s: &RowSetup,
    b: [f32; 3],
    i0: usize,
    tsdf: &mut [f32],
    weight: &mut [u16],
    mut ext: RowExtremes<'_>,
    table: Table<'_>,
    counts: &mut RowCounts,
) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    if s.width * s.height < 1 << 24 {
        let mut fi = i0 as f32;
        for (c, (t, w)) in tsdf.chunks_mut(4).zip(weight.chunks_mut(4)).enumerate() {
            let e = ext
                .as_mut()
                .map(|(lo, hi)| (&mut lo[4 * c..], &mut hi[4 * c..]));
            // SAFETY: SSE2 is enabled for this build (the cfg above), so the
            // target-feature function is sound to call.
            unsafe { sse2::fuse4(s, b, fi, t, w, e, table, counts) };
            fi += 4.0;
        }
        return;
    }
    fuse_row_scalar(s, b, i0, tsdf, weight, ext, table, counts);
}

/// [`fuse_row`] one voxel at a time.
#[allow(clippy::too_many_arguments)]
pub(super) fn fuse_row_scalar(
    s: &RowSetup,
    b: [f32; 3],
    i0: usize,
    tsdf: &mut [f32],
    weight: &mut [u16],
    mut ext: RowExtremes<'_>,
    table: Table<'_>,
    counts: &mut RowCounts,
) {
    let depths = table.depths;
    let (wf, hf) = (s.width as f32, s.height as f32);
    let outside = s.width * s.height;
    for (q, (t, w)) in tsdf.iter_mut().zip(weight.iter_mut()).enumerate() {
        let fi = (i0 + q) as f32;
        let z = b[2] + fi * s.step[2];
        let iz = 1.0 / z;
        let uf = (b[0] + fi * s.step[0]) * s.fx * iz + s.cu;
        let vf = (b[1] + fi * s.step[1]) * s.fy * iz + s.cv;
        let inside = z > 0.0 && uf >= 0.0 && vf >= 0.0 && uf < wf && vf < hf;
        let p = if inside {
            vf as usize * s.width + uf as usize
        } else {
            outside
        };
        counts.in_frustum += inside as usize;
        let d = depths[p];
        let mut sdf = (d - z) * s.inv_unit;
        if let Some(sc) = table.scales {
            sdf = (sdf * sc[p]).max(sdf - s.slack).min(sdf + s.slack);
        }
        if sdf < -s.behind {
            counts.occluded += (d > f32::NEG_INFINITY) as usize;
            continue;
        }
        if d == f32::INFINITY && z > s.depth_max {
            continue;
        }
        let obs = sdf.min(s.truncation);
        counts.updated += 1;
        counts.near_surface += (obs < s.truncation) as usize;
        let wt = *w as f32;
        *t = (*t * wt + obs) * (1.0 / (wt + 1.0));
        *w = w.saturating_add(1).min(s.max_weight);
        if let Some((lo, hi)) = ext.as_mut() {
            super::fine::record(&mut lo[q], &mut hi[q], obs);
        }
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use std::arch::x86_64::*;

    use super::{RowCounts, RowExtremes, RowSetup, Table};

    /// Up to four voxels (`t.len()` of them) from x index `fi` (an exact integer):
    /// the operations of [`super::fuse_row_scalar`] lane by lane.
    #[inline]
    #[target_feature(enable = "sse2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fuse4(
        s: &RowSetup,
        b: [f32; 3],
        fi: f32,
        t: &mut [f32],
        w: &mut [u16],
        ext: RowExtremes<'_>,
        table: Table<'_>,
        counts: &mut RowCounts,
    ) {
        let depths = table.depths;
        let n = t.len().min(w.len()).min(4);
        let fi = _mm_add_ps(_mm_set1_ps(fi), _mm_set_ps(3.0, 2.0, 1.0, 0.0));
        let z = _mm_add_ps(_mm_set1_ps(b[2]), _mm_mul_ps(fi, _mm_set1_ps(s.step[2])));
        let iz = _mm_div_ps(_mm_set1_ps(1.0), z);
        let xa = _mm_add_ps(_mm_set1_ps(b[0]), _mm_mul_ps(fi, _mm_set1_ps(s.step[0])));
        let ya = _mm_add_ps(_mm_set1_ps(b[1]), _mm_mul_ps(fi, _mm_set1_ps(s.step[1])));
        let uf = _mm_add_ps(
            _mm_mul_ps(_mm_mul_ps(xa, _mm_set1_ps(s.fx)), iz),
            _mm_set1_ps(s.cu),
        );
        let vf = _mm_add_ps(
            _mm_mul_ps(_mm_mul_ps(ya, _mm_set1_ps(s.fy)), iz),
            _mm_set1_ps(s.cv),
        );
        let zero = _mm_setzero_ps();
        let (wf, hf) = (_mm_set1_ps(s.width as f32), _mm_set1_ps(s.height as f32));
        let inside = _mm_and_ps(
            _mm_and_ps(
                _mm_cmpgt_ps(z, zero),
                _mm_and_ps(_mm_cmpge_ps(uf, zero), _mm_cmpge_ps(vf, zero)),
            ),
            _mm_and_ps(_mm_cmplt_ps(uf, wf), _mm_cmplt_ps(vf, hf)),
        );
        // Inside, 0 ≤ u < width and 0 ≤ v < height: truncation is the floor, and the
        // pixel index (below 2²⁴) is exact in f32.
        let ui = _mm_cvttps_epi32(_mm_and_ps(uf, inside));
        let vi = _mm_cvttps_epi32(_mm_and_ps(vf, inside));
        let p = _mm_cvttps_epi32(_mm_add_ps(
            _mm_mul_ps(_mm_cvtepi32_ps(vi), wf),
            _mm_cvtepi32_ps(ui),
        ));
        let live = (1i32 << n) - 1;
        let inside_bits = _mm_movemask_ps(inside);
        let outside = s.width * s.height;
        let pixel = |lane: i32, v: i32| {
            if inside_bits >> lane & 1 != 0 {
                v as usize
            } else {
                outside
            }
        };
        let p = [
            pixel(0, _mm_cvtsi128_si32(p)),
            pixel(1, _mm_cvtsi128_si32(_mm_shuffle_epi32::<1>(p))),
            pixel(2, _mm_cvtsi128_si32(_mm_shuffle_epi32::<2>(p))),
            pixel(3, _mm_cvtsi128_si32(_mm_shuffle_epi32::<3>(p))),
        ];
        let d = _mm_set_ps(depths[p[3]], depths[p[2]], depths[p[1]], depths[p[0]]);
        let mut sdf = _mm_mul_ps(_mm_sub_ps(d, z), _mm_set1_ps(s.inv_unit));
        if let Some(sc) = table.scales {
            let scaled = _mm_mul_ps(sdf, _mm_set_ps(sc[p[3]], sc[p[2]], sc[p[1]], sc[p[0]]));
            let slack = _mm_set1_ps(s.slack);
            sdf = _mm_min_ps(
                _mm_max_ps(scaled, _mm_sub_ps(sdf, slack)),
                _mm_add_ps(sdf, slack),
            );
        }
        let neg_behind = _mm_set1_ps(-s.behind);
        let ok = _mm_and_ps(
            _mm_cmpge_ps(sdf, neg_behind),
            _mm_or_ps(
                _mm_cmple_ps(z, _mm_set1_ps(s.depth_max)),
                _mm_cmplt_ps(d, _mm_set1_ps(f32::INFINITY)),
            ),
        );
        let obs = _mm_min_ps(sdf, _mm_set1_ps(s.truncation));
        let ok_bits = _mm_movemask_ps(ok) & live;
        let occluded = _mm_and_ps(
            _mm_cmplt_ps(sdf, neg_behind),
            _mm_cmpgt_ps(d, _mm_set1_ps(f32::NEG_INFINITY)),
        );
        let near = _mm_cmplt_ps(obs, _mm_set1_ps(s.truncation));
        counts.in_frustum += (inside_bits & live).count_ones() as usize;
        counts.occluded += (_mm_movemask_ps(occluded) & live).count_ones() as usize;
        counts.updated += ok_bits.count_ones() as usize;
        counts.near_surface += (_mm_movemask_ps(near) & ok_bits).count_ones() as usize;
        if ok_bits == 0 {
            return;
        }
        let wt = |k: usize| if k < n { i32::from(w[k]) } else { 0 };
        let tv = |k: usize| if k < n { t[k] } else { 0.0 };
        let wt = _mm_cvtepi32_ps(_mm_set_epi32(wt(3), wt(2), wt(1), wt(0)));
        let tv = _mm_set_ps(tv(3), tv(2), tv(1), tv(0));
        let new = _mm_mul_ps(
            _mm_add_ps(_mm_mul_ps(tv, wt), obs),
            _mm_div_ps(_mm_set1_ps(1.0), _mm_add_ps(wt, _mm_set1_ps(1.0))),
        );
        let new = [
            _mm_cvtss_f32(new),
            _mm_cvtss_f32(_mm_shuffle_ps::<0b01_01_01_01>(new, new)),
            _mm_cvtss_f32(_mm_shuffle_ps::<0b10_10_10_10>(new, new)),
            _mm_cvtss_f32(_mm_shuffle_ps::<0b11_11_11_11>(new, new)),
        ];
        for k in 0..n {
            if ok_bits >> k & 1 != 0 {
                t[k] = new[k];
                w[k] = w[k].saturating_add(1).min(s.max_weight);
            }
        }
        if let Some((lo, hi)) = ext {
            let mut o = [0.0f32; 4];
            // SAFETY: `o` holds four f32s; the store is unaligned.
            unsafe { _mm_storeu_ps(o.as_mut_ptr(), obs) };
            for k in 0..n {
                if ok_bits >> k & 1 != 0 {
                    super::super::fine::record(&mut lo[k], &mut hi[k], o[k]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn four_at_a_time_gives_the_bits_of_one_at_a_time() {
        let mut rng = Rng::new(5);
        let (width, height) = (64, 48);
        let depths: Vec<f32> = (0..=width * height)
            .map(|p| match rng.f32() {
                _ if p == width * height => f32::NEG_INFINITY,
                x if x < 0.1 => f32::NEG_INFINITY,
                x if x < 0.2 => f32::INFINITY,
                _ => rng.range(0.3, 3.0),
            })
            .collect();
        let mut changed = 0;
        for case in 0..400 {
            let s = RowSetup {
                step: [
                    rng.range(-0.02, 0.02),
                    rng.range(-0.01, 0.01),
                    rng.range(-0.03, 0.03),
                ],
                fx: rng.range(30.0, 80.0),
                fy: rng.range(30.0, 80.0),
                cu: rng.range(20.0, 44.0),
                cv: rng.range(14.0, 34.0),
                width,
                height,
                inv_unit: 1.0 / rng.range(0.01, 0.05),
                truncation: 3.0,
                behind: if case % 2 == 0 { 3.0 } else { 1.0 },
                slack: rng.range(0.5, 2.0),
                depth_max: rng.range(1.0, 3.0),
                max_weight: rng.int(1, 5) as u16,
            };
            let b = [
                rng.range(-0.4, 0.4),
                rng.range(-0.3, 0.3),
                rng.range(-0.2, 2.5),
            ];
            let n = rng.int(0, 41) as usize;
            let i0 = rng.int(0, 8) as usize;
            let t: Vec<f32> = (0..n).map(|_| rng.range(-3.0, 3.0)).collect();
            let w: Vec<u16> = (0..n).map(|_| rng.int(0, 6) as u16).collect();
            let (mut t1, mut w1, mut c1) = (t.clone(), w.clone(), RowCounts::default());
            let (mut t2, mut w2, mut c2) = (t.clone(), w.clone(), RowCounts::default());
            // The thin-part extremes in every other case of each behind band.
            let thin = case % 4 >= 2;
            let e: Vec<i8> = (0..n).map(|_| rng.int(-40, 40) as i8).collect();
            let (mut lo1, mut hi1) = (e.clone(), e.clone());
            let (mut lo2, mut hi2) = (e.clone(), e);
            let e1 = thin.then_some((&mut lo1[..], &mut hi1[..]));
            let e2 = thin.then_some((&mut lo2[..], &mut hi2[..]));
            // Scales in every other case too.
            let scales: Vec<f32> = depths.iter().map(|_| rng.range(0.25, 1.2)).collect();
            let table = Table {
                depths: &depths,
                scales: (case % 8 >= 4).then_some(&scales[..]),
            };
            fuse_row(&s, b, i0, &mut t1, &mut w1, e1, table, &mut c1);
            fuse_row_scalar(&s, b, i0, &mut t2, &mut w2, e2, table, &mut c2);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&t1), bits(&t2), "case {case}");
            assert_eq!(w1, w2, "case {case}");
            assert_eq!((&lo1, &hi1), (&lo2, &hi2), "case {case}");
            let c = |c: RowCounts| (c.in_frustum, c.occluded, c.updated, c.near_surface);
            assert_eq!(c(c1), c(c2), "case {case}");
            changed += c1.updated;
        }
        assert!(changed > 2000, "{changed}");
    }
}
