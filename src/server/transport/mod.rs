//! Between the bytes and the library: the HTTP API ([`http`], axum) and its JSON
//! ([`wire`]), the gRPC API ([`grpc`], tonic) and its protobuf types ([`pb`]), the
//! decoding both share ([`decode`]: every error names its field) and one completion,
//! protocol-independent ([`job`]: fuse → pipeline → encode). Imports the server's
//! `state`, `error`, `security::limits`, `observability` and `util`, and the library
//! stages (`pipeline`, `capture`, `scan`, `mesh`, `grid`, `conventions`).

pub mod decode;
pub(crate) mod grpc;
pub(crate) mod http;
pub mod job;
pub mod pb;
pub mod wire;
