"""Verdicts: every run is tracked, lost (how, from when) or diverged, judged from its log.

The unit tests judge made-up logs (no flight); the flight tests fly the cases a hostile round
found reported as "completed" (short runs, 1-5 s) and check the verdict, the status line and
the exit codes of run, compare, sweep and inspect.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
import yaml

import quad_mj
from quad_mj.analysis.verdict import VerdictCfg, judge_log
from quad_mj.apps.cli import main
from quad_mj.config import load_config
from quad_mj.errors import ConfigError, QuadMjWarning

RANGE = np.array([[0.0, 2.5]] * 4)


def _log(t: np.ndarray, err: np.ndarray, sat: np.ndarray | None = None, status: str = "completed") -> dict:
    """A log whose x error is ``err`` (m) at times ``t`` (s); rotor 1 at its upper limit where ``sat``."""
    n = len(t)
    pos = np.zeros((n, 3))
    pos[:, 0] = err
    thrust = np.full((n, 4), 1.2)
    if sat is not None:
        thrust[sat, 0] = 2.5
    return {"t": t, "pos": pos, "pos_ref": np.zeros((n, 3)), "thrust": thrust, "ctrl_range": RANGE,
            "status": status}


T = np.arange(0.0, 5.0, 0.001)


# ------------------------------------------------------------------ judging a log
def test_a_small_error_is_tracked_and_says_its_largest_error():
    v = judge_log(_log(T, 0.03 * np.sin(T)))
    assert v.level == "tracked" and v.ok and v.since is None
    assert v.text == "tracked: |e| <= 0.5 m (max 3 cm); 0 % saturated"


def test_an_error_held_for_the_hold_time_is_lost_from_when_it_began():
    err = np.where((T >= 2.0) & (T < 3.5), 0.8, 0.01)
    v = judge_log(_log(T, err))
    assert v.level == "lost" and not v.ok and v.since == pytest.approx(2.0)
    assert v.text == "lost at t = 2.00 s: |e| > 0.5 m for 1 s; max |e| 80 cm; 0 % saturated from then"


def test_an_excursion_shorter_than_the_hold_time_is_tracked():
    err = np.where((T >= 2.0) & (T < 2.9), 0.8, 0.01)
    assert judge_log(_log(T, err)).level == "tracked"
    assert judge_log(_log(T, err), VerdictCfg(hold=0.5)).since == pytest.approx(2.0)
    assert judge_log(_log(T, err), VerdictCfg(hold=0.0)).level == "lost"


def test_start_after_leaves_the_start_unjudged():
    err = np.where(T < 2.0, 40.0 * (1 - T / 2.0), 0.01)  # a far start, on the track from t = 2 s
    assert judge_log(_log(T, err)).since == 0.0
    assert judge_log(_log(T, err), VerdictCfg(start_after=2.0)).level == "tracked"


def test_a_run_saturated_all_the_time_is_lost_even_on_its_track():
    v = judge_log(_log(T, np.full_like(T, 0.01), sat=np.ones_like(T, dtype=bool)))
    assert v.level == "lost" and v.since == 0.0
    assert v.text.startswith("lost at t = 0.00 s: actuators at a limit 100 % of 1 s (> 90 %); ")
    assert v.text.endswith("; 100 % saturated from then")
    assert judge_log(_log(T, np.full_like(T, 0.01), sat=np.ones_like(T, dtype=bool)),
                     VerdictCfg(max_saturation=1.0)).level == "tracked"


def test_saturation_below_the_bound_in_every_window_is_tracked():
    sat = (np.arange(T.size) % 10) < 8  # 80 % of every window
    assert judge_log(_log(T, np.zeros_like(T), sat=sat)).level == "tracked"
    sat[3000:4100] = True  # one second and a bit at 100 %
    v = judge_log(_log(T, np.zeros_like(T), sat=sat))
    assert v.level == "lost" and 2.0 < v.since <= 3.0


def _every_window(t: np.ndarray, sat: np.ndarray, hold: float, bound: float) -> tuple[int, float] | None:
    """The definition of the first saturated window, every window searched (what _first_saturated does
    over the windows that hold a saturated sample only)."""
    t_end = t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0)
    c = np.concatenate([[0], np.cumsum(sat, dtype=np.int64)])
    j = np.searchsorted(t, t + hold - 1e-9, "left")
    for k in range(len(t)):
        if t[k] + hold <= t_end + 1e-9:
            frac = (c[j[k]] - c[k]) / max(j[k] - k, 1)
            if frac > bound:
                return k, float(frac)
    return None


def test_the_first_saturated_window_is_the_one_a_scan_of_every_window_finds():
    """Random logs (regular and irregular times, repeated times, sparse to dense saturation, holds
    from below a sample to beyond the log): the same window and share as a scan of every window."""
    from quad_mj.analysis.verdict import _first_saturated

    rng = np.random.default_rng(7)
    for case in range(400):
        n = int(rng.integers(2, 400))
        dt = rng.uniform(0.0005, 0.02, n) if case % 2 else np.full(n, 0.001)
        if case % 7 == 0:
            dt[rng.random(n) < 0.2] = 0.0  # repeated times
        t = np.cumsum(dt) - dt[0]
        density = rng.choice([0.002, 0.05, 0.5, 0.95])
        sat = rng.random(n) < density
        if case % 5 == 0:  # a saturated stretch
            a = int(rng.integers(0, n))
            sat[a : a + int(rng.integers(1, n))] = True
        hold = float(rng.choice([1e-10, 0.0005, 0.01, 0.1, 0.5, 5.0]))
        bound = float(rng.choice([0.1, 0.5, 0.9, 0.99]))
        assert _first_saturated(t, sat, hold, bound) == _every_window(t, sat, hold, bound), (case, n, hold, bound)
    # saturated stretches about as long as the bound's share of a window (the windows' least sample
    # count decides, from the largest spacing, that none can exceed the bound without a search)
    for case in range(300):
        n = int(rng.integers(300, 1500))
        dt = np.full(n, 0.001) if case % 3 else rng.uniform(0.0008, 0.0012, n)
        t = np.cumsum(dt) - dt[0]
        hold, bound = float(rng.choice([0.05, 0.1, 0.2])), float(rng.choice([0.3, 0.5, 0.9]))
        per = hold / 0.001
        sat = np.zeros(n, dtype=bool)
        a = int(rng.integers(0, n // 2))
        sat[a : a + int(round(bound * per)) + int(rng.integers(-4, 5))] = True
        if case % 4 == 0:
            sat[rng.random(n) < 0.01] = True
        assert _first_saturated(t, sat, hold, bound) == _every_window(t, sat, hold, bound), ("stretch", case)


def test_both_causes_at_once_are_both_named():
    v = judge_log(_log(T, np.full_like(T, 2.0), sat=np.ones_like(T, dtype=bool)))
    assert "|e| > 0.5 m for 1 s and actuators at a limit 100 %" in v.text


def test_a_non_finite_error_counts_as_off_the_track():
    err = np.where(T >= 1.0, np.nan, 0.0)
    v = judge_log(_log(T, err))
    assert v.level == "lost" and v.since == pytest.approx(1.0) and "|e| not finite" in v.text


def test_a_diverged_status_is_diverged_at_its_time():
    st = "diverged at t=3.2890 s: position (50, 0.26, 0.33) m is 50 m from the reference (...)"
    v = judge_log(_log(T[:3289], np.zeros(3289), status=st))
    assert (v.level, v.since, v.text) == ("diverged", 3.289, st)


# ------------------------------------------------------------------ the config section
@pytest.mark.parametrize("item, key, words", [
    ("verdict.max_error=0", "verdict.max_error", "must be > 0 m"),
    ("verdict.hold=-1", "verdict.hold", "must be >= 0 s"),
    ("verdict.max_saturation=1.5", "verdict.max_saturation", "must be a fraction in (0, 1]"),
    ("verdict.start_after=-2", "verdict.start_after", "must be >= 0 s"),
    ("verdict.diverge_error=0.1", "verdict.diverge_error", "must exceed verdict.max_error (0.5 m)"),
    ("verdict.max_error=.inf", "verdict.max_error", "must be finite"),
    ("verdict.hold=soon", "verdict.hold", "expected a number"),
    ("verdict.max_eror=1", "verdict.max_eror", "unknown key (did you mean 'verdict.max_error'?)"),
    ("sim.floor_lift=up", "sim.floor_lift", "true/false"),
    ("sim.floor_clearance=-1", "sim.floor_clearance", "must be in [0, 100] m"),
    ("sim.initial_position=[0, 0, 60]", "sim.initial_position", "beyond verdict.diverge_error = 50 m"),
    ("trajectory.offset=[0, 1]", "trajectory.offset", "expected 3 values"),
])
def test_bad_verdict_settings_are_one_line_errors_naming_the_key(item, key, words):
    with pytest.raises(ConfigError) as ei:
        load_config(overrides=[item])
    msg = str(ei.value)
    assert msg.startswith(f"--set: {key}") and words in msg and "\n" not in msg


def test_the_paper_config_states_the_defaults():
    assert load_config().verdict == VerdictCfg()
    assert load_config().sim.box == ([-math.inf] * 3, [math.inf] * 3)


# ------------------------------------------------------------------ flights
FOUR = ("gftsm_rbf", "gftsm", "pid", "se3")


@pytest.mark.parametrize("name", FOUR)
def test_every_built_in_controller_tracks_the_paper_scenario_through_the_drop(name):
    res = quad_mj.run(controller=name, overrides={"sim.duration": 9.0})
    assert res.completed and res.verdict == "tracked" and res.ok, res.verdict_text
    assert res.metrics["verdict"] == "tracked" and res.metrics["lost_at"] is None


WIND30 = {"wind.speed": 30.0, "drag.body": True, "drag.rotor": True}

#: the flights a hostile round found reported as "completed" (or diverged against the origin's box)
HOSTILE = {
    "rotors at half force": ({"model.thrust_scale": 0.5, "sim.duration": 3.0}, "lost", "|e| > 0.5 m for 1 s"),
    "30 m/s wind": ({**WIND30, "sim.duration": 5.0}, "diverged", "m from the reference"),
    "100x disturbances": ({"disturbance.scale": 100.0, "sim.duration": 3.0}, "lost", "actuators at a limit"),
    # the printed gains on 50 ms motors (the actuator rule off; with it on they track: tests/unit/test_lag_rule.py)
    "50 ms motors": ({"plant.motor_tau": 0.05, "controller.actuators.rule": False, "sim.duration": 3.0}, "lost",
                     "actuators at a limit"),
    "a start 40 m away": ({"sim.initial_position": [40.0, 0.0, 0.0], "sim.duration": 2.0}, "lost",
                          "lost at t = 0.00 s: |e| > 0.5 m for 1 s"),
    "thrust-to-weight 1.02, saturated": ({"model.thrust_scale": 0.47, "controller.limits.max_thrust_frac": 1.0,
                                          "sim.duration": 2.0}, "lost", "actuators at a limit"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_flights_that_used_to_complete_get_the_verdict_a_user_would_give(case):
    ov, level, words = HOSTILE[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", QuadMjWarning)
        res = quad_mj.run(overrides={**ov, "model.force": True})
    assert res.verdict == level and not res.ok, res.verdict_text
    assert words in res.verdict_text and res.metrics["verdict_text"] == res.verdict_text


def test_a_far_reference_is_no_divergence_without_a_world_box():
    # the paper's helix leaves +-50 m at t = 500 s: started 120 m up, the same flight tracks
    res = quad_mj.run(overrides={"sim.duration": 1.0, "trajectory.helix.center": [0.0, 1.0, 120.0],
                                 "sim.initial_position": [0.0, 0.0, 120.0]})
    assert res.completed and res.verdict == "tracked", res.verdict_text
    box = quad_mj.run(overrides={"sim.duration": 1.0, "trajectory.helix.center": [0.0, 1.0, 120.0],
                                 "sim.initial_position": [0.0, 0.0, 120.0], "sim.box_min": [-50, -50, 100],
                                 "sim.box_max": [50, 50, 120.05]})  # a world box still stops a run that leaves it
    assert box.verdict == "diverged" and "left the box" in box.status


def test_run_exits_1_on_a_lost_flight_with_the_verdict_as_its_status_line(tmp_path, capsys):
    args = ["run", "--quiet", "--set", "sim.duration=2", "--set", "sim.initial_position=[5, 0, 0]"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("status: "))
    assert line.startswith("status: lost at t = 0.00 s: |e| > 0.5 m for 1 s; max |e| 5 m")
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert (m["status"], m["verdict"], m["lost_at"]) == ("completed", "lost", 0.0)
    assert main([*args, "--out", str(tmp_path / "b"), "--allow-lost"]) == 0
    assert main(["run", "--quiet", "--set", "sim.duration=1", "--out", str(tmp_path / "c")]) == 0
    assert "status: tracked: |e| <= 0.5 m (max " in capsys.readouterr().out


@pytest.mark.slow
def test_compare_in_strong_wind_exits_1_and_its_report_gives_each_verdict(tmp_path, capsys, monkeypatch):
    from quad_mj.analysis import figures

    monkeypatch.setattr(figures, "comparison_figures", lambda *a, **kw: [])  # not looked at here (test_compare.py)
    sets = [x for k, v in {**WIND30, "sim.duration": 4.0}.items() for x in ("--set", f"{k}={v}")]
    out = tmp_path / "c"
    assert main(["compare", "--quiet", "--out", str(out), *sets]) == 1
    report = (out / "report.md").read_text()
    assert "- gftsm_rbf: diverged at t=" in report and "- gftsm: diverged at t=" in report
    assert "completed" not in report.split("| metric")[0]
    text = capsys.readouterr().out
    assert "status: gftsm_rbf  diverged at t=" in text
    assert main(["compare", "--quiet", "--allow-lost", "--out", str(tmp_path / "d"), *sets]) == 0


def test_sweep_exits_1_when_a_run_diverged_and_0_with_allow_lost(tmp_path, capsys):
    spec = {"base": "paper", "set": {"sim.duration": 1.0},
            "cases": {"tracks": {}, "box": {"sim.box_max": [0.01, 50.0, 50.0]},  # leaves a 1 cm world box
                      "far": {"sim.initial_position": [5.0, 0.0, 0.0]}}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1", "--quiet"]) == 1
    text = capsys.readouterr().out
    assert "3 runs in" in text and ": 1 tracked, 1 lost, 1 diverged, 0 errors" in text
    assert "exit 1: 2 flights lost or diverged" in text
    rows = {r["case"]: r for r in quad_mj.studies.sweeps.read_results(tmp_path / "o")}
    assert {c: (r["status"], r["verdict"]) for c, r in rows.items()} == {
        "tracks": ("completed", "tracked"), "box": ("diverged", "diverged"), "far": ("completed", "lost")}
    assert rows["far"]["message"] == rows["far"]["verdict_text"] and rows["far"]["lost_at"] == 0.0
    assert rows["tracks"]["message"] == "" and rows["tracks"]["verdict_text"].startswith("tracked: ")
    assert main(["sweep", str(path), "--out", str(tmp_path / "p"), "--workers", "1", "--quiet",
                 "--allow-lost"]) == 0


# ------------------------------------------------------------------ a floor under the start
FLOOR_QUAD = """
<mujoco model="floor_quad">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="quad">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.468" diaginertia="0.0075 0.0075 0.0013"/>
      <geom name="hub" type="box" size="0.05 0.05 0.02" mass="0"/>
      <geom name="skid" type="box" pos="0 0 -0.06" size="0.12 0.12 0.01" mass="0"/>
      <site name="r1" pos="-0.25 0 0"/><site name="r2" pos="0 -0.25 0"/>
      <site name="r3" pos="0.25 0 0"/><site name="r4" pos="0 0.25 0"/>
    </body>
  </worldbody>
  <actuator>
    <general name="r1" site="r1" gear="0 0 1 0 0 -0.03826" ctrlrange="0 2.5"/>
    <general name="r2" site="r2" gear="0 0 1 0 0 0.03826" ctrlrange="0 2.5"/>
    <general name="r3" site="r3" gear="0 0 1 0 0 -0.03826" ctrlrange="0 2.5"/>
    <general name="r4" site="r4" gear="0 0 1 0 0 0.03826" ctrlrange="0 2.5"/>
  </actuator>
