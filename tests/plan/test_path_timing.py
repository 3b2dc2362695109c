"""Time-optimal timing along a fixed path: closed forms, toppra, and the model's own dynamics at 1 kHz."""
import math

import numpy as np
import pytest

import rrr_sym
from rrr_sym.plan import JointPath, cartesian_path, time_optimal_path

from references import toppra_timing

pytest.importorskip("toppra")

Q0, QF = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])


@pytest.fixture(scope="module")
def line(rrr):
    return cartesian_path(rrr, rrr.tool_pose(Q0)[:3, 3], rrr.tool_pose(QF)[:3, 3])


def _planning_failed():
    try:
        from rrr_sym.plan import PlanningFailed
    except ImportError:
        return RuntimeError
    return PlanningFailed


def _worst_ratios(model, timing):
    t = np.arange(0.0, timing.duration, 1e-3)
    q, qd, qdd = timing.trajectory.evaluate(t)
    tau = model.inverse_dynamics(q, qd, qdd)
    return float(np.max(np.abs(tau) / timing.tau_max)), float(np.max(np.abs(qd) / timing.qd_max))


# -- closed forms ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("coulomb", [0.0, 0.4])
def test_one_joint_bang_bang_matches_the_closed_form(coulomb):
    """Joint 0 of a planar arm with gravity off and the elbow fixed at 0: constant inertia I, no Coriolis
    term; with Coulomb friction Tc it accelerates at (tau - Tc) / I and brakes at (tau + Tc) / I."""
    model = rrr_sym.load("planar2r").with_params(g_y=0.0, Tcp1=coulomb, Tcn1=-coulomb)
    D, tau = 1.2, 3.0
    I = model.mass_matrix(np.array([0.3, 0.0]))[0, 0]
    timing = time_optimal_path(model, JointPath([0.3, 0.0], [0.3 + D, 0.0]), grid=400, tau_max=[tau, 1e6],
                               qd_max=1e6)
    a1, a2 = (tau - coulomb) / I, (tau + coulomb) / I
    v = math.sqrt(2.0 * a1 * a2 * D / (a1 + a2))
    expected = v / a1 + v / a2  # 2 sqrt(D I / tau) without friction
    assert timing.duration == pytest.approx(expected, rel=1e-3)
    assert timing.trajectory.duration == pytest.approx(timing.duration, rel=1e-12)


def test_one_joint_with_viscous_friction_matches_the_ode_solution():
    """I qdd = +-tau - B qd: full torque, then full braking, each phase an exponential in closed form; the
    switch time solves distance(accelerating) + distance(braking) = D."""
    from scipy.optimize import brentq

    B, D, tau = 0.8, 1.2, 3.0
    model = rrr_sym.load("planar2r").with_params(g_y=0.0, B1=B)
    I = model.mass_matrix(np.array([0.3, 0.0]))[0, 0]
    k, v_inf = B / I, tau / B

    def phases(t1):
        v1 = v_inf * (1.0 - math.exp(-k * t1))
        d1 = v_inf * (t1 - (1.0 - math.exp(-k * t1)) / k)
        t2 = math.log((v1 + v_inf) / v_inf) / k
        d2 = -v_inf * t2 + (v1 + v_inf) * (1.0 - math.exp(-k * t2)) / k
        return d1 + d2, t2

    t1 = brentq(lambda t: phases(t)[0] - D, 1e-6, 100.0, xtol=1e-14)
    expected = t1 + phases(t1)[1]
    timing = time_optimal_path(model, JointPath([0.3, 0.0], [0.3 + D, 0.0]), grid=400, tau_max=[tau, 1e6],
                               qd_max=1e6)
    assert timing.duration == pytest.approx(expected, rel=1e-3)
    # and the torque the model needs along the returned motion stays at the limit, friction included
    t = np.linspace(0.0, timing.duration, 2001)
    q, qd, qdd = timing.trajectory.evaluate(t)
    assert np.max(np.abs(model.inverse_dynamics(q, qd, qdd)[:, 0])) <= tau * (1 + 1e-3)


def test_velocity_limit_alone_gives_the_cruise_time():
    """Torque to spare: the motion cruises at qd_max[0], D / qd_max, reaching it within the first, shortest
    interval of the grid and stopping within the last."""
    model = rrr_sym.load("planar2r").with_params(g_y=0.0)
    timing = time_optimal_path(model, JointPath([0.0, 0.0], [1.5, -0.5]), grid=100, tau_max=1e6, qd_max=[2.0, 3.0])
    assert timing.duration == pytest.approx(1.5 / 2.0, rel=1e-3)
    assert timing.duration > 1.5 / 2.0


