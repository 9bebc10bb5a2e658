"""The environments, registered with ``marl_sampling.registry`` (import of this package is cheap:
each env module is imported when it is first made).

PettingZoo-style modules: ``from marl_sampling.envs import target_detection_v0``, then
``target_detection_v0.parallel_env(**config)`` or ``target_detection_v0.env(**config)`` (AEC);
the single-agent ``quadrotor_wind_v0`` and ``pitch_stand_v0`` have ``env(**config)`` (a
``gymnasium.Env``). ``register_gymnasium_envs`` is the ``gymnasium.envs`` entry point declared in
``pyproject.toml``.
"""

from marl_sampling.registry import register

register("target_detection_v0", "marl_sampling.envs.target_detection")
register("gp_coverage_v0", "marl_sampling.envs.gp_coverage")
register(
    "pitch_stand_v0",
    "marl_sampling.envs.pitch_stand",
    kind="gymnasium",
    gymnasium_id="marl_sampling/PitchStand-v0",
    vector_entry_point="vector_env",
    max_episode_steps=500,  # the default horizon (tests/test_conventions.py checks it)
)
register("proximity_flight_v0", "marl_sampling.envs.proximity_flight")
register(
    "quadrotor_wind_v0",
    "marl_sampling.envs.quadrotor_wind",
    kind="gymnasium",
    gymnasium_id="marl_sampling/QuadrotorWind-v0",
    vector_entry_point="vector_env",
    max_episode_steps=500,  # the default horizon (tests/test_conventions.py checks it)
)


GYMNASIUM_IDS = ("marl_sampling/PitchStand-v0", "marl_sampling/QuadrotorWind-v0")


def register_gymnasium_envs() -> tuple:
    """Gymnasium's plugin hook (the ``gymnasium.envs`` entry point of ``pyproject.toml``): the
    ids are registered when this package is imported; returns them."""
    import gymnasium

    missing = [i for i in GYMNASIUM_IDS if i not in gymnasium.registry]
    if missing:
        raise RuntimeError(f"Gymnasium ids not registered: {missing}")
    return GYMNASIUM_IDS
