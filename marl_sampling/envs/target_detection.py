"""``target_detection_v0``: cooperative detection of an unknown number of moving ground targets.

Chapter 4 of the dissertation: N quadrotors with low-quality downward cameras feed a
likelihood-ratio tracker (4.2) and search for targets that appear, move and are captured.

| Agents      | ``quad_0`` ... ``quad_{N-1}`` (N = ``n_vehicles``, default 10)                    |
|-------------|----------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (2,), float32)``: desired planar velocity / v_max; a norm above 1 is |
|             | clipped to 1 (the only clipping); NaN, inf or a wrong shape raise ``ValueError``  |
| Observation | ``Box(-inf, inf, (D,), float32)``, D = k^2 + 5 + 3 K; layout below and in         |
|             | ``env.observation_layout``                                                        |
| State       | ``Box(-inf, inf, (n^2 + 2 N + 2 M,), float32)``: temperature map / abs(T_0), then |
|             | every vehicle's and every undiscovered target's position / half-width            |
| Reward      | shared by all agents, see below                                                   |
| Termination | none (a continuing search); truncation after ``horizon`` steps                    |
| Decision    | ``action_repeat`` = k steps of ``dt`` per ``step`` (default 1): the action held,   |
|             | the rewards summed, the last step's observation; ceil(horizon / k) decisions     |
| Sensor      | ``sensor_model``: the response z of each frame's (4.4) update, see below          |

Observation of each agent, in order (``env.observation_layout`` gives the slices):

| slice        | content                                                                   |
|--------------|---------------------------------------------------------------------------|
| ``crop``     | k x k (default 11 x 11) egocentric crop of the temperature map T / abs(T_0), |
|              | row-major with rows along +x, centred on the agent's cell; cells outside |
|              | the domain hold the map's current maximum (hot: nothing to find there)    |
| ``position`` | own (x, y) / half-width of the domain, in [-1, 1]                          |
| ``velocity`` | own planar velocity / v_max                                                |
| ``time``     | elapsed fraction of the horizon                                            |
| ``neighbours``| the K (default 3) nearest teammates: relative (dx, dy) / half-width each, |
|              | then K mask entries (1 real, 0 padding; padding positions are 0)           |

Reward per step (the same for every agent): +1 per capture, -``false_declaration_cost`` per
false declaration, -``collision_cost`` per pair of vehicles closer than ``safety_distance``,
plus ``info_gain_weight`` times the summed expected information gain (nats, (4.7)–(4.10)) of the
vehicles' frames (default weight 0). With ``info_gain_sharing="own"`` the gain term is each
agent's own frame's instead (the capture, false-declaration and collision terms stay shared):
the team's gain is then the sum of the agents' terms, and an agent's reward does not carry
its teammates' gains (credit assignment for learners); the default ``"team"`` gives every agent
the summed gain, as above.

Shaping (opt-in, ``shaping_weight`` = w > 0; default 0, off): agent i's reward of a decision
from s to s' also holds w (gamma Phi_i(s') - Phi_i(s)), gamma = ``shaping_gamma`` (0.99), the
potential-based shaping of Ng, Harada and Russell (1999), which leaves the optimal policies of
the discounted task unchanged, with one potential per agent (Devlin and Kudenko 2011: the
Nash equilibria stay those of the task). Phi_i is the evidence toward a declaration in agent
i's own camera footprint: the mean over its cells of clip(log likelihood ratio / abs(T_0), 0,
1), i.e. of the temperature on its way from 0 to T_0, clipped (``footprint_evidence``). It pays
an agent for bringing its frame onto evidence and for the evidence its frames build there; a
declaration resets those cells, giving back at most w against the capture's +1. It is taken
per decision (``envs.task.shaped``), so that the discounted shaping of an episode telescopes
to w (gamma^D Phi(s_D) - Phi(s_0)) over its D decisions at any ``action_repeat``. The infos,
and so the leaderboard's metrics, do not see it.

Infos per agent and step: ``captures``, ``false_declarations``, ``collisions`` (this step),
``total_captures``, ``total_false_declarations``, ``coverage`` (fraction of cells seen at least
once), ``crashed`` (quadrotor mode). With ``action_repeat`` = k a decision's infos are its last
step's: ``captures``, ``false_declarations`` and ``collisions`` count that step, the totals and
``coverage`` the whole episode so far (``marl_sampling.envs.task`` has the hold's table).

The response z of each kind of report under each ``sensor_model`` (``estimation.lrt`` derives
both; m = 2.926 for the defaults):

| model                    | true report         | false alarm         | rest of a footprint      |
|--------------------------|---------------------|---------------------|--------------------------|
| ``"report_conditioned"`` | N(m, 1) given z > c | N(0, 1) given z > c | N(0, 1) given z < c      |
| (default), mean update   | 4.60                | 0.85                | -4.85, never > 0         |
| ``"text"`` (4.2.1)       | m + N(0, 1)         | m + N(0, 1)         | N(0, 1)                  |
| mean update              | 4.28                | 4.28                | -4.28, > 0 in 7.2 %      |

c = -z(P_f) is the detection criterion; a mean update is m (z - m / 2) per frame before the
1 / N scaling. ``"text"`` is the text's binary camera: the tracker cannot tell a false alarm
from a target. ``"report_conditioned"`` stays the default so that existing episodes are
unchanged; the ``td-fig4-4`` scenario uses ``"text"``.

Per step (``step``): commands -> fleet (kinematic or 6-DOF in wind) -> targets move -> camera
frame (P_d, P_f, bounding-box noise) -> the reports' responses (``sensor_model``) -> LRT update
(4.4) scaled by 1/N and normalised -> declare targets below T_0 (capture if a true target is
within ``capture_radius``, else false; a captured target is replaced by a new one at a uniform
place, as in Fig. 4.4) -> LRT predict (ADI, 4.2.2).

Defaults are those of Fig. 4.3: N = 10, M = 3, alpha = 0.5 m^2/s, T_0 = -15, v_max = 0.3 m/s,
P_d = 0.95, P_f = 0.10, n = 50, Omega = [-5, 5]^2 m (dx = 10/n, docs/ARCHITECTURE.md),
dt = 0.03 s. The table is silent on (assumed): rho_target = 0.5 m (docs/ARCHITECTURE.md),
altitude 1 m and a 35 degree half field of view (footprint radius 0.70 m), capture radius
0.5 m, ignore zones of 0.5 m for 10 s (4.4.1), bounding-box noise 0.05 m, horizon 3000 steps
(90 s: about one coverage of the domain by the physics-inspired search), safety distance 0.3 m.
The Lennard-Jones parameters of Fig. 4.3 belong to the ``physics_inspired`` baseline.

Randomness: ``reset(seed)`` seeds four independent streams (layout, targets, sensor, wind).
``seed`` is None or an integer >= 0 and ``options`` None or ``{}`` (``_common.check_reset``);
a config whose estimated arrays or work per step exceed ``_validation.MAX_BYTES`` /
``MAX_WORK`` (``TargetDetectionConfig.cost``) and a wind above ``MAX_WIND_SPEED`` are refused.

Batched: ``marl_sampling.make_vec("target_detection_v0", B, **config)`` steps B copies in one
call (``Task``, of which this env is the B = 1 case; ``envs.vector`` documents the arrays, the
seeds and the auto-reset); copy i reset with seed s replays this env's episode with seed s.

Version history: v0, first release; ``sensor_model`` added later with today's model as the
default (the same episodes).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces
from numba import njit

from marl_sampling import _bitgen
from marl_sampling._validation import (
    Cost,
    check_cost,
    check_magnitudes,
    closed_unit_interval,
    documented_fields,
    finite_scalar,
    flag,
    int_at_least,
    neighbours,
    non_negative,
    odd_positive_int,
    one_of,
    open_interval,
    positive,
    positive_int,
    substeps,
)
from marl_sampling.camera import footprints, frames_batch
from marl_sampling.envs._common import (
    TaskParallelEnv,
    constructors,
    layout_slices,
    layout_starts,
    planar_velocity,
    spawn_streams,
)
from marl_sampling.envs.task import copies_kept
from marl_sampling.estimation.lrt import (
    FALSE_HIT,
    MISS,
    SENSOR_MODELS,
    TRUE_HIT,
    LikelihoodRatioTracker,
    expected_information_gain,
    footprint_masses,
    normalise_maps,
    predict_maps,
    responses_of_uniforms,
    sensitivity,
    update_batch,
)
from marl_sampling.fleet import (
    DYNAMICS,
    FLEET_STACK_ARRAYS,
    Fleet,
    FleetConfig,
    FleetStack,
    config_with_overrides,
    confine,
    count_close_pairs,
    kinematic_advance,
    saturate_commands,
)
from marl_sampling.targets import KINDS, make_targets, reflected_walk, scaled_normals
from marl_sampling.wind import check_speeds
from marl_sampling.wind import from_spec as wind_from_spec
from marl_sampling.wind.base import spec_of

ENV_ID = "target_detection_v0"
#: ``info_gain_sharing``: every agent gets the team's summed gain, or its own frame's
INFO_GAIN_SHARING = ("team", "own")


@documented_fields
@dataclass(frozen=True)
class TargetDetectionConfig:
    """Configuration of ``target_detection_v0`` (defaults: Fig. 4.3 and the module docstring's
    assumptions). Every field's own text is in the ``Fields`` section below."""

    n_vehicles: int = 10
    """N, the vehicles (agents ``quad_0`` ... ``quad_{N-1}``)."""
    n_targets: int = 3
    """M, the targets present at once (a captured one is replaced)."""
    diffusivity: float = 0.5
    """alpha, m^2/s: of the random-walk targets and of the tracker's predict step (4.2.2)."""
    threshold: float = -15.0
    """T_0 (negative): a cell whose log likelihood ratio map falls below it is declared."""
    max_speed: float = 0.3
    """v_max, m/s: the speed limit (an action of norm 1)."""
    p_detect: float = 0.95
    """P_d, the camera's detection probability (0 < p_false < p_detect < 1)."""
    p_false: float = 0.10
    """P_f, the camera's false-alarm probability."""
    grid_n: int = 50
    """n, cells per side of the tracker's grid (at least 3)."""
    half_width: float = 5.0
    """m; the domain Omega is [-half_width, half_width]^2."""
    dt: float = 0.03
    """s, the env step."""
    rho_target: float = 0.5
    """m, the target's extent in the sensor model (at most the footprint radius)."""
    altitude: float = 1.0
    """m, the vehicles' flight altitude (with fov_half_angle, the footprint radius)."""
    fov_half_angle: float = math.radians(35.0)
    """rad, in (0, pi/2): the camera's half field of view."""
    capture_radius: float = 0.5
    """m: a declaration within it of a true target captures it."""
    ignore_radius: float = 0.5
    """m, the radius of the ignore zone about a declaration (4.4.1)."""
    ignore_time: float = 10.0
    """s, how long an ignore zone lasts."""
    bbox_noise: float = 0.05
    """m, std of the bounding-box centre's noise."""
    horizon: int = 3000
    """steps per episode (90 s at the default dt)."""
    crop: int = 11
    """k, the side (odd) of the egocentric crop of the temperature map in the observation."""
    n_neighbours: int = 3
    """K, the nearest teammates in the observation (at most max(N - 1, 16): slots beyond the
    teammates are padding)."""
    false_declaration_cost: float = 1.0
    """reward per false declaration (subtracted)."""
    collision_cost: float = 0.1
    """reward per pair of vehicles closer than ``safety_distance`` (subtracted)."""
    info_gain_sharing: str = "team"
    """``"team"`` (every agent gets the summed information gain) or ``"own"`` (its own
    frame's)."""
    safety_distance: float = 0.3
    """m: pairs of vehicles closer than this collide (``collision_cost``)."""
    info_gain_weight: float = 0.0
    """weight of the expected information gain (nats, (4.7)-(4.10)) in the reward."""
    sensor_model: str = SENSOR_MODELS[0]
    """one of ``estimation.lrt.SENSOR_MODELS``: the reports' responses (module docstring)."""
    target_motion: str = "random_walk"
    """``"random_walk"``, ``"static"`` or ``"rolling"`` (past ``obstacles``)."""
    obstacles: tuple = ()
    """((x, y, r), ...) m: discs the rolling targets roll around."""
    dynamics: str = "kinematic"
    """``"kinematic"`` (the single integrator of chapter 4) or ``"quadrotor"`` (6-DOF in
    wind)."""
    wind: object = None
    """quadrotor mode: a ``marl_sampling.wind`` field or a spec for ``wind.from_spec``."""
    mutual_downwash: bool = True
    """quadrotor mode: each vehicle flies in the others' rotor downwash."""
    fleet_overrides: dict = field(default_factory=dict, hash=False, compare=False)
    """further ``FleetConfig`` fields (quadrotor mode: physics_dt, gains, ...)."""
    action_repeat: int = 1
    """k, the decision interval: each action is held for k steps of ``dt`` (rewards summed,
    the last step's observation; ``envs.task``). 1: a decision every step."""
    shaping_weight: float = 0.0
    """w >= 0: adds the potential-based shaping w (gamma Phi_i(s') - Phi_i(s)) to agent i's
    reward per decision (``envs.task.shaped``), Phi_i the tracker's evidence in its camera
    footprint (module docstring); 0 (default): off, the episodes unchanged."""
    shaping_gamma: float = 0.99
    """gamma in [0, 1], the discount per decision the shaping assumes (the learner's)."""

    def __post_init__(self):
        positive_int(self.action_repeat, "action_repeat")
        check_magnitudes(self, scales=("half_width", "max_speed", "threshold"))
        positive_int(self.n_vehicles, "n_vehicles")
        positive_int(self.n_targets, "n_targets")
        non_negative(self.diffusivity, "diffusivity")
        if finite_scalar(self.threshold, "threshold") >= 0:
            raise ValueError(f"threshold (T_0) must be negative, got {self.threshold}")
        positive(self.max_speed, "max_speed")
        p_d, p_f = finite_scalar(self.p_detect, "p_detect"), finite_scalar(self.p_false, "p_false")
        if not (0.0 < p_f < p_d < 1.0):
            raise ValueError(
                f"need 0 < p_false < p_detect < 1 (P_d <= P_f carries no information), "
                f"got p_detect = {p_d}, p_false = {p_f}"
            )
        int_at_least(self.grid_n, "grid_n", 3)
        positive(self.half_width, "half_width")
        positive(self.dt, "dt")
        positive(self.rho_target, "rho_target")
        positive(self.altitude, "altitude")
        open_interval(self.fov_half_angle, "fov_half_angle", 0.0, math.pi / 2, "(0, pi/2) rad")
        if self.rho_target > self.footprint_radius:
            raise ValueError(
                f"rho_target ({self.rho_target} m) is larger than the camera footprint radius "
                f"({self.footprint_radius:.3f} m = altitude * tan(fov_half_angle))"
            )
        for name in ("capture_radius", "ignore_radius", "ignore_time", "safety_distance"):
            positive(getattr(self, name), name)
        non_negative(self.bbox_noise, "bbox_noise")
        positive_int(self.horizon, "horizon")
        odd_positive_int(self.crop, "crop")
        neighbours(self.n_neighbours, self.n_vehicles)
        one_of(self.info_gain_sharing, "info_gain_sharing", INFO_GAIN_SHARING)
        for name in ("false_declaration_cost", "collision_cost", "info_gain_weight",
                     "shaping_weight"):  # fmt: skip
            non_negative(getattr(self, name), name)
        closed_unit_interval(self.shaping_gamma, "shaping_gamma")
        one_of(self.sensor_model, "sensor_model", SENSOR_MODELS)
        one_of(self.target_motion, "target_motion", KINDS)
        try:
            obstacles = np.asarray(self.obstacles, dtype=np.float64)
        except (TypeError, ValueError):
            obstacles = np.full(1, np.nan)  # not numbers: the shape check below names it
        if obstacles.size and (obstacles.ndim != 2 or obstacles.shape[1] != 3):
            raise ValueError(f"obstacles must be (x, y, radius) triples, got {self.obstacles!r}")
        if obstacles.size and (not np.all(np.isfinite(obstacles)) or np.any(obstacles[:, 2] <= 0)):
            raise ValueError(
                f"obstacles need finite centres and positive radii, got {self.obstacles!r}"
            )
        object.__setattr__(self, "obstacles", tuple(tuple(float(v) for v in o) for o in obstacles))
        one_of(self.dynamics, "dynamics", DYNAMICS)
        object.__setattr__(self, "wind", wind_from_spec(self.wind))
        if self.wind is not None and spec_of(self.wind) is None:
            raise ValueError(
                f"wind must be a marl_sampling.wind field, got {type(self.wind).__name__}"
            )
        check_speeds(self.wind, "wind")
        flag(self.mutual_downwash, "mutual_downwash")
        fleet = self.fleet_config()
        if self.dynamics == "quadrotor":
            substeps(self.dt, fleet.physics_dt, "dt / physics_dt (fleet_overrides)")
        check_cost(self.cost())

    def cost(self) -> Cost:
        """Estimated bytes and work per step of one copy (``_validation.check_cost``): the
        tracker's maps and their scratch (n^2 cells), the observations (N x D), the frames'
        draws and detections (N x M); per step the tracker's update and ADI predict (n^2), the
        observations' crops and nearest teammates (N (k^2 + N (K + 2))), and in quadrotor mode
        N vehicles' RK4 substeps, each vehicle in every other's wake with mutual downwash."""
        N, M, n, k, K = self.n_vehicles, self.n_targets, self.grid_n, self.crop, self.n_neighbours
        D = k * k + 5 + 3 * K
        cells = n * n
        size = 32 * cells + 4 * 2 * N * D + 8 * 16 * N * (M + 3)
        work = 30 * cells + N * (k * k + N * (K + 2)) + 20 * N * M
        fields = {"n_vehicles": N, "n_targets": M, "grid_n": n, "crop": k, "n_neighbours": K}
        if self.dynamics == "quadrotor":
            sub = substeps(self.dt, self.fleet_config().physics_dt, "dt / physics_dt")
            work += sub * N * (2000 + (80 * N if self.mutual_downwash else 0))
            fields["dt"] = self.dt
        return Cost(size, work, fields)

    def fleet_config(self) -> FleetConfig:
        """The ``FleetConfig`` of the vehicles (``ValueError`` naming ``fleet_overrides`` for a
        bad override)."""
        return config_with_overrides(
            self.fleet_overrides,
            n_vehicles=self.n_vehicles,
            max_speed=self.max_speed,
            altitude=self.altitude,
            dynamics=self.dynamics,
            wind=self.wind,
            mutual_downwash=self.mutual_downwash,
            safety_distance=self.safety_distance,
        )

    @property
    def footprint_radius(self) -> float:
        """m, radius of a level camera's footprint at the flight altitude."""
        return self.altitude * math.tan(self.fov_half_angle)

    @property
    def bounds(self) -> tuple:
        h = self.half_width
        return (-h, h, -h, h)


