"""``pitch_stand_v0``: hold a two-rotor pitch stand at a target angle in an unknown uniform wind.

Section 3.2 of the dissertation: the one-degree-of-freedom stand of 3.2.1, (3.29)–(3.37)
(``marl_sampling.dynamics.pitch_stand``), driven by its two rotor speeds, in a uniform wind along
its zero-pitch axis whose speed is estimated by a recursive Bayesian filter from a noisy
anemometer (the experiment of Fig. 3.8;
``marl_sampling.estimation.wind_estimator.WindSpeedFilter``).
Single agent, a ``gymnasium.Env``.

| Action      | ``Box(-1, 1, (2,), float32)``: normalised rotor speeds, Omega_k =             |
|             | ``nominal_speed`` + a_k ``speed_span`` (rad/s; default 500 + 100 a_k). Entries |
|             | outside [-1, 1] are clipped to it (the only clipping); NaN, inf or a wrong     |
|             | shape raise ``ValueError``. a = (0, 0) is the open loop of Fig. 3.8(a) (equal  |
|             | speeds: the stand turns to pi/2)                                               |
| Observation | ``Box(-inf, inf, (4,), float32)``, measured with noise, layout below           |
| Reward      | -``tracking_weight`` (theta - theta_d)^2 - ``effort_weight`` (a_1^2 + a_2^2)/2 |
|             | per step (theta, theta_d in rad, a the clipped action), and -``crash_cost``   |
|             | on the step that hits a stop                                                   |
| Termination | the stand hits a mechanical stop, abs(theta) >= ``angle_limit`` (assumed      |
|             | 3 pi/4: the text gives none; the open-loop swing to pi/2 of Fig. 3.8(a) stays  |
|             | inside it)                                                                     |
| Truncation  | after ``horizon`` steps (default 500 steps of 0.02 s: 10 s, as Fig. 3.8)       |

Observation, in order (``env.observation_layout`` gives the indices):

| index | content                                                                          |
|-------|----------------------------------------------------------------------------------|
| 0     | measured pitch theta / pi (noise std ``angle_noise`` rad)                          |
| 1     | measured pitch rate theta_dot / ``rate_scale`` (noise std ``rate_noise`` rad/s)    |
| 2     | target angle theta_d / pi                                                          |
| 3     | wind speed v_inf / ``wind_scale``: by ``wind_estimate``, the Bayes filter's         |
|       | posterior mean (``"bayes"``, default), the true speed (``"true"``) or 0 (``"none"``) |

Infos (reset and every step): ``theta``, ``theta_dot`` (true, rad, rad/s), ``target`` (rad),
``wind_speed`` (true, m/s), ``wind_estimate`` (m/s, as observed), ``rotor_speeds`` ((2,), rad/s,
those applied on the last step), ``error`` (theta - theta_d, rad), ``crashed`` (bool).

Task (``reset``): theta_d uniform in ``target_range`` (rad, default [pi/12, 5 pi/12]), the wind
speed uniform in ``wind_range`` (m/s, default [0, 6]), the stand at rest at theta uniform in
``initial_angle_range`` (rad, default [-0.2, 0.2]); the Bayes filter restarts from a uniform
prior on [0, ``wind_scale``] and takes one reading. Per step: the action's rotor speeds are held
over ``substeps`` RK4 steps of dt / substeps (the full model (3.37)), then one anemometer reading
(std ``anemometer_noise`` m/s) updates the filter and the pitch and rate are measured.

Bounds: dt / substeps (the RK4 step) at most ``_validation.MAX_RK4_STEP`` = 1 s, ``wind_range`` at
most ``MAX_WIND_SPEED`` = 100 m/s. ``reset``: ``seed`` None or an integer >= 0, ``options`` None
or ``{}``.

Randomness: ``reset(seed)`` seeds two independent streams (``task``: target, wind, initial
angle; ``sensor``: every measurement noise); same seed, same episode.

Vector env: ``vector_env(num_envs=B, **config)``, also ``gymnasium.make_vec(
"marl_sampling/PitchStand-v0", num_envs=B, vectorization_mode="vector_entry_point",
**config)``: a Gymnasium ``VectorEnv`` of B stands. The env and the vector env share one
implementation, ``PitchStandBatch`` (the env is its B = 1): the dynamics of all stepped copies
advance in one batched ``rk4_step`` call; each copy's anemometer reading, Bayes filter and
measurement noise are its own (a loop over the copies, as the filter is per copy).

| Observation | ``Box(-inf, inf, (B, 4), float32)``, row i the observation of copy i          |
|-------------|-------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (B, 2), float32)``, clipped as the env's; every row is checked   |
|             | first (a wrong shape, NaN or inf raise ``ValueError`` naming the copy;        |
|             | nothing is stepped)                                                           |
| Reward,     | (B,) float64, bool, bool, as the env's                                         |
| flags       |                                                                               |
| Infos       | the env's keys as arrays of B (``rotor_speeds`` (B, 2)) with ``_key`` masks   |
| Autoreset   | ``autoreset_mode``: ``NEXT_STEP`` (default), ``SAME_STEP``, ``DISABLED``, as  |
|             | ``quadrotor_wind``'s vector env                                                |
| Seeds       | ``reset(seed=[s_0, ...])``: copy i is the env reset with s_i; an int s: s + i; |
|             | an auto-reset is the env's ``reset()`` without a seed (the copy's own task    |
|             | and sensor streams go on): copy i replays the env's episodes bit for bit      |

Version history: v0, first release.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from marl_sampling._validation import (
    MAX_RK4_STEP,
    MAX_SUBSTEPS,
    MAX_WIND_SPEED,
    Cost,
    check_cost,
    check_magnitudes,
    documented_fields,
    non_negative,
    one_of,
    positive,
    positive_int,
    range_pair,
)
from marl_sampling.dynamics.pitch_stand import PitchStandParams, rk4_step, rotor_inflows
from marl_sampling.envs._common import TaskGymEnv, spawn_streams
from marl_sampling.envs.vector import BatchVectorEnv
from marl_sampling.estimation.wind_estimator import WIND_ESTIMATES, WindSpeedFilter

ENV_ID = "pitch_stand_v0"


@documented_fields
@dataclass(frozen=True)
class PitchStandConfig:
    """Configuration of ``pitch_stand_v0`` (see the module docstring; all values assumed, the
    text gives none for the experiment). Every field's own text is in the ``Fields`` section
    below."""

    params: PitchStandParams = field(default_factory=PitchStandParams)
    """the stand (``dynamics.pitch_stand.PitchStandParams``)."""
    dt: float = 0.02
    """s, the env step (the control period)."""
    substeps: int = 2
    """RK4 steps per env step (dt / substeps at most ``MAX_RK4_STEP``)."""
    horizon: int = 500
    """steps per episode (10 s at the default dt, as Fig. 3.8)."""
    nominal_speed: float = 500.0
    """rad/s, the rotor speed of a zero action (nominal_speed - speed_span >= 0)."""
    speed_span: float = 100.0
    """rad/s, the rotor-speed change of a full action (nominal_speed + speed_span at most
    params.speed_max)."""
    target_range: tuple = (math.pi / 12, 5 * math.pi / 12)
    """(low, high) rad: the target angle theta_d, uniform per episode, inside the stops."""
    wind_range: tuple = (0.0, 6.0)
    """(low, high) m/s: the wind speed, uniform per episode (at most ``MAX_WIND_SPEED``)."""
    initial_angle_range: tuple = (-0.2, 0.2)
    """(low, high) rad: the starting angle, uniform per episode, the stand at rest."""
    angle_limit: float = 0.75 * math.pi
    """rad (at most pi): the mechanical stops at +-angle_limit (a crash)."""
    angle_noise: float = 0.005
    """rad, std of the measured pitch."""
    rate_noise: float = 0.02
    """rad/s, std of the measured pitch rate."""
    anemometer_noise: float = 0.5
    """m/s, std of the anemometer reading."""
    wind_estimate: str = "bayes"
    """the observed wind: one of ``estimation.wind_estimator.WIND_ESTIMATES`` (the Bayes
    filter's posterior mean, the true speed, or 0)."""
    wind_process_noise: float = 0.01
    """m/s per step, the random walk of the filter's predict."""
    wind_scale: float = 10.0
    """m/s: the observation's wind scale and the top of the filter's grid (at least wind_range's
    top)."""
    rate_scale: float = 2.0 * math.pi
    """rad/s, the observation's pitch-rate scale."""
    tracking_weight: float = 1.0
    """reward weight of the squared tracking error (theta - theta_d)^2, rad^2."""
    effort_weight: float = 0.01
    """reward weight of the mean squared clipped action, (a_1^2 + a_2^2) / 2."""
    crash_cost: float = 10.0
    """reward on hitting a stop (subtracted)."""

    def __post_init__(self):
        check_magnitudes(self, scales=("rate_scale", "wind_scale", "anemometer_noise"))
        if not isinstance(self.params, PitchStandParams):
            raise ValueError(f"params must be a PitchStandParams, got {self.params!r}")
        positive(self.dt, "dt")
        if positive_int(self.substeps, "substeps") > MAX_SUBSTEPS:
            raise ValueError(f"substeps must be at most {MAX_SUBSTEPS}, got {self.substeps}")
        if self.dt / self.substeps > MAX_RK4_STEP:
            raise ValueError(
                f"dt / substeps (the RK4 step) must be at most MAX_RK4_STEP = {MAX_RK4_STEP:g} s, "
                f"got dt = {self.dt!r}, substeps = {self.substeps!r}"
            )
        positive_int(self.horizon, "horizon")
        positive(self.nominal_speed, "nominal_speed")
        positive(self.speed_span, "speed_span")
        if self.speed_span > self.nominal_speed:
            raise ValueError(
                f"speed_span ({self.speed_span} rad/s) exceeds nominal_speed "
                f"({self.nominal_speed} rad/s): a rotor cannot spin backwards"
            )
        if self.nominal_speed + self.speed_span > self.params.speed_max:
            raise ValueError(
                f"nominal_speed + speed_span = {self.nominal_speed + self.speed_span} rad/s "
                f"exceeds params.speed_max = {self.params.speed_max} rad/s"
            )
        lim = positive(self.angle_limit, "angle_limit")
        if lim > math.pi:
            raise ValueError(f"angle_limit must be at most pi rad, got {self.angle_limit}")
        stops = f" (the stops, +-angle_limit = {lim})"
        targets = range_pair(self.target_range, "target_range", -lim, lim, bound=stops)
        if max(abs(targets[0]), abs(targets[1])) >= lim:
            raise ValueError(f"target_range {self.target_range} must lie inside{stops}")
        start = range_pair(self.initial_angle_range, "initial_angle_range", -lim, lim, bound=stops)
        if max(abs(start[0]), abs(start[1])) >= lim:
            raise ValueError(
                f"initial_angle_range {self.initial_angle_range} must lie inside{stops}"
            )
        wind = range_pair(
            self.wind_range, "wind_range", 0.0, MAX_WIND_SPEED, bound=" (MAX_WIND_SPEED)"
        )
        for name in ("angle_noise", "rate_noise", "wind_process_noise"):
            non_negative(getattr(self, name), name)
        positive(self.anemometer_noise, "anemometer_noise")
        one_of(self.wind_estimate, "wind_estimate", WIND_ESTIMATES)
        if positive(self.wind_scale, "wind_scale") < wind[1]:
            raise ValueError(
                f"wind_scale ({self.wind_scale} m/s) is below the top of wind_range ({wind[1]})"
            )
        positive(self.rate_scale, "rate_scale")
        for name in ("tracking_weight", "effort_weight", "crash_cost"):
            non_negative(getattr(self, name), name)
        object.__setattr__(self, "target_range", targets)
        object.__setattr__(self, "initial_angle_range", start)
        object.__setattr__(self, "wind_range", wind)
        check_cost(self.cost())

    def cost(self) -> Cost:
        """Estimated bytes and work per step of one stand (``_validation.check_cost``): the
        Bayes filter's 201-point grid and its transition, ``substeps`` RK4 steps."""
        return Cost(
            8 * 201 * 205 + 512, 200 * self.substeps + 201 * 210, {"substeps": self.substeps}
        )


OBSERVATION_LAYOUT = {"theta": 0, "theta_dot": 1, "target": 2, "wind_speed": 3}
OBS_DIM = len(OBSERVATION_LAYOUT)


class PitchStandBatch:
    """B copies of ``pitch_stand_v0`` on arrays: its task (``envs.task.BatchedTask``, one agent),
    the one implementation of its reset and step, used by ``raw_env`` (B = 1) and
    ``vector_env`` (B copies).

    The dynamics of every stepped copy advance in one batched call of
    ``dynamics.pitch_stand.rk4_step``; each copy keeps its own generators and Bayes filter (the
    per-copy readings and filter updates are a loop over the stepped copies). Row i of the
    arrays is copy i: ``x`` (B, 2) the true [theta, theta_dot] (rad, rad/s), ``speeds`` the
    rotor speeds applied last (rad/s), ``target``, ``wind``, ``wind_est``, ``t`` (steps),
    ``obs``, ``reward``, ``crashed``; ``state()`` is ``x`` as float32.
    """

    possible_agents = ["agent_0"]
    observation_layout = OBSERVATION_LAYOUT
    obs_dim = OBS_DIM
    act_dim = 2
    state_dim = 2
    obs_bound = np.inf

    def __init__(self, cfg: PitchStandConfig, n: int):
        self.cfg = cfg
        self.num_envs = n
        self.filters = [self._new_filter() for _ in range(n)]
        self.rngs = [None] * n
        self.x = np.zeros((n, 2))
        self.speeds = np.zeros((n, 2))
        self.target = np.zeros(n)
        self.wind = np.zeros(n)
        self.wind_est = np.zeros(n)
        self.t = np.zeros(n, np.int64)
        self.obs = np.zeros((n, OBS_DIM), np.float32)
        self.reward = np.zeros(n)
        self.crashed = np.zeros(n, bool)
        self.active = np.zeros((n, 1), bool)
        self._all = np.arange(n)

    def _new_filter(self) -> WindSpeedFilter:
        c = self.cfg
        return WindSpeedFilter(
            grid=np.linspace(0.0, c.wind_scale, 201),
            sigma=c.anemometer_noise,
            process_noise=c.wind_process_noise,
        )

    def reset_copy(self, i: int, seed=None) -> None:
        """A new episode of copy i: fresh streams from ``seed`` (an int, or ``None`` to go on
        with the copy's own streams, as ``reset()`` of the single env), then the draws."""
        if seed is not None or self.rngs[i] is None:
            self.rngs[i] = spawn_streams(seed, ("task", "sensor"))
        c = self.cfg
        task = self.rngs[i]["task"]
        self.target[i] = float(task.uniform(*c.target_range))
        self.wind[i] = float(task.uniform(*c.wind_range))
        self.x[i] = (task.uniform(*c.initial_angle_range), 0.0)
        self.speeds[i] = c.nominal_speed
        self.t[i] = 0
        self.reward[i] = 0.0
        self.crashed[i] = False
        self.active[i] = True
        self.filters[i].reset()
        self._measure(i)

    def _measure(self, i: int) -> None:
        """One anemometer reading into copy i's filter, then the observation of copy i."""
        c = self.cfg
        sensor = self.rngs[i]["sensor"]
        reading = self.wind[i] + c.anemometer_noise * sensor.standard_normal()
        est = self.filters[i].update(reading)  # always run: the streams do not depend on the mode
        if c.wind_estimate == "bayes":
            self.wind_est[i] = est
        elif c.wind_estimate == "true":
            self.wind_est[i] = self.wind[i]
        else:
            self.wind_est[i] = 0.0
        noise = sensor.standard_normal(2) * (c.angle_noise, c.rate_noise)
        theta, rate = self.x[i] + noise
        o, lay = self.obs[i], OBSERVATION_LAYOUT
        o[lay["theta"]] = theta / math.pi
        o[lay["theta_dot"]] = rate / c.rate_scale
        o[lay["target"]] = self.target[i] / math.pi
        o[lay["wind_speed"]] = self.wind_est[i] / c.wind_scale

    def step(self, actions, live=None) -> tuple:
        """Step the copies of the (B,) bool mask ``live`` (None: all) under actions (B, 1, 2)
        float64 (finite: ``_common.check_copy_actions``); the others keep their arrays. Returns
        rewards (B, 1), terminated (a stop hit) and truncated (the horizon) (B, 1)."""
        c = self.cfg
        idx = self._all if live is None else np.flatnonzero(live)
        a = np.clip(actions[idx, 0], -1.0, 1.0)  # the documented clipping
        speeds = c.nominal_speed + c.speed_span * a
        self.speeds[idx] = speeds
        h = c.dt / c.substeps
        x = self.x[idx]
        wind = self.wind[idx]
        for _ in range(c.substeps):
            x = rk4_step(x, speeds, wind, h, c.params)
        self.x[idx] = x
        self.t[idx] += 1
        for i in idx:
            self._measure(int(i))
        theta = x[:, 0]
        crashed = np.abs(theta) >= c.angle_limit
        err = theta - self.target[idx]
        reward = -c.tracking_weight * err * err - c.effort_weight * 0.5 * (a * a).sum(axis=1)
        self.reward[idx] = np.where(crashed, reward - c.crash_cost, reward)
        self.crashed[idx] = crashed
        terminated = self.crashed.copy()
        truncated = (self.t >= c.horizon) & ~terminated
        self.active[idx, 0] = ~(terminated[idx] | truncated[idx])
        return self.reward[:, None].copy(), terminated[:, None], truncated[:, None]

    def observations(self) -> np.ndarray:
        return self.obs[:, None].copy()

    def infos(self) -> dict:
        """The infos of every copy as (B, 1) arrays (``rotor_speeds`` (B, 1, 2)), the module
        docstring's keys."""
        theta = self.x[:, 0].copy()
        infos = {
            "theta": theta,
            "theta_dot": self.x[:, 1].copy(),
            "target": self.target.copy(),
            "wind_speed": self.wind.copy(),
            "wind_estimate": self.wind_est.copy(),
            "rotor_speeds": self.speeds.copy(),
            "error": theta - self.target,
            "crashed": np.abs(theta) >= self.cfg.angle_limit,
        }
        return {k: v[:, None] for k, v in infos.items()}

    def state(self) -> np.ndarray:
        """(B, 2) float32: each copy's true [theta, theta_dot]."""
        return self.x.astype(np.float32)


class raw_env(TaskGymEnv):  # noqa: N801 - PettingZoo-style module convention of this package
    """The ``pitch_stand_v0`` Gymnasium env (``PitchStandBatch`` with one copy); see the module
    docstring."""

    metadata = {"name": ENV_ID, "render_modes": ["rgb_array", "human"], "render_fps": 50}
    config_class = PitchStandConfig
    task_class = PitchStandBatch

    # the single copy's values (for ``draw`` and the properties below)
    _state = property(lambda self: self.task.x)
    _target = property(lambda self: float(self.task.target[0]))
    _wind = property(lambda self: float(self.task.wind[0]))
    _wind_est = property(lambda self: float(self.task.wind_est[0]))
    _speeds = property(lambda self: self.task.speeds[0])
    _t = property(lambda self: int(self.task.t[0]))
    _filter = property(lambda self: self.task.filters[0])

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def state(self) -> np.ndarray:
        """The true [theta, theta_dot] (2,), rad and rad/s."""
        return self._state[0].copy()

    @property
    def target(self) -> float:
        return self._target

    @property
    def wind_speed(self) -> float:
        return self._wind

    @property
    def wind_filter(self) -> WindSpeedFilter:
        return self._filter

    # ------------------------------------------------------------------ rendering
    def draw(self, ax):
        """Draw the stand (bar, rotor discs, thrust arrows), the target and the wind."""
        c = self.cfg
        p = c.params
        theta = float(self._state[0, 0])
        l, d, R = p.arm_length, p.rotor_offset, p.rotor_radius
        b1 = np.array([math.cos(theta), math.sin(theta)])
        b3 = np.array([-math.sin(theta), math.cos(theta)])
        alpha, _, _ = rotor_inflows(theta, self._state[0, 1], self._wind, p)
        alpha = float(alpha)
        c3 = math.cos(alpha) * b3 - math.sin(alpha) * b1  # (3.24)
        disc = math.cos(alpha) * b1 + math.sin(alpha) * b3
        span = 1.6 * (l + R)
        for y in np.linspace(-0.8, 0.8, 5) * span:  # the relative air moves along +e_1
            ax.annotate(
                "",
                xy=(-0.55 * span, y),
                xytext=(-0.95 * span, y),
                arrowprops={"arrowstyle": "->", "color": "0.6"},
            )
        tb1 = np.array([math.cos(self._target), math.sin(self._target)])
        ax.plot(*np.stack([-l * tb1, l * tb1]).T, ls="--", color="g", lw=1)
        ax.plot(*np.stack([-l * b1, l * b1]).T, color="k", lw=3)
        ax.plot([0.0, 0.0], [-span, 0.0], color="0.4", lw=4)  # the post
        ax.plot(0.0, 0.0, "o", color="k")
        for k, sign in enumerate((1.0, -1.0)):
            hub = sign * l * b1 + d * b3
            ax.plot(*np.stack([hub - R * disc, hub + R * disc]).T, color=f"C{k}", lw=2)
            ax.plot(*np.stack([sign * l * b1, hub]).T, color="k", lw=1)
            thrust = 0.15 * self._speeds[k] / c.nominal_speed
            ax.annotate(
                "",
                xy=tuple(hub + thrust * c3),
                xytext=tuple(hub),
                arrowprops={"arrowstyle": "->", "color": f"C{k}"},
            )
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(
            f"t = {self._t * c.dt:.2f} s  theta = {theta:.2f}  target = {self._target:.2f} rad\n"
            f"wind {self._wind:.2f} m/s (estimate {self._wind_est:.2f})",
            fontsize=9,
        )


def env(**config) -> raw_env:
    """The Gymnasium env; ``config`` overrides the ``PitchStandConfig`` fields (and may hold
    ``render_mode``)."""
    return raw_env(**config)


class vector_env(BatchVectorEnv):  # noqa: N801 - the module convention, as raw_env
    """``pitch_stand_v0`` as a Gymnasium ``VectorEnv``: ``vector_env(num_envs, config=None,
    autoreset_mode=AutoresetMode.NEXT_STEP, **overrides)`` (module docstring, "Vector env")."""

    metadata = {"name": ENV_ID, "render_modes": []}
    config_class = PitchStandConfig
    task_class = PitchStandBatch
    observation_layout = OBSERVATION_LAYOUT
