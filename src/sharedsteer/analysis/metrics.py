"""Performance metrics of obstacle evasion, as defined in spec 2.2.5 (Fig. 2.3) and 3.2.7.

All functions are pure: arrays in SI units (m, s, rad, N m) in, numbers out. They work on
sharedsteer run logs and on plain CSV from any simulator (see ``docs/metrics.md``).

Chapter 2 (spec 2.2.5, Fig. 2.3)
    * **Obstacle Hits**: whether the trajectory intersects the obstacle boundary (expanded by the
      ego vehicle when its size is given).
    * **Points A and B**: A is where the trajectory first deviates by more than 1 m from the
      centerline before the obstacle, B where it first returns within 1 m after it. The lateral
      deviation of every sample is the signed distance to the closest point of the centerline
      (the road package's smooth curve through the given points, exact foot point); A and B are
      interpolated between the two samples that straddle the 1 m level.
    * **Approach Distance**: station of the obstacle center O minus station of A (m, along the
      centerline).
    * **RMS Lateral Deviation**: root mean square of the lateral deviations ``e_1 .. e_n`` from A
      to B (``e_1`` at A and ``e_n`` at B are the 1 m threshold itself, the samples in between are
      the logged ones, spec Fig. 2.3b).
    * Both only for obstacles not hit.

Chapter 3 (spec 3.2.7, Figs. 3.6-3.7)
    * **Obstacle Hits**: any intersection of the trajectory with the obstacle's elliptical
      boundary expanded by the ego vehicle.
    * **Peak Excursion** ``E_pk``: largest absolute lateral deviation from the driving-lane
      center in the obstacle's stretch of road.
    * **Excursion Time** ``T_e``: automation on (a) to take-over request (b).
    * **Take-over Time** ``T_t``: take-over request (b) to the button press (c).
    * **Peak Steering Angle** ``theta_S_pk`` and **Peak Driver Setpoint** ``theta_H_pk``: largest
      angle in the direction of the evasion; **Peak Driver Torque** ``tau_H_pk``: largest
      absolute driver torque; theta_H and tau_H through the interaction inverse (eq. 3.5,
      :func:`sharedsteer.analysis.interaction.estimate_driver_setpoint`) with the Table 3.1
      parameters of the scheme.
    * **Driver Lag** ``T_H = t1 - t0``: t1 where the driver setpoint, t0 where the automation
      setpoint first exceeds 5 degrees (in the evasion direction).
    * Only Obstacle Hits for idle and adversarial automation; Excursion and Take-over Time not for
      manual driving (spec 3.2.7).

Stretch of an obstacle: obstacle ``i`` owns the samples whose station lies between the midpoints
to its neighbours' stations (the first and last obstacle extend to the ends of the log). The
window-based Chapter 3 metrics are taken over that stretch.

Geometry comes from :mod:`sharedsteer.road`: Frenet coordinates from
:class:`~sharedsteer.road.centerline.Centerline`, obstacles, expansion and footprint overlap from
:mod:`sharedsteer.road.obstacles`. Only the polyline-segment crossing of the hit test is here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

from sharedsteer.analysis.interaction import estimate_driver_setpoint
from sharedsteer.errors import InputError, require_finite, require_in, require_monotonic, require_positive
from sharedsteer.road.centerline import Centerline
from sharedsteer.road.obstacles import CircleObstacle, EllipseObstacle, collides, expanded, inside

Obstacle = CircleObstacle | EllipseObstacle

__all__ = [
    "DEVIATION_THRESHOLD",
    "SETPOINT_THRESHOLD",
    "AUTOMATION_BEHAVIORS",
    "EXPANSIONS",
    "as_centerline",
    "obstacles_from_table",
    "frenet",
    "obstacle_hit",
    "departure_points",
    "approach_distance",
    "rms_lateral_deviation",
    "obstacle_windows",
    "flag_edges",
    "first_crossing",
    "evasion_direction",
    "obstacle_metrics",
    "metrics_rows",
    "CHAPTER3_ANALYSED",
    "CHAPTER3_DESCRIPTIVE",
]

DEVIATION_THRESHOLD = 1.0
"""Lateral deviation (m) that defines points A and B (spec 2.2.5)."""

SETPOINT_THRESHOLD = math.radians(5.0)
"""Setpoint level (rad, 5 degrees) that defines the Driver Lag instants t0 and t1 (spec 3.2.7)."""

AUTOMATION_BEHAVIORS = ("intended", "idle", "adversarial", "manual")
"""Automation behavior of an obstacle encounter (spec 3.2.6, Fig. 3.5); ``manual`` for
encounters without automation (Chapter 3 Manual Driving, Chapter 2 Manual Control)."""

EXPANSIONS = ("semi_axes", "any_heading", "aligned", "footprint")
"""How the obstacle boundary is expanded by the ego vehicle for the hit test (see
:func:`obstacle_hit`)."""

CHAPTER3_ANALYSED = ("peak_excursion", "excursion_time", "take_over_time", "peak_steering_angle",
                     "peak_driver_setpoint", "peak_driver_torque", "driver_lag")
"""The Chapter 3 per-obstacle metrics besides the hit that 3.2.8 analyses (3.2.7), in the
catalog's column order."""
CHAPTER3_DESCRIPTIVE = ("peak_automation_torque",)
"""Chapter 3 per-obstacle metrics measured but not analysed by 3.2.8 (no model is fitted to them;
``study validate`` compares them with what the spec states: 3.2.5's mean peak automation torque of
Coupled Low, 3.3 N m)."""

