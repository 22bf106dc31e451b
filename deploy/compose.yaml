# Local / single-host deployment:
#   docker compose -f deploy/compose.yaml up --build
# then http://localhost:8080/v2/health/ready, POST /v1/complete, gRPC on the same port.
name: shapecomplete

services:
  shapecomplete:
    build:
      context: ..
      dockerfile: Dockerfile
    image: shapecomplete:0.1.0
    command: ["serve"]
    ports:
      - "8080:8080"
    environment:
      SHAPECOMPLETE_LOG_FORMAT: json
      RUST_LOG: info
      # Completions at once ~ CPU cores given to the container (cpus below); a short
      # queue, then 503 + Retry-After.
      SHAPECOMPLETE_MAX_CONCURRENT: "2"
      SHAPECOMPLETE_QUEUE: "4"
      SHAPECOMPLETE_TIMEOUT_SECS: "30"
      SHAPECOMPLETE_SHUTDOWN_GRACE_SECS: "30"
      # Optional: keep the database on the named volume below instead of the copy in
      # the image (an empty volume gets the default database built on first start,
      # ~20 s; later starts reuse it). Uncomment together with `volumes:`.
      # SHAPECOMPLETE_DATABASE: /var/lib/shapecomplete/database
    # volumes:
    #   - shapecomplete-db:/var/lib/shapecomplete
    read_only: true
    security_opt:
      - no-new-privileges:true
    cap_drop:
      - ALL
    cpus: 2
    mem_limit: 2g
    restart: unless-stopped
    # SIGTERM, then up to SHAPECOMPLETE_SHUTDOWN_GRACE_SECS of draining; the kill comes
    # only after this period.
    stop_signal: SIGTERM
    stop_grace_period: 40s
    healthcheck:
      # The image has no curl: the binary's own probe asks GET /v2/health/ready (200 once
      # the models and database are loaded, 503 while loading or draining), over TLS
      # when SHAPECOMPLETE_TLS_CERT is set.
      test: ["CMD", "shapecomplete", "probe", "--path", "/v2/health/ready", "--timeout-secs", "2"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 90s

# volumes:
#   shapecomplete-db: {}
