"""Running IPOPT so that Ctrl-C (SIGINT) and SIGTERM stop it at the end of its current iteration.

CasADi runs IPOPT without returning to Python, so a Python signal handler
runs only when Python code does: in IPOPT's iteration callback, once per
iteration.  A handler that raised there would be caught by CasADi, which
prints "Unknown Exception caught in Ipopt" and carries on; so the handlers
of `solve` only set an event, the callback `StopWhenInterrupted` reads it
and asks IPOPT to stop (``User_Requested_Stop``), and `solve` then raises.
Every IPOPT solve of the package runs this way::

    interrupt = threading.Event()
    stop = StopWhenInterrupted(interrupt, nx, ng, np_)    # keep it alive as long as the solver
    solver = casadi.nlpsol("name", "ipopt", nlp, {..., "iteration_callback": stop})
    solution, stats = solve(solver, interrupt, "planning", x0=x0, lbg=lbg, ubg=ubg)

Inside `solve` (`rrr_sym._core.signals.polled`) the first Ctrl-C sets
``interrupt`` and a second one raises KeyboardInterrupt at once; SIGTERM
sets it as well, and is handled as it would have been (the previous
handler, or the default action: the process ends) once IPOPT has returned.  An interrupted solve raises
``KeyboardInterrupt("<what> interrupted after <k> IPOPT iterations")``.
Outside the main thread, where Python cannot set a handler, the signals are
left alone (the event can still be set by the caller).
"""
from __future__ import annotations

import threading

import casadi

from .signals import polled

__all__ = ["StopWhenInterrupted", "solve"]


class StopWhenInterrupted(casadi.Callback):
    """IPOPT's iteration callback: returns 1 (stop) once ``event`` is set.

    Parameters
    ----------
    event : threading.Event
        Set (by the handlers of `solve`) to stop IPOPT at the end of its iteration.
    nx, ng : int
        The sizes of the NLP's decision vector and constraints.
    np_ : int
        The size of its parameter vector (0 without one).
    """

    def __init__(self, event: threading.Event, nx: int, ng: int, np_: int = 0):
        casadi.Callback.__init__(self)
        self.event, self.nx, self.ng, self.np = event, nx, ng, np_
        self.construct("stop_when_interrupted", {})

    def get_n_in(self):
        return casadi.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return casadi.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = casadi.nlpsol_out(i)
        if name == "f":
            return casadi.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return casadi.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return casadi.Sparsity.dense(self.ng)
        if name == "lam_p":
            return casadi.Sparsity.dense(self.np)
        return casadi.Sparsity(0, 0)

    def eval(self, arg):
        return [1 if self.event.is_set() else 0]


def solve(solver, interrupt: threading.Event, what: str, iterations: int = 0, **arguments):
    """Run ``solver(**arguments)`` so that SIGINT and SIGTERM stop IPOPT at the end of its iteration.

    Parameters
    ----------
    solver : casadi.Function
        An IPOPT ``nlpsol`` whose ``iteration_callback`` is a `StopWhenInterrupted` of ``interrupt``.
    interrupt : threading.Event
        The callback's event: Ctrl-C and SIGTERM set it during the solve (`rrr_sym._core.signals.polled`).
    what : str
        The job, for the message of the KeyboardInterrupt (``"planning"``).
    iterations : int
        IPOPT iterations of earlier solves of the same job, counted in that message.
    **arguments
        The solver's arguments (``x0``, ``p``, ``lbx``, ``ubx``, ``lbg``, ``ubg``, ``lam_x0``, ...).

    Returns
    -------
    solution : dict
        The solver's outputs (``x``, ``f``, ``g``, ``lam_x``, ...).
    stats : dict
        ``solver.stats()`` (``return_status``, ``iter_count``, ...).

    Raises
    ------
    KeyboardInterrupt
        ``interrupt`` was set (Ctrl-C, SIGTERM handled by a handler that returned, or the caller):
        ``"<what> interrupted after <k> IPOPT iterations"``, ``k`` counting ``iterations`` too.
    """
    with polled(interrupt):
        solution = solver(**arguments)
    stats = solver.stats()
    if interrupt.is_set():
        raise KeyboardInterrupt(f"{what} interrupted after {iterations + int(stats.get('iter_count', 0))} IPOPT "
                                "iterations")
    return solution, stats
