use super::*;
use crate::conventions::voxel_center;
use crate::geometry::exact_df_levels;
use crate::shapes;

/// A pyramid from the 32³ and 64³ levels; the 128³ level is the upsampled 64³ one (the
/// tests of the 64³ level never read it).
fn pyramid64(l32: Grid<f32>, l64: Grid<f32>) -> Pyramid {
    let l128 = l64.resample_distance([128; 3], TRUNCATION);
    Pyramid::new([l32, l64, l128]).unwrap()
}

/// The exact DF of a procedural shape at 32³ and 64³.
/// A shape of one sub-type (so that a change of the class mix leaves the tests alone).
fn shape(class: &str, subtype: &str, seed: u64) -> Pyramid {
    let m = shapes::generate_subtype(class, subtype, seed).unwrap();
    let l = exact_df_levels(&m, &[32, 64]).unwrap();
    let [a, b]: [Grid<f32>; 2] = l.try_into().unwrap();
    pyramid64(a, b)
}

/// The DF of a sphere shell (centre and radius in the object frame), at `dim`³ in that
/// level's voxel units, truncated.
fn sphere(dim: usize, centre: [f32; 3], radius: f32) -> Grid<f32> {
    let mut g = Grid::cube(dim, 0.0f32);
    let unit = dim as f32 / 32.0;
    for z in 0..dim {
        for y in 0..dim {
            for x in 0..dim {
                let p = voxel_center(dim, x, y, z);
                let r = ((p[0] - centre[0]).powi(2)
                    + (p[1] - centre[1]).powi(2)
                    + (p[2] - centre[2]).powi(2))
                .sqrt();
                *g.get_mut(x, y, z) = ((r - radius).abs() * unit).min(TRUNCATION);
            }
        }
    }
    g
}

fn sphere_pyramid(centre: [f32; 3], radius: f32) -> Pyramid {
    pyramid64(sphere(32, centre, radius), sphere(64, centre, radius))
}

/// Mean |a − b| over the voxels where either is below 2.5 (the paper's band).
fn band_l1(a: &Grid<f32>, b: &Grid<f32>) -> f32 {
    let (mut s, mut n) = (0.0f64, 0usize);
    for (&x, &y) in a.data().iter().zip(b.data()) {
        if x < 2.5 || y < 2.5 {
            s += (x - y).abs() as f64;
            n += 1;
        }
    }
    (s / n as f64) as f32
}

#[test]
fn the_shape_itself_as_neighbour_reproduces_it() {
    let p = shape("chair", "arm_chair", 77);
    let (l32, l64) = (p.level(32).unwrap(), p.level(64).unwrap());
    let up = band_l1(&l32.resample_distance([64; 3], TRUNCATION), l64);
    // The paper's choice (one best match copied): nearly exact.
    let (g, s) = synthesize_level(l32, &[&p], 64, &SynthesisOptions::paper()).unwrap();
    let paper = band_l1(&g, l64);
    assert!(paper < 0.1 * up, "paper {paper} vs upsampled {up}");
    assert!(s.active_voxels > 1000 && s.changed_voxels > 1000, "{s:?}");
    // The default averages 4 matches per neighbour with the estimate: still far closer
    // to the truth than the upsampling.
    let (g, _) = synthesize_level(l32, &[&p], 64, &SynthesisOptions::default()).unwrap();
    let default = band_l1(&g, l64);
    assert!(default < 0.6 * up, "default {default} vs upsampled {up}");
}

#[test]
fn a_translated_neighbour_helps_within_the_window() {
    // The estimate is a sphere; the only neighbour is the same sphere moved by one 64³
    // voxel (half a 32³ voxel) along x.
    let (c, r) = ([16.0, 16.0, 16.0], 9.0);
    let truth = sphere(64, c, r);
    let est = sphere(32, c, r);
    let moved = sphere_pyramid([16.5, 16.0, 16.0], r);
    let paper = SynthesisOptions::paper();
    let mut no_window = paper.clone();
    no_window.level64.window_radius = 0;
    let (a, _) = synthesize_level(&est, &[&moved], 64, &no_window).unwrap();
    let (b, _) = synthesize_level(&est, &[&moved], 64, &paper).unwrap();
    let (ea, eb) = (band_l1(&a, &truth), band_l1(&b, &truth));
    let up = band_l1(&est.resample_distance([64; 3], TRUNCATION), &truth);
    assert!(eb < 0.5 * ea, "window {eb} vs none {ea}");
    assert!(eb < 0.5 * up, "window {eb} vs upsampled {up}");
}

