//! 16-bit depth frames in the common RGB-D layout.
//!
//! A frame is `width × height` unsigned 16-bit depths, row-major (pixel `(u, v)` =
//! column `u`, row `v` is `depth[v · width + u]`, row 0 at the top). A raw value `d`
//! means `d / depth_scale` metres of camera-space depth (`z`, see
//! [`super::camera`]); `depth_scale = 1000` is millimetres. A raw 0 is "no reading",
//! and so is any depth beyond `depth_max` metres.

use serde::{Deserialize, Serialize};

use super::ScanError;
use super::camera::Intrinsics;

/// A depth image (see the module docs for the layout and units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthFrame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Raw depths, row-major, `width · height` values; 0 = no reading.
    pub depth: Vec<u16>,
    /// Raw units per metre (1000 = millimetres).
    pub depth_scale: f32,
    /// Readings beyond this depth (metres) are ignored; `f32::INFINITY` keeps all.
    pub depth_max: f32,
}

impl DepthFrame {
    /// Wraps raw depths, validating them (see [`DepthFrame::validate`]).
    pub fn new(
        width: usize,
        height: usize,
        depth: Vec<u16>,
        depth_scale: f32,
        depth_max: f32,
    ) -> Result<Self, ScanError> {
        let f = DepthFrame {
            width,
            height,
            depth,
            depth_scale,
            depth_max,
        };
        f.validate()?;
        Ok(f)
    }

    /// Quantises metric depths (row-major, `width · height`) to a frame: each depth is
    /// rounded to the nearest raw unit. Depths that are not finite, not positive,
    /// beyond `depth_max`, or too large for a `u16` at this scale become 0 (no
    /// reading), as do depths that round to 0.
    pub fn from_metres(
        width: usize,
        height: usize,
        metres: &[f32],
        depth_scale: f32,
        depth_max: f32,
    ) -> Result<Self, ScanError> {
        let depth = metres
            .iter()
            .map(|&z| quantise(z, depth_scale, depth_max))
            .collect();
        Self::new(width, height, depth, depth_scale, depth_max)
    }

    /// Checks the size (`depth.len() == width · height`, both non-zero), the scale
    /// (positive, finite) and the cut-off (positive, not NaN).
    pub fn validate(&self) -> Result<(), ScanError> {
        if self.width == 0 || self.height == 0 {
            return Err(ScanError::InvalidDepthFrame(format!(
                "frame size {}×{} is empty",
                self.width, self.height
            )));
        }
        let n = self.width.checked_mul(self.height).ok_or_else(|| {
            ScanError::InvalidDepthFrame(format!(
                "frame size {}×{} overflows",
                self.width, self.height
            ))
        })?;
        if self.depth.len() != n {
            return Err(ScanError::InvalidDepthFrame(format!(
                "frame is {}×{} = {n} pixels but has {} depth values",
                self.width,
                self.height,
                self.depth.len()
            )));
        }
        if !(self.depth_scale.is_finite() && self.depth_scale > 0.0) {
            return Err(ScanError::InvalidDepthFrame(format!(
                "depth_scale must be positive and finite, got {}",
                self.depth_scale
            )));
        }
        if !(self.depth_max > 0.0) {
            return Err(ScanError::InvalidDepthFrame(format!(
                "depth_max must be positive, got {}",
                self.depth_max
            )));
        }
        Ok(())
    }

    /// Checks that the frame is valid and has the size the intrinsics describe.
    pub fn check_matches(&self, intrinsics: &Intrinsics) -> Result<(), ScanError> {
        self.validate()?;
        if self.width != intrinsics.width || self.height != intrinsics.height {
            return Err(ScanError::InvalidDepthFrame(format!(
                "frame is {}×{} but the intrinsics describe {}×{}",
                self.width, self.height, intrinsics.width, intrinsics.height
            )));
        }
        Ok(())
    }

    /// Depth in metres at column `u`, row `v`; `None` for no reading (raw 0), a depth
    /// beyond `depth_max`, or a pixel outside the frame.
    #[inline]
    pub fn metres(&self, u: usize, v: usize) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let raw = *self.depth.get(v * self.width + u)?;
        if raw == 0 {
            return None;
        }
        let z = raw as f32 / self.depth_scale;
        (z <= self.depth_max).then_some(z)
    }

    /// All depths in metres (row-major), `None` where there is no reading.
    pub fn to_metres(&self) -> Vec<Option<f32>> {
        (0..self.depth.len())
            .map(|i| self.metres(i % self.width, i / self.width))
            .collect()
    }

    /// Number of pixels with a reading.
    pub fn valid_pixels(&self) -> usize {
        let max_raw = max_valid_raw(self.depth_scale, self.depth_max);
        self.depth
            .iter()
            .filter(|&&r| r != 0 && r <= max_raw)
            .count()
    }
}

