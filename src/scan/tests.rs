//! Tests of the virtual scanner as a whole.

use super::*;
use crate::conventions::voxel_center;
use crate::scan::render::tests::box_mesh;
use crate::vec3::{dot, normalize, sub};

/// A table in the object frame: a top slab and four legs.
pub(crate) fn table_mesh() -> Mesh {
    let mut m = box_mesh([3.0, 20.0, 6.0], [29.0, 22.0, 26.0]);
    for (x, z) in [(4.0, 7.0), (26.0, 7.0), (4.0, 23.0), (26.0, 23.0)] {
        m.append(&box_mesh([x, 6.0, z], [x + 2.0, 20.0, z + 2.0]));
    }
    m
}

/// A chair in the object frame: seat, back, four legs.
pub(crate) fn chair_mesh() -> Mesh {
    let mut m = box_mesh([9.0, 14.0, 9.0], [23.0, 16.0, 23.0]);
    m.append(&box_mesh([9.0, 16.0, 21.0], [23.0, 29.0, 23.0]));
    for (x, z) in [(9.0, 9.0), (21.0, 9.0), (9.0, 21.0), (21.0, 21.0)] {
        m.append(&box_mesh([x, 3.0, z], [x + 2.0, 14.0, z + 2.0]));
    }
    m
}

/// Faces of the box `[lo, hi]³` as (outward normal, centre).
fn faces(lo: f32, hi: f32) -> Vec<([f32; 3], [f32; 3])> {
    let c = 0.5 * (lo + hi);
    let mut out = Vec::new();
    for a in 0..3 {
        for (s, v) in [(-1.0, lo), (1.0, hi)] {
            let mut n = [0.0; 3];
            n[a] = s;
            let mut p = [c; 3];
            p[a] = v;
            out.push((n, p));
        }
    }
    out
}

/// Checks that voxels whose centres lie on camera-facing faces of the box `[lo, hi]³`
/// (object frame), away from the edges, are near zero; returns how many were checked.
fn check_faces(scan: &VirtualScan, opts: &ScanOptions, lo: f32, hi: f32, tol: f32) -> usize {
    let d = opts.resolution;
    let g = &scan.sdf;
    let mut checked = 0;
    for cam in &scan.cameras {
        let eye = cam.pose.translation();
        for (n, fc) in faces(lo, hi) {
            let to_cam = normalize(sub(eye, opts.object_to_world(fc))).unwrap();
            if dot(n, to_cam) < 0.3 {
                continue;
            }
            for k in 0..d {
                for j in 0..d {
                    for i in 0..d {
                        let p = voxel_center(d, i, j, k);
                        let a = n.iter().position(|v| *v != 0.0).unwrap();
                        let on_face = (p[a] - fc[a]).abs() < 1e-4;
                        let inner = (0..3)
                            .filter(|&b| b != a)
                            .all(|b| p[b] > lo + 3.0 && p[b] < hi - 3.0);
                        if on_face && inner {
                            let v = *g.get(i, j, k);
                            assert!(v.abs() < tol, "voxel {i},{j},{k} on a visible face: {v}");
                            checked += 1;
                        }
                    }
                }
            }
        }
    }
    checked
}

