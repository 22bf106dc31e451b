//! The completion service: HTTP (axum) and gRPC (tonic) on one port (HTTP/1.1, h2c and
//! gRPC share the listener; with [`Config::tls`] the port speaks TLS instead, and
//! HTTP/1.1, HTTP/2 and gRPC share it over TLS, see [`tls`]), with limits, metrics,
//! health and graceful shutdown (docs/design.md §6).
//!
//! * [`spawn`] binds the listener at once (liveness answers from the first moment), then
//!   loads the models (and builds/opens the database) in the background;
//!   `GET /v2/health/ready` and the gRPC health service report SERVING only once that
//!   is done, and NOT_SERVING again while draining.
//! * Every completion runs on a blocking thread behind a global limit
//!   ([`limits::Limiter`]): `max_concurrent` at once, `queue` waiting, anything more is
//!   refused at once (HTTP 503 + Retry-After, gRPC RESOURCE_EXHAUSTED).
//! * Optional API keys and a per-client rate limit ([`auth`], [`ratelimit`]) guard
//!   every route but the probes, `/metrics`, the viewer, gRPC health and reflection;
//!   SIGHUP in [`run`] (or [`Handle::reload_keys`]) reloads the key file, and the TLS
//!   certificate and key when TLS is on ([`Handle::reload_tls`]).
//! * [`Handle::shutdown`] (and SIGTERM / SIGINT in [`run`]) stops accepting connections,
//!   lets in-flight requests finish within the grace period, and returns.
//!
//! The wire formats live in [`wire`] (HTTP JSON), [`pb`] (protobuf, generated from
//! `proto/shapecomplete/v1/shapecomplete.proto`) and [`decode`] (shared decoding);
//! the handlers are thin translations around [`job::execute`].
//!
//! The files, each folder importing only those listed before it (and this file, the
//! top, importing them all):
//!
//! * `util` (`hex`, `is_grpc`);
//! * [`observability`]: [`observability::prometheus`] (the service metrics),
//!   [`request_id`], [`tracing_otlp`];
//! * [`error`]: [`ApiError`], the one error type, rendered by itself as an HTTP answer
//!   (JSON body with the request id) or a gRPC status;
//! * [`security`]: [`auth`] (API keys), `guard` (the middleware in front of every
//!   route), [`ratelimit`], [`limits`], [`tls`];
//! * [`config`] (flags and environment);
//! * `state`: the handlers' shared state and how a completion runs on it;
//! * [`transport`]: [`decode`], [`job`], [`wire`], [`pb`], and the HTTP and gRPC
//!   handlers;
//! * [`fuzz`] (the fuzz entry points) and [`probe`] (the HEALTHCHECK client, which
//!   imports no other server module).

pub mod config;
pub mod error;
pub mod fuzz;
pub mod observability;
pub mod probe;
pub mod security;
mod state;
pub mod transport;
mod util;

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use axum::Router;
use axum::http::{HeaderMap, Method, Uri};
use axum::response::{IntoResponse, Response};
use tokio::sync::{oneshot, watch};
use tokio::task::JoinHandle;
use tonic_health::ServingStatus;
use tracing::{error, info, warn};

pub use config::{Config, LogFormat, ServeArgs};
pub use error::{ApiError, ErrorKind};
pub use observability::{request_id, tracing_otlp};
pub use security::{auth, limits, ratelimit, tls};
pub use state::Readiness;
#[doc(hidden)]
pub use state::{TEST_DELAY_HEADER, TEST_PANIC_HEADER};
pub use transport::{decode, job, pb, wire};

use crate::pipeline::{Completer, CompleterConfig};
use observability::prometheus;
use security::guard::{self, Gate};
use security::limits::Limiter;
use state::{AppState, LoadState};
use transport::{grpc, http};

/// Sets the gRPC health of the completion service (and of the server, `""`).
async fn set_health(state: &AppState, status: ServingStatus) {
    state
        .health
        .set_service_status(grpc::SERVICE_NAME, status)
        .await;
    state.health.set_service_status("", status).await;
}

/// A running server (see [`spawn`]). Dropping it also starts a graceful shutdown.
pub struct Handle {
    addr: SocketAddr,
    state: Arc<AppState>,
    stop: Option<oneshot::Sender<()>>,
    server: JoinHandle<std::io::Result<()>>,
    loader: JoinHandle<()>,
}

