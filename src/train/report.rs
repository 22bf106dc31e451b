//! The training report: every run and two trivial baselines evaluated on the test split,
//! written as `report.json`, `report.md` (the paper's Table 1 / Table 2 layout) and one
//! loss-curve PNG per run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::checkpoint::{Network, RunState};
use super::classifier_source::ClassifierSource;
use super::data::{check_files, complete_samples, scan_samples};
use super::evaluate::{
    ClassificationEval, EmbeddingDb, baseline_input, baseline_mean_shape, embedding_db,
    evaluate_classifier, evaluate_epn_run, loss_name, mean_shape,
};
use super::plot::plot_losses;
use super::training::inference_device;
use crate::dataset::{Manifest, Split};
use crate::metrics::MeanByClass;

/// One row of the completion table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompletionRow {
    /// Method label.
    pub method: String,
    /// Run directory (none for baselines).
    pub run: Option<String>,
    /// Mean ℓ1@32³ per class.
    pub per_class: BTreeMap<String, f32>,
    /// Mean over all evaluated test scans.
    pub overall: Option<f32>,
    /// Evaluated test scans.
    pub evaluated: usize,
    /// Test scans without an evaluated voxel.
    pub skipped: usize,
}

/// One column of the classification / retrieval table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassificationRow {
    /// Method label.
    pub method: String,
    /// Run directory.
    pub run: String,
    /// Accuracy and retrieval.
    pub result: ClassificationEval,
}

/// Summary of one run's training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Run directory.
    pub run: String,
    /// Network label.
    pub network: String,
    /// Base width.
    pub width: usize,
    /// Loss.
    pub loss: String,
    /// Epochs finished / planned.
    pub epochs: [usize; 2],
    /// Optimizer steps.
    pub steps: usize,
    /// Training time (s).
    pub seconds: f64,
    /// Last epoch's mean training loss.
    pub final_train_loss: Option<f32>,
    /// Last epoch's test loss.
    pub final_test_loss: Option<f32>,
    /// Mean training throughput over the epochs.
    pub samples_per_second: Option<f32>,
    /// Loss-curve image (file name inside the report directory).
    pub curve: String,
}

/// The whole report (`report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Dataset directory.
    pub data_dir: String,
    /// Class names.
    pub classes: Vec<String>,
    /// Training shapes / scans.
    pub train: [usize; 2],
    /// Test shapes / scans.
    pub test: [usize; 2],
    /// Table 1.
    pub completion: Vec<CompletionRow>,
    /// Table 2.
    pub classification: Vec<ClassificationRow>,
    /// Per-run training summaries.
    pub runs: Vec<RunSummary>,
}

fn row(method: String, run: Option<String>, m: &MeanByClass, skipped: usize) -> CompletionRow {
    CompletionRow {
        method,
        run,
        per_class: m.per_class().into_iter().map(|(c, v, _)| (c, v)).collect(),
        overall: m.overall(),
        evaluated: m.count(),
        skipped,
    }
}

fn run_name(dir: &Path) -> String {
    dir.file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string()
}

fn summary(dir: &Path, s: &RunState, curve: String) -> RunSummary {
    let width = match s.network {
        Network::Epn(c) => c.width,
        Network::Classifier(c) => c.width,
    };
    let last = s.history.last();
    let sps: Vec<f32> = s.history.iter().map(|r| r.samples_per_second).collect();
    RunSummary {
        run: dir.display().to_string(),
        network: s.network.label().to_string(),
        width,
        loss: loss_name(s.options.loss).to_string(),
        epochs: [s.history.len(), s.options.epochs],
        steps: s.steps,
        seconds: s.seconds,
        final_train_loss: last.map(|r| r.train_loss),
        final_test_loss: last.and_then(|r| r.test_loss),
        samples_per_second: (!sps.is_empty()).then(|| sps.iter().sum::<f32>() / sps.len() as f32),
        curve,
    }
}

