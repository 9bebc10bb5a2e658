"""The pitch-stand experiment of section 3.2 (Fig. 3.8) as functions that return trajectories.

* ``open_loop_settling``: Fig. 3.8(a), equal rotor speeds, no control: the stand settles at
  theta = pi/2, where both rotor axes face the wind (equal thrusts and, by (3.33), no flap).
* ``closed_loop_tracking``: Fig. 3.8(b)–(c), the feedback linearization (3.43) with a PID outer
  loop holds theta = pi/4 in a uniform wind, with noisy measurements of the pitch, its rate and
  the wind, the wind speed estimated by the recursive Bayesian filter ``WindSpeedFilter``.

Each returns a ``PitchRecord`` plus figures of merit; the figure lives in
``eval/reproduce/figures/pitch.py`` and the assertions in ``tests/envs/test_pitch_stand.py``. The
wind-estimate modes are ``marl_sampling.estimation.wind_estimator.WIND_ESTIMATES``
(``pitch_stand_v0``'s ``wind_estimate`` takes the same).

The text gives no numbers for this experiment; assumed here: a 4 m/s wind, the stand starting at
rest at theta = 0, a common rotor speed Omega = 500 rad/s, 10 s at a 0.01 s control and RK4
period, measurement noise of 0.005 rad (pitch), 0.02 rad/s (rate) and 0.5 m/s (anemometer)
standard deviation.

Wind-speed estimator (``WindSpeedFilter``). The text: "the wind field is estimated using a
recursive Bayesian filter ... the wind direction is known, and only the wind magnitude must be
estimated". The measurement assumed is an anemometer on the stand's fixed base that reads the
wind speed with Gaussian noise, z = v_inf + n. The filter runs (2.1)–(2.2) on a grid of v_inf
(``estimation.grid_filter.GridFilter``) with the likelihood in the form of (2.27),
p(z | v) = exp(-(z - v)^2 / sigma^2) (no factor 1/2, the text's choice, as in
``estimation.wind_estimator``), and a small random-walk process noise in the predict step so
that the posterior never collapses. The estimate is the posterior mean. (The filter lives in
``marl_sampling/estimation/wind_estimator.py``.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eval.reproduce.experiments.flight import settling_time
from marl_sampling._validation import finite_scalar, non_negative, one_of, positive
from marl_sampling.control.pitch_control import PitchFeedbackLinearization, PitchGains
from marl_sampling.dynamics.pitch_stand import PitchStandParams, rk4_step
from marl_sampling.estimation.wind_estimator import (
    WIND_ESTIMATES,
    WindSpeedFilter,
    anemometer_reading,
)

#: The wind estimates of ``closed_loop_tracking`` (``WIND_ESTIMATES``; the old name).
ESTIMATES = WIND_ESTIMATES


@dataclass
class PitchRecord:
    """A pitch-stand run: t (T,) s; states (T, 2) [theta, theta_dot]; speeds (T, 2) rotor
    speeds (rad/s, held over the step that starts at t); wind_estimate (T,) m/s (the
    controller's, NaN in open loop); posterior (T, G) the wind-speed posterior over ``grid``
    (None without the Bayes filter); target (rad, NaN in open loop); wind_speed (m/s)."""

    t: np.ndarray
    states: np.ndarray
    speeds: np.ndarray
    wind_estimate: np.ndarray
    posterior: np.ndarray | None
    grid: np.ndarray | None
    target: float
    wind_speed: float


def _steps(duration, dt):
    duration = positive(duration, "duration")
    dt = positive(dt, "dt")
    return int(round(duration / dt)), dt


def open_loop_settling(
    wind_speed: float = 4.0,
    duration: float = 10.0,
    dt: float = 0.01,
    theta0: float = 0.0,
    nominal_speed: float = 500.0,
    band: float = 0.02,
    params: PitchStandParams | None = None,
):
    """Fig. 3.8(a): both rotors at ``nominal_speed`` rad/s, no control, from rest at ``theta0``.

    Returns (record, merits): ``final_theta`` (rad), ``final_error`` |theta - pi/2| (rad),
    ``overshoot`` max theta - pi/2 (rad), ``settling_s`` into ``band`` rad of pi/2.
    """
    params = params or PitchStandParams()
    steps, dt = _steps(duration, dt)
    wind = non_negative(wind_speed, "wind_speed")
    omega = positive(nominal_speed, "nominal_speed")
    t = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, 2))
    states[0] = (finite_scalar(theta0, "theta0"), 0.0)
    speeds = np.full((steps + 1, 2), omega)
    x = states[:1].copy()
    for k in range(steps):
        x = rk4_step(x, speeds[k : k + 1], wind, dt, params)
        states[k + 1] = x[0]
    record = PitchRecord(t, states, speeds, np.full(steps + 1, np.nan), None, None, math.nan, wind)
    err = np.abs(states[:, 0] - 0.5 * math.pi)
    merits = {
        "final_theta": float(states[-1, 0]),
        "final_error": float(err[-1]),
        "overshoot": float(np.max(states[:, 0]) - 0.5 * math.pi),
        "settling_s": settling_time(t, err, band),
    }
    return record, merits


def closed_loop_tracking(
    target: float = math.pi / 4,
    wind_speed: float = 4.0,
    duration: float = 10.0,
    dt: float = 0.01,
    theta0: float = 0.0,
    nominal_speed: float = 500.0,
    angle_noise: float = 0.005,
    rate_noise: float = 0.02,
    anemometer_noise: float = 0.5,
    estimate: str = "bayes",
    band: float = 0.05,
    seed: int | None = 0,
    params: PitchStandParams | None = None,
    gains: PitchGains | None = None,
):
    """Fig. 3.8(b)–(c): (3.43) + PID holds ``target`` rad in a ``wind_speed`` m/s wind.

    The controller sees the pitch and its rate with Gaussian noise (std ``angle_noise`` rad,
    ``rate_noise`` rad/s) and a wind speed that is, by ``estimate``: ``"bayes"`` the
    ``WindSpeedFilter`` estimate from anemometer readings of std ``anemometer_noise`` m/s (one
    per control step, as the text), ``"true"`` the true speed, ``"none"`` zero (wind-blind).
    The plant is the full model (3.37). Randomness from ``numpy.random.default_rng(seed)``.

    Returns (record, merits): ``overshoot`` max theta - target (rad), ``settling_s`` into
    ``band`` rad of the target, ``rms_error`` and ``max_error`` |theta - target| over the second
    half (rad), ``final_wind_estimate`` (m/s), ``wind_estimate_error`` (m/s, final).
    """
    params = params or PitchStandParams()
    one_of(estimate, "estimate", WIND_ESTIMATES)
    steps, dt = _steps(duration, dt)
    target = finite_scalar(target, "target")
    wind = non_negative(wind_speed, "wind_speed")
    noise = np.array(
        [non_negative(angle_noise, "angle_noise"), non_negative(rate_noise, "rate_noise")]
    )
    an_noise = positive(anemometer_noise, "anemometer_noise")
    rng = np.random.default_rng(seed)
    ctrl = PitchFeedbackLinearization(params, gains, nominal_speed)
    filt = WindSpeedFilter(sigma=an_noise) if estimate == "bayes" else None
    x0 = (finite_scalar(theta0, "theta0"), 0.0)
    record = _track(ctrl, filt, estimate, target, wind, x0, steps, dt, noise, an_noise, rng, params)
    return record, tracking_merits(record, band)


def _track(ctrl, filt, estimate, target, wind, x0, steps, dt, noise, an_noise, rng, params):
    """The simulation loop of ``closed_loop_tracking`` (the reference: the constant ``target``):
    the wind estimate of the step, noisy measurements, the controller's rotor speeds, RK4."""
    t = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, 2))
    speeds = np.empty((steps + 1, 2))
    west = np.empty(steps + 1)
    post = np.empty((steps + 1, len(filt.grid))) if filt is not None else None
    states[0] = x0
    x = states[:1].copy()
    for k in range(steps + 1):
        if filt is not None:
            v_hat = filt.update(anemometer_reading(wind, an_noise, rng))
            post[k] = filt.posterior()
        else:
            v_hat = wind if estimate == "true" else 0.0
        west[k] = v_hat
        measured = x + noise * rng.standard_normal((1, 2))
        speeds[k] = ctrl.rotor_speeds(measured, target, max(v_hat, 0.0), dt)[0]
        if k < steps:
            x = rk4_step(x, speeds[k : k + 1], wind, dt, params)
            states[k + 1] = x[0]
    return PitchRecord(
        t, states, speeds, west, post, None if filt is None else filt.grid, target, wind
    )


def tracking_merits(record: PitchRecord, band: float) -> dict:
    """The merits of ``closed_loop_tracking`` (its docstring lists them) from its record."""
    t, states, west = record.t, record.states, record.wind_estimate
    target, wind = record.target, record.wind_speed
    err = np.abs(states[:, 0] - target)
    half = (len(t) - 1) // 2
    return {
        "overshoot": float(np.max(states[:, 0]) - target),
        "settling_s": settling_time(t, err, band),
        "rms_error": float(np.sqrt(np.mean(err[half:] ** 2))),
        "max_error": float(np.max(err[half:])),
        "final_wind_estimate": float(west[-1]),
        "wind_estimate_error": float(abs(west[-1] - wind)),
    }
