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
vehicles' frames (default weight 0).

Infos per agent and step: ``captures``, ``false_declarations``, ``collisions`` (this step),
``total_captures``, ``total_false_declarations``, ``coverage`` (fraction of cells seen at least
once), ``crashed`` (quadrotor mode).

Per step (``step``): commands -> fleet (kinematic or 6-DOF in wind) -> targets move -> camera
frame (P_d, P_f, bounding-box noise) -> LRT update (4.4) scaled by 1/N and normalised -> declare
targets below T_0 (capture if a true target is within ``capture_radius``, else false; a captured
target is replaced by a new one at a uniform place, as in Fig. 4.4) -> LRT predict (ADI, 4.2.2).

Defaults are those of Fig. 4.3: N = 10, M = 3, alpha = 0.5 m^2/s, T_0 = -15, v_max = 0.3 m/s,
P_d = 0.95, P_f = 0.10, n = 50, Omega = [-5, 5]^2 m (dx = 10/n, DESIGN.md), dt = 0.03 s. The table
is silent on (assumed): rho_target = 0.5 m (DESIGN.md), altitude 1 m and a 35 degree half field
of view (footprint radius 0.70 m), capture radius 0.5 m, ignore zones of 0.5 m for 10 s (4.4.1),
bounding-box noise 0.05 m, horizon 3000 steps (90 s: about one coverage of the domain by the
physics-inspired search), safety distance 0.3 m. The
Lennard-Jones parameters of Fig. 4.3 belong to the ``physics_inspired`` baseline.

Randomness: ``reset(seed)`` seeds four independent streams (layout, targets, sensor, wind).

Version history: v0, first release.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces
from numba import njit

from marl_sampling._validation import (
    check_magnitudes,
    finite_scalar,
    flag,
    non_negative,
    positive,
    positive_int,
    substeps,
)
from marl_sampling.camera import footprints, observe
from marl_sampling.envs._common import (
    TeamParallelEnv,
    constructors,
    layout_slices,
    spawn_streams,
    velocity_commands,
)
from marl_sampling.estimation.lrt import (
    LikelihoodRatioTracker,
    expected_information_gain,
    sensitivity,
    sensor_responses,
)
from marl_sampling.fleet import Fleet, FleetConfig, config_with_overrides
from marl_sampling.targets import KINDS, make_targets
from marl_sampling.wind import from_spec as wind_from_spec
from marl_sampling.wind.base import spec_of

ENV_ID = "target_detection_v0"


