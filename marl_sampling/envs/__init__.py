"""The environments, registered with ``marl_sampling.registry`` (import of this package is cheap:
each env module is imported when it is first made)."""

from marl_sampling.registry import register

register("target_detection_v0", "marl_sampling.envs.target_detection")
register("gp_coverage_v0", "marl_sampling.envs.gp_coverage")
register(
    "pitch_stand_v0",
    "marl_sampling.envs.pitch_stand",
    kind="gymnasium",
    gymnasium_id="marl_sampling/PitchStand-v0",
    vector_entry_point="vector_env",
)
register("proximity_flight_v0", "marl_sampling.envs.proximity_flight")
register(
    "quadrotor_wind_v0",
    "marl_sampling.envs.quadrotor_wind",
    kind="gymnasium",
    gymnasium_id="marl_sampling/QuadrotorWind-v0",
    vector_entry_point="vector_env",
)
