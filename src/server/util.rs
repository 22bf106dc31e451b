//! Two small helpers that every part of the server shares and that import nothing, so
//! that no part has to import another for them: [`hex`] (request ids, key digests) and
//! [`is_grpc`] (whether a request is a gRPC call, from its content type).

use axum::http::{HeaderMap, header};

/// Lower-case hex of some bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Whether these request headers are a gRPC call's (`content-type: application/grpc…`).
pub fn is_grpc(headers: &HeaderMap) -> bool {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/grpc"))
}
