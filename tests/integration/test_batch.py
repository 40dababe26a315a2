"""Many vehicles in one model fly exactly as they fly alone."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import paper_quad_variant

from quad_mj.config import load_config
from quad_mj.errors import ConfigError
from quad_mj.sim.batch import BatchSimulation, group_key, run_batched
from quad_mj.sim.kernels import LN
from quad_mj.sim.simulation import Simulation


def _cfgs():
    runs = [("gftsm_rbf", 1.0, 1.2), ("gftsm", 1.0, 1.2), ("gftsm_rbf", 2.0, 0.6), ("gftsm_rbf", 0.5, 1.9)]
    return [load_config(overrides=[f"controller.name={c}", f"disturbance.scale={s}", "sim.duration=2",
                                   f"events.mass_drop.time={t}"]) for c, s, t in runs]


def _same(a, b):
    return all(np.array_equal(a[k], b[k]) for k in a if isinstance(a[k], np.ndarray)) and a["status"] == b["status"]


def test_batched_runs_equal_one_by_one_runs_bit_for_bit():
    """Mixed controllers, disturbance scales and mass-drop times in one model: each log is the solo log."""
    cfgs = _cfgs()
    logs = BatchSimulation(cfgs).run()
    for c, lb in zip(cfgs, logs):
        assert _same(Simulation(c).run(), lb), c.controller.name


def test_a_diverging_vehicle_stops_alone_and_the_others_fly_on():
    cfgs = _cfgs()[:2]
    cfgs.append(load_config(overrides=["sim.duration=2", "sim.box_max=[0.05,50,50]"]))  # leaves the box early
    logs = BatchSimulation(cfgs).run()
    solo = Simulation(cfgs[2]).run()
    assert solo["status"].startswith("diverged at t=") and logs[2]["status"] == solo["status"]
    assert np.array_equal(logs[2]["pos"], solo["pos"])
    for c, lb in zip(cfgs[:2], logs[:2]):
        assert _same(Simulation(c).run(), lb)


def test_reset_gives_the_same_flight_again():
    b = BatchSimulation(_cfgs()[:2])
    first = b.run()
    b.reset()
    again = b.run()
    assert all(_same(x, y) for x, y in zip(first, again))


def test_configs_that_cannot_share_a_model_are_refused():
    a = load_config(overrides=["sim.duration=1"])
    b = load_config(overrides=["sim.duration=2"])
    assert group_key(a) != group_key(b)
    with pytest.raises(ConfigError, match="batch: configs differ"):
        BatchSimulation([a, b])


def test_run_batched_groups_and_returns_every_run_once():
    cfgs = _cfgs()[:3] + [load_config(overrides=["sim.duration=1"])]
    out = dict(run_batched(cfgs, group_size=2, workers=1))
    assert sorted(out) == [0, 1, 2, 3]
    assert _same(out[3], Simulation(cfgs[3]).run())


def test_a_reducer_sees_views_with_the_metrics_of_the_copies():
    """run_batched(reduce=...) hands the reducer views of the group's arena (no 5 MB copy per run):
    the same numbers, and so the same metrics, as the copied log."""
    from quad_mj.analysis.metrics import compute_metrics

    cfgs = _cfgs()[:2]
    copies = BatchSimulation(cfgs).run()
    views = BatchSimulation(cfgs).run(copy=False)
    for c, lc, lv in zip(cfgs, copies, views):
        assert _same(lc, lv)
        assert not lv["pos"].flags.owndata and lc["pos"].flags.owndata
        assert compute_metrics(lv, c) == compute_metrics(lc, c)
    reduced = dict(run_batched(cfgs, group_size=2, workers=1, reduce=lambda c, lg: compute_metrics(lg, c)))
    assert reduced == {i: compute_metrics(lc, c) for i, (c, lc) in enumerate(zip(cfgs, copies))}


def test_lanes_with_the_same_trajectory_read_one_block_of_reference_rows():
    """The reference is sampled once per chunk for lanes whose trajectories are equal (a Monte Carlo's
    lanes all fly the helix): they point at the same rows, the others at their own, and every log
    is still its solo log."""
    helix = _cfgs()[:2]
    circle = load_config(overrides=["sim.duration=2", "trajectory.kind=circle"])
    cfgs = [helix[0], circle, helix[1]]
    b = BatchSimulation(cfgs)
    b.advance(10)
    ref = b.lanes_table[:, LN.ref]
    assert ref[0] == ref[2] != ref[1]
    logs = BatchSimulation(cfgs).run()
    for c, lb in zip(cfgs, logs):
        assert _same(Simulation(c).run(), lb)
    assert not np.array_equal(logs[0]["pos_ref"], logs[1]["pos_ref"])


# ---------------------------------------------------------------------------- airframes with colliding geoms
def _bumper_quad(tmp_path, floor: bool):
    """The paper quad with a massless colliding sphere (as Menagerie's airframes have collision
    geoms); with ``floor``, in a scene whose floor collides and touches it at the helix's start."""
    bumper = '<geom name="bumper" type="sphere" size="0.05" mass="0" contype="1" conaffinity="1"/>'
    paper_quad_variant(tmp_path / "quad.xml", ('<site name="rotor1"', bumper + '<site name="rotor1"'))
    if not floor:
        return tmp_path / "quad.xml"
    (tmp_path / "scene.xml").write_text('<mujoco><include file="quad.xml"/><worldbody>'
                                         '<geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.02"/>'
                                         "</worldbody></mujoco>")
    return tmp_path / "scene.xml"


