//! Wire-independent decoding of completion requests into typed values: TSDF bytes,
//! `.sdf` files, world boxes, depth images (16-bit PNG, raw little-endian u16 or f32
//! metres), colour images (PNG or JPEG), poses, and the hand-over of depth frames to the capture stage
//! ([`crate::capture`]), which fuses them into a [`PartialScan`]. The HTTP and gRPC front ends
//! translate their messages into these calls; every error names the field by the path
//! the caller passes in.

use std::sync::atomic::{AtomicBool, Ordering};

use base64::Engine as _;
use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};

use crate::capture::{
    CameraConvention, Capture, CaptureError, CaptureFrame, CaptureFusion, CaptureSpec, ColorCamera,
    ColorImage, Depth, FloorMode, UpAxis, WorldBox, capture,
};
use crate::conventions::{COARSE_DIM, ObjectFrame};
use crate::grid::Grid;
use crate::grid::io::{GridFileError, parse_grid};
use crate::mesh::{Mesh, MeshFormat};
use crate::pipeline::PartialScan;
use crate::scan::{Intrinsics, Pose, ScanError};
use crate::server::error::{ApiError, ErrorKind};

/// Largest depth image accepted, in pixels (`width · height`): 4096² (32 MiB decoded).
pub const MAX_FRAME_PIXELS: usize = 4096 * 4096;

/// Standard base64, padding optional.
const BASE64: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// Decodes standard base64 (padding optional); a bad string is [`ErrorKind::Malformed`].
pub fn decode_base64(s: &str, path: &str) -> Result<Vec<u8>, ApiError> {
    BASE64
        .decode(s.trim())
        .map_err(|e| ApiError::malformed(format!("not valid base64: {e}")).at(path))
}

/// Encodes bytes as standard base64 (with padding).
pub fn encode_base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Parses a mesh format name (`ply`, `obj`, `glb`, `usdz`, case-insensitive).
pub fn parse_format(s: &str) -> Result<MeshFormat, ApiError> {
    MeshFormat::from_name(s)
        .filter(|f| f.can_write())
        .ok_or_else(|| ApiError::invalid(format!("must be one of ply, obj, glb, usdz, got {s:?}")))
}

/// Encodes a mesh for the wire.
pub fn encode_mesh(format: MeshFormat, mesh: &Mesh) -> EncodedMesh {
    EncodedMesh {
        format,
        data: format.encode(mesh),
        vertices: mesh.vertex_count(),
        triangles: mesh.triangle_count(),
    }
}

/// A mesh encoded for the wire.
#[derive(Debug, Clone, PartialEq)]
pub struct EncodedMesh {
    /// Its format.
    pub format: MeshFormat,
    /// The encoded bytes.
    pub data: Vec<u8>,
    /// Vertices of the mesh.
    pub vertices: usize,
    /// Triangles of the mesh.
    pub triangles: usize,
}

/// Maps a pipeline input error to [`ErrorKind::Invalid`] under `path` (the pipeline's
/// messages already start with the field name, e.g. `dims: …`).
pub fn pipeline_error(e: crate::pipeline::PipelineError, path: &str) -> ApiError {
    let e: ApiError = e.into();
    if e.kind == ErrorKind::Invalid {
        e.under(path)
    } else {
        e
    }
}

/// A partial scan from a checked grid and an optional world frame.
pub fn partial_scan(
    grid: Grid<f32>,
    frame: Option<ObjectFrame>,
    path: &str,
) -> Result<PartialScan, ApiError> {
    PartialScan::new(grid, frame).map_err(|e| pipeline_error(e.into(), path))
}

fn checked_voxels(dims: &[usize], path: &str) -> Result<[usize; 3], ApiError> {
    let d: [usize; 3] = dims.try_into().map_err(|_| {
        ApiError::invalid(format!("must have 3 values [X, Y, Z], got {}", dims.len()))
            .at(&format!("{path}.dims"))
    })?;
    let c = COARSE_DIM;
    if d != [c, c, c] {
        return Err(
            ApiError::invalid(format!("the TSDF must be {c}×{c}×{c}, got {d:?}"))
                .at(&format!("{path}.dims")),
        );
    }
    Ok(d)
}

