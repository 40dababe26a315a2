"""The configuration: the bundled paper.yaml holds the paper's numbers, overrides apply,
every bad value is a ConfigError naming its dotted key (with a suggestion for typos),
and a dumped config loads back equal."""

from __future__ import annotations

import math
import re

import pytest
import yaml

from quad_mj.config import Config, dump_config, load_config, parse_overrides
from quad_mj.errors import ConfigError


def test_bundled_config_is_the_paper_scenario():
    cfg = load_config()
    assert isinstance(cfg, Config)
    assert cfg.sim.duration == 20.0 and cfg.sim.physics_hz == 1000.0
    assert cfg.controller.name == "gftsm_rbf"
    a, p = cfg.controller.attitude, cfg.controller.position
    assert (a.alpha, a.beta, a.q, a.r, a.lam, a.eta) == (8.2, 2.5, 3.5, 7.5, 20.0, 14.5)  # the paper's set 2
    assert (p.alpha, p.q, p.r, p.lam, p.eta) == (4.5, 3.0, 7.0, 10.0, 10.5)  # set 1
    assert cfg.disturbance.amplitude == [0.2, 0.2, 0.2, 0.06, 0.06, 0.06]
    assert cfg.disturbance.omega == [4.0] * 6
    assert cfg.disturbance.phase[3:] == [pytest.approx(math.pi / 2)] * 3
    md = cfg.events.mass_drop
    assert (md.enabled, md.time, md.fraction) == (True, 7.0, 0.3)
    assert cfg.controller.rbf.centers == [-2.6, -1.2, 0.0, 1.2, 2.6]


def test_overrides_apply():
    cfg = load_config(overrides=["sim.duration=3.5", "controller.name=gftsm", "controller.rbf.sigma=0.2",
                                 "disturbance.amplitude=[0, 0, 0, 0.1, 0.1, 0.1]", "sim.integrator=rk4",
                                 "events.mass_drop.enabled=false", "model.body=quad"])
    assert cfg.sim.duration == 3.5 and isinstance(cfg.sim.duration, float)
    assert cfg.controller.name == "gftsm"
    assert cfg.controller.rbf.sigma == 0.2
    assert cfg.disturbance.amplitude == [0.0, 0.0, 0.0, 0.1, 0.1, 0.1]
    assert cfg.sim.integrator == "rk4"
    assert cfg.events.mass_drop.enabled is False
    assert cfg.model.body == "quad"
    # untouched keys keep the file's values
    assert cfg.controller.attitude.alpha == 8.2
    # (key, value) pairs work as well as strings
    assert load_config(overrides=[("sim.duration", 2.0)]).sim.duration == 2.0


def test_overrides_on_data_and_data_alone():
    cfg = load_config(data={"sim": {"duration": 1.0}}, overrides=["sim.physics_hz=500", "sim.control_hz=250"])
    assert (cfg.sim.duration, cfg.sim.physics_hz, cfg.sim.substeps) == (1.0, 500.0, 2)
    assert cfg.controller.name == "gftsm_rbf"  # defaults of the schema
    assert load_config(data={}) == Config()


def test_parse_overrides():
    assert parse_overrides(["a.b=1", "c=x=y", "d=[1, 2]", "e=", "f=true", "g=null"]) == [
        ("a.b", 1), ("c", "x=y"), ("d", [1, 2]), ("e", ""), ("f", True), ("g", None)]


