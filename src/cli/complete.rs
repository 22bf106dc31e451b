//! `shapecomplete complete`: a partial scan (.sdf, or a capture folder with `--frames`)
//! completed into a mesh file, with a summary on stderr and optionally every stage
//! written to a folder (the library's stage files). Imports `pipeline`, `capture`, `mesh`,
//! `grid` and `conventions`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::capture::{CaptureArgs, capture_from_disk, parse_floor_mode};
use super::{HeadingArgs, open_completer};
use crate::capture::FloorMode;
use crate::grid;
use crate::mesh::MeshFormat;
use crate::pipeline::flow::{self, FlowInput, FlowOptions};
use crate::pipeline::{Completion, CompletionOptions, PartialScan};

/// The flags of `complete`.
#[derive(clap::Args, Debug)]
pub struct CompleteArgs {
    /// The partial scan (.sdf: 3 little-endian u64 dims, then f32, x fastest, -inf unknown).
    #[arg(required_unless_present = "frames", conflicts_with = "frames")]
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub capture: CaptureArgs,
    /// Output mesh file.
    #[arg(long)]
    pub out: PathBuf,
    /// Mesh format: ply, obj, glb or usdz (default: from the extension of --out, else ply).
    #[arg(long)]
    pub format: Option<String>,
    /// Resolution of the result: 32 (3D-EPN only), 64 or 128.
    #[arg(long, default_value_t = 128)]
    pub resolution: usize,
    /// Neighbours to retrieve from the database.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// Isosurface level of the written mesh, in voxels of the result (default: the
    /// pipeline's, conventions::mesh_iso_level: 1 at 32³, 1.5 at 64³, 2 at 128³).
    #[arg(long)]
    pub iso: Option<f32>,
    /// A floor in the scan: `remove` (found and removed as the service does: in the
    /// grid for a .sdf, from the readings before fusion for --frames) or `keep`.
    #[arg(long, default_value = "remove", value_parser = parse_floor_mode)]
    pub floor: FloorMode,
    /// Also write every stage here: input.ply, coarse.ply, neighbours.json and their
    /// meshes, final.df, final.ply and a contact sheet preview.png.
    #[arg(long)]
    pub stages: Option<PathBuf>,
    /// Simplify the mesh to at most this many triangles (12..=2000000; a 128³
    /// completion has ~75k): a cap, unless --max-simplify-error is given.
    #[arg(long)]
    pub max_triangles: Option<usize>,
    /// The simplification's error bound, relative to the mesh's extent, in (0, 1]; it
    /// wins over --max-triangles (default: none, the budget is a cap, tried first under
    /// 0.01, about one 128³ voxel).
    #[arg(long, requires = "max_triangles")]
    pub max_simplify_error: Option<f32>,
    #[command(flatten)]
    pub heading: HeadingArgs,
    /// Directory with classifier.onnx and epn.onnx.
    #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
    pub models: PathBuf,
    /// Shape database directory (built with `build-db`; built here when missing).
    #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
    pub database: PathBuf,
}

impl CompleteArgs {
    /// The pipeline's options: the stages' extra outputs only with `--stages`.
    pub fn options(&self) -> CompletionOptions {
        CompletionOptions {
            resolution: self.resolution,
            k: self.k,
            include_coarse: self.stages.is_some(),
            include_neighbours: self.stages.is_some(),
            include_input: self.stages.is_some(),
            include_df: self.stages.is_some(),
            max_triangles: self.max_triangles,
            max_simplify_error: self.max_simplify_error,
        }
    }
}

/// Runs `complete`: reads the scan, runs the library's completion flow on it
/// ([`crate::pipeline::flow::run`]: floor, completion, `--iso`, the client's world, the
/// stage files), writes the mesh and prints a summary on stderr.
pub fn run(a: &CompleteArgs) -> Result<()> {
    let opts = a.options();
    if let Some(l) = a.iso
        && !(l > 0.0 && l < crate::conventions::TRUNCATION)
    {
        bail!("--iso must be in (0, 3) voxels, got {l}");
    }
    let out = a.out.as_path();
    let format = match &a.format {
        Some(f) => MeshFormat::from_name(f)
            .filter(|f| f.can_write())
            .with_context(|| format!("--format must be ply, obj, glb or usdz, got {f:?}"))?,
        None => MeshFormat::from_path(out)
            .filter(|f| f.can_write())
            .unwrap_or_default(),
    };
    let input = match &a.input {
        Some(path) => {
            let sdf = grid::io::read_grid(path)?;
            let scan =
                PartialScan::new(sdf, None).with_context(|| format!("{}", path.display()))?;
            FlowInput::Scan {
                scan,
                floor: a.floor,
            }
        }
        None => FlowInput::Captured(capture_from_disk(&a.capture, a.floor)?),
    };
    opts.validate()?;
    let completer = a.heading.apply(open_completer(&a.models, &a.database)?)?;
    let flow = FlowOptions {
        iso: a.iso,
        stage_files: a.stages.as_deref(),
        cancel: None,
    };
    let finished = flow::run(&completer, input, &opts, flow, &mut |_| {})?;
    if let Some(r) = &finished.tsdf_floor {
        eprintln!(
            "floor at y = {:.2} (object frame) removed: {} voxels freed, {} made unknown",
            r.floor.height, r.changes.freed, r.changes.unknown
        );
    }
    let done = &finished.completion;
    std::fs::write(out, format.encode(&done.mesh))
        .with_context(|| format!("writing {}", out.display()))?;
    print_summary(out, opts.resolution, done);
    if let Some(r) = &finished.color {
        eprintln!(
            "colour: {} vertices seen, {} carried from the nearest seen surface of their part, \
             {} grey (parts no frame saw)",
            r.seen, r.carried, r.grey
        );
    }
    if let Some(dir) = &a.stages {
        eprintln!("wrote the stages to {}", dir.display());
    }
    Ok(())
}

/// The lines on stderr after the mesh is written: size and class, neighbours, the
/// simplification, the timings.
fn print_summary(out: &Path, resolution: usize, done: &Completion) {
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
}
