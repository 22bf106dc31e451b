//! The `shapecomplete` command line: a thin layer over the library.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use shapecomplete::capture::disk::{self, DiskOptions, Layout};
use shapecomplete::capture::{EmptyMode, FloorMode, UpAxis, WorldBox, mesh_to_client_world};
use shapecomplete::conventions::{CLASSES, LEVELS};
use shapecomplete::mesh::MeshFormat;
use shapecomplete::pipeline::{Completer, CompleterConfig, CompletionOptions, PartialScan};
use shapecomplete::scan::Intrinsics;
use shapecomplete::{database, eval, geometry, grid, mesh, model, preview, scan, shapes};

/// shapecomplete: complete partial 3D scans into meshes.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Complete a partial scan (.sdf, 32³) into a mesh: classifier → 3D-EPN → retrieval of
    /// the nearest database shapes → synthesis to 64³/128³ → marching cubes.
    Complete {
        /// The partial scan (.sdf: 3 little-endian u64 dims, then f32, x fastest, -inf unknown).
        #[arg(required_unless_present = "frames", conflicts_with = "frames")]
        input: Option<PathBuf>,
        #[command(flatten)]
        capture: CaptureArgs,
        /// Output mesh file.
        #[arg(long)]
        out: PathBuf,
        /// Mesh format: ply, obj or glb (default: from the extension of --out, else ply).
        #[arg(long)]
        format: Option<String>,
        /// Resolution of the result: 32 (3D-EPN only), 64 or 128.
        #[arg(long, default_value_t = 128)]
        resolution: usize,
        /// Neighbours to retrieve from the database.
        #[arg(long, default_value_t = 3)]
        k: usize,
        /// Isosurface level of the written mesh, in voxels of the result (default: the
        /// pipeline's, conventions::mesh_iso_level: 1 at 32³, 1.5 at 64³, 2 at 128³).
        #[arg(long)]
        iso: Option<f32>,
        /// A floor in the scan: `remove` (found and removed as the service does: in the
        /// grid for a .sdf, from the readings before fusion for --frames) or `keep`.
        #[arg(long, default_value = "remove", value_parser = parse_floor_mode)]
        floor: FloorMode,
        /// Also write every stage here: input.ply, coarse.ply, neighbours.json and their
        /// meshes, final.df, final.ply and a contact sheet preview.png.
        #[arg(long)]
        stages: Option<PathBuf>,
        /// Simplify the mesh to at most this many triangles (12..=2000000; a 128³
        /// completion has ~75k), unless the error bound stops it first.
        #[arg(long)]
        max_triangles: Option<usize>,
        /// The simplification's error bound, relative to the mesh's extent, in (0, 1]
        /// (default 0.01, about one 128³ voxel).
        #[arg(long, requires = "max_triangles")]
        max_simplify_error: Option<f32>,
        #[command(flatten)]
        heading: HeadingArgs,
        /// Directory with classifier.onnx and epn.onnx.
        #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
        models: PathBuf,
        /// Shape database directory (built with `build-db`; built here when missing).
        #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
        database: PathBuf,
    },
    /// Evaluate the pipeline on a dataset's test split (the paper's Tables 1 and 2):
    /// ℓ1 at 32³ and 128³ of input-only, synth-only, epn-unet-class and final, per class;
    /// classification and retrieval accuracy; median time per stage.
    Eval {
        /// Dataset directory (from `shapecomplete-train dataset`; test shapes need their
        /// 128³ targets).
        #[arg(long)]
        dataset: PathBuf,
        /// Write the report as JSON here.
        #[arg(long)]
        json: PathBuf,
        /// Also write it as Markdown here.
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Evaluate at most this many test scans (round-robin over the classes).
        #[arg(long)]
        limit: Option<usize>,
        /// Neighbours to retrieve.
        #[arg(long, default_value_t = 3)]
        k: usize,
        /// A floor in the scans: `remove` (found and removed as the service does for a
        /// TSDF request) or `keep`.
        #[arg(long, default_value = "remove")]
        floor: FloorMode,
        #[command(flatten)]
        heading: HeadingArgs,
        /// Directory with classifier.onnx and epn.onnx.
        #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
        models: PathBuf,
        /// Shape database directory (built when missing).
        #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
        database: PathBuf,
        /// Synthesis options as JSON (fields of `SynthesisOptions`; missing ones keep
        /// their defaults), e.g. `{"max_departure": 1.5}`: for tuning on a validation split.
        #[arg(long)]
        synthesis: Option<String>,
        /// Classes the neighbours may come from: `any`, `predicted` or `mass:P` (the most
        /// probable classes holding a share P of the probability). Default: the service's.
        #[arg(long)]
        class_filter: Option<shapecomplete::pipeline::ClassFilter>,
        /// Triangle budgets (comma-separated, e.g. 5000,20000): one more row `final@N`
        /// each, the final mesh simplified as the service's `max_triangles` does.
        #[arg(long, value_delimiter = ',')]
        max_triangles: Vec<usize>,
        /// The simplification's error bound for those rows (default: the service's).
        #[arg(long, requires = "max_triangles")]
        max_simplify_error: Option<f32>,
    },
    /// Speed benchmark: complete the bundled sample scans round-robin and print the
    /// median (p10, p90) time of every stage and of the whole completion.
    Bench {
        /// Measured completions.
        #[arg(long, default_value_t = 30)]
        runs: usize,
        /// Unmeasured completions first.
        #[arg(long, default_value_t = 3)]
        warmup: usize,
        /// Resolution of the result: 32, 64 or 128.
        #[arg(long, default_value_t = 128)]
        resolution: usize,
        /// Neighbours to retrieve.
        #[arg(long, default_value_t = 3)]
        k: usize,
        /// Complete from this many depth frames (640×480) of each sample on a floor,
        /// timing the capture stage too (0: the sample TSDFs).
        #[arg(long, default_value_t = 0)]
        frames: usize,
        /// Also time the simplification of each completion's mesh to these triangle
        /// budgets (comma-separated, e.g. 5000,20000), as `max_triangles` does.
        #[arg(long, value_delimiter = ',')]
        simplify: Vec<usize>,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Time the classify stage with its test-time augmentation (`serve --class-tta`).
        #[arg(long)]
        class_tta: bool,
        /// Directory with classifier.onnx and epn.onnx.
        #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
        models: PathBuf,
        /// Shape database directory (built when missing).
        #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
        database: PathBuf,
    },
    /// Write procedural meshes (OBJ) of one class or of all classes, laid out as a mesh
    /// library: OUT/<class>/<class>_<seed>.obj; with --subtypes one mesh of every
    /// sub-type: OUT/<class>/<subtype>.obj. --list prints the sub-types per class.
    Shapes {
        /// A class name (chair, table, sofa, lamp, airplane, car, cabinet, boat) or `all`.
        #[arg(long, required_unless_present = "list")]
        class: Option<String>,
        /// Meshes per class (default 8), or with --subtypes per sub-type (default 1).
        #[arg(long)]
        count: Option<u64>,
        /// Seed of the first mesh; mesh i uses seed + i.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory.
        #[arg(long, required_unless_present = "list")]
        out: Option<PathBuf>,
        /// One mesh per sub-type of each class instead of the class's random mix.
        #[arg(long)]
        subtypes: bool,
        /// Print each class's sub-types with their frequencies in the mix, and exit.
        #[arg(long)]
        list: bool,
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
        /// Also write the rendered depth frames here as an Open3D / Redwood capture
        /// (intrinsic.json, trajectory.log, depth/*.png in millimetres), which
        /// `complete --frames` reads.
        #[arg(long, value_name = "DIR")]
        frames_out: Option<PathBuf>,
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
    /// Import Sweet Home 3D catalogs (the default catalog of Debian's sweethome3d and the
    /// BlendSwap-CC-0 pack of sweethome3d-furniture) into a <class>/<model>.obj mesh
    /// library with a fixed database / validation / test split (split.json); the same
    /// command as `shapecomplete-train import-catalog` (built with feature `catalog`).
    #[cfg(feature = "catalog")]
    ImportCatalog(shapecomplete::sources::catalog::ImportArgs),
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
        /// the procedural generator (with --with-procedural: besides it). Your own
        /// library: one folder per class of meshes, fronts towards +z, y up (see
        /// `shapecomplete-train import-catalog`); a library with a split.json gives its
        /// database part only.
        #[arg(long)]
        mesh_library: Option<PathBuf>,
        /// With --mesh-library: also --per-class procedural shapes of every class (the
        /// default database's mix: procedural shapes plus the real library's database
        /// part).
        #[arg(long, requires = "mesh_library")]
        with_procedural: bool,
        /// Only these classes (comma separated; default: all).
        #[arg(long, value_delimiter = ',')]
        classes: Option<Vec<String>>,
        /// Leave out the library models of this dataset's test split (so that
        /// `eval` on it never retrieves the shape it completes; `eval` refuses a
        /// database holding test models).
        #[arg(long)]
        exclude_test_of: Option<PathBuf>,
        /// Folder with classifier.onnx (its embeddings index the database).
        #[arg(long, default_value = "models")]
        models: PathBuf,
        /// Build only shard I of N (0-based, e.g. 0/3; I = JOB_COMPLETION_INDEX of an
        /// Indexed Job): every N-th planned shape from the I-th, into OUT as a shard
        /// (its slice + shard.json). Join all N with `merge-db`.
        #[arg(long, value_name = "I/N")]
        shard: Option<shapecomplete::shard::Shard>,
    },
    /// Merge the N shard folders of a sharded `build-db --shard I/N` (all of them, any
    /// order) into one database: checks they are complete (every shard once, the same
    /// parameters and models) and writes the same bytes a single `build-db` with the
    /// same arguments writes.
    MergeDb {
        /// Output database folder (an existing database there is replaced).
        #[arg(long)]
        out: PathBuf,
        /// The shard folders.
        #[arg(required = true, value_name = "SHARD_DIR")]
        shards: Vec<PathBuf>,
    },
    /// Serve completions over HTTP and gRPC on one port (see docs/openapi.yaml and
    /// proto/shapecomplete/v1/shapecomplete.proto).
    Serve(shapecomplete::server::ServeArgs),
    /// Make a new API key for a client: prints the key (give it to the client; it is
    /// shown only this once) and the line for the `serve --api-keys` file (the key's
    /// SHA-256 and the name). Append the line and send the server SIGHUP.
    Keygen {
        /// The client's name (letters, digits, '.', '_', '-'; at most 64): it names the
        /// client in the logs and in the rate-limit metrics.
        name: String,
    },
    /// Health probe of a running server (the image's HEALTHCHECK): GET /v2/health/ready
    /// on its --listen address, over TLS when --tls-cert is set; prints the status and
    /// exits 0 only for 200 (ready), 1 otherwise.
    Probe {
        /// The server's listen address (an unspecified one such as 0.0.0.0 is probed on
        /// loopback).
        #[arg(long, env = "SHAPECOMPLETE_LISTEN", default_value = "127.0.0.1:8080")]
        listen: std::net::SocketAddr,
        /// The server's certificate file: speak TLS and accept only the first
        /// certificate of this file (no name or CA check).
        #[arg(long, env = "SHAPECOMPLETE_TLS_CERT", value_name = "PEM")]
        tls_cert: Option<PathBuf>,
        /// The path to GET.
        #[arg(long, default_value = "/v2/health/ready")]
        path: String,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 2.0)]
        timeout_secs: f64,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    // Diagnostics of the offline commands (e.g. `RUST_LOG=shapecomplete::synthesis=debug
    // shapecomplete bench` for the synthesis phases) go to stderr; `serve` installs its
    // own subscriber.
    if std::env::var_os("RUST_LOG").is_some() && !matches!(cli.command, Command::Serve(_)) {
        let _ = tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
            .with_writer(std::io::stderr)
            .try_init();
    }
    match cli.command {
        Command::Shapes {
            class,
            count,
            seed,
            out,
            subtypes,
            list,
        } => match (list, class, out) {
            (true, class, _) => cmd_shapes_list(class.as_deref().unwrap_or("all")),
            (false, Some(class), Some(out)) => cmd_shapes(&class, count, seed, &out, subtypes),
            _ => bail!("shapes needs --class and --out (or --list)"),
        },
        Command::Scan {
            mesh,
            views,
            seed,
            out,
            target,
            resolution,
            noise,
            frames_out,
        } => cmd_scan(
            &mesh,
            views,
            seed,
            &out,
            target.as_deref(),
            resolution,
            noise,
            frames_out.as_deref(),
        ),
        Command::Complete {
            input,
            capture,
            out,
            format,
            resolution,
            k,
            iso,
            floor,
            stages,
            max_triangles,
            max_simplify_error,
            heading,
            models,
            database,
        } => cmd_complete(
            match &input {
                Some(p) => ScanSource::Sdf(p),
                None => ScanSource::Frames(&capture),
            },
            &out,
            format.as_deref(),
            CompletionOptions {
                resolution,
                k,
                include_coarse: stages.is_some(),
                include_neighbours: stages.is_some(),
                include_input: stages.is_some(),
                max_triangles,
                max_simplify_error,
            },
            iso,
            floor,
            stages.as_deref(),
            &heading,
            &models,
            &database,
        ),
        Command::Eval {
            dataset,
            json,
            markdown,
            limit,
            k,
            floor,
            heading,
            models,
            database,
            synthesis,
            class_filter,
            max_triangles,
            max_simplify_error,
        } => {
            let mut completer = heading.apply(open_completer(&models, &database)?)?;
            if let Some(json) = synthesis {
                let opts: shapecomplete::synthesis::SynthesisOptions =
                    serde_json::from_str(&json).context("--synthesis: not valid options")?;
                completer = completer.with_synthesis_options(opts)?;
            }
            if let Some(f) = class_filter {
                completer = completer.with_class_filter(f);
            }
            let spec = eval::EvalSpec {
                dataset,
                limit,
                k,
                max_triangles,
                max_simplify_error,
                floor,
            };
            let pb = progress(eval::planned_scans(&spec)? as u64, "eval");
            let report = eval::evaluate(&completer, &spec, &|| pb.inc(1))?;
            pb.finish();
            eval::write_report(&report, &json, markdown.as_deref())?;
            println!("{}", report.to_markdown());
            eprintln!("wrote {}", json.display());
            Ok(())
        }
        Command::Bench {
            runs,
            warmup,
            resolution,
            k,
            frames,
            simplify,
            json,
            class_tta,
            models,
            database,
        } => {
            let spec = shapecomplete::bench::BenchSpec {
                runs,
                warmup,
                resolution,
                k,
                frames,
                simplify,
            };
            if runs == 0 {
                bail!("--runs must be at least 1");
            }
            let completer = open_completer(&models, &database)?.with_class_tta(class_tta);
            let pb = progress((runs + warmup) as u64, "bench");
            let report = shapecomplete::bench::run(&completer, &spec, &|| pb.inc(1))?;
            pb.finish();
            println!("{}", report.to_markdown());
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                eprintln!("wrote {}", path.display());
            }
            Ok(())
        }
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
            with_procedural,
            classes,
            exclude_test_of,
            models,
            shard,
        } => cmd_build_db(
            &database::BuildSpec {
                out,
                per_class,
                seed,
                mesh_library,
                classes,
                exclude: match &exclude_test_of {
                    Some(d) => database::test_models_of(d)?,
                    None => Vec::new(),
                },
                with_procedural,
            },
            &models,
            shard,
        ),
        Command::MergeDb { out, shards } => {
            let start = std::time::Instant::now();
            let r = database::merge_shards(&out, &shards)?;
            let info = &r.info;
            eprintln!(
                "merged {} shards: {} shapes of {} classes ({} skipped) to {}: {:.1} MiB, {:.1} s",
                r.shards,
                info.shapes.len(),
                info.classes.len(),
                info.skipped.len(),
                out.display(),
                info.file_len as f64 / (1 << 20) as f64,
                start.elapsed().as_secs_f64()
            );
            Ok(())
        }
        Command::Serve(args) => shapecomplete::server::run(args.into_config()?),
        #[cfg(feature = "catalog")]
        Command::ImportCatalog(a) => shapecomplete::sources::catalog::run_import(&a),
        Command::Keygen { name } => keygen(&name),
        Command::Probe {
            listen,
            tls_cert,
            path,
            timeout_secs,
        } => probe(listen, tls_cert, path, timeout_secs),
    }
}

