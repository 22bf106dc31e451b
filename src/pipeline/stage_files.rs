//! The optional stage files of a completion (`complete --stages DIR`): the input scan
//! (`input.sdf`, `input.ply`), the EPN's 32³ DF and mesh (`coarse.df`, `coarse.ply`),
//! the neighbours (`neighbour_<rank>_<id>.ply`, `neighbours.json`), the final DF and mesh
//! (`final.df`, `final.ply`) and a contact sheet of them (`preview.png`).

use std::path::Path;

use anyhow::{Context, Result};

use crate::grid;
use crate::mesh::{self, Mesh};
use crate::observation::PartialScan;
use crate::preview;

use super::Completion;

/// Writes the stage files of `done`, completed from `scan`, into `dir` (made if missing).
pub fn write_stage_files(dir: &Path, scan: &PartialScan, done: &Completion) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write_mesh = |name: &str, m: &Mesh| -> Result<()> {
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
    // The finer observations of fused frames (what the signed answer keeps as seen).
    for dim in [64, 128] {
        if let Some(g) = scan.observation(dim).filter(|_| dim > scan.sdf().dims()[0]) {
            grid::io::write_grid(dir.join(format!("input_{dim}.sdf")), g)?;
        }
    }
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
    let probabilities: std::collections::BTreeMap<_, _> = done
        .class_probabilities
        .iter()
        .map(|(c, p)| (c.clone(), *p))
        .collect();
    std::fs::write(
        dir.join("neighbours.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "class": done.class,
            "class_probabilities": probabilities,
            "neighbours": listed,
        }))?,
    )?;
    // The flow asks for the final DF when it writes these files.
    let df = done
        .df
        .as_ref()
        .context("final.df: the completion has no final DF (CompletionOptions::include_df)")?;
    grid::io::write_grid(dir.join("final.df"), df)?;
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
fn render_or_blank(m: &Mesh, view: &preview::View) -> Result<preview::Image> {
    if m.triangles.is_empty() {
        return Ok(preview::Image::new(
            view.width,
            view.height,
            preview::BACK_COLOUR,
        )?);
    }
    Ok(preview::render_mesh(m, view)?)
}