BAD = [
    (["controler.name=gftsm"], "controler", r"unknown key \(did you mean 'controller'\?\)"),
    (["controller.rbf.sigmaa=1"], "controller.rbf.sigmaa", r"unknown key \(did you mean 'controller\.rbf\.sigma'\?\)"),
    (["sim.duration=fast"], "sim.duration", "expected a number, got 'fast'"),
    (["sim.duration=-1"], "sim.duration", "must be > 0"),
    (["sim.duration=true"], "sim.duration", "expected a number"),
    (["events.mass_drop.fraction=1.5"], "events.mass_drop.fraction", r"must be in \[0, 1\)"),
    (["controller.rbf.sigma=0"], "controller.rbf.sigma", r"must be in \[1e-6, 1e6\]"),
    (["disturbance.amplitude=[0.2, 0.2]"], "disturbance.amplitude", "needs 6 values"),
    (["disturbance.amplitude=0.2"], "disturbance.amplitude", "expected a list"),
    (["controller.name=gftsm_rfb"], "controller.name",
     r"unknown controller 'gftsm_rfb' \(did you mean 'gftsm_rbf'\?\)"),
    (["sim.integrator=rk5"], "sim.integrator", "'rk5' is not one of euler, rk4"),
    (["sim.control_hz=300"], "sim.control_hz", "integer divisor"),
    (["sim.log_every=1.5"], "sim.log_every", "expected an integer"),
    (["sim.box_max=[1, 2]"], "sim.box_max", "needs 3 values"),
    (["sim.initial_position=[0, 0, 60]"], "sim.initial_position", "beyond verdict.diverge_error = 50 m"),
    (["sim.box_max=[1, 1, 1]", "sim.initial_position=[0, 0, 2]"], "sim.initial_position", "inside the world box"),
    (["controller.position.q=9"], "controller.position.q", "need 0 < q < r"),
    (["controller.attitude.lam=0"], "controller.attitude.lam", r"must be in \(0, 1e\+06\]"),
    (["controller.limits.max_tilt_deg=95"], "controller.limits.max_tilt_deg", r"must be in \(0, 90\)"),
    (["controller.attitude_filter.omega=0"], "controller.attitude_filter.omega", r"must be in \(0, 1e6\] rad/s"),
    (["controller.gftsm.eps=0"], "controller.gftsm.eps", r"must be in \(0, 1000\]"),
    (["controller.module=no_such_module_xyz"], "controller.module", "cannot import 'no_such_module_xyz'"),
    (["controller.params.gain=1"], "controller.params", "takes no params"),
    (["sim=3"], "sim", "expected a mapping"),
    (["sim.duration.x=3"], "sim.duration.x", "'duration' is a value, not a section"),
]


@pytest.mark.parametrize("overrides, key, message", BAD, ids=[b[1] + ":" + b[0][0] for b in BAD])
def test_bad_config_names_the_key(overrides, key, message):
    """The message names the exact dotted key (message: a regex of the rest)."""
    with pytest.raises(ConfigError, match=re.escape(key) + ": .*" + message):
        load_config(overrides=overrides)


@pytest.mark.parametrize("data, key", [
    ({"controler": {}}, "controler"),
    ({"sim": {"duration": "fast"}}, "sim.duration"),
    ({"controller": {"rbf": {"sigmaa": 1}}}, "controller.rbf.sigmaa"),
    ({"disturbance": {"phase": [0.0] * 5}}, "disturbance.phase"),
    ({"events": {"mass_drop": {"time": -1.0}}}, "events.mass_drop.time"),
])
def test_bad_data_names_the_key(data, key):
    with pytest.raises(ConfigError, match=r"^" + re.escape(key) + ":"):
        load_config(data=data)


def test_typo_without_a_close_match_lists_the_valid_keys():
    with pytest.raises(ConfigError, match=r"sim\.zzzz: unknown key \(valid keys: .*duration"):
        load_config(overrides=["sim.zzzz=1"])


def test_set_without_equals():
    with pytest.raises(ConfigError, match=r"--set sim\.duration: expected dotted\.key=value"):
        parse_overrides(["sim.duration"])
    with pytest.raises(ConfigError, match=r"sim\.duration"):
        load_config(overrides=["sim.duration"])


def test_empty_key_segment():
    with pytest.raises(ConfigError, match=r"sim\.\.duration: empty key segment"):
        load_config(overrides=["sim..duration=1"])


def test_bad_yaml_names_file_and_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("sim:\n  duration: 1.0\n  box_max: [1, 2\nmodel:\n  path: paper_quad\n")
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r": line \d+: not valid YAML"):
        load_config(p)


