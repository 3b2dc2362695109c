"""Closed-loop simulation: a trajectory, a controller at its own sample rate, and the plant.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic
>>> model = rrr_sym.load("rrr")
>>> traj = Quintic([0, 0.3, -0.6], [1.2, 0.8, -0.4], duration=2.0)
>>> result = rrr_sym.simulate.simulate(model, traj, "ctc", Kp=400, Kd=40, duration=3.0)   # doctest: +SKIP

The loop, every controller period ``Ts`` (``t_k = k Ts``)::

    q_m, qd_m = q + noise_q, qd + noise_qd                (measurement)
    tau_k = sat(controller(t_k, q_m, qd_m, q_d(t_k), ...)) (held for Ts: zero-order hold)
    (q, qd) <- RK4 over Ts in `substeps` steps of the plant  qdd = FD_plant(q, qd, tau_k)

The plant and the controller have separate parameter sets: a payload put on
the plant only, or a controller model whose masses are off, shows how
computed-torque control degrades when the model is wrong.

The fast path builds this whole loop (trajectory, controller, plant, RK4,
over all periods) as one CasADi function, compiles it to C once (cached by
the hash of its code) and runs it in one call; without a working C compiler
the same function runs in CasADi's virtual machine (one warning, the same
numbers).  ``backend="python"`` runs the same arithmetic as a Python loop (and
is what a controller of a user's own, a plain callable, runs in);
``integrator="adaptive"`` integrates each period with SciPy's DOP853 at tight
tolerances instead of RK4, as a reference.

The graph is built once per period and once per RK4 step, and repeated by
`_repeat` (nested loops of at most `REPEAT_BASE` calls), so its size and the
time to build and compile it grow with the logarithm of the number of
periods and of sub-steps, not with the number; gains and parameters are
passed to every period as they are, not copied per period.
``record_every = R`` keeps every R-th sample, so a long run holds
``ceil((K + 1) / R)`` rows, and a loop built with ``noise=False`` holds
nothing per period (see `estimate_memory`).
"""
from __future__ import annotations

import hashlib
import math
import os
import pathlib
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi
import numpy as np
from scipy.integrate import solve_ivp

from . import _native
from ._files import json_safe, write_text_atomically
from ._fold import folded_functions
from ._inputs import choice, describe, integer, number, states, vector
from .control import CONTROLLERS, INTEGRAL_CONTROLLERS, REGRESSOR_CONTROLLERS, Adaptation, Gains, GainSchedule, \
    SlidingMode, check_integral, check_sliding_gains, control_law, controller_terms, integrate_error, regressor_law, \
    scheduled_gains
from .model import Model, SingularMassMatrix
from .stability import StabilityWarning, check_gains, check_sliding_rate

__all__ = ["SimulationDiverged", "SimulationResult", "ClosedLoop", "ParameterMap", "simulate", "estimate_memory", "memory_limit",
           "DIVERGENCE_BOUND", "OUTPUTS", "METRIC_OUTPUTS", "SETTLING_TOLERANCE", "CHATTER_WINDOW", "CHATTER_SHARE",
           "CHATTER_FLOOR",
           "main"]

#: A joint position beyond this (rad or m), or velocity beyond this (rad/s or m/s), means divergence.
DIVERGENCE_BOUND = 1.0e3

#: The named per-sample outputs of `ClosedLoop.function`, each n x (number of kept samples); the ``adaptive``
#: controller's loop has one more, `ADAPTIVE_OUTPUT` (m x kept samples: the adapted entries of pi^).
OUTPUTS = ("q", "qd", "z", "tau", "qdd", "tau_demand", "tau_feedforward")
ADAPTIVE_OUTPUT = "pi_hat"

#: The metrics accumulated over every controller step (kept or not), each of n values per joint:
#: max |e|, sum of e^2, peak |tau|, steps whose demand exceeded tau_max, the last step with
#: |e| > `SETTLING_TOLERANCE` (-1 if none), sum of |tau qd|; e = q_des - q at the step.
METRIC_OUTPUTS = ("max_error", "sum_error2", "peak_tau", "steps_over_limit", "last_unsettled_step", "energy_sum")

#: The band of `SimulationResult.settling_time` (rad or m) the loops accumulate against.
SETTLING_TOLERANCE = 1e-3

#: `SimulationResult.chattering_onset`: a window of this many consecutive sample-to-sample steps...
CHATTER_WINDOW = 40
#: ... in which at least this share are sign changes of the feedback torque (34 of 40) is chattering...
CHATTER_SHARE = 0.85
#: ... each change between two samples above this fraction of the joint's largest demanded torque in the run.
CHATTER_FLOOR = 1e-3

#: Nested loops of the compiled closed loop call at most this many copies of the level below.
REPEAT_BASE = 10

#: Segments of a gain schedule at most (`ClosedLoop`'s ``segments``).
MAX_SEGMENTS = 1000

#: Controller periods of one run at most (CasADi and the C index them with 32-bit-safe counts).
MAX_PERIODS = 2**31 - 1

#: Rows of the Python loop's arrays and the result's (see `estimate_memory`).
_RESULT_ARRAYS = ("q", "qd", "qdd", "tau", "tau_demand", "tau_feedforward", "q_des", "qd_des", "qdd_des")


class SimulationDiverged(RuntimeError):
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


