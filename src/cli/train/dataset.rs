//! `shapecomplete-train dataset` (training pairs of procedural shapes or a mesh library,
//! or one shard of them), `merge-datasets` (datasets, or the shards of one build, joined)
//! and `synthetic-dataset` (the trainer's smoke-test data). Imports `datagen`,
//! `capture_sim` (`--capture-mix`), `dataset`, `shard`, `sources::split` and
//! `train::synthetic`.

use std::path::PathBuf;

use anyhow::Result;

use crate::dataset::{HeadingSampling, Manifest, SceneOptions, Split};
use crate::shard::Shard;
use crate::sources::split::LibraryPart;
use crate::train::synthetic;
use crate::{capture_sim, datagen, dataset};

/// The flags of `dataset`.
#[derive(clap::Args)]
pub struct DatasetArgs {
    /// Output directory (manifest.json, train/<class>/..., test/<class>/...).
    #[arg(long)]
    pub out: PathBuf,
    /// Training shapes per class.
    #[arg(long, default_value_t = 100)]
    pub train_per_class: usize,
    /// Test shapes per class (never the same shapes as training).
    #[arg(long, default_value_t = 10)]
    pub test_per_class: usize,
    /// Partial scans (camera trajectories) per shape; trajectory t has 1, 2, 3, 4, 6 or 9
    /// views (t mod 6).
    #[arg(long, default_value_t = 6)]
    pub trajectories: usize,
    /// Dataset seed: fixes the shapes (disjoint seed ranges per split) and trajectories.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Use the meshes of this library (<class>/<model>.{obj,ply,off,stl}) instead of the
    /// procedural generator.
    #[arg(long)]
    pub mesh_library: Option<PathBuf>,
    /// Grid resolution of the pairs.
    #[arg(long, default_value_t = 32)]
    pub resolution: usize,
    /// Simulate Kinect-like sensor noise in the scans.
    #[arg(long)]
    pub noise: bool,
    /// Heading of the objects: canonical (front towards +z) or random (each model
    /// turned about +y by its own yaw, recorded in the manifest; targets turned alike).
    #[arg(long, default_value = "canonical", value_parser = parse_heading)]
    pub heading: HeadingSampling,
    /// Put a floor under the objects in the scans (the targets hold the object alone).
    #[arg(long)]
    pub floor: bool,
    /// Scan one part of the mesh library's fixed split (see `import-catalog`):
    /// database (into the train split, at most --train-per-class per class), validation
    /// or test (into the test split, at most --test-per-class per class). Required for a
    /// library with a split.json.
    #[arg(long, value_parser = LibraryPart::parse, requires = "mesh_library")]
    pub split: Option<LibraryPart>,
    /// Make the scans with the service's own capture stage: per scan, depth frames
    /// rendered under capture conditions drawn from the standard mix (object alone or
    /// on a floor, empty pixels auto / unknown / free, box given / loose / estimated,
    /// exact / Kinect / phone-LiDAR noise, 640×480 or 256×192, 1–6 views, random
    /// heading), fused by `capture::capture` as the server does; the mix goes to the
    /// manifest, each scan's conditions and its target (in the frame the capture stage
    /// chose) to its entry. 32³ only.
    #[arg(long, conflicts_with_all = ["noise", "floor", "heading"])]
    pub capture_mix: bool,
    /// With `--capture-mix`: the share of scans at a random heading about gravity (the
    /// rest canonical, front towards +z). 0 makes data for the classifier the heading
    /// stage scores with, which must know the canonical heading only.
    #[arg(long, default_value_t = capture_sim::standard_mix().random_heading,
          requires = "capture_mix", value_parser = parse_share)]
    pub random_heading: f32,
    /// Make only shard I of N (0-based, e.g. 0/3; I = JOB_COMPLETION_INDEX of an
    /// Indexed Job): every N-th planned model from the I-th, into OUT with shard.json
    /// instead of manifest.json. Join all N with `merge-datasets --shards`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
}

fn parse_share(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a share in [0, 1]")),
    }
}

fn parse_heading(s: &str) -> Result<HeadingSampling, String> {
    HeadingSampling::parse(s)
        .ok_or_else(|| format!("unknown heading {s:?}: use canonical or random"))
}

