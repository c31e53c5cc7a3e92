"""Mechanisms of the synthetic driver, each in isolation, and its perception contract."""

import dataclasses
import math

import numpy as np
import pytest

from sharedsteer.driver.synthetic import (DriverObservation, DriverParams, DriverState, SeenObstacle,
                                          SyntheticDriver, draw_participant)
from sharedsteer.road.centerline import Centerline, Straight

LINE = Centerline.from_segments([Straight(2000.0)])


def _driver(params=DriverParams(), seed=0, state=None):
    return SyntheticDriver(params, lane_offset=0.0, centerline=LINE, vehicle_half_width=1.0, road_half_width=4.0,
                           rng=np.random.default_rng(seed), state=state)


def _obs(t, station, **kw):
    base = dict(time=t, x=station, y=0.0, heading=0.0, speed=10.0, station=station, lateral_offset=0.0,
                steering_angle=0.0, steering_rate=0.0, felt_torque=0.0)
    base.update(kw)
    if "lateral_offset" in kw:
        base["y"] = kw["lateral_offset"]
    return DriverObservation(**base)


def test_the_driver_perceives_no_scheme_no_fault_label_and_no_automation_internals():
    names = {f.name for f in dataclasses.fields(DriverObservation)}
    assert not any(w in n for n in names for w in ("scheme", "fault", "hidden", "automation_setpoint", "plan"))


def test_reaction_delays_respect_the_floor_and_scale_with_expectancy():
    p = DriverParams(reaction_sigma=0.25)
    d = _driver(p)
    d.state.expectancy, d.state.trust, d.state.vigilance = 0.0, 0.0, 1.0
    surprise = np.array([d._onset_delay() for _ in range(4000)])
    d.state.expectancy = 1.0
    expected = np.array([d._onset_delay() for _ in range(4000)])
    assert surprise.min() >= p.reaction_floor and expected.min() >= p.reaction_floor
    assert np.median(surprise) == pytest.approx(p.reaction_surprise, rel=0.05)
    assert np.median(expected) == pytest.approx(p.reaction_expected, rel=0.05)


def test_an_obstacle_ahead_is_avoided_on_the_free_side_after_the_reaction_delay():
    # no prior expectancy, no trust: seeing the obstacle raises expectancy to one half, so the
    # onset lies halfway between the expected and the surprise reaction time
    p = DriverParams(reaction_sigma=1e-6, instructed_expectancy=0.0, trust_initial=0.0)
    d = _driver(p)
    o = SeenObstacle(key=0, station=140.0, lateral_offset=-1.5, half_width=1.0)  # leaves room on the left
    t, s = 0.0, 100.0
    first_bend = None
    while t < 2.0:
        d.act(_obs(t, s, obstacles=(o,)))
        if first_bend is None and d.state.avoiding:
            first_bend = t
        t, s = t + 0.01, s + 0.1
    side, target = d.state.avoiding[0][:2]
    assert side == 1.0 and target > o.lateral_offset + o.half_width + 1.0
    assert first_bend == pytest.approx(0.5 * (p.reaction_expected + p.reaction_surprise), abs=0.02)


def test_a_trusting_driver_yields_to_a_push_but_a_convinced_one_resists():
    # the automation pushes the wheel to the left; the driver sees no reason to go there
    trusting = _driver(state=DriverState(trust=1.0))
    sceptic = _driver(state=DriverState(trust=0.0))
    for d in (trusting, sceptic):
        for k in range(100):
            a = d.act(_obs(k * 0.01, 100.0 + k * 0.1, steering_angle=0.3, felt_torque=5.0))
        d.last = a
    # the trusting driver's setpoint follows the wheel; the sceptic keeps its lane and stiffens
    assert trusting.last.driver_setpoint > 0.2
    assert abs(sceptic.last.driver_setpoint) < 0.1
    assert sceptic.last.arm_stiffness > 1.25 * trusting.last.arm_stiffness


def test_take_over_request_is_answered_by_a_button_press_after_a_delay():
    p = DriverParams(takeover_median=1.0)
    d = _driver(p, seed=3)
    pressed = None
    for k in range(600):
        a = d.act(_obs(k * 0.01, 100.0 + k * 0.1, take_over_request=True, engaged_symbol=True))
        if a.button:
            pressed = k * 0.01
            break
    assert pressed is not None and pressed >= p.reaction_floor