def test_yaml_top_level_must_be_a_mapping(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("- sim\n- model\n")
    with pytest.raises(ConfigError, match=re.escape(str(p)) + ": the top level must be a mapping"):
        load_config(p)


def test_missing_config_file(tmp_path):
    p = tmp_path / "missing.yaml"
    with pytest.raises(ConfigError, match=r"config: no such file '" + re.escape(str(p)) + "'"):
        load_config(p)


def test_errors_from_a_file_are_prefixed_with_the_file(tmp_path):
    p = tmp_path / "typo.yaml"
    p.write_text("sim:\n  duraton: 1.0\n")
    msg = r": sim\.duraton: unknown key \(did you mean 'sim\.duration'\?\)"
    with pytest.raises(ConfigError, match=re.escape(str(p)) + msg):
        load_config(p)


def test_empty_mapping_gives_the_defaults(tmp_path):
    p = tmp_path / "empty.yaml"
    p.write_text("{}\n")  # (an empty file is refused: tests/system/test_reliability.py)
    assert load_config(p) == Config()


def test_a_config_files_relative_model_path_is_taken_from_its_folder(tmp_path, monkeypatch):
    """As a sweep's base: is; a path not there is left for the working directory (as before)."""
    from quad_mj.paths import models_dir

    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "q.xml").write_text((models_dir() / "paper_quad" / "quad.xml").read_text())
    (tmp_path / "cfg").mkdir()
    p = tmp_path / "cfg" / "mine.yaml"
    p.write_text("model:\n  path: ../models/q.xml\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert load_config(p).model.path == str(tmp_path / "models" / "q.xml")
    (elsewhere / "here.xml").write_text("<mujoco/>")
    p.write_text("model:\n  path: here.xml\n")  # not beside the file: the working directory's
    assert load_config(p).model.path == "here.xml"
    p.write_text("model:\n  path: paper_quad\n")  # a bundled name stays a name
    assert load_config(p).model.path == "paper_quad"


def test_bundled_config_by_name():
    assert load_config("paper") == load_config()
    assert load_config("paper.yaml") == load_config()


def test_dump_then_load_round_trips(tmp_path):
    cfg = load_config(overrides=["sim.duration=3.5", "controller.name=gftsm", "controller.rbf.sigma=0.2",
                                 "model.body=quad", "disturbance.scale=0.5"])
    text = dump_config(cfg)
    assert load_config(data=yaml.safe_load(text)) == cfg
    p = tmp_path / "resolved.yaml"
    p.write_text(text)
    back = load_config(p)
    assert back == cfg
    assert dump_config(back) == text
    assert load_config(data=yaml.safe_load(dump_config(load_config()))) == load_config()


def test_a_parsed_file_is_parsed_once_and_never_shared(tmp_path):
    """yaml_load caches the parse of a text (sweeps load the same files for every run), but every
    caller gets its own copy: changing one config's data changes no later load."""
    from quad_mj.config import yaml_load

    a = yaml_load("sim: {duration: 3.0, box_max: [1.0, 2.0, 3.0]}")
    a["sim"]["box_max"][0] = 99.0
    a["sim"]["duration"] = 7.0
    assert yaml_load("sim: {duration: 3.0, box_max: [1.0, 2.0, 3.0]}") == {"sim": {"duration": 3.0,
                                                                                  "box_max": [1.0, 2.0, 3.0]}}
    p = tmp_path / "c.yaml"
    p.write_text("sim: {duration: 2.5}\n")
    assert load_config(p).sim.duration == 2.5
    p.write_text("sim: {duration: 4.5}\n")  # a changed file is read again: the cache is keyed on the text
    assert load_config(p).sim.duration == 4.5
    with pytest.raises(ConfigError, match="duplicate key"):
        p.write_text("sim: {duration: 1.0}\nsim: {duration: 2.0}\n")
        load_config(p)


# ------------------------------------------------------------- libyaml and PyYAML, the same
def _shipped_yaml() -> list:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    files = sorted([*root.glob("configs/**/*.yaml"), *root.glob("tests/**/*.yaml"), *root.glob("docs/**/*.yaml")])
    assert len(files) > 15, files  # (the configs, the sweeps, the tests' data)
    return files


def _same(a, b) -> bool:
    """Equal values of equal types, in the same key order (1 == 1.0 == True would pass ==)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(map(_same, a, b))
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.skipif(not hasattr(yaml, "CSafeLoader"), reason="PyYAML without libyaml")
def test_libyaml_reads_every_shipped_file_as_the_pure_python_loader_does():
    """Configs are read by libyaml's parser under quad-mj's own rules (duplicate keys, every float
    form): the values, their types and their order are those of the pure-Python loader."""
    from quad_mj import config as C

    for f in _shipped_yaml():
        text = f.read_text(encoding="utf-8")
        assert _same(yaml.load(text, Loader=C._CLoader), yaml.load(text, Loader=C._Loader)), f  # noqa: S506
    rules = "a: 1e-3\nb: 2E6\nc: 0x1F\nd: .inf\ne: yes\nf: ~\ng: &g [1, 2]\nh: *g\n"
    assert _same(yaml.load(rules, Loader=C._CLoader), yaml.load(rules, Loader=C._Loader))  # noqa: S506
    assert yaml.load(rules, Loader=C._CLoader)["a"] == 1e-3  # noqa: S506
    with pytest.raises(yaml.YAMLError, match="duplicate key"):
        yaml.load("a: 1\na: 2\n", Loader=C._CLoader)  # noqa: S506


@pytest.mark.skipif(not hasattr(yaml, "CSafeDumper"), reason="PyYAML without libyaml")
@pytest.mark.parametrize("absolute", [False, True])
def test_libyaml_writes_every_bundled_config_as_pyyaml_does(absolute):
    """A run folder's config.yaml is the same text with and without libyaml."""
    from pathlib import Path

    from quad_mj.config import absolute_paths

    for f in sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.yaml")):
        d = load_config(f).to_dict()
        d = absolute_paths(d) if absolute else d
        assert dump_config(load_config(f), absolute=absolute) == yaml.safe_dump(d, sort_keys=False), f


def test_what_libyaml_refuses_is_reported_as_pyyaml_words_it(tmp_path, monkeypatch):
    """A document libyaml refuses is read again by the pure-Python loader, whose error is the one
    users have always seen: libyaml's own limit of 1000 levels of nesting reads "nested too deeply"
    (above), an undefined alias names the alias."""
    p = tmp_path / "bad.yaml"
    p.write_text("sim: {duration: *nowhere}\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert "found undefined alias 'nowhere'" in str(e.value), e.value
    import quad_mj.config as C

    C._parse.cache_clear()
    with_libyaml = load_config("robust")
    monkeypatch.setattr(C, "_CParser", None)  # PyYAML without libyaml: the same config
    C._parse.cache_clear()
    assert load_config("robust") == with_libyaml
    C._parse.cache_clear()


# ---------------------------------------------------------------------------- hostile YAML
def _bomb(levels: int) -> str:
    lines = ["a: &a [1, 2]"]
    for k in range(1, levels):
        prev, cur = chr(ord("a") + k - 1), chr(ord("a") + k)
        lines.append(f"{cur}: &{cur} [{', '.join([f'*{prev}'] * 9)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(("text", "why"), [
    (_bomb(7), "the document expands to more than 100,000 values (aliases repeated within aliases)"),
    ("sim: {initial_position: &a [*a]}\n", "an alias refers to a value that contains it"),
    ("sim: &a {x: *a}\n", "an alias refers to a value that contains it"),
    ("sim: {initial_position: " + "[" * 5000 + "]" * 5000 + "}\n", "nested too deeply"),
])
def test_hostile_yaml_is_refused_in_one_line_naming_the_file(tmp_path, text, why):
    p = tmp_path / "hostile.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}") and "not valid YAML" in msg and why in msg and "\n" not in msg, msg