/// A TSDF from little-endian f32 bytes, x fastest. The dims must be 32³ (a wrong
/// byte count is [`ErrorKind::Malformed`], like a truncated file).
pub fn tsdf_from_le_bytes(
    dims: &[usize],
    bytes: &[u8],
    path: &str,
    data_field: &str,
) -> Result<Grid<f32>, ApiError> {
    let d = checked_voxels(dims, path)?;
    let n = d[0] * d[1] * d[2];
    if bytes.len() != 4 * n {
        return Err(ApiError::malformed(format!(
            "{} bytes, but {d:?} voxels of little-endian f32 need {}",
            bytes.len(),
            4 * n
        ))
        .at(&format!("{path}.{data_field}")));
    }
    let data: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Grid::from_vec(d, data).map_err(|e| ApiError::internal(e.to_string()))
}

/// A TSDF from a list of values, x fastest (a wrong count is [`ErrorKind::Invalid`]).
pub fn tsdf_from_values(
    dims: &[usize],
    values: Vec<f32>,
    path: &str,
    data_field: &str,
) -> Result<Grid<f32>, ApiError> {
    let d = checked_voxels(dims, path)?;
    let n = d[0] * d[1] * d[2];
    if values.len() != n {
        return Err(
            ApiError::invalid(format!("{} values, but {d:?} needs {n}", values.len()))
                .at(&format!("{path}.{data_field}")),
        );
    }
    Grid::from_vec(d, values).map_err(|e| ApiError::internal(e.to_string()))
}

/// Parses the bytes of a `.sdf` file. A short, truncated or oversized file or bad
/// dims is [`ErrorKind::Malformed`]; a NaN voxel is [`ErrorKind::Invalid`].
pub fn parse_sdf_file(bytes: &[u8], path: &str) -> Result<Grid<f32>, ApiError> {
    parse_grid(bytes).map_err(|e| {
        let kind = match e {
            GridFileError::NaN { .. } => ErrorKind::Invalid,
            _ => ErrorKind::Malformed,
        };
        ApiError::new(kind, format!("not a valid .sdf file: {e}")).at(path)
    })
}

/// The world frame of a client's box (`origin`, `size`, 3 values each): the grid cube
/// is the cube of the largest side, centred on the box.
pub fn frame_from_box(origin: &[f32], size: &[f32], path: &str) -> Result<ObjectFrame, ApiError> {
    let three = |v: &[f32], field: &str| -> Result<[f32; 3], ApiError> {
        v.try_into().map_err(|_| {
            ApiError::invalid(format!("must have 3 values, got {}", v.len()))
                .at(&format!("{path}.{field}"))
        })
    };
    let o = three(origin, "origin")?;
    let s = three(size, "size")?;
    if o.iter().any(|v| !v.is_finite()) {
        return Err(
            ApiError::invalid(format!("must be finite, got {o:?}")).at(&format!("{path}.origin"))
        );
    }
    if s.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(ApiError::invalid(format!(
            "every side must be positive and finite, got {s:?}"
        ))
        .at(&format!("{path}.size")));
    }
    ObjectFrame::from_grid_box(o, s).ok_or_else(|| {
        ApiError::invalid(format!("origin {o:?} and size {s:?} do not describe a box")).at(path)
    })
}

/// What empty depth pixels mean (the capture stage's [`EmptyMode`]).
pub use crate::capture::EmptyMode;

/// Parses `auto`, `unknown` or `free`.
pub fn parse_empty_mode(s: &str) -> Result<EmptyMode, ApiError> {
    s.parse().map_err(ApiError::invalid)
}

/// Parses a camera convention (`opencv`, `opengl`, `arkit`).
pub fn parse_convention(s: &str) -> Result<CameraConvention, ApiError> {
    CameraConvention::parse(s).map_err(ApiError::invalid)
}

/// Parses a floor policy (`remove`, `keep`).
pub fn parse_floor(s: &str) -> Result<FloorMode, ApiError> {
    s.parse().map_err(ApiError::invalid)
}

/// Parses an up vector (3 values along one world axis, see [`UpAxis`]).
pub fn parse_up(v: &[f32], path: &str) -> Result<UpAxis, ApiError> {
    let a: [f32; 3] = v
        .try_into()
        .map_err(|_| ApiError::invalid(format!("must have 3 values, got {}", v.len())).at(path))?;
    UpAxis::from_vector(a).map_err(|e| ApiError::invalid(e).at(path))
}

