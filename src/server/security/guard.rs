//! The one middleware in front of every route, for HTTP and gRPC alike ([`guard`]): what a
//! route is ([`classify`]: open, or an API route that needs a key and may count against
//! the rate limit), the key check (401 / UNAUTHENTICATED) and the per-client rate limit
//! of completion requests (429 + Retry-After / RESOURCE_EXHAUSTED), with the state they
//! need ([`Gate`]). The refusals are [`ApiError`]s, rendered by it. Imports the server's
//! `auth`, `ratelimit`, `error`, `util` and `observability` (metrics, request ids).

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;

use super::auth::{ANONYMOUS, Auth, Client, UNAUTHENTICATED_MESSAGE};
use super::ratelimit::{ClientKey, Limited, RateLimiter};
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, request_id};
use crate::server::util::is_grpc;

/// What [`guard`] needs: the API keys and the per-client rate limit.
pub(crate) struct Gate {
    /// The API keys (or none).
    pub(crate) auth: Auth,
    /// The per-client rate limit of completion requests, when one is set.
    pub(crate) rate_limit: Option<RateLimiter>,
}

/// What a route is, for access control.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Access {
    /// Open to all: probes, metrics, the viewer, gRPC health and reflection.
    Open,
    /// Needs a key (when keys are on); `completion` ones also count against the rate
    /// limit. `route` is the metrics label of a refused request.
    Api {
        route: &'static str,
        completion: bool,
    },
}

/// The gRPC methods of the completion service that run a completion.
const GRPC_COMPLETIONS: [&str; 3] = [
    "/shapecomplete.v1.ShapeCompletion/Complete",
    "/shapecomplete.v1.ShapeCompletion/CompleteFrames",
    "/shapecomplete.v1.ShapeCompletion/CompleteWithProgress",
];

/// The access class of a request. Anything not listed as open needs a key, unknown
/// paths included (so that a route added later is never open by mistake).
pub(crate) fn classify(method: &Method, path: &str) -> Access {
    const OPEN: [&str; 6] = [
        "/v2/health/live",
        "/v2/health/ready",
        "/metrics",
        "/",
        "/index.html",
        "/v1/samples",
    ];
    const OPEN_PREFIXES: [&str; 5] = [
        "/assets/",
        "/v1/samples/",
        "/grpc.health.v1.Health/",
        "/grpc.reflection.v1.ServerReflection/",
        "/grpc.reflection.v1alpha.ServerReflection/",
    ];
    if OPEN.contains(&path) || OPEN_PREFIXES.iter().any(|p| path.starts_with(p)) {
        return Access::Open;
    }
    if path == "/v1/complete" {
        return Access::Api {
            route: "/v1/complete",
            completion: method == Method::POST,
        };
    }
    if path == "/v1/models" {
        return Access::Api {
            route: "/v1/models",
            completion: false,
        };
    }
    if let Some(m) = GRPC_COMPLETIONS.iter().find(|m| **m == path) {
        return Access::Api {
            route: m,
            completion: true,
        };
    }
    if path == "/shapecomplete.v1.ShapeCompletion/GetInfo" {
        return Access::Api {
            route: "/shapecomplete.v1.ShapeCompletion/GetInfo",
            completion: false,
        };
    }
    Access::Api {
        route: "unmatched",
        completion: false,
    }
}

/// The middleware in front of every route: checks the key of the routes that need one
/// (401 / UNAUTHENTICATED), then the rate limit of completion requests (429 +
/// Retry-After / RESOURCE_EXHAUSTED). Refusals are counted in the request metrics
/// and in `shapecomplete_rejected_total`; they log at DEBUG only (a flood of them must
/// not flood the log; [`prometheus::record_rejection`] warns, throttled).
pub(crate) async fn guard(State(gate): State<Arc<Gate>>, mut req: Request, next: Next) -> Response {
    let Access::Api { route, completion } = classify(req.method(), req.uri().path()) else {
        return next.run(req).await;
    };
    let t0 = Instant::now();
    let grpc = is_grpc(req.headers());
    let client = match gate.auth.authenticate(req.headers()) {
        Ok(c) => c,
        Err(()) => {
            prometheus::record_rejection("unauthenticated");
            tracing::debug!(route, "refused: no valid API key");
            let e = ApiError::new(ErrorKind::Unauthenticated, UNAUTHENTICATED_MESSAGE);
            return refuse(grpc, route, t0, e);
        }
    };
    if completion && let Some(limiter) = &gate.rate_limit {
        let peer = req
            .extensions()
            .get::<ConnectInfo<SocketAddr>>()
            .map(|c| c.0);
        let key = match (&client, peer) {
            (Some(name), _) => Some(ClientKey::Named(name.clone())),
            (None, Some(addr)) => Some(ClientKey::addr(addr.ip())),
            // No peer address (a server built without connect info): no bucket.
            (None, None) => None,
        };
        if let Some(key) = key
            && let Err(limited) = limiter.check(&key, Instant::now())
        {
            let label = client.as_deref().unwrap_or(ANONYMOUS);
            prometheus::record_rate_limited(label);
            tracing::debug!(route, client = label, "refused: over the rate limit");
            return refuse(grpc, route, t0, rate_limited(&limited, limiter.describe()));
        }
    }
    if let Some(name) = client {
        request_id::record("client", &*name);
        req.extensions_mut().insert(Client(name));
    }
    next.run(req).await
}

/// A refusal: counted in the request metrics, answered in the request's protocol.
fn refuse(grpc: bool, route: &'static str, t0: Instant, e: ApiError) -> Response {
    let protocol = if grpc { "grpc" } else { "http" };
    prometheus::record_request(protocol, route.into(), e.status_label(grpc), t0.elapsed());
    e.into_response_for(grpc)
}

/// The refusal of a request over its client's rate limit (`limit` describes it).
fn rate_limited(limited: &Limited, limit: String) -> ApiError {
    let secs = limited.retry_after_secs();
    let message = format!("rate limited: over this client's limit of {limit}; retry in {secs} s");
    ApiError::new(ErrorKind::RateLimited, message).retry_after(secs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_probes_metrics_viewer_health_and_reflection_are_open() {
        let get = Method::GET;
        for p in [
            "/v2/health/live",
            "/v2/health/ready",
            "/metrics",
            "/",
            "/index.html",
            "/assets/app.js",
            "/v1/samples",
            "/v1/samples/chair.sdf",
            "/grpc.health.v1.Health/Check",
            "/grpc.reflection.v1.ServerReflection/ServerReflectionInfo",
            "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
        ] {
            assert_eq!(classify(&get, p), Access::Open, "{p}");
        }
        let api = |route, completion| Access::Api { route, completion };
        assert_eq!(
            classify(&Method::POST, "/v1/complete"),
            api("/v1/complete", true)
        );
        assert_eq!(classify(&get, "/v1/complete"), api("/v1/complete", false));
        assert_eq!(classify(&get, "/v1/models"), api("/v1/models", false));
        for m in GRPC_COMPLETIONS {
            assert_eq!(classify(&Method::POST, m), api(m, true));
        }
        assert_eq!(
            classify(&Method::POST, "/shapecomplete.v1.ShapeCompletion/GetInfo"),
            api("/shapecomplete.v1.ShapeCompletion/GetInfo", false)
        );
        for p in [
            "/v1/nothing",
            "/metricsx",
            "/v2/health",
            "/no.such.Service/Call",
        ] {
            assert_eq!(classify(&get, p), api("unmatched", false), "{p}");
        }
    }
}
