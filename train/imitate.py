"""Imitate an analytic baseline with a shared MLP (behaviour cloning with DAgger rounds).

    python -m train.imitate --task target_detection_v0 --teacher physics_inspired \\
        [--config n_vehicles=10] [--copies 20] [--rounds 3] [--hidden 64 64] --out runs/td_bc

Round 0 rolls out the teacher (``baselines.make(teacher, env)``, from observations only) on
``--copies`` batched copies (``marl_sampling.make_vec``, auto-resetting) for one horizon of
steps and records every acting agent's (observation, teacher action) (agents that have left, as
in ``proximity_flight_v0``, are skipped); each later round rolls out the student trained so far
while the teacher labels, step by step, the observations it visits (DAgger; one teacher per
copy, following the student's episode, so a team baseline with state such as ``stc_splay``
labels as it would act there), and the student is
trained again on everything. The student is the runner's MLP (``train.common``: tanh hidden
layers, ``output: tanh_scale``), fitted by the squared error of its action, tanh(out), to the
teacher's, on inputs standardised by round 0's mean and std (folded into the first layer on
export, so the policy reads raw observations, as BenchMARL's actor does). The rollouts' seeds
start at ``--seed`` * 1000 + 100000, away from the scenarios'. Each round logs the rollout's
team return per episode (the runner's ``return``, each copy's first episode) and, on
``target_detection_v0``, its captures.

    python -m train.imitate --task proximity_flight_v0 --teacher potential_field --out runs/pf_bc

Options for ``proximity_flight_v0`` (docs/training-proximity.md section 5): ``--oracle``
labels with the teacher given the true source (``oracle_observations``; the student still
learns from the real observations), ``--near-weight`` weighs the samples with a teammate close
by; for any env, ``--teacher-kwargs`` sets the teacher's gains, ``--ensemble K`` trains K
students shipped as one MLP (``merged_arrays``), ``--action-noise`` perturbs the executed
actions (DART) and ``--save-rounds`` writes every round's policy.

    python -m train.imitate --task proximity_flight_v0 --teacher potential_field \\
        --teacher-kwargs '{"jet_mu_scale": 1.8, "k_w": 4.0}' --oracle --near-weight 5 \\
        --ensemble 2 --copies 30 --rounds 9 --batch 512 --epochs 10 --std-floor 0.05 \\
        --save-rounds --seed 1 --out runs/prox/or3     # policies/pf_oracle_bc: rounds/r4

The result is a policy directory (``eval.leaderboard.run --policy policy:DIR``, ``algo: bc``) that
``train.benchmarl --init-policy DIR`` can start from. Torch runs on one thread.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

import baselines
import marl_sampling
from marl_sampling.envs._common import planar_velocity
from marl_sampling.envs.proximity_flight import ProximityFlightConfig
from train import common


@dataclass
class Args:
    """Behaviour cloning of a baseline (every field is a --flag)."""

    task: str = "target_detection_v0"
    """team env id"""
    teacher: str = "physics_inspired"
    """the baseline imitated (a name in baselines.available())"""
    teacher_kwargs: str = "{}"
    """keyword arguments of the teacher's constructor as a JSON object (its gains, say)"""
    oracle: bool = False
    """label with the teacher given the truth (``proximity_flight_v0`` only): each agent's
    posterior crop replaced by all its mass on the upper vehicle's true cell
    (``oracle_observations``); the student still learns from the real observations
    ("learning by cheating": it learns the truth's expected action given what it sees)"""
    near_weight: float = 1.0
    """loss weight of the samples (``proximity_flight_v0``) whose nearest observed teammate is
    closer than --near-distance (the teammate repulsion is a small part of the squared error
    where the labels also carry what the student cannot see, as with --oracle); 1: unweighted"""
    near_distance: float = 1.0
    """m, see --near-weight"""
    action_noise: float = 0.0
    """std of Gaussian noise added to every executed action of the rollouts, the teacher's and
    the student's (DART: the teacher labels the states the perturbed policy reaches; the
    labels themselves are clean); 0 is plain DAgger"""
    config: list = field(default_factory=list)
    """env config overrides as key=value (values parsed as JSON when they can be)"""
    copies: int = 20
    """env copies per round (each one episode of the horizon)"""
    rounds: int = 3
    """rollout rounds: the teacher's, then rounds - 1 of the student's (DAgger)"""
    epochs: int = 8
    """passes over all data after each round"""
    batch: int = 4096
    """samples (agent-steps) per gradient step"""
    lr: float = 1e-3
    """Adam step size"""
    hidden: list = field(default_factory=lambda: [64, 64])
    """hidden layer sizes of the MLP"""
    ensemble: int = 1
    """K students trained side by side on the same samples (each its own initialisation and
    minibatch order), acting and shipped as one MLP: their hidden layers side by side
    (block-diagonal), the output the mean of their pre-tanh outputs, tanh(mean_k z_k)
    (``merged_arrays``); the hidden widths grow K-fold"""
    std_floor: float = 1e-3
    """smallest std of an input's standardisation (an input nearly constant in round 0 is
    divided by this, so a larger floor keeps rare values of it from saturating the MLP)"""
    save_rounds: bool = False
    """also write the policy after every round to OUT/rounds/rK (to choose a round on
    validation seeds)"""
    seed: int = 0
    """seed of torch and of the rollouts"""
    out: str = "runs/imitate"
    """output folder"""
    torch_threads: int = 1
    """torch intra-op threads"""


