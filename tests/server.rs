//! The service end to end: a real server on 127.0.0.1 (port 0) with the committed models,
//! spoken to over HTTP/1.1 (hyper), h2c gRPC (the generated tonic client over hyper) and
//! raw TCP. Most tests share one server; the limit, readiness and drain tests start their
//! own.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use shapecomplete::conventions::CLASSES;
use shapecomplete::datagen::{SeedRange, model_seed};
use shapecomplete::grid::Grid;
use shapecomplete::mesh::Mesh;
use shapecomplete::pipeline::{Completer, CompleterConfig, CompletionOptions, PartialScan};
use shapecomplete::scan::fusion::EmptyPixels;
use shapecomplete::scan::{DepthFrame, DepthRenderer, Intrinsics, Pose, ScanOptions, TsdfVolume};
use shapecomplete::server::pb::shape_completion_client::ShapeCompletionClient;
use shapecomplete::server::pb::{self, complete_request, depth_frame, frames_message, progress};
use shapecomplete::server::{self, Config, Handle};

const SHARED_BODY_LIMIT: usize = 6 << 20;
const SHARED_MAX_FRAMES: usize = 8;

fn models_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"))
}

/// A small shape database (one procedural shape per class), built once per test binary
/// into a temporary folder, so that no server builds the default one.
fn database_dir() -> PathBuf {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    DIR.get_or_init(|| {
        use shapecomplete::database;
        let tmp = tempfile::tempdir().expect("temp dir");
        let out = tmp.path().join("database");
        let path = models_dir().join("classifier.onnx");
        let classifier = shapecomplete::model::ClassifierModel::load(&path).unwrap();
        let fingerprint = database::fingerprint_file(&path).unwrap();
        let spec = database::BuildSpec {
            per_class: 1,
            ..database::BuildSpec::default_in(&out)
        };
        database::build(&spec, &classifier, fingerprint, &|| {}).unwrap();
        (tmp, out)
    })
    .1
    .clone()
}

fn test_config() -> Config {
    Config {
        listen: "127.0.0.1:0".parse().unwrap(),
        models_dir: models_dir(),
        database_dir: database_dir(),
        workers: 2,
        max_concurrent: 2,
        queue: 16,
        timeout: Duration::from_secs(120),
        body_limit_bytes: SHARED_BODY_LIMIT,
        max_frames: SHARED_MAX_FRAMES,
        shutdown_grace: Duration::from_secs(10),
        test_hooks: true,
        ..Config::default()
    }
}

/// The shared server, on its own runtime thread for the whole test binary.
fn shared() -> SocketAddr {
    static ADDR: OnceLock<SocketAddr> = OnceLock::new();
    *ADDR.get_or_init(|| {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(async move {
                let h = server::spawn(test_config()).await.expect("server starts");
                h.wait_ready().await.expect("models load");
                tx.send(h.addr()).unwrap();
                std::future::pending::<()>().await;
            });
        });
        rx.recv_timeout(Duration::from_secs(300))
            .expect("shared server ready")
    })
}

/// The local completer, to compare the server's answers with.
fn local() -> &'static Completer {
    static C: OnceLock<Completer> = OnceLock::new();
    C.get_or_init(|| {
        Completer::open(&CompleterConfig {
            models_dir: models_dir(),
            database_dir: database_dir(),
        })
        .unwrap()
    })
}

/// The local completer's answer for a 32³ scan, default options at resolution 32.
fn local32(g: &Grid<f32>) -> shapecomplete::pipeline::Completion {
    local()
        .complete(
            &PartialScan::new(g.clone(), None).unwrap(),
            &CompletionOptions {
                resolution: 32,
                ..Default::default()
            },
        )
        .unwrap()
}

// ---------------------------------------------------------------- inputs

/// A partial scan (one virtual view) of a procedural shape, 32³.
fn partial(class: &str, i: u64) -> Grid<f32> {
    let mesh = shapecomplete::shapes::generate(class, model_seed(5, SeedRange::Train, i)).unwrap();
    shapecomplete::scan::virtual_scan(&mesh, &ScanOptions::default())
        .unwrap()
        .sdf
}

fn sdf_file(g: &Grid<f32>) -> Vec<u8> {
    shapecomplete::grid::io::encode_grid(g)
}

fn le_bytes(g: &Grid<f32>) -> Vec<u8> {
    g.data().iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn b64(b: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(b)
}

fn unb64(s: &str) -> Vec<u8> {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.decode(s).unwrap()
}

fn small_intrinsics() -> Intrinsics {
    Intrinsics {
        width: 160,
        height: 120,
        fx: 140.0,
        fy: 140.0,
        cx: 79.5,
        cy: 59.5,
    }
}

/// Depth frames of a procedural shape placed in the world box [-0.5, 0.5]³ (metres),
/// seen from `n` cameras on a circle.
fn render_frames(class: &str, n: usize) -> Vec<(DepthFrame, Pose)> {
    let mut mesh =
        shapecomplete::shapes::generate(class, model_seed(9, SeedRange::Train, 1)).unwrap();
    for p in &mut mesh.positions {
        *p = [
            (p[0] - 16.0) / 32.0,
            (p[1] - 16.0) / 32.0,
            (p[2] - 16.0) / 32.0,
        ];
    }
    mesh.normals.clear();
    let r = DepthRenderer::new(&mesh).unwrap();
    (0..n)
        .map(|i| {
            let a = 0.4 + i as f32 * 0.7;
            let eye = [1.3 * a.sin(), 0.6, 1.3 * a.cos()];
            let pose = Pose::look_at(eye, [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
            (
                r.render(&small_intrinsics(), &pose, 1000.0, 4.0).unwrap(),
                pose,
            )
        })
        .collect()
}

fn png16(f: &DepthFrame) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, f.width as u32, f.height as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut w = enc.write_header().unwrap();
    let be: Vec<u8> = f.depth.iter().flat_map(|v| v.to_be_bytes()).collect();
    w.write_image_data(&be).unwrap();
    w.finish().unwrap();
    out
}

fn u16_bytes(f: &DepthFrame) -> Vec<u8> {
    f.depth.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The known voxels of the same frames fused locally over the box (as the capture stage
/// does: weak observations removed).
fn local_known(frames: &[(DepthFrame, Pose)], empty_free: bool) -> usize {
    let mut v = TsdfVolume::new([-0.5; 3], [1.0; 3], [32; 3], 3.0).unwrap();
    for (f, p) in frames {
        let e = if empty_free {
            EmptyPixels::Free
        } else {
            EmptyPixels::Unknown
        };
        v.integrate_with(f, &small_intrinsics(), p, e).unwrap();
    }
    // The capture stage's own step after fusion: weak observations turn unknown.
    let mut g = v.to_sdf_grid();
    shapecomplete::capture::weak::remove_weak(&mut g, 32);
    PartialScan::new(g, None).unwrap().known_voxels()
}

fn frames_json(frames: &[(DepthFrame, Pose)], with_box: bool, extra: &str) -> serde_json::Value {
    let list: Vec<serde_json::Value> = frames
        .iter()
        .enumerate()
        .map(|(i, (f, p))| {
            if i % 2 == 0 {
                serde_json::json!({"depth_png_base64": b64(&png16(f)), "pose": p.to_row_major()})
            } else {
                serde_json::json!({"depth_u16_base64": b64(&u16_bytes(f)), "pose": p.to_row_major()})
            }
        })
        .collect();
    let i = small_intrinsics();
    let mut v = serde_json::json!({
        "frames": {
            "intrinsics": {"width": i.width, "height": i.height, "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy},
            "depth_scale": 1000.0,
            "depth_max": 4.0,
            "frames": list,
        },
        "options": {"resolution": 32, "include_input": true},
    });
    if with_box {
        v["frames"]["box"] =
            serde_json::json!({"origin": [-0.5, -0.5, -0.5], "size": [1.0, 1.0, 1.0]});
    }
    if !extra.is_empty() {
        v["frames"]["empty_pixels"] = serde_json::Value::String(extra.into());
    }
    v
}

// ---------------------------------------------------------------- HTTP client

struct Reply {
    status: u16,
    headers: hyper::HeaderMap,
    body: Vec<u8>,
    elapsed: Duration,
}

impl Reply {
    /// Collects an answer whose request was sent at `t0`.
    async fn read(resp: hyper::Response<hyper::body::Incoming>, t0: Instant) -> Reply {
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let body = resp
            .into_body()
            .collect()
            .await
            .unwrap()
            .to_bytes()
            .to_vec();
        Reply {
            status,
            headers,
            body,
            elapsed: t0.elapsed(),
        }
    }

    fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }

    fn error(&self) -> String {
        self.json()["error"]
            .as_str()
            .expect("an error message")
            .to_string()
    }

    fn header(&self, name: &str) -> &str {
        self.headers
            .get(name)
            .unwrap_or_else(|| panic!("no {name} header"))
            .to_str()
            .unwrap()
    }
}

async fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> Reply {
    let client = Client::builder(TokioExecutor::new()).build_http::<Full<Bytes>>();
    let mut b = hyper::Request::builder()
        .method(method)
        .uri(format!("http://{addr}{path}"));
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    let t0 = Instant::now();
    let resp = client
        .request(b.body(Full::new(Bytes::from(body))).unwrap())
        .await
        .expect("HTTP request");
    Reply::read(resp, t0).await
}

async fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, &[], Vec::new()).await
}

async fn post_sdf(addr: SocketAddr, query: &str, body: Vec<u8>, extra: &[(&str, &str)]) -> Reply {
    let mut h = vec![("content-type", "application/octet-stream")];
    h.extend_from_slice(extra);
    request(addr, "POST", &format!("/v1/complete{query}"), &h, body).await
}

async fn post_json(addr: SocketAddr, body: &serde_json::Value) -> Reply {
    request(
        addr,
        "POST",
        "/v1/complete",
        &[
            ("content-type", "application/json"),
            ("accept", "application/json"),
        ],
        serde_json::to_vec(body).unwrap(),
    )
    .await
}

fn metric_sum(text: &str, name: &str, label: &str) -> f64 {
    text.lines()
        .filter(|l| l.starts_with(name) && l.contains(label))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum()
}

// ---------------------------------------------------------------- gRPC client

type Grpc = ShapeCompletionClient<Client<HttpConnector, tonic::body::Body>>;

fn h2() -> Client<HttpConnector, tonic::body::Body> {
    Client::builder(TokioExecutor::new())
        .http2_only(true)
        .build_http()
}

fn origin(addr: SocketAddr) -> tonic::codegen::http::Uri {
    format!("http://{addr}").parse().unwrap()
}

fn grpc(addr: SocketAddr) -> Grpc {
    ShapeCompletionClient::with_origin(h2(), origin(addr))
        .max_decoding_message_size(256 << 20)
        .max_encoding_message_size(256 << 20)
}

fn tsdf_request(g: &Grid<f32>, options: pb::Options) -> pb::CompleteRequest {
    pb::CompleteRequest {
        scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
            dims: vec![32, 32, 32],
            values: g.data().to_vec(),
            ..Default::default()
        })),
        options: Some(options),
        ..Default::default()
    }
}

fn res32() -> pb::Options {
    pb::Options {
        resolution: 32,
        ..Default::default()
    }
}

fn header_pb(with_box: bool) -> pb::FramesHeader {
    let i = small_intrinsics();
    pb::FramesHeader {
        intrinsics: Some(pb::Intrinsics {
            width: i.width as u32,
            height: i.height as u32,
            fx: i.fx,
            fy: i.fy,
            cx: i.cx,
            cy: i.cy,
        }),
        depth_scale: 1000.0,
        depth_max: 4.0,
        r#box: with_box.then(|| pb::WorldBox {
            origin: vec![-0.5; 3],
            size: vec![1.0; 3],
        }),
        empty_pixels: pb::EmptyPixels::Free as i32,
        ..Default::default()
    }
}

fn frame_pb(f: &DepthFrame, p: &Pose, png: bool) -> pb::DepthFrame {
    pb::DepthFrame {
        depth: Some(if png {
            depth_frame::Depth::DepthPng(png16(f))
        } else {
            depth_frame::Depth::DepthU16(u16_bytes(f))
        }),
        pose: p.to_row_major().to_vec(),
        color: Vec::new(),
    }
}

fn assert_invalid(r: Result<impl std::fmt::Debug, tonic::Status>, field: &str) {
    let s = r.expect_err("an error");
    assert_eq!(s.code(), tonic::Code::InvalidArgument, "{s:?}");
    assert!(
        s.message().contains(field),
        "{field} not in {:?}",
        s.message()
    );
}

fn ply_mesh(bytes: &[u8]) -> Mesh {
    shapecomplete::mesh::io::parse_ply(bytes).expect("a valid PLY")
}

// ================================================================ HTTP

#[tokio::test]
async fn health_models_metrics_and_unknown_routes() {
    let addr = shared();
    let live = get(addr, "/v2/health/live").await;
    assert_eq!(live.status, 200);
    assert_eq!(live.json()["status"], "live");
    let ready = get(addr, "/v2/health/ready").await;
    assert_eq!(ready.status, 200);
    assert_eq!(ready.json()["status"], "ready");

    let m = get(addr, "/v1/models").await;
    assert_eq!(m.status, 200);
    let j = m.json();
    let classes: Vec<&str> = j["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(classes, CLASSES);
    assert_eq!(j["resolutions"], serde_json::json!([32, 64, 128]));
    assert_eq!(j["limits"]["body_limit_bytes"], SHARED_BODY_LIMIT);
    assert_eq!(j["limits"]["max_frames"], SHARED_MAX_FRAMES);
    assert_eq!(j["limits"]["max_k"], 10);
    assert_eq!(
        j["formats"],
        serde_json::json!(["ply", "obj", "glb", "usdz"])
    );
    assert!(j["epn"].is_object() && j["classifier"].is_object());

    let nf = get(addr, "/v1/nothing").await;
    assert_eq!(nf.status, 404);
    assert!(nf.error().contains("/v1/nothing"));
    let na = get(addr, "/v1/complete").await;
    assert_eq!(na.status, 405);
    assert!(na.error().contains("GET"));

    // A completion, then its traces in /metrics.
    let ok = post_sdf(addr, "?resolution=32", sdf_file(&partial("table", 0)), &[]).await;
    assert_eq!(ok.status, 200);
    let text = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &text,
            "shapecomplete_requests_total",
            "route=\"/v1/complete\""
        ) >= 1.0,
        "{text}"
    );
    assert!(text.contains("status=\"200\""));
    for stage in ["classify", "predict", "mesh"] {
        assert!(
            metric_sum(
                &text,
                "shapecomplete_stage_duration_seconds_count",
                &format!("stage=\"{stage}\"")
            ) >= 1.0,
            "{stage}: {text}"
        );
    }
    assert!(text.contains("shapecomplete_request_duration_seconds_bucket"));
    assert!(text.contains("shapecomplete_in_flight"));
    assert!(text.contains("shapecomplete_ready 1"));
}

