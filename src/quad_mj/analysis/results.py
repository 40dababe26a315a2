"""Run logs on disk: ``log.npz`` (exact), ``log.csv`` (for spreadsheets) and JSON/text helpers.

A log is a ``dict[str, np.ndarray | str]`` as produced by the simulation; every key is
documented in :data:`LOG_FIELDS`. Every write goes to a temporary file in the target
folder first and is then moved into place with :func:`os.replace`, so a crash never
leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime as _dt
import errno
import hashlib
import io
import json
import math
import os
import re
import secrets
import shutil
import socket
import sys
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quad_mj._atomic import write_bytes, write_with
from quad_mj._lifeline import pid_alive
from quad_mj.errors import QuadMjError
from quad_mj.logspec import LOG
from quad_mj.workspace import Field

__all__ = [
    "CSV_FILE",
    "save_csv",
    "LOG_FIELDS",
    "log_docs_table",
    "LOG_FILE",
    "RunFolder",
    "check_folder_place",
    "rename_noreplace",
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

def _shape(f: Field) -> str:
    return "(N,)" if f.shape == (1,) else "(N, " + ", ".join(str(d) for d in f.shape) + ")"


#: name -> (shape, unit, frame / definition) for every key of a log: the per-sample fields
#: from their one declaration (:data:`quad_mj.logspec.LOG`), then the run's constants.
LOG_FIELDS: dict[str, tuple[str, str, str]] = {f.name: (_shape(f), f.unit, f.doc) for f in LOG.fields} | {
    "ctrl_range": ("(n_act, 2)", "command units", "actuator command limits [lo, hi]"),
    "actuator_names": ("(n_act,)", "-", "actuator names, in the order of the thrust columns"),
    "status": ("str", "-", "how the simulation ended: 'completed' (it reached its duration, tracked or not: see "
                           "the `verdict` metric) or 'diverged at t=... s: <reason>'"),
    "controller": ("str", "-", "controller name (gftsm_rbf, gftsm, ...)"),
    "meta": ("str or dict, optional", "-", "free-form run metadata (a dict is stored as JSON text)"),
}

# Per-sample array fields -> component suffixes of their CSV columns (None: one column; (): one
# column per actuator, named from actuator_names), in row order.
_CSV_LAYOUT: tuple[tuple[str, tuple[str, ...] | None], ...] = tuple((f.name, f.parts) for f in LOG.fields)


def log_docs_table() -> str:
    """The log table of docs/formats.md (a test checks that the page shows exactly this)."""
    rows = ["| key | shape | unit | definition |", "| --- | --- | --- | --- |"]
    rows += [f"| `{k}` | {s} | {u} | {d} |" for k, (s, u, d) in LOG_FIELDS.items()]
    return "\n".join(rows)


_PER_SAMPLE = tuple(name for name, _ in _CSV_LAYOUT)
_JSON_KEYS = "__json_keys__"


# --------------------------------------------------------------------------- atomic writes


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
        elif name in ("thrust", "thrust_applied"):
            cols.extend(f"{name}_{safe_name(s)}" for s in actuator_names(log))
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


def save_log(log: Mapping[str, Any], out_dir: Path, *, csv: bool = False) -> None:
    """Write ``out_dir/log.npz`` (exact, all fields), and with ``csv`` also ``out_dir/log.csv``
    (:func:`save_csv`), atomically. ``out_dir`` is created.

    log.csv is written only when asked: formatting a 20 s flight's 700,000 floats losslessly
    (``%.17g``) takes about 1.3 s in Python on this project's machines, a third of a warm
    ``quad-mj run``, while log.npz takes milliseconds and holds the same numbers exactly
    (``quad-mj csv DIR`` writes the CSV of a saved run later)."""
    out_dir = Path(out_dir)
    _check_shapes(log)
    arrays = _npz_arrays(log)
    # uncompressed: a run's float64 samples shrink by ~4 % compressed, for 15x the time (zlib)
    write_with(out_dir / LOG_FILE, lambda f: np.savez(f, **arrays))
    if csv:
        save_csv(log, out_dir)


def save_csv(log: Mapping[str, Any], out_dir: Path) -> Path:
    """Write ``out_dir/log.csv`` atomically and return its path: a header row and one row per sample
    (see :func:`csv_columns`), every float with 17 significant digits (read back exactly), nothing
    else, so ``pandas.read_csv(path)`` reads it with no options; the run's status and controller are
    in ``log.npz`` (and in the run folder's ``metrics.json``)."""
    n = _check_shapes(log)
    path = Path(out_dir) / CSV_FILE
    write_text(path, _csv_text(log, n))
    return path


def _split_columns(cols: list[str]) -> dict[str, list[int]]:
    """Per-sample field -> indices of its CSV columns (the inverse of :func:`csv_columns`)."""
    out: dict[str, list[int]] = {}
    for name, parts in _CSV_LAYOUT:
        if parts is None:
            idx = [i for i, c in enumerate(cols) if c == name]
        elif name == "thrust":
            idx = [i for i, c in enumerate(cols) if c.startswith("thrust_") and not c.startswith("thrust_applied_")]
        elif name == "thrust_applied":
            idx = [i for i, c in enumerate(cols) if c.startswith("thrust_applied_")]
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


# --------------------------------------------------------------------------- run folders

_RENAME_NOREPLACE = 1  # linux/fs.h
_AT_FDCWD = -100
_renameat2: Any = None


def _libc_renameat2() -> Any:
    global _renameat2
    if _renameat2 is None:
        try:  # libc's symbols from the process's own (ctypes.util.find_library runs ldconfig: 20-40 ms)
            libc = ctypes.CDLL(None, use_errno=True)
            fn = libc.renameat2
            fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
            fn.restype = ctypes.c_int
            _renameat2 = fn
        except (OSError, AttributeError):
            _renameat2 = False
    return _renameat2


def rename_noreplace(src: Path, dst: Path) -> None:
    """Move ``src`` to ``dst`` atomically, never replacing or merging into anything at ``dst``
    (renameat2 with RENAME_NOREPLACE; where that is missing: claim ``dst`` with an exclusive
    mkdir, then rename onto that empty folder of our own).

    Raises:
      FileExistsError: ``dst`` exists (a file, a folder, even an empty one).
      OSError: any other failure of the move.
    """
    fn = _libc_renameat2()
    if fn:
        if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), _RENAME_NOREPLACE) == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
            raise (FileExistsError if err == errno.EEXIST else OSError)(err, os.strerror(err), str(dst))
    os.mkdir(dst)  # FileExistsError if anything is there
    try:
        os.rename(src, dst)
    except BaseException:
        with contextlib.suppress(OSError):
            os.rmdir(dst)
        raise


