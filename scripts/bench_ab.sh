#!/usr/bin/env bash
# Compares two `shapecomplete` binaries (e.g. main before and after a change, both built
# with `cargo build --release`) on the same machine, in the same run: `shapecomplete
# bench` run alternately A, B, A, B, … so that drifts of the machine's load hit both
# alike.
#
#   scripts/bench_ab.sh BIN_A BIN_B [ROUNDS=5] [RUNS=20] [-- extra bench args, e.g. --frames 3]
#
# Prints the median over the rounds of each round's median total and per-stage times,
# and the ratio B / A. The JSON of every round is kept under target/bench-ab/. Both
# binaries use the same models and database (the first run builds the database when
# it is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
A=${1:?usage: scripts/bench_ab.sh BIN_A BIN_B [ROUNDS] [RUNS] [-- bench args]}
B=${2:?usage: scripts/bench_ab.sh BIN_A BIN_B [ROUNDS] [RUNS] [-- bench args]}
shift 2
ROUNDS=5
RUNS=20
if [[ $# -gt 0 && $1 != -- ]]; then ROUNDS=$1; shift; fi
if [[ $# -gt 0 && $1 != -- ]]; then RUNS=$1; shift; fi
if [[ $# -gt 0 && $1 == -- ]]; then shift; fi
OUT=target/bench-ab
mkdir -p "$OUT"
for r in $(seq 1 "$ROUNDS"); do
  "$A" bench --runs "$RUNS" --json "$OUT/a-$r.json" "$@" > /dev/null
  "$B" bench --runs "$RUNS" --json "$OUT/b-$r.json" "$@" > /dev/null
done
python3 - "$OUT" "$ROUNDS" "$A" "$B" <<'PY'
import json, statistics, sys
out, rounds, na, nb = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
rep = {p: [json.load(open(f"{out}/{p}-{r}.json")) for r in range(1, rounds + 1)] for p in "ab"}
def series(p, stage):
    if stage == "total":
        return [x["total"]["median_ms"] for x in rep[p]]
    return [dict((n, s) for n, s in x["stages"]).get(stage, {"median_ms": 0.0})["median_ms"] for x in rep[p]]
stages = list(dict.fromkeys([n for p in "ab" for n, _ in rep[p][0]["stages"]])) + ["total"]
r0 = rep["a"][0]
print(f"A = {na}\nB = {nb}\n{rounds} rounds x {r0['runs']} runs, {r0['resolution']}^3, "
      f"{r0['threads']} threads; median over rounds of each round's median (ms)\n")
print("| stage | A | B | B / A |\n|---|---:|---:|---:|")
for s in stages:
    ma, mb = statistics.median(series("a", s)), statistics.median(series("b", s))
    ratio = f"{mb / ma:.3f}" if ma > 0 else "–"
    print(f"| {s} | {ma:.1f} | {mb:.1f} | {ratio} |")
PY
