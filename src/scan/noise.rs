//! Optional depth-sensor noise for virtual scans (off unless asked for).
//!
//! [`NoiseModel::kinect`] imitates a structured-light Kinect v1 / PrimeSense:
//!
//! 1. **Edge dropouts**: pixels within `edge_radius` pixels of a depth discontinuity
//!    (a neighbour with no reading, or one whose depth differs by more than
//!    `edge_jump_m + edge_jump_rel · z`) lose their reading with probability
//!    `edge_dropout`.
//! 2. **Axial Gaussian noise**: `z += σ(z) · N(0, 1)` with
//!    `σ(z) = sigma_base + sigma_quad · (z − sigma_ref_depth)²` metres
//!    (Nguyen, Izadi & Lovell 2012: `0.0012 + 0.0019 (z − 0.4)²`).
//! 3. **Disparity quantisation**: the depth is snapped to the nearest depth whose
//!    disparity `fx · baseline / z` is a multiple of `disparity_step` pixels (1/8 px
//!    sub-pixel steps for a 7.5 cm baseline), so the step grows with `z²`.
//!
//! 4. **Flying pixels** (off in the presets): a pixel next to a discontinuity that kept
//!    its reading takes, with probability `flying_pixels`, a depth between its own and
//!    its farthest neighbour's (uniform), as the mixed pixels of a real sensor do.
//! 5. **Outliers** (off in the presets): any reading, with probability `outliers`, is
//!    replaced by a depth uniform in `[z/2, z)` (in front of the surface: dust,
//!    multipath, a reflection), before the axial noise.
//!
//! Afterwards the frame is quantised to `u16` as usual. The noise is deterministic
//! from a seed: each row draws from its own stream (`Rng::derive(seed, [row])`), so the
//! result does not depend on the thread count.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ScanError;
use crate::rng::Rng;

/// Parameters of the depth noise (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Constant part of the axial standard deviation (metres).
    pub sigma_base: f32,
    /// Quadratic coefficient of the axial standard deviation (1/metres).
    pub sigma_quad: f32,
    /// Depth (metres) at which the quadratic term vanishes.
    pub sigma_ref_depth: f32,
    /// Projector–camera baseline (metres) for disparity quantisation; `None` = off.
    pub disparity_baseline_m: Option<f32>,
    /// Disparity quantisation step (pixels).
    pub disparity_step: f32,
    /// Probability that a pixel near a depth discontinuity loses its reading.
    pub edge_dropout: f32,
    /// Pixels within this Chebyshev distance of a discontinuity are candidates.
    pub edge_radius: usize,
    /// Absolute part of the depth jump (metres) that counts as a discontinuity.
    pub edge_jump_m: f32,
    /// Relative part (times the depth) of the jump that counts as a discontinuity.
    pub edge_jump_rel: f32,
    /// Probability that a pixel next to a discontinuity that kept its reading takes a
    /// mixed depth between its own and its farthest neighbour's (0 in the presets).
    #[serde(default)]
    pub flying_pixels: f32,
    /// Probability that a reading is replaced by a depth uniform in `[z/2, z)` (0 in
    /// the presets).
    #[serde(default)]
    pub outliers: f32,
}

impl Default for NoiseModel {
    fn default() -> Self {
        Self::kinect()
    }
}

impl NoiseModel {
    /// Kinect-v1-like noise (see the module docs).
    pub fn kinect() -> Self {
        NoiseModel {
            sigma_base: 0.0012,
            sigma_quad: 0.0019,
            sigma_ref_depth: 0.4,
            disparity_baseline_m: Some(0.075),
            disparity_step: 0.125,
            edge_dropout: 0.5,
            edge_radius: 1,
            edge_jump_m: 0.02,
            edge_jump_rel: 0.02,
            flying_pixels: 0.0,
            outliers: 0.0,
        }
    }

