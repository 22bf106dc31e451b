//! Per-client fairness: a token bucket per client (the API key's client name, or the
//! peer address when the server runs without keys). A bucket holds at most `burst`
//! tokens and refills at the configured rate; each completion request takes one, and a
//! request that finds less than one is refused at once with the time until the next
//! token (HTTP 429 + `Retry-After`, gRPC RESOURCE_EXHAUSTED; see [`super::guard::guard`]).
//!
//! The bucket table is bounded: a bucket that has refilled to `burst` is the same as a
//! new one, so such idle buckets are dropped (swept at most every
//! [`SWEEP_EVERY`], and at once when the table is full). When the table holds
//! [`MAX_BUCKETS`] active clients, any further client shares one overflow bucket:
//! memory stays bounded and a flood from many addresses is still limited as a whole.
//! Peer addresses are bucketed per IPv4 address and per IPv6 /64 (one host usually owns
//! a whole /64). Behind a reverse proxy every client has the proxy's address: give the
//! clients keys there.

use std::collections::HashMap;
use std::fmt;
use std::net::{IpAddr, Ipv6Addr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Most clients tracked at once (beyond them, new clients share the overflow bucket).
pub const MAX_BUCKETS: usize = 16_384;

/// How often at most idle buckets are swept out of a table that is not full.
pub const SWEEP_EVERY: Duration = Duration::from_secs(30);

/// A rate limit: `amount` requests per `period`, at most `burst` at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit {
    amount: f64,
    period: Period,
    burst: u32,
}

/// The period of a rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Period {
    Second,
    Minute,
    Hour,
}

impl Period {
    fn secs(self) -> f64 {
        match self {
            Period::Second => 1.0,
            Period::Minute => 60.0,
            Period::Hour => 3600.0,
        }
    }

    fn suffix(self) -> &'static str {
        match self {
            Period::Second => "s",
            Period::Minute => "m",
            Period::Hour => "h",
        }
    }
}

impl RateLimit {
    /// Parses `N/s`, `N/m` or `N/h` (N a positive number, e.g. `5/s`, `0.5/s`,
    /// `100/m`), with `burst` tokens (default: N rounded up, at least 1).
    pub fn parse(rate: &str, burst: Option<u32>) -> Result<RateLimit, String> {
        let bad =
            |why: &str| format!("rate limit {rate:?}: {why}; write N/s, N/m or N/h (e.g. 5/s)");
        let (n, unit) = rate.trim().split_once('/').ok_or_else(|| bad("no '/'"))?;
        let amount: f64 = n
            .trim()
            .parse()
            .map_err(|_| bad("the number of requests is not a number"))?;
        if !(amount.is_finite() && amount > 0.0) {
            return Err(bad("the number of requests must be positive"));
        }
        let period = match unit.trim() {
            "s" | "sec" => Period::Second,
            "m" | "min" => Period::Minute,
            "h" => Period::Hour,
            _ => return Err(bad("the unit must be s, m or h")),
        };
        if amount / period.secs() > 1e6 {
            return Err(bad("more than a million requests a second is no limit"));
        }
        let burst = match burst {
            Some(0) => return Err("burst must be at least 1".to_string()),
            Some(b) => b,
            None => (amount.ceil() as u32).max(1),
        };
        Ok(RateLimit {
            amount,
            period,
            burst,
        })
    }

    /// Tokens added per second.
    pub fn per_second(&self) -> f64 {
        self.amount / self.period.secs()
    }

    /// The bucket size.
    pub fn burst(&self) -> u32 {
        self.burst
    }

    /// Seconds for an empty bucket to fill up again.
    fn refill_secs(&self) -> f64 {
        self.burst as f64 / self.per_second()
    }
}

impl fmt::Display for RateLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}/{} (burst {})",
            self.amount,
            self.period.suffix(),
            self.burst
        )
    }
}

/// Who a bucket belongs to.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ClientKey {
    /// An API key's client name.
    Named(Arc<str>),
    /// A peer address (IPv4, or the /64 of an IPv6 address).
    Addr(IpAddr),
}

impl ClientKey {
    /// The bucket of a peer address: IPv4 (IPv4-mapped IPv6 included) by address,
    /// IPv6 by its /64.
    pub fn addr(ip: IpAddr) -> ClientKey {
        let ip = match ip {
            IpAddr::V6(v6) => match v6.to_ipv4_mapped() {
                Some(v4) => IpAddr::V4(v4),
                None => {
                    let s = v6.segments();
                    IpAddr::V6(Ipv6Addr::new(s[0], s[1], s[2], s[3], 0, 0, 0, 0))
                }
            },
            v4 => v4,
        };
        ClientKey::Addr(ip)
    }
}

