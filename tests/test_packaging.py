"""An installed wheel carries everything: the controllers and apps packages, the bundled
airframes and configs (found from the installed location, not from a checkout)."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"pip wheel failed: {r.stderr[-2000:]}")
    (whl,) = out.glob("quad_mj-*.whl")
    return whl


def test_the_wheel_holds_the_packages_models_and_configs(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("quad_mj/simulation.py", "quad_mj/controllers/cascade.py", "quad_mj/apps/cli.py", "quad_mj/gym/env.py",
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
    assert lines[1] == "['cf2', 'hex_x', 'paper_quad', 'x2', 'x250']"
    assert lines[2].startswith(str(site))
    run = subprocess.run([sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", "r",
                          "--set", "sim.duration=0.2"], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "r" / "log.npz").is_file()
