//! Shape database timings and sizes: `cargo bench --bench database`.
//!
//! Builds the default database (32 procedural shapes × 8 classes, seed 1, the committed
//! `models/classifier.onnx`; `DB_BENCH_PER_CLASS=N` for another size) into a temporary
//! folder, then reports:
//!
//! * build time (all cores) and file size, per shape and per level;
//! * `Database::open` (manifest, mmap, checks, k-d tree) — median of repeated opens;
//! * `pyramid(i)` and `level(i, 128)` decode times — medians over every shape;
//! * `nearest(k = 3)` — median over queries near the stored embeddings, with a
//!   brute-force scan of the same matrix for comparison;
//! * the kiddo tree's build time from 256, 4096 and 16384 random 128-d embeddings;
//! * how large the 64³ and 128³ levels would be with 4³, 8³ or 16³ bricks, or dense,
//!   and how long they take to decode.

use std::hint::black_box;
use std::time::Instant;

use shapecomplete::database::format::{LevelLayout, decode_level, encode_level};
use shapecomplete::database::{self, BuildSpec, Database};
use shapecomplete::grid::Pyramid;
use shapecomplete::model::ClassifierModel;
use shapecomplete::rng::Rng;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let per_class: usize = std::env::var("DB_BENCH_PER_CLASS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(database::DEFAULT_PER_CLASS);
    let classifier_path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/classifier.onnx");
    let classifier = ClassifierModel::load(classifier_path).expect("committed classifier");
    let fp = database::fingerprint_file(classifier_path).expect("classifier bytes");
    let dir = tempfile::tempdir().expect("temp dir");
    let spec = BuildSpec {
        per_class,
        ..BuildSpec::default_in(dir.path())
    };

    let t = Instant::now();
    let report = database::build(&spec, &classifier, fp, &|| {}).expect("build");
    let build_s = t.elapsed().as_secs_f64();
    let n = report.info.shapes.len();
    let file_len = report.info.file_len;
    println!(
        "build: {n} shapes ({per_class} per class × {} classes) in {build_s:.1} s on {} threads = {:.0} ms per shape",
        report.info.classes.len(),
        rayon::current_num_threads(),
        build_s * 1e3 / n as f64
    );
    println!(
        "file: {:.2} MiB ({:.0} KiB per shape; dense u8 would be {:.0} KiB per shape)",
        file_len as f64 / (1 << 20) as f64,
        file_len as f64 / 1024.0 / n as f64,
        (32usize.pow(3) + 64usize.pow(3) + 128usize.pow(3)) as f64 / 1024.0
    );

    let mut open = Vec::new();
    for _ in 0..30 {
        let t = Instant::now();
        black_box(Database::open(dir.path()).expect("open"));
        open.push(ms(t));
    }
    let db = Database::open(dir.path()).expect("open");
    for dim in [32, 64, 128] {
        let mut b: Vec<f64> = (0..n)
            .map(|i| db.level_bytes(i, dim).unwrap() as f64)
            .collect();
        let mean = b.iter().sum::<f64>() / n as f64;
        println!(
            "  level {dim:>3}³: mean {:.1} KiB, median {:.1} KiB, max {:.1} KiB per shape",
            mean / 1024.0,
            median(&mut b) / 1024.0,
            b.iter().cloned().fold(0.0, f64::max) / 1024.0
        );
    }
    println!("open: median {:.2} ms", median(&mut open));

    // Decode every shape, twice over (page cache warm after the build). The three
    // levels alone versus `pyramid(i)`, which adds `Pyramid::new`'s value checks.
    let mut pyr = Vec::new();
    let mut l128 = Vec::new();
    let mut levels = Vec::new();
    let mut checks = Vec::new();
    for _ in 0..2 {
        for i in 0..n {
            let t = Instant::now();
            black_box(db.pyramid(i).expect("pyramid"));
            pyr.push(ms(t));
            let t = Instant::now();
            let g32 = db.level(i, 32).expect("level");
            let g64 = db.level(i, 64).expect("level");
            let t128 = Instant::now();
            let g128 = db.level(i, 128).expect("level");
            l128.push(ms(t128));
            levels.push(ms(t));
            let t = Instant::now();
            black_box(Pyramid::new([g32, g64, g128]).expect("valid levels"));
            checks.push(ms(t));
        }
    }
    println!(
        "pyramid(i): median {:.2} ms = the three level(i, dim) decodes {:.2} ms (level(i, 128) {:.2} ms) + Pyramid::new's value checks {:.2} ms",
        median(&mut pyr),
        median(&mut levels),
        median(&mut l128),
        median(&mut checks)
    );

    // Queries: stored embeddings plus noise, renormalised.
    let dim = db.info().embedding_dim;
    let mut rng = Rng::new(11);
    let queries: Vec<Vec<f32>> = (0..2000)
        .map(|q| {
            let e = db.embedding(q % n).unwrap();
            let v: Vec<f32> = e.iter().map(|x| x + 0.05 * rng.normal()).collect();
            let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            v.into_iter().map(|x| x / norm).collect()
        })
        .collect();
    let mut knn = Vec::new();
    for q in &queries {
        let t = Instant::now();
        black_box(db.nearest(q, 3).expect("nearest"));
        knn.push(ms(t) * 1e3);
    }
    let matrix: Vec<f32> = (0..n)
        .flat_map(|i| db.embedding(i).unwrap().to_vec())
        .collect();
    let mut brute = Vec::new();
    for q in &queries {
        let t = Instant::now();
        let mut d: Vec<(f32, usize)> = matrix
            .chunks_exact(dim)
            .enumerate()
            .map(|(i, e)| (e.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum(), i))
            .collect();
        d.select_nth_unstable_by(2.min(n - 1), |a, b| a.0.total_cmp(&b.0));
        black_box(&d[..3.min(n)]);
        brute.push(ms(t) * 1e3);
    }
    println!(
        "nearest(k=3): median {:.1} µs (brute-force scan of the {n}×{dim} matrix: {:.1} µs)",
        median(&mut knn),
        median(&mut brute)
    );

    // The k-d tree is built on open from the stored matrix: its cost at larger sizes.
    for count in [256usize, 4096, 16384] {
        let points: Vec<[f32; 128]> = (0..count)
            .map(|_| {
                let mut p = [0f32; 128];
                p.iter_mut().for_each(|v| *v = rng.normal());
                let norm = p.iter().map(|x| x * x).sum::<f32>().sqrt();
                p.iter_mut().for_each(|v| *v /= norm);
                p
            })
            .collect();
        let mut t_build = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            black_box(kiddo::ImmutableKdTree::<f32, 128>::new_from_slice(&points).expect("tree"));
            t_build.push(ms(t));
        }
        println!(
            "  kiddo tree over {count} 128-d embeddings: build {:.2} ms (median of 5)",
            median(&mut t_build)
        );
    }

    // Storage and decode time of the fine levels at other brick sizes (re-encoded from
    // the decoded levels: quantised values re-encode to the same codes).
    let bricks = [4usize, 8, 16, 0];
    let mut sizes = [[0usize; 4]; 2];
    let mut decode = [
        [Vec::new(), Vec::new(), Vec::new(), Vec::new()],
        [Vec::new(), Vec::new(), Vec::new(), Vec::new()],
    ];
    for i in 0..n {
        let p = db.pyramid(i).expect("pyramid");
        for (k, dim) in [64usize, 128].into_iter().enumerate() {
            for (j, brick) in bricks.into_iter().enumerate() {
                let layout = LevelLayout { dim, brick };
                let (blob, stored) = encode_level(p.level(dim).unwrap(), layout);
                sizes[k][j] += blob.len();
                let t = Instant::now();
                black_box(decode_level(&blob, layout, stored).expect("decode"));
                decode[k][j].push(ms(t));
            }
        }
    }
    for (k, dim) in [64, 128].into_iter().enumerate() {
        let s = sizes[k].map(|b| b as f64 / 1024.0 / n as f64);
        let d: Vec<f64> = decode[k].iter_mut().map(|v| median(v)).collect();
        println!(
            "  {dim:>3}³ per shape: 4³ bricks {:.1} KiB / {:.2} ms, 8³ bricks {:.1} KiB / {:.2} ms, 16³ bricks {:.1} KiB / {:.2} ms, dense {:.1} KiB / {:.2} ms",
            s[0], d[0], s[1], d[1], s[2], d[2], s[3], d[3]
        );
    }
}
