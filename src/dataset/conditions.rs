//! The record of a dataset made by the service's capture stage (`shapecomplete-train
//! dataset --capture-mix`): the mix its capture conditions were drawn from
//! ([`CaptureMix`], in [`super::Manifest::capture`]) and the conditions of every scan
//! ([`ScanConditions`], in [`super::ShapeEntry::conditions`]). Only the record: the
//! generator that draws and renders them is `capture_sim`.

use serde::{Deserialize, Serialize};

/// The camera a capture was rendered with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraKind {
    /// 640×480, f = 525 px (Kinect, Open3D / Redwood captures).
    Kinect640,
    /// 256×192, f = 212 px (a phone's LiDAR depth map, ARKit).
    Phone256,
}

/// The sensor noise of a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseKind {
    /// Exact depth.
    None,
    /// Kinect v1: axial noise growing with z², disparity steps, edge dropouts.
    Kinect,
    /// A phone's LiDAR: coarser axial noise, no disparity steps, wider edge dropouts.
    PhoneLidar,
}

/// Which box the capture was sent with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoxKind {
    /// The object's own grid box (its bounds with the 3-voxel margin, as a cube).
    Given,
    /// A larger box around it, shifted: a client's rough box.
    Loose,
    /// None: the capture stage estimates it.
    Estimated,
}

/// The empty-pixel policy a capture was sent with (the capture stage's `EmptyMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EmptyKind {
    Auto,
    Unknown,
    Free,
}

/// The mix the conditions of a capture-stage dataset are drawn from, each scan on its
/// own (weights need not sum to 1; they are normalised).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaptureMix {
    /// Views per capture, uniform in `[lo, hi]`.
    pub views: [usize; 2],
    /// Probability that the object stands on a floor (removed by the floor stage).
    pub floor: f32,
    /// Probability that the object is turned about +y by a uniform random yaw.
    pub random_heading: f32,
    /// The object cube's side in metres, uniform in `[lo, hi]`.
    pub object_size_m: [f32; 2],
    /// A loose box: the object's cube scaled by a factor uniform in `[lo, hi]`, its
    /// centre shifted by up to this share of the cube's side per axis.
    pub loose_scale: [f32; 2],
    pub loose_shift: f32,
    pub cameras: Vec<(CameraKind, f32)>,
    pub noise: Vec<(NoiseKind, f32)>,
    pub boxes: Vec<(BoxKind, f32)>,
    pub empty_pixels: Vec<(EmptyKind, f32)>,
    /// The levels the capture stage fused (the 32³ TSDF is the same whatever finer
    /// levels are fused with it; only 32 is stored).
    pub levels: Vec<usize>,
}

impl CaptureMix {
    /// Checks the ranges and weights; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let [v0, v1] = self.views;
        if v0 == 0 || v0 > v1 {
            return Err(format!(
                "capture.views: must be 1 ≤ lo ≤ hi, got {:?}",
                self.views
            ));
        }
        for (name, p) in [
            ("floor", self.floor),
            ("random_heading", self.random_heading),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("capture.{name}: must be a probability, got {p}"));
            }
        }
        for (name, [lo, hi]) in [
            ("object_size_m", self.object_size_m),
            ("loose_scale", self.loose_scale),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
                return Err(format!(
                    "capture.{name}: must be 0 < lo ≤ hi, got [{lo}, {hi}]"
                ));
            }
        }
        if !(0.0..=0.5).contains(&self.loose_shift) {
            return Err(format!(
                "capture.loose_shift: must be in [0, 0.5], got {}",
                self.loose_shift
            ));
        }
        let weights = |name: &str, w: &mut dyn Iterator<Item = f32>| {
            let w: Vec<f32> = w.collect();
            if w.is_empty() || w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(format!("capture.{name}: weights must be finite and ≥ 0"));
            }
            if w.iter().sum::<f32>() <= 0.0 {
                return Err(format!("capture.{name}: no positive weight"));
            }
            Ok(())
        };
        weights("cameras", &mut self.cameras.iter().map(|c| c.1))?;
        weights("noise", &mut self.noise.iter().map(|c| c.1))?;
        weights("boxes", &mut self.boxes.iter().map(|c| c.1))?;
        weights("empty_pixels", &mut self.empty_pixels.iter().map(|c| c.1))?;
        if self.levels.first() != Some(&32) {
            return Err(format!(
                "capture.levels: must start with 32, got {:?}",
                self.levels
            ));
        }
        Ok(())
    }
}

/// How one scan of a capture-stage dataset was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanConditions {
    /// Depth frames fused.
    pub views: usize,
    pub camera: CameraKind,
    pub noise: NoiseKind,
    /// The object stood on a floor.
    pub floor: bool,
    /// Whether the capture stage found (and removed) a floor.
    pub floor_removed: bool,
    pub boxed: BoxKind,
    /// The policy sent, and the one the capture stage applied (`unknown` or `free`).
    pub empty_pixels: EmptyKind,
    pub empty_applied: EmptyKind,
    /// The object's turn about +y (degrees; 0 at the canonical heading).
    pub yaw_degrees: f32,
    /// The object cube's side (metres).
    pub object_size_m: f32,
    /// Draws before this one that the capture stage refused (e.g. too few readings to
    /// estimate a box); each redraw comes from its own stream.
    pub redraws: u32,
}
