//! One error type for both protocols: what went wrong, mapped to an HTTP status and a
//! gRPC code.

use axum::http::StatusCode;

use crate::pipeline::PipelineError;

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
}

impl ApiError {
    /// An error of `kind`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        ApiError {
            kind,
            message: message.into(),
        }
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
        }
    }

    /// The gRPC code of this error.
    pub fn grpc_code(&self) -> tonic::Code {
        match self.kind {
            ErrorKind::Malformed | ErrorKind::Invalid | ErrorKind::UnsupportedMediaType => {
                tonic::Code::InvalidArgument
            }
            ErrorKind::TooLarge | ErrorKind::Overloaded => tonic::Code::ResourceExhausted,
            ErrorKind::NotFound => tonic::Code::Unimplemented,
            ErrorKind::Unavailable => tonic::Code::Unavailable,
            ErrorKind::Timeout => tonic::Code::DeadlineExceeded,
            ErrorKind::Internal => tonic::Code::Internal,
        }
    }

    /// This error as a gRPC status.
    pub fn to_status(&self) -> tonic::Status {
        tonic::Status::new(self.grpc_code(), self.message.clone())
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
}
