"""Centerline geometry and Frenet conversion against closed forms."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sharedsteer.errors import InputError
from sharedsteer.road.centerline import Arc, Centerline, Straight, count_turns, frenet_point, turns

# Newton stops below 1e-10 m steps; the round trip is limited by rounding in the Hermite evaluation.
TOL = 1e-8


def _straight():
    return Centerline.from_segments([Straight(100.0)], start_x=5.0, start_y=-3.0, start_heading=0.4)


def test_straight_line_frenet_is_a_rotation():
    line = _straight()
    s, n = line.to_frenet(5.0 + 10 * math.cos(0.4) - 2 * math.sin(0.4), -3.0 + 10 * math.sin(0.4) + 2 * math.cos(0.4))
    assert float(s) == pytest.approx(10.0, abs=TOL)
    assert float(n) == pytest.approx(2.0, abs=TOL)  # left of travel is positive


@pytest.mark.parametrize("radius, angle", [(30.0, math.pi / 2), (50.0, -2.0), (12.0, 5.5)])
def test_arc_length_curvature_and_radius(radius, angle):
    line = Centerline.from_segments([Arc(radius, angle)])
    assert line.length == pytest.approx(radius * abs(angle), rel=1e-12)
    s = np.linspace(0.0, line.length, 777)
    assert np.allclose(line.curvature(s), math.copysign(1.0 / radius, angle), rtol=1e-12)
    # every point of the interpolated curve lies on the circle (center to the left for a left turn)
    cx, cy = 0.0, math.copysign(radius, angle)
    x, y = line.position(s)
    assert np.max(np.abs(np.hypot(x - cx, y - cy) - radius)) < 1e-7
    assert np.allclose(line.heading(s), np.sign(angle) * s / radius, atol=1e-9)


def test_hermite_matches_exact_arc_position():
    radius = 30.0
    line = Centerline.from_segments([Arc(radius, 1.0)])
    s = np.linspace(0, line.length, 3001)
    x, y = line.position(s)
    assert np.max(np.abs(x - radius * np.sin(s / radius))) < 1e-8
    assert np.max(np.abs(y - radius * (1 - np.cos(s / radius)))) < 1e-8


@pytest.mark.parametrize("make", [
    lambda: _straight(),
    lambda: Centerline.from_segments([Arc(25.0, 2.5)]),
    lambda: Centerline.from_segments([Straight(20), Arc(30.0, 1.2), Straight(5), Arc(40.0, -2.0), Straight(10)]),
])
def test_round_trip_grid(make):
    line = make()
    s, n = np.meshgrid(np.linspace(-5.0, line.length + 5.0, 301), np.linspace(-9.0, 9.0, 13))
    x, y = line.to_cartesian(s, n)
    s2, n2 = line.to_frenet(x, y)
    assert s2.shape == s.shape
    assert np.max(np.abs(s2 - s)) < TOL
    assert np.max(np.abs(n2 - n)) < TOL


def test_closest_point_is_perpendicular_and_no_other_point_is_closer():
    line = Centerline.from_segments([Straight(10), Arc(20.0, 1.5), Arc(35.0, -1.0)])
    rng = np.random.default_rng(3)
    qx, qy = line.to_cartesian(rng.uniform(0, line.length, 100), rng.uniform(-8, 8, 100))
    qx = qx + rng.normal(0, 0.3, 100)
    qy = qy + rng.normal(0, 0.3, 100)
    s, n = line.to_frenet(qx, qy)
    dense = np.linspace(-1, line.length + 1, 40001)
    dx, dy = line.position(dense)
    brute = np.min(np.hypot(dx[None, :] - qx[:, None], dy[None, :] - qy[:, None]), axis=1)
    assert np.all(np.abs(n) <= brute + 1e-9)
    far = brute > 0.1  # 2.5 mm sampling resolves the distance to 1e-5 m away from the curve itself
    assert np.max(np.abs(np.abs(n) - brute)[far]) < 1e-5


def test_beyond_the_ends_extends_along_the_end_tangents():
    line = Centerline.from_segments([Arc(20.0, math.pi / 2)])
    x, y = line.to_cartesian(line.length + 10.0, 0.0)
    assert (float(x), float(y)) == pytest.approx((20.0, 30.0), abs=1e-9)
    s, n = line.to_frenet(-7.0, 1.0)
    assert (float(s), float(n)) == pytest.approx((-7.0, 1.0), abs=1e-9)
    assert line.curvature(line.length + 1.0) == 0.0


def test_scalar_matches_vector_and_warm_start_tracks_a_moving_point():
    line = Centerline.from_segments([Straight(20), Arc(30.0, 1.2), Arc(40.0, -2.0)])
    s_true = np.arange(0.0, line.length, 0.01)  # 1 kHz at 10 m/s
    n_true = 1.5 * np.sin(s_true / 7.0)
    x, y = line.to_cartesian(s_true, n_true)
    index = -1
    out = []
    for xi, yi in zip(x, y):
        s, n, index = line.to_frenet_scalar(xi, yi, index)
        out.append((s, n))
    out = np.array(out)
    assert np.max(np.abs(out[:, 0] - s_true)) < TOL
    assert np.max(np.abs(out[:, 1] - n_true)) < TOL
    a = line.arrays
    s, n, j = frenet_point(a.station, a.x, a.y, a.tangent_x, a.tangent_y, a.closed, float(x[500]), float(y[500]), 0)
    assert s == pytest.approx(s_true[500], abs=TOL) and line.station[j] <= s <= line.station[j + 1]


def test_closed_loop_wraps_stations():
    line = Centerline.from_segments([Straight(100), Arc(50, math.pi), Straight(100), Arc(50, math.pi)], closed=True)
    assert line.closed and line.length == pytest.approx(200 + 100 * math.pi)
    x0, y0 = line.to_cartesian(0.0, 2.0)
    x1, y1 = line.to_cartesian(line.length, 2.0)
    assert (float(x0), float(y0)) == pytest.approx((float(x1), float(y1)), abs=1e-9)
    s, n = line.to_frenet(*line.to_cartesian(np.array([-1.0, 5.0, line.length + 3.0]), np.array([1.0, -2.0, 3.0])))
    assert np.allclose(s, [line.length - 1.0, 5.0, 3.0], atol=TOL)
    assert np.allclose(n, [1.0, -2.0, 3.0], atol=TOL)
    # the scalar search walks across the seam
    s_prev, _, idx = line.to_frenet_scalar(*[float(v) for v in line.to_cartesian(line.length - 0.05, 0.5)])
    s_next, n_next, _ = line.to_frenet_scalar(*[float(v) for v in line.to_cartesian(0.05, 0.5)], idx)
    assert s_prev == pytest.approx(line.length - 0.05, abs=TOL) and s_next == pytest.approx(0.05, abs=TOL)


def test_loop_that_does_not_close_is_refused():
    with pytest.raises(InputError, match="does not close"):
        Centerline.from_segments([Straight(100), Arc(50, math.pi), Straight(99)], closed=True)


def test_from_points_on_a_circle_recovers_radius_and_length():
    t = np.linspace(0, 2 * np.pi, 73)[:-1]
    line = Centerline.from_points(40 * np.cos(t), 40 * np.sin(t), closed=True)
    assert line.length == pytest.approx(2 * np.pi * 40, rel=1e-5)
    assert np.allclose(line.interval_curvature, 1 / 40, rtol=1e-3)
    s, n = line.to_frenet([0.0, 45.0], [0.0, 0.0])
    assert np.allclose(n, [40.0, -5.0], atol=1e-3)  # the center is to the left of a left loop


def test_from_points_passes_through_the_points():
    x = np.array([0.0, 10.0, 25.0, 30.0, 50.0])
    y = np.array([0.0, 2.0, -1.0, 4.0, 4.0])
    line = Centerline.from_points(x, y)
    s, n = line.to_frenet(x, y)
    assert np.max(np.abs(n)) < 1e-4
    assert np.all(np.diff(s) > 0)


def test_offset_curve_of_an_arc_has_the_offset_radius():
    line = Centerline.from_segments([Straight(10), Arc(30.0, 1.0)])
    inner = line.offset(2.0)  # left, towards the center of the left turn
    assert inner.length == pytest.approx(10 + 28.0, rel=1e-12)
    assert inner.curvature(20.0) == pytest.approx(1 / 28.0)
    x, y = inner.position(inner.station)
    s, n = line.to_frenet(x, y)
    assert np.allclose(n, 2.0, atol=1e-8)
    with pytest.raises(InputError, match="center of curvature"):
        line.offset(31.0)


def test_immutable():
    line = _straight()
    with pytest.raises(AttributeError):
        line.closed = True
    with pytest.raises(ValueError):
        line.x[0] = 1.0


def test_turn_counting():
    segs = [Straight(10), Arc(30, 1.0), Arc(60, 0.5), Straight(5), Arc(30, -1.0), Arc(30, 0.05), Arc(30, 1.0)]
    line = Centerline.from_segments(segs)
    # the compound left curve is one turn, the 3 deg wiggle is below min_angle
    assert count_turns(line) == (2, 1)
    found = turns(line)
    assert found[0].angle == pytest.approx(1.5) and found[0].direction == "left"
    assert found[0].start_station == pytest.approx(10.0) and found[0].end_station == pytest.approx(10 + 30 + 30)


@pytest.mark.parametrize("bad, match", [
    (lambda: Centerline.from_points([0, 1, 1, 2], [0, 0, 0, 0]), "coincide"),
    (lambda: Centerline.from_points([0.0], [0.0]), "at least 2"),
    (lambda: Centerline.from_points([0, np.nan], [0, 1]), "finite"),
    (lambda: Arc(-3.0, 1.0), "radius must be > 0"),
    (lambda: Arc(3.0, 0.0), "non-zero"),
    (lambda: Straight(0.0), "length must be > 0"),
    (lambda: Centerline.from_segments([]), "at least one segment"),
    (lambda: _straight().to_frenet([np.inf], [0.0]), "x must be finite"),
])
def test_bad_input_names_the_argument(bad, match):
    with pytest.raises(InputError, match=match):
        bad()


_LINE = Centerline.from_segments([Straight(15), Arc(35.0, 1.3), Straight(10), Arc(45.0, -2.2), Straight(15)])


@settings(max_examples=200, deadline=None)
@given(st.floats(-10.0, _LINE.length + 10.0), st.floats(-15.0, 15.0))
def test_round_trip_property(s, n):
    x, y = _LINE.to_cartesian(s, n)
    s2, n2 = _LINE.to_frenet(x, y)
    assert float(s2) == pytest.approx(s, abs=TOL)
    assert float(n2) == pytest.approx(n, abs=TOL)


def test_turn_across_the_start_of_a_loop_counts_once():
    q = math.pi / 2
    segs = [Arc(30, q / 2)] + [Straight(100), Arc(30, q)] * 3 + [Straight(100), Arc(30, q / 2)]
    loop = Centerline.from_segments(segs, closed=True)
    found = turns(loop)
    assert count_turns(loop) == (4, 0)
    assert sorted(t.angle for t in found) == pytest.approx([q] * 4)


@pytest.mark.parametrize("make", [
    lambda: Centerline.from_segments([Straight(20), Arc(30.0, 1.2), Straight(5), Arc(12.0, -2.0), Straight(10)]),
    lambda: Centerline.from_segments([Straight(100), Arc(50, math.pi), Straight(100), Arc(50, math.pi)], closed=True),
    lambda: Centerline.from_points(50 * np.cos(np.linspace(0, 5, 30)), 35 * np.sin(np.linspace(0, 5, 30))),
])
def test_scalar_queries_give_the_very_numbers_of_the_array_queries(make):
    # the per-tick fast paths (bisect, floats, one compiled point) against the array paths, bit for
    # bit, inside, on every vertex, at the ends, beyond them and (closed) across the seam
    line = make()
    rng = np.random.default_rng(7)
    s = np.concatenate([rng.uniform(-30.0, line.length + 30.0, 3000), line.station,
                        [0.0, -0.0, line.length, -1e-12, line.length + 1e-12, 2.5 * line.length]])
    n = rng.uniform(-6.0, 6.0, s.size)
    heading, curvature = line.heading(s), line.curvature(s)
    x, y = line.to_cartesian(s, n)
    for k, (sk, nk) in enumerate(zip(s.tolist(), n.tolist())):
        assert line.heading_at(sk) == heading[k], sk
        assert line.curvature_at(sk) == curvature[k], sk
        assert line.to_cartesian_point(sk, nk) == (x[k], y[k]), sk
    assert isinstance(line.heading_at(1.0), float) and isinstance(line.to_cartesian_point(1.0, 0.0)[0], float)


def test_a_point_off_an_arc_lies_on_the_concentric_circle():
    # closed form: offset n to the left of a left arc of radius R lies at R - n from its centre
    radius = 30.0
    line = Centerline.from_segments([Arc(radius, 1.0)])
    for s, n in ((3.0, 2.0), (17.5, -4.0), (29.0, 0.5)):
        x, y = line.to_cartesian_point(s, n)
        assert math.hypot(x, y - radius) == pytest.approx(radius - n, abs=1e-8)
        assert line.heading_at(s) == pytest.approx(s / radius, abs=1e-12)
        assert line.curvature_at(s) == pytest.approx(1.0 / radius, rel=1e-12)


@pytest.mark.parametrize("query", ["heading_at", "curvature_at"])
def test_scalar_queries_refuse_a_station_that_is_not_finite(query):
    with pytest.raises(InputError, match="station must be finite"):
        getattr(_straight(), query)(float("nan"))
    with pytest.raises(InputError, match="lateral_offset must be finite"):
        _straight().to_cartesian_point(1.0, float("inf"))
