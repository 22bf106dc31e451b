//! Captures from disk: the RGB-D folder layouts scanning tools write, read into the
//! capture stage's typed input ([`CaptureSpec`] + [`CaptureFrame`]s), so that
//! `shapecomplete complete --frames DIR` fuses them with the same code as the service.
//!
//! * **Open3D / Redwood** ([`Layout::Redwood`]): `intrinsic.json` (Open3D's
//!   `PinholeCameraIntrinsic` JSON: `width`, `height` and the column-major 3×3
//!   `intrinsic_matrix` `[fx, 0, 0, 0, fy, 0, cx, cy, 1]`), `trajectory.log` (per frame a
//!   metadata line of three integers, then the 4×4 camera-to-world pose, row by row) and
//!   `depth/*.png` (16-bit, millimetres by default), paired with the poses in file-name
//!   order.
//! * **TUM RGB-D** ([`Layout::Tum`]): `depth.txt` (`timestamp filename` lines, `#`
//!   comments), `depth/*.png` (16-bit, factor 5000 per metre) and `groundtruth.txt`
//!   (`timestamp tx ty tz qx qy qz qw`, camera-to-world); every depth image takes the
//!   pose nearest in time, within [`DiskOptions::max_time_difference`] (0.02 s, as TUM's
//!   `associate.py`), images without one are left out and counted. TUM ships no
//!   intrinsics file: an `intrinsic.json` in the folder is used when present, else the
//!   ROS default the dataset recommends for its depth images (640×480, f = 525,
//!   c = (319.5, 239.5)).
//!
//! Colour, when the folder has it: Redwood's `color/*.jpg|png` (or `image/`, older
//! Redwood captures), paired with the depth images in file-name order (the counts must
//! match); TUM's `rgb.txt` and `rgb/*.png`, every depth image taking the colour image
//! nearest in time within the same limit (TUM's association; depth images without one
//! are left out and counted with those without a pose). Both layouts' colour is
//! registered to depth (same camera, same size), as Open3D and TUM store it.
//!
//! Both layouts use OpenCV camera axes. Errors name the file, and the line for text
//! files ([`DiskError`]). [`write_redwood`] writes the first layout (the virtual
//! scanner's `scan --frames-out`).

use std::path::{Path, PathBuf};

use super::color::decode_color_image;
use super::{CaptureFrame, CaptureSpec, Depth};
use crate::scan::{Intrinsics, Pose};

/// The folder layouts [`open`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Open3D's reconstruction system and the Redwood datasets.
    Redwood,
    /// The TUM RGB-D benchmark.
    Tum,
}

impl Layout {
    /// Parses `redwood` (or `open3d`) and `tum`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "redwood" | "open3d" => Ok(Layout::Redwood),
            "tum" => Ok(Layout::Tum),
            _ => Err(format!(
                "unknown capture layout {s:?}: use redwood (open3d) or tum"
            )),
        }
    }

    /// The layout's name.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Redwood => "redwood",
            Layout::Tum => "tum",
        }
    }

    /// The layout's default raw depth units per metre.
    pub fn default_depth_scale(self) -> f32 {
        match self {
            Layout::Redwood => 1000.0,
            Layout::Tum => 5000.0,
        }
    }
}

/// How to read a capture folder.
#[derive(Debug, Clone)]
pub struct DiskOptions {
    /// The layout; found from the folder's files when `None`.
    pub layout: Option<Layout>,
    /// Overrides the folder's (or TUM's default) intrinsics.
    pub intrinsics: Option<Intrinsics>,
    /// Overrides the layout's depth units per metre.
    pub depth_scale: Option<f32>,
    /// TUM: the largest time between a depth image and its pose (seconds).
    pub max_time_difference: f64,
    /// Frames read at most (evenly spaced over the capture when it has more).
    pub max_frames: Option<usize>,
}

impl Default for DiskOptions {
    fn default() -> Self {
        DiskOptions {
            layout: None,
            intrinsics: None,
            depth_scale: None,
            max_time_difference: 0.02,
            max_frames: None,
        }
    }
}

/// An error reading a capture folder: the file, the line (text files) and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum DiskError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file's content is wrong.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The 1-based line, for text files.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
}

