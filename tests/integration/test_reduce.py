"""A sweep's metrics, reduced in the compiled step row by row (:mod:`quad_mj.sim.reduce`): the numbers
of :class:`quad_mj.analysis.metrics.MetricsReducer` fed the same rows, every one bit for bit but the
sums (compensated there, numpy's pairwise here), which agree to REL; no Python reduces a stretch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.analysis.metrics import MetricsReducer, wrap_angle
from quad_mj.analysis.verdict import saturated_samples
from quad_mj.config import load_config
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.kernels import LN
from quad_mj.sim.reduce import _wrap, block_sums

#: the largest relative difference of a sum (measured: 4.1e-16 over 16 Monte Carlo lanes, one ulp or two)
REL = 1e-14
#: the metrics that are sums (of squares, of total variation): every other one is the reducer's bit for bit
SUMS = ("rmse_", "att_rmse_", "att_rms_", "chattering_")


def _reference_and_native(cfgs: list, stream: int = 900, controllers: list | None = None
                          ) -> tuple[BatchSimulation, list[dict], list[dict]]:
    """Fly ``cfgs`` once as a sweep does (run_metrics), feeding the drained rows to MetricsReducer
    too: (runner, the reducer's metrics, the compiled reduction's)."""
    sim = BatchSimulation(cfgs, stream=stream, controllers=controllers)
    reds = [MetricsReducer(mass_drop_time=lane.cfg.events.mass_drop.drop_time,
                           ctrl_range=np.stack([lane.airframe.lo, lane.airframe.hi], axis=1), verdict=lane.cfg.verdict)
            for lane in sim.lanes]
    drain = sim.drain

    def drain_and_feed() -> list[np.ndarray]:
        rows = drain()
        for red, r, lane in zip(reds, rows, sim.lanes):
            red.feed_rows(r, lane.cols)
        return rows

    sim.drain = drain_and_feed  # type: ignore[method-assign]
    native = sim.run_metrics()
    return sim, [red.result(lane.status) for red, lane in zip(reds, sim.lanes)], native


def _assert_same(want: dict, got: dict) -> None:
    assert got.keys() == want.keys()
    for k, v in want.items():
        if k.startswith(SUMS) and isinstance(v, float):
            assert got[k] is not None and abs(got[k] - v) <= REL * abs(v), (k, got[k], v)
        else:
            assert repr(got[k]) == repr(v), (k, got[k], v)


def _cfg(*over: str):
    return load_config(overrides=["sim.duration=3", "events.mass_drop.time=1.3", *over])


def test_the_compiled_wrap_is_wrap_angle_bit_for_bit() -> None:
    a = np.concatenate([np.linspace(-40.0, 40.0, 20_001), [math.pi, -math.pi, 2 * math.pi, 3 * math.pi, 0.0, -0.0,
                                                          1e-300, 7.5e12, -7.5e12, math.inf, -math.inf, math.nan]])
    with np.errstate(invalid="ignore"):  # (inf and NaN: NaN)
        want = wrap_angle(a)
        got_both = [np.array([f(float(x)) for x in a]) for f in (_wrap, getattr(_wrap, "py_func", _wrap))]
    for got in got_both:
        assert np.array_equal(np.isnan(got), np.isnan(want))
        fin = np.isfinite(want)
        assert np.array_equal(got[fin].view(np.int64), want[fin].view(np.int64))


@pytest.mark.parametrize("pair", [
    ([], []),  # the paper's scenario with its mass drop
    (["events.mass_drop.enabled=false"], []),  # no drop: the settling windows run to the end
    (["sim.log_every=3", "controller.name=pid"], ["sim.log_every=3"]),  # every third tick logged
    (["controller.name=gftsm", "sim.box_max=[50,50,0.3]"], []),  # diverges after its first stretch
], ids=["drop", "no-drop", "log-every-3", "diverges"])
def test_the_compiled_reduction_gives_the_reducers_metrics(pair: tuple[list[str], list[str]]) -> None:
    sim, want, got = _reference_and_native([_cfg(*pair[0]), _cfg(*pair[1])])
    for w, g in zip(want, got):
        _assert_same(w, g)
    if "sim.box_max=[50,50,0.3]" in pair[0]:
        assert sim.lanes[0].status.startswith("diverged") and got[0]["diverged"]


@pytest.mark.parametrize("model", ["hex_x", "cf2"])
def test_other_airframes_are_reduced_as_the_reducer_does(model: str) -> None:
    """Six rotors (the per-actuator fields' sizes) and a wrench-style airframe: the same numbers."""
    sim, want, got = _reference_and_native([_cfg(f"model.path={model}"), _cfg(f"model.path={model}",
                                                                             "controller.name=pid")])
    assert sim.airframe.nu == (6 if model == "hex_x" else 4)
    for w, g in zip(want, got):
        _assert_same(w, g)


def test_a_python_controller_lane_is_reduced_by_the_steps_second_half() -> None:
    """A lane whose controller runs in Python (the step's two compiled halves around it) is reduced
    the same way, beside a compiled lane."""
    from conftest import HoldController

    cfgs = [_cfg("trajectory.kind=hover", "disturbance.enabled=false"), _cfg()]
    probe = BatchSimulation(cfgs[:1])
    hold = HoldController(probe.airframe, cfgs[0].controller, probe.dt_control)
    sim, want, got = _reference_and_native(cfgs, controllers=[hold, None])
    assert sim._py_lanes and hold.calls > 0
    for w, g in zip(want, got):
        _assert_same(w, g)


def test_the_block_holds_every_logged_sample_and_its_saturation() -> None:
    """The per-sample arrays (what the verdict and the steady-state error read) are the drained rows'
    times, position errors and saturation flags, a diverged lane's up to its divergence."""
    cfgs = [_cfg(), _cfg("controller.name=gftsm", "sim.box_max=[50,50,0.3]")]
    whole = BatchSimulation(cfgs).run()
    sim = BatchSimulation(cfgs, stream=700)
    sim.run_metrics()
    for lane, log in zip(sim.lanes, whole):
        s = block_sums(sim.arena, lane.metrics_at, lane.airframe.nu)
        assert s["n"] == len(log["t"]) == s["t"].shape[0]
        assert np.array_equal(s["t"], log["t"])
        assert np.array_equal(s["e"], (log["pos"] - log["pos_ref"]).T)
        assert np.array_equal(s["sat"], saturated_samples(log["thrust"], log["ctrl_range"]))
    assert sim.lanes[1].status.startswith("diverged")


def test_no_python_reduces_a_stretch(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*a: object, **k: object) -> None:
        raise AssertionError("a stretch was reduced in Python")

    monkeypatch.setattr(MetricsReducer, "feed_rows", refuse)
    monkeypatch.setattr(MetricsReducer, "feed", refuse)
    m = BatchSimulation([_cfg()], stream=500).run_metrics()[0]
    assert m["verdict"] == "tracked" and m["samples"] == len(BatchSimulation([_cfg()]).run()[0]["t"]) > 1000


def test_a_reset_runner_reduces_its_second_flight_afresh() -> None:
    sim = BatchSimulation([_cfg()], stream=800)
    first = sim.run_metrics()
    sim.reset()
    assert repr(sim.run_metrics()) == repr(first)


def test_only_a_streaming_runner_carries_metrics_blocks() -> None:
    cfg = _cfg()
    plain, streaming = BatchSimulation([cfg, cfg]), BatchSimulation([cfg, cfg], stream=500)
    assert (plain.lanes_table[:, LN.metrics] == -1).all()
    assert (streaming.lanes_table[:, LN.metrics] >= 0).all()
    with pytest.raises(Exception, match="stream="):
        plain.run_metrics()


def test_rows_a_mujoco_warning_left_unfolded_are_folded_after_the_stretch(tmp_path, monkeypatch) -> None:
    """A MuJoCo warning ends a lone lane from its handler, after which the step holds and folds no
    more: the rows of that stretch are folded by the runner after it (reduce.fold_rest), and the
    metrics are still the reducer's."""
    from conftest import HoldController

    monkeypatch.chdir(tmp_path)  # (MuJoCo would write MUJOCO_LOG.TXT)

    class Poison(HoldController):
        data = None

        def update(self, t, state, ref) -> None:  # noqa: ANN001
            super().update(t, state, ref)
            if t >= 0.75:
                self.data.qvel[0] = math.nan  # MuJoCo warns at the next step

    cfg = load_config(overrides=["sim.duration=1", "trajectory.kind=hover", "disturbance.enabled=false",
                                 "events.mass_drop.enabled=false"])
    probe = BatchSimulation([cfg])
    ctrl = Poison(probe.airframe, cfg.controller, probe.dt_control)
    sim = BatchSimulation([cfg], stream=600, controllers=[ctrl])
    ctrl.data = sim.data
    reds = MetricsReducer(ctrl_range=np.stack([sim.airframe.lo, sim.airframe.hi], axis=1), verdict=cfg.verdict)
    drain = sim.drain
    sim.drain = lambda: [reds.feed_rows(r, sim.lanes[0].cols) or r for r in drain()]  # type: ignore[method-assign]
    from quad_mj.sim import reduce

    left: list[int] = []  # rows the step left unfolded, per stretch
    fold_rest = reduce.fold_rest

    def spy(lanes: np.ndarray, W: np.ndarray, clock: np.ndarray) -> None:
        kept = lanes[0, LN.div_row] if lanes[0, LN.code] else clock[reduce.CK.n_logged]
        left.append(int(kept - lanes[0, LN.folded]) if lanes[0, LN.folded] >= 0 else 0)
        fold_rest(lanes, W, clock)

    monkeypatch.setattr(reduce, "fold_rest", spy)
    got = sim.run_metrics()[0]
    assert "MuJoCo: Nan, Inf or huge value" in sim.lanes[0].status
    assert left[0] == 0 and left[-1] == got["samples"] - 600 > 100  # (the step folded the first stretch)
    _assert_same(reds.result(sim.lanes[0].status), got)
