//! `shapecomplete-train`: the offline trainer's command line (feature `train`). It parses
//! the arguments and calls one library function per command (the command bodies are
//! `shapecomplete::cli::train`, over `shapecomplete::train`).

use anyhow::Result;
use clap::{Parser, Subcommand};
use shapecomplete::cli::train::{bench, dataset, describe, export, fit};

/// Train, export and evaluate the 3D-EPN and the 3D classifier on a dataset directory
/// (a `manifest.json` with `.sdf` scans and `.df` targets at 32³).
#[derive(Parser)]
#[command(name = "shapecomplete-train", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate training pairs: virtual scans (.sdf) and exact distance fields (.df) of
    /// procedural shapes or of a mesh library, with disjoint train/test splits.
    Dataset(dataset::DatasetArgs),
    /// Train the 3D classifier on partial scans and complete shapes together.
    TrainClassifier(fit::TrainClassifierArgs),
    /// Train a 3D-EPN variant.
    TrainEpn(fit::TrainEpnArgs),
    /// Time training steps (forward + backward + Adam) of the EPN or the classifier on
    /// random batches: median samples/s (see scripts/train_speed.sh).
    BenchTrain(bench::BenchTrainArgs),
    /// Export a run to ONNX (written only if tract matches burn within 1e-4).
    Export(export::ExportArgs),
    /// Evaluate runs and baselines on the test split; write JSON, Markdown and loss curves.
    Report(export::ReportArgs),
    /// Write a tiny synthetic dataset (balls, boxes, rods) for smoke tests of the trainer.
    SyntheticDataset(dataset::SyntheticArgs),
    /// Import Sweet Home 3D catalogs (the default catalog of Debian's sweethome3d and the
    /// BlendSwap-CC-0 pack of sweethome3d-furniture) into a <class>/<model>.obj mesh
    /// library with a fixed database / validation / test split (split.json).
    ImportCatalog(shapecomplete::sources::catalog::ImportArgs),
    /// Import vehicles from Debian game data (the RC aircraft of crrcsim-data, the cars
    /// of trigger-rally-data, the ships of 0ad-data) into a <class>/<model>.obj mesh
    /// library with the same fixed split, on its own or added to an import-catalog
    /// library (one split.json).
    ImportVehicles(shapecomplete::sources::vehicles::VehicleArgs),
    /// Merge dataset directories (same resolution and class order) into one: their files
    /// are hard-linked (or copied) under <out>/<k>/, their splits concatenated.
    MergeDatasets(dataset::MergeDatasetsArgs),
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {}", describe(&e));
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::TrainClassifier(a) => fit::run_classifier(&a),
        Command::TrainEpn(a) => fit::run_epn(&a),
        Command::BenchTrain(a) => bench::run(&a),
        Command::Export(a) => export::run_export(&a),
        Command::Report(a) => export::run_report(&a),
        Command::Dataset(a) => dataset::run_dataset(&a),
        Command::ImportCatalog(a) => shapecomplete::sources::catalog::run_import(&a),
        Command::ImportVehicles(a) => shapecomplete::sources::vehicles::run_import_vehicles(&a),
        Command::MergeDatasets(a) => dataset::run_merge(&a),
        Command::SyntheticDataset(a) => dataset::run_synthetic(&a),
    }
}