/// What all depth frames of one request share, checked.
#[derive(Debug, Clone)]
pub struct FramesSpec {
    /// The camera intrinsics (the frames' size).
    pub intrinsics: Intrinsics,
    /// Raw units per metre.
    pub depth_scale: f32,
    /// Cut-off in metres (`f32::INFINITY` for none).
    pub depth_max: f32,
    /// The object's box in the client's world, when the client named it.
    pub world_box: Option<WorldBox>,
    /// What empty pixels mean.
    pub empty: EmptyMode,
    /// The poses' camera axes (OpenCV unless set).
    pub convention: CameraConvention,
    /// The world's up axis (+y unless set).
    pub up: UpAxis,
    /// The floor policy (remove unless set).
    pub floor: FloorMode,
    /// The colour images' camera when it is not the depth camera
    /// ([`FramesSpec::set_color_camera`]).
    pub color_camera: Option<ColorCamera>,
    /// Path of these fields in errors (e.g. `frames`, `frames.header`).
    pub path: String,
}

impl FramesSpec {
    /// Checks the shared values. `depth_scale` defaults to 1000 and `depth_max` to no
    /// cut-off (a value of 0 from protobuf counts as absent). `path` is the prefix of
    /// the fields in errors (e.g. `frames`). The convention, up axis and floor policy
    /// start at their defaults; set the fields after.
    pub fn new(
        intrinsics: Intrinsics,
        depth_scale: Option<f32>,
        depth_max: Option<f32>,
        world_box: Option<(&[f32], &[f32])>,
        empty: EmptyMode,
        path: &str,
    ) -> Result<Self, ApiError> {
        intrinsics.validate().map_err(|e| match e {
            ScanError::InvalidIntrinsics {
                field,
                value,
                reason,
            } => ApiError::invalid(format!("{value} {reason}"))
                .at(&format!("{path}.intrinsics.{field}")),
            e => ApiError::invalid(e.to_string()).at(&format!("{path}.intrinsics")),
        })?;
        let pixels = intrinsics.pixel_count();
        if pixels > MAX_FRAME_PIXELS {
            return Err(ApiError::invalid(format!(
                "{}×{} = {pixels} pixels, more than the limit of {MAX_FRAME_PIXELS}",
                intrinsics.width, intrinsics.height
            ))
            .at(&format!("{path}.intrinsics")));
        }
        let depth_scale = depth_scale.unwrap_or(1000.0);
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(ApiError::invalid(format!(
                "must be positive and finite (raw units per metre), got {depth_scale}"
            ))
            .at(&format!("{path}.depth_scale")));
        }
        let depth_max = depth_max.unwrap_or(f32::INFINITY);
        // NaN is refused too.
        if depth_max.is_nan() || depth_max <= 0.0 {
            return Err(
                ApiError::invalid(format!("must be positive (metres), got {depth_max}"))
                    .at(&format!("{path}.depth_max")),
            );
        }
        let world_box = match world_box {
            Some((o, s)) => {
                let bpath = format!("{path}.box");
                frame_from_box(o, s, &bpath)?;
                let three = |v: &[f32]| [v[0], v[1], v[2]];
                Some(WorldBox {
                    origin: three(o),
                    size: three(s),
                })
            }
            None => None,
        };
        Ok(FramesSpec {
            intrinsics,
            depth_scale,
            depth_max,
            world_box,
            empty,
            convention: CameraConvention::OpenCv,
            up: UpAxis::PosY,
            floor: FloorMode::Remove,
            color_camera: None,
            path: path.to_string(),
        })
    }

    /// Sets the colour camera from the wire's `color_intrinsics` (the depth camera's
    /// when absent) and `depth_to_color` (16 values row-major, rigid; the identity when
    /// absent); with neither, colour is registered to depth. Errors name the field.
    pub fn set_color_camera(
        &mut self,
        intrinsics: Option<Intrinsics>,
        depth_to_color: Option<&[f32]>,
    ) -> Result<(), ApiError> {
        if intrinsics.is_none() && depth_to_color.is_none() {
            self.color_camera = None;
            return Ok(());
        }
        let path = &self.path;
        let intrinsics = match intrinsics {
            Some(i) => {
                let ipath = format!("{path}.color_intrinsics");
                i.validate().map_err(|e| match e {
                    ScanError::InvalidIntrinsics {
                        field,
                        value,
                        reason,
                    } => ApiError::invalid(format!("{value} {reason}"))
                        .at(&format!("{ipath}.{field}")),
                    e => ApiError::invalid(e.to_string()).at(&ipath),
                })?;
                if i.pixel_count() > MAX_FRAME_PIXELS {
                    return Err(ApiError::invalid(format!(
                        "{}×{} = {} pixels, more than the limit of {MAX_FRAME_PIXELS}",
                        i.width,
                        i.height,
                        i.pixel_count()
                    ))
                    .at(&ipath));
                }
                i
            }
            None => self.intrinsics,
        };
        let depth_to_color = match depth_to_color {
            Some(m) => decode_transform(m, &format!("{path}.depth_to_color"))?,
            None => Pose::identity(),
        };
        self.color_camera = Some(ColorCamera {
            intrinsics,
            depth_to_color,
        });
        Ok(())
    }

    /// The size colour images must have: the colour camera's, else the depth frames'.
    pub fn color_size(&self) -> (usize, usize) {
        let i = self.color_camera.map_or(self.intrinsics, |c| c.intrinsics);
        (i.width, i.height)
    }

    /// The capture stage's spec (all levels fused).
    pub fn capture_spec(&self) -> CaptureSpec {
        CaptureSpec {
            depth_scale: self.depth_scale,
            depth_max: self.depth_max,
            convention: self.convention,
            up: self.up,
            world_box: self.world_box,
            empty: self.empty,
            floor: self.floor,
            color_camera: self.color_camera,
            ..CaptureSpec::new(self.intrinsics)
        }
    }
}

