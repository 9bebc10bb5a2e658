"""Seconds per episode of ``eval.leaderboard.run`` with and without the sandbox
(``python -m eval.perf sandbox``).

The submit's case: the shipped ``policies/td_ippo_bc`` on the smoke suite's ``td-smoke`` scenario
(``target_detection_v0``, four vehicles, 300 steps), one runner process (``workers=1``), as
``eval.leaderboard.run.run`` plays it with ``sandbox=None`` and with
``eval.leaderboard.sandbox.Limits()`` (bubblewrap where it is usable, else the process sandbox; the
label says which), after one unsandboxed warm-up run (imports and numba cache loads). Each figure is
the best of three runs, alternating, so both figures of a pair see the same load: wall time (the
sandboxed policy acts in a second process, whose CPU time this process's clock would not count) and
CPU time (this process's and its sandbox worker interpreter's, read from ``/proc`` just before the
worker is killed; it does not grow with the load of the shared machine, as the wall time does). A
run's figure is its time over its episodes: the sandbox's start (one worker per run, reused over its
episodes) is spread over them, which is why it is given for the scenario's own two episodes (a
submission) and for eight. Then the same two episodes as a user runs them, ``python -m
eval.leaderboard.run`` with and without ``--sandbox`` in a fresh process each (best of three, wall
time over the episodes: the runner's imports and numba cache loads are in both, and the worker
starts while the runner builds its env). Also: the worker's start alone (the sandboxed policy built
and reset once, in this warm process) and one ``act`` round trip, against the same policy's ``act``
here.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile
import time

import marl_sampling
from eval.leaderboard import run
from eval.leaderboard.policies import make_policy
from eval.leaderboard.sandbox import Limits, SandboxedPolicy, _cpu_seconds, isolation_mode
from eval.leaderboard.suites import get_scenario

SCENARIO = "td-smoke"
POLICY = "policy:policies/td_ippo_bc"


def _policy_spec() -> str:
    root = pathlib.Path(__file__).resolve().parents[2]
    return f"policy:{root / POLICY.partition(':')[2]}"


def _run_seconds(folder: pathlib.Path, spec: str, episodes: int, sandbox) -> tuple:
    """(wall s, CPU s) per episode of ``eval.leaderboard.run.run``: the CPU time of this process
    and of its sandbox workers (each read just before the worker is killed)."""
    workers_cpu = []
    close = SandboxedPolicy.close

    def counted_close(self):
        pid = None if self.broken else self._python_pid()
        if pid is not None:
            workers_cpu.append(_cpu_seconds(pid))
        close(self)

    out = folder / f"r{time.monotonic_ns()}.json"
    SandboxedPolicy.close = counted_close
    try:
        start, cpu = time.perf_counter(), time.process_time()
        result = run.run(SCENARIO, spec, out, episodes=episodes, workers=1, progress=False,
                         sandbox=sandbox)  # fmt: skip
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    finally:
        SandboxedPolicy.close = close
    if result["failures"]:
        raise RuntimeError(f"{result['failures']} sandboxed episode(s) failed: see {out}")
    return seconds / episodes, (cpu + sum(workers_cpu)) / episodes


def _command_seconds(folder: pathlib.Path, spec: str, episodes: int, sandbox: bool) -> float:
    """Wall seconds per episode of ``python -m eval.leaderboard.run`` in a fresh process (its
    imports and numba cache loads counted, as a user sees them)."""
    root = pathlib.Path(__file__).resolve().parents[2]
    out = folder / f"c{time.monotonic_ns()}.json"
    argv = [sys.executable, "-m", "eval.leaderboard.run", "--scenario", SCENARIO, "--policy",
            spec, "--out", str(out), "--episodes", str(episodes), "--workers", "1",
            "--quiet"]  # fmt: skip
    start = time.perf_counter()
    subprocess.run([*argv, *(["--sandbox"] if sandbox else [])], cwd=root, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    return (time.perf_counter() - start) / episodes


def _startup_and_act(spec: str, limits) -> tuple[float, float, float]:
    scenario = get_scenario(SCENARIO)
    env = marl_sampling.make(scenario.env, **scenario.config)
    obs, _ = env.reset(seed=0)
    start = time.perf_counter()
    sandboxed = SandboxedPolicy(spec, scenario.env, scenario.config, limits)
    sandboxed.reset(0)
    startup = time.perf_counter() - start
    local = make_policy(spec, env)
    local.reset(0)
    calls = 200
    timed = []
    for policy in (sandboxed, local):
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(calls):
                policy.act(obs)
            best = min(best, (time.perf_counter() - start) / calls)
        timed.append(best)
    sandboxed.close()
    env.close()
    return startup, timed[0], timed[1]


def perf_sandbox(seconds: float) -> list[tuple[str, float]]:
    """The rows of ``python -m eval.perf sandbox`` (``seconds`` is not used: each figure is
    the best of three whole runs)."""
    limits = Limits()
    mode = isolation_mode(limits)
    spec = _policy_spec()
    rows = []
    with tempfile.TemporaryDirectory(prefix="marl-perf-sandbox-") as tmp:
        folder = pathlib.Path(tmp)
        _run_seconds(folder, spec, 1, None)  # warm-up: imports, numba cache loads
        for episodes in (2, 8):
            plain, boxed = (float("inf"),) * 2, (float("inf"),) * 2
            for _ in range(3):
                plain = tuple(map(min, plain, _run_seconds(folder, spec, episodes, None)))
                boxed = tuple(map(min, boxed, _run_seconds(folder, spec, episodes, limits)))
            name = f"{SCENARIO} x{episodes}"
            rows += [
                (f"{name}, eval.leaderboard.run (ms/episode)", plain[0] * 1e3),
                (f"{name}, eval.leaderboard.run {mode} sandbox (ms/episode)", boxed[0] * 1e3),
                (f"{name}, ratio sandbox / eval.leaderboard.run", boxed[0] / plain[0]),
                (f"{name}, eval.leaderboard.run (CPU ms/episode)", plain[1] * 1e3),
                (f"{name}, {mode} sandbox, runner + worker (CPU ms/episode)", boxed[1] * 1e3),
                (f"{name}, ratio of CPU time", boxed[1] / plain[1]),
            ]
        plain, boxed = float("inf"), float("inf")
        for _ in range(3):
            plain = min(plain, _command_seconds(folder, spec, 2, False))
            boxed = min(boxed, _command_seconds(folder, spec, 2, True))
        rows += [
            (f"python -m eval.leaderboard.run, {SCENARIO} x2 (ms/episode)", plain * 1e3),
            (
                f"python -m eval.leaderboard.run --sandbox ({mode}), {SCENARIO} x2 (ms/episode)",
                boxed * 1e3,
            ),
            ("python -m eval.leaderboard.run, ratio --sandbox / plain", boxed / plain),
        ]
        startup, remote, local = _startup_and_act(spec, limits)
    return rows + [
        (f"{mode} worker start, policy built and reset (ms)", startup * 1e3),
        (f"{mode} sandboxed act round trip (ms)", remote * 1e3),
        ("in-process act of the same policy (ms)", local * 1e3),
    ]
