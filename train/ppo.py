"""Train a policy with stable-baselines3: PPO shared by all agents of a PettingZoo env (parameter
sharing), or PPO / SAC on a single-agent Gymnasium env.

    python -m train.ppo --env target_detection_v0 --timesteps 200000 --out policies/td_ppo \\
        [--config n_vehicles=4 horizon=500] [--n-envs 4] [--n-cpus 2] [--seed 0] [--help]
    python -m train.ppo --env quadrotor_wind_v0 --algo ppo --timesteps 500000 \\
        --config task=hover --out policies/qw_ppo
    python -m train.ppo --env pitch_stand_v0 --algo sac --timesteps 100000 \\
        [--learning-starts 1000] [--buffer-size 100000] --out policies/pitch_sac

A team env (PettingZoo ParallelEnv) becomes a vector env with one sub-env per agent, so a
single SB3 PPO policy acts for every agent: by default (``--vectorise team``) through
``marl_sampling.integrations.sb3.make_vec_env``, ``--n-envs`` copies stepped together by the
batched env (``make_vec``; one process, ``--n-cpus`` unused; agents that leave early are padded
as that module documents); with ``--vectorise supersuit`` through SuperSuit
(``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1`` over ``--n-envs`` copies and
``--n-cpus`` processes). A single-agent
Gymnasium env (``quadrotor_wind_v0``, ``pitch_stand_v0``) trains with plain SB3 ``--algo ppo``
or ``--algo sac`` on ``--n-envs`` copies (``DummyVecEnv``; ``SubprocVecEnv``, one process per
copy, when ``--n-cpus`` > 1). SAC uses ``--learning-rate``, ``--batch-size``,
``--buffer-size`` and ``--learning-starts``; ``--n-steps`` is PPO's only.

Writes to ``--out``: ``manifest.json`` + ``weights.safetensors`` (the format ``eval.run`` loads
as ``ppo:DIR``, never a pickle; the actor only, the manifest records ``algo`` and how the
network's output becomes an action), ``checkpoints/step_N/`` in the same format, TensorBoard
logs in ``tb/``, ``training_curve.json`` (periodic evaluations with ``eval.rollout`` against the
best analytic baseline) and SB3's own ``sb3_model.zip`` for resuming training (trusted, local
only).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from dataclasses import dataclass

from train import common


@dataclass
class Args(common.TrainArgs):
    """SB3 training of a (shared) policy (CleanRL-style: every field is a --flag)."""

    timesteps: int = 100_000
    """total environment steps (summed over agents and copies)"""
    out: str = "policies/ppo"
    """output folder"""
    algo: str = "ppo"
    """ppo, or sac for single-agent Gymnasium envs"""
    n_envs: int = 2
    """env copies (each gives one sub-env per agent)"""
    n_cpus: int = 1
    """processes for the env copies (Gymnasium envs: > 1 gives one process per copy; team envs:
    with --vectorise supersuit only)"""
    vectorise: str = "team"
    """how a team env becomes SB3 sub-envs: team (the batched env) or supersuit"""
    learning_rate: float = 3e-4
    """optimiser step size (PPO and SAC)"""
    n_steps: int = 256
    """rollout length per sub-env (PPO only)"""
    batch_size: int = 256
    """minibatch size (PPO and SAC)"""
    buffer_size: int = 100_000
    """replay buffer transitions (SAC only)"""
    learning_starts: int = 1_000
    """steps of random actions before SAC's first update (SAC only)"""
    eval_every: int = 20_000
    """timesteps between evaluations (0: only at the end)"""


def parse_args(argv=None) -> Args:
    return common.parse_args(Args, "python -m train.ppo", __doc__, argv)


ALGOS = ("ppo", "sac")
VECTORISE = ("team", "supersuit")
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}


def actor_layers(model) -> tuple[list, str, str]:
    """The deterministic actor of an SB3 ``MlpPolicy``: (linear layers, hidden activation,
    output mode). PPO: ``mlp_extractor.policy_net`` + ``action_net``, clipped to the Box
    (``"clip"``); SAC: ``actor.latent_pi`` + ``actor.mu``, squashed by tanh and rescaled to the
    Box (``"tanh_scale"``)."""
    from stable_baselines3 import PPO, SAC
    from torch import nn

    pol = model.policy
    if isinstance(model, SAC):
        body, head, output = pol.actor.latent_pi, pol.actor.mu, "tanh_scale"
    elif isinstance(model, PPO):
        body, head, output = pol.mlp_extractor.policy_net, pol.action_net, "clip"
    else:
        raise ValueError(f"model must be an SB3 PPO or SAC model, got {type(model).__name__}")
    kinds = {type(m).__name__ for m in body if not isinstance(m, nn.Linear)}
    if not kinds <= set(_ACTIVATIONS) or len(kinds) > 1:
        raise ValueError(f"activation must be one of {sorted(_ACTIVATIONS)}, got {sorted(kinds)}")
    activation = _ACTIVATIONS[kinds.pop()] if kinds else "tanh"
    return [m for m in body if isinstance(m, nn.Linear)] + [head], activation, output