def check_folder_place(final: Path, where: str) -> list[Path]:
    """Check that folder ``final`` can be made: not an existing file, the nearest existing
    ancestor a folder, the parent creatable (it is created) and writable (a probe folder is
    made and removed). ``where`` starts the message (``--out DIR``). Returns the folders it
    created, outermost first (for :meth:`RunFolder.abort` to remove).

    Raises:
      QuadMjError: one line naming what is in the way.
    """
    final = Path(final)
    parent = final.parent
    if final.exists() and not final.is_dir():
        raise QuadMjError(f"{where}: exists and is not a folder")
    made = []
    for up in (parent, *parent.parents):  # the nearest existing ancestor must be a folder
        if up.exists() or up.is_symlink():
            if not up.is_dir():
                raise QuadMjError(f"{where}: {up} is not a folder")
            break
        made.insert(0, up)
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadMjError(f"{where}: cannot create the folder {parent}: {e.strerror}") from None
    probe = parent / f".{final.name}.probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        probe.mkdir()
    except OSError as e:
        raise QuadMjError(f"{where}: cannot create a folder in {parent}: {e.strerror}") from None
    with contextlib.suppress(OSError):
        probe.rmdir()
    return made


class RunFolder:
    """Where one command's results go: staged in a hidden sibling folder, moved into place at the end.

    ``out`` given (``--out``): it must be a new or empty folder; it is claimed now (see
    :meth:`_claim`; nothing is created), so a second command with the same ``--out`` is
    refused before it simulates anything. ``out`` None: ``runs/<YYYYmmdd-HHMMSS>-<tag>``, or ``-2``, ``-3``, ...
    if that exists when the results are moved (so runs started in the same second, in any
    processes, all keep their folders). The move never replaces or merges into an existing
    folder (:func:`rename_noreplace`). The staging folder ``.<name>.staging-<pid>-<hex>``
    exists only while the results are written (after the simulation); one left by a killed
    process is removed by the next command writing into the same parent folder.

    Raises:
      QuadMjError: a bad ``--out``: empty, an existing file, a non-empty folder, a folder
        another quad-mj command is writing, or a place where no folder can be made (one line).
    """

    def __init__(self, out: str | Path | None, tag: str, root: Path = Path("runs"), *,
                 overwrite: bool = False) -> None:
        self.explicit = out is not None
        self.overwrite = overwrite and out is not None
        """Replace an existing run folder at ``out`` (``--overwrite``), in one rename once the results are written."""
        self._claim_sock: socket.socket | None = None
        self.tmp: Path | None = None
        self._made: list[Path] = []
        if out is not None:
            if str(out).strip() == "":
                raise QuadMjError("--out: empty path")
            self.final = Path(out)
            self.parent = self.final.parent
            self._make_parent(self.final)
            self._claim()
        else:
            stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            self.final = root / f"{stamp}-{safe_name(tag)}"
            self.parent = root
            self._make_parent(self.final)
        self._clean_stale()

    def _make_parent(self, final: Path) -> None:
        self._made = check_folder_place(final, f"--out {final}" if self.explicit else str(final))

    def _claim(self) -> None:
        """Refuse an --out that is not new or empty, or that another quad-mj command holds; then
        hold it: an abstract Unix socket named after the folder's real path (Linux: the kernel
        releases it when the process ends, however it ends, and nothing is left on disk)."""
        final = self.final
        if final.is_dir() and any(final.iterdir()):
            if not self.overwrite:
                raise QuadMjError(f"--out {final}: folder exists and is not empty (--overwrite replaces a run folder)")
            if not ((final / "config.yaml").is_file() or (final / "report.md").is_file()):
                raise QuadMjError(f"--out {final}: --overwrite replaces only a quad-mj run folder (one with "
                                  "config.yaml or report.md); this one has neither")
        key = hashlib.sha256(os.fsencode(os.path.realpath(final))).hexdigest()[:40]
        sock = None
        if hasattr(socket, "AF_UNIX") and sys.platform.startswith("linux"):
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.bind(f"\0quad-mj-out-{key}")
            except OSError as e:
                sock.close()
                if e.errno == errno.EADDRINUSE:
                    raise QuadMjError(f"--out {final}: another quad-mj command is writing into this folder") from None
                sock = None
        self._claim_sock = sock

    def _clean_stale(self) -> None:
        """Remove staging folders of processes that no longer exist (a killed run's)."""
        pat = re.compile(r"^\..+\.staging-(\d+)-[0-9a-f]{8}$")
        with contextlib.suppress(OSError):
            for p in self.parent.iterdir():
                m = pat.match(p.name)
                if m and int(m.group(1)) != os.getpid() and not pid_alive(int(m.group(1))) and p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)

    def stage(self) -> Path:
        """The staging folder (created on the first call): write the results here."""
        if self.tmp is None:
            name = f".{self.final.name}.staging-{os.getpid()}-{secrets.token_hex(4)}"
            tmp = self.parent / name
            try:
                tmp.mkdir()
            except OSError as e:
                raise QuadMjError(f"{self.final}: cannot create a folder in {self.parent}: {e.strerror}") from None
            self.tmp = tmp
        return self.tmp

    def commit(self) -> Path:
        """Move the staged results into place; returns the folder they are in now."""
        tmp = self.stage()
        try:
            if self.overwrite and self.final.is_dir() and any(self.final.iterdir()):
                return self._replace(tmp)
            if self.explicit and self.final.is_dir():
                try:
                    os.rename(tmp, self.final)  # onto an empty folder (never a non-empty one: ENOTEMPTY)
                    self.tmp = None
                    return self.final
                except OSError as e:
                    if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                        raise
            return self._move_to_free_name(tmp)
        finally:
            self.release()

    def _replace(self, tmp: Path) -> Path:
        """``--overwrite``: the old folder aside under a staging name (removed, or by the next command
        if this one is killed), the new one into its place."""
        old = self.parent / f".{self.final.name}.staging-{os.getpid()}-{secrets.token_hex(4)}"
        os.rename(self.final, old)
        os.rename(tmp, self.final)
        self.tmp = None
        shutil.rmtree(old, ignore_errors=True)
        return self.final

    def _move_to_free_name(self, tmp: Path) -> Path:
        base = self.final
        for n in range(1, 10_000):
            dst = base if n == 1 else base.with_name(f"{base.name}-{n}")
            try:
                rename_noreplace(tmp, dst)
            except FileExistsError:
                continue
            self.tmp, self.final = None, dst
            return dst
        raise QuadMjError(f"{base}: no free folder name")  # pragma: no cover

    def release(self) -> None:
        """Let another command use the --out folder."""
        if self._claim_sock is not None:
            self._claim_sock.close()
            self._claim_sock = None

    def abort(self) -> None:
        """Remove the staged results, and the parent folders this made if they stayed empty."""
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        for d in reversed(self._made):
            with contextlib.suppress(OSError):
                d.rmdir()
        self._made = []
        self.release()
