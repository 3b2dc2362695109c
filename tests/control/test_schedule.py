"""Gain schedules in the closed loop (`rrr_sym.control.GainSchedule`, ``ClosedLoop(segments=K)``).

References: the constant-gain loop itself (a schedule of equal segments must
be it, bit for bit), the Python loop (an independent NumPy implementation of
the same arithmetic), and the computed-torque law evaluated here in NumPy at
the recorded states, which shows which segment's gains each sample used.
"""
from __future__ import annotations

import numpy as np
import pytest

import rrr_sym
from rrr_sym.control import Gains, GainSchedule
from rrr_sym.simulate import ClosedLoop, simulate
from rrr_sym.trajectory import Quintic

RATE, T = 1000.0, 0.3


@pytest.fixture(scope="module")
def move():
    return Quintic(np.deg2rad([0.0, 20.0, -40.0]), np.deg2rad([30.0, 40.0, -30.0]), T)


SCHEDULE = dict(Kp=[[400.0, 300.0, 200.0], [900.0, 100.0, 50.0], [100.0, 800.0, 300.0]],
                Kd=[[40.0, 30.0, 20.0], [60.0, 20.0, 14.0], [20.0, 56.0, 34.0]], Ki=[1.0, 2.0, 0.5])


@pytest.mark.slow
def test_equal_segments_are_the_constant_loop_bit_for_bit(rrr, move):
    constant = ClosedLoop(rrr, rrr, move, "ctc", T, RATE, limits=True)
    scheduled = ClosedLoop(rrr, rrr, move, "ctc", T, RATE, limits=True, segments=3)
    gains = Gains([400.0, 300.0, 200.0], [40.0, 30.0, 20.0], [1.0, 2.0, 0.5])
    same = GainSchedule.equal(np.tile(gains.Kp, (3, 1)), np.tile(gains.Kd, (3, 1)), gains.Ki, duration=T,
                              control_rate=RATE)
    q0 = move.evaluate(0.0)[0] + 0.05
    a, b = constant.run(gains, q0=q0), scheduled.run(same, q0=q0)
    for key in ("q", "qd", "tau", "tau_demand", "tau_feedforward"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    # one segment is the constant loop itself: a one-row schedule runs on it, as its Gains
    one = GainSchedule(gains.Kp[None], gains.Kd[None], gains.Ki, [0.0])
    np.testing.assert_array_equal(constant.run(one, q0=q0).q, a.q)
    assert GainSchedule.equal_starts(3, constant.K, constant.Ts).tolist() == [0.0, 0.101, 0.201]   # ceil(301 j / 3)


@pytest.mark.slow
def test_scheduled_loop_against_the_python_loop_and_the_law_in_numpy(rrr, move):
    schedule = GainSchedule.equal(**(SCHEDULE | {"Ki": 0.0}), duration=T, control_rate=RATE)
    plant = rrr.with_params(payload=rrr.param("payload") + 0.4)
    compiled = simulate(rrr, move, "ctc", duration=T, plant=plant, gains=schedule)
    python = simulate(rrr, move, "ctc", duration=T, plant=plant, gains=schedule, backend="python")
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-13)
    np.testing.assert_allclose(compiled.tau, python.tau, rtol=0, atol=1e-10)
    assert compiled.gain_starts.tolist() == schedule.starts.tolist() and compiled.Kp.tolist() == schedule.Kp.tolist()
    # each sample's torque is computed torque with its own segment's gains: M (qdd_d + Kp e + Kd ed) + h
    starts = np.round(schedule.starts * RATE).astype(int)
    e, ed = compiled.error, compiled.qd_des - compiled.qd
    for k in (0, starts[1] - 1, starts[1], starts[2] - 1, starts[2], len(compiled.t) - 1):
        j = int(np.searchsorted(starts, k, side="right") - 1)
        M = rrr.mass_matrix(compiled.q[k])
        h = rrr.inverse_dynamics(compiled.q[k], compiled.qd[k], np.zeros(3))
        v = compiled.qdd_des[k] + schedule.Kp[j] * e[k] + schedule.Kd[j] * ed[k]
        np.testing.assert_allclose(compiled.tau_demand[k], M @ v + h, rtol=1e-10, atol=1e-10)
    # and the schedule changed the run: the constant segment-0 gains give another one
    first = simulate(rrr, move, "ctc", duration=T, plant=plant, gains=schedule.at(0))
    assert np.abs(first.q - compiled.q).max() > 1e-5


