"""Trajectories, against textbook formulas; task-space moves against the model's forward kinematics."""
from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

from rrr_sym.trajectory import (
    Cubic,
    Quintic,
    Trapezoidal,
    ViaPoints,
    point_to_point,
    rrr_ik,
    task_space_move,
)
from rrr_sym.trajectory.profiles import CASADI, NUMPY

Q0 = np.array([0.2, -0.5, 1.0])
QF = np.array([1.4, 0.3, -0.6])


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


@pytest.mark.parametrize("move", all_moves(), ids=lambda m: type(m).__name__)
def test_numpy_and_casadi_agree_to_1e_14_everywhere(move):
    # One formula per profile over two namespaces: the two must agree to rounding at every time, including the
    # holds, the ends and the blend boundaries and their neighbouring floats on both sides.
    edges = np.array(switch_times(move))
    times = np.concatenate([
        np.linspace(move.t0 - 0.5, move.t0 + move.duration + 0.5, 401),
        edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf), edges - 1e-9, edges + 1e-9,
        [move.t0 - 1e9, move.t0 + move.duration + 1e9],
    ])
    t = casadi.SX.sym("t")
    f = casadi.Function("trajectory", [t], list(move.casadi(t)))
    got = f.map(times.size)(times[None, :])
    expected = move.evaluate(times)
    for a, b in zip(got, expected):
        # 1e-14 of the quantity's size: CasADi folds some constants of ViaPoints' polynomials, which moves
        # their accelerations (up to 6 here) by a few ulps
        np.testing.assert_allclose(np.array(a).T, b, rtol=0, atol=1e-14 * max(1.0, np.abs(b).max()))


def test_one_profile_formula_serves_both_namespaces():
    # The profile functions themselves, fed the same u in both namespaces (the lift to joints aside).
    from rrr_sym.trajectory.profiles import cubic_profile, lspb_profile, quintic_profile

    u = np.concatenate([np.linspace(-0.5, 2.5, 301), [0.0, 2.0, 2.0 / 3.0, 4.0 / 3.0]])
    x = casadi.SX.sym("u")
    for profile, args in ((quintic_profile, (2.0,)), (cubic_profile, (2.0,)),
                          (lspb_profile, (2.0, 2.0 / 3.0, 0.75, 1.125))):
        numeric = profile(NUMPY, u[:, None], *args)
        f = casadi.Function("s", [x], list(profile(CASADI, x, *args)))
        symbolic = f.map(u.size)(u[None, :])
        for a, b in zip(numeric, symbolic):
            np.testing.assert_allclose(np.broadcast_to(a, (u.size, 1)).ravel(), np.array(b).ravel(), atol=1e-15)
    # the LSPB arguments above are the 1.5x-mean-velocity profile of a 2 s move: s(T) = 1, s(T/2) = 1/2
    s = lspb_profile(NUMPY, np.array([[2.0], [1.0]]), 2.0, 2.0 / 3.0, 0.75, 1.125)[0].ravel()
    np.testing.assert_allclose(s, [1.0, 0.5], atol=1e-15)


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


def test_point_to_point_profiles_and_limits():
    assert isinstance(point_to_point("quintic", Q0, QF, 2.0), Quintic)
    assert isinstance(point_to_point("cubic", Q0, QF, 2.0), Cubic)
    assert isinstance(point_to_point("trapezoidal", Q0, QF, 2.0, t0=1.0), Trapezoidal)
    lspb = point_to_point("trapezoidal", Q0, QF, qd_max=1.0, qdd_max=2.0)
    assert lspb.duration == pytest.approx(Trapezoidal(Q0, QF, qd_max=1.0, qdd_max=2.0).duration)
    # the shortest quintic within the limits: 15/8 D / T <= V and 10/sqrt(3) D / T^2 <= A
    quick = point_to_point("quintic", Q0, QF, qd_max=1.0, qdd_max=2.0)
    D = np.abs(QF - Q0).max()
    assert quick.duration == pytest.approx(max(15 / 8 * D, math.sqrt(10 / math.sqrt(3) * D / 2.0)), rel=1e-14)
    with pytest.raises(ValueError, match=r"point_to_point\('cubic'\): q\[2\] exceeds qd_max\[2\] = 0.1"):
        point_to_point("cubic", Q0, QF, 1.0, qd_max=0.1)
    with pytest.raises(ValueError, match=r"unknown keyword 'v_max'"):
        point_to_point("cubic", Q0, QF, 1.0, v_max=0.1)
    with pytest.raises(ValueError, match=r"give a duration"):
        point_to_point("quintic", Q0, QF)


