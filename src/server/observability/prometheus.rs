//! Prometheus metrics of the service (served as text at `GET /metrics`): every service
//! metric is named, described and recorded here (the crate's `metrics` module is the
//! other kind: completion quality). Imports nothing of the crate.
//!
//! | name | kind | labels |
//! |---|---|---|
//! | `shapecomplete_requests_total` | counter | `protocol` (http, grpc), `route`, `status` (HTTP code or gRPC code name) |
//! | `shapecomplete_request_duration_seconds` | histogram | `protocol`, `route` |
//! | `shapecomplete_stage_duration_seconds` | histogram | `stage` (fuse, floor, heading, classify, predict, retrieve, synthesize_64, synthesize_128, mesh, heading_restore, optimize) |
//! | `shapecomplete_rejected_total` | counter | `reason` (overloaded, timeout, unavailable, unauthenticated, rate_limited) |
//! | `shapecomplete_rate_limited_total` | counter | `client` (the API key's client name, or `anonymous` for the clients without a key) |
//! | `shapecomplete_tls_handshake_failures_total` | counter | `reason` (error: not TLS, no common protocol, an untrusted certificate, …; timeout) — with TLS on only |
//! | `shapecomplete_in_flight` | gauge | completions running now |
//! | `shapecomplete_queued` | gauge | requests admitted and waiting for a slot (or streaming frames) |
//! | `shapecomplete_ready` | gauge | 1 when the models are loaded and the server is not draining |
//!
//! The counters and histograms go through the process-wide `metrics` recorder (several
//! servers in one process, as in tests, share them); the gauges are read from the
//! serving server's own state at each scrape.

use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

/// Requests by protocol, route and status.
pub const REQUESTS: &str = "shapecomplete_requests_total";
/// Request latency.
pub const REQUEST_SECONDS: &str = "shapecomplete_request_duration_seconds";
/// Per-stage latency.
pub const STAGE_SECONDS: &str = "shapecomplete_stage_duration_seconds";
/// Failed TLS handshakes, by reason (`timeout`, `error`).
pub const HANDSHAKE_FAILURES: &str = "shapecomplete_tls_handshake_failures_total";
/// Requests refused or cut off by a limit.
pub const REJECTED: &str = "shapecomplete_rejected_total";
/// Completion requests refused by the per-client rate limit.
pub const RATE_LIMITED: &str = "shapecomplete_rate_limited_total";
/// Completions running.
pub const IN_FLIGHT: &str = "shapecomplete_in_flight";
/// Requests waiting for a slot.
pub const QUEUED: &str = "shapecomplete_queued";
/// Readiness.
pub const READY: &str = "shapecomplete_ready";

/// Histogram buckets in seconds (1 ms … 2 min).
const BUCKETS: [f64; 16] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0,
];

static HANDLE: OnceLock<Option<PrometheusHandle>> = OnceLock::new();

/// The process-wide Prometheus handle, installing the recorder on first use. `None`
/// when another global recorder was installed first (then `/metrics` says so).
pub fn handle() -> Option<&'static PrometheusHandle> {
    HANDLE
        .get_or_init(|| {
            let recorder = PrometheusBuilder::new()
                .set_buckets_for_metric(Matcher::Suffix("_seconds".into()), &BUCKETS)
                .expect("static, non-empty buckets")
                .build_recorder();
            let handle = recorder.handle();
            if metrics::set_global_recorder(recorder).is_err() {
                tracing::warn!("a metrics recorder is already installed; /metrics stays empty");
                return None;
            }
            describe();
            let upkeep = handle.clone();
            // Histograms are drained into their buckets by the upkeep; without it they
            // would grow with every sample.
            let spawned = std::thread::Builder::new()
                .name("metrics-upkeep".into())
                .spawn(move || {
                    loop {
                        std::thread::sleep(Duration::from_secs(5));
                        upkeep.run_upkeep();
                    }
                });
            if let Err(e) = spawned {
                tracing::warn!("could not start the metrics upkeep thread: {e}");
            }
            Some(handle)
        })
        .as_ref()
}

fn describe() {
    metrics::describe_counter!(REQUESTS, "Requests by protocol, route and status.");
    metrics::describe_histogram!(
        REQUEST_SECONDS,
        metrics::Unit::Seconds,
        "Request latency by protocol and route."
    );
    metrics::describe_histogram!(
        STAGE_SECONDS,
        metrics::Unit::Seconds,
        "Latency of each pipeline stage."
    );
    metrics::describe_counter!(
        REJECTED,
        "Requests refused or cut off by a limit (overloaded, timeout, unavailable, \
         unauthenticated, rate_limited)."
    );
    metrics::describe_counter!(
        RATE_LIMITED,
        "Completion requests refused by the per-client rate limit, by client name \
         (anonymous: the clients without a key)."
    );
    metrics::describe_counter!(
        HANDSHAKE_FAILURES,
        "TLS handshakes that failed (error) or did not finish in time (timeout)."
    );
}

