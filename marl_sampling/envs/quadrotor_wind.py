"""``quadrotor_wind_v0``: one wind-aware 6-DOF quadrotor, four flight tasks (a ``gymnasium.Env``).

Section 3.1 of the dissertation: the 6-DOF model of 3.1.1, (3.1)–(3.16), in uniform wind, ship
air wake (2.12)–(2.21), rotor downwash (2.22)–(2.23) and frozen Dryden gusts (2.24)–(2.25), with
the three-axis pitot of (2.26). Also registered with Gymnasium as
``marl_sampling/QuadrotorWind-v0``.

| Agents      | one (single-agent ``gymnasium.Env``)                                            |
|-------------|---------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (4,), float32)``, by ``action_mode`` (below); each component is    |
|             | clipped to [-1, 1] (the only clipping); NaN, inf or a shape other than (4,)     |
|             | raise ``ValueError``                                                            |
| Observation | ``Box(-10, 10, (22,), float32)``, normalised; layout below and in               |
|             | ``env.observation_layout`` (``decode_observation`` undoes the scaling)          |
| Reward      | tracking error and effort per step, crash cost on failure (below)               |
| Termination | flip, ground strike, hangar or deck strike, collision, leaving the flight       |
|             | volume; ``ship_landing`` also ends on touchdown (a landing or a deck strike)    |
| Truncation  | after ``horizon`` steps (default 500 = 10 s)                                    |
| Render      | ``rgb_array`` (matplotlib, offscreen): side (x-z) and top (x-y) views of the    |
|             | vehicle's arms, the target, the ship or the other vehicle; ``human``: pyplot    |

Tasks (``task=``), every wind parameter drawn per episode from the env's generator, uniformly
in the documented range (the defaults below):

| task             | target, start (m)                        | mean wind, drawn per episode     |
|------------------|------------------------------------------|----------------------------------|
| ``hover``        | hold ``home`` (0, 0, 1); start there     | ``UniformWind``: speed U(0, 4)   |
|                  | +-0.2 per axis                           | m/s, heading U(0, 2 pi)          |
| ``waypoint``     | x, y U(-2, 2), z U(0.5, 2.5); start at   | as ``hover``                     |
|                  | ``home`` +-0.2                           |                                  |
| ``ship_landing`` | 3.1.3: pad (2, 0, 0) +-0.25 in x and y   | ``ShipAirwake`` (hangar step 1 m |
|                  | on the deck; start (4, 0, 2) +-0.2       | at x = 0, deck x > 0): U_inf     |
|                  |                                          | U(2, 4) m/s, vortex p U(1.5,     |
|                  |                                          | 2.5), s U(3, 5)                  |
| ``proximity``    | 3.1.4: hold ``home``, 1 m below another  | that vehicle's                   |
|                  | vehicle hovering level at (0, 0, 2);     | ``RotorDownwash.quadrotor``:     |
|                  | start 1 m to the side (random bearing)   | v_i U(2, 4) m/s, k U(0.5, 1.5),  |
|                  | +-0.2                                    | h = R = 0.127 m                  |

Gusts: ``DrydenGusts`` with per-axis intensity U(0, 0.5) m/s (the same for the three axes), time
scale 0.5 s, 50 modes over 1–10 rad/s (3.1.3), phases from the wind stream. The start yaw is
U(-0.3, 0.3) rad; the vehicle starts at rest, level.

Action modes (``action_mode=``), a = the action in [-1, 1]:

* ``rotor``: the four rotor forces F_k = F_min + (a_k + 1)/2 (F_max - F_min) (N; 0 and 9 N by
  default, hover at a_k = -0.101), held over the control step. Rotor order as
  ``dynamics.quadrotor``: 1 at +x, 2 at -x, 3 at +y, 4 at -y.
* ``attitude``: roll phi_d = a_0 ``max_tilt``, pitch theta_d = a_1 ``max_tilt`` (rad, 0.6),
  body yaw rate r_d = a_2 ``max_yaw_rate`` (rad/s, 2.0) and collective thrust
  T_c = 4 (F_min + (a_3 + 1)/2 (F_max - F_min)) (N; hover at a_3 = -0.101). An onboard
  autopilot turns them into rotor forces at every physics step: ``control.attitude``'s
  ``attitude_autopilot``, the inner loop of the layered controller (3.1.2, Fig. 3.3) with the
  *nominal* model, knowing nothing of the wind (PD roll and pitch, w_n = 15 rad/s, zeta = 0.8;
  a limited body yaw-rate law, k = ``gains.yaw_kd`` = 8 /s; the nominal thrust sum_k F_k = T_c
  before the rotor limits; that module's docstring has the laws). The wind acts only through
  the physics.

Observation, in order (``env.observation_layout`` gives the slices; all float32, clipped to
[-10, 10], which the flight volume keeps from happening):

| slice              | content                                                           |
|--------------------|-------------------------------------------------------------------|
| ``position_error`` | (x, y, z) - target, inertial, / 2 m                               |
| ``velocity``       | (xdot, ydot, zdot), inertial, / 5 m/s                             |
| ``attitude``       | sin phi, cos phi, sin theta, cos theta, sin psi, cos psi          |
| ``body_rates``     | (p, q, r), body, / 10 rad/s                                       |
| ``airspeed``       | pitot (u, v, w) = R^T (w(x) - xdot) (2.26) + N(0, sigma^2) per    |
|                    | axis, body frame, sigma = ``pitot_sigma`` = 0.1 m/s (Fig. 2.3),   |
|                    | / 10 m/s; w(x) the wind at the centre of mass                     |
| ``target``         | the target (the pad for ``ship_landing``), inertial, / 5 m        |
| ``time``           | elapsed fraction of the horizon                                   |

Reward per step, with e_p = |x - target| (m), e_v = |xdot| (m/s) after the step and u_k =
(F_k - F_hover) / (F_max - F_min) the normalised rotor effort of the last physics step:

    r = -(1.0 e_p + 0.1 e_v + 0.1 mean_k u_k^2)         (``*_weight`` fields)

e.g. 0.5 m from the target at 1 m/s with hover forces: r = -0.6. On a failure (every termination
but a landing) the step also costs ``crash_cost`` (4.0, the cost of a 4 m error) per step left in
the horizon: a crash is priced as if the vehicle sat 4 m off for the rest of the episode. A
landing ends the episode with nothing more (the steps left cost 0, as at the target).

Termination, checked at every physics step on the centre of mass: a flip (|phi| or |theta| >=
90 deg), a non-finite state, a ground strike (z < 0; not ``ship_landing``), the hangar
(``ship_landing``: x < 0 and z < the step height), a touchdown (``ship_landing``: z <= pad z +
``touchdown_height`` = 0.05 m at x >= 0): a *landing* if within ``landing_tolerance`` = 0.3 m
of the pad horizontally, descending slower than ``max_touchdown_speed`` = 1 m/s and tilted less
than ``max_touchdown_tilt`` = 0.35 rad, else a *deck strike*; a collision (``proximity``:
within 0.4 m of the other vehicle); after the step, leaving the flight volume (farther than
``max_distance`` = 10 m from the target).

Infos: ``event`` (``"none"``, ``"flip"``, ``"ground_strike"``, ``"hangar_strike"``,
``"landed"``, ``"deck_strike"``, ``"collision"``, ``"non_finite"``, ``"out_of_bounds"``),
``is_success`` (``ship_landing``: landed this step; other tasks: within ``success_radius`` =
0.25 m of the target and not terminated), ``crashed`` (a failure event: anything but ``"none"``
and ``"landed"``), ``position_error`` (m), ``time`` (s); ``reset`` adds
``wind_parameters`` (the episode's draw).

Timing: the control step ``dt`` = 0.02 s (50 Hz) is ``dt / physics_dt`` = 4
classical RK4 steps of the model at ``physics_dt`` = 0.005 s (the model's step elsewhere in the
package), all in one numba call with the wind evaluated in numba (``KernelWind`` fields).

Bounds: the tops of ``wind_speed_range``, ``gust_sigma_range``, ``airwake_speed_range`` and
``downwash_vi_range`` are at most ``_validation.MAX_WIND_SPEED`` = 100 m/s; ``horizon`` is
capped by the episode's pitot noise against ``MAX_BYTES`` (``QuadrotorWindConfig.cost``).

Randomness: ``reset(seed)`` seeds three streams (layout, wind, sensor); the pitot noise of the
whole episode is drawn at reset. Same seed, same episode. ``seed`` is None or an integer >= 0;
``options`` must be None or ``{}``.

Vector env: ``vector_env(num_envs=B, **config)``, also ``gymnasium.make_vec(
"marl_sampling/QuadrotorWind-v0", num_envs=B, vectorization_mode="vector_entry_point",
**config)``: a Gymnasium ``VectorEnv`` of B copies, all stepped in one numba call. The env and
the vector env share one implementation, ``QuadrotorWindBatch`` (the env is its B = 1): the
kernels ``step_copies`` / ``step_batch`` take the physics, the event, the reward and the
observation of every copy; Python per step does not grow with B.

| Observation | ``Box(-10, 10, (B, 22), float32)``, row i the observation of copy i           |
|-------------|-------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (B, 4), float32)``, row i as the env's action; every row is      |
|             | checked before any copy steps (a shape other than (B, 4), NaN or inf raise    |
|             | ``ValueError`` naming the copy; nothing is stepped)                            |
| Reward,     | (B,) float64, bool, bool, as the env's                                         |
| flags       |                                                                               |
| Infos       | the env's keys as arrays of B with ``_key`` masks (Gymnasium's layout);       |
|             | ``wind_parameters`` (a dict of arrays) for the copies reset in that call      |
| Autoreset   | ``autoreset_mode`` (``metadata["autoreset_mode"]``, an ``AutoresetMode``):    |
|             | ``NEXT_STEP`` (default): the call after the one that ended a copy's episode   |
|             | resets it (its action unused, reward 0, flags False, its reset info);         |
|             | ``SAME_STEP``: reset in the call that ended it (infos ``final_obs``,          |
|             | ``final_info``); ``DISABLED``: ``reset(options={"reset_mask": mask})``          |
| Seeds       | ``reset(seed=[s_0, ..., s_B-1])``: copy i is the env reset with ``seed=s_i``; |
|             | an int s: copy i gets s + i; ``None``: each copy goes on with its own streams |
|             | (fresh entropy the first time). An auto-reset is the env's ``reset()``        |
|             | without a seed: the copy goes on with its own layout, wind and sensor streams |
| Threads     | ``threaded=True``: the copies spread over numba's threads (``prange``,        |
|             | ``NUMBA_NUM_THREADS``); the same results at any thread count                  |
| Render      | none                                                                          |

So copy i with seed s_i replays, bit for bit, the episodes of the env from ``reset(seed=s_i)``
followed by ``reset()`` at each end, under the same actions.

Version history: v0, first release.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from marl_sampling._validation import (
    MAX_WIND_SPEED,
    Cost,
    as_array,
    check_cost,
    check_magnitudes,
    documented_fields,
    non_negative,
    one_of,
    open_interval,
    positive,
    positive_int,
    range_pair,
    substeps,
)
from marl_sampling._vecmath import sin_cos
from marl_sampling.control.attitude import attitude_autopilot, autopilot_workspace
from marl_sampling.control.feedback_linearization import FLGains
from marl_sampling.dynamics.quadrotor import (
    P_FMAX,
    P_FMIN,
    P_G,
    P_MASS,
    STATE_DIM,
    UPSET_FLIP,
    UPSET_NON_FINITE,
    QuadrotorParams,
    hover_state,
    rk4_into,
    rk4_time_only,
    rk4_workspace,
    rotation_matrix,
    upset,
    vehicle_owners,
)
from marl_sampling.envs._common import TaskGymEnv, layout_slices, spawn_streams
from marl_sampling.envs.vector import BatchVectorEnv
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import KIND_DRYDEN, KIND_UNIFORM, spec_of
from marl_sampling.wind.downwash import RotorDownwash
from marl_sampling.wind.kernel import new_memo, wind_batch_memo, wind_time_only
from marl_sampling.wind.turbulence import DrydenGusts, gust_table, no_gust_table
from marl_sampling.wind.uniform import UniformWind

ENV_ID = "quadrotor_wind_v0"
GYMNASIUM_ID = "marl_sampling/QuadrotorWind-v0"
TASKS = ("hover", "waypoint", "ship_landing", "proximity")
ACTION_MODES = ("rotor", "attitude")
OBS_CLIP = 10.0
_POS, _VEL, _RATE, _AIR, _TGT = 2.0, 5.0, 10.0, 10.0, 5.0  # m, m/s, rad/s, m/s, m
# (name, size, scale): the observation is value / scale (attitude and time are unscaled)
OBS_PARTS = (
    ("position_error", 3, _POS),
    ("velocity", 3, _VEL),
    ("attitude", 6, 1.0),
    ("body_rates", 3, _RATE),
    ("airspeed", 3, _AIR),
    ("target", 3, _TGT),
    ("time", 1, 1.0),
)
OBS_DIM = sum(size for _, size, _ in OBS_PARTS)

# the events of an env step (info "event"), codes E_* into this table
EVENTS = (
    "none",
    "flip",
    "ground_strike",
    "hangar_strike",
    "landed",
    "deck_strike",
    "collision",
    "non_finite",
    "out_of_bounds",
)
(E_NONE, E_FLIP, E_GROUND, E_HANGAR, E_LANDED, E_DECK, E_COLLISION, E_NONFINITE, E_OOB) = range(9)
# the physics kernel's two codes beyond the table: a touchdown (``step_copies`` decides landed or
# deck_strike) and a non-finite action (the envs check actions first)
_E_TOUCHDOWN = len(EVENTS)
_E_INVALID = -1

# the flat array of limits the kernel reads
(L_SHIP, L_STEP_H, L_TOUCH_Z, L_GROUND_Z, L_TILT, L_YAW_RATE, L_OX, L_OY, L_OZ, L_COLLIDE) = range(
    10
)
N_LIMITS = 10
_SAFETY_DISTANCE = 0.4  # m, proximity: centre to centre


@documented_fields
@dataclass(frozen=True)
class QuadrotorWindConfig:
    """Configuration of ``quadrotor_wind_v0`` (see the module docstring for the tables). Every
    field's own text is in the ``Fields`` section below."""

    task: str = "hover"
    """one of ``TASKS``: ``"hover"``, ``"waypoint"``, ``"ship_landing"``, ``"proximity"``."""
    action_mode: str = "rotor"
    """``"rotor"`` (four normalised rotor forces) or ``"attitude"`` (roll, pitch, yaw rate and
    thrust commands to ``control.attitude``'s autopilot)."""
    dt: float = 0.02
    """s, the env (control) step: a whole multiple of physics_dt."""
    physics_dt: float = 0.005
    """s, the RK4 step of the model."""
    horizon: int = 500
    """steps per episode (10 s at the default dt)."""
    quadrotor: QuadrotorParams = field(default_factory=QuadrotorParams)
    """the vehicle (``dynamics.quadrotor.QuadrotorParams``)."""
    gains: FLGains = field(default_factory=FLGains)
    """the attitude mode's inner loop (``FLGains``: attitude_kp, attitude_kd, yaw_kd are used)."""
    max_tilt: float = 0.6
    """rad (below pi/2), the full-scale roll and pitch command."""
    max_yaw_rate: float = 2.0
    """rad/s, the full-scale yaw-rate command."""
    pitot_sigma: float = 0.1
    """m/s, pitot noise std per axis (Fig. 2.3)."""
    wind_speed_range: tuple = (0.0, 4.0)
    """(low, high) m/s, uniform per episode: the mean wind of hover and waypoint."""
    gust_sigma_range: tuple = (0.0, 0.5)
    """(low, high) m/s, uniform per episode: the Dryden gust intensity, all tasks."""
    gust_time_scale: float = 0.5
    """s, the gusts' time scale."""
    airwake_speed_range: tuple = (2.0, 4.0)
    """(low, high) m/s, uniform per episode: the ship air wake's free stream."""
    vortex_p_range: tuple = (1.5, 2.5)
    """(low, high), uniform per episode: the wake vortex's p (Z-domain units of (2.12))."""
    vortex_s_range: tuple = (3.0, 5.0)
    """(low, high), uniform per episode: the wake vortex's s (Z-domain units of (2.12))."""
    downwash_vi_range: tuple = (2.0, 4.0)
    """(low, high) m/s, uniform per episode: the other vehicle's induced velocity (proximity)."""
    downwash_k_range: tuple = (0.5, 1.5)
    """(low, high), uniform per episode: the downwash's shaping k of (2.22)-(2.23)."""
    step_height: float = 1.0
    """m, the ship's hangar step."""
    home: tuple = (0.0, 0.0, 1.0)
    """m, the hover target and the start of hover and waypoint."""
    start_jitter: float = 0.2
    """m, uniform per axis about the start."""
    yaw_jitter: float = 0.3
    """rad, uniform about the starting yaw."""
    waypoint_half_width: float = 2.0
    """m: waypoint targets are uniform in [-w, w]^2 ..."""
    waypoint_altitude_range: tuple = (0.5, 2.5)
    """(low, high) m: ... at an altitude uniform in this range."""
    ship_start: tuple = (4.0, 0.0, 2.0)
    """m, ship_landing's start (the text's)."""
    ship_pad: tuple = (2.0, 0.0, 0.0)
    """m, ship_landing's pad on the deck."""
    pad_jitter: float = 0.25
    """m, uniform per axis about the pad."""
    proximity_separation: float = 1.0
    """m, proximity: the other vehicle hovers this far above the target."""
    proximity_offset: float = 1.0
    """m, proximity: the lateral distance of the start from the target."""
    touchdown_height: float = 0.05
    """m: ship_landing touches down with the centre of mass this close to the deck."""
    landing_tolerance: float = 0.3
    """m, the largest touchdown distance from the pad that lands."""
    max_touchdown_speed: float = 1.0
    """m/s, the fastest touchdown that lands."""
    max_touchdown_tilt: float = 0.35
    """rad (below pi/2), the largest tilt at touchdown that lands."""
    max_distance: float = 10.0
    """m: farther from the target ends the episode (a failure)."""
    success_radius: float = 0.25
    """m, the info's ``success`` radius about the target."""
    position_weight: float = 1.0
    """reward per m of position error (subtracted)."""
    velocity_weight: float = 0.1
    """reward per m/s of velocity (subtracted)."""
    effort_weight: float = 0.1
    """reward weight of the control effort (subtracted)."""
    crash_cost: float = 4.0
    """reward per step left on a crash (subtracted)."""

    def __post_init__(self):
        set_ = object.__setattr__
        check_magnitudes(self, scales=("dt", "physics_dt"))
        one_of(self.task, "task", TASKS)
        one_of(self.action_mode, "action_mode", ACTION_MODES)
        positive(self.dt, "dt")
        positive(self.physics_dt, "physics_dt")
        n_sub = substeps(self.dt, self.physics_dt, "dt / physics_dt")
        if abs(n_sub * self.physics_dt - self.dt) > 1e-9 * self.dt:
            raise ValueError(
                f"dt ({self.dt} s) must be a whole multiple of physics_dt ({self.physics_dt} s)"
            )
        positive_int(self.horizon, "horizon")
        if not isinstance(self.quadrotor, QuadrotorParams):
            raise ValueError(f"quadrotor must be a QuadrotorParams, got {self.quadrotor!r}")
        if not isinstance(self.gains, FLGains):
            raise ValueError(f"gains must be an FLGains, got {self.gains!r}")
        open_interval(self.max_tilt, "max_tilt", 0.0, 0.5 * math.pi, "(0, pi/2) rad")
        positive(self.max_yaw_rate, "max_yaw_rate")
        non_negative(self.pitot_sigma, "pitot_sigma")
        for name in ("wind_speed_range", "gust_sigma_range", "airwake_speed_range",
                     "downwash_vi_range"):  # fmt: skip
            # m/s: the physical bound of every wind speed (``_validation.MAX_WIND_SPEED``)
            set_(self, name, range_pair(getattr(self, name), name, 0.0, upper=MAX_WIND_SPEED))
        positive(self.gust_time_scale, "gust_time_scale")
        set_(
            self,
            "vortex_p_range",
            range_pair(self.vortex_p_range, "vortex_p_range", -1.0, strict=True),
        )
        set_(
            self,
            "vortex_s_range",
            range_pair(self.vortex_s_range, "vortex_s_range", 0.0, strict=True),
        )
        set_(self, "downwash_k_range", range_pair(self.downwash_k_range, "downwash_k_range", 0.0))
        positive(self.step_height, "step_height")
        for name in ("home", "ship_start", "ship_pad"):
            set_(self, name, tuple(map(float, as_array(getattr(self, name), name, (3,)))))
        for name in ("start_jitter", "yaw_jitter", "pad_jitter"):
            non_negative(getattr(self, name), name)
        positive(self.waypoint_half_width, "waypoint_half_width")
        alt = range_pair(self.waypoint_altitude_range, "waypoint_altitude_range", 0.0, strict=True)
        set_(self, "waypoint_altitude_range", alt)
        if self.home[2] - self.start_jitter <= 0.0 and self.task != "ship_landing":
            raise ValueError(
                f"home ({self.home}) must be more than start_jitter ({self.start_jitter} m) "
                "above the ground (z = 0)"
            )
        if self.task == "ship_landing":
            if self.ship_pad[0] - self.pad_jitter < 0.0:
                raise ValueError(
                    f"ship_pad ({self.ship_pad}) must lie on the deck (x >= pad_jitter = "
                    f"{self.pad_jitter} m: the hangar is x < 0)"
                )
            if self.ship_start[2] - self.start_jitter <= self.ship_pad[2] + self.touchdown_height:
                raise ValueError(
                    f"ship_start ({self.ship_start}) must start above the touchdown height"
                )
            if self.ship_start[0] - self.start_jitter < 0.0 and (
                self.ship_start[2] - self.start_jitter < self.step_height
            ):
                raise ValueError(f"ship_start ({self.ship_start}) lies in the hangar")
        positive(self.proximity_separation, "proximity_separation")
        if self.task == "proximity" and self.proximity_separation <= _SAFETY_DISTANCE:
            raise ValueError(
                f"proximity_separation ({self.proximity_separation} m) must exceed the safety "
                f"distance {_SAFETY_DISTANCE} m"
            )
        non_negative(self.proximity_offset, "proximity_offset")
        for name in ("touchdown_height", "landing_tolerance", "max_touchdown_speed"):
            positive(getattr(self, name), name)
        open_interval(self.max_touchdown_tilt, "max_touchdown_tilt", 0.0, 0.5 * math.pi,
                      "(0, pi/2) rad")  # fmt: skip
        positive(self.max_distance, "max_distance")
        if self.max_distance >= OBS_CLIP * OBS_PARTS[0][2]:
            raise ValueError(
                f"max_distance ({self.max_distance} m) must be below {OBS_CLIP * OBS_PARTS[0][2]}"
                " m (the observation's clip)"
            )
        positive(self.success_radius, "success_radius")
        for name in ("position_weight", "velocity_weight", "effort_weight", "crash_cost"):
            non_negative(getattr(self, name), name)
        check_cost(self.cost())

    def cost(self) -> Cost:
        """Estimated bytes and work per step of one copy (``_validation.check_cost``): the
        episode's pitot noise, drawn at reset (horizon x 3), and ``substeps`` RK4 steps of the
        6-DOF model with its wind."""
        size = 8 * 3 * (self.horizon + 1) + 4096
        return Cost(
            size, 3000 * self.substeps, {"horizon": self.horizon, "substeps": self.substeps}
        )

    @property
    def substeps(self) -> int:
        """RK4 steps per env step, dt / physics_dt."""
        return round(self.dt / self.physics_dt)

    @property
    def episode_seconds(self) -> float:
        return self.horizon * self.dt


