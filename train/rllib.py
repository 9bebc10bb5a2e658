"""Train one PPO policy shared by all agents with RLlib, on this machine or on a Ray cluster.

    python -m train.rllib --env target_detection_v0 --iterations 50 --out runs/td_rllib \\
        [--config n_vehicles=4 horizon=500] [--address HOST:PORT] [--env-runners 2] [--help]

For users who outgrow one machine: the PettingZoo ParallelEnv goes to RLlib through its
``ParallelPettingZooEnv`` wrapper and every agent maps to the one module ``shared`` (parameter
sharing, as ``train.ppo`` does with SuperSuit). RLlib's new API stack: ``--env-runners`` sampling
actors (0: sample in the driver), one learner. Without ``--address`` a local Ray is started with
``--num-cpus`` CPUs; with it, the run joins that cluster (``ray start --head`` there first).
Needs ``pip install -e '.[dist]'``.

Actions are clipped to the action space (``clip_actions=True``, ``normalize_actions=False``), so
the exported network is the action mean clipped to the Box, which ``eval.leaderboard.run`` loads as
``policy:DIR`` like a ``train.ppo`` policy.

Writes to ``--out``: ``manifest.json`` + ``weights.safetensors`` (the actor: RLlib's actor
encoder and the mean half of its ``pi`` head; never a pickle), ``checkpoints/iter_N/`` in the
same format, ``training_curve.json`` (periodic evaluations with ``eval.rollout`` against the best
analytic baseline on the target scenario's seeds, as ``train.ppo``: ``train.common``),
``progress.csv`` (per-iteration RLlib metrics), TensorBoard
logs in ``tb/`` and RLlib's own checkpoint in ``rllib_checkpoint/`` (trusted, local only: it
holds pickles).
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import csv
import pathlib
import sys
import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from marl_sampling import registry
from train import common

MODULE_ID = "shared"


@dataclass
class Args(common.TrainArgs):
    """RLlib PPO training of a shared policy (every field is a --flag)."""

    iterations: int = 20
    """RLlib training iterations (each samples --train-batch env steps)"""
    out: str = "runs/rllib_ppo"
    """output folder"""
    address: str = ""
    """Ray cluster address HOST:PORT (empty: start a local Ray)"""
    num_cpus: int = 2
    """CPUs of the local Ray (ignored with --address)"""
    env_runners: int = 0
    """RLlib sampling actors (0: sample in the driver)"""
    lr: float = 3e-4
    """optimiser step size"""
    train_batch: int = 2000
    """env steps sampled per iteration"""
    minibatch: int = 250
    """SGD minibatch size"""
    epochs: int = 5
    """SGD passes over each batch"""
    eval_every: int = 5
    """iterations between evaluations (0: only at the end)"""


def parse_args(argv=None) -> Args:
    return common.parse_args(Args, "python -m train.rllib", __doc__, argv)


def make_config(args: Args, env_name: str):
    """The RLlib ``PPOConfig`` of ``args`` for the registered RLlib env ``env_name``."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    return (
        PPOConfig()
        .environment(env_name, normalize_actions=False, clip_actions=True)
        .framework("torch")
        .env_runners(num_env_runners=args.env_runners)
        .multi_agent(
            policies={MODULE_ID},
            policy_mapping_fn=lambda agent_id, episode, **kw: MODULE_ID,
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(args.hidden),
                fcnet_activation="tanh",
                head_fcnet_hiddens=[],
                vf_share_layers=False,
            )
        )
        .training(
            lr=args.lr,
            train_batch_size_per_learner=args.train_batch,
            minibatch_size=args.minibatch,
            num_epochs=args.epochs,
        )
        .debugging(seed=args.seed)
    )


def actor_arrays(state: dict, act_dim: int) -> dict:
    """The runner's ``pi.i.weight/bias`` arrays from an RLlib PPO module's state dict: the
    actor encoder's linear layers, then the rows of the ``pi`` head that give the action mean
    (RLlib's diagonal Gaussian takes ``[mean, log_std]``)."""

    def linears(prefix):
        keys = sorted(
            (k for k in state if k.startswith(prefix) and k.endswith(".weight")),
            key=lambda k: int(k[len(prefix) :].split(".")[0]),
        )
        return [(state[k], state[k[: -len("weight")] + "bias"]) for k in keys]

    layers = linears("encoder.actor_encoder.net.mlp.")
    head = linears("pi.net.mlp.")
    if not layers or len(head) != 1:
        raise ValueError(f"unexpected RLlib module layout: {sorted(state)}")
    w, b = head[0]
    if w.shape[0] != 2 * act_dim:
        raise ValueError(f"pi head has {w.shape[0]} outputs, expected 2 x {act_dim}")
    layers.append((w[:act_dim], b[:act_dim]))
    arrays = {}
    for i, (w, b) in enumerate(layers):
        arrays[f"pi.{i}.weight"] = np.asarray(w, np.float32)
        arrays[f"pi.{i}.bias"] = np.asarray(b, np.float32)
    return arrays


