"""Train a team policy with BenchMARL's own algorithms on the batched TorchRL env.

    python -m train.benchmarl --algorithm mappo --task target_detection_v0 \\
        [--config n_vehicles=4 horizon=500] [--frames 3000000] [--seed 0] [--resume] \\
        --out runs/td_mappo [--help]

``--algorithm`` is one of ``mappo``, ``ippo``, ``masac``, ``isac``: BenchMARL's
``MappoConfig`` / ``IppoConfig`` / ``MasacConfig`` / ``IsacConfig`` (their yaml defaults; nothing
is re-implemented here) on ``marl_sampling.integrations.benchmarl.MarlSamplingTask`` (the TorchRL
adapter's env: ``--n-envs`` copies stepped together by ``make_vec``, one ``"agents"`` group,
the global ``"state"`` as BenchMARL's state spec, so MAPPO's critic and MASAC's Q-function read
the global state while IPPO's and ISAC's read each agent's observation). The policy's
parameters are shared by the agents (BenchMARL's ``share_policy_params``), an MLP
(``--hidden``, ``--activation``) for actor and critic.

Counts: BenchMARL's *frames* are steps of one env copy (each holds N agent-steps; with
``--frame-skip k`` a frame is one decision, k env steps); ``--frames``
and the batch sizes are in frames, the curve's ``timesteps`` in agent-steps (frames * N, as in
``train.ppo``).

Periodic evaluation (every ``--eval-every`` frames, rounded up to a whole number of batches, and
after the first batch): BenchMARL's own evaluation (``--benchmarl-eval-episodes`` episodes of
the training config, deterministic actions) feeds its loggers and the marl-eval JSON; then the
actor is exported and run by ``eval.rollout`` against the best analytic baseline on the same
episodes of the target scenario (``train.common.Evaluator``: ``--eval-scenario``'s first
``--eval-episodes`` seeds, in that scenario's config, with 95% intervals).

Writes to ``--out`` (default ``runs/benchmarl``):

* ``manifest.json`` + ``weights.safetensors``: the actor in the runner's format
(``eval.leaderboard.run
  --policy policy:DIR``, NumPy only, no torch): the shared MLP with the ``loc`` half of its last
  layer; the action is BenchMARL's deterministic one, ``tanh(loc)`` rescaled to the Box
  (``output: tanh_scale``) for its TanhNormal policies, ``loc`` clipped (``clip``) otherwise.
  The manifest records ``algo`` (``mappo``, ...), the env ``config`` overrides and ``training``
  (these flags and BenchMARL's algorithm, experiment and model settings);
* ``checkpoints/frames_N/``: the actor at each evaluation, same format;
* ``best/`` (``--keep-best``): a copy of the actor of the best evaluation so far (the IQM of its
  per-episode primary metric, in the metric's direction), with ``best/selection.json`` (its
  frames, IQM and the rule), kept while the run goes on;
* ``training_curve.json``: the periodic evaluations (``train.common``);
* ``args.json``: the flags of the run (``--resume`` reads them);
* ``benchmarl/<experiment>/``: BenchMARL's experiment folder: CSV and TensorBoard logs, the
  marl-eval JSON (``<experiment>.json``), ``config.pkl`` and its checkpoints
  (``checkpoints/checkpoint_<frames>.pt``, every evaluation and at the end, the last
  ``--keep-checkpoints``); these hold pickles: trusted, local only.

Normalisation (TorchRL's transforms and loss options, on by default; ``--no-obs-norm``,
``--no-return-norm``, ``--no-advantage-norm`` turn each off):

* observations: TorchRL's ``ObservationNorm`` on ``("agents", "observation")`` (the BenchMARL
  task's env transforms, ``marl_sampling.integrations.benchmarl``), with each feature's mean and
  standard deviation (at least ``NORM_MIN_STD``) over ``--norm-steps`` decisions of
  ``NORM_COPIES`` copies of the training env under uniform random actions, measured once per run
  (``out/normalisation.json``, which ``--resume`` reads back); the exported actor carries them
  as ``obs.mean`` / ``obs.std`` (``eval.leaderboard.policies`` applies them before the first layer);
* returns: TorchRL's ``RewardScaling`` of the agents' rewards by 1 / the standard deviation of
  the discounted return-to-go (``gamma``, TorchRL's ``reward2go``) over the same random
  rollouts, so that the critic's targets are of order one (BenchMARL's losses normalise no
  values); BenchMARL's logged episode returns are then in scaled units;
* advantages (MAPPO, IPPO): TorchRL's ``ClipPPOLoss(normalize_advantage=True)`` (standardised
  per minibatch), which BenchMARL's PPO configs leave off.

The manifest records them (``training.normalisation``).

``--resume``: continue the run in ``--out`` from its last BenchMARL checkpoint (networks,
optimisers, collector, counters; BenchMARL's ``restore_file``) up to ``--frames`` in all, with
the flags of ``args.json`` (only ``--frames``, ``--progress`` and the step-size schedule,
``--lr-schedule`` / ``--lr-final`` / ``--lr-decay-from``, are taken from the command line) and
the curve continued. A resumed run is not bit-identical to an uninterrupted one
(BenchMARL reseeds torch when it starts again).

Torch runs on one thread (``--torch-threads``), which is fastest for these small networks on a
small CPU.
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import dataclasses
import json
import pathlib
import re
import shutil
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from marl_sampling._extras import needs_extra

with needs_extra("train.benchmarl", "marl"):
    from benchmarl.experiment.callback import Callback

import csv
import functools

from eval.leaderboard.policies import read_manifest
from eval.leaderboard.stats import interval_estimates
from eval.metrics import higher_is_better, primary
from eval.provenance import write_atomic
from marl_sampling.integrations import TEAM_ENV_IDS
from train import common

ALGORITHMS = ("mappo", "ippo", "masac", "isac")
ON_POLICY = ("mappo", "ippo")
LR_SCHEDULES = ("constant", "linear")
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU"}
EMPTY_CURVE = {"scenario": "", "baseline": "", "baseline_value": float("nan"), "value": [],
               "interval": [], "eval_seeds": []}  # fmt: skip


@dataclass
class Args:
    """BenchMARL training on a team env (CleanRL-style: every field is a --flag)."""

    algorithm: str = "mappo"
    """mappo, ippo, masac or isac (BenchMARL's)"""
    task: str = "target_detection_v0"
    """team env id (target_detection_v0, proximity_flight_v0, gp_coverage_v1 as the suites run
    it, or gp_coverage_v0, its previous version)"""
    config: list = field(default_factory=list)
    """env config overrides as key=value (values parsed as JSON when they can be)"""
    frames: int = 3_000_000
    """total frames (env-copy steps; each is N agent-steps)"""
    seed: int = 0
    """seed of BenchMARL (torch) and of the training envs"""
    resume: bool = False
    """continue the run in --out from its last checkpoint (its args.json's flags)"""
    out: str = "runs/benchmarl"
    """output folder (not policies/, where the shipped policies live)"""
    n_envs: int = 200
    """env copies stepped together (BenchMARL's n_envs_per_worker)"""
    frames_per_batch: int = 20_000
    """frames collected per iteration"""
    minibatch_iters: int = 3
    """on-policy: passes over each batch (BenchMARL's on_policy_n_minibatch_iters; each pass is
    frames_per_batch / minibatch_size minibatch updates: 3 x 20 by default)"""
    minibatch_size: int = 1_000
    """on-policy: frames per minibatch"""
    optimizer_steps: int = 200
    """off-policy: gradient steps per batch"""
    train_batch_size: int = 256
    """off-policy: frames per gradient step"""
    memory_size: int = 1_000_000
    """off-policy: replay buffer frames"""
    lr: float = 3e-4
    """Adam step size"""
    gamma: float = 0.99
    """discount"""
    hidden: list = field(default_factory=lambda: [64, 64])
    """hidden layer sizes of actor and critic"""
    activation: str = "tanh"
    """hidden activation: tanh or relu"""
    eval_every: int = 200_000
    """frames between evaluations and checkpoints (rounded up to whole batches)"""
    eval_episodes: int = 5
    """episodes per evaluation: the first seeds of --eval-scenario"""
    eval_scenario: str = ""
    """scenario whose seeds and config the evaluations use ('': the env's dissertation one)"""
    evaluate: bool = True
    """run the evaluations (--no-evaluate: none, no marl-eval JSON; for speed measurements)"""
    benchmarl_eval_episodes: int = 2
    """episodes of BenchMARL's own evaluation (training config; its logs and marl-eval JSON)"""
    keep_checkpoints: int = 3
    """BenchMARL checkpoints kept"""
    keep_best: bool = False
    """keep a copy of the actor of the best evaluation so far in OUT/best/ (model selection on
    the evaluation seeds: score it on other seeds)"""
    progress: bool = True
    """show BenchMARL's progress bar and print each evaluation"""
    torch_threads: int = 1
    """torch intra-op threads (small MLPs run fastest on one)"""
    algorithm_config: list = field(default_factory=list)
    """BenchMARL algorithm settings over its yaml defaults, as key=value (entropy_coef=0.01
    lmbda=0.95 ...; the fields of its MappoConfig / IppoConfig / ...)"""
    temperature_reward: float = 0.0
    """target_detection_v0: the TorchRL adapter's per-agent reward -w T / abs(T_0) of the agent's
    cell per env step (dense, aligned with captures; training only)"""
    init_policy: str = ""
    """a policy directory (train.imitate's, or an export) whose MLP the actor starts from: its
    layers become the loc half of the actor, the scale half starts at --init-std"""
    init_std: float = 0.3
    """with --init-policy: the actor's initial action std (before tanh)"""
    critic_warmup: int = 0
    """on-policy: frames during which only the critic learns (the actor's optimiser runs with
    step size 0), so that a critic starting from scratch values the --init-policy actor before
    its advantages move it"""
    lr_schedule: str = "constant"
    """the step size over the run: ``constant`` (--lr throughout) or ``linear`` (every optimiser's
    step size --lr until --lr-decay-from frames, then falling linearly to --lr * --lr-final at
    --frames, as in PPO's annealed setups)"""
    lr_final: float = 0.1
    """with --lr-schedule linear: the step size at --frames, as a fraction of --lr"""
    lr_decay_from: int = 0
    """with --lr-schedule linear: the frames at which the fall starts (--lr before). --resume
    takes --frames and these three schedule flags from the command line, the rest from the run,
    so a finished constant-rate run can be carried on with a fall from where it stopped"""
    frame_skip: int = 1
    """alias of --config action_repeat=K, the env's decision interval (the action held for K
    env steps, the rewards summed); frames and gamma count decisions; the manifest's config
    records it and eval.leaderboard.run evaluates the policy at it"""

    obs_norm: bool = True
    """observation normalisation (TorchRL's ObservationNorm, statistics of random rollouts,
    exported with the actor)"""
    return_norm: bool = True
    """return normalisation (TorchRL's RewardScaling by 1 / std of random rollouts' discounted
    returns)"""
    advantage_norm: bool = True
    """on-policy: standardise the advantages per minibatch (TorchRL's ClipPPOLoss option)"""
    eval_baseline: bool = True
    """run the best analytic baseline on the evaluation episodes (--no-eval-baseline: none; the
    benchmark normalises with the suite's stored reference instead)"""
    norm_steps: int = 200
    """decisions per copy of the random rollouts that measure the normalisers (at most the
    episode's)"""


#: copies of the training env in the random rollouts that measure the normalisers
NORM_COPIES = 16
#: the smallest standard deviation ObservationNorm divides by (features constant under random
#: actions, such as a neighbour mask that is always 1, are then centred, not blown up)
NORM_MIN_STD = 1e-2


def parse_args(argv=None) -> Args:
    return common.parse_args(Args, "python -m train.benchmarl", __doc__, argv)


def round_up(x: int, step: int) -> int:
    return max(step, -(-int(x) // step) * step)


def check_args(args: Args) -> None:
    if args.algorithm not in ALGORITHMS:
        raise ValueError(f"--algorithm must be one of {ALGORITHMS}, got {args.algorithm!r}")
    if args.task not in TEAM_ENV_IDS:
        raise ValueError(f"--task must be a team env, one of {TEAM_ENV_IDS}, got {args.task!r}")
    if args.activation not in ACTIVATIONS:
        raise ValueError(f"--activation must be one of {sorted(ACTIVATIONS)}")
    for name in ("frames", "frame_skip", "n_envs", "frames_per_batch", "minibatch_iters",
                 "minibatch_size", "optimizer_steps", "train_batch_size", "memory_size",
                 "eval_every", "benchmarl_eval_episodes", "keep_checkpoints",
                 "norm_steps"):  # fmt: skip
        if getattr(args, name) < 1:
            raise ValueError(
                f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)}"
            )
    if args.critic_warmup < 0:
        raise ValueError(f"--critic-warmup must be >= 0, got {args.critic_warmup}")
    if args.critic_warmup and args.algorithm not in ON_POLICY:
        raise ValueError(f"--critic-warmup is for {ON_POLICY}, not {args.algorithm}")
    if args.lr_schedule not in LR_SCHEDULES:
        raise ValueError(f"--lr-schedule must be one of {LR_SCHEDULES}, got {args.lr_schedule!r}")
    if not 0.0 <= args.lr_final <= 1.0:
        raise ValueError(f"--lr-final must be in [0, 1], got {args.lr_final}")
    if not 0 <= args.lr_decay_from < args.frames:
        raise ValueError(
            f"--lr-decay-from must be in [0, --frames {args.frames}), got {args.lr_decay_from}"
        )
    algorithm_config(args.algorithm, args.algorithm_config)  # ValueError for an unknown key
    if args.frames_per_batch % args.n_envs:
        raise ValueError(
            f"--frames-per-batch {args.frames_per_batch} must be a multiple of --n-envs "
            f"{args.n_envs} (each copy steps frames_per_batch / n_envs times per batch)"
        )


def experiment_config(args: Args, folder: pathlib.Path, restore_file=None):
    """BenchMARL's ``ExperimentConfig`` (its yaml defaults) with this run's settings."""
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.share_policy_params = True
    cfg.lr, cfg.gamma = args.lr, args.gamma
    cfg.max_n_iters, cfg.max_n_frames = None, round_up(args.frames, args.frames_per_batch)
    cfg.on_policy_collected_frames_per_batch = args.frames_per_batch
    cfg.off_policy_collected_frames_per_batch = args.frames_per_batch
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = args.n_envs
    cfg.on_policy_n_minibatch_iters = args.minibatch_iters
    cfg.on_policy_minibatch_size = args.minibatch_size
    cfg.off_policy_n_optimizer_steps = args.optimizer_steps
    cfg.off_policy_train_batch_size = args.train_batch_size
    cfg.off_policy_memory_size = args.memory_size
    every = round_up(args.eval_every, args.frames_per_batch)
    cfg.evaluation, cfg.evaluation_interval = args.evaluate, every
    cfg.evaluation_episodes = args.benchmarl_eval_episodes
    cfg.evaluation_deterministic_actions, cfg.render = True, False
    cfg.loggers, cfg.create_json = ["csv", "tensorboard"], args.evaluate
    cfg.save_folder = str(folder)
    cfg.checkpoint_interval, cfg.checkpoint_at_end = every, True
    cfg.keep_checkpoints_num = args.keep_checkpoints
    cfg.exclude_buffer_from_checkpoint = True  # small checkpoints; off-policy resumes empty
    cfg.restore_file = None if restore_file is None else str(restore_file)
    return cfg


def algorithm_config(name: str, overrides=()):
    """BenchMARL's config of algorithm ``name`` (its yaml defaults) with ``overrides``
    (``["key=value", ...]``; ``ValueError`` naming a key it does not have)."""
    from benchmarl.algorithms import IppoConfig, IsacConfig, MappoConfig, MasacConfig

    classes = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig,
               "isac": IsacConfig}  # fmt: skip
    cfg = classes[name].get_from_yaml()
    values = common.parse_overrides(overrides)
    known = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(
            f"--algorithm-config: {name} has no setting {unknown[0]!r} (it has {sorted(known)})"
        )
    return dataclasses.replace(cfg, **values)


