"""What the tuner returns can be trusted: a damping floor, the error changes it reports, references it refuses.

The references are independent of the NLP: the damping ratio of each joint's
linearised error dynamics from the mass matrices alone, the tracking errors
of the initial and tuned gains from `rrr_sym.simulate.simulate`, and the
inverse dynamics of the plants along the reference.
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from rrr_sym.control import Gains
from rrr_sym.simulate import simulate
from rrr_sym.trajectory import Quintic
from rrr_sym.tune import (DEFAULT_SCENARIOS, GainProblem, ReferenceBeyondTorque, Scenario, Weights,
                          tune_gains)

Q_START = np.deg2rad([0.0, 20.0, -40.0])
Q_END = np.deg2rad([90.0, 60.0, -30.0])
RUN_T = 3.0


@pytest.fixture(scope="module")
def move():
    return Quintic(Q_START, Q_END, 3.0)


def least_loop_gain(model, trajectory, controller, duration, scenarios, rate=1000.0):
    """Per joint, the smallest diagonal entry of G = M_plant^-1 M_model (ctc) or M_plant^-1 (pdg, pid) along
    the reference at the controller samples, over the scenarios' plants (the robot file's arm plus a payload)."""
    q = trajectory.evaluate(np.arange(int(round(duration * rate)) + 1) / rate)[0]
    M_model = model.mass_matrix(q)
    least = np.full(model.n, np.inf)
    for sc in scenarios:
        M = model.with_params(payload=sc.payload).mass_matrix(q)
        right = M_model if controller == "ctc" else np.broadcast_to(np.eye(model.n), M.shape)
        G = np.linalg.solve(M, right)
        least = np.minimum(least, np.diagonal(G, axis1=1, axis2=2).min(axis=0))
    return least


def damping(Kp, Kd, g):
    """The damping ratio of e'' + g Kd e' + g Kp e = 0."""
    return g * np.asarray(Kd) / (2 * np.sqrt(g * np.asarray(Kp)))


@pytest.fixture(scope="module")
def ctc_default(rrr, move):
    return tune_gains(rrr, move, duration=RUN_T, verbose=False)


@pytest.mark.slow
def test_default_floor_damps_every_joint_of_ctc(rrr, move, ctc_default):
    g = least_loop_gain(rrr, move, "ctc", RUN_T, DEFAULT_SCENARIOS)
    Kp, Kd = ctc_default.gains.Kp, ctc_default.gains.Kd
    assert (damping(Kp, Kd, g) >= 0.5 * (1 - 1e-6)).all(), damping(Kp, Kd, g)
    assert (Kd / (2 * np.sqrt(Kp)) >= 0.5 * (1 - 1e-6)).all()     # the exact model's own error dynamics too
    assert ctc_default.damping == pytest.approx(damping(Kp, Kd, g), rel=1e-9)
    assert ctc_default.initial_damping.min() >= 0.5 * (1 - 1e-9)       # the start was raised onto the floor


@pytest.mark.slow
def test_default_floor_damps_every_joint_of_pd_gravity(rrr, move):
    scenarios = (Scenario("payload 0.25 kg", payload=0.25),)
    result = tune_gains(rrr, move, duration=1.0, controller="pdg", scenarios=scenarios, verbose=False)
    g = least_loop_gain(rrr, move, "pdg", 1.0, scenarios)
    assert (damping(result.gains.Kp, result.gains.Kd, g) >= 0.5 * (1 - 1e-6)).all()


def test_initial_gains_below_the_floor_are_raised_onto_it(rrr, move):
    g = least_loop_gain(rrr, move, "ctc", RUN_T, DEFAULT_SCENARIOS)
    prob = GainProblem(rrr, move, duration=RUN_T, initial=Gains([400.0] * 3, [4.0] * 3))
    assert damping(prob.initial.Kp, prob.initial.Kd, g) == pytest.approx([0.5] * 3, rel=1e-9)
    assert {(c.gain, c.joint, c.reason) for c in prob.clipped} >= {("Kd", 1, "damping"), ("Kd", 2, "damping")}
    assert "clipped to the damping floor (zeta_min)" in prob.clipped[0].message
    # no floor: the gains start where they were asked to
    prob = GainProblem(rrr, move, duration=RUN_T, initial=Gains([400.0] * 3, [4.0] * 3), zeta_min=0)
    assert prob.initial.Kd.tolist() == [4.0] * 3 and prob.clipped == ()


@pytest.mark.parametrize("zeta_min, message", [
    (-0.5, r"zeta_min: expected a value >= 0, got -0.5"),
    (float("nan"), r"zeta_min: expected a finite number, got nan"),
    (float("inf"), r"zeta_min: expected a finite number, got inf"),
    ("0.5", r"zeta_min: expected a number, got '0.5'"),
    (1e6, r"zeta_min: a damping ratio of 1e\+06 on joint 1 needs Kd >= .* even at the lowest Kp 10 \(kp_bounds\)"),
])
def test_bad_damping_floors_are_refused(rrr, move, zeta_min, message):
    with pytest.raises(ValueError, match=message):
        GainProblem(rrr, move, duration=RUN_T, zeta_min=zeta_min)


