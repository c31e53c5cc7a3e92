"""Obstacles: exact footprint collision, signed clearance, expanded boundaries (spec 2.2.2, 3.2.7)."""

import math

import numpy as np
import pytest

from sharedsteer.errors import InputError
from sharedsteer.road.centerline import Arc, Centerline, Straight
from sharedsteer.road.obstacles import (CircleObstacle, EllipseObstacle, boundary, clearance, collides, expanded,
                                        inside, place_circle, place_ellipse)

L, W = 4.0, 2.0  # footprint (m)
EPS = 1e-6


@pytest.mark.parametrize("heading, reach", [(0.0, 1.0 + L / 2), (math.pi / 2, 1.0 + W / 2), (math.pi, 1.0 + L / 2)])
def test_circle_hit_just_inside_and_outside(heading, reach):
    cyl = CircleObstacle(0.0, 0.0, 1.0)  # Chapter 2: 2 m diameter
    x = np.array([reach - EPS, reach + EPS])
    assert collides(cyl, x, 0.0, heading, L, W).tolist() == [True, False]
    assert clearance(cyl, x, 0.0, heading, L, W) == pytest.approx([-EPS, EPS], abs=1e-9)


def test_circle_against_the_footprint_corner():
    cyl = CircleObstacle(0.0, 0.0, 1.0)
    # vehicle heading +x with its front-left corner pointing at the circle center along the diagonal
    rho = math.hypot(L / 2, W / 2)
    ux, uy = -(L / 2) / rho, -(W / 2) / rho  # from the corner towards the center of the footprint
    for d, expect in ((rho + 1.0 - EPS, True), (rho + 1.0 + EPS, False)):
        assert bool(collides(cyl, d * -ux, d * -uy, 0.0, L, W)) is expect
    # and the reference point may sit behind the footprint center
    assert bool(collides(cyl, 1.0 + L / 2 + 1.5 - EPS, 0.0, 0.0, L, W, center_ahead=-1.5))
    assert not bool(collides(cyl, 1.0 + L / 2 + 1.5 + EPS, 0.0, 0.0, L, W, center_ahead=-1.5))


@pytest.mark.parametrize("obstacle_heading", [0.0, 0.7, -2.0])
def test_rotated_ellipse_hits_at_the_ends_of_its_axes(obstacle_heading):
    a, b = 3.0, 1.0
    e = EllipseObstacle(10.0, -4.0, a, b, obstacle_heading)
    c, s = math.cos(obstacle_heading), math.sin(obstacle_heading)
    # a vehicle parallel to the along axis approaching its end, and one beside it
    for (along, across), heading, reach in (((1, 0), obstacle_heading, a + L / 2),
                                            ((0, 1), obstacle_heading, b + W / 2)):
        for d, expect in ((reach - EPS, True), (reach + EPS, False)):
            x = 10.0 + d * (along * c - across * s)
            y = -4.0 + d * (along * s + across * c)
            assert bool(collides(e, x, y, heading, L, W)) is expect
            assert float(clearance(e, x, y, heading, L, W)) == pytest.approx(-EPS if expect else EPS, abs=1e-8)


def test_ellipse_clearance_equals_circle_closed_form_for_equal_axes(rng):
    x, y, h = rng.uniform(-6, 6, 3000), rng.uniform(-6, 6, 3000), rng.uniform(-4, 4, 3000)
    circle = clearance(CircleObstacle(0.5, -0.5, 1.3), x, y, h, L, W)
    ellipse = clearance(EllipseObstacle(0.5, -0.5, 1.3, 1.3, 0.9), x, y, h, L, W)
    assert np.max(np.abs(circle - ellipse)) < 1e-9


