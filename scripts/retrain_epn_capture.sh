#!/usr/bin/env bash
# The EPN retrained on what the capture stage makes (issue 27, items 3 and 4), as one
# script. The data of the committed width-16 EPN (scripts/retrain.sh: procedural shapes
# and the real library's database part through the virtual scanner, a third with a floor
# and sensor noise), now with the real vehicles in the library, plus scans made by the
# service's own capture stage (`dataset --capture-mix --random-heading 0`: per scan, depth
# frames rendered under conditions drawn from the standard mix and fused by
# `capture::capture` as the server does). The scans are at the canonical heading: the
# heading stage turns a scan there before the EPN runs. Same network and recipe as the
# committed EPN (width 16, 12 epochs, batch 16, Adam 1e-3 halved every 3 epochs,
# smooth-l1, seed 1).
#
#   scripts/retrain_epn_capture.sh WORKDIR   (BIN: the folder with shapecomplete and
#                                            shapecomplete-train; default target/release,
#                                            cargo build --release --features train --bins)
#
# Then the classifier on the same training set (width 16, batch 16, Adam 1e-3 halved
# every 3 epochs, ±2-voxel shifts, seed 1; CLS_EPOCHS, default 5).
#
# Every step is skipped when its output exists, so the script can be run again after an
# interruption (the training continues with --resume). EPOCHS (default 4: the committed
# EPN of 2026-12-25) and MAX_MINUTES (default: none) bound the EPN's training. The EPN's
# class vectors come from CLASSIFIER (default: the classifier of 2026-12-24, kept in
# models/candidates/capture-2026-12-25/, with which the committed EPN was trained).
# Real meshes: only the default catalog of Debian's sweethome3d, the BlendSwap-CC-0 pack
# of sweethome3d-furniture, and crrcsim-data, trigger-rally-data and 0ad-data.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=${1:?usage: scripts/retrain_epn_capture.sh WORKDIR}
BIN=${BIN:-$ROOT/target/release}
EPOCHS=${EPOCHS:-4}
CLS_EPOCHS=${CLS_EPOCHS:-5}
CLASSIFIER=${CLASSIFIER:-$ROOT/models/candidates/capture-2026-12-25/classifier-2026-12-24.onnx}
mkdir -p "$W" && cd "$W"
T=$BIN/shapecomplete-train

source "$ROOT/scripts/real_lib.sh"
# The vehicles into the same library (one split.json for both).
if [[ ! -f real-lib/vehicles.json ]]; then
  if [[ ! -d vroot ]]; then
    mkdir -p vdebs && (cd vdebs && apt-get download crrcsim-data trigger-rally-data 0ad-data)
    for d in vdebs/*.deb; do dpkg-deb -x "$d" vroot; done
  fi
  "$T" import-vehicles --source vroot --out real-lib
fi

run() { local out=$1; shift; [[ -f $out/manifest.json ]] || "$T" dataset --out "$out" "$@"; }
# The committed EPN's data (the virtual scanner), the library now with the vehicles.
run p-a --train-per-class 100 --test-per-class 0 --trajectories 6 --seed 21
run p-b --train-per-class 50 --test-per-class 0 --trajectories 6 --seed 22 --floor --noise
run r-a --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 12 --seed 23
run r-b --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 6 --seed 24 --floor --noise
# What the capture stage makes, at the canonical heading.
run c-p --capture-mix --random-heading 0 --train-per-class 50 --test-per-class 0 --trajectories 4 --seed 31
run c-r --capture-mix --random-heading 0 --mesh-library real-lib --split database --train-per-class 100 --test-per-class 0 --trajectories 4 --seed 32
# The per-epoch validation metric (never a test split): procedural and real validation
# scans, by the virtual scanner and by the capture stage.
run v-p --train-per-class 0 --test-per-class 3 --trajectories 4 --seed 25
run real-val --mesh-library real-lib --split validation --test-per-class 100 --trajectories 6
run c-val --capture-mix --random-heading 0 --train-per-class 0 --test-per-class 3 --trajectories 4 --seed 25
[[ -f train-set/manifest.json ]] || "$T" merge-datasets --out train-set --from p-a p-b r-a r-b c-p c-r v-p real-val c-val

mkdir -p runs models-capture
E=(train-epn --data train-set --variant epn-unet-class --classifier "$CLASSIFIER"
   --width 16 --batch 16 --lr-step 3 --loss smooth-l1 --seed 1 --quiet --epochs "$EPOCHS" --out runs/epn-capture)
[[ -n ${MAX_MINUTES:-} ]] && E+=(--max-minutes "$MAX_MINUTES")
if [[ -f runs/epn-capture/run.json ]]; then "$T" "${E[@]}" --resume; else "$T" "${E[@]}"; fi
[[ -f models-capture/epn.onnx ]] || "$T" export --checkpoint runs/epn-capture --out models-capture/epn.onnx
C=(train-classifier --data train-set --width 16 --batch 16 --lr-step 3 --seed 1 --quiet
   --epochs "$CLS_EPOCHS" --out runs/cls-capture)
if [[ -f runs/cls-capture/run.json ]]; then "$T" "${C[@]}" --resume; else "$T" "${C[@]}"; fi
[[ -f models-capture/classifier.onnx ]] || "$T" export --checkpoint runs/cls-capture --out models-capture/classifier.onnx
echo "models: $W/models-capture (runs: $W/runs/epn-capture, $W/runs/cls-capture); the database"
echo "embeddings come from the classifier: shapecomplete build-db --models $W/models-capture"
