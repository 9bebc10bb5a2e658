"""``gp_coverage_v1`` (and the previous version, ``gp_coverage_v0``): coverage of a
nonstationary spatiotemporal Gaussian-process field.

Chapter 5 of the dissertation: N vehicles sample a zero-mean, unit-variance GP whose covariance
is the nonstationary squared exponential (2.6) with decorrelation scales sigma_x(x, y),
sigma_y(x, y), tau(t); each takes one noisy measurement per step; the team keeps the mapping
error (2.7) low over the domain and over time.

| Agents      | ``quad_0`` ... ``quad_{N-1}`` (N = ``n_vehicles``, default 5; v0: ``veh_i``)      |
|-------------|----------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (2,), float32)``: desired planar velocity / ``max_speed``; a norm   |
|             | above 1 is clipped to 1 (the only clipping); NaN, inf or a wrong shape raise     |
| Observation | ``Box(-inf, inf, (D,), float32)``, D = k^2 + 2 + T + 3 + 2 with T = 3 K          |
|             | (``n_teammates`` = K, default 3: D = 65 whatever N) or T = 2 (N - 1)            |
|             | (``n_teammates=None``, v0's default); layout below, ``env.observation_layout``   |
| State       | ``Box(-inf, inf, (n^2 + 2 N,), float32)``, n = ``grid_n``: the mapping-error map |
|             | now (2.7), the n x n cells flattened with the cell (i, j) at i n + j, i along +x |
|             | (``grid_xy_km`` holds the cells' centres in this order), each in [0, 1]; then  |
|             | every vehicle's (x, y) / half-width in agent order (each in [-1, 1])             |
| Reward      | shared: minus the mean mapping error over the grid at the current time           |
| Termination | none; truncation after ``horizon`` steps (96 of 0.25 h: 24 h)                    |
| Decision    | ``action_repeat`` = k steps of ``dt`` per ``step`` (default 1): the action held,   |
|             | the rewards summed, one measurement per vehicle per step; ceil(horizon / k)      |
|             | decisions (``marl_sampling.envs.task``)                                          |

Observation of each agent, in order:

| slice        | content                                                                  |
|--------------|--------------------------------------------------------------------------|
| ``crop``     | k x k (default 7 x 7) egocentric crop of the mapping-error map now (in   |
|              | [0, 1]), rows along +x, centred on the agent's cell; outside the domain 0 |
| ``position`` | own (x, y) / half-width                                                  |
| ``teammates``| ``n_teammates=K`` (v1's default, K = 3): the K nearest teammates,        |
|              | nearest first (lower index on a tie), (dx, dy) / half-width each, then K |
|              | mask entries (1 real, 0 padding when N - 1 < K; padding positions are    |
|              | 0), as ``target_detection_v0``'s neighbours: the size does not grow with |
|              | N; ``n_teammates=None`` (v0's default): every teammate's relative        |
|              | (dx, dy) / half-width, in agent order (2 (N - 1) entries)                |
| ``local``    | ``scales_known``: (sigma_x, sigma_y, tau) at the agent / their base values; |
|              | otherwise the agent's last two measured values and the team's mean last  |
|              | value (the field has unit variance)                                      |
| ``time``     | time of day / 24 h, and elapsed fraction of the episode                 |

Infos per agent and step: ``mean_error``, ``max_error`` (over the grid now), ``measurements``
(kept in the map's window); with ``action_repeat`` = k, those of a decision's last step. At the
last step the infos also hold the episode's figures of merit of Fig. 5.7:
``space_time_mean_error`` and ``space_time_max_error``, the mapping error over the whole
space-time grid (``grid_n`` x ``grid_n`` x hourly slices), each slice from every
measurement of the episode, before or after it, whose temporal correlation with it reaches
``correlation_threshold`` (``estimation.gp.windowed_errors``).

Per step: commands -> fleet (kinematic single integrator of chapter 5, or the 6-DOF fleet in a
scaled arena) -> each vehicle measures the field at (x, y, t) (noise variance ``noise_variance``)
-> ``GPMap`` appends them, drops measurements whose temporal correlation with now fell below
``correlation_threshold``, and gives the mapping error on the grid now (2.7).

Defaults (the text gives the Fig. 5.7 set-up only in words; numbers assumed unless cited): five
vehicles (text), Omega = [-5, 5]^2 km, 24 h (the dip "at t = 12 hours" lies mid-episode), the
``DipScales`` field (dip at x = y = 0 km and t = 12 h, text; sigma_0 = 2 km, tau_0 = 4 h, assumed),
a measurement every dt = 0.25 h, noise variance 0.01, speed limit 3 km/h (with it, five
vehicles on a spanning-tree path of about 50 km revisit each place about once per tau_0, the
regime of Theorem 5.2.1), a 20 x 20 grid, correlation threshold 1e-4.

``covariance`` picks the reading of (2.6) (``fields.covariance``): ``"printed"`` (the default,
the 1/2 as printed, C = e^(-1/2) at one decorrelation scale) or ``"one_over_e"`` (section 2.2's
"1/e" and (5.4), C = 1/e at one scale); the field, the map and the figures of merit use it, the
observation's scales and the baselines' plans are the scales themselves.

Quadrotor mode flies the fleet in a scaled arena: ``arena_m_per_km`` metres of flight per km of
field and ``arena_s_per_h`` seconds of flight per hour, so the commanded speed limit in the arena
is max_speed * arena_m_per_km / arena_s_per_h m/s; positions are mapped back to km.

``scales_known=False`` is the explore-versus-exploit problem (5.6–5.7): the observation then holds
measured values of a sampled ground-truth field (``FieldSampler``) instead of the scales.

Bounds: a wind above ``_validation.MAX_WIND_SPEED`` and a config whose estimated arrays or work
per step (``GPCoverageConfig.cost``: the measurement window, the grid, the space-time slices)
exceed ``MAX_BYTES`` / ``MAX_WORK`` are refused. ``reset``: ``seed`` None or an integer >= 0,
``options`` None or ``{}``.

Versions (one implementation; ``raw_env`` is v0, ``raw_env_v1`` sets v1's three class
attributes: ``metadata["name"]``, ``config_class`` and ``agent_prefix``):

* v1 (``gp_coverage_v1``): agents ``quad_i``, the prefix of the other team envs;
  ``n_teammates`` defaults to K = 3 (``GPCoverageConfigV1``), ``target_detection_v0``'s
  ``n_neighbours``: three of the default four teammates, the near ones, whose coverage a vehicle
  would duplicate in its next steps (a step is 0.75 km at the default 3 km/h and 0.25 h, lanes
  are 1.5-2 km apart); a fixed K keeps the observation's size at any N, so one policy runs on
  any team (v0's policies, remapped onto v1's layout and fine-tuned, moved by under 0.004 of
  mapping error: docs/training-gp.md). Everything else is v0's, step for step.
* v0 (``gp_coverage_v0``, first release): agents ``veh_i``, every teammate in agent order by
  default; kept registered and unchanged (``tests/data/episodes_gp_coverage_v0.json``) for the
  stored results and the policies trained on it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from marl_sampling._validation import (
    Cost,
    check_cost,
    check_magnitudes,
    documented_fields,
    flag,
    int_at_least,
    neighbours,
    odd_positive_int,
    one_of,
    open_interval,
    positive,
    positive_int,
    substeps,
)
from marl_sampling.envs._common import (
    TaskParallelEnv,
    check_can_step,
    check_reset,
    constructors,
    layout_slices,
    spawn_streams,
    velocity_commands,
)
from marl_sampling.envs.vector import LoopTask
from marl_sampling.estimation.gp import GPMap, windowed_errors
from marl_sampling.fields.covariance import COVARIANCE_FORMS, covariance_scales, evaluate_scales
from marl_sampling.fields.sampler import FieldSampler
from marl_sampling.fields.scales import DipScales
from marl_sampling.fields.scales import from_spec as scales_from_spec
from marl_sampling.fleet import DYNAMICS, Fleet, FleetConfig

ENV_ID = "gp_coverage_v0"
ENV_ID_V1 = "gp_coverage_v1"


@documented_fields
@dataclass(frozen=True)
class GPCoverageConfig:
    """Configuration of ``gp_coverage_v0`` (see the module docstring for the defaults' sources).

    The episode is ``horizon`` steps of ``dt`` h (``duration`` = horizon * dt h, 24 by default).
    ``duration=`` (h) is the deprecated way to set it: it becomes horizon = round(duration /
    dt) steps, with a ``DeprecationWarning``, for one version.
    """

    n_vehicles: int = 5
    """N, the vehicles (agents ``veh_0`` ... ``veh_{N-1}``)."""
    half_width: float = 5.0
    """km; the domain is [-half_width, half_width]^2."""
    horizon: int = 96
    """steps of ``dt`` per episode (96: 24 h, the dip at t = 12 h mid-episode)."""
    dt: float = 0.25
    """h, the step: one measurement per vehicle per step."""
    max_speed: float = 3.0
    """km/h, the speed limit (an action of norm 1)."""
    noise_variance: float = 0.01
    """measurement noise variance, of the unit-variance field."""
    scales: object = field(default_factory=DipScales)
    """the decorrelation scales (sigma_x, sigma_y, tau) of (2.6): a scale function of
    ``marl_sampling.fields.scales`` or a spec for its ``from_spec``."""
    scales_known: bool = True
    """True: the observation holds the scales at the agent; False: measured values of a sampled
    ground-truth field instead (the explore-versus-exploit problem, 5.6-5.7)."""
    grid_n: int = 20
    """cells per side of the mapping-error grid (at least 3)."""
    crop: int = 7
    """k, the side (odd) of the egocentric crop of the error map in the observation."""
    correlation_threshold: float = 1e-4
    """in (0, 1): the map drops measurements whose temporal correlation with now fell below
    it."""
    space_time_slices_per_h: float = 1.0
    """time resolution of the episode's figures of merit (Fig. 5.7's space-time error)."""
    dynamics: str = "kinematic"
    """``"kinematic"`` (the single integrator of chapter 5) or ``"quadrotor"`` (the 6-DOF fleet
    in a scaled arena)."""
    arena_m_per_km: float = 1.0
    """quadrotor mode: metres of flight per km of field."""
    arena_s_per_h: float = 4.0
    """quadrotor mode: seconds of flight per hour of field time."""
    wind: object = None
    """quadrotor mode: a ``marl_sampling.wind`` field or a spec for ``wind.from_spec``."""
    n_teammates: int | None = None
    """None: the observation's ``teammates`` part holds every teammate's (dx, dy), in agent
    order (its size grows with N); K: the K nearest teammates, nearest first, each (dx, dy)
    then K masks, as in the other team envs (size 3 K, whatever N; at most max(N - 1, 16))."""
    action_repeat: int = 1
    """k, the decision interval: each action is held for k steps of ``dt`` (rewards summed,
    the last step's observation; ``envs.task``). 1: a decision every step."""
    covariance: str = COVARIANCE_FORMS[0]
    """the reading of (2.6) the field and the mapping error use (``fields.covariance``):
    ``"printed"`` (the 1/2 as printed: C = e^(-1/2) at one decorrelation scale) or
    ``"one_over_e"`` (section 2.2's words and (5.4): C = 1/e at one scale)."""

    def __post_init__(self):
        positive_int(self.action_repeat, "action_repeat")
        check_magnitudes(
            self, scales=("half_width", "dt", "noise_variance", "arena_m_per_km", "arena_s_per_h")
        )
        positive_int(self.n_vehicles, "n_vehicles")
        positive(self.half_width, "half_width")
        positive_int(self.horizon, "horizon")
        positive(self.dt, "dt")
        positive(self.max_speed, "max_speed")
        positive(self.noise_variance, "noise_variance")
        try:
            object.__setattr__(self, "scales", scales_from_spec(self.scales))
        except ValueError as err:
            raise ValueError(f"scales: {err}") from None
        try:
            evaluate_scales(self.scales, np.zeros((1, 3)))
        except (ValueError, TypeError) as err:
            raise ValueError(f"scales: {err}") from None
        int_at_least(self.grid_n, "grid_n", 3)
        odd_positive_int(self.crop, "crop")
        open_interval(self.correlation_threshold, "correlation_threshold", 0.0, 1.0)
        positive(self.space_time_slices_per_h, "space_time_slices_per_h")
        one_of(self.dynamics, "dynamics", DYNAMICS)
        if self.n_teammates is not None:
            neighbours(self.n_teammates, self.n_vehicles, "n_teammates")
        one_of(self.covariance, "covariance", COVARIANCE_FORMS)
        positive(self.arena_m_per_km, "arena_m_per_km")
        positive(self.arena_s_per_h, "arena_s_per_h")
        flag(self.scales_known, "scales_known")
        from marl_sampling.wind import check_speeds, from_spec

        object.__setattr__(self, "wind", from_spec(self.wind))
        check_speeds(self.wind, "wind")
        if self.dynamics == "quadrotor":
            substeps(self.dt * self.arena_s_per_h, FleetConfig().physics_dt, "dt * arena_s_per_h")
        check_cost(self.cost())

    def cost(self) -> Cost:
        """Estimated bytes and work per step of the env (``_validation.check_cost``).

        The map keeps W = N w measurements, w the steps within which the temporal correlation
        stays above ``correlation_threshold`` at the largest tau of the episode (at most the
        horizon): its Cholesky factor (W^2), the cross-covariances with the G = grid_n^2 cells
        and their scratch (4 W G), the padded crop map, the observations (N x D), and the
        episode's measurements with the space-time slices of the last step (S x N x horizon).
        Work: the triangular solve of a query (W^2 G) and the factor's update (N W^2), BLAS
        flops counted a fortieth (they run about 40 times faster than the loops the unit is
        calibrated on), and the space-time figures of the last step (S W G) likewise.
        """
        N, n, k = self.n_vehicles, self.grid_n, self.crop
        G = n * n
        ts = np.linspace(0.0, self.duration, 97)
        cov = self.covariance_scales
        tau = float(evaluate_scales(cov, np.column_stack([0 * ts, 0 * ts, ts]))[:, 2].max())
        lag = tau * math.sqrt(2.0 * math.log(1.0 / self.correlation_threshold))
        w = min(self.horizon, math.ceil(lag / self.dt) + 1)
        W = N * w
        S = max(2, round(self.duration * self.space_time_slices_per_h) + 1)
        D = k * k + 2 + _teammate_size(self) + 5
        size = 8 * (W * W + 4 * W * G + (n + k) ** 2 + S * (N * self.horizon + G))
        size += 4 * 2 * N * D
        work = (W * W * G + N * W * W + S * W * G) / 40 + N * D
        if self.dynamics == "quadrotor":
            sub = substeps(self.dt * self.arena_s_per_h, FleetConfig().physics_dt, "dt")
            work += sub * N * (2000 + 80 * N)
        fields = {"n_vehicles": N, "grid_n": n, "crop": k, "horizon": self.horizon, "dt": self.dt,
                  "space_time_slices_per_h": self.space_time_slices_per_h,
                  "correlation_threshold": self.correlation_threshold}  # fmt: skip
        return Cost(size, work, fields)

    @property
    def covariance_scales(self):
        """The scale function the field and the mapping error evaluate (2.6) with: ``scales``
        in the reading ``covariance`` (``fields.covariance.covariance_scales``)."""
        return covariance_scales(self.scales, self.covariance)

    @property
    def duration(self) -> float:
        """h, the episode's length: horizon * dt."""
        return self.horizon * self.dt

    @property
    def bounds(self) -> tuple:
        h = self.half_width
        return (-h, h, -h, h)

    @property
    def base_scales(self) -> np.ndarray:
        """(sigma_x, sigma_y, tau) of the field far from any dip (at the domain corner, t = 0)."""
        corner = np.array([[self.half_width, self.half_width, 0.0]])
        return evaluate_scales(self.scales, corner)[0]

    @property
    def lane_spacing(self) -> float:
        """km, the base spatial scale: lawnmower lanes one decorrelation scale apart."""
        return float(self.base_scales[0])


@documented_fields
@dataclass(frozen=True)
class GPCoverageConfigV1(GPCoverageConfig):
    """Configuration of ``gp_coverage_v1``: ``GPCoverageConfig`` (v0's) with the K = 3 nearest
    teammates by default (see the module docstring's "Versions"), so the observation's size
    does not grow with N."""

    n_teammates: int | None = 3
    """K: the K nearest teammates in the observation's ``teammates`` part, nearest first, each
    (dx, dy) then K masks (0 for the slots beyond the N - 1 teammates), as in the other team
    envs (size 3 K, whatever N; at most max(N - 1, 16)); None: every teammate's (dx, dy), in
    agent order (v0's default; the size grows with N)."""


def _teammate_size(cfg: GPCoverageConfig) -> int:
    """Entries of the ``teammates`` part: 2 (N - 1), or 3 K with ``n_teammates`` = K."""
    return 2 * (cfg.n_vehicles - 1) if cfg.n_teammates is None else 3 * cfg.n_teammates


def observation_layout(cfg: GPCoverageConfig) -> dict:
    """Slices of the flat observation vector (see the module docstring)."""
    parts = [
        ("crop", cfg.crop**2),
        ("position", 2),
        ("teammates", _teammate_size(cfg)),
        ("local", 3),
        ("time", 2),
    ]
    return layout_slices(parts)


def nearest_teammates(xy: np.ndarray, i: int, K: int, scale: float) -> np.ndarray:
    """The ``teammates`` part (3 K,) of agent ``i`` with ``n_teammates`` = K: the K nearest
    other vehicles of ``xy`` (N, 2), nearest first (the lower index first on a tie), each
    relative (dx, dy) / ``scale``, then K masks (1 real, 0 padding; padding positions 0)."""
    rel = xy - xy[i]
    d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
    d2[i] = np.inf
    order = np.argsort(d2, kind="stable")[: min(K, len(xy) - 1)]
    out = np.zeros(3 * K)
    m = len(order)
    out[: 2 * m] = (rel[order] / scale).ravel()
    out[2 * K : 2 * K + m] = 1.0
    return out


class raw_env(TaskParallelEnv):  # noqa: N801 - PettingZoo's naming convention
    """The ``gp_coverage_v0`` ParallelEnv; see the module docstring. Its one copy is itself
    (``vector.LoopTask``): ``reset_episode`` and ``step_once`` are the env's reset and one step
    of ``dt``, and ``reset`` / ``step`` (one decision, ``action_repeat`` steps) come from
    ``TaskParallelEnv``, as ``make_vec``'s copies are held by ``TeamVectorEnv``."""

    metadata = {
        "name": ENV_ID,
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 10,
    }

    config_class = GPCoverageConfig
    agent_prefix = "veh"  # v0's; gp_coverage_v1's is "quad", as the other team envs'
    render_figsize = (6.6, 5.4)
    layout = staticmethod(observation_layout)

    def __init__(self, config: GPCoverageConfig | None = None, render_mode=None, **overrides):
        super().__init__(config, render_mode, **overrides)
        c = self.cfg
        n = c.grid_n
        self.dx = 2 * c.half_width / n
        centres = -c.half_width + (np.arange(n) + 0.5) * self.dx
        self.grid_x = centres
        X, Y = np.meshgrid(centres, centres, indexing="ij")
        self._grid_xy = np.column_stack([X.ravel(), Y.ravel()])
        self._map = GPMap(
            self._grid_xy, c.covariance_scales, c.noise_variance, c.correlation_threshold
        )
        self._quad = c.dynamics == "quadrotor"
        scale = c.arena_m_per_km if self._quad else 1.0
        speed = c.max_speed * c.arena_m_per_km / c.arena_s_per_h if self._quad else c.max_speed
        self._m_per_km = scale  # fleet metres per km of field (1 in kinematic mode)
        self._fleet = Fleet(
            FleetConfig(
                n_vehicles=c.n_vehicles,
                max_speed=speed,
                dynamics=c.dynamics,
                wind=c.wind,
                altitude=1.0,
            )
        )
        self._base = c.base_scales
        self._pad = c.crop // 2
        self._padded = np.zeros((n + 2 * self._pad, n + 2 * self._pad))

    @functools.cached_property
    def state_space(self):
        c = self.cfg
        return spaces.Box(-np.inf, np.inf, (c.grid_n**2 + 2 * c.n_vehicles,), np.float32)

    def make_task(self):
        return LoopTask.of([self])

    # ------------------------------------------------------------------ episode
    def reset_episode(self, seed=None, options=None):
        """The episode's reset (``reset`` calls it through the task)."""
        seed = check_reset(seed, options, strict=False)
        if seed is not None or self._rngs is None:
            self._rngs = spawn_streams(seed, ("layout", "field", "wind"))
        c = self.cfg
        self.agents = list(self.possible_agents)
        self._started = True
        self._t = 0
        start = self._rngs["layout"].uniform(-c.half_width, c.half_width, (c.n_vehicles, 2))
        self._fleet.reset(start * self._m_per_km)
        self._map.clear()
        self._sampler = (
            FieldSampler(
                c.covariance_scales, c.noise_variance, c.correlation_threshold, self._rngs["field"]
            )
            if not c.scales_known
            else None
        )
        self._all_points = []
        self._last_values = np.zeros((c.n_vehicles, 2))
        self._tracks = [self._xy()]
        self._error = np.ones(len(self._grid_xy))
        obs = self._observations()
        info = self._info()
        return obs, {a: dict(info) for a in self.agents}

    def _xy(self) -> np.ndarray:
        return self._fleet.xy / self._m_per_km

    def _commands(self, actions) -> np.ndarray:
        """(N, 2) in the fleet's units from the action dict (validated; norm clipped to 1)."""
        return velocity_commands(actions, self.agents, self._fleet.config.max_speed)

    def step_once(self, actions):
        """One step of ``dt`` under the action dict (``step`` holds it ``action_repeat``
        times)."""
        c = self.cfg
        check_can_step(self._started, not self.agents)
        cmd = self._commands(actions)
        step_time = c.dt * c.arena_s_per_h if self._quad else c.dt
        self._fleet.advance(cmd, step_time)
        self._fleet.confine(tuple(b * self._m_per_km for b in c.bounds))
        self._t += 1
        t_now = self._t * c.dt
        pts = np.column_stack([self._xy(), np.full(c.n_vehicles, t_now)])
        if self._sampler is not None:
            values = self._sampler.sample(pts)
            self._last_values = np.column_stack([values, self._last_values[:, 0]])
        self._map.append(pts)  # one measurement per vehicle per step
        self._map.drop_stale(t_now)
        self._error = self._map.error_at(t_now)  # (2.7) on the grid now
        self._all_points.append(pts)
        self._tracks.append(self._xy())
        truncated = self._t >= c.horizon
        reward = -float(self._error.mean())
        obs = self._observations()
        info = self._info()
        if truncated:
            info.update(self.space_time_error())
        agents = self.agents
        rewards = {a: reward for a in agents}
        terms = {a: False for a in agents}
        truncs = {a: truncated for a in agents}
        infos = {a: dict(info) for a in agents}
        if truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def _info(self) -> dict:
        return {
            "mean_error": float(self._error.mean()),
            "max_error": float(self._error.max()),
            "measurements": len(self._map),
        }

    def space_time_error(self) -> dict:
        """Fig. 5.7's figures of merit: mean and max mapping error over the space-time grid
        (grid x slices every 1 / ``space_time_slices_per_h`` h over the episode so far), each
        slice from the measurements taken, before or after it, that are temporally correlated
        with it (``windowed_errors``)."""
        c = self.cfg
        if not self._all_points:
            return {"space_time_mean_error": 1.0, "space_time_max_error": 1.0}
        t_end = self._t * c.dt
        n_slices = max(2, int(round(t_end * c.space_time_slices_per_h)) + 1)
        # each slice from the measurements temporally correlated with it, by the map's rule
        errs = windowed_errors(
            self._grid_xy,
            np.concatenate(self._all_points),
            np.linspace(0.0, t_end, n_slices),
            c.covariance_scales,
            c.noise_variance,
            c.correlation_threshold,
        )
        return {
            "space_time_mean_error": float(errs.mean()),
            "space_time_max_error": float(errs.max()),
        }

    def _observations(self):
        c = self.cfg
        lay = self.observation_layout
        n, p = c.grid_n, self._pad
        self._padded[p : p + n, p : p + n] = self._error.reshape(n, n)
        xy = self._xy()
        cells = np.clip(np.floor((xy + c.half_width) / self.dx).astype(int), 0, n - 1)
        t_now = self._t * c.dt
        if c.scales_known:
            local = evaluate_scales(c.scales, np.column_stack([xy, np.full(len(xy), t_now)]))
            local = local / self._base
        else:
            team = np.full((len(xy), 1), self._last_values[:, 0].mean())
            local = np.column_stack([self._last_values, team])
        time = np.array([(t_now % 24.0) / 24.0, self._t / c.horizon])
        obs = {}
        for i, agent in enumerate(self.agents):
            o = np.empty(self._obs_dim, dtype=np.float32)
            ci, cj = cells[i]
            o[lay["crop"]] = self._padded[ci : ci + c.crop, cj : cj + c.crop].ravel()
            o[lay["position"]] = xy[i] / c.half_width
            if c.n_teammates is None:
                o[lay["teammates"]] = (np.delete(xy, i, axis=0) - xy[i]).ravel() / c.half_width
            else:
                o[lay["teammates"]] = nearest_teammates(xy, i, c.n_teammates, c.half_width)
            o[lay["local"]] = local[i]
            o[lay["time"]] = time
            obs[agent] = o
        return obs

    def state(self) -> np.ndarray:
        return np.concatenate([self._error, (self._xy() / self.cfg.half_width).ravel()]).astype(
            np.float32
        )

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def positions_km(self) -> np.ndarray:
        return self._xy()

    @property
    def grid_xy_km(self) -> np.ndarray:
        """(grid_n^2, 2) the map's cell centres, km, in the order of the state's error map."""
        return self._grid_xy.copy()

    @property
    def error_map(self) -> np.ndarray:
        n = self.cfg.grid_n
        return self._error.reshape(n, n).copy()

    # ------------------------------------------------------------------ rendering
    def draw(self, ax):
        """The mapping-error map now (with its colour bar), the vehicles and their recent
        tracks."""
        c = self.cfg
        h = c.half_width
        image = ax.imshow(
            self.error_map.T,
            origin="lower",
            extent=(-h, h, -h, h),
            cmap="viridis",
            vmin=0.0,
            vmax=1.0,
        )
        bar = ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
        bar.set_label("mapping error (2.7), a fraction of the prior variance")
        tracks = np.array(self._tracks[-40:])
        for i in range(c.n_vehicles):
            ax.plot(
                tracks[:, i, 0],
                tracks[:, i, 1],
                "w-",
                lw=0.8,
                alpha=0.7,
                label="recent track" if i == 0 else None,
            )
        xy = self._xy()
        ax.scatter(xy[:, 0], xy[:, 1], s=40, c="red", edgecolors="white", label="vehicle")
        ax.set_xlim(-h, h)
        ax.set_ylim(-h, h)
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
        ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
        ax.set_title(
            f"t = {self._t * c.dt:.2f} h, mean error {self._error.mean():.3f}",
            loc="left",
            fontsize=10,
        )


class raw_env_v1(raw_env):  # noqa: N801 - PettingZoo's naming convention
    """The ``gp_coverage_v1`` ParallelEnv: v0's code, with agents ``quad_i`` and the K = 3
    nearest teammates by default (the module docstring's "Versions")."""

    metadata = {**raw_env.metadata, "name": ENV_ID_V1}
    config_class = GPCoverageConfigV1
    agent_prefix = "quad"


parallel_env, env = constructors(raw_env)
parallel_env_v1, env_v1 = constructors(raw_env_v1)