def test_clearance_sign_agrees_with_collides_and_gap_with_brute_force(rng):
    e = EllipseObstacle(1.0, 2.0, 3.0, 0.7, 0.8)
    x, y, h = rng.uniform(-6, 8, 4000), rng.uniform(-5, 9, 4000), rng.uniform(-4, 4, 4000)
    gap = clearance(e, x, y, h, L, W)
    hit = collides(e, x, y, h, L, W)
    clear = np.abs(gap) > 1e-9
    assert np.array_equal(hit[clear], gap[clear] < 0)
    # separated: the gap equals the distance between densely sampled boundaries
    ex, ey = boundary(e, 1500)
    for k in np.flatnonzero(gap > 0.2)[:8]:
        c, s = math.cos(h[k]), math.sin(h[k])
        t = np.linspace(-1, 1, 401)
        edges = [(t * L / 2, np.full_like(t, W / 2)), (t * L / 2, np.full_like(t, -W / 2)),
                 (np.full_like(t, L / 2), t * W / 2), (np.full_like(t, -L / 2), t * W / 2)]
        fx = np.concatenate([x[k] + u * c - v * s for u, v in edges])
        fy = np.concatenate([y[k] + u * s + v * c for u, v in edges])
        brute = np.min(np.hypot(fx[:, None] - ex[None, :], fy[:, None] - ey[None, :]))
        assert gap[k] <= brute + 1e-9 and brute - gap[k] < 5e-3



def test_one_pose_clearance_kernel_agrees_with_the_array_path(rng):
    # the world's hit test calls clearance with one pose per step (the compiled kernel); the
    # metrics call it on whole trajectories (numpy): two implementations of one minimisation
    for _ in range(400):
        e = EllipseObstacle(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.1, 3.0),
                            rng.uniform(0.1, 3.0), rng.uniform(-3.2, 3.2))
        x, y, h = rng.uniform(-7, 7), rng.uniform(-7, 7), rng.uniform(-3.2, 3.2)
        one = clearance(e, x, y, h, L, W, center_ahead=0.3)
        assert one.shape == ()
        assert float(one) == pytest.approx(float(clearance(e, [x], [y], [h], L, W, center_ahead=0.3)[0]), abs=1e-9)

def test_expanded_circle_any_heading_is_exact():
    cyl = CircleObstacle(2.0, 3.0, 1.0)
    grown = expanded(cyl, L, W)
    assert isinstance(grown, CircleObstacle)
    assert grown.radius == pytest.approx(1.0 + math.hypot(L / 2, W / 2))
    # some heading collides just inside the grown circle, none just outside
    headings = np.linspace(-np.pi, np.pi, 3601)
    for d, expect in ((grown.radius - 1e-4, True), (grown.radius + 1e-4, False)):
        px, py = 2.0 + d * math.cos(0.3), 3.0 + d * math.sin(0.3)
        assert bool(np.any(collides(cyl, px, py, headings, L, W))) is expect


def test_expanded_ellipse_any_heading_is_conservative(rng):
    e = EllipseObstacle(0.0, 0.0, 4.0, 0.6, 0.4)
    grown = expanded(e, L, W)
    x, y, h = rng.uniform(-10, 10, 20000), rng.uniform(-10, 10, 20000), rng.uniform(-4, 4, 20000)
    hit = collides(e, x, y, h, L, W)
    assert np.all(inside(grown, x[hit], y[hit]))
    # the naive (a + rho, b + rho) ellipse is not: some hits lie outside it
    rho = math.hypot(L / 2, W / 2)
    naive = EllipseObstacle(0.0, 0.0, 4.0 + rho, 0.6 + rho, 0.4)
    assert not np.all(inside(naive, x[hit], y[hit]))


def test_expanded_aligned_and_semi_axes(rng):
    e = EllipseObstacle(0.0, 0.0, 2.0, 1.0, 0.0)
    aligned = expanded(e, L, W, method="aligned")
    semi = expanded(e, L, W, method="semi_axes")
    assert (semi.semi_axis_along, semi.semi_axis_across) == (2.0 + L / 2, 1.0 + W / 2)
    x, y = rng.uniform(-8, 8, 20000), rng.uniform(-8, 8, 20000)
    hit = collides(e, x, y, 0.0, L, W)  # vehicles parallel to the along axis
    assert np.all(inside(aligned, x[hit], y[hit]))
    assert not np.all(inside(semi, x[hit], y[hit]))  # it misses the footprint corners
    with pytest.raises(InputError, match="needs heading="):
        expanded(CircleObstacle(0, 0, 1), L, W, method="semi_axes")
    with pytest.raises(InputError, match="unknown expansion method"):
        expanded(e, L, W, method="exact")


