//! The floor of a ready TSDF: the support plane under the object, found and removed in
//! a partial scan that arrives as a grid (`.sdf`, JSON or gRPC TSDF, the evaluation's
//! scans) instead of depth frames.
//!
//! The grid is in the object frame, so up is its +y ([`crate::conventions`]: the cube
//! `[0, 32]³`, y up; a TSDF carries no other up axis) and a floor is a horizontal sheet of
//! observed surface at the bottom of the object. Heights are in voxels of the grid's own
//! level (the 32³ object-frame units times `dim / 32`).
//!
//! # Detection ([`detect_tsdf_floor`], on the 32³ TSDF)
//!
//! Per column `(x, z)`, from the bottom up: the lowest observed voxel must be at a
//! surface (`sdf < 1`: the surface itself or just behind it) with nothing observed under
//! it, then at most two voxels of the band behind the surface (`−1 < sdf < 0`), then
//! observed space in front (`sdf ≥ 0`) rising to at least one voxel of free space within
//! three voxels. Such a column holds a sheet seen from above only; its height is the
//! zero crossing of the TSDF there. The floor candidate is the lowest two-layer window
//! of these heights that holds at least [`MIN_COLUMN_SHARE`] of the grid's columns; its
//! height is their median, and its columns those within [`SHEET_TOLERANCE`] of it. It is
//! accepted as a floor only when
//!
//! * nearly nothing observed lies under it: at most [`MAX_BELOW_SHARE`] of the observed
//!   voxels lie more than 1.5 voxels below the plane (the cameras are above a floor and
//!   never see under it; under a table top, a chair seat or a cabinet top lie the legs,
//!   the sides and the free space around them);
//! * it reaches past the object's box: the 2–98 % bounds of its columns reach into the
//!   frame's margin ([`MARGIN_VOXELS`], which no object enters by the conventions) on
//!   two sides at least;
//! * its horizontal extent (2–98 % bounds of its columns) covers at least
//!   [`MIN_AREA_RATIO`] times that of the observed surface above it (more than 1.5
//!   voxels above the plane): a floor reaches past the object standing on it, the top of
//!   a lamp's base or of a wide flat object does not.
//!
//! A grid with no object above the sheet (a floor alone) is a floor too. The plane is
//! assumed horizontal; a tilted support is not found.
//!
//! # Removal ([`remove_tsdf_floor`], at any level)
//!
//! A voxel is the floor's when its observation is explained by the floor: in the
//! contact layer (centre within half a 32³ voxel of the plane, scaled to the level) or
//! below it, any observed value (the object stands on the plane, nothing of it lies
//! below); above it, up to where the floor's distance reaches the truncation, an
//! observed value in a column where the sheet was seen that is at least
//! [`FLOOR_SLOPE`] · height − [`FLOOR_SLACK`] (the projective distance to a floor seen
//! from above is at least about its height; something nearer than that is the object,
//! and stays). Where the object might be near (columns that are not sheet columns, or
//! whose slab holds something nearer than the floor, and the columns next to them),
//! such a voxel becomes **unknown** (`−∞`): the floor hid it, the synthesis decides, and
//! it is no evidence of occupancy. Elsewhere (the *clear* columns) the floor's voxels
//! and the unobserved ones under them become **observed free space** (the truncation):
//! what a scan without the floor would have observed, since the camera's rays went
//! through that space to the floor and nothing of the object lies under it — the same
//! as the capture stage's carving of floor pixels for depth frames. The object's own
//! observed surface above the contact layer is never touched, and no observed surface
//! of the floor is left, so the faithfulness contract
//! ([`crate::observation::ObservedLevel`]) cannot bring it back.

use super::floor::{bounds, median, xz_area};
use super::{FloorMode, FloorReport};
use crate::conventions::{
    COARSE_DIM, FRAME_SIZE, LEVELS, MARGIN_VOXELS, ObjectFrame, TRUNCATION, UNKNOWN, is_known,
};
use crate::grid::Grid;
use crate::observation::{ObservationError, PartialScan};