@njit(cache=True)
def observations_batch(
    P, lo, dx, k, states, t_scale, pos_scale, vel_scale, time_frac, K, starts, out
):
    """Fill out (B, N, D) with every agent's observation of each of B copies (the layout of
    ``observation_layout``, whose slices' starts are ``starts``, in its order: crop, position,
    velocity, time, neighbours): maps P (B, n, n), states (B, N, 12), time_frac (B,); lo, dx :
    the domain's lower edge and the cell size (m). A crop cell outside the domain holds the
    temperature map's current maximum; the K nearest teammates are taken in order of distance,
    the lower index first on a tie.

    One kernel for every copy and agent: assembling the observations with NumPy calls would cost
    more than the tracker's whole step.
    """
    B, n = P.shape[0], P.shape[1]
    N = states.shape[1]
    p = k // 2
    p_crop, p_pos, p_vel, p_time, p_nb = starts[0], starts[1], starts[2], starts[3], starts[4]
    dist = np.empty(N)
    taken = np.empty(N, np.bool_)
    for bb in range(B):
        Pb = P[bb]
        state = states[bb]
        low = Pb[0, 0]
        for i in range(n):
            for j in range(n):
                low = min(low, Pb[i, j])
        top = -low  # T = -P: its maximum
        for i in range(N):
            o = out[bb, i]
            ci = min(max(int(math.floor((state[i, 0] - lo) / dx)), 0), n - 1)
            cj = min(max(int(math.floor((state[i, 1] - lo) / dx)), 0), n - 1)
            c = p_crop
            for a in range(k):
                x = ci + a - p
                for b in range(k):
                    y = cj + b - p
                    inside = 0 <= x < n and 0 <= y < n
                    o[c] = (-Pb[x, y] if inside else top) * t_scale
                    c += 1
            o[p_pos] = state[i, 0] * pos_scale
            o[p_pos + 1] = state[i, 1] * pos_scale
            o[p_vel] = state[i, 3] * vel_scale
            o[p_vel + 1] = state[i, 4] * vel_scale
            o[p_time] = time_frac[bb]
            base = p_nb
            for q in range(3 * K):
                o[base + q] = 0.0
            for j in range(N):
                ex = state[j, 0] - state[i, 0]
                ey = state[j, 1] - state[i, 1]
                dist[j] = ex * ex + ey * ey
                taken[j] = j == i
            for q in range(min(K, N - 1)):
                best = -1
                for j in range(N):
                    if not taken[j] and (best < 0 or dist[j] < dist[best]):
                        best = j
                taken[best] = True
                o[base + 2 * q] = (state[best, 0] - state[i, 0]) * pos_scale
                o[base + 2 * q + 1] = (state[best, 1] - state[i, 1]) * pos_scale
                o[base + 2 * K + q] = 1.0


