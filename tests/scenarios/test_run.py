"""Assembled runs: determinism, open-loop steering against the bicycle closed form, path following."""

import numpy as np
import pandas as pd
import pytest

from sharedsteer.cli.main import main
from sharedsteer.models.vehicle_dynamics import bicycle_steady_state
from sharedsteer.models.vehicle_catalog import get_vehicle
from sharedsteer.scenarios.run import automation_kind, build_run
from sharedsteer.scenarios.scenario import load_scenario
from sharedsteer.sim.log import read_log


def test_same_seed_gives_identical_logs(tmp_path):
    logs = []
    for k in range(2):
        out = tmp_path / f"r{k}.parquet"
        build_run("ch2", seed=11, out=out, duration=8.0).run()
        logs.append(read_log(out))
    pd.testing.assert_frame_equal(logs[0].data, logs[1].data, check_exact=True)
    assert logs[0].metadata["obstacles"] == logs[1].metadata["obstacles"]
    build_run("ch2", seed=12, out=tmp_path / "r2.parquet", duration=1.0).run()
    assert read_log(tmp_path / "r2.parquet").metadata["obstacles"] != logs[0].metadata["obstacles"]


def test_open_loop_constant_steer_settles_at_the_bicycle_steady_state(tmp_path):
    # small constant road-wheel angle: the 3-DOF vehicle with Magic Formula axles must reach the
    # yaw rate of the linear bicycle with the same axle cornering stiffnesses (independent model)
    spec = get_vehicle(load_scenario("ch3").vehicle)
    delta = 0.01  # rad at the road wheels
    steer = tmp_path / "steer.csv"
    pd.DataFrame({"time": [0.0, 30.0], "steering_angle": [delta * spec.steering_ratio] * 2}).to_csv(steer, index=False)
    out = tmp_path / "open.parquet"
    build_run("ch3", out=out, duration=12.0, steering_input=str(steer)).run()
    log = read_log(out)
    v_ss, r_ss = bicycle_steady_state(log.channel("speed")[0], delta, 0.0, spec.bicycle)
    r = log.channel("yaw_rate")[-100:]
    assert np.ptp(r) < 1e-3 * abs(r_ss)  # settled
    assert r.mean() == pytest.approx(r_ss, rel=0.03)
    # the wheel follows the imposed angle through the stiff arm against the centering spring:
    # theta_S = K_H theta_H / (K_H + K_C)
    k_h, k_c = 1000.0, 1.98
    assert log.channel("road_wheel_angle")[-1] == pytest.approx(delta * k_h / (k_h + k_c), rel=1e-4)


def test_two_point_driver_follows_the_chapter2_track(tmp_path):
    out = tmp_path / "manual.parquet"
    res = build_run("ch2", out=out, driver="two_point").run()
    log = read_log(out)
    assert res.status == "terminated"  # reached the end of the 850 m track
    assert log.channel("station")[-1] > 840.0
    off = log.channel("lateral_offset")
    assert np.sqrt(np.mean(off ** 2)) < 0.3  # lane keeping on the 8 m road
    assert np.max(np.abs(off)) < 0.6


def test_cli_simulate_and_log_info(tmp_path, capsys):
    out = tmp_path / "c.parquet"
    assert main(["scenario", "run", "--scenario", "ch2", "--duration", "3", "--out", str(out), "--json"]) == 0
    assert '"samples": 300' in capsys.readouterr().out
    assert main(["log", "info", str(out), "--json"]) == 0
    assert '"scheme": "manual"' in capsys.readouterr().out
    assert main(["scenario", "run", "--seed", "-1", "--out", str(out)]) == 2
    assert "--seed: expected an integer >= 0, got '-1'" in capsys.readouterr().err
    assert main(["scenario", "run", "--scenario", "nope", "--out", str(out)]) == 2
    assert "neither a built-in" in capsys.readouterr().err
    bad = tmp_path / "steer.csv"
    bad.write_text("time,steering_angle\n0,0\n1,nan\n")
    assert main(["scenario", "run", "--steering-input", str(bad), "--out", str(out)]) == 2
    assert "steering_angle" in capsys.readouterr().err


