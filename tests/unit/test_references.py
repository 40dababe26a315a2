"""Specification of quad_mj.references: analytic reference trajectories."""

from __future__ import annotations

import math
import re
import tracemalloc
from collections.abc import Callable
from typing import Any, get_args, get_type_hints

import numpy as np
import pytest

from quad_mj.cfgbase import from_dict
from quad_mj.errors import ConfigError
from quad_mj.references import (
    REFERENCE_KINDS,
    Circle,
    Figure8,
    Helix,
    Hover,
    Reference,
    Step,
    TrajectoryCfg,
    Waypoints,
    WaypointsCfg,
    make_reference,
)
from quad_mj.types import RefSample

COLUMNS = RefSample.__slots__

# One or more configurations per kind; every kind appears at least once.
CASES: dict[str, dict[str, Any]] = {
    "helix_default": {"kind": "helix"},
    "helix_custom": {"kind": "helix", "helix": {"radius": 2.0, "omega": 1.3, "center": [1.0, -2.0, 3.0],
                                                "climb_rate": -0.2, "yaw_amplitude": 1.0, "yaw_omega": 2.0}},
    "hover": {"kind": "hover", "hover": {"position": [0.5, -1.0, 2.0], "yaw": 0.7}},
    "step_ideal": {"kind": "step", "step": {"start": [0, 0, 1], "end": [1, -2, 3], "time": 1.0, "yaw": 0.2}},
    "step_smooth": {"kind": "step", "step": {"start": [0, 0, 1], "end": [1, -2, 3], "time": 1.0,
                                             "duration": 2.0}},
    "circle_fixed": {"kind": "circle", "circle": {"radius": 1.5, "omega": 0.8, "yaw": -0.4}},
    "circle_tangent": {"kind": "circle", "circle": {"radius": 1.5, "omega": 0.8, "yaw_mode": "tangent"}},
    "figure8": {"kind": "figure8", "figure8": {"amplitude": [1.2, 0.6], "omega": 0.7}},
    "waypoints_min_jerk": {"kind": "waypoints"},
    "waypoints_min_snap_yaw": {"kind": "waypoints", "waypoints": {
        "points": [[0, 0, 1, 0], [1, 0, 1.5, 0.5], [1, 1, 2, 1.5], [-1, 2, 1, 0.0], [0, 0, 1, -1]],
        "times": [0.0, 1.0, 2.5, 4.0, 7.0], "method": "min_snap"}},
}
# Sample times over [-0.5, 9.5]: both sides of every trajectory's start and end, none
# within 2 h of the ideal step's jump at t = 1.
TIMES = np.linspace(-0.5, 9.5, 41) + 0.013


def ref_of(case: str) -> Reference:
    return make_reference(from_dict(TrajectoryCfg, CASES[case], "trajectory"))


def sample_tuple(ref: Reference, t: float) -> np.ndarray:
    return np.array(ref.sample(float(t), RefSample()).as_tuple())


def col(name: str) -> int:
    return COLUMNS.index(name)


# --------------------------------------------------------------------------- factory and kinds


def test_every_kind_is_covered_by_the_config_literal_and_the_factory() -> None:
    assert REFERENCE_KINDS == get_args(get_type_hints(TrajectoryCfg)["kind"])
    expected = {"helix": Helix, "hover": Hover, "step": Step, "circle": Circle, "figure8": Figure8,
                "waypoints": Waypoints}
    assert set(REFERENCE_KINDS) == set(expected)
    for kind, cls in expected.items():
        assert type(make_reference(TrajectoryCfg(kind=kind))) is cls  # type: ignore[arg-type]
    assert {c["kind"] for c in CASES.values()} == set(REFERENCE_KINDS)


def test_default_trajectory_is_the_paper_helix() -> None:
    cfg = from_dict(TrajectoryCfg, {}, "trajectory")
    assert cfg.kind == "helix"
    assert isinstance(make_reference(cfg), Helix)


def test_make_reference_rejects_an_unknown_kind_built_in_python() -> None:
    with pytest.raises(ConfigError, match=re.escape("trajectory.kind: 'circel' is not one of")):
        make_reference(TrajectoryCfg(kind="circel"))  # type: ignore[arg-type]


