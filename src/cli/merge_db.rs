//! `shapecomplete merge-db`: the N shard folders of a sharded `build-db --shard I/N`
//! joined into one database (the bytes a single build writes). Imports `database`.

use std::path::PathBuf;

use anyhow::Result;

use crate::database;

/// The flags of `merge-db`.
#[derive(clap::Args, Debug)]
pub struct MergeDbArgs {
    /// Output database folder (an existing database there is replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// The shard folders.
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub shards: Vec<PathBuf>,
}

/// Runs `merge-db` and prints what it wrote.
pub fn run(a: &MergeDbArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let r = database::merge_shards(&a.out, &a.shards)?;
    let info = &r.info;
    eprintln!(
        "merged {} shards: {} shapes of {} classes ({} skipped) to {}: {:.1} MiB, {:.1} s",
        r.shards,
        info.shapes.len(),
        info.classes.len(),
        info.skipped.len(),
        a.out.display(),
        info.file_len as f64 / (1 << 20) as f64,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
