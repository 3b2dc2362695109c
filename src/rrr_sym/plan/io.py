"""The plan file: a planned motion saved (`save_plan`) and read back (`read_plan`) as ``plan.npz``."""
from __future__ import annotations

import io
import json
import math
import pathlib
import zipfile
from dataclasses import dataclass

import numpy as np

from .._core import files
from ..errors import InputError
from ..trajectory import PiecewisePolynomial

__all__ = ["Plan", "save_plan", "read_plan", "PLAN_FORMAT"]

#: The version of the plan file `save_plan` writes and `read_plan` reads.
PLAN_FORMAT = 1


@dataclass(frozen=True)
class Plan:
    """A plan file's contents (`read_plan`).

    Attributes
    ----------
    trajectory : PiecewisePolynomial
    robot, objective : str
    limits : dict
        ``tau_max``, ``qd_max``, ``q_limits`` (and the margin, weights) planned for, SI.
    duration : float
    version : int
    path : pathlib.Path
    """

    trajectory: PiecewisePolynomial
    robot: str
    objective: str
    limits: dict
    duration: float
    version: int
    path: pathlib.Path


_PLAN_KEYS = ("format", "robot", "objective", "times", "coefficients", "duration", "limits")


#: How far q and qd may jump at a plan's knot (relative to their largest value, plus this absolute) and still join.
_JOIN_TOL = 1e-5


def _broken_knot(trajectory) -> str | None:
    """Where the pieces of a trajectory do not join (q or qd jumps at an inner knot), in words; None if they do."""
    C = trajectory.coefficients
    if C.shape[0] < 2:
        return None
    h = np.diff(trajectory.times)[:, None]
    columns = [C[:, j] for j in range(C.shape[1])]
    ends = PiecewisePolynomial.horner(columns, h)
    starts = PiecewisePolynomial.horner(columns, 0.0 * h)
    for name, end, begin in zip(("q", "qd"), ends[:2], starts[:2]):
        end, begin = np.asarray(end, dtype=float)[:-1], np.asarray(begin, dtype=float)[1:]
        tol = _JOIN_TOL * (1.0 + max(np.abs(end).max(), np.abs(begin).max()))
        jump = np.abs(end - begin)
        if jump.max() > tol:
            k, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
            return (f"its pieces do not join: {name} of joint {j + 1} jumps by {jump[k, j]:.4g} (SI) at knot {k + 1} "
                    f"(t = {trajectory.times[k + 1]:.6g} s); expected a continuous motion")
    return None


def save_plan(path, trajectory, *, robot: str, objective: str, limits: dict, duration: float) -> pathlib.Path:
    """Write a plan file (npz, atomically): the trajectory's times and coefficients, the robot's name, the
    objective, the limits (as JSON text), the duration and `PLAN_FORMAT`.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``plan.npz``).
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
    robot : str
        The robot's name (`read_plan` refuses the file for another).
    objective : str
    limits : dict
        The limits planned for (plain values: JSON).
    duration : float
        The motion's duration (s), the trajectory's.

    Returns
    -------
    pathlib.Path
    """
    path = pathlib.Path(path)
    buffer = io.BytesIO()
    np.savez(buffer, format=np.array(PLAN_FORMAT), robot=np.array(str(robot)), objective=np.array(str(objective)),
             times=np.asarray(trajectory.times, dtype=float),
             coefficients=np.asarray(trajectory.coefficients, dtype=float),
             duration=np.array(float(duration)), limits=np.array(files.to_json(limits)))
    files.write_bytes_atomically(path, buffer.getvalue())
    return path


#: The first bytes of a zip archive (an .npz is one), and of a single NumPy array (.npy).
_ZIP_MAGIC, _NPY_MAGIC = b"PK\x03\x04", b"\x93NUMPY"


