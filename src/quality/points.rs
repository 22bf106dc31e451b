//! Point-set metrics in any one unit (voxels of 128³ for `eval`, the client's world
//! units for `eval --frames`), used by [`super::Reference`] and by the frames
//! evaluation:
//!
//! * [`PointIndex`]: exact distances from a query to the nearest of a point set (a
//!   kd-tree), capped like [`super::SurfaceIndex`]'s distances to a mesh;
//! * [`share_within`], [`fscore`], [`chamfer`]: the scores of two directions'
//!   distances (output → truth and truth → output);
//! * the ray test of observed free space against the depth frames themselves
//!   ([`DepthView`], [`ray_violation`]): a point of the answer that lies in front of
//!   what a camera measured through it contradicts that measurement, whatever the
//!   fused grid made of it;
//! * [`DepthView::points`]: the measurements back-projected into the world.
//!
//! Imports `scan` (pinhole cameras, poses, depth frames).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::scan::{DepthFrame, Intrinsics, Pose, ScanError};

/// The share of `d` at most `tau` (0 for none).
pub fn share_within(d: &[f32], tau: f32) -> f32 {
    if d.is_empty() {
        return 0.0;
    }
    d.iter().filter(|&&x| x <= tau).count() as f32 / d.len() as f32
}

/// F-score at `tau`: precision = share of `to_truth` (output samples' distances to the
/// truth) within `tau`, recall = share of `to_output` (truth samples' distances to the
/// output) within `tau`, `2PR / (P + R)`, 0 when both are 0.
pub fn fscore(to_truth: &[f32], to_output: &[f32], tau: f32) -> f32 {
    let (p, r) = (share_within(to_truth, tau), share_within(to_output, tau));
    if p + r > 0.0 {
        2.0 * p * r / (p + r)
    } else {
        0.0
    }
}

/// The mean of `d`, `empty` when there is none.
pub fn mean_or(d: &[f32], empty: f32) -> f32 {
    if d.is_empty() {
        empty
    } else {
        (d.iter().map(|&x| f64::from(x)).sum::<f64>() / d.len() as f64) as f32
    }
}

/// The symmetric chamfer distance of two directions' (capped) distances: the mean of
/// their means, a missing direction counting as `cap`.
pub fn chamfer(to_truth: &[f32], to_output: &[f32], cap: f32) -> f32 {
    0.5 * (mean_or(to_truth, cap) + mean_or(to_output, cap))
}

/// Exact distances to the nearest of a set of points, capped at `cap`.
pub struct PointIndex {
    tree: Option<ImmutableKdTree<f32, 3>>,
    cap: f32,
}

impl std::fmt::Debug for PointIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointIndex")
            .field("points", &self.tree.as_ref().map_or(0, |t| t.size()))
            .field("cap", &self.cap)
            .finish()
    }
}

impl PointIndex {
    /// Indexes `points` (finite) for distances up to `cap`.
    pub fn new(points: &[[f32; 3]], cap: f32) -> Result<Self, String> {
        if let Some(p) = points.iter().find(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(format!("a point to index is not finite: {p:?}"));
        }
        let tree = if points.is_empty() {
            None
        } else {
            Some(
                ImmutableKdTree::new_from_slice(points)
                    .map_err(|e| format!("cannot index {} points: {e}", points.len()))?,
            )
        };
        Ok(Self { tree, cap })
    }

    /// The distance from `p` to the nearest point, or the cap when farther (or none).
    pub fn distance(&self, p: [f32; 3]) -> f32 {
        match &self.tree {
            None => self.cap,
            Some(t) => t
                .query(&p)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute()
                .distance
                .max(0.0)
                .sqrt()
                .min(self.cap),
        }
    }

    /// [`PointIndex::distance`] of every point, in parallel.
    pub fn distances(&self, points: &[[f32; 3]]) -> Vec<f32> {
        points.par_iter().map(|&p| self.distance(p)).collect()
    }
}

