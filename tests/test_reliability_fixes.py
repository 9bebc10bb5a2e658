"""Regression tests of the fixes the reliability harness (config fuzzing, soak) led to.

Each test names the failure it guards against; the fuzzed configs themselves are ``@example``
cases of ``tests/test_config_fuzz.py``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pytest

import marl_sampling
from marl_sampling._validation import (
    MAX_MAGNITUDE,
    MAX_SUBSTEPS,
    as_array,
    check_magnitudes,
    finite_scalar,
    flag,
    substeps,
)
from marl_sampling.estimation.grid_filter import UNIFORM_AFTER, GridFilter, transition_matrix
from marl_sampling.fleet import FleetConfig, config_with_overrides
from marl_sampling.wind import from_spec


def test_a_string_is_not_a_number():
    """``float("1.0")`` used to let ``diffusivity="1.0"`` through as a string-valued config."""
    with pytest.raises(ValueError, match="dt must be a real number"):
        finite_scalar("1.0", "dt")
    assert finite_scalar(np.float32(2.5), "dt") == 2.5
    assert finite_scalar(3, "dt") == 3.0


def test_as_array_names_the_field_for_non_numbers():
    """numpy's own messages ("could not convert string to float", a TypeError for a dict,
    "inhomogeneous shape") did not name the field."""
    for bad in ({"a": 1}, ("a", "b"), ((1.0, 2.0), (3.0,))):
        with pytest.raises(ValueError, match="home must be an array of real numbers"):
            as_array(bad, "home", (3,))


@dataclass(frozen=True)
class _Cfg:
    speed: float = 1.0
    span: tuple = (1.0, 2.0)
    name: str = "x"
    on: bool = True


def test_check_magnitudes():
    check_magnitudes(_Cfg())
    check_magnitudes(_Cfg(speed=float("nan"), name=None))  # left to the config's own checks
    with pytest.raises(ValueError, match="speed must be at most"):
        check_magnitudes(_Cfg(speed=1e308))
    with pytest.raises(ValueError, match="speed must be at most"):
        check_magnitudes(_Cfg(speed=-math.inf))
    with pytest.raises(ValueError, match="span must be at most"):
        check_magnitudes(_Cfg(span=(1.0, 2 * MAX_MAGNITUDE)))
    with pytest.raises(ValueError, match="speed must be at least"):
        check_magnitudes(_Cfg(speed=1e-300), scales=("speed",))
    check_magnitudes(_Cfg(speed=1e-300))  # not a scale: fine


def test_flag_and_substeps():
    assert flag(np.bool_(True), "on") is True
    for bad in ("yes", "False", 1, None):
        with pytest.raises(ValueError, match="on must be True or False"):
            flag(bad, "on")
    assert substeps(0.02, 0.005, "dt") == 4
    assert substeps(0.001, 0.005, "dt") == 1
    with pytest.raises(ValueError, match="dt: .* more than"):
        substeps(MAX_SUBSTEPS * 0.005 * 1.01, 0.005, "dt")


def test_fleet_overrides_are_checked_by_name():
    """Unknown or duplicated keys were TypeErrors, ``quadrotor=None`` an AttributeError."""
    env = dict(n_vehicles=2, max_speed=0.5)
    assert config_with_overrides({"physics_dt": 0.01}, **env).physics_dt == 0.01
    cases = [
        ({"bogus": 1}, "unknown FleetConfig field"),
        ({"n_vehicles": 3}, "may not set"),
        ({"wind": None}, "may not set"),
        (None, "must be a dict"),
        ({"quadrotor": None}, "quadrotor must be a QuadrotorParams"),
        ({"physics_dt": -1.0}, "physics_dt must be positive"),
    ]
    for overrides, match in cases:
        with pytest.raises(ValueError, match=f"fleet_overrides.*{match}"):
            config_with_overrides(overrides, reserved=("wind",), **env)
    with pytest.raises(ValueError, match="gains must be an FLGains"):
        FleetConfig(gains="x")
    with pytest.raises(ValueError, match="mutual_downwash must be True or False"):
        FleetConfig(mutual_downwash="no")


def test_a_bad_wind_spec_names_the_wind():
    with pytest.raises(ValueError, match="wind 'dryden': DrydenGusts.sigma"):
        from_spec({"dryden": {"sigma": -1.0}})
    with pytest.raises(ValueError, match="bad options for wind 'uniform'"):
        from_spec({"uniform": {"nope": 1}})


@pytest.mark.parametrize("boundary", ["reflect", "wrap"])
def test_a_huge_random_walk_mixes_in_one_step(boundary):
    """``process_noise=1e308`` was an OverflowError, 1e6 a blur over millions of images."""
    x = np.linspace(0.0, 10.0, 21)
    extent = 21 * 0.5 if boundary == "wrap" else 10.5
    just_below = transition_matrix(x, UNIFORM_AFTER * extent * (1 - 1e-9), boundary)
    at = transition_matrix(x, UNIFORM_AFTER * extent, boundary)
    np.testing.assert_allclose(at, just_below, rtol=0, atol=1e-12)  # continuous at the switch
    start = time.perf_counter()
    for std in (1e6, 1e300):
        t = transition_matrix(x, std, boundary)
        np.testing.assert_allclose(t.sum(axis=0), 1.0)
        np.testing.assert_array_equal(t, at)
    assert time.perf_counter() - start < 1.0
    f = GridFilter([x], boundary=boundary)
    f.update(-((x - 3.0) ** 2))
    f.predict(1e300)
    np.testing.assert_allclose(f.posterior(), at[:, 0])


def test_the_env_configs_reject_what_used_to_break_them():
    """One representative of each class of failure, end to end through ``make``."""
    cases = [
        ("target_detection_v0", {"half_width": 1e-300}, "half_width"),  # ZeroDivisionError
        ("target_detection_v0", {"diffusivity": 1e308}, "diffusivity"),  # NaN observations
        ("target_detection_v0", {"fleet_overrides": {"bogus": 1}}, "fleet_overrides"),
        ("target_detection_v0", {"mutual_downwash": "yes"}, "mutual_downwash"),
        ("gp_coverage_v0", {"scales_known": "no"}, "scales_known"),  # silently True
        ("gp_coverage_v0", {"scales": {"constant": {"tau": -1.0}}}, "scales"),
        ("gp_coverage_v0", {"duration": 1e308}, "duration"),  # OverflowError
        ("proximity_flight_v0", {"jet_W0": 0.0}, "jet_W0"),  # ZeroDivisionError
        ("proximity_flight_v0", {"fleet_overrides": {"compensation": "none"}}, "fleet_overrides"),
        ("proximity_flight_v0", {"dt": 1e6}, "dt"),  # 2e8 physics steps per step
        ("pitch_stand_v0", {"angle_limit": 0.589}, "angle_limit"),
        ("pitch_stand_v0", {"anemometer_noise": 1e308}, "anemometer_noise"),  # OverflowError
        ("quadrotor_wind_v0", {"control_dt": 1e308}, "control_dt"),  # OverflowError
        ("quadrotor_wind_v0", {"physics_dt": 1e-8}, "physics_dt"),  # 2e6 physics steps
        ("quadrotor_wind_v0", {"home": {"a": 1}}, "home"),  # TypeError
    ]
    for env_id, overrides, name in cases:
        with pytest.raises(ValueError, match=name):
            marl_sampling.make(env_id, **overrides)


def test_large_but_sane_values_still_run():
    """The bounds leave room: noise of 1e6 (mixed in one step), slow but legal step ratios."""
    env = marl_sampling.make("pitch_stand_v0", wind_process_noise=1e6, horizon=3)
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros(2, np.float32))
    assert np.all(np.isfinite(obs))
    env = marl_sampling.make("proximity_flight_v0", process_noise=1e6, horizon=3, n_vehicles=1)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step({"quad_0": np.zeros(2, np.float32)})
    assert np.all(np.isfinite(obs["quad_0"]))


@pytest.mark.parametrize("env_id", marl_sampling.registered_envs())
def test_an_env_is_freed_once_dropped(env_id):
    """The chunked soak saw ~20 MB more resident memory per env a process had made: a
    ``functools.cache`` on ``observation_space`` / ``action_space`` (the class's cache, keyed by
    ``self``) kept every env that was asked for a space alive, GP window and all. After a reset,
    steps, both spaces and ``state()``, dropping the env must free it."""
    import gc
    import weakref

    from marl_sampling import registry

    env = marl_sampling.make(env_id)
    parallel = registry.spec(env_id).kind == "parallel"
    if parallel:
        env.reset(seed=0)
        for agent in env.possible_agents:
            assert env.observation_space(agent) is env.observation_space(agent)
            env.action_space(agent)
        env.step({a: env.action_space(a).sample() for a in env.agents})
        env.state()
        with pytest.raises(ValueError, match="unknown agent"):
            env.observation_space("nobody")
    else:
        env.reset(seed=0)
        env.step(env.action_space.sample())
    ref = weakref.ref(env.unwrapped if not parallel else env)
    env.close()
    del env
    gc.collect()
    assert ref() is None
