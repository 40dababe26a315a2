#!/usr/bin/env bash
# The unit and integration tiers' fast tests against the declared MINIMUM versions of the dependencies, in a separate venv
# (./.venv-min): the package is installed from a wheel built here (not editable) with
# ci/constraints-min.txt, so the lower bounds in pyproject.toml are known to be true.
#   bash ci/min-versions.sh [extra pytest args]
#   MIN_STAGE=setup bash ci/min-versions.sh   # only make the venv (.ci/run: beside scripts/setup.sh's install)
#   MIN_STAGE=test bash ci/min-versions.sh    # only the tests, in the venv made before
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
unset PYTHONDONTWRITEBYTECODE  # (as scripts/test.sh: bytecode cached for the tests' processes)
VENV=${MIN_VENV:-.venv-min}
# elapsed time per phase, on stderr (where CI's minutes go)
t_phase=$SECONDS
phase() { echo "min-versions: $1: $((SECONDS - t_phase)) s" >&2; t_phase=$SECONDS; }
stage=${MIN_STAGE:-all}
if [ "$stage" != test ]; then
  # The venv is made without pip: this Python's pip (22.3 or newer: --python) installs into it and checks it (venv's
  # ensurepip took 15-42 s of a CI run here, for a pip nothing else uses); without a usable pip here, venv's own.
  # --no-compile: the processes that import a module write its bytecode once (pip byte-compiled every file of
  # every package, ray's and pandas' thousands: the install took 136 s with it and 68 s without, here).
  "$PY" -m venv --clear --without-pip "$VENV"
  pip=("$PY" -m pip --python "$VENV/bin/python")
  if ! "${pip[@]}" --version >/dev/null 2>&1; then
    echo "min-versions: $PY's pip cannot install into $VENV: venv's own pip" >&2
    "$PY" -m venv --clear "$VENV"
    pip=("$VENV/bin/python" -m pip)
  fi
  phase "venv"
  # The wheel is built from a copy of the tree: a build writes into its source folder (build/, *.egg-info), and
  # .ci/run runs this beside scripts/setup.sh's editable install of the same tree.
  src=$(mktemp -d)
  trap 'rm -rf "$src"' EXIT
  tar -c --exclude=./.git --exclude='./.venv*' --exclude=./build --exclude='*.egg-info' --exclude=__pycache__ . |
    tar -x -C "$src"
  # setuptools: ray 2.9's workers import pkg_resources (ray/_private/pydantic_compat.py) without declaring it; venv's
  # ensurepip put setuptools 65.5.0 into the venv on this Python (newer ones warn on that import)
  "${pip[@]}" install -q --disable-pip-version-check --no-compile -c ci/constraints-min.txt "$src[ray]" pytest pandas \
    pytest-xdist setuptools==65.5.0
  # ...but ray's: the Ray tests start many processes that import it at once (head, nodes, workers), each compiling
  # the bytecode none had written yet (in two clean-clone runs without it the two-node cluster test took 88-89 s,
  # with pip's compiling 67-71 s). 9 s of CPU, on both cores.
  ray_dir=$("$VENV/bin/python" -c "import importlib.util as u, os; s = u.find_spec('ray'); print(os.path.dirname(s.origin) if s else '')")
  if [ -n "$ray_dir" ]; then "$VENV/bin/python" -m compileall -q -j 0 "$ray_dir" >/dev/null || true; fi
  phase "pip install (the wheel built, the minimum versions)"
  "${pip[@]}" check
  phase "pip check"
  # every pinned package is installed at exactly its pin
  "$VENV/bin/python" - <<'PY'
import re
from importlib.metadata import version
pins = [ln.split("#")[0].strip() for ln in open("ci/constraints-min.txt")]
bad = [f"{n}: {version(n)} != {v}" for n, v in (p.split("==") for p in pins if "==" in p) if version(n) != v]
assert not bad, "not at the minimum: " + ", ".join(bad)
print("minimum versions:", ", ".join(p for p in pins if p))
PY
  # numba 0.59 (the minimum; 0.68 hashes the content instead) knows a cached kernel is fresh by its source file's mtime and size, not
  # its content: the wheel installed afresh in every run has new mtimes, so every
  # kernel outside the generated steps compiled again in every run (84 cache files; a few minutes of the
  # two workers). Each installed source file gets an mtime made from its content: the same code finds its
  # cache, other code has another mtime (and the cache folder's name already changes with any source).
  "$VENV/bin/python" - <<'PY'
import hashlib, os, pathlib, quad_mj
for f in pathlib.Path(quad_mj.__file__).parent.rglob("*.py"):
    t = 10**9 + int(hashlib.sha256(f.read_bytes()).hexdigest()[:7], 16)  # s: 2001 to 2009, by content
    os.utime(f, (t, t))
PY
  phase "pins checked, mtimes set"
fi
[ "$stage" = setup ] && exit 0
# from the root: quad_mj is imported from the installed wheel (the checkout keeps it under src/)
# the unit and integration tiers' fast tests: the pieces and how they fly together, at the lowest
# versions (the system tier, whole processes, installs and the browser, runs at the current ones)
"$VENV/bin/python" -m pytest -q -p no:cacheprovider -n 2 --dist loadfile \
  -m "(unit or integration) and not slow and not browser and not ray_cluster and not cold_cache" "$@"
phase "pytest"
