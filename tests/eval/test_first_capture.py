"""``eval.reproduce.first_capture``: the first capture's step against Fig. 4.4(a)'s k = 125."""

import pytest

import marl_sampling
from eval.reproduce.first_capture import episode, main, summary


def fake(first, n_vehicles=10, steps=3000):
    return {
        "first_capture": first,
        "captures": 0 if first is None else 1,
        "steps": steps,
        "vehicle_steps_at_limit": n_vehicles * steps // 2,
        "vehicle_steps": n_vehicles * steps,
        "captures_at": {"125": int(first is not None and first <= 125), "3000": int(bool(first))},
        "coverage_at": {"125": 0.25, "3000": 0.75},
    }


def test_summary_counts_censored_episodes_as_later_than_every_step():
    s = summary([fake(10), fake(100), fake(200), fake(None)], horizon=3000)
    assert s["captured_by_text_step"] == 2 and s["fraction_by_text_step"] == 0.5
    assert s["quartiles"] == [10, 100, 200] and s["median"] == 100
    assert s["episodes_without_capture"] == 1
    lo, hi = s["fraction_by_text_step_ci95"]
    assert 0.0 < lo < 0.5 < hi < 1.0
    assert s["fraction_vehicle_steps_at_limit"] == 0.5
    assert s["mean_captures_at"] == {"125": 0.5, "3000": 0.75}
    assert s["mean_coverage_at"] == {"125": 0.25, "3000": 0.75}
    late = summary([fake(126), fake(None), fake(None), fake(None)], horizon=3000)
    assert late["captured_by_text_step"] == 0 and late["fraction_by_text_step_ci95"][0] == 0.0
    assert late["median"] is None and late["quartiles"] == [126, None, None]


def test_an_episode_reports_its_first_capture_step():
    config = {
        "sensor_model": "text",
        "target_motion": "static",
        "n_vehicles": 3,
        "threshold": -1.0,
        "grid_n": 20,
        "half_width": 2.0,
        "horizon": 130,
    }
    ep = episode("target_detection_v0", config, "random", 4)
    assert ep["steps"] == 130 and ep["vehicle_steps"] == 3 * 130
    # replay: the env's own info says when the first capture came
    from baselines import make

    env = marl_sampling.make("target_detection_v0", **config)
    policy = make("random", env)
    obs, _ = env.reset(seed=4)
    policy.reset(4)
    first = None
    for k in range(1, 131):
        obs, _, _, _, info = env.step(policy.act(obs))
        if first is None and info["quad_0"]["total_captures"] > 0:
            first = k
        if k == 125:
            at_125 = (info["quad_0"]["total_captures"], info["quad_0"]["coverage"])
    assert first is not None and ep["first_capture"] == first
    assert ep["captures"] == info["quad_0"]["total_captures"] >= 1
    assert 0 <= ep["vehicle_steps_at_limit"] <= ep["vehicle_steps"]
    assert (ep["captures_at"], ep["coverage_at"]) == ({"125": at_125[0]}, {"125": at_125[1]})


def test_an_unknown_scenario_is_an_error_not_a_traceback(capsys):
    assert main(["--scenario", "nope", "--plot", ""]) == 2
    assert "unknown scenario" in capsys.readouterr().err


def test_an_unknown_motion_is_refused_by_the_env():
    with pytest.raises(ValueError, match="target_motion"):
        episode("target_detection_v0", {"target_motion": "flying"}, "random", 0)
