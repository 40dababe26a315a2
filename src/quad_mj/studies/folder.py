"""A sweep's output folder: its lock, the plan (what to run, what a resume skips), and the
spec and base hashes that make a resume refuse a different sweep."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from quad_mj.errors import ConfigError, QuadMjError

if TYPE_CHECKING:
    pass

from quad_mj.analysis.table import RESULTS_FILE, _read_csv, _torn_header
from quad_mj.studies.expand import expand
from quad_mj.studies.spec import (
    _FINAL,
    SPEC_FILE,
    RunSpec,
    SweepSpec,
    _copy,
    _resolve_base,
    columns,
    is_finite_number,
)

# --------------------------------------------------------------------------- running a sweep


class _DirLock:
    """An exclusive flock on the output folder itself (no file is created), held while a sweep writes."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock if the folder exists; QuadMjError if another process holds it."""
        if self.fd is not None or not self.folder.is_dir():
            return
        try:
            import fcntl
        except ImportError:  # not on POSIX: no protection
            return
        fd = os.open(self.folder, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise QuadMjError(f"--out {self.folder}: another quad-mj sweep is writing into this folder") from None
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


@dataclasses.dataclass
class Plan:
    """A validated sweep ready to run: its runs, the ones still to do, the output folder."""

    spec: SweepSpec
    runs: list[RunSpec]
    todo: list[RunSpec]
    out: Path
    columns: list[str]
    kept: list[dict[str, str]]
    """Rows of an existing results.csv that stay (resume)."""
    rewrite: bool
    """results.csv must be rewritten with ``kept`` first (error rows or a torn line dropped)."""
    stale: int = 0
    """Kept rows whose run id is not part of this sweep."""
    lock: _DirLock | None = None
    """Held from :func:`plan` (if the folder exists) to the end of :func:`execute`."""


def plan(spec: SweepSpec, out: str | Path, *, resume: bool = False, force: bool = False) -> Plan:
    """Expand and validate ``spec`` and check the output folder; writes nothing.

    Raises:
      ConfigError: the spec (see :func:`expand`).
      QuadMjError: ``out`` is not empty (without resume), holds another sweep's results
        (other columns, another base, or, unless ``force``, another spec: the first differing
        key is named), or another process is writing into it (the plan holds a lock on the
        folder until :func:`execute` ends).
    """
    if str(out).strip() == "":
        raise QuadMjError("--out: empty path")
    from quad_mj.analysis.results import check_folder_place

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise QuadMjError(f"--out {out}: exists and is not a folder")
    if not resume:  # (before a long expansion; again under the lock)
        _refuse_full(out)
    if not out.exists():
        check_folder_place(out, f"--out {out}")
    runs = expand(spec)
    lock = _DirLock(out)
    lock.acquire()
    try:
        return _plan(spec, runs, out, resume, lock, force)
    except BaseException:
        lock.release()
        raise


def _refuse_full(out: Path) -> None:
    """Refuse an ``--out`` folder that holds anything (a sweep without ``--resume``)."""
    if out.is_dir() and any(out.iterdir()):
        raise QuadMjError(f"--out {out}: folder exists and is not empty (use --resume to continue a sweep)")


def _plan(spec: SweepSpec, runs: list[RunSpec], out: Path, resume: bool, lock: _DirLock,
          force: bool = False) -> Plan:
    cols = columns(spec)
    kept: list[dict[str, str]] = []
    rewrite = False
    results = out / RESULTS_FILE
    if not resume:
        _refuse_full(out)
    elif out.exists() and any(out.iterdir()):
        for f in (results, out / SPEC_FILE):  # rewritten by execute: a folder there would fail half-way
            if f.exists() and not f.is_file():
                raise QuadMjError(f"--resume: {f}: exists and is not a file (not a sweep folder?)")
        if not results.is_file():
            raise QuadMjError(f"--resume: {out} has no {RESULTS_FILE} (not a sweep folder)")
        header, rows, torn = _read_csv(results)
        if not header and torn and not _torn_header(results, cols):  # one line, and not our header's start
            raise QuadMjError(f"--resume: {results}: not a results file (one line of text, not the start of a "
                              "results header); left as it is")
        if header and header != cols:
            raise QuadMjError(f"--resume: {results} has other columns than this sweep "
                              f"(varied keys differ); use a new --out")
        _check_base(out, spec)
        if not force:
            _check_spec(out, spec)
        kept, ids_kept = [], set()
        for r in rows:  # final rows only, each run once (the first row of a run id wins)
            if r.get("status") in _FINAL and r["run_id"] not in ids_kept:
                kept.append(r)
                ids_kept.add(r["run_id"])
        rewrite = torn or len(kept) != len(rows) or not header
    done = {r["run_id"] for r in kept}
    todo = [r for r in runs if r.run_id not in done]
    ids = {r.run_id for r in runs}
    stale = sum(1 for r in kept if r["run_id"] not in ids)
    return Plan(spec, runs, todo, out, cols, kept, rewrite, stale, lock)


def _check_base(out: Path, spec: SweepSpec) -> None:
    p = out / SPEC_FILE
    if not p.is_file():
        return
    try:
        old = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError):
        return
    if not isinstance(old, dict) or not isinstance(old.get("base"), str):
        return
    try:
        old_path = _resolve_base(old["base"], None, str(p))
    except ConfigError:
        old_path = None
    if old_path != spec.base_path:
        raise QuadMjError(f"--resume: {p} was run on base {old['base']}, this sweep's base is "
                          f"{spec.portable_base}; use a new --out")


