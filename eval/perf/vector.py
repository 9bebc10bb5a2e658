"""Speed of the batched envs: ``python -m eval.perf vector`` (one core).

``perf_vector(seconds)`` steps ``marl_sampling.make_vec`` copies with random actions (drawn
beforehand, horizons long enough that no copy resets) and reports env-steps/s (copies x steps per
second) and microseconds per env-step, beside the single PettingZoo env in the same run:

* ``target_detection_v0``, N = 10, kinematic, B = 1, 16, 64, 256, 1024, and the ratio of B = 256
  to the single env;
* ``target_detection_v0`` in quadrotor mode (Dryden gusts, mutual downwash) at B = 1, 16, 64,
  256;
* ``target_detection_v0`` kinematic at B = 256 with ``threaded=True`` (the predict step over
  numba's threads) at 1 and 2 threads, in a subprocess allowed two threads;
* ``proximity_flight_v0`` (three agents under one upper vehicle, 6-DOF at 200 Hz with mutual
  downwash, probes and locators; its batched task) at B = 1, 16, 64, 256, with the cost per
  env-step and the ratio of B = 256 to the single env, and at B = 256 with ``threaded=True``
  (fleets and locators over numba's threads) at 1 and 2 threads, as above;
* ``gp_coverage_v0`` (its copies are stepped one after another, ``envs.vector.LoopTask``) at
  B = 16, after 200 steps (its map's largest window in the default scenario: a step's GP algebra
  grows with the window).

Each figure is the best of three timed runs of at least ``seconds`` (``eval.perf.timing.rate``: CPU
time, the threaded figures wall time), after a warm-up step (numba compile excluded).
"""

from __future__ import annotations

from eval.perf.timing import rate  # pins the thread counts to one; numpy is imported after it

# isort: split

import json
import os
import subprocess
import sys
import time

import numpy as np

import marl_sampling
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind


def _vec_rate(env_id, B, seconds, warm=0, clock=None, **config):
    vec = marl_sampling.make_vec(env_id, B, **config)
    vec.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (8,) + vec.action_space.shape)
    for k in range(warm):
        vec.step(actions[k % 8])
    ticks = iter(range(10**12))
    return rate(lambda: vec.step(actions[next(ticks) % 8]), B, seconds, clock or time.process_time)


THREADED = """
import json
import sys
import time
import numba
from eval.perf.vector import _vec_rate
for k in (1, 2):
    numba.set_num_threads(k)
    r = _vec_rate(sys.argv[2], 256, float(sys.argv[1]), clock=time.perf_counter,
                  threaded=True, **json.loads(sys.argv[3]))
    print(k, r)
"""


def _threaded_rates(seconds, env_id="target_detection_v0", config=None) -> dict:
    """{threads: env-steps/s} of the threaded batched env at B = 256, from a subprocess whose
    numba may use two threads (this process pinned itself to one)."""

    config = {"horizon": 10**9} if config is None else config
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    out = subprocess.run(
        [sys.executable, "-c", THREADED, str(seconds), env_id, json.dumps(config)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return {int(k): float(v) for k, v in (line.split() for line in out.splitlines())}


def _single_rate(env_id, seconds, warm=0, **config):
    env = marl_sampling.make(env_id, **config)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1, 1, 2) for a in env.agents} for _ in range(8)]
    for k in range(warm):
        env.step(actions[k % 8])
    ticks = iter(range(10**12))
    return rate(lambda: env.step(actions[next(ticks) % 8]), 1, seconds)


def perf_vector(seconds: float) -> list[tuple[str, float]]:
    rows = []
    td = {"horizon": 10**9}
    single = _single_rate("target_detection_v0", seconds, **td)
    rows.append(("target_detection_v0 kinematic N=10, single env (env-steps/s)", single))
    at = {}
    for B in (1, 16, 64, 256, 1024):
        at[B] = _vec_rate("target_detection_v0", B, seconds, **td)
        rows.append((f"target_detection_v0 kinematic N=10, B={B:4d} (env-steps/s)", at[B]))
        cost = 1e6 / at[B]
        rows.append((f"target_detection_v0 kinematic N=10, B={B:4d} (us per env-step)", cost))
    rows.append(("target_detection_v0 kinematic, B=256 / single env", at[256] / single))
    for k, r in _threaded_rates(seconds).items():
        rows.append((f"target_detection_v0 kinematic N=10, B= 256, {k} thread(s) (env-steps/s)", r))
    quad = {**td, "dynamics": "quadrotor", "wind": UniformWind(2.0, 0.3) + DrydenGusts()}
    single_q = _single_rate("target_detection_v0", seconds, **quad)
    rows.append(("target_detection_v0 quadrotor N=10, single env (env-steps/s)", single_q))
    for B in (1, 16, 64, 256):
        q = _vec_rate("target_detection_v0", B, seconds, **quad)
        rows.append((f"target_detection_v0 quadrotor N=10, B={B:4d} (env-steps/s)", q))
    rows += perf_proximity_vector(seconds)
    # gp_coverage_v0's step grows with its map's window: fill it first (200 steps, the largest
    # window of the default scenario), as eval.perf gp_coverage does
    env_id, cfg, warm = "gp_coverage_v0", {"horizon": 8000}, 200
    single = _single_rate(env_id, seconds, warm, **cfg)
    rows.append((f"{env_id}, single env (env-steps/s)", single))
    rows.append((f"{env_id}, B=  16 (env-steps/s)", _vec_rate(env_id, 16, seconds, warm, **cfg)))
    return rows


def perf_proximity_vector(seconds: float) -> list[tuple[str, float]]:
    """``proximity_flight_v0``'s rows: the single env, then B = 1, 16, 64, 256 (env-steps/s
    and microseconds per env-step) and the ratio of B = 256 to the single env (no agent reaches
    its goal: ``goal_radius`` 1e-9 m, so every copy keeps its three agents)."""
    env_id, cfg = "proximity_flight_v0", {"horizon": 10**6, "goal_radius": 1e-9}
    rows = []
    single = _single_rate(env_id, seconds, **cfg)
    rows.append((f"{env_id}, single env (env-steps/s)", single))
    at = {}
    for B in (1, 16, 64, 256):
        at[B] = _vec_rate(env_id, B, seconds, **cfg)
        rows.append((f"{env_id}, B={B:4d} (env-steps/s)", at[B]))
        rows.append((f"{env_id}, B={B:4d} (us per env-step)", 1e6 / at[B]))
    rows.append((f"{env_id}, B=256 / single env", at[256] / single))
    for k, r in _threaded_rates(seconds, env_id, cfg).items():
        rows.append((f"{env_id}, B= 256, {k} thread(s) (env-steps/s)", r))
    return rows
