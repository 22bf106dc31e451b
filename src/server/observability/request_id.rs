//! Request ids: every HTTP request and gRPC call gets one, from the client's
//! `x-request-id` header (gRPC: metadata of the same name) or made here, and it goes
//! everywhere the request goes:
//!
//! * the answer's `x-request-id` header (gRPC: initial metadata, errors included);
//! * the `request_id` field of every JSON error body ([`current`], read by the
//!   server's `error::ErrorJson::new`);
//! * every log line written while the request is handled: [`layer`] runs the rest of the
//!   stack inside a `request` span with a `request_id` field (the text log prints it as
//!   `request{request_id=…}:`, the JSON log under `span` / `spans`), and the completion's
//!   blocking thread enters the same span (the server's `AppState::blocking`).
//!
//! With trace export on ([`super::tracing_otlp`]), the `request` span is also the
//! request's OpenTelemetry server span: a child of the request's W3C `traceparent`
//! when it carries a valid one, with the method, route, status, gRPC method and code
//! and the API key's client as attributes ([`record`], [`record_grpc_code`]), and the
//! answer carries the span's own `traceparent`. The probes' spans (health, metrics)
//! are never exported.
//!
//! A client's id is used as it is when it is 1 to [`MAX_LEN`] characters of ASCII
//! letters, digits and `-_.:/+=@`; anything else (or none) gets a new id of 32 hex
//! digits from the OS's random source, and the answer's header says which id was used.
//!
//! Imports the server's `util` (hex, `is_grpc`) and [`super::tracing_otlp`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use axum::extract::Request;
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::Response;
use tracing::Instrument;

use super::tracing_otlp;
use crate::server::util::{hex, is_grpc};

/// The header (and gRPC metadata key) of the request id.
pub const HEADER: &str = "x-request-id";

/// Longest client-chosen request id accepted as it is.
pub const MAX_LEN: usize = 128;

/// The request being handled on a task: its id and its span.
struct Current {
    id: Arc<str>,
    span: tracing::Span,
}

tokio::task_local! {
    static CURRENT: Current;
}

/// The id of the request being handled on this task, if any.
pub fn current() -> Option<String> {
    CURRENT.try_with(|c| c.id.to_string()).ok()
}

/// Records `value` in the field `field` of the request span of this task (a no-op
/// outside a request, or for a field the span does not have: the trace attributes
/// exist only while traces are exported).
pub fn record<V: tracing::Value>(field: &str, value: V) {
    let _ = CURRENT.try_with(|c| {
        c.span.record(field, value);
    });
}

/// Renames the request span's trace span (e.g. `POST /v1/complete` once the route is
/// known; a no-op outside a request or without trace export).
pub fn rename(name: String) {
    let _ = CURRENT.try_with(|c| tracing_otlp::rename(&c.span, name));
}

/// Records a gRPC call's status code on the request span (an error status for the
/// codes that are server errors).
pub fn record_grpc_code(code: tonic::Code) {
    let _ = CURRENT.try_with(|c| mark_grpc_code(&c.span, code));
}

fn mark_grpc_code(span: &tracing::Span, code: tonic::Code) {
    span.record("rpc.grpc.status_code", code as i32);
    if is_grpc_server_error(code) {
        span.record("otel.status_code", "error");
    }
}

fn is_grpc_server_error(code: tonic::Code) -> bool {
    use tonic::Code::*;
    matches!(
        code,
        Unknown | DeadlineExceeded | Unimplemented | Internal | Unavailable | DataLoss
    )
}

/// The probes: their spans are never exported.
fn is_probe(path: &str) -> bool {
    matches!(path, "/v2/health/live" | "/v2/health/ready" | "/metrics")
        || path.starts_with("/grpc.health.v1.Health/")
}

