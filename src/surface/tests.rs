use super::*;
use crate::conventions::voxel_size;
use crate::mesh::isosurface::marching_cubes;

const N: usize = 128;

/// The unsigned distance (voxels, truncated) from voxel centres to the union of boxes
/// `[lo, hi]` (continuous voxel coordinates), and the signed one (negative inside).
fn boxes_df(boxes: &[([f32; 3], [f32; 3])]) -> (Grid<f32>, Grid<f32>) {
    let mut df = Grid::new([N; 3], TRUNCATION);
    let mut sdf = Grid::new([N; 3], TRUNCATION);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                let s = boxes
                    .iter()
                    .map(|(lo, hi)| box_sdf(p, *lo, *hi))
                    .fold(f32::INFINITY, f32::min);
                let i = df.index(x, y, z);
                df.data_mut()[i] = s.abs().min(TRUNCATION);
                sdf.data_mut()[i] = s.clamp(-TRUNCATION, TRUNCATION);
            }
        }
    }
    (df, sdf)
}

fn box_sdf(p: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> f32 {
    let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
    let h = [0, 1, 2].map(|a| 0.5 * (hi[a] - lo[a]));
    let q = [0, 1, 2].map(|a| (p[a] - c[a]).abs() - h[a]);
    let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f32>().sqrt();
    outside + q[0].max(q[1]).max(q[2]).min(0.0)
}

fn signed(df: &Grid<f32>) -> SignedField {
    signed_field(df, None, &SurfaceOptions::default()).unwrap()
}

/// The sign changes of the field along x through voxel row (y, z), as crossing
/// positions (continuous voxel coordinates).
fn crossings_x(sdf: &Grid<f32>, y: usize, z: usize) -> Vec<f32> {
    let mut c = Vec::new();
    for x in 0..N - 1 {
        let (a, b) = (*sdf.get(x, y, z), *sdf.get(x + 1, y, z));
        if (a < 0.0) != (b < 0.0) {
            c.push(x as f32 + 0.5 + a / (a - b));
        }
    }
    c
}

#[test]
fn a_solid_box_comes_back_at_its_surface_not_as_a_shell() {
    let (df, truth) = boxes_df(&[([30.0, 30.0, 30.0], [90.0, 80.0, 70.0])]);
    let s = signed(&df);
    assert_eq!(s.report.components, 1);
    assert_eq!(s.report.removed_components, 0);
    // Every voxel's sign is the truth's, but for the voxels within `level` outside the
    // surface (the unsigned DF cannot tell those sides apart: they count as inside).
    let level = SurfaceOptions::default().level;
    let wrong = s
        .sdf
        .data()
        .iter()
        .zip(truth.data())
        .filter(|(a, b)| (**a < 0.0) != (**b < 0.0) && !(**b > 0.0 && **b <= level))
        .count();
    assert_eq!(wrong, 0);
    let mesh = marching_cubes(&s.sdf, 0.0);
    assert!(!mesh.positions.is_empty());
    for p in &mesh.positions {
        let d = box_sdf(*p, [30.0, 30.0, 30.0], [90.0, 80.0, 70.0]);
        assert!(
            d > -0.1 && d < level + 0.1,
            "vertex {p:?} is {d} voxels off the surface"
        );
    }
    // The old answer: the unsigned shell at 2 voxels lies 2 voxels out.
    let shell = marching_cubes(&df, mesh_iso_level(N));
    let off = shell
        .positions
        .iter()
        .map(|p| box_sdf(*p, [30.0, 30.0, 30.0], [90.0, 80.0, 70.0]))
        .fold(0.0f32, f32::max);
    assert!(off > 1.5, "{off}");
}

#[test]
fn thin_parts_come_back_as_one_part_of_their_thickness() {
    // A block with a leg two voxels thick and a sheet one voxel thick.
    let block = ([30.0, 60.0, 30.0], [90.0, 70.0, 90.0]);
    let leg = ([40.0, 10.0, 40.0], [42.0, 60.0, 42.0]);
    let sheet = ([60.0, 20.0, 50.0], [85.0, 60.0, 51.0]);
    let (df, _) = boxes_df(&[block, leg, sheet]);
    let s = signed(&df);
    assert_eq!(s.report.components, 1, "{:?}", s.report);
    // Through the leg (y = 30): exactly two crossings, at its faces x = 40 and 42,
    // `level` out.
    let c = crossings_x(&s.sdf, 30, 40);
    assert_eq!(c.len(), 2, "{c:?}");
    let level = SurfaceOptions::default().level;
    assert!(
        (c[0] - (40.0 - level)).abs() < 0.3 && (c[1] - (42.0 + level)).abs() < 0.3,
        "{c:?}"
    );
    // Through the sheet along z: one part about one voxel thick (plus `level` a side).
    let column: Vec<f32> = (0..N).map(|z| *s.sdf.get(70, 40, z)).collect();
    let cross: Vec<f32> = (0..N - 1)
        .filter(|&z| (column[z] < 0.0) != (column[z + 1] < 0.0))
        .map(|z| z as f32 + 0.5 + column[z] / (column[z] - column[z + 1]))
        .collect();
    assert_eq!(cross.len(), 2, "{cross:?}");
    assert!(cross[1] - cross[0] < 1.2 + 2.0 * level, "{cross:?}");
    assert!(
        cross[0] > 49.5 - level && cross[1] < 51.5 + level,
        "{cross:?}"
    );
    // The unsigned shell doubles the leg: four crossings of DF = 2 along the same row
    // would be needed to tell its faces apart, and it has two, 6 voxels apart.
    let shell = mesh_iso_level(N);
    let row: Vec<f32> = (0..N).map(|x| *df.get(x, 30, 40)).collect();
    let shell_cross = (0..N - 1)
        .filter(|&x| (row[x] < shell) != (row[x + 1] < shell))
        .count();
    assert_eq!(shell_cross, 2);
}

#[test]
fn specks_go_and_enclosed_voids_fill() {
    let body = ([30.0, 30.0, 30.0], [90.0, 90.0, 90.0]);
    let speck = ([110.0, 110.0, 110.0], [111.0, 111.0, 111.0]);
    let (mut df, _) = boxes_df(&[body, speck]);
    // A void inside the body, 10 voxels wide: the unsigned DF sees a surface there.
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                let d = -box_sdf(p, [55.0; 3], [65.0; 3]);
                let i = df.index(x, y, z);
                if d > -TRUNCATION {
                    df.data_mut()[i] = df.data()[i].min(d.abs());
                }
            }
        }
    }
    let s = signed(&df);
    assert_eq!(s.report.components, 1, "{:?}", s.report);
    assert_eq!(s.report.removed_components, 1);
    assert!(s.report.removed_voxels > 0 && s.report.removed_voxels < 64);
    assert!(*s.sdf.get(110, 110, 110) > 0.0, "the speck is outside");
    assert!(*s.sdf.get(60, 60, 60) < 0.0, "the void is filled");
    let mesh = s.mesh();
    let lo = 30.0 * voxel_size(N);
    let hi = 90.0 * voxel_size(N);
    for p in &mesh.positions {
        let out = 1.2 * voxel_size(N);
        assert!(p.iter().all(|&v| v > lo - out && v < hi + out), "{p:?}");
    }
}

