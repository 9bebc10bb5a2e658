"""The batched team envs (``marl_sampling.make_vec``): copy i replays the single env's episode.

For every team env and every config the suites publish (shortened through the episode-length
field), B copies seeded with a list of seeds are played under random actions through two
episodes each (the second after the same-step auto-reset), and each copy is compared, step by
step, with ``marl_sampling.make(env_id, **config)`` reset with its seed and then reset again
without one: observations, rewards, flags, infos and ``state()``, bit for bit. Also: int seeds,
the disabled auto-reset and partial resets, agents that leave early, bad actions (nothing
half-applied), and the same episodes in another process.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard.suites import all_scenarios
from marl_sampling import registry
from marl_sampling.envs.vector import TeamVectorEnv, make_vec
from tests.recorded import trace_digest

SHORT = registry.per_version(
    {  # every version of each team env
        "target_detection_v0": ("horizon", 25),
        "proximity_flight_v0": ("horizon", 25),
        "gp_coverage_v0": ("horizon", 12),
    }
)
TEAM = tuple(SHORT)


def published() -> dict:
    out = {sc.id: (sc.env, dict(sc.config)) for sc in all_scenarios().values() if sc.env in TEAM}
    # the other modes of target detection: static targets, the 6-DOF fleet in gusts, the text's
    # sensor model
    out["td-static-declaring"] = (
        "target_detection_v0",
        {
            "target_motion": "static",
            "n_vehicles": 3,
            "threshold": -1.0,
            "p_false": 0.5,
            "p_detect": 0.9,
            "grid_n": 20,
            "half_width": 2.0,
        },
    )
    out["td-info-gain"] = ("target_detection_v0", {"n_vehicles": 3, "info_gain_weight": 0.5})
    # the copies' 6-DOF fleets stepped together (fleet.FleetStack), in gusts, mutual downwash
    out["td-quadrotor-gusts"] = (
        "target_detection_v0",
        {
            "dynamics": "quadrotor",
            "n_vehicles": 3,
            "wind": {"uniform": {"speed": 2.0}, "dryden": {"sigma": 0.5}},
            "threshold": -4.0,
        },
    )
    # the text's sensor model (4.2.1: every report's response z = m + w), declaring often
    out["td-text-sensor"] = (
        "target_detection_v0",
        {
            "sensor_model": "text",
            "target_motion": "static",
            "n_vehicles": 3,
            "threshold": -1.0,
            "grid_n": 20,
            "half_width": 2.0,
        },
    )
    return out


CASES = published()


def shortened(env_id, config):
    field, value = SHORT[env_id]
    return {**config, field: value}


def single_episode(env, seed, actions):
    """Records of one episode of a single env: reset (seed or None), then the given actions
    (T, N, A) until it ends; returns the records and the number of steps taken."""
    obs, info = env.reset(seed=seed)
    records = [("reset", obs, info, env.state())]
    for a in actions:
        live = list(env.agents)
        act = {agent: a[env.possible_agents.index(agent)] for agent in live}
        obs, rew, term, trunc, info = env.step(act)
        records.append(("step", obs, rew, term, trunc, info, env.state()))
        if not env.agents:
            break
    return records


def assert_copy_matches(vec_rec, single_rec, i, agents, label):
    """The vec env's records of copy i equal the single env's, bit for bit."""
    assert len(vec_rec) >= len(single_rec), label
    for k, (v, s) in enumerate(zip(vec_rec, single_rec)):
        where = f"{label}: record {k} ({s[0]})"
        if s[0] == "reset":
            _, obs, info, state = s
            v_obs, v_info, v_state = v[1], v[2], v[3]
        else:
            _, obs, rew, term, trunc, info, state = s
            v_obs, v_rew, v_term, v_trunc, v_info, v_state = v[1:]
            for n, a in enumerate(agents):
                if a in rew:
                    assert v_rew[i, n] == rew[a], f"{where}: reward of {a}"
                    assert v_term[i, n] == term[a] and v_trunc[i, n] == trunc[a], where
                else:  # left before this step: black death
                    assert v_rew[i, n] == 0.0 and v_term[i, n], f"{where}: {a} gone"
        for n, a in enumerate(agents):
            if a in obs:
                assert v_obs[i, n].tobytes() == obs[a].tobytes(), f"{where}: obs of {a}"
                for key, value in info[a].items():
                    if isinstance(value, (bool, int, float, np.number)):
                        assert v_info[key][i, n] == value, f"{where}: info {key} of {a}"
            else:
                assert not v_obs[i, n].any(), f"{where}: obs of {a} who has left"
        assert v_state[i].tobytes() == state.tobytes(), f"{where}: state"


def play_vec(vec, seeds, actions):
    """Each copy's episodes as lists of records (arrays of every copy, indexed later), the ended
    episode's last record from the same-step auto-reset's ``final_*`` entries; and the step at
    which each episode started."""
    obs, info = vec.reset(seed=seeds)
    episodes = [[[("reset", obs, info, vec.state())]] for _ in range(vec.num_envs)]
    starts = [[0] for _ in range(vec.num_envs)]
    for t, a in enumerate(actions):
        obs, rew, term, trunc, info = vec.step(a)
        state = vec.state()
        ended = info.get("_final_obs", np.zeros(vec.num_envs, bool))
        for i in range(vec.num_envs):
            if ended[i]:
                final = (info["final_obs"], rew, term, trunc, info["final_info"])
                episodes[i][-1].append(("step", *final, info["final_state"]))
                episodes[i].append([("reset", obs, info, state)])
                starts[i].append(t + 1)
            else:
                episodes[i][-1].append(("step", obs, rew, term, trunc, info, state))
    return episodes, starts


@pytest.mark.parametrize("case", sorted(CASES))
def test_copies_replay_the_single_env_through_an_auto_reset(case):
    env_id, config = CASES[case]
    config = shortened(env_id, config)
    seeds = [11, 3, 11]
    vec = make_vec(env_id, len(seeds), **config)
    single = marl_sampling.make(env_id, **config)
    steps = 40 if registry.spec(env_id).family != "gp_coverage" else 20
    B, N, A = vec.action_space.shape
    actions = np.random.default_rng(5).uniform(-1, 1, (steps, B, N, A))
    episodes, starts = play_vec(vec, seeds, actions)
    for i, seed in enumerate(seeds):
        assert len(episodes[i]) >= 2, f"{case}: copy {i} did not reach its auto-reset"
        for e, (recs, start) in enumerate(zip(episodes[i], starts[i])):
            ref = single_episode(single, seed if e == 0 else None, actions[start:, i])
            if e < len(episodes[i]) - 1:  # a finished episode: the same length
                assert len(recs) == len(ref), f"{case} copy {i} episode {e}: length"
            assert_copy_matches(
                recs, ref[: len(recs)], i, vec.possible_agents, f"{case} copy {i} episode {e}"
            )
    vec.close()


def test_int_seed_is_seed_plus_copy_index_and_none_continues():
    vec = make_vec("target_detection_v0", 3, n_vehicles=2, horizon=5)
    obs_int, _ = vec.reset(seed=7)
    state_int = vec.state()
    obs_list, _ = vec.reset(seed=[7, 8, 9])
    assert obs_int.tobytes() == obs_list.tobytes() and state_int.tobytes() == vec.state().tobytes()
    single = marl_sampling.make("target_detection_v0", n_vehicles=2, horizon=5)
    for i in range(3):
        single.reset(seed=7 + i)
        assert single.state().tobytes() == state_int[i].tobytes()
    assert not np.array_equal(state_int[0], state_int[1])
    vec.reset()  # no seed: the generators continue, as the single env's reset() does
    single.reset(seed=9)
    single.reset()
    assert single.state().tobytes() == vec.state()[2].tobytes()


def test_disabled_auto_reset_and_partial_reset():
    vec = make_vec("target_detection_v0", 2, autoreset_mode="disabled", n_vehicles=2, horizon=3)
    vec.reset(seed=[1, 2])
    zeros = np.zeros((2, 2, 2))
    for _ in range(3):
        _, _, _, trunc, info = vec.step(zeros)
    assert trunc.all() and not info["active"].any() and "final_obs" not in info
    with pytest.raises(ValueError, match="finished"):
        vec.step(zeros)
    before = vec.state()
    obs, info = vec.reset(options={"reset_mask": np.array([False, True])})
    after = vec.state()
    assert after[0].tobytes() == before[0].tobytes()  # copy 0 untouched
    assert info["active"][1].all() and not info["active"][0].any()
    with pytest.raises(ValueError, match="finished"):
        vec.step(zeros)  # copy 0 still finished
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": [1, 0]})
    with pytest.raises(ValueError, match="autoreset_mode"):
        make_vec("target_detection_v0", 2, autoreset_mode="next_step")
    with pytest.raises(ValueError, match="autoreset_mode"):
        make_vec("target_detection_v0", 2, autoreset_mode="sometimes")
    from gymnasium.vector import AutoresetMode

    for mode in (AutoresetMode.DISABLED, "Disabled", "disabled"):
        assert make_vec("target_detection_v0", 1, autoreset_mode=mode).autoreset_mode == (
            AutoresetMode.DISABLED
        )


def test_agents_that_leave_are_masked_with_zeros():
    """proximity_flight_v0: an agent that reaches its goal leaves its copy; from the next step
    on its slot reads zeros, reward 0, terminated, inactive, until the copy's episode ends."""
    probe = make_vec("proximity_flight_v0", 1, horizon=50)
    _, info = probe.reset(seed=0)
    d = info["distance_to_goal"][0]
    radius = float(np.sort(d)[len(d) // 2 - 1] + 1e-3)  # about half the goals within reach
    vec = make_vec(
        "proximity_flight_v0", 1, horizon=50, goal_radius=radius, autoreset_mode="disabled"
    )
    vec.reset(seed=0)
    act = np.zeros((1, vec.n_agents, 2))
    obs, rew, term, trunc, info = vec.step(act)
    gone = term[0] & ~info["active"][0]
    assert 0 < gone.sum() < vec.n_agents, gone
    assert obs[0, gone].any()  # the step in which they leave still observes them
    obs, rew, term, trunc, info = vec.step(act)
    assert not obs[0, gone].any() and not rew[0, gone].any() and term[0, gone].all()
    assert info["active"][0, ~gone].all() and obs[0, ~gone].any()


def test_bad_actions_name_copy_and_agent_and_change_nothing():
    vec = make_vec("target_detection_v0", 3, n_vehicles=2, horizon=50)
    vec.reset(seed=0)
    state = vec.state()
    good = np.zeros((3, 2, 2))
    bad = good.copy()
    bad[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"copy 2, agent 'quad_1'"):
        vec.step(bad)
    bad[2, 1, 0] = np.inf
    with pytest.raises(ValueError, match=r"copy 2, agent 'quad_1'"):
        vec.step(bad)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="real"):
        vec.step(good.astype(complex))
    assert vec.state().tobytes() == state.tobytes()  # nothing half-applied
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=-1)
    with pytest.raises(ValueError, match="unknown"):
        make_vec("target_detection_v0", 2, bogus=1)