/// Counts one failed TLS handshake (`reason`: `error` or `timeout`).
pub fn record_tls_handshake_failure(reason: &'static str) {
    metrics::counter!(HANDSHAKE_FAILURES, "reason" => reason).increment(1);
}

/// Counts one finished request.
pub fn record_request(protocol: &'static str, route: String, status: String, elapsed: Duration) {
    metrics::counter!(REQUESTS, "protocol" => protocol, "route" => route.clone(), "status" => status)
        .increment(1);
    metrics::histogram!(REQUEST_SECONDS, "protocol" => protocol, "route" => route)
        .record(elapsed.as_secs_f64());
}

/// Records the time of one pipeline stage.
pub fn record_stage(stage: &'static str, millis: f64) {
    metrics::histogram!(STAGE_SECONDS, "stage" => stage).record(millis / 1e3);
}

/// Counts one rejection, and warns in the log at most once every
/// [`REJECTION_WARN_EVERY`] (with the number refused since the last warning), so an
/// overload does not flood the log.
pub fn record_rejection(reason: &'static str) {
    metrics::counter!(REJECTED, "reason" => reason).increment(1);
    if let Some(n) = REJECTION_LOG.tick(Instant::now()) {
        tracing::warn!(
            refused = n,
            last_reason = reason,
            "refusing requests (overloaded, unavailable, timed out, without a valid key or \
             over a client's rate limit); see {REJECTED}"
        );
    }
}

/// Counts one completion request refused by the rate limit, by client: a key's client
/// name (bounded by the key file) or `anonymous`, `auth::ANONYMOUS` (never a raw address,
/// which would make the label set unbounded).
pub fn record_rate_limited(client: &str) {
    metrics::counter!(RATE_LIMITED, "client" => client.to_string()).increment(1);
    record_rejection("rate_limited");
}

/// How often at most [`record_rejection`] warns.
pub const REJECTION_WARN_EVERY: Duration = Duration::from_secs(10);

static REJECTION_LOG: Throttle = Throttle::new(REJECTION_WARN_EVERY);

/// Lets one event through per period and counts the ones held back.
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    state: Mutex<Option<(Instant, u64)>>,
}

impl Throttle {
    /// A throttle letting one event through per `period`.
    pub const fn new(period: Duration) -> Self {
        Self {
            period,
            state: Mutex::new(None),
        }
    }

    /// Counts an event at `now`; `Some(n)` when it should be reported, `n` being the
    /// events since the last report (this one included).
    pub fn tick(&self, now: Instant) -> Option<u64> {
        let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
        match &mut *st {
            Some((last, n)) if now.duration_since(*last) < self.period => {
                *n += 1;
                None
            }
            Some((last, n)) => {
                let total = *n + 1;
                *last = now;
                *n = 0;
                Some(total)
            }
            None => {
                *st = Some((now, 0));
                Some(1)
            }
        }
    }
}

/// The load of one server at scrape time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gauges {
    /// Completions running.
    pub in_flight: usize,
    /// Requests waiting for a slot.
    pub queued: usize,
    /// Whether the server is ready.
    pub ready: bool,
}

/// The Prometheus text exposition: the recorded counters and histograms, then this
/// server's gauges.
pub fn render(g: Gauges) -> String {
    let mut out = match handle() {
        Some(h) => h.render(),
        None => "# metrics unavailable: another recorder is installed in this process\n".into(),
    };
    if !out.is_empty() && !out.ends_with('\n') {
        out.push('\n');
    }
    let mut gauge = |name: &str, help: &str, v: usize| {
        out.push_str(&format!(
            "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {v}\n"
        ));
    };
    gauge(IN_FLIGHT, "Completions running now.", g.in_flight);
    gauge(
        QUEUED,
        "Requests waiting for a free completion slot.",
        g.queued,
    );
    gauge(
        READY,
        "1 when the server is ready to complete scans.",
        g.ready as usize,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_reports_once_per_period_with_the_count() {
        let t = Throttle::new(Duration::from_secs(10));
        let t0 = Instant::now();
        assert_eq!(t.tick(t0), Some(1));
        for i in 1..=5 {
            assert_eq!(t.tick(t0 + Duration::from_secs(i)), None);
        }
        assert_eq!(t.tick(t0 + Duration::from_secs(10)), Some(6));
        assert_eq!(t.tick(t0 + Duration::from_secs(11)), None);
        assert_eq!(t.tick(t0 + Duration::from_secs(25)), Some(2));
    }
}
