//! ONNX export parity: tiny networks trained for a few steps on synthetic data (so the
//! batch-norm running statistics are not the identity), exported, loaded back through
//! `shapecomplete::model` (tract) and compared with burn's inference-mode forward pass.
#![cfg(feature = "train")]

use std::path::{Path, PathBuf};

use burn::prelude::*;
use prost::Message;
use shapecomplete::dataset::{Manifest, Split};
use shapecomplete::model::{
    ClassifierModel, EpnModel, GRID_VOXELS, encode_complete, encode_partial,
};
use shapecomplete::train::checkpoint::{LossKind, TrainOptions, load_classifier, load_epn};
use shapecomplete::train::classifier_source::to_vec;
use shapecomplete::train::models::{Classifier, Epn, EpnVariant};
use shapecomplete::train::onnx::{
    PARITY_TOLERANCE, classifier_to_onnx, epn_to_onnx, export_run, random_class_vectors,
    random_inputs, verify_classifier, verify_epn,
};
use shapecomplete::train::report::write_report;
use shapecomplete::train::synthetic::write_synthetic_dataset;
use shapecomplete::train::training::{
    ClassifierRun, EpnRun, inference_device, train_classifier, train_epn,
};

fn options(classifier: Option<&Path>) -> TrainOptions {
    TrainOptions {
        epochs: 2,
        batch: 3,
        lr: 1e-3,
        lr_step: 1,
        seed: 11,
        max_shift: 2,
        // Exercises the scale jitter's training path as well.
        max_scale: 0.1,
        loss: Some(LossKind::MaskedL1),
        classifier: classifier.map(|p| p.display().to_string()),
    }
}

