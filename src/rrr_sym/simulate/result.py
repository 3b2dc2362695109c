"""`SimulationResult`: the sampled closed-loop response, its metrics, and its CSV and NPZ files."""
from __future__ import annotations

import json
import math
import pathlib
import warnings
import zipfile
from dataclasses import dataclass

import numpy as np

from .._core.files import json_safe, write_atomically, write_text_atomically
from ..errors import InputError
from ..model.units import as_joint_units
from .metrics import CHATTER_FLOOR, CHATTER_SHARE, CHATTER_WINDOW, METRICS, NUMPY, SETTLING_TOLERANCE, \
    position_excess, position_on_stop

__all__ = ["SimulationResult", "joint_types"]


def _floats(value) -> np.ndarray:
    return np.array(value, dtype=float)


#: How each recorded attribute of `SimulationResult` is stored.
_RECORDED = {"controller": str, "robot": str, "backend": str, "integrator": str, "Kp": _floats, "Kd": _floats,
             "Ki": _floats, "gain_starts": _floats, "control_rate": float, "integration_step": float,
             "record_every": int, "joint_types": tuple, "gamma": _floats, "pi_plant": _floats, "smc_gain": _floats,
             "boundary_layer": _floats, "stability": tuple, "q_limits": _floats, "position_limits": str}


