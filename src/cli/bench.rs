//! `shapecomplete bench`: the flags of the speed benchmark and its glue (completer,
//! progress bar, the report printed and optionally written as JSON). The benchmark
//! itself is `crate::bench`. Imports `bench` and `pipeline` (through
//! [`super::ModelDirs`]).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use super::{ModelDirs, progress};

/// The flags of `bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Measured completions.
    #[arg(long, default_value_t = 30)]
    pub runs: usize,
    /// Unmeasured completions first.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Resolution of the result: 32, 64 or 128.
    #[arg(long, default_value_t = 128)]
    pub resolution: usize,
    /// Neighbours to retrieve.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// Complete from this many depth frames (640×480) of each sample on a floor,
    /// timing the capture stage too (0: the sample TSDFs).
    #[arg(long, default_value_t = 0)]
    pub frames: usize,
    /// Also time the simplification of each completion's mesh to these triangle
    /// budgets (comma-separated, e.g. 5000,20000), as `max_triangles` does.
    #[arg(long, value_delimiter = ',')]
    pub simplify: Vec<usize>,
    /// Turn every sample by this yaw (degrees) about the up axis first: the heading
    /// stage at an arbitrary heading (0: the canonical samples, which it turns by an
    /// exact quarter turn).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub yaw: f32,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// The heading stage (on by default, as `serve` runs it) and the classify stage's
    /// test-time augmentation (`--class-tta`, as `serve --class-tta`).
    #[command(flatten)]
    pub heading: super::HeadingArgs,
    #[command(flatten)]
    pub dirs: ModelDirs,
}

/// Runs `bench`: prints the report as Markdown (and writes it to `--json`).
pub fn run(a: &BenchArgs) -> Result<()> {
    let spec = crate::bench::BenchSpec {
        runs: a.runs,
        warmup: a.warmup,
        resolution: a.resolution,
        k: a.k,
        frames: a.frames,
        simplify: a.simplify.clone(),
        yaw_degrees: a.yaw,
    };
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    if !a.yaw.is_finite() {
        bail!("--yaw must be a finite number of degrees, got {}", a.yaw);
    }
    let completer = a.heading.apply(a.dirs.open()?)?;
    let pb = progress((a.runs + a.warmup) as u64, "bench");
    let report = crate::bench::run(&completer, &spec, &|| pb.inc(1))?;
    pb.finish();
    println!("{}", report.to_markdown());
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
