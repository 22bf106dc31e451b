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

/// Renders a mesh, or an empty tile when the mesh is empty (nothing to show). The
/// meshes of a capture are in the client's world (metres, say), not in the object cube
/// the renderer frames: such a mesh is fitted into the object frame for its tile
/// ([`preview::mesh_in_object_frame`]), so it fills the tile instead of showing as a dot.
fn render_or_blank(m: &Mesh, view: &preview::View) -> Result<preview::Image> {
    if m.triangles.is_empty() {
        return Ok(preview::Image::new(
            view.width,
            view.height,
            preview::BACK_COLOUR,
        )?);
    }
    let fitted = preview::mesh_in_object_frame(m)?;
    Ok(preview::render_mesh(&fitted, view)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The share of a tile's pixels that are not the background.
    fn covered(img: &preview::Image) -> f64 {
        let (w, h) = (img.width, img.height);
        let drawn = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| img.pixel(x, y) != Some(preview::BACK_COLOUR))
            .count();
        drawn as f64 / f64::from(w * h)
    }

    /// A box of `side` centred at `centre`.
    fn cube(centre: [f32; 3], side: f32) -> Mesh {
        crate::shapes::primitives::cuboid_centered(centre, [side; 3])
    }

    #[test]
    fn a_mesh_in_world_units_fills_its_tile_as_one_in_the_object_cube_does() {
        let view = preview::View {
            width: 96,
            height: 96,
            ..Default::default()
        };
        // The same box in the object cube (voxels of 32³) and in metres about the origin.
        let object = covered(&render_or_blank(&cube([16.0; 3], 16.0), &view).unwrap());
        let world = covered(&render_or_blank(&cube([0.0; 3], 0.4), &view).unwrap());
        assert!(object > 0.05, "the object-frame box covers {object}");
        assert!(
            world > 0.5 * object,
            "the box in metres covers {world} of its tile, in voxels {object}"
        );
        let empty = Mesh::new();
        assert_eq!(covered(&render_or_blank(&empty, &view).unwrap()), 0.0);
    }
}
