//! Test-split evaluation for the report: ℓ1@32³ per class (paper Table 1), trivial
//! baselines, classification accuracy and top-3 retrieval accuracy (Table 2).
//!
//! Every test *scan* is one evaluated case (a shape with several scans counts once per
//! scan). Retrieval: the database is the classifier's embeddings of the training shapes'
//! complete DFs; a query's accuracy is the share of its 3 nearest database shapes
//! (Euclidean on the L2-normalised embeddings) that have the query's class.

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::module::Module;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::checkpoint::{LossKind, load_epn};
use super::classifier_source::{ClassifierSource, to_vec};
use super::data::{Augment, Sample, load_batch, read_grid32, sample_input};
use super::training::{class_vectors, epn_forward, inference_device};
use crate::conventions::{COARSE_DIM, input_distance, log_to_df};
use crate::grid::Grid;
use crate::metrics::{MeanByClass, argmax, l1_error, nearest_neighbours, retrieval_precision};
use crate::model::{GRID_VOXELS, compose_prediction, encode_complete};

/// Neighbours used for the retrieval accuracy.
pub const RETRIEVAL_K: usize = 3;

/// Embeddings of the retrieval database.
#[derive(Debug, Clone)]
pub struct EmbeddingDb {
    /// Embedding length.
    pub dim: usize,
    /// Row-major embeddings.
    pub data: Vec<f32>,
    /// Class id of each row.
    pub classes: Vec<usize>,
}

impl EmbeddingDb {
    /// Top-k retrieval precision of one query.
    pub fn precision(&self, embedding: &[f32], class: usize) -> f32 {
        let nn = nearest_neighbours(embedding, &self.data, self.dim, RETRIEVAL_K);
        let classes: Vec<usize> = nn.iter().map(|&i| self.classes[i]).collect();
        retrieval_precision(class, &classes)
    }
}

/// Classification and retrieval results of a set of queries.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClassificationEval {
    /// Share of queries whose most probable class is right.
    pub accuracy: f32,
    /// Mean top-3 retrieval precision.
    pub retrieval: f32,
    /// Number of queries.
    pub queries: usize,
}

#[derive(Default)]
struct ClassAcc {
    correct: usize,
    retrieval: f64,
    n: usize,
}

impl ClassAcc {
    fn add(&mut self, probs: &[f32], emb: &[f32], class: usize, db: &EmbeddingDb) {
        if argmax(probs) == Some(class) {
            self.correct += 1;
        }
        self.retrieval += db.precision(emb, class) as f64;
        self.n += 1;
    }

    fn finish(&self) -> ClassificationEval {
        let n = self.n.max(1) as f64;
        ClassificationEval {
            accuracy: (self.correct as f64 / n) as f32,
            retrieval: (self.retrieval / n) as f32,
            queries: self.n,
        }
    }
}

fn bar(len: usize, prefix: &str, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:28}] {pos}/{len} (eta {eta})")
            .expect("valid template"),
    );
    pb.set_prefix(prefix.to_string());
    pb
}

const CHUNK: usize = 8;

