"""Many runs of one `ClosedLoop`: plant variants in threads (`run_many`), and every run's inputs checked at once.

`BatchRuns` is the part of `ClosedLoop` that serves many runs; it relies on
the loop's attributes (``n``, ``plant``, ``controller_model``,
``controller``, ``trajectory``, ``maps``, ``fold_plant``,
``fold_controller``) and on its ``run``, ``_compiled``, ``_remember``,
``_checked``, ``_moved`` and ``_vm_reason``.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .. import _native
from .._inputs import choice, integer, states, vector
from ..model import physical_rows
from .checks import SimulationDiverged, check_mass_matrix, regular
from .parameters import check_parameters

__all__ = ["BatchRuns"]


class BatchRuns:
    """The methods of `ClosedLoop` for many runs: `check_many` and `run_many` (see `ClosedLoop`)."""

    def check_many(self, q0s, u_plants=None, u_controllers=None) -> list:
        """Check many runs' inputs at once, before running them: a message for each run that cannot start.

        The mapped parameters (`ParameterMap`) against the robot file's rules,
        and the plant's (and, for ``ctc``, the controller's) mass matrix at
        the initial state, for every run in one vectorised pass; `run` then
        skips the checks of the runs that passed.

        Parameters
        ----------
        q0s : array-like, shape (N, n)
            The runs' initial positions.
        u_plants, u_controllers : array-like, shape (N, m), optional
            The inputs of the loop's maps (default zeros, for a loop that has them).

        Returns
        -------
        list of str or None
            Per run: None if it can start, else what `run` would raise (its message).
        """
        q0s, N = states(q0s, self.n, "q0s")
        messages = [None] * N
        values = {}
        for name, u_rows, folded, model in (("plant", u_plants, self.fold_plant, self.plant),
                                            ("controller", u_controllers, self.fold_controller,
                                             self.controller_model)):
            mapped = self.maps.get(name)
            if mapped is None:
                if u_rows is not None:
                    raise ValueError(f"u_{name}s was given, but this loop has no ParameterMap for those parameters")
                values[name] = np.tile(model.params, (N, 1))
                continue
            u_rows = np.zeros((N, len(mapped.names))) if u_rows is None else \
                states(u_rows, len(mapped.names), f"u_{name}s")[0]
            if len(u_rows) != N:
                raise ValueError(f"u_{name}s: expected {N} rows (one per run), got {len(u_rows)}")
            P = np.array([mapped(u) for u in u_rows]).reshape(N, len(model.params))  # as run computes each
            ok = physical_rows(P, model.param_names, model.n, self._moved[name])
            for k in range(N):
                if ok[k]:
                    self._remember((f"p_{name}", u_rows[k].tobytes()))
                elif messages[k] is None:
                    try:
                        check_parameters(model, P[k], f"u_{name}", mapped.names, u_rows[k], self._moved[name])
                    except ValueError as exc:
                        messages[k] = str(exc)
            values[name] = P
        checks = [("plant", self.plant)] + ([("controller", self.controller_model)] if self.controller == "ctc" else [])
        for what, model in checks:
            P = values[what]
            mapped = model.casadi("mass_matrix").map(N, "serial")
            M = np.array(mapped(q0s.T, P.T)).reshape(self.n, N, self.n).transpose(1, 0, 2)
            is_regular = regular(M)
            label = "plant" if what == "plant" else "controller_model"
            for k in range(N):
                if is_regular[k]:
                    self._remember((label, q0s[k].tobytes(), P[k].tobytes()))
                elif messages[k] is None:
                    try:
                        check_mass_matrix(model, q0s[k], P[k], label)
                    except ValueError as exc:
                        messages[k] = str(exc)
        return messages

    def _check_plants_at_once(self, p_plants: np.ndarray) -> None:
        """The plant's M at the start of the reference for every scenario in one mapped call; the regular
        ones are marked checked, so that `run` checks (and reports) only the others."""
        q0 = vector(self.trajectory.evaluate(0.0)[0], self.n, "q0")
        mapped = self.plant.casadi("mass_matrix").map(len(p_plants), "serial")
        blocks = np.array(mapped(q0, p_plants.T)).reshape(self.n, len(p_plants), self.n)
        for p, M in zip(p_plants, blocks.transpose(1, 0, 2)):
            if regular(M):
                self._checked.add(("plant", q0.tobytes(), p.tobytes()))

    def run_many(self, gains: Gains, p_plants, reduce=None, threads: int = 2, diverged: str = "raise") -> list:
        """Run the loop once per plant parameter vector (a loop whose plant is not folded).

        Parameters
        ----------
        gains : Gains
        p_plants : array-like, shape (S, n_p)
            One plant parameter vector per scenario (e.g. payloads).
        reduce : callable, optional
            Applied to each `SimulationResult` as soon as it is done (for
            example ``lambda r: r.max_error``), so that S long runs need not
            be kept in memory; default keeps the results.
        threads : int
            The compiled runs release the GIL and share the cores.
        diverged : {"raise", "return"}
            A scenario that diverges raises `SimulationDiverged` with its
            ``scenario`` index (the first in order), or, with ``"return"``,
            its exception takes its place in the list and the others are kept.
        """
        if self.fold_plant or "plant" in self.maps:
            raise ValueError("run_many needs a loop built with fold=False or 'controller' (plant parameters as inputs)"
                             + ("; this one maps them (plant_map): call run(u_plant=...)" if self.maps.get("plant")
                                else ""))
        p_plants, _ = states(np.atleast_2d(p_plants) if np.ndim(p_plants) == 1 else p_plants,
                             len(self.plant.params), "p_plants")
        threads = integer(threads, "threads", lo=1)
        diverged = choice(diverged, ("raise", "return"), "diverged")
        reduce = reduce or (lambda result: result)
        self._check_plants_at_once(p_plants)
        if self._vm_reason is None:
            try:
                self._compiled()
            except _native.CompileError:
                pass  # run() warns and falls back

        def one(index):
            try:
                return reduce(self.run(gains, p_plant=p_plants[index]))
            except SimulationDiverged as exc:
                return SimulationDiverged(exc.time, exc.step, exc.joint, exc.what, scenario=index)

        with ThreadPoolExecutor(max_workers=threads) as pool:
            results = list(pool.map(one, range(len(p_plants))))
        if diverged == "raise":
            for r in results:
                if isinstance(r, SimulationDiverged):
                    raise r
        return results
