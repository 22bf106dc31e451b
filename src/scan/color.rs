//! Colour fused beside a TSDF, as Open3D's colour TSDF does (`TSDFVolumeColorType::RGB8`):
//! every voxel near a surface a frame measured takes the colour that frame's colour
//! image shows at the voxel, averaged over the frames with the same weights as the
//! distances (weight 1 per frame, the running average capped at the volume's weight
//! cap, [`super::fusion::DEFAULT_MAX_WEIGHT`] unless set).
//!
//! A [`ColorVolume`] covers the box of a [`TsdfVolume`] with the same voxels. For each
//! frame, a voxel centre is projected into the depth image (nearest pixel, as the
//! fusion does); with a reading there, its projective distance `d − z` (voxel units)
//! must lie inside the truncation band (`|d − z| < truncation`) for the voxel to be
//! updated: the colour belongs to the surface the frame measured, and voxels in free
//! space or deep behind the surface keep theirs. The centre is then moved into the
//! colour camera ([`ColorCamera`]: its intrinsics and the depth-to-colour extrinsics;
//! the depth camera itself when the colour image is registered to depth) and the colour
//! image is sampled there, bilinearly (pixel centres at integer `(u, v)` from the
//! top-left, as depth). A voxel whose centre falls outside the colour image, or behind
//! the colour camera, is not updated.
//!
//! Memory is three `f32` and one `u16` per voxel (14 bytes, 29 MiB at 128³).

use rayon::prelude::*;

use super::ScanError;
use super::camera::{Intrinsics, Pose};
use super::depth::DepthFrame;
use super::fusion::TsdfVolume;
use crate::grid::Grid;

/// An 8-bit RGB image, row-major from the top-left, 3 bytes per pixel (sRGB, as cameras
/// and image files store colour).
#[derive(Debug, Clone, PartialEq)]
pub struct ColorImage {
    pub width: usize,
    pub height: usize,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

impl ColorImage {
    /// Checks that the buffer holds `width · height` pixels.
    pub fn validate(&self) -> Result<(), ScanError> {
        if self.width == 0 || self.height == 0 {
            return Err(ScanError::InvalidDepthFrame(format!(
                "the colour image is {}×{}",
                self.width, self.height
            )));
        }
        if self.rgb.len() != self.width * self.height * 3 {
            return Err(ScanError::InvalidDepthFrame(format!(
                "{} bytes of RGB, but a {}×{} image has {}",
                self.rgb.len(),
                self.width,
                self.height,
                self.width * self.height * 3
            )));
        }
        Ok(())
    }

    /// The colour at pixel coordinates `(u, v)` (pixel centres at integers), bilinear;
    /// `None` outside `[0, w − 1] × [0, h − 1]`.
    pub fn sample(&self, u: f32, v: f32) -> Option<[f32; 3]> {
        let (w, h) = (self.width, self.height);
        if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f32 && v <= (h - 1) as f32) {
            return None;
        }
        let (u0, v0) = (u.floor() as usize, v.floor() as usize);
        let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
        let (fu, fv) = (u - u0 as f32, v - v0 as f32);
        let px = |x: usize, y: usize| {
            let o = 3 * (y * w + x);
            [0, 1, 2].map(|c| f32::from(self.rgb[o + c]))
        };
        let (a, b, c, d) = (px(u0, v0), px(u1, v0), px(u0, v1), px(u1, v1));
        Some([0, 1, 2].map(|k| {
            (a[k] * (1.0 - fu) + b[k] * fu) * (1.0 - fv) + (c[k] * (1.0 - fu) + d[k] * fu) * fv
        }))
    }
}

/// The camera of the colour images: its intrinsics (the image size) and where it sits
/// relative to the depth camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorCamera {
    pub intrinsics: Intrinsics,
    /// Depth-camera coordinates → colour-camera coordinates (OpenCV axes, metres).
    pub depth_to_color: Pose,
}

impl ColorCamera {
    /// The depth camera itself (colour registered to depth, of the same size).
    pub fn registered(intrinsics: Intrinsics) -> Self {
        ColorCamera {
            intrinsics,
            depth_to_color: Pose::identity(),
        }
    }
}

/// Per-voxel colour beside a [`TsdfVolume`] (see the module docs).
#[derive(Debug, Clone)]
pub struct ColorVolume {
    origin: [f32; 3],
    dims: [usize; 3],
    voxel: [f32; 3],
    unit: f32,
    truncation: f32,
    max_weight: u16,
    rgb: Vec<[f32; 3]>,
    weight: Vec<u16>,
}

