"""The discrete-time stability check (`rrr_sym.control.stability`) against brute force, and chattering after the run.

The reference for the bounds is a brute-force simulation of the linearised
loop, written here: the double integrator ``x'' = G u`` discretised with the
matrix exponential (SciPy's ``expm`` of the continuous system, not the
closed-form ZOH the module uses), iterated for many steps under the sampled
control; a stable loop decays, an unstable one grows.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.linalg import expm

from rrr_sym.control import Gains
from rrr_sym.simulate import simulate
from rrr_sym.control.stability import (StabilityWarning, characteristic_polynomial, check_gains, closed_loop_matrix,
                                       continuous_matrix, loop_gain,
                                       jury_stable, largest_stable_gains, spectral_radius)
from rrr_sym.trajectory import Quintic

TS = 1e-3
Q0, QF = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])   # the CLI's default move


def brute_force_growth(G, Ts, Kp, Kd, Ki=None, steps=20000):
    """|state| after ``steps`` periods of the ZOH loop from a unit start, the plant stepped by the matrix exponential.

    The period map is built from ``expm`` of the continuous system ``(x, v, u)`` with u held, the sampled control
    ``u = -Kp x - Kd v - Ki z`` and the rectangle rule ``z+ = z + Ts x``; it is applied ``steps`` times (by
    a power of the map per 1000 steps, exact up to rounding).
    """
    G = np.atleast_2d(G)
    n = G.shape[0]
    cont = np.zeros((3 * n, 3 * n))                   # (x, v, u): x' = v, v' = G u, u' = 0
    cont[:n, n:2 * n] = np.eye(n)
    cont[n:2 * n, 2 * n:] = G
    E = expm(cont * Ts)[:2 * n]                       # (x, v) after Ts from (x, v, u)
    Ki = np.zeros(n) if Ki is None else np.asarray(Ki, float)
    K = np.hstack([np.diag(Kp), np.diag(Kd), np.diag(Ki)])   # u = -K (x, v, z)
    step = np.zeros((3 * n, 3 * n))
    step[:2 * n, :2 * n] = E[:, :2 * n]
    step[:2 * n] -= E[:, 2 * n:] @ K
    step[2 * n:, :n] = Ts * np.eye(n)
    step[2 * n:, 2 * n:] = np.eye(n)
    size = 3 * n if np.any(Ki) else 2 * n             # without Ki, z is not part of the loop
    step = step[:size, :size]
    chunk = np.linalg.matrix_power(step, 1000)
    state, log_growth = np.ones(size), 0.0
    for _ in range(steps // 1000):                    # renormalised every 1000 steps: no overflow
        state = chunk @ state
        norm = np.abs(state).max()
        log_growth += np.log10(norm)
        state = state / norm
    return 10.0 ** np.clip(log_growth, -300, 300)


@pytest.mark.parametrize("g", [219.67, 1.0, 0.37])
def test_decoupled_polynomial_is_the_characteristic_polynomial_of_the_zoh_loop(g):
    Kp, Kd, Ki = 300.0, 6.0, 900.0
    A2 = closed_loop_matrix(np.array([[g]]), TS, [Kp], [Kd])
    A3 = closed_loop_matrix(np.array([[g]]), TS, [Kp], [Kd], [Ki])
    a, b, c = Kp * TS**2 * g, Kd * TS * g, Ki * TS**3 * g
    np.testing.assert_allclose(characteristic_polynomial(a, b), np.poly(A2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(characteristic_polynomial(a, b, c), np.poly(A3), rtol=0, atol=1e-12)
    # and the matrix is the exact ZOH of the double integrator (expm)
    cont = np.zeros((3, 3))
    cont[0, 1], cont[1, 2] = 1.0, g
    E = expm(cont * TS)
    np.testing.assert_allclose(A2, E[:2, :2] - np.outer(E[:2, 2], [Kp, Kd]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("g", [219.67, 14.7, 1.0])
@pytest.mark.parametrize("which", ["Kd", "Kp"])
def test_pd_bounds_against_brute_force(g, which):
    Kp, Kd = 100.0, 2.0 / (TS * g) * 0.6
    Kd_max, Kp_max = largest_stable_gains(g, TS, Kp, Kd)
    for factor, stable in ((0.98, True), (1.02, False)):
        kp, kd = (Kp, factor * Kd_max) if which == "Kd" else (factor * Kp_max, Kd)
        assert bool(jury_stable(kp * TS**2 * g, kd * TS * g)) is stable
        growth = brute_force_growth(g, TS, np.array([kp]), np.array([kd]), steps=200000)
        assert (growth < 1e-3) if stable else (growth > 1e3), (factor, growth)


@pytest.mark.parametrize("controller, g", [("pid", 219.67), ("ctc", 1.0), ("ctc", 0.234)])
def test_integral_bound_against_brute_force(controller, g):
    """The largest stable Ki of one joint (found by bisection on the Jury conditions) decays at 0.98x, grows at 1.02x."""
    Kp, Kd = (100.0, 8.0) if controller == "pid" else (400.0, 40.0)
    lo, hi = 1.0, 1e9
    while hi / lo > 1 + 1e-9:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if jury_stable(Kp * TS**2 * g, Kd * TS * g, mid * TS**3 * g) else (lo, mid)
    for factor, stable in ((0.98, True), (1.02, False)):
        growth = brute_force_growth(g, TS, np.array([Kp]), np.array([Kd]), np.array([factor * lo]), steps=400000)
        assert (growth < 1e-2) if stable else (growth > 1e2), (factor, growth)
    rho, _, _ = spectral_radius(np.array([[[g]]]), TS, [Kp], [Kd], [0.98 * lo])
    assert rho[0] < 1


def test_coupled_largest_gain_against_brute_force(rrr):
    """The check's largest stable Kd on the real arm (coupled M^-1 at its worst sample), by brute force."""
    move = Quintic(Q0, QF, 3.0)
    findings = check_gains(rrr, rrr, move, "pdg", Gains.for_joints(3, 100.0, 10.0), 1000.0, duration=4.0)
    assert [f.joint for f in findings] == [2] and findings[0].gain == "Kd"
    largest = findings[0].largest
    t = np.linspace(0, 4, 4001)
    G = np.linalg.inv(rrr.mass_matrix(move.evaluate(t)[0]))
    worst = G[np.argmax(np.linalg.eigvalsh(G)[:, -1])]
    for factor, stable in ((0.98, True), (1.02, False)):
        kd = np.array([10.0, 10.0, factor * largest])
        growth = brute_force_growth(worst, TS, np.full(3, 100.0), kd, steps=100000)
        assert (growth < 1e-2) if stable else (growth > 1e2), (factor, growth)


