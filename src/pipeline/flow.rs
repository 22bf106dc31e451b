//! The one completion flow, from what a caller brings to the finished answer:
//!
//! ```text
//! FlowInput::Scan (TSDF) ─► floor stage (capture::remove_scan_floor) ─┐
//! FlowInput::Captured (frames fused by the capture stage) ────────────┤
//!                                                                      ▼
//!   Completer::complete_with_progress (heading, classify, predict, retrieve,
//!   synthesize, mesh, optimize) ─► optional re-mesh at `iso` ─► colour (a capture
//!   with colour images: the final mesh's vertices from the fused colour,
//!   `mesh::color::paint`) ─► meshes into the client's world (up axis) ─► optional
//!   stage files ─► Finished
//! ```
//!
//! The colour comes last, on the final vertices (after the simplification and the GPU
//! order, and after the heading stage turned the answer back into the scan's frame,
//! where the fused colour lives), so no stage before it carries colours.
//!
//! The server's job, the CLI's `complete` and `eval` all call [`run`] and add only their
//! edge: decoding and encoding the wire, reading and writing files, scoring. A change
//! to the flow is made here once.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::capture::{
    Capture, EmptyDecision, FloorMode, FloorReport, TsdfFloorRemoval, UpAxis, WeakRemoval,
    WorldBox, mesh_to_client_world, remove_scan_floor,
};
use crate::mesh::color::{PaintReport, paint};
use crate::mesh::isosurface::marching_cubes_in_frame;
use crate::observation::PartialScan;

use super::{Completer, Completion, CompletionOptions, PipelineError, finish_mesh};

/// What a completion starts from.
#[derive(Debug)]
pub enum FlowInput {
    /// A checked partial scan (TSDF or `.sdf` input) and what to do about a floor in it
    /// ([`crate::capture::tsdf_floor`]).
    Scan {
        /// The scan.
        scan: PartialScan,
        /// The floor policy.
        floor: FloorMode,
    },
    /// Depth frames fused by the capture stage ([`crate::capture::capture`]); the floor
    /// was handled there.
    Captured(Capture),
}

/// How the flow runs, beyond [`CompletionOptions`].
#[derive(Debug, Clone, Copy, Default)]
pub struct FlowOptions<'a> {
    /// Mesh the final DF again at this level (voxels, in `(0, 3)`) instead of
    /// [`crate::conventions::mesh_iso_level`]; then simplified as the options ask.
    pub iso: Option<f32>,
    /// Write the stage files ([`super::write_stage_files`]) into this folder.
    pub stage_files: Option<&'a Path>,
    /// Checked before and after the completion: when set, the flow stops with
    /// [`FlowError::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
}

/// Something that finished while the flow runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// The depth frames were fused (reported for a [`FlowInput::Captured`] input).
    Fused {
        /// Frames fused.
        frames: usize,
        /// Observed voxels.
        known_voxels: usize,
        /// Milliseconds spent.
        millis: f64,
    },
    /// A stage finished: `floor` (TSDF input with [`FloorMode::Remove`]) or a pipeline
    /// stage ([`super::Stage::name`]).
    Stage {
        /// Its name.
        name: &'static str,
        /// Milliseconds spent.
        millis: f64,
    },
}

/// Errors of the flow.
#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    /// The pipeline failed (or the input was invalid: [`PipelineError::InvalidInput`]).
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// The TSDF floor stage failed on the scan (a 4xx when the scan is malformed).
    #[error(transparent)]
    Floor(crate::observation::ObservationError),
    /// [`FlowOptions::cancel`] was set.
    #[error("cancelled")]
    Cancelled,
    /// Writing the stage files failed.
    #[error("writing the stage files: {0}")]
    StageFiles(String),
}

/// A finished completion and what the flow learnt on the way.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The completion; every mesh in the client's world (its box's units and up axis).
    pub completion: Completion,
    /// The scan the completion started from (after the floor stage).
    pub scan: PartialScan,
    /// Stage name → milliseconds, in order: `fuse` first when frames were fused, `floor`
    /// first when a TSDF's floor was looked for, then the pipeline's stages.
    pub timings: Vec<(&'static str, f64)>,
    /// Observed voxels of the scan at 32³.
    pub known_voxels: usize,
    /// Depth frames fused (0 for a TSDF input).
    pub frames: usize,
    /// The floor removed (by the capture stage, or the TSDF floor stage), in the
    /// client's world.
    pub floor: Option<FloorReport>,
    /// The TSDF floor stage's removal (grid units and voxel counts), for a TSDF input.
    pub tsdf_floor: Option<TsdfFloorRemoval>,
    /// The box the capture stage estimated, when none was given.
    pub estimated_box: Option<WorldBox>,
    /// What the capture stage took empty depth pixels for (`None` for a TSDF input).
    pub empty: Option<EmptyDecision>,
    /// Per level fused, the weakly supported observations the capture stage turned
    /// unknown (empty for a TSDF input, or when kept).
    pub weak: Vec<WeakRemoval>,
    /// The client's up axis.
    pub up: UpAxis,
    /// How the final mesh's vertices were coloured, when the capture carried colour
    /// images (`None` otherwise, and the mesh has no colours).
    pub color: Option<PaintReport>,
}

