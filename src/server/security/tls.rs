//! In-process TLS on the service's one port (`serve --tls-cert PEM --tls-key PEM`).
//!
//! * [`Tls::load`] reads the PEM certificate chain and private key (PKCS#8, PKCS#1 or
//!   SEC1, unencrypted), checks that the key belongs to the first certificate, and
//!   builds a rustls server config (ring provider, TLS 1.2 and 1.3) that offers ALPN
//!   `h2` and `http/1.1`: HTTP/1.1, HTTP/2 and gRPC (HTTP/2 over TLS) share the port as
//!   they share the plain one. Every problem is an error that names the file.
//! * [`TlsListener`] is an [`axum::serve::Listener`]: it accepts TCP connections and
//!   runs each handshake in its own task (at most [`MAX_PENDING_HANDSHAKES`] at once,
//!   each cut off after [`TlsConfig::handshake_timeout`]), so a slow or silent client
//!   never holds up the others. A failed handshake (plain HTTP on the TLS port, an
//!   untrusted certificate, a timeout) is logged at DEBUG and counted in
//!   `shapecomplete_tls_handshake_failures_total{reason}`; it never stops the server.
//!   Dropping the listener (the start of a graceful shutdown) closes the socket and
//!   abandons the handshakes still running.
//! * [`Tls::reload`] reads the files again and swaps the certificate for the next
//!   handshakes (SIGHUP in [`crate::server::run`], with the API keys); a bad file leaves
//!   the old certificate in force.
//!
//! Imports the server's `observability::prometheus` (the handshake failures).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::JoinSet;
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::crypto::CryptoProvider;
use tokio_rustls::rustls::pki_types::pem::{self, PemObject};
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::rustls::server::{ClientHello, ResolvesServerCert};
use tokio_rustls::rustls::sign::CertifiedKey;
use tokio_rustls::rustls::{self, ServerConfig};
use tokio_rustls::server::TlsStream;
use tracing::{debug, error};

use crate::server::observability::prometheus;

/// Handshakes running at once; beyond it the listener stops accepting until one ends
/// (the kernel's backlog holds the rest).
pub const MAX_PENDING_HANDSHAKES: usize = 1024;

/// The ALPN protocols offered, in the server's order of preference.
pub const ALPN: [&[u8]; 2] = [b"h2", b"http/1.1"];

/// Where the certificate and key are, and how long a handshake may take.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsConfig {
    /// PEM file with the certificate chain, the server's own certificate first.
    pub cert: PathBuf,
    /// PEM file with the private key of the first certificate.
    pub key: PathBuf,
    /// A connection that has not finished its handshake by then is closed.
    pub handshake_timeout: Duration,
}

impl TlsConfig {
    /// The default handshake time limit.
    pub const DEFAULT_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

    /// Certificate and key files with the default handshake timeout.
    pub fn new(cert: impl Into<PathBuf>, key: impl Into<PathBuf>) -> Self {
        TlsConfig {
            cert: cert.into(),
            key: key.into(),
            handshake_timeout: Self::DEFAULT_HANDSHAKE_TIMEOUT,
        }
    }
}

/// The loaded TLS state of a server: the rustls config and the certificate in force.
#[derive(Debug)]
pub struct Tls {
    config: TlsConfig,
    provider: Arc<CryptoProvider>,
    resolver: Arc<Resolver>,
    server: Arc<ServerConfig>,
}

/// Hands out the certificate in force (swapped by [`Tls::reload`]).
#[derive(Debug)]
struct Resolver {
    current: RwLock<Arc<CertifiedKey>>,
}

impl ResolvesServerCert for Resolver {
    fn resolve(&self, _hello: ClientHello<'_>) -> Option<Arc<CertifiedKey>> {
        Some(
            self.current
                .read()
                .unwrap_or_else(|p| p.into_inner())
                .clone(),
        )
    }
}

impl Tls {
    /// Reads and checks the certificate and key; the error names the file and what is
    /// wrong with it.
    pub fn load(config: &TlsConfig) -> Result<Self> {
        if config.handshake_timeout.is_zero() {
            bail!("the TLS handshake timeout must be positive");
        }
        // ring builds with cc alone (aws-lc-rs needs cmake and minutes more on 2 cores).
        // rustls 0.23.48 deprecates it for lacking the post-quantum key exchange
        // (X25519MLKEM768); X25519 and the NIST curves remain.
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let key = load_certified_key(&config.cert, &config.key, &provider)?;
        let resolver = Arc::new(Resolver {
            current: RwLock::new(Arc::new(key)),
        });
        let mut server = ServerConfig::builder_with_provider(provider.clone())
            .with_safe_default_protocol_versions()
            .context("TLS protocol versions")?
            .with_no_client_auth()
            .with_cert_resolver(resolver.clone());
        server.alpn_protocols = ALPN.iter().map(|p| p.to_vec()).collect();
        Ok(Tls {
            config: config.clone(),
            provider,
            resolver,
            server: Arc::new(server),
        })
    }

