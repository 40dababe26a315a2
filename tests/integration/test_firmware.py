"""The Crazyflie firmware's controllers (docs/firmware.md): ``quad-mj firmware build``, its refusals, the
bindings' private copies, the per-rotor Crazyflie and the four controllers flying it.

Tests that need the built bindings skip with the reason when there is no firmware tree (``--source``,
``$QUAD_MJ_CF_FIRMWARE`` or ``../shared/vendor/crazyflie-firmware``) or no swig; they share one build per
machine (quad-mj's cache), so only the first run of the suite pays the ~50 s build."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from quad_mj.errors import ConfigError
from quad_mj.firmware import build as fb

ROOT = Path(__file__).resolve().parents[2]


def _tree() -> Path | None:
    try:
        return fb.find_source()
    except fb.FirmwareError:
        return None


TREE = _tree()
needs_tree = pytest.mark.skipif(TREE is None, reason="no Crazyflie firmware tree ($QUAD_MJ_CF_FIRMWARE, "
                                                     "../shared/vendor/crazyflie-firmware)")
_no_swig = pytest.mark.skipif(shutil.which("swig") is None, reason="swig is not installed")


def needs_build(fn):
    """Skip without a tree or swig; slow (the first run of a machine builds, about 50 s)."""
    return pytest.mark.slow(needs_tree(_no_swig(fn)))


def _airframe(name: str):
    from quad_mj.paths import resolve_model
    from quad_mj.vehicle.airframe import airframe_from_model
    from quad_mj.vehicle.mjcf import load_model

    p = resolve_model(name)
    return airframe_from_model(load_model(p), str(p))


def _cli(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *args: str,
         env: dict[str, str] | None = None) -> SimpleNamespace:
    """``quad-mj ARGS`` run from the clone through the CLI's main in this process (``env`` set for the
    call): its exit code and output."""
    from quad_mj.apps.cli import main

    with monkeypatch.context() as m:
        m.chdir(ROOT)
        for k, v in (env or {}).items():
            m.setenv(k, v)
        capsys.readouterr()
        rc = main(list(args))
        out, err = capsys.readouterr()
    return SimpleNamespace(returncode=rc, stdout=out, stderr=err)


# ---------------------------------------------------------------- refusals (no build needed)
def test_a_missing_source_is_one_line_naming_the_fix(tmp_path, capsys, monkeypatch):
    r = _cli(capsys, monkeypatch, "firmware", "build", "--source", str(tmp_path / "nowhere"))
    assert r.returncode == 2 and r.stdout == ""
    (line,) = r.stderr.splitlines()
    assert "--source" in line and "is not a folder" in line and "git clone --recursive" in line


def test_a_folder_that_is_not_a_firmware_tree_is_refused_by_the_env_variable(tmp_path, capsys, monkeypatch):
    r = _cli(capsys, monkeypatch, "firmware", "build", env={fb.ENV_SOURCE: str(tmp_path)})
    assert r.returncode == 2
    (line,) = r.stderr.splitlines()
    assert f"${fb.ENV_SOURCE}" in line and "not a Crazyflie firmware tree" in line and "no Makefile" in line


def test_a_python_without_setuptools_is_refused_naming_the_fix(monkeypatch):
    real = fb.importlib.util.find_spec
    monkeypatch.setattr(fb.shutil, "which", lambda name, *a, **k: f"/usr/bin/{name}")
    monkeypatch.setattr(fb.importlib.util, "find_spec",
                        lambda name, *a: None if name == "setuptools" else real(name, *a))
    with pytest.raises(fb.FirmwareError, match=r"setup.py needs setuptools, which .* cannot import: install it "
                                               r"\(pip install setuptools"):
        fb.check_tools()


def test_no_tree_anywhere_names_both_ways_to_give_one(monkeypatch):
    monkeypatch.delenv(fb.ENV_SOURCE, raising=False)
    monkeypatch.setattr(fb, "VENDORED", [Path("/nonexistent/shared/vendor/crazyflie-firmware")])
    with pytest.raises(fb.FirmwareError, match=r"pass --source DIR or set QUAD_MJ_CF_FIRMWARE"):
        fb.find_source()


@pytest.mark.parametrize("tool, fix", [("swig", "apt-get install swig"), ("make", "apt-get install make"),
                                       ("no-such-cc", "build-essential")])
def test_a_missing_tool_is_refused_naming_the_fix(monkeypatch, tool, fix):
    real = shutil.which
    monkeypatch.setenv("CC", "no-such-cc")
    gone = {tool, "cc"} if tool == "no-such-cc" else {tool}
    # every other tool is there (the check reaches the one missing, also on a machine without swig)
    monkeypatch.setattr(fb.shutil, "which",
                        lambda name, *a, **k: None if name in gone else real(name, *a, **k) or f"/usr/bin/{name}")
    if tool != "no-such-cc":
        monkeypatch.delenv("CC")
    with pytest.raises(fb.FirmwareError, match=fix):
        fb.check_tools()


@needs_tree
def test_a_missing_swig_stops_the_build_and_writes_no_cache_entry(monkeypatch, tmp_path):
    # quad_mj.jit fixes this process's numba cache folder when it is first imported: import it before
    # pointing the cache elsewhere, or every later test in this process compiles into tmp_path
    # (the flights of this file compiled for minutes)
    import quad_mj.jit  # noqa: F401

    monkeypatch.setenv("QUAD_MJ_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(fb.shutil, "which", lambda name, *a, **k: None)
    with pytest.raises(fb.FirmwareError, match="swig not found"):
        fb.build_bindings()
    assert not (tmp_path / "cache" / "firmware").exists() or not any((tmp_path / "cache" / "firmware").iterdir())


def test_the_hash_follows_the_content(tmp_path):
    (tmp_path / "a.c").write_text("int x;")
    h1 = fb.tree_hash(tmp_path)
    (tmp_path / "a.c").write_text("int y;")
    assert fb.tree_hash(tmp_path) != h1


def test_firmware_controllers_refuse_an_airframe_not_laid_out_as_a_crazyflie():
    from quad_mj.api import make_config
    from quad_mj.sim.simulation import Simulation

    with pytest.raises(ConfigError, match=r"cf_pid drives the Crazyflie's four rotors.*cf2_rotors"):
        Simulation(make_config(None, model="x250", controller="cf_pid"))


def test_firmware_controllers_refuse_a_control_rate_other_than_1khz():
    from quad_mj.api import make_config
    from quad_mj.sim.simulation import Simulation

    cfg = make_config(None, model="cf2_rotors", controller="cf_lee", overrides=[("sim.control_hz", 500)])
    with pytest.raises(ConfigError, match=r"sim.control_hz: cf_lee runs at the firmware's 1000 Hz"):
        Simulation(cfg)


def test_a_bad_pwm_map_is_refused_naming_the_key():
    from quad_mj.api import make_config

    with pytest.raises(ConfigError, match=r"controller.params.pwm_to_thrust: needs 3 finite"):
        make_config(None, model="cf2_rotors", controller="cf_pid", overrides=[("controller.params.pwm_to_thrust",
                                                                               [1.0, 2.0])])


def test_the_models_pwm_map_is_read_from_its_custom_numeric():
    from quad_mj.controllers.crazyflie import pwm_map

    assert pwm_map(_airframe("cf2_rotors"), None) == (2.130295e-11, 1.032633e-6, 5.484560e-4)
    with pytest.raises(ConfigError, match="quad_mj/pwm_to_thrust"):
        pwm_map(_airframe("x250"), None)


def test_the_per_rotor_crazyflie_is_a_crazyflie_layout_with_the_published_numbers():
    from quad_mj.controllers.crazyflie import LAYOUT

    af = _airframe("cf2_rotors")
    assert af.nu == 4 and af.style == "rotors" and af.mass == pytest.approx(0.027)
    np.testing.assert_allclose(np.diag(af.inertia), [1.4e-5, 1.4e-5, 2.17e-5])
    assert np.array_equal(np.sign(af.alloc[1:]), LAYOUT)
    np.testing.assert_allclose(np.abs(af.alloc[1:3]), 0.046 / np.sqrt(2), rtol=1e-6)  # ARM_LENGTH, X layout
    np.testing.assert_allclose(np.abs(af.alloc[3]), 0.005964552)
    np.testing.assert_allclose(af.motor_tau, 0.0)  # ideal in the MJCF; plant.motor_tau=0.072 adds the published lag
    np.testing.assert_allclose(af.hi, 2.130295e-11 * 65535**2 + 1.032633e-6 * 65535 + 5.484560e-4, rtol=1e-7)


# ---------------------------------------------------------------- the build (shared cache)
@pytest.fixture(scope="module")
def built() -> fb.BuildResult:
    return fb.build_bindings()


@needs_build
def test_the_second_build_is_a_no_op_and_the_source_is_never_written(built, capsys, monkeypatch):
    assert TREE is not None
    before = fb.tree_hash(TREE)
    r = _cli(capsys, monkeypatch, "firmware", "build")
    assert r.returncode == 0, r.stderr
    assert "already built (nothing to do)" in r.stdout and str(built.path) in r.stdout
    assert fb.tree_hash(TREE) == before == built.key
    assert not (TREE / "build").exists()
    assert any(built.path.glob("_cffirmware*.so")) and (built.path / "cffirmware.py").is_file()


def _pid_first_ticks(cf, n: int) -> list[list[int]]:
    """The issue's check: a setpoint 0.1 m ahead at z = 0.9 m toward 1.0 m, motors per tick."""
    cf.controllerPidInit()
    c, sp, st, se = cf.control_t(), cf.setpoint_t(), cf.state_t(), cf.sensorData_t()
    sp.mode.x = sp.mode.y = sp.mode.z = sp.mode.yaw = cf.modeAbs
    sp.position.x, sp.position.z, st.position.z = 0.1, 1.0, 0.9
    out = []
    for t in range(n):
        cf.controllerPid(c, sp, se, st, t)
        m, p = cf.motors_thrust_uncapped_t(), cf.motors_thrust_pwm_t()
        cf.powerDistribution(c, m)
        cf.powerDistributionCap(m, p)
        out.append([p.motors.m1, p.motors.m2, p.motors.m3, p.motors.m4])
    return out