def test_single_agent_ids_give_their_gymnasium_vector_env():
    import gymnasium

    vec = make_vec("quadrotor_wind_v0", 2, autoreset_mode="next_step", horizon=20)
    ref = gymnasium.make_vec(
        "marl_sampling/QuadrotorWind-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        horizon=20,
    )
    assert isinstance(vec, gymnasium.vector.VectorEnv) and type(vec) is type(ref.unwrapped)
    a, _ = vec.reset(seed=3)
    b, _ = ref.reset(seed=3)
    assert a.tobytes() == b.tobytes()


def test_threaded_copies_give_the_same_episodes():
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (30, 4, 3, 2))
    runs = []
    for threaded in (False, True):
        vec = make_vec("target_detection_v0", 4, threaded=threaded, n_vehicles=3, horizon=20)
        rec = [vec.reset(seed=2)[0]]
        for a in actions:
            rec.append(vec.step(a)[:4])
            rec.append(vec.state())
        runs.append(trace_digest(rec))
    assert runs[0] == runs[1]
    with pytest.raises(ValueError, match="threaded"):
        make_vec("gp_coverage_v0", 2, threaded=True)


def test_spaces_and_layout_are_the_single_envs():
    vec = make_vec("target_detection_v0", 4, n_vehicles=3)
    env = marl_sampling.make("target_detection_v0", n_vehicles=3)
    assert isinstance(vec, TeamVectorEnv) and vec.possible_agents == env.possible_agents
    assert vec.single_observation_space == env.observation_space("quad_0")
    assert vec.single_action_space == env.action_space("quad_0")
    assert vec.observation_space.shape == (4, 3, env.observation_space("quad_0").shape[0])
    assert vec.state_space.shape == (4, env.state_space.shape[0])
    assert vec.observation_layout == env.observation_layout