# -- toppra ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["joint", "line"])
@pytest.mark.parametrize("qd_max", [None, 100.0])  # velocity and torque limits, and torque limits alone
def test_duration_agrees_with_toppra(rrr, line, which, qd_max):
    path = JointPath(Q0, QF) if which == "joint" else line
    ours = time_optimal_path(rrr, path, grid=100, qd_max=qd_max).duration
    # toppra (its default discretisation) on a grid ten times finer: within 0.3 % of the continuous optimum
    reference = toppra_timing(rrr, path, 1000, qd_max=qd_max, scheme="collocation")[0]
    assert ours == pytest.approx(reference, rel=5e-3)
    assert time_optimal_path(rrr, path, grid=400, qd_max=qd_max).duration == pytest.approx(ours, rel=1e-3)


def test_zero_inertia_points_and_coulomb_friction_agree_with_toppra(rrr):
    """A joint-space line on which a joint's inertia term m = (M q_s)_j changes sign, with Coulomb friction."""
    from rrr_sym.plan.path_timing import _path_dynamics

    coulomb = np.array([0.6, 1.1, 0.3])
    model = rrr.with_params(Tcp1=0.6, Tcn1=-0.6, Tcp2=1.1, Tcn2=-1.1, Tcp3=0.3, Tcn3=-0.3)
    path = JointPath([1.0, 0.2, 2.0], [-1.0, 0.7, -1.5])
    q, q_s, q_ss = path.evaluate(np.linspace(0.0, 1.0, 101))
    m = _path_dynamics(model, q, q_s, q_ss)[0]
    assert np.any(np.diff(np.sign(m), axis=0) != 0)  # the case this test is about
    ours = time_optimal_path(model, path, grid=100, qd_max=100.0).duration
    reference = toppra_timing(rrr, path, 1000, qd_max=100.0, coulomb=coulomb)[0]
    assert ours == pytest.approx(reference, rel=5e-3)


# -- the returned motion against the model --------------------------------------------------------------
def test_line_motion_keeps_limits_at_1khz_with_friction(rrr, line):
    model = rrr.with_params(B1=0.5, B2=0.8, B3=0.3, Tcp1=0.5, Tcn1=-0.4, Tcp2=1.0, Tcn2=-0.7, Tcp3=0.2, Tcn3=-0.3)
    timing = time_optimal_path(model, line, grid=100)
    assert timing.iterations > 1  # viscous friction re-drawn
    torque, velocity = _worst_ratios(model, timing)
    assert torque <= 1.0 + 1e-3 and velocity <= 1.0 + 1e-3
    assert max(torque, velocity) > 0.999  # a limit is active: the motion could not be faster everywhere
    # the tool point stays on the line in between the knots
    t = np.linspace(0.0, timing.duration, 777)
    x = model.tool_pose(timing.trajectory.evaluate(t)[0])[:, :3, 3]
    a, b = line.start, line.goal
    w = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    assert np.max(np.linalg.norm(x - a - w[:, None] * (b - a), axis=1)) < 1e-6
    # the torques the result reports are the model's at the grid points
    q, q_s, q_ss = line.evaluate(timing.s)
    u = np.r_[timing.sdd[:, 0], timing.sdd[-1, 1]][:, None]  # the interval that starts at each point
    tau = model.inverse_dynamics(q, q_s * timing.sd[:, None], q_ss * timing.sd[:, None] ** 2 + q_s * u)
    # (at rest, the ends, the model's Coulomb friction is 0; the timing counts it in the direction of motion)
    np.testing.assert_allclose(timing.tau[1:-1], tau[1:-1], rtol=1e-9, atol=1e-9)


def test_joint_line_motion_is_the_line_itself(rrr):
    timing = time_optimal_path(rrr, JointPath(Q0, QF), grid=50)
    q = timing.trajectory.evaluate(np.linspace(0.0, timing.duration, 501))[0]
    s = (q - Q0) @ (QF - Q0) / ((QF - Q0) @ (QF - Q0))
    np.testing.assert_allclose(q, Q0 + s[:, None] * (QF - Q0), atol=1e-12)
    np.testing.assert_allclose(timing.trajectory.evaluate(timing.duration)[0], QF, atol=1e-12)
    assert timing.duration < 3.0  # faster than the default quintic


