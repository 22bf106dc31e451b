//! End-to-end checks of the foundation: every class's procedural shape, virtually
//! scanned, has known-free and unknown voxels, and its observed surface lies where the
//! mesh is (checked against the exact DF of the same object frame); and the CLI's
//! `shapes`, `scan` and `preview` commands produce files that read back; sharded
//! `build-db` and `dataset` builds (three processes) merge into the bytes of a single
//! build; `bench-models` times the committed networks on given scans, writes their
//! inputs and outputs, and refuses bad flags and scans by name; and (feature `train`)
//! `shapecomplete-train bench-train` times tiny networks.

use std::process::Command;

use shapecomplete::conventions::{CLASSES, is_known};
use shapecomplete::{geometry, grid, mesh, preview, scan, shapes};

#[test]
fn scans_of_every_class_have_free_unknown_and_surface_where_the_mesh_is() {
    for (ci, class) in CLASSES.iter().enumerate() {
        let m = shapes::generate(class, 100 + ci as u64).unwrap();
        let df = geometry::exact_df(&m, 32).unwrap();
        for views in [1, 4] {
            let opts = scan::ScanOptions {
                views,
                seed: 7 + ci as u64,
                ..Default::default()
            };
            let s = scan::virtual_scan(&m, &opts).unwrap();
            assert_eq!(s.sdf.dims(), [32, 32, 32]);
            let (mut free, mut unknown, mut surface, mut surface_near_mesh) = (0, 0, 0, 0);
            let mut free_near_mesh = 0;
            for (v, d) in s.sdf.data().iter().zip(df.data()) {
                if !is_known(*v) {
                    unknown += 1;
                } else if *v >= 2.0 {
                    free += 1;
                    // Known free space 2+ voxels in front of the surface is rarely near
                    // the mesh: fusion stores projective distances (along the camera
                    // ray), which overestimate only where a ray grazes a face or passes
                    // beside a silhouette edge (measured: 2-4% of free voxels with one
                    // view, nearly all at 0.4-1 voxel from the mesh).
                    if *d < 1.0 {
                        free_near_mesh += 1;
                    }
                }
                if is_known(*v) && v.abs() < 0.5 {
                    surface += 1;
                    if *d < 1.5 {
                        surface_near_mesh += 1;
                    }
                }
            }
            assert!(
                free > 1000,
                "{class} ({views} views): only {free} known-free voxels"
            );
            assert!(
                unknown > 100,
                "{class} ({views} views): only {unknown} unknown voxels"
            );
            assert!(
                free_near_mesh * 16 < free,
                "{class}: {free_near_mesh} of {free} free voxels lie within 1 voxel of the mesh"
            );
            assert!(
                surface > 20,
                "{class} ({views} views): only {surface} surface voxels"
            );
            let frac = surface_near_mesh as f32 / surface as f32;
            // One view: the observed surface is on the mesh. Several views: the weighted
            // average mixes a face's zero crossing with free space carved by rays that
            // graze it in another view (measured 0.78-1.0 on these seeds).
            let min_frac = if views == 1 { 0.98 } else { 0.75 };
            assert!(
                frac > min_frac,
                "{class}: only {frac} of the observed surface is on the mesh"
            );
            assert!(
                (0.05..=0.95).contains(&s.observed_fraction),
                "{class}: observed fraction {}",
                s.observed_fraction
            );
        }
    }
}

#[test]
fn more_views_observe_more() {
    let m = shapes::generate("chair", 3).unwrap();
    let frac = |views| {
        let opts = scan::ScanOptions {
            views,
            seed: 11,
            ..Default::default()
        };
        scan::virtual_scan(&m, &opts).unwrap().observed_fraction
    };
    let (one, nine) = (frac(1), frac(9));
    assert!(nine > one + 0.1, "1 view {one}, 9 views {nine}");
}