#[test]
fn observed_free_space_is_outside_whatever_the_df_says() {
    // The DF has a blob at z = 10..16 that the camera saw as empty space.
    let (df, _) = boxes_df(&[
        ([30.0, 30.0, 30.0], [90.0, 90.0, 90.0]),
        ([50.0, 50.0, 10.0], [70.0, 70.0, 16.0]),
    ]);
    let mut tsdf = Grid::new([N; 3], f32::NEG_INFINITY);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let v = 30.0 - (z as f32 + 0.5);
                if v > -1.0 {
                    let i = tsdf.index(x, y, z);
                    tsdf.data_mut()[i] = v.min(TRUNCATION);
                }
            }
        }
    }
    let observed = ObservedLevel::from_tsdf(&tsdf, N).unwrap();
    let with = signed_field(&df, Some(&observed), &SurfaceOptions::default()).unwrap();
    let without = signed(&df);
    assert!(
        *without.sdf.get(60, 60, 13) < 0.0,
        "the blob is there without the scan"
    );
    assert!(*with.sdf.get(60, 60, 13) > 0.0, "observed empty: outside");
    assert!(*with.sdf.get(60, 60, 60) < 0.0, "the body stays");
    assert_eq!(with.report.components, 1);
}

#[test]
fn bad_input_is_an_error() {
    let df = Grid::new([8, 8, 4], 1.0f32);
    assert!(signed_field(&df, None, &SurfaceOptions::default()).is_err());
    let df = Grid::new([8; 3], 1.0f32);
    let tsdf = Grid::new([4; 3], 1.0f32);
    let observed = ObservedLevel::from_tsdf(&tsdf, 16).unwrap();
    let e = signed_field(&df, Some(&observed), &SurfaceOptions::default()).unwrap_err();
    assert!(e.to_string().contains("16³"), "{e}");
    let bad = SurfaceOptions {
        shell: Some(5.0),
        ..Default::default()
    };
    assert!(signed_field(&df, None, &bad).is_err());
    // Nothing but free space: everything outside, no surface.
    let far = Grid::new([8; 3], TRUNCATION);
    let s = signed_field(&far, None, &SurfaceOptions::default()).unwrap();
    assert!(s.sdf.data().iter().all(|&v| v > 0.0));
    assert!(s.mesh().positions.is_empty());
}