</mujoco>
"""


def test_a_start_on_the_floor_is_lifted_clear_and_flies_the_paper_scenario(tmp_path):
    p = tmp_path / "floor_quad.xml"
    p.write_text(FLOOR_QUAD)
    with pytest.warns(QuadMjWarning, match=r"the start and the trajectory are raised by 1\.07\d m"):
        res = quad_mj.run(model=p, overrides={"sim.duration": 3.0}, out=tmp_path / "run")
    dz = res.config.trajectory.offset[2]
    assert 1.069 < dz < 1.072  # the skid's underside 7 cm below the frame, plus the 1 m clearance
    assert res.config.sim.initial_position == [0.0, 0.0, dz]
    assert res.log["pos_ref"][0, 2] == pytest.approx(dz) and res.log["pos"][0, 2] == pytest.approx(dz, abs=1e-3)
    assert res.verdict == "tracked", res.verdict_text
    saved = load_config(tmp_path / "run" / "config.yaml")  # the saved config flies the lifted scenario again
    assert saved.trajectory.offset == res.config.trajectory.offset and saved.sim.initial_position[2] == dz


def test_without_floor_lift_it_flies_from_the_floor_and_says_so(tmp_path):
    p = tmp_path / "floor_quad.xml"
    p.write_text(FLOOR_QUAD)
    with pytest.warns(QuadMjWarning, match="the flight feels those contacts"):
        res = quad_mj.run(model=p, overrides={"sim.duration": 0.5, "sim.floor_lift": False})
    assert res.config.trajectory.offset == [0.0, 0.0, 0.0] and res.log["pos_ref"][0, 2] == 0.0


def test_the_verdict_from_norms_and_flags_is_judge_log_of_the_log() -> None:
    """judge (what a sweep's reducer keeps: times, error norms, saturation flags) gives judge_log's
    verdict, and judge_norm of the error rows is the norm judge_log takes, bit for bit."""
    from quad_mj.analysis.verdict import judge, judge_norm, saturated_samples

    T = np.arange(0, 6.0, 0.001)
    err = np.where((T > 2.0) & (T < 3.5), 0.8, 0.01) * np.sin(7 * T) ** 2
    for log in (_log(T, err), _log(T, 0.01 + 0 * T, sat=(T > 1.0) & (T < 2.5))):
        log["pos"][:, 1], log["pos"][:, 2] = 0.3 * np.cos(3 * T), 0.1 * np.sin(11 * T)  # (every component adds)
        d = (log["pos"] - log["pos_ref"]).T.copy()
        assert judge_norm(d).tobytes() == np.sqrt(np.sum((log["pos"] - log["pos_ref"]) ** 2, axis=1)).tobytes()
        assert judge_norm((log["pos"] - log["pos_ref"]).T).tobytes() == judge_norm(d).tobytes()  # (a strided view)
        sat = saturated_samples(log["thrust"], np.asarray(log["ctrl_range"]))
        for cfg in (None, VerdictCfg(hold=0.5, start_after=1.0)):
            assert judge(log["t"], judge_norm(d), sat, log.get("status", ""), cfg) == judge_log(log, cfg)
