//! Unit tests of the model wrappers on hand-built ONNX graphs.

use super::*;

fn assert_send_sync<T: Send + Sync>() {}

#[test]
fn models_are_send_and_sync() {
    assert_send_sync::<EpnModel>();
    assert_send_sync::<ClassifierModel>();
}

#[test]
fn encodes_channels_in_grid_order() {
    let mut sdf = Grid::cube(32, f32::NEG_INFINITY);
    *sdf.get_mut(1, 0, 0) = 0.5;
    *sdf.get_mut(0, 2, 0) = -0.25;
    *sdf.get_mut(0, 0, 3) = 7.0;
    let e = encode_partial(&sdf).unwrap();
    assert_eq!(e.len(), INPUT_LEN);
    let i = sdf.index(1, 0, 0);
    assert_eq!((e[i], e[GRID_VOXELS + i]), (0.5, 1.0));
    let i = sdf.index(0, 2, 0);
    assert_eq!((e[i], e[GRID_VOXELS + i]), (0.25, 1.0));
    let i = sdf.index(0, 0, 3);
    assert_eq!((e[i], e[GRID_VOXELS + i]), (3.0, 1.0));
    assert_eq!((e[0], e[GRID_VOXELS]), (3.0, -1.0));
    let mut df = Grid::cube(32, 2.0f32);
    *df.get_mut(5, 6, 7) = 9.0;
    let c = encode_complete(&df).unwrap();
    assert_eq!(c[df.index(5, 6, 7)], 3.0);
    assert_eq!(c[0], 2.0);
    assert!(c[GRID_VOXELS..].iter().all(|&v| v == 1.0));
    let e = encode_partial(&Grid::cube(16, 0.0)).unwrap_err();
    assert!(e.to_string().contains("[16, 16, 16]"), "{e}");
}

/// A hand-built ONNX graph: `nodes` over `inputs` → `outputs` (name, shape).
fn graph(
    inputs: &[(&str, &[usize])],
    outputs: &[(&str, &[usize])],
    nodes: Vec<pb::NodeProto>,
    inits: Vec<pb::TensorProto>,
) -> Vec<u8> {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let vi = |(name, shape): &(&str, &[usize])| pb::ValueInfoProto {
        name: name.to_string(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: 1,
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
    };
    pb::ModelProto {
        ir_version: 8,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: 17,
        }],
        graph: Some(pb::GraphProto {
            node: nodes,
            initializer: inits,
            input: inputs.iter().map(vi).collect(),
            output: outputs.iter().map(vi).collect(),
            ..Default::default()
        }),
        metadata_props: vec![pb::StringStringEntryProto {
            key: meta::CLASSES.into(),
            value: "[\"a\",\"b\"]".into(),
        }],
        ..Default::default()
    }
    .encode_to_vec()
}

fn node(op: &str, inputs: &[&str], output: &str, attrs: Vec<pb::AttributeProto>) -> pb::NodeProto {
    pb::NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        op_type: op.into(),
        name: output.into(),
        attribute: attrs,
        ..Default::default()
    }
}

fn ints(name: &str, v: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: 7,
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn f32_init(name: &str, dims: &[i64], v: &[f32]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: 1,
        raw_data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ..Default::default()
    }
}

