//! One error type for both protocols: what went wrong, mapped to an HTTP status and a
//! gRPC code, and rendered here, and only here, as either answer: an HTTP response with
//! the JSON body [`ErrorJson`] (the request's id included) and its headers
//! (`Retry-After`, `WWW-Authenticate`), or a gRPC status (trailers-only when it is the
//! whole answer). Imports the server's `observability::request_id` (the id in the body)
//! and `crate::pipeline` (its error).

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use crate::pipeline::PipelineError;
use crate::server::observability::request_id;

/// Seconds a client is told to wait after a 503 (unless the error names its own wait).
const RETRY_AFTER_SECS: u64 = 1;

/// The class of a failed request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The request cannot be parsed: bad JSON, bad base64, bad PNG, a truncated `.sdf`
    /// (HTTP 400, gRPC INVALID_ARGUMENT).
    Malformed,
    /// The request parses but its values are invalid: wrong dims, NaN, a non-rigid pose,
    /// bad intrinsics, bad options, too many frames (HTTP 422, gRPC INVALID_ARGUMENT).
    Invalid,
    /// The body's content type is not supported (HTTP 415).
    UnsupportedMediaType,
    /// The body is over the configured limit (HTTP 413, gRPC RESOURCE_EXHAUSTED).
    TooLarge,
    /// No route (HTTP 404, gRPC UNIMPLEMENTED).
    NotFound,
    /// All slots and the queue are full (HTTP 503 + Retry-After, gRPC RESOURCE_EXHAUSTED).
    Overloaded,
    /// The models are still loading, failed to load, or the server is draining (HTTP 503,
    /// gRPC UNAVAILABLE).
    Unavailable,
    /// The request took longer than its time limit (HTTP 504, gRPC DEADLINE_EXCEEDED).
    Timeout,
    /// The server failed (HTTP 500, gRPC INTERNAL).
    Internal,
    /// No valid API key (HTTP 401 + `WWW-Authenticate: Bearer`, gRPC UNAUTHENTICATED).
    Unauthenticated,
    /// Over the client's rate limit (HTTP 429 + Retry-After, gRPC RESOURCE_EXHAUSTED
    /// with `retry-after` metadata; see [`ApiError::retry_after`]).
    RateLimited,
    /// The route exists but not for this HTTP method (HTTP 405, gRPC UNIMPLEMENTED).
    MethodNotAllowed,
}

/// A failed request: its class and a message that says what is wrong (for input errors
/// it starts with the field's path, e.g. `frames.frames[2].pose: …`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct ApiError {
    /// The class.
    pub kind: ErrorKind,
    /// The message.
    pub message: String,
    /// Seconds the client is told to wait, when the error names them (the HTTP
    /// `Retry-After` header and the gRPC `retry-after` metadata); without them an HTTP
    /// 503 says 1 s and a gRPC status says nothing.
    retry_after: Option<u64>,
}

