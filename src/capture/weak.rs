//! Weakly supported observations: small isolated pieces of the fused surface that the
//! capture does not keep as seen surface.
//!
//! A sensor's strays (an outlier reading, a clump of flying pixels, a reflection) fuse
//! into the TSDF like the object does: a little surface with a little inside behind it,
//! floating in space. Where other rays passed through that space they carve it away
//! (the running average turns positive), but where nothing else was seen (empty pixels
//! unknown, the edge of a view) it stays and the answer would carry it as a speck. So
//! after fusion each level's observation is split into 26-connected components of its
//! *surface band* (voxels some frame updated, with a distance below one voxel: the seen
//! surface and everything fused behind it), and a component is *weak* when it is both
//!
//! - tiny in the world: at most [`weak_limit`] voxels of its level (64 at 128³, the
//!   volume of a 4×4×4-voxel clump; 8 at 64³; 2 at 32³), and
//! - tiny beside the object: under [`RELATIVE_LIMIT`] of the largest component (a
//!   capture whose every piece is tiny keeps them all).
//!
//! A weak component's voxels become unknown (not free: the capture does not know what is
//! there, it only does not trust what it saw), so the prediction decides them like any
//! unseen voxel. A real part of the object seen as a separate piece is many times larger
//! than the limit at 128³ (a leg two voxels thick and 20 tall leaves ~160 band voxels), so
//! it stays. What was removed is counted per level and reported
//! ([`super::Capture::weak`], `weak_observations` on the wire): nothing is dropped
//! silently. A TSDF the client fused itself is not touched.

use crate::conventions::UNKNOWN;
use crate::grid::Grid;
use crate::grid::rows::{self, RowBits};

/// A component under this share of the largest one may be weak.
pub const RELATIVE_LIMIT: f32 = 0.05;

/// The band voxels of a component at most this large (at level `level`) may be weak: 64
/// at 128³ scaled with the voxel volume, at least 2.
pub fn weak_limit(level: usize) -> usize {
    let s = level as f64 / 128.0;
    ((64.0 * s * s * s).round() as usize).max(2)
}

/// What the weak-observation filter removed at one level.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WeakRemoval {
    /// The level (grid side).
    pub level: usize,
    /// Components removed.
    pub components: usize,
    /// Voxels turned unknown.
    pub voxels: usize,
}

/// Whether a voxel is in the surface band: updated by a frame, distance below 1 voxel.
#[inline]
fn in_band(v: f32) -> bool {
    v != UNKNOWN && v < 1.0
}

/// Turns the weak components of `grid` (a fused TSDF of side `level`, voxel units,
/// [`UNKNOWN`] where no frame updated a voxel) unknown; returns what was removed.
pub fn remove_weak(grid: &mut Grid<f32>, level: usize) -> WeakRemoval {
    remove_weak_up_to(grid, level, weak_limit(level))
}

/// [`remove_weak`] with another size limit (band voxels) in place of [`weak_limit`].
/// The grid is a cube, as every fused level is.
pub fn remove_weak_up_to(grid: &mut Grid<f32>, level: usize, limit: usize) -> WeakRemoval {
    let components = band_components(grid);
    let size = |c: &[(u32, u32, u32)]| c.iter().map(|&(_, s, e)| (e - s) as usize).sum();
    let sizes: Vec<usize> = components.iter().map(|c| size(c)).collect();
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let mut removed = WeakRemoval {
        level,
        components: 0,
        voxels: 0,
    };
    let n = grid.dims()[0];
    let data = grid.data_mut();
    for (runs, &s) in components.iter().zip(&sizes) {
        if is_weak(s, limit, largest) {
            removed.components += 1;
            removed.voxels += s;
            for &(row, start, end) in runs {
                let i0 = row as usize * n;
                data[i0 + start as usize..i0 + end as usize].fill(UNKNOWN);
            }
        }
    }
    removed
}

/// Whether a component of `size` band voxels is weak: at most `limit` and under
/// [`RELATIVE_LIMIT`] of the `largest` one.
fn is_weak(size: usize, limit: usize, largest: usize) -> bool {
    size <= limit && (size as f32) < RELATIVE_LIMIT * largest as f32
}