impl DiskError {
    fn at(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        DiskError::Invalid {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

fn read_text(path: &Path) -> Result<String, DiskError> {
    std::fs::read_to_string(path).map_err(|source| DiskError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// One frame of a capture on disk: its depth image and camera-to-world pose.
#[derive(Debug, Clone)]
pub struct DiskFrame {
    /// The 16-bit depth PNG.
    pub depth_path: PathBuf,
    /// Camera-to-world, OpenCV axes.
    pub pose: Pose,
    /// The colour image (PNG or JPEG, registered to depth), when the folder has colour.
    pub color_path: Option<PathBuf>,
}

/// A capture folder, read and checked but for the depth images ([`DiskCapture::load`]).
#[derive(Debug, Clone)]
pub struct DiskCapture {
    /// The layout read.
    pub layout: Layout,
    /// Intrinsics and depth scale of the folder; the rest at [`CaptureSpec::new`]'s
    /// defaults, for the caller to set (up axis, box, floor policy, depth cut-off).
    pub spec: CaptureSpec,
    /// The frames, in capture order.
    pub frames: Vec<DiskFrame>,
    /// TUM: depth images left out for want of a pose (or, with colour, a colour image)
    /// within the time limit.
    pub unmatched: usize,
}

impl DiskCapture {
    /// Reads frame `i`'s depth image (16-bit PNG of the intrinsics' size) and its colour
    /// image (PNG or JPEG of the same size), when it has one.
    pub fn load(&self, i: usize) -> Result<CaptureFrame, DiskError> {
        let f = &self.frames[i];
        let bytes = std::fs::read(&f.depth_path).map_err(|source| DiskError::Io {
            path: f.depth_path.clone(),
            source,
        })?;
        let (w, h) = (self.spec.intrinsics.width, self.spec.intrinsics.height);
        let depth = decode_png16(&bytes, w, h)
            .map_err(|e| DiskError::at(&f.depth_path, None, e.to_string()))?;
        let color = match &f.color_path {
            Some(p) => {
                let bytes = std::fs::read(p).map_err(|source| DiskError::Io {
                    path: p.clone(),
                    source,
                })?;
                Some(
                    decode_color_image(&bytes, w, h)
                        .map_err(|e| DiskError::at(p, None, e.to_string()))?,
                )
            }
            None => None,
        };
        Ok(CaptureFrame {
            depth: Depth::Raw(depth),
            pose: f.pose,
            color,
        })
    }
}

/// Finds the layout of a folder from its files.
pub fn detect(dir: &Path) -> Result<Layout, DiskError> {
    let has = |name: &str| dir.join(name).is_file();
    if has("trajectory.log") {
        Ok(Layout::Redwood)
    } else if has("depth.txt") && has("groundtruth.txt") {
        Ok(Layout::Tum)
    } else if !dir.is_dir() {
        Err(DiskError::at(dir, None, "not a folder"))
    } else {
        Err(DiskError::at(
            dir,
            None,
            "neither an Open3D/Redwood capture (trajectory.log, intrinsic.json, depth/*.png) \
             nor a TUM RGB-D one (depth.txt, groundtruth.txt, depth/*.png)",
        ))
    }
}

/// Reads a capture folder (see the module docs).
pub fn open(dir: &Path, opts: &DiskOptions) -> Result<DiskCapture, DiskError> {
    let layout = match opts.layout {
        Some(l) => l,
        None => detect(dir)?,
    };
    let (intrinsics, frames, unmatched) = match layout {
        Layout::Redwood => {
            let intr = match opts.intrinsics {
                Some(i) => i,
                None => read_open3d_intrinsics(&dir.join("intrinsic.json"))?,
            };
            (intr, read_redwood_frames(dir)?, 0)
        }
        Layout::Tum => {
            let json = dir.join("intrinsic.json");
            let intr = match opts.intrinsics {
                Some(i) => i,
                None if json.is_file() => read_open3d_intrinsics(&json)?,
                None => tum_default_intrinsics(),
            };
            let (frames, unmatched) = read_tum_frames(dir, opts.max_time_difference)?;
            (intr, frames, unmatched)
        }
    };
    let frames = thin(frames, opts.max_frames);
    let mut spec = CaptureSpec::new(intrinsics);
    spec.depth_scale = opts.depth_scale.unwrap_or(layout.default_depth_scale());
    Ok(DiskCapture {
        layout,
        spec,
        frames,
        unmatched,
    })
}

/// At most `max` frames, evenly spaced, first and last kept.
fn thin(frames: Vec<DiskFrame>, max: Option<usize>) -> Vec<DiskFrame> {
    match max {
        Some(m) if m >= 1 && frames.len() > m => {
            let n = frames.len();
            (0..m)
                .map(|i| {
                    let j = if m == 1 { 0 } else { i * (n - 1) / (m - 1) };
                    frames[j].clone()
                })
                .collect()
        }
        _ => frames,
    }
}

/// The intrinsics TUM recommends for its (pre-registered) depth images: the ROS
/// default of the Kinect v1 ([`Intrinsics::kinect`]).
pub fn tum_default_intrinsics() -> Intrinsics {
    Intrinsics::kinect()
}

/// Reads Open3D's `PinholeCameraIntrinsic` JSON.
pub fn read_open3d_intrinsics(path: &Path) -> Result<Intrinsics, DiskError> {
    let text = read_text(path)?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DiskError::at(path, Some(e.line()), e.to_string()))?;
    let dim = |k: &str| -> Result<usize, DiskError> {
        v[k].as_u64()
            .filter(|&d| d > 0 && d <= 1 << 16)
            .map(|d| d as usize)
            .ok_or_else(|| {
                DiskError::at(
                    path,
                    None,
                    format!("{k} must be a positive integer, got {}", v[k]),
                )
            })
    };
    let (width, height) = (dim("width")?, dim("height")?);
    let m: Vec<f64> = v["intrinsic_matrix"]
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
        .unwrap_or_default();
    if m.len() != 9 {
        return Err(DiskError::at(
            path,
            None,
            "intrinsic_matrix must hold 9 numbers (column-major [fx, 0, 0, 0, fy, 0, cx, cy, 1])",
        ));
    }
    if m[1] != 0.0 || m[2] != 0.0 || m[3] != 0.0 || m[5] != 0.0 || m[8] != 1.0 {
        return Err(DiskError::at(
            path,
            None,
            format!(
                "intrinsic_matrix must be column-major [fx, 0, 0, 0, fy, 0, cx, cy, 1] (no skew), got {m:?}"
            ),
        ));
    }
    let intr = Intrinsics {
        width,
        height,
        fx: m[0] as f32,
        fy: m[4] as f32,
        cx: m[6] as f32,
        cy: m[7] as f32,
    };
    intr.validate()
        .map_err(|e| DiskError::at(path, None, e.to_string()))?;
    Ok(intr)
}

fn numbers(path: &Path, line: usize, text: &str, n: usize) -> Result<Vec<f64>, DiskError> {
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    DiskError::at(path, Some(line), format!("{t:?} is not a finite number"))
                })
        })
        .collect::<Result<_, _>>()?;
    if v.len() != n {
        return Err(DiskError::at(
            path,
            Some(line),
            format!("expected {n} numbers, got {}", v.len()),
        ));
    }
    Ok(v)
}

