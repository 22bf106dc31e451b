//! A classifier to run during training and evaluation: an exported ONNX file (through
//! [`crate::model::ClassifierModel`], exactly what the service runs) or a classifier run
//! directory (the burn model, batched).

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::prelude::*;

use super::checkpoint::{RUN_FILE, load_classifier};
use super::models::Classifier;
use crate::model::{ClassifierModel, INPUT_LEN};

/// A loaded classifier.
pub enum ClassifierSource {
    /// An exported ONNX model.
    Onnx(ClassifierModel),
    /// A trained burn model (inference mode) and its device.
    Burn(Classifier, Device),
}

/// Probabilities and L2-normalised embedding of one input.
pub type Classification = (Vec<f32>, Vec<f32>);

impl ClassifierSource {
    /// Loads an `.onnx` file or a classifier run directory (one with `run.json`).
    /// Returns the source and its class names (when known).
    pub fn load(path: &Path, device: &Device) -> Result<(Self, Option<Vec<String>>)> {
        if path.is_dir() {
            if !path.join(RUN_FILE).exists() {
                bail!(
                    "{} is neither an ONNX file nor a classifier run directory",
                    path.display()
                );
            }
            let (state, model) = load_classifier(path, device)?;
            Ok((
                ClassifierSource::Burn(model.valid(), device.clone()),
                Some(state.classes),
            ))
        } else {
            let m = ClassifierModel::load(path)
                .with_context(|| format!("loading classifier {}", path.display()))?;
            let classes = m.classes().map(|c| c.to_vec());
            Ok((ClassifierSource::Onnx(m), classes))
        }
    }

    /// Number of classes.
    pub fn n_classes(&self) -> usize {
        match self {
            ClassifierSource::Onnx(m) => m.n_classes(),
            ClassifierSource::Burn(m, _) => m.config.n_classes,
        }
    }

    /// Classifies encoded 2×32³ inputs (each [`INPUT_LEN`] values).
    pub fn classify(&self, inputs: &[Vec<f32>]) -> Result<Vec<Classification>> {
        match self {
            ClassifierSource::Onnx(m) => {
                inputs.iter().map(|i| Ok(m.classify_encoded(i)?)).collect()
            }
            ClassifierSource::Burn(m, device) => {
                let n = inputs.len();
                if n == 0 {
                    return Ok(Vec::new());
                }
                let mut flat = Vec::with_capacity(n * INPUT_LEN);
                for i in inputs {
                    if i.len() != INPUT_LEN {
                        bail!(
                            "classifier input has {} values, expected {INPUT_LEN}",
                            i.len()
                        );
                    }
                    flat.extend_from_slice(i);
                }
                let x = Tensor::<5>::from_data(TensorData::new(flat, [n, 2, 32, 32, 32]), device);
                let out = m.forward(x);
                let p = to_vec(out.probabilities())?;
                let e = to_vec(out.normalized_embedding())?;
                let (pc, ec) = (p.len() / n, e.len() / n);
                Ok((0..n)
                    .map(|k| {
                        (
                            p[k * pc..(k + 1) * pc].to_vec(),
                            e[k * ec..(k + 1) * ec].to_vec(),
                        )
                    })
                    .collect())
            }
        }
    }
}

/// A tensor's values as `f32`.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    t.into_data()
        .try_into_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("reading tensor data: {e:?}"))
}
