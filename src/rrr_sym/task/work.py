"""The size of a task's run: its integration steps and memory, refused before the run starts."""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..simulate import estimate_memory, memory_limit
from .schema import TaskError, Where

#: More integration steps than this (duration / dt) is refused before the run.
MAX_STEPS = 1e8


def _estimate_memory(n: int, duration: float, control_rate: float, record_every: int = 1,
                     noise: bool = True, adapted: int = 0) -> int:
    return int(estimate_memory(n, duration, control_rate, record_every=record_every, noise=noise, adapted=adapted))


def check_work(task: Mapping, where: Where, runs: int = 1) -> None:
    """Refuse a task whose integration steps or memory are beyond the limits, before it starts.

    Parameters
    ----------
    task : Task or Mapping
        A checked task (`resolve`'s).
    where : Where
        Where its values came from, named by the `TaskError`.
    runs : int
        How many runs of the task are held at once.
    """
    steps = task["duration"] / task["dt"]
    if steps * runs > MAX_STEPS:
        per = f" for each of {runs} runs" if runs > 1 else ""
        raise TaskError(f"{where.blame('duration', 'dt')}: duration / dt = {steps:.3g} integration steps{per}, "
                        f"more than the limit of {MAX_STEPS:.0e} in all; use a shorter duration or a larger dt")
    n, duration, rate = task["n"], task["duration"], task["control_rate"]
    record_every = task.get("record_every", 1)
    noise = bool(np.any(task.get("noise", 0.0)))  # the loop holds a noise input only when there is noise
    # the adaptive controller keeps its estimate per row: at most every parameter (14 per joint)
    adapted = 14 * n if task.get("controller") == "adaptive" else 0
    need = runs * _estimate_memory(n, duration, rate, record_every, noise, adapted)
    limit = memory_limit()
    if need > limit:
        samples = duration * rate
        way_out = "use a shorter duration or a lower control rate"
        if "record_every" in task:
            k = _smallest_record_every(lambda k: runs * _estimate_memory(n, duration, rate, k, noise, adapted) <= limit,
                                       samples)
            if k is not None:
                way_out = f"keep every K-th sample with --record-every K (K >= {k}), or {way_out}"
        raise TaskError(f"{where.blame('duration', 'control_rate', 'record_every' if 'record_every' in task else 'duration')}: "
                        f"the run would take about {need / 2**30:.3g} GiB ({samples:.3g} controller samples), "
                        f"more than the limit of {limit / 2**30:.3g} GiB; {way_out}")


def _smallest_record_every(fits, samples: float):
    """The smallest K with ``fits(K)``, or None if even keeping one sample in all does not fit."""
    hi = max(1, int(samples) + 1)
    if not fits(hi):
        return None
    lo = 1  # fits(lo) is False: the caller only asks when the current K does not fit
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi
