#!/usr/bin/env bash
# Coverage sheet of the procedural generator: one shape of every sub-type of every
# class, labelled <class>_<subtype> (issue "Procedural classes as wide as the real
# world").
#   scripts/shapes_sheet.sh OUT.png [SEED]
# It runs `shapecomplete shapes --class all --subtypes --out DIR --seed SEED` and
# `shapecomplete preview` on the result. SHAPECOMPLETE_BIN picks the binary.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?output png}
seed=${2:-0}
bin=${SHAPECOMPLETE_BIN:-target/release/shapecomplete}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" shapes --class all --subtypes --seed "$seed" --out "$tmp/lib"
inputs=()
for class in chair table sofa lamp airplane car cabinet boat; do
  # In the generator's sub-type order (`shapes --list`).
  for st in $("$bin" shapes --list --class "$class" | sed 's/^[^:]*: //; s/ [0-9.]*%//g; s/,//g'); do
    cp "$tmp/lib/$class/$st.obj" "$tmp/${class}_${st}.obj"
    inputs+=("${class}_${st}.obj")
  done
done
case "$out" in /*) ;; *) out="$PWD/$out" ;; esac
case "$bin" in */*) bin=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin") ;; esac
(cd "$tmp" && "$bin" preview "${inputs[@]}" --out "$out" --tile 160 --columns 12)
echo "wrote $out (${#inputs[@]} sub-types)"
