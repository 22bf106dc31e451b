//! [`Completer`]: the models (and database), how it is opened and configured, and the
//! stages it runs one by one (classify, predict, synthesize).

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use super::*;
use crate::conventions::{CLASSES, COARSE_DIM, LEVELS};
use crate::database::Database;
use crate::grid::{Grid, Pyramid};
use crate::heading::{HeadingMode, HeadingSearch};
use crate::model::{ClassifierModel, EpnModel, compose_prediction};
use crate::observation::{ObservedLevel, PartialScan, observed_level};
use crate::surface::SurfaceOptions;
use crate::synthesis::{SynthesisOptions, synthesize_level_observed};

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
    pub(super) classifier: ClassifierModel,
    pub(super) epn: EpnModel,
    pub(super) classes: Vec<String>,
    pub(super) info: ModelInfo,
    pub(super) database: Option<Database>,
    pub(super) synthesis: SynthesisOptions,
    pub(super) retrieval: ClassFilter,
    pub(super) heading: HeadingMode,
    pub(super) heading_search: HeadingSearch,
    /// Whether the classify stage averages over shifted scans ([`Self::with_class_tta`]).
    pub(super) class_tta: bool,
    /// How the answer is signed ([`crate::surface`]).
    pub(super) surface: SurfaceOptions,
}

impl std::fmt::Debug for Completer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Completer")
            .field("classes", &self.classes)
            .finish_non_exhaustive()
    }
}

pub(super) fn model_path(dir: &Path, file: &str) -> Result<PathBuf, PipelineError> {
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
            surface: SurfaceOptions::default(),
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

    /// The models the heading stage scores its candidates with.
    pub fn heading_models(&self) -> crate::heading::HeadingModels<'_> {
        crate::heading::HeadingModels {
            classifier: &self.classifier,
            epn: &self.epn,
        }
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
        self.synthesize_levels(coarse, neighbours, resolution, scan, synthesis)
            .map(|(df, timings, _)| (df, timings))
    }

    /// [`Completer::synthesize_with_options`], also returning the observation of the last
    /// level synthesized (the mesh stage signs the answer with it).
    pub(super) fn synthesize_levels(
        &self,
        coarse: &Grid<f32>,
        neighbours: &[Neighbour],
        resolution: usize,
        scan: Option<&PartialScan>,
        synthesis: &SynthesisOptions,
    ) -> Result<(Grid<f32>, Vec<StageTiming>, Option<ObservedLevel>), PipelineError> {
        synthesis.validate()?;
        let mut timings = Vec::new();
        if resolution == COARSE_DIM {
            return Ok((coarse.clone(), timings, None));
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
        let mut last = None;
        for (dim, stage) in [(64, Stage::Synthesize64), (128, Stage::Synthesize128)] {
            if dim > resolution {
                break;
            }
            let t0 = Instant::now();
            let observed = scan.map(|s| observed_level(s, dim)).transpose()?;
            tracing::debug!(
                dim,
                load_ms,
                observe_ms = t0.elapsed().as_secs_f64() * 1e3,
                "synthesis inputs"
            );
            let (next, _stats) =
                synthesize_level_observed(&current, &refs, dim, synthesis, observed.as_ref())?;
            current = next;
            last = observed;
            let mut ms = t0.elapsed().as_secs_f64() * 1e3;
            if dim == 64 {
                ms += load_ms;
            }
            timings.push(StageTiming { stage, millis: ms });
        }
        Ok((current, timings, last))
    }

    pub(super) fn require_database(&self) -> Result<&Database, PipelineError> {
        self.database.as_ref().ok_or_else(|| {
            PipelineError::InvalidInput(
                "resolution: this completer has no shape database; only 32 is available".into(),
            )
        })
    }
}
