"""NMPC planner (spec 2.2.3) in closed loop on the first 260 m of the Chapter 2 track."""

import math

import numpy as np
import pytest

from sharedsteer.automation.closed_loop import run_nmpc
from sharedsteer.automation.faults import AutomationFaults
from sharedsteer.automation.nmpc import NMPCPlanner, circle
from sharedsteer.automation.ocp import NMPCSettings, centerline_distance
from sharedsteer.automation.vehicle_model import hmmwv_ocp_model
from sharedsteer.models.vehicle_dynamics import rear_wheel_vertical_loads
from sharedsteer.models.vehicle_catalog import get_vehicle
from sharedsteer.params import as_kernel
from sharedsteer.road.obstacles import clearance, place_circle
from sharedsteer.road.tracks import chapter2_track

DURATION = 32.0  # s: 320 m at 10 m/s, four obstacles, then a 100 m run-out with two turns
STATIONS = (80.0, 125.0, 172.0, 215.0)  # m, gaps 40-50 m as in 2.2.2
# behavior, not timing, is tested here: a generous timeout keeps a loaded machine from turning
# slow converged solves into fallbacks (timing is measured by benchmarks/nmpc.py)
SETTINGS = NMPCSettings(timeout=2.0)


@pytest.fixture(scope="module")
def centerline():
    return chapter2_track().centerline


@pytest.fixture(scope="module")
def planner(centerline):
    return NMPCPlanner(centerline, hmmwv_ocp_model(), SETTINGS)


@pytest.fixture(scope="module")
def start(centerline):
    x, y = centerline.position(0.0)
    return [float(x), float(y), 0.0, 0.0, float(centerline.heading(0.0)), 0.0]


@pytest.fixture(scope="module")
def obstacles(centerline):
    return [place_circle(centerline, s, 0.0, 1.0) for s in STATIONS]


@pytest.fixture(scope="module")
def automatic_run(planner, start, obstacles):
    res = run_nmpc(planner, start, DURATION, obstacles)
    return res, list(planner.log)


def _footprint_clearance(res, obstacle):
    v = get_vehicle("hmmwv")
    # the footprint's centre lies (front - rear)/2 ahead of the CG the state tracks
    ahead = (v.bicycle.front_axle_distance + v.front_overhang) - 0.5 * v.length
    return float(np.min(clearance(obstacle, res.states[:, 0], res.states[:, 1], res.states[:, 4],
                                  *v.footprint, center_ahead=ahead)))


def test_automatic_hits_no_perceived_obstacle(automatic_run, obstacles):
    res, _ = automatic_run
    for o in obstacles:
        assert _footprint_clearance(res, o) > 0.3, f"obstacle at ({o.x:.1f}, {o.y:.1f}) hit or grazed"


def test_closed_loop_constraints_hold(automatic_run, obstacles, planner):
    res, log = automatic_run
    s = planner.settings
    # eq. 2.2 with the safety margin, on the plant trajectory (not only at plan nodes); the plans
    # may use at most accept_violation of it (normalised: 0.05 of 3 m)
    for o in obstacles:
        d = np.hypot(res.states[:, 0] - o.x, res.states[:, 1] - o.y) / (o.radius + s.safety_margin)
        assert d.min() >= 1.0 - s.accept_violation - 0.02
    sa = res.states[:, 5]
    assert np.abs(sa).max() <= s.max_road_wheel_angle
    # the servo follows the plan, whose rate obeys |sr| <= 0.1 rad/s; the hand-over between plans
    # adds a little, hence the tolerance
    rate = np.diff(sa) / np.diff(res.time)
    assert np.percentile(np.abs(rate), 99) <= s.max_steer_rate + 0.02
    k = as_kernel(get_vehicle("hmmwv").body)
    loads = np.array([rear_wheel_vertical_loads(x[2], x[3], x[5], 10.0, k) for x in res.states])
    assert loads.min() >= s.min_rear_wheel_load * (1 - s.accept_load_violation) - 50.0
    assert all(r.ok for r in log), [r.message for r in log if not r.ok]


def test_rms_offset_away_from_obstacles_is_small(automatic_run, centerline):
    res, _ = automatic_run
    st, n = centerline.to_frenet(res.states[:, 0], res.states[:, 1])
    # away from obstacles: more than 30 m before the first or 50 m after the last (the return
    # to the centerline after an evasion takes about 40 m)
    away = (st < STATIONS[0] - 30.0) | (st > STATIONS[-1] + 50.0)
    assert away.sum() > 1000
    # bound: 0.3 m RMS (half the 0.6 m lane-departure threshold of 3.2.6); measured 0.16 m
    assert math.sqrt(np.mean(n[away] ** 2)) < 0.3
    assert np.abs(n[away]).max() < 0.8
    # and the run got to the end of the section
    assert st[-1] > 310.0


