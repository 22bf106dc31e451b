//! The gRPC API (tonic, `proto/shapecomplete/v1/shapecomplete.proto`), with the gRPC
//! health service and server reflection (v1 and v1alpha), as axum routes on the HTTP
//! port. Imports the server's `state`, `error` and `observability`, and the library
//! types its messages decode into.

use std::convert::Infallible;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use axum::Router;
use axum::response::{IntoResponse, Response};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::server::NamedService;
use tonic::{Request, Status, Streaming};
use tonic_health::server::HealthReporter;
use tower::{Service, ServiceExt};
use tower_http::catch_panic::CatchPanicLayer;

use super::decode::{
    DepthImage, EmptyMode, EncodedMesh, FramesSpec, Fusion, RawFrame, check_frame_count,
    frame_from_box, parse_sdf_file, parse_up, partial_scan, tsdf_from_le_bytes, tsdf_from_values,
};
use super::job::{Job, Outcome, ProgressEvent, ScanInput, execute};
use super::pb::shape_completion_server::{ShapeCompletion, ShapeCompletionServer};
use super::pb::{self, complete_request, depth_frame, frames_message, progress};
use super::wire::OptionsJson;
use crate::capture::{CameraConvention, FloorMode};
use crate::mesh::MeshFormat;
use crate::pipeline::{CompletionOptions, MAX_K};
use crate::scan::Intrinsics;
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, request_id};
use crate::server::state::{
    AppState, TEST_DELAY_HEADER, TEST_PANIC_HEADER, panic_message, test_delay,
};

/// The gRPC service name (also the health service name).
pub(crate) const SERVICE_NAME: &str = <ShapeCompletionServer<Completion> as NamedService>::NAME;

/// The gRPC health service (as routes for [`router`]) and its reporter.
pub(crate) fn health() -> (HealthReporter, Router) {
    let (reporter, service) = tonic_health::server::health_reporter();
    (reporter, add(Router::new(), service))
}

/// The gRPC routes: the completion service, `health` (from [`health`]), reflection v1
/// and v1alpha. A panic in a handler becomes an INTERNAL status.
pub(crate) fn router(state: Arc<AppState>, health: Router) -> anyhow::Result<Router> {
    let limit = state.config.body_limit_bytes;
    let completion = ShapeCompletionServer::new(Completion { state })
        .max_decoding_message_size(limit)
        .max_encoding_message_size(usize::MAX);
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    let v1 = reflection().build_v1()?;
    let v1alpha = reflection().build_v1alpha()?;
    let r = Router::new();
    let r = add(r, completion);
    let r = r.merge(health);
    let r = add(r, v1);
    let r = add(r, v1alpha);
    Ok(r.layer(CatchPanicLayer::custom(panic_response))
        .layer(axum::middleware::map_response(
            oversized_is_resource_exhausted,
        )))
}

/// Routes `/<service>/*` to a tonic service (as `tonic::service::Routes` does, without
/// its catch-all fallback, so unknown HTTP paths still get the HTTP 404).
fn add<S>(router: Router, svc: S) -> Router
where
    S: Service<axum::http::Request<tonic::body::Body>, Error = Infallible>
        + NamedService
        + Clone
        + Send
        + Sync
        + 'static,
    S::Response: IntoResponse,
    S::Future: Send + 'static,
{
    router.route_service(
        &format!("/{}/{{*rest}}", S::NAME),
        svc.map_request(|req: axum::http::Request<axum::body::Body>| {
            req.map(tonic::body::Body::new)
        }),
    )
}

fn panic_response(err: Box<dyn std::any::Any + Send + 'static>) -> Response {
    let what = panic_message(err.as_ref());
    tracing::error!(panic = %what, "a gRPC handler panicked");
    ApiError::internal("internal error: the request handler panicked (see the server log)")
        .into_grpc_response()
}

/// Parses a `grpc-timeout` header value (`<digits><H|M|S|m|u|n>`).
pub(crate) fn parse_grpc_timeout(v: &str) -> Option<Duration> {
    let (digits, unit) = v.split_at(v.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let n: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(n * 3600),
        "M" => Duration::from_secs(n * 60),
        "S" => Duration::from_secs(n),
        "m" => Duration::from_millis(n),
        "u" => Duration::from_micros(n),
        "n" => Duration::from_nanos(n),
        _ => return None,
    })
}