#[test]
fn where_the_camera_saw_the_surface_the_mesh_lies_on_the_observed_crossing() {
    // A box (faces at x = 30.4 and 90.4: off the voxel grid), seen from -x: the
    // observation knows the front (x < 60), including just behind the face.
    let (lo, hi) = ([30.4, 30.0, 30.0], [90.4, 80.0, 70.0]);
    let (df, truth) = boxes_df(&[(lo, hi)]);
    let mut tsdf = Grid::new([N; 3], f32::NEG_INFINITY);
    for (i, &t) in truth.data().iter().enumerate() {
        if i % N < 60 && t > -1.0 {
            tsdf.data_mut()[i] = t;
        }
    }
    let observed = ObservedLevel::from_tsdf(&tsdf, N).unwrap();
    let level = SurfaceOptions::default().level;
    let s = voxel_size(N);
    let face = |mesh: &Mesh| -> Vec<f32> {
        mesh.positions
            .iter()
            .map(|p| [p[0] / s, p[1] / s, p[2] / s])
            .filter(|p| p[0] < 40.0 && p[1] > 32.0 && p[1] < 78.0 && p[2] > 32.0 && p[2] < 68.0)
            .map(|p| p[0])
            .collect()
    };
    let back = |mesh: &Mesh| -> Vec<f32> {
        mesh.positions
            .iter()
            .map(|p| [p[0] / s, p[1] / s, p[2] / s])
            .filter(|p| p[0] > 85.0 && p[1] > 32.0 && p[1] < 78.0 && p[2] > 32.0 && p[2] < 68.0)
            .map(|p| p[0])
            .collect()
    };
    let with = signed_field(&df, Some(&observed), &SurfaceOptions::default()).unwrap();
    assert_eq!(with.report.components, 1, "{:?}", with.report);
    let mesh = with.mesh();
    // The seen face where the TSDF has it (every vertex within 0.1 voxel); the unseen
    // face `level` out, as without the snap.
    let seen = face(&mesh);
    assert!(seen.len() > 1000, "{}", seen.len());
    for x in &seen {
        assert!((x - lo[0]).abs() < 0.1, "seen vertex at x = {x}");
    }
    for x in back(&mesh) {
        assert!(
            (x - (hi[0] + level)).abs() < 0.3,
            "unseen vertex at x = {x}"
        );
    }
    // Without the snap the seen face too comes back `level` out.
    let off = SurfaceOptions {
        max_snap: 0.0,
        ..Default::default()
    };
    let without = signed_field(&df, Some(&observed), &off).unwrap().mesh();
    for x in face(&without) {
        assert!((x - (lo[0] - level)).abs() < 0.3, "x = {x}");
    }
    assert_eq!(
        without.triangles, mesh.triangles,
        "the snap keeps the topology"
    );
}

