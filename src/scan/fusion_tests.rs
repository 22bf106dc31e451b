//! Tests of [`super::TsdfVolume`] against analytic scenes (planes, spheres) and of
//! its bookkeeping (weights, empty pixels, bad input).

use super::*;
use crate::scan::depth::max_valid_raw;
use crate::vec3::{dot, norm, normalize, sub};

/// Renders analytic depth (camera z, metres) of a scene given by a ray-hit function
/// `hit(origin, unit_dir) -> Option<distance>`.
pub(in crate::scan) fn render_analytic(
    intr: &Intrinsics,
    pose: &Pose,
    depth_scale: f32,
    hit: impl Fn([f32; 3], [f32; 3]) -> Option<f32>,
) -> DepthFrame {
    let eye = pose.translation();
    let mut z = vec![0.0f32; intr.pixel_count()];
    for v in 0..intr.height {
        for u in 0..intr.width {
            let dc = [
                (u as f32 - intr.cx) / intr.fx,
                (v as f32 - intr.cy) / intr.fy,
                1.0,
            ];
            let l = norm(dc);
            let dw = normalize(pose.transform_vector(dc)).unwrap();
            if let Some(t) = hit(eye, dw) {
                z[v * intr.width + u] = t / l; // range → z
            }
        }
    }
    DepthFrame::from_metres(intr.width, intr.height, &z, depth_scale, 6.0).unwrap()
}

pub(in crate::scan) fn plane_hit(
    c: [f32; 3],
    n: [f32; 3],
) -> impl Fn([f32; 3], [f32; 3]) -> Option<f32> {
    move |o, d| {
        let den = dot(n, d);
        if den.abs() < 1e-9 {
            return None;
        }
        let t = dot(n, sub(c, o)) / den;
        (t > 0.0).then_some(t)
    }
}

fn sphere_hit(c: [f32; 3], r: f32) -> impl Fn([f32; 3], [f32; 3]) -> Option<f32> {
    move |o, d| {
        let oc = sub(o, c);
        let b = dot(oc, d);
        let disc = b * b - (dot(oc, oc) - r * r);
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        (t > 0.0).then_some(t)
    }
}

/// A rotated pose with roll: look_at then a rotation about the viewing axis.
fn rolled_pose(eye: [f32; 3], target: [f32; 3], roll: f32) -> Pose {
    let base = Pose::look_at(eye, target, [0.0, 1.0, 0.0]).unwrap();
    base.compose(&Pose::from_axis_angle([0.0, 0.0, 1.0], roll, [0.0; 3]).unwrap())
}

