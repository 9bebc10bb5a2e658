"""Old import paths of names that moved out of the library, kept for one version."""

from __future__ import annotations

import importlib
import warnings


def forwarder(old: str, new: str, names=None):
    """A module ``__getattr__`` for module ``old``: a name of module ``new`` (of ``names`` only,
    where given) is returned with a ``DeprecationWarning`` saying where it lives now; anything
    else is an ``AttributeError``. ``new`` is imported on first use only (it may sit in a layer
    above the library, which the library otherwise never imports)."""

    def __getattr__(name):
        if name.startswith("__") or (names is not None and name not in names):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        target = importlib.import_module(new)
        if not hasattr(target, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(
            f"{old}.{name} moved to {new}.{name}; the old path goes in the next version",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(target, name)

    return __getattr__
