"""Train a policy with stable-baselines3: PPO shared by all agents of a PettingZoo env (parameter
sharing), or PPO / SAC on a single-agent Gymnasium env.

    python -m train.ppo --env target_detection_v0 --timesteps 200000 --out runs/td_ppo \\
        [--config n_vehicles=4 horizon=500] [--n-envs 4] [--n-cpus 2] [--seed 0] [--help]
    python -m train.ppo --env quadrotor_wind_v0 --algo ppo --timesteps 500000 \\
        --config task=hover --out runs/qw_ppo
    python -m train.ppo --env pitch_stand_v0 --algo sac --timesteps 100000 \\
        [--learning-starts 1000] [--buffer-size 100000] --out runs/pitch_sac

A team env (PettingZoo ParallelEnv) becomes a vector env with one sub-env per agent, so a
single SB3 PPO policy acts for every agent: by default (``--vectorise team``) through
``marl_sampling.integrations.sb3.make_vec_env``, ``--n-envs`` copies stepped together by the
batched env (``make_vec``; one process, ``--n-cpus`` unused; agents that leave early are padded
as that module documents, and the adapter reports each agent's episode return, which SB3 logs
as ``rollout/ep_rew_mean``); with ``--vectorise supersuit`` through SuperSuit
(``BlackDeath``, which pads agents that leave early, as in ``proximity_flight_v0``, as the
SB3 adapter does, instead of SuperSuit's crash; SuperSuit's ``MarkovVectorEnv`` and
``concat_vec_envs_v1`` over ``--n-envs`` copies and ``--n-cpus`` processes; SB3's
``VecMonitor`` for the episode returns, less the padding runs). A single-agent
Gymnasium env (``quadrotor_wind_v0``, ``pitch_stand_v0``) trains with plain SB3 ``--algo ppo``
or ``--algo sac`` on ``--n-envs`` copies (``DummyVecEnv``; ``SubprocVecEnv``, one process per
copy, when ``--n-cpus`` > 1). SAC uses ``--learning-rate``, ``--batch-size``,
``--buffer-size`` and ``--learning-starts``; ``--n-steps`` is PPO's only.

Writes to ``--out`` (default ``runs/ppo``, outside ``policies/`` where the shipped policies
live): ``manifest.json`` + ``weights.safetensors`` (the format ``eval.leaderboard.run`` loads as
``policy:DIR``, never a pickle; the actor only, the manifest records ``algo``, the training
``config`` and how the network's output becomes an action), ``checkpoints/step_N/`` in the same
format, TensorBoard logs in ``tb/`` (with ``rollout/ep_rew_mean``), ``training_curve.json``
(periodic evaluations against the best analytic baseline on the same episodes of the target
scenario, see ``train.common``) and SB3's own ``sb3_model.zip`` (trusted, local only). Each
evaluation prints a line with the mean episode return of training (``ep_rew_mean``, per agent)
and the evaluation's interval against the baseline's.

Torch threads: ``--torch-threads`` (default 1). SB3 PPO's small MLPs run several times slower
with torch's default (one thread per core) on a small machine: a SuperSuit + SB3 loop on
``target_detection_v0`` ran at 94 steps/s with the default threads against 521 with one, on 2
shared cores. ``marl_sampling.integrations.sb3.make_vec_env`` sets one thread too.
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import dataclasses
import pathlib
import sys
import time
from dataclasses import dataclass

import numpy as np

from marl_sampling import registry
from train import common


@dataclass
class Args(common.TrainArgs):
    """SB3 training of a (shared) policy (CleanRL-style: every field is a --flag)."""

    timesteps: int = 100_000
    """total environment steps (summed over agents and copies)"""
    out: str = "runs/ppo"
    """output folder (not policies/, where the shipped policies live)"""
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
    verbose: bool = False
    """print each evaluation's line even with --no-progress"""
    n_epochs: int = 10
    """PPO's passes over each rollout (PPO only)"""


def parse_args(argv=None) -> Args:
    return common.parse_args(Args, "python -m train.ppo", __doc__, argv)


ALGOS = ("ppo", "sac")
VECTORISE = ("team", "supersuit")
EMPTY_CURVE = {"scenario": "", "baseline": "", "baseline_value": float("nan"), "value": [],
               "interval": [], "eval_seeds": [], "baseline_interval": None}  # fmt: skip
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
    runner's ``policy:DIR`` format, see ``actor_layers``)."""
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