/// Real inputs from the dataset: the test scans, encoded.
fn real_inputs(data: &Path) -> Vec<Vec<f32>> {
    let m = Manifest::load(data).unwrap();
    m.split(Split::Test)
        .iter()
        .map(|e| {
            encode_partial(&shapecomplete::grid::io::read_grid(data.join(&e.scans[0])).unwrap())
                .unwrap()
        })
        .collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Asserts that some batch norm of the model has non-trivial running statistics.
fn assert_trained_bn(mean: Tensor<1>, var: Tensor<1>) {
    let m = to_vec(mean).unwrap();
    let v = to_vec(var).unwrap();
    assert!(
        m.iter().any(|x| x.abs() > 1e-3),
        "running mean still zero: {m:?}"
    );
    assert!(
        v.iter().any(|x| (x - 1.0).abs() > 1e-3),
        "running var still one: {v:?}"
    );
}

fn burn_epn(model: &Epn, input: &[f32], probs: &[f32]) -> Vec<f32> {
    let device = inference_device();
    let x = Tensor::<5>::from_data(TensorData::new(input.to_vec(), [1, 2, 32, 32, 32]), &device);
    let p = model.config.variant.has_class_input().then(|| {
        Tensor::<2>::from_data(TensorData::new(probs.to_vec(), [1, probs.len()]), &device)
    });
    to_vec(model.valid().forward(x, p)).unwrap()
}

fn burn_classifier(model: &Classifier, input: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let device = inference_device();
    let x = Tensor::<5>::from_data(TensorData::new(input.to_vec(), [1, 2, 32, 32, 32]), &device);
    let out = model.valid().forward(x);
    (
        to_vec(out.probabilities()).unwrap(),
        to_vec(out.normalized_embedding()).unwrap(),
    )
}

fn train_tiny_classifier(data: &Path, out: PathBuf) -> PathBuf {
    let run = ClassifierRun {
        data: data.to_path_buf(),
        out: out.clone(),
        width: 4,
        embedding_dim: 8,
        options: options(None),
        resume: false,
        max_minutes: None,
        progress: false,
    };
    let s = train_classifier(&run).unwrap();
    assert_eq!(s.history.len(), 2);
    assert!(s.steps >= 4, "{} steps", s.steps);
    out
}

#[test]
fn exported_models_match_burn_and_tampering_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    // 3 classes × 2 training shapes × 2 scans = 12 training scans (+ 6 complete shapes
    // for the classifier); 3 test scans.
    write_synthetic_dataset(&data, 3, [2, 1], 2).unwrap();
    let real = real_inputs(&data);
    let device = inference_device();

    // Classifier.
    let crun = train_tiny_classifier(&data, tmp.path().join("classifier"));
    let connx = tmp.path().join("classifier.onnx");
    let report = export_run(&crun, &connx).unwrap();
    assert!(
        report.max_abs_diff <= PARITY_TOLERANCE && report.cases >= 5,
        "{report:?}"
    );
    let (state, classifier) = load_classifier(&crun, &device).unwrap();
    assert_trained_bn(
        classifier.conv2.bn.as_ref().unwrap().running_mean.value(),
        classifier.conv2.bn.as_ref().unwrap().running_var.value(),
    );
    let tract = ClassifierModel::load(&connx).unwrap();
    assert_eq!(tract.n_classes(), 3);
    assert_eq!(tract.embedding_dim(), 8);
    assert_eq!(tract.classes().unwrap(), state.classes.as_slice());
    let m = Manifest::load(&data).unwrap();
    let df = shapecomplete::grid::io::read_grid(data.join(&m.splits.test[0].df)).unwrap();
    let mut checks = real.clone();
    checks.push(encode_complete(&df).unwrap());
    checks.extend(random_inputs(2, 5));
    for input in &checks {
        let (tp, te) = tract.classify_encoded(input).unwrap();
        let (bp, be) = burn_classifier(&classifier, input);
        assert!(
            max_diff(&tp, &bp) <= PARITY_TOLERANCE,
            "probabilities differ by {}",
            max_diff(&tp, &bp)
        );
        assert!(
            max_diff(&te, &be) <= PARITY_TOLERANCE,
            "embeddings differ by {}",
            max_diff(&te, &be)
        );
        assert!((tp.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!((te.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-4);
    }
    // The Grid-level entry point gives the same as the encoded one.
    let (p1, _) = tract.classify(&df, true).unwrap();
    let (p2, _) = tract
        .classify_encoded(&encode_complete(&df).unwrap())
        .unwrap();
    assert_eq!(p1, p2);
    // Tampering with one weight of the graph must make the check refuse.
    let mut proto = classifier_to_onnx(&classifier.valid(), &state.classes).unwrap();
    tamper(&mut proto, "embed.weight");
    let e = verify_classifier(&proto.encode_to_vec(), &classifier, &checks)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("export refused") && e.contains("max |diff|"),
        "{e}"
    );

    // The three EPN variants.
    for variant in EpnVariant::ALL {
        let out = tmp.path().join(variant.name());
        let run = EpnRun {
            data: data.clone(),
            out: out.clone(),
            variant,
            width: 4,
            options: options(variant.has_class_input().then_some(connx.as_path())),
            resume: false,
            max_minutes: None,
            progress: false,
        };
        let s = train_epn(&run).unwrap();
        assert_eq!(s.history.len(), 2);
        assert!(
            s.history
                .iter()
                .all(|r| r.test_metric.is_some_and(|m| m.is_finite()))
        );
        let onnx_path = tmp.path().join(format!("{}.onnx", variant.name()));
        let report = export_run(&out, &onnx_path).unwrap();
        assert!(
            report.max_abs_diff <= PARITY_TOLERANCE,
            "{variant}: {report:?}"
        );

        let (state, model) = load_epn(&out, &device).unwrap();
        let bn = model.dec2.bn.as_ref().unwrap();
        assert_trained_bn(bn.running_mean.value(), bn.running_var.value());
        let tract = EpnModel::load(&onnx_path).unwrap();
        let n = if variant.has_class_input() { 3 } else { 0 };
        assert_eq!(tract.class_inputs(), n);
        let mut inputs = real.clone();
        inputs.extend(random_inputs(2, 9));
        let probs = random_class_vectors(inputs.len(), 3, 4);
        for (input, p) in inputs.iter().zip(&probs) {
            let t = tract.predict_log(input, p).unwrap();
            let b = burn_epn(&model, input, p);
            assert_eq!(t.len(), GRID_VOXELS);
            let d = max_diff(&t, &b);
            assert!(
                d <= PARITY_TOLERANCE,
                "{variant}: tract vs burn max |diff| {d}"
            );
        }
        // predict() applies exp(x) − 1 and clamps to [0, 3].
        let sdf =
            shapecomplete::grid::io::read_grid(data.join(&m.splits.test[0].scans[0])).unwrap();
        let df = tract.predict(&sdf, &probs[0]).unwrap();
        let raw = tract
            .predict_log(&encode_partial(&sdf).unwrap(), &probs[0])
            .unwrap();
        for (v, r) in df.data().iter().zip(&raw) {
            assert!((v - (r.exp() - 1.0).clamp(0.0, 3.0)).abs() < 1e-6);
        }
        if variant.has_class_input() {
            assert!(
                tract.predict(&sdf, &[0.5, 0.5]).is_err(),
                "wrong class-vector length accepted"
            );
            assert!(tract.predict(&sdf, &[f32::NAN, 0.5, 0.5]).is_err());
        }
        assert!(
            tract
                .predict(&shapecomplete::grid::Grid::cube(16, 0.0), &probs[0])
                .is_err()
        );

        // A tampered graph is refused, naming the difference.
        let mut proto = epn_to_onnx(&model.valid(), &state.classes).unwrap();
        tamper(&mut proto, "dec2.weight");
        let e = verify_epn(&proto.encode_to_vec(), &model, &inputs, &probs)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("export refused") && e.contains("max |diff|"),
            "{variant}: {e}"
        );
        // So is an export whose weights belong to another network (one more epoch).
        let more = EpnRun {
            resume: true,
            options: TrainOptions {
                epochs: 3,
                ..run.options.clone()
            },
            ..run
        };
        train_epn(&more).unwrap();
        let (_, newer) = load_epn(&out, &device).unwrap();
        let stale = epn_to_onnx(&model.valid(), &state.classes)
            .unwrap()
            .encode_to_vec();
        let e = verify_epn(&stale, &newer, &inputs, &probs)
            .unwrap_err()
            .to_string();
        assert!(e.contains("export refused"), "{variant}: {e}");
    }

    // The report of the runs, its classifier given as the exported .onnx (as for the
    // committed classifier, whose run is gone): that file's row comes first and serves
    // the EPN rows; a folder or a classifier of other classes is refused.
    let runs = [tmp.path().join("epn-unet-class"), crun.clone()];
    let out = tmp.path().join("report");
    let r = write_report(&data, &runs, Some(&connx), &out, false).unwrap();
    assert_eq!(r.classification.len(), 3, "{:?}", r.classification);
    assert_eq!(r.classification[0].run, connx.display().to_string());
    assert!(r.classification[0].method.contains("classifier.onnx"));
    assert!(r.classification[1].method.contains("w4"));
    assert!(r.classification[2].method.contains("on the prediction"));
    assert_eq!(r.completion.len(), 3);
    assert!(out.join("report.md").exists() && out.join("report.json").exists());
    let e = write_report(&data, &runs, Some(&crun), &out, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected an exported .onnx"), "{e}");
    let other = tmp.path().join("other");
    let mut renamed = write_synthetic_dataset(&other, 2, [2, 1], 2).unwrap();
    renamed.classes.reverse();
    renamed.save(&other).unwrap();
    let e = write_report(&other, &[crun.clone()], Some(&connx), &out, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("differ from the dataset's"), "{e}");
}

/// Adds 0.05 to every value of one initializer.
fn tamper(proto: &mut tract_onnx::pb::ModelProto, name: &str) {
    let g = proto.graph.as_mut().unwrap();
    let t = g
        .initializer
        .iter_mut()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("no initializer {name}"));
    let vals: Vec<f32> = t
        .raw_data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()) + 0.05)
        .collect();
    t.raw_data = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
}
