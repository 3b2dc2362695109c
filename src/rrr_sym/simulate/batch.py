"""Runs' inputs checked for one `ClosedLoop`, run by run or many at once, and plant variants run in threads.

`BatchRuns` is the part of `ClosedLoop` that checks what a run starts from
(gain segments, the adapted parameters' start, the mass matrices, each
check once per loop) and serves many runs (`check_many`, `run_many`); it
relies on the loop's attributes (``n``, ``K``, ``Ts``, ``segments``,
``plant``, ``controller_model``, ``controller``, ``trajectory``,
``adapted``, ``maps``, ``fold_plant``, ``fold_controller``) and on its
``run``, ``compiled``, ``_checked``, ``_moved`` and ``_vm_reason``.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .._core.validate import choice, integer, states, vector
from ..control import Gains, GainSchedule
from ..errors import InputError
from ..model import native, physical_rows
from .checks import SimulationDiverged, check_mass_matrix, regular
from .parameters import check_parameters

__all__ = ["BatchRuns"]


class BatchRuns:
    """The methods of `ClosedLoop` that check runs' inputs and run many: `check_many` and `run_many`."""

    def _start_samples(self, gains) -> np.ndarray:
        """The sample at which each segment of ``gains`` starts, the gains checked against the loop's segments."""
        n = self.n
        if self.segments == 1 and isinstance(gains, GainSchedule) and gains.segments == 1:
            gains = gains.at(0)
        if self.segments == 1:
            if isinstance(gains, GainSchedule):
                raise InputError(f"gains: expected a rrr_sym.control.Gains (this loop has constant gains), got a "
                                 f"GainSchedule of {gains.segments} segments")
            if not isinstance(gains, Gains):
                raise InputError(f"gains: expected a rrr_sym.control.Gains, got {type(gains).__name__}")
        elif not isinstance(gains, GainSchedule) or gains.segments != self.segments:
            got = f"a GainSchedule of {gains.segments} segments" if isinstance(gains, GainSchedule) \
                else type(gains).__name__
            raise InputError(f"gains: expected a rrr_sym.control.GainSchedule of {self.segments} segments (the "
                             f"loop's), got {got}")
        if gains.Kp.shape[-1] != n:
            raise InputError(f"gains: expected gains for {n} joints, got {gains.Kp.shape[-1]}")
        if self.segments == 1:
            return np.zeros(1)
        samples = gains.starts / self.Ts
        whole = np.round(samples)
        if np.any(np.abs(samples - whole) > 1e-6 * np.maximum(1.0, whole)) or whole[-1] > self.K:
            raise InputError(f"gains: starts: expected segment starts on controller samples (multiples of "
                             f"{self.Ts:g} s) within the run's {self.K * self.Ts:g} s, got {gains.starts.tolist()}")
        return whole

    def _check_start(self, p_controller) -> None:
        """Refuse a controller parameter vector whose adapted entries start outside their bounds."""
        pi0 = np.array(self.controller_model.casadi("dynamic_parameters")(p_controller)).ravel()
        for j, k in enumerate(self.adapted["columns"]):
            if not self.adapted["lo"][j] <= pi0[k] <= self.adapted["hi"][j]:
                raise InputError(f"p_controller: {self.adapted['names'][j]} = {pi0[k]:g} is outside its adaptation "
                                 f"bounds [{self.adapted['lo'][j]:g}, {self.adapted['hi'][j]:g}]")

    def _check_mass_matrices(self, q0, p_plant, p_controller) -> None:
        """`check_mass_matrix` of the plant (and the controller's model, for ctc) at q0, each state and
        parameter vector once per loop (runs of one loop mostly repeat them)."""
        checks = [(self.plant, p_plant, "plant")]
        if self.controller == "ctc":
            checks.append((self.controller_model, p_controller, "controller_model"))
        for model, p, what in checks:
            key = (what, np.asarray(q0, dtype=float).tobytes(), np.asarray(p, dtype=float).tobytes())
            if key not in self._checked:
                check_mass_matrix(model, q0, p, what)
                self._remember(key)

    def _remember(self, key) -> None:
        """Mark a check passed (bounded: a long sweep must not grow the set without end)."""
        if len(self._checked) > 100_000:
            self._checked.clear()
        self._checked.add(key)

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
                    raise InputError(f"u_{name}s was given, but this loop has no ParameterMap for those parameters")
                values[name] = np.tile(model.params, (N, 1))
                continue
            u_rows = np.zeros((N, len(mapped.names))) if u_rows is None else \
                states(u_rows, len(mapped.names), f"u_{name}s")[0]
            if len(u_rows) != N:
                raise InputError(f"u_{name}s: expected {N} rows (one per run), got {len(u_rows)}")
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
            raise InputError("run_many needs a loop built with fold=False or 'controller' (plant parameters as inputs)"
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
                self.compiled()
            except native.CompileError:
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
