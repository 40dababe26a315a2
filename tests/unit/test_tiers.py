"""The suite's own layout: every test carries its folder's tier marker, and the tests that start
processes carry ``subprocess`` (set in tests/conftest.py), so ``-m`` selects what a machine can run."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]
TESTS = Path(__file__).resolve().parents[1]


def test_every_collected_test_carries_its_folders_tier(request: pytest.FixtureRequest) -> None:
    for item in request.session.items:
        tier = Path(str(item.fspath)).relative_to(TESTS).parts[0]
        assert tier in ("unit", "integration", "system"), item.nodeid  # no test outside the tiers
        assert item.get_closest_marker(tier) is not None, item.nodeid


def test_a_test_that_starts_a_process_is_marked_and_one_that_does_not_is_not(pytester: pytest.Pytester) -> None:
    pytester.makeconftest((TESTS / "conftest.py").read_text())
    pytester.mkdir("unit")
    pytester.makepyfile(**{"unit/test_demo": '''
import subprocess, sys

def _helper():
    return subprocess.run([sys.executable, "-c", "pass"], check=True)

def test_direct():
    subprocess.run([sys.executable, "-c", "pass"], check=True)

def test_through_a_helper():
    _helper()

def test_in_process():
    assert 1 + 1 == 2
'''})
    result = pytester.runpytest("-q", "-m", "subprocess and unit", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, deselected=1)