# which metrics the spec analyses for each behavior (3.2.7: only hits for idle/adversarial;
# T_e and T_t need automation)
_METRICS_BY_BEHAVIOR = {
    "intended": {"approach_distance", "rms_lateral_deviation", *CHAPTER3_ANALYSED, *CHAPTER3_DESCRIPTIVE},
    "manual": {"approach_distance", "rms_lateral_deviation",
               *(m for m in CHAPTER3_ANALYSED if m not in ("excursion_time", "take_over_time"))},
    "idle": set(),
    "adversarial": set(),
}


# --------------------------------------------------------------------------------------------
# geometry


def as_centerline(centerline: Any) -> Centerline:
    """A :class:`sharedsteer.road.centerline.Centerline` from one, or from ``(x, y)`` arrays.

    Points are joined by the road package's interpolating spline
    (:meth:`Centerline.from_points`), so the closest centerline point of every sample is
    interpolated on a smooth curve through the given points (spec 2.2.5).

    Parameters
    ----------
    centerline : Centerline or (x, y) arrays
        The centerline, or its ordered points (m).

    Returns
    -------
    Centerline
        The argument itself, or the curve through the points.

    Raises
    ------
    InputError
        If the argument is neither.

    Examples
    --------
    >>> round(as_centerline(([0.0, 250.0], [0.0, 0.0])).length, 9)   # m
    250.0
    """
    if isinstance(centerline, Centerline):
        return centerline
    try:
        cx, cy = centerline
    except (TypeError, ValueError):
        raise InputError("centerline must be a Centerline or a pair (x, y) of arrays of ordered points (m)") from None
    return Centerline.from_points(np.asarray(cx, dtype=float).ravel(), np.asarray(cy, dtype=float).ravel())


def frenet(x, y, centerline: Any) -> tuple[np.ndarray, np.ndarray]:
    """Station and signed lateral offset (m) of points relative to the centerline.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Points (m).
    centerline : Centerline or (x, y) arrays
        The road centerline.

    Returns
    -------
    station, lateral_offset : numpy.ndarray, shape (n,)
        Arc length of the closest centerline point (m) and signed distance (m, positive left).

    Examples
    --------
    >>> s, n = frenet([10.0, 20.0], [1.0, -2.0], ([0.0, 250.0], [0.0, 0.0]))
    >>> s.round(9).tolist(), n.round(9).tolist()
    ([10.0, 20.0], [1.0, -2.0])
    """
    px = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    py = np.atleast_1d(np.asarray(y, dtype=float)).ravel()
    return as_centerline(centerline).to_frenet(px, py)


def obstacles_from_table(table: Any, centerline: Any) -> tuple[list[Obstacle], list[str]]:
    """Obstacles and their automation behavior from a table.

    Columns ``x``, ``y`` and ``radius`` (circles) or ``semi_axis_along``, ``semi_axis_across``
    (ellipses whose axes follow the road direction at the obstacle, or ``heading`` in rad when
    given); optional ``automation_behavior`` (:data:`AUTOMATION_BEHAVIORS`, default
    ``intended``; the older spelling ``automation_behaviour`` is read too).

    Parameters
    ----------
    table : pandas.DataFrame or mapping of column -> sequence
        The obstacles, one row each.
    centerline : Centerline or (x, y) arrays
        Gives the road direction for ellipses without ``heading``.

    Returns
    -------
    (obstacles, behaviors) : list of CircleObstacle or EllipseObstacle, list of str
        One each per row.

    Raises
    ------
    InputError
        If a column is missing, the table is empty, or a row holds a bad value (naming the row).

    Examples
    --------
    >>> obstacles, behaviors = obstacles_from_table(
    ...     {"x": [100.0, 200.0], "y": [0.0, 0.0], "radius": [1.0, 1.0],
    ...      "automation_behavior": ["intended", "idle"]}, ([0.0, 250.0], [0.0, 0.0]))
    >>> obstacles[1], behaviors
    (CircleObstacle(x=200.0, y=0.0, radius=1.0), ['intended', 'idle'])
    """
    if hasattr(table, "columns"):
        cols = {str(c): table[c].to_numpy() for c in table.columns}
    else:
        cols = {str(k): np.asarray(v) for k, v in dict(table).items()}
    have = ", ".join(sorted(cols)) or "(none)"
    for c in ("x", "y"):
        if c not in cols:
            raise InputError(f"obstacles are missing column {c!r}; give x, y and radius "
                             f"(or semi_axis_along, semi_axis_across); they have: {have}")
    circles = "radius" in cols
    if not circles and not ("semi_axis_along" in cols and "semi_axis_across" in cols):
        raise InputError(f"obstacles need a column radius, or both semi_axis_along and semi_axis_across; they have: {have}")
    n = len(cols["x"])
    if n == 0:
        raise InputError("obstacles table has no rows; give one row per obstacle")
    line = as_centerline(centerline)
    behavior = cols.get("automation_behavior")
    if behavior is None:  # the column's British spelling, written by 0.1 (issue 17), is still read
        behavior = cols.get("automation_behaviour")
    obstacles, behaviors = [], []
    for i in range(n):
        try:
            x, y = float(cols["x"][i]), float(cols["y"][i])
            if circles:
                obstacles.append(CircleObstacle(x, y, float(cols["radius"][i])))
            else:
                if "heading" in cols:
                    h = float(cols["heading"][i])
                else:
                    h = float(line.heading(line.to_frenet(x, y)[0]))
                obstacles.append(EllipseObstacle(x, y, float(cols["semi_axis_along"][i]),
                                                 float(cols["semi_axis_across"][i]), h))
            b = "intended" if behavior is None else str(behavior[i]).strip()
            b = "intended" if b in ("", "nan", "None") else b
            require_in("automation_behavior", b, AUTOMATION_BEHAVIORS)
            behaviors.append(b)
        except (InputError, ValueError) as exc:
            raise InputError(f"obstacles row {i + 1}: {exc}") from None
    return obstacles, behaviors