/// The implementation of `shapecomplete.v1.ShapeCompletion`.
#[derive(Clone)]
pub(crate) struct Completion {
    state: Arc<AppState>,
}

impl std::fmt::Debug for Completion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Completion").finish_non_exhaustive()
    }
}

/// A call in progress: its start, deadline and route for the metrics.
struct Call {
    t0: Instant,
    deadline: Instant,
    route: &'static str,
    /// Test hook delay (see [`TEST_DELAY_HEADER`]).
    delay: Duration,
}

impl Call {
    fn new<T>(state: &AppState, req: &Request<T>, route: &'static str) -> Self {
        let t0 = Instant::now();
        let mut limit = state.config.timeout;
        if let Some(client) = req
            .metadata()
            .get("grpc-timeout")
            .and_then(|v| v.to_str().ok())
            .and_then(parse_grpc_timeout)
        {
            limit = limit.min(client);
        }
        if state.config.test_hooks && req.metadata().contains_key(TEST_PANIC_HEADER) {
            panic!("test panic requested with the {TEST_PANIC_HEADER} metadata");
        }
        let delay = test_delay(
            &state.config,
            req.metadata()
                .get(TEST_DELAY_HEADER)
                .and_then(|v| v.to_str().ok()),
        );
        Call {
            t0,
            deadline: t0 + limit,
            route,
            delay,
        }
    }

    fn finish<T>(&self, r: Result<T, ApiError>) -> Result<T, Status> {
        let code = match &r {
            Ok(_) => tonic::Code::Ok,
            Err(e) => e.grpc_code(),
        };
        request_id::record_grpc_code(code);
        prometheus::record_request(
            "grpc",
            self.route.to_string(),
            format!("{code:?}"),
            self.t0.elapsed(),
        );
        r.map_err(|e| {
            if e.kind == ErrorKind::Internal {
                tracing::error!(route = self.route, error = %e.message, "gRPC call failed");
            }
            e.to_status()
        })
    }

    fn total_ms(&self) -> f64 {
        self.t0.elapsed().as_secs_f64() * 1e3
    }
}

fn options_from_proto(
    o: Option<pb::Options>,
    path: &str,
) -> Result<(CompletionOptions, MeshFormat), ApiError> {
    let o = o.unwrap_or_default();
    let format = match pb::MeshFormat::try_from(o.format) {
        Ok(pb::MeshFormat::Unspecified | pb::MeshFormat::Ply) => "ply",
        Ok(pb::MeshFormat::Obj) => "obj",
        Ok(pb::MeshFormat::Glb) => "glb",
        Ok(pb::MeshFormat::Usdz) => "usdz",
        Err(_) => {
            return Err(
                ApiError::invalid(format!("unknown mesh format {}", o.format))
                    .at(&format!("{path}.format")),
            );
        }
    };
    OptionsJson {
        format: Some(format.to_string()),
        resolution: (o.resolution != 0).then_some(o.resolution as usize),
        include_coarse: Some(o.include_coarse),
        include_neighbours: Some(o.include_neighbours),
        include_input: Some(o.include_input),
        k: (o.k != 0).then_some(o.k as usize),
        max_triangles: (o.max_triangles != 0).then_some(o.max_triangles as usize),
        max_simplify_error: (o.max_simplify_error != 0.0).then_some(o.max_simplify_error),
    }
    .resolve(path)
}

