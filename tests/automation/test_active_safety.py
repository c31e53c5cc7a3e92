"""Active safety (spec 2.2.4.3): take over only when the held steering leads into a perceived
obstacle, with the faster steering of the mode, and let go once it is passed."""

import numpy as np
import pytest

from sharedsteer.automation.active_safety import ActiveSafetySupervisor
from sharedsteer.automation.closed_loop import run_active_safety
from sharedsteer.automation.faults import AutomationFaults
from sharedsteer.automation.nmpc import NMPCPlanner, circle
from sharedsteer.automation.ocp import NMPCSettings, active_safety_settings
from sharedsteer.automation.torque import table_2_1_gains
from sharedsteer.automation.vehicle_model import hmmwv_ocp_model
from sharedsteer.road.centerline import Centerline, Straight


@pytest.fixture(scope="module")
def straight():
    return Centerline.from_segments([Straight(400.0)])


@pytest.fixture(scope="module")
def model():
    return hmmwv_ocp_model()


@pytest.fixture(scope="module")
def planner(straight, model):
    # generous timeout: behavior is tested here, timing by benchmarks/nmpc.py
    return NMPCPlanner(straight, model, active_safety_settings(NMPCSettings(timeout=2.0)))


@pytest.fixture(scope="module")
def supervisor(straight, model):
    return ActiveSafetySupervisor(straight, model)


def test_mode_uses_table_2_1_gains_and_faster_steering():
    s = active_safety_settings()
    assert s.max_steer_rate == pytest.approx(0.18)
    assert table_2_1_gains("active_safety").proportional_gain > table_2_1_gains("autopilot").proportional_gain


def test_threat_only_when_held_steering_leads_into_obstacle(supervisor):
    obstacle = circle(30.0, 0.0, 1.0)
    straight_on = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert supervisor.threats(straight_on, [obstacle]) == [obstacle]
    # already 3 m to the side and parallel: the held steering passes it
    beside = [0.0, 3.0, 0.0, 0.0, 0.0, 0.0]
    assert supervisor.threats(beside, [obstacle]) == []
    # heading away from it
    turning = [0.0, 0.0, 0.0, 0.0, 0.15, 0.0]
    assert supervisor.threats(turning, [obstacle]) == []
    # an obstacle beyond the check horizon (4 s, 40 m) is not yet a threat
    assert supervisor.threats(straight_on, [circle(60.0, 0.0, 1.0)]) == []


def test_takes_over_avoids_and_releases_without_returning(planner, supervisor):
    obstacles = [circle(80.0, 0.0, 1.0, "A")]
    res = run_active_safety(planner, supervisor, [0, 0, 0, 0, 0, 0], 14.0, obstacles)
    kinds = [e for _, e in res.events]
    assert kinds == ["take_over", "release"]
    t_on, t_off = res.events[0][0], res.events[1][0]
    # not engaged before the obstacle came within reach of the check
    x_on = res.states[int(round(t_on / 0.01)), 0]
    assert 80.0 - 45.0 <= x_on <= 80.0 - 20.0
    # avoided: the CG stays clear of the obstacle by more than the vehicle's half width
    d = np.hypot(res.states[:, 0] - 80.0, res.states[:, 1])
    assert d.min() > 1.0 + 1.1
    # released once passed, and not brought back to the centerline: still offset at release
    i_off = int(round(t_off / 0.01))
    assert res.states[i_off, 0] > 80.0 + 1.0
    assert abs(res.states[i_off, 1]) > 1.0
    assert not res.engaged[-1]
    assert all(r.ok for r in planner.log)


def test_missed_obstacle_never_triggers_and_is_hit(planner, supervisor):
    obstacles = [circle(60.0, 0.0, 1.0)]
    faults = AutomationFaults(missed_obstacles=(0,))
    res = run_active_safety(planner, supervisor, [0, 0, 0, 0, 0, 0], 8.0, obstacles,
                            perceived=faults.perceived)
    assert res.events == []
    assert np.hypot(res.states[:, 0] - 60.0, res.states[:, 1]).min() < 1.0
