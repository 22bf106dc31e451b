//! The whole completion, stage by stage (DESIGN.md §1):
//!
//! ```text
//! PartialScan (32³ TSDF) ─► classify ─► predict (3D-EPN) ─► retrieve (k-NN) ─►
//!     synthesize 64³ ─► synthesize 128³ ─► mesh (marching cubes at
//!     `conventions::mesh_iso_level`: 1 voxel at 32³, 1.5 at 64³, 2 at 128³) ─►
//!     optimize (simplified to `max_triangles` when asked; every mesh in GPU order)
//! ```
//!
//! The faithfulness contract (DESIGN.md §5a) holds at every level: the 3D-EPN's
//! prediction is composed with the observed voxels at 32³ ([`compose_prediction`]),
//! and each synthesis level is constrained by what the scan observed there
//! ([`observed_level`]: the scan's own observation of that level when depth frames were
//! fused at it, else its coarser one resampled; see [`crate::observation`]). The
//! neighbours come from the classes the [`ClassFilter`] allows for the class
//! probabilities ([`DEFAULT_CLASS_FILTER`]).
//!
//! [`Completer`] owns the models (and, once opened with one, the shape database); it is
//! `Send + Sync` and meant to be shared behind an `Arc` by the CLI, the evaluation and the
//! service. It knows nothing of HTTP or gRPC: the server translates wire formats into a
//! [`PartialScan`] and [`CompletionOptions`] and a [`Completion`] back.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::conventions::{CLASSES, COARSE_DIM, ISO_LEVEL, LEVELS, ObjectFrame, TRUNCATION};
use crate::database::{Database, DatabaseError};
use crate::grid::{Grid, Pyramid};
use crate::heading::{HeadingMode, HeadingSearch};
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes_in_frame;
use crate::mesh::simplify::{
    BudgetError, DEFAULT_MAX_ERROR, Simplification, SimplifyReport, optimize,
};
use crate::model::{ClassifierModel, EpnModel, ModelError, compose_prediction};
use crate::observation::ObservedLevel;
use crate::synthesis::{SynthesisError, SynthesisOptions, synthesize_level_observed};

/// File names of the models inside a models directory.
pub const CLASSIFIER_FILE: &str = "classifier.onnx";

/// The shifts (voxels) of the classify stage's optional test-time augmentation
/// ([`Completer::with_class_tta`]): one voxel along each axis, both ways; the best of
/// three shift sets on the validation splits (docs/eval.md, "Class test-time
/// augmentation").
pub const CLASSIFY_SHIFTS: [[isize; 3]; 6] = [
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
];
/// See [`CLASSIFIER_FILE`].
pub const EPN_FILE: &str = "epn.onnx";