#[test]
fn plane_from_a_rotated_pose_into_a_non_cube_box() {
    let origin = [-0.3, 0.1, 0.2];
    let size = [0.8, 0.5, 0.6];
    let dims = [40, 25, 20]; // voxels 2 × 2 × 3 cm; unit = 3 cm
    let mut vol = TsdfVolume::new(origin, size, dims, 3.0).unwrap();
    assert!((vol.distance_unit() - 0.03).abs() < 1e-6);
    let center = [0.1, 0.35, 0.5];
    let eye = [1.1, 1.2, 1.6];
    let pose = rolled_pose(eye, center, 0.7);
    // Plane through the box centre, tilted ~25° away from facing the camera.
    let to_cam = normalize(sub(eye, center)).unwrap();
    let n = normalize([to_cam[0] + 0.3, to_cam[1] - 0.2, to_cam[2] + 0.1]).unwrap();
    let intr = Intrinsics::kinect();
    let frame = render_analytic(&intr, &pose, 10000.0, plane_hit(center, n));
    let stats = vol.integrate(&frame, &intr, &pose).unwrap();
    assert!(stats.updated > 0 && stats.near_surface > 0 && stats.free > 0 && stats.occluded > 0);
    assert_eq!(stats.updated, vol.observed_count());
    let grid = vol.to_sdf_grid();
    assert_eq!(grid.dims(), dims);
    let inv = pose.inverse().unwrap();
    let unit = vol.distance_unit();
    let hit = plane_hit(center, n);
    let (mut checked, mut near) = (0, 0);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = vol.voxel_center(i, j, k);
                let g = *grid.get(i, j, k);
                let q = inv.transform_point(p);
                let in_view = intr.pixel_of(q).is_some_and(|(u, v)| {
                    // Keep away from the image border, where rounding decides.
                    u > 0 && v > 0 && u + 1 < intr.width && v + 1 < intr.height
                });
                if intr.pixel_of(q).is_none() {
                    assert_eq!(g, f32::NEG_INFINITY, "outside the frustum: {i},{j},{k}");
                    continue;
                }
                if !in_view {
                    continue;
                }
                // Analytic projective distance along the voxel's own ray.
                let d = normalize(sub(p, eye)).unwrap();
                let t = hit(eye, d).unwrap();
                let z_surface = t * dot(d, pose.forward());
                let proj = (z_surface - q[2]) / unit;
                // Euclidean signed distance (positive on the camera side).
                let euclid = dot(n, sub(p, center)) / unit;
                if proj < -3.0 - 0.2 {
                    assert_eq!(g, f32::NEG_INFINITY, "occluded voxel {i},{j},{k}: {proj}");
                } else if proj > -3.0 + 0.2 {
                    // Half-pixel rounding of the lookup changes the plane depth by
                    // at most ~0.1 voxel here; 0.1 mm quantisation is negligible.
                    assert!(
                        (g - proj.min(3.0)).abs() < 0.12,
                        "{i},{j},{k}: {g} vs {proj}"
                    );
                    checked += 1;
                    // Projective distance has the Euclidean sign and is no smaller.
                    if euclid.abs() > 0.2 {
                        assert_eq!(g > 0.0, euclid > 0.0, "{i},{j},{k}: {g} vs {euclid}");
                        assert!(g.abs() >= euclid.abs().min(3.0) - 0.12, "{g} vs {euclid}");
                    }
                    if euclid.abs() < 0.25 {
                        near += 1;
                        assert!(g.abs() < 0.5, "{i},{j},{k}: near the plane but {g}");
                    }
                }
            }
        }
    }
    assert!(checked > 2000 && near > 100, "{checked} {near}");
}

