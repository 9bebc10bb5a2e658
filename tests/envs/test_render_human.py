"""``render_mode="human"`` without a display warns what to do, instead of showing nothing."""

import pytest

ENVS = [
    ("target_detection_v0", {"n_vehicles": 2, "horizon": 5}),
    ("quadrotor_wind_v0", {"horizon": 5}),
    ("pitch_stand_v0", {"horizon": 5}),
]


@pytest.mark.parametrize(("env_id", "config"), ENVS, ids=[e for e, _ in ENVS])
def test_human_mode_without_a_display_says_so(env_id, config, monkeypatch):
    import matplotlib

    import marl_sampling

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    env = marl_sampling.make(env_id, render_mode="human", **config)
    from marl_sampling.envs._common import NoDisplayWarning

    with pytest.warns(NoDisplayWarning, match="needs a display.*rgb_array"):
        env.reset(seed=0)
        env.render()


def test_the_check_passes_with_an_interactive_backend_and_a_display(monkeypatch):
    """The warning depends on the display: an interactive backend with DISPLAY set gets a
    figure (made here by a stand-in for pyplot, no window)."""
    import matplotlib
    import matplotlib.pyplot as plt

    from marl_sampling.envs import _common

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "tkagg")
    monkeypatch.setattr(plt, "figure", lambda figsize: ("figure", figsize))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning here
        assert _common.human_figure((3, 2)) == ("figure", (3, 2))
