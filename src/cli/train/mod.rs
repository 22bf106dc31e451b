//! The command bodies of `shapecomplete-train` (feature `train`): datasets
//! ([`dataset`]: `dataset`, `merge-datasets`, `synthetic-dataset`), training
//! ([`fit`]: `train-classifier`, `train-epn`; [`bench`]: `bench-train`) and the trained
//! runs ([`export`]: `export`, `report`), each with its `clap` flags and one `run`
//! function, plus the binary's error line ([`describe`]). Imports `train`, `datagen`, `dataset`, `shard` and
//! `sources::split`.

pub mod bench;
pub mod dataset;
pub mod export;
pub mod fit;

/// The error and its causes on one line, skipping causes whose text an outer message
/// already contains (many errors print their source themselves).
pub fn describe(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if !out.contains(&s) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&s);
        }
    }
    out
}
