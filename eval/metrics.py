"""Per-episode figures of merit of each env, with the names the result files use.

| env | metrics |
|---|---|
| ``target_detection_v0`` | ``captures_per_1000_steps``, ``false_declarations_per_1000_steps``, |
|                         | ``coverage_fraction``                                                 |
| ``gp_coverage_v0``      | ``mean_mapping_error``, ``max_mapping_error`` (space-time, Fig. 5.7)  |
| ``pitch_stand_v0``      | ``tracking_rms_rad`` (second half), ``crash_rate``, ``return``        |
| ``proximity_flight_v0`` | ``return`` (mean per-agent return), ``goal_rate``, ``crash_rate``,     |
|                         | ``downwash_exposure`` ((m/s) s)                                       |
| ``quadrotor_wind_v0``   | ``crash_rate``, ``success_rate``, ``return``; ``ship_landing``:       |
|                         | ``landing_error_m`` (final distance to the pad); other tasks:         |
|                         | ``final_error_m`` (final distance to the target)                      |

``success_rate`` of ``quadrotor_wind_v0`` is the task's terminal criterion: ``ship_landing``, the
episode ended in a landing (``is_success`` at its last step); ``hover``, ``waypoint``,
``proximity``, the episode ran to its horizon without a failure and ``is_success`` (within
``success_radius`` of the target) held at every step of its last ``SUCCESS_HOLD_S`` = 1 s
(the env's ``time`` info gives the step length). The maximum of ``is_success`` over the episode,
the definition before, scored a hover that passed the target and then crashed as a success.

``RANGES`` bounds what a stored metric can be (fractions in [0, 1], errors and rates
non-negative); the result-file validation refuses a value outside it.

Each function takes an ``eval.rollout.Episode`` (curves of the shared infos) and returns a dict;
``HIGHER_IS_BETTER`` orients each metric for normalised scores.
"""

from __future__ import annotations

import numpy as np

from marl_sampling.estimation.lrt import MAX_DECLARATIONS


def target_detection(ep) -> dict:
    steps = max(ep.steps, 1)
    return {
        "captures_per_1000_steps": 1000.0 * ep.final("total_captures") / steps,
        "false_declarations_per_1000_steps": 1000.0 * ep.final("total_false_declarations") / steps,
        "coverage_fraction": ep.final("coverage"),
    }


def gp_coverage(ep) -> dict:
    return {
        "mean_mapping_error": ep.final("space_time_mean_error"),
        "max_mapping_error": ep.final("space_time_max_error"),
    }


def pitch_stand(ep) -> dict:
    err = ep.curves["error"]
    half = err[len(err) // 2 :]
    return {
        "tracking_rms_rad": float(np.sqrt(np.mean(half**2))),
        "crash_rate": float(ep.curves["crashed"].max()),
        "return": float(ep.curves["reward"].sum()),
    }


def proximity_flight(ep) -> dict:
    return {
        "return": float(ep.curves["team_reward"].sum()),
        "goal_rate": ep.final("team_reached_fraction"),
        "crash_rate": ep.final("team_crash_fraction"),
        "downwash_exposure": ep.final("team_exposure"),
    }


SUCCESS_HOLD_S = 1.0


def quadrotor_wind(ep, config=None) -> dict:
    task = (config or {}).get("task", "hover")
    crashed = ep.final("crashed")
    success = ep.curves["is_success"]
    if task == "ship_landing":
        succeeded = bool(success[-1])
        error = {"landing_error_m": ep.final("position_error")}
    else:
        time = ep.curves["time"]
        dt = time[-1] / len(time) if len(time) else 0.0
        hold = max(1, int(np.ceil(SUCCESS_HOLD_S / dt - 1e-9))) if dt > 0 else 1
        # a failure ends the episode early; a survivor runs to the horizon
        succeeded = not crashed and len(success) >= hold and bool(np.all(success[-hold:]))
        error = {"final_error_m": ep.final("position_error")}
    return {
        **error,
        "crash_rate": crashed,
        "success_rate": float(succeeded),
        "return": float(ep.curves["reward"].sum()),
    }


METRICS = {
    "quadrotor_wind_v0": quadrotor_wind,
    "proximity_flight_v0": proximity_flight,
    "target_detection_v0": target_detection,
    "gp_coverage_v0": gp_coverage,
    "pitch_stand_v0": pitch_stand,
}
# the metric the leaderboard normalises and ranks by, per env
PRIMARY = {
    "quadrotor_wind_v0": "return",
    # the task's own objective (progress, exposure, collisions, goal, crash): crash_rate alone
    # ranks a vehicle that never moves first
    "proximity_flight_v0": "return",
    "target_detection_v0": "captures_per_1000_steps",
    "gp_coverage_v0": "mean_mapping_error",
    "pitch_stand_v0": "tracking_rms_rad",
}
HIGHER_IS_BETTER = {
    "captures_per_1000_steps": True,
    "false_declarations_per_1000_steps": False,
    "coverage_fraction": True,
    "mean_mapping_error": False,
    "max_mapping_error": False,
    "landing_error_m": False,
    "final_error_m": False,
    "crash_rate": False,
    "tracking_rms_rad": False,
    "return": True,
    "goal_rate": True,
    "downwash_exposure": False,
    "success_rate": True,
}
UNIT = (0.0, 1.0)
NON_NEGATIVE = (0.0, float("inf"))
# the tracker declares at most MAX_DECLARATIONS targets a step: a capture or a false one each
DECLARATIONS = (0.0, 1000.0 * MAX_DECLARATIONS)
RANGES = {
    "captures_per_1000_steps": DECLARATIONS,
    "false_declarations_per_1000_steps": DECLARATIONS,
    "coverage_fraction": UNIT,
    "mean_mapping_error": NON_NEGATIVE,
    "max_mapping_error": NON_NEGATIVE,
    "landing_error_m": NON_NEGATIVE,
    "final_error_m": NON_NEGATIVE,
    "crash_rate": UNIT,
    "tracking_rms_rad": NON_NEGATIVE,
    "goal_rate": UNIT,
    "downwash_exposure": NON_NEGATIVE,
    "success_rate": UNIT,
}
# curves kept in result files (subsampled), per env
CURVES = {
    "quadrotor_wind_v0": ("position_error",),
    "proximity_flight_v0": ("team_reached_fraction", "team_crash_fraction", "team_exposure"),
    "target_detection_v0": ("total_captures", "coverage", "total_false_declarations"),
    "gp_coverage_v0": ("mean_error", "max_error"),
    "pitch_stand_v0": ("theta", "target"),
}


def episode_metrics(env_id: str, ep, config=None) -> dict:
    """The metrics of ``ep`` on ``env_id`` with config overrides ``config`` (the task of
    ``quadrotor_wind_v0``; the env's defaults when None)."""
    if env_id not in METRICS:
        raise ValueError(f"no metrics defined for env {env_id!r}")
    if env_id == "quadrotor_wind_v0":
        return quadrotor_wind(ep, config)
    return METRICS[env_id](ep)