#[test]
fn a_ghost_part_nothing_saw_goes_and_one_the_camera_saw_stays() {
    // The body (40×50×40) seen from -x, and two small blocks apart from it (about 8 %
    // of the body's volume each): one seen from -x as well, one nowhere near anything
    // the camera saw.
    let body = ([30.0, 30.0, 30.0], [70.0, 80.0, 70.0]);
    let seen_part = ([90.0, 30.0, 30.0], [110.0, 50.0, 50.0]);
    let ghost = ([90.0, 90.0, 90.0], [110.0, 110.0, 110.0]);
    let (df, truth) = boxes_df(&[body, seen_part, ghost]);
    let mut tsdf = Grid::new([N; 3], f32::NEG_INFINITY);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let i = tsdf.index(x, y, z);
                let t = truth.data()[i];
                let near_body = x < 40 && y < 85 && z < 75;
                let near_part = (80..95).contains(&x) && y < 55 && z < 55;
                if (near_body || near_part) && t > -1.0 {
                    tsdf.data_mut()[i] = t;
                }
            }
        }
    }
    let observed = ObservedLevel::from_tsdf(&tsdf, N).unwrap();
    let s = signed_field(&df, Some(&observed), &SurfaceOptions::default()).unwrap();
    assert_eq!(s.report.components, 2, "{:?}", s.report);
    assert_eq!(s.report.removed_components, 1, "{:?}", s.report);
    assert!(*s.sdf.get(50, 50, 50) < 0.0, "the body stays");
    assert!(
        *s.sdf.get(100, 40, 40) < 0.0,
        "the part the camera saw stays"
    );
    assert!(*s.sdf.get(100, 100, 100) > 0.0, "the ghost goes");
    // Off, or without an observation, the ghost stays.
    let off = SurfaceOptions {
        min_unseen_share: 0.0,
        ..Default::default()
    };
    let kept = signed_field(&df, Some(&observed), &off).unwrap();
    assert!(*kept.sdf.get(100, 100, 100) < 0.0);
    assert!(*signed(&df).sdf.get(100, 100, 100) < 0.0);
}

/// The sign decided voxel by voxel, as first written (a box around the object, a flood
/// and a descent by stacks of voxels, components by 26-neighbours): the reference the
/// bit-row steps of [`signed_field`] must reproduce bit for bit.
mod reference {
    use super::super::{
        MIN_MAGNITUDE, ObservedLevel, SpeckRule, SurfaceOptions, SurfaceReport, TRUNCATION,
        VoxelState, mesh_iso_level, unsigned_outside,
    };
    use crate::grid::Grid;
    use rayon::prelude::*;

    /// The signed field and report of `signed_field(df, observed, opts)` (valid input).
    pub fn signed_field(
        df: &Grid<f32>,
        observed: Option<&ObservedLevel>,
        opts: &SurfaceOptions,
    ) -> (Grid<f32>, SurfaceReport) {
        let n = df.dims()[0];
        let shell = opts.shell.unwrap_or_else(|| mesh_iso_level(n));
        let to_level = n as f32 / 128.0;
        let level = (opts.level * to_level).min(0.5 * shell);
        let data = df.data();
        let passable = |i: usize| {
            !(data[i] <= shell) || observed.is_some_and(|o: &ObservedLevel| o.is_free(i))
        };

        // The box around everything that is not passable, one voxel wider: all beyond it is
        // outside and connected to the border.
        let Some(bbox) = Bbox::of(n, |i| !passable(i)) else {
            return (unsigned_outside(df, level).sdf, SurfaceReport::default());
        };
        let m = bbox.size;
        let cells = m[0] * m[1] * m[2];
        let global = |l: usize| bbox.global(n, l);

        // 1. Out: flood from the box's faces through passable voxels.
        let open: Vec<bool> = (0..cells)
            .into_par_iter()
            .map(|l| passable(global(l)))
            .collect();
        let mut out = vec![false; cells];
        let mut stack: Vec<u32> = Vec::new();
        let [mx, my, mz] = m;
        for z in 0..mz {
            for y in 0..my {
                let row = (z * my + y) * mx;
                let whole = z == 0 || z + 1 == mz || y == 0 || y + 1 == my;
                let xs: Vec<usize> = if whole {
                    (0..mx).collect()
                } else {
                    vec![0, mx - 1]
                };
                for x in xs {
                    let l = row + x;
                    if open[l] && !out[l] {
                        out[l] = true;
                        stack.push(l as u32);
                    }
                }
            }
        }
        while let Some(l) = stack.pop() {
            neighbours6(m, l as usize, |j| {
                if !out[j] && open[j] {
                    out[j] = true;
                    stack.push(j as u32);
                }
            });
        }
        drop(open);

        // 2. The descent: from Out towards the surface, while the distance does not grow,
        //    stays above `level` and is no valley floor. What it does not reach is inside.
        let d: Vec<f32> = (0..cells)
            .into_par_iter()
            .map(|l| data[global(l)])
            .collect();
        let mut inside = descend(&out, &d, m, level, opts.valley * to_level);

        // 3. Specks go.
        let scale = (n as f64 / 128.0).powi(3);
        let min_voxels = ((opts.min_component_voxels as f64 * scale).round() as usize).max(1);
        let seen = |l: usize| observed.is_none_or(|o| o.state(global(l)) == VoxelState::Behind);
        let rule = SpeckRule {
            share: opts.min_component_share,
            min_voxels,
            unseen_share: opts.min_unseen_share,
        };
        let report = remove_specks(&mut inside, m, rule, seen);

        // The field: `|d − level|`, signs as decided (planes of the box in parallel).
        let mut sdf = unsigned_outside(df, level).sdf;
        let [lx, ly, lz] = bbox.lo;
        sdf.data_mut()
            .par_chunks_mut(n * n)
            .enumerate()
            .filter(|(z, _)| (lz..lz + mz).contains(z))
            .for_each(|(z, plane)| {
                for y in 0..my {
                    for x in 0..mx {
                        let l = ((z - lz) * my + y) * mx + x;
                        let j = (y + ly) * n + x + lx;
                        let magnitude = (data[z * n * n + j] - level).abs();
                        let v = if magnitude.is_nan() {
                            TRUNCATION
                        } else {
                            magnitude.clamp(MIN_MAGNITUDE, TRUNCATION)
                        };
                        plane[j] = if inside[l] { -v } else { v };
                    }
                }
            });
        (sdf, report)
    }

