//! The browser viewer: a single page served at `/` that uploads a partial scan (`.sdf`)
//! or picks a bundled sample, calls `POST /v1/complete`, and shows the partial input,
//! the 3D-EPN coarse prediction and the final mesh side by side in orbitable WebGL
//! views, with the class probabilities, the retrieved neighbours, the stage timings and
//! download buttons (PLY / OBJ / GLB / USDZ).
//!
//! [`router`] serves:
//!
//! * `GET /`: the page (`assets/index.html`), `Cache-Control: no-cache`. Its asset links
//!   carry the content version (`/assets/app.js?v=<hash>`), so a new binary's assets are
//!   never mixed with an old page.
//! * `GET /assets/{file}`: `app.js`, `style.css` (embedded in the binary; nothing is
//!   fetched from elsewhere). A request whose `v` matches the current content is cached
//!   for a year (`immutable`); every answer has a strong `ETag`, and `If-None-Match`
//!   gives `304 Not Modified`.
//! * `GET /v1/samples`: the bundled sample scans, as JSON
//!   `[{"name", "class", "views", "url"}, …]` ([`SAMPLES`]).
//! * `GET /v1/samples/{name}.sdf`: the sample's partial TSDF in the original dataset's
//!   `.sdf` layout (`application/octet-stream`); an unknown name is a `404` with
//!   `{"error": "…"}`.
//!
//! Samples are scans of procedural test-range shapes ([`generate_sample`]),
//! deterministic from [`SAMPLE_SEED`]; each is made once, on its first request, and
//! kept for the life of the process.

use std::sync::{Arc, OnceLock};

use axum::Router;
use axum::extract::Path;
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;

use crate::datagen::{SeedRange, model_seed};
use crate::grid::Grid;
use crate::rng::Rng;
use crate::{grid, scan, shapes};

const INDEX_HTML: &str = include_str!("assets/index.html");
const APP_JS: &str = include_str!("assets/app.js");
const STYLE_CSS: &str = include_str!("assets/style.css");

/// Base seed of the bundled samples, used for nothing else: their shapes are
/// `shapes::generate(class, model_seed(SAMPLE_SEED, SeedRange::Test, index))`, never in
/// a training set or the retrieval database.
pub const SAMPLE_SEED: u64 = 424_242;

/// Resolution of the sample scans (the network's input grid).
pub const SAMPLE_RESOLUTION: usize = crate::conventions::COARSE_DIM;

/// One bundled sample scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Sample {
    /// URL name (`/v1/samples/{name}.sdf`).
    pub name: &'static str,
    /// Class of the scanned shape (one of [`crate::conventions::CLASSES`]).
    pub class: &'static str,
    /// Depth views fused into the scan.
    pub views: usize,
    /// Model index in the test range of [`SAMPLE_SEED`].
    #[serde(skip)]
    pub index: u64,
}

impl Sample {
    /// The procedural generator's seed of the scanned shape.
    pub fn shape_seed(&self) -> u64 {
        model_seed(SAMPLE_SEED, SeedRange::Test, self.index)
    }

    /// The seed of the scan's camera trajectory.
    pub fn scan_seed(&self) -> u64 {
        Rng::derive(self.shape_seed(), &[0x5ca9, self.views as u64]).next_u64()
    }

    /// The URL of the sample's `.sdf` file.
    pub fn url(&self) -> String {
        format!("/v1/samples/{}.sdf", self.name)
    }
}

/// The bundled samples: six classes, two or three views each (partial enough that the
/// completion has work to do, complete enough to recognise the object).
pub const SAMPLES: [Sample; 6] = [
    Sample {
        name: "chair",
        class: "chair",
        views: 3,
        index: 0,
    },
    Sample {
        name: "table",
        class: "table",
        views: 2,
        index: 0,
    },
    Sample {
        name: "airplane",
        class: "airplane",
        views: 3,
        index: 0,
    },
    Sample {
        name: "car",
        class: "car",
        views: 2,
        index: 0,
    },
    Sample {
        name: "lamp",
        class: "lamp",
        views: 2,
        index: 0,
    },
    Sample {
        name: "sofa",
        class: "sofa",
        views: 2,
        index: 0,
    },
];

