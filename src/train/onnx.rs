//! ONNX export of the trained networks, built directly from tract's prost types (burn's
//! own exporter does not handle 3D convolutions), and the parity check that gates it.
//!
//! Graph facts: opset 17, IR version 8, weights as `raw_data` initializers, batch
//! dimension 1, batch norm as `BatchNormalization` in inference mode (running
//! statistics), `ConvTranspose` with explicit `pads` and no `output_shape`, no
//! `value_info`. Node by node the graph mirrors [`Epn::forward`] and
//! [`Classifier::forward`]; the tensor interface is documented in [`crate::model`].
//!
//! An export is written only when tract's outputs on a set of inputs match burn's
//! inference-mode forward pass within [`PARITY_TOLERANCE`] (max |diff|).

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::module::Param;
use burn::nn::conv::{Conv3d, ConvTranspose3d};
use burn::nn::{BatchNorm, Linear};
use burn::prelude::*;
use prost::Message;
use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;

use super::checkpoint::{Network, RunState, load_classifier, load_epn};
use super::classifier_source::{ClassifierSource, to_vec};
use super::data::{Augment, Sample, complete_samples, sample_input, scan_samples};
use super::models::{Classifier, ConvBlock, EMBEDDING_EPS, Epn};
use super::synthetic::synthetic_shape;
use crate::dataset::{Manifest, Split};
use crate::model::onnx_build::{attr_float, attr_int, attr_ints};
use crate::model::{ClassifierModel, EpnModel, GRID_VOXELS, INPUT_LEN, meta, names};
use crate::rng::Rng;
use crate::temp_file;

/// Largest accepted |tract − burn| over all outputs and check inputs.
pub const PARITY_TOLERANCE: f32 = 1e-4;
/// ONNX operator set of the exported graphs.
pub const OPSET: i64 = 17;
/// ONNX IR version of the exported files.
pub const IR_VERSION: i64 = 8;

/// The outcome of a parity check.
#[derive(Debug, Clone, PartialEq)]
pub struct ParityReport {
    /// Largest |tract − burn| seen.
    pub max_abs_diff: f32,
    /// Number of inputs compared.
    pub cases: usize,
    /// Median wall time of one tract inference (batch 1, this thread), milliseconds.
    pub tract_ms: f32,
}

struct Graph {
    nodes: Vec<pb::NodeProto>,
    inits: Vec<pb::TensorProto>,
    next: usize,
}