#[test]
fn box_scan_has_free_unknown_and_surface_voxels() {
    let mesh = box_mesh([8.5; 3], [23.5; 3]);
    for seed in 0..3 {
        let opts = ScanOptions {
            views: 1,
            seed,
            ..Default::default()
        };
        let scan = virtual_scan(&mesh, &opts).unwrap();
        assert_eq!(scan.sdf.dims(), [32, 32, 32]);
        assert_eq!(scan.frames.len(), 1);
        assert_eq!(scan.cameras.len(), 1);
        let data = scan.sdf.data();
        let free = data.iter().filter(|&&v| v == 3.0).count();
        let unknown = data.iter().filter(|&&v| v == f32::NEG_INFINITY).count();
        assert!(free > 5000, "seed {seed}: {free} free voxels");
        assert!(unknown > 2000, "seed {seed}: {unknown} unknown voxels");
        // The interior is never observed.
        assert_eq!(*scan.sdf.get(16, 16, 16), f32::NEG_INFINITY);
        assert!(
            data.iter()
                .all(|v| *v == f32::NEG_INFINITY || (-3.0..=3.0).contains(v))
        );
        // Voxels on the faces the camera sees are on the surface.
        let checked = check_faces(&scan, &opts, 8.5, 23.5, 0.2);
        assert!(checked >= 64, "seed {seed}: {checked}");
        // Nothing inside the box is observed as free, nothing far outside as surface.
        for k in 0..32 {
            for j in 0..32 {
                for i in 0..32 {
                    let p = voxel_center(32, i, j, k);
                    let inside = p.iter().all(|&c| c > 8.5 && c < 23.5);
                    let v = *scan.sdf.get(i, j, k);
                    if inside {
                        assert!(v <= 0.2, "inside voxel {i},{j},{k} = {v}");
                    }
                    let outside = p.iter().any(|&c| !(8.5 - 4.0..=23.5 + 4.0).contains(&c));
                    if outside {
                        assert!(
                            v == 3.0 || v == f32::NEG_INFINITY,
                            "far voxel {i},{j},{k} = {v}"
                        );
                    }
                }
            }
        }
        // Observed fraction of a cube from one view: one to three faces in perspective.
        assert!(
            (0.15..0.52).contains(&scan.observed_fraction),
            "{}",
            scan.observed_fraction
        );
        assert_eq!(scan.stats.len(), 1);
        assert!(scan.stats[0].near_surface > 0 && scan.stats[0].free > 0);
    }
}

#[test]
fn grid_lines_up_with_the_object_frame_at_64() {
    // At 64³ voxel centres sit at (i + ½)/2: the box faces 8.25 and 23.75 pass through
    // centres of voxels 16 and 47.
    let mesh = box_mesh([8.25; 3], [23.75; 3]);
    let opts = ScanOptions {
        views: 3,
        seed: 11,
        resolution: 64,
        ..Default::default()
    };
    let scan = virtual_scan(&mesh, &opts).unwrap();
    assert_eq!(scan.sdf.dims(), [64, 64, 64]);
    assert!(check_faces(&scan, &opts, 8.25, 23.75, 0.25) > 500);
    // One 64³ voxel (half a 32³ voxel) outside a camera-facing face: distance 1 in
    // this grid's units, stretched at most by the projective factor.
    let eye = scan.cameras[0].pose.translation();
    for (n, fc) in faces(8.25, 23.75) {
        let to_cam = normalize(sub(eye, opts.object_to_world(fc))).unwrap();
        let cos = dot(n, to_cam);
        if cos < 0.7 {
            continue;
        }
        let a = n.iter().position(|v| *v != 0.0).unwrap();
        let mut idx = [32usize; 3];
        idx[a] = if n[a] < 0.0 { 15 } else { 48 };
        let v = *scan.sdf.get(idx[0], idx[1], idx[2]);
        assert!(v > 0.8 && v < 1.0 / cos + 0.3, "face {n:?}: {v}");
    }
}

