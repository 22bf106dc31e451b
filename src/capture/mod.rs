//! The capture stage: depth frames in, a [`PartialScan`] out (fused at 32³, 64³ and
//! 128³ in one box), with what the stage estimated and removed on the way.
//!
//! Input ([`CaptureSpec`] + [`CaptureFrame`]s): pinhole intrinsics, depth as raw `u16`
//! with a `depth_scale` or as `f32` metres (ARKit's format), a camera-to-world pose per
//! frame in one of two [`CameraConvention`]s, which world axis is up ([`UpAxis`]), the
//! object's box or none, and the floor policy ([`FloorMode`]). No wire types: the
//! server decodes its messages into these values, the CLI and `eval` can build them
//! directly.
//!
//! What the stage does, in order:
//!
//! 1. **Conventions.** An OpenGL/ARKit pose (camera x right, y up, looking along −z) is
//!    turned into the OpenCV one (x right, y down, looking along +z) by flipping the
//!    camera's y and z axes: `pose_cv = pose_gl · diag(1, −1, −1, 1)`. Images are read
//!    the same way in both conventions (row 0 at the top, pixel centres at integer
//!    `(u, v)` from the top-left, depth = positive distance along the viewing axis),
//!    which is also how ARKit's `cameraIntrinsics` and depth maps are laid out (scale
//!    the intrinsics to the depth map's resolution, e.g. 256×192).
//! 2. **Up.** The world is rotated so that `up` becomes +y, the axis the networks and
//!    the object frame take as up. `up` must be one of the six axis directions, so the
//!    rotation is a signed permutation of the axes and an axis-aligned box stays an
//!    axis-aligned box, exactly (see [`UpAxis`]). The returned scan's frame lives in the
//!    rotated world; [`Capture::to_client_world`] turns meshes back.
//! 3. **Floor** ([`floor`]): the support plane under the object, perpendicular to `up`,
//!    is found on the back-projected points and its points (and any below it) are
//!    dropped; their rays are carved as observed free space instead (the camera saw
//!    through that space down to the floor, and nothing of the object lies below it).
//! 4. **Box** ([`cluster`]): without a client box, the box is estimated from the
//!    points above the floor: the connected cluster nearest the centre of the views,
//!    fitted into the object frame with the usual 3-voxel margin. A client's box is
//!    used as given (floor points inside it are still dropped: the box says where the
//!    object is, the floor is not part of it; `FloorMode::Keep` turns that off).
//! 5. **Fusion** at every level of [`crate::conventions::LEVELS`] in the same cube
//!    (truncation 3 voxels of each level), attached to the scan with
//!    [`PartialScan::with_observation`].
//!
//! Everything that was estimated or removed is in the [`Capture`] output, so a client
//! can be told (`floor_removed`, `estimated_box` on the wire).
//!
//! A scan that arrives as a ready TSDF gets the same floor policy from [`tsdf_floor`]
//! ([`remove_scan_floor`]): the floor's sheet is found in the grid and its voxels become
//! free or unknown before the pipeline sees them.

pub mod cluster;
pub mod disk;
pub mod floor;
#[cfg(test)]
mod tests;
pub mod tsdf_floor;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::conventions::{LEVELS, ObjectFrame, TRUNCATION};
use crate::mesh::Mesh;
use crate::observation::PartialScan;
use crate::scan::fusion::EmptyPixels;
use crate::scan::{DepthFrame, Intrinsics, Pose, ScanError, TsdfVolume};

pub use floor::{FloorPlane, detect_floor};
pub use tsdf_floor::{TsdfFloor, TsdfFloorRemoval, detect_tsdf_floor, remove_scan_floor};

/// Points per frame sampled for the floor and box estimation.
pub const SAMPLES_PER_FRAME: usize = 40_000;

/// Raw units per metre used when `f32` depth is quantised for fusion (0.1 mm); lower
/// for frames whose farthest reading would not fit a `u16` at that scale.
pub const FLOAT_DEPTH_SCALE: f32 = 10_000.0;

/// How a frame's camera axes are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraConvention {
    /// x right, y down, z forward (the viewing direction): OpenCV, Open3D, Kinect.
    #[default]
    OpenCv,
    /// x right, y up, looking along −z: OpenGL, ARKit, RealityKit, SceneKit.
    OpenGl,
}

