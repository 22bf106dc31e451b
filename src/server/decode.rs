//! Wire-independent decoding of completion requests into typed values: TSDF bytes,
//! `.sdf` files, world boxes, depth images (16-bit PNG or raw little-endian u16), poses,
//! and the fusion of depth frames into a [`PartialScan`]. The HTTP and gRPC front ends
//! translate their messages into these calls; every error names the field by the path
//! the caller passes in.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use base64::Engine as _;
use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};

use super::error::{ApiError, ErrorKind};
use crate::conventions::{COARSE_DIM, ObjectFrame, TRUNCATION};
use crate::grid::Grid;
use crate::grid::io::{GridFileError, parse_grid};
use crate::mesh::{Mesh, MeshFormat};
use crate::pipeline::PartialScan;
use crate::scan::fusion::EmptyPixels;
use crate::scan::{DepthFrame, Intrinsics, Pose, ScanError, TsdfVolume};

/// Largest depth image accepted, in pixels (`width · height`): 4096² (32 MiB decoded).
pub const MAX_FRAME_PIXELS: usize = 4096 * 4096;

/// Points per frame used to estimate a missing world box.
const BOX_SAMPLES_PER_FRAME: usize = 40_000;

/// Fraction of the sampled points ignored at each end of every axis when a box is
/// estimated (flying pixels, stray background readings).
const BOX_TRIM: f64 = 0.005;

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

/// Parses a mesh format name (`ply`, `obj`, `glb`, case-insensitive).
pub fn parse_format(s: &str) -> Result<MeshFormat, ApiError> {
    MeshFormat::from_name(s)
        .ok_or_else(|| ApiError::invalid(format!("must be one of ply, obj, glb, got {s:?}")))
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
    PartialScan::new(grid, frame).map_err(|e| pipeline_error(e, path))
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

/// What empty depth pixels mean (see [`EmptyPixels`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EmptyMode {
    /// Nothing is known along their rays.
    #[default]
    Unknown,
    /// Their rays are free space up to `depth_max`.
    Free,
}

impl EmptyMode {
    /// Parses `unknown` or `free`.
    pub fn parse(s: &str) -> Result<Self, ApiError> {
        match s {
            "unknown" => Ok(EmptyMode::Unknown),
            "free" => Ok(EmptyMode::Free),
            _ => Err(ApiError::invalid(format!(
                "must be \"unknown\" or \"free\", got {s:?}"
            ))),
        }
    }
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
    /// The world frame of the grid, when the client named its box.
    pub frame: Option<ObjectFrame>,
    /// What empty pixels mean.
    pub empty: EmptyMode,
}

impl FramesSpec {
    /// Checks the shared values. `depth_scale` defaults to 1000 and `depth_max` to no
    /// cut-off (a value of 0 from protobuf counts as absent). `path` is the prefix of
    /// the fields in errors (e.g. `frames`).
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
        let frame = match world_box {
            Some((o, s)) => Some(frame_from_box(o, s, &format!("{path}.box"))?),
            None => None,
        };
        Ok(FramesSpec {
            intrinsics,
            depth_scale,
            depth_max,
            frame,
            empty,
        })
    }
}

/// The encoded depth of one frame.
#[derive(Debug, Clone)]
pub enum DepthImage {
    /// A 16-bit grayscale PNG.
    Png(Vec<u8>),
    /// `width · height` little-endian u16, row-major.
    U16Le(Vec<u8>),
}

/// One frame as it arrived: its depth, its pose and where it sits in the request.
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
}

