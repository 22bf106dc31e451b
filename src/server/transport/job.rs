//! One completion, wire-independent: run the capture stage on the frames (if any) or the
//! TSDF floor stage on a ready scan ([`crate::capture::tsdf_floor`]), run the pipeline, turn the meshes back into the client's world and encode them. Runs on a blocking thread (see the server's `AppState::run`).

use std::sync::atomic::{AtomicBool, Ordering};

use super::decode::{EncodedMesh, FramesSpec, RawFrame, encode_mesh, fuse_frames};
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, tracing_otlp};

/// A stage finished: its metric and its trace span.
fn record_stage(name: &'static str, millis: f64) {
    prometheus::record_stage(name, millis);
    tracing_otlp::stage(name, millis);
}
use crate::capture::{
    Capture, FloorMode, FloorReport, UpAxis, WorldBox, mesh_to_client_world, remove_scan_floor,
};
use crate::mesh::MeshFormat;
use crate::mesh::simplify::SimplifyReport;
use crate::pipeline::{Completer, CompletionOptions, PartialScan};

/// The scan of a request, in whatever state the front end could bring it.
#[derive(Debug)]
pub enum ScanInput {
    /// A checked partial scan (TSDF or `.sdf` input) and its floor policy.
    Scan {
        /// The scan.
        scan: PartialScan,
        /// What to do about a floor in it ([`crate::capture::tsdf_floor`]).
        floor: FloorMode,
    },
    /// Depth frames still to be fused (`path` prefixes the frames' errors).
    Frames {
        /// What the frames share.
        spec: FramesSpec,
        /// The frames.
        frames: Vec<RawFrame>,
        /// Path of the frame list in errors (e.g. `frames.frames`).
        path: String,
    },
    /// Frames fused already (the gRPC stream).
    Fused(Capture),
}

/// A decoded completion request.
#[derive(Debug)]
pub struct Job {
    /// The scan.
    pub input: ScanInput,
    /// What to compute.
    pub options: CompletionOptions,
    /// How to encode the meshes.
    pub format: MeshFormat,
}

/// Something that finished while a job runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ProgressEvent {
    /// The depth frames were fused.
    Fused {
        /// Frames fused.
        frames: usize,
        /// Observed voxels.
        known_voxels: usize,
        /// Milliseconds spent.
        millis: f64,
    },
    /// A pipeline stage finished.
    Stage {
        /// Its name ([`crate::pipeline::Stage::name`]).
        name: &'static str,
        /// Milliseconds spent.
        millis: f64,
    },
}

/// A retrieved neighbour, ready for the wire.
#[derive(Debug, Clone)]
pub struct NeighbourOut {
    /// Index in the database.
    pub index: usize,
    /// Shape id.
    pub id: String,
    /// Class name.
    pub class: String,
    /// Embedding distance.
    pub distance: f32,
    /// Its mesh, when asked for.
    pub mesh: Option<EncodedMesh>,
}

/// The result of a job, ready for the wire.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Resolution of the mesh.
    pub resolution: usize,
    /// The format of every mesh.
    pub format: MeshFormat,
    /// The completed mesh.
    pub mesh: EncodedMesh,
    /// The coarse 32³ mesh, when asked for.
    pub coarse_mesh: Option<EncodedMesh>,
    /// The observed input surface, when asked for.
    pub input_mesh: Option<EncodedMesh>,
    /// The most probable class.
    pub class: String,
    /// Class probabilities in the classifier's order.
    pub class_probabilities: Vec<(String, f32)>,
    /// Retrieved shapes, nearest first.
    pub neighbours: Vec<NeighbourOut>,
    /// Stage name → milliseconds, in order (`fuse` first when frames were fused, `floor`
    /// first when a TSDF's floor was looked for).
    pub timings: Vec<(&'static str, f64)>,
    /// Observed voxels of the input.
    pub known_voxels: usize,
    /// Depth frames fused (0 for a TSDF input).
    pub frames: usize,
    /// The floor the capture stage removed from the frames, or the TSDF floor stage from
    /// the grid, if any.
    pub floor: Option<FloorReport>,
    /// The box the capture stage estimated (client's world), when none was given.
    pub estimated_box: Option<WorldBox>,
    /// What the simplification of `mesh` did (with `max_triangles`).
    pub simplification: Option<SimplifyReport>,
}

