//! `shapecomplete probe`: the service's own health probe, for a container's
//! `HEALTHCHECK` (the image has no curl, and bash's `/dev/tcp` cannot speak TLS).
//!
//! It sends `GET /v2/health/ready` (or another path) over HTTP/1.1 to the server's
//! `--listen` address (an unspecified address such as `0.0.0.0` is probed on loopback)
//! and reports the status; exit 0 only for 200. With the server's certificate file
//! (`--tls-cert`, the same `SHAPECOMPLETE_TLS_CERT` the server reads) it speaks TLS and
//! accepts exactly that certificate: the end-entity certificate the server presents must
//! be byte for byte the first one of the file. No name or chain check is needed for
//! that (the probe trusts a file it was given, not a CA), so a certificate issued for
//! a public name works on loopback too. After the certificate file is replaced the
//! probe fails until the server has reloaded it (SIGHUP).

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_rustls::rustls::client::danger::{
    HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier,
};
use tokio_rustls::rustls::crypto::{
    CryptoProvider, verify_tls12_signature, verify_tls13_signature,
};
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use tokio_rustls::rustls::{self, ClientConfig, DigitallySignedStruct, SignatureScheme};

/// The longest answer head the probe reads.
const MAX_HEAD: usize = 16 * 1024;

/// What to probe.
#[derive(Debug, Clone)]
pub struct Probe {
    /// The server's listen address.
    pub addr: SocketAddr,
    /// The request path, e.g. `/v2/health/ready`.
    pub path: String,
    /// The server's certificate file: speak TLS and accept only its first certificate.
    pub tls_cert: Option<std::path::PathBuf>,
    /// Connect, handshake, request and answer together must take less.
    pub timeout: Duration,
}

/// The address to connect to for a listen address: loopback for an unspecified one.
pub fn target(listen: SocketAddr) -> SocketAddr {
    let ip = match listen.ip() {
        IpAddr::V4(a) if a.is_unspecified() => IpAddr::V4(Ipv4Addr::LOCALHOST),
        IpAddr::V6(a) if a.is_unspecified() => IpAddr::V6(Ipv6Addr::LOCALHOST),
        ip => ip,
    };
    SocketAddr::new(ip, listen.port())
}

/// Runs the probe; the HTTP status of the answer. Errors say what failed (connect,
/// TLS handshake, an answer that is not HTTP, the time limit).
pub async fn run(p: &Probe) -> Result<u16> {
    if !p.path.starts_with('/') || p.path.bytes().any(|b| b.is_ascii_whitespace()) {
        bail!("--path {:?}: must start with / and hold no spaces", p.path);
    }
    let addr = target(p.addr);
    let tls = p.tls_cert.as_deref().map(client_config).transpose()?;
    let work = async {
        let tcp = TcpStream::connect(addr)
            .await
            .with_context(|| format!("connecting to {addr}"))?;
        match tls {
            None => request(tcp, &p.path).await,
            Some(config) => {
                let name = ServerName::try_from("localhost").expect("a valid name");
                let stream = tokio_rustls::TlsConnector::from(config)
                    .connect(name, tcp)
                    .await
                    .with_context(|| format!("TLS handshake with {addr}"))?;
                request(stream, &p.path).await
            }
        }
    };
    tokio::time::timeout(p.timeout, work)
        .await
        .map_err(|_| anyhow!("no answer from {addr} within {:?}", p.timeout))?
}

/// One `GET path` and the status of its answer.
async fn request<S: AsyncRead + AsyncWrite + Unpin>(mut s: S, path: &str) -> Result<u16> {
    let req = format!("GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n");
    s.write_all(req.as_bytes())
        .await
        .context("sending the request")?;
    let mut head = Vec::new();
    let mut buf = [0u8; 1024];
    while !head.windows(2).any(|w| w == b"\r\n") {
        let n = s.read(&mut buf).await.context("reading the answer")?;
        if n == 0 || head.len() > MAX_HEAD {
            break;
        }
        head.extend_from_slice(&buf[..n]);
    }
    let line = head.split(|&b| b == b'\r').next().unwrap_or_default();
    let line = String::from_utf8_lossy(line);
    let mut parts = line.split(' ');
    match (
        parts.next(),
        parts.next().and_then(|c| c.parse::<u16>().ok()),
    ) {
        (Some(v), Some(code)) if v.starts_with("HTTP/") => Ok(code),
        _ => bail!(
            "the answer is not HTTP: {:?}",
            line.chars().take(80).collect::<String>()
        ),
    }
}

