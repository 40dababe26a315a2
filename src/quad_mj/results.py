"""Run logs on disk: ``log.npz`` (exact), ``log.csv`` (for spreadsheets) and JSON/text helpers.

A log is a ``dict[str, np.ndarray | str]`` as produced by the simulation; every key is
documented in :data:`LOG_FIELDS`. Every write goes to a temporary file in the target
folder first and is then moved into place with :func:`os.replace`, so a crash never
leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import secrets
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from quad_mj.errors import QuadMjError

__all__ = [
    "CSV_FILE",
    "LOG_FIELDS",
    "LOG_FILE",
    "actuator_names",
    "csv_columns",
    "load_log",
    "log_table",
    "safe_name",
    "samples_2d",
    "save_log",
    "write_bytes",
    "write_json",
    "write_text",
]

LOG_FILE = "log.npz"
CSV_FILE = "log.csv"

#: name -> (shape, unit, frame / definition) for every key of a log.
LOG_FIELDS: dict[str, tuple[str, str, str]] = {
    "t": ("(N,)", "s", "simulation time of each logged sample"),
    "pos": ("(N, 3)", "m", "CoM position x, y, z; world frame, z up"),
    "vel": ("(N, 3)", "m/s", "CoM linear velocity; world frame"),
    "pos_ref": ("(N, 3)", "m", "reference position x, y, z; world frame"),
    "vel_ref": ("(N, 3)", "m/s", "reference velocity; world frame"),
    "att": ("(N, 3)", "rad", "attitude roll, pitch, yaw (ZYX Euler angles, body to world)"),
    "att_ref": ("(N, 3)", "rad", "commanded roll, pitch (from the position loop) and reference yaw"),
    "omega": ("(N, 3)", "rad/s", "angular velocity p, q, r; body frame"),
    "thrust": (
        "(N, n_act)",
        "N (rotor motors)",
        "actuator commands actually applied, after clipping to ctrl_range",
    ),
    "wrench": (
        "(N, 4)",
        "N, N m",
        "commanded [U_t, tau_x, tau_y, tau_z]: total thrust along body z and body-frame torques",
    ),
    "mass": ("(N,)", "kg", "the plant's true mass (drops at the mass-drop instant)"),
    "ctrl_range": ("(n_act, 2)", "command units", "actuator command limits [lo, hi]"),
    "actuator_names": ("(n_act,)", "-", "actuator names, in the order of the thrust columns"),
    "status": ("str", "-", "'completed' or 'diverged at t=... s: <reason>'"),
    "controller": ("str", "-", "controller name (gftsm_rbf, gftsm, ...)"),
    "meta": ("str or dict, optional", "-", "free-form run metadata (a dict is stored as JSON text)"),
}

# Per-sample array fields -> component suffixes of their CSV columns (None: one column).
_CSV_LAYOUT: tuple[tuple[str, tuple[str, ...] | None], ...] = (
    ("t", None),
    ("pos", ("x", "y", "z")),
    ("vel", ("x", "y", "z")),
    ("pos_ref", ("x", "y", "z")),
    ("vel_ref", ("x", "y", "z")),
    ("att", ("roll", "pitch", "yaw")),
    ("att_ref", ("roll", "pitch", "yaw")),
    ("omega", ("p", "q", "r")),
    ("thrust", ()),  # one column per actuator, named from actuator_names
    ("wrench", ("Ut", "tau_x", "tau_y", "tau_z")),
    ("mass", None),
)
_PER_SAMPLE = tuple(name for name, _ in _CSV_LAYOUT)
_JSON_KEYS = "__json_keys__"


# --------------------------------------------------------------------------- atomic writes


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Call ``write(f)`` on a temp file next to ``path``, fsync it, then os.replace it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file + os.replace); creates parent folders."""
    _atomic_write(Path(path), lambda f: f.write(data))


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def _jsonable(obj: Any) -> Any:
    """Plain-JSON version of ``obj``: numpy -> Python, non-finite floats -> None, Path -> str."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON (indent 2, UTF-8) atomically; NaN and +-inf become null."""
    text = json.dumps(_jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False)
    write_text(path, text + "\n")


# --------------------------------------------------------------------------- log files