#[test]
fn runs_a_hand_built_epn_graph_in_grid_order() {
    // df_log = input channel 0 (a 1×1×1 convolution with weights [1, 0]).
    let bytes = graph(
        &[(names::INPUT, &INPUT_SHAPE)],
        &[(names::DF_LOG, &OUTPUT_SHAPE)],
        vec![node(
            "Conv",
            &[names::INPUT, "w"],
            names::DF_LOG,
            vec![ints("kernel_shape", &[1, 1, 1])],
        )],
        vec![f32_init("w", &[1, 2, 1, 1, 1], &[1.0, 0.0])],
    );
    let m = EpnModel::from_bytes(&bytes).unwrap();
    assert_eq!(m.class_inputs(), 0);
    assert_eq!(m.classes().unwrap(), ["a".to_string(), "b".to_string()]);
    let mut sdf = Grid::cube(32, f32::NEG_INFINITY);
    *sdf.get_mut(3, 1, 2) = 0.5;
    *sdf.get_mut(0, 0, 31) = -0.25;
    let df = m.predict(&sdf, &[0.3, 0.7]).unwrap(); // ignored: no class input
    assert!((df.get(3, 1, 2) - (0.5f32.exp() - 1.0)).abs() < 1e-6);
    assert!((df.get(0, 0, 31) - (0.25f32.exp() - 1.0)).abs() < 1e-6);
    assert_eq!(*df.get(5, 5, 5), 3.0); // exp(3) − 1 clamped to the truncation
    assert!(matches!(
        m.predict(&Grid::cube(31, 0.0), &[]),
        Err(ModelError::Dims { .. })
    ));
    assert!(m.predict_log(&[0.0; 7], &[]).is_err());

    // Class variant: df_log = channel 0 + Σ class_probs.
    let bytes = graph(
        &[(names::INPUT, &INPUT_SHAPE), (names::CLASS_PROBS, &[1, 3])],
        &[(names::DF_LOG, &OUTPUT_SHAPE)],
        vec![
            node(
                "Conv",
                &[names::INPUT, "w"],
                "c",
                vec![ints("kernel_shape", &[1, 1, 1])],
            ),
            node("ReduceSum", &[names::CLASS_PROBS, "axes"], "s", vec![]),
            node("Reshape", &["s", "shape"], "s5", vec![]),
            node("Add", &["c", "s5"], names::DF_LOG, vec![]),
        ],
        vec![
            f32_init("w", &[1, 2, 1, 1, 1], &[1.0, 0.0]),
            pb::TensorProto {
                name: "axes".into(),
                dims: vec![1],
                data_type: 7,
                int64_data: vec![1],
                ..Default::default()
            },
            pb::TensorProto {
                name: "shape".into(),
                dims: vec![5],
                data_type: 7,
                int64_data: vec![1, 1, 1, 1, 1],
                ..Default::default()
            },
        ],
    );
    let m = EpnModel::from_bytes(&bytes).unwrap();
    assert_eq!(m.class_inputs(), 3);
    let input = encode_partial(&sdf).unwrap();
    let out = m.predict_log(&input, &[0.1, 0.2, 0.3]).unwrap();
    assert!((out[sdf.index(3, 1, 2)] - 1.1).abs() < 1e-6);
    assert!((out[0] - 3.6).abs() < 1e-6);
    assert!(matches!(
        m.predict_log(&input, &[0.5, 0.5]),
        Err(ModelError::Length { .. })
    ));
    assert!(matches!(
        m.predict_log(&input, &[0.5, f32::INFINITY, 0.0]),
        Err(ModelError::NonFinite)
    ));
    // The EPN wrapper refuses a graph with other tensor names.
    let e = ClassifierModel::from_bytes(&bytes).unwrap_err();
    assert!(matches!(e, ModelError::Interface(_)), "{e}");
}

#[test]
fn runs_a_hand_built_classifier_graph() {
    // embedding = channel means; probabilities = softmax of the embedding.
    let bytes = graph(
        &[(names::INPUT, &INPUT_SHAPE)],
        &[(names::PROBABILITIES, &[1, 2]), (names::EMBEDDING, &[1, 2])],
        vec![
            node(
                "ReduceMean",
                &[names::INPUT],
                "m",
                vec![ints("axes", &[2, 3, 4])],
            ),
            node("Flatten", &["m"], "f", vec![]),
            node("Softmax", &["f"], names::PROBABILITIES, vec![]),
            node("Identity", &["f"], names::EMBEDDING, vec![]),
        ],
        vec![],
    );
    let m = ClassifierModel::from_bytes(&bytes).unwrap();
    assert_eq!((m.n_classes(), m.embedding_dim()), (2, 2));
    // A complete DF of 1 everywhere: means (1, 1) → probabilities (0.5, 0.5).
    let (p, e) = m.classify(&Grid::cube(32, 1.0), true).unwrap();
    assert!((p[0] - 0.5).abs() < 1e-6 && (e[0] - 1.0).abs() < 1e-6 && (e[1] - 1.0).abs() < 1e-6);
    // A scan, all unknown: means (3, −1).
    let (_, e) = m
        .classify(&Grid::cube(32, f32::NEG_INFINITY), false)
        .unwrap();
    assert!(
        (e[0] - 3.0).abs() < 1e-5 && (e[1] + 1.0).abs() < 1e-6,
        "{e:?}"
    );
    assert!(EpnModel::from_bytes(&bytes).is_err());
}

#[test]
fn garbage_is_rejected() {
    let e = EpnModel::from_bytes(b"definitely not onnx").unwrap_err();
    assert!(
        matches!(e, ModelError::Decode(_) | ModelError::Tract(_)),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let e = ClassifierModel::load(dir.path().join("missing.onnx")).unwrap_err();
    assert!(e.to_string().contains("missing.onnx"), "{e}");
}

#[test]
fn compose_takes_known_voxels_from_the_input() {
    let mut sdf = Grid::cube(COARSE_DIM, f32::NEG_INFINITY);
    *sdf.get_mut(1, 2, 3) = 0.25;
    *sdf.get_mut(2, 2, 3) = -0.5;
    *sdf.get_mut(3, 2, 3) = -1.5;
    let pred = Grid::cube(COARSE_DIM, 2.0f32);
    let c = compose_prediction(&sdf, &pred).unwrap();
    assert_eq!(*c.get(1, 2, 3), 0.25);
    assert_eq!(*c.get(2, 2, 3), 0.5);
    assert_eq!(*c.get(3, 2, 3), 2.0);
    assert_eq!(*c.get(0, 0, 0), 2.0);
    assert!(compose_prediction(&Grid::cube(16, 0.0), &Grid::cube(16, 0.0)).is_err());
}
