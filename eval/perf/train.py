"""Training throughput of the three trainers: ``python -m eval.perf train`` (or ``python -m
eval.perf.train [--scale X]``).

Each trainer trains ``target_detection_v0`` (N = 10 agents, ``TRAIN_CONFIG``) in one run, the
periodic evaluations off (``--no-evaluate``), torch on one thread, and reports agent-steps/s
(copies x agents x steps per second) split into

* collection: the agent-steps collected over the seconds spent collecting them (env steps,
  the policy's forward passes, the framework's bookkeeping);
* updates: the same agent-steps over the seconds spent in the gradient updates on them;
* end to end: over the run's wall time (setup excluded; both parts, logging, checkpoints).

The trainers and their settings (``SETTINGS``; the BenchMARL one is ``train.benchmarl``'s
default, the SB3 ones are ``train.ppo`` flags):

* BenchMARL MAPPO (``train.benchmarl``): B = 200 copies, 20,000 frames (200,000 agent-steps)
  per batch, 3 passes over it in minibatches of 1,000 frames (60 updates; BenchMARL's default
  is 45 passes of 15 minibatches of 400 frames over 6,000), MLP 64x64 for the actor and for the
  critic on the global state; timings from BenchMARL's own ``timers/collection_time`` and
  ``timers/training_time``;
* ``train.ppo`` with the SB3 adapter (``--vectorise team``): B = 16 copies (160 sub-envs),
  SB3's PPO defaults (``--n-steps 256``, ``--batch-size 256``, ``--n-epochs 10``, as
  ``train.ppo``'s); timings of SB3's ``collect_rollouts`` and ``train`` (``train.ppo.Timed``);
* ``train.ppo`` with SuperSuit (``--vectorise supersuit``): the same PPO settings over 16
  PettingZoo envs stepped one after another in this process.

``--scale`` multiplies every budget (default 1: 3 BenchMARL batches, 2 SB3 rollouts each).
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import os
import platform
import sys
import tempfile

from train import benchmarl as tb
from train import ppo

ENV = "target_detection_v0"
#: the training config of the measurements (and of the README's learning run)
TRAIN_CONFIG = {"n_vehicles": 10, "horizon": 100, "info_gain_weight": 1.0}
SB3_FLAGS = {"n_envs": 16, "n_steps": 256, "batch_size": 256, "n_epochs": 10}  # SB3's PPO


def config_flags() -> list[str]:
    return [f"{k}={v}" for k, v in TRAIN_CONFIG.items()]


def rows_of(label: str, steps: int, collect_s: float, update_s: float, wall_s: float) -> list:
    return [
        (f"{label}: collection (agent-steps/s)", steps / collect_s),
        (f"{label}: updates (agent-steps/s)", steps / update_s),
        (f"{label}: end to end (agent-steps/s)", steps / wall_s),
    ]


def perf_benchmarl(scale: float = 1.0, out=None) -> list[tuple[str, float]]:
    with tempfile.TemporaryDirectory() as tmp:
        defaults = tb.Args()
        frames = max(1, round(3 * scale)) * defaults.frames_per_batch
        args = tb.Args(task=ENV, config=config_flags(), frames=frames, evaluate=False,
                       out=str(out or tmp), progress=False)  # fmt: skip
        r = tb.train(args)
    n = r["agent_steps"]
    return rows_of("BenchMARL MAPPO, B=200", n, r["collection_time"], r["training_time"],
                   r["wall_time_s"])  # fmt: skip


def perf_sb3(vectorise: str, scale: float = 1.0) -> list[tuple[str, float]]:
    per_rollout = SB3_FLAGS["n_envs"] * TRAIN_CONFIG["n_vehicles"] * SB3_FLAGS["n_steps"]
    with tempfile.TemporaryDirectory() as tmp:
        args = ppo.Args(env=ENV, config=config_flags(), timesteps=max(1, round(2 * scale))
                        * per_rollout, vectorise=vectorise, evaluate=False, out=tmp,
                        progress=False, **SB3_FLAGS)  # fmt: skip
        r = ppo.train(args)
    label = {"team": "train.ppo, SB3 adapter", "supersuit": "train.ppo, SuperSuit"}[vectorise]
    return rows_of(f"{label}, B=16", r["timesteps"], r["collect_s"], r["update_s"],
                   r["wall_time_s"])  # fmt: skip


def perf_train(seconds: float = 1.0, scale: float = 1.0) -> list[tuple[str, float]]:
    """Every trainer, one after another (``seconds`` is unused: the budgets are fixed)."""
    return perf_benchmarl(scale) + perf_sb3("team", scale) + perf_sb3("supersuit", scale)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.train", description=__doc__)
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies every budget")
    args = parser.parse_args(argv)
    import torch

    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"torch {torch.__version__}, one thread, {os.cpu_count()} cores; {ENV} "
          f"{TRAIN_CONFIG}")  # fmt: skip
    for label, value in perf_train(scale=args.scale):
        print(f"train {label:60s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