/// Embeds the complete DFs of `samples` (training shapes) with the classifier.
pub fn embedding_db(
    classifier: &ClassifierSource,
    samples: &[Sample],
    progress: bool,
) -> Result<EmbeddingDb> {
    let pb = bar(samples.len(), "retrieval database", progress);
    let mut data = Vec::new();
    let mut dim = 0;
    for chunk in samples.chunks(CHUNK) {
        let inputs: Vec<Vec<f32>> = chunk
            .iter()
            .map(|s| Ok(encode_complete(&read_grid32(&s.df)?)?))
            .collect::<Result<_>>()?;
        for (_, e) in classifier.classify(&inputs)? {
            dim = e.len();
            data.extend_from_slice(&e);
        }
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    Ok(EmbeddingDb {
        dim,
        data,
        classes: samples.iter().map(|s| s.class).collect(),
    })
}

/// The classifier on the partial test scans ("3D-CNN on partial input").
pub fn evaluate_classifier(
    classifier: &ClassifierSource,
    samples: &[Sample],
    db: &EmbeddingDb,
    progress: bool,
) -> Result<ClassificationEval> {
    let pb = bar(samples.len(), "classifier on partial scans", progress);
    let mut acc = ClassAcc::default();
    for chunk in samples.chunks(CHUNK) {
        let inputs: Vec<Vec<f32>> = chunk
            .iter()
            .map(|s| sample_input(s, Augment::NONE))
            .collect::<Result<_>>()?;
        for ((p, e), s) in classifier.classify(&inputs)?.iter().zip(chunk) {
            acc.add(p, e, s.class, db);
        }
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    Ok(acc.finish())
}

/// Results of one EPN run on the test scans.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpnEval {
    /// ℓ1@32³ per class and overall.
    pub l1: MeanByClass,
    /// Test scans without an evaluated voxel (not in the means).
    pub skipped: usize,
    /// The classifier on the EPN's predictions (as complete shapes), when a classifier
    /// was given.
    pub classification: Option<ClassificationEval>,
}

fn grid(v: Vec<f32>) -> Grid<f32> {
    Grid::from_vec([COARSE_DIM; 3], v).expect("32³")
}

/// Evaluates an EPN run directory on `samples` (test scans). `class_names[i]` names
/// class id `i`. With `classifier` (and its database), the predictions are also
/// classified and used as retrieval queries.
pub fn evaluate_epn_run(
    run_dir: &Path,
    samples: &[Sample],
    class_names: &[String],
    classifier: Option<(&ClassifierSource, &EmbeddingDb)>,
    progress: bool,
) -> Result<EpnEval> {
    let device = inference_device();
    let (state, model) = load_epn(run_dir, &device)?;
    let model = model.valid();
    if state.classes != class_names {
        bail!(
            "{}: the run's classes {:?} differ from the dataset's",
            run_dir.display(),
            state.classes
        );
    }
    let probs = if model.config.variant.has_class_input() {
        let path = state
            .options
            .classifier
            .as_deref()
            .context("class variant run without a classifier")?;
        let (source, _) = ClassifierSource::load(Path::new(path), &device)
            .with_context(|| format!("loading the classifier {path} this run was trained with"))?;
        Some(class_vectors(&source, samples, progress)?)
    } else {
        None
    };
    let nc = model.config.n_classes;
    let pb = bar(
        samples.len(),
        run_dir
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("epn"),
        progress,
    );
    let mut out = EpnEval::default();
    let mut acc = ClassAcc::default();
    let positions: Vec<usize> = (0..samples.len()).collect();
    for chunk in positions.chunks(CHUNK) {
        let refs: Vec<&Sample> = chunk.iter().map(|&i| &samples[i]).collect();
        let b = load_batch(&refs, &vec![Augment::NONE; refs.len()], true)?;
        let p: Option<Vec<f32>> = probs.as_ref().map(|p| {
            chunk
                .iter()
                .flat_map(|&i| p[i * nc..(i + 1) * nc].iter().copied())
                .collect()
        });
        let pred = to_vec(epn_forward(&model, &b, p.as_deref(), &device))?;
        let mut complete_inputs = Vec::new();
        for (k, s) in refs.iter().enumerate() {
            let sdf = read_grid32(s.scan.as_ref().expect("scan samples"))?;
            let gt = grid(
                b.target[k * GRID_VOXELS..(k + 1) * GRID_VOXELS]
                    .iter()
                    .map(|&v| log_to_df(v))
                    .collect(),
            );
            let pr = grid(
                pred[k * GRID_VOXELS..(k + 1) * GRID_VOXELS]
                    .iter()
                    .map(|&v| log_to_df(v))
                    .collect(),
            );
            match l1_error(&sdf, &gt, &pr) {
                Some(e) => out.l1.add(&class_names[s.class], e),
                None => out.skipped += 1,
            }
            if classifier.is_some() {
                complete_inputs.push(encode_complete(&compose_prediction(&sdf, &pr)?)?);
            }
        }
        if let Some((c, db)) = classifier {
            for ((pp, e), s) in c.classify(&complete_inputs)?.iter().zip(&refs) {
                acc.add(pp, e, s.class, db);
            }
        }
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    out.classification = classifier.map(|_| acc.finish());
    Ok(out)
}

/// Baseline "input distances as prediction": the scan's `min(|sdf|, 3)` as the DF.
pub fn baseline_input(samples: &[Sample], class_names: &[String]) -> Result<(MeanByClass, usize)> {
    let mut m = MeanByClass::new();
    let mut skipped = 0;
    for s in samples {
        let sdf = read_grid32(s.scan.as_ref().context("scan sample")?)?;
        let gt = read_grid32(&s.df)?;
        match l1_error(&sdf, &gt, &sdf.map(|&v| input_distance(v))) {
            Some(e) => m.add(&class_names[s.class], e),
            None => skipped += 1,
        }
    }
    Ok((m, skipped))
}

/// The voxel-wise mean of the training DFs.
pub fn mean_shape(train_complete: &[Sample]) -> Result<Grid<f32>> {
    if train_complete.is_empty() {
        bail!("the training split is empty: no mean shape");
    }
    let mut sum = vec![0.0f64; GRID_VOXELS];
    for s in train_complete {
        for (a, &v) in sum.iter_mut().zip(read_grid32(&s.df)?.data()) {
            *a += v.clamp(0.0, crate::conventions::TRUNCATION) as f64;
        }
    }
    let n = train_complete.len() as f64;
    Ok(grid(sum.into_iter().map(|v| (v / n) as f32).collect()))
}

/// Baseline "mean training shape": the same prediction ([`mean_shape`]) for every scan.
pub fn baseline_mean_shape(
    samples: &[Sample],
    mean: &Grid<f32>,
    class_names: &[String],
) -> Result<(MeanByClass, usize)> {
    let mut m = MeanByClass::new();
    let mut skipped = 0;
    for s in samples {
        let sdf = read_grid32(s.scan.as_ref().context("scan sample")?)?;
        let gt = read_grid32(&s.df)?;
        match l1_error(&sdf, &gt, mean) {
            Some(e) => m.add(&class_names[s.class], e),
            None => skipped += 1,
        }
    }
    Ok((m, skipped))
}

/// The loss kind is part of a run's options; re-exported for the report.
pub fn loss_name(kind: Option<LossKind>) -> &'static str {
    kind.map(LossKind::name).unwrap_or("cross-entropy")
}
