use std::path::PathBuf;

use super::*;
use crate::conventions::{ISO_LEVEL, ObjectFrame, TRUNCATION};
use crate::grid::Grid;
use crate::mesh::isosurface::marching_cubes_in_frame;
use crate::model::{ClassifierModel, EpnModel};

fn models() -> (ClassifierModel, EpnModel) {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    (
        ClassifierModel::load(dir.join(CLASSIFIER_FILE)).unwrap(),
        EpnModel::load(dir.join(EPN_FILE)).unwrap(),
    )
}

fn completer() -> Completer {
    let (c, e) = models();
    Completer::from_parts(c, e, None).unwrap()
}

/// [`completer`] without the heading stage (on by default): for tests of the other
/// stages that compare the answer with what they compute from the scan as it is.
fn canonical_completer() -> Completer {
    completer()
        .with_heading(
            crate::heading::HeadingMode::Canonical,
            crate::heading::HeadingSearch::default(),
        )
        .unwrap()
}

/// A completer over a small database (2 shapes per class) built in a temp dir.
fn completer_with_database() -> (tempfile::TempDir, Completer) {
    let dir = tempfile::tempdir().unwrap();
    let models_dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    let (classifier, _) = models();
    let fp = crate::database::fingerprint_file(models_dir.join(CLASSIFIER_FILE)).unwrap();
    let spec = crate::database::BuildSpec {
        per_class: 2,
        ..crate::database::BuildSpec::default_in(dir.path())
    };
    crate::database::build(&spec, &classifier, fp, &|| {}).unwrap();
    let c = Completer::open(&CompleterConfig {
        models_dir,
        database_dir: dir.path().to_path_buf(),
    })
    .unwrap();
    (dir, c)
}

/// The answer's mesh as the mesh stage makes it from `df` and `scan` at `dim`.
fn signed_mesh(df: &Grid<f32>, scan: &PartialScan, dim: usize) -> crate::mesh::Mesh {
    let observed = observed_level(scan, dim).unwrap();
    crate::surface::signed_field(df, Some(&observed), &Default::default())
        .unwrap()
        .mesh()
}

fn scan_of(class: &str, seed: u64) -> PartialScan {
    let mesh = crate::shapes::generate(class, seed).unwrap();
    let opts = crate::scan::ScanOptions::default();
    let vs = crate::scan::virtual_scan(&mesh, &opts).unwrap();
    PartialScan::new(vs.sdf, None).unwrap()
}

#[test]
fn class_filters_allow_the_probable_classes() {
    let p = [0.05, 0.6, 0.25, 0.1];
    assert_eq!(ClassFilter::Any.allowed(&p), vec![0, 1, 2, 3]);
    assert_eq!(ClassFilter::Predicted.allowed(&p), vec![1]);
    assert_eq!(ClassFilter::Mass(0.8).allowed(&p), vec![1, 2]);
    assert_eq!(ClassFilter::Mass(0.5).allowed(&p), vec![1]);
    assert_eq!(ClassFilter::Mass(1.0).allowed(&p), vec![1, 2, 3, 0]);
    assert_eq!("any".parse::<ClassFilter>(), Ok(ClassFilter::Any));
    assert_eq!(
        "predicted".parse::<ClassFilter>(),
        Ok(ClassFilter::Predicted)
    );
    assert_eq!(
        "mass:0.9".parse::<ClassFilter>(),
        Ok(ClassFilter::Mass(0.9))
    );
    for bad in ["mass:0", "mass:1.5", "mass:x", "top"] {
        let e = bad.parse::<ClassFilter>().unwrap_err();
        assert!(e.contains("expected any, predicted or mass:P"), "{e}");
    }
}

#[test]
fn fine_observations_are_checked_and_looked_up_by_level() {
    let scan = PartialScan::new(Grid::cube(32, 1.0), None).unwrap();
    assert_eq!(scan.finest_observed(), 32);
    assert!(scan.observation(64).is_none());
    assert_eq!(scan.observation(32).unwrap().dims(), [32; 3]);
    let e = scan
        .clone()
        .with_observation(Grid::cube(48, 1.0))
        .unwrap_err();
    assert!(e.to_string().starts_with("dims:"), "{e}");
    let mut bad = Grid::cube(64, 1.0);
    *bad.get_mut(4, 5, 6) = f32::NAN;
    let e = scan.clone().with_observation(bad).unwrap_err();
    assert!(e.to_string().contains("(4, 5, 6)"), "{e}");
    let scan = scan
        .with_observation(Grid::cube(128, 2.0))
        .unwrap()
        .with_observation(Grid::cube(64, 1.0))
        .unwrap()
        .with_observation(Grid::cube(64, 0.5))
        .unwrap();
    assert_eq!(scan.finest_observed(), 128);
    assert_eq!(scan.observation(64).unwrap().data()[0], 0.5);
    assert_eq!(scan.observation(128).unwrap().dims(), [128; 3]);
}