# --------------------------------------------------------------------------- the paper helix


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0, 2.7, 6.283, 12.345, 40.0])
def test_default_helix_is_the_paper_formula(t: float) -> None:
    s = make_reference(TrajectoryCfg()).sample(t, RefSample())
    sin, cos = math.sin(0.5 * t), math.cos(0.5 * t)
    expected = {
        "x": sin, "y": 1 - cos, "z": 0.1 * t,
        "vx": 0.5 * cos, "vy": 0.5 * sin, "vz": 0.1,
        "ax": -0.25 * sin, "ay": 0.25 * cos, "az": 0.0,
        "yaw": 0.5 * sin, "yaw_rate": 0.25 * cos, "yaw_acc": -0.125 * sin,
    }
    for name, value in expected.items():
        assert getattr(s, name) == pytest.approx(value, abs=1e-14), name


# --------------------------------------------------------------------------- generic properties


@pytest.mark.parametrize("case", CASES)
def test_derivatives_match_central_finite_differences(case: str) -> None:
    ref, h = ref_of(case), 1e-4
    lo, mid, hi = (ref.sample_array(TIMES + d) for d in (-h, 0.0, h))
    fd = (hi - lo) / (2 * h)
    for value, deriv in [("x", "vx"), ("y", "vy"), ("z", "vz"), ("vx", "ax"), ("vy", "ay"), ("vz", "az"),
                         ("yaw", "yaw_rate"), ("yaw_rate", "yaw_acc")]:
        np.testing.assert_allclose(fd[:, col(value)], mid[:, col(deriv)], rtol=0, atol=2e-6,
                                   err_msg=f"{case}: d/dt {value} != {deriv}")


@pytest.mark.parametrize("case", CASES)
def test_sample_and_sample_array_agree(case: str) -> None:
    ref = ref_of(case)
    arr = ref.sample_array(TIMES)
    assert arr.shape == (len(TIMES), 12) and arr.dtype == np.float64
    scalar = np.array([sample_tuple(ref, t) for t in TIMES])
    np.testing.assert_allclose(arr, scalar, rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_sample_writes_every_field_in_place_and_returns_out(case: str) -> None:
    ref, out = ref_of(case), RefSample()
    for k in COLUMNS:
        setattr(out, k, math.nan)
    assert ref.sample(2.345, out) is out
    assert all(math.isfinite(v) for v in out.as_tuple())
    for k in COLUMNS:
        assert type(getattr(out, k)) is float, k


def test_sample_array_takes_a_1d_array() -> None:
    ref = make_reference(TrajectoryCfg())
    assert ref.sample_array(np.array([])).shape == (0, 12)
    assert ref.sample_array([0.0, 1.0]).shape == (2, 12)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="1-D"):
        ref.sample_array(np.zeros((2, 2)))


def _net_allocated(fn: Callable[[float], object], n: int = 10_000) -> int:
    """Bytes still allocated after n calls of fn (tracemalloc, after a warm-up)."""
    times = [i * 1e-3 - 1.0 for i in range(n)]  # created before measuring
    tracemalloc.start()
    try:
        for t in times[:200]:
            fn(t)
        before = tracemalloc.get_traced_memory()[0]
        for t in times:
            fn(t)
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    return after - before


def test_allocation_check_detects_a_leak() -> None:
    kept: list[float] = []
    assert _net_allocated(kept.append) > 10_000  # one float per call is caught


@pytest.mark.parametrize("case", CASES)
def test_sample_allocates_nothing_that_persists(case: str) -> None:
    ref, out = ref_of(case), RefSample()
    assert _net_allocated(lambda t: ref.sample(t, out)) < 1024


# --------------------------------------------------------------------------- hover, step


def test_hover_holds_position_and_yaw() -> None:
    ref = ref_of("hover")
    for t in (-1.0, 0.0, 3.0, 1e6):
        assert sample_tuple(ref, t).tolist() == [0.5, -1.0, 2.0, 0, 0, 0, 0, 0, 0, 0.7, 0, 0]


def test_ideal_step_jumps_at_its_time() -> None:
    ref = ref_of("step_ideal")
    assert sample_tuple(ref, 1.0 - 1e-9)[:3].tolist() == [0, 0, 1]
    assert sample_tuple(ref, 1.0)[:3].tolist() == [1, -2, 3]
    arr = ref.sample_array(np.linspace(-1, 5, 101))
    assert np.all(arr[:, col("vx"):col("az") + 1] == 0.0)
    assert np.all(arr[:, col("yaw")] == 0.2)
    assert ref.end_time == 1.0


