"""Analytic baselines behind one ``Policy`` interface: ``baselines.make(name, env)``.

| name | env | dissertation | privileged |
|---|---|---|---|
| ``random`` | any env | - | no |
| ``lawnmower`` | ``target_detection_v0``, ``gp_coverage_v0`` (and v1) | - | no |
| ``physics_inspired`` | ``target_detection_v0`` | 4.3, Algorithm 1, (4.5)–(4.6) | no |
| ``pitch_fl`` | ``pitch_stand_v0`` | 3.2.2, (3.43) | no |
| ``potential_field`` | ``proximity_flight_v0`` | 3.3.2, (3.53)–(3.57) | no |
| ``stc_splay_uniform`` | ``gp_coverage_v0`` (and v1) | 5.4, STC path, base scale (5.7a) | yes |
| ``stc_splay`` | ``gp_coverage_v0`` (and v1) | Table 5.1: transform, STC, splay (Fig. 5.7b) | yes |
| ``explore_exploit`` | ``gp_coverage_v0`` (and v1), unknown scales | 5.5–5.7, lag splay, STC | no |
| ``fl_nominal`` | ``quadrotor_wind_v0`` | 3.1.2, nominal model (Fig. 3.4 dashed) | no |
| ``fl_true_wind`` | ``quadrotor_wind_v0`` | 3.1.2, aerodynamic model, true wind | yes |
| ``fl_estimated_wind`` | ``quadrotor_wind_v0`` | 3.1.2–3.1.4, wind estimated (2.26)–(2.27) | no |
| ``attitude_pid`` | ``quadrotor_wind_v0`` (attitude actions) | plain PID | no |
"""

from __future__ import annotations

from baselines.base import Policy
from baselines.explore_exploit import ExploreExploitPolicy
from baselines.flight import (
    AttitudePIDPolicy,
    FLEstimatedWindPolicy,
    FLNominalPolicy,
    FLTrueWindPolicy,
)
from baselines.physics_inspired import PhysicsInspiredPolicy
from baselines.pitch_fl import PitchFeedbackLinearizationPolicy
from baselines.potential_field import PotentialFieldPolicy
from baselines.simple import LawnmowerPolicy, RandomPolicy
from baselines.stc_splay import StcSplayPolicy, StcSplayUniformPolicy

# the baselines by name; each class declares the envs it supports (``envs``, None: any)
BASELINES = {
    cls.name: cls
    for cls in (
        RandomPolicy,
        LawnmowerPolicy,
        PhysicsInspiredPolicy,
        PitchFeedbackLinearizationPolicy,
        PotentialFieldPolicy,
        StcSplayUniformPolicy,
        StcSplayPolicy,
        ExploreExploitPolicy,
        FLNominalPolicy,
        FLTrueWindPolicy,
        FLEstimatedWindPolicy,
        AttitudePIDPolicy,
    )
}


def available() -> list[str]:
    return sorted(BASELINES)


def _baseline(name: str):
    if name not in BASELINES:
        hint = (
            "; a policy directory or module:callable SPEC loads with "
            "eval.leaderboard.policies.make_policy(spec, env)"
            if ":" in name
            else ""
        )
        raise ValueError(f"unknown baseline {name!r}; available: {', '.join(available())}{hint}")
    return BASELINES[name]


def supports(name: str, env_id: str) -> bool:
    """Whether baseline ``name`` runs on env ``env_id`` (its class's ``envs``; a later version
    of a declared env too, through its record: ``registry.inherited``)."""
    envs = _baseline(name).envs
    if envs is None:
        return True
    from marl_sampling import registry

    return env_id in envs or (
        env_id in registry.registered_envs() and registry.inherited(envs, env_id) is not None
    )


def supporting(env_id: str, analytic_only: bool = False) -> list[str]:
    """The baselines that support ``env_id``, sorted (``analytic_only``: without ``random``)."""
    return [
        name
        for name in available()
        if supports(name, env_id) and not (analytic_only and name == "random")
    ]


def make(name: str, env, **kwargs) -> Policy:
    """The baseline ``name`` for ``env`` (a ParallelEnv of this package)."""
    cls = _baseline(name)
    env_id = env.metadata.get("name")
    if not supports(name, env_id):
        raise ValueError(f"baseline {name!r} supports {list(cls.envs)}, not {env_id!r}")
    return cls(env, **kwargs)


__all__ = ["Policy", "make", "available", "supports", "supporting", "BASELINES"]