/// Errors making a sample scan.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    /// The shape generator failed.
    #[error("generating the {class} sample's shape: {source}")]
    Shape {
        /// The sample's class.
        class: &'static str,
        /// The generator's error.
        source: shapes::ShapeError,
    },
    /// The virtual scanner failed.
    #[error("scanning the {class} sample: {source}")]
    Scan {
        /// The sample's class.
        class: &'static str,
        /// The scanner's error.
        source: scan::ScanError,
    },
}

/// Finds a sample by its name, with or without the `.sdf` extension.
pub fn find_sample(name: &str) -> Option<&'static Sample> {
    let stem = name.strip_suffix(".sdf").unwrap_or(name);
    SAMPLES.iter().find(|s| s.name == stem)
}

/// Virtually scans a sample's procedural shape along `sample.views` depth views (exact
/// depth, background carving, 32³). Deterministic.
pub fn scan_sample(sample: &Sample) -> Result<scan::VirtualScan, SampleError> {
    let mesh = shapes::generate(sample.class, sample.shape_seed()).map_err(|source| {
        SampleError::Shape {
            class: sample.class,
            source,
        }
    })?;
    let opts = scan::ScanOptions {
        views: sample.views,
        seed: sample.scan_seed(),
        resolution: SAMPLE_RESOLUTION,
        keep_frames: false,
        ..Default::default()
    };
    scan::virtual_scan(&mesh, &opts).map_err(|source| SampleError::Scan {
        class: sample.class,
        source,
    })
}

/// A sample's partial TSDF (the `sdf` of [`scan_sample`]).
pub fn generate_sample(sample: &Sample) -> Result<Grid<f32>, SampleError> {
    scan_sample(sample).map(|s| s.sdf)
}

/// A sample's `.sdf` bytes, or why it could not be made (shared: both are cached).
pub type SampleBytes = Result<Arc<[u8]>, Arc<SampleError>>;

/// The `.sdf` bytes of a sample, generated on first use and kept (an error is kept too:
/// generation is deterministic, so retrying cannot help).
pub fn sample_bytes(sample: &Sample) -> SampleBytes {
    static CACHE: [OnceLock<SampleBytes>; SAMPLES.len()] =
        [const { OnceLock::new() }; SAMPLES.len()];
    let slot = SAMPLES.iter().position(|s| s == sample).map(|i| &CACHE[i]);
    match slot {
        Some(slot) => slot.get_or_init(|| encode_sample(sample)).clone(),
        // A sample not in the table (built by a caller): generate it uncached.
        None => encode_sample(sample),
    }
}

fn encode_sample(sample: &Sample) -> SampleBytes {
    generate_sample(sample)
        .map(|g| Arc::from(grid::io::encode_grid(&g)))
        .map_err(Arc::new)
}

/// The viewer's routes (see the module docs), for any router state.
pub fn router<S: Clone + Send + Sync + 'static>() -> Router<S> {
    Router::new()
        .route("/", get(index))
        .route("/index.html", get(index))
        .route("/assets/{file}", get(asset))
        .route("/v1/samples", get(list_samples))
        .route("/v1/samples/{name}", get(sample_file))
}

/// An embedded static file.
struct Asset {
    name: &'static str,
    content_type: &'static str,
    body: &'static [u8],
}

const ASSETS: [Asset; 2] = [
    Asset {
        name: "app.js",
        content_type: "text/javascript; charset=utf-8",
        body: APP_JS.as_bytes(),
    },
    Asset {
        name: "style.css",
        content_type: "text/css; charset=utf-8",
        body: STYLE_CSS.as_bytes(),
    },
];