impl ApiError {
    /// An error of `kind`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        ApiError {
            kind,
            message: message.into(),
            retry_after: None,
        }
    }

    /// The same error, telling the client to retry in `secs` seconds.
    pub fn retry_after(mut self, secs: u64) -> Self {
        self.retry_after = Some(secs);
        self
    }

    /// [`ErrorKind::Malformed`].
    pub fn malformed(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Malformed, message)
    }

    /// [`ErrorKind::Invalid`].
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Invalid, message)
    }

    /// [`ErrorKind::Internal`].
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Internal, message)
    }

    /// Prefixes the message with a field path (`path: message`).
    pub fn at(mut self, path: &str) -> Self {
        if !path.is_empty() {
            self.message = format!("{path}: {}", self.message);
        }
        self
    }

    /// Puts a message that starts with a field name under a parent path
    /// (`resolution: …` under `options` becomes `options.resolution: …`).
    pub fn under(mut self, parent: &str) -> Self {
        if !parent.is_empty() {
            self.message = format!("{parent}.{}", self.message);
        }
        self
    }

    /// The HTTP status of this error.
    pub fn http_status(&self) -> StatusCode {
        match self.kind {
            ErrorKind::Malformed => StatusCode::BAD_REQUEST,
            ErrorKind::Invalid => StatusCode::UNPROCESSABLE_ENTITY,
            ErrorKind::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ErrorKind::TooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            ErrorKind::NotFound => StatusCode::NOT_FOUND,
            ErrorKind::Overloaded | ErrorKind::Unavailable => StatusCode::SERVICE_UNAVAILABLE,
            ErrorKind::Timeout => StatusCode::GATEWAY_TIMEOUT,
            ErrorKind::Internal => StatusCode::INTERNAL_SERVER_ERROR,
            ErrorKind::Unauthenticated => StatusCode::UNAUTHORIZED,
            ErrorKind::RateLimited => StatusCode::TOO_MANY_REQUESTS,
            ErrorKind::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
        }
    }

    /// The gRPC code of this error.
    pub fn grpc_code(&self) -> tonic::Code {
        match self.kind {
            ErrorKind::Malformed | ErrorKind::Invalid | ErrorKind::UnsupportedMediaType => {
                tonic::Code::InvalidArgument
            }
            ErrorKind::TooLarge | ErrorKind::Overloaded | ErrorKind::RateLimited => {
                tonic::Code::ResourceExhausted
            }
            ErrorKind::NotFound | ErrorKind::MethodNotAllowed => tonic::Code::Unimplemented,
            ErrorKind::Unavailable => tonic::Code::Unavailable,
            ErrorKind::Timeout => tonic::Code::DeadlineExceeded,
            ErrorKind::Internal => tonic::Code::Internal,
            ErrorKind::Unauthenticated => tonic::Code::Unauthenticated,
        }
    }

    /// The status label of this error in the request metrics: the HTTP status code
    /// (`"401"`) or the gRPC code's name (`"Unauthenticated"`).
    pub fn status_label(&self, grpc: bool) -> String {
        if grpc {
            format!("{:?}", self.grpc_code())
        } else {
            self.http_status().as_u16().to_string()
        }
    }

    /// This error as a gRPC status (with `retry-after` metadata when it names a wait).
    pub fn to_status(&self) -> tonic::Status {
        match self.retry_after {
            Some(secs) => {
                let mut md = tonic::metadata::MetadataMap::new();
                md.insert("retry-after", secs.into());
                tonic::Status::with_metadata(self.grpc_code(), self.message.clone(), md)
            }
            None => tonic::Status::new(self.grpc_code(), self.message.clone()),
        }
    }

    /// This error as a whole gRPC answer: a trailers-only response with its status.
    pub fn into_grpc_response(self) -> Response {
        self.to_status()
            .into_http::<axum::body::Body>()
            .into_response()
    }

    /// This error as the answer to a request of either protocol: gRPC when `grpc`,
    /// else HTTP (the same as [`IntoResponse::into_response`]).
    pub fn into_response_for(self, grpc: bool) -> Response {
        if grpc {
            self.into_grpc_response()
        } else {
            self.into_response()
        }
    }
}

/// The HTTP answer: the status, the JSON body [`ErrorJson`], `Retry-After` for a 503
/// (1 s) or the error's own wait, and `WWW-Authenticate: Bearer` for a missing key.
impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.http_status();
        let retry_after = match self.retry_after {
            Some(secs) => Some(secs),
            None if status == StatusCode::SERVICE_UNAVAILABLE => Some(RETRY_AFTER_SECS),
            None => None,
        };
        let unauthenticated = self.kind == ErrorKind::Unauthenticated;
        let mut resp = (status, axum::Json(ErrorJson::new(self.message))).into_response();
        if let Some(secs) = retry_after {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        if unauthenticated {
            resp.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        resp
    }
}

/// The JSON body of every error answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ErrorJson {
    /// What is wrong (naming the field for input errors).
    pub error: String,
    /// The request's id (its `x-request-id`); absent only outside a request.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request_id: Option<String>,
}