def test_smooth_step_is_a_min_jerk_blend_reaching_end_at_time_plus_duration() -> None:
    ref = ref_of("step_smooth")  # start [0, 0, 1], end [1, -2, 3], time 1, duration 2
    start, end = np.array([0.0, 0.0, 1.0]), np.array([1.0, -2.0, 3.0])
    s0, s_mid, s1 = (sample_tuple(ref, t) for t in (1.0, 2.0, 3.0))
    np.testing.assert_allclose(s0[:3], start, atol=1e-15)
    np.testing.assert_allclose(s_mid[:3], (start + end) / 2, atol=1e-15)
    np.testing.assert_allclose(s_mid[3:6], 1.875 * (end - start) / 2.0, atol=1e-14)  # peak speed
    np.testing.assert_allclose(s1[:3], end, atol=1e-15)
    for s in (s0, s1, sample_tuple(ref, 3.0 - 1e-9), sample_tuple(ref, 1.0 + 1e-9)):
        np.testing.assert_allclose(s[3:9], 0.0, atol=1e-7)  # at rest at both ends, continuously
    assert ref.end_time == 3.0
    # Identical to a two-point min-jerk waypoint spline shifted by `time`.
    wp = Waypoints(WaypointsCfg(points=[list(start), list(end)], times=[0.0, 2.0]))
    t = np.linspace(0.0, 4.0, 33)
    np.testing.assert_allclose(ref.sample_array(t), wp.sample_array(t - 1.0), atol=1e-12)


# --------------------------------------------------------------------------- circle, figure 8


def test_circle_tangent_yaw_points_along_the_velocity_and_is_not_wrapped() -> None:
    ref = ref_of("circle_tangent")
    t = np.linspace(0.0, 30.0, 200)
    arr = ref.sample_array(t)
    speed = np.hypot(arr[:, col("vx")], arr[:, col("vy")])
    np.testing.assert_allclose(speed, 1.5 * 0.8, atol=1e-12)
    np.testing.assert_allclose(np.cos(arr[:, col("yaw")]) * speed, arr[:, col("vx")], atol=1e-12)
    np.testing.assert_allclose(np.sin(arr[:, col("yaw")]) * speed, arr[:, col("vy")], atol=1e-12)
    assert np.all(np.diff(arr[:, col("yaw")]) > 0) and arr[-1, col("yaw")] > 2 * math.pi
    np.testing.assert_allclose(arr[:, col("yaw_rate")], 0.8)
    np.testing.assert_allclose(np.hypot(arr[:, 0], arr[:, 1]), 1.5)  # default center [0, 0, 1]
    np.testing.assert_allclose(arr[:, col("z")], 1.0)


def test_circle_fixed_yaw_is_constant() -> None:
    arr = ref_of("circle_fixed").sample_array(TIMES)
    assert np.all(arr[:, col("yaw")] == -0.4) and np.all(arr[:, col("yaw_rate")] == 0.0)


