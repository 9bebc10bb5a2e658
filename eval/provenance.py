"""Provenance of every file this repository writes, and how it writes them.

One implementation for ``eval.leaderboard.run`` (result files), ``eval.leaderboard.board`` (the
board's header), ``eval.leaderboard.reference``, ``eval.perf.soak`` (soak reports) and ``train/``
(policy manifests, training curves), so that they record the same strings:

* ``git_commit()``: the full ``HEAD`` hash of this checkout, with ``+dirty`` appended when its
  tracked files differ from ``HEAD`` (``"unknown"`` outside a git checkout);
* ``hardware()``: ``"<CPU model>, <n> cores"`` (the model from ``/proc/cpuinfo`` where there is
  one, else ``platform``'s processor or machine), the string the board's header shows;
* ``versions()``: the packages an episode depends on, and the numerics mode it ran in
  (``"numerics"``: ``portable``, ``native`` or ``partial: ...``, ``marl_sampling._numerics``);
* ``provenance()``: the three together, as the files store them;
* ``write_atomic(path, data)``: JSON through a temporary file in the same folder and a rename,
  never half-written, strict (``NaN`` or ``Infinity`` raise instead of being written) unless
  ``allow_nan``; the file's mode is the umask's, as ``open`` gives (like the CSV and Markdown
  files); ``remove_stale_temporaries`` deletes what a killed writer left.
"""

from __future__ import annotations

import json
import os
import pathlib
import platform
import subprocess
import tempfile

import gymnasium
import numba
import numpy as np
import pettingzoo

import marl_sampling
from marl_sampling import _numerics

ROOT = pathlib.Path(__file__).resolve().parent.parent


def git_commit(default: str = "unknown") -> str:
    """``HEAD`` of this checkout, ``+dirty`` if tracked files differ; ``default`` outside git."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10
        )
        dirty = subprocess.run(
            ["git", "diff", "--quiet", "HEAD", "--"], cwd=ROOT, capture_output=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError):
        return default
    if head.returncode != 0 or not head.stdout.strip():
        return default
    return head.stdout.strip() + ("+dirty" if dirty.returncode == 1 else "")


def cpu_model() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def hardware() -> str:
    """CPU model and core count."""
    return f"{cpu_model()}, {os.cpu_count()} cores"


def versions() -> dict:
    return {
        "marl_sampling": marl_sampling.__version__,
        "numerics": _numerics.mode(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "python": platform.python_version(),
    }


def provenance() -> dict:
    """``{"git_commit", "hardware", "versions"}``, the keys every file stores them under."""
    return {"git_commit": git_commit(), "hardware": hardware(), "versions": versions()}


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def dumps(data, default=None, allow_nan: bool = False) -> str:
    """JSON, strict unless ``allow_nan`` (``ValueError`` on NaN or infinity)."""
    return json.dumps(data, indent=1, default=default, allow_nan=allow_nan)


def write_atomic(path, data, default=None, allow_nan: bool = False) -> None:
    """``data`` as JSON at ``path`` through a temporary file and a rename (never half-written);
    ``default`` as in ``json.dump``; strict unless ``allow_nan``. The mode is the umask's, as
    ``open`` gives."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # before any file exists: a NaN leaves nothing behind
    text = dumps(data, default=default, allow_nan=allow_nan)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


def remove_stale_temporaries(path) -> list[str]:
    """Delete the temporary files ``write_atomic`` left beside ``path`` when a writer was killed
    (call it only while holding ``path``'s lock); returns their names."""
    path = pathlib.Path(path)
    removed = []
    for tmp in path.parent.glob(f"{path.name}*.tmp"):
        tmp.unlink(missing_ok=True)
        removed.append(tmp.name)
    return removed