def test_automatic_drives_the_chapter2_track_with_the_nmpc_and_hits_no_perceived_obstacle(tmp_path):
    out = tmp_path / "auto.parquet"
    res = build_run("ch2", scheme="automatic", seed=3, out=out).run()
    assert res.status == "terminated" and res.log == out
    assert len(res.obstacles) == 10 and res.hits == ()
    assert min(res.clearances) > 0.3  # m between footprint and cylinder
    assert abs(res.planner_statistics["replans"] - res.time / 0.3) <= 1  # one replan every t_s = 0.3 s
    log = read_log(out)
    assert (log.channel("planner_status") != "").all()
    assert np.abs(log.channel("automation_torque")).max() <= 66.0 + 1e-9  # motor limit


def test_haptic_shared_control_with_the_hands_off_drives_as_automatic_does(tmp_path):
    # the same NMPC and the same Table 2.1 gains: with nobody on the wheel the two schemes are one
    # closed loop, and it must stay on the road (a prediction from the measured wheel rate once
    # took it 48 m off the track)
    offsets = {}
    for scheme in ("automatic", "hsc"):
        out = tmp_path / f"{scheme}.parquet"
        build_run("ch2", scheme=scheme, seed=1, driver="none", duration=30.0, out=out).run()
        offsets[scheme] = read_log(out).channel("lateral_offset")
    assert np.abs(offsets["hsc"]).max() < 5.0
    np.testing.assert_allclose(offsets["hsc"], offsets["automatic"], atol=1e-6)


def test_automatic_on_the_chapter3_road_performs_a_pure_pursuit_evasion(tmp_path):
    out = tmp_path / "evasion.parquet"
    res = build_run("ch3", scheme="automatic", out=out).run()
    assert res.hits == () and res.clearances[0] > 0.0
    assert res.driver_state is None and res.planner_statistics is None  # no driver, no NMPC
    log = read_log(out)
    excursion = log.channel("lateral_offset") - (-2.0)
    assert excursion.max() > 2.5          # swerved into the left lane around the stopped obstacle
    assert abs(excursion[-1]) < 0.3       # and came back to the right-lane centre
    events = ";".join(e for e in log.channel("event") if e)
    assert "automation:evading" in events and "automation:take_over_request" in events


def test_an_evasion_the_scheme_never_granted_ends_with_its_path(tmp_path):
    # Manual Driving computes the automation's setpoint (the Driver Lag of 3.2.7 needs it) but
    # never engages it: with nobody to hand the wheel back to, the controller goes off at the
    # end of its path and its setpoint returns to 0. A scheme that engaged it keeps the lane
    # centre and waits on the take-over request until the button. The engaged scheme runs with
    # the hands off: what is tested is the controller's states, and a driver who holds the
    # vehicle off the centre after its evasion delays the request past the run's end (seed 0,
    # Coupled Low, regenerated path: 0.5 m off the centre for 7 s; docs/virtual-studies.md)
    logs = {}
    for scheme, driver in (("manual", "synthetic"), ("coupled_low", "none")):
        out = tmp_path / f"{scheme}.parquet"
        build_run("ch3", scheme=scheme, seed=0, out=out, duration=25.0, driver=driver).run()
        logs[scheme] = read_log(out)
    events = {scheme: [e for e in log.channel("event") if e] for scheme, log in logs.items()}
    manual = ";".join(events["manual"])
    assert "automation:evading" in manual and "automation:off" in manual
    assert "automation:take_over_request" not in manual
    t, theta = logs["manual"].channel("time"), logs["manual"].channel("automation_setpoint")
    off_at = t[[i for i, e in enumerate(logs["manual"].channel("event")) if e and "automation:off" in e][0]]
    assert np.all(theta[t > off_at] == 0.0)
    assert np.any(np.abs(theta[t < off_at]) > 0.5)     # it did evade (in the background)
    assert "automation:take_over_request" in ";".join(events["coupled_low"])


