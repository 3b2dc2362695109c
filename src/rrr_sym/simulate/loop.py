"""`ClosedLoop`: the compiled closed loop of one task, built once and run many times.

The loop, every controller period ``Ts`` (``t_k = k Ts``)::

    q_m, qd_m = q + noise_q, qd + noise_qd                (measurement)
    tau_k = sat(controller(t_k, q_m, qd_m, q_d(t_k), ...)) (held for Ts: zero-order hold)
    (q, qd) <- RK4 over Ts in `substeps` steps of the plant  qdd = FD_plant(q, qd, tau_k)

The whole loop (trajectory, controller, plant, RK4, over all periods) is one
CasADi function, compiled to C once (cached by the hash of its code) and run
in one call; without a working C compiler the same function runs in
CasADi's virtual machine (one warning, the same numbers).  The state it
carries is laid out by `LoopState`; its graph is repeated by `repeat`.
"""
from __future__ import annotations

import hashlib

import casadi
import numpy as np

from .._core.validate import choice, describe, integer, states, vector
from ..control import CONTROLLERS, INTEGRAL_CONTROLLERS, REGRESSOR_CONTROLLERS, Gains, GainSchedule, \
    check_integral, check_sliding_gains, control_law, controller_terms, integrate_error, regressor_law, \
    default_gamma, reference_regressor, scheduled_gains
from ..errors import InputError
from ..model import check_physical, native
from ..model.folded import folded_functions
from ..trajectory import check_trajectory
from .batch import BatchRuns
from .checks import DIVERGENCE_BOUND, check_divergence, check_memory, check_models, law_options
from .graph import controller_periods, kept_rows, kept_steps, repeat, rk4_step
from .metrics import CASADI, METRIC_OUTPUTS, accumulated, next_sums, position_excess, position_on_stop, sums_start
from .parameters import ParameterMap, check_parameters, moved_parameters
from .position_limits import check_reference, end_stop, position_limits_mode
from .result import SimulationResult, joint_types
from .state import ADAPTIVE_OUTPUT, OUTPUTS, LoopState

__all__ = ["ClosedLoop", "MAX_SEGMENTS"]

#: Segments of a gain schedule at most (`ClosedLoop`'s ``segments``).
MAX_SEGMENTS = 1000


