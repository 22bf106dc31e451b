//! The capture stage's input: the camera conventions ([`CameraConvention`]), the up
//! axis ([`UpAxis`]), the object's box ([`WorldBox`]), the empty-pixel and floor
//! policies, the spec every frame shares ([`CaptureSpec`], with its checks), the frames
//! ([`CaptureFrame`], [`Depth`]), the stage's error ([`CaptureError`]), and a frame
//! checked and prepared for fusion (quantised depth, the pose in the y-up OpenCV
//! world). Imports `scan` (cameras, poses, depth frames) and `conventions`.

use crate::conventions::LEVELS;
use crate::scan::{ColorCamera, ColorImage, DepthFrame, Intrinsics, Pose, ScanError};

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

pub(super) fn transpose(r: [[f32; 3]; 3]) -> [[f32; 3]; 3] {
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

    pub(super) fn map(&self, f: impl Fn([f32; 3]) -> [f32; 3]) -> Self {
        Self::from_corners(f(self.origin), f(self.max()))
    }
}

/// What depth pixels without a reading mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EmptyMode {
    /// Decided per capture ([`super::empty`]): free when every reading lies in the
    /// object's box (a segmented object), unknown when some lie outside it (a
    /// background: floor, walls, other objects, where an empty pixel is a dropout).
    #[default]
    Auto,
    /// Nothing is known along their rays.
    Unknown,
    /// Their rays are free space up to `depth_max`.
    Free,
}

impl EmptyMode {
    /// The names accepted on the wire and the command line.
    pub const NAMES: &'static str = "\"auto\", \"unknown\" or \"free\"";

    /// The policy's name (`auto`, `unknown`, `free`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Unknown => "unknown",
            Self::Free => "free",
        }
    }
}

impl std::str::FromStr for EmptyMode {
    type Err = String;

    /// Parses `auto`, `unknown` or `free`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "unknown" => Ok(Self::Unknown),
            "free" => Ok(Self::Free),
            _ => Err(format!("must be {}, got {s:?}", Self::NAMES)),
        }
    }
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
    /// Keep weakly supported observations ([`super::weak`]: tiny isolated pieces of
    /// fused surface) as seen surface instead of turning them unknown (default: false).
    pub keep_weak: bool,
    /// The camera of the frames' colour images ([`CaptureFrame::color`]), its
    /// `depth_to_color` in the poses' camera axes ([`CaptureSpec::convention`]); `None`:
    /// the depth camera itself (colour registered to depth, images of the depth size).
    pub color_camera: Option<ColorCamera>,
}

impl CaptureSpec {
    /// A spec with the defaults: depth in millimetres, no cut-off, OpenCV, +y up, no
    /// box, empty pixels decided per capture ([`EmptyMode::Auto`]), floor removed, all
    /// levels, weak observations removed.
    pub fn new(intrinsics: Intrinsics) -> Self {
        CaptureSpec {
            intrinsics,
            depth_scale: 1000.0,
            depth_max: f32::INFINITY,
            convention: CameraConvention::OpenCv,
            up: UpAxis::PosY,
            world_box: None,
            empty: EmptyMode::Auto,
            floor: FloorMode::Remove,
            levels: LEVELS.to_vec(),
            keep_weak: false,
            color_camera: None,
        }
    }

