# Service settings, passed to the container as environment variables (envFrom).
# Every variable maps to a `shapecomplete serve` flag (see `shapecomplete serve --help`).
# The image already sets SHAPECOMPLETE_LISTEN, SHAPECOMPLETE_MODELS and
# SHAPECOMPLETE_DATABASE to the paths baked into it.
apiVersion: v1
kind: ConfigMap
metadata:
  name: shapecomplete
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: server
data:
  SHAPECOMPLETE_LOG_FORMAT: "json"
  RUST_LOG: "info"
  # Async I/O threads; completions run on separate blocking threads.
  SHAPECOMPLETE_WORKERS: "2"
  # Completions running at once: about the pod's CPU limit (a 128^3 completion costs
  # ~0.34 CPU-seconds; more slots than cores only add latency).
  SHAPECOMPLETE_MAX_CONCURRENT: "2"
  # Requests that may wait for a slot; any more get 503 + Retry-After at once, so the
  # load balancer / client retries on another replica instead of queueing here.
  SHAPECOMPLETE_QUEUE: "4"
  SHAPECOMPLETE_TIMEOUT_SECS: "30"
  SHAPECOMPLETE_BODY_LIMIT_BYTES: "33554432"
  SHAPECOMPLETE_MAX_FRAMES: "64"
  # Must stay below terminationGracePeriodSeconds minus the preStop sleep
  # (deployment.yaml: 45 - 5 = 40 s).
  SHAPECOMPLETE_SHUTDOWN_GRACE_SECS: "30"