def test_participants_differ_but_are_reproducible():
    a = draw_participant(np.random.default_rng(1))
    b = draw_participant(np.random.default_rng(1))
    c = draw_participant(np.random.default_rng(2))
    assert a == b and a != c
    assert a.reaction_surprise / a.reaction_expected == pytest.approx(
        DriverParams().reaction_surprise / DriverParams().reaction_expected)


def test_the_monitored_course_is_an_arc_from_heading_and_yaw_rate():
    d = _driver()
    obs = _obs(0.0, 100.0, yaw_rate=0.2)  # straight road, heading along it, turning left
    # kappa = r / u = 0.02 1/m: 0.5 kappa d^2 = 1.0 m at 10 m ahead
    assert d._predicted_offset_at(obs, 110.0) == pytest.approx(1.0, rel=1e-9)


def test_monitoring_driver_intervenes_only_when_the_automation_does_not_respond():
    p = DriverParams(reaction_sigma=1e-6, decision_ttc=2.2)
    o = SeenObstacle(key=0, station=140.0, lateral_offset=0.0, half_width=1.0)

    def pressed(yaw_rate):
        # the vehicle turns at a constant yaw rate from t = 0 (kinematics integrated here)
        d = _driver(p, state=DriverState(trust=0.9))
        x, y, heading = 100.0, 0.0, 0.0
        for k in range(300):  # 3 s at 10 m/s, obstacle 40 m ahead at the start
            a = d.act(_obs(k * 0.01, x, lateral_offset=y, heading=heading, obstacles=(o,),
                           engaged_symbol=True, yaw_rate=yaw_rate))
            if a.button:
                return True
            heading += yaw_rate * 0.01
            x, y = x + 0.1 * math.cos(heading), y + 0.1 * math.sin(heading)
        return False

    assert pressed(0.0)        # the vehicle keeps heading at the obstacle: the driver takes over
    assert not pressed(0.05)   # turning clear: about 3 m aside at the obstacle by the decision point


def _push_episode(driver, torque=8.0, seconds=1.0, wheel_rate=1.0):
    """The automation turns the wheel to the left at ``wheel_rate`` rad/s with ``torque`` N m."""
    out = []
    for k in range(int(seconds / 0.01)):
        t = k * 0.01
        a = driver.act(_obs(t, 100.0 + k * 0.1, steering_angle=wheel_rate * t, steering_rate=wheel_rate,
                            felt_torque=torque))
        out.append((t, a, driver.state.following))
    return out


def test_a_felt_torque_is_answered_after_the_haptic_reaction_time_by_following_or_holding():
    p = DriverParams(reaction_sigma=1e-6)
    follower = _driver(p, state=DriverState(trust=1.0))    # draws below 1: always goes along
    holder = _driver(p, state=DriverState(trust=0.0))      # draws never below 0: always holds
    f, h = _push_episode(follower), _push_episode(holder)
    # the decision falls at the haptic reaction time, far sooner than a visual reaction
    start = next(t for t, a, following in f if following)
    assert start == pytest.approx(p.haptic_reaction, abs=0.015) and start < 0.5 * p.reaction_expected
    assert not any(following for _, _, following in h)
    # the follower relaxes below the unloaded grip and lets its setpoint go with the wheel; the
    # holder stiffens and keeps its lane
    a_f, a_h = f[-1][1], h[-1][1]
    assert a_f.arm_stiffness == pytest.approx(3.8 * p.relaxed_grip, rel=0.05)  # residual startle decays
    assert a_f.driver_setpoint > 0.6 and abs(a_h.driver_setpoint) < 0.2
    assert a_h.arm_stiffness > 3.0 * a_f.arm_stiffness


