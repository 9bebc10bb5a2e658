"""Train one PPO policy shared by all agents (parameter sharing) with stable-baselines3.

    python -m train.ppo --env target_detection_v0 --timesteps 200000 --out policies/td_ppo \\
        [--config n_vehicles=4 horizon=500] [--n-envs 4] [--n-cpus 2] [--seed 0] [--help]

The PettingZoo ParallelEnv becomes a vector env with one sub-env per agent through SuperSuit
(``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1`` over ``--n-envs`` copies and
``--n-cpus`` processes), so a single SB3 policy acts for every agent. Single-agent Gymnasium
envs of this package train with plain SB3 (``--algo ppo`` or ``sac``).

Writes to ``--out``: ``manifest.json`` + ``weights.safetensors`` (the format ``eval.run`` loads
as ``ppo:DIR``, never a pickle), ``checkpoints/step_N/`` in the same format, TensorBoard logs in
``tb/``, ``training_curve.json`` (periodic evaluations with ``eval.rollout`` against the best
analytic baseline) and SB3's own ``sb3_model.zip`` for resuming training (trusted, local only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Args:
    """PPO training of a shared policy (CleanRL-style: every field is a --flag)."""

    env: str = "target_detection_v0"
    """registered env id"""
    config: list = field(default_factory=list)
    """env config overrides as key=value (values parsed as JSON when they can be)"""
    timesteps: int = 100_000
    """total environment steps (summed over agents and copies)"""
    out: str = "policies/ppo"
    """output folder"""
    algo: str = "ppo"
    """ppo, or sac for single-agent Gymnasium envs"""
    n_envs: int = 2
    """env copies (each gives one sub-env per agent)"""
    n_cpus: int = 1
    """processes for the env copies"""
    seed: int = 0
    """seed of the policy and of the training envs"""
    learning_rate: float = 3e-4
    n_steps: int = 256
    """rollout length per sub-env"""
    batch_size: int = 256
    hidden: list = field(default_factory=lambda: [64, 64])
    """hidden layer sizes of the shared policy"""
    eval_every: int = 20_000
    """timesteps between evaluations (0: only at the end)"""
    eval_episodes: int = 3
    eval_seeds_start: int = 10_000
    """evaluation seeds, disjoint from the leaderboard's dev seeds"""
    progress: bool = True


def parse_args(argv=None) -> Args:
    parser = argparse.ArgumentParser(
        prog="python -m train.ppo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    docs = _field_docs()
    for f in dataclasses.fields(Args):
        default = getattr(Args(), f.name)
        flag = "--" + f.name.replace("_", "-")
        help_text = docs.get(f.name, "") + f" (default {default!r})"
        if isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=help_text
            )
        elif isinstance(default, list):
            kind = int if f.name == "hidden" else str
            parser.add_argument(flag, nargs="*", type=kind, default=default, help=help_text)
        else:
            parser.add_argument(flag, type=type(default), default=default, help=help_text)
    ns = parser.parse_args(argv)
    return Args(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(Args)})


def _field_docs() -> dict:
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(Args))
    docs, body = {}, tree.body[0].body
    for a, b in zip(body, body[1:]):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
        ):
            docs[a.target.id] = str(b.value.value)
    return docs


def parse_overrides(items) -> dict:
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"config override {item!r} must look like key=value")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def export_policy(model, path, env_id: str, hidden, extra: dict | None = None) -> None:
    """Write an SB3 MlpPolicy's actor as manifest.json + weights.safetensors (runner format)."""
    from safetensors.numpy import save_file

    pol = model.policy
    linears = [m for m in pol.mlp_extractor.policy_net if hasattr(m, "weight")]
    linears.append(pol.action_net)
    arrays = {}
    for i, lin in enumerate(linears):
        arrays[f"pi.{i}.weight"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"pi.{i}.bias"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    save_file(arrays, str(path / "weights.safetensors"))
    manifest = {
        "format": "marl_sampling-policy",
        "version": 1,
        "env_id": env_id,
        "architecture": {"type": "mlp", "hidden": list(hidden), "activation": "tanh"},
        "weights": "weights.safetensors",
        "privileged": False,
        **(extra or {}),
    }
    (path / "manifest.json").write_text(json.dumps(manifest, indent=1))


def evaluate(policy_dir, env_id: str, config: dict, seeds) -> float:
    """Mean primary metric of a policy directory over ``seeds`` (``eval.rollout``)."""
    import marl_sampling
    from eval.metrics import PRIMARY, episode_metrics
    from eval.policies import make_policy
    from eval.rollout import rollout

    values = []
    for seed in seeds:
        env = marl_sampling.make(env_id, **config)
        ep = rollout(env, make_policy(f"ppo:{policy_dir}", env), seed)
        values.append(episode_metrics(env_id, ep)[PRIMARY[env_id]])
    return float(np.mean(values))


def baseline_score(env_id: str, config: dict, seeds) -> tuple[str, float]:
    """The best analytic baseline on the env's primary metric (oriented by HIGHER_IS_BETTER)."""
    import baselines
    import marl_sampling
    from eval.metrics import HIGHER_IS_BETTER, PRIMARY, episode_metrics
    from eval.rollout import rollout

    metric = PRIMARY[env_id]
    sign = 1.0 if HIGHER_IS_BETTER.get(metric, True) else -1.0
    best = ("", -np.inf, np.nan)
    for name in baselines.available():
        if name == "random" or not baselines.supports(name, env_id):
            continue
        vals = []
        for seed in seeds:
            env = marl_sampling.make(env_id, **config)
            try:
                policy = baselines.make(name, env)
            except ValueError:  # the baseline declines this config
                break
            vals.append(episode_metrics(env_id, rollout(env, policy, seed))[metric])
        if not vals:
            continue
        if sign * np.mean(vals) > best[1]:
            best = (name, sign * float(np.mean(vals)), float(np.mean(vals)))
    return best[0], best[2]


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


def train(args: Args) -> dict:
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    import marl_sampling
    from marl_sampling import registry

    config = parse_overrides(args.config)
    spec = registry.spec(args.env)
    if spec.kind != "parallel":
        raise ValueError(
            f"{args.env} is a single-agent env: train it with --algo ppo/sac via "
            "train.sb3 (not yet available)"
        )
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = marl_sampling.make(args.env, **config)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(
        vec, args.n_envs, num_cpus=args.n_cpus, base_class="stable_baselines3"
    )
    vec = with_seeding(vec)
    model = PPO(
        "MlpPolicy",
        vec,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        seed=args.seed,
        verbose=0,
        policy_kwargs={"net_arch": list(args.hidden)},
        tensorboard_log=str(out / "tb"),
    )
    eval_seeds = list(range(args.eval_seeds_start, args.eval_seeds_start + args.eval_episodes))
    base_name, base_value = baseline_score(args.env, config, eval_seeds)
    curve = {"baseline": base_name, "baseline_value": base_value, "timesteps": [], "value": []}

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
            export_policy(self.model, path, args.env, args.hidden)
            value = evaluate(path, args.env, config, eval_seeds)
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
        args.hidden,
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