# -- error paths ------------------------------------------------------------------------------------
@pytest.mark.parametrize("call, message", [
    (lambda: Quintic(Q0, QF, 0.0), r"^Quintic: duration: expected a value > 0 s when q0 != qf, got 0$"),
    (lambda: Quintic(Q0, QF, -1.0), r"^Quintic: duration: expected a value > 0 s when q0 != qf, got -1$"),
    (lambda: Quintic(Q0, Q0, -1.0), r"^Quintic: duration: expected a value >= 0 s, got -1$"),
    (lambda: Cubic(Q0, QF, math.inf), r"^Cubic: duration: expected a finite number, got inf$"),
    (lambda: Cubic(Q0, QF, math.nan), r"^Cubic: duration: expected a finite number, got nan$"),
    (lambda: Cubic(Q0, QF, 10**400), r"^Cubic: duration: expected a finite number, got an integer of 401 digits$"),
    (lambda: Cubic(Q0, QF, True), r"^Cubic: duration: expected a number, got True$"),
    (lambda: Cubic(Q0, QF, 1 + 2j), r"^Cubic: duration: expected a number, got \(1\+2j\)$"),
    (lambda: Cubic(Q0, QF[:2], 1.0), r"^Cubic: q0 and qf must have the same length .* got 3 and 2$"),
    (lambda: Quintic([0.0, math.nan], [1.0, 1.0], 1.0), r"^Quintic: q0: expected finite values, got nan at index 1$"),
    (lambda: Quintic(np.eye(2), np.eye(2), 1.0), r"^Quintic: q0: expected joint values, shape \(n,\) .*shape \(2, 2\)$"),
    (lambda: Quintic(0.5, 1.0, 1.0), r"^Quintic: q0: expected joint values, shape \(n,\) .*got a scalar 0.5$"),
    (lambda: Quintic([], [], 1.0), r"^Quintic: q0: expected joint values, shape \(n,\) with n >= 1, got shape \(0,\)$"),
    (lambda: Quintic(Q0, [1.0, 2.0, 3.0j], 1.0), r"^Quintic: qf: expected real numbers"),
    (lambda: Quintic(Q0, ["1", "2", "3"], 1.0), r"^Quintic: qf: expected numbers"),
    (lambda: Quintic(Q0, "1 2 3", 1.0), r"^Quintic: qf: expected .*got the string '1 2 3'$"),
    (lambda: Quintic(Q0, [[1.0], [2.0, 3.0]], 1.0), r"^Quintic: qf: expected .*ragged"),
    (lambda: Quintic(Q0, [True, False, True], 1.0), r"^Quintic: qf: expected numbers .*got booleans$"),
    (lambda: Quintic([1e308, 0.0, 0.0], [-1e308, 0.0, 0.0], 1.0), r"^Quintic: qf - q0 overflows at joint 0"),
    (lambda: Quintic(Q0, QF, 1e-200),
     r"^Quintic: duration: 1e-200 s for a move of 1.6 gives a peak velocity of 3e\+200 and a peak acceleration of "
     r"inf; expected a duration for which both are finite numbers$"),
    (lambda: Cubic(Q0, QF, 1e-160), r"^Cubic: duration: 1e-160 s .*peak acceleration of inf"),
    (lambda: Trapezoidal(Q0, QF, 1e-170), r"^Trapezoidal: duration: 1e-170 s .*peak acceleration of inf"),
    (lambda: Trapezoidal(Q0, QF, qd_max=5e-324, qdd_max=1.0),
     r"^Trapezoidal: qd_max, qdd_max: the shortest move of 1.6 within them lasts inf s, with a peak velocity of "
     r"[\de.-]+ and a peak acceleration of [\de.+-]+; expected limits for which all three are finite numbers$"),
    (lambda: point_to_point("quintic", Q0, QF, qd_max=5e-324),
     r"^point_to_point\('quintic'\): qd_max, qdd_max: the shortest move of 1.6 within them lasts inf s"),
    (lambda: point_to_point("cubic", [0.0], [1e-300], qd_max=1e300, qdd_max=1e300),
     r"^point_to_point\('cubic'\): qd_max, qdd_max: the shortest move of 1e-300 within them lasts 0 s"),
    (lambda: Quintic(Q0, QF, 1.0, t0=math.nan), r"^Quintic: t0: expected a finite number, got nan$"),
    (lambda: Quintic(Q0, QF, 1.0, t0="0"), r"^Quintic: t0: expected a number, got '0'$"),
    (lambda: Quintic(Q0, QF, "long"), r"^Quintic: duration: expected a number, got 'long'$"),
    (lambda: Trapezoidal(Q0, QF), r"give a duration, or both qd_max and qdd_max .*; qd_max and qdd_max missing"),
    (lambda: Trapezoidal(Q0, QF, qd_max=1.0), r"qdd_max missing"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qd_max=-1.0), r"^Trapezoidal: qd_max\[0\]: expected a value > 0, got -1$"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qd_max=[1.0, 0.0, 1.0]),
     r"^Trapezoidal: qd_max\[1\]: expected a value > 0, got 0$"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qdd_max=math.nan), r"^Trapezoidal: qdd_max: expected finite values, got nan"),
    (lambda: Trapezoidal(Q0, QF, 1.0, qd_max=[1.0, 2.0]),
     r"^Trapezoidal: qd_max: expected 3 numbers \(or one for all\), got 2 values$"),
    # every joint exceeds it; the message names the worst, q[2] (distance 1.6: 4.5 * 1.6 / 1^2 = 7.2)
    (lambda: Trapezoidal(Q0, QF, 1.0, qdd_max=0.1),
     r"q\[2\] exceeds qdd_max\[2\] = 0.1: its peak acceleration 7.2 is 7.1 .* 8.48529 s$"),
    (lambda: ViaPoints([Q0], [0.0]), r"^ViaPoints: points: expected poses, shape \(K, n\) with K >= 2, got shape \(1, 3\)$"),
    (lambda: ViaPoints([Q0, QF], [0.0, 1.0, 2.0]), r"^ViaPoints: times: expected 2 numbers, got 3 values$"),
    (lambda: ViaPoints([Q0, QF, Q0], [0.0, 1.0, 1.0]),
     r"strictly increasing; times\[2\] = 1.0 is not after times\[1\]"),
    (lambda: ViaPoints([Q0, QF], [1.0, 0.0]), r"strictly increasing"),
    (lambda: ViaPoints([Q0, QF], [0.0, math.inf]), r"^ViaPoints: times: expected finite values, got inf at index 1$"),
    (lambda: ViaPoints([Q0, [0, math.inf, 0]], [0.0, 1.0]),
     r"^ViaPoints: points: expected finite values, got inf at state 1, joint 1$"),
    (lambda: ViaPoints([Q0, QF], ["0", "1"]), r"^ViaPoints: times: expected numbers"),
    (lambda: ViaPoints([[0.0], [1.0, 2.0]], [0.0, 1.0]), r"^ViaPoints: points: expected poses.*ragged"),
    (lambda: ViaPoints([Q0, QF], [0.0, 1e-170]),
     r"^ViaPoints: times: the segment from times\[0\] = 0 to times\[1\] = 1e-170 s is too short for its poses"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate(np.ones((2, 2))),
     r"^t: expected a number or a 1-D array of times, shape \(N,\), got shape \(2, 2\)$"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate(math.nan), r"^t: expected times that are not NaN, got NaN at index 0$"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate([0.0, 1.0, math.nan]), r"NaN at index 2$"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate("0.5"), r"^t: expected .*got the string '0.5'$"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate(0.5j), r"^t: expected real numbers"),
    (lambda: Quintic(Q0, QF, 1.0).evaluate([True]), r"^t: expected numbers .*got booleans$"),
    (lambda: Quintic(Q0, QF, 1.0).casadi(casadi.SX.sym("t", 2)),
     r"^t: expected a CasADi scalar \(1 x 1\), got shape 2 x 1$"),
    (lambda: Quintic(Q0, QF, 1.0).casadi(math.nan), r"^t: expected a finite number, got nan$"),
    (lambda: Quintic(Q0, QF, 1.0).casadi(casadi.DM(math.inf)), r"^t: expected a finite number, got inf$"),
    (lambda: point_to_point("linear", Q0, QF, 1.0),
     r"^point_to_point: profile: expected one of quintic, cubic, trapezoidal, got 'linear'$"),
    (lambda: point_to_point(None, Q0, QF, 1.0), r"^point_to_point: profile: expected one of .*, got None$"),
    (lambda: point_to_point("cubic", Q0, QF, 1.0, qd_max="fast"), r"^point_to_point\('cubic'\): qd_max: expected"),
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