#[tokio::test]
async fn sdf_body_in_every_format_matches_the_library() {
    let addr = shared();
    let g = partial("chair", 1);
    let expected = local32(&g);

    let ply = post_sdf(addr, "?resolution=32", sdf_file(&g), &[]).await;
    assert_eq!(ply.status, 200, "{}", String::from_utf8_lossy(&ply.body));
    assert_eq!(ply.header("content-type"), "application/octet-stream");
    assert_eq!(ply.header("x-shapecomplete-class"), expected.class);
    assert_eq!(ply.header("x-shapecomplete-resolution"), "32");
    assert!(ply.header("server-timing").contains("predict;dur="));
    assert!(
        ply.header("content-disposition")
            .contains("completion_32.ply")
    );
    let mesh = ply_mesh(&ply.body);
    assert_eq!(mesh.vertex_count(), expected.mesh.vertex_count());
    assert_eq!(mesh.triangle_count(), expected.mesh.triangle_count());
    assert_eq!(
        ply.header("x-shapecomplete-triangles"),
        expected.mesh.triangle_count().to_string()
    );
    for (a, b) in mesh.positions.iter().zip(&expected.mesh.positions) {
        assert_eq!(a, b);
    }

    let obj = post_sdf(addr, "?format=obj&resolution=32", sdf_file(&g), &[]).await;
    assert_eq!(obj.status, 200);
    assert!(obj.header("content-type").starts_with("text/plain"));
    let m = shapecomplete::mesh::io::parse_obj(&obj.body).unwrap();
    assert_eq!(m.triangle_count(), expected.mesh.triangle_count());

    let glb = post_sdf(addr, "?format=glb&resolution=64", sdf_file(&g), &[]).await;
    assert_eq!(glb.status, 200);
    assert_eq!(glb.header("content-type"), "model/gltf-binary");
    assert_eq!(&glb.body[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes(glb.body[4..8].try_into().unwrap()), 2);
    assert_eq!(
        u32::from_le_bytes(glb.body[8..12].try_into().unwrap()) as usize,
        glb.body.len()
    );
    assert_eq!(glb.header("x-shapecomplete-resolution"), "64");
    let expected64 = local()
        .complete(
            &PartialScan::new(g.clone(), None).unwrap(),
            &CompletionOptions {
                resolution: 64,
                ..Default::default()
            },
        )
        .unwrap();
    let tris64: usize = glb.header("x-shapecomplete-triangles").parse().unwrap();
    assert_eq!(tris64, expected64.mesh.triangle_count());
    assert!(tris64 > 0);
    let usdz = post_sdf(addr, "?format=usdz&resolution=64", sdf_file(&g), &[]).await;
    assert_eq!(usdz.status, 200);
    assert_eq!(usdz.header("content-type"), "model/vnd.usdz+zip");
    assert!(
        usdz.header("content-disposition")
            .contains("completion_64.usdz")
    );
    assert_eq!(
        usdz.body,
        shapecomplete::mesh::io::usdz::encode_usdz(&expected64.mesh),
        "the library's USDZ of the same completion"
    );
}

#[tokio::test]
async fn json_answer_has_the_documented_shape() {
    let addr = shared();
    let g = partial("sofa", 2);
    let r = post_sdf(
        addr,
        "?resolution=32&include_coarse=true&include_input&include_neighbours=false&k=2",
        sdf_file(&g),
        &[("accept", "application/json")],
    )
    .await;
    assert_eq!(r.status, 200);
    assert!(r.header("content-type").starts_with("application/json"));
    let j = r.json();
    assert_eq!(j["resolution"], 32);
    assert_eq!(j["format"], "ply");
    let mesh = &j["mesh"];
    assert_eq!(mesh["format"], "ply");
    assert_eq!(mesh["content_type"], "application/octet-stream");
    let decoded = ply_mesh(&unb64(mesh["data_base64"].as_str().unwrap()));
    assert_eq!(mesh["vertices"], decoded.vertex_count());
    assert_eq!(mesh["triangles"], decoded.triangle_count());
    assert!(decoded.triangle_count() > 100);
    // The coarse mesh at 32³ is the result itself.
    assert_eq!(j["coarse_mesh"]["triangles"], mesh["triangles"]);
    assert!(j["input_mesh"]["triangles"].as_u64().unwrap() > 0);
    let probs = j["class_probabilities"].as_object().unwrap();
    assert_eq!(probs.len(), 8);
    let sum: f64 = probs.values().map(|p| p.as_f64().unwrap()).sum();
    assert!((sum - 1.0).abs() < 1e-3, "{sum}");
    let best = probs
        .iter()
        .max_by(|a, b| a.1.as_f64().partial_cmp(&b.1.as_f64()).unwrap())
        .unwrap()
        .0;
    assert_eq!(j["class"], best.as_str());
    assert!(j["neighbours"].is_array());
    let t = &j["timings_ms"];
    for k in ["classify", "predict", "mesh", "total"] {
        assert!(t[k].as_f64().unwrap() >= 0.0, "{k}: {t}");
    }
    assert!(t["fuse"].is_null());
    // The heading stage is on by default.
    assert!(
        t["heading"].as_f64().unwrap() >= 0.0 && t["heading_restore"].as_f64().unwrap() >= 0.0,
        "{t}"
    );
    // The TSDF's floor was looked for; this scan has none.
    assert!(t["floor"].as_f64().unwrap() >= 0.0, "{t}");
    assert_eq!(j["floor_removed"], false);
    assert!(j["floor"].is_null());
    let stages: f64 = ["classify", "predict", "mesh"]
        .iter()
        .map(|k| t[*k].as_f64().unwrap())
        .sum();
    assert!(t["total"].as_f64().unwrap() >= stages);
    assert_eq!(
        j["known_voxels"],
        PartialScan::new(g, None).unwrap().known_voxels()
    );
    assert_eq!(j["frames"], 0);
}

#[tokio::test]
async fn json_tsdf_with_a_box_answers_in_world_units() {
    let addr = shared();
    let g = partial("car", 3);
    let body = serde_json::json!({
        "tsdf": {"dims": [32, 32, 32], "data_base64": b64(&le_bytes(&g)),
                 "box": {"origin": [10.0, 20.0, 30.0], "size": [2.0, 2.0, 2.0]}},
        "options": {"resolution": 32, "format": "ply"},
    });
    let r = post_json(addr, &body).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let mesh = ply_mesh(&unb64(r.json()["mesh"]["data_base64"].as_str().unwrap()));
    let (lo, hi) = mesh.bounds().unwrap();
    for a in 0..3 {
        let o = [10.0, 20.0, 30.0][a];
        assert!(
            lo[a] >= o - 1e-3 && hi[a] <= o + 2.0 + 1e-3,
            "{lo:?} {hi:?}"
        );
        // The object fills most of the box.
        assert!(hi[a] - lo[a] > 0.3, "{lo:?} {hi:?}");
    }
}

#[tokio::test]
async fn a_tsdf_floor_is_removed_and_reported_unless_kept() {
    let addr = shared();
    let mesh =
        shapecomplete::shapes::generate("chair", model_seed(5, SeedRange::Train, 4)).unwrap();
    let bottom = mesh.bounds().unwrap().0[1];
    let opts = ScanOptions {
        views: 3,
        floor: true,
        ..Default::default()
    };
    let g = shapecomplete::scan::virtual_scan(&mesh, &opts).unwrap().sdf;
    let body = |floor: Option<&str>| {
        let mut b = serde_json::json!({
            "tsdf": {"dims": [32, 32, 32], "data_base64": b64(&le_bytes(&g)),
                     "box": {"origin": [0.0, 0.0, 0.0], "size": [2.0, 2.0, 2.0]}},
            "options": {"resolution": 32},
        });
        if let Some(f) = floor {
            b["tsdf"]["floor"] = f.into();
        }
        b
    };
    // The mesh's horizontal extent (world units).
    let extent = |j: &serde_json::Value| {
        let m = ply_mesh(&unb64(j["mesh"]["data_base64"].as_str().unwrap()));
        let (lo, hi) = m.bounds().unwrap();
        (hi[0] - lo[0]) * (hi[2] - lo[2])
    };
    let r = post_json(addr, &body(None)).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let a = r.json();
    assert_eq!(a["floor_removed"], true, "{a}");
    let fl = &a["floor"];
    // The box is 2 units for 32 voxels: the plane at the chair's bottom, in world units.
    let h = fl["height"].as_f64().unwrap();
    assert!(
        (h - bottom as f64 / 16.0).abs() < 0.04,
        "{fl} vs bottom {bottom}"
    );
    assert_eq!(fl["plane"][1], 1.0);
    assert_eq!(fl["plane"][3].as_f64().unwrap(), -h);
    assert!(fl["changed_voxels"].as_u64().unwrap() > 500, "{fl}");
    assert_eq!(fl["removed_points"], 0);
    assert!(a["timings_ms"]["floor"].as_f64().unwrap() >= 0.0);
    let r = post_json(addr, &body(Some("keep"))).await;
    assert_eq!(r.status, 200);
    let k = r.json();
    assert_eq!(k["floor_removed"], false);
    assert!(k["floor"].is_null() && k["timings_ms"]["floor"].is_null());
    // Kept, the floor's slab spreads the answer over the box; removed, it is the chair's.
    assert!(
        extent(&k) > 1.5 * extent(&a),
        "{} vs {}",
        extent(&k),
        extent(&a)
    );
    // A .sdf body takes the policy from the query; a bad one names the field.
    let r = post_sdf(
        addr,
        "?resolution=32&floor=keep",
        sdf_file(&g),
        &[("accept", "application/json")],
    )
    .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["floor_removed"], false);
    let r = post_sdf(
        addr,
        "?resolution=32",
        sdf_file(&g),
        &[("accept", "application/json")],
    )
    .await;
    assert_eq!(r.json()["floor_removed"], true);
    let r = post_sdf(addr, "?floor=sometimes", sdf_file(&g), &[]).await;
    assert_eq!(r.status, 422);
    assert!(String::from_utf8_lossy(&r.body).contains("floor: must be"));
    let r = post_json(addr, &body(Some("sometimes"))).await;
    assert_eq!(r.status, 422);
    assert!(String::from_utf8_lossy(&r.body).contains("tsdf.floor: must be"));
}

#[tokio::test]
async fn json_depth_frames_are_fused_like_the_library() {
    let addr = shared();
    let frames = render_frames("chair", 3);
    // The chair alone (a segmented object): the default, auto, carves the empty pixels
    // as free and says so; explicit values are applied as given.
    for (empty, free) in [
        ("", true),
        ("auto", true),
        ("unknown", false),
        ("free", true),
    ] {
        let r = post_json(addr, &frames_json(&frames, true, empty)).await;
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        let j = r.json();
        assert_eq!(j["frames"], 3);
        assert_eq!(
            j["known_voxels"],
            local_known(&frames, free),
            "empty {empty:?}"
        );
        let d = &j["empty_pixels"];
        let asked = if empty.is_empty() { "auto" } else { empty };
        assert_eq!(d["requested"], asked, "{d}");
        assert_eq!(d["applied"], if free { "free" } else { "unknown" }, "{d}");
        assert_eq!(d["background_share"].as_f64(), Some(0.0), "{d}");
        assert_eq!(d["floor"], false, "{d}");
        assert!(j["timings_ms"]["fuse"].as_f64().unwrap() > 0.0);
        let mesh = ply_mesh(&unb64(j["mesh"]["data_base64"].as_str().unwrap()));
        let (lo, hi) = mesh.bounds().unwrap();
        for a in 0..3 {
            assert!(lo[a] >= -0.5 - 1e-3 && hi[a] <= 0.5 + 1e-3, "{lo:?} {hi:?}");
        }
        assert!(j["input_mesh"]["triangles"].as_u64().unwrap() > 20);
    }
    // Without a box the server estimates one from the points: the mesh still comes back
    // in world units, around the object.
    let r = post_json(addr, &frames_json(&frames, false, "free")).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let mesh = ply_mesh(&unb64(r.json()["mesh"]["data_base64"].as_str().unwrap()));
    let (lo, hi) = mesh.bounds().unwrap();
    for a in 0..3 {
        assert!(
            lo[a] > -0.8 && hi[a] < 0.8 && hi[a] > lo[a],
            "{lo:?} {hi:?}"
        );
    }
}

#[tokio::test]
async fn bad_http_input_gets_the_right_status_and_names_the_field() {
    let addr = shared();
    let g = partial("lamp", 4);
    let good = sdf_file(&g);
    let frames = render_frames("table", 1);
    let (f0, p0) = &frames[0];

    // 415: content type.
    let r = request(
        addr,
        "POST",
        "/v1/complete",
        &[("content-type", "text/plain")],
        good.clone(),
    )
    .await;
    assert_eq!(r.status, 415);
    assert!(r.error().contains("content-type"));
    let r = request(addr, "POST", "/v1/complete", &[], good.clone()).await;
    assert_eq!(r.status, 415);

    // 400: malformed.
    let r = post_sdf(addr, "", good[..good.len() - 10].to_vec(), &[]).await;
    assert_eq!(r.status, 400);
    assert!(r.error().contains("truncated"), "{}", r.error());
    let r = post_sdf(addr, "", b"garbage".to_vec(), &[]).await;
    assert_eq!(r.status, 400);
    let r = request(
        addr,
        "POST",
        "/v1/complete",
        &[("content-type", "application/json")],
        b"{\"tsdf\":".to_vec(),
    )
    .await;
    assert_eq!(r.status, 400);
    assert!(
        r.error().starts_with("body: not valid JSON"),
        "{}",
        r.error()
    );
    let bad64 = serde_json::json!({"tsdf": {"dims": [32, 32, 32], "data_base64": "@@@"}});
    let r = post_json(addr, &bad64).await;
    assert_eq!(r.status, 400);
    assert!(r.error().starts_with("tsdf.data_base64:"), "{}", r.error());
    let mut badpng = frames_json(&frames, true, "");
    badpng["frames"]["frames"][0]["depth_png_base64"] = b64(b"\x89PNG\r\n\x1a\nnot really").into();
    let r = post_json(addr, &badpng).await;
    assert_eq!(r.status, 400);
    assert!(
        r.error()
            .starts_with("frames.frames[0].depth_png_base64: not a valid PNG"),
        "{}",
        r.error()
    );

    // 422: well-formed but invalid.
    let r = post_sdf(addr, "", sdf_file(&Grid::cube(16, 1.0)), &[]).await;
    assert_eq!(r.status, 422);
    assert!(r.error().starts_with("body.dims:"), "{}", r.error());
    let mut nan = g.clone();
    *nan.get_mut(3, 4, 5) = f32::NAN;
    let body =
        serde_json::json!({"tsdf": {"dims": [32, 32, 32], "data_base64": b64(&le_bytes(&nan))}});
    let r = post_json(addr, &body).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error().starts_with("tsdf.data: voxel (3, 4, 5) is NaN"),
        "{}",
        r.error()
    );
    let mut inf = g.clone();
    inf.data_mut()[0] = f32::INFINITY;
    let r = post_sdf(addr, "", sdf_file(&inf), &[]).await;
    assert_eq!(r.status, 422);
    assert!(r.error().contains("inf"), "{}", r.error());
    let body = serde_json::json!({"tsdf": {"dims": [32, 32], "data_base64": b64(&le_bytes(&g))}});
    assert_eq!(post_json(addr, &body).await.status, 422);

    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit)> = vec![
        (
            "frames.frames[0].pose",
            Box::new(|v| v["frames"]["frames"][0]["pose"][0] = 2.0.into()),
        ),
        (
            "frames.frames[0].pose",
            Box::new(|v| v["frames"]["frames"][0]["pose"] = serde_json::json!([1, 0, 0])),
        ),
        (
            "frames.intrinsics.fx",
            Box::new(|v| v["frames"]["intrinsics"]["fx"] = 0.0.into()),
        ),
        (
            "frames.intrinsics.fy",
            Box::new(|v| v["frames"]["intrinsics"]["fy"] = (-5.0).into()),
        ),
        (
            "frames.intrinsics.width",
            Box::new(|v| v["frames"]["intrinsics"]["width"] = 0.into()),
        ),
        (
            "frames.box.size",
            Box::new(|v| v["frames"]["box"]["size"] = serde_json::json!([1.0, 0.0, 1.0])),
        ),
        (
            "frames.depth_scale",
            Box::new(|v| v["frames"]["depth_scale"] = (-1.0).into()),
        ),
        (
            "frames.empty_pixels",
            Box::new(|v| v["frames"]["empty_pixels"] = "sometimes".into()),
        ),
        (
            "frames.camera_convention",
            Box::new(|v| v["frames"]["camera_convention"] = "directx".into()),
        ),
        (
            "frames.up",
            Box::new(|v| v["frames"]["up"] = serde_json::json!([0.3, 1.0, 0.0])),
        ),
        (
            "frames.up",
            Box::new(|v| v["frames"]["up"] = serde_json::json!([0.0, 0.0, 0.0])),
        ),
        (
            "frames.up",
            Box::new(|v| v["frames"]["up"] = serde_json::json!([0.0, 1.0])),
        ),
        (
            "frames.floor",
            Box::new(|v| v["frames"]["floor"] = "sometimes".into()),
        ),
        (
            "frames.frames[0].depth_f32_base64",
            Box::new(|v| {
                let bytes: Vec<u8> = std::iter::repeat_n(-1.0f32, 160 * 120)
                    .flat_map(|z| z.to_le_bytes())
                    .collect();
                v["frames"]["frames"][0] = serde_json::json!({"depth_f32_base64": b64(&bytes), "pose": v["frames"]["frames"][0]["pose"].clone()});
            }),
        ),
        (
            "frames.frames[0].depth_f32_base64: 8 bytes",
            Box::new(|v| {
                v["frames"]["frames"][0] = serde_json::json!({"depth_f32_base64": b64(&[0u8; 8]), "pose": v["frames"]["frames"][0]["pose"].clone()});
            }),
        ),
        (
            "frames.frames[0]: give exactly one",
            Box::new(|v| v["frames"]["frames"][0]["depth_f32_base64"] = "AAAA".into()),
        ),
        (
            "options.resolution",
            Box::new(|v| v["options"]["resolution"] = 48.into()),
        ),
        ("options.k", Box::new(|v| v["options"]["k"] = 0.into())),
        (
            "options.format",
            Box::new(|v| v["options"]["format"] = "stl".into()),
        ),
        (
            "options",
            Box::new(|v| v["options"]["colour"] = "red".into()),
        ),
    ];
    for (field, edit) in cases {
        let mut v = frames_json(&frames, true, "");
        edit(&mut v);
        let r = post_json(addr, &v).await;
        assert_eq!(
            r.status,
            422,
            "{field}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert!(r.error().starts_with(field), "{field}: {}", r.error());
    }
    // A frame of the wrong size (raw and PNG).
    let mut v = frames_json(&frames, true, "");
    v["frames"]["frames"][0] = serde_json::json!({"depth_u16_base64": b64(&u16_bytes(f0)[..1000]), "pose": p0.to_row_major()});
    let r = post_json(addr, &v).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error()
            .starts_with("frames.frames[0].depth_u16_base64: 1000 bytes"),
        "{}",
        r.error()
    );
    let small = DepthFrame::new(80, 60, vec![1000; 4800], 1000.0, 4.0).unwrap();
    v["frames"]["frames"][0] =
        serde_json::json!({"depth_png_base64": b64(&png16(&small)), "pose": p0.to_row_major()});
    let r = post_json(addr, &v).await;
    assert_eq!(r.status, 422);
    assert!(r.error().contains("80×60"), "{}", r.error());
    // Too many frames.
    let many: Vec<(DepthFrame, Pose)> = (0..SHARED_MAX_FRAMES + 1)
        .map(|_| (f0.clone(), *p0))
        .collect();
    let r = post_json(addr, &frames_json(&many, true, "")).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error().starts_with("frames.frames: 9 frames"),
        "{}",
        r.error()
    );
    // Query options.
    for (q, field) in [
        ("?resolution=48", "resolution:"),
        ("?k=11", "k:"),
        ("?format=stl", "format:"),
        ("?include_coarse=maybe", "include_coarse:"),
        ("?colour=red", "unknown query parameter"),
    ] {
        let r = post_sdf(addr, q, good.clone(), &[]).await;
        assert_eq!(r.status, 422, "{q}");
        assert!(r.error().contains(field), "{q}: {}", r.error());
    }
    // With a JSON body the query fills in what its options leave out; a value given in
    // both places must agree.
    let json_with = |query: &'static str, options: serde_json::Value| {
        let mut body = frames_json(&frames, true, "");
        body["options"] = options;
        async move {
            request(
                addr,
                "POST",
                &format!("/v1/complete{query}"),
                &[("content-type", "application/json")],
                serde_json::to_vec(&body).unwrap(),
            )
            .await
        }
    };
    let r = json_with("?resolution=32&format=usdz", serde_json::json!({})).await;
    assert_eq!(r.status, 200, "{}", r.error());
    assert_eq!(r.header("x-shapecomplete-resolution"), "32");
    assert_eq!(r.header("content-type"), "model/vnd.usdz+zip");
    let r = json_with("?resolution=64", serde_json::json!({"resolution": 32})).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error()
            .starts_with("options.resolution: 32 here but 64 in the query"),
        "{}",
        r.error()
    );
    let r = json_with("?k=0", serde_json::json!({})).await;
    assert_eq!(r.status, 422);
    assert!(r.error().starts_with("k: "), "{}", r.error());
}

