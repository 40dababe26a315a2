"""Saving, loading and plotting of run logs (synthetic logs, no simulation)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from quad_mj.analysis.figures import comparison_figures, single_run_figures
from quad_mj.analysis.results import LOG_FIELDS, load_log, save_log, write_json, write_text
from quad_mj.errors import QuadMjError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_log(controller: str = "gftsm_rbf", n: int = 400, dt: float = 0.025, seed: int = 0) -> dict:
    """A plausible log of n samples: helix reference, noisy tracking, 30 % mass drop at 7 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    pos_ref = np.column_stack([np.sin(0.5 * t), 1.0 - np.cos(0.5 * t), 0.1 * t])
    att_ref = np.column_stack([0.05 * np.sin(t), 0.05 * np.cos(t), np.pi * np.sin(0.5 * t)])
    thrust = np.clip(1.15 + 0.3 * rng.standard_normal((n, 4)), 0.0, 2.5)
    return {
        "t": t,
        "pos": pos_ref + 0.01 * rng.standard_normal((n, 3)),
        "vel": rng.standard_normal((n, 3)),
        "pos_ref": pos_ref,
        "vel_ref": rng.standard_normal((n, 3)),
        "att": att_ref + 0.01 * rng.standard_normal((n, 3)),
        "att_ref": att_ref,
        "omega": rng.standard_normal((n, 3)),
        "thrust": thrust,
        "wrench": np.column_stack([thrust.sum(axis=1), 0.01 * rng.standard_normal((n, 3))]),
        "mass": np.where(t < 7.0, 0.468, 0.7 * 0.468),
        "ctrl_range": np.tile([0.0, 2.5], (4, 1)),
        "actuator_names": np.array(["rotor_fl", "rotor_fr", "rotor_rr", "rotor_rl"]),
        "status": "completed",
        "controller": controller,
    }


