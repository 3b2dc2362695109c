"""The regressor of the dynamics and the base parameters.

Every term of ``tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)`` is linear in
the dynamic parameters ``pi``, so ``tau = Y(q, qd, qdd) pi`` exactly.  For
joint i, ``pi`` holds 14 entries, in this order:

=========  ==========  ============================================================
name       unit        meaning
=========  ==========  ============================================================
``M_i``    kg          mass of link i (the payload folded into the last link)
``MX_i``   kg m        first moment ``m c``, x in frame i (also ``MY_i``, ``MZ_i``)
``LXX_i``  kg m^2      inertia about the origin of frame i, frame-i axes, in the
                       order ``LXX, LYY, LZZ, LXY, LYZ, LXZ`` (tensor elements)
``IA_i``   kg m^2      armature, the reflected motor inertia ``Jm G^2``
``FV_i``   N m s       viscous friction ``B G^2``
``FCP_i``  N m         Coulomb friction for qd > 0, ``|G| Tcp``
``FCN_i``  N m         Coulomb friction for qd < 0, ``|G| Tcn``
=========  ==========  ============================================================

(for a prismatic joint N for N m and kg for kg m^2 in the last four rows).
The columns of ``Y`` for the first eleven are derivatives of the recursive
Newton–Euler torques of the tape (`recursive.Tape.derivatives`, forward
mode: ``tau`` is linear in them, so the derivative is exact and independent
of them); those of the friction entries are ``qd_i``, ``[qd_i > 0]`` and
``[qd_i < 0]`` in row i, the branches of `lagrange.friction_torques`.

The Slotine–Li regressor ``Y_sl(q, qd, qr_d, qr_dd)`` has
``Y_sl pi = M(q) qr_dd + C(q, qd) qr_d + G(q) + F(qd)`` with the
Christoffel ``C`` of the tape and the friction at the real ``qd``; with
``qr_d = qd, qr_dd = qdd`` it is ``Y``.

The base parameters (`base_parameters`) are the combinations of ``pi``
that the torques determine: Gautier's method on ``Y`` stacked over random
states.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy

from .parameters import INERTIA_AXES, ParameterSet

__all__ = ["DynamicParameter", "Regressor", "BaseParameters", "dynamic_parameters", "derive_regressor",
           "base_parameters", "regressor_states", "PER_JOINT", "RANK_TOLERANCE"]

#: Dynamic parameters per joint.
PER_JOINT = 14
#: A column of the stacked, column-normalised regressor is independent of the columns before it when its
#: diagonal entry of R (QR) exceeds this; the numerical rank counts the pivots above it.
RANK_TOLERANCE = 1e-8
#: Random states the regressor is stacked over, per dynamic parameter.
STATES_PER_PARAMETER = 3
#: The seed of those states.
SEED = 20_240_612


@dataclass(frozen=True)
class DynamicParameter:
    """One entry of ``pi``: its name, unit, meaning, symbol and value in terms of ``p``."""

    name: str
    unit: str
    description: str
    symbol: sympy.Symbol
    value: sympy.Expr


@dataclass(frozen=True)
class Regressor:
    """``Y`` and ``Y_sl`` (n x 14 n, row-major) over the tape's symbols, and the dynamic parameters."""

    parameters: tuple[DynamicParameter, ...]
    qr_d: tuple[sympy.Symbol, ...]
    qr_dd: tuple[sympy.Symbol, ...]
    Y: tuple[sympy.Expr, ...]
    Y_sl: tuple[sympy.Expr, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters ``pi_b = K pi``.

    ``columns`` (n_b) index the kept columns of ``Y`` (``Y_b = Y[:, columns]``,
    ``tau = Y_b pi_b``); ``K`` (n_b x 14 n) holds exact SymPy numbers
    (rationals where the robot's lengths give them, else floats of 12
    significant digits); ``expressions`` read ``"LZZ_1R = LZZ_1 + IA_1 + ..."``.
    """

    names: tuple[str, ...]
    columns: tuple[int, ...]
    K: tuple[tuple[sympy.Expr, ...], ...]
    expressions: tuple[str, ...]
    rank_tolerance: float
    states: int


def dynamic_parameters(robot, params: ParameterSet) -> tuple[DynamicParameter, ...]:
    """The 14 n dynamic parameters of ``robot``, each with its value in ``p`` (the payload in the last link)."""
    values = dict(params.barycentric_values(robot.tool.xyz))
    out = []
    for i, (link, lp, bp) in enumerate(zip(robot.links, params.links, params.barycentric), start=1):
        force, rot = ("N", "kg") if link.joint == "prismatic" else ("N m", "kg m^2")
        entries = [(bp.mass, "kg", f"mass of link {i}")]
        entries += [(s, "kg m", f"first moment of link {i} (mass times centre of mass), {ax} in frame {i}")
                    for s, ax in zip(bp.first, "xyz")]
        entries += [(s, "kg m^2", f"inertia of link {i} about the origin of frame {i}, {ax}")
                    for s, ax in zip(bp.inertia, INERTIA_AXES)]
        entries.append((bp.armature, rot, f"armature of joint {i}, Jm G^2"))
        out += [DynamicParameter(str(s), unit, text, s, values[s]) for s, unit, text in entries]
        friction = [("FV", force + " s", "viscous friction", lp.B * lp.G**2, "B G^2"),
                    ("FCP", force, "Coulomb friction for qd > 0", sympy.Abs(lp.G) * lp.Tcp, "|G| Tcp"),
                    ("FCN", force, "Coulomb friction for qd < 0", sympy.Abs(lp.G) * lp.Tcn, "|G| Tcn")]
        out += [DynamicParameter(f"{stem}_{i}", unit, f"{text} of joint {i}, {formula}",
                                 sympy.Symbol(f"{stem}_{i}", real=True), value)
                for stem, unit, text, value, formula in friction]
    return tuple(out)


def _friction_columns(n: int, i: int, qd) -> list[sympy.Expr]:
    """Row i's entries in the friction columns of every joint (``FV_j, FCP_j, FCN_j``)."""
    out = []
    for j in range(n):
        if j != i:
            out.append((sympy.Integer(0),) * 3)
        else:
            out.append((qd[i], sympy.Piecewise((1, qd[i] > 0), (0, True)), sympy.Piecewise((1, qd[i] < 0), (0, True))))
    return out


def _assemble(tape, outputs, params: ParameterSet, qd) -> tuple[sympy.Expr, ...]:
    """The n x 14 n regressor (row-major) of ``outputs`` (linear in the barycentric symbols; friction added)."""
    n = len(outputs)
    wrt = [s for bp in params.barycentric for s in bp.symbols()]
    J = tape.derivatives(list(outputs), wrt)
    rows = []
    for i in range(n):
        friction = _friction_columns(n, i, qd)
        for j in range(n):
            rows += J[i][11 * j:11 * (j + 1)] + list(friction[j])
    return tuple(sympy.sympify(e) for e in rows)


def derive_regressor(robot, params: ParameterSet, recursive, qd) -> Regressor:
    """``Y`` and ``Y_sl`` on the tape of ``recursive`` (`recursive.derive_recursive`).

    ``Y`` differentiates the tape's ``tau``; ``Y_sl`` differentiates
    ``M qr_dd + C qr_d + G`` (new symbols ``qr_d1.., qr_dd1..``).  The
    derivatives are new assignments of the tape.
    """
    tape = recursive.tape
    n = len(qd)
    qr_d = tuple(sympy.Symbol(f"qr_d{i}", real=True) for i in range(1, n + 1))
    qr_dd = tuple(sympy.Symbol(f"qr_dd{i}", real=True) for i in range(1, n + 1))
    # the friction does not depend on the barycentric symbols: its columns are added by hand
    Y = _assemble(tape, recursive.tau, params, qd)
    sl = [tape.let(sympy.Add(*[recursive.M[i * n + j] * qr_dd[j] + recursive.C[i * n + j] * qr_d[j]
                               for j in range(n)], recursive.G[i])) for i in range(n)]
    Y_sl = _assemble(tape, sl, params, qd)
    return Regressor(dynamic_parameters(robot, params), qr_d, qr_dd, Y, Y_sl)


#: Within a link, the order in which columns are offered to the base: a column that is a combination of
#: columns offered before it is regrouped into them (Khalil and Gautier's convention: the link's inertia
#: first, then its first moments and mass, the armature and the friction last).
_PREFERENCE = (4, 7, 9, 5, 8, 6, 1, 2, 3, 0, 10, 11, 12, 13)  # LXX LXY LXZ LYY LYZ LZZ MX MY MZ M IA FV FCP FCN


def regressor_states(robot, count: int, seed: int = SEED):
    """``count`` random states ``(q, qd, qdd)``, each of shape (count, n), from a seeded generator.

    ``q`` is uniform within the joint limits (a revolute joint's cut to one
    turn), ``qd`` and ``qdd`` uniform in [-2, 2] and [-5, 5] (both signs, so
    that both Coulomb columns are excited).  No velocity is 0: the base
    parameters are those of an arm in motion, what identification measures
    (a recording's velocities, differentiated from filtered positions, are
    never exactly 0).  Where the two Coulomb columns of a joint sum to a
    column gravity also gives (a vertical prismatic joint, the scara's third),
    they are regrouped with it, and ``Y_b pi_b`` equals the torque only while
    that joint moves.
    """
    rng = np.random.default_rng(seed)
    n = robot.n
    lo = np.array([link.q_limits[0] for link in robot.links], dtype=float)
    hi = np.array([link.q_limits[1] for link in robot.links], dtype=float)
    lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    q = rng.uniform(lo, hi, (count, n))
    qd = rng.uniform(-2.0, 2.0, (count, n))
    qdd = rng.uniform(-5.0, 5.0, (count, n))
    return q, qd, qdd


def _lengths(robot) -> list[Fraction]:
    """The robot's nonzero DH lengths as exact fractions of the decimals the robot file gives."""
    out = set()
    for link in robot.links:
        for value in (link.a, link.d):
            x = abs(float(value))
            if x > 0:
                out.add(Fraction(repr(x)))
    return sorted(out)


def _candidates(robot) -> list[Fraction]:
    """Exact coefficients a regrouping can have: +-k l, +-k l l' and +-(l^2 + l'^2), k in 1, 2, of the DH lengths."""
    lengths = _lengths(robot)
    products = set(lengths)
    products |= {a * b for a in lengths for b in lengths}
    products |= {a * a + b * b for a in lengths for b in lengths if a < b}
    products.add(Fraction(1))
    out = {k * x for x in products for k in (Fraction(1), Fraction(2), Fraction(1, 2))}
    return sorted(out | {-x for x in out})


def _snap(b: float, candidates) -> sympy.Expr:
    """``b`` as an exact candidate that reproduces it (relative 1e-9), else rounded to 12 significant digits."""
    if abs(b) < 1e-10:
        return sympy.Integer(0)
    best = min(candidates, key=lambda c: abs(float(c) - b))
    if abs(float(best) - b) <= 1e-9 * max(1.0, abs(b)):
        return sympy.Rational(best.numerator, best.denominator)
    return sympy.Float(float(f"{b:.12g}"), 15)


def _format_number(c: sympy.Expr) -> str:
    """A coefficient as a plain decimal (exact for a rational with a terminating expansion)."""
    if c.is_Rational and not c.is_Integer:
        q = c.q
        k = 0
        while q % 2 == 0 or q % 5 == 0:
            q //= 2 if q % 2 == 0 else 5
            k += 1
        if q == 1:
            digits = max(k, 1)
            text = str(int(sympy.Abs(c) * 10**digits)).rjust(digits + 1, "0")
            text = f"{text[:-digits]}.{text[-digits:]}".rstrip("0").rstrip(".")
            return ("-" if c < 0 else "") + text
    return f"{float(c):.12g}"


def _expression(name: str, kept: int, row, names) -> str:
    """``"name = pi_kept + c pi_j + ..."``: the kept parameter first, then the regrouped ones in the order of pi."""
    terms = []
    for j in [kept] + [j for j in range(len(names)) if j != kept]:
        c, pname = row[j], names[j]
        if c == 0:
            continue
        text = "" if abs(c) == 1 else _format_number(sympy.Abs(c)) + " "
        sign = "-" if c < 0 else "+"
        terms.append((sign, text + pname))
    body = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    body += "".join(f" {sign} {t}" for sign, t in terms[1:])
    return f"{name} = {body}"


def base_parameters(robot, names, evaluate, seed: int = SEED) -> BaseParameters:
    """The base parameters by Gautier's method on ``Y`` stacked over seeded random states.

    Parameters
    ----------
    robot : Robot
        The description (joint limits, DH lengths).
    names : sequence of str
        The dynamic parameters (14 n).
    evaluate : callable
        ``evaluate(q, qd, qdd)`` -> ``Y`` of shape (N, n, 14 n) for states of shape (N, n).
    seed : int
        Of the random states (`regressor_states`).

    Notes
    -----
    ``W`` (N n x 14 n) is ``Y`` stacked over N = `STATES_PER_PARAMETER` x 14
    states with its columns scaled to unit norm.  Its numerical rank is the
    number of pivots of a QR with column pivoting above `RANK_TOLERANCE`
    times the first.  The columns are then offered in the order of
    `_PREFERENCE`, link by link: one is kept when its distance to the
    columns kept before it (the diagonal of R, QR without pivoting) exceeds
    `RANK_TOLERANCE`, so that the choice follows the convention rather than
    the column norms; the two counts must agree.  With ``W1, W2`` the kept
    and the other columns (unscaled), ``W2 = W1 beta`` and
    ``pi_b = pi_1 + beta pi_2``, that is ``K = [I beta] P^T``.  Each entry of
    ``beta`` is snapped to an exact product of the robot's DH lengths that
    reproduces it, else rounded to 12 significant digits, and the snapped
    ``K`` is checked to reproduce the torques.
    """
    import scipy.linalg

    n = robot.n
    m = PER_JOINT * n
    count = STATES_PER_PARAMETER * m
    q, qd, qdd = regressor_states(robot, count, seed)
    W = np.asarray(evaluate(q, qd, qdd), dtype=float).reshape(count * n, m)
    norms = np.linalg.norm(W, axis=0)
    nonzero = norms > 1e-12 * norms.max()
    scaled = np.where(nonzero, W / np.where(nonzero, norms, 1.0), 0.0)
    _, R, _ = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R))
    rank = int(np.sum(diagonal > RANK_TOLERANCE * diagonal[0]))
    order = [PER_JOINT * j + k for j in range(n) for k in _PREFERENCE]
    R = np.linalg.qr(scaled[:, order], mode="r")
    kept = sorted(c for c, r in zip(order, np.abs(np.diag(R))) if r > RANK_TOLERANCE and nonzero[c])
    if len(kept) != rank:
        raise ValueError(f"base parameters: the columns kept in order ({len(kept)}) differ from the numerical rank "
                         f"of the regressor ({rank}); the tolerance {RANK_TOLERANCE:g} does not separate them")
    others = [c for c in range(m) if c not in set(kept)]
    beta = np.linalg.lstsq(W[:, kept], W[:, others], rcond=None)[0] if others else np.zeros((rank, 0))
    candidates = _candidates(robot)
    K = [[sympy.Integer(0)] * m for _ in range(rank)]
    for r, c in enumerate(kept):
        K[r][c] = sympy.Integer(1)
        for k, other in enumerate(others):
            K[r][other] = _snap(float(beta[r, k]), candidates)
    K_float = np.array([[float(x) for x in row] for row in K])
    residual = np.linalg.norm(W[:, kept] @ K_float - W) / np.linalg.norm(W)
    if not residual < 1e-9:
        raise ValueError(f"base parameters: the regrouping does not reproduce the regressor (relative residual "
                         f"{residual:.3g})")
    base_names = tuple(names[c] + ("R" if sum(1 for x in K[r] if x != 0) > 1 else "") for r, c in enumerate(kept))
    expressions = tuple(_expression(b, c, K[r], names) for r, (b, c) in enumerate(zip(base_names, kept)))
    return BaseParameters(base_names, tuple(kept), tuple(tuple(row) for row in K), expressions, RANK_TOLERANCE,
                          count)
