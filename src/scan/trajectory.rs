//! Camera trajectories around an object, and how much of its surface they observe.
//!
//! A trajectory imitates a hand-held scan: the cameras lie on a sphere around the
//! object's centre, all looking (roughly) at the centre with world `+y` up, at a
//! distance where the object's bounding sphere fills most of the image. They follow
//! one arc: a random start azimuth, a random step per view (so more views cover a
//! wider arc, up to [`TrajectoryParams::max_arc_deg`]), and an elevation that moves
//! linearly between two random values — mostly above the object, sometimes low
//! (near or slightly below its equator). Everything is deterministic from the seed.
//!
//! With the defaults, one view observes roughly 15–50 % of an object's surface and
//! long arcs 60–80 % of closed simple objects (the bottom and concavities are rarely
//! seen); see [`observed_fraction`]. Measured over 8 seeds (mean of 1 view → 24 views;
//! `cargo test --release --lib print_observed_fractions -- --ignored --nocapture`):
//! a cube 43 % → 83 % (all but the bottom face); a box chair (seat, back, legs)
//! 36 % → 76 %; procedural chairs 31–38 % → 61–71 %, tables 22–34 % → 41–49 %, sofas
//! 24 % → 44–46 %, cabinets 15–19 % → 31–38 %. The procedural shapes are unions of
//! interpenetrating parts whose hidden faces count as surface: seen from 200 cameras
//! all around, only 38–94 % of their area is observable at all (cabinet 38 %, sofa 65 %).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ScanError;
use super::camera::{Camera, Intrinsics, Pose};
use super::render::DepthRenderer;
use crate::mesh::Mesh;
use crate::rng::Rng;
use crate::vec3::{add, cross, norm, sub};

/// Most views a trajectory may have.
pub const MAX_VIEWS: usize = 1024;

/// The random ranges a trajectory is drawn from (angles in degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryParams {
    /// Range of the camera distance as a multiple of the distance at which the
    /// object's bounding sphere exactly fits the smaller field of view.
    pub distance_factor: (f32, f32),
    /// Per-view random change of the distance (relative, ±).
    pub distance_jitter: f32,
    /// Range of the azimuth step between consecutive views.
    pub azimuth_step_deg: (f32, f32),
    /// Largest total azimuth arc.
    pub max_arc_deg: f32,
    /// Range of "high" elevations (above the object).
    pub high_elevation_deg: (f32, f32),
    /// Range of "low" elevations.
    pub low_elevation_deg: (f32, f32),
    /// Probability that an end of the arc is low rather than high.
    pub low_probability: f32,
    /// Random offset of the look-at point from the centre, as a fraction of the
    /// bounding radius.
    pub target_jitter: f32,
}

impl Default for TrajectoryParams {
    fn default() -> Self {
        TrajectoryParams {
            distance_factor: (0.7, 1.05),
            distance_jitter: 0.03,
            azimuth_step_deg: (10.0, 35.0),
            max_arc_deg: 240.0,
            high_elevation_deg: (15.0, 60.0),
            low_elevation_deg: (-15.0, 15.0),
            low_probability: 0.2,
            target_jitter: 0.1,
        }
    }
}

impl TrajectoryParams {
    /// Checks that the ranges are ordered, finite and sensible.
    pub fn validate(&self) -> Result<(), ScanError> {
        let range = |name: &str, (lo, hi): (f32, f32), min: f32, max: f32| {
            if lo.is_finite() && hi.is_finite() && lo <= hi && lo >= min && hi <= max {
                Ok(())
            } else {
                Err(ScanError::InvalidOptions(format!(
                    "trajectory: {name} must be an ordered range within [{min}, {max}], got ({lo}, {hi})"
                )))
            }
        };
        range("distance_factor", self.distance_factor, 0.05, 100.0)?;
        range("azimuth_step_deg", self.azimuth_step_deg, 0.0, 360.0)?;
        range("high_elevation_deg", self.high_elevation_deg, -85.0, 85.0)?;
        range("low_elevation_deg", self.low_elevation_deg, -85.0, 85.0)?;
        let unit = |name: &str, v: f32, max: f32| {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(ScanError::InvalidOptions(format!(
                    "trajectory: {name} must be in [0, {max}], got {v}"
                )))
            }
        };
        unit("distance_jitter", self.distance_jitter, 0.5)?;
        unit("max_arc_deg", self.max_arc_deg, 360.0)?;
        unit("low_probability", self.low_probability, 1.0)?;
        unit("target_jitter", self.target_jitter, 1.0)?;
        Ok(())
    }
}

