//! tract-onnx inference for the two exported networks: the 3D-EPN (`epn.onnx`) and the
//! 3D classifier (`classifier.onnx`). Each wrapper builds one optimized, batch-1 runnable
//! plan at load time; a call spawns a fresh execution state, so a model is `Send + Sync`
//! and can be shared across threads behind an `Arc`.
//!
//! # Network interface (the contract with `shapecomplete-train export`)
//!
//! * Tensor layout `[N, C, Z, Y, X]`: a grid's x-fastest data
//!   (`index = (z * Y + y) * X + x`) is exactly the row-major data of one channel, so
//!   channels are copied without any transposition.
//! * Input `input` `[1, 2, 32, 32, 32]`: channel 0 = `min(|sdf|, 3)`, channel 1 = known
//!   flag (+1 known, −1 unknown) — [`encode_partial`]. A complete DF given to the
//!   classifier is "all known": channel 0 = `min(df, 3)`, channel 1 = +1 —
//!   [`encode_complete`].
//! * EPN: optional second input `class_probs` `[1, n_classes]` (the `epn-unet-class`
//!   variant); output `df_log` `[1, 1, 32, 32, 32]` = `ln(df + 1)`.
//! * Classifier: outputs `probabilities` `[1, n_classes]` (softmax) and `embedding`
//!   `[1, E]` (L2-normalised).
//! * Metadata (`metadata_props`): [`meta::KIND`], [`meta::VARIANT`], [`meta::CLASSES`]
//!   (JSON list of class names, the order of the class vector), [`meta::WIDTH`].

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use prost::Message;
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::conventions::{
    COARSE_DIM, TRUNCATION, input_distance, input_known_flag, is_known, log_to_df,
};
use crate::grid::Grid;

pub mod onnx_build;
mod profile;
mod rewrite;
pub use profile::{NodeTime, Profile};

/// Tensor names of the exported graphs.
pub mod names {
    /// The 2×32³ network input.
    pub const INPUT: &str = "input";
    /// The EPN's class-probability input (`epn-unet-class`).
    pub const CLASS_PROBS: &str = "class_probs";
    /// The EPN's output, `ln(df + 1)`.
    pub const DF_LOG: &str = "df_log";
    /// The classifier's softmax output.
    pub const PROBABILITIES: &str = "probabilities";
    /// The classifier's L2-normalised embedding output.
    pub const EMBEDDING: &str = "embedding";
}

/// Keys of the ONNX `metadata_props` written by the exporter.
pub mod meta {
    /// `"epn"` or `"classifier"`.
    pub const KIND: &str = "shapecomplete.kind";
    /// EPN variant: `"epn"`, `"epn-unet"` or `"epn-unet-class"`.
    pub const VARIANT: &str = "shapecomplete.variant";
    /// JSON list of the class names (index = class id).
    pub const CLASSES: &str = "shapecomplete.classes";
    /// Base channel width of the network.
    pub const WIDTH: &str = "shapecomplete.width";
}

/// Voxels in one 32³ grid.
pub const GRID_VOXELS: usize = COARSE_DIM * COARSE_DIM * COARSE_DIM;
/// Values in one network input (2 channels × 32³).
pub const INPUT_LEN: usize = 2 * GRID_VOXELS;

/// Errors loading or running a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The model file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a valid ONNX model.
    #[error("not a valid ONNX model: {0}")]
    Decode(String),
    /// The ONNX graph does not have the interface this crate expects.
    #[error("unexpected model interface: {0}")]
    Interface(String),
    /// tract failed to build or run the plan.
    #[error("tract: {0}")]
    Tract(String),
    /// A grid given to a model does not have the expected dims.
    #[error("{what} has dims {got:?}; the networks take 32³ grids")]
    Dims {
        /// Which grid.
        what: &'static str,
        /// Its dims.
        got: [usize; 3],
    },
    /// A flat input has the wrong length.
    #[error("{what} has {got} values, expected {expected}")]
    Length {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// The class probabilities contain NaN or infinite values.
    #[error("class probabilities must be finite")]
    NonFinite,
}

fn tract_err(e: impl std::fmt::Display) -> ModelError {
    ModelError::Tract(format!("{e:#}"))
}

