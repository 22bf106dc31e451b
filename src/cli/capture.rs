//! `complete --frames`: the capture-folder flags and the capture stage run on a folder
//! read from disk (Open3D / Redwood or TUM RGB-D), with the flags' parsers (up axis,
//! empty pixels, floor policy, number lists). Imports `capture` (`disk`, the capture
//! stage), `pipeline` (`PartialScan`) and `scan` (`Intrinsics`).

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::progress;
use crate::capture::disk::{self, DiskOptions, Layout};
use crate::capture::{EmptyMode, FloorMode, UpAxis, WorldBox};
use crate::scan::Intrinsics;

/// The depth-frame capture of `complete --frames`.
#[derive(clap::Args, Debug, Clone)]
pub struct CaptureArgs {
    /// Complete a capture folder instead of a .sdf: an Open3D / Redwood capture
    /// (intrinsic.json, trajectory.log, depth/*.png) or a TUM RGB-D one (depth.txt,
    /// groundtruth.txt, depth/*.png), fused by the service's capture stage.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// The capture's layout: redwood (open3d) or tum [default: from its files].
    #[arg(long, requires = "frames", value_parser = Layout::parse)]
    pub layout: Option<Layout>,
    /// Camera intrinsics fx,fy,cx,cy (pixels; the image size is the depth PNGs'),
    /// overriding the capture's [TUM without intrinsic.json: 525,525,319.5,239.5].
    #[arg(long, requires = "frames", value_name = "FX,FY,CX,CY")]
    pub intrinsics: Option<String>,
    /// Raw depth units per metre [default: 1000 for redwood, 5000 for tum].
    #[arg(long, requires = "frames")]
    pub depth_scale: Option<f32>,
    /// Readings beyond this depth (metres) are ignored.
    #[arg(long, requires = "frames")]
    pub depth_max: Option<f32>,
    /// The world's up axis: +x, -x, +y, -y, +z or -z.
    #[arg(long, requires = "frames", default_value = "+y", value_parser = parse_up_axis)]
    pub up: UpAxis,
    /// The object's box in the capture's world, ox,oy,oz,sx,sy,sz (metres) [default:
    /// estimated from the points above the floor].
    #[arg(long = "box", requires = "frames", value_name = "OX,OY,OZ,SX,SY,SZ")]
    pub world_box: Option<String>,
    /// Pixels without a reading: auto (free when every reading lies in the object's
    /// box, a segmented object; unknown when the frames saw a background), unknown
    /// (dropouts) or free (seen through to the far background).
    #[arg(long, requires = "frames", default_value = "auto", value_parser = parse_empty)]
    pub empty_pixels: EmptyMode,
    /// Keep weakly supported observations (small isolated pieces of fused surface: a
    /// sensor's strays) as seen surface; by default they turn unknown.
    #[arg(long, requires = "frames")]
    pub keep_weak: bool,
    /// Fuse at most this many frames, evenly spaced over the capture.
    #[arg(long, requires = "frames", default_value_t = 64)]
    pub max_frames: usize,
    /// TUM: the largest time between a depth image and its pose (seconds).
    #[arg(long, requires = "frames", default_value_t = 0.02)]
    pub max_time_difference: f64,
}

/// Parses `--up`: `+x`, `-x`, `+y`, `-y`, `+z` or `-z` (a bare axis means `+`).
pub fn parse_up_axis(s: &str) -> Result<UpAxis, String> {
    let v = match s {
        "+x" | "x" => [1.0, 0.0, 0.0],
        "-x" => [-1.0, 0.0, 0.0],
        "+y" | "y" => [0.0, 1.0, 0.0],
        "-y" => [0.0, -1.0, 0.0],
        "+z" | "z" => [0.0, 0.0, 1.0],
        "-z" => [0.0, 0.0, -1.0],
        _ => {
            return Err(format!(
                "unknown up axis {s:?}: use +x, -x, +y, -y, +z or -z"
            ));
        }
    };
    UpAxis::from_vector(v)
}

/// Parses `--floor` with the capture stage's own parser ([`FloorMode`]'s `FromStr`),
/// worded for the command line.
pub fn parse_floor_mode(s: &str) -> Result<FloorMode, String> {
    s.parse()
        .map_err(|_| format!("unknown floor policy {s:?}: use remove or keep"))
}

/// Parses `--empty-pixels` with the capture stage's own parser ([`EmptyMode`]'s
/// `FromStr`): `auto`, `unknown` or `free`.
pub fn parse_empty(s: &str) -> Result<EmptyMode, String> {
    s.parse()
        .map_err(|_| format!("unknown empty-pixel policy {s:?}: use auto, unknown or free"))
}

/// `N` comma-separated numbers of the flag `flag`.
fn floats<const N: usize>(s: &str, flag: &str) -> Result<[f32; N]> {
    let v: Vec<f32> = s
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{flag} must be {N} comma-separated numbers, got {s:?}"))?;
    v.try_into().map_err(|v: Vec<f32>| {
        anyhow::anyhow!(
            "{flag} must be {N} comma-separated numbers, got {}",
            v.len()
        )
    })
}

