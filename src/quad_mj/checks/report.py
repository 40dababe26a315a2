"""Reports that CI pages render: JUnit XML and a markdown job summary.

:class:`Gate` gathers what a command judged (each flight's verdict, each check, the baseline)
as test cases; :meth:`Gate.junit` writes the JUnit XML that GitHub, GitLab and Jenkins show as
test results (one ``<testsuite>`` per command, one ``<testcase>`` per flight, check and
baseline row), :meth:`Gate.summary` the markdown written to ``$GITHUB_STEP_SUMMARY`` when it
is set (GitHub shows it on the run's page) or to ``--summary FILE``.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from quad_mj.checks.evaluate import Outcome

if TYPE_CHECKING:
    from quad_mj.checks.baseline import BaselineReport

__all__ = ["Case", "Gate", "SUMMARY_ENV"]

SUMMARY_ENV = "GITHUB_STEP_SUMMARY"


@dataclass(frozen=True)
class Case:
    """One test case: kind (``flight``, ``check``, ``baseline``), name, ok, message (the failure's
    one line), time (s, the flight's wall time; 0 for checks)."""

    kind: str
    name: str
    ok: bool
    message: str = ""
    time: float = 0.0


@dataclass
class Gate:
    """What one command (``quad-mj run``/``compare``/``sweep``) judged.

    command: the command line, shown in the reports. figures: files the summary links to.
    """

    command: str
    cases: list[Case] = field(default_factory=list)
    baseline: BaselineReport | None = None
    figures: list[Path] = field(default_factory=list)

    def flight(self, name: str, ok: bool, verdict: str, wall: float = 0.0) -> None:
        self.cases.append(Case("flight", name, ok, "" if ok else f"{name}: {verdict}", wall))

    def checks(self, outcomes: Iterable[Outcome]) -> None:
        self.cases += [Case("check", o.name, o.ok, o.message) for o in outcomes]

    def set_baseline(self, rep: BaselineReport) -> None:
        self.baseline = rep
        bad: dict[str, list[str]] = {}
        for d, line in zip(rep.regressions, rep.lines()):
            bad.setdefault(d.row, []).append(line)
        rows = list(dict.fromkeys(d.row for d in rep.deltas))
        for r in rows:
            self.cases.append(Case("baseline", f"baseline {r}", r not in bad, "; ".join(bad.get(r, []))))

    @property
    def failures(self) -> list[Case]:
        return [c for c in self.cases if not c.ok]

    @property
    def ok(self) -> bool:
        return not self.failures

    # ------------------------------------------------------------------ JUnit

    def junit_xml(self) -> str:
        """The JUnit XML document (``testsuites`` > one ``testsuite`` per kind > ``testcase``)."""
        import socket
        import xml.etree.ElementTree as ET  # (here: 20 ms of every run that writes no JUnit file)

        stamp = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
        root = ET.Element("testsuites", name="quad-mj", tests=str(len(self.cases)),
                          failures=str(len(self.failures)), errors="0",
                          time=f"{sum(c.time for c in self.cases):.3f}")
        for kind in dict.fromkeys(c.kind for c in self.cases):
            cs = [c for c in self.cases if c.kind == kind]
            suite = ET.SubElement(root, "testsuite", name=f"quad-mj.{kind}", tests=str(len(cs)),
                                  failures=str(sum(not c.ok for c in cs)), errors="0", skipped="0",
                                  time=f"{sum(c.time for c in cs):.3f}", timestamp=stamp,
                                  hostname=socket.gethostname())
            props = ET.SubElement(suite, "properties")
            ET.SubElement(props, "property", name="command", value=self.command)
            for c in cs:
                tc = ET.SubElement(suite, "testcase", classname=f"quad-mj.{kind}", name=c.name, time=f"{c.time:.3f}")
                if not c.ok:
                    f = ET.SubElement(tc, "failure", message=c.message, type=kind)
                    f.text = c.message
        ET.indent(root)
        return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"

    def write_junit(self, path: str | Path) -> Path:
        """Write :meth:`junit_xml` to ``path`` (atomically: a temporary file moved into place)."""
        from quad_mj.analysis.results import write_text

        p = Path(path)
        write_text(p, self.junit_xml())
        return p

    # ------------------------------------------------------------------ markdown

    def summary(self, link_base: Path | None = None) -> str:
        """The markdown job summary: the outcome, failures first, every case, the baseline table,
        links to the figures (relative to ``link_base`` when given)."""
        head = "passed" if self.ok else f"FAILED ({len(self.failures)} of {len(self.cases)})"
        lines = [f"## quad-mj: {head}", "", f"`{self.command}`", ""]
        if self.failures:
            lines += ["**Failures**", ""] + [f"- {c.message}" for c in self.failures] + [""]
        lines += ["| kind | case | result |", "| --- | --- | --- |"]
        for c in self.cases:
            msg = c.message.replace("|", "\\|") if not c.ok else "pass"
            lines.append(f"| {c.kind} | {c.name.replace('|', chr(92) + '|')} | {'pass' if c.ok else 'FAIL: ' + msg} |")
        if self.baseline is not None:
            lines += ["", "### Against the baseline", "", self.baseline.table()]
        if self.figures:
            lines += ["", "### Figures", ""]
            for f in self.figures:
                shown = os.path.relpath(f, link_base) if link_base else str(f)
                lines.append(f"- [{f.name}]({shown})")
        return "\n".join(lines) + "\n"

    def write_summary(self, path: str | Path | None = None) -> Path | None:
        """Append :meth:`summary` to ``path``, else to the file ``$GITHUB_STEP_SUMMARY`` names (GitHub
        appends every step's summary to one file); None when neither is given."""
        target = path if path is not None else os.environ.get(SUMMARY_ENV) or None
        if target is None:
            return None
        p = Path(target)
        with open(p, "a", encoding="utf-8") as f:
            f.write(self.summary(p.parent) + "\n")
        return p
