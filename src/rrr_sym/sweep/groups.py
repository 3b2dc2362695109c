"""The loops of a study: one `Group` per structural group (controller, move time, gains file), built once per process.

The varied plant and controller parameters are the loop's inputs
(`rrr_sym.simulate.ParameterMap`), so one compiled loop serves every value
of the other axes; `cached_group` keeps each process' loops for the
threads that run its chunks.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from .. import load
from .. import task as tasks
from ..control import Gains
from ..model import native
from ..model.units import JointUnits, joint_types
from ..simulate import ClosedLoop, ParameterMap
from .axes import inertial_names
from .spec import Study

__all__ = ["Group", "cached_group"]


class Group:
    """The loop of one structural group (controller, move time, gains file) and what its runs share.

    Parameters
    ----------
    study : Study
    key : tuple
        The group: the values of the study's structural axes (a key of `Study.groups`).
    record_every : int or None
        Keep every this many controller samples (the recorded runs' loop); None keeps the last only.

    Attributes
    ----------
    loop : rrr_sym.simulate.ClosedLoop
        The compiled loop, with the varied parameters as inputs.
    maps : dict
        ``"plant"`` and/or ``"model"``: the `ParameterMap` and the indices of the axes it reads.
    gains : dict
        ``kp``, ``kd``, ``ki``: the group's gains, shape (n,) each.
    q0, qd0 : ndarray, shape (n,)
        The reference at t = 0.
    """

    def __init__(self, study: Study, key: tuple, record_every: int | None):
        task = study.groups[key]
        model = load(task["robot"])
        _, plant, controller_model, trajectory, gains = tasks.setup(task)
        self.task, self.trajectory, self.n = task, trajectory, model.n
        self.gains = {"kp": gains.Kp.copy(), "kd": gains.Kd.copy(), "ki": gains.Ki.copy()}
        self.Gains = Gains
        axes = study.axes
        names = model.param_names
        inertial = [names.index(name) for name in inertial_names(model)]
        maps = {}
        for side, columns_of in (("plant", ("payload", "mass_error", "plant")), ("model", ("model_error", "model"))):
            chosen = [a for a in axes if a.target in columns_of]
            if not chosen:
                continue
            if side == "plant":
                base = (model.with_params(payload=model.param("payload")) if any(a.target == "payload" for a in chosen)
                        else plant).params.copy()
            else:
                base = (tasks.controller_params_model(model, task) if any(a.target == "model_error" for a in chosen)
                        else controller_model).params.copy()
            matrix = np.zeros((len(names), len(chosen)))
            for c, axis in enumerate(chosen):
                if axis.target == "payload":
                    matrix[names.index("payload"), c] = 1.0
                elif axis.target in ("mass_error", "model_error"):
                    matrix[inertial, c] = base[inertial]
                else:
                    k = names.index(axis.parameter)
                    base[k] = 0.0
                    matrix[k, c] = 1.0
            maps[side] = (ParameterMap(base, matrix, tuple(a.name for a in chosen)), [axes.index(a) for a in chosen])
        self.maps = maps
        options = tasks.law_options(task, None, controller_model, trajectory, gains)
        steps = round(task["duration"] * task["control_rate"])
        self.loop = ClosedLoop(plant, controller_model, trajectory, task["controller"], duration=task["duration"],
                               control_rate=task["control_rate"], dt=task["dt"], limits=task["limits"],
                               record_every=record_every or max(1, steps), noise=study.noise,
                               plant_map=maps["plant"][0] if "plant" in maps else None,
                               controller_map=maps["model"][0] if "model" in maps else None,
                               position_limits=task.get("position_limits", "warn"), **options)
        self.K = self.loop.K
        ref = trajectory.evaluate(0.0)
        self.q0, self.qd0 = np.asarray(ref[0], dtype=float), np.asarray(ref[1], dtype=float)
        self.input_units = tasks.input_units(task, model)
        self.manifest = model.manifest
        self.output_units = JointUnits(model, angles=study.base_units["units"])
        self.types = joint_types(model)
        self.noise_std = np.asarray(task["noise"], dtype=float)


_GROUPS: dict = {}
_GROUPS_LOCK = threading.Lock()


def cached_group(study: Study, key: tuple, recorded: bool) -> tuple:
    """This process' loop of a group (built once per process and study; the compiled code is cached on disk),
    the seconds this call spent building it (0 when it was ready or another thread built it) and the seconds
    it spent waiting for another thread to.

    Parameters
    ----------
    study : Study
    key : tuple
        The group (a key of `Study.groups`).
    recorded : bool
        The loop of the recorded runs (which keeps their samples).

    Returns
    -------
    tuple
        ``(group, build_seconds, wait_seconds)``.
    """
    cache_key = (study.digest, key, recorded)
    entry = _GROUPS.get(cache_key)
    if entry is not None and entry["group"] is not None:
        return entry["group"], 0.0, 0.0
    start = time.perf_counter()
    built = False
    with _GROUPS_LOCK:
        if len(_GROUPS) > 64:
            _GROUPS.clear()
        entry = _GROUPS.setdefault(cache_key, {"lock": threading.Lock(), "group": None})
    with entry["lock"]:  # one thread builds a group; the others wait for it, not for every other group
        if entry["group"] is None:
            group = Group(study, key, study.record_every if recorded else None)
            try:  # compile now, so that the time is the build's, not the first run's
                group.loop.compiled()
            except native.CompileError:
                pass  # the loop runs in CasADi's virtual machine, and its first run says so
            entry["group"] = group
            built = True
    elapsed = time.perf_counter() - start
    return entry["group"], (elapsed if built else 0.0), (0.0 if built else elapsed)
