#!/usr/bin/env bash
# The retraining of 2026-12-21 (issue 14), as one script: training data (procedural +
# the real library's database part, with floors and sensor noise part of the time),
# the EPN at width 16 (8 epochs, then on to 12) beside a classifier with scale jitter,
# their export, and the held-out splits for `eval`. (The morning's run of this script
# trained a classifier without jitter and the EPN at width 12: their cards are in
# models/candidates/retrain-2026-12-21/, this one's in .../retrain-2026-12-21b/.)
#
#   scripts/retrain.sh WORKDIR        (needs target/release/shapecomplete{,-train}:
#                                      cargo build --release --features train --bins)
#
# Every step is skipped when its output exists, so the script can be run again after an
# interruption (a training run continues with --resume). Wall times on the 2-core
# development machine (each training run is single-threaded: one core each): data
# 12 min, classifier 21 min, EPN width 16 37 min for 8 epochs and 52 min for 12 (8208
# scans, 25-41 samples/s).
# Real meshes: only the default catalog of Debian's sweethome3d and the BlendSwap-CC-0
# pack of sweethome3d-furniture (every other pack is deleted at once).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=${1:?usage: scripts/retrain.sh WORKDIR}
mkdir -p "$W" && cd "$W"
T=$ROOT/target/release/shapecomplete-train
S=$ROOT/target/release/shapecomplete

source "$ROOT/scripts/real_lib.sh"
run() { local out=$1; shift; [[ -f $out/manifest.json ]] || "$T" dataset --out "$out" "$@"; }
# Training shapes: 150 procedural per class (a third with a floor and noise), the real
# library's database part twice (12 + 6 trajectories, the second with floor and noise).
run p-a --train-per-class 100 --test-per-class 0 --trajectories 6 --seed 21
run p-b --train-per-class 50 --test-per-class 0 --trajectories 6 --seed 22 --floor --noise
run r-a --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 12 --seed 23
run r-b --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 6 --seed 24 --floor --noise
# Validation (the runs' per-epoch test metric; never the test split): procedural seed 25
# and the real library's validation part.
run v-p --train-per-class 0 --test-per-class 3 --trajectories 4 --seed 25
run real-val --mesh-library real-lib --split validation --test-per-class 100 --trajectories 6
[[ -f train-set/manifest.json ]] || "$T" merge-datasets --out train-set --from p-a p-b r-a r-b v-p real-val

mkdir -p runs
train() { local out=$1; shift; if [[ -f runs/$out/run.json ]]; then "$T" "$@" --out "runs/$out" --resume; else "$T" "$@" --out "runs/$out"; fi; }
# The second retrain (2026-12-21, evening), on the same data: the EPN at width 16 trained
# to the end (the first retrain's width 12 is the comparison; its run is in
# models/candidates/retrain-2026-12-21/run-epn12.json), taking its class vector from the
# committed classifier so that it starts at once, beside a classifier with scale jitter
# of the box fit (the first retrain's cls16, without, is the comparison).
(
  E=(train-epn --data train-set --variant epn-unet-class --classifier "$ROOT/models/classifier.onnx"
     --width 16 --batch 16 --lr-step 3 --loss smooth-l1 --seed 1 --quiet)
  mkdir -p models-w16 models-w16e12
  if [[ ! -f models-w16/epn.onnx ]]; then       # 8 epochs, as the width-12 run
    train epn16 "${E[@]}" --epochs 8
    "$T" export --checkpoint runs/epn16 --out models-w16/epn.onnx
    cp runs/epn16/run.json runs/epn16-e8.json
  fi
  # then on to 12 epochs (--resume continues exactly where an uninterrupted 12-epoch run
  # would be: the learning rate halves every 3 epochs either way)
  train epn16 "${E[@]}" --epochs 12
  [[ -f models-w16e12/epn.onnx ]] || "$T" export --checkpoint runs/epn16 --out models-w16e12/epn.onnx
  cp "$ROOT/models/classifier.onnx" models-w16/; cp "$ROOT/models/classifier.onnx" models-w16e12/
) > epn16.log 2>&1 &
epn_pid=$!
train cls16j train-classifier --data train-set --width 16 --epochs 8 --batch 16 --lr-step 3 --scale-jitter 0.1 --seed 1 --quiet \
  > classifiers.log 2>&1
[[ -f cls16j.onnx ]] || "$T" export --checkpoint runs/cls16j --out cls16j.onnx >> classifiers.log 2>&1
wait "$epn_pid"

# Held-out splits: a fresh procedural test split (seed 12) and the real validation split,
# each at canonical / random heading, with and without a floor; the default database mix.
P="--train-per-class 0 --test-per-class 4 --trajectories 4 --seed 12"
run test12 $P; run test12-h $P --heading random; run test12-f $P --floor
run test12-hf $P --heading random --floor
R="--mesh-library real-lib --split validation --test-per-class 100 --trajectories 6"
run real-val-h $R --heading random; run real-val-f $R --floor; run real-val-hf $R --heading random --floor
[[ -f db-mixed/database.json ]] || "$S" build-db --out db-mixed --mesh-library real-lib --with-procedural --models models-w16e12
echo "evaluate with: $S eval --dataset D --models models-w16e12 --database db-mixed [--heading estimate for *-h*] [--limit 64] --json D.json"
