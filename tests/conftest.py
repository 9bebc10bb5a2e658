"""Test tiers.

``slow`` (registered in ``pyproject.toml``) marks the tests that train a policy, start Ray, soak
an env or reproduce a figure, by hand; this file adds it to every test whose stored duration
(``tests/durations.json``: seconds of setup, call and teardown, measured in a run of the whole
suite) exceeds ``FAST_LIMIT_S``. ``make test`` runs every test; ``make test-fast`` (``pytest -m
"not slow"``) the rest, in under a minute on the 2-core machine. A new test is fast until the
file is refreshed, which a run of the suite does when asked:

    MARL_TEST_DURATIONS=tests/durations.json python -m pytest -n 2

Numerics: the suite runs in the package's portable numerics mode (``marl_sampling._numerics``),
set up here before any test module imports numpy; the header of a run names the mode, and
``tests/core/test_numerics.py`` checks that it is in force.
"""

from __future__ import annotations

import json
import os
import pathlib
from collections import defaultdict

import pytest

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)
from marl_sampling import _numerics

DURATIONS = pathlib.Path(__file__).with_name("durations.json")
FAST_LIMIT_S = 0.5

_measured: dict = defaultdict(float)


def stored_durations(path=DURATIONS) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects by marker
def pytest_collection_modifyitems(config, items):
    durations = stored_durations()
    for item in items:
        if durations.get(item.nodeid, 0.0) > FAST_LIMIT_S:
            item.add_marker(pytest.mark.slow)


def pytest_report_header(config):
    return f"marl_sampling numerics: {_numerics.mode()} ({_numerics.MODE_VARIABLE} selects it)"


def pytest_runtest_logreport(report):
    if os.environ.get("MARL_TEST_DURATIONS"):
        _measured[report.nodeid] += report.duration


def pytest_sessionfinish(session):
    out = os.environ.get("MARL_TEST_DURATIONS")
    if not out or hasattr(session.config, "workerinput"):  # the xdist controller writes it
        return
    previous = stored_durations(pathlib.Path(out))  # keep what this run did not run
    previous.update({k: round(v, 3) for k, v in _measured.items()})
    pathlib.Path(out).write_text(json.dumps(dict(sorted(previous.items())), indent=0) + "\n")