#[test]
fn rejects_bad_scans_and_options() {
    let e = PartialScan::new(Grid::cube(16, 1.0), None).unwrap_err();
    assert!(e.to_string().starts_with("dims:"), "{e}");
    let mut g = Grid::cube(32, 1.0);
    *g.get_mut(1, 2, 3) = f32::NAN;
    let e = PartialScan::new(g, None).unwrap_err();
    assert!(e.to_string().contains("(1, 2, 3)"), "{e}");
    let mut g = Grid::cube(32, 1.0);
    g.data_mut()[5] = f32::INFINITY;
    assert!(PartialScan::new(g, None).is_err());
    let mut g = Grid::cube(32, 1.0);
    g.data_mut()[5] = f32::NEG_INFINITY;
    assert!(PartialScan::new(g, None).is_ok());
    let o = CompletionOptions {
        resolution: 48,
        ..Default::default()
    };
    assert!(
        o.validate()
            .unwrap_err()
            .to_string()
            .starts_with("resolution:")
    );
    let o = CompletionOptions {
        k: 0,
        ..Default::default()
    };
    assert!(o.validate().unwrap_err().to_string().starts_with("k:"));
    for (t, e, field) in [
        (Some(5), None, "max_triangles:"),
        (Some(usize::MAX), None, "max_triangles:"),
        (Some(1000), Some(0.0), "max_simplify_error:"),
        (Some(1000), Some(f32::NAN), "max_simplify_error:"),
        (
            None,
            Some(0.01),
            "max_simplify_error: only applies with max_triangles",
        ),
    ] {
        let o = CompletionOptions {
            max_triangles: t,
            max_simplify_error: e,
            ..Default::default()
        };
        let m = o.validate().unwrap_err().to_string();
        assert!(m.starts_with(field), "{m}");
    }
}

#[test]
fn simplifies_the_final_mesh_when_asked() {
    let c = completer();
    let scan = scan_of(
        "sofa",
        crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 1),
    );
    let opts = CompletionOptions {
        resolution: 32,
        include_coarse: true,
        ..Default::default()
    };
    let full = c.complete(&scan, &opts).unwrap();
    assert!(full.simplification.is_none());
    assert!(full.stage_millis(Stage::Optimize).is_some());
    let n = full.mesh.triangle_count();
    let budget = n / 4;
    let small = c
        .complete(
            &scan,
            &CompletionOptions {
                max_triangles: Some(budget),
                max_simplify_error: Some(0.05),
                ..opts.clone()
            },
        )
        .unwrap();
    let r = small.simplification.unwrap();
    assert_eq!((r.triangles_before, r.max_triangles), (n, budget));
    assert_eq!(r.triangles_after, small.mesh.triangle_count());
    assert!(r.reached && r.triangles_after <= budget, "{r:?}");
    assert!(r.error > 0.0 && r.error <= 0.05, "{r:?}");
    // Only the final mesh is simplified; the coarse one is the same surface.
    assert_eq!(
        crate::mesh::triangle_set(small.coarse_mesh.as_ref().unwrap()),
        crate::mesh::triangle_set(&signed_mesh(&small.coarse_df, &scan, 32))
    );
}

#[test]
fn completes_a_scan_in_world_units() {
    let c = canonical_completer();
    let scan = scan_of(
        "chair",
        crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 0),
    );
    let plain = c
        .complete(
            &scan,
            &CompletionOptions {
                resolution: 32,
                include_coarse: true,
                include_input: true,
                ..Default::default()
            },
        )
        .unwrap();
    assert_eq!(plain.class, "chair");
    assert!(plain.mesh.triangles.len() > 200);
    assert!(plain.input_mesh.as_ref().unwrap().triangles.len() > 50);
    assert_eq!(
        plain.coarse_mesh.as_ref().unwrap().triangles.len(),
        plain.mesh.triangles.len()
    );
    let p: f32 = plain.class_probabilities.iter().map(|(_, p)| p).sum();
    assert!((p - 1.0).abs() < 1e-3);
    assert!(plain.stage_millis(Stage::Predict).is_some());

    let frame = ObjectFrame::from_grid_box([1.0, 2.0, 3.0], [0.5, 0.5, 0.5]).unwrap();
    let scan_w = PartialScan::new(scan.sdf().clone(), Some(frame)).unwrap();
    let world = c
        .complete(
            &scan_w,
            &CompletionOptions {
                resolution: 32,
                ..Default::default()
            },
        )
        .unwrap();
    for (a, b) in plain.mesh.positions.iter().zip(&world.mesh.positions) {
        let back = frame.to_object(*b);
        for k in 0..3 {
            assert!((a[k] - back[k]).abs() < 1e-3);
        }
        for k in 0..3 {
            assert!(b[k] >= [1.0, 2.0, 3.0][k] - 1e-3 && b[k] <= [1.5, 2.5, 3.5][k] + 1e-3);
        }
    }
}