/// Writes a raw HTTP/1.1 request and reads the whole answer (the server closes).
async fn raw_http(addr: SocketAddr, head: &str, body: &[u8]) -> String {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(head.as_bytes()).await.unwrap();
    s.write_all(body).await.unwrap();
    let mut out = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(60), s.read_to_end(&mut out)).await;
    String::from_utf8_lossy(&out).into_owned()
}

#[tokio::test]
async fn bodies_over_the_limit_get_413() {
    let addr = shared();
    // Declared too large: refused before reading.
    let head = format!(
        "POST /v1/complete HTTP/1.1\r\nhost: x\r\ncontent-type: application/octet-stream\r\n\
         content-length: {}\r\nconnection: close\r\n\r\n",
        SHARED_BODY_LIMIT + 1
    );
    let a = raw_http(addr, &head, b"").await;
    assert!(a.starts_with("HTTP/1.1 413"), "{a}");
    assert!(a.contains("larger than the limit"), "{a}");
    // Chunked, no length: cut off once the limit is passed.
    let chunk = vec![0u8; 1 << 20];
    let mut body = Vec::new();
    for _ in 0..(SHARED_BODY_LIMIT >> 20) + 1 {
        body.extend_from_slice(format!("{:x}\r\n", chunk.len()).as_bytes());
        body.extend_from_slice(&chunk);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(b"0\r\n\r\n");
    let head = "POST /v1/complete HTTP/1.1\r\nhost: x\r\ncontent-type: application/octet-stream\r\n\
                transfer-encoding: chunked\r\nconnection: close\r\n\r\n";
    let a = raw_http(addr, head, &body).await;
    assert!(a.starts_with("HTTP/1.1 413"), "{}", &a[..a.len().min(300)]);
}

#[tokio::test]
async fn a_panic_is_a_500_and_the_server_keeps_serving() {
    let addr = shared();
    let g = sdf_file(&partial("boat", 5));
    let r = post_sdf(
        addr,
        "?resolution=32",
        g.clone(),
        &[("x-shapecomplete-test-panic", "1")],
    )
    .await;
    assert_eq!(r.status, 500);
    assert!(r.error().contains("panicked"), "{}", r.error());
    let r = post_sdf(addr, "?resolution=32", g, &[]).await;
    assert_eq!(r.status, 200);

    let mut c = grpc(addr);
    let mut req = tonic::Request::new(tsdf_request(&partial("boat", 5), res32()));
    req.metadata_mut()
        .insert("x-shapecomplete-test-panic", "1".parse().unwrap());
    let s = c.complete(req).await.unwrap_err();
    assert_eq!(s.code(), tonic::Code::Internal, "{s:?}");
    assert!(
        c.complete(tsdf_request(&partial("boat", 5), res32()))
            .await
            .is_ok()
    );
}

// ================================================================ gRPC

#[tokio::test]
async fn grpc_complete_tsdf_sdf_file_and_info() {
    let addr = shared();
    let mut c = grpc(addr);
    let g = partial("cabinet", 6);
    let expected = local()
        .complete(
            &PartialScan::new(g.clone(), None).unwrap(),
            &CompletionOptions {
                resolution: 32,
                include_coarse: true,
                ..Default::default()
            },
        )
        .unwrap();
    let r = c
        .complete(tsdf_request(
            &g,
            pb::Options {
                resolution: 32,
                include_coarse: true,
                ..Default::default()
            },
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.resolution, 32);
    assert_eq!(r.class_name, expected.class);
    assert_eq!(r.class_probabilities.len(), 8);
    let mesh = r.mesh.unwrap();
    assert_eq!(mesh.format, pb::MeshFormat::Ply as i32);
    assert_eq!(mesh.triangles as usize, expected.mesh.triangle_count());
    assert_eq!(ply_mesh(&mesh.data).vertex_count(), mesh.vertices as usize);
    assert!(r.coarse_mesh.is_some() && r.input_mesh.is_none());
    let stages: Vec<&str> = r.timings.iter().map(|t| t.stage.as_str()).collect();
    // A TSDF's floor is looked for first (this scan has none), then the heading stage
    // (on by default).
    assert_eq!(stages[..2], ["floor", "heading"]);
    assert!(stages.contains(&"predict") && stages.contains(&"mesh"));
    assert_eq!(r.frames, 0);
    assert!(!r.floor_removed && r.floor.is_none());

    // The same scan as little-endian bytes and as a .sdf file, in GLB.
    let as_bytes = pb::CompleteRequest {
        scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
            dims: vec![32, 32, 32],
            data: le_bytes(&g),
            ..Default::default()
        })),
        options: Some(res32()),
        ..Default::default()
    };
    let b = c.complete(as_bytes).await.unwrap().into_inner();
    assert_eq!(b.mesh.unwrap().triangles, mesh.triangles);
    let file = pb::CompleteRequest {
        scan: Some(complete_request::Scan::SdfFile(sdf_file(&g))),
        options: Some(pb::Options {
            resolution: 32,
            format: pb::MeshFormat::Glb as i32,
            ..Default::default()
        }),
        ..Default::default()
    };
    let f = c.complete(file).await.unwrap().into_inner().mesh.unwrap();
    assert_eq!(f.content_type, "model/gltf-binary");
    assert_eq!(&f.data[..4], b"glTF");
    assert_eq!(f.triangles, mesh.triangles);

    let info = c
        .get_info(pb::GetInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.classes, CLASSES);
    assert_eq!(info.resolutions, vec![32, 64, 128]);
    assert_eq!(info.max_message_bytes as usize, SHARED_BODY_LIMIT);
    assert_eq!(info.max_frames as usize, SHARED_MAX_FRAMES);
}

#[tokio::test]
async fn grpc_messages_above_tonics_default_limit_are_accepted() {
    // Two 1280×960 raw frames are 4.9 MB: over tonic's 4 MiB default, under the 6 MiB
    // configured here. Empty frames observe nothing; the completion still runs.
    let addr = shared();
    let mut c = grpc(addr);
    let mut header = header_pb(true);
    header.intrinsics = Some(pb::Intrinsics {
        width: 1280,
        height: 960,
        fx: 1000.0,
        fy: 1000.0,
        cx: 639.5,
        cy: 479.5,
    });
    let empty = pb::DepthFrame {
        depth: Some(depth_frame::Depth::DepthU16(vec![0; 1280 * 960 * 2])),
        pose: Pose::look_at([0.0, 0.0, 2.0], [0.0; 3], [0.0, 1.0, 0.0])
            .unwrap()
            .to_row_major()
            .to_vec(),
        color: Vec::new(),
    };
    let req = pb::CompleteRequest {
        scan: Some(complete_request::Scan::Frames(pb::Frames {
            header: Some(header),
            frames: vec![empty.clone(), empty],
        })),
        options: Some(res32()),
        ..Default::default()
    };
    let r = c.complete(req).await.unwrap().into_inner();
    assert_eq!(r.frames, 2);
    // Over the configured limit: refused before any handler runs, as RESOURCE_EXHAUSTED
    // (tonic's own OUT_OF_RANGE is mapped; see grpc::oversized_is_resource_exhausted).
    let big = pb::CompleteRequest {
        scan: Some(complete_request::Scan::SdfFile(vec![
            0;
            SHARED_BODY_LIMIT + 10
        ])),
        options: None,
        ..Default::default()
    };
    let s = c.complete(big).await.unwrap_err();
    assert_eq!(s.code(), tonic::Code::ResourceExhausted, "{s:?}");
    assert!(s.message().contains("too large"), "{s:?}");
}

#[tokio::test]
async fn grpc_streams_frames_and_progress() {
    let addr = shared();
    let mut c = grpc(addr);
    let frames = render_frames("chair", 3);
    let mut msgs = vec![pb::FramesMessage {
        message: Some(frames_message::Message::Start(pb::FramesStart {
            header: Some(header_pb(true)),
            options: Some(pb::Options {
                resolution: 32,
                include_input: true,
                ..Default::default()
            }),
        })),
    }];
    for (i, (f, p)) in frames.iter().enumerate() {
        msgs.push(pb::FramesMessage {
            message: Some(frames_message::Message::Frame(frame_pb(f, p, i == 1))),
        });
    }
    let r = c
        .complete_frames(tokio_stream::iter(msgs.clone()))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.frames, 3);
    assert_eq!(r.known_voxels as usize, local_known(&frames, true));
    assert_eq!(r.timings[0].stage, "fuse");
    let d = r.empty_pixels.unwrap();
    assert_eq!(
        (d.requested, d.applied),
        (pb::EmptyPixels::Free as i32, d.requested)
    );
    // The stream with the default (UNSPECIFIED = AUTO), UNKNOWN and AUTO: the chair
    // alone is decided free at the end of the stream, as the unary call decides it.
    for (mode, free) in [
        (pb::EmptyPixels::Unspecified, true),
        (pb::EmptyPixels::Unknown, false),
        (pb::EmptyPixels::Auto, true),
    ] {
        let mut m = msgs.clone();
        if let Some(frames_message::Message::Start(s)) = &mut m[0].message {
            s.header.as_mut().unwrap().empty_pixels = mode as i32;
        }
        let r = c
            .complete_frames(tokio_stream::iter(m))
            .await
            .unwrap()
            .into_inner();
        assert_eq!(
            r.known_voxels as usize,
            local_known(&frames, free),
            "{mode:?}"
        );
        let d = r.empty_pixels.unwrap();
        let applied = if free {
            pb::EmptyPixels::Free
        } else {
            pb::EmptyPixels::Unknown
        };
        assert_eq!(d.applied, applied as i32, "{mode:?}");
        assert!(!d.floor && d.background_share == 0.0, "{d:?}");
    }
    let m = ply_mesh(&r.mesh.unwrap().data);
    let (lo, hi) = m.bounds().unwrap();
    for a in 0..3 {
        assert!(lo[a] >= -0.5 - 1e-3 && hi[a] <= 0.5 + 1e-3);
    }
    assert!(r.input_mesh.unwrap().triangles > 20);

    // Stream errors.
    let no_start = msgs[1..].to_vec();
    assert_invalid(
        c.complete_frames(tokio_stream::iter(no_start)).await,
        "first message must be start",
    );
    let mut no_box = msgs.clone();
    if let Some(frames_message::Message::Start(s)) = &mut no_box[0].message {
        s.header.as_mut().unwrap().r#box = None;
    }
    assert_invalid(
        c.complete_frames(tokio_stream::iter(no_box)).await,
        "start.header.box",
    );
    let mut too_many = vec![msgs[0].clone()];
    for _ in 0..SHARED_MAX_FRAMES + 1 {
        too_many.push(msgs[1].clone());
    }
    assert_invalid(
        c.complete_frames(tokio_stream::iter(too_many)).await,
        "frame[8]",
    );
    // A streamed message over the size limit: RESOURCE_EXHAUSTED, like a unary one.
    let mut oversized = msgs[..2].to_vec();
    oversized.push(pb::FramesMessage {
        message: Some(frames_message::Message::Frame(pb::DepthFrame {
            depth: Some(depth_frame::Depth::DepthU16(vec![
                0;
                SHARED_BODY_LIMIT + 10
            ])),
            pose: frames[0].1.to_row_major().to_vec(),
            color: Vec::new(),
        })),
    });
    let s = c
        .complete_frames(tokio_stream::iter(oversized))
        .await
        .unwrap_err();
    assert_eq!(s.code(), tonic::Code::ResourceExhausted, "{s:?}");
    assert!(
        s.message().contains("message 2") && s.message().contains("too large"),
        "{s:?}"
    );
    let mut bad_pose = msgs.clone();
    if let Some(frames_message::Message::Frame(f)) = &mut bad_pose[2].message {
        f.pose[5] = 3.0;
    }
    assert_invalid(
        c.complete_frames(tokio_stream::iter(bad_pose)).await,
        "frame[1].pose",
    );
    let mut twice = msgs.clone();
    twice.push(msgs[0].clone());
    assert_invalid(
        c.complete_frames(tokio_stream::iter(twice)).await,
        "start may only be the first",
    );
    assert_invalid(
        c.complete_frames(tokio_stream::iter(Vec::new())).await,
        "ended before",
    );

    // Progress: fused, then the stages in order, then the result.
    let req = pb::CompleteRequest {
        scan: Some(complete_request::Scan::Frames(pb::Frames {
            header: Some(header_pb(true)),
            frames: frames.iter().map(|(f, p)| frame_pb(f, p, true)).collect(),
        })),
        options: Some(pb::Options {
            resolution: 64,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut s = c.complete_with_progress(req).await.unwrap().into_inner();
    let mut events = Vec::new();
    while let Some(e) = s.message().await.unwrap() {
        events.push(e.event.unwrap());
    }
    match &events[0] {
        progress::Event::Fused(f) => {
            assert_eq!(f.frames, 3);
            assert_eq!(f.known_voxels as usize, local_known(&frames, true));
        }
        e => panic!("first event {e:?}"),
    }
    let stages: Vec<&str> = events
        .iter()
        .filter_map(|e| match e {
            progress::Event::Stage(s) => Some(s.stage.as_str()),
            _ => None,
        })
        .collect();
    // The heading stage first (on by default).
    assert_eq!(stages.first(), Some(&"heading"));
    // The mesh, then its GPU ordering (and simplification when asked for).
    assert_eq!(
        stages[stages.len().saturating_sub(2)..],
        ["mesh", "optimize"]
    );
    match events.last().unwrap() {
        progress::Event::Result(r) => {
            assert_eq!(r.resolution, 64);
            assert!(r.mesh.as_ref().unwrap().triangles > 100);
        }
        e => panic!("last event {e:?}"),
    }
    // An invalid request ends the progress stream with INVALID_ARGUMENT.
    let mut s = c
        .complete_with_progress(tsdf_request(
            &Grid::cube(32, 1.0),
            pb::Options {
                resolution: 33,
                ..Default::default()
            },
        ))
        .await
        .unwrap()
        .into_inner();
    assert_invalid(s.message().await, "options.resolution");
}

#[tokio::test]
async fn bad_grpc_input_is_invalid_argument_naming_the_field() {
    let addr = shared();
    let mut c = grpc(addr);
    let g = partial("airplane", 7);
    let mut nan = g.clone();
    nan.data_mut()[40] = f32::NAN;
    assert_invalid(
        c.complete(tsdf_request(&nan, res32())).await,
        "tsdf.data: voxel (8, 1, 0)",
    );
    let wrong_dims = pb::CompleteRequest {
        scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
            dims: vec![16, 16, 16],
            values: vec![1.0; 4096],
            ..Default::default()
        })),
        options: None,
        ..Default::default()
    };
    assert_invalid(c.complete(wrong_dims).await, "tsdf.dims");
    let short = pb::CompleteRequest {
        scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
            dims: vec![32, 32, 32],
            data: vec![0; 100],
            ..Default::default()
        })),
        options: None,
        ..Default::default()
    };
    assert_invalid(c.complete(short).await, "tsdf.data: 100 bytes");
    assert_invalid(
        c.complete(pb::CompleteRequest {
            scan: Some(complete_request::Scan::SdfFile(b"short".to_vec())),
            options: None,
            ..Default::default()
        })
        .await,
        "sdf_file",
    );
    assert_invalid(c.complete(pb::CompleteRequest::default()).await, "scan");
    assert_invalid(
        c.complete(tsdf_request(
            &g,
            pb::Options {
                k: 20,
                ..Default::default()
            },
        ))
        .await,
        "options.k",
    );

    let frames = render_frames("table", 1);
    let (f, p) = &frames[0];
    let frames_req = |header: pb::FramesHeader, frame: pb::DepthFrame| pb::CompleteRequest {
        scan: Some(complete_request::Scan::Frames(pb::Frames {
            header: Some(header),
            frames: vec![frame],
        })),
        options: Some(res32()),
        ..Default::default()
    };
    let mut h = header_pb(true);
    h.intrinsics.as_mut().unwrap().fx = 0.0;
    assert_invalid(
        c.complete(frames_req(h, frame_pb(f, p, true))).await,
        "frames.header.intrinsics.fx",
    );
    let mut h = header_pb(true);
    h.r#box.as_mut().unwrap().size = vec![0.0, 1.0, 1.0];
    assert_invalid(
        c.complete(frames_req(h, frame_pb(f, p, true))).await,
        "frames.header.box.size",
    );
    let mut fr = frame_pb(f, p, false);
    fr.pose[0] = 0.5;
    assert_invalid(
        c.complete(frames_req(header_pb(true), fr)).await,
        "frames.frames[0].pose",
    );
    let mut fr = frame_pb(f, p, false);
    fr.depth = Some(depth_frame::Depth::DepthU16(vec![0; 10]));
    assert_invalid(
        c.complete(frames_req(header_pb(true), fr)).await,
        "frames.frames[0].depth_u16: 10 bytes",
    );
    let mut fr = frame_pb(f, p, false);
    fr.depth = Some(depth_frame::Depth::DepthPng(b"not a png".to_vec()));
    assert_invalid(
        c.complete(frames_req(header_pb(true), fr)).await,
        "frames.frames[0].depth_png",
    );
    let mut fr = frame_pb(f, p, false);
    fr.depth = None;
    assert_invalid(
        c.complete(frames_req(header_pb(true), fr)).await,
        "frames.frames[0]",
    );
}