/// Decodes a depth image to a frame of the spec's size. Undecodable PNG data is
/// [`ErrorKind::Malformed`]; a wrong size, bit depth or colour type is
/// [`ErrorKind::Invalid`].
pub fn decode_depth(
    spec: &FramesSpec,
    image: &DepthImage,
    path: &str,
) -> Result<DepthFrame, ApiError> {
    let (w, h) = (spec.intrinsics.width, spec.intrinsics.height);
    let n = w * h;
    let depth: Vec<u16> = match image {
        DepthImage::U16Le(bytes) => {
            if bytes.len() != 2 * n {
                return Err(ApiError::invalid(format!(
                    "{} bytes, but a {w}×{h} frame of u16 needs {}",
                    bytes.len(),
                    2 * n
                ))
                .at(path));
            }
            bytes
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect()
        }
        DepthImage::Png(bytes) => decode_png16(bytes, w, h).map_err(|e| e.at(path))?,
    };
    DepthFrame::new(w, h, depth, spec.depth_scale, spec.depth_max)
        .map_err(|e| ApiError::invalid(e.to_string()).at(path))
}

fn decode_png16(bytes: &[u8], w: usize, h: usize) -> Result<Vec<u16>, ApiError> {
    let limits = png::Limits {
        bytes: 2 * w * h + (1 << 20),
    };
    let decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    let mut reader = decoder
        .read_info()
        .map_err(|e| ApiError::malformed(format!("not a valid PNG: {e}")))?;
    let info = reader.info();
    let (pw, ph) = (info.width as usize, info.height as usize);
    if (pw, ph) != (w, h) {
        return Err(ApiError::invalid(format!(
            "the image is {pw}×{ph} but the intrinsics describe {w}×{h}"
        )));
    }
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(ApiError::invalid(format!(
            "must be a 16-bit grayscale PNG, got {:?} with {} bits per sample",
            info.color_type, info.bit_depth as u8
        )));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| ApiError::invalid("the image is too large to decode"))?;
    let mut buf = vec![0u8; size];
    let out = reader
        .next_frame(&mut buf)
        .map_err(|e| ApiError::malformed(format!("not a valid PNG: {e}")))?;
    if out.line_size != 2 * w {
        return Err(ApiError::invalid(format!(
            "unexpected PNG row size {} for {w} 16-bit pixels",
            out.line_size
        )));
    }
    Ok(buf[..2 * w * h]
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect())
}

/// Checks a row-major 4×4 camera-to-world pose: 16 finite values, last row `0 0 0 1`,
/// a proper rotation (rigid). Errors are [`ErrorKind::Invalid`] at `path`.
pub fn decode_pose(values: &[f32], path: &str) -> Result<Pose, ApiError> {
    let m: [f32; 16] = values.try_into().map_err(|_| {
        ApiError::invalid(format!(
            "must have 16 values (a row-major 4×4 camera-to-world matrix), got {}",
            values.len()
        ))
        .at(path)
    })?;
    let pose = Pose::from_row_major(m).map_err(|e| ApiError::invalid(e.to_string()).at(path))?;
    pose.validate_rigid()
        .map_err(|e| ApiError::invalid(e.to_string()).at(path))?;
    Ok(pose)
}

/// A fused depth-frame scan.
#[derive(Debug, Clone)]
pub struct Fused {
    /// The partial scan (with its world frame).
    pub scan: PartialScan,
    /// Frames fused.
    pub frames: usize,
    /// Observed voxels.
    pub known_voxels: usize,
    /// Wall time of decoding and fusing, in milliseconds.
    pub millis: f64,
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

/// Incremental fusion of depth frames into the 32³ grid of a world frame; frames are
/// added one at a time and not kept.
#[derive(Debug)]
pub struct Fusion {
    volume: TsdfVolume,
    frame: ObjectFrame,
    spec: FramesSpec,
    frames: usize,
    max_frames: usize,
    millis: f64,
}

impl Fusion {
    /// An empty fusion over the grid cube of `frame`, taking at most `max_frames`.
    pub fn new(spec: FramesSpec, frame: ObjectFrame, max_frames: usize) -> Result<Self, ApiError> {
        let (corner, side) = frame.world_cube();
        let volume = TsdfVolume::new(corner, [side; 3], [COARSE_DIM; 3], TRUNCATION)
            .map_err(|e| ApiError::invalid(e.to_string()).at("box"))?;
        Ok(Fusion {
            volume,
            frame,
            spec,
            frames: 0,
            max_frames,
            millis: 0.0,
        })
    }

