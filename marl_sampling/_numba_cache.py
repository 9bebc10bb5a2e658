"""Point numba's on-disk cache at a folder keyed by the hash of this package's source.

numba keys a cached function on its own file only, so a kernel that calls a kernel from another
file (the wind dispatch, the quadrotor RK4, the fleet) would keep running a stale copy of the
callee after the callee's file changes. Keying the whole cache on the package's source makes any
edit of a file with kernels start a fresh cache. An explicit ``NUMBA_CACHE_DIR`` set by the
user is respected as the
parent folder. Imported by ``marl_sampling/__init__.py`` before any kernel is defined.

Compile feedback: a numba event listener (``CompileNotice``) reports every compilation that
actually runs (numba raises its ``numba:compile`` event on a cache miss only, never when a
kernel loads from the cache), so a first use is never silent, whether the cache is empty or
holds other kernels already. Kernels compile in *groups*: the outermost kernel's module (the
kernels it calls compile inside it), or a label that ``compile_label`` sets (``marl-sampling
warmup`` labels each env). One line per group goes to stderr: on a terminal a live line with
the kernel count and the time elapsed (tqdm), finished in place when the group is done
("compiled 12 numba kernels of estimation.lrt in 14.2 s"); elsewhere (logs, pipes) the line
that a group starts. ``MARL_SAMPLING_QUIET=1`` silences it.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import pathlib
import sys
import threading
import time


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


class CompileNotice:
    """Reports numba compilations by group on ``stream`` (stderr by default); see the module
    docstring. ``on_start`` / ``on_end`` take numba's ``numba:compile`` events (they nest: a
    kernel compiles the kernels it calls inside its own compilation). ``kernels`` and
    ``seconds`` count every compilation this process has reported."""

    IDLE_S = 1.0  # a group ends after this long without a compilation (on a terminal)
    REFRESH_S = 0.25

    def __init__(self, folder, stream=None):
        self.folder = folder
        self.stream = stream
        self.label = None  # set by compile_label
        self.kernels = 0
        self.seconds = 0.0
        self._lock = threading.RLock()
        self._reset_state()

    def _reset_state(self):
        self._pid = os.getpid()
        self._depth = 0
        self._group = None
        self._group_kernels = 0
        self._group_start = self._started = self._last_end = 0.0
        self._bar = None
        self._thread = None
        self._told_folder = False

    @property
    def _out(self):
        return self.stream or sys.stderr

    def _interactive(self) -> bool:
        isatty = getattr(self._out, "isatty", None)
        return bool(isatty and isatty())

    @staticmethod
    def group_of(event) -> str:
        """The module of the kernel that ``event`` compiles, without the package prefix."""
        dispatcher = (getattr(event, "data", None) or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or "?"
        return module.removeprefix("marl_sampling.")

    def _where(self) -> str:
        if self._told_folder:
            return ""
        self._told_folder = True
        return f" (cached in {self.folder}; later runs load them)"

    def on_start(self, event) -> None:
        with self._lock:
            if self._pid != os.getpid():  # a forked worker: its own lines, no parent's bar
                self._reset_state()
            now = time.perf_counter()
            self.kernels += 1
            if self._depth == 0:
                group = self.label or self.group_of(event)
                if group != self._group:
                    self._close()
                    self._open(group, now)
                self._started = now
            self._depth += 1
            self._group_kernels += 1
            if self._bar is not None:
                self._bar.set_description_str(self._progress(), refresh=False)

    def on_end(self, event) -> None:
        with self._lock:
            if self._pid != os.getpid() or self._depth == 0:
                return
            self._depth -= 1
            if self._depth == 0:
                self._last_end = time.perf_counter()
                self.seconds += self._last_end - self._started

    def _open(self, group, now) -> None:
        self._group, self._group_kernels, self._group_start = group, 0, now
        text = f"marl_sampling: compiling numba kernels of {group}"
        if not self._interactive():
            print(f"{text}{self._where()}", file=self._out, flush=True)
            return
        from tqdm import tqdm

        self._bar = tqdm(total=None, desc=text, file=self._out, bar_format="{desc} [{elapsed}]")
        if self._thread is None or not self._thread.is_alive():
            self._thread = threading.Thread(target=self._refresh, daemon=True, name="compiling")
            self._thread.start()

    def _progress(self) -> str:
        n = self._group_kernels
        return f"marl_sampling: compiling numba kernels of {self._group}: {n} so far"

    def close(self) -> None:
        """Finish the live line of the group that is open, if any (at exit too)."""
        with self._lock:
            if self._pid == os.getpid():
                self._close()

    def _close(self) -> None:
        if self._bar is None:
            return
        took = self._last_end - self._group_start
        self._bar.bar_format = "{desc}"
        self._bar.set_description_str(
            f"marl_sampling: compiled {self._group_kernels} numba kernel"
            f"{'s' if self._group_kernels != 1 else ''} of {self._group} in "
            f"{took:.1f} s{self._where()}",
            refresh=False,
        )
        self._bar.close()
        self._bar = None
        self._group = None

    def _refresh(self) -> None:
        while True:
            time.sleep(self.REFRESH_S)
            with self._lock:
                if self._bar is None:
                    return
                if self._depth == 0 and time.perf_counter() - self._last_end > self.IDLE_S:
                    self._close()
                    return
                self._bar.refresh()


@contextlib.contextmanager
def compile_label(label: str):
    """Report the compilations inside the block as one group named ``label``."""
    notice = NOTICE_LISTENER
    if notice is None:
        yield
        return
    with notice._lock:
        notice._close()
        previous, notice.label = notice.label, label
    try:
        yield
    finally:
        with notice._lock:
            notice.label = previous
            notice._close()


def install_notice(folder, stream=None):
    """Register a ``CompileNotice`` for ``folder`` with numba's event system; returns it, or
    None when ``MARL_SAMPLING_QUIET`` is set."""
    if os.environ.get("MARL_SAMPLING_QUIET"):
        return None
    from numba.core import event

    notice = CompileNotice(folder, stream)
    listener = type(
        "CompileListener",
        (event.Listener,),
        {
            "on_start": lambda self, e: notice.on_start(e),
            "on_end": lambda self, e: notice.on_end(e),
        },
    )()
    event.register("numba:compile", listener)
    notice.listener = listener
    atexit.register(notice.close)
    return notice


CACHE_DIR = configure()
NOTICE_LISTENER = install_notice(CACHE_DIR)
