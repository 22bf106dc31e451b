//! Optional OpenTelemetry trace export over OTLP/gRPC (`serve --otlp-endpoint`).
//!
//! * [`install`] builds the exporter (tonic, the same tonic as the service's gRPC), a
//!   batch span processor (its own thread; the channel's I/O runs on the tokio runtime,
//!   which must be current when [`install`] is called) and the `tracing-opentelemetry`
//!   layer that turns the `request` span of [`super::request_id::layer`] into the
//!   server span of each request. Only those spans (and warnings and errors logged
//!   inside them, as span events) reach the exporter; the probes' spans do not (see
//!   [`PROBE_TARGET`]).
//! * [`stage`] records one child span per pipeline stage, started `millis` before it is
//!   called (when the stage reports its time) and ended then, with the stage's `millis`
//!   as an attribute. [`carry`] takes the request's context to the completion's
//!   blocking thread, where the stages report.
//! * [`parent_from`] reads a W3C `traceparent` / `tracestate` from HTTP headers (gRPC
//!   metadata are HTTP/2 headers); a missing or invalid one is ignored. [`echo`] writes
//!   the server span's own `traceparent` into the answer's headers.
//! * An unreachable collector never fails or slows a request: finished spans are queued
//!   (and dropped when the queue is full), the export runs off the request path, and
//!   the first failed export is logged as a warning (then again only after an export
//!   succeeded in between). [`Telemetry::shutdown`] flushes the queue on shutdown.
//!
//! Everything here is a no-op until [`Telemetry::activate`] ran. This module knows
//! the stages only by the names the pipeline reports; it never imports them.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

use anyhow::{Context as _, Result, bail};
use axum::http::{HeaderMap, HeaderName, HeaderValue};
use opentelemetry::propagation::{Extractor, Injector, TextMapPropagator};
use opentelemetry::trace::{
    Span as _, SpanKind, TraceContextExt, Tracer as _, TracerProvider as _,
};
use opentelemetry::{Context, ContextGuard, KeyValue};
use opentelemetry_otlp::WithExportConfig;
use opentelemetry_sdk::Resource;
use opentelemetry_sdk::error::OTelSdkResult;
use opentelemetry_sdk::propagation::TraceContextPropagator;
use opentelemetry_sdk::trace::{SdkTracer, SdkTracerProvider, SpanData, SpanExporter};
use tracing::Subscriber;
use tracing_opentelemetry::OpenTelemetrySpanExt;
use tracing_subscriber::Layer;
use tracing_subscriber::registry::LookupSpan;

/// The `tracing` target of the `request` spans that are exported.
pub const REQUEST_TARGET: &str = "shapecomplete::request";

/// The `tracing` target of the probes' `request` spans (health, metrics), never
/// exported: kubelets and Prometheus would otherwise send a trace every few seconds.
pub const PROBE_TARGET: &str = "shapecomplete::probe";

/// How long one export may take before it is given up (the collector is then counted
/// as unreachable).
const EXPORT_TIMEOUT: Duration = Duration::from_secs(5);

/// How long [`Telemetry::shutdown`] waits for the last spans to go out.
const SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(5);

/// Where to send the traces.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OtlpConfig {
    /// The collector's OTLP/gRPC endpoint, e.g. `http://otel-collector:4317`.
    pub endpoint: String,
    /// The `service.name` resource attribute.
    pub service_name: String,
}

impl OtlpConfig {
    /// Checks the endpoint (an `http://host:port` URL) and the service name.
    pub fn validate(&self) -> Result<()> {
        let uri: axum::http::Uri = self
            .endpoint
            .parse()
            .with_context(|| format!("otlp-endpoint {:?} is not a URL", self.endpoint))?;
        match uri.scheme_str() {
            Some("http") => {}
            Some("https") => bail!(
                "otlp-endpoint {:?}: TLS to the collector is not built in; use http:// \
                 (e.g. a collector on the same node or in the same pod)",
                self.endpoint
            ),
            _ => bail!(
                "otlp-endpoint {:?} must be an http:// URL, e.g. http://otel-collector:4317",
                self.endpoint
            ),
        }
        if uri.host().is_none_or(str::is_empty) {
            bail!("otlp-endpoint {:?} has no host", self.endpoint);
        }
        if self.service_name.trim().is_empty() {
            bail!("otlp-service-name must not be empty");
        }
        Ok(())
    }
}

static TRACER: OnceLock<SdkTracer> = OnceLock::new();

/// Whether spans are exported (after [`Telemetry::activate`]).
pub fn enabled() -> bool {
    TRACER.get().is_some()
}

/// The exporter pipeline of [`install`]; keep it until the server stopped, then
/// [`Telemetry::shutdown`].
pub struct Telemetry {
    provider: SdkTracerProvider,
    tracer: SdkTracer,
}

