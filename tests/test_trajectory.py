"""Trajectories and inverse kinematics, against textbook formulas and an independent DH forward kinematics."""
from __future__ import annotations

import math
import subprocess
import sys
import types

import casadi
import numpy as np
import pytest

import rrr_sym
from rrr_sym.trajectory import (
    Cubic,
    Quintic,
    Trapezoidal,
    ViaPoints,
    numeric_ik,
    point_to_point,
    rrr_ik,
    rrr_ik_all,
    task_space_move,
    within_limits,
)

Q0 = np.array([0.2, -0.5, 1.0])
QF = np.array([1.4, 0.3, -0.6])


@pytest.fixture(scope="module")
def rrr():
    return rrr_sym.load("rrr")


@pytest.fixture(scope="module")
def puma():
    return rrr_sym.load("puma560")


def all_moves():
    return [
        Quintic(Q0, QF, 2.0, t0=0.5),
        Cubic(Q0, QF, 1.5, t0=-0.25),
        Trapezoidal(Q0, QF, duration=3.0, t0=1.0),
        Trapezoidal(Q0, QF, qd_max=[2.0, 1.0, 3.0], qdd_max=4.0, t0=0.3),  # cruises
        Trapezoidal(Q0, QF, qd_max=50.0, qdd_max=[2.0, 3.0, 1.0]),  # triangular
        ViaPoints([Q0, [0.9, 0.5, 0.0], [1.0, 0.1, 0.4], QF], [0.5, 1.5, 2.0, 3.5]),
    ]


def switch_times(move):
    """Times where a derivative of the move may jump (segment or phase boundaries)."""
    if isinstance(move, ViaPoints):
        return list(move.times)
    ends = [move.t0, move.t0 + move.duration]
    if isinstance(move, Trapezoidal):
        ends += [move.t0 + move.blend_time, move.t0 + move.duration - move.blend_time]
    return ends