/// FNV-1a 64 of some bytes, as 16 hex digits: the content version of an asset.
fn content_hash(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{h:016x}")
}

/// The version of every asset, in the order of [`ASSETS`].
fn asset_versions() -> &'static [String; ASSETS.len()] {
    static V: OnceLock<[String; ASSETS.len()]> = OnceLock::new();
    V.get_or_init(|| std::array::from_fn(|i| content_hash(ASSETS[i].body)))
}

/// The page, with each asset link versioned (`/assets/app.js?v=…`).
fn index_page() -> &'static (String, String) {
    static PAGE: OnceLock<(String, String)> = OnceLock::new();
    PAGE.get_or_init(|| {
        let mut html = INDEX_HTML.to_string();
        for (a, v) in ASSETS.iter().zip(asset_versions()) {
            let plain = format!("\"/assets/{}\"", a.name);
            let versioned = format!("\"/assets/{}?v={v}\"", a.name);
            html = html.replace(&plain, &versioned);
        }
        let etag = format!("\"{}\"", content_hash(html.as_bytes()));
        (html, etag)
    })
}

/// True when the request's `If-None-Match` names `etag` (or `*`).
fn not_modified(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim().trim_start_matches("W/"))
        .any(|t| t == etag || t == "*")
}

fn cached(
    headers: &HeaderMap,
    etag: &str,
    cache_control: &'static str,
    content_type: &'static str,
    body: &'static [u8],
) -> Response {
    let etag_value = HeaderValue::from_str(etag).expect("hex etag is a valid header");
    if not_modified(headers, etag) {
        return (
            StatusCode::NOT_MODIFIED,
            [
                (header::ETAG, etag_value),
                (
                    header::CACHE_CONTROL,
                    HeaderValue::from_static(cache_control),
                ),
            ],
        )
            .into_response();
    }
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::ETAG, etag_value),
            (
                header::CACHE_CONTROL,
                HeaderValue::from_static(cache_control),
            ),
            (
                header::X_CONTENT_TYPE_OPTIONS,
                HeaderValue::from_static("nosniff"),
            ),
        ],
        body,
    )
        .into_response()
}

async fn index(headers: HeaderMap) -> Response {
    let (html, etag) = index_page();
    let mut res = cached(
        &headers,
        etag,
        "no-cache",
        "text/html; charset=utf-8",
        html.as_bytes(),
    );
    // The page runs only its own script and style and talks only to this origin.
    res.headers_mut().insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; script-src 'self'; style-src 'self'; \
             img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; \
             base-uri 'none'; frame-ancestors 'none'",
        ),
    );
    res
}

async fn asset(Path(file): Path<String>, uri: Uri, headers: HeaderMap) -> Response {
    let Some(i) = ASSETS.iter().position(|a| a.name == file) else {
        return json_error(StatusCode::NOT_FOUND, format!("no asset named {file:?}"));
    };
    let a = &ASSETS[i];
    let version = &asset_versions()[i];
    let asked = uri
        .query()
        .into_iter()
        .flat_map(|q| q.split('&'))
        .find_map(|kv| kv.strip_prefix("v="));
    let cache_control = if asked == Some(version.as_str()) {
        "public, max-age=31536000, immutable"
    } else {
        "no-cache"
    };
    cached(
        &headers,
        &format!("\"{version}\""),
        cache_control,
        a.content_type,
        a.body,
    )
}

/// One entry of `GET /v1/samples`.
#[derive(Serialize)]
struct SampleEntry {
    name: &'static str,
    class: &'static str,
    views: usize,
    url: String,
}

async fn list_samples() -> Response {
    let list: Vec<SampleEntry> = SAMPLES
        .iter()
        .map(|s| SampleEntry {
            name: s.name,
            class: s.class,
            views: s.views,
            url: s.url(),
        })
        .collect();
    ([(header::CACHE_CONTROL, "no-cache")], axum::Json(list)).into_response()
}