fn probe(
    listen: std::net::SocketAddr,
    tls_cert: Option<PathBuf>,
    path: String,
    timeout_secs: f64,
) -> Result<()> {
    use shapecomplete::server::probe;
    if !(timeout_secs.is_finite() && timeout_secs > 0.0 && timeout_secs <= 3600.0) {
        bail!("--timeout-secs {timeout_secs}: must be above 0 and at most 3600");
    }
    let p = probe::Probe {
        addr: listen,
        path,
        tls_cert,
        timeout: std::time::Duration::from_secs_f64(timeout_secs),
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the probe's runtime")?;
    let code = rt.block_on(probe::run(&p))?;
    println!("{} {}: {code}", probe::target(p.addr), p.path);
    if code != 200 {
        std::process::exit(1);
    }
    Ok(())
}

fn keygen(name: &str) -> Result<()> {
    use shapecomplete::server::auth;
    if let Err(e) = auth::check_name(name) {
        bail!("{e}");
    }
    let key =
        auth::generate_key().map_err(|e| anyhow::anyhow!("the OS random source failed: {e}"))?;
    println!("key: {key}");
    println!("line: {}", auth::key_file_line(&key, name));
    Ok(())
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

/// The classes named by a `--class` value (a class or `all`).
fn classes_arg(class: &str) -> Result<Vec<&'static str>> {
    if class == "all" {
        Ok(CLASSES.to_vec())
    } else if let Some(c) = CLASSES.iter().copied().find(|c| *c == class) {
        Ok(vec![c])
    } else {
        bail!(
            "unknown class {class:?}: expected one of {} or `all`",
            CLASSES.join(", ")
        );
    }
}

fn cmd_shapes_list(class: &str) -> Result<()> {
    for c in classes_arg(class)? {
        let names = shapes::subtypes(c)?;
        let freq = shapes::subtype_frequencies(c)?;
        let items: Vec<String> = names
            .iter()
            .zip(&freq)
            .map(|(n, f)| format!("{n} {:.1}%", 100.0 * f))
            .collect();
        println!("{c} ({} sub-types): {}", names.len(), items.join(", "));
    }
    Ok(())
}

fn cmd_shapes(
    class: &str,
    count: Option<u64>,
    seed: u64,
    out: &Path,
    subtypes: bool,
) -> Result<()> {
    let classes = classes_arg(class)?;
    // (class, sub-type or none, seed)
    let mut jobs: Vec<(&str, Option<&str>, u64)> = Vec::new();
    for &c in &classes {
        if subtypes {
            for &st in shapes::subtypes(c)? {
                for i in 0..count.unwrap_or(1) {
                    jobs.push((c, Some(st), seed + i));
                }
            }
        } else {
            for i in 0..count.unwrap_or(8) {
                jobs.push((c, None, seed + i));
            }
        }
    }
    let single = count.unwrap_or(1) == 1;
    let pb = progress(jobs.len() as u64, "shapes");
    let start = std::time::Instant::now();
    jobs.par_iter().try_for_each(|&(c, st, s)| -> Result<()> {
        let (m, name) = match st {
            Some(st) if single => (shapes::generate_subtype(c, st, s)?, format!("{st}.obj")),
            Some(st) => (
                shapes::generate_subtype(c, st, s)?,
                format!("{st}_{s:06}.obj"),
            ),
            None => (shapes::generate(c, s)?, format!("{c}_{s:06}.obj")),
        };
        let dir = out.join(c);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        mesh::io::write_obj(dir.join(name), &m)?;
        pb.inc(1);
        Ok(())
    })?;
    pb.finish();
    eprintln!(
        "wrote {} meshes under {} in {:.2} s",
        jobs.len(),
        out.display(),
        start.elapsed().as_secs_f64()
    );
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
    frames_out: Option<&Path>,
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
    if let Some(dir) = frames_out {
        let first = &s.frames[0];
        if s.frames
            .iter()
            .any(|f| f.intrinsics != first.intrinsics || f.depth.depth_scale != 1000.0)
        {
            bail!("--frames-out writes one camera in millimetres; this scan's frames differ");
        }
        let frames: Vec<_> = s
            .frames
            .iter()
            .map(|f| (f.depth.depth.clone(), f.pose))
            .collect();
        disk::write_redwood(dir, &first.intrinsics, &frames)?;
        eprintln!(
            "wrote {} frames to {} (Open3D / Redwood layout; the object's box is origin {:?} size {:?})",
            frames.len(),
            dir.display(),
            s.world_box.0,
            s.world_box.1
        );
    }
    if let Some(t) = target {
        let df = geometry::exact_df(&m, resolution)?;
        grid::io::write_grid(t, &df)?;
        eprintln!("wrote {}", t.display());
    }
    Ok(())
}

fn cmd_build_db(
    spec: &database::BuildSpec,
    models: &Path,
    shard: Option<shapecomplete::shard::Shard>,
) -> Result<()> {
    let classifier_path = models.join("classifier.onnx");
    let classifier = model::ClassifierModel::load(&classifier_path)
        .with_context(|| format!("loading the classifier {}", classifier_path.display()))?;
    let fingerprint = database::fingerprint_file(&classifier_path)
        .with_context(|| format!("reading {}", classifier_path.display()))?;
    let planned = database::planned_shapes(spec)?;
    let start = std::time::Instant::now();
    if let Some(shard) = shard {
        let pb = progress(shard.share(planned) as u64, "build-db");
        let r = database::build_shard(spec, shard, &classifier, fingerprint, &|| pb.inc(1))?;
        pb.finish();
        eprintln!(
            "wrote shard {shard} to {}: {} of the {planned} planned shapes ({} skipped), {:.1} s; \
             merge all {} shards with `shapecomplete merge-db --out DIR SHARD_DIR...`",
            spec.out.display(),
            r.shard.jobs.len(),
            r.shard.failed.len(),
            start.elapsed().as_secs_f64(),
            shard.count
        );
        return Ok(());
    }
    let pb = progress(planned as u64, "build-db");
    let report = database::build(spec, &classifier, fingerprint, &|| pb.inc(1))?;
    pb.finish();
    let info = &report.info;
    for s in &info.skipped {
        eprintln!("skipped {s}");
    }
    if !spec.exclude.is_empty() {
        eprintln!(
            "left out {} library models named by --exclude-test-of ({} listed)",
            report.excluded,
            spec.exclude.len()
        );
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

/// Opens the completer, building the default database first when `database` has none.
/// The heading stage's options (`shapecomplete::heading`), and the classify stage's.
#[derive(clap::Args, Debug)]
struct HeadingArgs {
    /// Heading stage: `estimate` (search the yaw, complete in the canonical frame, turn
    /// the answer back) or `canonical` (the scan is at the canonical heading). Default:
    /// the pipeline's.
    #[arg(long)]
    heading: Option<String>,
    /// Yaw bins of the heading search.
    #[arg(long)]
    heading_bins: Option<usize>,
    /// Refinement steps of the heading search.
    #[arg(long)]
    heading_refine: Option<usize>,
    /// Best bins re-ranked by the EPN's agreement with the observation (0: classifier only).
    #[arg(long)]
    heading_epn_top: Option<usize>,
    /// Estimate the box scale of the turned object (true/false).
    #[arg(long)]
    heading_scale: Option<bool>,
    /// Average the classifier over the scan and its six 1-voxel shifts (test-time
    /// augmentation; 7 classifier runs).
    #[arg(long)]
    class_tta: bool,
}

impl HeadingArgs {
    fn apply(&self, completer: Completer) -> Result<Completer> {
        use shapecomplete::heading::HeadingMode;
        let (mode, search) = completer.heading();
        let mut search = *search;
        let mode = match &self.heading {
            None => mode,
            Some(s) => HeadingMode::parse(s).ok_or_else(|| {
                anyhow::anyhow!("--heading: use canonical or estimate, got {s:?}")
            })?,
        };
        search.bins = self.heading_bins.unwrap_or(search.bins);
        search.refine = self.heading_refine.unwrap_or(search.refine);
        search.epn_top = self.heading_epn_top.unwrap_or(search.epn_top);
        search.scale = self.heading_scale.unwrap_or(search.scale);
        Ok(completer
            .with_heading(mode, search)?
            .with_class_tta(self.class_tta))
    }
}

fn open_completer(models: &Path, database: &Path) -> Result<Completer> {
    let classifier = models.join(shapecomplete::pipeline::CLASSIFIER_FILE);
    let dir_has_db = database.join(database::MANIFEST_FILE).exists();
    if !dir_has_db {
        eprintln!(
            "no shape database in {}: building the default one ({} shapes per class)",
            database.display(),
            database::DEFAULT_PER_CLASS
        );
        let spec = database::BuildSpec::default_in(database);
        let pb = progress(database::planned_shapes(&spec)? as u64, "database");
        database::ensure_default(database, &classifier, None, &|| pb.inc(1))?;
        pb.finish();
    }
    Ok(Completer::open(&CompleterConfig {
        models_dir: models.to_path_buf(),
        database_dir: database.to_path_buf(),
    })?)
}

#[allow(clippy::too_many_arguments)]
/// The depth-frame capture of `complete --frames`.
#[derive(clap::Args, Debug, Clone)]
struct CaptureArgs {
    /// Complete a capture folder instead of a .sdf: an Open3D / Redwood capture
    /// (intrinsic.json, trajectory.log, depth/*.png) or a TUM RGB-D one (depth.txt,
    /// groundtruth.txt, depth/*.png), fused by the service's capture stage.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// The capture's layout: redwood (open3d) or tum [default: from its files].
    #[arg(long, requires = "frames", value_parser = Layout::parse)]
    layout: Option<Layout>,
    /// Camera intrinsics fx,fy,cx,cy (pixels; the image size is the depth PNGs'),
    /// overriding the capture's [TUM without intrinsic.json: 525,525,319.5,239.5].
    #[arg(long, requires = "frames", value_name = "FX,FY,CX,CY")]
    intrinsics: Option<String>,
    /// Raw depth units per metre [default: 1000 for redwood, 5000 for tum].
    #[arg(long, requires = "frames")]
    depth_scale: Option<f32>,
    /// Readings beyond this depth (metres) are ignored.
    #[arg(long, requires = "frames")]
    depth_max: Option<f32>,
    /// The world's up axis: +x, -x, +y, -y, +z or -z.
    #[arg(long, requires = "frames", default_value = "+y", value_parser = parse_up_axis)]
    up: UpAxis,
    /// The object's box in the capture's world, ox,oy,oz,sx,sy,sz (metres) [default:
    /// estimated from the points above the floor].
    #[arg(long = "box", requires = "frames", value_name = "OX,OY,OZ,SX,SY,SZ")]
    world_box: Option<String>,
    /// Pixels without a reading: unknown (default) or free (seen through to the far
    /// background).
    #[arg(long, requires = "frames", default_value = "unknown", value_parser = parse_empty)]
    empty_pixels: EmptyMode,
    /// Fuse at most this many frames, evenly spaced over the capture.
    #[arg(long, requires = "frames", default_value_t = 64)]
    max_frames: usize,
    /// TUM: the largest time between a depth image and its pose (seconds).
    #[arg(long, requires = "frames", default_value_t = 0.02)]
    max_time_difference: f64,
}

fn parse_up_axis(s: &str) -> Result<UpAxis, String> {
    let v = match s {
        "+x" | "x" => [1.0, 0.0, 0.0],
        "-x" => [-1.0, 0.0, 0.0],
        "+y" | "y" => [0.0, 1.0, 0.0],
        "-y" => [0.0, -1.0, 0.0],
        "+z" | "z" => [0.0, 0.0, 1.0],
        "-z" => [0.0, 0.0, -1.0],
        _ => {
            return Err(format!(
                "unknown up axis {s:?}: use +x, -x, +y, -y, +z or -z"
            ));
        }
    };
    UpAxis::from_vector(v)
}

fn parse_floor_mode(s: &str) -> Result<FloorMode, String> {
    match s {
        "remove" => Ok(FloorMode::Remove),
        "keep" => Ok(FloorMode::Keep),
        _ => Err(format!("unknown floor policy {s:?}: use remove or keep")),
    }
}

fn parse_empty(s: &str) -> Result<EmptyMode, String> {
    match s {
        "unknown" => Ok(EmptyMode::Unknown),
        "free" => Ok(EmptyMode::Free),
        _ => Err(format!(
            "unknown empty-pixel policy {s:?}: use unknown or free"
        )),
    }
}

fn floats<const N: usize>(s: &str, flag: &str) -> Result<[f32; N]> {
    let v: Vec<f32> = s
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{flag} must be {N} comma-separated numbers, got {s:?}"))?;
    v.try_into().map_err(|v: Vec<f32>| {
        anyhow::anyhow!(
            "{flag} must be {N} comma-separated numbers, got {}",
            v.len()
        )
    })
}

/// Where `complete` gets its scan.
enum ScanSource<'a> {
    Sdf(&'a Path),
    Frames(&'a CaptureArgs),
}

/// Reads a capture folder and runs the capture stage on it (the service's fusion and
/// checks), with a progress bar over the frames.
fn scan_from_capture(a: &CaptureArgs, floor: FloorMode) -> Result<(PartialScan, UpAxis)> {
    let dir = a.frames.as_deref().expect("--frames is set");
    let intrinsics_override = a
        .intrinsics
        .as_deref()
        .map(|s| floats::<4>(s, "--intrinsics"))
        .transpose()?;
    let mut opts = DiskOptions {
        layout: a.layout,
        depth_scale: a.depth_scale,
        max_time_difference: a.max_time_difference,
        max_frames: Some(a.max_frames.max(1)),
        ..Default::default()
    };
    if let Some([fx, fy, cx, cy]) = intrinsics_override {
        // The size comes from the images: read the first one's header.
        let probe = disk::open(dir, &opts)?;
        let first = &probe.frames[0].depth_path;
        let f = std::fs::File::open(first).with_context(|| first.display().to_string())?;
        let info = png::Decoder::new(std::io::BufReader::new(f))
            .read_info()
            .with_context(|| format!("{}: not a valid PNG", first.display()))?
            .info()
            .clone();
        opts.intrinsics = Some(Intrinsics {
            width: info.width as usize,
            height: info.height as usize,
            fx,
            fy,
            cx,
            cy,
        });
    }
    let c = disk::open(dir, &opts)?;
    let mut spec = c.spec.clone();
    spec.up = a.up;
    spec.floor = floor;
    spec.empty = a.empty_pixels;
    if let Some(m) = a.depth_max {
        spec.depth_max = m;
    }
    if let Some(b) = &a.world_box {
        let v = floats::<6>(b, "--box")?;
        spec.world_box = Some(WorldBox {
            origin: [v[0], v[1], v[2]],
            size: [v[3], v[4], v[5]],
        });
    }
    spec.validate()?;
    // All frames at once: without a box the stage estimates it from all of them
    // (--max-frames bounds the memory: 64 VGA frames are 39 MB).
    let pb = progress(c.frames.len() as u64, "reading");
    let frames = (0..c.frames.len())
        .map(|i| {
            pb.inc(1);
            c.load(i)
        })
        .collect::<Result<Vec<_>, _>>()?;
    pb.finish_and_clear();
    let done = shapecomplete::capture::capture(&spec, &frames, None)?;
    eprintln!(
        "{} capture {}: {} frames fused{}{}; {} voxels observed at 32³{}",
        c.layout.name(),
        dir.display(),
        done.frames,
        if c.unmatched > 0 {
            format!(
                " ({} depth images without a pose within {} s left out)",
                c.unmatched, a.max_time_difference
            )
        } else {
            String::new()
        },
        match &done.floor {
            Some(f) => format!(
                ", floor at {:.3} m removed ({} readings)",
                f.height, f.removed_points
            ),
            None => String::new(),
        },
        done.known_voxels,
        match &done.estimated_box {
            Some(b) => format!(", estimated box origin {:?} size {:?}", b.origin, b.size),
            None => String::new(),
        },
    );
    Ok((done.scan, done.up))
}

fn cmd_complete(
    input: ScanSource<'_>,
    out: &Path,
    format: Option<&str>,
    opts: CompletionOptions,
    iso: Option<f32>,
    floor: FloorMode,
    stages: Option<&Path>,
    heading: &HeadingArgs,
    models: &Path,
    database: &Path,
) -> Result<()> {
    if let Some(l) = iso
        && !(l > 0.0 && l < shapecomplete::conventions::TRUNCATION)
    {
        bail!("--iso must be in (0, 3) voxels, got {l}");
    }
    let format = match format {
        Some(f) => MeshFormat::from_name(f)
            .filter(|f| f.can_write())
            .with_context(|| format!("--format must be ply, obj or glb, got {f:?}"))?,
        None => MeshFormat::from_path(out)
            .filter(|f| f.can_write())
            .unwrap_or_default(),
    };
    let (scan, up) = match input {
        ScanSource::Sdf(path) => {
            let sdf = grid::io::read_grid(path)?;
            let scan =
                PartialScan::new(sdf, None).with_context(|| format!("{}", path.display()))?;
            let (scan, removal) = shapecomplete::capture::remove_scan_floor(scan, floor)?;
            if let Some(r) = &removal {
                eprintln!(
                    "floor at y = {:.2} (object frame) removed: {} voxels freed, {} made unknown",
                    r.floor.height, r.changes.freed, r.changes.unknown
                );
            }
            (scan, UpAxis::PosY)
        }
        ScanSource::Frames(a) => scan_from_capture(a, floor)?,
    };
    opts.validate()?;
    let resolution = opts.resolution;
    let completer = heading.apply(open_completer(models, database)?)?;
    let mut done = completer.complete(&scan, &opts)?;
    if let Some(l) = iso {
        let remeshed = mesh::isosurface::marching_cubes_in_frame(&done.df, l);
        let budget = opts.simplification()?;
        (done.mesh, done.simplification) =
            shapecomplete::pipeline::finish_mesh(&remeshed, budget.as_ref())?;
    }
    // A capture's scan lives in its y-up world; the meshes go back to the capture's.
    mesh_to_client_world(up, &mut done.mesh);
    for m in [&mut done.coarse_mesh, &mut done.input_mesh]
        .into_iter()
        .flatten()
        .chain(done.neighbours.iter_mut().filter_map(|n| n.mesh.as_mut()))
    {
        mesh_to_client_world(up, m);
    }
    std::fs::write(out, format.encode(&done.mesh))
        .with_context(|| format!("writing {}", out.display()))?;
    let mut probs = done.class_probabilities.clone();
    probs.sort_by(|a, b| b.1.total_cmp(&a.1));
    let top: Vec<String> = probs
        .iter()
        .take(3)
        .map(|(c, p)| format!("{c} {:.0}%", 100.0 * p))
        .collect();
    eprintln!(
        "wrote {} ({resolution}³, {} vertices, {} triangles); class: {}",
        out.display(),
        done.mesh.positions.len(),
        done.mesh.triangles.len(),
        top.join(", ")
    );
    let nn: Vec<String> = done
        .neighbours
        .iter()
        .map(|n| format!("{} ({:.3})", n.id, n.distance))
        .collect();
    eprintln!("neighbours: {}", nn.join(", "));
    if let Some(r) = &done.simplification {
        eprintln!(
            "simplified: {} → {} triangles ({} vertices → {}), error {:.4} of the extent \
             ({:.4} units){}",
            r.triangles_before,
            r.triangles_after,
            r.vertices_before,
            r.vertices_after,
            r.error,
            r.error_absolute,
            if r.reached {
                String::new()
            } else {
                format!(
                    "; the error bound {} stopped it above --max-triangles {}",
                    r.max_error, r.max_triangles
                )
            }
        );
    }
    let times: Vec<String> = done
        .timings
        .iter()
        .map(|t| format!("{} {:.1} ms", t.stage.name(), t.millis))
        .collect();
    eprintln!(
        "timings: {}; total {:.1} ms",
        times.join(", "),
        done.total_millis()
    );
    if let Some(dir) = stages {
        write_stages(dir, &scan, &done)?;
        eprintln!("wrote the stages to {}", dir.display());
    }
    Ok(())
}

/// The `--stages` output of `complete`.
fn write_stages(
    dir: &Path,
    scan: &PartialScan,
    done: &shapecomplete::pipeline::Completion,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write_mesh = |name: &str, m: &mesh::Mesh| -> Result<()> {
        mesh::io::write_ply_binary(dir.join(name), m)?;
        Ok(())
    };
    let view = preview::View {
        width: 320,
        height: 320,
        ..Default::default()
    };
    let mut tiles = Vec::new();
    tiles.push((
        preview::render_sdf(scan.sdf(), &view)?,
        "input scan 32^3".to_string(),
    ));
    grid::io::write_grid(dir.join("input.sdf"), scan.sdf())?;
    if let Some(m) = &done.input_mesh {
        write_mesh("input.ply", m)?;
    }
    if let Some(m) = &done.coarse_mesh {
        write_mesh("coarse.ply", m)?;
        tiles.push((render_or_blank(m, &view)?, "3D-EPN 32^3".to_string()));
    }
    grid::io::write_grid(dir.join("coarse.df"), &done.coarse_df)?;
    let mut listed = Vec::new();
    for (i, n) in done.neighbours.iter().enumerate() {
        let file = format!("neighbour_{}_{}.ply", i + 1, n.id);
        if let Some(m) = &n.mesh {
            write_mesh(&file, m)?;
            tiles.push((render_or_blank(m, &view)?, format!("#{} {}", i + 1, n.id)));
        }
        listed.push(serde_json::json!({
            "rank": i + 1, "id": n.id, "class": n.class, "distance": n.distance, "mesh": file,
        }));
    }
    std::fs::write(
        dir.join("neighbours.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "class": done.class,
            "class_probabilities": done.class_probabilities.iter().map(|(c, p)| (c.clone(), *p)).collect::<std::collections::BTreeMap<_, _>>(),
            "neighbours": listed,
        }))?,
    )?;
    grid::io::write_grid(dir.join("final.df"), &done.df)?;
    write_mesh("final.ply", &done.mesh)?;
    tiles.push((
        render_or_blank(&done.mesh, &view)?,
        format!("final {}^3", done.resolution),
    ));
    let sheet = preview::contact_sheet(&tiles, tiles.len())?;
    sheet.write_png(dir.join("preview.png"))?;
    Ok(())
}

/// Renders a mesh, or an empty tile when the mesh is empty (nothing to show).
fn render_or_blank(m: &mesh::Mesh, view: &preview::View) -> Result<preview::Image> {
    if m.triangles.is_empty() {
        return Ok(preview::Image::new(
            view.width,
            view.height,
            preview::BACK_COLOUR,
        )?);
    }
    Ok(preview::render_mesh(m, view)?)
}
