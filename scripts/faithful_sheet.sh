#!/usr/bin/env bash
# Contact sheet of completions, one row per class: the scan's observed surface, the
# 3D-EPN at 32³, the final 128³ mesh and the ground truth, so one can see that the
# scanned parts come back as scanned (issue "Faithful completion").
#   scripts/faithful_sheet.sh DATASET OUT.png [SCAN_INDEX]
# DATASET: a dataset from `shapecomplete-train dataset` (its test split is used; pick a
# fresh one, never a split you tune on). SCAN_INDEX: which scan of the first test shape
# of each class (default 2: a 3-view trajectory).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:?dataset directory}
out=${2:?output png}
scan=${3:-2}
bin=${SHAPECOMPLETE_BIN:-target/release/shapecomplete}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
inputs=()
for class in chair table sofa lamp airplane car cabinet boat; do
  entry=$(python3 - "$data" "$class" "$scan" <<'PY'
import json, sys
m = json.load(open(sys.argv[1] + "/manifest.json"))
e = [e for e in m["splits"]["test"] if e["class"] == sys.argv[2]][0]
print(e["scans"][int(sys.argv[3]) % len(e["scans"])], e["df_hi"])
PY
)
  read -r sdf truth <<<"$entry"
  d="$tmp/$class"
  mkdir -p "$d"
  "$bin" complete "$data/$sdf" --out "$d/final.ply" --stages "$d" >/dev/null 2>&1
  cp "$d/input.ply" "$tmp/${class}_1_scan.ply"
  cp "$d/coarse.ply" "$tmp/${class}_2_epn32.ply"
  cp "$d/final.ply" "$tmp/${class}_3_final128.ply"
  cp "$data/$truth" "$tmp/${class}_4_truth128.df"
  inputs+=("${class}_1_scan.ply" "${class}_2_epn32.ply" "${class}_3_final128.ply" "${class}_4_truth128.df")
done
case "$out" in /*) ;; *) out="$PWD/$out" ;; esac
case "$bin" in */*) bin=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin") ;; esac
(cd "$tmp" && "$bin" preview "${inputs[@]}" --out "$out" --tile 192 --columns 4)
echo "wrote $out"
