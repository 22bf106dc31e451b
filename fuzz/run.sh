#!/usr/bin/env bash
# Fuzzes one target for SECONDS with AFL++ (cargo-afl): fuzz/run.sh TARGET [SECONDS].
# Inputs from fuzz/corpus/TARGET, findings under fuzz/out/TARGET/default/{crashes,hangs};
# a hang is an input that runs longer than 1 s (-t 1000). Prints the run's statistics.
# Build first: (cd fuzz && cargo afl build --release). Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
t="$1"
secs="${2:-600}"
out="fuzz/out/$t"
rm -rf "$out"
mkdir -p fuzz/out
AFL_SKIP_CPUFREQ=1 AFL_NO_UI=1 AFL_NO_AFFINITY=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 \
  nice -n 15 cargo afl fuzz -i "fuzz/corpus/$t" -o "$out" -t 1000 -V "$secs" \
  "fuzz/target/release/$t" >"$out.log" 2>&1 || true
s="$out/default/fuzzer_stats"
if [ ! -f "$s" ]; then
  echo "$t: afl-fuzz wrote no statistics; the end of its log ($out.log):" >&2
  tail -n 20 "$out.log" >&2
  exit 1
fi
get() { awk -F' *: *' -v k="$1" '$1 == k { print $2 }' "$s"; }
echo "$t: run_time $(get run_time) s, execs $(get execs_done), execs/s $(get execs_per_sec)," \
  "corpus $(get corpus_count), edges $(get edges_found), crashes $(get saved_crashes)," \
  "hangs $(get saved_hangs)"