/// The encoded depth of one frame.
#[derive(Debug, Clone)]
pub enum DepthImage {
    /// A 16-bit grayscale PNG.
    Png(Vec<u8>),
    /// `width · height` little-endian u16, row-major.
    U16Le(Vec<u8>),
    /// `width · height` little-endian f32 metres, row-major (ARKit's depth maps).
    F32Le(Vec<u8>),
}

impl DepthImage {
    /// Bytes of the encoded image.
    pub fn len(&self) -> usize {
        match self {
            DepthImage::Png(b) | DepthImage::U16Le(b) | DepthImage::F32Le(b) => b.len(),
        }
    }

    /// Whether the encoded image has no bytes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One frame as it arrived: its depth, its pose, its colour image when it has one, and
/// where it sits in the request.
#[derive(Debug, Clone)]
pub struct RawFrame {
    /// The depth image.
    pub image: DepthImage,
    /// Camera-to-world, row-major (16 values expected).
    pub pose: Vec<f32>,
    /// Path of the frame in errors (e.g. `frames.frames[3]`).
    pub path: String,
    /// Name of the depth field in errors (e.g. `depth_png_base64`).
    pub depth_field: &'static str,
    /// The encoded colour image (PNG or JPEG).
    pub color: Option<Vec<u8>>,
    /// Name of the colour field in errors (`color_base64`, `color`).
    pub color_field: &'static str,
}

/// Decodes a depth image of the spec's size. Undecodable PNG data is
/// [`ErrorKind::Malformed`]; a wrong size, bit depth, colour type or a negative float
/// depth is [`ErrorKind::Invalid`]. Float depths that are 0, NaN or infinite mean no
/// reading.
pub fn decode_depth(spec: &FramesSpec, image: &DepthImage, path: &str) -> Result<Depth, ApiError> {
    let (w, h) = (spec.intrinsics.width, spec.intrinsics.height);
    let n = w * h;
    let depth = match image {
        DepthImage::U16Le(bytes) => {
            if bytes.len() != 2 * n {
                return Err(ApiError::invalid(format!(
                    "{} bytes, but a {w}×{h} frame of u16 needs {}",
                    bytes.len(),
                    2 * n
                ))
                .at(path));
            }
            Depth::Raw(
                bytes
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            )
        }
        DepthImage::Png(bytes) => Depth::Raw(decode_png16(bytes, w, h).map_err(|e| e.at(path))?),
        DepthImage::F32Le(bytes) => {
            if bytes.len() != 4 * n {
                return Err(ApiError::invalid(format!(
                    "{} bytes, but a {w}×{h} frame of f32 needs {}",
                    bytes.len(),
                    4 * n
                ))
                .at(path));
            }
            let m: Vec<f32> = bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            if let Some(i) = m.iter().position(|z| *z < 0.0 && z.is_finite()) {
                return Err(ApiError::invalid(format!(
                    "pixel ({}, {}) is {} m; depths must be ≥ 0 metres (0, NaN or ∞ = no \
                     reading), little-endian",
                    i % w,
                    i / w,
                    m[i]
                ))
                .at(path));
            }
            Depth::Metres(m)
        }
    };
    Ok(depth)
}

fn decode_png16(bytes: &[u8], w: usize, h: usize) -> Result<Vec<u16>, ApiError> {
    use crate::capture::disk::{Png16Error, decode_png16};
    decode_png16(bytes, w, h).map_err(|e| match e {
        Png16Error::Malformed(m) => ApiError::malformed(m),
        Png16Error::Invalid(m) => ApiError::invalid(m),
    })
}

/// Decodes a colour image (PNG or JPEG) of `w`×`h` pixels: undecodable data is
/// [`ErrorKind::Malformed`], a wrong size [`ErrorKind::Invalid`], both at `path`.
pub fn decode_color(bytes: &[u8], w: usize, h: usize, path: &str) -> Result<ColorImage, ApiError> {
    use crate::capture::color::{ColorImageError, decode_color_image};
    decode_color_image(bytes, w, h).map_err(|e| match e {
        ColorImageError::Malformed(m) => ApiError::malformed(m).at(path),
        ColorImageError::Invalid(m) => ApiError::invalid(m).at(path),
    })
}

/// Checks a row-major 4×4 camera-to-world pose: 16 finite values, last row `0 0 0 1`,
/// a proper rotation (rigid). Errors are [`ErrorKind::Invalid`] at `path`.
pub fn decode_pose(values: &[f32], path: &str) -> Result<Pose, ApiError> {
    decode_matrix(values, "camera-to-world matrix", path)
}

/// Checks a row-major 4×4 rigid transform (the depth-to-colour extrinsics).
pub fn decode_transform(values: &[f32], path: &str) -> Result<Pose, ApiError> {
    decode_matrix(values, "rigid transform", path)
}

fn decode_matrix(values: &[f32], what: &str, path: &str) -> Result<Pose, ApiError> {
    let m: [f32; 16] = values.try_into().map_err(|_| {
        ApiError::invalid(format!(
            "must have 16 values (a row-major 4×4 {what}), got {}",
            values.len()
        ))
        .at(path)
    })?;
    let pose = Pose::from_row_major(m).map_err(|e| ApiError::invalid(e.to_string()).at(path))?;
    pose.validate_rigid()
        .map_err(|e| ApiError::invalid(e.to_string()).at(path))?;
    Ok(pose)
}

/// Decodes one frame for the capture stage; errors name its fields.
pub fn decode_frame(spec: &FramesSpec, frame: &RawFrame) -> Result<CaptureFrame, ApiError> {
    let depth = decode_depth(
        spec,
        &frame.image,
        &format!("{}.{}", frame.path, frame.depth_field),
    )?;
    let pose = decode_pose(&frame.pose, &format!("{}.pose", frame.path))?;
    let color = match &frame.color {
        Some(bytes) => {
            let (w, h) = spec.color_size();
            let path = format!("{}.{}", frame.path, frame.color_field);
            Some(decode_color(bytes, w, h, &path)?)
        }
        None => None,
    };
    Ok(CaptureFrame { depth, pose, color })
}

/// Maps a capture-stage error to the wire: spec fields under `spec.path`, frame fields
/// under the frame's path, whole-list errors at `list_path`.
pub fn capture_error(
    e: CaptureError,
    spec: &FramesSpec,
    frames: &[RawFrame],
    list_path: &str,
) -> ApiError {
    match e {
        CaptureError::Spec { field, message } => {
            ApiError::invalid(message).at(&format!("{}.{field}", spec.path))
        }
        CaptureError::Frame {
            index,
            field,
            message,
        } => {
            let (path, depth_field, color_field) = frames
                .get(index)
                .map(|f| (f.path.clone(), f.depth_field, f.color_field))
                .unwrap_or_else(|| (format!("{list_path}[{index}]"), "depth", "color"));
            let field = match field {
                "depth" => depth_field,
                "color" => color_field,
                f => f,
            };
            ApiError::invalid(message).at(&format!("{path}.{field}"))
        }
        CaptureError::Frames(message) => ApiError::invalid(message).at(list_path),
        CaptureError::Cancelled => ApiError::new(
            ErrorKind::Timeout,
            "the request ran out of time while fusing depth frames",
        ),
    }
}

/// Refuses a request that carries more than `max_frames` depth frames (the error is
/// at `path`: the list's field path, or the first frame too many of a stream).
pub fn check_frame_count(count: usize, max_frames: usize, path: &str) -> Result<(), ApiError> {
    if count > max_frames {
        return Err(ApiError::invalid(format!(
            "{count} frames, but the server takes at most {max_frames} per request"
        ))
        .at(path));
    }
    Ok(())
}

/// Incremental fusion of depth frames into a box the client named (the gRPC stream);
/// frames are added one at a time and not kept (see [`CaptureFusion`]).
#[derive(Debug)]
pub struct Fusion {
    inner: CaptureFusion,
    spec: FramesSpec,
    max_frames: usize,
}

impl Fusion {
    /// An empty fusion over the spec's box (which must be named), taking at most
    /// `max_frames`.
    pub fn new(spec: FramesSpec, max_frames: usize) -> Result<Self, ApiError> {
        let inner = CaptureFusion::new(spec.capture_spec())
            .map_err(|e| capture_error(e, &spec, &[], "frames"))?;
        Ok(Fusion {
            inner,
            spec,
            max_frames,
        })
    }