fn check_dims(what: &'static str, g: &Grid<f32>) -> Result<(), ModelError> {
    if g.dims() != [COARSE_DIM; 3] {
        return Err(ModelError::Dims {
            what,
            got: g.dims(),
        });
    }
    Ok(())
}

/// The 2×32³ network input of a partial scan (TSDF): channel 0 = `min(|sdf|, 3)`,
/// channel 1 = known flag. Layout `[C, Z, Y, X]`, see the module docs.
pub fn encode_partial(sdf: &Grid<f32>) -> Result<Vec<f32>, ModelError> {
    check_dims("partial scan", sdf)?;
    let mut out = vec![0.0f32; INPUT_LEN];
    let (d, k) = out.split_at_mut(GRID_VOXELS);
    for ((dv, kv), &s) in d.iter_mut().zip(k.iter_mut()).zip(sdf.data()) {
        *dv = input_distance(s);
        *kv = input_known_flag(s);
    }
    Ok(out)
}

/// The 2×32³ network input of a complete DF, "all known": channel 0 = `min(df, 3)`
/// (NaN and negative values read as 3 and 0), channel 1 = +1.
pub fn encode_complete(df: &Grid<f32>) -> Result<Vec<f32>, ModelError> {
    check_dims("distance field", df)?;
    let mut out = vec![1.0f32; INPUT_LEN];
    for (dv, &v) in out[..GRID_VOXELS].iter_mut().zip(df.data()) {
        *dv = if v.is_nan() {
            TRUNCATION
        } else {
            v.clamp(0.0, TRUNCATION)
        };
    }
    Ok(out)
}

/// The completed DF of a scan: the input's distances where the scan observed the
/// voxel (`min(|sdf|, 3)`), the prediction where it did not. The EPN is trained with a
/// loss on unknown voxels only (paper §5: known voxels "are enforced to match up the
/// input"), so its raw output in known voxels is not meaningful on its own.
pub fn compose_prediction(sdf: &Grid<f32>, pred: &Grid<f32>) -> Result<Grid<f32>, ModelError> {
    check_dims("partial scan", sdf)?;
    check_dims("prediction", pred)?;
    let data = sdf
        .data()
        .iter()
        .zip(pred.data())
        .map(|(&s, &p)| if is_known(s) { input_distance(s) } else { p })
        .collect();
    Ok(Grid::from_vec(sdf.dims(), data).expect("same dims"))
}