class ClosedLoop(BatchRuns):
    """The compiled closed loop of one task: build once, run many times (other gains, states, noise).

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated, and the controller's model of it (its parameters
        are the hatted terms of computed torque).
    trajectory : object with ``casadi(t)`` and ``evaluate(t)``
        The reference (see `rrr_sym.trajectory`).
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"}
    duration : float
        Simulated time (s); the loop runs K = duration * control_rate periods.
    control_rate : float
        Controller sample rate (Hz), default 1 kHz.
    dt : float, optional
        Integration step; must divide the controller period (default: one step per period).
    limits : bool
        Saturate the torque at the plant's ``tau_max``.
    fold : bool or "controller"
        Fold the plant's and the controller's parameters into the compiled
        code (fastest); with ``False`` both are inputs of the loop (`run`'s
        ``p_plant``, ``p_controller``), for sweeping them without
        recompiling; with ``"controller"`` only the controller's are folded
        (plant variants, one controller).
    record_every : int
        Keep every this many samples (k = 0, R, 2R, ... and the last, K):
        the results have ``ceil(K / R) + 1`` rows.  Divergence is still
        detected, and the metrics accumulated, at every sample.
    noise : bool
        Take measurement noise as an input (`run`'s ``noise``); ``False``
        builds the loop without it, which then holds nothing per period
        (a long run needs memory for its kept rows only).
    max_memory : float, optional
        Refuse (ValueError, before building) a run whose `estimate_memory`
        is more bytes than this; default `memory_limit()`.
    adaptation : rrr_sym.control.Adaptation, optional
        The ``adaptive`` controller's options (default ``Adaptation()``);
        refused with another controller.  A default gamma (None) is
        `rrr_sym.control.default_gamma` of each run's gains (`law_values`).
    sliding_mode : rrr_sym.control.SlidingMode, optional
        The ``smc`` controller's options (default ``SlidingMode()``);
        refused with another controller.
    segments : int
        The number K of segments of the gain schedules `run` takes
        (`rrr_sym.control.GainSchedule`); 1 (default): constant `Gains`.
        Not with ``smc``, whose boundary layer follows a constant Kd.
    plant_map, controller_map : ParameterMap, optional
        That model's parameters as an affine function of a few inputs
        (``u_plant``, ``u_controller`` of `run`), the rest of the map folded
        in; a map takes the place of ``fold`` for its model.
    position_limits : {"warn", "stop", "ignore"}
        ``"warn"`` (default) and ``"stop"`` refuse (ValueError, before
        building) a reference outside the plant's ``q_limits`` at a controller
        sample; ``"stop"`` gives the plant inelastic end stops at its limits
        (`rrr_sym.simulate.position_limits`, after every RK4 step).  The
        loop itself does not warn (`rrr_sym.simulate.simulate` does).

    Notes
    -----
    `function` is the whole loop as one CasADi function, with named inputs
    ``q0, qd0`` (n), ``noise`` (2n x (K + 1), a column per sample: q then
    qd; only with ``noise=True``),
    ``Kp, Kd`` (n K: segment 0's n gains, then segment 1's, ...), ``Ki`` (n) and,
    unless folded, ``p_plant``, ``p_controller``; with K > 1 segments, last,
    ``starts`` (K: the sample at which each segment starts); and
    named outputs `OUTPUTS` (each n x M, a column per kept sample, the first
    at t = 0), ``diverged_step`` (the first sample whose state is not finite
    or beyond `DIVERGENCE_BOUND`, -1 if none) and ``diverged_state`` (its
    q, qd).  `symbolic` calls it on CasADi expressions (for the tuner).
    The ``adaptive`` loop takes ``gamma`` (m, the diagonal of Gamma) after
    those, and has one more named output, ``pi_hat`` (m x M: the adapted
    entries of pi^ used at each kept sample); the ``smc`` loop takes
    ``smc_gain`` and ``boundary_layer`` (n each, K and phi).  `run` passes
    them from ``adaptation`` and ``sliding_mode``.

    The state carried from one period to the next is ``s = (q, qd, z, k,
    diverged_step, diverged_state[, sums][, pi_hat])``, laid out by `state`
    (a `LoopState`); ``t_k = k Ts`` is computed inside.  The loops of the
    other controllers carry no pi_hat.

    A loop whose plant is not folded runs many plant variants at once
    (`run_many`), and checks many runs' inputs before running them
    (`check_many`).
    """

    def __init__(self, plant, controller_model, trajectory, controller="ctc", duration=3.0, control_rate=1000.0,
                 dt=None, limits=True, fold=True, record_every=1, noise=True, max_memory=None, adaptation=None,
                 sliding_mode=None, segments=1, plant_map=None, controller_map=None, position_limits="warn"):
        controller = choice(controller, CONTROLLERS, "controller")
        self.position_limits = position_limits_mode(position_limits)
        self.segments = integer(segments, "segments", lo=1, hi=MAX_SEGMENTS)
        if self.segments > 1 and controller == "smc":
            raise InputError("segments: smc takes constant gains (its boundary layer follows Kd); got "
                             f"{self.segments} segments")
        check_models(plant, controller_model)
        check_trajectory(trajectory, plant.n)
        self.Ts, self.substeps, self.K = controller_periods(duration, control_rate, dt)
        self.adaptation, self.sliding_mode = law_options(controller, adaptation, sliding_mode)
        self.adapted = self.adaptation.resolve(controller_model) if self.adaptation is not None else None
        self._adapted_regressor = None  # the reference's regressor of a default gamma, computed at its first use
        self._smc_terms = None if self.sliding_mode is None else \
            self.sliding_mode.reference_terms(controller_model, trajectory, self.K * self.Ts)
        self.outputs = OUTPUTS + ((ADAPTIVE_OUTPUT,) if self.adapted is not None else ())
        self.record_every = integer(record_every, "record_every", lo=1)
        if not isinstance(noise, (bool, np.bool_)):
            raise InputError(f"noise: expected True or False, got {noise!r}")
        self.noise = bool(noise)
        check_memory(plant.n, duration, control_rate, self.record_every, self.noise, max_memory,
                      0 if self.adapted is None else len(self.adapted["columns"]))
        self.plant, self.controller_model, self.trajectory = plant, controller_model, trajectory
        if self.position_limits != "ignore":
            check_reference(trajectory, plant.q_limits, self.K, self.Ts, joint_types(plant))
        self._end_stop = end_stop(plant) if self.position_limits == "stop" else None
        if not (fold is True or fold is False or (isinstance(fold, str) and fold == "controller")):
            raise InputError(f"fold must be True, False or 'controller', got {fold!r}")
        if not isinstance(limits, (bool, np.bool_)):
            raise InputError(f"limits: expected True or False, got {limits!r}")
        self.controller, self.limits = controller, bool(limits)
        self.maps = {}
        for name, mapped, model in (("plant", plant_map, plant), ("controller", controller_map, controller_model)):
            if mapped is None:
                continue
            if not isinstance(mapped, ParameterMap):
                raise InputError(f"{name}_map: expected a rrr_sym.simulate.ParameterMap, got {describe(mapped)}")
            if len(mapped.base) != len(model.params):
                raise InputError(f"{name}_map: expected a map of the {len(model.params)} parameters of "
                                 f"{model.name}, got one of {len(mapped.base)}")
            self.maps[name] = mapped
        self._moved = {name: moved_parameters(model, self.maps[name]) for name, model in
                       (("plant", plant), ("controller", controller_model)) if name in self.maps}
        self.fold_plant = fold is True and "plant" not in self.maps
        self.fold_controller = fold in (True, "controller") and "controller" not in self.maps
        self.n = n = plant.n
        self.tau_max = plant.tau_max.copy() if limits else np.full(n, np.inf)
        self.rows = kept_rows(self.K, self.record_every)
        # keeping every sample, the metrics come from the samples themselves: the loop accumulates them only
        # when it drops samples, so the common case pays nothing for them
        self.metric_outputs = METRIC_OUTPUTS if self.record_every > 1 else ()
        self.state = LoopState(n, accumulate=bool(self.metric_outputs),
                               adapted=0 if self.adapted is None else len(self.adapted["columns"]))
        self.period, self.advance = self._period_functions()
        self.function = self._loop_function()
        self._lib_function = None
        self._vm_reason = None
        self._checked = set()  # (model, q0, p) whose mass matrix _check_mass_matrices found regular
        self.t = kept_steps(self.K, self.record_every) * self.Ts
        self._reference = None  # the reference at the kept samples (t), evaluated once: every run has the same
        self._sizes = None  # the rows of each sampled output

    def _parameter_symbols(self):
        """The constant inputs after the gains: their names and sizes, in `function`'s order."""
        out = []
        for name, folded, model in (("plant", self.fold_plant, self.plant),
                                    ("controller", self.fold_controller, self.controller_model)):
            if name in self.maps:
                out.append((f"u_{name}", len(self.maps[name].names)))
            elif not folded:
                out.append((f"p_{name}", len(model.params)))
        return out

    def _parameter_values(self, symbols: dict) -> dict:
        """``p_plant``, ``p_controller`` on the loop's symbols (``symbols`` by `_parameter_symbols`' names):
        the symbol itself, the map's expression of its ``u``, or None when folded."""
        out = {}
        for name in ("plant", "controller"):
            if name in self.maps:
                out[f"p_{name}"] = self.maps[name].expression(symbols[f"u_{name}"])
            else:
                out[f"p_{name}"] = symbols.get(f"p_{name}")
        return out

    def law_inputs(self) -> list:
        """The constant inputs of the adaptive and sliding-mode laws, after the parameters, in `function`'s order.

        Returns
        -------
        list of (str, int)
            Each input's name and size: ``gamma`` (m) for ``adaptive``,
            ``smc_gain`` and ``boundary_layer`` (n each) for ``smc``, none for the others.
        """
        if self.adapted is not None:
            return [("gamma", len(self.adapted["columns"]))]
        if self.sliding_mode is not None:
            return [("smc_gain", self.n), ("boundary_layer", self.n)]
        return []

    def law_values(self, gains: Gains) -> dict:
        """The values of the law's inputs for ``gains``: ``gamma``, or ``smc_gain`` and ``boundary_layer``.

        Parameters
        ----------
        gains : Gains

        Returns
        -------
        dict of name to ndarray (empty for ctc, pdg, pid)
        """
        if self.adapted is not None and self.adapted["gamma"] is not None:
            return {"gamma": self.adapted["gamma"]}
        if self.adapted is not None:  # the default, from these gains (`rrr_sym.control.default_gamma`)
            if self._adapted_regressor is None:
                self._adapted_regressor = reference_regressor(self.controller_model, self.trajectory,
                                                              self.adapted["columns"], self.K * self.Ts)
            gamma = default_gamma(self.controller_model, self.trajectory, gains.Kd, self.adapted["columns"],
                                  1.0 / self.Ts, self.K * self.Ts, regressor=self._adapted_regressor)
            return {"gamma": np.full(len(self.adapted["columns"]), gamma)}
        if self.sliding_mode is not None:
            K, phi = self.sliding_mode.resolve(self.controller_model, self.trajectory, self.K * self.Ts, self.Ts,
                                               gains.Kd, terms=self._smc_terms)
            return {"smc_gain": K, "boundary_layer": phi}
        return {}

    def _period_functions(self):
        """One period ``(s, c, noise) -> (s_next, q, qd, z, tau, qdd, tau_demand, tau_feedforward)`` and the
        same without the samples ``(s, c, noise) -> s_next`` (the periods that are not kept)."""
        n, Ts, K, layout = self.n, self.Ts, self.K, self.state
        s = casadi.SX.sym("s", layout.size)
        q, qd, z, k, bad_step, bad_state, _, pi_a = layout.split(s)   # pi_a: the adapted entries of pi^
        S = self.segments
        gains = casadi.SX.sym("gains", (2 * S + 1) * n)
        Kp, Kd, Ki = gains[:S * n], gains[S * n:2 * S * n], gains[2 * S * n:]
        params = {name: casadi.SX.sym(name, size) for name, size in self._parameter_symbols()}
        p_values = self._parameter_values(params)
        law = {name: casadi.SX.sym(name, size) for name, size in self.law_inputs()}
        starts = [casadi.SX.sym("starts", S)] if S > 1 else []
        c = casadi.vertcat(gains, *params.values(), *law.values(), *starts)
        if S > 1:  # this sample's segment
            Kp, Kd = scheduled_gains(Kp, Kd, k, starts[0], n)
        # without noise the measurement is the state (q + 0 is q: the same numbers as a zero noise input)
        w = casadi.SX.sym("noise", 2 * n) if self.noise else casadi.SX.zeros(2 * n)
        ins, in_names = ([s, c, w], ["s", "c", "noise"]) if self.noise else ([s, c], ["s", "c"])
        if self.fold_plant:
            fd_plant = folded_functions(self.plant)["forward_dynamics"]
            fd = fd_plant
        else:
            fd_p = self.plant.casadi("forward_dynamics")
            fd = lambda q_, qd_, tau_: fd_p(q_, qd_, tau_, p_values["p_plant"])  # noqa: E731
        if self.fold_controller:
            functions = controller_terms(self.controller_model, fold=True)
        else:
            functions = controller_terms(self.controller_model, fold=False, p=p_values["p_controller"])
        t = k * Ts
        ref = self.trajectory.casadi(t)
        q_m, qd_m = q + w[:n], qd + w[n:]
        pi_next = None
        if self.controller in REGRESSOR_CONTROLLERS:
            p_controller = casadi.DM(self.controller_model.params) if self.fold_controller \
                else p_values["p_controller"]
            demand, feedforward, adapted = regressor_law(
                self.controller, functions, q_m, qd_m, ref, (Kp, Kd, Ki),
                self.controller_model.casadi("dynamic_parameters")(p_controller),
                None if self.adapted is None else {**self.adapted, "pi": pi_a, "gamma": law["gamma"]},
                None if self.sliding_mode is None else (law["smc_gain"], law["boundary_layer"]), Ts)
            pi_next = adapted
        else:
            demand = control_law(self.controller, functions, q_m, qd_m, ref, z, (Kp, Kd, Ki))
            zero = casadi.DM.zeros(n)
            feedforward = control_law(self.controller, functions, q_m, qd_m, ref, z, (zero, zero, zero))
        if self.limits:
            tau_max = casadi.DM(self.tau_max)
            tau = casadi.fmin(casadi.fmax(demand, -tau_max), tau_max)
        else:
            tau = demand
        # integrate unless saturated with the error pushing further into saturation
        z_next = integrate_error(z, ref[0] - q_m, demand, tau, Ts) if self.controller in INTEGRAL_CONTROLLERS \
            else z
        # the first sample whose state is not finite or out of bounds (a NaN fails every <=), k <= K only:
        # the last kept block may run periods past K
        inside = casadi.mmin(casadi.vertcat(casadi.fabs(q) <= DIVERGENCE_BOUND, casadi.fabs(qd) <= DIVERGENCE_BOUND))
        first = casadi.logic_and(casadi.logic_and(bad_step < 0, inside == 0), k <= K)
        bad_step_next = casadi.if_else(first, k, bad_step)
        bad_state_next = casadi.if_else(first, casadi.vertcat(q, qd), bad_state)
        # the metrics' sums of every step, kept or not (the registry's arithmetic, as the Python loop's)
        acc_next = None
        if layout.accumulate:
            acc_next = casadi.vertcat(*next_sums(CASADI, layout.split_sums(s), ref[0] - q, tau, demand, qd, k,
                                                 self.tau_max, n, position_excess(CASADI, q, self.plant.q_limits),
                                                 position_on_stop(CASADI, q, self.plant.q_limits,
                                                                  self.position_limits == "stop")))
        rest = layout.pack_rest(z_next, k + 1, bad_step_next, bad_state_next, acc_next, pi_next)
        pi_sample = [] if self.adapted is None else [pi_a]
        h = Ts / self.substeps
        if self.substeps == 1:
            q1, qd1 = self._stopped(*rk4_step(fd, q, qd, tau, h),
                                    casadi.DM(self.plant.params) if self.fold_plant else p_values["p_plant"])
        else:
            # one RK4 step as its own function, repeated: the graph does not grow with the sub-steps
            x = casadi.SX.sym("x", 2 * n)
            plant_inputs = dict(self._parameter_symbols()).get("u_plant" if "plant" in self.maps else "p_plant", 0)
            held = casadi.SX.sym("held", n + plant_inputs)
            if self.fold_plant:
                fd_step = fd_plant
                p_held = casadi.DM(self.plant.params)
            else:
                p_held = self.maps["plant"].expression(held[n:]) if "plant" in self.maps else held[n:]
                fd_step = lambda q_, qd_, tau_: fd_p(q_, qd_, tau_, p_held)  # noqa: E731
            x1 = casadi.vertcat(*self._stopped(*rk4_step(fd_step, x[:n], x[n:], held[:n], h), p_held))
            step = casadi.Function("rk4_step", [x, held], [casadi.densify(x1)], ["x", "held"], ["x_next"])
            substeps = repeat(step, self.substeps, "substeps")
            held_value = tau if self.fold_plant else \
                casadi.vertcat(tau, params["u_plant" if "plant" in self.maps else "p_plant"])
            # SX cannot call the repeated (MX) function: the period becomes an MX function around it
            return self._mx_period(ins, in_names, rest, s[layout.plant], held_value, substeps,
                                   [q, qd, z, tau, fd(q, qd, tau), demand, feedforward] + pi_sample, self.outputs)
        s_next = casadi.densify(layout.join(casadi.vertcat(q1, qd1), rest))
        samples = [casadi.densify(v) for v in [q, qd, z, tau, fd(q, qd, tau), demand, feedforward] + pi_sample]
        period = casadi.Function("period", ins, [s_next] + samples, in_names, ["s_next", *self.outputs])
        advance = casadi.Function("advance", ins, [s_next], in_names, ["s_next"])
        return period, advance

    def _stopped(self, q, qd, p):
        """``(q, qd)`` after the plant's end stops (``position_limits="stop"``), else as they are."""
        if self._end_stop is None:
            return q, qd
        q_stop, qd_stop = self._end_stop(q, qd, p)
        return q_stop, qd_stop

    def _mx_period(self, ins, in_names, rest, x, held, substeps, samples, outputs):
        """The period with the RK4 sub-steps as a call to the repeated step (``substeps > 1``)."""
        symbols = [casadi.MX.sym(name, v.sparsity()) for name, v in zip(in_names, ins)]
        functions = []
        for name, extra in (("period", samples), ("advance", [])):
            # the periods that are not kept need no samples (an SX function computes only what its outputs need)
            control = casadi.Function(f"{name}_control", ins, [casadi.densify(v) for v in [rest, x, held] + extra])
            out = control(*symbols)
            s_next = self.state.join(substeps(out[1], out[2]), out[0])
            functions.append(casadi.Function(name, symbols, [s_next, *out[3:]], in_names,
                                             ["s_next", *outputs[:len(extra)]]))
        return tuple(functions)

    def _block(self, length: int) -> casadi.Function:
        """``length`` periods keeping the first sample: ``(s, c, noise[2n x length]) -> (s_next, samples)``."""
        if length == 1:
            return self.period
        S, C = casadi.MX.sym("s", self.period.sparsity_in(0)), casadi.MX.sym("c", self.period.sparsity_in(1))
        advance = repeat(self.advance, length - 1, "advance")
        if not self.noise:
            first = self.period(S, C)
            return casadi.Function(f"block_{length}", [S, C], [advance(first[0], C)] + list(first[1:]))
        W = casadi.MX.sym("noise", 2 * self.n, length)
        w_first, w_rest = casadi.horzsplit(W, [0, 1, length])
        first = self.period(S, C, w_first)
        return casadi.Function(f"block_{length}", [S, C, W], [advance(first[0], C, w_rest)] + list(first[1:]))

    def _loop_function(self) -> casadi.Function:
        """All K + 1 periods as one function (see the class Notes for its inputs and outputs)."""
        n, K, R = self.n, self.K, self.record_every
        names = ["q0", "qd0"] + (["noise"] if self.noise else []) + ["Kp", "Kd", "Ki"]
        names += [name for name, _ in self._parameter_symbols() + self.law_inputs()]
        names += ["starts"] if self.segments > 1 else []
        args = [casadi.MX.sym("q0", n), casadi.MX.sym("qd0", n)]
        args += [casadi.MX.sym("noise", 2 * n, K + 1)] if self.noise else []
        constants = [casadi.MX.sym(name, size) for name, size in (("Kp", n * self.segments), ("Kd", n * self.segments),
                                                                  ("Ki", n))]
        constants += [casadi.MX.sym(name, size) for name, size in self._parameter_symbols() + self.law_inputs()]
        constants += [casadi.MX.sym("starts", self.segments)] if self.segments > 1 else []
        args += constants
        start = sums_start(n) if self.metric_outputs else None
        pi_start = None
        if self.adapted is not None:
            named = self._parameter_values(dict(zip([name for name, _ in self._parameter_symbols()], constants[3:])))
            p_controller = casadi.DM(self.controller_model.params) if named["p_controller"] is None \
                else named["p_controller"]
            pi_start = self.controller_model.casadi("dynamic_parameters")(p_controller)[self.adapted["columns"]]
        s = self.state.start(args[0], args[1], start, pi_start)
        c = casadi.vertcat(*constants)
        # samples 0..K-1 in blocks of R keeping the first of each, then sample K on its own: the last row
        # is always the last step, whatever R
        full, partial = divmod(K, R)
        samples = [[] for _ in self.outputs]
        runs = [(count, length) for count, length in ((full, R), (1 if partial else 0, partial)) if count]
        edges = np.cumsum([0] + [count * length for count, length in runs] + [1]).tolist()
        noises = casadi.horzsplit(args[2], edges) if self.noise else [None] * (len(runs) + 1)
        for (count, length), noise in zip(runs, noises):
            blocks = repeat(self._block(length), count, f"blocks{length}")
            out = blocks(s, c, noise) if self.noise else blocks(s, c)
            s = out[0]
            for i in range(len(self.outputs)):
                samples[i].append(out[1 + i])
        out = self.period(s, c, noises[-1]) if self.noise else self.period(s, c)
        s = out[0]
        for i in range(len(self.outputs)):
            samples[i].append(out[1 + i])
        outputs = [casadi.horzcat(*pieces) for pieces in samples]
        parts = self.state.split(s)
        outputs += [parts.diverged_step, parts.diverged_state] + self.state.split_sums(s)
        return casadi.Function("closed_loop", args, outputs, names,
                               [*self.outputs, "diverged_step", "diverged_state", *self.metric_outputs])

    def symbolic(self, q0, qd0, Kp, Kd, Ki, p_plant=None, p_controller=None, noise=None, law=None,
                 starts=None, u_plant=None, u_controller=None) -> dict:
        """The loop on CasADi expressions (or numbers): a dict of the named outputs of `function`.

        Parameters
        ----------
        q0, qd0 : casadi or array-like, n x 1
            Initial state.
        Kp, Kd, Ki : casadi or array-like, n x 1
            Gains (e.g. functions of the decision variables of a tuner).
        p_plant, p_controller : casadi or array-like, optional
            The parameter vectors, needed exactly when the loop takes them (not folded).
        noise : casadi or array-like, 2n x (K + 1), optional
            Measurement noise, a column per sample (default zero).
        law : dict, optional
            The inputs of the adaptive or sliding-mode law (see `law_values`), needed exactly by those loops.
        starts : casadi or array-like, K x 1, optional
            The first sample of each segment, needed exactly by a loop with ``segments > 1`` (whose Kp, Kd are n K).
        u_plant, u_controller : casadi or array-like, optional
            The inputs of the loop's `ParameterMap` s, needed exactly when it has them.

        Returns
        -------
        dict
            ``q, qd, z, tau, qdd, tau_demand, tau_feedforward``: n x M, a
            column per kept sample, the first at t = 0; ``diverged_step``,
            ``diverged_state`` (see the class Notes).
        """
        values = {"q0": q0, "qd0": qd0, "Kp": Kp, "Kd": Kd, "Ki": Ki}
        names = [name for name, _ in self.law_inputs()]
        if sorted(law or {}) != sorted(names):
            raise InputError(f"law: this loop takes {', '.join(names) or 'no law inputs'}, got "
                             f"{', '.join(sorted(law or {})) or 'none'}")
        values.update(law or {})
        if (starts is None) != (self.segments == 1):
            raise InputError(f"starts: this loop has {self.segments} segment(s): give starts exactly when it has more "
                             "than one")
        if starts is not None:
            values["starts"] = starts
        if self.noise:
            values["noise"] = casadi.DM.zeros(2 * self.n, self.K + 1) if noise is None else noise
        elif noise is not None:
            raise InputError("noise was given, but this loop was built without a noise input (noise=False)")
        for name, value in (("p_plant", p_plant), ("p_controller", p_controller), ("u_plant", u_plant),
                            ("u_controller", u_controller)):
            if name in self.function.name_in():
                if value is None:
                    raise InputError(f"{name}: this loop takes it as an input (not folded); pass it")
                values[name] = value
            elif value is not None:
                why = "maps" if f"u_{name[2:]}" in self.function.name_in() else "has"
                raise InputError(f"{name} was given, but this loop {why} those parameters "
                                 f"{'folded in' if why == 'has' else 'by a ParameterMap (give u_' + name[2:] + ')'}")
        return self.function.call(values)

    def compiled(self):
        """The compiled `function` (a `rrr_sym.model.native.CFunction`), built once per loop and cached by content.

        `run` calls it; call it before the first run to have the compile's
        time apart from the run's (`compile_time`).

        Raises
        ------
        rrr_sym.model.native.CompileError
            Without a working C compiler (`run` then falls back to `function` in CasADi's virtual machine).
        """
        if self._lib_function is None:
            f = self.function  # dense already; mapaccum's code is a loop over the periods
            digest = hashlib.sha256(f.serialize().encode()).hexdigest()[:16]
            export = f"{self.plant.name}_closed_loop_{digest}"
            self._lib_function = native.compile_casadi([(export, f)], f"{self.plant.name}-loop")[export]
        return self._lib_function

    @property
    def compile_time(self) -> float:
        """Seconds `compiled` spent building the loop's C library in this process (0 if it was cached or has
        not been compiled)."""
        library = getattr(self._lib_function, "library", None)
        return float(getattr(library, "compile_time", 0.0) or 0.0)

    def run(self, gains: Gains, q0=None, qd0=None, noise=None, p_plant=None, p_controller=None,
            compiled: bool = True, u_plant=None, u_controller=None) -> SimulationResult:
        """Simulate; returns a `SimulationResult` (raises `SimulationDiverged`).

        Parameters
        ----------
        gains : Gains
        q0, qd0 : array-like, shape (n,), optional
            Initial state (default: the reference at t = 0).
        noise : array-like, shape (K + 1, 2n), optional
            Measurement noise added to (q, qd) at each sample (every sample,
            kept or not).
        p_plant, p_controller : array-like, optional
            Parameter vectors, for the ones the loop takes as inputs (see ``fold``);
            held to the robot file's rules (`rrr_sym.model.check_physical`, as
            ``with_params``), ValueError naming the entry otherwise.
        compiled : bool
            Run the compiled C (default) or CasADi's virtual machine.  Where
            the loop cannot be compiled (no working C compiler), it runs in
            the virtual machine with one warning.
        u_plant, u_controller : array-like, optional
            The inputs of the loop's `ParameterMap` s (default zeros: the maps' bases).
        """
        n, K = self.n, self.K
        start_samples = self._start_samples(gains)
        check_integral(self.controller, gains.Ki, "gains: Ki")
        if isinstance(gains, Gains):
            check_sliding_gains(self.controller, gains)
        ref0 = self.trajectory.evaluate(0.0) if q0 is None or qd0 is None else (None, None)
        q0 = vector(ref0[0] if q0 is None else q0, n, "q0")
        qd0 = vector(ref0[1] if qd0 is None else qd0, n, "qd0")
        if noise is not None and not self.noise:
            raise InputError("noise was given, but this loop was built without a noise input (noise=False)")
        if noise is None:
            w = np.zeros((K + 1, 2 * n)) if self.noise else None
        else:
            w, rows = states(noise, 2 * n, "noise")
            if rows != K + 1:
                raise InputError(f"noise: expected shape ({K + 1}, {2 * n}) (a row per controller sample, q then "
                                 f"qd), got shape {w.shape}")
        args = [q0, qd0] + ([w] if self.noise else []) + [gains.Kp.ravel(), gains.Kd.ravel(), gains.Ki]
        values = {}
        for name, value, folded, model, u in (("p_plant", p_plant, self.fold_plant, self.plant, u_plant),
                                              ("p_controller", p_controller, self.fold_controller,
                                               self.controller_model, u_controller)):
            mapped = self.maps.get(name[2:])
            if mapped is None and u is not None:
                raise InputError(f"u_{name[2:]} was given, but this loop has no ParameterMap for those parameters")
            if mapped is not None:
                if value is not None:
                    raise InputError(f"{name} was given, but this loop maps those parameters (a ParameterMap): "
                                     f"give u_{name[2:]}")
                u = np.zeros(len(mapped.names)) if u is None else vector(u, len(mapped.names), f"u_{name[2:]}")
                values[name] = mapped(u)
                key = (name, u.tobytes())
                if key not in self._checked:
                    check_parameters(model, values[name], f"u_{name[2:]}", mapped.names, u, self._moved[name[2:]])
                    self._remember(key)
                args.append(u)
            elif folded:
                if value is not None:
                    raise InputError(f"{name} was given, but this loop has those parameters folded in; "
                                     "build it with fold=False (or fold='controller' for p_plant)")
                values[name] = model.params
            else:
                values[name] = model.params if value is None else vector(value, len(model.params), name)
                key = (name, values[name].tobytes())
                if value is not None and key not in self._checked:   # the robot file's rules, as with_params'
                    check_physical(dict(zip(model.param_names, values[name].tolist())), model.n, f"{name}: ")
                    self._remember(key)
                args.append(values[name])
        law = self.law_values(gains)
        args += [law[name] for name, _ in self.law_inputs()]
        args += [start_samples] if self.segments > 1 else []
        if self.adapted is not None and (p_controller is not None or u_controller is not None):
            self._check_start(values["p_controller"])
        self._check_mass_matrices(q0, values["p_plant"], values["p_controller"])
        if compiled and self._vm_reason is None:
            try:
                function = self.compiled()
            except native.CompileError as exc:
                self._vm_reason = str(exc)
                native.warn_fallback(exc, stacklevel=2)
        backend = "compiled" if compiled and self._vm_reason is None else "casadi"
        if backend == "compiled":
            if self._sizes is None:
                self._sizes = [self.function.size1_out(i) for i in range(len(self.outputs))]
            outputs = [np.empty((self.rows, size)) for size in self._sizes]
            outputs += [np.empty(1), np.empty(2 * n)]
            outputs += [np.empty(n) for _ in self.metric_outputs]
            function(*[np.ascontiguousarray(a, dtype=float) for a in args], *outputs)  # it checks every size
        else:
            # the same function in CasADi's virtual machine: columns are samples there, rows here
            outputs = [np.array(v).T for v in self.function(*[a.T if a is w else a for a in args])]
            outputs[len(self.outputs):] = [v.ravel() for v in outputs[len(self.outputs):]]
        named = dict(zip(self.outputs + ("diverged_step", "diverged_state") + self.metric_outputs, outputs))
        step = int(named["diverged_step"][0])
        if step >= 0:
            state = named["diverged_state"]
            before = np.flatnonzero(self.t < step * self.Ts - 0.5 * self.Ts)
            last = named["q"][before[-1]] if before.size else q0
            check_divergence(np.array([step * self.Ts]), state[None, :n], state[None, n:], first_step=step,
                              plant=self.plant, p_plant=values["p_plant"], last_q=last)
        if self.adapted is not None:  # what the estimates would converge to: the plant's parameters
            pi_plant = np.array(self.plant.casadi("dynamic_parameters")(values["p_plant"])).ravel()
            law = law | {"pi_plant": pi_plant[self.adapted["columns"]]}
        return self._result(named, gains, backend, law)

    def _result(self, named: dict, gains, backend: str, law: dict) -> SimulationResult:
        if self._reference is None:
            self._reference = tuple(np.asarray(a, dtype=float) for a in self.trajectory.evaluate(self.t))
        q_des, qd_des, qdd_des = (a.copy() for a in self._reference)
        return SimulationResult(
            pi_hat=named.get(ADAPTIVE_OUTPUT), pi_hat_names=None if self.adapted is None else self.adapted["names"],
            t=self.t, q=named["q"], qd=named["qd"], qdd=named["qdd"], tau=named["tau"],
            tau_demand=named["tau_demand"], q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=self.tau_max,
            tau_feedforward=named["tau_feedforward"],
            accumulated=accumulated({key: named[key] for key in METRIC_OUTPUTS}, self.K, self.Ts)
            if self.metric_outputs else None,
            controller=self.controller, Kp=gains.Kp, Kd=gains.Kd, Ki=gains.Ki, control_rate=1.0 / self.Ts,
            integration_step=self.Ts / self.substeps,
            gain_starts=gains.starts if isinstance(gains, GainSchedule) else None,
            robot=self.plant.name, record_every=self.record_every, joint_types=joint_types(self.plant),
            backend=backend, q_limits=self.plant.q_limits.copy(), position_limits=self.position_limits, **law)
