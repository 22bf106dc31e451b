//! The state every handler shares ([`AppState`]): the config, the model loading
//! ([`Readiness`]), the limiter of running completions, the access gate (API keys and
//! rate limit), the TLS certificate and the gRPC health reporter; and how a completion
//! runs on it: admitted, on a blocking thread in a running slot, cut off at its
//! deadline, cancelled when the client goes away. Also the test hooks. Imports the
//! server's `config`, `error`, `security` and `observability`, and `crate::pipeline`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tokio::sync::watch;
use tonic_health::server::HealthReporter;
use tracing::error;

use crate::pipeline::Completer;
use crate::server::config::Config;
use crate::server::error::{ApiError, ErrorKind};
use crate::server::observability::{prometheus, tracing_otlp};
use crate::server::security::guard::Gate;
use crate::server::security::limits::{Admission, Limiter};
use crate::server::security::tls::Tls;

/// Header (HTTP) or metadata key (gRPC) that makes a handler panic when
/// [`Config::test_hooks`] is set.
#[doc(hidden)]
pub const TEST_PANIC_HEADER: &str = "x-shapecomplete-test-panic";

/// Header (HTTP) or metadata key (gRPC) that makes a completion sleep this many
/// milliseconds in its slot when [`Config::test_hooks`] is set.
#[doc(hidden)]
pub const TEST_DELAY_HEADER: &str = "x-shapecomplete-test-delay-ms";

/// The test delay a request asks for (0 unless test hooks are on), at most 60 s.
pub(crate) fn test_delay(config: &Config, value: Option<&str>) -> Duration {
    if !config.test_hooks {
        return Duration::ZERO;
    }
    let ms = value
        .and_then(|v| v.trim().parse::<u64>().ok())
        .unwrap_or(0);
    Duration::from_millis(ms.min(60_000))
}

/// Where the model loading stands.
#[derive(Clone)]
pub(crate) enum LoadState {
    Loading,
    Ready(Arc<Completer>),
    Failed(String),
}

/// What `GET /v2/health/ready` says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Readiness {
    /// Models (and database) still loading.
    Loading,
    /// Serving completions.
    Ready,
    /// Loading failed (the message says why).
    Failed(String),
    /// Shutting down: finishing in-flight requests.
    Draining,
}

/// Sets a job's cancel flag when dropped while armed.
struct CancelOnDrop {
    flag: Arc<AtomicBool>,
    armed: bool,
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if self.armed {
            self.flag.store(true, Ordering::Relaxed);
        }
    }
}

/// State shared by all handlers.
pub(crate) struct AppState {
    pub(crate) config: Config,
    pub(crate) load: watch::Sender<LoadState>,
    pub(crate) draining: AtomicBool,
    pub(crate) limiter: Limiter,
    pub(crate) health: HealthReporter,
    /// The API keys and the rate limit (the state of [`Gate`]'s middleware).
    pub(crate) gate: Arc<Gate>,
    pub(crate) tls: Option<Arc<Tls>>,
}

/// The text of a panic payload.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-text panic payload)".to_string()
    }
}

impl AppState {
    pub(crate) fn readiness(&self) -> Readiness {
        if self.draining.load(Ordering::Acquire) {
            return Readiness::Draining;
        }
        match &*self.load.borrow() {
            LoadState::Loading => Readiness::Loading,
            LoadState::Ready(_) => Readiness::Ready,
            LoadState::Failed(e) => Readiness::Failed(e.clone()),
        }
    }

    /// The completer, or UNAVAILABLE while loading / after a failed load.
    pub(crate) fn completer(&self) -> Result<Arc<Completer>, ApiError> {
        match &*self.load.borrow() {
            LoadState::Ready(c) => Ok(c.clone()),
            LoadState::Loading => {
                prometheus::record_rejection("unavailable");
                Err(ApiError::new(
                    ErrorKind::Unavailable,
                    "not ready: the models are still loading; retry shortly",
                ))
            }
            LoadState::Failed(e) => {
                prometheus::record_rejection("unavailable");
                Err(ApiError::new(
                    ErrorKind::Unavailable,
                    format!("not ready: loading the models failed: {e}"),
                ))
            }
        }
    }