/// The request span (see the module docs).
fn request_span(req: &Request, id: &str) -> tracing::Span {
    let path = req.uri().path();
    if is_probe(path) {
        return tracing::info_span!(target: tracing_otlp::PROBE_TARGET, "request", request_id = %id);
    }
    if !tracing_otlp::enabled() {
        return tracing::info_span!(target: tracing_otlp::REQUEST_TARGET, "request", request_id = %id);
    }
    let grpc = is_grpc(req.headers());
    let method = req.method().as_str();
    let empty = tracing::field::Empty;
    let span = if grpc {
        // `/package.Service/Method` → `package.Service/Method` (the span name).
        let rpc = path.trim_start_matches('/');
        tracing::info_span!(
            target: tracing_otlp::REQUEST_TARGET,
            "request",
            request_id = %id,
            otel.name = rpc,
            otel.kind = "server",
            otel.status_code = empty,
            rpc.system = "grpc",
            rpc.method = rpc,
            rpc.grpc.status_code = empty,
            client = empty,
        )
    } else {
        tracing::info_span!(
            target: tracing_otlp::REQUEST_TARGET,
            "request",
            request_id = %id,
            otel.name = method,
            otel.kind = "server",
            otel.status_code = empty,
            http.request.method = method,
            http.route = empty,
            http.response.status_code = empty,
            client = empty,
        )
    };
    tracing_otlp::adopt_parent(&span, req.headers());
    span
}

/// Whether a client's id is used as it is (see the module docs).
pub fn is_valid(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= MAX_LEN
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:/+=@".contains(&b))
}

/// A new id: 32 lower-case hex digits from the OS's random source (or, should that
/// fail, from the clock, the process id and a counter: unique, not secret).
pub fn generate() -> String {
    let mut bytes = [0u8; 16];
    if getrandom::fill(&mut bytes).is_err() {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        bytes[..8].copy_from_slice(&nanos.to_le_bytes());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed) ^ (u64::from(std::process::id()) << 40);
        bytes[8..].copy_from_slice(&n.to_le_bytes());
    }
    hex(&bytes)
}

/// The middleware in front of every route (outermost, so that refusals by the key check
/// and the rate limit carry the id too).
pub async fn layer(req: Request, next: Next) -> Response {
    let given = req.headers().get(HEADER);
    let id: Arc<str> = match given.and_then(|v| v.to_str().ok()).filter(|s| is_valid(s)) {
        Some(s) => s.into(),
        None => generate().into(),
    };
    let span = request_span(&req, &id);
    if given.is_some_and(|v| v.as_bytes() != id.as_bytes()) {
        span.in_scope(|| {
            tracing::debug!(
                "the client's x-request-id is not 1 to {MAX_LEN} characters of letters, digits and -_.:/+=@; using a new one"
            )
        });
    }
    let current = Current {
        id: id.clone(),
        span: span.clone(),
    };
    let mut resp = CURRENT
        .scope(current, next.run(req).instrument(span.clone()))
        .await;
    if tracing_otlp::enabled() {
        let status = resp.status();
        // As i64: tracing-opentelemetry would record a u64 as a string.
        span.record("http.response.status_code", i64::from(status.as_u16()));
        if status.is_server_error() {
            span.record("otel.status_code", "error");
        }
        // Refusals and errors before any message carry the gRPC status in the headers
        // (a successful call's is in the trailers: the handler records it).
        if let Some(code) = resp
            .headers()
            .get("grpc-status")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.parse::<i32>().ok())
        {
            mark_grpc_code(&span, tonic::Code::from_i32(code));
        }
        tracing_otlp::echo(&span, resp.headers_mut());
    }
    // Valid ids and generated ones are visible ASCII, so this cannot fail.
    if let Ok(v) = HeaderValue::from_str(&id) {
        resp.headers_mut().insert(HEADER, v);
    }
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn client_ids_are_checked_and_new_ones_are_unique_hex() {
        for ok in [
            "a",
            "req-1",
            "2f1c9e8a:span/7",
            "A_b.c+d=e@f",
            &"x".repeat(MAX_LEN),
        ] {
            assert!(is_valid(ok), "{ok}");
        }
        for bad in [
            "",
            "has space",
            "new\nline",
            "ü",
            "semi;colon",
            &"x".repeat(MAX_LEN + 1),
        ] {
            assert!(!is_valid(bad), "{bad:?}");
        }
        let (a, b) = (generate(), generate());
        assert_ne!(a, b);
        for id in [&a, &b] {
            assert_eq!(id.len(), 32);
            assert!(
                id.bytes()
                    .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
            );
            assert!(is_valid(id));
        }
    }

    #[tokio::test]
    async fn current_is_the_scoped_id_and_none_outside() {
        assert_eq!(current(), None);
        let c = Current {
            id: "abc".into(),
            span: tracing::Span::none(),
        };
        let seen = CURRENT.scope(c, async { current() }).await;
        assert_eq!(seen.as_deref(), Some("abc"));
    }
}
