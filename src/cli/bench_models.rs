//! `shapecomplete bench-models`: the two networks alone, timed on fixed inputs through
//! the service's own model loading (`model::EpnModel`, `model::ClassifierModel`), one
//! call at a time on this thread. Each input is a scan encoded as the service encodes
//! it; the EPN gets the classifier's probabilities of the same scan, as in a completion.
//! `--write DIR` leaves the inputs and tract's outputs as raw little-endian f32 files
//! (`input.f32`, `probabilities.f32` (also the EPN's class input), `embedding.f32`,
//! `df_log.f32`; `inputs.json` names their shapes), so that another runtime can be timed on
//! exactly these inputs and its outputs compared (scripts/ort_bench.sh does, with
//! onnxruntime); `--profile N` prints where each plan spends its time. Imports
//! `bench` (the sample scans, the summary), `grid`, `model` and `pipeline` (file names).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::bench::Summary;
use crate::grid::{self, Grid};
use crate::model::{ClassifierModel, EpnModel, GraphForm, Profile, encode_partial};
use crate::pipeline::{CLASSIFIER_FILE, EPN_FILE};

/// The flags of `bench-models`.
#[derive(clap::Args, Debug)]
pub struct BenchModelsArgs {
    /// Timed passes over all the inputs.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Untimed passes first.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Partial scans (.sdf, 32³) to use as inputs (default: the viewer's six sample
    /// scans).
    #[arg(long, value_delimiter = ',', value_name = "FILE,…")]
    pub scans: Vec<PathBuf>,
    /// Write the inputs and tract's outputs here (raw little-endian f32, described by
    /// `inputs.json`).
    #[arg(long, value_name = "DIR")]
    pub write: Option<PathBuf>,
    /// Also profile each plan node by node over this many runs (0: no profile).
    #[arg(long, value_name = "RUNS", default_value_t = 0)]
    pub profile: usize,
    /// The graph tract plans: `rewritten` (what the service runs: strided
    /// ConvTranspose nodes as phase convolutions) or `as-exported` (the file's own).
    #[arg(long, value_enum, default_value_t = Form::Rewritten)]
    pub graph: Form,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Directory with classifier.onnx and epn.onnx.
    #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
    pub models: PathBuf,
}

/// `--graph`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// [`GraphForm::Rewritten`].
    Rewritten,
    /// [`GraphForm::AsExported`].
    AsExported,
}

/// One network's timings.
#[derive(Debug, Serialize)]
pub struct ModelTimes {
    /// Median and spread of one call, milliseconds.
    pub summary: Summary,
    /// Every timed call, milliseconds, in the order they ran.
    pub calls_ms: Vec<f64>,
    /// The plan's profile (with `--profile`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
}

/// The report of `bench-models`.
#[derive(Debug, Serialize)]
pub struct BenchModelsReport {
    /// Always `"tract"`.
    pub runtime: &'static str,
    /// The graph tract planned.
    pub graph: Form,
    /// The inputs' names (file stems or sample names).
    pub inputs: Vec<String>,
    /// Timed passes over the inputs.
    pub runs: usize,
    /// The classifier, one scan per call.
    pub classifier: ModelTimes,
    /// The EPN, one scan and its class probabilities per call.
    pub epn: ModelTimes,
}

fn scans(files: &[PathBuf]) -> Result<Vec<(String, Grid<f32>)>> {
    if files.is_empty() {
        return Ok(crate::bench::sample_scans()?);
    }
    files
        .iter()
        .map(|f| {
            let g = grid::io::read_grid(f).with_context(|| format!("--scans: {}", f.display()))?;
            let name = f.file_stem().unwrap_or_default().to_string_lossy();
            Ok((name.into_owned(), g))
        })
        .collect()
}