    /// A place in the limiter, or OVERLOADED at once.
    pub(crate) fn admit(&self) -> Result<Admission, ApiError> {
        self.limiter.try_admit().ok_or_else(|| {
            prometheus::record_rejection("overloaded");
            ApiError::new(
                ErrorKind::Overloaded,
                format!(
                    "overloaded: {} completions are running and {} waiting; retry later",
                    self.config.max_concurrent, self.config.queue
                ),
            )
        })
    }

    /// Runs `f` on a blocking thread once a running slot is free; the slot is held
    /// until `f` returns (even when the caller stopped waiting). A panic in `f` becomes
    /// an internal error.
    pub(crate) async fn blocking<T, F>(&self, admission: &Admission, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce(&Completer) -> Result<T, ApiError> + Send + 'static,
    {
        self.completer()?;
        let slot = admission.slot().await;
        self.blocking_in(slot, f).await
    }

    /// [`Self::blocking`] in a running slot the caller already holds (e.g. from
    /// [`Admission::try_slot`]).
    pub(crate) async fn blocking_in<T, F>(
        &self,
        slot: tokio::sync::OwnedSemaphorePermit,
        f: F,
    ) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce(&Completer) -> Result<T, ApiError> + Send + 'static,
    {
        let completer = self.completer()?;
        // The request's span (and so its id) goes along to the blocking thread.
        // So does its trace context (the pipeline stages' spans are its children).
        let span = tracing::Span::current();
        let trace = tracing_otlp::carry();
        let joined = tokio::task::spawn_blocking(move || {
            let _slot = slot;
            let _trace = trace.attach();
            span.in_scope(|| f(&completer))
        })
        .await;
        match joined {
            Ok(r) => r,
            Err(e) if e.is_panic() => {
                let what = panic_message(e.into_panic().as_ref());
                error!(panic = %what, "a completion panicked");
                Err(ApiError::internal(
                    "internal error: the completion panicked (see the server log)",
                ))
            }
            Err(e) => Err(ApiError::internal(format!(
                "the completion was cancelled: {e}"
            ))),
        }
    }

    /// `fut` cut off at `deadline` (TIMEOUT; `cancel` is then set so that running work
    /// stops at its next check).
    pub(crate) async fn with_deadline<T>(
        &self,
        deadline: Instant,
        cancel: &AtomicBool,
        fut: impl Future<Output = Result<T, ApiError>>,
    ) -> Result<T, ApiError> {
        match tokio::time::timeout_at(deadline.into(), fut).await {
            Ok(r) => r,
            Err(_) => {
                cancel.store(true, Ordering::Relaxed);
                prometheus::record_rejection("timeout");
                Err(ApiError::new(
                    ErrorKind::Timeout,
                    format!(
                        "timeout: the request did not finish within {:.1} s",
                        self.config.timeout.as_secs_f64()
                    ),
                ))
            }
        }
    }

    /// One admitted, limited, time-bounded blocking job (see [`AppState::blocking`]).
    pub(crate) async fn run<T, F>(&self, deadline: Instant, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce(&Completer, &AtomicBool) -> Result<T, ApiError> + Send + 'static,
    {
        self.completer()?;
        let admission = self.admit()?;
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = cancel.clone();
        // A client that goes away drops this future: the job then stops at its next
        // check instead of finishing work nobody waits for.
        let mut abandoned = CancelOnDrop {
            flag: cancel.clone(),
            armed: true,
        };
        let work = self.blocking(&admission, move |c| f(c, &flag));
        let r = self.with_deadline(deadline, &cancel, work).await;
        abandoned.armed = false;
        r
    }
}
