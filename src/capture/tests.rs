//! Tests of the capture stage on rendered scenes: a procedural shape standing on a
//! floor quad (the floor is added here, not in the scanner), seen by a few cameras.

use super::input::transpose;
use super::*;
use crate::conventions::{COARSE_DIM, LEVELS, is_known};
use crate::datagen::{SeedRange, model_seed};
use crate::scan::{DepthRenderer, Intrinsics, Pose};

/// A procedural shape in metres: its object-frame cube mapped to [-0.5, 0.5]³.
fn shape(class: &str) -> Mesh {
    let mut m = crate::shapes::generate(class, model_seed(9, SeedRange::Train, 1)).unwrap();
    m.transform(|p| {
        [
            (p[0] - 16.0) / 32.0,
            (p[1] - 16.0) / 32.0,
            (p[2] - 16.0) / 32.0,
        ]
    });
    m
}

/// The mesh with a square floor (side `side` m, centred under the origin) at its lowest
/// point, so that the shape stands on it.
fn with_floor(mesh: &Mesh, side: f32) -> (Mesh, f32) {
    let (lo, _) = mesh.bounds().unwrap();
    let y = lo[1];
    let mut m = mesh.clone();
    let h = side / 2.0;
    let a = m.push_vertex([-h, y, -h]);
    let b = m.push_vertex([h, y, -h]);
    let c = m.push_vertex([h, y, h]);
    let d = m.push_vertex([-h, y, h]);
    m.push_triangle(a, b, c);
    m.push_triangle(a, c, d);
    m.normals.clear();
    (m, y)
}

fn intrinsics(w: usize, h: usize, f: f32) -> Intrinsics {
    Intrinsics {
        width: w,
        height: h,
        fx: f,
        fy: f,
        cx: (w as f32 - 1.0) / 2.0,
        cy: (h as f32 - 1.0) / 2.0,
    }
}

/// OpenCV camera-to-world poses on a circle, above the object, looking at it.
fn poses(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|i| {
            let a = 0.4 + i as f32 * 0.9;
            let eye = [1.6 * a.sin(), 0.8, 1.6 * a.cos()];
            Pose::look_at(eye, [0.0, -0.1, 0.0], [0.0, 1.0, 0.0]).unwrap()
        })
        .collect()
}

/// Frames of `mesh` as raw millimetres (`metres = false`) or f32 metres.
fn render(mesh: &Mesh, intr: &Intrinsics, poses: &[Pose], metres: bool) -> Vec<CaptureFrame> {
    let r = DepthRenderer::new(mesh).unwrap();
    poses
        .iter()
        .map(|p| {
            let f = r.render(intr, p, 1000.0, 6.0).unwrap();
            let depth = if metres {
                Depth::Metres(
                    f.depth
                        .iter()
                        .map(|&d| if d == 0 { 0.0 } else { d as f32 / 1000.0 })
                        .collect(),
                )
            } else {
                Depth::Raw(f.depth)
            };
            CaptureFrame {
                depth,
                pose: *p,
                color: None,
            }
        })
        .collect()
}

fn spec(intr: Intrinsics) -> CaptureSpec {
    CaptureSpec {
        depth_max: 6.0,
        ..CaptureSpec::new(intr)
    }
}

fn unit_box() -> WorldBox {
    WorldBox {
        origin: [-0.5; 3],
        size: [1.0; 3],
    }
}

/// Largest difference of two grids, and whether their known masks agree.
fn compare(a: &crate::grid::Grid<f32>, b: &crate::grid::Grid<f32>) -> (f32, usize) {
    let mut worst = 0.0f32;
    let mut mask_diff = 0;
    for (x, y) in a.data().iter().zip(b.data()) {
        if is_known(*x) != is_known(*y) {
            mask_diff += 1;
        } else if x.is_finite() && y.is_finite() {
            worst = worst.max((x - y).abs());
        }
    }
    (worst, mask_diff)
}

/// Known voxels of both whose values differ by more than `tol`.
fn far_apart(a: &crate::grid::Grid<f32>, b: &crate::grid::Grid<f32>, tol: f32) -> usize {
    a.data()
        .iter()
        .zip(b.data())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (*x - *y).abs() > tol)
        .count()
}

fn surface_voxels(g: &crate::grid::Grid<f32>) -> usize {
    g.data().iter().filter(|v| v.abs() < 0.5).count()
}

#[test]
fn a_floor_is_found_and_removed_and_the_box_never_spans_it() {
    let intr = intrinsics(160, 120, 140.0);
    let obj = shape("chair");
    let (lo, hi) = obj.bounds().unwrap();
    let (scene, floor_y) = with_floor(&obj, 5.0);
    let ps = poses(3);
    let frames = render(&scene, &intr, &ps, false);
    let c = capture(&spec(intr), &frames, None).unwrap();
    let fl = c.floor.expect("the floor is found");
    assert!((fl.height - floor_y).abs() < 0.01, "{fl:?} vs {floor_y}");
    assert_eq!(fl.normal, [0.0, 1.0, 0.0]);
    assert!(fl.removed_points > 1000, "{fl:?}");
    // The estimated box is the chair's, not the 5 m floor's.
    let b = c.estimated_box.unwrap();
    for a in 0..3 {
        assert!(
            b.origin[a] > lo[a] - 0.05 && b.max()[a] < hi[a] + 0.05,
            "axis {a}: {b:?} vs {lo:?}..{hi:?}"
        );
        assert!(b.size[a] > 0.6 * (hi[a] - lo[a]), "axis {a}: {b:?}");
    }
    assert!(
        (b.origin[1] - floor_y).abs() < 0.02,
        "stands on the floor: {b:?}"
    );

    // The same chair without a floor: about the same box, no floor found (empty
    // pixels unknown as with the floor, which `auto` decides there).
    assert_eq!(c.empty.applied, EmptyMode::Unknown);
    let unknown = CaptureSpec {
        empty: EmptyMode::Unknown,
        ..spec(intr)
    };
    let alone = capture(&unknown, &render(&obj, &intr, &ps, false), None).unwrap();
    assert!(alone.floor.is_none(), "{:?}", alone.floor);
    let ba = alone.estimated_box.unwrap();
    for a in 0..3 {
        assert!((ba.origin[a] - b.origin[a]).abs() < 0.04, "{ba:?} vs {b:?}");
        assert!((ba.size[a] - b.size[a]).abs() < 0.06, "{ba:?} vs {b:?}");
    }
    // The observed surface is the chair's in both (the floor's rays are carved free
    // instead, so more voxels are known); with the floor kept, the box spans it.
    let (sf, sa) = (
        surface_voxels(c.scan.sdf()),
        surface_voxels(alone.scan.sdf()),
    );
    assert!(sf.abs_diff(sa) * 4 < sa, "{sf} vs {sa}");
    assert!(c.known_voxels > alone.known_voxels);
    let kept = capture(
        &CaptureSpec {
            floor: FloorMode::Keep,
            ..spec(intr)
        },
        &frames,
        None,
    )
    .unwrap();
    assert!(kept.floor.is_none());
    assert!(
        kept.estimated_box.unwrap().size[0] > 1.5,
        "{:?}",
        kept.estimated_box
    );
}

