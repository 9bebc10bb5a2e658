"""Localising a hovering rotorcraft from the vertical airspeed beneath it, 3.3.1, (3.46)-(3.50).

A lower, instrumented vehicle carries vertical airspeed probes. The upper vehicle hovers at the
known altitude ``z_s`` at the unknown planar position ``beta = (x_s, y_s)``; its downwash is the
Gaussian jet (3.49) of ``marl_sampling.wind.downwash.JetDownwash``. A ``GridFilter`` over
``(x_s, y_s)`` assimilates each probe reading with the likelihood (3.50), squared as DESIGN.md
corrects it,

    p(z^i | beta) = exp(-(z^i - w_z(x^i; beta))^2 / sigma^2),                          (3.50)

where ``w_z(x; beta)`` is the jet's vertical air velocity at the probe position ``x`` for a source
at ``(x_s, y_s, z_s)``. Sign convention: the project's, inertial z up, so ``w_z`` is negative in
the downwash (the text's (3.49) gives its magnitude ``w > 0``; (3.50) is the same either way as
long as ``z`` and ``w`` share the convention). The readings of several probes at one time add
their log-likelihoods. A probe on a vehicle that climbs at ``zdot`` reads ``w_z - zdot``: pass
the reading plus ``zdot``.

Evaluation for every candidate. (3.49) depends on the source only through ``x - x_s`` and
``y - y_s``, so the jet of a candidate at ``(x_s, y_s)`` at probe ``x`` equals the jet of the
source at ``(0, 0, z_s)`` at ``x - (x_s, y_s, 0)``: one call of ``JetDownwash``'s kernel on the
(G k) shifted points gives every candidate's prediction, with the formula and its floor on the
depth (``zeta >= C``) exactly as ``JetDownwash`` has them.

Process noise (2.1): ``predict()`` blurs the posterior by a planar random walk of std
``process_noise`` m per call (reflecting at the grid's edges), the process noise 3.3.3 adds to
avoid probability collapse; the estimate then drifts slowly once the jet is no longer detected,
as the text reports.

No detection. A probe far from the jet reads noise around zero; every candidate far from the
probe predicts zero too, so those keep their probability, while candidates whose jet would cover
the probe lose theirs. The posterior stays flat away from the probe's track (negative
information only), and does not collapse onto a wrong point.
"""

from __future__ import annotations

import numpy as np

from marl_sampling._validation import as_array, finite_scalar, non_negative, positive
from marl_sampling.dynamics.quadrotor import rotation_matrix
from marl_sampling.estimation.grid_filter import GridFilter
from marl_sampling.wind.downwash import JetDownwash, jet_add


def probe_measurement(field, probe_positions, sigma: float, rng, t: float = 0.0) -> np.ndarray:
    """Vertical air velocity (k,) m/s (z up) of ``field`` at ``probe_positions`` (k, 3) m, plus
    N(0, sigma^2) noise (``sigma`` m/s, >= 0) drawn from ``rng`` (``numpy.random.Generator``)."""
    pts = as_array(probe_positions, "probe_positions", (-1, 3))
    sigma = non_negative(sigma, "sigma")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    w = field.velocity(pts, t)[:, 2]
    return w + rng.normal(0.0, sigma, w.shape) if sigma > 0 else w


