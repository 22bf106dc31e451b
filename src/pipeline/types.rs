//! The pipeline's result types: [`Stage`] and its timing, [`Neighbour`],
//! [`Completion`], [`ModelInfo`].

use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::mesh::simplify::SimplifyReport;
use crate::surface::SurfaceReport;

/// A pipeline stage, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Heading estimate and turn into the canonical frame ([`crate::heading`]; only
    /// with [`HeadingMode::Estimate`]).
    Heading,
    /// Classifier on the partial scan → class probabilities.
    Classify,
    /// 3D-EPN → coarse complete DF at 32³.
    Predict,
    /// Classifier embedding of the prediction → k nearest database shapes.
    Retrieve,
    /// Patch synthesis to 64³.
    Synthesize64,
    /// Patch synthesis to 128³.
    Synthesize128,
    /// The answer's DFs turned back into the scan's frame and held to its observation,
    /// the neighbours' meshes turned (only with [`HeadingMode::Estimate`]).
    HeadingRestore,
    /// The completed DF signed ([`crate::surface`]) and meshed at its zero level (and
    /// the optional extra meshes).
    Mesh,
    /// The returned meshes put in GPU order, the final one first simplified when
    /// [`CompletionOptions::max_triangles`] asks for it ([`crate::mesh::simplify`]).
    Optimize,
}

impl Stage {
    /// All stages, in pipeline order.
    pub const ALL: [Stage; 9] = [
        Stage::Heading,
        Stage::Classify,
        Stage::Predict,
        Stage::Retrieve,
        Stage::Synthesize64,
        Stage::Synthesize128,
        Stage::HeadingRestore,
        Stage::Mesh,
        Stage::Optimize,
    ];

    /// The stage's name on the wire and in metrics.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Classify => "classify",
            Stage::Predict => "predict",
            Stage::Retrieve => "retrieve",
            Stage::Synthesize64 => "synthesize_64",
            Stage::Synthesize128 => "synthesize_128",
            Stage::Mesh => "mesh",
            Stage::Heading => "heading",
            Stage::HeadingRestore => "heading_restore",
            Stage::Optimize => "optimize",
        }
    }
}

/// How long one stage took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageTiming {
    /// The stage.
    pub stage: Stage,
    /// Wall time in milliseconds.
    pub millis: f64,
}

/// A retrieved database shape.
#[derive(Debug, Clone)]
pub struct Neighbour {
    /// Index in the database.
    pub index: usize,
    /// The shape's id.
    pub id: String,
    /// The shape's class.
    pub class: String,
    /// Euclidean distance between the embeddings.
    pub distance: f32,
    /// Its mesh at the requested resolution, when asked for (same frame as the result).
    pub mesh: Option<Mesh>,
}

/// The result of a completion.
#[derive(Debug, Clone)]
pub struct Completion {
    /// Resolution of [`Completion::df`] and [`Completion::mesh`].
    pub resolution: usize,
    /// The final mesh, in the client's world units when the scan had a frame, else in
    /// the object frame (the cube `[0, 32]³`).
    pub mesh: Mesh,
    /// The final unsigned DF at `resolution` (the scan's object frame, voxel units of
    /// that level), when asked for ([`CompletionOptions::include_df`]): what the paper's
    /// ℓ1 is taken on. After a heading turn it is the canonical answer turned back and
    /// held to the scan's observation at its level.
    pub df: Option<Grid<f32>>,
    /// The final signed DF at `resolution` (negative inside; [`crate::surface`]), with
    /// [`Completion::df`]: its zero level is [`Completion::mesh`].
    pub sdf: Option<Grid<f32>>,
    /// What signing the answer found (inside voxels, specks removed).
    pub surface: SurfaceReport,
    /// The coarse DF at 32³: the input's distances where observed, the EPN elsewhere.
    pub coarse_df: Grid<f32>,
    /// The coarse mesh, when asked for.
    pub coarse_mesh: Option<Mesh>,
    /// The input's observed surface, when asked for.
    pub input_mesh: Option<Mesh>,
    /// Class names with their probabilities, in the classifier's order.
    pub class_probabilities: Vec<(String, f32)>,
    /// The most probable class.
    pub class: String,
    /// The retrieved neighbours, nearest first.
    pub neighbours: Vec<Neighbour>,
    /// Per-stage wall times, in pipeline order.
    pub timings: Vec<StageTiming>,
    /// What the simplification of [`Completion::mesh`] did, when
    /// [`CompletionOptions::max_triangles`] asked for one.
    pub simplification: Option<SimplifyReport>,
}

impl Completion {
    /// The time of one stage, if it ran.
    pub fn stage_millis(&self, stage: Stage) -> Option<f64> {
        self.timings
            .iter()
            .find(|t| t.stage == stage)
            .map(|t| t.millis)
    }

    /// Sum of the stage times.
    pub fn total_millis(&self) -> f64 {
        self.timings.iter().map(|t| t.millis).sum()
    }
}

/// What a completer runs with (for `GET /v1/models` and logs).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelInfo {
    /// Class names, in the order of the class vector.
    pub classes: Vec<String>,
    /// Resolutions a completion can be asked for.
    pub resolutions: Vec<usize>,
    /// Shapes in the retrieval database.
    pub database_shapes: usize,
    /// Metadata of the EPN model (variant, width, …) and its file fingerprint.
    pub epn: std::collections::BTreeMap<String, String>,
    /// Metadata of the classifier and its file fingerprint.
    pub classifier: std::collections::BTreeMap<String, String>,
}