/// A decoded, checked ONNX graph ready for tract.
struct Loaded {
    plan: Arc<TypedRunnableModel>,
    inputs: Vec<(String, Vec<usize>)>,
    outputs: Vec<(String, Vec<usize>)>,
    metadata: BTreeMap<String, String>,
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, ModelError> {
    std::fs::read(path).map_err(|source| ModelError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn value_shape(v: &pb::ValueInfoProto) -> Result<Vec<usize>, ModelError> {
    use pb::tensor_shape_proto::dimension::Value;
    let Some(pb::type_proto::Value::TensorType(t)) =
        v.r#type.as_ref().and_then(|t| t.value.as_ref())
    else {
        return Err(ModelError::Interface(format!(
            "{:?} is not a tensor",
            v.name
        )));
    };
    let shape = t.shape.as_ref().map(|s| s.dim.as_slice()).unwrap_or(&[]);
    shape
        .iter()
        .enumerate()
        .map(|(i, d)| match d.value {
            Some(Value::DimValue(n)) if n > 0 => Ok(n as usize),
            // A symbolic or missing batch dimension is fixed to 1.
            _ if i == 0 => Ok(1),
            _ => Err(ModelError::Interface(format!(
                "{:?} has a non-constant dimension {i}",
                v.name
            ))),
        })
        .collect()
}

/// Which graph tract plans: the file's own, or the same function rewritten for speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GraphForm {
    /// Strided `ConvTranspose` nodes as phase convolutions and an interleave (the
    /// module `rewrite`: the same outputs, faster in tract); what the service runs.
    #[default]
    Rewritten,
    /// The graph exactly as the file has it.
    AsExported,
}

fn load(bytes: &[u8], form: GraphForm) -> Result<Loaded, ModelError> {
    let mut proto = pb::ModelProto::decode(bytes).map_err(|e| ModelError::Decode(e.to_string()))?;
    if form == GraphForm::Rewritten {
        rewrite::phase_deconvolutions(&mut proto)?;
    }
    let graph = proto
        .graph
        .as_ref()
        .ok_or_else(|| ModelError::Decode("no graph".into()))?;
    let init: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let mut inputs = Vec::new();
    for v in graph
        .input
        .iter()
        .filter(|v| !init.contains(v.name.as_str()))
    {
        inputs.push((v.name.clone(), value_shape(v)?));
    }
    let mut outputs = Vec::new();
    for v in &graph.output {
        outputs.push((v.name.clone(), value_shape(v)?));
    }
    let metadata = proto
        .metadata_props
        .iter()
        .map(|e| (e.key.clone(), e.value.clone()))
        .collect();
    let mut model = tract_onnx::onnx()
        .model_for_proto_model(&proto)
        .map_err(tract_err)?;
    for (i, (_, shape)) in inputs.iter().enumerate() {
        let fact: InferenceFact = f32::fact(shape.as_slice()).into();
        model = model.with_input_fact(i, fact).map_err(tract_err)?;
    }
    let plan = model
        .into_optimized()
        .map_err(tract_err)?
        .into_runnable()
        .map_err(tract_err)?;
    Ok(Loaded {
        plan,
        inputs,
        outputs,
        metadata,
    })
}

/// The plan's input values: each `(shape, data)` copied into a tensor.
fn tensors(inputs: &[(&[usize], &[f32])]) -> Result<TVec<TValue>, ModelError> {
    inputs
        .iter()
        .map(|&(shape, data)| {
            Ok(Tensor::from_shape(shape, data)
                .map_err(tract_err)?
                .into_tvalue())
        })
        .collect()
}

fn outputs(out: TVec<TValue>) -> Result<Vec<Vec<f32>>, ModelError> {
    out.iter()
        .map(|t| {
            Ok(t.to_plain_array_view::<f32>()
                .map_err(tract_err)?
                .iter()
                .copied()
                .collect())
        })
        .collect()
}

fn run(
    plan: &Arc<TypedRunnableModel>,
    inputs: &[(&[usize], &[f32])],
) -> Result<Vec<Vec<f32>>, ModelError> {
    outputs(plan.run(tensors(inputs)?).map_err(tract_err)?)
}

fn parse_classes(metadata: &BTreeMap<String, String>) -> Result<Option<Vec<String>>, ModelError> {
    match metadata.get(meta::CLASSES) {
        None => Ok(None),
        Some(s) => serde_json::from_str(s)
            .map(Some)
            .map_err(|e| ModelError::Interface(format!("metadata {}: {e}", meta::CLASSES))),
    }
}

fn expect_shape(what: &str, got: &[usize], expected: &[usize]) -> Result<(), ModelError> {
    if got != expected {
        return Err(ModelError::Interface(format!(
            "{what} has shape {got:?}, expected {expected:?}"
        )));
    }
    Ok(())
}

const INPUT_SHAPE: [usize; 5] = [1, 2, COARSE_DIM, COARSE_DIM, COARSE_DIM];
const OUTPUT_SHAPE: [usize; 5] = [1, 1, COARSE_DIM, COARSE_DIM, COARSE_DIM];

/// The 3D-EPN: partial scan (+ class probabilities) → complete 32³ DF.
pub struct EpnModel {
    plan: Arc<TypedRunnableModel>,
    n_class_inputs: usize,
    classes: Option<Vec<String>>,
    metadata: BTreeMap<String, String>,
}

impl std::fmt::Debug for EpnModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpnModel")
            .field("n_class_inputs", &self.n_class_inputs)
            .field("metadata", &self.metadata)
            .finish()
    }
}

