//! Access control: optional API keys and the per-client rate limit, for HTTP and gRPC
//! alike (one middleware, [`super::guard::guard`], in front of every route). This file
//! owns the keys; the guard uses them. Imports the server's `util` (hex).
//!
//! * **Keys.** With `--api-keys FILE` every request needs `Authorization: Bearer <key>`
//!   (gRPC: the `authorization` metadata, same value), except the open routes of
//!   [`super::guard::classify`]: liveness, readiness, `/metrics`, the viewer page with its assets and
//!   sample scans, the gRPC health service and reflection. The file holds one line per
//!   key, `<SHA-256 of the key, 64 hex digits> <client name>` (`#` comments and blank
//!   lines allowed; [`ApiKeys::parse`]); the server never sees a key at rest. A presented
//!   key is hashed and compared with every stored digest in constant time
//!   ([`ApiKeys::verify`]). A missing, malformed or unknown key gets the same answer:
//!   HTTP 401 with `WWW-Authenticate: Bearer`, gRPC UNAUTHENTICATED.
//! * **Reload.** [`Auth::reload`] (SIGHUP in [`crate::server::run`],
//!   [`crate::server::Handle::reload_keys`])
//!   reads the file again; a bad file leaves the old keys in force.
//! * **Rate limit.** With `--rate-limit`, each client (the key's client name, or the
//!   peer address without keys) has a token bucket ([`super::ratelimit`]); completion
//!   requests over it get HTTP 429 with `Retry-After`, gRPC RESOURCE_EXHAUSTED.
//! * **Keygen.** [`generate_key`] makes a key from 32 bytes of the OS's random source
//!   (`shapecomplete keygen NAME`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use axum::http::{HeaderMap, header};
use sha2::{Digest, Sha256};
use subtle::{ConditionallySelectable, ConstantTimeEq};

use crate::server::util::hex;

/// The one message of a refused key (missing, malformed and unknown alike).
pub const UNAUTHENTICATED_MESSAGE: &str =
    "unauthenticated: this server needs an API key (Authorization: Bearer <key>)";

/// Longest client name in a key file.
pub const MAX_NAME_LEN: usize = 64;

/// The metrics label of the clients without a key (rate limited by peer address).
pub const ANONYMOUS: &str = "anonymous";

/// Prefix of the keys [`generate_key`] makes (any string works as a key).
pub const KEY_PREFIX: &str = "sc_";

/// The SHA-256 digest of a key.
pub fn digest(key: &str) -> [u8; 32] {
    Sha256::digest(key.as_bytes()).into()
}

fn parse_hex_digest(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

/// Checks a client name: 1 to [`MAX_NAME_LEN`] ASCII letters, digits, `.`, `_` or `-`,
/// and not [`ANONYMOUS`] (the label of the clients without a key). The name is a
/// metrics label and shows in the logs, so nothing else is allowed.
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > MAX_NAME_LEN {
        return Err(format!(
            "the client name must have 1 to {MAX_NAME_LEN} characters, {name:?} has {}",
            name.len()
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
    {
        return Err(format!(
            "the client name {name:?} has {c:?}; use ASCII letters, digits, '.', '_' and '-'"
        ));
    }
    if name == ANONYMOUS {
        return Err(format!(
            "the client name {ANONYMOUS:?} is reserved for the clients without a key"
        ));
    }
    Ok(())
}

/// One stored key: its digest and its client's name.
#[derive(Clone, PartialEq, Eq)]
struct Entry {
    digest: [u8; 32],
    name: Arc<str>,
}

/// A bad line of a key file (the message names the file and the line).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyFileError {
    /// The file could not be read.
    #[error("reading the API key file {path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// A line is not `<64 hex digits> <name>`, or repeats a digest.
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The server runs without a key file.
    #[error("the server runs without --api-keys; there are no keys to reload")]
    NotConfigured,
    /// The file has no key line.
    #[error("{path}: no API keys (expected lines of `<sha-256 hex of the key> <client name>`)")]
    Empty {
        /// The file.
        path: String,
    },
}

/// The keys of one key file.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiKeys {
    entries: Vec<Entry>,
}

impl fmt::Debug for ApiKeys {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Digests are not secret, but there is no reason to print them either.
        f.debug_struct("ApiKeys")
            .field("keys", &self.entries.len())
            .finish()
    }
}

