//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) and the crash
//! regressions (`tests/data/fuzz/<target>/`) through `shapecomplete::server::fuzz`, each
//! input under a time limit: no panic, no hang. This is the CI half of the fuzzing
//! (docs/reliability.md, "Fuzzing"); no fuzzer is needed to run it.
//!
//! `make_seeds` (ignored) writes the seed corpora from the project's own writers:
//! `fuzz/make-seeds.sh` runs it.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use base64::Engine;
use prost::Message;
use shapecomplete::server::fuzz::TARGETS;

/// Per-input limit of the replay. The fuzzing runs used 1 s on the release build;
/// the test build is slower (opt-level 1) and CI machines are shared.
const LIMIT: Duration = Duration::from_secs(10);

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    v.sort();
    v
}

/// Runs `f` on `data` in a thread; Err names a panic or a time-out.
fn run_limited(f: fn(&[u8]), data: Vec<u8>) -> Result<Duration, String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let t0 = Instant::now();
        let r = std::panic::catch_unwind(|| f(&data));
        let _ = tx.send(r.map(|_| t0.elapsed()));
    });
    match rx.recv_timeout(LIMIT) {
        Ok(Ok(d)) => Ok(d),
        Ok(Err(p)) => Err(format!(
            "panicked: {}",
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
        Err(_) => Err(format!("ran longer than {LIMIT:?}")),
    }
}

#[test]
fn corpora_and_regressions_replay_cleanly() {
    let mut failures = Vec::new();
    for &(name, f) in TARGETS {
        let corpus = files(&root().join("fuzz/corpus").join(name));
        assert!(
            !corpus.is_empty(),
            "fuzz/corpus/{name} is empty: every target has a committed seed corpus"
        );
        let regressions = files(&root().join("tests/data/fuzz").join(name));
        let mut slowest = Duration::ZERO;
        for p in corpus.iter().chain(&regressions) {
            match run_limited(f, std::fs::read(p).unwrap()) {
                Ok(d) => slowest = slowest.max(d),
                Err(e) => failures.push(format!("{name}: {}: {e}", p.display())),
            }
        }
        eprintln!(
            "{name}: {} corpus files, {} regressions, slowest {slowest:?}",
            corpus.len(),
            regressions.len()
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The replay itself catches what it is meant to: a panicking and a hanging target.
#[test]
fn the_replay_reports_panics_and_hangs() {
    fn panics(_: &[u8]) {
        panic!("boom");
    }
    fn hangs(_: &[u8]) {
        std::thread::sleep(LIMIT + Duration::from_secs(2));
    }
    assert!(run_limited(panics, vec![]).unwrap_err().contains("boom"));
    assert!(run_limited(hangs, vec![]).unwrap_err().contains("longer"));
    assert!(run_limited(|_| {}, vec![]).is_ok());
}

// ---------------------------------------------------------------------------------------
// Seeds

use shapecomplete::capture::disk::encode_png16;
use shapecomplete::database::format::HEADER_LEN;
use shapecomplete::database::{DATA_FILE, DatabaseWriter, DbMeta, DbSource, ShapeRecord};
use shapecomplete::grid::io::encode_grid;
use shapecomplete::grid::{Grid, Pyramid};
use shapecomplete::mesh::Mesh;
use shapecomplete::mesh::io::{encode_obj, encode_ply_binary};
use shapecomplete::scan::{ScanOptions, virtual_scan};
use shapecomplete::server::pb;

fn tetra() -> Mesh {
    Mesh {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        normals: Vec::new(),
        colors: Vec::new(),
    }
}

const W: usize = 16;
const H: usize = 12;
const IDENTITY: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

fn depth_px() -> Vec<u16> {
    (0..W * H).map(|i| 900 + (i % 7) as u16 * 10).collect()
}

fn b64(b: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(b)
}

fn intrinsics_json() -> serde_json::Value {
    serde_json::json!({"width": W, "height": H, "fx": 12.0, "fy": 12.0, "cx": 7.5, "cy": 5.5})
}

fn pb_header(with_box: bool) -> pb::FramesHeader {
    pb::FramesHeader {
        intrinsics: Some(pb::Intrinsics {
            width: W as u32,
            height: H as u32,
            fx: 12.0,
            fy: 12.0,
            cx: 7.5,
            cy: 5.5,
        }),
        depth_scale: 1000.0,
        depth_max: 4.0,
        r#box: with_box.then(|| pb::WorldBox {
            origin: vec![-0.5, -0.5, 0.5],
            size: vec![1.0, 1.0, 1.0],
        }),
        ..Default::default()
    }
}

fn pb_frames() -> Vec<pb::DepthFrame> {
    use pb::depth_frame::Depth;
    let px = depth_px();
    let u16le: Vec<u8> = px.iter().flat_map(|v| v.to_le_bytes()).collect();
    let f32le: Vec<u8> = px
        .iter()
        .flat_map(|&v| (v as f32 / 1000.0).to_le_bytes())
        .collect();
    [
        Depth::DepthPng(encode_png16(W, H, &px)),
        Depth::DepthU16(u16le),
        Depth::DepthF32(f32le),
    ]
    .into_iter()
    .map(|d| pb::DepthFrame {
        depth: Some(d),
        pose: IDENTITY.to_vec(),
        color: Vec::new(),
    })
    .collect()
}

fn tiny_database(dir: &Path) -> Vec<u8> {
    let meta = DbMeta {
        seed: 1,
        per_class: 1,
        classes: vec!["ball".into()],
        source: DbSource::Custom {
            description: "fuzz seed".into(),
        },
        classifier_fingerprint: 0x1234,
        embedding_dim: 4,
    };
    let mut w = DatabaseWriter::create(dir, meta).unwrap();
    // One shape of all-truncated levels (no bricks stored) and one with a little shell.
    let mut fine = Grid::cube(128, 3.0);
    let mut mid = Grid::cube(64, 3.0);
    let mut coarse = Grid::cube(32, 3.0);
    for (g, d) in [(&mut coarse, 32usize), (&mut mid, 64), (&mut fine, 128)] {
        for x in 0..3 {
            g.data_mut()[(d / 2 * d + d / 2) * d + d / 2 + x] = x as f32;
        }
    }
    let shapes = [
        Pyramid::new([
            Grid::cube(32, 3.0),
            Grid::cube(64, 3.0),
            Grid::cube(128, 3.0),
        ])
        .unwrap(),
        Pyramid::new([coarse, mid, fine]).unwrap(),
    ];
    for (i, p) in shapes.into_iter().enumerate() {
        w.push(&ShapeRecord {
            id: format!("s{i}"),
            class: "ball".into(),
            pyramid: p,
            embedding: vec![0.5, 0.5, 0.5, 0.5],
        })
        .unwrap();
    }
    w.finish().unwrap();
    std::fs::read(dir.join(DATA_FILE)).unwrap()
}

/// Writes the seed corpora into `$SHAPECOMPLETE_FUZZ_SEEDS/<target>/`.
#[test]
#[ignore = "writes the fuzz seeds; run by fuzz/make-seeds.sh"]
fn make_seeds() {
    let out = PathBuf::from(
        std::env::var("SHAPECOMPLETE_FUZZ_SEEDS").expect("set SHAPECOMPLETE_FUZZ_SEEDS"),
    );
    let put = |target: &str, name: &str, bytes: &[u8]| {
        let d = out.join(target);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(name), bytes).unwrap();
    };

    // .sdf: a real 32³ virtual scan and a tiny grid with unknown voxels.
    let mesh = shapecomplete::shapes::generate("chair", 3).unwrap();
    let scan = virtual_scan(&mesh, &ScanOptions::default()).unwrap();
    let sdf = encode_grid(&scan.sdf);
    put("sdf", "scan32.sdf", &sdf);
    let tiny = Grid::from_vec([3, 2, 1], vec![f32::NEG_INFINITY, -1.0, 0.0, 0.5, 3.0, 2.0]);
    put("sdf", "tiny.df", &encode_grid(&tiny.unwrap()));

    // Meshes: the project's writers, and hand-written ascii variants.
    let m = tetra();
    let mut with_normals = m.clone();
    with_normals.normals = vec![[0.0, 0.0, 1.0]; 4];
    put("obj", "tetra.obj", &encode_obj(&m));
    put("obj", "normals.obj", &encode_obj(&with_normals));
    put(
        "obj",
        "polys.obj",
        b"# quad and negative refs\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
          o a\ng b\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -2//1 \\\n -1//1\nl 1 2\nusemtl m\n",
    );
    put("ply", "tetra_le.ply", &encode_ply_binary(&m));
    put("ply", "normals_le.ply", &encode_ply_binary(&with_normals));
    put(
        "ply",
        "tetra_ascii.ply",
        b"ply\nformat ascii 1.0\ncomment c\nelement vertex 4\nproperty float x\n\
          property float y\nproperty float z\nelement face 2\n\
          property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n\
          3 0 1 2\n4 0 1 2 3\n",
    );
    let mut be = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n\
          property float y\nproperty float z\nelement face 1\n\
          property list uchar uint vertex_indices\nend_header\n"
        .to_vec();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            be.extend_from_slice(&c.to_be_bytes());
        }
    }
    be.push(3);
    for i in 0u32..3 {
        be.extend_from_slice(&i.to_be_bytes());
    }
    put("ply", "tri_be.ply", &be);
    put(
        "off",
        "tetra.off",
        b"OFF\n# tetra\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n4 1 2 3 0\n",
    );
    put(
        "off",
        "normals.off",
        b"NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n",
    );
    put(
        "stl",
        "tri_ascii.stl",
        b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
          vertex 0 1 0\nendloop\nendfacet\nendsolid t\n",
    );
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&2u32.to_le_bytes());
    for tri in [
        [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    ] {
        for c in [0f32, 0.0, 1.0] {
            stl.extend_from_slice(&c.to_le_bytes());
        }
        for v in tri {
            for c in v {
                stl.extend_from_slice(&c.to_le_bytes());
            }
        }
        stl.extend_from_slice(&[0, 0]);
    }
    put("stl", "tri_binary.stl", &stl);

    // Depth PNGs.
    let px = depth_px();
    put("depth_png", "depth16x12.png", &encode_png16(W, H, &px));
    put("depth_png", "depth1x1.png", &encode_png16(1, 1, &[1000]));

    // JSON requests: a TSDF (the scan above) and frames of each depth encoding.
    let tsdf = serde_json::json!({
        "tsdf": {"dims": [32, 32, 32], "data_base64": b64(&sdf[24..]),
                 "box": {"origin": [0.0, 0.0, 0.0], "size": [1.0, 2.0, 1.0]}, "floor": "keep"},
        "options": {"format": "obj", "resolution": 64, "k": 3}
    });
    put("request_json", "tsdf.json", tsdf.to_string().as_bytes());
    let u16le: Vec<u8> = px.iter().flat_map(|v| v.to_le_bytes()).collect();
    let f32le: Vec<u8> = px
        .iter()
        .flat_map(|&v| (v as f32 / 1000.0).to_le_bytes())
        .collect();
    let frames = serde_json::json!({
        "frames": {
            "intrinsics": intrinsics_json(), "depth_scale": 1000.0, "depth_max": 4.0,
            "box": {"origin": [-0.5, -0.5, 0.5], "size": [1.0, 1.0, 1.0]},
            "empty_pixels": "free", "camera_convention": "opencv", "up": [0.0, 1.0, 0.0],
            "floor": "remove",
            "frames": [
                {"depth_png_base64": b64(&encode_png16(W, H, &px)), "pose": IDENTITY},
                {"depth_u16_base64": b64(&u16le), "pose": IDENTITY},
                {"depth_f32_base64": b64(&f32le), "pose": IDENTITY}
            ]
        },
        "options": {"format": "ply", "max_triangles": 500, "include_input": true}
    });
    put("request_json", "frames.json", frames.to_string().as_bytes());

    // gRPC: CompleteRequest (method byte 0) of each scan kind, and a CompleteFrames
    // stream (method byte 1: length-delimited FramesMessages).
    let with_method = |m: u8, body: Vec<u8>| {
        let mut v = vec![m];
        v.extend_from_slice(&body);
        v
    };
    let options = Some(pb::Options {
        resolution: 64,
        format: pb::MeshFormat::Obj as i32,
        k: 2,
        ..Default::default()
    });
    let req = |scan, floor| pb::CompleteRequest {
        scan: Some(scan),
        options,
        floor,
    };
    use pb::complete_request::Scan;
    let grid_bytes = sdf[24..].to_vec();
    put(
        "grpc_request",
        "tsdf_data.bin",
        &with_method(
            0,
            req(
                Scan::Tsdf(pb::Tsdf {
                    dims: vec![32, 32, 32],
                    data: grid_bytes,
                    r#box: Some(pb::WorldBox {
                        origin: vec![0.0; 3],
                        size: vec![1.0; 3],
                    }),
                    ..Default::default()
                }),
                pb::FloorMode::Keep as i32,
            )
            .encode_to_vec(),
        ),
    );
    put(
        "grpc_request",
        "tsdf_values.bin",
        &with_method(
            0,
            req(
                Scan::Tsdf(pb::Tsdf {
                    dims: vec![32, 32, 32],
                    values: scan.sdf.data().to_vec(),
                    ..Default::default()
                }),
                0,
            )
            .encode_to_vec(),
        ),
    );
    put(
        "grpc_request",
        "sdf_file.bin",
        &with_method(0, req(Scan::SdfFile(sdf.clone()), 0).encode_to_vec()),
    );
    put(
        "grpc_request",
        "frames.bin",
        &with_method(
            0,
            req(
                Scan::Frames(pb::Frames {
                    header: Some(pb_header(false)),
                    frames: pb_frames(),
                }),
                0,
            )
            .encode_to_vec(),
        ),
    );
    let mut stream = Vec::new();
    pb::FramesMessage {
        message: Some(pb::frames_message::Message::Start(pb::FramesStart {
            header: Some(pb_header(true)),
            options,
        })),
    }
    .encode_length_delimited(&mut stream)
    .unwrap();
    for f in pb_frames() {
        pb::FramesMessage {
            message: Some(pb::frames_message::Message::Frame(f)),
        }
        .encode_length_delimited(&mut stream)
        .unwrap();
    }
    put("grpc_request", "stream.bin", &with_method(1, stream));

    // database.bin: two shapes (one without stored bricks, one with a few).
    let dir = tempfile::tempdir().unwrap();
    let bin = tiny_database(dir.path());
    assert!(bin.len() > HEADER_LEN);
    put("database", "two_shapes.bin", &bin);
}