@dataclass(frozen=True)
class SimulationResult:
    """The sampled closed-loop response, one row per kept controller sample.

    Every sample ``t_k = k Ts``, k = 0..K, is kept by default; a loop with
    ``record_every = R`` keeps k = 0, R, 2R, ... below K and always the last
    step K (``ceil(K / R) + 1`` rows, M below).  The metrics (`rms_error`,
    `max_error`, `peak_tau`, `time_over_limit`, `settling_time`, `energy`)
    are of every controller step whatever R: the loops accumulate them step
    by step (``accumulated``); a result with R > 1 and without them refuses
    to compute them from its rows.

    Attributes
    ----------
    t : ndarray, shape (M,)
    q, qd, qdd : ndarray, shape (M, n)
        Plant state at the samples; ``qdd`` is the plant's acceleration right
        after the sample, under the torque then applied.
    tau : ndarray, shape (M, n)
        Torque applied (saturated) from ``t_k`` to ``t_k + Ts``.
    tau_demand : ndarray, shape (M, n)
        What the controller asked for before saturation.
    q_des, qd_des, qdd_des : ndarray, shape (M, n)
        The reference.
    tau_max : ndarray, shape (n,)
        The limits applied (inf with limits off).
    tau_feedforward : ndarray, shape (M, n)
        The controller's torque with zero gains (its feedforward), so that
        ``tau_demand - tau_feedforward`` is the feedback effort.
    settling_tolerance : float
        The band of `settling_time` (rad or m).
    info : dict
        What was run: controller, gains, rates, robot, ``record_every``, ``joint_types``.
    accumulated : dict or None
        The metrics' sums over every step: the arrays of `METRIC_OUTPUTS`
        (shape (n,)), ``steps`` (K + 1), ``Ts`` (s) and the
        ``settling_tolerance`` they were counted against; None to compute
        the metrics from the rows (a result of every step).
    pi_hat : ndarray, shape (M, m), or None
        The ``adaptive`` controller's estimate of its adapted parameters
        used at each kept sample (the first row: the controller model's);
        None for the other controllers.
    pi_hat_names : tuple of str, or None
        The names of the m columns of ``pi_hat`` (`rrr_sym.Model.dynamic_parameter_names`).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    tau_demand: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    tau_max: np.ndarray
    tau_feedforward: np.ndarray = None
    settling_tolerance: float = SETTLING_TOLERANCE
    info: dict = field(default_factory=dict)
    accumulated: dict = None
    pi_hat: np.ndarray = None
    pi_hat_names: tuple = None

    def _of_every_step(self, key):
        """An accumulated metric of every step (see `accumulated`), or None to compute it from the rows.

        Rows that are not every step (``record_every`` > 1) cannot give the
        metrics, so without ``accumulated`` they are refused, not computed.
        """
        acc = self.accumulated
        # the settling step was counted against one tolerance: another one needs the rows
        if acc is not None and (key != "last_unsettled_step"
                                or float(self.settling_tolerance) == acc["settling_tolerance"]):
            return acc[key]
        if int(self.info.get("record_every", 1)) > 1:
            why = ("the metrics accumulated by the loop are for settling_tolerance = "
                   f"{acc['settling_tolerance']:g}" if acc is not None else "the loop's accumulated metrics are missing")
            raise ValueError(f"record_every = {self.info['record_every']}: the rows kept are not every step and "
                             f"{why}, so this metric cannot be computed from them; run with record_every = 1")
        return None

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``q_des - q``, shape (M, n)."""
        return self.q_des - self.q

    @property
    def sliding_variable(self) -> np.ndarray:
        """``s = qd - qd_des - Lambda (q_des - q)``, ``Lambda = Kp / Kd`` (0 where Kd = 0), shape (M, n).

        The sliding variable of the ``adaptive`` and ``smc`` controllers
        (`rrr_sym.control.sliding_variables`), of the plant's state (not the measured one).
        """
        Kp, Kd = (np.asarray(self.info[key], dtype=float) for key in ("Kp", "Kd"))
        if Kp.ndim == 2:   # a gain schedule: each sample's segment
            segment = np.searchsorted(np.asarray(self.info["gain_starts"]), self.t + 1e-9 * self.dt, side="right") - 1
            Kp, Kd = Kp[segment], Kd[segment]
        lam = np.divide(Kp, Kd, out=np.zeros_like(Kp), where=Kd > 0)
        return self.qd - self.qd_des - lam * self.error

    @property
    def dt(self) -> float:
        """Spacing of the kept samples (s): ``Ts``, or ``R Ts`` with ``record_every = R``."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    @property
    def rms_error(self) -> np.ndarray:
        """RMS of the tracking error over every controller step, per joint."""
        total = self._of_every_step("sum_error2")
        if total is not None:
            return np.sqrt(total / self._of_every_step("steps"))
        return np.sqrt(np.mean(self.error**2, axis=0))

    @property
    def max_error(self) -> np.ndarray:
        """Largest ``|error|`` over every controller step, per joint."""
        value = self._of_every_step("max_error")
        return value.copy() if value is not None else np.abs(self.error).max(axis=0)

    @property
    def final_error(self) -> np.ndarray:
        """The error at the last step (the last row is always the last step)."""
        return self.error[-1].copy()

    @property
    def peak_tau(self) -> np.ndarray:
        """Largest ``|tau|`` applied over every controller step, per joint."""
        value = self._of_every_step("peak_tau")
        return value.copy() if value is not None else np.abs(self.tau).max(axis=0)

    @property
    def time_over_limit(self) -> np.ndarray:
        """Time (s) each joint's demanded torque exceeded its limit (and was saturated)."""
        count = self._of_every_step("steps_over_limit")
        if count is not None:
            return count * self._of_every_step("Ts")
        return (np.abs(self.tau_demand) > self.tau_max).sum(axis=0) * self.dt

    @property
    def settling_time(self) -> np.ndarray:
        """First time after which ``|error|`` stays within ``settling_tolerance`` (rad or m); nan if never."""
        last = self._of_every_step("last_unsettled_step")
        if last is not None:
            steps, Ts = self._of_every_step("steps"), self._of_every_step("Ts")
            return np.where(last < 0, 0.0, np.where(last + 1 < steps, (last + 1) * Ts, np.nan))
        inside = np.abs(self.error) <= self.settling_tolerance
        out = np.full(self.error.shape[1], np.nan)
        for j in range(out.size):
            outside = np.flatnonzero(~inside[:, j])
            if outside.size == 0:
                out[j] = self.t[0]
            elif outside[-1] + 1 < len(self.t):
                out[j] = self.t[outside[-1] + 1]
        return out

    @property
    def energy(self) -> float:
        """Actuator energy ``integral of sum_i |tau_i qd_i| dt`` (J), by the rectangle rule over every step."""
        total = self._of_every_step("energy_sum")
        if total is not None:
            return float(np.sum(total) * self._of_every_step("Ts"))
        return float(np.sum(np.abs(self.tau * self.qd)) * self.dt)

    @property
    def chattering_onset(self) -> np.ndarray:
        """Where sample-rate chattering begins (s), per joint, shape (n,); nan where the loop does not chatter.

        Chattering is the feedback torque ``f = tau_demand - tau_feedforward``
        changing sign at nearly every controller sample: in a window of
        `CHATTER_WINDOW` (40) consecutive steps, at least `CHATTER_SHARE`
        (85 %) are sign changes between two samples whose ``|f|`` is above
        `CHATTER_FLOOR` (1e-3) times the joint's largest ``|tau_demand|`` in
        the run (a numerically zero torque is not chattering).  A window, not
        a run of consecutive changes: an unstable loop far beyond its bound
        alternates with an occasional ``++`` (a saturated torque, a mode of
        another joint).  The onset is the time of the sample that starts the
        first sign change of the first such window.  A smooth oscillation
        changes sign twice per period of many samples, and white measurement
        noise about half the time (34 or more of 40 by chance: about 1 in
        200 000 windows); neither counts.

        Raises
        ------
        ValueError
            The rows are not every controller sample (``record_every`` > 1):
            sign changes between samples that were dropped cannot be seen.
        """
        if int(self.info.get("record_every", 1)) > 1:
            raise ValueError(f"record_every = {self.info['record_every']}: chattering_onset needs every controller "
                             "sample (sign changes between dropped samples cannot be seen); run with record_every = 1")
        feedforward = 0.0 if self.tau_feedforward is None else self.tau_feedforward
        f = self.tau_demand - feedforward
        scale = np.abs(self.tau_demand).max(axis=0) if len(f) else np.zeros(f.shape[1])
        big = np.abs(f) > CHATTER_FLOOR * scale
        flips = (np.sign(f[1:]) * np.sign(f[:-1]) < 0) & big[1:] & big[:-1]   # row k: from sample k to k + 1
        out = np.full(f.shape[1], np.nan)
        if len(flips) < CHATTER_WINDOW:
            return out
        counts = np.cumsum(np.vstack([np.zeros((1, f.shape[1])), flips]), axis=0)
        # row k: steps k .. k + WINDOW - 1
        full = counts[CHATTER_WINDOW:] - counts[:-CHATTER_WINDOW] >= math.ceil(CHATTER_SHARE * CHATTER_WINDOW - 1e-9)
        for j in range(f.shape[1]):
            hits = np.flatnonzero(full[:, j])
            if hits.size:
                start = hits[0]
                out[j] = self.t[start + int(np.argmax(flips[start:start + CHATTER_WINDOW, j]))]
        return out

    def metrics(self) -> dict:
        """The metrics as plain lists and floats, valid JSON (a NaN or infinity is None).

        ``chattering_onset`` is None for a joint that does not chatter, and
        for every joint with ``record_every`` > 1 (``chattering_checked``
        says whether it was looked for: see `chattering_onset`).
        """
        checked = int(self.info.get("record_every", 1)) <= 1
        return json_safe({
            "chattering_onset": self.chattering_onset if checked else [None] * self.q.shape[1],
            "chattering_checked": checked,
            "rms_error": self.rms_error,
            "max_error": self.max_error,
            "final_error": self.final_error,
            "peak_tau": self.peak_tau,
            "time_over_limit": self.time_over_limit,
            "settling_time": self.settling_time,
            "settling_tolerance": float(self.settling_tolerance),
            "energy": self.energy,
        })

    # -- export ------------------------------------------------------------------------
    #: The columns of `to_csv` (one per joint each, after ``t``) and their quantities (`rrr_sym.units.QUANTITIES`),
    #: and the arrays of `to_npz`.
    CSV_COLUMNS = {"q": "position", "qd": "velocity", "qdd": "acceleration", "tau": "effort", "tau_demand": "effort",
                   "q_des": "position", "qd_des": "velocity", "qdd_des": "acceleration", "error": "position"}
    NPZ_KEYS = ("t", "q", "qd", "qdd", "tau", "tau_demand", "q_des", "qd_des", "qdd_des", "error")

    def to_csv(self, path, units=None) -> pathlib.Path:
        """Write the samples as CSV, atomically (a temporary file renamed into place).

        A header ``t [s], q1 [deg], ..., tau3 [N], ...`` (the columns of
        `CSV_COLUMNS`, one per joint each, with their units) and one row per
        sample, values as ``repr(float)`` (SI values read back exactly).

        Parameters
        ----------
        path : str or os.PathLike
            The file; its folder must exist.
        units : rrr_sym.units.JointUnits or {"deg", "rad"}, optional
            The units of the columns: a `JointUnits`, or the unit of the
            revolute joints (the result's ``info["joint_types"]`` give the
            types); default SI (rad, rad/s, rad/s², N m for revolute joints;
            m, m/s, m/s², N for prismatic ones), named in the header too.

        Returns
        -------
        pathlib.Path

        Raises
        ------
        ValueError
            ``units`` neither a `JointUnits` nor "deg"/"rad", or one for another number of joints.
        """
        from .units import as_joint_units

        path = pathlib.Path(path)
        n = self.q.shape[1]
        units = as_joint_units("rad" if units is None else units, self, n)
        header = ["t [s]"] + [units.column(key, quantity, j) for key, quantity in self.CSV_COLUMNS.items()
                              for j in range(n)]
        table = np.hstack([self.t[:, None]] + [units.show(quantity, getattr(self, key))
                                               for key, quantity in self.CSV_COLUMNS.items()])
        lines = [",".join(header)] + [",".join(repr(x) for x in row) for row in table.tolist()]
        write_text_atomically(path, "\n".join(lines) + "\n")
        return path

    #: The format name `to_npz` stores under ``format`` and `from_npz` requires.
    NPZ_FORMAT = "rrr_sym.SimulationResult"
    #: The version of that format: `from_npz` refuses others.
    NPZ_VERSION = 1

    def to_npz(self, path) -> pathlib.Path:
        """Write the result to an uncompressed ``.npz`` (``numpy.load``), atomically; `from_npz` reads it back.

        The file holds the arrays of `NPZ_KEYS` (one row per sample; ``error``
        is ``q_des - q``, for readers without this package), and what
        `from_npz` needs to rebuild the result: ``tau_max`` (n,),
        ``tau_feedforward`` (M, n; absent if the result has none),
        ``settling_tolerance`` (a scalar), ``info`` (the dict as a JSON
        string), ``accumulated_<name>`` for each entry of `accumulated` (absent
        if None), ``pi_hat`` and ``pi_hat_names`` (absent if None), and
        ``format`` / ``format_version`` (`NPZ_FORMAT`, `NPZ_VERSION`). Every value is a plain array: the file loads with
        ``allow_pickle=False``.

        Parameters
        ----------
        path : str or os.PathLike
            The file, used as given (NumPy's habit of appending ``.npz`` is not followed); its folder must exist.

        Returns
        -------
        pathlib.Path
        """
        import json

        path = pathlib.Path(path)
        arrays = {key: np.asarray(getattr(self, key)) for key in self.NPZ_KEYS}
        arrays["tau_max"] = np.asarray(self.tau_max, dtype=float)
        if self.tau_feedforward is not None:
            arrays["tau_feedforward"] = np.asarray(self.tau_feedforward, dtype=float)
        arrays["settling_tolerance"] = np.asarray(float(self.settling_tolerance))
        arrays["info"] = np.asarray(json.dumps(json_safe(self.info or {}), sort_keys=True))
        for key, value in (self.accumulated or {}).items():
            arrays[f"accumulated_{key}"] = np.asarray(value)
        if self.pi_hat is not None:
            arrays["pi_hat"] = np.asarray(self.pi_hat, dtype=float)
            arrays["pi_hat_names"] = np.asarray(list(self.pi_hat_names), dtype=str)
        arrays["format"] = np.asarray(self.NPZ_FORMAT)
        arrays["format_version"] = np.asarray(self.NPZ_VERSION)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        return path

    @classmethod
    def from_npz(cls, path) -> "SimulationResult":
        """The result `to_npz` wrote to ``path``.

        Parameters
        ----------
        path : str or os.PathLike
            A file written by `to_npz`.

        Returns
        -------
        SimulationResult
            Equal to the one written: the same arrays, limits, info and
            accumulated metrics (so the same `metrics`).

        Raises
        ------
        ValueError
            The file is missing, not an ``.npz``, not one `to_npz` wrote (no
            ``format``, or another format or version), or lacks an array.
        """
        import json
        import zipfile

        path = pathlib.Path(path)
        if not path.is_file():
            raise ValueError(f"{path}: no such file (expected a results.npz written by SimulationResult.to_npz)")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ValueError(f"{path}: not a NumPy .npz file of a simulation result ({exc})") from None
        fmt = arrays.get("format")
        if fmt is None or fmt.shape != () or str(fmt) != cls.NPZ_FORMAT:
            raise ValueError(f"{path}: not a simulation result written by SimulationResult.to_npz (its 'format' "
                             f"is {'missing' if fmt is None else repr(fmt.tolist())}, expected "
                             f"{cls.NPZ_FORMAT!r}); write it again with this version of rrr_sym")
        version = arrays.get("format_version")
        if version is None or version.shape != () or int(version) != cls.NPZ_VERSION:
            raise ValueError(f"{path}: format version {None if version is None else version.tolist()}, "
                             f"expected {cls.NPZ_VERSION}")
        needed = [k for k in cls.NPZ_KEYS if k != "error"] + ["tau_max", "settling_tolerance", "info"]
        missing = [k for k in needed if k not in arrays]
        if missing:
            raise ValueError(f"{path}: the result is incomplete: no {', '.join(missing)}")
        try:
            info = json.loads(str(arrays["info"]))
        except ValueError as exc:
            raise ValueError(f"{path}: 'info' is not valid JSON ({exc})") from None
        if not isinstance(info, dict):
            raise ValueError(f"{path}: 'info' is not a JSON object")
        accumulated = {key.removeprefix("accumulated_"): value for key, value in arrays.items()
                       if key.startswith("accumulated_")}
        for key, value in accumulated.items():
            if value.shape == ():
                accumulated[key] = value.item()
        fields = {key: arrays[key] for key in cls.NPZ_KEYS if key != "error"}
        n = fields["q"].shape[1] if fields["q"].ndim == 2 else None
        bad = [k for k, v in fields.items() if k != "t" and (v.ndim != 2 or v.shape != fields["q"].shape)]
        if fields["t"].ndim != 1 or n is None or bad or fields["t"].shape[0] != fields["q"].shape[0] \
                or arrays["tau_max"].shape != (n,):
            raise ValueError(f"{path}: the arrays' shapes do not agree (t {fields['t'].shape}, q "
                             f"{fields['q'].shape}, tau_max {arrays['tau_max'].shape}"
                             + (f", {', '.join(f'{k} {fields[k].shape}' for k in bad)})" if bad else ")"))
        pi_hat, pi_names = arrays.get("pi_hat"), arrays.get("pi_hat_names")
        if (pi_hat is None) != (pi_names is None) or (pi_hat is not None and (
                pi_hat.ndim != 2 or pi_hat.shape[0] != fields["t"].shape[0] or pi_names.shape != (pi_hat.shape[1],))):
            raise ValueError(f"{path}: pi_hat {None if pi_hat is None else pi_hat.shape} and pi_hat_names "
                             f"{None if pi_names is None else pi_names.shape} do not agree with t {fields['t'].shape}")
        return cls(**fields, tau_max=arrays["tau_max"], tau_feedforward=arrays.get("tau_feedforward"),
                   settling_tolerance=float(arrays["settling_tolerance"]), info=info,
                   accumulated=accumulated or None, pi_hat=pi_hat,
                   pi_hat_names=None if pi_names is None else tuple(str(x) for x in pi_names))

    def plot(self, name=None, model=None, units="deg"):
        """One figure by name (see `rrr_sym.plots.FIGURES`), or all of them.

        Parameters
        ----------
        name : str, optional
            The figure; default every figure (``path3d`` only when ``model`` is given).
        model : rrr_sym.Model, optional
            Needed by ``path3d`` (tool positions).
        units : JointUnits or {"deg", "rad"}
            How each joint is shown (`rrr_sym.units.JointUnits`; revolute joints in degrees by default).

        Returns
        -------
        matplotlib.figure.Figure, or dict of name to Figure for all.
        """
        from . import plots

        if name is not None:
            return plots.figure(name, self, model, units)
        names = plots.FIGURES + (plots.ADAPTIVE_FIGURES if self.pi_hat is not None else ())
        return {key: plots.figure(key, self, model, units) for key in names if key != "path3d" or model is not None}


