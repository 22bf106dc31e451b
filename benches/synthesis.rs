//! Quality and speed of the shape synthesis (paper §7):
//! `cargo bench --bench synthesis [-- --quick] [--sweep [--only=NAME,NAME]] [--diagnose [NAME...]]`.
//!
//! Builds an in-memory shape database (procedural shapes from the database seed range,
//! their exact DF pyramids 32³/64³/128³ and classifier embeddings) and a validation set
//! (shapes from a train seed range the committed models never saw, with base seed
//! 1000 — never the test split), virtually scanned from 1–4 views and completed by the
//! committed 3D-EPN. The 3 database shapes nearest to the completed scan's embedding
//! are the neighbours. Prints the paper's ℓ1 at 128³ of the EPN prediction merely
//! upsampled to 128³ against the synthesized 128³ DF, per class and overall, the quality
//! of the isosurfaces that get meshed (DF = 1, and the pipeline's level at 128³; see
//! [`surface_quality`]), and the median time of each level over the validation scans
//! (48 runs after a warm-up; 8 with `--quick`).
//!
//! * `--quick`: 4 database shapes and 1 validation shape per class.
//! * `--sweep`: also evaluates the alternatives of [`variants`] (the tuning table);
//!   `--only=a,b` restricts it to the variants named.
//! * `--diagnose [NAME...]`: splits the error by region (ground truth near the surface
//!   only, both, prediction only) for the default and the named variants, against a
//!   perfect 32³ prediction (the ground truth's own 32³ DF) and with the ground truth
//!   itself as the neighbour, and for the EPN prediction merely scaled before the
//!   upsampling (which shows how much the ℓ1 at 128³ rewards lower distances where the
//!   prediction is unsure).
//! * `--dump=DIR`: writes the 128³ DFs of one scan per class (ground truth, EPN
//!   upsampled, `paper()`, default) as `.df` files, for `shapecomplete preview`.
//! * `--real=LIB`: the validation scans are the validation part of a real mesh library
//!   (`shapecomplete-train import-catalog`, [`shapecomplete::sources::split`]) instead of
//!   procedural shapes: every validation model, one scan each with the same
//!   trajectories (1–4 views); the database stays procedural.

use std::time::Instant;

use rayon::prelude::*;
use shapecomplete::conventions::{CLASSES, ISO_LEVEL, TRUNCATION, input_distance, mesh_iso_level};
use shapecomplete::datagen::{SeedRange, model_seed, trajectory_views};
use shapecomplete::grid::{Grid, Pyramid};
use shapecomplete::metrics::{MeanByClass, nearest_neighbours, try_l1_error};
use shapecomplete::model::{ClassifierModel, EpnModel, compose_prediction};
use shapecomplete::rng::Rng;
use shapecomplete::synthesis::{LevelOptions, SynthesisOptions, synthesize};
use shapecomplete::{geometry, scan, shapes};

/// One database shape.
struct DbShape {
    class: usize,
    pyramid: Pyramid,
}

/// One validation scan with its completion and neighbours.
struct Case {
    class: usize,
    sdf: Grid<f32>,
    coarse: Grid<f32>,
    gt128: Grid<f32>,
    /// The ground truth's own pyramid (for the oracle row of the sweep).
    gt_pyramid: Pyramid,
    neighbours: Vec<usize>,
}

fn pyramid_of(class: &str, seed: u64) -> Pyramid {
    let mesh = shapes::generate(class, seed).expect("procedural shape");
    let levels = geometry::exact_df_levels(&mesh, &[32, 64, 128]).expect("exact DF");
    let [a, b, c]: [Grid<f32>; 3] = levels.try_into().expect("three levels");
    Pyramid::new([a, b, c]).expect("valid pyramid")
}

fn build_database(per_class: u64) -> Vec<DbShape> {
    let jobs: Vec<(usize, u64)> = (0..CLASSES.len())
        .flat_map(|c| (0..per_class).map(move |i| (c, i)))
        .collect();
    jobs.par_iter()
        .map(|&(c, i)| DbShape {
            class: c,
            pyramid: pyramid_of(CLASSES[c], model_seed(1, SeedRange::Database, i)),
        })
        .collect()
}