/// Share of the grid's columns a floor candidate's sheet must hold.
pub const MIN_COLUMN_SHARE: f32 = 0.2;
/// Largest share of the observed voxels allowed under a floor.
pub const MAX_BELOW_SHARE: f32 = 0.02;
/// How much wider (area of the horizontal bounds) a floor is than what stands on it.
pub const MIN_AREA_RATIO: f32 = 1.3;
/// A column's sheet belongs to the floor within this distance of the plane (32³ voxels).
pub const SHEET_TOLERANCE: f32 = 0.75;
/// Half the contact layer's thickness (32³ voxels): the object's bottom and the floor
/// meet there and cannot be told apart.
pub const CONTACT: f32 = 0.5;
/// An observed value above the plane is the floor's when it is at least
/// `FLOOR_SLOPE · height − FLOOR_SLACK` (voxels of the level).
pub const FLOOR_SLOPE: f32 = 0.8;
/// See [`FLOOR_SLOPE`].
pub const FLOOR_SLACK: f32 = 0.2;

/// A floor found in a TSDF: the plane `y = height` in the object frame (32³ voxels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsdfFloor {
    /// Height of the plane (object frame, 32³ voxels).
    pub height: f32,
    /// Columns of the 32³ grid in which the sheet was seen.
    pub columns: usize,
}

/// What [`remove_tsdf_floor`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FloorChanges {
    /// Voxels set to observed free space (the truncation).
    pub freed: usize,
    /// Voxels set to unknown.
    pub unknown: usize,
}

impl FloorChanges {
    /// Voxels changed.
    pub fn total(&self) -> usize {
        self.freed + self.unknown
    }
}

/// The zero crossing (height in voxels of the grid, centres at `j + 0.5`) of a column
/// seen from above only, when it has one (see the module docs).
fn column_sheet(dim: usize, v: impl Fn(usize) -> f32) -> Option<f32> {
    let j0 = (0..dim).find(|&j| is_known(v(j)))?;
    if v(j0) >= 1.0 {
        return None;
    }
    let mut j1 = j0;
    while j1 < dim && is_known(v(j1)) && v(j1) < 0.0 {
        j1 += 1;
    }
    if j1 >= dim || j1 > j0 + 2 || !is_known(v(j1)) {
        return None;
    }
    let free_above = (j1..(j1 + 4).min(dim)).any(|j| is_known(v(j)) && v(j) >= 1.0);
    if !free_above {
        return None;
    }
    let s1 = v(j1);
    Some(if j1 == j0 {
        j0 as f32 + 0.5 - s1
    } else {
        let s0 = v(j1 - 1);
        (j1 as f32 - 0.5) + (-s0) / (s1 - s0)
    })
}

/// Per column (`x + z · dim`), its sheet height.
fn sheets(sdf: &Grid<f32>) -> Vec<Option<f32>> {
    let d = sdf.dims()[0];
    let mut out = Vec::with_capacity(d * d);
    for z in 0..d {
        for x in 0..d {
            out.push(column_sheet(d, |y| *sdf.get(x, y, z)));
        }
    }
    out
}

