"""The closed loop's named layout: the state it carries from one period to the next, and its per-sample outputs.

The compiled loop (`rrr_sym.simulate.ClosedLoop`) and the tuner's scenario
loop (`rrr_sym.tune.scenario_loop`) carry one vector ``s`` from one controller
period to the next; `LoopState` names its parts, so that no caller cuts it
by offsets.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi
import numpy as np

from .metrics import SUMS
from ..errors import InputError

__all__ = ["LoopState", "StateParts", "OUTPUTS", "ADAPTIVE_OUTPUT"]

#: The named per-sample outputs of `ClosedLoop.function`, each n x (number of kept samples); the ``adaptive``
#: controller's loop has one more, `ADAPTIVE_OUTPUT` (m x kept samples: the adapted entries of pi^).
OUTPUTS = ("q", "qd", "z", "tau", "qdd", "tau_demand", "tau_feedforward")
ADAPTIVE_OUTPUT = "pi_hat"


class StateParts(NamedTuple):
    """The parts of a loop state (`LoopState.split`), each a slice of it (CasADi or NumPy)."""

    q: object
    qd: object
    z: object
    k: object
    diverged_step: object
    diverged_state: object
    sums: object
    pi_hat: object


@dataclass(frozen=True)
class LoopState:
    """The layout of ``s = (q, qd, z, k, diverged_step, diverged_state[, sums][, pi_hat])``.

    Parameters
    ----------
    n : int
        Number of joints.
    accumulate : bool
        Whether the loop carries the per-step sums of the metrics
        (`rrr_sym.simulate.metrics.SUMS`, n values each).
    adapted : int
        The number m of parameters the ``adaptive`` controller adapts (0 for the others).

    Notes
    -----
    ``q, qd`` (n each) are the plant's state, ``z`` (n) the integral of the
    error, ``k`` the controller step (``t_k = k Ts``), ``diverged_step``
    the first step whose state was not finite or beyond the bound (-1 if
    none) and ``diverged_state`` (2n) its q, qd; ``sums`` (6n, only with
    ``accumulate``) the metrics' sums, sum by sum; ``pi_hat`` (m) the
    adapted entries of pi^.  A period's controller half computes everything
    after the plant's state (`rest`), then RK4 advances ``q, qd`` (`plant`).
    The slices index CasADi SX, MX, DM and NumPy vectors alike.
    """

    n: int
    accumulate: bool = False
    adapted: int = 0

    @property
    def sums_size(self) -> int:
        """Entries of ``sums``: 6n with ``accumulate``, else 0."""
        return len(SUMS) * self.n if self.accumulate else 0

    @property
    def size(self) -> int:
        """Length of the state vector."""
        return 5 * self.n + 2 + self.sums_size + self.adapted

    @property
    def q(self) -> slice:
        return slice(0, self.n)

    @property
    def qd(self) -> slice:
        return slice(self.n, 2 * self.n)

    @property
    def z(self) -> slice:
        return slice(2 * self.n, 3 * self.n)

    @property
    def k(self) -> int:
        """The index of the step ``k`` (a scalar entry)."""
        return 3 * self.n

    @property
    def diverged_step(self) -> int:
        """The index of ``diverged_step`` (a scalar entry)."""
        return 3 * self.n + 1

    @property
    def diverged_state(self) -> slice:
        return slice(3 * self.n + 2, 5 * self.n + 2)

    @property
    def sums(self) -> slice:
        return slice(5 * self.n + 2, 5 * self.n + 2 + self.sums_size)

    @property
    def pi_hat(self) -> slice:
        return slice(self.size - self.adapted, self.size)

    @property
    def plant(self) -> slice:
        """``q, qd``: what RK4 advances."""
        return slice(0, 2 * self.n)

    @property
    def rest(self) -> slice:
        """Everything after ``q, qd``: what a period's controller half computes."""
        return slice(2 * self.n, self.size)

    def split(self, s) -> StateParts:
        """The named parts of a state vector ``s`` (length `size`).

        Parameters
        ----------
        s : casadi.SX, casadi.MX, casadi.DM or ndarray
        """
        return StateParts(s[self.q], s[self.qd], s[self.z], s[self.k], s[self.diverged_step], s[self.diverged_state],
                          s[self.sums], s[self.pi_hat])

    def split_sums(self, s) -> list:
        """The metrics' sums of ``s``, one n-vector per sum of `SUMS` (empty without ``accumulate``).

        Parameters
        ----------
        s : casadi.SX, casadi.MX, casadi.DM or ndarray
        """
        if not self.accumulate:
            return []
        part = s[self.sums]
        return casadi.vertsplit(part, self.n) if _is_casadi(part) else list(np.split(np.ravel(part), len(SUMS)))

    def pack_rest(self, z, k, diverged_step, diverged_state, sums=None, pi_hat=None):
        """The part after ``q, qd`` (`rest`) from its named values.

        Parameters
        ----------
        z, k, diverged_step, diverged_state, sums, pi_hat
            As in the class Notes; ``sums`` only with ``accumulate``, ``pi_hat`` only with ``adapted``.
        """
        return _stack([z, k, diverged_step, diverged_state] + self._optional(sums, pi_hat))

    def join(self, plant, rest):
        """A whole state from the plant's ``q, qd`` (`plant`) and the rest (`pack_rest`).

        Parameters
        ----------
        plant, rest
            The two parts, CasADi or NumPy.
        """
        return _stack([plant, rest])

    def pack(self, q, qd, z, k, diverged_step, diverged_state, sums=None, pi_hat=None):
        """A whole state from its named values (CasADi if any value is, else NumPy).

        Parameters
        ----------
        q, qd, z, k, diverged_step, diverged_state, sums, pi_hat
            As in the class Notes; ``sums`` only with ``accumulate``, ``pi_hat`` only with ``adapted``.
        """
        return _stack([q, qd, z, k, diverged_step, diverged_state] + self._optional(sums, pi_hat))

    def start(self, q0, qd0, sums=None, pi_hat=None):
        """The state before the first period: ``z = 0``, ``k = 0``, nothing diverged.

        Parameters
        ----------
        q0, qd0 : n values
            The initial state.
        sums : 6n values, optional
            The sums' start (`rrr_sym.simulate.metrics.sums_start`), with ``accumulate``.
        pi_hat : m values, optional
            The adapted parameters' start, with ``adapted``.
        """
        n = self.n
        zeros = casadi.DM.zeros if _is_casadi(q0) or _is_casadi(pi_hat) else np.zeros
        return self.pack(q0, qd0, zeros(n), 0, -1, zeros(2 * n), sums, pi_hat)

    def _optional(self, sums, pi_hat) -> list:
        """``sums`` and ``pi_hat`` where the layout has them (None where it has not)."""
        out = []
        for value, size, name in ((sums, self.sums_size, "sums"), (pi_hat, self.adapted, "pi_hat")):
            if (value is None) != (size == 0):
                raise InputError(f"{name}: this layout carries {size} values; give "
                                 f"{'them' if size else 'None'}")
            out += [] if size == 0 else [value]
        return out


def _is_casadi(value) -> bool:
    return isinstance(value, (casadi.SX, casadi.MX, casadi.DM))


def _stack(parts):
    """The parts one under the other: a CasADi column if any part is CasADi, else a NumPy vector."""
    if any(_is_casadi(p) for p in parts):
        return casadi.vertcat(*parts)
    return np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])