def spec_hash(spec: SweepSpec) -> str:
    """SHA-256 (hex) of the resolved spec (:meth:`SweepSpec.to_data` as canonical JSON) and of
    the base config file's bytes: two sweeps with equal hashes run the same study."""
    text = json.dumps(spec.to_data(), sort_keys=True, separators=(",", ":"), allow_nan=True, default=str)
    h = hashlib.sha256(text.encode("utf-8"))
    if spec.base_path is not None:
        h.update(b"\0base\0")
        h.update(_base_digest(spec).encode("ascii"))
    return h.hexdigest()


def _base_digest(spec: SweepSpec) -> str:
    try:
        return hashlib.sha256(Path(spec.base_path or "").read_bytes()).hexdigest()
    except OSError:
        return ""


_HASH_LINE = "# spec sha256: "
_BASE_LINE = "# base sha256: "


def _first_difference(old: Any, new: Any, where: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key (in ``new``'s order, then ``old``'s) where two plain-data specs differ."""
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        for k in [*new, *(k for k in old if k not in new)]:
            sub = f"{where}.{k}" if where else str(k)
            if k not in old:
                return sub, "(absent)", new[k]
            if k not in new:
                return sub, old[k], "(absent)"
            d = _first_difference(old[k], new[k], sub)
            if d is not None:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new)):
            d = _first_difference(a, b, f"{where}[{i}]")
            if d is not None:
                return d
        return None
    same = old == new and type(old) is type(new) or (is_finite_number(old) and is_finite_number(new) and old == new)
    return None if same else (where or "(spec)", old, new)


def _allow_extension(old: dict[str, Any], new: Mapping[str, Any]) -> None:
    """Make ``old`` equal to ``new`` where ``new`` only extends the same study: more values
    of a grid or repeat_over key (every old value kept), more cases (every old case kept as it
    was), more random samples (same seed and params: the earlier draws do not change). Anything
    else still differs."""
    for section in ("grid", "repeat_over"):
        o, n = old.get(section), new.get(section)
        if isinstance(o, dict) and isinstance(n, Mapping):
            for k, vals in o.items():
                nv = n.get(k)
                if isinstance(vals, list) and isinstance(nv, list) and all(v in nv for v in vals):
                    o[k] = _copy(nv)
    o, n = old.get("cases"), new.get("cases")
    if isinstance(o, dict) and isinstance(n, Mapping) and all(k in n and n[k] == v for k, v in o.items()):
        old["cases"] = _copy(dict(n))
    o, n = old.get("random"), new.get("random")
    if isinstance(o, dict) and isinstance(n, Mapping):
        so, sn = o.get("samples"), n.get("samples")
        if isinstance(so, int) and isinstance(sn, int) and sn >= so:
            o["samples"] = sn


def _check_spec(out: Path, spec: SweepSpec) -> None:
    """Refuse to resume into a folder whose recorded spec is not this one (the first differing key)."""
    from quad_mj.config import yaml_load

    p = out / SPEC_FILE
    if not p.is_file():
        return
    try:
        text = p.read_bytes().decode("utf-8")
        old = yaml_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise QuadMjError(f"--resume: {p}: not a readable sweep spec; use --force to continue anyway, "
                          "or a new --out") from None
    if not isinstance(old, dict):
        raise QuadMjError(f"--resume: {p}: not a sweep spec; use --force to continue anyway, or a new --out")
    new = spec.to_data()
    old.pop("base", None)
    new.pop("base", None)  # (the base file itself is compared by path and by content)
    _allow_extension(old, new)
    d = _first_difference(old, new)
    if d is not None:
        key, a, b = d
        raise QuadMjError(f"--resume: {p}: {key}: this sweep has {json.dumps(b, default=str)}, the folder's "
                          f"runs used {json.dumps(a, default=str)}; use --force to mix them, or a new --out")
    base_line = next((ln for ln in text.splitlines() if ln.startswith(_BASE_LINE)), None)
    if base_line is not None and base_line[len(_BASE_LINE):].strip() != _base_digest(spec):
        raise QuadMjError(f"--resume: {p}: base: {spec.portable_base} changed since the folder's runs; "
                          "use --force to mix them, or a new --out")


def _write_spec(p: Plan) -> None:
    from quad_mj.analysis.results import write_text

    target = p.out / SPEC_FILE
    digest = spec_hash(p.spec)
    if target.is_file():  # resumed with --force into another spec: keep the old one beside
        try:
            old_text = target.read_bytes().decode("utf-8", "replace")
        except OSError:
            old_text = ""
        old_hash = next((ln[len(_HASH_LINE):].strip() for ln in old_text.splitlines()
                         if ln.startswith(_HASH_LINE)), "")
        if old_hash != digest:
            tag = old_hash[:12] or hashlib.sha256(old_text.encode("utf-8")).hexdigest()[:12]
            write_text(p.out / f"sweep.{tag}.yaml", old_text)
    head = (f"# quad-mj sweep, resolved from {p.spec.source}: {len(p.runs)} runs\n"
            f"# rerun or continue with: quad-mj sweep {p.out / SPEC_FILE} --out {p.out} --resume\n"
            f"{_HASH_LINE}{digest}\n{_BASE_LINE}{_base_digest(p.spec)}\n")
    write_text(target, head + yaml.safe_dump(p.spec.to_data(), sort_keys=False))
