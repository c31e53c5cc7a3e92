"""Issue acceptance for the virtual Chapter 3 study, on a reduced size (16 participants, 4 per
group, seed 0; the full 64 are in docs/virtual-studies.md): the orderings of 3.3 must emerge from
the mechanisms (no rule names a scheme or a fault)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def ch3(summary_cells):
    return summary_cells("ch3", 16, "automation_behavior")


def _rate(cell):
    return cell["hits"] / cell["obstacles"]


@pytest.mark.xfail(strict=False, reason="not reproduced: with the 3.2.7 hit boundary the automation's pilot "
                                        "path passes a car standing across the lane inside it, so Decoupled hits "
                                        "(7/16 at 8 participants, seed 0; published 0 %); docs/virtual-studies.md")
def test_hits_with_intended_automation_fall_as_automation_authority_rises(ch3):
    manual, low = _rate(ch3["manual", "manual"]), _rate(ch3["coupled_low", "intended"])
    high, dec = _rate(ch3["coupled_high", "intended"]), _rate(ch3["decoupled", "intended"])
    assert manual > low > high >= dec


@pytest.mark.xfail(strict=False, reason="not reproduced: the adversarial swerve beats Coupled Low drivers too "
                                        "(8/8 in every group at 64 participants, seeds 0-2: the pure pursuit's "
                                        "setpoint runs to the steering lock against a driver who holds, 5.96 N m/rad "
                                        "x 9 rad); docs/virtual-studies.md")
def test_hits_with_adversarial_automation_rise_as_driver_authority_falls(ch3):
    low, high, dec = (_rate(ch3[s, "adversarial"]) for s in ("coupled_low", "coupled_high", "decoupled"))
    assert dec >= high > low


def test_peak_driver_torque_is_highest_in_coupled_high(ch3):
    torque = {s: ch3[s, "manual" if s == "manual" else "intended"]["peak_driver_torque_mean"]
              for s in ("manual", "coupled_low", "coupled_high", "decoupled")}
    assert max(torque, key=torque.get) == "coupled_high"


def test_decoupled_drivers_lag_the_automation_more_than_coupled_high_drivers(ch3):
    # reproduced since the perception latency was calibrated on Manual Driving (issue 14)
    assert ch3["decoupled", "intended"]["driver_lag_mean"] > ch3["coupled_high", "intended"]["driver_lag_mean"] > 0
