//! Cameras, depth frames, a virtual depth scanner and TSDF fusion.
//!
//! * [`camera`]: pinhole [`Intrinsics`] and rigid camera-to-world [`Pose`]s in the
//!   OpenCV convention (x right, y down, z forward = viewing direction).
//! * [`depth`]: 16-bit [`DepthFrame`]s with a `depth_scale` and a `depth_max` cut-off.
//! * [`render`]: depth rendering of meshes by ray casting ([`DepthRenderer`]).
//! * [`noise`]: optional Kinect-like sensor noise ([`NoiseModel`]).
//! * [`trajectory`]: scanning trajectories around an object and the fraction of its
//!   surface they observe.
//! * [`fusion`]: Curless & Levoy TSDF fusion over any world box ([`TsdfVolume`]); its
//!   inner loop, one row of voxels four at a time, is `fusion_row`.
//! * [`color`]: colour images ([`ColorImage`]), their camera ([`ColorCamera`]) and the
//!   colour fused beside a TSDF with the same weights ([`ColorVolume`]).
//!
//! [`virtual_scan`] ties them together: it scans a mesh given in the object frame
//! (the cube `[0, 32]³`, see [`crate::conventions`]) and fuses the frames into a
//! partial-scan grid over exactly that cube, so voxel `(i, j, k)` of the result lines
//! up with voxel `(i, j, k)` of the same mesh's exact distance field.
//!
//! # World frame of a virtual scan
//!
//! The object cube is mapped to a metric world box centred at the world origin:
//! `world = (object − 16) · world_size_m / 32` (y stays up), so the box is
//! `[−world_size_m/2, world_size_m/2]³`.

// `!(a > b)` is deliberate throughout (it is true for NaN, which must be rejected),
// and the packet code indexes several lane arrays with one loop variable.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

mod bvh;
pub mod camera;
pub mod color;
pub mod depth;
mod fine;
pub mod fusion;
mod fusion_row;
pub mod noise;
pub mod render;
pub mod trajectory;

pub use camera::{Camera, Intrinsics, Pose};
pub use color::{ColorCamera, ColorImage, ColorVolume};
pub use depth::DepthFrame;
pub use fusion::{EmptyPixels, FrameDepths, FrameStats, TsdfVolume};
pub use noise::NoiseModel;
pub use render::{DepthRenderer, render_depth};
pub use trajectory::{TrajectoryParams, VisibilityOptions, object_trajectory, observed_fraction};

use serde::{Deserialize, Serialize};

use crate::conventions::{FRAME_SIZE, TRUNCATION};
use crate::grid::Grid;
use crate::mesh::{Mesh, MeshError};
use crate::rng::Rng;