#[tokio::test]
async fn grpc_client_deadline_is_deadline_exceeded() {
    let addr = shared();
    let mut c = grpc(addr);
    let mut req = tonic::Request::new(tsdf_request(&partial("chair", 8), res32()));
    req.set_timeout(Duration::from_millis(150));
    req.metadata_mut()
        .insert("x-shapecomplete-test-delay-ms", "600".parse().unwrap());
    let t0 = Instant::now();
    let s = c.complete(req).await.unwrap_err();
    assert_eq!(s.code(), tonic::Code::DeadlineExceeded, "{s:?}");
    assert!(
        t0.elapsed() < Duration::from_millis(550),
        "{:?}",
        t0.elapsed()
    );
}

#[tokio::test]
async fn grpc_health_and_reflection() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::health_client::HealthClient;
    let addr = shared();
    let mut h = HealthClient::with_origin(h2(), origin(addr));
    for service in ["", "shapecomplete.v1.ShapeCompletion"] {
        let r = h
            .check(tonic_health::pb::HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status, ServingStatus::Serving as i32, "{service:?}");
    }

    {
        let names = reflected_services(addr).await;
        assert!(
            names.contains(&"shapecomplete.v1.ShapeCompletion".to_string()),
            "{names:?}"
        );
        assert!(
            names.contains(&"grpc.health.v1.Health".to_string()),
            "{names:?}"
        );
        // The schema of a message type is served too.
        use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
        let resp = reflect(
            addr,
            MessageRequest::FileContainingSymbol("shapecomplete.v1.CompleteRequest".into()),
        )
        .await;
        assert!(matches!(
            resp,
            Some(MessageResponse::FileDescriptorResponse(ref f)) if !f.file_descriptor_proto.is_empty()
        ));
    }
    {
        use tonic_reflection::pb::v1alpha::ServerReflectionRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1alpha::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_response::MessageResponse;
        let mut r = ServerReflectionClient::with_origin(h2(), origin(addr));
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        };
        let mut s = r
            .server_reflection_info(tokio_stream::iter(vec![req]))
            .await
            .unwrap()
            .into_inner();
        let resp = s.message().await.unwrap().unwrap();
        let Some(MessageResponse::ListServicesResponse(list)) = resp.message_response else {
            panic!("{resp:?}")
        };
        assert!(
            list.service
                .iter()
                .any(|s| s.name == "shapecomplete.v1.ShapeCompletion")
        );
    }
    // An unknown gRPC service is UNIMPLEMENTED (trailers-only), not an HTTP 404.
    let req = hyper::Request::builder()
        .method("POST")
        .uri(format!("http://{addr}/no.such.Service/Call"))
        .header("content-type", "application/grpc")
        .header("te", "trailers")
        .body(tonic::body::Body::empty())
        .unwrap();
    let resp = h2().request(req).await.unwrap();
    assert_eq!(resp.status().as_u16(), 200);
    assert_eq!(resp.headers().get("grpc-status").unwrap(), "12");
}

// ================================================================ limits, readiness, drain

