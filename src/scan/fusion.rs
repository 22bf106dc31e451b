//! Volumetric fusion of depth frames into a truncated signed distance field
//! (Curless & Levoy 1996, as in KinectFusion).
//!
//! A [`TsdfVolume`] covers an axis-aligned world box (`origin`, `size`, metres) with
//! `dims` voxels (x fastest, voxel `(i, j, k)` centred at
//! `origin + (i + ½, j + ½, k + ½) · size / dims`). Distances are measured in *voxel
//! units*: multiples of the largest voxel side (all sides are equal in the usual cube
//! case). For every frame, each voxel centre is projected into the image (nearest
//! pixel); with a reading `d` there, its projective signed distance is
//! `sdf = d − z` (the voxel's camera-space depth `z`), positive in front of the
//! surface. Then
//!
//! * `sdf < −truncation`: the voxel is occluded — not updated;
//! * otherwise the observation `min(sdf, truncation)` is averaged into the voxel with
//!   weight 1 (running weighted average; the stored integer weight is capped at
//!   `max_weight`, so old observations fade once it is reached). Free space in front of
//!   the surface beyond the truncation thus counts as observed free space with the
//!   value `+truncation`.
//!
//! Pixels without a reading say nothing by default ([`EmptyPixels::Unknown`]); a
//! virtual scanner, where a missed ray means the space is empty up to `depth_max`, can
//! carve it as free space ([`EmptyPixels::Free`], [`EmptyPixels::FreeWhere`]).
//!
//! Memory is one `f32` value and one `u16` weight per voxel (6 bytes); frames are
//! integrated one at a time and not kept. Integration runs in parallel over z-slices;
//! each row of voxels is first clipped to the view frustum analytically, then
//! projected and updated four voxels at a time (`fusion_row`: SSE2 on x86-64, the
//! same bits as one at a time). A frame's per-pixel depths ([`FrameDepths`]) are made
//! once and can be fused into several volumes (the capture stage's three levels).

use rayon::prelude::*;

use super::ScanError;
use super::camera::{Intrinsics, Pose};
use super::depth::DepthFrame;
use super::fusion_row::{RowCounts, RowSetup, fuse_row, pixel_depths};
use crate::conventions::{TRUNCATION, UNKNOWN};
use crate::grid::Grid;

/// Largest number of voxels a volume may have (2²⁷ = 512³, 768 MiB of values and
/// weights).
pub const MAX_VOXELS: usize = 1 << 27;

/// Default cap of the per-voxel weight.
pub const DEFAULT_MAX_WEIGHT: u16 = 128;

/// What pixels without a reading (raw 0, or beyond the frame's `depth_max`) mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EmptyPixels<'a> {
    /// Nothing is known along their rays (a real sensor: absorption, dropouts).
    Unknown,
    /// Their rays are empty up to the frame's `depth_max`: voxels at depth
    /// `z ≤ depth_max` get the observation `+truncation`.
    Free,
    /// Like [`EmptyPixels::Free`] for the pixels flagged `true` (row-major,
    /// `width · height` flags), [`EmptyPixels::Unknown`] for the others.
    FreeWhere(&'a [bool]),
}

/// What one [`TsdfVolume::integrate`] call did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStats {
    /// Pixels of the frame with a reading.
    pub valid_pixels: usize,
    /// Voxels whose centre projects inside the image, in front of the camera.
    pub in_frustum: usize,
    /// Voxels updated.
    pub updated: usize,
    /// Updated voxels whose observation was within the truncation band
    /// (`|sdf| < truncation`).
    pub near_surface: usize,
    /// Updated voxels observed as free space beyond the truncation.
    pub free: usize,
    /// Voxels in the frustum with a reading but more than the truncation behind it.
    pub occluded: usize,
}

impl std::ops::AddAssign for FrameStats {
    fn add_assign(&mut self, o: Self) {
        self.valid_pixels += o.valid_pixels;
        self.in_frustum += o.in_frustum;
        self.updated += o.updated;
        self.near_surface += o.near_surface;
        self.free += o.free;
        self.occluded += o.occluded;
    }
}

/// A frame as fusion reads it: per pixel the depth of its reading, or whether its ray
/// is free or unknown (see [`EmptyPixels`]), with the camera it was taken with. Made
/// once per frame ([`FrameDepths::new`]) and fused into any number of volumes
/// ([`TsdfVolume::integrate_depths`]).
#[derive(Debug, Clone)]
pub struct FrameDepths {
    depths: Vec<f32>,
    intrinsics: Intrinsics,
    depth_max: f32,
    valid_pixels: usize,
}