def test_task_space_move(rrr, puma560):
    start, target = [0.55, 0.0, 0.21], [0.2, 0.25, 0.35]
    move = task_space_move(rrr, start, target, 2.0, profile="trapezoidal", shoulder="front", elbow="down")
    assert isinstance(move, Trapezoidal)
    np.testing.assert_allclose(move.qf, rrr_ik(rrr, target, "front", "down").q, atol=0)
    for when, where in ((0.0, start), (2.0, target)):
        np.testing.assert_allclose(rrr.tool_pose(move.evaluate(when)[0])[:3, 3], where, atol=1e-10)
    quick = task_space_move(rrr, start, target, profile="quintic", qd_max=rrr.qd_max, qdd_max=5.0)
    assert np.abs(quick.evaluate(np.linspace(0, quick.duration, 501))[1]).max() <= rrr.qd_max.max() * (1 + 1e-12)
    q_home = np.array([0.1, 0.8, -1.2, 0.2, 0.4, 0.1])
    a, b = puma560.tool_pose(q_home)[:3, 3], puma560.tool_pose(q_home + 0.1)[:3, 3]
    move = task_space_move(puma560, a, b, 1.5, q_guess=q_home + 0.05)
    assert isinstance(move, Quintic)
    for when, where in ((0.0, a), (1.5, b)):
        np.testing.assert_allclose(puma560.tool_pose(move.evaluate(when)[0])[:3, 3], where, atol=1e-9)


