#!/usr/bin/env bash
# Writes the seed corpora of the fuzz targets with the project's own writers (the
# ignored test `make_seeds` in tests/fuzz_corpus.rs), then minimises each with afl-cmin
# into fuzz/corpus/<target>/ when cargo-afl is installed (docs/reliability.md,
# "Fuzzing"). Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="${SEEDS_DIR:-fuzz/seeds}"
rm -rf "$seeds"
mkdir -p "$seeds"
SHAPECOMPLETE_FUZZ_SEEDS="$PWD/$seeds" \
  cargo test --locked --features train --test fuzz_corpus -- --ignored make_seeds
targets="sdf ply obj off stl request_json grpc_request depth_png database"
for t in $targets; do
  rm -rf "fuzz/corpus/$t"
  if command -v cargo-afl >/dev/null && [ -x "fuzz/target/release/$t" ]; then
    # afl-cmin keeps the inputs that reach distinct edges.
    AFL_SKIP_CPUFREQ=1 cargo afl cmin -i "$seeds/$t" -o "fuzz/corpus/$t" -t 5000 \
      -- "fuzz/target/release/$t" >/dev/null
  else
    mkdir -p "fuzz/corpus/$t"
    cp "$seeds/$t"/* "fuzz/corpus/$t/"
  fi
  echo "$t: $(ls "fuzz/corpus/$t" | wc -l) files, $(du -sk "fuzz/corpus/$t" | cut -f1) KiB"
done
