"""The compiled scenario loops of a `rrr_sym.tune.GainProblem` as one CasADi function of the gains.

`ScenarioEvaluator` runs every scenario's compiled loop once per point IPOPT
asks about (on a few threads), `ScenarioCallback` is that evaluation as a
``casadi.Callback`` of the gains, and `ScenarioJacobian` its Jacobian, served
from the same evaluation.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import casadi
import numpy as np

__all__ = ["ScenarioEvaluator", "ScenarioCallback", "ScenarioJacobian"]


class ScenarioEvaluator:
    """The compiled scenario loop of a `rrr_sym.tune.GainProblem` at the gains IPOPT asks for, each point once.

    `values` and `jacobian` of the same gains share one evaluation (IPOPT asks for the objective, the
    constraints and both their derivatives at each point: all four are served from it); the scenarios
    run on ``threads`` threads (the compiled C releases the GIL).

    Parameters
    ----------
    loop : rrr_sym.tune.scenario_loop.ScenarioLoop
        One scenario's loop.
    runtime_inputs : callable
        ``() -> list``: per scenario, ``[q0, qd0, p_plant, common]``, the loop's inputs but the gains
        (called once, at the first evaluation).
    Ki : ndarray, shape (n,)
        The integral gains, held fixed.
    scenarios : int
        The number of scenarios, S.
    threads : int
        The scenarios' loops run on this many threads.
    """

    def __init__(self, loop, runtime_inputs, Ki, scenarios, threads):
        self.runtime_inputs, self.Ki, self.scenarios, self.threads = runtime_inputs, Ki, scenarios, threads
        self.loop = loop
        self.function = None   # the compiled loop; None runs it in CasADi's virtual machine
        self._key, self._values, self._jacobian = None, None, None
        self.evaluations = 0
        self._inputs = None
        self._pool = None

    def _evaluate(self, z):
        key = z.tobytes()
        if key == self._key:
            return
        if self._inputs is None:
            self._inputs = self.runtime_inputs()
        nK = self.loop.n * self.loop.segments
        Kp, Kd = z[:nK], z[nK:]
        Ki = self.Ki

        def one(inputs):
            q0, qd0, p_plant, common = inputs
            y, dy, step = self.loop.evaluate([q0, qd0, Kp, Kd, Ki, p_plant, *common], self.function)
            if step >= 0:   # a diverged run: not a number, so that IPOPT steps back
                y, dy = np.full_like(y, np.nan), np.full_like(dy, np.nan)
            return y, dy

        if self.threads > 1 and len(self._inputs) > 1 and self.function is not None:
            if self._pool is None:   # one pool for the problem's life: a pool per point costs a few ms
                self._pool = ThreadPoolExecutor(max_workers=min(self.threads, len(self._inputs)),
                                                thread_name_prefix="rrr_sym-tune")
            out = list(self._pool.map(one, self._inputs))
        else:
            out = [one(inputs) for inputs in self._inputs]
        self.evaluations += 1
        self._values = np.stack([y for y, _ in out], axis=1)            # (1 + 2n) x S
        self._jacobian = np.concatenate([dy for _, dy in out], axis=0)  # S (1 + 2n) x 2nK, scenario by scenario
        self._key = key

    def values(self, z):
        self._evaluate(np.ascontiguousarray(z, dtype=float).ravel())
        return self._values

    def jacobian(self, z):
        self._evaluate(np.ascontiguousarray(z, dtype=float).ravel())
        return self._jacobian


class ScenarioCallback(casadi.Callback):
    """The scenario loops as one CasADi function of the gains: ``z = (Kp, Kd) -> vec(Y)``, Y (1 + 2n) x S
    with a column ``(J_s, L_tau, L_e)`` per scenario (`rrr_sym.tune.scenario_loop`), and its Jacobian from the
    same evaluation."""

    def __init__(self, evaluator):
        casadi.Callback.__init__(self)
        self.evaluator = evaluator
        loop = evaluator.loop
        self.nz = 2 * loop.n * loop.segments
        self.ny = (1 + 2 * loop.n) * evaluator.scenarios
        self.construct("scenario_loops", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return casadi.Sparsity.dense(self.nz)

    def get_sparsity_out(self, i):
        return casadi.Sparsity.dense(self.ny)

    def eval(self, arg):
        return [casadi.DM(self.evaluator.values(np.array(arg[0]).ravel()).T.ravel())]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = ScenarioJacobian(name, self.evaluator, self.nz, self.ny, opts)
        return self._jac


class ScenarioJacobian(casadi.Callback):
    """The Jacobian of `ScenarioCallback`: inputs (z, its output), output d vec(Y) / dz."""

    def __init__(self, name, evaluator, nz, ny, opts):
        casadi.Callback.__init__(self)
        self.evaluator, self.nz, self.ny = evaluator, nz, ny
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return casadi.Sparsity.dense(self.nz) if i == 0 else casadi.Sparsity.dense(self.ny)

    def get_sparsity_out(self, i):
        return casadi.Sparsity.dense(self.ny, self.nz)

    def eval(self, arg):
        return [casadi.DM(self.evaluator.jacobian(np.array(arg[0]).ravel()))]