def obstacle_hit(x, y, obstacle: Obstacle, centerline: Any, *, vehicle_length: float | None = None,
                 vehicle_width: float | None = None, expansion: str = "semi_axes", heading=None) -> bool:
    """Whether the trajectory intersects the obstacle boundary expanded by the ego vehicle.

    Spec 3.2.7 (Fig. 3.6): "an elliptical boundary was constructed around the obstacle whose
    intersection with the trajectory denoted a collision ... expanded ... to account for the
    dimension of the ego vehicle". Without a vehicle size the reference point is tested against
    the obstacle itself. With it, ``expansion`` chooses the boundary
    (:func:`sharedsteer.road.obstacles.expanded`):

    ``"semi_axes"`` (default)
        semi-axes grown by half the vehicle length (along the road) and half its width (across),
        the ellipse Fig. 3.6 draws;
    ``"any_heading"``, ``"aligned"``
        the road package's conservative outer ellipses;
    ``"footprint"``
        no boundary: the exact overlap of the rotated vehicle rectangle with the obstacle at each
        sample (:func:`sharedsteer.road.obstacles.collides`); needs ``heading``.

    The trajectory is tested as a polyline, so a pass between two samples still counts.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Trajectory of the vehicle reference point (m).
    obstacle : CircleObstacle or EllipseObstacle
    centerline : Centerline or (x, y) arrays
        Gives the road direction at the obstacle (the vehicle's direction for ``semi_axes``).
    vehicle_length, vehicle_width : float, optional
        Ego vehicle size (m); both or neither.
    expansion : str
        One of :data:`EXPANSIONS`.
    heading : array_like, shape (n,), optional
        Vehicle heading (rad) for ``"footprint"``.

    Returns
    -------
    bool
        Whether the trajectory hits.

    Raises
    ------
    InputError
        For an unknown expansion, only one of the vehicle sizes, or ``"footprint"`` without
        ``heading``.

    Examples
    --------
    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> s = 10.0 * t   # 10 m/s down a straight road along x
    >>> n = 3.0 * (np.clip((s - 80) / 10, 0, 1) - np.clip((s - 110) / 10, 0, 1))   # out 3 m and back
    >>> line = ([0.0, 250.0], [0.0, 0.0])
    >>> obstacle_hit(s, n, CircleObstacle(100.0, 0.0, 1.0), line)   # passed 3 m to the left
    False
    >>> obstacle_hit(s, n, CircleObstacle(100.0, 3.0, 1.0), line)   # one standing there is hit
    True
    """
    require_in("expansion", expansion, EXPANSIONS)
    if (vehicle_length is None) != (vehicle_width is None):
        raise InputError("give both vehicle_length and vehicle_width (m), or neither")
    px = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    py = np.atleast_1d(np.asarray(y, dtype=float)).ravel()
    if vehicle_length is None:
        boundary = obstacle
    elif expansion == "footprint":
        if heading is None:
            raise InputError("expansion 'footprint' needs the vehicle heading (rad) of every sample; "
                             "add a heading column or choose expansion semi_axes")
        return bool(np.any(collides(obstacle, px, py, np.asarray(heading, dtype=float).ravel(),
                                    float(vehicle_length), float(vehicle_width))))
    else:
        line = as_centerline(centerline)
        road_heading = float(line.heading(line.to_frenet(obstacle.x, obstacle.y)[0]))
        boundary = expanded(obstacle, float(vehicle_length), float(vehicle_width), method=expansion,
                            heading=road_heading)
    if np.any(inside(boundary, px, py)):
        return True
    return _segments_cross(boundary, px, py)