@pytest.fixture(scope="module")
def default_move():
    return Quintic(Q0, QF, 3.0)


def test_readme_pdg_example_warns_on_joint_3_and_chatters(rrr, default_move):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(rrr, default_move, "pdg", Kp=100.0, Kd=10.0, duration=4.0)
    stability = [w for w in caught if issubclass(w.category, StabilityWarning)]
    assert len(stability) == 1 and str(stability[0].message) == result.stability[0]
    message = result.stability[0]
    assert message.startswith("joint 3: Kd = 10 at 1000 Hz is beyond the discrete-time stability bound from t = ")
    assert "the largest stable Kd of joint 3 along the move is 8.7" in message
    onset = result.chattering_onset
    assert np.isnan(onset[0]) and 1.3 < onset[2] < 1.6, onset
    # the loop turns unstable before the chattering is visible (it grows from rounding errors)
    finding = check_gains(rrr, rrr, default_move, "pdg", Gains.for_joints(3, 100.0, 10.0), 1000.0, duration=4.0)[0]
    assert 0.5 < finding.time < onset[2]
    # the chattering itself: the feedback torque flips sign at every sample, at an amplitude near the limit
    fb = (result.tau_demand - result.tau_feedforward)[:, 2]
    late = slice(int(2.0 / TS), int(2.1 / TS))
    assert np.all(np.sign(fb[late][1:]) != np.sign(fb[late][:-1])) and np.abs(fb[late]).min() > 1.0
    assert result.metrics()["chattering_onset"][0] is None and result.metrics()["chattering_onset"][2] == onset[2]


@pytest.mark.parametrize("controller, Kp, Kd, Ki", [("pdg", 100.0, 8.0, 0.0), ("ctc", 400.0, 40.0, 0.0),
                                                    ("pid", 100.0, 8.0, 50.0)])
