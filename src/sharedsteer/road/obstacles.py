"""Obstacles, their boundaries expanded by the ego vehicle, and collision checks.

Chapter 2 uses cylinders of 2 m diameter on the centerline (spec 2.2.2): :class:`CircleObstacle`.
Chapter 3 draws pedestrians, deer and vehicles as ellipses (spec 3.2.7, Fig. 3.6, Fig. 3.8):
:class:`EllipseObstacle` with one semi-axis along its heading and one across it.

The ego vehicle's footprint is a rectangle ``vehicle_length`` x ``vehicle_width`` (m) centred on
the point ``(x, y)`` moved ``center_ahead`` m forward along the heading (use it when the trajectory
is that of the center of gravity and the body center lies ahead of or behind it).

Three questions, three functions:

* :func:`collides` - does the footprint at each trajectory sample overlap the obstacle? Exact for
  the rotated rectangle against a circle or an ellipse: an affine map takes the obstacle to the
  unit disk and the rectangle to a parallelogram, and the two intersect exactly when the
  parallelogram contains the origin or one of its edges comes within distance 1 of it.
  Touching counts as a hit.
* :func:`clearance` - the signed distance between footprint and obstacle (m): the gap when apart,
  minus the penetration depth (the shortest translation that separates them) when they overlap.
  For convex shapes both are ``-min over unit u of (h_A(u) + h_B(-u))`` with the support
  functions ``h``; the 1-D minimum over the direction is found on a 2 deg grid whose four lowest
  local minima are refined by golden section to 1e-10 rad. Closed form for circles.
* :func:`expanded` - an obstacle whose boundary the *reference point* must not cross, as the spec's
  metric (3.2.7: "an elliptical boundary ... expanded ... to account for the dimension of the ego
  vehicle") and the NMPC constraint (eq. 2.2: radius plus a safety margin) use. It cannot be exact
  for every heading with an ellipse, so the method is a choice:

  ``"any_heading"`` (default, conservative)
      Grow by the footprint's circumscribed radius ``rho = sqrt(L^2 + W^2)/2``. For a circle the
      result, radius ``r + rho``, is exactly the set of reference points for which *some* heading
      collides. For an ellipse the Minkowski sum with the disk of radius ``rho`` is not an ellipse
      and is *not* inside the ellipse with semi-axes ``(a + rho, b + rho)`` (it pokes out by up to
      22 % in the normalised radius for elongated ellipses, checked numerically), so we return the
      outer ellipse of the sum of two ellipses, ``Q = (1 + 1/p) Q1 + (1 + p) Q2`` with the
      trace-minimising ``p = sqrt(tr Q1 / tr Q2)`` (Kurzhanski & Valyi), which contains it and
      reduces to ``r + rho`` for a circle.
  ``"aligned"`` (conservative for a vehicle parallel to the obstacle's along axis)
      The rectangle lies inside the ellipse with semi-axes ``(L, W)/sqrt(2)``; the outer ellipse of
      the sum as above.
  ``"semi_axes"`` (what Fig. 3.6 draws; not conservative)
      Semi-axes ``(a + L/2, b + W/2)``: exact at the four ends of the axes for an aligned vehicle,
      but it misses the footprint's corners (a point obstacle would need ``sqrt(2)`` times more).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from sharedsteer.errors import InputError, require_finite, require_in, require_positive
from sharedsteer.road.centerline import Centerline

__all__ = ["CircleObstacle", "EllipseObstacle", "boundary", "circumscribed", "clearance", "collides", "expanded",
           "inside", "place_circle", "place_ellipse", "EXPANSION_METHODS"]

EXPANSION_METHODS = ("any_heading", "aligned", "semi_axes")


@dataclass(frozen=True)
class CircleObstacle:
    """A circular obstacle (a cylinder seen from above): center ``(x, y)`` (m), ``radius`` (m).

    Parameters
    ----------
    x, y : float
        Center in the global frame (m).
    radius : float
        Radius (m), > 0.

    Raises
    ------
    InputError
        If a coordinate is not finite or the radius not > 0.

    Examples
    --------
    >>> CircleObstacle(10.0, 0.0, 1.0)   # a Chapter 2 cylinder of 2 m diameter
    CircleObstacle(x=10.0, y=0.0, radius=1.0)
    """

    x: float
    y: float
    radius: float

    def __post_init__(self):
        require_finite("CircleObstacle.x", self.x)
        require_finite("CircleObstacle.y", self.y)
        require_positive("CircleObstacle.radius", self.radius, "m")


@dataclass(frozen=True)
class EllipseObstacle:
    """An elliptical obstacle: center ``(x, y)`` (m), semi-axes (m) along and across ``heading`` (rad).

    Parameters
    ----------
    x, y : float
        Center in the global frame (m).
    semi_axis_along, semi_axis_across : float
        Semi-axes (m), > 0, along and across ``heading``.
    heading : float
        Direction of the along axis (rad) from X, counter-clockwise; default 0.

    Raises
    ------
    InputError
        If a value is not finite or a semi-axis not > 0.

    Examples
    --------
    >>> e = EllipseObstacle(0.0, 0.0, 2.0, 1.0)
    >>> inside(e, [1.9, 0.0], [0.0, 1.1]).tolist()
    [True, False]
    """

    x: float
    y: float
    semi_axis_along: float
    semi_axis_across: float
    heading: float = 0.0

    def __post_init__(self):
        for name in ("x", "y", "heading"):
            require_finite(f"EllipseObstacle.{name}", getattr(self, name))
        require_positive("EllipseObstacle.semi_axis_along", self.semi_axis_along, "m")
        require_positive("EllipseObstacle.semi_axis_across", self.semi_axis_across, "m")


Obstacle = CircleObstacle | EllipseObstacle


def _geometry(obstacle):
    """``(x, y, a, b, heading)`` of either kind."""
    if isinstance(obstacle, CircleObstacle):
        return obstacle.x, obstacle.y, obstacle.radius, obstacle.radius, 0.0
    if isinstance(obstacle, EllipseObstacle):
        return obstacle.x, obstacle.y, obstacle.semi_axis_along, obstacle.semi_axis_across, obstacle.heading
    raise InputError(f"obstacle must be a CircleObstacle or EllipseObstacle, got {type(obstacle).__name__}")


def _footprint(vehicle_length, vehicle_width):
    require_positive("vehicle_length", vehicle_length, "m")
    require_positive("vehicle_width", vehicle_width, "m")
    return 0.5 * float(vehicle_length), 0.5 * float(vehicle_width)


def _poses(x, y, heading, center_ahead):
    for name, v in (("x", x), ("y", y), ("heading", heading), ("center_ahead", center_ahead)):
        require_finite(name, v)
    xa, ya, ha = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                                     np.asarray(heading, dtype=float))
    c, s = np.cos(ha), np.sin(ha)
    return xa + center_ahead * c, ya + center_ahead * s, c, s


def inside(obstacle: Obstacle, x, y):
    """True where the point ``(x, y)`` (m) is inside or on the obstacle boundary.

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle
        The obstacle.
    x, y : array_like
        Points in the global frame (m), broadcastable.

    Returns
    -------
    numpy.ndarray of bool
        The broadcast shape of ``x, y``.

    Examples
    --------
    >>> inside(CircleObstacle(10.0, 0.0, 1.0), [10.5, 12.0], [0.0, 0.0]).tolist()
    [True, False]
    """
    ox, oy, a, b, h = _geometry(obstacle)
    dx = np.asarray(x, dtype=float) - ox
    dy = np.asarray(y, dtype=float) - oy
    c, s = math.cos(h), math.sin(h)
    u = (c * dx + s * dy) / a
    v = (-s * dx + c * dy) / b
    return u * u + v * v <= 1.0


def collides(obstacle: Obstacle, x, y, heading, vehicle_length: float, vehicle_width: float, *,
             center_ahead: float = 0.0):
    """Whether the vehicle footprint overlaps the obstacle at each sample (exact; touching is a hit).

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle
    x, y : array_like
        Reference point of the vehicle (m, global frame), any broadcastable shapes.
    heading : array_like
        Vehicle heading (rad).
    vehicle_length, vehicle_width : float
        Footprint (m).
    center_ahead : float
        Distance (m) from the reference point forward to the footprint center.

    Returns
    -------
    numpy.ndarray of bool
        The broadcast shape of ``x, y, heading``.

    Examples
    --------
    >>> c = CircleObstacle(10.0, 0.0, 1.0)
    >>> collides(c, [0.0, 8.0], [0.0, 0.0], 0.0, 4.0, 2.0).tolist()   # 4 m x 2 m car: the front touches at 9 m
    [False, True]
    """
    hl, hw = _footprint(vehicle_length, vehicle_width)
    cx, cy, c, s = _poses(x, y, heading, center_ahead)
    ox, oy, a, b, h = _geometry(obstacle)
    co, so = math.cos(h), math.sin(h)
    # corners in order around the rectangle, then into the frame where the obstacle is the unit disk
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    px = cx[..., None] + signs[:, 0] * hl * c[..., None] - signs[:, 1] * hw * s[..., None] - ox
    py = cy[..., None] + signs[:, 0] * hl * s[..., None] + signs[:, 1] * hw * c[..., None] - oy
    u = (co * px + so * py) / a
    v = (-so * px + co * py) / b
    u2 = np.roll(u, -1, axis=-1)
    v2 = np.roll(v, -1, axis=-1)
    eu, ev = u2 - u, v2 - v
    cross = eu * (-v) - ev * (-u)  # edge x (origin - vertex)
    origin_inside = np.all(cross >= 0, axis=-1) | np.all(cross <= 0, axis=-1)
    t = np.clip(-(u * eu + v * ev) / (eu * eu + ev * ev), 0.0, 1.0)
    d2 = (u + t * eu) ** 2 + (v + t * ev) ** 2
    return origin_inside | np.any(d2 <= 1.0, axis=-1)


_GRID_SIZE = 180  # 2 deg: the direction grid of the support-function minimum (module docstring)
_GOLDEN_PASSES = 45  # bracket 2 * step * 0.618**45 < 1e-10 rad; one new evaluation per pass
_REFINED_MINIMA = 4  # overlapping shapes give one local minimum per flat side of the difference set


@numba.njit(cache=True)
def _support_sum(theta, dx, dy, c, s, hl, hw, e11, e12, e22):
    ux, uy = math.cos(theta), math.sin(theta)
    return (ux * dx + uy * dy + hl * abs(ux * c + uy * s) + hw * abs(-ux * s + uy * c)
            + math.sqrt(e11 * ux * ux + 2 * e12 * ux * uy + e22 * uy * uy))


@numba.njit(cache=True)
def _ellipse_clearance_point(dx, dy, c, s, hl, hw, e11, e12, e22):
    """:func:`clearance` of one pose against an ellipse, compiled: the same grid, the same four
    lowest local minima and the same golden-section passes as the array path (the world's hit
    test calls it every control step)."""
    n = _GRID_SIZE
    step = 2.0 * math.pi / n
    f = np.empty(n)
    for i in range(n):
        f[i] = _support_sum(i * step, dx, dy, c, s, hl, hw, e11, e12, e22)
    fmin = f.min()
    # the four lowest local minima of the grid (a local minimum is <= both neighbours, cyclically)
    local = np.full(n, np.inf)
    for i in range(n):
        if f[i] <= f[i - 1] and f[i] <= f[(i + 1) % n]:
            local[i] = f[i]
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    for best in np.argsort(local)[:_REFINED_MINIMA]:
        if local[best] == np.inf:
            break
        lo, hi = best * step - step, best * step + step
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1 = _support_sum(x1, dx, dy, c, s, hl, hw, e11, e12, e22)
        f2 = _support_sum(x2, dx, dy, c, s, hl, hw, e11, e12, e22)
        for _ in range(_GOLDEN_PASSES):
            if f1 < f2:  # the minimum lies in [lo, x2]
                hi = x2
                x2, f2 = x1, f1
                x1 = hi - g * (hi - lo)
                f1 = _support_sum(x1, dx, dy, c, s, hl, hw, e11, e12, e22)
            else:
                lo = x1
                x1, f1 = x2, f2
                x2 = lo + g * (hi - lo)
                f2 = _support_sum(x2, dx, dy, c, s, hl, hw, e11, e12, e22)
        fmin = min(fmin, f1, f2)
    return -fmin


def clearance(obstacle: Obstacle, x, y, heading, vehicle_length: float, vehicle_width: float, *,
              center_ahead: float = 0.0):
    """Signed distance (m) between the vehicle footprint and the obstacle at each sample.

    Positive: the gap between them; negative: minus the penetration depth (the shortest
    translation that separates them); zero when touching.

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle
        The obstacle.
    x, y : array_like
        Reference point of the vehicle (m, global frame), any broadcastable shapes.
    heading : array_like
        Vehicle heading (rad).
    vehicle_length, vehicle_width : float
        Footprint (m).
    center_ahead : float
        Distance (m) from the reference point forward to the footprint center.

    Returns
    -------
    numpy.ndarray of float
        The broadcast shape of ``x, y, heading``.

    Examples
    --------
    >>> clearance(CircleObstacle(10.0, 0.0, 1.0), [0.0], [0.0], 0.0, 4.0, 2.0).tolist()   # 10 - 2 - 1 m
    [7.0]
    >>> float(clearance(EllipseObstacle(0.0, 0.0, 2.0, 1.0), 10.0, 0.0, 0.0, 4.0, 2.0))   # 10 - 2 - 2 m
    6.0
    """
    hl, hw = _footprint(vehicle_length, vehicle_width)
    cx, cy, c, s = _poses(x, y, heading, center_ahead)
    ox, oy, a, b, h = _geometry(obstacle)
    if isinstance(obstacle, CircleObstacle):
        # signed distance from the circle center to the rectangle, minus the radius
        dx, dy = ox - cx, oy - cy
        qx = np.abs(c * dx + s * dy) - hl
        qy = np.abs(-s * dx + c * dy) - hw
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        return outside + np.minimum(np.maximum(qx, qy), 0.0) - obstacle.radius
    co, so = math.cos(h), math.sin(h)
    e11 = a * a * co * co + b * b * so * so  # E = R diag(a^2, b^2) R^T
    e12 = (a * a - b * b) * co * so
    e22 = a * a * so * so + b * b * co * co
    if cx.ndim == 0:  # one pose (the world's hit test, every step): the compiled kernel
        return np.asarray(_ellipse_clearance_point(float(cx - ox), float(cy - oy), float(c), float(s),
                                                   hl, hw, e11, e12, e22))
    dx = (cx - ox)[..., None]
    dy = (cy - oy)[..., None]
    cc, ss = c[..., None], s[..., None]

    def support_sum(theta):
        ux, uy = np.cos(theta), np.sin(theta)
        return (ux * dx + uy * dy + hl * np.abs(ux * cc + uy * ss) + hw * np.abs(-ux * ss + uy * cc)
                + np.sqrt(e11 * ux * ux + 2 * e12 * ux * uy + e22 * uy * uy))

    grid = np.linspace(0.0, 2 * np.pi, _GRID_SIZE, endpoint=False)
    step = grid[1] - grid[0]
    f = support_sum(grid)
    # Overlapping shapes give one local minimum per flat side of the difference set (a kink of f),
    # so refine the four lowest local minima of the grid, not only the lowest grid value.
    local = (f <= np.roll(f, 1, axis=-1)) & (f <= np.roll(f, -1, axis=-1))
    order = np.argsort(np.where(local, f, np.inf), axis=-1)[..., :_REFINED_MINIMA]
    best = grid[order]
    lo, hi = best - step, best + step
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = support_sum(x1), support_sum(x2)
    for _ in range(_GOLDEN_PASSES):
        left = f1 < f2  # the minimum lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x_new = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        f_new = support_sum(x_new)
        x1, f1, x2, f2 = (np.where(left, x_new, x2), np.where(left, f_new, f2),
                          np.where(left, x1, x_new), np.where(left, f1, f_new))
    fmin = np.minimum(np.min(np.minimum(f1, f2), axis=-1), np.min(f, axis=-1))
    return -fmin


def expanded(obstacle: Obstacle, vehicle_length: float, vehicle_width: float, *,
             method: str = "any_heading", heading: float | None = None) -> Obstacle:
    """The obstacle boundary expanded by the ego footprint, for checks on the reference point.

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle
    vehicle_length, vehicle_width : float
        Footprint (m).
    method : {"any_heading", "aligned", "semi_axes"}
        See the module docstring; ``"any_heading"`` is exact for circles and conservative for
        ellipses, ``"semi_axes"`` is the spec figure's approximation.
    heading : float, optional
        Direction (rad) the vehicle is assumed parallel to for ``"aligned"`` and ``"semi_axes"``
        on a circle (which has no axes of its own); ignored otherwise.

    Returns
    -------
    CircleObstacle or EllipseObstacle
        A circle for a circle with ``"any_heading"``, otherwise an ellipse.

    Raises
    ------
    InputError
        For an unknown method, a bad footprint, or an obstacle of another type.

    Examples
    --------
    >>> round(expanded(CircleObstacle(10.0, 0.0, 1.0), 4.0, 2.0).radius, 4)   # 1 + sqrt(4^2 + 2^2)/2 m
    3.2361
    >>> expanded(EllipseObstacle(0.0, 0.0, 2.0, 1.0), 4.0, 2.0, method="semi_axes")
    EllipseObstacle(x=0.0, y=0.0, semi_axis_along=4.0, semi_axis_across=2.0, heading=0.0)
    """
    require_in("expansion method", method, EXPANSION_METHODS)
    hl, hw = _footprint(vehicle_length, vehicle_width)
    ox, oy, a, b, h = _geometry(obstacle)
    if method == "any_heading":
        rho = math.hypot(hl, hw)
        if isinstance(obstacle, CircleObstacle):
            return CircleObstacle(ox, oy, obstacle.radius + rho)
        big_a, big_b = _outer_sum(a, b, rho, rho)
        return EllipseObstacle(ox, oy, big_a, big_b, h)
    if isinstance(obstacle, CircleObstacle):
        if heading is None:
            raise InputError(f"expanded(method={method!r}) of a circle needs heading= (rad), the "
                             f"direction the vehicle is parallel to; or use method='any_heading'")
        require_finite("heading", heading)
        h = float(heading)
    if method == "semi_axes":
        return EllipseObstacle(ox, oy, a + hl, b + hw, h)
    big_a, big_b = _outer_sum(a, b, math.sqrt(2.0) * hl, math.sqrt(2.0) * hw)
    return EllipseObstacle(ox, oy, big_a, big_b, h)


def circumscribed(obstacle: Obstacle) -> Obstacle:
    """The ellipse that circumscribes an obstacle's rectangular footprint (spec 3.2.7, Fig. 3.6).

    3.2.7: "an elliptical boundary was constructed around the obstacle ... The actual obstacle
    boundary circumscribed the obstacle". An :class:`EllipseObstacle` here stands for a body of
    extents ``2a x 2b`` along and across its heading (a pedestrian, a deer, a car); the ellipse
    with the same axes through the four corners ``(+-a, +-b)`` satisfies
    ``(a/A)^2 + (b/B)^2 = 1`` with ``A/B = a/b``, so ``A = sqrt(2) a`` and ``B = sqrt(2) b`` (it is
    also the smallest-area ellipse around the rectangle). A circle stands for a round body (the
    Chapter 2 cylinders) and circumscribes itself.

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle

    Returns
    -------
    CircleObstacle or EllipseObstacle
        The same circle, or the ellipse with semi-axes ``sqrt(2)`` times longer.

    Raises
    ------
    InputError
        For an obstacle of another type.

    Examples
    --------
    >>> e = circumscribed(EllipseObstacle(0.0, 0.0, 0.95, 2.4))   # a 1.9 m x 4.8 m car across the road
    >>> round(e.semi_axis_along, 3), round(e.semi_axis_across, 3)
    (1.344, 3.394)
    >>> bool(inside(e, [0.95 * 0.999], [2.4 * 0.999])[0])   # its corners lie on the boundary
    True
    """
    if isinstance(obstacle, CircleObstacle):
        return obstacle
    if isinstance(obstacle, EllipseObstacle):
        k = math.sqrt(2.0)
        return EllipseObstacle(obstacle.x, obstacle.y, k * obstacle.semi_axis_along, k * obstacle.semi_axis_across,
                               obstacle.heading)
    raise InputError(f"obstacle must be a CircleObstacle or an EllipseObstacle, got {type(obstacle).__name__}")


def _outer_sum(a1, b1, a2, b2):
    """Semi-axes of an ellipse containing the Minkowski sum of two coaxial ellipses."""
    p = math.sqrt((a1 * a1 + b1 * b1) / (a2 * a2 + b2 * b2))
    return (math.sqrt((1 + 1 / p) * a1 * a1 + (1 + p) * a2 * a2),
            math.sqrt((1 + 1 / p) * b1 * b1 + (1 + p) * b2 * b2))


def boundary(obstacle: Obstacle, count: int = 72):
    """``(x, y)`` (m): ``count`` points on the obstacle boundary, counter-clockwise (for figures).

    Parameters
    ----------
    obstacle : CircleObstacle or EllipseObstacle
        The obstacle.
    count : int
        Number of points, >= 3; default 72.

    Returns
    -------
    x, y : numpy.ndarray, shape (count,)
        The points (m).

    Raises
    ------
    InputError
        If ``count < 3``.

    Examples
    --------
    >>> x, y = boundary(CircleObstacle(10.0, 0.0, 1.0), 4)
    >>> x.round(6).tolist(), y.round(6).tolist()
    ([11.0, 10.0, 9.0, 10.0], [0.0, 1.0, 0.0, -1.0])
    """
    if int(count) < 3:
        raise InputError(f"boundary count must be >= 3 points, got {count!r}")
    ox, oy, a, b, h = _geometry(obstacle)
    t = np.linspace(0.0, 2 * np.pi, int(count), endpoint=False)
    u, v = a * np.cos(t), b * np.sin(t)
    return ox + u * math.cos(h) - v * math.sin(h), oy + u * math.sin(h) + v * math.cos(h)


def place_circle(centerline: Centerline, station: float, lateral_offset: float, radius: float) -> CircleObstacle:
    """A circular obstacle centred at Frenet ``(station, lateral_offset)`` (m) of ``centerline``.

    Parameters
    ----------
    centerline : Centerline
        The road's reference line.
    station, lateral_offset : float
        Frenet coordinates of the center (m; offset positive to the left).
    radius : float
        Radius (m).

    Returns
    -------
    CircleObstacle
        The obstacle in the global frame.

    Examples
    --------
    >>> from sharedsteer.road.centerline import Centerline, Straight
    >>> place_circle(Centerline.from_segments([Straight(100.0)]), 50.0, 1.0, 1.0)
    CircleObstacle(x=50.0, y=1.0, radius=1.0)
    """
    x, y = centerline.to_cartesian(station, lateral_offset)
    return CircleObstacle(float(x), float(y), radius)


def place_ellipse(centerline: Centerline, station: float, lateral_offset: float, semi_axis_along: float,
                  semi_axis_across: float, relative_heading: float = 0.0) -> EllipseObstacle:
    """An elliptical obstacle at Frenet ``(station, lateral_offset)``, axes turned ``relative_heading``
    (rad) from the road direction (0: ``semi_axis_along`` along the road).

    Parameters
    ----------
    centerline : Centerline
        The road's reference line.
    station, lateral_offset : float
        Frenet coordinates of the center (m; offset positive to the left).
    semi_axis_along, semi_axis_across : float
        Semi-axes (m).
    relative_heading : float
        Turn of the axes from the road direction (rad); default 0.

    Returns
    -------
    EllipseObstacle
        The obstacle in the global frame.

    Examples
    --------
    >>> from sharedsteer.road.centerline import Centerline, Straight
    >>> place_ellipse(Centerline.from_segments([Straight(100.0)]), 50.0, -1.0, 2.0, 0.5)
    EllipseObstacle(x=50.0, y=-1.0, semi_axis_along=2.0, semi_axis_across=0.5, heading=0.0)
    """
    require_finite("relative_heading", relative_heading)
    x, y = centerline.to_cartesian(station, lateral_offset)
    h = float(centerline.heading(station)) + float(relative_heading)
    return EllipseObstacle(float(x), float(y), semi_axis_along, semi_axis_across, h)