    /// The files it was loaded from.
    pub fn config(&self) -> &TlsConfig {
        &self.config
    }

    /// The number of certificates in the chain in force.
    pub fn chain_len(&self) -> usize {
        self.resolver
            .current
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .cert
            .len()
    }

    /// Reads the files again; on success the new certificate serves the next
    /// handshakes (open connections keep theirs). On an error the old one stays.
    pub fn reload(&self) -> Result<()> {
        let key = load_certified_key(&self.config.cert, &self.config.key, &self.provider)?;
        *self
            .resolver
            .current
            .write()
            .unwrap_or_else(|p| p.into_inner()) = Arc::new(key);
        Ok(())
    }

    /// A listener speaking TLS on `tcp`.
    pub fn listener(&self, tcp: TcpListener) -> TlsListener {
        TlsListener {
            tcp,
            acceptor: TlsAcceptor::from(self.server.clone()),
            handshake_timeout: self.config.handshake_timeout,
            pending: JoinSet::new(),
        }
    }
}

fn read(path: &Path, what: &str) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading the TLS {what} {}", path.display()))
}

fn pem_error(e: pem::Error, path: &Path, what: &str) -> anyhow::Error {
    anyhow!("the TLS {what} {} is not valid PEM: {e}", path.display())
}

/// The certificate chain and key from their PEM files, checked against each other.
fn load_certified_key(
    cert_path: &Path,
    key_path: &Path,
    provider: &CryptoProvider,
) -> Result<CertifiedKey> {
    let cert_pem = read(cert_path, "certificate")?;
    let chain = CertificateDer::pem_slice_iter(&cert_pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| pem_error(e, cert_path, "certificate"))?;
    if chain.is_empty() {
        bail!(
            "the TLS certificate {} holds no PEM certificate (-----BEGIN CERTIFICATE-----)",
            cert_path.display()
        );
    }
    let key_pem = read(key_path, "key")?;
    let key = match PrivateKeyDer::from_pem_slice(&key_pem) {
        Ok(k) => k,
        Err(pem::Error::NoItemsFound) => bail!(
            "the TLS key {} holds no unencrypted PEM private key (PRIVATE KEY, RSA PRIVATE \
             KEY or EC PRIVATE KEY)",
            key_path.display()
        ),
        Err(e) => return Err(pem_error(e, key_path, "key")),
    };
    CertifiedKey::from_der(chain, key, provider).map_err(|e| match e {
        rustls::Error::InconsistentKeys(rustls::InconsistentKeys::KeyMismatch) => anyhow!(
            "the TLS key {} does not belong to the certificate {} (the first certificate \
             of the file must be the server's own)",
            key_path.display(),
            cert_path.display()
        ),
        e => anyhow!(
            "the TLS certificate {} or key {} cannot be used: {e}",
            cert_path.display(),
            key_path.display()
        ),
    })
}

/// A TCP listener whose connections are TLS streams (see the module docs).
pub struct TlsListener {
    tcp: TcpListener,
    acceptor: TlsAcceptor,
    handshake_timeout: Duration,
    pending: JoinSet<Option<(TlsStream<TcpStream>, SocketAddr)>>,
}

impl std::fmt::Debug for TlsListener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsListener")
            .field("tcp", &self.tcp)
            .field("handshake_timeout", &self.handshake_timeout)
            .field("pending", &self.pending.len())
            .finish_non_exhaustive()
    }
}