    /// An axis-aligned box of voxels of an `n`³ grid.
    #[derive(Debug, Clone, Copy)]
    struct Bbox {
        lo: [usize; 3],
        size: [usize; 3],
    }

    impl Bbox {
        /// The box of the voxels where `hit` holds, grown by one voxel (within the grid).
        fn of(n: usize, hit: impl Fn(usize) -> bool + Sync) -> Option<Self> {
            let planes: Vec<Option<([usize; 3], [usize; 3])>> = (0..n)
                .into_par_iter()
                .map(|z| {
                    let mut b: Option<([usize; 3], [usize; 3])> = None;
                    for y in 0..n {
                        for x in 0..n {
                            if hit((z * n + y) * n + x) {
                                let (lo, hi) = b.get_or_insert(([x, y, z], [x, y, z]));
                                for (a, c) in [x, y, z].into_iter().enumerate() {
                                    lo[a] = lo[a].min(c);
                                    hi[a] = hi[a].max(c);
                                }
                            }
                        }
                    }
                    b
                })
                .collect();
            let (mut lo, mut hi) = planes.into_iter().flatten().reduce(|a, b| {
                (
                    [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
                    [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
                )
            })?;
            for a in 0..3 {
                lo[a] = lo[a].saturating_sub(1);
                hi[a] = (hi[a] + 1).min(n - 1);
            }
            Some(Self {
                lo,
                size: [0, 1, 2].map(|a| hi[a] - lo[a] + 1),
            })
        }

        fn local_xyz(&self, l: usize) -> [usize; 3] {
            let [mx, my, _] = self.size;
            [l % mx, (l / mx) % my, l / (mx * my)]
        }

        fn global(&self, n: usize, l: usize) -> usize {
            let p = self.local_xyz(l);
            ((p[2] + self.lo[2]) * n + p[1] + self.lo[1]) * n + p[0] + self.lo[0]
        }
    }

    /// Per voxel of a box of `m` voxels (distances `d`): inside when neither in `out` nor
    /// reached by the descent from `out` — to a neighbour whose distance is at most the
    /// current voxel's, above `level`, and not a valley floor (within `valley` of the least
    /// of its six neighbours' distances; beyond the box counts as outside, at the
    /// truncation).
    fn descend(out: &[bool], d: &[f32], m: [usize; 3], level: f32, valley: f32) -> Vec<bool> {
        let [mx, my, _] = m;
        let steps = [(0usize, 1usize), (1, mx), (2, mx * my)];
        let xyz = |l: usize| [l % mx, (l / mx) % my, l / (mx * my)];
        let floor: Vec<bool> = (0..d.len())
            .into_par_iter()
            .map(|l| {
                if out[l] {
                    return false;
                }
                let p = xyz(l);
                let mut least = f32::INFINITY;
                for (a, step) in steps {
                    let lo = if p[a] > 0 { d[l - step] } else { TRUNCATION };
                    let hi = if p[a] + 1 < m[a] {
                        d[l + step]
                    } else {
                        TRUNCATION
                    };
                    least = least.min(lo).min(hi);
                }
                d[l] <= least + valley
            })
            .collect();
        let mut reached = out.to_vec();
        // Seeds: the voxels of `out` next to one that is not (the rest cannot lead anywhere).
        let mut stack: Vec<u32> = (0..d.len())
            .into_par_iter()
            .filter(|&l| {
                let mut edge = false;
                if out[l] {
                    neighbours6(m, l, |j| edge |= !out[j]);
                }
                edge
            })
            .map(|l| l as u32)
            .collect();
        while let Some(l) = stack.pop() {
            let l = l as usize;
            neighbours6(m, l, |j| {
                if !reached[j] && d[j] <= d[l] && d[j] > level && !floor[j] {
                    reached[j] = true;
                    stack.push(j as u32);
                }
            });
        }
        reached.into_iter().map(|r| !r).collect()
    }

    /// Calls `f` with each 6-neighbour of voxel `l` (linear index) of a box of `m` voxels.
    #[inline]
    fn neighbours6(m: [usize; 3], l: usize, mut f: impl FnMut(usize)) {
        let [mx, my, mz] = m;
        let plane = mx * my;
        let (x, y, z) = (l % mx, (l / mx) % my, l / plane);
        if x > 0 {
            f(l - 1);
        }
        if x + 1 < mx {
            f(l + 1);
        }
        if y > 0 {
            f(l - mx);
        }
        if y + 1 < my {
            f(l + mx);
        }
        if z > 0 {
            f(l - plane);
        }
        if z + 1 < mz {
            f(l + plane);
        }
    }

    /// Calls `f` with each 26-neighbour of voxel `l` (linear index) of a box of `m` voxels.
    #[inline]
    pub fn neighbours26(m: [usize; 3], l: usize, mut f: impl FnMut(usize)) {
        let [mx, my, mz] = m;
        let plane = mx * my;
        let (x, y, z) = (l % mx, (l / mx) % my, l / plane);
        for zz in z.saturating_sub(1)..=(z + 1).min(mz - 1) {
            for yy in y.saturating_sub(1)..=(y + 1).min(my - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(mx - 1) {
                    let j = (zz * my + yy) * mx + xx;
                    if j != l {
                        f(j);
                    }
                }
            }
        }
    }

    fn remove_specks(
        inside: &mut [bool],
        m: [usize; 3],
        rule: SpeckRule,
        seen: impl Fn(usize) -> bool,
    ) -> SurfaceReport {
        let mut label = vec![u32::MAX; inside.len()];
        let mut sizes: Vec<usize> = Vec::new();
        let mut any_seen: Vec<bool> = Vec::new();
        let mut stack: Vec<u32> = Vec::new();
        for seed in 0..inside.len() {
            if !inside[seed] || label[seed] != u32::MAX {
                continue;
            }
            let id = sizes.len() as u32;
            let mut size = 0usize;
            let mut was_seen = false;
            label[seed] = id;
            stack.push(seed as u32);
            while let Some(l) = stack.pop() {
                let l = l as usize;
                size += 1;
                was_seen = was_seen || seen(l);
                neighbours26(m, l, |j| {
                    if inside[j] && label[j] == u32::MAX {
                        label[j] = id;
                        stack.push(j as u32);
                    }
                });
            }
            sizes.push(size);
            any_seen.push(was_seen);
        }
        let largest = sizes.iter().copied().max().unwrap_or(0);
        let at_least = |s: usize, share: f32| s as f64 >= f64::from(share) * largest as f64;
        let keep: Vec<bool> = sizes
            .iter()
            .zip(&any_seen)
            .map(|(&s, &was_seen)| {
                s >= rule.min_voxels
                    && at_least(s, rule.share)
                    && (was_seen || s == largest || at_least(s, rule.unseen_share))
            })
            .collect();
        let mut report = SurfaceReport::default();
        for (s, &k) in sizes.iter().zip(&keep) {
            if k {
                report.components += 1;
                report.inside_voxels += s;
            } else {
                report.removed_components += 1;
                report.removed_voxels += s;
            }
        }
        if report.removed_components > 0 {
            for (v, &l) in inside.iter_mut().zip(&label) {
                if l != u32::MAX && !keep[l as usize] {
                    *v = false;
                }
            }
        }
        report
    }
}

/// A rough DF of an `n`³ level: random boxes and balls (some thinner than a voxel,
/// some specks), their unsigned distance truncated, with noise, flat valleys and a few
/// NaN; and the TSDF of its signed distance seen from −z at `n / factor` voxels.
fn rough_scene(n: usize, factor: usize, seed: u64) -> (Grid<f32>, ObservedLevel) {
    let mut rng = crate::rng::Rng::new(seed);
    let s = n as f32 / 32.0;
    let shapes: Vec<(bool, [f32; 3], [f32; 3])> = (0..12)
        .map(|k| {
            let c = [0, 1, 2].map(|_| rng.range(4.0, 28.0) * s);
            let h = [0, 1, 2].map(|_| {
                if k % 4 == 3 {
                    rng.range(0.1, 0.6) * s
                } else {
                    rng.range(0.2, 6.0) * s
                }
            });
            (rng.chance(0.3), c, h)
        })
        .collect();
    let signed_at = |p: [f32; 3]| {
        shapes
            .iter()
            .map(|&(ball, c, h)| {
                if ball {
                    let q = [0, 1, 2].map(|a| p[a] - c[a]);
                    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - h[0]
                } else {
                    box_sdf(
                        p,
                        [0, 1, 2].map(|a| c[a] - h[a]),
                        [0, 1, 2].map(|a| c[a] + h[a]),
                    )
                }
            })
            .fold(f32::INFINITY, f32::min)
    };
    let mut df = Grid::cube(n, 0.0f32);
    let mut truth = Grid::cube(n, 0.0f32);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                let t = signed_at(p);
                let i = df.index(x, y, z);
                truth.data_mut()[i] = t;
                let mut d = (t.abs() + rng.range(-0.15, 0.15)).clamp(0.0, TRUNCATION);
                if rng.chance(0.002) {
                    d = f32::NAN;
                } else if rng.chance(0.01) {
                    // Plateaus: equal distances side by side.
                    d = (d * 2.0).round() / 2.0;
                }
                df.data_mut()[i] = d;
            }
        }
    }
    let m = n / factor;
    let mut tsdf = Grid::cube(m, f32::NEG_INFINITY);
    for y in 0..m {
        for x in 0..m {
            for z in 0..m {
                let c = |v: usize| ((v * factor + factor / 2) as f32).min(n as f32 - 0.5);
                let t = signed_at([c(x), c(y), c(z)]) / factor as f32;
                let i = tsdf.index(x, y, z);
                tsdf.data_mut()[i] = t.min(TRUNCATION);
                if t < 0.0 {
                    break;
                }
            }
        }
    }
    (df, ObservedLevel::from_tsdf(&tsdf, n).unwrap())
}