#[test]
fn shapes_alone_have_no_floor() {
    let intr = intrinsics(160, 120, 140.0);
    for class in ["chair", "table", "lamp", "sofa", "cabinet", "car"] {
        let c = capture(
            &spec(intr),
            &render(&shape(class), &intr, &poses(3), false),
            None,
        )
        .unwrap();
        assert!(c.floor.is_none(), "{class}: {:?}", c.floor);
    }
}

#[test]
fn a_client_box_is_kept_and_its_floor_slab_removed() {
    let intr = intrinsics(160, 120, 140.0);
    let obj = shape("table");
    let (scene, floor_y) = with_floor(&obj, 5.0);
    let frames = render(&scene, &intr, &poses(3), false);
    let s = CaptureSpec {
        world_box: Some(unit_box()),
        ..spec(intr)
    };
    let c = capture(&s, &frames, None).unwrap();
    assert!(c.estimated_box.is_none());
    let f = *c.scan.frame().unwrap();
    assert_eq!(f, ObjectFrame::from_grid_box([-0.5; 3], [1.0; 3]).unwrap());
    let fl = c.floor.expect("floor");
    assert!((fl.height - floor_y).abs() < 0.01);
    let kept = capture(
        &CaptureSpec {
            floor: FloorMode::Keep,
            ..s.clone()
        },
        &frames,
        None,
    )
    .unwrap();
    // The floor layer (32³ voxel row at the floor height, outside the table's legs):
    // a surface with the floor kept, free or unknown with it removed.
    let g = 128usize;
    let k = ((floor_y + 0.5) * g as f32) as usize;
    let slab = |scan: &PartialScan| {
        let grid = scan.observation(g).unwrap();
        (0..g)
            .flat_map(|z| (0..g).map(move |x| (x, z)))
            .filter(|&(x, z)| grid.get(x, k, z).abs() < 0.5)
            .count()
    };
    let (with, without) = (slab(&kept.scan), slab(&c.scan));
    assert!(with > 2000, "{with}");
    assert!(without * 10 < with, "{without} vs {with}");
    // The table itself is still there.
    assert!(surface_voxels(c.scan.sdf()) > 100);
}

#[test]
fn opengl_poses_give_the_opencv_scan() {
    let intr = intrinsics(160, 120, 140.0);
    let frames = render(&shape("sofa"), &intr, &poses(2), false);
    let cv = capture(&spec(intr), &frames, None).unwrap();
    let flip = Pose::from_rotation_translation(
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        [0.0; 3],
    )
    .unwrap();
    let gl_frames: Vec<CaptureFrame> = frames
        .iter()
        .map(|f| CaptureFrame {
            depth: f.depth.clone(),
            pose: f.pose.compose(&flip),
            color: None,
        })
        .collect();
    // A GL camera looks along its −z.
    let fwd = gl_frames[0].pose.transform_vector([0.0, 0.0, -1.0]);
    let want = frames[0].pose.forward();
    assert!((0..3).all(|a| (fwd[a] - want[a]).abs() < 1e-5));
    let gl = capture(
        &CaptureSpec {
            convention: CameraConvention::OpenGl,
            ..spec(intr)
        },
        &gl_frames,
        None,
    )
    .unwrap();
    for level in LEVELS {
        let (worst, mask) = compare(
            cv.scan.observation(level).unwrap(),
            gl.scan.observation(level).unwrap(),
        );
        assert!(worst < 1e-3 && mask == 0, "{level}: {worst} {mask}");
    }
    assert_eq!(cv.estimated_box, gl.estimated_box);
    // Read as OpenCV, the same GL poses look away from the object.
    let wrong = capture(&spec(intr), &gl_frames, None);
    assert!(wrong.map_or(true, |w| w.known_voxels != cv.known_voxels));
}

#[test]
fn float_metres_equal_the_u16_path() {
    let intr = intrinsics(160, 120, 140.0);
    let (scene, _) = with_floor(&shape("chair"), 5.0);
    let ps = poses(2);
    let raw = capture(&spec(intr), &render(&scene, &intr, &ps, false), None).unwrap();
    let flt = capture(&spec(intr), &render(&scene, &intr, &ps, true), None).unwrap();
    for level in LEVELS {
        let (worst, mask) = compare(
            raw.scan.observation(level).unwrap(),
            flt.scan.observation(level).unwrap(),
        );
        // The fine levels keep a thin part's value in 1/32 voxel (scan::fine): the
        // readings' rounding may move it by one such step.
        let tol = if level > COARSE_DIM {
            2e-3 + 1.0 / 32.0
        } else {
            2e-3
        };
        assert!(worst < tol && mask == 0, "{level}: {worst} {mask}");
    }
    assert_eq!(
        raw.floor.unwrap().removed_points,
        flt.floor.unwrap().removed_points
    );
    let (a, b) = (raw.estimated_box.unwrap(), flt.estimated_box.unwrap());
    assert!((0..3).all(|i| (a.origin[i] - b.origin[i]).abs() < 1e-3));
    // NaN and ∞ mean no reading, like 0.
    let mut frames = render(&scene, &intr, &ps, true);
    if let Depth::Metres(m) = &mut frames[0].depth {
        for z in m.iter_mut().filter(|z| **z == 0.0) {
            *z = f32::NAN;
        }
    }
    let nan = capture(&spec(intr), &frames, None).unwrap();
    assert_eq!(compare(flt.scan.sdf(), nan.scan.sdf()).1, 0);
}

