"""``proximity_flight_v0``: reach a goal under hovering rotorcraft whose downwash is unseen.

Section 3.3 of the dissertation, as a team task: K upper quadrotors hover at ``upper_altitude``
(2.5 m, 3.3.3) at planar positions drawn per episode and hidden from the agents; N lower
quadrotors (the agents) at ``altitude`` (1.5 m, 3.3.3) must fly across the domain to their goals.
Every vehicle is the 6-DOF model in quadrotor mode of ``marl_sampling.fleet`` with mutual
downwash: the upper vehicles' rotor wakes (2.22)-(2.23) push the lower ones physically. Each
lower vehicle carries vertical airspeed probes and its own source-localisation posterior
(3.49)-(3.50) (``estimation.source_locator``), which its observation summarises.

| Agents      | ``quad_0`` ... ``quad_{N-1}``, the lower vehicles (N = ``n_vehicles``, default 3)  |
|-------------|----------------------------------------------------------------------------------|
| Action      | ``Box(-1, 1, (2,), float32)``: desired planar velocity / v_max; a norm above 1 is |
|             | clipped to 1 (the only clipping); NaN, inf or a wrong shape raise ``ValueError``; |
|             | actions of agents that have finished are ignored                                 |
| Observation | ``Box(-inf, inf, (D,), float32)``, D = 13 + k + c^2 + 3 M (192 by default); layout |
|             | below and in ``env.observation_layout``                                           |
| State       | ``Box(-inf, inf, (2 (K + 2 N) + 1,), float32)``: every vehicle's (x, y) (upper    |
|             | first) and every goal / half-width, then the elapsed fraction of the horizon     |
| Reward      | per agent, see below                                                             |
| Termination | an agent is done when it is within ``goal_radius`` (0.2 m) of its goal or has     |
|             | crashed (flip, ground, see ``fleet``); it leaves ``agents``. Truncation after     |
|             | ``horizon`` steps                                                                |
| Decision    | ``action_repeat`` = k steps of ``dt`` per ``step`` (default 1): the action held,   |
|             | the rewards summed; an agent that leaves during the hold is out of the rest      |

Observation of each agent, in order (``env.observation_layout`` gives the slices):

| slice          | content                                                                  |
|----------------|--------------------------------------------------------------------------|
| ``position``   | own (x, y) / half-width                                                  |
| ``velocity``   | own (xdot, ydot) / v_max                                                 |
| ``altitude``   | own z - ``altitude``, m (how far the downwash has pushed it)            |
| ``goal``       | goal - own (x, y), / half-width                                          |
| ``probes``     | the k (default 4) probe readings, vertical air velocity relative to the   |
|                | vehicle (z up) / ``jet_W0``                                              |
| ``locator``    | (MAP - own (x, y)) / half-width (2), posterior std of (x_s, y_s) /        |
|                | half-width (2), largest cell mass (1)                                    |
| ``posterior``  | c x c (default 13 x 13) crop of the posterior cell masses (each in [0, 1])|
|                | centred on the agent's grid cell (nearest, clipped to the grid), rows     |
|                | along +x; cells off the grid hold 0                                      |
| ``neighbours`` | the M (default 2) nearest other lower vehicles that have not crashed:     |
|                | relative (dx, dy) / half-width each, then M mask entries (1 real, 0 pad)  |
| ``time``       | elapsed fraction of the horizon                                          |

Reward of agent i per step (defaults):

* progress: ``progress_weight`` (1.0 per m) times the decrease of its planar distance to its
  goal over the step (a straight flight from start to goal earns about 5);
* downwash exposure: ``-exposure_cost`` (1.0 per (m/s) s) times dt times the mean, over its four
  hubs and its centre of mass, of the downward air speed of the other vehicles' wakes there
  (m/s); one second with one hub in a full wake 1 m below a hovering vehicle (11.3 m/s) costs
  2.3;
* collisions: ``-collision_cost`` (0.5) per other vehicle closer than ``safety_distance``
  (0.5 m, 3-D) at the end of the step;
* terminal: ``+goal_bonus`` (1.0) on reaching the goal, ``-crash_cost`` (10.0) on crashing.

Infos per agent and step: ``distance_to_goal`` (m), ``exposure`` (m/s, the mean above),
``collisions`` (this step), ``reached``, ``crashed``, ``locator_error`` (m, MAP to the nearest
upper vehicle: privileged, for evaluation only), and the team's figures: ``team_reached_fraction``
and ``team_crash_fraction`` of the lower vehicles so far, ``team_exposure`` (the per-vehicle
mean of the integrated downwash exposure, (m/s) s). With ``action_repeat`` = k a decision's infos
are its last step's (an agent that left during it: the step it left in): ``exposure`` and
``collisions`` are that step's, the ``team_*`` figures cover the episode so far
(``marl_sampling.envs.task`` has the hold's table).

Per step: commands -> fleet (upper vehicles held with zero commands at ``upper_altitude``, done
agents with zero commands) -> walls -> probes read the true wind (everything the fleet flies
in: gusts and every other vehicle's wake) plus N(0, ``probe_sigma``^2) noise -> each live
agent's locator: predict (2.1), update (3.50) -> rewards, done agents leave.

Locator (``SourceLocatorBank``): one posterior per agent over the upper vehicle's planar
position on a ``grid_n`` x ``grid_n`` grid (default 29 over [-2.1, 2.1] m: 0.15 m cells; the
upper vehicles are drawn in [-1.2, 1.2]^2 m), the known ``upper_altitude``, the jet (3.49) of
``JetDownwash`` with ``jet_W0``, ``jet_C``, ``jet_mu`` (its defaults: 2 m/s on the axis 1 m below,
half width 0.3 m), likelihood sigma ``locator_sigma`` and ``process_noise`` per step. Grid and
rate are chosen for speed (``eval/perf/proximity.py`` measures it, ``docs/speed-log.md`` has
the figures): the numba update (``SourceLocatorBank.step``) costs k (nx + ny) exponentials and
the predict a banded blur, per agent and step. Model error: the truth is four narrow rotor
streamtubes (radius 0.09 m, 11.3 m/s) at 0.21 m around the upper vehicle, which the jet
smooths; ``locator_sigma`` = 1 m/s (assumed) makes the filter tolerate it, and the process noise
(0.03 m per step, assumed) lets it recover. With K > 1 the single-source model is misspecified
(the posterior follows the source it last sensed).

Defaults otherwise assumed: domain [-3, 3]^2 m; starts at x = -2.5 m and goals at x = +2.5 m
(+-0.2 m), in evenly spaced, jittered lanes of y in [-2, 2] m (goals' lanes shuffled, so paths
may cross); v_max = 0.5 m/s; dt = 0.05 s (20 Hz; 200 Hz physics); horizon 600 steps (30 s);
probes 0.25 m out on the body axes, 0.1 m above the centre, noise 0.1 m/s; Dryden gusts of
intensity in ``gust_sigma_range`` = (0.1, 0.1) m/s (uniform per episode; a single value is not
drawn), their phases drawn per episode; the vehicles' controllers do not know the wind
(``compensation="none"``; the default 9 N rotor limit cannot hold a vehicle under a full
wake, see ``eval.reproduce.experiments.flight.proximity_flight``).

Batched: ``marl_sampling.make_vec("proximity_flight_v0", B, **config)`` steps B copies in one
call (``Task``, of which this env is the B = 1 case; ``envs.vector`` documents the arrays, the
seeds and the auto-reset); copy i reset with seed s replays this env's episode with seed s. An
agent that has left keeps its slot there: zeros for its observation, reward and infos from the
step after it terminated, ``terminated`` True, ``active`` False, until its copy's episode ends.

Randomness: ``reset(seed)`` seeds three independent streams (layout, sensor, wind). ``seed`` is
None or an integer >= 0 and ``options`` None or ``{}``; ``gust_sigma_range`` and ``jet_W0`` are
at most ``_validation.MAX_WIND_SPEED``; the estimated cost (``ProximityFlightConfig.cost``) is
capped.

Version history: v0, first release.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces
from numba import njit

from marl_sampling._validation import (
    MAX_WIND_SPEED,
    Cost,
    as_array,
    check_cost,
    check_magnitudes,
    documented_fields,
    finite_scalar,
    flag,
    int_at_least,
    neighbours,
    non_negative,
    odd_positive_int,
    one_of,
    positive,
    positive_int,
    range_pair,
    substeps,
    wind_speed,
)
from marl_sampling.dynamics.quadrotor import POINTS_PER_VEHICLE, sample_points
from marl_sampling.envs._common import (
    TaskParallelEnv,
    check_action_dict,
    check_can_step,
    constructors,
    layout_slices,
    planar_velocity,
    spawn_streams,
)
from marl_sampling.envs.task import copies_kept
from marl_sampling.estimation.source_locator import SourceLocatorBank
from marl_sampling.fleet import (
    COMPENSATION,
    FLEET_STACK_ARRAYS,
    Fleet,
    FleetConfig,
    FleetStack,
    config_with_overrides,
    confine,
)
from marl_sampling.wind.downwash import JetDownwash
from marl_sampling.wind.kernel import wind_batch
from marl_sampling.wind.turbulence import DrydenGusts

ENV_ID = "proximity_flight_v0"


@documented_fields
@dataclass(frozen=True)
class ProximityFlightConfig:
    """Configuration of ``proximity_flight_v0`` (see the module docstring for every default).
    Every field's own text is in the ``Fields`` section below."""

    n_vehicles: int = 3
    """N, the lower vehicles (agents ``quad_0`` ... ``quad_{N-1}``)."""
    n_upper: int = 1
    """K, the hovering upper vehicles whose downwash is the hazard."""
    half_width: float = 3.0
    """m; the domain is [-half_width, half_width]^2, walled."""
    altitude: float = 1.5
    """m, the lower vehicles' altitude."""
    upper_altitude: float = 2.5
    """m, the upper vehicles' altitude (above ``altitude``)."""
    upper_region: float = 1.2
    """m: the upper vehicles are drawn in [-r, r]^2 ..."""
    upper_separation: float = 1.0
    """m: ... at least this far apart."""
    start_x: float = 2.5
    """m: starts at x = -start_x, goals at x = +start_x."""
    start_jitter: float = 0.2
    """m, uniform about the starts' and goals' x."""
    lane_half_width: float = 2.0
    """m, the span in y of the starts' and goals' lanes."""
    max_speed: float = 0.5
    """v_max, m/s: the speed limit (an action of norm 1)."""
    dt: float = 0.05
    """s, the env step."""
    horizon: int = 600
    """steps per episode (30 s at the default dt)."""
    goal_radius: float = 0.2
    """m: within it of its goal an agent has reached it."""
    safety_distance: float = 0.5
    """m, 3-D: pairs of vehicles closer than this collide (``collision_cost``)."""
    probe_offsets: tuple = (
        (0.25, 0.0, 0.1),
        (-0.25, 0.0, 0.1),
        (0.0, 0.25, 0.1),
        (0.0, -0.25, 0.1),
    )
    """((x, y, z), ...) m, body frame: the air-velocity probes (at least one)."""
    probe_sigma: float = 0.1
    """m/s, the probes' noise std."""
    grid_n: int = 29
    """cells per side of the locator's grid (at least 2)."""
    grid_half_width: float = 2.1
    """m; the locator's grid spans [-w, w]^2."""
    locator_sigma: float = 1.0
    """m/s, the locator's likelihood sigma of (3.50)."""
    process_noise: float = 0.03
    """m per step, the locator's random-walk predict."""
    jet_W0: float = 4.0
    """m/s, the locator's jet (3.49): W0."""
    jet_C: float = 0.5
    """m, the locator's jet (3.49): C."""
    jet_mu: float = 0.16
    """Pa s, the locator's jet (3.49): the eddy viscosity mu."""
    crop: int = 13
    """c, the side (odd) of the crop of the locator's posterior in the observation."""
    n_neighbours: int = 2
    """M, the nearest other lower vehicles in the observation (at most max(N - 1, 16): slots
    beyond the others are padding)."""
    progress_weight: float = 1.0
    """reward per m of progress to the goal."""
    exposure_cost: float = 1.0
    """reward per (m/s) s of downwash exposure (subtracted)."""
    collision_cost: float = 0.5
    """reward per other vehicle closer than ``safety_distance`` (subtracted)."""
    crash_cost: float = 10.0
    """reward on crashing (subtracted)."""
    goal_bonus: float = 1.0
    """reward on reaching the goal."""
    gust_sigma_range: tuple = (0.1, 0.1)
    """(low, high) m/s: the Dryden gust intensity, uniform per episode (low == high: that value,
    no draw), as ``quadrotor_wind_v0``'s."""
    compensation: str = "none"
    """the controllers' wind estimate: one of ``fleet.COMPENSATION``."""
    fleet_overrides: dict = field(default_factory=dict, hash=False, compare=False)
    """further ``FleetConfig`` fields (physics_dt, gains, ...)."""
    action_repeat: int = 1
    """k, the decision interval: each action is held for k steps of ``dt`` (rewards summed,
    the last step's observation; ``envs.task``). 1: a decision every step."""

    def __post_init__(self):
        positive_int(self.action_repeat, "action_repeat")
        check_magnitudes(
            self, scales=("half_width", "max_speed", "grid_half_width", "locator_sigma", "jet_W0")
        )
        positive_int(self.n_vehicles, "n_vehicles")
        positive_int(self.n_upper, "n_upper")
        for name in ("half_width", "altitude", "max_speed", "dt", "goal_radius",
                     "safety_distance", "probe_sigma", "grid_half_width", "locator_sigma",
                     "lane_half_width", "start_x"):  # fmt: skip
            positive(getattr(self, name), name)
        for name in ("upper_region", "upper_separation", "start_jitter", "process_noise",
                     "progress_weight", "exposure_cost", "collision_cost", "crash_cost",
                     "goal_bonus"):  # fmt: skip
            non_negative(getattr(self, name), name)
        if finite_scalar(self.upper_altitude, "upper_altitude") <= self.altitude:
            raise ValueError(
                f"upper_altitude ({self.upper_altitude} m) must be above altitude "
                f"({self.altitude} m): the upper vehicles' downwash is the hazard"
            )
        if self.start_x + self.start_jitter > self.half_width:
            raise ValueError(
                f"start_x + start_jitter ({self.start_x + self.start_jitter} m) must lie inside "
                f"half_width ({self.half_width} m)"
            )
        if self.lane_half_width > self.half_width:
            raise ValueError(
                f"lane_half_width ({self.lane_half_width} m) must not exceed half_width "
                f"({self.half_width} m)"
            )
        if self.upper_region > self.half_width:
            raise ValueError(
                f"upper_region ({self.upper_region} m) must not exceed half_width "
                f"({self.half_width} m)"
            )
        probes = as_array(self.probe_offsets, "probe_offsets", (-1, 3))
        if len(probes) == 0:
            raise ValueError("probe_offsets must hold at least one probe")
        object.__setattr__(self, "probe_offsets", tuple(tuple(map(float, p)) for p in probes))
        positive_int(self.horizon, "horizon")
        int_at_least(self.grid_n, "grid_n", 2)
        odd_positive_int(self.crop, "crop")
        neighbours(self.n_neighbours, self.n_vehicles)
        for name in ("jet_W0", "jet_C", "jet_mu"):  # W0 > 0: the probes are observed / W0
            positive(getattr(self, name), name)
        wind_speed(self.jet_W0, "jet_W0")  # physical bounds (m/s)
        gusts = range_pair(
            self.gust_sigma_range, "gust_sigma_range", 0.0, MAX_WIND_SPEED,
            bound=" (MAX_WIND_SPEED)",
        )  # fmt: skip
        object.__setattr__(self, "gust_sigma_range", gusts)
        JetDownwash(W0=self.jet_W0, C=self.jet_C, mu=self.jet_mu)  # validates the jet
        one_of(self.compensation, "compensation", COMPENSATION)
        fleet = self.fleet_config()
        substeps(self.dt, fleet.physics_dt, "dt / physics_dt (fleet_overrides)")
        check_cost(self.cost())

    def fleet_config(self) -> FleetConfig:
        """The ``FleetConfig`` of the K + N vehicles, still air (the gusts are drawn per
        episode); ``ValueError`` naming ``fleet_overrides`` for a bad override."""
        return config_with_overrides(
            self.fleet_overrides,
            reserved=("wind",),  # the gusts are drawn per episode
            n_vehicles=self.n_upper + self.n_vehicles,
            max_speed=self.max_speed,
            altitude=self.altitude,
            dynamics="quadrotor",
            mutual_downwash=True,
            compensation=self.compensation,
            safety_distance=self.safety_distance,
        )

    def cost(self) -> Cost:
        """Estimated bytes and work per step of the env (``_validation.check_cost``): N
        posteriors of the G = grid_n^2 locator cells with the template's arrays and the two
        (grid_n, grid_n) blur operators, the observations (N x D), the trail (N x horizon);
        per step each live posterior's update (k probes) and banded blur (at most grid_n wide),
        the crops and neighbours, and the K + N vehicles' RK4 substeps in each other's wakes."""
        N, K, n, c = self.n_vehicles, self.n_upper, self.grid_n, self.crop
        G = n * n
        probes = len(self.probe_offsets)
        D = 12 + probes + c * c + 3 * self.n_neighbours
        band = n if self.process_noise > 0 else 1
        size = 8 * G * (2 * N + 8) + 4 * 2 * N * D + 16 * N * (self.horizon + 1)
        sub = substeps(self.dt, self.fleet_config().physics_dt, "dt / physics_dt")
        work = N * G * (3 * probes + 2 * band) + N * (D + N) + sub * (K + N) * (2000 + 80 * (K + N))
        fields = {"n_vehicles": N, "n_upper": K, "grid_n": n, "crop": c}
        return Cost(size, work, fields)

    @property
    def grid_start(self) -> float:
        """m, the first grid coordinate of the locator (both axes)."""
        return -self.grid_half_width

    @property
    def grid_spacing(self) -> float:
        """m, the locator's cell size."""
        return 2.0 * self.grid_half_width / (self.grid_n - 1)

    @property
    def bounds(self) -> tuple:
        h = self.half_width
        return (-h, h, -h, h)


