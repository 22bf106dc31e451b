#!/usr/bin/env bash
# The trainer's speed against PyTorch's, side by side in one run (issue 26, item 1):
# `shapecomplete-train bench-train` (burn, flex backend) and scripts/train_speed.py
# (the same network in PyTorch), interleaved per cell so that the machine's load hits
# both alike, at the same thread count. PyTorch comes from PyPI into a throwaway venv
# under /tmp (made once, reused; its install time and size are printed when it is made).
#
#   scripts/train_speed.sh BIN [THREADS=2] [STEPS=10] [WARMUP=2] [WIDTHS="16 32 48"] [BATCHES="16 32"]
#
# BIN is a shapecomplete-train binary (e.g. target/release/shapecomplete-train, built with
# `cargo build --release --features train --bin shapecomplete-train`). Prints a Markdown
# table (median samples/s of each, ratio burn / PyTorch); every cell's JSON stays under
# target/train-speed/. TORCH_VENV (default /tmp/shapecomplete-torch-venv) picks the venv,
# TORCH_SPEC (default `torch`) what pip installs. STEPS_<W>_<B> (e.g. STEPS_48_32=4)
# overrides the timed steps of one cell.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:?usage: scripts/train_speed.sh BIN [THREADS] [STEPS] [WARMUP] [WIDTHS] [BATCHES]}
THREADS=${2:-2}
STEPS=${3:-10}
WARMUP=${4:-2}
WIDTHS=${5:-16 32 48}
BATCHES=${6:-16 32}
VENV=${TORCH_VENV:-/tmp/shapecomplete-torch-venv}
SPEC=${TORCH_SPEC:-torch}
OUT=target/train-speed
mkdir -p "$OUT"

if ! "$VENV/bin/python" -c 'import torch' 2>/dev/null; then
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  t0=$(date +%s)
  "$VENV/bin/pip" install --disable-pip-version-check --no-cache-dir "$SPEC" 2>&1 |
    tee "$OUT/pip-install.log" | grep -E '^(Downloading|Successfully)' || true
  t1=$(date +%s)
  "$VENV/bin/python" -c 'import torch' # fails loudly when the wheel cannot import
  mb=$(grep -oE '^ *Downloading .* \(([0-9.]+) (MB|kB)\)' "$OUT/pip-install.log" |
    grep -oE '[0-9.]+ (MB|kB)\)$' | awk '{ s += ($2 == "MB)") ? $1 : $1 / 1000 } END { printf "%.0f", s }')
  echo "torch install: $((t1 - t0)) s, ${mb} MB downloaded, venv $(du -sh "$VENV" | cut -f1)" |
    tee "$OUT/install.txt"
fi
"$VENV/bin/python" -W ignore -c 'import torch; print("torch", torch.__version__)'

for b in $BATCHES; do
  for w in $WIDTHS; do
    var="STEPS_${w}_${b}"
    s=${!var:-$STEPS}
    # burn first, then PyTorch, for each cell: the two see the same stretch of load.
    RAYON_NUM_THREADS=$THREADS "$BIN" bench-train --network epn --width "$w" --batch "$b" \
      --warmup "$WARMUP" --steps "$s" --threads "$THREADS" --json "$OUT/burn-$w-$b.json" > /dev/null
    "$VENV/bin/python" scripts/train_speed.py --network epn --width "$w" --batch "$b" \
      --warmup "$WARMUP" --steps "$s" --threads "$THREADS" --json "$OUT/torch-$w-$b.json" > /dev/null
    echo "done width $w batch $b ($s steps)" >&2
  done
done

python3 - "$OUT" "$BATCHES" "$WIDTHS" <<'PY'
import json, sys
out, batches, widths = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
print("| batch | width | parameters | steps | burn samples/s | PyTorch samples/s | burn / PyTorch | burn step ms (fwd / bwd / optim) | PyTorch step ms (fwd / bwd / optim) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for b in batches:
    for w in widths:
        r = json.load(open(f"{out}/burn-{w}-{b}.json"))
        t = json.load(open(f"{out}/torch-{w}-{b}.json"))
        assert r["parameters"] == t["parameters"], (w, r["parameters"], t["parameters"])
        ph = lambda x: " / ".join(f"{x['median_' + p + '_ms']:.0f}" for p in ("forward", "backward", "optimizer"))
        print(f"| {b} | {w} | {r['parameters']:,} | {r['steps']} | {r['median_samples_per_second']:.1f} "
              f"| {t['median_samples_per_second']:.1f} "
              f"| {r['median_samples_per_second'] / t['median_samples_per_second']:.2f} "
              f"| {ph(r)} | {ph(t)} |")
PY
