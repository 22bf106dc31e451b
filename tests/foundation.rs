//! End-to-end checks of the foundation: every class's procedural shape, virtually
//! scanned, has known-free and unknown voxels, and its observed surface lies where the
//! mesh is (checked against the exact DF of the same object frame); and the CLI's
//! `shapes`, `scan` and `preview` commands produce files that read back.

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
