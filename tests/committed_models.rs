//! The committed models (`models/*.onnx`) load in tract and do their job on shapes
//! none of them was trained or tested on (database seed range): the classifier names
//! complete and partial shapes, and the EPN's completion beats the input distances.

use shapecomplete::conventions::CLASSES;
use shapecomplete::datagen::{SeedRange, model_seed};
use shapecomplete::metrics::l1_error;
use shapecomplete::model::{ClassifierModel, EpnModel, compose_prediction};
use shapecomplete::{geometry, scan, shapes};

fn argmax(v: &[f32]) -> usize {
    (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap()
}

#[test]
fn committed_models_classify_and_complete_unseen_shapes() {
    let root = env!("CARGO_MANIFEST_DIR");
    let cls = ClassifierModel::load(format!("{root}/models/classifier.onnx")).unwrap();
    let epn = EpnModel::load(format!("{root}/models/epn.onnx")).unwrap();
    let names: Vec<&str> = cls.classes().unwrap().iter().map(|s| s.as_str()).collect();
    assert_eq!(names, CLASSES);

    let (mut right_complete, mut right_partial, mut better, mut n) = (0, 0, 0, 0);
    let (mut sum_epn, mut sum_input) = (0.0f32, 0.0f32);
    for (ci, class) in CLASSES.iter().enumerate() {
        for i in 0..2 {
            let m = shapes::generate(class, model_seed(1, SeedRange::Database, i)).unwrap();
            let df = geometry::exact_df(&m, 32).unwrap();
            let (p, e) = cls.classify(&df, true).unwrap();
            assert_eq!(p.len(), 8);
            assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4);
            assert!((e.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-3);
            right_complete += (argmax(&p) == ci) as usize;

            let opts = scan::ScanOptions {
                views: 3,
                seed: 40 + i,
                ..Default::default()
            };
            let sdf = scan::virtual_scan(&m, &opts).unwrap().sdf;
            let (probs, _) = cls.classify(&sdf, false).unwrap();
            right_partial += (argmax(&probs) == ci) as usize;

            let pred = epn.predict(&sdf, &probs).unwrap();
            assert!(pred.data().iter().all(|v| (0.0..=3.0).contains(v)));
            let done = compose_prediction(&sdf, &pred).unwrap();
            let input = sdf.map(|&v| shapecomplete::conventions::input_distance(v));
            let (a, b) = (
                l1_error(&sdf, &df, &done).unwrap(),
                l1_error(&sdf, &df, &input).unwrap(),
            );
            better += (a < b) as usize;
            sum_epn += a;
            sum_input += b;
            n += 1;
        }
    }
    // Measured with the committed models: complete 16/16, partial 16/16, EPN better on
    // 16/16 scans, mean ℓ1 0.523 vs 1.640 for the input distances.
    assert!(
        right_complete >= 13,
        "classifier on complete shapes: {right_complete}/{n}"
    );
    assert!(
        right_partial >= 12,
        "classifier on partial scans: {right_partial}/{n}"
    );
    assert!(
        better >= n - 1,
        "EPN beat the input on only {better}/{n} scans"
    );
    assert!(
        sum_epn < 0.6 * sum_input,
        "EPN mean ℓ1 {} vs input {}",
        sum_epn / n as f32,
        sum_input / n as f32
    );
    eprintln!(
        "complete {right_complete}/{n}, partial {right_partial}/{n}, EPN better {better}/{n}, \
         mean l1 EPN {:.3} vs input {:.3}",
        sum_epn / n as f32,
        sum_input / n as f32
    );
}
