//! `shapecomplete shapes`: procedural meshes (OBJ) of one class or all, laid out as a mesh
//! library, or with `--list` the sub-types of each class. Imports `shapes`, `mesh` and
//! `conventions`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use super::progress;
use crate::conventions::CLASSES;
use crate::{mesh, shapes};

/// The flags of `shapes`.
#[derive(clap::Args, Debug)]
pub struct ShapesArgs {
    /// A class name (chair, table, sofa, lamp, airplane, car, cabinet, boat) or `all`.
    #[arg(long, required_unless_present = "list")]
    pub class: Option<String>,
    /// Meshes per class (default 8), or with --subtypes per sub-type (default 1).
    #[arg(long)]
    pub count: Option<u64>,
    /// Seed of the first mesh; mesh i uses seed + i.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// One mesh per sub-type of each class instead of the class's random mix.
    #[arg(long)]
    pub subtypes: bool,
    /// Print each class's sub-types with their frequencies in the mix, and exit.
    #[arg(long)]
    pub list: bool,
}

/// Runs `shapes`: `--list`, or the meshes written under `--out`.
pub fn run(a: &ShapesArgs) -> Result<()> {
    match (a.list, &a.class, &a.out) {
        (true, class, _) => list(class.as_deref().unwrap_or("all")),
        (false, Some(class), Some(out)) => write(class, a.count, a.seed, out, a.subtypes),
        _ => bail!("shapes needs --class and --out (or --list)"),
    }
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

fn list(class: &str) -> Result<()> {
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

fn write(class: &str, count: Option<u64>, seed: u64, out: &Path, subtypes: bool) -> Result<()> {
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
