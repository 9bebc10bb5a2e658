"""Gymnasium ``VectorEnv``s of ``quadrotor_wind_v0`` and ``pitch_stand_v0``.

* The single envs' episodes are those of the code before the vector envs existed: ``DIGESTS``
  were recorded from it (sha256 of every observation, reward, flag and info of 400 steps from
  ``reset(seed)``, resets without a seed in between, ``horizon=150``).
* Copy i of ``make_vec(..., vectorization_mode="vector_entry_point")`` replays, bit for bit, the
  single env of the same config reset with seed s_i (observations, rewards, flags, infos, over
  whole episodes with terminations and auto-resets): it matches Gymnasium's own
  ``SyncVectorEnv`` over the single envs, in the NEXT_STEP and SAME_STEP autoreset modes, for
  every task and action mode, pitch_stand and every published suite config.
* Seeds (an int s gives copy i the seed s + i), bad actions (``ValueError`` naming the copy,
  nothing stepped), the Gymnasium vector API (spaces, infos with masks, DISABLED mode with
  ``reset_mask``), the same digest in two processes.
"""

from __future__ import annotations

import hashlib
import struct
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import marl_sampling
from eval.leaderboard.suites import all_scenarios
from marl_sampling.envs import quadrotor_wind

GYM_IDS = {
    "quadrotor_wind_v0": quadrotor_wind.GYMNASIUM_ID,
    "pitch_stand_v0": "marl_sampling/PitchStand-v0",
}

HORIZON = 150

# recorded from the code before the vector envs (commit be0cad1), see the module docstring;
# the quadrotor_wind_v0 rows refreshed on 2026-12-18 for the flight kernel's vectorised sin/cos
# (issue 15 item 5, tests/recorded.py's policy): observations and events bit for bit the same,
# float64 rewards within 2.9e-14 of the old code's (max abs difference over these 16 episodes);
# refreshed again for the gust by angle addition (tests/recorded.py): the same, within 2.9e-14
DIGESTS = {
    ("quadrotor_wind_v0", "action_mode=rotor,task=hover", 0): "5878a01aad92d3e6",
    ("quadrotor_wind_v0", "action_mode=rotor,task=hover", 7): "2fdbc624eb70c535",
    ("quadrotor_wind_v0", "action_mode=attitude,task=hover", 0): "81445eb77f91d5c4",
    ("quadrotor_wind_v0", "action_mode=attitude,task=hover", 7): "4251b966ae5dd441",
    ("quadrotor_wind_v0", "action_mode=rotor,task=waypoint", 0): "68bf5bba5bfc74b8",
    ("quadrotor_wind_v0", "action_mode=rotor,task=waypoint", 7): "22c4c7cdf3c6efed",
    ("quadrotor_wind_v0", "action_mode=attitude,task=waypoint", 0): "f2991b52d0edac54",
    ("quadrotor_wind_v0", "action_mode=attitude,task=waypoint", 7): "31931803105efa28",
    ("quadrotor_wind_v0", "action_mode=rotor,task=ship_landing", 0): "6daa96e647c3905d",
    ("quadrotor_wind_v0", "action_mode=rotor,task=ship_landing", 7): "7c81b3508f402844",
    ("quadrotor_wind_v0", "action_mode=attitude,task=ship_landing", 0): "25678ed2cde3faf3",
    ("quadrotor_wind_v0", "action_mode=attitude,task=ship_landing", 7): "d1fe80cc271ee6ac",
    ("quadrotor_wind_v0", "action_mode=rotor,task=proximity", 0): "33b793efd35e0f62",
    ("quadrotor_wind_v0", "action_mode=rotor,task=proximity", 7): "b24f154369b3c8f4",
    ("quadrotor_wind_v0", "action_mode=attitude,task=proximity", 0): "cbff61fa16341754",
    ("quadrotor_wind_v0", "action_mode=attitude,task=proximity", 7): "d6ed04354bb1291a",
    ("pitch_stand_v0", "wind_estimate=bayes", 0): "f158e13a02c34c94",
    ("pitch_stand_v0", "wind_estimate=bayes", 7): "cfce951735543fe1",
    ("pitch_stand_v0", "wind_estimate=true", 0): "79afdae5219396fe",
    ("pitch_stand_v0", "wind_estimate=true", 7): "df3e47442c0bddfd",
    ("pitch_stand_v0", "wind_estimate=none", 0): "b384db20a06fc617",
    ("pitch_stand_v0", "wind_estimate=none", 7): "ac4e02b24f104eab",
}