def test_stable_choices_give_no_finding_and_no_chattering(rrr, default_move, controller, Kp, Kd, Ki):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = simulate(rrr, default_move, controller, Kp=Kp, Kd=Kd, Ki=Ki, duration=4.0)
    assert result.stability == ()
    assert np.all(np.isnan(result.chattering_onset))


def test_smooth_low_frequency_oscillation_is_not_chattering(rrr, default_move):
    result = simulate(rrr, default_move, "ctc", duration=0.5)
    t = result.t
    n = result.q.shape[1]
    wave = np.sin(2 * np.pi * 40.0 * t)[:, None] * np.ones(n)                # 40 Hz at 1 kHz: 25 samples a period
    fake = type(result)(**{**result.__dict__, "tau_demand": result.tau_feedforward + wave})
    assert np.all(np.isnan(fake.chattering_onset))
    flip = np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)[:, None] * np.ones(n)
    flip[:200] = 0.0                                                           # quiet, then flipping from 0.2 s
    fake = type(result)(**{**result.__dict__, "tau_demand": result.tau_feedforward + flip})
    np.testing.assert_allclose(fake.chattering_onset, 0.2, rtol=0, atol=1e-12)
    tiny = type(result)(**{**result.__dict__, "tau_demand": result.tau_feedforward + 1e-12 * flip})
    assert np.all(np.isnan(tiny.chattering_onset))                            # numerically zero: not chattering


def test_chattering_needs_every_sample(rrr, default_move):
    result = simulate(rrr, default_move, "ctc", duration=0.5, record_every=5)
    with pytest.raises(ValueError, match=r"^record_every = 5: chattering_onset needs every controller sample"):
        result.chattering_onset
    metrics = result.metrics()
    assert metrics["chattering_checked"] is False and metrics["chattering_onset"] == [None] * 3


def test_ctc_integral_too_high_for_the_payload_is_found(rrr, default_move):
    """With 0.5 kg unknown to the model, (M^-1 M^)_33 = 0.23: Ki = 4000 is beyond Kp Kd g (the Routh bound)."""
    plant = rrr.with_params(payload=0.5)
    findings = check_gains(plant, rrr, default_move, "ctc", Gains.for_joints(3, 400.0, 40.0, 4000.0), 1000.0,
                           duration=5.0)
    assert [(f.joint, f.gain) for f in findings] == [(2, "Ki")]
    assert 3000 < findings[0].largest < 4000
    assert check_gains(plant, rrr, default_move, "ctc", Gains.for_joints(3, 400.0, 40.0, 1000.0), 1000.0,
                       duration=5.0) == ()


@pytest.mark.parametrize("kwargs, message", [
    (dict(controller="lqr"), r"^controller: "),
    (dict(gains=(1, 2)), r"^gains: expected a rrr_sym.control.Gains"),
    (dict(control_rate=0.0), r"^control_rate: expected a value > 0 Hz"),
    (dict(times=[0.0, np.nan]), r"^times: expected finite times"),
])
def test_check_gains_argument_errors(rrr, default_move, kwargs, message):
    args = dict(controller="pdg", gains=Gains.for_joints(3, 100.0, 8.0), control_rate=1000.0) | kwargs
    with pytest.raises(ValueError, match=message):
        check_gains(rrr, rrr, default_move, **args)


def _growths(G_batch, Ts, gains, steps=20000):
    """brute_force_growth at each matrix of a batch."""
    Ki = gains["Ki"] if np.any(gains["Ki"]) else None
    return np.array([brute_force_growth(G, Ts, gains["Kp"], gains["Kd"], Ki, steps=steps) for G in G_batch])


