"""Straight lines of the tool point (`CartesianLine`, ``task_space_move(path="line")``).

References: the model's forward kinematics and Jacobian, the profile's own
closed form written here, central finite differences, NumPy's pseudo-inverse,
the closed-form `rrr_ik` at each sample, and a closed-loop simulation.
"""
from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

import rrr_sym
from rrr_sym.simulate import simulate
from rrr_sym.trajectory import CartesianLine, task_space_move
from rrr_sym.trajectory.ik import rrr_ik

# Points reached at general poses (no zeros): rrr at q = (0.2, 0.4, -0.9) and (0.9, 0.8, -1.3),
# puma560 at (0.3, 0.5, -0.6, 0.1, 0.4, 0.2) and (0.8, 0.9, -1.1, ...), scara at (0.3, 0.9, 0.05, 0.2)
# and (0.8, 1.4, 0.15, 0.2), planar2r at (0.3, 0.9) and (0.9, 1.5).
LINES = {
    "rrr": ([0.4858, 0.0985, 0.207], [0.2663, 0.3356, 0.3054], {}),
    "puma560": ([0.4668, -0.0127, 1.3066], [0.3683, 0.1638, 1.4294], {"q_guess": [0.3, 0.5, -0.6, 0.1, 0.4, 0.2]}),
    "scara": ([0.425, 0.3364, 0.3], [0.0967, 0.4532, 0.2], {}),
    "planar2r": ([1.2452, 1.0412, 0.0], [0.0317, 1.3237, 0.0], {}),
}
T, RATE, T0 = 1.2, 400.0, 0.3


def quintic(t):
    """s, ds/dt, d2s/dt2 of the quintic 10 tau^3 - 15 tau^4 + 6 tau^5 over [T0, T0 + T]."""
    tau = np.clip((t - T0) / T, 0.0, 1.0)
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T,
            (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2)


@pytest.fixture(scope="module", params=list(LINES))
def line(request):
    model = request.getfixturevalue(request.param)  # the session's robot of that name (tests/conftest.py)
    a, b, kw = LINES[request.param]
    return model, task_space_move(model, a, b, T, path="line", control_rate=RATE, t0=T0, **kw)


def test_tool_point_on_the_segment_with_the_profile(line):
    model, L = line
    a, b = np.array(L.start_xyz), np.array(L.target_xyz)
    t = np.concatenate([L.times, np.linspace(T0 - 0.1, T0 + T + 0.1, 97)])  # samples and times between them
    q, _, _ = L.evaluate(t)
    x = model.tool_pose(q)[:, :3, 3]
    s = quintic(t)[0]
    assert np.max(np.linalg.norm(x - (a + s[:, None] * (b - a)), axis=1)) < 1e-9
    # |x - start| = s |target - start|
    assert np.allclose(np.linalg.norm(x - a, axis=1), s * np.linalg.norm(b - a), atol=1e-9, rtol=0)


def test_tool_velocity_and_acceleration(line):
    model, L = line
    a, b = np.array(L.start_xyz), np.array(L.target_xyz)
    t = np.linspace(T0 + 0.01, T0 + T - 0.01, 41)
    q, qd, qdd = L.evaluate(t)
    _, sd, sdd = quintic(t)
    J = model.jacobian(q)[:, :3]
    assert np.max(np.abs(np.einsum("kij,kj->ki", J, qd) - sd[:, None] * (b - a))) < 1e-12
    # the tool acceleration from a finite difference of the tool velocity J qd
    h = 1e-5
    xd = [np.einsum("kij,kj->ki", model.jacobian(L.evaluate(t + d)[0])[:, :3], L.evaluate(t + d)[1]) for d in (h, -h)]
    assert np.max(np.abs((xd[0] - xd[1]) / (2 * h) - sdd[:, None] * (b - a))) < 1e-8
    # the minimum-norm rates (n > 3) and the exact ones (n <= 3) are both J^+ xd
    pinv = np.linalg.pinv(J)
    assert np.max(np.abs(qd - np.einsum("kij,kj->ki", pinv, sd[:, None] * (b - a)))) < 1e-10


def test_rates_are_the_derivatives_of_the_positions(line):
    _, L = line
    t = np.linspace(T0 + 0.013, T0 + T - 0.013, 37)
    h = 1e-5
    q, qd, qdd = L.evaluate(t)
    qp, qdp, _ = L.evaluate(t + h)
    qm, qdm, _ = L.evaluate(t - h)
    scale = max(1.0, np.max(np.abs(qdd)))
    assert np.max(np.abs((qp - qm) / (2 * h) - qd)) < 1e-8 * scale
    assert np.max(np.abs((qdp - qdm) / (2 * h) - qdd)) < 1e-7 * scale
    # and across the samples (the numeric table): the same at the table's own spacing, to O(dt^2)
    dt = 1 / RATE
    ts = L.times[2:-2]
    qs = L.evaluate(ts)
    fd = (L.evaluate(ts + dt)[0] - L.evaluate(ts - dt)[0]) / (2 * dt)
    assert np.max(np.abs(fd - qs[1])) < 1e-3 * max(1.0, np.max(np.abs(qs[1])))


