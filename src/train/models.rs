//! The burn networks: the 3D-EPN (three variants) and the 3D classifier.
//!
//! Tensor layout `[N, C, Z, Y, X]` (see [`crate::model`]): a 32³ grid's x-fastest data
//! is one channel's row-major data.
//!
//! # 3D-EPN (docs/design.md §3, paper §5)
//!
//! | stage | layer | output |
//! |---|---|---|
//! | enc1 | Conv3d k4 s2 p1, LeakyReLU 0.2 (no BN) | w × 16³ |
//! | enc2 | Conv3d k4 s2 p1, BN, LeakyReLU 0.2 | 2w × 8³ |
//! | enc3 | Conv3d k4 s2 p1, BN, LeakyReLU 0.2 | 4w × 4³ |
//! | enc4 | Conv3d k4 s1 p0, BN, LeakyReLU 0.2 | 8w × 1³ |
//! | fc1 | Linear 8w [+ n_classes] → 8w, ReLU | 8w |
//! | fc2 | Linear 8w → 8w, ReLU | 8w |
//! | dec1 | [concat enc4] ConvTranspose3d k4 s1 p0, BN, ReLU | 4w × 4³ |
//! | dec2 | [concat enc3] ConvTranspose3d k4 s2 p1, BN, ReLU | 2w × 8³ |
//! | dec3 | [concat enc2] ConvTranspose3d k4 s2 p1, BN, ReLU | w × 16³ |
//! | dec4 | [concat enc1] ConvTranspose3d k4 s2 p1 (no BN, no activation) | 1 × 32³ |
//!
//! The bracketed skip concatenations (channel axis, decoder features first) exist in the
//! U-Net variants; the class vector enters at fc1 in `epn-unet-class`. The output is the
//! predicted `ln(df + 1)`.
//!
//! # Classifier
//!
//! Four Conv3d + BN + ReLU blocks (k4 s2 p1: 32→16→8→4 with w, 2w, 4w channels, then
//! k4 s1 p0: 4→1 with 8w), a linear embedding layer 8w → E, ReLU, and the class head
//! E → n_classes. The `embedding` output is the embedding layer's output divided by
//! `sqrt(Σ e² + 1e-12)`; `probabilities` is the softmax of the head.

use burn::module::{ModuleVisitor, Param};
use burn::nn::conv::{Conv3d, Conv3dConfig, ConvTranspose3d, ConvTranspose3dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig3d};
use burn::prelude::*;
use burn::tensor::activation::{leaky_relu, relu, softmax};
use serde::{Deserialize, Serialize};

/// Negative slope of the encoder's leaky ReLUs.
pub const LEAKY_SLOPE: f64 = 0.2;
/// Added to the squared norm before the embedding's L2 normalisation.
pub const EMBEDDING_EPS: f64 = 1e-12;
/// Batch-norm epsilon of every BN layer (also written to the ONNX graph).
pub const BN_EPSILON: f64 = 1e-5;

/// The three 3D-EPN variants of the paper's Table 1 that this crate trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpnVariant {
    /// Encoder – bottleneck – decoder, no skips, no class input (`epn`).
    #[serde(rename = "epn")]
    Plain,
    /// With U-Net skip connections (`epn-unet`).
    #[serde(rename = "epn-unet")]
    Unet,
    /// U-Net skips and the classifier's class probabilities in the bottleneck
    /// (`epn-unet-class`, the paper's final model).
    #[serde(rename = "epn-unet-class")]
    UnetClass,
}

impl EpnVariant {
    /// All variants, in Table 1 order.
    pub const ALL: [EpnVariant; 3] = [EpnVariant::Plain, EpnVariant::Unet, EpnVariant::UnetClass];

    /// The variant's name: `epn`, `epn-unet`, `epn-unet-class`.
    pub fn name(self) -> &'static str {
        match self {
            EpnVariant::Plain => "epn",
            EpnVariant::Unet => "epn-unet",
            EpnVariant::UnetClass => "epn-unet-class",
        }
    }

    /// Parses a variant name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == s)
    }

    /// Whether the decoder receives the encoder features.
    pub fn has_skips(self) -> bool {
        !matches!(self, EpnVariant::Plain)
    }

    /// Whether the bottleneck takes the class probabilities.
    pub fn has_class_input(self) -> bool {
        matches!(self, EpnVariant::UnetClass)
    }
}

impl std::fmt::Display for EpnVariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Shape of a 3D-EPN.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpnConfig {
    /// Variant.
    pub variant: EpnVariant,
    /// Base channel width `w` (paper: 80; 16–32 on a CPU).
    pub width: usize,
    /// Length of the class vector (used by `epn-unet-class` only).
    pub n_classes: usize,
}