def rk4_step(fd, q, qd, tau, h):
    """One classical Runge-Kutta step of ``q'' = fd(q, q', tau)`` with ``tau`` held; NumPy or CasADi types."""
    a1 = fd(q, qd, tau)
    v2 = qd + 0.5 * h * a1
    a2 = fd(q + 0.5 * h * qd, v2, tau)
    v3 = qd + 0.5 * h * a2
    a3 = fd(q + 0.5 * h * v2, v3, tau)
    v4 = qd + h * a3
    a4 = fd(q + h * v3, v4, tau)
    return q + h / 6.0 * (qd + 2 * v2 + 2 * v3 + v4), qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)


def _periods(duration, control_rate, dt):
    """``(Ts, substeps, K)`` of a run, the arguments checked."""
    duration = number(duration, "duration", lo=0, lo_open=True, unit="s")
    control_rate = number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    Ts = 1.0 / control_rate
    dt = Ts if dt is None else number(dt, "dt", lo=0, lo_open=True, unit="s")
    substeps = Ts / dt
    if dt > Ts * (1 + 1e-9) or abs(substeps - round(substeps)) > 1e-6 * substeps:
        raise ValueError(
            f"dt = {dt:g} s must divide the controller period 1/control_rate = {Ts:g} s into whole steps"
        )
    K = round(duration / Ts)
    if K < 1:
        raise ValueError(f"duration: {duration:g} s is shorter than one controller period ({Ts:g} s)")
    if K >= MAX_PERIODS:
        raise ValueError(f"duration: {duration:g} s at control_rate = {control_rate:g} Hz is {K:.3g} controller "
                         f"periods, more than the {MAX_PERIODS:.3g} a run can index; shorten it or lower control_rate")
    return Ts, int(round(substeps)), int(K)


def _kept(K: int, record_every: int) -> int:
    """How many of the samples k = 0..K ``record_every`` keeps (k = 0, R, 2R, ... below K, and K)."""
    return -(-K // record_every) + 1


def _kept_steps(K: int, record_every: int) -> np.ndarray:
    """The controller steps k of the kept samples, in order (see `_kept`)."""
    return np.append(np.arange(0, K, record_every), K)


def _state_size(n: int, accumulate: bool, adapted: int = 0) -> int:
    """Length of the compiled loop's state ``(q, qd, z, k, diverged_step, diverged_state[, metrics][, pi_hat])``."""
    return 5 * n + 2 + (len(METRIC_OUTPUTS) * n if accumulate else 0) + adapted


def _metrics_start(n: int) -> np.ndarray:
    """The accumulators of `METRIC_OUTPUTS` before the first step."""
    start = np.zeros((len(METRIC_OUTPUTS), n))
    start[METRIC_OUTPUTS.index("last_unsettled_step")] = -1
    return start.ravel()


class _Metrics:
    """`METRIC_OUTPUTS` accumulated step by step in NumPy (the Python loop's copy of the compiled loop's)."""

    def __init__(self, n, tau_max):
        self.values = dict(zip(METRIC_OUTPUTS, _metrics_start(n).reshape(len(METRIC_OUTPUTS), n).copy()))
        self.tau_max = tau_max

    def add(self, k, e, tau, demand, qd):
        v = self.values
        v["max_error"] = np.fmax(v["max_error"], np.abs(e))
        v["sum_error2"] = v["sum_error2"] + e**2
        v["peak_tau"] = np.fmax(v["peak_tau"], np.abs(tau))
        v["steps_over_limit"] = v["steps_over_limit"] + (np.abs(demand) > self.tau_max)
        v["last_unsettled_step"] = np.where(np.abs(e) <= SETTLING_TOLERANCE, v["last_unsettled_step"], k)
        v["energy_sum"] = v["energy_sum"] + np.abs(tau * qd)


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
        the input of each nested loop).  The coefficients are measured with
        ``ClosedLoop.function.sz_w()`` and rounded up.
    """
    n = integer(n, "n", lo=1)
    _, _, K = _periods(duration, control_rate, None)
    M = _kept(K, integer(record_every, "record_every", lo=1))
    adapted = integer(adapted, "adapted", lo=0)
    per_row = 1 + (len(_RESULT_ARRAYS) + 1) * n + (3 * len(OUTPUTS) + 1) * n + 4 * adapted
    per_period = 2 * n + 9 * n if noise else 0
    return 8 * (M * per_row + (K + 1) * per_period)


def _repeat(step: casadi.Function, count: int, name: str, base: int = REPEAT_BASE) -> casadi.Function:
    """``step`` applied ``count`` times in a row, as nested loops of at most ``base`` calls.

    ``step`` is ``(a, c[, u]) -> (a_next, y_1, ..., y_m)``: ``a`` is carried
    from one call to the next, ``c`` is the same in every call (passed as
    it is, not copied per call, unlike the stacked inputs of CasADi's
    ``mapaccum``), ``u`` (optional) and the ``y_i`` are stacked: the result
    is ``(a_0, c[, U]) -> (a_count, Y_1, ..., Y_m)`` with ``U`` and ``Y_i``
    ``count`` times as wide as ``u`` and ``y_i``.  Its graph has
    O(base log count) calls: building and compiling it hardly depends on count.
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


