//! The whole completion, stage by stage (docs/design.md §1):
//!
//! ```text
//! PartialScan (32³ TSDF) ─► classify ─► predict (3D-EPN) ─► retrieve (k-NN) ─►
//!     synthesize 64³ ─► synthesize 128³ ─► mesh (marching cubes at
//!     `conventions::mesh_iso_level`: 1 voxel at 32³, 1.5 at 64³, 2 at 128³) ─►
//!     optimize (simplified to `max_triangles` when asked; every mesh in GPU order)
//! ```
//!
//! The faithfulness contract (docs/design.md §5a) holds at every level: the 3D-EPN's
//! prediction is composed with the observed voxels at 32³ ([`compose_prediction`]),
//! and each synthesis level is constrained by what the scan observed there
//! ([`observed_level`]: the scan's own observation of that level when depth frames were
//! fused at it, else its coarser one resampled; see [`crate::observation`]). The
//! neighbours come from the classes the [`ClassFilter`] allows for the class
//! probabilities ([`DEFAULT_CLASS_FILTER`]).
//!
//! The folder, one job a file: `error` ([`PipelineError`]), `options`
//! ([`CompletionOptions`], [`ClassFilter`]), `types` ([`Stage`], [`Completion`], …),
//! `completer` ([`Completer`]: models, database, the single stages), `retrieve` (stage 3),
//! `complete` (one completion of a scan, stage by stage), `flow` (the one completion flow
//! from a TSDF or a capture to the finished answer: [`flow::run`], which the server, the
//! CLI and `eval` call) and `stage_files` (`complete --stages`).
//!
//! [`Completer`] owns the models (and, once opened with one, the shape database); it is
//! `Send + Sync` and meant to be shared behind an `Arc` by the CLI, the evaluation and the
//! service. It knows nothing of HTTP or gRPC: the server translates wire formats into a
//! [`PartialScan`] and [`CompletionOptions`] and a [`Completion`] back.

mod complete;
mod completer;
mod error;
pub mod flow;
mod options;
mod retrieve;
mod stage_files;
#[cfg(test)]
mod tests;
mod types;

pub use complete::finish_mesh;
use complete::to_frame;
pub use completer::{CLASSIFIER_FILE, CLASSIFY_SHIFTS, Completer, CompleterConfig, EPN_FILE};
pub use error::PipelineError;
pub use flow::{Finished, FlowError, FlowInput, FlowOptions, Progress};
pub use options::{ClassFilter, CompletionOptions, DEFAULT_CLASS_FILTER, MAX_K};
pub use stage_files::write_stage_files;
pub use types::{Completion, ModelInfo, Neighbour, Stage, StageTiming};
// The scan and its observation live in `observation` (below every stage); re-exported
// here because every caller of the pipeline needs them.
pub use crate::observation::{PartialScan, observed_level, observed_surface};
