"""Deprecated: the experiments moved to ``eval.reproduce.experiments.pitch`` (issue 20: experiment
drivers live outside the library; "scenario" names an eval-suite entry only). This module forwards
every name there with a ``DeprecationWarning`` for one version and then goes."""

from marl_sampling._moved import forwarder

__getattr__ = forwarder(__name__, "eval.reproduce.experiments.pitch")
