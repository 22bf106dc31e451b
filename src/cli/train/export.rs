//! `shapecomplete-train export` (a run to ONNX, behind the tract parity gate) and
//! `report` (runs and baselines on the test split). Imports `train::onnx` and
//! `train::report`.

use std::path::PathBuf;

use anyhow::Result;

use crate::train::{onnx, report};

/// The flags of `export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// Run directory (EPN or classifier).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// ONNX file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `export` and prints the parity check.
pub fn run_export(a: &ExportArgs) -> Result<()> {
    let r = onnx::export_run(&a.checkpoint, &a.out)?;
    println!(
        "wrote {} (tract vs burn: max |diff| {:.2e} over {} inputs, tolerance {:.0e}; \
         tract inference {:.1} ms, batch 1, median)",
        a.out.display(),
        r.max_abs_diff,
        r.cases,
        onnx::PARITY_TOLERANCE,
        r.tract_ms
    );
    Ok(())
}

/// The flags of `report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Dataset directory whose test split is evaluated.
    #[arg(long)]
    pub data: PathBuf,
    /// Run directories (classifier and EPN runs; the first classifier serves the EPN rows).
    #[arg(long, num_args = 1.., required = true)]
    pub runs: Vec<PathBuf>,
    /// An exported classifier (.onnx, e.g. models/classifier.onnx) for the EPN rows'
    /// classification and retrieval, with a row of its own (default: the first
    /// classifier run of --runs).
    #[arg(long)]
    pub classifier: Option<PathBuf>,
    /// Output directory for report.json, report.md and the loss curves.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `report` and prints it as Markdown.
pub fn run_report(a: &ReportArgs) -> Result<()> {
    let r = report::write_report(&a.data, &a.runs, a.classifier.as_deref(), &a.out, !a.quiet)?;
    print!("{}", report::markdown(&r));
    println!("wrote {}", a.out.join("report.md").display());
    Ok(())
}