def _bumper_cfgs(path, n=3, *more):
    return [load_config(overrides=[f"model.path={path}", "sim.duration=1", f"disturbance.scale={0.5 + 0.5 * i}",
                                   *more]) for i in range(n)]


def test_vehicles_with_colliding_geoms_do_not_touch_each_other(tmp_path):
    """All lanes start at the same place: a group excludes contacts between them, so each flies
    as alone (without the exclusions they collide and end centimetres apart)."""
    cfgs = _bumper_cfgs(_bumper_quad(tmp_path, floor=False))
    logs = BatchSimulation(cfgs).run()
    for c, lb in zip(cfgs, logs):
        assert _same(Simulation(c).run(), lb)


def test_a_vehicle_that_can_touch_the_world_flies_one_per_model(tmp_path):
    """Contacts with the floor would enter one solver with every lane's (round-off couples them):
    a batch is refused naming the geoms, and run_batched and the sweep fly such runs one by one."""
    from quad_mj.vehicle.groups import LanesCoupledError

    cfgs = _bumper_cfgs(_bumper_quad(tmp_path, floor=True), 3, "sim.floor_lift=false")  # on the floor
    with pytest.raises(LanesCoupledError, match=r"scene\.xml: its geom 'bumper' can touch geom 'floor'"):
        BatchSimulation(cfgs)
    solo = [Simulation(c).run() for c in cfgs]
    got = dict(run_batched(cfgs, group_size=3, workers=1))
    assert sorted(got) == [0, 1, 2]
    for i, lg in got.items():
        assert _same(solo[i], lg)
    assert np.asarray(solo[0]["pos"])[0, 2] == 0.0  # it starts on the floor: the contacts are real


def test_a_vehicle_that_starts_on_a_floor_is_warned_about(tmp_path, capsys):
    """The helix starts at z = 0: on a floor the airframe's geoms collide with, the run says so
    (a QuadMjWarning; one line from the CLI) and flies, lifted clear of it by default
    (sim.floor_lift: true) or from the floor; inspect says what its geoms can touch."""
    import warnings

    from quad_mj.api import run
    from quad_mj.apps.cli import main
    from quad_mj.errors import QuadMjWarning

    scene = _bumper_quad(tmp_path, floor=True)
    touching = r"scene\.xml: at t = 0 the vehicle touches: geom 'floor' with geom 'bumper'"
    with pytest.warns(QuadMjWarning, match=touching):
        run(model=str(scene), overrides=["sim.duration=0.05", "sim.floor_lift=false"])
    lifted = (r"scene\.xml: at t = 0 the vehicle would touch: geom 'floor' with geom 'bumper'; the start and the "
              r"trajectory are raised by 1\.03\d m")  # the bumper's 5 cm radius less the floor's 2 cm, + 1 m
    with pytest.warns(QuadMjWarning, match=lifted):
        res = run(model=str(scene), overrides=["sim.duration=0.05"])
    dz = res.config.trajectory.offset[2]
    assert dz > 1.0 and res.log["pos"][0, 2] == pytest.approx(dz)
    rc = main(["run", "--model", str(scene), "--set", "sim.duration=0.05", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0 and len(err) == 1 and err[0].startswith("quad-mj: warning: ") and "'floor'" in err[0], err
    (tmp_path / "alone").mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("error", QuadMjWarning)  # no floor: nothing to touch, no warning
        run(model=str(_bumper_quad(tmp_path / "alone", floor=False)), overrides=["sim.duration=0.05"])
    assert main(["inspect", str(scene)]) == 0
    out = capsys.readouterr().out
    assert "contacts   its geom 'bumper' can touch geom 'floor': batched runs fly one vehicle per model" in out


# ---------------------------------------------------------------------------- airframes that name nothing
def _unnamed_quad(tmp_path):
    """(named, unnamed): the paper quad's file, and the same with its free body and three of its actuators
    unnamed (MJCF allows it; many public models name neither), the fourth named ``actuator0``, the name
    quad-mj gives the first."""
    unnamed = [('<body name="quad" ', "<body "), ('<freejoint name="root"/>', "<freejoint/>"),
               *((f'<general name="rotor{i}" ', "<general ") for i in (1, 2, 3)),
               ('<general name="rotor4" ', '<general name="actuator0" ')]
    return paper_quad_variant(tmp_path / "named.xml"), paper_quad_variant(tmp_path / "unnamed.xml", *unnamed)


@pytest.mark.parametrize("more", [[], ["plant.motor_tau=0.02"]], ids=["ideal motors", "motor lag"])
def test_an_airframe_that_names_neither_its_body_nor_its_actuators_flies_as_the_named_one(tmp_path, more):
    """Bit for bit the named file's flight, alone and as lanes of one model (each lane finds its copies of the
    body and actuators by name: the unnamed ones get the names quad-mj shows them by)."""
    from quad_mj.sim.load import load_vehicle

    named, unnamed = _unnamed_quad(tmp_path)
    cfgs = {p: _bumper_cfgs(p, 2, *more) for p in (named, unnamed)}
    af = load_vehicle(cfgs[unnamed][0]).airframe
    assert af.body_name == "body1"
    assert [r.name for r in af.rotors] == ["actuator0_", "actuator1", "actuator2", "actuator0"]
    batch = BatchSimulation(cfgs[unnamed]).run()
    for c, cu, lb in zip(cfgs[named], cfgs[unnamed], batch):
        solo, as_named = Simulation(cu).run(), Simulation(c).run()
        assert _same(solo, lb) and solo["status"] == "completed"
        assert list(solo["actuator_names"]) == [r.name for r in af.rotors]
        solo["actuator_names"] = as_named["actuator_names"]  # (the one difference)
        assert _same(as_named, solo)
