"""The environments, registered with ``marl_sampling.registry`` (import of this package is cheap:
each env module is imported when it is first made).

This module holds one record per env (``marl_sampling.registry.EnvSpec``): its id, module,
kind, Gymnasium registration, metrics with their directions and ranges, the primary metric, the
curves a result file keeps and the config of a short episode. ``eval``, ``train`` and the tests
read them from here (``marl_sampling.registry.spec(env_id)``); an env's metric functions are in
``eval/metrics.py``, its soak settings in ``eval/perf/soak.toml``, its scenarios in
``eval/leaderboard/suites/*.toml``, and each baseline declares the envs it supports.

PettingZoo-style modules: ``from marl_sampling.envs import target_detection_v0``, then
``target_detection_v0.parallel_env(**config)`` or ``target_detection_v0.env(**config)`` (AEC);
the single-agent ``quadrotor_wind_v0`` and ``pitch_stand_v0`` have ``env(**config)`` (a
``gymnasium.Env``). ``register_gymnasium_envs`` is the ``gymnasium.envs`` entry point declared in
``pyproject.toml``.
"""

import math

from marl_sampling.registry import Metric, register, registered_envs, spec

INF = math.inf
# the tracker declares at most MAX_DECLARATIONS = 4 targets a step (a capture or a false one
# each; marl_sampling/estimation/lrt.py, not imported here: it pulls in scipy); a test checks it
DECLARATIONS_PER_1000_STEPS = 1000.0 * 4


def _fraction(name: str, higher_is_better: bool, of: str) -> Metric:
    return Metric(name, higher_is_better, 0.0, 1.0, f"fraction of {of}, 0-1")


def _non_negative(name: str, unit: str, higher_is_better: bool = False) -> Metric:
    return Metric(name, higher_is_better, 0.0, INF, unit)


CRASH_RATE = _fraction("crash_rate", False, "episodes with a crash")
# the sum of the (team) reward over the episode
RETURN = Metric("return", True, unit="reward summed over the episode")

register(
    "target_detection_v0",
    "marl_sampling.envs.target_detection",
    metrics=(
        Metric(
            "captures_per_1000_steps",
            True,
            0.0,
            DECLARATIONS_PER_1000_STEPS,
            "captures / 1000 steps",
        ),
        Metric(
            "false_declarations_per_1000_steps",
            False,
            0.0,
            DECLARATIONS_PER_1000_STEPS,
            "false declarations / 1000 steps",
        ),
        _fraction("coverage_fraction", True, "cells seen at least once"),
    ),
    primary="captures_per_1000_steps",
    curves=("total_captures", "coverage", "total_false_declarations"),
    short={"horizon": 150},
)
register(
    "gp_coverage_v0",
    "marl_sampling.envs.gp_coverage",
    # (2.7): the posterior variance of the unit-variance field, a fraction of its prior
    metrics=(
        _non_negative("mean_mapping_error", "posterior variance (2.7), prior 1"),
        _non_negative("max_mapping_error", "posterior variance (2.7), prior 1"),
    ),
    primary="mean_mapping_error",
    curves=("mean_error", "max_error"),
    # 72 steps of the default dt = 0.25 h: past the window of the default map (about 17 h:
    # C_t >= 1e-4 with tau = 4 h), so the oldest measurements go stale and are dropped
    short={"horizon": 72},
)
# v1: agents quad_i, the K = 3 nearest teammates by default; v0's code and record
register("gp_coverage_v1", "marl_sampling.envs.gp_coverage_v1", previous="gp_coverage_v0")
register(
    "pitch_stand_v0",
    "marl_sampling.envs.pitch_stand",
    kind="gymnasium",
    gymnasium_id="marl_sampling/PitchStand-v0",
    vector_entry_point="vector_env",
    max_episode_steps=500,  # the default horizon (tests/envs/test_conventions.py checks it)
    metrics=(_non_negative("tracking_rms_rad", "rad"), CRASH_RATE, RETURN),
    primary="tracking_rms_rad",
    curves=("theta", "target"),
    short={"horizon": 150},
)
register(
    "proximity_flight_v0",
    "marl_sampling.envs.proximity_flight",
    metrics=(
        RETURN,
        _fraction("goal_rate", True, "vehicles at their goal"),
        CRASH_RATE,
        _non_negative("downwash_exposure", "(m/s) s"),
    ),
    # the task's own objective (progress, exposure, collisions, goal, crash): crash_rate alone
    # ranks a vehicle that never moves first
    primary="return",
    curves=("team_reached_fraction", "team_crash_fraction", "team_exposure"),
    short={"horizon": 150},
)
register(
    "quadrotor_wind_v0",
    "marl_sampling.envs.quadrotor_wind",
    kind="gymnasium",
    gymnasium_id="marl_sampling/QuadrotorWind-v0",
    vector_entry_point="vector_env",
    max_episode_steps=500,  # the default horizon (tests/envs/test_conventions.py checks it)
    metrics=(
        _non_negative("landing_error_m", "m"),  # ship_landing
        _non_negative("final_error_m", "m"),  # the other tasks
        CRASH_RATE,
        _fraction("success_rate", True, "episodes that met the task's criterion"),
        RETURN,
    ),
    primary="return",
    curves=("position_error",),
    short={"horizon": 150},
)


def gymnasium_ids() -> tuple:
    """The Gymnasium ids of the registered Gymnasium envs, sorted."""
    return tuple(sorted(s.gymnasium_id for s in map(spec, registered_envs()) if s.gymnasium_id))


def register_gymnasium_envs() -> tuple:
    """Gymnasium's plugin hook (the ``gymnasium.envs`` entry point of ``pyproject.toml``): the
    ids are registered when this package is imported; returns them."""
    import gymnasium

    ids = gymnasium_ids()
    missing = [i for i in ids if i not in gymnasium.registry]
    if missing:
        raise RuntimeError(f"Gymnasium ids not registered: {missing}")
    return ids