@dataclass(frozen=True)
class ParameterMap:
    """A model's parameter vector as an affine function of a few loop inputs: ``p = base + matrix @ u``.

    A `ClosedLoop` given a map for its plant or its controller's model takes
    ``u`` as an input (``u_plant``, ``u_controller``) instead of the whole
    vector ``p``, and folds every constant of the map into its code: a study
    that varies the payload and a mass scale runs nearly as fast as a loop
    with every parameter folded, without a compile per value.

    Parameters
    ----------
    base : array-like, shape (P,)
        The parameters at ``u = 0``.
    matrix : array-like, shape (P, m)
        How each parameter moves with each input.
    names : sequence of str, length m
        The inputs' names (for messages).

    Notes
    -----
    A payload ``u_0`` added to the tool's point mass is a column with a 1
    in the ``payload`` row; a relative mass error ``u_1`` of the links is a
    column holding the base values of every link mass and inertia; setting
    a parameter ``k`` to ``u_2`` is ``base[k] = 0`` and a 1 in row ``k``.
    """

    base: np.ndarray
    matrix: np.ndarray
    names: tuple

    def __post_init__(self):
        base = np.array(vector(self.base, np.size(self.base), "ParameterMap: base"), dtype=float)
        names = tuple(self.names) if not isinstance(self.names, str) else (self.names,)
        if not all(isinstance(name, str) and name for name in names):
            raise ValueError(f"ParameterMap: names: expected non-empty strings, got {describe(self.names)}")
        matrix = np.array(self.matrix, dtype=float).reshape(len(base), -1) if np.size(self.matrix) or not names \
            else np.zeros((len(base), 0))
        if matrix.shape != (len(base), len(names)) or not np.all(np.isfinite(matrix)):
            raise ValueError(f"ParameterMap: matrix: expected finite numbers of shape ({len(base)}, {len(names)}) "
                             f"(a column per name), got shape {np.shape(self.matrix)}")
        for attribute, value in (("base", base), ("matrix", matrix), ("names", names)):
            object.__setattr__(self, attribute, value)
        base.flags.writeable = matrix.flags.writeable = False

    def __call__(self, u) -> np.ndarray:
        """The parameter vector at ``u``, shape (P,).

        Parameters
        ----------
        u : array-like, shape (m,)
        """
        return self.base + self.matrix @ vector(u, len(self.names), "u")

    def expression(self, u):
        """The parameter vector at a CasADi ``u``, the map's constants folded in.

        Parameters
        ----------
        u : casadi.SX or casadi.MX, shape (m, 1)
        """
        return casadi.DM(self.base) + casadi.mtimes(casadi.DM(self.matrix), u)


