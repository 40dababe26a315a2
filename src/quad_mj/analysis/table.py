"""``results.csv``: its cells written and parsed, the file read back (a torn last line or header
from a killed writer is recognised), the whole table as text."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from quad_mj.errors import QuadMjError

RESULTS_FILE = "results.csv"
"""A sweep folder's table: one row per run (:mod:`quad_mj.studies`)."""
_TEXT_COLUMNS = ("run_id", "case", "status", "message")
"""Columns read back as text, never parsed as numbers."""

# --------------------------------------------------------------------------- results.csv


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (int, str)):
        return str(v)
    return json.dumps(v, separators=(", ", ": "), default=str)


def parse_cell(s: str) -> Any:
    """A results.csv cell back as Python data: '' -> None, true/false, int, float, JSON lists, else str."""
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        pass
    if s[0] in "[{":
        try:
            return json.loads(s)
        except json.JSONDecodeError:
            pass
    return s


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]], bool]:
    """(header, complete rows as text, whether something was dropped: a torn last line)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise QuadMjError(f"{path}: not a results file (byte {e.start} is not UTF-8 text)") from None
    except OSError as e:
        raise QuadMjError(f"{path}: cannot read: {e.strerror}") from None
    if "\x00" in text:
        raise QuadMjError(f"{path}: not a results file (it holds NUL bytes)")
    torn = bool(text) and not text.endswith("\n")
    lines = text.splitlines(keepends=True)
    if torn:
        lines = lines[:-1]
    reader = csv.reader(lines)
    header = next(reader, [])
    rows = []
    for cells in reader:
        if len(cells) != len(header):
            torn = True
            continue
        rows.append(dict(zip(header, cells)))
    return header, rows, torn


def _torn_header(path: Path, cols: list[str]) -> bool:
    """Whether the file's only (unfinished) line is the start of the header ``cols``: a sweep
    killed while writing it, which resume may replace (any other text is the user's)."""
    cells = next(csv.reader([path.read_text(encoding="utf-8")]), [])
    n = len(cells)
    return 0 < n <= len(cols) and cells[:-1] == cols[:n - 1] and cols[n - 1].startswith(cells[-1])


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``results.csv``, cells parsed with :func:`parse_cell` (run_id, status, message stay text).

    Raises:
      QuadMjError: no such file, or a header without the ``run_id`` or ``status`` column (not
        a results file; an empty file has no rows).
    """
    p = Path(path)
    if p.is_dir():
        p = p / RESULTS_FILE
    if not p.is_file():
        raise QuadMjError(f"{p}: no such file (not a sweep folder?)")
    header, rows, _ = _read_csv(p)
    missing = [c for c in ("run_id", "status") if c not in header]
    if header and missing:
        raise QuadMjError(f"{p}: not a sweep results file (no {' or '.join(map(repr, missing))} column)")
    return [{k: (v if k in _TEXT_COLUMNS else parse_cell(v)) for k, v in r.items()} for r in rows]




def _csv_text(cols: list[str], rows: list[dict[str, str]]) -> str:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([r.get(c, "") for c in cols])
    return buf.getvalue()
