#!/usr/bin/env bash
# Compares two cargo profiles of the `shapecomplete` binary on the same machine, in the
# same run: build time, binary size, and `shapecomplete bench` (the end-to-end
# completion of the bundled samples at 128³) run alternately A, B, A, B, … so that
# drifts of the machine's load hit both alike.
#
#   scripts/bench_profiles.sh [PROFILE_A=release] [PROFILE_B=release-lto] [ROUNDS=5] [RUNS=24]
#
# Prints, per profile, the median over the rounds of each round's median total and
# per-stage times, and the ratio B / A. The JSON of every round is kept under
# target/bench-profiles/. Build times are only comparable when both builds start from
# the same state (e.g. both cold); the script reports what it measured.
set -euo pipefail
cd "$(dirname "$0")/.."
A=${1:-release}
B=${2:-release-lto}
ROUNDS=${3:-5}
RUNS=${4:-24}
OUT=target/bench-profiles
mkdir -p "$OUT"
TARGET=${CARGO_TARGET_DIR:-target}

declare -A BUILD_S SIZE
for p in "$A" "$B"; do
  start=$(date +%s.%N)
  cargo build --locked --profile "$p" --bin shapecomplete
  end=$(date +%s.%N)
  BUILD_S[$p]=$(echo "$end - $start" | bc)
  cp "$TARGET/$p/shapecomplete" "$OUT/shapecomplete-$p"
  SIZE[$p]=$(stat -c %s "$OUT/shapecomplete-$p")
done

# The database is built once (by the first run) and shared.
for r in $(seq 1 "$ROUNDS"); do
  for p in "$A" "$B"; do
    "$OUT/shapecomplete-$p" bench --runs "$RUNS" --json "$OUT/$p-$r.json" > /dev/null
  done
done

python3 - "$OUT" "$A" "$B" "$ROUNDS" "${BUILD_S[$A]}" "${BUILD_S[$B]}" "${SIZE[$A]}" "${SIZE[$B]}" <<'PY'
import json, statistics, sys
out, a, b, rounds = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
build = {a: float(sys.argv[5]), b: float(sys.argv[6])}
size = {a: int(sys.argv[7]), b: int(sys.argv[8])}
def load(p):
    return [json.load(open(f"{out}/{p}-{r}.json")) for r in range(1, rounds + 1)]
rep = {p: load(p) for p in (a, b)}
def series(p, stage):
    if stage == "total":
        return [x["total"]["median_ms"] for x in rep[p]]
    return [dict((n, s) for n, s in x["stages"])[stage]["median_ms"] for x in rep[p]]
stages = [n for n, _ in rep[a][0]["stages"]] + ["total"]
r0 = rep[a][0]
print(f"{rounds} rounds x {r0['runs']} runs, {r0['resolution']}^3, {r0['threads']} threads; "
      f"median over rounds of each round's median (ms)\n")
print(f"| | {a} | {b} | {b} / {a} |\n|---|---:|---:|---:|")
for s in stages:
    ma, mb = statistics.median(series(a, s)), statistics.median(series(b, s))
    print(f"| {s} | {ma:.1f} | {mb:.1f} | {mb / ma:.3f} |")
print(f"| binary size (MB) | {size[a] / 1e6:.1f} | {size[b] / 1e6:.1f} | {size[b] / size[a]:.3f} |")
print(f"| build time of this run (s) | {build[a]:.0f} | {build[b]:.0f} | |")
PY
