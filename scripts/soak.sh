#!/usr/bin/env bash
# Soak and fault test of `shapecomplete serve` (issue 15), loopback only, bounded in time.
#
#   scripts/soak.sh                      # release binary, 8 clients for 60 s
#   SHAPECOMPLETE_BIN=target/debug/shapecomplete DURATION=30 scripts/soak.sh
#   DATABASE=/path/to/a/built/database scripts/soak.sh   # e.g. a 1,000-shape database
#
# 1. Load: starts the server with its default queue (4 x cores waiting, cores running)
#    and runs tests/soak/soak.py: CLIENTS clients for DURATION seconds mixing TSDF posts,
#    frame posts, gRPC frame streams, bad inputs and clients that hang up mid-request.
#    Passes with zero 5xx / failed good requests, every bad input refused with a 4xx,
#    p99 <= 3 x p50 per request kind, RSS flat over the last 30 s and the in-flight and
#    queue gauges back at 0. Prints the JSON report (latencies, counts, RSS).
# 2. Drain: loads it again and sends SIGTERM mid-load; the server must exit 0.
# 3. Crash during the first-start database build: a server pointed at an empty database
#    folder is killed with SIGKILL while it builds the default database; the next start
#    must find no database (the manifest is renamed into place last), remove the dead
#    build's temporary files, build it and become ready.
# The Python side runs in a virtual environment with the client package (clients/python,
# [grpc] extra), as tests/python/run.sh makes it.
set -euo pipefail
cd "$(dirname "$0")/.."

BIN=${SHAPECOMPLETE_BIN:-target/release/shapecomplete}
PYTHON=${PYTHON:-python3}
DURATION=${DURATION:-60}
CLIENTS=${CLIENTS:-8}
GRPC_VERSION=1.85.4
[[ -x "$BIN" ]] || { echo "no server binary at $BIN (cargo build --release, or set SHAPECOMPLETE_BIN)" >&2; exit 1; }

WORK=$(mktemp -d)
VENV=${VENV:-$WORK/venv}
SERVER_PID=
cleanup() {
  if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then kill -KILL "$SERVER_PID" 2>/dev/null || true; fi
  rm -rf "$WORK"
}
trap cleanup EXIT

if [[ ! -x "$VENV/bin/python" ]]; then "$PYTHON" -m venv "$VENV"; fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
  "grpcio==$GRPC_VERSION" "grpcio-tools==$GRPC_VERSION" './clients/python[grpc]'
PY="$VENV/bin/python"

free_port() { "$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
wait_ready() { # addr, seconds
  local deadline=$((SECONDS + $2))
  until curl -fsS "http://$1/v2/health/ready" >/dev/null 2>&1; do
    kill -0 "$SERVER_PID" 2>/dev/null || { echo "the server exited before it was ready" >&2; return 1; }
    (( SECONDS < deadline )) || { echo "not ready after $2 s" >&2; return 1; }
    sleep 0.5
  done
}

DB=${DATABASE:-}
if [[ -z "$DB" ]]; then
  DB="$WORK/database"
  echo "== building a small database (2 shapes per class)"
  "$BIN" build-db --out "$DB" --per-class 2 --models models >"$WORK/build-db.log" 2>&1 \
    || { cat "$WORK/build-db.log" >&2; exit 1; }
fi

start_server() { # log file
  ADDR=127.0.0.1:$(free_port)
  "$BIN" serve --listen "$ADDR" --models models --database "$DB" >"$1" 2>&1 &
  SERVER_PID=$!
  wait_ready "$ADDR" 120
}

echo "== 1. soak: $CLIENTS clients for $DURATION s"
start_server "$WORK/serve-1.log"
echo "RSS idle: $(awk '/VmRSS/ {printf "%.1f MB", $2/1024}' /proc/$SERVER_PID/status)"
status=0
"$PY" tests/soak/soak.py --addr "$ADDR" --pid "$SERVER_PID" --duration "$DURATION" --clients "$CLIENTS" \
  | tee "$WORK/soak.json" || status=$?
if grep -Eq 'status=5[0-9]{2}|panicked' "$WORK/serve-1.log"; then
  echo "the server log has 5xx answers or a panic:" >&2; grep -E 'status=5[0-9]{2}|panicked' "$WORK/serve-1.log" | head >&2
  status=1
fi
kill -TERM "$SERVER_PID"; wait "$SERVER_PID" || { echo "the server exited $? after the soak" >&2; status=1; }
SERVER_PID=
[[ $status == 0 ]] || { echo "soak FAILED" >&2; tail -20 "$WORK/serve-1.log" >&2; exit 1; }

echo "== 2. SIGTERM under load drains and exits 0"
start_server "$WORK/serve-2.log"
"$PY" tests/soak/soak.py --addr "$ADDR" --pid "$SERVER_PID" --duration 20 --clients "$CLIENTS" --no-verdict \
  >"$WORK/load-2.log" 2>&1 &
LOAD_PID=$!
sleep 8
kill -TERM "$SERVER_PID"
rc=0; wait "$SERVER_PID" || rc=$?
SERVER_PID=
wait "$LOAD_PID" 2>/dev/null || true
[[ $rc == 0 ]] || { echo "the server exited $rc on SIGTERM under load" >&2; tail -20 "$WORK/serve-2.log" >&2; exit 1; }
echo "exit status 0 on SIGTERM under load"

echo "== 3. SIGKILL during the first-start database build, then restart"
DB="$WORK/fresh-database"
ADDR=127.0.0.1:$(free_port)
"$BIN" serve --listen "$ADDR" --models models --database "$DB" >"$WORK/serve-3.log" 2>&1 &
SERVER_PID=$!
# Kill it once the build has written part of its temporary data file.
deadline=$((SECONDS + 120))
until compgen -G "$DB/.database.bin.*.tmp" >/dev/null; do
  (( SECONDS < deadline )) || { echo "no database build started" >&2; exit 1; }
  sleep 0.2
done
sleep 2
kill -KILL "$SERVER_PID"; wait "$SERVER_PID" 2>/dev/null || true
SERVER_PID=
[[ ! -f "$DB/database.json" ]] || { echo "a killed build left a manifest" >&2; exit 1; }
echo "killed mid-build; left: $(ls -A "$DB" | tr '\n' ' ')"
"$BIN" serve --listen "$ADDR" --models models --database "$DB" >"$WORK/serve-4.log" 2>&1 &
SERVER_PID=$!
wait_ready "$ADDR" 300
[[ -f "$DB/database.json" ]] || { echo "the restart did not build the database" >&2; exit 1; }
if compgen -G "$DB/.*.tmp" >/dev/null; then echo "stale temporary files remain: $(ls -A "$DB")" >&2; exit 1; fi
curl -fsS "http://$ADDR/v1/models" >/dev/null
kill -TERM "$SERVER_PID"; wait "$SERVER_PID"; SERVER_PID=
echo "the restart rebuilt the database and removed the dead build's files"
echo "== soak and fault tests passed"
