//! `shapecomplete eval`: the flags of the evaluation and its glue (the completer with
//! the flags' heading, synthesis and class-filter options; a progress bar; the report
//! written as JSON and Markdown and printed). The evaluation itself is `crate::eval`
//! (the TSDF test scans) and, with `--frames`, `crate::eval::frames` (the API path:
//! depth frames rendered in capture styles, fused, completed, scored in world units).
//! Imports `eval`, `pipeline`, `capture` (`FloorMode`) and `synthesis`
//! (`SynthesisOptions`).

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::{HeadingArgs, ModelDirs, progress};
use crate::capture::FloorMode;
use crate::pipeline::ClassFilter;

/// The flags of `eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Dataset directory (from `shapecomplete-train dataset`; test shapes need their
    /// 128³ targets).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Write the report as JSON here.
    #[arg(long)]
    pub json: PathBuf,
    /// Also write it as Markdown here.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Evaluate at most this many test scans (with `--frames`: test shapes),
    /// round-robin over the classes.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Evaluate the API path instead: each test shape's mesh rendered into depth frames
    /// in every capture style, fused by the capture stage, completed, scored in world
    /// units against the true mesh.
    #[arg(long)]
    pub frames: bool,
    /// Capture styles for `--frames` (comma-separated; default all): alone-auto,
    /// alone-unknown, alone-free, floor, noisy, estimated-box, alone-estimated.
    #[arg(long, value_delimiter = ',', requires = "frames")]
    pub styles: Vec<crate::eval::frames::CaptureStyle>,
    /// With `--frames`: keep the capture stage's weak observations (small isolated
    /// pieces of fused surface) as seen surface, as `capture --keep-weak` does.
    #[arg(long, requires = "frames")]
    pub keep_weak: bool,
    /// Depth frames per capture (`--frames`).
    #[arg(long, default_value_t = 3, requires = "frames")]
    pub views: usize,
    /// Image width for `--frames` (Kinect intrinsics scaled to it).
    #[arg(long, default_value_t = 640, requires = "frames")]
    pub width: usize,
    /// Image height for `--frames`.
    #[arg(long, default_value_t = 480, requires = "frames")]
    pub height: usize,
    /// Resolution of the answers for `--frames` (32, 64 or 128).
    #[arg(long, default_value_t = 128, requires = "frames")]
    pub resolution: usize,
    /// The mesh library a library dataset was made from (the truth of its models).
    #[arg(long)]
    pub mesh_library: Option<PathBuf>,
    /// Neighbours to retrieve.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// A floor in the scans: `remove` (found and removed as the service does for a
    /// TSDF request) or `keep`.
    #[arg(long, default_value = "remove")]
    pub floor: FloorMode,
    #[command(flatten)]
    pub heading: HeadingArgs,
    #[command(flatten)]
    pub dirs: ModelDirs,
    /// Synthesis options as JSON (fields of `SynthesisOptions`; missing ones keep
    /// their defaults), e.g. `{"max_departure": 1.5}`: for tuning on a validation split.
    #[arg(long)]
    pub synthesis: Option<String>,
    /// Classes the neighbours may come from: `any`, `predicted` or `mass:P` (the most
    /// probable classes holding a share P of the probability). Default: the service's.
    #[arg(long)]
    pub class_filter: Option<ClassFilter>,
    /// Triangle budgets (comma-separated, e.g. 5000,20000): one more row `final@N`
    /// each, the final mesh simplified as the service's `max_triangles` does.
    #[arg(long, value_delimiter = ',', conflicts_with = "frames")]
    pub max_triangles: Vec<usize>,
    /// The simplification's error bound for those rows (default: the service's).
    #[arg(long, requires = "max_triangles")]
    pub max_simplify_error: Option<f32>,
}

/// Runs `eval`: evaluates, writes the report (`--json`, `--markdown`) and prints it as
/// Markdown.
pub fn run(a: &EvalArgs) -> Result<()> {
    let mut completer = a.heading.apply(a.dirs.open()?)?;
    if let Some(json) = &a.synthesis {
        let opts: crate::synthesis::SynthesisOptions =
            serde_json::from_str(json).context("--synthesis: not valid options")?;
        completer = completer.with_synthesis_options(opts)?;
    }
    if let Some(f) = a.class_filter {
        completer = completer.with_class_filter(f);
    }
    if a.frames {
        let spec = crate::eval::frames::FramesSpec {
            dataset: a.dataset.clone(),
            limit: a.limit,
            styles: if a.styles.is_empty() {
                crate::eval::frames::CaptureStyle::ALL.to_vec()
            } else {
                a.styles.clone()
            },
            views: a.views,
            width: a.width,
            height: a.height,
            k: a.k,
            resolution: a.resolution,
            mesh_library: a.mesh_library.clone(),
            keep_weak: a.keep_weak,
        };
        let pb = progress(
            crate::eval::frames::planned_captures(&spec)? as u64,
            "eval --frames",
        );
        let report = crate::eval::frames::evaluate_frames(&completer, &spec, &|| pb.inc(1))?;
        pb.finish();
        report.write(&a.json, a.markdown.as_deref())?;
        println!("{}", report.to_markdown());
        eprintln!("wrote {}", a.json.display());
        return Ok(());
    }
    let spec = crate::eval::EvalSpec {
        dataset: a.dataset.clone(),
        limit: a.limit,
        k: a.k,
        max_triangles: a.max_triangles.clone(),
        max_simplify_error: a.max_simplify_error,
        floor: a.floor,
        mesh_library: a.mesh_library.clone(),
    };
    let pb = progress(crate::eval::planned_scans(&spec)? as u64, "eval");
    let report = crate::eval::evaluate(&completer, &spec, &|| pb.inc(1))?;
    pb.finish();
    crate::eval::write_report(&report, &a.json, a.markdown.as_deref())?;
    println!("{}", report.to_markdown());
    eprintln!("wrote {}", a.json.display());
    Ok(())
}