async fn own_server(edit: impl FnOnce(&mut Config)) -> Handle {
    let mut c = test_config();
    edit(&mut c);
    server::spawn(c).await.expect("server starts")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_heading_canonical_skips_the_heading_stage() {
    let h = own_server(|c| c.heading = shapecomplete::heading::HeadingMode::Canonical).await;
    h.wait_ready().await.unwrap();
    let r = post_sdf(
        h.addr(),
        "?resolution=32",
        sdf_file(&partial("chair", 3)),
        &[("accept", "application/json")],
    )
    .await;
    assert_eq!(r.status, 200);
    let t = &r.json()["timings_ms"];
    for k in ["classify", "predict"] {
        assert!(t[k].as_f64().unwrap() >= 0.0, "{k}: {t}");
    }
    assert!(
        t["heading"].is_null() && t["heading_restore"].is_null(),
        "{t}"
    );
    h.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_the_limit_is_refused_at_once_and_timeouts_are_504() {
    let h = own_server(|c| {
        c.max_concurrent = 1;
        c.queue = 1;
        c.timeout = Duration::from_secs(2);
    })
    .await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let body = sdf_file(&partial("table", 9));
    const SLOW: &[(&str, &str)] = &[("x-shapecomplete-test-delay-ms", "1200")];
    // A runs, B waits, C is refused at once (HTTP and gRPC).
    let a = tokio::spawn(post_sdf(addr, "?resolution=32", body.clone(), SLOW));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let b = tokio::spawn(post_sdf(addr, "?resolution=32", body.clone(), &[]));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let c = post_sdf(addr, "?resolution=32", body.clone(), &[]).await;
    assert_eq!(c.status, 503, "{}", String::from_utf8_lossy(&c.body));
    assert_eq!(c.header("retry-after"), "1");
    assert!(c.error().starts_with("overloaded"), "{}", c.error());
    assert!(c.elapsed < Duration::from_millis(400), "{:?}", c.elapsed);
    let s = grpc(addr)
        .complete(tsdf_request(&partial("table", 9), res32()))
        .await
        .unwrap_err();
    assert_eq!(s.code(), tonic::Code::ResourceExhausted, "{s:?}");
    let metrics = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &metrics,
            "shapecomplete_rejected_total",
            "reason=\"overloaded\""
        ) >= 2.0
    );
    assert!(metrics.contains("shapecomplete_in_flight 1"), "{metrics}");
    assert!(metrics.contains("shapecomplete_queued 1"), "{metrics}");
    let (a, b) = (a.await.unwrap(), b.await.unwrap());
    assert_eq!((a.status, b.status), (200, 200));
    // B waited for A.
    assert!(b.elapsed > Duration::from_millis(500), "{:?}", b.elapsed);

    // Over the time limit: 504, and the server goes on serving.
    let t = post_sdf(
        addr,
        "?resolution=32",
        body.clone(),
        &[("x-shapecomplete-test-delay-ms", "3000")],
    )
    .await;
    assert_eq!(t.status, 504);
    assert!(t.error().starts_with("timeout"), "{}", t.error());
    assert!(t.elapsed < Duration::from_millis(2900), "{:?}", t.elapsed);
    let ok = post_sdf(addr, "?resolution=32", body, &[]).await;
    assert_eq!(ok.status, 200);
    let report = h.shutdown().await;
    assert!(report.drained);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn not_ready_until_loaded_and_failed_loads_are_reported() {
    use tonic_health::pb::health_check_response::ServingStatus;
    // A good server is live at once and ready only after loading.
    let h = own_server(|_| {}).await;
    let addr = h.addr();
    assert_eq!(get(addr, "/v2/health/live").await.status, 200);
    let r = get(addr, "/v2/health/ready").await;
    assert_eq!(r.status, 503, "the models load in the background");
    assert_eq!(r.json()["status"], "loading");
    h.wait_ready().await.unwrap();
    assert_eq!(get(addr, "/v2/health/ready").await.status, 200);
    h.shutdown().await;

    // Missing models: live, never ready, completions 503 / UNAVAILABLE.
    let h = own_server(|c| c.models_dir = PathBuf::from("/nonexistent/models")).await;
    let addr = h.addr();
    let e = h.wait_ready().await.unwrap_err();
    assert!(e.contains("/nonexistent/models"), "{e}");
    assert_eq!(get(addr, "/v2/health/live").await.status, 200);
    let r = get(addr, "/v2/health/ready").await;
    assert_eq!(r.status, 503);
    assert_eq!(r.json()["status"], "failed");
    assert!(
        r.json()["error"]
            .as_str()
            .unwrap()
            .contains("classifier.onnx")
    );
    let r = post_sdf(addr, "", sdf_file(&Grid::cube(32, 1.0)), &[]).await;
    assert_eq!(r.status, 503);
    assert_eq!(r.header("retry-after"), "1");
    assert!(r.error().starts_with("not ready"), "{}", r.error());
    assert_eq!(get(addr, "/v1/models").await.status, 503);
    let s = grpc(addr)
        .complete(tsdf_request(&Grid::cube(32, 1.0), res32()))
        .await
        .unwrap_err();
    assert_eq!(s.code(), tonic::Code::Unavailable);
    assert_eq!(overall_health(addr).await, ServingStatus::NotServing as i32);
    h.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_drains_in_flight_requests_and_refuses_new_connections() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::health_client::HealthClient;
    let h = own_server(|_| {}).await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    // A gRPC health watcher on its own connection sees NOT_SERVING when the drain starts.
    let mut health = HealthClient::with_origin(h2(), origin(addr));
    let mut watch = health
        .watch(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    // The health service turns SERVING just after the readiness that `wait_ready` waits
    // for, so the watch may first report the start-up NOT_SERVING.
    let mut first = watch.message().await.unwrap().unwrap().status;
    if first == ServingStatus::NotServing as i32 {
        first = tokio::time::timeout(Duration::from_secs(10), watch.message())
            .await
            .expect("SERVING within 10 s of readiness")
            .unwrap()
            .unwrap()
            .status;
    }
    assert_eq!(first, ServingStatus::Serving as i32);

    let body = sdf_file(&partial("chair", 10));
    let inflight = tokio::spawn(post_sdf(
        addr,
        "?resolution=32",
        body,
        &[("x-shapecomplete-test-delay-ms", "1000")],
    ));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    let shutdown = tokio::spawn(h.shutdown());
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(
        tokio::net::TcpStream::connect(addr).await.is_err(),
        "new connections are refused while draining"
    );
    let next = tokio::time::timeout(Duration::from_secs(5), watch.message())
        .await
        .expect("a health update");
    if let Ok(Some(m)) = next {
        assert_eq!(m.status, ServingStatus::NotServing as i32);
    }
    let r = inflight.await.unwrap();
    assert_eq!(r.status, 200, "the in-flight request completes");
    assert!(!ply_mesh(&r.body).is_empty());
    drop(watch);
    drop(health);
    let report = shutdown.await.unwrap();
    assert!(report.drained, "{report:?}");
    assert!(
        t0.elapsed() >= Duration::from_millis(400),
        "it waited for the request"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_binary_logs_its_address_and_exits_0_on_sigterm() {
    use std::process::Command;
    let (mut child, rx) = serve_binary(&["--listen", "127.0.0.1:0"]);
    let next_with = |field: &str| -> serde_json::Value {
        loop {
            let v = rx
                .recv_timeout(Duration::from_secs(120))
                .expect("a log line");
            if v.get(field).is_some() || v["message"] == field {
                return v;
            }
        }
    };
    let listening = next_with("addr");
    let addr: SocketAddr = listening["addr"].as_str().unwrap().parse().unwrap();
    assert_ne!(addr.port(), 0);
    let ready = next_with("ready");
    assert_eq!(ready["level"], "INFO");
    assert_eq!(get(addr, "/v2/health/ready").await.status, 200);
    let r = post_sdf(addr, "?resolution=32", sdf_file(&partial("lamp", 11)), &[]).await;
    assert_eq!(r.status, 200);

    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let stopped = next_with("stopped");
    assert_eq!(stopped["drained"], true);
    let exit = child.wait().unwrap();
    assert_eq!(exit.code(), Some(0), "{exit:?}");
    assert!(tokio::net::TcpStream::connect(addr).await.is_err());
}

/// Frames of a procedural shape standing on a 5 m floor quad (the floor is added here,
/// not by the scanner), box [-0.5, 0.5]³, seen from `n` cameras above it.
fn render_frames_on_floor(class: &str, n: usize) -> (Vec<(DepthFrame, Pose)>, f32) {
    let mut mesh =
        shapecomplete::shapes::generate(class, model_seed(9, SeedRange::Train, 1)).unwrap();
    mesh.transform(|p| {
        [
            (p[0] - 16.0) / 32.0,
            (p[1] - 16.0) / 32.0,
            (p[2] - 16.0) / 32.0,
        ]
    });
    let y = mesh.bounds().unwrap().0[1];
    let q = [
        mesh.push_vertex([-2.5, y, -2.5]),
        mesh.push_vertex([2.5, y, -2.5]),
        mesh.push_vertex([2.5, y, 2.5]),
        mesh.push_vertex([-2.5, y, 2.5]),
    ];
    mesh.push_triangle(q[0], q[1], q[2]);
    mesh.push_triangle(q[0], q[2], q[3]);
    let r = DepthRenderer::new(&mesh).unwrap();
    let frames = (0..n)
        .map(|i| {
            let a = 0.4 + i as f32 * 0.9;
            let eye = [1.6 * a.sin(), 0.8, 1.6 * a.cos()];
            let pose = Pose::look_at(eye, [0.0, -0.1, 0.0], [0.0, 1.0, 0.0]).unwrap();
            (
                r.render(&small_intrinsics(), &pose, 1000.0, 6.0).unwrap(),
                pose,
            )
        })
        .collect();
    (frames, y)
}

fn f32_bytes(f: &DepthFrame) -> Vec<u8> {
    f.depth
        .iter()
        .flat_map(|&d| (d as f32 / 1000.0).to_le_bytes())
        .collect()
}

/// The OpenGL/ARKit pose of an OpenCV camera: its y and z axes flipped.
fn gl_pose(p: &Pose) -> Pose {
    let flip = Pose::from_rotation_translation(
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        [0.0; 3],
    )
    .unwrap();
    p.compose(&flip)
}

#[tokio::test]
async fn arkit_float_frames_on_a_floor_match_the_opencv_request() {
    let addr = shared();
    let (frames, floor_y) = render_frames_on_floor("chair", 3);
    let i = small_intrinsics();
    let intr = serde_json::json!({"width": i.width, "height": i.height, "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy});
    let opts = serde_json::json!({"resolution": 32, "include_input": true});
    // OpenCV, raw millimetres, no box.
    let cv = serde_json::json!({"frames": {
        "intrinsics": intr, "depth_max": 6.0,
        "frames": frames.iter().map(|(f, p)| serde_json::json!({"depth_u16_base64": b64(&u16_bytes(f)), "pose": p.to_row_major()})).collect::<Vec<_>>(),
    }, "options": opts});
    // ARKit: float metres, OpenGL camera axes.
    let ar = serde_json::json!({"frames": {
        "intrinsics": intr, "depth_max": 6.0, "camera_convention": "arkit",
        "frames": frames.iter().map(|(f, p)| serde_json::json!({"depth_f32_base64": b64(&f32_bytes(f)), "pose": gl_pose(p).to_row_major()})).collect::<Vec<_>>(),
    }, "options": opts});
    // A z-up world: the same scene turned so that +y becomes +z.
    let to_z = Pose::from_rotation_translation(
        [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        [0.0; 3],
    )
    .unwrap();
    let zup = serde_json::json!({"frames": {
        "intrinsics": intr, "depth_max": 6.0, "up": [0, 0, 1],
        "frames": frames.iter().map(|(f, p)| serde_json::json!({"depth_u16_base64": b64(&u16_bytes(f)), "pose": to_z.compose(p).to_row_major()})).collect::<Vec<_>>(),
    }, "options": opts});
    let mut answers = Vec::new();
    for body in [&cv, &ar, &zup] {
        let r = post_json(addr, body).await;
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        answers.push(r.json());
    }
    let (a, b, z) = (&answers[0], &answers[1], &answers[2]);
    assert_eq!(a["floor_removed"], true, "{}", a["floor"]);
    // A background in view (the floor): auto keeps the empty pixels unknown.
    for j in [a, b, z] {
        let d = &j["empty_pixels"];
        assert_eq!(d["requested"], "auto", "{d}");
        assert_eq!(d["applied"], "unknown", "{d}");
        assert!(
            d["floor"] == true && d["background_share"].as_f64().unwrap() > 0.05,
            "{d}"
        );
    }
    let plane = &a["floor"]["plane"];
    assert_eq!(plane[1], 1.0);
    assert!(
        (plane[3].as_f64().unwrap() + floor_y as f64).abs() < 0.01,
        "{plane}"
    );
    assert!(a["floor"]["removed_points"].as_u64().unwrap() > 1000);
    // The estimated box is the chair's (about 1 m at most), not the floor's 5 m.
    let size = &a["estimated_box"]["size"];
    for k in 0..3 {
        assert!(size[k].as_f64().unwrap() < 1.1, "{size}");
    }
    assert_eq!(a["known_voxels"], b["known_voxels"]);
    assert_eq!(a["known_voxels"], z["known_voxels"]);
    assert_eq!(a["class"], b["class"]);
    assert_eq!(a["floor"]["removed_points"], b["floor"]["removed_points"]);
    let close = |x: &serde_json::Value, y: &serde_json::Value| {
        (0..3).all(|k| (x[k].as_f64().unwrap() - y[k].as_f64().unwrap()).abs() < 1e-3)
    };
    assert!(close(
        &a["estimated_box"]["origin"],
        &b["estimated_box"]["origin"]
    ));
    // In the z-up world the floor's normal is +z and the box's y extent is its z.
    assert_eq!(z["floor"]["plane"][2], 1.0);
    let (sa, sz) = (&a["estimated_box"]["size"], &z["estimated_box"]["size"]);
    assert!(
        (sa[1].as_f64().unwrap() - sz[2].as_f64().unwrap()).abs() < 1e-3,
        "{sa} {sz}"
    );
    // Meshes come back in each client's world: the z-up mesh is the y-up one turned.
    let mesh = |j: &serde_json::Value| ply_mesh(&unb64(j["mesh"]["data_base64"].as_str().unwrap()));
    let (la, ha) = mesh(a).bounds().unwrap();
    let (lz, hz) = mesh(z).bounds().unwrap();
    assert!((la[1] - lz[2]).abs() < 1e-3 && (ha[1] - hz[2]).abs() < 1e-3);
    assert!((la[0] - lz[0]).abs() < 1e-3 && (la[2] + hz[1]).abs() < 1e-3);
    // The mesh stays off the floor's 5 m.
    assert!(ha[0] - la[0] < 1.2 && ha[2] - la[2] < 1.2, "{la:?} {ha:?}");
    // "floor": "keep" fuses the floor too (and says nothing was removed).
    let mut keep = cv.clone();
    keep["frames"]["floor"] = "keep".into();
    keep["frames"]["box"] =
        serde_json::json!({"origin": [-0.5, -0.5, -0.5], "size": [1.0, 1.0, 1.0]});
    let r = post_json(addr, &keep).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let k = r.json();
    assert_eq!(k["floor_removed"], false);
    assert!(k["floor"].is_null() && k["estimated_box"].is_null());
}

#[tokio::test]
async fn grpc_frames_report_the_floor_and_the_estimated_box() {
    let addr = shared();
    let mut c = grpc(addr);
    let (frames, floor_y) = render_frames_on_floor("table", 2);
    let req = |header: pb::FramesHeader, f32_depth: bool| pb::CompleteRequest {
        scan: Some(complete_request::Scan::Frames(pb::Frames {
            header: Some(header),
            frames: frames
                .iter()
                .map(|(f, p)| pb::DepthFrame {
                    depth: Some(if f32_depth {
                        depth_frame::Depth::DepthF32(f32_bytes(f))
                    } else {
                        depth_frame::Depth::DepthU16(u16_bytes(f))
                    }),
                    pose: if f32_depth { gl_pose(p) } else { *p }
                        .to_row_major()
                        .to_vec(),
                    color: Vec::new(),
                })
                .collect(),
        })),
        options: Some(res32()),
        ..Default::default()
    };
    let mut header = header_pb(false);
    header.depth_max = 6.0;
    header.empty_pixels = 0;
    let r = c
        .complete(req(header.clone(), false))
        .await
        .unwrap()
        .into_inner();
    assert!(r.floor_removed);
    // UNSPECIFIED is AUTO, and a floor makes it UNKNOWN.
    let d = r.empty_pixels.unwrap();
    assert_eq!(d.requested, pb::EmptyPixels::Auto as i32);
    assert_eq!(d.applied, pb::EmptyPixels::Unknown as i32);
    assert!(d.floor && d.background_share > 0.05, "{d:?}");
    let fl = r.floor.unwrap();
    assert_eq!(fl.normal, vec![0.0, 1.0, 0.0]);
    assert!((fl.offset + floor_y).abs() < 0.01, "{fl:?}");
    assert!(fl.removed_points > 1000);
    let b = r.estimated_box.unwrap();
    assert!(b.size.iter().all(|s| *s < 1.1), "{b:?}");
    // The same frames as ARKit sends them.
    let mut gl = header.clone();
    gl.camera_convention = pb::CameraConvention::Opengl as i32;
    let g = c.complete(req(gl, true)).await.unwrap().into_inner();
    assert_eq!(g.known_voxels, r.known_voxels);
    assert_eq!(g.floor.unwrap().removed_points, fl.removed_points);
    // Bad values name the field.
    let mut bad = header.clone();
    bad.up = vec![1.0, 1.0, 0.0];
    assert_invalid(c.complete(req(bad, false)).await, "frames.header.up");
    let mut bad = header.clone();
    bad.camera_convention = 7;
    assert_invalid(
        c.complete(req(bad, false)).await,
        "frames.header.camera_convention",
    );
    let mut bad = header;
    bad.floor = 9;
    assert_invalid(c.complete(req(bad, false)).await, "frames.header.floor");
}

// ================================================================ API keys, rate limit

use shapecomplete::server::auth::{UNAUTHENTICATED_MESSAGE, key_file_line};

const ALICE: &str = "sc_test-key-of-alice";
const BOB: &str = "sc_test-key-of-bob";

/// A key file of `(key, client name)` pairs in a temporary folder.
fn key_file(keys: &[(&str, &str)]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("api-keys");
    write_keys(&path, keys);
    (dir, path)
}

fn write_keys(path: &std::path::Path, keys: &[(&str, &str)]) {
    let mut text = String::from("# test keys\n\n");
    for (key, name) in keys {
        text.push_str(&key_file_line(key, name));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn bearer(key: &str) -> String {
    format!("Bearer {key}")
}

/// A gRPC request carrying `authorization: Bearer <key>`.
fn with_key<T>(msg: T, key: &str) -> tonic::Request<T> {
    let mut r = tonic::Request::new(msg);
    r.metadata_mut()
        .insert("authorization", bearer(key).parse().unwrap());
    r
}

fn assert_unauthorized(r: &Reply) {
    assert_eq!(r.status, 401, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.header("www-authenticate"), "Bearer");
    assert_eq!(r.error(), UNAUTHENTICATED_MESSAGE);
}

fn assert_unauthenticated(r: Result<impl std::fmt::Debug, tonic::Status>) {
    let s = r.expect_err("UNAUTHENTICATED");
    assert_eq!(s.code(), tonic::Code::Unauthenticated, "{s:?}");
    assert_eq!(s.message(), UNAUTHENTICATED_MESSAGE);
}

async fn models_with(addr: SocketAddr, auth: Option<&str>) -> Reply {
    let h: Vec<(&str, &str)> = auth.map(|a| ("authorization", a)).into_iter().collect();
    request(addr, "GET", "/v1/models", &h, Vec::new()).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn api_keys_guard_the_api_on_both_protocols_but_not_probes_metrics_or_viewer() {
    use tonic_health::pb::health_check_response::ServingStatus;
    let (_dir, keys) = key_file(&[(ALICE, "alice")]);
    let h = own_server(|c| c.api_keys = Some(keys.clone())).await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();

    // Open without a key: probes, metrics, the viewer and its samples.
    for path in [
        "/v2/health/live",
        "/v2/health/ready",
        "/metrics",
        "/",
        "/assets/app.js",
        "/v1/samples",
    ] {
        assert_eq!(get(addr, path).await.status, 200, "{path}");
    }
    // The API: the same 401 for no key, a malformed header and an unknown key.
    let wrong = bearer("sc_not-a-key");
    let alice = bearer(ALICE);
    let digest_as_key = bearer(&key_file_line(ALICE, "alice")[..64]);
    for auth in [
        None,
        Some("Basic YWxpY2U6eA=="),
        Some(&*wrong),
        Some(&*digest_as_key),
    ] {
        assert_unauthorized(&models_with(addr, auth).await);
    }
    assert_eq!(models_with(addr, Some(&alice)).await.status, 200);
    let body = sdf_file(&partial("chair", 12));
    assert_unauthorized(&post_sdf(addr, "?resolution=32", body.clone(), &[]).await);
    assert_unauthorized(
        &post_sdf(
            addr,
            "?resolution=32",
            body.clone(),
            &[("authorization", &wrong)],
        )
        .await,
    );
    let ok = post_sdf(addr, "?resolution=32", body, &[("authorization", &alice)]).await;
    assert_eq!(ok.status, 200, "{}", String::from_utf8_lossy(&ok.body));
    assert!(!ply_mesh(&ok.body).is_empty());
    // An unknown path needs a key before it is a 404.
    assert_unauthorized(&get(addr, "/v1/nothing").await);
    let nf = request(
        addr,
        "GET",
        "/v1/nothing",
        &[("authorization", &alice)],
        vec![],
    )
    .await;
    assert_eq!(nf.status, 404);

    // gRPC: the completion service needs the key in the metadata.
    let mut c = grpc(addr);
    let g = partial("sofa", 12);
    assert_unauthenticated(c.complete(tsdf_request(&g, res32())).await);
    assert_unauthenticated(
        c.complete(with_key(tsdf_request(&g, res32()), "sc_nope"))
            .await,
    );
    assert_unauthenticated(c.get_info(pb::GetInfoRequest {}).await);
    let r = c
        .complete(with_key(tsdf_request(&g, res32()), ALICE))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.resolution, 32);
    assert!(
        c.get_info(with_key(pb::GetInfoRequest {}, ALICE))
            .await
            .is_ok()
    );
    let stream = tokio_stream::iter(Vec::<pb::FramesMessage>::new());
    assert_unauthenticated(c.complete_frames(stream).await);
    // The health service and reflection stay open.
    assert_eq!(overall_health(addr).await, ServingStatus::Serving as i32);
    assert!(!reflected_services(addr).await.is_empty());

    // Refusals are counted.
    let text = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &text,
            "shapecomplete_rejected_total",
            "reason=\"unauthenticated\""
        ) >= 10.0,
        "{text}"
    );
    assert!(
        metric_sum(&text, "shapecomplete_requests_total", "status=\"401\"") >= 7.0,
        "{text}"
    );
    assert!(
        metric_sum(
            &text,
            "shapecomplete_requests_total",
            "status=\"Unauthenticated\""
        ) >= 4.0,
        "{text}"
    );
    h.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reloading_the_keys_swaps_them_and_a_bad_file_keeps_the_old_ones() {
    let (_dir, keys) = key_file(&[(ALICE, "alice")]);
    let h = own_server(|c| c.api_keys = Some(keys.clone())).await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let (alice, bob) = (bearer(ALICE), bearer(BOB));
    assert_eq!(models_with(addr, Some(&alice)).await.status, 200);
    assert_unauthorized(&models_with(addr, Some(&bob)).await);

    // Bob replaces Alice.
    write_keys(&keys, &[(BOB, "bob")]);
    assert_eq!(h.reload_keys().unwrap(), 1);
    assert_unauthorized(&models_with(addr, Some(&alice)).await);
    assert_eq!(models_with(addr, Some(&bob)).await.status, 200);
    let mut c = grpc(addr);
    assert_unauthenticated(c.get_info(with_key(pb::GetInfoRequest {}, ALICE)).await);
    assert!(
        c.get_info(with_key(pb::GetInfoRequest {}, BOB))
            .await
            .is_ok()
    );

    // A bad file is an error naming the file and the line; Bob's key stays in force.
    std::fs::write(
        &keys,
        format!("{}\nnot-a-digest carol\n", key_file_line(ALICE, "alice")),
    )
    .unwrap();
    let e = h.reload_keys().unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:2: ", keys.display())), "{e}");
    assert_eq!(models_with(addr, Some(&bob)).await.status, 200);
    assert_unauthorized(&models_with(addr, Some(&alice)).await);
    // A missing file too.
    std::fs::remove_file(&keys).unwrap();
    assert!(h.reload_keys().is_err());
    assert_eq!(models_with(addr, Some(&bob)).await.status, 200);
    h.shutdown().await;

    // A bad key file stops the start-up, naming the file and the line.
    let (_dir2, bad) = key_file(&[]);
    std::fs::write(&bad, "# keys\nabc\n").unwrap();
    let mut config = test_config();
    config.api_keys = Some(bad.clone());
    let e = server::spawn(config).await.unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:2: ", bad.display())), "{e}");
}

/// The binary with `args` after `serve`, its stdout's JSON log lines on a channel.
fn serve_binary(
    args: &[&str],
) -> (
    std::process::Child,
    std::sync::mpsc::Receiver<serde_json::Value>,
) {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shapecomplete"));
    cmd.arg("serve").args(args).args(["--log-format", "json"]);
    if !args.contains(&"--models") {
        cmd.arg("--models").arg(models_dir());
    }
    cmd.arg("--database").arg(database_dir());
    let mut child = cmd
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the server binary starts");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<serde_json::Value>();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                let _ = tx.send(v);
            }
        }
    });
    (child, rx)
}

/// The next log line whose message starts with `message`.
fn next_log(rx: &std::sync::mpsc::Receiver<serde_json::Value>, message: &str) -> serde_json::Value {
    loop {
        let v = rx
            .recv_timeout(Duration::from_secs(120))
            .unwrap_or_else(|e| panic!("no log line {message:?}: {e}"));
        if v["message"]
            .as_str()
            .is_some_and(|m| m.starts_with(message))
        {
            return v;
        }
    }
}

fn signal(child: &std::process::Child, sig: &str) {
    let status = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_binary_reloads_its_keys_on_sighup_and_keeps_them_on_a_bad_file() {
    let (_dir, keys) = key_file(&[(ALICE, "alice")]);
    let (mut child, rx) = serve_binary(&[
        "--listen",
        "127.0.0.1:0",
        "--api-keys",
        keys.to_str().unwrap(),
    ]);
    let listening = next_log(&rx, "listening");
    let addr: SocketAddr = listening["addr"].as_str().unwrap().parse().unwrap();
    let required = next_log(&rx, "API keys required");
    assert_eq!(required["keys"], 1);
    next_log(&rx, "ready");
    let (alice, bob) = (bearer(ALICE), bearer(BOB));
    assert_eq!(models_with(addr, Some(&alice)).await.status, 200);

    write_keys(&keys, &[(BOB, "bob"), ("sc_third", "carol")]);
    signal(&child, "-HUP");
    let reloaded = next_log(&rx, "reloaded the API keys");
    assert_eq!(reloaded["keys"], 2);
    assert_unauthorized(&models_with(addr, Some(&alice)).await);
    assert_eq!(models_with(addr, Some(&bob)).await.status, 200);

    std::fs::write(&keys, "0123 dave\n").unwrap();
    signal(&child, "-HUP");
    let failed = next_log(&rx, "reloading the API keys failed");
    assert_eq!(failed["level"], "ERROR");
    assert!(
        failed["message"].as_str().unwrap().contains(":1: "),
        "{failed}"
    );
    assert_eq!(models_with(addr, Some(&bob)).await.status, 200);
    assert!(
        child.try_wait().unwrap().is_none(),
        "SIGHUP does not end it"
    );

    signal(&child, "-TERM");
    next_log(&rx, "stopped");
    assert_eq!(child.wait().unwrap().code(), Some(0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_binary_warns_when_it_listens_beyond_loopback_without_keys() {
    // Models that do not exist: the server binds, logs, and fails its start-up at once.
    let (mut child, rx) = serve_binary(&["--listen", "0.0.0.0:0", "--models", "/nonexistent"]);
    let warn = next_log(&rx, "NO API KEYS");
    assert_eq!(warn["level"], "WARN");
    assert!(
        warn["message"].as_str().unwrap().contains("--api-keys"),
        "{warn}"
    );
    assert_ne!(child.wait().unwrap().code(), Some(0));
    // With keys, no warning.
    let (_dir, keys) = key_file(&[(ALICE, "alice")]);
    let (mut child, rx) = serve_binary(&[
        "--listen",
        "0.0.0.0:0",
        "--models",
        "/nonexistent",
        "--api-keys",
        keys.to_str().unwrap(),
    ]);
    let mut lines = Vec::new();
    while let Ok(v) = rx.recv_timeout(Duration::from_secs(60)) {
        lines.push(v);
    }
    assert_ne!(child.wait().unwrap().code(), Some(0));
    assert!(
        lines.iter().any(|v| v["message"]
            .as_str()
            .is_some_and(|m| m.starts_with("API keys required"))),
        "{lines:?}"
    );
    assert!(
        !lines.iter().any(|v| v["message"]
            .as_str()
            .is_some_and(|m| m.starts_with("NO API KEYS"))),
        "{lines:?}"
    );
}

#[test]
fn keygen_prints_a_key_and_its_file_line() {
    use std::process::Command;
    let run = |name: &str| {
        Command::new(env!("CARGO_BIN_EXE_shapecomplete"))
            .args(["keygen", name])
            .output()
            .unwrap()
    };
    let out = run("mobile-app");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    let key = text
        .lines()
        .find_map(|l| l.strip_prefix("key: "))
        .expect("a key line");
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("line: "))
        .expect("a file line");
    assert_eq!(line, key_file_line(key, "mobile-app"));
    let keys = shapecomplete::server::auth::ApiKeys::parse(line, "stdout").unwrap();
    assert_eq!(keys.verify(key).as_deref(), Some("mobile-app"));
    let again = String::from_utf8(run("mobile-app").stdout).unwrap();
    assert!(!again.contains(key), "every key is new");
    let bad = run("no spaces");
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("client name"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_the_rate_limit_is_429_with_retry_after_and_resource_exhausted() {
    use shapecomplete::server::config::RateLimit;
    // Without keys: one bucket per peer address (every test client is 127.0.0.1).
    let h = own_server(|c| c.rate_limit = Some(RateLimit::parse("1/m", Some(2)).unwrap())).await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let body = sdf_file(&partial("lamp", 13));
    let first = post_sdf(addr, "?resolution=32", body.clone(), &[]).await;
    assert_eq!(first.status, 200);
    let mut c = grpc(addr);
    assert!(
        c.complete(tsdf_request(&partial("lamp", 13), res32()))
            .await
            .is_ok()
    );
    let r = post_sdf(addr, "?resolution=32", body.clone(), &[]).await;
    assert_eq!(r.status, 429, "{}", String::from_utf8_lossy(&r.body));
    let secs: u64 = r.header("retry-after").parse().unwrap();
    // 60 s for a token, less the time since the first requests took theirs.
    assert!((50..=60).contains(&secs), "Retry-After {secs}");
    assert!(r.error().starts_with("rate limited"), "{}", r.error());
    assert!(r.error().contains("1/m (burst 2)"), "{}", r.error());
    assert!(r.elapsed < Duration::from_millis(500), "{:?}", r.elapsed);
    let s = c
        .complete(tsdf_request(&partial("lamp", 13), res32()))
        .await
        .unwrap_err();
    assert_eq!(s.code(), tonic::Code::ResourceExhausted, "{s:?}");
    assert!(s.message().starts_with("rate limited"), "{s:?}");
    let md: u64 = s
        .metadata()
        .get("retry-after")
        .unwrap()
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!((50..=60).contains(&md), "retry-after {md}");
    // Only completions count: models, health, metrics and GetInfo still answer.
    for _ in 0..3 {
        assert_eq!(get(addr, "/v1/models").await.status, 200);
        assert_eq!(get(addr, "/v2/health/ready").await.status, 200);
        assert!(c.get_info(pb::GetInfoRequest {}).await.is_ok());
    }
    let text = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &text,
            "shapecomplete_rate_limited_total",
            "client=\"anonymous\""
        ) >= 2.0,
        "{text}"
    );
    assert!(
        !text.contains("client=\"127.0.0.1\""),
        "no raw addresses as labels"
    );
    assert!(metric_sum(&text, "shapecomplete_requests_total", "status=\"429\"") >= 1.0);
    h.shutdown().await;

    // With keys: one bucket per client name.
    let (_dir, keys) = key_file(&[(ALICE, "alice-rl"), (BOB, "bob-rl")]);
    let h = own_server(|c| {
        c.api_keys = Some(keys.clone());
        c.rate_limit = Some(RateLimit::parse("1/m", Some(1)).unwrap());
    })
    .await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let (alice, bob) = (bearer(ALICE), bearer(BOB));
    let post = |auth: String| {
        let body = body.clone();
        async move { post_sdf(addr, "?resolution=32", body, &[("authorization", &auth)]).await }
    };
    assert_eq!(post(alice.clone()).await.status, 200);
    assert_eq!(post(alice.clone()).await.status, 429);
    assert_eq!(
        post(bob.clone()).await.status,
        200,
        "bob has his own bucket"
    );
    let mut c = grpc(addr);
    let s = c
        .complete(with_key(tsdf_request(&partial("lamp", 13), res32()), BOB))
        .await
        .unwrap_err();
    assert_eq!(s.code(), tonic::Code::ResourceExhausted);
    // No key is still a 401 (it takes no token).
    assert_unauthorized(&post_sdf(addr, "?resolution=32", body.clone(), &[]).await);
    let text = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &text,
            "shapecomplete_rate_limited_total",
            "client=\"alice-rl\""
        ) >= 1.0
    );
    assert!(
        metric_sum(
            &text,
            "shapecomplete_rate_limited_total",
            "client=\"bob-rl\""
        ) >= 1.0
    );
    h.shutdown().await;
}

/// The p99 (nearest rank) of some durations.
fn p99(mut d: Vec<Duration>) -> Duration {
    d.sort();
    let rank = ((d.len() as f64) * 0.99).ceil() as usize;
    d[rank.clamp(1, d.len()) - 1]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flooding_client_does_not_starve_another() {
    use shapecomplete::server::config::RateLimit;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    // Every request holds a completion slot for HOLD (the test delay hook), then fails
    // fast at decoding its 3-byte body (400): the timings are the slot times, not the
    // completion's CPU time.
    const HOLD: &str = "60";
    const POLITE_EVERY: Duration = Duration::from_millis(110);
    const SAMPLES: usize = 100;
    let (_dir, keys) = key_file(&[(ALICE, "polite"), (BOB, "greedy")]);
    let h = own_server(|c| {
        c.api_keys = Some(keys.clone());
        c.max_concurrent = 2;
        c.queue = 16;
        c.rate_limit = Some(RateLimit::parse("10/s", Some(2)).unwrap());
    })
    .await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let polite_auth = bearer(ALICE);
    let greedy_auth = bearer(BOB);

    // The polite client: one request every POLITE_EVERY (within its 10/s).
    let polite = |n: usize| {
        let auth = polite_auth.clone();
        async move {
            let t0 = Instant::now();
            let mut times = Vec::with_capacity(n);
            for i in 0..n {
                tokio::time::sleep_until((t0 + POLITE_EVERY * i as u32).into()).await;
                let r = post_sdf(
                    addr,
                    "",
                    b"sdf".to_vec(),
                    &[
                        ("authorization", &auth),
                        ("x-shapecomplete-test-delay-ms", HOLD),
                    ],
                )
                .await;
                assert_eq!(
                    r.status,
                    400,
                    "polite request {i}: {}",
                    String::from_utf8_lossy(&r.body)
                );
                times.push(r.elapsed);
            }
            times
        }
    };
    let solo = p99(polite(SAMPLES).await);

    // The greedy client: 4 connections sending without pause (after a 429 it waits
    // 20 ms, nothing more), 20 times its limit.
    let stop = Arc::new(AtomicBool::new(false));
    let (admitted, limited) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let flood_start = Instant::now();
    let greedy: Vec<_> = (0..4)
        .map(|_| {
            let (stop, admitted, limited) = (stop.clone(), admitted.clone(), limited.clone());
            let auth = greedy_auth.clone();
            tokio::spawn(async move {
                while !stop.load(Ordering::Relaxed) {
                    let r = post_sdf(
                        addr,
                        "",
                        b"sdf".to_vec(),
                        &[
                            ("authorization", &auth),
                            ("x-shapecomplete-test-delay-ms", HOLD),
                        ],
                    )
                    .await;
                    match r.status {
                        429 => {
                            limited.fetch_add(1, Ordering::Relaxed);
                            tokio::time::sleep(Duration::from_millis(20)).await;
                        }
                        400 => {
                            admitted.fetch_add(1, Ordering::Relaxed);
                        }
                        s => panic!("greedy got {s}: {}", String::from_utf8_lossy(&r.body)),
                    }
                }
            })
        })
        .collect();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let contended = p99(polite(SAMPLES).await);
    stop.store(true, Ordering::Relaxed);
    for g in greedy {
        g.await.unwrap();
    }
    let flood_secs = flood_start.elapsed().as_secs_f64();
    let (admitted, limited) = (
        admitted.load(Ordering::Relaxed),
        limited.load(Ordering::Relaxed),
    );
    eprintln!(
        "fairness: polite p99 solo {solo:?}, with a flooding client {contended:?} ({:.2}x); \
         greedy: {admitted} admitted, {limited} refused (429) in {flood_secs:.1} s",
        contended.as_secs_f64() / solo.as_secs_f64()
    );
    assert!(
        contended <= solo * 3,
        "the polite client's p99 went from {solo:?} alone to {contended:?} beside the flood"
    );
    // The greedy client got its rate (10/s and a burst of 2), not more, and was told so.
    let allowed = (10.0 * flood_secs).ceil() as usize + 2;
    assert!(
        admitted <= allowed,
        "{admitted} admitted, allowed {allowed}"
    );
    assert!(
        admitted >= allowed / 2,
        "{admitted} admitted, allowed {allowed}"
    );
    assert!(limited > admitted, "{limited} refused, {admitted} admitted");
    let text = String::from_utf8(get(addr, "/metrics").await.body).unwrap();
    assert!(
        metric_sum(
            &text,
            "shapecomplete_rate_limited_total",
            "client=\"greedy\""
        ) >= limited as f64
    );
    assert_eq!(
        metric_sum(
            &text,
            "shapecomplete_rate_limited_total",
            "client=\"polite\""
        ),
        0.0,
        "the polite client was never limited"
    );
    h.shutdown().await;
}

/// One gRPC reflection (v1) request's answer (no API key sent).
async fn reflect(
    addr: SocketAddr,
    request: tonic_reflection::pb::v1::server_reflection_request::MessageRequest,
) -> Option<tonic_reflection::pb::v1::server_reflection_response::MessageResponse> {
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    let mut r = ServerReflectionClient::with_origin(h2(), origin(addr));
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(request),
    };
    let mut s = r
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .unwrap()
        .into_inner();
    s.message().await.unwrap().unwrap().message_response
}

/// The services gRPC reflection lists (no API key sent).
async fn reflected_services(addr: SocketAddr) -> Vec<String> {
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    match reflect(addr, MessageRequest::ListServices(String::new())).await {
        Some(MessageResponse::ListServicesResponse(list)) => {
            list.service.into_iter().map(|s| s.name).collect()
        }
        other => panic!("{other:?}"),
    }
}

/// The overall gRPC health status (service "").
async fn overall_health(addr: SocketAddr) -> i32 {
    use tonic_health::pb::health_client::HealthClient;
    let mut health = HealthClient::with_origin(h2(), origin(addr));
    health
        .check(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap()
        .into_inner()
        .status
}

// ---------------------------------------------------------------- request ids

fn is_generated_id(id: &str) -> bool {
    id.len() == 32
        && id
            .bytes()
            .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
}

#[tokio::test]
async fn request_ids_are_echoed_or_made_and_carried_by_error_bodies() {
    let addr = shared();
    let sdf = sdf_file(&partial("chair", 3));
    // The client's id comes back on a success and on an error, in the header and body.
    let ok = post_sdf(
        addr,
        "?resolution=32",
        sdf.clone(),
        &[("x-request-id", "scan-42:a")],
    )
    .await;
    assert_eq!(ok.status, 200);
    assert_eq!(ok.header("x-request-id"), "scan-42:a");
    let bad = post_sdf(
        addr,
        "?resolution=48",
        sdf.clone(),
        &[("x-request-id", "bad-1")],
    )
    .await;
    assert_eq!(bad.status, 422);
    assert_eq!(bad.header("x-request-id"), "bad-1");
    assert_eq!(bad.json()["request_id"], "bad-1");
    // Without one, or with one that is not acceptable, a new id is made and used alike.
    let long = "x".repeat(129);
    for extra in [
        vec![],
        vec![("x-request-id", "has space")],
        vec![("x-request-id", long.as_str())],
    ] {
        let r = post_sdf(addr, "?resolution=48", sdf.clone(), &extra).await;
        let id = r.header("x-request-id").to_string();
        assert!(is_generated_id(&id), "{id:?}");
        assert_eq!(r.json()["request_id"], id.as_str());
    }
    // Unmatched routes, probes and the viewer's page get one too; two requests never share.
    let nf = request(addr, "GET", "/v1/nothing", &[], Vec::new()).await;
    assert_eq!(nf.status, 404);
    assert_eq!(nf.json()["request_id"], nf.header("x-request-id"));
    let (a, b) = (get(addr, "/v2/health/live").await, get(addr, "/").await);
    assert!(is_generated_id(a.header("x-request-id")));
    assert_ne!(a.header("x-request-id"), b.header("x-request-id"));

    // gRPC: the metadata of the same name, on an answer and on an error.
    let mut req = tonic::Request::new(tsdf_request(&partial("chair", 3), res32()));
    req.metadata_mut()
        .insert("x-request-id", "grpc-7".parse().unwrap());
    let resp = grpc(addr).complete(req).await.unwrap();
    assert_eq!(resp.metadata().get("x-request-id").unwrap(), "grpc-7");
    let mut opts = res32();
    opts.resolution = 48;
    let mut req = tonic::Request::new(tsdf_request(&partial("chair", 3), opts));
    req.metadata_mut()
        .insert("x-request-id", "grpc-8".parse().unwrap());
    let st = grpc(addr).complete(req).await.unwrap_err();
    assert_eq!(st.code(), tonic::Code::InvalidArgument);
    assert_eq!(st.metadata().get("x-request-id").unwrap(), "grpc-8");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_request_id_is_on_the_requests_log_lines() {
    let (mut child, rx) = serve_binary(&["--listen", "127.0.0.1:0"]);
    let listening = next_log(&rx, "listening");
    let addr: SocketAddr = listening["addr"].as_str().unwrap().parse().unwrap();
    next_log(&rx, "ready");
    let r = post_sdf(
        addr,
        "?resolution=48",
        sdf_file(&partial("lamp", 2)),
        &[("x-request-id", "trace-me-7")],
    )
    .await;
    assert_eq!(r.status, 422);
    // The access log line of that request carries its id in the JSON log's span.
    let line = loop {
        let v = next_log(&rx, "request");
        if v["span"]["request_id"] == "trace-me-7" {
            break v;
        }
    };
    assert_eq!(line["status"], 422);
    assert_eq!(line["span"]["name"], "request");
    signal(&child, "-TERM");
    assert_eq!(child.wait().unwrap().code(), Some(0));
}

// ================================================================ max_triangles

/// The local completion of `g` at 32³, with and without a triangle budget.
fn local_simplified(g: &Grid<f32>, max_triangles: usize, error: f32) -> (usize, Mesh) {
    let scan = PartialScan::new(g.clone(), None).unwrap();
    let opts = CompletionOptions {
        resolution: 32,
        ..Default::default()
    };
    let full = local().complete(&scan, &opts).unwrap();
    let small = local()
        .complete(
            &scan,
            &CompletionOptions {
                max_triangles: Some(max_triangles),
                max_simplify_error: Some(error),
                ..opts
            },
        )
        .unwrap();
    (full.mesh.triangle_count(), small.mesh)
}

#[tokio::test]
async fn http_max_triangles_simplifies_and_reports_it() {
    let addr = shared();
    let g = partial("chair", 3);
    let (before, expected) = local_simplified(&g, 300, 0.05);
    assert!(before > 600, "{before}");
    let r = post_sdf(
        addr,
        "?resolution=32&max_triangles=300&max_simplify_error=0.05",
        sdf_file(&g),
        &[],
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let mesh = ply_mesh(&r.body);
    assert_eq!(mesh.triangle_count(), expected.triangle_count());
    assert!(mesh.triangle_count() <= 300);
    assert_eq!(mesh.positions, expected.positions);
    assert_eq!(
        r.header("x-shapecomplete-triangles"),
        mesh.triangle_count().to_string()
    );
    assert_eq!(
        r.header("x-shapecomplete-triangles-before"),
        before.to_string()
    );
    assert_eq!(r.header("x-shapecomplete-simplify-reached"), "true");
    let e: f32 = r.header("x-shapecomplete-simplify-error").parse().unwrap();
    assert!(e > 0.0 && e <= 0.05, "{e}");
    assert!(r.header("server-timing").contains("optimize;dur="));

    // The JSON answer reports the same; without the option there is no report.
    let j = post_sdf(
        addr,
        "?resolution=32&max_triangles=300&max_simplify_error=0.05",
        sdf_file(&g),
        &[("accept", "application/json")],
    )
    .await
    .json();
    let s = &j["simplification"];
    assert_eq!(s["max_triangles"], 300);
    assert_eq!(s["triangles_before"], before);
    assert_eq!(s["triangles_after"], j["mesh"]["triangles"]);
    assert_eq!(s["vertices_after"], j["mesh"]["vertices"]);
    assert_eq!(s["reached"], true);
    assert!(s["error_absolute"].as_f64().unwrap() > 0.0, "{s}");
    assert!(j["timings_ms"]["optimize"].as_f64().unwrap() >= 0.0);
    let plain = post_sdf(
        addr,
        "?resolution=32",
        sdf_file(&g),
        &[("accept", "application/json")],
    )
    .await
    .json();
    assert!(plain["simplification"].is_null());
    assert_eq!(plain["mesh"]["triangles"], before);
    assert!(plain["timings_ms"]["optimize"].as_f64().is_some());

    // Out of range or not a number: 422 naming the option; JSON options too.
    for (query, start) in [
        (
            "?max_triangles=11",
            "max_triangles: must be between 12 and 2000000",
        ),
        (
            "?max_triangles=9999999",
            "max_triangles: must be between 12",
        ),
        (
            "?max_triangles=many",
            "max_triangles: must be a non-negative integer",
        ),
        (
            "?max_triangles=500&max_simplify_error=0",
            "max_simplify_error: must be a number in (0, 1]",
        ),
        (
            "?max_simplify_error=0.1",
            "max_simplify_error: only applies with max_triangles",
        ),
    ] {
        let r = post_sdf(addr, query, sdf_file(&g), &[]).await;
        assert_eq!(r.status, 422, "{query}");
        assert!(r.error().starts_with(start), "{query}: {}", r.error());
    }
    let body = serde_json::json!({
        "tsdf": {"dims": [32, 32, 32], "data_base64": b64(&le_bytes(&g))},
        "options": {"resolution": 32, "max_triangles": 4},
    });
    let r = post_json(addr, &body).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error()
            .starts_with("options.max_triangles: must be between"),
        "{}",
        r.error()
    );
    let mut body = body;
    body["options"]["max_triangles"] = serde_json::json!(-3);
    let r = post_json(addr, &body).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error().starts_with("options.max_triangles"),
        "{}",
        r.error()
    );
}

#[tokio::test]
async fn grpc_max_triangles_simplifies_and_reports_it() {
    let addr = shared();
    let mut c = grpc(addr);
    let g = partial("table", 4);
    let (before, expected) = local_simplified(&g, 250, 0.05);
    let options = pb::Options {
        resolution: 32,
        max_triangles: 250,
        max_simplify_error: 0.05,
        ..Default::default()
    };
    let r = c
        .complete(tsdf_request(&g, options.clone()))
        .await
        .unwrap()
        .into_inner();
    let mesh = r.mesh.unwrap();
    assert_eq!(mesh.triangles as usize, expected.triangle_count());
    assert_eq!(ply_mesh(&mesh.data).positions, expected.positions);
    let s = r.simplification.expect("a simplification report");
    assert_eq!(
        (s.max_triangles, s.triangles_before as usize),
        (250, before)
    );
    assert_eq!(
        (s.triangles_after, s.vertices_after),
        (mesh.triangles, mesh.vertices)
    );
    assert!(s.reached && s.triangles_after <= 250, "{s:?}");
    assert!(
        s.error > 0.0 && s.error <= 0.05 && s.max_error == 0.05,
        "{s:?}"
    );
    assert!(r.timings.iter().any(|t| t.stage == "optimize"));
    // 0 means unset: no simplification, no report.
    let plain = c
        .complete(tsdf_request(&g, res32()))
        .await
        .unwrap()
        .into_inner();
    assert!(plain.simplification.is_none());
    assert_eq!(plain.mesh.unwrap().triangles as usize, before);

    let bad = pb::Options {
        max_triangles: 5,
        ..options.clone()
    };
    assert_invalid(
        c.complete(tsdf_request(&g, bad)).await,
        "options.max_triangles: must be between 12",
    );
    let bad = pb::Options {
        max_simplify_error: 1.5,
        ..options.clone()
    };
    assert_invalid(
        c.complete(tsdf_request(&g, bad)).await,
        "options.max_simplify_error: must be",
    );
    let bad = pb::Options {
        max_triangles: 0,
        ..options
    };
    assert_invalid(
        c.complete(tsdf_request(&g, bad)).await,
        "options.max_simplify_error: only applies",
    );
}

// ================================================================ TLS

/// A self-signed certificate for `localhost` and 127.0.0.1, made here, as PEM files.
struct TestCert {
    _dir: tempfile::TempDir,
    cert: PathBuf,
    key: PathBuf,
    pem: String,
}

fn test_cert() -> TestCert {
    let c = rcgen::generate_simple_self_signed(vec!["localhost".to_string(), "127.0.0.1".into()])
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (cert, key) = (dir.path().join("tls.crt"), dir.path().join("tls.key"));
    let pem = c.cert.pem();
    std::fs::write(&cert, &pem).unwrap();
    std::fs::write(&key, c.signing_key.serialize_pem()).unwrap();
    TestCert {
        _dir: dir,
        cert,
        key,
        pem,
    }
}

/// A rustls client trusting only `ca_pem`, offering `alpn`.
fn tls_connector(ca_pem: &str, alpn: &[&[u8]]) -> tokio_rustls::TlsConnector {
    use tokio_rustls::rustls;
    use tokio_rustls::rustls::pki_types::CertificateDer;
    use tokio_rustls::rustls::pki_types::pem::PemObject;
    let mut roots = rustls::RootCertStore::empty();
    for c in CertificateDer::pem_slice_iter(ca_pem.as_bytes()) {
        roots.add(c.unwrap()).unwrap();
    }
    #[allow(deprecated)]
    let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
    let mut config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    config.alpn_protocols = alpn.iter().map(|p| p.to_vec()).collect();
    tokio_rustls::TlsConnector::from(std::sync::Arc::new(config))
}

async fn tls_connect(
    addr: SocketAddr,
    ca_pem: &str,
    alpn: &[&[u8]],
) -> std::io::Result<tokio_rustls::client::TlsStream<tokio::net::TcpStream>> {
    let tcp = tokio::net::TcpStream::connect(addr).await?;
    let name = tokio_rustls::rustls::pki_types::ServerName::try_from("localhost").unwrap();
    tls_connector(ca_pem, alpn).connect(name, tcp).await
}

/// One request on a new TLS connection that offers only `alpn` (`h2` or `http/1.1`):
/// the protocol the server chose, the HTTP version of the answer, and the answer.
async fn tls_request(
    addr: SocketAddr,
    ca_pem: &str,
    alpn: &[u8],
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> (Option<Vec<u8>>, hyper::Version, Reply) {
    use hyper_util::rt::TokioIo;
    let stream = tls_connect(addr, ca_pem, &[alpn])
        .await
        .expect("TLS handshake");
    let chosen = stream.get_ref().1.alpn_protocol().map(|p| p.to_vec());
    let io = TokioIo::new(stream);
    let h2 = alpn == b"h2";
    let uri = if h2 {
        format!("https://localhost:{}{path}", addr.port())
    } else {
        path.to_string()
    };
    let mut b = hyper::Request::builder().method(method).uri(uri);
    if !h2 {
        b = b.header("host", format!("localhost:{}", addr.port()));
    }
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    let req = b.body(Full::new(Bytes::from(body))).unwrap();
    let t0 = Instant::now();
    let resp = if h2 {
        let (mut send, conn) = hyper::client::conn::http2::handshake(TokioExecutor::new(), io)
            .await
            .expect("HTTP/2 over TLS");
        tokio::spawn(conn);
        send.send_request(req).await.expect("HTTP/2 request")
    } else {
        let (mut send, conn) = hyper::client::conn::http1::handshake(io)
            .await
            .expect("HTTP/1.1 over TLS");
        tokio::spawn(conn);
        send.send_request(req).await.expect("HTTP/1.1 request")
    };
    let version = resp.version();
    (chosen, version, Reply::read(resp, t0).await)
}

/// tonic's own channel over TLS, trusting `ca_pem`.
async fn grpc_tls_channel(addr: SocketAddr, ca_pem: &str) -> tonic::transport::Channel {
    use tonic::transport::{Certificate, Channel, ClientTlsConfig};
    Channel::from_shared(format!("https://127.0.0.1:{}", addr.port()))
        .unwrap()
        .tls_config(
            ClientTlsConfig::new()
                .ca_certificate(Certificate::from_pem(ca_pem))
                .domain_name("localhost"),
        )
        .unwrap()
        .connect()
        .await
        .expect("a gRPC channel over TLS")
}

/// Reads until the peer closes (or `limit` passes: then `None`).
async fn read_until_closed(s: &mut tokio::net::TcpStream, limit: Duration) -> Option<Vec<u8>> {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    tokio::time::timeout(limit, async {
        loop {
            match s.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await
    .ok()?;
    Some(got)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_serves_http1_http2_and_grpc_on_one_port() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::health_client::HealthClient;
    let cert = test_cert();
    let mut tls = server::tls::TlsConfig::new(&cert.cert, &cert.key);
    tls.handshake_timeout = Duration::from_secs(3);
    let h = own_server(|c| c.tls = Some(tls)).await;
    h.wait_ready().await.unwrap();
    let addr = h.addr();
    let pem = cert.pem.as_str();

    // HTTP/1.1 over TLS: readiness and a real completion, equal to the library's.
    let (alpn, version, ready) = tls_request(
        addr,
        pem,
        b"http/1.1",
        "GET",
        "/v2/health/ready",
        &[],
        vec![],
    )
    .await;
    assert_eq!(alpn.as_deref(), Some(&b"http/1.1"[..]));
    assert_eq!(version, hyper::Version::HTTP_11);
    assert_eq!(ready.status, 200);
    assert_eq!(ready.json()["status"], "ready");
    let g = partial("chair", 2);
    let expected = local32(&g);
    let (_, _, done) = tls_request(
        addr,
        pem,
        b"http/1.1",
        "POST",
        "/v1/complete?resolution=32",
        &[
            ("content-type", "application/octet-stream"),
            ("x-request-id", "tls-http1"),
        ],
        sdf_file(&g),
    )
    .await;
    assert_eq!(done.status, 200, "{}", String::from_utf8_lossy(&done.body));
    assert_eq!(done.header("x-request-id"), "tls-http1");
    assert_eq!(done.header("x-shapecomplete-class"), expected.class);
    assert_eq!(
        ply_mesh(&done.body).triangle_count(),
        expected.mesh.triangle_count()
    );

    // HTTP/2 over TLS (ALPN h2), through the same middleware.
    let (alpn, version, models) = tls_request(
        addr,
        pem,
        b"h2",
        "GET",
        "/v1/models",
        &[("x-request-id", "tls-h2")],
        vec![],
    )
    .await;
    assert_eq!(alpn.as_deref(), Some(&b"h2"[..]));
    assert_eq!(version, hyper::Version::HTTP_2);
    assert_eq!(models.status, 200);
    assert_eq!(models.header("x-request-id"), "tls-h2");
    assert_eq!(
        models.json()["resolutions"],
        serde_json::json!([32, 64, 128])
    );
    let (_, _, nf) = tls_request(addr, pem, b"h2", "GET", "/v1/nothing", &[], vec![]).await;
    assert_eq!(nf.status, 404);

    // gRPC with tonic's TLS client: a completion and the health service.
    let channel = grpc_tls_channel(addr, pem).await;
    let r = ShapeCompletionClient::new(channel.clone())
        .max_decoding_message_size(256 << 20)
        .complete(tsdf_request(&partial("table", 0), res32()))
        .await
        .expect("gRPC Complete over TLS")
        .into_inner();
    assert!(CLASSES.contains(&r.class_name.as_str()), "{}", r.class_name);
    assert!(r.mesh.is_some_and(|m| !m.data.is_empty()));
    let health = HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(health.status, ServingStatus::Serving as i32);

    // Plain HTTP on the TLS port: no HTTP answer, the connection is closed.
    let mut plain = tokio::net::TcpStream::connect(addr).await.unwrap();
    plain
        .write_all(b"GET /v2/health/live HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .await
        .unwrap();
    let got = read_until_closed(&mut plain, Duration::from_secs(5))
        .await
        .expect("the server closes a plain-text connection");
    assert!(
        !got.starts_with(b"HTTP/"),
        "{}",
        String::from_utf8_lossy(&got)
    );
    // h2c (prior knowledge) fails too.
    let h2c = Client::builder(TokioExecutor::new())
        .http2_only(true)
        .build_http::<Full<Bytes>>()
        .get(format!("http://{addr}/v2/health/live").parse().unwrap())
        .await;
    assert!(h2c.is_err(), "{h2c:?}");
    // A client that does not trust the certificate fails its handshake.
    assert!(tls_connect(addr, &test_cert().pem, &[b"h2"]).await.is_err());

    // A client that connects and sends nothing holds up no one, and is closed after
    // the handshake timeout (3 s).
    let mut silent = tokio::net::TcpStream::connect(addr).await.unwrap();
    let t0 = Instant::now();
    let (_, _, live) = tls_request(addr, pem, b"h2", "GET", "/v2/health/live", &[], vec![]).await;
    assert_eq!(live.status, 200);
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    let got = read_until_closed(&mut silent, Duration::from_secs(10))
        .await
        .expect("a silent connection is closed after the handshake timeout");
    assert!(got.is_empty());
    assert!(
        t0.elapsed() >= Duration::from_millis(2500),
        "{:?}",
        t0.elapsed()
    );

    // The failures were counted, and the server serves on.
    let (_, _, m) = tls_request(addr, pem, b"http/1.1", "GET", "/metrics", &[], vec![]).await;
    let text = String::from_utf8(m.body).unwrap();
    let failures = |reason: &str| {
        metric_sum(
            &text,
            "shapecomplete_tls_handshake_failures_total",
            &format!("reason=\"{reason}\""),
        )
    };
    assert!(failures("error") >= 3.0, "{text}");
    assert!(failures("timeout") >= 1.0, "{text}");

    // A new certificate on reload: new handshakes get it, the old one is no longer
    // trusted; a bad file keeps it.
    let next = test_cert();
    std::fs::copy(&next.cert, &cert.cert).unwrap();
    std::fs::copy(&next.key, &cert.key).unwrap();
    h.reload_tls().unwrap();
    assert!(tls_connect(addr, pem, &[b"h2"]).await.is_err());
    let (_, _, r) = tls_request(
        addr,
        &next.pem,
        b"h2",
        "GET",
        "/v2/health/ready",
        &[],
        vec![],
    )
    .await;
    assert_eq!(r.status, 200);
    std::fs::write(&cert.key, "not a key").unwrap();
    let e = format!("{:#}", h.reload_tls().unwrap_err());
    assert!(e.contains("tls.key"), "{e}");
    let (_, _, r) = tls_request(
        addr,
        &next.pem,
        b"http/1.1",
        "GET",
        "/v2/health/live",
        &[],
        vec![],
    )
    .await;
    assert_eq!(r.status, 200);

    let report = h.shutdown().await;
    assert!(report.drained, "{report:?}");
    assert!(tokio::net::TcpStream::connect(addr).await.is_err());
}

/// `shapecomplete probe` (the image's HEALTHCHECK) over plain HTTP and over TLS.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_probe_checks_readiness_over_plain_http_and_tls() {
    let probe = |args: Vec<String>| async move {
        tokio::task::spawn_blocking(move || {
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_shapecomplete"))
                .arg("probe")
                .args(&args)
                .env_remove("SHAPECOMPLETE_LISTEN")
                .env_remove("SHAPECOMPLETE_TLS_CERT")
                .output()
                .unwrap();
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            (out.status.code(), text)
        })
        .await
        .unwrap()
    };
    let listen = |a: SocketAddr| vec!["--listen".to_string(), a.to_string()];

    // Plain: 200 from a ready server, on an unspecified address too (probed on loopback).
    let plain = shared();
    let (code, out) = probe(listen(plain)).await;
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("/v2/health/ready: 200"), "{out}");
    let any = SocketAddr::from(([0, 0, 0, 0], plain.port()));
    assert_eq!(probe(listen(any)).await.0, Some(0));
    let (code, out) = probe([listen(plain), vec!["--path".into(), "/nope".into()]].concat()).await;
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains(": 404"), "{out}");

    // TLS: the server's own certificate file is accepted, another one is refused, and
    // plain HTTP on the TLS port is no answer.
    let cert = test_cert();
    let mut tls = server::tls::TlsConfig::new(&cert.cert, &cert.key);
    tls.handshake_timeout = Duration::from_secs(3);
    let h = own_server(|c| c.tls = Some(tls)).await;
    h.wait_ready().await.unwrap();
    let with = |c: &PathBuf| {
        [
            listen(h.addr()),
            vec!["--tls-cert".into(), c.display().to_string()],
        ]
        .concat()
    };
    let (code, out) = probe(with(&cert.cert)).await;
    assert_eq!(code, Some(0), "{out}");
    let other = test_cert();
    let (code, out) = probe(with(&other.cert)).await;
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("TLS handshake"), "{out}");
    let (code, out) = probe(listen(h.addr())).await;
    assert_eq!(code, Some(1), "{out}");
    // Nothing listening: a clear error, exit 1.
    let closed = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap()
    };
    let (code, out) = probe(listen(closed)).await;
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("connecting to"), "{out}");
    h.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_start_up_errors_name_the_file() {
    let cert = test_cert();
    let spawn_err = |tls: server::tls::TlsConfig| async move {
        let mut c = test_config();
        c.tls = Some(tls);
        format!("{:#}", server::spawn(c).await.unwrap_err())
    };
    let e = spawn_err(server::tls::TlsConfig::new(
        "/nonexistent/tls.crt",
        &cert.key,
    ))
    .await;
    assert!(
        e.contains("reading the TLS certificate /nonexistent/tls.crt"),
        "{e}"
    );
    let other = test_cert();
    let e = spawn_err(server::tls::TlsConfig::new(&cert.cert, &other.key)).await;
    assert!(e.contains("does not belong to the certificate"), "{e}");

    // The binary: a clear message and a failed exit before it listens.
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_shapecomplete"))
            .arg("serve")
            .args(["--listen", "127.0.0.1:0", "--log-format", "json"])
            .args(args)
            .env_remove("SHAPECOMPLETE_TLS_CERT")
            .env_remove("SHAPECOMPLETE_TLS_KEY")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(!out.status.success(), "{stdout}");
        assert!(!stdout.contains("listening"), "{stdout}");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let cert_path = cert.cert.to_str().unwrap();
    let e = run(&["--tls-cert", cert_path]);
    assert!(e.contains("needs --tls-key"), "{e}");
    let e = run(&["--tls-cert", "/nonexistent/tls.crt", "--tls-key", cert_path]);
    assert!(e.contains("/nonexistent/tls.crt"), "{e}");
    let e = run(&["--tls-cert", cert_path, "--tls-key", cert_path]);
    assert!(e.contains("holds no unencrypted PEM private key"), "{e}");
}

// ================================================================ OTLP traces

use opentelemetry_proto::tonic::collector::trace::v1::trace_service_server::{
    TraceService, TraceServiceServer,
};
use opentelemetry_proto::tonic::collector::trace::v1::{
    ExportTraceServiceRequest, ExportTraceServiceResponse,
};
use opentelemetry_proto::tonic::common::v1::any_value;
use opentelemetry_proto::tonic::trace::v1::Span as OtlpSpan;
use opentelemetry_proto::tonic::trace::v1::span::SpanKind as OtlpSpanKind;

/// An OTLP/gRPC collector stub on loopback: records every exported span with its
/// resource's `service.name`.
#[derive(Clone, Default)]
struct Collector {
    spans: std::sync::Arc<std::sync::Mutex<Vec<(String, OtlpSpan)>>>,
}

#[tonic::async_trait]
impl TraceService for Collector {
    async fn export(
        &self,
        req: tonic::Request<ExportTraceServiceRequest>,
    ) -> Result<tonic::Response<ExportTraceServiceResponse>, tonic::Status> {
        let mut spans = self.spans.lock().unwrap();
        for rs in req.into_inner().resource_spans {
            let service = rs
                .resource
                .iter()
                .flat_map(|r| &r.attributes)
                .find(|kv| kv.key == "service.name")
                .and_then(|kv| kv.value.as_ref()?.value.as_ref())
                .map(|v| match v {
                    any_value::Value::StringValue(s) => s.clone(),
                    other => format!("{other:?}"),
                })
                .unwrap_or_default();
            for ss in rs.scope_spans {
                spans.extend(ss.spans.into_iter().map(|s| (service.clone(), s)));
            }
        }
        Ok(tonic::Response::new(ExportTraceServiceResponse {
            partial_success: None,
        }))
    }
}

async fn collector() -> (SocketAddr, Collector) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let c = Collector::default();
    let server = tonic::transport::Server::builder()
        .add_service(TraceServiceServer::new(c.clone()))
        .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener));
    tokio::spawn(server);
    (addr, c)
}

fn attr<'a>(s: &'a OtlpSpan, key: &str) -> Option<&'a any_value::Value> {
    s.attributes
        .iter()
        .find(|kv| kv.key == key)
        .and_then(|kv| kv.value.as_ref()?.value.as_ref())
}

fn attr_str<'a>(s: &'a OtlpSpan, key: &str) -> Option<&'a str> {
    match attr(s, key)? {
        any_value::Value::StringValue(v) => Some(v),
        _ => None,
    }
}