def model_config(args: Args):
    import torch
    from benchmarl.models.mlp import MlpConfig

    model = MlpConfig.get_from_yaml()
    model.num_cells = [int(h) for h in args.hidden]
    model.activation_class = getattr(torch.nn, ACTIVATIONS[args.activation])
    return model


def last_checkpoint(out: pathlib.Path):
    """The newest BenchMARL checkpoint under ``out/benchmarl`` (most frames), or None."""
    found = []
    for path in (out / "benchmarl").glob("*/checkpoints/checkpoint_*.pt"):
        m = re.fullmatch(r"checkpoint_(\d+)\.pt", path.name)
        if m:
            found.append((int(m.group(1)), path))
    return max(found)[1] if found else None


def actor_arrays(experiment) -> tuple[dict, list[int], str, str]:
    """The deterministic actor of a BenchMARL experiment's ``"agents"`` policy as the runner's
    arrays: (``pi.i.weight`` / ``pi.i.bias``, hidden widths, activation, output). The shared
    MLP's last layer gives ``(loc, scale)`` (``NormalParamExtractor`` splits it in halves): only
    the ``loc`` half is kept. ``ValueError`` for a policy this format cannot hold."""
    from benchmarl.models.mlp import Mlp
    from torch import nn
    from torchrl.modules import TanhNormal

    from marl_sampling.integrations.torchrl import GROUP

    policy = experiment.group_policies[GROUP]
    model = policy.module[0].module[0]
    if not isinstance(model, Mlp) or not getattr(model, "share_params", False):
        raise ValueError("only a shared-parameter BenchMARL Mlp actor can be exported")
    if experiment.model_config.norm_class is not None:
        raise ValueError("an actor with normalisation layers cannot be exported")
    if getattr(model, "centralised", False):
        raise ValueError("a centralised actor cannot be exported (it reads every agent)")
    net = model.mlp
    params = {k: v.detach() for k, v in net.named_parameters()}
    index = sorted(
        {int(m.group(1)) for k in params if (m := re.fullmatch(r"params\.(\d+)\.weight", k))}
    )
    acts = {type(m).__name__ for m in net._empty_net if not isinstance(m, nn.Linear)}
    names = {v: k for k, v in ACTIVATIONS.items()}
    if len(acts) != 1 or next(iter(acts)) not in names:
        raise ValueError(f"activation must be one of {sorted(names)}, got {sorted(acts)}")
    arrays = {}
    for i, k in enumerate(index):
        w, b = params[f"params.{k}.weight"].cpu().numpy(), params[f"params.{k}.bias"].cpu().numpy()
        if i == len(index) - 1:  # (loc, scale): keep loc
            half = w.shape[0] // 2
            w, b = w[:half], b[:half]
        arrays[f"pi.{i}.weight"], arrays[f"pi.{i}.bias"] = w, b
    hidden = [int(arrays[f"pi.{i}.bias"].shape[0]) for i in range(len(index) - 1)]
    dist = policy.module[1].distribution_class
    output = "tanh_scale" if dist is TanhNormal else "clip"
    return arrays, hidden, names[acts.pop()], output