@needs_build
def test_each_controller_gets_a_library_of_its_own_with_boot_state(built):
    from quad_mj.firmware.bindings import fresh

    a, b = fresh(built.path), fresh(built.path)
    solo = _pid_first_ticks(a, 60)
    assert solo[0] == [37272, 44812, 44812, 37272]  # the firmware's own numbers for this setpoint
    c = fresh(built.path)
    b.controllerPidInit()
    for t in range(60):  # another copy running in between changes nothing
        b.controllerPid(b.control_t(), b.setpoint_t(), b.sensorData_t(), b.state_t(), t)
    assert _pid_first_ticks(c, 60) == solo


# ---------------------------------------------------------------- flights on the per-rotor Crazyflie
FIRMWARE = ("cf_pid", "cf_mellinger", "cf_brescianini", "cf_lee")
# (overrides, duration s, largest RMSE per axis accepted, m), all on the published 72 ms motors the firmware's
# gains were tuned on (cf_mellinger loses the helix on ideal motors: docs/firmware.md): hover, a smooth 1 m step
# over 1 s (before the mass drop), the paper's helix (d1..d6, 30 % mass drop at 7 s) over its 20 s
LAG = [("plant.motor_tau", 0.072)]
SCENARIOS = {"hover": ([*LAG, ("trajectory.kind", "hover")], 6.0, 0.1),
             "step": ([*LAG, ("trajectory.kind", "step"), ("trajectory.step.duration", 1.0)], 6.0, 0.3),
             "helix": (LAG, 20.0, 0.4)}