@pytest.mark.parametrize("args, kwargs, message", [
    ((1.0,), dict(profile="jerk"),
     r"task_space_move: profile: expected one of quintic, cubic, trapezoidal, got 'jerk'"),
    ((1.0,), dict(shoulder="left"), r"task_space_move: shoulder: expected one of front, back, got 'left'"),
    ((1.0,), dict(elbow=1), r"task_space_move: elbow: expected one of up, down, got 1"),
    ((1.0,), dict(target_xyz=[1.0, 0.0, math.nan]), r"task_space_move: target_xyz: expected finite values"),
    ((1.0,), dict(start_xyz=[0.5, 0.0]), r"task_space_move: start_xyz: expected 3 numbers, got 2 values"),
    ((1.0,), dict(target_xyz=[1.0, 0.0, 0.0]),
     r"^task_space_move: target_xyz: no inverse-kinematics solution: target \(1, 0, 0\) is out of reach: "
     r"its distance from the shoulder is 1.02\d* m, the arm reaches from 0.05 to 0.55 m$"),
    ((1.0,), dict(start_xyz=[0.0, 0.0, 0.9]), r"^task_space_move: start_xyz: no inverse-kinematics solution: "
                                              r"target \(0, 0, 0.9\) is out of reach"),
    ((math.nan,), {}, r"task_space_move: duration|duration: expected a finite number, got nan"),
])
def test_task_space_move_errors(rrr, args, kwargs, message):
    call = dict(start_xyz=[0.55, 0.0, 0.21], target_xyz=[0.2, 0.25, 0.35]) | kwargs
    with pytest.raises(ValueError, match=message):
        task_space_move(rrr, call.pop("start_xyz"), call.pop("target_xyz"), *args, **call)


def test_task_space_move_numeric_ik_failure_names_the_point(puma560):
    with pytest.raises(ValueError, match=r"^task_space_move: target_xyz: no inverse-kinematics solution: did not "
                                         r"converge to \(5, 0, 0\): residual .* m after \d+ iterations"):
        task_space_move(puma560, puma560.tool_pose(np.full(6, 0.3))[:3, 3], [5.0, 0.0, 0.0], 1.0,
                        q_guess=np.full(6, 0.3))
    with pytest.raises(ValueError, match=r"task_space_move: q_guess: expected 6 numbers, got 3 values"):
        task_space_move(puma560, [0.5, 0.1, 0.4], [0.5, 0.1, 0.3], 1.0, q_guess=[0.0, 0.0, 0.0])


# -- PiecewisePolynomial -------------------------------------------------------
def _random_knots(seed=3, n=2):
    rng = np.random.default_rng(seed)
    times = np.array([0.2, 0.5, 0.9, 1.6])
    return times, rng.normal(size=(4, n)), rng.normal(size=(4, n)), rng.normal(size=(4, n))


