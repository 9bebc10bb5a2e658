"""Same seed, same episode, bit for bit: every registered env in every published configuration.

For every scenario of ``eval/leaderboard/suites/*.toml`` (plus the extra cases below: quadrotor
mode and every target-motion model of ``target_detection_v0``, both action modes of
``quadrotor_wind_v0``) ``check_determinism`` plays whole episodes, shortened through the config's
episode-length field only (the env record's ``short``: ``horizon``), under one
seeded action sequence:

* two fresh envs reset with the same seed give identical observations, rewards, terminations,
  truncations, infos (numbers bit for bit, strings, arrays, nested dicts) and ``state()`` at
  every step, from ``reset`` to the end of the episode;
* ``reset(seed=s)`` on an env that has just finished an episode replays that episode exactly;
* a different seed gives a different episode.

``play`` and ``assert_same`` are generic over PettingZoo parallel envs and Gymnasium envs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard.suites import all_scenarios
from marl_sampling import registry

MIN_STEPS = 24  # "a few dozen": an episode shorter than this must have ended by termination

OBSTACLES = [[-2.0, 2.0, 1.0], [2.5, -1.5, 1.2], [0.0, 0.0, 0.6]]
EXTRA = {
    "td-static": ("target_detection_v0", {"target_motion": "static", "n_vehicles": 4}),
    "td-random-walk": ("target_detection_v0", {"target_motion": "random_walk", "n_vehicles": 4}),
    "td-rolling": ("target_detection_v0", {"target_motion": "rolling", "obstacles": OBSTACLES}),
    "td-quadrotor": ("target_detection_v0", {"dynamics": "quadrotor", "n_vehicles": 4}),
    "td-quadrotor-rolling": (
        "target_detection_v0",
        {
            "dynamics": "quadrotor",
            "n_vehicles": 3,
            "target_motion": "rolling",
            "obstacles": OBSTACLES,
            "wind": {"airwake": {"speed": 4.0}, "dryden": {"sigma": 1.0}},
        },
    ),
    "gp-quadrotor": ("gp_coverage_v1", {"dynamics": "quadrotor", "n_vehicles": 3}),
    # the previous version, which the suites no longer run (its episodes are also recorded:
    # tests/data/episodes_gp_coverage_v0.json)
    "gp-v0": ("gp_coverage_v0", {}),
    "gp-v0-unknown-scales": ("gp_coverage_v0", {"scales_known": False, "n_vehicles": 3}),
    "qw-waypoint-attitude": ("quadrotor_wind_v0", {"task": "waypoint", "action_mode": "attitude"}),
    "qw-ship-attitude": ("quadrotor_wind_v0", {"task": "ship_landing", "action_mode": "attitude"}),
}


def cases() -> dict[str, tuple[str, dict]]:
    out = {sc.id: (sc.env, dict(sc.config)) for sc in all_scenarios().values()}
    out.update(EXTRA)
    return out


def shortened(env_id: str, config: dict) -> dict:
    """``config`` with the env record's short episode (``EnvSpec.short``: a ``horizon`` in env
    steps) applied, as many decisions long under the config's ``action_repeat`` k as it is
    steps at k = 1 (the horizon times k)."""
    k = config.get("action_repeat", 1)
    return {**config, **{key: v * k for key, v in registry.spec(env_id).short_config.items()}}


# ----------------------------------------------------------------------------- generic helpers


def _hover_biased(space, rng, env):
    """quadrotor_wind_v0: small random actions about hover, so an episode reaches truncation
    (uniform rotor actions flip the vehicle within a few steps)."""
    c = env.cfg
    q = c.quadrotor
    hover = 2.0 * (q.hover_force - q.force_min) / (q.force_max - q.force_min) - 1.0
    centre = np.array([0.0, 0.0, 0.0, hover]) if c.action_mode == "attitude" else np.full(4, hover)
    return np.clip(centre + rng.uniform(-0.05, 0.05, 4), -1.0, 1.0).astype(space.dtype)


def _uniform(space, rng, env):
    return rng.uniform(space.low, space.high).astype(space.dtype)


def _state(env):
    """``env.state()`` of a ParallelEnv, the ``state`` property of a Gymnasium env, or None."""
    s = getattr(env, "state", None)
    if s is None:
        return None
    return np.array(s() if callable(s) else s, copy=True)


def play(env, seed: int, action_seed: int, max_steps: int = 10_000) -> list:
    """One whole episode from ``reset(seed=seed)``; actions from ``default_rng(action_seed)``.

    Returns a list of records, the first ``("reset", obs, info, state)``, then one
    ``("step", action, obs, reward, terminated, truncated, info, state)`` per step. Parallel
    envs: dicts keyed by agent; actions for the live agents, in ``possible_agents`` order.
    """
    rng = np.random.default_rng(action_seed)
    kind = "parallel" if hasattr(env, "possible_agents") else "gymnasium"
    draw = _hover_biased if env.metadata.get("name") == "quadrotor_wind_v0" else _uniform
    obs, info = env.reset(seed=seed)
    trace = [("reset", obs, info, _state(env))]
    for _ in range(max_steps):
        if kind == "parallel":
            live = [a for a in env.possible_agents if a in env.agents]
            action = {a: draw(env.action_space(a), rng, env) for a in live}
        else:
            action = draw(env.action_space, rng, env)
        obs, reward, term, trunc, info = env.step(action)
        trace.append(("step", action, obs, reward, term, trunc, info, _state(env)))
        done = not env.agents if kind == "parallel" else (term or trunc)
        if done:
            return trace
    raise AssertionError(f"episode did not end within {max_steps} steps")


def _same(a, b) -> str | None:
    """None if ``a`` and ``b`` are identical (floats bit for bit, NaN equal to NaN), else where
    and how they differ."""
    if isinstance(a, dict) or isinstance(b, dict):
        if not (isinstance(a, dict) and isinstance(b, dict)):
            return f"dict vs {type(b).__name__}"
        if list(a) != list(b):
            return f"keys {list(a)} vs {list(b)}"
        for k in a:
            why = _same(a[k], b[k])
            if why:
                return f"[{k!r}] {why}"
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return f"lengths {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            why = _same(x, y)
            if why:
                return f"[{i}] {why}"
        return None
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        if x.shape != y.shape or x.dtype != y.dtype:
            return f"array {x.shape} {x.dtype} vs {y.shape} {y.dtype}"
        if x.dtype.kind in "fc":
            if not (x.tobytes() == y.tobytes() or np.array_equal(x, y, equal_nan=True)):
                i = np.argwhere(~((x == y) | (np.isnan(x) & np.isnan(y))))[0]
                return f"array differs at {tuple(i)}: {x[tuple(i)]!r} vs {y[tuple(i)]!r}"
            return None
        return None if np.array_equal(x, y) else "array differs"
    if type(a) is not type(b):
        return f"type {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return None
    return None if a == b else f"{a!r} vs {b!r}"


def assert_same(first: list, second: list, label: str = "") -> None:
    assert len(first) == len(second), f"{label}: {len(first)} vs {len(second)} records"
    for k, (r1, r2) in enumerate(zip(first, second)):
        why = _same(r1, r2)
        assert why is None, f"{label}: record {k} ({r1[0]}) differs: {why}"


def episode_end(trace: list) -> tuple[int, bool, bool]:
    """(steps, any termination, truncation at the last step) of a trace."""
    steps = trace[1:]
    if isinstance(trace[-1][4], dict):  # a parallel env: per-agent flags
        terminated = any(any(r[4].values()) for r in steps)
        return len(steps), terminated, any(trace[-1][5].values())
    return len(steps), bool(trace[-1][4]), bool(trace[-1][5])


def check_determinism(env_id: str, config: dict, seed: int = 3, action_seed: int = 11) -> None:
    """The three properties of the module docstring for ``make(env_id, **config)``."""
    env_a = marl_sampling.make(env_id, **config)
    env_b = marl_sampling.make(env_id, **config)
    first = play(env_a, seed, action_seed)
    assert_same(first, play(env_b, seed, action_seed), f"{env_id}: two envs, seed {seed}")
    # env_a has finished an episode: reset(seed) must replay the first one exactly
    assert_same(first, play(env_a, seed, action_seed), f"{env_id}: reset(seed) after an episode")
    steps, terminated, truncated = episode_end(first)
    assert truncated or terminated, f"{env_id}: the episode neither truncated nor terminated"
    assert steps >= MIN_STEPS or terminated, f"{env_id}: only {steps} steps"
    other = play(env_b, seed + 1, action_seed)
    assert any(_same(r1, r2) for r1, r2 in zip(first, other)) or len(first) != len(other), (
        f"{env_id}: seeds {seed} and {seed + 1} gave the same episode"
    )
    for env in (env_a, env_b):
        env.close()


CASES = cases()


@pytest.mark.parametrize("case", sorted(CASES))
def test_same_seed_same_episode(case):
    env_id, config = CASES[case]
    check_determinism(env_id, shortened(env_id, config))


def test_cases_cover_every_env_and_target_motion():
    envs = {env_id for env_id, _ in CASES.values()}
    assert envs == set(marl_sampling.registered_envs())
    motions = {c.get("target_motion", "random_walk") for e, c in CASES.values() if "target" in e}
    assert motions == {"random_walk", "static", "rolling"}
    assert any(c.get("dynamics") == "quadrotor" for e, c in CASES.values() if "target" in e)
    for env_id in envs:
        assert registry.spec(env_id).kind in ("parallel", "gymnasium")
        short = registry.spec(env_id).short_config
        assert set(short) == {"horizon"}, env_id


def test_most_episodes_reach_truncation():
    """The shortened episodes above do reach the truncation (not only terminations)."""
    for env_id in ("quadrotor_wind_v0", "pitch_stand_v0", "proximity_flight_v0"):
        env = marl_sampling.make(env_id, **shortened(env_id, {}))
        _, _, truncated = episode_end(play(env, 0, 0))
        assert truncated, env_id


def test_the_comparison_sees_differences():
    """``_same`` reports the differences the checks rely on (and none for equal records)."""
    assert _same({"a": 1.0, "b": "x"}, {"a": 1.0, "b": "x"}) is None
    assert _same({"a": 1.0}, {"a": 1.0 + 1e-16 * 3}) is not None
    assert _same({"e": "none"}, {"e": "flip"}) is not None
    assert _same(np.array([np.nan, 1.0]), np.array([np.nan, 1.0])) is None
    assert _same(np.zeros(2, np.float32), np.zeros(2)) is not None
    assert _same(True, 1) is not None
    assert _same({"w": {"speed": 1.0}}, {"w": {"speed": 2.0}}) is not None
