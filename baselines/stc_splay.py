"""The multivehicle coverage control of section 5.4 (Table 5.1) for ``gp_coverage_v0``.

Table 5.1, done once per scale function and env geometry (``coverage_plan``, cached):

1. map the r-domain (the env's square, over the episode's duration) to the R-domain with the
   coupled transform (5.12)–(5.14) (``marl_sampling.coverage.transform``; ``transform=
   "decoupled"`` uses (5.19)–(5.21)); its boundary is the mapped lattice's outer ring;
3.–4. lay the STC grid on the R-domain (cells of at most 2 sigma_R = 2, a whole number of them
   across the domain's bounding box, so sub-cells are at most one decorrelation scale: no gaps)
   and build the STC path (``marl_sampling.coverage.stc``); its corners are rounded with arcs of
   radius ``corner_radius`` times the sub-cell (default 0.5, assumed: a U-turn becomes a half
   circle) so that f, g are differentiable, as Theorem 5.4.1 assumes;
   the along-path speed s_0 (R units per unit T): the r-domain speed on the path is v = s_0 sigma_c
   dT/dt (5.27), sigma_c = |(dR/dr)^-1 e_t| the along-path scale (5.30), so s_0 = speed_fraction
   v_max / (sigma_ref rho) puts the speed v_max at a point of the path whose along-path scale is
   sigma_ref at a time whose dT/dt is rho. The text: s_0 "is chosen so that the maximum required
   vehicle speed does not exceed the vehicle speed limit" (5.4), read literally
   ``speed_reference="peak"`` (rho the largest dT/dt of the episode: dT/dt is piecewise constant on
   the time lattice, so its largest segment is the exact maximum) with ``scale_reference="max"``
   (sigma_ref the largest sigma_c on the path): the required speed is at most speed_fraction v_max
   everywhere at every time. That sizes the whole episode's speed for its worst instant: with
   sigma_0 = 1.5 km falling to 0.375 km in a dip of width 1 km, tau_0 = 2 h halving at 12 h and
   v_max = 3 km/h (docs/fig5_7_regime.md) the vehicles fly at 1.3 km/h mean (seed 0, after the first
   2 h; 2.7 km/h with the defaults below), because tau halves at 12 h and the coupled transform's
   least squares (5.12)-(5.13), which cannot make a radial dip exactly stationary, inflates sigma_c
   up to 1.87 km (above sigma_0 on 20 % of the path), and the nonstationary path maps twice as badly
   as uniform lanes flown at v_max. The defaults, the project's reading of "the maximum required
   speed" as the steady state's (the speed the team holds for the episode):
   ``speed_reference="base"`` (rho the smallest dT/dt, 1 / tau_0) and ``scale_reference="base"``
   (sigma_ref the field's larger spatial scale at the domain's corner at t = 0, sigma_0, where the
   env reads its base scales): s_0 = v_max tau_0 / sigma_0 (uniform lanes, with constant scales, fly
   at v_max under either rule), and where the dips ask for more (v = s_0 sigma_c / tau(t) > v_max)
   the command is saturated at v_max by the env's clipping (direction kept), so the vehicles fall
   behind the plan along the path there. ``scale_reference="median"`` takes the median sigma_c along
   the path. Measured on seeds 0-2 (space-time mean error, uniform lanes 0.264 on that setting,
   0.062 on ``gp-fig5-7-deep-dip``): peak / max 0.527 and 0.133, base / max 0.334 and 0.038, base /
   median 0.272 and 0.128 (where much of the path lies in the dip the median is small and the plan
   asks for more than v_max outside it too), base / base 0.280 and 0.038: the default is the one
   good on both.

Then at every step (``PathFollower``), from the vehicles' positions and the time:

2., 5. map each position to the R-domain (bilinear on the transform's lattice) and take its
   path coordinates (l, theta) with the continuity rule of 5.4;
6. the gradient control (5.23) in physical time: dl/dt = -k_l l and dtheta/dt = s_0 dT/dt
   2 pi / L + K_splay u_splay, u_splay = -dS/dtheta of (5.2) (``formation.splay_control``);
7. the R-domain motion. The env holds a command for a whole step (0.25 h by default, a third
   of a U-turn at full speed), under which the continuous law (5.25)–(5.26) cuts corners by
   up to 0.4 R units. So its sampled-data form is used: the path-coordinate dynamics of 6 are
   integrated exactly over the step, l' = l exp(-k_l dt), theta' = theta + dtheta/dt dt, the
   target R' is (5.24) at (l', theta'), and the R-velocity is (R' - R) / dt, which tends to
   (5.25)–(5.26) as dt -> 0 (``ClosedPath.velocity`` is the continuous form, used for Fig. 5.6);
8. the r-domain velocity is (dR/dr)^-1 times it (the local inverse of the transform; the
   inverse lookup of the text is used for drawing the path in the r-domain).

The action is that velocity / max_speed (the env clips its norm to 1).

Defaults (assumed unless cited): k_l = 2 /h (the cross-track error shrinks by 40 % per 0.25 h
step), K_splay = 3 rad/h (splay within about half the episode from random starts),
speed_fraction = 1, lattice 41 x 41 (0.25 km on the default square), lanes along y.
Theorem 5.4.2: with decoupled scales and (5.19)–(5.21) the steady-state sampling speed is s_0
all along the path (tests/baselines/test_chapter5.py).

``StcSplayPolicy`` (``stc_splay``) plans for the env's true scales (privileged: it reads
``env.cfg.scales``), Fig. 5.7(b); ``StcSplayUniformPolicy`` (``stc_splay_uniform``) for constant
scales at their base value (``env.cfg.base_scales``, privileged too), Fig. 5.7(a): the
stationary STC path, uniform coverage.

Measured (``eval.reproduce.figures.coverage.fig5_7``): the nonstationary plan trades revisit time
away from the dip for denser lanes and slower flight in it. Where the team can afford the longer
R-domain path (Theorem 5.2.1 on it) this lowers Fig. 5.7's space-time error (every measurement
used); the env's reward, the error now from past measurements only, weighs the longer revisit more
and can get worse at the same time (5 vehicles at 6 km/h on the proposed config,
``eval.reproduce.figures.coverage.PROPOSED_FIG5_7``). In the text's regime (the dissertation suite's
``gp-fig5-7``, chosen by ``eval.reproduce.fig5_7_regime``) see docs/fig5_7_regime.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from baselines.base import Policy
from marl_sampling._validation import one_of, positive
from marl_sampling.coverage.formation import splay_control
from marl_sampling.coverage.path import ClosedPath
from marl_sampling.coverage.stc import StcPath, stc_path_in_polygon
from marl_sampling.coverage.transform import (
    LATTICE_SHAPE,
    LatticeTransform,
    coupled_transform,
    decoupled_transform,
)
from marl_sampling.fields.covariance import evaluate_scales
from marl_sampling.fields.scales import ConstantScales

GAIN_L = 2.0  # k_l, 1/h (assumed)
GAIN_SPLAY = 3.0  # K of (5.2)-(5.3), rad/h (assumed)
CORNER_RADIUS = 0.5  # arc radius of the rounded corners, in sub-cells (assumed)
SPEED_FRACTION = 1.0  # the fastest point of the path at this fraction of max_speed (assumed)
SPEED_REFERENCES = ("base", "peak")  # the first is the default (module docstring)
SCALE_REFERENCES = ("base", "median", "max")  # the first is the default (module docstring)
PATH_SAMPLE = 0.05  # R units between the samples of the path for path_r and sigma_c


@dataclass(frozen=True, eq=False)
class CoveragePlan:
    """What Table 5.1 builds once: the transform, the STC path in the R-domain, the followed
    (rounded) path, its image in the r-domain (for drawing) and the speed s_0.

    transform : ``LatticeTransform``. stc : ``StcPath`` in the R-domain. path : ``ClosedPath``
    in the R-domain. path_r : (m, 2) km, the path mapped back to the r-domain, sampled every
    0.05 R units. speed : s_0, R units per unit T. sigma_c : (m,) km per R unit, the along-path
    scale |(dR/dr)^-1 e_t| at those samples.
    """

    transform: LatticeTransform
    stc: StcPath
    path: ClosedPath
    path_r: np.ndarray
    speed: float
    sigma_c: np.ndarray


# Plans kept: each is about 0.2 MB (a transform lattice and a sampled path); 64 holds every one
# of explore_exploit's 33 candidate (sigma, tau) plans of a config and then some.
PLAN_CACHE_SIZE = 64


def _inverse_2x2(J: np.ndarray) -> np.ndarray:
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    inv = np.empty_like(J)
    inv[:, 0, 0], inv[:, 1, 1] = J[:, 1, 1] / det, J[:, 0, 0] / det
    inv[:, 0, 1], inv[:, 1, 0] = -J[:, 0, 1] / det, -J[:, 1, 0] / det
    return inv


def coverage_plan(
    scales,
    bounds,
    duration: float,
    max_speed: float,
    transform: str = "coupled",
    lattice=LATTICE_SHAPE,
    corner_radius: float = CORNER_RADIUS,
    speed_fraction: float = SPEED_FRACTION,
    direction: str = "y",
    speed_reference: str = SPEED_REFERENCES[0],
    scale_reference: str = SCALE_REFERENCES[0],
) -> CoveragePlan:
    """Steps 1, 3, 4 of Table 5.1 and the speed s_0 (module docstring); the last
    ``PLAN_CACHE_SIZE`` plans are cached on the arguments (scale functions are frozen
    dataclasses, so equal scales share a plan; an unhashable one is planned anew each call)."""
    if transform not in ("coupled", "decoupled"):
        raise ValueError(f"transform must be 'coupled' or 'decoupled', got {transform!r}")
    one_of(speed_reference, "speed_reference", SPEED_REFERENCES)
    one_of(scale_reference, "scale_reference", SCALE_REFERENCES)
    args = (
        scales,
        tuple(bounds),
        duration,
        max_speed,
        transform,
        tuple(lattice),
        corner_radius,
        speed_fraction,
        direction,
        speed_reference,
        scale_reference,
    )
    try:
        hash(args)
    except TypeError:
        return _build_plan.__wrapped__(*args)
    return _build_plan(*args)


@functools.lru_cache(maxsize=PLAN_CACHE_SIZE)
def _build_plan(
    scales,
    bounds,
    duration,
    max_speed,
    transform,
    lattice,
    corner_radius,
    speed_fraction,
    direction,
    speed_reference,
    scale_reference,
) -> CoveragePlan:
    build = coupled_transform if transform == "coupled" else decoupled_transform
    tr = build(scales, bounds, lattice, (0.0, float(duration)))
    stc = stc_path_in_polygon(tr.boundary(), 1.0, direction)  # sigma_R = 1
    sub = float(min(stc.cell)) / 2.0
    path = ClosedPath(stc.vertices, corner_radius=corner_radius * sub, lane=sub)
    theta = np.linspace(0.0, 2 * math.pi, int(math.ceil(path.length / PATH_SAMPLE)) + 1)[:-1]
    path_r = tr.inverse(path.point(theta))  # lanes straight in R are curves in r
    back = np.einsum("nij,nj->ni", _inverse_2x2(tr.jacobian(path_r)), path.tangent(theta))
    sigma_c = np.hypot(back[:, 0], back[:, 1])  # km per R unit along the path, (5.30)
    rates = tr.time_rate(tr.t_nodes[:-1])
    rho = float(np.min(rates) if speed_reference == "base" else np.max(rates))
    sigma_ref = _reference_scale(scale_reference, sigma_c, scales, bounds)
    s0 = positive(speed_fraction, "speed_fraction") * max_speed / (sigma_ref * rho)
    return CoveragePlan(tr, stc, path, path_r, float(s0), sigma_c)


def _reference_scale(how: str, sigma_c: np.ndarray, scales, bounds) -> float:
    """km per R unit: the along-path scale the speed rule divides by (module docstring):
    ``"max"`` the largest of ``sigma_c`` (5.27)'s literal rule, ``"median"`` its median along
    the path, ``"base"`` the field's larger spatial scale at the r-domain's corner
    (x_max, y_max) at t = 0, where the env reads its base scales."""
    if how == "max":
        return float(sigma_c.max())
    if how == "median":
        return float(np.median(sigma_c))
    corner = np.array([[bounds[1], bounds[3], 0.0]])
    return float(evaluate_scales(scales, corner)[0, :2].max())


class PathFollower:
    """Steps 2 and 5–8 of Table 5.1 for a ``CoveragePlan`` (module docstring)."""

    def __init__(self, plan: CoveragePlan, gain_l: float = GAIN_L, gain_splay: float = GAIN_SPLAY):
        self.plan = plan
        self.gain_l = positive(gain_l, "gain_l")
        self.gain_splay = positive(gain_splay, "gain_splay")
        self.reset()

    def reset(self) -> None:
        self.theta = None
        self.l = None

    def velocity(self, xy: np.ndarray, t: float, dt: float) -> np.ndarray:
        """r-domain velocities (n, 2) km/h of vehicles at ``xy`` (n, 2) km at time ``t`` h,
        held for the step ``dt`` h (module docstring: the sampled-data form of (5.23)–(5.26))."""
        tr, path = self.plan.transform, self.plan.path
        R, J = tr.forward_jacobian(xy)
        l, theta = path.coordinates(R, self.theta)
        rate = float(tr.time_rate(t))  # dT/dt, 1/h
        u_theta = self.plan.speed * rate * (2 * math.pi / path.length)
        u_theta = u_theta + self.gain_splay * splay_control(theta)  # (5.23), dtheta/dt
        theta_next = theta + u_theta * dt
        l_next = l * math.exp(-self.gain_l * dt)  # dl/dt = -k_l l over the step
        foot, normal = path.point_normal(theta_next)
        R_next = foot + l_next[:, None] * normal  # (5.24)
        self.theta, self.l = theta, l
        return np.einsum("nij,nj->ni", _inverse_2x2(J), (R_next - R) / dt)


class StcSplayPolicy(Policy):
    """Table 5.1 on ``gp_coverage_v0`` with the env's true scales (Fig. 5.7(b))."""

    name = "stc_splay"
    envs = ("gp_coverage_v0",)
    privileged = True

    def __init__(
        self,
        env,
        transform: str = "coupled",
        gain_l: float = GAIN_L,
        gain_splay: float = GAIN_SPLAY,
        corner_radius: float = CORNER_RADIUS,
        speed_fraction: float = SPEED_FRACTION,
        direction: str = "y",
        speed_reference: str = SPEED_REFERENCES[0],
        scale_reference: str = SCALE_REFERENCES[0],
    ):
        super().__init__(env)
        cfg = env.cfg
        self.half_width = float(cfg.half_width)
        self.max_speed = float(cfg.max_speed)
        self.episode_h = cfg.horizon * cfg.dt
        self.dt = float(cfg.dt)
        lay = env.observation_layout
        self._pos, self._time = lay["position"], lay["time"]
        self._options = dict(
            transform=transform,
            corner_radius=corner_radius,
            speed_fraction=speed_fraction,
            direction=direction,
            speed_reference=speed_reference,
            scale_reference=scale_reference,
        )
        self._gains = (gain_l, gain_splay)
        self.follower = None
        self.reset()

    def scales(self):
        """The scale function planned for."""
        return self.env.cfg.scales

    def plan(self) -> CoveragePlan:
        cfg = self.env.cfg
        return coverage_plan(
            self.scales(), cfg.bounds, cfg.duration, cfg.max_speed, **self._options
        )

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self.follower = PathFollower(self.plan(), *self._gains)

    def positions_time(self, observations) -> tuple[list, np.ndarray, float]:
        """(agents, positions (n, 2) km, time h) from the observations."""
        agents = list(observations)
        xy = np.array([observations[a][self._pos] for a in agents], dtype=np.float64)
        t = float(observations[agents[0]][self._time][1]) * self.episode_h
        return agents, xy * self.half_width, t

    def act(self, observations):
        if not observations:
            return {}
        agents, xy, t = self.positions_time(observations)
        v = self.follower.velocity(xy, t, self.dt) / self.max_speed
        return {a: v[i].astype(np.float32) for i, a in enumerate(agents)}


class StcSplayUniformPolicy(StcSplayPolicy):
    """The same on the stationary field of the env's base scales: uniform coverage
    (Fig. 5.7(a))."""

    name = "stc_splay_uniform"
    privileged = True

    def scales(self):
        sx, sy, tau = (float(v) for v in self.env.cfg.base_scales)
        return ConstantScales(sx, sy, tau)
