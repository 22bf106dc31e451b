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