fn spec_from_header(h: Option<pb::FramesHeader>, path: &str) -> Result<FramesSpec, ApiError> {
    let h = h.ok_or_else(|| ApiError::invalid("required").at(path))?;
    let i = h
        .intrinsics
        .ok_or_else(|| ApiError::invalid("required").at(&format!("{path}.intrinsics")))?;
    let intrinsics = Intrinsics {
        width: i.width as usize,
        height: i.height as usize,
        fx: i.fx,
        fy: i.fy,
        cx: i.cx,
        cy: i.cy,
    };
    let empty = match pb::EmptyPixels::try_from(h.empty_pixels) {
        Ok(pb::EmptyPixels::Unspecified | pb::EmptyPixels::Auto) => EmptyMode::Auto,
        Ok(pb::EmptyPixels::Unknown) => EmptyMode::Unknown,
        Ok(pb::EmptyPixels::Free) => EmptyMode::Free,
        Err(_) => {
            return Err(
                ApiError::invalid(format!("unknown value {}", h.empty_pixels))
                    .at(&format!("{path}.empty_pixels")),
            );
        }
    };
    let mut spec = FramesSpec::new(
        intrinsics,
        (h.depth_scale != 0.0).then_some(h.depth_scale),
        (h.depth_max != 0.0).then_some(h.depth_max),
        h.r#box
            .as_ref()
            .map(|b| (b.origin.as_slice(), b.size.as_slice())),
        empty,
        path,
    )?;
    spec.convention = match pb::CameraConvention::try_from(h.camera_convention) {
        Ok(pb::CameraConvention::Unspecified | pb::CameraConvention::Opencv) => {
            CameraConvention::OpenCv
        }
        Ok(pb::CameraConvention::Opengl) => CameraConvention::OpenGl,
        Err(_) => {
            return Err(
                ApiError::invalid(format!("unknown value {}", h.camera_convention))
                    .at(&format!("{path}.camera_convention")),
            );
        }
    };
    if !h.up.is_empty() {
        spec.up = parse_up(&h.up, &format!("{path}.up"))?;
    }
    spec.floor = floor_mode(h.floor, &format!("{path}.floor"))?;
    let color_intrinsics = h.color_intrinsics.map(|i| Intrinsics {
        width: i.width as usize,
        height: i.height as usize,
        fx: i.fx,
        fy: i.fy,
        cx: i.cx,
        cy: i.cy,
    });
    let depth_to_color = (!h.depth_to_color.is_empty()).then_some(h.depth_to_color.as_slice());
    spec.set_color_camera(color_intrinsics, depth_to_color)?;
    Ok(spec)
}

fn floor_mode(value: i32, path: &str) -> Result<FloorMode, ApiError> {
    match pb::FloorMode::try_from(value) {
        Ok(pb::FloorMode::Unspecified | pb::FloorMode::Remove) => Ok(FloorMode::Remove),
        Ok(pb::FloorMode::Keep) => Ok(FloorMode::Keep),
        Err(_) => Err(ApiError::invalid(format!("unknown value {value}")).at(path)),
    }
}

pub(crate) fn raw_frame(f: pb::DepthFrame, path: String) -> Result<RawFrame, ApiError> {
    let (image, depth_field) = match f.depth {
        Some(depth_frame::Depth::DepthPng(b)) => (DepthImage::Png(b), "depth_png"),
        Some(depth_frame::Depth::DepthU16(b)) => (DepthImage::U16Le(b), "depth_u16"),
        Some(depth_frame::Depth::DepthF32(b)) => (DepthImage::F32Le(b), "depth_f32"),
        None => {
            return Err(ApiError::invalid("give depth_png, depth_u16 or depth_f32").at(&path));
        }
    };
    Ok(RawFrame {
        image,
        pose: f.pose,
        path,
        depth_field,
        color: (!f.color.is_empty()).then_some(f.color),
        color_field: "color",
    })
}

