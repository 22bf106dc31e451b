#!/usr/bin/env bash
# Writes the seed corpora of the fuzz targets with the project's own writers (the
# ignored test `make_seeds` in tests/fuzz_corpus.rs) into fuzz/corpus/<target>/, next to
# the inputs earlier runs added there (fuzz/update-corpus.sh); see docs/reliability.md,
# "Fuzzing". Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="${SEEDS_DIR:-fuzz/seeds}"
rm -rf "$seeds"
mkdir -p "$seeds"
SHAPECOMPLETE_FUZZ_SEEDS="$PWD/$seeds" \
  cargo test --locked --features train --test fuzz_corpus -- --ignored make_seeds
targets="sdf ply obj off stl request_json grpc_request depth_png database"
for t in $targets; do
  # The seeds are replaced; the inputs a fuzzing run added (q<id>, fuzz/update-corpus.sh)
  # stay.
  mkdir -p "fuzz/corpus/$t"
  find "fuzz/corpus/$t" -maxdepth 1 -type f ! -name 'q*' -delete
  cp "$seeds/$t"/* "fuzz/corpus/$t/"
  echo "$t: $(ls "fuzz/corpus/$t" | wc -l) files, $(du -sk "fuzz/corpus/$t" | cut -f1) KiB"
done
