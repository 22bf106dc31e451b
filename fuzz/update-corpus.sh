#!/usr/bin/env bash
# Adds a finished run's findings to a target's committed corpus: fuzz/update-corpus.sh
# TARGET [MAX_BYTES]. Minimises fuzz/out/TARGET/default/queue with afl-cmin (the inputs
# that reach distinct edges), drops inputs over MAX_BYTES (default 16384) and the
# queue's copies of the seeds, and writes the rest as fuzz/corpus/TARGET/q<id>
# (docs/reliability.md, "Fuzzing"). Run from the repository root after fuzz/run.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
t="$1"
max="${2:-16384}"
queue="fuzz/out/$t/default/queue"
[ -d "$queue" ] || { echo "no queue at $queue: run fuzz/run.sh $t first" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
AFL_SKIP_CPUFREQ=1 cargo afl cmin -i "$queue" -o "$tmp/min" -t 5000 -- "fuzz/target/release/$t" >"$tmp/cmin.log" 2>&1 \
  || { tail -n 20 "$tmp/cmin.log" >&2; exit 1; }
added=0
for f in "$tmp/min"/id:*; do
  case "$f" in *orig:*) continue ;; esac
  [ "$(stat -c %s "$f")" -le "$max" ] || continue
  id=$(basename "$f" | sed 's/^id:\([0-9]*\).*/\1/')
  cp "$f" "fuzz/corpus/$t/q$id"
  added=$((added + 1))
done
echo "$t: $added inputs added; fuzz/corpus/$t has $(ls "fuzz/corpus/$t" | wc -l) files"
