#!/usr/bin/env bash
# Runs the Python gRPC client against a real `shapecomplete serve`.
#
#   SHAPECOMPLETE_BIN=target/release/shapecomplete tests/python/run.sh
#
# Installs grpcio, grpcio-tools, grpcio-health-checking, usd-core and schemathesis
# (pinned) into a virtual environment (VENV, default: a temporary one), builds a small
# shape database (2 shapes per class) in a temporary folder, starts the server on a free
# port with the committed models and that database, waits for readiness, runs
# tests/python/grpc_client.py, tests/python/examples_test.py (the README's examples) and
# tests/python/usdz_test.py (USDZ answers opened and validated by Pixar's USD), then
# installs the Python client package (clients/python, with its [grpc] extra) into
# the same environment and runs clients/python/tests/test_client.py against the same
# server, then runs schemathesis over docs/openapi.yaml against it (every operation, all
# checks, bounded by tests/python/schemathesis.toml and at most SCHEMATHESIS_MAX_TIME
# seconds),
# then stops the server with SIGTERM and checks that it drains and exits 0.
set -euo pipefail
cd "$(dirname "$0")/../.."

BIN=${SHAPECOMPLETE_BIN:-target/debug/shapecomplete}
PYTHON=${PYTHON:-python3}
GRPC_VERSION=1.85.4
HEALTH_VERSION=1.85.1
USD_CORE_VERSION=26.11
SCHEMATHESIS_VERSION=4.32.5
SCHEMATHESIS_MAX_TIME=${SCHEMATHESIS_MAX_TIME:-180}
if [[ ! -x "$BIN" ]]; then
  echo "no server binary at $BIN (build it, or set SHAPECOMPLETE_BIN)" >&2
  exit 1
fi

WORK=$(mktemp -d)
VENV=${VENV:-$WORK/venv}
SERVER_PID=
cleanup() {
  if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -KILL "$SERVER_PID" 2>/dev/null || true
  fi
  rm -rf "$WORK"
}
trap cleanup EXIT

if [[ ! -x "$VENV/bin/python" ]]; then
  "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
  "grpcio==$GRPC_VERSION" "grpcio-tools==$GRPC_VERSION" "grpcio-health-checking==$HEALTH_VERSION" \
  "usd-core==$USD_CORE_VERSION" "schemathesis==$SCHEMATHESIS_VERSION"

# A small database (so that the server does not build the default one).
"$BIN" build-db --out "$WORK/database" --per-class 2 --models models >"$WORK/build-db.log" 2>&1 \
  || { cat "$WORK/build-db.log" >&2; exit 1; }

PORT=$("$VENV/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
ADDR=127.0.0.1:$PORT
"$BIN" serve --listen "$ADDR" --models models --database "$WORK/database" \
  --log-format json >"$WORK/server.log" 2>&1 &
SERVER_PID=$!

ready=0
for _ in $(seq 1 600); do
  if ! kill -0 "$SERVER_PID" 2>/dev/null; then
    echo "the server exited during start-up:" >&2
    cat "$WORK/server.log" >&2
    exit 1
  fi
  if "$VENV/bin/python" - "$ADDR" <<'PY' 2>/dev/null
import sys, urllib.request
with urllib.request.urlopen(f"http://{sys.argv[1]}/v2/health/ready", timeout=2) as r:
    sys.exit(0 if r.status == 200 else 1)
PY
  then
    ready=1
    break
  fi
  sleep 0.5
done
if [[ $ready != 1 ]]; then
  echo "the server did not become ready:" >&2
  cat "$WORK/server.log" >&2
  exit 1
fi

status=0
"$VENV/bin/python" tests/python/grpc_client.py --addr "$ADDR" || status=$?
# The README's examples (examples/python/*.py and the grpcurl requests) on a scan.
if [[ $status == 0 ]]; then
  mkdir -p "$WORK/examples"
  "$BIN" shapes --class chair --count 1 --seed 31 --out "$WORK/examples/shapes" >/dev/null 2>&1
  "$BIN" scan "$WORK/examples/shapes/chair/chair_000031.obj" --views 3 \
    --out "$WORK/examples/chair.sdf" >/dev/null 2>&1
  "$VENV/bin/python" tests/python/examples_test.py --addr "$ADDR" \
    --sdf "$WORK/examples/chair.sdf" --work "$WORK/examples" || status=$?
fi
# USDZ answers (HTTP and gRPC) opened with usd-core and run through its validators.
if [[ $status == 0 ]]; then
  t0=$SECONDS
  "$VENV/bin/python" tests/python/usdz_test.py --addr "$ADDR" \
    --sdf "$WORK/examples/chair.sdf" --work "$WORK/usdz" || status=$?
  echo "usdz_test.py: $((SECONDS - t0)) s"
fi
# The client package (clients/python), installed as a user would (pip install
# './clients/python[grpc]'; from a copy, so that no build/ or egg-info lands in the
# checkout), with grpcio kept at the pins above; its tests use the same server and scan.
if [[ $status == 0 ]]; then
  cp -R clients/python "$WORK/client"
  rm -rf "$WORK/client/build" "$WORK/client"/src/*.egg-info
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    "$WORK/client[grpc]" "grpcio==$GRPC_VERSION" "grpcio-tools==$GRPC_VERSION" || status=$?
  if [[ $status == 0 ]]; then
    "$VENV/bin/python" clients/python/tests/test_client.py --addr "$ADDR" \
      --sdf "$WORK/examples/chair.sdf" || status=$?
  fi
fi

# The OpenAPI document against the server: every operation, all checks; from the
# temporary folder, so that nothing lands in the checkout.
if [[ $status == 0 ]]; then
  t0=$SECONDS
  repo=$PWD
  # Bounded by the cases per operation and phase (schemathesis.toml; schemathesis's own
  # --max-time would instead repeat the fuzzing until the time is spent) and, as a hard
  # limit, by timeout.
  (cd "$WORK" && timeout "$SCHEMATHESIS_MAX_TIME" "$VENV/bin/schemathesis" --no-color \
    --config-file "$repo/tests/python/schemathesis.toml" \
    run "$repo/docs/openapi.yaml" --url "http://$ADDR" --checks all) || status=$?
  echo "schemathesis: $((SECONDS - t0)) s"
fi

kill -TERM "$SERVER_PID"
server_status=0
wait "$SERVER_PID" || server_status=$?
SERVER_PID=
if [[ $status != 0 ]]; then
  echo "the client failed ($status); server log:" >&2
  cat "$WORK/server.log" >&2
  exit "$status"
fi
if [[ $server_status != 0 ]]; then
  echo "the server exited with $server_status after SIGTERM; log:" >&2
  cat "$WORK/server.log" >&2
  exit 1
fi
grep -q '"stopped"' "$WORK/server.log" || { echo "no drain in the server log" >&2; cat "$WORK/server.log" >&2; exit 1; }
echo "python gRPC, examples, USDZ, client package and schemathesis tests passed; the server drained and exited 0"