/// Evaluates `runs` (run directories) on the dataset in `data` and writes the report
/// files to `out`. The classifier for the EPN rows' classification and retrieval is
/// `classifier` (an exported `.onnx`, e.g. the committed `models/classifier.onnx`, whose
/// training run is gone) when given, else the first classifier run; either way each
/// classifier gets its own row.
pub fn write_report(
    data: &Path,
    runs: &[PathBuf],
    classifier_file: Option<&Path>,
    out: &Path,
    progress: bool,
) -> Result<Report> {
    let manifest = Manifest::load(data)?;
    let classes = manifest.classes.clone();
    let test = scan_samples(&manifest, data, Split::Test);
    let train_complete = complete_samples(&manifest, data, Split::Train);
    if test.is_empty() {
        bail!(
            "{}: the test split has no scans to evaluate",
            data.display()
        );
    }
    check_files(&test)?;
    check_files(&train_complete)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;

    let mut states = Vec::new();
    for r in runs {
        states.push((r.clone(), RunState::load(r)?));
    }

    let mut completion = Vec::new();
    let (m, sk) = baseline_input(&test, &classes)?;
    completion.push(row(
        "input distances as prediction (baseline)".into(),
        None,
        &m,
        sk,
    ));
    let mean = mean_shape(&train_complete)?;
    let (m, sk) = baseline_mean_shape(&test, &mean, &classes)?;
    completion.push(row("mean training shape (baseline)".into(), None, &m, sk));

    let device = inference_device();
    let mut classifier: Option<(ClassifierSource, EmbeddingDb)> = None;
    let mut classification = Vec::new();
    if let Some(file) = classifier_file {
        if file.is_dir() {
            bail!(
                "--classifier {}: expected an exported .onnx file (give a classifier run \
                 directory with --runs)",
                file.display()
            );
        }
        let (source, names) = ClassifierSource::load(file, &device)?;
        if let Some(names) = names
            && names != classes
        {
            bail!(
                "{}: the classifier's classes {names:?} differ from the dataset's {classes:?}",
                file.display()
            );
        }
        if source.n_classes() != classes.len() {
            bail!(
                "{}: the classifier has {} classes, the dataset {}",
                file.display(),
                source.n_classes(),
                classes.len()
            );
        }
        let db = embedding_db(&source, &train_complete, progress)?;
        let result = evaluate_classifier(&source, &test, &db, progress)?;
        classification.push(ClassificationRow {
            method: format!(
                "3D-CNN {} on partial input",
                file.file_name()
                    .and_then(|n| n.to_str())
                    .unwrap_or("classifier")
            ),
            run: file.display().to_string(),
            result,
        });
        classifier = Some((source, db));
    }
    for (dir, s) in &states {
        if let Network::Classifier(c) = s.network {
            if s.classes != classes {
                bail!(
                    "{}: the run's classes differ from the dataset's",
                    dir.display()
                );
            }
            let (source, _) = ClassifierSource::load(dir, &device)?;
            let db = embedding_db(&source, &train_complete, progress)?;
            let result = evaluate_classifier(&source, &test, &db, progress)?;
            classification.push(ClassificationRow {
                method: format!(
                    "3D-CNN (w{}, {} ep) on partial input",
                    c.width,
                    s.history.len()
                ),
                run: dir.display().to_string(),
                result,
            });
            if classifier.is_none() {
                classifier = Some((source, db));
            }
        }
    }
    for (dir, s) in &states {
        if let Network::Epn(c) = s.network {
            let ev = evaluate_epn_run(
                dir,
                &test,
                &classes,
                classifier.as_ref().map(|(a, b)| (a, b)),
                progress,
            )?;
            let label = format!(
                "3D-{} (w{}, {}, {} ep)",
                c.variant.name().replacen("epn", "EPN", 1),
                c.width,
                loss_name(s.options.loss),
                s.history.len()
            );
            completion.push(row(
                label.clone(),
                Some(dir.display().to_string()),
                &ev.l1,
                ev.skipped,
            ));
            if let Some(result) = ev.classification {
                classification.push(ClassificationRow {
                    method: format!("{label} + 3D-CNN on the prediction"),
                    run: dir.display().to_string(),
                    result,
                });
            }
        }
    }

    let mut summaries = Vec::new();
    for (i, (dir, s)) in states.iter().enumerate() {
        let curve = format!("loss_{:02}_{}.png", i, run_name(dir));
        plot_losses(s, &out.join(&curve))?;
        summaries.push(summary(dir, s, curve));
    }

    let train_scans = manifest.scan_count(Split::Train);
    let report = Report {
        data_dir: data.display().to_string(),
        classes,
        train: [manifest.split(Split::Train).len(), train_scans],
        test: [manifest.split(Split::Test).len(), test.len()],
        completion,
        classification,
        runs: summaries,
    };
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )
    .with_context(|| format!("writing {}", out.join("report.json").display()))?;
    std::fs::write(out.join("report.md"), markdown(&report))
        .with_context(|| format!("writing {}", out.join("report.md").display()))?;
    Ok(report)
}