/// Errors of a completion. [`PipelineError::InvalidInput`] is the caller's fault (a 4xx
/// on the wire); everything else is the service's.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The request is malformed: the message names what is wrong.
    #[error("{0}")]
    InvalidInput(String),
    /// A model failed to load or run.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The shape database failed to open or read.
    #[error("database: {0}")]
    Database(#[from] DatabaseError),
    /// The synthesis failed.
    #[error("synthesis: {0}")]
    Synthesis(#[from] SynthesisError),
    /// Anything else that went wrong inside the pipeline.
    #[error("{0}")]
    Internal(String),
}

/// A partial scan ready for completion: a 32³ truncated signed distance field in the
/// conventions of [`crate::conventions`] (positive = observed free space, unknown
/// voxels negative or −∞), and the frame mapping the object frame to the client's world
/// units when the client gave one.
#[derive(Debug, Clone)]
pub struct PartialScan {
    sdf: Grid<f32>,
    /// Observations of the same box at finer levels (64³, 128³), ascending: TSDFs in
    /// the same sign convention, distances in voxels of their own level (depth-frame
    /// input fused at every level; a TSDF input has none).
    fine: Vec<Grid<f32>>,
    frame: Option<ObjectFrame>,
}

impl PartialScan {
    /// Checks a TSDF: dims must be 32³ and no value NaN or +∞ (−∞ means unknown).
    pub fn new(sdf: Grid<f32>, frame: Option<ObjectFrame>) -> Result<Self, PipelineError> {
        let d = COARSE_DIM;
        if sdf.dims() != [d, d, d] {
            return Err(PipelineError::InvalidInput(format!(
                "dims: the TSDF must be {d}×{d}×{d}, got {:?}",
                sdf.dims()
            )));
        }
        check_tsdf_values(&sdf, "data")?;
        Ok(Self {
            sdf,
            fine: Vec::new(),
            frame,
        })
    }

    /// Adds an observation of the same box at a finer level (64³ or 128³: the depth
    /// frames fused again at that resolution), distances in that level's voxels. The
    /// synthesis keeps it as the constraint of its level (DESIGN.md §5a). An
    /// observation of a level given twice replaces the first.
    pub fn with_observation(mut self, sdf: Grid<f32>) -> Result<Self, PipelineError> {
        let dims = sdf.dims();
        let dim = dims[0];
        if dims != [dim; 3] || !LEVELS[1..].contains(&dim) {
            return Err(PipelineError::InvalidInput(format!(
                "dims: a fine observation must be one of {:?} per side (a cube), got {dims:?}",
                &LEVELS[1..]
            )));
        }
        check_tsdf_values(&sdf, "data")?;
        self.fine.retain(|g| g.dims()[0] != dim);
        self.fine.push(sdf);
        self.fine.sort_by_key(|g| g.dims()[0]);
        Ok(self)
    }

    /// The TSDF.
    pub fn sdf(&self) -> &Grid<f32> {
        &self.sdf
    }

    /// The observation at `dim` voxels per side: the 32³ TSDF for 32, a fused finer
    /// level when the scan has one ([`PartialScan::with_observation`]).
    pub fn observation(&self, dim: usize) -> Option<&Grid<f32>> {
        if dim == COARSE_DIM {
            return Some(&self.sdf);
        }
        self.fine.iter().find(|g| g.dims()[0] == dim)
    }

    /// The finest level observed (32 for a TSDF input).
    pub fn finest_observed(&self) -> usize {
        self.fine.last().map_or(COARSE_DIM, |g| g.dims()[0])
    }

    /// The world frame, if any.
    pub fn frame(&self) -> Option<&ObjectFrame> {
        self.frame.as_ref()
    }

    /// Number of observed (known) voxels.
    pub fn known_voxels(&self) -> usize {
        self.sdf
            .data()
            .iter()
            .filter(|&&v| crate::conventions::is_known(v))
            .count()
    }
}

/// What to compute and return.
#[derive(Debug, Clone, PartialEq)]
pub struct CompletionOptions {
    /// Resolution of the final DF and mesh: 32 (EPN only), 64 or 128.
    pub resolution: usize,
    /// Also return the mesh of the coarse (32³) EPN result.
    pub include_coarse: bool,
    /// Also return the meshes of the retrieved neighbours (their ids always come back).
    pub include_neighbours: bool,
    /// Also return the observed surface of the input.
    pub include_input: bool,
    /// Neighbours to retrieve (the paper uses 3).
    pub k: usize,
    /// Simplify the final mesh to at most this many triangles
    /// ([`crate::mesh::simplify`]; `MIN_TRIANGLES..=MAX_TRIANGLES` there). `None`: the
    /// marching-cubes mesh as it is (every returned mesh is put in GPU order either way).
    pub max_triangles: Option<usize>,
    /// The simplification's error bound, relative to the mesh's extent (`None`:
    /// [`crate::mesh::simplify::DEFAULT_MAX_ERROR`]); only with `max_triangles`.
    pub max_simplify_error: Option<f32>,
}

impl Default for CompletionOptions {
    fn default() -> Self {
        Self {
            resolution: 128,
            include_coarse: false,
            include_neighbours: false,
            include_input: false,
            k: 3,
            max_triangles: None,
            max_simplify_error: None,
        }
    }
}

/// The retrieval's class filter unless a completer is given another: `predicted` and
/// `mass:0.8` measured alike on the validation split and better than `any` (the table in
/// [`crate::synthesis`]); the mass rule also admits a close second class.
pub const DEFAULT_CLASS_FILTER: ClassFilter = ClassFilter::Mass(0.8);

/// Largest `k` a request may ask for.
pub const MAX_K: usize = 10;

impl CompletionOptions {
    /// Checks the options; the message names the field.
    pub fn validate(&self) -> Result<(), PipelineError> {
        if !LEVELS.contains(&self.resolution) {
            return Err(PipelineError::InvalidInput(format!(
                "resolution: must be one of {LEVELS:?}, got {}",
                self.resolution
            )));
        }
        if self.k == 0 || self.k > MAX_K {
            return Err(PipelineError::InvalidInput(format!(
                "k: must be between 1 and {MAX_K}, got {}",
                self.k
            )));
        }
        self.simplification()?;
        Ok(())
    }

    /// The checked simplification budget of the final mesh, if one was asked for.
    pub fn simplification(&self) -> Result<Option<Simplification>, PipelineError> {
        let Some(max_triangles) = self.max_triangles else {
            if let Some(e) = self.max_simplify_error {
                return Err(PipelineError::InvalidInput(format!(
                    "max_simplify_error: only applies with max_triangles, got {e} without it"
                )));
            }
            return Ok(None);
        };
        let max_error = self.max_simplify_error.unwrap_or(DEFAULT_MAX_ERROR);
        Simplification::new(max_triangles, max_error)
            .map(Some)
            .map_err(|e| {
                let field = match e {
                    BudgetError::MaxTriangles(_) => "max_triangles",
                    BudgetError::MaxError(_) => "max_simplify_error",
                };
                PipelineError::InvalidInput(format!("{field}: {e}"))
            })
    }
}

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
    /// Isosurface extraction (and the optional extra meshes).
    Mesh,
    /// The answer turned back into the scan's frame (only with
    /// [`HeadingMode::Estimate`]).
    HeadingRestore,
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
        Stage::Mesh,
        Stage::HeadingRestore,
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
    /// The final DF at `resolution` (object frame, voxel units of that level).
    pub df: Grid<f32>,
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

/// Where a completer finds its models and database.
#[derive(Debug, Clone)]
pub struct CompleterConfig {
    /// Directory holding `classifier.onnx` and `epn.onnx`.
    pub models_dir: PathBuf,
    /// Directory of the shape database (`database.json` + `database.bin`).
    pub database_dir: PathBuf,
}

/// The completion pipeline; see the module docs.
pub struct Completer {
    classifier: ClassifierModel,
    epn: EpnModel,
    classes: Vec<String>,
    info: ModelInfo,
    database: Option<Database>,
    synthesis: SynthesisOptions,
    retrieval: ClassFilter,
    heading: HeadingMode,
    heading_search: HeadingSearch,
    /// Whether the classify stage averages over shifted scans ([`Self::with_class_tta`]).
    class_tta: bool,
}

/// Which database classes the neighbours may come from (DESIGN.md §5a: "neighbours
/// come from the predicted class").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClassFilter {
    /// The nearest shapes of any class (the paper's retrieval).
    Any,
    /// Only shapes of the most probable class.
    Predicted,
    /// Only shapes of the most probable classes that together hold at least this share
    /// of the probability (in `(0, 1]`).
    Mass(f32),
}

impl ClassFilter {
    /// The class indices allowed for these class probabilities (all of them for
    /// [`ClassFilter::Any`]).
    pub fn allowed(&self, probs: &[f32]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..probs.len()).collect();
        order.sort_by(|&a, &b| probs[b].total_cmp(&probs[a]).then(a.cmp(&b)));
        match *self {
            ClassFilter::Any => (0..probs.len()).collect(),
            ClassFilter::Predicted => order.into_iter().take(1).collect(),
            ClassFilter::Mass(m) => {
                let mut sum = 0.0;
                let mut out = Vec::new();
                for c in order {
                    out.push(c);
                    sum += probs[c];
                    if sum >= m {
                        break;
                    }
                }
                out
            }
        }
    }
}

impl std::str::FromStr for ClassFilter {
    type Err = String;