fn build_cases(
    per_class: u64,
    cls: &ClassifierModel,
    epn: &EpnModel,
    db_embeddings: &[f32],
) -> Vec<Case> {
    let jobs: Vec<(usize, u64)> = (0..CLASSES.len())
        .flat_map(|c| (0..per_class).map(move |i| (c, i)))
        .collect();
    jobs.par_iter()
        .map(|&(c, i)| {
            let seed = model_seed(1000, SeedRange::Train, c as u64 * per_class + i);
            let gt_pyramid = pyramid_of(CLASSES[c], seed);
            let mesh = shapes::generate(CLASSES[c], seed).expect("procedural shape");
            let t = (c + i as usize) % 4;
            let opts = scan::ScanOptions {
                views: trajectory_views(t),
                seed: Rng::derive(seed, &[t as u64]).next_u64(),
                keep_frames: false,
                ..Default::default()
            };
            scan_case(c, &mesh, gt_pyramid, &opts, cls, epn, db_embeddings)
        })
        .collect()
}

/// One validation case: scan `mesh` with `opts`, classify, predict and retrieve.
fn scan_case(
    class: usize,
    mesh: &shapecomplete::mesh::Mesh,
    gt_pyramid: Pyramid,
    opts: &scan::ScanOptions,
    cls: &ClassifierModel,
    epn: &EpnModel,
    db_embeddings: &[f32],
) -> Case {
    let sdf = scan::virtual_scan(mesh, opts).expect("scan").sdf;
    let (probs, _) = cls.classify(&sdf, false).expect("classify scan");
    let pred = epn.predict(&sdf, &probs).expect("EPN");
    let coarse = compose_prediction(&sdf, &pred).expect("compose");
    let (_, emb) = cls.classify(&coarse, true).expect("embed");
    let neighbours = nearest_neighbours(&emb, db_embeddings, emb.len(), 3);
    Case {
        class,
        sdf,
        coarse,
        gt128: gt_pyramid.levels()[2].clone(),
        gt_pyramid,
        neighbours,
    }
}