    /// The colour camera in OpenCV axes: [`CaptureSpec::color_camera`] (its extrinsics
    /// turned from the OpenGL convention, `F · T · F` with `F = diag(1, −1, −1)`), or
    /// the depth camera.
    pub fn color_camera_cv(&self) -> ColorCamera {
        match self.color_camera {
            None => ColorCamera::registered(self.intrinsics),
            Some(c) => match self.convention {
                CameraConvention::OpenCv => c,
                CameraConvention::OpenGl => {
                    let flip = Pose::from_rotation_translation(
                        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
                        [0.0; 3],
                    )
                    .expect("finite");
                    ColorCamera {
                        depth_to_color: flip.compose(&c.depth_to_color).compose(&flip),
                        ..c
                    }
                }
            },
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
        if let Some(c) = &self.color_camera {
            c.intrinsics.validate().map_err(|e| match e {
                ScanError::InvalidIntrinsics {
                    field,
                    value,
                    reason,
                } => CaptureError::spec(
                    format!("color_intrinsics.{field}"),
                    format!("{value} {reason}"),
                ),
                e => CaptureError::spec("color_intrinsics", e.to_string()),
            })?;
            c.depth_to_color
                .validate_rigid()
                .map_err(|e| CaptureError::spec("depth_to_color", e.to_string()))?;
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

/// One depth frame and its camera-to-world pose (in the spec's convention), with an
/// optional colour image of the spec's colour camera ([`CaptureSpec::color_camera`]):
/// every frame of a capture has one, or none does.
#[derive(Debug, Clone)]
pub struct CaptureFrame {
    pub depth: Depth,
    pub pose: Pose,
    pub color: Option<ColorImage>,
}

/// An error of the capture stage, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaptureError {
    /// A shared value (`field` relative to the spec, e.g. `intrinsics.fx`, `box.size`).
    #[error("{field}: {message}")]
    Spec { field: String, message: String },
    /// A value of frame `index` (`field` is `depth`, `pose` or `color`).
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
    pub(super) fn spec(field: impl Into<String>, message: impl Into<String>) -> Self {
        CaptureError::Spec {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The error of a spec with a colour camera whose frames carry no colour image.
pub(super) fn no_color_for_camera() -> CaptureError {
    CaptureError::spec(
        "color_intrinsics",
        "a colour camera (color_intrinsics, depth_to_color) is given, but no frame carries a \
         colour image",
    )
}

/// A frame prepared for fusion: quantised depth and the pose in the y-up OpenCV world,
/// and its colour image (checked against the colour camera).
pub(super) struct Prepared {
    pub(super) depth: DepthFrame,
    pub(super) pose: Pose,
    pub(super) color: Option<ColorImage>,
}

pub(super) fn prepare(
    spec: &CaptureSpec,
    index: usize,
    f: &CaptureFrame,
) -> Result<Prepared, CaptureError> {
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
    if let Some(c) = &f.color {
        let ci = spec.color_camera.map_or(spec.intrinsics, |c| c.intrinsics);
        let colour_err = |message: String| CaptureError::Frame {
            index,
            field: "color",
            message,
        };
        if (c.width, c.height) != (ci.width, ci.height) {
            return Err(colour_err(format!(
                "the image is {}×{} but the {} describe {}×{}",
                c.width,
                c.height,
                if spec.color_camera.is_some() {
                    "colour intrinsics"
                } else {
                    "intrinsics (colour registered to depth)"
                },
                ci.width,
                ci.height
            )));
        }
        c.validate().map_err(|e| colour_err(e.to_string()))?;
    }
    let pose = spec.up.pose().compose(&spec.convention.to_opencv(&f.pose));
    Ok(Prepared {
        depth,
        pose,
        color: f.color.clone(),
    })
}

/// Refuses a capture where some frames carry a colour image and others do not (the
/// error names the first frame that breaks the rule), or that names a colour camera
/// but carries no colour ([`no_color_for_camera`]).
pub(super) fn check_color_count(
    spec: &CaptureSpec,
    frames: &[CaptureFrame],
) -> Result<(), CaptureError> {
    let colored = frames.iter().filter(|f| f.color.is_some()).count();
    if colored == 0 && spec.color_camera.is_some() {
        return Err(no_color_for_camera());
    }
    if colored == 0 || colored == frames.len() {
        return Ok(());
    }
    let index = frames
        .iter()
        .position(|f| f.color.is_none())
        .expect("some frame has none");
    Err(CaptureError::Frame {
        index,
        field: "color",
        message: format!(
            "missing: {colored} of the {} frames carry a colour image; give one for every \
             frame or for none",
            frames.len()
        ),
    })
}