    /// `any`, `predicted` or `mass:P` (e.g. `mass:0.8`).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "any" => Ok(ClassFilter::Any),
            "predicted" => Ok(ClassFilter::Predicted),
            _ => match s.strip_prefix("mass:").map(str::parse::<f32>) {
                Some(Ok(m)) if m > 0.0 && m <= 1.0 => Ok(ClassFilter::Mass(m)),
                _ => Err(format!(
                    "retrieval class filter: expected any, predicted or mass:P with P in (0, 1], got {s:?}"
                )),
            },
        }
    }
}

impl std::fmt::Debug for Completer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Completer")
            .field("classes", &self.classes)
            .finish_non_exhaustive()
    }
}

fn model_path(dir: &Path, file: &str) -> Result<PathBuf, PipelineError> {
    let p = dir.join(file);
    if !p.is_file() {
        return Err(PipelineError::Internal(format!(
            "model file {} not found",
            p.display()
        )));
    }
    Ok(p)
}

impl Completer {
    /// Loads the models and opens the database named by `config`. The database must
    /// have been built with this classifier (its embeddings are the retrieval keys).
    pub fn open(config: &CompleterConfig) -> Result<Self, PipelineError> {
        let classifier_path = model_path(&config.models_dir, CLASSIFIER_FILE)?;
        let classifier = ClassifierModel::load(&classifier_path)?;
        let epn = EpnModel::load(model_path(&config.models_dir, EPN_FILE)?)?;
        let database = Database::open(&config.database_dir)?;
        let fingerprint = crate::database::fingerprint_file(&classifier_path).map_err(|e| {
            PipelineError::Internal(format!("reading {}: {e}", classifier_path.display()))
        })?;
        database.check_classifier(fingerprint)?;
        Self::from_parts(classifier, epn, Some(database))
    }

    /// A completer over already loaded models, with or without a database (without
    /// one, only resolution 32 is available and no neighbours are retrieved).
    pub fn from_parts(
        classifier: ClassifierModel,
        epn: EpnModel,
        database: Option<Database>,
    ) -> Result<Self, PipelineError> {
        let classes: Vec<String> = match classifier.classes() {
            Some(c) => c.to_vec(),
            None => CLASSES.iter().map(|s| s.to_string()).collect(),
        };
        if classes.len() != classifier.n_classes() {
            return Err(PipelineError::Internal(format!(
                "the classifier names {} classes but outputs {}",
                classes.len(),
                classifier.n_classes()
            )));
        }
        if epn.class_inputs() != 0 && epn.class_inputs() != classes.len() {
            return Err(PipelineError::Internal(format!(
                "the EPN takes {} class probabilities but the classifier has {} classes",
                epn.class_inputs(),
                classes.len()
            )));
        }
        if let Some(db) = &database
            && db.info().embedding_dim != classifier.embedding_dim()
        {
            return Err(PipelineError::Internal(format!(
                "the database holds {}-d embeddings but the classifier makes {}-d ones",
                db.info().embedding_dim,
                classifier.embedding_dim()
            )));
        }
        let info = ModelInfo {
            classes: classes.clone(),
            resolutions: if database.is_some() {
                LEVELS.to_vec()
            } else {
                vec![COARSE_DIM]
            },
            database_shapes: database.as_ref().map_or(0, |d| d.len()),
            epn: epn.metadata().clone(),
            classifier: classifier.metadata().clone(),
        };
        Ok(Self {
            classifier,
            epn,
            classes,
            info,
            database,
            synthesis: SynthesisOptions::default(),
            retrieval: DEFAULT_CLASS_FILTER,
            heading: HeadingMode::default(),
            heading_search: HeadingSearch::default(),
            class_tta: false,
        })
    }

    /// Turns the classify stage's test-time augmentation on or off (default: off): the
    /// class probabilities of a completion averaged over the scan and its
    /// [`CLASSIFY_SHIFTS`] ([`Self::classify_averaged`]), 7 classifier runs instead of 1.
    pub fn with_class_tta(mut self, on: bool) -> Self {
        self.class_tta = on;
        self
    }

    /// Whether the classify stage's test-time augmentation is on.
    pub fn class_tta(&self) -> bool {
        self.class_tta
    }

    /// Sets the heading stage ([`crate::heading`]; default: the measured best).
    pub fn with_heading(
        mut self,
        mode: HeadingMode,
        search: HeadingSearch,
    ) -> Result<Self, PipelineError> {
        search.validate()?;
        self.heading = mode;
        self.heading_search = search;
        Ok(self)
    }

    /// The heading mode and search in use.
    pub fn heading(&self) -> (HeadingMode, &HeadingSearch) {
        (self.heading, &self.heading_search)
    }

    /// Replaces the synthesis options (default: the measured best).
    pub fn with_synthesis_options(mut self, opts: SynthesisOptions) -> Result<Self, PipelineError> {
        opts.validate()?;
        self.synthesis = opts;
        Ok(self)
    }

    /// The synthesis options in use.
    pub fn synthesis_options(&self) -> &SynthesisOptions {
        &self.synthesis
    }

    /// Replaces the retrieval's class filter (default: [`DEFAULT_CLASS_FILTER`]).
    pub fn with_class_filter(mut self, filter: ClassFilter) -> Self {
        self.retrieval = filter;
        self
    }

    /// The retrieval's class filter in use.
    pub fn class_filter(&self) -> ClassFilter {
        self.retrieval
    }

    /// The shape database, if any.
    pub fn database(&self) -> Option<&Database> {
        self.database.as_ref()
    }

    /// What this completer runs with.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// The class names.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// Completes a scan.
    pub fn complete(
        &self,
        scan: &PartialScan,
        opts: &CompletionOptions,
    ) -> Result<Completion, PipelineError> {
        self.complete_with_progress(scan, opts, &mut |_| {})
    }

    /// Stage 1: class probabilities and embedding of a partial scan.
    pub fn classify(&self, sdf: &Grid<f32>) -> Result<(Vec<f32>, Vec<f32>), PipelineError> {
        Ok(self.classifier.classify(sdf, false)?)
    }