def dh_origins(manifest, q):
    """Origins of the base, frames 1..n and the tool point from the manifest's DH table (textbook DH)."""

    def rot_z(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rot_x(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def trans(x, y, z):
        T = np.eye(4)
        T[:3, 3] = x, y, z
        return T

    T = np.eye(4)
    out = [T[:3, 3].copy()]
    for joint, qi in zip(manifest["joints"], q):
        theta, d = joint["theta"], joint["d"]
        if joint["type"] == "revolute":
            theta += qi
        else:
            d += qi
        if manifest["convention"] == "standard":  # Rz(theta) Tz(d) Tx(a) Rx(alpha)
            A = rot_z(theta) @ trans(0, 0, d) @ trans(joint["a"], 0, 0) @ rot_x(joint["alpha"])
        else:  # modified (Craig): Rx(alpha) Tx(a) Rz(theta) Tz(d)
            A = rot_x(joint["alpha"]) @ trans(joint["a"], 0, 0) @ rot_z(theta) @ trans(0, 0, d)
        T = T @ A
        out.append(T[:3, 3].copy())
    out.append((T @ np.append(manifest["tool"]["xyz"], 1.0))[:3])
    return np.array(out)


def origins(model, q):
    """frame_origins(q) when the model has it (checked against the DH reference), else the DH reference."""
    ref = dh_origins(model.manifest, q)
    if any(f["name"] == "frame_origins" for f in model.manifest["functions"]):
        got = model.frame_origins(q)
        np.testing.assert_allclose(got, ref, atol=1e-12)
        return got
    return ref


# -- point-to-point: boundary conditions and textbook formulas ----------------------------------
def test_quintic_matches_textbook_polynomial_and_boundaries():
    T, t0 = 2.0, 0.5
    move = Quintic(Q0, QF, T, t0=t0)
    D = QF - Q0
    t = np.linspace(t0, t0 + T, 41)
    tau = ((t - t0) / T)[:, None]
    q, qd, qdd = move.evaluate(t)
    np.testing.assert_allclose(q, Q0 + D * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), atol=1e-14)
    np.testing.assert_allclose(qd, D * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T, atol=1e-13)
    np.testing.assert_allclose(qdd, D * (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2, atol=1e-13)
    for when, pose in ((t0, Q0), (t0 + T, QF)):
        q, qd, qdd = move.evaluate(when)
        assert q.shape == qd.shape == qdd.shape == (3,)
        np.testing.assert_allclose(q, pose, atol=1e-15)
        np.testing.assert_allclose(qd, 0, atol=1e-15)
        np.testing.assert_allclose(qdd, 0, atol=1e-15)


def test_quintic_peak_velocity_is_15_8_D_over_T():
    T = 1.7
    move = Quintic(Q0, QF, T)
    _, qd, qdd = move.evaluate(np.linspace(0, T, 20001))
    np.testing.assert_allclose(np.abs(qd).max(axis=0), 15 / 8 * np.abs(QF - Q0) / T, rtol=1e-12)
    np.testing.assert_allclose(np.abs(qdd).max(axis=0), 10 / math.sqrt(3) * np.abs(QF - Q0) / T**2, rtol=1e-6)
    np.testing.assert_allclose(move.evaluate(T / 2)[1], 15 / 8 * (QF - Q0) / T, rtol=1e-14)


def test_cubic_matches_textbook_polynomial_and_boundaries():
    T = 1.5
    move = Cubic(Q0, QF, T)
    D = QF - Q0
    t = np.linspace(0, T, 31)[:, None]
    a2, a3 = 3 * D / T**2, -2 * D / T**3
    q, qd, qdd = move.evaluate(t.ravel())
    np.testing.assert_allclose(q, Q0 + a2 * t**2 + a3 * t**3, atol=1e-14)
    np.testing.assert_allclose(qd, 2 * a2 * t + 3 * a3 * t**2, atol=1e-13)
    np.testing.assert_allclose(qdd, 2 * a2 + 6 * a3 * t, atol=1e-13)
    np.testing.assert_allclose(move.evaluate(0.0)[1], 0, atol=1e-15)
    np.testing.assert_allclose(move.evaluate(T)[1], 0, atol=1e-15)
    np.testing.assert_allclose(move.evaluate(T)[0], QF, atol=1e-15)
    # in the hold the acceleration is zero, at the ends it is the value from inside
    np.testing.assert_allclose(move.evaluate([-0.1, T + 0.1])[2], 0, atol=0)
    np.testing.assert_allclose(move.evaluate(0.0)[2], 6 * D / T**2, rtol=1e-14)


def test_lspb_with_duration_is_corkes_default():
    T = 3.0
    move = Trapezoidal(Q0, QF, duration=T)
    D = QF - Q0
    V = 1.5 * D / T  # Corke: V = 1.5 (qf - q0) / T, tb = (q0 - qf + V T) / V
    tb = (Q0[0] - QF[0] + V[0] * T) / V[0]
    assert move.blend_time == pytest.approx(tb, rel=1e-14) == pytest.approx(T / 3)
    np.testing.assert_allclose(move.cruise_velocity, V, rtol=1e-14)
    t = np.linspace(0, T, 3001)
    q, qd, qdd = move.evaluate(t)
    np.testing.assert_allclose(np.abs(qd).max(axis=0), np.abs(V), rtol=1e-12)
    blend = t <= tb
    np.testing.assert_allclose(q[blend], Q0 + V / (2 * tb) * t[blend, None] ** 2, atol=1e-14)
    cruise = (t > tb) & (t < T - tb)
    np.testing.assert_allclose(q[cruise], (QF + Q0 - V * T) / 2 + V * t[cruise, None], atol=1e-14)
    np.testing.assert_allclose(qd[cruise], np.broadcast_to(V, qd[cruise].shape), atol=1e-14)
    np.testing.assert_allclose(move.evaluate(T)[0], QF, atol=1e-15)
    np.testing.assert_allclose(move.evaluate(0.0)[1], 0, atol=1e-15)
    np.testing.assert_allclose(move.evaluate(T)[1], 0, atol=1e-15)


def test_lspb_from_limits_single_joint_is_textbook_minimum_time():
    D, V, A = 1.8, 1.2, 3.0
    move = Trapezoidal([0.3], [0.3 - D], qd_max=V, qdd_max=A)
    assert move.duration == pytest.approx(D / V + V / A, rel=1e-14)
    assert move.blend_time == pytest.approx(V / A, rel=1e-14)
    _, qd, qdd = move.evaluate(np.linspace(0, move.duration, 4001))
    assert np.abs(qd).max() == pytest.approx(V, rel=1e-14) == pytest.approx(abs(move.cruise_velocity[0]))
    assert np.abs(qdd).max() == pytest.approx(A, rel=1e-14)


def test_lspb_from_limits_same_binding_joint_is_its_textbook_time():
    qd_max, qdd_max = np.array([1.0, 2.0, 3.0]), np.array([2.0, 5.0, 5.0])
    move = Trapezoidal(Q0, QF, qd_max=qd_max, qdd_max=qdd_max)
    D = np.abs(QF - Q0)  # joint 0 is the slowest in velocity and in acceleration
    assert np.argmax(D / qd_max) == np.argmax(D / qdd_max) == 0
    alone = np.where(D * qdd_max >= qd_max**2, D / qd_max + qd_max / qdd_max, 2 * np.sqrt(D / qdd_max))
    assert move.duration == pytest.approx(alone.max(), rel=1e-14) == pytest.approx(D[0] / 1.0 + 1.0 / 2.0)


def test_lspb_from_limits_in_sync_respects_limits_with_both_active():
    qd_max = np.array([2.0, 1.0, 3.0])
    qdd_max = np.array([4.0, 4.0, 4.0])
    move = Trapezoidal(Q0, QF, qd_max=qd_max, qdd_max=qdd_max, t0=0.2)
    t = np.linspace(0.2, 0.2 + move.duration, 4001)
    _, qd, qdd = move.evaluate(t)
    peak_v, peak_a = np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)
    np.testing.assert_allclose(peak_v, np.abs(move.cruise_velocity), rtol=1e-12)
    np.testing.assert_allclose(peak_a, np.abs(move.acceleration), rtol=1e-14)
    assert np.all(peak_v <= qd_max * (1 + 1e-12)) and np.all(peak_a <= qdd_max * (1 + 1e-12))
    # One shared profile: a shorter move needs a higher normalised cruise speed or acceleration, and
    # here one joint is at its velocity limit and another at its acceleration limit.
    assert np.isclose(peak_v / qd_max, 1, rtol=1e-12).any() and np.isclose(peak_a / qdd_max, 1, rtol=1e-14).any()
    # the joints move in sync: the same fraction of their distance at every time
    s = (move.evaluate(t)[0] - Q0) / (QF - Q0)
    np.testing.assert_allclose(s, np.broadcast_to(s[:, :1], s.shape), atol=1e-14)


def test_lspb_triangular_when_cruise_speed_is_never_reached():
    move = Trapezoidal([0.0], [2.0], qd_max=10.0, qdd_max=2.0)
    assert move.duration == pytest.approx(2 * math.sqrt(2.0 / 2.0), rel=1e-14)
    assert move.blend_time == pytest.approx(move.duration / 2, rel=1e-14)
    _, qd, qdd = move.evaluate(np.linspace(0, move.duration, 2001))
    assert np.abs(qd).max() == pytest.approx(math.sqrt(2.0 * 2.0), rel=1e-6)  # sqrt(D A)
    assert np.abs(qdd).max() == pytest.approx(2.0, rel=1e-14)


def test_lspb_reported_shortest_duration_is_feasible():
    with pytest.raises(ValueError, match=r"q\[0\] exceeds qd_max\[0\] = 1") as err:
        Trapezoidal([0.0, 0.0], [3.0, 1.0], duration=2.0, qd_max=[1.0, 5.0])
    assert "peak velocity 2.25 is 1.25 (125%) above" in str(err.value)
    shortest = float(err.value.args[0].split("for this profile is ")[1].split(" s")[0])
    assert shortest == pytest.approx(4.5, rel=1e-5)
    Trapezoidal([0.0, 0.0], [3.0, 1.0], duration=shortest, qd_max=[1.0, 5.0])
    with pytest.raises(ValueError, match=r"q\[1\] exceeds qdd_max\[1\] = 0.5: its peak acceleration 1.125 .*"
                                         r"minimum-time profile"):
        Trapezoidal([0.0, 0.0], [0.0, 1.0], duration=2.0, qd_max=9.0, qdd_max=[9.0, 0.5])


# -- every trajectory: holds, continuity, derivatives, CasADi ------------------------------------
@pytest.mark.parametrize("move", all_moves(), ids=lambda m: type(m).__name__)
def test_holds_before_start_and_after_end(move):
    start, end = move.t0, move.t0 + move.duration
    first, last = move.evaluate(start)[0], move.evaluate(end)[0]
    q, qd, qdd = move.evaluate(np.array([start - 10.0, start - 1e-3, end + 1e-3, end + 10.0, 1e9, -np.inf, np.inf]))
    assert q.shape == (7, 3) and np.isfinite(q).all()
    np.testing.assert_allclose(q[[0, 1, 5]], np.broadcast_to(first, (3, 3)), atol=0)
    np.testing.assert_allclose(q[[2, 3, 4, 6]], np.broadcast_to(last, (4, 3)), atol=0)
    np.testing.assert_allclose(first, Q0, atol=1e-15)
    np.testing.assert_allclose(last, QF, atol=1e-15)
    assert not qd.any() and not qdd.any()


@pytest.mark.parametrize("move", all_moves(), ids=lambda m: type(m).__name__)
def test_derivatives_are_finite_differences(move):
    t = np.linspace(move.t0 - 0.3, move.t0 + move.duration + 0.3, 97)
    t = t[np.min(np.abs(t[:, None] - np.array(switch_times(move))[None]), axis=1) > 1e-3]
    h = 1e-6
    q_p, qd_p, _ = move.evaluate(t + h)
    q_m, qd_m, _ = move.evaluate(t - h)
    _, qd, qdd = move.evaluate(t)
    np.testing.assert_allclose(qd, (q_p - q_m) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(qdd, (qd_p - qd_m) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("move", all_moves(), ids=lambda m: type(m).__name__)
def test_position_and_velocity_continuous_at_boundaries(move):
    for tk in switch_times(move):
        left = move.evaluate(np.nextafter(tk, -np.inf))
        right = move.evaluate(np.nextafter(tk, np.inf))
        at = move.evaluate(tk)
        for k in (0, 1):  # the cubic's and the LSPB's acceleration jump by design
            np.testing.assert_allclose(left[k], right[k], atol=1e-9)
            np.testing.assert_allclose(at[k], right[k], atol=1e-9)


def test_via_points_continuous_to_acceleration_and_pass_through():
    points = np.array([Q0, [0.9, 0.5, 0.0], [1.0, 0.1, 0.4], QF])
    times = np.array([0.5, 1.5, 2.0, 3.5])
    move = ViaPoints(points, times)
    assert move.t0 == 0.5 and move.duration == 3.0
    for k, tk in enumerate(times):
        left = move.evaluate(np.nextafter(tk, -np.inf))
        right = move.evaluate(np.nextafter(tk, np.inf))
        for a, b in zip(left, right):
            np.testing.assert_allclose(a, b, atol=1e-9)
        q, qd, qdd = move.evaluate(tk)
        np.testing.assert_allclose(q, points[k], atol=1e-14)
        np.testing.assert_allclose(qdd, 0, atol=1e-12)
        np.testing.assert_allclose(qd, move.velocities[k], atol=1e-13)


def test_via_point_velocity_heuristic():
    points = np.array([[0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [3.0, 1.0, 1.0], [4.0, 1.5, 0.0]])
    move = ViaPoints(points, [0.0, 1.0, 2.0, 4.0])
    # slopes: [1, 2, 0], [2, -1, 0], [0.5, 0.25, -0.5]
    expected = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [1.25, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(move.velocities, expected, atol=1e-15)
    np.testing.assert_allclose(move.evaluate(1.0)[1], expected[1], atol=1e-14)


def test_via_points_with_two_points_is_the_quintic():
    via = ViaPoints([Q0, QF], [0.5, 2.5])
    quintic = Quintic(Q0, QF, 2.0, t0=0.5)
    t = np.linspace(0, 3, 61)
    for a, b in zip(via.evaluate(t), quintic.evaluate(t)):
        np.testing.assert_allclose(a, b, atol=1e-13)


@pytest.mark.parametrize("move", all_moves(), ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("sym", [casadi.SX, casadi.MX])
def test_casadi_agrees_with_evaluate(move, sym):
    t = sym.sym("t")
    q, qd, qdd = move.casadi(t)
    assert all(isinstance(x, sym) and x.shape == (3, 1) for x in (q, qd, qdd))
    f = casadi.Function("trajectory", [t], [q, qd, qdd])
    times = np.concatenate([
        np.linspace(move.t0 - 1, move.t0 + move.duration + 1, 57),
        switch_times(move),
        [move.t0 - 1e6, move.t0 + move.duration + 1e6],
    ])
    expected = move.evaluate(times)
    got = f.map(len(times))(times[None, :])
    for a, b in zip(got, expected):
        np.testing.assert_allclose(np.array(a).T, b, rtol=0, atol=1e-12)


def test_casadi_trajectory_is_differentiable_in_t():
    move = Quintic(Q0, QF, 2.0)
    t = casadi.SX.sym("t")
    q, qd, _ = move.casadi(t)
    dq = casadi.Function("dq", [t], [casadi.jacobian(q, t)])
    for tt in (0.3, 1.0, 1.7):
        np.testing.assert_allclose(np.array(dq(tt)).ravel(), move.evaluate(tt)[1], atol=1e-12)


# -- constant trajectories and point_to_point ------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda q: Quintic(q, q, 0.0),
    lambda q: Quintic(q, q, 2.0),
    lambda q: Cubic(q, q, 0.0),
    lambda q: Trapezoidal(q, q, duration=0.0),
    lambda q: Trapezoidal(q, q, qd_max=1.0, qdd_max=1.0),
    lambda q: point_to_point("quintic", q, q, qd_max=1.0),
])
def test_constant_when_q0_equals_qf(make):
    move = make(Q0)
    q, qd, qdd = move.evaluate(np.linspace(-1, 3, 9))
    np.testing.assert_array_equal(q, np.broadcast_to(Q0, (9, 3)))
    assert not qd.any() and not qdd.any()
    t = casadi.SX.sym("t")
    f = casadi.Function("f", [t], list(move.casadi(t)))
    np.testing.assert_array_equal(np.array(f(0.7)[0]).ravel(), Q0)


def test_point_to_point_kinds_and_limits():
    assert isinstance(point_to_point("quintic", Q0, QF, 2.0), Quintic)
    assert isinstance(point_to_point("cubic", Q0, QF, 2.0), Cubic)
    assert isinstance(point_to_point("trapezoidal", Q0, QF, 2.0, t0=1.0), Trapezoidal)
    lspb = point_to_point("trapezoidal", Q0, QF, qd_max=1.0, qdd_max=2.0)
    assert lspb.duration == pytest.approx(Trapezoidal(Q0, QF, qd_max=1.0, qdd_max=2.0).duration)
    # the shortest quintic within the limits: 15/8 D / T <= V and 10/sqrt(3) D / T^2 <= A
    quick = point_to_point("quintic", Q0, QF, qd_max=1.0, qdd_max=2.0)
    D = np.abs(QF - Q0).max()
    assert quick.duration == pytest.approx(max(15 / 8 * D, math.sqrt(10 / math.sqrt(3) * D / 2.0)), rel=1e-14)
    with pytest.raises(ValueError, match=r"unknown kind 'linear'; expected one of quintic, cubic, trapezoidal"):
        point_to_point("linear", Q0, QF, 1.0)
    with pytest.raises(ValueError, match=r"point_to_point\('cubic'\): q\[2\] exceeds qd_max\[2\] = 0.1"):
        point_to_point("cubic", Q0, QF, 1.0, qd_max=0.1)
    with pytest.raises(ValueError, match=r"unknown keyword 'v_max'"):
        point_to_point("cubic", Q0, QF, 1.0, v_max=0.1)
    with pytest.raises(ValueError, match=r"give a duration"):
        point_to_point("quintic", Q0, QF)


# -- error paths ------------------------------------------------------------------------------------
@pytest.mark.parametrize("call, message", [
    (lambda: Quintic(Q0, QF, 0.0), r"Quintic: duration must be > 0 when q0 != qf, got 0.0"),
    (lambda: Quintic(Q0, QF, -1.0), r"Quintic: duration must be > 0 when q0 != qf, got -1.0"),
    (lambda: Quintic(Q0, Q0, -1.0), r"Quintic: duration must be >= 0, got -1.0"),
    (lambda: Cubic(Q0, QF, math.inf), r"Cubic: duration must be finite"),
    (lambda: Cubic(Q0, QF[:2], 1.0), r"Cubic: q0 and qf must have the same length .* got 3 and 2"),
    (lambda: Quintic([0.0, math.nan], [1.0, 1.0], 1.0), r"Quintic: q0 must be finite, got q0\[1\] = nan"),
    (lambda: Quintic(np.eye(2), np.eye(2), 1.0), r"Quintic: q0 must be a 1-D array .* got shape \(2, 2\)"),
    (lambda: Quintic(Q0, QF, 1.0, t0=math.nan), r"Quintic: t0 must be finite"),
    (lambda: Quintic(Q0, QF, "long"), r"Quintic: duration must be a number, got 'long'"),
    (lambda: Trapezoidal(Q0, QF), r"give a duration, or both qd_max and qdd_max .*; qd_max and qdd_max missing"),
    (lambda: Trapezoidal(Q0, QF, qd_max=1.0), r"qdd_max missing"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qd_max=-1.0), r"qd_max must be positive and finite, got qd_max\[0\] = -1"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qd_max=[1.0, 2.0]), r"qd_max must be a scalar or have shape \(3,\)"),
    # every joint exceeds it; the message names the worst, q[2] (distance 1.6: 4.5 * 1.6 / 1^2 = 7.2)
    (lambda: Trapezoidal(Q0, QF, 1.0, qdd_max=0.1),
     r"q\[2\] exceeds qdd_max\[2\] = 0.1: its peak acceleration 7.2 is 7.1 .* 8.48529 s$"),
    (lambda: ViaPoints([Q0], [0.0]), r"points must have shape \(K, n\) with K >= 2"),
    (lambda: ViaPoints([Q0, QF], [0.0, 1.0, 2.0]), r"times must have shape \(2,\), one per point"),
    (lambda: ViaPoints([Q0, QF, Q0], [0.0, 1.0, 1.0]),
     r"strictly increasing; times\[2\] = 1.0 is not after times\[1\]"),
    (lambda: ViaPoints([Q0, QF], [1.0, 0.0]), r"strictly increasing"),
    (lambda: ViaPoints([Q0, QF], [0.0, math.inf]), r"times must be finite"),
    (lambda: ViaPoints([Q0, [0, math.inf, 0]], [0.0, 1.0]), r"points must be finite, got points\[1, 1\] = inf"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate(np.ones((2, 2))), r"t must be a number or a 1-D array"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate(math.nan), r"t must not be NaN"),
    (lambda: Quintic(Q0, QF, 1.0).casadi(casadi.SX.sym("t", 2)),
     r"t must be a CasADi scalar \(1 x 1\), got shape 2 x 1"),
])
def test_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_frozen():
    move = Quintic(Q0, QF, 1.0)
    with pytest.raises(AttributeError):
        move.duration = 2.0
    with pytest.raises(ValueError):
        move.q0[0] = 5.0  # read-only arrays


# -- inverse kinematics -----------------------------------------------------------------------------
def reachable_targets(model, rng, count):
    """Tool points of random poses away from the base axis and the workspace edges (sin q3 not tiny)."""
    out = []
    while len(out) < count:
        q = rng.uniform(-3.0, 3.0, 3)
        p = model.tool_pose(q)[:3, 3]
        if abs(math.sin(q[2])) > 0.05 and math.hypot(p[0], p[1]) > 0.02:
            out.append(p)
    return out


def test_ik_all_branches_reach_random_targets(rrr):
    rng = np.random.default_rng(7)
    for target in reachable_targets(rrr, rng, 40):
        solutions = rrr_ik_all(rrr, target)
        assert set(solutions) == {("front", "up"), ("front", "down"), ("back", "up"), ("back", "down")}
        for key, q in solutions.items():
            assert q.shape == (3,) and np.all(np.abs(q) <= math.pi)
            np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], target, rtol=0, atol=1e-10, err_msg=str(key))
            np.testing.assert_allclose(dh_origins(rrr.manifest, q)[-1], target, atol=1e-10)
            np.testing.assert_array_equal(q, rrr_ik(rrr, target, *key))
        qs = list(solutions.values())
        for i in range(4):
            for j in range(i + 1, 4):
                gap = np.abs(np.angle(np.exp(1j * (qs[i] - qs[j])))).max()
                assert gap > 1e-3, "two branches coincide"


