"""Every script of examples/ runs to its end, prints what it reports, and prints the same twice."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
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


def run_example(path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(path)],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.name in TRAINS else p for p in EXAMPLES],
    ids=lambda p: p.name,
)
def test_example_runs(path):
    """Each example is seeded end to end (the env, its action spaces, the learner): two runs
    print the same text, numbers included."""
    first, second = run_example(path), run_example(path)
    for done in (first, second):
        assert done.returncode == 0, done.stderr[-3000:]
    assert EXPECTED[path.name] in first.stdout
    assert any(c.isdigit() for c in first.stdout)
    assert printed(first.stdout) == printed(second.stdout)


def printed(stdout: str) -> list[str]:
    """The lines an example prints, without TorchRL's log lines (they carry a timestamp)."""
    return [line for line in stdout.splitlines() if "[torchrl][" not in line]