fn assert_matches_reference(
    df: &Grid<f32>,
    observed: Option<&ObservedLevel>,
    opts: &SurfaceOptions,
    what: &str,
) {
    let fast = signed_field(df, observed, opts).unwrap();
    let (sdf, report) = reference::signed_field(df, observed, opts);
    assert_eq!(fast.report, report, "{what}");
    let differ = fast
        .sdf
        .data()
        .iter()
        .zip(sdf.data())
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    assert_eq!(differ, 0, "{what}: {differ} voxels differ ({report:?})");
}

#[test]
fn the_bit_rows_sign_every_voxel_as_the_voxel_by_voxel_reference() {
    // The scenes of the tests above.
    let body = ([30.0, 30.0, 30.0], [90.0, 90.0, 90.0]);
    let scenes = [
        vec![([30.0, 30.0, 30.0], [90.0, 80.0, 70.0])],
        vec![
            ([30.0, 60.0, 30.0], [90.0, 70.0, 90.0]),
            ([40.0, 10.0, 40.0], [42.0, 60.0, 42.0]),
            ([60.0, 20.0, 50.0], [85.0, 60.0, 51.0]),
        ],
        vec![body, ([110.0, 110.0, 110.0], [111.0, 111.0, 111.0])],
        // Touching the grid's border, where the box is not grown.
        vec![([0.0, 20.0, 20.0], [40.0, 128.0, 60.0])],
    ];
    let opts = SurfaceOptions::default();
    for (k, boxes) in scenes.iter().enumerate() {
        let (df, _) = boxes_df(boxes);
        assert_matches_reference(&df, None, &opts, &format!("scene {k}"));
    }
    // Rough scenes at every level and at sides that are no multiple of a word, with
    // observations at the level and coarser, and options that keep more or less.
    let options = [
        opts.clone(),
        SurfaceOptions {
            valley: 0.0,
            min_component_share: 0.0,
            min_component_voxels: 1,
            ..opts.clone()
        },
        SurfaceOptions {
            shell: Some(2.5),
            level: 1.5,
            valley: 0.4,
            min_unseen_share: 0.6,
            ..opts.clone()
        },
    ];
    for (seed, (n, factor)) in [(32, 1), (64, 2), (128, 4), (128, 1), (40, 4), (130, 2)]
        .into_iter()
        .enumerate()
    {
        let (df, observed) = rough_scene(n, factor, seed as u64);
        for (k, o) in options.iter().enumerate() {
            let what = format!("{n}³, factor {factor}, options {k}");
            assert_matches_reference(&df, Some(&observed), o, &what);
            if k == 0 {
                assert_matches_reference(&df, None, o, &format!("{what}, unobserved"));
            }
        }
    }
}