    /// A phone's LiDAR depth map (ARKit scene depth, 256×192), roughly: a
    /// time-of-flight sensor, so no disparity steps; coarser axial noise than a Kinect
    /// up close (σ ≈ 7 mm at 1 m, 2.1 cm at 2.5 m); dropouts at depth edges (the low
    /// resolution's mixed pixels) more often.
    pub fn phone_lidar() -> Self {
        NoiseModel {
            sigma_base: 0.006,
            sigma_quad: 0.0035,
            sigma_ref_depth: 0.4,
            disparity_baseline_m: None,
            disparity_step: 0.125,
            edge_dropout: 0.6,
            edge_radius: 1,
            edge_jump_m: 0.03,
            edge_jump_rel: 0.03,
            flying_pixels: 0.0,
            outliers: 0.0,
        }
    }

    /// A model that changes nothing (useful as a baseline in tests).
    pub fn none() -> Self {
        NoiseModel {
            sigma_base: 0.0,
            sigma_quad: 0.0,
            sigma_ref_depth: 0.0,
            disparity_baseline_m: None,
            disparity_step: 0.125,
            edge_dropout: 0.0,
            edge_radius: 0,
            edge_jump_m: 0.02,
            edge_jump_rel: 0.02,
            flying_pixels: 0.0,
            outliers: 0.0,
        }
    }

    /// The Kinect model with a real sensor's strays: flying pixels at a quarter of the
    /// discontinuity pixels and one reading in 500 an outlier (what `eval --frames`
    /// calls noisy).
    pub fn kinect_with_strays() -> Self {
        NoiseModel {
            flying_pixels: 0.25,
            outliers: 0.002,
            ..Self::kinect()
        }
    }

    /// Axial standard deviation at depth `z` (metres).
    #[inline]
    pub fn sigma(&self, z: f32) -> f32 {
        let d = z - self.sigma_ref_depth;
        self.sigma_base + self.sigma_quad * d * d
    }

    /// Checks that all parameters are finite and in range.
    pub fn validate(&self) -> Result<(), ScanError> {
        let bad = |what: &str, v: f32| {
            Err(ScanError::InvalidOptions(format!(
                "noise model: {what}, got {v}"
            )))
        };
        if !(self.sigma_base.is_finite() && self.sigma_base >= 0.0) {
            return bad("sigma_base must be ≥ 0", self.sigma_base);
        }
        if !(self.sigma_quad.is_finite() && self.sigma_quad >= 0.0) {
            return bad("sigma_quad must be ≥ 0", self.sigma_quad);
        }
        if !self.sigma_ref_depth.is_finite() {
            return bad("sigma_ref_depth must be finite", self.sigma_ref_depth);
        }
        if let Some(b) = self.disparity_baseline_m {
            if !(b.is_finite() && b > 0.0) {
                return bad("disparity_baseline_m must be positive", b);
            }
            if !(self.disparity_step.is_finite() && self.disparity_step > 0.0) {
                return bad("disparity_step must be positive", self.disparity_step);
            }
        }
        if !(0.0..=1.0).contains(&self.edge_dropout) {
            return bad(
                "edge_dropout must be a probability in [0, 1]",
                self.edge_dropout,
            );
        }
        if !(0.0..=1.0).contains(&self.flying_pixels) {
            return bad(
                "flying_pixels must be a probability in [0, 1]",
                self.flying_pixels,
            );
        }
        if !(0.0..=1.0).contains(&self.outliers) {
            return bad("outliers must be a probability in [0, 1]", self.outliers);
        }
        if !(self.edge_jump_m.is_finite() && self.edge_jump_m >= 0.0) {
            return bad("edge_jump_m must be ≥ 0", self.edge_jump_m);
        }
        if !(self.edge_jump_rel.is_finite() && self.edge_jump_rel >= 0.0) {
            return bad("edge_jump_rel must be ≥ 0", self.edge_jump_rel);
        }
        if self.edge_radius > 16 {
            return Err(ScanError::InvalidOptions(format!(
                "noise model: edge_radius must be at most 16 pixels, got {}",
                self.edge_radius
            )));
        }
        Ok(())
    }

