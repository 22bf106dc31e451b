use super::*;
use crate::conventions::is_known;
use crate::pipeline::{CLASSIFIER_FILE, Completer, CompletionOptions, EPN_FILE};

fn completer() -> Completer {
    let dir = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    let c = crate::model::ClassifierModel::load(dir.join(CLASSIFIER_FILE)).unwrap();
    let e = crate::model::EpnModel::load(dir.join(EPN_FILE)).unwrap();
    Completer::from_parts(c, e, None).unwrap()
}

/// A procedural test-range shape turned by `yaw_deg` and fitted again (as
/// `dataset --heading random` makes it), its scan and its exact 32³ DF.
/// A scan of the class's first sub-type: one the committed classifier was trained on
/// (the sub-types added since are new to it until the models are retrained).
fn turned_scan(class: &str, index: u64, yaw_deg: f32, views: usize) -> (Grid<f32>, Grid<f32>) {
    let subtype = crate::shapes::subtypes(class).unwrap()[0];
    turned_scan_of(class, subtype, index, yaw_deg, views)
}

fn turned_scan_of(
    class: &str,
    subtype: &str,
    index: u64,
    yaw_deg: f32,
    views: usize,
) -> (Grid<f32>, Grid<f32>) {
    let seed = crate::datagen::model_seed(61, crate::datagen::SeedRange::Test, index);
    let mut mesh = crate::shapes::generate_subtype(class, subtype, seed).unwrap();
    mesh.rotate_yaw(yaw_deg.to_radians());
    mesh.normalize_to_object_frame().unwrap();
    let opts = crate::scan::ScanOptions {
        views,
        seed: 3,
        keep_frames: false,
        fraction_samples: 100,
        ..Default::default()
    };
    let sdf = crate::scan::virtual_scan(&mesh, &opts).unwrap().sdf;
    let df = crate::geometry::exact_df_levels(&mesh, &[32])
        .unwrap()
        .pop()
        .unwrap();
    (sdf, df)
}

fn angle_error_deg(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU).to_degrees();
    d.min(360.0 - d)
}

#[test]
fn transforms_round_trip() {
    for (yaw, scale) in [(0.3f32, 1.0f32), (2.0, 0.8), (5.5, 1.3)] {
        let t = HeadingTransform { yaw, scale };
        for p in [[1.0f32, 2.0, 3.0], [16.0, 16.0, 16.0], [30.0, 5.0, 0.5]] {
            let back = t.to_scan(t.to_canonical(p));
            let there = t.to_canonical(t.to_scan(p));
            for a in 0..3 {
                assert!((back[a] - p[a]).abs() < 1e-4, "{back:?} {p:?}");
                assert!((there[a] - p[a]).abs() < 1e-4, "{there:?} {p:?}");
            }
        }
    }
    // R_y(90°) turns +x into −z (right-handed about +y).
    let q = yaw_point([26.0, 7.0, 16.0], std::f32::consts::FRAC_PI_2);
    assert!((q[0] - 16.0).abs() < 1e-4 && q[1] == 7.0 && (q[2] - 6.0).abs() < 1e-4);
    let mut m = crate::shapes::generate("chair", 5).unwrap();
    let before = m.positions.clone();
    m.rotate_yaw(1.1);
    assert!(
        m.positions
            .iter()
            .zip(&before)
            .any(|(a, b)| (a[0] - b[0]).abs() > 1.0)
    );
    m.rotate_yaw(-1.1);
    for (a, b) in m.positions.iter().zip(&before) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-3);
        }
    }
}