/// Finds the floor of a 32³ TSDF (see the module docs); `None` when there is none (or
/// the grid is not 32³).
pub fn detect_tsdf_floor(sdf: &Grid<f32>) -> Option<TsdfFloor> {
    let d = COARSE_DIM;
    if sdf.dims() != [d; 3] {
        return None;
    }
    let heights = sheets(sdf);
    let min_cols = ((MIN_COLUMN_SHARE * (d * d) as f32) as usize).max(1);
    let mut hist = vec![0usize; d + 1];
    for y in heights.iter().flatten() {
        hist[(y.max(0.0) as usize).min(d)] += 1;
    }
    let b = (0..d).find(|&b| hist[b] + hist[b + 1] >= min_cols)?;
    let mut window: Vec<f32> = heights
        .iter()
        .flatten()
        .copied()
        .filter(|&y| y >= b as f32 - 0.5 && y < b as f32 + 2.5)
        .collect();
    let height = median(&mut window)?;
    let sheet: Vec<usize> = (0..d * d)
        .filter(|&c| heights[c].is_some_and(|y| (y - height).abs() <= SHEET_TOLERANCE))
        .collect();
    if sheet.len() < min_cols {
        return None;
    }
    // Nothing is observed under a floor (the cameras are above it).
    let (mut known, mut below) = (0usize, 0usize);
    let mut above: Vec<[f32; 3]> = Vec::new();
    for z in 0..d {
        for y in 0..d {
            for x in 0..d {
                let v = *sdf.get(x, y, z);
                if !is_known(v) {
                    continue;
                }
                known += 1;
                let h = y as f32 + 0.5 - height;
                if h < -1.5 {
                    below += 1;
                } else if h > 1.5 && v.abs() < 1.0 {
                    above.push([x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5]);
                }
            }
        }
    }
    if below as f32 > MAX_BELOW_SHARE * known as f32 {
        return None;
    }
    // It reaches past the object's box (into the frame's margin) on two sides at least.
    let flat: Vec<[f32; 3]> = sheet
        .iter()
        .map(|&c| [(c % d) as f32 + 0.5, height, (c / d) as f32 + 0.5])
        .collect();
    let hi = d as f32 - MARGIN_VOXELS;
    let mut sides = 0;
    for a in [0, 2] {
        let (lo, up) = bounds(&flat, a)?;
        sides += usize::from(lo < MARGIN_VOXELS) + usize::from(up > hi);
    }
    if sides < 2 {
        return None;
    }
    let sheet_area = xz_area(&flat)?;
    if let Some(a) = xz_area(&above)
        && sheet_area < MIN_AREA_RATIO * a
    {
        return None;
    }
    Some(TsdfFloor {
        height,
        columns: sheet.len(),
    })
}

/// The TSDF `sdf` (a cube whose side is a multiple of 32: a scan's 32³ grid or one of
/// its finer observations, distances in its own voxels) with the floor `floor` removed
/// (see the module docs), and what was changed. A grid of another shape comes back
/// unchanged.
pub fn remove_tsdf_floor(sdf: &Grid<f32>, floor: &TsdfFloor) -> (Grid<f32>, FloorChanges) {
    let d = sdf.dims()[0];
    let mut out = sdf.clone();
    let mut changes = FloorChanges::default();
    if sdf.dims() != [d; 3] || d % COARSE_DIM != 0 {
        return (out, changes);
    }
    let f = (d / COARSE_DIM) as f32;
    let p = floor.height * f;
    let contact = CONTACT * f;
    // Above this height the floor's distance is at the truncation: nothing to change.
    let top = (TRUNCATION + FLOOR_SLACK) / FLOOR_SLOPE;
    let explained = |v: f32, h: f32| v >= (FLOOR_SLOPE * h).min(TRUNCATION) - FLOOR_SLACK;
    let heights = sheets(sdf);
    let on_sheet: Vec<bool> = heights
        .iter()
        .map(|y| y.is_some_and(|y| (y - p).abs() <= SHEET_TOLERANCE * f))
        .collect();
    // Columns where the object may be near the floor.
    let near: Vec<bool> = (0..d * d)
        .map(|c| {
            let (x, z) = (c % d, c / d);
            !on_sheet[c]
                || (0..d).any(|y| {
                    let h = y as f32 + 0.5 - p;
                    let v = *sdf.get(x, y, z);
                    h >= contact && h < top && is_known(v) && !explained(v, h)
                })
        })
        .collect();
    let r = f as usize;
    let clear: Vec<bool> = (0..d * d)
        .map(|c| {
            let (x, z) = (c % d, c / d);
            let span = |a: usize| a.saturating_sub(r)..=(a + r).min(d - 1);
            on_sheet[c] && span(z).all(|zz| span(x).all(|xx| !near[zz * d + xx]))
        })
        .collect();
    for z in 0..d {
        for x in 0..d {
            let c = z * d + x;
            for y in 0..d {
                let h = y as f32 + 0.5 - p;
                if h >= top {
                    break;
                }
                let v = *sdf.get(x, y, z);
                let floor_voxel = if h < -contact {
                    is_known(v) || clear[c]
                } else if h < contact {
                    is_known(v)
                } else {
                    on_sheet[c] && is_known(v) && v < TRUNCATION && explained(v, h)
                };
                if !floor_voxel {
                    continue;
                }
                let new = if clear[c] { TRUNCATION } else { UNKNOWN };
                let slot = out.get_mut(x, y, z);
                if *slot == new || (new == UNKNOWN && !is_known(*slot)) {
                    continue;
                }
                *slot = new;
                if clear[c] {
                    changes.freed += 1;
                } else {
                    changes.unknown += 1;
                }
            }
        }
    }
    (out, changes)
}