impl Telemetry {
    /// Turns on the request headers' `traceparent`, the stage spans and the answers'
    /// `traceparent` (call once the layer is installed).
    pub fn activate(&self) {
        let _ = TRACER.set(self.tracer.clone());
    }

    /// Exports the spans still queued (waiting at most a few seconds) and stops the
    /// exporter. Blocks: call it off the async workers or after the server stopped.
    pub fn shutdown(self) {
        if let Err(e) = self.provider.shutdown_with_timeout(SHUTDOWN_TIMEOUT) {
            tracing::warn!("flushing the last spans to the OTLP collector failed: {e}");
        }
    }
}

/// The `tracing` layer and the exporter pipeline for `config`. Must run inside a tokio
/// runtime (the gRPC channel lives on it); connects lazily, so an unreachable collector
/// does not fail it.
pub fn install<S>(config: &OtlpConfig) -> Result<(impl Layer<S> + Send + Sync, Telemetry)>
where
    S: Subscriber + for<'a> LookupSpan<'a> + Send + Sync,
{
    config.validate()?;
    let exporter = opentelemetry_otlp::SpanExporter::builder()
        .with_tonic()
        .with_endpoint(config.endpoint.clone())
        .with_timeout(EXPORT_TIMEOUT)
        .build()
        .with_context(|| format!("the OTLP exporter for {}", config.endpoint))?;
    let provider = SdkTracerProvider::builder()
        .with_batch_exporter(WarnOnFailure {
            inner: exporter,
            endpoint: config.endpoint.clone(),
            failing: AtomicBool::new(false),
        })
        .with_resource(
            Resource::builder()
                .with_service_name(config.service_name.clone())
                .build(),
        )
        .build();
    let tracer = provider.tracer("shapecomplete");
    let layer = tracing_opentelemetry::layer()
        .with_tracer(tracer.clone())
        .with_location(false)
        .with_threads(false)
        .with_target(false)
        .with_tracked_inactivity(false)
        .with_filter(tracing_subscriber::filter::filter_fn(|meta| {
            if meta.is_span() {
                meta.target() == REQUEST_TARGET
            } else {
                meta.target().starts_with("shapecomplete") && *meta.level() <= tracing::Level::WARN
            }
        }));
    Ok((layer, Telemetry { provider, tracer }))
}

/// Delegates to the OTLP exporter and logs the first failure of a run of failures.
#[derive(Debug)]
struct WarnOnFailure<E> {
    inner: E,
    endpoint: String,
    failing: AtomicBool,
}

impl<E: SpanExporter> SpanExporter for WarnOnFailure<E> {
    async fn export(&self, batch: Vec<SpanData>) -> OTelSdkResult {
        let spans = batch.len();
        let r = self.inner.export(batch).await;
        match &r {
            Err(e) if !self.failing.swap(true, Ordering::Relaxed) => tracing::warn!(
                endpoint = %self.endpoint,
                spans,
                "OTLP trace export failed (requests are not affected; spans are dropped \
                 until the collector answers): {e}"
            ),
            Ok(()) if self.failing.swap(false, Ordering::Relaxed) => {
                tracing::info!(endpoint = %self.endpoint, "OTLP trace export works again")
            }
            _ => {}
        }
        r
    }

    fn shutdown_with_timeout(&self, timeout: Duration) -> OTelSdkResult {
        self.inner.shutdown_with_timeout(timeout)
    }

    fn force_flush(&self) -> OTelSdkResult {
        self.inner.force_flush()
    }

    fn set_resource(&mut self, resource: &Resource) {
        self.inner.set_resource(resource);
    }
}

struct Headers<'a>(&'a HeaderMap);

impl Extractor for Headers<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).and_then(|v| v.to_str().ok())
    }

    fn keys(&self) -> Vec<&str> {
        self.0.keys().map(HeaderName::as_str).collect()
    }
}

struct HeadersMut<'a>(&'a mut HeaderMap);

impl Injector for HeadersMut<'_> {
    fn set(&mut self, key: &str, value: String) {
        if let (Ok(k), Ok(v)) = (
            HeaderName::from_bytes(key.as_bytes()),
            HeaderValue::from_str(&value),
        ) {
            self.0.insert(k, v);
        }
    }
}

/// The remote parent named by a valid W3C `traceparent` (with its `tracestate`), if
/// any; `None` for a missing or invalid one.
pub fn parent_from(headers: &HeaderMap) -> Option<Context> {
    let cx = TraceContextPropagator::new().extract(&Headers(headers));
    cx.span().span_context().is_valid().then_some(cx)
}