def module_state(algo) -> dict:
    """NumPy state dict of the shared module (from the local env runner, or the learner)."""
    module = algo.get_module(MODULE_ID)
    if module is not None:
        return {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()}
    weights = algo.learner_group.get_weights()[MODULE_ID]
    return {k: np.asarray(v) for k, v in weights.items()}


def train(args: Args) -> dict:
    try:
        import ray
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
        from ray.tune.registry import register_env
    except ImportError:
        raise ValueError("train.rllib needs Ray RLlib: pip install -e '.[dist]'") from None

    config = common.parse_overrides(args.config)
    spec = registry.spec(args.env)  # ValueError for an unknown id
    if spec.kind != "parallel":
        raise ValueError(
            f"--env {args.env} is a single-agent Gymnasium env: train it with "
            "python -m train.ppo --algo ppo/sac"
        )
    if args.iterations < 1:
        raise ValueError(f"--iterations must be positive, got {args.iterations}")
    common.set_torch_threads(args.torch_threads)
    probe = marl_sampling.make(args.env, **config)  # ValueError for a bad override
    act_dim = int(probe.action_space(probe.possible_agents[0]).shape[0])
    probe.close()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    env_name = f"marl_sampling/{args.env}"
    register_env(
        env_name, lambda ctx: ParallelPettingZooEnv(marl_sampling.make(args.env, **config))
    )
    started = not ray.is_initialized()
    if started:
        kw = {"address": args.address} if args.address else {"num_cpus": args.num_cpus}
        ray.init(**kw, include_dashboard=False, log_to_driver=False)
    evaluator = common.Evaluator(args.env, out, args.eval_scenario, args.eval_episodes)
    curve = evaluator.curve
    base_value = curve["baseline_value"]
    from torch.utils.tensorboard import SummaryWriter

    algo = make_config(args, env_name).build_algo()
    writer = SummaryWriter(str(out / "tb"))
    start = time.perf_counter()
    steps = 0
    rows = []

    def export(path, extra=None):
        common.write_policy_dir(
            path,
            actor_arrays(module_state(algo), act_dim),
            args.env,
            args.hidden,
            {"algo": "rllib_ppo", **(extra or {})},
        )

    def checkpoint(iteration):
        path = out / "checkpoints" / f"iter_{iteration}"
        export(path)
        value = evaluator(path, steps, rows[-1]["episode_return_mean"] if rows else None)["mean"]
        writer.add_scalar("eval/primary_metric", value, steps)
        writer.add_scalar("eval/baseline", base_value, steps)

    try:
        for it in tqdm(range(1, args.iterations + 1), disable=not args.progress, unit="iter"):
            result = algo.train()
            runners = result.get("env_runners", {})
            steps = int(result.get("num_env_steps_sampled_lifetime", steps))
            row = {
                "iteration": it,
                "env_steps": steps,
                "episode_return_mean": runners.get("episode_return_mean", float("nan")),
                "episode_len_mean": runners.get("episode_len_mean", float("nan")),
                "time_s": round(time.perf_counter() - start, 2),
            }
            rows.append(row)
            writer.add_scalar("rllib/episode_return_mean", row["episode_return_mean"], steps)
            if (args.eval_every and it % args.eval_every == 0) or it == args.iterations:
                checkpoint(it)
        wall = time.perf_counter() - start
        with open(out / "progress.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        export(
            out,
            {
                "trained_timesteps": steps,
                "iterations": args.iterations,
                "config": config,
                "seed": args.seed,
                "wall_time_s": round(wall, 1),
            },
        )
        algo.save_to_path(str((out / "rllib_checkpoint").resolve()))
    finally:
        writer.close()
        algo.stop()
        if started:
            ray.shutdown()
    return {"out": str(out), "wall_time_s": wall, "env_steps": steps, **curve}


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        result = train(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    last = result["value"][-1] if result["value"] else float("nan")
    print(
        f"trained {args.env} for {args.iterations} iterations ({result['env_steps']} env steps) "
        f"in {result['wall_time_s']:.0f} s; eval {last:.3f} vs {result['baseline']} "
        f"{result['baseline_value']:.3f}; policy in {result['out']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