fn write_f32(dir: &Path, name: &str, rows: &[Vec<f32>]) -> Result<()> {
    let bytes: Vec<u8> = rows
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let path = dir.join(name);
    std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn time(calls: &mut Vec<f64>, f: impl FnOnce() -> Result<()>) -> Result<()> {
    let t = Instant::now();
    f()?;
    calls.push(t.elapsed().as_secs_f64() * 1e3);
    Ok(())
}

/// Runs `bench-models`: prints a Markdown summary (and writes `--write`, `--json`).
pub fn run(a: &BenchModelsArgs) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scans = scans(&a.scans)?;
    let inputs = scans
        .iter()
        .map(|(name, g)| encode_partial(g).with_context(|| format!("--scans: {name}")))
        .collect::<Result<Vec<_>>>()?;
    let form = match a.graph {
        Form::Rewritten => GraphForm::Rewritten,
        Form::AsExported => GraphForm::AsExported,
    };
    let classifier = ClassifierModel::load_as(a.models.join(CLASSIFIER_FILE), form)?;
    let epn = EpnModel::load_as(a.models.join(EPN_FILE), form)?;
    // The classifier's outputs are the EPN's class inputs, as in a completion.
    let classified = inputs
        .iter()
        .map(|x| classifier.classify_encoded(x))
        .collect::<Result<Vec<_>, _>>()?;
    let probs: Vec<Vec<f32>> = classified.iter().map(|(p, _)| p.clone()).collect();
    let df_log = inputs
        .iter()
        .zip(&probs)
        .map(|(x, p)| epn.predict_log(x, p))
        .collect::<Result<Vec<_>, _>>()?;
    let (mut c_ms, mut e_ms) = (Vec::new(), Vec::new());
    for pass in 0..a.warmup + a.runs {
        let (mut c, mut e) = (Vec::new(), Vec::new());
        for (x, p) in inputs.iter().zip(&probs) {
            time(&mut c, || {
                classifier.classify_encoded(x).map(drop).map_err(Into::into)
            })?;
            time(&mut e, || {
                epn.predict_log(x, p).map(drop).map_err(Into::into)
            })?;
        }
        if pass >= a.warmup {
            c_ms.extend(c);
            e_ms.extend(e);
        }
    }
    let (c_prof, e_prof) = if a.profile > 0 {
        (
            Some(classifier.profile(&inputs[0], a.profile)?),
            Some(epn.profile(&inputs[0], &probs[0], a.profile)?),
        )
    } else {
        (None, None)
    };
    let summary = |v: &[f64]| Summary::of(v).expect("at least one timed call");
    let report = BenchModelsReport {
        runtime: "tract",
        graph: a.graph,
        inputs: scans.iter().map(|(n, _)| n.clone()).collect(),
        runs: a.runs,
        classifier: ModelTimes {
            summary: summary(&c_ms),
            calls_ms: c_ms,
            profile: c_prof,
        },
        epn: ModelTimes {
            summary: summary(&e_ms),
            calls_ms: e_ms,
            profile: e_prof,
        },
    };
    if let Some(dir) = &a.write {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        write_f32(dir, "input.f32", &inputs)?;
        let emb: Vec<Vec<f32>> = classified.iter().map(|(_, e)| e.clone()).collect();
        write_f32(dir, "probabilities.f32", &probs)?;
        write_f32(dir, "embedding.f32", &emb)?;
        write_f32(dir, "df_log.f32", &df_log)?;
        let desc = serde_json::json!({
            "inputs": report.inputs,
            "input": [1, 2, 32, 32, 32],
            "class_probs": [1, epn.class_inputs()],
            "class_probs_file": "probabilities.f32",
            "probabilities": [1, classifier.n_classes()],
            "embedding": [1, classifier.embedding_dim()],
            "df_log": [1, 1, 32, 32, 32],
        });
        let path = dir.join("inputs.json");
        std::fs::write(&path, serde_json::to_string_pretty(&desc)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{}", to_markdown(&report));
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn to_markdown(r: &BenchModelsReport) -> String {
    let mut s = format!(
        "tract ({:?} graph), one thread: {} inputs × {} runs\n\n| model | median ms | p10 ms | p90 ms |\n| --- | --- | --- | --- |\n",
        r.graph,
        r.inputs.len(),
        r.runs
    );
    for (name, t) in [("classifier", &r.classifier), ("epn", &r.epn)] {
        let m = &t.summary;
        s += &format!(
            "| {name} | {:.3} | {:.3} | {:.3} |\n",
            m.median_ms, m.p10_ms, m.p90_ms
        );
    }
    for (name, t) in [("classifier", &r.classifier), ("epn", &r.epn)] {
        if let Some(p) = &t.profile {
            s += &format!(
                "\n{name} profile ({} runs, median total {:.3} ms)\n\n| node | op | median ms | share |\n| --- | --- | --- | --- |\n",
                p.runs, p.total_ms
            );
            for n in &p.nodes {
                let share = 100.0 * n.median_ms / p.total_ms.max(f64::MIN_POSITIVE);
                s += &format!(
                    "| {} | {} | {:.3} | {share:.1} % |\n",
                    n.node, n.op, n.median_ms
                );
            }
        }
    }
    s
}