impl std::fmt::Debug for Handle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Handle")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

/// How a shutdown ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShutdownReport {
    /// Whether every connection finished within the grace period.
    pub drained: bool,
    /// How long the drain took.
    pub elapsed: Duration,
}

impl Handle {
    /// The bound address (the real port when the config asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The current readiness.
    pub fn readiness(&self) -> Readiness {
        self.state.readiness()
    }

    /// Reads the API key file again (what SIGHUP does in [`run`]): `Ok(n)` puts its `n`
    /// keys in force; a bad file, or a server without `--api-keys`, is an error and the
    /// keys in force stay as they were. Logs the outcome either way.
    pub fn reload_keys(&self) -> Result<usize, auth::KeyFileError> {
        reload_keys(&self.state)
    }

    /// Reads the TLS certificate and key again (what SIGHUP does in [`run`] when TLS is
    /// on): `Ok` puts them in force for the next handshakes; a bad file, or a server
    /// without TLS, is an error and the certificate in force stays. Logs the outcome.
    pub fn reload_tls(&self) -> Result<()> {
        reload_tls(&self.state)
    }

    /// Waits until the models are loaded (`Ok`) or loading failed (`Err` with why).
    pub async fn wait_ready(&self) -> Result<(), String> {
        let mut rx = self.state.load.subscribe();
        let s = rx
            .wait_for(|s| !matches!(s, LoadState::Loading))
            .await
            .map_err(|_| "the loader stopped".to_string())?;
        match &*s {
            LoadState::Ready(_) => Ok(()),
            LoadState::Failed(e) => Err(e.clone()),
            LoadState::Loading => Err("still loading".to_string()),
        }
    }

