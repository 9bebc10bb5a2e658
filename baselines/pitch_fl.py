"""``pitch_fl``: the feedback linearization (3.43) with a PID outer loop on ``pitch_stand_v0``.

Section 3.2.2 (``marl_sampling.control.pitch_control``): the observation gives the measured
pitch, rate, target and wind-speed estimate; the controller turns them into the differential
rotor speed u of (3.43) about the env's ``nominal_speed`` and the policy maps the rotor speeds
Omega_1,2 = Omega +- u back to the env's normalised action (Omega_k - nominal_speed) /
speed_span, clipped to [-1, 1].

``pitch_stand_v0`` is a single-agent Gymnasium env, so this policy departs from the dict
interface of ``baselines.base``: ``act`` takes the plain observation array (4,) and returns the
action array (2,) float32. It reads the stand model, the action map, the control period and the
observation scales from the env's published ``cfg`` (not privileged).
"""

from __future__ import annotations

import math

import numpy as np

from baselines.base import Policy
from marl_sampling._validation import as_array
from marl_sampling.control.pitch_control import PitchFeedbackLinearization, PitchGains


class PitchFeedbackLinearizationPolicy(Policy):
    """(3.43) + PID on the observation of ``pitch_stand_v0``; array in, array out.

    gains : ``PitchGains`` of the outer loop (default: its defaults).
    """

    name = "pitch_fl"
    envs = ("pitch_stand_v0",)
    privileged = False

    def __init__(self, env, gains: PitchGains | None = None):
        super().__init__(env)
        cfg = env.cfg
        self.cfg = cfg
        self.layout = env.observation_layout
        self.controller = PitchFeedbackLinearization(cfg.params, gains, cfg.nominal_speed)
        self.reset()

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self.controller.reset(1)

    def act(self, observations) -> np.ndarray:
        """The action (2,) float32 for one observation (4,) of ``pitch_stand_v0``."""
        obs = as_array(observations, "observations", (4,))
        c, lay = self.cfg, self.layout
        theta = obs[lay["theta"]] * math.pi
        rate = obs[lay["theta_dot"]] * c.rate_scale
        target = obs[lay["target"]] * math.pi
        wind = max(float(obs[lay["wind_speed"]]) * c.wind_scale, 0.0)
        speeds = self.controller.rotor_speeds([theta, rate], target, wind, c.dt)[0]
        action = (speeds - c.nominal_speed) / c.speed_span
        return np.clip(action, -1.0, 1.0).astype(np.float32)
