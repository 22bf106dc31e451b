#!/usr/bin/env bash
# The classifier retrained on what the capture stage makes (issue 27, item 3), as one
# script: the committed classifier's own training data (procedural shapes, the virtual
# scanner: `dataset --seed 1 --train-per-class 50 --trajectories 6`), the real
# library's database part, and scans made by the service's capture stage
# (`dataset --capture-mix --random-heading 0`: per scan, depth frames rendered under
# conditions drawn from the standard mix, fused by `capture::capture` as the server
# does). The heading stage scores candidate yaws with this classifier's top
# probability, so it must know the canonical heading only: the capture-stage scans are
# all at the canonical heading (the heading stage turns a scan there first).
#
#   scripts/retrain_classifier.sh WORKDIR     (BIN: the folder with shapecomplete and
#                                             shapecomplete-train; default target/release,
#                                             cargo build --release --features train --bins)
#
# Every step is skipped when its output exists, so the script can be run again after an
# interruption (the training continues with --resume).
# Real meshes: only the default catalog of Debian's sweethome3d and the BlendSwap-CC-0
# pack of sweethome3d-furniture (every other pack is deleted at once).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=${1:?usage: scripts/retrain_classifier.sh WORKDIR}
BIN=${BIN:-$ROOT/target/release}
mkdir -p "$W" && cd "$W"
T=$BIN/shapecomplete-train

source "$ROOT/scripts/real_lib.sh"
run() { local out=$1; shift; [[ -f $out/manifest.json ]] || "$T" dataset --out "$out" "$@"; }
# The committed classifier's data (the virtual scanner, canonical heading).
run virtual --train-per-class 50 --test-per-class 0 --trajectories 6 --seed 1
# The real library's database part (the virtual scanner, a third with floor and noise).
run real --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 6 --seed 23
# What the capture stage makes, at the canonical heading.
run capture --capture-mix --random-heading 0 --train-per-class 50 --test-per-class 0 --trajectories 4 --seed 31
run real-capture --capture-mix --random-heading 0 --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 3 --seed 32
# The per-epoch validation metric: capture-stage scans of the procedural validation
# seed range (never a test split).
run capture-val --capture-mix --random-heading 0 --train-per-class 0 --test-per-class 3 --trajectories 4 --seed 25
[[ -f cls-set/manifest.json ]] || "$T" merge-datasets --out cls-set --from virtual real capture real-capture capture-val

mkdir -p runs
A=(train-classifier --data cls-set --width 16 --epochs 8 --batch 16 --lr-step 3 --seed 1 --quiet --out runs/cls-capture)
if [[ -f runs/cls-capture/run.json ]]; then "$T" "${A[@]}" --resume; else "$T" "${A[@]}"; fi
[[ -f classifier.onnx ]] || "$T" export --checkpoint runs/cls-capture --out classifier.onnx
echo "classifier: $W/classifier.onnx (run: $W/runs/cls-capture/run.json)"