def _canon(x, h) -> None:
    """Feed a canonical byte form of ``x`` (floats bit for bit) to the hash ``h``."""
    if isinstance(x, dict):
        h.update(b"{")
        for k in sorted(x):
            h.update(str(k).encode())
            _canon(x[k], h)
        h.update(b"}")
    elif isinstance(x, (bool, np.bool_)):
        h.update(b"T" if x else b"F")
    elif isinstance(x, (int, np.integer)):
        h.update(b"i" + str(int(x)).encode())
    elif isinstance(x, (float, np.floating)):
        h.update(b"f" + struct.pack("<d", float(x)))
    elif isinstance(x, str):
        h.update(b"s" + x.encode())
    elif x is None:
        h.update(b"N")
    elif isinstance(x, (tuple, list)) or (isinstance(x, np.ndarray) and x.dtype == object):
        h.update(b"[" + str(len(x)).encode())
        for v in x:
            _canon(v, h)
    else:
        a = np.asarray(x)
        h.update(b"a" + a.dtype.str.encode() + str(a.shape).encode() + a.tobytes())


def _actions(cfg, rng, n: int) -> np.ndarray:
    """(n, dim) float32 actions: quadrotor_wind, about hover with one step in ten far from it
    (so that episodes both crash and run to the horizon); pitch_stand, uniform."""
    if hasattr(cfg, "quadrotor"):
        q = cfg.quadrotor
        hover = 2.0 * (q.hover_force - q.force_min) / (q.force_max - q.force_min) - 1.0
        centre = (
            np.array([0.0, 0.0, 0.0, hover]) if cfg.action_mode == "attitude" else np.full(4, hover)
        )
        scale = np.where(rng.uniform(size=(n, 1)) < 0.9, 0.05, 0.6)
        return np.clip(centre + scale * rng.uniform(-1, 1, (n, 4)), -1, 1).astype(np.float32)
    return rng.uniform(-1, 1, (n, 2)).astype(np.float32)


def _single_digest(env_id: str, config: dict, seed: int, n_steps: int = 400) -> str:
    env = marl_sampling.make(env_id, horizon=HORIZON, **config)
    acts = _actions(env.cfg, np.random.default_rng(1000 + seed), n_steps)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    _canon(obs, h)
    _canon(info, h)
    for a in acts:
        obs, r, te, tr, info = env.step(a)
        for x in (obs, r, te, tr, info):
            _canon(x, h)
        if te or tr:
            obs, info = env.reset()
            _canon(obs, h)
            _canon(info, h)
    return h.hexdigest()[:16]


def _parse(key: str) -> dict:
    return dict(kv.split("=") for kv in key.split(","))


@pytest.mark.parametrize("env_id, key, seed", sorted(DIGESTS))
def test_single_env_episodes_unchanged(env_id, key, seed):
    assert _single_digest(env_id, _parse(key), seed) == DIGESTS[env_id, key, seed]


# ----------------------------------------------------------------------------- vector vs single


def _digest(x) -> str:
    h = hashlib.sha256()
    _canon(x, h)
    return h.hexdigest()


def _same(a, b) -> bool:
    """Gymnasium's exact data equivalence and equal bytes (floats bit for bit)."""
    return data_equivalence(a, b, exact=True) and _digest(a) == _digest(b)


def _make_vec(env_id, n, mode, config, kind="vector_entry_point"):
    kwargs = {"horizon": HORIZON, **config}
    if kind == "sync":
        return gymnasium.make_vec(
            GYM_IDS[env_id], n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
            **kwargs,
        )  # fmt: skip
    return gymnasium.make_vec(
        GYM_IDS[env_id], n, vectorization_mode=kind, autoreset_mode=mode, **kwargs
    )


VECTOR_CASES = [
    ("quadrotor_wind_v0", {"task": t, "action_mode": m})
    for t in quadrotor_wind.TASKS
    for m in quadrotor_wind.ACTION_MODES
] + [("pitch_stand_v0", {})]
SUITE_CASES = sorted(
    {
        (sc.env, tuple(sorted(sc.config.items())))
        for sc in all_scenarios().values()
        if sc.env in GYM_IDS
    }
)


