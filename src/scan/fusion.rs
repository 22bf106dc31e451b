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
//! * `sdf < −truncation`: the voxel is occluded — not updated (`sdf < −1` in the
//!   fine-level mode of [`TsdfVolume::fine_fusion`], see [`super::fine`]);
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
//! Memory is one `f32` value and one `u16` weight per voxel (6 bytes; 8 in the
//! fine-level mode, with its two `i8` extremes); frames are
//! integrated one at a time and not kept. Integration runs in parallel over z-slices;
//! each row of voxels is first clipped to the view frustum analytically, then
//! projected and updated four voxels at a time (`fusion_row`: SSE2 on x86-64, the
//! same bits as one at a time). A frame's per-pixel depths ([`FrameDepths`]) are made
//! once and can be fused into several volumes (the capture stage's three levels).

use rayon::prelude::*;

use super::ScanError;
use super::camera::{Intrinsics, Pose};
use super::depth::DepthFrame;
use super::fine::{self, Extremes};
use super::fusion_row::{RowCounts, RowSetup, Table, fuse_row, pixel_depths};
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
    /// Voxels in the frustum with a reading but more than the truncation (one voxel
    /// in the fine-level mode) behind it.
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
    /// The grazing-angle scales of the fine-level mode, made by the first volume in
    /// that mode that fuses the frame ([`super::fine::grazing_scales`]).
    scales: std::sync::OnceLock<Vec<f32>>,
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
            scales: std::sync::OnceLock::new(),
        })
    }

    fn scales(&self) -> &[f32] {
        self.scales
            .get_or_init(|| fine::grazing_scales(&self.depths, &self.intrinsics))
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
    /// The fine-level mode's extremes ([`TsdfVolume::fine_fusion`]; its grazing-angle
    /// scales come with it).
    thin: Option<Extremes>,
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
            thin: None,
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

    /// Fine-level fusion from now on ([`super::fine`]): readings update voxels at most
    /// one voxel behind the surface, a voxel seen both in front of a surface and
    /// behind one by half a voxel or more takes the lowest observation, and each
    /// reading's distance is scaled to the surface's tangent plane (grazing angles).
    /// For the capture stage's finer levels; call it before the first frame.
    pub fn fine_fusion(&mut self) {
        self.thin = Some(Extremes::new(self.tsdf.len()));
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
    /// weight is positive. The running means: [`TsdfVolume::to_sdf_grid`] resolves
    /// the thin parts of the fine-level mode.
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
        if let Some(e) = self.thin.as_mut() {
            e.reset();
        }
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
            behind: if self.thin.is_some() {
                fine::BEHIND.min(self.truncation)
            } else {
                self.truncation
            },
            depth_max: depths.depth_max,
            max_weight: self.max_weight,
            slack: fine::SLACK,
        };
        let (cu, cv) = (setup.cu, setup.cv);
        let (origin, voxel) = (self.origin, self.voxel);
        let table = Table {
            depths: &depths.depths[..],
            scales: self.thin.is_some().then(|| depths.scales()),
        };
        let nz = self.dims[2];
        let mut extremes: Vec<Option<(&mut [i8], &mut [i8])>> = match self.thin.as_mut() {
            Some(e) => {
                e.lo.chunks_mut(slice)
                    .zip(e.hi.chunks_mut(slice))
                    .map(Some)
                    .collect()
            }
            None => (0..nz).map(|_| None).collect(),
        };
        let counts = self
            .tsdf
            .par_chunks_mut(slice)
            .zip(self.weight.par_chunks_mut(slice))
            .zip(extremes.par_iter_mut())
            .enumerate()
            .map(|(k, ((tsdf, weight), ext))| {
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
                        ext.as_mut().map(|(lo, hi)| {
                            (&mut lo[row + i0..row + i1], &mut hi[row + i0..row + i1])
                        }),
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
    /// In the fine-level mode a voxel inside a thin part takes its lowest observation
    /// ([`super::fine`]).
    pub fn to_sdf_grid(&self) -> Grid<f32> {
        let thin = self.thin.as_ref();
        let data = self
            .tsdf
            .par_iter()
            .zip(self.weight.par_iter())
            .enumerate()
            .map(|(i, (&v, &w))| {
                if w > 0 {
                    let v = thin.map_or(v, |e| e.resolve(i, v));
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
#[path = "fusion_tests.rs"]
pub(super) mod tests;
