"""The committed CasADi functions of generated/, loaded and called with NumPy arrays."""
from __future__ import annotations

import numpy as np

from .robots import GENERATED


def load_casadi(name, function):
    import casadi

    return casadi.Function.load(str(GENERATED / name / "casadi" / f"{function}.casadi"))


def evaluate(f, *args):
    """Call a CasADi function with NumPy arrays; returns a NumPy array (squeezed vectors)."""
    out = np.array(f(*args))
    if out.ndim == 2 and 1 in out.shape and f.size2_out(0) == 1:
        return out.ravel()
    return out