def test_figure8_crosses_the_center_and_spans_its_amplitudes() -> None:
    ref = ref_of("figure8")  # amplitude [1.2, 0.6], omega 0.7, center [0, 0, 1]
    np.testing.assert_allclose(sample_tuple(ref, 0.0)[:3], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(sample_tuple(ref, math.pi / 0.7)[:3], [0.0, 0.0, 1.0], atol=1e-12)
    arr = ref.sample_array(np.linspace(0.0, 2 * math.pi / 0.7, 4001))
    np.testing.assert_allclose(arr[:, :2].max(axis=0), [1.2, 0.6], atol=1e-6)
    np.testing.assert_allclose(arr[:, :2].min(axis=0), [-1.2, -0.6], atol=1e-6)


# --------------------------------------------------------------------------- waypoints


def _waypoints(method: str, points: list[list[float]] | None = None,
               times: list[float] | None = None) -> Waypoints:
    data: dict[str, Any] = {"method": method}
    if points is not None:
        data["points"] = points
    if times is not None:
        data["times"] = times
    return Waypoints(from_dict(WaypointsCfg, data, "trajectory.waypoints"))


UNEVEN_POINTS = [[0, 0, 1, 0], [1, 0, 1.5, 0.5], [1, 1, 2, 1.5], [-1, 2, 1, 0.0], [0, 0, 1, -1]]
UNEVEN_TIMES = [0.0, 1.0, 2.5, 4.0, 7.0]


@pytest.mark.parametrize("method", ["min_jerk", "min_snap"])
def test_waypoints_pass_through_every_point_at_its_time(method: str) -> None:
    ref = _waypoints(method, UNEVEN_POINTS, UNEVEN_TIMES)
    assert ref.knots == tuple(UNEVEN_TIMES) and ref.end_time == 7.0
    for p, t in zip(UNEVEN_POINTS, UNEVEN_TIMES, strict=True):
        s = sample_tuple(ref, t)
        np.testing.assert_allclose([s[0], s[1], s[2], s[col("yaw")]], p, atol=1e-12)
    np.testing.assert_allclose(ref.sample_array(np.array(UNEVEN_TIMES))[:, [0, 1, 2, 9]], UNEVEN_POINTS,
                               atol=1e-12)
    # Default: segment_time 2 s per segment, yaw 0 when the points carry none.
    default = _waypoints(method)
    assert default.knots == (0.0, 2.0, 4.0, 6.0)
    for p, t in zip(WaypointsCfg().points, default.knots, strict=True):
        np.testing.assert_allclose(sample_tuple(default, t)[[0, 1, 2, 9]], [*p, 0.0], atol=1e-12)


@pytest.mark.parametrize("method", ["min_jerk", "min_snap"])
def test_waypoints_rest_at_the_ends_and_hold_outside(method: str) -> None:
    ref = _waypoints(method, UNEVEN_POINTS, UNEVEN_TIMES)
    for t, p in [(-5.0, UNEVEN_POINTS[0]), (0.0, UNEVEN_POINTS[0]), (7.0, UNEVEN_POINTS[-1]),
                 (100.0, UNEVEN_POINTS[-1])]:
        s = sample_tuple(ref, t)
        np.testing.assert_allclose(s[[0, 1, 2, 9]], p, atol=1e-12)
        assert np.all(s[[3, 4, 5, 6, 7, 8, 10, 11]] == 0.0)
    for t in (1e-7, 7.0 - 1e-7):  # and continuously so
        np.testing.assert_allclose(sample_tuple(ref, t)[[3, 4, 5, 6, 7, 8, 10, 11]], 0.0, atol=1e-5)


def _acc(ref: Waypoints, t: np.ndarray) -> np.ndarray:
    """Accelerations (x, y, z, yaw) at times t, shape (len(t), 4)."""
    return ref.sample_array(t)[:, [col("ax"), col("ay"), col("az"), col("yaw_acc")]]


def _jerk(ref: Waypoints, t: np.ndarray, h: float = 1e-5) -> np.ndarray:
    return (_acc(ref, t + h) - _acc(ref, t - h)) / (2 * h)


def _snap(ref: Waypoints, t: np.ndarray, h: float = 1e-4) -> np.ndarray:
    return (_acc(ref, t + h) - 2 * _acc(ref, t) + _acc(ref, t - h)) / h**2


def _fifth(ref: Waypoints, t: np.ndarray, h: float = 2e-3) -> np.ndarray:
    a = [_acc(ref, t + k * h) for k in (-2, -1, 1, 2)]
    return (a[3] - 2 * a[2] + 2 * a[1] - a[0]) / (2 * h**3)


def _sides(deriv: Callable[[Waypoints, np.ndarray], np.ndarray], ref: Waypoints, knots: np.ndarray,
           d: float) -> tuple[np.ndarray, np.ndarray]:
    """deriv at the knots, linearly extrapolated from tk - d, tk - 2d (left) and tk + d, tk + 2d
    (right); d must exceed the finite-difference stencil of deriv."""
    left = 2 * deriv(ref, knots - d) - deriv(ref, knots - 2 * d)
    right = 2 * deriv(ref, knots + d) - deriv(ref, knots + 2 * d)
    return left, right


@pytest.mark.parametrize("method", ["min_jerk", "min_snap"])
def test_waypoints_are_smooth_through_interior_knots(method: str) -> None:
    ref = _waypoints(method, UNEVEN_POINTS, UNEVEN_TIMES)
    knots = np.array(UNEVEN_TIMES[1:-1])
    left, right = ref.sample_array(knots - 1e-9), ref.sample_array(knots + 1e-9)
    np.testing.assert_allclose(left, right, atol=1e-7)  # position, velocity, acceleration, yaw
    # Derivatives of the acceleration, estimated from each side and extrapolated to the knot.
    np.testing.assert_allclose(*_sides(_jerk, ref, knots, 2e-5), atol=1e-4)
    np.testing.assert_allclose(*_sides(_snap, ref, knots, 2e-4), atol=1e-3)
    jerk_scale = np.abs(_jerk(ref, np.linspace(0.1, 6.9, 50))).max()
    assert jerk_scale > 1.0  # the continuity checks above are not vacuous


def test_min_jerk_and_min_snap_differ() -> None:
    jerk_ref = _waypoints("min_jerk", UNEVEN_POINTS, UNEVEN_TIMES)
    snap_ref = _waypoints("min_snap", UNEVEN_POINTS, UNEVEN_TIMES)
    mid = np.array([0.5, 1.75, 3.25, 5.5])
    assert np.abs(jerk_ref.sample_array(mid)[:, :3] - snap_ref.sample_array(mid)[:, :3]).max() > 1e-2
    # min_snap also starts and stops with zero jerk; min_jerk does not.
    ends = np.array([2e-6, 7.0 - 2e-6])
    np.testing.assert_allclose(_jerk(snap_ref, ends, h=1e-6), 0.0, atol=1e-3)
    assert np.abs(_jerk(jerk_ref, ends, h=1e-6)).max() > 1.0
    # min_jerk is exactly C4: its 5th derivative jumps at interior knots; min_snap's does not.
    knots = np.array(UNEVEN_TIMES[1:-1])
    jump_jerk = np.abs(np.subtract(*_sides(_fifth, jerk_ref, knots, 5e-3))).max()
    jump_snap = np.abs(np.subtract(*_sides(_fifth, snap_ref, knots, 5e-3))).max()
    assert jump_jerk > 10.0 and jump_snap < 1.0


def test_two_waypoints_give_the_classical_single_segment_polynomials() -> None:
    t = np.linspace(0.0, 3.0, 31)
    s = t / 3.0
    jerk_ref = _waypoints("min_jerk", [[0, 0, 0], [3, 0, 0]], [0.0, 3.0])
    snap_ref = _waypoints("min_snap", [[0, 0, 0], [3, 0, 0]], [0.0, 3.0])
    np.testing.assert_allclose(jerk_ref.sample_array(t)[:, 0], 3 * (10 * s**3 - 15 * s**4 + 6 * s**5),
                               atol=1e-12)
    np.testing.assert_allclose(snap_ref.sample_array(t)[:, 0],
                               3 * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7), atol=1e-12)


