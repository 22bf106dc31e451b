//! The paper's evaluation metrics (docs/design.md §2 "Evaluation", paper Tables 1–2).
//!
//! * [`l1_error`]: for one shape, the mean of `|gt − pred|` over the voxels that were
//!   unknown in the partial input and where `gt < 2.5` or `pred < 2.5`, with both
//!   distances clamped to `[0, truncation]`. The input may be coarser than the DFs by an
//!   integer factor (the 128³ variant looks the known flag up at `voxel / 4`).
//! * [`MeanByClass`]: the mean over shapes, per class and overall.
//! * [`nearest_neighbours`] / [`retrieval_precision`]: the retrieval accuracy of Table 2
//!   (the share of the top-k retrieved database shapes whose class is the query's).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::conventions::{EVAL_BAND, TRUNCATION, is_known};
use crate::grid::Grid;

/// Errors of the metric functions: inconsistent inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    /// Ground truth and prediction have different dims.
    #[error("ground truth dims {gt:?} differ from prediction dims {pred:?}")]
    PredictionDims {
        /// Ground-truth dims.
        gt: [usize; 3],
        /// Prediction dims.
        pred: [usize; 3],
    },
    /// The DF dims are not one integer multiple of the input dims on every axis.
    #[error("DF dims {df:?} are not one integer multiple of the input dims {input:?}")]
    InputDims {
        /// Input (partial scan) dims.
        input: [usize; 3],
        /// DF dims.
        df: [usize; 3],
    },
    /// A ground-truth or predicted distance is NaN.
    #[error("{what} has a NaN distance at index {index}")]
    NaN {
        /// "ground truth" or "prediction".
        what: &'static str,
        /// Linear index of the voxel.
        index: usize,
    },
}

/// The ℓ1 completion error of one shape (see the module docs), or `None` when the inputs
/// are inconsistent (see [`try_l1_error`] for the reason) or when no voxel falls in the
/// evaluated band (a fully known input, or an empty shape predicted empty).
pub fn l1_error(input_sdf: &Grid<f32>, gt_df: &Grid<f32>, pred_df: &Grid<f32>) -> Option<f32> {
    try_l1_error(input_sdf, gt_df, pred_df).ok().flatten()
}

/// [`l1_error`] with the reason for a failure: `Err` for inconsistent dims or NaN
/// distances, `Ok(None)` when no voxel is evaluated.
pub fn try_l1_error(
    input_sdf: &Grid<f32>,
    gt_df: &Grid<f32>,
    pred_df: &Grid<f32>,
) -> Result<Option<f32>, MetricError> {
    let dims = gt_df.dims();
    if pred_df.dims() != dims {
        return Err(MetricError::PredictionDims {
            gt: dims,
            pred: pred_df.dims(),
        });
    }
    let idims = input_sdf.dims();
    let factor = if idims[0] > 0 { dims[0] / idims[0] } else { 0 };
    if factor == 0 || (0..3).any(|a| idims[a] * factor != dims[a]) {
        return Err(MetricError::InputDims {
            input: idims,
            df: dims,
        });
    }
    let (gt, pred) = (gt_df.data(), pred_df.data());
    let mut sum = 0.0f64;
    let mut count = 0usize;
    let mut i = 0usize;
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let known = is_known(*input_sdf.get(x / factor, y / factor, z / factor));
                let (g, p) = (gt[i], pred[i]);
                if g.is_nan() {
                    return Err(MetricError::NaN {
                        what: "ground truth",
                        index: i,
                    });
                }
                if p.is_nan() {
                    return Err(MetricError::NaN {
                        what: "prediction",
                        index: i,
                    });
                }
                i += 1;
                if known {
                    continue;
                }
                let g = g.clamp(0.0, TRUNCATION);
                let p = p.clamp(0.0, TRUNCATION);
                if g < EVAL_BAND || p < EVAL_BAND {
                    sum += (g - p).abs() as f64;
                    count += 1;
                }
            }
        }
    }
    Ok((count > 0).then(|| (sum / count as f64) as f32))
}

/// Running means of a per-shape value, per class and overall (the overall mean is over
/// all shapes, not over the class means).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanByClass {
    sums: BTreeMap<String, (f64, usize)>,
}

impl MeanByClass {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one shape's value.
    pub fn add(&mut self, class: &str, value: f32) {
        let e = self.sums.entry(class.to_string()).or_insert((0.0, 0));
        e.0 += value as f64;
        e.1 += 1;
    }