#[test]
fn another_up_axis_gives_the_same_scan_in_the_client_world() {
    let intr = intrinsics(160, 120, 140.0);
    let (scene, _) = with_floor(&shape("table"), 5.0);
    let ps = poses(2);
    let frames = render(&scene, &intr, &ps, false);
    let base = capture(&spec(intr), &frames, None).unwrap();
    for up in [UpAxis::PosZ, UpAxis::NegX, UpAxis::NegY] {
        // The same scene in a world where `up` is up: p_client = from_y_up(p).
        let r = Pose::from_rotation_translation(transpose(up.rotation()), [0.0; 3]).unwrap();
        let moved: Vec<CaptureFrame> = frames
            .iter()
            .map(|f| CaptureFrame {
                depth: f.depth.clone(),
                pose: r.compose(&f.pose),
                color: None,
            })
            .collect();
        let c = capture(&CaptureSpec { up, ..spec(intr) }, &moved, None).unwrap();
        let (worst, mask) = compare(base.scan.sdf(), c.scan.sdf());
        assert!(worst < 1e-3 && mask == 0, "{up:?}: {worst} {mask}");
        let fl = c.floor.expect("floor");
        assert_eq!(fl.normal, up.vector());
        // The estimated box is the base one, in the client's axes.
        let want = base.estimated_box.unwrap().map(|p| up.from_y_up(p));
        let got = c.estimated_box.unwrap();
        assert!(
            (0..3).all(|a| (want.origin[a] - got.origin[a]).abs() < 1e-4),
            "{up:?}: {want:?} vs {got:?}"
        );
        // A client box given in its axes is the same grid.
        let boxed = capture(
            &CaptureSpec {
                up,
                world_box: Some(unit_box().map(|p| up.from_y_up(p))),
                ..spec(intr)
            },
            &moved,
            None,
        )
        .unwrap();
        let base_boxed = capture(
            &CaptureSpec {
                world_box: Some(unit_box()),
                ..spec(intr)
            },
            &frames,
            None,
        )
        .unwrap();
        assert!(compare(base_boxed.scan.sdf(), boxed.scan.sdf()).0 < 1e-3);
        // Meshes go back into the client's world.
        let mut m = Mesh::new();
        m.push_vertex([0.0, 1.0, 0.0]);
        c.to_client_world(&mut m);
        let v = up.vector();
        assert!((0..3).all(|a| (m.positions[0][a] - v[a]).abs() < 1e-6));
    }
}

#[test]
fn an_arkit_frame_at_phone_resolution() {
    // 256×192 float metres, OpenGL poses, a floor, no box: the ARKit case.
    let intr = intrinsics(256, 192, 212.0);
    let (scene, floor_y) = with_floor(&shape("chair"), 5.0);
    let flip = Pose::from_rotation_translation(
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        [0.0; 3],
    )
    .unwrap();
    let ps = poses(3);
    let frames: Vec<CaptureFrame> = render(&scene, &intr, &ps, true)
        .into_iter()
        .map(|f| CaptureFrame {
            pose: f.pose.compose(&flip),
            ..f
        })
        .collect();
    let c = capture(
        &CaptureSpec {
            convention: CameraConvention::OpenGl,
            ..spec(intr)
        },
        &frames,
        None,
    )
    .unwrap();
    assert!((c.floor.unwrap().height - floor_y).abs() < 0.01);
    assert!(c.estimated_box.unwrap().size[0] < 1.0);
    assert!(c.known_voxels > 2000, "{}", c.known_voxels);
    assert_eq!(c.scan.finest_observed(), 128);
    assert_eq!(c.timings.fuse.len(), 3);
}

#[test]
fn fine_levels_are_in_their_own_voxels() {
    let intr = intrinsics(160, 120, 140.0);
    let c = capture(
        &CaptureSpec {
            world_box: Some(unit_box()),
            ..spec(intr)
        },
        &render(&shape("cabinet"), &intr, &poses(2), false),
        None,
    )
    .unwrap();
    let s32 = surface_voxels(c.scan.sdf());
    let s64 = surface_voxels(c.scan.observation(64).unwrap());
    let s128 = surface_voxels(c.scan.observation(128).unwrap());
    // A surface layer of half a voxel: ~4× more voxels per level.
    assert!(s64 > 3 * s32 && s128 > 3 * s64, "{s32} {s64} {s128}");
    for l in LEVELS {
        let g = c.scan.observation(l).unwrap();
        assert!(
            g.data()
                .iter()
                .all(|v| *v <= 3.0 && (*v >= -3.0 || *v == f32::NEG_INFINITY))
        );
        // Observed free space far from the cabinet at every level.
        assert!(g.data().contains(&3.0));
    }
    // Only the 32³ level when asked.
    let coarse = capture(
        &CaptureSpec {
            world_box: Some(unit_box()),
            levels: vec![32],
            ..spec(intr)
        },
        &render(&shape("cabinet"), &intr, &poses(2), false),
        None,
    )
    .unwrap();
    assert_eq!(coarse.scan.finest_observed(), 32);
    assert_eq!(compare(coarse.scan.sdf(), c.scan.sdf()), (0.0, 0));
}

#[test]
fn streamed_frames_fuse_like_the_batch() {
    let intr = intrinsics(160, 120, 140.0);
    let (scene, _) = with_floor(&shape("chair"), 5.0);
    let frames = render(&scene, &intr, &poses(3), false);
    let s = CaptureSpec {
        world_box: Some(unit_box()),
        ..spec(intr)
    };
    let batch = capture(&s, &frames, None).unwrap();
    let mut f = CaptureFusion::new(s.clone()).unwrap();
    for fr in &frames {
        f.add(fr).unwrap();
    }
    let streamed = f.finish().unwrap();
    assert_eq!(streamed.frames, 3);
    assert!(streamed.floor.is_some());
    // The floor comes from the first frame alone there: the same plane within a mm.
    assert!((streamed.floor.unwrap().height - batch.floor.unwrap().height).abs() < 2e-3);
    assert!(compare(batch.scan.sdf(), streamed.scan.sdf()).1 < 50);
    let e = CaptureFusion::new(spec(intr)).unwrap_err();
    assert!(e.to_string().starts_with("box: required"), "{e}");
    assert!(CaptureFusion::new(s).unwrap().finish().is_err());
}

