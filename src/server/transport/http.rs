//! The HTTP API (axum): `POST /v1/complete`, `GET /v1/models`, `GET /v2/health/live`,
//! `GET /v2/health/ready`, `GET /metrics`. Handlers are thin: wire → typed values
//! ([`super::wire`], [`super::decode`]) → pipeline ([`super::job`]) → wire. Imports the
//! server's `state`, `error` and `observability`, and `crate::pipeline`.

use std::sync::Arc;
use std::time::Instant;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{MatchedPath, RawQuery, Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, Uri, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use http_body_util::{BodyExt, LengthLimitError, Limited};
use serde::Serialize;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::trace::{DefaultMakeSpan, TraceLayer};
use tracing::Level;

use super::decode::MAX_FRAME_PIXELS;
use super::job::{Outcome, execute};
use super::wire::{
    CompleteResponseJson, QueryOptions, job_from_json_and_query, job_from_sdf, sdf_query,
};
use crate::capture::FloorMode;
use crate::mesh::MeshFormat;
use crate::pipeline::{CompletionOptions, MAX_K, ModelInfo};
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, request_id, tracing_otlp};
use crate::server::state::{
    AppState, Readiness, TEST_DELAY_HEADER, TEST_PANIC_HEADER, panic_message, test_delay,
};

/// The HTTP routes with their layers (panics → 500, a span per request, request
/// metrics and the access log of [`track`]).
pub(crate) fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/v1/complete", post(complete))
        .route("/v1/models", get(models))
        .route("/v2/health/live", get(live))
        .route("/v2/health/ready", get(ready))
        .route("/metrics", get(metrics_text))
        .method_not_allowed_fallback(method_not_allowed)
        .with_state(state)
        .layer(CatchPanicLayer::custom(panic_response))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(DefaultMakeSpan::new().level(Level::INFO))
                .on_request(())
                .on_response(())
                .on_failure(()),
        )
        .layer(axum::middleware::from_fn(track))
}

/// Counts every HTTP request by route (the matched pattern) and status, and writes
/// the access log line at [`access_log_level`].
async fn track(req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_owned())
        .unwrap_or_else(|| "unmatched".to_owned());
    let method = req.method().clone();
    if tracing_otlp::enabled() {
        request_id::record("http.route", route.as_str());
        request_id::rename(format!("{method} {route}"));
    }
    let t0 = Instant::now();
    let resp = next.run(req).await;
    let status = resp.status();
    let elapsed = t0.elapsed();
    let ms = elapsed.as_secs_f64() * 1e3;
    match access_log_level(&route, status) {
        Level::ERROR => {
            tracing::error!(%method, route, status = status.as_u16(), ms, "request failed")
        }
        Level::INFO => tracing::info!(%method, route, status = status.as_u16(), ms, "request"),
        _ => tracing::debug!(%method, route, status = status.as_u16(), ms, "request"),
    }
    prometheus::record_request("http", route, status.as_u16().to_string(), elapsed);
    resp
}

/// The level of a request's access log line: DEBUG for the probes and the metrics
/// scrape (every few seconds from every kubelet and Prometheus) and for a 503 (load
/// shedding and draining answer thousands a second under overload; the rejections are
/// counted in `shapecomplete_rejected_total` and warned about at most every few
/// seconds), ERROR for any other server error, INFO otherwise.
pub(crate) fn access_log_level(route: &str, status: StatusCode) -> Level {
    let probe = matches!(route, "/v2/health/live" | "/v2/health/ready" | "/metrics");
    if probe || status == StatusCode::SERVICE_UNAVAILABLE {
        Level::DEBUG
    } else if status.is_server_error() {
        Level::ERROR
    } else {
        Level::INFO
    }
}

fn panic_response(err: Box<dyn std::any::Any + Send + 'static>) -> Response {
    let what = panic_message(err.as_ref());
    tracing::error!(panic = %what, "a request handler panicked");
    ApiError::internal("internal error: the request handler panicked (see the server log)")
        .into_response()
}

async fn method_not_allowed(method: Method, uri: Uri) -> Response {
    ApiError::new(
        ErrorKind::MethodNotAllowed,
        format!("{} does not accept {method}", uri.path()),
    )
    .into_response()
}