/// Reads a capture folder and runs the capture stage on it (the service's fusion and
/// checks), with a progress bar over the frames.
pub fn capture_from_disk(a: &CaptureArgs, floor: FloorMode) -> Result<crate::capture::Capture> {
    let dir = a.frames.as_deref().expect("--frames is set");
    let intrinsics_override = a
        .intrinsics
        .as_deref()
        .map(|s| floats::<4>(s, "--intrinsics"))
        .transpose()?;
    let mut opts = DiskOptions {
        layout: a.layout,
        depth_scale: a.depth_scale,
        max_time_difference: a.max_time_difference,
        max_frames: Some(a.max_frames.max(1)),
        ..Default::default()
    };
    if let Some([fx, fy, cx, cy]) = intrinsics_override {
        // The size comes from the images: read the first one's header.
        let probe = disk::open(dir, &opts)?;
        let first = &probe.frames[0].depth_path;
        let f = std::fs::File::open(first).with_context(|| first.display().to_string())?;
        let info = png::Decoder::new(std::io::BufReader::new(f))
            .read_info()
            .with_context(|| format!("{}: not a valid PNG", first.display()))?
            .info()
            .clone();
        opts.intrinsics = Some(Intrinsics {
            width: info.width as usize,
            height: info.height as usize,
            fx,
            fy,
            cx,
            cy,
        });
    }
    let c = disk::open(dir, &opts)?;
    let mut spec = c.spec.clone();
    spec.up = a.up;
    spec.floor = floor;
    spec.empty = a.empty_pixels;
    spec.keep_weak = a.keep_weak;
    if let Some(m) = a.depth_max {
        spec.depth_max = m;
    }
    if let Some(b) = &a.world_box {
        let v = floats::<6>(b, "--box")?;
        spec.world_box = Some(WorldBox {
            origin: [v[0], v[1], v[2]],
            size: [v[3], v[4], v[5]],
        });
    }
    spec.validate()?;
    // All frames at once: without a box the stage estimates it from all of them
    // (--max-frames bounds the memory: 64 VGA frames are 39 MB).
    let pb = progress(c.frames.len() as u64, "reading");
    let frames = (0..c.frames.len())
        .map(|i| {
            pb.inc(1);
            c.load(i)
        })
        .collect::<Result<Vec<_>, _>>()?;
    pb.finish_and_clear();
    let done = crate::capture::capture(&spec, &frames, None)?;
    eprintln!(
        "{} capture {}: {} frames fused{}{}{}; empty pixels {} ({}{:.1} % of the readings \
         outside the box{}); {} voxels observed at 32³{}{}",
        c.layout.name(),
        dir.display(),
        done.frames,
        if c.unmatched > 0 {
            format!(
                " ({} depth images without a pose{} within {} s left out)",
                c.unmatched,
                if done.color.is_some() {
                    " or colour image"
                } else {
                    ""
                },
                a.max_time_difference
            )
        } else {
            String::new()
        },
        if done.color.is_some() {
            " with colour"
        } else {
            ""
        },
        match &done.floor {
            Some(f) => format!(
                ", floor at {:.3} m removed ({} readings)",
                f.height, f.removed_points
            ),
            None => String::new(),
        },
        done.empty.applied.name(),
        if done.empty.requested == EmptyMode::Auto {
            "auto: "
        } else {
            "as asked; "
        },
        100.0 * done.empty.background_share,
        if done.empty.floor { ", a floor" } else { "" },
        done.known_voxels,
        match &done.estimated_box {
            Some(b) => format!(", estimated box origin {:?} size {:?}", b.origin, b.size),
            None => String::new(),
        },
        done.weak
            .iter()
            .filter(|w| w.components > 0)
            .map(|w| format!(
                "; {} weak pieces ({} voxels) unknown at {}³",
                w.components, w.voxels, w.level
            ))
            .collect::<String>(),
    );
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_parsers_name_the_accepted_values() {
        assert_eq!(parse_up_axis("z").unwrap(), UpAxis::PosZ);
        assert_eq!(parse_up_axis("-x").unwrap(), UpAxis::NegX);
        assert!(
            parse_up_axis("up")
                .unwrap_err()
                .contains("+x, -x, +y, -y, +z or -z")
        );
        assert_eq!(parse_floor_mode("keep").unwrap(), FloorMode::Keep);
        let e = parse_floor_mode("sideways").unwrap_err();
        assert_eq!(e, "unknown floor policy \"sideways\": use remove or keep");
        assert_eq!(parse_empty("free").unwrap(), EmptyMode::Free);
        assert_eq!(parse_empty("auto").unwrap(), EmptyMode::Auto);
        assert!(
            parse_empty("none")
                .unwrap_err()
                .contains("auto, unknown or free")
        );
        assert_eq!(
            floats::<4>("1, 2,3,4.5", "--intrinsics").unwrap(),
            [1.0, 2.0, 3.0, 4.5]
        );
        let e = floats::<6>("1,2", "--box").unwrap_err().to_string();
        assert_eq!(e, "--box must be 6 comma-separated numbers, got 2");
    }
}