/// Decodes a `CompleteRequest` into a job.
pub(crate) fn job_from_proto(req: pb::CompleteRequest, max_frames: usize) -> Result<Job, ApiError> {
    let (options, format) = options_from_proto(req.options, "options")?;
    let input = match req.scan {
        Some(complete_request::Scan::Tsdf(t)) => {
            let dims: Vec<usize> = t.dims.iter().map(|&d| d as usize).collect();
            let grid = match (t.values.is_empty(), t.data.is_empty()) {
                (false, true) => tsdf_from_values(&dims, t.values, "tsdf", "values")?,
                (true, false) => tsdf_from_le_bytes(&dims, &t.data, "tsdf", "data")?,
                (false, false) => {
                    return Err(ApiError::invalid("give values or data, not both").at("tsdf"));
                }
                (true, true) => return Err(ApiError::invalid("give values or data").at("tsdf")),
            };
            let frame = match &t.r#box {
                Some(b) => Some(frame_from_box(&b.origin, &b.size, "tsdf.box")?),
                None => None,
            };
            ScanInput::Scan {
                scan: partial_scan(grid, frame, "tsdf")?,
                floor: floor_mode(req.floor, "floor")?,
            }
        }
        Some(complete_request::Scan::SdfFile(bytes)) => ScanInput::Scan {
            scan: partial_scan(parse_sdf_file(&bytes, "sdf_file")?, None, "sdf_file")?,
            floor: floor_mode(req.floor, "floor")?,
        },
        Some(complete_request::Scan::Frames(f)) => {
            if req.floor != pb::FloorMode::Unspecified as i32 {
                return Err(ApiError::invalid(
                    "applies to tsdf and sdf_file scans; set frames.header.floor for depth frames",
                )
                .at("floor"));
            }
            let spec = spec_from_header(f.header, "frames.header")?;
            super::decode::check_frame_count(f.frames.len(), max_frames, "frames.frames")?;
            let frames = f
                .frames
                .into_iter()
                .enumerate()
                .map(|(n, fr)| raw_frame(fr, format!("frames.frames[{n}]")))
                .collect::<Result<Vec<_>, _>>()?;
            ScanInput::Frames {
                spec,
                frames,
                path: "frames.frames".into(),
            }
        }
        None => {
            return Err(ApiError::invalid("give tsdf, sdf_file or frames").at("scan"));
        }
    };
    Ok(Job {
        input,
        options,
        format,
    })
}

/// Decodes the start message of a `CompleteFrames` stream: the options and the frames'
/// spec, whose box is required (streamed frames are fused as they arrive).
pub(crate) fn stream_start(
    start: pb::FramesStart,
) -> Result<(CompletionOptions, MeshFormat, FramesSpec), ApiError> {
    let (options, format) = options_from_proto(start.options, "start.options")?;
    let spec = spec_from_header(start.header, "start.header")?;
    if spec.world_box.is_none() {
        return Err(ApiError::invalid(
            "required for streamed frames (they are fused as they arrive); \
             Complete with frames can estimate it",
        )
        .at("start.header.box"));
    }
    Ok((options, format, spec))
}

fn mesh_to_proto(m: &EncodedMesh) -> pb::EncodedMesh {
    let format = match m.format {
        MeshFormat::Ply => pb::MeshFormat::Ply,
        MeshFormat::Obj => pb::MeshFormat::Obj,
        MeshFormat::Glb => pb::MeshFormat::Glb,
        MeshFormat::Usdz => pb::MeshFormat::Usdz,
        MeshFormat::Off | MeshFormat::Stl => unreachable!("meshes are encoded in output formats"),
    };
    pb::EncodedMesh {
        format: format as i32,
        content_type: m.format.content_type().to_string(),
        data: m.data.clone(),
        vertices: m.vertices as u32,
        triangles: m.triangles as u32,
    }
}

