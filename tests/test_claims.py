"""The paper's claims (Ma, Han, Ding 2023, Section 3) on its scenario as quad-mj runs it
by default (configs/paper.yaml: 20 s helix, disturbances d1..d6, 30 % mass drop at 7 s):
GFTSM-RBF tracks accurately, recovers quickly from the mass drop, removes the
baseline's steady-state error and chatters far less than conventional GFTSM.

Each controller runs once per session (module-scoped fixture); every assertion
message carries the measured numbers."""

from __future__ import annotations

import math

import pytest

from quad_mj.config import load_config
from quad_mj.metrics import compute_metrics, format_summary
from quad_mj.simulation import Simulation

pytestmark = pytest.mark.slow

MASS_DROP_T = 7.0


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[dict, dict]]:
    """name -> (log, metrics) of the full paper scenario, for both controllers."""
    out = {}
    for name in ("gftsm_rbf", "gftsm"):
        log = Simulation(load_config(overrides=[f"controller.name={name}"])).run()
        out[name] = (log, compute_metrics(log, mass_drop_time=MASS_DROP_T, warmup=2.0))
    return out


@pytest.fixture(scope="module")
def rbf(runs):
    return runs["gftsm_rbf"][1]


@pytest.fixture(scope="module")
def base(runs):
    return runs["gftsm"][1]


def _table(runs) -> str:
    keys = ["rmse_x", "rmse_y", "rmse_z", "z_recovery_time", "z_peak_after_drop", "steady_err_z",
            "chattering_index", "saturation_fraction"]
    return "\n" + format_summary({k: v[1] for k, v in runs.items()}, keys)


def test_the_scenario_is_the_papers(runs):
    for name, (log, m) in runs.items():
        assert log["controller"] == name
        assert log["t"][-1] == pytest.approx(20.0 - 0.001)
        assert m["samples"] == 20000
        assert log["mass"][0] == pytest.approx(0.468) and log["mass"][-1] == pytest.approx(0.7 * 0.468)


def test_neither_controller_diverges(runs):
    for name, (log, m) in runs.items():
        assert log["status"] == "completed", f"{name}: {log['status']}"
        assert m["diverged"] is False


def test_gftsm_rbf_tracks_the_helix_within_5_cm(rbf, runs):
    """After the first 2 s, the RMS error of every axis is below 0.05 m (mass drop included)."""
    for a in "xyz":
        v = rbf[f"rmse_{a}"]
        assert v is not None and v < 0.05, f"GFTSM-RBF rmse_{a} = {v!r} m{_table(runs)}"


def test_gftsm_rbf_recovers_from_the_mass_drop_within_2_s(rbf, base, runs):
    t = rbf["z_recovery_time"]
    assert t is not None and t <= 2.0, f"GFTSM-RBF z_recovery_time = {t!r} s{_table(runs)}"
    # faster than the baseline (None: the baseline never re-enters the 2 cm band)
    tb = base["z_recovery_time"]
    assert tb is None or tb > t, f"GFTSM {tb!r} s vs GFTSM-RBF {t:.3f} s"
    assert rbf["z_peak_after_drop"] < base["z_peak_after_drop"], _table(runs)


def test_gftsm_keeps_a_steady_state_error_the_rbf_removes(rbf, base, runs):
    """The nominal-model baseline cannot account for the lost mass; the network learns it."""
    e_rbf, e_base = rbf["steady_err_z"], base["steady_err_z"]
    assert e_base >= 3 * e_rbf, (
        f"steady_err_z: GFTSM {e_base:.4g} m, GFTSM-RBF {e_rbf:.4g} m (ratio {e_base / e_rbf:.3g}){_table(runs)}")


def test_gftsm_rbf_chatters_at_most_half_as_much(rbf, base, runs):
    c_rbf, c_base = rbf["chattering_index"], base["chattering_index"]
    assert c_rbf <= 0.5 * c_base, (
        f"chattering_index: GFTSM-RBF {c_rbf:.4g} N/s, GFTSM {c_base:.4g} N/s "
        f"(ratio {c_rbf / c_base:.3g}){_table(runs)}")


def test_saturation_fractions_are_reported(runs):
    for name, (_, m) in runs.items():
        f = m["saturation_fraction"]
        assert f is not None and math.isfinite(f) and 0.0 <= f <= 1.0, f"{name}: saturation_fraction {f!r}"