impl Outcome {
    /// The time of a stage, if it ran.
    pub fn stage_millis(&self, name: &str) -> Option<f64> {
        self.timings
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, m)| *m)
    }
}

fn check_cancel(cancel: &AtomicBool) -> Result<(), ApiError> {
    if cancel.load(Ordering::Relaxed) {
        return Err(ApiError::new(
            ErrorKind::Timeout,
            "the request ran out of time",
        ));
    }
    Ok(())
}

/// Runs a job to the end. `progress` hears of the fusion and of every stage as it
/// finishes.
pub fn execute(
    completer: &Completer,
    job: Job,
    max_frames: usize,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(ProgressEvent),
) -> Result<Outcome, ApiError> {
    let Job {
        input,
        options,
        format,
    } = job;
    let mut timings: Vec<(&'static str, f64)> = Vec::new();
    let fused = match input {
        ScanInput::Scan { scan, floor } => Err((scan, floor)),
        ScanInput::Frames { spec, frames, path } => {
            Ok(fuse_frames(spec, &frames, max_frames, &path, cancel)?)
        }
        ScanInput::Fused(f) => Ok(f),
    };
    let mut up = UpAxis::PosY;
    let floor;
    let mut estimated_box = None;
    let (scan, frames) = match fused {
        Ok(c) => {
            let millis = c.timings.total;
            record_stage("fuse", millis);
            timings.push(("fuse", millis));
            progress(ProgressEvent::Fused {
                frames: c.frames,
                known_voxels: c.known_voxels,
                millis,
            });
            up = c.up;
            floor = c.floor;
            estimated_box = c.estimated_box;
            (c.scan, c.frames)
        }
        Err((scan, mode)) => {
            let t0 = std::time::Instant::now();
            let (scan, removal) = remove_scan_floor(scan, mode)
                .map_err(|e| super::decode::pipeline_error(e, "tsdf"))?;
            if mode == FloorMode::Remove {
                let millis = t0.elapsed().as_secs_f64() * 1e3;
                record_stage("floor", millis);
                timings.push(("floor", millis));
                progress(ProgressEvent::Stage {
                    name: "floor",
                    millis,
                });
            }
            floor = removal.map(|r| r.report(scan.frame()));
            (scan, 0)
        }
    };
    check_cancel(cancel)?;
    let known_voxels = scan.known_voxels();
    let mut completion = completer.complete_with_progress(&scan, &options, &mut |t| {
        let name = t.stage.name();
        record_stage(name, t.millis);
        progress(ProgressEvent::Stage {
            name,
            millis: t.millis,
        });
    })?;
    check_cancel(cancel)?;
    // The scan's world is y-up; the client's may not be.
    mesh_to_client_world(up, &mut completion.mesh);
    for m in [&mut completion.coarse_mesh, &mut completion.input_mesh]
        .into_iter()
        .flatten()
    {
        mesh_to_client_world(up, m);
    }
    for n in &mut completion.neighbours {
        if let Some(m) = &mut n.mesh {
            mesh_to_client_world(up, m);
        }
    }
    timings.extend(
        completion
            .timings
            .iter()
            .map(|t| (t.stage.name(), t.millis)),
    );
    let neighbours = completion
        .neighbours
        .iter()
        .map(|n| NeighbourOut {
            index: n.index,
            id: n.id.clone(),
            class: n.class.clone(),
            distance: n.distance,
            mesh: n.mesh.as_ref().map(|m| encode_mesh(format, m)),
        })
        .collect();
    Ok(Outcome {
        resolution: completion.resolution,
        format,
        mesh: encode_mesh(format, &completion.mesh),
        coarse_mesh: completion
            .coarse_mesh
            .as_ref()
            .map(|m| encode_mesh(format, m)),
        input_mesh: completion
            .input_mesh
            .as_ref()
            .map(|m| encode_mesh(format, m)),
        class: completion.class,
        class_probabilities: completion.class_probabilities,
        neighbours,
        timings,
        known_voxels,
        frames,
        floor,
        estimated_box,
        simplification: completion.simplification,
    })
}
