"""Metrics on analytically constructed trajectories with known answers (spec 2.2.5, 3.2.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sharedsteer.analysis import metrics as M
from sharedsteer.errors import InputError
from sharedsteer.road.centerline import Centerline
from sharedsteer.road.obstacles import CircleObstacle, EllipseObstacle, place_ellipse

DT = 0.01  # s, the spec's 100 Hz logs
SPEED = 10.0  # m/s, Chapter 2


def trapezoid(s, start, rise, plateau, height):
    """Lateral offset 0 before ``start``, linear rise over ``rise`` m to ``height``, a plateau of
    ``plateau`` m, and a linear fall over ``rise`` m."""
    up = np.clip((s - start) / rise, 0, 1)
    down = np.clip((s - (start + rise + plateau)) / rise, 0, 1)
    return height * (up - down)


def straight_run(height, *, start=80.0, rise=10.0, plateau=20.0, length=200.0):
    t = np.arange(0.0, length / SPEED, DT)
    # sample stations are offset by a third of a step so no sample falls on a threshold crossing
    s = SPEED * t + SPEED * DT / 3
    n = trapezoid(s, start, rise, plateau, height)
    return {"time": t, "x": s, "y": n}


def rms_trapezoid(height, rise, plateau, threshold=1.0):
    """Continuous RMS of the trapezoid between its threshold crossings (constant speed)."""
    ramp = rise * (1 - threshold / height)  # length of each ramp above the threshold
    integral = plateau * height**2 + 2 * (rise / height) * (height**3 - threshold**3) / 3
    return math.sqrt(integral / (plateau + 2 * ramp))


STRAIGHT = (np.array([0.0, 250.0]), np.array([0.0, 0.0]))


def test_points_a_b_and_approach_distance_on_a_straight_road():
    run = straight_run(3.0)
    out = M.obstacle_metrics(run, STRAIGHT, [CircleObstacle(100.0, 0.0, 1.0)])
    ob = out["obstacles"][0]
    # A where the ramp 80 -> 90 m reaches 1 m of 3 m: 80 + 10/3; B on the way back: 120 - 10/3
    assert ob["point_a"]["station"] == pytest.approx(80 + 10 / 3, abs=1e-9)
    assert ob["point_a"]["y"] == pytest.approx(1.0, abs=1e-9)
    assert ob["point_b"]["station"] == pytest.approx(120 - 10 / 3, abs=1e-9)
    assert ob["point_a"]["time"] == pytest.approx((80 + 10 / 3 - SPEED * DT / 3) / SPEED, abs=1e-9)
    assert ob["approach_distance"] == pytest.approx(100 - (80 + 10 / 3), abs=1e-9)
    assert ob["hit"] is False
    # e_1..e_n: 1 m at A and B, the analytic offsets of the samples between them
    inside = run["y"][np.abs(run["y"]) > 1.0]
    literal = math.sqrt((2.0 + np.sum(inside**2)) / (inside.size + 2))
    assert ob["rms_lateral_deviation"] == pytest.approx(literal, rel=1e-12)
    # and it approaches the continuous RMS; the two 1 m end values bias it by O(1/n), n = 333
    assert ob["rms_lateral_deviation"] == pytest.approx(rms_trapezoid(3.0, 10.0, 20.0), rel=5e-3)
    assert ob["peak_excursion"] == pytest.approx(3.0, abs=1e-9)


def test_rms_is_the_literal_mean_of_e1_to_en():
    # a plateau reached between two samples: e_1 = e_n = 1 m at A and B, every sample between
    # them at exactly 2 m, so RMS^2 = (1 + 1 + k 4) / (k + 2) for k samples
    t = np.arange(0.0, 20.0, DT)
    s = SPEED * t
    n = np.where((s > 50.05) & (s < 150.05), 2.0, 0.0)
    out = M.obstacle_metrics({"time": t, "x": s, "y": n}, STRAIGHT, [CircleObstacle(100.0, 0.0, 1.0)])
    k = int(np.count_nonzero(n))
    assert out["obstacles"][0]["rms_lateral_deviation"] == pytest.approx(math.sqrt((2 + 4 * k) / (k + 2)), abs=1e-12)


def test_hit_obstacle_gets_no_approach_distance_or_rms():
    run = straight_run(1.8)
    ob = CircleObstacle(100.0, 0.0, 1.0)
    free = M.obstacle_metrics(run, STRAIGHT, [ob])["obstacles"][0]
    assert free["hit"] is False and free["approach_distance"] is not None
    # a 2 m wide vehicle expands the 1 m circle to 2 m across: the 1.8 m plateau now hits it
    hit = M.obstacle_metrics(run, STRAIGHT, [ob], vehicle_length=4.0, vehicle_width=2.0)
    row = hit["obstacles"][0]
    assert row["hit"] is True and hit["hits"] == 1
    assert row["approach_distance"] is None and row["rms_lateral_deviation"] is None
    assert row["point_a"] is not None  # the geometry is still reported


def test_exact_footprint_expansion_uses_the_heading():
    ob = CircleObstacle(100.0, 0.0, 1.0)
    for plateau, expected in ((1.95, True), (2.05, False)):  # rectangle edge 1 m right of the path
        run = straight_run(plateau)
        run["heading"] = np.zeros_like(run["x"])
        row = M.obstacle_metrics(run, STRAIGHT, [ob], vehicle_length=4.0, vehicle_width=2.0,
                                 expansion="footprint")["obstacles"][0]
        assert row["hit"] is expected
    # heading matters: turned 90 degrees the 4 m length reaches across, so 2.05 m now hits
    run["heading"] = np.full_like(run["x"], math.pi / 2)
    assert M.obstacle_hit(run["x"], run["y"], ob, STRAIGHT, vehicle_length=4.0, vehicle_width=2.0,
                          expansion="footprint", heading=run["heading"])


def test_driving_through_the_obstacle_is_a_hit_without_points():
    t = np.arange(0.0, 20.0, DT)
    out = M.obstacle_metrics({"time": t, "x": SPEED * t, "y": np.zeros_like(t)}, STRAIGHT,
                             [CircleObstacle(100.0, 0.0, 1.0)])
    ob = out["obstacles"][0]
    assert ob["hit"] is True and ob["point_a"] is None and ob["approach_distance"] is None


def test_a_pass_between_two_samples_still_hits():
    # two samples straddle a small obstacle; only the segment between them crosses it
    run = {"time": np.array([0.0, 1.0]), "x": np.array([90.0, 110.0]), "y": np.array([0.05, -0.05])}
    ob = CircleObstacle(100.0, 0.0, 0.2)
    assert M.obstacle_hit(run["x"], run["y"], ob, STRAIGHT)
    assert not M.obstacle_hit(run["x"], run["y"] + 0.25, ob, STRAIGHT)


def test_curved_centerline_station_and_deviation():
    radius = 50.0
    phi = np.radians(np.arange(0.0, 180.01, 0.25))
    cx, cy = radius * np.sin(phi), radius * (1 - np.cos(phi))  # left turn, starts heading +x
    t = np.arange(0.0, radius * math.pi / SPEED, DT)
    s = SPEED * t + SPEED * DT / 3
    n = trapezoid(s, 40.0, 8.0, 15.0, 2.5)
    ang = s / radius
    x = (radius - n) * np.sin(ang)  # left of travel is towards the center of the turn
    y = radius - (radius - n) * np.cos(ang)
    s_o = 40.0 + 8.0 + 7.5
    ob = CircleObstacle(radius * math.sin(s_o / radius), radius * (1 - math.cos(s_o / radius)), 1.0)
    row = M.obstacle_metrics({"time": t, "x": x, "y": y}, (cx, cy), [ob])["obstacles"][0]
    # chord error of 0.25 degree vertices at R = 50 m is 0.1 mm
    assert row["station"] == pytest.approx(s_o, abs=1e-3)
    assert row["approach_distance"] == pytest.approx(s_o - (40.0 + 8.0 / 2.5), abs=2e-3)
    assert row["point_b"]["station"] == pytest.approx(40 + 8 + 15 + 8 * 1.5 / 2.5, abs=2e-3)
    inside = n[np.abs(n) > 1.0]
    literal = math.sqrt((2.0 + np.sum(inside**2)) / (inside.size + 2))
    assert row["rms_lateral_deviation"] == pytest.approx(literal, rel=1e-4)  # chord error 0.1 mm
    assert row["rms_lateral_deviation"] == pytest.approx(rms_trapezoid(2.5, 8.0, 15.0), rel=6e-3)
    assert row["peak_excursion"] == pytest.approx(2.5, abs=1e-3)


def test_ellipse_is_aligned_with_the_road_on_a_curve():
    radius = 60.0
    phi = np.radians(np.arange(0.0, 120.01, 0.25))
    cx, cy = radius * np.sin(phi), radius * (1 - np.cos(phi))
    s_o = 50.0
    ang_o = s_o / radius
    line = Centerline.from_points(cx, cy)
    ob_long = place_ellipse(line, s_o, 0.0, semi_axis_along=2.5, semi_axis_across=1.0)
    ob_wide = place_ellipse(line, s_o, 0.0, semi_axis_along=1.0, semi_axis_across=2.5)
    # the table reader aligns ellipses with the road the same way
    (from_table,), _ = M.obstacles_from_table({"x": [ob_long.x], "y": [ob_long.y], "semi_axis_along": [2.5],
                                               "semi_axis_across": [1.0]}, line)
    assert from_table.heading == pytest.approx(ob_long.heading, abs=1e-9)
    assert ob_long.heading == pytest.approx(ang_o, abs=1e-6)
    t = np.arange(0.0, 10.0, DT)
    s = SPEED * t
    n = np.full_like(s, 1.5)  # passes 1.5 m left of the obstacle center all along
    x, y = (radius - n) * np.sin(s / radius), radius - (radius - n) * np.cos(s / radius)
    # 1.5 m off the center: clear of 1.0 m across, inside 2.5 m across
    assert not M.obstacle_hit(x, y, ob_long, line)
    assert M.obstacle_hit(x, y, ob_wide, line)
    # vehicle 2.2 m wide: 1.0 + 1.1 = 2.1 m across > 1.5 m -> hit
    assert M.obstacle_hit(x, y, ob_long, line, vehicle_length=4.5, vehicle_width=2.2)


def chapter3_run(*, lane_offset=-2.0, peak=4.12):
    speed = 60 / 3.6
    t = np.arange(0.0, 14.0, DT)
    s = speed * t
    e = peak * np.exp(-0.5 * ((t - 4.0) / 0.9) ** 2)  # smooth evasion to the left
    engaged = ((t >= 2.0) & (t < 6.3)).astype(float)
    tor = ((t >= 5.07) & (t < 6.3)).astype(float)
    button = ((t >= 6.3) & (t < 6.5)).astype(float)
    return {"time": t, "x": s, "y": lane_offset + e, "automation_engaged": engaged,
            "take_over_request": tor, "button": button}


def test_chapter3_excursion_and_transition_times():
    run = chapter3_run()
    ob = EllipseObstacle(80.0, -2.0, 2.3, 1.0, 0.0)
    row = M.obstacle_metrics(run, (np.array([0.0, 300.0]), np.zeros(2)), [ob], lane_offset=-2.0)["obstacles"][0]
    assert row["peak_excursion"] == pytest.approx(4.12, abs=1e-6)
    assert row["excursion_time"] == pytest.approx(3.07, abs=1e-9)
    assert row["take_over_time"] == pytest.approx(1.23, abs=1e-9)
    assert row["automation_behavior"] == "intended"


def test_metrics_gated_by_automation_behavior():
    run = chapter3_run()
    line = (np.array([0.0, 300.0]), np.zeros(2))
    rows = {b: M.obstacle_metrics(run, line, [EllipseObstacle(80.0, -2.0, 2.3, 1.0, 0.0)], automation_behavior=b,
                                  lane_offset=-2.0)["obstacles"][0]
            for b in M.AUTOMATION_BEHAVIORS}
    for b in ("idle", "adversarial"):  # spec 3.2.7: only hits
        assert all(rows[b][k] is None for k in ("peak_excursion", "excursion_time", "take_over_time"))
        assert isinstance(rows[b]["hit"], bool)
    assert rows["manual"]["excursion_time"] is None and rows["manual"]["peak_excursion"] is not None
    assert rows["intended"]["excursion_time"] is not None


def test_windows_split_at_midpoints_between_obstacles():
    s = np.arange(0.0, 300.0, 1.0)
    w = M.obstacle_windows(s, [200.0, 100.0])
    assert w[1][0] == 0 and w[1][-1] == 149 and w[0][0] == 150 and w[0][-1] == 299


def test_first_crossing_interpolates():
    t = np.array([0.0, 1.0, 2.0])
    assert M.first_crossing(t, np.array([0.0, 0.0, 1.0]), 0.25) == pytest.approx(1.25)
    assert M.first_crossing(t, np.zeros(3), 0.25) is None


def test_driver_setpoint_torque_and_lag_through_the_interaction_inverse():
    steering = pytest.importorskip("sharedsteer.models.steering")
    p = steering.TABLE_3_1["coupled_low"]
    t_fine = np.arange(0.0, 8.0, 1e-3)

    def smooth_step(t, t0, width, height):
        return height * 0.5 * (1 + np.tanh((t - t0) / width))

    theta_a = smooth_step(t_fine, 2.0, 0.15, 0.8)
    theta_h = smooth_step(t_fine, 2.3, 0.15, 0.8)
    sim = steering.simulate_steering(
        t_fine, theta_h, theta_a, automation_stiffness=p.automation_stiffness,
        arm_stiffness=p.arm_stiffness, arm_damping=p.arm_damping,
        params=steering.SteeringParams(centering_stiffness=p.centering_stiffness))
    keep = slice(None, None, 10)  # log at 100 Hz
    t = t_fine[keep]
    run = {"time": t, "x": 16.0 * t, "y": 2.0 * smooth_step(t, 2.5, 0.5, 1.0),
           "steering_angle": sim["steering_angle"][keep], "automation_setpoint": theta_a[keep]}
    row = M.obstacle_metrics(run, (np.array([0.0, 200.0]), np.zeros(2)), [EllipseObstacle(60.0, 0.0, 2.0, 1.0, 0.0)],
                             interaction=p)["obstacles"][0]
    lvl = M.SETPOINT_THRESHOLD
    lag = M.first_crossing(t_fine, theta_h, lvl) - M.first_crossing(t_fine, theta_a, lvl)
    assert lag == pytest.approx(0.3, abs=1e-3)  # both steps share their shape
    assert row["driver_lag"] == pytest.approx(lag, abs=0.02)
    assert row["peak_driver_setpoint"] == pytest.approx(0.8, abs=0.02)
    assert row["peak_steering_angle"] == pytest.approx(sim["steering_angle"].max(), abs=1e-3)
    assert row["peak_driver_torque"] == pytest.approx(np.abs(sim["driver_torque"]).max(), rel=0.08)


def test_peak_automation_torque_is_the_largest_logged_torque_in_the_window_with_intended_automation():
    # two obstacles, 100 m apart, windows split at 100 m: a -4 N m pulse before, +2.5 N m after
    t = np.arange(0.0, 16.0, 0.01)
    x = 12.5 * t
    tau = -4.0 * np.exp(-((x - 50.0) / 5.0) ** 2) + 2.5 * np.exp(-((x - 150.0) / 5.0) ** 2)
    run = {"time": t, "x": x, "y": np.zeros_like(t), "automation_torque": tau}
    obstacles = [CircleObstacle(60.0, 3.0, 0.5), CircleObstacle(160.0, 3.0, 0.5)]
    rows = M.obstacle_metrics(run, (np.array([0.0, 300.0]), np.zeros(2)), obstacles)["obstacles"]
    assert [r["peak_automation_torque"] for r in rows] == pytest.approx([4.0, 2.5], abs=1e-3)
    manual = M.obstacle_metrics(run, (np.array([0.0, 300.0]), np.zeros(2)), obstacles, automation_behavior="manual")
    assert [r["peak_automation_torque"] for r in manual["obstacles"]] == [None, None]  # no automation acts
    del run["automation_torque"]
    assert M.obstacle_metrics(run, (np.array([0.0, 300.0]), np.zeros(2)), obstacles)["obstacles"][0][
        "peak_automation_torque"] is None  # not logged: not measured


def test_bad_inputs_give_clear_errors():
    run = straight_run(3.0)
    with pytest.raises(InputError, match="missing column 'y'"):
        M.obstacle_metrics({"time": run["time"], "x": run["x"]}, STRAIGHT, [CircleObstacle(1, 0, 1)])
    with pytest.raises(InputError, match="obstacles is empty"):
        M.obstacle_metrics(run, STRAIGHT, [])
    with pytest.raises(InputError, match="radius"):
        M.obstacles_from_table({"x": [1.0], "y": [0.0]}, STRAIGHT)
    with pytest.raises(InputError, match="row 1: unknown automation_behavior"):
        M.obstacles_from_table({"x": [1.0], "y": [0.0], "radius": [1.0], "automation_behavior": ["sleepy"]}, STRAIGHT)
    with pytest.raises(InputError, match="both vehicle_length and vehicle_width"):
        M.obstacle_hit(run["x"], run["y"], CircleObstacle(1, 0, 1), STRAIGHT, vehicle_length=4.0)
    with pytest.raises(InputError, match="automation_behavior has 2 entries for 1"):
        M.obstacle_metrics(run, STRAIGHT, [CircleObstacle(1, 0, 1)], automation_behavior=["idle", "idle"])
    with pytest.raises(InputError, match="coincide"):
        M.frenet([0.0], [0.0], ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]))
    with pytest.raises(InputError, match="heading"):
        M.obstacle_metrics(run, STRAIGHT, [CircleObstacle(1, 0, 1)], vehicle_length=4.0, vehicle_width=2.0,
                           expansion="footprint")


def test_rows_from_many_runs_feed_the_mixed_model(rng):
    import pandas as pd

    from sharedsteer.analysis.stats import fit_lmm

    rows = []
    obstacles = [CircleObstacle(100.0, 0.0, 1.0), CircleObstacle(200.0, 0.0, 1.0)]
    line = (np.array([0.0, 300.0]), np.zeros(2))
    t = np.arange(0.0, 28.0, DT)
    s = SPEED * t + SPEED * DT / 3
    for p in range(6):
        person = rng.normal(0.0, 1.0)  # earlier or later departures per participant
        for scheme, earlier in (("autopilot", 0.0), ("haptic", 2.0)):
            n = np.zeros_like(s)
            for ob in obstacles:
                start = ob.x - 15.0 - earlier - person + rng.normal(0, 0.2)
                n += trapezoid(s, start, 6.0, 18.0, 3.0)
            res = M.obstacle_metrics({"time": t, "x": s, "y": n}, line, obstacles)
            rows += M.metrics_rows(res, participant=f"p{p}", scheme=scheme, fault=["none", "human"])
    d = pd.DataFrame(rows)
    assert len(d) == 24 and set(d["fault"]) == {"none", "human"} and d["hit"].sum() == 0
    # A is 2 m of ramp (1 m of 3 m over 6 m) after the start: approach = 15 + earlier + person - 2
    fit = fit_lmm(d, "approach_distance ~ scheme", "participant")
    c = fit.coefficients()["scheme[T.haptic]"]
    assert abs(c["estimate"] - 2.0) < 3 * c["se"] and c["se"] < 0.2


def test_obstacle_tables_with_the_old_behaviour_column_read_the_same():
    table = {"x": [10.0, 20.0], "y": [0.0, 0.0], "radius": [1.0, 1.0]}
    new = M.obstacles_from_table({**table, "automation_behavior": ["idle", "adversarial"]}, STRAIGHT)
    old = M.obstacles_from_table({**table, "automation_behaviour": ["idle", "adversarial"]}, STRAIGHT)
    assert new == old and new[1] == ["idle", "adversarial"]