class ClosedLoop:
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
        refused with another controller.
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
    diverged_step, diverged_state[, metrics][, pi_hat])``; ``t_k = k Ts`` is
    computed inside.  The loops of the other controllers carry no pi_hat.
    """

    def __init__(self, plant, controller_model, trajectory, controller="ctc", duration=3.0, control_rate=1000.0,
                 dt=None, limits=True, fold=True, record_every=1, noise=True, max_memory=None, adaptation=None,
                 sliding_mode=None, segments=1, plant_map=None, controller_map=None):
        controller = choice(controller, CONTROLLERS, "controller")
        self.segments = integer(segments, "segments", lo=1, hi=MAX_SEGMENTS)
        if self.segments > 1 and controller == "smc":
            raise ValueError("segments: smc takes constant gains (its boundary layer follows Kd); got "
                             f"{self.segments} segments")
        _check_models(plant, controller_model)
        _check_trajectory(trajectory, plant.n)
        self.Ts, self.substeps, self.K = _periods(duration, control_rate, dt)
        self.adaptation, self.sliding_mode = _law_options(controller, adaptation, sliding_mode)
        self.adapted = self.adaptation.resolve(controller_model) if self.adaptation is not None else None
        self._smc_terms = None if self.sliding_mode is None else \
            self.sliding_mode.reference_terms(controller_model, trajectory, self.K * self.Ts)
        self.outputs = OUTPUTS + ((ADAPTIVE_OUTPUT,) if self.adapted is not None else ())
        self.record_every = integer(record_every, "record_every", lo=1)
        if not isinstance(noise, (bool, np.bool_)):
            raise ValueError(f"noise: expected True or False, got {noise!r}")
        self.noise = bool(noise)
        _check_memory(plant.n, duration, control_rate, self.record_every, self.noise, max_memory,
                      0 if self.adapted is None else len(self.adapted["columns"]))
        self.plant, self.controller_model, self.trajectory = plant, controller_model, trajectory
        if not (fold is True or fold is False or (isinstance(fold, str) and fold == "controller")):
            raise ValueError(f"fold must be True, False or 'controller', got {fold!r}")
        if not isinstance(limits, (bool, np.bool_)):
            raise ValueError(f"limits: expected True or False, got {limits!r}")
        self.controller, self.limits = controller, bool(limits)
        self.maps = {}
        for name, mapped, model in (("plant", plant_map, plant), ("controller", controller_map, controller_model)):
            if mapped is None:
                continue
            if not isinstance(mapped, ParameterMap):
                raise ValueError(f"{name}_map: expected a rrr_sym.simulate.ParameterMap, got {describe(mapped)}")
            if len(mapped.base) != len(model.params):
                raise ValueError(f"{name}_map: expected a map of the {len(model.params)} parameters of "
                                 f"{model.name}, got one of {len(mapped.base)}")
            self.maps[name] = mapped
        self._moved = {name: _moved_parameters(model, self.maps[name]) for name, model in
                       (("plant", plant), ("controller", controller_model)) if name in self.maps}
        self.fold_plant = fold is True and "plant" not in self.maps
        self.fold_controller = fold in (True, "controller") and "controller" not in self.maps
        self.n = n = plant.n
        self.tau_max = plant.tau_max.copy() if limits else np.full(n, np.inf)
        self.rows = _kept(self.K, self.record_every)
        # keeping every sample, the metrics come from the samples themselves: the loop accumulates them only
        # when it drops samples, so the common case pays nothing for them
        self.metric_outputs = METRIC_OUTPUTS if self.record_every > 1 else ()
        self.period, self.advance = self._period_functions()
        self.function = self._loop_function()
        self._lib_function = None
        self._vm_reason = None
        self._checked = set()  # (model, q0, p) whose mass matrix _check_mass_matrices found regular
        self.t = _kept_steps(self.K, self.record_every) * self.Ts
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

    def _law_symbols(self):
        """The constant inputs of the adaptive and sliding-mode laws, after the parameters: names and sizes."""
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
        if self.adapted is not None:
            return {"gamma": self.adapted["gamma"]}
        if self.sliding_mode is not None:
            K, phi = self.sliding_mode.resolve(self.controller_model, self.trajectory, self.K * self.Ts, self.Ts,
                                               gains.Kd, terms=self._smc_terms)
            return {"smc_gain": K, "boundary_layer": phi}
        return {}

    def _period_functions(self):
        """One period ``(s, c, noise) -> (s_next, q, qd, z, tau, qdd, tau_demand, tau_feedforward)`` and the
        same without the samples ``(s, c, noise) -> s_next`` (the periods that are not kept)."""
        n, Ts, K = self.n, self.Ts, self.K
        accumulate = bool(self.metric_outputs)
        m = 0 if self.adapted is None else len(self.adapted["columns"])
        s = casadi.SX.sym("s", _state_size(n, accumulate, m))
        q, qd, z, k, bad_step = s[:n], s[n:2 * n], s[2 * n:3 * n], s[3 * n], s[3 * n + 1]
        bad_state = s[3 * n + 2:5 * n + 2]
        S = self.segments
        gains = casadi.SX.sym("gains", (2 * S + 1) * n)
        Kp, Kd, Ki = gains[:S * n], gains[S * n:2 * S * n], gains[2 * S * n:]
        params = {name: casadi.SX.sym(name, size) for name, size in self._parameter_symbols()}
        p_values = self._parameter_values(params)
        law = {name: casadi.SX.sym(name, size) for name, size in self._law_symbols()}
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
        pi_a = s[s.shape[0] - m:]  # the adapted entries of pi^ (none but for adaptive)
        pi_next = casadi.SX(0, 1)
        if self.controller in REGRESSOR_CONTROLLERS:
            p_controller = casadi.DM(self.controller_model.params) if self.fold_controller \
                else p_values["p_controller"]
            demand, feedforward, adapted = regressor_law(
                self.controller, functions, q_m, qd_m, ref, (Kp, Kd, Ki),
                self.controller_model.casadi("dynamic_parameters")(p_controller),
                None if self.adapted is None else {**self.adapted, "pi": pi_a, "gamma": law["gamma"]},
                None if self.sliding_mode is None else (law["smc_gain"], law["boundary_layer"]), Ts)
            pi_next = casadi.SX(0, 1) if adapted is None else adapted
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
        # the metrics of every step, kept or not (METRIC_OUTPUTS; the same arithmetic as _Metrics.add)
        acc_next = casadi.SX(0, 1)
        if accumulate:
            e = ref[0] - q
            max_e, sum_e2, peak, over, unsettled, energy = casadi.vertsplit(
                s[5 * n + 2:5 * n + 2 + len(METRIC_OUTPUTS) * n], n)
            acc_next = casadi.vertcat(
                casadi.fmax(max_e, casadi.fabs(e)), sum_e2 + e**2, casadi.fmax(peak, casadi.fabs(tau)),
                over + (casadi.fabs(demand) > casadi.DM(self.tau_max)),
                casadi.if_else(casadi.fabs(e) <= SETTLING_TOLERANCE, unsettled, casadi.repmat(k, n, 1)),
                energy + casadi.fabs(tau * qd))
        pi_sample = [] if self.adapted is None else [pi_a]
        h = Ts / self.substeps
        if self.substeps == 1:
            q1, qd1 = rk4_step(fd, q, qd, tau, h)
        else:
            # one RK4 step as its own function, repeated: the graph does not grow with the sub-steps
            x = casadi.SX.sym("x", 2 * n)
            plant_inputs = dict(self._parameter_symbols()).get("u_plant" if "plant" in self.maps else "p_plant", 0)
            held = casadi.SX.sym("held", n + plant_inputs)
            if self.fold_plant:
                fd_step = fd_plant
            else:
                p_held = self.maps["plant"].expression(held[n:]) if "plant" in self.maps else held[n:]
                fd_step = lambda q_, qd_, tau_: fd_p(q_, qd_, tau_, p_held)  # noqa: E731
            x1 = casadi.vertcat(*rk4_step(fd_step, x[:n], x[n:], held[:n], h))
            step = casadi.Function("rk4_step", [x, held], [casadi.densify(x1)], ["x", "held"], ["x_next"])
            substeps = _repeat(step, self.substeps, "substeps")
            held_value = tau if self.fold_plant else \
                casadi.vertcat(tau, params["u_plant" if "plant" in self.maps else "p_plant"])
            # SX cannot call the repeated (MX) function: the period becomes an MX function around it
            return self._mx_period(ins, in_names, casadi.vertcat(z_next, k + 1, bad_step_next, bad_state_next,
                                                                 acc_next, pi_next),
                                   casadi.vertcat(q, qd), held_value, substeps,
                                   [q, qd, z, tau, fd(q, qd, tau), demand, feedforward] + pi_sample, self.outputs)
        s_next = casadi.densify(casadi.vertcat(q1, qd1, z_next, k + 1, bad_step_next, bad_state_next, acc_next,
                                               pi_next))
        samples = [casadi.densify(v) for v in [q, qd, z, tau, fd(q, qd, tau), demand, feedforward] + pi_sample]
        period = casadi.Function("period", ins, [s_next] + samples, in_names, ["s_next", *self.outputs])
        advance = casadi.Function("advance", ins, [s_next], in_names, ["s_next"])
        return period, advance

    @staticmethod
    def _mx_period(ins, in_names, rest, x, held, substeps, samples, outputs):
        """The period with the RK4 sub-steps as a call to the repeated step (``substeps > 1``)."""
        symbols = [casadi.MX.sym(name, v.sparsity()) for name, v in zip(in_names, ins)]
        functions = []
        for name, extra in (("period", samples), ("advance", [])):
            # the periods that are not kept need no samples (an SX function computes only what its outputs need)
            control = casadi.Function(f"{name}_control", ins, [casadi.densify(v) for v in [rest, x, held] + extra])
            out = control(*symbols)
            s_next = casadi.vertcat(substeps(out[1], out[2]), out[0])
            functions.append(casadi.Function(name, symbols, [s_next, *out[3:]], in_names,
                                             ["s_next", *outputs[:len(extra)]]))
        return tuple(functions)

    def _block(self, length: int) -> casadi.Function:
        """``length`` periods keeping the first sample: ``(s, c, noise[2n x length]) -> (s_next, samples)``."""
        if length == 1:
            return self.period
        S, C = casadi.MX.sym("s", self.period.sparsity_in(0)), casadi.MX.sym("c", self.period.sparsity_in(1))
        advance = _repeat(self.advance, length - 1, "advance")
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
        names += [name for name, _ in self._parameter_symbols() + self._law_symbols()]
        names += ["starts"] if self.segments > 1 else []
        args = [casadi.MX.sym("q0", n), casadi.MX.sym("qd0", n)]
        args += [casadi.MX.sym("noise", 2 * n, K + 1)] if self.noise else []
        constants = [casadi.MX.sym(name, size) for name, size in (("Kp", n * self.segments), ("Kd", n * self.segments),
                                                                  ("Ki", n))]
        constants += [casadi.MX.sym(name, size) for name, size in self._parameter_symbols() + self._law_symbols()]
        constants += [casadi.MX.sym("starts", self.segments)] if self.segments > 1 else []
        args += constants
        start = _metrics_start(n) if self.metric_outputs else casadi.DM(0, 1)
        pi_start = casadi.DM(0, 1)
        if self.adapted is not None:
            named = self._parameter_values(dict(zip([name for name, _ in self._parameter_symbols()], constants[3:])))
            p_controller = casadi.DM(self.controller_model.params) if named["p_controller"] is None \
                else named["p_controller"]
            pi_start = self.controller_model.casadi("dynamic_parameters")(p_controller)[self.adapted["columns"]]
        s = casadi.vertcat(args[0], args[1], casadi.DM.zeros(n), 0, -1, casadi.DM.zeros(2 * n), start, pi_start)
        c = casadi.vertcat(*constants)
        # samples 0..K-1 in blocks of R keeping the first of each, then sample K on its own: the last row
        # is always the last step, whatever R
        full, partial = divmod(K, R)
        samples = [[] for _ in self.outputs]
        runs = [(count, length) for count, length in ((full, R), (1 if partial else 0, partial)) if count]
        edges = np.cumsum([0] + [count * length for count, length in runs] + [1]).tolist()
        noises = casadi.horzsplit(args[2], edges) if self.noise else [None] * (len(runs) + 1)
        for (count, length), noise in zip(runs, noises):
            blocks = _repeat(self._block(length), count, f"blocks{length}")
            out = blocks(s, c, noise) if self.noise else blocks(s, c)
            s = out[0]
            for i in range(len(self.outputs)):
                samples[i].append(out[1 + i])
        out = self.period(s, c, noises[-1]) if self.noise else self.period(s, c)
        s = out[0]
        for i in range(len(self.outputs)):
            samples[i].append(out[1 + i])
        outputs = [casadi.horzcat(*pieces) for pieces in samples]
        outputs += [s[3 * n + 1], s[3 * n + 2:5 * n + 2]]
        outputs += casadi.vertsplit(s[5 * n + 2:5 * n + 2 + len(METRIC_OUTPUTS) * n], n) if self.metric_outputs else []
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
        names = [name for name, _ in self._law_symbols()]
        if sorted(law or {}) != sorted(names):
            raise ValueError(f"law: this loop takes {', '.join(names) or 'no law inputs'}, got "
                             f"{', '.join(sorted(law or {})) or 'none'}")
        values.update(law or {})
        if (starts is None) != (self.segments == 1):
            raise ValueError(f"starts: this loop has {self.segments} segment(s): give starts exactly when it has more "
                             "than one")
        if starts is not None:
            values["starts"] = starts
        if self.noise:
            values["noise"] = casadi.DM.zeros(2 * self.n, self.K + 1) if noise is None else noise
        elif noise is not None:
            raise ValueError("noise was given, but this loop was built without a noise input (noise=False)")
        for name, value in (("p_plant", p_plant), ("p_controller", p_controller), ("u_plant", u_plant),
                            ("u_controller", u_controller)):
            if name in self.function.name_in():
                if value is None:
                    raise ValueError(f"{name}: this loop takes it as an input (not folded); pass it")
                values[name] = value
            elif value is not None:
                why = "maps" if f"u_{name[2:]}" in self.function.name_in() else "has"
                raise ValueError(f"{name} was given, but this loop {why} those parameters "
                                 f"{'folded in' if why == 'has' else 'by a ParameterMap (give u_' + name[2:] + ')'}")
        return self.function.call(values)

    def _compiled(self):
        if self._lib_function is None:
            f = self.function  # dense already; mapaccum's code is a loop over the periods
            digest = hashlib.sha256(f.serialize().encode()).hexdigest()[:16]
            export = f"{self.plant.name}_closed_loop_{digest}"
            self._lib_function = _native.compile_casadi([(export, f)], f"{self.plant.name}-loop")[export]
        return self._lib_function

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
            Parameter vectors, for the ones the loop takes as inputs (see ``fold``).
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
            raise ValueError("noise was given, but this loop was built without a noise input (noise=False)")
        if noise is None:
            w = np.zeros((K + 1, 2 * n)) if self.noise else None
        else:
            w, rows = states(noise, 2 * n, "noise")
            if rows != K + 1:
                raise ValueError(f"noise: expected shape ({K + 1}, {2 * n}) (a row per controller sample, q then "
                                 f"qd), got shape {w.shape}")
        args = [q0, qd0] + ([w] if self.noise else []) + [gains.Kp.ravel(), gains.Kd.ravel(), gains.Ki]
        values = {}
        for name, value, folded, model, u in (("p_plant", p_plant, self.fold_plant, self.plant, u_plant),
                                              ("p_controller", p_controller, self.fold_controller,
                                               self.controller_model, u_controller)):
            mapped = self.maps.get(name[2:])
            if mapped is None and u is not None:
                raise ValueError(f"u_{name[2:]} was given, but this loop has no ParameterMap for those parameters")
            if mapped is not None:
                if value is not None:
                    raise ValueError(f"{name} was given, but this loop maps those parameters (a ParameterMap): "
                                     f"give u_{name[2:]}")
                u = np.zeros(len(mapped.names)) if u is None else vector(u, len(mapped.names), f"u_{name[2:]}")
                values[name] = mapped(u)
                key = (name, u.tobytes())
                if key not in self._checked:
                    _check_parameters(model, values[name], f"u_{name[2:]}", mapped.names, u, self._moved[name[2:]])
                    self._remember(key)
                args.append(u)
            elif folded:
                if value is not None:
                    raise ValueError(f"{name} was given, but this loop has those parameters folded in; "
                                     "build it with fold=False (or fold='controller' for p_plant)")
                values[name] = model.params
            else:
                values[name] = model.params if value is None else vector(value, len(model.params), name)
                args.append(values[name])
        law = self.law_values(gains)
        args += [law[name] for name, _ in self._law_symbols()]
        args += [start_samples] if self.segments > 1 else []
        if self.adapted is not None and (p_controller is not None or u_controller is not None):
            self._check_start(values["p_controller"])
        self._check_mass_matrices(q0, values["p_plant"], values["p_controller"])
        if compiled and self._vm_reason is None:
            try:
                function = self._compiled()
            except _native.CompileError as exc:
                self._vm_reason = str(exc)
                _native.warn_fallback(exc, stacklevel=2)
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
            _check_divergence(np.array([step * self.Ts]), state[None, :n], state[None, n:], first_step=step,
                              plant=self.plant, p_plant=values["p_plant"], last_q=last)
        if self.adapted is not None:  # what the estimates would converge to: the plant's parameters
            pi_plant = np.array(self.plant.casadi("dynamic_parameters")(values["p_plant"])).ravel()
            law = law | {"pi_plant": pi_plant[self.adapted["columns"]]}
        return self._result(named, gains, backend, law)

    def _start_samples(self, gains) -> np.ndarray:
        """The sample at which each segment of ``gains`` starts, the gains checked against the loop's segments."""
        n = self.n
        if self.segments == 1 and isinstance(gains, GainSchedule) and gains.segments == 1:
            gains = gains.at(0)
        if self.segments == 1:
            if isinstance(gains, GainSchedule):
                raise ValueError(f"gains: expected a rrr_sym.control.Gains (this loop has constant gains), got a "
                                 f"GainSchedule of {gains.segments} segments")
            if not isinstance(gains, Gains):
                raise ValueError(f"gains: expected a rrr_sym.control.Gains, got {type(gains).__name__}")
        elif not isinstance(gains, GainSchedule) or gains.segments != self.segments:
            got = f"a GainSchedule of {gains.segments} segments" if isinstance(gains, GainSchedule) \
                else type(gains).__name__
            raise ValueError(f"gains: expected a rrr_sym.control.GainSchedule of {self.segments} segments (the "
                             f"loop's), got {got}")
        if gains.Kp.shape[-1] != n:
            raise ValueError(f"gains: expected gains for {n} joints, got {gains.Kp.shape[-1]}")
        if self.segments == 1:
            return np.zeros(1)
        samples = gains.starts / self.Ts
        whole = np.round(samples)
        if np.any(np.abs(samples - whole) > 1e-6 * np.maximum(1.0, whole)) or whole[-1] > self.K:
            raise ValueError(f"gains: starts: expected segment starts on controller samples (multiples of "
                             f"{self.Ts:g} s) within the run's {self.K * self.Ts:g} s, got {gains.starts.tolist()}")
        return whole

    def _check_start(self, p_controller) -> None:
        """Refuse a controller parameter vector whose adapted entries start outside their bounds."""
        pi0 = np.array(self.controller_model.casadi("dynamic_parameters")(p_controller)).ravel()
        for j, k in enumerate(self.adapted["columns"]):
            if not self.adapted["lo"][j] <= pi0[k] <= self.adapted["hi"][j]:
                raise ValueError(f"p_controller: {self.adapted['names'][j]} = {pi0[k]:g} is outside its adaptation "
                                 f"bounds [{self.adapted['lo'][j]:g}, {self.adapted['hi'][j]:g}]")

    def _check_mass_matrices(self, q0, p_plant, p_controller) -> None:
        """`_check_mass_matrix` of the plant (and the controller's model, for ctc) at q0, each state and
        parameter vector once per loop (runs of one loop mostly repeat them)."""
        checks = [(self.plant, p_plant, "plant")]
        if self.controller == "ctc":
            checks.append((self.controller_model, p_controller, "controller_model"))
        for model, p, what in checks:
            key = (what, np.asarray(q0, dtype=float).tobytes(), np.asarray(p, dtype=float).tobytes())
            if key not in self._checked:
                _check_mass_matrix(model, q0, p, what)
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
        from .model import physical_rows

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
                        _check_parameters(model, P[k], f"u_{name}", mapped.names, u_rows[k], self._moved[name])
                    except ValueError as exc:
                        messages[k] = str(exc)
            values[name] = P
        checks = [("plant", self.plant)] + ([("controller", self.controller_model)] if self.controller == "ctc" else [])
        for what, model in checks:
            P = values[what]
            mapped = model.casadi("mass_matrix").map(N, "serial")
            M = np.array(mapped(q0s.T, P.T)).reshape(self.n, N, self.n).transpose(1, 0, 2)
            regular = _regular(M)
            label = "plant" if what == "plant" else "controller_model"
            for k in range(N):
                if regular[k]:
                    self._remember((label, q0s[k].tobytes(), P[k].tobytes()))
                elif messages[k] is None:
                    try:
                        _check_mass_matrix(model, q0s[k], P[k], label)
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
            if _regular(M):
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

    def _result(self, named: dict, gains, backend: str, law: dict) -> SimulationResult:
        if self._reference is None:
            self._reference = tuple(np.asarray(a, dtype=float) for a in self.trajectory.evaluate(self.t))
        q_des, qd_des, qdd_des = (a.copy() for a in self._reference)
        return SimulationResult(
            pi_hat=named.get(ADAPTIVE_OUTPUT), pi_hat_names=None if self.adapted is None else self.adapted["names"],
            t=self.t, q=named["q"], qd=named["qd"], qdd=named["qdd"], tau=named["tau"],
            tau_demand=named["tau_demand"], q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=self.tau_max,
            tau_feedforward=named["tau_feedforward"],
            accumulated=_accumulated({key: named[key] for key in METRIC_OUTPUTS}, self.K, self.Ts)
            if self.metric_outputs else None,
            info={"controller": self.controller, "Kp": gains.Kp.tolist(), "Kd": gains.Kd.tolist(),
                  "Ki": gains.Ki.tolist(), "control_rate": 1.0 / self.Ts, "dt": self.Ts / self.substeps,
                  **({"gain_starts": gains.starts.tolist()} if isinstance(gains, GainSchedule) else {}),
                  "robot": self.plant.name, "record_every": self.record_every,
                  "joint_types": _joint_types(self.plant),
                  "backend": backend} | {name: np.asarray(value).tolist() for name, value in law.items()},
        )