def max_errors(model, trajectory, gains, payload, duration):
    run = simulate(model, trajectory, "ctc", Kp=gains.Kp, Kd=gains.Kd, duration=duration,
                   plant=model.with_params(payload=payload))
    return np.abs(run.q_des - run.q).max(axis=0)


@pytest.mark.slow
def test_an_error_that_grows_is_a_warning_with_the_numbers(rrr, move):
    """Joint 2's error unweighted (Q = 0): the tuner saves its feedback torque and its error grows."""
    with pytest.warns(RuntimeWarning) as caught:
        result = tune_gains(rrr, move, duration=RUN_T, verbose=False, weights=Weights.for_joints(3, Q=[1.0, 0.0, 1.0]))
    text = " ".join(str(w.message) for w in caught)
    assert "track worse than the initial ones" in text and "weights Q [1.0, 0.0, 1.0]" in text
    grown = [g for g in result.error_growth if g.joint == 2 and g.metric == "max_error"]
    assert grown, result.error_growth
    for g in grown:
        payload = next(sc.payload for sc in result.scenarios if sc.name == g.scenario)
        before = max_errors(rrr, move, result.initial, payload, RUN_T)[1]
        after = max_errors(rrr, move, result.gains, payload, RUN_T)[1]
        assert after > before
        assert (g.before, g.after) == pytest.approx((before, after), rel=1e-9)
        shown = f"{g.scenario}, joint 2: max |error| {np.degrees(before):.4g} -> {np.degrees(after):.4g} deg"
        assert shown in text


def test_a_reference_beyond_tau_max_is_refused_before_any_work(rrr):
    """A move in 0.4 s: the payloads' inverse dynamics along it exceed joint 1's tau_max."""
    fast = Quintic(Q_START, Q_END, 0.4)
    t = np.arange(401) / 1000.0
    q, qd, qdd = fast.evaluate(t)
    used = {sc.name: np.abs(rrr.with_params(payload=sc.payload).inverse_dynamics(q, qd, qdd)).max(axis=0)
            / rrr.tau_max for sc in DEFAULT_SCENARIOS}
    assert used["payload 0 kg"].max() < 1 < used["payload 0.5 kg"].max()
    with pytest.raises(ReferenceBeyondTorque) as info:
        GainProblem(rrr, fast, duration=0.4)
    exc = info.value
    assert isinstance(exc, ValueError) and exc.scenario != "payload 0 kg" and not exc.gravity
    assert exc.torque > exc.tau_max == rrr.tau_max[exc.joint - 1]
    for name, fraction in exc.used:
        assert fraction == pytest.approx(used[name], rel=1e-9)
    assert re.search(rf"scenario '{exc.scenario}': following the reference exactly takes [0-9.]+ N m on joint "
                     rf"{exc.joint} at t = ", str(exc))
    assert "payload 0 kg: " + ", ".join(f"{u:.0%}" for u in used["payload 0 kg"]) in str(exc)


def test_gravity_beyond_tau_max_is_refused_naming_the_joint_and_the_torque(rrr, move):
    """Gravity 10 times the robot file's: holding the start pose takes 10 times its gravity torque."""
    heavy = rrr.with_params(g_z=10 * rrr.params[rrr.param_names.index("g_z")])
    G = heavy.gravity(Q_START)
    j = int(np.argmax(np.abs(G) > heavy.tau_max))
    assert abs(G[j]) > heavy.tau_max[j]
    with pytest.raises(ReferenceBeyondTorque) as info:
        GainProblem(heavy, move, duration=1.0, scenarios=(Scenario("nominal"),))
    exc = info.value
    assert exc.gravity and exc.joint == j + 1 and exc.time == 0.0
    assert f"holding the pose at t = 0 s against gravity takes {abs(G[j]):.4g} N m on joint {j + 1}, more than " \
           f"its limit {heavy.tau_max[j]:.4g} N m" in str(exc)


def test_a_scenario_that_starts_beyond_a_joint_limit_is_refused_before_any_work(scara):
    """The scara's quill has limits [0, 0.2] m: a scenario 0.5 m off the reference's start at 0.1 m starts it at
    0.6 m, where the arm cannot be; its tuned gains would be for a plant that cannot exist."""
    lo, hi = scara.q_limits[2]
    start = np.array([0.0, 0.0, 0.1, 0.0])
    move = Quintic(start, [0.5, -0.5, 0.15, 0.5], 2.0)
    assert not lo <= start[2] + 0.5 <= hi and lo <= start[2] + 0.05 <= hi
    with pytest.raises(ValueError, match=r"scenarios: Scenario 'quill off' starts joint 3 at 0\.6 m, outside its "
                                         r"limits \[0, 0\.2\] m \(the reference's start 0\.1 m plus the offset 0\.5 m\)"):
        GainProblem(scara, move, duration=2.0, scenarios=(Scenario("quill off", offset=(0, 0, 0.5, 0)),))
    GainProblem(scara, move, duration=2.0, scenarios=(Scenario("quill off", offset=(0, 0, 0.05, 0)),))