    /// Stage 1 with test-time augmentation (a completion runs it when
    /// [`Self::with_class_tta`] is on): the class probabilities averaged over the scan and
    /// its [`CLASSIFY_SHIFTS`] (the classifier was trained with ±2-voxel shifts; its
    /// answer for one placement is noisier than the mean). The heading search always
    /// scores its candidates with the plain [`Self::classify`].
    pub fn classify_averaged(&self, sdf: &Grid<f32>) -> Result<Vec<f32>, PipelineError> {
        let (mut probs, _) = self.classify(sdf)?;
        for &shift in &CLASSIFY_SHIFTS {
            let (p, _) = self.classify(&sdf.shifted(shift, crate::conventions::UNKNOWN))?;
            for (a, b) in probs.iter_mut().zip(&p) {
                *a += b;
            }
        }
        let n = (CLASSIFY_SHIFTS.len() + 1) as f32;
        probs.iter_mut().for_each(|a| *a /= n);
        Ok(probs)
    }

    /// Stage 2: the coarse complete DF at 32³ — the EPN's prediction in unknown voxels,
    /// the input's distances in observed ones.
    pub fn predict(
        &self,
        sdf: &Grid<f32>,
        class_probs: &[f32],
    ) -> Result<Grid<f32>, PipelineError> {
        let raw = self.predict_raw(sdf, class_probs)?;
        Ok(compose_prediction(sdf, &raw)?)
    }

    /// The EPN's raw DF for a partial scan (not composed with the input; for scoring).
    pub fn predict_raw(
        &self,
        sdf: &Grid<f32>,
        class_probs: &[f32],
    ) -> Result<Grid<f32>, PipelineError> {
        let probs: &[f32] = if self.epn.class_inputs() > 0 {
            class_probs
        } else {
            &[]
        };
        Ok(self.epn.predict(sdf, probs)?)
    }

    /// The retrieval key of a complete 32³ DF: the classifier's embedding of it.
    pub fn embed_complete(&self, df: &Grid<f32>) -> Result<Vec<f32>, PipelineError> {
        Ok(self.classifier.classify(df, true)?.1)
    }

    /// Stage 3: the `k` database shapes nearest to an embedding (meshes not filled in),
    /// of any class.
    pub fn retrieve(&self, embedding: &[f32], k: usize) -> Result<Vec<Neighbour>, PipelineError> {
        self.retrieve_filtered(embedding, k, &[], ClassFilter::Any)
    }

    /// Stage 3 with the class filter: the `k` nearest shapes among the classes `filter`
    /// allows for `class_probs` (the classifier's class order). When the database holds
    /// fewer than `k` shapes of those classes, the nearest of the others fill up.
    pub fn retrieve_filtered(
        &self,
        embedding: &[f32],
        k: usize,
        class_probs: &[f32],
        filter: ClassFilter,
    ) -> Result<Vec<Neighbour>, PipelineError> {
        let db = self.require_database()?;
        let hits = if filter == ClassFilter::Any || class_probs.len() != self.classes.len() {
            db.nearest(embedding, k)?
        } else {
            let allowed: Vec<&str> = filter
                .allowed(class_probs)
                .into_iter()
                .map(|c| self.classes[c].as_str())
                .collect();
            let all = db.nearest(embedding, db.len())?;
            let (mut keep, rest): (Vec<_>, Vec<_>) = all.into_iter().partition(|h| {
                db.entry(h.index)
                    .is_some_and(|e| allowed.contains(&e.class.as_str()))
            });
            keep.truncate(k);
            let missing = k.saturating_sub(keep.len());
            keep.extend(rest.into_iter().take(missing));
            keep
        };
        hits.into_iter()
            .map(|h| {
                let e = db.entry(h.index).ok_or_else(|| {
                    PipelineError::Internal(format!("database hit {} out of range", h.index))
                })?;
                Ok(Neighbour {
                    index: h.index,
                    id: e.id.clone(),
                    class: e.class.clone(),
                    distance: h.distance,
                    mesh: None,
                })
            })
            .collect()
    }

    /// Stages 4–5: synthesis of `coarse` (32³) up to `resolution` (32 returns it as it
    /// is) with the neighbours' pyramids; returns the DF and the per-level timings. No
    /// observation constrains it: see [`Completer::synthesize_observed`].
    pub fn synthesize(
        &self,
        coarse: &Grid<f32>,
        neighbours: &[Neighbour],
        resolution: usize,
    ) -> Result<(Grid<f32>, Vec<StageTiming>), PipelineError> {
        self.synthesize_observed(coarse, neighbours, resolution, None)
    }

    /// [`Completer::synthesize`] under the faithfulness contract: each level is
    /// constrained by what `scan` observed at it ([`observed_level`]).
    pub fn synthesize_observed(
        &self,
        coarse: &Grid<f32>,
        neighbours: &[Neighbour],
        resolution: usize,
        scan: Option<&PartialScan>,
    ) -> Result<(Grid<f32>, Vec<StageTiming>), PipelineError> {
        self.synthesize_with_options(coarse, neighbours, resolution, scan, &self.synthesis)
    }

    /// [`Completer::synthesize_observed`] with other synthesis options than the
    /// completer's (the evaluation's synth-only row has no 3D-EPN estimate to trust).
    pub fn synthesize_with_options(
        &self,
        coarse: &Grid<f32>,
        neighbours: &[Neighbour],
        resolution: usize,
        scan: Option<&PartialScan>,
        synthesis: &SynthesisOptions,
    ) -> Result<(Grid<f32>, Vec<StageTiming>), PipelineError> {
        synthesis.validate()?;
        let mut timings = Vec::new();
        if resolution == COARSE_DIM {
            return Ok((coarse.clone(), timings));
        }
        let db = self.require_database()?;
        let t0 = Instant::now();
        let pyramids: Vec<Pyramid> = neighbours
            .par_iter()
            .map(|n| db.pyramid(n.index))
            .collect::<Result<_, _>>()?;
        let refs: Vec<&Pyramid> = pyramids.iter().collect();
        let load_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut current = coarse.clone();
        for (dim, stage) in [(64, Stage::Synthesize64), (128, Stage::Synthesize128)] {
            if dim > resolution {
                break;
            }
            let t0 = Instant::now();
            let observed = scan.map(|s| observed_level(s, dim)).transpose()?;
            let (next, _stats) =
                synthesize_level_observed(&current, &refs, dim, synthesis, observed.as_ref())?;
            current = next;
            let mut ms = t0.elapsed().as_secs_f64() * 1e3;
            if dim == 64 {
                ms += load_ms;
            }
            timings.push(StageTiming { stage, millis: ms });
        }
        Ok((current, timings))
    }