fn response_to_proto(o: &Outcome, total_ms: f64) -> pb::CompleteResponse {
    pb::CompleteResponse {
        resolution: o.resolution as u32,
        mesh: Some(mesh_to_proto(&o.mesh)),
        coarse_mesh: o.coarse_mesh.as_ref().map(mesh_to_proto),
        input_mesh: o.input_mesh.as_ref().map(mesh_to_proto),
        class_name: o.class.clone(),
        class_probabilities: o
            .class_probabilities
            .iter()
            .map(|(c, p)| pb::ClassProbability {
                class_name: c.clone(),
                probability: *p,
            })
            .collect(),
        timings: o
            .timings
            .iter()
            .map(|(s, ms)| pb::StageTiming {
                stage: s.to_string(),
                millis: *ms,
            })
            .collect(),
        neighbours: o
            .neighbours
            .iter()
            .map(|n| pb::Neighbour {
                index: n.index as u32,
                id: n.id.clone(),
                class_name: n.class.clone(),
                distance: n.distance,
                mesh: n.mesh.as_ref().map(mesh_to_proto),
            })
            .collect(),
        total_millis: total_ms,
        known_voxels: o.known_voxels as u32,
        frames: o.frames as u32,
        floor_removed: o.floor.is_some(),
        floor: o.floor.map(|f| pb::FloorReport {
            normal: f.normal.to_vec(),
            offset: f.offset,
            tolerance: f.tolerance,
            removed_points: f.removed_points as u32,
            height: f.height,
            changed_voxels: f.changed_voxels as u32,
        }),
        estimated_box: o.estimated_box.map(|b| pb::WorldBox {
            origin: b.origin.to_vec(),
            size: b.size.to_vec(),
        }),
        simplification: o.simplification.map(|r| pb::Simplification {
            max_triangles: r.max_triangles as u32,
            max_error: r.max_error,
            triangles_before: r.triangles_before as u32,
            triangles_after: r.triangles_after as u32,
            vertices_before: r.vertices_before as u32,
            vertices_after: r.vertices_after as u32,
            error: r.error,
            error_absolute: r.error_absolute,
            reached: r.reached,
        }),
        empty_pixels: o.empty.map(|d| pb::EmptyPixelsDecision {
            requested: empty_to_proto(d.requested) as i32,
            applied: empty_to_proto(d.applied) as i32,
            background_share: d.background_share,
            floor: d.floor,
        }),
        weak_observations: o
            .weak
            .iter()
            .map(|w| pb::WeakObservations {
                level: w.level as u32,
                components: w.components as u32,
                voxels: w.voxels as u32,
            })
            .collect(),
        color: o.color.map(|c| pb::VertexColors {
            seen_vertices: c.seen as u32,
            carried_vertices: c.carried as u32,
            grey_vertices: c.grey as u32,
        }),
    }
}

fn empty_to_proto(m: EmptyMode) -> pb::EmptyPixels {
    match m {
        EmptyMode::Auto => pb::EmptyPixels::Auto,
        EmptyMode::Unknown => pb::EmptyPixels::Unknown,
        EmptyMode::Free => pb::EmptyPixels::Free,
    }
}

fn progress_to_proto(e: ProgressEvent) -> pb::Progress {
    let event = match e {
        ProgressEvent::Fused {
            frames,
            known_voxels,
            millis,
        } => progress::Event::Fused(pb::Fused {
            frames: frames as u32,
            known_voxels: known_voxels as u32,
            millis,
        }),
        ProgressEvent::Stage { name, millis } => progress::Event::Stage(pb::StageTiming {
            stage: name.to_string(),
            millis,
        }),
    };
    pb::Progress { event: Some(event) }
}

fn stream_error(status: Status, n: usize) -> ApiError {
    // tonic reports a message over the size limit as OUT_OF_RANGE; it is a
    // RESOURCE_EXHAUSTED in the gRPC status-code spec.
    let kind = if status.code() == tonic::Code::OutOfRange {
        ErrorKind::TooLarge
    } else {
        ErrorKind::Malformed
    };
    ApiError::new(
        kind,
        format!("message {n}: the stream failed: {}", status.message()),
    )
}

/// tonic answers a unary request message over `max_decoding_message_size` with
/// OUT_OF_RANGE before any handler runs (a trailers-only response); the gRPC
/// status-code spec, grpc-go and grpc-java say RESOURCE_EXHAUSTED for it, as this
/// server does for a too-large HTTP body (413) and for streamed messages.
async fn oversized_is_resource_exhausted(
    mut resp: axum::response::Response,
) -> axum::response::Response {
    if is_oversized_message_status(resp.headers()) {
        resp.headers_mut()
            .insert("grpc-status", axum::http::HeaderValue::from_static("8"));
    }
    resp
}

/// Whether `headers` carry tonic's "decoded message length too large" OUT_OF_RANGE.
fn is_oversized_message_status(headers: &axum::http::HeaderMap) -> bool {
    let code = headers.get("grpc-status").map(|v| v.as_bytes());
    let message = headers
        .get("grpc-message")
        .map(|v| v.as_bytes())
        .unwrap_or_default();
    // grpc-message is percent-encoded (tonic encodes spaces as %20).
    let text = String::from_utf8_lossy(message).replace("%20", " ");
    code == Some(b"11") && text.contains("decoded message length too large")
}