/// A refused request: how long until the bucket has a token again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// Time until the next token.
    pub wait: Duration,
}

impl Limited {
    /// The wait in whole seconds, rounded up (at least 1): the `Retry-After` value.
    pub fn retry_after_secs(&self) -> u64 {
        (self.wait.as_secs_f64().ceil() as u64).max(1)
    }
}

#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    at: Instant,
}

impl Bucket {
    fn full(limit: &RateLimit, now: Instant) -> Bucket {
        Bucket {
            tokens: limit.burst as f64,
            at: now,
        }
    }

    fn refill(&mut self, limit: &RateLimit, now: Instant) {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        self.tokens = (self.tokens + dt * limit.per_second()).min(limit.burst as f64);
        self.at = now.max(self.at);
    }

    fn take(&mut self, limit: &RateLimit, now: Instant) -> Result<(), Limited> {
        self.refill(limit, now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            Ok(())
        } else {
            let secs = (1.0 - self.tokens) / limit.per_second();
            Err(Limited {
                wait: Duration::from_secs_f64(secs),
            })
        }
    }

    /// Whether it has refilled to the brim by `now` (then it can be dropped).
    fn idle(&self, limit: &RateLimit, now: Instant) -> bool {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        self.tokens + dt * limit.per_second() >= limit.burst as f64
    }
}

#[derive(Debug)]
struct Table {
    buckets: HashMap<ClientKey, Bucket>,
    overflow: Bucket,
    last_sweep: Instant,
}

/// The token buckets of all clients.
#[derive(Debug)]
pub struct RateLimiter {
    limit: RateLimit,
    max_buckets: usize,
    table: Mutex<Table>,
}

impl RateLimiter {
    /// A limiter tracking up to [`MAX_BUCKETS`] clients.
    pub fn new(limit: RateLimit) -> RateLimiter {
        RateLimiter::with_capacity(limit, MAX_BUCKETS)
    }

    /// A limiter tracking up to `max_buckets` (≥ 1) clients.
    pub fn with_capacity(limit: RateLimit, max_buckets: usize) -> RateLimiter {
        let now = Instant::now();
        RateLimiter {
            limit,
            max_buckets: max_buckets.max(1),
            table: Mutex::new(Table {
                buckets: HashMap::new(),
                overflow: Bucket::full(&limit, now),
                last_sweep: now,
            }),
        }
    }

    /// The limit, as text (`5/s (burst 5)`).
    pub fn describe(&self) -> String {
        self.limit.to_string()
    }

    /// Takes a token from `client`'s bucket at `now`, or says how long to wait.
    pub fn check(&self, client: &ClientKey, now: Instant) -> Result<(), Limited> {
        let limit = self.limit;
        let mut t = self.table.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(b) = t.buckets.get_mut(client) {
            return b.take(&limit, now);
        }
        let since = now.saturating_duration_since(t.last_sweep);
        let full = t.buckets.len() >= self.max_buckets;
        // A full table is swept at most once a second (a flood of new addresses must
        // not make every request walk the whole table).
        if since >= SWEEP_EVERY || (full && since >= Duration::from_secs(1)) {
            t.buckets.retain(|_, b| !b.idle(&limit, now));
            t.last_sweep = now;
        }
        if t.buckets.len() < self.max_buckets {
            let mut b = Bucket::full(&limit, now);
            let r = b.take(&limit, now);
            t.buckets.insert(client.clone(), b);
            r
        } else {
            t.overflow.take(&limit, now)
        }
    }

    /// Clients tracked now.
    pub fn tracked(&self) -> usize {
        self.table
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .buckets
            .len()
    }