def _moved_parameters(model, mapped: ParameterMap) -> list:
    """The indices of the parameters a map moves, with every inertia component of a link one of them moves (the
    rule on a link's inertia is on its whole tensor)."""
    moved = set(np.flatnonzero(np.any(mapped.matrix != 0, axis=1)).tolist())
    names = model.param_names
    for i in range(1, model.n + 1):
        tensor = [names.index(f"I{i}{ax}") for ax in ("xx", "yy", "zz", "xy", "yz", "xz") if f"I{i}{ax}" in names]
        if moved & set(tensor):
            moved |= set(tensor)
    return sorted(moved)


def _check_parameters(model, p: np.ndarray, what: str, names, u: np.ndarray, moved) -> None:
    """Refuse a mapped parameter vector a robot cannot have (`rrr_sym.model`'s rules on the parameters the map
    moves, ``moved``), naming the inputs."""
    from .model import _check_physical

    try:
        _check_physical({model.param_names[k]: float(p[k]) for k in moved}, model.n)
    except ValueError as exc:
        shown = ", ".join(f"{name}={value:g}" for name, value in zip(names, u))
        raise ValueError(f"{what} ({shown}): {str(exc).removeprefix('with_params: ')}") from None


def _accumulated(values: dict, K: int, Ts: float) -> dict:
    """``SimulationResult.accumulated`` from the loop's `METRIC_OUTPUTS`."""
    out = {key: np.asarray(values[key], dtype=float).ravel().copy() for key in METRIC_OUTPUTS}
    out.update(steps=K + 1, Ts=float(Ts), settling_tolerance=SETTLING_TOLERANCE)
    return out


def _joint_types(model) -> list:
    """``"revolute"``/``"prismatic"`` per joint, from the model's manifest (revolute if it does not say)."""
    joints = getattr(model, "manifest", {}).get("joints", [])
    return [str(j.get("type", "revolute")) for j in joints] if len(joints) == model.n else ["revolute"] * model.n


def _check_divergence(t, q, qd, first_step: int = 0, plant=None, p_plant=None, last_q=None):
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
            _check_mass_matrix(plant, last_q, p_plant, "plant",
                               f"the simulation became non-finite at t = {float(t[step]):.4g} s; at the last "
                               "finite state kept")
        raise SimulationDiverged(float(t[step]), int(step) + first_step, int(joint), what)


def _regular(M: np.ndarray):
    """M finite and positive definite, its smallest eigenvalue above 1e-9 of its largest; for a stack of
    matrices (shape (N, n, n)), an array of N of those."""
    M = np.asarray(M, dtype=float)
    finite = np.isfinite(M).all(axis=(-2, -1))
    safe = np.where(finite[..., None, None], M, 0.0)
    eig = np.linalg.eigvalsh((safe + np.swapaxes(safe, -1, -2)) / 2)
    ok = finite & (eig.min(axis=-1) > 1e-9 * np.maximum(1.0, np.abs(eig).max(axis=-1)))
    return bool(ok) if M.ndim == 2 else ok


def _check_mass_matrix(model, q, p, what: str, where: str = "at the initial state") -> None:
    """Raise `SingularMassMatrix` if ``what``'s M(q) (parameters ``p``) is singular or not positive definite."""
    q = np.asarray(q, dtype=float)
    if not np.isfinite(q).all():
        return
    M = np.array(model.casadi("mass_matrix")(q, p))
    if _regular(M):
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


def _law_options(controller, adaptation, sliding_mode) -> tuple:
    """``(adaptation, sliding_mode)`` for ``controller``: the default for its own, refused for another's."""
    for name, value, cls, own in (("adaptation", adaptation, Adaptation, "adaptive"),
                                  ("sliding_mode", sliding_mode, SlidingMode, "smc")):
        if value is None:
            continue
        if not isinstance(value, cls):
            raise ValueError(f"{name}: expected a rrr_sym.control.{cls.__name__}, got {describe(value)}")
        if controller != own:
            raise ValueError(f"{name}: options of the {own} controller, but the controller is "
                             f"{controller if isinstance(controller, str) else 'a callable'}")
    return ((adaptation or Adaptation()) if controller == "adaptive" else None,
            (sliding_mode or SlidingMode()) if controller == "smc" else None)