impl Completion {
    /// The body of `CompleteFrames`: reads the stream and fuses its frames in order.
    ///
    /// A frame is fused as it arrives when a running slot is free at that moment
    /// ([`crate::server::security::limits::Admission::try_slot`]); otherwise it waits, as received, until
    /// the next free slot or the end of the stream, and the end fuses what is left and
    /// runs the completion in one slot. So a stream on a busy server queues for a slot
    /// once, like an HTTP request of the same frames, instead of once per frame, and a
    /// slow client never holds a slot while the server waits for its next frame. The
    /// frames waiting are bounded by the body limit: past it, the stream waits for a
    /// slot to fuse them before it reads on.
    async fn frames_stream(
        &self,
        mut stream: Streaming<pb::FramesMessage>,
        call: &Call,
    ) -> Result<pb::CompleteResponse, ApiError> {
        let state = &self.state;
        state.completer()?;
        let admission = state.admit()?;
        let max_frames = state.config.max_frames;
        let pending_limit = state.config.body_limit_bytes;
        let cancel = Arc::new(AtomicBool::new(false));
        let body = async {
            let first = stream
                .message()
                .await
                .map_err(|s| stream_error(s, 0))?
                .ok_or_else(|| ApiError::invalid("the stream ended before its start message"))?;
            let start = match first.message {
                Some(frames_message::Message::Start(s)) => s,
                _ => {
                    return Err(ApiError::invalid(
                        "message 0: the first message must be start (header and options)",
                    ));
                }
            };
            let (options, format, spec) = stream_start(start)?;
            let mut fusion = Fusion::new(spec, max_frames)?;
            let mut pending: Vec<RawFrame> = Vec::new();
            let mut pending_bytes = 0usize;
            let mut n = 0usize;
            while let Some(msg) = stream.message().await.map_err(|s| stream_error(s, n + 1))? {
                n += 1;
                let f = match msg.message {
                    Some(frames_message::Message::Frame(f)) => f,
                    Some(frames_message::Message::Start(_)) => {
                        return Err(ApiError::invalid(format!(
                            "message {n}: start may only be the first message"
                        )));
                    }
                    None => return Err(ApiError::invalid(format!("message {n}: empty"))),
                };
                let raw = raw_frame(f, format!("frame[{}]", n - 1))?;
                // Counted as received, so frames waiting for a slot are bounded too.
                check_frame_count(n, max_frames, &raw.path)?;
                pending_bytes += raw.image.len();
                pending.push(raw);
                let slot = match admission.try_slot() {
                    Some(slot) => slot,
                    None if pending_bytes > pending_limit => admission.slot().await,
                    None => continue,
                };
                let frames = std::mem::take(&mut pending);
                pending_bytes = 0;
                fusion = state
                    .blocking_in(slot, move |_| {
                        for raw in &frames {
                            fusion.add(raw)?;
                        }
                        Ok(fusion)
                    })
                    .await?;
            }
            let flag = cancel.clone();
            state
                .blocking(&admission, move |completer| {
                    for raw in &pending {
                        fusion.add(raw)?;
                    }
                    let job = Job {
                        input: ScanInput::Fused(fusion.finish()?),
                        options,
                        format,
                    };
                    execute(completer, job, max_frames, &flag, &mut |_| {})
                })
                .await
        };
        let outcome = state.with_deadline(call.deadline, &cancel, body).await?;
        Ok(response_to_proto(&outcome, call.total_ms()))
    }
}

type ProgressStream = Pin<Box<dyn Stream<Item = Result<pb::Progress, Status>> + Send>>;

