//! Simulated captures: depth frames of a mesh rendered under given capture conditions
//! ([`Conditions`]: camera, noise, floor, heading, views, box, empty-pixel policy) into
//! the capture stage's input ([`crate::capture::CaptureSpec`] + frames), exactly what a
//! client would send. Two users: `eval --frames` (its capture styles) and the training
//! pairs made by the service's own capture stage ([`CaptureScanner`], `dataset
//! --capture-mix`: conditions drawn from a [`crate::dataset::CaptureMix`] per scan,
//! see `mix.rs`).
//!
//! The world is the one of [`crate::scan::virtual_scan`]: the object cube `[0, 32]³`
//! mapped to a metric cube of side `scan.world_size_m` centred at the origin, y up.
//! With a yaw the mesh is first turned about +y and fitted into the object frame
//! again (as `dataset --heading random` does), so its own grid box is still that cube.
//! Boxes ([`BoxChoice`]): `Given` sends that cube (the object's bounds with the
//! 3-voxel margin, so the capture's grid is the object frame), `Loose` a larger cube,
//! shifted, that still holds the object, `Estimated` none.

mod mix;
mod scanner;

pub use mix::{draw_conditions, phone_intrinsics, standard_mix};
pub use scanner::CaptureScanner;

use anyhow::{Context, Result};

use crate::capture::{CaptureFrame, CaptureSpec, Depth, EmptyMode, FloorMode, WorldBox};
use crate::conventions::LEVELS;
use crate::mesh::Mesh;
use crate::scan::{ScanOptions, VirtualScan, virtual_scan};

/// Which box a simulated capture is sent with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoxChoice {
    /// The object's own grid box.
    Given,
    /// That cube scaled by `scale` (> 1) about its centre, then moved by `shift`
    /// (metres per axis).
    Loose { scale: f32, shift: [f32; 3] },
    /// No box: the capture stage estimates it.
    Estimated,
}

/// Everything a simulated capture is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    /// The renderer's options: views, trajectory seed, camera, noise, floor, metric
    /// size, depth scale and range (`keep_frames` is forced on).
    pub scan: ScanOptions,
    /// The object's turn about +y (degrees; 0 leaves the mesh as it is).
    pub yaw_degrees: f32,
    /// The box sent.
    pub boxed: BoxChoice,
    /// The empty-pixel policy sent.
    pub empty: EmptyMode,
    /// The levels the capture stage fuses (ascending from 32).
    pub levels: Vec<usize>,
}

impl Conditions {
    /// The conditions of a plain capture: `scan`'s rendering, no turn, the box given,
    /// the default empty-pixel policy, every level.
    pub fn new(scan: ScanOptions) -> Self {
        Conditions {
            scan,
            yaw_degrees: 0.0,
            boxed: BoxChoice::Given,
            empty: EmptyMode::default(),
            levels: LEVELS.to_vec(),
        }
    }
}

/// A rendered capture, ready for [`crate::capture::capture`].
#[derive(Debug, Clone)]
pub struct SimulatedCapture {
    /// The rendering (its frames, cameras and the object cube's world box).
    pub rendered: VirtualScan,
    /// The spec a client would send.
    pub spec: CaptureSpec,
    /// The frames a client would send.
    pub frames: Vec<CaptureFrame>,
    /// The mesh as rendered, in the object frame (turned and fitted again with a yaw).
    pub mesh: Mesh,
    /// The same in the world (metres): the truth.
    pub world_mesh: Mesh,
}

/// Renders `mesh` (object frame) under `c` (see the module docs).
pub fn render(mesh: &Mesh, c: &Conditions) -> Result<SimulatedCapture> {
    let mut mesh = mesh.clone();
    if c.yaw_degrees != 0.0 {
        mesh.rotate_yaw(c.yaw_degrees.to_radians());
        mesh.normalize_to_object_frame()
            .context("fitting the turned mesh")?;
    }
    let opts = ScanOptions {
        keep_frames: true,
        ..c.scan.clone()
    };
    let rendered = virtual_scan(&mesh, &opts).context("rendering the frames")?;
    let (origin, size) = rendered.world_box;
    let world_box = match c.boxed {
        BoxChoice::Given => Some(WorldBox { origin, size }),
        BoxChoice::Loose { scale, shift } => Some(WorldBox {
            origin: std::array::from_fn(|a| origin[a] + 0.5 * size[a] * (1.0 - scale) + shift[a]),
            size: size.map(|s| s * scale),
        }),
        BoxChoice::Estimated => None,
    };
    let mut spec = CaptureSpec::new(opts.intrinsics);
    spec.depth_scale = opts.depth_scale;
    spec.depth_max = opts.depth_max;
    spec.empty = c.empty;
    spec.floor = FloorMode::Remove;
    spec.world_box = world_box;
    spec.levels = c.levels.clone();
    let frames = rendered
        .frames
        .iter()
        .map(|f| CaptureFrame {
            depth: Depth::Raw(f.depth.depth.clone()),
            pose: f.pose,
            color: None,
        })
        .collect();
    let mut world_mesh = mesh.clone();
    for p in &mut world_mesh.positions {
        *p = opts.object_to_world(*p);
    }
    Ok(SimulatedCapture {
        rendered,
        spec,
        frames,
        mesh,
        world_mesh,
    })
}

#[cfg(test)]
mod tests;