/// Runs `dataset`: the whole dataset, or with `--shard` one shard of it.
pub fn run_dataset(a: &DatasetArgs) -> Result<()> {
    let spec = datagen::DatasetSpec {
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
    let planned = datagen::planned_models(&spec)?;
    let n = a.shard.map_or(planned, |s| s.share(planned));
    let pb = indicatif::ProgressBar::new(n as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "dataset {bar:40} {pos}/{len} shapes [{elapsed_precise} < {eta_precise}]",
        )
        .expect("valid template"),
    );
    let scene = SceneOptions {
        heading: a.heading,
        floor: a.floor,
    };
    let virtual_scanner = datagen::VirtualScanner {
        noise: a.noise,
        floor: a.floor,
    };
    let capture_scanner = match a.capture_mix {
        true => Some(capture_sim::CaptureScanner::new(dataset::CaptureMix {
            random_heading: a.random_heading,
            ..capture_sim::standard_mix()
        })?),
        false => None,
    };
    let scanner: &dyn datagen::Scanner = match &capture_scanner {
        Some(c) => c,
        None => &virtual_scanner,
    };
    if let Some(shard) = a.shard {
        let s = datagen::generate_dataset_shard(&spec, &scene, scanner, shard, &|| pb.inc(1))?;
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
    let g = datagen::generate_dataset_by(&spec, &scene, scanner, &|| pb.inc(1))?;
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
    Ok(())
}

/// The flags of `merge-datasets`.
#[derive(clap::Args)]
pub struct MergeDatasetsArgs {
    /// Output dataset directory (must be new or empty).
    #[arg(long)]
    pub out: PathBuf,
    /// A source dataset directory (with manifest.json); repeat, in order. With
    /// --shards: a shard folder of `dataset --shard I/N` (all N, any order).
    #[arg(long = "from", required = true, num_args = 1..)]
    pub from: Vec<PathBuf>,
    /// The sources are the N shards of one `dataset --shard I/N` build: check they are
    /// complete (every shard once, the same arguments) and write the dataset a single
    /// build writes (the same manifest.json and files, no <k>/ folders).
    #[arg(long)]
    pub shards: bool,
}

/// Runs `merge-datasets`: the shards of one build (`--shards`), or datasets side by side.
pub fn run_merge(a: &MergeDatasetsArgs) -> Result<()> {
    if a.shards {
        let (m, r) = dataset::merge_shards(&a.from, &a.out)?;
        for s in &r.skipped {
            eprintln!("skipped: {s}");
        }
        println!(
            "merged {} shards into {}: {}",
            r.shards,
            a.out.display(),
            merged(&m, r.linked, r.copied)
        );
        return Ok(());
    }
    let (m, r) = dataset::merge(&a.from, &a.out)?;
    for p in &m.parts {
        println!(
            "{}/  <- {} (seed {}, {} train, {} test shapes)",
            p.prefix, p.source, p.seed, p.train, p.test
        );
    }
    println!(
        "wrote {}: {}, {} model ids renamed",
        a.out.display(),
        merged(&m, r.linked, r.copied),
        r.renamed
    );
    Ok(())
}

/// What a merge wrote: "N train shapes (S scans), N test shapes (S scans); L files
/// linked, C copied".
fn merged(m: &Manifest, linked: usize, copied: usize) -> String {
    format!(
        "{} train shapes ({} scans), {} test shapes ({} scans); {linked} files linked, \
         {copied} copied",
        m.splits.train.len(),
        m.scan_count(Split::Train),
        m.splits.test.len(),
        m.scan_count(Split::Test),
    )
}

/// The flags of `synthetic-dataset`.
#[derive(clap::Args)]
pub struct SyntheticArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Training shapes per class.
    #[arg(long, default_value_t = 20)]
    pub train_per_class: usize,
    /// Test shapes per class.
    #[arg(long, default_value_t = 5)]
    pub test_per_class: usize,
    /// Partial scans per shape.
    #[arg(long, default_value_t = 2)]
    pub scans: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Runs `synthetic-dataset`.
pub fn run_synthetic(a: &SyntheticArgs) -> Result<()> {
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
    Ok(())
}