/// At most `n` of `points`, evenly strided (all of them when there are fewer).
pub fn subsample(points: &[[f32; 3]], n: usize) -> Vec<[f32; 3]> {
    if points.len() <= n {
        return points.to_vec();
    }
    (0..n).map(|i| points[i * points.len() / n]).collect()
}

/// One depth frame as a measurement: camera, depth, and what its empty pixels mean.
#[derive(Debug, Clone)]
pub struct DepthView<'a> {
    intrinsics: Intrinsics,
    camera_to_world: Pose,
    world_to_camera: Pose,
    depth: &'a DepthFrame,
    empty_is_free: bool,
}

impl<'a> DepthView<'a> {
    /// A frame with its intrinsics and camera-to-world pose (OpenCV axes); pixels without
    /// a reading say the ray is free (up to the frame's `depth_max`) when
    /// `empty_is_free`, nothing otherwise.
    pub fn new(
        intrinsics: Intrinsics,
        camera_to_world: Pose,
        depth: &'a DepthFrame,
        empty_is_free: bool,
    ) -> Result<Self, ScanError> {
        depth.check_matches(&intrinsics)?;
        Ok(Self {
            intrinsics,
            world_to_camera: camera_to_world.inverse()?,
            camera_to_world,
            depth,
            empty_is_free,
        })
    }

    /// Whether the world point `p` lies in front of what this camera measured through
    /// it: it projects inside the image, and each of the four pixels around its
    /// projection has a reading more than `tol` farther than `p` (or, with free empty
    /// pixels, none within `depth_max`). Requiring all four keeps a point on the
    /// object's silhouette, where a pixel sees the object and its neighbour the
    /// background, from counting.
    pub fn in_front(&self, p: [f32; 3], tol: f32) -> bool {
        let c = self.world_to_camera.transform_point(p);
        let Some((u, v)) = self.intrinsics.project(c) else {
            return false;
        };
        let (u0, v0) = (u.floor(), v.floor());
        if u0 < 0.0 || v0 < 0.0 {
            return false;
        }
        let (u0, v0) = (u0 as usize, v0 as usize);
        if u0 + 1 >= self.depth.width || v0 + 1 >= self.depth.height {
            return false;
        }
        let z = c[2];
        [(u0, v0), (u0 + 1, v0), (u0, v0 + 1), (u0 + 1, v0 + 1)]
            .into_iter()
            .all(|(x, y)| match self.depth.metres(x, y) {
                Some(r) => z < r - tol,
                None => self.empty_is_free && z < self.depth.depth_max,
            })
    }

    /// Every reading back-projected into the world (row-major order).
    pub fn points(&self) -> Vec<[f32; 3]> {
        let w = self.depth.width;
        (0..self.depth.depth.len())
            .filter_map(|i| {
                let (u, v) = (i % w, i / w);
                let z = self.depth.metres(u, v)?;
                let c = self.intrinsics.unproject(u as f32, v as f32, z);
                Some(self.camera_to_world.transform_point(c))
            })
            .collect()
    }
}