class Teachers:
    """One instance of the baseline ``name`` per env copy, so that a team baseline with state
    (``stc_splay``'s path follower keeps each vehicle's path coordinate from step to step)
    plans for its own copy's agents only; each is reset when its copy starts an episode."""

    def __init__(self, name: str, task: str, config: dict, copies: int, kwargs=None):
        self.agents = marl_sampling.make(task, **config).possible_agents
        self.policies = [
            baselines.make(name, marl_sampling.make(task, **config), **(kwargs or {}))
            for _ in range(copies)
        ]

    def reset(self, mask) -> None:
        for b in np.flatnonzero(mask):
            self.policies[b].reset()

    def __call__(self, obs, active) -> np.ndarray:
        """The teachers' actions (B, N, A) float32 on ``obs`` (B, N, D) for the ``active``
        (B, N) agents (zeros for the others)."""
        B, N, _ = obs.shape
        out = None
        for b, policy in enumerate(self.policies):
            acting = np.flatnonzero(active[b])
            if not len(acting):
                continue
            got = policy.act({self.agents[n]: obs[b, n] for n in acting})
            if out is None:
                out = np.zeros((B, N, len(got[self.agents[acting[0]]])), np.float32)
            for n in acting:
                out[b, n] = got[self.agents[n]]
        return out


def oracle_observations(obs, state, cfg, layout) -> np.ndarray:
    """``proximity_flight_v0``'s observations (B, N, D) with each agent's posterior crop
    replaced by the truth: mass 1 on the grid cell nearest the (first) upper vehicle, whose
    planar position is ``state[:, :2]`` times the half-width (the env's ``state()``), 0
    elsewhere (all 0 when that cell is outside the agent's crop, which is centred on the
    agent's own nearest cell as the env's is). Everything else is the observation as given."""
    out = np.array(obs, dtype=np.float64)
    B, N, _ = out.shape
    c, half = cfg.crop, cfg.crop // 2
    sl = layout["posterior"]

    def cell(xy):
        return np.clip(np.rint((xy - cfg.grid_start) / cfg.grid_spacing), 0, cfg.grid_n - 1)

    src = cell(np.asarray(state, np.float64)[:, :2] * cfg.half_width)  # (B, 2)
    own = cell(out[..., layout["position"]] * cfg.half_width)  # (B, N, 2)
    idx = (src[:, None, :] - own + half).astype(np.int64)  # the source's cell in each crop
    inside = np.all((idx >= 0) & (idx < c), axis=-1)
    crops = np.zeros((B, N, c * c))
    b, n = np.nonzero(inside)
    crops[b, n, idx[b, n, 0] * c + idx[b, n, 1]] = 1.0
    out[..., sl] = crops
    return out


def is_proximity_flight(vec) -> bool:
    """Whether the batched env ``vec`` is ``proximity_flight_v0``'s."""

    return isinstance(getattr(vec, "cfg", None), ProximityFlightConfig)


def near_weights(X, vec, weight: float, distance: float) -> np.ndarray:
    """Per-sample loss weights (M,): ``weight`` where the observation ``X`` (M, D) of
    ``proximity_flight_v0`` shows a real teammate (mask 1) closer than ``distance`` m, else 1
    (all 1 when ``weight`` is 1, for any env)."""
    if weight == 1.0:
        return np.ones(len(X))
    if not is_proximity_flight(vec):
        raise ValueError("--near-weight is for proximity_flight_v0 only")
    layout = vec.observation_layout
    nb = X[:, layout["neighbours"]]
    M = nb.shape[1] // 3
    rel = nb[:, : 2 * M].reshape(len(X), M, 2) * vec.cfg.half_width
    near = ((np.hypot(rel[..., 0], rel[..., 1]) < distance) & (nb[:, 2 * M :] > 0.5)).any(axis=1)
    return np.where(near, weight, 1.0)