/// What [`remove_scan_floor`] found and changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsdfFloorRemoval {
    /// The floor (found on the 32³ TSDF).
    pub floor: TsdfFloor,
    /// What was changed, over every level of the scan (only the 32³ one for a TSDF).
    pub changes: FloorChanges,
}

impl TsdfFloorRemoval {
    /// The report for the client: the plane `y = height` in the scan's world (the
    /// client's box when it gave one, else the object frame; a TSDF's up is its +y), the
    /// contact layer's half thickness as the tolerance, and the voxels changed.
    pub fn report(&self, frame: Option<&ObjectFrame>) -> FloorReport {
        let (height, tolerance) = match frame {
            Some(f) => (
                f.to_world([FRAME_SIZE / 2.0, self.floor.height, FRAME_SIZE / 2.0])[1],
                CONTACT / f.scale,
            ),
            None => (self.floor.height, CONTACT),
        };
        FloorReport {
            normal: [0.0, 1.0, 0.0],
            offset: -height,
            height,
            tolerance,
            removed_points: 0,
            changed_voxels: self.changes.total(),
        }
    }
}

/// The floor stage for a ready scan: with [`FloorMode::Remove`], finds the floor on the
/// 32³ TSDF ([`detect_tsdf_floor`]) and removes it from it and from every finer
/// observation the scan has ([`remove_tsdf_floor`]); with [`FloorMode::Keep`] (or no
/// floor found) the scan comes back as it was.
pub fn remove_scan_floor(
    scan: PartialScan,
    mode: FloorMode,
) -> Result<(PartialScan, Option<TsdfFloorRemoval>), ObservationError> {
    let floor = match mode {
        FloorMode::Keep => None,
        FloorMode::Remove => detect_tsdf_floor(scan.sdf()),
    };
    let Some(floor) = floor else {
        return Ok((scan, None));
    };
    let mut changes = FloorChanges::default();
    let mut clean = |g: &Grid<f32>| {
        let (g, c) = remove_tsdf_floor(g, &floor);
        changes.freed += c.freed;
        changes.unknown += c.unknown;
        g
    };
    let mut out = PartialScan::new(clean(scan.sdf()), scan.frame().copied())?;
    for &dim in &LEVELS[1..] {
        if let Some(g) = scan.observation(dim) {
            out = out.with_observation(clean(g))?;
        }
    }
    Ok((out, Some(TsdfFloorRemoval { floor, changes })))
}

#[cfg(test)]
mod tests {
    use super::*;

    type Boxes<'a> = &'a [([f32; 3], [f32; 3])];

    /// A scene seen from everywhere outside its solids: an optional floor at `floor`
    /// (nothing under it observed) and boxes `[lo, hi]` (32³ voxels), as a TSDF (the
    /// signed distance to the nearest, truncated; the band of one voxel behind a surface
    /// known, deeper unknown). `visible` keeps only the voxels it accepts known.
    fn scene(floor: Option<f32>, boxes: Boxes, visible: impl Fn([f32; 3]) -> bool) -> Grid<f32> {
        let mut g = Grid::cube(32, UNKNOWN);
        for z in 0..32 {
            for y in 0..32 {
                for x in 0..32 {
                    let c = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                    let mut s = floor.map_or(f32::INFINITY, |h| c[1] - h);
                    for (lo, hi) in boxes {
                        let q: Vec<f32> =
                            (0..3).map(|a| (lo[a] - c[a]).max(c[a] - hi[a])).collect();
                        let out = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f32>().sqrt();
                        let inside = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                        s = s.min(out + inside.min(0.0));
                    }
                    if s > -1.0 && visible(c) {
                        *g.get_mut(x, y, z) = s.min(TRUNCATION);
                    }
                }
            }
        }
        g
    }

    fn everywhere(_: [f32; 3]) -> bool {
        true
    }

    fn is_surface(v: f32) -> bool {
        is_known(v) && v.abs() < 1.0
    }