/// The share of `points` (world) lying in front of a reading of any of `views`
/// ([`DepthView::in_front`] with `tol`): surface where the cameras saw through. 0 for
/// no points.
pub fn ray_violation(points: &[[f32; 3]], views: &[DepthView<'_>], tol: f32) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    let bad = points
        .par_iter()
        .filter(|&&p| views.iter().any(|v| v.in_front(p, tol)))
        .count();
    bad as f32 / points.len() as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_fscore_and_chamfer() {
        assert_eq!(share_within(&[0.5, 1.0, 2.0, 3.0], 1.0), 0.5);
        assert_eq!(share_within(&[], 1.0), 0.0);
        // P = 1, R = 1/2: F = 2/3.
        assert!((fscore(&[0.0, 0.1], &[0.0, 5.0], 1.0) - 2.0 / 3.0).abs() < 1e-6);
        assert_eq!(fscore(&[5.0], &[5.0], 1.0), 0.0);
        assert!((chamfer(&[1.0, 3.0], &[0.0], 4.0) - 1.0).abs() < 1e-6);
        assert_eq!(chamfer(&[], &[], 4.0), 4.0);
    }

    #[test]
    fn point_distances_are_exact_and_capped() {
        let pts = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]];
        let idx = PointIndex::new(&pts, 3.0).unwrap();
        assert!((idx.distance([1.0, 2.0, 2.0]) - 3.0).abs() < 1e-6);
        assert!((idx.distance([9.0, 0.0, 0.0]) - 1.0).abs() < 1e-6);
        assert_eq!(idx.distance([5.0, 0.0, 0.0]), 3.0);
        assert_eq!(PointIndex::new(&[], 2.0).unwrap().distance([0.0; 3]), 2.0);
        assert!(PointIndex::new(&[[f32::NAN, 0.0, 0.0]], 1.0).is_err());
        assert_eq!(subsample(&[[0.0; 3]; 10], 3).len(), 3);
        assert_eq!(subsample(&[[0.0; 3]; 2], 3).len(), 2);
    }

    /// A camera at the origin looking along +z at a wall 2 m away: every pixel reads 2 m
    /// except the left half's, which read nothing.
    fn wall_view(depth: &DepthFrame, empty_is_free: bool) -> DepthView<'_> {
        let intr = Intrinsics {
            width: depth.width,
            height: depth.height,
            fx: 20.0,
            fy: 20.0,
            cx: 15.5,
            cy: 11.5,
        };
        DepthView::new(intr, Pose::identity(), depth, empty_is_free).unwrap()
    }

    fn wall() -> DepthFrame {
        let (w, h) = (32, 24);
        let d = (0..w * h)
            .map(|i| if i % w < w / 2 { 0 } else { 2000 })
            .collect();
        DepthFrame::new(w, h, d, 1000.0, 10.0).unwrap()
    }

    #[test]
    fn ray_test_counts_points_in_front_of_a_reading_only() {
        let depth = wall();
        let view = wall_view(&depth, false);
        // On the right half (x > 0): in front of the wall counts, on it or behind not.
        assert!(view.in_front([0.3, 0.0, 1.0], 0.01));
        assert!(!view.in_front([0.3, 0.0, 2.0], 0.01));
        assert!(!view.in_front([0.3, 0.0, 1.995], 0.01));
        assert!(!view.in_front([0.6, 0.0, 3.0], 0.01));
        // Behind the camera or outside the image: nothing was measured.
        assert!(!view.in_front([0.3, 0.0, -1.0], 0.01));
        assert!(!view.in_front([30.0, 0.0, 1.0], 0.01));
        // The left half read nothing: unknown, unless empty pixels are free.
        assert!(!view.in_front([-0.3, 0.0, 1.0], 0.01));
        let free = wall_view(&depth, true);
        assert!(free.in_front([-0.3, 0.0, 1.0], 0.01));
        // A point on the border between the halves projects between an empty and a
        // read pixel: with unknown empty pixels it does not count.
        assert!(!view.in_front([0.0, 0.0, 1.0], 0.01));
        let pts = [
            [0.3, 0.0, 1.0],
            [0.3, 0.0, 2.5],
            [-0.3, 0.0, 1.0],
            [0.4, 0.1, 1.5],
        ];
        assert_eq!(ray_violation(&pts, std::slice::from_ref(&view), 0.01), 0.5);
        assert_eq!(ray_violation(&pts, &[view, free], 0.01), 0.75);
        assert_eq!(ray_violation(&[], &[], 0.01), 0.0);
    }

    #[test]
    fn readings_back_project_onto_the_wall() {
        let depth = wall();
        let pts = wall_view(&depth, false).points();
        assert_eq!(pts.len(), 16 * 24);
        assert!(pts.iter().all(|p| (p[2] - 2.0).abs() < 1e-6 && p[0] > 0.0));
        // A moved camera: the points move with it.
        let pose = Pose::from_rotation_translation(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0, 0.0, 1.0],
        )
        .unwrap();
        let intr = wall_view(&depth, false).intrinsics;
        let moved = DepthView::new(intr, pose, &depth, false).unwrap().points();
        assert!(moved.iter().all(|p| (p[2] - 3.0).abs() < 1e-6));
    }
}
