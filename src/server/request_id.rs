//! Request ids: every HTTP request and gRPC call gets one, from the client's
//! `x-request-id` header (gRPC: metadata of the same name) or made here, and it goes
//! everywhere the request goes:
//!
//! * the answer's `x-request-id` header (gRPC: initial metadata, errors included);
//! * the `request_id` field of every JSON error body ([`current`], read by
//!   [`super::wire::ErrorJson::new`]);
//! * every log line written while the request is handled: [`layer`] runs the rest of the
//!   stack inside a `request` span with a `request_id` field (the text log prints it as
//!   `request{request_id=…}:`, the JSON log under `span` / `spans`), and the completion's
//!   blocking thread enters the same span ([`super::AppState`]'s `blocking`).
//!
//! A client's id is used as it is when it is 1 to [`MAX_LEN`] characters of ASCII
//! letters, digits and `-_.:/+=@`; anything else (or none) gets a new id of 32 hex
//! digits from the OS's random source, and the answer's header says which id was used.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use axum::extract::Request;
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::Response;
use tracing::Instrument;

/// The header (and gRPC metadata key) of the request id.
pub const HEADER: &str = "x-request-id";

/// Longest client-chosen request id accepted as it is.
pub const MAX_LEN: usize = 128;

tokio::task_local! {
    static CURRENT: Arc<str>;
}

/// The id of the request being handled on this task, if any.
pub fn current() -> Option<String> {
    CURRENT.try_with(|id| id.to_string()).ok()
}

/// Whether a client's id is used as it is (see the module docs).
pub fn is_valid(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= MAX_LEN
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:/+=@".contains(&b))
}

/// A new id: 32 lower-case hex digits from the OS's random source (or, should that
/// fail, from the clock, the process id and a counter: unique, not secret).
pub fn generate() -> String {
    let mut bytes = [0u8; 16];
    if getrandom::fill(&mut bytes).is_err() {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        bytes[..8].copy_from_slice(&nanos.to_le_bytes());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed) ^ (u64::from(std::process::id()) << 40);
        bytes[8..].copy_from_slice(&n.to_le_bytes());
    }
    super::auth::hex(&bytes)
}

/// The middleware in front of every route (outermost, so that refusals by the key check
/// and the rate limit carry the id too).
pub async fn layer(req: Request, next: Next) -> Response {
    let given = req.headers().get(HEADER);
    let id: Arc<str> = match given.and_then(|v| v.to_str().ok()).filter(|s| is_valid(s)) {
        Some(s) => s.into(),
        None => generate().into(),
    };
    let span = tracing::info_span!("request", request_id = %id);
    if given.is_some_and(|v| v.as_bytes() != id.as_bytes()) {
        span.in_scope(|| {
            tracing::debug!(
                "the client's x-request-id is not 1 to {MAX_LEN} characters of letters, digits and -_.:/+=@; using a new one"
            )
        });
    }
    let mut resp = CURRENT
        .scope(id.clone(), next.run(req).instrument(span))
        .await;
    // Valid ids and generated ones are visible ASCII, so this cannot fail.
    if let Ok(v) = HeaderValue::from_str(&id) {
        resp.headers_mut().insert(HEADER, v);
    }
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn client_ids_are_checked_and_new_ones_are_unique_hex() {
        for ok in [
            "a",
            "req-1",
            "2f1c9e8a:span/7",
            "A_b.c+d=e@f",
            &"x".repeat(MAX_LEN),
        ] {
            assert!(is_valid(ok), "{ok}");
        }
        for bad in [
            "",
            "has space",
            "new\nline",
            "ü",
            "semi;colon",
            &"x".repeat(MAX_LEN + 1),
        ] {
            assert!(!is_valid(bad), "{bad:?}");
        }
        let (a, b) = (generate(), generate());
        assert_ne!(a, b);
        for id in [&a, &b] {
            assert_eq!(id.len(), 32);
            assert!(
                id.bytes()
                    .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
            );
            assert!(is_valid(id));
        }
    }

    #[tokio::test]
    async fn current_is_the_scoped_id_and_none_outside() {
        assert_eq!(current(), None);
        let id: Arc<str> = "abc".into();
        let seen = CURRENT.scope(id, async { current() }).await;
        assert_eq!(seen.as_deref(), Some("abc"));
    }
}