def observation_layout(cfg: ProximityFlightConfig) -> dict:
    """Slices of the flat observation vector (see the module docstring)."""
    parts = [
        ("position", 2),
        ("velocity", 2),
        ("altitude", 1),
        ("goal", 2),
        ("probes", len(cfg.probe_offsets)),
        ("locator", 5),
        ("posterior", cfg.crop * cfg.crop),
        ("neighbours", 3 * cfg.n_neighbours),
        ("time", 1),
    ]
    return layout_slices(parts)


def _lanes(rng, n: int, half: float) -> np.ndarray:
    """n lane centres evenly spread over [-half, half], each jittered by up to a quarter lane."""
    width = 2.0 * half / n
    centres = -half + (np.arange(n) + 0.5) * width
    return centres + rng.uniform(-0.25 * width, 0.25 * width, n)


@njit(cache=True)
def build_observations(
    low, goals, readings, prob, maps, gx, gy, crop, crashed, M, inv_half, inv_vmax, altitude,
    inv_w0, time_frac, starts, out,
):  # fmt: skip
    """Fill out (N, D) with every agent's observation (layout of ``observation_layout``).

    low (N, 12) the agents' states; goals (N, 2) m; readings (N, k) m/s; prob (N, nx * ny) the
    posteriors; maps (N, 2) their MAP points (m); gx, gy the grid (uniform); crashed (N,);
    starts the start index of each slice, in ``observation_layout`` order. One kernel because
    the NumPy version costs a third of a step (its twin is ``tests/twins/proximity_flight.py``).
    """
    n = low.shape[0]
    nx, ny = gx.size, gy.size
    x0, y0 = gx[0], gy[0]
    dx = (gx[-1] - gx[0]) / (nx - 1)
    dy = (gy[-1] - gy[0]) / (ny - 1)
    half = crop // 2
    k = readings.shape[1]
    p_pos, p_vel, p_alt, p_goal, p_probe, p_loc, p_post, p_nb, p_time = (
        starts[0], starts[1], starts[2], starts[3], starts[4], starts[5], starts[6], starts[7],
        starts[8],
    )  # fmt: skip
    dist = np.empty(n)
    for i in range(n):
        o = out[i]
        o[p_pos] = low[i, 0] * inv_half
        o[p_pos + 1] = low[i, 1] * inv_half
        o[p_vel] = low[i, 3] * inv_vmax
        o[p_vel + 1] = low[i, 4] * inv_vmax
        o[p_alt] = low[i, 2] - altitude
        o[p_goal] = (goals[i, 0] - low[i, 0]) * inv_half
        o[p_goal + 1] = (goals[i, 1] - low[i, 1]) * inv_half
        for q in range(k):
            o[p_probe + q] = readings[i, q] * inv_w0
        # locator summary: MAP, marginal std, largest mass
        mx = 0.0
        my = 0.0
        sx = 0.0
        sy = 0.0
        top = 0.0
        for a in range(nx):
            for b in range(ny):
                w = prob[i, a * ny + b]
                mx += w * gx[a]
                my += w * gy[b]
                sx += w * gx[a] * gx[a]
                sy += w * gy[b] * gy[b]
                if w > top:
                    top = w
        o[p_loc] = (maps[i, 0] - low[i, 0]) * inv_half
        o[p_loc + 1] = (maps[i, 1] - low[i, 1]) * inv_half
        o[p_loc + 2] = math.sqrt(max(sx - mx * mx, 0.0)) * inv_half
        o[p_loc + 3] = math.sqrt(max(sy - my * my, 0.0)) * inv_half
        o[p_loc + 4] = top
        # the crop about the agent's cell (nearest, clipped to the grid); 0 off the grid
        ci = min(max(int(np.rint((low[i, 0] - x0) / dx)), 0), nx - 1)
        cj = min(max(int(np.rint((low[i, 1] - y0) / dy)), 0), ny - 1)
        c = p_post
        for a in range(ci - half, ci + half + 1):
            for b in range(cj - half, cj + half + 1):
                if 0 <= a < nx and 0 <= b < ny:
                    o[c] = prob[i, a * ny + b]
                else:
                    o[c] = 0.0
                c += 1
        # the M nearest other agents that have not crashed
        for q in range(3 * M):
            o[p_nb + q] = 0.0
        for j in range(n):
            ex = low[j, 0] - low[i, 0]
            ey = low[j, 1] - low[i, 1]
            dist[j] = ex * ex + ey * ey if (j != i and not crashed[j]) else np.inf
        for q in range(min(M, n)):
            # the q-th of a stable sort by distance (agent i's own inf ends the finite ones
            # before any NaN): the first nearest finite one not yet taken (then set to inf)
            j = -1
            best = np.inf
            for m in range(n):
                if dist[m] < best:
                    j = m
                    best = dist[m]
            if j < 0:
                break
            dist[j] = np.inf
            o[p_nb + 2 * q] = (low[j, 0] - low[i, 0]) * inv_half
            o[p_nb + 2 * q + 1] = (low[j, 1] - low[i, 1]) * inv_half
            o[p_nb + 2 * M + q] = 1.0
        o[p_time] = time_frac