impl EpnModel {
    /// Loads an `epn.onnx` and builds its batch-1 plan.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::load_as(path, GraphForm::default())
    }

    /// [`load`](Self::load) with the plan built from the given form of the graph.
    pub fn load_as(path: impl AsRef<Path>, form: GraphForm) -> Result<Self, ModelError> {
        Self::from_bytes_as(&read_bytes(path.as_ref())?, form)
    }

    /// Builds the plan from the bytes of an ONNX model.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        Self::from_bytes_as(bytes, GraphForm::default())
    }

    /// [`from_bytes`](Self::from_bytes) with the plan built from the given form.
    pub fn from_bytes_as(bytes: &[u8], form: GraphForm) -> Result<Self, ModelError> {
        let l = load(bytes, form)?;
        let n_class_inputs = match l.inputs.as_slice() {
            [(a, s)] if a == names::INPUT => {
                expect_shape(names::INPUT, s, &INPUT_SHAPE)?;
                0
            }
            [(a, s), (b, c)] if a == names::INPUT && b == names::CLASS_PROBS => {
                expect_shape(names::INPUT, s, &INPUT_SHAPE)?;
                match c.as_slice() {
                    [1, n] if *n > 0 => *n,
                    _ => {
                        return Err(ModelError::Interface(format!(
                            "class_probs has shape {c:?}"
                        )));
                    }
                }
            }
            other => {
                let names: Vec<&str> = other.iter().map(|(n, _)| n.as_str()).collect();
                return Err(ModelError::Interface(format!(
                    "EPN inputs are {names:?}, expected [\"input\"] or [\"input\", \"class_probs\"]"
                )));
            }
        };
        match l.outputs.as_slice() {
            [(o, s)] if o == names::DF_LOG => expect_shape(names::DF_LOG, s, &OUTPUT_SHAPE)?,
            _ => {
                return Err(ModelError::Interface(
                    "EPN output must be one \"df_log\"".into(),
                ));
            }
        }
        let classes = parse_classes(&l.metadata)?;
        Ok(EpnModel {
            plan: l.plan,
            n_class_inputs,
            classes,
            metadata: l.metadata,
        })
    }

    /// Length of the class vector the model takes (0: a variant without class input).
    pub fn class_inputs(&self) -> usize {
        self.n_class_inputs
    }

    /// Class names from the model's metadata, when present.
    pub fn classes(&self) -> Option<&[String]> {
        self.classes.as_deref()
    }

    /// The ONNX metadata (see [`meta`]).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// Completes a partial 32³ scan: returns the DF (`exp(x) − 1`, clamped to `[0, 3]`).
    /// `class_probs` must have [`class_inputs`](Self::class_inputs) finite values for the
    /// class variant; models without class input ignore it.
    pub fn predict(&self, sdf: &Grid<f32>, class_probs: &[f32]) -> Result<Grid<f32>, ModelError> {
        let input = encode_partial(sdf)?;
        let out = self.predict_log(&input, class_probs)?;
        let df = out.into_iter().map(log_to_df).collect();
        Ok(Grid::from_vec([COARSE_DIM; 3], df).expect("32³ output"))
    }

    /// The raw network output `ln(df + 1)` (32³ values) for an encoded input
    /// ([`encode_partial`]).
    pub fn predict_log(&self, input: &[f32], class_probs: &[f32]) -> Result<Vec<f32>, ModelError> {
        let mut out = outputs(
            self.plan
                .run(self.input_tensors(input, class_probs)?)
                .map_err(tract_err)?,
        )?;
        let df = out
            .pop()
            .ok_or_else(|| ModelError::Tract("no output".into()))?;
        if df.len() != GRID_VOXELS {
            return Err(ModelError::Tract(format!("output has {} values", df.len())));
        }
        Ok(df)
    }

    /// The plan's inputs for an encoded input and class vector, checked.
    fn input_tensors(
        &self,
        input: &[f32],
        class_probs: &[f32],
    ) -> Result<TVec<TValue>, ModelError> {
        check_input(input)?;
        let class_shape = [1, self.n_class_inputs];
        let mut inputs: Vec<(&[usize], &[f32])> = vec![(&INPUT_SHAPE, input)];
        if self.n_class_inputs > 0 {
            if class_probs.len() != self.n_class_inputs {
                return Err(ModelError::Length {
                    what: "class probabilities",
                    expected: self.n_class_inputs,
                    got: class_probs.len(),
                });
            }
            if class_probs.iter().any(|v| !v.is_finite()) {
                return Err(ModelError::NonFinite);
            }
            inputs.push((&class_shape, class_probs));
        }
        tensors(&inputs)
    }
}

fn check_input(input: &[f32]) -> Result<(), ModelError> {
    if input.len() != INPUT_LEN {
        return Err(ModelError::Length {
            what: "input",
            expected: INPUT_LEN,
            got: input.len(),
        });
    }
    Ok(())
}