def test_a_slow_machine_does_not_change_a_virtual_run(tmp_path, monkeypatch):
    # the NMPC's wall-clock timeout must not act on the virtual clock: a machine on which every
    # solve appears to take a second gives the same run as a fast one (solve times aside)
    import itertools

    import sharedsteer.automation.nmpc as nmpc

    fast = tmp_path / "fast.parquet"
    build_run("ch2", scheme="hsc", seed=5, out=fast, duration=12.0).run()
    ticks = itertools.count()
    monkeypatch.setattr(nmpc.time, "perf_counter", lambda: float(next(ticks)))  # 1 s per call
    slow = tmp_path / "slow.parquet"
    build_run("ch2", scheme="hsc", seed=5, out=slow, duration=12.0).run()
    a, b = read_log(fast).data, read_log(slow).data
    assert not b["planner_status"].str.contains("timeout").any()
    cols = [c for c in a.columns if c != "planner_solve_time"]
    pd.testing.assert_frame_equal(a[cols], b[cols], check_exact=True)


def test_the_carried_driver_state_goes_in_unchanged_and_comes_out_as_a_snapshot(tmp_path):
    # state in, state out (STYLE.md habit 7): the state given to a run is copied, the result's
    # state is the driver's at the end, and two runs from that state are the same run
    import copy

    from sharedsteer.driver.synthetic import DriverState

    given = DriverState(trust=0.7, expectancy=0.2)
    before = copy.deepcopy(given)
    first = build_run("ch2", scheme="hsc", seed=2, duration=3.0, driver_state=given).run()
    assert given == before
    end = first.driver_state
    assert isinstance(end, DriverState) and end is not given and end.last_time == pytest.approx(2.99)
    logs = []
    for k in range(2):
        out = tmp_path / f"next{k}.parquet"
        build_run("ch2", scheme="hsc", seed=3, duration=3.0, out=out, driver_state=end).run()
        logs.append(read_log(out).data.drop(columns="planner_solve_time"))
    pd.testing.assert_frame_equal(logs[0], logs[1], check_exact=True)
    assert first.driver_state == end  # the result's snapshot did not move with the later runs


@pytest.mark.parametrize("scenario, scheme, kind", [("ch2", "manual", None), ("ch3", "manual", "pure_pursuit"),
                                                    ("ch3", "coupled_low", "pure_pursuit")])
def test_the_automation_a_run_builds_is_the_one_automation_kind_names(tmp_path, scenario, scheme, kind):
    # one rule for the virtual run and hil: Manual control in ch2 runs no automation, in ch3 a
    # silent one (automation_in_manual, 3.3.2)
    sc = load_scenario(scenario)
    assert automation_kind(scheme, sc) == kind
    run = build_run(scenario, scheme=scheme, out=tmp_path / "r.parquet", duration=1.0)
    assert ("automation" in run.components) == (kind is not None)


def test_a_manual_driver_feels_no_torque_from_outside(monkeypatch):
    # the plant reports the wheel's acceleration at each exchange and the run wires it to the
    # driver: with no automation torque (Manual Driving, the silent automation of 3.3.2) the
    # external torque the driver makes out is nil at every step, stick and reversal instants
    # of an evasion included (differencing the rate gave up to 1.37 N m there, over the 1 N m
    # haptic threshold); the same spy in Coupled High sees the automation's torque
    # (tests/sim/test_plant.py checks that it is the motor's command)
    from sharedsteer.driver.synthetic import SyntheticDriver

    felt = []
    original = SyntheticDriver._external_torque

    def spy(self, obs, dt):
        felt.append((obs.time, original(self, obs, dt), obs.steering_rate))
        return felt[-1][1]

    monkeypatch.setattr(SyntheticDriver, "_external_torque", spy)
    build_run("ch3", scheme="manual", seed=0, duration=25.0).run()
    torques = np.array([f for _, f, _ in felt])
    rates = np.array([r for _, _, r in felt])
    assert len(torques) > 2000 and np.abs(rates).max() > 1.0  # an evasion was steered
    assert np.abs(torques).max() < 1e-9
    felt.clear()
    build_run("ch3", scheme="coupled_high", seed=0, duration=25.0).run()
    torques = np.array([f for _, f, _ in felt])
    assert np.abs(torques).max() > 1.0  # the automation steered
