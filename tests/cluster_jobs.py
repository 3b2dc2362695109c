"""Toy chunk jobs for the executor tests, in a module of their own so that Dask's worker processes can import it
(they receive the test process's ``sys.path``) and unpickle the jobs."""
from __future__ import annotations

import dataclasses
import os
import time

import numpy as np


@dataclasses.dataclass(frozen=True)
class ToyJob:
    """``job(i)``: the chunk's values (drawn from a generator seeded with [2026, i]), the process that computed
    them, and a "seconds" figure.

    ``sleep`` seconds are spent in every chunk (in ``time.sleep``, which releases the GIL like the compiled
    loop); chunk ``fail_on`` raises; ``ballast`` (an array of ones, or None) makes the job large, and every
    chunk checks that it arrived whole.
    """

    size: int = 5
    sleep: float = 0.0
    fail_on: int = -1
    seconds: float = 0.25
    ballast: object = None

    def __call__(self, i: int) -> dict:
        started = time.time()   # the machine's clock: comparable across the processes of one machine
        if i == self.fail_on:
            raise ValueError(f"a toy failure in chunk {i}")
        if self.ballast is not None:
            assert self.ballast.sum() == self.ballast.size   # the ballast arrived whole
        if self.sleep:
            time.sleep(self.sleep)
        return {"values": np.random.default_rng([2026, i]).standard_normal(self.size), "pid": os.getpid(),
                "seconds": self.seconds + i, "started": started}
