"""The bundled studies behind the claims table (docs/claims.md): the RBF sensitivity sweep, the terminal
Monte Carlo study, and the script that draws the sensitivity figure (on synthetic rows)."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

from quad_mj.analysis.metrics import METRIC_DOCS
from quad_mj.analysis.table import _cell
from quad_mj.config import load_config
from quad_mj.paths import resolve_config
from quad_mj.studies.sweeps import columns, draw, expand, load_sweep

pytestmark = pytest.mark.slow  # builds or starts whole processes (README 'Tests': the tiers)

ROOT = Path(__file__).resolve().parents[2]
SWEEPS = ROOT / "configs" / "sweeps"


def _script():
    spec = importlib.util.spec_from_file_location("rbf_sensitivity_plot", ROOT / "scripts" / "rbf_sensitivity_plot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_sensitivity_sweep_is_the_full_grid_of_the_network_settings():
    spec = load_sweep(SWEEPS / "rbf_sensitivity.yaml")
    runs = expand(spec)
    assert len(runs) == 6 * 3 * 5 * 3 * 2 == 540
    sig = sorted({r.varied["controller.rbf.sigma"] for r in runs})
    assert sig[0] == 0.2 and sig[-1] == 8.0 and 2.0 in sig  # the paper's, the default, the widest
    assert sorted({len(r.varied["controller.rbf.centers"]) for r in runs}) == [3, 5, 9]
    eta = sorted({r.varied["controller.rbf.eta_scale"] for r in runs})
    assert eta[0] == pytest.approx(0.1) and eta[-1] == pytest.approx(10.0) and 1.0 in eta
    assert sorted({r.varied["disturbance.scale"] for r in runs}) == [1.0, 2.0]
    default = [r for r in runs if r.varied["controller.rbf.sigma"] == 2.0
               and r.varied["controller.rbf.centers"] == [-2.6, -1.2, 0.0, 1.2, 2.6]
               and r.varied["controller.rbf.eta_scale"] == 1.0 and r.varied["controller.rbf.w_max"] == 20.0
               and r.varied["disturbance.scale"] == 1.0]
    assert len(default) == 1  # one run of the grid is the paper scenario as shipped
    assert default[0].config["controller"] == load_config().to_dict()["controller"]


def test_the_terminal_monte_carlo_flies_the_same_draws_on_paper_terminal():
    mc, term = load_sweep(SWEEPS / "monte_carlo.yaml"), load_sweep(SWEEPS / "monte_carlo_terminal.yaml")
    assert term.base_path == resolve_config("paper_terminal") and term.samples == mc.samples == 100
    for i in (0, 17, 99):
        assert draw(term, i) == draw(mc, i)
    runs = expand(term)
    assert len(runs) == 100
    cfg = runs[0].config["controller"]
    assert cfg["name"] == "gftsm_rbf" and cfg["position"]["beta"] > 0 and cfg["position"]["linear_zone"] == 0


def test_eta_scale_multiplies_both_loops_adaptation_rates():
    from quad_mj.controllers.cascade import ETADT, CascadeGFTSM
    from quad_mj.sim.simulation import Simulation

    rates = {}
    for k in (1.0, 3.0):
        c = Simulation(load_config(overrides=[f"controller.rbf.eta_scale={k}"])).controller
        assert isinstance(c, CascadeGFTSM)
        rates[k] = c.CP[:, ETADT].copy()
    assert rates[3.0] == pytest.approx(3.0 * rates[1.0], rel=1e-15)
    assert rates[1.0][0] == pytest.approx(10.5e-3) and rates[1.0][3] == pytest.approx(14.5e-3)


def _fake_results(folder: Path) -> None:
    """A results.csv with the sensitivity sweep's runs and metrics made up from their settings:
    the error falls with sigma up to 4 and rises past it; eta 10x never recovers."""
    spec = load_sweep(SWEEPS / "rbf_sensitivity.yaml")
    cols = columns(spec)
    folder.mkdir()
    with (folder / "results.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in expand(spec):
            v = r.varied
            sig, eta = v["controller.rbf.sigma"], v["controller.rbf.eta_scale"]
            n = len(v["controller.rbf.centers"])
            err = 0.001 * (abs(sig - 4.0) + 1.0) * (1.0 + abs(n - 5)) * v["disturbance.scale"]
            row = dict.fromkeys(METRIC_DOCS)
            row.update(run_id=r.run_id, status="completed", message="", rmse_x=err, rmse_y=err, rmse_z=2 * err,
                       z_recovery_time=None if eta > 5 else 1.0, chattering_index=3.0 + eta, wall_time_s=0.1, **v)
            w.writerow([_cell(row.get(c)) for c in cols])


def test_the_sensitivity_script_draws_the_figure_and_finds_default_and_best(tmp_path, capsys):
    _fake_results(tmp_path / "sens")
    out = tmp_path / "fig.png"
    assert _script().main([str(tmp_path / "sens"), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    text = capsys.readouterr().out
    lines = text.splitlines()
    default = [line for line in lines if line.startswith("| default | 2 | 5 | 1 | 20 | 1x |")]
    best = [line for line in lines if line.startswith("| best | 4 | 5 |")]
    assert len(default) == 1 and len(best) == 2, text  # best: sigma 4, 5 centres, at both scales
    assert "| one sigma | 0.2 | 5 | 1 | 20 | 1x |" in text and "never" in text  # eta 10x
    assert "1x disturbance: 216 of 270 settings recover within 2 s" in text


def test_the_sensitivity_script_rejects_a_missing_or_foreign_folder_in_one_line(tmp_path, capsys):
    mod = _script()
    assert mod.main([str(tmp_path / "nope"), "--out", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]
    other = tmp_path / "other"
    other.mkdir()
    (other / "results.csv").write_text("run_id,status,message,rmse_x\nabc,completed,,0.1\n")
    assert mod.main([str(other), "--out", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not the rbf_sensitivity sweep" in err[0] and "controller.rbf.sigma" in err[0]
    assert not (tmp_path / "f.png").exists()