DIGEST_SCRIPT = """
import numpy as np
from marl_sampling.envs.vector import make_vec
from tests.recorded import trace_digest
vec = make_vec("target_detection_v0", 3, n_vehicles=3, horizon=30)
rng = np.random.default_rng(0)
rec = [vec.reset(seed=[4, 5, 6])[0]]
for _ in range(45):
    rec.append(vec.step(rng.uniform(-1, 1, (3, 3, 2)))[:4])
    rec.append(vec.state())
print(trace_digest(rec))
"""


def test_same_episodes_in_another_process():
    ns: dict = {}
    exec(DIGEST_SCRIPT.replace("print(trace_digest(rec))", "out = trace_digest(rec)"), ns)
    proc = subprocess.run(
        [sys.executable, "-c", DIGEST_SCRIPT], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == ns["out"]
    assert trace_digest([1.0]) != trace_digest([1.0 + 1e-16 * 3])


def test_readme_batched_example_runs():
    import re

    from tests.project.test_readme import README

    blocks = [b for b in re.findall(r"```python\n(.*?)```", README, re.S) if "make_vec" in b]
    assert blocks, "the README shows no make_vec example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own README
    vec = namespace["vec"]
    assert namespace["obs"].shape == (64, 10, vec.single_observation_space.shape[0])
    assert namespace["rewards"].shape == (64, 10)
    assert namespace["state"].shape == vec.state_space.shape


def test_the_benchmarks_configs_are_accepted():
    """eval.perf's proximity and batched benchmarks build configs the size caps accept (a cap
    once refused their 10**9-step horizon and 10**6 h duration) and give positive finite
    figures."""
    from eval.perf.proximity import perf_proximity

    rows = perf_proximity(0.001)
    assert rows and all(np.isfinite(v) and v > 0 for _, v in rows)
    make_vec("proximity_flight_v0", 16, horizon=10**6, goal_radius=1e-9)
    make_vec("target_detection_v0", 1024, horizon=10**9)
    make_vec("gp_coverage_v0", 16, horizon=8000)  # eval.perf's and eval.perf.vector's
    marl_sampling.make("gp_coverage_v0", horizon=8000)