def load_actor(experiment, policy_dir, std: float) -> None:
    """Start the experiment's shared actor from the MLP of ``policy_dir`` (the runner's format,
    read by ``eval.leaderboard.policies``, same hidden widths and activation): its layers in place
    (the collector, the loss and the optimiser hold the same tensors), the last one as the ``loc``
    half, the ``scale`` half's weights 0 and its bias giving ``std`` through the algorithm's
    scale mapping. ``ValueError`` for a directory that does not fit."""
    import torch
    from safetensors.numpy import load_file
    from torchrl.modules.utils import mappings

    manifest = read_manifest(policy_dir)
    arrays = load_file(str(pathlib.Path(policy_dir) / manifest.weights))
    have, hidden, activation, _ = actor_arrays(experiment)
    if list(manifest.architecture.hidden) != hidden or manifest.architecture.activation != (
        activation
    ):
        raise ValueError(
            f"--init-policy {policy_dir}: an MLP {manifest.architecture.hidden} "
            f"{manifest.architecture.activation}, the actor is {hidden} {activation}"
        )
    arrays = {k: v for k, v in arrays.items() if k.startswith("pi.")}  # obs.*: normalisers()
    if set(arrays) != set(have) or any(arrays[k].shape != have[k].shape for k in have):
        raise ValueError(f"--init-policy {policy_dir}: its arrays do not fit the actor's")
    mapping = mappings(experiment.algorithm_config.scale_mapping)
    lo, hi = -20.0, 20.0  # the pre-mapping value that gives std (the mapping increases)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(mapping(torch.tensor(mid))) < std else (lo, mid)
    from marl_sampling.integrations.torchrl import GROUP

    net = experiment.group_policies[GROUP].module[0].module[0].mlp
    params = dict(net.named_parameters())
    index = sorted(
        {int(m.group(1)) for k in params if (m := re.fullmatch(r"params\.(\d+)\.weight", k))}
    )  # the Linear layers' places in the Sequential (as actor_arrays reads them)
    last = len(hidden)
    with torch.no_grad():
        for i, k in enumerate(index):
            w = torch.as_tensor(arrays[f"pi.{i}.weight"], dtype=torch.float32)
            b = torch.as_tensor(arrays[f"pi.{i}.bias"], dtype=torch.float32)
            pw, pb = params[f"params.{k}.weight"], params[f"params.{k}.bias"]
            if i == last:  # (loc, scale)
                half = w.shape[0]
                pw[:half], pb[:half] = w, b
                pw[half:], pb[half:] = 0.0, 0.5 * (lo + hi)
            else:
                pw.copy_(w)
                pb.copy_(b)