#[test]
fn a_row_fill_reaches_what_a_walk_along_the_row_reaches() {
    let mut rng = crate::rng::Rng::new(7);
    for n in [1usize, 5, 127, 128, 129, 200, 256, 300] {
        let w = n.div_ceil(128);
        for _ in 0..200 {
            let bits = |rng: &mut crate::rng::Rng, p: f32| -> Vec<bool> {
                (0..n).map(|_| rng.chance(p)).collect()
            };
            let density = rng.range(0.05, 0.95);
            let (s, up, dn) = (
                bits(&mut rng, 0.05),
                bits(&mut rng, density),
                bits(&mut rng, density),
            );
            let pack = |v: &[bool]| -> Vec<rows::Word> {
                let mut words = vec![0; w];
                for (x, &b) in v.iter().enumerate() {
                    words[x / 128] |= (b as rows::Word) << (x % 128);
                }
                words
            };
            let mut got = vec![0; w];
            rows::fill_row(&pack(&s), &pack(&up), &pack(&dn), &mut got);
            let mut want = s.clone();
            for x in 0..n {
                if s[x] {
                    let mut k = x + 1;
                    while k < n && up[k] {
                        want[k] = true;
                        k += 1;
                    }
                    let mut k = x;
                    while k > 0 && dn[k - 1] {
                        want[k - 1] = true;
                        k -= 1;
                    }
                }
            }
            assert_eq!(got, pack(&want), "n = {n}");
        }
    }
}

