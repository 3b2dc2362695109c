"""Recordings of motion and torque for identification: the file format, reading, and processing.

>>> from rrr_sym.recording import read_recording, process
>>> recording = read_recording("recording.csv", n=3)       # doctest: +SKIP
>>> samples = process(recording, cutoff=5.0)               # doctest: +SKIP

`record` runs the simulated closed loop and keeps what a robot's log would
hold; `read_recording` reads the same format from a file, whoever wrote it;
`process` filters and differentiates it for the estimators of
`rrr_sym.identify`:  a zero-phase Butterworth low-pass filter
(``scipy.signal.sosfiltfilt``, second-order sections, order 4, cutoff ``cutoff`` Hz, default 5 Hz) on
q and on tau alike; qd and qdd by second-order central differences of the
filtered q (``numpy.gradient``); ``2 fs / cutoff`` samples dropped at each
end, where the filter's transient spoils them; then every ``decimate``-th
sample kept (default: a rate of 10 cutoff).

Data format
-----------
CSV: a header line, then one row per sample, comma-separated numbers::

    t,q1,q2,q3,tau1,tau2,tau3
    0.0,-0.9344,0.5635,0.5227,0.0213,4.1120,0.7001
    ...

``t`` in s, strictly increasing, evenly spaced (a real robot's log may
jitter by up to 1 % of the step); ``q1..qn`` the joint positions (rad for
revolute joints, m for prismatic ones); ``tau1..taun`` the applied joint
torques (N m) or forces (N).  A header may name the units in brackets
(``q1 [rad]``), as ``SimulationResult.to_csv`` writes, and must name SI
units then (a column in degrees is refused, never read as radians); other
columns are ignored.  NPZ: the arrays ``t`` (N,), ``q`` (N, n) and ``tau`` (N, n) in
the same units.  `read_recording` refuses, with a one-line message naming
the file: a missing column or array, a wrong joint count, values that are
not finite numbers, a time that does not increase, uneven steps, fewer than
`MIN_SAMPLES` rows.

Against a robot
---------------
`check_recording` holds a recording to the robot it is for, before any
estimate: a joint position beyond the robot file's ``q_limits`` by more than
`Q_LIMIT_MARGIN` of the joint's range (a joint without limits is not
checked), or a torque beyond `TAU_MARGIN` times ``tau_max``, is refused
naming the column, the time and the row, the value and the limit, and
``degrees?`` (a revolute joint) or ``millimetres?`` (a prismatic one) when a
tenth of the column or more is beyond and the column read in that unit would
lie within the limits.
The margins leave room for measurement noise and an end stop's overshoot,
not for another unit (a column in degrees is 57 times too large, one in
mN m 1000 times).
"""
from __future__ import annotations

import io
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from ._core import validate
from ._core.files import write_bytes_atomically, write_text_atomically
from .errors import InputError
from .model.limits import LIMIT_SLACK, within_limits

__all__ = ["Recording", "Samples", "record", "read_recording", "process", "check_recording", "MIN_SAMPLES",
           "Q_LIMIT_MARGIN", "TAU_MARGIN"]

#: Fewer samples than this in a recording is refused.
MIN_SAMPLES = 50

#: How far beyond its limits a joint position may be measured, as a share of the joint's range (`check_recording`).
Q_LIMIT_MARGIN = 0.05

#: How far beyond tau_max a torque may be measured, as a factor (`check_recording`).
TAU_MARGIN = 1.5

#: Relative jitter of the time step a recording may have.
_STEP_JITTER = 0.01

#: The units a CSV header may name per column (``q1 [rad]``).
_SI_UNITS = {"t": ("s",), "q": ("rad", "m"), "tau": ("N m", "N")}


# ----------------------------------------------------------------------------- data

