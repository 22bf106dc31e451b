#!/usr/bin/env bash
# The retraining of 2026-12-21 (issue 14), as one script: training data (procedural +
# the real library's database part, with floors and sensor noise part of the time),
# the classifier, two EPN widths, their export, and the held-out splits for `eval`.
#
#   scripts/retrain.sh WORKDIR        (needs target/release/shapecomplete{,-train}:
#                                      cargo build --release --features train --bins)
#
# Every step is skipped when its output exists, so the script can be run again after an
# interruption (a training run continues with --resume). Wall times on the 2-core
# development machine with builds beside it: data ~30 min, classifier ~40 min,
# EPN width 12 ~57 min (8 epochs, 8208 scans, 20-26 samples/s shared).
# Real meshes: only the default catalog of Debian's sweethome3d and the BlendSwap-CC-0
# pack of sweethome3d-furniture (every other pack is deleted at once).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=${1:?usage: scripts/retrain.sh WORKDIR}
mkdir -p "$W" && cd "$W"
T=$ROOT/target/release/shapecomplete-train
S=$ROOT/target/release/shapecomplete

if [[ ! -f real-lib/split.json ]]; then
  mkdir -p debs && (cd debs && apt-get download sweethome3d sweethome3d-furniture)
  for d in debs/*.deb; do dpkg-deb -x "$d" pkgroot; done
  find pkgroot -name '*.sh3f' ! -name 'BlendSwap-CC-0.sh3f' -delete
  rm -f debs/sweethome3d-furniture_*.deb
  "$T" import-catalog --source pkgroot --out real-lib
fi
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
train cls16 train-classifier --data train-set --width 16 --epochs 8 --batch 16 --lr-step 3 --seed 1 --quiet
[[ -f cls16.onnx ]] || "$T" export --checkpoint runs/cls16 --out cls16.onnx
for w in 12 16; do
  train "epn$w" train-epn --data train-set --variant epn-unet-class --classifier cls16.onnx \
    --width "$w" --epochs 8 --batch 16 --lr-step 3 --loss smooth-l1 --seed 1 --quiet
  mkdir -p "models-w$w" && cp cls16.onnx "models-w$w/classifier.onnx"
  [[ -f models-w$w/epn.onnx ]] || "$T" export --checkpoint "runs/epn$w" --out "models-w$w/epn.onnx"
done

# Held-out splits: a fresh procedural test split (seed 12) and the real validation split,
# each at canonical / random heading, with and without a floor; the default database mix.
P="--train-per-class 0 --test-per-class 4 --trajectories 4 --seed 12"
run test12 $P; run test12-h $P --heading random; run test12-f $P --floor
run test12-hf $P --heading random --floor
R="--mesh-library real-lib --split validation --test-per-class 100 --trajectories 6"
run real-val-h $R --heading random; run real-val-f $R --floor; run real-val-hf $R --heading random --floor
[[ -f db-mixed/database.json ]] || "$S" build-db --out db-mixed --mesh-library real-lib --with-procedural --models models-w12
echo "evaluate with: $S eval --dataset D --models models-w12 --database db-mixed [--heading estimate for *-h*] [--limit 64] --json D.json"