#[test]
fn more_views_observe_more() {
    let mesh = table_mesh();
    for seed in 0..3 {
        let one = virtual_scan(
            &mesh,
            &ScanOptions {
                views: 1,
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let six = virtual_scan(
            &mesh,
            &ScanOptions {
                views: 6,
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(six.known_count() > one.known_count(), "seed {seed}");
        assert!(six.observed_fraction > one.observed_fraction, "seed {seed}");
        assert_eq!(six.frames.len(), 6);
    }
}

#[test]
fn observed_fraction_spans_partial_to_mostly_complete() {
    // Measured with `print_observed_fractions` (8 seeds): chair 1 view 0.23–0.41
    // (mean 0.36), 12 views mean 0.71, 24 views 0.76.
    let mesh = chair_mesh();
    let fraction = |views, seed| {
        let opts = ScanOptions {
            views,
            seed,
            keep_frames: false,
            fraction_samples: 10_000,
            ..Default::default()
        };
        virtual_scan(&mesh, &opts).unwrap().observed_fraction
    };
    let one: Vec<f32> = (0..6).map(|s| fraction(1, s)).collect();
    let many: Vec<f32> = (0..6).map(|s| fraction(12, s)).collect();
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!((0.25..0.45).contains(&mean(&one)), "{one:?}");
    assert!((0.6..0.85).contains(&mean(&many)), "{many:?}");
    assert!(one.iter().all(|&f| f > 0.15 && f < 0.5), "{one:?}");
    assert!(many.iter().all(|&f| f < 0.9), "{many:?}");
    for (a, b) in one.iter().zip(&many) {
        assert!(b >= a, "{one:?} {many:?}");
    }
}

#[test]
fn deterministic_for_a_seed() {
    let mesh = table_mesh();
    let opts = ScanOptions {
        views: 2,
        seed: 42,
        noise: Some(NoiseModel::kinect()),
        ..Default::default()
    };
    let a = virtual_scan(&mesh, &opts).unwrap();
    let b = virtual_scan(&mesh, &opts).unwrap();
    assert_eq!(a.sdf, b.sdf);
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.observed_fraction, b.observed_fraction);
    let c = virtual_scan(
        &mesh,
        &ScanOptions {
            seed: 43,
            ..opts.clone()
        },
    )
    .unwrap();
    assert_ne!(a.sdf, c.sdf);
}

#[test]
fn noise_perturbs_but_keeps_the_surface() {
    let mesh = box_mesh([8.5; 3], [23.5; 3]);
    let clean = ScanOptions {
        views: 1,
        seed: 3,
        ..Default::default()
    };
    let noisy = ScanOptions {
        noise: Some(NoiseModel::kinect()),
        ..clean.clone()
    };
    let a = virtual_scan(&mesh, &clean).unwrap();
    let b = virtual_scan(&mesh, &noisy).unwrap();
    assert_ne!(a.frames[0].depth, b.frames[0].depth);
    // Dropouts at the silhouette.
    assert!(b.frames[0].depth.valid_pixels() < a.frames[0].depth.valid_pixels());
    // Surface voxels stay within a fraction of a voxel (σ ≈ 3 mm, disparity steps
    // ≈ 1 cm at 1.8 m, against 3.1 cm voxels).
    check_faces(&b, &noisy, 8.5, 23.5, 0.6);
    let differ = a
        .sdf
        .data()
        .iter()
        .zip(b.sdf.data())
        .filter(|(x, y)| x != y)
        .count();
    assert!(differ > 50, "{differ}");
}

#[test]
fn background_carving_is_optional() {
    let mesh = table_mesh();
    let carve = ScanOptions {
        views: 1,
        seed: 5,
        ..Default::default()
    };
    let keep = ScanOptions {
        carve_background: false,
        ..carve.clone()
    };
    let a = virtual_scan(&mesh, &carve).unwrap();
    let b = virtual_scan(&mesh, &keep).unwrap();
    // Without carving, only rays that hit the table observe free space.
    assert!(a.known_count() > b.known_count());
    for (x, y) in a.sdf.data().iter().zip(b.sdf.data()) {
        // Carving only adds observations of free space.
        if y.is_finite() {
            assert!(x.is_finite());
        }
    }
}

#[test]
fn fuse_frames_reproduces_the_scan() {
    let mesh = table_mesh();
    let opts = ScanOptions {
        views: 3,
        seed: 9,
        carve_background: false,
        ..Default::default()
    };
    let scan = virtual_scan(&mesh, &opts).unwrap();
    let (origin, size) = scan.world_box;
    let (grid, stats) = fuse_frames(&scan.frames, origin, size, [32; 3]).unwrap();
    assert_eq!(grid, scan.sdf);
    assert_eq!(
        stats.updated,
        scan.stats.iter().map(|s| s.updated).sum::<usize>()
    );
}

#[test]
fn bad_options_and_meshes_are_errors() {
    let mesh = table_mesh();
    let ok = ScanOptions::default();
    for bad in [
        ScanOptions {
            views: 0,
            ..ok.clone()
        },
        ScanOptions {
            resolution: 0,
            ..ok.clone()
        },
        ScanOptions {
            resolution: 1000,
            ..ok.clone()
        },
        ScanOptions {
            world_size_m: 0.0,
            ..ok.clone()
        },
        ScanOptions {
            world_size_m: f32::NAN,
            ..ok.clone()
        },
        ScanOptions {
            depth_scale: -1.0,
            ..ok.clone()
        },
        ScanOptions {
            depth_max: 0.0,
            ..ok.clone()
        },
        ScanOptions {
            fraction_samples: 0,
            ..ok.clone()
        },
        ScanOptions {
            max_weight: 0,
            ..ok.clone()
        },
        ScanOptions {
            intrinsics: Intrinsics {
                fx: 0.0,
                ..Intrinsics::kinect()
            },
            ..ok.clone()
        },
        ScanOptions {
            noise: Some(NoiseModel {
                edge_dropout: 2.0,
                ..NoiseModel::kinect()
            }),
            ..ok.clone()
        },
        ScanOptions {
            trajectory: TrajectoryParams {
                low_probability: 1.5,
                ..Default::default()
            },
            ..ok.clone()
        },
    ] {
        assert!(virtual_scan(&mesh, &bad).is_err(), "{bad:?}");
    }
    let e = virtual_scan(
        &mesh,
        &ScanOptions {
            intrinsics: Intrinsics {
                fy: -1.0,
                ..Intrinsics::kinect()
            },
            ..ok.clone()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("fy"), "{e}");
    assert!(matches!(
        virtual_scan(&Mesh::new(), &ok),
        Err(ScanError::EmptyMesh)
    ));
    let mut broken = mesh.clone();
    broken.triangles.push([0, 1, 1000]);
    assert!(matches!(
        virtual_scan(&broken, &ok),
        Err(ScanError::Mesh(_))
    ));
    let mut nan = mesh.clone();
    nan.positions[0][1] = f32::NAN;
    assert!(virtual_scan(&nan, &ok).is_err());
}

#[test]
fn options_roundtrip_through_json_with_defaults() {
    let opts: ScanOptions = serde_json::from_str(r#"{"views": 4, "resolution": 64}"#).unwrap();
    assert_eq!(opts.views, 4);
    assert_eq!(opts.resolution, 64);
    assert_eq!(opts.intrinsics, Intrinsics::kinect());
    assert_eq!(opts.noise, None);
    let back: ScanOptions = serde_json::from_str(&serde_json::to_string(&opts).unwrap()).unwrap();
    assert_eq!(back, opts);
    // Object ↔ world.
    let o = ScanOptions {
        world_size_m: 2.0,
        ..Default::default()
    };
    assert_eq!(o.object_to_world([16.0; 3]), [0.0; 3]);
    assert_eq!(o.object_to_world([32.0, 0.0, 16.0]), [1.0, -1.0, 0.0]);
    assert_eq!(o.world_to_object([1.0, -1.0, 0.0]), [32.0, 0.0, 16.0]);
    assert_eq!(o.world_box(), ([-1.0; 3], [2.0; 3]));
}

#[test]
#[ignore]
fn print_observed_fractions() {
    let mut meshes = vec![
        ("box-chair".to_string(), chair_mesh()),
        ("box-table".to_string(), table_mesh()),
        ("cube".to_string(), box_mesh([8.5; 3], [23.5; 3])),
    ];
    for class in ["chair", "table", "sofa", "cabinet"] {
        for seed in 0..2 {
            if let Ok(m) = crate::shapes::generate(class, seed) {
                meshes.push((format!("{class}#{seed} ({} tris)", m.triangle_count()), m));
            }
        }
    }
    for (name, mesh) in meshes {
        // The observable part: 200 cameras all around (Fibonacci sphere, 2.5 m away).
        let o = ScanOptions::default();
        let mut world = mesh.clone();
        world.transform(|p| o.object_to_world(p));
        let cams: Vec<Camera> = (0..200)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f32 + 0.5) / 200.0;
                let r = (1.0 - y * y).sqrt();
                let a = i as f32 * 2.399_963;
                let eye = [2.5 * r * a.cos(), 2.5 * y, 2.5 * r * a.sin()];
                let up = if y.abs() > 0.99 {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0, 1.0, 0.0]
                };
                Camera {
                    intrinsics: o.intrinsics,
                    pose: Pose::look_at(eye, [0.0; 3], up).unwrap(),
                }
            })
            .collect();
        let all = observed_fraction(&world, &cams, &VisibilityOptions::default()).unwrap();
        println!("{name}: observable from all around {all:.3}");
        for views in [1, 3, 6, 12, 24] {
            let f: Vec<f32> = (0..8)
                .map(|seed| {
                    let opts = ScanOptions {
                        views,
                        seed,
                        keep_frames: false,
                        fraction_samples: 10_000,
                        ..Default::default()
                    };
                    virtual_scan(&mesh, &opts).unwrap().observed_fraction
                })
                .collect();
            let mean = f.iter().sum::<f32>() / f.len() as f32;
            println!("{name} views {views:2}: mean {mean:.3} {f:.2?}");
        }
    }
}

#[test]
fn fusion_voxels_are_the_object_frame_voxels() {
    for (res, size) in [(32usize, 1.0f32), (64, 0.5), (128, 2.0)] {
        let o = ScanOptions {
            resolution: res,
            world_size_m: size,
            ..Default::default()
        };
        let (origin, side) = o.world_box();
        let vol = TsdfVolume::new(origin, side, [res; 3], 3.0).unwrap();
        for (i, j, k) in [(0, 0, 0), (res - 1, 3, res / 2), (5, res - 1, 7)] {
            let a = vol.voxel_center(i, j, k);
            let b = o.object_to_world(voxel_center(res, i, j, k));
            for ax in 0..3 {
                assert!((a[ax] - b[ax]).abs() < 1e-5 * size, "{res}: {a:?} vs {b:?}");
            }
        }
        assert!((vol.distance_unit() - size / res as f32).abs() < 1e-7);
    }
}

/// The fusion as defined, voxel by voxel, straight from the raw frame: no frustum
/// clipping, no per-pixel table, no vector code. Returns the frame's counts.
fn reference_fuse(
    vol: &TsdfVolume,
    tsdf: &mut [f32],
    weight: &mut [u16],
    frame: &DepthFrame,
    intr: &Intrinsics,
    pose: &Pose,
    empty: EmptyPixels<'_>,
) -> FrameStats {
    let inv = pose.inverse().unwrap();
    let (r, t) = (inv.rotation(), inv.translation());
    let ([nx, ny, nz], origin, voxel) = (vol.dims(), vol.origin(), vol.voxel_size());
    let (unit, trunc, cap) = (
        vol.distance_unit(),
        vol.truncation_voxels(),
        vol.max_weight(),
    );
    let step = [r[0][0] * voxel[0], r[1][0] * voxel[0], r[2][0] * voxel[0]];
    let max_raw = crate::scan::depth::max_valid_raw(frame.depth_scale, frame.depth_max);
    let mut s = FrameStats {
        valid_pixels: frame.valid_pixels(),
        ..Default::default()
    };
    for k in 0..nz {
        let wz = origin[2] + (k as f32 + 0.5) * voxel[2];
        for j in 0..ny {
            let wy = origin[1] + (j as f32 + 0.5) * voxel[1];
            let wx = origin[0] + 0.5 * voxel[0];
            let b = [
                r[0][0] * wx + r[0][1] * wy + r[0][2] * wz + t[0],
                r[1][0] * wx + r[1][1] * wy + r[1][2] * wz + t[1],
                r[2][0] * wx + r[2][1] * wy + r[2][2] * wz + t[2],
            ];
            for i in 0..nx {
                let fi = i as f32;
                let z = b[2] + fi * step[2];
                let u = (b[0] + fi * step[0]) * intr.fx * (1.0 / z) + (intr.cx + 0.5);
                let v = (b[1] + fi * step[1]) * intr.fy * (1.0 / z) + (intr.cy + 0.5);
                if !(z > 0.0 && u >= 0.0 && v >= 0.0)
                    || u >= intr.width as f32
                    || v >= intr.height as f32
                {
                    continue;
                }
                s.in_frustum += 1;
                let p = v as usize * intr.width + u as usize;
                let raw = frame.depth[p];
                let obs = if raw != 0 && raw <= max_raw {
                    let sdf = (raw as f32 * (1.0 / frame.depth_scale) - z) * (1.0 / unit);
                    if sdf < -trunc {
                        s.occluded += 1;
                        continue;
                    }
                    sdf.min(trunc)
                } else {
                    let free = match empty {
                        EmptyPixels::Unknown => false,
                        EmptyPixels::Free => true,
                        EmptyPixels::FreeWhere(m) => m[p],
                    };
                    if !free || z > frame.depth_max {
                        continue;
                    }
                    trunc
                };
                s.updated += 1;
                if obs < trunc {
                    s.near_surface += 1;
                } else {
                    s.free += 1;
                }
                let idx = (k * ny + j) * nx + i;
                let w = weight[idx];
                tsdf[idx] = (tsdf[idx] * w as f32 + obs) * (1.0 / (w as f32 + 1.0));
                weight[idx] = w.saturating_add(1).min(cap);
            }
        }
    }
    s
}

#[test]
fn fusion_matches_the_voxel_by_voxel_reference_on_rendered_frames() {
    // A chair on a floor in the cube [−0.5, 0.5]³ m, seen as the capture stage sees it
    // (bench --frames): Kinect frames from a circle 1.6 m away, 0.8 m up.
    let mut mesh = chair_mesh();
    mesh.transform(|p| {
        [
            (p[0] - 16.0) / 32.0,
            (p[1] - 16.0) / 32.0,
            (p[2] - 16.0) / 32.0,
        ]
    });
    let y = mesh.bounds().unwrap().0[1];
    let q = [
        [-2.5, y, -2.5],
        [2.5, y, -2.5],
        [2.5, y, 2.5],
        [-2.5, y, 2.5],
    ]
    .map(|p| mesh.push_vertex(p));
    mesh.push_triangle(q[0], q[1], q[2]);
    mesh.push_triangle(q[0], q[2], q[3]);
    let renderer = DepthRenderer::new(&mesh).unwrap();
    let intr = Intrinsics::kinect();
    let frames: Vec<(Pose, DepthFrame)> = (0..3)
        .map(|i| {
            let a = 0.4 + i as f32 * 0.8;
            let eye = [1.6 * a.sin(), 0.8, 1.6 * a.cos()];
            let pose = Pose::look_at(eye, [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
            let mut f = renderer.render(&intr, &pose, 1000.0, 6.0).unwrap();
            // Dropouts, and a few readings beyond depth_max.
            for p in (0..f.depth.len()).step_by(89) {
                f.depth[p] = if p % 7 == 0 { 6500 } else { 0 };
            }
            (pose, f)
        })
        .collect();
    let mask: Vec<bool> = (0..intr.pixel_count()).map(|p| p % 3 != 0).collect();
    let empties = [
        EmptyPixels::FreeWhere(&mask),
        EmptyPixels::Free,
        EmptyPixels::Unknown,
    ];
    // The capture's three levels over the cube, and a box wider than the views (rows
    // clipped at the image border, voxels behind the cameras) with a low weight cap.
    let boxes: [([f32; 3], [f32; 3], [usize; 3], u16); 4] = [
        ([-0.5; 3], [1.0; 3], [32; 3], 128),
        ([-0.5; 3], [1.0; 3], [64; 3], 128),
        ([-0.5; 3], [1.0; 3], [128; 3], 128),
        ([-2.2, -0.7, -2.0], [4.1, 1.9, 3.7], [83, 37, 71], 2),
    ];
    for (origin, size, dims, cap) in boxes {
        let mut vol = TsdfVolume::new(origin, size, dims, 3.0).unwrap();
        vol.set_max_weight(cap).unwrap();
        let n = dims.iter().product();
        let (mut tsdf, mut weight) = (vec![0.0f32; n], vec![0u16; n]);
        for ((pose, frame), empty) in frames.iter().zip(empties) {
            let want = reference_fuse(&vol, &mut tsdf, &mut weight, frame, &intr, pose, empty);
            let got = vol.integrate_with(frame, &intr, pose, empty).unwrap();
            assert_eq!(got, want, "{dims:?}");
            assert!(
                want.updated > n / 20 && want.occluded > 0,
                "{dims:?}: {want:?}"
            );
        }
        assert_eq!(vol.weights(), &weight[..], "{dims:?}");
        let diff = vol
            .values()
            .iter()
            .zip(&tsdf)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(diff <= 1e-5, "{dims:?}: {diff}");
        // The scan's grid: the same known/unknown mask.
        let grid = vol.to_sdf_grid();
        for ((g, &t), &w) in grid.data().iter().zip(&tsdf).zip(&weight) {
            let want = if w > 0 {
                t.clamp(-3.0, 3.0)
            } else {
                crate::conventions::UNKNOWN
            };
            assert_eq!(*g, want, "{dims:?}");
            assert_eq!(
                crate::conventions::is_known(*g),
                crate::conventions::is_known(want)
            );
        }
    }
}
