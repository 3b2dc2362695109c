"""What Ctrl-C (SIGINT) and SIGTERM do while the package works: every signal handler of the package is set here.

* `signal_handled` sets one handler for a block and restores the previous
  one after it: the primitive the others are made of;
* `Stop` remembers that a run was asked to stop, and `Stop.check` raises
  that again; `recorded` makes SIGINT raise KeyboardInterrupt and SIGTERM
  ``SystemExit(143)`` inside a block (so that ``finally`` clauses clean up),
  recording each in a `Stop`; `sigterm_as_exit` does so for SIGTERM alone;
* `deferred` holds the signals until a block ends (a staged output moving
  into place: all of it or none), then delivers them;
* `polled` makes them only set an event, for work that cannot be
  interrupted but polls the event and stops itself (IPOPT's iteration
  callback, `rrr_sym._core.ipopt`);
* `quiet_while_importing` ends a command's process quietly on a signal
  that arrives while it is still importing;
* `ignore_interrupts` makes a worker process ignore Ctrl-C, which the
  process that runs the work handles.

A signal becomes the exit code 130 (Ctrl-C) or 143 (``128 + SIGTERM``).
Python runs signal handlers in the main thread only, and sets them there
only: outside it every one of these leaves the signals alone.  Standard
library only: the package imports this module before NumPy and CasADi.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

__all__ = ["signal_handled", "Stop", "recorded", "sigterm_as_exit", "deferred", "polled", "quiet_while_importing",
           "ignore_interrupts"]

#: The signals that stop a run: Ctrl-C and SIGTERM.
STOPPING = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signal_handled(signum, handler):
    """Inside the block, ``handler`` handles the signal ``signum``, and the previous handler is restored after it;
    yields the previous handler.  Outside the main thread (where Python cannot set one) nothing changes and it
    yields None."""
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    previous = signal.signal(signum, handler)
    try:
        yield previous
    finally:
        signal.signal(signum, previous)


class Stop:
    """How a run was asked to stop: Ctrl-C (``interrupted``) or SIGTERM (``terminated``).

    Its handler `handle` sets the event before it raises, so that the exit
    code says what happened whatever exception then unwinds the run, and so
    that `check` can raise it again: a library may catch the KeyboardInterrupt
    and drop it (CasADi's function calls and SWIG conversions do), or replace
    it while cleaning up (matplotlib's animation writer raises IndexError from
    its ``finish`` when the SystemExit of SIGTERM arrives before the first
    frame).
    """

    def __init__(self):
        self.interrupted = threading.Event()
        self.terminated = threading.Event()

    def handle(self, signum, frame) -> None:
        """The signal handler `recorded` sets: records the signal and raises its exception (KeyboardInterrupt for
        SIGINT, ``SystemExit(143)`` for SIGTERM)."""
        if signum == signal.SIGINT:
            self.interrupted.set()
            raise KeyboardInterrupt
        self.terminated.set()
        raise SystemExit(128 + signum)

    def check(self) -> None:
        """Raise (``SystemExit(143)``, else KeyboardInterrupt) if a signal arrived, perhaps dropped on the way."""
        if self.terminated.is_set():
            raise SystemExit(128 + signal.SIGTERM)
        if self.interrupted.is_set():
            raise KeyboardInterrupt


@contextlib.contextmanager
def recorded(stop: Stop | None = None, signums=STOPPING):
    """Inside the block, `Stop.handle` of ``stop`` handles ``signums``; yields ``stop``.

    Parameters
    ----------
    stop : Stop, optional
        Where the signals are recorded (default: a new `Stop`).
    signums : tuple of int
        The signals (default SIGINT and SIGTERM).
    """
    stop = Stop() if stop is None else stop
    with contextlib.ExitStack() as handlers:
        for signum in signums:
            handlers.enter_context(signal_handled(signum, stop.handle))
        yield stop


def sigterm_as_exit():
    """A block in which SIGTERM raises ``SystemExit(143)``, so that ``finally`` clauses clean up (`recorded`)."""
    return recorded(Stop(), (signal.SIGTERM,))


@contextlib.contextmanager
def deferred(signums=STOPPING, arrived=None):
    """Hold ``signums`` until the block ends, then deliver them, once each, to the handlers they would have reached.

    Parameters
    ----------
    signums : tuple of int
        The signals held (default SIGINT and SIGTERM).
    arrived : callable, optional
        Called as ``arrived(signum)`` when one arrives inside the block.
    """
    received = []

    def hold(signum, frame):
        received.append(signum)
        if arrived is not None:
            arrived(signum)

    try:
        with contextlib.ExitStack() as handlers:
            for signum in signums:
                handlers.enter_context(signal_handled(signum, hold))
            yield
    finally:
        for signum in dict.fromkeys(received):
            signal.raise_signal(signum)  # the previous handler runs here, or the default action (the process ends)


@contextlib.contextmanager
def polled(event: threading.Event):
    """Inside the block, Ctrl-C and SIGTERM set ``event`` and raise nothing, for work that polls it.

    The first Ctrl-C sets ``event``, a second one raises KeyboardInterrupt at
    once; SIGTERM sets it as well, and is delivered to the handler it would have
    reached (or the default action: the process ends) once the block ends
    (`deferred`).  IPOPT's iteration callback reads the event: a handler that
    raised there would be caught by CasADi, which prints "Unknown Exception
    caught in Ipopt" and carries on.

    Parameters
    ----------
    event : threading.Event
        The event the work reads.
    """
    def on_sigint(signum, frame):
        if event.is_set():
            raise KeyboardInterrupt
        event.set()

    with signal_handled(signal.SIGINT, on_sigint), deferred((signal.SIGTERM,), lambda signum: event.set()):
        yield


def _is_command() -> bool:
    argv = getattr(sys, "orig_argv", None) or []
    if "-m" in argv[:-1]:
        module = argv[argv.index("-m") + 1]
        return module == "rrr_sym" or module.startswith("rrr_sym.")
    return os.path.basename(sys.argv[0] if sys.argv else "").startswith("rrr-")


def _exit(code: int, word: str):
    def handler(signum, frame):
        try:
            sys.stderr.write(f"{word}\n")
            sys.stderr.flush()
        finally:
            os._exit(code)

    return handler


def quiet_while_importing() -> None:
    """In a command's process, Ctrl-C and SIGTERM exit at once, quietly, until the command installs its own
    handling.

    ``python -m rrr_sym.plan`` imports the package, NumPy, CasADi and SciPy
    before its ``main`` runs and takes over the signals
    (`rrr_sym.cli._process.run_command`); a signal in that second would print a
    KeyboardInterrupt traceback from inside an import.  When the process is one
    of the package's commands (``python -m rrr_sym.<module>`` or an ``rrr-*``
    console script), such a signal ends it with the command's own exit code and
    word (130 ``interrupted``, 143 ``terminated``): nothing has been written
    yet.  Imported as a library, the package leaves the signals alone.
    """
    if not _is_command() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return
    signal.signal(signal.SIGINT, _exit(130, "interrupted"))
    signal.signal(signal.SIGTERM, _exit(128 + signal.SIGTERM, "terminated"))


def ignore_interrupts() -> None:
    """Ignore Ctrl-C in this process from now on: a worker process (a study's local processes) leaves it to the
    process that runs the study, which finishes or cancels the chunks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
