"""Argument checks of the closed loop: the models, the trajectory, the law's options, memory, M and divergence.

Each check raises at the door with a message that names the argument; the
divergence check raises `SimulationDiverged` (or `SingularMassMatrix` where
a non-finite state comes from a singular mass matrix).
"""
from __future__ import annotations

import numpy as np

from .._core.validate import describe, number
from ..control import Adaptation, SlidingMode
from ..errors import InputError, RunFailed
from ..model import Model, SingularMassMatrix
from .graph import controller_periods, estimate_memory, memory_limit

__all__ = ["SimulationDiverged", "DIVERGENCE_BOUND", "check_divergence", "regular", "check_mass_matrix",
           "law_options", "check_models", "check_memory"]

#: A joint position beyond this (rad or m), or velocity beyond this (rad/s or m/s), means divergence.
DIVERGENCE_BOUND = 1.0e3


class SimulationDiverged(RunFailed):
    """The state became non-finite or left `DIVERGENCE_BOUND`; ``time``, ``step`` and ``joint`` say where.

    Attributes
    ----------
    time : float
        The sample's time (s).
    step : int
        The controller step k of that sample.
    joint : int
        The first joint out of bounds (0-based; messages count from 1).
    what : str
        What was wrong ("not finite", or the value against the bound).
    scenario : int or None
        The index of the run of `ClosedLoop.run_many` that diverged (None for one run).
    """

    def __init__(self, time: float, step: int, joint: int, what: str, scenario=None):
        self.time, self.step, self.joint, self.what, self.scenario = time, step, joint, what, scenario
        where = "" if scenario is None else f"scenario {scenario}: "
        super().__init__(
            f"{where}the simulation diverged at t = {time:.4g} s (controller step {step}, joint {joint + 1}: "
            f"{what}); try a smaller step (dt), a higher controller rate (control_rate) or lower gains"
        )

    def __reduce__(self):  # keep the attributes through pickling (process pools)
        return type(self), (self.time, self.step, self.joint, self.what, self.scenario)


def check_divergence(t, q, qd, first_step: int = 0, plant=None, p_plant=None, last_q=None):
    """Raise `SimulationDiverged` at the first bad sample; rows of q, qd are steps from ``first_step``.

    A state that is not finite may come from a mass matrix that is singular
    rather than from a step too large: with ``plant`` (and its ``p_plant``),
    M is checked at ``last_q``, the last finite state seen, and
    `SingularMassMatrix` is raised if it is singular there.
    """
    bad = ~np.isfinite(q) | ~np.isfinite(qd) | (np.abs(q) > DIVERGENCE_BOUND) | (np.abs(qd) > DIVERGENCE_BOUND)
    if bad.any():
        step, joint = np.argwhere(bad)[0]
        value = q[step, joint] if not np.isfinite(q[step, joint]) or abs(q[step, joint]) > DIVERGENCE_BOUND \
            else qd[step, joint]
        what = "not finite" if not np.isfinite(value) else f"|state| = {abs(value):.3g} > {DIVERGENCE_BOUND:g}"
        if not np.isfinite(value) and plant is not None and last_q is not None:
            check_mass_matrix(plant, last_q, p_plant, "plant",
                               f"the simulation became non-finite at t = {float(t[step]):.4g} s; at the last "
                               "finite state kept")
        raise SimulationDiverged(float(t[step]), int(step) + first_step, int(joint), what)


def regular(M: np.ndarray):
    """M finite and positive definite, its smallest eigenvalue above 1e-9 of its largest; for a stack of
    matrices (shape (N, n, n)), an array of N of those."""
    M = np.asarray(M, dtype=float)
    finite = np.isfinite(M).all(axis=(-2, -1))
    safe = np.where(finite[..., None, None], M, 0.0)
    eig = np.linalg.eigvalsh((safe + np.swapaxes(safe, -1, -2)) / 2)
    ok = finite & (eig.min(axis=-1) > 1e-9 * np.maximum(1.0, np.abs(eig).max(axis=-1)))
    return bool(ok) if M.ndim == 2 else ok


