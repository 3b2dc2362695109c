"""Checking and converting what users pass in: one place for every array, vector and number.

Every public function of the runtime that takes joint values, gains, bounds
or scalars converts them here, so the rules are the same everywhere:

* any array-like (list, tuple, NumPy array of any stride, order or integer
  dtype) becomes a C-contiguous float64 array;
* complex values, strings, ragged nesting, booleans where a number is
  meant, and NaN or infinity are refused with a `ValueError` that names the
  argument, the shape or range expected and what was found.

>>> states([0.1, 0.2, 0.3], 3, "q")           # one state
(array([0.1, 0.2, 0.3]), None)
>>> states([[0.1, 0.2, 0.3]], 3, "q")[1]      # a batch of one
1
"""
from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import InputError

__all__ = ["reals", "states", "vector", "number", "integer", "choice", "describe"]


def describe(value, limit: int = 60) -> str:
    """A short description of ``value`` for an error message."""
    text = repr(value)
    if isinstance(value, np.ndarray):
        text = f"an array of shape {value.shape} and dtype {value.dtype}"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def reals(value, name: str, expected: str) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of any shape (a scalar stays 0-d), refusing what is not
    real numbers: strings, complex, booleans, masked or ragged input (``expected`` says what was wanted).
    Finiteness and shape are the caller's to check."""
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name}: expected {expected}, got the string {describe(value)}")
    if isinstance(value, np.ma.MaskedArray):  # converting would use the values under the mask
        raise InputError(f"{name}: masked arrays are not accepted: fill them first (a.filled(...)), "
                         f"expected {expected}")
    if isinstance(value, np.ndarray):
        a = value
    else:
        try:
            a = np.asarray(value)
        except ValueError:  # NumPy >= 1.24 refuses ragged nesting
            raise InputError(f"{name}: expected {expected}, got a ragged sequence {describe(value)}") from None
    if a.dtype == object:
        raise InputError(f"{name}: expected {expected}, got {describe(value)} (not all numbers, or ragged)")
    if a.dtype.kind == "c":
        raise InputError(f"{name}: expected real numbers ({expected}), got complex values")
    if a.dtype.kind == "b":
        raise InputError(f"{name}: expected numbers ({expected}), got booleans")
    if a.dtype.kind not in "iuf":
        raise InputError(f"{name}: expected numbers ({expected}), got {describe(value)}")
    return np.asarray(a, dtype=np.float64, order="C")  # ascontiguousarray would make a scalar (1,)


def _check_finite(a: np.ndarray, name: str, batch: bool = False) -> None:
    with np.errstate(over="ignore", invalid="ignore"):  # large finite values may overflow the sum
        total = float(a.sum())
    if a.size and not math.isfinite(total):  # one reduction catches NaN and inf anywhere
        bad = np.argwhere(~np.isfinite(a))
        if len(bad):
            index = tuple(int(i) for i in bad[0])
            where = f"state {index[0]}, joint {index[1]}" if batch and len(index) == 2 else \
                f"index {index[0] if len(index) == 1 else index}"
            raise InputError(f"{name}: expected finite values, got {a[index]} at {where}")


def states(value, n: int, name: str):
    """Joint values of one state or a batch: returns ``(array, N)``.

    Parameters
    ----------
    value : array-like, shape (n,) or (N, n)
        ``(1, n)`` is a batch of one; a column ``(n, 1)`` (n > 1) is refused.
    n : int
        Number of joints.
    name : str
        The argument, for messages (e.g. ``"forward_dynamics: q"``).

    Returns
    -------
    array : ndarray, float64, C-contiguous, shape (n,) or (N, n)
    N : int or None
        None for one state.
    """
    expected = f"shape ({n},) or (N, {n})"
    a = reals(value, name, expected)
    if a.ndim == 1 and a.shape[0] == n:
        N = None
    elif a.ndim == 2 and a.shape[1] == n:
        N = a.shape[0]
    elif a.ndim == 2 and a.shape == (n, 1):
        raise InputError(f"{name}: expected {expected}, got a column of shape {a.shape}; pass a 1-D array "
                         f"(e.g. q.ravel()) for one state")
    elif a.ndim == 0:
        raise InputError(f"{name}: expected {expected}, got a scalar {describe(value)}")
    else:
        raise InputError(f"{name}: expected {expected}, got shape {a.shape}")
    _check_finite(a, name, batch=N is not None)
    return a, N


def vector(value, size: int, name: str, *, broadcast: bool = False, lo=None, hi=None, lo_open: bool = False,
           hi_open: bool = False, unit: str = "") -> np.ndarray:
    """A finite float64 vector of shape ``(size,)``, optionally in a range.

    With ``broadcast``, a single number (or a one-element list) stands for
    every entry.  ``lo``/``hi`` bound every entry (``lo_open``/``hi_open``
    make the bound strict).
    """
    what = f"{size} numbers" + (" (or one for all)" if broadcast else "")
    a = reals(value, name, what)
    if broadcast and a.size == 1:
        a = np.full(size, float(a.reshape(-1)[0]))
    if a.ndim != 1 or a.shape[0] != size:
        found = "a scalar" if a.ndim == 0 else (f"{a.shape[0]} values" if a.ndim == 1 else f"shape {a.shape}")
        raise InputError(f"{name}: expected {what}, got {found}")
    _check_finite(a, name)
    for k, x in enumerate(a):
        _check_range(float(x), f"{name}[{k}]" if size > 1 else name, lo, hi, lo_open, hi_open, unit)
    return a


def _check_range(x: float, name: str, lo, hi, lo_open: bool, hi_open: bool, unit: str) -> None:
    u = f" {unit}" if unit else ""
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise InputError(f"{name}: expected a value {'>' if lo_open else '>='} {lo:g}{u}, got {x:g}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise InputError(f"{name}: expected a value {'<' if hi_open else '<='} {hi:g}{u}, got {x:g}")


def number(value, name: str, *, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False,
           unit: str = "") -> float:
    """A finite real number (int or float, not bool, not a string), optionally in a range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        if isinstance(value, np.ma.MaskedArray):
            raise InputError(f"{name}: masked arrays are not accepted: fill them first (a.filled(...)), "
                             "expected a number")
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise InputError(f"{name}: expected a number, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer too large for a float
        raise InputError(f"{name}: expected a finite number, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(x):
        raise InputError(f"{name}: expected a finite number, got {x}")
    _check_range(x, name, lo, hi, lo_open, hi_open, unit)
    return x


def integer(value, name: str, *, lo=None, hi=None) -> int:
    """An integer (not bool; a float only if it is whole), optionally in a range."""
    if isinstance(value, bool):
        raise InputError(f"{name}: expected an integer, got {value!r}")
    if isinstance(value, numbers.Integral):
        k = int(value)
    elif isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
        k = int(value)
    else:
        raise InputError(f"{name}: expected an integer, got {describe(value)}")
    if (lo is not None and k < lo) or (hi is not None and k > hi):
        bounds = " and ".join(b for b in (f">= {lo}" if lo is not None else "",
                                          f"<= {hi}" if hi is not None else "") if b)
        raise InputError(f"{name}: expected an integer {bounds}, got {k if abs(k) < 10 ** 15 else f'{k:.3g}'}")
    return k


def choice(value, options, name: str) -> str:
    """One of ``options`` (strings)."""
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{name}: expected one of {', '.join(map(str, options))}, got {describe(value)}")
    return value
