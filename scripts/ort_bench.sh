#!/usr/bin/env bash
# tract against onnxruntime on the committed models, side by side in one run (issue 28,
# item 3): `shapecomplete bench-models` (the service's own model loading, tract, one
# thread) and scripts/ort_bench.py (onnxruntime from PyPI, intra_op_num_threads = 1,
# inter_op_num_threads = 1, sequential) time the classifier and the EPN on the same
# inputs: the viewer's six sample scans, encoded as the service encodes them, the EPN
# fed the classifier's probabilities of each. The rounds alternate (tract's graph as
# the service runs it, the graph as exported, onnxruntime; the order turns every
# round) so that the machine's load hits all alike. Before timing, onnxruntime's
# outputs are checked against tract's on the same inputs (max |diff| ≤ 1e-4, both
# graphs).
#
#   scripts/ort_bench.sh BIN [ROUNDS=8] [RUNS=5] [WARMUP=1]
#
# BIN is a shapecomplete binary (e.g. target/release/shapecomplete). Each round is RUNS
# passes over the six inputs per runtime. Prints a Markdown table: the median of every
# call of each (ms) and the ratio of the medians, tract / onnxruntime; also the median of
# the rounds' own ratios. The JSON of every round stays under target/ort-bench/.
# ORT_VENV (default /tmp/shapecomplete-ort-venv) is the venv (made once, reused),
# ORT_SPEC (default `onnxruntime`) what pip installs.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:?usage: scripts/ort_bench.sh BIN [ROUNDS] [RUNS] [WARMUP]}
ROUNDS=${2:-8}
RUNS=${3:-5}
WARMUP=${4:-1}
VENV=${ORT_VENV:-/tmp/shapecomplete-ort-venv}
SPEC=${ORT_SPEC:-onnxruntime}
OUT=target/ort-bench
rm -rf "$OUT"
mkdir -p "$OUT"

if ! "$VENV/bin/python" -c 'import onnxruntime, numpy' 2>/dev/null; then
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --disable-pip-version-check --no-cache-dir "$SPEC" numpy |
    grep -E '^Successfully' || true
fi
PY="$VENV/bin/python"

# The inputs and tract's outputs of both graphs; onnxruntime checked against each.
for g in rewritten as-exported; do
  "$BIN" bench-models --graph "$g" --runs 1 --warmup 0 --write "$OUT/data-$g" > /dev/null
  echo "check $g: $("$PY" scripts/ort_bench.py --data "$OUT/data-$g" --check)"
done
DATA="$OUT/data-rewritten"

tract() { "$BIN" bench-models --graph "$1" --runs "$RUNS" --warmup "$WARMUP" --json "$2" > /dev/null; }
ort() { "$PY" scripts/ort_bench.py --data "$DATA" --runs "$RUNS" --warmup "$WARMUP" --json "$1" > /dev/null; }
for r in $(seq 1 "$ROUNDS"); do
  case $((r % 3)) in
    1) tract rewritten "$OUT/rewritten-$r.json"; tract as-exported "$OUT/as-exported-$r.json"; ort "$OUT/ort-$r.json" ;;
    2) ort "$OUT/ort-$r.json"; tract rewritten "$OUT/rewritten-$r.json"; tract as-exported "$OUT/as-exported-$r.json" ;;
    0) tract as-exported "$OUT/as-exported-$r.json"; ort "$OUT/ort-$r.json"; tract rewritten "$OUT/rewritten-$r.json" ;;
  esac
  echo "round $r/$ROUNDS done" >&2
done

"$PY" - "$OUT" "$ROUNDS" "$RUNS" <<'PY'
import json, statistics as st, sys
out, rounds, runs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
load = lambda k, r: json.load(open(f"{out}/{k}-{r}.json"))
kinds = ["rewritten", "as-exported", "ort"]
data = {k: [load(k, r) for r in range(1, rounds + 1)] for k in kinds}
ort_version = data["ort"][0]["runtime"]
print(f"tract (one thread) against {ort_version} (intra_op 1, inter_op 1, sequential); "
      f"{rounds} alternating rounds × {runs} passes × {len(data['ort'][0]['inputs'])} inputs\n")
print("| model | tract, rewritten graph (service) ms | tract, graph as exported ms | onnxruntime ms | rewritten / ort | as exported / ort | rewritten / ort, median of rounds |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for m in ["classifier", "epn"]:
    med = {k: st.median([c for d in data[k] for c in d[m]["calls_ms"]]) for k in kinds}
    per_round = st.median(
        st.median(a[m]["calls_ms"]) / st.median(b[m]["calls_ms"])
        for a, b in zip(data["rewritten"], data["ort"]))
    print(f"| {m} | {med['rewritten']:.3f} | {med['as-exported']:.3f} | {med['ort']:.3f} | "
          f"{med['rewritten'] / med['ort']:.2f}× | {med['as-exported'] / med['ort']:.2f}× | {per_round:.2f}× |")
PY