@dataclass(frozen=True)
class TargetDetectionConfig:
    """Configuration of ``target_detection_v0`` (units in the names' docs; see module docstring).

    n_vehicles N; n_targets M present at once; diffusivity alpha (m^2/s) of the random-walk
    targets and of the tracker's predict step; threshold T_0; max_speed v_max (m/s); p_detect,
    p_false; grid_n n; half_width (m) of Omega = [-half_width, half_width]^2; dt (s);
    rho_target (m); altitude (m); fov_half_angle (rad); capture_radius, ignore_radius (m);
    ignore_time (s); bbox_noise (m, std); horizon (steps); crop k (odd); n_neighbours K;
    false_declaration_cost, collision_cost, safety_distance (m), info_gain_weight;
    target_motion in ``random_walk``, ``static``, ``rolling``; obstacles ((x, y, r), m) for
    rolling targets; dynamics ``kinematic`` or ``quadrotor``; wind (a ``marl_sampling.wind``
    field or a spec for ``marl_sampling.wind.from_spec``, quadrotor mode); mutual_downwash
    (quadrotor mode).
    """

    n_vehicles: int = 10
    n_targets: int = 3
    diffusivity: float = 0.5
    threshold: float = -15.0
    max_speed: float = 0.3
    p_detect: float = 0.95
    p_false: float = 0.10
    grid_n: int = 50
    half_width: float = 5.0
    dt: float = 0.03
    rho_target: float = 0.5
    altitude: float = 1.0
    fov_half_angle: float = math.radians(35.0)
    capture_radius: float = 0.5
    ignore_radius: float = 0.5
    ignore_time: float = 10.0
    bbox_noise: float = 0.05
    horizon: int = 3000
    crop: int = 11
    n_neighbours: int = 3
    false_declaration_cost: float = 1.0
    collision_cost: float = 0.1
    safety_distance: float = 0.3
    info_gain_weight: float = 0.0
    target_motion: str = "random_walk"
    obstacles: tuple = ()
    dynamics: str = "kinematic"
    wind: object = None
    mutual_downwash: bool = True
    fleet_overrides: dict = field(default_factory=dict, hash=False, compare=False)

    def __post_init__(self):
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
        if positive_int(self.grid_n, "grid_n") < 3:
            raise ValueError(f"grid_n must be at least 3, got {self.grid_n}")
        positive(self.half_width, "half_width")
        positive(self.dt, "dt")
        positive(self.rho_target, "rho_target")
        positive(self.altitude, "altitude")
        a = finite_scalar(self.fov_half_angle, "fov_half_angle")
        if not 0.0 < a < math.pi / 2:
            raise ValueError(f"fov_half_angle must be in (0, pi/2) rad, got {a}")
        if self.rho_target > self.footprint_radius:
            raise ValueError(
                f"rho_target ({self.rho_target} m) is larger than the camera footprint radius "
                f"({self.footprint_radius:.3f} m = altitude * tan(fov_half_angle))"
            )
        for name in ("capture_radius", "ignore_radius", "ignore_time", "safety_distance"):
            positive(getattr(self, name), name)
        non_negative(self.bbox_noise, "bbox_noise")
        positive_int(self.horizon, "horizon")
        if positive_int(self.crop, "crop") % 2 == 0:
            raise ValueError(f"crop must be odd (centred on the agent's cell), got {self.crop}")
        if (
            isinstance(self.n_neighbours, bool)
            or not isinstance(self.n_neighbours, int)
            or (self.n_neighbours < 0)
        ):
            raise ValueError(
                f"n_neighbours must be a non-negative integer, got {self.n_neighbours}"
            )
        for name in ("false_declaration_cost", "collision_cost", "info_gain_weight"):
            non_negative(getattr(self, name), name)
        if self.target_motion not in KINDS:
            raise ValueError(f"target_motion must be one of {KINDS}, got {self.target_motion!r}")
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
        if self.dynamics not in ("kinematic", "quadrotor"):
            raise ValueError(f"dynamics must be 'kinematic' or 'quadrotor', got {self.dynamics!r}")
        object.__setattr__(self, "wind", wind_from_spec(self.wind))
        if self.wind is not None and spec_of(self.wind) is None:
            raise ValueError(
                f"wind must be a marl_sampling.wind field, got {type(self.wind).__name__}"
            )
        flag(self.mutual_downwash, "mutual_downwash")
        fleet = config_with_overrides(
            self.fleet_overrides,
            n_vehicles=self.n_vehicles,
            max_speed=self.max_speed,
            altitude=self.altitude,
            dynamics=self.dynamics,
            wind=self.wind,
            mutual_downwash=self.mutual_downwash,
            collision_distance=self.safety_distance,
        )
        if self.dynamics == "quadrotor":
            substeps(self.dt, fleet.physics_dt, "dt / physics_dt (fleet_overrides)")

    @property
    def footprint_radius(self) -> float:
        """m, radius of a level camera's footprint at the flight altitude."""
        return self.altitude * math.tan(self.fov_half_angle)

    @property
    def bounds(self) -> tuple:
        h = self.half_width
        return (-h, h, -h, h)