#[tonic::async_trait]
impl ShapeCompletion for Completion {
    async fn complete(
        &self,
        request: Request<pb::CompleteRequest>,
    ) -> Result<tonic::Response<pb::CompleteResponse>, Status> {
        let call = Call::new(
            &self.state,
            &request,
            "/shapecomplete.v1.ShapeCompletion/Complete",
        );
        let req = request.into_inner();
        let max_frames = self.state.config.max_frames;
        let delay = call.delay;
        let r = self
            .state
            .run(call.deadline, move |completer, cancel| {
                std::thread::sleep(delay);
                let job = job_from_proto(req, max_frames)?;
                execute(completer, job, max_frames, cancel, &mut |_| {})
            })
            .await
            .map(|o| tonic::Response::new(response_to_proto(&o, call.total_ms())));
        call.finish(r)
    }

    async fn complete_frames(
        &self,
        request: Request<Streaming<pb::FramesMessage>>,
    ) -> Result<tonic::Response<pb::CompleteResponse>, Status> {
        let call = Call::new(
            &self.state,
            &request,
            "/shapecomplete.v1.ShapeCompletion/CompleteFrames",
        );
        let r = self.frames_stream(request.into_inner(), &call).await;
        call.finish(r.map(tonic::Response::new))
    }

    type CompleteWithProgressStream = ProgressStream;