#[test]
fn empty_pixels_auto_is_free_for_a_segmented_object_and_unknown_with_a_background() {
    let intr = intrinsics(160, 120, 140.0);
    let obj = shape("chair");
    let ps = poses(3);
    let alone = render(&obj, &intr, &ps, false);
    let (scene, _) = with_floor(&obj, 5.0);
    let on_floor = render(&scene, &intr, &ps, false);
    let with = |empty, world_box| CaptureSpec {
        empty,
        world_box,
        ..spec(intr)
    };
    let run = |s: &CaptureSpec, frames: &[CaptureFrame]| capture(s, frames, None).unwrap();
    for world_box in [Some(unit_box()), None] {
        // The chair alone: every reading in its box, so auto carves like free.
        let auto = run(&with(EmptyMode::Auto, world_box), &alone);
        let free = run(&with(EmptyMode::Free, world_box), &alone);
        let unknown = run(&with(EmptyMode::Unknown, world_box), &alone);
        let d = auto.empty;
        assert_eq!((d.requested, d.applied), (EmptyMode::Auto, EmptyMode::Free));
        assert!(
            !d.floor && d.background_share <= 0.01 && d.readings > 1000,
            "{d:?}"
        );
        assert_eq!(compare(auto.scan.sdf(), free.scan.sdf()), (0.0, 0));
        // Explicit values are honoured, and measured the same way.
        assert_eq!(free.empty.applied, EmptyMode::Free);
        assert_eq!(unknown.empty.applied, EmptyMode::Unknown);
        assert_eq!(unknown.empty.background_share, d.background_share);
        assert!(
            unknown.known_voxels * 2 < free.known_voxels,
            "{world_box:?}"
        );
        // On a floor: a background, so auto leaves the empty pixels unknown.
        let auto = run(&with(EmptyMode::Auto, world_box), &on_floor);
        let unknown = run(&with(EmptyMode::Unknown, world_box), &on_floor);
        let d = auto.empty;
        assert_eq!((d.applied, d.floor), (EmptyMode::Unknown, true), "{d:?}");
        assert!(d.background_share > 0.05, "{d:?}");
        assert_eq!(compare(auto.scan.sdf(), unknown.scan.sdf()), (0.0, 0));
        let free = run(&with(EmptyMode::Free, world_box), &on_floor);
        assert_eq!(free.empty.applied, EmptyMode::Free);
        assert!(free.known_voxels > auto.known_voxels);
        // The floor kept (not looked for): with the client's box its readings outside
        // the box decide alone. Without a box the estimated one spans the kept floor
        // (see the first test), so every reading is inside it and auto carves.
        let keep = CaptureSpec {
            floor: FloorMode::Keep,
            ..with(EmptyMode::Auto, world_box)
        };
        let d = run(&keep, &on_floor).empty;
        if world_box.is_some() {
            assert_eq!((d.applied, d.floor), (EmptyMode::Unknown, false), "{d:?}");
            assert!(d.background_share > 0.05, "{d:?}");
        } else {
            assert_eq!((d.applied, d.floor), (EmptyMode::Free, false), "{d:?}");
        }
    }
    // Streamed: auto is decided at the end on every frame, as the batch decides it.
    for (frames, applied) in [(&alone, EmptyMode::Free), (&on_floor, EmptyMode::Unknown)] {
        let s = with(EmptyMode::Auto, Some(unit_box()));
        let mut f = CaptureFusion::new(s.clone()).unwrap();
        for fr in frames.iter() {
            f.add(fr).unwrap();
        }
        let streamed = f.finish().unwrap();
        assert_eq!(streamed.empty.applied, applied);
        let batch = run(&s, frames);
        let (worst, masks) = compare(batch.scan.sdf(), streamed.scan.sdf());
        if applied == EmptyMode::Free {
            // Only the order of the running average differs.
            assert!(worst < 1e-4 && masks == 0, "{worst} {masks}");
        }
    }
}

#[test]
fn bad_values_name_the_field() {
    let intr = intrinsics(8, 6, 10.0);
    let frame = CaptureFrame {
        depth: Depth::Raw(vec![1000; 48]),
        pose: Pose::identity(),
        color: None,
    };
    let err = |s: CaptureSpec| capture(&s, std::slice::from_ref(&frame), None).unwrap_err();
    let field = |e: CaptureError| match e {
        CaptureError::Spec { field, .. } => field,
        e => panic!("{e}"),
    };
    let mut bad = spec(intr);
    bad.intrinsics.fx = -1.0;
    assert_eq!(field(err(bad)), "intrinsics.fx");
    assert_eq!(
        field(err(CaptureSpec {
            depth_scale: 0.0,
            ..spec(intr)
        })),
        "depth_scale"
    );
    assert_eq!(
        field(err(CaptureSpec {
            depth_max: f32::NAN,
            ..spec(intr)
        })),
        "depth_max"
    );
    assert_eq!(
        field(err(CaptureSpec {
            world_box: Some(WorldBox {
                origin: [0.0; 3],
                size: [1.0, 0.0, 1.0]
            }),
            ..spec(intr)
        })),
        "box.size"
    );
    assert_eq!(
        field(err(CaptureSpec {
            levels: vec![64, 128],
            ..spec(intr)
        })),
        "levels"
    );
    let short = CaptureFrame {
        depth: Depth::Metres(vec![1.0; 47]),
        pose: Pose::identity(),
        color: None,
    };
    match capture(&spec(intr), &[frame.clone(), short], None).unwrap_err() {
        CaptureError::Frame { index, field, .. } => assert_eq!((index, field), (1, "depth")),
        e => panic!("{e}"),
    }
    let mut m = Pose::identity().to_row_major();
    m[0] = 2.0;
    let skew = CaptureFrame {
        pose: Pose::from_row_major(m).unwrap(),
        ..frame.clone()
    };
    match capture(&spec(intr), &[skew], None).unwrap_err() {
        CaptureError::Frame { index, field, .. } => assert_eq!((index, field), (0, "pose")),
        e => panic!("{e}"),
    }
    assert!(matches!(
        capture(&spec(intr), &[], None),
        Err(CaptureError::Frames(_))
    ));
    let stop = AtomicBool::new(true);
    assert_eq!(
        capture(&spec(intr), std::slice::from_ref(&frame), Some(&stop)).unwrap_err(),
        CaptureError::Cancelled
    );
    assert!(UpAxis::from_vector([0.0, 0.0, 0.0]).is_err());
    assert!(UpAxis::from_vector([f32::NAN, 1.0, 0.0]).is_err());
    assert!(UpAxis::from_vector([0.1, 1.0, 0.0]).is_err());
    assert_eq!(UpAxis::from_vector([0.0, -3.0, 0.0]), Ok(UpAxis::NegY));
    assert_eq!(UpAxis::from_vector([0.0, 0.0, 0.5]), Ok(UpAxis::PosZ));
    assert!(CameraConvention::parse("directx").is_err());
    assert_eq!(
        CameraConvention::parse("OpenGL"),
        Ok(CameraConvention::OpenGl)
    );
}

