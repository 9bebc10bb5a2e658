"""What the training scripts share: their command lines and the policy-directory format.

A policy directory is ``manifest.json`` (format, version, env id, architecture) beside
``weights.safetensors`` (arrays ``pi.i.weight`` / ``pi.i.bias``, layer ``i`` of the actor), the
format ``eval.policies`` loads without torch and without unpickling anything.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import pathlib
from dataclasses import dataclass, field

import numpy as np


@dataclass
class TrainArgs:
    """The flags every training script has (each script's ``Args`` adds its own)."""

    env: str = "target_detection_v0"
    """registered env id"""
    config: list = field(default_factory=list)
    """env config overrides as key=value (values parsed as JSON when they can be)"""
    out: str = "policies/policy"
    """output folder"""
    seed: int = 0
    """seed of the policy and of the training envs"""
    hidden: list = field(default_factory=lambda: [64, 64])
    """hidden layer sizes of the shared policy"""
    eval_every: int = 0
    """training progress between evaluations (0: only at the end)"""
    eval_episodes: int = 3
    """episodes per evaluation"""
    eval_seeds_start: int = 10_000
    """evaluation seeds, disjoint from the leaderboard's dev seeds"""
    progress: bool = True
    """show a progress bar"""
    torch_threads: int = 1
    """torch intra-op threads (small MLPs run fastest on one)"""


def field_docs(cls) -> dict:
    """The string literal under each field of dataclass ``cls`` and of its bases (its
    ``--help`` text; a subclass's redeclared field keeps its own)."""
    docs = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        body = ast.parse(inspect.getsource(klass)).body[0].body
        for a, b in zip(body, body[1:]):
            if (
                isinstance(a, ast.AnnAssign)
                and isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant)
            ):
                docs[a.target.id] = str(b.value.value)
    return docs


def dataclass_parser(cls, prog: str, description: str) -> argparse.ArgumentParser:
    """An argparse parser with one ``--flag`` per field of dataclass ``cls`` (CleanRL style):
    booleans as ``--x/--no-x``, lists as ``nargs="*"`` (of ints for ``hidden``)."""
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    docs = field_docs(cls)
    defaults = cls()
    for f in dataclasses.fields(cls):
        default = getattr(defaults, f.name)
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
    return parser


def parse_args(cls, prog: str, description: str, argv=None):
    """An instance of dataclass ``cls`` from the command line ``argv``."""
    ns = dataclass_parser(cls, prog, description).parse_args(argv)
    return cls(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)})


def parse_overrides(items) -> dict:
    """``["key=value", ...]`` -> dict, values parsed as JSON when they can be."""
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


def write_policy_dir(
    path,
    arrays: dict,
    env_id: str,
    hidden,
    extra: dict | None = None,
    activation: str = "tanh",
    output: str = "clip",
) -> None:
    """Write ``arrays`` (``pi.i.weight`` / ``pi.i.bias``) and their manifest to ``path``.

    activation : of the hidden layers (``tanh``, ``relu``). output : how the last layer becomes
    an action, ``clip`` (to the Box) or ``tanh_scale`` (tanh, then rescaled to the Box); see
    ``eval.policies``. extra : more manifest keys (``algo``, ``trained_timesteps``, ...).
    """
    from safetensors.numpy import save_file

    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    save_file(
        {k: np.ascontiguousarray(v, np.float32) for k, v in arrays.items()},
        str(path / "weights.safetensors"),
    )
    manifest = {
        "format": "marl_sampling-policy",
        "version": 1,
        "env_id": env_id,
        "architecture": {
            "type": "mlp",
            "hidden": [int(h) for h in hidden],
            "activation": activation,
            "output": output,
        },
        "weights": "weights.safetensors",
        "privileged": False,
        **(extra or {}),
    }
    (path / "manifest.json").write_text(json.dumps(manifest, indent=1))


def set_torch_threads(n: int) -> None:
    """Limit torch's intra-op threads (tiny MLPs on 2 cores ran ~70x slower at the default)."""
    if n < 1:
        raise ValueError(f"--torch-threads must be positive, got {n}")
    import torch

    torch.set_num_threads(n)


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


def eval_seeds(args: TrainArgs) -> list[int]:
    """The seeds of the periodic evaluations: ``eval_episodes`` from ``eval_seeds_start``."""
    return list(range(args.eval_seeds_start, args.eval_seeds_start + args.eval_episodes))


def new_curve(env_id: str, config: dict, seeds) -> dict:
    """An empty ``training_curve.json`` record: the best analytic baseline on ``seeds`` now (its
    name and primary metric), the seeds, and the lists the periodic evaluations fill."""
    name, value = baseline_score(env_id, config, seeds)
    return {
        "baseline": name,
        "baseline_value": value,
        "eval_seeds": list(seeds),
        "timesteps": [],
        "value": [],
    }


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
