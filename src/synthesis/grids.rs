//! Dense-grid helpers of the synthesis: the ×2 upsampling that initialises a level,
//! the near-surface mask that selects the voxels to synthesize, and index lists.

use rayon::prelude::*;

/// Interpolation of one axis of a ×2 upsampling: for every fine index, the two coarse
/// indices and the weight of the second, exactly as [`Grid::sample_trilinear`] computes
/// them for [`Grid::resample_distance`] (voxel centres at `i + 0.5`, clamped to the
/// border).
///
/// [`Grid::sample_trilinear`]: crate::grid::Grid::sample_trilinear
/// [`Grid::resample_distance`]: crate::grid::Grid::resample_distance
fn axis_weights(coarse: usize) -> Vec<(usize, usize, f32)> {
    let max = (coarse - 1) as f32;
    (0..2 * coarse)
        .map(|x| {
            let p = (x as f32 + 0.5) * 0.5;
            let c = (p - 0.5).clamp(0.0, max);
            let f = c.floor();
            let i0 = f as usize;
            (i0, (i0 + 1).min(coarse - 1), c - f)
        })
        .collect()
}

/// Upsamples a `coarse`³ distance field to `(2·coarse)³`: trilinear, distances doubled
/// (voxel units of the finer grid) and clamped at `truncation`. Separable, and equal to
/// `Grid::resample_distance([2·coarse; 3], truncation)` (the same operations in the same
/// order).
pub(crate) fn upsample2(src: &[f32], coarse: usize, truncation: f32) -> Vec<f32> {
    let d = coarse;
    let f = 2 * d;
    debug_assert_eq!(src.len(), d * d * d);
    let w = axis_weights(d);
    // Along x: (f, d, d).
    let mut ax = vec![0.0f32; f * d * d];
    ax.par_chunks_mut(f).enumerate().for_each(|(row, out)| {
        let s = &src[row * d..][..d];
        for (o, &(i0, i1, t)) in out.iter_mut().zip(&w) {
            *o = s[i0] * (1.0 - t) + s[i1] * t;
        }
    });
    // Along y: (f, f, d).
    let mut ay = vec![0.0f32; f * f * d];
    ay.par_chunks_mut(f * f).enumerate().for_each(|(z, plane)| {
        let s = &ax[z * f * d..][..f * d];
        for (y, &(i0, i1, t)) in w.iter().enumerate() {
            let (r0, r1) = (&s[i0 * f..][..f], &s[i1 * f..][..f]);
            for ((o, &a), &b) in plane[y * f..][..f].iter_mut().zip(r0).zip(r1) {
                *o = a * (1.0 - t) + b * t;
            }
        }
    });
    drop(ax);
    // Along z, then the unit change and the truncation: (f, f, f).
    let mut out = vec![0.0f32; f * f * f];
    out.par_chunks_mut(f * f).enumerate().for_each(|(z, plane)| {
        let (i0, i1, t) = w[z];
        let (p0, p1) = (&ay[i0 * f * f..][..f * f], &ay[i1 * f * f..][..f * f]);
        for ((o, &a), &b) in plane.iter_mut().zip(p0).zip(p1) {
            *o = ((a * (1.0 - t) + b * t) * 2.0).min(truncation);
        }
    });
    out
}

const BELOW: u8 = 1;
const ABOVE: u8 = 2;

/// `dst` = the flags of `src` dilated by `radius` along the axis whose index stride is
/// `stride` (1, dim or dim²) in a `dim`³ grid. Positions outside the grid count as
/// [`ABOVE`] (the outside is far from any surface).
fn dilate_axis(src: &[u8], dst: &mut [u8], dim: usize, stride: usize, radius: usize) {
    // A run is `stride` contiguous voxels sharing the axis coordinate; a period holds
    // the `dim` runs of one line bundle.
    let period = stride * dim;
    dst.par_chunks_mut(period)
        .zip(src.par_chunks(period))
        .for_each(|(o, s)| {
            if stride == 1 {
                // One row: OR of shifted copies.
                o.copy_from_slice(s);
                for k in 1..=radius.min(dim - 1) {
                    for (ov, &sv) in o[k..].iter_mut().zip(&s[..dim - k]) {
                        *ov |= sv;
                    }
                    for (ov, &sv) in o[..dim - k].iter_mut().zip(&s[k..]) {
                        *ov |= sv;
                    }
                }
                for x in (0..radius.min(dim)).chain(dim.saturating_sub(radius)..dim) {
                    o[x] |= ABOVE;
                }
                return;
            }
            for c in 0..dim {
                let run = &mut o[c * stride..][..stride];
                run.copy_from_slice(&s[c * stride..][..stride]);
                for k in c.saturating_sub(radius)..=(c + radius).min(dim - 1) {
                    if k == c {
                        continue;
                    }
                    for (ov, &sv) in run.iter_mut().zip(&s[k * stride..][..stride]) {
                        *ov |= sv;
                    }
                }
                if c < radius || c + radius >= dim {
                    for ov in run.iter_mut() {
                        *ov |= ABOVE;
                    }
                }
            }
        });
}