fn attr_i64(s: &OtlpSpan, key: &str) -> Option<i64> {
    match attr(s, key)? {
        any_value::Value::IntValue(v) => Some(*v),
        _ => None,
    }
}

fn attr_f64(s: &OtlpSpan, key: &str) -> Option<f64> {
    match attr(s, key)? {
        any_value::Value::DoubleValue(v) => Some(*v),
        _ => None,
    }
}

fn hex_id(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The children of `parent` among `spans` (stage name → millis attribute), after
/// checking that each is in `parent`'s trace and time and names its stage.
fn stage_spans(spans: &[(String, OtlpSpan)], parent: &OtlpSpan) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for (_, s) in spans
        .iter()
        .filter(|(_, s)| s.parent_span_id == parent.span_id)
    {
        assert_eq!(s.trace_id, parent.trace_id, "{}", s.name);
        assert_eq!(s.kind, OtlpSpanKind::Internal as i32);
        assert_eq!(attr_str(s, "stage"), Some(s.name.as_str()));
        let millis = attr_f64(s, "millis").unwrap_or_else(|| panic!("{} has no millis", s.name));
        // From `millis` before the stage reported to then, within the request's span.
        let took = (s.end_time_unix_nano - s.start_time_unix_nano) as f64 / 1e6;
        assert!(
            (took - millis).abs() < 0.01,
            "{}: {took} vs {millis}",
            s.name
        );
        assert!(s.start_time_unix_nano + 1_000_000 >= parent.start_time_unix_nano);
        assert!(s.end_time_unix_nano <= parent.end_time_unix_nano + 1_000_000);
        out.push((s.name.clone(), millis));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn assert_same_timings(mut want: Vec<(String, f64)>, got: &[(String, f64)]) {
    want.sort_by(|a, b| a.0.cmp(&b.0));
    let names = |v: &[(String, f64)]| v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&want), names(got));
    for ((n, a), (_, b)) in want.iter().zip(got) {
        assert!((a - b).abs() < 1e-3, "{n}: {a} vs {b}");
    }
}

