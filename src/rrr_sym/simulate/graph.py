"""Graph tools of the closed loop: the RK4 step, repeated functions, a run's periods and gain segments, its memory.

The graph is built once per period and once per RK4 step, and repeated by
`repeat` (nested loops of at most `REPEAT_BASE` calls), so its size and the
time to build and compile it grow with the logarithm of the number of
periods and of sub-steps, not with the number.  ``record_every = R`` keeps
every R-th sample, so a long run holds ``ceil((K + 1) / R)`` rows, and a
loop built with ``noise=False`` holds nothing per period (see
`estimate_memory`).
"""
from __future__ import annotations

import os

import casadi
import numpy as np

from .._core.validate import integer, number
from ..control import GainSchedule
from .metrics import SUMS
from .state import OUTPUTS
from ..errors import InputError

__all__ = ["rk4_step", "repeat", "controller_periods", "gain_segments", "kept_rows", "kept_steps", "estimate_memory", "memory_limit",
           "REPEAT_BASE", "MAX_PERIODS", "RESULT_ARRAYS"]

#: Nested loops of the compiled closed loop call at most this many copies of the level below.
REPEAT_BASE = 10

#: Controller periods of one run at most (CasADi and the C index them with 32-bit-safe counts).
MAX_PERIODS = 2**31 - 1

#: Rows of the Python loop's arrays and the result's (see `estimate_memory`).
RESULT_ARRAYS = ("q", "qd", "qdd", "tau", "tau_demand", "tau_feedforward", "q_des", "qd_des", "qdd_des")


def rk4_step(fd, q, qd, tau, h):
    """One classical Runge-Kutta step of ``q'' = fd(q, q', tau)`` with ``tau`` held; NumPy or CasADi types.

    Parameters
    ----------
    fd : callable
        ``fd(q, qd, tau) -> qdd``.
    q, qd, tau : array-like or casadi
        The state and the torque held over the step.
    h : float
        The step (s).
    """
    a1 = fd(q, qd, tau)
    v2 = qd + 0.5 * h * a1
    a2 = fd(q + 0.5 * h * qd, v2, tau)
    v3 = qd + 0.5 * h * a2
    a3 = fd(q + 0.5 * h * v2, v3, tau)
    v4 = qd + h * a3
    a4 = fd(q + h * v3, v4, tau)
    return q + h / 6.0 * (qd + 2 * v2 + 2 * v3 + v4), qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)


def controller_periods(duration, control_rate, dt):
    """``(Ts, substeps, K)`` of a run, the arguments checked: the controller period (s), the RK4 steps per
    period and the number K of periods (the samples are k = 0..K).

    Parameters
    ----------
    duration : float
        Simulated time (s).
    control_rate : float
        Controller sample rate (Hz).
    dt : float or None
        Integration step (s), dividing 1 / control_rate (None: one step per period).

    Raises
    ------
    ValueError
        A bad argument, named.
    """
    duration = number(duration, "duration", lo=0, lo_open=True, unit="s")
    control_rate = number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    Ts = 1.0 / control_rate
    dt = Ts if dt is None else number(dt, "dt", lo=0, lo_open=True, unit="s")
    substeps = Ts / dt
    if dt > Ts * (1 + 1e-9) or abs(substeps - round(substeps)) > 1e-6 * substeps:
        raise InputError(
            f"dt = {dt:g} s must divide the controller period 1/control_rate = {Ts:g} s into whole steps"
        )
    K = round(duration / Ts)
    if K < 1:
        raise InputError(f"duration: {duration:g} s is shorter than one controller period ({Ts:g} s)")
    if K >= MAX_PERIODS:
        raise InputError(f"duration: {duration:g} s at control_rate = {control_rate:g} Hz is {K:.3g} controller "
                         f"periods, more than the {MAX_PERIODS:.3g} a run can index; shorten it or lower control_rate")
    return Ts, int(round(substeps)), int(K)


