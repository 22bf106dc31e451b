//! Service configuration: a plain [`Config`] (tests build it directly) and the
//! `shapecomplete serve` flags ([`ServeArgs`]), each with its environment variable.
//! Imports the server's `security` (rate limit, TLS) and `observability` (OTLP) for
//! their settings, and `crate::heading`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};

use crate::heading::HeadingMode;

pub use crate::server::observability::tracing_otlp::OtlpConfig;
pub use crate::server::security::ratelimit::RateLimit;
pub use crate::server::security::tls::TlsConfig;

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per event.
    Json,
}

/// Everything the service runs with.
#[derive(Debug, Clone)]
pub struct Config {
    /// Address to listen on (HTTP/1.1, h2c and gRPC on the same port); port 0 picks a
    /// free port ([`super::Handle::addr`] tells which).
    pub listen: SocketAddr,
    /// Directory holding `classifier.onnx` and `epn.onnx`.
    pub models_dir: PathBuf,
    /// Directory of the shape database (built at start-up when missing).
    pub database_dir: PathBuf,
    /// A mesh library whose models the default database also holds when it is built at
    /// start-up (procedural shapes plus the library's database part); `None`: procedural
    /// shapes only.
    pub database_library: Option<PathBuf>,
    /// Threads of the async runtime (network I/O and protocol work) in [`super::run`].
    pub workers: usize,
    /// Completions running at once (each on a blocking thread).
    pub max_concurrent: usize,
    /// Requests allowed to wait for a free slot beyond `max_concurrent`; any more are
    /// refused at once (HTTP 503 + Retry-After, gRPC RESOURCE_EXHAUSTED).
    pub queue: usize,
    /// Time limit of one request, queueing included (HTTP 504, gRPC DEADLINE_EXCEEDED).
    pub timeout: Duration,
    /// Largest request body (HTTP) or message (gRPC), in bytes (HTTP 413).
    pub body_limit_bytes: usize,
    /// Largest number of depth frames in one request or stream.
    pub max_frames: usize,
    /// How long a shutdown waits for in-flight requests before it gives up on them.
    pub shutdown_grace: Duration,
    /// Log output format (used by [`super::run`], which installs the subscriber).
    pub log_format: LogFormat,
    /// Heading stage of every completion: [`HeadingMode::Estimate`] (default) for scans
    /// at any rotation about the up axis (see docs/eval.md), [`HeadingMode::Canonical`]
    /// when the apps send scans at the canonical heading.
    pub heading: HeadingMode,
    /// The classify stage's test-time augmentation ([`crate::pipeline::Completer::with_class_tta`]).
    pub class_tta: bool,
    /// API key file (see [`super::auth`]): `None` (default) lets every request in; with
    /// a file, every route but the probes, `/metrics`, the viewer, gRPC health and
    /// reflection needs `Authorization: Bearer <key>`.
    pub api_keys: Option<PathBuf>,
    /// Per-client token bucket for completion requests (see [`super::ratelimit`]);
    /// `None` (default): no per-client limit.
    pub rate_limit: Option<RateLimit>,
    /// In-process TLS (see [`super::tls`]): `None` (default) serves plain HTTP/1.1, h2c
    /// and gRPC; with a certificate and key the same port speaks only TLS (ALPN `h2` and
    /// `http/1.1`: HTTPS, HTTP/2 and gRPC over TLS).
    pub tls: Option<TlsConfig>,
    /// OpenTelemetry trace export over OTLP/gRPC (see [`super::tracing_otlp`]); used by
    /// [`super::run`], which installs the exporter with the log subscriber. `None`
    /// (default): no export.
    pub otlp: Option<OtlpConfig>,
    /// Test hooks: when set, a request carrying the header (or gRPC metadata)
    /// `x-shapecomplete-test-panic` panics inside its handler (so tests can check that a
    /// panic becomes a 500 / INTERNAL and the server keeps serving), and one carrying
    /// `x-shapecomplete-test-delay-ms: N` sleeps N ms in its completion slot before the
    /// work (so tests can hold slots deterministically). Never set it in production; no
    /// flag or environment variable sets it.
    #[doc(hidden)]
    pub test_hooks: bool,
}

/// The number of CPU cores (at least 1).
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

impl Default for Config {
    fn default() -> Self {
        let cores = cores();
        Config {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            models_dir: PathBuf::from("models"),
            database_dir: PathBuf::from("data/database"),
            database_library: None,
            workers: cores,
            max_concurrent: cores,
            queue: 4 * cores,
            timeout: Duration::from_secs(30),
            body_limit_bytes: 32 << 20,
            max_frames: 64,
            shutdown_grace: Duration::from_secs(30),
            log_format: LogFormat::Text,
            heading: HeadingMode::Estimate,
            class_tta: false,
            api_keys: None,
            rate_limit: None,
            tls: None,
            otlp: None,
            test_hooks: false,
        }
    }
}

