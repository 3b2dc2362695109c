"""The root of every error rrr_sym raises: bad input (exit 2) or a failed run (exit 1).

Every exception class of the package derives from one of two branches:

- `InputError` (a `ValueError`): what was given is wrong, and nothing was run
  (a robot file, a task key, an argument, an output folder). The command
  line exits 2.
- `RunFailed` (a `RuntimeError`): the input was accepted and the work began,
  but it could not finish (a simulation diverged, an optimisation or a
  compile failed, a cluster lost its workers). The command line exits 1.

Both derive from `RrrSymError`, so ``except rrr_sym.errors.RrrSymError``
catches every refusal and every failed run of the package (every check of
an argument raises an `InputError`; a call with the wrong number of arrays
raises a TypeError, as Python's own functions do); anything else is a bug.
This module imports nothing, so that every layer (``derive`` included) can
use it.
"""
from __future__ import annotations

__all__ = ["RrrSymError", "InputError", "RunFailed", "exit_code"]


class RrrSymError(Exception):
    """The root of the package's errors; see the module docstring."""


class InputError(RrrSymError, ValueError):
    """Bad input: the message names what was wrong and what was expected (the command line exits 2)."""


class RunFailed(RrrSymError, RuntimeError):
    """A run that began and could not finish (the command line exits 1)."""


def exit_code(exc: BaseException) -> int | None:
    """The command line's exit code for an error of the package: 2 for bad input, 1 for a failed run.

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    int or None
        2 for an `InputError` (or any other `ValueError`: the library's own
        checks of an argument), 1 for a `RunFailed`, None for anything else.
    """
    if isinstance(exc, RunFailed):
        return 1
    if isinstance(exc, ValueError):
        return 2
    return None
