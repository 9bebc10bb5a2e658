"""Same seed, same episode on every x86-64 CPU: one numerics mode, set up before numpy, OpenBLAS
and numba load.

Three libraries choose their code paths by the CPU they load on, and the paths round
differently in the last bits, so an episode (whose tracker maps, GP posteriors and wind
estimates feed back into the observations) would depend on the host:

* numpy: its dispatched loops (``exp``, ``log``, ``sin``, sums) take AVX-512 paths on X86_V4
  CPUs; fixed by ``NPY_DISABLE_CPU_FEATURES``.
* OpenBLAS (numpy's and scipy's copies): the kernel set it picks (Haswell, SkylakeX, Zen, ...);
  fixed by ``OPENBLAS_CORETYPE``.
* numba: the code LLVM generates for the host CPU (vector width, FMA contraction, unrolling);
  fixed by ``NUMBA_CPU_NAME`` and ``NUMBA_CPU_FEATURES``.

The default mode, ``portable``, pins all three at the AVX2 level (x86-64-v3: numpy's X86_V3
loops, OpenBLAS's Haswell kernels, numba code for a Haswell CPU with its own features and no
others), which every x86-64 CPU with AVX2 and FMA runs; on a CPU without AVX-512 it is what the
libraries choose anyway, so there it costs nothing. ``MARL_SAMPLING_NUMERICS=native`` leaves the
host's choices (faster on AVX-512 CPUs, episodes that may differ from other machines').

The variables only act when set before the library loads, so ``marl_sampling/__init__.py``
calls ``setup()`` first: in a process that imports ``marl_sampling`` (or runs the
``marl-sampling`` command, the leaderboard runner, the test suite) before numpy, the mode is
whole. Where numpy was imported first on an AVX-512 CPU, or numba compiled before, the part that
can no longer change is reported by ``mode()`` and in a ``NumericsWarning``; setting the
variables of ``variables()`` in the shell (``marl-sampling numerics`` prints them)
makes such a process portable too. Subprocesses inherit the variables. Result files and policy
manifests record ``mode()`` (``eval/provenance.py``).

Off x86-64, or on a CPU without AVX2 and FMA, the mode is ``native`` (there is no common
baseline to pin); ``mode()`` says so.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
import warnings

MODE_VARIABLE = "MARL_SAMPLING_NUMERICS"
MODES = ("portable", "native")
NUMBA_CPU = "haswell"
# numba's features for NUMBA_CPU: the model's own (LLVM's haswell), named so that none of the
# host's (AVX-512 on newer CPUs) is added; "+avx2" is one of haswell's, so this adds nothing
NUMBA_FEATURES = "+avx2"
OPENBLAS_CORE = "Haswell"


class NumericsWarning(UserWarning):
    """The portable numerics mode could not be set up whole in this process."""


def requested() -> str:
    """The mode asked for by ``MARL_SAMPLING_NUMERICS`` (default ``portable``)."""
    value = os.environ.get(MODE_VARIABLE, "portable").strip().lower() or "portable"
    if value not in MODES:
        raise ValueError(f"{MODE_VARIABLE} must be one of {list(MODES)}, got {value!r}")
    return value


def numpy_disabled_features() -> list[str]:
    """numpy's dispatch targets above X86_V3, by the names of the installed numpy's build
    (numpy 2.4 groups them as X86_V4; earlier releases name each AVX-512 set)."""
    try:
        major, minor = (int(p) for p in importlib.metadata.version("numpy").split(".")[:2])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        major, minor = 2, 4
    if (major, minor) >= (2, 4):
        return ["X86_V4", "AVX512_ICL", "AVX512_SPR"]
    return ["AVX512F", "AVX512CD", "AVX512_KNL", "AVX512_KNM", "AVX512_SKX", "AVX512_CLX",
            "AVX512_CNL", "AVX512_ICL", "AVX512_SPR"]  # fmt: skip


def host_flags() -> set[str]:
    """The CPU's feature flags (``/proc/cpuinfo``; llvmlite's host features elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                head, _, body = line.partition(":")
                if head.strip() == "flags":
                    return set(body.split())
    except OSError:
        pass
    try:
        from llvmlite import binding

        return {k for k, on in binding.get_host_cpu_features().items() if on}
    except Exception:  # no llvmlite, or no answer: treat as unknown
        return set()


