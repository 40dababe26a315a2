#!/usr/bin/env bash
# quad-mj's CI recipe (docs/ci.md): the commands a CI job runs after installing quad-mj and
# restoring its compiled cache. Exit 0 all good; 1 a check failed, a flight was lost or
# diverged, or a metric regressed against the baseline; 2 bad input.
#   OUT=runs/ci BASELINE=examples/ci/baseline bash examples/ci/check.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-runs/ci}
BASELINE=${BASELINE:-examples/ci/baseline}
QUAD_MJ=${QUAD_MJ:-quad-mj}
mkdir -p "$(dirname "$OUT")"
"$QUAD_MJ" warmup examples/ci/sweep.yaml            # compiles only what the restored cache lacks
exec "$QUAD_MJ" sweep examples/ci/sweep.yaml --out "$OUT" --quiet \
  --baseline "$BASELINE" \
  --junit "$OUT.junit.xml" \
  --summary "${GITHUB_STEP_SUMMARY:-$OUT.summary.md}"