def _check_models(plant, controller_model) -> None:
    """The plant and the controller's model: `Model`s of one robot."""
    for name, value in (("plant", plant), ("controller_model", controller_model)):
        if not isinstance(value, Model):
            raise ValueError(f"{name}: expected a rrr_sym.Model (rrr_sym.load), got {describe(value)}")
    if plant.n != controller_model.n or plant.name != controller_model.name:
        raise ValueError(f"controller_model: expected a model of the plant's robot {plant.name!r} "
                         f"({plant.n} joints), got {controller_model.name!r} ({controller_model.n} joints)")


def _check_trajectory(trajectory, n: int) -> None:
    """A trajectory of `rrr_sym.trajectory` (``evaluate``, ``casadi``, ``duration``) for n joints."""
    missing = [a for a in ("evaluate", "casadi") if not callable(getattr(trajectory, a, None))]
    missing += [] if hasattr(trajectory, "duration") else ["duration"]
    if missing:
        raise ValueError(f"trajectory: expected a trajectory of rrr_sym.trajectory for {n} joints (with evaluate, "
                         f"casadi and duration), got {describe(trajectory)} (no {', '.join(missing)})")
    size = getattr(trajectory, "n", None)
    if size is None:
        size = np.size(trajectory.evaluate(0.0)[0])
    if size != n:
        raise ValueError(f"trajectory: expected a trajectory for the model's {n} joints, got one for {size}")


def memory_limit() -> int:
    """The default ``max_memory`` (bytes): 2 GiB or half the machine's memory, whichever is smaller."""
    limit = 2 << 30
    try:
        limit = min(limit, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):
        pass
    return limit


def _check_memory(n, duration, control_rate, record_every, noise, max_memory, adapted=0) -> None:
    """Refuse a run whose `estimate_memory` exceeds ``max_memory`` (bytes; None: `memory_limit`)."""
    limit = memory_limit() if max_memory is None else number(max_memory, "max_memory", lo=0, lo_open=True,
                                                              unit="bytes")
    need = estimate_memory(n, duration, control_rate, record_every, noise=noise, adapted=adapted)
    if need <= limit:
        return
    _, _, K = _periods(duration, control_rate, None)
    ways = []
    if estimate_memory(n, duration, control_rate, K + 1, noise=noise, adapted=adapted) <= limit:
        lo, hi = record_every, K + 1  # the smallest record_every that fits: need falls as it grows
        while hi - lo > 1:
            mid = (lo + hi) // 2
            fits = estimate_memory(n, duration, control_rate, mid, noise=noise, adapted=adapted) <= limit
            lo, hi = (lo, mid) if fits else (mid, hi)
        ways.append(f"keep fewer samples with record_every >= {hi}")
    ways += ["use a shorter duration or a lower control_rate", "raise max_memory"]
    raise ValueError(f"duration: the run of {K + 1:.4g} controller samples would hold about {_size(need)} "
                     f"(estimate_memory), more than max_memory = {_size(limit)}; " + ", or ".join(ways))