@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("name", FIRMWARE)
@needs_build
def test_each_firmware_controller_flies_the_per_rotor_crazyflie(built, name, scenario):
    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.api import make_config
    from quad_mj.sim.simulation import Simulation

    over, dur, tol = SCENARIOS[scenario]
    cfg = make_config(None, model="cf2_rotors", controller=name, overrides=[*over, ("sim.duration", dur)])
    sim = Simulation(cfg)
    log = sim.run()
    m = compute_metrics(log)
    assert log["status"] == "completed" and m["verdict"] == "tracked", (log["status"], m["verdict_text"])
    assert max(m["rmse_x"], m["rmse_y"], m["rmse_z"]) < tol, {k: m[k] for k in ("rmse_x", "rmse_y", "rmse_z")}
    pwm = np.asarray(sim.controller.diagnostics()["pwm"])
    assert np.all((0 <= pwm) & (pwm <= 65535)) and np.any(pwm > 0)


@pytest.mark.parametrize("name", ["pid", "se3", "gftsm_rbf", "gftsm"])
@pytest.mark.slow
def test_the_built_in_controllers_fly_the_per_rotor_crazyflie(name):
    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.api import make_config
    from quad_mj.sim.simulation import Simulation

    log = Simulation(make_config(None, model="cf2_rotors", controller=name)).run()
    m = compute_metrics(log)
    assert log["status"] == "completed" and m["verdict"] == "tracked", m["verdict_text"]