def supported() -> bool:
    """Whether this host can run the portable mode: x86-64 with AVX2 and FMA."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    return {"avx2", "fma"} <= host_flags()


def variables() -> dict[str, str]:
    """The environment of the portable mode (merged with a ``NPY_DISABLE_CPU_FEATURES`` the user
    set)."""
    disabled = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
    for name in numpy_disabled_features():
        if name not in disabled:
            disabled.append(name)
    return {
        "NPY_DISABLE_CPU_FEATURES": " ".join(disabled),
        "OPENBLAS_CORETYPE": OPENBLAS_CORE,
        "NUMBA_CPU_NAME": NUMBA_CPU,
        "NUMBA_CPU_FEATURES": NUMBA_FEATURES,
    }


_state: dict = {}


def setup() -> None:
    """Put this process (and its children) in the requested mode, as far as it still can be;
    called by ``marl_sampling/__init__.py`` before numpy or numba is imported there."""
    if _state:
        return
    mode = requested()
    if mode == "native" or not supported():
        _state["requested"] = mode
        _state["supported"] = supported()
        return
    _state["requested"] = mode
    _state["supported"] = True
    _state["numpy_first"] = "numpy" in sys.modules
    _state["scipy_blas_first"] = "scipy.linalg" in sys.modules
    os.environ.update(variables())
    numba = sys.modules.get("numba")
    if numba is not None:
        from numba.core import config, registry

        _state["numba_compiled"] = "_toplevel_target_context" in vars(registry.cpu_target)
        # the config as the variables give it, now (numba re-reads its variables before a
        # compilation when they changed, which would reset what was set at run time since)
        config.reload_config()
    lost = _lost()
    if lost:
        warnings.warn(
            f"marl_sampling: {', '.join(lost)} loaded before marl_sampling, so its results "
            "depend on this CPU and episodes may differ from other machines'. Import "
            "marl_sampling first, or set these variables before Python starts: "
            + " ".join(f"{k}='{v}'" for k, v in variables().items()),
            NumericsWarning,
            stacklevel=3,
        )


def numpy_cpu_features() -> dict:
    """numpy's ``__cpu_features__`` (feature -> whether its loops use it)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__
    return __cpu_features__


def _numpy_portable() -> bool:
    if "numpy" not in sys.modules:
        return True  # loads later, under the variables
    __cpu_features__ = numpy_cpu_features()
    return not any(__cpu_features__.get(name) for name in numpy_disabled_features())


def openblas_cores() -> list[str]:
    """The kernel sets of the OpenBLAS libraries loaded in this process (threadpoolctl)."""
    from threadpoolctl import threadpool_info

    infos = threadpool_info()
    return [str(i.get("architecture")) for i in infos if i["internal_api"] == "openblas"]


def _openblas_portable() -> bool:
    if "numpy" not in sys.modules:
        return True
    return all(core == OPENBLAS_CORE for core in openblas_cores())


def _numba_portable() -> bool:
    numba = sys.modules.get("numba")
    if numba is None:
        return True
    from numba.core import config

    return config.CPU_NAME == NUMBA_CPU and config.CPU_FEATURES == NUMBA_FEATURES


def mode_parts() -> dict[str, bool]:
    """For numpy, OpenBLAS and numba: whether it computes as the portable mode says."""
    return {
        "numpy": _numpy_portable(),
        "OpenBLAS": _openblas_portable(),
        "numba": _numba_portable(),
    }


def mode() -> str:
    """``portable`` when numpy, OpenBLAS and numba all compute in the portable mode, else
    ``native`` (asked for, or off x86-64 / without AVX2), or ``partial: <parts>`` naming what
    loaded before the mode could be set up."""
    setup()
    if _state["requested"] == "native" or not _state["supported"]:
        return "native"
    lost = _lost()
    return "portable" if not lost else "partial: " + ", ".join(lost)


def _lost() -> list[str]:
    """The libraries that do not compute as the portable mode says (in a process set up for
    it)."""
    lost = [part for part, ok in mode_parts().items() if not ok]
    if _state.get("numba_compiled"):
        lost.append("numba (compiled before)")
    return lost


def main(argv=None) -> int:
    """``marl-sampling numerics``: print the shell lines of the portable mode."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="marl-sampling numerics",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.parse_args(argv)
    for key, value in variables().items():
        print(f"export {key}='{value}'")
    return 0