#[test]
fn cli_bench_models_times_writes_and_refuses_bad_input() {
    let exe = env!("CARGO_BIN_EXE_shapecomplete");
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models");
    let dir = tempfile::tempdir().unwrap();
    let m = shapes::generate("chair", 3).unwrap();
    let opts = scan::ScanOptions {
        views: 2,
        seed: 1,
        ..Default::default()
    };
    let good = dir.path().join("chair.sdf");
    grid::io::write_grid(&good, &scan::virtual_scan(&m, &opts).unwrap().sdf).unwrap();
    let small = dir.path().join("small.sdf");
    grid::io::write_grid(&small, &grid::Grid::cube(16, 1.0f32)).unwrap();
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(exe)
            .arg("bench-models")
            .args(["--models", models])
            .args(args)
            .output()
            .unwrap()
    };
    let (out_dir, json) = (dir.path().join("out"), dir.path().join("r.json"));
    let out = run(&[
        "--runs".as_ref(),
        "2".as_ref(),
        "--warmup".as_ref(),
        "0".as_ref(),
        "--profile".as_ref(),
        "1".as_ref(),
        "--scans".as_ref(),
        good.as_os_str(),
        "--write".as_ref(),
        out_dir.as_os_str(),
        "--json".as_ref(),
        json.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(r["graph"], "rewritten");
    assert_eq!(r["inputs"], serde_json::json!(["chair"]));
    for m in ["classifier", "epn"] {
        assert_eq!(r[m]["calls_ms"].as_array().unwrap().len(), 2, "{m}");
        assert!(
            !r[m]["profile"]["nodes"].as_array().unwrap().is_empty(),
            "{m}"
        );
    }
    for (file, values) in [
        ("input.f32", 2 * 32 * 32 * 32),
        ("probabilities.f32", 8),
        ("embedding.f32", 128),
        ("df_log.f32", 32 * 32 * 32),
    ] {
        let len = std::fs::metadata(out_dir.join(file)).unwrap().len();
        assert_eq!(len, 4 * values as u64, "{file}");
    }
    let refused = |args: &[&std::ffi::OsStr], needle: &str| {
        let out = run(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
    };
    refused(
        &["--runs".as_ref(), "0".as_ref()],
        "--runs must be at least 1",
    );
    let missing = dir.path().join("missing.sdf");
    refused(&["--scans".as_ref(), missing.as_os_str()], "missing.sdf");
    refused(&["--scans".as_ref(), small.as_os_str()], "[16, 16, 16]");
    refused(&["--graph".as_ref(), "faster".as_ref()], "--graph");
}

#[test]
fn cli_shapes_scan_preview() {
    let exe = env!("CARGO_BIN_EXE_shapecomplete");
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    let out = Command::new(exe)
        .args([
            "shapes", "--class", "table", "--count", "2", "--seed", "5", "--out",
        ])
        .arg(&lib)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let obj = lib.join("table").join("table_000006.obj");
    let m = mesh::io::load_mesh(&obj).unwrap();
    let g = shapes::generate("table", 6).unwrap();
    assert_eq!(m.triangles, g.triangles);
    assert_eq!(m.positions.len(), g.positions.len());
    for (p, q) in m.positions.iter().zip(&g.positions) {
        for a in 0..3 {
            assert!((p[a] - q[a]).abs() < 1e-4, "{p:?} vs {q:?}");
        }
    }

    let sdf = dir.path().join("t.sdf");
    let df = dir.path().join("t.df");
    let out = Command::new(exe)
        .arg("scan")
        .arg(&obj)
        .args(["--views", "3", "--seed", "2", "--resolution", "32", "--out"])
        .arg(&sdf)
        .arg("--target")
        .arg(&df)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = grid::io::read_grid(&sdf).unwrap();
    let d = grid::io::read_grid(&df).unwrap();
    assert_eq!(s.dims(), [32, 32, 32]);
    assert!(s.data().iter().any(|v| *v == f32::NEG_INFINITY));
    assert!(d.data().iter().any(|v| *v < 0.5) && d.data().iter().all(|v| (0.0..=3.0).contains(v)));

    let png = dir.path().join("sheet.png");
    let out = Command::new(exe)
        .arg("preview")
        .arg(&obj)
        .arg(&sdf)
        .arg(&df)
        .args(["--tile", "128", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = preview::Image::read_png(&png).unwrap();
    // Three tiles of 128 px: two columns, two rows (auto layout), plus captions.
    assert!(
        img.width >= 2 * 128 && img.height >= 2 * 128,
        "{}x{}",
        img.width,
        img.height
    );

    // Bad input: a clear error, not a panic.
    let out = Command::new(exe)
        .args(["shapes", "--class", "spaceship", "--out"])
        .arg(&lib)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown class"));
    let bad = dir.path().join("bad.sdf");
    std::fs::write(&bad, b"definitely not a grid").unwrap();
    let out = Command::new(exe)
        .arg("preview")
        .arg(&bad)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.sdf"));
}

#[test]
fn cli_scan_writes_a_capture_that_complete_frames_reads() {
    let exe = env!("CARGO_BIN_EXE_shapecomplete");
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&std::ffi::OsStr]| {
        let out = Command::new(exe).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let p = |x: &std::path::Path| x.as_os_str().to_owned();
    let s = |x: &str| std::ffi::OsString::from(x);
    let lib = dir.path().join("lib");
    run(&[
        s("shapes").as_os_str(),
        &s("--class"),
        &s("sofa"),
        &s("--count"),
        &s("1"),
        &s("--out"),
        &p(&lib),
    ]);
    let obj = std::fs::read_dir(lib.join("sofa"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let capture = dir.path().join("capture");
    let said = run(&[
        &s("scan"),
        &p(&obj),
        &s("--views"),
        &s("4"),
        &s("--out"),
        &p(&dir.path().join("s.sdf")),
        &s("--frames-out"),
        &p(&capture),
    ]);
    assert!(said.contains("wrote 4 frames"), "{said}");
    assert!(capture.join("trajectory.log").is_file() && capture.join("intrinsic.json").is_file());
    let db = dir.path().join("db");
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    run(&[
        &s("build-db"),
        &s("--out"),
        &p(&db),
        &s("--per-class"),
        &s("1"),
        &s("--models"),
        &p(&models),
    ]);
    let mesh_out = dir.path().join("sofa.ply");
    let said = run(&[
        &s("complete"),
        &s("--frames"),
        &p(&capture),
        &s("--out"),
        &p(&mesh_out),
        &s("--resolution"),
        &s("32"),
        &s("--models"),
        &p(&models),
        &s("--database"),
        &p(&db),
    ]);
    assert!(
        said.contains("redwood capture") && said.contains("4 frames fused"),
        "{said}"
    );
    let m = mesh::io::load_mesh(&mesh_out).unwrap();
    assert!(!m.triangles.is_empty());
    // The mesh is in the capture's world (metres), where the scanner put the object:
    // the cube [-0.5, 0.5]³.
    let (lo, hi) = m.bounds().unwrap();
    assert!((0..3).all(|a| lo[a] > -0.6 && hi[a] < 0.6), "{lo:?} {hi:?}");
    // A broken capture names the file and the line.
    let log = capture.join("trajectory.log");
    let text = std::fs::read_to_string(&log)
        .unwrap()
        .replacen("0 0 1", "zero", 1);
    std::fs::write(&log, text).unwrap();
    let out = Command::new(exe)
        .args([
            s("complete"),
            s("--frames"),
            p(&capture),
            s("--out"),
            p(&mesh_out),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("trajectory.log:1"),
        "{err}"
    );
}

/// Runs `cmd`, asserts that it succeeds and returns its stderr and stdout.
fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(out.status.success(), "{cmd:?}: {text}");
    text
}

/// Runs `cmd`, asserts that it fails (without a panic) and returns its stderr.
fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{cmd:?} succeeded");
    assert!(!err.contains("panicked"), "{cmd:?}: {err}");
    err
}

/// Starts the three shards `0/3`, `1/3`, `2/3` of `exe SUBCOMMAND ARGS --out DIR/<name>i`
/// as three processes at once and waits for all of them.
fn three_shards(exe: &str, args: &[std::ffi::OsString], dir: &std::path::Path, name: &str) {
    let children: Vec<_> = (0..3)
        .map(|i| {
            Command::new(exe)
                .args(args)
                .arg("--shard")
                .arg(format!("{i}/3"))
                .arg("--out")
                .arg(dir.join(format!("{name}{i}")))
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for (i, c) in children.into_iter().enumerate() {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "shard {i}/3: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn sharded_build_db_merges_into_the_bytes_of_a_single_build() {
    let exe = env!("CARGO_BIN_EXE_shapecomplete");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let args = |seed: &str| -> Vec<std::ffi::OsString> {
        vec![
            "build-db".into(),
            "--per-class".into(),
            "2".into(),
            "--seed".into(),
            seed.into(),
            "--models".into(),
            models.clone().into(),
        ]
    };
    run_ok(
        Command::new(exe)
            .args(args("4"))
            .arg("--out")
            .arg(d.join("single")),
    );
    three_shards(exe, &args("4"), d, "s");
    // Each shard says which of how many it is, and holds every third planned shape.
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s1/shard.json")).unwrap()).unwrap();
    assert_eq!(rec["shard"]["index"], 1);
    assert_eq!(rec["shard"]["count"], 3);
    assert_eq!(rec["planned"], 16);
    assert_eq!(rec["jobs"], serde_json::json!([1, 4, 7, 10, 13]));
    assert!(
        rec["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p == "seed=4"),
        "{rec}"
    );
    let merge = |out: &str, shards: &[&str]| {
        let mut c = Command::new(exe);
        c.arg("merge-db").arg("--out").arg(d.join(out));
        for s in shards {
            c.arg(d.join(s));
        }
        c
    };
    // Any order of the shards.
    let said = run_ok(&mut merge("merged", &["s2", "s0", "s1"]));
    assert!(said.contains("merged 3 shards: 16 shapes"), "{said}");
    for f in ["database.bin", "database.json"] {
        let (a, b) = (
            std::fs::read(d.join("single").join(f)).unwrap(),
            std::fs::read(d.join("merged").join(f)).unwrap(),
        );
        assert!(
            a == b,
            "{f} of the merged shards differs from the single build's"
        );
    }

    // Refusals: a missing shard, a duplicate, a shard of other parameters, a folder
    // that is no shard; none writes a database.
    let e = run_err(&mut merge("m1", &["s0", "s2"]));
    assert!(e.contains("shard 1/3 is missing"), "{e}");
    let e = run_err(&mut merge("m2", &["s0", "s1", "s2", "s1"]));
    assert!(e.contains("shard 1/3 is given twice"), "{e}");
    run_ok(
        Command::new(exe)
            .args(args("5"))
            .args(["--shard", "1/3", "--out"])
            .arg(d.join("other1")),
    );
    let e = run_err(&mut merge("m3", &["s0", "other1", "s2"]));
    assert!(e.contains("seed=5") && e.contains("seed=4"), "{e}");
    let e = run_err(&mut merge("m4", &["s0", "single", "s2"]));
    assert!(e.contains("no shard.json"), "{e}");
    let e = run_err(&mut merge("m5", &["s0", "s1", "s2", "s0"]));
    assert!(e.contains("given twice"), "{e}");
    for m in ["m1", "m2", "m3", "m4", "m5"] {
        assert!(!d.join(m).join("database.json").exists(), "{m}");
    }
    let e = run_err(&mut merge("s1", &["s0", "s1", "s2"]));
    assert!(e.contains("is one of the shards"), "{e}");
    // --shard itself is checked.
    for (bad, why) in [
        ("3/3", "numbered from 0"),
        ("0/0", "at least 1"),
        ("1", "I/N"),
    ] {
        let e = run_err(
            Command::new(exe)
                .args(args("4"))
                .args(["--shard", bad, "--out"])
                .arg(d.join("bad")),
        );
        assert!(e.contains(why), "--shard {bad}: {e}");
    }
}

/// Every file under `root` (relative path → bytes).
#[cfg(feature = "train")]
fn tree(root: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[cfg(feature = "train")]
#[test]
fn sharded_dataset_merges_into_the_files_of_a_single_build() {
    let exe = env!("CARGO_BIN_EXE_shapecomplete-train");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = |trajectories: &str| -> Vec<std::ffi::OsString> {
        [
            "dataset",
            "--train-per-class",
            "1",
            "--test-per-class",
            "1",
            "--trajectories",
            trajectories,
            "--seed",
            "3",
            "--heading",
            "random",
        ]
        .iter()
        .map(Into::into)
        .collect()
    };
    run_ok(
        Command::new(exe)
            .args(args("2"))
            .arg("--out")
            .arg(d.join("single")),
    );
    three_shards(exe, &args("2"), d, "s");
    assert!(d.join("s1/shard.json").is_file());
    assert!(
        !d.join("s1/manifest.json").exists(),
        "a shard is not a dataset"
    );
    let merge = |out: &str, shards: &[&str]| {
        let mut c = Command::new(exe);
        c.args(["merge-datasets", "--shards", "--out"])
            .arg(d.join(out));
        for s in shards {
            c.arg("--from").arg(d.join(s));
        }
        c
    };
    let said = run_ok(&mut merge("merged", &["s1", "s2", "s0"]));
    assert!(said.contains("merged 3 shards"), "{said}");
    let (single, merged) = (tree(&d.join("single")), tree(&d.join("merged")));
    assert_eq!(
        single.keys().collect::<Vec<_>>(),
        merged.keys().collect::<Vec<_>>()
    );
    assert_eq!(
        single.len(),
        1 + 16 * 3 + 8,
        "manifest, df + 2 scans each, 8 128³ targets"
    );
    for (k, v) in &single {
        assert!(&merged[k] == v, "{k} differs");
    }
    let m = shapecomplete::dataset::Manifest::load(d.join("merged")).unwrap();
    assert_eq!(m.yaw_degrees.len(), 16);
    assert!(m.parts.is_empty());

    let e = run_err(&mut merge("m1", &["s0", "s1"]));
    assert!(e.contains("shard 2/3 is missing"), "{e}");
    let e = run_err(&mut merge("m2", &["s0", "s1", "s1", "s2"]));
    assert!(e.contains("given twice"), "{e}");
    run_ok(
        Command::new(exe)
            .args(args("3"))
            .args(["--shard", "2/3", "--out"])
            .arg(d.join("other2")),
    );
    let e = run_err(&mut merge("m3", &["s0", "s1", "other2"]));
    assert!(
        e.contains("trajectories=3") && e.contains("trajectories=2"),
        "{e}"
    );
    let e = run_err(&mut merge("merged", &["s0", "s1", "s2"]));
    assert!(e.contains("not empty"), "{e}");
    for m in ["m1", "m2", "m3"] {
        assert!(!d.join(m).join("manifest.json").exists(), "{m}");
    }
    let e = run_err(
        Command::new(exe)
            .args(args("2"))
            .args(["--shard", "2/2", "--out"])
            .arg(d.join("bad")),
    );
    assert!(e.contains("numbered from 0"), "{e}");
}

#[cfg(feature = "train")]
#[test]
fn bench_train_times_tiny_networks_and_writes_its_json() {
    use shapecomplete::train::throughput::{BenchNetwork, TrainBenchReport};
    let exe = env!("CARGO_BIN_EXE_shapecomplete-train");
    let dir = tempfile::tempdir().unwrap();
    for network in ["epn", "classifier"] {
        let json = dir.path().join(format!("{network}.json"));
        let said = run_ok(
            Command::new(exe)
                .args(["bench-train", "--network", network, "--width", "2"])
                .args([
                    "--batch",
                    "2",
                    "--warmup",
                    "1",
                    "--steps",
                    "2",
                    "--threads",
                    "1",
                ])
                .arg("--json")
                .arg(&json),
        );
        assert!(said.contains("samples/s"), "{said}");
        let r: TrainBenchReport =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(r.network == BenchNetwork::Epn, network == "epn");
        assert_eq!((r.width, r.batch, r.steps, r.threads), (2, 2, 2, 1));
        assert_eq!(r.steps_ms.len(), 2);
        assert!(
            r.median_samples_per_second > 0.0 && r.parameters > 0,
            "{r:?}"
        );
    }
    let err = run_err(Command::new(exe).args(["bench-train", "--batch", "1"]));
    assert!(err.contains("--batch must be at least 2"), "{err}");
}