@dataclass(frozen=True)
class Recording:
    """Measured motion and torque at a fixed sample rate (see the module docstring for the files).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times (s), strictly increasing, evenly spaced.
    q : ndarray, shape (N, n)
        Joint positions (rad or m).
    tau : ndarray, shape (N, n)
        Applied joint torques (N m) or forces (N).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray

    def __post_init__(self):
        t = validate.reals(self.t, "Recording: t", "times, shape (N,)")
        if t.ndim != 1:
            raise InputError(f"Recording: t: expected times of shape (N,), got shape {t.shape}")
        q = validate.reals(self.q, "Recording: q", "positions, shape (N, n)")
        if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] < 1:
            raise InputError(f"Recording: q: expected shape ({t.size}, n), got {q.shape}")
        n = q.shape[1]
        tau = validate.reals(self.tau, "Recording: tau", f"torques, shape ({t.size}, {n})")
        if tau.shape != q.shape:
            raise InputError(f"Recording: tau: expected shape {q.shape} (as q), got {tau.shape}")
        _check_samples(t, q, tau, "Recording")
        for name, value in (("t", t), ("q", q), ("tau", tau)):
            value = np.array(value)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q.shape[1]

    @property
    def dt(self) -> float:
        """The sample step (s)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def columns(self) -> list:
        """The CSV header's names: ``t, q1..qn, tau1..taun``."""
        return ["t"] + [f"q{j + 1}" for j in range(self.n)] + [f"tau{j + 1}" for j in range(self.n)]

    def to_csv(self, path) -> pathlib.Path:
        """Write the CSV format (values as ``repr(float)``, read back exactly), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The file; its folder must exist.

        Returns
        -------
        pathlib.Path
        """
        path = pathlib.Path(path)
        table = np.hstack([self.t[:, None], self.q, self.tau])
        lines = [",".join(self.columns())] + [",".join(repr(x) for x in row) for row in table.tolist()]
        write_text_atomically(path, "\n".join(lines) + "\n")
        return path

    def to_npz(self, path) -> pathlib.Path:
        """Write the NPZ format (arrays ``t``, ``q``, ``tau``), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The file, used as given; its folder must exist.

        Returns
        -------
        pathlib.Path
        """
        path = pathlib.Path(path)
        buffer = io.BytesIO()
        np.savez(buffer, t=self.t, q=self.q, tau=self.tau)
        write_bytes_atomically(path, buffer.getvalue())
        return path

    def split(self, share: float = 0.75) -> tuple:
        """The first ``share`` of the samples and the rest, as two recordings.

        Parameters
        ----------
        share : float
            In (0, 1).

        Returns
        -------
        (Recording, Recording)
        """
        k = int(round(validate.number(share, "share", lo=0, hi=1, lo_open=True, hi_open=True) * self.t.size))
        return Recording(self.t[:k], self.q[:k], self.tau[:k]), Recording(self.t[k:], self.q[k:], self.tau[k:])


def _check_samples(t, q, tau, where: str) -> None:
    """Finite values, enough rows, strictly increasing and evenly spaced times; ValueError naming ``where``."""
    for name, value in (("t", t), ("q", q), ("tau", tau)):
        bad = np.argwhere(~np.isfinite(value))
        if bad.size:
            row = int(bad[0][0])
            col = "" if value.ndim == 1 else f"{name}{int(bad[0][1]) + 1}"
            raise InputError(f"{where}: {col or name}: expected finite numbers, got {value[tuple(bad[0])]} at "
                             f"row {row + 1}")
    if t.size < MIN_SAMPLES:
        raise InputError(f"{where}: expected at least {MIN_SAMPLES} samples, got {t.size}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"{where}: t: expected strictly increasing times, got t = {t[k]:g} after {t[k - 1]:g} "
                         f"at row {k + 1}")
    mean = (t[-1] - t[0]) / (t.size - 1)
    jitter = np.abs(steps - mean)
    if np.any(jitter > _STEP_JITTER * mean):
        k = int(np.argmax(jitter > _STEP_JITTER * mean)) + 1
        raise InputError(f"{where}: t: expected evenly spaced times (step {mean:.6g} s), got a step of "
                         f"{steps[k - 1]:.6g} s at row {k + 1}")


