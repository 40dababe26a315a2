#!/usr/bin/env bash
# Set up (scripts/setup.sh), then run the full test suite. Extra arguments go to pytest.
# The optional extras the suite tests (the Ray executor, the Gymnasium envs) are installed too,
# unless EXTRAS says otherwise (EXTRAS= for none: their tests are then skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
export EXTRAS=${EXTRAS-ray,gym}
bash scripts/setup.sh
exec .venv/bin/python -m pytest -q "$@"