def assert_same_log(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k, v in a.items():
        if isinstance(v, str):
            assert isinstance(b[k], str) and b[k] == v
        else:
            assert b[k].dtype == v.dtype and b[k].shape == v.shape, k
            assert b[k].tobytes() == v.tobytes(), k


def test_save_load_round_trip_is_bit_identical(tmp_path: Path) -> None:
    log = make_log()
    save_log(log, tmp_path / "run")
    assert [p.name for p in (tmp_path / "run").iterdir()] == ["log.npz"]  # log.csv only when asked
    assert_same_log(log, load_log(tmp_path / "run"))
    assert_same_log(log, load_log(tmp_path / "run" / "log.npz"))


def test_round_trip_of_empty_diverged_log_and_dict_meta(tmp_path: Path) -> None:
    log = {
        k: (v[:0] if isinstance(v, np.ndarray) and k not in ("ctrl_range", "actuator_names") else v)
        for k, v in make_log().items()
    }
    log["status"] = "diverged at t=0.000 s: non-finite state"
    save_log({**log, "meta": {"seed": 3, "gain": float("nan")}}, tmp_path, csv=True)
    back = load_log(tmp_path)
    assert back.pop("meta") == {"seed": 3, "gain": None}
    assert_same_log(log, back)
    lines = (tmp_path / "log.csv").read_text().splitlines()
    assert lines[0].startswith("t,pos_x,") and len(lines) == 1  # the header only
    from_csv = load_log(tmp_path / "log.csv")
    assert from_csv["t"].shape == (0,) and from_csv["pos"].shape == (0, 3)


def test_csv_has_one_column_per_component(tmp_path: Path) -> None:
    log = make_log(n=50)
    save_log(log, tmp_path, csv=True)
    text = (tmp_path / "log.csv").read_text()
    lines = text.splitlines()
    rows = list(csv.reader(lines))  # nothing but the header and the samples
    expected = (
        ["t"]
        + [f"{f}_{a}" for f in ("pos", "vel", "pos_ref", "vel_ref") for a in "xyz"]
        + [f"{f}_{a}" for f in ("att", "att_ref") for a in ("roll", "pitch", "yaw")]
        + ["omega_p", "omega_q", "omega_r"]
        + ["thrust_rotor_fl", "thrust_rotor_fr", "thrust_rotor_rr", "thrust_rotor_rl"]
        + ["wrench_Ut", "wrench_tau_x", "wrench_tau_y", "wrench_tau_z", "mass"]
    )
    assert rows[0] == expected
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (50, len(expected))
    # %.17g round-trips float64 exactly
    assert np.array_equal(data[:, expected.index("pos_y")], log["pos"][:, 1])
    assert np.array_equal(data[:, expected.index("thrust_rotor_rr")], log["thrust"][:, 2])


def test_writes_are_atomic_and_leave_no_temp_files(tmp_path: Path) -> None:
    save_log(make_log(n=20), tmp_path, csv=True)
    write_json(tmp_path / "metrics.json", {"a": float("nan"), "b": np.float64(1.5), "c": [np.inf, 2]})
    write_text(tmp_path / "report.md", "# report\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "log.npz", "metrics.json", "report.md"]
    assert json.loads((tmp_path / "metrics.json").read_text()) == {"a": None, "b": 1.5, "c": [None, 2]}
    # a failing write keeps the old file and removes its temp file
    with pytest.raises(TypeError):
        write_json(tmp_path / "metrics.json", {"bad": object()})
    assert json.loads((tmp_path / "metrics.json").read_text())["b"] == 1.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "log.npz", "metrics.json", "report.md"]


def test_load_log_errors_name_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope"
    with pytest.raises(QuadMjError, match="nope"):
        load_log(missing)
    bad = tmp_path / "log.npz"
    bad.write_bytes(b"not a zip archive at all")
    with pytest.raises(QuadMjError, match=str(bad)):
        load_log(tmp_path)
    np.save(tmp_path / "arr.npy", np.zeros(3))
    with pytest.raises(QuadMjError, match="arr.npy"):
        load_log(tmp_path / "arr.npy")


def test_save_log_rejects_mismatched_lengths(tmp_path: Path) -> None:
    log = make_log(n=20)
    log["pos"] = log["pos"][:-1]
    with pytest.raises(QuadMjError, match="pos"):
        save_log(log, tmp_path, csv=True)
    assert not any(tmp_path.iterdir())


def test_log_fields_document_every_key() -> None:
    assert set(make_log()) <= set(LOG_FIELDS)
    assert all(len(v) == 3 for v in LOG_FIELDS.values())


def _assert_pngs(paths: list[Path], names: list[str]) -> None:
    assert [p.name for p in paths] == names
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 1000 and data[:8] == PNG_SIGNATURE, p
    assert not [p for p in paths[0].parent.iterdir() if p.suffix != ".png"]


def test_comparison_figures_write_valid_pngs(tmp_path: Path, small_figures: None) -> None:
    logs = {"gftsm_rbf": make_log("gftsm_rbf"), "gftsm": make_log("gftsm", seed=1)}
    paths = comparison_figures(logs, tmp_path, mass_drop_time=7.0)
    _assert_pngs(
        paths,
        [
            "fig5_trajectory_3d.png",
            "fig6_position.png",
            "fig7_position_error.png",
            "fig8_attitude_gftsm_rbf.png",
            "fig9_attitude_gftsm.png",
            "fig10_control_inputs.png",
            "fig10b_rotor_thrusts.png",
        ],
    )


@pytest.mark.slow
def test_single_run_and_empty_logs_do_not_crash(tmp_path: Path, small_figures: None) -> None:
    empty = {
        k: (v[:0] if isinstance(v, np.ndarray) and k not in ("ctrl_range", "actuator_names") else v)
        for k, v in make_log("pid").items()
    }
    empty["status"] = "diverged at t=0 s: non-finite state"
    paths = comparison_figures({"gftsm": make_log("gftsm", n=50), "pid": empty}, tmp_path / "a", None)
    assert [p.name for p in paths][3:5] == ["fig8_attitude_pid.png", "fig9_attitude_gftsm.png"]
    paths = single_run_figures(make_log("gftsm_rbf", n=50), tmp_path / "b", 0.5, mass_drop_label="mass -30 %")
    assert [p.name for p in paths][3] == "fig8_attitude_gftsm_rbf.png" and len(paths) == 6


def test_plot_decimation_keeps_the_envelope() -> None:
    from quad_mj.analysis.figures import _minmax

    t = np.arange(100_003) * 1e-3
    y = np.sin(t) + 0.1 * (-1.0) ** np.arange(t.size)  # chattering on a slow signal
    tt, yy = _minmax(t, y, max_points=4000)
    assert tt.size <= 4010 and np.all(np.diff(tt) > 0)
    assert yy.max() == y.max() and yy.min() == y.min() and tt[0] == t[0] and tt[-1] == t[-1]


def _same_samples(log: dict, back: dict) -> None:
    for k in ("t", "pos", "vel", "pos_ref", "vel_ref", "att", "att_ref", "omega", "thrust", "wrench", "mass"):
        assert np.array_equal(np.asarray(back[k]), np.asarray(log[k])), k
    assert list(back["actuator_names"]) == list(log["actuator_names"])


def test_load_log_reads_the_csv_exactly_and_the_status_from_metrics_json(tmp_path: Path) -> None:
    log = make_log(n=20)
    log["status"] = "diverged at t=1.000 s: left the box"
    save_log(log, tmp_path, csv=True)
    (tmp_path / "log.npz").unlink()
    write_json(tmp_path / "metrics.json", {"rmse_z": 0.1, "status": log["status"]})
    back = load_log(tmp_path)  # a folder with only log.csv
    _same_samples(log, back)
    assert back["status"] == log["status"]


def test_load_log_reads_older_csv_files_with_comment_lines(tmp_path: Path) -> None:
    log = make_log(n=5)
    save_log(log, tmp_path, csv=True)
    old = tmp_path / "old.csv"  # the format before the status moved out of log.csv
    old.write_text("# status: completed\n# controller: gftsm\n" + (tmp_path / "log.csv").read_text())
    back = load_log(old)
    _same_samples(log, back)
    assert back["status"] == "completed" and back["controller"] == "gftsm"


def test_a_csv_that_is_not_a_log_is_one_error(tmp_path: Path) -> None:
    bad = tmp_path / "log.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(QuadMjError, match="no 't' column"):
        load_log(bad)
    bad.write_text("t,pos_x\n1,zz\n")
    with pytest.raises(QuadMjError, match="not a readable log file"):
        load_log(bad)


def test_pandas_reads_log_csv_with_no_options(tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    log = make_log(n=30)
    save_log(log, tmp_path, csv=True)
    df = pd.read_csv(tmp_path / "log.csv")
    assert df.shape == (30, 31) and list(df.dtypes.unique()) == [np.dtype(float)]
    assert np.allclose(df["pos_y"].to_numpy(), log["pos"][:, 1], rtol=1e-10, atol=0)
    # %.17g is exact: pandas 3's default parser reads it back bit for bit, pandas 2's round-trip one
    exact = df if int(pd.__version__.split(".")[0]) >= 3 else pd.read_csv(tmp_path / "log.csv",
                                                                          float_precision="round_trip")
    assert np.array_equal(exact["pos_y"].to_numpy(), log["pos"][:, 1])  # %.17g: exact
    assert np.array_equal(exact["thrust_rotor_rl"].to_numpy(), log["thrust"][:, 3])


@pytest.mark.parametrize("n", [1, 2])
def test_figures_of_a_one_sample_log_are_drawn_quietly(tmp_path: Path, n: int, small_figures: None) -> None:
    # a run that diverged at t = 0 or a one-step log: matplotlib warned "identical low and high xlims"
    import warnings

    log = make_log("pid", n=n)
    if n == 2:  # two samples at one time (diverged at t = 0)
        log["t"] = np.zeros(2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paths = single_run_figures(log, tmp_path, None)
    assert len(paths) == 6 and all(p.stat().st_size > 0 for p in paths)