def safe_name(name: str) -> str:
    """``name`` with every character outside [A-Za-z0-9_.-] replaced by '_' (for file and column names)."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", str(name)) or "_"


def samples_2d(log: Mapping[str, Any], key: str, n: int) -> np.ndarray | None:
    """``log[key]`` as a float (n, k) array (k = 1 for an (n,) field); None if missing or not n long."""
    if key not in log:
        return None
    arr = np.asarray(log[key], dtype=float)
    if arr.ndim == 0 or arr.shape[0] != n:
        return None
    return arr.reshape(n, int(np.prod(arr.shape[1:])))


def actuator_names(log: Mapping[str, Any]) -> list[str]:
    """One name per column of ``log['thrust']``: ``actuator_names`` if it fits, else u0, u1, ..."""
    thrust = np.asarray(log.get("thrust", np.empty((0, 0))))
    n_act = int(np.prod(thrust.shape[1:])) if thrust.ndim >= 1 else 0
    names = [str(s) for s in np.asarray(log.get("actuator_names", []), dtype=str).reshape(-1)]
    return names if len(names) == n_act else [f"u{i}" for i in range(n_act)]


def csv_columns(log: Mapping[str, Any]) -> list[str]:
    """The CSV header of ``log``: one column per component of each per-sample field present."""
    cols: list[str] = []
    for name, parts in _CSV_LAYOUT:
        if name not in log:
            continue
        if parts is None:
            cols.append(name)
        elif name == "thrust":
            cols.extend(f"thrust_{safe_name(s)}" for s in actuator_names(log))
        else:
            cols.extend(f"{name}_{p}" for p in parts)
    return cols


def _check_shapes(log: Mapping[str, Any]) -> int:
    """Number of samples N; raises QuadMjError if a per-sample field has another length."""
    if "t" not in log:
        raise QuadMjError("log has no 't' field")
    n = np.asarray(log["t"]).reshape(-1).shape[0]
    for name in _PER_SAMPLE:
        if name in log:
            arr = np.asarray(log[name])
            if arr.ndim == 0 or arr.shape[0] != n:
                raise QuadMjError(f"log field '{name}' has shape {arr.shape}, expected {n} samples")
    return n


def _npz_arrays(log: Mapping[str, Any]) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    json_keys: list[str] = []
    for key, value in log.items():
        if key == _JSON_KEYS:
            continue
        if isinstance(value, Mapping):
            arrays[key] = np.array(json.dumps(_jsonable(value), ensure_ascii=False))
            json_keys.append(key)
            continue
        arr = np.asarray(value)
        if arr.dtype == object:
            try:
                arr = arr.astype(str)
            except (TypeError, ValueError) as exc:
                raise QuadMjError(f"log field '{key}' holds objects that cannot be stored: {exc}") from exc
        arrays[key] = arr
    if json_keys:
        arrays[_JSON_KEYS] = np.array(json_keys, dtype=str)
    return arrays


def log_table(log: Mapping[str, Any]) -> tuple[list[str], np.ndarray]:
    """The per-sample fields of ``log`` as one (N, len(columns)) float table and its column
    names (:func:`csv_columns`): what ``log.csv`` holds, and ``Result.to_dataframe()``."""
    n = _check_shapes(log)
    blocks = [samples_2d(log, name, n) for name, _ in _CSV_LAYOUT if name in log]
    cols = csv_columns(log)
    return cols, (np.hstack(blocks) if blocks else np.empty((n, 0))).reshape(n, len(cols))


def _csv_text(log: Mapping[str, Any], n: int) -> str:
    buf = io.StringIO()
    cols, table = log_table(log)
    buf.write(",".join(cols) + "\n")
    if n and cols:
        np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def save_log(log: Mapping[str, Any], out_dir: Path) -> None:
    """Write ``out_dir/log.npz`` (exact, all fields) and ``out_dir/log.csv`` atomically.

    The CSV is a header row and one row per sample (see :func:`csv_columns`), nothing
    else, so ``pandas.read_csv(path)`` reads it with no options; the run's status and
    controller are in ``log.npz`` (and in the run folder's ``metrics.json``). ``out_dir``
    is created.
    """
    out_dir = Path(out_dir)
    n = _check_shapes(log)
    arrays = _npz_arrays(log)
    _atomic_write(out_dir / LOG_FILE, lambda f: np.savez_compressed(f, **arrays))
    write_text(out_dir / CSV_FILE, _csv_text(log, n))


def _split_columns(cols: list[str]) -> dict[str, list[int]]:
    """Per-sample field -> indices of its CSV columns (the inverse of :func:`csv_columns`)."""
    out: dict[str, list[int]] = {}
    for name, parts in _CSV_LAYOUT:
        if parts is None:
            idx = [i for i, c in enumerate(cols) if c == name]
        elif name == "thrust":
            idx = [i for i, c in enumerate(cols) if c.startswith("thrust_")]
        else:
            want = [f"{name}_{p}" for p in parts]
            idx = [cols.index(c) for c in want] if all(c in cols for c in want) else []
        if idx:
            out[name] = idx
    return out


def _load_csv(file: Path) -> dict[str, Any]:
    """A log from a ``log.csv``: the per-sample fields and actuator names; status and
    controller from the ``# status:`` / ``# controller:`` lines older files start with,
    else from ``metrics.json`` beside it (else '' and absent)."""
    try:
        lines = file.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise QuadMjError(f"{file}: not a readable log file ({exc})") from exc
    log: dict[str, Any] = {}
    while lines and lines[0].startswith("#"):
        key, _, value = lines.pop(0)[1:].partition(":")
        if key.strip() in ("status", "controller"):
            log[key.strip()] = value.strip()
    if not lines:
        raise QuadMjError(f"{file}: not a quad-mj log (no header row)")
    cols = lines[0].split(",")
    if "t" not in cols:
        raise QuadMjError(f"{file}: not a quad-mj log (no 't' column)")
    rows = [ln for ln in lines[1:] if ln.strip()]
    try:
        data = (np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", ndmin=2) if rows
                else np.empty((0, len(cols)))).reshape(-1, len(cols))
    except ValueError as exc:
        raise QuadMjError(f"{file}: not a readable log file ({exc})") from exc
    for name, idx in _split_columns(cols).items():
        block = data[:, idx]
        log[name] = block[:, 0] if name in ("t", "mass") else block
        if name == "thrust":
            log["actuator_names"] = np.array([cols[i].removeprefix("thrust_") for i in idx], dtype=str)
    side = file.parent / "metrics.json"
    if "status" not in log and side.is_file():
        with contextlib.suppress(OSError, ValueError):
            meta = json.loads(side.read_text(encoding="utf-8"))
            if isinstance(meta, dict) and isinstance(meta.get("status"), str):
                log["status"] = meta["status"]
    log.setdefault("status", "")
    return log


def load_log(path: Path) -> dict[str, Any]:
    """Read a log saved by :func:`save_log`; ``path`` is the run folder, the ``.npz`` file or
    the ``.csv`` file (a folder without ``log.npz`` is read from its ``log.csv``).

    0-d string arrays (status, controller) come back as ``str``; a dict ``meta`` as a dict.
    From a CSV (this version's, or an older one with ``# status:`` comment lines): the
    per-sample fields (float64, exact), ``actuator_names`` and the status, no ``ctrl_range``.
    Raises QuadMjError naming the path if the file is missing or not a readable log.
    """
    path = Path(path)
    file = path / LOG_FILE if path.is_dir() else path
    if path.is_dir() and not file.is_file() and (path / CSV_FILE).is_file():
        file = path / CSV_FILE
    if file.suffix == ".csv" and file.is_file():
        return _load_csv(file)
    if not file.is_file():
        raise QuadMjError(f"{file}: no such log file")
    try:
        npz = np.load(file, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise QuadMjError(f"{file}: not a readable log file ({exc})") from exc
    if not isinstance(npz, np.lib.npyio.NpzFile):  # a bare .npy array
        raise QuadMjError(f"{file}: not a readable log file (not an .npz archive)")
    try:
        with npz:
            raw = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise QuadMjError(f"{file}: not a readable log file ({exc})") from exc
    if "t" not in raw:
        raise QuadMjError(f"{file}: not a quad-mj log (no 't' field)")
    json_keys = set(raw.pop(_JSON_KEYS, np.array([], dtype=str)).tolist())
    log: dict[str, Any] = {}
    for key, arr in raw.items():
        if arr.ndim == 0 and arr.dtype.kind == "U":
            text = str(arr)
            if key in json_keys:
                try:
                    log[key] = json.loads(text)
                except json.JSONDecodeError as exc:
                    raise QuadMjError(f"{file}: field '{key}' is not valid JSON ({exc})") from exc
            else:
                log[key] = text
        else:
            log[key] = arr
    return log
