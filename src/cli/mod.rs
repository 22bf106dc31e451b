//! The command bodies of the `shapecomplete` binary (and, with feature `train`, of
//! `shapecomplete-train` in [`train`]): one file per command, each with its `clap` flags
//! (an `Args` struct) and one `run` function, so the binaries only parse and dispatch.
//! This module owns the shared edge helpers: the progress bar, opening a `Completer`
//! (building the default database when missing) and the heading flags. It imports
//! `pipeline`, `database` and `heading`; its commands import the library modules they
//! drive (and of `server` only `run`, `probe` and `auth`'s key generation). No library
//! module imports it.

use std::path::{Path, PathBuf};

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};

use crate::database;
use crate::pipeline::{CLASSIFIER_FILE, Completer, CompleterConfig};

pub mod bench;
pub mod bench_models;
pub mod build_db;
pub mod capture;
pub mod complete;
pub mod eval;
pub mod merge_db;
pub mod preview;
pub mod scan;
pub mod service;
pub mod shapes;
#[cfg(feature = "train")]
pub mod train;

/// Asks glibc's allocator to keep freed memory for reuse instead of giving it back to
/// the kernel: blocks up to 32 MiB from the heap, not from `mmap`, and the heap trimmed
/// only above 256 MiB free. A completion allocates and frees grids of 2–8 MB per stage;
/// by default each came back as fresh pages, and with their page faults the heading
/// stage's restore took 13.0 ms instead of 4.5 (README, "Both together, after the merge"). The
/// process then keeps up to its peak heap. `SHAPECOMPLETE_MALLOC=default` leaves
/// glibc's defaults; other C libraries are left alone.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if std::env::var("SHAPECOMPLETE_MALLOC").is_ok_and(|v| v == "default") {
            return;
        }
        unsafe extern "C" {
            fn mallopt(param: std::ffi::c_int, value: std::ffi::c_int) -> std::ffi::c_int;
        }
        // glibc's <malloc.h>.
        const M_TRIM_THRESHOLD: std::ffi::c_int = -1;
        const M_MMAP_THRESHOLD: std::ffi::c_int = -3;
        // SAFETY: mallopt only sets allocator parameters; it is called before any other
        // thread starts.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 256 << 20);
        }
    }
}

/// A progress bar over `len` items, labelled `what`.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta_precise}}]"
        ))
        .expect("valid template"),
    );
    pb
}

/// Opens the completer, building the default database first when `database` has none.
pub fn open_completer(models: &Path, database: &Path) -> Result<Completer> {
    let classifier = models.join(CLASSIFIER_FILE);
    let dir_has_db = database.join(database::MANIFEST_FILE).exists();
    if !dir_has_db {
        eprintln!(
            "no shape database in {}: building the default one ({} shapes per class)",
            database.display(),
            database::DEFAULT_PER_CLASS
        );
        let spec = database::BuildSpec::default_in(database);
        let pb = progress(database::planned_shapes(&spec)? as u64, "database");
        database::ensure_default(database, &classifier, None, &|| pb.inc(1))?;
        pb.finish();
    }
    Ok(Completer::open(&CompleterConfig {
        models_dir: models.to_path_buf(),
        database_dir: database.to_path_buf(),
    })?)
}

/// The model and database folders of `eval` and `bench`.
#[derive(clap::Args, Debug)]
pub struct ModelDirs {
    /// Directory with classifier.onnx and epn.onnx.
    #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
    pub models: PathBuf,
    /// Shape database directory (built when missing).
    #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
    pub database: PathBuf,
}

impl ModelDirs {
    /// The completer of these folders ([`open_completer`]).
    pub fn open(&self) -> Result<Completer> {
        open_completer(&self.models, &self.database)
    }
}

/// The heading stage's options (`shapecomplete::heading`), and the classify stage's.
#[derive(clap::Args, Debug)]
pub struct HeadingArgs {
    /// Heading stage: `estimate` (search the yaw, complete in the canonical frame, turn
    /// the answer back; the default) or `canonical` (the scan is at the canonical
    /// heading: for callers who know the object's front).
    #[arg(long)]
    pub heading: Option<String>,
    /// Yaw bins of the heading search.
    #[arg(long)]
    pub heading_bins: Option<usize>,
    /// Refinement steps of the heading search.
    #[arg(long)]
    pub heading_refine: Option<usize>,
    /// Best bins re-ranked by the EPN's agreement with the observation (0: classifier only).
    #[arg(long)]
    pub heading_epn_top: Option<usize>,
    /// Estimate the box scale of the turned object (true/false).
    #[arg(long)]
    pub heading_scale: Option<bool>,
    /// Start the yaw bins at the observed surface's face direction (true/false; false:
    /// at yaw 0, the search before 2026-12-24 with `--heading-bins 16 --heading-refine 2`).
    #[arg(long)]
    pub heading_align: Option<bool>,
    /// With aligned bins: a face direction within this many degrees of the box axes is
    /// taken as the axes, so the grids turn exactly (0: never; default 4).
    #[arg(long, value_name = "DEG")]
    pub heading_snap: Option<f32>,
    /// Average the classifier over the scan and its six 1-voxel shifts (test-time
    /// augmentation; 7 classifier runs).
    #[arg(long)]
    pub class_tta: bool,
}

impl HeadingArgs {
    /// The completer with these heading and classify options applied.
    pub fn apply(&self, completer: Completer) -> Result<Completer> {
        use crate::heading::HeadingMode;
        let (mode, search) = completer.heading();
        let mut search = *search;
        let mode = match &self.heading {
            None => mode,
            Some(s) => HeadingMode::parse(s).ok_or_else(|| {
                anyhow::anyhow!("--heading: use canonical or estimate, got {s:?}")
            })?,
        };
        search.bins = self.heading_bins.unwrap_or(search.bins);
        search.refine = self.heading_refine.unwrap_or(search.refine);
        search.epn_top = self.heading_epn_top.unwrap_or(search.epn_top);
        search.scale = self.heading_scale.unwrap_or(search.scale);
        search.align = self.heading_align.unwrap_or(search.align);
        search.snap = self.heading_snap.map_or(search.snap, f32::to_radians);
        Ok(completer
            .with_heading(mode, search)?
            .with_class_tta(self.class_tta))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_commands_flags_are_consistent() {
        use clap::{Args, Command};
        let commands = [
            super::complete::CompleteArgs::augment_args(Command::new("complete")),
            super::eval::EvalArgs::augment_args(Command::new("eval")),
            super::bench::BenchArgs::augment_args(Command::new("bench")),
            super::shapes::ShapesArgs::augment_args(Command::new("shapes")),
            super::scan::ScanArgs::augment_args(Command::new("scan")),
            super::preview::PreviewArgs::augment_args(Command::new("preview")),
            super::build_db::BuildDbArgs::augment_args(Command::new("build-db")),
            super::merge_db::MergeDbArgs::augment_args(Command::new("merge-db")),
            super::service::ProbeArgs::augment_args(Command::new("probe")),
        ];
        for c in commands {
            c.debug_assert();
        }
    }
}