@njit(cache=True)
def observations_batch(
    states, K, goals, readings, prob, maps, gx, gy, crop, crashed, M, inv_half, inv_vmax,
    altitude, inv_w0, time_frac, starts, out,
):  # fmt: skip
    """``build_observations`` for each of B copies: states (B, K + N, 12) of every vehicle (the
    K upper ones first), goals (B, N, 2), readings (B, N, k), prob (B N, nx ny) and maps
    (B N, 2) the bank's rows (copy b's agents at rows b N ... b N + N - 1), crashed (B, K + N),
    time_frac (B,), out (B, N, D)."""
    N = goals.shape[1]
    for b in range(states.shape[0]):
        rows = slice(b * N, (b + 1) * N)
        build_observations(
            states[b, K:], goals[b], readings[b], prob[rows], maps[rows], gx, gy, crop,
            crashed[b, K:], M, inv_half, inv_vmax, altitude, inv_w0, time_frac[b], starts, out[b],
        )  # fmt: skip


@njit(cache=True)
def winds_batch(codes, offsets, wparams, start, points, owners, t, out):
    """``Fleet.wind_at`` of each of B copies in one call: copy b's wind parameters
    ``wparams[b]`` (layout ``codes``, ``offsets``), its points (P, 3) m ``points[b]``, each
    riding on vehicle ``owners[p]`` (its own wake left out), at its time ``t[b]`` s, into
    ``out[b]``. ``start`` > 0: the mutual downwash alone (the last component, whose parameters
    begin at ``start``; ``downwash_only``)."""
    if start > 0:
        off = np.array([0, wparams.shape[1] - start], np.int64)
        last = codes[codes.size - 1 :]
        for b in range(points.shape[0]):
            wind_batch(last, off, wparams[b, start:], points[b], owners, t[b], out[b])
    else:
        for b in range(points.shape[0]):
            wind_batch(codes, offsets, wparams[b], points[b], owners, t[b], out[b])


