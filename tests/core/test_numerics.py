"""The portable numerics mode (``marl_sampling._numerics``): in force in this suite, set up
before numpy and numba load, reported when it could not be, and giving the recorded episodes
under another numerics setting of the same CPU (the AVX2-only emulation of an AVX-512 host)."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import numba
import pytest

from marl_sampling import _numerics
from tests import recorded

ROOT = pathlib.Path(__file__).resolve().parents[2]
AVX512 = any(flag.startswith("avx512") for flag in _numerics.host_flags())
# what the issue found makes an AVX-512 host compute as an AVX2-only one, set from outside
AVX2_ONLY = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "NUMBA_CPU_NAME": "haswell",
}


def bare_environment(**extra) -> dict:
    """This process's environment without the mode's variables: a process started from a shell."""
    env = {k: v for k, v in os.environ.items() if k not in _numerics.variables()}
    env.pop(_numerics.MODE_VARIABLE, None)
    env.update(extra)
    return env


def python(code: str, env: dict) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, "-W", "always", "-c", code],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    return done


def test_the_suite_runs_in_the_requested_mode():
    if _numerics.requested() == "native" or not _numerics.supported():
        assert _numerics.mode() == "native"
        return
    assert _numerics.mode() == "portable"
    for key, value in _numerics.variables().items():
        assert os.environ[key] == value  # the children (xdist workers, subprocesses) inherit it
    assert numba.config.CPU_NAME == "haswell"
    assert numba.config.CPU_FEATURES == "+avx2"
    features = _numerics.numpy_cpu_features()
    assert not any(features.get(name) for name in _numerics.numpy_disabled_features())
    assert set(_numerics.openblas_cores()) <= {"Haswell"}


def test_a_mode_that_does_not_exist_is_refused(monkeypatch):
    monkeypatch.setenv(_numerics.MODE_VARIABLE, "fastest")
    with pytest.raises(ValueError, match="MARL_SAMPLING_NUMERICS.*'fastest'"):
        _numerics.requested()
    monkeypatch.setenv(_numerics.MODE_VARIABLE, " Native ")
    assert _numerics.requested() == "native"


def test_numpys_feature_names_follow_its_version(monkeypatch):
    import importlib.metadata

    monkeypatch.setattr(importlib.metadata, "version", lambda name: "2.4.1")
    assert _numerics.numpy_disabled_features()[0] == "X86_V4"
    monkeypatch.setattr(importlib.metadata, "version", lambda name: "2.2.6")
    assert "AVX512F" in _numerics.numpy_disabled_features()
    assert "X86_V4" not in _numerics.numpy_disabled_features()


def test_a_users_disabled_features_are_kept(monkeypatch):
    monkeypatch.setenv("NPY_DISABLE_CPU_FEATURES", "AVX512_SPR,F16C")
    disabled = _numerics.variables()["NPY_DISABLE_CPU_FEATURES"].split()
    assert disabled[:2] == ["AVX512_SPR", "F16C"]
    assert set(_numerics.numpy_disabled_features()) <= set(disabled)
    assert len(disabled) == len(set(disabled))


def test_the_mode_is_set_up_before_numpy_and_numba_load():
    code = (
        "import os, sys\n"
        "import marl_sampling\n"
        "from marl_sampling import _numerics\n"
        "print(_numerics.mode())\n"
        "print(os.environ['NUMBA_CPU_NAME'], sys.modules['numba'].config.CPU_NAME)\n"
    )
    lines = python(code, bare_environment()).stdout.split("\n")
    assert lines[0] == ("portable" if _numerics.supported() else "native")
    if _numerics.supported():
        assert lines[1] == "haswell haswell"


def test_numba_compiling_first_is_reported():
    """A process that compiled a numba function before importing marl_sampling cannot change
    numba's code generation any more: ``mode()`` says so and a ``NumericsWarning`` is shown."""
    code = (
        "import numba\n"
        "numba.njit(lambda x: x + 1)(1)\n"
        "import marl_sampling\n"
        "from marl_sampling import _numerics\n"
        "print(_numerics.mode())\n"
    )
    done = python(code, bare_environment())
    if not _numerics.supported():  # off x86-64 or without AVX2: no mode to lose, nothing said
        assert done.stdout.strip() == "native" and "NumericsWarning" not in done.stderr
        return
    assert done.stdout.strip() == "partial: numba (compiled before)"
    assert "NumericsWarning" in done.stderr and "NUMBA_CPU_NAME='haswell'" in done.stderr


def test_numpy_imported_first_is_reported_where_it_matters():
    """numpy loaded before marl_sampling keeps the host's loops: on an AVX-512 CPU the mode is
    partial (and says so); elsewhere numpy's loops are the portable ones anyway."""
    code = "import numpy\nimport marl_sampling\nprint(marl_sampling._numerics.mode())\n"
    done = python(code, bare_environment())
    if not _numerics.supported():
        assert done.stdout.strip() == "native" and "NumericsWarning" not in done.stderr
    elif AVX512:
        assert done.stdout.startswith("partial: numpy")
        assert "NumericsWarning" in done.stderr
    else:
        assert done.stdout.strip() == "portable"
        assert "NumericsWarning" not in done.stderr


# one case of each kind of numerics the issue found CPU-dependent: numba with numpy's exp and
# log (the tracker's info gain), OpenBLAS (the GP's solves), both (the Bayesian wind estimate)
CROSS_CASES = [("target_detection_v0", "info-gain"), ("gp_coverage_v1", "default")]
SETTINGS = {
    "portable (the default)": {},
    "AVX2-only emulation, native mode": {**AVX2_ONLY, _numerics.MODE_VARIABLE: "native"},
}
if not AVX512:  # native numerics on an AVX-512 CPU are what the portable mode exists to avoid
    SETTINGS["native"] = {_numerics.MODE_VARIABLE: "native"}


@pytest.mark.slow
@pytest.mark.parametrize("setting", list(SETTINGS))
def test_recorded_episodes_under_another_numerics_setting(setting):
    """The recorded digests under each numerics setting, in a fresh process: the portable
    default, and the variables that make an AVX-512 host compute as an AVX2-only one. Native
    numerics on an AVX-512 CPU are the case the portable mode exists for: they may differ, so
    that setting is compared only on CPUs without AVX-512."""
    code = (
        "import marl_sampling\n"
        "from tests import recorded\n"
        f"for env_id, name in {CROSS_CASES!r}:\n"
        "    print(recorded.trace_digest(recorded.play_case(env_id, name)))\n"
    )
    digests = python(code, bare_environment(**SETTINGS[setting])).stdout.split()
    assert digests == [recorded.load(e)[n]["digest"] for e, n in CROSS_CASES]


def entry_modules() -> list[str]:
    """The modules a user runs with ``python -m`` (the ``marl-sampling`` commands' modules)."""
    from marl_sampling.cli import COMMANDS

    return sorted({module for module, _ in COMMANDS.values()} | {"train.benchmarl"})


@pytest.mark.slow
@pytest.mark.parametrize("module", entry_modules())
def test_every_entry_module_sets_the_mode_up_before_numpy_loads(module):
    """``python -m eval.leaderboard.run`` and the other tools import ``marl_sampling`` before
    numpy, so their processes run in the whole mode on any CPU (on one without AVX-512 a late numpy
    would go unnoticed in the mode, so the order itself is checked)."""
    code = (
        f"import importlib\nimportlib.import_module({module!r})\n"
        "from marl_sampling import _numerics\nprint(_numerics._state.get('numpy_first'))\n"
    )
    assert python(code, bare_environment()).stdout.strip() == "False"