/// Makes a new (not yet entered) request span a child of the request's `traceparent`,
/// when export is on and the header is valid.
pub fn adopt_parent(span: &tracing::Span, headers: &HeaderMap) {
    if !enabled() {
        return;
    }
    if let Some(cx) = parent_from(headers) {
        let _ = span.set_parent(cx);
    }
}

/// Writes the `traceparent` (and `tracestate`) of `span` into `headers`, when export is
/// on and the span is recorded.
pub fn echo(span: &tracing::Span, headers: &mut HeaderMap) {
    if !enabled() {
        return;
    }
    let cx = span.context();
    if cx.span().span_context().is_valid() {
        TraceContextPropagator::new().inject_context(&cx, &mut HeadersMut(headers));
    }
}

/// Renames the (started) OpenTelemetry span of `span`, when export is on.
pub fn rename(span: &tracing::Span, name: String) {
    if enabled() {
        span.context().span().update_name(name);
    }
}

/// The current OpenTelemetry context, to be attached on another thread ([`carry`]).
pub struct Carried(Option<Context>);

/// The current context (the request span's, on a request's task) when export is on.
pub fn carry() -> Carried {
    Carried(enabled().then(Context::current))
}

impl Carried {
    /// Makes the carried context current on this thread until the guard is dropped.
    pub fn attach(self) -> Option<ContextGuard> {
        self.0.map(Context::attach)
    }
}

/// One finished pipeline stage: a span named `name`, child of the current context's
/// span (the request's), from `millis` ago to now, with `stage` and `millis`
/// attributes. Nothing when export is off or there is no current span.
pub fn stage(name: &'static str, millis: f64) {
    let Some(tracer) = TRACER.get() else {
        return;
    };
    let cx = Context::current();
    if !cx.span().span_context().is_valid() {
        return;
    }
    let end = SystemTime::now();
    let took = Duration::try_from_secs_f64(millis / 1e3).unwrap_or_default();
    let start = end.checked_sub(took).unwrap_or(end);
    let mut span = tracer
        .span_builder(name)
        .with_kind(SpanKind::Internal)
        .with_start_time(start)
        .with_attributes([
            KeyValue::new("stage", name),
            KeyValue::new("millis", millis),
        ])
        .start_with_context(tracer, &cx);
    span.end_with_timestamp(end);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(
                HeaderName::from_bytes(k.as_bytes()).unwrap(),
                HeaderValue::from_str(v).unwrap(),
            );
        }
        h
    }

    #[test]
    fn valid_traceparents_are_parents_and_invalid_ones_are_ignored() {
        let tp = "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01";
        let cx = parent_from(&headers(&[("traceparent", tp), ("tracestate", "k=v")])).unwrap();
        let sc = cx.span().span_context().clone();
        assert_eq!(
            sc.trace_id().to_string(),
            "4bf92f3577b34da6a3ce929d0e0e4736"
        );
        assert_eq!(sc.span_id().to_string(), "00f067aa0ba902b7");
        assert!(sc.is_remote() && sc.is_sampled());
        assert_eq!(sc.trace_state().get("k"), Some("v"));
        for bad in [
            "",
            "garbage",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7",
            "00-00000000000000000000000000000000-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-0000000000000000-01",
            "00-4BF92F3577B34DA6A3CE929D0E0E4736-00f067aa0ba902b7-01x",
            "ff-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01",
        ] {
            assert!(
                parent_from(&headers(&[("traceparent", bad)])).is_none(),
                "{bad:?}"
            );
        }
        assert!(parent_from(&HeaderMap::new()).is_none());
    }

    #[test]
    fn endpoints_are_checked() {
        let c = |e: &str| OtlpConfig {
            endpoint: e.into(),
            service_name: "shapecomplete".into(),
        };
        assert!(c("http://otel-collector:4317").validate().is_ok());
        assert!(c("http://127.0.0.1:4317").validate().is_ok());
        for (bad, says) in [
            ("https://otel:4317", "TLS"),
            ("otel:4317", "http://"),
            ("ftp://otel:4317", "http://"),
            ("not a url", "not a URL"),
        ] {
            let e = c(bad).validate().unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
        let mut n = c("http://otel:4317");
        n.service_name = " ".into();
        assert!(
            n.validate()
                .unwrap_err()
                .to_string()
                .contains("otlp-service-name")
        );
    }

    #[test]
    fn nothing_happens_while_export_is_off() {
        // No layer in this test binary: no tracer, so no parent, echo or stage span.
        assert!(!enabled());
        let span = tracing::info_span!("request");
        let tp = "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01";
        adopt_parent(&span, &headers(&[("traceparent", tp)]));
        let mut out = HeaderMap::new();
        echo(&span, &mut out);
        assert!(out.is_empty());
        assert!(carry().attach().is_none());
        stage("predict", 1.0);
    }
}