@njit(cache=True)
def collision_counts(states, distance, out):
    """out (B, V) int64: how many other vehicles of its copy each vehicle of states (B, V, 12)
    is closer to than ``distance`` (3-D; ``Fleet.collisions``' pairs, counted per vehicle)."""
    d2 = distance * distance
    for b in range(states.shape[0]):
        s = states[b]
        n = s.shape[0]
        for i in range(n):
            out[b, i] = 0
        for i in range(n):
            for j in range(i + 1, n):
                dx = s[i, 0] - s[j, 0]
                dy = s[i, 1] - s[j, 1]
                dz = s[i, 2] - s[j, 2]
                if dx * dx + dy * dy + dz * dz < d2:
                    out[b, i] += 1
                    out[b, j] += 1


def _draw_upper(c: ProximityFlightConfig, rng) -> np.ndarray:
    """(K, 2) m, the upper vehicles' planar positions: uniform in the region, at least
    ``upper_separation`` apart (rejection, 1000 tries)."""
    pts = []
    for _ in range(1000):
        p = rng.uniform(-c.upper_region, c.upper_region, 2)
        if all(np.hypot(*(p - q)) >= c.upper_separation for q in pts):
            pts.append(p)
            if len(pts) == c.n_upper:
                return np.array(pts)
    raise ValueError(
        f"cannot place n_upper = {c.n_upper} vehicles {c.upper_separation} m apart in "
        f"[-{c.upper_region}, {c.upper_region}]^2 m"
    )