impl ColorVolume {
    /// An empty colour volume over the voxels of `tsdf` (its box, dims, distance unit,
    /// truncation and weight cap).
    pub fn matching(tsdf: &TsdfVolume) -> Self {
        let dims = tsdf.dims();
        let n = dims[0] * dims[1] * dims[2];
        ColorVolume {
            origin: tsdf.origin(),
            dims,
            voxel: tsdf.voxel_size(),
            unit: tsdf.distance_unit(),
            truncation: tsdf.truncation_voxels(),
            max_weight: tsdf.max_weight(),
            rgb: vec![[0.0; 3]; n],
            weight: vec![0; n],
        }
    }

    /// The per-voxel weights (0 = no colour).
    pub fn weights(&self) -> &[u16] {
        &self.weight
    }

    /// Fuses the colour of one frame: `depth` taken by the camera `intrinsics` at `pose`
    /// (camera-to-world), `image` by `camera`. Returns the voxels updated. Fails when
    /// the depth frame does not match its intrinsics, the image does not match the
    /// colour intrinsics, or a pose is not invertible.
    pub fn integrate(
        &mut self,
        depth: &DepthFrame,
        intrinsics: &Intrinsics,
        pose: &Pose,
        image: &ColorImage,
        camera: &ColorCamera,
    ) -> Result<usize, ScanError> {
        depth.check_matches(intrinsics)?;
        image.validate()?;
        let ci = &camera.intrinsics;
        if (image.width, image.height) != (ci.width, ci.height) {
            return Err(ScanError::InvalidDepthFrame(format!(
                "the colour image is {}×{} but the colour intrinsics describe {}×{}",
                image.width, image.height, ci.width, ci.height
            )));
        }
        let to_cam = pose.inverse()?;
        let to_color = camera.depth_to_color;
        let [nx, ny, _] = self.dims;
        let slice = nx * ny;
        let (origin, voxel, unit, trunc, max_w) = (
            self.origin,
            self.voxel,
            self.unit,
            self.truncation,
            self.max_weight,
        );
        let updated = self
            .rgb
            .par_chunks_mut(slice)
            .zip(self.weight.par_chunks_mut(slice))
            .enumerate()
            .map(|(k, (rgb, weight))| {
                let mut n = 0usize;
                let wz = origin[2] + (k as f32 + 0.5) * voxel[2];
                for j in 0..ny {
                    let wy = origin[1] + (j as f32 + 0.5) * voxel[1];
                    for i in 0..nx {
                        let wx = origin[0] + (i as f32 + 0.5) * voxel[0];
                        let p = to_cam.transform_point([wx, wy, wz]);
                        let Some((u, v)) = intrinsics.pixel_of(p) else {
                            continue;
                        };
                        let Some(d) = depth.metres(u, v) else {
                            continue;
                        };
                        if ((d - p[2]) / unit).abs() >= trunc {
                            continue;
                        }
                        let q = to_color.transform_point(p);
                        let Some((cu, cv)) = ci.project(q) else {
                            continue;
                        };
                        let Some(c) = image.sample(cu, cv) else {
                            continue;
                        };
                        let idx = j * nx + i;
                        let wt = weight[idx];
                        let f = 1.0 / (f32::from(wt) + 1.0);
                        let old = rgb[idx];
                        rgb[idx] = [0, 1, 2].map(|a| (old[a] * f32::from(wt) + c[a]) * f);
                        weight[idx] = wt.saturating_add(1).min(max_w);
                        n += 1;
                    }
                }
                n
            })
            .sum();
        Ok(updated)
    }

