"""Config fuzzing: every env's config dataclass against valid and invalid values (hypothesis).

For each env, ``case(env_id)`` starts from a small fast config and overrides one to three of its
fields with drawn values: plausible ones (the default scaled by 1/4-4, other choices, other
shapes), and invalid ones (wrong types, negatives, zeros, NaN, inf, huge values, empty and
ragged tuples), sometimes plus an unknown key. ``check`` then asserts:

* ``make`` raises nothing but ``ValueError``, and a ``ValueError`` names one of the overridden
  fields (or the unknown key);
* a value that no field of its kind may take (NaN or inf for a number, a string for a number,
  ``None``, a float for a count, a non-bool for a flag, an unknown choice, an unknown key) is
  rejected;
* a config that constructs also resets and steps a few steps under random actions without any
  exception, with finite observations and rewards;
* nothing hangs or blows up: each example runs under an alarm and a memory limit (``limits``:
  ``RLIMIT_AS`` at the process's size plus ``MEMORY_BUDGET``), so a config that passes
  validation and then allocates gigabytes fails with ``MemoryError`` instead of taking the
  machine down.

The ``@example`` cases are the configs that raised the wrong exception (or none) before their
validation was fixed; see each one's comment.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import resource
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import marl_sampling
from marl_sampling import registry
from marl_sampling.control.feedback_linearization import FLGains
from marl_sampling.dynamics.pitch_stand import PitchStandParams
from marl_sampling.dynamics.quadrotor import QuadrotorParams
from marl_sampling.envs.quadrotor_wind import ACTION_MODES, TASKS
from marl_sampling.envs.target_detection import INFO_GAIN_SHARING, TargetDetectionConfig
from marl_sampling.estimation.lrt import SENSOR_MODELS
from marl_sampling.estimation.wind_estimator import WIND_ESTIMATES
from marl_sampling.fields.covariance import COVARIANCE_FORMS
from marl_sampling.fields.scales import ConstantScales, DipScales
from marl_sampling.fleet import COMPENSATION
from marl_sampling.targets import KINDS
from marl_sampling.wind import DrydenGusts, UniformWind

# examples per env; MARL_PROPERTY_SCALE=20 (say) runs a deeper search, on fresh random examples
# each run; without it the examples are the same every run (derandomised), so that the suite's
# result does not depend on the draw (a find of the deeper search becomes a fixed case below)
_SCALE = os.environ.get("MARL_PROPERTY_SCALE")
FUZZ = settings(
    max_examples=int(200 * float(_SCALE or "1")),
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=_SCALE is None,
)
STEPS = 3
ALARM_S = 300  # an example that runs longer than this has hung (numba may compile first)
MEMORY_BUDGET = 3 * 2**30  # bytes an example may add to the process (its arrays and numba's)

# each registered env's config dataclass, from its record
CONFIGS = {e: registry.spec(e).config_class() for e in marl_sampling.registered_envs()}
# small, fast starting points (overrides of the defaults)
# (an env's later version, gp_coverage_v1, takes its previous version's: registry.per_version)
BASE = registry.per_version(
    {
        "target_detection_v0": {"n_vehicles": 3, "n_targets": 2, "grid_n": 12, "horizon": 5},
        "gp_coverage_v0": {"n_vehicles": 2, "grid_n": 6, "horizon": 4, "crop": 3},
        "proximity_flight_v0": {"n_vehicles": 2, "horizon": 5, "grid_n": 9, "crop": 5},
        "pitch_stand_v0": {"horizon": 5},
        "quadrotor_wind_v0": {"horizon": 5},
    }
)
# counts and sizes: plausible draws stay in [lo, cap] so that a valid config is fast
SIZES = {
    "n_vehicles": (1, 5),
    "n_targets": (1, 4),
    "n_upper": (1, 3),
    "grid_n": (2, 16),
    "crop": (1, 9),
    "horizon": (1, 8),
    "substeps": (1, 6),
    "n_neighbours": (0, 5),
    "action_repeat": (1, 4),
}
CHOICES = {
    "target_motion": KINDS,
    "sensor_model": SENSOR_MODELS,
    "info_gain_sharing": INFO_GAIN_SHARING,
    "dynamics": ("kinematic", "quadrotor"),
    "compensation": COMPENSATION,
    "wind_estimate": WIND_ESTIMATES,
    "task": TASKS,
    "action_mode": ACTION_MODES,
    "covariance": COVARIANCE_FORMS,
}
NAN, INF = float("nan"), float("inf")

# (value, certainly invalid for this kind of field)
BAD_NUMBER = [(NAN, True), (INF, True), (-INF, True), ("1.0", True), (None, True), ((), True),
              ([1.0, 2.0], True), ({}, True), (0.0, False), (-1.0, False), (-1e-300, False),
              (1e308, False), (-1e308, False), (1e-300, False), (True, True),
              (np.True_, True), (1e5, False), (1e8, False)]  # fmt: skip
BAD_COUNT = [(0, False), (-1, False), (2.5, True), (3.0, True), ("3", True), (None, True),
             (NAN, True), (True, True), ((), True), (10**30, False), (100_001, False),
             (20_001, False)]  # fmt: skip
BAD_FLAG = [("yes", True), ("no", True), (None, True), (2.5, True), ("False", True), (0, False),
            (1, False), ((), True)]  # fmt: skip
BAD_CHOICE = [("bogus", True), ("", True), (None, True), (3, True), (("hover",), True)]
BAD_TUPLE = [((), False), ((1.0,), True), (("a", "b"), True), ((NAN, 1.0), True),
             ((1.0, INF), True), (((1.0, 2.0), (3.0,)), True), (None, True), (5.0, True),
             ("ab", True), ({"a": 1}, True), ((1e308, 1e308), False), ((-1.0, -2.0), False),
             ((2.0, 1.0), False), ((0.0, 0.0, 0.0), False), ((1e5, 1e5), False),
             ((True, 1.0), True)]  # fmt: skip
BAD_FLEET = [({"bogus": 1}, True), ({"n_vehicles": 3}, True), ({"wind": None}, True),
             ({"physics_dt": -1.0}, True), ({"physics_dt": NAN}, True), ([], True), ("x", True),
             (None, True), ({"quadrotor": None}, True), ({"physics_dt": 1e-300}, False),
             ({"mutual_downwash": False}, True)]  # fmt: skip
GOOD_FLEET = [{}, {"compensation": "none"}, {"physics_dt": 0.01}, {"downwash_k": 2.0},
              {"ground_altitude": -1.0}]  # fmt: skip
GOOD_WIND = [None, {}, {"uniform": {"speed": 2.0}}, {"dryden": {"sigma": 0.5, "seed": 1}},
             {"airwake": {"speed": 4.0}, "dryden": {"sigma": 2.0}}, UniformWind(1.0),
             UniformWind(3.0) + DrydenGusts(sigma=1.0)]  # fmt: skip
BAD_WIND = [({"bogus": {}}, True), ({"uniform": {"speed": -1.0}}, True),
            ({"dryden": {"sigma": NAN}}, True), ({"uniform": {"nope": 1}}, True), ("wind", True),
            (3, True), ([1, 2], True), ({"uniform": 5}, True),
            ({"airwake": {"step_height": 0.0}}, True), ({"dryden": {"sigma": 1e8}}, True),
            ({"uniform": {"speed": 1e5}}, True)]  # fmt: skip
GOOD_SCALES = [
    DipScales(),
    ConstantScales(1.0, 1.5, 3.0),
    {"constant": {"sigma_x": 1.0, "sigma_y": 1.0, "tau": 2.0}},
    {"dip": {"dips": [{"x0": 1.0, "y0": 0.0, "strength": 0.5, "width": 1.0}]}},
]
BAD_SCALES = [({"constant": {"tau": -1.0}}, True), ({"dip": {"dips": [{"width": 0.0}]}}, True),
              ({"nope": {}}, True), ({}, True), (None, True), (3, True), ("x", True),
              ({"dip": {"dips": 3}}, True), ({"constant": {}, "dip": {}}, True),
              ({"constant": {"tau": INF}}, True), ({"dip": 5}, True), ({"bogus": 1}, True),
              ({"constant": "x"}, True), ({"dip": {"dips": [5]}}, True)]  # fmt: skip
OBJECTS = {
    "params": ([PitchStandParams(), PitchStandParams(inertia=0.02)], [(None, True), ({}, True)]),
    "quadrotor": ([QuadrotorParams(), QuadrotorParams(mass=1.2)], [(None, True), ({}, True)]),
    "gains": ([FLGains(), FLGains(attitude_kp=100.0)], [(None, True), ("x", True)]),
    "wind": (GOOD_WIND, BAD_WIND),
    "scales": (GOOD_SCALES, BAD_SCALES),
    "fleet_overrides": (GOOD_FLEET, BAD_FLEET),
    # gp_coverage_v0's opt-in K nearest teammates (None: every teammate, the default layout)
    "n_teammates": (
        [None, 0, 1, 3],
        [(-1, True), (2.5, True), ("3", True), (True, True), (10**30, True), (17, False)],
    ),  # fmt: skip
}


@st.composite
def field_value(draw, env_id, name):
    """(value, certainly invalid) for field ``name`` of ``env_id``'s config; three draws in
    four are plausible values."""
    default = getattr(CONFIGS[env_id](**BASE[env_id]), name)
    if name in OBJECTS:
        good, bad = st.sampled_from(OBJECTS[name][0]), OBJECTS[name][1]
    elif name in CHOICES:
        good, bad = st.sampled_from(CHOICES[name]), BAD_CHOICE
    elif isinstance(default, bool):
        good, bad = st.booleans(), BAD_FLAG
    elif isinstance(default, int):
        good, bad = st.integers(*SIZES[name]), BAD_COUNT
    elif isinstance(default, float):
        good = st.floats(0.25, 4.0).map(lambda k: default * k if default else k - 0.25)
        bad = BAD_NUMBER
    elif isinstance(default, tuple):
        good, bad = _good_tuple(name, default), BAD_TUPLE
    else:  # pragma: no cover
        raise AssertionError(f"no strategy for {env_id}.{name} = {default!r}")
    plausible = good.map(lambda v: (v, False))
    return draw(st.one_of(plausible, plausible, plausible, st.sampled_from(bad)))


def _good_tuple(name, default):
    if name == "obstacles":
        triple = st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(0.05, 1.5))
        return st.lists(triple, max_size=3).map(tuple)
    if name == "probe_offsets":
        triple = st.tuples(*[st.floats(-0.4, 0.4)] * 3)
        return st.lists(triple, min_size=1, max_size=5).map(tuple)
    factors = st.lists(st.floats(0.25, 4.0), min_size=len(default), max_size=len(default))
    return factors.map(lambda f: tuple(d * k if d else k - 0.25 for d, k in zip(default, f)))


@st.composite
def case(draw, env_id):
    """(overrides, names of the overrides that must be rejected)."""
    names = [f.name for f in dataclasses.fields(CONFIGS[env_id])]
    chosen = draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True))
    overrides = dict(BASE[env_id])
    must_fail = []
    for name in chosen:
        value, invalid = draw(field_value(env_id, name))
        overrides[name] = value
        if invalid:
            must_fail.append(name)
    if draw(st.integers(0, 9)) == 0:
        overrides["bogus_option"] = draw(st.sampled_from([1, None, "x"]))
        must_fail.append("bogus_option")
    return overrides, tuple(must_fail)


class Hang(Exception):
    pass


@contextlib.contextmanager
def alarm(seconds: int):
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def handler(signum, frame):
        raise Hang(f"no result within {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _address_space() -> int:
    """Bytes of this process's virtual address space now (Linux: /proc/self/statm)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * resource.getpagesize()


