"""Inverse kinematics, against an independent textbook DH forward kinematics."""
from __future__ import annotations

import dataclasses
import math
import re
import types

import numpy as np
import pytest

import rrr_sym.trajectory
import rrr_sym.trajectory.ik
from rrr_sym.model.limits import LIMIT_SLACK
from rrr_sym.trajectory.ik import IKSolution, is_rrr_arm, numeric_ik, rrr_ik, rrr_ik_all, within_limits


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


def solved(solution):
    """The joint values of a solution that must have succeeded, after checking the result's fields."""
    assert isinstance(solution, IKSolution)
    assert solution.success and solution.reason == "", solution.reason
    assert solution.q.shape in ((3,), (6,)) and not solution.q.flags.writeable
    return solution.q


# -- the closed form ------------------------------------------------------------------------------
def test_ik_all_branches_reach_random_targets(rrr):
    rng = np.random.default_rng(7)
    for target in reachable_targets(rrr, rng, 40):
        solutions = rrr_ik_all(rrr, target)
        assert set(solutions) == {("front", "up"), ("front", "down"), ("back", "up"), ("back", "down")}
        for key, solution in solutions.items():
            q = solved(solution)
            assert solution.iterations == 0 and solution.residual < 1e-10
            assert q.shape == (3,) and np.all(np.abs(q) <= math.pi)
            np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], target, rtol=0, atol=1e-10, err_msg=str(key))
            np.testing.assert_allclose(dh_origins(rrr.manifest, q)[-1], target, atol=1e-10)
            np.testing.assert_array_equal(q, rrr_ik(rrr, target, *key).q)
        qs = [s.q for s in solutions.values()]
        for i in range(4):
            for j in range(i + 1, 4):
                gap = np.abs(np.angle(np.exp(1j * (qs[i] - qs[j])))).max()
                assert gap > 1e-3, "two branches coincide"


def test_elbow_up_is_above_the_shoulder_tool_line(rrr):
    rng = np.random.default_rng(8)
    for target in reachable_targets(rrr, rng, 40):
        for shoulder in ("front", "back"):
            up, down = solved(rrr_ik(rrr, target, shoulder, "up")), solved(rrr_ik(rrr, target, shoulder, "down"))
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
        q = solved(rrr_ik(rrr, [0.55, 0.0, 0.21], "front", elbow))
        np.testing.assert_allclose(q, 0.0, atol=1e-6)  # full stretch: the IK is ill-conditioned only in q3
        np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], [0.55, 0.0, 0.21], atol=1e-12)


def test_ik_on_the_base_axis_picks_q1_zero(rrr):
    target = [0.0, 0.0, 0.45]
    q = solved(rrr_ik(rrr, target, "front", "up"))
    assert q[0] == 0.0
    assert abs(rrr_ik(rrr, target, "back", "up").q[0]) == pytest.approx(math.pi)
    for solution in rrr_ik_all(rrr, target).values():
        np.testing.assert_allclose(rrr.tool_pose(solved(solution))[:3, 3], target, atol=1e-12)


@pytest.mark.parametrize("target, distance", [([1.0, 0.0, 0.21], "1"), ([0.01, 0.0, 0.21], "0.01"),
                                              ([0.0, 0.0, 0.9], "0.69")])
def test_ik_out_of_reach_is_a_failed_solution(rrr, target, distance):
    solution = rrr_ik(rrr, target)
    assert not solution.success and solution.iterations == 0
    assert re.fullmatch(rf"target \(.*\) is out of reach: its distance from the shoulder is {distance} m, "
                        rf"the arm reaches from 0.05 to 0.55 m", solution.reason)
    # q is the closest pose: the arm stretched (or folded) straight towards the target, so the residual is the
    # distance of the target from the reachable shell (the shoulder is at (0, 0, 0.21); reach 0.05 to 0.55 m).
    shoulder = np.array([0.0, 0.0, 0.21])
    R = np.linalg.norm(np.array(target) - shoulder)
    assert solution.residual == pytest.approx(R - 0.55 if R > 0.55 else 0.05 - R, rel=1e-9)
    np.testing.assert_allclose(dh_origins(rrr.manifest, solution.q)[-1], rrr.tool_pose(solution.q)[:3, 3],
                               atol=1e-12)
    with pytest.raises(ValueError, match=rf"^the target: no inverse-kinematics solution: target \(.*\) is out of "
                                         rf"reach: its distance from the shoulder is {distance} m"):
        solution.q_or_raise()