    /// Observed surface voxels below height `y` in columns at least `gap` voxels away
    /// (horizontally) from the box.
    fn surface_away(g: &Grid<f32>, y: f32, (lo, hi): ([f32; 3], [f32; 3]), gap: f32) -> usize {
        let mut n = 0;
        for z in 0..32 {
            for j in 0..32 {
                for x in 0..32 {
                    let (cx, cz) = (x as f32 + 0.5, z as f32 + 0.5);
                    let dx = (lo[0] - cx).max(cx - hi[0]);
                    let dz = (lo[2] - cz).max(cz - hi[2]);
                    let away = dx.max(dz) >= gap;
                    n += usize::from(away && j as f32 + 0.5 < y && is_surface(*g.get(x, j, z)));
                }
            }
        }
        n
    }

    const CABINET: ([f32; 3], [f32; 3]) = ([10.0, 7.3, 11.0], [22.0, 25.0, 20.0]);

    #[test]
    fn a_floor_slab_is_found_at_its_height_and_removed() {
        let g = scene(Some(7.3), &[CABINET], everywhere);
        assert!(surface_away(&g, 9.0, CABINET, 2.0) > 500);
        let fl = detect_tsdf_floor(&g).expect("a floor");
        assert!((fl.height - 7.3).abs() < 0.2, "{fl:?}");
        assert!(fl.columns > 500, "{fl:?}");
        let (clean, changes) = remove_tsdf_floor(&g, &fl);
        assert!(changes.freed > 1000 && changes.unknown > 0, "{changes:?}");
        // No observed surface of the floor is left, and nothing is found again.
        assert_eq!(surface_away(&clean, 12.0, CABINET, 2.0), 0);
        assert!(
            clean
                .data()
                .iter()
                .zip(g.data())
                .all(|(a, b)| !is_surface(*a) || a == b)
        );
        assert!(detect_tsdf_floor(&clean).is_none());
        // Far from the cabinet the floor and the space under it became observed free
        // space; the cabinet's faces above the contact layer and the space in front of
        // them are kept as they were.
        assert_eq!(*clean.get(2, 7, 2), TRUNCATION);
        assert_eq!(*clean.get(2, 3, 2), TRUNCATION);
        for y in 8..25 {
            for x in [9, 10] {
                assert_eq!(clean.get(x, y, 15), g.get(x, y, 15), "x {x} y {y}");
            }
        }
        // 1.5 voxels from its face, the value 1.2 voxels above the floor is the floor's
        // and becomes unknown; higher up the face is nearer than the floor, and stays.
        assert!(is_known(*g.get(8, 8, 15)) && !is_known(*clean.get(8, 8, 15)));
        for y in 9..25 {
            assert_eq!(clean.get(8, y, 15), g.get(8, y, 15), "x 8 y {y}");
        }
        // Next to it, the contact layer is unknown, not free.
        assert!(!is_known(*clean.get(9, 7, 15)));
        assert!(is_known(*g.get(9, 7, 15)));
    }

    #[test]
    fn flat_tops_and_bottoms_that_are_not_wider_are_no_floor() {
        // A cabinet and a table (top and legs) without a floor, seen all around: their
        // tops are sheets seen from above, but under them lie their sides, legs and
        // the free space around them.
        let cabinet = ([8.0, 4.0, 8.0], [24.0, 20.0, 24.0]);
        assert!(detect_tsdf_floor(&scene(None, &[cabinet], everywhere)).is_none());
        let table = [
            ([4.0, 17.0, 6.0], [28.0, 19.0, 26.0]),
            ([5.0, 3.0, 7.0], [7.0, 17.0, 9.0]),
            ([25.0, 3.0, 7.0], [27.0, 17.0, 9.0]),
            ([5.0, 3.0, 23.0], [7.0, 17.0, 25.0]),
            ([25.0, 3.0, 23.0], [27.0, 17.0, 25.0]),
        ];
        assert!(detect_tsdf_floor(&scene(None, &table, everywhere)).is_none());
        // The same top seen only from above (nothing under it observed): a sheet like a
        // floor, but no wider than the object.
        let top = scene(None, &table, |c| c[1] > 18.0);
        assert!(detect_tsdf_floor(&top).is_none());
        // A box on a wide flat plinth seen from above only: the plinth's top reaches the
        // margin on one side only.
        let plinth = ([0.0, 4.0, 4.0], [20.0, 6.0, 28.0]);
        let g = scene(
            None,
            &[plinth, ([4.0, 6.0, 8.0], [16.0, 24.0, 24.0])],
            |c| c[1] > 5.0,
        );
        assert!(detect_tsdf_floor(&g).is_none());
    }