def _segments_cross(obstacle: Obstacle, px, py) -> bool:
    # between samples: the road package tests points; a segment crosses the ellipse when its
    # closest point to the center, in the frame where the ellipse is the unit disk, is inside
    if px.size < 2:
        return False
    if isinstance(obstacle, CircleObstacle):
        a = b = obstacle.radius
        c, s = 1.0, 0.0
    else:
        a, b = obstacle.semi_axis_along, obstacle.semi_axis_across
        c, s = math.cos(obstacle.heading), math.sin(obstacle.heading)
    dx, dy = px - obstacle.x, py - obstacle.y
    u = (c * dx + s * dy) / a
    v = (-s * dx + c * dy) / b
    du, dv = np.diff(u), np.diff(v)
    len2 = du * du + dv * dv
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(len2 > 0, np.clip(-(u[:-1] * du + v[:-1] * dv) / len2, 0.0, 1.0), 0.0)
    return bool(np.any((u[:-1] + f * du) ** 2 + (v[:-1] + f * dv) ** 2 <= 1.0))


# --------------------------------------------------------------------------------------------
# Chapter 2: points A and B, Approach Distance, RMS Lateral Deviation


@dataclasses.dataclass(frozen=True)
class DeparturePoints:
    """Points A (departure) and B (return) of one obstacle encounter (spec Fig. 2.3).

    ``a_*`` and ``b_*`` are interpolated at the threshold crossing; ``first`` and ``last`` are
    the indices of the first and last sample beyond the threshold. ``a_time`` is None when the
    log starts already beyond the threshold, ``b_time`` None when it ends before returning.
    """

    first: int
    last: int
    a_time: float | None
    a_station: float | None
    a_x: float | None
    a_y: float | None
    b_time: float | None
    b_station: float | None
    b_x: float | None
    b_y: float | None


def _interp_crossing(level, d0, d1, v0, v1):
    f = (level - d0) / (d1 - d0)
    return v0 + f * (v1 - v0)


def departure_points(time, x, y, station, deviation, obstacle_station: float, *,
                     threshold: float = DEVIATION_THRESHOLD) -> DeparturePoints | None:
    """Points A and B around an obstacle (spec 2.2.5).

    The excursion of the obstacle is the run of consecutive samples with ``|deviation| >
    threshold`` that contains the vehicle's passage of the obstacle station (the first sample at
    or beyond it, or the one just before). A is where that run begins, B where it ends, each
    interpolated linearly between the two samples that straddle the threshold.

    Parameters
    ----------
    time, x, y, station, deviation : array_like, shape (n,)
        Sample times (s), positions (m), stations (m) and lateral deviations (m).
    obstacle_station : float
        Station of the obstacle center O (m).
    threshold : float
        Deviation (m) defining A and B, default 1 m.

    Returns
    -------
    DeparturePoints or None
        None when the vehicle is within the threshold where it passes the obstacle (no excursion
        to measure; on the spec's track that means the obstacle was driven through) or never
        reaches the obstacle station.

    Examples
    --------
    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> s = 10.0 * t   # 10 m/s down a straight road along x
    >>> n = 3.0 * (np.clip((s - 80) / 10, 0, 1) - np.clip((s - 110) / 10, 0, 1))   # out 3 m and back
    >>> points = departure_points(t, s, n, s, n, 100.0)   # deviation 1 m at 83.3 m and 116.7 m
    >>> round(points.a_station, 3), round(points.b_station, 3), round(points.a_time, 3)
    (83.333, 116.667, 8.333)
    """
    t, x, y, s = (np.asarray(v, dtype=float) for v in (time, x, y, station))
    d = np.abs(np.asarray(deviation, dtype=float))
    require_positive("threshold", threshold, "m")
    passed = np.flatnonzero(s >= obstacle_station)
    if passed.size == 0:
        return None
    k = int(passed[0])
    if d[k] <= threshold:
        if k > 0 and d[k - 1] > threshold:
            k -= 1
        else:
            return None
    first = k
    while first > 0 and d[first - 1] > threshold:
        first -= 1
    last = k
    while last < d.size - 1 and d[last + 1] > threshold:
        last += 1
    a = [None] * 4
    if first > 0:
        i0, i1 = first - 1, first
        a = [_interp_crossing(threshold, d[i0], d[i1], v[i0], v[i1]) for v in (t, s, x, y)]
    b = [None] * 4
    if last < d.size - 1:
        i0, i1 = last, last + 1
        b = [_interp_crossing(threshold, d[i0], d[i1], v[i0], v[i1]) for v in (t, s, x, y)]
    return DeparturePoints(first, last, *(None if v is None else float(v) for v in a),
                           *(None if v is None else float(v) for v in b))


