"""Every script of examples/ runs to its end and prints what it reports."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
EXPECTED = {
    "gymnasium_make.py": "max_episode_steps: 500",
    "own_policy.py": "spiral: 200 steps",
    "pettingzoo_loop.py": "returns: {'quad_0'",
    "sb3_supersuit.py": "trained for 256 agent steps",
    "torchrl_env.py": "batched rollout: (4, 10, 2, 1)",
}


def test_every_example_is_checked():
    assert {p.name for p in EXAMPLES} == set(EXPECTED)


TRAINS = {"sb3_supersuit.py"}  # marked slow: it trains


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.name in TRAINS else p for p in EXAMPLES],
    ids=lambda p: p.name,
)
def test_example_runs(path):
    done = subprocess.run(
        [sys.executable, str(path)],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert EXPECTED[path.name] in done.stdout
