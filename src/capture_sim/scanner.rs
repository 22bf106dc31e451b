//! [`CaptureScanner`]: the training pairs' scans made by the service's own capture
//! stage (`dataset --capture-mix`). Per scan the conditions are drawn from the mix
//! ([`super::draw_conditions`], stream `Rng::derive(model_key, [seed, t, redraw,
//! TAG])`), the mesh is rendered ([`super::render`]) and the frames go through
//! [`crate::capture::capture`] as the server runs it (floor removal, box estimation,
//! the empty-pixel decision, fusion). The stored input is the capture's 32³ TSDF, in
//! the frame the capture stage chose (the one the server hands to the models); its
//! target is the exact DF of the true mesh in that same frame, unless the frame is the
//! model's own object frame at its canonical heading (then the model's `df` is it). A
//! capture the stage refuses (say, too few readings to estimate a box from a single
//! view of a thin lamp) is drawn again from the next stream, at most [`MAX_REDRAWS`]
//! times.

use anyhow::{Result, bail};

use super::{draw_conditions, render};
use crate::conventions::{COARSE_DIM, FRAME_SIZE, ObjectFrame};
use crate::datagen::{MadeScan, Scanner};
use crate::dataset::{CaptureMix, EmptyKind};
use crate::mesh::Mesh;
use crate::rng::Rng;

/// Draws of one scan the capture stage may refuse before the model fails.
pub const MAX_REDRAWS: u32 = 8;

const TAG: u64 = 0x6361_7074_7572_6521;

/// Scans made by the capture stage under conditions drawn from `mix`.
#[derive(Debug, Clone)]
pub struct CaptureScanner {
    pub mix: CaptureMix,
}

impl CaptureScanner {
    /// A scanner on `mix`, checked.
    pub fn new(mix: CaptureMix) -> Result<Self> {
        mix.validate().map_err(anyhow::Error::msg)?;
        Ok(CaptureScanner { mix })
    }
}

/// Whether `frame` is the object frame of a mesh rendered in a cube of side `side_m`
/// centred at the origin (within float rounding).
fn is_object_frame(frame: &ObjectFrame, side_m: f32) -> bool {
    let scale = FRAME_SIZE / side_m;
    (frame.scale / scale - 1.0).abs() < 1e-5
        && frame.world_center.iter().all(|c| c.abs() < 1e-5 * side_m)
}

impl Scanner for CaptureScanner {
    fn mix(&self) -> Option<CaptureMix> {
        Some(self.mix.clone())
    }

    fn scan(
        &self,
        mesh: &Mesh,
        model_key: u64,
        seed: u64,
        t: usize,
        resolution: usize,
    ) -> Result<MadeScan> {
        if resolution != COARSE_DIM {
            bail!("a capture-stage dataset is made at {COARSE_DIM}³, not {resolution}³");
        }
        let mut why = String::new();
        for redraw in 0..=MAX_REDRAWS {
            let mut rng = Rng::derive(model_key, &[seed, t as u64, redraw as u64, TAG]);
            let (c, mut record) = draw_conditions(&self.mix, &mut rng);
            let sim = render(mesh, &c)?;
            let done = match crate::capture::capture(&sim.spec, &sim.frames, None) {
                Ok(d) => d,
                Err(e) => {
                    why = e.to_string();
                    continue;
                }
            };
            let frame = *done.scan.frame().expect("a capture has a frame");
            let target = if c.yaw_degrees == 0.0 && is_object_frame(&frame, c.scan.world_size_m) {
                None
            } else {
                let mut m = sim.world_mesh.clone();
                m.normals.clear();
                for p in &mut m.positions {
                    *p = frame.to_object(*p);
                }
                Some(crate::geometry::exact_df(&m, COARSE_DIM)?)
            };
            record.redraws = redraw;
            record.floor_removed = done.floor.is_some();
            record.empty_applied = match done.empty.applied {
                crate::capture::EmptyMode::Free => EmptyKind::Free,
                _ => EmptyKind::Unknown,
            };
            return Ok(MadeScan {
                sdf: done.scan.sdf().clone(),
                target,
                conditions: Some(record),
            });
        }
        bail!(
            "the capture stage refused {} draws of conditions, the last: {why}",
            MAX_REDRAWS + 1
        )
    }
}
