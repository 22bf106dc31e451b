# shapecomplete service image: `shapecomplete serve` (HTTP + gRPC on port 8080).
#
#   docker build -t shapecomplete:0.1.0 .
#   docker run --rm -p 8080:8080 shapecomplete:0.1.0
#
# The image holds the binary, the committed models (models/) and the default shape
# database, built here by `shapecomplete build-db` so a container is ready within
# seconds: procedural shapes plus the database part of the real-mesh library, imported
# here from Debian's sweethome3d packages (the default furniture catalog and the
# BlendSwap-CC-0 pack, nothing else; pinned versions, so every build imports the same
# models). The database is deterministic (same models + same seed = same bytes), so
# every replica of this image serves the same shapes. Alternative: mount a volume at
# another path and point SHAPECOMPLETE_DATABASE at it; with an empty volume the service
# builds the default database there on first start (~15-20 s, ~60 MB, the volume must be
# writable by uid 10001; /var/lib/shapecomplete is prepared for that). See
# deploy/README.md.

ARG RUST_IMAGE=rust:1.95-slim-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

# ---------------------------------------------------------------------------------------
FROM ${RUST_IMAGE} AS builder
WORKDIR /build
ENV CARGO_TERM_COLOR=never \
    CARGO_INCREMENTAL=0

# The image ships the `release-lto` profile (fat LTO, one codegen unit; Cargo.toml):
# measured by scripts/bench_profiles.sh against `release`, completions are 8% faster
# and the binary 21% smaller, for a crate-only rebuild of ~5 min instead of ~40 s.
ARG CARGO_PROFILE=release-lto

# A C++ compiler: meshopt's build script compiles the meshoptimizer library (C++), and
# the rust:*-slim images have only gcc (C) and libc6-dev, so without it the dependency
# build fails at meshopt (found by scripts/image_test.sh; see deploy/README.md).
ARG GXX_VERSION=4:12.2.0-3
RUN apt-get update \
    && apt-get install -y --no-install-recommends "g++=${GXX_VERSION}" \
    && rm -rf /var/lib/apt/lists/*

# 1. Dependencies only, in their own layer: the manifests, the build script and the
#    protobuf API (build.rs compiles it with protox, no protoc), the benches (the
#    manifest names them) and placeholder sources. This layer is rebuilt only when
#    Cargo.toml, Cargo.lock, build.rs, proto/ or benches/ change.
COPY Cargo.toml Cargo.lock build.rs ./
COPY proto/ proto/
COPY benches/ benches/
RUN mkdir -p src/bin \
    && echo '// placeholder for the dependency layer' > src/lib.rs \
    && echo 'fn main() {}' > src/bin/shapecomplete.rs \
    && echo 'fn main() {}' > src/bin/shapecomplete-train.rs \
    && cargo build --profile "${CARGO_PROFILE}" --locked --features catalog --bin shapecomplete \
    && rm -rf src

# 2. The crate itself. COPY keeps the files' own modification times, which may be older
#    than the placeholder build: touch them so cargo rebuilds the crate.
COPY src/ src/
RUN find src -name '*.rs' -exec touch {} + \
    && cargo build --profile "${CARGO_PROFILE}" --locked --features catalog --bin shapecomplete \
    && install -D -m 0755 "target/${CARGO_PROFILE}/shapecomplete" /out/usr/local/bin/shapecomplete

# 3. The real-mesh library: the two Debian packages downloaded, unpacked, every furniture
#    pack but BlendSwap-CC-0 deleted at once, imported (its fixed split decides which
#    models may go into a database), the packages removed again.
ARG SWEETHOME3D_VERSION=7.0.2+dfsg-3
ARG SWEETHOME3D_FURNITURE_VERSION=1.8-1
WORKDIR /build/sh3d
RUN apt-get update \
    && apt-get download "sweethome3d=${SWEETHOME3D_VERSION}" \
        "sweethome3d-furniture=${SWEETHOME3D_FURNITURE_VERSION}" \
    && rm -rf /var/lib/apt/lists/* \
    && for deb in ./*.deb; do dpkg-deb -x "$deb" root; done \
    && find root -name '*.sh3f' ! -name 'BlendSwap-CC-0.sh3f' -delete \
    && mkdir -p /out/opt/shapecomplete \
    && ln -s /out/opt/shapecomplete /opt/shapecomplete \
    && /out/usr/local/bin/shapecomplete import-catalog --source root \
        --out /opt/shapecomplete/real-lib \
    && rm -rf /build/sh3d
WORKDIR /build

# 4. The default shape database, built with the committed classifier (its fingerprint is
#    recorded in the database and checked at start-up): procedural shapes plus the
#    library's database part (never its validation or test models). The paths are the
#    runtime ones (/opt/shapecomplete links to /out/opt/shapecomplete here), so a first
#    start on an empty volume (SHAPECOMPLETE_DATABASE_LIBRARY below) builds the same bytes.
COPY models/ /out/opt/shapecomplete/models/
RUN /out/usr/local/bin/shapecomplete build-db \
        --models /opt/shapecomplete/models \
        --out /opt/shapecomplete/database \
        --mesh-library /opt/shapecomplete/real-lib --with-procedural \
    && chmod -R a+rX,go-w /out/opt/shapecomplete

# ---------------------------------------------------------------------------------------
FROM ${RUNTIME_IMAGE} AS runtime

LABEL org.opencontainers.image.title="shapecomplete" \
      org.opencontainers.image.description="Shape completion service: 3D-EPN + shape-prior synthesis for partial 3D scans (HTTP + gRPC)" \
      org.opencontainers.image.licenses="MIT OR Apache-2.0"

# The service makes no outbound connections, so no ca-certificates; the health check
# below is the binary's own `shapecomplete probe`, so no curl.
# /var/lib/shapecomplete is the writable home for an optional database volume.
RUN groupadd --system --gid 10001 shapecomplete \
    && useradd --system --uid 10001 --gid 10001 --no-create-home \
        --home-dir /nonexistent --shell /usr/sbin/nologin shapecomplete \
    && install -d -o 10001 -g 10001 -m 0750 /var/lib/shapecomplete

COPY --from=builder /out/ /

WORKDIR /opt/shapecomplete
ENV SHAPECOMPLETE_LISTEN=0.0.0.0:8080 \
    SHAPECOMPLETE_MODELS=/opt/shapecomplete/models \
    SHAPECOMPLETE_DATABASE=/opt/shapecomplete/database \
    SHAPECOMPLETE_DATABASE_LIBRARY=/opt/shapecomplete/real-lib \
    SHAPECOMPLETE_LOG_FORMAT=json \
    RUST_LOG=info

USER 10001:10001
EXPOSE 8080

# Healthy once the models and the database are loaded (GET /v2/health/ready is 503
# until then, and again while draining). The start period covers a first-start database
# build when the database lives on an empty volume. `shapecomplete probe` reads the same
# SHAPECOMPLETE_LISTEN and SHAPECOMPLETE_TLS_CERT as the server, so it speaks TLS (and
# accepts exactly the server's certificate) when the server does.
HEALTHCHECK --interval=10s --timeout=3s --start-period=90s --retries=3 \
    CMD ["shapecomplete", "probe", "--path", "/v2/health/ready", "--timeout-secs", "2"]

# SIGTERM stops accepting connections, drains in-flight requests (at most
# SHAPECOMPLETE_SHUTDOWN_GRACE_SECS, default 30) and exits 0. Exec form: the server is
# PID 1 and receives the signal itself, no shell in between.
STOPSIGNAL SIGTERM
ENTRYPOINT ["shapecomplete"]
CMD ["serve"]