impl Config {
    /// Checks the values; the message names the setting.
    pub fn validate(&self) -> Result<()> {
        if self.workers == 0 {
            bail!("workers must be at least 1");
        }
        if self.max_concurrent == 0 {
            bail!("max_concurrent must be at least 1");
        }
        if self.timeout.is_zero() {
            bail!("timeout must be positive");
        }
        if self.body_limit_bytes < 1024 {
            bail!(
                "body_limit_bytes must be at least 1024, got {}",
                self.body_limit_bytes
            );
        }
        if self.max_frames == 0 {
            bail!("max_frames must be at least 1");
        }
        if let Some(otlp) = &self.otlp {
            otlp.validate()?;
        }
        Ok(())
    }
}

/// Flags of `shapecomplete serve`; every flag also reads an environment variable.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (HTTP and gRPC share it).
    #[arg(long, env = "SHAPECOMPLETE_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Directory with classifier.onnx and epn.onnx.
    #[arg(long, env = "SHAPECOMPLETE_MODELS", default_value = "models")]
    pub models: PathBuf,
    /// Directory of the shape database (built on first start when missing).
    #[arg(long, env = "SHAPECOMPLETE_DATABASE", default_value = "data/database")]
    pub database: PathBuf,
    /// When the default database is built on first start: also the models of this mesh
    /// library (of the real library of `shapecomplete-train import-catalog`, its
    /// database part). Without it: procedural shapes only.
    #[arg(long, env = "SHAPECOMPLETE_DATABASE_LIBRARY")]
    pub database_library: Option<PathBuf>,
    /// Async runtime threads [default: CPU cores].
    #[arg(long, env = "SHAPECOMPLETE_WORKERS")]
    pub workers: Option<usize>,
    /// Completions running at once [default: CPU cores].
    #[arg(long, env = "SHAPECOMPLETE_MAX_CONCURRENT")]
    pub max_concurrent: Option<usize>,
    /// Requests that may wait beyond max-concurrent; more get 503 at once [default: 4 ×
    /// CPU cores].
    #[arg(long, env = "SHAPECOMPLETE_QUEUE")]
    pub queue: Option<usize>,
    /// Time limit of one request in seconds (queueing included); keep it at most the
    /// shutdown grace, so that a drain never cuts off a request that is within its time.
    #[arg(long, env = "SHAPECOMPLETE_TIMEOUT_SECS", default_value_t = 30.0)]
    pub timeout_secs: f64,
    /// Largest request body / gRPC message in bytes.
    #[arg(long, env = "SHAPECOMPLETE_BODY_LIMIT_BYTES", default_value_t = 32 << 20)]
    pub body_limit_bytes: usize,
    /// Largest number of depth frames per request.
    #[arg(long, env = "SHAPECOMPLETE_MAX_FRAMES", default_value_t = 64)]
    pub max_frames: usize,
    /// Seconds a shutdown waits for in-flight requests.
    #[arg(
        long,
        env = "SHAPECOMPLETE_SHUTDOWN_GRACE_SECS",
        default_value_t = 30.0
    )]
    pub shutdown_grace_secs: f64,
    /// Log format (the level comes from RUST_LOG, default info).
    #[arg(long, env = "SHAPECOMPLETE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Heading stage: `estimate` (search the object's yaw about the up axis, complete in
    /// the canonical frame, turn the answer back; the default) or `canonical` (scans
    /// arrive with the object's front towards +z).
    #[arg(long, env = "SHAPECOMPLETE_HEADING", default_value = "estimate", value_parser = parse_heading)]
    pub heading: HeadingMode,
    /// Average the classifier over the scan and its six 1-voxel shifts (7 classifier
    /// runs, ~+15 ms per completion on 2 cores; +2.6 / +3.1 points of classification on
    /// the validation splits, none on the test split) [default: off].
    #[arg(long, env = "SHAPECOMPLETE_CLASS_TTA")]
    pub class_tta: bool,
    /// API key file: lines of `<sha-256 hex of a key> <client name>` (`shapecomplete
    /// keygen NAME` prints a key and its line); reloaded on SIGHUP. Without it every
    /// request is let in.
    #[arg(long, env = "SHAPECOMPLETE_API_KEYS_FILE", value_name = "FILE")]
    pub api_keys: Option<PathBuf>,
    /// Completion requests per client (API key, or peer address without keys): N/s, N/m
    /// or N/h, e.g. 5/s; more get 429 [default: no limit].
    #[arg(long, env = "SHAPECOMPLETE_RATE_LIMIT", value_name = "N/s")]
    pub rate_limit: Option<String>,
    /// Requests a client may send at once before the rate applies [default: N of
    /// --rate-limit].
    #[arg(long, env = "SHAPECOMPLETE_BURST")]
    pub burst: Option<u32>,
    /// PEM certificate chain (the server's own certificate first): the port then speaks
    /// TLS only (HTTPS, HTTP/2 and gRPC over TLS; ALPN h2, http/1.1). Needs --tls-key;
    /// reloaded on SIGHUP [default: no TLS].
    #[arg(long, env = "SHAPECOMPLETE_TLS_CERT", value_name = "PEM")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of the certificate (PKCS#8, PKCS#1 or SEC1, unencrypted). Needs
    /// --tls-cert.
    #[arg(long, env = "SHAPECOMPLETE_TLS_KEY", value_name = "PEM")]
    pub tls_key: Option<PathBuf>,
    /// Export traces (a span per request, one per pipeline stage) to this OpenTelemetry
    /// collector's OTLP/gRPC endpoint, e.g. http://otel-collector:4317 [default: off].
    #[arg(long, env = "SHAPECOMPLETE_OTLP_ENDPOINT", value_name = "URL")]
    pub otlp_endpoint: Option<String>,
    /// The service.name of the exported traces.
    #[arg(
        long,
        env = "SHAPECOMPLETE_OTLP_SERVICE_NAME",
        default_value = "shapecomplete"
    )]
    pub otlp_service_name: String,
}

