"""INTERIM (to be replaced by generated functions): the regressor built at runtime by CasADi.

tau is linear in the dynamic parameters pi, so Y = d tau / d pi, taken through the
map p(pi) at a nominal pi (unit masses), is exact up to rounding.
"""
from __future__ import annotations

import casadi
import numpy as np

AXES = ("XX", "YY", "ZZ", "XY", "YZ", "XZ")
PER_JOINT = 14


def names(n):
    out = []
    for i in range(1, n + 1):
        out += [f"M_{i}", f"MX_{i}", f"MY_{i}", f"MZ_{i}"] + [f"L{a}_{i}" for a in AXES]
        out += [f"IA_{i}", f"FV_{i}", f"FCP_{i}", f"FCN_{i}"]
    return tuple(out)


def _tensor(v):
    xx, yy, zz, xy, yz, xz = v
    return casadi.vertcat(casadi.horzcat(xx, xy, xz), casadi.horzcat(xy, yy, yz), casadi.horzcat(xz, yz, zz))


def _flat6(T):
    return [T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[1, 2], T[0, 2]]


def pi_of_p(model, p):
    """pi (14 n) from p, the payload in the last link."""
    n = model.n
    tool = casadi.DM(model.manifest["tool"]["xyz"])
    payload = p[15 * n]
    out = []
    for i in range(n):
        b = 15 * i
        m, c, I6 = p[b], p[b + 1:b + 4], [p[b + 4 + k] for k in range(6)]
        Jm, G, B, Tcp, Tcn = (p[b + 10 + k] for k in range(5))
        L = _tensor(I6) + m * (casadi.dot(c, c) * casadi.DM.eye(3) - casadi.mtimes(c, c.T))
        h = m * c
        if i == n - 1:
            m = m + payload
            h = h + payload * tool
            L = L + payload * (casadi.dot(tool, tool) * casadi.DM.eye(3) - casadi.mtimes(tool, tool.T))
        out += [m, h[0], h[1], h[2]] + _flat6(L) + [Jm * G**2, B * G**2, casadi.fabs(G) * Tcp, casadi.fabs(G) * Tcn]
    return casadi.vertcat(*out)


def p_of_pi(model, pi, p):
    """A p with these pi (payload 0; gear ratios and gravity from p)."""
    n = model.n
    out = []
    for i in range(n):
        b = PER_JOINT * i
        m, h, L6 = pi[b], pi[b + 1:b + 4], [pi[b + 4 + k] for k in range(6)]
        IA, FV, FCP, FCN = (pi[b + 10 + k] for k in range(4))
        G = p[15 * i + 11]
        c = h / m
        Ic = _tensor(L6) - (casadi.dot(h, h) * casadi.DM.eye(3) - casadi.mtimes(h, h.T)) / m
        out += [m, c[0], c[1], c[2]] + _flat6(Ic) + [IA / G**2, G, FV / G**2, FCP / casadi.fabs(G),
                                                     FCN / casadi.fabs(G)]
    out += [0] + [p[15 * n + 1 + k] for k in range(3)]
    return casadi.vertcat(*out)


def _nominal(n):
    pi = []
    for _ in range(n):
        pi += [1.0, 0.1, 0.2, 0.3, 2.0, 2.1, 2.2, 0.1, 0.2, 0.3, 1.0, 1.0, 1.0, -1.0]
    return casadi.DM(pi)


def functions(model):
    n, P = model.n, len(model.params)
    q, qd, qdd, qrd, qrdd = (casadi.SX.sym(s, n) for s in ("q", "qd", "qdd", "qr_d", "qr_dd"))
    p = casadi.SX.sym("p", P)
    pi = casadi.SX.sym("pi", PER_JOINT * n)
    pp = p_of_pi(model, pi, p)
    tau = model.casadi("inverse_dynamics")(q, qd, qdd, pp)
    sl = (casadi.mtimes(model.casadi("mass_matrix")(q, pp), qrdd)
          + casadi.mtimes(model.casadi("coriolis_matrix")(q, qd, pp), qrd)
          + model.casadi("gravity")(q, pp) + model.casadi("friction")(qd, pp))
    nominal = _nominal(n)
    Y = casadi.substitute(casadi.jacobian(tau, pi), pi, nominal)
    Ysl = casadi.substitute(casadi.jacobian(sl, pi), pi, nominal)
    return {
        "regressor": casadi.Function("regressor", [q, qd, qdd, p], [Y], ["q", "qd", "qdd", "p"], ["Y"]),
        "regressor_sl": casadi.Function("regressor_sl", [q, qd, qrd, qrdd, p], [Ysl],
                                        ["q", "qd", "qr_d", "qr_dd", "p"], ["Y_sl"]),
        "dynamic_parameters": casadi.Function("dynamic_parameters", [p], [pi_of_p(model, p)], ["p"], ["pi"]),
    }


def base_parameters(model, seed=0, samples=None):
    """Gautier's QR with column pivoting of Y stacked over random states."""
    import scipy.linalg

    n = model.n
    N = samples or max(50, 4 * PER_JOINT * n)
    rng = np.random.default_rng(seed)
    lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
    q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), (N, n))
    qd = rng.uniform(-2, 2, (N, n))
    qdd = rng.uniform(-5, 5, (N, n))
    f = functions(model)["regressor"].map(N)
    Y = np.array(f(q.T, qd.T, qdd.T, model.params), dtype=float)  # n x (N * 14n)
    Y = np.vstack([Y[:, k * PER_JOINT * n:(k + 1) * PER_JOINT * n] for k in range(N)])
    _, R, perm = scipy.linalg.qr(Y, pivoting=True, mode="economic")
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > 1e-8 * d[0]))
    independent = np.sort(perm[:rank])
    dependent = np.array([j for j in range(Y.shape[1]) if j not in set(independent)], dtype=int)
    Y1, Y2 = Y[:, independent], Y[:, dependent]
    beta = np.linalg.lstsq(Y1, Y2, rcond=None)[0] if len(dependent) else np.zeros((rank, 0))
    beta[np.abs(beta) < 1e-9] = 0.0
    K = np.zeros((rank, Y.shape[1]))
    K[np.arange(rank), independent] = 1.0
    if len(dependent):
        K[:, dependent] = beta
    return independent, K
