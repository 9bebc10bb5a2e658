"""Today's episodes equal those recorded before the batched refactor (``tests/recorded.py``)."""

from __future__ import annotations

import pytest

from tests import recorded

CASES = [(env_id, name) for env_id in recorded.CASES for name in recorded.CASES[env_id]]


@pytest.mark.parametrize(("env_id", "name"), CASES)
def test_episode_equals_the_recorded_one(env_id, name):
    want = recorded.load(env_id)[name]
    trace = recorded.play_case(env_id, name)
    assert len(trace) - 1 == want["steps"]
    assert recorded.trace_digest(trace) == want["digest"], f"{env_id} {name}: episode changed"


def test_the_recorded_cases_exercise_every_path():
    """The target-detection cases include captures and false declarations (the declaration
    path), and the digest sees a one-ulp change."""
    totals = {"captures": 0, "false": 0}
    for name in ("declaring", "small-domain", "declaring-static"):
        info = recorded.play_case("target_detection_v0", name)[-1][6]["quad_0"]
        totals["captures"] += info["total_captures"]
        totals["false"] += info["total_false_declarations"]
    assert totals["captures"] > 0 and totals["false"] > 0
    assert recorded.trace_digest([0.1]) != recorded.trace_digest([0.1 + 2**-56])