impl CameraConvention {
    /// The names accepted on the wire.
    pub const NAMES: &'static str = "\"opencv\", \"opengl\" or \"arkit\"";

    /// Parses `opencv`, `opengl` or `arkit` (an alias of `opengl`), case-insensitive.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "opencv" => Ok(Self::OpenCv),
            "opengl" | "arkit" => Ok(Self::OpenGl),
            _ => Err(format!("must be {}, got {s:?}", Self::NAMES)),
        }
    }

    /// The pose in the OpenCV convention.
    pub fn to_opencv(self, pose: &Pose) -> Pose {
        match self {
            Self::OpenCv => *pose,
            Self::OpenGl => {
                let flip = Pose::from_rotation_translation(
                    [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
                    [0.0; 3],
                )
                .expect("finite");
                pose.compose(&flip)
            }
        }
    }
}

/// Which world axis points up: one of the six axis directions.
///
/// Accepting only axes keeps a client's axis-aligned box axis-aligned after the
/// rotation (an arbitrary up vector would turn it into a rotated box, which the grid
/// cannot represent without altering it). Gravity-aligned worlds (ARKit: +y; robotics
/// and CAD: +z) are covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    PosX,
    NegX,
    #[default]
    PosY,
    NegY,
    PosZ,
    NegZ,
}

impl UpAxis {
    /// The axis a vector points along: it must be finite, non-zero and within about
    /// 0.5° of one of ±x, ±y, ±z (any length).
    pub fn from_vector(v: [f32; 3]) -> Result<Self, String> {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return Err(format!("must be a non-zero, finite vector, got {v:?}"));
        }
        let a = (0..3)
            .max_by(|&i, &j| v[i].abs().total_cmp(&v[j].abs()))
            .expect("3 axes");
        if v[a].abs() / n < 0.99996 {
            return Err(format!(
                "must point along a world axis (±x, ±y or ±z, e.g. [0, 0, 1]), got {v:?}"
            ));
        }
        Ok(match (a, v[a] > 0.0) {
            (0, true) => Self::PosX,
            (0, false) => Self::NegX,
            (1, true) => Self::PosY,
            (1, false) => Self::NegY,
            (2, true) => Self::PosZ,
            _ => Self::NegZ,
        })
    }

    /// The unit vector.
    pub fn vector(self) -> [f32; 3] {
        match self {
            Self::PosX => [1.0, 0.0, 0.0],
            Self::NegX => [-1.0, 0.0, 0.0],
            Self::PosY => [0.0, 1.0, 0.0],
            Self::NegY => [0.0, -1.0, 0.0],
            Self::PosZ => [0.0, 0.0, 1.0],
            Self::NegZ => [0.0, 0.0, -1.0],
        }
    }

    /// The rotation (rows) from the client's world to the y-up world: a proper
    /// rotation taking [`UpAxis::vector`] to +y (the identity for +y).
    pub fn rotation(self) -> [[f32; 3]; 3] {
        match self {
            Self::PosY => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            Self::NegY => [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
            Self::PosZ => [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
            Self::NegZ => [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            Self::PosX => [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            Self::NegX => [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// Client world → y-up world.
    pub fn to_y_up(self, p: [f32; 3]) -> [f32; 3] {
        mul(self.rotation(), p)
    }

    /// y-up world → client world.
    pub fn from_y_up(self, p: [f32; 3]) -> [f32; 3] {
        mul(transpose(self.rotation()), p)
    }

    fn pose(self) -> Pose {
        Pose::from_rotation_translation(self.rotation(), [0.0; 3]).expect("finite")
    }
}

fn mul(r: [[f32; 3]; 3], p: [f32; 3]) -> [f32; 3] {
    [
        r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2],
        r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2],
        r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2],
    ]
}

fn transpose(r: [[f32; 3]; 3]) -> [[f32; 3]; 3] {
    [
        [r[0][0], r[1][0], r[2][0]],
        [r[0][1], r[1][1], r[2][1]],
        [r[0][2], r[1][2], r[2][2]],
    ]
}

/// An axis-aligned box: minimum corner and side lengths (world units = metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBox {
    pub origin: [f32; 3],
    pub size: [f32; 3],
}

impl WorldBox {
    /// The box spanned by two corners (in any order per axis).
    pub fn from_corners(a: [f32; 3], b: [f32; 3]) -> Self {
        let lo = [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])];
        let hi = [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])];
        WorldBox {
            origin: lo,
            size: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        }
    }

    /// The maximum corner.
    pub fn max(&self) -> [f32; 3] {
        [
            self.origin[0] + self.size[0],
            self.origin[1] + self.size[1],
            self.origin[2] + self.size[2],
        ]
    }

    fn map(&self, f: impl Fn([f32; 3]) -> [f32; 3]) -> Self {
        Self::from_corners(f(self.origin), f(self.max()))
    }
}