fn rigid_pose(path: &Path, line: usize, m: [f32; 16]) -> Result<Pose, DiskError> {
    let pose =
        Pose::from_row_major(m).map_err(|e| DiskError::at(path, Some(line), e.to_string()))?;
    pose.validate_rigid()
        .map_err(|e| DiskError::at(path, Some(line), e.to_string()))?;
    Ok(pose)
}

/// The `*.png` files of a folder, in name order.
fn pngs(dir: &Path) -> Result<Vec<PathBuf>, DiskError> {
    images_with(dir, &["png"])
}

/// The files of `dir` with one of the extensions (any case), in name order.
fn images_with(dir: &Path, extensions: &[&str]) -> Result<Vec<PathBuf>, DiskError> {
    let entries = std::fs::read_dir(dir).map_err(|source| DiskError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut v: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.extension()
                .is_some_and(|e| extensions.iter().any(|x| e.eq_ignore_ascii_case(x)))
        })
        .collect();
    v.sort();
    Ok(v)
}

/// Reads `trajectory.log` and pairs its poses with `depth/*.png` in name order.
fn read_redwood_frames(dir: &Path) -> Result<Vec<DiskFrame>, DiskError> {
    let log = dir.join("trajectory.log");
    let text = read_text(&log)?;
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty())
        .collect();
    if lines.len() % 5 != 0 {
        return Err(DiskError::at(
            &log,
            lines.last().map(|l| l.0),
            format!(
                "a trajectory has 5 lines per frame (metadata, then 4 matrix rows); {} lines is not a multiple of 5",
                lines.len()
            ),
        ));
    }
    let mut poses = Vec::with_capacity(lines.len() / 5);
    for chunk in lines.chunks(5) {
        let (meta_line, meta) = chunk[0];
        let ok = meta.split_whitespace().count() == 3
            && meta.split_whitespace().all(|t| t.parse::<i64>().is_ok());
        if !ok {
            return Err(DiskError::at(
                &log,
                Some(meta_line),
                format!("expected a metadata line of three integers, got {meta:?}"),
            ));
        }
        let mut m = [0f32; 16];
        for (r, &(line, row)) in chunk[1..].iter().enumerate() {
            let v = numbers(&log, line, row, 4)?;
            for c in 0..4 {
                m[4 * r + c] = v[c] as f32;
            }
        }
        poses.push(rigid_pose(&log, chunk[4].0, m)?);
    }
    let depth_dir = dir.join("depth");
    let images = pngs(&depth_dir)?;
    if images.len() != poses.len() {
        return Err(DiskError::at(
            &log,
            None,
            format!(
                "{} poses but {} depth images in {}",
                poses.len(),
                images.len(),
                depth_dir.display()
            ),
        ));
    }
    if poses.is_empty() {
        return Err(DiskError::at(&log, None, "the trajectory has no frames"));
    }
    let color_dir = ["color", "image"]
        .map(|d| dir.join(d))
        .into_iter()
        .find(|d| d.is_dir());
    let colors: Vec<Option<PathBuf>> = match color_dir {
        Some(d) => {
            let files = images_with(&d, &["png", "jpg", "jpeg"])?;
            if files.len() != images.len() {
                return Err(DiskError::at(
                    &d,
                    None,
                    format!(
                        "{} colour images but {} depth images in {}",
                        files.len(),
                        images.len(),
                        depth_dir.display()
                    ),
                ));
            }
            files.into_iter().map(Some).collect()
        }
        None => vec![None; images.len()],
    };
    Ok(images
        .into_iter()
        .zip(poses)
        .zip(colors)
        .map(|((depth_path, pose), color_path)| DiskFrame {
            depth_path,
            pose,
            color_path,
        })
        .collect())
}