class BlackDeath:
    """A PettingZoo ``ParallelEnv`` whose agents that leave early stay in every step's dicts
    until the episode ends, as the SB3 adapter pads them (``marl_sampling.integrations.sb3``):
    zeros observation, reward 0, ``terminated`` False, their action ignored, and at the
    episode's end ``terminated`` True with ``infos[agent]["padding"]`` True (so that
    ``agent_vec_monitor`` does not count the padding run as an episode). The step in which an
    agent leaves is reported as the env reports it (its last observation and reward, done).
    SuperSuit's own ``black_death_v3`` keeps stepping the env after its last agent has left
    (it tests ``terminations & truncations``), which fails here."""

    def __init__(self, env):
        self.env = env
        self.possible_agents = list(env.possible_agents)
        self._gone: set = set()

    def __getattr__(self, name):  # metadata, render_mode, state, ... (not while unpickling)
        if name.startswith("__") or name in ("env", "_gone", "possible_agents"):
            raise AttributeError(name)
        return getattr(self.env, name)

    @property
    def agents(self):
        return list(self.possible_agents) if self.env.agents else []

    def observation_space(self, agent):
        return self.env.observation_space(agent)

    def action_space(self, agent):
        return self.env.action_space(agent)

    def reset(self, seed=None, options=None):
        self._gone = set()
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        live = {a: actions[a] for a in self.env.agents}
        obs, rew, term, trunc, info = self.env.step(live)
        ended = not self.env.agents
        for a in self.possible_agents:
            if a in self._gone:
                obs[a] = np.zeros(self.observation_space(a).shape, self.observation_space(a).dtype)
                rew[a], term[a], trunc[a] = 0.0, ended, False
                info[a] = {"padding": True} if ended else {}
            elif term.get(a, False) or trunc.get(a, False):
                self._gone.add(a)
        return obs, rew, term, trunc, info


def agent_vec_monitor(venv):
    """SB3's ``VecMonitor`` around ``venv`` (episode returns and lengths in ``infos``, hence
    ``rollout/ep_rew_mean``), except that the end of a padding run (``infos[i]["padding"]``,
    see ``BlackDeath``) is not counted as an episode."""
    from stable_baselines3.common.vec_env import VecMonitor

    class AgentVecMonitor(VecMonitor):
        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self.episode_returns += rewards
            self.episode_lengths += 1
            new_infos = list(infos[:])
            for i in np.flatnonzero(dones):
                if not infos[i].get("padding", False):
                    info = dict(infos[i])
                    info["episode"] = {
                        "r": float(self.episode_returns[i]),
                        "l": int(self.episode_lengths[i]),
                        "t": round(time.time() - self.t_start, 6),
                    }
                    new_infos[i] = info
                    self.episode_count += 1
                self.episode_returns[i] = 0
                self.episode_lengths[i] = 0
            return obs, rewards, dones, new_infos

    return AgentVecMonitor(venv)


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

    if kind == "parallel" and args.vectorise == "team":
        from marl_sampling.integrations.sb3 import make_vec_env as team_vec_env

        return team_vec_env(
            args.env, args.n_envs, seed=args.seed, torch_threads=args.torch_threads, **config
        )
    if kind == "parallel":
        import supersuit as ss
        from supersuit.vector.markov_vector_wrapper import MarkovVectorEnv

        # an agent that leaves early is padded (SuperSuit's own vector env otherwise fails with
        # "MarkovVectorEnv does not support environments with varying numbers of active agents")
        vec = MarkovVectorEnv(BlackDeath(marl_sampling.make(args.env, **config)), black_death=True)
        vec = ss.concat_vec_envs_v1(
            vec, args.n_envs, num_cpus=args.n_cpus, base_class="stable_baselines3"
        )
        return agent_vec_monitor(with_seeding(vec))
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

    return PPO("MlpPolicy", vec, n_steps=args.n_steps, n_epochs=args.n_epochs, **common)