    /// Seconds after which an unused bucket is full again (and may be dropped).
    pub fn idle_after(&self) -> Duration {
        Duration::from_secs_f64(self.limit.refill_secs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn named(n: &str) -> ClientKey {
        ClientKey::Named(Arc::from(n))
    }

    #[test]
    fn rates_parse_with_units_and_default_bursts() {
        let r = RateLimit::parse("5/s", None).unwrap();
        assert_eq!((r.per_second(), r.burst()), (5.0, 5));
        assert_eq!(r.to_string(), "5/s (burst 5)");
        let r = RateLimit::parse(" 120 / m ", Some(10)).unwrap();
        assert_eq!((r.per_second(), r.burst()), (2.0, 10));
        assert_eq!(r.to_string(), "120/m (burst 10)");
        let r = RateLimit::parse("0.5/s", None).unwrap();
        assert_eq!((r.per_second(), r.burst()), (0.5, 1));
        let r = RateLimit::parse("36/h", None).unwrap();
        assert!((r.per_second() - 0.01).abs() < 1e-12);
        for bad in [
            "5",
            "5/d",
            "x/s",
            "0/s",
            "-1/s",
            "inf/s",
            "NaN/m",
            "/s",
            "2000000/s",
        ] {
            let e = RateLimit::parse(bad, None).unwrap_err();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
        assert!(
            RateLimit::parse("5/s", Some(0))
                .unwrap_err()
                .contains("burst")
        );
    }

    #[test]
    fn a_bucket_allows_its_burst_then_the_rate() {
        let l = RateLimiter::new(RateLimit::parse("2/s", Some(3)).unwrap());
        let t0 = Instant::now();
        let a = named("a");
        for _ in 0..3 {
            assert!(l.check(&a, t0).is_ok());
        }
        let e = l.check(&a, t0).unwrap_err();
        assert_eq!(e.wait, Duration::from_millis(500));
        assert_eq!(e.retry_after_secs(), 1);
        // Another client has its own bucket.
        assert!(l.check(&named("b"), t0).is_ok());
        // Half a second later one token is back, and only one.
        let t1 = t0 + Duration::from_millis(500);
        assert!(l.check(&a, t1).is_ok());
        assert!(l.check(&a, t1).is_err());
        // Retry-After rounds up.
        let slow = RateLimiter::new(RateLimit::parse("1/m", None).unwrap());
        assert!(slow.check(&a, t0).is_ok());
        let e = slow.check(&a, t0 + Duration::from_millis(100)).unwrap_err();
        assert_eq!(e.retry_after_secs(), 60);
        let e = slow
            .check(&a, t0 + Duration::from_millis(59_500))
            .unwrap_err();
        assert_eq!(e.retry_after_secs(), 1);
        assert!(slow.check(&a, t0 + Duration::from_secs(61)).is_ok());
    }

    #[test]
    fn idle_buckets_are_dropped_and_the_table_is_bounded() {
        let limit = RateLimit::parse("10/s", Some(2)).unwrap();
        let l = RateLimiter::with_capacity(limit, 4);
        assert_eq!(l.idle_after(), Duration::from_millis(200));
        let t0 = Instant::now();
        let ip = |i: u8| ClientKey::addr(IpAddr::from([10, 0, 0, i]));
        for i in 0..4 {
            assert!(l.check(&ip(i), t0).is_ok());
        }
        assert_eq!(l.tracked(), 4);
        // Full and nobody idle: new clients share the overflow bucket (burst 2).
        let t1 = t0 + Duration::from_millis(10);
        assert!(l.check(&ip(10), t1).is_ok());
        assert!(l.check(&ip(11), t1).is_ok());
        assert!(
            l.check(&ip(12), t1).is_err(),
            "the overflow bucket is shared"
        );
        assert_eq!(l.tracked(), 4);
        // Two seconds on, every bucket has refilled: the sweep drops them all and the
        // new client gets its own bucket.
        let t2 = t0 + Duration::from_secs(2);
        assert!(l.check(&ip(13), t2).is_ok());
        assert_eq!(l.tracked(), 1);
        // Periodic sweeps drop idle buckets even when the table is not full.
        let t3 = t2 + SWEEP_EVERY;
        assert!(l.check(&ip(14), t3).is_ok());
        assert_eq!(l.tracked(), 1);
    }

    #[test]
    fn addresses_are_bucketed_per_ipv4_and_per_ipv6_64() {
        let a: IpAddr = "2001:db8:1:2:aaaa::1".parse().unwrap();
        let b: IpAddr = "2001:db8:1:2:bbbb::9".parse().unwrap();
        let c: IpAddr = "2001:db8:1:3::1".parse().unwrap();
        assert_eq!(ClientKey::addr(a), ClientKey::addr(b));
        assert_ne!(ClientKey::addr(a), ClientKey::addr(c));
        let mapped: IpAddr = "::ffff:192.0.2.7".parse().unwrap();
        assert_eq!(
            ClientKey::addr(mapped),
            ClientKey::addr(IpAddr::from([192, 0, 2, 7]))
        );
        assert_ne!(
            ClientKey::addr(IpAddr::from([192, 0, 2, 7])),
            ClientKey::addr(IpAddr::from([192, 0, 2, 8]))
        );
    }
}