/// A camera-to-world pose from a translation and a unit quaternion (x, y, z, w).
fn pose_from_quaternion(
    path: &Path,
    line: usize,
    t: [f64; 3],
    q: [f64; 4],
) -> Result<Pose, DiskError> {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(n - 1.0).abs().lt(&1e-2) {
        return Err(DiskError::at(
            path,
            Some(line),
            format!("the quaternion (qx qy qz qw) must have length 1, got {n}"),
        ));
    }
    let [x, y, z, w] = q.map(|v| v / n);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    let r = r.map(|row| row.map(|v| v as f32));
    let pose = Pose::from_rotation_translation(r, t.map(|v| v as f32))
        .map_err(|e| DiskError::at(path, Some(line), e.to_string()))?;
    Ok(pose)
}

/// Reads `depth.txt` and `groundtruth.txt` and associates them by time.
fn read_tum_frames(dir: &Path, max_dt: f64) -> Result<(Vec<DiskFrame>, usize), DiskError> {
    let depth_txt = dir.join("depth.txt");
    let gt_txt = dir.join("groundtruth.txt");
    let rgb_txt = dir.join("rgb.txt");
    let content = |l: &str| !(l.is_empty() || l.starts_with('#'));
    let images = timed_files(dir, &depth_txt)?;
    let mut colors = if rgb_txt.is_file() {
        let c = timed_files(dir, &rgb_txt)?;
        if c.is_empty() {
            return Err(DiskError::at(&rgb_txt, None, "lists no colour images"));
        }
        Some(c)
    } else {
        None
    };
    if let Some(c) = colors.as_mut() {
        c.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let mut poses = Vec::new();
    for (i, l) in read_text(&gt_txt)?.lines().enumerate() {
        let l = l.trim();
        if !content(l) {
            continue;
        }
        let v = numbers(&gt_txt, i + 1, l, 8)?;
        let pose =
            pose_from_quaternion(&gt_txt, i + 1, [v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]])?;
        poses.push((v[0], pose));
    }
    if images.is_empty() {
        return Err(DiskError::at(&depth_txt, None, "lists no depth images"));
    }
    if poses.is_empty() {
        return Err(DiskError::at(&gt_txt, None, "holds no poses"));
    }
    poses.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut frames = Vec::new();
    let mut unmatched = 0;
    for (ts, path) in images {
        let Some(j) = nearest_in_time(&poses, ts, max_dt) else {
            unmatched += 1;
            continue;
        };
        let color_path = match &colors {
            Some(c) => match nearest_in_time(c, ts, max_dt) {
                Some(k) => Some(c[k].1.clone()),
                None => {
                    unmatched += 1;
                    continue;
                }
            },
            None => None,
        };
        frames.push(DiskFrame {
            depth_path: path,
            pose: poses[j].1,
            color_path,
        });
    }
    if frames.is_empty() {
        return Err(DiskError::at(
            &gt_txt,
            None,
            format!(
                "no pose{} within {max_dt} s of any depth image of {}",
                if colors.is_some() {
                    " and colour image"
                } else {
                    ""
                },
                depth_txt.display()
            ),
        ));
    }
    Ok((frames, unmatched))
}