@contextlib.contextmanager
def limits(seconds: int = ALARM_S, budget: int = MEMORY_BUDGET):
    """``alarm(seconds)`` and a soft ``RLIMIT_AS`` of the process's size now plus ``budget``
    bytes (restored after): an allocation beyond it raises ``MemoryError``."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = _address_space() + budget
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        with alarm(seconds):
            yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _actions(env, rng, parallel):
    if parallel:
        return {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32)
                for a in env.agents}  # fmt: skip
    space = env.action_space
    return rng.uniform(space.low, space.high).astype(space.dtype)


def _finite(x) -> bool:
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    return bool(np.all(np.isfinite(np.asarray(x, dtype=np.float64))))


def check(env_id: str, overrides: dict, must_fail=()) -> None:
    """The assertions of the module docstring for ``make(env_id, **overrides)``."""
    base = BASE[env_id]
    mutated = [
        k
        for k, v in overrides.items()
        if k not in base or type(v) is not type(base[k]) or v != base[k]
    ] or list(overrides)
    parallel = registry.spec(env_id).kind == "parallel"
    with limits():
        try:
            env = marl_sampling.make(env_id, **overrides)
        except ValueError as err:
            msg = str(err)
            assert any(name in msg for name in mutated), (
                f"ValueError does not name any of {mutated}: {msg!r}"
            )
            return
        except Hang:
            raise
        except Exception as err:  # noqa: BLE001 - the finding
            pytest.fail(f"make({env_id!r}, **{overrides!r}) raised {type(err).__name__}: {err}")
        assert not must_fail, f"accepted invalid {must_fail}: {overrides!r}"
        rng = np.random.default_rng(0)
        try:
            obs, _ = env.reset(seed=0)
            assert _finite(obs), f"non-finite reset observation: {obs!r}"
            for _ in range(STEPS):
                obs, rew, term, trunc, _ = env.step(_actions(env, rng, parallel))
                assert _finite(obs), f"non-finite observation: {obs!r}"
                assert _finite(rew), f"non-finite reward: {rew!r}"
                done = (not env.agents) if parallel else (term or trunc)
                if done:
                    obs, _ = env.reset(seed=1)
            env.close()
        except (AssertionError, Hang):
            raise
        except Exception as err:  # noqa: BLE001 - the finding
            pytest.fail(
                f"a config that constructs failed to run: {env_id} {overrides!r}: "
                f"{type(err).__name__}: {err}"
            )


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_base_configs_are_valid_and_fast(env_id):
    check(env_id, dict(BASE[env_id]))


def test_every_registered_env_has_a_small_config_here():
    assert set(BASE) == set(marl_sampling.registered_envs())


def bug(env_id, must_fail=(), **overrides):
    """An ``@example``: a config that went wrong before its validation was fixed."""
    return example(c=({**BASE[env_id], **overrides}, tuple(must_fail)))


TD, GP, PF, PS, QW = (
    "target_detection_v0",
    "gp_coverage_v0",
    "proximity_flight_v0",
    "pitch_stand_v0",
    "quadrotor_wind_v0",
)


@FUZZ
@given(case(TD))
@bug(TD, ["fleet_overrides"], fleet_overrides={"bogus": 1})  # was TypeError (FleetConfig)
@bug(TD, ["fleet_overrides"], fleet_overrides={"n_vehicles": 3})  # was TypeError (twice)
@bug(TD, ["fleet_overrides"], fleet_overrides=None)  # was TypeError (** of None)
@bug(TD, ["fleet_overrides"], fleet_overrides={"quadrotor": None})  # was AttributeError
@bug(TD, half_width=1e-300)  # was ZeroDivisionError (ADI r = alpha dt / dx^2)
@bug(TD, half_width=1e308)  # was "dx must be finite" (not naming half_width)
@bug(TD, ["obstacles"], obstacles={"a": 1})  # was TypeError (float() of a dict)
@bug(TD, ["obstacles"], obstacles=((1.0, 2.0), (3.0,)))  # numpy's message named no field
@bug(TD, ["mutual_downwash"], mutual_downwash="yes")  # was accepted (truthy string)
@bug(TD, ["diffusivity"], diffusivity="1.0")  # was accepted (a string as a number)
@bug(TD, diffusivity=1e308)  # was NaN observations (ADI r = inf)
@bug(TD, threshold=-1e-300)  # was infinite observations (T / abs(T_0))
@bug(TD, max_speed=1e308)  # was ValueError at the first step (commands overflow)
@bug(TD, dynamics="quadrotor", dt=1e6)  # was 2e8 physics steps per env step (a hang)
@bug(TD, ["wind"], wind={"dryden": {"sigma": NAN}})  # "DrydenGusts.sigma ..." named no field
@bug(TD, ["wind"], dynamics="quadrotor", wind={"dryden": {"sigma": 1e8}})  # ZeroDivisionError
@bug(TD, ["n_vehicles"], n_vehicles=10_000)  # 34 s reset, a step of over 60 s (issue 18)
@bug(TD, ["grid_n"], grid_n=20_000)  # 3 GiB of maps
@bug(TD, ["grid_n"], grid_n=100_000)  # 75 GiB
@bug(TD, ["crop"], crop=100_001)  # 75 GiB of observations
@bug(TD, ["n_neighbours"], n_vehicles=2, n_neighbours=10_000_000)  # 3e7 floats per agent
@bug(TD, ["dt"], dt=True)  # a bool as a number (a new numba specialisation)
@bug(TD, ["max_speed"], max_speed=True)
@bug(TD, ["altitude"], altitude=True)
def test_fuzz_target_detection(c):
    check(TD, *c)


@FUZZ
@given(case(GP))
@bug(GP, ["n_teammates"], n_teammates=10**30)  # a count beyond the teammates' padding cap
@bug(GP, horizon=10**308)  # was OverflowError (horizon = round(inf)) as duration=1e308
@bug(GP, half_width=1e308)  # "grid_xy has a non-finite value" named no field
@bug(GP, ["scales_known"], scales_known="no")  # was accepted, and meant True
@bug(GP, ["scales"], scales={"constant": {"tau": -1.0}})  # "ConstantScales.tau" only
@bug(GP, ["wind"], wind={"uniform": {"speed": -1.0}})  # "UniformWind.speed" only
@bug(GP, max_speed=1e308)  # was ValueError at the first step (commands overflow)
@bug(GP, ["scales"], scales={"dip": 5})  # was TypeError ('int' object is not iterable)
@bug(GP, ["scales"], scales={"bogus": 1})  # was TypeError
@bug(GP, ["n_vehicles"], n_vehicles=10_000)  # 37 s and 5.3 GB for one step
@bug(GP, ["grid_n"], grid_n=3000)  # 4.3 GiB
def test_fuzz_gp_coverage(c):
    check(GP, *c)


@FUZZ
@given(case(PF))
@bug(PF, ["fleet_overrides"], fleet_overrides={"compensation": "none"})  # was TypeError
@bug(PF, ["fleet_overrides"], fleet_overrides={"wind": None})  # was TypeError at reset
@bug(PF, ["fleet_overrides"], fleet_overrides="x")  # was TypeError
@bug(PF, ["probe_offsets"], probe_offsets={"a": 1})  # was TypeError (float() of a dict)
@bug(PF, dt=1e308)  # was OverflowError (physics steps = round(inf))
@bug(PF, locator_sigma=1e-300)  # was ZeroDivisionError (1 / sigma^2)
@bug(PF, locator_sigma=1e308)  # was OverflowError
@bug(PF, jet_W0=0.0)  # was ZeroDivisionError (probes are observed / W0)
@bug(PF, jet_W0=1e-300)  # was infinite observations
@bug(PF, ["jet_C"], jet_C=NAN)  # "JetDownwash.C ..." named no field
@bug(PF, process_noise=1e308)  # was OverflowError (images of the blur)
@bug(PF, process_noise=1e6)  # was a blur over 3e7 images (memory, a hang)
@bug(PF, probe_sigma=1e308)  # was ValueError at the first step (readings overflow)
@bug(PF, grid_half_width=1e-300)  # numpy's "Maximum allowed size exceeded"
@bug(PF, n_upper=10**30)  # numpy's "Maximum allowed dimension exceeded"
@bug(PF, max_speed=1e-300)  # was infinite observations (velocity / v_max)
@bug(PF, ["gust_sigma_range"], gust_sigma_range=(1e6, 1e6))  # was ZeroDivisionError (substeps)
@bug(PF, ["grid_n"], grid_n=20_001)  # 9 GiB of posteriors
@bug(PF, ["crop"], crop=100_001)  # 75 GiB
@bug(PF, ["n_neighbours"], n_vehicles=2, n_neighbours=10_000_000)  # 3e7 floats per agent
def test_fuzz_proximity_flight(c):
    check(PF, *c)


@FUZZ
@given(case(PS))
@bug(PS, anemometer_noise=1e308)  # was OverflowError
@bug(PS, wind_process_noise=1e308)  # was OverflowError (images of the blur)
@bug(PS, dt=1e308)  # was ValueError at the first step (non-finite RK4 state)
@bug(PS, angle_limit=0.589)  # "target_range must be ..." did not name angle_limit
@bug(PS, rate_scale=1e-300)  # was infinite observations
@bug(PS, angle_noise=1e308)  # was infinite observations
@bug(PS, ["dt"], dt=1e8)  # was the observation [inf, -inf, ...] and a reward of -4e123
@bug(PS, ["target_range"], target_range=(True, 1.0))  # a bool as a number
def test_fuzz_pitch_stand(c):
    check(PS, *c)


@FUZZ
@given(case(QW))
@bug(QW, dt=1e308)  # was OverflowError at construction (as control_dt)
@bug(QW, physics_dt=1e-300)  # was OverflowError in the numba kernel
@bug(QW, physics_dt=1e-8)  # was 2e6 physics steps per env step (a hang)
@bug(QW, ["home"], home={"a": 1})  # was TypeError
@bug(QW, ["ship_pad"], ship_pad=("a", "b"))  # numpy's message named no field
@bug(QW, yaw_jitter=1e308)  # was OverflowError (uniform draw)
@bug(QW, gust_time_scale=1e308)  # was NaN observations (spectrum inf / inf)
@bug(QW, gust_sigma_range=(1e308, 1e308))  # was NaN observations
@bug(QW, ["wind_speed_range"], wind_speed_range=(1e5, 1e5))  # was ZeroDivisionError in step()
@bug(QW, ["gust_sigma_range"], gust_sigma_range=(1e8, 1e8))  # was ZeroDivisionError
@bug(QW, ["airwake_speed_range"], task="ship_landing", airwake_speed_range=(1e6, 1e6))  # same
@bug(QW, ["horizon"], horizon=10**9)  # 24 GB of pitot noise at reset
@bug(QW, ["ship_pad"], ship_pad=(True, 0.0, 0.0))  # a bool as a number
def test_fuzz_quadrotor_wind(c):
    check(QW, *c)


def test_a_nan_or_inf_in_any_number_field_is_rejected_naming_it():
    """Deterministic sweep: every float field of every config, NaN and +-inf."""
    for env_id, cls in CONFIGS.items():
        for f in dataclasses.fields(cls):
            if not isinstance(getattr(cls(**BASE[env_id]), f.name), float):
                continue
            for bad in (NAN, INF, -INF, "1.0", None):
                with pytest.raises(ValueError, match=f.name):
                    marl_sampling.make(env_id, **{**BASE[env_id], f.name: bad})


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_unknown_keys_are_rejected_naming_them(env_id):
    with pytest.raises(ValueError, match="no_such_field"):
        marl_sampling.make(env_id, no_such_field=1)


# ---------------------------------------------------------------------------------------------
# Issue 18: one seed rule, reset options, step before reset, actions, costs and caps

SMALL = {env_id: {**BASE[env_id], "horizon": 5} if env_id != GP else BASE[GP] for env_id in BASE}
GOOD_SEEDS = [0, 5, np.int64(5), np.uint8(5), np.int32(5), 2**63]
BAD_SEEDS = [-1, np.int64(-1), True, np.True_, 2.5, "3", np.array(3), [1], (1,), {}]


def _first_obs(env, seed):
    obs, _ = env.reset(seed=seed)
    return np.concatenate([np.ravel(v) for v in obs.values()]) if isinstance(obs, dict) else obs


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_every_env_takes_none_or_an_integer_at_least_0_as_its_seed(env_id):
    env = marl_sampling.make(env_id, **SMALL[env_id])
    reference = _first_obs(env, 5)
    for seed in GOOD_SEEDS:
        obs = _first_obs(env, seed)
        if seed == 5:  # a NumPy 5 is the int 5: the same episode
            np.testing.assert_array_equal(obs, reference)
    env.reset(seed=None)
    for seed in BAD_SEEDS:
        with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
            env.reset(seed=seed)


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_batched_envs_take_the_same_seeds(env_id):
    vec = marl_sampling.make_vec(env_id, 2, **SMALL[env_id])
    vec.reset(seed=np.int64(3))
    vec.reset(seed=[np.int64(3), None])
    for seed in BAD_SEEDS[:-3]:
        with pytest.raises(ValueError, match="seed"):
            vec.reset(seed=seed)
    with pytest.raises(ValueError, match="seed of copy 1"):
        vec.reset(seed=[1, True])


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_unknown_reset_options_are_refused_listing_the_accepted_ones(env_id):
    env = marl_sampling.make(env_id, **SMALL[env_id])
    env.reset(seed=0, options=None)
    env.reset(seed=0, options={})  # what Gymnasium's SyncVectorEnv passes
    for options in ("notadict", 5, ["reset_mask"]):
        with pytest.raises(ValueError, match="accepted keys: none"):
            env.reset(seed=0, options=options)
    if registry.spec(env_id).kind == "parallel":  # PettingZoo's API test passes {"options": 1}
        with pytest.warns(UserWarning, match=r"unknown reset option\(s\) \['bogus'\]; accepted"):
            env.reset(seed=0, options={"bogus": 1})
    else:
        with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]; accepted"):
            env.reset(seed=0, options={"bogus": 1})
    vec = marl_sampling.make_vec(env_id, 2, **SMALL[env_id])
    vec.reset(seed=0, options={"reset_mask": np.array([True, True])})
    for options in ({"bogus": 1}, "notadict", 5):
        with pytest.raises(ValueError, match="'reset_mask'"):
            vec.reset(seed=0, options=options)


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_step_before_the_first_reset_says_to_reset(env_id):
    env = marl_sampling.make(env_id, **SMALL[env_id])
    parallel = registry.spec(env_id).kind == "parallel"
    action = (
        {a: np.zeros(2) for a in env.possible_agents} if parallel else env.action_space.sample()
    )
    with pytest.raises(ValueError, match=r"before reset\(\); call reset\(\) first"):
        env.step(action)


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_actions_must_be_real_numbers_in_the_documented_container(env_id):
    env = marl_sampling.make(env_id, **SMALL[env_id])
    env.reset(seed=0)
    parallel = registry.spec(env_id).kind == "parallel"
    shape = (2,) if parallel else env.action_space.shape

    def act(value):
        return {a: value for a in env.agents} if parallel else value

    for bad in (np.zeros(shape, complex), np.zeros(shape, bool), np.full(shape, "a")):
        with pytest.raises(ValueError, match="real numbers"):
            env.step(act(bad))
    if parallel:
        for bad in (np.zeros((len(env.agents), 2)), [np.zeros(2)] * len(env.agents), 3.0):
            with pytest.raises(ValueError, match=r"actions must be a dict \{agent: action\}"):
                env.step(bad)
    obs, rew, *_ = env.step(act(np.full(shape, 1e300)))  # clipped, as the action space documents
    assert _finite(obs) and _finite(rew)


ISSUE_SIZES = [
    (TD, {"n_vehicles": 10_000}, "n_vehicles"),
    (TD, {"grid_n": 20_000}, "grid_n"),
    (TD, {"grid_n": 100_000}, "grid_n"),
    (TD, {"crop": 100_001}, "crop"),
    (GP, {"n_vehicles": 10_000}, "n_vehicles"),
    (GP, {"grid_n": 3000}, "grid_n"),
    (GP, {"crop": 100_001}, "crop"),
    # found by the fuzz (2026-12-18): the space-time slices were missing from the message
    (GP, {"space_time_slices_per_h": 1e8}, "space_time_slices_per_h"),
    (PF, {"grid_n": 20_001}, "grid_n"),
    (PF, {"crop": 100_001}, "crop"),
    (QW, {"horizon": 10**9}, "horizon"),
]


@pytest.mark.parametrize(("env_id", "overrides", "field"), ISSUE_SIZES)
def test_configs_beyond_the_caps_are_refused_naming_the_field_and_the_estimate(
    env_id, overrides, field
):
    with limits(60, 2**30):  # refused before anything large is allocated
        with pytest.raises(ValueError, match=rf"{field} = .* need about .* than MAX_") as err:
            marl_sampling.make(env_id, **overrides)
    assert str(overrides[field]) in str(err.value)


def test_the_caps_can_be_raised_and_lowered_by_environment_variables(monkeypatch):
    monkeypatch.setenv("MARL_SAMPLING_MAX_BYTES", "1000")
    with pytest.raises(ValueError, match="MAX_BYTES = "):
        marl_sampling.make(TD)
    monkeypatch.setenv("MARL_SAMPLING_MAX_BYTES", str(2**30))
    monkeypatch.setenv("MARL_SAMPLING_MAX_WORK", "1e3")
    with pytest.raises(ValueError, match="MAX_WORK = 1e"):
        marl_sampling.make(QW)
    monkeypatch.setenv("MARL_SAMPLING_MAX_WORK", "1e12")
    cfg = TargetDetectionConfig(n_vehicles=10_000)  # refused at the default cap, above
    assert cfg.cost().work > 2.5e8


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_a_batch_has_its_own_cap_naming_num_envs(env_id):
    with limits(60, 2**30):
        with pytest.raises(ValueError, match=r"num_envs = 10000000 copies of .* MAX_BATCH_"):
            marl_sampling.make_vec(env_id, 10_000_000, **BASE[env_id])


def test_every_suite_and_the_readme_batch_fit_the_caps():
    import tomllib
    from pathlib import Path

    from marl_sampling._validation import MAX_BATCH_BYTES, MAX_BATCH_WORK, MAX_BYTES, MAX_WORK

    seen = 0
    for path in sorted(Path(__file__).parents[2].glob("eval/leaderboard/suites/*.toml")):
        for table in tomllib.loads(path.read_text()).values():
            for task in table if isinstance(table, list) else ():
                if isinstance(task, dict) and "env" in task:
                    cost = marl_sampling.make(task["env"], **task.get("config", {})).cfg.cost()
                    assert cost.bytes < MAX_BYTES / 100 and cost.work < MAX_WORK / 50, task
                    seen += 1
    assert seen >= 10
    cost = TargetDetectionConfig().cost()  # make_vec(TD, 1024), eval.perf's largest batch
    assert 1024 * cost.bytes < MAX_BATCH_BYTES / 10 and 1024 * cost.work < MAX_BATCH_WORK / 10


def test_the_memory_limit_of_the_fuzzer_turns_a_blow_up_into_a_failure():
    with limits(60, 2**30):
        with pytest.raises(MemoryError):
            np.ones(2**31 // 8 * 3)  # 3 GiB
    np.ones(2**31 // 8 * 3 // 1000)  # the limit is lifted afterwards


@pytest.mark.parametrize(
    ("env_id", "overrides"),
    [
        (QW, {"wind_speed_range": (100.0, 100.0), "gust_sigma_range": (100.0, 100.0)}),
        (QW, {"task": "ship_landing", "airwake_speed_range": (100.0, 100.0)}),
        (QW, {"task": "proximity", "downwash_vi_range": (100.0, 100.0)}),
        (PF, {"gust_sigma_range": (100.0, 100.0), "jet_W0": 100.0}),
        (
            TD,
            {
                "dynamics": "quadrotor",
                "wind": {"uniform": {"speed": 60.0}, "dryden": {"sigma": 40.0}},
            },
        ),  # fmt: skip
        (PS, {"wind_range": (100.0, 100.0), "wind_scale": 100.0}),
        (PS, {"dt": 1.0, "substeps": 1}),
    ],
)
def test_the_physical_bounds_run_finite_episodes(env_id, overrides):
    """At MAX_WIND_SPEED and MAX_RK4_STEP every observation and reward stays finite (the
    vehicles crash; nothing divides by zero); just above them the config is refused."""
    env = marl_sampling.make(env_id, **{**SMALL[env_id], "horizon": 30, **overrides})
    parallel = registry.spec(env_id).kind == "parallel"
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, rew, term, trunc, _ = env.step(_actions(env, rng, parallel))
            assert _finite(obs) and _finite(rew), (seed, obs, rew)
            done = (not env.agents) if parallel else (term or trunc)
    name, value = next((k, v) for k, v in overrides.items() if not isinstance(v, str))
    if isinstance(value, tuple):
        over = {name: (value[0], value[1] * 1.01)}
    elif isinstance(value, dict):
        over = {name: {"uniform": {"speed": 101.0}}}
    else:
        over = {name: value * 1.01}
    with pytest.raises(ValueError, match=name):
        marl_sampling.make(env_id, **{**SMALL[env_id], **overrides, **over})


def test_the_env_configs_reject_what_used_to_break_them():
    """One representative of each class of failure, end to end through ``make``."""
    cases = [
        ("target_detection_v0", {"half_width": 1e-300}, "half_width"),  # ZeroDivisionError
        ("target_detection_v0", {"diffusivity": 1e308}, "diffusivity"),  # NaN observations
        ("target_detection_v0", {"fleet_overrides": {"bogus": 1}}, "fleet_overrides"),
        ("target_detection_v0", {"mutual_downwash": "yes"}, "mutual_downwash"),
        ("gp_coverage_v0", {"scales_known": "no"}, "scales_known"),  # silently True
        ("gp_coverage_v0", {"scales": {"constant": {"tau": -1.0}}}, "scales"),
        ("gp_coverage_v0", {"duration": 1e308}, "duration"),  # OverflowError (the old name)
        ("gp_coverage_v0", {"horizon": 10**308}, "horizon"),
        ("proximity_flight_v0", {"jet_W0": 0.0}, "jet_W0"),  # ZeroDivisionError
        ("proximity_flight_v0", {"fleet_overrides": {"compensation": "none"}}, "fleet_overrides"),
        ("proximity_flight_v0", {"dt": 1e6}, "dt"),  # 2e8 physics steps per step
        ("pitch_stand_v0", {"angle_limit": 0.589}, "angle_limit"),
        ("pitch_stand_v0", {"anemometer_noise": 1e308}, "anemometer_noise"),  # OverflowError
        ("quadrotor_wind_v0", {"dt": 1e308}, "dt"),  # OverflowError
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
