//! `shapecomplete-train bench-train`: the flags of the trainer's throughput benchmark
//! (`train::throughput`), its one-line summary printed and the report optionally
//! written as JSON (the layout `scripts/train_speed.py` writes for PyTorch).

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::train::throughput::{BenchNetwork, TrainBenchSpec, bench_train};

/// The flags of `bench-train`.
#[derive(clap::Args, Debug)]
pub struct BenchTrainArgs {
    /// Network: epn (epn-unet-class, smooth-l1, as the committed epn.onnx) or classifier.
    #[arg(long, value_parser = parse_network, default_value = "epn")]
    pub network: BenchNetwork,
    /// Base channel width.
    #[arg(long, default_value_t = 16)]
    pub width: usize,
    /// Batch size (at least 2: batch norm).
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Untimed steps first.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Timed steps (forward + backward + Adam each).
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Worker threads (default: rayon's, RAYON_NUM_THREADS or one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the weights and the random batches.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

fn parse_network(s: &str) -> Result<BenchNetwork, String> {
    match s {
        "epn" => Ok(BenchNetwork::Epn),
        "classifier" => Ok(BenchNetwork::Classifier),
        _ => Err(format!("unknown network {s:?}: use epn or classifier")),
    }
}

/// Runs `bench-train`: prints the summary (and writes the JSON to `--json`).
pub fn run(a: &BenchTrainArgs) -> Result<()> {
    let report = bench_train(&TrainBenchSpec {
        network: a.network,
        width: a.width,
        batch: a.batch,
        warmup: a.warmup,
        steps: a.steps,
        threads: a.threads,
        seed: a.seed,
    })?;
    println!("{}", report.summary());
    if let Some(path) = &a.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