def approach_distance(points: DeparturePoints | None, obstacle_station: float) -> float | None:
    """Approach Distance (m): station of the obstacle center O minus station of A (spec 2.2.5).

    Parameters
    ----------
    points : DeparturePoints or None
        From :func:`departure_points`.
    obstacle_station : float
        Station of the obstacle center O (m).

    Returns
    -------
    float or None
        (m), None without a point A.

    Examples
    --------
    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> s = 10.0 * t   # 10 m/s down a straight road along x
    >>> n = 3.0 * (np.clip((s - 80) / 10, 0, 1) - np.clip((s - 110) / 10, 0, 1))   # out 3 m and back
    >>> round(approach_distance(departure_points(t, s, n, s, n, 100.0), 100.0), 3)   # 100 - 83.333 m
    16.667
    >>> approach_distance(None, 100.0) is None
    True
    """
    if points is None or points.a_station is None:
        return None
    return float(obstacle_station - points.a_station)


def rms_lateral_deviation(points: DeparturePoints | None, deviation, *,
                          threshold: float = DEVIATION_THRESHOLD) -> float | None:
    """RMS Lateral Deviation (m) between A and B (spec 2.2.5, Fig. 2.3b).

    ``sqrt(mean(e_1^2 .. e_n^2))`` with ``e_1 = e_n = threshold`` at the interpolated points A and
    B and the samples strictly between them. Returns None without both A and B.

    Parameters
    ----------
    points : DeparturePoints or None
        From :func:`departure_points`.
    deviation : array_like, shape (n,)
        Lateral deviations of the samples (m).
    threshold : float
        The deviation at A and B (m), default 1 m.

    Returns
    -------
    float or None
        (m).

    Examples
    --------
    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> s = 10.0 * t   # 10 m/s down a straight road along x
    >>> n = 3.0 * (np.clip((s - 80) / 10, 0, 1) - np.clip((s - 110) / 10, 0, 1))   # out 3 m and back
    >>> round(rms_lateral_deviation(departure_points(t, s, n, s, n, 100.0), n), 4)
    2.6651
    """
    if points is None or points.a_time is None or points.b_time is None:
        return None
    e = np.abs(np.asarray(deviation, dtype=float)[points.first:points.last + 1])
    values = np.concatenate([[threshold], e, [threshold]])
    return float(np.sqrt(np.mean(values**2)))


# --------------------------------------------------------------------------------------------
# Chapter 3: windows, flags, crossings


def obstacle_windows(station, obstacle_stations: Sequence[float]) -> list[np.ndarray]:
    """Sample indices of each obstacle's stretch of road.

    Obstacle ``i`` (in the given order) owns the samples with station in
    ``[m_(i-1,i), m_(i,i+1))``, ``m`` the midpoints between consecutive obstacle stations in
    station order; the first and last stretch are open-ended.

    Parameters
    ----------
    station : array_like, shape (n,)
        Station of each sample (m).
    obstacle_stations : sequence of float
        Station of each obstacle (m), in any order.

    Returns
    -------
    list of numpy.ndarray of int
        One index array per obstacle, in the given order.

    Examples
    --------
    >>> windows = obstacle_windows(np.arange(0.0, 200.0, 1.0), [100.0, 50.0])   # midpoint 75 m
    >>> [(int(w[0]), int(w[-1])) for w in windows]
    [(75, 199), (0, 74)]
    """
    s = np.asarray(station, dtype=float)
    so = np.asarray(obstacle_stations, dtype=float)
    order = np.argsort(so, kind="stable")
    sorted_s = so[order]
    mids = 0.5 * (sorted_s[1:] + sorted_s[:-1])
    edges = np.concatenate([[-np.inf], mids, [np.inf]])
    out: list[np.ndarray] = [np.empty(0, dtype=int)] * so.size
    for rank, i in enumerate(order):
        out[i] = np.flatnonzero((s >= edges[rank]) & (s < edges[rank + 1]))
    return out


def flag_edges(flag) -> tuple[np.ndarray, np.ndarray]:
    """Indices where a 0/1 flag rises (0 -> 1) and falls (1 -> 0).

    A flag already 1 at the first sample counts as rising there.

    Parameters
    ----------
    flag : array_like, shape (n,)
        0/1 samples (values above 0.5 count as 1).

    Returns
    -------
    rises, falls : numpy.ndarray of int
        Sample indices.

    Examples
    --------
    >>> rises, falls = flag_edges([0, 1, 1, 0, 1])
    >>> rises.tolist(), falls.tolist()
    ([1, 4], [3])
    """
    f = np.asarray(flag, dtype=float) > 0.5
    prev = np.concatenate([[False], f[:-1]])
    rises = np.flatnonzero(f & ~prev)
    falls = np.flatnonzero(~f & prev)
    return rises, falls


def first_crossing(time, signal, level: float) -> float | None:
    """Time (s) at which ``signal`` first exceeds ``level``, interpolated between samples.

    Returns ``time[0]`` if the signal starts above the level, None if it never exceeds it.

    Parameters
    ----------
    time : array_like, shape (n,)
        Sample times (s).
    signal : array_like, shape (n,)
        The signal.
    level : float
        The level, in the signal's unit.

    Returns
    -------
    float or None
        The time (s).

    Examples
    --------
    >>> first_crossing([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], 1.5), first_crossing([0.0, 1.0], [0.0, 0.0], 1.0)
    (1.5, None)
    """
    t = np.asarray(time, dtype=float)
    v = np.asarray(signal, dtype=float)
    above = np.flatnonzero(v > level)
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(_interp_crossing(level, v[k - 1], v[k], t[k - 1], t[k]))