def observation_layout() -> dict:
    """Slices of the flat observation (see the module docstring)."""
    return layout_slices(OBS_PARTS)


_LAYOUT = observation_layout()
# the starts of the layout's slices, which ``observe`` (numba, compiled with them as constants)
# writes at: the layout is the one source of the offsets
_O_POS, _O_VEL, _O_ATT, _O_RATE, _O_AIR, _O_TGT, _O_TIME = (
    _LAYOUT[name].start for name, _, _ in OBS_PARTS
)


def decode_observation(obs, cfg: QuadrotorWindConfig | None = None) -> dict:
    """The physical quantities of an observation (22,): position, velocity (m, m/s, inertial),
    attitude (phi, theta, psi, rad), body_rates (rad/s), airspeed (m/s, body, noisy pitot),
    target (m), time (s, needs ``cfg``; else the horizon fraction), all float64."""
    o = np.asarray(obs, dtype=np.float64)
    if o.shape != (OBS_DIM,):
        raise ValueError(f"obs must have shape ({OBS_DIM},), got {o.shape}")
    scale = {name: s for name, _, s in OBS_PARTS}

    def part(name):
        return o[_LAYOUT[name]] * scale[name]

    sc = part("attitude")
    target = part("target")
    frac = float(o[_LAYOUT["time"]][0])
    return {
        "position": target + part("position_error"),
        "velocity": part("velocity"),
        "attitude": np.arctan2(sc[0::2], sc[1::2]),
        "body_rates": part("body_rates"),
        "airspeed": part("airspeed"),
        "target": target,
        "time": frac * cfg.episode_seconds if cfg is not None else frac,
    }