#[test]
fn sphere_from_several_rotated_poses_matches_the_signed_distance() {
    let origin = [1.0, -0.5, 2.0];
    let size = [0.6, 0.9, 0.75];
    let dims = [32, 48, 40]; // 1.875 cm cubes
    let mut vol = TsdfVolume::new(origin, size, dims, 3.0).unwrap();
    let c = [1.3, -0.05, 2.375];
    let radius = 0.2;
    let intr = Intrinsics {
        width: 320,
        height: 240,
        fx: 262.5,
        fy: 262.5,
        cx: 159.5,
        cy: 119.5,
    };
    let eyes = [[1.3, 0.6, 3.6], [2.4, -0.3, 2.0], [0.1, 0.3, 1.5]];
    let mut poses = Vec::new();
    for (a, &eye) in eyes.iter().enumerate() {
        let pose = rolled_pose(eye, c, 0.4 * a as f32 - 0.3);
        let frame = render_analytic(&intr, &pose, 1000.0, sphere_hit(c, radius));
        vol.integrate(&frame, &intr, &pose).unwrap();
        poses.push(pose);
    }
    let grid = vol.to_sdf_grid();
    let unit = vol.distance_unit();
    let hit = sphere_hit(c, radius);
    let inverses: Vec<Pose> = poses.iter().map(|p| p.inverse().unwrap()).collect();
    // Whether the ray from some camera through `p` passes within ~2 pixels of the
    // sphere's silhouette.
    let near_silhouette = |p: [f32; 3]| {
        poses.iter().any(|pose| {
            let eye = pose.translation();
            let d = normalize(sub(p, eye)).unwrap();
            let oc = sub(c, eye);
            let along = dot(oc, d);
            let h = norm(sub(oc, [d[0] * along, d[1] * along, d[2] * along]));
            (h - radius).abs() < 0.012
        })
    };
    let (mut near, mut fused, mut deep, mut free) = (0, 0, 0, 0);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = vol.voxel_center(i, j, k);
                let g = *grid.get(i, j, k);
                // Euclidean signed distance in voxel units.
                let s = (norm(sub(p, c)) - radius) / unit;
                // The analytic fused value: the mean over cameras of the truncated
                // projective distance along the voxel's own ray.
                let mut obs = Vec::new();
                let mut ambiguous = false;
                let mut all_facing = true;
                for (pose, inv) in poses.iter().zip(&inverses) {
                    let q = inv.transform_point(p);
                    if intr.pixel_of(q).is_none() {
                        continue;
                    }
                    let eye = pose.translation();
                    // The analytic depth at the voxel's nearest pixel (the pixel
                    // lookup is part of the definition of projective fusion).
                    let (u, v) = intr.pixel_of(q).unwrap();
                    let dc = [
                        (u as f32 - intr.cx) / intr.fx,
                        (v as f32 - intr.cy) / intr.fy,
                        1.0,
                    ];
                    let dw = normalize(pose.transform_vector(dc)).unwrap();
                    let Some(t) = hit(eye, dw) else { continue };
                    let sdf = (t / norm(dc) - q[2]) / unit;
                    if (sdf + 3.0).abs() < 0.1 {
                        ambiguous = true;
                    }
                    if sdf >= -3.0 {
                        obs.push(sdf.min(3.0));
                        let n = normalize(sub(p, c)).unwrap();
                        all_facing &= dot(n, normalize(sub(eye, p)).unwrap()) > 0.82;
                    }
                }
                if ambiguous {
                    continue;
                }
                if obs.is_empty() {
                    assert_eq!(g, f32::NEG_INFINITY, "{i},{j},{k}: {g}");
                } else {
                    let want = (obs.iter().sum::<f32>() / obs.len() as f32).clamp(-3.0, 3.0);
                    // 1 mm depth quantisation is 0.027 voxels here.
                    assert!(
                        (g - want).abs() < 0.04,
                        "{i},{j},{k}: {g} vs {want} ({obs:?})"
                    );
                    fused += 1;
                    // Where every observing camera faces the surface within 35°, the
                    // projective distance is close to the Euclidean one.
                    if s.abs() < 1.0 && all_facing {
                        near += 1;
                        assert!((g - s).abs() < 0.4, "{i},{j},{k}: {g} vs {s}");
                    }
                }
                if s < -3.5 {
                    // Deep inside: never within the truncation behind a surface.
                    deep += 1;
                    assert_eq!(g, f32::NEG_INFINITY, "{i},{j},{k}: {g}");
                }
                if g.is_finite() && g > 0.5 && !near_silhouette(p) {
                    // Anything observed as clearly free is outside the sphere
                    // (except next to a silhouette, where the nearest pixel's ray
                    // may pass the sphere farther out than the voxel's own ray).
                    assert!(s > 0.0, "{i},{j},{k}: {g} but s = {s}");
                }
                if g == 3.0 {
                    free += 1;
                }
            }
        }
    }
    assert!(
        near > 200 && fused > 5000 && deep > 100 && free > 1000,
        "{near} {fused} {deep} {free}"
    );
}

/// A 20×20 camera with a 20-pixel focal length, centred.
fn camera_20() -> Intrinsics {
    Intrinsics {
        width: 20,
        height: 20,
        fx: 20.0,
        fy: 20.0,
        cx: 9.5,
        cy: 9.5,
    }
}