fn value_info(name: &str, shape: &[usize]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let dim = shape
        .iter()
        .map(|&d| Dimension {
            value: Some(Value::DimValue(d as i64)),
            ..Default::default()
        })
        .collect();
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(pb::TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn values<const D: usize>(t: Tensor<D>) -> Result<(Vec<f32>, Vec<i64>)> {
    let dims = t.dims().iter().map(|&d| d as i64).collect();
    Ok((to_vec(t)?, dims))
}

impl Graph {
    fn new() -> Self {
        Graph {
            nodes: Vec::new(),
            inits: Vec::new(),
            next: 0,
        }
    }

    fn fresh(&mut self, op: &str) -> String {
        self.next += 1;
        format!("{}_{}", op.to_lowercase(), self.next)
    }

    fn init_f32(&mut self, name: &str, dims: Vec<i64>, data: &[f32]) -> String {
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.inits.push(pb::TensorProto {
            name: name.into(),
            dims,
            data_type: DataType::Float as i32,
            raw_data: raw,
            ..Default::default()
        });
        name.into()
    }

    fn init_i64(&mut self, name: &str, data: &[i64]) -> String {
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.inits.push(pb::TensorProto {
            name: name.into(),
            dims: vec![data.len() as i64],
            data_type: DataType::Int64 as i32,
            raw_data: raw,
            ..Default::default()
        });
        name.into()
    }

    fn param<const D: usize>(&mut self, name: &str, p: &Param<Tensor<D>>) -> Result<String> {
        let (v, dims) = values(p.val())?;
        Ok(self.init_f32(name, dims, &v))
    }

    /// Adds a node; its output is `out` or a fresh name.
    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        attrs: Vec<pb::AttributeProto>,
        out: Option<&str>,
    ) -> String {
        let output = out.map(String::from).unwrap_or_else(|| self.fresh(op));
        self.nodes.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.clone()],
            name: format!("{op}_{}", self.nodes.len()),
            op_type: op.into(),
            attribute: attrs,
            ..Default::default()
        });
        output
    }

    fn batch_norm(&mut self, name: &str, x: &str, bn: &BatchNorm) -> Result<String> {
        let scale = self.param(&format!("{name}.gamma"), &bn.gamma)?;
        let bias = self.param(&format!("{name}.beta"), &bn.beta)?;
        let (m, md) = values(bn.running_mean.value())?;
        let (v, vd) = values(bn.running_var.value())?;
        let mean = self.init_f32(&format!("{name}.running_mean"), md, &m);
        let var = self.init_f32(&format!("{name}.running_var"), vd, &v);
        let eps = bn.epsilon as f32;
        Ok(self.node(
            "BatchNormalization",
            &[x, &scale, &bias, &mean, &var],
            vec![attr_float("epsilon", eps)],
            None,
        ))
    }

    fn activation(&mut self, x: &str, act: Option<f64>, out: Option<&str>) -> String {
        match act {
            None => x.to_string(),
            Some(s) if s == 0.0 => self.node("Relu", &[x], vec![], out),
            Some(s) => self.node("LeakyRelu", &[x], vec![attr_float("alpha", s as f32)], out),
        }
    }

    fn conv_attrs(
        kernel: [usize; 3],
        stride: [usize; 3],
        pad: [usize; 3],
    ) -> Vec<pb::AttributeProto> {
        let k: Vec<i64> = kernel.iter().map(|&v| v as i64).collect();
        let s: Vec<i64> = stride.iter().map(|&v| v as i64).collect();
        let p: Vec<i64> = pad.iter().chain(pad.iter()).map(|&v| v as i64).collect();
        vec![
            attr_ints("kernel_shape", &k),
            attr_ints("strides", &s),
            attr_ints("pads", &p),
            attr_ints("dilations", &[1, 1, 1]),
            attr_int("group", 1),
        ]
    }

    fn conv_block(
        &mut self,
        name: &str,
        x: &str,
        b: &ConvBlock<Conv3d>,
        out: Option<&str>,
    ) -> Result<String> {
        let c = &b.conv;
        if c.groups != 1 || c.dilation != [1, 1, 1] {
            bail!("{name}: only ungrouped, undilated convolutions are exported");
        }
        let pad = match c.padding {
            burn::nn::PaddingConfig3d::Explicit(a, b, d) => [a, b, d],
            burn::nn::PaddingConfig3d::Valid => [0, 0, 0],
            burn::nn::PaddingConfig3d::Same => bail!("{name}: 'same' padding is not exported"),
        };
        let w = self.param(&format!("{name}.weight"), &c.weight)?;
        let mut inputs = vec![x.to_string(), w];
        if let Some(bias) = &c.bias {
            inputs.push(self.param(&format!("{name}.bias"), bias)?);
        }
        let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let y = self.node(
            "Conv",
            &refs,
            Self::conv_attrs(c.kernel_size, c.stride, pad),
            None,
        );
        self.block_tail(name, &y, b.bn.as_ref(), b.act, out)
    }

    fn conv_t_block(
        &mut self,
        name: &str,
        x: &str,
        b: &ConvBlock<ConvTranspose3d>,
        out: Option<&str>,
    ) -> Result<String> {
        let c = &b.conv;
        if c.groups != 1 || c.dilation != [1, 1, 1] {
            bail!("{name}: only ungrouped, undilated transposed convolutions are exported");
        }
        let w = self.param(&format!("{name}.weight"), &c.weight)?;
        let mut inputs = vec![x.to_string(), w];
        if let Some(bias) = &c.bias {
            inputs.push(self.param(&format!("{name}.bias"), bias)?);
        }
        let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let mut attrs = Self::conv_attrs(c.kernel_size, c.stride, c.padding);
        let op: Vec<i64> = c.padding_out.iter().map(|&v| v as i64).collect();
        attrs.push(attr_ints("output_padding", &op));
        let y = self.node("ConvTranspose", &refs, attrs, None);
        self.block_tail(name, &y, b.bn.as_ref(), b.act, out)
    }

    fn block_tail(
        &mut self,
        name: &str,
        y: &str,
        bn: Option<&BatchNorm>,
        act: Option<f64>,
        out: Option<&str>,
    ) -> Result<String> {
        let y = match bn {
            Some(bn) => self.batch_norm(&format!("{name}.bn"), y, bn)?,
            None => y.to_string(),
        };
        Ok(match (act, out) {
            (None, Some(o)) => self.node("Identity", &[&y], vec![], Some(o)),
            _ => self.activation(&y, act, out),
        })
    }

    fn gemm(&mut self, name: &str, x: &str, l: &Linear, out: Option<&str>) -> Result<String> {
        let w = self.param(&format!("{name}.weight"), &l.weight)?;
        let mut inputs = vec![x.to_string(), w];
        if let Some(b) = &l.bias {
            inputs.push(self.param(&format!("{name}.bias"), b)?);
        }
        let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        Ok(self.node(
            "Gemm",
            &refs,
            vec![
                attr_float("alpha", 1.0),
                attr_float("beta", 1.0),
                attr_int("transB", 0),
            ],
            out,
        ))
    }

    fn finish(
        self,
        name: &str,
        inputs: Vec<pb::ValueInfoProto>,
        outputs: Vec<pb::ValueInfoProto>,
        metadata: Vec<(String, String)>,
    ) -> pb::ModelProto {
        pb::ModelProto {
            ir_version: IR_VERSION,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: OPSET,
            }],
            producer_name: "shapecomplete-train".into(),
            producer_version: env!("CARGO_PKG_VERSION").into(),
            graph: Some(pb::GraphProto {
                node: self.nodes,
                name: name.into(),
                initializer: self.inits,
                input: inputs,
                output: outputs,
                ..Default::default()
            }),
            metadata_props: metadata
                .into_iter()
                .map(|(key, value)| pb::StringStringEntryProto { key, value })
                .collect(),
            ..Default::default()
        }
    }
}