/// The 3D classifier: 32³ grid → class probabilities and a retrieval embedding.
pub struct ClassifierModel {
    plan: Arc<TypedRunnableModel>,
    n_classes: usize,
    embedding_dim: usize,
    classes: Option<Vec<String>>,
    metadata: BTreeMap<String, String>,
}

impl std::fmt::Debug for ClassifierModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClassifierModel")
            .field("n_classes", &self.n_classes)
            .field("embedding_dim", &self.embedding_dim)
            .field("metadata", &self.metadata)
            .finish()
    }
}

impl ClassifierModel {
    /// Loads a `classifier.onnx` and builds its batch-1 plan.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::load_as(path, GraphForm::default())
    }

    /// [`load`](Self::load) with the plan built from the given form of the graph.
    pub fn load_as(path: impl AsRef<Path>, form: GraphForm) -> Result<Self, ModelError> {
        Self::from_bytes_as(&read_bytes(path.as_ref())?, form)
    }

    /// Builds the plan from the bytes of an ONNX model.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        Self::from_bytes_as(bytes, GraphForm::default())
    }

    /// [`from_bytes`](Self::from_bytes) with the plan built from the given form.
    pub fn from_bytes_as(bytes: &[u8], form: GraphForm) -> Result<Self, ModelError> {
        let l = load(bytes, form)?;
        match l.inputs.as_slice() {
            [(a, s)] if a == names::INPUT => expect_shape(names::INPUT, s, &INPUT_SHAPE)?,
            _ => {
                return Err(ModelError::Interface(
                    "classifier input must be one \"input\"".into(),
                ));
            }
        }
        let (n_classes, embedding_dim) = match l.outputs.as_slice() {
            [(p, ps), (e, es)] if p == names::PROBABILITIES && e == names::EMBEDDING => {
                match (ps.as_slice(), es.as_slice()) {
                    ([1, n], [1, d]) if *n > 0 && *d > 0 => (*n, *d),
                    _ => {
                        return Err(ModelError::Interface(format!(
                            "classifier outputs have shapes {ps:?} and {es:?}"
                        )));
                    }
                }
            }
            _ => {
                return Err(ModelError::Interface(
                    "classifier outputs must be \"probabilities\" and \"embedding\"".into(),
                ));
            }
        };
        let classes = parse_classes(&l.metadata)?;
        if let Some(c) = &classes
            && c.len() != n_classes
        {
            return Err(ModelError::Interface(format!(
                "metadata names {} classes but the model has {n_classes}",
                c.len()
            )));
        }
        Ok(ClassifierModel {
            plan: l.plan,
            n_classes,
            embedding_dim,
            classes,
            metadata: l.metadata,
        })
    }

    /// Number of classes.
    pub fn n_classes(&self) -> usize {
        self.n_classes
    }

    /// Length of the embedding.
    pub fn embedding_dim(&self) -> usize {
        self.embedding_dim
    }

    /// Class names from the model's metadata, when present.
    pub fn classes(&self) -> Option<&[String]> {
        self.classes.as_deref()
    }

    /// The ONNX metadata (see [`meta`]).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// Classifies a 32³ grid: a partial scan (TSDF, `complete = false`) or a complete DF
    /// such as the EPN's prediction (`complete = true`). Returns the class probabilities
    /// and the L2-normalised embedding.
    pub fn classify(
        &self,
        grid: &Grid<f32>,
        complete: bool,
    ) -> Result<(Vec<f32>, Vec<f32>), ModelError> {
        let input = if complete {
            encode_complete(grid)?
        } else {
            encode_partial(grid)?
        };
        self.classify_encoded(&input)
    }

    /// [`classify`](Self::classify) on an already encoded 2×32³ input.
    pub fn classify_encoded(&self, input: &[f32]) -> Result<(Vec<f32>, Vec<f32>), ModelError> {
        check_input(input)?;
        let mut out = run(&self.plan, &[(&INPUT_SHAPE, input)])?;
        if out.len() != 2 || out[0].len() != self.n_classes || out[1].len() != self.embedding_dim {
            return Err(ModelError::Tract("unexpected output sizes".into()));
        }
        let emb = out.pop().expect("two outputs");
        let probs = out.pop().expect("two outputs");
        Ok((probs, emb))
    }
}

#[cfg(test)]
mod tests;