/// Shape of a classifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClassifierConfig {
    /// Base channel width `w`.
    pub width: usize,
    /// Embedding length `E`.
    pub embedding_dim: usize,
    /// Number of classes.
    pub n_classes: usize,
}

/// A convolution (or transposed convolution) with optional batch norm and activation.
#[derive(Module, Debug)]
pub struct ConvBlock<C: Module> {
    /// The convolution.
    pub conv: C,
    /// Batch norm after it, if any.
    pub bn: Option<BatchNorm>,
    /// Activation: `None` → identity, `Some(0.0)` → ReLU, `Some(s)` → leaky ReLU slope `s`.
    pub act: Option<f64>,
}

fn activate<const D: usize>(x: Tensor<D>, act: Option<f64>) -> Tensor<D> {
    match act {
        None => x,
        Some(s) if s == 0.0 => relu(x),
        Some(s) => leaky_relu(x, s),
    }
}

impl ConvBlock<Conv3d> {
    fn down(
        cin: usize,
        cout: usize,
        stride_pad: Option<(usize, usize)>,
        bn: bool,
        act: Option<f64>,
        device: &Device,
    ) -> Self {
        let (s, p) = stride_pad.unwrap_or((2, 1));
        let conv = Conv3dConfig::new([cin, cout], [4, 4, 4])
            .with_stride([s; 3])
            .with_padding(PaddingConfig3d::Explicit(p, p, p))
            .init(device);
        ConvBlock {
            conv,
            bn: bn.then(|| bn_layer(cout, device)),
            act,
        }
    }
}

impl ConvBlock<ConvTranspose3d> {
    fn up(
        cin: usize,
        cout: usize,
        stride_pad: (usize, usize),
        bn: bool,
        act: Option<f64>,
        device: &Device,
    ) -> Self {
        let (s, p) = stride_pad;
        let conv = ConvTranspose3dConfig::new([cin, cout], [4, 4, 4])
            .with_stride([s; 3])
            .with_padding([p; 3])
            .init(device);
        ConvBlock {
            conv,
            bn: bn.then(|| bn_layer(cout, device)),
            act,
        }
    }
}

/// The convolution a [`ConvBlock`] wraps: [`Conv3d`] (encoder) or [`ConvTranspose3d`]
/// (decoder), so that one [`ConvBlock::forward`] serves both.
pub trait BlockConv: Module {
    /// The convolution's own forward pass.
    fn conv_forward(&self, x: Tensor<5>) -> Tensor<5>;
}

impl BlockConv for Conv3d {
    fn conv_forward(&self, x: Tensor<5>) -> Tensor<5> {
        self.forward(x)
    }
}

impl BlockConv for ConvTranspose3d {
    fn conv_forward(&self, x: Tensor<5>) -> Tensor<5> {
        self.forward(x)
    }
}

impl<C: BlockConv> ConvBlock<C> {
    /// Forward pass: the convolution, the batch norm (if any), the activation.
    pub fn forward(&self, x: Tensor<5>) -> Tensor<5> {
        let y = self.conv.conv_forward(x);
        let y = match &self.bn {
            Some(bn) => bn.forward(y),
            None => y,
        };
        activate(y, self.act)
    }
}

fn bn_layer(n: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(n)
        .with_epsilon(BN_EPSILON)
        .init(device)
}

/// The 3D Encoder-Predictor Network (see the module docs for the layers).
#[derive(Module, Debug)]
pub struct Epn {
    /// Encoder 32³ → 16³.
    pub enc1: ConvBlock<Conv3d>,
    /// Encoder 16³ → 8³.
    pub enc2: ConvBlock<Conv3d>,
    /// Encoder 8³ → 4³.
    pub enc3: ConvBlock<Conv3d>,
    /// Encoder 4³ → 1³.
    pub enc4: ConvBlock<Conv3d>,
    /// First bottleneck layer (takes the class vector in the class variant).
    pub fc1: Linear,
    /// Second bottleneck layer.
    pub fc2: Linear,
    /// Decoder 1³ → 4³.
    pub dec1: ConvBlock<ConvTranspose3d>,
    /// Decoder 4³ → 8³.
    pub dec2: ConvBlock<ConvTranspose3d>,
    /// Decoder 8³ → 16³.
    pub dec3: ConvBlock<ConvTranspose3d>,
    /// Decoder 16³ → 32³ (one output channel).
    pub dec4: ConvBlock<ConvTranspose3d>,
    /// The network's shape.
    #[module(skip)]
    pub config: EpnConfig,
}