#[test]
fn without_a_database_only_32_is_available() {
    let c = completer();
    assert_eq!(c.info().resolutions, vec![32]);
    let scan = scan_of("table", 5);
    let e = c
        .complete(&scan, &CompletionOptions::default())
        .unwrap_err();
    assert!(matches!(e, PipelineError::InvalidInput(_)), "{e}");
}

#[test]
fn the_classify_stage_averages_over_the_shifted_scans() {
    let c = canonical_completer();
    let scan = scan_of("table", 5);
    let avg = c.classify_averaged(scan.sdf()).unwrap();
    let mut want = c.classify(scan.sdf()).unwrap().0;
    for s in CLASSIFY_SHIFTS {
        let g = scan.sdf().shifted(s, crate::conventions::UNKNOWN);
        assert_eq!(
            *g.get(16, 16, 16),
            *scan.sdf().get(
                (16 - s[0]) as usize,
                (16 - s[1]) as usize,
                (16 - s[2]) as usize
            )
        );
        for (w, p) in want.iter_mut().zip(c.classify(&g).unwrap().0) {
            *w += p;
        }
    }
    for (a, w) in avg.iter().zip(&want) {
        assert!((a - w / 7.0).abs() < 1e-6, "{a} vs {}", w / 7.0);
    }
    assert!((avg.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    assert_ne!(avg, c.classify(scan.sdf()).unwrap().0);
    // A completion reports the plain probabilities by default, the mean when asked.
    let opts = CompletionOptions {
        resolution: 32,
        ..Default::default()
    };
    let probs = |done: &Completion| -> Vec<f32> {
        done.class_probabilities.iter().map(|(_, p)| *p).collect()
    };
    assert!(!c.class_tta());
    assert_eq!(
        probs(&c.complete(&scan, &opts).unwrap()),
        c.classify(scan.sdf()).unwrap().0
    );
    let c = c.with_class_tta(true);
    assert_eq!(probs(&c.complete(&scan, &opts).unwrap()), avg);
}

#[test]
fn full_pipeline_retrieves_and_synthesizes_to_128() {
    let (_dir, c) = completer_with_database();
    assert_eq!(c.info().database_shapes, 16);
    let scan = scan_of(
        "airplane",
        crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 3),
    );
    let mut seen = Vec::new();
    let done = c
        .complete_with_progress(
            &scan,
            &CompletionOptions {
                include_neighbours: true,
                include_df: true,
                ..Default::default()
            },
            &mut |t| seen.push(t.stage),
        )
        .unwrap();
    // Every stage ran (the heading stage's two are on by default), in order.
    assert_eq!(seen, Stage::ALL);
    let df = done.df.as_ref().unwrap();
    assert_eq!(df.dims(), [128, 128, 128]);
    assert_eq!(done.neighbours.len(), 3);
    // An airplane's nearest database shapes are airplanes.
    assert_eq!(done.neighbours[0].class, "airplane");
    assert!(
        done.neighbours
            .windows(2)
            .all(|w| w[0].distance <= w[1].distance)
    );
    for n in &done.neighbours {
        assert!(n.mesh.as_ref().unwrap().triangles.len() > 1000);
    }
    // The 128³ mesh is much finer than the coarse one and lies in the object cube.
    let coarse_tris = marching_cubes_in_frame(&done.coarse_df, ISO_LEVEL)
        .triangles
        .len();
    assert!(
        done.mesh.triangles.len() > 4 * coarse_tris,
        "{} vs {coarse_tris}",
        done.mesh.triangles.len()
    );
    let (lo, hi) = done.mesh.bounds().unwrap();
    assert!(lo.iter().all(|&v| v >= 0.0) && hi.iter().all(|&v| v <= 32.0));
    // The answer keeps the observation: no surface where the scan saw free space.
    let observed = observed_level(&scan, 128).unwrap();
    for (i, &v) in df.data().iter().enumerate() {
        if observed.is_free(i) {
            assert_eq!(v, TRUNCATION, "voxel {i} was observed free");
        }
    }
}

#[test]
fn retrieval_keeps_to_the_allowed_classes_and_fills_up() {
    let (_dir, c) = completer_with_database();
    let scan = scan_of("chair", 11);
    let (_, embedding) = c.classify(scan.sdf()).unwrap();
    // Pretend the classifier is sure of "boat": only boats come back, nearest first.
    let mut probs = vec![0.0f32; c.classes().len()];
    probs[crate::conventions::class_id("boat").unwrap()] = 1.0;
    let hits = c
        .retrieve_filtered(&embedding, 2, &probs, ClassFilter::Predicted)
        .unwrap();
    assert_eq!(hits.len(), 2);
    assert!(hits.iter().all(|h| h.class == "boat"), "{hits:?}");
    assert!(hits[0].distance <= hits[1].distance);
    // More than the database holds of the class: the nearest others fill up.
    let hits = c
        .retrieve_filtered(&embedding, 5, &probs, ClassFilter::Predicted)
        .unwrap();
    assert_eq!(hits.len(), 5);
    assert_eq!(hits.iter().filter(|h| h.class == "boat").count(), 2);
    assert_eq!(c.class_filter(), DEFAULT_CLASS_FILTER);
    let any = c.retrieve(&embedding, 3).unwrap();
    assert_eq!(any.len(), 3);
}

#[test]
fn the_heading_stage_keeps_what_a_turned_scan_saw() {
    // A TSDF-only scan of a turned object, completed at 128³ with the heading stage (on
    // by default): the DF is turned back and held to the original observation, and the
    // mesh made from it in the scan's frame (a mesh made in the canonical frame and
    // turned back measured fidelity 0.878 and 0.8% free violation here, against 0.973
    // and 0).
    let (_dir, c) = completer_with_database();
    let seed = crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 5);
    let mut mesh = crate::shapes::generate("sofa", seed).unwrap();
    mesh.rotate_yaw(0.7);
    mesh.normalize_to_object_frame().unwrap();
    let opts = crate::scan::ScanOptions {
        views: 3,
        ..Default::default()
    };
    let scan =
        PartialScan::new(crate::scan::virtual_scan(&mesh, &opts).unwrap().sdf, None).unwrap();
    let with_df = CompletionOptions {
        include_df: true,
        ..Default::default()
    };
    let done = c.complete(&scan, &with_df).unwrap();
    let df = done.df.as_ref().unwrap();
    assert_eq!(df.dims(), [128, 128, 128]);
    let observed = observed_level(&scan, 128).unwrap();
    let truth = crate::geometry::exact_df_levels(&mesh, &[128])
        .unwrap()
        .pop()
        .unwrap();
    let iso = crate::conventions::mesh_iso_level(128);
    let s = crate::quality::surface_scores(df, &truth, &observed, iso);
    assert!(s.fidelity > 0.99, "{s:?}");
    assert!(s.free_violation < 0.002, "{s:?}");
    // The mesh is the answer's signed DF's zero level, in the scan's frame, made from
    // the turned-back DF and the original scan.
    let again = signed_mesh(df, &scan, 128);
    assert_eq!(
        crate::mesh::triangle_set(&again),
        crate::mesh::triangle_set(&marching_cubes_in_frame(done.sdf.as_ref().unwrap(), 0.0))
    );
    assert_eq!(
        crate::mesh::triangle_set(&done.mesh),
        crate::mesh::triangle_set(&again)
    );
    // Without the DFs: none come back, and the answer is the same.
    let lean = c.complete(&scan, &CompletionOptions::default()).unwrap();
    assert!(lean.df.is_none() && lean.sdf.is_none());
    assert_eq!(
        crate::mesh::triangle_set(&lean.mesh),
        crate::mesh::triangle_set(&done.mesh)
    );
}

