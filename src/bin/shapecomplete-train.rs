//! `shapecomplete-train`: the offline trainer's command line (feature `train`). A thin
//! layer over `shapecomplete::train`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use shapecomplete::train::checkpoint::{LossKind, TrainOptions};
use shapecomplete::train::models::EpnVariant;
use shapecomplete::train::{onnx, report, synthetic, training};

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
    Dataset(DatasetArgs),
    /// Train the 3D classifier on partial scans and complete shapes together.
    TrainClassifier(TrainClassifierArgs),
    /// Train a 3D-EPN variant.
    TrainEpn(TrainEpnArgs),
    /// Export a run to ONNX (written only if tract matches burn within 1e-4).
    Export(ExportArgs),
    /// Evaluate runs and baselines on the test split; write JSON, Markdown and loss curves.
    Report(ReportArgs),
    /// Write a tiny synthetic dataset (balls, boxes, rods) for smoke tests of the trainer.
    SyntheticDataset(SyntheticArgs),
    /// Import Sweet Home 3D catalogs (the default catalog of Debian's sweethome3d and the
    /// BlendSwap-CC-0 pack of sweethome3d-furniture) into a <class>/<model>.obj mesh
    /// library with a fixed database / validation / test split (split.json).
    ImportCatalog(shapecomplete::sources::catalog::ImportArgs),
    /// Merge dataset directories (same resolution and class order) into one: their files
    /// are hard-linked (or copied) under <out>/<k>/, their splits concatenated.
    MergeDatasets(MergeDatasetsArgs),
}

#[derive(Args)]
struct MergeDatasetsArgs {
    /// Output dataset directory (must be new or empty).
    #[arg(long)]
    out: PathBuf,
    /// A source dataset directory (with manifest.json); repeat, in order. With
    /// --shards: a shard folder of `dataset --shard I/N` (all N, any order).
    #[arg(long = "from", required = true, num_args = 1..)]
    from: Vec<PathBuf>,
    /// The sources are the N shards of one `dataset --shard I/N` build: check they are
    /// complete (every shard once, the same arguments) and write the dataset a single
    /// build writes (the same manifest.json and files, no <k>/ folders).
    #[arg(long)]
    shards: bool,
}

#[derive(Args)]
struct DatasetArgs {
    /// Output directory (manifest.json, train/<class>/..., test/<class>/...).
    #[arg(long)]
    out: PathBuf,
    /// Training shapes per class.
    #[arg(long, default_value_t = 100)]
    train_per_class: usize,
    /// Test shapes per class (never the same shapes as training).
    #[arg(long, default_value_t = 10)]
    test_per_class: usize,
    /// Partial scans (camera trajectories) per shape; trajectory t has 1, 2, 3, 4, 6 or 9
    /// views (t mod 6).
    #[arg(long, default_value_t = 6)]
    trajectories: usize,
    /// Dataset seed: fixes the shapes (disjoint seed ranges per split) and trajectories.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Use the meshes of this library (<class>/<model>.{obj,ply,off,stl}) instead of the
    /// procedural generator.
    #[arg(long)]
    mesh_library: Option<PathBuf>,
    /// Grid resolution of the pairs.
    #[arg(long, default_value_t = 32)]
    resolution: usize,
    /// Simulate Kinect-like sensor noise in the scans.
    #[arg(long)]
    noise: bool,
    /// Heading of the objects: canonical (front towards +z) or random (each model
    /// turned about +y by its own yaw, recorded in the manifest; targets turned alike).
    #[arg(long, default_value = "canonical", value_parser = parse_heading)]
    heading: shapecomplete::dataset::HeadingSampling,
    /// Put a floor under the objects in the scans (the targets hold the object alone).
    #[arg(long)]
    floor: bool,
    /// Scan one part of the mesh library's fixed split (see `import-catalog`):
    /// database (into the train split, at most --train-per-class per class), validation
    /// or test (into the test split, at most --test-per-class per class). Required for a
    /// library with a split.json.
    #[arg(
        long,
        value_parser = shapecomplete::sources::split::LibraryPart::parse,
        requires = "mesh_library"
    )]
    split: Option<shapecomplete::sources::split::LibraryPart>,
    /// Make only shard I of N (0-based, e.g. 0/3; I = JOB_COMPLETION_INDEX of an
    /// Indexed Job): every N-th planned model from the I-th, into OUT with shard.json
    /// instead of manifest.json. Join all N with `merge-datasets --shards`.
    #[arg(long, value_name = "I/N")]
    shard: Option<shapecomplete::shard::Shard>,
}