#[test]
fn full_synthesis_has_the_right_dims_range_and_stats() {
    let est = sphere(32, [16.0, 15.0, 16.0], 8.0);
    let n1 = Pyramid::new([
        sphere(32, [16.0, 16.0, 16.0], 8.0),
        sphere(64, [16.0, 16.0, 16.0], 8.0),
        sphere(128, [16.0, 16.0, 16.0], 8.0),
    ])
    .unwrap();
    let n2 = Pyramid::new([
        sphere(32, [15.0, 16.0, 16.0], 7.0),
        sphere(64, [15.0, 16.0, 16.0], 7.0),
        sphere(128, [15.0, 16.0, 16.0], 7.0),
    ])
    .unwrap();
    let s = synthesize(&est, &[&n1, &n2], &SynthesisOptions::default()).unwrap();
    assert_eq!(s.df64.dims(), [64; 3]);
    assert_eq!(s.df128.dims(), [128; 3]);
    for g in [&s.df64, &s.df128] {
        assert!(g.data().iter().all(|v| (0.0..=TRUNCATION).contains(v)));
    }
    assert_eq!(s.stats.len(), 2);
    for (st, dim) in s.stats.iter().zip([64, 128]) {
        assert_eq!(st.dim, dim);
        assert_eq!(st.iterations, 1);
        assert!(
            st.active_voxels > 0 && st.changed_voxels <= dim * dim * dim,
            "{st:?}"
        );
        assert!(st.millis >= 0.0);
    }
    // The surface stays where the estimate and the neighbours put it: along the ray
    // from the centre through (16, 15, z), the field dips near z = 24; far from every
    // sphere it is truncated.
    let ray: Vec<f32> = (64..128).map(|z| *s.df128.get(64, 60, z)).collect();
    let (k, &min) = ray
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    let z_min = (64 + k) as f32 / 4.0;
    assert!(
        (z_min - 24.0).abs() < 1.0 && min < 2.5,
        "min {min} at z {z_min}"
    );
    assert_eq!(*s.df128.get(64, 60, 64), TRUNCATION);
    assert_eq!(*s.df128.get(8, 8, 8), TRUNCATION);
}

#[test]
fn synthesis_is_deterministic_and_independent_of_threads() {
    let est = shape("table", "four_leg", 5);
    let nbrs = [shape("table", "four_leg", 6), shape("table", "four_leg", 7)];
    let refs: Vec<&Pyramid> = nbrs.iter().collect();
    let prev = est.level(32).unwrap();
    let mut o = SynthesisOptions::default();
    let (a, sa) = synthesize_level(prev, &refs, 64, &o).unwrap();
    let (b, sb) = synthesize_level(prev, &refs, 64, &o).unwrap();
    o.threads = 1;
    let (c, _) = synthesize_level(prev, &refs, 64, &o).unwrap();
    o.threads = 3;
    o.level64.vote_radius = 1;
    let (d, _) = synthesize_level(prev, &refs, 64, &o).unwrap();
    o.threads = 1;
    let (e, _) = synthesize_level(prev, &refs, 64, &o).unwrap();
    assert_eq!(a.data(), b.data());
    assert_eq!(a.data(), c.data());
    assert_eq!(d.data(), e.data());
    assert_ne!(a.data(), d.data(), "voting changes the result");
    assert_eq!(sa.active_voxels, sb.active_voxels);
    assert_eq!(sa.changed_voxels, sb.changed_voxels);
}