const HTTP_TRACE: &str = "0af7651916cd43dd8448eb211c80319c";
const HTTP_PARENT: &str = "b7ad6b7169203331";
const GRPC_TRACE: &str = "4bf92f3577b34da6a3ce929d0e0e4736";
const GRPC_PARENT: &str = "00f067aa0ba902b7";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn traces_reach_the_otlp_collector_under_the_callers_traceparent_with_a_span_per_stage() {
    let (collector_addr, collector) = collector().await;
    let (_dir, keys) = key_file(&[(ALICE, "alice")]);
    let endpoint = format!("http://{collector_addr}");
    let (mut child, rx) = serve_binary(&[
        "--listen",
        "127.0.0.1:0",
        "--api-keys",
        keys.to_str().unwrap(),
        "--otlp-endpoint",
        &endpoint,
        "--otlp-service-name",
        "sc-test",
    ]);
    let exporting = next_log(&rx, "exporting traces over OTLP");
    assert_eq!(exporting["endpoint"], endpoint.as_str());
    let listening = next_log(&rx, "listening");
    let addr: SocketAddr = listening["addr"].as_str().unwrap().parse().unwrap();
    next_log(&rx, "ready");
    let auth = bearer(ALICE);

    // HTTP, with a traceparent and a tracestate.
    let tp = format!("00-{HTTP_TRACE}-{HTTP_PARENT}-01");
    let r = post_sdf(
        addr,
        "?resolution=32",
        sdf_file(&partial("lamp", 11)),
        &[
            ("accept", "application/json"),
            ("authorization", &auth),
            ("x-request-id", "otlp-http-1"),
            ("traceparent", &tp),
            ("tracestate", "vendor=7"),
        ],
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.error());
    assert_eq!(r.header("x-request-id"), "otlp-http-1");
    // The answer names the server span: same trace, a new span id.
    let http_echo = r.header("traceparent").to_string();
    assert_eq!(http_echo.len(), 55, "{http_echo}");
    assert!(
        http_echo.starts_with(&format!("00-{HTTP_TRACE}-")),
        "{http_echo}"
    );
    assert!(http_echo.ends_with("-01") && !http_echo.contains(HTTP_PARENT));
    assert_eq!(r.header("tracestate"), "vendor=7");
    let http_timings: Vec<(String, f64)> = r.json()["timings_ms"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(k, v)| *k != "total" && !v.is_null())
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
        .collect();
    assert!(http_timings.len() >= 4, "{http_timings:?}");

    // gRPC, with a traceparent in the metadata.
    let mut req = with_key(tsdf_request(&partial("chair", 3), res32()), ALICE);
    req.metadata_mut()
        .insert("x-request-id", "otlp-grpc-1".parse().unwrap());
    req.metadata_mut().insert(
        "traceparent",
        format!("00-{GRPC_TRACE}-{GRPC_PARENT}-01").parse().unwrap(),
    );
    let resp = grpc(addr).complete(req).await.unwrap();
    let grpc_echo = resp
        .metadata()
        .get("traceparent")
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(
        grpc_echo.starts_with(&format!("00-{GRPC_TRACE}-")),
        "{grpc_echo}"
    );
    let grpc_timings: Vec<(String, f64)> = resp
        .into_inner()
        .timings
        .iter()
        .map(|t| (t.stage.clone(), t.millis))
        .collect();

    // An invalid traceparent is ignored: the request succeeds in a trace of its own.
    let r = post_sdf(
        addr,
        "?resolution=32",
        sdf_file(&partial("lamp", 11)),
        &[
            ("authorization", &auth),
            ("x-request-id", "otlp-bad-1"),
            ("traceparent", "00-not-a-trace-01"),
        ],
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.error());
    let bad_echo = r.header("traceparent").to_string();
    // An error answer is traced too, and probes are not.
    let r = post_sdf(
        addr,
        "?resolution=48",
        sdf_file(&partial("lamp", 2)),
        &[("authorization", &auth), ("x-request-id", "otlp-422")],
    )
    .await;
    assert_eq!(r.status, 422);
    assert_eq!(get(addr, "/v2/health/ready").await.status, 200);

    // The last spans are flushed on SIGTERM.
    signal(&child, "-TERM");
    assert_eq!(child.wait().unwrap().code(), Some(0));
    let spans = collector.spans.lock().unwrap().clone();
    let request = |rid: &str| -> &OtlpSpan {
        let found: Vec<_> = spans
            .iter()
            .filter(|(_, s)| attr_str(s, "request_id") == Some(rid))
            .collect();
        assert_eq!(found.len(), 1, "request span {rid} in {spans:#?}");
        assert_eq!(found[0].0, "sc-test");
        &found[0].1
    };

    let h = request("otlp-http-1");
    assert_eq!(h.name, "POST /v1/complete");
    assert_eq!(h.kind, OtlpSpanKind::Server as i32);
    assert_eq!(hex_id(&h.trace_id), HTTP_TRACE);
    assert_eq!(hex_id(&h.parent_span_id), HTTP_PARENT);
    assert_eq!(
        http_echo,
        format!("00-{HTTP_TRACE}-{}-01", hex_id(&h.span_id))
    );
    assert_eq!(attr_str(h, "http.request.method"), Some("POST"));
    assert_eq!(attr_str(h, "http.route"), Some("/v1/complete"));
    assert_eq!(attr_i64(h, "http.response.status_code"), Some(200));
    assert_eq!(attr_str(h, "client"), Some("alice"));
    assert_same_timings(http_timings, &stage_spans(&spans, h));

    let g = request("otlp-grpc-1");
    assert_eq!(g.name, "shapecomplete.v1.ShapeCompletion/Complete");
    assert_eq!(g.kind, OtlpSpanKind::Server as i32);
    assert_eq!(hex_id(&g.trace_id), GRPC_TRACE);
    assert_eq!(hex_id(&g.parent_span_id), GRPC_PARENT);
    assert_eq!(
        grpc_echo,
        format!("00-{GRPC_TRACE}-{}-01", hex_id(&g.span_id))
    );
    assert_eq!(attr_str(g, "rpc.system"), Some("grpc"));
    assert_eq!(
        attr_str(g, "rpc.method"),
        Some("shapecomplete.v1.ShapeCompletion/Complete")
    );
    assert_eq!(attr_i64(g, "rpc.grpc.status_code"), Some(0));
    assert_eq!(attr_str(g, "client"), Some("alice"));
    let stages = stage_spans(&spans, g);
    assert!(stages.iter().any(|(n, _)| n == "predict"), "{stages:?}");
    assert_same_timings(grpc_timings, &stages);

    let b = request("otlp-bad-1");
    assert!(b.parent_span_id.is_empty(), "{b:?}");
    assert_ne!(hex_id(&b.trace_id), HTTP_TRACE);
    assert_eq!(
        bad_echo,
        format!("00-{}-{}-01", hex_id(&b.trace_id), hex_id(&b.span_id))
    );
    assert!(!stage_spans(&spans, b).is_empty());

    let e = request("otlp-422");
    assert_eq!(attr_i64(e, "http.response.status_code"), Some(422));
    assert!(stage_spans(&spans, e).is_empty());

    // Request spans and stage spans only: no probe, no tower-http span.
    let request_spans = spans
        .iter()
        .filter(|(_, s)| s.kind == OtlpSpanKind::Server as i32)
        .count();
    assert_eq!(request_spans, 4, "{spans:#?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreachable_otlp_collector_costs_requests_nothing_and_is_warned_about_once() {
    // A port nobody listens on.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let endpoint = format!("http://127.0.0.1:{port}");
    let (mut child, rx) = serve_binary(&["--listen", "127.0.0.1:0", "--otlp-endpoint", &endpoint]);
    let listening = next_log(&rx, "listening");
    let addr: SocketAddr = listening["addr"].as_str().unwrap().parse().unwrap();
    next_log(&rx, "ready");
    for i in 0..3 {
        let r = post_sdf(
            addr,
            "?resolution=32",
            sdf_file(&partial("lamp", 11)),
            &[("accept", "application/json")],
        )
        .await;
        assert_eq!(r.status, 200, "request {i}: {}", r.error());
        assert!(r.header("traceparent").starts_with("00-"));
    }
    signal(&child, "-TERM");
    let mut warnings = 0;
    let mut stopped = false;
    while let Ok(v) = rx.recv_timeout(Duration::from_secs(60)) {
        let m = v["message"].as_str().unwrap_or("");
        if m.starts_with("OTLP trace export failed") {
            assert_eq!(v["level"], "WARN");
            assert_eq!(v["endpoint"], endpoint.as_str());
            warnings += 1;
        }
        stopped |= m == "stopped";
    }
    assert!(stopped);
    assert_eq!(warnings, 1);
    assert_eq!(child.wait().unwrap().code(), Some(0));
}

/// Not a check: the cost of trace export on completion latency (docs/reliability.md,
/// "Tracing overhead"). Two servers from the same binary, one exporting to the
/// collector stub, one not, take `OTLP_BENCH_N` (default 40) requests each in
/// alternation; prints the medians and their ratio.
///
///     cargo test --locked --features train --test server measure_otlp_overhead -- --ignored --nocapture
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn measure_otlp_overhead() {
    let n: usize = std::env::var("OTLP_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let (collector_addr, collector) = collector().await;
    let endpoint = format!("http://{collector_addr}");
    let (mut plain, plain_rx) = serve_binary(&["--listen", "127.0.0.1:0"]);
    let (mut traced, traced_rx) =
        serve_binary(&["--listen", "127.0.0.1:0", "--otlp-endpoint", &endpoint]);
    let mut addrs = Vec::new();
    for rx in [&plain_rx, &traced_rx] {
        let l = next_log(rx, "listening");
        addrs.push(l["addr"].as_str().unwrap().parse::<SocketAddr>().unwrap());
        next_log(rx, "ready");
    }
    let body = sdf_file(&partial("lamp", 11));
    let mut ms = [Vec::new(), Vec::new()];
    for round in 0..n + 3 {
        // Alternate which server goes first; the first 3 rounds warm up.
        let order = if round % 2 == 0 { [0, 1] } else { [1, 0] };
        for i in order {
            let r = post_sdf(addrs[i], "?resolution=32", body.clone(), &[]).await;
            assert_eq!(r.status, 200);
            if round >= 3 {
                ms[i].push(r.elapsed.as_secs_f64() * 1e3);
            }
        }
    }
    for child in [&plain, &traced] {
        signal(child, "-TERM");
    }
    assert_eq!(plain.wait().unwrap().code(), Some(0));
    assert_eq!(traced.wait().unwrap().code(), Some(0));
    let spans = collector.spans.lock().unwrap().len();
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() * 9 / 10])
    };
    let (p50_plain, p90_plain) = stats(&mut ms[0]);
    let (p50_traced, p90_traced) = stats(&mut ms[1]);
    println!(
        "OTLP overhead, {n} requests each (resolution 32, .sdf body, alternating): \
         without export p50 {p50_plain:.2} ms p90 {p90_plain:.2} ms; with export p50 \
         {p50_traced:.2} ms p90 {p90_traced:.2} ms; ratio of medians {:.3}; spans \
         received {spans}",
        p50_traced / p50_plain
    );
}