def test_continuous_time_instability_is_said_and_a_higher_rate_is_not_offered(rrr, default_move):
    """CTC + I with 3 kg unknown to the model: Ki / (Kp Kd) = 0.125 is above the smallest eigenvalue of M^-1 M^
    (0.048), so the continuous loop is unstable (Routh-Hurwitz) and 10x the rate is unstable too (brute force)."""
    plant = rrr.with_params(payload=3.0)
    gains = Gains.for_joints(3, 400.0, 40.0, 2000.0)
    findings = check_gains(plant, rrr, default_move, "ctc", gains, 1000.0, duration=4.0)
    assert findings and all(f.gain == "Ki" and f.continuous for f in findings), findings
    for f in findings:
        assert "in continuous time too" in f.message and "a higher control rate does not help" in f.message
        assert "raise the control rate" not in f.message and np.isnan(f.stable_rate)
    t = np.linspace(0, 4, 41)
    G = loop_gain(plant, rrr, "ctc", default_move.evaluate(t)[0])
    # independent: the continuous loop per eigen-direction of G is s^3 + Kd l s^2 + Kp l s + Ki l (gains equal)
    lam = np.linalg.eigvals(G).real
    roots = [np.roots([1, 40 * l, 400 * l, 2000 * l]).real.max() for l in lam.ravel()]
    assert max(roots) > 0.5
    np.testing.assert_allclose(max(roots), np.linalg.eigvals(continuous_matrix(G, gains.Kp, gains.Kd, gains.Ki))
                               .real.max(), rtol=1e-6)
    worst = G[np.argmin(lam.min(axis=1))]
    assert brute_force_growth(worst, TS / 10, gains.Kp, gains.Kd, gains.Ki, steps=200000) > 1e2
    # the suggested values together are stable by brute force; Ki lowered to 500 on all joints too
    values = {k: np.array(getattr(gains, k)) for k in ("Kp", "Kd", "Ki")}
    for f in findings:
        values[f.gain][f.joint] = 0.98 * f.largest
    # slowly damped (spectral radius about 1 - 2e-5): a long run to see it decay
    assert np.all(_growths(G, TS, values, steps=1000000) < 1e-2)
    assert check_gains(plant, rrr, default_move, "ctc", Gains.for_joints(3, 400.0, 40.0, 500.0), 1000.0,
                       duration=4.0) == ()


@pytest.mark.slow
def test_pid_huge_ki_and_kd_blames_each_and_never_the_rate(rrr, default_move):
    findings = check_gains(rrr, rrr, default_move, "pid", Gains.for_joints(3, 100.0, 10.0, 1e6), 1000.0, duration=4.0)
    assert {(f.gain, f.joint) for f in findings} >= {("Ki", 0), ("Ki", 1), ("Ki", 2), ("Kd", 2)}
    kd = next(f for f in findings if f.gain == "Kd")
    assert "a higher control rate alone does not help" in kd.message and "raise the control rate" not in kd.message
    t = np.linspace(0, 4, 41)
    G = np.linalg.inv(rrr.mass_matrix(default_move.evaluate(t)[0]))
    values = {k: np.array(getattr(Gains.for_joints(3, 100.0, 10.0, 1e6), k)) for k in ("Kp", "Kd", "Ki")}
    for f in findings:
        assert np.isfinite(f.largest)
        values[f.gain][f.joint] = 0.98 * f.largest
    assert np.all(_growths(G, TS, values, steps=1000000) < 1e-2)          # slowly damped: a long run


@pytest.mark.slow
def test_each_joint_gets_its_own_largest_gain(rrr, default_move):
    """pdg at 200 Hz: Kd of joint 1 may stay near 20 (--kd 20 1.7 1.7 is stable), not the 1.751 of one
    factor for all; the named values together decay by brute force, and each raised 3 % makes the loop grow."""
    Ts = 1 / 200
    findings = check_gains(rrr, rrr, default_move, "pdg", Gains.for_joints(3, 400.0, 40.0), 200.0, duration=4.0)
    assert [(f.gain, f.joint) for f in findings] == [("Kd", 0), ("Kd", 1), ("Kd", 2)]
    largest = np.array([f.largest for f in findings])
    assert largest[0] > 15 and largest[2] < 2
    assert "with Kd of joint 2 at" in findings[0].message
    t = np.linspace(0, 4, 801)
    G = np.linalg.inv(rrr.mass_matrix(default_move.evaluate(t)[0]))[::8]
    base = {"Kp": np.full(3, 400.0), "Kd": 0.995 * largest, "Ki": np.zeros(3)}
    assert np.all(_growths(G, Ts, base, steps=4000) < 1e-2)
    for j in range(3):
        up = dict(base, Kd=largest * np.where(np.arange(3) == j, 1.03, 1.0))
        assert _growths(G, Ts, up, steps=4000).max() > 1e2, j
    assert check_gains(rrr, rrr, default_move, "pdg", Gains([400.0] * 3, [20.0, 1.7, 1.7]), 200.0, duration=4.0) == ()