/// The body kinds `POST /v1/complete` accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BodyKind {
    Sdf,
    Json,
}

fn media_type(v: &HeaderValue) -> String {
    v.to_str()
        .unwrap_or("")
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase()
}

fn body_kind(headers: &HeaderMap) -> Result<BodyKind, ApiError> {
    let Some(v) = headers.get(header::CONTENT_TYPE) else {
        return Err(ApiError::new(
            ErrorKind::UnsupportedMediaType,
            "content-type: missing; send application/octet-stream (a .sdf file) or \
             application/json",
        ));
    };
    match media_type(v).as_str() {
        "application/octet-stream" => Ok(BodyKind::Sdf),
        "application/json" => Ok(BodyKind::Json),
        other => Err(ApiError::new(
            ErrorKind::UnsupportedMediaType,
            format!(
                "content-type: {other:?} is not supported; send application/octet-stream \
                 (a .sdf file) or application/json"
            ),
        )),
    }
}

/// Whether the client asks for the JSON answer (`Accept` names `application/json`).
fn wants_json(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|m| {
            let m = m.split(';').next().unwrap_or("").trim();
            m.eq_ignore_ascii_case("application/json")
        })
}

fn query_pairs(query: Option<&str>) -> Result<Vec<(String, String)>, ApiError> {
    match query {
        None | Some("") => Ok(Vec::new()),
        Some(q) => parse_query_pairs(q),
    }
}

/// Splits `a=1&b&c=x%20y` into decoded pairs.
fn parse_query_pairs(q: &str) -> Result<Vec<(String, String)>, ApiError> {
    let decode = |s: &str| -> Result<String, ApiError> {
        let s = s.replace('+', " ");
        let bytes = s.as_bytes();
        let mut out = Vec::with_capacity(bytes.len());
        let mut i = 0;
        while i < bytes.len() {
            if bytes[i] == b'%' {
                let hex = bytes
                    .get(i + 1..i + 3)
                    .and_then(|h| std::str::from_utf8(h).ok())
                    .and_then(|h| u8::from_str_radix(h, 16).ok())
                    .ok_or_else(|| {
                        ApiError::malformed(format!("query: bad percent-escape in {q:?}"))
                    })?;
                out.push(hex);
                i += 3;
            } else {
                out.push(bytes[i]);
                i += 1;
            }
        }
        String::from_utf8(out).map_err(|_| ApiError::malformed("query: not valid UTF-8"))
    };
    q.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            Ok((decode(k)?, decode(v)?))
        })
        .collect()
}

/// Reads the body, refusing more than `limit` bytes (413).
async fn read_body(body: Body, headers: &HeaderMap, limit: usize) -> Result<Bytes, ApiError> {
    let too_large = || {
        ApiError::new(
            ErrorKind::TooLarge,
            format!("body: larger than the limit of {limit} bytes"),
        )
    };
    if let Some(len) = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        && len > limit as u64
    {
        return Err(too_large());
    }
    match Limited::new(body, limit).collect().await {
        Ok(c) => Ok(c.to_bytes()),
        Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => Err(too_large()),
        Err(e) => Err(ApiError::malformed(format!("body: could not be read: {e}"))),
    }
}

/// `POST /v1/complete`.
async fn complete(
    State(state): State<Arc<AppState>>,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
    body: Body,
) -> Response {
    let t0 = Instant::now();
    let deadline = t0 + state.config.timeout;
    if state.config.test_hooks && headers.contains_key(TEST_PANIC_HEADER) {
        panic!("test panic requested with the {TEST_PANIC_HEADER} header");
    }
    let json = wants_json(&headers);
    match complete_inner(&state, query.as_deref(), &headers, body, deadline).await {
        Ok(outcome) => {
            let total_ms = t0.elapsed().as_secs_f64() * 1e3;
            if json {
                axum::Json(CompleteResponseJson::new(&outcome, total_ms)).into_response()
            } else {
                mesh_response(outcome, total_ms)
            }
        }
        Err(e) => {
            if e.kind == ErrorKind::Internal {
                tracing::error!(error = %e.message, "completion failed");
            }
            e.into_response()
        }
    }
}