@needs_build
def test_compare_takes_the_firmware_controllers(built, tmp_path, capsys, monkeypatch):
    from quad_mj.analysis import figures

    monkeypatch.setattr(figures, "comparison_figures", lambda *a, **kw: [])  # not looked at here (test_compare.py)
    r = _cli(capsys, monkeypatch, "compare", "--model", "cf2_rotors", "--controllers", "cf_mellinger,pid",
             "--set", "sim.duration=3", "--out", str(tmp_path / "cmp"), "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "cf_mellinger" in (tmp_path / "cmp" / "report.md").read_text()


# ---------------------------------------------------------------- the firmware's own tests
@needs_build
def test_the_firmwares_own_python_suite_passes_on_the_built_bindings(built, tmp_path):
    suite = built.path.parent / "test_python"
    if not suite.is_dir():
        pytest.skip(f"the firmware tree has no test_python/ ({built.source})")
    import os

    env = {**os.environ, "PYTHONPATH": str(built.path)}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:quad_mj",
                        str(suite)], capture_output=True, text=True, env=env, cwd=built.path.parent)
    assert r.returncode == 0, r.stdout[-3000:]
    import re

    assert re.search(r"\b\d+ passed", r.stdout) and not re.search(r"\b\d+ (failed|error)", r.stdout), r.stdout[-2000:]



def test_no_firmware_code_is_in_what_the_wheel_packs():
    """GPL-3.0 firmware is built on the user's machine, never shipped: nothing C, SWIG or built from it
    lies under the folders the wheel packs (pyproject's package-dir), and no package-data pattern takes it."""
    text = (ROOT / "pyproject.toml").read_text()
    for pat in ("*.c", "*.h", "*.i", "*.so", "cffirmware"):
        assert f'"{pat}"' not in text
    for top in ("src", "controllers", "apps", "models", "configs"):
        for p in (ROOT / top).rglob("*"):
            assert not (p.suffix in {".c", ".h", ".i", ".so"} or "cffirmware" in p.name), p


# ---------------------------------------------------------------- the compiled path against its oracle
def _same_logs(a: dict, b: dict) -> list[str]:
    """Names of the log fields that differ (arrays bit for bit, the rest by ==)."""
    return [k for k in a if not (np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k])]


@pytest.mark.parametrize("name", FIRMWARE)
@needs_build
def test_the_compiled_path_agrees_bit_for_bit_with_the_bindings(name):
    """The paper scenario through the mass drop (10 s) on the 72 ms motors: the compiled step calling the C
    functions by address against the same firmware through its SWIG bindings, every log field identical."""
    from quad_mj.api import make_config
    from quad_mj.controllers.base import make_controller
    from quad_mj.sim.simulation import Simulation

    cfg = make_config(None, model="cf2_rotors", controller=name, overrides=[*LAG, ("sim.duration", 10.0)])
    compiled = Simulation(cfg)
    assert compiled.compiled
    a = compiled.run()
    c = compiled.controller
    oracle = Simulation(cfg, controller=make_controller(type(c).python, c.airframe, cfg.controller, c.dt))
    assert not oracle.compiled
    b = oracle.run()
    assert a["status"] == "completed" and not _same_logs(a, b), _same_logs(a, b)


@needs_build
def test_batched_firmware_lanes_each_keep_their_own_firmware():
    """Two cf_pid lanes and a cf_brescianini lane (their state in C statics) batched in one model: each lane
    flies exactly its solo run (each has its own copy of the library)."""
    from quad_mj.api import make_config
    from quad_mj.sim.batch import BatchSimulation
    from quad_mj.sim.simulation import Simulation

    cfgs = [make_config(None, model="cf2_rotors", controller=n, overrides=[*LAG, ("sim.duration", 4.0), *o])
            for n, o in (("cf_pid", []), ("cf_pid", [("trajectory.kind", "hover")]), ("cf_brescianini", []))]
    logs = BatchSimulation(cfgs).run()
    for cfg, lb in zip(cfgs, logs):
        solo = Simulation(cfg).run()
        assert not _same_logs(solo, lb), (cfg.controller.name, _same_logs(solo, lb))


@needs_build
def test_without_the_jit_the_kernel_calls_the_same_c_through_ctypes(tmp_path):
    """QUAD_MJ_NO_JIT=1: cf_tick runs as Python and calls the firmware through ctypes; the flight is the
    compiled one (to 1e-9 m: the rest of the loop is then plain Python too)."""
    import os

    from quad_mj.api import make_config
    from quad_mj.sim.simulation import Simulation

    over = [*LAG, ("sim.duration", 0.5)]
    code = ("import sys, numpy as np; from quad_mj.api import make_config; "
            "from quad_mj.sim.simulation import Simulation; "
            f"s = Simulation(make_config(None, model='cf2_rotors', controller='cf_pid', overrides={over!r})); "
            "np.save(sys.argv[1], s.run()['pos'])")
    out = tmp_path / "pos.npy"
    r = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True,
                       env={**os.environ, "QUAD_MJ_NO_JIT": "1"})
    assert r.returncode == 0, r.stderr[-2000:]
    pos = Simulation(make_config(None, model="cf2_rotors", controller="cf_pid", overrides=over)).run()["pos"]
    np.testing.assert_allclose(np.load(out), pos, rtol=0, atol=1e-9)
