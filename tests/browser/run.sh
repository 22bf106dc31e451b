#!/usr/bin/env bash
# End-to-end browser test of the viewer against the real service.
#
#   tests/browser/run.sh
#
# Installs Debian's chromium when it is missing, installs playwright-core from the
# committed lock file (npm ci), starts `shapecomplete serve` on a free loopback port,
# waits for /v2/health/ready, runs viewer.test.mjs, and stops the server; then does the
# same with a server that needs an API key (`--api-keys`, a key from `keygen`) and
# auth.test.mjs. Exits non-zero on any failure. Writes target/browser/viewer.png
# (screenshot), target/browser/server.log and target/browser/server-keys.log.
#
# Environment:
#   SHAPECOMPLETE_BIN        the server binary (default: cargo build --release, then
#                            $CARGO_TARGET_DIR/release/shapecomplete)
#   SHAPECOMPLETE_MODELS,    passed through to the server (its own defaults otherwise)
#   SHAPECOMPLETE_DATABASE
#   READY_TIMEOUT_SECS       how long to wait for readiness (default 900: a first start
#                            may build the default shape database)
#   CHROMIUM                 the browser (default /usr/bin/chromium)
#   SAMPLE, RESOLUTION       what the test completes (default chair, 128)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="$root/target/browser"
mkdir -p "$out"
export CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"

if [ ! -x "$CHROMIUM" ]; then
  echo "[run.sh] installing chromium (Debian package)"
  sudo_cmd=()
  if [ "$(id -u)" != 0 ]; then sudo_cmd=(sudo); fi
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y --no-install-recommends chromium
fi
"$CHROMIUM" --version || { echo "[run.sh] $CHROMIUM does not run" >&2; exit 1; }

(cd "$here" && npm ci --no-audit --no-fund --loglevel=error)

bin="${SHAPECOMPLETE_BIN:-}"
if [ -z "$bin" ]; then
  (cd "$root" && cargo build --release --locked --bin shapecomplete)
  bin="${CARGO_TARGET_DIR:-$root/target}/release/shapecomplete"
fi
if [ ! -x "$bin" ]; then
  echo "[run.sh] server binary $bin not found (set SHAPECOMPLETE_BIN)" >&2
  exit 1
fi

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()'
}

server=""
stop_server() {
  if [ -n "$server" ] && kill -0 "$server" 2>/dev/null; then
    kill -TERM "$server" 2>/dev/null || true
    for _ in $(seq 1 100); do
      kill -0 "$server" 2>/dev/null || break
      sleep 0.1
    done
    kill -KILL "$server" 2>/dev/null || true
  fi
  if [ -n "$server" ]; then wait "$server" 2>/dev/null || true; fi
  server=""
}
trap stop_server EXIT

# start_server LOG [SERVE ARGS...]: starts the server on a free port, sets $base and
# $server, and waits for readiness.
start_server() {
  local log="$1"
  shift
  local port
  port="$(free_port)"
  base="http://127.0.0.1:$port"
  echo "[run.sh] starting $bin serve --listen 127.0.0.1:$port $* (log: $log)"
  (cd "$root" && exec "$bin" serve --listen "127.0.0.1:$port" "$@") >"$log" 2>&1 &
  server=$!
  local deadline=$(( $(date +%s) + ${READY_TIMEOUT_SECS:-900} ))
  until python3 -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1], timeout=2)' \
      "$base/v2/health/ready" >/dev/null 2>&1; do
    if ! kill -0 "$server" 2>/dev/null; then
      echo "[run.sh] the server exited before it was ready; its log:" >&2
      tail -n 40 "$log" >&2
      exit 1
    fi
    if [ "$(date +%s)" -ge "$deadline" ]; then
      echo "[run.sh] the server was not ready after ${READY_TIMEOUT_SECS:-900} s; its log:" >&2
      tail -n 40 "$log" >&2
      exit 1
    fi
    sleep 0.5
  done
  echo "[run.sh] server ready at $base"
}

start_server "$out/server.log"
status=0
BASE_URL="$base" SCREENSHOT="$out/viewer.png" node "$here/viewer.test.mjs" || status=$?
if [ "$status" != 0 ]; then
  echo "[run.sh] browser test failed; server log tail:" >&2
  tail -n 20 "$out/server.log" >&2
  exit "$status"
fi
stop_server

# The viewer against a server that needs an API key (a fresh key from keygen).
made="$("$bin" keygen viewer-test)"
api_key="$(printf '%s\n' "$made" | sed -n 's/^key: //p')"
printf '%s\n' "$made" | sed -n 's/^line: //p' >"$out/api-keys"
start_server "$out/server-keys.log" --api-keys "$out/api-keys"
BASE_URL="$base" API_KEY="$api_key" node "$here/auth.test.mjs" || status=$?
if [ "$status" != 0 ]; then
  echo "[run.sh] browser key test failed; server log tail:" >&2
  tail -n 20 "$out/server-keys.log" >&2
fi
exit "$status"