/// What the query string of `POST /v1/complete` says, by body kind.
enum Query {
    /// A `.sdf` body: every option is a query parameter.
    Sdf(CompletionOptions, MeshFormat, FloorMode),
    /// A JSON body: the query fills in what the body leaves out.
    Json(QueryOptions),
}

async fn complete_inner(
    state: &Arc<AppState>,
    query: Option<&str>,
    headers: &HeaderMap,
    body: Body,
    deadline: Instant,
) -> Result<Outcome, ApiError> {
    let kind = body_kind(headers)?;
    let pairs = query_pairs(query)?;
    // The query's options apply to both bodies; with JSON they fill in what the body's
    // `options` leave out (a value given in both places must agree).
    let query = match kind {
        BodyKind::Sdf => {
            let (options, format, floor) = sdf_query(&pairs)?;
            Query::Sdf(options, format, floor)
        }
        BodyKind::Json => Query::Json(QueryOptions::parse(&pairs)?),
    };
    // Refuse early (before reading the body) when the models are not loaded.
    state.completer()?;
    let limit = state.config.body_limit_bytes;
    let bytes = tokio::time::timeout_at(deadline.into(), read_body(body, headers, limit))
        .await
        .map_err(|_| {
            prometheus::record_rejection("timeout");
            ApiError::new(
                ErrorKind::Timeout,
                "body: not received within the time limit",
            )
        })??;
    let max_frames = state.config.max_frames;
    let delay = test_delay(
        &state.config,
        headers.get(TEST_DELAY_HEADER).and_then(|v| v.to_str().ok()),
    );
    state
        .run(deadline, move |completer, cancel| {
            std::thread::sleep(delay);
            let job = match query {
                Query::Sdf(options, format, floor) => job_from_sdf(&bytes, options, format, floor)?,
                Query::Json(query) => job_from_json_and_query(&bytes, max_frames, &query)?,
            };
            execute(completer, job, max_frames, cancel, &mut |_| {})
        })
        .await
}

fn mesh_response(o: Outcome, total_ms: f64) -> Response {
    let mut timing: Vec<String> = o
        .timings
        .iter()
        .map(|(name, ms)| format!("{name};dur={ms:.2}"))
        .collect();
    timing.push(format!("total;dur={total_ms:.2}"));
    let filename = format!(
        "attachment; filename=\"completion_{}.{}\"",
        o.resolution,
        o.format.name()
    );
    let mut resp = (StatusCode::OK, o.mesh.data).into_response();
    let h = resp.headers_mut();
    let mut set = |name: &'static str, value: String| {
        if let Ok(v) = HeaderValue::from_str(&value) {
            h.insert(name, v);
        }
    };
    set("content-type", o.format.content_type().to_string());
    set("content-disposition", filename);
    set("x-shapecomplete-class", o.class.clone());
    set("x-shapecomplete-resolution", o.resolution.to_string());
    set("x-shapecomplete-vertices", o.mesh.vertices.to_string());
    set("x-shapecomplete-triangles", o.mesh.triangles.to_string());
    if let Some(r) = &o.simplification {
        set(
            "x-shapecomplete-triangles-before",
            r.triangles_before.to_string(),
        );
        set("x-shapecomplete-simplify-error", format!("{}", r.error));
        set(
            "x-shapecomplete-simplify-error-absolute",
            format!("{}", r.error_absolute),
        );
        set("x-shapecomplete-simplify-reached", r.reached.to_string());
    }
    if let Some(d) = &o.empty {
        set("x-shapecomplete-empty-pixels", d.applied.name().to_string());
    }
    set("x-shapecomplete-total-ms", format!("{total_ms:.2}"));
    set("server-timing", timing.join(", "));
    resp
}

/// Limits in `GET /v1/models`.
#[derive(Debug, Serialize)]
struct LimitsJson {
    body_limit_bytes: usize,
    max_frames: usize,
    max_frame_pixels: usize,
    max_k: usize,
    max_concurrent: usize,
    queue: usize,
    timeout_secs: f64,
}

