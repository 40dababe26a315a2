"""The realistic-plant config sections (wind, drag, sensors, controller.nominal, plant.com_offset):
off by default, every key reachable by ``--set`` and by a sweep, every bad value one ConfigError
naming the key; and the model mismatch they set up (nominal airframe, CoM offset in the plant)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from quad_mj.apps.cli import main
from quad_mj.config import load_config
from quad_mj.errors import ConfigError
from quad_mj.studies.sweeps import expand, parse_sweep
from quad_mj.vehicle.airframe import airframe_from_model, apply_com_offset, apply_mismatch
from quad_mj.vehicle.mjcf import load_model


def test_every_new_section_is_off_by_default():
    cfg = load_config()
    assert not cfg.wind.enabled and not cfg.drag.enabled and not cfg.sensors.enabled
    assert (cfg.controller.nominal.mass_scale, cfg.controller.nominal.inertia_scale) == (1.0, 1.0)
    assert cfg.plant.com_offset == [0.0, 0.0, 0.0] and cfg.sim.seed == 0


@pytest.mark.parametrize(("override", "get", "value"), [
    ("wind.speed=3", lambda c: c.wind.speed, 3.0),
    ("wind.direction_deg=90", lambda c: c.wind.direction_deg, 90.0),
    ("wind.turbulence=moderate", lambda c: c.wind.turbulence, "moderate"),
    ("wind.gusts[0].amplitude=6", lambda c: c.wind.gusts[0].amplitude, 6.0),
    ("wind.gusts=[{time: 2, duration: 0.5}]", lambda c: (c.wind.gusts[0].time, c.wind.gusts[0].duration), (2.0, 0.5)),
    ("drag.body=true", lambda c: c.drag.body, True),
    ("drag.rotor=true", lambda c: c.drag.rotor, True),
    ("drag.rotor_coef=0.03", lambda c: c.drag.rotor_coef, 0.03),
    ("drag.density=1.1", lambda c: c.drag.density, 1.1),
    ("drag.viscosity=2e-5", lambda c: c.drag.viscosity, 2e-5),
    ("sensors.preset=onboard", lambda c: c.sensors.levels()["pos_std"], 0.02),
    ("sensors.delay_ticks=5", lambda c: c.sensors.delay_ticks, 5),
    ("controller.nominal.mass_scale=1.3", lambda c: c.controller.nominal.mass_scale, 1.3),
    ("controller.nominal.inertia_scale=0.7", lambda c: c.controller.nominal.inertia_scale, 0.7),
    ("plant.com_offset=[0.01, -0.02, 0.005]", lambda c: c.plant.com_offset, [0.01, -0.02, 0.005]),
    ("sim.seed=12345", lambda c: c.sim.seed, 12345),
])
def test_every_key_is_reachable_by_set(override, get, value):
    extra = ["drag.rotor=true"] if override.startswith("wind.") else []  # wind acts through drag
    assert get(load_config(overrides=[override, *extra])) == value


def test_wind_without_drag_is_refused_naming_both_sections():
    with pytest.raises(ConfigError, match=r"^--set: wind: the air acts on the vehicle only through drag: set "
                                          r"drag\.rotor and/or drag\.body to true"):
        load_config(overrides=["wind.speed=3"])
    assert load_config(overrides=["wind.speed=3", "drag.body=true"]).wind.speed == 3.0


@pytest.mark.parametrize(("override", "message"), [
    ("wind.speed=-1", "wind.speed: must be >= 0 m/s"),
    ("wind.turbulence=strong", "wind.turbulence: must be one of none, light, moderate, severe"),
    ("wind.gusts[0].duration=0", "wind.gusts[0].duration: must be > 0 s"),
    ("wind.gusts[0].shape=square", "wind.gusts[0].shape: must be 'one_minus_cosine' or 'ramp_hold'"),
    ("wind.gusts[0].durtion=1", "wind.gusts[0].durtion: unknown key (did you mean 'wind.gusts[0].duration'?)"),
    ("wind.gusts[1].amplitude=2", "--set wind.gusts[1].amplitude: 'gusts' has 0 entries"),
    ("drag.density=0", "drag.density: must be in (0, 2000] kg/m^3"),
    ("drag.viscosity=-1e-5", "drag.viscosity: must be in [0, 1] Pa s"),
    ("drag.rotor_coef=-0.1", "drag.rotor_coef: must be in [0, 10] s/m"),
    ("drag.body=maybe", "drag.body: expected true/false"),
    ("drag.bdy=true", "drag.bdy: unknown key (did you mean 'drag.body'?)"),
    ("sensors.preset=vicon", "sensors.preset: must be none, mocap, onboard or custom"),
    ("sensors.pos_std=0.1", "sensors.pos_std: is set, but preset 'none' fixes it"),
    ("sensors.delay_ticks=-1", "sensors.delay_ticks: must be in 0..1000"),
    ("sensors.delay_ticks=1.5", "sensors.delay_ticks: expected an integer"),
    ("controller.nominal.mass_scale=0", "controller.nominal.mass_scale: must be in [0.1, 10]"),
    ("controller.nominal.inertia_scale=20", "controller.nominal.inertia_scale: must be in [0.1, 10]"),
    ("controller.nominal.mass=1",
     "controller.nominal.mass: unknown key (did you mean 'controller.nominal.mass_scale'?)"),
    ("plant.com_offset=[0.01, 0]", "plant.com_offset: needs 3 values"),
    ("plant.com_offset=[0, 0, 2]", "plant.com_offset: each component must be within +-1 m"),
    ("sim.seed=-3", "sim.seed: must be an integer >= 0"),
    ("sim.seed=0.5", "sim.seed: expected an integer"),
])
def test_bad_values_name_the_key_on_one_line(override, message):
    with pytest.raises(ConfigError) as ei:
        load_config(overrides=[override])
    assert message in str(ei.value) and "\n" not in str(ei.value)


def test_cli_refuses_a_bad_key_with_exit_2_and_writes_nothing(tmp_path, capsys):
    assert main(["run", "--quiet", "--out", str(tmp_path / "r"), "--set", "drag.density=-1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quad-mj: error: ") and "drag.density" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_a_list_entry_is_appended_at_index_len_and_then_edited():
    cfg = load_config(overrides=["wind.gusts[0].amplitude=4", "wind.gusts[0].time=2", "wind.gusts[1].vertical=1",
                                 "drag.rotor=true"])
    assert [(g.amplitude, g.time, g.vertical) for g in cfg.wind.gusts] == [(4.0, 2.0, 0.0), (3.0, 5.0, 1.0)]


def _spec(tmp_path: Path, **sections) -> list:
    return expand(parse_sweep({"base": "paper", "set": {"sim.duration": 1.0, "drag.rotor": True}, **sections},
                              str(tmp_path / "s.yaml")))


def test_the_new_keys_sweep_and_randomize(tmp_path):
    runs = _spec(tmp_path, grid={"wind.speed": [0.0, 3.0], "sensors.preset": ["none", "mocap"]}, random={
        "samples": 3, "seed": 7, "params": {
            "controller.nominal.mass_scale": {"uniform": [0.7, 1.3]},
            "controller.nominal.inertia_scale": {"loguniform": [0.7, 1.3]},
            "plant.com_offset": {"uniform_vector": {"size": 3, "range": [-0.01, 0.01]}},
            "wind.gusts[0].amplitude": {"uniform": [0.0, 6.0]},
            "sensors.delay_ticks": {"choice": [0, 2, 5]},
            "sim.seed": {"integers": [0, 10**6]},
            "drag.body": {"choice": [True, False]},
        }})
    assert len(runs) == 2 * 2 * 3
    cfgs = [load_config(data=r.config) for r in runs]
    assert {c.wind.speed for c in cfgs} == {0.0, 3.0} and {c.sensors.preset for c in cfgs} == {"none", "mocap"}
    for c in cfgs:
        assert 0.7 <= c.controller.nominal.mass_scale <= 1.3 and 0.7 <= c.controller.nominal.inertia_scale <= 1.3
        assert len(c.plant.com_offset) == 3 and max(map(abs, c.plant.com_offset)) <= 0.01
        assert len(c.wind.gusts) == 1 and 0.0 <= c.wind.gusts[0].amplitude <= 6.0
        assert c.sensors.delay_ticks in (0, 2, 5)
        assert isinstance(c.sim.seed, int) and 0 <= c.sim.seed <= 10**6
    # the random draws differ between samples and repeat across the grid (paired)
    draws = [(c.controller.nominal.mass_scale, c.wind.gusts[0].amplitude) for c in cfgs]
    assert len(set(draws)) == 3


def test_integers_draws_cover_both_ends_and_round_trip():
    from quad_mj.studies.sweeps import Distribution

    d = Distribution("integers", 2.0, 4.0)
    rng = np.random.default_rng(0)
    draws = {d.sample(rng) for _ in range(200)}
    assert draws == {2, 3, 4} and all(isinstance(v, int) for v in draws)
    assert d.to_data() == {"integers": [2, 4]}


@pytest.mark.parametrize(("sections", "pieces"), [
    ({"grid": {"wind.speed": [1.0, -1.0]}}, ["s.yaml: grid: wind.speed: must be >= 0 m/s"]),
    ({"random": {"samples": 2, "params": {"controller.nominal.mass_scale": {"uniform": [0.0, 0.05]}}}},
     ["s.yaml: random.params: controller.nominal.mass_scale: must be in [0.1, 10]"]),
    ({"random": {"samples": 1, "params": {"sim.seed": {"integers": [0.5, 3]}}}},
     ["s.yaml: random.params.sim.seed: integers: expected [lo, hi] (two integers, both included)"]),
    ({"random": {"samples": 1, "params": {"sim.seed": {"integers": [5, 3]}}}},
     ["s.yaml: random.params.sim.seed: integers: lo 5 > hi 3"]),
    ({"grid": {"wind.gusts": [[{"amplitude": 1.0}]]},
      "random": {"samples": 1, "params": {"wind.gusts[0].amplitude": {"uniform": [0.0, 1.0]}}}},
     ["random.params.wind.gusts[0].amplitude: overlaps 'wind.gusts' in grid"]),
])
def test_bad_sweeps_of_the_new_keys_name_the_section_and_key(tmp_path, sections, pieces):
    with pytest.raises(ConfigError) as ei:
        _spec(tmp_path, **sections)
    for p in pieces:
        assert p in str(ei.value)


# ---------------------------------------------------------------------------- model mismatch
def test_nominal_airframe_scales_mass_and_inertia_only(paper_airframe):
    af = paper_airframe
    assert af.nominal() is af
    n = af.nominal(1.2, 0.8)
    assert n.mass == pytest.approx(1.2 * af.mass) and np.allclose(n.inertia, 0.8 * af.inertia, rtol=1e-15)
    assert np.array_equal(n.alloc, af.alloc) and np.array_equal(n.com_offset, af.com_offset)
    assert n.weight == pytest.approx(1.2 * af.weight) and af.mass == pytest.approx(0.468)  # the original kept


def test_no_mismatch_leaves_the_model_alone(paper_xml, paper_airframe):
    m = load_model(paper_xml)
    before = m.body_ipos.copy()
    plant, ctrl = apply_mismatch(m, paper_airframe)
    assert plant is paper_airframe and ctrl is paper_airframe and np.array_equal(m.body_ipos, before)


def test_com_offset_moves_the_plant_only(paper_xml):
    m = load_model(paper_xml)
    af = airframe_from_model(m, str(paper_xml))
    off = np.array([0.02, -0.01, 0.005])
    plant, ctrl = apply_mismatch(m, af, 1.1, 0.9, off)
    np.testing.assert_allclose(m.body_ipos[af.body_id], off, atol=1e-15)
    np.testing.assert_allclose(plant.com_offset, af.com_offset + off, atol=1e-15)
    np.testing.assert_array_equal(ctrl.com_offset, af.com_offset)  # the controller is not told
    assert ctrl.mass == pytest.approx(1.1 * af.mass) and plant.mass == pytest.approx(af.mass)
    # moment arms from the true CoM: roll row -= off_y * thrust, pitch row += off_x * thrust
    np.testing.assert_allclose(plant.alloc[1], af.alloc[1] - off[1] * af.alloc[0], atol=1e-12)
    np.testing.assert_allclose(plant.alloc[2], af.alloc[2] + off[0] * af.alloc[0], atol=1e-12)
    np.testing.assert_array_equal(ctrl.alloc, af.alloc)


def test_the_nominal_hover_command_tips_the_offset_plant_by_offset_x_weight(paper_xml):
    """Through MuJoCo: equal thrusts (the controller's hover) about a CoM moved by c give the torque
    -c x (0, 0, U), the plant's own hover gives none."""
    m = load_model(paper_xml)
    af = airframe_from_model(m, str(paper_xml))
    off = np.array([0.01, 0.02, 0.0])
    plant, ctrl = apply_mismatch(m, af, com_offset=off)
    d = mujoco.MjData(m)
    d.qpos[3] = 1.0
    I = np.diag(plant.inertia)
    d.ctrl[:] = ctrl.hover_command
    mujoco.mj_forward(m, d)
    torque = -np.cross(off, [0.0, 0.0, ctrl.hover_command.sum()])
    np.testing.assert_allclose(d.qacc[3:6], torque / I, rtol=1e-9, atol=1e-12)
    d.ctrl[:] = plant.hover_command
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc[3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(d.qacc[2], 0.0, atol=1e-9)


def test_a_com_offset_that_cannot_hover_is_a_config_error_and_restores_the_model(paper_xml):
    m = load_model(paper_xml)
    af = airframe_from_model(m, str(paper_xml))
    with pytest.raises(ConfigError, match=r"^plant\.com_offset: \[0\.0, 0\.24, 0\.0\] m: actuators: thrust range "
                                          r"cannot hover"):
        apply_mismatch(m, af, com_offset=[0.0, 0.24, 0.0])
    np.testing.assert_array_equal(m.body_ipos[af.body_id], 0.0)


def test_apply_com_offset_adds_in_the_body_frame(paper_xml):
    m = load_model(paper_xml)
    apply_com_offset(m, 1, [0.01, 0.0, 0.0])
    apply_com_offset(m, 1, np.array([0.0, 0.0, -0.02]))
    np.testing.assert_allclose(m.body_ipos[1], [0.01, 0.0, -0.02], atol=1e-15)


def test_a_dumped_config_with_every_section_loads_back_equal(tmp_path):
    from quad_mj.config import dump_config

    cfg = load_config(overrides=["wind.speed=3", "wind.turbulence=light", "wind.gusts[0].amplitude=2",
                                 "wind.gusts[1].shape=ramp_hold", "drag.body=true", "drag.rotor_coef=0.03",
                                 "sensors.preset=custom", "sensors.att_std=0.01", "sensors.delay_ticks=3",
                                 "controller.nominal.mass_scale=0.8", "plant.com_offset=[0.0, 0.01, 0.0]",
                                 "sim.seed=99"])
    p = tmp_path / "c.yaml"
    p.write_text(dump_config(cfg))
    assert load_config(p) == cfg


def test_rotor_drag_on_an_airframe_without_a_coefficient_exits_2_naming_the_file(tmp_path, capsys):
    from conftest import quad_mjcf

    xml = tmp_path / "bare.xml"
    xml.write_text(quad_mjcf())
    args = ["run", "--quiet", "--out", str(tmp_path / "r"), "--model", str(xml), "--set", "drag.rotor=true",
            "--set", "sim.duration=0.1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err == (f"quad-mj: error: {xml}: drag.rotor: the model has no custom numeric 'quad_mj/rotor_drag' "
                   "(set drag.rotor_coef, s/m)\n")
    assert not (tmp_path / "r").exists()
    assert main([*args, "--set", "drag.rotor_coef=0.05"]) == 0


def test_a_huge_list_index_is_one_line_naming_the_key(tmp_path, capsys):
    from quad_mj.apps.cli import main

    big = "9" * 5000  # past Python's int-from-str limit (4300 digits): was a ValueError traceback
    assert main(["run", "--out", str(tmp_path / "r"), "--set", f"wind.gusts[{big}].amplitude=1"]) == 2
    err = capsys.readouterr().err
    assert err == ("quad-mj: error: --set wind.gusts[<5000 digits>].amplitude: 'gusts' has 0 entries; "
                   "index of 5000 digits is past the end (index 0 adds one)\n")
    assert not (tmp_path / "r").exists()


def test_a_sweep_key_longer_than_yaml_allows_is_named(tmp_path, capsys):
    from quad_mj.apps.cli import main

    key = f"wind.gusts[{'9' * 5000}].amplitude"
    spec = tmp_path / "s.yaml"
    spec.write_text(f"set:\n  sim.duration: 0.2\ngrid:\n  {key}: [1.0, 2.0]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"quad-mj: error: {spec}: line 4: ")
    assert f"a key of {len(key)} characters ('wind.gusts[9999" in err and "YAML allows at most 1024" in err
    assert not (tmp_path / "o").exists()