@njit(cache=True)
def footprint_evidence(P, lo, dx, centres, radii, scale, out):
    """Fill out (B, N) with each camera footprint's mean evidence toward a declaration: over
    the cells of map P (B, n, n) whose centres lie within radius radii[b, i] of centres[b, i]
    (m; the cell under the centre when none does), the mean of clip(P scale, 0, 1), scale =
    1 / abs(T_0): 0 where the log likelihood ratio is at most 0 (T >= 0), 1 where it has
    reached the detection threshold (T <= T_0). lo, dx: the domain's lower edge and the cell
    size (m)."""
    B, n = P.shape[0], P.shape[1]
    N = centres.shape[1]
    for b in range(B):
        for i in range(N):
            cx, cy, r = centres[b, i, 0], centres[b, i, 1], radii[b, i]
            x0 = max(int(math.floor((cx - r - lo) / dx)), 0)
            x1 = min(int(math.floor((cx + r - lo) / dx)), n - 1)
            y0 = max(int(math.floor((cy - r - lo) / dx)), 0)
            y1 = min(int(math.floor((cy + r - lo) / dx)), n - 1)
            total = 0.0
            count = 0
            for x in range(x0, x1 + 1):
                ex = lo + (x + 0.5) * dx - cx
                for y in range(y0, y1 + 1):
                    ey = lo + (y + 0.5) * dx - cy
                    if ex * ex + ey * ey <= r * r:
                        total += min(max(P[b, x, y] * scale, 0.0), 1.0)
                        count += 1
            if count == 0:
                x = min(max(int(math.floor((cx - lo) / dx)), 0), n - 1)
                y = min(max(int(math.floor((cy - lo) / dx)), 0), n - 1)
                total = min(max(P[b, x, y] * scale, 0.0), 1.0)
                count = 1
            out[b, i] = total / count