fn check_cancel(cancel: Option<&AtomicBool>) -> Result<(), FlowError> {
    match cancel {
        Some(c) if c.load(Ordering::Relaxed) => Err(FlowError::Cancelled),
        _ => Ok(()),
    }
}

/// Runs one completion from `input` to the finished answer (see the module docs);
/// `progress` hears of the fusion and of every stage as it finishes.
pub fn run(
    completer: &Completer,
    input: FlowInput,
    options: &CompletionOptions,
    flow: FlowOptions<'_>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Finished, FlowError> {
    // Checked before any work: a bad level must not cost a completion.
    if let Some(level) = flow.iso
        && !(level > 0.0 && level < crate::conventions::TRUNCATION)
    {
        return Err(PipelineError::InvalidInput(format!(
            "iso: must be in (0, 3) voxels, got {level}"
        ))
        .into());
    }
    let mut timings: Vec<(&'static str, f64)> = Vec::new();
    let mut report = |p: Progress, timings: &mut Vec<(&'static str, f64)>| {
        match &p {
            Progress::Fused { millis, .. } => timings.push(("fuse", *millis)),
            Progress::Stage { name, millis } => timings.push((name, *millis)),
        }
        progress(&p);
    };
    let mut weak = Vec::new();
    let mut fused_color = None;
    let (scan, frames, floor, tsdf_floor, estimated_box, empty, up) = match input {
        FlowInput::Captured(c) => {
            let p = Progress::Fused {
                frames: c.frames,
                known_voxels: c.known_voxels,
                millis: c.timings.total,
            };
            report(p, &mut timings);
            let (boxed, empty) = (c.estimated_box, Some(c.empty));
            weak = c.weak;
            fused_color = c.color;
            (c.scan, c.frames, c.floor, None, boxed, empty, c.up)
        }
        FlowInput::Scan { scan, floor: mode } => {
            let t0 = Instant::now();
            let (scan, removal) = remove_scan_floor(scan, mode).map_err(FlowError::Floor)?;
            if mode == FloorMode::Remove {
                let millis = t0.elapsed().as_secs_f64() * 1e3;
                report(
                    Progress::Stage {
                        name: "floor",
                        millis,
                    },
                    &mut timings,
                );
            }
            let floor = removal.as_ref().map(|r| r.report(scan.frame()));
            (scan, 0, floor, removal, None, None, UpAxis::PosY)
        }
    };
    check_cancel(flow.cancel)?;
    let known_voxels = scan.known_voxels();
    // A re-mesh at another level and the stage files need the final DF.
    let with_df;
    let options = if (flow.iso.is_some() || flow.stage_files.is_some()) && !options.include_df {
        with_df = CompletionOptions {
            include_df: true,
            ..options.clone()
        };
        &with_df
    } else {
        options
    };
    let mut completion = completer.complete_with_progress(&scan, options, &mut |t| {
        let p = Progress::Stage {
            name: t.stage.name(),
            millis: t.millis,
        };
        report(p, &mut timings);
    })?;
    check_cancel(flow.cancel)?;
    if let Some(level) = flow.iso {
        let frame = scan.frame().copied();
        let df = completion.df.as_ref().ok_or_else(|| {
            PipelineError::Internal("the completion returned no DF to re-mesh".into())
        })?;
        let remeshed = super::to_frame(marching_cubes_in_frame(df, level), frame.as_ref());
        let budget = options.simplification()?;
        (completion.mesh, completion.simplification) = finish_mesh(&remeshed, budget.as_ref())?;
    }
    let color = match (&fused_color, scan.frame()) {
        (Some(grid), Some(frame)) => {
            let per_unit = grid.dims()[0] as f32 / crate::conventions::FRAME_SIZE;
            let (_, report) = paint(&mut completion.mesh, grid, |p| {
                frame.to_object(p).map(|v| v * per_unit)
            });
            Some(report)
        }
        _ => None,
    };
    // The scan's world is y-up; the client's may not be.
    for m in [&mut completion.coarse_mesh, &mut completion.input_mesh]
        .into_iter()
        .flatten()
        .chain(std::iter::once(&mut completion.mesh))
        .chain(
            completion
                .neighbours
                .iter_mut()
                .filter_map(|n| n.mesh.as_mut()),
        )
    {
        mesh_to_client_world(up, m);
    }
    if let Some(dir) = flow.stage_files {
        super::write_stage_files(dir, &scan, &completion)
            .map_err(|e| FlowError::StageFiles(format!("{}: {e}", dir.display())))?;
    }
    Ok(Finished {
        completion,
        scan,
        timings,
        known_voxels,
        frames,
        floor,
        tsdf_floor,
        estimated_box,
        empty,
        weak,
        up,
        color,
    })
}