impl EpnConfig {
    /// A network with freshly initialised weights on `device` (its RNG: seed the device
    /// first for reproducible weights).
    pub fn init(&self, device: &Device) -> Epn {
        let w = self.width;
        let lr = Some(LEAKY_SLOPE);
        let r = Some(0.0);
        let k = if self.variant.has_skips() { 2 } else { 1 };
        let fc_in = 8 * w
            + if self.variant.has_class_input() {
                self.n_classes
            } else {
                0
            };
        materialize(Epn {
            enc1: ConvBlock::down(2, w, None, false, lr, device),
            enc2: ConvBlock::down(w, 2 * w, None, true, lr, device),
            enc3: ConvBlock::down(2 * w, 4 * w, None, true, lr, device),
            enc4: ConvBlock::down(4 * w, 8 * w, Some((1, 0)), true, lr, device),
            fc1: LinearConfig::new(fc_in, 8 * w).init(device),
            fc2: LinearConfig::new(8 * w, 8 * w).init(device),
            dec1: ConvBlock::up(k * 8 * w, 4 * w, (1, 0), true, r, device),
            dec2: ConvBlock::up(k * 4 * w, 2 * w, (2, 1), true, r, device),
            dec3: ConvBlock::up(k * 2 * w, w, (2, 1), true, r, device),
            dec4: ConvBlock::up(k * w, 1, (2, 1), false, None, device),
            config: *self,
        })
    }
}

impl Epn {
    /// `[N, 2, 32, 32, 32]` (+ `[N, n_classes]` class probabilities for the class
    /// variant; ignored otherwise) → `[N, 1, 32, 32, 32]` predicted `ln(df + 1)`.
    pub fn forward(&self, input: Tensor<5>, class_probs: Option<Tensor<2>>) -> Tensor<5> {
        let skips = self.config.variant.has_skips();
        let e1 = self.enc1.forward(input);
        let e2 = self.enc2.forward(e1.clone());
        let e3 = self.enc3.forward(e2.clone());
        let e4 = self.enc4.forward(e3.clone());
        let [n, c, _, _, _] = e4.dims();
        let mut z: Tensor<2> = e4.clone().reshape([n, c]);
        if self.config.variant.has_class_input() {
            let p = class_probs.expect("the epn-unet-class variant needs class probabilities");
            z = Tensor::cat(vec![z, p], 1);
        }
        let z = relu(self.fc1.forward(z));
        let z = relu(self.fc2.forward(z));
        let d: Tensor<5> = z.reshape([n, c, 1, 1, 1]);
        let join = |d: Tensor<5>, e: Tensor<5>| if skips { Tensor::cat(vec![d, e], 1) } else { d };
        let d = self.dec1.forward(join(d, e4));
        let d = self.dec2.forward(join(d, e3));
        let d = self.dec3.forward(join(d, e2));
        self.dec4.forward(join(d, e1))
    }
}

/// The 3D classifier (see the module docs).
#[derive(Module, Debug)]
pub struct Classifier {
    /// 32³ → 16³.
    pub conv1: ConvBlock<Conv3d>,
    /// 16³ → 8³.
    pub conv2: ConvBlock<Conv3d>,
    /// 8³ → 4³.
    pub conv3: ConvBlock<Conv3d>,
    /// 4³ → 1³.
    pub conv4: ConvBlock<Conv3d>,
    /// Embedding layer 8w → E.
    pub embed: Linear,
    /// Class head E → n_classes.
    pub head: Linear,
    /// The network's shape.
    #[module(skip)]
    pub config: ClassifierConfig,
}

impl ClassifierConfig {
    /// A network with freshly initialised weights on `device`.
    pub fn init(&self, device: &Device) -> Classifier {
        let w = self.width;
        let r = Some(0.0);
        materialize(Classifier {
            conv1: ConvBlock::down(2, w, None, true, r, device),
            conv2: ConvBlock::down(w, 2 * w, None, true, r, device),
            conv3: ConvBlock::down(2 * w, 4 * w, None, true, r, device),
            conv4: ConvBlock::down(4 * w, 8 * w, Some((1, 0)), true, r, device),
            embed: LinearConfig::new(8 * w, self.embedding_dim).init(device),
            head: LinearConfig::new(self.embedding_dim, self.n_classes).init(device),
            config: *self,
        })
    }
}

/// The classifier's outputs for a batch.
#[derive(Debug, Clone)]
pub struct ClassifierOutput {
    /// `[N, n_classes]` logits (the loss input).
    pub logits: Tensor<2>,
    /// `[N, E]` embedding before normalisation.
    pub embedding: Tensor<2>,
}

