"""Plumbing shared by the environments: config overrides, seeding, action checks, rendering
helpers, and the generic B = 1 adapters of a batched task (``TaskParallelEnv``, ``TaskGymEnv``)."""

from __future__ import annotations

import dataclasses
import sys

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from marl_sampling._extras import needs_extra
from marl_sampling._validation import reset_options, seed_value
from marl_sampling.envs.task import held_step, task_spaces


def documented(cls):
    """Append the env module's docstring (its observation, action, reward, termination and info
    tables) to the class's, so that ``help(env)`` on an instance shows them."""
    module_doc = getattr(sys.modules.get(cls.__module__), "__doc__", None)
    own = cls.__dict__.get("__doc__") or ""
    if module_doc and module_doc not in own:
        cls.__doc__ = f"{own}\n\n{module_doc}" if own else module_doc
    return cls


def build_config(cls, config=None, **overrides):
    """``cls(**overrides)`` (or ``config`` with overrides); ``ValueError`` on unknown keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} option(s) {unknown}; known: {sorted(names)}")
    if config is not None:
        if not isinstance(config, cls):
            raise ValueError(f"config must be a {cls.__name__}, got {type(config).__name__}")
        return dataclasses.replace(config, **overrides)
    return cls(**overrides)


def check_render_mode(metadata: dict, render_mode):
    """``render_mode`` if it is ``None`` or one of ``metadata["render_modes"]``, else
    ``ValueError``."""
    if render_mode not in (None, *metadata["render_modes"]):
        raise ValueError(
            f"render_mode must be one of {metadata['render_modes']}, got {render_mode!r}"
        )
    return render_mode


def layout_slices(parts) -> dict:
    """``{name: slice}`` of a flat vector made of consecutive ``(name, size, ...)`` parts."""
    out, start = {}, 0
    for name, size, *_ in parts:
        out[name] = slice(start, start + size)
        start += size
    return out


def layout_starts(layout: dict, names=None) -> np.ndarray:
    """The start index (int64) of each slice of ``layout`` (``{name: slice}``), in the order of
    ``names`` (default the layout's): what an observation kernel takes instead of hard-coded
    offsets."""
    names = tuple(layout) if names is None else tuple(names)
    return np.array([layout[name].start for name in names], dtype=np.int64)


def check_reset(seed, options, accepted=(), strict: bool = True):
    """The seed (``None`` or an int >= 0, ``_validation.seed_value``) of a ``reset``, after
    checking its ``options`` (``None`` or a dict of the ``accepted`` keys); ``ValueError``
    otherwise. Every env's ``reset`` starts with it; the PettingZoo envs pass ``strict=False``
    (unknown keys warn: PettingZoo's API test resets with ``options={"options": 1}``)."""
    reset_options(options, accepted, strict)
    return seed_value(seed)


def check_can_step(started: bool, finished: bool) -> None:
    """``ValueError`` for a ``step`` before the first ``reset`` or after the episode ended."""
    if not started:
        raise ValueError("step() called before reset(); call reset() first")
    if finished:
        raise ValueError("step() called on a finished episode; call reset() first")


def spawn_streams(seed, names):
    """Independent generators, one per source of randomness, from one seed (same seed, same
    streams; switching one source on does not move the others)."""
    streams = np.random.SeedSequence(seed_value(seed)).spawn(len(names))
    return dict(zip(names, (np.random.default_rng(s) for s in streams)))


def offscreen_figure(figsize=(5, 5), dpi=80):
    """A matplotlib Figure on an Agg canvas (no display, no pyplot state)."""
    with needs_extra("rendering", "render"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def figure_to_rgb(fig) -> np.ndarray:
    """An (H, W, 3) uint8 array of a drawn matplotlib figure."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def check_action_dict(actions) -> None:
    """``ValueError`` unless ``actions`` is a mapping (the dict ``{agent: action}`` of a
    PettingZoo step)."""
    if isinstance(actions, np.ndarray) or not hasattr(actions, "keys"):
        raise ValueError(
            f"actions must be a dict {{agent: action}} of the live agents, got "
            f"{type(actions).__name__}"
        )


def action_rows(actions, agents, size: int) -> np.ndarray:
    """(len(agents), size) float64 from a dict of actions, one per live agent.

    ``ValueError`` naming the agent for a missing or unknown agent, a shape other than
    ``(size,)``, a value that is not a real number, or a non-finite value.
    """
    check_action_dict(actions)
    if len(actions) != len(agents) or not all(a in actions for a in agents):
        unknown = sorted(str(a) for a in set(actions) - set(agents))
        if unknown:
            raise ValueError(f"unknown agent(s) {unknown}")
        raise ValueError(f"no action for agent(s) {[a for a in agents if a not in actions]}")
    try:
        rows = [np.asarray(actions[agent]) for agent in agents]
        kinds_ok = all(r.dtype.kind in "fiu" for r in rows)
        a = np.array(rows, dtype=np.float64) if kinds_ok else np.empty(0)
    except (ValueError, TypeError):
        a = np.empty(0)
    if a.shape != (len(agents), size):
        for agent in agents:
            shape = np.shape(actions[agent])
            if shape != (size,):
                raise ValueError(f"action of {agent!r} must have shape ({size},), got {shape}")
        raise ValueError(f"actions must be real numbers, got {actions!r}")
    finite = np.isfinite(a).all(axis=1)
    if not finite.all():
        bad = agents[int(np.argmin(finite))]
        raise ValueError(f"action of {bad!r} is not finite: {actions[bad]}")
    return a


def _real_array(actions, what: str) -> np.ndarray:
    """float64 of an array of real numbers (integers or floats, not bools, complex numbers or
    strings: their conversion would drop or invent values); ``ValueError`` otherwise."""
    try:
        a = np.asarray(actions)
        if a.dtype.kind == "O":  # Python objects: only if each is a real number
            a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be real numbers, got {actions!r}") from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{what} must be real numbers, got dtype {a.dtype}: {actions!r}")
    return a.astype(np.float64)


def check_action(action, dim: int) -> np.ndarray:
    """The (1, dim) float64 action of a single-agent env (``check_copy_actions`` with one
    copy): ``ValueError`` for a wrong shape, a non-real dtype, NaN or inf."""
    a = _real_array(action, f"action ({dim} real numbers)")
    if a.shape != (dim,):
        raise ValueError(f"action must have shape ({dim},), got {a.shape}")
    return check_copy_actions(a[None], 1, dim)


def check_copy_actions(actions, n: int, dim: int) -> np.ndarray:
    """The (n, dim) float64 actions of n copies; ``ValueError`` naming the first bad copy (a
    wrong shape, a non-number, NaN or inf), before anything is stepped."""
    a = _real_array(actions, f"actions ({n}, {dim})")
    if a.shape != (n, dim):
        raise ValueError(f"actions must have shape ({n}, {dim}), got {a.shape}")
    ok = np.isfinite(a).all(axis=1)
    if not ok.all():
        i = int(np.argmin(ok))
        raise ValueError(f"action of copy {i} must be finite, got {a[i]}")
    return a


def planar_velocity(actions: np.ndarray, max_speed: float) -> np.ndarray:
    """m/s from planar-velocity actions (..., 2), fractions of ``max_speed``: a norm above 1 is
    clipped to 1 (the action space's documented clipping). Any leading shape: the single envs
    pass (N, 2), the batched ones (B, N, 2), and each row gets the same arithmetic."""
    a = np.array(actions, dtype=np.float64)
    big = np.abs(a).max(axis=-1) > 1e150  # its squared norm would overflow: scale it first
    if big.any():
        a[big] /= np.abs(a[big]).max(axis=-1)[..., None]
    norm2 = a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1]
    if (norm2 > 1.0).any():
        a /= np.maximum(np.sqrt(norm2), 1.0)[..., None]
    return a * max_speed


def velocity_commands(actions, agents, max_speed: float) -> np.ndarray:
    """(len(agents), 2) m/s from a dict of planar-velocity actions (fractions of ``max_speed``).

    Checks that every live agent and no other has an action, each of shape (2,) and finite
    (``ValueError`` naming the agent otherwise); a norm above 1 is clipped to 1.
    """
    return planar_velocity(action_rows(actions, agents, 2), max_speed)


NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def human_figure(figsize):
    """A matplotlib window for ``render_mode="human"``. Without a display (a non-interactive
    backend, or no ``DISPLAY`` / ``WAYLAND_DISPLAY`` on Linux) it warns, once per process, what
    to do instead of drawing nowhere silently (a warning, not an error: PettingZoo's and
    Gymnasium's checkers render every declared mode, headless too)."""
    import os
    import warnings

    with needs_extra("render_mode='human'", "render"):
        import matplotlib
        import matplotlib.pyplot as plt

    backend = matplotlib.get_backend().lower()
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    if backend in NON_INTERACTIVE or (headless and not backend.startswith("module://")):
        warnings.warn(
            f"render_mode='human' needs a display (matplotlib backend {backend!r}, "
            f"DISPLAY={os.environ.get('DISPLAY')!r}): nothing is shown; use "
            "render_mode='rgb_array' for frames, or `marl-sampling record ... --out FILE.mp4`",
            NoDisplayWarning,
            stacklevel=3,
        )
    return plt.figure(figsize=figsize)


class NoDisplayWarning(UserWarning):
    """``render_mode="human"`` without a display."""


def render_figure(env, draw, figsize=(6, 6), panels: int = 1):
    """``env.render()`` for a matplotlib drawing ``draw(ax)`` (``draw(ax_1, ..., ax_panels)``
    for side-by-side panels): an (H, W, 3) uint8 frame in ``"rgb_array"`` mode (off screen), a
    window in ``"human"`` mode; keeps the figure in ``env._fig``."""
    if env.render_mode is None:
        return None
    if env._fig is None:
        if env.render_mode == "rgb_array":
            env._fig = offscreen_figure(figsize)
        else:
            env._fig = human_figure(figsize)
    fig = env._fig
    fig.clf()
    draw(*(fig.add_subplot(1, panels, k + 1) for k in range(panels)))
    if panels > 1:
        fig.tight_layout()
    if env.render_mode == "rgb_array":
        return figure_to_rgb(fig)
    import matplotlib.pyplot as plt

    plt.pause(0.001)
    return None


def close_figure(env) -> None:
    """Release the figure of ``render_figure``."""
    if env._fig is not None and env.render_mode == "human":
        import matplotlib.pyplot as plt

        plt.close(env._fig)
    env._fig = None


class TeamParallelEnv(ParallelEnv):
    """What the package's PettingZoo envs share: a config dataclass built from overrides
    (``config_class``), one agent per vehicle (``f"{agent_prefix}_{i}"``), a flat ``float32``
    observation laid out by ``layout(cfg)`` (``{name: slice}``), planar velocity actions in
    [-1, 1]^2, and rendering of the subclass's ``draw(ax)`` through matplotlib.

    A subclass sets ``metadata``, ``config_class``, ``layout`` and calls ``super().__init__``
    first in its own ``__init__``.
    """

    config_class: type = None
    agent_prefix = "quad"
    render_figsize = (6, 6)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        documented(cls)  # help(env) shows the env module's tables

    @staticmethod
    def layout(cfg) -> dict:
        raise NotImplementedError

    def __init__(self, config=None, render_mode=None, **overrides):
        self.cfg = build_config(self.config_class, config, **overrides)
        self.render_mode = check_render_mode(self.metadata, render_mode)
        self._started = False  # set by the first reset
        self.possible_agents = [f"{self.agent_prefix}_{i}" for i in range(self.cfg.n_vehicles)]
        self.agents = []
        self.observation_layout = self.layout(self.cfg)
        self._obs_dim = max(sl.stop for sl in self.observation_layout.values())
        # per instance: a functools.cache on the methods would keep every env ever asked for
        # a space alive (the cache is the class's), with all of its arrays
        self.observation_spaces = {
            a: spaces.Box(-np.inf, np.inf, (self._obs_dim,), np.float32)
            for a in self.possible_agents
        }
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents
        }
        self._rngs = None
        self._fig = None

    def observation_space(self, agent):
        """The same ``Box`` object every call for an agent (PettingZoo), kept by this env."""
        return self.observation_spaces[self._known_agent(agent)]

    def action_space(self, agent):
        return self.action_spaces[self._known_agent(agent)]

    def _known_agent(self, agent):
        if agent not in self.observation_spaces:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    @property
    def fleet(self):
        """The ``marl_sampling.fleet.Fleet`` flying the vehicles (for baselines and eval)."""
        return self._fleet

    def render(self):
        return render_figure(self, self.draw, figsize=self.render_figsize)

    def draw(self, ax) -> None:
        raise NotImplementedError

    def close(self):
        close_figure(self)


def constructors(raw_env):
    """The module-level ``parallel_env`` and ``env`` (AEC) functions of a ParallelEnv class,
    as PettingZoo envs provide them."""

    def parallel_env(**config):
        """The ParallelEnv (PettingZoo's parallel API); ``config`` overrides the config fields."""
        return raw_env(**config)

    def env(**config):
        """The AEC version (PettingZoo's ``parallel_to_aec`` with the order-enforcing wrapper)."""
        return wrappers.OrderEnforcingWrapper(parallel_to_aec(raw_env(**config)))

    return parallel_env, env


class TaskParallelEnv(TeamParallelEnv):
    """The PettingZoo adapter of a batched task (``envs.task.BatchedTask``) with one copy: agent
    dicts, action checks naming the agent, render. A subclass sets ``task_class`` besides
    ``TeamParallelEnv``'s attributes (or overrides ``make_task``); each ``step`` is one
    decision of the task (``envs.task.held_step``: the action held for the config's
    ``action_repeat`` steps), so the env and ``make_vec``'s copies run the same code.
    """

    task_class: type = None

    def __init__(self, config=None, render_mode=None, **overrides):
        super().__init__(config, render_mode, **overrides)
        self.task = self.make_task()
        self._fleet = self.task.fleets[0] if hasattr(self.task, "fleets") else None
        self._index = {a: i for i, a in enumerate(self.possible_agents)}

    def make_task(self):
        """The task of this env's one copy (``task_class(cfg, 1)``)."""
        return self.task_class(self.cfg, 1)

    def _infos(self, agents, infos=None) -> dict:
        """Per-agent info dicts of Python bools, ints and floats (``tolist`` converts them),
        from ``infos`` ({key: (1, N)}; default the task's now). A task that keeps the envs'
        own dicts (``vector.LoopTask``) gives those, as the env made them."""
        dicts = getattr(self.task, "agent_infos", None)
        if dicts is not None:
            row = dicts(0)
            return {a: dict(row[self._index[a]]) for a in agents}
        rows = {
            k: v[0].tolist() for k, v in (self.task.infos() if infos is None else infos).items()
        }
        return {a: {k: row[self._index[a]] for k, row in rows.items()} for a in agents}

    def reset(self, seed=None, options=None):
        self.task.reset_copy(0, check_reset(seed, options, strict=False))
        self._started = True
        active = self.task.active[0]
        self.agents = [a for a, on in zip(self.possible_agents, active) if on]
        obs = self.task.observations()[0]
        return {a: obs[self._index[a]] for a in self.agents}, self._infos(self.agents)

    def step(self, actions):
        check_can_step(self._started, not self.agents)
        agents = self.agents
        rows = action_rows(actions, agents, self.task.act_dim)
        full = np.zeros((1, len(self.possible_agents), self.task.act_dim))
        full[0, [self._index[a] for a in agents]] = rows
        rewards, terminated, truncated, obs, infos = held_step(self.task, full)
        obs = obs[0]
        idx = self._index
        out = (
            {a: obs[idx[a]] for a in agents},
            {a: float(rewards[0, idx[a]]) for a in agents},
            {a: bool(terminated[0, idx[a]]) for a in agents},
            {a: bool(truncated[0, idx[a]]) for a in agents},
            self._infos(agents, infos),
        )
        active = self.task.active[0]
        self.agents = [a for a in agents if active[idx[a]]]
        if self.render_mode == "human":
            self.render()
        return out

    def state(self) -> np.ndarray:
        return self.task.state()[0]


def copy_info(infos: dict, i: int = 0, n: int = 0) -> dict:
    """Agent n of copy i's info dict from a task's infos ({key: (B, N, ...) array, or a dict
    of them}): Python bools, ints, floats and objects, arrays (copies) for the entries with
    more axes."""
    out = {}
    for key, v in infos.items():
        if isinstance(v, dict):
            out[key] = copy_info(v, i, n)
            continue
        out[key] = v[i, n].copy() if v.ndim > 2 else v.item(i, n) if v.ndim == 2 else v.item(i)
    return out


class TaskGymEnv(gymnasium.Env):
    """The Gymnasium adapter of a one-agent batched task (``envs.task.BatchedTask`` with
    ``possible_agents`` of one) with one copy: ``reset(seed, options)`` and ``step(action)``
    with the action checked (``vector.check_action``: a wrong shape, a non-real dtype, NaN or
    inf raise ``ValueError``), infos as dicts of Python values (plus the task's
    ``reset_infos()`` at a reset), rendering of the subclass's ``draw`` through matplotlib.

    A subclass sets ``metadata``, ``config_class``, ``task_class`` (built as
    ``task_class(cfg, 1)``; or overrides ``make_task``), ``render_figsize``, ``render_panels``
    and ``draw(*axes)``, which reads copy 0 of ``self.task``. Each ``step`` is one decision of
    the task (``envs.task.held_step``), so the env and the vector env's copies run the same
    code.
    """

    config_class: type = None
    task_class: type = None
    render_figsize = (5, 5)
    render_panels = 1

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        documented(cls)  # help(env) shows the env module's tables

    def __init__(self, config=None, render_mode=None, **overrides):
        self.cfg = build_config(self.config_class, config, **overrides)
        self.render_mode = check_render_mode(self.metadata, render_mode)
        self.task = self.make_task()
        self.observation_space, self.action_space = task_spaces(self.task)
        self.observation_layout = dict(self.task.observation_layout)
        self._done = True
        self._started = False
        self._fig = None

    def make_task(self):
        """The task of this env's one copy (``task_class(cfg, 1)``)."""
        return self.task_class(self.cfg, 1)

    def reset(self, seed=None, options=None):
        seed = check_reset(seed, options)
        super().reset(seed=seed)
        task = self.task
        task.reset_copy(0, seed)
        self._done = False
        self._started = True
        info = copy_info(task.infos())
        more = getattr(task, "reset_infos", None)
        if more is not None:
            info.update(copy_info(more()))
        if self.render_mode == "human":
            self.render()
        return task.observations()[0, 0], info

    def step(self, action):
        check_can_step(self._started, self._done)
        a = check_action(action, self.task.act_dim)[:, None, :]
        rewards, terminated, truncated, obs, infos = held_step(self.task, a)
        term, trunc = bool(terminated[0, 0]), bool(truncated[0, 0])
        self._done = term or trunc
        if self.render_mode == "human":
            self.render()
        return obs[0, 0], float(rewards[0, 0]), term, trunc, copy_info(infos)

    def render(self):
        return render_figure(self, self.draw, self.render_figsize, panels=self.render_panels)

    def draw(self, *axes) -> None:
        raise NotImplementedError

    def close(self):
        close_figure(self)
