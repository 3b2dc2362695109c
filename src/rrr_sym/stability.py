"""Deprecated home of the sampled-loop stability check, which is `rrr_sym.control.stability` now.

``rrr_sym.stability.check_gains`` and every other name of the check still work, with a `DeprecationWarning` that
names the new path: ``rrr_sym.control.check_gains`` (`rrr_sym.control` re-exports the check's public names).
"""
from __future__ import annotations

import warnings

from .control import stability as _stability

__all__ = list(_stability.__all__)


def __getattr__(name: str):
    """A name of `rrr_sym.control.stability`, with a `DeprecationWarning` that names where to import it from.

    Parameters
    ----------
    name : str
        The attribute asked for.
    """
    if name.startswith("__") or not hasattr(_stability, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    where = "rrr_sym.control" if name in _stability.__all__ else "rrr_sym.control.stability"
    warnings.warn(f"rrr_sym.stability is deprecated: use {where}.{name}", DeprecationWarning, stacklevel=2)
    return getattr(_stability, name)
