"""Wind estimation from a pitot array and the ground velocity, (2.26)-(2.27), on a ``GridFilter``.

Measurement model (2.26). A vehicle at ``x`` with ground velocity ``v`` (inertial, m/s) and 3-2-1
attitude ``(phi, theta, psi)`` carries pitot tubes along its three body axes; they read the body
components of the air velocity relative to the vehicle,

    v_rel,e(beta, v) = R^T (w(x; beta) - v),                                         (2.26)

with ``R = ^I R^B`` the body-to-inertial rotation of (3.5) (``rotation_matrix`` of
``marl_sampling.dynamics.quadrotor``). The text writes ``^I R^B`` in (2.26); applied to the
inertial vector ``w - v`` that would give inertial components, so its transpose ``^B R^I = R^T``
is the one that gives the body components ``(u, v, w)`` the tubes measure. Vehicle rotation
induces nothing in the tubes (the text's assumption).

Likelihood (2.27), with the exponent as docs/ARCHITECTURE.md corrects it:

    p(z | beta) = exp(-(v_rel - v_rel,e)^T (v_rel - v_rel,e) / sigma^2),             (2.27)

``z = (xdot, ydot, zdot, u, v, w)``: the ground velocity (GPS or motion capture, taken as exact)
and the pitot reading ``v_rel``. Note the exponent has no factor 1/2: it is a Gaussian of
per-axis std ``sigma / sqrt(2)``, so the posterior is narrower than that of a reading whose noise
is ``sigma`` (the text's choice, kept). Several readings in one ``update`` add their
log-likelihoods (independent sensors, 2.1).

Since ``R`` is orthogonal, ``|v_rel - R^T (w - v)| = |R v_rel + v - w|``: each reading is turned
once into the *measured wind* ``R v_rel + v`` and compared with every hypothesis' wind at the
vehicle. This is (2.27) exactly, evaluated in the inertial frame; ``airspeed_log_likelihood``
gives the literal body-frame form, and the tests check the two agree.

Estimators. ``WindEstimator`` runs (2.2) over the grid of a model's parameter set ``beta``:

* ``UniformWindEstimator``: ``beta = (speed, direction)`` of ``UniformWind`` (Fig. 2.3);
* ``AirwakeEstimator``: ``beta = (speed, vortex_p, vortex_s)`` of ``ShipAirwake`` (3.1.3): the
  prevailing speed and the vortex location ``p + is`` in the Z-domain of (2.12) (its physical
  position is ``ShipAirwake.vortex_xz``);
* ``DownwashEstimator``: ``beta = (induced_velocity, k, h)`` of ``RotorDownwash.quadrotor`` for
  another vehicle at a known position (3.1.4).

The airwake and downwash fields are linear in their first parameter (speed, induced velocity),
so each update evaluates the unit field once per candidate of the other parameters at the
vehicle (one numba loop, ``candidate_fields``) and scales it; with ``m`` the measured wind and
``U`` a unit field the log-likelihood is ``-(|m|^2 - 2 a m.U + a^2 |U|^2) / sigma^2``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from marl_sampling._validation import as_array, finite_scalar, non_negative, positive
from marl_sampling.dynamics.quadrotor import rotation_matrix
from marl_sampling.estimation.grid_filter import GridFilter
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import KIND_AIRWAKE, KIND_ROTOR_DOWNWASH, WindField
from marl_sampling.wind.downwash import RotorDownwash
from marl_sampling.wind.kernel import wind_batch
from marl_sampling.wind.uniform import UniformWind

# ----------------------------------------------------------------------------- (2.26)-(2.27)


def _rows(arrays: dict) -> tuple[np.ndarray, ...]:
    """Validate (n, 3) arrays (a single (3,) row broadcasts) and give them a common n."""
    arrs = {name: as_array(v, name, (-1, 3)) for name, v in arrays.items()}
    n = max(len(a) for a in arrs.values())
    out = []
    for name, a in arrs.items():
        if len(a) not in (1, n):
            raise ValueError(f"{name} must have shape (3,), (1, 3) or ({n}, 3), got {a.shape}")
        out.append(np.ascontiguousarray(np.broadcast_to(a, (n, 3))))
    return tuple(out)


def body_rotations(attitude) -> np.ndarray:
    """(n, 3, 3) body-to-inertial rotations ``^I R^B`` (3.5) of 3-2-1 ``attitude`` (n, 3), rad."""
    att = as_array(attitude, "attitude", (-1, 3))
    out = np.empty((len(att), 3, 3))
    for i in range(len(att)):
        rotation_matrix(att[i, 0], att[i, 1], att[i, 2], out[i])
    return out


def expected_airspeed(beta_wind_at_vehicle, ground_velocity, attitude) -> np.ndarray:
    """The expected pitot reading (2.26), ``R^T (w - v)``, body frame (n, 3), m/s.

    beta_wind_at_vehicle : (n, 3) the hypothesised wind at each vehicle, inertial, m/s.
    ground_velocity : (n, 3) inertial ground velocity, m/s.
    attitude : (n, 3) 3-2-1 Euler angles (phi, theta, psi), rad.
    A single (3,) row broadcasts against the others. ``R^T`` is the transpose of the text's
    ``^I R^B`` (see the module docstring).
    """
    w, v, att = _rows(
        {
            "beta_wind_at_vehicle": beta_wind_at_vehicle,
            "ground_velocity": ground_velocity,
            "attitude": attitude,
        }
    )
    rot = body_rotations(att)
    return np.einsum("nji,nj->ni", rot, w - v)


def pitot_measurement(true_wind, ground_velocity, attitude, sigma: float, rng) -> np.ndarray:
    """A three-axis pitot reading: (2.26) at the true wind plus N(0, sigma^2) noise per axis.

    true_wind, ground_velocity : (n, 3) inertial, m/s; attitude : (n, 3) rad; sigma : noise std,
    m/s, >= 0; rng : ``numpy.random.Generator``. Returns (n, 3) body-frame readings, m/s.
    """
    sigma = non_negative(sigma, "sigma")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    clean = expected_airspeed(true_wind, ground_velocity, attitude)
    if sigma == 0.0:
        return clean
    return clean + rng.normal(0.0, sigma, clean.shape)


def airspeed_log_likelihood(measured_airspeed, expected, sigma: float) -> np.ndarray:
    """Log of (2.27) (docs/ARCHITECTURE.md's exponent), summed over readings:
    ``-sum |z - e|^2 / sigma^2``.

    measured_airspeed : (n, 3) pitot readings, m/s; expected : (..., n, 3) expected readings
    (2.26) for any number of hypotheses, m/s; sigma > 0, m/s. Returns shape ``expected[..., 0, 0]``.
    """
    z = as_array(measured_airspeed, "measured_airspeed", (-1, 3))
    e = np.asarray(expected, dtype=np.float64)
    if e.ndim < 2 or e.shape[-2:] != z.shape:
        raise ValueError(f"expected must have shape (..., {len(z)}, 3), got {e.shape}")
    sigma = positive(sigma, "sigma")
    d = z - e
    return -np.sum(d * d, axis=(-2, -1)) / (sigma * sigma)


def measured_wind(ground_velocity, attitude, measured_airspeed) -> np.ndarray:
    """The wind a reading implies, ``R v_rel + v`` (n, 3), inertial, m/s: (2.26) solved for w."""
    v, att, z = _rows(
        {
            "ground_velocity": ground_velocity,
            "attitude": attitude,
            "measured_airspeed": measured_airspeed,
        }
    )
    rot = body_rotations(att)
    return np.einsum("nij,nj->ni", rot, z) + v


# ----------------------------------------------------------------------------- kernel


@njit(cache=True)
def candidate_fields(code, blocks, points, out):
    """``out[k]`` = the field of kind ``code`` with parameter block ``blocks[k]`` at ``points``.

    blocks : (K, m) one flat parameter block per candidate (the layout of the kind's ``add``);
    points : (n, 3) m; out : (K, n, 3) m/s, overwritten. Steady fields only (``t = 0``); every
    point is free (owner -1).
    """
    codes = np.full(1, code, np.int64)
    offsets = np.zeros(2, np.int64)
    offsets[1] = blocks.shape[1]
    owners = np.full(points.shape[0], -1, np.int64)
    for k in range(blocks.shape[0]):
        wind_batch(codes, offsets, blocks[k], points, owners, 0.0, out[k])


# ----------------------------------------------------------------------------- estimators


class WindEstimator:
    """Recursive Bayes (2.1)-(2.2) over a wind model's parameter grid with the likelihood (2.27).

    Subclasses define ``parameter_names``, ``_log_likelihood(points, wind_meas)`` and
    ``field(parameters)``. Common arguments: ``sigma`` (pitot noise std of (2.27), m/s, > 0),
    ``log_prior`` (on the grid, default uniform), ``process_noise`` (default std of
    ``predict()`` per parameter, in its units; default ``None``: none, the parameters are steady).
    """

    parameter_names: tuple[str, ...] = ()
    _boundary: tuple[str, ...] = ()

    def __init__(self, axes, sigma: float, log_prior=None, process_noise=None):
        name = type(self).__name__
        self.sigma = positive(sigma, f"{name}.sigma")
        self.filter = GridFilter(
            axes, log_prior, boundary=self._boundary, process_noise=process_noise
        )
        self._version = 0
        self._fields: dict = {}

    # -------------------------------------------------------------- filter steps

    def update(self, position, ground_velocity, attitude, measured_airspeed) -> bool:
        """Assimilate pitot readings at one time (2.2) with (2.26)-(2.27).

        position : (n, 3) m, where each reading was taken (the vehicle's centre);
        ground_velocity : (n, 3) inertial m/s; attitude : (n, 3) rad; measured_airspeed : (n, 3)
        body-frame pitot readings, m/s (a single (3,) row broadcasts). Returns ``True`` if the
        filter accepted the update (see ``GridFilter.update``).
        """
        name = type(self).__name__
        pos, v, att, z = _rows(
            {
                f"{name}.update position": position,
                f"{name}.update ground_velocity": ground_velocity,
                f"{name}.update attitude": attitude,
                f"{name}.update measured_airspeed": measured_airspeed,
            }
        )
        m = measured_wind(v, att, z)
        ll = self._log_likelihood(pos, m)
        self._version += 1
        return self.filter.update(ll)

    def predict(self, process_noise=None) -> None:
        """Blur the posterior by the process noise (2.1) (default: the constructor's)."""
        self._version += 1
        self.filter.predict(process_noise)

    def reset(self, log_prior=None) -> None:
        """Restart the filter from ``log_prior`` (default uniform)."""
        self._version += 1
        self.filter.reset(log_prior)

    # -------------------------------------------------------------- summaries

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        return self.filter.axes

    def parameters(self, which: str = "map") -> np.ndarray:
        """The parameter vector (d,): ``"map"`` (grid MAP) or ``"mean"`` (posterior mean)."""
        if which == "map":
            return self.filter.map()
        if which == "mean":
            return self.filter.mean()
        raise ValueError(f"which must be 'map' or 'mean', got {which!r}")

    def estimate(self, which: str = "map") -> dict:
        """``{parameter name: value}`` of the MAP (default) or posterior-mean parameters."""
        return dict(zip(self.parameter_names, map(float, self.parameters(which))))

    def wind_field(self, which: str = "map") -> WindField:
        """The model's wind field at the MAP or posterior-mean parameters (cached per state)."""
        cached = self._fields.get(which)
        if cached is not None and cached[0] == self._version:
            return cached[1]
        f = self.field(self.parameters(which))
        self._fields[which] = (self._version, f)
        return f

    def wind_estimate(self, points, which: str = "map", t: float = 0.0) -> np.ndarray:
        """The estimated wind (n, 3), m/s, at ``points`` (n, 3), m (for the controller)."""
        return self.wind_field(which).velocity(points, t)

    def posterior(self) -> np.ndarray:
        """Grid-point probabilities over ``axes``, summing to one."""
        return self.filter.posterior()

    def marginal(self, parameter) -> np.ndarray:
        """Marginal probabilities over one parameter (its name or axis index)."""
        if isinstance(parameter, str):
            if parameter not in self.parameter_names:
                raise ValueError(
                    f"parameter must be one of {self.parameter_names}, got {parameter!r}"
                )
            parameter = self.parameter_names.index(parameter)
        return self.filter.marginal(parameter)

    # -------------------------------------------------------------- model hooks

    def field(self, parameters) -> WindField:  # pragma: no cover - abstract
        raise NotImplementedError

    def _log_likelihood(self, points, wind_meas) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _linear_log_likelihood(self, amplitudes, unit, wind_meas) -> np.ndarray:
        """(2.27) for fields ``a U_k``: amplitudes (A,), unit (K, n, 3), measured winds (n, 3).

        Returns (A, K): ``-sum_i |m_i - a U_ki|^2 / sigma^2``.
        """
        mm = float(np.sum(wind_meas * wind_meas))
        mu = np.einsum("kni,ni->k", unit, wind_meas)
        uu = np.einsum("kni,kni->k", unit, unit)
        a = amplitudes[:, None]
        sq = mm - 2.0 * a * mu[None, :] + a * a * uu[None, :]
        return -np.maximum(sq, 0.0) / (self.sigma * self.sigma)


def _grid(value, name: str, lower: float | None = None, strict: bool = False) -> np.ndarray:
    arr = as_array(value, name, (-1,))
    if lower is not None and arr.size and (np.any(arr <= lower) if strict else np.any(arr < lower)):
        bound = f"> {lower}" if strict else f">= {lower}"
        raise ValueError(f"{name} must be {bound}, got {value!r}")
    return arr


class UniformWindEstimator(WindEstimator):
    """Uniform wind ``UniformWind(speed, direction)`` from pitot readings (2.26)-(2.27), Fig. 2.3.

    speeds : grid of horizontal speeds, m/s, >= 0. Default ``linspace(0, 3, 121)`` (0.025 m/s).
    directions : grid of the direction the wind blows towards, rad from +x counter-clockwise,
        uniformly spaced over one period (a periodic axis). Default 144 points from 0
        (2.5 degrees; pi/2, the truth of Fig. 2.3, is a grid point).
    vertical : the vertical wind, m/s, assumed known (default 0).
    sigma : pitot noise std of (2.27), m/s. Default 0.1 (Fig. 2.3).
    Grid defaults are assumed (the text gives none); speed reflects, direction wraps in predict.
    """

    parameter_names = ("speed", "direction")
    _boundary = ("reflect", "wrap")

    def __init__(
        self,
        speeds=None,
        directions=None,
        sigma: float = 0.1,
        vertical: float = 0.0,
        log_prior=None,
        process_noise=None,
    ):
        name = type(self).__name__
        speeds = np.linspace(0.0, 3.0, 121) if speeds is None else speeds
        directions = np.arange(144) * (2.0 * math.pi / 144) if directions is None else directions
        speeds = _grid(speeds, f"{name}.speeds", 0.0)
        directions = _grid(directions, f"{name}.directions")
        if directions.size >= 2:
            span = directions.size * (directions[1] - directions[0])
            if not math.isclose(span, 2.0 * math.pi, rel_tol=1e-6):
                raise ValueError(
                    f"{name}.directions must be uniformly spaced over one period 2 pi "
                    f"(n * spacing = 2 pi), got n * spacing = {span!r}"
                )
        self.vertical = finite_scalar(vertical, f"{name}.vertical")
        super().__init__((speeds, directions), sigma, log_prior, process_noise)
        s, d = np.meshgrid(speeds, directions, indexing="ij")
        self._winds = np.stack(
            (s * np.cos(d), s * np.sin(d), np.full_like(s, self.vertical)), axis=-1
        ).reshape(-1, 3)
        self._winds_sq = np.sum(self._winds * self._winds, axis=1)

    def _log_likelihood(self, points, wind_meas) -> np.ndarray:
        n = len(wind_meas)
        sq = np.sum(wind_meas * wind_meas) - 2.0 * (self._winds @ wind_meas.sum(axis=0))
        sq += n * self._winds_sq
        return -np.maximum(sq, 0.0).reshape(self.filter.shape) / (self.sigma * self.sigma)

    def field(self, parameters) -> UniformWind:
        speed, direction = (float(v) for v in parameters)
        return UniformWind(speed=speed, heading=direction, vertical=self.vertical)


class AirwakeEstimator(WindEstimator):
    """Ship air wake ``ShipAirwake`` (2.12)-(2.21): prevailing speed and vortex location (3.1.3).

    template : the known geometry (``step_height``, ``origin``, ``heading``, ``vortex_core``);
        its ``speed``, ``vortex_p`` and ``vortex_s`` are what is estimated. Default
        ``ShipAirwake()``.
    speeds : grid of free-stream speeds ``U_inf``, m/s, >= 0. Default ``linspace(0, 6, 61)``.
    vortex_p, vortex_s : grids of the vortex location ``p + is`` (Z-domain units of (2.12)),
        ``p > -1``, ``s > 0``. Defaults ``linspace(0.5, 4, 15)`` and ``linspace(1, 7, 13)``
        (they hold the template default p = 2, s = 4).
    sigma : pitot noise std of (2.27), m/s. Default 0.1 (as Fig. 2.3).
    Grid defaults are assumed. The field is linear in the speed: each update evaluates the
    unit-speed wake of every (p, s) candidate at the reading's position once.
    """

    parameter_names = ("speed", "vortex_p", "vortex_s")
    _boundary = ("reflect", "reflect", "reflect")

    def __init__(
        self,
        template: ShipAirwake | None = None,
        speeds=None,
        vortex_p=None,
        vortex_s=None,
        sigma: float = 0.1,
        log_prior=None,
        process_noise=None,
    ):
        name = type(self).__name__
        template = ShipAirwake() if template is None else template
        if not isinstance(template, ShipAirwake):
            raise ValueError(f"{name}.template must be a ShipAirwake, got {template!r}")
        self.template = template
        speeds = _grid(np.linspace(0.0, 6.0, 61) if speeds is None else speeds, f"{name}.speeds", 0)
        vp = _grid(
            np.linspace(0.5, 4.0, 15) if vortex_p is None else vortex_p,
            f"{name}.vortex_p",
            -1.0,
            strict=True,
        )
        vs = _grid(
            np.linspace(1.0, 7.0, 13) if vortex_s is None else vortex_s,
            f"{name}.vortex_s",
            0.0,
            strict=True,
        )
        super().__init__((speeds, vp, vs), sigma, log_prior, process_noise)
        base = dataclasses.replace(template, speed=1.0).kernel_spec().params
        p, s = np.meshgrid(vp, vs, indexing="ij")
        blocks = np.tile(base, (p.size, 1))
        blocks[:, 2] = p.ravel()  # airwake_add layout: [U_inf, h, p, s, r_c, ...]
        blocks[:, 3] = s.ravel()
        self._blocks = np.ascontiguousarray(blocks)

    def unit_fields(self, points) -> np.ndarray:
        """(K, n, 3): the unit-speed wake of each (p, s) candidate (C order) at ``points``."""
        pts = as_array(points, "points", (-1, 3))
        out = np.empty((len(self._blocks), len(pts), 3))
        candidate_fields(KIND_AIRWAKE, self._blocks, pts, out)
        return out

    def _log_likelihood(self, points, wind_meas) -> np.ndarray:
        ll = self._linear_log_likelihood(self.axes[0], self.unit_fields(points), wind_meas)
        return ll.reshape(self.filter.shape)

    def field(self, parameters) -> ShipAirwake:
        speed, p, s = (float(v) for v in parameters)
        return dataclasses.replace(self.template, speed=speed, vortex_p=p, vortex_s=s)

    def vortex_location(self, which: str = "map") -> tuple[float, float]:
        """Ship-frame ``(x, z_up)`` (m) of the estimated vortex centre."""
        return self.wind_field(which).vortex_xz


class DownwashEstimator(WindEstimator):
    """Downwash of another quadrotor, ``RotorDownwash.quadrotor`` (2.22)-(2.23), at a known
    position: its induced velocity and the shaping parameters ``k``, ``h`` (3.1.4).

    source_position : (3,) m, the other vehicle's centre; source_attitude : (3,) rad, default
        level. Both may be changed at each ``update``.
    induced_velocities : grid of ``v_i``, m/s, >= 0. Default ``linspace(0, 8, 81)`` (0.1 m/s; the
        Pelican hovers at v_h = 5.71 m/s).
    k_values : grid of ``k``, >= 0. Default ``linspace(0, 3, 13)``.
    h_values : grid of ``h``, m, > 0. Default ``(0.127,)``, the model default ``h = R``: (2.23)
        depends on ``k`` and ``h`` only through ``k / h``, so a grid over both has ridges of equal
        likelihood along ``k / h`` = const (its MAP then picks one point of the ridge, its mean
        averages along it); by default ``h`` is held and ``k`` carries the ratio. Pass an
        ``h`` grid to estimate the text's parameter set literally.
    arm_length, rotor_offset, rotor_radius : the other vehicle's geometry, m (defaults as
        ``RotorDownwash.quadrotor``: 0.21, 0.03, 0.127).
    sigma : pitot noise std of (2.27), m/s. Default 0.1 (as Fig. 2.3).
    The field is linear in ``v_i``: each update evaluates the unit-``v_i`` downwash of every
    (k, h) candidate at the reading's position once. Outside the other vehicle's wake every
    hypothesis predicts still air, so the posterior stays flat there (as in 3.1.4).
    """

    parameter_names = ("induced_velocity", "k", "h")
    _boundary = ("reflect", "reflect", "reflect")

    def __init__(
        self,
        source_position,
        source_attitude=(0.0, 0.0, 0.0),
        induced_velocities=None,
        k_values=None,
        h_values=None,
        sigma: float = 0.1,
        arm_length: float = 0.21,
        rotor_offset: float = 0.03,
        rotor_radius: float = 0.127,
        log_prior=None,
        process_noise=None,
    ):
        name = type(self).__name__
        vi = np.linspace(0.0, 8.0, 81) if induced_velocities is None else induced_velocities
        vi = _grid(vi, f"{name}.induced_velocities", 0.0)
        kv = _grid(np.linspace(0.0, 3.0, 13) if k_values is None else k_values, f"{name}.k_values")
        if np.any(kv < 0):
            raise ValueError(f"{name}.k_values must be >= 0, got {k_values!r}")
        hv = _grid(
            np.array([0.127]) if h_values is None else h_values, f"{name}.h_values", 0.0, True
        )
        self.arm_length = positive(arm_length, f"{name}.arm_length")
        self.rotor_offset = finite_scalar(rotor_offset, f"{name}.rotor_offset")
        self.rotor_radius = positive(rotor_radius, f"{name}.rotor_radius")
        super().__init__((vi, kv, hv), sigma, log_prior, process_noise)
        k, h = np.meshgrid(kv, hv, indexing="ij")
        self._kh = np.column_stack((k.ravel(), h.ravel()))
        self.source_position = None
        self.source_attitude = None
        self.set_source(source_position, source_attitude)

    def set_source(self, position, attitude=None) -> None:
        """Move the other vehicle to ``position`` (3,) m, ``attitude`` (3,) rad (default: kept)."""
        name = type(self).__name__
        pos = tuple(map(float, as_array(position, f"{name}.source_position", (3,))))
        att = self.source_attitude if attitude is None else attitude
        att = tuple(map(float, as_array(att, f"{name}.source_attitude", (3,))))
        if (pos, att) == (self.source_position, self.source_attitude):
            return
        self.source_position, self.source_attitude = pos, att
        base = self._quad(1.0, 1.0, self.rotor_radius).kernel_spec().params
        blocks = np.tile(base, (len(self._kh), 1))
        blocks[:, 2:4] = self._kh  # rotor_downwash_add layout: [n_rotors, R, k, h, ...]
        self._blocks = np.ascontiguousarray(blocks)
        self._version += 1

    def _quad(self, vi: float, k: float, h: float) -> RotorDownwash:
        return RotorDownwash.quadrotor(
            self.source_position,
            self.source_attitude,
            arm_length=self.arm_length,
            rotor_offset=self.rotor_offset,
            induced_velocity=vi,
            rotor_radius=self.rotor_radius,
            k=k,
            h=h,
        )

    def update(
        self,
        position,
        ground_velocity,
        attitude,
        measured_airspeed,
        *,
        source_position=None,
        source_attitude=None,
    ) -> bool:
        """``WindEstimator.update``, after moving the other vehicle if ``source_position`` or
        ``source_attitude`` is given."""
        if source_position is not None or source_attitude is not None:
            pos = self.source_position if source_position is None else source_position
            self.set_source(pos, source_attitude)
        return super().update(position, ground_velocity, attitude, measured_airspeed)

    def unit_fields(self, points) -> np.ndarray:
        """(K, n, 3): the unit-``v_i`` downwash of each (k, h) candidate (C order) at ``points``."""
        pts = as_array(points, "points", (-1, 3))
        out = np.empty((len(self._blocks), len(pts), 3))
        candidate_fields(KIND_ROTOR_DOWNWASH, self._blocks, pts, out)
        return out

    def _log_likelihood(self, points, wind_meas) -> np.ndarray:
        ll = self._linear_log_likelihood(self.axes[0], self.unit_fields(points), wind_meas)
        return ll.reshape(self.filter.shape)

    def field(self, parameters) -> RotorDownwash:
        vi, k, h = (float(v) for v in parameters)
        return self._quad(vi, k, h)


#: The wind estimates a pitch-stand controller can be given: the ``WindSpeedFilter``'s
#: (``"bayes"``), the true speed (``"true"``) or none (``"none"``, zero: wind-blind);
#: ``pitch_stand_v0``'s ``wind_estimate`` and the experiment of Fig. 3.8 take them.
WIND_ESTIMATES = ("bayes", "true", "none")


class WindSpeedFilter:
    """Recursive Bayes estimate of the wind speed from anemometer readings (the pitch stand of
    3.2: only the
    speed is unknown, the direction is the stand's zero-pitch axis).

    grid : increasing grid of v_inf (m/s), default 0 to 10 m/s every 0.05 m/s; sigma : the
    likelihood's sigma of (2.27) (m/s), the anemometer's noise; process_noise : random-walk std
    (m/s) of each predict step.
    """

    def __init__(self, grid=None, sigma: float = 0.5, process_noise: float = 0.01):
        grid = np.linspace(0.0, 10.0, 201) if grid is None else np.asarray(grid, float)
        self.sigma = positive(sigma, "WindSpeedFilter.sigma")
        self.process_noise = non_negative(process_noise, "WindSpeedFilter.process_noise")
        self._filter = GridFilter([grid], process_noise=self.process_noise or None)
        self.grid = self._filter.axes[0]

    def reset(self) -> None:
        """Back to the uniform prior."""
        self._filter.reset()

    def update(self, reading: float) -> float:
        """Predict (2.1), then assimilate one anemometer reading (m/s) (2.2); the new estimate."""
        z = finite_scalar(reading, "reading")
        self._filter.predict()
        self._filter.update(-((z - self.grid) ** 2) / self.sigma**2)
        return self.estimate

    @property
    def estimate(self) -> float:
        """Posterior mean of v_inf (m/s)."""
        return float(self._filter.mean()[0])

    def posterior(self) -> np.ndarray:
        """Grid-point probabilities of v_inf, summing to one."""
        return self._filter.marginal(0)


def anemometer_reading(wind_speed: float, sigma: float, rng: np.random.Generator) -> float:
    """z = v_inf + n, n ~ N(0, sigma^2) (m/s)."""
    return float(wind_speed + sigma * rng.standard_normal())
