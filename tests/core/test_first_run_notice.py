"""Every numba compilation that runs is reported, one line per group, whatever the cache holds."""

import io
import pathlib
import subprocess
import sys

from marl_sampling import _numba_cache

ROOT = pathlib.Path(__file__).resolve().parents[2]
KERNELS = """
from numba import njit


@njit(cache=True)
def inner(x):
    return x * 2


@njit(cache=True)
def outer(x):
    return inner(x) + 1
"""


def _run(tmp_path, code, cache="cache", **env):
    """stderr of ``code`` run in a fresh interpreter with the kernel modules of ``tmp_path``."""
    done = subprocess.run(
        [sys.executable, "-c", "import marl_sampling\n" + code],
        cwd=ROOT,
        env={
            "NUMBA_CACHE_DIR": str(tmp_path / cache),
            "PYTHONPATH": f"{ROOT}:{tmp_path}",
            "PATH": "/usr/bin:/bin",
            **env,
        },
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "7"
    return done.stderr


def _modules(tmp_path):
    (tmp_path / "kern_a.py").write_text(KERNELS)
    (tmp_path / "kern_b.py").write_text(KERNELS)


def test_one_line_per_group_and_none_once_cached(tmp_path):
    _modules(tmp_path)
    err = _run(tmp_path, "import kern_a; print(kern_a.outer(3))")
    # inner compiles inside outer: one group, named after the outer kernel's module
    assert err.count("marl_sampling: compiling numba kernels of kern_a") == 1, err
    assert "cached in" in err
    assert "compiling" not in _run(tmp_path, "import kern_a; print(kern_a.outer(3))")


def test_a_cache_holding_other_kernels_still_reports_a_compilation(tmp_path):
    _modules(tmp_path)
    _run(tmp_path, "import kern_a; print(kern_a.outer(3))")
    err = _run(tmp_path, "import kern_a, kern_b; print(kern_a.outer(3) + kern_b.outer(0) - 1)")
    assert "of kern_b" in err and "of kern_a" not in err, err


def test_quiet_prints_nothing(tmp_path):
    _modules(tmp_path)
    err = _run(tmp_path, "import kern_a; print(kern_a.outer(3))", MARL_SAMPLING_QUIET="1")
    assert "compiling" not in err


class _Terminal(io.StringIO):
    def isatty(self):
        return True


class _Event:
    def __init__(self, module):
        self.data = {
            "dispatcher": type("D", (), {"py_func": type("F", (), {"__module__": module})})
        }


def test_on_a_terminal_the_line_finishes_with_the_count_and_the_time():
    out = _Terminal()
    notice = _numba_cache.CompileNotice("/cache", out)
    for module in ("marl_sampling.estimation.lrt", "marl_sampling.wind.kernel"):
        notice.on_start(_Event(module))
        notice.on_start(_Event("marl_sampling.dynamics.quadrotor"))  # nested: same group
        notice.on_end(None)
        notice.on_end(None)
    notice.close()
    text = out.getvalue()
    assert "compiled 2 numba kernels of estimation.lrt in" in text
    assert "compiled 2 numba kernels of wind.kernel in" in text
    assert text.count("cached in /cache") == 1
    assert notice.kernels == 4


def test_a_label_names_the_group():
    out = io.StringIO()
    notice = _numba_cache.CompileNotice("/cache", out)
    previous = _numba_cache.NOTICE_LISTENER
    _numba_cache.NOTICE_LISTENER = notice
    try:
        with _numba_cache.compile_label("target_detection_v0"):
            for module in ("marl_sampling.estimation.lrt", "marl_sampling.camera"):
                notice.on_start(_Event(module))
                notice.on_end(None)
    finally:
        _numba_cache.NOTICE_LISTENER = previous
    assert out.getvalue().count("compiling numba kernels of target_detection_v0") == 1
    assert "lrt" not in out.getvalue()
