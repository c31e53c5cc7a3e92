"""Schemes: strict state machines, Table 2.1 / 3.1 couplings, dashboard timing of 3.2.6."""

import pytest

from sharedsteer.automation.torque import table_2_1_gains, table_3_1_gains
from sharedsteer.scenarios.components import SchemeComponent
import sharedsteer.schemes as schemes
from sharedsteer.schemes import SCHEME_IDS, SchemeEvent, TransitionError, make_scheme
from sharedsteer.schemes import ids, registry

B, REQ, DONE = SchemeEvent.BUTTON, SchemeEvent.AUTOMATION_REQUEST, SchemeEvent.AUTOMATION_DONE


def test_every_scheme_builds_and_manual_has_no_automation_torque():
    for name in SCHEME_IDS:
        s = make_scheme(name)
        assert s.state == s.initial
    c = make_scheme("manual").coupling
    assert (c.automation_stiffness, c.automation_integral_gain, c.decoupled, c.automation_engaged) == (0.0, 0.0, False, False)


def test_chapter2_gains_come_from_table_2_1():
    hsc = make_scheme("hsc").coupling
    g = table_2_1_gains("haptic_shared_control")
    assert (hsc.automation_stiffness, hsc.automation_integral_gain) == (g.proportional_gain, g.integral_gain)
    a = make_scheme("active_safety")
    a.handle(REQ)
    g = table_2_1_gains("active_safety")
    assert (a.coupling.automation_stiffness, a.coupling.automation_integral_gain) == (g.proportional_gain, g.integral_gain)
    assert a.coupling.automation_stiffness > hsc.automation_stiffness  # higher impedance to wrest control (2.2.4.3)


def test_a_swept_automation_stiffness_is_built_into_every_state_where_the_automation_acts():
    from sharedsteer.errors import InputError

    for name in SCHEME_IDS:
        published, swept = make_scheme(name), make_scheme(name, automation_stiffness=12.0)
        assert swept.couplings.keys() == published.couplings.keys()
        for state, c in published.couplings.items():
            w = swept.couplings[state]
            # K_A replaced where the automation acts; the integral gain, coupling and HMI kept
            assert w.automation_stiffness == (12.0 if c.automation_engaged else c.automation_stiffness)
            assert (w.automation_integral_gain, w.decoupled, w.automation_engaged, w.message) == (c.automation_integral_gain, c.decoupled,
                                                                                                        c.automation_engaged, c.message)
    assert make_scheme("coupled_low", automation_stiffness=0).couplings["evasion"].automation_stiffness == 0.0
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="automation_stiffness must be >= 0 N m/rad"):
            make_scheme("hsc", automation_stiffness=bad)


def test_autopilot_button_toggles_and_other_events_are_refused():
    s = make_scheme("autopilot")
    assert s.coupling.automation_engaged and s.coupling.message
    s.handle(B)
    assert s.state == "disengaged" and s.coupling.automation_stiffness == 0.0 and not s.coupling.message
    s.handle(B)
    assert s.state == "engaged"
    with pytest.raises(TransitionError, match="not allowed in state 'engaged'"):
        s.handle(DONE)
    assert not s.offer(REQ) and s.state == "engaged"


def test_chapter3_cycle_and_couplings():
    for name, decoupled in (("coupled_low", False), ("coupled_high", False), ("decoupled", True)):
        s = make_scheme(name)
        k_a = table_3_1_gains(name).automation_stiffness
        assert s.coupling.automation_stiffness == 0.0 and not s.coupling.decoupled  # the driver drives until an evasion
        s.handle(REQ)
        assert (s.coupling.automation_stiffness, s.coupling.automation_integral_gain, s.coupling.decoupled) == (k_a, 0.0, decoupled)
        assert s.coupling.message == "AUTOMATION IS ON" and not s.take_over_request
        assert not s.offer(B)  # the button answers the take-over request only
        s.handle(DONE)
        assert s.take_over_request and s.coupling.message == "TAKE OVER CONTROL"
        s.handle(B)
        assert s.state == "driver" and s.coupling.automation_stiffness == 0.0
    assert table_3_1_gains("coupled_high").automation_stiffness == pytest.approx(18.46)


def test_dashboard_beeps_four_seconds_after_the_request_then_every_two_until_the_button():
    comp = SchemeComponent(make_scheme("coupled_low"), lane_offset=-2.0, lane_departure_threshold=0.6)
    comp.reset(None)
    u = {"button": 0, "automation_request": 0, "automation_done": 0, "lateral_offset": -2.0, "gain_scale": 1.0}
    beeps, msgs = [], []
    for k in range(1500):  # 15 s at 10 ms
        t = k * 0.01
        step = dict(u, automation_request=int(k == 100), automation_done=int(k == 300),
                    button=int(k == 1300), lateral_offset=-2.0 + (0.7 if k == 50 else 0.0))
        out = comp.update(t, step)
        msgs.append(out["hmi_message"])
        if out["beep"]:
            beeps.append(round(t, 2))
    assert msgs[50] == "LANE DEPARTURE" and msgs[49] == ""
    assert msgs[150] == "AUTOMATION IS ON" and msgs[400] == "TAKE OVER CONTROL" and msgs[1400] == ""
    assert beeps == [7.0, 9.0, 11.0]  # request at 3.0 s: 4 s, then every 2 s; button at 13.0 s


def test_the_button_cancels_the_standing_request_until_a_new_one():
    # the automation learns of the hand-back one sample late and still requests: that old
    # request must not re-engage it; a new request (low, then high) does
    comp = SchemeComponent(make_scheme("coupled_high"), lane_offset=-2.0, lane_departure_threshold=0.6)
    comp.reset(None)
    u = {"button": 0, "automation_request": 1, "automation_done": 0, "lateral_offset": -2.0, "gain_scale": 1.0}
    assert comp.update(0.0, u)["scheme_state"] == "evasion"
    assert comp.update(0.01, dict(u, automation_done=1))["scheme_state"] == "take_over_request"
    out = comp.update(0.02, dict(u, automation_done=1, button=1))
    assert out["scheme_state"] == "driver" and out["automation_engaged"] == 0
    assert comp.update(0.03, dict(u, automation_done=1))["scheme_state"] == "driver"
    assert comp.update(0.04, dict(u, automation_request=0))["scheme_state"] == "driver"
    assert comp.update(0.05, u)["scheme_state"] == "evasion"


def test_a_new_evasion_may_start_from_the_take_over_request():
    s = make_scheme("decoupled")
    s.handle(REQ)
    s.handle(DONE)
    assert s.take_over_request
    s.handle(REQ)
    assert s.state == "evasion" and s.coupling.decoupled and not s.take_over_request


def test_the_package_gives_the_registry_s_make_scheme_and_one_list_of_ids():
    # make_scheme is loaded on first use (schemes/__init__.py, PEP 562); the ids are defined once
    assert schemes.make_scheme is registry.make_scheme
    assert registry.SCHEME_IDS is ids.SCHEME_IDS is schemes.SCHEME_IDS
    assert set(ids.LABELS) == set(SCHEME_IDS) and ids.CHAPTER2 + ids.CHAPTER3 == SCHEME_IDS
    with pytest.raises(AttributeError, match="no attribute 'make_schemes'"):
        schemes.make_schemes