const IN_SHAPE: [usize; 5] = [1, 2, 32, 32, 32];

/// Builds the ONNX graph of an EPN (use the inference-mode model, `model.valid()`).
pub fn epn_to_onnx(model: &Epn, classes: &[String]) -> Result<pb::ModelProto> {
    let cfg = model.config;
    if cfg.variant.has_class_input() && classes.len() != cfg.n_classes {
        bail!(
            "{} class names for a model with {} classes",
            classes.len(),
            cfg.n_classes
        );
    }
    let skips = cfg.variant.has_skips();
    let mut g = Graph::new();
    let e1 = g.conv_block("enc1", names::INPUT, &model.enc1, None)?;
    let e2 = g.conv_block("enc2", &e1, &model.enc2, None)?;
    let e3 = g.conv_block("enc3", &e2, &model.enc3, None)?;
    let e4 = g.conv_block("enc4", &e3, &model.enc4, None)?;
    let mut z = g.node("Flatten", &[&e4], vec![attr_int("axis", 1)], None);
    if cfg.variant.has_class_input() {
        z = g.node(
            "Concat",
            &[&z, names::CLASS_PROBS],
            vec![attr_int("axis", 1)],
            None,
        );
    }
    let z = g.gemm("fc1", &z, &model.fc1, None)?;
    let z = g.node("Relu", &[&z], vec![], None);
    let z = g.gemm("fc2", &z, &model.fc2, None)?;
    let z = g.node("Relu", &[&z], vec![], None);
    let c = 8 * cfg.width as i64;
    let shape = g.init_i64("bottleneck_shape", &[-1, c, 1, 1, 1]);
    let d = g.node("Reshape", &[&z, &shape], vec![], None);
    let join = |g: &mut Graph, d: String, e: &str| {
        if skips {
            g.node("Concat", &[&d, e], vec![attr_int("axis", 1)], None)
        } else {
            d
        }
    };
    let d = join(&mut g, d, &e4);
    let d = g.conv_t_block("dec1", &d, &model.dec1, None)?;
    let d = join(&mut g, d, &e3);
    let d = g.conv_t_block("dec2", &d, &model.dec2, None)?;
    let d = join(&mut g, d, &e2);
    let d = g.conv_t_block("dec3", &d, &model.dec3, None)?;
    let d = join(&mut g, d, &e1);
    g.conv_t_block("dec4", &d, &model.dec4, Some(names::DF_LOG))?;

    let mut inputs = vec![value_info(names::INPUT, &IN_SHAPE)];
    if cfg.variant.has_class_input() {
        inputs.push(value_info(names::CLASS_PROBS, &[1, cfg.n_classes]));
    }
    let outputs = vec![value_info(names::DF_LOG, &[1, 1, 32, 32, 32])];
    let metadata = vec![
        (meta::KIND.to_string(), "epn".to_string()),
        (meta::VARIANT.to_string(), cfg.variant.name().to_string()),
        (meta::CLASSES.to_string(), serde_json::to_string(classes)?),
        (meta::WIDTH.to_string(), cfg.width.to_string()),
    ];
    Ok(g.finish("epn", inputs, outputs, metadata))
}