def rollout(vec, teachers: Teachers, student=None, seed: int = 0, noise: float = 0.0,
            oracle: bool = False):  # fmt: skip
    """One horizon of steps of every copy (``vec`` auto-resets, so a copy whose episode ends
    early, as in ``proximity_flight_v0``, starts its next one), acted by the teachers or, given
    ``student`` ((M, D) -> (M, A)), by it, the teachers labelling every step online (DAgger).
    ``noise`` > 0 adds N(0, noise^2) to every executed action (DART; drawn from a
    ``numpy.random.Generator`` seeded with ``seed``, so a rollout is reproducible), never to
    the labels. ``oracle`` labels with the teacher on ``oracle_observations`` (the truth);
    the samples are the real observations. Returns the observations (M, D) of the agents that
    were acting, the teachers' actions (M, A) on them, and per copy the team return of its
    first episode (the runner's ``return``: the agents' mean return, (B,)) and that episode's
    captures (B,), or None where the env reports none."""
    obs, _ = vec.reset(seed=seed)
    B, N, D = obs.shape
    rng = np.random.default_rng(seed)
    if oracle:
        if not is_proximity_flight(vec):
            raise ValueError("--oracle is for proximity_flight_v0 only")
        layout = vec.observation_layout
    teachers.reset(np.ones(B, bool))
    seen, labels, ret, caps = [], [], np.zeros(B), np.zeros(B)
    first = np.ones(B, bool)  # the copy is still in its first episode
    has_caps = None
    for _ in range(vec.cfg.horizon):
        active = vec.active
        seen_by_teacher = oracle_observations(obs, vec.state(), vec.cfg, layout) if oracle else obs
        label = teachers(seen_by_teacher, active)
        seen.append(obs[active].copy())
        # the label is the action the env applies: a norm above 1 is clipped to 1 (stc_splay
        # asks for more while it converges onto its path), which tanh can represent
        labels.append(planar_velocity(label[active], 1.0))
        act = label if student is None else student(obs.reshape(-1, D)).reshape(B, N, -1)
        if noise > 0:
            act = np.clip(act + rng.normal(0.0, noise, act.shape), -1.0, 1.0)
        obs, rew, term, trunc, info = vec.step(act)
        ret += np.where(first, rew.mean(axis=1), 0.0)
        ended = info.get("_final_obs", np.zeros(B, bool))
        last = info["final_info"] if ended.any() else info
        if has_caps is None:
            has_caps = "captures" in info
        if has_caps:
            step_caps = np.where(ended, last["captures"][:, 0], info["captures"][:, 0])
            caps += np.where(first, step_caps, 0.0)
        first &= ~ended
        teachers.reset(ended)
    return np.concatenate(seen), np.concatenate(labels), ret, (caps if has_caps else None)