def _size(count: float) -> str:
    """Bytes for a message: ``1.5 GiB``, ``12 MiB``, ``800 bytes``."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{count:.0f} bytes"


def simulate(model, trajectory, controller="ctc", Kp=400.0, Kd=40.0, Ki=0.0, duration=None,
             control_rate=1000.0, dt=None, plant=None, controller_model=None, limits=True,
             noise_std=(0.0, 0.0), seed=0, q0=None, qd0=None, integrator="rk4", backend="compiled",
             record_every=1, max_memory=None, adaptation=None, sliding_mode=None, gains=None):
    """Simulate the closed loop and return a `SimulationResult`.

    Parameters
    ----------
    model : rrr_sym.Model
        The nominal arm; it is the plant and the controller's model unless
        ``plant`` or ``controller_model`` replace them.
    trajectory : a trajectory of `rrr_sym.trajectory` (``evaluate``, ``casadi``, ``duration``).
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"} or callable
        A built-in law (see `rrr_sym.control`), or
        ``f(t, q, qd, q_d, qd_d, qdd_d) -> tau`` of the user's own (runs the
        Python loop).
    Kp, Kd, Ki : float or array of shape (n,)
        Gains (>= 0); ``Ki`` is for ``"pid"`` and ``"ctc"`` (``"pdg"`` refuses a nonzero one).
    duration : float, optional
        Simulated time (s); default the trajectory's duration plus 1 s.
    control_rate : float
        Controller sample rate (Hz); the torque is held between samples.
    dt : float, optional
        Integration step, dividing 1/control_rate (default: equal to it).
    plant, controller_model : rrr_sym.Model, optional
        Replace the plant (e.g. ``model.with_params(payload=0.5)``) or the
        controller's model (e.g. ``control.scaled_inertia(model, 1.2)``).
    limits : bool
        Saturate at the plant's ``tau_max``.
    noise_std : (float, float)
        Standard deviation of the measurement noise on q and on qd (>= 0).
    seed : int
        Seed of the noise (>= 0).
    q0, qd0 : array, optional
        Initial state (default: the reference at t = 0).
    integrator : {"rk4", "adaptive"}
        Fixed-step RK4, or SciPy's DOP853 per period (rtol 1e-10) as a reference.
    backend : {"compiled", "casadi", "python"}
        Compiled C closed loop, the same graph in CasADi's virtual machine, or a Python loop.
    record_every : int
        Keep every this many samples, and the last (see `SimulationResult`;
        the metrics are of every step all the same).
    max_memory : float, optional
        Refuse (ValueError, before any work) a run whose `estimate_memory`
        is more bytes than this; default `memory_limit()` (2 GiB or half the
        machine's memory).
    adaptation : rrr_sym.control.Adaptation, optional
        The options of ``"adaptive"`` (default ``Adaptation()``); refused with another controller.
    sliding_mode : rrr_sym.control.SlidingMode, optional
        The options of ``"smc"`` (default ``SlidingMode()``); refused with another controller.
    gains : rrr_sym.control.Gains or rrr_sym.control.GainSchedule, optional
        The gains, in place of ``Kp, Kd, Ki`` (which must then be left at
        their defaults): a schedule's segments must start on controller
        samples; not with ``smc`` or a controller of the user's own.

    Returns
    -------
    SimulationResult
        ``info["stability"]`` lists the messages of the stability check
        (empty if none, and for a controller of the user's own; for
        ``adaptive`` and ``smc``, `rrr_sym.stability.check_sliding_rate`'s).

    Warns
    -----
    rrr_sym.stability.StabilityWarning
        One per joint whose sampled loop, linearised along the reference, is
        unstable at these gains and this rate (`rrr_sym.stability.check_gains`,
        or for ``adaptive`` and ``smc`` `rrr_sym.stability.check_sliding_rate`,
        run before the loop for the built-in controllers; `ClosedLoop.run`
        does not run it, so the tuner's many runs do not pay for it).

    Raises
    ------
    ValueError
        A bad argument (named), or ``"pdg"`` with a nonzero ``Ki``.
    SingularMassMatrix
        The plant's M (or, for ``"ctc"``, the controller model's) is singular
        at the initial state, or at the last finite state of a run that
        became non-finite.
    SimulationDiverged
        The state became non-finite or left `DIVERGENCE_BOUND`.
    """
    if not isinstance(model, Model):
        raise ValueError(f"model: expected a rrr_sym.Model (rrr_sym.load), got {describe(model)}")
    plant = model if plant is None else plant
    controller_model = model if controller_model is None else controller_model
    if not isinstance(plant, Model) or plant.name != model.name or plant.n != model.n:
        got = f"{plant.name!r} ({plant.n} joints)" if isinstance(plant, Model) else describe(plant)
        raise ValueError(f"plant: expected a model of {model.name!r} ({model.n} joints), got {got}")
    _check_models(plant, controller_model)
    n = model.n
    _check_trajectory(trajectory, n)
    if not callable(controller):
        controller = choice(controller, CONTROLLERS, "controller")
    adaptation, sliding_mode = _law_options(controller, adaptation, sliding_mode)
    backend = choice(backend, ("compiled", "casadi", "python"), "backend")
    integrator = choice(integrator, ("rk4", "adaptive"), "integrator")
    if duration is None:
        duration = float(trajectory.t0 + trajectory.duration) + 1.0 if hasattr(trajectory, "t0") \
            else float(trajectory.duration) + 1.0
    if gains is None:
        gains = Gains(*(vector(v, n, name, broadcast=True, lo=0) for v, name in ((Kp, "Kp"), (Kd, "Kd"), (Ki, "Ki"))))
    elif not isinstance(gains, (Gains, GainSchedule)):
        raise ValueError(f"gains: expected a rrr_sym.control.Gains or GainSchedule, got {describe(gains)}")
    elif not all(isinstance(v, float) and v == d for v, d in ((Kp, 400.0), (Kd, 40.0), (Ki, 0.0))):
        raise ValueError("gains: given together with Kp, Kd or Ki; give the gains one way")
    elif gains.Kp.shape[-1] != n:
        raise ValueError(f"gains: expected gains for {n} joints, got {gains.Kp.shape[-1]}")
    if isinstance(gains, GainSchedule) and (callable(controller) or controller == "smc"):
        raise ValueError("gains: a GainSchedule is for the built-in ctc, pdg, pid and adaptive controllers, got "
                         f"{'a controller of your own' if callable(controller) else 'smc'}")
    check_integral(controller, gains.Ki)
    if isinstance(gains, Gains):
        check_sliding_gains(controller, gains)
    Ts, substeps, K = _periods(duration, control_rate, dt)
    record_every = integer(record_every, "record_every", lo=1)
    sigma_q, sigma_qd = vector(noise_std, 2, "noise_std", lo=0)
    seed = integer(seed, "seed", lo=0)
    q0 = None if q0 is None else vector(q0, n, "q0")
    qd0 = None if qd0 is None else vector(qd0, n, "qd0")
    adapted = 0 if adaptation is None else len(adaptation.resolve(controller_model)["columns"])
    _check_memory(n, duration, control_rate, record_every, bool(sigma_q or sigma_qd), max_memory, adapted)
    noise = None
    if sigma_q or sigma_qd:
        rng = np.random.default_rng(seed)
        noise = rng.standard_normal((K + 1, 2 * n)) * np.repeat([sigma_q, sigma_qd], n)
    switching = None  # smc's (K, phi), resolved once for the stability check and the Python loop
    if callable(controller):
        findings = ()
    elif controller in REGRESSOR_CONTROLLERS:
        switching = None if sliding_mode is None else \
            sliding_mode.resolve(controller_model, trajectory, K * Ts, Ts, gains.Kd)
        findings = tuple(check_sliding_rate(plant, trajectory, g, 1.0 / Ts, duration=K * Ts, switching=switching)
                         for g in _segments(gains))
        findings = tuple(dict.fromkeys(f for group in findings for f in group))
    else:
        findings = tuple(_check_schedule(plant, controller_model, trajectory, controller, gains, 1.0 / Ts, K * Ts))
    for finding in findings:
        warnings.warn(StabilityWarning(finding), stacklevel=2)
    if callable(controller) or backend == "python" or integrator == "adaptive":
        result = _python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits,
                              noise, q0, qd0, integrator, record_every, adaptation, switching)
    else:
        loop = ClosedLoop(plant, controller_model, trajectory, controller, duration, control_rate, dt, limits,
                          record_every=record_every, noise=noise is not None, max_memory=max_memory,
                          adaptation=adaptation, sliding_mode=sliding_mode,
                          segments=gains.segments if isinstance(gains, GainSchedule) else 1)
        result = loop.run(gains, q0, qd0, noise, compiled=backend == "compiled")
    result.info["stability"] = list(findings)
    return result


def _segments(gains) -> list:
    """The segments of a `GainSchedule` as `Gains` (a `Gains` is its own one segment)."""
    return [gains.at(j) for j in range(gains.segments)] if isinstance(gains, GainSchedule) else [gains]


def _check_schedule(plant, controller_model, trajectory, controller, gains, control_rate, duration) -> list:
    """The messages of `check_gains` of every segment of the gains along the whole reference, the segment
    named where there are several."""
    segments = _segments(gains)
    return [f"segment {j + 1}: {finding.message}" if len(segments) > 1 else finding.message
            for j, g in enumerate(segments)
            for finding in check_gains(plant, controller_model, trajectory, controller, g, control_rate,
                                       duration=duration)]


def _python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits, noise,
                 q0, qd0, integrator, record_every=1, adaptation=None, switching=None):
    """The same loop in Python: for controllers of the user's own and for the adaptive-step reference."""
    n = plant.n
    tau_max = plant.tau_max if limits else np.full(n, np.inf)
    rows = _kept(K, record_every)
    t_all = np.arange(K + 1) * Ts
    kept = _kept_steps(K, record_every)
    t = kept * Ts
    references = trajectory.evaluate(t_all)
    q = np.array(references[0][0] if q0 is None else q0, dtype=float)
    qd = np.array(references[1][0] if qd0 is None else qd0, dtype=float)
    _check_mass_matrix(plant, q, plant.params, "plant")
    if isinstance(controller, str) and controller == "ctc":
        _check_mass_matrix(controller_model, q, controller_model.params, "controller_model")
    z = np.zeros(n)
    metrics = _Metrics(n, tau_max)
    last_q = q
    law_info, adapted, pi_a, pi_rows = {}, None, None, None
    segments = _segments(gains)
    # each sample's segment of a gain schedule (0 throughout for constant gains)
    starts = np.round(gains.starts / Ts) if isinstance(gains, GainSchedule) else np.zeros(1)
    segment_of = np.searchsorted(starts, np.arange(K + 1), side="right") - 1
    if isinstance(controller, str) and controller in REGRESSOR_CONTROLLERS:
        qs, qds = (casadi.SX.sym(s, n) for s in ("q", "qd"))
        refs = [casadi.SX.sym(s, n) for s in ("q_d", "qd_d", "qdd_d")]
        pi0 = casadi.DM(controller_model.dynamic_parameters())
        switching = None
        if adaptation is not None:
            adapted = adaptation.resolve(controller_model)
            law_info = {"gamma": adapted["gamma"].tolist(),
                        "pi_plant": plant.dynamic_parameters()[adapted["columns"]].tolist()}
            pis = casadi.SX.sym("pi_a", len(adapted["columns"]))
            pi_a = adapted["pi0"][adapted["columns"]].copy()
            pi_rows = np.zeros((rows, len(pi_a)))
        if switching is not None:  # smc's reaching gain and boundary layer (`SlidingMode.resolve`)
            K_s, phi = switching
            law_info = {"smc_gain": K_s.tolist(), "boundary_layer": phi.tolist()}
            switching = (casadi.DM(K_s), casadi.DM(phi))
        law_in = [qs, qds, *refs] + ([pis] if adapted is not None else [])
        law_fs = []
        for segment in segments:
            demand_x, ff_x, next_x = regressor_law(
                controller, controller_terms(controller_model, fold=False), qs, qds, refs,
                tuple(casadi.DM(g) for g in (segment.Kp, segment.Kd, segment.Ki)), pi0,
                None if adapted is None else {**adapted, "pi": pis, "gamma": casadi.DM(adapted["gamma"])}, switching,
                Ts)
            law_fs.append(casadi.Function("law", law_in, [demand_x, ff_x] + ([next_x] if adapted is not None else [])))

        def demand_of(k, qm, qdm, ref):
            nonlocal pi_a
            out = law_fs[segment_of[k]](qm, qdm, *ref, *([pi_a] if adapted is not None else []))
            if adapted is not None:
                pi_a = np.array(out[2]).ravel()  # the next sample's
            return np.array(out[0]).ravel(), np.array(out[1]).ravel()
    elif isinstance(controller, str):
        qs, qds, zs = (casadi.SX.sym(s, n) for s in ("q", "qd", "z"))
        refs = [casadi.SX.sym(s, n) for s in ("q_d", "qd_d", "qdd_d")]
        zero = tuple(casadi.DM.zeros(n) for _ in range(3))
        feedforward = control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs, zero)
        law_fs = [casadi.Function("law", [qs, qds, zs, *refs], [
            control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs,
                        tuple(casadi.DM(g) for g in (segment.Kp, segment.Kd, segment.Ki))), feedforward])
            for segment in segments]

        def demand_of(k, qm, qdm, ref):
            tau, ff = law_fs[segment_of[k]](qm, qdm, z, *ref)
            return np.array(tau).ravel(), np.array(ff).ravel()
    else:
        def demand_of(k, qm, qdm, ref):
            tau = np.asarray(controller(t_all[k], qm, qdm, *ref), dtype=float).reshape(n)
            return tau, np.zeros(n)
    out = {key: np.zeros((rows, n)) for key in ("q", "qd", "qdd", "tau", "demand", "ff")}
    h = Ts / substeps
    fd = plant.forward_dynamics
    row = 0
    for k in range(K + 1):
        _check_divergence(t_all[k:k + 1], q[None], qd[None], first_step=k, plant=plant, p_plant=plant.params,
                          last_q=last_q)
        last_q = q
        ref = [r[k] for r in references]
        qm, qdm = (q, qd) if noise is None else (q + noise[k, :n], qd + noise[k, n:])
        pi_used = pi_a  # the estimate of this sample (adaptive), before demand_of moves it on
        demand, ff = demand_of(k, qm, qdm, ref)
        tau = np.clip(demand, -tau_max, tau_max)
        metrics.add(k, ref[0] - q, tau, demand, qd)
        if k == kept[row]:
            out["q"][row], out["qd"][row], out["tau"][row], out["demand"][row] = q, qd, tau, demand
            out["ff"][row], out["qdd"][row] = ff, fd(q, qd, tau)
            if pi_rows is not None:
                pi_rows[row] = pi_used
            row += 1
        if isinstance(controller, str) and controller in INTEGRAL_CONTROLLERS:
            z = integrate_error(z, ref[0] - qm, demand, tau, Ts)
        if k == K:
            break  # the state after the last sample is not part of the result
        if integrator == "rk4":
            for _ in range(substeps):
                q, qd = rk4_step(fd, q, qd, tau, h)
        else:
            sol = solve_ivp(lambda _, y: np.concatenate([y[n:], fd(y[:n], y[n:], tau)]), (0.0, Ts),
                            np.concatenate([q, qd]), method="DOP853", rtol=1e-10, atol=1e-12)
            q, qd = sol.y[:n, -1], sol.y[n:, -1]
    q_des, qd_des, qdd_des = (r[kept] for r in references)
    return SimulationResult(
        pi_hat=pi_rows, pi_hat_names=None if adapted is None else adapted["names"],
        t=t, q=out["q"], qd=out["qd"], qdd=out["qdd"], tau=out["tau"], tau_demand=out["demand"],
        q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=tau_max, tau_feedforward=out["ff"],
        accumulated=_accumulated(metrics.values, K, Ts),
        info={"controller": controller if isinstance(controller, str) else "custom", "Kp": gains.Kp.tolist(),
              "Kd": gains.Kd.tolist(), "Ki": gains.Ki.tolist(), "control_rate": 1.0 / Ts, "dt": h,
              **({"gain_starts": gains.starts.tolist()} if isinstance(gains, GainSchedule) else {}),
              "robot": plant.name, "integrator": integrator, "record_every": record_every,
              "joint_types": _joint_types(plant), "backend": "python"} | law_info,
    )


def main(argv=None) -> int:
    """``python -m rrr_sym.simulate``: see ``--help``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    from .cli.simulate import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
