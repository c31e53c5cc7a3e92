"""Torque laws: PI reset rule (eq. 2.3), proportional law (eq. 3.1), saturation, conversions."""

import math

import numpy as np
import pytest

from sharedsteer.automation.torque import (
    ENCODER_COUNT_RAD, TORQUE_PER_VOLT, PIGains, PITorqueLaw, ProportionalTorqueLaw,
    pi_law_step, proportional_law, table_2_1_gains, table_3_1_gains)
from sharedsteer.errors import InputError


def test_table_2_1_conversion_to_newton_metres():
    # Table 2.1 acts on the road-wheel angle, in volts of the 0-5 V command that spans the 24 V
    # supply (docs/rig.md): on the wheel angle k [N m/rad] = k [V/rad] x 66 N m / 5 V / N, with
    # the HMMWV's N = 15
    g = table_2_1_gains("active_safety")
    assert g.proportional_gain == pytest.approx(55 * 66 / 5 / 15)
    assert g.integral_gain == pytest.approx(100 * 66 / 5 / 15)
    assert table_2_1_gains("automatic").proportional_gain == pytest.approx(40 * 13.2 / 15)
    # the ratio enters inversely: a vehicle with twice the ratio gets half the wheel stiffness
    assert table_2_1_gains("automatic", steering_ratio=30.0).proportional_gain == pytest.approx(40 * 13.2 / 30)
    with pytest.raises(InputError, match="condition"):
        table_2_1_gains("manual")
    with pytest.raises(InputError, match="steering_ratio"):
        table_2_1_gains("automatic", steering_ratio=0.0)


def test_pi_integral_held_while_the_output_is_at_the_limit():
    # anti-windup by clamping: an error that keeps the output at the motor limit does not grow
    # the integral, so the law leaves the limit as soon as the error falls (no overshoot from
    # stored integral); an error that drives the output back is integrated as usual
    law = PITorqueLaw(PIGains(proportional_gain=10.0, integral_gain=50.0, max_torque=66.0))
    law.step(1.0, 0.0, 0.01)                       # 10 + 50 * 0.01 = 10.5 N m: not saturated
    held = law.state.integral
    assert held == pytest.approx(0.01)
    for _ in range(100):
        assert law.step(10.0, 0.0, 0.01) == 66.0     # 100 N m asked: at the limit
    assert law.state.integral == pytest.approx(held)
    tau = law.step(1.0, 0.0, 0.01)                 # back below the limit: integral resumes
    assert tau == pytest.approx(10.0 + 50.0 * (held + 0.01))


def test_pi_integral_zeroed_exactly_when_five_samples_equal():
    gains = PIGains(proportional_gain=2.0, integral_gain=3.0, max_torque=1e9)
    law = PITorqueLaw(gains)
    dt = 0.01
    tol = gains.equal_tolerance
    # 10 samples of error, then 7 equal samples (inside tolerance), then error again
    errors = [0.05] * 10 + [0.5 * tol] * 7 + [0.02] * 3
    integrals, counts = [], []
    for e in errors:
        law.step(e, 0.0, dt)
        integrals.append(law.state.integral)
        counts.append(law.state.equal_count)
    # before the equal run the integral is the rectangle sum
    assert integrals[9] == pytest.approx(10 * 0.05 * dt)
    # samples 1..4 of the equal run still accumulate (condition not yet met)
    for k in range(10, 14):
        assert integrals[k] > integrals[9]
        assert counts[k] == k - 9
    # the 5th, 6th, 7th equal samples: integral exactly zero
    for k in range(14, 17):
        assert integrals[k] == 0.0
    # error returns: accumulation restarts from zero at t_eq
    assert integrals[17] == pytest.approx(0.02 * dt)
    assert counts[17] == 0