/// Errors of the scanning and fusion code. Every bad input maps to one of these.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// A camera intrinsic is out of range; `field` names it.
    #[error("invalid intrinsics: {field} = {value} {reason}")]
    InvalidIntrinsics {
        /// The field's name (`width`, `height`, `fx`, `fy`, `cx`, `cy`).
        field: &'static str,
        /// Its value as given.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// A pose matrix is malformed.
    #[error("invalid pose: {0}")]
    InvalidPose(String),
    /// A pose cannot be inverted as a rigid transform.
    #[error("pose is not invertible as a rigid transform: {0}")]
    PoseNotInvertible(String),
    /// A depth frame is malformed or does not match its intrinsics.
    #[error("invalid depth frame: {0}")]
    InvalidDepthFrame(String),
    /// A fusion volume's box, dims or truncation are invalid.
    #[error("invalid fusion volume: {0}")]
    InvalidVolume(String),
    /// Scanner, trajectory or noise options are out of range.
    #[error("invalid scan options: {0}")]
    InvalidOptions(String),
    /// The mesh has no triangles or no area.
    #[error("the mesh is empty (no triangles or no surface area)")]
    EmptyMesh,
    /// The mesh failed validation.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Largest grid resolution [`virtual_scan`] accepts.
pub const MAX_RESOLUTION: usize = 256;

/// Options of [`virtual_scan`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ScanOptions {
    /// Number of views along the trajectory (1..=[`trajectory::MAX_VIEWS`]).
    pub views: usize,
    /// Seed of the trajectory, the noise and the surface sampling.
    pub seed: u64,
    /// Voxels per side of the output grid (32, 64 or 128 in the pipeline; any value in
    /// 1..=[`MAX_RESOLUTION`]).
    pub resolution: usize,
    /// Sensor noise; `None` (the default) renders exact depth.
    pub noise: Option<NoiseModel>,
    /// Metric side of the object cube `[0, 32]³` (metres).
    pub world_size_m: f32,
    /// Camera intrinsics (Kinect by default).
    pub intrinsics: Intrinsics,
    /// Raw depth units per metre of the rendered frames.
    pub depth_scale: f32,
    /// Sensor range (metres): farther surfaces give no reading.
    pub depth_max: f32,
    /// Carve free space along rays that hit nothing (up to `depth_max`), as a sensor
    /// looking past the object at a distant background would. Pixels lost to noise
    /// dropouts are never carved.
    pub carve_background: bool,
    /// Keep the rendered frames in the result (they are always fused one at a time).
    pub keep_frames: bool,
    /// Surface samples for [`VirtualScan::observed_fraction`].
    pub fraction_samples: usize,
    /// Weight cap of the fusion.
    pub max_weight: u16,
    /// Trajectory ranges.
    pub trajectory: TrajectoryParams,
    /// Put a floor under the object: a horizontal square of side
    /// [`FLOOR_SIDE_FACTOR`] × `world_size_m`, centred under the object at its lowest
    /// `y`, rendered into the depth frames and fused like a real floor (the TSDF then
    /// holds the slab the truncation band leaves of it). Low trajectory elevations are
    /// raised to at least [`FLOOR_MIN_ELEVATION_DEG`] so that no camera looks from
    /// below the floor. [`VirtualScan::observed_fraction`] still counts the object's
    /// surface only (the floor may hide parts of it).
    pub floor: bool,
}

/// Side of the floor square of [`ScanOptions::floor`], in multiples of the object
/// cube's metric side.
pub const FLOOR_SIDE_FACTOR: f32 = 20.0;
/// Lowest camera elevation (degrees) of a scan with a floor.
pub const FLOOR_MIN_ELEVATION_DEG: f32 = 2.0;

impl Default for ScanOptions {
    fn default() -> Self {
        ScanOptions {
            views: 1,
            seed: 0,
            resolution: 32,
            noise: None,
            world_size_m: 1.0,
            intrinsics: Intrinsics::kinect(),
            depth_scale: 1000.0,
            depth_max: 10.0,
            carve_background: true,
            keep_frames: true,
            fraction_samples: 10_000,
            max_weight: fusion::DEFAULT_MAX_WEIGHT,
            trajectory: TrajectoryParams::default(),
            floor: false,
        }
    }
}

impl ScanOptions {
    /// Checks every option (intrinsics, noise and trajectory included).
    pub fn validate(&self) -> Result<(), ScanError> {
        if self.views == 0 || self.views > trajectory::MAX_VIEWS {
            return Err(ScanError::InvalidOptions(format!(
                "views must be between 1 and {}, got {}",
                trajectory::MAX_VIEWS,
                self.views
            )));
        }
        if self.resolution == 0 || self.resolution > MAX_RESOLUTION {
            return Err(ScanError::InvalidOptions(format!(
                "resolution must be between 1 and {MAX_RESOLUTION}, got {}",
                self.resolution
            )));
        }
        if !(self.world_size_m.is_finite() && self.world_size_m > 0.0) {
            return Err(ScanError::InvalidOptions(format!(
                "world_size_m must be positive and finite, got {}",
                self.world_size_m
            )));
        }
        if !(self.depth_scale.is_finite() && self.depth_scale > 0.0) {
            return Err(ScanError::InvalidOptions(format!(
                "depth_scale must be positive and finite, got {}",
                self.depth_scale
            )));
        }
        if !(self.depth_max.is_finite() && self.depth_max > 0.0) {
            return Err(ScanError::InvalidOptions(format!(
                "depth_max must be positive and finite, got {}",
                self.depth_max
            )));
        }
        if self.fraction_samples == 0 {
            return Err(ScanError::InvalidOptions(
                "fraction_samples must be at least 1".into(),
            ));
        }
        if self.max_weight == 0 {
            return Err(ScanError::InvalidOptions(format!(
                "max_weight must be at least 1, got {}",
                self.max_weight
            )));
        }
        self.intrinsics.validate()?;
        if let Some(n) = &self.noise {
            n.validate()?;
        }
        self.trajectory.validate()
    }

