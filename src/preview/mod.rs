//! Pictures of shapes and scans for people: a small software renderer (meshes by
//! z-buffered rasterisation, distance grids by ray marching, one camera and one set of
//! lights for both) and contact sheets with captions.
//!
//! * [`render_mesh`]: a mesh in the object frame.
//! * [`render_df`]: a complete distance field (`.df`) as its isosurface at
//!   [`crate::conventions::ISO_LEVEL`].
//! * [`render_sdf`]: a partial scan (`.sdf`): observed surface in orange, unknown space
//!   as a light-blue haze.
//! * [`contact_sheet`]: tiles in a grid with captions.
//! * [`preview_files_with`]: files in, one PNG sheet out.
//!
//! The default [`View`] looks at the centre of the object cube `(16, 16, 16)` from
//! above, front (+z) and right (+x), in perspective, with 2×2 supersampling.

mod camera;
mod font;
mod image;
mod raster;
mod shade;
mod sheet;
mod volume;

use std::path::{Path, PathBuf};

use anyhow::Context;

pub use camera::{
    DEFAULT_DISTANCE, DEFAULT_FOV_Y_DEG, DEFAULT_ORTHO_HALF_HEIGHT, MAX_SUPERSAMPLE, Projection,
    Shading, View,
};
pub use font::{draw_text, text_width};
pub use image::{Image, MAX_IMAGE_SIDE};
pub use raster::render_mesh;
pub use shade::{BACK_COLOUR, OBSERVED_COLOUR, SURFACE_COLOUR, UNKNOWN_COLOUR};
pub use sheet::{
    CAPTION_GAP, MAX_AUTO_COLUMNS, MAX_CAPTION_LINES, SHEET_MARGIN, auto_columns, caption_scale,
    contact_sheet,
};
pub use volume::{render_df, render_sdf};

use crate::conventions::FRAME_SIZE;
use crate::grid::io::read_grid;
use crate::mesh::Mesh;

/// Errors of the preview renderer.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error("bad view: {0}")]
    BadView(String),
    #[error("bad image: {0}")]
    BadImage(String),
    #[error("bad grid: {0}")]
    BadGrid(String),
    #[error("bad mesh: {0}")]
    Mesh(#[from] crate::mesh::MeshError),
    #[error("PNG: {0}")]
    Png(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// Options of [`preview_files_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewOptions {
    /// Side of each square tile in pixels (default 256); replaces the view's size.
    pub tile_size: u32,
    /// Columns of the sheet; `None` = [`auto_columns`] (`ceil(sqrt(n))`, at most 8).
    pub columns: Option<usize>,
    /// Camera, projection, shading and anti-aliasing of every tile.
    pub view: View,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions {
            tile_size: 256,
            columns: None,
            view: View::default(),
        }
    }
}

/// What an input file is, by its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// `.sdf`: a partial scan, rendered with [`render_sdf`].
    PartialScan,
    /// `.df`: a complete distance field, rendered with [`render_df`].
    DistanceField,
    /// Anything else: a mesh file, read by the mesh loader.
    Mesh,
}

impl InputKind {
    /// The kind of a path, by its (case-insensitive) extension.
    pub fn of(path: &Path) -> Self {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
        {
            Some(e) if e == "sdf" => InputKind::PartialScan,
            Some(e) if e == "df" => InputKind::DistanceField,
            _ => InputKind::Mesh,
        }
    }
}

/// The caption of an input: `<parent folder>/<file name>` (for library layouts like
/// `chair/model_0001.obj`), or the file name alone when it has no parent folder.
pub fn caption_for(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let parent = path
        .parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|p| !p.is_empty());
    match parent {
        Some(p) => format!("{p}/{name}"),
        None => name,
    }
}

/// A mesh ready to render: itself when its bounding box already lies in the object
/// cube `[0, 32]³` (with a tolerance of 1e-3), else a copy moved into the object frame
/// by [`Mesh::normalize_to_object_frame`]. Fails on an empty or degenerate mesh.
pub fn mesh_in_object_frame(mesh: &Mesh) -> Result<std::borrow::Cow<'_, Mesh>, PreviewError> {
    mesh.validate()?;
    let (lo, hi) = mesh.bounds().ok_or(crate::mesh::MeshError::Degenerate)?;
    let eps = 1e-3;
    if lo.iter().all(|&v| v >= -eps) && hi.iter().all(|&v| v <= FRAME_SIZE + eps) {
        return Ok(std::borrow::Cow::Borrowed(mesh));
    }
    let mut m = mesh.clone();
    m.normalize_to_object_frame()?;
    Ok(std::borrow::Cow::Owned(m))
}

/// Loads and renders one input file by its [`InputKind`]; meshes are read with
/// `load_mesh` and put into the object frame with [`mesh_in_object_frame`].
/// Errors name the file.
pub fn render_input(
    path: &Path,
    view: &View,
    load_mesh: &dyn Fn(&Path) -> anyhow::Result<Mesh>,
) -> anyhow::Result<Image> {
    let name = path.display();
    let img = match InputKind::of(path) {
        InputKind::PartialScan => {
            let g = read_grid(path)?;
            render_sdf(&g, view).with_context(|| format!("rendering {name}"))?
        }
        InputKind::DistanceField => {
            let g = read_grid(path)?;
            render_df(&g, view).with_context(|| format!("rendering {name}"))?
        }
        InputKind::Mesh => {
            let mesh = load_mesh(path).with_context(|| format!("loading mesh {name}"))?;
            let mesh = mesh_in_object_frame(&mesh).with_context(|| format!("mesh {name}"))?;
            render_mesh(&mesh, view).with_context(|| format!("rendering {name}"))?
        }
    };
    Ok(img)
}

