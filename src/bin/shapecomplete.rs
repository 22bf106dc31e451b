//! The `shapecomplete` command line: a thin layer over the library.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use shapecomplete::conventions::{CLASSES, LEVELS};
use shapecomplete::{database, geometry, grid, mesh, model, preview, scan, shapes};

/// shapecomplete: complete partial 3D scans into meshes.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write procedural meshes (OBJ) of one class or of all classes, laid out as a mesh
    /// library: OUT/<class>/<class>_<seed>.obj.
    Shapes {
        /// A class name (chair, table, sofa, lamp, airplane, car, cabinet, boat) or `all`.
        #[arg(long)]
        class: String,
        /// Meshes per class.
        #[arg(long, default_value_t = 8)]
        count: u64,
        /// Seed of the first mesh; mesh i uses seed + i.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Virtually scan a mesh with a depth camera and write the fused partial TSDF (.sdf)
    /// and, with --target, the exact distance field (.df) of the same object frame.
    Scan {
        /// Mesh file (OBJ, PLY, OFF, STL); it is fitted into the object frame.
        mesh: PathBuf,
        /// Number of depth views along the camera trajectory.
        #[arg(long, default_value_t = 3)]
        views: usize,
        /// Seed of the trajectory (and of the noise, if enabled).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output partial scan (.sdf).
        #[arg(long)]
        out: PathBuf,
        /// Also write the exact truncated distance field (.df) here.
        #[arg(long)]
        target: Option<PathBuf>,
        /// Grid resolution: 32, 64 or 128.
        #[arg(long, default_value_t = 32)]
        resolution: usize,
        /// Simulate Kinect-like sensor noise (depth-dependent Gaussian, quantisation,
        /// edge dropouts).
        #[arg(long)]
        noise: bool,
    },
    /// Render a contact sheet (PNG) of meshes, partial scans (.sdf) and distance fields
    /// (.df), so a person can look at them.
    Preview {
        /// Input files: meshes (obj, ply, off, stl), .sdf or .df grids.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
        /// Tile size in pixels.
        #[arg(long, default_value_t = 256)]
        tile: u32,
        /// Columns of the sheet (default: 8, or fewer for few inputs).
        #[arg(long)]
        columns: Option<usize>,
    },
    /// Build the shape database: exact DF pyramids (32³, 64³, 128³) and classifier
    /// embeddings of procedural shapes (seeds disjoint from every train/test split) or of
    /// a mesh library, written to OUT/database.bin + OUT/database.json.
    BuildDb {
        /// Output folder (an existing database there is replaced).
        #[arg(long)]
        out: PathBuf,
        /// Shapes per class.
        #[arg(long, default_value_t = database::DEFAULT_PER_CLASS)]
        per_class: usize,
        /// Build seed.
        #[arg(long, default_value_t = database::DEFAULT_SEED)]
        seed: u64,
        /// Use the meshes of this library (<class>/<model>.{obj,ply,off,stl}) instead of
        /// the procedural generator.
        #[arg(long)]
        mesh_library: Option<PathBuf>,
        /// Only these classes (comma separated; default: all).
        #[arg(long, value_delimiter = ',')]
        classes: Option<Vec<String>>,
        /// Folder with classifier.onnx (its embeddings index the database).
        #[arg(long, default_value = "models")]
        models: PathBuf,
    },
    /// Serve completions over HTTP and gRPC on one port (see docs/openapi.yaml and
    /// proto/shapecomplete/v1/shapecomplete.proto).
    Serve(shapecomplete::server::ServeArgs),
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Shapes {
            class,
            count,
            seed,
            out,
        } => cmd_shapes(&class, count, seed, &out),
        Command::Scan {
            mesh,
            views,
            seed,
            out,
            target,
            resolution,
            noise,
        } => cmd_scan(
            &mesh,
            views,
            seed,
            &out,
            target.as_deref(),
            resolution,
            noise,
        ),
        Command::Preview {
            inputs,
            out,
            tile,
            columns,
        } => {
            let opts = preview::PreviewOptions {
                tile_size: tile,
                columns,
                ..Default::default()
            };
            preview::preview_files_with(&inputs, &out, &opts, &|p: &Path| {
                Ok(mesh::io::load_mesh(p)?)
            })?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        Command::BuildDb {
            out,
            per_class,
            seed,
            mesh_library,
            classes,
            models,
        } => cmd_build_db(
            &database::BuildSpec {
                out,
                per_class,
                seed,
                mesh_library,
                classes,
            },
            &models,
        ),
        Command::Serve(args) => shapecomplete::server::run(args.into_config()?),
    }
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta_precise}}]"
        ))
        .expect("valid template"),
    );
    pb
}

