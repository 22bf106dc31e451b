//! The service's small commands: `keygen` (a new API key and its key-file line) and
//! `probe` (the image's health check of a running server). `serve` itself is
//! `server::run`. Imports `server::auth` (key generation) and `server::probe`.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::server::{auth, probe};

/// The flags of `keygen`.
#[derive(clap::Args, Debug)]
pub struct KeygenArgs {
    /// The client's name (letters, digits, '.', '_', '-'; at most 64): it names the
    /// client in the logs and in the rate-limit metrics.
    pub name: String,
}

/// Runs `keygen`: prints the key and the line for the `serve --api-keys` file.
pub fn keygen(a: &KeygenArgs) -> Result<()> {
    let name = a.name.as_str();
    if let Err(e) = auth::check_name(name) {
        bail!("{e}");
    }
    let key =
        auth::generate_key().map_err(|e| anyhow::anyhow!("the OS random source failed: {e}"))?;
    println!("key: {key}");
    println!("line: {}", auth::key_file_line(&key, name));
    Ok(())
}

/// The flags of `probe`.
#[derive(clap::Args, Debug)]
pub struct ProbeArgs {
    /// The server's listen address (an unspecified one such as 0.0.0.0 is probed on
    /// loopback).
    #[arg(long, env = "SHAPECOMPLETE_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// The server's certificate file: speak TLS and accept only the first
    /// certificate of this file (no name or CA check).
    #[arg(long, env = "SHAPECOMPLETE_TLS_CERT", value_name = "PEM")]
    pub tls_cert: Option<PathBuf>,
    /// The path to GET.
    #[arg(long, default_value = "/v2/health/ready")]
    pub path: String,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 2.0)]
    pub timeout_secs: f64,
}

/// Runs `probe`: prints the status; exits the process with 1 unless it is 200.
pub fn probe(a: &ProbeArgs) -> Result<()> {
    let timeout_secs = a.timeout_secs;
    if !(timeout_secs.is_finite() && timeout_secs > 0.0 && timeout_secs <= 3600.0) {
        bail!("--timeout-secs {timeout_secs}: must be above 0 and at most 3600");
    }
    let p = probe::Probe {
        addr: a.listen,
        path: a.path.clone(),
        tls_cert: a.tls_cert.clone(),
        timeout: std::time::Duration::from_secs_f64(timeout_secs),
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the probe's runtime")?;
    let code = rt.block_on(probe::run(&p))?;
    println!("{} {}: {code}", probe::target(p.addr), p.path);
    if code != 200 {
        std::process::exit(1);
    }
    Ok(())
}