    /// The mean of a class, `None` when it has no values.
    pub fn class_mean(&self, class: &str) -> Option<f32> {
        self.sums.get(class).map(|(s, n)| (*s / *n as f64) as f32)
    }

    /// `(class, mean, count)` for every class with values, in name order.
    pub fn per_class(&self) -> Vec<(String, f32, usize)> {
        self.sums
            .iter()
            .map(|(c, (s, n))| (c.clone(), (*s / *n as f64) as f32, *n))
            .collect()
    }

    /// The mean over all values, `None` when empty.
    pub fn overall(&self) -> Option<f32> {
        let (s, n) = self
            .sums
            .values()
            .fold((0.0, 0), |a, v| (a.0 + v.0, a.1 + v.1));
        (n > 0).then(|| (s / n as f64) as f32)
    }

    /// Number of values added.
    pub fn count(&self) -> usize {
        self.sums.values().map(|v| v.1).sum()
    }
}

/// Indices of the `k` rows of `database` (row-major, `dim` values per row) nearest to
/// `query` in Euclidean distance, nearest first (ties by index). Fewer when the database
/// has fewer rows. Brute force: meant for evaluation, not for serving.
pub fn nearest_neighbours(query: &[f32], database: &[f32], dim: usize, k: usize) -> Vec<usize> {
    if dim == 0 || query.len() != dim {
        return Vec::new();
    }
    let mut d: Vec<(f32, usize)> = database
        .chunks_exact(dim)
        .enumerate()
        .map(|(i, row)| {
            let s: f32 = row.iter().zip(query).map(|(a, b)| (a - b) * (a - b)).sum();
            (if s.is_nan() { f32::INFINITY } else { s }, i)
        })
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    d.into_iter().take(k).map(|(_, i)| i).collect()
}

/// The share of `retrieved` classes equal to `query_class` (0 when nothing was retrieved).
pub fn retrieval_precision(query_class: usize, retrieved: &[usize]) -> f32 {
    if retrieved.is_empty() {
        return 0.0;
    }
    retrieved.iter().filter(|&&c| c == query_class).count() as f32 / retrieved.len() as f32
}