fn cmd_shapes(class: &str, count: u64, seed: u64, out: &Path) -> Result<()> {
    let classes: Vec<&str> = if class == "all" {
        CLASSES.to_vec()
    } else if CLASSES.contains(&class) {
        vec![class]
    } else {
        bail!(
            "unknown class {class:?}: expected one of {} or `all`",
            CLASSES.join(", ")
        );
    };
    let jobs: Vec<(&str, u64)> = classes
        .iter()
        .flat_map(|c| (0..count).map(move |i| (*c, seed + i)))
        .collect();
    let pb = progress(jobs.len() as u64, "shapes");
    jobs.par_iter().try_for_each(|&(c, s)| -> Result<()> {
        let m = shapes::generate(c, s)?;
        let dir = out.join(c);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!("{c}_{s:06}.obj"));
        mesh::io::write_obj(&path, &m)?;
        pb.inc(1);
        Ok(())
    })?;
    pb.finish();
    eprintln!("wrote {} meshes under {}", jobs.len(), out.display());
    Ok(())
}

fn cmd_scan(
    mesh_path: &Path,
    views: usize,
    seed: u64,
    out: &Path,
    target: Option<&Path>,
    resolution: usize,
    noise: bool,
) -> Result<()> {
    if !LEVELS.contains(&resolution) {
        bail!("--resolution must be one of {LEVELS:?}, got {resolution}");
    }
    if views == 0 {
        bail!("--views must be at least 1");
    }
    let mut m = mesh::io::load_mesh(mesh_path)?;
    m.normalize_to_object_frame().with_context(|| {
        format!(
            "{}: cannot fit the mesh into the object frame",
            mesh_path.display()
        )
    })?;
    let opts = scan::ScanOptions {
        views,
        seed,
        resolution,
        noise: noise.then(scan::NoiseModel::default),
        ..Default::default()
    };
    let s = scan::virtual_scan(&m, &opts)?;
    grid::io::write_grid(out, &s.sdf)?;
    let known = s
        .sdf
        .data()
        .iter()
        .filter(|&&v| shapecomplete::conventions::is_known(v))
        .count();
    eprintln!(
        "wrote {} ({resolution}³, {views} views, {:.0}% of the surface observed, {:.0}% of voxels known)",
        out.display(),
        100.0 * s.observed_fraction,
        100.0 * known as f32 / s.sdf.len() as f32
    );
    if let Some(t) = target {
        let df = geometry::exact_df(&m, resolution)?;
        grid::io::write_grid(t, &df)?;
        eprintln!("wrote {}", t.display());
    }
    Ok(())
}

fn cmd_build_db(spec: &database::BuildSpec, models: &Path) -> Result<()> {
    let classifier_path = models.join("classifier.onnx");
    let classifier = model::ClassifierModel::load(&classifier_path)
        .with_context(|| format!("loading the classifier {}", classifier_path.display()))?;
    let fingerprint = database::fingerprint_file(&classifier_path)
        .with_context(|| format!("reading {}", classifier_path.display()))?;
    let planned = database::planned_shapes(spec)?;
    let pb = progress(planned as u64, "build-db");
    let start = std::time::Instant::now();
    let report = database::build(spec, &classifier, fingerprint, &|| pb.inc(1))?;
    pb.finish();
    let info = &report.info;
    for s in &info.skipped {
        eprintln!("skipped {s}");
    }
    eprintln!(
        "wrote {} shapes of {} classes ({} skipped) to {}: {:.1} MiB ({:.0} KiB per shape), {:.1} s",
        info.shapes.len(),
        info.classes.len(),
        info.skipped.len(),
        spec.out.display(),
        info.file_len as f64 / (1 << 20) as f64,
        info.file_len as f64 / 1024.0 / info.shapes.len() as f64,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