def state_from_observation(obs) -> np.ndarray:
    """The (12,) model state (``dynamics.quadrotor`` order) an observation describes."""
    d = decode_observation(obs)
    return np.concatenate([d["position"], d["velocity"], d["attitude"], d["body_rates"]])


# ----------------------------------------------------------------------------- kernels


@njit(cache=True, inline="always")
def _event(s, limits):
    """The event (E_*, or _E_TOUCHDOWN) the state s (12,) triggers, on the centre of mass."""
    u = upset(s)
    if u == UPSET_NON_FINITE:
        return E_NONFINITE
    if u == UPSET_FLIP:
        return E_FLIP
    if limits[L_COLLIDE] > 0.0:
        dx = s[0] - limits[L_OX]
        dy = s[1] - limits[L_OY]
        dz = s[2] - limits[L_OZ]
        if dx * dx + dy * dy + dz * dz < limits[L_COLLIDE] * limits[L_COLLIDE]:
            return E_COLLISION
    if limits[L_SHIP] > 0.0:
        if s[0] < 0.0 and s[2] < limits[L_STEP_H]:
            return E_HANGAR
        if s[2] <= limits[L_TOUCH_Z]:
            return _E_TOUCHDOWN
    elif s[2] < limits[L_GROUND_Z]:
        return E_GROUND
    return E_NONE


