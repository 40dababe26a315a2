"""quad_mj.testing and the pytest plugin, as a user's own tests use them: a fixture flies a config
once per session, an assertion that fails says which bound by how much, and the plugin is found
through its entry point with nothing heavy imported."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from quad_mj.testing import TrackingError, assert_beats, assert_checks, assert_tracked

pytest_plugins = ["pytester"]


@pytest.fixture(autouse=True)
def _shared_cache(monkeypatch):
    """pytester points HOME at the test's folder: keep quad-mj's compiled cache where it is."""
    from pathlib import Path

    from quad_mj.jit import cache_dir

    monkeypatch.setenv("QUAD_MJ_CACHE_DIR", str(Path(cache_dir()).parent))

SHORT = {"sim.duration": 3.0, "events.mass_drop.time": 1.5}


@pytest.fixture(scope="module")
def short_run():
    import quad_mj

    return quad_mj.run("paper", overrides=SHORT)


def test_assert_tracked_passes_on_a_tracking_flight_and_says_by_how_much_when_not(short_run):
    assert_tracked(short_run, rmse=0.05)
    with pytest.raises(TrackingError) as e:
        assert_tracked(short_run, rmse=(0.05, 0.05, 1e-6), checks=["rmse_x < 1e-9 m"])
    msg = str(e.value)
    assert msg.startswith("rmse_z ") and " cm >= 0.0001 cm after 2 s; " in msg
    assert "rmse_x < 1e-9 m: rmse_x " in msg and "verdict: " in msg


def test_assert_checks_on_a_run_and_on_rows(short_run):
    assert_checks(short_run, ["rmse_z < 5 cm"])
    rows = [{"run_id": "a", "controller.name": "x", "rmse_z": 0.01}, {"run_id": "b", "controller.name": "x",
                                                                      "rmse_z": 0.03}]
    assert_checks(rows, ["max rmse_z < 5 cm"])
    with pytest.raises(TrackingError, match=r"max rmse_z < 2 cm: max rmse_z 3 cm >= 2 cm"):
        assert_checks(rows, ["max rmse_z < 2 cm"])


def test_assert_beats_says_by_how_much():
    rows = [{"controller.name": c, "rmse_z": v} for c, v in
            [("rbf", 0.0087), ("rbf", 0.0090), ("plain", 0.0535), ("plain", 0.0540)]]
    assert_beats(rows, "rbf", "plain", "rmse_z", by=0.5)
    with pytest.raises(TrackingError, match=r"plain does not beat rbf on rmse_z: median 0\.05375 m vs 0\.00885 m "
                                            r"\(6\.07x, needs <= 1x\)"):
        assert_beats(rows, "plain", "rbf", "rmse_z")
    with pytest.raises(ValueError, match="no rows with controller.name = pid"):
        assert_beats(rows, "pid", "rbf", "rmse_z")


def test_the_plugin_is_registered_and_imports_nothing_heavy():
    code = textwrap.dedent("""
        import sys
        from importlib.metadata import entry_points
        (ep,) = [e for e in entry_points(group="pytest11") if e.name == "quad_mj"]
        ep.load()
        heavy = [m for m in ("numpy", "mujoco", "numba") if m in sys.modules]
        print(ep.value, heavy)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "quad_mj.pytest_plugin []"


def test_a_users_test_file_flies_once_and_fails_readably(pytester):
    pytester.makepyfile(test_mine=textwrap.dedent(f"""
        from quad_mj.testing import assert_tracked

        OV = {SHORT!r}

        def test_tracks(quad_mj_fly):
            assert_tracked(quad_mj_fly("paper", overrides=OV), rmse=0.05)

        def test_same_flight_is_cached(quad_mj_fly):
            assert quad_mj_fly("paper", overrides=OV) is quad_mj_fly("paper", overrides=dict(OV))

        def test_too_tight(quad_mj_fly):
            assert_tracked(quad_mj_fly("paper", overrides=OV), rmse=1e-6)
    """))
    r = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    r.assert_outcomes(passed=2, failed=1)
    r.stdout.re_match_lines([r".*TrackingError: rmse_x .* >= 0\.0001 cm.*"])


@pytest.mark.slow
def test_the_example_of_docs_ci_runs_and_passes(pytester):
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    (code,) = re.findall(r"```python\n(.*?)```", (root / "docs" / "ci.md").read_text(), re.S)
    pytester.makepyfile(test_docs_ci=code.replace('"examples/ci/sweep.yaml"',
                                                  repr(str(root / "examples" / "ci" / "sweep.yaml"))))
    r = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    r.assert_outcomes(passed=2)
