//! One completion, wire-independent: run the capture stage on the frames (if any) or the
//! TSDF floor stage on a ready scan ([`crate::capture::tsdf_floor`]), run the pipeline, turn the meshes back into the client's world and encode them. Runs on a blocking thread (see the server's `AppState::run`).

use std::sync::atomic::AtomicBool;

use super::decode::{EncodedMesh, FramesSpec, RawFrame, encode_mesh, fuse_frames};
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, tracing_otlp};

/// A stage finished: its metric and its trace span.
fn record_stage(name: &'static str, millis: f64) {
    prometheus::record_stage(name, millis);
    tracing_otlp::stage(name, millis);
}
use crate::capture::{Capture, EmptyDecision, FloorMode, FloorReport, WeakRemoval, WorldBox};
use crate::mesh::MeshFormat;
use crate::mesh::simplify::SimplifyReport;
use crate::pipeline::flow::{self, FlowError, FlowInput, FlowOptions};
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

/// Something that finished while a job runs: the flow's own progress events.
pub use crate::pipeline::flow::Progress as ProgressEvent;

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
    /// What the capture stage took empty depth pixels for (depth frames only).
    pub empty: Option<EmptyDecision>,
    /// Per level fused, the weakly supported observations turned unknown.
    pub weak: Vec<WeakRemoval>,
    /// What the simplification of `mesh` did (with `max_triangles`).
    pub simplification: Option<SimplifyReport>,
    /// How the mesh's vertices were coloured, when the frames carried colour images.
    pub color: Option<crate::mesh::color::PaintReport>,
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

/// Runs a job to the end through the library's one completion flow
/// ([`crate::pipeline::flow::run`]); `progress` hears of the fusion and of every stage as
/// it finishes (each is also recorded as a metric and a trace span).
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
    let input = match input {
        ScanInput::Scan { scan, floor } => FlowInput::Scan { scan, floor },
        ScanInput::Frames { spec, frames, path } => {
            FlowInput::Captured(fuse_frames(spec, &frames, max_frames, &path, cancel)?)
        }
        ScanInput::Fused(f) => FlowInput::Captured(f),
    };
    let flow = FlowOptions {
        cancel: Some(cancel),
        ..FlowOptions::default()
    };
    let done = flow::run(completer, input, &options, flow, &mut |p| {
        match p {
            ProgressEvent::Fused { millis, .. } => record_stage("fuse", *millis),
            ProgressEvent::Stage { name, millis } => record_stage(name, *millis),
        }
        progress(p.clone());
    })
    .map_err(|e| match e {
        FlowError::Cancelled => ApiError::new(ErrorKind::Timeout, "the request ran out of time"),
        // The TSDF floor stage's errors name the TSDF, as decoding does.
        FlowError::Floor(e) => super::decode::pipeline_error(e.into(), "tsdf"),
        FlowError::Pipeline(e) => e.into(),
        other => ApiError::internal(other.to_string()),
    })?;
    let completion = done.completion;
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
        timings: done.timings,
        known_voxels: done.known_voxels,
        frames: done.frames,
        floor: done.floor,
        estimated_box: done.estimated_box,
        empty: done.empty,
        weak: done.weak,
        simplification: completion.simplification,
        color: done.color,
    })
}