    #[test]
    fn a_floor_alone_and_an_empty_grid() {
        assert!(detect_tsdf_floor(&Grid::cube(32, UNKNOWN)).is_none());
        assert!(detect_tsdf_floor(&Grid::cube(32, TRUNCATION)).is_none());
        let g = scene(Some(5.6), &[], everywhere);
        let fl = detect_tsdf_floor(&g).expect("a floor alone is a floor");
        assert!((fl.height - 5.6).abs() < 0.2, "{fl:?}");
        let (clean, changes) = remove_tsdf_floor(&g, &fl);
        assert!(clean.data().iter().all(|v| !is_surface(*v)));
        assert_eq!(changes.unknown, 0, "nothing stands on it: all freed");
        assert_eq!(
            changes.freed,
            clean
                .data()
                .iter()
                .zip(g.data())
                .filter(|(a, b)| a != b)
                .count()
        );
        // Other grid shapes are not searched.
        assert!(detect_tsdf_floor(&Grid::cube(16, 0.0)).is_none());
    }

    #[test]
    fn a_finer_level_loses_the_same_floor() {
        let fl = detect_tsdf_floor(&scene(Some(7.3), &[CABINET], everywhere)).unwrap();
        // The floor at 64³ (distances in its voxels).
        let mut fine = Grid::cube(64, UNKNOWN);
        for z in 0..64 {
            for y in 0..64 {
                for x in 0..64 {
                    let s = (y as f32 + 0.5) - 2.0 * 7.3;
                    *fine.get_mut(x, y, z) = if s > -1.0 { s.min(TRUNCATION) } else { UNKNOWN };
                }
            }
        }
        let (clean, changes) = remove_tsdf_floor(&fine, &fl);
        assert!(changes.freed > 64 * 64, "{changes:?}");
        assert!(clean.data().iter().all(|v| !is_surface(*v)));
    }

    /// A procedural shape (object frame), its exact 32³ DF and its lowest y.
    fn shape(class: &str, i: u64) -> (crate::mesh::Mesh, Grid<f32>, f32) {
        use crate::datagen::{SeedRange, model_seed};
        let mesh = crate::shapes::generate(class, model_seed(23, SeedRange::Train, i)).unwrap();
        let df = crate::geometry::distance::exact_df(&mesh, 32).unwrap();
        let lo = mesh.bounds().unwrap().0[1];
        (mesh, df, lo)
    }

    fn virtual_scan(mesh: &crate::mesh::Mesh, views: usize, seed: u64, floor: bool) -> Grid<f32> {
        let opts = crate::scan::ScanOptions {
            views,
            seed,
            floor,
            fraction_samples: 100,
            ..Default::default()
        };
        crate::scan::virtual_scan(mesh, &opts).unwrap().sdf
    }

    /// Observed surface voxels at least 2.5 voxels from the object (the floor's).
    fn far_surface(sdf: &Grid<f32>, df: &Grid<f32>) -> usize {
        sdf.data()
            .iter()
            .zip(df.data())
            .filter(|&(&s, &d)| is_surface(s) && d >= 2.5)
            .count()
    }