/// Index of the largest value (first on ties), `None` for an empty slice or NaN.
pub fn argmax(values: &[f32]) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, &v) in values.iter().enumerate() {
        if v.is_nan() {
            return None;
        }
        if best.is_none_or(|(_, b)| v > b) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn l1_counts_only_unknown_voxels_in_the_band() {
        // 2×1×1 input: voxel 0 known, voxel 1 unknown.
        let input = Grid::from_vec([2, 1, 1], vec![0.5, f32::NEG_INFINITY]).unwrap();
        let gt = Grid::from_vec([2, 1, 1], vec![0.0, 1.0]).unwrap();
        let pred = Grid::from_vec([2, 1, 1], vec![3.0, 1.5]).unwrap();
        // Only voxel 1 counts: |1 − 1.5| = 0.5 (the known voxel's error 3 is ignored).
        assert_eq!(l1_error(&input, &gt, &pred), Some(0.5));
        // Outside the band on both sides: not counted.
        let gt = Grid::from_vec([2, 1, 1], vec![0.0, 2.6]).unwrap();
        let pred = Grid::from_vec([2, 1, 1], vec![0.0, 2.9]).unwrap();
        assert_eq!(l1_error(&input, &gt, &pred), None);
        // In the band on one side only, clamped at the truncation: |3 − 0.5| = 2.5.
        let gt = Grid::from_vec([2, 1, 1], vec![0.0, 7.0]).unwrap();
        let pred = Grid::from_vec([2, 1, 1], vec![0.0, 0.5]).unwrap();
        assert_eq!(l1_error(&input, &gt, &pred), Some(2.5));
        // Negative predictions are clamped to 0.
        let gt = Grid::from_vec([2, 1, 1], vec![0.0, 1.0]).unwrap();
        let pred = Grid::from_vec([2, 1, 1], vec![0.0, -4.0]).unwrap();
        assert_eq!(l1_error(&input, &gt, &pred), Some(1.0));
    }

    #[test]
    fn l1_mean_over_several_voxels() {
        // 4³ input: the half z >= 2 unknown.
        let mut input = Grid::cube(4, 1.0f32);
        let mut gt = Grid::cube(4, 3.0f32);
        let mut pred = Grid::cube(4, 3.0f32);
        for z in 2..4 {
            for y in 0..4 {
                for x in 0..4 {
                    *input.get_mut(x, y, z) = f32::NEG_INFINITY;
                }
            }
        }
        // Known region errors must not count.
        *pred.get_mut(0, 0, 0) = 0.0;
        // Unknown region: two voxels in the band with errors 1 and 0.5.
        *gt.get_mut(1, 1, 2) = 1.0;
        *pred.get_mut(1, 1, 2) = 2.0;
        *gt.get_mut(3, 3, 3) = 0.5;
        *pred.get_mut(3, 3, 3) = 1.0;
        assert_eq!(l1_error(&input, &gt, &pred), Some(0.75));
    }

    #[test]
    fn l1_at_128_looks_up_the_known_flag_at_voxel_over_4() {
        // 2³ input, 8³ DFs (factor 4): input voxel (1, 0, 0) unknown, rest known.
        let mut input = Grid::cube(2, 0.5f32);
        *input.get_mut(1, 0, 0) = -2.0;
        let gt = Grid::cube(8, 1.0f32);
        let mut pred = Grid::cube(8, 1.0f32);
        // Errors of 1 everywhere in the fine block x 4..8, y 0..4, z 0..4 (64 voxels) and
        // of 2 in one voxel outside it (known: ignored).
        for z in 0..4 {
            for y in 0..4 {
                for x in 4..8 {
                    *pred.get_mut(x, y, z) = 2.0;
                }
            }
        }
        *pred.get_mut(3, 0, 0) = 3.0;
        assert_eq!(l1_error(&input, &gt, &pred), Some(1.0));
        // Half of the unknown block exact: mean 0.5.
        for z in 0..4 {
            for y in 0..2 {
                for x in 4..8 {
                    *pred.get_mut(x, y, z) = 1.0;
                }
            }
        }
        assert_eq!(l1_error(&input, &gt, &pred), Some(0.5));
    }

    #[test]
    fn l1_rejects_inconsistent_inputs() {
        let input = Grid::cube(3, -5.0f32);
        let g = Grid::cube(8, 1.0f32);
        assert!(matches!(
            try_l1_error(&input, &g, &g),
            Err(MetricError::InputDims { .. })
        ));
        let input = Grid::cube(4, -5.0f32);
        let p = Grid::cube(4, 1.0f32);
        assert!(matches!(
            try_l1_error(&input, &g, &p),
            Err(MetricError::PredictionDims { .. })
        ));
        let mut p = g.clone();
        *p.get_mut(1, 1, 1) = f32::NAN;
        let e = try_l1_error(&input, &g, &p).unwrap_err();
        assert_eq!(
            e,
            MetricError::NaN {
                what: "prediction",
                index: g.index(1, 1, 1)
            }
        );
        assert_eq!(l1_error(&input, &g, &p), None);
        assert_eq!(try_l1_error(&input, &g, &g), Ok(Some(0.0)));
    }

    #[test]
    fn means_by_class_and_overall() {
        let mut m = MeanByClass::new();
        m.add("chair", 1.0);
        m.add("chair", 2.0);
        m.add("car", 0.0);
        assert_eq!(m.class_mean("chair"), Some(1.5));
        assert_eq!(m.class_mean("boat"), None);
        assert_eq!(m.overall(), Some(1.0));
        assert_eq!(m.count(), 3);
        let pc = m.per_class();
        assert_eq!(pc[0], ("car".to_string(), 0.0, 1));
        assert_eq!(pc[1], ("chair".to_string(), 1.5, 2));
        assert_eq!(MeanByClass::new().overall(), None);
    }

    #[test]
    fn nearest_neighbours_and_precision() {
        let db = [0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 5.0, 5.0];
        assert_eq!(nearest_neighbours(&[0.9, 0.1], &db, 2, 3), vec![1, 0, 2]);
        assert_eq!(nearest_neighbours(&[0.9, 0.1], &db, 2, 10).len(), 4);
        assert!(nearest_neighbours(&[0.9], &db, 2, 3).is_empty());
        assert!((retrieval_precision(1, &[1, 0, 1]) - 2.0 / 3.0).abs() < 1e-6);
        assert_eq!(retrieval_precision(1, &[]), 0.0);
        assert_eq!(argmax(&[0.1, 0.7, 0.7, 0.2]), Some(1));
        assert_eq!(argmax(&[]), None);
        assert_eq!(argmax(&[0.1, f32::NAN]), None);
    }
}
