"""An installed wheel carries everything: the controllers and apps packages, the bundled
airframes and configs (found from the installed location, not from a checkout); it builds
without warnings, and its console script runs once installed with its dependencies resolved."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # builds or starts whole processes (README 'Tests': the tiers)

ROOT = Path(__file__).resolve().parents[2]


def _sources(root: Path, dest: Path) -> Path:
    """A copy of the checkout's tracked files (what a clean clone builds from): a build in the
    checkout itself would leave, and later reuse, setuptools' ``build/`` folder there, whose stale
    files (a module since moved) a wheel would carry."""
    try:
        files = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                               capture_output=True, check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: everything but the usual products
        junk = shutil.ignore_patterns(".git", ".venv*", "build", "dist", "__pycache__", "*.egg-info", "runs")
        shutil.copytree(root, dest, ignore=junk, dirs_exist_ok=True)
        return dest
    for rel in filter(None, files):
        src = root / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> tuple[Path, str]:
    """(the wheel, the build's verbose output)."""
    out = tmp_path_factory.mktemp("wheel")
    src = _sources(ROOT, tmp_path_factory.mktemp("src"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}  # else a distutils notice
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-v", "-w", str(out), str(src)],
                       capture_output=True, text=True, env=env)
    if r.returncode != 0:
        pytest.fail(f"pip wheel failed: {r.stderr[-2000:]}")
    (whl,) = out.glob("quad_mj-*.whl")
    return whl, r.stdout + r.stderr


@pytest.fixture(scope="module")
def wheel(build) -> Path:
    return build[0]


def test_the_build_prints_no_warnings(build):
    # pip's own notes about index locations of this machine's configuration are not the build's
    lines = [ln for ln in build[1].splitlines() if re.search(r"(?i)warn", ln)
             and not re.search(r"WARNING: Location '.*' is ignored", ln)]
    assert not lines, "\n".join(lines[:20])


def test_every_data_folder_is_a_listed_package(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for top, pkg in (("models", "quad_mj.models"), ("configs", "quad_mj.configs")):
        for f in (ROOT / top).rglob("*"):
            if f.is_file() and "__pycache__" not in f.parts:
                rel = f.relative_to(ROOT / top).as_posix()
                assert f"{pkg.replace('.', '/')}/{rel}" in names, f"{top}/{rel} is not in the wheel (pyproject.toml)"
    assert "quad_mj/py.typed" in names
    prebuilt = ROOT / "src" / "quad_mj" / "prebuilt"
    for f in prebuilt.iterdir():  # the closed loops a wheel's first run loads instead of compiling
        if f.is_file():
            assert f"quad_mj/prebuilt/{f.name}" in names, f"src/quad_mj/prebuilt/{f.name} is not in the wheel"


def test_the_installed_wheels_console_script_runs_with_its_dependencies_resolved(wheel, tmp_path):
    """A fresh venv sees this environment's packages, except quad-mj itself, through one path
    entry; pip installs the wheel offline, so every dependency it declares must resolve from
    what is installed, and ``quad-mj`` is the wheel's own script."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    deps = tmp_path / "deps"  # links to everything installed here but quad-mj (and its editable hook)
    deps.mkdir()
    for d in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        for entry in Path(d).iterdir():
            low = entry.name.lower()
            if not (low.startswith(("quad_mj", "quad-mj", "__editable__")) or "quad_mj" in low
                    or entry.suffix == ".pth" or (deps / entry.name).exists()):
                (deps / entry.name).symlink_to(entry)
    (site / "_deps_from_the_test_env.pth").write_text(f"{deps}\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-index", "-q", str(wheel)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    script = venv / "bin" / "quad-mj"
    assert script.is_file() and str(py) in script.read_text().splitlines()[0]
    run = subprocess.run([str(script), "run", "--quiet", "--out", "r", "--set", "sim.duration=0.2"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "status: tracked: " in run.stdout and (tmp_path / "r" / "log.npz").is_file()
    code = ("import quad_mj, quad_mj.api, quad_mj.jit as j; "
            "print(quad_mj.api.__file__, quad_mj.__version__, j.cache_dir())")
    who = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True).stdout.split()
    assert who[0].startswith(str(site))  # the wheel's copy
    from importlib.metadata import version

    from quad_mj import jit

    assert who[1] == version("quad-mj")
    # the same code installed from a wheel compiles into, and loads from, the checkout's cache folder
    # (its controllers live in quad_mj/controllers/ there, in controllers/ here): the run above was warm
    assert who[2] == jit.cache_dir()
    bad = subprocess.run([str(script), "run", "--set", "sim.nope=1"], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.startswith("quad-mj: error: --set: sim.nope: unknown key")


def test_the_wheel_holds_the_packages_models_and_configs(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("quad_mj/sim/simulation.py", "quad_mj/controllers/cascade.py", "quad_mj/apps/cli.py",
              "quad_mj/apps/viewer/app.py", "quad_mj/gym/env.py",
              "quad_mj/models/paper_quad/scene.xml", "quad_mj/models/paper_quad/quad.xml",
              "quad_mj/models/hex_x/scene.xml", "quad_mj/configs/paper.yaml",
              "quad_mj/configs/sweeps/monte_carlo.yaml"):
        assert f in names, f
    assert not any(n.startswith(("controllers/", "apps/", "models/")) for n in names)  # nothing generic


def test_an_installed_wheel_finds_its_bundled_files_and_runs(wheel, tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                   check=True, capture_output=True)
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import quad_mj, quad_mj.paths as p; print(quad_mj.__file__); print(sorted(p.bundled_models())); "
            "print(p.resolve_config('paper'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env, check=True)
    lines = r.stdout.splitlines()
    assert lines[0].startswith(str(site)), lines[0]  # the wheel's copy, not the checkout
    assert lines[1] == "['cf2', 'cf2_rotors', 'hex_x', 'paper_quad', 'x2', 'x250']"
    assert lines[2].startswith(str(site))  # (a run from an installed wheel: the console-script test below)


def _release(v: str) -> tuple[int, ...]:
    parts = [int(p) for p in v.split(".")]
    return tuple(parts + [0] * (4 - len(parts)))


def test_the_minimum_versions_ci_installs_are_the_declared_lower_bounds():
    tomllib = pytest.importorskip("tomllib")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {}
    for dep in [*meta["dependencies"], *meta["optional-dependencies"]["test"], *meta["optional-dependencies"]["ray"]]:
        name, _, low = dep.partition(">=")
        declared[name.strip().lower()] = low.strip()
    pins = {}
    for line in (ROOT / "ci" / "constraints-min.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, v = line.partition("==")
            pins[name.strip().lower()] = v.strip()
    for name in meta["dependencies"]:  # every runtime dependency is pinned at its bound
        n = name.partition(">=")[0].strip().lower()
        assert n in pins, f"{n} is not in ci/constraints-min.txt"
    for n, v in pins.items():
        assert n in declared, f"ci/constraints-min.txt pins {n}, which pyproject.toml does not declare"
        assert _release(v) == _release(declared[n]), f"{n}: pinned {v}, declared >= {declared[n]}"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "ci/min-versions.sh" in ci and "scripts/test.sh" in ci
