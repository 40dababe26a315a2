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
# The venv is made without pip and this Python's pip (22.3 or newer: --python) installs the current pip into it:
# venv's own ensurepip byte-compiled an old pip that was then upgraded, two installs (19 + 9 s of a CI run here,
# against 6 s). Without a usable pip here, venv's pip, upgraded.
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv --without-pip .venv
  if ! "$PY" -m pip --python .venv/bin/python install -q --disable-pip-version-check --no-compile pip; then
    echo "setup: $PY's pip cannot install into the venv: venv's own pip, upgraded" >&2
    "$PY" -m venv --upgrade-deps .venv
  fi
  phase "venv and pip"
fi
extras="test${EXTRAS:+,$EXTRAS}"
# pip runs when the venv was not set up from this pyproject.toml with these extras (a stamp in the venv:
# pip's own check that everything is installed took 15-20 s of every ./scripts/test.sh --fast)
stamp="$(sha256sum pyproject.toml | cut -c1-16) $extras"
if [ "$(cat .venv/.quad-mj-setup 2>/dev/null)" != "$stamp" ] || ! .venv/bin/python -c "import quad_mj" 2>/dev/null; then
  # --no-compile, then compileall on every core: pip byte-compiles every file of every package in one process (ray's,
  # pandas', playwright's thousands: half of the install's time, 136 s against 68 s for ci/min-versions.sh's here).
  # The bytecode itself is kept: a machine that sets PYTHONDONTWRITEBYTECODE (these do) would otherwise compile
  # numpy's, MuJoCo's and viser's sources again in every quad-mj process, and the Ray tests' many processes would
  # compile ray's at once (the two-node cluster test: 88-89 s without it, 67-71 s with it).
  .venv/bin/python -m pip install -q --disable-pip-version-check --no-compile -e ".[$extras]"
  phase "pip install -e .[$extras]"
  site=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_path('purelib'))")
  .venv/bin/python -m compileall -q -j 0 "$site" >/dev/null || true
  phase "bytecode"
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