def test_ik_solution_is_frozen_and_read_only(rrr):
    solution = rrr_ik(rrr, [0.3, 0.2, 0.4])
    with pytest.raises(dataclasses.FrozenInstanceError):
        solution.success = False
    with pytest.raises(ValueError):
        solution.q[0] = 1.0
    assert solution.q_or_raise("xyz") is solution.q


def test_ik_rejects_other_structures(rrr, puma560):
    assert is_rrr_arm(rrr) and not is_rrr_arm(puma560)
    with pytest.raises(ValueError, match=r"'puma560' does not have .*: it has 6 joints, expected 3; use numeric_ik"):
        rrr_ik(puma560, [0.5, 0.0, 0.5])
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


@pytest.mark.parametrize("kwargs, message", [
    (dict(shoulder="left"), r"rrr_ik: shoulder: expected one of front, back, got 'left'"),
    (dict(elbow="high"), r"rrr_ik: elbow: expected one of up, down, got 'high'"),
    (dict(elbow=None), r"rrr_ik: elbow: expected one of up, down, got None"),
    (dict(xyz=[0.3, 0.0]), r"rrr_ik: xyz: expected 3 numbers, got 2 values"),
    (dict(xyz=[0.3, math.inf, 0.0]), r"rrr_ik: xyz: expected finite values, got inf at index 1"),
    (dict(xyz=[0.3, 0.1j, 0.0]), r"rrr_ik: xyz: expected real numbers"),
    (dict(xyz="0.3 0 0"), r"rrr_ik: xyz: expected 3 numbers, got the string"),
    (dict(xyz=[True, False, True]), r"rrr_ik: xyz: expected numbers .*got booleans"),
    (dict(xyz=[[0.3], [0.0, 0.1], 0.2]), r"rrr_ik: xyz: expected 3 numbers, got .*ragged"),
    (dict(xyz=[0.3, 1e400, 0.0]), r"rrr_ik: xyz: expected finite values, got inf"),
])
def test_ik_argument_errors(rrr, kwargs, message):
    args = dict(xyz=[0.3, 0.0, 0.3]) | kwargs
    with pytest.raises(ValueError, match=message):
        rrr_ik(rrr, **args)


# -- the numeric solver ---------------------------------------------------------------------------
def test_numeric_ik_rrr_and_puma(rrr, puma560):
    rng = np.random.default_rng(9)
    for model in (rrr, puma560):
        for _ in range(5):
            q_true = rng.uniform(-1.0, 1.0, model.n)
            target = model.tool_pose(q_true)[:3, 3]
            solution = numeric_ik(model, target, q0=q_true + rng.uniform(-0.2, 0.2, model.n))
            q = solved(solution)
            assert 1 <= solution.iterations <= 200
            error = np.linalg.norm(model.tool_pose(q)[:3, 3] - target)
            assert error < 1e-9 and solution.residual == pytest.approx(error, rel=1e-6, abs=1e-15)
            if model is rrr:  # an FK that shares no code with the model
                np.testing.assert_allclose(dh_origins(model.manifest, q)[-1], target, atol=1e-9)
    target = [0.3, 0.1, 0.4]
    q = solved(numeric_ik(rrr, target))  # default start
    assert np.linalg.norm(rrr.tool_pose(q)[:3, 3] - target) < 1e-9
    start = np.array([0.1, 0.8, -1.2])
    before = start.copy()
    numeric_ik(rrr, target, q0=start)
    np.testing.assert_array_equal(start, before)  # the start is not changed in place


def test_numeric_ik_out_of_reach_is_a_failed_solution(rrr):
    solution = numeric_ik(rrr, [2.0, 0.0, 0.0])
    assert not solution.success
    assert re.fullmatch(r"did not converge to \(2, 0, 0\): residual 1.4\d m after \d+ iterations \(tol 1e-10 m\); "
                        r".*the target may be out of reach.*", solution.reason)
    # the shoulder is at (0, 0, 0.21) and the arm reaches 0.55 m: no pose comes closer than |(2, 0, -0.21)| - 0.55
    assert solution.residual >= math.hypot(2.0, 0.21) - 0.55 - 1e-12
    assert solution.residual == pytest.approx(np.linalg.norm(rrr.tool_pose(solution.q)[:3, 3] - [2.0, 0.0, 0.0]))
    few = numeric_ik(rrr, [0.3, 0.1, 0.4], max_iter=1)
    assert not few.success and few.iterations == 1 and "max_iter = 1 iterations were not enough" in few.reason