def test_holds_before_and_after(line):
    _, L = line
    q, qd, qdd = L.evaluate([-math.inf, T0 - 1.0, T0, T0 + T + 0.5, math.inf])
    assert np.array_equal(q[0], L.q0) and np.array_equal(q[1], L.q0) and np.array_equal(q[2], L.q0)
    assert np.array_equal(q[3], L.qf) and np.array_equal(q[4], L.qf)
    assert not np.any(qd[[0, 1, 3, 4]]) and not np.any(qdd[[0, 1, 3, 4]])
    q, qd, qdd = L.evaluate(T0 + 0.5)
    assert q.shape == qd.shape == qdd.shape == (L.n,)


@pytest.mark.parametrize("kind", [casadi.SX, casadi.MX])
def test_casadi_equals_evaluate(line, kind):
    _, L = line
    t = kind.sym("t")
    f = casadi.Function("ref", [t], list(L.casadi(t)))
    # the controller's samples k / rate (the loop's times), with K beyond the end, and times between them
    ts = np.concatenate([np.arange(0, 700) / RATE, [T0 + 0.0123, T0 + 0.77777]])
    got = [np.array(v).T for v in f.map(ts.size)(ts[None, :])]
    for g, e in zip(got, L.evaluate(ts)):
        assert np.max(np.abs(g - e)) < 1e-12


def test_closed_form_follows_one_branch(rrr):
    a, b, _ = LINES["rrr"]
    for shoulder, elbow in (("front", "up"), ("back", "down")):
        L = task_space_move(rrr, a, b, T, shoulder=shoulder, elbow=elbow, path="line", control_rate=RATE)
        assert L.method == "closed form"
        x = rrr.tool_pose(L.q)[:, :3, 3]
        ref = np.array([rrr_ik(rrr, xk, shoulder, elbow).q for xk in x])
        wrapped = np.angle(np.exp(1j * (L.q - ref)))  # equal up to whole turns
        assert np.max(np.abs(wrapped)) < 1e-9


def test_ctc_tracks_the_line(rrr):
    a, b, _ = LINES["rrr"]
    L = task_space_move(rrr, a, b, 1.0, path="line", control_rate=1000.0)
    result = simulate(rrr, L, "ctc", duration=1.3)
    x = rrr.tool_pose(result.q)[:, :3, 3]
    a, b = np.array(a), np.array(b)
    s = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    off_line = np.linalg.norm(x - (a + s[:, None] * (b - a)), axis=1)
    assert np.max(off_line) < 1e-4
    assert np.linalg.norm(x[-1] - b) < 1e-4


def test_a_still_line(rrr):
    a = LINES["rrr"][0]
    L = task_space_move(rrr, a, a, 0.0, path="line")
    q, qd, qdd = L.evaluate([0.0, 1.0])
    assert np.allclose(rrr.tool_pose(q)[:, :3, 3], a, atol=1e-12, rtol=0) and not qd.any() and not qdd.any()


def test_shortest_line_within_the_limits(rrr):
    a, b, _ = LINES["rrr"]
    L = task_space_move(rrr, a, b, path="line", qd_max=0.3, qdd_max=0.4)
    peak_v, peak_a = np.max(np.abs(L.qd)), np.max(np.abs(L.qdd))
    assert peak_v <= 0.3 * (1 + 1e-9) and peak_a <= 0.4 * (1 + 1e-9)
    # one of them binds: a slightly shorter line exceeds it
    assert max(peak_v / 0.3, peak_a / 0.4) > 1 - 1e-4
    with pytest.raises(ValueError, match=r"exceeds qd_max\[0\]|exceeds qdd_max"):
        task_space_move(rrr, a, b, L.duration * 0.99, path="line", qd_max=0.3, qdd_max=0.4)


# -- refusals ----------------------------------------------------------------------------------------
def test_unreachable_line_names_the_time_and_point():
    rrr, puma = rrr_sym.load("rrr"), rrr_sym.load("puma560")
    with pytest.raises(ValueError, match=r"leaves the workspace: at t = 0\.\d+ s \(tool point \(0\.5\d+, .*out of "
                                         r"reach.*reaches from 0\.05 to 0\.55 m"):
        task_space_move(rrr, LINES["rrr"][0], [0.9, 0.3, 0.2], 1.0, path="line")
    with pytest.raises(ValueError, match=r"leaves the workspace: at t = .* s \(tool point .*numeric inverse"):
        task_space_move(puma, LINES["puma560"][0], [1.5, 0.16, 1.43], 1.0, path="line", control_rate=200,
                        q_guess=LINES["puma560"][2]["q_guess"])
    planar = rrr_sym.load("planar2r")  # a line leaving the plane the arm moves in
    with pytest.raises(ValueError, match=r"leaves the workspace"):
        task_space_move(planar, [1.2452, 1.0412, 0.0], [0.0317, 1.3237, 0.1], 1.0, path="line", control_rate=100)


