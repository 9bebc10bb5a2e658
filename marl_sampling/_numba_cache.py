"""Point numba's on-disk cache at a folder keyed by the hash of this package's source.

numba keys a cached function on its own file only, so a kernel that calls a kernel from another
file (the wind dispatch, the quadrotor RK4, the fleet) would keep running a stale copy of the
callee after the callee's file changes. Keying the whole cache on the package's source makes any
edit of a file with kernels start a fresh cache. An explicit ``NUMBA_CACHE_DIR`` set by the
user is respected as the
parent folder. Imported by ``marl_sampling/__init__.py`` before any kernel is defined.
"""

from __future__ import annotations

import hashlib
import os
import pathlib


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


CACHE_DIR = configure()