/// Builds the ONNX graph of a classifier (use the inference-mode model).
pub fn classifier_to_onnx(model: &Classifier, classes: &[String]) -> Result<pb::ModelProto> {
    let cfg = model.config;
    if classes.len() != cfg.n_classes {
        bail!(
            "{} class names for a model with {} classes",
            classes.len(),
            cfg.n_classes
        );
    }
    let mut g = Graph::new();
    let x = g.conv_block("conv1", names::INPUT, &model.conv1, None)?;
    let x = g.conv_block("conv2", &x, &model.conv2, None)?;
    let x = g.conv_block("conv3", &x, &model.conv3, None)?;
    let x = g.conv_block("conv4", &x, &model.conv4, None)?;
    let x = g.node("Flatten", &[&x], vec![attr_int("axis", 1)], None);
    let e = g.gemm("embed", &x, &model.embed, None)?;
    let r = g.node("Relu", &[&e], vec![], None);
    let logits = g.gemm("head", &r, &model.head, None)?;
    g.node(
        "Softmax",
        &[&logits],
        vec![attr_int("axis", 1)],
        Some(names::PROBABILITIES),
    );
    let ss = g.node(
        "ReduceSumSquare",
        &[&e],
        vec![attr_ints("axes", &[1]), attr_int("keepdims", 1)],
        None,
    );
    let eps = g.init_f32("embedding_eps", vec![1], &[EMBEDDING_EPS as f32]);
    let ss = g.node("Add", &[&ss, &eps], vec![], None);
    let norm = g.node("Sqrt", &[&ss], vec![], None);
    g.node("Div", &[&e, &norm], vec![], Some(names::EMBEDDING));
    let outputs = vec![
        value_info(names::PROBABILITIES, &[1, cfg.n_classes]),
        value_info(names::EMBEDDING, &[1, cfg.embedding_dim]),
    ];
    let metadata = vec![
        (meta::KIND.to_string(), "classifier".to_string()),
        (meta::CLASSES.to_string(), serde_json::to_string(classes)?),
        (meta::WIDTH.to_string(), cfg.width.to_string()),
    ];
    Ok(g.finish(
        "classifier",
        vec![value_info(names::INPUT, &IN_SHAPE)],
        outputs,
        metadata,
    ))
}

/// Random check inputs: `n` inputs with distances uniform in [0, 3] and random known
/// flags (a fraction that varies per input), deterministic in `seed`.
pub fn random_inputs(n: usize, seed: u64) -> Vec<Vec<f32>> {
    (0..n)
        .map(|i| {
            let mut r = Rng::derive(seed, &[0x4f4e_4e58, i as u64]);
            let p_known = r.range(0.2, 0.8);
            let mut v = vec![0.0f32; INPUT_LEN];
            for x in &mut v[..GRID_VOXELS] {
                *x = r.range(0.0, 3.0);
            }
            for x in &mut v[GRID_VOXELS..] {
                *x = if r.chance(p_known) { 1.0 } else { -1.0 };
            }
            v
        })
        .collect()
}

