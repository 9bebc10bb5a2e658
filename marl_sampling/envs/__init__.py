"""The environments, registered with ``marl_sampling.registry`` (import of this package is cheap:
each env module is imported when it is first made)."""

from marl_sampling.registry import register

register("target_detection_v0", "marl_sampling.envs.target_detection")
