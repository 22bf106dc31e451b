//! What the service tells its operators: the Prometheus metrics ([`prometheus`]), the
//! request ids on every answer and log line ([`request_id`]) and the optional
//! OpenTelemetry trace export ([`tracing_otlp`]). Imports the server's `util` only;
//! everything else in the server may import it.

pub mod prometheus;
pub mod request_id;
pub mod tracing_otlp;
