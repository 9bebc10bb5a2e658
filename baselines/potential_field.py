"""Downwash-avoiding potential field of 3.3.2: the cost (3.53) and the control (3.55)-(3.57).

The cost of being at ``(x, y)`` (m) at time t_k is (3.53)

    J(x, y) = k_w E[|w_z(x, y)|] + k_J sqrt((x - x_d)^2 + (y - y_d)^2 + eps^2),

and the receding-horizon control (3.55) in the limit of a small step is steepest descent
(3.56)-(3.57), ``u = -K grad J``, saturated in norm at v_max (as docs/ARCHITECTURE.md
saturates (4.6)).

Reading of the text. (3.53) prints the downwash term as ``p(z_bar(t_k) | beta)``, the likelihood
of a reading, which is not a function of the position being costed. The text's intent ("the cost
is high when the vehicle is ... near the downwash of the higher quadrotor") is read here as the
downwash the vehicle would meet at ``(x, y)`` under the current posterior of the source locator
(``estimation.source_locator``): ``E[|w_z|] = sum_beta p(beta | z_1:k) |w_z(x, y, z_v; beta)|``,
with ``w_z`` the jet (3.49) of a source at candidate ``beta`` and ``z_v`` the vehicle's
altitude; ``k_w`` (m per m/s) weighs it against the distance. Two further additions, both
documented departures: ``eps`` (m) smooths the distance at the goal, so that the command goes to
zero there instead of chattering with unit gradient (``eps = 0`` is (3.53) as printed), and the
saturation at ``v_max``.

Gradient: central differences of J with step ``delta`` (m) in x and y, the four points evaluated
in one call of the locator's ``expected_vertical_airspeed`` (the same (3.49) kernel the filter
uses, so the planner and the filter share one model). Cost per call: 4 G jet evaluations for a
grid of G candidates. Defaults: k_J = 1, k_w = 1.5 m/(m/s), eps = 0.1 m, delta = 0.02 m,
K = v_max / k_J (the cruise speed is v_max), v_max = 0.5 m/s; assumed (the text gives none).
With the default jet (2 m/s on the axis 1 m below, half width 0.3 m) the downwash gradient
overcomes the goal's pull about 0.6 m from a localised source, outside the 0.43 m disc where
the jet exceeds 0.5 m/s. A potential field has local minima: a start, source and goal on one
line stall in front of the source until the estimate's noise breaks the symmetry.

``PotentialFieldPolicy`` drives ``proximity_flight_v0`` from observations only: the own
position, the goal and the egocentric crop of the source posterior (cell masses on the locator's
grid, whose spacing, jet and altitudes the env publishes in ``env.cfg``).
"""

from __future__ import annotations

import numpy as np

from baselines.base import Policy
from marl_sampling._validation import as_array, finite_scalar, non_negative, positive
from marl_sampling.estimation.source_locator import SourceLocator
from marl_sampling.wind.downwash import JetDownwash


def expected_downwash(points, locator, probabilities=None) -> np.ndarray:
    """``E[|w_z|]`` (m,) m/s at ``points`` (m, 3) m under the posterior over the source.

    locator : a ``SourceLocator`` (its candidates and jet); probabilities : the candidates'
    masses (its grid's shape), default the locator's posterior.
    """
    pts = as_array(points, "points", (-1, 3))
    w = locator.expected_vertical_airspeed(pts)  # (G, m)
    p = locator.posterior() if probabilities is None else np.asarray(probabilities, float)
    if p.size != w.shape[0]:
        raise ValueError(f"probabilities must have {w.shape[0]} entries, got {p.size}")
    return p.ravel() @ np.abs(w)


def potential_cost(
    xy,
    goal,
    locator,
    altitude: float,
    *,
    k_J: float = 1.0,
    k_w: float = 1.5,
    eps: float = 0.1,
    probabilities=None,
) -> np.ndarray:
    """J (3.53) (m,) at planar points ``xy`` (m, 2) m for a vehicle at ``altitude`` m (see the
    module docstring for the reading of the downwash term)."""
    xy = as_array(xy, "xy", (-1, 2))
    goal = as_array(goal, "goal", (2,))
    positive(k_J, "k_J")
    non_negative(k_w, "k_w")
    non_negative(eps, "eps")
    z = finite_scalar(altitude, "altitude")
    pts = np.column_stack((xy, np.full(len(xy), z)))
    d = xy - goal
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + eps * eps)
    return k_w * expected_downwash(pts, locator, probabilities) + k_J * dist