impl FrameDepths {
    /// The frame's depths under `empty`. Fails when the intrinsics are invalid, the
    /// frame is invalid or does not match their size, or a free-space mask does not
    /// have one flag per pixel.
    pub fn new(
        frame: &DepthFrame,
        intrinsics: &Intrinsics,
        empty: EmptyPixels<'_>,
    ) -> Result<Self, ScanError> {
        intrinsics.validate()?;
        frame.check_matches(intrinsics)?;
        if let EmptyPixels::FreeWhere(mask) = empty
            && mask.len() != frame.depth.len()
        {
            return Err(ScanError::InvalidDepthFrame(format!(
                "free-space mask has {} flags for {} pixels",
                mask.len(),
                frame.depth.len()
            )));
        }
        Ok(FrameDepths {
            depths: pixel_depths(frame, empty),
            intrinsics: *intrinsics,
            depth_max: frame.depth_max,
            valid_pixels: frame.valid_pixels(),
        })
    }
}

/// A dense TSDF over a world box (see the module docs).
#[derive(Debug, Clone)]
pub struct TsdfVolume {
    origin: [f32; 3],
    size: [f32; 3],
    dims: [usize; 3],
    voxel: [f32; 3],
    /// Metres per distance unit (the largest voxel side).
    unit: f32,
    truncation: f32,
    max_weight: u16,
    /// Signed distances in voxel units, within `[-truncation, truncation]`.
    tsdf: Vec<f32>,
    weight: Vec<u16>,
}