@njit(cache=True)
def step_workspace():
    """The scratch of one copy's step (``advance``, ``observe``): the clipped action (4,), the
    owners (1,), the next state (1, 12), ``rk4_workspace(1)``, ``autopilot_workspace()``, the
    centre of mass (1, 3), R (3, 3) and the observation's values (OBS_DIM,). A batch allocates
    it once per call (per copy when threaded), not per copy and step."""
    return (
        np.empty(4),
        vehicle_owners(1),
        np.empty((1, STATE_DIM)),
        rk4_workspace(1),
        autopilot_workspace(),
        np.empty((1, 3)),
        np.empty((3, 3)),
        np.empty(OBS_DIM),
    )


@njit(cache=True, inline="always")
def advance(state, action, attitude, wind, t0, h, n_sub, params, gains, limits, f_prev, forces,
            wind_cm, work, spatial):  # fmt: skip
    """Advance one vehicle by up to ``n_sub`` RK4 steps of ``h`` s under a normalised action.

    state (1, 12) in place; action (4,) in [-1, 1] (clipped here); attitude (bool) the action
    mode; wind the tuple (codes, offsets, wparams, memo, gusts): the wind's ``KernelSpec``, its
    gust memo (kept from step to step, ``rk4_into``) and the gust table (``rk4_into``); t0 (s);
    params, gains the ``as_array()`` of ``QuadrotorParams`` and ``FLGains``; limits (N_LIMITS,)
    the termination geometry; f_prev (4,) the inner loop's last forces (attitude mode, in
    place). Fills forces
    (1, 4) with the rotor forces of the last physics step (N) and wind_cm (1, 3) with the wind at
    the centre of mass at the end (m/s). Stops at the first event and returns it (``_event``); a
    non-finite action returns _E_INVALID and changes nothing; a non-finite step keeps the last
    state. The attitude mode flies ``control.attitude.attitude_autopilot`` at every step.
    work : ``step_workspace()``. spatial: whether the wind may hold kinds that depend on the point
    (``wind.kernel.wind_into``; False, with attitude False, leaves out everything that
    allocates, for ``step_batch_time_only``).
    """
    for k in range(4):
        if not math.isfinite(action[k]):
            return _E_INVALID
    a, owners, new, ws, pilot = work[0], work[1], work[2], work[3], work[4]
    codes, offsets, wparams, memo, gusts = wind
    for k in range(4):
        a[k] = min(max(action[k], -1.0), 1.0)
    fmin, fmax = params[P_FMIN], params[P_FMAX]
    phi_d = a[0] * limits[L_TILT]
    theta_d = a[1] * limits[L_TILT]
    yaw_rate = a[2] * limits[L_YAW_RATE]
    thrust = 4.0 * (fmin + 0.5 * (a[3] + 1.0) * (fmax - fmin))
    if not attitude:
        for k in range(4):
            forces[0, k] = fmin + 0.5 * (a[k] + 1.0) * (fmax - fmin)
    t = t0
    event = E_NONE
    for _ in range(n_sub):
        if attitude:
            attitude_autopilot(state[0], phi_d, theta_d, yaw_rate, thrust, params, gains, pilot,
                               f_prev, forces[0])  # fmt: skip
        if spatial:
            rk4_into(state, forces, codes, offsets, wparams, owners, t, h, params, ws, memo, gusts,
                     new)  # fmt: skip
        else:
            rk4_time_only(state, forces, codes, offsets, wparams, owners, t, h, params, ws,
                          memo, gusts, new)  # fmt: skip
        t += h
        event = _event(new[0], limits)
        if event == E_NONFINITE:
            break
        for j in range(12):
            state[0, j] = new[0, j]
        if event != E_NONE:
            break
    cm = work[5]
    for j in range(3):
        cm[0, j] = state[0, j]
    if spatial:
        wind_batch_memo(codes, offsets, wparams, cm, owners[:1], t, wind_cm, memo, gusts)
    else:
        wind_time_only(codes, offsets, wparams, cm, owners, t, wind_cm, memo, gusts)
    return event


