#!/usr/bin/env bash
# Set up quad-mj in ./.venv: the package (editable), its test tools and, for the
# browser tests, Debian's chromium when it is missing and we may install it.
#   EXTRAS=ray ./scripts/setup.sh     # also the optional Ray executor (ray,gym: and the Gymnasium envs)
#   WITH_BROWSER=0 ./scripts/setup.sh # skip chromium
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
extras="test${EXTRAS:+,$EXTRAS}"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[$extras]"
if [ "${WITH_BROWSER:-1}" = 1 ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing Debian's chromium for the browser tests"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: chromium not found and not root: the browser tests will be skipped" >&2
  fi
fi