def test_placement_on_a_centerline():
    line = Centerline.from_segments([Straight(20.0), Arc(30.0, math.pi / 2)])
    cyl = place_circle(line, 20.0 + 7.5 * math.pi, 1.0, 1.0)  # half way round the arc, 1 m left
    assert (cyl.x, cyl.y) == pytest.approx((20 + 29 * math.sin(math.pi / 4), 30 - 29 * math.cos(math.pi / 4)))
    ell = place_ellipse(line, 10.0, -2.0, 0.4, 0.3, relative_heading=0.1)
    assert (ell.x, ell.y, ell.heading) == pytest.approx((10.0, -2.0, 0.1))


def test_vectorised_shapes_and_bad_input():
    cyl = CircleObstacle(0, 0, 1)
    out = collides(cyl, np.zeros((3, 4)), 0.0, np.zeros(4), L, W)
    assert out.shape == (3, 4) and out.all()
    assert clearance(cyl, np.zeros((2, 5)), 10.0, 0.0, L, W).shape == (2, 5)
    with pytest.raises(InputError, match="radius must be > 0"):
        CircleObstacle(0, 0, 0.0)
    with pytest.raises(InputError, match="vehicle_width must be > 0"):
        collides(cyl, 0, 0, 0, L, -1)
    with pytest.raises(InputError, match="heading must be finite"):
        collides(cyl, 0, 0, np.nan, L, W)


def test_the_circumscribed_ellipse_passes_through_the_corners_and_keeps_circles():
    from sharedsteer.road.obstacles import circumscribed

    car = EllipseObstacle(5.0, -2.0, 0.95, 2.4, heading=0.3)
    e = circumscribed(car)
    c, s = math.cos(0.3), math.sin(0.3)
    for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        u, v = sa * 0.95, sb * 2.4  # a corner of the 1.9 m x 4.8 m footprint, in the body frame
        x, y = 5.0 + c * u - s * v, -2.0 + s * u + c * v
        assert (u / e.semi_axis_along) ** 2 + (v / e.semi_axis_across) ** 2 == pytest.approx(1.0, abs=1e-12)
        assert inside(e, [5.0 + 0.999 * (x - 5.0)], [-2.0 + 0.999 * (y + 2.0)])[0]
    assert e.heading == car.heading and (e.x, e.y) == (car.x, car.y)
    round_body = CircleObstacle(1.0, 2.0, 1.0)
    assert circumscribed(round_body) is round_body


def test_chapter3_hits_count_near_misses_inside_the_expanded_circumscribed_ellipse():
    # 3.2.7 / Fig. 3.6: a straight pass at lateral distance y from a car standing across the
    # road (semi-extents a = 0.95 along, b = 2.4 across) is a hit iff y < sqrt(2) b + W/2
    # with the spec's boundary, but only iff y < b + W/2 when the footprints must touch
    from sharedsteer.analysis.metrics import obstacle_hit
    from sharedsteer.road.centerline import Centerline
    from sharedsteer.road.obstacles import circumscribed

    line = Centerline.from_points(np.linspace(0.0, 200.0, 41), np.zeros(41))
    car = EllipseObstacle(100.0, 0.0, 0.95, 2.4)
    length, width = 4.85, 2.1
    spec_edge, body_edge = math.sqrt(2.0) * 2.4 + width / 2, 2.4 + width / 2
    x = np.linspace(0.0, 200.0, 2001)
    for y, spec_hit, body_hit in ((spec_edge - 0.02, True, False), (spec_edge + 0.02, False, False),
                                  (body_edge - 0.02, True, True)):
        path = np.full_like(x, y)
        assert obstacle_hit(x, path, circumscribed(car), line, vehicle_length=length, vehicle_width=width,
                            expansion="semi_axes") is spec_hit
        assert obstacle_hit(x, path, car, line, vehicle_length=length, vehicle_width=width, expansion="footprint",
                            heading=np.zeros_like(x)) is body_hit