#[test]
fn max_triangles_is_a_cap_on_tsdf_and_frame_requests() {
    use super::flow::{FlowInput, FlowOptions, run};
    let (_dir, c) = completer_with_database();
    let scan = scan_of(
        "chair",
        crate::datagen::model_seed(77, crate::datagen::SeedRange::Test, 2),
    );
    let (spec, frames) = crate::bench::sample_frames(&crate::web::SAMPLES[0], 3, 0.0).unwrap();
    for n in [500, 5000, 50_000] {
        let opts = CompletionOptions {
            max_triangles: Some(n),
            ..Default::default()
        };
        let inputs = [
            FlowInput::Scan {
                scan: scan.clone(),
                floor: crate::capture::FloorMode::Remove,
            },
            FlowInput::Captured(crate::capture::capture(&spec, &frames, None).unwrap()),
        ];
        for input in inputs {
            let framed = matches!(input, FlowInput::Captured(_));
            let done = run(&c, input, &opts, FlowOptions::default(), &mut |_| {}).unwrap();
            let m = &done.completion.mesh;
            let r = done.completion.simplification.unwrap();
            m.validate().unwrap();
            assert!(
                m.triangle_count() <= n && m.triangle_count() > 0,
                "{n} {framed}: {r:?}"
            );
            assert!(
                r.reached && r.triangles_after == m.triangle_count(),
                "{r:?}"
            );
            assert!(r.error.is_finite(), "{r:?}");
        }
    }
}