def test_elbow_up_is_above_the_shoulder_tool_line(rrr):
    rng = np.random.default_rng(8)
    for target in reachable_targets(rrr, rng, 40):
        for shoulder in ("front", "back"):
            up, down = rrr_ik(rrr, target, shoulder, "up"), rrr_ik(rrr, target, shoulder, "down")
            o_up, o_down = origins(rrr, up), origins(rrr, down)
            shoulder_pt, elbow_up, elbow_down = o_up[1], o_up[2], o_down[2]
            assert elbow_up[2] > elbow_down[2]
            # above the line: higher than the line's point with the elbow's horizontal distance from the shoulder
            h = lambda p: math.hypot(*(p - shoulder_pt)[:2]) * np.sign(np.dot((p - shoulder_pt)[:2], target[:2]))
            h_tool, z_tool = h(target), target[2] - shoulder_pt[2]
            for elbow, above in ((elbow_up, True), (elbow_down, False)):
                z_line = z_tool * h(elbow) / h_tool
                assert (elbow[2] - shoulder_pt[2] > z_line) == above
            # the docstring's sign rule for the seed arm
            assert (up[2] <= 0) == (shoulder == "front") and (down[2] >= 0) == (shoulder == "front")


def test_seed_arm_home_pose(rrr):
    np.testing.assert_allclose(rrr.tool_pose(np.zeros(3))[:3, 3], [0.55, 0.0, 0.21], atol=1e-15)
    for elbow in ("up", "down"):
        q = rrr_ik(rrr, [0.55, 0.0, 0.21], "front", elbow)
        np.testing.assert_allclose(q, 0.0, atol=1e-6)  # full stretch: the IK is ill-conditioned only in q3
        np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], [0.55, 0.0, 0.21], atol=1e-12)


