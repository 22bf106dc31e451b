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
//! 5. **Empty pixels** ([`empty`]): with `auto` (the default), free when every reading
//!    lies in the object's box (a segmented object), unknown when the frames saw a
//!    background; the decision and the share of background readings are reported.
//! 6. **Fusion** at every level of [`crate::conventions::LEVELS`] in the same cube
//!    (truncation 3 voxels of each level), attached to the scan with
//!    [`PartialScan::with_observation`].
//! 7. **Weak observations** ([`weak`]): tiny isolated pieces of fused surface (a
//!    sensor's strays) turn unknown at every level, unless [`CaptureSpec::keep_weak`].
//! 8. **Colour** (optional): when the frames carry colour images (all of them, or
//!    none), their colour is fused into the finest level's voxels with the TSDF's
//!    weights ([`crate::scan::ColorVolume`]: voxels in the truncation band of a
//!    reading, sampled in the colour camera, [`CaptureSpec::color_camera`]), and kept
//!    where that level's scan is observed ([`Capture::color`]; the pipeline's flow
//!    colours the answer from it, [`crate::mesh::color`]).
//!
//! Everything that was estimated, decided or removed is in the [`Capture`] output, so a
//! client can be told (`floor_removed`, `estimated_box`, `empty_pixels`,
//! `weak_observations` on the wire).
//!
//! A scan that arrives as a ready TSDF gets the same floor policy from [`tsdf_floor`]
//! ([`remove_scan_floor`]): the floor's sheet is found in the grid and its voxels become
//! free or unknown before the pipeline sees them.
//!
//! The files: the input types and their checks in `input.rs`, the box estimation in
//! `estimate.rs`, the fusion into the [`PartialScan`] (and [`CaptureFusion`]) in
//! `fuse.rs`; this file runs the stage and holds its output.

pub mod cluster;
pub mod color;
pub mod disk;
pub mod empty;
mod estimate;
pub mod floor;
mod fuse;
mod input;
#[cfg(test)]
mod tests;
pub mod tsdf_floor;
pub mod weak;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::conventions::ObjectFrame;
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::observation::PartialScan;

pub use crate::scan::{ColorCamera, ColorImage};
pub use empty::EmptyDecision;
pub use estimate::SAMPLES_PER_FRAME;
pub use floor::{FloorPlane, detect_floor};
pub use fuse::CaptureFusion;
pub use input::{
    CameraConvention, CaptureError, CaptureFrame, CaptureSpec, Depth, EmptyMode, FLOAT_DEPTH_SCALE,
    FloorMode, UpAxis, WorldBox,
};
pub use tsdf_floor::{TsdfFloor, TsdfFloorRemoval, detect_tsdf_floor, remove_scan_floor};
pub use weak::WeakRemoval;

use empty::Readings;
use estimate::{sample_points, sample_spacing};
use fuse::{Fused, Volumes};
use input::{check_color_count, prepare};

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
    /// Dropping the floor's readings from the frames before fusion (all frames).
    pub floor_drop: f64,
    /// The fused volumes turned into the scan's grids, with the weak-observation
    /// filter ([`weak`]).
    pub finish: f64,
    /// The whole stage.
    pub total: f64,
}

/// The output of the capture stage.
#[derive(Debug, Clone)]
pub struct Capture {
    /// The scan (32³ TSDF + finer observations), its frame in the y-up world.
    pub scan: PartialScan,
    /// The colour fused at the finest level (its voxels, `None` where no frame
    /// coloured one or the scan keeps it unknown), when the frames carried colour
    /// images.
    pub color: Option<Grid<Option<[u8; 3]>>>,
    /// Frames fused.
    pub frames: usize,
    /// Observed voxels at 32³.
    pub known_voxels: usize,
    /// The floor, when one was found and removed.
    pub floor: Option<FloorReport>,
    /// The box estimated from the points (client's world; the object's observed
    /// bounds, before the 3-voxel margin), `None` when the client gave one.
    pub estimated_box: Option<WorldBox>,
    /// Per level fused, the weakly supported observations turned unknown ([`weak`]:
    /// small isolated pieces of surface, a sensor's strays); empty with
    /// [`CaptureSpec::keep_weak`].
    pub weak: Vec<WeakRemoval>,
    /// What the pixels without a reading were taken for ([`empty`]: `auto` decided
    /// here, or the client's explicit policy), and the share of background readings.
    pub empty: EmptyDecision,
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

fn check_cancel(cancel: Option<&AtomicBool>) -> Result<(), CaptureError> {
    match cancel {
        Some(c) if c.load(Ordering::Relaxed) => Err(CaptureError::Cancelled),
        _ => Ok(()),
    }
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
    check_color_count(spec, frames)?;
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
    // Sampled always: the floor, the box and the empty-pixel decision look at them.
    let points: Vec<[f32; 3]> = prepared
        .par_iter()
        .map(|f| sample_points(intr, f))
        .flatten()
        .collect();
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
            let (frame, b) =
                estimate::estimate_box(spec, &prepared, &points, floor.as_ref(), spacing)?;
            (frame, Some(b))
        }
    };
    let mut readings = Readings::new(client_box.as_ref(), &frame);
    readings.count(&points);
    let empty = readings.decide(spec.empty, floor.is_some());
    let estimate_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut volumes = Volumes::new(&frame, &spec.levels, spec.color_camera_cv())?;
    let mut removed = 0;
    for (i, f) in prepared.iter().enumerate() {
        check_cancel(cancel)?;
        removed += volumes.integrate(spec, empty.applied, i, f, floor.as_ref())?;
    }
    let Fused {
        scan,
        times: fuse,
        weak,
        color,
        floor_drop_ms,
        finish_ms,
    } = volumes.finish(frame, spec.keep_weak)?;
    let known_voxels = scan.known_voxels();
    Ok(Capture {
        scan,
        color,
        weak,
        frames: frames.len(),
        known_voxels,
        floor: floor.map(|pl| pl.report(spec.up, removed)),
        estimated_box: estimated,
        empty,
        up: spec.up,
        timings: CaptureTimings {
            estimate: estimate_ms,
            fuse,
            floor_drop: floor_drop_ms,
            finish: finish_ms,
            total: t_all.elapsed().as_secs_f64() * 1e3,
        },
    })
}