@njit(cache=True)
def count_true(flags):
    """(B,) int64: the ones in each row of flags (B, K), 0/1 bytes (a bool array's
    ``view(np.uint8)``): ``flags.sum(axis=1)`` without NumPy's cast of every byte to int64."""
    out = np.zeros(flags.shape[0], np.int64)
    for b in range(flags.shape[0]):
        total = 0
        for k in range(flags.shape[1]):
            total += flags[b, k]
        out[b] = total
    return out


def observation_layout(cfg: TargetDetectionConfig) -> dict:
    """Slices of the flat observation vector (see the module docstring)."""
    k2 = cfg.crop * cfg.crop
    K = cfg.n_neighbours
    sizes = {"crop": k2, "position": 2, "velocity": 2, "time": 1, "neighbours": 3 * K}
    return layout_slices([(name, sizes[name]) for name in OBSERVATION_PARTS])


#: The parts of the observation, in order (``observation_layout`` sizes them; the kernel
#: ``observations_batch`` reads their starts in this order).
OBSERVATION_PARTS = ("crop", "position", "velocity", "time", "neighbours")


INFO_KEYS = ("captures", "false_declarations", "collisions")
#: agents are ``quad_0`` ... (kept: agent names are part of the recorded episodes' digests)
AGENT_PREFIX = "quad"


