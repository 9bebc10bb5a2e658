"""What the training scripts share: their command lines and the policy-directory format.

A policy directory is ``manifest.json`` (format, version, env id, architecture, ``algo``, the
training ``config``) beside ``weights.safetensors`` (arrays ``pi.i.weight`` / ``pi.i.bias``,
layer ``i`` of the actor), the format ``eval.leaderboard.policies`` loads (``policy:DIR``) without
torch and without unpickling anything.

Periodic evaluation (``Evaluator``): the exported actor and the best analytic baseline are run
with ``eval.rollout`` on the same episodes: the first ``--eval-episodes`` seeds of the target
scenario (``--eval-scenario``, by default the env's scenario in the ``dissertation`` suite) in
that scenario's config, not the training config; each point records the per-episode values, the
mean and a 95% bootstrap interval (``eval.leaderboard.stats.interval_estimates``), for the policy
and the baseline alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
from dataclasses import dataclass, field

import numpy as np

import baselines
import marl_sampling
from eval.leaderboard.policies import (
    MANIFEST_FORMAT,
    MANIFEST_VERSION,
    evaluation_config,
    make_policy,
)
from eval.leaderboard.stats import interval_estimates
from eval.leaderboard.suites import get_scenario, load_suite
from eval.metrics import episode_metrics, higher_is_better, primary
from eval.provenance import provenance, write_atomic
from eval.rollout import rollout
from marl_sampling._validation import field_docs  # the one reader of attribute docstrings


@dataclass
class TrainArgs:
    """The flags every training script has (each script's ``Args`` adds its own)."""

    env: str = "target_detection_v0"
    """registered env id"""
    config: list = field(default_factory=list)
    """env config overrides as key=value (values parsed as JSON when they can be)"""
    out: str = "runs/policy"
    """output folder (not policies/, where the shipped policies live)"""
    seed: int = 0
    """seed of the policy and of the training envs"""
    hidden: list = field(default_factory=lambda: [64, 64])
    """hidden layer sizes of the shared policy"""
    eval_every: int = 0
    """training progress between evaluations (0: only at the end)"""
    eval_episodes: int = 5
    """episodes per evaluation: the first seeds of --eval-scenario"""
    eval_scenario: str = ""
    """scenario whose seeds and config the evaluations use ('': the env's dissertation one)"""
    evaluate: bool = True
    """run the periodic evaluations (--no-evaluate: none, for speed measurements)"""
    progress: bool = True
    """show a progress bar"""
    torch_threads: int = 1
    """torch intra-op threads (small MLPs run fastest on one)"""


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
    ``eval.leaderboard.policies``. extra : more manifest keys (``algo``, ``trained_timesteps``,
    ...). The manifest records the format and version ``eval.leaderboard.policies`` defines and the
    provenance of ``eval.provenance`` (commit, hardware, versions), and is written atomically.
    """
    from safetensors.numpy import save_file

    config = (extra or {}).get("config", {})  # a bad one is the loader's to refuse
    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    save_file(
        {k: np.ascontiguousarray(v, np.float32) for k, v in arrays.items()},
        str(path / "weights.safetensors"),
    )
    manifest = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "env_id": env_id,
        "architecture": {
            "type": "mlp",
            "hidden": [int(h) for h in hidden],
            "activation": activation,
            "output": output,
        },
        "weights": "weights.safetensors",
        "privileged": False,
        # the decision interval it was trained at (its env config's), at which eval.leaderboard.run
        # plays it
        "action_repeat": int(config.get("action_repeat", 1) if isinstance(config, dict) else 1),
        **provenance(),
        **(extra or {}),
    }
    write_atomic(path / "manifest.json", manifest)


def set_torch_threads(n: int) -> None:
    """Limit torch's intra-op threads (tiny MLPs on 2 cores ran ~70x slower at the default)."""
    if n < 1:
        raise ValueError(f"--torch-threads must be positive, got {n}")
    import torch

    torch.set_num_threads(n)


DEFAULT_SUITE = "dissertation"
#: the evaluation seeds of curves written before they recorded their own (10,000 to 10,002)
LEGACY_EVAL_SEEDS = [10_000, 10_001, 10_002]


def default_scenario(env_id: str) -> str:
    """The first scenario of env ``env_id`` in the ``dissertation`` suite (the target of its
    training), or ``ValueError``."""

    for scenario in load_suite(DEFAULT_SUITE):
        if scenario.env == env_id:
            return scenario.id
    raise ValueError(f"no {DEFAULT_SUITE} scenario for {env_id}: pass --eval-scenario")


def eval_target(env_id: str, scenario_id: str, episodes: int) -> tuple[str, dict, list[int]]:
    """(scenario id, its config, its first ``episodes`` seeds) of the periodic evaluations."""

    if episodes < 1:
        raise ValueError(f"--eval-episodes must be positive, got {episodes}")
    scenario = get_scenario(scenario_id or default_scenario(env_id))
    if scenario.env != env_id:
        raise ValueError(
            f"--eval-scenario {scenario.id} is a {scenario.env} scenario, not {env_id}"
        )
    if episodes > len(scenario.seeds):
        raise ValueError(
            f"--eval-episodes {episodes}: scenario {scenario.id} has {len(scenario.seeds)} seeds"
        )
    return scenario.id, dict(scenario.config), [int(s) for s in scenario.seeds[:episodes]]


def interval(values) -> dict:
    """Mean and 95% bootstrap interval of per-episode values (the leaderboard's estimates)."""

    est = interval_estimates(values)
    return {"mean": est["mean"], "iqm": est["iqm"], "ci_low": est["ci_low"],
            "ci_high": est["ci_high"]}  # fmt: skip


def evaluate_episodes(policy_dir, env_id: str, config: dict, seeds) -> list[float]:
    """The primary metric of a policy directory on each of ``seeds`` (``eval.rollout``), at the
    decision interval its manifest records (``eval.leaderboard.policies.evaluation_config``)."""

    values = []
    spec = f"policy:{policy_dir}"
    config = evaluation_config(spec, config)  # at the decision interval it was trained at
    for seed in seeds:
        env = marl_sampling.make(env_id, **config)
        ep = rollout(env, make_policy(spec, env), seed)
        values.append(float(episode_metrics(env_id, ep, config)[primary(env_id)]))
    return values


def evaluate(policy_dir, env_id: str, config: dict, seeds) -> float:
    """Mean primary metric of a policy directory over ``seeds`` (``eval.rollout``)."""
    return float(np.mean(evaluate_episodes(policy_dir, env_id, config, seeds)))


def new_curve(env_id: str, config: dict, seeds, scenario: str = "", baseline: bool = True) -> dict:
    """An empty ``training_curve.json`` record: the best analytic baseline on the episodes of
    ``seeds`` in ``config`` (its name, mean, per-episode values and interval; none with
    ``baseline=False``), the scenario, seeds and config of the evaluations, and the lists the
    periodic evaluations fill."""
    name, values = baseline_episodes(env_id, config, seeds) if baseline else ("", [])
    return {
        "scenario": scenario,
        "eval_config": dict(config),
        "eval_seeds": list(seeds),
        "baseline": name,
        "baseline_value": float(np.mean(values)) if values else float("nan"),
        "baseline_values": values,
        "baseline_interval": interval(values) if values else None,
        "timesteps": [],
        "value": [],
        "values": [],
        "interval": [],
        "ep_rew_mean": [],
    }


class Evaluator:
    """The periodic evaluations of one training run, written to ``out/training_curve.json``
    after each (see the module docstring). ``resume``: continue the curve found there (points
    past ``resume_step`` dropped) if it was made on the same scenario, seeds and config.
    ``baseline=False``: no baseline runs (a caller that normalises with the stored reference)."""

    def __init__(
        self, env_id, out, scenario_id="", episodes=5, resume=False, resume_step=None,
        baseline=True,
    ):  # fmt: skip
        self.env_id, self.path = env_id, pathlib.Path(out) / "training_curve.json"
        self.scenario, self.config, self.seeds = eval_target(env_id, scenario_id, episodes)
        old = json.loads(self.path.read_text()) if resume and self.path.exists() else None
        same = old is not None and (old.get("scenario"), old.get("eval_seeds"),
                                    old.get("eval_config")) == (self.scenario, self.seeds,
                                                                self.config)  # fmt: skip
        if same:
            self.curve = old
            if resume_step is not None:
                keep = [i for i, t in enumerate(old["timesteps"]) if t <= resume_step]
                for key in ("timesteps", "value", "values", "interval", "ep_rew_mean"):
                    self.curve[key] = [old[key][i] for i in keep]
        else:
            self.curve = new_curve(env_id, self.config, self.seeds, self.scenario, baseline)

    @property
    def baseline(self) -> tuple[str, float]:
        return self.curve["baseline"], self.curve["baseline_value"]

    def __call__(self, policy_dir, step: int, ep_rew_mean=None) -> dict:
        """Evaluate ``policy_dir`` at training ``step``; returns the point (mean, interval)."""
        values = evaluate_episodes(policy_dir, self.env_id, self.config, self.seeds)
        point = interval(values)
        rew = None if ep_rew_mean is None or not np.isfinite(ep_rew_mean) else float(ep_rew_mean)
        c = self.curve
        c["timesteps"].append(int(step))
        c["value"].append(point["mean"])
        c["values"].append(values)
        c["interval"].append([point["ci_low"], point["ci_high"]])
        c["ep_rew_mean"].append(rew)

        write_atomic(self.path, c, allow_nan=True)  # NaN: a baseline that declined every seed
        return point

    def line(self, point: dict) -> str:
        """One line comparing ``point`` with the baseline on the same episodes."""
        name, value = self.baseline
        b = self.curve["baseline_interval"] or {"ci_low": np.nan, "ci_high": np.nan}
        return (
            f"eval on {self.scenario} ({len(self.seeds)} seeds): {point['mean']:.3f} "
            f"[{point['ci_low']:.3f}, {point['ci_high']:.3f}] vs {name} {value:.3f} "
            f"[{b['ci_low']:.3f}, {b['ci_high']:.3f}]"
        )


def baseline_episodes(env_id: str, config: dict, seeds) -> tuple[str, list[float]]:
    """The best analytic baseline on the env's primary metric (in its direction,
    by its mean over ``seeds``) and its per-episode values."""

    metric = primary(env_id)
    sign = 1.0 if higher_is_better(env_id, metric) else -1.0
    best = ("", -np.inf, [])
    for name in baselines.supporting(env_id, analytic_only=True):
        vals = []
        for seed in seeds:
            env = marl_sampling.make(env_id, **config)
            try:
                policy = baselines.make(name, env)
            except ValueError:  # the baseline declines this config
                break
            vals.append(float(episode_metrics(env_id, rollout(env, policy, seed), config)[metric]))
        if not vals:
            continue
        if sign * np.mean(vals) > best[1]:
            best = (name, sign * float(np.mean(vals)), vals)
    return best[0], best[2]


def baseline_score(env_id: str, config: dict, seeds) -> tuple[str, float]:
    """The best analytic baseline on the env's primary metric and its mean over ``seeds``."""
    name, values = baseline_episodes(env_id, config, seeds)
    return name, float(np.mean(values)) if values else float("nan")
