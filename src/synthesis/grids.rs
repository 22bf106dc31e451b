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
    // Each coarse plane upsampled in x, then in y: (f, f, d).
    let mut ay = vec![0.0f32; f * f * d];
    ay.par_chunks_mut(f * f).enumerate().for_each_init(
        || vec![0.0f32; f * d],
        |ax, (z, plane)| {
            let s = &src[z * d * d..][..d * d];
            for (out, row) in ax.chunks_exact_mut(f).zip(s.chunks_exact(d)) {
                for (o, &(i0, i1, t)) in out.iter_mut().zip(&w) {
                    *o = row[i0] * (1.0 - t) + row[i1] * t;
                }
            }
            for (y, &(i0, i1, t)) in w.iter().enumerate() {
                let (r0, r1) = (&ax[i0 * f..][..f], &ax[i1 * f..][..f]);
                for ((o, &a), &b) in plane[y * f..][..f].iter_mut().zip(r0).zip(r1) {
                    *o = a * (1.0 - t) + b * t;
                }
            }
        },
    );
    // Along z, then the unit change and the truncation: (f, f, f).
    let mut out = vec![0.0f32; f * f * f];
    out.par_chunks_mut(f * f)
        .enumerate()
        .for_each(|(z, plane)| {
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

/// Dilates the flags of one `dim`² plane by `radius` in x (into `tmp`) and then in y
/// (into `out`). Positions outside the plane count as [`ABOVE`] (the outside is far
/// from any surface).
fn dilate_plane(bits: &[u8], tmp: &mut [u8], out: &mut [u8], dim: usize, radius: usize) {
    let r = radius.min(dim - 1);
    for (o, s) in tmp.chunks_exact_mut(dim).zip(bits.chunks_exact(dim)) {
        o.copy_from_slice(s);
        for k in 1..=r {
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
    }
    for y in 0..dim {
        let row = &mut out[y * dim..][..dim];
        row.copy_from_slice(&tmp[y * dim..][..dim]);
        for k in y.saturating_sub(radius)..=(y + radius).min(dim - 1) {
            if k != y {
                for (ov, &sv) in row.iter_mut().zip(&tmp[k * dim..][..dim]) {
                    *ov |= sv;
                }
            }
        }
        if y < radius || y + radius >= dim {
            for ov in row.iter_mut() {
                *ov |= ABOVE;
            }
        }
    }
}

/// The near-surface voxels of a `dim`³ DF: those whose `(2·radius + 1)³` neighbourhood
/// holds a value below `band` and a value at or above `iso` (with `band = iso`: the
/// neighbourhood touches the isosurface). Outside the grid counts as far (at or above
/// `iso`). Returns their linear indices (x fastest), ascending.
pub(crate) fn near_surface(
    values: &[f32],
    dim: usize,
    radius: usize,
    band: f32,
    iso: f32,
) -> Vec<u32> {
    let plane = dim * dim;
    // Per z-plane: the flags dilated in x and y, and whether any value is below `band`.
    let mut xy = vec![0u8; dim * plane];
    let below: Vec<bool> = xy
        .par_chunks_mut(plane)
        .zip(values.par_chunks(plane))
        .map_init(
            || (vec![0u8; plane], vec![0u8; plane]),
            |(bits, tmp), (out, vals)| {
                let mut any = false;
                for (b, &v) in bits.iter_mut().zip(vals) {
                    let lo = v < band;
                    any |= lo;
                    *b = (if lo { BELOW } else { 0 }) | (if v >= iso { ABOVE } else { 0 });
                }
                dilate_plane(bits, tmp, out, dim, radius);
                any
            },
        )
        .collect();
    // Per output plane: OR the planes within `radius` in z and list the voxels with both
    // flags. Planes with nothing below `band` within reach are skipped.
    let lists: Vec<Vec<u32>> = (0..dim)
        .into_par_iter()
        .map_init(
            || vec![0u8; plane],
            |acc, z| {
                let lo = z.saturating_sub(radius);
                let hi = (z + radius).min(dim - 1);
                if !below[lo..=hi].iter().any(|&b| b) {
                    return Vec::new();
                }
                acc.copy_from_slice(&xy[lo * plane..][..plane]);
                for k in lo + 1..=hi {
                    for (a, &b) in acc.iter_mut().zip(&xy[k * plane..][..plane]) {
                        *a |= b;
                    }
                }
                let edge = z < radius || z + radius >= dim;
                acc.iter()
                    .enumerate()
                    .filter(|&(_, &f)| (if edge { f | ABOVE } else { f }) == BELOW | ABOVE)
                    .map(|(i, _)| (z * plane + i) as u32)
                    .collect()
            },
        )
        .collect();
    lists.concat()
}

/// The voxels of a `dim`³ grid within Chebyshev distance `radius` of a voxel set in
/// `mask` (a separable dilation; the grid's outside is never set).
pub(crate) fn dilate_mask(mask: &[bool], dim: usize, radius: usize) -> Vec<bool> {
    debug_assert_eq!(mask.len(), dim * dim * dim);
    if radius == 0 {
        return mask.to_vec();
    }
    let plane = dim * dim;
    // Along x and y, per z-plane.
    let mut xy = vec![false; mask.len()];
    xy.par_chunks_mut(plane)
        .zip(mask.par_chunks(plane))
        .for_each_init(
            || vec![false; plane],
            |tmp, (out, src)| {
                for (o, s) in tmp.chunks_exact_mut(dim).zip(src.chunks_exact(dim)) {
                    for x in 0..dim {
                        let lo = x.saturating_sub(radius);
                        let hi = (x + radius).min(dim - 1);
                        o[x] = s[lo..=hi].iter().any(|&b| b);
                    }
                }
                for y in 0..dim {
                    let lo = y.saturating_sub(radius);
                    let hi = (y + radius).min(dim - 1);
                    let row = &mut out[y * dim..][..dim];
                    for k in lo..=hi {
                        for (o, &t) in row.iter_mut().zip(&tmp[k * dim..][..dim]) {
                            *o |= t;
                        }
                    }
                }
            },
        );
    // Along z.
    let mut out = vec![false; mask.len()];
    out.par_chunks_mut(plane).enumerate().for_each(|(z, o)| {
        let lo = z.saturating_sub(radius);
        let hi = (z + radius).min(dim - 1);
        for k in lo..=hi {
            for (a, &b) in o.iter_mut().zip(&xy[k * plane..][..plane]) {
                *a |= b;
            }
        }
    });
    out
}

/// The union of ascending, duplicate-free index lists, ascending.
pub(crate) fn union_sorted(lists: &[&[u32]]) -> Vec<u32> {
    let mut pos = vec![0usize; lists.len()];
    let mut out = Vec::with_capacity(lists.iter().map(|l| l.len()).max().unwrap_or(0));
    loop {
        let mut next = u32::MAX;
        let mut any = false;
        for (l, &p) in lists.iter().zip(&pos) {
            if let Some(&v) = l.get(p) {
                any = true;
                next = next.min(v);
            }
        }
        if !any {
            return out;
        }
        out.push(next);
        for (l, p) in lists.iter().zip(pos.iter_mut()) {
            if l.get(*p) == Some(&next) {
                *p += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn dilate_mask_equals_a_brute_force_chebyshev_dilation() {
        let dim = 9;
        let mut mask = vec![false; dim * dim * dim];
        for &(x, y, z) in &[(0usize, 0usize, 0usize), (4, 5, 3), (8, 2, 7)] {
            mask[(z * dim + y) * dim + x] = true;
        }
        for radius in 0..3 {
            let got = dilate_mask(&mask, dim, radius);
            for i in 0..mask.len() {
                let p = [i % dim, (i / dim) % dim, i / (dim * dim)];
                let want = (0..mask.len()).any(|j| {
                    let q = [j % dim, (j / dim) % dim, j / (dim * dim)];
                    mask[j] && (0..3).all(|a| p[a].abs_diff(q[a]) <= radius)
                });
                assert_eq!(got[i], want, "radius {radius}, voxel {p:?}");
            }
        }
    }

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
            let list = near_surface(&v, d, radius, band, 1.0);
            let mut m = vec![false; d * d * d];
            for &i in &list {
                m[i as usize] = true;
            }
            assert!(list.windows(2).all(|w| w[0] < w[1]), "ascending");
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
                                    let inside =
                                        [a, b, c].iter().all(|&q| (0..d as isize).contains(&q));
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
    fn union_merges_sorted_lists() {
        let a = [1u32, 4, 9];
        let b = [0u32, 4, 10, 11];
        let c: [u32; 0] = [];
        assert_eq!(union_sorted(&[&a, &b, &c]), vec![0, 1, 4, 9, 10, 11]);
        assert_eq!(union_sorted(&[]), Vec::<u32>::new());
    }
}