def test_a_long_plain_list_is_refused_as_too_many_values_not_as_aliases(tmp_path, monkeypatch):
    # a 300k-value list (no alias) was refused after 19 s as "aliases repeated within aliases";
    # the limit lowered here so that the test reads 3,000 values, not 300,000
    import quad_mj.config as C

    monkeypatch.setattr(C, "MAX_YAML_VALUES", 1000)
    p = tmp_path / "long.yaml"
    p.write_text("sim: {initial_position: [" + ", ".join(["0"] * 3000) + "]}\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == f"{p}: line 1: not valid YAML (the document holds more than 1,000 values)"


def test_a_dict_that_contains_itself_is_refused():
    d: dict = {}
    d["sim"] = d
    with pytest.raises(ConfigError, match="the value contains itself"):
        load_config(data=d)


@pytest.mark.parametrize(("setting", "why"), [
    ("controller.attitude_filter.omega=1e300", "must be in (0, 1e6] rad/s"),  # was an OverflowError in expm
    ("controller.rbf.sigma=1e-300", "must be in [1e-6, 1e6]"),  # was a ZeroDivisionError
    ("trajectory.helix.omega=1e300", "must be finite and within +-1e+06"),  # NaN references, status completed
    ("trajectory.hover.position=[0, 0, 1e300]", "must be finite and within +-1e+06"),
    ("trajectory.step.duration=1e-300", "must be 0 or >= 1e-06 s"),
    ("trajectory.waypoints.segment_time=1e-300", "must be >= 1e-06 s"),
    # controller gains: 1e300 was accepted and flown
    *((f"controller.{loop}.{k}=1e300", "must be in ") for loop in ("position", "attitude")
      for k in ("alpha", "beta", "lam", "delta", "eta", "linear_zone", "r")),
    ("controller.gftsm.k_position=1e300", "must be in [0, 1e+06]"),
    ("controller.gftsm.eps=1e300", "must be in (0, 1000]"),
    ("controller.rbf.w_max=1e300", "must be in [0, 1e+06]"),
    ("controller.rbf.leakage=1e300", "must be in [0, 1e+06]"),
    ("controller.rbf.eta_scale=1e300", "must be in (0, 1e+06]"),
    ("controller.rbf.centers=[0, 1e300]", "must be finite and within +-1e+06"),
    ("controller.rbf.input_scale=[1, 1e300]", "must be finite and within +-1e+06"),
])
def test_absurd_values_are_refused_naming_the_key(setting, why):
    key = setting.split("=")[0].split("[")[0]
    with pytest.raises(ConfigError) as e:
        load_config(overrides=[setting])
    assert str(e.value).startswith(f"--set: {key}") and why in str(e.value), str(e.value)


@pytest.mark.parametrize("name, key", [("pid", "vel_p"), ("pid", "rate_i"), ("se3", "k_R"), ("se3", "k_x")])
def test_baseline_gains_have_a_usable_range(name, key):
    with pytest.raises(ConfigError) as e:
        load_config(overrides=[f"controller.name={name}", f"controller.params.{key}=[1, 1, 1e300]"])
    assert str(e.value).startswith(f"--set: controller.params.{key}") and "<= 1e+06" in str(e.value), str(e.value)


@pytest.mark.parametrize("code, why", [("import sys\nsys.exit(3)\n", "SystemExit: 3"),
                                       ("raise KeyboardInterrupt\n", None)])
def test_a_controller_module_that_exits_at_import_is_exit_2_naming_the_key(tmp_path, capsys, code, why):
    from quad_mj.apps.cli import main

    mod = tmp_path / "quits.py"
    mod.write_text(code)
    if why is None:  # a real Ctrl-C while importing is still an interrupt
        with pytest.raises(KeyboardInterrupt):
            load_config(overrides=[f"controller.module={mod}"])
        return
    assert main(["run", "--out", str(tmp_path / "r"), "--set", f"controller.module={mod}"]) == 2
    err = capsys.readouterr().err
    assert err == f"quad-mj: error: --set: controller.module: cannot import '{mod}': {why} (the module exited)\n"
    assert not (tmp_path / "r").exists()


def test_a_fifo_given_as_a_config_or_a_sweep_file_is_refused_not_read(tmp_path) -> None:
    """A FIFO would block the read for ever (``quad-mj sweep FIFO`` hung; ``run`` refused it already):
    one line naming it, exit 2, nothing written."""
    import os
    import subprocess
    import sys

    from quad_mj.config import read_yaml

    fifo = tmp_path / "spec.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match=re.escape(f"{fifo}: is a FIFO, not a YAML file")):
        read_yaml(fifo)
    with pytest.raises(ConfigError, match="is a folder, not a YAML file"):
        read_yaml(tmp_path)
    out = subprocess.run([sys.executable, "-m", "quad_mj.apps.cli", "sweep", str(fifo), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr == f"quad-mj: error: {fifo}: is a FIFO, not a YAML file\n"
    assert not (tmp_path / "o").exists()