@njit(cache=True, inline="always")
def reward_terms(state, target, forces, params, out):
    """Fill out (3,) with e_p = |x - target| (m), e_v = |xdot| (m/s) and the effort
    mean_k ((F_k - F_hover) / (F_max - F_min))^2 of forces (4,) N; state (12,)."""
    ex = state[0] - target[0]
    ey = state[1] - target[1]
    ez = state[2] - target[2]
    out[0] = math.sqrt(ex * ex + ey * ey + ez * ez)
    out[1] = math.sqrt(state[3] * state[3] + state[4] * state[4] + state[5] * state[5])
    hover = params[P_MASS] * params[P_G] / 4.0
    span = params[P_FMAX] - params[P_FMIN]
    e = 0.0
    for k in range(4):
        u = (forces[k] - hover) / span
        e += u * u
    out[2] = 0.25 * e


@njit(cache=True, inline="always")
def observe(state, target, wind_cm, noise, time_frac, out, work=None):
    """Fill the float32 observation out (22,) (layout of ``observation_layout``).

    wind_cm (3,) the wind at the centre of mass (m/s); noise (3,) the pitot noise (m/s); work
    ``step_workspace()`` (default: a new one).
    """
    if work is None:
        work = step_workspace()
    s = state
    R = work[6]
    rotation_matrix(s[6], s[7], s[8], R)
    dx = wind_cm[0] - s[3]
    dy = wind_cm[1] - s[4]
    dz = wind_cm[2] - s[5]
    vals = work[7]
    for a in range(3):
        vals[_O_POS + a] = (s[a] - target[a]) / _POS
        vals[_O_VEL + a] = s[3 + a] / _VEL
        vals[_O_ATT + 2 * a], vals[_O_ATT + 2 * a + 1] = sin_cos(s[6 + a])
        vals[_O_RATE + a] = s[9 + a] / _RATE
        u = R[0, a] * dx + R[1, a] * dy + R[2, a] * dz  # (2.26): R^T (w - v)
        vals[_O_AIR + a] = (u + noise[a]) / _AIR
        vals[_O_TGT + a] = target[a] / _TGT
    vals[_O_TIME] = time_frac
    for j in range(OBS_DIM):
        v = vals[j]
        out[j] = -OBS_CLIP if v < -OBS_CLIP else (OBS_CLIP if v > OBS_CLIP else v)


# the flat array of scalar settings ``step_batch`` reads
(C_DT, C_H, C_CRASH, C_WP, C_WV, C_WE, C_MAXD, C_LAND_TOL, C_TD_SPEED, C_TD_TILT) = range(10)
N_CONF = 10


def settings(cfg: QuadrotorWindConfig) -> np.ndarray:
    """The flat array (N_CONF,) of scalar settings the kernels read (indices C_*)."""
    conf = np.zeros(N_CONF)
    conf[[C_DT, C_H, C_CRASH, C_WP, C_WV, C_WE, C_MAXD]] = (
        cfg.dt,
        cfg.dt / cfg.substeps,
        cfg.crash_cost,
        cfg.position_weight,
        cfg.velocity_weight,
        cfg.effort_weight,
        cfg.max_distance,
    )
    conf[[C_LAND_TOL, C_TD_SPEED, C_TD_TILT]] = (
        cfg.landing_tolerance,
        cfg.max_touchdown_speed,
        cfg.max_touchdown_tilt,
    )
    return conf


@njit(cache=True, inline="always")
def reward_of(terms, conf, failed, steps_left, parts=None):
    """The reward of one step (the module docstring's): terms (3,) from ``reward_terms``, conf
    from ``settings``, failed (the step ended the episode by a failure), steps_left (horizon -
    steps taken). ``parts`` (4,), if given, receives its position, velocity, effort and crash
    parts, whose sum it is."""
    position = -(conf[C_WP] * terms[0])
    velocity = -(conf[C_WV] * terms[1])
    effort = -(conf[C_WE] * terms[2])
    crash = -(conf[C_CRASH] * steps_left) if failed else 0.0
    if parts is not None:
        parts[0], parts[1], parts[2], parts[3] = position, velocity, effort, crash
    r = position + velocity + effort
    return r + crash if failed else r


@njit(cache=True, inline="always")
def _landed(s, target, conf):
    """Whether a touchdown at state s (12,) is a landing (see the module docstring)."""
    horizontal = math.hypot(s[0] - target[0], s[1] - target[1])
    tilt = math.acos(min(1.0, math.cos(s[6]) * math.cos(s[7])))
    return horizontal <= conf[C_LAND_TOL] and s[5] >= -conf[C_TD_SPEED] and tilt <= conf[C_TD_TILT]


#: the arrays of a batch that the step kernels read and write, copy i in row i (the caller passes
#: them as a plain tuple in this order, ``QuadrotorWindBatch.copies``; the kernels name them)
Copies = namedtuple(
    "Copies",
    "state codes offsets ncodes wparams memo k limits f_prev forces wind_cm target noise obs "
    "terms event reward",
)
#: the settings the step kernels read: RK4 steps per env step, horizon, the ``as_array()`` of
#: ``QuadrotorParams`` and ``FLGains``, ``settings(cfg)`` and the copies' gust table
Setup = namedtuple("Setup", "n_sub horizon params gains conf gusts")


@njit(cache=True, inline="always")
def step_copies(first, stride, live, action, attitude, b, s, work, spatial):
    """One env step of each copy i = first, first + stride, ... with live[i]: ``advance``, the
    observation (``observe``), the reward terms (``reward_terms``), then the event (E_*) and
    the reward.

    b the batch's ``Copies``, rows i of: state (B, 12), codes (B, C) / offsets (B, C + 1) /
    wparams (B, P) the copy's ``KernelSpec`` padded (its first ncodes[i] codes), memo (B, C, 4)
    their gust memos (``rk4_into``), k (B,) steps taken (in place), limits (B, N_LIMITS),
    f_prev, forces (B, 4), wind_cm (B, 3), target (B, 3), noise (B, horizon + 1, 3) the
    episode's pitot noise, obs (B, OBS_DIM) float32, terms (B, 3) (``reward_terms``); event (B,)
    and reward (B,) out. action (B, 4); attitude the action mode; s the ``Setup``; work
    ``step_workspace()``; spatial as in ``advance``. (One function, not a loop around a per-copy
    one: numba's inliner copies a callee's IR at each level it is inlined through.)
    """
    for i in range(first, b.state.shape[0], stride):
        if not live[i]:
            continue
        ki = b.k[i]
        kk = ki + 1
        nc = b.ncodes[i]
        state = b.state[i : i + 1]
        wind = (b.codes[i, :nc], b.offsets[i, : nc + 1], b.wparams[i], b.memo[i, :nc], s.gusts)
        ev = advance(state, action[i], attitude, wind, ki * s.conf[C_DT], s.conf[C_H], s.n_sub,
                     s.params, s.gains, b.limits[i], b.f_prev[i], b.forces[i : i + 1],
                     b.wind_cm[i : i + 1], work, spatial)  # fmt: skip
        if ev == _E_INVALID:
            b.event[i] = _E_INVALID
            continue
        observe(state[0], b.target[i], b.wind_cm[i], b.noise[i, kk], kk / s.horizon, b.obs[i],
                work)  # fmt: skip
        reward_terms(state[0], b.target[i], b.forces[i], s.params, b.terms[i])
        b.k[i] = kk
        failed = ev != E_NONE
        if ev == _E_TOUCHDOWN:
            failed = not _landed(b.state[i], b.target[i], s.conf)
            ev = E_DECK if failed else E_LANDED
        elif ev == E_NONE and b.terms[i, 0] > s.conf[C_MAXD]:
            ev = E_OOB
            failed = True
        b.event[i] = ev
        b.reward[i] = reward_of(b.terms[i], s.conf, failed, s.horizon - kk)