def check_mass_matrix(model, q, p, what: str, where: str = "at the initial state") -> None:
    """Raise `SingularMassMatrix` if ``what``'s M(q) (parameters ``p``) is singular or not positive definite."""
    q = np.asarray(q, dtype=float)
    if not np.isfinite(q).all():
        return
    M = np.array(model.casadi("mass_matrix")(q, p))
    if regular(M):
        return
    M = (M + M.T) / 2
    eig = np.linalg.eigvalsh(M) if np.isfinite(M).all() else np.array([np.nan])
    scale = float(np.abs(eig).max()) if np.isfinite(eig).all() else 1.0
    zero = [j + 1 for j in range(model.n) if not abs(M[j, j]) > 1e-12 * max(1.0, scale)]
    detail = f"joint{'s' if len(zero) > 1 else ''} {', '.join(map(str, zero))} with a zero diagonal entry" if zero \
        else f"smallest eigenvalue {eig.min():.3g}"
    raise SingularMassMatrix(
        f"{what}: the mass matrix M of {model.name!r} is singular or not positive definite {where}, "
        f"q = {np.round(q, 6).tolist()} ({detail}), so M qdd = tau - h has no unique solution and the "
        "loop cannot be simulated; check the masses and inertias (with_params, the robot file)")


def law_options(controller, adaptation, sliding_mode) -> tuple:
    """``(adaptation, sliding_mode)`` for ``controller``: the default for its own, refused for another's."""
    for name, value, cls, own in (("adaptation", adaptation, Adaptation, "adaptive"),
                                  ("sliding_mode", sliding_mode, SlidingMode, "smc")):
        if value is None:
            continue
        if not isinstance(value, cls):
            raise InputError(f"{name}: expected a rrr_sym.control.{cls.__name__}, got {describe(value)}")
        if controller != own:
            raise InputError(f"{name}: options of the {own} controller, but the controller is "
                             f"{controller if isinstance(controller, str) else 'a callable'}")
    return ((adaptation or Adaptation()) if controller == "adaptive" else None,
            (sliding_mode or SlidingMode()) if controller == "smc" else None)


def check_models(plant, controller_model) -> None:
    """The plant and the controller's model: `Model`s of one robot."""
    for name, value in (("plant", plant), ("controller_model", controller_model)):
        if not isinstance(value, Model):
            raise InputError(f"{name}: expected a rrr_sym.Model (rrr_sym.load), got {describe(value)}")
    if plant.n != controller_model.n or plant.name != controller_model.name:
        raise InputError(f"controller_model: expected a model of the plant's robot {plant.name!r} "
                         f"({plant.n} joints), got {controller_model.name!r} ({controller_model.n} joints)")


def check_memory(n, duration, control_rate, record_every, noise, max_memory, adapted=0) -> None:
    """Refuse a run whose `estimate_memory` exceeds ``max_memory`` (bytes; None: `memory_limit`)."""
    limit = memory_limit() if max_memory is None else number(max_memory, "max_memory", lo=0, lo_open=True,
                                                              unit="bytes")
    need = estimate_memory(n, duration, control_rate, record_every, noise=noise, adapted=adapted)
    if need <= limit:
        return
    _, _, K = controller_periods(duration, control_rate, None)
    ways = []
    if estimate_memory(n, duration, control_rate, K + 1, noise=noise, adapted=adapted) <= limit:
        lo, hi = record_every, K + 1  # the smallest record_every that fits: need falls as it grows
        while hi - lo > 1:
            mid = (lo + hi) // 2
            fits = estimate_memory(n, duration, control_rate, mid, noise=noise, adapted=adapted) <= limit
            lo, hi = (lo, mid) if fits else (mid, hi)
        ways.append(f"keep fewer samples with record_every >= {hi}")
    ways += ["use a shorter duration or a lower control_rate", "raise max_memory"]
    raise InputError(f"duration: the run of {K + 1:.4g} controller samples would hold about {_size(need)} "
                     f"(estimate_memory), more than max_memory = {_size(limit)}; " + ", or ".join(ways))


def _size(count: float) -> str:
    """Bytes for a message: ``1.5 GiB``, ``12 MiB``, ``800 bytes``."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{count:.0f} bytes"