@pytest.mark.parametrize("kwargs, message", [
    (dict(q0=[0.0, 0.0, 0.0]), r"numeric_ik: q0: expected 6 numbers, got 3 values"),
    (dict(q0=[0.0, 0.0, 0.0, 0.0, math.nan, 0.0]), r"numeric_ik: q0: expected finite values, got nan at index 4"),
    (dict(tol=0.0), r"numeric_ik: tol: expected a value > 0 m, got 0"),
    (dict(tol=math.nan), r"numeric_ik: tol: expected a finite number, got nan"),
    (dict(tol="1e-9"), r"numeric_ik: tol: expected a number, got '1e-9'"),
    (dict(damping=-1.0), r"numeric_ik: damping: expected a value >= 0 m, got -1"),
    (dict(damping=math.inf), r"numeric_ik: damping: expected a finite number, got inf"),
    (dict(max_iter=0), r"numeric_ik: max_iter: expected an integer >= 1 and <= 100000, got 0"),
    (dict(max_iter=10**9), r"numeric_ik: max_iter: expected an integer >= 1 and <= 100000, got 1000000000"),
    (dict(max_iter=2.5), r"numeric_ik: max_iter: expected an integer, got 2.5"),
    (dict(max_iter=True), r"numeric_ik: max_iter: expected an integer, got True"),
    (dict(xyz=[0.3, math.nan, 0.1]), r"numeric_ik: xyz: expected finite values, got nan at index 1"),
    (dict(xyz=[0.3, 0.1]), r"numeric_ik: xyz: expected 3 numbers, got 2 values"),
])
def test_numeric_ik_argument_errors(puma560, kwargs, message):
    args = dict(xyz=[0.5, 0.1, 0.4]) | kwargs
    with pytest.raises(ValueError, match=message):
        numeric_ik(puma560, **args)


def test_within_limits(rrr, puma560):
    assert within_limits(rrr, [0.0, 0.0, 0.0])
    # the seed arm's limits are +-3.14159, the robot file's half turn: pi is on it (within LIMIT_SLACK, as for
    # every limit check), a pose beyond the slack is not
    assert within_limits(rrr, [math.pi, 0.0, 0.0])
    assert not within_limits(rrr, [3.14159 + 2 * LIMIT_SLACK, 0.0, 0.0])
    assert not within_limits(rrr, [0.0, -3.14159 - 2 * LIMIT_SLACK, 0.0])
    np.testing.assert_array_equal(within_limits(puma560, [np.zeros(6), np.full(6, 3.0)]), [True, False])
    np.testing.assert_array_equal(within_limits(rrr, np.zeros((4, 3))[::2]), [True, True])  # a strided view
    with pytest.raises(ValueError, match=r"within_limits: q: expected shape \(3,\) or \(N, 3\), got shape \(2,\)"):
        within_limits(rrr, [0.0, 0.0])
    with pytest.raises(ValueError, match=r"within_limits: q: expected finite values, got nan at index 1"):
        within_limits(rrr, [0.0, math.nan, 0.0])  # NaN is not "outside the limits": it is no pose


def test_ik_is_importable_from_trajectory():
    # task_space_move and the CLIs import them from there
    for name in ("IKSolution", "rrr_ik", "rrr_ik_all", "numeric_ik", "within_limits"):
        assert getattr(rrr_sym.trajectory, name) is getattr(rrr_sym.trajectory.ik, name)


@pytest.mark.parametrize("target", [[1e300, 0.0, 0.0], [1e308, -1e308, 0.0]])
def test_absurdly_far_targets_fail_with_their_true_distance(rrr, puma560, target):
    distance = math.hypot(*target)  # 1.4e308 is still a float; its square is not
    for solution in (rrr_ik(rrr, target), numeric_ik(rrr, target), numeric_ik(puma560, target)):
        assert not solution.success and np.isfinite(solution.q).all()
        assert solution.residual == pytest.approx(distance, rel=1e-12)


def test_every_joint_limit_check_has_one_slack(rrr):
    """A pose on a limit (the robot file's 3.14159 for the half turn, +-pi given) is inside for the task's q0,
    inverse kinematics and the planner alike, and a pose beyond the slack outside for all three."""
    from rrr_sym.model.limits import first_outside
    from rrr_sym.task import outside_limits

    on, beyond = [math.pi, 0.0, 0.0], [3.14159 + 2 * LIMIT_SLACK, 0.0, 0.0]
    assert outside_limits(np.array(on), rrr.manifest) is None and within_limits(rrr, on)
    assert first_outside(on, rrr.q_limits) is None
    assert outside_limits(np.array(beyond), rrr.manifest) == (0, -3.14159, 3.14159)
    assert not within_limits(rrr, beyond) and first_outside(beyond, rrr.q_limits) == (0, -3.14159, 3.14159)
