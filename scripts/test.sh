#!/usr/bin/env bash
# Set up (scripts/setup.sh), then run the test suite on both cores (pytest-xdist, one file per
# worker at a time). Extra arguments go to pytest.
#   ./scripts/test.sh            everything CI runs (README "Tests")
#   ./scripts/test.sh --fast     the edit-test tier: everything but the slow, browser, Ray, Ray-cluster and
#                                cold-cache tests
#   ./scripts/test.sh tests/unit one tier by folder (unit, integration, system; or -m unit)
# The optional extras the suite tests (the Ray executor, the Gymnasium envs) are installed too,
# unless EXTRAS says otherwise (EXTRAS= for none: their tests are then skipped).
# QUAD_MJ_TEST_WORKERS=1 runs in one process (pytest's own output, in order).
set -euo pipefail
cd "$(dirname "$0")/.."
export EXTRAS=${EXTRAS-ray,gym}
tier=()
if [ "${1:-}" = "--fast" ]; then
  shift
  tier=(-m "not slow and not browser and not ray and not ray_cluster and not cold_cache")
fi
bash scripts/setup.sh
# bytecode is cached for this run's processes (a machine that sets PYTHONDONTWRITEBYTECODE makes every
# test worker re-rewrite every test module's asserts, and every quad-mj process the tests start
# recompile quad-mj's sources: seconds per worker, about half a second per process)
unset PYTHONDONTWRITEBYTECODE
workers=${QUAD_MJ_TEST_WORKERS:-2}
par=()
# --no-loadscope-reorder: the modules in the order tests/conftest.py sorts them (longest first), not
# xdist's default of the modules with the most tests first (which put the one-test Ray cluster last)
if [ "$workers" != 1 ]; then par=(-n "$workers" --dist loadfile --no-loadscope-reorder); fi
exec .venv/bin/python -m pytest -q "${par[@]}" "${tier[@]}" "$@"