    fn require_database(&self) -> Result<&Database, PipelineError> {
        self.database.as_ref().ok_or_else(|| {
            PipelineError::InvalidInput(
                "resolution: this completer has no shape database; only 32 is available".into(),
            )
        })
    }

    /// Completes a scan, calling `progress` after each stage with its timing.
    pub fn complete_with_progress(
        &self,
        scan: &PartialScan,
        opts: &CompletionOptions,
        progress: &mut dyn FnMut(&StageTiming),
    ) -> Result<Completion, PipelineError> {
        opts.validate()?;
        let simplification = opts.simplification()?;
        if opts.resolution > COARSE_DIM {
            self.require_database()?;
        }
        let mut timings = Vec::with_capacity(Stage::ALL.len());
        let mut done = |t: StageTiming, timings: &mut Vec<StageTiming>| {
            progress(&t);
            timings.push(t);
        };
        let since = |stage: Stage, t0: Instant| StageTiming {
            stage,
            millis: t0.elapsed().as_secs_f64() * 1e3,
        };

        // The heading stage: complete in the canonical frame, turn the answer back.
        let original = scan;
        let t0 = Instant::now();
        let turned = crate::heading::canonicalize(self, scan, self.heading, &self.heading_search)?;
        if turned.is_some() {
            done(since(Stage::Heading, t0), &mut timings);
        }
        let scan = turned.as_ref().map_or(scan, |(s, _)| s);

        let t0 = Instant::now();
        let probs = if self.class_tta {
            self.classify_averaged(scan.sdf())?
        } else {
            self.classify(scan.sdf())?.0
        };
        done(since(Stage::Classify, t0), &mut timings);

        let t0 = Instant::now();
        let coarse_df = self.predict(scan.sdf(), &probs)?;
        done(since(Stage::Predict, t0), &mut timings);

        let mut neighbours = Vec::new();
        if self.database.is_some() {
            let t0 = Instant::now();
            let key = self.embed_complete(&coarse_df)?;
            neighbours = self.retrieve_filtered(&key, opts.k, &probs, self.retrieval)?;
            done(since(Stage::Retrieve, t0), &mut timings);
        }

        let (df, synth_timings) =
            self.synthesize_observed(&coarse_df, &neighbours, opts.resolution, Some(scan))?;
        for t in synth_timings {
            done(t, &mut timings);
        }

        let t0 = Instant::now();
        let frame = scan.frame().copied();
        let mesh = to_frame(
            marching_cubes_in_frame(&df, crate::conventions::mesh_iso_level(opts.resolution)),
            frame.as_ref(),
        );
        let coarse_mesh = opts.include_coarse.then(|| {
            to_frame(
                marching_cubes_in_frame(&coarse_df, ISO_LEVEL),
                frame.as_ref(),
            )
        });
        let input_mesh = opts
            .include_input
            .then(|| to_frame(observed_surface(scan.sdf()), frame.as_ref()));
        if opts.include_neighbours
            && let Some(db) = &self.database
        {
            for n in &mut neighbours {
                let g = db.level(n.index, opts.resolution)?;
                n.mesh = Some(to_frame(
                    marching_cubes_in_frame(&g, ISO_LEVEL),
                    frame.as_ref(),
                ));
            }
        }
        done(since(Stage::Mesh, t0), &mut timings);

        let best = crate::metrics::argmax(&probs).unwrap_or(0);
        let mut completion = Completion {
            resolution: opts.resolution,
            mesh,
            df,
            coarse_df,
            coarse_mesh,
            input_mesh,
            class_probabilities: self
                .classes
                .iter()
                .cloned()
                .zip(probs.iter().copied())
                .collect(),
            class: self.classes[best].clone(),
            neighbours,
            timings: Vec::new(),
            simplification: None,
        };
        if let Some((_, t)) = &turned {
            let t0 = Instant::now();
            crate::heading::restore(
                &mut completion,
                original,
                t,
                self.synthesis.observed_tolerance,
            )?;
            done(since(Stage::HeadingRestore, t0), &mut timings);
        }
        let t0 = Instant::now();
        finish_meshes(&mut completion, simplification.as_ref())?;
        done(since(Stage::Optimize, t0), &mut timings);
        completion.timings = timings;
        Ok(completion)
    }
}

/// What `scan` observed at level `dim`: its own observation of that level when it has
/// one (depth frames fused at `dim`), else the finest coarser one, resampled
/// ([`ObservedLevel::from_tsdf`]).
pub fn observed_level(scan: &PartialScan, dim: usize) -> Result<ObservedLevel, PipelineError> {
    let source = LEVELS
        .iter()
        .rev()
        .filter(|&&d| d <= dim)
        .find_map(|&d| scan.observation(d))
        .unwrap_or(scan.sdf());
    ObservedLevel::from_tsdf(source, dim).map_err(|e| PipelineError::Internal(e.to_string()))
}

/// Rejects NaN and +∞ (−∞ means unknown); the message names the voxel under `field`.
fn check_tsdf_values(sdf: &Grid<f32>, field: &str) -> Result<(), PipelineError> {
    if let Some((i, v)) = sdf
        .data()
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_nan() || **v == f32::INFINITY)
    {
        let [x, y, z] = crate::conventions::unlinear_index(sdf.dims(), i);
        return Err(PipelineError::InvalidInput(format!(
            "{field}: voxel ({x}, {y}, {z}) is {v}; values must be finite (or -inf for unknown)"
        )));
    }
    Ok(())
}

