//! The rewrite against tract's own `ConvTranspose`: hand-built graphs of one transposed
//! convolution (kernels, strides, pads, channel counts that take either layout, with
//! and without bias, 2D and 3D) and the committed EPN, the same random inputs through
//! the plan of the rewritten graph and of the graph as exported.

use prost::Message;

use super::*;
use crate::model::{GraphForm, load, run};

/// Deterministic values in [-1, 1) (a small LCG; the tests need no better).
fn values(seed: u64, n: usize) -> Vec<f32> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

fn value_info(name: &str, shape: &[usize]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(pb::TensorShapeProto {
                    dim: shape
                        .iter()
                        .map(|&d| Dimension {
                            value: Some(Value::DimValue(d as i64)),
                            ..Default::default()
                        })
                        .collect(),
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

struct Case {
    cin: usize,
    cout: usize,
    input: Vec<usize>,
    kernel: Vec<usize>,
    strides: Vec<i64>,
    pads: Vec<i64>,
    output_padding: Option<Vec<i64>>,
    bias: bool,
}

impl Case {
    fn output(&self) -> Vec<usize> {
        let d = self.input.len();
        let mut o = vec![1, self.cout];
        for j in 0..d {
            let op = self.output_padding.as_ref().map_or(0, |p| p[j]);
            o.push(
                (self.strides[j] * (self.input[j] as i64 - 1) + self.kernel[j] as i64
                    - self.pads[j]
                    - self.pads[d + j]
                    + op) as usize,
            );
        }
        o
    }

    fn bytes(&self, seed: u64) -> Vec<u8> {
        let mut wdims = vec![self.cin as i64, self.cout as i64];
        wdims.extend(self.kernel.iter().map(|&k| k as i64));
        let wlen = wdims.iter().product::<i64>() as usize;
        let f32s = |name: &str, dims: Vec<i64>, v: Vec<f32>| {
            init(
                name.into(),
                DataType::Float,
                dims,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        };
        let mut inits = vec![f32s("w", wdims, values(seed, wlen))];
        let mut inputs = vec!["x", "w"];
        if self.bias {
            inits.push(f32s(
                "b",
                vec![self.cout as i64],
                values(seed + 1, self.cout),
            ));
            inputs.push("b");
        }
        let mut attrs = vec![
            attr_ints("strides", &self.strides),
            attr_ints("pads", &self.pads),
        ];
        if let Some(p) = &self.output_padding {
            attrs.push(attr_ints("output_padding", p));
        }
        let mut input_shape = vec![1, self.cin];
        input_shape.extend(&self.input);
        pb::ModelProto {
            ir_version: 8,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: 17,
            }],
            graph: Some(pb::GraphProto {
                node: vec![node("ConvTranspose", "y".into(), &inputs, attrs)],
                initializer: inits,
                input: vec![value_info("x", &input_shape)],
                output: vec![value_info("y", &self.output())],
                ..Default::default()
            }),
            ..Default::default()
        }
        .encode_to_vec()
    }
}

fn max_diff(bytes: &[u8], inputs: &[(Vec<usize>, Vec<f32>)]) -> f32 {
    let plain = load(bytes, GraphForm::AsExported).unwrap();
    let fast = load(bytes, GraphForm::Rewritten).unwrap();
    let refs: Vec<(&[usize], &[f32])> = inputs
        .iter()
        .map(|(s, v)| (s.as_slice(), v.as_slice()))
        .collect();
    let a = run(&plain.plan, &refs).unwrap();
    let b = run(&fast.plan, &refs).unwrap();
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(&b)
        .map(|(a, b)| {
            assert_eq!(a.len(), b.len());
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        })
        .fold(0.0, f32::max)
}

fn rewritten_nodes(bytes: &[u8]) -> Vec<String> {
    let mut proto = pb::ModelProto::decode(bytes).unwrap();
    phase_deconvolutions(&mut proto).unwrap();
    let graph = proto.graph.unwrap();
    graph.node.iter().map(|n| n.op_type.clone()).collect()
}

#[test]
fn rewritten_transposed_convolutions_match_tracts() {
    let case = |cin, cout, input: &[usize], kernel: &[usize], strides: &[i64], pads: &[i64]| Case {
        cin,
        cout,
        input: input.to_vec(),
        kernel: kernel.to_vec(),
        strides: strides.to_vec(),
        pads: pads.to_vec(),
        output_padding: None,
        bias: true,
    };
    let cases = vec![
        // The committed decoders' kind: few channels (merged), many (separate).
        case(
            3,
            2,
            &[3, 4, 5],
            &[4, 4, 4],
            &[2, 2, 2],
            &[1, 1, 1, 1, 1, 1],
        ),
        case(
            5,
            20,
            &[4, 3, 4],
            &[4, 4, 4],
            &[2, 2, 2],
            &[1, 1, 1, 1, 1, 1],
        ),
        Case {
            bias: false,
            ..case(
                4,
                1,
                &[5, 5, 5],
                &[4, 4, 4],
                &[2, 2, 2],
                &[1, 1, 1, 1, 1, 1],
            )
        },
        // Odd kernels, unequal pads and phases of unequal tap counts.
        case(
            2,
            3,
            &[4, 5, 3],
            &[3, 3, 3],
            &[2, 2, 2],
            &[0, 1, 1, 1, 0, 0],
        ),
        // Mixed strides (one axis stride 1, one stride 3) and kernels.
        case(
            3,
            4,
            &[3, 4, 5],
            &[4, 3, 3],
            &[2, 1, 3],
            &[1, 1, 0, 1, 1, 0],
        ),
        case(
            3,
            40,
            &[3, 4, 5],
            &[4, 3, 3],
            &[2, 1, 3],
            &[1, 1, 0, 1, 1, 0],
        ),
        // 2D.
        case(3, 2, &[6, 7], &[4, 4], &[2, 2], &[1, 1, 1, 1]),
    ];
    for (i, c) in cases.iter().enumerate() {
        let bytes = c.bytes(10 + i as u64);
        let ops = rewritten_nodes(&bytes);
        assert!(
            !ops.iter().any(|o| o == "ConvTranspose"),
            "case {i}: {ops:?}"
        );
        let merged = ops.iter().filter(|o| *o == "Conv").count() == 1;
        assert_eq!(
            merged,
            c.cout * (c.strides.iter().product::<i64>() as usize) <= 128,
            "case {i}"
        );
        let mut shape = vec![1, c.cin];
        shape.extend(&c.input);
        let n = shape.iter().product();
        for seed in 0..2 {
            let d = max_diff(&bytes, &[(shape.clone(), values(100 + seed, n))]);
            assert!(d <= 1e-5, "case {i}, input {seed}: max |diff| {d}");
        }
    }
}

#[test]
fn transposed_convolutions_that_cannot_be_rewritten_stay() {
    let base = || Case {
        cin: 2,
        cout: 3,
        input: vec![4, 4, 4],
        kernel: vec![4, 4, 4],
        strides: vec![2, 2, 2],
        pads: vec![1, 1, 1, 1, 1, 1],
        output_padding: None,
        bias: true,
    };
    let output_padding = Case {
        output_padding: Some(vec![1, 0, 0]),
        ..base()
    };
    let stride_1 = Case {
        strides: vec![1, 1, 1],
        pads: vec![0; 6],
        ..base()
    };
    let uneven = Case {
        kernel: vec![3, 4, 4],
        ..base()
    };
    for c in [output_padding, stride_1, uneven] {
        let bytes = c.bytes(3);
        assert_eq!(rewritten_nodes(&bytes), ["ConvTranspose"]);
        let n = 2 * 64;
        assert_eq!(
            max_diff(&bytes, &[(vec![1, 2, 4, 4, 4], values(5, n))]),
            0.0
        );
    }
}

#[test]
fn the_committed_epn_rewritten_matches_the_exported_graph() {
    let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/models/epn.onnx")).unwrap();
    let ops = rewritten_nodes(&bytes);
    // The three strided decoders are rewritten, the stride-1 one stays.
    assert_eq!(ops.iter().filter(|o| *o == "ConvTranspose").count(), 1);
    for seed in 0..3 {
        // Inputs shaped like the network's: distances in [0, 3], flags ±1, probabilities.
        let raw = values(seed, 2 * 32 * 32 * 32);
        let (d, k) = raw.split_at(32 * 32 * 32);
        let mut x: Vec<f32> = d.iter().map(|v| 1.5 * (v + 1.0)).collect();
        x.extend(k.iter().map(|v| if *v > 0.0 { 1.0 } else { -1.0 }));
        let p: Vec<f32> = values(seed + 7, 8)
            .iter()
            .map(|v| (v + 1.0) / 8.0)
            .collect();
        let diff = max_diff(&bytes, &[(vec![1, 2, 32, 32, 32], x), (vec![1, 8], p)]);
        assert!(diff <= 1e-4, "input {seed}: max |diff| {diff}");
    }
}