def _check_archive(path: pathlib.Path, where: str) -> None:
    """Refuse a file that is not a zip archive, saying what it starts with (read before NumPy sees it)."""
    with open(path, "rb") as f:
        head = f.read(32)
    if not head:
        raise InputError(f"{where}: the file is empty (expected a plan written by python -m rrr_sym.plan, an .npz "
                         "archive)")
    if head.startswith(_ZIP_MAGIC):
        return
    if head.startswith(_NPY_MAGIC):
        what = "a single NumPy array (.npy)"
    else:
        text = head[:24].decode("utf-8", errors="replace")
        what = f"it starts with {text!r}"
    raise InputError(f"{path}: not a plan file written by rrr_sym.plan (an .npz archive): {what}")


def _without_pickle_advice(exc: Exception) -> str:
    """The reader's message, without NumPy's advice to load the file unsafely (``allow_pickle``)."""
    text = str(exc)
    return "it holds pickled Python objects, which are not read" if "pickle" in text else text or type(exc).__name__


def _no_constant(name: str):
    """`json.loads`' hook for NaN and Infinity, which a plan's limits never hold."""
    raise ValueError(f"limits: {name} is not a limit (expected finite numbers)")


def read_plan(path, model=None) -> Plan:
    """Read a plan file `save_plan` wrote.

    Parameters
    ----------
    path : str or os.PathLike
    model : rrr_sym.Model, optional
        If given, a plan of another robot (or another number of joints) is refused.

    Raises
    ------
    ValueError
        A missing, unreadable or corrupt file, one of another format version,
        or of another robot than ``model``: one line naming the file.
    """
    path = pathlib.Path(path)
    where = f"{path}: plan file"
    if not path.is_file():
        raise InputError(f"{where}: no such file" if not path.exists() else f"{where}: not a file (a directory?)"
                         if path.is_dir() else f"{where}: not a file")
    _check_archive(path, where)
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in _PLAN_KEYS if k not in data.files]
            if missing:
                raise InputError(f"{where}: key {missing[0]!r} is missing (expected a plan written by "
                                 "python -m rrr_sym.plan)")
            arrays = {}
            for k in _PLAN_KEYS:
                try:
                    arrays[k] = data[k]
                except ValueError:  # an object array: NumPy's advice to unpickle it is not for a plan file
                    raise InputError(f"{where}: key {k!r} holds Python objects, which a plan written by "
                                     "python -m rrr_sym.plan never does; it is not read") from None
    except InputError:
        raise
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{where}: not a plan file written by rrr_sym.plan (an .npz archive): "
                         f"{_without_pickle_advice(exc)}") from None
    try:
        version = int(arrays["format"])
    except (TypeError, ValueError):
        raise InputError(f"{where}: key 'format': expected an integer, got {arrays['format']!r}") from None
    if version != PLAN_FORMAT:
        raise InputError(f"{where}: format {version}, expected {PLAN_FORMAT} (written by another version of "
                         "rrr_sym)")
    robot, objective = str(arrays["robot"]), str(arrays["objective"])
    try:
        limits = json.loads(str(arrays["limits"]), parse_constant=_no_constant)
        if not isinstance(limits, dict):
            raise ValueError(f"limits: expected a table of the limits planned for, got {type(limits).__name__}")
        trajectory = PiecewisePolynomial(arrays["times"], arrays["coefficients"])
        duration = float(arrays["duration"])
    except ValueError as exc:
        raise InputError(f"{where}: corrupt: {exc}") from None
    if not math.isclose(duration, trajectory.duration, rel_tol=1e-9, abs_tol=1e-12):
        raise InputError(f"{where}: corrupt: its duration {duration:g} s is not its trajectory's "
                         f"{trajectory.duration:g} s")
    broken = _broken_knot(trajectory)
    if broken is not None:
        raise InputError(f"{where}: corrupt: {broken}")
    if model is not None:
        if robot != model.name:
            raise InputError(f"{where}: planned for the robot {robot!r}, not {model.name!r}; plan the motion for "
                             f"{model.name}")
        if trajectory.n != model.n:
            raise InputError(f"{where}: {trajectory.n} joints, but {model.name} has {model.n}")
    return Plan(trajectory=trajectory, robot=robot, objective=objective, limits=limits, duration=duration,
                version=version, path=path)