def train(args: Args) -> dict:
    import torch

    common.set_torch_threads(args.torch_threads)
    if not args.std_floor > 0:
        raise ValueError(f"--std-floor must be positive, got {args.std_floor}")
    if not (np.isfinite(args.near_weight) and args.near_weight > 0):
        raise ValueError(f"--near-weight must be positive, got {args.near_weight}")
    if not (np.isfinite(args.near_distance) and args.near_distance > 0):
        raise ValueError(f"--near-distance must be positive, got {args.near_distance}")
    if not (np.isfinite(args.action_noise) and args.action_noise >= 0):
        raise ValueError(f"--action-noise must be >= 0, got {args.action_noise}")
    try:
        teacher_kwargs = json.loads(args.teacher_kwargs)
    except json.JSONDecodeError as err:
        raise ValueError(f"--teacher-kwargs must be a JSON object: {err}") from None
    if not isinstance(teacher_kwargs, dict):
        raise ValueError(f"--teacher-kwargs must be a JSON object, got {args.teacher_kwargs!r}")
    torch.manual_seed(args.seed)
    config = common.parse_overrides(args.config)
    env = marl_sampling.make(args.task, **config)
    teachers = Teachers(args.teacher, args.task, config, args.copies, teacher_kwargs)
    vec = marl_sampling.make_vec(args.task, args.copies, **config)
    low = env.action_space(env.possible_agents[0]).low

    D, A = obs_dim, act_dim = vec.single_observation_space.shape[0], len(low)
    sizes = [obs_dim, *[int(h) for h in args.hidden], act_dim]
    if not (isinstance(args.ensemble, int) and args.ensemble >= 1):
        raise ValueError(f"--ensemble must be an integer >= 1, got {args.ensemble}")

    def mlp():
        layers = []
        for i in range(len(sizes) - 1):
            layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                layers.append(torch.nn.Tanh())
        return torch.nn.Sequential(*layers).double()

    nets = [mlp() for _ in range(args.ensemble)]
    opts = [torch.optim.Adam(net.parameters(), lr=args.lr) for net in nets]
    mean, std = np.zeros(D), np.ones(D)  # input standardisation, set from round 0's data

    def student(obs):
        with torch.no_grad():
            x = torch.as_tensor((obs - mean) / std, dtype=torch.float64)
            return torch.tanh(sum(net(x) for net in nets) / len(nets)).numpy()

    X, Y, log = np.zeros((0, D)), np.zeros((0, A)), []
    start = time.perf_counter()
    for r in range(args.rounds):
        seed = 100_000 + 1000 * args.seed + r * args.copies
        obs, labels, ret, caps = rollout(
            vec, teachers, None if r == 0 else student, seed, args.action_noise, args.oracle
        )
        X, Y = np.concatenate([X, obs]), np.concatenate([Y, labels])
        if r == 0:
            mean, std = X.mean(axis=0), np.maximum(X.std(axis=0), args.std_floor)
        Xt, Yt = torch.as_tensor((X - mean) / std), torch.as_tensor(Y)
        Wt = torch.as_tensor(near_weights(X, vec, args.near_weight, args.near_distance))
        for net, opt in zip(nets, opts):
            for _ in range(args.epochs):
                perm = torch.randperm(len(Xt))
                for k in range(0, len(Xt), args.batch):
                    idx = perm[k : k + args.batch]
                    err = ((torch.tanh(net(Xt[idx])) - Yt[idx]) ** 2).sum(dim=1)
                    loss = (Wt[idx] * err).sum() / Wt[idx].sum()
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
        with torch.no_grad():
            out = torch.tanh(sum(net(Xt) for net in nets) / len(nets))
            fit = float(((out - Yt) ** 2).sum(dim=1).mean())
        who = args.teacher if r == 0 else "student"
        entry = {"round": r, "rollout": who, "return_per_episode": float(ret.mean()),
                 "samples": len(X), "mse": fit}  # fmt: skip
        line = f"round {r}: {who} rollout return/episode {ret.mean():.3f}"
        if caps is not None:
            entry["captures_per_episode"] = float(caps.mean())
            line += f", captures/episode {caps.mean():.2f}"
        log.append(entry)
        print(f"{line}; {len(X)} samples, mse {fit:.4f}", flush=True)
        if args.save_rounds:
            where = pathlib.Path(args.out, "rounds", f"r{r}")
            write(where, nets, mean, std, args, config, sizes, log, time.perf_counter() - start)
    write(args.out, nets, mean, std, args, config, sizes, log, time.perf_counter() - start)
    pathlib.Path(args.out, "imitate_log.json").write_text(json.dumps(log, indent=1))
    return {"out": args.out, "wall_time_s": time.perf_counter() - start, "rounds": log}


def merged_arrays(nets, mean, std) -> dict:
    """One MLP's ``pi.i.weight`` / ``pi.i.bias`` computing tanh(mean_k z_k(x)) of the K nets
    (torch ``Sequential`` of Linear and Tanh, one architecture) on raw inputs x: the input
    standardisation folded into the first layer, W ((x - mean) / std) + b = W' x + b'; the
    first layers stacked, the hidden ones block-diagonal, the last ones side by side divided
    by K (with the mean of their biases). K = 1 is the net itself."""
    import torch

    per = [[m for m in net if isinstance(m, torch.nn.Linear)] for net in nets]
    K, arrays = len(nets), {}
    for i in range(len(per[0])):
        ws = [p[i].weight.detach().numpy().astype(np.float64) for p in per]
        bs = [p[i].bias.detach().numpy().astype(np.float64) for p in per]
        if i == 0:
            ws = [w / std for w in ws]
            bs = [b - w @ mean for w, b in zip(ws, bs)]
            w, b = np.vstack(ws), np.concatenate(bs)
        elif i < len(per[0]) - 1:
            w, b = scipy.linalg.block_diag(*ws), np.concatenate(bs)
        else:
            w, b = np.hstack(ws) / K, np.mean(bs, axis=0)
        arrays[f"pi.{i}.weight"], arrays[f"pi.{i}.bias"] = w, b
    return arrays


def write(out, nets, mean, std, args: Args, config: dict, sizes: list, log: list, wall: float):
    """The runner's policy directory of the ``nets`` (``merged_arrays``) at ``out``."""
    arrays = merged_arrays(nets, mean, std)
    common.write_policy_dir(
        str(out),
        arrays,
        args.task,
        [h * len(nets) for h in sizes[1:-1]],
        {"algo": "bc", "config": config, "training": {"trainer": "train.imitate",
         "args": dataclasses.asdict(args), "rounds": log}, "wall_time_s": round(wall, 1)},
        activation="tanh",
        output="tanh_scale",
    )  # fmt: skip


def main(argv=None) -> int:
    try:
        args = common.parse_args(Args, "python -m train.imitate", __doc__, argv)
        result = train(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"imitated {args.teacher} in {result['wall_time_s']:.0f} s; policy in {result['out']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
