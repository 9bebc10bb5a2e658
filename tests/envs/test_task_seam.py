"""The batched-task seam (``marl_sampling.envs.task.BatchedTask``): every registered env's task
conforms to it and is wrapped by the generic adapters, and so does the worked example of
``docs/adding-a-task.md`` (run here from the page), which also passes PettingZoo's API test.

``check_task`` is the conformance check: config, spaces, reset per copy (seeded: copy i with
seed s is the one-copy task with seed s), ``step(actions, live)`` -> arrays (a copy outside
``live`` left as it was, generators included), state, infos, and the render data of the one-copy
env.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import sys
import types
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import marl_sampling
from marl_sampling import registry
from marl_sampling.envs._common import TaskGymEnv, TaskParallelEnv
from marl_sampling.envs.task import BatchedTask, task_spaces
from marl_sampling.envs.vector import BatchVectorEnv, TeamVectorEnv, make_vec

ROOT = pathlib.Path(__file__).resolve().parents[2]
SMALL = registry.per_version(
    {  # a later version takes its previous version's
        "target_detection_v0": {"n_vehicles": 2, "horizon": 6, "grid_n": 12},
        "gp_coverage_v0": {"n_vehicles": 2, "horizon": 6, "grid_n": 8},
        "proximity_flight_v0": {"n_vehicles": 2, "horizon": 6},
        "quadrotor_wind_v0": {"horizon": 6},
        "pitch_stand_v0": {"horizon": 6},
    }
)
B = 3


def _frozen(rngs_of_copy) -> list:
    return [g.bit_generator.state for g in rngs_of_copy.values()]


def check_task(task, one_copy, steps: int = 4) -> None:
    """``task`` (3 copies, never reset) against the ``BatchedTask`` contract; ``one_copy()``
    builds a fresh task of the same config with one copy."""
    assert isinstance(task, BatchedTask), type(task)
    assert dataclasses.is_dataclass(task.cfg) and task.cfg.__dataclass_params__.frozen
    assert task.num_envs == B
    N, D, A, S = len(task.possible_agents), task.obs_dim, task.act_dim, task.state_dim
    obs_space, act_space = task_spaces(task)
    assert obs_space.shape == (D,) and act_space.shape == (A,)
    assert (act_space.low == -1).all() and (act_space.high == 1).all()
    assert max(_stop(v) for v in task.observation_layout.values()) == D
    for i in range(B):
        task.reset_copy(i, seed=40 + i)
    assert task.active.shape == (B, N) and task.active.dtype == np.bool_
    assert task.active.all()
    single = one_copy()
    single.reset_copy(0, seed=41)
    assert single.observations()[0].tobytes() == task.observations()[1].tobytes()
    assert single.state()[0].tobytes() == task.state()[1].tobytes()
    rng = np.random.default_rng(0)
    live = np.array([True, False, True])
    for j in range(steps):
        if not task.active.any(axis=1).all():
            break
        a = rng.uniform(-1, 1, (B, N, A))
        before = (task.observations()[1], task.state()[1], task.infos())
        rngs = getattr(task, "rngs", None)
        states = _frozen(rngs[1]) if rngs else None
        out = task.step(a, live if j % 2 else None)
        assert len(out) == 3
        rewards, terminated, truncated = out
        assert rewards.shape == (B, N) and rewards.dtype == np.float64
        for flags in (terminated, truncated):
            assert flags.shape == (B, N) and flags.dtype == np.bool_
        obs, state, infos = task.observations(), task.state(), task.infos()
        assert obs.shape == (B, N, D) and obs.dtype == np.float32
        assert (np.abs(obs) <= task.obs_bound).all()
        assert state.shape == (B, S) and state.dtype == np.float32
        assert infos and all(v.shape[:2] == (B, N) for v in infos.values()), infos
        if j % 2:  # copy 1 was outside live: as it was
            assert obs[1].tobytes() == before[0].tobytes()
            assert state[1].tobytes() == before[1].tobytes()
            for key, v in infos.items():
                assert v[1].tobytes() == before[2][key][1].tobytes(), key
            if rngs:
                assert _frozen(rngs[1]) == states
        else:
            single.step(a[1:2])
            assert single.observations()[0].tobytes() == obs[1].tobytes()
            assert single.state()[0].tobytes() == state[1].tobytes()
    more = getattr(task, "reset_infos", None)
    if more is not None:
        assert all(np.shape(v)[0] == B for v in _leaves(more()))


def _stop(v) -> int:
    return v.stop if isinstance(v, slice) else v + 1


def _leaves(d):
    for v in d.values():
        yield from _leaves(v) if isinstance(v, dict) else (v,)


@pytest.mark.parametrize("env_id", sorted(SMALL))
def test_every_env_is_a_task_behind_the_generic_adapters(env_id):
    config = SMALL[env_id]
    vec = make_vec(env_id, B, **config)
    assert isinstance(vec, (TeamVectorEnv, BatchVectorEnv))
    check_task(vec.task, lambda: make_vec(env_id, 1, **config).task)
    env = marl_sampling.make(env_id, render_mode="rgb_array", **config)
    assert isinstance(env, (TaskParallelEnv, TaskGymEnv)), type(env).__mro__
    assert isinstance(env.task, BatchedTask) and env.task.num_envs == 1
    one_agent = len(env.task.possible_agents) == 1
    assert isinstance(env, TaskGymEnv) == one_agent == isinstance(vec, BatchVectorEnv)
    env.reset(seed=0)
    frame = env.render()  # drawn from copy 0 of the task's arrays
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


def test_every_registered_env_is_covered_here():
    assert set(SMALL) == set(marl_sampling.registered_envs())


def _worked_example() -> types.ModuleType:
    """The module of ``docs/adding-a-task.md``'s worked example (its one python block)."""
    text = (ROOT / "docs" / "adding-a-task.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    module = types.ModuleType("beacon_example")
    sys.modules[module.__name__] = module
    try:
        exec(compile(code, "docs/adding-a-task.md", "exec"), module.__dict__)
    finally:
        del sys.modules[module.__name__]
    return module


def test_the_worked_example_is_a_task_behind_the_generic_adapters():
    ex = _worked_example()
    cfg = ex.BeaconConfig(n_vehicles=3, horizon=5)
    check_task(ex.BeaconTask(cfg, B), lambda: ex.BeaconTask(cfg, 1), steps=6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PettingZoo warns about things the checker then tests
        parallel_api_test(ex.parallel_env(n_vehicles=3), num_cycles=30)
    env = ex.parallel_env(render_mode="rgb_array")
    obs, _ = env.reset(seed=3)
    assert env.render().shape[2] == 3
    vec = TeamVectorEnv(ex.BeaconTask(ex.BeaconConfig(), 4))
    vobs, _ = vec.reset(seed=[3, 4, 5, 6])
    assert vobs[0, 0].tobytes() == obs["quad_0"].tobytes()
    a = np.full((4, 2, 2), 0.5)
    _, rewards, _, _, info = vec.step(a)
    _, r, _, _, _ = env.step({agent: a[0, k] for k, agent in enumerate(env.agents)})
    assert rewards[0, 0] == r["quad_0"] < 0
    assert info["distance"].shape == (4, 2)


def test_the_worked_example_holds_an_action_for_action_repeat_steps():
    """The example's config has ``action_repeat``: the adapter holds the action (rewards
    summed over the hold), with nothing written for it in the task."""
    ex = _worked_example()
    one, held = ex.parallel_env(), ex.parallel_env(action_repeat=3)
    one.reset(seed=1)
    held.reset(seed=1)
    act = {a: np.array([0.3, -0.2]) for a in one.agents}
    total = sum(one.step(act)[1]["quad_0"] for _ in range(3))
    _, r, _, _, _ = held.step(act)
    assert r["quad_0"] == pytest.approx(total, rel=1e-12)
    assert held.state().tobytes() == one.state().tobytes()


def test_a_task_that_moves_copies_outside_live_fails_the_check():
    """The check itself can fail: a task whose ``step`` ignores ``live``."""
    ex = _worked_example()

    class Careless(ex.BeaconTask):
        def step(self, actions, live=None):
            return super().step(actions, None)

    cfg = ex.BeaconConfig(horizon=8)
    with pytest.raises(AssertionError):
        check_task(Careless(cfg, B), lambda: Careless(cfg, 1))