/// The index of the entry of `sorted` (by time) nearest to `ts`, within `max_dt`.
fn nearest_in_time<T>(sorted: &[(f64, T)], ts: f64, max_dt: f64) -> Option<usize> {
    let k = sorted.partition_point(|p| p.0 < ts);
    [k.checked_sub(1), Some(k)]
        .into_iter()
        .flatten()
        .filter(|&j| j < sorted.len())
        .min_by(|&a, &b| {
            (sorted[a].0 - ts)
                .abs()
                .total_cmp(&(sorted[b].0 - ts).abs())
        })
        .filter(|&j| (sorted[j].0 - ts).abs() <= max_dt)
}

/// A TUM list of `timestamp filename` lines (`#` comments), the files inside `dir`.
fn timed_files(dir: &Path, list: &Path) -> Result<Vec<(f64, PathBuf)>, DiskError> {
    let content = |l: &str| !(l.is_empty() || l.starts_with('#'));
    let mut images = Vec::new();
    for (i, l) in read_text(list)?.lines().enumerate() {
        let l = l.trim();
        if !content(l) {
            continue;
        }
        let mut it = l.split_whitespace();
        let (Some(ts), Some(file), None) = (it.next(), it.next(), it.next()) else {
            return Err(DiskError::at(
                list,
                Some(i + 1),
                format!("expected \"timestamp filename\", got {l:?}"),
            ));
        };
        let ts: f64 = ts
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| {
                DiskError::at(list, Some(i + 1), format!("{ts:?} is not a timestamp"))
            })?;
        let path = dir.join(file);
        if !path.starts_with(dir) || file.contains("..") {
            return Err(DiskError::at(
                list,
                Some(i + 1),
                format!("{file:?} is outside the capture folder"),
            ));
        }
        images.push((ts, path));
    }
    Ok(images)
}

/// Why a depth PNG was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Png16Error {
    /// Not a PNG at all (or a broken one).
    #[error("{0}")]
    Malformed(String),
    /// A PNG, but not a 16-bit grayscale image of the expected size.
    #[error("{0}")]
    Invalid(String),
}