def read_recording(path, n: int | None = None) -> Recording:
    """A `Recording` from a CSV or NPZ file (by its contents: NPZ files are ZIP archives).

    Parameters
    ----------
    path : str or os.PathLike
    n : int, optional
        The robot's number of joints: a file for another count is refused.

    Raises
    ------
    ValueError
        The file cannot be read, is empty, misses a column or array, has a
        wrong joint count, values that are not finite numbers, times that do
        not increase evenly, or too few rows; the message names the file.
    """
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the recording ({exc.strerror})") from None
    if not data.removeprefix(b"\xef\xbb\xbf").strip():  # nothing, or a byte-order mark alone
        raise InputError(f"{path}: the recording is empty; expected a CSV header t,q1..qn,tau1..taun and rows, "
                         "or an NPZ with t, q, tau")
    if data[:4] == b"PK\x03\x04":
        t, q, tau = _read_npz(path, data)
    else:
        t, q, tau = _read_csv(path, data)
    if n is not None and q.shape[1] != n:
        raise InputError(f"{path}: expected a recording of {n} joints, got {q.shape[1]} (columns q1..q{q.shape[1]})")
    try:  # the recording's own checks (finite, enough rows, even times), named by the file
        return Recording(t, q, tau)
    except ValueError as exc:
        raise InputError(f"{path}: {str(exc).removeprefix('Recording: ')}") from None


def check_recording(recording: Recording, model, where: str = "recording") -> None:
    """Refuse positions beyond the robot's joint limits and torques beyond its tau_max (see the module docstring).

    Parameters
    ----------
    recording : Recording
    model : rrr_sym.Model
        The robot the recording is for (its ``q_limits``, ``tau_max`` and joint types).
    where : str
        What the recording is, to start a message (its file).

    Raises
    ------
    ValueError
        The first sample beyond a limit and its margin, naming the column (``q2``, ``tau1``), the time, the row,
        the value and the limit.
    """
    if recording.n != model.n:
        raise InputError(f"{where}: expected a recording of {model.n} joints, got {recording.n}")
    limits = np.asarray(model.q_limits, dtype=float)
    slack = np.nan_to_num(np.maximum(LIMIT_SLACK, Q_LIMIT_MARGIN * (limits[:, 1] - limits[:, 0])))
    revolute = np.array([j["type"] == "revolute" for j in model.manifest["joints"]])
    inside = within_limits(recording.q, limits, slack) | np.isnan(limits).any(axis=1)
    if not inside.all():
        k, j = np.argwhere(~inside)[0]
        value, unit = recording.q[k, j], "rad" if revolute[j] else "m"
        hint = ""
        read_as, other = (np.radians, "degrees") if revolute[j] else (lambda mm: mm / 1000.0, "millimetres")
        if (~inside[:, j]).mean() >= 0.1 and within_limits(read_as(recording.q[:, j]), limits[j], slack[j]).all():
            hint = f"; the column read in {other} lies within the limits ({other}?): write the recording in {unit}"
        raise InputError(f"{where}: q{j + 1} = {value:.6g} {unit} at t = {recording.t[k]:.6g} s (row {k + 1}) is "
                         f"beyond joint {j + 1}'s limits [{limits[j, 0]:g}, {limits[j, 1]:g}] {unit} by more than "
                         f"{100 * Q_LIMIT_MARGIN:g} % of the range{hint}; expected positions of this robot "
                         f"({model.name}) in SI units")
    bound = TAU_MARGIN * np.asarray(model.tau_max, dtype=float)
    beyond = np.abs(recording.tau) > bound
    if beyond.any():
        k, j = np.argwhere(beyond)[0]
        unit = "N m" if revolute[j] else "N"
        raise InputError(f"{where}: tau{j + 1} = {recording.tau[k, j]:.6g} {unit} at t = {recording.t[k]:.6g} s "
                         f"(row {k + 1}) is beyond {TAU_MARGIN:g} x tau_max = {bound[j]:g} {unit} of joint {j + 1}; "
                         f"expected the joint-side torques of this robot ({model.name}) in {unit} (not m{unit}, not "
                         "the motor side)")


