"""The process side of every command: signals, staged outputs, and how a run's end becomes an exit code.

Exit codes: 0 done; 1 the run failed; 2 bad input; 130 interrupted
(Ctrl-C); 143 terminated (SIGTERM).  A command writes its outputs with
`staged_outputs`, which moves nothing into place after a signal or an error.
"""
from __future__ import annotations

import contextlib
import pathlib
import signal
import sys
import warnings

from .._core import files
from .._core.signals import Stop, recorded
from ..errors import exit_code
from ..task import TaskError
from ._flags import in_flags


def _missing_folders(path: pathlib.Path) -> list[pathlib.Path]:
    """``path`` and its parents that do not exist yet, deepest first."""
    missing = []
    while not path.exists() and path.parent != path:
        missing.append(path)
        path = path.parent
    return missing


@contextlib.contextmanager
def staged_outputs(out, prefix: str, stop: Stop):
    """`rrr_sym._core.files.staged_files` for a command: yields the temporary folder inside ``out``.

    Nothing is moved into ``out`` after a signal (``stop.check()`` before the
    move, and the signals are recorded while writing, in place of
    ``staged_files``' own SIGTERM handler); on any failure the folders this
    run created for ``out`` are removed again if they are empty.
    """
    out = pathlib.Path(out)
    created = _missing_folders(out.absolute())
    try:
        with files.staged_files(out, prefix) as tmp:
            with recorded(stop):
                yield tmp
                stop.check()
    except BaseException:
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: a file someone else wrote there stays
        raise


def _caused_by(exc: BaseException | None, kind, code=None) -> bool:
    """Whether ``exc`` is, or arose while handling, an exception of ``kind`` (a SystemExit with ``code``)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, kind) and (code is None or getattr(exc, "code", None) == code):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def run_command(command, arguments=()) -> int:
    """Run ``command(stop)`` and turn how it ends into an exit code, with a one-line message and no traceback.

    0 done; 1 the run failed (a `rrr_sym.errors.RunFailed`: a simulation diverged, an optimisation, the
    planning, the identification or a study failed, no C compiler where one was required; or the outputs
    could not be written); 2 bad input (a `rrr_sym.errors.InputError` such as `rrr_sym.task.TaskError`,
    any other ValueError of the library's argument checks, argparse's errors); 130 Ctrl-C
    (``interrupted``); 143 SIGTERM (``terminated``) — these two whatever
    exception the signal turned into on its way out; argparse's SystemExit
    keeps its code. ``stop`` is a `rrr_sym._core.signals.Stop` in which SIGINT and SIGTERM are recorded
    (`rrr_sym._core.signals.recorded`): the command writes its outputs with
    `staged_outputs`, which refuses to move them into place after a signal.
    Warnings are printed as one line ``warning: <message>``. ``arguments`` names the library's arguments
    whose names the command's messages (errors and warnings) spell as the flags that set them
    (`rrr_sym.cli._flags.in_flags`).
    """
    stop = Stop()
    sigterm = 128 + signal.SIGTERM
    previous_format = warnings.formatwarning
    warnings.formatwarning = lambda message, *rest, **kwargs: f"warning: {in_flags(str(message), arguments)}\n"
    try:
        with recorded(stop):  # before the command's imports: they take a second, and Ctrl-C may come then
            command(stop)
            stop.check()
    except BaseException as exc:
        if stop.terminated.is_set() or _caused_by(exc, SystemExit, sigterm):
            print("terminated", file=sys.stderr)
            return sigterm
        if stop.interrupted.is_set() or _caused_by(exc, KeyboardInterrupt):
            print("interrupted", file=sys.stderr)
            return 130
        if isinstance(exc, SystemExit):  # argparse: --help (0) or a usage error (2), already printed
            return 0 if exc.code is None else exc.code
        code = exit_code(exc)  # by the error's branch: RunFailed 1, InputError (or another ValueError) 2
        if code is not None:
            # a TaskError already names the flag or the task file's key
            text = str(exc) if isinstance(exc, TaskError) else in_flags(str(exc), arguments)
            print(f"error: {text}", file=sys.stderr)
            return code
        if isinstance(exc, OSError):  # the output folder became unwritable during the run (it was checked before)
            print(f"error: cannot write the outputs: {exc}", file=sys.stderr)
            return 1
        raise  # a bug: its traceback is what a report needs
    finally:
        warnings.formatwarning = previous_format
    return 0