/// The 26-connected components of the band voxels of the cube `grid`, each as its runs
/// along x (`(row, start, end)`, row `z·n + y`, `[start, end)`): the band packed into bit
/// rows and the runs united with the runs they touch in the neighbouring rows
/// ([`rows::components26`]); the partition is the components', whatever the order.
fn band_components(grid: &Grid<f32>) -> Vec<Vec<(u32, u32, u32)>> {
    let n = grid.dims()[0];
    assert_eq!(grid.dims(), [n; 3], "a fused level is a cube");
    let data = grid.data();
    let bits = RowBits::from_words(n, |i0, len| rows::pack(&data[i0..i0 + len], in_band));
    rows::components26(&bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 128³ grid of free space with a plate (the object: 40×40 voxels, a band three
    /// voxels deep) and a few strays.
    fn scene() -> Grid<f32> {
        let mut g = Grid::cube(128, 3.0f32);
        for x in 40..80 {
            for z in 40..80 {
                for (y, v) in [(60, 0.5), (61, -0.5), (62, -1.5)] {
                    *g.get_mut(x, y, z) = v;
                }
                for y in 63..70 {
                    *g.get_mut(x, y, z) = UNKNOWN;
                }
            }
        }
        g
    }

    #[test]
    fn a_floating_speck_goes_unknown_and_the_object_and_a_thin_part_stay() {
        let mut g = scene();
        // A speck: two voxels of band in free space, far from the plate.
        *g.get_mut(10, 10, 10) = 0.2;
        *g.get_mut(10, 11, 10) = -0.4;
        // A thin part seen apart from the plate: a rod 2×2 voxels, 20 long.
        for y in 80..100 {
            for (x, z) in [(60, 60), (61, 60), (60, 61), (61, 61)] {
                *g.get_mut(x, y, z) = -0.3;
            }
        }
        let before = g.clone();
        let r = remove_weak(&mut g, 128);
        assert_eq!(
            r,
            WeakRemoval {
                level: 128,
                components: 1,
                voxels: 2
            }
        );
        assert_eq!(*g.get(10, 10, 10), UNKNOWN);
        assert_eq!(*g.get(10, 11, 10), UNKNOWN);
        let changed = g
            .data()
            .iter()
            .zip(before.data())
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(changed, 2, "only the speck changes");
    }

    #[test]
    fn nothing_is_removed_when_every_piece_is_tiny() {
        let mut g = Grid::cube(128, 3.0f32);
        *g.get_mut(10, 10, 10) = 0.2;
        *g.get_mut(100, 100, 100) = -0.2;
        *g.get_mut(100, 101, 100) = -0.2;
        let r = remove_weak(&mut g, 128);
        assert_eq!(r.components, 0);
        assert_eq!(*g.get(10, 10, 10), 0.2);
    }

    /// The filter as first written: the components by breadth-first search over the 26
    /// neighbours.
    fn remove_weak_by_search(grid: &mut Grid<f32>, level: usize, limit: usize) -> WeakRemoval {
        use crate::conventions::{linear_index, unlinear_index};
        let dims = grid.dims();
        let data = grid.data();
        let mut label = vec![u32::MAX; data.len()];
        let mut sizes: Vec<usize> = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        for start in 0..data.len() {
            if label[start] != u32::MAX || !in_band(data[start]) {
                continue;
            }
            let id = sizes.len() as u32;
            label[start] = id;
            queue.push_back(start);
            let mut size = 0;
            while let Some(i) = queue.pop_front() {
                size += 1;
                let [x, y, z] = unlinear_index(dims, i);
                for (dx, dy, dz) in (0..27).map(|n| (n % 3 - 1, n / 3 % 3 - 1, n / 9 - 1)) {
                    let (a, b, c) = (x as i64 + dx, y as i64 + dy, z as i64 + dz);
                    if a < 0 || b < 0 || c < 0 {
                        continue;
                    }
                    let (a, b, c) = (a as usize, b as usize, c as usize);
                    if a >= dims[0] || b >= dims[1] || c >= dims[2] {
                        continue;
                    }
                    let j = linear_index(dims, a, b, c);
                    if label[j] == u32::MAX && in_band(data[j]) {
                        label[j] = id;
                        queue.push_back(j);
                    }
                }
            }
            sizes.push(size);
        }
        let largest = sizes.iter().copied().max().unwrap_or(0);
        let weak: Vec<bool> = sizes.iter().map(|&s| is_weak(s, limit, largest)).collect();
        let mut removed = WeakRemoval {
            level,
            components: weak.iter().filter(|&&w| w).count(),
            voxels: 0,
        };
        for (v, &l) in grid.data_mut().iter_mut().zip(&label) {
            if l != u32::MAX && weak[l as usize] {
                *v = UNKNOWN;
                removed.voxels += 1;
            }
        }
        removed
    }

    #[test]
    fn the_runs_match_the_search_on_random_grids() {
        let mut rng = crate::rng::Rng::new(28);
        let mut removed_any = 0;
        for case in 0..40 {
            // Cubes, the last past one 128-bit word per row.
            let side = if case == 39 {
                130
            } else {
                rng.int(1, 24) as usize
            };
            let dims = [side; 3];
            let density = rng.range(0.02, 0.5);
            let n = dims[0] * dims[1] * dims[2];
            let data: Vec<f32> = (0..n)
                .map(|_| match rng.f32() {
                    p if p < density => rng.range(-3.0, 0.99),
                    p if p < density + 0.1 => UNKNOWN,
                    _ => rng.range(1.0, 3.0),
                })
                .collect();
            // Plus one large blob, so that small pieces are weak beside it.
            let mut g = Grid::from_vec(dims, data).unwrap();
            for z in 0..dims[2] / 2 {
                for y in 0..dims[1] / 2 {
                    for x in 0..dims[0] / 2 {
                        *g.get_mut(x, y, z) = 0.0;
                    }
                }
            }
            let limit = rng.int(1, 12) as usize;
            let (mut a, mut b) = (g.clone(), g);
            let ra = remove_weak_up_to(&mut a, 32, limit);
            let rb = remove_weak_by_search(&mut b, 32, limit);
            assert_eq!(ra, rb, "case {case} {dims:?}");
            assert!(
                a.data()
                    .iter()
                    .zip(b.data())
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "case {case}"
            );
            removed_any += ra.voxels;
        }
        assert!(removed_any > 100, "{removed_any}");
    }

    #[test]
    fn the_limit_scales_with_the_voxel_volume() {
        assert_eq!(weak_limit(128), 64);
        assert_eq!(weak_limit(64), 8);
        assert_eq!(weak_limit(32), 2);
    }
}
