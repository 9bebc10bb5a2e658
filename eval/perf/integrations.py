"""Collection speed through the framework adapters: ``python -m eval.perf.integrations
[--seconds S] [--num-envs B] [--n-vehicles N]`` (one core).

Agent-steps/s (copies x agents x steps per second) of ``target_detection_v0`` (default N = 10
agents, B = 64 copies, kinematic mode, random actions), in one run:

* ``make_vec`` bare: ``TeamVectorEnv.step`` with actions drawn beforehand (the reference);
* TorchRL: ``marl_sampling.integrations.torchrl.make_env`` stepped by ``env.rollout(100)`` with
  TorchRL's ``RandomPolicy`` (auto-reset on, so each call resets every copy once), and by a
  ``step_and_maybe_reset`` loop (what a collector does), the random policy included;
* SB3: ``marl_sampling.integrations.sb3.make_vec_env`` (B N sub-envs) ``step`` with actions
  drawn beforehand.

Each figure is ``eval.perf.timing.rate``'s best of three runs of at least ``seconds``, after a
warm-up call (numba compile excluded); the ratios are to the bare figure of the same run. Run from a
checkout with the ``marl`` and ``train`` extras installed.
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import platform
import sys

import numpy as np

from eval.perf.timing import rate
from marl_sampling.envs.vector import make_vec

ENV = "target_detection_v0"


def perf_integrations(seconds: float, B: int = 64, N: int = 10) -> list[tuple[str, float]]:
    import torch

    torch.set_num_threads(1)
    from torchrl.envs.utils import RandomPolicy

    from marl_sampling.integrations.sb3 import make_vec_env
    from marl_sampling.integrations.torchrl import make_env

    config = {"n_vehicles": N}
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1.0, 1.0, (64, B, N, 2)).astype(np.float32)
    ticks = iter(range(10**12))
    work = B * N

    vec = make_vec(ENV, B, **config)
    vec.reset(seed=0)
    bare = rate(lambda: vec.step(pool[next(ticks) % 64]), work, seconds)
    rows = [(f"make_vec bare, B={B}, N={N} (agent-steps/s)", bare)]

    env = make_env(ENV, B, seed=0, **config)
    policy = RandomPolicy(env.full_action_spec)
    T = 100
    roll = rate(lambda: env.rollout(T, policy, break_when_any_done=False), T * work, seconds)
    rows.append((f"TorchRL env.rollout({T}), RandomPolicy (agent-steps/s)", roll))
    rows.append(("  ratio to bare", roll / bare))
    state = {"td": env.reset()}

    def collect():
        _, state["td"] = env.step_and_maybe_reset(policy(state["td"]))

    loop = rate(collect, work, seconds)
    rows.append(("TorchRL step_and_maybe_reset loop, RandomPolicy (agent-steps/s)", loop))
    rows.append(("  ratio to bare", loop / bare))

    venv = make_vec_env(ENV, B, seed=0, **config)
    venv.reset()
    flat = pool.reshape(64, B * N, 2)
    sb3 = rate(lambda: venv.step(flat[next(ticks) % 64]), work, seconds)
    rows.append((f"SB3 VecEnv step, {B * N} sub-envs (agent-steps/s)", sb3))
    rows.append(("  ratio to bare", sb3 / bare))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.integrations", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    parser.add_argument("--num-envs", type=int, default=64, help="copies B")
    parser.add_argument("--n-vehicles", type=int, default=10, help="agents N")
    args = parser.parse_args(argv)
    import torch

    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, torch {torch.__version__}, one thread")  # fmt: skip
    for label, value in perf_integrations(args.seconds, args.num_envs, args.n_vehicles):
        print(f"integrations {label:64s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