def test_ik_on_the_base_axis_picks_q1_zero(rrr):
    target = [0.0, 0.0, 0.45]
    q = rrr_ik(rrr, target, "front", "up")
    assert q[0] == 0.0
    assert abs(rrr_ik(rrr, target, "back", "up")[0]) == pytest.approx(math.pi)
    for q in rrr_ik_all(rrr, target).values():
        np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], target, atol=1e-12)


@pytest.mark.parametrize("target, distance", [([1.0, 0.0, 0.21], "1"), ([0.01, 0.0, 0.21], "0.01"),
                                              ([0.0, 0.0, 0.9], "0.69")])
def test_ik_out_of_reach(rrr, target, distance):
    with pytest.raises(ValueError, match=rf"target \(.*\) is out of reach: its distance from the shoulder is "
                                         rf"{distance} m, the arm reaches from 0.05 to 0.55 m"):
        rrr_ik(rrr, target)


def test_ik_rejects_other_structures(rrr, puma):
    with pytest.raises(ValueError, match=r"'puma560' does not have .*: it has 6 joints, expected 3; use numeric_ik"):
        rrr_ik(puma, [0.5, 0.0, 0.5])
    manifest = dict(rrr.manifest)
    manifest["joints"] = [dict(j) for j in rrr.manifest["joints"]]
    manifest["joints"][1]["alpha"] = 0.1
    fake = types.SimpleNamespace(manifest=manifest)
    with pytest.raises(ValueError, match=r"alpha2 = 0.1, expected 0; use numeric_ik"):
        rrr_ik(fake, [0.3, 0.0, 0.3])
    manifest["joints"][1]["alpha"] = 0.0
    manifest["tool"] = {"xyz": [0.05, 0.02, 0.0]}
    with pytest.raises(ValueError, match=r"tool y = 0.02, expected 0"):
        rrr_ik(fake, [0.3, 0.0, 0.3])
    dh = ("a", "alpha", "d", "theta")
    manifest["joints"] = [{k: v for k, v in j.items() if k not in dh} for j in manifest["joints"]]  # an old manifest
    with pytest.raises(ValueError, match=r"no DH table .*regenerate the model folder with `make derive`"):
        rrr_ik(fake, [0.3, 0.0, 0.3])
    with pytest.raises(ValueError, match=r"shoulder must be one of front, back, got 'left'"):
        rrr_ik(rrr, [0.3, 0.0, 0.3], shoulder="left")
    with pytest.raises(ValueError, match=r"elbow must be one of up, down, got 'high'"):
        rrr_ik(rrr, [0.3, 0.0, 0.3], elbow="high")
    with pytest.raises(ValueError, match=r"rrr_ik: xyz must have length 3, got length 2"):
        rrr_ik(rrr, [0.3, 0.0])