    /// Metres per object-frame unit (one 32³ voxel).
    pub fn metres_per_unit(&self) -> f32 {
        self.world_size_m / FRAME_SIZE
    }

    /// Object frame → world (metres), see the module docs.
    pub fn object_to_world(&self, p: [f32; 3]) -> [f32; 3] {
        let s = self.metres_per_unit();
        let c = FRAME_SIZE / 2.0;
        [(p[0] - c) * s, (p[1] - c) * s, (p[2] - c) * s]
    }

    /// World (metres) → object frame.
    pub fn world_to_object(&self, p: [f32; 3]) -> [f32; 3] {
        let s = self.metres_per_unit();
        let c = FRAME_SIZE / 2.0;
        [p[0] / s + c, p[1] / s + c, p[2] / s + c]
    }

    /// The world box (`origin`, `size`) the object cube maps to.
    pub fn world_box(&self) -> ([f32; 3], [f32; 3]) {
        let h = self.world_size_m / 2.0;
        ([-h; 3], [self.world_size_m; 3])
    }
}

/// One rendered view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanFrame {
    /// The camera's intrinsics (the frame's size).
    pub intrinsics: Intrinsics,
    /// Camera-to-world pose (world = the metric frame of the module docs).
    pub pose: Pose,
    /// The rendered (and possibly noisy) depth.
    pub depth: DepthFrame,
}

/// The result of [`virtual_scan`].
#[derive(Debug, Clone)]
pub struct VirtualScan {
    /// The fused partial scan, `resolution³`, covering the object cube exactly, in the
    /// partial-scan convention (voxel units of this grid, clamped to ±3, `-inf`
    /// unknown).
    pub sdf: Grid<f32>,
    /// The cameras of the trajectory (world frame).
    pub cameras: Vec<Camera>,
    /// The rendered frames (empty unless [`ScanOptions::keep_frames`]).
    pub frames: Vec<ScanFrame>,
    /// Per-frame fusion statistics.
    pub stats: Vec<FrameStats>,
    /// Fraction of the mesh's surface area the cameras observe (see
    /// [`trajectory::observed_fraction`]).
    pub observed_fraction: f32,
    /// The world box of the grid (`origin`, `size`, metres).
    pub world_box: ([f32; 3], [f32; 3]),
}

impl VirtualScan {
    /// Number of known voxels (`sdf > −1`).
    pub fn known_count(&self) -> usize {
        self.sdf
            .data()
            .iter()
            .filter(|&&v| crate::conventions::is_known(v))
            .count()
    }
}