def _read_npz(path, data):
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # a damaged archive raises zipfile's, zlib's or NumPy's own errors
        raise InputError(f"{path}: not a readable NPZ file ({exc})") from None
    missing = [k for k in ("t", "q", "tau") if k not in arrays]
    if missing:
        raise InputError(f"{path}: array {missing[0]!r} is missing; expected arrays t (N,), q (N, n), tau (N, n)")
    out = []
    for name, shape in (("t", "(N,)"), ("q", "(N, n)"), ("tau", "(N, n)")):
        a = arrays[name]
        if a.dtype.kind not in "iuf":
            raise InputError(f"{path}: {name}: expected numbers of shape {shape}, got dtype {a.dtype}")
        out.append(np.asarray(a, dtype=float))
    t, q, tau = out
    if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.size or tau.shape != q.shape:
        raise InputError(f"{path}: expected t (N,), q (N, n), tau (N, n), got shapes {t.shape}, {q.shape}, "
                         f"{tau.shape}")
    return t, q, tau


def _read_csv(path, data):
    try:
        lines = data.decode("utf-8-sig").splitlines()  # a byte-order mark (spreadsheets write one) is not a name
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text (expected CSV) nor an NPZ file") from None
    lines = [line for line in lines if line.strip()]
    header = [h.strip().split(" [")[0].strip() for h in lines[0].split(",")]
    twice = sorted({h for h in header if h and header.count(h) > 1})
    if twice:
        raise InputError(f"{path}: column {twice[0]!r} appears {header.count(twice[0])} times in the header; expected "
                         "each column once")
    count = 0
    while f"q{count + 1}" in header:
        count += 1
    missing = [c for c in ["t", "q1", "tau1"] if c not in header]
    missing += [f"tau{j + 1}" for j in range(count) if f"tau{j + 1}" not in header]
    if missing:
        raise InputError(f"{path}: column {missing[0]!r} is missing; expected a header t,q1..qn,tau1..taun "
                         f"(got {', '.join(header[:8])}{', ...' if len(header) > 8 else ''})")
    if f"tau{count + 1}" in header:
        raise InputError(f"{path}: column tau{count + 1} has no q{count + 1}; expected as many q as tau columns")
    index = [header.index(c) for c in ["t"] + [f"q{j + 1}" for j in range(count)]
             + [f"tau{j + 1}" for j in range(count)]]
    cells = [h.strip() for h in lines[0].split(",")]
    for k in index:  # a unit in the header must be SI: a column in degrees would be read as radians
        name, _, unit = cells[k].partition(" [")
        unit = unit.rstrip("]").strip()
        allowed = _SI_UNITS[name.rstrip("0123456789")]
        if unit and unit not in allowed:
            raise InputError(f"{path}: column {cells[k]!r}: expected SI units ({' or '.join(allowed)}), got {unit!r}; "
                             "write the file in SI (simulate --units rad)")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise InputError(f"{path}: line {k}: expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([float(cells[i]) for i in index])
        except ValueError:
            bad = next(cells[i] for i in index if not _is_float(cells[i]))
            raise InputError(f"{path}: line {k}: expected numbers, got {bad.strip()!r}") from None
    if not rows:
        raise InputError(f"{path}: the recording has a header but no rows")
    table = np.array(rows, dtype=float)
    return table[:, 0], table[:, 1:1 + count], table[:, 1 + count:]


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def record(plant, trajectory, controller_model=None, noise_q=1e-4, noise_tau=0.0, seed=0, Kp=400.0, Kd=40.0,
           control_rate=1000.0, duration=None) -> Recording:
    """Run the closed loop on ``trajectory`` and keep what a robot's log would hold.

    Computed-torque control on ``controller_model`` (default the plant
    itself) tracks the trajectory at ``control_rate``; the recording is the
    time, the plant's joint positions plus Gaussian noise of standard
    deviation ``noise_q`` and the applied torque plus noise ``noise_tau``,
    both from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory` or `rrr_sym.excitation.FourierTrajectory`
    noise_q, noise_tau : float
        Standard deviations (rad or m; N m or N), >= 0.
    seed : int
    Kp, Kd : float or array of shape (n,)
    control_rate : float
        Hz.
    duration : float, optional
        Default the trajectory's duration.

    Returns
    -------
    Recording
    """
    # only to record a run: the simulator is +0.5 s on import rrr_sym.recording, which reading one does not need
    from .simulate import simulate

    noise_q = validate.number(noise_q, "noise_q", lo=0, unit="rad")
    noise_tau = validate.number(noise_tau, "noise_tau", lo=0, unit="N m")
    seed = validate.integer(seed, "seed", lo=0)
    duration = float(trajectory.duration) if duration is None else duration
    result = simulate(plant, trajectory, "ctc", Kp=Kp, Kd=Kd, duration=duration, control_rate=control_rate,
                      controller_model=controller_model)
    rng = np.random.default_rng(seed)
    q = result.q + noise_q * rng.standard_normal(result.q.shape)
    tau = result.tau + noise_tau * rng.standard_normal(result.tau.shape)
    return Recording(result.t, q, tau)


# ----------------------------------------------------------------------------- processing

@dataclass(frozen=True)
class Samples:
    """Filtered, differentiated and decimated samples: what the estimators use.

    Attributes
    ----------
    t : ndarray, shape (N,)
    q, qd, qdd, tau : ndarray, shape (N, n)
    filter : str
        The processing, in words (for reports).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    filter: str = ""


def check_filter(fs: float, cutoff, samples: int) -> tuple:
    """Check that `process` can filter ``samples`` samples at ``fs`` Hz with ``cutoff``: ``(cutoff, drop)``.

    ``drop`` is the number of samples the filter spoils at each end
    (``ceil(2 fs / cutoff)``).  A command line calls it before any work, with
    the sample rate and length its runs will have.

    Raises
    ------
    ValueError
        ``cutoff`` is not a number in (0, fs / 2) Hz, or the samples are too
        few to keep `MIN_SAMPLES` after the ends are dropped.
    """
    cutoff = validate.number(cutoff, "cutoff", lo=0, lo_open=True, hi=fs / 2, hi_open=True, unit="Hz")
    drop = int(math.ceil(2 * fs / cutoff))
    if samples - 2 * drop < max(MIN_SAMPLES, 1):
        raise InputError(f"recording: {samples} samples at {fs:.6g} Hz are too few for a {cutoff:g} Hz filter, which "
                         f"spoils {drop} samples at each end; expected at least {2 * drop + MIN_SAMPLES}")
    return cutoff, drop


def process(recording: Recording, cutoff: float = 5.0, order: int = 4, decimate: int | None = None) -> Samples:
    """Filter, differentiate and decimate a recording (the module docstring's step 3).

    Parameters
    ----------
    recording : Recording
    cutoff : float
        The low-pass cutoff (Hz), below half the sample rate.
    order : int
        The Butterworth filter's order (1..8); filtering forward and back doubles it.
    decimate : int, optional
        Keep every this many samples (default: ``fs / (10 cutoff)``, at least 1).

    Returns
    -------
    Samples

    Raises
    ------
    ValueError
        A bad argument, or a recording too short for the filter.
    """
    from scipy.signal import butter, sosfiltfilt

    if not isinstance(recording, Recording):
        raise InputError(f"recording: expected a Recording, got {validate.describe(recording)}")
    fs = 1.0 / recording.dt
    N = recording.t.size
    cutoff, drop = check_filter(fs, cutoff, N)
    order = validate.integer(order, "order", lo=1, hi=8)
    step = max(1, int(fs / (10 * cutoff))) if decimate is None else validate.integer(decimate, "decimate", lo=1)
    # second-order sections: the polynomial (b, a) form loses its precision at a cutoff far below the sample
    # rate (at 20 kHz and 0.5 Hz it moves a slow sine by 0.6 rad); padded by the odd extension of as many
    # samples as are dropped, so that the transient is mostly outside
    sos = butter(order, cutoff / (fs / 2), output="sos")
    q = sosfiltfilt(sos, recording.q, axis=0, padlen=drop)
    tau = sosfiltfilt(sos, recording.tau, axis=0, padlen=drop)
    h = recording.dt
    qd = np.gradient(q, h, axis=0)
    qdd = np.gradient(qd, h, axis=0)
    keep = slice(drop, N - drop, step)
    text = (f"zero-phase Butterworth low-pass (scipy.signal.sosfiltfilt, second-order sections), order {order} (forward and back: "
            f"{2 * order}), cutoff {cutoff:g} Hz at {fs:.6g} Hz, on q and tau; qd, qdd by central differences "
            f"of the filtered q; {drop} samples dropped at each end; every {step}-th sample kept")
    return Samples(recording.t[keep], q[keep], qd[keep], qdd[keep], tau[keep], text)