@njit(cache=True)
def step_lane(first, stride, live, action, attitude, copies, setup):
    """``step_copies`` for the copies i = first, first + stride, ... with live[i], with a
    ``step_workspace()`` of its own: ``step_batch`` is its one lane (0, 1), each of
    ``step_batch_threaded``'s lanes one call. A call, not inlined: inside a ``prange`` body
    numba's parallel lowering drops the writes into arrays reached through a named tuple's
    fields (numba issues #5872, #7135), so the threaded kernel's body must not see ``Copies``."""
    step_copies(first, stride, live, action, attitude, Copies(*copies), Setup(*setup),
                step_workspace(), True)  # fmt: skip


@njit(cache=True)
def step_batch(live, action, attitude, copies, setup):
    """``step_copies`` for every copy i with live[i] (B,) (the others are left as they are):
    action (B, 4), attitude the action mode, copies and setup the tuples of ``Copies`` and
    ``Setup`` (``step_lane``)."""
    step_lane(0, 1, live, action, attitude, copies, setup)


@njit(cache=True, error_model="numpy", _nrt=False)
def step_batch_time_only(live, action, copies, setup, work):
    """``step_batch`` for rotor actions and winds of kinds that do not depend on the point
    (uniform, Dryden gusts), with the caller's ``step_workspace()`` work: the same arithmetic,
    compiled without numba's reference counting (``_nrt=False``).

    Why: numba counts the references of the arrays that a function and the functions inlined
    into it hold (an atomic operation at each end) and llvmlite's pass prunes the counts only
    in small functions that call nothing. This
    kernel allocates nothing and returns no array, which is all that compiling it without the
    counts asks: every array it touches is owned by the caller for the whole call. The RK4
    step is ``dynamics.quadrotor.rk4_time_only`` (the stages and the wind inlined into it),
    called once per RK4 step, and ``wind_time_only`` gives the wind at the centre of mass."""
    step_copies(0, 1, live, action, False, Copies(*copies), Setup(*setup), work, False)


_LANES = 64  # the threaded batch's work items (a constant: numba caches no thread-count query)


@njit(cache=True, parallel=True)
def step_batch_threaded(live, action, attitude, copies, setup):
    """``step_batch`` with the copies spread over numba's threads (``NUMBA_NUM_THREADS``); each
    copy writes only its own rows, so the result does not depend on the thread count."""
    lanes = min(_LANES, copies[0].shape[0])
    for lane in prange(lanes):  # lane j steps copies j, j + lanes, ... (``step_lane``)
        step_lane(lane, lanes, live, action, attitude, copies, setup)


def reward(cfg: QuadrotorWindConfig, state, target, forces, failed: bool, steps_left: int):
    """The documented reward of one step and its parts: ``(r, {name: value})`` (``reward_of``,
    which the env's kernel computes).

    state (12,) after the step; target (3,) m; forces (4,) N of the last physics step; failed:
    the step ended the episode by a failure; steps_left: horizon - steps taken.
    """
    s = as_array(state, "state", (12,))
    terms = np.empty(3)
    reward_terms(
        s,
        as_array(target, "target", (3,)),
        as_array(forces, "forces", (4,)),
        cfg.quadrotor.as_array(),
        terms,
    )
    parts = np.empty(4)
    r = reward_of(terms, settings(cfg), bool(failed), float(steps_left), parts)
    return float(r), dict(zip(("position", "velocity", "effort", "crash"), parts.tolist()))


# ----------------------------------------------------------------------------- B copies