def _check_against_sync(env_id, config, mode, n=4, steps=320):
    """Step our vector env and Gymnasium's SyncVectorEnv of the single envs side by side."""
    ours = _make_vec(env_id, n, mode, config)
    ref = _make_vec(env_id, n, mode, config, kind="sync")
    assert type(ours.unwrapped).__name__ == "vector_env"
    seeds = [17, 3, 0, 8][:n]
    assert _same(ours.reset(seed=seeds), ref.reset(seed=seeds))
    rng = np.random.default_rng(5)
    acts = _actions(ours.unwrapped.cfg, rng, steps * n).reshape(steps, n, -1)
    terminations = truncations = 0
    for t in range(steps):
        got, want = ours.step(acts[t]), ref.step(acts[t])
        assert _same(got, want), f"step {t} differs"
        terminations += int(got[2].sum())
        truncations += int(got[3].sum())
    return terminations, truncations


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(
    "env_id, config", VECTOR_CASES, ids=[f"{e}-{'-'.join(c.values())}" for e, c in VECTOR_CASES]
)
def test_vector_env_replays_single_envs(env_id, config, mode):
    terminations, truncations = _check_against_sync(env_id, config, mode)
    assert terminations + truncations > 4  # whole episodes, and auto-resets after them
    if env_id == "pitch_stand_v0" or config["action_mode"] == "rotor":
        assert terminations > 0


@pytest.mark.parametrize("env_id, config", SUITE_CASES)
def test_vector_env_replays_suite_configs(env_id, config):
    config = dict(config)
    config.pop("horizon", None)
    ends = _check_against_sync(env_id, config, AutoresetMode.NEXT_STEP, n=3, steps=320)
    assert sum(ends) >= 3


def test_copies_follow_the_documented_seed_sequence():
    """reset(seed=s): copy i is the single env reset with s + i; after its episode ends, the
    next step (NEXT_STEP) returns its reset() observation (reward 0, no flags) and it goes on
    with its own generators, as the single env's reset() without a seed."""
    config = {"task": "hover", "horizon": 40}
    n, seed = 3, 21
    venv = gymnasium.make_vec(quadrotor_wind.GYMNASIUM_ID, n, "vector_entry_point", **config)
    singles = [marl_sampling.make("quadrotor_wind_v0", **config) for _ in range(n)]
    obs, info = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i)
        assert (
            _same(obs[i], o)
            and info["wind_parameters"]["speed"][i] == inf["wind_parameters"]["speed"]
        )
    acts = _actions(venv.unwrapped.cfg, np.random.default_rng(0), 100 * n).reshape(100, n, 4)
    ended = np.zeros(n, bool)
    resets = 0
    for t in range(100):
        obs, rew, term, trunc, info = venv.step(acts[t])
        for i, env in enumerate(singles):
            if ended[i]:
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
                assert info["_wind_parameters"][i]
                resets += 1
            else:
                o, r, te, tr, inf = env.step(acts[t, i])
            assert _same(obs[i], o) and rew[i] == r and term[i] == te and trunc[i] == tr
            assert info["event"][i] == inf["event"] and info["time"][i] == inf["time"]
        ended = term | trunc
    assert resets >= n


def test_int_seed_is_the_list_of_consecutive_seeds():
    a = _make_vec("quadrotor_wind_v0", 3, AutoresetMode.NEXT_STEP, {"task": "waypoint"})
    b = _make_vec("quadrotor_wind_v0", 3, AutoresetMode.NEXT_STEP, {"task": "waypoint"})
    assert _same(a.reset(seed=4), b.reset(seed=[4, 5, 6]))
    assert not _same(a.reset(seed=4)[0], b.reset(seed=[4, 6, 5])[0])
    with pytest.raises(ValueError, match="list of 3 ints"):
        a.reset(seed=[1, 2])


@pytest.mark.parametrize("env_id", sorted(GYM_IDS))
@pytest.mark.parametrize(
    "bad, match",
    [(np.nan, "copy 2 must be finite"), (np.inf, "copy 2 must be finite"), ("shape", "shape")],
)
def test_bad_actions_raise_naming_the_copy_and_step_nothing(env_id, bad, match):
    venv = _make_vec(env_id, 4, AutoresetMode.NEXT_STEP, {})
    twin = _make_vec(env_id, 4, AutoresetMode.NEXT_STEP, {})
    venv.reset(seed=1)
    twin.reset(seed=1)
    dim = venv.single_action_space.shape[0]
    good = np.zeros((4, dim), np.float32)
    if bad == "shape":
        actions = np.zeros((3, dim), np.float32)
    else:
        actions = good.copy()
        actions[2, dim - 1] = bad
    with pytest.raises(ValueError, match=match):
        venv.step(actions)
    assert _same(venv.step(good), twin.step(good))  # nothing was half-applied


