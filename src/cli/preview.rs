//! `shapecomplete preview`: a contact sheet (PNG) of meshes, partial scans and distance
//! fields, for people to look at. Imports `preview` and `mesh` (the mesh reader).

use std::path::{Path, PathBuf};

use anyhow::Result;

use crate::{mesh, preview};

/// The flags of `preview`.
#[derive(clap::Args, Debug)]
pub struct PreviewArgs {
    /// Input files: meshes (obj, ply, off, stl), .sdf or .df grids.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Tile size in pixels.
    #[arg(long, default_value_t = 256)]
    pub tile: u32,
    /// Columns of the sheet (default: 8, or fewer for few inputs).
    #[arg(long)]
    pub columns: Option<usize>,
}

/// Runs `preview`: writes the sheet to `--out`.
pub fn run(a: &PreviewArgs) -> Result<()> {
    let opts = preview::PreviewOptions {
        tile_size: a.tile,
        columns: a.columns,
        ..Default::default()
    };
    preview::preview_files_with(&a.inputs, &a.out, &opts, &|p: &Path| {
        Ok(mesh::io::load_mesh(p)?)
    })?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