def test_numeric_ik_rrr_and_puma(rrr, puma):
    rng = np.random.default_rng(9)
    for model in (rrr, puma):
        for _ in range(5):
            q_true = rng.uniform(-1.0, 1.0, model.n)
            target = model.tool_pose(q_true)[:3, 3]
            q = numeric_ik(model, target, q0=q_true + rng.uniform(-0.2, 0.2, model.n))
            assert np.linalg.norm(model.tool_pose(q)[:3, 3] - target) < 1e-9
    target = [0.3, 0.1, 0.4]
    q = numeric_ik(rrr, target)  # default start
    assert np.linalg.norm(rrr.tool_pose(q)[:3, 3] - target) < 1e-9
    with pytest.raises(ValueError, match=r"numeric_ik: did not converge to \(2, 0, 0\): residual 1.4\d m after "
                                         r"\d+ iterations .*the target may be out of reach"):
        numeric_ik(rrr, [2.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"numeric_ik: q0 must have length 6, got length 3"):
        numeric_ik(puma, target, q0=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"numeric_ik: tol must be > 0"):
        numeric_ik(rrr, target, tol=0.0)
    with pytest.raises(ValueError, match=r"numeric_ik: damping must be >= 0"):
        numeric_ik(rrr, target, damping=-1.0)
    with pytest.raises(ValueError, match=r"numeric_ik: max_iter must be a positive integer, got 0"):
        numeric_ik(rrr, target, max_iter=0)
    with pytest.raises(ValueError, match=r"numeric_ik: xyz must be finite"):
        numeric_ik(rrr, [0.3, math.nan, 0.1])


def test_within_limits(rrr, puma):
    assert within_limits(rrr, [0.0, 0.0, 0.0])
    assert not within_limits(rrr, [math.pi, 0.0, 0.0])  # the seed arm's limits are +-3.14159
    np.testing.assert_array_equal(within_limits(puma, [np.zeros(6), np.full(6, 3.0)]), [True, False])
    with pytest.raises(ValueError, match=r"within_limits: q must have shape \(3,\) or \(N, 3\)"):
        within_limits(rrr, [0.0, 0.0])


def test_task_space_move(rrr, puma):
    start, target = [0.55, 0.0, 0.21], [0.2, 0.25, 0.35]
    move = task_space_move(rrr, start, target, 2.0, kind="trapezoidal", shoulder="front", elbow="down")
    assert isinstance(move, Trapezoidal)
    np.testing.assert_allclose(move.qf, rrr_ik(rrr, target, "front", "down"), atol=0)
    for when, where in ((0.0, start), (2.0, target)):
        np.testing.assert_allclose(rrr.tool_pose(move.evaluate(when)[0])[:3, 3], where, atol=1e-10)
    quick = task_space_move(rrr, start, target, kind="quintic", qd_max=rrr.qd_max, qdd_max=5.0)
    assert np.abs(quick.evaluate(np.linspace(0, quick.duration, 501))[1]).max() <= rrr.qd_max.max() * (1 + 1e-12)
    q_home = np.array([0.1, 0.8, -1.2, 0.2, 0.4, 0.1])
    a, b = puma.tool_pose(q_home)[:3, 3], puma.tool_pose(q_home + 0.1)[:3, 3]
    move = task_space_move(puma, a, b, 1.5, q_guess=q_home + 0.05)
    assert isinstance(move, Quintic)
    for when, where in ((0.0, a), (1.5, b)):
        np.testing.assert_allclose(puma.tool_pose(move.evaluate(when)[0])[:3, 3], where, atol=1e-9)
    with pytest.raises(ValueError, match=r"task_space_move: unknown kind 'jerk'"):
        task_space_move(rrr, start, target, 1.0, kind="jerk")
    with pytest.raises(ValueError, match=r"out of reach"):
        task_space_move(rrr, start, [1.0, 0.0, 0.0], 1.0)


def test_runtime_does_not_import_sympy():
    code = "import sys, rrr_sym.trajectory; sys.exit('sympy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
