"""Point numba's on-disk cache at a folder keyed by the hash of this package's source.

numba keys a cached function on its own file only, so a kernel that calls a kernel from another
file (the wind dispatch, the quadrotor RK4, the fleet) would keep running a stale copy of the
callee after the callee's file changes. Keying the whole cache on the package's source makes any
edit of a file with kernels start a fresh cache. An explicit ``NUMBA_CACHE_DIR`` set by the
user is respected as the
parent folder. Imported by ``marl_sampling/__init__.py`` before any kernel is defined.

First use: when the cache folder holds no compiled kernel yet, the first compilation prints one
line to stderr ("compiling numba kernels, first run only, about a minute"), so that a first run
does not look hung; ``MARL_SAMPLING_QUIET=1`` silences it.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import sys

NOTICE = (
    "marl_sampling: compiling numba kernels, first run only, about a minute (cached in {folder})"
)


def source_hash() -> str:
    root = pathlib.Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" not in text:  # files without kernels cannot make a cached kernel stale
            continue
        digest.update(str(path.relative_to(root)).encode())
        digest.update(text)
    return digest.hexdigest()[:16]


def configure() -> str:
    import numba

    parent = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "marl_sampling-numba"
    )
    folder = os.path.join(parent, source_hash())
    numba.config.CACHE_DIR = folder
    return folder


def is_fresh(folder) -> bool:
    """True when ``folder`` holds no cached kernel index (nothing compiled for this source)."""
    path = pathlib.Path(folder)
    return not path.is_dir() or next(path.rglob("*.nbi"), None) is None


class _FirstCompileNotice:
    """A numba event listener that prints ``NOTICE`` once, at the first compilation."""

    def __init__(self, folder, stream=None):
        self.folder = folder
        self.stream = stream
        self.shown = False

    def on_start(self, event) -> None:
        if not self.shown:
            self.shown = True
            print(NOTICE.format(folder=self.folder), file=self.stream or sys.stderr, flush=True)

    def on_end(self, event) -> None:
        pass


def install_notice(folder, stream=None):
    """Print the first-compile notice for a fresh cache ``folder``; returns the listener, or
    None when the cache is warm or ``MARL_SAMPLING_QUIET`` is set."""
    if os.environ.get("MARL_SAMPLING_QUIET") or not is_fresh(folder):
        return None
    from numba.core import event

    notice = _FirstCompileNotice(folder, stream)
    listener = type(
        "FirstCompileListener",
        (event.Listener,),
        {"on_start": lambda self, e: notice.on_start(e), "on_end": lambda self, e: None},
    )()
    event.register("numba:compile", listener)
    notice.listener = listener
    return notice


CACHE_DIR = configure()
NOTICE_LISTENER = install_notice(CACHE_DIR)
