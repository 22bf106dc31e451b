//! Tests of the evaluation on a tiny generated dataset.
use super::*;
use crate::pipeline::{CLASSIFIER_FILE, CompleterConfig};

#[test]
fn test_models_in_the_database_are_found() {
    use crate::database::DbEntry;
    use crate::dataset::ShapeEntry;
    let entry = |class: &str, model: &str| ShapeEntry {
        class: class.into(),
        model: model.into(),
        df: String::new(),
        df_hi: None,
        scans: Vec::new(),
        ..Default::default()
    };
    let test = [entry("chair", "a"), entry("table", "b"), entry("lamp", "c")];
    let db = [
        DbEntry {
            id: "b".into(),
            class: "table".into(),
        },
        DbEntry {
            id: "a".into(),
            class: "sofa".into(),
        },
    ];
    assert_eq!(database_overlap(&test, &db), ["table/b"]);
    assert!(database_overlap(&test, &[]).is_empty());
}

#[test]
fn plan_is_round_robin_and_limited() {
    let mut m = Manifest::new(1, 32, vec!["a".into(), "b".into()]);
    for (c, n) in [("a", 3), ("b", 1)] {
        m.splits.test.push(crate::dataset::ShapeEntry {
            class: c.into(),
            model: format!("{c}0"),
            df: format!("{c}.df"),
            df_hi: None,
            scans: (0..n).map(|i| format!("{c}{i}.sdf")).collect(),
            ..Default::default()
        });
    }
    assert_eq!(plan(&m, None).len(), 4);
    // A limit of 2 keeps one scan of each class.
    assert_eq!(plan(&m, Some(2)), vec![(0, 0), (1, 0)]);
}

/// A tiny generated dataset (one test shape per class, one trajectory, seed `seed`)
/// and a completer with a small database, in `dir`.
fn tiny_setup(dir: &std::path::Path, seed: u64) -> (PathBuf, Completer) {
    let data = dir.join("data");
    let spec = crate::datagen::DatasetSpec {
        out: data.clone(),
        train_per_class: 0,
        test_per_class: 1,
        trajectories: 1,
        seed,
        resolution: 32,
        mesh_library: None,
        noise: false,
        library_part: None,
    };
    crate::datagen::generate_dataset(&spec, &|| {}).unwrap();
    let models = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    let classifier = crate::model::ClassifierModel::load(models.join(CLASSIFIER_FILE)).unwrap();
    let fp = crate::database::fingerprint_file(models.join(CLASSIFIER_FILE)).unwrap();
    let db = dir.join("db");
    let bspec = crate::database::BuildSpec {
        per_class: 2,
        ..crate::database::BuildSpec::default_in(&db)
    };
    crate::database::build(&bspec, &classifier, fp, &|| {}).unwrap();
    let c = Completer::open(&CompleterConfig {
        models_dir: models,
        database_dir: db,
    })
    .unwrap();
    (data, c)
}

#[test]
fn evaluates_a_small_test_split() {
    let dir = tempfile::tempdir().unwrap();
    let (data, c) = tiny_setup(dir.path(), 91);
    let spec = EvalSpec {
        dataset: data,
        limit: Some(4),
        k: 3,
        max_triangles: vec![3000],
        max_simplify_error: None,
        floor: FloorMode::Remove,
        mesh_library: None,
    };
    assert_eq!(planned_scans(&spec).unwrap(), 4);
    let r = evaluate(&c, &spec, &|| {}).unwrap();
    assert_eq!(r.scans, 4);
    // Procedural shapes are made again, and their scans reproduced: every scan has the
    // true mesh and the depth metrics.
    assert_eq!((r.truth_mesh_scans, r.depth_scans), (4, 4), "{r:?}");
    let all = |m: &str| r.row(m, "all").unwrap().clone();
    // The 3D-EPN is far better than the input alone at 32³, and the synthesis rows
    // have 128³ values only.
    assert!(all("epn-unet-class").l1_32.unwrap() < 0.7 * all("input-only").l1_32.unwrap());
    assert!(all("final").l1_32.is_none() && all("final").l1_128.is_some());
    assert!(all("final").l1_128.unwrap() < all("input-only").l1_128.unwrap());
    assert!(r.timing_ms.contains_key("synthesize_128") && r.timing_ms.contains_key("total"));
    // The surface metrics are there for every method; the constrained final answer
    // keeps the observation.
    for m in METHODS {
        let row = all(m);
        for (k, _) in SURFACE_METRICS {
            let v = row.metric(k).unwrap_or_else(|| panic!("{m}: no {k}"));
            assert!(v.is_finite() && v >= 0.0, "{m} {k} = {v}");
        }
    }
    // (The input alone, upsampled with unknown voxels as far, loses the observed
    // surface next to the unknown: its fidelity is low.)
    assert!(all("final").fidelity.unwrap() > 0.9, "{:?}", all("final"));
    assert!(all("final").fidelity.unwrap() > all("input-only").fidelity.unwrap());
    assert!(
        all("final").free_violation.unwrap() < 0.02,
        "{:?}",
        all("final")
    );
    assert!(all("final").f1_2.unwrap() > all("input-only").f1_2.unwrap());
    // The simplified meshes: scored on the surface only, close to the full ones.
    let small = all("final@3000");
    assert!(small.l1_128.is_none() && small.scans == 4);
    assert!(
        small.f1_2.unwrap() > all("final").f1_2.unwrap() - 0.1,
        "{small:?} vs {:?}",
        all("final")
    );
    let [stats] = r.simplification.as_slice() else {
        panic!("{:?}", r.simplification)
    };
    assert_eq!(stats.max_triangles, 3000);
    assert!(stats.median_triangles_before > 3000.0, "{stats:?}");
    assert!(
        stats.median_triangles_after <= 3000.0 || stats.reached < 1.0,
        "{stats:?}"
    );
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), 5 * 5);
    let md = r.to_markdown();
    assert!(md.contains("| final |") && md.contains("fidelity"), "{md}");
    assert!(
        md.contains("| final@3000 |") && md.contains("## Simplification"),
        "{md}"
    );
    // A dataset without 128³ targets is refused with a reason.
    let mut m = Manifest::load(&spec.dataset).unwrap();
    for e in &mut m.splits.test {
        e.df_hi = None;
    }
    m.save(&spec.dataset).unwrap();
    let e = evaluate(&c, &spec, &|| {}).unwrap_err();
    assert!(format!("{e:#}").contains("128³ target"), "{e:#}");
}