async fn sample_file(Path(name): Path<String>) -> Response {
    let Some(sample) = find_sample(&name) else {
        let names: Vec<String> = SAMPLES.iter().map(|s| format!("{}.sdf", s.name)).collect();
        return json_error(
            StatusCode::NOT_FOUND,
            format!("no sample named {name:?}; samples: {}", names.join(", ")),
        );
    };
    // A scan takes tens of milliseconds: keep it off the async workers.
    let made = tokio::task::spawn_blocking(move || sample_bytes(sample)).await;
    match made {
        Ok(Ok(bytes)) => {
            let disposition = format!("attachment; filename=\"{}.sdf\"", sample.name);
            (
                [
                    (
                        header::CONTENT_TYPE,
                        HeaderValue::from_static("application/octet-stream"),
                    ),
                    (
                        header::CONTENT_DISPOSITION,
                        HeaderValue::from_str(&disposition).expect("sample names are ascii"),
                    ),
                    (
                        header::CACHE_CONTROL,
                        HeaderValue::from_static("public, max-age=3600"),
                    ),
                ],
                bytes.to_vec(),
            )
                .into_response()
        }
        Ok(Err(e)) => json_error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
        Err(e) => json_error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("making the {} sample failed: {e}", sample.name),
        ),
    }
}