/// Camera-to-world poses of a trajectory with `views` cameras around a bounding
/// sphere (`center`, `radius`, world units), for cameras with `intrinsics`.
/// Fails for `views` outside `1..=MAX_VIEWS`, a non-positive radius or bad params.
pub fn object_trajectory(
    center: [f32; 3],
    radius: f32,
    intrinsics: &Intrinsics,
    views: usize,
    seed: u64,
    params: &TrajectoryParams,
) -> Result<Vec<Pose>, ScanError> {
    intrinsics.validate()?;
    params.validate()?;
    if views == 0 || views > MAX_VIEWS {
        return Err(ScanError::InvalidOptions(format!(
            "views must be between 1 and {MAX_VIEWS}, got {views}"
        )));
    }
    if !(radius.is_finite() && radius > 0.0) || center.iter().any(|c| !c.is_finite()) {
        return Err(ScanError::InvalidOptions(format!(
            "trajectory needs a finite centre and a positive radius, got {center:?}, {radius}"
        )));
    }
    let half = intrinsics.min_half_fov();
    if !(half > 0.01) {
        return Err(ScanError::InvalidOptions(
            "the intrinsics' principal point lies outside the image".into(),
        ));
    }
    let fit = radius / half.sin();
    let mut rng = Rng::derive(seed, &[0x7241_6a65]);
    let base_distance = fit * rng.range(params.distance_factor.0, params.distance_factor.1);
    let azimuth0 = rng.range(0.0, 360.0);
    let step = rng.range(params.azimuth_step_deg.0, params.azimuth_step_deg.1);
    let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
    let arc = (step * (views - 1) as f32).min(params.max_arc_deg);
    let mut elevation = || {
        let (lo, hi) = if rng.chance(params.low_probability) {
            params.low_elevation_deg
        } else {
            params.high_elevation_deg
        };
        rng.range(lo, hi)
    };
    let (e0, e1) = (elevation(), elevation());

    let mut poses = Vec::with_capacity(views);
    for i in 0..views {
        let mut r = Rng::derive(seed, &[0x7669_6577, i as u64]);
        let t = if views > 1 {
            i as f32 / (views - 1) as f32
        } else {
            0.0
        };
        let az = (azimuth0 + sign * arc * t).to_radians();
        let el = (e0 + (e1 - e0) * t).to_radians();
        let d = base_distance * (1.0 + r.range(-params.distance_jitter, params.distance_jitter));
        let dir = [el.cos() * az.sin(), el.sin(), el.cos() * az.cos()];
        let eye = add(center, [dir[0] * d, dir[1] * d, dir[2] * d]);
        let j = params.target_jitter * radius;
        let target = add(center, [r.range(-j, j), r.range(-j, j), r.range(-j, j)]);
        poses.push(Pose::look_at(eye, target, [0.0, 1.0, 0.0])?);
    }
    Ok(poses)
}

/// How [`observed_fraction`] samples and tests the surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VisibilityOptions {
    /// Points beyond this camera-space depth (metres) are not observed.
    pub depth_max: f32,
    /// Number of surface samples (area-weighted).
    pub samples: usize,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for VisibilityOptions {
    fn default() -> Self {
        VisibilityOptions {
            depth_max: f32::INFINITY,
            samples: 10_000,
            seed: 0,
        }
    }
}

/// Area-weighted random points on a mesh's surface, deterministic from `seed`. Fails
/// when the mesh has no area.
pub fn sample_surface(mesh: &Mesh, samples: usize, seed: u64) -> Result<Vec<[f32; 3]>, ScanError> {
    mesh.validate()?;
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for i in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle(i);
        total += 0.5 * norm(cross(sub(b, a), sub(c, a))) as f64;
        cumulative.push(total);
    }
    if !(total > 0.0) {
        return Err(ScanError::EmptyMesh);
    }
    let mut rng = Rng::derive(seed, &[0x7361_6d70]);
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        let x = rng.f32() as f64 * total;
        let i = cumulative
            .partition_point(|&c| c <= x)
            .min(cumulative.len() - 1);
        let [a, b, c] = mesh.triangle(i);
        let (r1, r2) = (rng.f32().sqrt(), rng.f32());
        let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
        out.push([
            wa * a[0] + wb * b[0] + wc * c[0],
            wa * a[1] + wb * b[1] + wc * c[1],
            wa * a[2] + wb * b[2] + wc * c[2],
        ]);
    }
    Ok(out)
}

/// Fraction of a mesh's surface area (world units) that at least one camera observes:
/// the share of area-weighted surface samples that lie in front of a camera within
/// `depth_max`, project inside its image, and are the first thing the ray from the
/// camera centre reaches. Builds a [`DepthRenderer`]; see [`observed_fraction_with`].
pub fn observed_fraction(
    mesh: &Mesh,
    cameras: &[Camera],
    opts: &VisibilityOptions,
) -> Result<f32, ScanError> {
    let renderer = DepthRenderer::new(mesh)?;
    observed_fraction_with(&renderer, mesh, cameras, opts)
}

