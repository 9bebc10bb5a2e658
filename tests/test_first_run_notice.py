"""The first compilation of a fresh numba cache prints one notice line, and only then."""

import pathlib
import subprocess
import sys

from marl_sampling import _numba_cache

ROOT = pathlib.Path(__file__).resolve().parents[1]
CODE = (
    "import marl_sampling\n"
    "from numba import njit\n"
    "f = njit(lambda x: x + 1)\n"
    "g = njit(lambda x: x * 2)\n"
    "print(f(1) + g(2))\n"
)


def _run(cache_dir, **env):
    done = subprocess.run(
        [sys.executable, "-c", CODE],
        cwd=ROOT,
        env={"NUMBA_CACHE_DIR": str(cache_dir), "PATH": "/usr/bin:/bin", **env},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "6"
    return done.stderr


def test_a_fresh_cache_prints_the_notice_once(tmp_path):
    err = _run(tmp_path)
    assert err.count("compiling numba kernels, first run only") == 1, err


def test_a_warm_cache_or_quiet_prints_nothing(tmp_path):
    folder = tmp_path / _numba_cache.source_hash()
    folder.mkdir(parents=True)
    (folder / "kernel.nbi").write_bytes(b"")  # an index: something was compiled before
    assert "compiling" not in _run(tmp_path)
    assert "compiling" not in _run(tmp_path / "other", MARL_SAMPLING_QUIET="1")
