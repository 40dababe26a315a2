#!/usr/bin/env bash
# Set up (scripts/setup.sh, no browser needed), compile the paper's closed loop ahead (quad-mj
# warmup: a minute once per machine, nothing once cached), then fly the paper's scenario in the
# live viewer: open the printed URL. Extra arguments go to `quad-mj view`.
set -euo pipefail
cd "$(dirname "$0")/.."
WITH_BROWSER=0 bash scripts/setup.sh
.venv/bin/quad-mj warmup
exec .venv/bin/quad-mj view "$@"
