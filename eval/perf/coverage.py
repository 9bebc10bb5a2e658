"""Cost of the chapter-5 baselines' ``act``: ``python -m eval.perf.coverage [--seconds S]``.

The budget: an ``act`` for the default five vehicles should cost under 10% of a
``gp_coverage_v0`` step. Figures, all on one core:

* the env step of the default scenario (``gp_coverage_v0``, fixed actions, at the window the
  default episode reaches), steps/s and ms;
* ``act`` of ``stc_splay_uniform`` and ``stc_splay`` on the default scenario, and of
  ``explore_exploit`` in its exploit phase (on a stationary field, sigma = 1.5 km, tau = 4 h,
  ``scales_known=False``), each timed by ``eval.perf.timing.rate`` on an observation of a running
  episode (their per-step state, the previous path coordinates, makes repeated calls
  representative);
* ``explore_exploit`` in its explore phase: every call may feed the scale filter, so repeated
  calls on one observation are not representative; the figure is the mean over the explore
  steps of ``episodes`` real episodes (seeds 0, 1, ...), and its largest single call;
* each ``act`` as a fraction of the env step.

The plan (transform, STC path) is built once per config and cached; its one-off cost is printed
too (a fresh build after a warm-up, cache cleared; ``explore_exploit`` pays it once, at the
switch).
"""

from __future__ import annotations

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from eval.perf.timing import rate  # first: it pins BLAS to one thread before NumPy loads

# isort: split

import marl_sampling
from baselines import stc_splay
from baselines.explore_exploit import ExploreExploitPolicy
from baselines.stc_splay import StcSplayPolicy, StcSplayUniformPolicy
from marl_sampling.fields.scales import ConstantScales

ENV = "gp_coverage_v0"
STATIONARY = {"sigma_x": 1.5, "sigma_y": 1.5, "tau": 4.0}


def _warm_episode(env, policy, steps: int, seed: int = 0):
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    for _ in range(steps):
        obs, *_ = env.step(policy.act(obs))
    return obs


def perf_coverage_baselines(seconds: float, episodes: int = 2) -> list[tuple[str, float]]:
    """Rows (label, value) of the figures in the module docstring."""

    rows = []
    env = marl_sampling.make(ENV, horizon=8000)  # 2000 h, past any timed run
    env.reset(seed=0)
    fixed = {a: np.array([0.3, 0.2], dtype=np.float32) for a in env.agents}
    rng = np.random.default_rng(0)
    for _ in range(96):  # a default episode's worth of measurements in the window
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    step_rate = rate(lambda: env.step(fixed), 1, seconds)
    step_ms = 1e3 / step_rate
    rows.append((f"{ENV} default step, window {len(env._map)} (steps/s)", step_rate))
    rows.append((f"{ENV} default step (ms)", step_ms))

    default = marl_sampling.make(ENV)
    StcSplayUniformPolicy(default)  # warm-up: first-call imports and numba
    stc_splay._build_plan.cache_clear()
    start = time.perf_counter()
    StcSplayPolicy(default)
    rows.append(("stc_splay plan, built once per config (ms)", 1e3 * (time.perf_counter() - start)))

    for cls in (StcSplayUniformPolicy, StcSplayPolicy):
        e = marl_sampling.make(ENV)
        pol = cls(e)
        obs = _warm_episode(e, pol, 40)
        ms = 1e3 / rate(lambda p=pol, o=obs: p.act(o), 1, seconds)
        rows.append((f"{cls.name} act, 5 vehicles (ms)", ms))
        rows.append((f"{cls.name} act / env step", ms / step_ms))

    cfg = {"scales_known": False, "scales": ConstantScales(**STATIONARY)}
    explore_times, worst = [], 0.0
    for seed in range(episodes):
        e = marl_sampling.make(ENV, **cfg)
        pol = ExploreExploitPolicy(e)
        obs, _ = e.reset(seed=seed)
        pol.reset(seed)
        while e.agents:
            explore = pol.mode == "explore"
            start = time.perf_counter()
            act = pol.act(obs)
            took = time.perf_counter() - start
            if explore and pol.mode == "explore":
                explore_times.append(took)
                worst = max(worst, took)
            obs, *_ = e.step(act)
    explore_ms = 1e3 * float(np.mean(explore_times))
    rows.append(
        (f"explore_exploit act, explore phase, mean of {len(explore_times)} (ms)", explore_ms)
    )
    rows.append(("explore_exploit act, explore phase, largest call (ms)", 1e3 * worst))
    rows.append(("explore_exploit act, explore phase / env step", explore_ms / step_ms))
    e = marl_sampling.make(ENV, **cfg)
    pol = ExploreExploitPolicy(e)
    obs, _ = e.reset(seed=0)
    pol.reset(0)
    while pol.mode == "explore":
        obs, *_ = e.step(pol.act(obs))
    for _ in range(8):
        obs, *_ = e.step(pol.act(obs))
    ms = 1e3 / rate(lambda: pol.act(obs), 1, seconds)
    rows.append(("explore_exploit act, exploit phase (ms)", ms))
    rows.append(("explore_exploit act, exploit phase / env step", ms / step_ms))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.coverage", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    for label, value in perf_coverage_baselines(args.seconds):
        print(f"coverage   {label:62s} {value:12,.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