    /// Frames fused so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Decodes and fuses one frame; errors name its fields under `frame.path`.
    pub fn add(&mut self, frame: &RawFrame) -> Result<(), ApiError> {
        check_frame_count(self.frames + 1, self.max_frames, &frame.path)?;
        let t0 = Instant::now();
        let depth = decode_depth(
            &self.spec,
            &frame.image,
            &format!("{}.{}", frame.path, frame.depth_field),
        )?;
        let pose = decode_pose(&frame.pose, &format!("{}.pose", frame.path))?;
        let empty = match self.spec.empty {
            EmptyMode::Unknown => EmptyPixels::Unknown,
            EmptyMode::Free => EmptyPixels::Free,
        };
        self.volume
            .integrate_with(&depth, &self.spec.intrinsics, &pose, empty)
            .map_err(|e| ApiError::invalid(e.to_string()).at(&frame.path))?;
        self.frames += 1;
        self.millis += t0.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// The fused scan. Fails when no frame was added.
    pub fn finish(self) -> Result<Fused, ApiError> {
        if self.frames == 0 {
            return Err(ApiError::invalid("at least one depth frame is needed").at("frames"));
        }
        let t0 = Instant::now();
        let grid = self.volume.to_sdf_grid();
        let scan = partial_scan(grid, Some(self.frame), "frames")?;
        let known_voxels = scan.known_voxels();
        Ok(Fused {
            scan,
            frames: self.frames,
            known_voxels,
            millis: self.millis + t0.elapsed().as_secs_f64() * 1e3,
        })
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

/// Fuses the frames of one request. When the spec names no box, it is estimated from
/// the observed points first ([`estimate_frame`]; the frames are decoded twice so that
/// only one is in memory at a time). Stops with [`ErrorKind::Timeout`] once `cancel`
/// is set.
pub fn fuse_frames(
    spec: FramesSpec,
    frames: &[RawFrame],
    max_frames: usize,
    path: &str,
    cancel: &AtomicBool,
) -> Result<Fused, ApiError> {
    if frames.is_empty() {
        return Err(ApiError::invalid("at least one depth frame is needed").at(path));
    }
    if frames.len() > max_frames {
        return Err(ApiError::invalid(format!(
            "{} frames, but the server takes at most {max_frames} per request",
            frames.len()
        ))
        .at(path));
    }
    let t0 = Instant::now();
    let frame = match spec.frame {
        Some(f) => f,
        None => estimate_frame(&spec, frames, cancel)?,
    };
    let estimate_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut fusion = Fusion::new(spec, frame, max_frames)?;
    for f in frames {
        cancelled(cancel)?;
        fusion.add(f)?;
    }
    let mut fused = fusion.finish()?;
    fused.millis += estimate_ms;
    Ok(fused)
}

/// Estimates the world frame from the observed points of the frames: their bounds
/// (ignoring 0.5 % of the points at each end of every axis) are fitted into the object
/// frame's 26-voxel extent with the 3-voxel margin, as for a training shape. Only the
/// observed part of the object counts, so an unseen part that sticks out further than
/// the margin is cut off: name the box when you know it.
pub fn estimate_frame(
    spec: &FramesSpec,
    frames: &[RawFrame],
    cancel: &AtomicBool,
) -> Result<ObjectFrame, ApiError> {
    let intr = spec.intrinsics;
    let n = intr.pixel_count();
    let stride = n.div_ceil(BOX_SAMPLES_PER_FRAME).max(1);
    let mut axes: [Vec<f32>; 3] = Default::default();
    for f in frames {
        cancelled(cancel)?;
        let depth = decode_depth(spec, &f.image, &format!("{}.{}", f.path, f.depth_field))?;
        let pose = decode_pose(&f.pose, &format!("{}.pose", f.path))?;
        for i in (0..n).step_by(stride) {
            let (u, v) = (i % intr.width, i / intr.width);
            if let Some(z) = depth.metres(u, v) {
                let p = pose.transform_point(intr.unproject(u as f32, v as f32, z));
                for a in 0..3 {
                    axes[a].push(p[a]);
                }
            }
        }
    }
    if axes[0].len() < 16 {
        return Err(ApiError::invalid(format!(
            "the frames have {} depth readings, too few to estimate the box from; \
             name it in box",
            axes[0].len()
        ))
        .at("frames"));
    }
    let mut lo = [0.0f32; 3];
    let mut hi = [0.0f32; 3];
    for a in 0..3 {
        let v = &mut axes[a];
        let last = v.len() - 1;
        let k = ((v.len() as f64) * BOX_TRIM) as usize;
        lo[a] = *v.select_nth_unstable_by(k, f32::total_cmp).1;
        hi[a] = *v.select_nth_unstable_by(last - k, f32::total_cmp).1;
    }
    ObjectFrame::fit_box(lo, hi).ok_or_else(|| {
        ApiError::invalid(format!(
            "the observed points span a degenerate box {lo:?}..{hi:?}; name it in box"
        ))
        .at("frames")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(w: usize, h: usize) -> FramesSpec {
        let intr = Intrinsics {
            width: w,
            height: h,
            fx: 50.0,
            fy: 50.0,
            cx: (w as f32 - 1.0) / 2.0,
            cy: (h as f32 - 1.0) / 2.0,
        };
        FramesSpec::new(intr, None, Some(4.0), None, EmptyMode::Unknown, "frames").unwrap()
    }

    fn png16(w: u32, h: u32, px: &[u16]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut wr = enc.write_header().unwrap();
        let be: Vec<u8> = px.iter().flat_map(|v| v.to_be_bytes()).collect();
        wr.write_image_data(&be).unwrap();
        wr.finish().unwrap();
        out
    }

    #[test]
    fn base64_and_formats() {
        assert_eq!(decode_base64("AAEC", "x").unwrap(), vec![0, 1, 2]);
        assert_eq!(decode_base64("AAE", "x").unwrap(), vec![0, 1]);
        let e = decode_base64("***", "tsdf.data_base64").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed);
        assert!(e.message.starts_with("tsdf.data_base64: "), "{e}");
        assert_eq!(encode_base64(&[0, 1]), "AAE=");
        assert_eq!(parse_format("GLB").unwrap(), MeshFormat::Glb);
        assert!(
            parse_format("stl")
                .unwrap_err()
                .message
                .contains("ply, obj, glb")
        );
        let mut m = Mesh::new();
        let a = m.push_vertex([0.0, 0.0, 0.0]);
        let b = m.push_vertex([1.0, 0.0, 0.0]);
        let c = m.push_vertex([0.0, 1.0, 0.0]);
        m.push_triangle(a, b, c);
        let ply = encode_mesh(MeshFormat::Ply, &m);
        assert!(ply.data.starts_with(b"ply\n"));
        assert_eq!((ply.vertices, ply.triangles), (3, 1));
        assert!(encode_mesh(MeshFormat::Glb, &m).data.starts_with(b"glTF"));
        let obj = String::from_utf8(encode_mesh(MeshFormat::Obj, &m).data).unwrap();
        assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 1);
    }

    #[test]
    fn tsdf_bytes_and_files() {
        let g = Grid::cube(32, 1.5f32);
        let bytes: Vec<u8> = g.data().iter().flat_map(|v| v.to_le_bytes()).collect();
        let back = tsdf_from_le_bytes(&[32, 32, 32], &bytes, "tsdf", "data_base64").unwrap();
        assert_eq!(back.data(), g.data());
        let e =
            tsdf_from_le_bytes(&[32, 32, 32], &bytes[..100], "tsdf", "data_base64").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed);
        assert!(e.message.starts_with("tsdf.data_base64: 100 bytes"), "{e}");
        let e = tsdf_from_le_bytes(&[16, 16, 16], &bytes, "tsdf", "data_base64").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Invalid);
        assert!(e.message.starts_with("tsdf.dims:"), "{e}");
        let e = tsdf_from_values(&[32, 32], vec![], "tsdf", "values").unwrap_err();
        assert!(e.message.contains("3 values"), "{e}");
        let e = tsdf_from_values(&[32, 32, 32], vec![0.0; 5], "tsdf", "values").unwrap_err();
        assert!(e.message.starts_with("tsdf.values: 5 values"), "{e}");

        let file = crate::grid::io::encode_grid(&g);
        assert_eq!(parse_sdf_file(&file, "body").unwrap().dims(), [32, 32, 32]);
        let e = parse_sdf_file(&file[..file.len() - 3], "body").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed);
        assert!(e.message.contains("truncated"), "{e}");
        let mut nan = file.clone();
        nan[24..28].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(
            parse_sdf_file(&nan, "body").unwrap_err().kind,
            ErrorKind::Invalid
        );
        let mut inf = g.clone();
        inf.data_mut()[7] = f32::INFINITY;
        let e = partial_scan(inf, None, "tsdf").unwrap_err();
        assert!(e.message.starts_with("tsdf.data: voxel (7, 0, 0)"), "{e}");
    }