class QuadrotorWindBatch:
    """B copies of ``quadrotor_wind_v0`` on arrays: its task (``envs.task.BatchedTask``, one
    agent), the one implementation of its reset and step, used by ``raw_env`` (B = 1) and
    ``vector_env`` (B copies).

    Copy i has its own generators (``reset_copy(i, seed)``, as the single env's ``reset``) and
    its own wind; ``step(actions, live)`` steps every live copy in one numba call
    (``step_batch``). The arrays (``x`` the (B, 12) vehicle states, ``obs``, ``reward``,
    ``event``, ...) hold the copies' current values, row i for copy i; ``state()`` is ``x`` as
    float32.
    """

    possible_agents = ["agent_0"]
    observation_layout = _LAYOUT
    obs_dim = OBS_DIM
    act_dim = 4
    state_dim = 12
    obs_bound = OBS_CLIP

    def __init__(self, cfg: QuadrotorWindConfig, n: int, threaded: bool = False):
        c = self.cfg = cfg
        self.num_envs = n
        self.active = np.zeros((n, 1), bool)
        self._all = np.ones(n, bool)
        self._kernel = step_batch_threaded if threaded else step_batch
        self._threaded = threaded
        self._work = step_workspace()  # observe() at reset
        self.params = c.quadrotor.as_array()
        self.gains = c.gains.as_array()
        self.attitude = c.action_mode == "attitude"
        self.n_sub = c.substeps
        self.conf = settings(c)
        self.limits = np.zeros((n, N_LIMITS))
        self.limits[:, L_SHIP] = 1.0 if c.task == "ship_landing" else 0.0
        self.limits[:, L_STEP_H] = c.step_height
        self.limits[:, L_TILT] = c.max_tilt
        self.limits[:, L_YAW_RATE] = c.max_yaw_rate
        self.limits[:, L_GROUND_Z] = 0.0
        self.x = np.zeros((n, 12))
        self.f_prev = np.zeros((n, 4))
        self.forces = np.zeros((n, 4))
        self.wind_cm = np.zeros((n, 3))
        self.target = np.zeros((n, 3))
        self.noise = np.zeros((n, c.horizon + 1, 3))
        self.k = np.zeros(n, np.int64)
        self.event = np.zeros(n, np.int64)
        self.terms = np.zeros((n, 3))
        self.obs = np.zeros((n, OBS_DIM), np.float32)
        self.reward = np.zeros(n)
        self.codes = np.zeros((n, 0), np.int64)
        self.offsets = np.zeros((n, 1), np.int64)
        self.ncodes = np.zeros(n, np.int64)
        self.spatial = np.zeros(n, bool)  # copy i has point-dependent wind
        self.wparams = np.zeros((n, 0))
        self.memo = np.zeros((n, 0, 4))  # the gust memo of each copy's wind (rk4_into)
        self.gusts = no_gust_table()  # the gust table of the copies' frequencies (_store_wind)
        self.rngs = [None] * n
        self.wind_field = [None] * n
        self.wind_parameters = [{}] * n
        self.wind_values = np.zeros((n, 0))  # the wind_parameters of every copy, as arrays
        self.wind_keys = ()
        self.other = [None] * n

    # ------------------------------------------------------------------ reset
    def _draw_layout(self, rng):
        """Start (3,), yaw, target (3,) and the other vehicle's position (proximity)."""
        c = self.cfg
        home = np.asarray(c.home)
        jitter = rng.uniform(-c.start_jitter, c.start_jitter, 3)
        yaw = float(rng.uniform(-c.yaw_jitter, c.yaw_jitter))
        other = None
        if c.task == "hover":
            target, start = home, home + jitter
        elif c.task == "waypoint":
            w = c.waypoint_half_width
            xy = rng.uniform(-w, w, 2)
            z = rng.uniform(*c.waypoint_altitude_range)
            target, start = home + np.array([xy[0], xy[1], z - home[2]]), home + jitter
        elif c.task == "ship_landing":
            pad = rng.uniform(-c.pad_jitter, c.pad_jitter, 2)
            target = np.asarray(c.ship_pad) + np.array([pad[0], pad[1], 0.0])
            start = np.asarray(c.ship_start) + jitter
        else:  # proximity
            a = rng.uniform(0.0, 2.0 * math.pi)
            target = home
            start = home + c.proximity_offset * np.array([math.cos(a), math.sin(a), 0.0]) + jitter
            other = home + np.array([0.0, 0.0, c.proximity_separation])
        return start, yaw, np.array(target, dtype=np.float64), other

    def _draw_wind(self, rng, other):
        """The episode's wind field (a sum of ``KernelWind``) and its parameters."""
        c = self.cfg
        u = rng.uniform
        if c.task in ("hover", "waypoint"):
            params = {"speed": u(*c.wind_speed_range), "heading": u(0.0, 2.0 * math.pi)}
            mean = UniformWind(params["speed"], params["heading"])
        elif c.task == "ship_landing":
            params = {
                "speed": u(*c.airwake_speed_range),
                "vortex_p": u(*c.vortex_p_range),
                "vortex_s": u(*c.vortex_s_range),
            }
            mean = ShipAirwake(
                speed=params["speed"],
                step_height=c.step_height,
                vortex_p=params["vortex_p"],
                vortex_s=params["vortex_s"],
            )
        else:
            q = c.quadrotor
            params = {"induced_velocity": u(*c.downwash_vi_range), "k": u(*c.downwash_k_range)}
            mean = RotorDownwash.quadrotor(
                other,
                arm_length=q.arm_length,
                rotor_offset=q.rotor_offset,
                induced_velocity=params["induced_velocity"],
                rotor_radius=q.rotor_radius,
                k=params["k"],
            )
        params["gust_sigma"] = u(*c.gust_sigma_range)
        gusts = DrydenGusts.from_rng(rng, sigma=params["gust_sigma"], time_scale=c.gust_time_scale)
        params = {k: float(v) for k, v in params.items()}
        return mean + gusts, params

    def _store_wind(self, i: int, spec) -> None:
        """Row i of the padded wind arrays (grown when a spec does not fit)."""
        nc, npar = spec.codes.size, spec.params.size
        if nc > self.codes.shape[1]:
            self.memo = np.pad(self.memo, ((0, 0), (0, nc - self.codes.shape[1]), (0, 0)))
            self.codes = np.pad(self.codes, ((0, 0), (0, nc - self.codes.shape[1])))
            self.offsets = np.pad(self.offsets, ((0, 0), (0, nc + 1 - self.offsets.shape[1])))
        if npar > self.wparams.shape[1]:
            self.wparams = np.pad(self.wparams, ((0, 0), (0, npar - self.wparams.shape[1])))
        self.codes[i, :nc] = spec.codes
        self.offsets[i, : nc + 1] = spec.offsets
        self.wparams[i, :npar] = spec.params
        self.ncodes[i] = nc
        self.spatial[i] = any(k not in (KIND_UNIFORM, KIND_DRYDEN) for k in spec.codes.tolist())
        self.memo[i, :, 0] = np.nan  # a new field: forget the last one's gusts
        if self.gusts.shape[0] < 2:  # the first gusts: their frequencies' table (gust_table)
            for c in range(nc):
                if spec.codes[c] == KIND_DRYDEN:
                    block = spec.params[spec.offsets[c] : spec.offsets[c + 1]]
                    self.gusts = gust_table(
                        block, self.cfg.dt, self.conf[C_H], self.n_sub, self.cfg.horizon
                    )
                    break

    def reset_copy(self, i: int, seed=None) -> None:
        """A new episode of copy i: fresh streams from ``seed`` (an int, or ``None`` to go on
        with the copy's own streams, as ``reset()`` of the single env), then the draws."""
        if seed is not None or self.rngs[i] is None:
            self.rngs[i] = spawn_streams(seed, ("layout", "wind", "sensor"))
        c = self.cfg
        rngs = self.rngs[i]
        start, yaw, target, other = self._draw_layout(rngs["layout"])
        self.wind_field[i], self.wind_parameters[i] = self._draw_wind(rngs["wind"], other)
        if not self.wind_keys:
            self.wind_keys = tuple(self.wind_parameters[i])
            self.wind_values = np.zeros((self.num_envs, len(self.wind_keys)))
        self.wind_values[i] = [self.wind_parameters[i][key] for key in self.wind_keys]
        spec = spec_of(self.wind_field[i])
        self._store_wind(i, spec)
        self.other[i] = other
        self.target[i] = target
        lim = self.limits[i]
        lim[L_TOUCH_Z] = target[2] + c.touchdown_height
        if other is not None:
            lim[L_OX], lim[L_OY], lim[L_OZ] = other
            lim[L_COLLIDE] = _SAFETY_DISTANCE
        self.noise[i] = rngs["sensor"].normal(0.0, 1.0, (c.horizon + 1, 3)) * c.pitot_sigma
        self.x[i] = hover_state(start, yaw)
        self.f_prev[i] = c.quadrotor.hover_force
        self.forces[i] = c.quadrotor.hover_force
        self.k[i] = 0
        self.event[i] = E_NONE
        self.reward[i] = 0.0
        # the wind at the centre of mass, through the step's kernel for a time-only wind (the
        # general one, with the point-dependent kinds, compiles when a copy needs it)
        wind_at = wind_batch_memo if self.spatial[i] else wind_time_only
        wind_at(
            spec.codes,
            spec.offsets,
            spec.params,
            self.x[i : i + 1, :3].copy(),
            np.zeros(1, np.int64),
            0.0,
            self.wind_cm[i : i + 1],
            new_memo(spec.codes.size),
            no_gust_table(),
        )
        observe(self.x[i], target, self.wind_cm[i], self.noise[i, 0], 0.0, self.obs[i], self._work)
        reward_terms(self.x[i], target, self.forces[i], self.params, self.terms[i])
        self.active[i] = True

    # ------------------------------------------------------------------ step
    def copies(self) -> tuple:
        """The arrays the step kernels read and write, in the order of ``Copies``."""
        return (self.x, self.codes, self.offsets, self.ncodes, self.wparams, self.memo,
                self.k, self.limits, self.f_prev, self.forces, self.wind_cm, self.target,
                self.noise, self.obs, self.terms, self.event, self.reward)  # fmt: skip

    def step(self, actions, live=None) -> tuple:
        """Step the copies of the (B,) bool mask ``live`` (None: all) under actions (B, 1, 4)
        float64 (finite: ``_common.check_copy_actions``); the others keep their arrays. Returns
        rewards (B, 1), terminated (an event) and truncated (the horizon) (B, 1)."""
        self.advance(self._all if live is None else live, actions.reshape(self.num_envs, 4))
        terminated = self.event != E_NONE
        truncated = ~terminated & (self.k >= self.cfg.horizon)
        if live is None:
            np.logical_not(terminated | truncated, out=self.active[:, 0])
        else:
            self.active[live, 0] = ~(terminated[live] | truncated[live])
        return self.reward[:, None].copy(), terminated[:, None], truncated[:, None]

    def advance(self, live, actions) -> None:
        """The physics, event, reward and observation of the copies with live (B,) bool under
        actions (B, 4) float64, in one numba call; the others keep their arrays."""
        setup = (self.n_sub, self.cfg.horizon, self.params, self.gains, self.conf, self.gusts)
        if self._threaded or self.attitude or self.spatial.any():
            self._kernel(live, actions, self.attitude, self.copies(), setup)
        else:  # the same arithmetic, without numba's reference counting
            step_batch_time_only(live, actions, self.copies(), setup, self._work)
        if (
            self.event[live] == _E_INVALID
        ).any():  # pragma: no cover - check_copy_actions prevents it
            raise ValueError("a non-finite action reached the kernel")

    def observations(self) -> np.ndarray:
        return self.obs[:, None].copy()

    def infos(self) -> dict:
        """The step infos of every copy as (B, 1) arrays (keys as the single env's info)."""
        c = self.cfg
        err = self.terms[:, 0].copy()
        terminated = self.event != E_NONE
        if c.task == "ship_landing":
            success = self.event == E_LANDED
        else:
            success = ~terminated & (err <= c.success_radius)
        return {
            "event": _EVENT_NAMES[self.event][:, None],
            "is_success": success[:, None],
            "crashed": (terminated & (self.event != E_LANDED))[:, None],
            "position_error": err[:, None],
            "time": (self.k * c.dt)[:, None],
        }

    def reset_infos(self) -> dict:
        """``wind_parameters`` of every copy (the episode's wind draw, arrays of B)."""
        return {
            "wind_parameters": {k: self.wind_values[:, j] for j, k in enumerate(self.wind_keys)}
        }

    def state(self) -> np.ndarray:
        """(B, 12) float32: each copy's vehicle state (``dynamics.quadrotor`` order)."""
        return self.x.astype(np.float32)