/// Virtually scans `mesh` (object frame, inside the cube `[0, 32]³`) along a random
/// trajectory and fuses the frames into a partial scan over the cube (see the module
/// docs). Deterministic for given options. Fails on invalid options or an empty or
/// invalid mesh.
pub fn virtual_scan(mesh: &Mesh, opts: &ScanOptions) -> Result<VirtualScan, ScanError> {
    opts.validate()?;
    mesh.validate()?;
    if mesh.is_empty() {
        return Err(ScanError::EmptyMesh);
    }
    let mut world = mesh.clone();
    world.normals.clear();
    for p in &mut world.positions {
        *p = opts.object_to_world(*p);
    }
    let (lo, hi) = world.bounds().ok_or(ScanError::EmptyMesh)?;
    let center = [
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    ];
    let half_diag =
        0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
    // A degenerate (point-like) mesh still gets a sensible camera distance.
    let radius = half_diag.max(opts.metres_per_unit());
    let intr = opts.intrinsics;
    let mut params = opts.trajectory;
    if opts.floor {
        let raise = |(lo, hi): (f32, f32)| {
            (
                lo.max(FLOOR_MIN_ELEVATION_DEG),
                hi.max(FLOOR_MIN_ELEVATION_DEG),
            )
        };
        params.low_elevation_deg = raise(params.low_elevation_deg);
        params.high_elevation_deg = raise(params.high_elevation_deg);
    }
    let poses = object_trajectory(center, radius, &intr, opts.views, opts.seed, &params)?;
    // The object alone: what the observed fraction is measured on.
    let object_renderer = DepthRenderer::new(&world)?;
    let renderer = if opts.floor {
        let mut scene = world.clone();
        scene.append(&floor_quad(
            center,
            lo[1],
            opts.world_size_m * FLOOR_SIDE_FACTOR,
        ));
        Some(DepthRenderer::new(&scene)?)
    } else {
        None
    };
    let renderer = renderer.as_ref().unwrap_or(&object_renderer);

    let (origin, size) = opts.world_box();
    let mut volume = TsdfVolume::new(origin, size, [opts.resolution; 3], TRUNCATION)?;
    volume.set_max_weight(opts.max_weight)?;
    let mut frames = Vec::new();
    let mut stats = Vec::with_capacity(poses.len());
    for (i, pose) in poses.iter().enumerate() {
        let mut z = renderer.render_metres(&intr, pose, opts.depth_max)?;
        let background: Vec<bool> = if opts.carve_background {
            z.iter().map(|d| d.is_infinite()).collect()
        } else {
            Vec::new()
        };
        if let Some(noise) = &opts.noise {
            let seed = Rng::derive(opts.seed, &[0x6e6f_6973, i as u64]).next_u64();
            noise.apply(&mut z, intr.width, intr.height, intr.fx, seed)?;
        }
        let frame = DepthFrame::from_metres(
            intr.width,
            intr.height,
            &z,
            opts.depth_scale,
            opts.depth_max,
        )?;
        let empty = if opts.carve_background {
            EmptyPixels::FreeWhere(&background)
        } else {
            EmptyPixels::Unknown
        };
        stats.push(volume.integrate_with(&frame, &intr, pose, empty)?);
        if opts.keep_frames {
            frames.push(ScanFrame {
                intrinsics: intr,
                pose: *pose,
                depth: frame,
            });
        }
    }
    let cameras: Vec<Camera> = poses
        .iter()
        .map(|&pose| Camera {
            intrinsics: intr,
            pose,
        })
        .collect();
    let vis = VisibilityOptions {
        depth_max: opts.depth_max,
        samples: opts.fraction_samples,
        seed: opts.seed,
    };
    let observed_fraction = trajectory::observed_fraction_with(renderer, &world, &cameras, &vis)?;
    Ok(VirtualScan {
        sdf: volume.to_sdf_grid(),
        cameras,
        frames,
        stats,
        observed_fraction,
        world_box: (origin, size),
    })
}

/// A horizontal square (two triangles, facing +y) of side `side` centred at
/// `(center.x, y, center.z)`: the floor of [`ScanOptions::floor`].
pub fn floor_quad(center: [f32; 3], y: f32, side: f32) -> Mesh {
    let h = 0.5 * side;
    let (cx, cz) = (center[0], center[2]);
    let mut m = Mesh::new();
    let a = m.push_vertex([cx - h, y, cz - h]);
    let b = m.push_vertex([cx + h, y, cz - h]);
    let c = m.push_vertex([cx + h, y, cz + h]);
    let d = m.push_vertex([cx - h, y, cz + h]);
    m.push_triangle(a, c, b);
    m.push_triangle(a, d, c);
    m
}

/// Fuses frames (each with its intrinsics and camera-to-world pose) into a partial-scan
/// grid of `dims` over the world box `origin + [0, size]` (metres), with the
/// conventional truncation of 3 voxels and empty pixels treated as unknown. Frames
/// are integrated one at a time, so memory stays at one volume.
pub fn fuse_frames<'a>(
    frames: impl IntoIterator<Item = &'a ScanFrame>,
    origin: [f32; 3],
    size: [f32; 3],
    dims: [usize; 3],
) -> Result<(Grid<f32>, FrameStats), ScanError> {
    let mut volume = TsdfVolume::new(origin, size, dims, TRUNCATION)?;
    let mut total = FrameStats::default();
    for f in frames {
        total += volume.integrate(&f.depth, &f.intrinsics, &f.pose)?;
    }
    Ok((volume.to_sdf_grid(), total))
}

#[cfg(test)]
mod tests;