#[test]
fn up_rotations_are_proper_and_take_up_to_y() {
    for up in [
        UpAxis::PosX,
        UpAxis::NegX,
        UpAxis::PosY,
        UpAxis::NegY,
        UpAxis::PosZ,
        UpAxis::NegZ,
    ] {
        assert_eq!(up.to_y_up(up.vector()), [0.0, 1.0, 0.0], "{up:?}");
        let r = up.rotation();
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert_eq!(det, 1.0, "{up:?}");
        let p = [0.3, -1.2, 2.5];
        assert_eq!(up.from_y_up(up.to_y_up(p)), p);
    }
}

// ---------------------------------------------------------------- captures on disk

/// A unit quaternion (x, y, z, w) of a rotation matrix (rows).
fn quaternion(r: [[f32; 3]; 3]) -> [f64; 4] {
    let r = r.map(|row| row.map(f64::from));
    let tr = r[0][0] + r[1][1] + r[2][2];
    if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
            0.25 * s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[2][1] - r[1][2]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
            (r[0][2] - r[2][0]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
            (r[1][0] - r[0][1]) / s,
        ]
    }
}

fn raw(f: &CaptureFrame) -> &[u16] {
    match &f.depth {
        Depth::Raw(v) => v,
        Depth::Metres(_) => panic!("raw frames expected"),
    }
}

fn load_all(c: &disk::DiskCapture) -> Vec<CaptureFrame> {
    (0..c.frames.len()).map(|i| c.load(i).unwrap()).collect()
}

