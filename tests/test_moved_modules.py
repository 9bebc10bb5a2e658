"""Names that moved out of the library keep their old import paths for one version, with a
``DeprecationWarning`` (``marl_sampling/_moved.py``)."""

import importlib
import warnings

import pytest


@pytest.mark.parametrize(
    "old, name, new",
    [
        ("marl_sampling.scenarios", "ship_landing", "eval.reproduce.experiments.flight"),
        ("marl_sampling.scenarios", "settling_time", "eval.reproduce.experiments.flight"),
        ("marl_sampling.pitch_scenarios", "closed_loop_tracking", "eval.reproduce.experiments.pitch"),
        ("marl_sampling.pitch_scenarios", "ESTIMATES", "eval.reproduce.experiments.pitch"),
        ("marl_sampling.estimation.wind_estimator", "fig2_3_experiment",
         "eval.reproduce.experiments.wind_estimation"),
    ],
)  # fmt: skip
def test_the_old_import_paths_forward_with_a_deprecation_warning(old, name, new):
    module = importlib.import_module(old)
    with pytest.warns(DeprecationWarning, match=new.replace(".", r"\.")):
        got = getattr(module, name)
    assert got is getattr(importlib.import_module(new), name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError):
            module.no_such_name  # noqa: B018 - an unknown name is still an AttributeError


def test_the_library_imports_the_experiments_only_on_the_old_paths():
    import subprocess
    import sys

    code = (
        "import sys, marl_sampling, marl_sampling.scenarios, marl_sampling.pitch_scenarios\n"
        "import marl_sampling.estimation.wind_estimator, marl_sampling.envs.pitch_stand\n"
        "sys.exit(1 if any(m.startswith('eval') for m in sys.modules) else 0)\n"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=300).returncode == 0