impl TsdfVolume {
    /// An empty volume (all weights 0) over the box `origin + [0, size]` (metres) with
    /// `dims` voxels; voxel sides are `size / dims` per axis and distances are in units
    /// of the largest side. `truncation_voxels` is the truncation band in those units
    /// ([`crate::conventions::TRUNCATION`] = 3 is the convention). Fails on non-finite
    /// or non-positive sizes, empty dims, more than [`MAX_VOXELS`] voxels, or a
    /// non-positive truncation.
    pub fn new(
        origin: [f32; 3],
        size: [f32; 3],
        dims: [usize; 3],
        truncation_voxels: f32,
    ) -> Result<Self, ScanError> {
        if origin.iter().any(|o| !o.is_finite()) {
            return Err(ScanError::InvalidVolume(format!(
                "origin {origin:?} is not finite"
            )));
        }
        if size.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(ScanError::InvalidVolume(format!(
                "size {size:?} must be positive and finite"
            )));
        }
        let n = dims
            .iter()
            .try_fold(
                1usize,
                |acc, &d| if d == 0 { None } else { acc.checked_mul(d) },
            )
            .filter(|&n| n <= MAX_VOXELS)
            .ok_or_else(|| {
                ScanError::InvalidVolume(format!(
                    "dims {dims:?} must be positive with at most {MAX_VOXELS} voxels in all"
                ))
            })?;
        if !(truncation_voxels.is_finite() && truncation_voxels > 0.0) {
            return Err(ScanError::InvalidVolume(format!(
                "truncation must be positive and finite, got {truncation_voxels}"
            )));
        }
        let voxel = [
            size[0] / dims[0] as f32,
            size[1] / dims[1] as f32,
            size[2] / dims[2] as f32,
        ];
        let unit = voxel[0].max(voxel[1]).max(voxel[2]);
        Ok(TsdfVolume {
            origin,
            size,
            dims,
            voxel,
            unit,
            truncation: truncation_voxels,
            max_weight: DEFAULT_MAX_WEIGHT,
            tsdf: vec![0.0; n],
            weight: vec![0; n],
        })
    }

    /// [`TsdfVolume::new`] with the conventional truncation of 3 voxels.
    pub fn with_default_truncation(
        origin: [f32; 3],
        size: [f32; 3],
        dims: [usize; 3],
    ) -> Result<Self, ScanError> {
        Self::new(origin, size, dims, TRUNCATION)
    }

    /// Sets the weight cap (≥ 1; default [`DEFAULT_MAX_WEIGHT`]).
    pub fn set_max_weight(&mut self, max_weight: u16) -> Result<(), ScanError> {
        if max_weight == 0 {
            return Err(ScanError::InvalidVolume(format!(
                "max_weight must be at least 1, got {max_weight}"
            )));
        }
        self.max_weight = max_weight;
        Ok(())
    }

    /// The box's minimum corner (metres).
    pub fn origin(&self) -> [f32; 3] {
        self.origin
    }

    /// The box's side lengths (metres).
    pub fn size(&self) -> [f32; 3] {
        self.size
    }

    /// Voxels per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Voxel side lengths per axis (metres).
    pub fn voxel_size(&self) -> [f32; 3] {
        self.voxel
    }

    /// Metres per distance unit (the largest voxel side).
    pub fn distance_unit(&self) -> f32 {
        self.unit
    }

    /// Truncation in voxel units.
    pub fn truncation_voxels(&self) -> f32 {
        self.truncation
    }

    /// The weight cap.
    pub fn max_weight(&self) -> u16 {
        self.max_weight
    }

    /// World-space centre of voxel `(i, j, k)`.
    #[inline]
    pub fn voxel_center(&self, i: usize, j: usize, k: usize) -> [f32; 3] {
        [
            self.origin[0] + (i as f32 + 0.5) * self.voxel[0],
            self.origin[1] + (j as f32 + 0.5) * self.voxel[1],
            self.origin[2] + (k as f32 + 0.5) * self.voxel[2],
        ]
    }

    /// The fused signed distances in voxel units (x fastest); meaningful where the
    /// weight is positive.
    pub fn values(&self) -> &[f32] {
        &self.tsdf
    }

    /// The per-voxel weights (0 = never observed).
    pub fn weights(&self) -> &[u16] {
        &self.weight
    }

    /// Number of voxels with a positive weight.
    pub fn observed_count(&self) -> usize {
        self.weight.iter().filter(|&&w| w > 0).count()
    }

    /// Forgets all observations.
    pub fn reset(&mut self) {
        self.tsdf.fill(0.0);
        self.weight.fill(0);
    }

    /// Fuses one frame, treating pixels without a reading as unknown (see the module
    /// docs). `pose` is camera-to-world. Fails when the intrinsics are invalid, the
    /// frame is invalid or does not match their size, or the pose is not rigid.
    pub fn integrate(
        &mut self,
        frame: &DepthFrame,
        intrinsics: &Intrinsics,
        pose: &Pose,
    ) -> Result<FrameStats, ScanError> {
        self.integrate_with(frame, intrinsics, pose, EmptyPixels::Unknown)
    }

    /// [`TsdfVolume::integrate`] with a choice of what empty pixels mean.
    pub fn integrate_with(
        &mut self,
        frame: &DepthFrame,
        intrinsics: &Intrinsics,
        pose: &Pose,
        empty: EmptyPixels<'_>,
    ) -> Result<FrameStats, ScanError> {
        let depths = FrameDepths::new(frame, intrinsics, empty)?;
        self.integrate_depths(&depths, pose)
    }

    /// [`TsdfVolume::integrate_with`] on a frame's [`FrameDepths`], made once for
    /// all the volumes a frame is fused into. Fails when the pose is not rigid.
    pub fn integrate_depths(
        &mut self,
        depths: &FrameDepths,
        pose: &Pose,
    ) -> Result<FrameStats, ScanError> {
        let inv = pose.inverse()?;
        let r = inv.rotation();
        let t = inv.translation();
        let [nx, ny, _] = self.dims;
        let slice = nx * ny;
        let intr = &depths.intrinsics;
        let (fx, fy, cx, cy) = (intr.fx, intr.fy, intr.cx, intr.cy);
        let (wf, hf) = (intr.width as f32, intr.height as f32);
        // Camera-space step per voxel along x; the camera-space position of the centre
        // of voxel (0, j, k) is computed per row.
        let step = [
            r[0][0] * self.voxel[0],
            r[1][0] * self.voxel[0],
            r[2][0] * self.voxel[0],
        ];
        let setup = RowSetup {
            step,
            fx,
            fy,
            cu: cx + 0.5,
            cv: cy + 0.5,
            width: intr.width,
            height: intr.height,
            inv_unit: 1.0 / self.unit,
            truncation: self.truncation,
            depth_max: depths.depth_max,
            max_weight: self.max_weight,
        };
        let (cu, cv) = (setup.cu, setup.cv);
        let (origin, voxel) = (self.origin, self.voxel);
        let table = &depths.depths[..];
        let counts = self
            .tsdf
            .par_chunks_mut(slice)
            .zip(self.weight.par_chunks_mut(slice))
            .enumerate()
            .map(|(k, (tsdf, weight))| {
                let mut c = RowCounts::default();
                let wz = origin[2] + (k as f32 + 0.5) * voxel[2];
                for j in 0..ny {
                    let wy = origin[1] + (j as f32 + 0.5) * voxel[1];
                    let wx = origin[0] + 0.5 * voxel[0];
                    let b = [
                        r[0][0] * wx + r[0][1] * wy + r[0][2] * wz + t[0],
                        r[1][0] * wx + r[1][1] * wy + r[1][2] * wz + t[1],
                        r[2][0] * wx + r[2][1] * wy + r[2][2] * wz + t[2],
                    ];
                    // The voxels of this row inside the view frustum form one interval
                    // of i (each frustum plane is a linear constraint in i). Clip it
                    // conservatively; the exact tests of `fuse_row` decide.
                    let mut span = (f32::NEG_INFINITY, f32::INFINITY);
                    clip(&mut span, b[2], step[2]);
                    clip_image_axis(&mut span, [b[0], b[2]], [step[0], step[2]], fx, cu, wf);
                    clip_image_axis(&mut span, [b[1], b[2]], [step[1], step[2]], fy, cv, hf);
                    if !(span.0 <= span.1) {
                        continue;
                    }
                    let i0 = (span.0.floor() - 1.0).max(0.0).min(nx as f32) as usize;
                    let i1 = (span.1.ceil() + 2.0).max(0.0).min(nx as f32) as usize;
                    let row = j * nx;
                    fuse_row(
                        &setup,
                        b,
                        i0,
                        &mut tsdf[row + i0..row + i1],
                        &mut weight[row + i0..row + i1],
                        table,
                        &mut c,
                    );
                }
                c
            })
            .reduce(RowCounts::default, |a, b| RowCounts {
                in_frustum: a.in_frustum + b.in_frustum,
                occluded: a.occluded + b.occluded,
                updated: a.updated + b.updated,
                near_surface: a.near_surface + b.near_surface,
            });
        Ok(FrameStats {
            valid_pixels: depths.valid_pixels,
            in_frustum: counts.in_frustum,
            updated: counts.updated,
            near_surface: counts.near_surface,
            free: counts.updated - counts.near_surface,
            occluded: counts.occluded,
        })
    }

    /// The fused field in the partial-scan convention (see [`crate::conventions`]):
    /// signed distances in voxel units clamped to `[−3, 3]`, `-inf`
    /// ([`crate::conventions::UNKNOWN`]) where no frame ever updated the voxel.
    /// Voxels more than one voxel behind a surface (`sdf ≤ −1`) count as unknown by
    /// the convention's `known iff sdf > −1`.
    pub fn to_sdf_grid(&self) -> Grid<f32> {
        let data = self
            .tsdf
            .par_iter()
            .zip(self.weight.par_iter())
            .map(|(&v, &w)| {
                if w > 0 {
                    v.clamp(-TRUNCATION, TRUNCATION)
                } else {
                    UNKNOWN
                }
            })
            .collect();
        Grid::from_vec(self.dims, data).expect("volume data matches its dims")
    }
}

