//! Grid helpers of the synthesis: padded copies for branch-free patch reads, the ×2
//! upsampling that initialises a level, and the near-surface mask that selects the
//! voxels to synthesize.

use rayon::prelude::*;

/// A cube grid copied into a larger one with `pad` voxels of `fill` on every side, so
/// that patches around any voxel can be read without bounds checks.
#[derive(Debug, Clone)]
pub(crate) struct Padded {
    pad: usize,
    side: usize,
    data: Vec<f32>,
}

impl Padded {
    /// Pads the `dim`³ grid `src` (x fastest).
    pub fn new(src: &[f32], dim: usize, pad: usize, fill: f32) -> Self {
        debug_assert_eq!(src.len(), dim * dim * dim);
        let side = dim + 2 * pad;
        let mut data = vec![fill; side * side * side];
        data.par_chunks_mut(side * side)
            .enumerate()
            .skip(pad)
            .take(dim)
            .for_each(|(pz, plane)| {
                let z = pz - pad;
                for y in 0..dim {
                    let dst = (y + pad) * side + pad;
                    let src_row = &src[(z * dim + y) * dim..][..dim];
                    plane[dst..dst + dim].copy_from_slice(src_row);
                }
            });
        Padded { pad, side, data }
    }

    /// Index in the padded data of the unpadded voxel `(x, y, z)`.
    #[inline]
    pub fn at(&self, x: usize, y: usize, z: usize) -> usize {
        ((z + self.pad) * self.side + y + self.pad) * self.side + x + self.pad
    }

    /// Linear offset of a displacement `(dx, dy, dz)` in the padded data.
    #[inline]
    pub fn rel(&self, dx: isize, dy: isize, dz: isize) -> isize {
        (dz * self.side as isize + dy) * self.side as isize + dx
    }

    /// The padded values.
    #[inline]
    pub fn data(&self) -> &[f32] {
        &self.data
    }
}

/// Interpolation of one axis of a ×2 upsampling: for every fine index, the two coarse
/// indices and the weight of the second, exactly as [`Grid::sample_trilinear`] computes
/// them for [`Grid::resample_distance`] (voxel centres at `i + 0.5`, clamped to the
/// border).
///
/// [`Grid::sample_trilinear`]: crate::grid::Grid::sample_trilinear
/// [`Grid::resample_distance`]: crate::grid::Grid::resample_distance
fn axis_weights(coarse: usize) -> Vec<(usize, usize, f32)> {
    let fine = 2 * coarse;
    let max = (coarse - 1) as f32;
    (0..fine)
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

/// Dilates the bit flags of a `dim`³ grid by `radius` along the axis whose index stride
/// is `stride` (1, dim or dim²). Positions outside the grid count as [`ABOVE`] (the
/// outside is far from any surface).
fn dilate_axis(src: &[u8], dim: usize, stride: usize, radius: usize) -> Vec<u8> {
    let mut out = vec![0u8; src.len()];
    if stride == 1 {
        out.par_chunks_mut(dim)
            .zip(src.par_chunks(dim))
            .for_each(|(o, s)| {
                for (x, ov) in o.iter_mut().enumerate() {
                    let lo = x.saturating_sub(radius);
                    let hi = (x + radius).min(dim - 1);
                    let mut v = if x < radius || x + radius >= dim { ABOVE } else { 0 };
                    for &sv in &s[lo..=hi] {
                        v |= sv;
                    }
                    *ov = v;
                }
            });
    } else {
        // Runs of `stride` contiguous voxels share the axis coordinate; OR whole runs.
        let period = stride * dim;
        out.par_chunks_mut(period)
            .zip(src.par_chunks(period))
            .for_each(|(o, s)| {
                for c in 0..dim {
                    let run = &mut o[c * stride..][..stride];
                    if c < radius || c + radius >= dim {
                        run.fill(ABOVE);
                    }
                    for k in c.saturating_sub(radius)..=(c + radius).min(dim - 1) {
                        for (ov, &sv) in run.iter_mut().zip(&s[k * stride..][..stride]) {
                            *ov |= sv;
                        }
                    }
                }
            });
    }
    out
}

/// The near-surface voxels of a `dim`³ DF: those whose `(2·radius + 1)³` neighbourhood
/// holds a value below `band` and a value at or above `iso` (with `band = iso`: the
/// neighbourhood touches the isosurface). Outside the grid counts as far (at or above
/// `iso`). Returns one flag per voxel (x fastest).
pub(crate) fn near_surface(values: &[f32], dim: usize, radius: usize, band: f32, iso: f32) -> Vec<bool> {
    let bits: Vec<u8> = values
        .par_iter()
        .map(|&v| (if v < band { BELOW } else { 0 }) | (if v >= iso { ABOVE } else { 0 }))
        .collect();
    let bits = dilate_axis(&bits, dim, 1, radius);
    let bits = dilate_axis(&bits, dim, dim, radius);
    let bits = dilate_axis(&bits, dim, dim * dim, radius);
    bits.into_par_iter().map(|b| b == BELOW | ABOVE).collect()
}

/// Linear indices of the set flags, in order.
pub(crate) fn flagged(mask: &[bool]) -> Vec<u32> {
    mask.iter()
        .enumerate()
        .filter_map(|(i, &m)| m.then_some(i as u32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn upsample2_equals_resample_distance() {
        let d = 6;
        let mut rng = crate::rng::Rng::new(5);
        let g = Grid::from_vec([d; 3], (0..d * d * d).map(|_| rng.range(0.0, 3.0)).collect())
            .unwrap();
        let a = upsample2(g.data(), d, 3.0);
        let b = g.resample_distance([2 * d; 3], 3.0);
        assert_eq!(a.as_slice(), b.data());
    }

    #[test]
    fn padded_reads_patches_and_fill() {
        let d = 3;
        let src: Vec<f32> = (0..27).map(|v| v as f32).collect();
        let p = Padded::new(&src, d, 2, -1.0);
        let i = p.at(1, 2, 0);
        assert_eq!(p.data()[i], 7.0);
        assert_eq!(p.data()[(i as isize + p.rel(1, 0, 1)) as usize], 17.0);
        assert_eq!(p.data()[(i as isize + p.rel(0, 1, 0)) as usize], -1.0);
        assert_eq!(p.data()[(i as isize + p.rel(-2, -2, -2)) as usize], -1.0);
    }

    #[test]
    fn near_surface_is_the_brute_force_neighbourhood_test() {
        let d = 9;
        let mut rng = crate::rng::Rng::new(11);
        // Mostly far, a few near values.
        let v: Vec<f32> = (0..d * d * d)
            .map(|_| if rng.chance(0.03) { rng.range(0.0, 1.0) } else { 3.0 })
            .collect();
        for (radius, band) in [(2usize, 1.0f32), (1, 1.0), (2, 2.0)] {
            let m = near_surface(&v, d, radius, band, 1.0);
            for z in 0..d {
                for y in 0..d {
                    for x in 0..d {
                        let (mut lo, mut hi) = (false, false);
                        let r = radius as isize;
                        for dz in -r..=r {
                            for dy in -r..=r {
                                for dx in -r..=r {
                                    let (a, b, c) =
                                        (x as isize + dx, y as isize + dy, z as isize + dz);
                                    let inside = (0..d as isize).contains(&a)
                                        && (0..d as isize).contains(&b)
                                        && (0..d as isize).contains(&c);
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
}