def test_a_torque_episode_ends_only_after_the_wheel_was_quiet():
    p = DriverParams(reaction_sigma=1e-6)
    d = _driver(p, state=DriverState(trust=1.0))
    _push_episode(d, seconds=0.5)
    assert d.state.following
    t0 = 0.5
    for k in range(int(0.5 * p.haptic_quiet_time / 0.01)):  # a short lull: still the same episode
        d.act(_obs(t0 + k * 0.01, 150.0 + k * 0.1, felt_torque=0.1))
    assert d.state.following
    for k in range(int(1.2 * p.haptic_quiet_time / 0.01)):
        d.act(_obs(t0 + 0.5 + k * 0.01, 160.0 + k * 0.1, felt_torque=0.1))
    assert not d.state.following and not d.state.torque_noticed


def test_complacency_needs_an_automation_the_driver_has_experienced():
    p = DriverParams(reaction_sigma=1e-6)
    d = _driver(p, state=DriverState(trust=1.0, expectancy=1.0))
    manual = d._onset_delay()
    assert manual == pytest.approx(p.reaction_expected)  # Manual Driving: nothing to rely on
    d.act(_obs(0.0, 100.0, felt_torque=2.0))
    assert d._onset_delay() == pytest.approx(p.reaction_expected * (1.0 + p.complacency_effect), rel=1e-3)


def test_an_obstacle_beside_the_lane_does_not_draw_the_driver_towards_it():
    p = DriverParams(reaction_sigma=1e-6)
    d = _driver(p)
    o = SeenObstacle(key=0, station=140.0, lateral_offset=3.0, half_width=1.0)  # in the next lane
    for k in range(200):
        d.act(_obs(k * 0.01, 100.0 + k * 0.1, obstacles=(o,)))
    assert 0 in d.state.avoiding
    assert d._intended_offset(140.0) == pytest.approx(0.0)


def test_a_sudden_large_correction_is_carried_out_at_the_hand_speed_limit():
    # the near point jumps 2 m to the side: the steering law's demand exceeds what the hands can
    # do in one step, and the setpoint keeps moving at max_setpoint_rate until it is met
    p = DriverParams(reaction_sigma=1e-6)
    d = _driver(p)
    for k in range(5):  # lane keeping on a straight: nothing to correct
        d.act(_obs(k * 0.01, 100.0 + k * 0.1))
    d.state.avoiding[0] = (1.0, 2.0, 100.5, 110.0, 100.6, 115.0)  # a bend that starts right here
    sps = [d.act(_obs(k * 0.01, 100.0 + k * 0.1)).driver_setpoint for k in range(5, 25)]
    rates = np.diff(sps) / 0.01
    assert np.max(rates) == pytest.approx(p.max_setpoint_rate, rel=1e-6)
    assert np.sum(rates > 0.95 * p.max_setpoint_rate) >= 5


def test_no_fight_while_the_course_already_clears_the_obstacle():
    # the driver avoids an obstacle 20 m ahead at its lane centre; the wheel is pushed. Already
    # 2.5 m to the left it lets the push be (its course clears); still centred it holds firm
    p = DriverParams(reaction_sigma=1e-6)
    o = SeenObstacle(key=0, station=120.0, lateral_offset=0.0, half_width=0.5)
    out = {}
    for name, offset in (("clear", 2.5), ("in_line", 0.0)):
        d = _driver(p, state=DriverState(trust=1.0))
        d.state.seen[0] = 0.0
        d.state.avoiding[0] = (1.0, 2.3, 90.0, 120.0, 116.0, 123.0)
        for k in range(30):
            a = d.act(_obs(k * 0.01, 100.0, lateral_offset=offset, obstacles=(o,), steering_angle=0.2,
                           felt_torque=-4.0))
        out[name] = (a, d.state.co_contraction)
    assert out["in_line"][1] > 0.3 and out["clear"][1] < 0.1  # co-contraction against the push
    assert out["in_line"][0].arm_stiffness > out["clear"][0].arm_stiffness