    #[test]
    fn boxes_spec_and_poses() {
        let f = frame_from_box(&[1.0, 2.0, 3.0], &[2.0, 2.0, 2.0], "box").unwrap();
        let (corner, side) = f.world_cube();
        assert!((corner[0] - 1.0).abs() < 1e-6 && (corner[2] - 3.0).abs() < 1e-6);
        assert!((side - 2.0).abs() < 1e-6);
        let e = frame_from_box(&[0.0; 3], &[1.0, 0.0, 1.0], "frames.box").unwrap_err();
        assert!(e.message.starts_with("frames.box.size:"), "{e}");
        let e = frame_from_box(&[0.0; 2], &[1.0; 3], "frames.box").unwrap_err();
        assert!(
            e.message.starts_with("frames.box.origin: must have 3"),
            "{e}"
        );

        let bad = Intrinsics {
            fx: -1.0,
            ..Intrinsics::kinect()
        };
        let e = FramesSpec::new(bad, None, None, None, EmptyMode::Unknown, "frames").unwrap_err();
        assert!(e.message.starts_with("frames.intrinsics.fx: -1"), "{e}");
        let huge = Intrinsics {
            width: 16384,
            height: 16384,
            ..Intrinsics::kinect()
        };
        assert!(FramesSpec::new(huge, None, None, None, EmptyMode::Unknown, "f").is_err());
        let e = FramesSpec::new(
            Intrinsics::kinect(),
            Some(0.0),
            None,
            None,
            EmptyMode::Unknown,
            "frames",
        )
        .unwrap_err();
        assert!(e.message.starts_with("frames.depth_scale:"), "{e}");
        let s =
            FramesSpec::new(Intrinsics::kinect(), None, None, None, EmptyMode::Free, "f").unwrap();
        assert_eq!((s.depth_scale, s.depth_max), (1000.0, f32::INFINITY));

        let id = Pose::identity().to_row_major();
        assert!(decode_pose(&id, "p").is_ok());
        let e = decode_pose(&id[..12], "frames.frames[0].pose").unwrap_err();
        assert!(
            e.message.starts_with("frames.frames[0].pose: must have 16"),
            "{e}"
        );
        let mut scaled = id;
        scaled[0] = 2.0;
        let e = decode_pose(&scaled, "pose").unwrap_err();
        assert!(e.message.contains("rigid"), "{e}");
        let mut singular = id;
        singular[5] = 0.0;
        assert!(decode_pose(&singular, "pose").is_err());
        let mut bottom = id;
        bottom[12] = 1.0;
        assert!(
            decode_pose(&bottom, "pose")
                .unwrap_err()
                .message
                .contains("last row")
        );
    }