def test_cartesian_path_derivatives_match_finite_differences(rrr, line):
    s, h = np.array([0.13, 0.5, 0.87]), 1e-5
    q, q_s, q_ss = line.evaluate(s)
    qp, qm = line.evaluate(s + h)[0], line.evaluate(s - h)[0]
    np.testing.assert_allclose(q_s, (qp - qm) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(q_ss, (qp - 2 * q + qm) / h**2, rtol=1e-3, atol=1e-3)
    x = rrr.tool_pose(q)[:, :3, 3]
    np.testing.assert_allclose(x, line.start + s[:, None] * (line.goal - line.start), atol=1e-12)
    np.testing.assert_allclose(line.q0, Q0, atol=1e-12)


def test_numeric_cartesian_path_of_a_planar_arm(rrr, planar2r):
    """planar2r has no closed form here: damped least squares along the line, rates from the Jacobian."""
    q_start, q_end = np.array([0.3, 0.9]), np.array([0.8, 0.5])
    a, b = planar2r.tool_pose(q_start)[:3, 3], planar2r.tool_pose(q_end)[:3, 3]
    path = cartesian_path(planar2r, a, b, q_guess=q_start)
    assert path.method == "numeric"
    s, h = np.array([0.25, 0.7]), 1e-5
    q, q_s, q_ss = path.evaluate(s)
    np.testing.assert_allclose(planar2r.tool_pose(q)[:, :3, 3], a + s[:, None] * (b - a), atol=1e-10)
    qp, qm = path.evaluate(s + h)[0], path.evaluate(s - h)[0]
    np.testing.assert_allclose(q_s, (qp - qm) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(q_ss, (qp - 2 * q + qm) / h**2, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(path.q0, q_start, atol=1e-9)


# -- refusals -------------------------------------------------------------------------------------------
def test_gravity_beyond_a_limit_names_s_and_the_joint(rrr):
    with pytest.raises(_planning_failed(), match=r"s = 0 .*needs 4\.609\d* N m on joint 2 .*its tau_max 3 N m\b"):
        time_optimal_path(rrr, JointPath(Q0, QF), tau_max=[10.0, 3.0, 10.0])


@pytest.mark.parametrize("kwargs, match", [
    ({"grid": 1}, "grid"), ({"grid": 2.5}, "grid"), ({"grid": True}, "grid"),
    ({"grid": 10_001}, "grid"), ({"tau_max": 2e9}, "tau_max"), ({"qd_max": [1.0, 1e10, 1.0]}, r"qd_max\[1\]"),
    ({"tau_max": [1.0, np.nan, 1.0]}, "tau_max"), ({"tau_max": -1.0}, "tau_max"), ({"tau_max": np.inf}, "tau_max"),
    ({"qd_max": [1.0, 2.0]}, "qd_max"), ({"qd_max": 0.0}, "qd_max"), ({"verbose": "yes"}, "verbose"),
])
def test_bad_arguments_are_refused_by_name(rrr, kwargs, match):
    with pytest.raises(ValueError, match=match):
        time_optimal_path(rrr, JointPath(Q0, QF), **kwargs)


def test_limits_that_allow_no_speed_name_the_point(rrr):
    with pytest.raises(_planning_failed(), match=r"cannot leave s = 0: .*no speed"):
        time_optimal_path(rrr, JointPath(Q0, QF), qd_max=1e-300)
    # a speed too small for a physical motion: 1e-9 rad/s over the 1.6 rad of joint 1 would take 1.6e9 s
    with pytest.raises(_planning_failed(), match=r"it would take 1.5\d*e\+09 s, more than 10000 s"):
        time_optimal_path(rrr, JointPath(Q0, QF), qd_max=1e-9)
    assert time_optimal_path(rrr, JointPath(Q0, QF), grid=20, qd_max=1e-3).duration < 1e4


def test_bad_paths_are_refused(rrr):
    with pytest.raises(ValueError, match="does not move"):
        time_optimal_path(rrr, JointPath(Q0, Q0))
    with pytest.raises(ValueError, match="q0"):
        JointPath([0.0, np.nan, 0.0], QF)
    with pytest.raises(ValueError, match="3 joints"):
        time_optimal_path(rrr, JointPath([0.0, 0.0], [1.0, 1.0]))
    with pytest.raises(ValueError, match="leaves the workspace"):
        cartesian_path(rrr, [0.3, 0.0, 0.3], [3.0, 0.0, 0.3])
    with pytest.raises(ValueError, match="s:"):
        JointPath(Q0, QF).evaluate([0.5, 1.5])


def test_plot_draws_the_phase_plane_and_torques(rrr, line):
    timing = time_optimal_path(rrr, line, grid=60)
    fig = timing.plot()
    assert len(fig.axes) == 4
    assert np.all(timing.sd <= timing.mvc * (1 + 1e-9) + 1e-12)


def test_save_writes_a_plan_file_that_reads_back(rrr, tmp_path):
    plan = pytest.importorskip("rrr_sym.plan")
    timing = time_optimal_path(rrr, JointPath(Q0, QF), grid=40)
    back = plan.read_plan(timing.save(tmp_path / "timed.npz"), rrr)
    assert back.duration == timing.duration and back.robot == "rrr"
    assert back.limits["tau_max"] == rrr.tau_max.tolist()
    t = np.linspace(0.0, timing.duration, 101)
    np.testing.assert_array_equal(back.trajectory.evaluate(t)[0], timing.trajectory.evaluate(t)[0])