#[test]
fn runs_and_components_are_those_of_the_voxels() {
    let mut rng = crate::rng::Rng::new(3);
    for n in [3usize, 17, 130] {
        let p = rng.range(0.1, 0.5);
        let voxels: Vec<bool> = (0..n * n * n).map(|_| rng.chance(p)).collect();
        let bits = rows::RowBits::from_fn(n, |i| voxels[i]);
        // Runs cover exactly the set voxels.
        let mut covered = vec![false; n * n * n];
        let mut runs = Vec::new();
        for r in 0..n * n {
            runs.clear();
            bits.runs(r, &mut runs);
            for &(s, e) in &runs {
                assert!(s < e);
                for x in s..e {
                    covered[r * n + x as usize] = true;
                }
            }
        }
        assert_eq!(covered, voxels, "n = {n}");
        // Components: the labelling by 26-neighbours.
        let mut label = vec![usize::MAX; n * n * n];
        let mut sizes = Vec::new();
        for seed in 0..n * n * n {
            if !voxels[seed] || label[seed] != usize::MAX {
                continue;
            }
            let id = sizes.len();
            let mut stack = vec![seed];
            label[seed] = id;
            let mut size = 0;
            while let Some(l) = stack.pop() {
                size += 1;
                reference::neighbours26([n; 3], l, |j| {
                    if voxels[j] && label[j] == usize::MAX {
                        label[j] = id;
                        stack.push(j);
                    }
                });
            }
            sizes.push(size);
        }
        let comps = rows::components26(&bits);
        assert_eq!(comps.len(), sizes.len(), "n = {n}");
        for (c, &size) in comps.iter().zip(&sizes) {
            let id = label[c[0].0 as usize * n + c[0].1 as usize];
            let mut count = 0;
            for &(r, s, e) in c {
                for x in s..e {
                    assert_eq!(label[r as usize * n + x as usize], id);
                    count += 1;
                }
            }
            assert_eq!(count, size);
        }
    }
}