    /// The fused colours, `None` where no frame coloured the voxel (rounded to 8 bits).
    pub fn to_grid(&self) -> Grid<Option<[u8; 3]>> {
        let data = self
            .rgb
            .par_iter()
            .zip(self.weight.par_iter())
            .map(|(c, &w)| (w > 0).then(|| c.map(|v| v.round().clamp(0.0, 255.0) as u8)))
            .collect();
        Grid::from_vec(self.dims, data).expect("volume data matches its dims")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intr(w: usize, h: usize) -> Intrinsics {
        Intrinsics {
            width: w,
            height: h,
            fx: 60.0,
            fy: 60.0,
            cx: (w as f32 - 1.0) / 2.0,
            cy: (h as f32 - 1.0) / 2.0,
        }
    }

    /// A flat wall 1 m in front of a camera at the origin looking along +z, fused into
    /// a 32³ box around it; colour image `color(u, v)` of size `ci`.
    fn wall(
        ci: Intrinsics,
        depth_to_color: Pose,
        color: impl Fn(usize, usize) -> [u8; 3],
    ) -> (ColorVolume, TsdfVolume, usize) {
        let di = intr(80, 60);
        let depth = DepthFrame::new(80, 60, vec![1000; 80 * 60], 1000.0, 4.0).unwrap();
        let mut tsdf = TsdfVolume::new([-0.2, -0.2, 0.8], [0.4; 3], [32; 3], 3.0).unwrap();
        let pose = Pose::identity();
        tsdf.integrate(&depth, &di, &pose).unwrap();
        let mut vol = ColorVolume::matching(&tsdf);
        let mut rgb = Vec::with_capacity(ci.width * ci.height * 3);
        for v in 0..ci.height {
            for u in 0..ci.width {
                rgb.extend_from_slice(&color(u, v));
            }
        }
        let image = ColorImage {
            width: ci.width,
            height: ci.height,
            rgb,
        };
        let camera = ColorCamera {
            intrinsics: ci,
            depth_to_color,
        };
        let n = vol.integrate(&depth, &di, &pose, &image, &camera).unwrap();
        (vol, tsdf, n)
    }

    #[test]
    fn a_flat_coloured_wall_fuses_to_the_image_colour_in_the_band_only() {
        let (vol, tsdf, n) = wall(intr(80, 60), Pose::identity(), |_, _| [200, 40, 7]);
        assert!(n > 0);
        let g = vol.to_grid();
        let unit = tsdf.distance_unit();
        let mut coloured = 0;
        for k in 0..32 {
            let z = 0.8 + (k as f32 + 0.5) * 0.4 / 32.0;
            let in_band = ((1.0 - z) / unit).abs() < 3.0;
            for j in 4..28 {
                for i in 4..28 {
                    let c = *g.get(i, j, k);
                    if in_band {
                        assert_eq!(c, Some([200, 40, 7]), "({i}, {j}, {k})");
                        coloured += 1;
                    } else {
                        assert_eq!(c, None, "({i}, {j}, {k}) lies outside the band");
                    }
                }
            }
        }
        assert!(coloured >= 6 * 24 * 24, "{coloured}");
        // A second frame of another colour averages with weight 1 each.
        let (mut vol, _, _) = wall(intr(80, 60), Pose::identity(), |_, _| [100, 40, 7]);
        let di = intr(80, 60);
        let depth = DepthFrame::new(80, 60, vec![1000; 80 * 60], 1000.0, 4.0).unwrap();
        let image = ColorImage {
            width: 80,
            height: 60,
            rgb: [0u8, 40, 7].repeat(80 * 60),
        };
        vol.integrate(
            &depth,
            &di,
            &Pose::identity(),
            &image,
            &ColorCamera::registered(di),
        )
        .unwrap();
        assert_eq!(*vol.to_grid().get(16, 16, 16), Some([50, 40, 7]));
        assert_eq!(vol.weights()[(16 * 32 + 16) * 32 + 16], 2);
    }

    #[test]
    fn a_second_camera_is_sampled_through_its_intrinsics_and_extrinsics() {
        // A colour camera of twice the resolution, 5 cm to the right of the depth one:
        // red = its u / 2, green = its v / 2.
        let ci = Intrinsics {
            width: 200,
            height: 160,
            fx: 120.0,
            fy: 120.0,
            cx: 99.5,
            cy: 79.5,
        };
        // Depth → colour: a point at x in the depth camera is at x − 0.05 in the colour one.
        let ext = Pose::from_rotation_translation(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [-0.05, 0.0, 0.0],
        )
        .unwrap();
        let (vol, _, n) = wall(ci, ext, |u, v| [(u / 2) as u8, (v / 2) as u8, 9]);
        assert!(n > 0);
        let g = vol.to_grid();
        let mut checked = 0;
        for k in 0..32 {
            for j in 4..28 {
                for i in 2..30 {
                    let Some(c) = *g.get(i, j, k) else { continue };
                    let p = [
                        -0.2 + (i as f32 + 0.5) * 0.4 / 32.0 - 0.05,
                        -0.2 + (j as f32 + 0.5) * 0.4 / 32.0,
                        0.8 + (k as f32 + 0.5) * 0.4 / 32.0,
                    ];
                    let (u, v) = ci.project(p).unwrap();
                    // The image is a staircase of u / 2: within one step of the exact value.
                    assert!((f32::from(c[0]) - u / 2.0).abs() <= 1.0, "{c:?} at u = {u}");
                    assert!((f32::from(c[1]) - v / 2.0).abs() <= 1.0, "{c:?} at v = {v}");
                    assert_eq!(c[2], 9);
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
        // An image of the wrong size is refused.
        let mut small = vol.clone();
        let di = intr(80, 60);
        let depth = DepthFrame::new(80, 60, vec![1000; 80 * 60], 1000.0, 4.0).unwrap();
        let image = ColorImage {
            width: 10,
            height: 10,
            rgb: vec![0; 300],
        };
        assert!(
            small
                .integrate(
                    &depth,
                    &di,
                    &Pose::identity(),
                    &image,
                    &ColorCamera::registered(di)
                )
                .is_err()
        );
    }
}