def kept_rows(K: int, record_every: int) -> int:
    """How many of the samples k = 0..K ``record_every`` keeps (k = 0, R, 2R, ... below K, and K).

    Parameters
    ----------
    K : int
        The last sample.
    record_every : int
        R.
    """
    return -(-K // record_every) + 1


def kept_steps(K: int, record_every: int) -> np.ndarray:
    """The controller steps k of the kept samples, in order (see `kept_rows`).

    Parameters
    ----------
    K : int
        The last sample.
    record_every : int
        R.
    """
    return np.append(np.arange(0, K, record_every), K)


def estimate_memory(n, duration, control_rate, record_every=1, *, noise=True, adapted=0) -> int:
    """Bytes a closed-loop run will hold: the result's arrays and the loop's input and output buffers.

    An estimate to refuse runs that cannot fit before they start (it does
    not depend on ``dt``: the sub-steps are not stored).

    Parameters
    ----------
    n : int
        Number of joints.
    duration, control_rate : float
        As for `simulate` (s, Hz).
    record_every : int
        Keep every this many samples.
    noise : bool
        Whether the loop takes measurement noise (`simulate` builds it so
        only when ``noise_std`` is not zero), which it holds for every period.
    adapted : int
        The number m of parameters the ``adaptive`` controller adapts (0 for
        the others): its loop keeps ``pi_hat``, m more values per row.

    Returns
    -------
    int
        With K = duration * control_rate periods and M = ceil((K + 1) / R)
        kept rows: per row, the result (t, 9 arrays of n columns, the error
        the metrics form; the loop writes 7 of the arrays in place; and
        ``pi_hat``'s m) and the loop's work vector (3 x (7n + m) + n); per period, with noise, the noise
        input (2n) and its copies in the work vector (4.5 x 2n: CasADi copies
        the input of each nested loop); once, four copies of the loop's state
        (`LoopState`, with the metrics' sums).  The coefficients are measured with
        ``ClosedLoop.function.sz_w()`` and rounded up.
    """
    n = integer(n, "n", lo=1)
    _, _, K = controller_periods(duration, control_rate, None)
    M = kept_rows(K, integer(record_every, "record_every", lo=1))
    adapted = integer(adapted, "adapted", lo=0)
    per_row = 1 + (len(RESULT_ARRAYS) + 1) * n + (3 * len(OUTPUTS) + 1) * n + 4 * adapted
    per_period = 2 * n + 9 * n if noise else 0
    state = 5 * n + 2 + len(SUMS) * n + adapted
    return 8 * (M * per_row + (K + 1) * per_period + 4 * state)


def repeat(step: casadi.Function, count: int, name: str, base: int = REPEAT_BASE) -> casadi.Function:
    """``step`` applied ``count`` times in a row, as nested loops of at most ``base`` calls.

    ``step`` is ``(a, c[, u]) -> (a_next, y_1, ..., y_m)``: ``a`` is carried
    from one call to the next, ``c`` is the same in every call (passed as
    it is, not copied per call, unlike the stacked inputs of CasADi's
    ``mapaccum``), ``u`` (optional) and the ``y_i`` are stacked: the result
    is ``(a_0, c[, U]) -> (a_count, Y_1, ..., Y_m)`` with ``U`` and ``Y_i``
    ``count`` times as wide as ``u`` and ``y_i``.  Its graph has
    O(base log count) calls: building and compiling it hardly depends on count.

    Parameters
    ----------
    step : casadi.Function
        ``(a, c[, u]) -> (a_next, y_1, ..., y_m)``.
    count : int
        How many calls.
    name : str
        The name of the functions built (with their count appended).
    base : int
        The most calls of one level.
    """
    stacked = step.n_in() == 3
    width = step.size2_in(2) if stacked else 0
    n_y = step.n_out() - 1
    built = {}

    def build(m):
        if m in built:
            return built[m]
        a = casadi.MX.sym("a", step.sparsity_in(0))
        c = casadi.MX.sym("c", step.sparsity_in(1))
        inputs = [a, c]
        if stacked:
            U = casadi.MX.sym("u", step.size1_in(2), m * width)
            inputs.append(U)
        if m <= base:
            parts = [(step, 1)] * m
        else:
            # 2 to 2 base - 1 calls of the largest power of base that fits twice, and the rest: with one
            # call of nearly everything (m = 10001) the level would hold its outputs twice for nothing
            chunk = base
            while 2 * chunk * base <= m:
                chunk *= base
            q, r = divmod(m, chunk)
            parts = [(build(chunk), chunk)] * q + ([(build(r), r)] if r else [])
        if stacked:  # one split, not a slice per call: a slice of a wide MX costs time and memory of its width
            edges = np.cumsum([0] + [size * width for _, size in parts]).tolist()
            columns = casadi.horzsplit(U, edges)
        ys, x = [[] for _ in range(n_y)], a
        for j, (f, size) in enumerate(parts):
            out = f(x, c, columns[j]) if stacked else f(x, c)
            out = out if isinstance(out, (list, tuple)) else [out]
            x = out[0]
            for i in range(n_y):
                ys[i].append(out[1 + i])
        f = casadi.Function(f"{name}_{m}", inputs, [x] + [casadi.horzcat(*y) for y in ys])
        built[m] = f
        return f

    return build(count)


def memory_limit() -> int:
    """The default ``max_memory`` (bytes): 2 GiB or half the machine's memory, whichever is smaller."""
    limit = 2 << 30
    try:
        limit = min(limit, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):
        pass
    return limit


def available_memory():
    """The memory (bytes) this machine can give without swapping now, or None where it cannot be read.

    Linux's ``MemAvailable`` (``/proc/meminfo``: free memory plus the caches it can drop); elsewhere the free
    physical pages (``os.sysconf``), which leave the caches out and so say less.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def gain_segments(gains) -> list:
    """The segments of a `rrr_sym.control.GainSchedule` as `rrr_sym.control.Gains` (a `Gains` is its own one segment).

    Parameters
    ----------
    gains : Gains or GainSchedule

    Returns
    -------
    list of Gains
    """
    return [gains.at(j) for j in range(gains.segments)] if isinstance(gains, GainSchedule) else [gains]
