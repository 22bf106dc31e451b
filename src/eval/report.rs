//! The evaluation's reports as Markdown tables and the files they are written to
//! (JSON and Markdown), for [`super::evaluate`] and [`super::frames`].

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::{EvalReport, QualityRow, SURFACE_METRICS};
use crate::pipeline::Stage;

impl EvalReport {
    /// The row of `method` and `class`.
    pub fn row(&self, method: &str, class: &str) -> Option<&QualityRow> {
        self.rows
            .iter()
            .find(|r| r.method == method && r.class == class)
    }

    /// The report as Markdown tables.
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Evaluation\n\nDataset `{}`: {} test scans of {} shapes; database of {} shapes; k = {}; \
             floor {} (found and removed in {} scans).\n",
            self.dataset,
            self.scans,
            self.shapes,
            self.database_shapes,
            self.k,
            self.floor,
            self.floors_removed
        );
        let mut classes: Vec<&str> = Vec::new();
        let mut methods: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !classes.contains(&r.class.as_str()) {
                classes.push(&r.class);
            }
            if !methods.contains(&r.method.as_str()) {
                methods.push(&r.method);
            }
        }
        let _ = writeln!(
            s,
            "Surface metrics at 128³ in voxels of 128³ against the test shape's own mesh \
             ({} of {} scans; the rest against the 128³ DF's isosurface at the mesh level); \
             `final` and `epn-unet-class` on the meshes the pipeline returned, `input-only` \
             and `synth-only` on their DFs meshed at the mesh level. Depth metrics from the \
             reproduced frames of {} scans. `fidelity` and `free_violation` are \
             construction checks (see `eval` in the code docs).\n",
            self.truth_mesh_scans, self.scans, self.depth_scans
        );
        let mut tables = vec![
            ("ℓ1 at 128³ (voxels of 128³)".to_string(), "l1_128"),
            ("ℓ1 at 32³ (voxels of 32³)".to_string(), "l1_32"),
        ];
        tables.extend(SURFACE_METRICS.iter().map(|(k, t)| (t.to_string(), *k)));
        for (title, pick) in tables {
            write_table(&mut s, &title, "method", &methods, &classes, |m, c| {
                self.row(m, c).and_then(|r| r.metric(pick))
            });
        }
        let _ = writeln!(s, "## Classification and retrieval\n");
        let _ = writeln!(
            s,
            "| | all | {} |",
            self.classification
                .per_class
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(
            s,
            "|---|---:|{}",
            "---:|".repeat(self.classification.per_class.len())
        );
        for (name, a) in [
            ("classification (partial scan)", &self.classification),
            ("retrieval precision@k (completed scan)", &self.retrieval),
        ] {
            let _ = write!(s, "| {name} | {:.3} |", a.all);
            for c in self.classification.per_class.keys() {
                let _ = write!(
                    s,
                    " {} |",
                    a.per_class.get(c).map_or("–".into(), |v| format!("{v:.3}"))
                );
            }
            let _ = writeln!(s);
        }
        if !self.simplification.is_empty() {
            let _ = writeln!(
                s,
                "\n## Simplification (rows final@N)\n\n| budget | error bound | triangles \
                 before (p50) | after (p50) | error p50 (of the extent) | reached | ms p50 |\n\
                 |---:|---:|---:|---:|---:|---:|---:|"
            );
            for x in &self.simplification {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.0} | {:.0} | {:.4} | {:.0}% | {:.1} |",
                    x.max_triangles,
                    x.max_error,
                    x.median_triangles_before,
                    x.median_triangles_after,
                    x.median_error,
                    100.0 * x.reached,
                    x.median_ms
                );
            }
        }
        let _ = writeln!(s, "\n## Median time per stage (ms)\n");
        let _ = writeln!(s, "| stage | p50 ms |\n|---|---:|");
        let order: Vec<&str> = ["floor"]
            .into_iter()
            .chain(Stage::ALL.iter().map(|s| s.name()))
            .chain(["total"])
            .collect();
        for k in order {
            if let Some(v) = self.timing_ms.get(k) {
                let _ = writeln!(s, "| {k} | {v:.1} |");
            }
        }
        s
    }
}

/// One Markdown table: a `## title`, one row per `rows` entry (first column headed
/// `head`), one column per class, `value(row, class)` in each cell (3 decimals, `–` for
/// none).
pub(super) fn write_table(
    s: &mut String,
    title: &str,
    head: &str,
    rows: &[&str],
    classes: &[&str],
    value: impl Fn(&str, &str) -> Option<f32>,
) {
    use std::fmt::Write;
    let _ = writeln!(s, "## {title}\n");
    let _ = write!(s, "| {head} |");
    for c in classes {
        let _ = write!(s, " {c} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in classes {
        let _ = write!(s, "---:|");
    }
    let _ = writeln!(s);
    for r in rows {
        let _ = write!(s, "| {r} |");
        for c in classes {
            let v = value(r, c).map_or("–".to_string(), |v| format!("{v:.3}"));
            let _ = write!(s, " {v} |");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
}

/// Writes the report as JSON to `path` (and Markdown to `markdown` if given).
pub fn write_report(report: &EvalReport, json: &Path, markdown: Option<&Path>) -> Result<()> {
    write_files(report, &report.to_markdown(), json, markdown)
}

/// Writes `report` as JSON to `json` and `text` to `markdown` if given.
pub(super) fn write_files(
    report: &impl Serialize,
    text: &str,
    json: &Path,
    markdown: Option<&Path>,
) -> Result<()> {
    let body = serde_json::to_string_pretty(report)?;
    std::fs::write(json, body).with_context(|| format!("writing {}", json.display()))?;
    if let Some(md) = markdown {
        std::fs::write(md, text).with_context(|| format!("writing {}", md.display()))?;
    }
    Ok(())
}