_EVENT_NAMES = np.array(EVENTS, dtype=object)


# ----------------------------------------------------------------------------- the env


class raw_env(TaskGymEnv):  # noqa: N801 - the package's env-module convention
    """The ``quadrotor_wind_v0`` Gymnasium env (``QuadrotorWindBatch`` with one copy); see the
    module docstring."""

    metadata = {"name": ENV_ID, "render_modes": ["rgb_array", "human"], "render_fps": 50}
    config_class = QuadrotorWindConfig
    task_class = QuadrotorWindBatch
    render_figsize = (8, 4)
    render_panels = 2

    def __init__(self, config: QuadrotorWindConfig | None = None, render_mode=None, **overrides):
        super().__init__(config, render_mode, **overrides)
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.cfg.dt)}

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def _event(self) -> str:
        return EVENTS[self.task.event[0]]

    @property
    def wind_field(self):
        """The episode's wind field (``None`` before the first reset)."""
        return self.task.wind_field[0]

    @property
    def wind_parameters(self) -> dict:
        """The episode's wind draw (as ``reset``'s info ``wind_parameters``)."""
        return self.task.wind_parameters[0]

    @property
    def time(self) -> float:
        """s since the start of the episode."""
        return int(self.task.k[0]) * self.cfg.dt

    @property
    def state(self) -> np.ndarray:
        """The vehicle's (12,) state (``dynamics.quadrotor`` order), a copy."""
        return self.task.x[0].copy()

    @property
    def target(self) -> np.ndarray:
        return self.task.target[0].copy()

    @property
    def other_vehicle(self) -> np.ndarray | None:
        """Position (3,) m of the hovering vehicle of ``proximity`` (None for other tasks)."""
        other = self.task.other[0]
        return None if other is None else np.array(other)

    @property
    def rotor_forces(self) -> np.ndarray:
        """Rotor forces (4,) N of the last physics step."""
        return self.task.forces[0].copy()

    # ------------------------------------------------------------------ rendering
    def draw(self, side, top):
        """Side (x-z) and top (x-y) views of the vehicle, target, deck and other vehicle."""
        from matplotlib.patches import Polygon

        c = self.cfg
        s = self.task.x[0]
        R = np.empty((3, 3))
        rotation_matrix(s[6], s[7], s[8], R)
        arms = c.quadrotor.rotor_positions @ R.T + s[:3]
        tgt = self.task.target[0]
        half = max(3.0, 1.2 * float(np.max(np.abs(s[:2] - tgt[:2]))) + 1.0)
        cx, cy = 0.5 * (s[0] + tgt[0]), 0.5 * (s[1] + tgt[1])
        for ax, j, name in ((side, 2, "z"), (top, 1, "y")):
            for a, b in ((0, 1), (2, 3)):
                ax.plot(arms[[a, b], 0], arms[[a, b], j], "-", color="C0", lw=2)
            ax.plot(s[0], s[j], "o", color="C0", ms=4)
            ax.plot(tgt[0], tgt[j], "x", color="C3", ms=10, mew=2)
            o = self.task.other[0]
            if o is not None:
                ax.plot([o[0] - 0.21, o[0] + 0.21], [o[j], o[j]], "-", color="0.4", lw=2)
            ax.set_xlim(cx - half, cx + half)
            ax.set_xlabel("x (m)")
            ax.set_ylabel(f"{name} (m)")
            ax.set_aspect("equal", adjustable="box")
        zc = max(0.5 * (s[2] + tgt[2]), half - 0.5)  # the ground near the bottom
        side.set_ylim(zc - half, zc + half)
        top.set_ylim(cy - half, cy + half)
        self._draw_wind(side, top, (cx, cy, zc), half)
        if c.task == "ship_landing":
            h = c.step_height
            ship = [(-10, -1), (10, -1), (10, 0), (0, 0), (0, h), (-10, h)]
            side.add_patch(Polygon(ship, closed=True, color="0.6"))
            top.axvline(0.0, color="0.6", lw=2)
        else:
            side.axhspan(zc - half - 1.0, 0.0, color="0.85")
        side.set_title(f"{c.task}, t = {self.time:.2f} s")
        top.set_title(f"event: {self._event}", loc="left")

    def _draw_wind(self, side, top, centre, half):
        """Arrows of the episode's wind now (gusts included) on a grid of the side view (x-z at
        the vehicle's y: the ship airwake's step flow and vortices show there) and of the top
        view (x-y at its altitude), with a 2 m/s key."""
        field = self.task.wind_field[0]
        if field is None:
            return
        cx, cy, zc = centre
        s = self.task.x[0]
        g = np.linspace(-0.85, 0.85, 7) * half
        A, B = (m.ravel() for m in np.meshgrid(g, g, indexing="ij"))
        n = A.size
        side_pts = np.column_stack((cx + A, np.full(n, s[1]), zc + B))
        top_pts = np.column_stack((cx + A, cy + B, np.full(n, s[2])))
        views = [(ax, pts[self._in_air(pts)], j) for ax, pts, j in
                 ((side, side_pts, 2), (top, top_pts, 1))]  # fmt: skip
        winds = [field.velocity(pts, self.time) for _, pts, _ in views]
        speed = float(np.median(np.linalg.norm(np.concatenate(winds), axis=1)))
        key = max(1.0, round(speed))  # m/s: an arrow of the key's speed is 0.25 half-widths
        for (ax, pts, j), w in zip(views, winds):
            arrows = ax.quiver(pts[:, 0], pts[:, j], w[:, 0], w[:, j], color="0.45", alpha=0.6,
                               angles="xy", scale_units="xy", scale=key / (0.25 * half),
                               width=0.004)  # fmt: skip
        top.quiverkey(arrows, 0.86, 1.05, key, f"wind {key:g} m/s", labelpos="W",
                      coordinates="axes")  # fmt: skip

    def _in_air(self, pts) -> np.ndarray:
        """(n,) bool: points above the ground, or outside the ship's hull in ship landing."""
        if self.cfg.task == "ship_landing":
            hull = (pts[:, 2] < 0.0) | ((pts[:, 0] < 0.0) & (pts[:, 2] < self.cfg.step_height))
            return ~hull
        return pts[:, 2] > 0.0


def env(**config) -> raw_env:
    """The env (no wrappers: ``gymnasium.make(GYMNASIUM_ID, ...)`` adds Gymnasium's)."""
    return raw_env(**config)


# ----------------------------------------------------------------------------- the vector env


class vector_env(BatchVectorEnv):  # noqa: N801 - the module convention, as raw_env
    """``quadrotor_wind_v0`` as a Gymnasium ``VectorEnv``: ``vector_env(num_envs, config=None,
    autoreset_mode=AutoresetMode.NEXT_STEP, threaded=False, **overrides)`` (module docstring,
    "Vector env")."""

    metadata = {"name": ENV_ID, "render_modes": []}
    config_class = QuadrotorWindConfig
    observation_layout = _LAYOUT

    def make_task(self, cfg, n, options):
        threaded = options.pop("threaded", False)
        if not isinstance(threaded, bool):
            raise ValueError(f"threaded must be a bool, got {threaded!r}")
        return QuadrotorWindBatch(cfg, n, threaded)