/// Narrows `span` (an interval of `i`) to where `a + b·i ≥ 0`.
#[inline]
fn clip(span: &mut (f32, f32), a: f32, b: f32) {
    if b > 0.0 {
        span.0 = span.0.max(-a / b);
    } else if b < 0.0 {
        span.1 = span.1.min(-a / b);
    } else if !(a >= 0.0) {
        *span = (f32::INFINITY, f32::NEG_INFINITY);
    }
}

/// Narrows `span` to where the camera-space point `b + s·i` (its image-axis and depth
/// coordinates `[a, z]`) projects inside the image along that axis: `0 ≤ f·a/z + c ≤
/// extent`, as the two half-planes `f·a + c·z ≥ 0` and `−(f·a + (c − extent)·z) ≥ 0`.
#[inline]
fn clip_image_axis(span: &mut (f32, f32), b: [f32; 2], s: [f32; 2], f: f32, c: f32, extent: f32) {
    clip(span, b[0] * f + c * b[1], s[0] * f + c * s[1]);
    clip(
        span,
        -(b[0] * f + (c - extent) * b[1]),
        -(s[0] * f + (c - extent) * s[1]),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::depth::max_valid_raw;
    use crate::vec3::{dot, norm, normalize, sub};

    /// Renders analytic depth (camera z, metres) of a scene given by a ray-hit function
    /// `hit(origin, unit_dir) -> Option<distance>`.
    fn render_analytic(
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

    fn plane_hit(c: [f32; 3], n: [f32; 3]) -> impl Fn([f32; 3], [f32; 3]) -> Option<f32> {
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
        assert!(
            stats.updated > 0 && stats.near_surface > 0 && stats.free > 0 && stats.occluded > 0
        );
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
        let turned =
            Pose::from_axis_angle([0.0, 1.0, 0.0], std::f32::consts::PI, [0.0; 3]).unwrap();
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
}