#[test]
fn evaluates_the_api_path_from_frames() {
    use super::frames::{
        CaptureStyle, FRAME_METHODS, FRAME_METRICS, FramesSpec, evaluate_frames, planned_captures,
    };
    let dir = tempfile::tempdir().unwrap();
    let (data, c) = tiny_setup(dir.path(), 93);
    let spec = FramesSpec {
        dataset: data,
        limit: Some(2),
        styles: vec![CaptureStyle::AloneAuto, CaptureStyle::EstimatedBox],
        views: 2,
        width: 160,
        height: 120,
        k: 2,
        resolution: 64,
        mesh_library: None,
        keep_weak: false,
    };
    assert_eq!(planned_captures(&spec).unwrap(), 4);
    let r = evaluate_frames(&c, &spec, &|| {}).unwrap();
    assert!(r.failures.is_empty(), "{:?}", r.failures);
    assert_eq!((r.shapes, r.scans), (2, 4));
    for style in ["alone-auto", "estimated-box"] {
        for m in FRAME_METHODS {
            let row = r.row(style, m, "all").unwrap();
            assert_eq!(row.scans, 2, "{row:?}");
            for (k, _) in FRAME_METRICS {
                let v = row
                    .metric(k)
                    .unwrap_or_else(|| panic!("{style} {m}: no {k}"));
                assert!((0.0..=1.0).contains(&v), "{style} {m} {k} = {v}");
            }
        }
        // The input points are the readings themselves: exact depth puts them on the
        // object (precision 1), so their F-score is set by their coverage alone, and
        // none lies in front of a reading.
        let raw = r.row(style, "input-points", "all").unwrap();
        assert_eq!(raw.observed_within_1pct, Some(1.0), "{raw:?}");
        assert!(raw.ray_violation.unwrap() < 0.01, "{raw:?}");
        assert!(raw.f_2pct.unwrap() > 0.2, "{raw:?}");
        assert!(raw.precision_1pct.unwrap() > 0.95, "{raw:?}");
    }
    // The default empty-pixel policy: the object alone is carved free, the capture on
    // a floor keeps its empty pixels unknown; both are reported per style.
    let free: Vec<(&str, f32, usize)> = r
        .per_style
        .iter()
        .map(|t| (t.style.as_str(), t.empty_free, t.captures))
        .collect();
    assert_eq!(free, [("alone-auto", 1.0, 2), ("estimated-box", 0.0, 2)]);
    assert!(
        r.per_style
            .iter()
            .all(|t| (0.0..=1.0).contains(&t.class_correct))
    );
    let classes = r.rows.iter().filter(|x| x.class != "all").count() / 6;
    assert_eq!(r.rows.len(), 2 * 3 * (classes + 1));
    let md = r.to_markdown();
    assert!(
        md.contains("| estimated-box / final |")
            && md.contains("## All classes")
            && md.contains("| alone-auto | 2 |"),
        "{md}"
    );
    let out = dir.path().join("frames.json");
    r.write(&out, None).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["rows"][0]["style"], "alone-auto");
    assert_eq!(json["per_style"][1]["empty_free"], 0.0);
    assert!(json["rows"][0]["f_1pct"].is_number());
}