impl ApiKeys {
    /// Parses a key file's text; `path` only names the file in errors. Each line is
    /// `<sha-256 of the key in hex> <client name>`, optionally followed by a `#`
    /// comment; blank lines and lines starting with `#` are skipped. Several keys may
    /// share a client name (key rotation); a digest may appear only once.
    pub fn parse(text: &str, path: &str) -> Result<ApiKeys, KeyFileError> {
        let mut entries: Vec<Entry> = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line_no = n + 1;
            let bad = |message: String| KeyFileError::Line {
                path: path.to_string(),
                line: line_no,
                message,
            };
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut fields = line.split_whitespace();
            let (Some(hex_digest), name, extra) = (fields.next(), fields.next(), fields.next())
            else {
                continue;
            };
            let Some(digest) = parse_hex_digest(hex_digest) else {
                let looks_like_a_key = hex_digest.starts_with(KEY_PREFIX);
                return Err(bad(format!(
                    "expected the SHA-256 digest of a key as 64 hex digits, got {} characters{}",
                    hex_digest.len(),
                    if looks_like_a_key {
                        " that look like a key itself: store its digest (`shapecomplete keygen` \
                         prints the line)"
                    } else {
                        ""
                    }
                )));
            };
            let Some(name) = name else {
                return Err(bad(
                    "a client name must follow the digest (`<digest> <name>`)".into(),
                ));
            };
            if extra.is_some() {
                return Err(bad(format!(
                    "expected `<digest> <name>`, got more fields after the name {name:?}"
                )));
            }
            check_name(name).map_err(bad)?;
            if let Some(prev) = entries.iter().position(|e| e.digest == digest) {
                return Err(bad(format!(
                    "this digest is already the key of {:?} (one key, one line)",
                    entries[prev].name
                )));
            }
            entries.push(Entry {
                digest,
                name: Arc::from(name),
            });
        }
        if entries.is_empty() {
            return Err(KeyFileError::Empty {
                path: path.to_string(),
            });
        }
        Ok(ApiKeys { entries })
    }

    /// Reads and parses a key file.
    pub fn load(path: &Path) -> Result<ApiKeys, KeyFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| KeyFileError::Read {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        ApiKeys::parse(&text, &shown)
    }

    /// Number of keys.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are no keys (never true for a parsed file).
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The client name of `key`, or `None`. The key is hashed and its digest compared
    /// with every stored digest in constant time: the time taken depends on the number
    /// of keys, not on which one (if any) matched or on how much of a digest matched.
    pub fn verify(&self, key: &str) -> Option<Arc<str>> {
        let d = digest(key);
        let mut found = subtle::Choice::from(0);
        let mut index = 0u64;
        for (i, e) in self.entries.iter().enumerate() {
            let eq = e.digest.ct_eq(&d);
            index = u64::conditional_select(&index, &(i as u64), eq);
            found |= eq;
        }
        if bool::from(found) {
            Some(self.entries[index as usize].name.clone())
        } else {
            None
        }
    }
}

/// The server's key state: off, or a key file and its current keys.
#[derive(Debug)]
pub struct Auth {
    file: Option<PathBuf>,
    keys: RwLock<Option<Arc<ApiKeys>>>,
}

impl Auth {
    /// No keys: every request is let through.
    pub fn off() -> Auth {
        Auth {
            file: None,
            keys: RwLock::new(None),
        }
    }

    /// Keys from `file` (read now; a bad file is an error).
    pub fn from_file(file: &Path) -> Result<Auth, KeyFileError> {
        let keys = ApiKeys::load(file)?;
        Ok(Auth {
            file: Some(file.to_path_buf()),
            keys: RwLock::new(Some(Arc::new(keys))),
        })
    }

    /// Whether requests need a key.
    pub fn enabled(&self) -> bool {
        self.file.is_some()
    }

    /// The key file, when there is one.
    pub fn file(&self) -> Option<&Path> {
        self.file.as_deref()
    }

