//! Who may use the service and how much: the API keys ([`auth`]), the one middleware
//! in front of every route that checks them and the rate limit ([`guard`]), the
//! per-client token buckets ([`ratelimit`]), the global limit of running and queued
//! completions ([`limits`]) and in-process TLS ([`tls`]). Imports the server's `error`,
//! `util` and `observability`; nothing of the transport.

pub mod auth;
pub(crate) mod guard;
pub mod limits;
pub mod ratelimit;
pub mod tls;