#[test]
fn redwood_and_tum_folders_fuse_like_the_frames_in_memory() {
    let intr = intrinsics(160, 120, 140.0);
    let (scene, _) = with_floor(&shape("chair"), 5.0);
    let ps = poses(3);
    let frames = render(&scene, &intr, &ps, false);
    let memory = capture(&spec(intr), &frames, None).unwrap();

    // Open3D / Redwood, as the virtual scanner writes it.
    let dir = tempfile::tempdir().unwrap();
    let pairs: Vec<(Vec<u16>, Pose)> = frames.iter().map(|f| (raw(f).to_vec(), f.pose)).collect();
    disk::write_redwood(dir.path(), &intr, &pairs).unwrap();
    let c = disk::open(dir.path(), &disk::DiskOptions::default()).unwrap();
    assert_eq!(c.layout, disk::Layout::Redwood);
    assert_eq!(c.spec.intrinsics, intr);
    assert_eq!(c.spec.depth_scale, 1000.0);
    assert_eq!(c.frames.len(), 3);
    let mut sp = c.spec.clone();
    sp.depth_max = 6.0;
    let loaded = load_all(&c);
    assert!(loaded.iter().zip(&frames).all(|(a, b)| raw(a) == raw(b)));
    let from_disk = capture(&sp, &loaded, None).unwrap();
    for level in LEVELS {
        let (worst, mask) = compare(
            memory.scan.observation(level).unwrap(),
            from_disk.scan.observation(level).unwrap(),
        );
        assert!(worst < 1e-3 && mask == 0, "redwood {level}: {worst} {mask}");
    }
    // At most two frames, evenly spaced: the first and the last.
    let two = disk::open(
        dir.path(),
        &disk::DiskOptions {
            max_frames: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(two.frames.len(), 2);
    assert_eq!(two.frames[1].depth_path, c.frames[2].depth_path);

    // TUM RGB-D: factor 5000, poses as quaternions matched by time, one image without a
    // pose near it, and the folder's own intrinsics.
    let tum = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tum.path().join("depth")).unwrap();
    let mut depth_txt = String::from("# depth maps\n# timestamp filename\n");
    let mut gt = String::from("# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n");
    for (i, f) in frames.iter().enumerate() {
        let t = 1305031102.0 + i as f64;
        let px: Vec<u16> = raw(f).iter().map(|&d| d.saturating_mul(5)).collect();
        let name = format!("depth/{t:.6}.png");
        std::fs::write(tum.path().join(&name), disk::encode_png16(160, 120, &px)).unwrap();
        depth_txt.push_str(&format!("{t:.6} {name}\n"));
        let m = f.pose.to_row_major();
        let q = quaternion([[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]]);
        gt.push_str(&format!(
            "{:.4} {} {} {} {} {} {} {}\n",
            t + 0.005,
            m[3],
            m[7],
            m[11],
            q[0],
            q[1],
            q[2],
            q[3]
        ));
    }
    let lonely = "depth/1305031200.000000.png";
    std::fs::write(
        tum.path().join(lonely),
        disk::encode_png16(160, 120, &vec![0; 160 * 120]),
    )
    .unwrap();
    depth_txt.push_str(&format!("1305031200.000000 {lonely}\n"));
    std::fs::write(tum.path().join("depth.txt"), depth_txt).unwrap();
    std::fs::write(tum.path().join("groundtruth.txt"), gt).unwrap();
    std::fs::copy(
        dir.path().join("intrinsic.json"),
        tum.path().join("intrinsic.json"),
    )
    .unwrap();
    let c = disk::open(tum.path(), &disk::DiskOptions::default()).unwrap();
    assert_eq!(
        (c.layout, c.frames.len(), c.unmatched),
        (disk::Layout::Tum, 3, 1)
    );
    assert_eq!(c.spec.depth_scale, 5000.0);
    let mut sp = c.spec.clone();
    sp.depth_max = 6.0;
    let from_tum = capture(&sp, &load_all(&c), None).unwrap();
    for level in LEVELS {
        let (a, b) = (
            memory.scan.observation(level).unwrap(),
            from_tum.scan.observation(level).unwrap(),
        );
        let (worst, mask) = compare(a, b);
        // The fine levels' thin-part rule is a threshold (scan::fine): poses rounded
        // to TUM's four decimals move a few voxels across it.
        let far = far_apart(a, b, 0.05);
        assert!(
            worst < 1.0 && far < 20 && mask < 20,
            "tum {level}: {worst} {far} {mask}"
        );
    }
    // Without intrinsic.json, TUM's recommended default.
    std::fs::remove_file(tum.path().join("intrinsic.json")).unwrap();
    let c = disk::open(tum.path(), &disk::DiskOptions::default()).unwrap();
    assert_eq!(c.spec.intrinsics, disk::tum_default_intrinsics());
    let e = c.load(0).unwrap_err().to_string();
    assert!(
        e.contains(".png") && e.contains("160×120 but the intrinsics describe 640×480"),
        "{e}"
    );
}

#[test]
fn bad_capture_files_name_the_file_and_the_line() {
    let intr = intrinsics(8, 6, 10.0);
    let dir = tempfile::tempdir().unwrap();
    let pose = Pose::look_at([0.0, 0.5, 2.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
    disk::write_redwood(
        dir.path(),
        &intr,
        &[(vec![1000; 48], pose), (vec![900; 48], pose)],
    )
    .unwrap();
    let open = |d: &std::path::Path| disk::open(d, &disk::DiskOptions::default()).map(|_| ());
    assert!(open(dir.path()).is_ok());
    let log = dir.path().join("trajectory.log");
    let good = std::fs::read_to_string(&log).unwrap();
    let err = |d: &std::path::Path| open(d).unwrap_err().to_string();

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2] = "0 1 zero 0".into();
    std::fs::write(&log, lines.join("\n")).unwrap();
    let e = err(dir.path());
    assert!(
        e.contains("trajectory.log:3") && e.contains("\"zero\" is not a finite number"),
        "{e}"
    );

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[1] = "2 0 0 0".into();
    std::fs::write(&log, lines.join("\n")).unwrap();
    let e = err(dir.path());
    assert!(e.contains("trajectory.log:5"), "non-rigid pose: {e}");

    std::fs::write(&log, good.lines().take(7).collect::<Vec<_>>().join("\n")).unwrap();
    assert!(err(dir.path()).contains("not a multiple of 5"));
    std::fs::write(&log, good.lines().take(5).collect::<Vec<_>>().join("\n")).unwrap();
    assert!(err(dir.path()).contains("1 poses but 2 depth images"));
    std::fs::write(&log, &good).unwrap();

    let json = dir.path().join("intrinsic.json");
    std::fs::write(
        &json,
        r#"{"width": 8, "height": 6, "intrinsic_matrix": [10, 0, 0, 0, 10, 0, 3.5, 2.5]}"#,
    )
    .unwrap();
    assert!(err(dir.path()).contains("intrinsic.json: intrinsic_matrix must hold 9 numbers"));
    std::fs::write(
        &json,
        r#"{"width": 8, "height": 6, "intrinsic_matrix": [10, 0, 0, 0.5, 10, 0, 3.5, 2.5, 1]}"#,
    )
    .unwrap();
    assert!(err(dir.path()).contains("no skew"));
    std::fs::write(&json, r#"{"width": 0, "height": 6}"#).unwrap();
    assert!(err(dir.path()).contains("width must be a positive integer"));
    std::fs::write(&json, "{").unwrap();
    assert!(err(dir.path()).contains("intrinsic.json:1"));

    // A depth image of the wrong kind names its file.
    let tum = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tum.path().join("depth")).unwrap();
    std::fs::write(tum.path().join("depth/a.png"), b"not a png").unwrap();
    std::fs::write(tum.path().join("depth.txt"), "# c\n1.0 depth/a.png\n").unwrap();
    std::fs::write(tum.path().join("groundtruth.txt"), "1.0 0 0 0 0 0 0 1\n").unwrap();
    let c = disk::open(
        tum.path(),
        &disk::DiskOptions {
            intrinsics: Some(intr),
            ..Default::default()
        },
    )
    .unwrap();
    let e = c.load(0).unwrap_err().to_string();
    assert!(e.contains("depth/a.png: not a valid PNG"), "{e}");
    std::fs::write(
        tum.path().join("groundtruth.txt"),
        "1.0 0 0 0 0 0 0.5 0.5\n",
    )
    .unwrap();
    let e = err(tum.path());
    assert!(
        e.contains("groundtruth.txt:1") && e.contains("length 1"),
        "{e}"
    );
    std::fs::write(tum.path().join("groundtruth.txt"), "9.0 0 0 0 0 0 0 1\n").unwrap();
    assert!(err(tum.path()).contains("no pose within 0.02 s"));
    std::fs::write(tum.path().join("depth.txt"), "1.0\n").unwrap();
    assert!(err(tum.path()).contains("depth.txt:1: expected \"timestamp filename\""));
    std::fs::write(tum.path().join("depth.txt"), "1.0 ../../etc/passwd\n").unwrap();
    assert!(err(tum.path()).contains("outside the capture folder"));

    let empty = tempfile::tempdir().unwrap();
    assert!(err(empty.path()).contains("neither an Open3D/Redwood capture"));
    assert!(err(&empty.path().join("missing")).contains("not a folder"));
    assert_eq!(disk::Layout::parse("open3d"), Ok(disk::Layout::Redwood));
    assert!(disk::Layout::parse("kinect").is_err());
}

/// The pieces of the surface a capture observed at 128³ (its zero level where known;
/// unknown counts as outside) that lie farther than 2 % of the diagonal from `truth`:
/// scored against the true mesh, not against the capture's own grid.
fn observed_pieces_the_truth_lacks(c: &Capture, truth: &Mesh) -> usize {
    let g = c.scan.observation(128).expect("fused at 128³");
    let g = g.map(|&v| {
        if v == crate::conventions::UNKNOWN {
            3.0
        } else {
            v
        }
    });
    let frame = c.scan.frame().expect("a capture has a frame");
    let mut m = crate::mesh::isosurface::marching_cubes_in_frame(&g, 0.0);
    m.transform(|p| frame.to_world(p));
    let (lo, hi) = truth.bounds().unwrap();
    let diagonal = crate::vec3::norm(crate::vec3::sub(hi, lo));
    let index = crate::quality::SurfaceIndex::new(truth, 0.05 * diagonal);
    crate::quality::spurious_components(&m, &index, 0.02 * diagonal)
}

#[test]
fn a_sensors_strays_are_not_kept_as_seen_surface() {
    // A chair seen by three Kinect-like cameras with noise, flying pixels and outliers,
    // empty pixels unknown (so nothing carves the strays away), the box given.
    let mesh = shape("chair");
    let intr = intrinsics(320, 240, 262.5);
    let noise = crate::scan::NoiseModel {
        outliers: 0.01,
        ..crate::scan::NoiseModel::kinect_with_strays()
    };
    let mut frames = render(&mesh, &intr, &poses(3), true);
    for (i, f) in frames.iter_mut().enumerate() {
        let Depth::Metres(d) = &mut f.depth else {
            unreachable!("rendered as metres")
        };
        noise
            .apply(d, intr.width, intr.height, intr.fx, 40 + i as u64)
            .unwrap();
        for z in d.iter_mut().filter(|z| !z.is_finite()) {
            *z = 0.0;
        }
    }
    let s = CaptureSpec {
        world_box: Some(unit_box()),
        empty: EmptyMode::Unknown,
        ..spec(intr)
    };
    let kept = capture(
        &CaptureSpec {
            keep_weak: true,
            ..s.clone()
        },
        &frames,
        None,
    )
    .unwrap();
    assert!(kept.weak.is_empty());
    let strays = observed_pieces_the_truth_lacks(&kept, &mesh);
    assert!(strays >= 20, "the strays make floating pieces: {strays}");
    let c = capture(&s, &frames, None).unwrap();
    assert_eq!(
        c.weak.iter().map(|w| w.level).collect::<Vec<_>>(),
        LEVELS.to_vec()
    );
    let at128 = c.weak.iter().find(|w| w.level == 128).unwrap();
    assert!(at128.components > 0 && at128.voxels > 0, "{at128:?}");
    // Measured: 125 floating pieces kept, 2 left (flying pixels and outliers fused onto
    // the chair's own surface: not isolated, so not weak by this rule).
    let left = observed_pieces_the_truth_lacks(&c, &mesh);
    assert!(
        left * 20 <= strays,
        "{left} of {strays} floating pieces left"
    );
    // What was seen of the chair itself stays: the weak voxels are few.
    let band = |c: &Capture| {
        let g = c.scan.observation(128).unwrap();
        g.data().iter().filter(|&&v| is_known(v) && v < 1.0).count()
    };
    assert!(band(&c) as f32 > 0.95 * band(&kept) as f32);
}

/// The colour of a world point in the tests: a smooth function of position.
fn world_color(p: [f32; 3]) -> [u8; 3] {
    p.map(|v| ((v + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8)
}

#[test]
fn colour_frames_fuse_at_the_finest_level_where_observed() {
    let intr = intrinsics(96, 72, 80.0);
    let (mesh, _) = with_floor(&shape("chair"), 3.0);
    let mut frames = render(&mesh, &intr, &poses(3), false);
    let s = spec(intr);
    crate::capture::color::synthetic_colors(&s, &mut frames, world_color);
    let c = capture(&s, &frames, None).unwrap();
    let g = c.color.as_ref().expect("the frames carry colour");
    assert_eq!(g.dims(), [128; 3]);
    let fine = c.scan.observation(128).unwrap();
    let frame = *c.scan.frame().unwrap();
    let mut coloured = 0;
    let mut err = 0.0f64;
    for (i, col) in g.data().iter().enumerate() {
        let Some(col) = col else { continue };
        // Colour only where the scan keeps an observation, never on the floor's voxels
        // (their readings were dropped).
        assert!(is_known(fine.data()[i]), "voxel {i}");
        let (x, y, z) = (i % 128, i / 128 % 128, i / (128 * 128));
        let o = [x, y, z].map(|v| (v as f32 + 0.5) / 4.0);
        let p = frame.to_world(o);
        let want = world_color(p);
        err += (0..3)
            .map(|a| (f64::from(col[a]) - f64::from(want[a])).abs())
            .sum::<f64>()
            / 3.0;
        coloured += 1;
    }
    assert!(coloured > 2000, "{coloured}");
    // Voxel centres lie within the truncation band (3 voxels of 128³) of the surface:
    // the colour of the surface point seen, a few 8-bit steps from the centre's own.
    let mean = err / coloured as f64;
    assert!(mean < 8.0, "mean colour error per channel {mean}");
    // No colour: no grid, and the frames fuse as before.
    let plain = capture(&s, &render(&mesh, &intr, &poses(3), false), None).unwrap();
    assert!(plain.color.is_none());
    assert_eq!(plain.scan.sdf(), c.scan.sdf());
}

#[test]
fn bad_colour_names_the_frame_and_field() {
    let intr = intrinsics(96, 72, 80.0);
    let mesh = shape("table");
    let mut frames = render(&mesh, &intr, &poses(3), false);
    let s = spec(intr);
    crate::capture::color::synthetic_colors(&s, &mut frames, world_color);
    let frame_err = |e: CaptureError| match e {
        CaptureError::Frame {
            index,
            field,
            message,
        } => (index, field, message),
        e => panic!("{e}"),
    };
    // Colour on some frames only.
    let mut some = frames.clone();
    some[1].color = None;
    let (i, f, m) = frame_err(capture(&s, &some, None).unwrap_err());
    assert_eq!((i, f), (1, "color"), "{m}");
    assert!(m.contains("2 of the 3 frames"), "{m}");
    // The same frame by frame: the first frame decides.
    let boxed = CaptureSpec {
        world_box: Some(unit_box()),
        ..s.clone()
    };
    let mut fusion = CaptureFusion::new(boxed.clone()).unwrap();
    fusion.add(&some[0]).unwrap();
    let (i, f, _) = frame_err(fusion.add(&some[1]).unwrap_err());
    assert_eq!((i, f), (1, "color"));
    // The wrong size.
    let mut wrong = frames.clone();
    wrong[2].color.as_mut().unwrap().width = 95;
    let (i, f, m) = frame_err(capture(&s, &wrong, None).unwrap_err());
    assert_eq!((i, f), (2, "color"));
    assert!(m.contains("95×72") && m.contains("96×72"), "{m}");
    // A colour camera of another size takes images of its size.
    let cam = crate::scan::ColorCamera {
        intrinsics: intrinsics(48, 36, 40.0),
        depth_to_color: Pose::identity(),
    };
    let with_cam = CaptureSpec {
        color_camera: Some(cam),
        ..s.clone()
    };
    let (i, f, m) = frame_err(capture(&with_cam, &frames, None).unwrap_err());
    assert_eq!((i, f), (0, "color"));
    assert!(m.contains("colour intrinsics describe 48×36"), "{m}");
    // A colour camera but no colour.
    let plain = render(&mesh, &intr, &poses(3), false);
    match capture(&with_cam, &plain, None).unwrap_err() {
        CaptureError::Spec { field, .. } => assert_eq!(field, "color_intrinsics"),
        e => panic!("{e}"),
    }
    let mut bad_cam = with_cam.clone();
    bad_cam.color_camera.as_mut().unwrap().intrinsics.fy = 0.0;
    match capture(&bad_cam, &frames, None).unwrap_err() {
        CaptureError::Spec { field, .. } => assert_eq!(field, "color_intrinsics.fy"),
        e => panic!("{e}"),
    }
    // Streamed, the same capture gives the same colour as in one batch.
    let mut fusion = CaptureFusion::new(boxed.clone()).unwrap();
    for f in &frames {
        fusion.add(f).unwrap();
    }
    let streamed = fusion.finish().unwrap();
    let batch = capture(&boxed, &frames, None).unwrap();
    assert_eq!(streamed.color, batch.color);
    assert!(batch.color.is_some());
}

#[test]
fn opengl_colour_extrinsics_are_turned_like_the_poses() {
    // A translation along the camera's x is the same in both conventions; one along y
    // flips sign (OpenGL's y is up, OpenCV's down).
    let t = Pose::from_rotation_translation(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.1, 0.2, 0.3],
    )
    .unwrap();
    let intr = intrinsics(8, 6, 10.0);
    let s = CaptureSpec {
        convention: CameraConvention::OpenGl,
        color_camera: Some(crate::scan::ColorCamera {
            intrinsics: intr,
            depth_to_color: t,
        }),
        ..spec(intr)
    };
    let cv = s.color_camera_cv().depth_to_color.translation();
    assert!((cv[0] - 0.1).abs() < 1e-6 && (cv[1] + 0.2).abs() < 1e-6 && (cv[2] + 0.3).abs() < 1e-6);
}

#[test]
fn capture_folders_with_colour_fuse_it_like_the_frames_in_memory() {
    let intr = intrinsics(96, 72, 80.0);
    let mesh = shape("chair");
    let mut frames = render(&mesh, &intr, &poses(3), false);
    let s = spec(intr);
    crate::capture::color::synthetic_colors(&s, &mut frames, world_color);
    let memory = capture(&s, &frames, None).unwrap();

    // Redwood: color/*.png beside depth/*.png, paired in name order.
    let dir = tempfile::tempdir().unwrap();
    let pairs: Vec<(Vec<u16>, Pose)> = frames.iter().map(|f| (raw(f).to_vec(), f.pose)).collect();
    disk::write_redwood(dir.path(), &intr, &pairs).unwrap();
    let images: Vec<ColorImage> = frames.iter().map(|f| f.color.clone().unwrap()).collect();
    disk::write_redwood_color(dir.path(), &images).unwrap();
    let c = disk::open(dir.path(), &disk::DiskOptions::default()).unwrap();
    let loaded = load_all(&c);
    assert!(loaded.iter().zip(&frames).all(|(a, b)| a.color == b.color));
    let mut sp = c.spec.clone();
    sp.depth_max = 6.0;
    assert_eq!(capture(&sp, &loaded, None).unwrap().color, memory.color);
    // A colour image too few is refused, naming the folder.
    std::fs::remove_file(dir.path().join("color/000002.png")).unwrap();
    let e = disk::open(dir.path(), &disk::DiskOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("2 colour images but 3 depth images"),
        "{e}"
    );

    // TUM: rgb.txt associated by time (within 0.02 s), a depth image without a colour
    // image near it left out and counted.
    let tum = tempfile::tempdir().unwrap();
    for d in ["depth", "rgb"] {
        std::fs::create_dir_all(tum.path().join(d)).unwrap();
    }
    let (mut depth_txt, mut rgb_txt, mut gt) = (String::new(), String::new(), String::new());
    for (i, f) in frames.iter().enumerate() {
        let t = 1305031102.0 + i as f64;
        let name = format!("depth/{t:.6}.png");
        std::fs::write(tum.path().join(&name), disk::encode_png16(96, 72, raw(f))).unwrap();
        depth_txt.push_str(&format!("{t:.6} {name}\n"));
        if i != 1 {
            let rgb = format!("rgb/{:.6}.png", t + 0.01);
            let png = crate::capture::color::encode_color_png(f.color.as_ref().unwrap());
            std::fs::write(tum.path().join(&rgb), png).unwrap();
            rgb_txt.push_str(&format!("{:.6} {rgb}\n", t + 0.01));
        }
        let m = f.pose.to_row_major();
        let q = quaternion([[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]]);
        gt.push_str(&format!(
            "{t:.4} {} {} {} {} {} {} {}\n",
            m[3], m[7], m[11], q[0], q[1], q[2], q[3]
        ));
    }
    std::fs::write(tum.path().join("depth.txt"), depth_txt).unwrap();
    std::fs::write(tum.path().join("rgb.txt"), rgb_txt).unwrap();
    std::fs::write(tum.path().join("groundtruth.txt"), gt).unwrap();
    std::fs::copy(
        dir.path().join("intrinsic.json"),
        tum.path().join("intrinsic.json"),
    )
    .unwrap();
    let c = disk::open(
        tum.path(),
        &disk::DiskOptions {
            depth_scale: Some(1000.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((c.frames.len(), c.unmatched), (2, 1));
    let loaded = load_all(&c);
    assert_eq!(loaded[1].color, frames[2].color);
}