def test_pi_no_reset_when_equal_run_is_interrupted():
    law = PITorqueLaw(PIGains(max_torque=1e9))
    tol = law.gains.equal_tolerance
    errs = [0.1] * 3 + ([0.1 * tol] * 4 + [2 * tol]) * 3
    for e in errs:
        law.step(e, 0.0, 0.001)
        assert law.state.integral != 0.0


def test_pi_torque_value_and_saturation():
    law = PITorqueLaw(PIGains(proportional_gain=100.0, integral_gain=10.0, max_torque=66.0))
    tau = law.step(0.2, 0.1, 0.01)
    assert tau == pytest.approx(100 * 0.1 + 10 * 0.1 * 0.01)
    assert law.step(5.0, 0.0, 0.01) == 66.0
    assert law.step(-5.0, 0.0, 0.01) == -66.0
    law.reset()
    assert law.state.integral == 0.0 and law.state.equal_count == 0


def test_pi_numeric_kernel_agrees_with_python():
    args = (0.3, 0.1, 0.02, 2.0, 0.001, 110.0, 220.0, ENCODER_COUNT_RAD, 5.0, 66.0)
    assert np.allclose(pi_law_step(*args), pi_law_step.numeric(*args))


def test_pi_rejects_bad_dt():
    with pytest.raises(InputError, match="dt"):
        PITorqueLaw().step(0.0, 0.0, 0.0)


@pytest.mark.parametrize("scheme,ka", [("coupled_high", 18.46), ("coupled_low", 5.96),
                                       ("decoupled", 5.96), ("manual", 0.0)])
def test_proportional_law_table_3_1(scheme, ka):
    law = ProportionalTorqueLaw(table_3_1_gains(scheme))
    theta_a, theta_s = 0.4, 0.1
    assert law.step(theta_a, theta_s) == pytest.approx(ka * 0.3 - 1.98 * 0.1)


def test_proportional_law_saturates():
    assert proportional_law(10.0, 0.0, 18.46, 1.98, 66.0) == 66.0
    assert proportional_law(-10.0, 0.0, 18.46, 1.98, 66.0) == -66.0


def test_torque_per_volt():
    assert TORQUE_PER_VOLT == pytest.approx(66.0 / 5.0)   # 66 N m over the 0-5 V command
    assert ENCODER_COUNT_RAD == pytest.approx(math.tau / 1e4)


from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.3, 1.0, 3.0, -2.0]), min_size=1, max_size=60))
def test_pi_integral_is_the_sum_since_the_last_five_equal_samples(multiples):
    # errors as multiples of the tolerance: |m| <= 1 counts as "equal"
    gains = PIGains(proportional_gain=1.0, integral_gain=1.0, max_torque=1e9)
    tol, dt = gains.equal_tolerance, 0.002
    law = PITorqueLaw(gains)
    run, acc = 0, 0.0
    for m in multiples:
        e = m * tol
        tau = law.step(e, 0.0, dt)
        run = run + 1 if abs(m) <= 1.0 else 0
        acc = 0.0 if run >= 5 else acc + e * dt
        assert law.state.equal_count == run
        assert law.state.integral == pytest.approx(acc, abs=1e-15)
        assert tau == pytest.approx(e + acc)


def test_the_integral_starts_at_the_engagement():
    # 10 s of disagreement while the automation is off (k_i = 0) leave nothing behind: the first
    # engaged sample's torque is the proportional term plus one sample of integral
    integral, count = 0.0, 0.0
    for _ in range(10_000):
        _, integral, count = pi_law_step.numeric(0.5, 0.0, integral, count, 0.001, 0.0, 0.0,
                                                 ENCODER_COUNT_RAD, 5.0, 66.0)
    assert integral == 0.0
    tau, integral, _ = pi_law_step.numeric(0.1, 0.0, integral, count, 0.001, 110.0, 220.0,
                                           ENCODER_COUNT_RAD, 5.0, 66.0)
    assert tau == pytest.approx(110.0 * 0.1 + 220.0 * 0.1 * 0.001)
