//! The `shapecomplete` command line: parses the arguments and calls one library function
//! per command (the command bodies are `shapecomplete::cli`).

use anyhow::Result;
use clap::{Parser, Subcommand};

use shapecomplete::cli;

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
    Complete(cli::complete::CompleteArgs),
    /// Evaluate the pipeline on a dataset's test split (the paper's Tables 1 and 2):
    /// ℓ1 at 32³ and 128³ of input-only, synth-only, epn-unet-class and final, per class;
    /// classification and retrieval accuracy; median time per stage.
    Eval(cli::eval::EvalArgs),
    /// Speed benchmark: complete the bundled sample scans round-robin and print the
    /// median (p10, p90) time of every stage and of the whole completion.
    Bench(cli::bench::BenchArgs),
    /// The two networks alone: time the classifier and the EPN (tract, this thread) on
    /// fixed inputs, optionally profile their plans node by node and write the inputs
    /// and outputs for another runtime (scripts/ort_bench.sh).
    BenchModels(cli::bench_models::BenchModelsArgs),
    /// Write procedural meshes (OBJ) of one class or of all classes, laid out as a mesh
    /// library: OUT/<class>/<class>_<seed>.obj; with --subtypes one mesh of every
    /// sub-type: OUT/<class>/<subtype>.obj. --list prints the sub-types per class.
    Shapes(cli::shapes::ShapesArgs),
    /// Virtually scan a mesh with a depth camera and write the fused partial TSDF (.sdf)
    /// and, with --target, the exact distance field (.df) of the same object frame.
    Scan(cli::scan::ScanArgs),
    /// Render a contact sheet (PNG) of meshes, partial scans (.sdf) and distance fields
    /// (.df), so a person can look at them.
    Preview(cli::preview::PreviewArgs),
    /// Import Sweet Home 3D catalogs (the default catalog of Debian's sweethome3d and the
    /// BlendSwap-CC-0 pack of sweethome3d-furniture) into a <class>/<model>.obj mesh
    /// library with a fixed database / validation / test split (split.json); the same
    /// command as `shapecomplete-train import-catalog` (built with feature `catalog`).
    #[cfg(feature = "catalog")]
    ImportCatalog(shapecomplete::sources::catalog::ImportArgs),
    /// Import vehicles from Debian game data (crrcsim-data, trigger-rally-data, 0ad-data)
    /// into a mesh library with the same fixed split; the same command as
    /// `shapecomplete-train import-vehicles` (built with feature `catalog`).
    #[cfg(feature = "catalog")]
    ImportVehicles(shapecomplete::sources::vehicles::VehicleArgs),
    /// Build the shape database: exact DF pyramids (32³, 64³, 128³) and classifier
    /// embeddings of procedural shapes (seeds disjoint from every train/test split) or of
    /// a mesh library, written to OUT/database.bin + OUT/database.json.
    BuildDb(cli::build_db::BuildDbArgs),
    /// Merge the N shard folders of a sharded `build-db --shard I/N` (all of them, any
    /// order) into one database: checks they are complete (every shard once, the same
    /// parameters and models) and writes the same bytes a single `build-db` with the
    /// same arguments writes.
    MergeDb(cli::merge_db::MergeDbArgs),
    /// Serve completions over HTTP and gRPC on one port (see docs/openapi.yaml and
    /// proto/shapecomplete/v1/shapecomplete.proto).
    Serve(shapecomplete::server::ServeArgs),
    /// Make a new API key for a client: prints the key (give it to the client; it is
    /// shown only this once) and the line for the `serve --api-keys` file (the key's
    /// SHA-256 and the name). Append the line and send the server SIGHUP.
    Keygen(cli::service::KeygenArgs),
    /// Health probe of a running server (the image's HEALTHCHECK): GET /v2/health/ready
    /// on its --listen address, over TLS when --tls-cert is set; prints the status and
    /// exits 0 only for 200 (ready), 1 otherwise.
    Probe(cli::service::ProbeArgs),
}

fn main() -> Result<()> {
    cli::keep_freed_memory();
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
        Command::Complete(a) => cli::complete::run(&a),
        Command::Eval(a) => cli::eval::run(&a),
        Command::Bench(a) => cli::bench::run(&a),
        Command::BenchModels(a) => cli::bench_models::run(&a),
        Command::Shapes(a) => cli::shapes::run(&a),
        Command::Scan(a) => cli::scan::run(&a),
        Command::Preview(a) => cli::preview::run(&a),
        #[cfg(feature = "catalog")]
        Command::ImportCatalog(a) => shapecomplete::sources::catalog::run_import(&a),
        #[cfg(feature = "catalog")]
        Command::ImportVehicles(a) => shapecomplete::sources::vehicles::run_import_vehicles(&a),
        Command::BuildDb(a) => cli::build_db::run(&a),
        Command::MergeDb(a) => cli::merge_db::run(&a),
        Command::Serve(args) => shapecomplete::server::run(args.into_config()?),
        Command::Keygen(a) => cli::service::keygen(&a),
        Command::Probe(a) => cli::service::probe(&a),
    }
}