/// Renders every input (by extension: `.sdf` partial scans, `.df` distance fields,
/// anything else a mesh read by `load_mesh`) into a `tile_size` square tile captioned
/// by [`caption_for`], lays the tiles out with [`contact_sheet`] and writes the sheet
/// to `out` as PNG. Fails on the first input that cannot be read or rendered, naming
/// it, before anything is written.
pub fn preview_files_with(
    inputs: &[PathBuf],
    out: &Path,
    opts: &PreviewOptions,
    load_mesh: &dyn Fn(&Path) -> anyhow::Result<Mesh>,
) -> anyhow::Result<()> {
    if inputs.is_empty() {
        anyhow::bail!("no inputs to preview");
    }
    let view = View {
        width: opts.tile_size,
        height: opts.tile_size,
        ..opts.view
    };
    view.validate().context("preview options")?;
    let mut tiles = Vec::with_capacity(inputs.len());
    for path in inputs {
        tiles.push((render_input(path, &view, load_mesh)?, caption_for(path)));
    }
    let sheet = contact_sheet(&tiles, opts.columns.unwrap_or(0))?;
    sheet.write_png(out)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::io::write_grid;

    #[test]
    fn kinds_and_captions() {
        assert_eq!(InputKind::of(Path::new("a/b.SDF")), InputKind::PartialScan);
        assert_eq!(InputKind::of(Path::new("b.df")), InputKind::DistanceField);
        assert_eq!(InputKind::of(Path::new("b.obj")), InputKind::Mesh);
        assert_eq!(InputKind::of(Path::new("noext")), InputKind::Mesh);
        assert_eq!(
            caption_for(Path::new("/data/chair/m_01.obj")),
            "chair/m_01.obj"
        );
        assert_eq!(caption_for(Path::new("m_01.df")), "m_01.df");
    }

    #[test]
    fn meshes_outside_the_cube_are_normalised() {
        let inside = raster::tests::box_mesh([8.0; 3], [24.0; 3]);
        assert!(matches!(
            mesh_in_object_frame(&inside).unwrap(),
            std::borrow::Cow::Borrowed(_)
        ));
        let outside = raster::tests::box_mesh([-1.0; 3], [1.0; 3]);
        let m = mesh_in_object_frame(&outside).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo[0] - 3.0).abs() < 1e-4 && (hi[1] - 29.0).abs() < 1e-4);
        assert!(mesh_in_object_frame(&Mesh::new()).is_err());
    }

    #[test]
    fn preview_files_writes_a_sheet_of_all_kinds() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("chair");
        std::fs::create_dir(&d).unwrap();
        let df = d.join("sphere.df");
        let sdf = d.join("sphere.sdf");
        write_grid(&df, &volume::tests::sphere_df(32, [16.0; 3], 8.0)).unwrap();
        write_grid(
            &sdf,
            &volume::tests::half_observed_sphere_sdf(32, [16.0; 3], 8.0),
        )
        .unwrap();
        let mesh = d.join("box.fake");
        std::fs::write(&mesh, b"").unwrap();
        let loader = |p: &Path| -> anyhow::Result<Mesh> {
            assert!(p.ends_with("box.fake"));
            // World-space box: the preview must normalise it into the cube.
            Ok(raster::tests::box_mesh([-5.0, 0.0, -5.0], [5.0, 4.0, 5.0]))
        };
        let out = dir.path().join("sheet.png");
        let opts = PreviewOptions {
            tile_size: 64,
            view: View {
                supersample: 1,
                ..View::default()
            },
            ..PreviewOptions::default()
        };
        preview_files_with(
            &[mesh.clone(), df.clone(), sdf.clone()],
            &out,
            &opts,
            &loader,
        )
        .unwrap();
        let img = Image::read_png(&out).unwrap();
        // 3 inputs → 2 columns, 2 rows; 64 px tiles, scale-1 captions that wrap onto
        // two lines ("chair/sphere.sdf" is 16 characters, 10 fit).
        let cap = sheet::CAPTION_GAP + 2 * font::LINE_H;
        assert_eq!(
            (img.width, img.height),
            (8 + 2 * 72, 8 + 2 * (64 + cap + 8))
        );
        // Each tile shows something in its centre.
        for (cx, cy) in [
            (8 + 32, 8 + 32),
            (80 + 32, 8 + 32),
            (8 + 32, 8 + 64 + cap + 8 + 32),
        ] {
            assert_ne!(
                img.pixel(cx, cy).unwrap(),
                opts.view.background,
                "({cx}, {cy})"
            );
        }

        // Errors name the file; nothing is written.
        let out2 = dir.path().join("never.png");
        let missing = d.join("missing.df");
        let e = preview_files_with(&[df.clone(), missing], &out2, &opts, &loader).unwrap_err();
        assert!(format!("{e:#}").contains("missing.df"), "{e:#}");
        assert!(!out2.exists());
        let failing = |_: &Path| -> anyhow::Result<Mesh> { anyhow::bail!("unsupported format") };
        let e = preview_files_with(&[mesh], &out2, &opts, &failing).unwrap_err();
        assert!(format!("{e:#}").contains("box.fake") && format!("{e:#}").contains("unsupported"));
        assert!(preview_files_with(&[], &out2, &opts, &loader).is_err());
        let bad = PreviewOptions {
            tile_size: 0,
            ..opts
        };
        assert!(preview_files_with(&[df], &out2, &bad, &loader).is_err());
    }
}