/// The largest raw depth that is a reading, i.e. with `raw / depth_scale ≤ depth_max`
/// exactly as [`DepthFrame::metres`] decides (0 when none is). Raw values `1..=max`
/// are readings.
pub(crate) fn max_valid_raw(depth_scale: f32, depth_max: f32) -> u16 {
    let ok = |r: u32| r as f32 / depth_scale <= depth_max;
    let guess = (depth_max as f64 * depth_scale as f64)
        .floor()
        .clamp(0.0, u16::MAX as f64) as u32;
    let mut r = guess.saturating_sub(2);
    while r < u16::MAX as u32 && ok(r + 1) {
        r += 1;
    }
    while r > 0 && !ok(r) {
        r -= 1;
    }
    r as u16
}

/// Metres → raw value (0 for no reading), see [`DepthFrame::from_metres`].
#[inline]
pub(crate) fn quantise(z: f32, depth_scale: f32, depth_max: f32) -> u16 {
    if !(z.is_finite() && z > 0.0 && z <= depth_max) {
        return 0;
    }
    let r = (z * depth_scale).round();
    if r >= 1.0 && r <= u16::MAX as f32 {
        r as u16
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_reads_scale_and_cutoff() {
        let f = DepthFrame::new(3, 2, vec![0, 1000, 1500, 4000, 4001, 65535], 1000.0, 4.0).unwrap();
        assert_eq!(f.metres(0, 0), None);
        assert_eq!(f.metres(1, 0), Some(1.0));
        assert_eq!(f.metres(2, 0), Some(1.5));
        assert_eq!(f.metres(0, 1), Some(4.0));
        assert_eq!(f.metres(1, 1), None); // beyond depth_max
        assert_eq!(f.metres(2, 1), None);
        assert_eq!(f.metres(3, 0), None); // outside
        assert_eq!(f.metres(0, 2), None);
        assert_eq!(f.valid_pixels(), 3);
        assert_eq!(f.to_metres()[2], Some(1.5));
        // Other scales: 5000 units per metre (TUM RGB-D).
        let f = DepthFrame::new(1, 1, vec![5000], 5000.0, f32::INFINITY).unwrap();
        assert_eq!(f.metres(0, 0), Some(1.0));
    }

    #[test]
    fn from_metres_quantises() {
        let z = [0.0, 1.2344, 1.2346, -1.0, f32::NAN, 3.0, 70.0, 0.0004];
        let f = DepthFrame::from_metres(4, 2, &z, 1000.0, 80.0).unwrap();
        assert_eq!(f.depth, vec![0, 1234, 1235, 0, 0, 3000, 0, 0]);
        let f = DepthFrame::from_metres(4, 2, &z, 1000.0, 2.0).unwrap();
        assert_eq!(f.depth[5], 0);
    }

    #[test]
    fn validation_errors() {
        let e = DepthFrame::new(3, 2, vec![0; 5], 1000.0, 4.0).unwrap_err();
        assert!(e.to_string().contains("6 pixels but has 5"), "{e}");
        assert!(DepthFrame::new(0, 2, vec![], 1000.0, 4.0).is_err());
        let e = DepthFrame::new(1, 1, vec![0], 0.0, 4.0).unwrap_err();
        assert!(e.to_string().contains("depth_scale"), "{e}");
        assert!(DepthFrame::new(1, 1, vec![0], f32::NAN, 4.0).is_err());
        assert!(DepthFrame::new(1, 1, vec![0], 1000.0, 0.0).is_err());
        assert!(DepthFrame::new(1, 1, vec![0], 1000.0, f32::NAN).is_err());
        let f = DepthFrame::new(2, 2, vec![0; 4], 1000.0, 4.0).unwrap();
        let e = f.check_matches(&Intrinsics::kinect()).unwrap_err();
        assert!(e.to_string().contains("640×480"), "{e}");
    }
}