@pytest.mark.parametrize("args, message", [
    (dict(Kp=[400.0, 300.0], Kd=[[40.0, 30.0]], starts=[0.0]),
     r"GainSchedule: Kp: expected one row of gains per segment, shape \(K, n\), got shape \(2,\)"),
    (dict(Kp=[[400.0, 300.0]], Kd=[[40.0, 30.0], [1.0, 2.0]], starts=[0.0]),
     r"GainSchedule: Kd: expected shape \(1, 2\) \(as Kp\), got shape \(2, 2\)"),
    (dict(Kp=[[400.0, float("nan")]], Kd=[[40.0, 30.0]], starts=[0.0]), r"GainSchedule: Kp"),
    (dict(Kp=[[400.0, -1.0]], Kd=[[40.0, 30.0]], starts=[0.0]), r"GainSchedule: Kp\[0\]\[1\]: expected a value >= 0"),
    (dict(Kp=[[1.0], [2.0]], Kd=[[1.0], [2.0]], starts=[0.0, 0.0]),
     r"GainSchedule: starts: expected increasing times from 0, got \[0.0, 0.0\]"),
    (dict(Kp=[[1.0], [2.0]], Kd=[[1.0], [2.0]], starts=[0.1, 0.2]), r"GainSchedule: starts: expected increasing"),
    (dict(Kp=[[1.0], [2.0]], Kd=[[1.0], [2.0]]), r"GainSchedule: starts: expected the start time of each segment"),
    (dict(Kp=[[1.0], [2.0]], Kd=[[1.0], [2.0]], starts=[0.0]), r"GainSchedule: starts: expected 2 numbers"),
])
def test_bad_schedules_are_refused(args, message):
    with pytest.raises(ValueError, match=message):
        GainSchedule(**args)


def test_a_loop_refuses_gains_of_another_shape(rrr, move):
    constant = ClosedLoop(rrr, rrr, move, "ctc", T, RATE)
    scheduled = ClosedLoop(rrr, rrr, move, "ctc", T, RATE, segments=3)
    schedule = GainSchedule.equal(**SCHEDULE, duration=T, control_rate=RATE)
    with pytest.raises(ValueError, match=r"gains: expected a rrr_sym.control.Gains \(this loop has constant gains\), "
                                         r"got a GainSchedule of 3 segments"):
        constant.run(schedule)
    with pytest.raises(ValueError, match=r"gains: expected a rrr_sym.control.GainSchedule of 3 segments \(the loop's\)"):
        scheduled.run(schedule.at(0))
    off = GainSchedule(schedule.Kp, schedule.Kd, schedule.Ki, [0.0, 0.1005, 0.2])
    with pytest.raises(ValueError, match=r"gains: starts: expected segment starts on controller samples"):
        scheduled.run(off)
    with pytest.raises(ValueError, match=r"segments: smc takes constant gains"):
        ClosedLoop(rrr, rrr, move, "smc", T, RATE, segments=2)
    with pytest.raises(ValueError, match=r"gains: given together with Kp, Kd or Ki"):
        simulate(rrr, move, "ctc", Kp=100.0, duration=T, gains=schedule)
    with pytest.raises(ValueError, match=r"gains: a GainSchedule is for the built-in"):
        simulate(rrr, move, "smc", duration=T, gains=schedule)
