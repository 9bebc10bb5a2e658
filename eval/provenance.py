"""Provenance of every file the leaderboard writes: the git commit, the hardware, the versions.

One implementation for ``eval.run`` (result files), ``eval.leaderboard`` (the board's header),
``eval.reference`` and ``eval.soak``, so that they record the same strings:

* ``git_commit()``: the full ``HEAD`` hash of this checkout, with ``+dirty`` appended when its
  tracked files differ from ``HEAD`` (``"unknown"`` outside a git checkout);
* ``hardware()``: ``"<CPU model>, <n> cores"`` (the model from ``/proc/cpuinfo`` where there is
  one, else ``platform``'s processor or machine);
* ``versions()``: the packages an episode depends on.
"""

from __future__ import annotations

import os
import pathlib
import platform
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent


def git_commit(short: bool = False, default: str | None = "unknown") -> str | None:
    """``HEAD`` of this checkout (``short``: abbreviated), ``+dirty`` if tracked files differ."""
    head_cmd = ["git", "rev-parse", *(["--short"] if short else []), "HEAD"]
    try:
        head = subprocess.run(head_cmd, cwd=ROOT, capture_output=True, text=True, timeout=10)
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
    import gymnasium
    import numba
    import numpy as np
    import pettingzoo

    import marl_sampling

    return {
        "marl_sampling": marl_sampling.__version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "python": platform.python_version(),
    }