/// Random class vectors (on the simplex; every third one-hot), deterministic in `seed`.
pub fn random_class_vectors(n: usize, n_classes: usize, seed: u64) -> Vec<Vec<f32>> {
    (0..n)
        .map(|i| {
            let mut r = Rng::derive(seed, &[0x434c_4153, i as u64]);
            if i % 3 == 2 {
                let mut v = vec![0.0; n_classes];
                v[r.int(0, n_classes as i64 - 1) as usize] = 1.0;
                return v;
            }
            let v: Vec<f32> = (0..n_classes).map(|_| r.range(0.01, 1.0)).collect();
            let s: f32 = v.iter().sum();
            v.into_iter().map(|x| x / s).collect()
        })
        .collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> Result<f32> {
    if a.len() != b.len() {
        bail!("output sizes differ: tract {} vs burn {}", a.len(), b.len());
    }
    let mut m = 0.0f32;
    for (x, y) in a.iter().zip(b) {
        let d = (x - y).abs();
        if !d.is_finite() {
            return Ok(f32::INFINITY);
        }
        m = m.max(d);
    }
    Ok(m)
}

/// Compares tract on the ONNX bytes with burn's forward pass of `model` (inference
/// mode) on `inputs` (with `class_vectors[i]` for the class variant). Fails when
/// the max |diff| exceeds [`PARITY_TOLERANCE`].
pub fn verify_epn(
    onnx: &[u8],
    model: &Epn,
    inputs: &[Vec<f32>],
    class_vectors: &[Vec<f32>],
) -> Result<ParityReport> {
    let tract = EpnModel::from_bytes(onnx).context("tract could not load the exported EPN")?;
    let device = super::training::inference_device();
    let model = model.valid();
    let with_class = model.config.variant.has_class_input();
    if with_class && class_vectors.len() != inputs.len() {
        bail!(
            "{} class vectors for {} inputs",
            class_vectors.len(),
            inputs.len()
        );
    }
    let mut worst = 0.0f32;
    let mut times = Vec::new();
    for (i, input) in inputs.iter().enumerate() {
        let probs: &[f32] = if with_class { &class_vectors[i] } else { &[] };
        let t0 = std::time::Instant::now();
        let t = tract.predict_log(input, probs)?;
        times.push(t0.elapsed().as_secs_f32() * 1e3);
        let x = Tensor::<5>::from_data(TensorData::new(input.clone(), IN_SHAPE), &device);
        let p = with_class.then(|| {
            Tensor::<2>::from_data(TensorData::new(probs.to_vec(), [1, probs.len()]), &device)
        });
        let b = to_vec(model.forward(x, p))?;
        worst = worst.max(max_diff(&t, &b)?);
    }
    check(worst, times)
}

/// [`verify_epn`] for the classifier (both outputs are compared).
pub fn verify_classifier(
    onnx: &[u8],
    model: &Classifier,
    inputs: &[Vec<f32>],
) -> Result<ParityReport> {
    let tract = ClassifierModel::from_bytes(onnx)
        .context("tract could not load the exported classifier")?;
    let device = super::training::inference_device();
    let model = model.valid();
    let mut worst = 0.0f32;
    let mut times = Vec::new();
    for input in inputs {
        let t0 = std::time::Instant::now();
        let (tp, te) = tract.classify_encoded(input)?;
        times.push(t0.elapsed().as_secs_f32() * 1e3);
        let x = Tensor::<5>::from_data(TensorData::new(input.clone(), IN_SHAPE), &device);
        let out = model.forward(x);
        worst = worst.max(max_diff(&tp, &to_vec(out.probabilities())?)?);
        worst = worst.max(max_diff(&te, &to_vec(out.normalized_embedding())?)?);
    }
    check(worst, times)
}

fn check(worst: f32, mut times: Vec<f32>) -> Result<ParityReport> {
    let cases = times.len();
    if cases == 0 {
        bail!("no inputs to check the export on");
    }
    if !(worst <= PARITY_TOLERANCE) {
        bail!(
            "export refused: tract and burn disagree by max |diff| = {worst:.3e} over {cases} inputs \
             (tolerance {PARITY_TOLERANCE:e})"
        );
    }
    times.sort_by(f32::total_cmp);
    Ok(ParityReport {
        max_abs_diff: worst,
        cases,
        tract_ms: times[cases / 2],
    })
}

/// Writes `path` through a temporary file and a rename ([`crate::temp_file`]).
fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{}: not a file name", path.display()))?;
    temp_file::write_atomically(dir, name, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// Exports an EPN to `path` after checking parity on 3 random inputs plus `real_inputs`
/// (class vectors: random ones for random inputs, `real_class_vectors` for real ones).
pub fn export_epn(
    model: &Epn,
    classes: &[String],
    real_inputs: &[Vec<f32>],
    real_class_vectors: &[Vec<f32>],
    path: &Path,
) -> Result<ParityReport> {
    let model = model.valid();
    let bytes = epn_to_onnx(&model, classes)?.encode_to_vec();
    let mut inputs = random_inputs(3, 17);
    let mut cvs = random_class_vectors(3, model.config.n_classes.max(1), 17);
    inputs.extend_from_slice(real_inputs);
    if model.config.variant.has_class_input() {
        if real_class_vectors.len() != real_inputs.len() {
            bail!(
                "{} class vectors for {} real inputs",
                real_class_vectors.len(),
                real_inputs.len()
            );
        }
        cvs.extend_from_slice(real_class_vectors);
    }
    let report = verify_epn(&bytes, &model, &inputs, &cvs)?;
    write(path, &bytes)?;
    Ok(report)
}

/// Exports a classifier to `path` after checking parity on 3 random inputs plus
/// `real_inputs`.
pub fn export_classifier(
    model: &Classifier,
    classes: &[String],
    real_inputs: &[Vec<f32>],
    path: &Path,
) -> Result<ParityReport> {
    let model = model.valid();
    let bytes = classifier_to_onnx(&model, classes)?.encode_to_vec();
    let mut inputs = random_inputs(3, 23);
    inputs.extend_from_slice(real_inputs);
    let report = verify_classifier(&bytes, &model, &inputs)?;
    write(path, &bytes)?;
    Ok(report)
}

/// Real check inputs from a run's dataset: up to `n` test scans (training scans when the
/// test split is empty) and, with `complete`, up to `n` complete DFs. Empty when the
/// dataset is gone.
fn real_inputs(state: &RunState, n: usize, complete: bool) -> Vec<Sample> {
    let dir = state.data_path();
    let Ok(m) = Manifest::load(&dir) else {
        return Vec::new();
    };
    let mut scans = scan_samples(&m, &dir, Split::Test);
    if scans.is_empty() {
        scans = scan_samples(&m, &dir, Split::Train);
    }
    scans.truncate(n);
    if complete {
        let mut c = complete_samples(&m, &dir, Split::Test);
        c.truncate(n);
        scans.extend(c);
    }
    scans
}

/// Exports a run directory (EPN or classifier) to `out` after the parity check on 3
/// random inputs, 2 synthetic shapes and (when the run's dataset is still there) 2 real
/// test inputs. For the class variant the real inputs' class vectors come from the run's
/// classifier when it can be loaded, random ones otherwise.
pub fn export_run(checkpoint: &Path, out: &Path) -> Result<ParityReport> {
    let state = RunState::load(checkpoint)?;
    let device = super::training::inference_device();
    let mut inputs: Vec<Vec<f32>> = Vec::new();
    for k in 0..2u64 {
        let s = synthetic_shape(99, k as usize, k, 1);
        inputs.push(crate::model::encode_partial(&s.scans[0])?);
    }
    let complete = matches!(state.network, Network::Classifier(_));
    for s in real_inputs(&state, 2, complete) {
        inputs.push(sample_input(&s, Augment::NONE)?);
    }
    match state.network {
        Network::Epn(cfg) => {
            let (_, model) = load_epn(checkpoint, &device)?;
            let cvs = if cfg.variant.has_class_input() {
                let loaded = state
                    .options
                    .classifier
                    .as_deref()
                    .and_then(|p| ClassifierSource::load(Path::new(p), &device).ok());
                match loaded {
                    Some((c, _)) => c.classify(&inputs)?.into_iter().map(|(p, _)| p).collect(),
                    None => random_class_vectors(inputs.len(), cfg.n_classes, 5),
                }
            } else {
                Vec::new()
            };
            export_epn(&model, &state.classes, &inputs, &cvs, out)
        }
        Network::Classifier(_) => {
            let (_, model) = load_classifier(checkpoint, &device)?;
            export_classifier(&model, &state.classes, &inputs, out)
        }
    }
}