#[test]
fn a_quarter_turn_permutes_voxels_exactly() {
    let (sdf, _) = turned_scan("table", 0, 0.0, 2);
    let r = rotate_tsdf_yaw(&sdf, std::f32::consts::FRAC_PI_2);
    // Output voxel (x, y, z) reads the source at R(−90°) of its centre: (31 − z, y, x).
    for z in 0..32 {
        for y in 0..32 {
            for x in 0..32 {
                let want = *sdf.get(31 - z, y, x);
                let got = *r.get(x, y, z);
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "({x},{y},{z}): {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn tsdf_turn_keeps_unknown_unknown_and_round_trips() {
    // A bulky shape: parts thinner than a voxel (legs) lose their surface in any
    // resampling, which is not what this measures.
    let (sdf, _) = turned_scan_of("chair", "club_chair", 1, 0.0, 1);
    let yaw = 0.6;
    let there = rotate_tsdf_yaw(&sdf, yaw);
    let back = rotate_tsdf_yaw(&there, -yaw);
    let (mut known, mut kept, mut unknown, mut stayed) = (0, 0, 0, 0);
    let mut surface_err = Vec::new();
    // Inside the cylinder a turn keeps in the cube (the cube's corners leave it).
    let inside = |i: usize| {
        let [x, _, z] = crate::conventions::unlinear_index(sdf.dims(), i);
        let (dx, dz) = (x as f32 + 0.5 - 16.0, z as f32 + 0.5 - 16.0);
        dx * dx + dz * dz < 14.0 * 14.0
    };
    for (i, (&a, &b)) in sdf.data().iter().zip(back.data()).enumerate() {
        if !inside(i) {
            continue;
        }
        if is_known(a) {
            known += 1;
            kept += is_known(b) as usize;
            if a.abs() < 1.0 && b.is_finite() {
                surface_err.push((a - b).abs());
            }
        } else if a == UNKNOWN {
            unknown += 1;
            stayed += (!is_known(b)) as usize;
        }
    }
    assert!(known > 1000 && unknown > 1000, "{known} {unknown}");
    assert!(kept as f32 > 0.95 * known as f32, "{kept}/{known}");
    assert!(stayed as f32 > 0.97 * unknown as f32, "{stayed}/{unknown}");
    let mean = surface_err.iter().sum::<f32>() / surface_err.len() as f32;
    eprintln!(
        "TSDF round trip ±{yaw} rad: known kept {kept}/{known}, unknown kept \
         {stayed}/{unknown}, mean |Δsdf| at the surface {mean:.3} voxels"
    );
    assert!(
        mean < 0.25,
        "mean surface error {mean} voxels after a round trip"
    );
    // The sign convention: free space stays positive, −∞ is the only unknown code.
    assert!(there.data().iter().all(|v| !v.is_nan() && *v <= TRUNCATION));
}

#[test]
fn df_turn_round_trips() {
    // Bulky, as above.
    let (_, df) = turned_scan_of("sofa", "chesterfield", 0, 0.0, 1);
    let t = HeadingTransform {
        yaw: 2.2,
        scale: 0.9,
    };
    // canonical → scan frame (untransform), then back with the inverse resampling.
    let scan_frame = untransform_df(&df, &t);
    let back = resample(
        &scan_frame,
        &Affine::of(|p| t.to_scan(p)),
        t.scale,
        Kind::Df,
    );
    let mut err = 0.0;
    let mut n = 0;
    for (&a, &b) in df.data().iter().zip(back.data()) {
        if a < 2.0 {
            err += (a - b).abs();
            n += 1;
        }
    }
    let mean = err / n as f32;
    eprintln!("DF round trip (yaw 2.2, scale 0.9): mean |Δdf| within 2 voxels {mean:.3}");
    assert!(mean < 0.2, "mean DF round-trip error {mean}");
    assert!(
        scan_frame
            .data()
            .iter()
            .all(|v| (0.0..=TRUNCATION).contains(v))
    );
}

#[test]
fn the_face_direction_is_the_yaw_modulo_a_quarter_turn() {
    let quarter = 90.0f32;
    let mut errors = Vec::new();
    for (class, yaw) in [
        ("sofa", 20.0f32),
        ("sofa", 250.0),
        ("table", 65.0),
        ("chair", 130.0),
    ] {
        let (sdf, _) = turned_scan(class, 1, yaw, 3);
        let got = face_yaw(&sdf).to_degrees();
        assert!((0.0..quarter).contains(&got), "{got}");
        let d = (got - yaw).rem_euclid(quarter);
        errors.push((class, yaw, got, d.min(quarter - d)));
    }
    eprintln!("face directions (class, yaw, found mod 90°, error): {errors:?}");
    assert!(errors.iter().all(|e| e.3 < 10.0), "{errors:?}");
    // Nothing observed: 0.
    assert_eq!(face_yaw(&Grid::cube(32, crate::conventions::UNKNOWN)), 0.0);
}

#[test]
fn estimates_a_known_yaw() {
    let c = completer();
    for search in [HeadingSearch::default(), HeadingSearch::FULL] {
        estimates_a_known_yaw_with(&c, search);
    }
}

fn estimates_a_known_yaw_with(c: &Completer, search: HeadingSearch) {
    let mut errors = Vec::new();
    // The classifier score cannot always tell the front of a car or an airplane
    // from its back (measured: both came out half a turn off): for them the yaw
    // half a turn away counts too. Chairs and sofas have no such symmetry.
    for (class, yaw, flip_ok) in [
        ("chair", 90.0f32, false),
        ("car", 200.0, true),
        ("sofa", 300.0, false),
        ("airplane", 45.0, true),
    ] {
        let (sdf, _) = turned_scan(class, 2, yaw, 4);
        let scan = PartialScan::new(sdf, None).unwrap();
        let e = estimate_heading(c.heading_models(), &scan, &search).unwrap();
        assert_eq!(e.candidates.len(), search.bins + 2 * search.refine);
        // The winner's probabilities are the classifier's on the scan turned by it.
        let canonical = transform_tsdf(scan.sdf(), &e.transform());
        assert_eq!(e.probabilities, c.classify(&canonical).unwrap().0);
        let mut err = angle_error_deg(e.yaw, yaw.to_radians());
        if flip_ok {
            err = err.min(angle_error_deg(e.yaw, (yaw + 180.0).to_radians()));
        }
        errors.push((class, yaw, e.yaw.to_degrees(), err));
    }
    eprintln!("heading estimates with {search:?} (class, true, estimated, error): {errors:?}");
    assert!(errors.iter().all(|e| e.3 < 30.0), "{search:?}: {errors:?}");
    let bad = HeadingSearch { bins: 0, ..search };
    let scan = PartialScan::new(Grid::cube(32, 1.0), None).unwrap();
    let e = estimate_heading(c.heading_models(), &scan, &bad).unwrap_err();
    assert!(e.to_string().starts_with("heading.bins:"), "{e}");
}

#[test]
fn a_turned_scan_comes_back_in_its_own_orientation() {
    let c = completer()
        .with_heading(HeadingMode::Estimate, HeadingSearch::default())
        .unwrap();
    let (sdf, df_turned) = turned_scan("chair", 3, 120.0, 4);
    let (_, df_canonical) = turned_scan("chair", 3, 0.0, 4);
    let scan = PartialScan::new(sdf.clone(), None).unwrap();
    let opts = CompletionOptions {
        resolution: 32,
        include_input: true,
        include_coarse: true,
        ..Default::default()
    };
    let mut stages = Vec::new();
    let done = c
        .complete_with_progress(&scan, &opts, &mut |t| stages.push(t.stage))
        .unwrap();
    assert_eq!(stages.first(), Some(&crate::pipeline::Stage::Heading));
    // The heading is restored last but for the meshes (made after the turn, in the
    // scan's frame) and their GPU ordering.
    assert_eq!(
        stages[stages.len().saturating_sub(3)..],
        [
            crate::pipeline::Stage::HeadingRestore,
            crate::pipeline::Stage::Mesh,
            crate::pipeline::Stage::Optimize
        ]
    );
    // Observed voxels keep their observed distances exactly.
    for (&s, &d) in sdf.data().iter().zip(done.coarse_df.data()) {
        if is_known(s) {
            assert_eq!(d, crate::conventions::input_distance(s));
        }
    }
    // The completion matches the turned object, not the canonical one.
    let l1 = |gt: &Grid<f32>| crate::metrics::l1_error(&sdf, gt, &done.coarse_df).unwrap();
    let (turned, canonical) = (l1(&df_turned), l1(&df_canonical));
    assert!(
        turned < 0.8 * canonical,
        "ℓ1 {turned} vs the canonical pose {canonical}"
    );
    let m = &done.mesh;
    assert!(m.normals.is_empty() || m.normals.len() == m.positions.len());
    // The input mesh is the original observation's surface.
    // (The same vertices, put in GPU order by the optimize stage.)
    let sorted = |m: &crate::mesh::Mesh| {
        let mut v = m.positions.clone();
        v.sort_by(|a, b| {
            a.iter()
                .zip(b)
                .fold(std::cmp::Ordering::Equal, |o, (x, y)| {
                    o.then(x.total_cmp(y))
                })
        });
        v
    };
    let input = crate::pipeline::observed_surface(&sdf);
    assert_eq!(sorted(done.input_mesh.as_ref().unwrap()), sorted(&input));
    assert_eq!(
        done.input_mesh.as_ref().unwrap().triangles.len(),
        input.triangles.len()
    );
    // The final mesh lies where the turned object is: its box matches the target's.
    let target = crate::mesh::isosurface::marching_cubes_in_frame(&df_turned, 1.0);
    let (lo, hi) = done.mesh.bounds().unwrap();
    let (tlo, thi) = target.bounds().unwrap();
    for a in [0, 2] {
        assert!(
            (lo[a] - tlo[a]).abs() < 3.0 && (hi[a] - thi[a]).abs() < 3.0,
            "{lo:?} {hi:?} vs {tlo:?} {thi:?}"
        );
    }
}

#[test]
fn skipped_bricks_hold_what_each_sample_would() {
    let (sdf, df) = turned_scan("sofa", 0, 30.0, 2);
    let df128 = df.resample_distance([128; 3], TRUNCATION);
    let t = HeadingTransform {
        yaw: 0.9,
        scale: 1.1,
    };
    let source = Affine::of(|p| t.to_scan(p));
    for (g, kind) in [(&sdf, Kind::Tsdf), (&df, Kind::Df), (&df128, Kind::Df)] {
        let fast = resample(g, &source, t.scale, kind);
        let to_voxel = g.dims()[0] as f32 / FRAME_SIZE;
        let mut uniform = 0;
        for (i, &got) in fast.data().iter().enumerate() {
            let [x, y, z] = crate::conventions::unlinear_index(g.dims(), i);
            let p = [x, y, z].map(|c| (c as f32 + 0.5) / to_voxel);
            let want = sample(g, source.apply(p).map(|c| c * to_voxel), t.scale, kind);
            assert_eq!(got.to_bits(), want.to_bits(), "voxel {i}: {got} vs {want}");
            uniform += usize::from(got == TRUNCATION);
        }
        assert!(uniform > 0);
    }
    // At 128³ most of the bricks are skipped whole.
    let bricks = UniformBricks::new(&df128);
    let whole = bricks.bits.iter().filter(|b| b.is_some()).count();
    assert!(
        whole * 2 > bricks.bits.len(),
        "{whole} of {}",
        bricks.bits.len()
    );
}

#[test]
fn quarter_turns_are_recognised_only_when_exact() {
    let q = std::f32::consts::FRAC_PI_2;
    let t = |yaw: f32, scale: f32| HeadingTransform { yaw, scale }.quarter_turns();
    assert_eq!(t(0.0, 1.0), Some(0));
    assert_eq!(t(q, 1.0), Some(1));
    assert_eq!(t(2.0 * q, 1.0), Some(2));
    assert_eq!(t(3.0 * q, 1.0), Some(3));
    assert_eq!(t(std::f32::consts::TAU - 1e-7, 1.0), Some(0));
    assert_eq!(t(q + 2e-5, 1.0), None);
    assert_eq!(t(0.3, 1.0), None);
    assert_eq!(t(q, 1.0001), None);
    assert_eq!(t(f32::NAN, 1.0), None);
}

#[test]
fn quarter_turns_permute_exactly_and_agree_with_resampling() {
    let (sdf, df) = turned_scan("chair", 0, 0.0, 3);
    let df64 = df.resample_distance([64; 3], TRUNCATION);
    let q = std::f32::consts::FRAC_PI_2;
    for k in 0..4u8 {
        let t = HeadingTransform {
            yaw: f32::from(k) * q,
            scale: 1.0,
        };
        // There and back: the same bits.
        let canon = transform_tsdf(&sdf, &t);
        let back = turn_quarters(&canon, k);
        assert!(
            back.data()
                .iter()
                .zip(sdf.data())
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "k = {k}"
        );
        let round = untransform_df(&transform_tsdf(&df64, &t), &t);
        assert_eq!(round.data(), df64.data(), "k = {k}");
        // The permutation is what the trilinear resampling gives, minus its rounding.
        for (g, kind) in [(&sdf, Kind::Tsdf), (&df64, Kind::Df)] {
            let exact = turn_quarters(g, (4 - k) % 4);
            let sampled = resample(g, &Affine::of(|p| t.to_scan(p)), 1.0, kind);
            for (i, (a, b)) in exact.data().iter().zip(sampled.data()).enumerate() {
                assert!(
                    a.to_bits() == b.to_bits() || (a - b).abs() < 1e-3,
                    "k = {k}, voxel {i}: {a} vs {b}"
                );
            }
        }
    }
    // Four quarter turns are the identity.
    let mut g = sdf.clone();
    for _ in 0..4 {
        g = turn_quarters(&g, 1);
    }
    assert!(
        g.data()
            .iter()
            .zip(sdf.data())
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

#[test]
fn an_axis_aligned_scan_gets_an_exact_quarter_turn() {
    let c = completer();
    let search = HeadingSearch::default();
    for (class, yaw) in [("sofa", 0.0f32), ("table", 90.0), ("chair", 180.0)] {
        let (sdf, _) = turned_scan(class, 1, yaw, 3);
        let face = face_yaw(&sdf).to_degrees();
        let scan = PartialScan::new(sdf, None).unwrap();
        let e = estimate_heading(c.heading_models(), &scan, &search).unwrap();
        assert!(
            e.transform().quarter_turns().is_some(),
            "{class} at {yaw}°: face {face}°, estimated {e:?}"
        );
        // Without the snap the bins start at the measured face direction.
        let loose = HeadingSearch {
            snap: 0.0,
            ..search
        };
        let e = estimate_heading(c.heading_models(), &scan, &loose).unwrap();
        if face > 0.0 && face < 90.0 {
            assert!(e.transform().quarter_turns().is_none(), "{class}: {e:?}");
        }
    }
    let bad = HeadingSearch {
        snap: 1.0,
        ..search
    };
    let scan = PartialScan::new(Grid::cube(32, 1.0), None).unwrap();
    let e = estimate_heading(c.heading_models(), &scan, &bad).unwrap_err();
    assert!(e.to_string().starts_with("heading.snap:"), "{e}");
}

#[test]
fn an_exact_turn_restores_with_the_synthesis_observation_as_the_long_way_does() {
    // A scan with a 128³ observation, turned by each quarter turn: the restore that
    // turns the synthesis's canonical observation back must give the DF and the
    // observation that observing the original again and constraining give.
    let seed = crate::datagen::model_seed(61, crate::datagen::SeedRange::Test, 1);
    let subtype = crate::shapes::subtypes("chair").unwrap()[0];
    let mut mesh = crate::shapes::generate_subtype("chair", subtype, seed).unwrap();
    mesh.normalize_to_object_frame().unwrap();
    let scan_at = |resolution| {
        let opts = crate::scan::ScanOptions {
            views: 3,
            seed: 3,
            resolution,
            keep_frames: false,
            fraction_samples: 100,
            ..Default::default()
        };
        crate::scan::virtual_scan(&mesh, &opts).unwrap().sdf
    };
    let coarse_only = PartialScan::new(scan_at(32), None).unwrap();
    let with_fine = coarse_only.clone().with_observation(scan_at(128)).unwrap();
    for scan in [coarse_only, with_fine] {
        check_exact_restore(&scan);
    }
}

fn check_exact_restore(scan: &PartialScan) {
    for k in 1..4u8 {
        let t = HeadingTransform {
            yaw: k as f32 * std::f32::consts::FRAC_PI_2,
            scale: 1.0,
        };
        let canonical = scan_to_canonical(scan, &t).unwrap();
        let seen = observed_level(&canonical, 128).unwrap();
        // A completed canonical DF held to the canonical observation, as the synthesis
        // leaves it: an arbitrary field constrained.
        let mut df = Grid::from_vec(
            [128; 3],
            (0..128 * 128 * 128usize)
                .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 * TRUNCATION)
                .collect(),
        )
        .unwrap();
        seen.constrain_all(df.data_mut(), 0.5);
        let mut coarse = Grid::cube(32, TRUNCATION);
        let mut restore_with = |observed| {
            let answer = TurnedAnswer {
                resolution: 128,
                df: &df,
                coarse_df: &mut coarse,
                neighbour_meshes: Vec::new(),
                observed,
            };
            restore(answer, scan, &t, 0.5).unwrap()
        };
        let (fast_df, fast_seen) = restore_with(Some(&seen));
        let (slow_df, slow_seen) = restore_with(None);
        let worst = fast_df
            .data()
            .iter()
            .zip(slow_df.data())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-5, "turn {k}: DFs differ by {worst}");
        for i in 0..128 * 128 * 128 {
            assert_eq!(
                fast_seen.state(i),
                slow_seen.state(i),
                "turn {k}, voxel {i}"
            );
            let d = (fast_seen.distance(i) - slow_seen.distance(i)).abs();
            assert!(d <= 1e-5, "turn {k}, voxel {i}: distances differ by {d}");
        }
    }
}