def driver_lag(time, automation_setpoint, driver_setpoint, level: float = SETPOINT_THRESHOLD) -> float | None:
    """Driver Lag T_H (s, spec 3.2.7 and Fig. 3.7): ``t1 - t0`` with ``t0`` the instant the
    automation setpoint exceeds ``level`` (rad) and ``t1`` the instant the driver setpoint does.

    Both signals are signed in the evasion direction. The driver's setpoint is measured from its
    value at ``t0`` and searched from ``t0`` on: lane keeping on a curve may hold it above 5
    degrees already (the spec's obstacles stood on straights, where the two readings agree).
    None if either never crosses.

    >>> t = np.arange(0.0, 3.0, 0.01)
    >>> round(driver_lag(t, np.clip(t - 1.0, 0, 1), 0.2 + np.clip(t - 1.3, 0, 1), 0.1), 3)
    0.3
    """
    t = np.asarray(time, dtype=float)
    a = np.asarray(automation_setpoint, dtype=float)
    h = np.asarray(driver_setpoint, dtype=float)
    t0 = first_crossing(t, a, level)
    if t0 is None:
        return None
    k = int(np.searchsorted(t, t0))
    if k >= t.size:
        return None
    base = float(np.interp(t0, t, h))
    t1 = first_crossing(t[k:], h[k:] - base, level)
    return None if t1 is None else float(t1 - t0)


def evasion_direction(excursion) -> float:
    """+1 for an evasion to the left, -1 to the right: the sign of the largest excursion.

    Parameters
    ----------
    excursion : array_like
        Lateral excursions (m, positive left).

    Returns
    -------
    float
        +1.0 or -1.0 (+1.0 for no samples).

    Examples
    --------
    >>> evasion_direction([0.5, -2.0, 1.0])
    -1.0
    """
    e = np.asarray(excursion, dtype=float)
    if e.size == 0:
        return 1.0
    k = int(np.argmax(np.abs(e)))
    return 1.0 if e[k] >= 0 else -1.0


# --------------------------------------------------------------------------------------------
# all metrics of a run


def _column(trajectory, name, n=None, *, required=True):
    if hasattr(trajectory, "columns"):
        present = name in trajectory.columns
        value = trajectory[name].to_numpy(dtype=float) if present else None
    else:
        present = name in trajectory
        value = np.asarray(trajectory[name], dtype=float) if present else None
    if not present:
        if required:
            have = list(trajectory.columns) if hasattr(trajectory, "columns") else list(trajectory)
            raise InputError(f"trajectory is missing column {name!r}; it has: {', '.join(map(str, have))}")
        return None
    value = value.ravel()
    if n is not None and value.size != n:
        raise InputError(f"trajectory column {name!r} has {value.size} samples, time has {n}")
    require_finite(f"trajectory column {name!r}", value)
    return value