def test_the_stable_rate_is_named_only_when_checked(rrr, default_move):
    """The README's unstable example: the named rate is stable by brute force, 3 % below it is not."""
    f, = check_gains(rrr, rrr, default_move, "pdg", Gains.for_joints(3, 100.0, 10.0), 1000.0, duration=4.0)
    assert np.isfinite(f.stable_rate) and f"a control rate of {f.stable_rate:.6g} Hz or more is stable" in f.message
    t = np.linspace(0, 4, 4001)
    G = np.linalg.inv(rrr.mass_matrix(default_move.evaluate(t)[0]))
    worst = G[np.argmax(np.linalg.eigvalsh(G)[:, -1])]
    gains = (np.full(3, 100.0), np.full(3, 10.0))
    assert brute_force_growth(worst, 1 / f.stable_rate, *gains, steps=100000) < 1e-2
    assert brute_force_growth(worst, 1 / (0.97 * f.stable_rate), *gains, steps=100000) > 1e2


def test_discrete_ki_finding_gives_its_jury_condition(rrr, default_move):
    """Exact CTC at 100 Hz (G = I): Ki = 15000 is inside the continuous bound Kp Kd = 16000 but beyond Jury's."""
    f, *rest = check_gains(rrr, rrr, default_move, "ctc", Gains.for_joints(3, 400.0, 40.0, 15000.0), 100.0,
                           duration=4.0)
    assert f.gain == "Ki" and not f.continuous and "Jury: Ki Ts^3 (M^-1 M^)_11 = " in f.message
    assert f.decoupled > 1
    for factor, stable in ((0.98, True), (1.02, False)):
        ki = np.full(3, 15000.0)
        ki[f.joint] = factor * f.largest
        ki[[g.joint for g in rest]] = [0.98 * g.largest for g in rest]
        growth = brute_force_growth(np.eye(3), 0.01, np.full(3, 400.0), np.full(3, 40.0), ki, steps=100000)
        assert (growth < 1e-2) if stable else (growth > 1e2), (factor, growth)


def test_wrong_joint_count_and_huge_gains(rrr, default_move):
    with pytest.raises(ValueError, match=r"^gains: expected gains for the plant's 3 joints, got gains for 2"):
        check_gains(rrr, rrr, default_move, "pdg", Gains.for_joints(2, 100.0, 8.0), 1000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        findings = check_gains(rrr, rrr, default_move, "pdg", Gains.for_joints(3, 1e308, 1e308), 1000.0,
                               duration=1.0)
    assert findings and all(len(f.message) < 600 for f in findings)
    assert "spectral radius of the sampled loop inf > 1" in findings[0].message or \
        "e+" in findings[0].message.split("spectral radius of the sampled loop ")[1][:12]


def test_chattering_found_far_beyond_the_bound(rrr, default_move):
    """pdg at 50 Hz (spectral radius 200): the signs alternate with an occasional "++", so 20 consecutive
    changes never happen on joints 2 and 3; the window rule finds all three."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        result = simulate(rrr, default_move, "pdg", Kp=400.0, Kd=40.0, control_rate=50.0, dt=1e-3, duration=4.0)
    f = result.tau_demand - result.tau_feedforward
    flips = np.sign(f[1:]) * np.sign(f[:-1]) < 0
    counts = np.cumsum(np.vstack([np.zeros((1, 3)), flips]), axis=0)
    assert not (counts[20:] - counts[:-20] == 20).any(axis=0)[1:].any()   # the old rule misses joints 2 and 3
    assert flips.mean(axis=0).min() > 0.75                                   # mostly alternating, all run long
    assert np.all(np.isfinite(result.chattering_onset)) and np.all(result.chattering_onset < 0.5)


def test_the_old_module_path_still_works_and_says_where_the_check_is_now():
    import rrr_sym.control
    import rrr_sym.stability

    with pytest.warns(DeprecationWarning, match=r"^rrr_sym.stability is deprecated: use rrr_sym.control.check_gains$"):
        assert rrr_sym.stability.check_gains is rrr_sym.control.check_gains is check_gains
    with pytest.warns(DeprecationWarning, match=r"use rrr_sym.control.StabilityWarning$"):
        from rrr_sym.stability import StabilityWarning as old
    assert old is StabilityWarning
    with pytest.raises(AttributeError, match=r"^module 'rrr_sym.stability' has no attribute 'nothing'$"):
        rrr_sym.stability.nothing