#[test]
fn the_neighbour_band_brings_in_structure_the_estimate_lacks() {
    // The estimate has nothing; the neighbour is a sphere.
    let empty = Grid::cube(32, TRUNCATION);
    let n = sphere_pyramid([16.0, 16.0, 16.0], 8.0);
    let on_surface = (16.0f32 + 8.0) * 2.0; // 64³ voxel coordinate of a surface point
    let probe = |g: &Grid<f32>| *g.get(32, 32, on_surface as usize);
    // With the default confidence rule the estimate (far) wins over a neighbour that
    // disagrees by more than `max_departure`: nothing comes in that far from it.
    let (g, _) = synthesize_level(&empty, &[&n], 64, &SynthesisOptions::default()).unwrap();
    assert!(probe(&g) >= TRUNCATION - SynthesisOptions::default().max_departure);
    let trusting = SynthesisOptions {
        max_departure: 0.0,
        ..SynthesisOptions::default()
    };
    let (g, s) = synthesize_level(&empty, &[&n], 64, &trusting).unwrap();
    assert!(s.changed_voxels > 0);
    // The estimate (3, weight 2) and the neighbour's 4 matches in the window (within a
    // voxel or two of its surface) are averaged: lowered into the evaluation band.
    assert!(probe(&g) < 2.5, "{}", probe(&g));
    assert_eq!(*g.get(32, 32, 32), TRUNCATION, "far from the sphere");
    // Without the neighbour band nothing is near the estimate's (absent) surface.
    let o = SynthesisOptions {
        neighbour_band: false,
        ..trusting
    };
    let (g, s) = synthesize_level(&empty, &[&n], 64, &o).unwrap();
    assert_eq!(s.changed_voxels, 0);
    assert_eq!(s.active_voxels, 0);
    assert!(g.data().iter().all(|&v| v == TRUNCATION));
}

#[test]
fn neighbours_without_surface_leave_the_upsampled_estimate() {
    let est = sphere(32, [16.0, 16.0, 16.0], 8.0);
    let flat = Pyramid::new([
        Grid::cube(32, TRUNCATION),
        Grid::cube(64, TRUNCATION),
        Grid::cube(128, TRUNCATION),
    ])
    .unwrap();
    let (g, s) = synthesize_level(&est, &[&flat], 64, &SynthesisOptions::default()).unwrap();
    assert_eq!(g, est.resample_distance([64; 3], TRUNCATION));
    assert_eq!(s.changed_voxels, 0);
    // Zero iterations: the upsampling.
    let mut o = SynthesisOptions::default();
    o.level64.iterations = 0;
    let n = sphere_pyramid([16.0, 16.0, 16.0], 7.0);
    let (g, s) = synthesize_level(&est, &[&n], 64, &o).unwrap();
    assert_eq!(g, est.resample_distance([64; 3], TRUNCATION));
    assert_eq!((s.iterations, s.changed_voxels), (0, 0));
}

#[test]
fn distances_beyond_the_truncation_are_clamped() {
    let mut est = sphere(32, [16.0, 16.0, 16.0], 8.0);
    let n = sphere_pyramid([16.0, 16.0, 16.0], 8.0);
    let (reference, _) = synthesize_level(&est, &[&n], 64, &SynthesisOptions::default()).unwrap();
    for v in est.data_mut() {
        if *v == TRUNCATION {
            *v = f32::INFINITY;
        }
    }
    *est.get_mut(0, 0, 0) = 7.5;
    let (g, _) = synthesize_level(&est, &[&n], 64, &SynthesisOptions::default()).unwrap();
    assert_eq!(g, reference);
}