@pytest.mark.parametrize("target, rate, what", [
    ([-0.3, -0.1, 0.3], 1000.0, r"passes through a singular pose at t = 0\.5 s \(tool point \(0, 0, 0\.3\) m\)"),
    ([-0.3, -0.1, 0.3], 7.0, r"changes branch on the way.*near a singular pose"),     # no sample near the axis
    ([0.55, 0.0, 0.21], 1000.0, r"passes through a singular pose .*sigma_min / sigma_max = "),  # stretched out
])
def test_singular_line_refused(target, rate, what, rrr):
    start = [0.3, 0.1, 0.3] if target[0] < 0 else LINES["rrr"][0]
    with pytest.raises(ValueError, match=what):
        task_space_move(rrr, start, target, 1.0, path="line", control_rate=rate)


def test_joint_limits_refused(rrr):
    # on the back shoulder q1 = azimuth + pi: a line crossing the x axis in front turns q1 past -pi,
    # and the seed arm's limits are +-3.14159 (pi itself, at t = 0.5 s, is on the limit: within LIMIT_SLACK);
    # the next sample is beyond it
    with pytest.raises(ValueError, match=r"leaves the joint limits at t = 0\.51 s \(tool point \(0\.3, .*it needs "
                                         r"q\[0\] = -3\.154\d*, outside \[-3\.14159, 3\.14159\]"):
        task_space_move(rrr, [0.3, 0.1, 0.05], [0.3, -0.1, 0.05], 1.0, shoulder="back", path="line",
                        control_rate=100)
    L = task_space_move(rrr, [0.3, 0.1, 0.05], [0.3, -0.1, 0.05], 1.0, path="line", control_rate=100)
    assert np.all(np.abs(L.q[:, 0]) < 0.4)  # the front shoulder stays well inside


@pytest.mark.parametrize("kwargs, what", [
    ({"path": "curve"}, r"task_space_move: path: expected one of joint, line, got 'curve'"),
    ({"control_rate": 0.0}, r"control_rate: expected a value > 0 Hz, got 0"),
    ({"control_rate": float("nan")}, r"control_rate: expected a finite number, got nan"),
    ({"control_rate": "fast"}, r"control_rate: expected a number, got 'fast'"),
    ({"control_rate": 1e9}, r"control_rate: 1e\+09 Hz over 1 s is 1e\+09 samples; expected at most 1e7"),
    ({"duration": 0.0}, r"duration: expected a value > 0 s when start_xyz != target_xyz, got 0"),
    ({"duration": None}, r"give a duration, or qd_max and/or qdd_max"),
    ({"qd_max": -1.0}, r"qd_max"),
    ({"speed": 1.0}, r"unknown keyword 'speed'"),
])
def test_bad_arguments(kwargs, what, rrr):
    a, b, _ = LINES["rrr"]
    kwargs = {"path": "line", "duration": 1.0, **kwargs}
    with pytest.raises(ValueError, match=what):
        task_space_move(rrr, a, b, **kwargs)


def test_numeric_ik_needs_the_control_rate(scara):
    a, b, _ = LINES["scara"]
    with pytest.raises(ValueError, match=r"control_rate: required for robot 'scara', whose inverse kinematics is "
                                         r"numeric"):
        task_space_move(scara, a, b, 1.0, path="line")


def test_joint_path_is_unchanged(rrr):
    a, b, _ = LINES["rrr"]
    move = task_space_move(rrr, a, b, 1.0)
    assert type(move).__name__ == "Quintic"
    assert np.allclose(rrr.tool_pose(move.qf)[:3, 3], b, atol=1e-12)
    assert not isinstance(move, CartesianLine)


def test_trapezoidal_line_is_ctraj_time_scaling(rrr):
    """The Robotics Toolbox's ``ctraj`` scales the path by ``lspb(0, 1, t)``: cruise at 1.5x the mean speed,
    blends of a third of the time; written here from that definition."""
    a, b, _ = LINES["rrr"]
    L = task_space_move(rrr, a, b, 1.5, "trapezoidal", path="line", control_rate=RATE)
    t = np.linspace(0.0, 1.5, 151)
    V, tb = 1.5 / 1.5, 0.5
    acc = V / tb
    s = np.where(t < tb, 0.5 * acc * t**2, np.where(t > 1.5 - tb, 1 - 0.5 * acc * (1.5 - t) ** 2, V * (t - tb / 2)))
    x = rrr.tool_pose(L.evaluate(t)[0])[:, :3, 3]
    a, b = np.array(a), np.array(b)
    assert np.max(np.linalg.norm(x - (a + s[:, None] * (b - a)), axis=1)) < 1e-9
