"""Joint position limits in simulation (`rrr_sym.simulate.position_limits`) against references written here.

The references: the quintic's closed form (where a reference crosses a
limit), counts of the recorded samples beyond a limit, the plant's own
energy ``T + V`` (an inelastic stop never adds energy), and the same run
without stops (a joint that never reaches one runs bit for bit the same).
The issue's run: the bundled SCARA with a 2 kg payload the controller does
not know of sinks through joint 3's upper limit of 0.2 m.
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import rrr_sym
from rrr_sym.control import Gains
from rrr_sym.errors import InputError
from rrr_sym.model.limits import LIMIT_SLACK
from rrr_sym.simulate import ClosedLoop, PositionLimitWarning, simulate
from rrr_sym.trajectory import Quintic

DEG = np.pi / 180


@pytest.fixture(scope="module")
def scara():
    return rrr_sym.load("scara")


@pytest.fixture(scope="module")
def issue_move():
    """The issue's move: joint 3 from 0.15 m to its upper limit 0.2 m, in 3 s."""
    return Quintic([0.0, 30 * DEG, 0.15, 0.0], [60 * DEG, -30 * DEG, 0.2, 90 * DEG], duration=3.0)


def _run(model, trajectory, **kwargs):
    """simulate(...) and the PositionLimitWarnings it gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(model, trajectory, **kwargs)
    return result, [str(w.message) for w in caught if issubclass(w.category, PositionLimitWarning)]


@pytest.fixture(scope="module")
def issue_runs(scara, issue_move):
    plant = scara.with_params(payload=2.0)
    common = dict(controller="ctc", Kp=400, Kd=40, duration=4.0, plant=plant)
    return {mode: _run(scara, issue_move, position_limits=mode, **common) for mode in ("warn", "stop")} | {
        "every7": _run(scara, issue_move, record_every=7, **common),
        "python": _run(scara, issue_move, backend="python", **common)}


def beyond_by_hand(q, limits):
    """Samples beyond the limits (by more than the slack every limit check allows), per joint."""
    return (q > limits[:, 1] + LIMIT_SLACK) | (q < limits[:, 0] - LIMIT_SLACK)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_reference_outside_the_limits_is_refused_naming_joint_time_value_limit(scara, backend):
    # joint 3: 0.15 -> 0.25 m in 3 s; the quintic 0.15 + 0.1 s(t / 3) passes 0.2 at s = 1/2, t = 1.5 s
    move = Quintic([0.0, 0.5, 0.15, 0.0], [0.0, 0.5, 0.25, 0.0], duration=3.0)
    with pytest.raises(InputError) as err:
        simulate(scara, move, duration=4.0, backend=backend)
    text = str(err.value)
    assert "joint 3" in text and "upper limit 0.2 m" in text and "[0, 0.2] m" in text
    t = float(re.search(r"at t = ([0-9.]+) s", text).group(1))
    assert t == pytest.approx(1.501, abs=1e-9)   # the first controller sample beyond 0.2 + slack
    value = float(re.search(r"q_des = ([0-9.]+) m", text).group(1))
    tau = t / 3.0
    assert value == pytest.approx(0.15 + 0.1 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), rel=1e-5)
    assert value > 0.2 + LIMIT_SLACK


def test_a_revolute_reference_is_named_in_degrees_and_closed_loop_refuses_it_too(scara):
    move = Quintic([0.0, 0.0, 0.1, 0.0], [-3.0, 0.0, 0.1, 0.0], duration=1.0)  # joint 1 limits +-2.5 rad
    with pytest.raises(InputError, match=r"joint 1 at t = [0-9.]+ s: q_des = -143\.[0-9]+ deg .*lower limit "
                                         r"-143\.239 deg"):
        ClosedLoop(scara, scara, move, "ctc", duration=1.0)
    # the reference is not wrapped: a limit is a limit
    with pytest.raises(InputError, match="position_limits='ignore'"):
        simulate(scara, move, duration=1.0, position_limits="stop")


def test_ignore_runs_a_reference_outside_the_limits_and_still_measures(scara):
    move = Quintic([0.0, 0.5, 0.15, 0.0], [0.0, 0.5, 0.25, 0.0], duration=1.0)
    result, warned = _run(scara, move, duration=1.5, position_limits="ignore")
    assert not warned
    beyond = beyond_by_hand(result.q, scara.q_limits)
    assert beyond[:, 2].any()
    np.testing.assert_array_equal(result.time_beyond_position_limit, beyond.sum(axis=0) * 1e-3)


def test_the_issue_run_warns_and_measures_the_time_and_overshoot_beyond(issue_runs, scara):
    result, warned = issue_runs["warn"]
    q = result.q
    beyond = beyond_by_hand(q, scara.q_limits)
    assert beyond[:, 2].sum() > 1000 and not beyond[:, [0, 1, 3]].any()
    np.testing.assert_array_equal(result.time_beyond_position_limit, beyond.sum(axis=0) * 1e-3)
    assert result.position_overshoot[2] == pytest.approx(q[:, 2].max() - 0.2, rel=1e-12)
    assert q[:, 2].max() > 0.236   # the issue's 0.238 m
    np.testing.assert_array_equal(result.position_overshoot[[0, 1, 3]], 0.0)
    first = result.t[np.argmax(beyond[:, 2])]
    assert len(warned) == 1
    assert warned[0].startswith("joint 3 (prismatic) went beyond its position limits [0, 0.2] m at "
                                f"t = {first:.6g} s, by up to {q[:, 2].max() - 0.2:.6g} m, for "
                                f"{beyond[:, 2].sum() * 1e-3:.6g} s")
    metrics = result.metrics()
    assert metrics["time_beyond_position_limit"][2] == pytest.approx(beyond[:, 2].sum() * 1e-3)


def test_the_loops_accumulate_the_same_counts_as_the_rows(issue_runs):
    full = issue_runs["warn"][0]
    beyond = beyond_by_hand(full.q, full.q_limits)
    for key in ("every7", "python"):
        result, warned = issue_runs[key]
        assert len(warned) == 1 and warned[0].startswith("joint 3 (prismatic) went beyond")
        np.testing.assert_allclose(result.time_beyond_position_limit, beyond.sum(axis=0) * 1e-3, rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.position_overshoot, full.position_overshoot, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(result.first_beyond_position_limit, full.first_beyond_position_limit,
                                   rtol=0, atol=1e-12)
    assert issue_runs["every7"][0].accumulated is not None   # from the loop's sums, not from its rows


def test_the_readme_seed_run_stays_within_its_limits():
    model = rrr_sym.load("rrr")
    move = Quintic(np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0]), duration=3.0)
    result, warned = _run(model, move, controller="ctc", Kp=400, Kd=40, duration=4.0)
    assert not warned
    np.testing.assert_array_equal(result.time_beyond_position_limit, 0.0)
    np.testing.assert_array_equal(result.position_overshoot, 0.0)
    assert result.q_limits.shape == (3, 2) and result.position_limits == "warn"


def test_an_end_stop_holds_the_joint_on_its_limit_at_rest(issue_runs):
    result, warned = issue_runs["stop"]
    q, qd = result.q[:, 2], result.qd[:, 2]
    assert q.max() == 0.2 and (q >= 0.0).all()
    contact = int(np.argmax(q == 0.2))
    free = issue_runs["warn"][0]
    # up to the first contact the run is the run without stops, bit for bit
    np.testing.assert_array_equal(result.q[:contact], free.q[:contact])
    assert free.q[contact, 2] > 0.2 or free.q[contact + 1, 2] > 0.2
    # the payload presses it onto the stop from then on: at the limit, at rest
    np.testing.assert_array_equal(q[contact:], 0.2)
    np.testing.assert_array_equal(qd[contact:], 0.0)
    np.testing.assert_array_equal(result.time_beyond_position_limit, 0.0)
    assert len(warned) == 1 and warned[0].startswith(f"joint 3 (prismatic) met its end stop at 0.2 m at "
                                                     f"t = {result.t[contact]:.6g} s")


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_passive_arm_thrown_onto_its_stop_loses_energy_and_stays_there(scara, backend):
    """Zero torque (pid, zero gains), joint 3 thrown outward at 0.3 m/s and pulled by gravity onto its stop at
    0.2 m, the revolute joints spinning: T + V never grows (RK4 at 0.1 ms keeps it to 1e-9 in free flight),
    it drops at the impact, and joint 3 stays on the stop at rest."""
    q0, qd0 = np.array([0.2, -0.4, 0.1, 0.3]), np.array([1.0, -1.5, 0.3, 2.0])
    hold = Quintic(q0, q0, duration=0.0)
    zero = dict(controller="pid", Kp=0.0, Kd=0.0, Ki=0.0, duration=1.0, dt=1e-4, q0=q0, qd0=qd0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(scara, hold, position_limits="stop", backend=backend, **zero)
        free = simulate(scara, hold, position_limits="warn", backend=backend, **zero)
    energy = scara.kinetic_energy(result.q, result.qd) + scara.potential_energy(result.q)
    assert np.diff(energy).max() < 1e-9 * energy[0]
    contact = int(np.argmax(result.q[:, 2] == 0.2))
    assert 0 < contact < len(result.t) - 100
    np.testing.assert_array_equal(result.q[contact:, 2], 0.2)
    np.testing.assert_array_equal(result.qd[contact:, 2], 0.0)
    assert energy[-1] < energy[0] - 1e-3   # the impact took kinetic energy
    assert free.q[:, 2].max() > 0.25 and free.time_beyond_position_limit[2] > 0.5


def test_end_stops_are_the_same_in_both_loops(scara, issue_move):
    """Joint 3 thrown onto its stop at 2 m/s, then pressed onto it by the payload: one impact, then contact."""
    kwargs = dict(controller="ctc", Kp=400, Kd=40, duration=4.0, plant=scara.with_params(payload=2.0),
                  qd0=[0.0, 0.0, 2.0, 0.0], position_limits="stop")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PositionLimitWarning)
        compiled = simulate(scara, issue_move, **kwargs)
        python = simulate(scara, issue_move, backend="python", **kwargs)
    first = int(np.argmax(compiled.q[:, 2] == 0.2))
    assert 0 < first < 100 and compiled.qd[first - 1, 2] > 0.5   # an impact at speed
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled.qd, python.qd, rtol=0, atol=1e-9)


def test_a_run_that_never_reaches_a_stop_is_unchanged_bit_for_bit():
    model = rrr_sym.load("rrr")
    move = Quintic(np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0]), duration=3.0)
    for backend in ("compiled", "python"):
        plain = simulate(model, move, duration=3.5, backend=backend)
        stopped, warned = _run(model, move, duration=3.5, backend=backend, position_limits="stop")
        assert not warned
        for name in ("q", "qd", "tau", "qdd"):
            np.testing.assert_array_equal(getattr(stopped, name), getattr(plain, name))


@pytest.mark.parametrize("value", ["bogus", "", None, 3, "STOP"])
def test_a_bad_position_limits_is_refused(scara, issue_move, value):
    with pytest.raises(InputError, match="position_limits"):
        simulate(scara, issue_move, position_limits=value)
    with pytest.raises(InputError, match="position_limits"):
        ClosedLoop(scara, scara, issue_move, position_limits=value)


def test_end_stops_refuse_the_adaptive_integrator(scara, issue_move):
    with pytest.raises(InputError, match="position_limits: the end stops act after every RK4 step"):
        simulate(scara, issue_move, position_limits="stop", integrator="adaptive")


def test_the_limits_survive_the_npz_file(issue_runs, tmp_path):
    result = issue_runs["warn"][0]
    back = type(result).from_npz(result.to_npz(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.q_limits, result.q_limits)
    assert back.position_limits == "warn"
    np.testing.assert_array_equal(back.time_beyond_position_limit, result.time_beyond_position_limit)


def test_a_result_without_limits_says_it_does_not_know(issue_runs):
    result = issue_runs["warn"][0]
    bare = type(result)(result.t, result.q, result.qd, result.qdd, result.tau, result.tau_demand, result.q_des,
                        result.qd_des, result.qdd_des, result.tau_max)
    assert np.isnan(bare.time_beyond_position_limit).all() and np.isnan(bare.position_overshoot).all()
    assert bare.metrics()["time_beyond_position_limit"] == [None] * 4


def test_closed_loop_runs_its_end_stops_without_simulate(scara, issue_move):
    loop = ClosedLoop(scara.with_params(payload=2.0), scara, issue_move, "ctc", duration=4.0, position_limits="stop")
    result = loop.run(Gains(np.full(4, 400.0), np.full(4, 40.0), np.zeros(4)))
    assert result.q[:, 2].max() == 0.2 and result.position_limits == "stop"


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_brief_contact_with_a_stop_is_counted_at_every_step_whatever_is_kept(scara, backend):
    """Joint 3 thrown up at 1 m/s against gravity meets its lower stop (0 m) for one controller step, falls
    back and comes to rest on its upper stop (0.2 m): the time on the stops is counted at every controller
    step, as the time beyond the limits is, so a run that keeps every 50th sample still reports (and warns
    of) the first contact, which none of its kept samples shows."""
    q0, qd0 = np.array([0.2, -0.4, 0.05, 0.3]), np.array([1.0, -1.5, -1.0, 2.0])
    hold = Quintic(q0, q0, duration=0.0)
    zero = dict(controller="pid", Kp=0.0, Kd=0.0, Ki=0.0, duration=0.5, q0=q0, qd0=qd0, position_limits="stop",
                backend=backend)
    every, warned_every = _run(scara, hold, **zero)
    on = (every.q == scara.q_limits[:, 0]) | (every.q == scara.q_limits[:, 1])   # the stop puts q exactly on it
    first = int(np.argmax(on[:, 2]))
    assert every.q[first, 2] == 0.0 and not on[first + 1, 2] and on[-1, 2]   # a brief contact, then rest
    sparse, warned_sparse = _run(scara, hold, record_every=50, **zero)
    assert not ((sparse.q == scara.q_limits[:, 0]) | (sparse.q == scara.q_limits[:, 1]))[:, 2][:first // 50 + 2].any()
    for result in (every, sparse):
        np.testing.assert_allclose(result.time_on_end_stop, on.sum(axis=0) * 1e-3, rtol=0, atol=1e-12)
        assert result.metrics()["time_on_end_stop"][2] == pytest.approx(on[:, 2].sum() * 1e-3)
    assert warned_every[0].startswith(f"joint 3 (prismatic) met its end stop at 0 m at t = {every.t[first]:.6g} s")
    assert len(warned_sparse) == 1 and f"at t = {every.t[first]:.6g} s" in warned_sparse[0]
    assert f"on a stop for {on[:, 2].sum() * 1e-3:.6g} s in all" in warned_sparse[0]
    free, _ = _run(scara, hold, **{**zero, "position_limits": "warn"})
    np.testing.assert_array_equal(free.time_on_end_stop, 0.0)   # no stops, no time on them
