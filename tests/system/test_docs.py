"""The README and docs/ are part of the specification: their commands, formats and examples must hold."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from quad_mj.analysis.metrics import METRIC_DOCS
from quad_mj.analysis.results import LOG_FIELDS

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
DOCS = ROOT / "docs"
FORMATS = (DOCS / "formats.md").read_text()  # the log fields, the metrics, the config sections
CONTROLLERS = (DOCS / "controllers.md").read_text()  # adding a controller: the examples
#: the README and the pages its sections moved to: every quad-mj command in them must parse
MOVED = ("claims.md", "equations.md", "cli.md", "formats.md", "controllers.md", "airframes.md", "speed.md",
         "testing.md", "layout.md")


def test_the_first_lines_give_the_two_commands_and_they_exist():
    head = "\n".join(README.splitlines()[:8])
    assert "./scripts/view.sh" in head and "./scripts/test.sh" in head
    for s in ("scripts/view.sh", "scripts/test.sh", "scripts/setup.sh"):
        assert (ROOT / s).is_file()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "scripts/test.sh" in ci  # CI runs the README's test command


def test_the_view_script_starts_the_viewer_on_the_default_scenario():
    assert "quad-mj view" in (ROOT / "scripts" / "view.sh").read_text()


@pytest.mark.parametrize("key", sorted(LOG_FIELDS))
def test_every_log_field_is_documented(key):
    assert f"| `{key}` |" in FORMATS


@pytest.mark.parametrize("key", sorted(METRIC_DOCS))
def test_every_metric_is_documented(key):
    assert f"| `{key}` |" in FORMATS


def _example(name: str) -> str:
    m = re.search(r"```python\n# " + re.escape(name) + r"\n(.*?)```", CONTROLLERS, re.S)
    assert m, f"docs/controllers.md has no python example starting '# {name}'"
    return m.group(1)


def test_the_custom_controller_example_runs_through_the_cli(tmp_path):
    (tmp_path / "my_ctrl.py").write_text(_example("my_ctrl.py"))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", str(out),
           "--set", f"controller.module={tmp_path / 'my_ctrl.py'}", "--set", "controller.name=pd",
           "--set", "trajectory.kind=hover", "--set", "sim.duration=4", "--set", "disturbance.enabled=false",
           "--set", "events.mass_drop.enabled=false", "--set", "sim.initial_position=[0,0,1]"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["rmse_z"] < 0.01 and m["diverged"] is False


def test_a_bad_params_key_for_the_custom_controller_is_a_config_error(tmp_path):
    (tmp_path / "my_ctrl.py").write_text(_example("my_ctrl.py"))
    cmd = [sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", str(tmp_path / "x"),
           "--set", f"controller.module={tmp_path / 'my_ctrl.py'}", "--set", "controller.name=pd",
           "--set", "controller.params.kpp=3"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert "controller.params.kpp: unknown key (did you mean 'controller.params.kp'?)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_the_readme_gives_the_number_of_tests_this_run_collected(request):
    """The README's test count is the suite's: checked whenever the whole suite is collected (no -m,
    -k or file arguments), as ./scripts/test.sh and CI run it."""
    cfg = request.config
    whole = not cfg.option.markexpr and not cfg.option.keyword and all(
        Path(a).resolve() == ROOT / "tests" for a in cfg.args)
    if not whole:
        pytest.skip("only a part of the suite is collected")
    m = re.search(r"\*\*([\d,]+) tests\*\*", README)
    assert m, "README 'Tests' gives no '**N tests**'"
    assert int(m[1].replace(",", "")) == len(request.session.items)


# ------------------------------------------------------------------ the landing page and the pages it links
def _pages() -> dict[str, str]:
    """README.md and every docs/*.md, by path relative to the repository."""
    return {"README.md": README, **{f"docs/{p.name}": p.read_text() for p in sorted(DOCS.glob("*.md"))}}


def _prose(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def _commands(text: str) -> list[str]:
    """The command lines of a page's bash blocks that start with ``quad-mj`` (comments dropped)."""
    return [ln.split("  #")[0].strip() for block in re.findall(r"```bash\n(.*?)```", text, re.S)
            for ln in block.splitlines() if ln.strip().startswith("quad-mj ")]


def _mentions(text: str) -> list[str]:
    """The inline `quad-mj ...` of a page's prose that are not a synopsis (no [options], DIR, CONFIG, ...)."""
    return [s for s in re.findall(r"`(quad-mj [^`]+)`", _prose(text))
            if not re.search(r"\[|\.\.\.|…|\b[A-Z]{3,}\b|<|\|", s)]


def test_every_quad_mj_command_of_the_readme_and_its_moved_pages_parses():
    """Each command line the README and the pages its sections moved to give is one the CLI accepts as
    written; each command their prose mentions names a real subcommand and real options of it."""
    import argparse

    from quad_mj.apps.cli import _parser

    pages = {"README.md": README, **{f"docs/{n}": (DOCS / n).read_text() for n in MOVED}}
    (sub,) = [a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)]
    seen = 0
    for page, text in pages.items():
        for cmd in _commands(text):
            try:
                _parser().parse_args(shlex.split(cmd)[1:])
            except SystemExit:
                pytest.fail(f"{page}: `{cmd}` is not a valid quad-mj command line")
            seen += 1
        for span in _mentions(text):
            words = shlex.split(span)[1:]
            if words == ["--help"]:
                continue
            assert words[0] in sub.choices, f"{page}: `{span}`: no subcommand {words[0]!r}"
            known = sub.choices[words[0]]._option_string_actions
            for w in words[1:]:
                assert not w.startswith("-") or w.split("=")[0] in known, f"{page}: `{span}`: no option {w}"
            seen += 1
    assert seen >= 40  # the README's five, the command line page's list, the claims' and the speed page's


def test_the_readme_names_the_five_things_with_a_command_each():
    things = re.search(r"^## What people do with it\n(.*?)^## ", README, re.S | re.M)
    assert things, "README has no 'What people do with it' section"
    items = re.split(r"^\d\. ", things[1], flags=re.M)[1:]
    assert len(items) == 5
    for item in items:
        assert len(_commands(item)) == 1, item.splitlines()[0]


def test_the_tiers_the_readme_names_are_registered_markers():
    tests = re.search(r"^## Tests\n(.*?)^## ", README, re.S | re.M)
    assert tests, "README has no 'Tests' section"
    registered = re.findall(r'^\s*"(\w+):', (ROOT / "pyproject.toml").read_text(), re.M)
    for marker in ("slow", "browser", "ray", "ray_cluster"):
        assert f"`{marker}`" in tests[1] and marker in registered, marker
    assert "./scripts/test.sh --fast" in tests[1]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_relative_link_of_the_readme_and_docs_resolves():
    """Links into docs/ (and the docs' links to one another, to figures and to sections) reach a file and,
    with a #fragment, one of its headings."""
    pages = _pages()
    bad = []
    for page, text in pages.items():
        for target in re.findall(r"\]\(([^)\s]+)\)", _prose(text)):
            if re.match(r"[a-z]+:", target):
                continue  # https:, mailto:
            path, _, frag = target.partition("#")
            dest = (ROOT / page).parent / path if path else ROOT / page
            rel = dest.resolve().relative_to(ROOT).as_posix() if dest.exists() else None
            if rel is None:
                bad.append(f"{page}: {target}: no such file")
            elif frag and rel.endswith(".md"):
                heads = re.findall(r"^#+ (.*)$", _prose((ROOT / rel).read_text()), re.M)
                if frag not in {_anchor(h) for h in heads}:
                    bad.append(f"{page}: {target}: no such heading in {rel}")
    assert not bad, "\n".join(bad)


def test_the_readme_links_every_docs_page():
    linked = set(re.findall(r"\]\(docs/([\w.-]+\.md)", README))
    assert {p.name for p in DOCS.glob("*.md")} <= linked


def test_every_config_section_is_in_the_formats_page():
    from quad_mj.config import Config

    for f in dataclasses.fields(Config):
        assert f"| `{f.name}` |" in FORMATS, f"docs/formats.md: config section '{f.name}' is not in its table"


def test_every_folder_the_layout_names_exists():
    """The README's Layout section is a map of the folders: each one it names is there."""
    layout = re.search(r"^## Layout\n+```\n(.*?)```", README, re.S | re.M)
    assert layout, "README has no 'Layout' section with a folder map"
    folders = [tok for ln in layout[1].splitlines()
               for tok in re.match(r"((?:\S+/ ?)*)", ln)[1].split()]
    assert len(folders) >= 15, folders
    missing = [f for f in folders if not (ROOT / f).is_dir()]
    assert not missing, f"README Layout names folders that do not exist: {missing}"