fn f3(v: Option<f32>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "–".into())
}

fn pct(v: f32) -> String {
    format!("{:.1}%", 100.0 * v)
}

/// The Markdown rendering of a report.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# shapecomplete training report\n");
    let _ = writeln!(
        s,
        "Dataset `{}`: {} training shapes ({} scans), {} test shapes ({} scans); classes: {}.\n",
        r.data_dir,
        r.train[0],
        r.train[1],
        r.test[0],
        r.test[1],
        r.classes.join(", ")
    );
    let _ = writeln!(s, "## Shape completion: ℓ1 error at 32³ (paper Table 1)\n");
    let _ = writeln!(
        s,
        "Mean |gt − pred| over the voxels unknown in the input where gt < 2.5 or pred < 2.5 \
         (distances in voxels, clamped at 3), averaged over test scans per class and overall. \
         Lower is better.\n"
    );
    let _ = write!(s, "| Method |");
    for c in &r.classes {
        let _ = write!(s, " {c} |");
    }
    let _ = writeln!(s, " overall | scans |");
    let _ = writeln!(s, "|---|{}---|---|", "---|".repeat(r.classes.len()));
    for row in &r.completion {
        let _ = write!(s, "| {} |", row.method);
        for c in &r.classes {
            let _ = write!(s, " {} |", f3(row.per_class.get(c).copied()));
        }
        let _ = writeln!(s, " **{}** | {} |", f3(row.overall), row.evaluated);
    }
    let _ = writeln!(s);
    if !r.classification.is_empty() {
        let _ = writeln!(s, "## Classification and shape retrieval (paper Table 2)\n");
        let _ = writeln!(
            s,
            "Classification: share of partial test scans whose most probable class is right. \
             Retrieval: share of the 3 nearest training shapes (classifier embedding of their \
             complete DFs) that have the query's class. An EPN column classifies the completed \
             scan: the input's distances where it observed the voxel, the EPN's prediction \
             elsewhere. The same partial test inputs in every column.\n"
        );
        let _ = write!(s, "| |");
        for c in &r.classification {
            let _ = write!(s, " {} |", c.method);
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "|---|{}", "---|".repeat(r.classification.len()));
        let _ = write!(s, "| Classification |");
        for c in &r.classification {
            let _ = write!(s, " {} |", pct(c.result.accuracy));
        }
        let _ = writeln!(s);
        let _ = write!(s, "| Shape retrieval (top 3) |");
        for c in &r.classification {
            let _ = write!(s, " {} |", pct(c.result.retrieval));
        }
        let _ = writeln!(s, "\n");
    }
    let _ = writeln!(s, "## Runs\n");
    let _ = writeln!(
        s,
        "| Run | Network | Width | Loss | Epochs | Steps | Time | Samples/s | Final train loss | Final test loss |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for u in &r.runs {
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {}/{} | {} | {:.0} s | {} | {} | {} |",
            u.run,
            u.network,
            u.width,
            u.loss,
            u.epochs[0],
            u.epochs[1],
            u.steps,
            u.seconds,
            u.samples_per_second
                .map(|v| format!("{v:.1}"))
                .unwrap_or_else(|| "–".into()),
            f3(u.final_train_loss),
            f3(u.final_test_loss)
        );
    }
    let _ = writeln!(
        s,
        "\nLoss curves: x = optimizer step, y = loss; light blue = per-step training loss, blue = \
         its moving average, dark blue dots = epoch mean training loss, orange = test loss per \
         epoch.\n"
    );
    for u in &r.runs {
        let _ = writeln!(s, "![{} ({})]({})\n", u.network, u.run, u.curve);
    }
    s
}
