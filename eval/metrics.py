"""Per-episode figures of merit of each env, with the names the result files use.

| env | metrics |
|---|---|
| ``target_detection_v0`` | ``captures_per_1000_steps``, ``false_declarations_per_1000_steps``, |
|                         | ``coverage_fraction``                                                 |
| ``gp_coverage_v0``, v1  | ``mean_mapping_error``, ``max_mapping_error`` (space-time, Fig. 5.7)  |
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

The names, each metric's direction and range, the primary metric and the curves a result file
keeps are the env's record (``marl_sampling.registry.spec(env_id)``, written in
``marl_sampling/envs/__init__.py``); this module computes them. Each function takes an
``eval.rollout.Episode`` (curves of the shared infos) and the config overrides, and returns a
dict; ``episode_metrics`` checks it against the record. With ``action_repeat`` = k in the config,
``ep`` counts decisions: a rate per step is per env step (``env_steps``), a sum over the episode
(``return``) is the same sum (a decision's reward is its steps'), so the metrics are the task's
at any k.
"""

from __future__ import annotations

import numpy as np

from marl_sampling.registry import inherited, spec


def env_steps(ep, env_id: str, config=None) -> int:
    """The env steps (of ``dt``) an episode of ``ep.steps`` decisions took: k per decision
    (``action_repeat``), the last decision cut at the horizon (``target_detection_v0`` ends
    only there)."""
    config = config or {}
    k = config.get("action_repeat", 1)
    if k == 1:
        return ep.steps
    horizon = config.get("horizon", spec(env_id).config_class().horizon)
    return min(ep.steps * k, horizon)


def target_detection(ep, config=None) -> dict:
    steps = max(env_steps(ep, "target_detection_v0", config), 1)
    return {
        "captures_per_1000_steps": 1000.0 * ep.final("total_captures") / steps,
        "false_declarations_per_1000_steps": 1000.0 * ep.final("total_false_declarations") / steps,
        "coverage_fraction": ep.final("coverage"),
    }


def gp_coverage(ep, config=None) -> dict:
    return {
        "mean_mapping_error": ep.final("space_time_mean_error"),
        "max_mapping_error": ep.final("space_time_max_error"),
    }


def pitch_stand(ep, config=None) -> dict:
    err = ep.curves["error"]
    half = err[len(err) // 2 :]
    return {
        "tracking_rms_rad": float(np.sqrt(np.mean(half**2))),
        "crash_rate": float(ep.curves["crashed"].max()),
        "return": float(ep.curves["reward"].sum()),
    }


def proximity_flight(ep, config=None) -> dict:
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


# env id -> the function that computes its metrics (the names, directions and ranges are the
# env's record, ``marl_sampling.registry.spec(env_id).metrics``); a later version of an env
# (``gp_coverage_v1``) is served by its previous version's entry (``registry.inherited``)
FUNCTIONS = {
    "quadrotor_wind_v0": quadrotor_wind,
    "proximity_flight_v0": proximity_flight,
    "target_detection_v0": target_detection,
    "gp_coverage_v0": gp_coverage,
    "pitch_stand_v0": pitch_stand,
}


def episode_metrics(env_id: str, ep, config=None) -> dict:
    """The metrics of ``ep`` on ``env_id`` with config overrides ``config`` (the task of
    ``quadrotor_wind_v0``; the env's defaults when None); every name one of the env's record,
    the primary one always there."""
    record = spec(env_id)
    key = inherited(FUNCTIONS, env_id)
    if key is None:
        raise ValueError(f"no metrics defined for env {env_id!r}")
    metrics = FUNCTIONS[key](ep, config)
    unknown = sorted(set(metrics) - set(record.metric_names))
    if unknown or record.primary not in metrics:
        raise ValueError(
            f"metrics of {env_id}: {sorted(metrics)} do not fit its record "
            f"{list(record.metric_names)} (primary {record.primary})"
        )
    return metrics


def primary(env_id: str) -> str:
    """The metric the leaderboard normalises and ranks ``env_id`` by (its record's)."""
    return spec(env_id).primary


def higher_is_better(env_id: str, metric: str) -> bool:
    """The direction of ``metric`` on ``env_id`` (its record's)."""
    return spec(env_id).metric(metric).higher_is_better
