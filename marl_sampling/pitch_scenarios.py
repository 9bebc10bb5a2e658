"""Deprecated: the experiments moved to ``eval.experiments.pitch`` (issue 20: experiment drivers
live outside the library; "scenario" names an eval-suite entry only). This module forwards every
name there with a ``DeprecationWarning`` for one version and then goes."""

from __future__ import annotations

import importlib
import warnings


def __getattr__(name):
    # the one upward import of the library, only on this deprecated path
    target = importlib.import_module("eval.experiments.pitch")
    if name.startswith("__") or not hasattr(target, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"marl_sampling.pitch_scenarios is deprecated: import {name} from eval.experiments.pitch",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(target, name)