    /// The keys in force.
    pub fn keys(&self) -> Option<Arc<ApiKeys>> {
        self.keys.read().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Reads the key file again and, when it is good, puts its keys in force (the
    /// number of keys). A bad file is an error and the old keys stay in force. Without
    /// a key file there is nothing to reload (an error saying so).
    pub fn reload(&self) -> Result<usize, KeyFileError> {
        let Some(file) = &self.file else {
            return Err(KeyFileError::NotConfigured);
        };
        let keys = ApiKeys::load(file)?;
        let n = keys.len();
        *self.keys.write().unwrap_or_else(|p| p.into_inner()) = Some(Arc::new(keys));
        Ok(n)
    }

    /// Who presents these headers: `Ok(None)` when keys are off, `Ok(Some(name))` for
    /// a known key, `Err(())` otherwise (missing, not `Bearer`, unknown).
    pub(crate) fn authenticate(&self, headers: &HeaderMap) -> Result<Option<Arc<str>>, ()> {
        let Some(keys) = self.keys() else {
            return Ok(None);
        };
        let key = bearer(headers).ok_or(())?;
        keys.verify(key).map(Some).ok_or(())
    }
}

/// The key of an `Authorization: Bearer <key>` header (scheme case-insensitive).
pub fn bearer(headers: &HeaderMap) -> Option<&str> {
    let v = headers.get(header::AUTHORIZATION)?.to_str().ok()?.trim();
    let (scheme, key) = v.split_once(' ')?;
    let key = key.trim();
    (scheme.eq_ignore_ascii_case("bearer") && !key.is_empty()).then_some(key)
}

/// The authenticated client of a request (a request extension set by [`super::guard::guard`] when
/// keys are on).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Client(pub Arc<str>);

/// A new random API key: [`KEY_PREFIX`] and 32 bytes from the OS's random source in
/// unpadded URL-safe base64.
pub fn generate_key() -> Result<String, getrandom::Error> {
    use base64::Engine as _;
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes)?;
    Ok(format!(
        "{KEY_PREFIX}{}",
        base64::engine::general_purpose::URL_SAFE_NO_PAD.encode(bytes)
    ))
}

/// The key file line of `key` for client `name`.
pub fn key_file_line(key: &str, name: &str) -> String {
    format!("{} {name}", hex(&digest(key)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    const ALICE_KEY: &str = "sc_alice-secret";
    const BOB_KEY: &str = "sc_bob-secret";

    fn file_of(lines: &[&str]) -> String {
        lines.join("\n")
    }

    #[test]
    fn sha256_matches_the_reference() {
        // FIPS 180-2 test vector.
        assert_eq!(
            hex(&digest("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(parse_hex_digest(&hex(&digest("abc"))), Some(digest("abc")));
        assert_eq!(parse_hex_digest(&"AB".repeat(32)), Some([0xab; 32]));
        assert_eq!(parse_hex_digest(&"g0".repeat(32)), None);
        assert_eq!(parse_hex_digest("abcd"), None);
    }

    #[test]
    fn key_files_parse_with_comments_and_shared_names() {
        let text = file_of(&[
            "# shapecomplete API keys",
            "",
            &format!("{}  alice   # the main app", hex(&digest(ALICE_KEY))),
            &format!("\t{} bob", hex(&digest(BOB_KEY)).to_uppercase()),
            &key_file_line("sc_alice-rotated", "alice"),
            "   ",
        ]);
        let keys = ApiKeys::parse(&text, "keys.txt").unwrap();
        assert_eq!(keys.len(), 3);
        assert_eq!(keys.verify(ALICE_KEY).as_deref(), Some("alice"));
        assert_eq!(keys.verify(BOB_KEY).as_deref(), Some("bob"));
        assert_eq!(keys.verify("sc_alice-rotated").as_deref(), Some("alice"));
        assert_eq!(keys.verify("sc_alice-secreT"), None);
        assert_eq!(keys.verify(""), None);
        // The digest itself is not a key.
        assert_eq!(keys.verify(&hex(&digest(ALICE_KEY))), None);
        assert!(!format!("{keys:?}").contains(&hex(&digest(ALICE_KEY))));
    }

    #[test]
    fn bad_key_lines_name_the_file_and_the_line() {
        let good = key_file_line(ALICE_KEY, "alice");
        let cases: [(String, usize, &str); 7] = [
            (format!("{good}\n\nabc alice"), 3, "64 hex digits"),
            (
                format!("# c\n{ALICE_KEY} alice"),
                2,
                "look like a key itself",
            ),
            (hex(&digest(BOB_KEY)), 1, "a client name must follow"),
            (format!("{good} extra"), 1, "more fields"),
            (key_file_line(BOB_KEY, "bob/1"), 1, "'/'"),
            (
                format!("{good}\n{}", key_file_line(ALICE_KEY, "eve")),
                2,
                "already the key of \"alice\"",
            ),
            (key_file_line(BOB_KEY, "anonymous"), 1, "reserved"),
        ];
        for (text, line, needle) in cases {
            let e = ApiKeys::parse(&text, "/etc/sc/keys").unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("/etc/sc/keys:{line}: ")),
                "{msg:?} should name line {line}"
            );
            assert!(msg.contains(needle), "{msg:?} should contain {needle:?}");
            assert!(matches!(e, KeyFileError::Line { .. }));
        }
        let long = "n".repeat(MAX_NAME_LEN + 1);
        assert!(ApiKeys::parse(&key_file_line(BOB_KEY, &long), "k").is_err());
        assert!(ApiKeys::parse(&key_file_line(BOB_KEY, &long[1..]), "k").is_ok());
        let e = ApiKeys::parse("# nothing\n\n", "empty.keys").unwrap_err();
        assert!(e.to_string().starts_with("empty.keys: no API keys"), "{e}");
        let e = ApiKeys::load(Path::new("/nonexistent/keys.txt")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/keys.txt"), "{e}");
    }

    #[test]
    fn reload_replaces_the_keys_and_keeps_them_on_a_bad_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keys");
        std::fs::write(&path, key_file_line(ALICE_KEY, "alice")).unwrap();
        let auth = Auth::from_file(&path).unwrap();
        assert!(auth.enabled());
        let mut h = HeaderMap::new();
        h.insert(
            header::AUTHORIZATION,
            HeaderValue::from_str(&format!("Bearer {ALICE_KEY}")).unwrap(),
        );
        assert_eq!(auth.authenticate(&h).unwrap().as_deref(), Some("alice"));

        std::fs::write(&path, key_file_line(BOB_KEY, "bob")).unwrap();
        assert_eq!(auth.reload().unwrap(), 1);
        assert!(auth.authenticate(&h).is_err(), "alice's key was revoked");
        h.insert(
            header::AUTHORIZATION,
            HeaderValue::from_str(&format!("bearer  {BOB_KEY} ")).unwrap(),
        );
        assert_eq!(auth.authenticate(&h).unwrap().as_deref(), Some("bob"));

        std::fs::write(&path, "not a key line\n").unwrap();
        let e = auth.reload().unwrap_err();
        assert!(e.to_string().contains(":1:"), "{e}");
        assert_eq!(auth.authenticate(&h).unwrap().as_deref(), Some("bob"));
        std::fs::remove_file(&path).unwrap();
        assert!(auth.reload().is_err());
        assert_eq!(auth.authenticate(&h).unwrap().as_deref(), Some("bob"));

        let off = Auth::off();
        assert_eq!(off.authenticate(&HeaderMap::new()), Ok(None));
        assert_eq!(off.reload(), Err(KeyFileError::NotConfigured));
    }

    #[test]
    fn bearer_headers() {
        let with = |v: &str| {
            let mut h = HeaderMap::new();
            h.insert(header::AUTHORIZATION, HeaderValue::from_str(v).unwrap());
            h
        };
        assert_eq!(bearer(&with("Bearer abc")), Some("abc"));
        assert_eq!(bearer(&with("BEARER   abc ")), Some("abc"));
        assert_eq!(bearer(&with("Basic abc")), None);
        assert_eq!(bearer(&with("Bearer ")), None);
        assert_eq!(bearer(&with("Bearerabc")), None);
        assert_eq!(bearer(&HeaderMap::new()), None);
    }

    #[test]
    fn generated_keys_are_random_and_fit_the_file() {
        let a = generate_key().unwrap();
        let b = generate_key().unwrap();
        assert_ne!(a, b);
        assert!(a.starts_with(KEY_PREFIX));
        assert_eq!(a.len(), KEY_PREFIX.len() + 43, "{a}");
        let keys = ApiKeys::parse(&key_file_line(&a, "ci-runner"), "k").unwrap();
        assert_eq!(keys.verify(&a).as_deref(), Some("ci-runner"));
        assert_eq!(keys.verify(&b), None);
    }
}