def test_with_the_automation_indicator_lit_the_driver_watches_before_it_steers_round():
    # an obstacle 40 m ahead on the lane centre, the vehicle held straight: without an indicator
    # the driver bends its path as soon as it has reacted; with "automation engaged" lit it leaves
    # the obstacle to the automation, and only steers round (after pressing the button) once the
    # vehicle has not moved clear by its decision time to collision
    p = DriverParams(reaction_sigma=1e-6, decision_ttc=2.2)
    o = SeenObstacle(key=0, station=140.0, lateral_offset=0.0, half_width=1.0)

    def first_steer_and_press(symbol):
        d = _driver(p, state=DriverState(trust=0.9))
        steer = press = None
        for k in range(300):
            t = k * 0.01
            a = d.act(_obs(t, 100.0 + k * 0.1, obstacles=(o,), engaged_symbol=symbol and press is None))
            if a.button and press is None:
                press = t
            if steer is None and abs(a.driver_setpoint) > math.radians(5.0):
                steer = t
        return steer, press

    steer_free, press_free = first_steer_and_press(False)
    steer_watch, press_watch = first_steer_and_press(True)
    assert press_free is None and steer_free < 1.5
    ttc_at_press = (140.0 - (100.0 + press_watch * 10.0)) / 10.0
    assert ttc_at_press < p.decision_ttc          # pressed only after the decision point
    assert steer_watch >= press_watch - 0.011     # and no steering round before the press
    assert steer_watch > steer_free + 0.5


def test_the_steering_law_keeps_its_target_while_the_arm_is_held_back():
    # the driver bends round an obstacle while a strong torque holds the wheel at 0 and its arm
    # torque bound (tightening as the held load stiffens the arm) keeps its hands back; when the
    # wheel is released it steers on towards the law's target instead of from the clipped value
    p = DriverParams(reaction_sigma=1e-6, max_arm_torque=1.0)
    o = SeenObstacle(key=0, station=130.0, lateral_offset=0.0, half_width=1.0)

    def run(held):
        d = _driver(p, state=DriverState(trust=0.0))
        d.state.seen[0] = 0.0
        d.state.avoiding[0] = (1.0, 2.9, 90.0, 130.0, 110.0, 133.0)
        sps = []
        for k in range(60):
            wheel = 0.0 if held else d.state.setpoint
            a = d.act(_obs(k * 0.01, 100.0, obstacles=(o,), steering_angle=wheel,
                           felt_torque=-20.0 if held else 0.0))
            sps.append(a.driver_setpoint)
        return d, sps

    free, sps_free = run(False)
    held, sps_held = run(True)
    assert sps_held[-1] < 0.5 * sps_free[-1]                              # held back by the bound
    # the law kept its target: not re-based on the clipped setpoint as the bound tightened with
    # the load, and not wound up either (nothing moved, so only the integral term would grow)
    assert held.state.two_point.setpoint > sps_held[-1] + 0.03
    assert held.state.two_point.setpoint < 0.5 * sps_free[-1]
    # released: the wheel follows the hands; the setpoint keeps rising toward the law's target
    nxt = held.act(_obs(0.6, 100.0, obstacles=(o,), steering_angle=held.state.setpoint))
    assert nxt.driver_setpoint > sps_held[-1]


def test_a_driver_that_switched_the_automation_on_itself_goes_along_with_its_torque():
    # trust 0: a push is normally held against; after the driver's own button press that hands
    # the wheel back to the automation it is followed
    p = DriverParams(reaction_sigma=1e-6)

    def following_after_push(reengaged):
        d = _driver(p, state=DriverState(trust=0.0))
        if reengaged:
            d.state.reengage_key = 7  # an obstacle it took over for, now passed and out of sight
            assert d.act(_obs(0.0, 100.0)).button
        for k in range(1, 60):
            d.act(_obs(k * 0.01, 100.0 + k * 0.1, engaged_symbol=True, felt_torque=8.0,
                       steering_angle=0.01 * k, steering_rate=1.0))
        return d.state.following

    assert following_after_push(True) and not following_after_push(False)


def test_an_obstacle_already_inside_the_decision_time_is_steered_round_at_once():
    # 1.5 s away when it appears (Chapter 3's appear at 1 s): no time to watch the automation respond
    p = DriverParams(reaction_sigma=1e-6, decision_ttc=2.2)
    o = SeenObstacle(key=0, station=115.0, lateral_offset=0.0, half_width=0.5)
    d = _driver(p, state=DriverState(trust=0.0))
    for k in range(100):
        d.act(_obs(k * 0.01, 100.0 + k * 0.1, obstacles=(o,), engaged_symbol=True))
    assert 0 in d.state.avoiding and 0 not in d.state.monitored
