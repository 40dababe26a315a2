#!/usr/bin/env bash
# Set up quad-mj in ./.venv: the package (editable), its test tools and, for the
# browser tests, Debian's chromium when it is missing and we may install it.
#   EXTRAS=ray ./scripts/setup.sh     # also the optional Ray executor (ray,gym: and the Gymnasium envs)
#   WITH_BROWSER=0 ./scripts/setup.sh # skip chromium
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
# elapsed time per phase, on stderr (where CI's minutes go)
t_phase=$SECONDS
phase() { echo "setup: $1: $((SECONDS - t_phase)) s" >&2; t_phase=$SECONDS; }
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
  phase "venv"
fi
extras="test${EXTRAS:+,$EXTRAS}"
# pip runs when the venv was not set up from this pyproject.toml with these extras (a stamp in the venv:
# pip's own check that everything is installed took 15-20 s of every ./scripts/test.sh --fast)
stamp="$(sha256sum pyproject.toml | cut -c1-16) $extras"
if [ "$(cat .venv/.quad-mj-setup 2>/dev/null)" != "$stamp" ] || ! .venv/bin/python -c "import quad_mj" 2>/dev/null; then
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
  phase "pip upgrade"
  .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[$extras]"
  phase "pip install -e .[$extras]"
  echo "$stamp" > .venv/.quad-mj-setup
fi
if [ "${WITH_BROWSER:-1}" = 1 ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing Debian's chromium for the browser tests"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: chromium not found and not root: the browser tests will be skipped" >&2
  fi
fi
phase "chromium check"