    /// Applies the noise in place to metric depths (row-major `width × height`; a
    /// non-finite or non-positive value is "no reading" and stays as it is, dropped
    /// pixels become `f32::NAN`). `fx` is the focal length in pixels (for disparity).
    pub fn apply(
        &self,
        depth: &mut [f32],
        width: usize,
        height: usize,
        fx: f32,
        seed: u64,
    ) -> Result<(), ScanError> {
        self.validate()?;
        if depth.len() != width * height || width == 0 {
            return Err(ScanError::InvalidDepthFrame(format!(
                "noise: {} depths for a {width}×{height} frame",
                depth.len()
            )));
        }
        if !(fx.is_finite() && fx > 0.0) {
            return Err(ScanError::InvalidOptions(format!(
                "noise: fx must be positive, got {fx}"
            )));
        }
        let valid = |z: f32| z.is_finite() && z > 0.0;

        // 1. Discontinuities on the clean depth, then dilation and dropout.
        let drop: Vec<bool> = if self.edge_dropout > 0.0 || self.flying_pixels > 0.0 {
            let src: &[f32] = depth;
            let mut edge = vec![false; width * height];
            edge.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
                for (u, e) in row.iter_mut().enumerate() {
                    let z = src[v * width + u];
                    if !valid(z) {
                        continue;
                    }
                    let jump = self.edge_jump_m + self.edge_jump_rel * z;
                    let check = |uu: usize, vv: usize| {
                        let n = src[vv * width + uu];
                        !valid(n) || (n - z).abs() > jump
                    };
                    *e = (u > 0 && check(u - 1, v))
                        || (u + 1 < width && check(u + 1, v))
                        || (v > 0 && check(u, v - 1))
                        || (v + 1 < height && check(u, v + 1));
                }
            });
            let r = self.edge_radius;
            let edge = &edge;
            let mut drop = vec![false; width * height];
            drop.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
                let mut rng = Rng::derive(seed, &[1, v as u64]);
                let (v0, v1) = (v.saturating_sub(r), (v + r).min(height - 1));
                for (u, d) in row.iter_mut().enumerate() {
                    let (u0, u1) = (u.saturating_sub(r), (u + r).min(width - 1));
                    let near =
                        (v0..=v1).any(|vv| edge[vv * width + u0..=vv * width + u1].contains(&true));
                    // Draw for every pixel so the stream does not depend on the content.
                    let p = rng.f32();
                    *d = near && p < self.edge_dropout;
                }
            });
            drop
        } else {
            Vec::new()
        };

        // 4. Flying pixels: on the clean depth, next to a discontinuity, not dropped.
        let flying: Vec<f32> = if self.flying_pixels > 0.0 {
            let src: &[f32] = depth;
            let mut fly = vec![f32::NAN; width * height];
            fly.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
                let mut rng = Rng::derive(seed, &[3, v as u64]);
                for (u, f) in row.iter_mut().enumerate() {
                    let (p, t) = (rng.f32(), rng.f32());
                    let z = src[v * width + u];
                    if !valid(z) || drop[v * width + u] || p >= self.flying_pixels {
                        continue;
                    }
                    let jump = self.edge_jump_m + self.edge_jump_rel * z;
                    let far = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                        .iter()
                        .filter_map(|&(du, dv)| {
                            let (uu, vv) = (u as i64 + du, v as i64 + dv);
                            let inside = uu >= 0 && vv >= 0;
                            let inside = inside && (uu as usize) < width && (vv as usize) < height;
                            inside.then(|| src[vv as usize * width + uu as usize])
                        })
                        .filter(|&n| valid(n) && n - z > jump)
                        .fold(f32::NAN, f32::max);
                    if far.is_finite() {
                        *f = z + t * (far - z);
                    }
                }
            });
            fly
        } else {
            Vec::new()
        };

        // 2–3. Axial noise and disparity quantisation.
        let fb = self.disparity_baseline_m.map(|b| fx * b);
        depth
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let mut rng = Rng::derive(seed, &[2, v as u64]);
                let mut strays = Rng::derive(seed, &[4, v as u64]);
                for (u, z) in row.iter_mut().enumerate() {
                    let n = rng.normal();
                    let (p, t) = match self.outliers > 0.0 {
                        true => (strays.f32(), strays.f32()),
                        false => (1.0, 0.0),
                    };
                    if !valid(*z) {
                        continue;
                    }
                    if !drop.is_empty() && drop[v * width + u] {
                        *z = f32::NAN;
                        continue;
                    }
                    if !flying.is_empty() && flying[v * width + u].is_finite() {
                        *z = flying[v * width + u];
                    }
                    if p < self.outliers {
                        *z *= 0.5 + 0.5 * t;
                    }
                    let mut d = *z + self.sigma(*z) * n;
                    if let Some(fb) = fb {
                        let disp = fb / d;
                        let q = (disp / self.disparity_step).round() * self.disparity_step;
                        d = if q > 0.0 { fb / q } else { f32::NAN };
                    }
                    *z = if valid(d) { d } else { f32::NAN };
                }
            });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_matches_kinect_formula() {
        let m = NoiseModel::kinect();
        assert!((m.sigma(0.4) - 0.0012).abs() < 1e-7);
        assert!((m.sigma(1.4) - (0.0012 + 0.0019)).abs() < 1e-7);
        assert!((m.sigma(2.4) - (0.0012 + 0.0019 * 4.0)).abs() < 1e-6);
    }

    #[test]
    fn gaussian_noise_has_the_model_spread_and_is_deterministic() {
        let model = NoiseModel {
            disparity_baseline_m: None,
            edge_dropout: 0.0,
            ..NoiseModel::kinect()
        };
        let (w, h) = (200, 100);
        let mut a = vec![2.0f32; w * h];
        model.apply(&mut a, w, h, 525.0, 7).unwrap();
        let mut b = vec![2.0f32; w * h];
        model.apply(&mut b, w, h, 525.0, 7).unwrap();
        assert_eq!(a, b);
        let mut c = vec![2.0f32; w * h];
        model.apply(&mut c, w, h, 525.0, 8).unwrap();
        assert_ne!(a, c);
        let n = a.len() as f32;
        let mean = a.iter().sum::<f32>() / n;
        let sd = (a.iter().map(|z| (z - mean) * (z - mean)).sum::<f32>() / n).sqrt();
        let want = model.sigma(2.0);
        assert!(
            (mean - 2.0).abs() < 3.0 * want / n.sqrt() + 1e-5,
            "mean {mean}"
        );
        assert!((sd / want - 1.0).abs() < 0.03, "sd {sd} vs {want}");
    }

    #[test]
    fn disparity_quantisation_snaps_to_steps() {
        let model = NoiseModel {
            disparity_baseline_m: Some(0.075),
            ..NoiseModel::none()
        };
        let fb = 525.0 * 0.075;
        let mut z: Vec<f32> = (0..100).map(|i| 1.0 + i as f32 * 0.01).collect();
        let orig = z.clone();
        model.apply(&mut z, 100, 1, 525.0, 1).unwrap();
        for (q, o) in z.iter().zip(&orig) {
            let steps = fb / q / 0.125;
            assert!((steps - steps.round()).abs() < 1e-3, "{q}");
            // Within half a step of the original.
            let step_z = o * o / fb * 0.125;
            assert!((q - o).abs() <= 0.5 * step_z * 1.05, "{q} vs {o}");
        }
        // Near 2 m the step is about z²·step/(fx·b) ≈ 1.3 cm.
        let mut z = vec![2.0f32, 2.004];
        model.apply(&mut z, 2, 1, 525.0, 1).unwrap();
        assert!((z[0] - 2.0).abs() < 0.007);
    }

    #[test]
    fn flying_pixels_lie_between_the_two_sides_and_outliers_in_front() {
        // Left half at 1 m, right half at 2 m: column 19 is the near side of the jump.
        let (w, h) = (40, 30);
        let step = |u: usize| if u < 20 { 1.0f32 } else { 2.0 };
        let mut z: Vec<f32> = (0..w * h).map(|i| step(i % w)).collect();
        let model = NoiseModel {
            flying_pixels: 1.0,
            ..NoiseModel::none()
        };
        model.apply(&mut z, w, h, 525.0, 5).unwrap();
        for v in 0..h {
            for u in 0..w {
                let d = z[v * w + u];
                match u {
                    19 => assert!((1.0..=2.0).contains(&d), "({u},{v}) = {d}"),
                    _ => assert_eq!(d, step(u), "({u},{v})"),
                }
            }
        }
        assert!((0..h).any(|v| z[v * w + 19] > 1.05), "some pixels fly");
        // Outliers: about the asked share, all in front of the surface, at least half way.
        let (w, h) = (200, 100);
        let mut z = vec![1.5f32; w * h];
        let model = NoiseModel {
            outliers: 0.05,
            ..NoiseModel::none()
        };
        model.apply(&mut z, w, h, 525.0, 6).unwrap();
        let moved: Vec<f32> = z.iter().copied().filter(|&d| d != 1.5).collect();
        let share = moved.len() as f32 / (w * h) as f32;
        assert!((0.04..0.06).contains(&share), "share {share}");
        assert!(moved.iter().all(|&d| (0.75..1.5).contains(&d)));
        let mut again = vec![1.5f32; w * h];
        model.apply(&mut again, w, h, 525.0, 6).unwrap();
        assert_eq!(z, again, "deterministic from the seed");
        assert!(
            NoiseModel {
                outliers: 1.5,
                ..NoiseModel::none()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn edge_dropouts_only_at_discontinuities() {
        // Left half at 1 m, right half at 2 m, top-left corner without reading.
        let (w, h) = (40, 30);
        let mut z = vec![0.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                z[v * w + u] = if u < 20 { 1.0 } else { 2.0 };
            }
        }
        z[0] = f32::INFINITY;
        let model = NoiseModel {
            edge_dropout: 1.0,
            edge_radius: 1,
            ..NoiseModel::none()
        };
        model.apply(&mut z, w, h, 525.0, 3).unwrap();
        // Discontinuities: columns 19 | 20 (the jump) and the corner's neighbours (1, 0),
        // (0, 1). Candidates: within Chebyshev distance 1 of those.
        let candidate =
            |u: usize, v: usize| (18..=21).contains(&u) || (u <= 2 && v <= 1) || (u <= 1 && v <= 2);
        for v in 0..h {
            for u in 0..w {
                let d = z[v * w + u];
                if (u, v) == (0, 0) {
                    assert!(d.is_infinite());
                } else if candidate(u, v) {
                    assert!(d.is_nan(), "({u},{v}) = {d}");
                } else {
                    assert_eq!(d, if u < 20 { 1.0 } else { 2.0 }, "({u},{v})");
                }
            }
        }
        // Probability ≈ edge_dropout.
        let mut z = vec![0.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                z[v * w + u] = if u < 20 { 1.0 } else { 2.0 };
            }
        }
        let model = NoiseModel {
            edge_dropout: 0.5,
            edge_radius: 0,
            ..NoiseModel::none()
        };
        model.apply(&mut z, w, h, 525.0, 4).unwrap();
        let dropped = z.iter().filter(|d| d.is_nan()).count();
        // 2 edge columns × 30 rows = 60 candidates.
        assert!((15..=45).contains(&dropped), "{dropped}");
        assert!(
            z.iter()
                .enumerate()
                .all(|(i, d)| !d.is_nan() || (19..=20).contains(&(i % w)))
        );
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let mut z = vec![1.0f32; 4];
        assert!(
            NoiseModel {
                sigma_base: -1.0,
                ..NoiseModel::kinect()
            }
            .apply(&mut z, 2, 2, 525.0, 0)
            .is_err()
        );
        assert!(
            NoiseModel {
                edge_dropout: 1.5,
                ..NoiseModel::kinect()
            }
            .validate()
            .is_err()
        );
        assert!(
            NoiseModel {
                disparity_baseline_m: Some(0.0),
                ..NoiseModel::kinect()
            }
            .validate()
            .is_err()
        );
        assert!(NoiseModel::kinect().apply(&mut z, 3, 2, 525.0, 0).is_err());
        assert!(NoiseModel::kinect().apply(&mut z, 2, 2, 0.0, 0).is_err());
        NoiseModel::kinect().validate().unwrap();
    }
}