/// One handshake within its time limit; `None` (logged and counted) when it fails.
async fn handshake(
    acceptor: TlsAcceptor,
    stream: TcpStream,
    peer: SocketAddr,
    limit: Duration,
) -> Option<(TlsStream<TcpStream>, SocketAddr)> {
    match tokio::time::timeout(limit, acceptor.accept(stream)).await {
        Ok(Ok(tls)) => Some((tls, peer)),
        Ok(Err(e)) => {
            debug!(%peer, "TLS handshake failed: {e}");
            prometheus::record_tls_handshake_failure("error");
            None
        }
        Err(_) => {
            debug!(
                %peer,
                secs = limit.as_secs_f64(),
                "TLS handshake timed out"
            );
            prometheus::record_tls_handshake_failure("timeout");
            None
        }
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = TlsStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        loop {
            let room = self.pending.len() < MAX_PENDING_HANDSHAKES;
            tokio::select! {
                r = self.tcp.accept(), if room => match r {
                    Ok((stream, peer)) => {
                        let acceptor = self.acceptor.clone();
                        let limit = self.handshake_timeout;
                        self.pending.spawn(handshake(acceptor, stream, peer, limit));
                    }
                    Err(e) => accept_error(e).await,
                },
                Some(done) = self.pending.join_next(), if !self.pending.is_empty() => {
                    if let Ok(Some(conn)) = done {
                        return conn;
                    }
                }
            }
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        self.tcp.local_addr()
    }
}

/// What axum's own TCP listener does with an accept error: a connection that went away
/// is skipped; anything else (e.g. out of file descriptors) is logged and retried after
/// a second.
async fn accept_error(e: std::io::Error) {
    use std::io::ErrorKind::{ConnectionAborted, ConnectionRefused, ConnectionReset};
    if matches!(
        e.kind(),
        ConnectionRefused | ConnectionAborted | ConnectionReset
    ) {
        return;
    }
    error!("accepting a connection failed (retrying in 1 s): {e}");
    tokio::time::sleep(Duration::from_secs(1)).await;
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Files {
        _dir: tempfile::TempDir,
        cert: PathBuf,
        key: PathBuf,
    }

    fn self_signed() -> (String, String) {
        let c = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
        (c.cert.pem(), c.signing_key.serialize_pem())
    }

    fn files(cert: &str, key: &str) -> Files {
        let dir = tempfile::tempdir().unwrap();
        let (c, k) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
        std::fs::write(&c, cert).unwrap();
        std::fs::write(&k, key).unwrap();
        Files {
            _dir: dir,
            cert: c,
            key: k,
        }
    }

    fn load_err(f: &Files) -> String {
        format!(
            "{:#}",
            Tls::load(&TlsConfig::new(&f.cert, &f.key)).unwrap_err()
        )
    }

    #[test]
    fn a_self_signed_pair_loads_with_alpn_h2_and_http1() {
        let (c, k) = self_signed();
        let f = files(&c, &k);
        let tls = Tls::load(&TlsConfig::new(&f.cert, &f.key)).unwrap();
        assert_eq!(tls.chain_len(), 1);
        assert_eq!(
            tls.server.alpn_protocols,
            vec![b"h2".to_vec(), b"http/1.1".to_vec()]
        );
    }

    #[test]
    fn bad_files_are_clear_errors_naming_the_file() {
        let (c, k) = self_signed();
        let f = files(&c, &k);
        let e = format!(
            "{:#}",
            Tls::load(&TlsConfig::new("/nonexistent/cert.pem", &f.key)).unwrap_err()
        );
        assert!(
            e.contains("reading the TLS certificate /nonexistent/cert.pem"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            Tls::load(&TlsConfig::new(&f.cert, "/nonexistent/key.pem")).unwrap_err()
        );
        assert!(
            e.contains("reading the TLS key /nonexistent/key.pem"),
            "{e}"
        );

        // Not PEM at all, or a PEM file without the expected section.
        let e = load_err(&files("hello", &k));
        assert!(
            e.contains("holds no PEM certificate") && e.contains("cert.pem"),
            "{e}"
        );
        let e = load_err(&files(&c, &c));
        assert!(
            e.contains("holds no unencrypted PEM private key") && e.contains("key.pem"),
            "{e}"
        );
        // Swapped files.
        let e = load_err(&files(&k, &c));
        assert!(e.contains("holds no PEM certificate"), "{e}");
        // Broken base64 inside a section.
        let e = load_err(&files(
            "-----BEGIN CERTIFICATE-----\n!!!!\n-----END CERTIFICATE-----\n",
            &k,
        ));
        assert!(e.contains("is not valid PEM"), "{e}");
        // A section that is base64 but no certificate.
        let e = load_err(&files(
            "-----BEGIN CERTIFICATE-----\naGVsbG8=\n-----END CERTIFICATE-----\n",
            &k,
        ));
        assert!(e.contains("cannot be used"), "{e}");
        // The key of another certificate.
        let (_, other_key) = self_signed();
        let e = load_err(&files(&c, &other_key));
        assert!(e.contains("does not belong to the certificate"), "{e}");
        // A zero handshake timeout.
        let mut cfg = TlsConfig::new(&f.cert, &f.key);
        cfg.handshake_timeout = Duration::ZERO;
        assert!(Tls::load(&cfg).is_err());
    }

    #[test]
    fn reload_swaps_the_certificate_and_a_bad_file_keeps_the_old_one() {
        let (c, k) = self_signed();
        let f = files(&c, &k);
        let tls = Tls::load(&TlsConfig::new(&f.cert, &f.key)).unwrap();
        let before = tls.resolver.current.read().unwrap().cert[0].clone();
        let (c2, k2) = self_signed();
        std::fs::write(&f.cert, format!("{c2}{c}")).unwrap();
        std::fs::write(&f.key, &k2).unwrap();
        tls.reload().unwrap();
        assert_eq!(tls.chain_len(), 2);
        let after = tls.resolver.current.read().unwrap().cert[0].clone();
        assert_ne!(before, after);
        // A mismatched pair is refused and the chain in force stays.
        std::fs::write(&f.key, &k).unwrap();
        let e = format!("{:#}", tls.reload().unwrap_err());
        assert!(e.contains("does not belong"), "{e}");
        assert_eq!(tls.resolver.current.read().unwrap().cert[0], after);
    }
}
