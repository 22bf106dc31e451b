//! `shapecomplete scan`: a virtual depth-camera scan of a mesh, written as the fused
//! partial TSDF (.sdf), optionally with the exact DF (.df) of the same object frame and
//! the rendered frames as an Open3D / Redwood capture. Imports `scan`, `capture::disk`,
//! `geometry`, `mesh`, `grid` and `conventions`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::capture::disk;
use crate::conventions::LEVELS;
use crate::{geometry, grid, mesh, scan};

/// The flags of `scan`.
#[derive(clap::Args, Debug)]
pub struct ScanArgs {
    /// Mesh file (OBJ, PLY, OFF, STL); it is fitted into the object frame.
    pub mesh: PathBuf,
    /// Number of depth views along the camera trajectory.
    #[arg(long, default_value_t = 3)]
    pub views: usize,
    /// Seed of the trajectory (and of the noise, if enabled).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output partial scan (.sdf).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the exact truncated distance field (.df) here.
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Grid resolution: 32, 64 or 128.
    #[arg(long, default_value_t = 32)]
    pub resolution: usize,
    /// Simulate Kinect-like sensor noise (depth-dependent Gaussian, quantisation,
    /// edge dropouts).
    #[arg(long)]
    pub noise: bool,
    /// Also write the rendered depth frames here as an Open3D / Redwood capture
    /// (intrinsic.json, trajectory.log, depth/*.png in millimetres), which
    /// `complete --frames` reads.
    #[arg(long, value_name = "DIR")]
    pub frames_out: Option<PathBuf>,
}

/// Runs `scan`.
pub fn run(a: &ScanArgs) -> Result<()> {
    let (mesh_path, views, resolution, out) = (&a.mesh, a.views, a.resolution, &a.out);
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
        seed: a.seed,
        resolution,
        noise: a.noise.then(scan::NoiseModel::default),
        ..Default::default()
    };
    let s = scan::virtual_scan(&m, &opts)?;
    grid::io::write_grid(out, &s.sdf)?;
    let known = s
        .sdf
        .data()
        .iter()
        .filter(|&&v| crate::conventions::is_known(v))
        .count();
    eprintln!(
        "wrote {} ({resolution}³, {views} views, {:.0}% of the surface observed, {:.0}% of voxels known)",
        out.display(),
        100.0 * s.observed_fraction,
        100.0 * known as f32 / s.sdf.len() as f32
    );
    if let Some(dir) = &a.frames_out {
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
    if let Some(t) = &a.target {
        let df = geometry::exact_df(&m, resolution)?;
        grid::io::write_grid(t, &df)?;
        eprintln!("wrote {}", t.display());
    }
    Ok(())
}