@pytest.mark.parametrize("env_id", sorted(GYM_IDS))
def test_gymnasium_vector_api(env_id):
    n = 3
    venv = gymnasium.make_vec(GYM_IDS[env_id], num_envs=n)  # the vector entry point by default
    env = venv.unwrapped
    assert type(env).__name__ == "vector_env" and env.num_envs == n
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    single = marl_sampling.make(env_id)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space == batch_space(single.observation_space, n)
    assert env.action_space == batch_space(single.action_space, n)
    obs, info = venv.reset(seed=0)
    assert obs in env.observation_space
    flat = {**info, **info.get("wind_parameters", {})}
    flat.pop("wind_parameters", None)
    assert all(flat[f"_{k}"].all() and len(v) == n for k, v in flat.items() if k[0] != "_")
    venv.action_space.seed(0)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert obs in env.observation_space and obs.dtype == np.float32
    assert rew.shape == (n,) and rew.dtype == np.float64
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_ and term.shape == trunc.shape == (n,)
    for key in info:
        if not key.startswith("_"):
            assert f"_{key}" in info and info[f"_{key}"].shape == (n,)
    with pytest.raises(ValueError, match="autoreset_mode"):
        _make_vec(env_id, 2, "Sometimes", {})
    with pytest.raises(ValueError, match="option"):
        _make_vec(env_id, 2, AutoresetMode.NEXT_STEP, {"no_such_field": 1})


def test_disabled_autoreset_needs_a_reset_mask():
    venv = _make_vec("quadrotor_wind_v0", 2, AutoresetMode.DISABLED, {"horizon": 3})
    ref = _make_vec("quadrotor_wind_v0", 2, AutoresetMode.DISABLED, {"horizon": 3}, kind="sync")
    assert _same(venv.reset(seed=2), ref.reset(seed=2))
    acts = np.tile(_actions(venv.unwrapped.cfg, np.random.default_rng(0), 1), (2, 1)) * 0.0
    for _ in range(3):
        got = venv.step(acts)
        assert _same(got, ref.step(acts))
    assert got[3].all()
    with pytest.raises(ValueError, match="reset_mask"):
        venv.step(acts)
    mask = np.array([True, False])
    got = venv.reset(options={"reset_mask": mask})
    assert _same(got, ref.reset(options={"reset_mask": mask.copy()}))
    assert list(got[1]["_event"]) == [True, False]


def test_threaded_kernel_gives_the_same_episodes():
    """vector_env(threaded=True) (prange over the copies) steps exactly as the serial kernel."""
    config = {"task": "proximity", "threaded": True}
    ours = _make_vec("quadrotor_wind_v0", 6, AutoresetMode.NEXT_STEP, config)
    ref = _make_vec("quadrotor_wind_v0", 6, AutoresetMode.NEXT_STEP, {"task": "proximity"})
    assert _same(ours.reset(seed=30), ref.reset(seed=30))
    acts = _actions(ref.unwrapped.cfg, np.random.default_rng(1), 6 * 200).reshape(200, 6, 4)
    for a in acts:
        assert _same(ours.step(a), ref.step(a))
    with pytest.raises(ValueError, match="threaded"):
        _make_vec("quadrotor_wind_v0", 2, AutoresetMode.NEXT_STEP, {"threaded": 1})


_SUBPROCESS = """
import hashlib, sys
import numpy as np
import gymnasium
import marl_sampling
from tests.envs.test_vector_gym import _actions, _canon
venv = gymnasium.make_vec(sys.argv[1], 4, vectorization_mode="vector_entry_point", horizon=60)
h = hashlib.sha256()
_canon(venv.reset(seed=9), h)
acts = _actions(venv.unwrapped.cfg, np.random.default_rng(3), 4 * 150).reshape(150, 4, -1)
for a in acts:
    _canon(list(venv.step(a)), h)
print(h.hexdigest())
"""


@pytest.mark.parametrize("env_id", sorted(GYM_IDS))
def test_same_digest_in_two_processes(env_id):
    def run():
        out = subprocess.run(
            [sys.executable, "-c", _SUBPROCESS, GYM_IDS[env_id]],
            capture_output=True, text=True, check=True, timeout=600,
        )  # fmt: skip
        return out.stdout.strip().splitlines()[-1]

    first, second = run(), run()
    assert len(first) == 64 and first == second