def test_solver_statistics_recorded_per_replan(automatic_run):
    res, log = automatic_run
    assert len(log) == len(res.plans) == int(DURATION / 0.3) + 1
    for r in log:
        assert r.solve_time > 0 and r.iterations >= 1 and r.status
    # warm-started real-time iterations: one Gauss-Newton step for most replans, more only
    # when an obstacle appears (both sides screened) or for the first plan
    assert sum(r.status == "rti" for r in log) >= 0.9 * len(log)
    assert sum(r.iterations == 1 for r in log) >= 0.8 * len(log)


def test_plan_timing_and_first_rate(automatic_run, planner):
    res, _ = automatic_run
    ts = planner.settings.replan_period
    for prev, plan in zip(res.plans[1:-1], res.plans[2:]):
        # delivered t_s after sampling; planned from the state at delivery
        assert plan.delivered_at == pytest.approx(plan.t0 + ts)
        assert plan.times[0] == pytest.approx(plan.t0 + ts)
        if prev.ok and plan.ok:
            # the first planned rate starts from the rate the wheel has then (+/- 0.005 rad/s)
            assert abs(plan.controls[0] - prev.steer_rate(plan.times[0] + 1e-9)) <= 0.005 + 1e-9
            # setpoint continuous at the hand-over
            assert abs(plan.road_wheel_angle(plan.delivered_at) - prev.road_wheel_angle(plan.delivered_at)) < 0.01


def test_missed_obstacle_is_hit_when_driving_alone(planner, start, obstacles):
    # Table 2.3: the automation alone hits 100 % of the obstacles it does not perceive
    faults = AutomationFaults(missed_obstacles=(1,))
    res = run_nmpc(planner, start, 15.0, obstacles, perceived=faults.perceived)
    assert _footprint_clearance(res, obstacles[1]) < 0.0
    assert _footprint_clearance(res, obstacles[0]) > 0.3


def _blocker(centerline, station):
    # an injected obstacle no plan can clear: a 24 m disk (26 m with the margin) whose expanded
    # boundary the vehicle, 25 m before its centre, is already inside
    x, y = centerline.position(station + 25.0)
    return circle(float(x), float(y), 24.0, "blocker")


def test_solver_failure_keeps_following_previous_plan(planner, start, centerline):
    planner.reset()
    feasible = planner.plan(start, 0.0, [], 0.0)
    assert feasible.ok
    blocker = _blocker(centerline, 0.0)
    fallbacks = [planner.plan(start, 0.3 * k, [blocker], 0.0) for k in range(1, 4)]
    for p in fallbacks:
        assert not p.ok and p.status.startswith("fallback")
        # the fallback is the last feasible plan, read further along in time
        np.testing.assert_array_equal(p.states, feasible.states)
        assert p.setpoint(1.0) == feasible.setpoint(1.0)
    assert [r.fallback for r in planner.log] == [False, True, True, True]
    assert all(r.message for r in planner.log[1:])
    # once the obstacle is gone the planner recovers
    assert planner.plan(start, 1.2, [], 0.0).ok


def test_failure_inside_a_closed_loop_run_does_not_stop_it(planner, start, centerline, obstacles):
    calls = {"n": 0}

    def perceived(world):
        # the harness calls this once per replan (every 0.3 s): inject for three replans
        calls["n"] += 1
        t = 0.3 * (calls["n"] - 1)
        return list(world) + ([_blocker(centerline, 10.0 * t)] if 6.0 <= t < 6.7 else [])

    res = run_nmpc(planner, start, 12.0, obstacles[:1], perceived=perceived)
    assert res.time[-1] == pytest.approx(12.0)
    log = planner.log
    assert sum(r.fallback for r in log) >= 2
    assert log[-1].ok
    assert _footprint_clearance(res, obstacles[0]) > 0.3


def test_centerline_distance_exact_on_arc():
    # the osculating-circle distance is exact on an arc: radius 40 m centred at (0, 40)
    r = 40.0
    for ang, off in [(0.3, 1.5), (-0.2, -2.0), (0.05, 0.0)]:
        px = (r - off) * math.sin(ang)
        py = r - (r - off) * math.cos(ang)
        d = centerline_distance(px, py, 0.0, 0.0, 0.0, 1.0 / r)
        assert float(d) == pytest.approx(off, abs=1e-9)
    assert float(centerline_distance(3.0, -1.25, 0.0, 0.0, 0.0, 0.0)) == pytest.approx(-1.25)