fn json_error(status: StatusCode, message: String) -> Response {
    (status, axum::Json(serde_json::json!({ "error": message }))).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::Request;
    use http_body_util::BodyExt;
    use tower::ServiceExt;

    async fn get_with(uri: &str, headers: &[(&str, &str)]) -> (StatusCode, HeaderMap, Vec<u8>) {
        let mut req = Request::builder().uri(uri);
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let res = router::<()>()
            .oneshot(req.body(Body::empty()).unwrap())
            .await
            .unwrap();
        let status = res.status();
        let headers = res.headers().clone();
        let body = res.into_body().collect().await.unwrap().to_bytes().to_vec();
        (status, headers, body)
    }

    async fn get(uri: &str) -> (StatusCode, HeaderMap, Vec<u8>) {
        get_with(uri, &[]).await
    }

    fn header(h: &HeaderMap, name: header::HeaderName) -> &str {
        h.get(name).map(|v| v.to_str().unwrap()).unwrap_or("")
    }

    #[tokio::test]
    async fn index_is_html_with_versioned_assets() {
        let (status, h, body) = get("/").await;
        assert_eq!(status, StatusCode::OK);
        assert_eq!(header(&h, header::CONTENT_TYPE), "text/html; charset=utf-8");
        assert_eq!(header(&h, header::CACHE_CONTROL), "no-cache");
        assert!(header(&h, header::CONTENT_SECURITY_POLICY).contains("default-src 'self'"));
        let html = String::from_utf8(body).unwrap();
        assert!(html.starts_with("<!doctype html>"));
        for (a, v) in ASSETS.iter().zip(asset_versions()) {
            let link = format!("/assets/{}?v={v}", a.name);
            assert!(html.contains(&link), "index links {link}");
        }
        // Nothing is loaded from another origin.
        assert!(!html.contains("http://") && !html.contains("https://"));
        assert!(!APP_JS.contains("https://") && !STYLE_CSS.contains("https://"));
    }

    #[test]
    fn the_page_asks_for_an_api_key_on_a_401() {
        // The key form is on the page, hidden until a request gets a 401.
        assert!(INDEX_HTML.contains(r#"<form id="auth""#) && INDEX_HTML.contains("hidden>"));
        assert!(INDEX_HTML.contains(r#"id="api-key""#));
        // Every API request goes through apiFetch, which sends the stored key as a
        // bearer token and asks for one on a 401; only the readiness probe does not.
        assert!(APP_JS.contains("resp.status !== 401"));
        assert!(APP_JS.contains("sessionStorage.setItem(KEY_STORAGE"));
        assert!(APP_JS.contains("headers.set('Authorization', `Bearer ${key}`)"));
        let plain: Vec<&str> = APP_JS
            .lines()
            .filter(|l| l.contains("await fetch("))
            .map(str::trim)
            .collect();
        assert_eq!(
            plain,
            [
                "const resp = await fetch(url, { ...init, headers });",
                "const ready = await fetch('/v2/health/ready');"
            ],
            "a fetch that bypasses apiFetch"
        );
    }

    #[tokio::test]
    async fn index_revalidates_with_etag() {
        let (_, h, _) = get("/").await;
        let etag = header(&h, header::ETAG).to_string();
        assert!(etag.starts_with('"') && etag.len() == 18, "etag {etag}");
        let (status, _, body) = get_with("/", &[("if-none-match", &etag)]).await;
        assert_eq!(status, StatusCode::NOT_MODIFIED);
        assert!(body.is_empty());
        let (status, _, _) = get_with("/", &[("if-none-match", "\"0000\"")]).await;
        assert_eq!(status, StatusCode::OK);
    }

    #[tokio::test]
    async fn assets_have_types_and_cache_headers() {
        for (name, ty, needle) in [
            ("app.js", "text/javascript; charset=utf-8", "parsePly"),
            ("style.css", "text/css; charset=utf-8", ".view"),
        ] {
            let (status, h, body) = get(&format!("/assets/{name}")).await;
            assert_eq!(status, StatusCode::OK, "{name}");
            assert_eq!(header(&h, header::CONTENT_TYPE), ty);
            assert_eq!(header(&h, header::CACHE_CONTROL), "no-cache");
            assert_eq!(header(&h, header::X_CONTENT_TYPE_OPTIONS), "nosniff");
            assert!(String::from_utf8(body).unwrap().contains(needle));
            let etag = header(&h, header::ETAG).to_string();
            let v = etag.trim_matches('"');
            let (status, h, body) = get(&format!("/assets/{name}?v={v}")).await;
            assert_eq!(status, StatusCode::OK);
            assert_eq!(
                header(&h, header::CACHE_CONTROL),
                "public, max-age=31536000, immutable"
            );
            assert!(!body.is_empty());
            // A stale version is served but not cached for long.
            let (_, h, _) = get(&format!("/assets/{name}?v=0123456789abcdef")).await;
            assert_eq!(header(&h, header::CACHE_CONTROL), "no-cache");
            let (status, _, _) =
                get_with(&format!("/assets/{name}"), &[("if-none-match", &etag)]).await;
            assert_eq!(status, StatusCode::NOT_MODIFIED);
        }
        let (status, h, body) = get("/assets/secret.txt").await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert!(header(&h, header::CONTENT_TYPE).starts_with("application/json"));
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert!(v["error"].as_str().unwrap().contains("secret.txt"));
        let (status, _, _) = get("/assets/../Cargo.toml").await;
        assert_eq!(status, StatusCode::NOT_FOUND);
    }

    #[tokio::test]
    async fn samples_list() {
        let (status, h, body) = get("/v1/samples").await;
        assert_eq!(status, StatusCode::OK);
        assert!(header(&h, header::CONTENT_TYPE).starts_with("application/json"));
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        let list = v.as_array().unwrap();
        assert_eq!(list.len(), SAMPLES.len());
        assert_eq!(
            list[0],
            serde_json::json!({"name": "chair", "class": "chair", "views": 3,
                               "url": "/v1/samples/chair.sdf"})
        );
        let mut classes: Vec<&str> = list.iter().map(|e| e["class"].as_str().unwrap()).collect();
        for c in &classes {
            assert!(crate::conventions::CLASSES.contains(c), "{c}");
        }
        classes.sort();
        classes.dedup();
        assert_eq!(classes.len(), SAMPLES.len(), "one sample per class");
        for e in list {
            let views = e["views"].as_u64().unwrap();
            assert!((2..=3).contains(&views));
            assert_eq!(
                e["url"].as_str().unwrap(),
                format!("/v1/samples/{}.sdf", e["name"].as_str().unwrap())
            );
        }
    }

    #[tokio::test]
    async fn sample_files_are_partial_scans() {
        for s in &SAMPLES {
            let (status, h, body) = get(&s.url()).await;
            assert_eq!(status, StatusCode::OK, "{}", s.name);
            assert_eq!(header(&h, header::CONTENT_TYPE), "application/octet-stream");
            assert!(header(&h, header::CONTENT_DISPOSITION).contains(&format!("{}.sdf", s.name)));
            assert_eq!(body.len(), 24 + 32 * 32 * 32 * 4);
            let g = grid::io::parse_grid(&body).unwrap();
            assert_eq!(g.dims(), [32, 32, 32]);
            let n = g.len() as f32;
            let known = g
                .data()
                .iter()
                .filter(|&&v| crate::conventions::is_known(v))
                .count();
            let unknown = g.data().iter().filter(|v| **v == f32::NEG_INFINITY).count();
            let surface = g.data().iter().filter(|v| v.abs() < 1.0).count();
            // Partial: a fair share observed, a fair share never seen, a visible surface.
            assert!(known as f32 > 0.3 * n, "{}: {known} known", s.name);
            assert!(unknown as f32 > 0.02 * n, "{}: {unknown} unknown", s.name);
            assert!(surface >= 150, "{}: {surface} surface voxels", s.name);
            // The same bytes every time (cached), and equal to a fresh generation.
            let (_, _, again) = get(&format!("/v1/samples/{}", s.name)).await;
            assert_eq!(again, body);
            let fresh = grid::io::encode_grid(&generate_sample(s).unwrap());
            assert_eq!(fresh, body);
        }
    }

    #[test]
    fn samples_show_part_of_their_shape() {
        for s in &SAMPLES {
            let scan = scan_sample(s).unwrap();
            assert!(
                (0.25..=0.75).contains(&scan.observed_fraction),
                "{}: {:.2} of the surface observed",
                s.name,
                scan.observed_fraction
            );
        }
    }

    #[tokio::test]
    async fn samples_differ_between_classes() {
        let a = sample_bytes(&SAMPLES[0]).unwrap();
        let b = sample_bytes(&SAMPLES[1]).unwrap();
        assert_ne!(a, b);
    }

    #[tokio::test]
    async fn unknown_sample_is_json_404() {
        for uri in [
            "/v1/samples/boat.sdf",
            "/v1/samples/chair.df",
            "/v1/samples/%2e%2e",
        ] {
            let (status, h, body) = get(uri).await;
            assert_eq!(status, StatusCode::NOT_FOUND, "{uri}");
            assert!(header(&h, header::CONTENT_TYPE).starts_with("application/json"));
            let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
            let msg = v["error"].as_str().unwrap();
            assert!(
                msg.contains("no sample named") && msg.contains("chair.sdf"),
                "{msg}"
            );
        }
    }

    #[test]
    fn sample_seeds_are_in_the_test_range_and_distinct() {
        let seeds: Vec<u64> = SAMPLES.iter().map(|s| s.shape_seed()).collect();
        for s in &SAMPLES {
            assert_eq!(
                s.shape_seed(),
                model_seed(SAMPLE_SEED, SeedRange::Test, s.index)
            );
        }
        // Base seeds own disjoint ranges: not a seed of the trainer's test base 1.
        assert!(
            seeds
                .iter()
                .all(|&x| x >= SAMPLE_SEED * 4 * crate::datagen::RANGE_SPAN)
        );
        assert_eq!(find_sample("chair.sdf"), Some(&SAMPLES[0]));
        assert_eq!(find_sample("sofa"), Some(&SAMPLES[5]));
        assert_eq!(find_sample("boat.sdf"), None);
    }
}