@pytest.mark.parametrize("with_acceleration", [True, False])
def test_piecewise_hermite_meets_its_knots_and_its_derivatives_are_consistent(with_acceleration):
    from rrr_sym.trajectory import PiecewisePolynomial

    times, q, qd, qdd = _random_knots()
    move = PiecewisePolynomial.hermite(times, q, qd, qdd if with_acceleration else None)
    assert move.degree == (5 if with_acceleration else 3) and move.n == 2
    assert move.t0 == 0.2 and move.duration == pytest.approx(1.4)
    for side in (+1e-13, -1e-13):  # both pieces meet the knot values (C2 or C1)
        inner = times[1:-1] + side
        Q, QD, QDD = move.evaluate(inner)
        np.testing.assert_allclose(Q, q[1:-1], atol=1e-11)
        np.testing.assert_allclose(QD, qd[1:-1], atol=1e-10)
        if with_acceleration:
            np.testing.assert_allclose(QDD, qdd[1:-1], atol=1e-9)
    t, h = np.linspace(0.21, 1.59, 40), 1e-6
    (q1, qd1, _), (q0, qd0, _) = move.evaluate(t + h), move.evaluate(t - h)
    _, QD, QDD = move.evaluate(t)
    np.testing.assert_allclose((q1 - q0) / (2 * h), QD, atol=1e-7)
    np.testing.assert_allclose((qd1 - qd0) / (2 * h), QDD, atol=1e-5)
    # holds outside: the end poses at rest
    Q, QD, QDD = move.evaluate(np.array([-np.inf, 0.0, 2.0, np.inf]))
    np.testing.assert_allclose(Q, [q[0], q[0], q[-1], q[-1]], atol=1e-12)
    assert not QD.any() and not QDD.any()


def test_piecewise_polynomial_casadi_matches_numpy_and_checks_its_input():
    from rrr_sym.trajectory import PiecewisePolynomial

    times, q, qd, qdd = _random_knots(seed=5, n=3)
    move = PiecewisePolynomial.hermite(times, q, qd, qdd)
    t = casadi.SX.sym("t")
    f = casadi.Function("f", [t], list(move.casadi(t)))
    for value in (-1.0, 0.2, 0.37, 0.5, 0.77, 1.3, 1.6, 5.0):
        for numeric, symbolic in zip(move.evaluate(value), f(value)):
            np.testing.assert_allclose(np.array(symbolic).ravel(), numeric, atol=1e-12)
    # a plain quadratic piece: q = 1 + 2 u + 3 u^2 (a double integrator's exact motion)
    single = PiecewisePolynomial([0.0, 2.0], [[[1.0], [2.0], [3.0]]])
    q_, qd_, qdd_ = single.evaluate(0.5)
    assert (q_[0], qd_[0], qdd_[0]) == pytest.approx((1 + 1 + 0.75, 2 + 3, 6))
    with pytest.raises(ValueError, match="strictly increasing"):
        PiecewisePolynomial([0.0, 0.0], [[[1.0]]])
    with pytest.raises(ValueError, match=r"coefficients: expected coefficients of shape \(N, d \+ 1, n\)"):
        PiecewisePolynomial([0.0, 1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="coefficients: expected finite"):
        PiecewisePolynomial([0.0, 1.0], [[[np.nan]]])
    with pytest.raises(ValueError, match=r"qd: expected values at the 4 knots"):
        PiecewisePolynomial.hermite(times, q, qd[:2])


# -- the trajectory protocol ----------------------------------------------------------------------
def test_every_trajectory_is_a_trajectory_and_check_trajectory_names_what_is_missing(rrr):
    from rrr_sym.excitation import FourierTrajectory
    from rrr_sym.trajectory import BaseTrajectory, PiecewisePolynomial, Trajectory, check_trajectory

    a = np.array([[0.2, -0.2], [0.1, -0.1], [0.3, -0.3]])
    b = np.array([[0.2, -0.1], [0.4, -0.2], [0.1, -0.05]])
    moves = all_moves() + [PiecewisePolynomial([0.0, 1.0], np.ones((1, 2, 3))),
                           task_space_move(rrr, [0.4858, 0.0985, 0.207], [0.2663, 0.3356, 0.3054], 1.0, path="line",
                                           control_rate=200.0),
                           FourierTrajectory([0.1, -0.2, 0.3], a, b, period=3.0)]
    for move in moves:
        assert isinstance(move, Trajectory) and isinstance(move, BaseTrajectory)
        check_trajectory(move, 3)
        with pytest.raises(ValueError, match=r"^t: expected times that are not NaN, got NaN at index 1$"):
            move.evaluate([0.0, math.nan])
        with pytest.raises(ValueError, match=r"^t: expected a CasADi scalar \(1 x 1\), got shape 2 x 1$"):
            move.casadi(casadi.SX.sym("t", 2))
    assert not isinstance(object(), Trajectory)
    with pytest.raises(ValueError, match=r"^trajectory: expected a trajectory of rrr_sym.trajectory for 3 joints "
                                         r"\(with evaluate, casadi and duration\), got 'quintic' \(no evaluate, "
                                         r"casadi, duration\)$"):
        check_trajectory("quintic", 3)
    with pytest.raises(ValueError, match=r"^trajectory: expected a trajectory for the model's 2 joints, got one for 3$"):
        check_trajectory(moves[0], 2)