/// `--real=LIB`: the validation part of a real mesh library, one scan per model.
fn build_real_cases(
    root: &str,
    cls: &ClassifierModel,
    epn: &EpnModel,
    db_embeddings: &[f32],
) -> Vec<Case> {
    use shapecomplete::sources::library::MeshLibrary;
    use shapecomplete::sources::split::{LibraryPart, part_of};
    let lib = MeshLibrary::open(root).expect("mesh library");
    let entries: Vec<_> = lib
        .entries()
        .iter()
        .filter(|e| part_of(&e.model_id) == LibraryPart::Validation)
        .filter_map(|e| shapecomplete::conventions::class_id(&e.class).map(|c| (c, e)))
        .collect();
    assert!(!entries.is_empty(), "{root}: no validation models");
    entries
        .par_iter()
        .enumerate()
        .map(|(i, &(c, e))| {
            let mesh = lib.load(e).expect("library mesh");
            let levels = geometry::exact_df_levels(&mesh, &[32, 64, 128]).expect("exact DF");
            let [a, b, g]: [Grid<f32>; 3] = levels.try_into().expect("three levels");
            let gt_pyramid = Pyramid::new([a, b, g]).expect("valid pyramid");
            let t = (c + i) % 4;
            let key = e.model_id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
            });
            let opts = scan::ScanOptions {
                views: trajectory_views(t),
                seed: Rng::derive(key, &[t as u64]).next_u64(),
                keep_frames: false,
                ..Default::default()
            };
            scan_case(c, &mesh, gt_pyramid, &opts, cls, epn, db_embeddings)
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// Quality and timing of one configuration.
struct Evaluation {
    l1: MeanByClass,
    fscore: f32,
    chamfer: f32,
    /// F-score on the isosurface the pipeline meshes at 128³.
    fscore_mesh: f32,
    ms64: f64,
    ms128: f64,
    total: f64,
    active64: f64,
    active128: f64,
}

/// Synthesizes every case (quality) and repeats until `min_runs` timed runs.
fn evaluate(
    cases: &[Case],
    db: &[DbShape],
    opts: &SynthesisOptions,
    min_runs: usize,
    oracle: bool,
) -> Evaluation {
    fn neighbours_of<'a>(case: &'a Case, db: &'a [DbShape], oracle: bool) -> Vec<&'a Pyramid> {
        if oracle {
            vec![&case.gt_pyramid]
        } else {
            case.neighbours.iter().map(|&i| &db[i].pyramid).collect()
        }
    }
    let nbrs = |case| neighbours_of(case, db, oracle);
    // Warm-up.
    synthesize(&cases[0].coarse, &nbrs(&cases[0]), opts).expect("synthesis");
    let mut l1 = MeanByClass::new();
    let (mut fscore, mut chamfer, mut fscore_mesh) = (0.0f32, 0.0f32, 0.0f32);
    let (mut t64, mut t128, mut tot, mut a64, mut a128) = (vec![], vec![], vec![], vec![], vec![]);
    let mut runs = 0;
    let mut pass = 0;
    while runs < min_runs || pass == 0 {
        for case in cases {
            let n = nbrs(case);
            let t = Instant::now();
            let s = synthesize(&case.coarse, &n, opts).expect("synthesis");
            tot.push(t.elapsed().as_secs_f64() * 1e3);
            t64.push(s.stats[0].millis);
            t128.push(s.stats[1].millis);
            a64.push(s.stats[0].active_voxels as f64);
            a128.push(s.stats[1].active_voxels as f64);
            if pass == 0 {
                let e = try_l1_error(&case.sdf, &case.gt128, &s.df128)
                    .expect("consistent grids")
                    .expect("unknown voxels in the band");
                l1.add(CLASSES[case.class], e);
                let (f, c) = surface_quality(&case.gt128, &s.df128, ISO_LEVEL);
                fscore += f / cases.len() as f32;
                chamfer += c / cases.len() as f32;
                let fm = surface_quality(&case.gt128, &s.df128, mesh_iso_level(128)).0;
                fscore_mesh += fm / cases.len() as f32;
            }
            runs += 1;
        }
        pass += 1;
    }
    Evaluation {
        l1,
        fscore,
        chamfer,
        fscore_mesh,
        ms64: median(&mut t64),
        ms128: median(&mut t128),
        total: median(&mut tot),
        active64: median(&mut a64),
        active128: median(&mut a128),
    }
}

fn baseline(cases: &[Case]) -> MeanByClass {
    let mut m = MeanByClass::new();
    for case in cases {
        let up = case.coarse.resample_distance([128; 3], TRUNCATION);
        let e = try_l1_error(&case.sdf, &case.gt128, &up)
            .expect("consistent grids")
            .expect("unknown voxels in the band");
        m.add(CLASSES[case.class], e);
    }
    m
}

fn input_only(cases: &[Case]) -> MeanByClass {
    let mut m = MeanByClass::new();
    for case in cases {
        let input = case.sdf.map(|&v| input_distance(v));
        let up = input.resample_distance([128; 3], TRUNCATION);
        let e = try_l1_error(&case.sdf, &case.gt128, &up)
            .expect("consistent grids")
            .expect("unknown voxels in the band");
        m.add(CLASSES[case.class], e);
    }
    m
}

/// The alternatives of the tuning table, against the default.
fn variants() -> Vec<(&'static str, SynthesisOptions)> {
    let d = SynthesisOptions::default();
    let with = |f: &dyn Fn(&mut SynthesisOptions)| {
        let mut o = d.clone();
        f(&mut o);
        o
    };
    let lv = |f: &dyn Fn(&mut LevelOptions)| {
        with(&|o: &mut SynthesisOptions| {
            f(&mut o.level64);
            f(&mut o.level128);
        })
    };
    vec![
        ("default", d.clone()),
        ("paper", SynthesisOptions::paper()),
        // Tuned for the ℓ1 alone: every neighbour's 4 best matches averaged with the
        // estimate — the lowest ℓ1, but too blurry to mesh at DF = 1.
        (
            "l1-only tuning",
            with(&|o| {
                o.per_neighbour = true;
                o.estimate_weight = 2.0;
                o.coarse_weight = 1.0;
                o.blurred_passes = 0;
            }),
        ),
        ("no neighbour band", with(&|o| o.neighbour_band = false)),
        ("matches per neighbour", with(&|o| o.per_neighbour = true)),
        ("sharp pass (no blurred)", with(&|o| o.blurred_passes = 0)),
        ("+ a sharp pass", lv(&|l| l.iterations = 2)),
        ("estimate weight 0", with(&|o| o.estimate_weight = 0.0)),
        ("estimate weight 2", with(&|o| o.estimate_weight = 2.0)),
        ("coarse weight 1", with(&|o| o.coarse_weight = 1.0)),
        ("coarse weight 3", with(&|o| o.coarse_weight = 3.0)),
        ("matches 2", lv(&|l| l.matches = 2)),
        ("matches 8", lv(&|l| l.matches = 8)),
        ("window 0", lv(&|l| l.window_radius = 0)),
        ("window 2", lv(&|l| l.window_radius = 2)),
        ("patch 5³", lv(&|l| l.patch_radius = 2)),
        (
            "patch 5³ stride 2",
            lv(&|l| {
                l.patch_radius = 2;
                l.patch_stride = 2;
            }),
        ),
        ("pca 4", with(&|o| o.pca_dims = 4)),
        ("pca 12", with(&|o| o.pca_dims = 12)),
        ("position weight 0", with(&|o| o.position_weight = 0.0)),
        (
            "vote 1",
            with(&|o| {
                o.level64.vote_radius = 1;
                o.level128.vote_radius = 1;
                o.estimate_weight *= 27.0;
            }),
        ),
        ("band 1.5", with(&|o| o.band = 1.5)),
    ]
}

/// The voxels on the DF = `iso` isosurface of a grid: inside (DF < iso) with a
/// 6-neighbour outside.
fn surface_voxels(g: &Grid<f32>, iso: f32) -> Vec<[i32; 3]> {
    let d = g.dims()[0];
    let mut out = Vec::new();
    for z in 0..d {
        for y in 0..d {
            for x in 0..d {
                if *g.get(x, y, z) >= iso {
                    continue;
                }
                let (a, b, c) = (x as isize, y as isize, z as isize);
                let edge = [
                    (1, 0, 0),
                    (-1, 0, 0),
                    (0, 1, 0),
                    (0, -1, 0),
                    (0, 0, 1),
                    (0, 0, -1),
                ]
                .iter()
                .any(|&(dx, dy, dz)| {
                    g.get_checked(a + dx, b + dy, c + dz)
                        .is_none_or(|&v| v >= ISO_LEVEL)
                });
                if edge {
                    out.push([x as i32, y as i32, z as i32]);
                }
            }
        }
    }
    out
}

/// Largest distance (128³ voxels) the surface metrics look for a counterpart.
const SURFACE_CAP: i32 = 6;

/// For every voxel of `from`, the distance to the nearest voxel of `to` (capped at
/// [`SURFACE_CAP`]).
fn nearest(from: &[[i32; 3]], to: &[[i32; 3]], dim: usize) -> Vec<f32> {
    let mut occupied = vec![false; dim * dim * dim];
    for p in to {
        occupied[(p[2] as usize * dim + p[1] as usize) * dim + p[0] as usize] = true;
    }
    let r = SURFACE_CAP;
    let mut offsets: Vec<(f32, [i32; 3])> = Vec::new();
    for dz in -r..=r {
        for dy in -r..=r {
            for dx in -r..=r {
                let d = ((dx * dx + dy * dy + dz * dz) as f32).sqrt();
                if d <= r as f32 {
                    offsets.push((d, [dx, dy, dz]));
                }
            }
        }
    }
    offsets.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = dim as i32;
    from.par_iter()
        .map(|p| {
            for (d, o) in &offsets {
                let q = [p[0] + o[0], p[1] + o[1], p[2] + o[2]];
                if q.iter().all(|&c| c >= 0 && c < n)
                    && occupied[(q[2] as usize * dim + q[1] as usize) * dim + q[0] as usize]
                {
                    return *d;
                }
            }
            r as f32
        })
        .collect()
}

/// Mesh-level quality of a 128³ DF against the ground truth, on their DF = `iso`
/// isosurfaces (what the pipeline meshes): the F-score at 2 voxels (harmonic mean of
/// the share of predicted surface within 2 voxels of the true one and the reverse) and
/// the symmetric chamfer distance (mean of both directions, capped at
/// [`SURFACE_CAP`] voxels: an empty prediction scores 0 and 6).
fn surface_quality(gt: &Grid<f32>, pred: &Grid<f32>, iso: f32) -> (f32, f32) {
    let dim = gt.dims()[0];
    let (sg, sp) = (surface_voxels(gt, iso), surface_voxels(pred, iso));
    if sp.is_empty() || sg.is_empty() {
        return (0.0, SURFACE_CAP as f32);
    }
    let (dp, dg) = (nearest(&sp, &sg, dim), nearest(&sg, &sp, dim));
    let share = |v: &[f32]| v.iter().filter(|&&d| d <= 2.0).count() as f32 / v.len() as f32;
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    let (precision, recall) = (share(&dp), share(&dg));
    let f = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    (f, 0.5 * (mean(&dp) + mean(&dg)))
}

/// Error split by region: mean |gt − pred| where only gt is near (< 2.5), where both
/// are, and where only the prediction is; and the share of each region.
fn regions(case: &Case, pred: &Grid<f32>) -> [f64; 6] {
    let (mut s, mut n) = ([0.0f64; 3], [0usize; 3]);
    for z in 0..128 {
        for y in 0..128 {
            for x in 0..128 {
                if shapecomplete::conventions::is_known(*case.sdf.get(x / 4, y / 4, z / 4)) {
                    continue;
                }
                let g = case.gt128.get(x, y, z).min(3.0);
                let p = pred.get(x, y, z).clamp(0.0, 3.0);
                let r = match (g < 2.5, p < 2.5) {
                    (true, false) => 0,
                    (true, true) => 1,
                    (false, true) => 2,
                    _ => continue,
                };
                s[r] += (g - p).abs() as f64;
                n[r] += 1;
            }
        }
    }
    let tot = (n[0] + n[1] + n[2]) as f64;
    [
        s[0] / n[0].max(1) as f64,
        s[1] / n[1].max(1) as f64,
        s[2] / n[2].max(1) as f64,
        n[0] as f64 / tot,
        n[1] as f64 / tot,
        n[2] as f64 / tot,
    ]
}

/// Where the error comes from: the EPN's prediction against a perfect 32³ prediction
/// (the ground truth's own 32³ DF), upsampled and synthesized with each of `variants`.
fn diagnose(cases: &[Case], db: &[DbShape], variants: &[(&str, SynthesisOptions)]) {
    println!();
    println!(
        "{:<40}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}",
        "diagnosis (mean over scans)",
        "ℓ1@128",
        "gt-only",
        "both",
        "pr-only",
        "%gt",
        "%both",
        "%pr",
        "surface"
    );
    println!("(last column: surface error, see surface_error)");
    let row = |name: &str, f: &dyn Fn(&Case) -> Grid<f32>| {
        let mut acc = [0.0f64; 7];
        let mut surf = 0.0f64;
        for c in cases {
            let p = f(c);
            surf += surface_quality(&c.gt128, &p, ISO_LEVEL).0 as f64;
            let e = try_l1_error(&c.sdf, &c.gt128, &p).unwrap().unwrap();
            acc[0] += e as f64;
            for (a, r) in acc[1..].iter_mut().zip(regions(c, &p)) {
                *a += r;
            }
        }
        let n = cases.len() as f64;
        print!("{name:<40}");
        for (k, a) in acc.iter().enumerate() {
            if k >= 4 {
                print!("{:>7.1}%", 100.0 * a / n);
            } else {
                print!("{:>8.3}", a / n);
            }
        }
        println!("{:>8.3}", surf / n);
    };
    let nb = |c: &Case| -> Vec<&Pyramid> { c.neighbours.iter().map(|&i| &db[i].pyramid).collect() };
    row("EPN upsampled", &|c| {
        c.coarse.resample_distance([128; 3], TRUNCATION)
    });
    row("gt32 upsampled", &|c| {
        c.gt_pyramid.levels()[0].resample_distance([128; 3], TRUNCATION)
    });
    row("gt64 upsampled", &|c| {
        c.gt_pyramid.levels()[1].resample_distance([128; 3], TRUNCATION)
    });
    for alpha in [0.5f32, 0.6, 0.7, 0.8, 0.9] {
        row(&format!("EPN x{alpha} upsampled"), &|c| {
            c.coarse
                .map(|v| v * alpha)
                .resample_distance([128; 3], TRUNCATION)
        });
        row(&format!("gt32 x{alpha} upsampled"), &|c| {
            c.gt_pyramid.levels()[0]
                .map(|v| v * alpha)
                .resample_distance([128; 3], TRUNCATION)
        });
    }
    for (name, o) in variants {
        row(&format!("EPN + {name}"), &|c| {
            synthesize(&c.coarse, &nb(c), o).unwrap().df128
        });
        row(&format!("EPN + {name}, oracle"), &|c| {
            synthesize(&c.coarse, &[&c.gt_pyramid], o).unwrap().df128
        });
        row(&format!("gt32 + {name}"), &|c| {
            synthesize(&c.gt_pyramid.levels()[0], &nb(c), o)
                .unwrap()
                .df128
        });
        row(&format!("gt32 + {name}, oracle"), &|c| {
            synthesize(&c.gt_pyramid.levels()[0], &[&c.gt_pyramid], o)
                .unwrap()
                .df128
        });
    }
}

fn print_classes(rows: &[(&str, &MeanByClass)]) {
    print!("{:<26}", "ℓ1@128");
    for c in CLASSES {
        print!("{c:>9}");
    }
    println!("{:>9}", "all");
    for (name, m) in rows {
        print!("{name:<26}");
        for c in CLASSES {
            match m.class_mean(c) {
                Some(v) => print!("{v:>9.3}"),
                None => print!("{:>9}", "-"),
            }
        }
        println!("{:>9.3}", m.overall().unwrap_or(f32::NAN));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let sweep = args.iter().any(|a| a == "--sweep");
    let (db_per_class, val_per_class, min_runs) = if quick { (4, 1, 8) } else { (16, 3, 48) };
    let root = env!("CARGO_MANIFEST_DIR");
    let cls = ClassifierModel::load(format!("{root}/models/classifier.onnx")).expect("classifier");
    let epn = EpnModel::load(format!("{root}/models/epn.onnx")).expect("EPN");

    let t = Instant::now();
    let db = build_database(db_per_class);
    let embeddings: Vec<f32> = db
        .iter()
        .flat_map(|s| {
            cls.classify(&s.pyramid.levels()[0], true)
                .expect("embedding")
                .1
        })
        .collect();
    let real = args.iter().find_map(|a| a.strip_prefix("--real="));
    let cases = match real {
        Some(lib) => build_real_cases(lib, &cls, &epn, &embeddings),
        None => build_cases(val_per_class, &cls, &epn, &embeddings),
    };
    let retrieved_right = cases
        .iter()
        .map(|c| {
            c.neighbours
                .iter()
                .filter(|&&n| db[n].class == c.class)
                .count()
        })
        .sum::<usize>();
    println!(
        "database {} shapes ({db_per_class}/class), validation {} scans ({}, \
         1-4 views), built in {:.1} s; neighbours of the right class: {retrieved_right}/{}; \
         {} threads",
        db.len(),
        cases.len(),
        match real {
            Some(lib) => format!("validation part of the real library {lib}"),
            None => format!("{val_per_class}/class"),
        },
        t.elapsed().as_secs_f64(),
        cases.len() * 3,
        rayon::current_num_threads()
    );

    let base = baseline(&cases);
    let (mut base_f, mut base_c, mut base_fm) = (0.0f32, 0.0f32, 0.0f32);
    for c in &cases {
        let up = c.coarse.resample_distance([128; 3], TRUNCATION);
        let (f, ch) = surface_quality(&c.gt128, &up, ISO_LEVEL);
        base_f += f / cases.len() as f32;
        base_c += ch / cases.len() as f32;
        base_fm += surface_quality(&c.gt128, &up, mesh_iso_level(128)).0 / cases.len() as f32;
    }
    let input = input_only(&cases);
    let opts = SynthesisOptions::default();
    let ev = evaluate(&cases, &db, &opts, min_runs, false);
    print_classes(&[
        ("input distances, upsampled", &input),
        ("EPN upsampled (baseline)", &base),
        ("EPN + synthesis", &ev.l1),
    ]);
    let (b, s) = (base.overall().unwrap(), ev.l1.overall().unwrap());
    println!(
        "synthesis vs upsampled EPN: {:+.1}% ℓ1@128 (all shapes); DF=1 surface F-score@2 \
         {:.3} vs {:.3}, chamfer {:.2} vs {:.2} voxels; F-score@2 of the DF = {} \
         surfaces (the pipeline's mesh level) {:.3} vs {:.3}",
        100.0 * (s - b) / b,
        ev.fscore,
        base_f,
        ev.chamfer,
        base_c,
        mesh_iso_level(128),
        ev.fscore_mesh,
        base_fm
    );
    println!(
        "time, median over {} runs: level 64 {:.1} ms, level 128 {:.1} ms, both {:.1} ms \
         (median active voxels {:.0} / {:.0})",
        min_runs.max(cases.len()),
        ev.ms64,
        ev.ms128,
        ev.total,
        ev.active64,
        ev.active128
    );

    // `--dump=DIR`: the 128³ DFs of the first scan of every class (ground truth, EPN
    // upsampled, paper's synthesis, default synthesis) as .df files, for
    // `shapecomplete preview`.
    if let Some(dir) = args.iter().find_map(|a| a.strip_prefix("--dump=")) {
        std::fs::create_dir_all(dir).expect("dump directory");
        for case in cases.iter().step_by(val_per_class as usize) {
            let n: Vec<&Pyramid> = case.neighbours.iter().map(|&i| &db[i].pyramid).collect();
            let name = CLASSES[case.class];
            let grids = [
                ("1gt", case.gt128.clone()),
                ("2epn", case.coarse.resample_distance([128; 3], TRUNCATION)),
                (
                    "3paper",
                    synthesize(&case.coarse, &n, &SynthesisOptions::paper())
                        .unwrap()
                        .df128,
                ),
                ("4synth", synthesize(&case.coarse, &n, &opts).unwrap().df128),
            ];
            for (tag, g) in grids {
                let path = format!("{dir}/{name}_{tag}.df");
                shapecomplete::grid::io::write_grid(&path, &g).expect("write");
            }
        }
    }

    if args.iter().any(|a| a == "--diagnose") {
        let picked: Vec<(&str, SynthesisOptions)> = variants()
            .into_iter()
            .filter(|(n, _)| args.iter().any(|a| a == n) || *n == "default")
            .collect();
        diagnose(&cases, &db, &picked);
    }

    if sweep {
        println!();
        println!(
            "{:<26}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}",
            "variant",
            "ℓ1@128",
            "vs base",
            "F@2",
            "chamfer",
            "F@2 mesh",
            "ms 64",
            "ms 128",
            "ms both"
        );
        println!(
            "{:<26}{b:>9.3}{:>9}{base_f:>9.3}{base_c:>9.2}{base_fm:>9.3}",
            "EPN upsampled", ""
        );
        let runs = cases.len();
        // `--only=a,b`: just these variants.
        let only: Option<Vec<String>> = args
            .iter()
            .find_map(|a| a.strip_prefix("--only="))
            .map(|v| v.split(',').map(str::to_string).collect());
        let mut rows: Vec<(&str, Evaluation)> = variants()
            .into_iter()
            .filter(|(n, _)| only.as_ref().is_none_or(|o| o.iter().any(|x| x == n)))
            .map(|(name, o)| (name, evaluate(&cases, &db, &o, runs, false)))
            .collect();
        rows.push((
            "oracle: gt as neighbour",
            evaluate(&cases, &db, &opts, runs, true),
        ));
        for (name, e) in &rows {
            let l = e.l1.overall().unwrap();
            println!(
                "{name:<26}{l:>9.3}{:>8.1}%{:>9.3}{:>9.2}{:>9.3}{:>9.1}{:>9.1}{:>9.1}",
                100.0 * (l - b) / b,
                e.fscore,
                e.chamfer,
                e.fscore_mesh,
                e.ms64,
                e.ms128,
                e.total
            );
        }
    }
}