// ================================================================ colour

/// A colour image of the small intrinsics' size: red = u, green = v, blue 128.
fn color_png(w: usize, h: usize) -> Vec<u8> {
    let rgb = (0..w * h)
        .flat_map(|i| [(i % w) as u8, (i / w) as u8, 128])
        .collect();
    shapecomplete::capture::color::encode_color_png(&shapecomplete::scan::ColorImage {
        width: w,
        height: h,
        rgb,
    })
}

#[tokio::test]
async fn colour_frames_come_back_coloured_and_bad_colour_names_the_field() {
    let addr = shared();
    let frames = render_frames("chair", 3);
    let i = small_intrinsics();
    let png = color_png(i.width, i.height);
    let coloured = |v: &mut serde_json::Value| {
        for f in v["frames"]["frames"].as_array_mut().unwrap() {
            f["color_base64"] = b64(&png).into();
        }
    };
    let mut v = frames_json(&frames, true, "");
    coloured(&mut v);
    v["options"] = serde_json::json!({"resolution": 32, "format": "ply"});
    let r = post_json(addr, &v).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    let mesh = ply_mesh(&unb64(j["mesh"]["data_base64"].as_str().unwrap()));
    assert_eq!(mesh.colors.len(), mesh.vertex_count());
    let c = &j["color"];
    let total: u64 = ["seen_vertices", "carried_vertices", "grey_vertices"]
        .iter()
        .map(|k| c[k].as_u64().unwrap())
        .sum();
    assert_eq!(total as usize, mesh.vertex_count(), "{c}");
    assert!(c["seen_vertices"].as_u64().unwrap() > 0, "{c}");
    // Every seen colour's blue is the image's 128.
    assert!(mesh.colors.iter().any(|c| c[2] == 128));
    // Without colour the answer has no `color` and the mesh no colours.
    let mut plain = frames_json(&frames, true, "");
    plain["options"] = v["options"].clone();
    let r = post_json(addr, &plain).await;
    assert_eq!(r.status, 200);
    assert!(r.json().get("color").is_none());
    let mesh = ply_mesh(&unb64(r.json()["mesh"]["data_base64"].as_str().unwrap()));
    assert!(mesh.colors.is_empty());

    // Bad colour: (edit, status, error prefix).
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(Edit, u16, &str)> = vec![
        (
            Box::new(|v| v["frames"]["frames"][1]["color_base64"] = b64(b"not an image").into()),
            400,
            "frames.frames[1].color_base64: neither a PNG nor a JPEG",
        ),
        (
            Box::new(|v| v["frames"]["frames"][2]["color_base64"] = "***".into()),
            400,
            "frames.frames[2].color_base64: not valid base64",
        ),
        (
            Box::new(|v| v["frames"]["frames"][0]["color_base64"] = b64(&color_png(80, 60)).into()),
            422,
            "frames.frames[0].color_base64: the image is 80×60",
        ),
        (
            Box::new(|v| {
                v["frames"]["frames"][1]
                    .as_object_mut()
                    .unwrap()
                    .remove("color_base64");
            }),
            422,
            "frames.frames[1].color_base64: missing: 2 of the 3 frames",
        ),
        (
            Box::new(
                |v| v["frames"]["color_intrinsics"] = serde_json::json!({"width": 80, "height": 60, "fx": 0, "fy": 70, "cx": 40, "cy": 30}),
            ),
            422,
            "frames.color_intrinsics.fx",
        ),
        (
            Box::new(|v| v["frames"]["depth_to_color"] = serde_json::json!([1, 0, 0])),
            422,
            "frames.depth_to_color: must have 16 values",
        ),
    ];
    for (edit, status, prefix) in cases {
        let mut v = frames_json(&frames, true, "");
        coloured(&mut v);
        edit(&mut v);
        let r = post_json(addr, &v).await;
        assert_eq!(
            r.status,
            status,
            "{prefix}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert!(r.error().starts_with(prefix), "{prefix}: {}", r.error());
    }
    // A colour camera named, but no colour sent.
    let mut v = frames_json(&frames, true, "");
    v["frames"]["depth_to_color"] = serde_json::json!(Pose::identity().to_row_major());
    let r = post_json(addr, &v).await;
    assert_eq!(r.status, 422);
    assert!(
        r.error()
            .starts_with("frames.color_intrinsics: a colour camera"),
        "{}",
        r.error()
    );

    // gRPC: the same fields, INVALID_ARGUMENT naming them; a good request is coloured.
    let mut c = grpc(addr);
    let request = |frames_pb: Vec<pb::DepthFrame>| pb::CompleteRequest {
        scan: Some(complete_request::Scan::Frames(pb::Frames {
            header: Some(header_pb(true)),
            frames: frames_pb,
        })),
        options: Some(pb::Options {
            format: pb::MeshFormat::Ply as i32,
            ..res32()
        }),
        ..Default::default()
    };
    let with_color = |k: usize, bytes: Vec<u8>| {
        let mut f = frame_pb(&frames[k].0, &frames[k].1, k % 2 == 0);
        f.color = bytes;
        f
    };
    let good: Vec<pb::DepthFrame> = (0..3).map(|k| with_color(k, png.clone())).collect();
    let answer = c
        .complete(request(good.clone()))
        .await
        .unwrap()
        .into_inner();
    let colors = answer.color.expect("a colour report");
    let mesh = ply_mesh(&answer.mesh.unwrap().data);
    assert_eq!(
        (colors.seen_vertices + colors.carried_vertices + colors.grey_vertices) as usize,
        mesh.vertex_count()
    );
    assert_eq!(mesh.colors.len(), mesh.vertex_count());
    let mut bad = good.clone();
    bad[2].color = b"GIF89a".to_vec();
    assert_invalid(
        c.complete(request(bad)).await,
        "frames.frames[2].color: neither",
    );
    let mut some = good.clone();
    some[0].color.clear();
    assert_invalid(
        c.complete(request(some)).await,
        "frames.frames[0].color: missing",
    );
    let mut wrong = good;
    wrong[1].color = color_png(80, 60);
    assert_invalid(
        c.complete(request(wrong)).await,
        "frames.frames[1].color: the image is 80×60",
    );
}