def obstacle_metrics(trajectory: Mapping[str, Any], centerline: Any, obstacles: Sequence[Obstacle], *,
                     automation_behavior: Sequence[str] | str = "intended",
                     vehicle_length: float | None = None, vehicle_width: float | None = None,
                     expansion: str = "semi_axes", lane_offset: float = 0.0,
                     interaction: Any = None, cutoff_hz: float = 5.0,
                     deviation_threshold: float = DEVIATION_THRESHOLD,
                     setpoint_threshold: float = SETPOINT_THRESHOLD) -> dict[str, Any]:
    """Every spec metric for every obstacle of one run.

    Parameters
    ----------
    trajectory : mapping or pandas.DataFrame
        Columns ``time`` (s, increasing), ``x``, ``y`` (m); optional ``steering_angle``,
        ``automation_setpoint`` (rad), ``automation_torque`` (N m, at the wheel after the motor limit),
        ``automation_engaged``, ``take_over_request``, ``button`` (0/1). Sampled evenly (the spec logs at 100 Hz) when the driver setpoint is estimated.
    centerline : Centerline or (x, y) arrays of ordered points (m)
        The road centerline; Chapter 2 deviations are measured from it.
    obstacles : sequence of CircleObstacle or EllipseObstacle
    automation_behavior : str or sequence of str
        Per obstacle (or one for all), one of :data:`AUTOMATION_BEHAVIORS`; selects the metrics
        the spec analyses for it.
    vehicle_length, vehicle_width : float, optional
        Ego vehicle size (m) for the expanded boundary of the hit test.
    expansion : str
        Boundary expansion of the hit test, one of :data:`EXPANSIONS` (see :func:`obstacle_hit`);
        ``"footprint"`` needs a ``heading`` column.
    lane_offset : float
        Lateral offset (m, positive left) of the driving-lane center from the centerline, the
        reference of the Peak Excursion (Chapter 3: -2 m for the right lane of a two-way road of
        4 m lanes whose centerline is the road's middle); 0 when the file is the lane center.
    interaction : InteractionParams, optional
        Impedances of the scheme (``sharedsteer.models.steering.TABLE_3_1[scheme]``) for the
        driver setpoint and torque. Without it those metrics and the Driver Lag are None.
    cutoff_hz : float
        Derivative filter cutoff of the interaction inverse (Hz), spec 5 Hz.
    deviation_threshold : float
        Deviation defining A and B (m), spec 1 m.
    setpoint_threshold : float
        Setpoint level of the Driver Lag (rad), spec 5 degrees.

    Returns
    -------
    dict
        ``{"obstacles": [...], "hits": int, "n_obstacles": int}``; each obstacle entry has
        ``index``, ``automation_behavior``, ``station``, ``hit``, ``point_a``, ``point_b``
        (``{time, station, x, y}`` or None), ``approach_distance``, ``rms_lateral_deviation``,
        ``peak_excursion`` (m), ``excursion_time``, ``take_over_time`` (s),
        ``peak_steering_angle``, ``peak_driver_setpoint`` (rad), ``peak_driver_torque`` (N m),
        ``driver_lag`` (s), ``peak_automation_torque`` (N m: the largest ``|automation_torque|``
        in the obstacle's window, intended automation only; 3.2.5 reads the arm impedances off
        its mean over participants); None where a metric does not apply or cannot be measured.

    Raises
    ------
    InputError
        If a column is missing or not finite, time does not increase, there are fewer than two
        samples or no obstacle, or a behavior or expansion is unknown.

    Examples
    --------
    A 3 m trapezoidal evasion around a 1 m cylinder at 100 m of a straight road (spec Fig. 2.3):

    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> s = 10.0 * t
    >>> n = 3.0 * (np.clip((s - 80) / 10, 0, 1) - np.clip((s - 110) / 10, 0, 1))
    >>> out = obstacle_metrics({"time": t, "x": s, "y": n}, ([0.0, 250.0], [0.0, 0.0]),
    ...                        [CircleObstacle(100.0, 0.0, 1.0)])
    >>> row = out["obstacles"][0]
    >>> row["hit"], round(row["approach_distance"], 3), round(row["peak_excursion"], 3)
    (False, 16.667, 3.0)
    """
    t = _column(trajectory, "time")
    if t.size < 2:
        raise InputError(f"trajectory needs at least 2 samples, got {t.size}")
    require_monotonic("trajectory column 'time'", t)
    n = t.size
    x = _column(trajectory, "x", n)
    y = _column(trajectory, "y", n)
    theta_s = _column(trajectory, "steering_angle", n, required=False)
    theta_a = _column(trajectory, "automation_setpoint", n, required=False)
    tau_a = _column(trajectory, "automation_torque", n, required=False)
    engaged = _column(trajectory, "automation_engaged", n, required=False)
    tor = _column(trajectory, "take_over_request", n, required=False)
    button = _column(trajectory, "button", n, required=False)
    require_finite("lane_offset", lane_offset)
    obstacles = list(obstacles)
    if not obstacles:
        raise InputError("obstacles is empty; give at least one obstacle")
    if isinstance(automation_behavior, str):
        behaviors = [automation_behavior] * len(obstacles)
    else:
        behaviors = [str(b) for b in automation_behavior]
        if len(behaviors) != len(obstacles):
            raise InputError(f"automation_behavior has {len(behaviors)} entries for {len(obstacles)} obstacles; "
                             "give one per obstacle or a single one")
    for b in behaviors:
        require_in("automation_behavior", b, AUTOMATION_BEHAVIORS)
    require_in("expansion", expansion, EXPANSIONS)
    heading = _column(trajectory, "heading", n, required=expansion == "footprint" and vehicle_length is not None)
    line = as_centerline(centerline)

    station, offset = frenet(x, y, line)
    excursion = offset - float(lane_offset)
    ob_station = frenet([o.x for o in obstacles], [o.y for o in obstacles], line)[0]
    windows = obstacle_windows(station, ob_station)

    driver = None
    if interaction is not None and theta_s is not None:
        driver = estimate_driver_setpoint(
            t, theta_s, theta_a if theta_a is not None else np.zeros(n),
            automation_stiffness=interaction.automation_stiffness,
            arm_stiffness=interaction.arm_stiffness, arm_damping=interaction.arm_damping,
            inertia=interaction.inertia, centering_stiffness=interaction.centering_stiffness,
            cutoff_hz=cutoff_hz)
        if theta_a is None and interaction.automation_stiffness > 0:
            driver = None  # the inverse needs theta_A whenever the automation acts on the wheel

    rows = []
    for i, ob in enumerate(obstacles):
        wanted = _METRICS_BY_BEHAVIOR[behaviors[i]]
        hit = obstacle_hit(x, y, ob, line, vehicle_length=vehicle_length, vehicle_width=vehicle_width,
                           expansion=expansion, heading=heading)
        s_o = float(ob_station[i])
        w = windows[i]
        row: dict[str, Any] = {"index": i, "automation_behavior": behaviors[i],
                               "station": s_o, "hit": hit, "point_a": None, "point_b": None}
        pts = departure_points(t, x, y, station, offset, s_o, threshold=deviation_threshold)
        if pts is not None:
            if pts.a_time is not None:
                row["point_a"] = {"time": pts.a_time, "station": pts.a_station, "x": pts.a_x, "y": pts.a_y}
            if pts.b_time is not None:
                row["point_b"] = {"time": pts.b_time, "station": pts.b_station, "x": pts.b_x, "y": pts.b_y}
        metrics: dict[str, Any] = dict.fromkeys(
            ["approach_distance", "rms_lateral_deviation", "peak_excursion", "excursion_time",
             "take_over_time", "peak_steering_angle", "peak_driver_setpoint", "peak_driver_torque",
             "driver_lag", "peak_automation_torque"])
        if not hit:  # spec 2.2.5: only for obstacles not hit
            metrics["approach_distance"] = approach_distance(pts, s_o)
            metrics["rms_lateral_deviation"] = rms_lateral_deviation(pts, offset, threshold=deviation_threshold)
        if w.size:
            direction = evasion_direction(excursion[w])
            metrics["peak_excursion"] = float(np.max(np.abs(excursion[w])))
            if engaged is not None and tor is not None:
                metrics["excursion_time"], metrics["take_over_time"] = _transition_times(
                    t[w], engaged[w], tor[w], None if button is None else button[w])
            if theta_s is not None:
                metrics["peak_steering_angle"] = float(np.max(direction * theta_s[w]))
            if tau_a is not None:
                metrics["peak_automation_torque"] = float(np.max(np.abs(tau_a[w])))
            if driver is not None:
                metrics["peak_driver_setpoint"] = float(np.max(direction * driver["driver_setpoint"][w]))
                metrics["peak_driver_torque"] = float(np.max(np.abs(driver["driver_torque"][w])))
                if theta_a is not None:
                    metrics["driver_lag"] = driver_lag(t[w], direction * theta_a[w],
                                                       direction * driver["driver_setpoint"][w],
                                                       setpoint_threshold)
        for k, v in metrics.items():
            row[k] = v if k in wanted else None
        rows.append(row)
    return {"obstacles": rows, "hits": int(sum(r["hit"] for r in rows)), "n_obstacles": len(rows)}