#[test]
fn running_average_weights_and_empty_pixels() {
    // Camera at the origin looking along +z at a wall at z = 1; voxels on the axis.
    let intr = camera_20();
    let pose = Pose::identity();
    let mut vol =
        TsdfVolume::new([-0.005, -0.005, 0.0], [0.01, 0.01, 2.0], [1, 1, 200], 3.0).unwrap();
    let wall = |z: f32| DepthFrame::from_metres(20, 20, &vec![z; 400], 1000.0, 5.0).unwrap();
    vol.integrate(&wall(1.0), &intr, &pose).unwrap();
    // Unit = 1 cm; voxel k centred at (k + 0.5) cm. Voxel 95 (z = 0.955): sdf 4.5 → 3.
    let g = vol.to_sdf_grid();
    assert_eq!(*g.get(0, 0, 95), 3.0);
    assert!((g.get(0, 0, 98) - 1.5).abs() < 1e-3);
    assert!((g.get(0, 0, 101) + 1.5).abs() < 1e-3);
    assert_eq!(*g.get(0, 0, 103), f32::NEG_INFINITY);
    assert_eq!(*g.get(0, 0, 10), 3.0);
    // A second frame with the wall at 1.01 m: average of both observations.
    vol.integrate(&wall(1.01), &intr, &pose).unwrap();
    let g = vol.to_sdf_grid();
    assert!((g.get(0, 0, 98) - 2.0).abs() < 1e-3); // (1.5 + 2.5) / 2
    assert!((g.get(0, 0, 101) - (-1.5 + -0.5) / 2.0).abs() < 1e-3);
    assert_eq!(vol.weights()[98], 2);
    // Voxel 103 was occluded in frame 1, at −2.5 in frame 2: one observation.
    assert!((g.get(0, 0, 103) + 2.5).abs() < 1e-3);
    assert_eq!(vol.weights()[103], 1);
    // Weight cap: with max 2, a third observation gets weight 1/3 and stays at 2.
    vol.set_max_weight(2).unwrap();
    vol.integrate(&wall(1.0), &intr, &pose).unwrap();
    assert_eq!(vol.weights()[98], 2);
    assert!((vol.values()[98] - (2.0 * 2.0 + 1.5) / 3.0).abs() < 1e-3);
    assert!(vol.set_max_weight(0).is_err());

    // Empty pixels: unknown by default, free up to depth_max when asked.
    let empty = DepthFrame::new(20, 20, vec![0; 400], 1000.0, 1.5).unwrap();
    let mut vol =
        TsdfVolume::new([-0.005, -0.005, 0.0], [0.01, 0.01, 2.0], [1, 1, 200], 3.0).unwrap();
    let s = vol.integrate(&empty, &intr, &pose).unwrap();
    assert_eq!((s.updated, s.valid_pixels), (0, 0));
    assert!(s.in_frustum == 200);
    let s = vol
        .integrate_with(&empty, &intr, &pose, EmptyPixels::Free)
        .unwrap();
    assert_eq!((s.updated, s.free), (150, 150)); // z ≤ 1.5 m
    let g = vol.to_sdf_grid();
    assert_eq!(*g.get(0, 0, 149), 3.0);
    assert_eq!(*g.get(0, 0, 150), f32::NEG_INFINITY);
    // Per-pixel mask: only flagged pixels are free. The axis voxels project to the
    // pixel nearest (9.5, 9.5) → (10, 10).
    let mut mask = vec![true; 400];
    mask[10 * 20 + 10] = false;
    let mut vol =
        TsdfVolume::new([-0.005, -0.005, 0.0], [0.01, 0.01, 2.0], [1, 1, 200], 3.0).unwrap();
    let s = vol
        .integrate_with(&empty, &intr, &pose, EmptyPixels::FreeWhere(&mask))
        .unwrap();
    assert_eq!(s.updated, 0);
    assert!(
        vol.integrate_with(&empty, &intr, &pose, EmptyPixels::FreeWhere(&mask[..5]))
            .is_err()
    );
}