/// What depth pixels without a reading mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EmptyMode {
    /// Nothing is known along their rays.
    #[default]
    Unknown,
    /// Their rays are free space up to `depth_max`.
    Free,
}

/// What to do about a floor (support plane) in view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FloorMode {
    /// Detect it; when found, drop its points (and those below it) and carve their rays
    /// (depth frames), or free its voxels ([`tsdf_floor`], a ready TSDF).
    #[default]
    Remove,
    /// Fuse every reading (use every voxel) as it is.
    Keep,
}

impl FloorMode {
    /// The policy's name (`remove`, `keep`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Remove => "remove",
            Self::Keep => "keep",
        }
    }
}

impl std::str::FromStr for FloorMode {
    type Err = String;

    /// Parses `remove` or `keep`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "remove" => Ok(Self::Remove),
            "keep" => Ok(Self::Keep),
            _ => Err(format!("must be \"remove\" or \"keep\", got {s:?}")),
        }
    }
}

/// What every frame of one capture shares.
#[derive(Debug, Clone)]
pub struct CaptureSpec {
    /// The camera (the frames' size).
    pub intrinsics: Intrinsics,
    /// Raw `u16` units per metre (ignored for `f32` frames).
    pub depth_scale: f32,
    /// Readings beyond this depth (metres) are ignored (`f32::INFINITY`: none).
    pub depth_max: f32,
    /// The poses' camera axes.
    pub convention: CameraConvention,
    /// Which world axis is up.
    pub up: UpAxis,
    /// The object's box in the client's world; estimated when `None`.
    pub world_box: Option<WorldBox>,
    /// What pixels without a reading mean.
    pub empty: EmptyMode,
    /// The floor policy.
    pub floor: FloorMode,
    /// Levels fused, ascending, from [`LEVELS`] and starting with 32 (default: all).
    pub levels: Vec<usize>,
}

impl CaptureSpec {
    /// A spec with the defaults: depth in millimetres, no cut-off, OpenCV, +y up, no
    /// box, empty pixels unknown, floor removed, all levels.
    pub fn new(intrinsics: Intrinsics) -> Self {
        CaptureSpec {
            intrinsics,
            depth_scale: 1000.0,
            depth_max: f32::INFINITY,
            convention: CameraConvention::OpenCv,
            up: UpAxis::PosY,
            world_box: None,
            empty: EmptyMode::Unknown,
            floor: FloorMode::Remove,
            levels: LEVELS.to_vec(),
        }
    }

    /// Checks the shared values; errors name the field ([`CaptureError::Spec`]).
    pub fn validate(&self) -> Result<(), CaptureError> {
        self.intrinsics.validate().map_err(|e| match e {
            ScanError::InvalidIntrinsics {
                field,
                value,
                reason,
            } => CaptureError::spec(format!("intrinsics.{field}"), format!("{value} {reason}")),
            e => CaptureError::spec("intrinsics", e.to_string()),
        })?;
        if !(self.depth_scale.is_finite() && self.depth_scale > 0.0) {
            return Err(CaptureError::spec(
                "depth_scale",
                format!(
                    "must be positive and finite (raw units per metre), got {}",
                    self.depth_scale
                ),
            ));
        }
        if self.depth_max.is_nan() || self.depth_max <= 0.0 {
            return Err(CaptureError::spec(
                "depth_max",
                format!("must be positive (metres), got {}", self.depth_max),
            ));
        }
        if let Some(b) = &self.world_box {
            if b.origin.iter().any(|v| !v.is_finite()) {
                return Err(CaptureError::spec(
                    "box.origin",
                    format!("must be finite, got {:?}", b.origin),
                ));
            }
            if b.size.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(CaptureError::spec(
                    "box.size",
                    format!("every side must be positive and finite, got {:?}", b.size),
                ));
            }
        }
        let ok = self.levels.first() == Some(&LEVELS[0])
            && self.levels.windows(2).all(|w| w[0] < w[1])
            && self.levels.iter().all(|l| LEVELS.contains(l));
        if !ok {
            return Err(CaptureError::spec(
                "levels",
                format!(
                    "must be ascending levels of {LEVELS:?} starting with 32, got {:?}",
                    self.levels
                ),
            ));
        }
        Ok(())
    }
}