class Task:
    """``target_detection_v0`` over B copies: the one implementation of its step.

    The PettingZoo env (``raw_env``) is this task with B = 1, and ``marl_sampling.make_vec``
    wraps it for B copies (``envs.vector.TeamVectorEnv``). Each copy owns its world parts (a
    ``Fleet``, a ``LikelihoodRatioTracker``, its targets and its four generators, as the module
    docstring says), whose arrays are views of the task's stacked ones: the step's arithmetic runs
    over all copies at once (numba kernels and whole-batch NumPy), and only the generators' draws,
    the rare declarations, rolling targets and quadrotor fleets go copy by copy.
    """

    obs_bound = np.inf  # the observations are unbounded (``BatchedTask``)

    def __init__(self, cfg: TargetDetectionConfig, num_envs: int, threaded: bool = False):
        """``threaded``: the predict step (most of a step) spreads the copies over numba's
        threads (``numba.set_num_threads``); the same episodes at any thread count."""
        c = self.cfg = cfg
        self.threaded = flag(threaded, "threaded")
        B, N, M, n = num_envs, c.n_vehicles, c.n_targets, c.grid_n
        self.num_envs = B
        self.possible_agents = [f"{AGENT_PREFIX}_{i}" for i in range(N)]
        self.observation_layout = observation_layout(c)
        self.obs_dim = max(sl.stop for sl in self.observation_layout.values())
        self._layout_starts = layout_starts(self.observation_layout, OBSERVATION_PARTS)
        self.act_dim = 2
        self.state_dim = n * n + 2 * N + 2 * M
        self.P = np.zeros((B, n, n))
        self.seen = np.zeros((B, n, n), np.bool_)
        self.target_xy = np.zeros((B, M, 2))
        fleet_cfg = c.fleet_config()
        self.stack = None  # quadrotor mode: the copies' fleets stepped in one call
        if c.dynamics == "kinematic":
            self.vehicles = np.zeros((B, N, 12))
            self.fleets = [Fleet(fleet_cfg, state=self.vehicles[i]) for i in range(B)]
        else:
            self.stack = FleetStack(fleet_cfg, B, threaded=self.threaded)
            self.vehicles = self.stack.vehicles
            self.fleets = [self.stack.start(i) for i in range(B)]
        self.trackers = [
            LikelihoodRatioTracker(
                n=n,
                bounds=c.bounds,
                p_d=c.p_detect,
                p_f=c.p_false,
                rho_target=c.rho_target,
                diffusivity=c.diffusivity,
                dt=c.dt,
                n_vehicles=N,
                threshold=c.threshold,
                reset_radius=c.ignore_radius,
                ignore_radius=c.ignore_radius,
                ignore_time=c.ignore_time,
                arrays=(self.P[i], self.seen[i]),
            )
            for i in range(B)
        ]
        self.targets = []
        for i in range(B):
            t = make_targets(c.target_motion, M, c.bounds, c.diffusivity, c.obstacles)
            t.positions = self.target_xy[i]
            self.targets.append(t)
        self.m = sensitivity(c.p_detect, c.p_false)
        self.rngs = [None] * B
        # each copy's sensor and targets generators for ``_bitgen``'s kernels, set by reset_copy
        self._h_sensor = np.zeros((B, 3), np.int64)
        self._h_targets = np.zeros((B, 3), np.int64)
        self._has_streams = np.zeros(B, np.bool_)
        self.t = np.zeros(B, np.int64)
        self.totals = np.zeros((B, 2), np.int64)  # captures, false declarations
        self.last = np.zeros((B, 3), np.int64)  # INFO_KEYS of the last step
        self.captured_xy = [[] for _ in range(B)]
        self.active = np.zeros((B, N), np.bool_)
        self._zones = np.zeros((B, 4, 3))  # each tracker's ignore zones, padded
        self._n_zones = np.zeros(B, np.int64)
        self._crashed = np.zeros((B, N), np.bool_)
        self._diffuser = self.trackers[0]._diffuser  # every copy's grid and step are the same
        self._u = np.empty((B, N * M + 3 * N))
        self._noise = np.zeros((B, N, M, 2))
        self._det_xy = np.empty((B, N * M + N, 2))
        self._det_owner = np.empty((B, N * M + N), np.int64)
        self._det_target = np.empty((B, N * M + N), np.int64)
        self._n_true = np.empty(B, np.int64)
        self._n_false = np.empty(B, np.int64)
        self._steps = np.empty((B, M, 2))

    def __setstate__(self, state):
        """A copy (``copy.deepcopy``, pickle) draws from its own generators: their addresses
        (``_bitgen.handles``) are taken again, not the original's (which may be gone)."""
        self.__dict__.update(state)
        for i, rngs in enumerate(self.rngs):
            if rngs is not None:
                self._h_sensor[i], self._h_targets[i] = _bitgen.handles(
                    [rngs["sensor"], rngs["targets"]]
                )

    # ------------------------------------------------------------------ episodes
    def reset_copy(self, i: int, seed=None) -> None:
        """Start copy i's next episode; ``seed`` None continues its generators."""
        c = self.cfg
        if seed is not None or self.rngs[i] is None:
            self.rngs[i] = spawn_streams(seed, ("layout", "targets", "sensor", "wind"))
            self._h_sensor[i], self._h_targets[i] = _bitgen.handles(
                [self.rngs[i]["sensor"], self.rngs[i]["targets"]]
            )
            self._has_streams[i] = True
        rngs = self.rngs[i]
        self.t[i] = 0
        self.trackers[i].reset()
        self._n_zones[i] = 0
        start = rngs["layout"].uniform(-c.half_width, c.half_width, (c.n_vehicles, 2))
        self.fleets[i].reset(start)
        self._crashed[i] = False
        self.targets[i].reset(rngs["targets"])
        self.totals[i] = 0
        self.last[i] = 0
        self.captured_xy[i] = []
        self.active[i] = True

    def step(self, actions: np.ndarray, live: np.ndarray | None = None):
        """One step of the copies of ``live`` (B,) bool (None: every copy); actions (B, N, 2)
        float64, checked finite (fractions of v_max). Returns rewards (B, N), terminated,
        truncated (B, N). A copy outside ``live`` is left as it was (``BatchedTask``): the
        kernels run over every copy, and ``task.copies_kept`` puts its rows and generators
        back; its declarations and rolling targets, which are stepped copy by copy, are not
        run."""
        if not self._has_streams.all():
            raise ValueError("every copy must be reset (reset_copy) before a step")
        if live is None or live.all():
            return self._step(actions, None)
        kept = [(self, name, 1) for name in self._COPY_ARRAYS]
        if self.stack is not None:
            kept += [(self.stack, name, 1) for name in FLEET_STACK_ARRAYS]
        with copies_kept(~live, kept, self.rngs, [(self.fleets, "time"), (self.fleets, "wind")]):
            return self._step(actions, live)

    #: the arrays of a copy's state that a step writes (``step``'s ``live``)
    _COPY_ARRAYS = ("P", "seen", "target_xy", "vehicles", "t", "totals", "last", "_crashed",
                    "active")  # fmt: skip

    def _step(self, actions: np.ndarray, live):
        c = self.cfg
        B, N = self.active.shape
        cmd = planar_velocity(actions, c.max_speed)
        if c.dynamics == "kinematic":
            kinematic_advance(self.vehicles, saturate_commands(cmd, c.max_speed), c.dt)
            for fleet in self.fleets:
                fleet.time += c.dt
        else:  # 6-DOF in wind, every copy's fleet in one call
            self.stack.advance(cmd, c.dt)
            self._crashed[:] = self.stack.crashed
        confine(self.vehicles, c.bounds)  # agents stay in Omega (4.3)
        self._move_targets(live)
        centres, radii = self._footprints()
        gain = np.zeros((B, N))  # each vehicle's expected information gain
        # the frame's draws, as camera.observe makes them (each copy's uniforms, then its
        # normals, from its sensor generator), every copy's in one kernel call
        _bitgen.uniform(self._h_sensor, self._u)
        if c.bbox_noise > 0:
            _bitgen.standard_normal(self._h_sensor, self._noise.reshape(B, -1))
        if c.bbox_noise > 0:
            scaled_normals(self._noise, c.bbox_noise)
        frames_batch(
            centres,
            radii,
            self.target_xy,
            self._u,
            self._noise,
            c.p_detect,
            c.p_false,
            self._det_xy,
            self._det_owner,
            self._det_target,
            self._n_true,
            self._n_false,
        )
        if c.info_gain_weight > 0:  # every copy's footprint masses in one kernel
            q = footprint_masses(self.P, self.trackers[0], centres, radii)
            gain[:] = expected_information_gain(q, c.p_detect, c.p_false)
        tops = self._update_trackers(centres, radii)
        captures, false = np.zeros(B, np.int64), np.zeros(B, np.int64)
        declaring = tops > -c.threshold if live is None else (tops > -c.threshold) & live
        for i in np.flatnonzero(declaring):  # T < T_0 somewhere: declare
            captures[i], false[i] = self._declare(int(i))
            tops[i] = self.P[i].max()
        predict_maps(self.P, self._diffuser, tops, self.threaded)  # ADI, 4.2.2
        collisions = count_close_pairs(self.vehicles, c.safety_distance)
        self.t += 1
        self.last[:] = np.column_stack((captures, false, collisions))
        self.totals += self.last[:, :2]
        shared = captures - c.false_declaration_cost * false - c.collision_cost * collisions
        if c.info_gain_sharing == "own":
            reward = shared[:, None] + c.info_gain_weight * gain
        else:  # each copy's summed gain, row by row (the sums of the team reward's first release)
            if c.info_gain_weight > 0 and B:
                team = np.array([row.sum() for row in gain])
            else:  # no gain term: skip B sums of zeros (a tenth of a batched step)
                team = np.zeros(B)
            reward = np.repeat((shared + c.info_gain_weight * team)[:, None], N, axis=1)
        truncated = np.repeat((self.t >= c.horizon)[:, None], N, axis=1)
        self.active &= ~truncated
        return reward, np.zeros((B, N), np.bool_), truncated

    def _move_targets(self, live=None):
        c = self.cfg
        if c.target_motion == "random_walk":  # each copy's draws, then one kernel for all
            steps = self._steps
            _bitgen.standard_normal(self._h_targets, steps.reshape(len(steps), -1))
            scaled_normals(steps, self.targets[0].step_std(c.dt))
            reflected_walk(self.target_xy.reshape(-1, 2), steps.reshape(-1, 2), *c.bounds)
            return
        for i, targets in enumerate(self.targets):
            if live is None or live[i]:
                targets.step(c.dt, self.rngs[i]["targets"])

    def _footprints(self):
        c = self.cfg
        if c.dynamics == "kinematic":  # below each vehicle
            centres = self.vehicles[:, :, :2].copy()
            radii = np.maximum(self.vehicles[:, :, 2], 0.0) * math.tan(c.fov_half_angle)
            return centres, radii
        return footprints(self.vehicles[:, :, :3], c.fov_half_angle, self.vehicles[:, :, 6:9])

    def _update_trackers(self, centres, radii) -> np.ndarray:
        """The frames' (4.4) updates, scaled by 1/N, then the mean normalisation; returns the
        maps' maxima."""
        c = self.cfg
        B, N = self.active.shape
        n_det = self._n_true + self._n_false
        ends = np.cumsum(n_det + N)
        u = np.empty(ends[-1])
        _bitgen.uniform_ragged(self._h_sensor, u, ends - (n_det + N), n_det + N)
        counts = np.column_stack((self._n_true, self._n_false, np.full(B, N))).ravel()
        kind = np.repeat(np.tile(np.array([TRUE_HIT, FALSE_HIT, MISS], np.int8), B), counts)
        z = responses_of_uniforms(u, kind, c.p_false, self.m, c.sensor_model)
        z_off = ends - (n_det + N)
        x0, _, y0, _ = c.bounds
        update_batch(
            self.P,
            self.seen,
            x0,
            y0,
            self.trackers[0].dx,
            centres,
            radii,
            self._crashed,
            self._det_xy,
            self._det_owner,
            self._det_target,
            n_det,
            z,
            z_off,
            self._zones,
            self._n_zones,
            self.t * c.dt,
            c.ignore_radius,
            self.m,
            1.0 / N,
            c.rho_target,
        )
        return normalise_maps(self.P)  # Algorithm 1 line 8

    def _declare(self, i: int) -> tuple[int, int]:
        """Copy i's declarations (``LikelihoodRatioTracker.declare``): captures, false ones."""
        c = self.cfg
        targets = self.targets[i]
        captures = false = 0
        for x, y in self.trackers[i].declare(self.t[i] * c.dt):
            d = np.linalg.norm(targets.positions - (x, y), axis=1)
            k = int(np.argmin(d))
            if d[k] <= c.capture_radius:
                captures += 1
                self.captured_xy[i].append(tuple(targets.positions[k]))
                targets.replace(k, self.rngs[i]["targets"])
            else:
                false += 1
        zones = self.trackers[i].ignore_zones
        if len(zones) > self._zones.shape[1]:
            grown = np.zeros((self.num_envs, 2 * len(zones), 3))
            grown[:, : self._zones.shape[1]] = self._zones
            self._zones = grown
        self._zones[i, : len(zones)] = zones
        self._n_zones[i] = len(zones)
        return captures, false

    # ------------------------------------------------------------------ outputs
    def observations(self) -> np.ndarray:
        """(B, N, D) float32, the module docstring's layout."""
        c = self.cfg
        out = np.empty((self.num_envs, c.n_vehicles, self.obs_dim), dtype=np.float32)
        observations_batch(
            self.P,
            -c.half_width,
            self.trackers[0].dx,
            c.crop,
            self.vehicles,
            1.0 / abs(c.threshold),
            1.0 / c.half_width,
            1.0 / c.max_speed,
            self.t / c.horizon,
            c.n_neighbours,
            self._layout_starts,
            out,
        )
        return out

    def infos(self) -> dict:
        """Per-agent infos (the module docstring's keys) as (B, N) arrays."""
        B, N = self.active.shape
        seen = self.seen.reshape(B, -1)
        team = {
            **{k: self.last[:, j] for j, k in enumerate(INFO_KEYS)},
            "total_captures": self.totals[:, 0],
            "total_false_declarations": self.totals[:, 1],
            "coverage": count_true(seen.view(np.uint8)) / seen.shape[1],
            "crashed": self._crashed.any(axis=1),
        }
        return {k: np.repeat(np.asarray(v)[:, None], N, axis=1) for k, v in team.items()}

    def potential(self) -> np.ndarray:
        """(B, N) float64: Phi_i, the evidence in agent i's camera footprint now
        (``footprint_evidence``), the potential of ``shaping_weight``."""
        c = self.cfg
        centres, radii = self._footprints()
        out = np.empty(self.active.shape)
        footprint_evidence(
            self.P, -c.half_width, self.trackers[0].dx, centres, radii, 1.0 / abs(c.threshold),
            out,
        )  # fmt: skip
        return out

    def state(self) -> np.ndarray:
        """(B, S) float32: temperature map / abs(T_0), vehicles' and targets' xy / half-width."""
        c = self.cfg
        B = self.num_envs
        return np.concatenate(
            (
                (-self.P / abs(c.threshold)).reshape(B, -1),
                (self.vehicles[:, :, :2] / c.half_width).reshape(B, -1),
                (self.target_xy / c.half_width).reshape(B, -1),
            ),
            axis=1,
        ).astype(np.float32)


