"""Which of the distribution's extras provides a missing optional dependency.

The core (``pyproject.toml``'s ``dependencies``) is all that ``import marl_sampling`` needs;
rendering, video, training, the leaderboard tools and the framework adapters import their
libraries when they are used. A ``ModuleNotFoundError`` from one of those imports is re-raised
by ``needs_extra`` with the extra to install, read from the installed distribution's metadata
(its ``Requires-Dist`` lines with ``extra == "..."`` markers), so that the message stays true
when an extra changes.
"""

from __future__ import annotations

import contextlib
import functools
import re

DISTRIBUTION = "marl_sampling"
OWN_PACKAGES = ("marl_sampling", "baselines", "train", "eval")  # never optional dependencies
#: extras that hold every other one, or only the developer tools: named last, never first
UMBRELLAS = ("all", "dev")
_MARKER = re.compile(r"""extra\s*==\s*["']([^"']+)["']""")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def _normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


@functools.cache
def extras_by_module() -> dict[str, tuple[str, ...]]:
    """``{import name: extras whose requirements name that distribution}`` from the installed
    metadata (a distribution's import name taken as its normalised name: ``stable-baselines3``
    is ``stable_baselines3``), the smallest extra first and ``UMBRELLAS`` last; empty when the
    distribution is not installed."""
    from importlib import metadata

    try:
        requires = metadata.requires(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        return {}
    out: dict[str, list[str]] = {}
    size: dict[str, int] = {}
    for line in requires:
        extra, name = _MARKER.search(line), _NAME.match(line)
        if extra and name and _normalised(name.group()) != DISTRIBUTION:
            out.setdefault(_normalised(name.group()), []).append(extra.group(1))
            size[extra.group(1)] = size.get(extra.group(1), 0) + 1
    return {
        module: tuple(sorted(set(extras), key=lambda e: (e in UMBRELLAS, size[e], e)))
        for module, extras in out.items()
    }


def install_hint(module: str | None, extra: str | None = None) -> str:
    """``"install the 'render' extra: pip install 'marl_sampling[render]'"`` (with the other
    extras that hold it) for the top-level module of ``module``, or a general line; ``extra``,
    the caller's, is named first (it may bring the module in only as a dependency of its own,
    as ``marl`` brings torch)."""
    top = (module or "").split(".")[0]
    extras = extras_by_module().get(_normalised(top), ())
    if extra is not None:
        extras = (extra, *(e for e in extras if e != extra))
    if not extras:
        return (
            f"install it, or the extra of {DISTRIBUTION} that needs it "
            f"(pip install '{DISTRIBUTION}[all]' installs every one)"
        )
    also = f" (also in {', '.join(extras[1:])})" if len(extras) > 1 else ""
    return f"install the {extras[0]!r} extra: pip install '{DISTRIBUTION}[{extras[0]}]'{also}"


@contextlib.contextmanager
def needs_extra(what: str, extra: str | None = None):
    """Re-raise a ``ModuleNotFoundError`` inside the block as one that says that ``what``
    needs the missing module and which extra provides it (``extra`` first, where it does)."""
    try:
        yield
    except ModuleNotFoundError as err:
        if err.name is None or err.name.split(".")[0] in OWN_PACKAGES:
            raise  # a module of this package itself: not an optional dependency
        raise ModuleNotFoundError(
            f"{what} needs {err.name!r}, which is not installed; {install_hint(err.name, extra)}",
            name=err.name,
        ) from err