    #[test]
    fn virtual_scans_lose_their_floor_and_keep_the_object() {
        // Scans that show their floor as observed surface (a camera grazing the floor
        // sees free space down to it and no surface): each must lose it.
        let (mut shown, mut scans) = (0, 0);
        for (i, class) in crate::conventions::CLASSES.iter().enumerate() {
            let (mesh, df, lo) = shape(class, i as u64);
            for views in [1, 4] {
                scans += 1;
                let seed = 100 * i as u64 + views as u64;
                let plain = virtual_scan(&mesh, views, seed, false);
                assert_eq!(detect_tsdf_floor(&plain), None, "{class}, {views} views");
                let g = virtual_scan(&mesh, views, seed, true);
                if far_surface(&g, &df) < 150 {
                    continue;
                }
                shown += 1;
                let fl = detect_tsdf_floor(&g)
                    .unwrap_or_else(|| panic!("{class}, {views} views: no floor found"));
                assert!(
                    (fl.height - lo).abs() < 0.5,
                    "{class}: {fl:?}, the object's bottom at {lo}"
                );
                let (clean, changes) = remove_tsdf_floor(&g, &fl);
                assert!(changes.total() > 0);
                let (before, left) = (far_surface(&g, &df), far_surface(&clean, &df));
                assert!(
                    left * 20 <= before,
                    "{class}, {views} views: {left} of {before} floor voxels left"
                );
                // The object's own observed surface above the contact layer is kept.
                let (mut seen, mut kept) = (0, 0);
                for z in 0..32 {
                    for y in 0..32 {
                        for x in 0..32 {
                            let v = *g.get(x, y, z);
                            if y as f32 + 0.5 > fl.height + 1.0
                                && is_surface(v)
                                && *df.get(x, y, z) < 1.0
                            {
                                seen += 1;
                                kept += usize::from(*clean.get(x, y, z) == v);
                            }
                        }
                    }
                }
                assert!(
                    kept as f32 >= 0.97 * seen as f32,
                    "{class}: kept {kept} of {seen}"
                );
            }
        }
        assert!(
            shown * 3 >= scans * 2,
            "{shown} of {scans} scans show their floor"
        );
    }

    #[test]
    fn the_completed_answer_has_no_floor() {
        use crate::pipeline::{CLASSIFIER_FILE, Completer, CompletionOptions, EPN_FILE};
        let dir = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
        let completer = Completer::from_parts(
            crate::model::ClassifierModel::load(dir.join(CLASSIFIER_FILE)).unwrap(),
            crate::model::EpnModel::load(dir.join(EPN_FILE)).unwrap(),
            None,
        )
        .unwrap();
        let opts = CompletionOptions {
            resolution: 32,
            ..Default::default()
        };
        let (mesh, df, _) = shape("chair", 3);
        let g = virtual_scan(&mesh, 3, 7, true);
        // Mesh vertices of an answer in the floor's slab (up to 1.5 voxels above the
        // plane) at least 2 voxels from the chair.
        let floor_vertices = |scan: &PartialScan, height: f32| {
            let done = completer.complete(scan, &opts).unwrap();
            done.mesh
                .positions
                .iter()
                .filter(|p| p[1] < height + 1.5 && df.sample_trilinear(**p) >= 2.0)
                .count()
        };
        let (scan, removal) = remove_scan_floor(
            PartialScan::new(g.clone(), None).unwrap(),
            FloorMode::Remove,
        )
        .unwrap();
        let removal = removal.expect("a floor");
        let height = removal.floor.height;
        let removed = floor_vertices(&scan, height);
        let keep = remove_scan_floor(PartialScan::new(g, None).unwrap(), FloorMode::Keep).unwrap();
        assert!(keep.1.is_none());
        let kept = floor_vertices(&keep.0, height);
        // The same views of the chair without a floor: what the networks put near its
        // bottom anyway.
        let alone = floor_vertices(
            &PartialScan::new(virtual_scan(&mesh, 3, 7, false), None).unwrap(),
            height,
        );
        assert!(
            kept > 200,
            "the kept floor is in the answer: {kept} vertices"
        );
        assert!(
            removed * 5 <= kept && removed <= alone + kept / 10,
            "{removed} vertices in the slab without the floor, {kept} with it, {alone} for \
             the chair alone"
        );
        // The report, in the object frame and in a client's world.
        let r = removal.report(None);
        assert_eq!(
            (r.normal, r.height, r.offset),
            ([0.0, 1.0, 0.0], removal.floor.height, -removal.floor.height)
        );
        assert_eq!(r.changed_voxels, removal.changes.total());
        let frame = ObjectFrame::from_grid_box([0.0, 1.0, 0.0], [2.0, 2.0, 2.0]).unwrap();
        let w = removal.report(Some(&frame));
        assert!(
            (w.height - (1.0 + removal.floor.height / 16.0)).abs() < 1e-4,
            "{w:?}"
        );
    }
}