/// Decodes a 16-bit grayscale PNG of `w`×`h` pixels (big-endian samples, as PNG stores
/// them), refusing anything else; the decoder's memory is capped by the expected size.
pub fn decode_png16(bytes: &[u8], w: usize, h: usize) -> Result<Vec<u16>, Png16Error> {
    let limits = png::Limits {
        bytes: 2 * w * h + (1 << 20),
    };
    let decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    let mut reader = decoder
        .read_info()
        .map_err(|e| Png16Error::Malformed(format!("not a valid PNG: {e}")))?;
    let info = reader.info();
    let (pw, ph) = (info.width as usize, info.height as usize);
    if (pw, ph) != (w, h) {
        return Err(Png16Error::Invalid(format!(
            "the image is {pw}×{ph} but the intrinsics describe {w}×{h}"
        )));
    }
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(Png16Error::Invalid(format!(
            "must be a 16-bit grayscale PNG, got {:?} with {} bits per sample",
            info.color_type, info.bit_depth as u8
        )));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| Png16Error::Invalid("the image is too large to decode".into()))?;
    let mut buf = vec![0u8; size];
    let out = reader
        .next_frame(&mut buf)
        .map_err(|e| Png16Error::Malformed(format!("not a valid PNG: {e}")))?;
    if out.line_size != 2 * w {
        return Err(Png16Error::Invalid(format!(
            "unexpected PNG row size {} for {w} 16-bit pixels",
            out.line_size
        )));
    }
    Ok(buf[..2 * w * h]
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect())
}

/// Encodes `w`×`h` raw depth values as a 16-bit grayscale PNG.
pub fn encode_png16(w: usize, h: usize, px: &[u16]) -> Vec<u8> {
    assert_eq!(px.len(), w * h, "the image has w × h pixels");
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut wr = enc.write_header().expect("a PNG header into memory");
        let bytes: Vec<u8> = px.iter().flat_map(|v| v.to_be_bytes()).collect();
        wr.write_image_data(&bytes).expect("PNG data into memory");
    }
    out
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), DiskError> {
    std::fs::write(path, bytes).map_err(|source| DiskError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Adds colour images to an Open3D / Redwood capture in `dir`: `color/000000.png`, …
/// (8-bit RGB PNG), one per frame in order.
pub fn write_redwood_color(
    dir: &Path,
    images: &[crate::scan::ColorImage],
) -> Result<(), DiskError> {
    let color_dir = dir.join("color");
    std::fs::create_dir_all(&color_dir).map_err(|source| DiskError::Io {
        path: color_dir.clone(),
        source,
    })?;
    for (k, im) in images.iter().enumerate() {
        write(
            &color_dir.join(format!("{k:06}.png")),
            &super::color::encode_color_png(im),
        )?;
    }
    Ok(())
}

/// Writes frames as an Open3D / Redwood capture into `dir` (created): `intrinsic.json`,
/// `trajectory.log` and `depth/000000.png`, … with `depth_scale` raw units per metre.
pub fn write_redwood(
    dir: &Path,
    intrinsics: &Intrinsics,
    frames: &[(Vec<u16>, Pose)],
) -> Result<(), DiskError> {
    let depth_dir = dir.join("depth");
    std::fs::create_dir_all(&depth_dir).map_err(|source| DiskError::Io {
        path: depth_dir.clone(),
        source,
    })?;
    let i = intrinsics;
    let json = serde_json::json!({
        "width": i.width,
        "height": i.height,
        "intrinsic_matrix": [i.fx, 0.0, 0.0, 0.0, i.fy, 0.0, i.cx, i.cy, 1.0],
    });
    write(&dir.join("intrinsic.json"), json.to_string().as_bytes())?;
    let mut log = String::new();
    for (k, (depth, pose)) in frames.iter().enumerate() {
        write(
            &depth_dir.join(format!("{k:06}.png")),
            &encode_png16(i.width, i.height, depth),
        )?;
        log.push_str(&format!("{k} {k} {}\n", k + 1));
        let m = pose.to_row_major();
        for r in 0..4 {
            log.push_str(&format!(
                "{:.9} {:.9} {:.9} {:.9}\n",
                m[4 * r],
                m[4 * r + 1],
                m[4 * r + 2],
                m[4 * r + 3]
            ));
        }
    }
    write(&dir.join("trajectory.log"), log.as_bytes())
}