class raw_env(TaskParallelEnv):  # noqa: N801 - PettingZoo's naming convention
    """The ``target_detection_v0`` ParallelEnv (``Task`` with one copy); see the module
    docstring."""

    metadata = {
        "name": ENV_ID,
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 30,
    }

    config_class = TargetDetectionConfig
    task_class = Task
    agent_prefix = AGENT_PREFIX
    render_figsize = (6.4, 5.2)
    layout = staticmethod(observation_layout)

    # ------------------------------------------------------------------ spaces
    @functools.cached_property
    def state_space(self):
        return spaces.Box(-np.inf, np.inf, (self.task.state_dim,), np.float32)

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def tracker(self) -> LikelihoodRatioTracker:
        return self.task.trackers[0]

    @property
    def target_positions(self) -> np.ndarray:
        return self.task.target_xy[0].copy()

    @property
    def _targets(self):
        return self.task.targets[0]

    # ------------------------------------------------------------------ rendering
    def draw(self, ax):
        """Draw the state as in Fig. 4.4 on a matplotlib axis: the temperature map with its
        colour bar, each vehicle and its camera footprint, the targets (hidden from the agents),
        the captures, obstacles and, in quadrotor mode, the wind at the flight altitude."""
        from matplotlib.patches import Circle

        c = self.cfg
        T = -self.tracker.P
        ext = (-c.half_width, c.half_width, -c.half_width, c.half_width)
        image = ax.imshow(
            T.T, origin="lower", extent=ext, cmap="coolwarm", vmin=c.threshold, vmax=-c.threshold
        )
        bar = ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
        bar.set_label(
            f"temperature T = -log likelihood ratio (declared below T_0 = {c.threshold:g})"
        )
        for x, y, r in c.obstacles:
            ax.add_patch(Circle((x, y), r, color="k", alpha=0.5))
        if c.dynamics == "quadrotor" and c.wind is not None:
            g = np.linspace(-c.half_width, c.half_width, 9)[1:-1]
            X, Y = np.meshgrid(g, g, indexing="ij")
            pts = np.column_stack((X.ravel(), Y.ravel(), np.full(X.size, c.altitude)))
            w = self._fleet.wind_at(pts)
            arrows = ax.quiver(
                pts[:, 0],
                pts[:, 1],
                w[:, 0],
                w[:, 1],
                color="0.35",
                alpha=0.7,
                angles="xy",
                label="wind at flight altitude",
            )
            ax.quiverkey(arrows, 0.86, 1.035, 2.0, "2 m/s", labelpos="E", coordinates="axes")
        centres, radii = self.task._footprints()
        for (x, y), r in zip(centres[0], radii[0]):
            ax.add_patch(Circle((x, y), r, fill=False, ls="--", lw=0.8, color="darkred"))
        xy = self._fleet.xy
        ax.plot([], [], ls="--", lw=0.8, color="darkred", label="camera footprint")
        ax.scatter(
            xy[:, 0],
            xy[:, 1],
            s=40,
            facecolors="none",
            edgecolors="red",
            linewidths=1.5,
            label="vehicle",
        )
        t = self._targets.positions
        ax.scatter(t[:, 0], t[:, 1], marker="x", color="black", s=50, label="target (hidden)")
        captured = self.task.captured_xy[0]
        if captured:
            cx = np.asarray(captured)
            ax.scatter(
                cx[:, 0],
                cx[:, 1],
                marker="*",
                color="gold",
                edgecolors="black",
                s=90,
                linewidths=0.6,
                label="captured",
            )
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
        ax.set_title(
            f"t = {self.task.t[0] * c.dt:.2f} s, captures {self.task.totals[0, 0]}, "
            f"false {self.task.totals[0, 1]}",
            loc="left",
            fontsize=10,
        )


parallel_env, env = constructors(raw_env)