fn parse_heading(s: &str) -> Result<HeadingMode, String> {
    HeadingMode::parse(s).ok_or_else(|| format!("use canonical or estimate, got {s:?}"))
}

fn seconds(name: &str, s: f64) -> Result<Duration> {
    if !(s.is_finite() && s > 0.0 && s < 1e9) {
        bail!("{name} must be a positive number of seconds, got {s}");
    }
    Ok(Duration::from_secs_f64(s))
}

impl ServeArgs {
    /// The configuration these flags describe (validated).
    pub fn into_config(self) -> Result<Config> {
        let d = Config::default();
        let max_concurrent = self.max_concurrent.unwrap_or(d.max_concurrent);
        let rate_limit = match (&self.rate_limit, self.burst) {
            (Some(rate), burst) => Some(
                RateLimit::parse(rate, burst)
                    .map_err(|e| anyhow::anyhow!("--rate-limit / SHAPECOMPLETE_RATE_LIMIT: {e}"))?,
            ),
            (None, Some(_)) => bail!("--burst needs --rate-limit"),
            (None, None) => None,
        };
        let tls = match (self.tls_cert, self.tls_key) {
            (Some(cert), Some(key)) => Some(TlsConfig::new(cert, key)),
            (None, None) => None,
            (Some(_), None) => bail!(
                "--tls-cert (SHAPECOMPLETE_TLS_CERT) needs --tls-key (SHAPECOMPLETE_TLS_KEY): \
                 give both or neither"
            ),
            (None, Some(_)) => bail!(
                "--tls-key (SHAPECOMPLETE_TLS_KEY) needs --tls-cert (SHAPECOMPLETE_TLS_CERT): \
                 give both or neither"
            ),
        };
        let config = Config {
            listen: self.listen,
            models_dir: self.models,
            database_dir: self.database,
            database_library: self.database_library,
            workers: self.workers.unwrap_or(d.workers),
            max_concurrent,
            queue: self.queue.unwrap_or(4 * max_concurrent),
            timeout: seconds("timeout-secs", self.timeout_secs)?,
            body_limit_bytes: self.body_limit_bytes,
            max_frames: self.max_frames,
            shutdown_grace: seconds("shutdown-grace-secs", self.shutdown_grace_secs)?,
            log_format: self.log_format,
            heading: self.heading,
            class_tta: self.class_tta,
            api_keys: self.api_keys,
            rate_limit,
            tls,
            otlp: self.otlp_endpoint.map(|endpoint| OtlpConfig {
                endpoint,
                service_name: self.otlp_service_name,
            }),
            test_hooks: false,
        };
        config.validate()?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }

    #[test]
    fn flags_become_a_config() {
        let cli = Cli::try_parse_from([
            "x",
            "--listen",
            "0.0.0.0:0",
            "--max-concurrent",
            "3",
            "--timeout-secs",
            "2.5",
            "--log-format",
            "json",
        ])
        .unwrap();
        let c = cli.serve.into_config().unwrap();
        assert_eq!(c.listen.port(), 0);
        assert_eq!(c.max_concurrent, 3);
        assert_eq!(c.queue, 12);
        assert_eq!(c.timeout, Duration::from_millis(2500));
        assert_eq!(c.log_format, LogFormat::Json);
        assert_eq!(c.models_dir, PathBuf::from("models"));
        assert!(!c.test_hooks);
        assert_eq!(c.heading, HeadingMode::Estimate);
        let c = Cli::try_parse_from(["x", "--heading", "canonical"]).unwrap();
        assert_eq!(
            c.serve.into_config().unwrap().heading,
            HeadingMode::Canonical
        );
        let e = Cli::try_parse_from(["x", "--heading", "sideways"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("canonical or estimate"), "{e}");

        let bad = Cli::try_parse_from(["x", "--timeout-secs", "0"]).unwrap();
        let e = bad.serve.into_config().unwrap_err().to_string();
        assert!(e.contains("timeout-secs"), "{e}");
        let bad = Cli::try_parse_from(["x", "--max-concurrent", "0"]).unwrap();
        assert!(bad.serve.into_config().is_err());
        assert!(Cli::try_parse_from(["x", "--listen", "nowhere"]).is_err());
        // Keys and rate limits are off by default.
        let d = Cli::try_parse_from(["x"])
            .unwrap()
            .serve
            .into_config()
            .unwrap();
        assert!(d.api_keys.is_none() && d.rate_limit.is_none());
        // So is trace export.
        assert!(d.otlp.is_none());
    }

    #[test]
    fn otlp_flags() {
        let c = Cli::try_parse_from(["x", "--otlp-endpoint", "http://otel:4317"])
            .unwrap()
            .serve
            .into_config()
            .unwrap();
        let o = c.otlp.unwrap();
        assert_eq!(o.endpoint, "http://otel:4317");
        assert_eq!(o.service_name, "shapecomplete");
        let c = Cli::try_parse_from([
            "x",
            "--otlp-endpoint",
            "http://10.0.0.7:4317",
            "--otlp-service-name",
            "sc-eu",
        ])
        .unwrap()
        .serve
        .into_config()
        .unwrap();
        assert_eq!(c.otlp.unwrap().service_name, "sc-eu");
        let e = Cli::try_parse_from(["x", "--otlp-endpoint", "otel:4317"])
            .unwrap()
            .serve
            .into_config()
            .unwrap_err()
            .to_string();
        assert!(e.contains("otlp-endpoint") && e.contains("http://"), "{e}");
    }

    #[test]
    fn keys_and_rate_limit_flags() {
        let c = Cli::try_parse_from([
            "x",
            "--api-keys",
            "/etc/sc/keys",
            "--rate-limit",
            "30/m",
            "--burst",
            "3",
        ])
        .unwrap()
        .serve
        .into_config()
        .unwrap();
        assert_eq!(c.api_keys, Some(PathBuf::from("/etc/sc/keys")));
        let r = c.rate_limit.unwrap();
        assert_eq!((r.per_second(), r.burst()), (0.5, 3));
        let c = Cli::try_parse_from(["x", "--rate-limit", "5/s"]).unwrap();
        assert_eq!(
            c.serve.into_config().unwrap().rate_limit.unwrap().burst(),
            5
        );
        let e = Cli::try_parse_from(["x", "--burst", "3"])
            .unwrap()
            .serve
            .into_config()
            .unwrap_err()
            .to_string();
        assert!(e.contains("--burst needs --rate-limit"), "{e}");
        let e = Cli::try_parse_from(["x", "--rate-limit", "5 per second"])
            .unwrap()
            .serve
            .into_config()
            .unwrap_err()
            .to_string();
        assert!(e.contains("--rate-limit") && e.contains("N/s"), "{e}");
    }

    #[test]
    fn tls_flags_come_in_pairs() {
        let parse = |args: &[&str]| {
            let mut all = vec!["x"];
            all.extend_from_slice(args);
            Cli::try_parse_from(all).unwrap().serve.into_config()
        };
        assert_eq!(parse(&[]).unwrap().tls, None);
        let c = parse(&[
            "--tls-cert",
            "/etc/sc/tls.crt",
            "--tls-key",
            "/etc/sc/tls.key",
        ])
        .unwrap();
        assert_eq!(
            c.tls,
            Some(TlsConfig::new("/etc/sc/tls.crt", "/etc/sc/tls.key"))
        );
        let e = parse(&["--tls-cert", "/etc/sc/tls.crt"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--tls-cert") && e.contains("needs --tls-key"),
            "{e}"
        );
        let e = parse(&["--tls-key", "/etc/sc/tls.key"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("needs --tls-cert") && e.contains("both or neither"),
            "{e}"
        );
    }
}