#[test]
fn reading_threshold_matches_depth_frame() {
    for (scale, max) in [
        (1000.0, 4.0),
        (1000.0, 3.9999),
        (5000.0, 1.2345),
        (1.0, 0.5),
        (1000.0, 100.0),
        (0.3, 7.0),
    ] {
        let r = max_valid_raw(scale, max);
        let f = DepthFrame::new(2, 1, vec![r, r.saturating_add(1)], scale, max).unwrap();
        assert_eq!(f.metres(0, 0).is_some(), r > 0, "{scale} {max}");
        if r < u16::MAX {
            assert_eq!(f.metres(1, 0), None, "{scale} {max}");
        }
    }
    assert_eq!(max_valid_raw(1000.0, 4.0), 4000);
    assert_eq!(max_valid_raw(1000.0, f32::INFINITY), u16::MAX);
    let mut span = (f32::NEG_INFINITY, f32::INFINITY);
    clip(&mut span, -2.0, 1.0); // i ≥ 2
    clip(&mut span, 10.0, -2.0); // i ≤ 5
    assert_eq!(span, (2.0, 5.0));
    clip(&mut span, -1.0, 0.0);
    assert!(span.0 > span.1);
}

#[test]
fn behind_the_camera_and_bad_input() {
    let intr = camera_20();
    let frame = DepthFrame::from_metres(20, 20, &vec![1.0; 400], 1000.0, 5.0).unwrap();
    // Box entirely behind the camera (camera looks along +z, box at z < 0).
    let mut vol = TsdfVolume::new([-0.5, -0.5, -2.0], [1.0, 1.0, 1.0], [8, 8, 8], 3.0).unwrap();
    let s = vol.integrate(&frame, &intr, &Pose::identity()).unwrap();
    assert_eq!((s.in_frustum, s.updated), (0, 0));
    assert!(
        vol.to_sdf_grid()
            .data()
            .iter()
            .all(|v| *v == f32::NEG_INFINITY)
    );
    // Turned around, the camera sees it.
    let turned = Pose::from_axis_angle([0.0, 1.0, 0.0], std::f32::consts::PI, [0.0; 3]).unwrap();
    assert!(vol.integrate(&frame, &intr, &turned).unwrap().updated > 0);
    vol.reset();
    assert_eq!(vol.observed_count(), 0);

    let mut m = Pose::identity().to_row_major();
    m[0] = 1.5;
    let scaled = Pose::from_row_major(m).unwrap();
    assert!(matches!(
        vol.integrate(&frame, &intr, &scaled),
        Err(ScanError::PoseNotInvertible(_))
    ));
    let small = Intrinsics { width: 10, ..intr };
    assert!(matches!(
        vol.integrate(&frame, &small, &Pose::identity()),
        Err(ScanError::InvalidDepthFrame(_))
    ));
    let bad = Intrinsics { fx: 0.0, ..intr };
    assert!(matches!(
        vol.integrate(&frame, &bad, &Pose::identity()),
        Err(ScanError::InvalidIntrinsics { .. })
    ));
    let mut broken = frame.clone();
    broken.depth.pop();
    assert!(vol.integrate(&broken, &intr, &Pose::identity()).is_err());
    let mut broken = frame.clone();
    broken.depth_scale = -1.0;
    assert!(vol.integrate(&broken, &intr, &Pose::identity()).is_err());

    assert!(TsdfVolume::new([0.0; 3], [1.0, 0.0, 1.0], [4, 4, 4], 3.0).is_err());
    assert!(TsdfVolume::new([f32::NAN, 0.0, 0.0], [1.0; 3], [4, 4, 4], 3.0).is_err());
    assert!(TsdfVolume::new([0.0; 3], [1.0; 3], [4, 0, 4], 3.0).is_err());
    assert!(TsdfVolume::new([0.0; 3], [1.0; 3], [4096, 4096, 4096], 3.0).is_err());
    assert!(TsdfVolume::new([0.0; 3], [1.0; 3], [4, 4, 4], 0.0).is_err());
    assert!(
        TsdfVolume::with_default_truncation([0.0; 3], [1.0; 3], [4, 4, 4])
            .unwrap()
            .truncation_voxels()
            == 3.0
    );
}