/// [`observed_fraction`] with a prepared renderer of the same mesh.
pub fn observed_fraction_with(
    renderer: &DepthRenderer,
    mesh: &Mesh,
    cameras: &[Camera],
    opts: &VisibilityOptions,
) -> Result<f32, ScanError> {
    if opts.samples == 0 {
        return Err(ScanError::InvalidOptions(
            "observed_fraction needs at least one sample".into(),
        ));
    }
    if !(opts.depth_max > 0.0) {
        return Err(ScanError::InvalidOptions(format!(
            "depth_max must be positive, got {}",
            opts.depth_max
        )));
    }
    let mut views = Vec::with_capacity(cameras.len());
    for c in cameras {
        c.intrinsics.validate()?;
        views.push((c.intrinsics, c.pose.translation(), c.pose.inverse()?));
    }
    let points = sample_surface(mesh, opts.samples, opts.seed)?;
    let seen = points
        .par_iter()
        .filter(|&&p| {
            views.iter().any(|(intr, eye, inv)| {
                let q = inv.transform_point(p);
                if !(q[2] > 0.0 && q[2] <= opts.depth_max) || intr.pixel_of(q).is_none() {
                    return false;
                }
                // Occluded when something is hit strictly before the point.
                renderer.cast(*eye, sub(p, *eye), 1.0 - 1e-4).is_none()
            })
        })
        .count();
    Ok(seen as f32 / points.len() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::render::tests::box_mesh;

    fn cameras(poses: &[Pose]) -> Vec<Camera> {
        poses
            .iter()
            .map(|&pose| Camera {
                intrinsics: Intrinsics::kinect(),
                pose,
            })
            .collect()
    }

    #[test]
    fn trajectory_looks_at_the_object_from_the_fitting_distance() {
        let intr = Intrinsics::kinect();
        let c = [0.2, -0.1, 0.4];
        let radius = 0.7;
        let fit = radius / intr.min_half_fov().sin();
        let params = TrajectoryParams::default();
        for seed in 0..20 {
            let poses = object_trajectory(c, radius, &intr, 8, seed, &params).unwrap();
            assert_eq!(poses.len(), 8);
            for p in &poses {
                let eye = p.translation();
                let d = norm(sub(eye, c));
                let (lo, hi) = params.distance_factor;
                let j = params.distance_jitter;
                assert!(
                    d >= fit * lo * (1.0 - j) - 1e-4 && d <= fit * hi * (1.0 + j) + 1e-4,
                    "{d}"
                );
                assert!(d > radius, "the camera is outside the bounding sphere");
                // Elevation within [-15°, 60°].
                let el = ((eye[1] - c[1]) / d).asin().to_degrees();
                assert!((-15.01..=60.01).contains(&el), "{el}");
                // The centre projects near the image centre: the look-at point is at
                // most √3 · 10 % of the radius away, seen from ≥ 0.68 · fit.
                let q = p.inverse().unwrap().transform_point(c);
                let (u, v) = intr.project(q).unwrap();
                let max_px = 525.0 * (3f32.sqrt() * 0.1 * radius) / (0.68 * fit);
                assert!(
                    (u - 319.5).abs() < max_px && (v - 239.5).abs() < max_px,
                    "{u},{v}"
                );
                // Up is up: camera y (down) has a negative world-y component.
                assert!(p.transform_vector([0.0, 1.0, 0.0])[1] < 0.0);
            }
        }
        // Deterministic and seed-dependent.
        let a = object_trajectory(c, radius, &intr, 3, 5, &params).unwrap();
        assert_eq!(
            a,
            object_trajectory(c, radius, &intr, 3, 5, &params).unwrap()
        );
        assert_ne!(
            a,
            object_trajectory(c, radius, &intr, 3, 6, &params).unwrap()
        );
        // Errors.
        assert!(object_trajectory(c, radius, &intr, 0, 0, &params).is_err());
        assert!(object_trajectory(c, 0.0, &intr, 1, 0, &params).is_err());
        let bad = TrajectoryParams {
            high_elevation_deg: (60.0, 10.0),
            ..params
        };
        assert!(object_trajectory(c, radius, &intr, 1, 0, &bad).is_err());
        assert!(
            object_trajectory(c, radius, &Intrinsics { fy: -1.0, ..intr }, 1, 0, &params).is_err()
        );
    }

    #[test]
    fn arc_grows_with_views() {
        let intr = Intrinsics::kinect();
        let params = TrajectoryParams::default();
        let azimuth = |p: &Pose| {
            let e = p.translation();
            e[0].atan2(e[2]).to_degrees()
        };
        for seed in 0..10 {
            let two = object_trajectory([0.0; 3], 1.0, &intr, 2, seed, &params).unwrap();
            let mut d = (azimuth(&two[1]) - azimuth(&two[0])).abs();
            if d > 180.0 {
                d = 360.0 - d;
            }
            let (lo, hi) = params.azimuth_step_deg;
            assert!((lo - 0.1..=hi + 0.1).contains(&d), "seed {seed}: {d}");
            // Consecutive views are equally spaced; the total arc is n − 1 steps,
            // capped at max_arc_deg.
            for n in [5usize, 40] {
                let poses = object_trajectory([0.0; 3], 1.0, &intr, n, seed, &params).unwrap();
                let diffs: Vec<f32> = poses
                    .windows(2)
                    .map(|w| {
                        let d = azimuth(&w[1]) - azimuth(&w[0]);
                        (d + 540.0).rem_euclid(360.0) - 180.0
                    })
                    .collect();
                let total: f32 = diffs.iter().sum();
                for d in &diffs {
                    assert!((d - diffs[0]).abs() < 0.05, "{diffs:?}");
                }
                let uncapped = (n - 1) as f32 * d;
                let want = uncapped.min(params.max_arc_deg);
                assert!(
                    (total.abs() - want).abs() < 0.5,
                    "n {n} seed {seed}: {total} vs {want}"
                );
            }
        }
    }

    #[test]
    fn observed_fraction_of_a_box() {
        let mesh = box_mesh([-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]);
        let opts = VisibilityOptions {
            samples: 30_000,
            ..Default::default()
        };
        // Straight on a face from far away: exactly one face of six.
        let one = Pose::look_at([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let f = observed_fraction(&mesh, &cameras(&[one]), &opts).unwrap();
        assert!((f - 1.0 / 6.0).abs() < 0.01, "{f}");
        // From a far corner direction: three faces.
        let corner = Pose::look_at([3.0, 3.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let f = observed_fraction(&mesh, &cameras(&[corner]), &opts).unwrap();
        assert!((f - 0.5).abs() < 0.01, "{f}");
        // Opposite corners see everything.
        let other = Pose::look_at([-3.0, -3.0, -3.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let f = observed_fraction(&mesh, &cameras(&[corner, other]), &opts).unwrap();
        assert!(f > 0.999, "{f}");
        // Too close for the depth range, or looking away: nothing.
        let o = VisibilityOptions {
            depth_max: 1.0,
            ..opts
        };
        assert_eq!(observed_fraction(&mesh, &cameras(&[one]), &o).unwrap(), 0.0);
        let away = Pose::look_at([0.0, 0.0, 3.0], [0.0, 0.0, 6.0], [0.0, 1.0, 0.0]).unwrap();
        assert_eq!(
            observed_fraction(&mesh, &cameras(&[away]), &opts).unwrap(),
            0.0
        );
        assert!(observed_fraction(&mesh, &[], &VisibilityOptions { samples: 0, ..opts }).is_err());
    }

    #[test]
    fn occlusion_hides_the_far_box() {
        // Two equal boxes on the z axis; the near one hides the far one's front face.
        let mut mesh = box_mesh([-0.3, -0.3, 0.5], [0.3, 0.3, 1.1]);
        mesh.append(&box_mesh([-0.3, -0.3, -1.1], [0.3, 0.3, -0.5]));
        let cam = Pose::look_at([0.0, 0.0, 5.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let f = observed_fraction(&mesh, &cameras(&[cam]), &VisibilityOptions::default()).unwrap();
        // Only the near box's front face (1/12 of the total area) is visible: the sides
        // face away from the camera and the near box's silhouette covers the far box.
        assert!((f - 1.0 / 12.0).abs() < 0.01, "{f}");
    }

    #[test]
    fn samples_are_area_weighted() {
        // Two boxes of side 1 and 2: the big one has 4× the area.
        let mut mesh = box_mesh([0.0; 3], [1.0; 3]);
        mesh.append(&box_mesh([5.0; 3], [7.0; 3]));
        let pts = sample_surface(&mesh, 20_000, 1).unwrap();
        let big = pts.iter().filter(|p| p[0] >= 4.0).count() as f32 / pts.len() as f32;
        assert!((big - 0.8).abs() < 0.015, "{big}");
        for p in pts.iter().filter(|p| p[0] < 4.0) {
            // On the unit cube's surface.
            let on = p.iter().any(|&c| c.abs() < 1e-5 || (c - 1.0).abs() < 1e-5);
            assert!(
                on && p.iter().all(|&c| (-1e-5..=1.0 + 1e-5).contains(&c)),
                "{p:?}"
            );
        }
        assert_eq!(pts, sample_surface(&mesh, 20_000, 1).unwrap());
    }
}