class Task:
    """``proximity_flight_v0`` over B copies: the one implementation of its step.

    The PettingZoo env (``raw_env``) is this task with B = 1, and ``marl_sampling.make_vec``
    wraps it for B copies (``envs.vector.TeamVectorEnv``). The task owns every copy's world
    parts on stacked arrays: the K + N vehicles of each copy (B, K + N, 12), with their
    controller integrators, rotor forces, crash flags and wind parameters (a ``fleet.FleetStack``;
    each copy's ``CopyFleet`` views its rows; the gusts are drawn per episode), one
    ``SourceLocatorBank`` of
    B N posteriors (copy b's agents at rows b N ... b N + N - 1), goals, probe readings and
    scores. A step runs the fleets of all copies in one numba call
    (``FleetStack.advance``), the probes' and hubs' winds in one call each
    (``winds_batch``), the bank's predict and update in one (``SourceLocatorBank.step``), and
    the observations in one (``observations_batch``); only the generators' draws (a
    standard-normal draw per copy, into a buffer kept from the reset) and the fleets' clocks go
    copy by copy.

    Agents that leave (goal reached, crashed) keep their slot: ``active`` (B, N) turns False
    after the step in which they terminated, their commands are zero, their posterior frozen,
    and from the next step on their observation and infos read zeros (``envs.vector``'s black
    death).
    """

    obs_bound = np.inf  # the observations are unbounded (``BatchedTask``)

    def __init__(self, cfg: ProximityFlightConfig, num_envs: int, threaded: bool = False):
        """``threaded``: the fleets' substeps and the bank's predict and update (nine tenths of a
        step) spread the copies over numba's threads (``numba.set_num_threads``); the same
        episodes at any thread count."""
        self.threaded = flag(threaded, "threaded")
        c = self.cfg = cfg
        B, K, N = num_envs, c.n_upper, c.n_vehicles
        V, k = K + N, len(c.probe_offsets)
        self.num_envs = B
        self.possible_agents = [f"quad_{i}" for i in range(N)]
        self.observation_layout = observation_layout(c)
        self.obs_dim = max(sl.stop for sl in self.observation_layout.values())
        self.act_dim = 2
        self.state_dim = 2 * (K + 2 * N) + 1
        self._starts = np.array([sl.start for sl in self.observation_layout.values()], np.int64)
        grid = c.grid_start + c.grid_spacing * np.arange(c.grid_n)
        self.bank = SourceLocatorBank(
            B * N,
            grid,
            grid,
            c.upper_altitude,
            c.probe_offsets,
            sigma=c.locator_sigma,
            jet=JetDownwash(W0=c.jet_W0, C=c.jet_C, mu=c.jet_mu),
            process_noise=c.process_noise,
            threaded=self.threaded,
        )
        self._fleet_cfg = c.fleet_config()
        # the wind layout every copy shares (Dryden gusts, then the mutual downwash); each
        # episode draws its own gusts' parameters into it
        self.stack = FleetStack(
            dataclasses.replace(self._fleet_cfg, wind=DrydenGusts()), B, threaded=self.threaded
        )
        self.vehicles, self.crashed, self.fleets = (
            self.stack.vehicles, self.stack.crashed, self.stack.fleets
        )  # fmt: skip
        self._codes, self._offsets = self.stack.codes, self.stack.offsets
        self._wparams, self._dw_start, self._qp = (
            self.stack.wparams, self.stack.dw_start, self.stack.params
        )  # fmt: skip
        self.altitudes = np.concatenate((np.full(K, c.upper_altitude), np.full(N, c.altitude)))
        self._owners_probe = np.repeat(np.arange(K, V), k)
        self._owners_body = np.repeat(np.arange(K, V), POINTS_PER_VEHICLE)
        self.goals = np.zeros((B, N, 2))
        self.distance = np.zeros((B, N))
        self.readings = np.zeros((B, N, k))
        self.maps = np.zeros((B * N, 2))
        self.exposure = np.zeros((B, N))
        self.collisions = np.zeros((B, N), np.int64)
        self.reached = np.zeros((B, N), np.bool_)
        self.ever_reached = np.zeros((B, N), np.bool_)
        self.exposure_total = np.zeros(B)
        self.t = np.zeros(B, np.int64)
        self.active = np.zeros((B, N), np.bool_)
        self._shown = np.zeros((B, N), np.bool_)  # observed and reported at the last step
        self.live = np.zeros((B, N), np.bool_)  # neither reached nor crashed (the truncation
        # ends ``active``, not this)
        self._counts = np.zeros((B, V), np.int64)
        self.rngs: list = [None] * B
        self._draws: list = [None] * B  # each copy's sensor stream's standard_normal
        self._noise = np.zeros((B, N, k))  # the probes' noise of the last _sense
        self.trail: list = []  # copy 0's agents' (x, y) per step, kept for rendering when B = 1

    # ------------------------------------------------------------------ episodes
    def reset_copy(self, i: int, seed=None) -> None:
        """Start copy i's next episode; ``seed`` None continues its generators."""
        c = self.cfg
        if seed is not None or self.rngs[i] is None:
            self.rngs[i] = spawn_streams(seed, ("layout", "sensor", "wind"))
        rngs = self.rngs[i]
        self._draws[i] = rngs["sensor"].standard_normal
        rng = rngs["layout"]
        N = c.n_vehicles
        upper = _draw_upper(c, rng)
        starts = np.column_stack(
            (
                -c.start_x + rng.uniform(-c.start_jitter, c.start_jitter, N),
                _lanes(rng, N, c.lane_half_width),
            )
        )
        goals = np.column_stack(
            (
                c.start_x + rng.uniform(-c.start_jitter, c.start_jitter, N),
                rng.permutation(_lanes(rng, N, c.lane_half_width)),
            )
        )
        low, high = c.gust_sigma_range  # no draw for a single value: the same episodes
        sigma = low if low == high else rngs["wind"].uniform(low, high)
        gusts = DrydenGusts.from_rng(rngs["wind"], sigma=sigma)
        fleet = self.stack.start(i, dataclasses.replace(self._fleet_cfg, wind=gusts))
        fleet.reset(np.column_stack((np.vstack((upper, starts)), self.altitudes)))
        self.goals[i] = goals
        self.active[i] = True
        self._shown[i] = True
        self.live[i] = True
        self.t[i] = 0
        self.bank.reset(slice(i * N, (i + 1) * N))
        self.distance[i] = np.hypot(*(starts - goals).T)
        self.exposure[i] = 0.0
        self.collisions[i] = 0
        self.reached[i] = False
        self.ever_reached[i] = False
        self.exposure_total[i] = 0.0
        if self.num_envs == 1:
            self.trail = [self.vehicles[0, c.n_upper :, :2].copy()]
        self._sense(i, i + 1, self.active[i : i + 1], self.stack.times(i, i + 1))

    def _sense(self, lo: int, hi: int, live: np.ndarray, times: np.ndarray) -> None:
        """Copies lo ... hi - 1 at their fleets' ``times``: every lower vehicle's probe readings
        (the true wind plus noise), and the update of the ``live`` (hi - lo, N) agents'
        locators."""
        c = self.cfg
        K, N, k = c.n_upper, c.n_vehicles, len(c.probe_offsets)
        low = self.vehicles[lo:hi, K:]
        n = hi - lo
        rows = slice(lo * N, hi * N)
        probes = self.bank.probe_positions(
            low[:, :, :3].reshape(-1, 3), low[:, :, 6:9].reshape(-1, 3), rows, check=False
        )
        wind = np.empty((n, N * k, 3))
        winds_batch(
            self._codes, self._offsets, self._wparams[lo:hi], 0, probes.reshape(n, N * k, 3),
            self._owners_probe, times, wind,
        )  # fmt: skip
        # each copy's N(0, sigma^2) draws, (N, k), as ``Generator.normal(0, sigma, (N, k))``
        # has them (loc + scale z, with 0 + so that the sign of a zero is normal's), into one
        # buffer
        noise = self._noise[lo:hi]
        for draw, row in zip(self._draws[lo:hi], noise):
            draw(out=row)
        noise *= c.probe_sigma
        noise += 0.0
        w = wind[:, :, 2].reshape(n, N, k) + noise
        self.readings[lo:hi] = w - low[:, :, 5:6]  # a probe on a climbing vehicle reads w - zdot
        mask = live.reshape(-1)
        self.bank.step(probes, w.reshape(-1, k), mask, rows, check=False)  # predict, update
        self.maps[rows] = self.bank.map(rows)

    def step(self, actions: np.ndarray, live: np.ndarray | None = None):
        """One step of the copies of ``live`` (B,) bool (None: every copy); actions (B, N, 2)
        float64, checked finite (fractions of v_max; those of inactive agents are ignored).
        Returns rewards (B, N), terminated, truncated (B, N). A copy outside ``live`` is left
        as it was (``BatchedTask``): the kernels run over every copy, and
        ``task.copies_kept`` puts its rows, its posteriors and its generators back."""
        if live is None or live.all():
            return self._step(actions)
        N = self.cfg.n_vehicles
        kept = [(self, name, 1) for name in self._COPY_ARRAYS]
        kept += [(self.stack, name, 1) for name in FLEET_STACK_ARRAYS]
        kept += [(self, "maps", N), (self.bank, "log_post", N), (self.bank, "prob", N)]
        with copies_kept(~live, kept, self.rngs, [(self.fleets, "time"), (self.fleets, "wind")]):
            return self._step(actions)

    #: the arrays of a copy's state (row b) that a step writes (``step``'s ``live``)
    _COPY_ARRAYS = ("distance", "readings", "exposure", "collisions", "reached",
                    "ever_reached", "exposure_total", "t", "active", "_shown", "live", "_counts",
                    "_noise")  # fmt: skip

    def _step(self, actions: np.ndarray):
        c = self.cfg
        B, N = self.active.shape
        K = c.n_upper
        was = self.active.copy()
        cmd = np.zeros((B, K + N, 2))
        cmd[:, K:] = planar_velocity(np.where(was[:, :, None], actions, 0.0), c.max_speed)
        times = self.stack.advance(cmd, c.dt, self.altitudes)  # Fleet.advance, every copy
        confine(self.vehicles, c.bounds)
        self._sense(0, B, was, times)
        self.t += 1
        low = self.vehicles[:, K:]
        # progress
        dist = np.hypot(low[:, :, 0] - self.goals[:, :, 0], low[:, :, 1] - self.goals[:, :, 1])
        progress = self.distance - dist
        self.distance = dist
        # exposure: the others' downwash at the hubs and the centre of mass
        P = POINTS_PER_VEHICLE
        pts = np.empty((B * N * P, 3))
        sample_points(np.ascontiguousarray(low).reshape(-1, 12), self._qp, pts)
        dw = np.zeros((B, N * P, 3))
        if self._dw_start >= 0:
            winds_batch(
                self._codes, self._offsets, self._wparams, self._dw_start,
                pts.reshape(B, N * P, 3), self._owners_body, times, dw,
            )  # fmt: skip
        # the mean over the P points (ndarray.mean's sum and division, without its overhead)
        exposure = np.add.reduce(np.maximum(-dw[:, :, 2], 0.0).reshape(B, N, P), axis=2) / P
        # collisions with any other vehicle
        collision_counts(self.vehicles, self._fleet_cfg.safety_distance, self._counts)
        collisions = self._counts[:, K:].copy()
        crashed = self.crashed[:, K:]
        reached = (dist <= c.goal_radius) & ~crashed
        reward = (
            c.progress_weight * progress
            - c.exposure_cost * c.dt * exposure
            - c.collision_cost * collisions
            + c.goal_bonus * reached
            - c.crash_cost * crashed
        )
        self.exposure, self.collisions, self.reached = exposure, collisions, reached
        self.ever_reached |= reached
        self.exposure_total += c.dt * exposure.sum(axis=1) / N
        truncated = np.repeat((self.t >= c.horizon)[:, None], N, axis=1)
        done = reached | crashed
        self._shown = was
        self.live &= ~done
        self.active = was & ~done & ~truncated
        if self.num_envs == 1:
            self.trail.append(low[0, :, :2].copy())
        return np.where(was, reward, 0.0), done | ~was, truncated & was & ~done

    # ------------------------------------------------------------------ outputs
    def observations(self) -> np.ndarray:
        """(B, N, D) float32, the module docstring's layout; zeros for agents that had left
        before the last step."""
        c = self.cfg
        gx, gy = self.bank.axes
        out = np.empty((self.num_envs, c.n_vehicles, self.obs_dim), dtype=np.float32)
        observations_batch(
            self.vehicles, c.n_upper, self.goals, self.readings, self.bank.prob, self.maps,
            gx, gy, c.crop, self.crashed, c.n_neighbours, 1.0 / c.half_width, 1.0 / c.max_speed,
            c.altitude, 1.0 / c.jet_W0, self.t / c.horizon, self._starts, out,
        )  # fmt: skip
        if not self._shown.all():
            out[~self._shown] = 0.0
        return out

    def infos(self) -> dict:
        """Per-agent infos (the module docstring's keys) as (B, N) arrays; zeros for agents
        that had left before the last step."""
        c = self.cfg
        B, N = self.active.shape
        K = c.n_upper
        up = self.vehicles[:, None, :K, :2]  # (B, 1, K, 2)
        est = self.maps.reshape(B, N, 1, 2)
        error = np.hypot(up[..., 0] - est[..., 0], up[..., 1] - est[..., 1]).min(axis=2)
        crashed = self.crashed[:, K:]
        team = {  # the fractions as ndarray.mean computes them: a float64 sum, divided by N
            "team_reached_fraction": np.add.reduce(self.ever_reached, 1, np.float64) / N,
            "team_crash_fraction": np.add.reduce(crashed, 1, np.float64) / N,
            "team_exposure": self.exposure_total,
        }
        values = {
            "distance_to_goal": self.distance.copy(),
            "exposure": self.exposure.copy(),
            "collisions": self.collisions.copy(),
            "reached": self.reached.copy(),
            "crashed": crashed.copy(),
            "locator_error": error,
            **{k: np.repeat(v[:, None], N, axis=1) for k, v in team.items()},
        }
        hidden = ~self._shown
        if hidden.any():
            for v in values.values():
                v[hidden] = 0
        return values

    def state(self) -> np.ndarray:
        """(B, S) float32: every vehicle's (x, y) (upper first) and every goal / half-width,
        then the elapsed fraction of the horizon."""
        c = self.cfg
        B = self.num_envs
        return np.concatenate(
            (
                self.vehicles[:, :, :2].reshape(B, -1) / c.half_width,
                self.goals.reshape(B, -1) / c.half_width,
                (self.t / c.horizon)[:, None],
            ),
            axis=1,
        ).astype(np.float32)