/// The depth of one frame, row-major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub enum Depth {
    /// Raw values (`raw / depth_scale` metres; 0 = no reading).
    Raw(Vec<u16>),
    /// Metres (0, negative, NaN or ∞ = no reading).
    Metres(Vec<f32>),
}

impl Depth {
    fn len(&self) -> usize {
        match self {
            Depth::Raw(v) => v.len(),
            Depth::Metres(v) => v.len(),
        }
    }
}

/// One depth frame and its camera-to-world pose (in the spec's convention).
#[derive(Debug, Clone)]
pub struct CaptureFrame {
    pub depth: Depth,
    pub pose: Pose,
}

/// An error of the capture stage, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaptureError {
    /// A shared value (`field` relative to the spec, e.g. `intrinsics.fx`, `box.size`).
    #[error("{field}: {message}")]
    Spec { field: String, message: String },
    /// A value of frame `index` (`field` is `depth` or `pose`).
    #[error("frame {index}: {field}: {message}")]
    Frame {
        index: usize,
        field: &'static str,
        message: String,
    },
    /// The frames as a whole (none, too few readings to estimate the box…).
    #[error("{0}")]
    Frames(String),
    /// The cancel flag was set.
    #[error("cancelled")]
    Cancelled,
}

impl CaptureError {
    fn spec(field: impl Into<String>, message: impl Into<String>) -> Self {
        CaptureError::Spec {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// What floor removal did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorReport {
    /// The plane in the client's world: `normal · p + offset = 0`, `normal` = up.
    pub normal: [f32; 3],
    pub offset: f32,
    /// Height of the floor along `up` (`up · p` on the plane).
    pub height: f32,
    /// Points within this distance above the plane counted as floor (metres).
    pub tolerance: f32,
    /// Readings dropped over all frames (on the floor or below it; 0 for a TSDF).
    pub removed_points: usize,
    /// TSDF voxels changed (a TSDF's floor, [`tsdf_floor`]; 0 for depth frames, whose
    /// floor readings are dropped before fusion).
    pub changed_voxels: usize,
}

/// Wall times of a capture (milliseconds).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CaptureTimings {
    /// Sampling points, floor detection and box estimation.
    pub estimate: f64,
    /// Per level fused: (level, total ms over all frames).
    pub fuse: Vec<(usize, f64)>,
    /// The whole stage.
    pub total: f64,
}

/// The output of the capture stage.
#[derive(Debug, Clone)]
pub struct Capture {
    /// The scan (32³ TSDF + finer observations), its frame in the y-up world.
    pub scan: PartialScan,
    /// Frames fused.
    pub frames: usize,
    /// Observed voxels at 32³.
    pub known_voxels: usize,
    /// The floor, when one was found and removed.
    pub floor: Option<FloorReport>,
    /// The box estimated from the points (client's world; the object's observed
    /// bounds, before the 3-voxel margin), `None` when the client gave one.
    pub estimated_box: Option<WorldBox>,
    /// The up axis the world was rotated by.
    pub up: UpAxis,
    /// Timings.
    pub timings: CaptureTimings,
}

impl Capture {
    /// Moves a mesh from the scan's (y-up) world back into the client's world.
    pub fn to_client_world(&self, mesh: &mut Mesh) {
        mesh_to_client_world(self.up, mesh);
    }
}

/// Moves a mesh from the y-up world of a capture back into the client's world (a no-op
/// for +y; normals are rotated along).
pub fn mesh_to_client_world(up: UpAxis, mesh: &mut Mesh) {
    if up == UpAxis::PosY {
        return;
    }
    for p in &mut mesh.positions {
        *p = up.from_y_up(*p);
    }
    for n in &mut mesh.normals {
        *n = up.from_y_up(*n);
    }
}

/// A frame prepared for fusion: quantised depth and the pose in the y-up OpenCV world.
struct Prepared {
    depth: DepthFrame,
    pose: Pose,
}

fn check_cancel(cancel: Option<&AtomicBool>) -> Result<(), CaptureError> {
    match cancel {
        Some(c) if c.load(Ordering::Relaxed) => Err(CaptureError::Cancelled),
        _ => Ok(()),
    }
}

fn prepare(spec: &CaptureSpec, index: usize, f: &CaptureFrame) -> Result<Prepared, CaptureError> {
    let (w, h) = (spec.intrinsics.width, spec.intrinsics.height);
    let n = w * h;
    if f.depth.len() != n {
        return Err(CaptureError::Frame {
            index,
            field: "depth",
            message: format!(
                "{} values, but the intrinsics describe {w}×{h} = {n} pixels",
                f.depth.len()
            ),
        });
    }
    f.pose.validate_rigid().map_err(|e| CaptureError::Frame {
        index,
        field: "pose",
        message: e.to_string(),
    })?;
    let depth = match &f.depth {
        Depth::Raw(v) => DepthFrame::new(w, h, v.clone(), spec.depth_scale, spec.depth_max),
        Depth::Metres(m) => {
            let far = m
                .iter()
                .filter(|z| z.is_finite() && **z > 0.0 && **z <= spec.depth_max)
                .fold(0.0f32, |a, &z| a.max(z));
            let scale = if far * FLOAT_DEPTH_SCALE <= u16::MAX as f32 - 1.0 {
                FLOAT_DEPTH_SCALE
            } else {
                (u16::MAX as f32 - 1.0) / far
            };
            DepthFrame::from_metres(w, h, m, scale, spec.depth_max)
        }
    }
    .map_err(|e| CaptureError::Frame {
        index,
        field: "depth",
        message: e.to_string(),
    })?;
    let pose = spec.up.pose().compose(&spec.convention.to_opencv(&f.pose));
    Ok(Prepared { depth, pose })
}

/// The back-projected readings of a frame on a regular pixel lattice (about
/// [`SAMPLES_PER_FRAME`] of them), in the y-up world.
fn sample_points(intr: &Intrinsics, f: &Prepared) -> Vec<[f32; 3]> {
    let n = intr.pixel_count();
    let stride = sample_stride(n);
    let mut out = Vec::with_capacity(n / (stride * stride) + 1);
    for v in (0..intr.height).step_by(stride) {
        for u in (0..intr.width).step_by(stride) {
            if let Some(z) = f.depth.metres(u, v) {
                out.push(
                    f.pose
                        .transform_point(intr.unproject(u as f32, v as f32, z)),
                );
            }
        }
    }
    out
}

fn sample_stride(pixels: usize) -> usize {
    ((pixels as f64 / SAMPLES_PER_FRAME as f64).sqrt().ceil() as usize).max(1)
}

/// Typical spacing of neighbouring sample points (metres): the pixel footprint at the
/// median depth times the sampling stride.
fn sample_spacing(intr: &Intrinsics, frames: &[Prepared], points: &[[f32; 3]]) -> f32 {
    // Median camera distance of the samples (from the nearest camera centre is close
    // enough for a scale estimate: use the first frame's).
    let eyes: Vec<[f32; 3]> = frames.iter().map(|f| f.pose.translation()).collect();
    let mut d: Vec<f32> = points
        .iter()
        .step_by((points.len() / 2000).max(1))
        .map(|p| {
            eyes.iter()
                .map(|e| {
                    let q = [p[0] - e[0], p[1] - e[1], p[2] - e[2]];
                    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()
                })
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    if d.is_empty() {
        return 0.01;
    }
    let mid = d.len() / 2;
    let med = *d.select_nth_unstable_by(mid, f32::total_cmp).1;
    let f = 0.5 * (intr.fx + intr.fy);
    sample_stride(intr.pixel_count()) as f32 * med / f
}

/// The point nearest to every camera's optical axis (least squares), pulled slightly
/// towards the points the central pixels see, so that parallel axes (one view) still
/// give a point at the observed depth.
fn views_centre(intr: &Intrinsics, frames: &[Prepared]) -> Option<[f32; 3]> {
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    let mut mean = [0.0f64; 3];
    let mut m = 0usize;
    let (cu, cv) = (intr.cx.round() as i64, intr.cy.round() as i64);
    let r = (intr.width.min(intr.height) / 10).max(1) as i64;
    for f in frames {
        let e = f.pose.translation();
        let d = f.pose.forward();
        for i in 0..3 {
            for j in 0..3 {
                let proj = if i == j { 1.0 } else { 0.0 } - d[i] as f64 * d[j] as f64;
                a[i][j] += proj;
                b[i] += proj * e[j] as f64;
            }
        }
        // Median depth of the central readings.
        let mut zs = Vec::new();
        for v in (cv - r).max(0)..(cv + r).min(intr.height as i64) {
            for u in (cu - r).max(0)..(cu + r).min(intr.width as i64) {
                if let Some(z) = f.depth.metres(u as usize, v as usize) {
                    zs.push(z);
                }
            }
        }
        if !zs.is_empty() {
            let mid = zs.len() / 2;
            let z = *zs.select_nth_unstable_by(mid, f32::total_cmp).1;
            for i in 0..3 {
                mean[i] += (e[i] + d[i] * z) as f64;
            }
            m += 1;
        }
    }
    if m == 0 {
        return None;
    }
    let eps = 0.05 * frames.len() as f64;
    for i in 0..3 {
        mean[i] /= m as f64;
        a[i][i] += eps;
        b[i] += eps * mean[i];
    }
    let x = solve3(a, b)?;
    Some([x[0] as f32, x[1] as f32, x[2] as f32])
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !(d.abs() > 1e-12) {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}

/// Incremental fusion of prepared frames into the volumes of every level.
struct Volumes {
    levels: Vec<(usize, TsdfVolume)>,
    fuse_ms: Vec<f64>,
}

impl Volumes {
    fn new(frame: &ObjectFrame, levels: &[usize]) -> Result<Self, CaptureError> {
        let (corner, side) = frame.world_cube();
        let levels = levels
            .iter()
            .map(|&l| {
                TsdfVolume::new(corner, [side; 3], [l; 3], TRUNCATION)
                    .map(|v| (l, v))
                    .map_err(|e| CaptureError::spec("box", e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let fuse_ms = vec![0.0; levels.len()];
        Ok(Volumes { levels, fuse_ms })
    }

    fn integrate(
        &mut self,
        spec: &CaptureSpec,
        index: usize,
        f: &Prepared,
        floor: Option<&FloorPlane>,
    ) -> Result<usize, CaptureError> {
        let intr = &spec.intrinsics;
        let (frame, mask, removed) = match floor {
            Some(pl) => {
                let (frame, mask, removed) = drop_floor(intr, f, pl, spec.empty);
                (std::borrow::Cow::Owned(frame), Some(mask), removed)
            }
            None => (std::borrow::Cow::Borrowed(&f.depth), None, 0),
        };
        let empty = match (&mask, spec.empty) {
            (Some(m), _) => EmptyPixels::FreeWhere(m),
            (None, EmptyMode::Unknown) => EmptyPixels::Unknown,
            (None, EmptyMode::Free) => EmptyPixels::Free,
        };
        for (slot, (_, vol)) in self.levels.iter_mut().enumerate() {
            let t0 = Instant::now();
            vol.integrate_with(&frame, intr, &f.pose, empty)
                .map_err(|e| CaptureError::Frame {
                    index,
                    field: "depth",
                    message: e.to_string(),
                })?;
            self.fuse_ms[slot] += t0.elapsed().as_secs_f64() * 1e3;
        }
        Ok(removed)
    }

    fn finish(self, frame: ObjectFrame) -> Result<(PartialScan, Vec<(usize, f64)>), CaptureError> {
        let mut it = self.levels.into_iter();
        let (_, coarse) = it.next().expect("32 is always fused");
        let internal = |e: crate::observation::ObservationError| CaptureError::Frames(e.to_string());
        let mut scan = PartialScan::new(coarse.to_sdf_grid(), Some(frame)).map_err(internal)?;
        let mut times = vec![(LEVELS[0], self.fuse_ms[0])];
        for (slot, (l, vol)) in it.enumerate() {
            scan = scan.with_observation(vol.to_sdf_grid()).map_err(internal)?;
            times.push((l, self.fuse_ms[slot + 1]));
        }
        Ok((scan, times))
    }
}

/// The frame with its floor readings (and those below the floor) removed, the mask of
/// pixels to carve as free (those, plus empty pixels when empty pixels are free), and
/// how many readings were removed.
fn drop_floor(
    intr: &Intrinsics,
    f: &Prepared,
    plane: &FloorPlane,
    empty: EmptyMode,
) -> (DepthFrame, Vec<bool>, usize) {
    let mut frame = f.depth.clone();
    let w = intr.width;
    let limit = plane.height + plane.tolerance;
    let mut mask = vec![false; frame.depth.len()];
    let src = &f.depth;
    let removed: usize = frame
        .depth
        .par_chunks_mut(w)
        .zip(mask.par_chunks_mut(w))
        .enumerate()
        .map(|(v, (row, mrow))| {
            let mut n = 0;
            for u in 0..w {
                match src.metres(u, v) {
                    Some(z) => {
                        let p = f
                            .pose
                            .transform_point(intr.unproject(u as f32, v as f32, z));
                        if p[1] <= limit {
                            row[u] = 0;
                            mrow[u] = true;
                            n += 1;
                        }
                    }
                    None => mrow[u] = empty == EmptyMode::Free,
                }
            }
            n
        })
        .sum();
    (frame, mask, removed)
}

/// Runs the capture stage on a list of frames (see the module docs). `cancel`, when
/// set, stops it between frames with [`CaptureError::Cancelled`].
pub fn capture(
    spec: &CaptureSpec,
    frames: &[CaptureFrame],
    cancel: Option<&AtomicBool>,
) -> Result<Capture, CaptureError> {
    let t_all = Instant::now();
    spec.validate()?;
    if frames.is_empty() {
        return Err(CaptureError::Frames(
            "at least one depth frame is needed".into(),
        ));
    }
    let prepared = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            check_cancel(cancel)?;
            prepare(spec, i, f)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let intr = &spec.intrinsics;
    let t0 = Instant::now();
    let client_box = spec.world_box.map(|b| b.map(|p| spec.up.to_y_up(p)));
    let needs_points = spec.floor == FloorMode::Remove || client_box.is_none();
    let points: Vec<[f32; 3]> = if needs_points {
        prepared
            .par_iter()
            .map(|f| sample_points(intr, f))
            .flatten()
            .collect()
    } else {
        Vec::new()
    };
    check_cancel(cancel)?;
    let eyes: Vec<[f32; 3]> = prepared.iter().map(|f| f.pose.translation()).collect();
    let spacing = sample_spacing(intr, &prepared, &points);
    let floor = match spec.floor {
        FloorMode::Remove => detect_floor(&points, &eyes, client_box.as_ref(), spacing),
        FloorMode::Keep => None,
    };
    let (frame, estimated) = match client_box {
        Some(b) => (
            ObjectFrame::from_grid_box(b.origin, b.size)
                .ok_or_else(|| CaptureError::spec("box", "does not describe a box"))?,
            None,
        ),
        None => {
            let above: Vec<[f32; 3]> = match &floor {
                Some(pl) => points
                    .iter()
                    .copied()
                    .filter(|p| p[1] > pl.height + pl.tolerance)
                    .collect(),
                None => points.clone(),
            };
            if above.len() < 16 {
                return Err(CaptureError::Frames(format!(
                    "the frames have {} depth readings{}, too few to estimate the box \
                     from; name it in box",
                    above.len(),
                    if floor.is_some() {
                        " above the floor"
                    } else {
                        ""
                    }
                )));
            }
            let centre = views_centre(intr, &prepared).unwrap_or_else(|| mean(&above));
            let (mut lo, hi) = cluster::object_bounds(&above, centre, spacing);
            if let Some(pl) = &floor {
                // The object stands on the floor: its bottom is the plane, not the
                // lowest point kept above the removal tolerance.
                if lo[1] - pl.height < 3.0 * pl.tolerance + 2.0 * spacing {
                    lo[1] = pl.height;
                }
            }
            let frame = ObjectFrame::fit_box(lo, hi).ok_or_else(|| {
                CaptureError::Frames(format!(
                    "the observed points span a degenerate box {lo:?}..{hi:?}; name it in box"
                ))
            })?;
            let b = WorldBox::from_corners(lo, hi).map(|p| spec.up.from_y_up(p));
            (frame, Some(b))
        }
    };
    let estimate_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut volumes = Volumes::new(&frame, &spec.levels)?;
    let mut removed = 0;
    for (i, f) in prepared.iter().enumerate() {
        check_cancel(cancel)?;
        removed += volumes.integrate(spec, i, f, floor.as_ref())?;
    }
    let (scan, fuse) = volumes.finish(frame)?;
    let known_voxels = scan.known_voxels();
    Ok(Capture {
        scan,
        frames: frames.len(),
        known_voxels,
        floor: floor.map(|pl| pl.report(spec.up, removed)),
        estimated_box: estimated,
        up: spec.up,
        timings: CaptureTimings {
            estimate: estimate_ms,
            fuse,
            total: t_all.elapsed().as_secs_f64() * 1e3,
        },
    })
}

fn mean(points: &[[f32; 3]]) -> [f32; 3] {
    let mut s = [0.0f64; 3];
    for p in points {
        for a in 0..3 {
            s[a] += p[a] as f64;
        }
    }
    let n = points.len().max(1) as f64;
    [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
}

/// Frame-by-frame capture into a box the client named (the gRPC stream): frames are
/// fused as they arrive and not kept. The floor, with [`FloorMode::Remove`], is
/// detected on the first frame that shows one (restricted to the box's surroundings)
/// and removed from that frame on; frames fused before it keep their floor readings.
pub struct CaptureFusion {
    spec: CaptureSpec,
    frame: ObjectFrame,
    client_box: WorldBox,
    volumes: Volumes,
    floor: Option<FloorPlane>,
    removed: usize,
    frames: usize,
    millis: f64,
}

impl std::fmt::Debug for CaptureFusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CaptureFusion")
            .field("frames", &self.frames)
            .field("floor", &self.floor)
            .finish_non_exhaustive()
    }
}

impl CaptureFusion {
    /// An empty fusion. The spec must name the box.
    pub fn new(spec: CaptureSpec) -> Result<Self, CaptureError> {
        spec.validate()?;
        let b = spec
            .world_box
            .ok_or_else(|| CaptureError::spec("box", "required for frame-by-frame fusion"))?;
        let client_box = b.map(|p| spec.up.to_y_up(p));
        let frame = ObjectFrame::from_grid_box(client_box.origin, client_box.size)
            .ok_or_else(|| CaptureError::spec("box", "does not describe a box"))?;
        let volumes = Volumes::new(&frame, &spec.levels)?;
        Ok(CaptureFusion {
            spec,
            frame,
            client_box,
            volumes,
            floor: None,
            removed: 0,
            frames: 0,
            millis: 0.0,
        })
    }

    /// Frames fused so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Fuses one frame (errors carry the index it would have).
    pub fn add(&mut self, f: &CaptureFrame) -> Result<(), CaptureError> {
        let t0 = Instant::now();
        let p = prepare(&self.spec, self.frames, f)?;
        if self.spec.floor == FloorMode::Remove && self.floor.is_none() {
            let pts = sample_points(&self.spec.intrinsics, &p);
            let spacing = sample_spacing(&self.spec.intrinsics, std::slice::from_ref(&p), &pts);
            self.floor = detect_floor(
                &pts,
                &[p.pose.translation()],
                Some(&self.client_box),
                spacing,
            );
        }
        self.removed += self
            .volumes
            .integrate(&self.spec, self.frames, &p, self.floor.as_ref())?;
        self.frames += 1;
        self.millis += t0.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// The capture. Fails when no frame was added.
    pub fn finish(self) -> Result<Capture, CaptureError> {
        if self.frames == 0 {
            return Err(CaptureError::Frames(
                "at least one depth frame is needed".into(),
            ));
        }
        let t0 = Instant::now();
        let (scan, fuse) = self.volumes.finish(self.frame)?;
        let known_voxels = scan.known_voxels();
        Ok(Capture {
            scan,
            frames: self.frames,
            known_voxels,
            floor: self.floor.map(|pl| pl.report(self.spec.up, self.removed)),
            estimated_box: None,
            up: self.spec.up,
            timings: CaptureTimings {
                estimate: 0.0,
                fuse,
                total: self.millis + t0.elapsed().as_secs_f64() * 1e3,
            },
        })
    }
}