def measure_normalisers(args: Args, config: dict, task_config: dict) -> dict:
    """The normalisers' statistics of a run (see the module docstring): ``{"loc", "scale"}`` of
    the observations and the return scale, from uniform random actions on ``NORM_COPIES``
    copies of the training env (seeded past the run's training seeds)."""
    import torch
    from torchrl.objectives.value.functional import reward2go

    from marl_sampling.integrations.benchmarl import ADAPTER_KEYS
    from marl_sampling.integrations.torchrl import GROUP, make_env

    adapter = {k: task_config[k] for k in ADAPTER_KEYS if k in task_config}
    env = make_env(args.task, NORM_COPIES, seed=args.seed + 1_000_003, **adapter, **config)
    steps = min(args.norm_steps, -(-int(env.cfg.horizon) // int(env.cfg.action_repeat)))
    with torch.no_grad():
        td = env.rollout(steps, break_when_any_done=False)
    env.close()
    obs = td[GROUP, "observation"]  # (B, T, N, D)
    flat = obs.reshape(-1, obs.shape[-1]).double()
    reward = td["next", GROUP, "reward"].transpose(1, 2)  # (B, N, T, 1): time second to last
    done = td["next", GROUP, "done"].transpose(1, 2)
    ret = reward2go(reward.double(), done, args.gamma, time_dim=-2)
    ret_std = float(ret.std())
    return {
        "loc": flat.mean(0).tolist(),
        "scale": flat.std(0).clamp_min(NORM_MIN_STD).tolist(),
        "return_std": ret_std,
        "reward_scale": 1.0 / ret_std if ret_std > 1e-6 else 1.0,
        "random_steps": int(steps),
        "copies": NORM_COPIES,
    }


def normalisers(args: Args, out: pathlib.Path, config: dict, task_config: dict) -> dict:
    """The task config entries of the run's normalisers (``observation_norm``,
    ``reward_scale``), measured once and kept in ``out/normalisation.json``. With
    ``--init-policy`` the observation statistics are the starting policy's own (``obs.mean`` /
    ``obs.std``, none: the identity), so that its network keeps computing what it did."""
    if not (args.obs_norm or args.return_norm):
        return {}
    path = out / "normalisation.json"
    if path.exists():
        stats = json.loads(path.read_text())
    else:
        stats = measure_normalisers(args, config, task_config)
        if args.init_policy:
            from safetensors.numpy import load_file

            manifest = read_manifest(args.init_policy)
            arrays = load_file(str(pathlib.Path(args.init_policy) / manifest.weights))
            dim = len(stats["loc"])
            stats["loc"] = arrays["obs.mean"].tolist() if "obs.mean" in arrays else [0.0] * dim
            stats["scale"] = arrays["obs.std"].tolist() if "obs.std" in arrays else [1.0] * dim

        write_atomic(path, stats)
    entries = {}
    if args.obs_norm:
        entries["observation_norm"] = {"loc": stats["loc"], "scale": stats["scale"]}
    if args.return_norm:
        entries["reward_scale"] = stats["reward_scale"]
    return entries


def normalisation_record(args: Args, task_config: dict) -> dict:
    """What the manifest records of the run's normalisers."""
    return {
        "observation": "torchrl.envs.ObservationNorm" if args.obs_norm else None,
        "observation_stats": f"random actions, --norm-steps decisions of {NORM_COPIES} copies"
        if args.obs_norm
        else None,
        "return": "torchrl.envs.RewardScaling" if args.return_norm else None,
        "reward_scale": task_config.get("reward_scale"),
        "advantage": bool(args.advantage_norm and args.algorithm in ON_POLICY),
    }


def set_advantage_normalisation(experiment, on: bool) -> None:
    """Turn TorchRL's ``normalize_advantage`` of each group's PPO loss on or off."""
    for loss in experiment.losses.values():
        if hasattr(loss, "normalize_advantage"):
            loss.normalize_advantage = bool(on)


def jsonable(value):
    """A JSON-safe copy of a config value (classes and other objects by name)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return getattr(value, "__name__", repr(value))


def export(experiment, path, args: Args, config: dict, extra: dict | None = None) -> None:
    """Write the experiment's actor to ``path`` in the runner's format (see the docstring),
    with the observation normaliser's statistics (``obs.mean`` / ``obs.std``) if it has one."""
    arrays, hidden, activation, output = actor_arrays(experiment)
    task_config = experiment.task.config
    norm = task_config.get("observation_norm")
    if norm is not None:
        arrays["obs.mean"] = np.asarray(norm["loc"], np.float32)
        arrays["obs.std"] = np.asarray(norm["scale"], np.float32)
    n_agents = len(experiment.group_map["agents"])
    training = {
        "trainer": "train.benchmarl",
        "args": jsonable(dataclasses.asdict(args)),
        "algorithm_config": jsonable(dataclasses.asdict(experiment.algorithm_config)),
        "experiment_config": jsonable(
            {
                k: getattr(experiment.config, k)
                for k in (
                    "lr",
                    "gamma",
                    "on_policy_collected_frames_per_batch",
                    "on_policy_n_envs_per_worker",
                    "on_policy_n_minibatch_iters",
                    "on_policy_minibatch_size",
                    "off_policy_n_optimizer_steps",
                    "off_policy_train_batch_size",
                    "off_policy_memory_size",
                    "share_policy_params",
                    "clip_grad_norm",
                    "clip_grad_val",
                    "polyak_tau",
                )
            }  # fmt: skip
        ),
        "model_config": jsonable(dataclasses.asdict(experiment.model_config)),
        "normalisation": normalisation_record(args, task_config),
    }
    frames = int(experiment.total_frames)
    common.write_policy_dir(
        path,
        arrays,
        args.task,
        hidden,
        {
            "algo": args.algorithm,
            "config": config,
            "training": training,
            "trained_frames": frames,
            "trained_timesteps": frames * n_agents,
            "seed": args.seed,
            **(extra or {}),
        },
        activation=activation,
        output=output,
    )


def step_size(args: Args, frames: int) -> float:
    """The step size of ``--lr-schedule`` after ``frames`` frames (``--critic-warmup`` aside)."""
    if args.lr_schedule == "constant":
        return float(args.lr)
    span = args.frames - args.lr_decay_from
    progress = min(1.0, max(0.0, (frames - args.lr_decay_from) / span))
    return float(args.lr) * (1.0 - (1.0 - args.lr_final) * progress)


class StepSizes(Callback):
    """The BenchMARL ``Callback`` of ``--lr-schedule`` and ``--critic-warmup``: after each
    collected batch (the batch's updates follow the call) every optimiser's step size becomes
    ``step_size(args, frames so far)``, except the actors' (``loss_objective``), which stay at 0
    while the frames so far are at most ``--critic-warmup``."""

    def __init__(self, args: Args):
        super().__init__()
        self.args = args

    def on_batch_collected(self, batch):
        exp = self.experiment
        lr = step_size(self.args, int(exp.total_frames))
        for optimisers in exp.optimizers.values():
            for loss, optimiser in optimisers.items():
                held = loss == "loss_objective" and exp.total_frames <= self.args.critic_warmup
                for group in optimiser.param_groups:
                    group["lr"] = 0.0 if held else lr

    def __getstate__(self):  # BenchMARL pickles the callbacks into config.pkl: nothing of ours
        return {}


class RunnerEvaluation(Callback):
    """The BenchMARL ``Callback`` that, after each of BenchMARL's own evaluations, exports the
    actor to ``out/checkpoints/frames_N`` and runs ``evaluator`` on it (the runner's format,
    the target scenario's episodes, the baseline's values on the same episodes)."""

    def __init__(self, args: Args, out: pathlib.Path, config: dict, evaluator, say):
        super().__init__()
        self.args, self.out, self.config, self.evaluator, self.say = (
            args, out, config, evaluator, say
        )  # fmt: skip

    def on_evaluation_end(self, rollouts):
        exp = self.experiment
        frames = int(exp.total_frames)
        n_agents = len(exp.group_map["agents"])
        path = self.out / "checkpoints" / f"frames_{frames}"
        export(exp, path, self.args, self.config)
        rew = float(exp.mean_return)
        point = self.evaluator(path, frames * n_agents, rew)
        exp.logger.log(
            {"eval/primary_metric": point["mean"], "eval/ci_low": point["ci_low"],
             "eval/ci_high": point["ci_high"], "eval/baseline": self.evaluator.baseline[1]},
            step=exp.n_iters_performed,
        )  # fmt: skip
        self.say(f"frames {frames}: episode return {rew:.3f}; {self.evaluator.line(point)}")
        if self.args.keep_best and keep_if_best(
            self.out, path, self.evaluator.curve["values"][-1], frames, self.args.task
        ):
            self.say(f"frames {frames}: the best evaluation so far, kept in {self.out / 'best'}")

    def __getstate__(self):  # BenchMARL pickles the callbacks into config.pkl: nothing of ours
        return {}


def keep_if_best(out: pathlib.Path, export: pathlib.Path, values, frames: int, env_id: str) -> bool:
    """Copy the actor ``export`` to ``out/best/`` if the IQM of its evaluation's per-episode
    primary metric ``values`` beats the one kept there (in the metric's direction; a tie keeps
    the earlier actor); ``best/selection.json`` records the frames and the IQM. True if kept."""

    metric = primary(env_id)
    sign = 1.0 if higher_is_better(env_id, metric) else -1.0
    iqm = float(interval_estimates(values)["iqm"])
    best, selection = out / "best", out / "best" / "selection.json"
    if selection.exists() and sign * json.loads(selection.read_text())["iqm"] >= sign * iqm:
        return False
    staging = out / "best.partial"
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(export, staging)
    write_atomic(staging / "selection.json", {
        "rule": f"the best IQM of {metric} over the evaluations "
                f"({'higher' if sign > 0 else 'lower'} is better)",
        "frames": int(frames), "iqm": iqm, "episodes": len(values),
    })  # fmt: skip
    shutil.rmtree(best, ignore_errors=True)
    staging.rename(best)
    return True


def timers(folder: pathlib.Path) -> dict:
    """Seconds BenchMARL spent collecting and training (its ``timers/*`` CSV logs), summed."""

    out = {}
    for name in ("collection_time", "training_time", "evaluation_time"):
        path = next(folder.rglob(f"timers_{name}.csv"), None)
        total = 0.0
        if path is not None:
            with open(path) as fh:
                total = sum(float(row[-1]) for row in csv.reader(fh) if row)
        out[name] = total
    return out


def train(args: Args) -> dict:
    from benchmarl.experiment import Experiment

    from marl_sampling.integrations.benchmarl import MarlSamplingTask

    out = pathlib.Path(args.out)
    restore = None
    if args.resume:
        saved = out / "args.json"
        if not saved.exists():
            raise ValueError(f"--resume: no run in {out} (no args.json)")
        old = json.loads(saved.read_text())
        schedule = {k: getattr(args, k) for k in ("lr_schedule", "lr_final", "lr_decay_from")}
        args = dataclasses.replace(Args(**old), frames=args.frames, resume=True,
                                   progress=args.progress, **schedule)  # fmt: skip
        restore = last_checkpoint(out)
        if restore is None:
            raise ValueError(f"--resume: no BenchMARL checkpoint under {out / 'benchmarl'}")
    check_args(args)
    config = common.parse_overrides(args.config)
    if args.frame_skip > 1:  # the alias of the env's action_repeat
        k = config.setdefault("action_repeat", args.frame_skip)
        if k != args.frame_skip:
            raise ValueError(
                f"--frame-skip {args.frame_skip} and --config action_repeat={k!r} disagree "
                "(--frame-skip is an alias of action_repeat)"
            )

    marl_sampling.make(args.task, **config).close()  # ValueError for a bad override
    common.set_torch_threads(args.torch_threads)
    out.mkdir(parents=True, exist_ok=True)
    (out / "benchmarl").mkdir(exist_ok=True)

    write_atomic(out / "args.json", dataclasses.asdict(args))
    say = print if args.progress else (lambda *a, **k: None)
    resume_step = None
    if restore is not None:
        # BenchMARL names a checkpoint by its total frames (checkpoint_<frames>.pt): no need to
        # unpickle it here (BenchMARL's own restore does, on the run's own file)
        frames_done = int(re.fullmatch(r"checkpoint_(\d+)\.pt", restore.name).group(1))
        resume_step = frames_done * len(marl_sampling.make(args.task, **config).possible_agents)
        say(f"resuming from {restore} ({frames_done} frames)")
    evaluator = None
    if args.evaluate:
        evaluator = common.Evaluator(
            args.task,
            out,
            args.eval_scenario,
            args.eval_episodes,
            args.resume,
            resume_step,
            baseline=args.eval_baseline,
        )
    task_config = dict(config)
    if args.temperature_reward:
        task_config["temperature_reward"] = args.temperature_reward
    task_config.update(normalisers(args, out, config, task_config))
    task = getattr(MarlSamplingTask, args.task.upper()).get_task(task_config)
    callbacks = [RunnerEvaluation(args, out, config, evaluator, say)] if evaluator else []
    if args.critic_warmup or args.lr_schedule != "constant":
        callbacks.append(StepSizes(args))
    exp = Experiment(
        task=task,
        algorithm_config=algorithm_config(args.algorithm, args.algorithm_config),
        model_config=model_config(args),
        seed=args.seed,
        config=experiment_config(args, out / "benchmarl", restore),
        callbacks=callbacks,
    )
    set_advantage_normalisation(exp, args.advantage_norm and args.algorithm in ON_POLICY)
    if args.init_policy and restore is None:
        load_actor(exp, args.init_policy, args.init_std)
        say(f"actor starts from {args.init_policy} (std {args.init_std})")
    if not args.progress:
        import benchmarl.experiment.experiment as bexp

        bexp.tqdm = functools.partial(bexp.tqdm, disable=True)
    start = time.perf_counter()
    exp.run()
    wall = time.perf_counter() - start
    export(exp, out, args, config, {"wall_time_s": round(wall, 1)})
    n_agents = len(exp.group_map["agents"])
    return {
        "out": str(out),
        "algorithm": args.algorithm,  # a resumed run's, from its args.json
        "experiment_folder": str(exp.folder_name),
        "frames": int(exp.total_frames),
        "agent_steps": int(exp.total_frames) * n_agents,
        "n_agents": n_agents,
        "wall_time_s": wall,
        "total_time_s": float(exp.total_time),  # BenchMARL's, carried across resumes
        **timers(exp.folder_name),
        **(evaluator.curve if evaluator else EMPTY_CURVE),
    }


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        result = train(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    last = result["value"][-1] if result["value"] else float("nan")
    lo, hi = result["interval"][-1] if result["interval"] else (float("nan"),) * 2
    print(
        f"trained {args.task} with {result['algorithm']} to {result['frames']} frames "
        f"({result['agent_steps']} agent-steps) in {result['wall_time_s']:.0f} s (collection "
        f"{result['collection_time']:.0f} s, training {result['training_time']:.0f} s); eval on "
        f"{result['scenario']} {last:.3f} [{lo:.3f}, {hi:.3f}] vs {result['baseline']} "
        f"{result['baseline_value']:.3f}; policy in {result['out']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
