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
///
/// Only the rows near a coarse value below `truncation / 2` are interpolated: every
/// other fine row is exactly `truncation` (each interpolation step is a convex
/// combination with weights 0, ¼, ¾ or 1 whose rounding cannot fall below its smallest
/// input when that input is `truncation / 2`, which `exact_shortcut` checks, so the
/// doubled value reaches the clamp). Far from any surface, that is most of the grid.
pub(crate) fn upsample2(src: &[f32], coarse: usize, truncation: f32) -> Vec<f32> {
    let d = coarse;
    let f = 2 * d;
    debug_assert_eq!(src.len(), d * d * d);
    let w = axis_weights(d);
    let half = truncation * 0.5;
    let exact_shortcut = half * 2.0 == truncation
        && w.iter()
            .all(|&(_, _, t)| half * (1.0 - t) + half * t >= half);
    // Per coarse row (z·d + y): a value below `truncation / 2` (or all rows, without
    // the shortcut).
    let low: Vec<bool> = src
        .par_chunks(d)
        .map(|row| !exact_shortcut || row.iter().fold(false, |a, &v| a | !(v >= half)))
        .collect();
    // Per coarse plane and fine row: the fine row interpolated from the plane's rows
    // holds a value below the clamp.
    let low_ay = |z: usize, y: usize| low[z * d + w[y].0] || low[z * d + w[y].1];
    // Each coarse plane upsampled in x, then in y: (f, f, d); only the rows a fine
    // plane that is not all `truncation` reads (the plane's own low rows and those of
    // the planes beside it).
    let mut ay = vec![0.0f32; f * f * d];
    ay.par_chunks_mut(f * f).enumerate().for_each_init(
        || vec![0.0f32; f * d],
        |ax, (z, plane)| {
            let zs = z.saturating_sub(1)..=(z + 1).min(d - 1);
            let needed = |y: usize| zs.clone().any(|zn| low_ay(zn, y));
            if !(0..f).any(&needed) {
                return;
            }
            let s = &src[z * d * d..][..d * d];
            for (out, row) in ax.chunks_exact_mut(f).zip(s.chunks_exact(d)) {
                for (o, &(i0, i1, t)) in out.iter_mut().zip(&w) {
                    *o = row[i0] * (1.0 - t) + row[i1] * t;
                }
            }
            for (y, &(i0, i1, t)) in w.iter().enumerate() {
                if !needed(y) {
                    continue;
                }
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
            for (y, row) in plane.chunks_exact_mut(f).enumerate() {
                if !(low_ay(i0, y) || low_ay(i1, y)) {
                    row.fill(truncation);
                    continue;
                }
                let (r0, r1) = (&ay[(i0 * f + y) * f..][..f], &ay[(i1 * f + y) * f..][..f]);
                for ((o, &a), &b) in row.iter_mut().zip(r0).zip(r1) {
                    *o = ((a * (1.0 - t) + b * t) * 2.0).min(truncation);
                }
            }
        });
    out
}

const BELOW: u8 = 1;
const ABOVE: u8 = 2;

/// Dilates the flags of one row by `radius` in x into `out`. Positions outside the row
/// count as [`ABOVE`] (the outside is far from any surface).
fn dilate_row(bits: &[u8], out: &mut [u8], radius: usize) {
    let dim = bits.len();
    let r = radius.min(dim - 1);
    out.copy_from_slice(bits);
    for k in 1..=r {
        for (ov, &sv) in out[k..].iter_mut().zip(&bits[..dim - k]) {
            *ov |= sv;
        }
        for (ov, &sv) in out[..dim - k].iter_mut().zip(&bits[k..]) {
            *ov |= sv;
        }
    }
    for x in (0..radius.min(dim)).chain(dim.saturating_sub(radius)..dim) {
        out[x] |= ABOVE;
    }
}

/// A row (along x) whose values are all at or above `iso` and none below `band`: its
/// flags are [`ABOVE`] everywhere, dilated or not.
const ROW_FAR: u8 = 4;

/// The near-surface voxels of a `dim`³ DF: those whose `(2·radius + 1)³` neighbourhood
/// holds a value below `band` and a value at or above `iso` (with `band = iso`: the
/// neighbourhood touches the isosurface). Outside the grid counts as far (at or above
/// `iso`). Returns their linear indices (x fastest), ascending.
///
/// Rows (along x) are classified first: only the rows within `radius` (in y and z) of a
/// row holding a value below `band` can hold such a voxel, and a row that is all far
/// contributes [`ABOVE`] everywhere without being read again.
pub(crate) fn near_surface(
    values: &[f32],
    dim: usize,
    radius: usize,
    band: f32,
    iso: f32,
) -> Vec<u32> {
    let plane = dim * dim;
    // Per row (z·dim + y): BELOW if a value is below `band`, ROW_FAR if all are far.
    let rows: Vec<u8> = values
        .par_chunks(dim)
        .map(|row| {
            let below = row.iter().fold(false, |a, &v| a | (v < band));
            let near = row.iter().fold(false, |a, &v| a | !(v >= iso));
            if below {
                BELOW
            } else if near {
                0
            } else {
                ROW_FAR
            }
        })
        .collect();
    // The rows that are not all far, flagged and dilated in x.
    let mut xd = vec![0u8; dim * plane];
    xd.par_chunks_mut(plane)
        .zip(values.par_chunks(plane))
        .enumerate()
        .for_each_init(
            || vec![0u8; dim],
            |bits, (z, (out, vals))| {
                for y in 0..dim {
                    if rows[z * dim + y] == ROW_FAR {
                        continue;
                    }
                    for (b, &v) in bits.iter_mut().zip(&vals[y * dim..][..dim]) {
                        *b =
                            (if v < band { BELOW } else { 0 }) | (if v >= iso { ABOVE } else { 0 });
                    }
                    dilate_row(bits, &mut out[y * dim..][..dim], radius);
                }
            },
        );
    // Per output row: OR the rows within `radius` in y and z and list the voxels with
    // both flags. Rows with nothing below `band` within reach are skipped.
    let lists: Vec<Vec<u32>> = (0..dim)
        .into_par_iter()
        .map_init(
            || vec![0u8; dim],
            |acc, z| {
                let zs = z.saturating_sub(radius)..=(z + radius).min(dim - 1);
                let z_edge = z < radius || z + radius >= dim;
                let mut list = Vec::new();
                for y in 0..dim {
                    let ys = y.saturating_sub(radius)..=(y + radius).min(dim - 1);
                    let any_below = zs
                        .clone()
                        .any(|zn| ys.clone().any(|yn| rows[zn * dim + yn] == BELOW));
                    if !any_below {
                        continue;
                    }
                    let mut far = z_edge || y < radius || y + radius >= dim;
                    acc.fill(0);
                    for zn in zs.clone() {
                        for yn in ys.clone() {
                            let r = zn * dim + yn;
                            if rows[r] == ROW_FAR {
                                far = true;
                            } else {
                                for (a, &b) in acc.iter_mut().zip(&xd[r * dim..][..dim]) {
                                    *a |= b;
                                }
                            }
                        }
                    }
                    let extra = if far { ABOVE } else { 0 };
                    let base = (z * plane + y * dim) as u32;
                    list.extend(
                        acc.iter()
                            .enumerate()
                            .filter(|&(_, &f)| (f | extra) == BELOW | ABOVE)
                            .map(|(x, _)| base + x as u32),
                    );
                }
                list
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

    /// A `d`³ field at 3 but for a few near values (`near`: chance and upper bound, from
    /// 0) and a few middle ones (`mid`: chance and lower bound, up to 1 above it).
    fn mostly_far(seed: u64, d: usize, near: (f32, f32), mid: (f32, f32)) -> Vec<f32> {
        let mut rng = crate::rng::Rng::new(seed);
        (0..d * d * d)
            .map(|_| {
                if rng.chance(near.0) {
                    rng.range(0.0, near.1)
                } else if rng.chance(mid.0) {
                    rng.range(mid.1, mid.1 + 1.0)
                } else {
                    3.0
                }
            })
            .collect()
    }

    #[test]
    fn upsample2_of_a_mostly_far_field_equals_resample_distance() {
        // A few near values in a field at the truncation: most fine rows take the
        // shortcut, the rest are interpolated; all must match bit for bit.
        let d = 12;
        let g = Grid::from_vec([d; 3], mostly_far(9, d, (0.02, 1.6), (0.1, 1.4))).unwrap();
        for truncation in [3.0f32, 2.5, 0.7] {
            let a = upsample2(g.data(), d, truncation);
            let b = g.resample_distance([2 * d; 3], truncation);
            assert_eq!(a.as_slice(), b.data(), "truncation {truncation}");
        }
    }

    #[test]
    fn near_surface_is_the_brute_force_neighbourhood_test() {
        let d = 9;
        let v = mostly_far(11, d, (0.03, 1.0), (0.05, 1.0));
        for (radius, band) in [
            (2usize, 1.0f32),
            (1, 1.0),
            (2, 2.0),
            (0, 1.5),
            (1, 0.5),
            (3, 1.0),
        ] {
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