class raw_env(TaskParallelEnv):  # noqa: N801 - PettingZoo's naming convention
    """The ``proximity_flight_v0`` ParallelEnv (``Task`` with one copy); see the module
    docstring."""

    metadata = {
        "name": ENV_ID,
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 20,
    }

    config_class = ProximityFlightConfig
    task_class = Task
    agent_prefix = "quad"
    render_figsize = (6.8, 5.4)
    layout = staticmethod(observation_layout)

    # ------------------------------------------------------------------ spaces
    @functools.cached_property
    def state_space(self):
        return spaces.Box(-np.inf, np.inf, (self.task.state_dim,), np.float32)

    def step(self, actions):
        check_can_step(self._started, not self.agents)
        check_action_dict(actions)
        finished = set(self.possible_agents) - set(self.agents)
        if finished & set(actions):  # the last observations of finished agents may be acted on
            actions = {a: v for a, v in actions.items() if a not in finished}
        return super().step(actions)

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def fleet(self) -> Fleet:
        """The ``Fleet`` of the K + N vehicles (upper first), rebuilt at every reset."""
        return self.task.fleets[0]

    @property
    def locators(self) -> SourceLocatorBank:
        return self.task.bank

    @property
    def goals(self) -> np.ndarray:
        """(N, 2) m, the agents' goals (a view of the task's)."""
        return self.task.goals[0]

    @property
    def upper_positions(self) -> np.ndarray:
        """(K, 2) m, where the upper vehicles are now (hidden from the agents)."""
        return self.task.vehicles[0, : self.cfg.n_upper, :2].copy()

    @property
    def _readings(self) -> np.ndarray:
        return self.task.readings[0]

    @property
    def _t(self) -> int:
        return int(self.task.t[0])

    @property
    def _altitudes(self) -> np.ndarray:
        return self.task.altitudes

    def _observations(self, agents) -> dict:
        obs = self.task.observations()[0]
        return {a: obs[self._index[a]] for a in agents}

    # ------------------------------------------------------------------ rendering
    def draw(self, ax):
        """The domain from above: the summed posteriors of the live agents (colormap), the upper
        vehicles (black x) and their rotor wakes at the agents' altitude, the agents (circles,
        red once crashed), their goals (x) and trails."""
        c = self.cfg
        K = c.n_upper
        task = self.task
        fleet = self.fleet
        g0, g1 = c.grid_start, -c.grid_start
        d = 0.5 * c.grid_spacing
        post = task.bank.posterior()
        live = task.live[0] if task.live[0].any() else np.ones(c.n_vehicles, np.bool_)
        image = ax.imshow(
            post[live].sum(axis=0).T,
            origin="lower",
            extent=(g0 - d, g1 + d, g0 - d, g1 + d),
            cmap="viridis",
        )
        bar = ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
        bar.set_label("source-locator posteriors of the live agents, summed")
        from matplotlib.patches import Circle

        R = fleet.config.quadrotor
        ax.plot([], [], "kx", ms=9, mew=2, label="upper vehicle (hidden), its rotor wakes")
        ax.plot([], [], "o", mfc="none", color="C0", ms=9, mew=2, label="agent (red: crashed)")
        ax.plot([], [], "x", color="C0", ms=9, mew=2, label="agent's goal")
        for x, y in fleet.state[:K, :2]:
            ax.plot(x, y, "kx", ms=9, mew=2)
            for ox, oy in ((R.arm_length, 0), (-R.arm_length, 0), (0, R.arm_length),
                           (0, -R.arm_length)):  # fmt: skip
                ax.add_patch(Circle((x + ox, y + oy), R.rotor_radius / math.sqrt(2.0),
                                    fill=False, color="w", lw=1))  # fmt: skip
        trail = np.array(task.trail)
        for i in range(c.n_vehicles):
            color = f"C{i % 10}"
            ax.plot(trail[:, i, 0], trail[:, i, 1], "-", color=color, lw=1)
            xy = fleet.state[K + i, :2]
            edge = "red" if fleet.crashed[K + i] else color
            ax.add_patch(Circle(xy, 0.2, fill=False, color=edge, lw=2))
            ax.plot(*self.goals[i], "x", color=color, ms=9, mew=2)
        h = c.half_width
        ax.set_xlim(-h, h)
        ax.set_ylim(-h, h)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
        ax.set_title(
            f"t = {self._t * c.dt:.2f} s, {len(self.agents)} agents flying", loc="left", fontsize=10
        )


parallel_env, env = constructors(raw_env)