impl ErrorJson {
    /// The body of an error answer to the request being handled (its id included).
    pub fn new(error: impl Into<String>) -> Self {
        ErrorJson {
            error: error.into(),
            request_id: request_id::current(),
        }
    }
}

impl From<PipelineError> for ApiError {
    fn from(e: PipelineError) -> Self {
        match e {
            PipelineError::InvalidInput(m) => ApiError::invalid(m),
            e => ApiError::internal(format!("completion failed: {e}")),
        }
    }
}

impl From<ApiError> for tonic::Status {
    fn from(e: ApiError) -> Self {
        e.to_status()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_map_to_statuses_and_codes() {
        let e = ApiError::invalid("must be 32").at("tsdf.dims");
        assert_eq!(e.message, "tsdf.dims: must be 32");
        let u = ApiError::invalid("k: too big").under("options");
        assert_eq!(u.message, "options.k: too big");
        assert_eq!(e.http_status(), StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.grpc_code(), tonic::Code::InvalidArgument);
        let o = ApiError::new(ErrorKind::Overloaded, "busy");
        assert_eq!(o.http_status().as_u16(), 503);
        assert_eq!(o.to_status().code(), tonic::Code::ResourceExhausted);
        assert_eq!(
            ApiError::new(ErrorKind::Timeout, "slow").grpc_code(),
            tonic::Code::DeadlineExceeded
        );
        let p: ApiError = PipelineError::InvalidInput("k: bad".into()).into();
        assert_eq!(p.kind, ErrorKind::Invalid);
        let p: ApiError = PipelineError::Internal("boom".into()).into();
        assert_eq!(p.http_status().as_u16(), 500);
    }

    #[test]
    fn errors_render_their_own_answers() {
        let header = |r: &Response, name: &str| {
            r.headers()
                .get(name)
                .map(|v| v.to_str().unwrap().to_string())
        };
        let busy = ApiError::new(ErrorKind::Overloaded, "busy");
        assert_eq!(busy.status_label(false), "503");
        assert_eq!(busy.status_label(true), "ResourceExhausted");
        assert!(busy.to_status().metadata().get("retry-after").is_none());
        let r = busy.into_response();
        assert_eq!(r.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(header(&r, "retry-after").as_deref(), Some("1"));
        assert_eq!(
            header(&r, "content-type").as_deref(),
            Some("application/json")
        );

        let key = ApiError::new(ErrorKind::Unauthenticated, "no key");
        assert_eq!(key.status_label(true), "Unauthenticated");
        let r = key.clone().into_response_for(false);
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED);
        assert_eq!(header(&r, "www-authenticate").as_deref(), Some("Bearer"));
        assert_eq!(header(&r, "retry-after"), None);
        let g = key.into_response_for(true);
        assert_eq!(g.status(), StatusCode::OK);
        assert_eq!(header(&g, "grpc-status").as_deref(), Some("16"));

        let limited = ApiError::new(ErrorKind::RateLimited, "slow down").retry_after(7);
        assert_eq!(limited.status_label(false), "429");
        assert_eq!(limited.status_label(true), "ResourceExhausted");
        let s = limited.to_status();
        assert_eq!(s.code(), tonic::Code::ResourceExhausted);
        assert_eq!(s.metadata().get("retry-after").unwrap(), "7");
        let g = limited.clone().into_grpc_response();
        assert_eq!(header(&g, "retry-after").as_deref(), Some("7"));
        assert_eq!(header(&g, "grpc-status").as_deref(), Some("8"));
        let r = limited.into_response();
        assert_eq!(r.status(), StatusCode::TOO_MANY_REQUESTS);
        assert_eq!(header(&r, "retry-after").as_deref(), Some("7"));

        let m = ApiError::new(ErrorKind::MethodNotAllowed, "no");
        assert_eq!(m.http_status().as_u16(), 405);
        assert_eq!(m.grpc_code(), tonic::Code::Unimplemented);
    }
}
