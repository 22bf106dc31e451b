#!/usr/bin/env bash
# Load benchmark of `POST /v1/complete` with a .sdf body against a release server.
#
#   cargo build --release --bin shapecomplete
#   scripts/load_bench.sh                      # concurrency 1, 2, 8; 30 s each; 128³ PLY
#   DURATION=10s CONCURRENCY="1 4" RESOLUTION=32 scripts/load_bench.sh
#
# Uses `hey` (Debian: apt-get install hey). The scan is a virtual scan of a procedural
# chair made with the same binary (`shapes` + `scan`) unless SDF names a file. Prints,
# per concurrency: requests, throughput, p50 / p99 latency, non-200 answers and errors,
# and the server's peak RSS during that run (VmHWM from /proc, reset between runs when
# the kernel allows), and the server's log lines written during that run (RUST_LOG,
# default info). Extra server flags go in SERVER_ARGS.
set -euo pipefail
cd "$(dirname "$0")/.."

BIN=${SHAPECOMPLETE_BIN:-target/release/shapecomplete}
DURATION=${DURATION:-30s}
CONCURRENCY=${CONCURRENCY:-"1 2 8"}
RESOLUTION=${RESOLUTION:-128}
FORMAT=${FORMAT:-ply}
SERVER_ARGS=${SERVER_ARGS:-}
command -v hey >/dev/null || { echo "needs hey (apt-get install hey)" >&2; exit 1; }
[[ -x "$BIN" ]] || { echo "no server binary at $BIN (cargo build --release)" >&2; exit 1; }

WORK=$(mktemp -d)
SERVER_PID=
cleanup() {
  if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then kill -KILL "$SERVER_PID" || true; fi
  rm -rf "$WORK"
}
trap cleanup EXIT

if [[ -z "${SDF:-}" ]]; then
  "$BIN" shapes --class chair --count 1 --seed 424242 --out "$WORK/shapes" >/dev/null 2>&1
  "$BIN" scan "$WORK/shapes/chair/chair_424242.obj" --views 3 --seed 7 --out "$WORK/scan.sdf" >/dev/null 2>&1
  SDF=$WORK/scan.sdf
fi

PORT=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
ADDR=127.0.0.1:$PORT
# shellcheck disable=SC2086
"$BIN" serve --listen "$ADDR" --models models --database "${DATABASE:-data/database}" \
  --log-format json $SERVER_ARGS >"$WORK/server.log" 2>&1 &
SERVER_PID=$!
for _ in $(seq 1 1200); do
  kill -0 "$SERVER_PID" 2>/dev/null || { cat "$WORK/server.log" >&2; exit 1; }
  if [[ $(curl -s -o /dev/null -w '%{http_code}' "http://$ADDR/v2/health/ready" || true) == 200 ]]; then break; fi
  sleep 0.5
done
[[ $(curl -s -o /dev/null -w '%{http_code}' "http://$ADDR/v2/health/ready") == 200 ]] || { echo "not ready" >&2; cat "$WORK/server.log" >&2; exit 1; }

URL="http://$ADDR/v1/complete?resolution=$RESOLUTION&format=$FORMAT"
# One warm-up request, and the answer's size.
BYTES=$(curl -s -o "$WORK/out.$FORMAT" -w '%{size_download}' -H 'content-type: application/octet-stream' \
  --data-binary "@$SDF" "$URL")
echo "server $BIN on $ADDR ($(nproc) cores); body $(stat -c %s "$SDF") B .sdf; answer $BYTES B $FORMAT at ${RESOLUTION}³"
echo "models: $(curl -s "http://$ADDR/v1/models" | python3 -c 'import json,sys; j=json.load(sys.stdin); print("max_concurrent", j["limits"]["max_concurrent"], "queue", j["limits"]["queue"], "database_shapes", j["database_shapes"])')"
printf '%-12s %9s %10s %10s %10s %10s %12s %9s\n' concurrency requests 'req/s' 'p50 ms' 'p99 ms' 'non-200' 'peak RSS MB' 'log lines'
lines_before=$(wc -l <"$WORK/server.log")
for c in $CONCURRENCY; do
  echo 5 >"/proc/$SERVER_PID/clear_refs" 2>/dev/null || true
  hey -z "$DURATION" -c "$c" -m POST -T application/octet-stream -D "$SDF" "$URL" >"$WORK/hey_$c.txt"
  rps=$(awk '/Requests\/sec:/ {print $2}' "$WORK/hey_$c.txt")
  p50=$(awk '/ 50% in / {printf "%.0f", $3 * 1000}' "$WORK/hey_$c.txt")
  p99=$(awk '/ 99% in / {printf "%.0f", $3 * 1000}' "$WORK/hey_$c.txt")
  ok=$(awk '/\[200\]/ {print $2}' "$WORK/hey_$c.txt")
  total=$(awk '/^Status code distribution:/ {on=1; next} on && /\[[0-9]+\]/ {n += $2} END {print n + 0}' "$WORK/hey_$c.txt")
  errors=$(awk '/^Error distribution:/ {on=1; next} on && /\[[0-9]+\]/ {n += $1} END {print n + 0}' "$WORK/hey_$c.txt" | tr -d '[]')
  rss=$(awk '/VmHWM/ {printf "%.0f", $2 / 1024}' "/proc/$SERVER_PID/status")
  lines=$(wc -l <"$WORK/server.log")
  printf '%-12s %9s %10s %10s %10s %10s %12s %9s\n' "$c" "$total" "$rps" "$p50" "$p99" "$(( total - ${ok:-0} + errors ))" "$rss" "$(( lines - ${last_lines:-$lines_before} ))"
  last_lines=$lines
done
kill -TERM "$SERVER_PID"
wait "$SERVER_PID" && echo "server drained and exited 0"
SERVER_PID=