def test_settings_validation():
    from sharedsteer.errors import InputError

    with pytest.raises(InputError, match="solver"):
        NMPCSettings(solver="magic")
    with pytest.raises(InputError, match="horizon"):
        NMPCSettings(horizon=-1.0)


def test_predict_with_measured_rate_pins_to_it(centerline, start):
    planner = NMPCPlanner(centerline, hmmwv_ocp_model(), NMPCSettings(predict_with="measured"))
    planner.reset()
    planner.plan(start, 0.0, [], 0.0)
    plan = planner.plan(start, 0.3, [], 0.04)
    assert plan.ok
    assert abs(plan.controls[0] - 0.04) <= 0.005 + 1e-9
    # the start state is the sampled one moved on by t_s with that rate held
    assert plan.states[0, 5] == pytest.approx(start[5] + 0.04 * 0.3)
    assert plan.times[0] == pytest.approx(0.6)


def test_warm_start_after_the_last_solution_has_expired_starts_cold():
    # a last feasible solution whose whole horizon lies in the past (a long run of fallbacks)
    # must not break the shift of the warm start
    import numpy as np

    from sharedsteer.automation.nmpc import NMPCPlanner
    from sharedsteer.automation.vehicle_model import hmmwv_ocp_model
    from sharedsteer.road.tracks import chapter2_track

    planner = NMPCPlanner(chapter2_track().centerline, hmmwv_ocp_model())
    x0 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    first = planner.plan(x0, 0.0, [])
    assert first.ok
    later = planner.plan(x0, first.times[-1] + 10.0, [])  # 10 s past the old horizon
    assert later.ok and np.isfinite(later.states).all()


def test_a_plan_made_without_authority_starts_where_the_wheel_is(centerline, start):
    # the active plan keeps the wheels straight; the driver (automation disengaged) has steered
    # to 0.05 rad and is still steering at 0.03 rad/s. With authority the next plan starts from
    # the state the active plan predicts (wheels straight); without it, from the wheel's own
    # motion, so the setpoint the engagement delivers is continuous with the wheel
    steered = list(start)
    steered[5] = 0.05
    delivered = {}
    for authority in (True, False):
        planner = NMPCPlanner(centerline, hmmwv_ocp_model(), SETTINGS)
        planner.plan(start, 0.0, [], 0.0)
        plan = planner.plan(steered, 0.3, [], 0.03, has_authority=authority)
        assert plan.ok and plan.times[0] == pytest.approx(0.6)
        delivered[authority] = plan.states[0, 5]
    assert delivered[False] == pytest.approx(0.05 + 0.03 * 0.3)
    assert abs(delivered[True] - 0.05) < abs(delivered[False] - 0.05)



def test_a_converged_infeasible_iteration_falls_back_without_ipopt(centerline, start, monkeypatch):
    # an obstacle 6 m ahead and 2.6 m to the right: the vehicle passes it 2.6 m from its centre
    # whatever it does in the 0.6 s it has, inside the 1 + 2 m the constraint asks, and the
    # Gauss-Newton iteration settles on the least violating plan. IPOPT, warm-started there,
    # returns the same violation (the measurement behind converged_step), so with the default
    # step it is skipped; with converged_step = 0 it runs
    x, y = centerline.to_cartesian(6.0, -2.6)
    obstacle = circle(float(x), float(y), 1.0, "beside")
    outcomes = {}
    for step in (NMPCSettings().converged_step, 0.0):
        p = NMPCPlanner(centerline, hmmwv_ocp_model(), NMPCSettings(timeout=2.0, converged_step=step))
        calls = []
        original = p._converged
        monkeypatch.setattr(p, "_converged", lambda *a, _o=original: calls.append(1) or _o(*a))
        p.plan(start, 0.0, [], 0.0)  # a first, feasible plan to fall back on
        plan = p.plan(start, 0.3, [obstacle], 0.0)
        assert not plan.ok
        outcomes[step] = (len(calls), p.log[-1].max_violation, plan.status)
    skipped, run = outcomes[NMPCSettings().converged_step], outcomes[0.0]
    assert skipped[0] == 0 and "rti converged" in skipped[2]
    assert run[0] == 1 and "ipopt" in run[2]
    assert run[1] == pytest.approx(skipped[1], rel=1e-3)  # IPOPT found nothing better