/// The near-surface voxels of a `dim`³ DF: those whose `(2·radius + 1)³` neighbourhood
/// holds a value below `band` and a value at or above `iso` (with `band = iso`: the
/// neighbourhood touches the isosurface). Outside the grid counts as far (at or above
/// `iso`). Returns one flag per voxel (x fastest).
pub(crate) fn near_surface(
    values: &[f32],
    dim: usize,
    radius: usize,
    band: f32,
    iso: f32,
) -> Vec<bool> {
    let mut a: Vec<u8> = values
        .par_iter()
        .map(|&v| (if v < band { BELOW } else { 0 }) | (if v >= iso { ABOVE } else { 0 }))
        .collect();
    let mut b = vec![0u8; a.len()];
    dilate_axis(&a, &mut b, dim, 1, radius);
    dilate_axis(&b, &mut a, dim, dim, radius);
    dilate_axis(&a, &mut b, dim, dim * dim, radius);
    b.into_par_iter().map(|f| f == BELOW | ABOVE).collect()
}

/// Linear indices of the set flags, in order.
pub(crate) fn flagged(mask: &[bool]) -> Vec<u32> {
    const CHUNK: usize = 1 << 16;
    let parts: Vec<Vec<u32>> = mask
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, m)| {
            m.iter()
                .enumerate()
                .filter_map(|(i, &f)| f.then_some((c * CHUNK + i) as u32))
                .collect()
        })
        .collect();
    parts.concat()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn upsample2_equals_resample_distance() {
        for d in [1usize, 2, 6] {
            let mut rng = crate::rng::Rng::new(5);
            let g = Grid::from_vec(
                [d; 3],
                (0..d * d * d).map(|_| rng.range(0.0, 3.0)).collect(),
            )
            .unwrap();
            let a = upsample2(g.data(), d, 3.0);
            let b = g.resample_distance([2 * d; 3], 3.0);
            assert_eq!(a.as_slice(), b.data(), "d = {d}");
        }
    }

    #[test]
    fn near_surface_is_the_brute_force_neighbourhood_test() {
        let d = 9;
        let mut rng = crate::rng::Rng::new(11);
        // Mostly far, a few near values.
        let v: Vec<f32> = (0..d * d * d)
            .map(|_| {
                if rng.chance(0.03) {
                    rng.range(0.0, 1.0)
                } else if rng.chance(0.05) {
                    rng.range(1.0, 2.0)
                } else {
                    3.0
                }
            })
            .collect();
        for (radius, band) in [(2usize, 1.0f32), (1, 1.0), (2, 2.0), (0, 1.5)] {
            let m = near_surface(&v, d, radius, band, 1.0);
            let r = radius as isize;
            for z in 0..d {
                for y in 0..d {
                    for x in 0..d {
                        let (mut lo, mut hi) = (false, false);
                        for dz in -r..=r {
                            for dy in -r..=r {
                                for dx in -r..=r {
                                    let (a, b, c) =
                                        (x as isize + dx, y as isize + dy, z as isize + dz);
                                    let inside = [a, b, c].iter().all(|&q| (0..d as isize).contains(&q));
                                    let val = if inside {
                                        v[(c as usize * d + b as usize) * d + a as usize]
                                    } else {
                                        3.0
                                    };
                                    lo |= val < band;
                                    hi |= val >= 1.0;
                                }
                            }
                        }
                        assert_eq!(m[(z * d + y) * d + x], lo && hi, "({x},{y},{z}) r={radius}");
                    }
                }
            }
        }
    }

    #[test]
    fn flagged_lists_set_flags_in_order() {
        let mut m = vec![false; 200_000];
        for i in [0usize, 7, 65_535, 65_536, 131_073, 199_999] {
            m[i] = true;
        }
        assert_eq!(flagged(&m), vec![0, 7, 65_535, 65_536, 131_073, 199_999]);
    }
}
