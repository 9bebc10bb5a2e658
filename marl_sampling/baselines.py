"""``marl_sampling.baselines``: the analytic baselines under the library's own name.

The baselines live in the top-level package ``baselines`` (a layer above the library,
``docs/ARCHITECTURE.md``); this module re-exports it so that code need not import a top-level
name that other projects (OpenAI Baselines, a user's own ``baselines/``) also use::

    from marl_sampling import baselines
    policy = baselines.make("physics_inspired", env)
"""

from baselines import BASELINES, Policy, available, make, supports

__all__ = ["BASELINES", "Policy", "available", "make", "supports"]
