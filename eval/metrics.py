"""Per-episode figures of merit of each env, with the names the result files use.

| env | metrics |
|---|---|
| ``target_detection_v0`` | ``captures_per_1000_steps``, ``false_declarations_per_1000_steps``, |
|                         | ``coverage_fraction``                                                 |

Each function takes an ``eval.rollout.Episode`` (curves of the shared infos) and returns a dict;
``HIGHER_IS_BETTER`` orients each metric for normalised scores.
"""

from __future__ import annotations


def target_detection(ep) -> dict:
    steps = max(ep.steps, 1)
    return {
        "captures_per_1000_steps": 1000.0 * ep.final("total_captures") / steps,
        "false_declarations_per_1000_steps": 1000.0 * ep.final("total_false_declarations") / steps,
        "coverage_fraction": ep.final("coverage"),
    }


METRICS = {"target_detection_v0": target_detection}
# the metric the leaderboard normalises and ranks by, per env
PRIMARY = {"target_detection_v0": "captures_per_1000_steps"}
HIGHER_IS_BETTER = {
    "captures_per_1000_steps": True,
    "false_declarations_per_1000_steps": False,
    "coverage_fraction": True,
    "mean_mapping_error": False,
    "max_mapping_error": False,
    "landing_error_m": False,
    "crash_rate": False,
}
# curves kept in result files (subsampled), per env
CURVES = {"target_detection_v0": ("total_captures", "coverage", "total_false_declarations")}


def episode_metrics(env_id: str, ep) -> dict:
    if env_id not in METRICS:
        raise ValueError(f"no metrics defined for env {env_id!r}")
    return METRICS[env_id](ep)