/// A rustls client that accepts exactly the first certificate of `cert_file`.
fn client_config(cert_file: &Path) -> Result<Arc<ClientConfig>> {
    let pem = std::fs::read(cert_file)
        .with_context(|| format!("reading the TLS certificate {}", cert_file.display()))?;
    let cert = CertificateDer::pem_slice_iter(&pem)
        .next()
        .ok_or_else(|| {
            anyhow!(
                "the TLS certificate {} holds no PEM certificate",
                cert_file.display()
            )
        })?
        .map_err(|e| {
            anyhow!(
                "the TLS certificate {} is not valid PEM: {e}",
                cert_file.display()
            )
        })?;
    // The provider the server uses (see `tls`).
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut config = ClientConfig::builder_with_provider(provider.clone())
        .with_safe_default_protocol_versions()
        .context("TLS protocol versions")?
        .dangerous()
        .with_custom_certificate_verifier(Arc::new(Pinned { cert, provider }))
        .with_no_client_auth();
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
}

/// Accepts the one pinned end-entity certificate (and checks the handshake signatures
/// with its key as usual).
#[derive(Debug)]
struct Pinned {
    cert: CertificateDer<'static>,
    provider: Arc<CryptoProvider>,
}

impl ServerCertVerifier for Pinned {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _server_name: &ServerName<'_>,
        _ocsp_response: &[u8],
        _now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        if end_entity.as_ref() == self.cert.as_ref() {
            Ok(ServerCertVerified::assertion())
        } else {
            Err(rustls::Error::General(
                "the server's certificate is not the first one of --tls-cert".into(),
            ))
        }
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls12_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls13_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.provider
            .signature_verification_algorithms
            .supported_schemes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unspecified_listen_addresses_are_probed_on_loopback() {
        let t = |s: &str| target(s.parse().unwrap()).to_string();
        assert_eq!(t("0.0.0.0:8080"), "127.0.0.1:8080");
        assert_eq!(t("[::]:9"), "[::1]:9");
        assert_eq!(t("10.1.2.3:80"), "10.1.2.3:80");
    }

    #[tokio::test]
    async fn answers_are_read_and_non_http_is_an_error() {
        let (a, mut b) = tokio::io::duplex(4096);
        let server = tokio::spawn(async move {
            let mut req = vec![0u8; 200];
            let n = b.read(&mut req).await.unwrap();
            assert!(req[..n].starts_with(b"GET /v2/health/ready HTTP/1.1\r\n"));
            b.write_all(b"HTTP/1.1 503 Service Unavailable\r\ncontent-length: 0\r\n\r\n")
                .await
                .unwrap();
        });
        assert_eq!(request(a, "/v2/health/ready").await.unwrap(), 503);
        server.await.unwrap();
        let (a, mut b) = tokio::io::duplex(4096);
        tokio::spawn(async move {
            let mut req = vec![0u8; 200];
            let _ = b.read(&mut req).await;
            b.write_all(b"\x15\x03\x01\x00\x02\x02\x46").await.unwrap();
        });
        let e = request(a, "/").await.unwrap_err().to_string();
        assert!(e.contains("not HTTP"), "{e}");
    }

    #[tokio::test]
    async fn bad_paths_and_certificate_files_are_named() {
        let p = Probe {
            addr: "127.0.0.1:9".parse().unwrap(),
            path: "health".into(),
            tls_cert: None,
            timeout: Duration::from_secs(1),
        };
        assert!(run(&p).await.unwrap_err().to_string().contains("--path"));
        let p = Probe {
            path: "/v2/health/ready".into(),
            tls_cert: Some("/nonexistent/tls.crt".into()),
            ..p
        };
        let e = format!("{:#}", run(&p).await.unwrap_err());
        assert!(e.contains("/nonexistent/tls.crt"), "{e}");
    }
}