@dataclass(frozen=True, init=False)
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
    info : dict, optional
        Deprecated (a DeprecationWarning; removed in the next release): what
        was run as a dict of the keys of `INFO_KEYS`, in place of the named
        attributes below.  As an attribute, ``info`` is `run_info()`.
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
    controller : str or None
        The controller run (``"custom"`` for one of the user's own).
    robot : str or None
        The plant's robot.
    backend : {"compiled", "casadi", "python"} or None
        Where the loop ran.
    integrator : str or None
        The Python loop's integrator (``"rk4"``, ``"adaptive"``); None for the compiled loop.
    Kp, Kd, Ki : ndarray, shape (n,), or None
        The gains; a gain schedule's ``Kp``, ``Kd`` have shape (S, n), a row per segment.
    gain_starts : ndarray, shape (S,), or None
        A gain schedule's segment starts (s); None for constant gains.
    control_rate : float or None
        The controller sample rate (Hz).
    integration_step : float or None
        The plant's integration step (s; ``dt`` of `rrr_sym.simulate.simulate`).
    record_every : int or None
        The loop kept every this many samples (None: not recorded, every sample).
    joint_types : tuple of str, or None
        ``"revolute"`` or ``"prismatic"`` per joint (None: revolute).
    gamma, pi_plant : ndarray, shape (m,), or None
        The ``adaptive`` controller's adaptation gains (the diagonal of
        Gamma) and the plant's values of the adapted parameters.
    smc_gain, boundary_layer : ndarray, shape (n,), or None
        The ``smc`` controller's reaching gain K and boundary layer phi.
    stability : tuple or None
        The messages of the stability check `rrr_sym.simulate.simulate` ran
        before the loop (empty if none).
    q_limits : ndarray, shape (n, 2), or None
        The plant's joint position limits (SI), which `time_beyond_position_limit`
        and `position_overshoot` measure against (None: not recorded, and those are NaN).
    position_limits : str or None
        How the run treated them (`rrr_sym.simulate.position_limits.POSITION_LIMITS`:
        ``"warn"``, ``"stop"``, end stops in the plant, or ``"ignore"``).

    Notes
    -----
    The attributes from ``controller`` on say what was run; None means not
    recorded (a result built by hand).  `run_info` gives them as one dict,
    the ``info`` of ``summary.json`` and of `to_npz`'s file.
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
    accumulated: dict = None
    pi_hat: np.ndarray = None
    pi_hat_names: tuple = None
    controller: str = None
    robot: str = None
    backend: str = None
    integrator: str = None
    Kp: np.ndarray = None
    Kd: np.ndarray = None
    Ki: np.ndarray = None
    gain_starts: np.ndarray = None
    control_rate: float = None
    integration_step: float = None
    record_every: int = None
    joint_types: tuple = None
    gamma: np.ndarray = None
    pi_plant: np.ndarray = None
    smc_gain: np.ndarray = None
    boundary_layer: np.ndarray = None
    stability: tuple = None
    q_limits: np.ndarray = None
    position_limits: str = None

    #: The keys of `run_info` (and of the deprecated ``info``), and the attribute each stands for.
    INFO_KEYS = {"controller": "controller", "Kp": "Kp", "Kd": "Kd", "Ki": "Ki", "control_rate": "control_rate",
                 "dt": "integration_step", "gain_starts": "gain_starts", "robot": "robot", "integrator": "integrator",
                 "record_every": "record_every", "joint_types": "joint_types", "backend": "backend",
                 "gamma": "gamma", "pi_plant": "pi_plant", "smc_gain": "smc_gain",
                 "boundary_layer": "boundary_layer", "stability": "stability", "q_limits": "q_limits",
                 "position_limits": "position_limits"}

    def __init__(self, t, q, qd, qdd, tau, tau_demand, q_des, qd_des, qdd_des, tau_max, tau_feedforward=None,
                 settling_tolerance=SETTLING_TOLERANCE, info=None, accumulated=None, pi_hat=None, pi_hat_names=None,
                 *, controller=None, robot=None, backend=None, integrator=None, Kp=None, Kd=None, Ki=None,
                 gain_starts=None, control_rate=None, integration_step=None, record_every=None, joint_types=None,
                 gamma=None, pi_plant=None, smc_gain=None, boundary_layer=None, stability=None, q_limits=None,
                 position_limits=None):
        given = dict(t=t, q=q, qd=qd, qdd=qdd, tau=tau, tau_demand=tau_demand, q_des=q_des, qd_des=qd_des,
                     qdd_des=qdd_des, tau_max=tau_max, tau_feedforward=tau_feedforward,
                     settling_tolerance=settling_tolerance, accumulated=accumulated, pi_hat=pi_hat,
                     pi_hat_names=pi_hat_names)
        recorded = dict(controller=controller, robot=robot, backend=backend, integrator=integrator, Kp=Kp, Kd=Kd,
                        Ki=Ki, gain_starts=gain_starts, control_rate=control_rate,
                        integration_step=integration_step, record_every=record_every, joint_types=joint_types,
                        gamma=gamma, pi_plant=pi_plant, smc_gain=smc_gain, boundary_layer=boundary_layer,
                        stability=stability, q_limits=q_limits, position_limits=position_limits)
        if info is not None:
            warnings.warn("SimulationResult(info=...) is deprecated: give what was run as the named attributes "
                          f"({', '.join(recorded)})", DeprecationWarning, stacklevel=2)
            for name, value in self.recorded_attributes(info, "info").items():
                if recorded[name] is None:   # an attribute given as well is kept
                    recorded[name] = value
        given.update({name: None if value is None else _RECORDED[name](value) for name, value in recorded.items()})
        self.__dict__.update(given)   # a frozen dataclass's fields, set once here

    @classmethod
    def recorded_attributes(cls, info: dict, what: str = "info") -> dict:
        """The named attributes a dict of `run_info`'s keys stands for (``dt`` is ``integration_step``).

        Parameters
        ----------
        info : dict
            Keys of `INFO_KEYS`.
        what : str
            How messages name the dict.

        Raises
        ------
        ValueError
            ``info`` not a dict, or a key that is not one of `INFO_KEYS`.
        """
        if not isinstance(info, dict):
            raise InputError(f"{what}: expected a dict, got {type(info).__name__}")
        unknown = sorted(str(key) for key in info if key not in cls.INFO_KEYS)
        if unknown:
            raise InputError(f"{what}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} (expected "
                             f"some of {', '.join(cls.INFO_KEYS)})")
        return {cls.INFO_KEYS[key]: value for key, value in info.items()}

    def run_info(self) -> dict:
        """What was run, as plain lists and numbers: the recorded attributes that are set, by `INFO_KEYS`' keys.

        The ``info`` of ``summary.json`` and of `to_npz`'s file (``dt`` is `integration_step`).
        """
        out = {}
        for key, name in self.INFO_KEYS.items():
            value = getattr(self, name)
            if value is not None:
                out[key] = value.tolist() if isinstance(value, np.ndarray) else \
                    list(value) if isinstance(value, tuple) else value
        return out

    @property
    def info(self) -> dict:
        """Deprecated (a DeprecationWarning; removed in the next release): `run_info()`, a new dict each time."""
        warnings.warn("SimulationResult.info is deprecated: read the named attributes (controller, Kp, "
                      "record_every, joint_types, stability, ...) or run_info()", DeprecationWarning, stacklevel=2)
        return self.run_info()

    @property
    def _every(self) -> int:
        """``record_every``, 1 where it was not recorded."""
        return 1 if self.record_every is None else int(self.record_every)

    def _of_every_step(self, key):
        """An accumulated metric of every step (see `accumulated`), or None to compute it from the rows.

        Rows that are not every step (``record_every`` > 1) cannot give the
        metrics, so without ``accumulated`` they are refused, not computed.
        """
        acc = self.accumulated
        if acc is not None and key not in acc:  # a result written before the loops accumulated this sum
            acc = None
        # the settling step was counted against one tolerance: another one needs the rows
        if acc is not None and (key != "last_unsettled_step"
                                or float(self.settling_tolerance) == acc["settling_tolerance"]):
            return acc[key]
        if self._every > 1:
            why = ("the metrics accumulated by the loop are for settling_tolerance = "
                   f"{acc['settling_tolerance']:g}" if acc is not None else "the loop's accumulated metrics are missing")
            raise InputError(f"record_every = {self.record_every}: the rows kept are not every step and "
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
        if self.Kp is None or self.Kd is None:
            raise InputError("sliding_variable: the result has no gains recorded (Kp, Kd)")
        Kp, Kd = self.Kp, self.Kd
        if Kp.ndim == 2:   # a gain schedule: each sample's segment
            segment = np.searchsorted(self.gain_starts, self.t + 1e-9 * self.dt, side="right") - 1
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

    def _excess(self):
        """How far each kept sample's position is beyond its limits (`position_excess`), shape (M, n); None
        without ``q_limits``."""
        if self.q_limits is None:
            return None
        return position_excess(NUMPY, self.q, self.q_limits)

    def _beyond(self, key: str, from_rows):
        """An accumulated sum of the position limits, else ``from_rows(excess)``; NaN without ``q_limits``."""
        value = self._of_every_step(key)
        if value is not None:
            return np.asarray(value, dtype=float).copy()
        excess = self._excess()
        return np.full(self.q.shape[1], np.nan) if excess is None else from_rows(excess)

    @property
    def time_beyond_position_limit(self) -> np.ndarray:
        """Time (s) each joint's position was beyond its limits (``q_limits``, by more than
        `rrr_sym.model.limits.LIMIT_SLACK`), over every controller step: the steps beyond times Ts; NaN
        without ``q_limits``."""
        if self.accumulated is not None and "steps_beyond_position" in self.accumulated:
            return self.accumulated["steps_beyond_position"] * self.accumulated["Ts"]
        return self._beyond("steps_beyond_position", lambda excess: (excess > 0).sum(axis=0) * self.dt)

    @property
    def position_overshoot(self) -> np.ndarray:
        """The largest distance (rad or m) of each joint's position beyond its limits over every controller
        step; 0 for a joint that stayed within them, NaN without ``q_limits``."""
        return self._beyond("peak_excess", lambda excess: excess.max(axis=0))

    @property
    def first_beyond_position_limit(self) -> np.ndarray:
        """The time (s) of the first controller step at which each joint was beyond its limits; NaN for a
        joint that never was (and without ``q_limits``)."""
        if self.accumulated is not None and "first_beyond_step" in self.accumulated:
            step = np.asarray(self.accumulated["first_beyond_step"], dtype=float)
            return np.where(step < 0, np.nan, step * self.accumulated["Ts"])
        excess = self._excess()
        out = np.full(self.q.shape[1], np.nan)
        if excess is not None:
            for j in np.flatnonzero((excess > 0).any(axis=0)):
                out[j] = self.t[np.argmax(excess[:, j] > 0)]
        return out

    def _on_stop(self):
        """Whether each kept sample rests on an end stop (`position_on_stop`), shape (M, n); None without
        ``q_limits``."""
        if self.q_limits is None:
            return None
        on = position_on_stop(NUMPY, self.q, self.q_limits, self.position_limits == "stop")
        return np.broadcast_to(np.asarray(on) > 0, self.q.shape)

    @property
    def time_on_end_stop(self) -> np.ndarray:
        """Time (s) each joint rested on an end stop at its limits (``position_limits="stop"``), over every
        controller step: the steps on a stop times Ts; 0 without stops, NaN without ``q_limits``."""
        count = self._of_every_step("steps_on_stop")
        if count is not None:
            return count * self._of_every_step("Ts")
        on = self._on_stop()
        return np.full(self.q.shape[1], np.nan) if on is None else on.sum(axis=0) * self.dt

    @property
    def first_on_end_stop(self) -> np.ndarray:
        """The time (s) of the first controller step at which each joint rested on an end stop; NaN for a
        joint that never did (and without ``q_limits``)."""
        step = self._of_every_step("first_on_stop_step")
        if step is not None:
            return np.where(step < 0, np.nan, step * self._of_every_step("Ts"))
        on = self._on_stop()
        out = np.full(self.q.shape[1], np.nan)
        if on is not None:
            for j in np.flatnonzero(on.any(axis=0)):
                out[j] = self.t[np.argmax(on[:, j])]
        return out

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
        if self._every > 1:
            raise InputError(f"record_every = {self.record_every}: chattering_onset needs every controller "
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
        checked = self._every <= 1
        values = {m.name: getattr(self, m.name) for m in METRICS if m.name != "chattering_onset"}
        return json_safe({
            **values,
            "chattering_onset": self.chattering_onset if checked else [None] * self.q.shape[1],
            "chattering_checked": checked,
            "settling_tolerance": float(self.settling_tolerance),
        })

    # -- export ------------------------------------------------------------------------
    #: The columns of `to_csv` (one per joint each, after ``t``) and their quantities
    #: (`rrr_sym.model.units.QUANTITIES`), and the arrays of `to_npz`.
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
        units : rrr_sym.model.units.JointUnits or {"deg", "rad"}, optional
            The units of the columns: a `JointUnits`, or the unit of the
            revolute joints (the result's `joint_types` give the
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
        ``settling_tolerance`` (a scalar), ``info`` (`run_info` as a JSON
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
        path = pathlib.Path(path)
        arrays = {key: np.asarray(getattr(self, key)) for key in self.NPZ_KEYS}
        arrays["tau_max"] = np.asarray(self.tau_max, dtype=float)
        if self.tau_feedforward is not None:
            arrays["tau_feedforward"] = np.asarray(self.tau_feedforward, dtype=float)
        arrays["settling_tolerance"] = np.asarray(float(self.settling_tolerance))
        arrays["info"] = np.asarray(json.dumps(json_safe(self.run_info()), sort_keys=True))
        for key, value in (self.accumulated or {}).items():
            arrays[f"accumulated_{key}"] = np.asarray(value)
        if self.pi_hat is not None:
            arrays["pi_hat"] = np.asarray(self.pi_hat, dtype=float)
            arrays["pi_hat_names"] = np.asarray(list(self.pi_hat_names), dtype=str)
        arrays["format"] = np.asarray(self.NPZ_FORMAT)
        arrays["format_version"] = np.asarray(self.NPZ_VERSION)
        write_atomically(path, lambda fh: np.savez(fh, **arrays))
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
            Equal to the one written: the same arrays, limits, record of
            what was run (`run_info`) and accumulated metrics (so the same `metrics`).

        Raises
        ------
        ValueError
            The file is missing, not an ``.npz``, not one `to_npz` wrote (no
            ``format``, or another format or version), lacks an array, or
            its ``info`` has a key that is not one of `INFO_KEYS`.
        """
        path = pathlib.Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such file (expected a results.npz written by SimulationResult.to_npz)")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise InputError(f"{path}: not a NumPy .npz file of a simulation result ({exc})") from None
        fmt = arrays.get("format")
        if fmt is None or fmt.shape != () or str(fmt) != cls.NPZ_FORMAT:
            raise InputError(f"{path}: not a simulation result written by SimulationResult.to_npz (its 'format' "
                             f"is {'missing' if fmt is None else repr(fmt.tolist())}, expected "
                             f"{cls.NPZ_FORMAT!r}); write it again with this version of rrr_sym")
        version = arrays.get("format_version")
        if version is None or version.shape != () or int(version) != cls.NPZ_VERSION:
            raise InputError(f"{path}: format version {None if version is None else version.tolist()}, "
                             f"expected {cls.NPZ_VERSION}")
        needed = [k for k in cls.NPZ_KEYS if k != "error"] + ["tau_max", "settling_tolerance", "info"]
        missing = [k for k in needed if k not in arrays]
        if missing:
            raise InputError(f"{path}: the result is incomplete: no {', '.join(missing)}")
        try:
            info = json.loads(str(arrays["info"]))
        except ValueError as exc:
            raise InputError(f"{path}: 'info' is not valid JSON ({exc})") from None
        if not isinstance(info, dict):
            raise InputError(f"{path}: 'info' is not a JSON object")
        recorded = cls.recorded_attributes(info, f"{path}: info")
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
            raise InputError(f"{path}: the arrays' shapes do not agree (t {fields['t'].shape}, q "
                             f"{fields['q'].shape}, tau_max {arrays['tau_max'].shape}"
                             + (f", {', '.join(f'{k} {fields[k].shape}' for k in bad)})" if bad else ")"))
        pi_hat, pi_names = arrays.get("pi_hat"), arrays.get("pi_hat_names")
        if (pi_hat is None) != (pi_names is None) or (pi_hat is not None and (
                pi_hat.ndim != 2 or pi_hat.shape[0] != fields["t"].shape[0] or pi_names.shape != (pi_hat.shape[1],))):
            raise InputError(f"{path}: pi_hat {None if pi_hat is None else pi_hat.shape} and pi_hat_names "
                             f"{None if pi_names is None else pi_names.shape} do not agree with t {fields['t'].shape}")
        return cls(**fields, tau_max=arrays["tau_max"], tau_feedforward=arrays.get("tau_feedforward"),
                   settling_tolerance=float(arrays["settling_tolerance"]), accumulated=accumulated or None,
                   pi_hat=pi_hat, pi_hat_names=None if pi_names is None else tuple(str(x) for x in pi_names),
                   **recorded)

    def plot(self, name=None, model=None, units="deg"):
        """One figure by name (see `rrr_sym.plots.FIGURES`), or all of them.

        Parameters
        ----------
        name : str, optional
            The figure; default every figure (``path3d`` only when ``model`` is given).
        model : rrr_sym.Model, optional
            Needed by ``path3d`` (tool positions).
        units : JointUnits or {"deg", "rad"}
            How each joint is shown (`rrr_sym.model.units.JointUnits`; revolute joints in degrees by default).

        Returns
        -------
        matplotlib.figure.Figure, or dict of name to Figure for all.
        """
        from .. import plots  # plots reads simulate.metrics: at the top the two packages would import each other

        if name is not None:
            return plots.figure(name, self, model, units)
        names = plots.FIGURES + (plots.ADAPTIVE_FIGURES if self.pi_hat is not None else ())
        return {key: plots.figure(key, self, model, units) for key in names if key != "path3d" or model is not None}


def joint_types(model) -> tuple:
    """``"revolute"``/``"prismatic"`` per joint, from the model's manifest (revolute if it does not say).

    Parameters
    ----------
    model : rrr_sym.Model
    """
    joints = getattr(model, "manifest", {}).get("joints", [])
    return tuple(str(j.get("type", "revolute")) for j in joints) if len(joints) == model.n else ("revolute",) * model.n