/// The answer of `GET /v1/models`.
#[derive(Debug, Serialize)]
struct ModelsJson<'a> {
    #[serde(flatten)]
    info: &'a ModelInfo,
    formats: [&'static str; 4],
    limits: LimitsJson,
}

async fn models(State(state): State<Arc<AppState>>) -> Response {
    let completer = match state.completer() {
        Ok(c) => c,
        Err(e) => return e.into_response(),
    };
    let c = &state.config;
    axum::Json(ModelsJson {
        info: completer.info(),
        formats: MeshFormat::WRITABLE.map(MeshFormat::name),
        limits: LimitsJson {
            body_limit_bytes: c.body_limit_bytes,
            max_frames: c.max_frames,
            max_frame_pixels: MAX_FRAME_PIXELS,
            max_k: MAX_K,
            max_concurrent: c.max_concurrent,
            queue: c.queue,
            timeout_secs: c.timeout.as_secs_f64(),
        },
    })
    .into_response()
}

#[derive(Debug, Serialize)]
struct StatusJson {
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

async fn live() -> Response {
    axum::Json(StatusJson {
        status: "live",
        error: None,
    })
    .into_response()
}

async fn ready(State(state): State<Arc<AppState>>) -> Response {
    let (code, status, error) = match state.readiness() {
        Readiness::Ready => (StatusCode::OK, "ready", None),
        Readiness::Loading => (StatusCode::SERVICE_UNAVAILABLE, "loading", None),
        Readiness::Draining => (StatusCode::SERVICE_UNAVAILABLE, "draining", None),
        Readiness::Failed(e) => (StatusCode::SERVICE_UNAVAILABLE, "failed", Some(e)),
    };
    (code, axum::Json(StatusJson { status, error })).into_response()
}

async fn metrics_text(State(state): State<Arc<AppState>>) -> Response {
    let gauges = prometheus::Gauges {
        in_flight: state.limiter.running(),
        queued: state.limiter.waiting(),
        ready: state.readiness() == Readiness::Ready,
    };
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        prometheus::render(gauges),
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_negotiation_and_query() {
        let mut h = HeaderMap::new();
        assert!(body_kind(&h).is_err());
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("Application/JSON; charset=utf-8"),
        );
        assert_eq!(body_kind(&h).unwrap(), BodyKind::Json);
        h.insert(header::CONTENT_TYPE, HeaderValue::from_static("text/plain"));
        assert_eq!(body_kind(&h).unwrap_err().http_status().as_u16(), 415);
        h.insert(
            header::ACCEPT,
            HeaderValue::from_static("text/html, application/json;q=0.9"),
        );
        assert!(wants_json(&h));
        h.insert(header::ACCEPT, HeaderValue::from_static("*/*"));
        assert!(!wants_json(&h));
        let p = query_pairs(Some("format=glb&include_coarse&k=%33&x=a+b")).unwrap();
        assert_eq!(
            p,
            vec![
                ("format".into(), "glb".into()),
                ("include_coarse".into(), "".into()),
                ("k".into(), "3".into()),
                ("x".into(), "a b".into())
            ]
        );
        assert!(query_pairs(Some("a=%zz")).is_err());
    }

    #[test]
    fn probes_and_load_shedding_log_at_debug() {
        let ok = StatusCode::OK;
        assert_eq!(access_log_level("/v2/health/ready", ok), Level::DEBUG);
        assert_eq!(access_log_level("/v2/health/live", ok), Level::DEBUG);
        assert_eq!(access_log_level("/metrics", ok), Level::DEBUG);
        let busy = StatusCode::SERVICE_UNAVAILABLE;
        assert_eq!(access_log_level("/v1/complete", busy), Level::DEBUG);
        assert_eq!(access_log_level("/v1/complete", ok), Level::INFO);
        let bad = StatusCode::UNPROCESSABLE_ENTITY;
        assert_eq!(access_log_level("/v1/complete", bad), Level::INFO);
        let err = StatusCode::INTERNAL_SERVER_ERROR;
        assert_eq!(access_log_level("/v1/complete", err), Level::ERROR);
    }
}