# --------------------------------------------------------------------------- configuration errors


@pytest.mark.parametrize(("data", "message"), [
    ({"helix": {"omega": -1}}, "trajectory.helix.omega: must be > 0, got -1.0"),
    ({"circle": {"radius": 0}}, "trajectory.circle.radius: must be > 0, got 0.0"),
    ({"step": {"duration": -0.5}}, "trajectory.step.duration: must be 0 or >= 1e-06 s, got -0.5"),
    ({"hover": {"yaw": math.inf}}, "trajectory.hover.yaw: must be finite, got inf"),
    ({"circle": {"center": [0, 1]}}, "trajectory.circle.center: expected 3 values [x, y, z], got 2"),
    ({"figure8": {"amplitude": [1, 2, 3]}},
     "trajectory.figure8.amplitude: expected 2 values [ax, ay], got 3"),
    ({"figure8": {"amplitude": [1, -2]}}, "trajectory.figure8.amplitude[1]: must be >= 0, got -2.0"),
    ({"kind": "waypoints", "waypoints": {"points": [[0, 0, 1]]}},
     "trajectory.waypoints.points: need at least 2 waypoints, got 1"),
    ({"waypoints": {"points": [[0, 0, 1], [1, 1]]}},
     "trajectory.waypoints.points[1]: expected 3 values like trajectory.waypoints.points[0], got 2"),
    ({"waypoints": {"points": [[0, 0], [1, 1]]}},
     "trajectory.waypoints.points[0]: expected [x, y, z] or [x, y, z, yaw], got 2 values"),
    ({"waypoints": {"points": [[0, 0, 0], [1, 1, 1], [2, 2, 2]], "times": [0, 2, 2]}},
     "trajectory.waypoints.times[2]: must be >= trajectory.waypoints.times[1] + 1e-06 s = 2.0 + 1e-06, got 2.0"),
    ({"waypoints": {"points": [[0, 0, 0], [1, 1, 1]], "times": [1, 2]}},
     "trajectory.waypoints.times[0]: must be 0, got 1.0"),
    ({"waypoints": {"points": [[0, 0, 0], [1, 1, 1]], "times": [0, 1, 2]}},
     "trajectory.waypoints.times: expected one time per waypoint (2), got 3"),
    ({"waypoints": {"segment_time": 0}}, "trajectory.waypoints.segment_time: must be >= 1e-06 s, got 0.0"),
    ({"waypoints": {"method": "min_snp"}}, "trajectory.waypoints.method: 'min_snp' is not one of min_jerk, "
                                           "min_snap (did you mean 'min_snap'?)"),
    ({"circle": {"yaw_mode": "tangnet"}}, "(did you mean 'tangent'?)"),
    ({"kind": "helx"}, "trajectory.kind: 'helx' is not one of helix, hover, step, circle, figure8, waypoints "
                       "(did you mean 'helix'?)"),
    ({"helix": {"radiuss": 1}},
     "trajectory.helix.radiuss: unknown key (did you mean 'trajectory.helix.radius'?)"),
    ({"helics": {}}, "trajectory.helics: unknown key (did you mean 'trajectory.helix'?)"),
])
def test_bad_config_names_the_dotted_key(data: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        from_dict(TrajectoryCfg, data, "trajectory")


def test_every_default_sub_config_is_valid() -> None:
    cfg = TrajectoryCfg()
    cfg.validate("trajectory")
    for kind in REFERENCE_KINDS:
        getattr(cfg, kind).validate(f"trajectory.{kind}")


def test_min_snap_through_2500_waypoints_is_solved_on_the_band() -> None:
    # the dense (20000 x 20000) solve of this system hung for minutes; the banded one is linear
    rng = np.random.default_rng(25)
    pts = np.round(rng.uniform(-3, 3, (2500, 3)), 3).tolist()
    ref = _waypoints("min_snap", pts, None)
    assert len(ref.knots) == 2500 and ref.end_time == 2 * 2499
    knots = np.array(ref.knots)
    np.testing.assert_allclose(ref.sample_array(knots)[:, :3], pts, atol=1e-9)
    inner = knots[1:-1]
    np.testing.assert_allclose(ref.sample_array(inner - 1e-9), ref.sample_array(inner + 1e-9), atol=1e-6)


def test_a_run_solves_its_waypoint_spline_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The config's checks and the flight build the reference several times: one solve (a 2,500-point
    min_snap solve takes seconds), and every build gets the same coefficients, its own copy."""
    import quad_mj.references.waypoints as R
    from quad_mj.config import load_config
    from quad_mj.sim.simulation import Simulation

    solves = []
    real = R._solve_spline
    monkeypatch.setattr(R, "_SPLINES", {})
    monkeypatch.setattr(R, "_solve_spline", lambda *a: solves.append(1) or real(*a))
    pts = [[0, 0, 1, 0], [1, 0, 1.2, 0.3], [1, 1, 1.4, 0.6], [0, 1, 1.2, 0.3], [0, 0, 1, 0]]
    cfg = load_config(overrides=["trajectory.kind=waypoints", f"trajectory.waypoints.points={pts}",
                                 "trajectory.waypoints.method=min_snap", "sim.duration=0.2",
                                 "events.mass_drop.enabled=false"])
    Simulation(cfg).run()
    assert len(solves) == 1
    a, b = _waypoints("min_snap", UNEVEN_POINTS, UNEVEN_TIMES), _waypoints("min_snap", UNEVEN_POINTS, UNEVEN_TIMES)
    assert np.array_equal(a.sample_array(TIMES), b.sample_array(TIMES))
    assert len(solves) == 2  # the second build of the same knots was not solved again


@pytest.mark.parametrize("method", ["min_jerk", "min_snap"])
def test_the_banded_solve_gives_the_dense_solve_s_spline(method: str, monkeypatch: pytest.MonkeyPatch) -> None:
    import quad_mj.references.waypoints as R  # where the splines are solved

    dense = _waypoints(method, UNEVEN_POINTS, UNEVEN_TIMES)
    monkeypatch.setattr(R, "_DENSE_MAX", 0)
    monkeypatch.setattr(R, "_SPLINES", {})  # solved again, not the dense solve remembered
    banded = _waypoints(method, UNEVEN_POINTS, UNEVEN_TIMES)
    t = np.linspace(-0.5, 7.5, 801)
    np.testing.assert_allclose(banded.sample_array(t), dense.sample_array(t), rtol=1e-9, atol=1e-10)