def potential_field_velocity(
    position,
    goal,
    locator,
    altitude: float,
    *,
    gain: float | None = None,
    v_max: float = 0.5,
    delta: float = 0.02,
    extra_gradient=None,
    **cost,
) -> np.ndarray:
    """The command (2,) m/s of (3.56)-(3.57), ``-K grad J``, saturated at ``v_max``.

    position, goal : (2,) m; locator : a ``SourceLocator``; altitude : the vehicle's, m;
    gain : K, default ``v_max / k_J``; delta : central-difference step, m; extra_gradient : (2,)
    the gradient of further cost terms added to J's (default none); cost : ``potential_cost``'s
    keywords (k_J, k_w, eps, probabilities). The call signature (position, goal, locator,
    altitude) is the planner of ``eval.reproduce.experiments.flight.downwash_avoidance``.
    """
    pos = as_array(position, "position", (2,))
    positive(delta, "delta")
    positive(v_max, "v_max")
    k_J = positive(cost.get("k_J", 1.0), "k_J")
    K = v_max / k_J if gain is None else positive(gain, "gain")
    probe = pos + delta * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    J = potential_cost(probe, goal, locator, altitude, **cost)
    grad = np.array([J[0] - J[1], J[2] - J[3]]) / (2.0 * delta)
    if extra_gradient is not None:
        grad = grad + as_array(extra_gradient, "extra_gradient", (2,))
    u = -K * grad
    speed = float(np.hypot(*u))
    return u * min(1.0, v_max / speed) if speed > 0.0 else u


def teammate_gradient(rel, k_n: float, r_n: float, mask=None) -> np.ndarray:
    """Gradient (2,) of ``k_n sum_j max(0, r_n - d_j)^2 / r_n`` at the agent, for teammates at
    ``rel`` (k, 2) = x_j - x (m), ``d_j = |rel_j|``; ``mask`` (k,) selects real teammates."""
    rel = np.asarray(rel, dtype=np.float64).reshape(-1, 2)
    d = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
    push = np.maximum(r_n - d, 0.0) * (2.0 * k_n / r_n)
    if mask is not None:
        push = np.where(np.asarray(mask, bool), push, 0.0)
    return (push[:, None] * rel / d[:, None]).sum(axis=0)


class PotentialFieldPolicy(Policy):
    """(3.53)-(3.57) for ``proximity_flight_v0``, from each agent's observation.

    The candidates are the cells of the observation's posterior crop, placed about the agent's
    grid cell (reconstructed from its position and the published grid); the jet, the altitudes
    and v_max come from ``env.cfg``. Gains as ``potential_field_velocity``. An addition to
    (3.53) for the team: the repulsion ``teammate_gradient`` (k_n = 2, r_n = 1 m, assumed) from
    the observed neighbours; ``k_n = 0`` is the text's single-vehicle planner. Not privileged.

    ``jet_mu_scale`` (an option; default 1, the published planner bit for bit) multiplies the
    planner's jet viscosity ``mu`` of (3.49) over the env's ``jet_mu``, so the avoided wake is
    ``sqrt(jet_mu_scale)`` times as wide (``JetDownwash.half_width``): a margin around the true
    rotor streamtubes, which the filter's jet smooths. ``policies/pf_oracle_bc``'s teacher uses
    1.8 (``train.imitate --teacher-kwargs``, docs/training-proximity.md).
    """

    name = "potential_field"
    envs = ("proximity_flight_v0",)

    def __init__(
        self,
        env,
        k_J: float = 1.0,
        k_w: float = 1.5,
        eps: float = 0.1,
        k_n: float = 2.0,
        r_n: float = 1.0,
        jet_mu_scale: float = 1.0,
    ):
        super().__init__(env)
        cfg = env.cfg
        self.k_J, self.k_w, self.eps = k_J, k_w, eps
        self.k_n, self.r_n = non_negative(k_n, "k_n"), positive(r_n, "r_n")
        self._M = cfg.n_neighbours
        self.v_max = cfg.max_speed
        self.half_width = cfg.half_width
        self.altitude = cfg.altitude
        self._lay = env.observation_layout
        self._x0, self._dx, self._cells = cfg.grid_start, cfg.grid_spacing, cfg.grid_n
        half = cfg.crop // 2
        offsets = np.arange(-half, half + 1) * cfg.grid_spacing
        self.jet_mu_scale = positive(jet_mu_scale, "jet_mu_scale")
        jet = JetDownwash(W0=cfg.jet_W0, C=cfg.jet_C, mu=cfg.jet_mu * self.jet_mu_scale)
        # candidates relative to the agent's cell centre; planar coordinates only shift
        self._local = SourceLocator(offsets, offsets, cfg.upper_altitude, jet=jet,
                                    process_noise=0.0)  # fmt: skip

    def velocity(self, obs) -> np.ndarray:
        """The command (2,) m/s for one observation."""
        obs = np.asarray(obs, dtype=np.float64)
        pos = obs[self._lay["position"]] * self.half_width
        goal = pos + obs[self._lay["goal"]] * self.half_width
        cell = np.clip(np.rint((pos - self._x0) / self._dx), 0, self._cells - 1)
        centre = self._x0 + cell * self._dx
        mass = obs[self._lay["posterior"]]
        nb = obs[self._lay["neighbours"]]
        rel = nb[: 2 * self._M].reshape(-1, 2) * self.half_width
        extra = teammate_gradient(rel, self.k_n, self.r_n, nb[2 * self._M :] > 0.5)
        return potential_field_velocity(
            pos - centre,
            goal - centre,
            self._local,
            self.altitude,
            k_J=self.k_J,
            k_w=self.k_w,
            eps=self.eps,
            v_max=self.v_max,
            probabilities=mass,
            extra_gradient=extra,
        )

    def act(self, observations):
        return {
            a: (self.velocity(o) / self.v_max).astype(np.float32) for a, o in observations.items()
        }