class Timed:
    """Seconds an SB3 model spends collecting rollouts (``collect_rollouts``, the env steps and
    the policy's forward passes) and in its updates (``train``), by wrapping both methods."""

    def __init__(self, model):
        self.collect_s = self.update_s = 0.0
        collect, update = model.collect_rollouts, model.train

        def timed_collect(*a, **kw):
            t = time.perf_counter()
            try:
                return collect(*a, **kw)
            finally:
                self.collect_s += time.perf_counter() - t

        def timed_update(*a, **kw):
            t = time.perf_counter()
            try:
                return update(*a, **kw)
            finally:
                self.update_s += time.perf_counter() - t

        model.collect_rollouts, model.train = timed_collect, timed_update


def ep_rew_mean(model) -> float:
    """SB3's ``rollout/ep_rew_mean``: the mean return of the last 100 (agent) episodes."""
    buf = getattr(model, "ep_info_buffer", None)
    return float(np.mean([e["r"] for e in buf])) if buf else float("nan")


def train(args: Args) -> dict:
    from stable_baselines3.common.callbacks import BaseCallback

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
    evaluator = None
    if args.evaluate:
        evaluator = common.Evaluator(args.env, out, args.eval_scenario, args.eval_episodes)
    vec = make_vec(args, spec.kind, config)
    model = make_model(args, vec, out / "tb")
    timer = Timed(model)
    base_value = evaluator.baseline[1] if evaluator else float("nan")
    say = print if args.progress or args.verbose else (lambda *a, **k: None)

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = args.eval_every

        def _on_step(self):
            if evaluator and args.eval_every and self.num_timesteps >= self.next:
                self.next += args.eval_every
                self.checkpoint()
            return True

        def checkpoint(self):
            path = out / "checkpoints" / f"step_{self.num_timesteps}"
            export_policy(self.model, path, args.env, {"config": config})
            rew = ep_rew_mean(self.model)
            point = evaluator(path, self.num_timesteps, rew)
            self.logger.record("eval/primary_metric", point["mean"])
            self.logger.record("eval/ci_low", point["ci_low"])
            self.logger.record("eval/ci_high", point["ci_high"])
            self.logger.record("eval/baseline", base_value)
            say(f"step {self.num_timesteps}: ep_rew_mean {rew:.3f}; {evaluator.line(point)}")

    start = time.perf_counter()
    cb = Evaluate()
    model.learn(total_timesteps=args.timesteps, callback=cb, progress_bar=args.progress)
    curve = evaluator.curve if evaluator else dict(EMPTY_CURVE)
    if evaluator and (not curve["timesteps"] or curve["timesteps"][-1] != model.num_timesteps):
        cb.checkpoint()
    wall = time.perf_counter() - start
    export_policy(
        model,
        out,
        args.env,
        {
            "trained_timesteps": int(model.num_timesteps),
            "config": config,
            "training": {
                "trainer": "train.ppo",
                "vectorise": args.vectorise if spec.kind == "parallel" else "gymnasium",
                **{k: v for k, v in dataclasses.asdict(args).items() if k not in ("config",)},
            },
            "seed": args.seed,
            "wall_time_s": round(wall, 1),
        },
    )
    model.save(out / "sb3_model.zip", exclude=["collect_rollouts", "train"])  # Timed wrappers
    vec.close()
    return {
        **curve,  # its "timesteps" (the evaluations') give way to the total below
        "out": str(out),
        "wall_time_s": wall,
        "collect_s": timer.collect_s,
        "update_s": timer.update_s,
        "timesteps": int(model.num_timesteps),
        "ep_rew_mean": ep_rew_mean(model),
    }


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        result = train(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    last = result["value"][-1] if result["value"] else float("nan")
    lo, hi = result["interval"][-1] if result["interval"] else (float("nan"), float("nan"))
    b = result["baseline_interval"] or {"ci_low": float("nan"), "ci_high": float("nan")}
    print(
        f"trained {args.env} for {result['timesteps']} steps in {result['wall_time_s']:.0f} s "
        f"(collection {result['collect_s']:.0f} s, updates {result['update_s']:.0f} s); "
        f"ep_rew_mean {result['ep_rew_mean']:.3f}; eval on {result['scenario']} "
        f"({len(result['eval_seeds'])} seeds) {last:.3f} [{lo:.3f}, {hi:.3f}] vs "
        f"{result['baseline']} {result['baseline_value']:.3f} [{b['ci_low']:.3f}, "
        f"{b['ci_high']:.3f}]; policy in {result['out']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