impl ClassifierOutput {
    /// Softmax probabilities (the ONNX `probabilities` output).
    pub fn probabilities(&self) -> Tensor<2> {
        softmax(self.logits.clone(), 1)
    }

    /// The L2-normalised embedding (the ONNX `embedding` output).
    pub fn normalized_embedding(&self) -> Tensor<2> {
        let e = self.embedding.clone();
        let norm = e
            .clone()
            .powi_scalar(2)
            .sum_dim(1)
            .add_scalar(EMBEDDING_EPS)
            .sqrt();
        e / norm
    }
}

impl Classifier {
    /// `[N, 2, 32, 32, 32]` → logits and embedding.
    pub fn forward(&self, input: Tensor<5>) -> ClassifierOutput {
        let x = self.conv1.forward(input);
        let x = self.conv2.forward(x);
        let x = self.conv3.forward(x);
        let x = self.conv4.forward(x);
        let [n, c, _, _, _] = x.dims();
        let x: Tensor<2> = x.reshape([n, c]);
        let embedding = self.embed.forward(x);
        let logits = self.head.forward(relu(embedding.clone()));
        ClassifierOutput { logits, embedding }
    }
}

/// Draws the random values of every parameter of `model` now. burn initialises a
/// parameter lazily, on its first use (the first forward pass), from the backend's one
/// global RNG; drawn here, at initialisation inside [`with_backend_rng`], they are drawn
/// under the lock, so another seeding in the process cannot come between. The order is the
/// fields' (weight, then bias, layer by layer), which is the forward pass's order: the
/// weights are the ones a first forward pass would have drawn.
fn materialize<M: Module>(model: M) -> M {
    struct Touch;
    impl ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    model.visit(&mut Touch);
    model
}

/// Runs `f` holding the lock on burn's backend RNG, which is one global per process:
/// seeding and initialising a model inside `f` cannot then interleave with another
/// initialisation in the same process (parallel tests, two trainings in one binary).
/// Every model initialisation of the trainer goes through here.
pub fn with_backend_rng<T>(f: impl FnOnce() -> T) -> T {
    static BACKEND_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _held = BACKEND_RNG.lock().unwrap_or_else(|e| e.into_inner());
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_of_every_variant_and_the_classifier() {
        let device = Device::flex();
        let x = Tensor::<5>::zeros([2, 2, 32, 32, 32], &device);
        for variant in EpnVariant::ALL {
            let cfg = EpnConfig {
                variant,
                width: 2,
                n_classes: 3,
            };
            let m = with_backend_rng(|| cfg.init(&device));
            let p = variant
                .has_class_input()
                .then(|| Tensor::<2>::ones([2, 3], &device).div_scalar(3.0));
            assert_eq!(
                m.forward(x.clone(), p).dims(),
                [2, 1, 32, 32, 32],
                "{variant}"
            );
            assert_eq!(EpnVariant::parse(variant.name()), Some(variant));
            let json = serde_json::to_string(&variant).unwrap();
            assert_eq!(json, format!("\"{}\"", variant.name()));
        }
        // Skips double the decoder inputs: dec1 takes 16w channels in the U-Net.
        let unet = with_backend_rng(|| {
            EpnConfig {
                variant: EpnVariant::Unet,
                width: 2,
                n_classes: 3,
            }
            .init(&device)
        });
        assert_eq!(unet.dec1.conv.weight.dims(), [32, 8, 4, 4, 4]);
        let plain = with_backend_rng(|| {
            EpnConfig {
                variant: EpnVariant::Plain,
                width: 2,
                n_classes: 3,
            }
            .init(&device)
        });
        assert_eq!(plain.dec1.conv.weight.dims(), [16, 8, 4, 4, 4]);
        let class = with_backend_rng(|| {
            EpnConfig {
                variant: EpnVariant::UnetClass,
                width: 2,
                n_classes: 3,
            }
            .init(&device)
        });
        assert_eq!(class.fc1.weight.dims(), [19, 16]);
        assert!(plain.enc1.bn.is_none() && plain.dec4.bn.is_none() && plain.dec4.act.is_none());

        let c = with_backend_rng(|| {
            ClassifierConfig {
                width: 2,
                embedding_dim: 5,
                n_classes: 3,
            }
            .init(&device)
        });
        let out = c.forward(x);
        assert_eq!(out.logits.dims(), [2, 3]);
        let e = crate::train::classifier_source::to_vec(out.normalized_embedding()).unwrap();
        for row in e.chunks(5) {
            let n: f32 = row.iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-4 || n < 1e-6, "norm² {n}");
        }
        let p = crate::train::classifier_source::to_vec(out.probabilities()).unwrap();
        assert!((p[..3].iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
}