    #[test]
    fn depth_images_decode_and_check() {
        let s = spec(4, 3);
        let px: Vec<u16> = (0..12).map(|i| 1000 + i).collect();
        let png = png16(4, 3, &px);
        let f = decode_depth(&s, &DepthImage::Png(png), "d").unwrap();
        assert_eq!(f.depth, px);
        let raw: Vec<u8> = px.iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(
            decode_depth(&s, &DepthImage::U16Le(raw.clone()), "d")
                .unwrap()
                .depth,
            px
        );
        let e =
            decode_depth(&s, &DepthImage::U16Le(raw[..20].to_vec()), "f.depth_u16").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Invalid);
        assert!(e.message.starts_with("f.depth_u16: 20 bytes"), "{e}");
        let e = decode_depth(&s, &DepthImage::Png(png16(3, 4, &px)), "d").unwrap_err();
        assert!(e.message.contains("3×4"), "{e}");
        let e = decode_depth(&s, &DepthImage::Png(b"\x89PNG garbage".to_vec()), "d").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed);
        let mut eight = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut eight, 4, 3);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().unwrap();
            wr.write_image_data(&[7u8; 12]).unwrap();
        }
        let e = decode_depth(&s, &DepthImage::Png(eight), "d").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Invalid);
        assert!(e.message.contains("16-bit grayscale"), "{e}");
    }

    #[test]
    fn fuses_a_wall_and_estimates_its_box() {
        // A wall 1 m in front of an identity camera, seen by a 40×30 sensor.
        let s = spec(40, 30);
        let wall: Vec<u8> = std::iter::repeat_n(1000u16, 1200)
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let frame = RawFrame {
            image: DepthImage::U16Le(wall),
            pose: Pose::identity().to_row_major().to_vec(),
            path: "frames.frames[0]".into(),
            depth_field: "depth_u16",
        };
        let never = AtomicBool::new(false);
        let est = estimate_frame(&s, std::slice::from_ref(&frame), &never).unwrap();
        // The wall spans x, y in ±0.39 m × ±0.29 m at z = 1; the box is fitted to it.
        let c = est.world_center;
        assert!(
            c[0].abs() < 0.02 && c[1].abs() < 0.02 && (c[2] - 1.0).abs() < 1e-3,
            "{c:?}"
        );
        let fused =
            fuse_frames(s.clone(), std::slice::from_ref(&frame), 4, "frames", &never).unwrap();
        assert_eq!(fused.frames, 1);
        assert!(fused.known_voxels > 1000, "{}", fused.known_voxels);
        // The surface is observed: some voxels are near zero distance.
        assert!(fused.scan.sdf().data().iter().any(|v| v.abs() < 0.5));

        let e = fuse_frames(
            s.clone(),
            &[frame.clone(), frame.clone()],
            1,
            "frames.frames",
            &never,
        )
        .unwrap_err();
        assert!(e.message.starts_with("frames.frames: 2 frames"), "{e}");
        assert!(fuse_frames(s.clone(), &[], 4, "frames.frames", &never).is_err());
        let stop = AtomicBool::new(true);
        let e =
            fuse_frames(s.clone(), std::slice::from_ref(&frame), 4, "frames", &stop).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Timeout);
        let mut bad = frame.clone();
        bad.pose[3] = f32::NAN;
        let e = fuse_frames(s.clone(), &[bad], 4, "frames", &never).unwrap_err();
        assert!(e.message.starts_with("frames.frames[0].pose:"), "{e}");
        let empty = RawFrame {
            image: DepthImage::U16Le(vec![0; 2400]),
            ..frame
        };
        let e = estimate_frame(&s, &[empty], &never).unwrap_err();
        assert!(e.message.contains("too few"), "{e}");
    }
}