/// The observed surface of a TSDF as a mesh in the object frame: the isosurface at
/// [`ISO_LEVEL`] of `min(|sdf|, 3)` over the known voxels (unknown voxels count as far).
pub fn observed_surface(sdf: &Grid<f32>) -> Mesh {
    let g = sdf.map(|&v| {
        if crate::conventions::is_known(v) {
            crate::conventions::input_distance(v)
        } else {
            TRUNCATION
        }
    });
    marching_cubes_in_frame(&g, ISO_LEVEL)
}

/// The last stage ([`Stage::Optimize`]): the final mesh simplified to `budget` when
/// there is one, and every returned mesh put in GPU order
/// ([`crate::mesh::simplify::optimize`]).
fn finish_meshes(
    completion: &mut Completion,
    budget: Option<&Simplification>,
) -> Result<(), PipelineError> {
    let (mesh, report) = finish_mesh(&completion.mesh, budget)?;
    completion.mesh = mesh;
    completion.simplification = report;
    let extra = [&mut completion.coarse_mesh, &mut completion.input_mesh];
    let neighbours = completion.neighbours.iter_mut().map(|n| &mut n.mesh);
    for m in extra.into_iter().chain(neighbours).flatten() {
        *m = optimize(m);
    }
    Ok(())
}

/// A final mesh as [`Stage::Optimize`] returns it: simplified to `budget` (with the
/// report) when there is one, else only put in GPU order.
pub fn finish_mesh(
    mesh: &Mesh,
    budget: Option<&Simplification>,
) -> Result<(Mesh, Option<SimplifyReport>), PipelineError> {
    match budget {
        Some(b) => {
            let (mesh, report) = crate::mesh::simplify::simplify(mesh, b)
                .map_err(|e| PipelineError::Internal(format!("simplifying the mesh: {e}")))?;
            Ok((mesh, Some(report)))
        }
        None => Ok((optimize(mesh), None)),
    }
}