    /// Frames fused so far.
    pub fn frames(&self) -> usize {
        self.inner.frames()
    }

    /// Decodes and fuses one frame; errors name its fields under `frame.path`.
    pub fn add(&mut self, frame: &RawFrame) -> Result<(), ApiError> {
        check_frame_count(self.frames() + 1, self.max_frames, &frame.path)?;
        let f = decode_frame(&self.spec, frame)?;
        self.inner
            .add(&f)
            .map_err(|e| match e {
                CaptureError::Frame { field, message, .. } => CaptureError::Frame {
                    index: 0,
                    field,
                    message,
                },
                e => e,
            })
            .map_err(|e| capture_error(e, &self.spec, std::slice::from_ref(frame), "frames"))
    }

    /// The fused scan. Fails when no frame was added.
    pub fn finish(self) -> Result<Capture, ApiError> {
        self.inner
            .finish()
            .map_err(|e| capture_error(e, &self.spec, &[], "frames"))
    }
}

fn cancelled(cancel: &AtomicBool) -> Result<(), ApiError> {
    if cancel.load(Ordering::Relaxed) {
        Err(ApiError::new(
            ErrorKind::Timeout,
            "the request ran out of time while fusing depth frames",
        ))
    } else {
        Ok(())
    }
}

/// Decodes the frames of one request and runs the capture stage on them (floor,
/// box estimation when the spec names none, fusion at every level). Stops with
/// [`ErrorKind::Timeout`] once `cancel` is set.
pub fn fuse_frames(
    spec: FramesSpec,
    frames: &[RawFrame],
    max_frames: usize,
    path: &str,
    cancel: &AtomicBool,
) -> Result<Capture, ApiError> {
    if frames.is_empty() {
        return Err(ApiError::invalid("at least one depth frame is needed").at(path));
    }
    check_frame_count(frames.len(), max_frames, path)?;
    let decoded = frames
        .iter()
        .map(|f| {
            cancelled(cancel)?;
            decode_frame(&spec, f)
        })
        .collect::<Result<Vec<_>, _>>()?;
    capture(&spec.capture_spec(), &decoded, Some(cancel))
        .map_err(|e| capture_error(e, &spec, frames, path))
}

#[cfg(test)]
mod tests;