@njit(cache=True)
def build_observations(padded, lo, dx, k, state, t_scale, pos_scale, vel_scale, time_frac, K, out):
    """Fill out (N, D) with every agent's observation (layout of ``observation_layout``).

    padded : the temperature map with k // 2 cells of padding on every side; lo, dx : the
    domain's lower edge and the cell size (m).

    Written as one kernel because assembling ten observations with NumPy calls costs more than
    the tracker's whole step.
    """
    n = state.shape[0]
    kk = k * k
    cells = padded.shape[0] - 2 * (k // 2)
    dist = np.empty(n)
    for i in range(n):
        ci = min(max(int(math.floor((state[i, 0] - lo) / dx)), 0), cells - 1)
        cj = min(max(int(math.floor((state[i, 1] - lo) / dx)), 0), cells - 1)
        c = 0
        for a in range(k):
            for b in range(k):
                out[i, c] = padded[ci + a, cj + b] * t_scale
                c += 1
        out[i, kk] = state[i, 0] * pos_scale
        out[i, kk + 1] = state[i, 1] * pos_scale
        out[i, kk + 2] = state[i, 3] * vel_scale
        out[i, kk + 3] = state[i, 4] * vel_scale
        out[i, kk + 4] = time_frac
        base = kk + 5
        for q in range(3 * K):
            out[i, base + q] = 0.0
        for j in range(n):
            ex = state[j, 0] - state[i, 0]
            ey = state[j, 1] - state[i, 1]
            dist[j] = ex * ex + ey * ey if j != i else np.inf
        order = np.argsort(dist, kind="mergesort")
        for q in range(min(K, n - 1)):
            j = order[q]
            out[i, base + 2 * q] = (state[j, 0] - state[i, 0]) * pos_scale
            out[i, base + 2 * q + 1] = (state[j, 1] - state[i, 1]) * pos_scale
            out[i, base + 2 * K + q] = 1.0


def observation_layout(cfg: TargetDetectionConfig) -> dict:
    """Slices of the flat observation vector (see the module docstring)."""
    k2 = cfg.crop * cfg.crop
    K = cfg.n_neighbours
    parts = [("crop", k2), ("position", 2), ("velocity", 2), ("time", 1), ("neighbours", 3 * K)]
    return layout_slices(parts)


class raw_env(TeamParallelEnv):  # noqa: N801 - PettingZoo's naming convention
    """The ``target_detection_v0`` ParallelEnv; see the module docstring."""

    metadata = {
        "name": ENV_ID,
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 30,
    }

    config_class = TargetDetectionConfig
    agent_prefix = "quad"
    render_figsize = (5, 5)
    layout = staticmethod(observation_layout)

    def __init__(self, config: TargetDetectionConfig | None = None, render_mode=None, **overrides):
        super().__init__(config, render_mode, **overrides)
        c = self.cfg
        fleet_cfg = FleetConfig(
            n_vehicles=c.n_vehicles,
            max_speed=c.max_speed,
            altitude=c.altitude,
            dynamics=c.dynamics,
            wind=c.wind,
            mutual_downwash=c.mutual_downwash,
            collision_distance=c.safety_distance,
            **c.fleet_overrides,
        )
        self._fleet = Fleet(fleet_cfg)
        self._tracker = LikelihoodRatioTracker(
            n=c.grid_n,
            bounds=c.bounds,
            p_d=c.p_detect,
            p_f=c.p_false,
            rho_target=c.rho_target,
            diffusivity=c.diffusivity,
            dt=c.dt,
            n_vehicles=c.n_vehicles,
            threshold=c.threshold,
            reset_radius=c.ignore_radius,
            ignore_radius=c.ignore_radius,
            ignore_time=c.ignore_time,
        )
        self._m = sensitivity(c.p_detect, c.p_false)
        self._targets = make_targets(
            c.target_motion, c.n_targets, c.bounds, c.diffusivity, c.obstacles
        )
        self._pad = c.crop // 2
        self._padded = np.empty((c.grid_n + 2 * self._pad, c.grid_n + 2 * self._pad))
        self._captured_xy = []

    # ------------------------------------------------------------------ spaces
    @functools.cached_property
    def state_space(self):
        c = self.cfg
        return spaces.Box(
            -np.inf, np.inf, (c.grid_n**2 + 2 * c.n_vehicles + 2 * c.n_targets,), np.float32
        )

    # ------------------------------------------------------------------ episode
    def reset(self, seed=None, options=None):
        if seed is not None or self._rngs is None:
            self._rngs = spawn_streams(seed, ("layout", "targets", "sensor", "wind"))
        c = self.cfg
        self.agents = list(self.possible_agents)
        self._t = 0
        self._tracker.reset()
        start = self._rngs["layout"].uniform(-c.half_width, c.half_width, (c.n_vehicles, 2))
        self._fleet.reset(start)
        self._targets.reset(self._rngs["targets"])
        self._totals = {"captures": 0, "false_declarations": 0}
        self._captured_xy = []
        self._last = {"captures": 0, "false_declarations": 0, "collisions": 0}
        obs = self._observations()
        info = self._info()
        return obs, {a: dict(info) for a in self.agents}

    def _footprints(self):
        att = self._fleet.attitudes if self.cfg.dynamics == "quadrotor" else None
        return footprints(self._fleet.positions, self.cfg.fov_half_angle, att)

    def _commands(self, actions) -> np.ndarray:
        """(N, 2) m/s from the action dict (validated; norm clipped to 1, then times v_max)."""
        c = self.cfg
        v = velocity_commands(actions, self.agents, c.max_speed)
        if len(self.agents) == c.n_vehicles:
            return v
        cmd = np.zeros((c.n_vehicles, 2))
        cmd[: len(self.agents)] = v
        return cmd

    def step(self, actions):
        c = self.cfg
        if not self.agents:
            raise ValueError("step() called on a finished episode; call reset() first")
        cmd = self._commands(actions)
        self._fleet.advance(cmd, c.dt)  # kinematic, or 6-DOF in wind
        self._fleet.confine(c.bounds)  # agents stay in Omega (4.3)
        self._targets.step(c.dt, self._rngs["targets"])
        centres, radii = self._footprints()
        frame = observe(
            centres,
            radii,
            self._targets.positions,
            c.p_detect,
            c.p_false,
            c.bbox_noise,
            self._rngs["sensor"],
        )
        info_gain = 0.0
        if c.info_gain_weight > 0:
            q = self._tracker.footprint_mass(centres, radii)
            info_gain = float(expected_information_gain(q, c.p_detect, c.p_false).sum())
        self._update_tracker(frame, centres, radii)
        captures, false = self._declare()
        self._tracker.predict()  # ADI, 4.2.2
        collisions = len(self._fleet.collisions())
        self._t += 1
        self._last = {"captures": captures, "false_declarations": false, "collisions": collisions}
        reward = (
            captures
            - c.false_declaration_cost * false
            - c.collision_cost * collisions
            + c.info_gain_weight * info_gain
        )
        truncated = self._t >= c.horizon
        obs = self._observations()
        agents = self.agents
        rewards = {a: float(reward) for a in agents}
        terminations = {a: False for a in agents}
        truncations = {a: truncated for a in agents}
        info = self._info()
        infos = {a: dict(info) for a in agents}
        if truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _update_tracker(self, frame, centres, radii):
        t = self._t * self.cfg.dt
        true = frame.is_true
        z_true, z_false, z_miss = sensor_responses(
            self._rngs["sensor"],
            self.cfg.p_false,
            self._m,
            int(true.sum()),
            int((~true).sum()),
            len(centres),
        )
        z_det = np.empty(len(true))
        z_det[true] = z_true
        z_det[~true] = z_false
        det_xy, det_owner, z_det = self._tracker.filter_detections(
            frame.det_xy, frame.det_owner, z_det, t
        )
        crashed = self._fleet.crashed
        if crashed.any():  # a crashed vehicle's camera sees nothing
            radii = np.where(crashed, 0.0, radii)
            keep = ~crashed[det_owner]
            det_xy, det_owner, z_det = det_xy[keep], det_owner[keep], z_det[keep]
        self._tracker.update(centres, radii, np.ascontiguousarray(det_xy), det_owner, z_det, z_miss)

    def _declare(self):
        c = self.cfg
        captures = false = 0
        for x, y in self._tracker.declare(self._t * c.dt):
            d = np.linalg.norm(self._targets.positions - (x, y), axis=1)
            k = int(np.argmin(d))
            if d[k] <= c.capture_radius:
                captures += 1
                self._captured_xy.append(tuple(self._targets.positions[k]))
                self._targets.replace(k, self._rngs["targets"])
            else:
                false += 1
        self._totals["captures"] += captures
        self._totals["false_declarations"] += false
        return captures, false

    def _info(self):
        return {
            **self._last,
            "total_captures": self._totals["captures"],
            "total_false_declarations": self._totals["false_declarations"],
            "coverage": self._tracker.coverage,
            "crashed": bool(self._fleet.crashed.any()),
        }

    def _observations(self):
        c = self.cfg
        T = self._padded
        p = self._pad
        np.negative(self._tracker.P, out=T[p : p + c.grid_n, p : p + c.grid_n])
        top = T[p : p + c.grid_n, p : p + c.grid_n].max()
        T[:p] = top
        T[-p:] = top
        T[:, :p] = top
        T[:, -p:] = top
        out = np.empty((c.n_vehicles, self._obs_dim), dtype=np.float32)
        build_observations(
            T,
            -c.half_width,
            self._tracker.dx,
            c.crop,
            self._fleet.state,
            1.0 / abs(c.threshold),
            1.0 / c.half_width,
            1.0 / c.max_speed,
            self._t / c.horizon,
            c.n_neighbours,
            out,
        )
        return {agent: out[i] for i, agent in enumerate(self.agents)}

    def state(self) -> np.ndarray:
        c = self.cfg
        T = (-self._tracker.P / abs(c.threshold)).ravel()
        return np.concatenate(
            [
                T,
                (self._fleet.xy / c.half_width).ravel(),
                (self._targets.positions / c.half_width).ravel(),
            ]
        ).astype(np.float32)

    # ------------------------------------------------------------------ for baselines and eval
    @property
    def tracker(self) -> LikelihoodRatioTracker:
        return self._tracker

    @property
    def target_positions(self) -> np.ndarray:
        return self._targets.positions.copy()

    # ------------------------------------------------------------------ rendering
    def draw(self, ax):
        """Draw the state as in Fig. 4.4 on a matplotlib axis."""
        c = self.cfg
        T = -self._tracker.P
        ext = (-c.half_width, c.half_width, -c.half_width, c.half_width)
        ax.imshow(
            T.T, origin="lower", extent=ext, cmap="coolwarm", vmin=c.threshold, vmax=-c.threshold
        )
        xy = self._fleet.xy
        ax.scatter(xy[:, 0], xy[:, 1], s=60, facecolors="none", edgecolors="red", linewidths=1.5)
        t = self._targets.positions
        ax.scatter(t[:, 0], t[:, 1], marker="x", color="white", s=60)
        if self._captured_xy:
            cx = np.asarray(self._captured_xy)
            ax.scatter(cx[:, 0], cx[:, 1], marker="x", color="red", s=60)
        from matplotlib.patches import Circle

        for x, y, r in c.obstacles:
            ax.add_patch(Circle((x, y), r, color="k", alpha=0.5))
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_title(f"t = {self._t * c.dt:.2f} s, captures {self._totals['captures']}")


parallel_env, env = constructors(raw_env)
