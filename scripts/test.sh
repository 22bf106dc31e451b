#!/usr/bin/env bash
# The whole test suite (what CI runs, and the README's test command):
#   1. cargo test --locked --features train   (unit, integration, server tests)
#   2. the Python grpcio client against the real server (tests/python/run.sh)
#   3. the browser test of the viewer in headless Chromium (tests/browser/run.sh)
#   4. the Dockerfile lint and the Kubernetes manifest validation (scripts/lint_deploy.sh)
# Steps 2–4 install what they need (PyPI, npm, Debian's chromium) on first use.
# SKIP_BROWSER=1 / SKIP_PYTHON=1 / SKIP_LINT=1 skip a step (say so when you do).
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"
case "$target" in /*) ;; *) target="$PWD/$target" ;; esac

echo "== cargo test"
cargo test --locked --features train

# The server binary the tests below talk to: the debug build that cargo test made for
# the integration tests (same features, so nothing is rebuilt).
export SHAPECOMPLETE_BIN="$target/debug/shapecomplete"
# One small shape database for the end-to-end tests (deterministic, ~1 min).
db="$target/e2e-database"
if [[ ! -f "$db/database.json" ]]; then
  "$SHAPECOMPLETE_BIN" build-db --out "$db" --per-class 8 --models models
fi
export SHAPECOMPLETE_DATABASE="$db" SHAPECOMPLETE_MODELS="$PWD/models"

if [[ "${SKIP_PYTHON:-0}" != 1 ]]; then
  echo "== python grpcio client"
  tests/python/run.sh
fi
if [[ "${SKIP_BROWSER:-0}" != 1 ]]; then
  echo "== browser test"
  tests/browser/run.sh
fi
if [[ "${SKIP_LINT:-0}" != 1 ]]; then
  echo "== Dockerfile lint + manifest validation"
  scripts/lint_deploy.sh
fi
echo "== all tests passed"