/// The end-to-end colour path: 3 rendered frames of a known shape with a synthetic
/// colour (a smooth function of the world position), completed; the answer's seen
/// vertices carry the colour of their position, and PLY, GLB and USDZ carry it.
#[test]
fn a_coloured_capture_comes_back_coloured() {
    use super::flow::{FlowInput, FlowOptions, run};
    use crate::mesh::MeshFormat;
    let (_dir, c) = completer_with_database();
    let (spec, mut frames) = crate::bench::sample_frames(&crate::web::SAMPLES[0], 3, 0.0).unwrap();
    let color_of = |p: [f32; 3]| p.map(|v| ((v + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8);
    crate::capture::color::synthetic_colors(&spec, &mut frames, color_of);
    let captured = crate::capture::capture(&spec, &frames, None).unwrap();
    let grid = captured.color.clone().unwrap();
    let frame = *captured.scan.frame().unwrap();
    let done = run(
        &c,
        FlowInput::Captured(captured),
        &CompletionOptions::default(),
        FlowOptions::default(),
        &mut |_| {},
    )
    .unwrap();
    let m = &done.completion.mesh;
    m.validate().unwrap();
    assert_eq!(m.colors.len(), m.vertex_count());
    let report = done.color.unwrap();
    assert_eq!(report.seen + report.carried + report.grey, m.vertex_count());
    // Which vertices were seen (the same rule the flow applied).
    let mut again = m.clone();
    let (seen, r2) =
        crate::mesh::color::paint(&mut again, &grid, |p| frame.to_object(p).map(|v| v * 4.0));
    assert_eq!((r2, &again.colors), (report, &m.colors));
    assert!(
        report.seen * 3 > m.vertex_count(),
        "{report:?} of {} vertices",
        m.vertex_count()
    );
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (v, &s) in seen.iter().enumerate() {
        if s {
            let want = color_of(m.positions[v]);
            sum += (0..3)
                .map(|a| (f64::from(m.colors[v][a]) - f64::from(want[a])).abs())
                .sum::<f64>()
                / 3.0;
            n += 1;
        }
    }
    let mean = sum / n as f64;
    eprintln!(
        "mean colour error on the seen surface: {mean:.2} / 255 per channel over {n} \
         vertices ({report:?})"
    );
    assert!(mean < 6.0, "mean colour error {mean}");
    // The writers carry it.
    let ply = crate::mesh::io::parse_ply(&MeshFormat::Ply.encode(m)).unwrap();
    assert_eq!(ply.colors, m.colors);
    let glb = MeshFormat::Glb.encode(m);
    assert!(glb.windows(7).any(|w| w == b"COLOR_0"));
    let usdz = String::from_utf8_lossy(&MeshFormat::Usdz.encode(m)).to_string();
    assert!(usdz.contains("color3f[] primvars:displayColor = [("));
    assert!(usdz.contains("interpolation = \"vertex\"\n        )\n        uniform token"));
    // Without colour images: no colours, no report, the writers as before.
    let (spec, frames) = crate::bench::sample_frames(&crate::web::SAMPLES[0], 3, 0.0).unwrap();
    let captured = crate::capture::capture(&spec, &frames, None).unwrap();
    assert!(captured.color.is_none());
    let plain = run(
        &c,
        FlowInput::Captured(captured),
        &CompletionOptions::default(),
        FlowOptions::default(),
        &mut |_| {},
    )
    .unwrap();
    assert!(plain.color.is_none() && plain.completion.mesh.colors.is_empty());
    assert_eq!(plain.completion.mesh.positions, m.positions);
}
