"""The Python API (docs/api.md): the page's examples run as written, and the API and the CLI
give the same results and the same errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quad_mj
from quad_mj.apps.cli import main

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "api.md"
SHORT = {"sim.duration": 2.0, "events.mass_drop.time": 1.0}


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_the_examples_of_docs_api_run_in_order(tmp_path, monkeypatch):
    pytest.importorskip("pandas")
    monkeypatch.chdir(tmp_path)
    blocks = _blocks()
    assert len(blocks) >= 6
    ns: dict = {}
    for i, code in enumerate(blocks):
        try:
            exec(compile(code, f"{DOC.name}, python block {i + 1}", "exec"), ns)
        except Exception as e:  # name the block that failed
            raise AssertionError(f"{DOC.name} python block {i + 1} failed: {type(e).__name__}: {e}") from e


def test_every_public_name_is_documented_and_exported():
    text = DOC.read_text()
    for name in ("run", "compare", "sweep", "load_run", "make_config", "compute_metrics"):
        assert f"quad_mj.{name}(" in text, name
        assert callable(getattr(quad_mj, name))
    assert set(quad_mj.__all__) <= set(dir(quad_mj))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        quad_mj.nope  # noqa: B018


def test_import_is_light_and_the_version_comes_from_the_metadata():
    code = ("import sys, quad_mj; heavy = [m for m in ('mujoco', 'numba', 'numpy', 'yaml', 'matplotlib') "
            "if m in sys.modules]; print(heavy); print(quad_mj.__version__)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy, version = r.stdout.splitlines()
    assert heavy == "[]"
    from importlib.metadata import version as meta

    assert version == meta("quad-mj")
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert f'version = "{version}"' in pyproject
    assert not re.search(r"__version__\s*=\s*['\"]", (ROOT / "src/quad_mj/__init__.py").read_text())


def test_run_equals_the_cli_run_bit_for_bit(tmp_path):
    res = quad_mj.run(overrides=SHORT, out=tmp_path / "api", csv=True)
    args = ["run", "--quiet", "--csv", "--out", str(tmp_path / "cli")]
    for k, v in SHORT.items():
        args += ["--set", f"{k}={v}"]
    assert main(args) == 0
    cli = quad_mj.load_run(tmp_path / "cli")
    for k in ("t", "pos", "att", "thrust", "wrench", "mass"):
        assert np.array_equal(cli.log[k], res.log[k]), k
    assert cli.metrics == res.metrics
    api_files = {p.name: p.read_bytes() for p in (tmp_path / "api").iterdir()}
    cli_files = {p.name: p.read_bytes() for p in (tmp_path / "cli").iterdir()}
    assert api_files.keys() == cli_files.keys() == {"log.npz", "log.csv", "metrics.json", "config.yaml"}
    for name in ("log.csv", "metrics.json", "config.yaml"):
        assert api_files[name] == cli_files[name], name
    # without csv: log.npz alone holds the samples, and `quad-mj csv` writes the same log.csv from it later
    quad_mj.run(overrides=SHORT, out=tmp_path / "plain")
    assert {p.name for p in (tmp_path / "plain").iterdir()} == {"log.npz", "metrics.json", "config.yaml"}
    assert main(["csv", str(tmp_path / "plain")]) == 0
    assert (tmp_path / "plain" / "log.csv").read_bytes() == api_files["log.csv"]


def test_overrides_in_every_form_give_the_same_config():
    forms = [{"sim.duration": 2.5, "trajectory.kind": "hover"}, ["sim.duration=2.5", "trajectory.kind=hover"],
             [("sim.duration", 2.5), ("trajectory.kind", "hover")]]
    cfgs = [quad_mj.make_config(overrides=f).to_dict() for f in forms]
    assert cfgs[0] == cfgs[1] == cfgs[2]
    assert quad_mj.make_config(overrides="sim.duration=2.5").sim.duration == 2.5
    base = quad_mj.make_config("paper", controller="gftsm", model="x250")
    assert (base.controller.name, base.model.path) == ("gftsm", "x250")
    assert quad_mj.make_config(base).to_dict() == base.to_dict()  # a Config, copied
    assert quad_mj.make_config(base.to_dict(), overrides={"sim.seed": 3}).sim.seed == 3  # a dict


def test_numpy_numbers_and_arrays_are_taken_as_the_python_values():
    plain = quad_mj.make_config(overrides={"sim.duration": 1.0, "sim.log_every": 2,
                                           "sim.initial_position": [0.0, 0.0, 0.1], "drag.rotor": True})
    npv = quad_mj.make_config(overrides={"sim.duration": np.float32(1.0), "sim.log_every": np.int64(2),
                                         "sim.initial_position": np.array([0, 0, 0.1]), "drag.rotor": np.bool_(True)})
    assert npv.to_dict() == plain.to_dict()
    assert type(npv.sim.duration) is float and type(npv.sim.log_every) is int
    assert quad_mj.make_config({"sim": {"duration": np.float64(1.0)}}).sim.duration == 1.0
    with pytest.raises(quad_mj.ConfigError, match="sim.initial_position: needs 3 values"):
        quad_mj.make_config(overrides={"sim.initial_position": np.zeros(2)})


def test_a_config_changed_after_validation_is_validated_again_by_simulation():
    from quad_mj.sim.simulation import Simulation

    for key, value, piece in [("physics_hz", 0, "sim.physics_hz: must be in"),
                              ("log_every", 0, "sim.log_every: must be >= 1")]:
        cfg = quad_mj.make_config(overrides={"sim.duration": 0.2})
        setattr(cfg.sim, key, value)  # was a ZeroDivisionError
        with pytest.raises(quad_mj.ConfigError, match=re.escape(piece)):
            Simulation(cfg)


def test_a_sweep_s_runs_are_validated_once_by_the_expansion_and_not_again_by_their_runner(monkeypatch):
    """A sweep's Config reaches the runner as the expansion checked it (RunSpec.load), so the runner
    does not walk it again; a runner made from Configs by hand still does, each of them."""
    from quad_mj.sim import runner
    from quad_mj.sim.batch import BatchSimulation
    from quad_mj.studies import sweeps as sw
    from quad_mj.studies.rows import run_group

    walked = []
    real = runner.revalidate
    monkeypatch.setattr(runner, "revalidate", lambda c: (walked.append(c), real(c))[1])
    specs = sw.expand(sw.parse_sweep({"set": {"sim.duration": 0.2},
                                      "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}}))
    rows = run_group(specs)
    assert [r["status"] for r in rows] == ["completed"] * 2 and walked == []
    BatchSimulation([s.load() for s in specs])
    assert walked == [s.cfg for s in specs]


@pytest.mark.parametrize("kwargs, cli, message", [
    ({"overrides": {"controller.rbf.sigmaa": 1}}, ["--set", "controller.rbf.sigmaa=1"],
     "overrides: controller.rbf.sigmaa: unknown key (did you mean 'controller.rbf.sigma'?)"),
    ({"overrides": ["sim.duration"]}, ["--set", "sim.duration"], "overrides sim.duration: expected dotted.key=value"),
    ({"controller": "nope"}, ["--controller", "nope"], "controller.name"),
    ({"model": "no_such.xml"}, ["--model", "no_such.xml"], "no_such.xml"),
    ({"config": "no_such.yaml"}, ["no_such.yaml"], "no_such.yaml"),
])
def test_errors_are_the_cli_errors_as_exceptions(tmp_path, capsys, kwargs, cli, message):
    """The same one line, each naming what its caller wrote: an override is ``overrides`` in Python,
    ``--set`` on the command line."""
    with pytest.raises(quad_mj.QuadMjError) as ei:
        quad_mj.run(**kwargs, out=tmp_path / "api")
    assert isinstance(ei.value, ValueError)  # ConfigError and ModelError both are
    assert message in str(ei.value) and "\n" not in str(ei.value) and "--set" not in str(ei.value)
    assert main(["run", "--quiet", "--out", str(tmp_path / "cli"), *cli]) == 2
    assert capsys.readouterr().err == f"quad-mj: error: {re.sub('^overrides', '--set', str(ei.value))}\n"
    assert not (tmp_path / "api").exists() and not (tmp_path / "cli").exists()


def test_a_model_error_is_a_value_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='b'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(quad_mj.ModelError) as ei:
        quad_mj.run(model=bad)
    assert isinstance(ei.value, ValueError) and str(bad) in str(ei.value)


def test_save_refuses_a_folder_that_is_not_empty_and_writes_nothing(tmp_path):
    res = quad_mj.run(overrides={**SHORT, "sim.duration": 0.5, "events.mass_drop.time": 0.25})
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    with pytest.raises(quad_mj.QuadMjError, match="folder exists and is not empty"):
        res.save(tmp_path / "full")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]  # no staging folder left
    assert res.save(tmp_path / "new") == tmp_path / "new" and res.folder == tmp_path / "new"


def test_a_diverged_run_is_a_result(tmp_path):
    res = quad_mj.run(overrides={"sim.duration": 3.0, "sim.box_max": [50, 50, 0.3]})  # the helix climbs out
    assert res.status.startswith("diverged") and not res.completed
    assert res.metrics["diverged"] is True
    res.save(tmp_path / "d")
    assert quad_mj.load_run(tmp_path / "d").status == res.status
    assert json.loads((tmp_path / "d" / "metrics.json").read_text())["status"] == res.status


def test_to_dataframe_without_pandas_says_how_to_get_it(monkeypatch):
    res = quad_mj.run(overrides={"sim.duration": 0.2})
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas -> ImportError
    with pytest.raises(ImportError, match="pip install pandas"):
        res.to_dataframe()


@pytest.mark.slow
def test_compare_writes_what_the_cli_writes(tmp_path, monkeypatch):
    # pytest run from a clone in a folder named quad-mj (git clone's default): argv[0] is
    # <clone>/.venv/.../pytest/__main__.py; neither report may take pytest's arguments for its own
    monkeypatch.setattr(sys, "argv", [str(tmp_path / "quad-mj/.venv/lib/pytest/__main__.py"), "-q", "--durations=15"])
    # each figure is built but not rendered (18 renders were most of this test's time): which files
    # both write is compared here, their pictures are looked at in test_compare.py and test_results.py
    from quad_mj.analysis import figures
    from quad_mj.analysis.results import write_bytes

    monkeypatch.setattr(figures, "save_figure", lambda fig, path: write_bytes(path, b"unrendered") or path)
    over = {**SHORT, "sim.duration": 1.5}
    cmp = quad_mj.compare(overrides=over, out=tmp_path / "api", csv=True)
    args = ["compare", "--quiet", "--csv", "--out", str(tmp_path / "cli")]
    for k, v in over.items():
        args += ["--set", f"{k}={v}"]
    assert main(args) == 0
    api, cli = tmp_path / "api", tmp_path / "cli"
    assert sorted(p.name for p in api.iterdir()) == sorted(p.name for p in cli.iterdir())
    rep_api, rep_cli = (api / "report.md").read_text(), (cli / "report.md").read_text()
    cmd_api, cmd_cli = (re.search(r"^Command: `(.*)`$", r, re.M).group(1) for r in (rep_api, rep_cli))
    assert cmd_api == "quad_mj.compare(controllers=['gftsm_rbf', 'gftsm']) (Python API)"
    assert cmd_cli == "quad-mj " + " ".join(args)
    assert rep_api.replace(cmd_api, "") == rep_cli.replace(cmd_cli, "")
    assert len(cmp.figures) >= 5 and all(p.parent == api and p.is_file() for p in cmp.figures)
    for n in ("gftsm_rbf", "gftsm"):
        assert (api / n / "log.csv").read_bytes() == (cli / n / "log.csv").read_bytes()


def test_sweep_returns_the_rows_of_results_csv(tmp_path):
    from quad_mj.studies.sweeps import read_results

    spec = {"set": {"sim.duration": 1.0}, "grid": {"disturbance.scale": [0.5, 1.0]}}
    res = quad_mj.sweep(spec, out=tmp_path / "s", workers=1)
    assert res.rows == read_results(tmp_path / "s") and res.folder == tmp_path / "s"
    assert res.outcome.ran == 2 and res.outcome.counts["completed"] == 2
    again = quad_mj.sweep(spec, out=tmp_path / "s", resume=True, workers=1)
    assert again.outcome.ran == 0 and len(again) == 2
    tmp = quad_mj.sweep(spec, workers=2)  # no folder: rows only (in completion order)

    def strip(rows: list[dict]) -> list[dict]:
        return sorted(({k: v for k, v in r.items() if k != "wall_time_s"} for r in rows), key=lambda r: r["run_id"])

    assert tmp.folder is None and strip(tmp.rows) == strip(res.rows)


def test_sweep_errors_are_the_cli_errors(tmp_path):
    with pytest.raises(quad_mj.ConfigError, match="unknown top-level key 'gird'"):
        quad_mj.sweep({"gird": {}}, out=tmp_path / "x")
    with pytest.raises(quad_mj.QuadMjError, match="address: only with executor='ray'"):
        quad_mj.sweep({"set": {}}, out=tmp_path / "x", address="auto")
    assert not (tmp_path / "x").exists()


_SPEC = {"set": {"sim.duration": 0.2}}
_BAD_ARGUMENTS = [
    ("make_config", {"config": 5}, "config: expected a bundled config name or a YAML path (str or os.PathLike), "
                                   "a dict of sections or a Config, got 5"),
    ("make_config", {"config": "a\0b"}, "config: 'a\\x00b' contains a NUL character"),
    ("make_config", {"overrides": 5}, "overrides: expected a dict, a list of 'dotted.key=value' or (key, value), "
                                      "or one 'dotted.key=value' string, got 5"),
    ("make_config", {"model": 5}, "model: expected a bundled airframe name or an MJCF path (str or os.PathLike), "
                                  "got 5"),
    ("make_config", {"controller": 5}, "controller: expected a controller name (a str), got 5"),
    ("run", {"out": 5}, "out: expected a folder path (str or os.PathLike) or a RunFolder, got 5"),
    ("run", {"out": "a\0b"}, "out: 'a\\x00b' contains a NUL character"),
    ("run", {"progress": 5}, "progress: expected a callable or None, got 5"),
    ("compare", {"progress": 5}, "progress: expected a callable or None, got 5"),
    ("compare", {"controllers": 5}, "controllers: expected names (a list of str or one comma-separated str), got 5"),
    ("sweep", {"spec": 5}, "spec: expected a sweep file (str or os.PathLike), its content as a dict, or a SweepSpec, "
                           "got 5"),
    ("sweep", {"workers": "2"}, "workers: must be an integer in 1..4096, got '2'"),
    ("sweep", {"batch": "2"}, "batch: must be an integer >= 1, got '2'"),
    ("sweep", {"out": 5}, "out: expected a folder path (str or os.PathLike), got 5"),
    ("sweep", {"progress": 5}, "progress: expected a callable or None, got 5"),
    ("sweep", {"executor": 5},
     "executor: expected 'local', 'ray' or an executor object (quad_mj.studies.executors), got 5"),
]


@pytest.mark.parametrize("call, kwargs, message", _BAD_ARGUMENTS,
                         ids=[f"{c}({k}={v!r})" for c, kw, _ in _BAD_ARGUMENTS for k, v in kw.items()])
def test_arguments_of_the_wrong_type_are_one_line_errors_before_anything_flies(tmp_path, monkeypatch, call, kwargs,
                                                                                message):
    import quad_mj.api
    import quad_mj.studies.sweeps

    def fly(*args, **kw):
        raise AssertionError("flew before checking the arguments")

    monkeypatch.setattr(quad_mj.api, "_simulate", fly)
    monkeypatch.setattr(quad_mj.studies.sweeps, "execute", fly)
    monkeypatch.chdir(tmp_path)
    if call == "sweep":
        kwargs = {"spec": _SPEC, **kwargs}
    elif call != "make_config":
        kwargs = {"overrides": {"sim.duration": 0.2}, **kwargs}
    with pytest.raises(quad_mj.QuadMjError) as ei:
        getattr(quad_mj, call)(**kwargs)
    assert str(ei.value) == message
    assert not re.search(r"(^|\W)--[a-z]", message)  # it names the argument, never a CLI flag
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_load_run_reads_a_folder_with_only_log_csv_and_its_status(tmp_path):
    res = quad_mj.run(overrides={"sim.duration": 3.0, "sim.box_max": [50, 50, 0.3]}, out=tmp_path / "d", csv=True)
    (tmp_path / "d" / "log.npz").unlink()
    back = quad_mj.load_run(tmp_path / "d")
    assert back.status == res.status and back.status.startswith("diverged")
    assert np.array_equal(back.log["pos"], res.log["pos"]) and back.metrics == res.metrics
    (tmp_path / "d" / "metrics.json").write_text("[1, 2]")
    with pytest.raises(quad_mj.QuadMjError, match="not a metrics file"):
        quad_mj.load_run(tmp_path / "d")
    with pytest.raises(quad_mj.QuadMjError, match="no such run folder"):
        quad_mj.load_run(tmp_path / "nope")


def test_csv_where_there_is_no_log_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    """``sweep --csv`` needs ``--save-logs`` (the API's sweep too); ``quad-mj csv`` needs run folders,
    and checks every one before it writes the first log.csv."""
    sweep = tmp_path / "s.yaml"
    sweep.write_text("set: {sim.duration: 0.2}\ngrid: {disturbance.scale: [1.0]}\n")
    out = tmp_path / "out"
    why = "--csv: the runs' log.csv files are written only with --save-logs"
    assert main(["sweep", str(sweep), "--out", str(out), "--csv"]) == 2
    assert capsys.readouterr().err == f"quad-mj: error: {why}\n"
    with pytest.raises(quad_mj.QuadMjError, match=why):
        quad_mj.sweep(sweep, out, csv=True)
    assert not out.exists()
    quad_mj.run(overrides={"sim.duration": 0.2}, out=tmp_path / "ok")
    (tmp_path / "empty").mkdir()
    log = tmp_path / "ok" / "log.npz"  # (the file given for its folder)
    for bad, why in ((tmp_path / "empty", "not a run folder (no log.npz)"), (tmp_path / "nope", "no such folder"),
                     (log, f"a file, not a run folder (give the folder: {log.parent})")):
        assert main(["csv", str(tmp_path / "ok"), str(bad)]) == 2
        assert capsys.readouterr().err == f"quad-mj: error: {bad}: {why}\n"
    assert not (tmp_path / "ok" / "log.csv").exists()  # the good folder first: still nothing written


def test_a_signal_while_an_extension_module_initialises_is_its_one_line(monkeypatch, capsys):
    """SIGTERM (or Ctrl-C) landing inside ``import mujoco`` surfaces as an ImportError raised from it:
    still the signal's one line and exit code (143, 130), no traceback; another ImportError is not."""
    from quad_mj.apps import cli

    def stopped_import(stop: BaseException):
        def fn(args):
            try:
                raise stop
            except BaseException as inner:
                raise ImportError("initialization failed") from inner
        return fn

    for stop, code, line in ((cli.Terminated(), 143, "quad-mj: terminated (SIGTERM)\n"),
                             (KeyboardInterrupt(), 130, "quad-mj: interrupted\n")):
        monkeypatch.setattr(cli, "cmd_models", stopped_import(stop))
        assert cli.main(["models"]) == code
        assert capsys.readouterr().err == line
    monkeypatch.setattr(cli, "cmd_models", stopped_import(ValueError("not a signal")))
    with pytest.raises(ImportError, match="initialization failed"):
        cli.main(["models"])