#[test]
fn bad_input_is_an_error() {
    let est = sphere(32, [16.0, 16.0, 16.0], 8.0);
    let n = sphere_pyramid([16.0, 16.0, 16.0], 8.0);
    let o = SynthesisOptions::default();
    assert!(matches!(
        synthesize_level(&est, &[&n], 32, &o),
        Err(SynthesisError::Level(32))
    ));
    assert!(matches!(
        synthesize_level(&est, &[&n], 96, &o),
        Err(SynthesisError::Level(96))
    ));
    assert!(matches!(
        synthesize_level(&est, &[&n], 128, &o),
        Err(SynthesisError::PreviousDims { expected: 64, .. })
    ));
    assert!(matches!(
        synthesize(&Grid::cube(16, 1.0), &[&n], &o),
        Err(SynthesisError::PreviousDims { expected: 32, .. })
    ));
    assert!(matches!(
        synthesize_level(&Grid::new([32, 32, 31], 1.0), &[&n], 64, &o),
        Err(SynthesisError::PreviousDims { .. })
    ));
    assert!(matches!(
        synthesize(&est, &[], &o),
        Err(SynthesisError::NoNeighbours)
    ));
    let many = vec![&n; MAX_NEIGHBOURS + 1];
    assert!(matches!(
        synthesize(&est, &many, &o),
        Err(SynthesisError::TooManyNeighbours(17))
    ));
    for bad in [f32::NAN, -0.5] {
        let mut g = est.clone();
        g.data_mut()[100] = bad;
        match synthesize(&g, &[&n], &o) {
            Err(SynthesisError::InvalidDistance { index: 100, value }) => {
                assert!(value.is_nan() || value == bad)
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    let e = synthesize(&est, &[&n], &o).map(|_| ());
    assert!(e.is_ok());
    let msg = synthesize(&est, &[], &o).unwrap_err().to_string();
    assert!(msg.contains("neighbour"), "{msg}");
}

#[test]
fn invalid_options_are_rejected() {
    let est = sphere(32, [16.0, 16.0, 16.0], 8.0);
    let n = sphere_pyramid([16.0, 16.0, 16.0], 8.0);
    let d = SynthesisOptions::default;
    let cases: Vec<(SynthesisOptions, &str)> = vec![
        (SynthesisOptions { pca_dims: 0, ..d() }, "pca_dims"),
        (
            SynthesisOptions {
                pca_dims: 33,
                ..d()
            },
            "pca_dims",
        ),
        (
            SynthesisOptions {
                pca_samples: 3,
                ..d()
            },
            "pca_samples",
        ),
        (SynthesisOptions { band: 0.0, ..d() }, "band"),
        (
            SynthesisOptions {
                band: f32::NAN,
                ..d()
            },
            "band",
        ),
        (
            SynthesisOptions {
                estimate_weight: -1.0,
                ..d()
            },
            "estimate_weight",
        ),
        (
            SynthesisOptions {
                position_weight: f32::INFINITY,
                ..d()
            },
            "position_weight",
        ),
        (
            SynthesisOptions {
                coarse_weight: -0.1,
                ..d()
            },
            "coarse_weight",
        ),
        (
            SynthesisOptions {
                threads: 1000,
                ..d()
            },
            "threads",
        ),
        (
            SynthesisOptions {
                level64: LevelOptions {
                    patch_radius: 0,
                    ..LevelOptions::default()
                },
                ..d()
            },
            "patch_radius",
        ),
        (
            SynthesisOptions {
                level128: LevelOptions {
                    matches: 0,
                    ..LevelOptions::default()
                },
                ..d()
            },
            "matches",
        ),
        (
            SynthesisOptions {
                level64: LevelOptions {
                    patch_stride: 2,
                    ..LevelOptions::default()
                },
                ..d()
            },
            "patch_stride",
        ),
        (
            SynthesisOptions {
                level64: LevelOptions {
                    window_radius: 9,
                    ..LevelOptions::default()
                },
                ..d()
            },
            "window_radius",
        ),
        (
            SynthesisOptions {
                level64: LevelOptions {
                    iterations: 100,
                    ..LevelOptions::default()
                },
                ..d()
            },
            "iterations",
        ),
    ];
    for (o, field) in cases {
        match synthesize_level(&est, &[&n], 64, &o) {
            Err(SynthesisError::InvalidOptions(m)) => assert!(m.contains(field), "{m}"),
            other => panic!("{field}: {other:?}"),
        }
    }
    // Voting keeps every match of every voxel: bounded.
    let mut o = d();
    o.per_neighbour = true;
    o.level64.vote_radius = 1;
    o.level64.matches = 16;
    let many = vec![&n; 5];
    assert!(matches!(
        synthesize_level(&est, &many, 64, &o),
        Err(SynthesisError::InvalidOptions(_))
    ));
}

#[test]
fn options_round_trip_through_json() {
    let o = SynthesisOptions::paper();
    let j = serde_json::to_string(&o).unwrap();
    let back: SynthesisOptions = serde_json::from_str(&j).unwrap();
    assert_eq!(o, back);
    // Missing fields take their defaults.
    let partial: SynthesisOptions = serde_json::from_str(r#"{"pca_dims": 4}"#).unwrap();
    assert_eq!(partial.pca_dims, 4);
    assert_eq!(partial.level128, SynthesisOptions::default().level128);
    // A level given takes the missing fields of that level from `LevelOptions::default`.
    let level: SynthesisOptions = serde_json::from_str(r#"{"level128": {"matches": 2}}"#).unwrap();
    assert_eq!(level.level128.matches, 2);
    assert_eq!(
        level.level128.window_radius,
        LevelOptions::default().window_radius
    );
}

#[test]
fn every_option_path_gives_valid_distances() {
    let est = sphere(32, [16.0, 15.5, 16.0], 8.0);
    let nbrs = [
        sphere_pyramid([16.0, 16.0, 16.0], 8.0),
        sphere_pyramid([15.5, 16.0, 16.5], 7.5),
    ];
    let refs: Vec<&Pyramid> = nbrs.iter().collect();
    let truth = sphere(64, [16.0, 15.5, 16.0], 8.0);
    // The farther neighbour copied as is: every variant must do better than that.
    let worst = band_l1(nbrs[1].level(64).unwrap(), &truth);
    let d = SynthesisOptions::default;
    let lv = |f: &dyn Fn(&mut LevelOptions)| {
        let mut o = d();
        f(&mut o.level64);
        o
    };
    let variants = vec![
        ("paper", SynthesisOptions::paper()),
        (
            "per neighbour",
            SynthesisOptions {
                per_neighbour: true,
                ..d()
            },
        ),
        (
            "sharp",
            SynthesisOptions {
                blurred_passes: 0,
                ..d()
            },
        ),
        ("blurred then sharp", lv(&|l| l.iterations = 3)),
        (
            "no coarse patch",
            SynthesisOptions {
                coarse_weight: 0.0,
                ..d()
            },
        ),
        (
            "stride 2",
            lv(&|l| {
                l.patch_radius = 2;
                l.patch_stride = 2;
            }),
        ),
        ("vote", lv(&|l| l.vote_radius = 2)),
        ("window 0", lv(&|l| l.window_radius = 0)),
        ("one pca axis", SynthesisOptions { pca_dims: 1, ..d() }),
        ("wide band", SynthesisOptions { band: 2.5, ..d() }),
    ];
    for (name, o) in variants {
        let (g, s) = synthesize_level(&est, &refs, 64, &o).unwrap();
        assert!(
            g.data().iter().all(|v| (0.0..=TRUNCATION).contains(v)),
            "{name}: out of range"
        );
        assert!(s.active_voxels > 0 && s.changed_voxels > 0, "{name}: {s:?}");
        let e = band_l1(&g, &truth);
        assert!(
            e < 0.8 * worst,
            "{name}: {e} vs the farther neighbour {worst}"
        );
    }
}

/// A 32³ TSDF that observed the half `x < 16` (object-frame x) of `df` (a 32³ DF), as a
/// one-sided scan from −x would leave it: the distances there, unknown beyond.
fn half_observed(df: &Grid<f32>) -> Grid<f32> {
    let mut g = df.clone();
    for z in 0..32 {
        for y in 0..32 {
            for x in 16..32 {
                *g.get_mut(x, y, z) = crate::conventions::UNKNOWN;
            }
        }
    }
    g
}

#[test]
fn an_observation_constrains_the_level_and_the_unknown_part_is_synthesized() {
    use crate::observation::{ObservedLevel, VoxelState};
    // The estimate and the scan: a sphere of radius 8; the neighbour: a sphere of
    // radius 10, which the unconstrained synthesis pulls the surface towards.
    let c = [16.0, 16.0, 16.0];
    let est = sphere(32, c, 8.0);
    let n = sphere_pyramid(c, 10.0);
    let observed = ObservedLevel::from_tsdf(&half_observed(&est), 64).unwrap();
    let o = SynthesisOptions::default();
    let (free, _) = synthesize_level(&est, &[&n], 64, &o).unwrap();
    let (kept, _) = synthesize_level_observed(&est, &[&n], 64, &o, Some(&observed)).unwrap();
    let tol = o.observed_tolerance * observed.factor() as f32;
    let up = est.resample_distance([64; 3], TRUNCATION);
    let (mut unknown_changed, mut known_moved) = (0usize, 0usize);
    for i in 0..kept.len() {
        let (v, f) = (kept.data()[i], free.data()[i]);
        match observed.state(i) {
            VoxelState::Unknown => unknown_changed += usize::from(v != up.data()[i]),
            VoxelState::Front if observed.is_free(i) => assert_eq!(v, TRUNCATION),
            VoxelState::Front => {
                let d = observed.distance(i);
                assert!(
                    (v - d).abs() <= tol + 1e-5,
                    "voxel {i}: {v} vs observed {d}"
                );
                known_moved += usize::from((f - d).abs() > tol);
            }
            VoxelState::Behind => assert!(v <= observed.distance(i) + tol + 1e-5),
        }
    }
    // Without the observation the neighbour moved the observed surface; with it, the
    // unknown half is still synthesized as before.
    assert!(known_moved > 100, "{known_moved}");
    assert!(unknown_changed > 100, "{unknown_changed}");
    // Everything observed as free space: nothing is left to mesh.
    let all_free = ObservedLevel::from_tsdf(&Grid::cube(32, TRUNCATION), 64).unwrap();
    let (g, _) = synthesize_level_observed(&est, &[&n], 64, &o, Some(&all_free)).unwrap();
    assert!(g.data().iter().all(|&v| v == TRUNCATION));
    // An observation of another level is refused.
    let e = synthesize_level_observed(
        &est,
        &[&n],
        64,
        &o,
        Some(&ObservedLevel::from_tsdf(&est, 128).unwrap()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("128"), "{e}");
}

#[test]
fn skipping_the_voxels_the_observation_fixes_changes_nothing() {
    use crate::observation::ObservedLevel;
    let c = [16.0, 16.0, 16.0];
    let est = sphere(32, c, 8.0);
    let n1 = sphere_pyramid(c, 10.0);
    let n2 = sphere_pyramid([15.0, 17.0, 16.0], 7.0);
    let observed = ObservedLevel::from_tsdf(&half_observed(&est), 64).unwrap();
    for tolerance in [0.0, 0.25] {
        let o = SynthesisOptions {
            observed_tolerance: tolerance,
            ..SynthesisOptions::default()
        };
        let level = o.level(64).unwrap();
        let run = |skip| super::run_level(&est, &[&n1, &n2], 64, level, &o, Some(&observed), skip);
        let ((fast, fs), (full, ss)) = (run(true), run(false));
        assert_eq!(fast.data(), full.data(), "tolerance {tolerance}");
        assert_eq!(fs.changed_voxels, ss.changed_voxels);
        // Only the voxels whose value the observation leaves open were searched.
        assert!(fs.active_voxels < ss.active_voxels, "{fs:?} vs {ss:?}");
        assert!(fs.active_voxels > 0);
    }
}

#[test]
fn where_the_neighbours_disagree_the_estimate_wins() {
    // The neighbour is far from the estimate everywhere near its surface: with a small
    // max_departure the level stays the upsampled estimate.
    let c = [16.0, 16.0, 16.0];
    let est = sphere(32, c, 6.0);
    let n = sphere_pyramid(c, 10.0);
    let up = est.resample_distance([64; 3], TRUNCATION);
    let o = SynthesisOptions {
        max_departure: 0.25,
        neighbour_band: false,
        ..SynthesisOptions::default()
    };
    let (g, _) = synthesize_level(&est, &[&n], 64, &o).unwrap();
    let moved = g
        .data()
        .iter()
        .zip(up.data())
        .filter(|(a, b)| (*a - *b).abs() > 0.25 + 1e-6)
        .count();
    assert_eq!(moved, 0);
    let (g, _) = synthesize_level(
        &est,
        &[&n],
        64,
        &SynthesisOptions {
            neighbour_band: false,
            ..SynthesisOptions::default()
        },
    )
    .unwrap();
    assert!(
        g.data()
            .iter()
            .zip(up.data())
            .any(|(a, b)| (*a - *b).abs() > 0.25)
    );
}