/// Maps an object-frame mesh into world units (uniform scale: normals unchanged).
fn to_frame(mut mesh: Mesh, frame: Option<&ObjectFrame>) -> Mesh {
    if let Some(f) = frame {
        for p in &mut mesh.positions {
            *p = f.to_world(*p);
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    fn models() -> (ClassifierModel, EpnModel) {
        let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
        (
            ClassifierModel::load(dir.join(CLASSIFIER_FILE)).unwrap(),
            EpnModel::load(dir.join(EPN_FILE)).unwrap(),
        )
    }

    fn completer() -> Completer {
        let (c, e) = models();
        Completer::from_parts(c, e, None).unwrap()
    }

    /// A completer over a small database (2 shapes per class) built in a temp dir.
    fn completer_with_database() -> (tempfile::TempDir, Completer) {
        let dir = tempfile::tempdir().unwrap();
        let models_dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
        let (classifier, _) = models();
        let fp = crate::database::fingerprint_file(models_dir.join(CLASSIFIER_FILE)).unwrap();
        let spec = crate::database::BuildSpec {
            per_class: 2,
            ..crate::database::BuildSpec::default_in(dir.path())
        };
        crate::database::build(&spec, &classifier, fp, &|| {}).unwrap();
        let c = Completer::open(&CompleterConfig {
            models_dir,
            database_dir: dir.path().to_path_buf(),
        })
        .unwrap();
        (dir, c)
    }

    fn scan_of(class: &str, seed: u64) -> PartialScan {
        let mesh = crate::shapes::generate(class, seed).unwrap();
        let opts = crate::scan::ScanOptions::default();
        let vs = crate::scan::virtual_scan(&mesh, &opts).unwrap();
        PartialScan::new(vs.sdf, None).unwrap()
    }

    #[test]
    fn class_filters_allow_the_probable_classes() {
        let p = [0.05, 0.6, 0.25, 0.1];
        assert_eq!(ClassFilter::Any.allowed(&p), vec![0, 1, 2, 3]);
        assert_eq!(ClassFilter::Predicted.allowed(&p), vec![1]);
        assert_eq!(ClassFilter::Mass(0.8).allowed(&p), vec![1, 2]);
        assert_eq!(ClassFilter::Mass(0.5).allowed(&p), vec![1]);
        assert_eq!(ClassFilter::Mass(1.0).allowed(&p), vec![1, 2, 3, 0]);
        assert_eq!("any".parse::<ClassFilter>(), Ok(ClassFilter::Any));
        assert_eq!(
            "predicted".parse::<ClassFilter>(),
            Ok(ClassFilter::Predicted)
        );
        assert_eq!(
            "mass:0.9".parse::<ClassFilter>(),
            Ok(ClassFilter::Mass(0.9))
        );
        for bad in ["mass:0", "mass:1.5", "mass:x", "top"] {
            let e = bad.parse::<ClassFilter>().unwrap_err();
            assert!(e.contains("expected any, predicted or mass:P"), "{e}");
        }
    }

    #[test]
    fn fine_observations_are_checked_and_looked_up_by_level() {
        let scan = PartialScan::new(Grid::cube(32, 1.0), None).unwrap();
        assert_eq!(scan.finest_observed(), 32);
        assert!(scan.observation(64).is_none());
        assert_eq!(scan.observation(32).unwrap().dims(), [32; 3]);
        let e = scan
            .clone()
            .with_observation(Grid::cube(48, 1.0))
            .unwrap_err();
        assert!(e.to_string().starts_with("dims:"), "{e}");
        let mut bad = Grid::cube(64, 1.0);
        *bad.get_mut(4, 5, 6) = f32::NAN;
        let e = scan.clone().with_observation(bad).unwrap_err();
        assert!(e.to_string().contains("(4, 5, 6)"), "{e}");
        let scan = scan
            .with_observation(Grid::cube(128, 2.0))
            .unwrap()
            .with_observation(Grid::cube(64, 1.0))
            .unwrap()
            .with_observation(Grid::cube(64, 0.5))
            .unwrap();
        assert_eq!(scan.finest_observed(), 128);
        assert_eq!(scan.observation(64).unwrap().data()[0], 0.5);
        assert_eq!(scan.observation(128).unwrap().dims(), [128; 3]);
    }

    #[test]
    fn rejects_bad_scans_and_options() {
        let e = PartialScan::new(Grid::cube(16, 1.0), None).unwrap_err();
        assert!(e.to_string().starts_with("dims:"), "{e}");
        let mut g = Grid::cube(32, 1.0);
        *g.get_mut(1, 2, 3) = f32::NAN;
        let e = PartialScan::new(g, None).unwrap_err();
        assert!(e.to_string().contains("(1, 2, 3)"), "{e}");
        let mut g = Grid::cube(32, 1.0);
        g.data_mut()[5] = f32::INFINITY;
        assert!(PartialScan::new(g, None).is_err());
        let mut g = Grid::cube(32, 1.0);
        g.data_mut()[5] = f32::NEG_INFINITY;
        assert!(PartialScan::new(g, None).is_ok());
        let o = CompletionOptions {
            resolution: 48,
            ..Default::default()
        };
        assert!(
            o.validate()
                .unwrap_err()
                .to_string()
                .starts_with("resolution:")
        );
        let o = CompletionOptions {
            k: 0,
            ..Default::default()
        };
        assert!(o.validate().unwrap_err().to_string().starts_with("k:"));
        for (t, e, field) in [
            (Some(5), None, "max_triangles:"),
            (Some(usize::MAX), None, "max_triangles:"),
            (Some(1000), Some(0.0), "max_simplify_error:"),
            (Some(1000), Some(f32::NAN), "max_simplify_error:"),
            (
                None,
                Some(0.01),
                "max_simplify_error: only applies with max_triangles",
            ),
        ] {
            let o = CompletionOptions {
                max_triangles: t,
                max_simplify_error: e,
                ..Default::default()
            };
            let m = o.validate().unwrap_err().to_string();
            assert!(m.starts_with(field), "{m}");
        }
    }

    #[test]
    fn simplifies_the_final_mesh_when_asked() {
        let c = completer();
        let scan = scan_of(
            "sofa",
            crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 1),
        );
        let opts = CompletionOptions {
            resolution: 32,
            include_coarse: true,
            ..Default::default()
        };
        let full = c.complete(&scan, &opts).unwrap();
        assert!(full.simplification.is_none());
        assert!(full.stage_millis(Stage::Optimize).is_some());
        let n = full.mesh.triangle_count();
        let budget = n / 4;
        let small = c
            .complete(
                &scan,
                &CompletionOptions {
                    max_triangles: Some(budget),
                    max_simplify_error: Some(0.05),
                    ..opts.clone()
                },
            )
            .unwrap();
        let r = small.simplification.unwrap();
        assert_eq!((r.triangles_before, r.max_triangles), (n, budget));
        assert_eq!(r.triangles_after, small.mesh.triangle_count());
        assert!(r.reached && r.triangles_after <= budget, "{r:?}");
        assert!(r.error > 0.0 && r.error <= 0.05, "{r:?}");
        // Only the final mesh is simplified; the coarse one is the same surface.
        assert_eq!(
            crate::mesh::triangle_set(small.coarse_mesh.as_ref().unwrap()),
            crate::mesh::triangle_set(&marching_cubes_in_frame(&small.coarse_df, ISO_LEVEL))
        );
    }

    #[test]
    fn completes_a_scan_in_world_units() {
        let c = completer();
        let scan = scan_of(
            "chair",
            crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 0),
        );
        let plain = c
            .complete(
                &scan,
                &CompletionOptions {
                    resolution: 32,
                    include_coarse: true,
                    include_input: true,
                    ..Default::default()
                },
            )
            .unwrap();
        assert_eq!(plain.class, "chair");
        assert!(plain.mesh.triangles.len() > 200);
        assert!(plain.input_mesh.as_ref().unwrap().triangles.len() > 50);
        assert_eq!(
            plain.coarse_mesh.as_ref().unwrap().triangles.len(),
            plain.mesh.triangles.len()
        );
        let p: f32 = plain.class_probabilities.iter().map(|(_, p)| p).sum();
        assert!((p - 1.0).abs() < 1e-3);
        assert!(plain.stage_millis(Stage::Predict).is_some());

        let frame = ObjectFrame::from_grid_box([1.0, 2.0, 3.0], [0.5, 0.5, 0.5]).unwrap();
        let scan_w = PartialScan::new(scan.sdf().clone(), Some(frame)).unwrap();
        let world = c
            .complete(
                &scan_w,
                &CompletionOptions {
                    resolution: 32,
                    ..Default::default()
                },
            )
            .unwrap();
        for (a, b) in plain.mesh.positions.iter().zip(&world.mesh.positions) {
            let back = frame.to_object(*b);
            for k in 0..3 {
                assert!((a[k] - back[k]).abs() < 1e-3);
            }
            for k in 0..3 {
                assert!(b[k] >= [1.0, 2.0, 3.0][k] - 1e-3 && b[k] <= [1.5, 2.5, 3.5][k] + 1e-3);
            }
        }
    }

    #[test]
    fn without_a_database_only_32_is_available() {
        let c = completer();
        assert_eq!(c.info().resolutions, vec![32]);
        let scan = scan_of("table", 5);
        let e = c
            .complete(&scan, &CompletionOptions::default())
            .unwrap_err();
        assert!(matches!(e, PipelineError::InvalidInput(_)), "{e}");
    }

    #[test]
    fn the_classify_stage_averages_over_the_shifted_scans() {
        let c = completer();
        let scan = scan_of("table", 5);
        let avg = c.classify_averaged(scan.sdf()).unwrap();
        let mut want = c.classify(scan.sdf()).unwrap().0;
        for s in CLASSIFY_SHIFTS {
            let g = scan.sdf().shifted(s, crate::conventions::UNKNOWN);
            assert_eq!(
                *g.get(16, 16, 16),
                *scan.sdf().get(
                    (16 - s[0]) as usize,
                    (16 - s[1]) as usize,
                    (16 - s[2]) as usize
                )
            );
            for (w, p) in want.iter_mut().zip(c.classify(&g).unwrap().0) {
                *w += p;
            }
        }
        for (a, w) in avg.iter().zip(&want) {
            assert!((a - w / 7.0).abs() < 1e-6, "{a} vs {}", w / 7.0);
        }
        assert!((avg.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        assert_ne!(avg, c.classify(scan.sdf()).unwrap().0);
        // A completion reports the plain probabilities by default, the mean when asked.
        let opts = CompletionOptions {
            resolution: 32,
            ..Default::default()
        };
        let probs = |done: &Completion| -> Vec<f32> {
            done.class_probabilities.iter().map(|(_, p)| *p).collect()
        };
        assert!(!c.class_tta());
        assert_eq!(
            probs(&c.complete(&scan, &opts).unwrap()),
            c.classify(scan.sdf()).unwrap().0
        );
        let c = c.with_class_tta(true);
        assert_eq!(probs(&c.complete(&scan, &opts).unwrap()), avg);
    }

    #[test]
    fn full_pipeline_retrieves_and_synthesizes_to_128() {
        let (_dir, c) = completer_with_database();
        assert_eq!(c.info().database_shapes, 16);
        let scan = scan_of(
            "airplane",
            crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 3),
        );
        let mut seen = Vec::new();
        let done = c
            .complete_with_progress(
                &scan,
                &CompletionOptions {
                    include_neighbours: true,
                    ..Default::default()
                },
                &mut |t| seen.push(t.stage),
            )
            .unwrap();
        // Every stage but the heading stage's two (off by default) ran, in order.
        let without_heading: Vec<Stage> = Stage::ALL
            .into_iter()
            .filter(|s| !matches!(s, Stage::Heading | Stage::HeadingRestore))
            .collect();
        assert_eq!(seen, without_heading);
        assert_eq!(done.df.dims(), [128, 128, 128]);
        assert_eq!(done.neighbours.len(), 3);
        // An airplane's nearest database shapes are airplanes.
        assert_eq!(done.neighbours[0].class, "airplane");
        assert!(
            done.neighbours
                .windows(2)
                .all(|w| w[0].distance <= w[1].distance)
        );
        for n in &done.neighbours {
            assert!(n.mesh.as_ref().unwrap().triangles.len() > 1000);
        }
        // The 128³ mesh is much finer than the coarse one and lies in the object cube.
        let coarse_tris = marching_cubes_in_frame(&done.coarse_df, ISO_LEVEL)
            .triangles
            .len();
        assert!(
            done.mesh.triangles.len() > 4 * coarse_tris,
            "{} vs {coarse_tris}",
            done.mesh.triangles.len()
        );
        let (lo, hi) = done.mesh.bounds().unwrap();
        assert!(lo.iter().all(|&v| v >= 0.0) && hi.iter().all(|&v| v <= 32.0));
        // The answer keeps the observation: no surface where the scan saw free space.
        let observed = observed_level(&scan, 128).unwrap();
        for (i, &v) in done.df.data().iter().enumerate() {
            if observed.is_free(i) {
                assert_eq!(v, TRUNCATION, "voxel {i} was observed free");
            }
        }
    }

    #[test]
    fn retrieval_keeps_to_the_allowed_classes_and_fills_up() {
        let (_dir, c) = completer_with_database();
        let scan = scan_of("chair", 11);
        let (_, embedding) = c.classify(scan.sdf()).unwrap();
        // Pretend the classifier is sure of "boat": only boats come back, nearest first.
        let mut probs = vec![0.0f32; c.classes().len()];
        probs[crate::conventions::class_id("boat").unwrap()] = 1.0;
        let hits = c
            .retrieve_filtered(&embedding, 2, &probs, ClassFilter::Predicted)
            .unwrap();
        assert_eq!(hits.len(), 2);
        assert!(hits.iter().all(|h| h.class == "boat"), "{hits:?}");
        assert!(hits[0].distance <= hits[1].distance);
        // More than the database holds of the class: the nearest others fill up.
        let hits = c
            .retrieve_filtered(&embedding, 5, &probs, ClassFilter::Predicted)
            .unwrap();
        assert_eq!(hits.len(), 5);
        assert_eq!(hits.iter().filter(|h| h.class == "boat").count(), 2);
        assert_eq!(c.class_filter(), DEFAULT_CLASS_FILTER);
        let any = c.retrieve(&embedding, 3).unwrap();
        assert_eq!(any.len(), 3);
    }

    #[test]
    fn the_heading_stage_keeps_what_a_turned_scan_saw() {
        // A TSDF-only scan of a turned object, completed at 128³ with the heading stage:
        // the answer is held to the original observation in the scan's frame (before
        // the fix, the resampled canonical answer lost 6.5% of the observed surface and
        // put 1.9% of its surface in observed free space on the real validation split).
        let (_dir, c) = completer_with_database();
        let c = c
            .with_heading(
                crate::heading::HeadingMode::Estimate,
                crate::heading::HeadingSearch::default(),
            )
            .unwrap();
        let seed = crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 5);
        let mut mesh = crate::shapes::generate("sofa", seed).unwrap();
        mesh.rotate_yaw(0.7);
        mesh.normalize_to_object_frame().unwrap();
        let opts = crate::scan::ScanOptions {
            views: 3,
            ..Default::default()
        };
        let scan =
            PartialScan::new(crate::scan::virtual_scan(&mesh, &opts).unwrap().sdf, None).unwrap();
        let done = c.complete(&scan, &CompletionOptions::default()).unwrap();
        assert_eq!(done.df.dims(), [128, 128, 128]);
        let observed = observed_level(&scan, 128).unwrap();
        let truth = crate::geometry::exact_df_levels(&mesh, &[128])
            .unwrap()
            .pop()
            .unwrap();
        let iso = crate::conventions::mesh_iso_level(128);
        let s = crate::quality::surface_scores(&done.df, &truth, &observed, iso);
        assert!(s.fidelity > 0.99, "{s:?}");
        assert!(s.free_violation < 0.002, "{s:?}");
        // The mesh is the answer's DF's surface, in the scan's frame (in GPU order).
        let again = marching_cubes_in_frame(&done.df, iso);
        assert_eq!(
            crate::mesh::triangle_set(&done.mesh),
            crate::mesh::triangle_set(&again)
        );
    }
}