    /// Graceful shutdown: readiness and gRPC health turn NOT_SERVING, the listener
    /// closes (new connections are refused), in-flight requests finish, and idle
    /// connections close. Gives up on what is still running after the configured grace
    /// period.
    pub async fn shutdown(mut self) -> ShutdownReport {
        let t0 = Instant::now();
        self.state.draining.store(true, Ordering::Release);
        set_health(&self.state, ServingStatus::NotServing).await;
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let grace = self.state.config.shutdown_grace;
        let drained = match tokio::time::timeout(grace, &mut self.server).await {
            Ok(Ok(Ok(()))) => true,
            Ok(Ok(Err(e))) => {
                warn!("the server stopped with an error: {e}");
                true
            }
            Ok(Err(e)) => {
                warn!("the server task failed: {e}");
                true
            }
            Err(_) => {
                warn!(
                    grace_secs = grace.as_secs_f64(),
                    "requests still running after the grace period; closing anyway"
                );
                self.server.abort();
                false
            }
        };
        self.loader.abort();
        ShutdownReport {
            drained,
            elapsed: t0.elapsed(),
        }
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        self.state.draining.store(true, Ordering::Release);
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

fn reload_keys(state: &AppState) -> Result<usize, auth::KeyFileError> {
    let r = state.gate.auth.reload();
    let file = state
        .gate
        .auth
        .file()
        .map(|f| f.display().to_string())
        .unwrap_or_default();
    match &r {
        Ok(n) => info!(file = %file, keys = n, "reloaded the API keys"),
        Err(auth::KeyFileError::NotConfigured) => {
            info!("no API key file (--api-keys) to reload")
        }
        Err(e) => error!("reloading the API keys failed; the old keys stay in force: {e}"),
    }
    r
}

fn reload_tls(state: &AppState) -> Result<()> {
    let Some(tls) = &state.tls else {
        anyhow::bail!("TLS is off (no --tls-cert / --tls-key): nothing to reload");
    };
    match tls.reload() {
        Ok(()) => {
            info!(
                cert = %tls.config().cert.display(),
                chain = tls.chain_len(),
                "reloaded the TLS certificate"
            );
            Ok(())
        }
        Err(e) => {
            error!("reloading the TLS certificate failed; the old one stays in force: {e:#}");
            Err(e)
        }
    }
}

/// The start-up work before the first completion: the shape database (the default one
/// is built when `database_dir` holds none), then the models. Runs on a blocking thread.
fn load_completer(config: &Config) -> Result<Completer> {
    let classifier = config.models_dir.join(crate::pipeline::CLASSIFIER_FILE);
    if !classifier.is_file() {
        anyhow::bail!("model file {} not found", classifier.display());
    }
    let built = std::sync::atomic::AtomicUsize::new(0);
    let t0 = Instant::now();
    let tick = || {
        let n = built.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_multiple_of(16) {
            info!(shapes = n, "building the default shape database");
        }
    };
    if !config
        .database_dir
        .join(crate::database::MANIFEST_FILE)
        .exists()
    {
        info!(
            dir = %config.database_dir.display(),
            library = ?config.database_library,
            "no shape database: building the default one"
        );
    }
    let created = crate::database::ensure_default(
        &config.database_dir,
        &classifier,
        config.database_library.as_deref(),
        &tick,
    )
    .with_context(|| {
        format!(
            "preparing the shape database in {}",
            config.database_dir.display()
        )
    })?;
    if created {
        info!(
            dir = %config.database_dir.display(),
            shapes = built.load(Ordering::Relaxed),
            secs = t0.elapsed().as_secs_f64(),
            "built the default shape database"
        );
    }
    let completer = Completer::open(&CompleterConfig {
        models_dir: config.models_dir.clone(),
        database_dir: config.database_dir.clone(),
    })
    .with_context(|| format!("opening the models in {}", config.models_dir.display()))?;
    let search = *completer.heading().1;
    let completer = completer
        .with_heading(config.heading, search)
        .context("heading stage")?
        .with_class_tta(config.class_tta);
    Ok(completer)
}

/// The whole router: HTTP routes, gRPC services (`grpc`, from [`grpc::router`]), and
/// the fallbacks.
fn app(state: Arc<AppState>, grpc: Router) -> Router {
    let app = http::router(state.clone()).merge(grpc).fallback(fallback);
    // Browser viewer (src/web/): the page, its assets and the sample scans.
    let app = app.merge(crate::web::router());
    // API keys and the per-client rate limit, in front of every route.
    let app = app.layer(axum::middleware::from_fn_with_state(
        state.gate.clone(),
        guard::guard,
    ));
    // Outermost: a request id for every request (refusals included), on its log lines.
    app.layer(axum::middleware::from_fn(request_id::layer))
}

/// Unknown paths: UNIMPLEMENTED for gRPC calls, a JSON 404 for everything else.
async fn fallback(method: Method, uri: Uri, headers: HeaderMap) -> Response {
    if util::is_grpc(&headers) {
        let e = ApiError::new(
            ErrorKind::NotFound,
            format!("no gRPC method {}", uri.path()),
        );
        return e.into_grpc_response();
    }
    let e = ApiError::new(
        ErrorKind::NotFound,
        format!("no route for {method} {}", uri.path()),
    );
    let route = "unmatched".to_string();
    prometheus::record_request("http", route, "404".into(), Duration::ZERO);
    e.into_response()
}

/// Starts a server on the current tokio runtime: binds `config.listen` (port 0 picks
/// one; see [`Handle::addr`]), serves at once, and loads the models in the background.
pub async fn spawn(config: Config) -> Result<Handle> {
    config.validate()?;
    let auth = match &config.api_keys {
        Some(file) => auth::Auth::from_file(file)?,
        None => auth::Auth::off(),
    };
    let tls = match &config.tls {
        Some(t) => Some(Arc::new(tls::Tls::load(t)?)),
        None => None,
    };
    prometheus::handle();
    let listener = tokio::net::TcpListener::bind(config.listen)
        .await
        .with_context(|| format!("binding {}", config.listen))?;
    let addr = listener.local_addr()?;
    let (health, health_routes) = grpc::health();
    let (load, _) = watch::channel(LoadState::Loading);
    let gate = Gate {
        auth,
        rate_limit: config.rate_limit.map(ratelimit::RateLimiter::new),
    };
    let state = Arc::new(AppState {
        limiter: Limiter::new(config.max_concurrent, config.queue),
        config,
        load,
        draining: AtomicBool::new(false),
        health,
        gate: Arc::new(gate),
        tls: tls.clone(),
    });
    set_health(&state, ServingStatus::NotServing).await;
    let router = app(state.clone(), grpc::router(state.clone(), health_routes)?);
    let (stop, stopped) = oneshot::channel::<()>();
    let server = tokio::spawn(async move {
        // The peer address keys the rate limit of the clients without an API key.
        let service = router.into_make_service_with_connect_info::<SocketAddr>();
        let stopped = async move {
            let _ = stopped.await;
        };
        match tls {
            // `tap_io` (a no-op) gives the TLS listener axum's `ConnectInfo<SocketAddr>`.
            Some(tls) => {
                let listener = axum::serve::ListenerExt::tap_io(tls.listener(listener), |_| {});
                axum::serve(listener, service)
                    .with_graceful_shutdown(stopped)
                    .await
            }
            None => {
                axum::serve(listener, service)
                    .with_graceful_shutdown(stopped)
                    .await
            }
        }
    });
    match &state.tls {
        Some(t) => info!(
            %addr,
            tls = true,
            cert = %t.config().cert.display(),
            chain = t.chain_len(),
            "listening with TLS (HTTPS: HTTP/1.1, HTTP/2 and gRPC; ALPN h2, http/1.1)"
        ),
        None => info!(%addr, "listening (HTTP/1.1, h2c and gRPC)"),
    }
    log_access_settings(&state, addr);
    if state.config.timeout > state.config.shutdown_grace {
        warn!(
            timeout_secs = state.config.timeout.as_secs_f64(),
            shutdown_grace_secs = state.config.shutdown_grace.as_secs_f64(),
            "the request timeout is longer than the shutdown grace: a drain can cut off \
             requests that are still within their time"
        );
    }
    let loader_state = state.clone();
    let loader = tokio::spawn(async move {
        let t0 = Instant::now();
        let config = loader_state.config.clone();
        let r = tokio::task::spawn_blocking(move || load_completer(&config)).await;
        match r {
            Ok(Ok(completer)) => {
                let shapes = completer.info().database_shapes;
                loader_state
                    .load
                    .send_replace(LoadState::Ready(Arc::new(completer)));
                if !loader_state.draining.load(Ordering::Acquire) {
                    set_health(&loader_state, ServingStatus::Serving).await;
                }
                info!(
                    secs = t0.elapsed().as_secs_f64(),
                    database_shapes = shapes,
                    "ready"
                );
            }
            Ok(Err(e)) => {
                error!("loading failed: {e:#}");
                loader_state
                    .load
                    .send_replace(LoadState::Failed(format!("{e:#}")));
            }
            Err(e) => {
                error!("the loader failed: {e}");
                loader_state
                    .load
                    .send_replace(LoadState::Failed(e.to_string()));
            }
        }
    });
    Ok(Handle {
        addr,
        state,
        stop: Some(stop),
        server,
        loader,
    })
}

/// Logs how access is controlled, and warns loudly when anyone who can reach a
/// non-loopback listener may use the service.
fn log_access_settings(state: &AppState, addr: SocketAddr) {
    let auth = &state.gate.auth;
    match (auth.keys(), auth.file()) {
        (Some(keys), Some(file)) => info!(
            file = %file.display(),
            keys = keys.len(),
            "API keys required (Authorization: Bearer); SIGHUP reloads the file"
        ),
        _ if !addr.ip().is_loopback() => warn!(
            %addr,
            "NO API KEYS: the service listens on a non-loopback address and anyone who \
             can reach it may run completions; start it with --api-keys FILE \
             (shapecomplete keygen NAME makes a key)"
        ),
        _ => {}
    }
    if let Some(r) = &state.gate.rate_limit {
        let per = if auth.enabled() {
            "API key client"
        } else {
            "peer address"
        };
        info!(limit = %r.describe(), per, "per-client rate limit on completions");
    }
}

/// Reloads the API keys (and the TLS certificate when TLS is on) on every SIGHUP (which
/// then never ends the process). The signal handler is installed before this returns,
/// so a SIGHUP right after start-up cannot kill the server.
fn reload_on_sighup(state: Arc<AppState>) -> Option<JoinHandle<()>> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::hangup()) {
            Ok(mut s) => Some(tokio::spawn(async move {
                while s.recv().await.is_some() {
                    info!(signal = "SIGHUP", "reloading the API keys");
                    let _ = reload_keys(&state);
                    if state.tls.is_some() {
                        let _ = reload_tls(&state);
                    }
                }
            })),
            Err(e) => {
                warn!(
                    "cannot listen for SIGHUP (the API keys and the TLS certificate cannot be \
                     reloaded): {e}"
                );
                None
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = state;
        None
    }
}

/// Installs the log subscriber (format from the config, level from `RUST_LOG`,
/// default `info`). Does nothing when one is installed already.
pub fn init_logging(format: LogFormat) {
    let _ = init_telemetry(format, None);
}

/// [`init_logging`], plus the OTLP trace exporter when `otlp` is given (inside a tokio
/// runtime: see [`tracing_otlp::install`]). The returned pipeline is active; flush it
/// with [`tracing_otlp::Telemetry::shutdown`]. `None` when there is no exporter or a
/// subscriber was installed already.
fn init_telemetry(
    format: LogFormat,
    otlp: Option<&tracing_otlp::OtlpConfig>,
) -> Result<Option<tracing_otlp::Telemetry>> {
    use tracing_subscriber::Layer as _;
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let (text, json) = match format {
        LogFormat::Text => (
            Some(
                tracing_subscriber::fmt::layer()
                    .with_ansi(ansi)
                    .with_filter(filter),
            ),
            None,
        ),
        LogFormat::Json => (
            None,
            Some(
                tracing_subscriber::fmt::layer()
                    .json()
                    .flatten_event(true)
                    .with_ansi(ansi)
                    .with_filter(filter),
            ),
        ),
    };
    let (otel, telemetry) = match otlp {
        Some(c) => {
            let (layer, telemetry) = tracing_otlp::install::<tracing_subscriber::Registry>(c)?;
            (Some(layer), Some(telemetry))
        }
        None => (None, None),
    };
    let installed = tracing_subscriber::registry()
        .with(otel)
        .with(text)
        .with(json)
        .try_init()
        .is_ok();
    match telemetry {
        Some(t) if installed => {
            t.activate();
            if let Some(c) = otlp {
                info!(
                    endpoint = %c.endpoint,
                    service_name = %c.service_name,
                    "exporting traces over OTLP/gRPC"
                );
            }
            Ok(Some(t))
        }
        Some(t) => {
            t.shutdown();
            Ok(None)
        }
        None => Ok(None),
    }
}

/// Waits for SIGINT or SIGTERM and names it.
async fn shutdown_signal() -> &'static str {
    let ctrl_c = async {
        match tokio::signal::ctrl_c().await {
            Ok(()) => "SIGINT",
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
                "SIGTERM"
            }
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<&'static str>();
    tokio::select! {
        s = ctrl_c => s,
        s = term => s,
    }
}

/// `shapecomplete serve`: installs logging, runs the server on a runtime of
/// `config.workers` threads until SIGINT / SIGTERM, drains, and returns `Ok` (exit 0).
/// Fails when the port cannot be bound or the models cannot be loaded. A second signal
/// during the drain stops at once.
pub fn run(config: Config) -> Result<()> {
    if let Err(e) = config.validate() {
        init_logging(config.log_format);
        return Err(e);
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(config.workers)
        .thread_name("shapecomplete-io")
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    // The exporter's gRPC channel lives on the runtime.
    let telemetry = {
        let _runtime = runtime.enter();
        init_telemetry(config.log_format, config.otlp.as_ref())?
    };
    let result = runtime.block_on(async move {
        let handle = spawn(config).await?;
        // Ends with the runtime.
        let _reloader = reload_on_sighup(handle.state.clone());
        let first = {
            let failed = async {
                match handle.wait_ready().await {
                    Ok(()) => std::future::pending::<String>().await,
                    Err(e) => e,
                }
            };
            tokio::select! {
                sig = shutdown_signal() => Ok(sig),
                e = failed => Err(e),
            }
        };
        match first {
            Ok(sig) => info!(signal = sig, "shutting down: draining in-flight requests"),
            Err(e) => {
                let _ = handle.shutdown().await;
                return Err(anyhow!("start-up failed: {e}"));
            }
        }
        tokio::select! {
            report = handle.shutdown() => {
                info!(
                    drained = report.drained,
                    secs = report.elapsed.as_secs_f64(),
                    "stopped"
                );
            }
            sig = shutdown_signal() => {
                warn!(signal = sig, "second signal: stopping without waiting");
            }
        }
        Ok(())
    });
    // The last spans (those of the drained requests) go out before the runtime stops.
    if let Some(t) = telemetry {
        let _runtime = runtime.enter();
        t.shutdown();
    }
    // Completions still running on blocking threads are not waited for.
    runtime.shutdown_timeout(Duration::from_secs(1));
    result
}