fn parse_heading(s: &str) -> Result<shapecomplete::dataset::HeadingSampling, String> {
    shapecomplete::dataset::HeadingSampling::parse(s)
        .ok_or_else(|| format!("unknown heading {s:?}: use canonical or random"))
}

#[derive(Args)]
struct SyntheticArgs {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Training shapes per class.
    #[arg(long, default_value_t = 20)]
    train_per_class: usize,
    /// Test shapes per class.
    #[arg(long, default_value_t = 5)]
    test_per_class: usize,
    /// Partial scans per shape.
    #[arg(long, default_value_t = 2)]
    scans: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args)]
struct Common {
    /// Dataset directory (with manifest.json).
    #[arg(long)]
    data: PathBuf,
    /// Run directory for checkpoints (created; must not hold a run unless --resume).
    #[arg(long)]
    out: PathBuf,
    /// Base channel width.
    #[arg(long, default_value_t = 16)]
    width: usize,
    /// Epochs in total (may be raised when resuming).
    #[arg(long, default_value_t = 20)]
    epochs: usize,
    /// Batch size (at least 2: batch norm).
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Initial Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Halve the learning rate every this many epochs (0: constant).
    #[arg(long, default_value_t = 20)]
    lr_step: usize,
    /// Largest random shift of the augmentation, in voxels per axis (0: off).
    #[arg(long, default_value_t = 2)]
    max_shift: i32,
    /// Largest relative scale jitter of the augmentation: each sample's scan and target
    /// scaled about the grid's centre by a factor in 1 − S ..= 1 + S, as a box fit that
    /// is off by that much would (0: off; e.g. 0.1).
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    scale_jitter: f32,
    /// Seed of weights, shuffling and augmentation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Stop with a checkpoint after this many minutes (resume later with --resume).
    #[arg(long)]
    max_minutes: Option<f64>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct TrainClassifierArgs {
    #[command(flatten)]
    common: Common,
    /// Embedding length.
    #[arg(long, default_value_t = 128)]
    embedding: usize,
}

#[derive(Args)]
struct TrainEpnArgs {
    #[command(flatten)]
    common: Common,
    /// Network variant: epn, epn-unet or epn-unet-class.
    #[arg(long, value_parser = parse_variant, default_value = "epn-unet-class")]
    variant: EpnVariant,
    /// Classifier for the class vector (epn-unet-class): an exported .onnx file or a
    /// classifier run directory.
    #[arg(long)]
    classifier: Option<PathBuf>,
    /// Loss: masked-l1 (unknown voxels, the paper) or smooth-l1 (all voxels).
    #[arg(long, value_parser = parse_loss, default_value = "masked-l1")]
    loss: LossKind,
}

#[derive(Args)]
struct ExportArgs {
    /// Run directory (EPN or classifier).
    #[arg(long)]
    checkpoint: PathBuf,
    /// ONNX file to write.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct ReportArgs {
    /// Dataset directory whose test split is evaluated.
    #[arg(long)]
    data: PathBuf,
    /// Run directories (classifier and EPN runs; the first classifier serves the EPN rows).
    #[arg(long, num_args = 1.., required = true)]
    runs: Vec<PathBuf>,
    /// An exported classifier (.onnx, e.g. models/classifier.onnx) for the EPN rows'
    /// classification and retrieval, with a row of its own (default: the first
    /// classifier run of --runs).
    #[arg(long)]
    classifier: Option<PathBuf>,
    /// Output directory for report.json, report.md and the loss curves.
    #[arg(long)]
    out: PathBuf,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

fn parse_variant(s: &str) -> Result<EpnVariant, String> {
    EpnVariant::parse(s)
        .ok_or_else(|| format!("unknown variant {s:?}: use epn, epn-unet or epn-unet-class"))
}

fn parse_loss(s: &str) -> Result<LossKind, String> {
    match s {
        "masked-l1" => Ok(LossKind::MaskedL1),
        "smooth-l1" => Ok(LossKind::SmoothL1),
        _ => Err(format!("unknown loss {s:?}: use masked-l1 or smooth-l1")),
    }
}

fn options(c: &Common, loss: Option<LossKind>, classifier: Option<&PathBuf>) -> TrainOptions {
    TrainOptions {
        epochs: c.epochs,
        batch: c.batch,
        lr: c.lr,
        lr_step: c.lr_step,
        seed: c.seed,
        max_shift: c.max_shift,
        max_scale: c.scale_jitter,
        loss,
        classifier: classifier.map(|p| p.display().to_string()),
    }
}

fn print_state(s: &shapecomplete::train::checkpoint::RunState, out: &std::path::Path) {
    let last = s.history.last();
    println!(
        "{}: {}/{} epochs, {} steps, {:.0} s{}{}; run directory {}",
        s.network.label(),
        s.history.len(),
        s.options.epochs,
        s.steps,
        s.seconds,
        last.map(|r| format!(", train loss {:.4}", r.train_loss))
            .unwrap_or_default(),
        last.and_then(|r| r.test_metric)
            .map(|m| format!(", test metric {m:.4}"))
            .unwrap_or_default(),
        out.display()
    );
    if !s.finished() {
        println!("not finished: continue with --resume");
    }
}

/// The error and its causes on one line, skipping causes whose text an outer message
/// already contains (many errors print their source themselves).
fn describe(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if !out.contains(&s) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&s);
        }
    }
    out
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {}", describe(&e));
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::TrainClassifier(a) => {
            let c = &a.common;
            let run = training::ClassifierRun {
                data: c.data.clone(),
                out: c.out.clone(),
                width: c.width,
                embedding_dim: a.embedding,
                options: options(c, None, None),
                resume: c.resume,
                max_minutes: c.max_minutes,
                progress: !c.quiet,
            };
            let s = training::train_classifier(&run)?;
            print_state(&s, &c.out);
        }
        Command::TrainEpn(a) => {
            let c = &a.common;
            if a.classifier.is_some() && !a.variant.has_class_input() {
                eprintln!(
                    "note: --classifier is only used by epn-unet-class; ignored for {}",
                    a.variant
                );
            }
            let run = training::EpnRun {
                data: c.data.clone(),
                out: c.out.clone(),
                variant: a.variant,
                width: c.width,
                options: options(c, Some(a.loss), a.classifier.as_ref()),
                resume: c.resume,
                max_minutes: c.max_minutes,
                progress: !c.quiet,
            };
            let s = training::train_epn(&run)?;
            print_state(&s, &c.out);
        }
        Command::Export(a) => {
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
        }
        Command::Report(a) => {
            let r =
                report::write_report(&a.data, &a.runs, a.classifier.as_deref(), &a.out, !a.quiet)?;
            print!("{}", report::markdown(&r));
            println!("wrote {}", a.out.join("report.md").display());
        }
        Command::Dataset(a) => {
            let spec = shapecomplete::datagen::DatasetSpec {
                out: a.out.clone(),
                train_per_class: a.train_per_class,
                test_per_class: a.test_per_class,
                trajectories: a.trajectories,
                seed: a.seed,
                resolution: a.resolution,
                mesh_library: a.mesh_library.clone(),
                noise: a.noise,
                library_part: a.split,
            };
            let planned = shapecomplete::datagen::planned_models(&spec)?;
            let n = a.shard.map_or(planned, |s| s.share(planned));
            let pb = indicatif::ProgressBar::new(n as u64);
            pb.set_style(
                indicatif::ProgressStyle::with_template(
                    "dataset {bar:40} {pos}/{len} shapes [{elapsed_precise} < {eta_precise}]",
                )
                .expect("valid template"),
            );
            let scene = shapecomplete::dataset::SceneOptions {
                heading: a.heading,
                floor: a.floor,
            };
            if let Some(shard) = a.shard {
                let s =
                    shapecomplete::datagen::generate_dataset_shard(&spec, &scene, shard, &|| {
                        pb.inc(1)
                    })?;
                pb.finish();
                for f in &s.failed {
                    eprintln!("skipped: {}", f.why);
                }
                println!(
                    "wrote shard {shard} to {}: {} of the {planned} planned models ({} skipped); \
                     join all {} shards with `merge-datasets --shards --out DIR --from SHARD...`",
                    a.out.display(),
                    s.models.len(),
                    s.failed.len(),
                    shard.count
                );
                return Ok(());
            }
            let g = shapecomplete::datagen::generate_dataset_with(&spec, &scene, &|| pb.inc(1))?;
            pb.finish();
            for s in &g.skipped {
                eprintln!("skipped: {s}");
            }
            let m = &g.manifest;
            println!(
                "wrote {}: {} training shapes ({} scans) and {} test shapes ({} scans), classes {:?}",
                a.out.display(),
                m.splits.train.len(),
                m.splits.train.iter().map(|e| e.scans.len()).sum::<usize>(),
                m.splits.test.len(),
                m.splits.test.iter().map(|e| e.scans.len()).sum::<usize>(),
                m.classes
            );
        }
        Command::ImportCatalog(a) => shapecomplete::sources::catalog::run_import(&a)?,
        Command::MergeDatasets(a) if a.shards => {
            let (m, r) = shapecomplete::dataset::merge_shards(&a.from, &a.out)?;
            for s in &r.skipped {
                eprintln!("skipped: {s}");
            }
            println!(
                "merged {} shards into {}: {} train shapes ({} scans), {} test shapes ({} \
                 scans); {} files linked, {} copied",
                r.shards,
                a.out.display(),
                m.splits.train.len(),
                m.scan_count(shapecomplete::dataset::Split::Train),
                m.splits.test.len(),
                m.scan_count(shapecomplete::dataset::Split::Test),
                r.linked,
                r.copied
            );
        }
        Command::MergeDatasets(a) => {
            let (m, r) = shapecomplete::dataset::merge(&a.from, &a.out)?;
            for p in &m.parts {
                println!(
                    "{}/  <- {} (seed {}, {} train, {} test shapes)",
                    p.prefix, p.source, p.seed, p.train, p.test
                );
            }
            println!(
                "wrote {}: {} train shapes ({} scans), {} test shapes ({} scans); \
                 {} files linked, {} copied, {} model ids renamed",
                a.out.display(),
                m.splits.train.len(),
                m.scan_count(shapecomplete::dataset::Split::Train),
                m.splits.test.len(),
                m.scan_count(shapecomplete::dataset::Split::Test),
                r.linked,
                r.copied,
                r.renamed
            );
        }
        Command::SyntheticDataset(a) => {
            let m = synthetic::write_synthetic_dataset(
                &a.out,
                a.seed,
                [a.train_per_class, a.test_per_class],
                a.scans,
            )?;
            println!(
                "wrote {}: {} training and {} test shapes of classes {:?}",
                a.out.display(),
                m.splits.train.len(),
                m.splits.test.len(),
                m.classes
            );
        }
    }
    Ok(())
}