def export_policy(model, path, env_id: str, extra: dict | None = None) -> None:
    """Write an SB3 PPO or SAC model's actor as manifest.json + weights.safetensors (the
    runner's ``ppo:DIR`` format, see ``actor_layers``)."""
    linears, activation, output = actor_layers(model)
    arrays = {}
    for i, lin in enumerate(linears):
        arrays[f"pi.{i}.weight"] = lin.weight.detach().cpu().numpy()
        arrays[f"pi.{i}.bias"] = lin.bias.detach().cpu().numpy()
    common.write_policy_dir(
        path,
        arrays,
        env_id,
        [int(lin.out_features) for lin in linears[:-1]],
        {"algo": type(model).__name__.lower(), **(extra or {})},
        activation=activation,
        output=output,
    )


def with_seeding(vec):
    """SuperSuit 3.11's SB3 wrapper has no ``seed()``, which SB3 calls when given a seed: keep
    the seed and pass it to the next reset instead (the sub-envs then derive theirs from it)."""
    pending = {}

    def seed(seed=None):
        pending["seed"] = seed
        return [seed] * vec.num_envs

    def reset(seed=None, options=None):
        obs, vec.reset_infos = vec.venv.reset(
            seed=seed if seed is not None else pending.pop("seed", None)
        )
        return obs

    vec.seed, vec.reset = seed, reset
    return vec


def make_vec(args: Args, kind: str, config: dict):
    """The training vector env: the per-agent vector of a team env (``--vectorise``: the batched
    env's, or SuperSuit's over a ParallelEnv), or ``--n-envs`` copies of a Gymnasium env
    (``SubprocVecEnv`` when ``--n-cpus`` > 1)."""
    import marl_sampling

    if kind == "parallel" and args.vectorise == "team":
        from marl_sampling.integrations.sb3 import make_vec_env as team_vec_env

        return team_vec_env(args.env, args.n_envs, seed=args.seed, **config)
    if kind == "parallel":
        import supersuit as ss

        vec = ss.pettingzoo_env_to_vec_env_v1(marl_sampling.make(args.env, **config))
        vec = ss.concat_vec_envs_v1(
            vec, args.n_envs, num_cpus=args.n_cpus, base_class="stable_baselines3"
        )
        return with_seeding(vec)
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    env_id = args.env
    return make_vec_env(
        lambda: marl_sampling.make(env_id, **config),
        n_envs=args.n_envs,
        seed=args.seed,
        vec_env_cls=SubprocVecEnv if args.n_cpus > 1 else DummyVecEnv,
    )


def make_model(args: Args, vec, tb_dir):
    """The SB3 model of ``args.algo`` on ``vec``."""
    common = {
        "learning_rate": args.learning_rate,
        "batch_size": args.batch_size,
        "seed": args.seed,
        "verbose": 0,
        "policy_kwargs": {"net_arch": list(args.hidden)},
        "tensorboard_log": str(tb_dir),
    }
    if args.algo == "sac":
        from stable_baselines3 import SAC

        return SAC(
            "MlpPolicy",
            vec,
            buffer_size=args.buffer_size,
            learning_starts=args.learning_starts,
            **common,
        )
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", vec, n_steps=args.n_steps, **common)


def train(args: Args) -> dict:
    from stable_baselines3.common.callbacks import BaseCallback

    from marl_sampling import registry

    if args.algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {args.algo!r}")
    if args.vectorise not in VECTORISE:
        raise ValueError(f"vectorise must be one of {VECTORISE}, got {args.vectorise!r}")
    config = common.parse_overrides(args.config)
    spec = registry.spec(args.env)
    if args.algo == "sac" and spec.kind != "gymnasium":
        raise ValueError(
            f"algo 'sac' is for the single-agent Gymnasium envs; {args.env} is a "
            f"{spec.kind} (multi-agent) env: train it with --algo ppo"
        )
    common.set_torch_threads(args.torch_threads)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vec = make_vec(args, spec.kind, config)
    model = make_model(args, vec, out / "tb")
    eval_seeds = common.eval_seeds(args)
    curve = common.new_curve(args.env, config, eval_seeds)
    base_value = curve["baseline_value"]

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = args.eval_every

        def _on_step(self):
            if args.eval_every and self.num_timesteps >= self.next:
                self.next += args.eval_every
                self.checkpoint()
            return True

        def checkpoint(self):
            path = out / "checkpoints" / f"step_{self.num_timesteps}"
            export_policy(self.model, path, args.env)
            value = common.evaluate(path, args.env, config, eval_seeds)
            curve["timesteps"].append(int(self.num_timesteps))
            curve["value"].append(value)
            self.logger.record("eval/primary_metric", value)
            self.logger.record("eval/baseline", base_value)
            (out / "training_curve.json").write_text(json.dumps(curve, indent=1))

    start = time.perf_counter()
    cb = Evaluate()
    model.learn(total_timesteps=args.timesteps, callback=cb, progress_bar=args.progress)
    if not curve["timesteps"] or curve["timesteps"][-1] != model.num_timesteps:
        cb.checkpoint()
    wall = time.perf_counter() - start
    export_policy(
        model,
        out,
        args.env,
        {
            "trained_timesteps": int(model.num_timesteps),
            "config": config,
            "seed": args.seed,
            "wall_time_s": round(wall, 1),
        },
    )
    model.save(out / "sb3_model.zip")
    vec.close()
    return {"out": str(out), "wall_time_s": wall, **curve}


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        result = train(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    last = result["value"][-1] if result["value"] else float("nan")
    print(
        f"trained {args.env} for {args.timesteps} steps in {result['wall_time_s']:.0f} s; "
        f"eval {last:.3f} vs {result['baseline']} {result['baseline_value']:.3f}; "
        f"policy in {result['out']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