def metrics_rows(result: Mapping[str, Any], **run_fields: Any) -> list[dict[str, Any]]:
    """Flatten :func:`obstacle_metrics` output into one row per obstacle, for the statistics.

    Parameters
    ----------
    result : dict
        Output of :func:`obstacle_metrics`.
    **run_fields
        Columns to add, e.g. ``participant="p03", scheme="coupled_low"``. A list or tuple with
        one value per obstacle is spread over the rows (e.g. the Chapter 2 fault type of each
        obstacle); any other value is repeated.

    Returns
    -------
    list of dict
        ``point_a`` and ``point_b`` become ``a_time``, ``a_station``, ``a_x``, ``a_y`` (and
        ``b_*``), None without the point; ``hit`` becomes 0/1.

    Raises
    ------
    InputError
        If a per-obstacle run field has the wrong length.

    Examples
    --------
    >>> rows = metrics_rows({"obstacles": [{"index": 0, "hit": True, "point_a": None, "point_b": None}]},
    ...                     participant="p01", fault=["human"])
    >>> rows[0]["hit"], rows[0]["fault"], rows[0]["a_time"]
    (1, 'human', None)
    """
    obstacles = list(result.get("obstacles", []))
    out = []
    for k, v in run_fields.items():
        if isinstance(v, (list, tuple)) and len(v) != len(obstacles):
            raise InputError(f"run field {k!r} has {len(v)} values for {len(obstacles)} obstacles; "
                             "give one per obstacle or a single value")
    for i, ob in enumerate(obstacles):
        row = {k: (v[i] if isinstance(v, (list, tuple)) else v) for k, v in run_fields.items()}
        for key, value in ob.items():
            if key in ("point_a", "point_b"):
                for f in ("time", "station", "x", "y"):
                    row[f"{key[-1]}_{f}"] = None if value is None else value[f]
            elif key == "hit":
                row["hit"] = int(bool(value))
            else:
                row[key] = value
        out.append(row)
    return out


def _transition_times(t, engaged, tor, button):
    """(Excursion Time, Take-over Time) in one window (spec 3.2.7, Fig. 3.6 points a, b, c)."""
    on, off = flag_edges(engaged)
    if on.size == 0:
        return None, None
    ta = t[on[0]]
    tor_on, _ = flag_edges(tor)
    tor_on = tor_on[t[tor_on] >= ta]
    if tor_on.size == 0:
        return None, None
    tb = t[tor_on[0]]
    if button is not None:
        press, _ = flag_edges(button)
        press = press[t[press] >= tb]
        tc = t[press[0]] if press.size else None
    else:  # without a button channel, the automation switching off marks point c
        off = off[t[off] >= tb]
        tc = t[off[0]] if off.size else None
    return float(tb - ta), (None if tc is None else float(tc - tb))