class SourceLocator:
    """Recursive Bayes (2.1)-(2.2) over the planar position of a hovering rotorcraft, 3.3.1.

    x_grid, y_grid : strictly increasing candidate positions of the source, m.
    source_altitude : ``z_s``, m, the upper vehicle's known height.
    probe_offsets : (k, 3) probe positions in the lower vehicle's body frame, m, used by
        ``probe_positions``. Default ``((0, 0, 0),)``: one probe at the vehicle's centre.
    sigma : probe noise std of (3.50), m/s, > 0. Default 0.1 (assumed: the pitot class of
        Fig. 2.3; the text only says "chosen based on sensor characteristics").
    jet : a ``JetDownwash`` whose ``W0``, ``C``, ``rho``, ``mu`` are the model's parameters (its
        ``source`` is ignored). Default ``JetDownwash()`` (W0 = 4 m/s, C = 0.5 m, rho = 1.225,
        effective mu = 0.16 Pa s; see there).
    process_noise : random-walk std of ``predict()``, m per call, >= 0. Default 0.005 (assumed:
        called at 20 Hz, a random walk of about 2 cm/s^0.5). On a grid much coarser than the
        step (spacing > 2 ``process_noise``) the cell-integrated blur spreads more slowly than
        the nominal walk (see ``grid_filter``).
    log_prior : log prior on the (nx, ny) grid, default uniform.
    """

    def __init__(
        self,
        x_grid,
        y_grid,
        source_altitude: float,
        probe_offsets=((0.0, 0.0, 0.0),),
        sigma: float = 0.1,
        jet: JetDownwash | None = None,
        process_noise: float = 0.005,
        log_prior=None,
    ):
        self.source_altitude = finite_scalar(source_altitude, "SourceLocator.source_altitude")
        self.probe_offsets = as_array(probe_offsets, "SourceLocator.probe_offsets", (-1, 3))
        if len(self.probe_offsets) == 0:
            raise ValueError("SourceLocator.probe_offsets must hold at least one probe")
        self.sigma = positive(sigma, "SourceLocator.sigma")
        jet = JetDownwash() if jet is None else jet
        if not isinstance(jet, JetDownwash):
            raise ValueError(f"SourceLocator.jet must be a JetDownwash, got {jet!r}")
        self.jet = JetDownwash(
            source=(0.0, 0.0, self.source_altitude), W0=jet.W0, C=jet.C, rho=jet.rho, mu=jet.mu
        )
        self.process_noise = non_negative(process_noise, "SourceLocator.process_noise")
        x = as_array(x_grid, "SourceLocator.x_grid", (-1,))
        y = as_array(y_grid, "SourceLocator.y_grid", (-1,))
        self.filter = GridFilter(
            (x, y), log_prior, boundary="reflect", process_noise=self.process_noise
        )
        self._shift = np.zeros((self.filter.size, 3))
        self._shift[:, :2] = self.filter.grid_points()
        self._params = self.jet.kernel_spec().params

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.axes

    def probe_positions(self, vehicle_position, attitude=(0.0, 0.0, 0.0)) -> np.ndarray:
        """(k, 3) inertial probe positions, m, of a vehicle at ``vehicle_position`` (3,) m with
        3-2-1 ``attitude`` (3,) rad: ``x + R offsets`` (R of (3.5))."""
        pos = as_array(vehicle_position, "vehicle_position", (3,))
        att = as_array(attitude, "attitude", (3,))
        rot = np.empty((3, 3))
        rotation_matrix(att[0], att[1], att[2], rot)
        return pos + self.probe_offsets @ rot.T

    def expected_vertical_airspeed(self, probe_positions) -> np.ndarray:
        """(G, k): (3.49)'s vertical air velocity (z up, m/s) at each probe for every candidate
        (C order over ``(x_grid, y_grid)``); see the module docstring."""
        pts = as_array(probe_positions, "probe_positions", (-1, 3))
        shifted = (pts[None, :, :] - self._shift[:, None, :]).reshape(-1, 3)
        out = np.zeros_like(shifted)
        jet_add(self._params, shifted, np.full(len(shifted), -1, np.int64), 0.0, out)
        return out[:, 2].reshape(self.filter.size, len(pts))

    def update(self, probe_positions, measured_vertical_airspeed) -> bool:
        """Assimilate the readings (k,) m/s (z up) of probes at ``probe_positions`` (k, 3) m with
        (3.50). Returns ``True`` if the filter accepted the update (see ``GridFilter.update``)."""
        pts = as_array(probe_positions, "SourceLocator.update probe_positions", (-1, 3))
        z = as_array(measured_vertical_airspeed, "SourceLocator.update measured_vertical_airspeed",
                     (-1,))  # fmt: skip
        if z.shape != (len(pts),):
            raise ValueError(
                f"SourceLocator.update measured_vertical_airspeed must have shape ({len(pts)},) "
                f"(one reading per probe), got {z.shape}"
            )
        d = z[None, :] - self.expected_vertical_airspeed(pts)
        ll = -np.sum(d * d, axis=1) / (self.sigma * self.sigma)
        return self.filter.update(ll)

    def predict(self, process_noise=None) -> None:
        """Blur the posterior by the planar random walk (2.1), std ``process_noise`` m per call
        (default: the constructor's)."""
        self.filter.predict(None if process_noise is None else (process_noise, process_noise))

    def estimate(self, which: str = "map") -> np.ndarray:
        """The source's planar position (2,) m: ``"map"`` (grid MAP) or ``"mean"``."""
        if which == "map":
            return self.filter.map()
        if which == "mean":
            return self.filter.mean()
        raise ValueError(f"which must be 'map' or 'mean', got {which!r}")

    def source(self, which: str = "map") -> np.ndarray:
        """The source's estimated position (3,) m, at ``source_altitude``."""
        return np.append(self.estimate(which), self.source_altitude)

    def jet_estimate(self, which: str = "map") -> JetDownwash:
        """The jet (3.49) of the estimated source (for a planner or a controller)."""
        return JetDownwash(
            source=tuple(self.source(which)),
            W0=self.jet.W0,
            C=self.jet.C,
            rho=self.jet.rho,
            mu=self.jet.mu,
        )

    def posterior(self) -> np.ndarray:
        """(nx, ny) grid-point probabilities, summing to one."""
        return self.filter.posterior()

    def marginal(self, axis: int) -> np.ndarray:
        """Marginal probabilities over x (``axis=0``) or y (``axis=1``)."""
        return self.filter.marginal(axis)

    def reset(self, log_prior=None) -> None:
        """Restart from ``log_prior`` (default uniform)."""
        self.filter.reset(log_prior)