    async fn complete_with_progress(
        &self,
        request: Request<pb::CompleteRequest>,
    ) -> Result<tonic::Response<Self::CompleteWithProgressStream>, Status> {
        let call = Call::new(
            &self.state,
            &request,
            "/shapecomplete.v1.ShapeCompletion/CompleteWithProgress",
        );
        if let Err(e) = self.state.completer() {
            return call.finish(Err(e));
        }
        let req = request.into_inner();
        let max_frames = self.state.config.max_frames;
        let (tx, rx) = tokio::sync::mpsc::channel::<Result<pb::Progress, Status>>(16);
        let state = self.state.clone();
        tokio::spawn(async move {
            let events = tx.clone();
            let r = state
                .run(call.deadline, move |completer, cancel| {
                    let job = job_from_proto(req, max_frames)?;
                    execute(completer, job, max_frames, cancel, &mut |e| {
                        // A client that went away just stops hearing.
                        let _ = events.blocking_send(Ok(progress_to_proto(e)));
                    })
                })
                .await
                .map(|o| pb::Progress {
                    event: Some(progress::Event::Result(response_to_proto(
                        &o,
                        call.total_ms(),
                    ))),
                });
            let last = call.finish(r);
            let _ = tx.send(last).await;
        });
        Ok(tonic::Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn get_info(
        &self,
        request: Request<pb::GetInfoRequest>,
    ) -> Result<tonic::Response<pb::ServerInfo>, Status> {
        let call = Call::new(
            &self.state,
            &request,
            "/shapecomplete.v1.ShapeCompletion/GetInfo",
        );
        let r = self.state.completer().map(|completer| {
            let info = completer.info();
            let c = &self.state.config;
            tonic::Response::new(pb::ServerInfo {
                classes: info.classes.clone(),
                resolutions: info.resolutions.iter().map(|&r| r as u32).collect(),
                database_shapes: info.database_shapes as u32,
                epn: info.epn.clone().into_iter().collect(),
                classifier: info.classifier.clone().into_iter().collect(),
                max_message_bytes: c.body_limit_bytes as u64,
                max_frames: c.max_frames as u32,
                max_k: MAX_K as u32,
                max_concurrent: c.max_concurrent as u32,
                queue: c.queue as u32,
                timeout_secs: c.timeout.as_secs_f64(),
            })
        });
        call.finish(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grpc_timeouts() {
        assert_eq!(parse_grpc_timeout("5S"), Some(Duration::from_secs(5)));
        assert_eq!(parse_grpc_timeout("250m"), Some(Duration::from_millis(250)));
        assert_eq!(parse_grpc_timeout("2M"), Some(Duration::from_secs(120)));
        assert_eq!(parse_grpc_timeout("1H"), Some(Duration::from_secs(3600)));
        assert_eq!(parse_grpc_timeout("7u"), Some(Duration::from_micros(7)));
        assert_eq!(parse_grpc_timeout("S"), None);
        assert_eq!(parse_grpc_timeout("123456789S"), None);
        assert_eq!(parse_grpc_timeout("5x"), None);
        assert_eq!(parse_grpc_timeout(""), None);
    }

    #[test]
    fn proto_requests_decode_with_paths() {
        let e = job_from_proto(pb::CompleteRequest::default(), 4).unwrap_err();
        assert!(e.message.starts_with("scan: give"), "{e}");
        let req = pb::CompleteRequest {
            scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
                dims: vec![32, 32, 32],
                values: vec![1.0; 32 * 32 * 32],
                ..Default::default()
            })),
            options: Some(pb::Options {
                resolution: 64,
                format: pb::MeshFormat::Glb as i32,
                ..Default::default()
            }),
            ..Default::default()
        };
        let job = job_from_proto(req.clone(), 4).unwrap();
        assert_eq!((job.options.resolution, job.options.k), (64, 3));
        assert_eq!(job.format, MeshFormat::Glb);
        let mut bad = req.clone();
        bad.options.as_mut().unwrap().format = 9;
        assert!(
            job_from_proto(bad, 4)
                .unwrap_err()
                .message
                .starts_with("options.format:")
        );
        let mut bad = req.clone();
        bad.options.as_mut().unwrap().max_triangles = 5;
        assert!(
            job_from_proto(bad, 4)
                .unwrap_err()
                .message
                .starts_with("options.max_triangles: must be between 12")
        );
        let mut small = req.clone();
        small.options.as_mut().unwrap().max_triangles = 800;
        let job = job_from_proto(small, 4).unwrap();
        assert_eq!(
            (job.options.max_triangles, job.options.max_simplify_error),
            (Some(800), None)
        );
        let mut bad = req.clone();
        bad.options.as_mut().unwrap().k = 11;
        assert!(
            job_from_proto(bad, 4)
                .unwrap_err()
                .message
                .starts_with("options.k:")
        );
        let frames = pb::CompleteRequest {
            scan: Some(complete_request::Scan::Frames(pb::Frames {
                header: Some(pb::FramesHeader {
                    intrinsics: Some(pb::Intrinsics {
                        width: 2,
                        height: 1,
                        fx: 1.0,
                        fy: 0.0,
                        cx: 0.5,
                        cy: 0.0,
                    }),
                    ..Default::default()
                }),
                frames: vec![pb::DepthFrame::default()],
            })),
            options: None,
            ..Default::default()
        };
        let e = job_from_proto(frames, 4).unwrap_err();
        assert!(e.message.starts_with("frames.header.intrinsics.fy:"), "{e}");
        let sdf = pb::CompleteRequest {
            scan: Some(complete_request::Scan::SdfFile(vec![1, 2, 3])),
            options: None,
            ..Default::default()
        };
        let e = job_from_proto(sdf, 4).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed);
        assert!(e.message.starts_with("sdf_file:"), "{e}");
    }

    #[test]
    fn the_tsdf_floor_policy() {
        let tsdf = |floor: i32| pb::CompleteRequest {
            scan: Some(complete_request::Scan::Tsdf(pb::Tsdf {
                dims: vec![32, 32, 32],
                values: vec![1.0; 32 * 32 * 32],
                ..Default::default()
            })),
            floor,
            ..Default::default()
        };
        let mode = |floor: i32| match job_from_proto(tsdf(floor), 4).unwrap().input {
            ScanInput::Scan { floor, .. } => floor,
            other => panic!("{other:?}"),
        };
        assert_eq!(mode(0), FloorMode::Remove);
        assert_eq!(mode(pb::FloorMode::Keep as i32), FloorMode::Keep);
        let e = job_from_proto(tsdf(9), 4).unwrap_err();
        assert!(e.message.starts_with("floor: unknown value 9"), "{e}");
        // Depth frames have theirs in the header.
        let frames = pb::CompleteRequest {
            scan: Some(complete_request::Scan::Frames(pb::Frames::default())),
            floor: pb::FloorMode::Keep as i32,
            ..Default::default()
        };
        let e = job_from_proto(frames, 4).unwrap_err();
        assert!(e.message.starts_with("floor: applies to tsdf"), "{e}");
    }
}
