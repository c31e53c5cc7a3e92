"""Road centerlines and Frenet coordinates.

A :class:`Centerline` is an immutable planar curve parameterised by arc length, the ``station``
``s`` (m, from the start). It is stored as dense vertices (every ``spacing`` metres, 0.5 m by
default) with the unit tangent at each vertex, and between vertices it is the C1 cubic Hermite
curve through the two vertices with those tangents, parameterised by station. Frenet coordinates
are ``(station, lateral_offset)`` with the lateral offset ``n`` positive to the left of the
direction of travel (docs/conventions.md).

Resolution of the closest point
-------------------------------
:meth:`Centerline.to_frenet` returns the foot point of the perpendicular from the query point to
the Hermite curve, found by Newton's method on ``(p(s) - q) . p'(s) = 0`` until the station step
is below 1e-10 m, started from the nearest vertex (a k-d tree for arrays, a warm-started walk for
:meth:`Centerline.to_frenet_scalar`). It is therefore the exact closest point of the stored curve,
not of the chord polyline; :meth:`to_cartesian` uses the same curve, so the round trip
``to_frenet(*to_cartesian(s, n)) == (s, n)`` holds to about 1e-9 m wherever ``|n|`` is below the
local radius of curvature and the nearest part of the road is the one at ``s``.
For a centerline built from segments the Hermite curve between vertices spaced ``h`` apart differs
from the exact circular arc of radius ``R`` by about ``h**4 / (384 R**3)`` (measured with
``h = 0.5 m``: 6e-9 m at ``R = 30 m``, 9e-8 m at ``R = 12 m``), and the stored stations are the exact
arc lengths, so a station is the true distance along the designed road to that accuracy.

Beyond the ends of an open centerline the curve continues along the end tangents, so stations
below 0 or above :attr:`Centerline.length` are valid (a planner looking past the finish line gets
a straight continuation). A closed centerline wraps stations into ``[0, length)``.

Curvature is stored per vertex interval: exact (0 or +-1/R) for segment-built centerlines, whose
segment boundaries are vertices; for point-built centerlines it is the heading change of the
interval divided by its length (the mean curvature of the interval).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

import numba
import numpy as np

from sharedsteer.errors import InputError, require_finite, require_positive

__all__ = [
    "Arc",
    "Centerline",
    "FrenetArrays",
    "Straight",
    "Turn",
    "count_turns",
    "frenet_point",
    "turns",
]

DEFAULT_SPACING = 0.5  # m; chosen: sagitta 1 mm at R = 30 m between vertices, 12000 vertices for 6 km


# --- segments -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Straight:
    """A straight segment of ``length`` m.

    Parameters
    ----------
    length : float
        Length (m), > 0.

    Raises
    ------
    InputError
        If the length is not > 0.

    Examples
    --------
    >>> Straight(10.0).length
    10.0
    """

    length: float

    def __post_init__(self):
        require_positive("Straight.length", self.length, "m")


@dataclass(frozen=True)
class Arc:
    """A circular arc of ``radius`` m turning by ``angle`` rad (positive = left, counter-clockwise).

    Its length is ``radius * abs(angle)`` and its curvature ``sign(angle) / radius``.

    Parameters
    ----------
    radius : float
        Radius (m), > 0.
    angle : float
        Turning angle (rad), non-zero; positive turns left.

    Raises
    ------
    InputError
        If the radius is not > 0 or the angle is 0 or not finite.

    Examples
    --------
    >>> import math
    >>> round(Arc(20.0, math.pi / 2).length, 6), Arc(20.0, -1.0).curvature   # m, 1/m (a right turn)
    (31.415927, -0.05)
    """

    radius: float
    angle: float

    def __post_init__(self):
        require_positive("Arc.radius", self.radius, "m")
        require_finite("Arc.angle", self.angle)
        if self.angle == 0:
            raise InputError("Arc.angle must be non-zero (in rad, positive = left turn), got 0; "
                             "use Straight for a straight segment")

    @property
    def length(self) -> float:
        return self.radius * abs(self.angle)

    @property
    def curvature(self) -> float:
        return math.copysign(1.0 / self.radius, self.angle)


Segment = Straight | Arc


# --- compiled kernels (one implementation for the scalar and the batch paths) ------------------
# cache=True: unlike the rebound model functions of models/backend.py these are plain module
# functions, which numba can cache on disk; every process after the first skips ~3 s of compiling.

class FrenetArrays(NamedTuple):
    """The arrays a compiled caller passes to :func:`frenet_point` (see :attr:`Centerline.arrays`).

    Attributes
    ----------
    station : numpy.ndarray
        Vertex stations (m).
    x, y : numpy.ndarray
        Vertex positions (m).
    tangent_x, tangent_y : numpy.ndarray
        Unit tangents at the vertices (-).
    closed : bool
        Whether the curve is a loop.

    Examples
    --------
    >>> line = Centerline.from_segments([Straight(10.0)], spacing=1.0)
    >>> arrays = line.arrays
    >>> arrays.station.shape, arrays.closed
    ((11,), False)
    """

    station: np.ndarray
    x: np.ndarray
    y: np.ndarray
    tangent_x: np.ndarray
    tangent_y: np.ndarray
    closed: bool


@numba.njit(cache=True)
def _wrap_station(st, s, closed):
    if closed:
        length = st[-1]
        s = s - length * math.floor(s / length)
        if s >= length:  # floating point edge: s = -tiny wraps to exactly length
            s = 0.0
    return s


@numba.njit(cache=True)
def _interval(st, s):
    """Index j of the vertex interval [st[j], st[j+1]) that holds s (clamped to the end intervals)."""
    n = st.shape[0]
    j = np.searchsorted(st, s, side="right") - 1
    if j < 0:
        j = 0
    if j > n - 2:
        j = n - 2
    return j


@numba.njit(cache=True)
def _evaluate(st, px, py, tx, ty, closed, s):
    """Position, first and second derivative with respect to station, and the interval index."""
    n = st.shape[0]
    s = _wrap_station(st, s, closed)
    if s < st[0]:  # open start: straight continuation along the first tangent
        d = s - st[0]
        return px[0] + d * tx[0], py[0] + d * ty[0], tx[0], ty[0], 0.0, 0.0, 0
    if s > st[n - 1]:
        d = s - st[n - 1]
        return (px[n - 1] + d * tx[n - 1], py[n - 1] + d * ty[n - 1], tx[n - 1], ty[n - 1],
                0.0, 0.0, n - 2)
    j = _interval(st, s)
    h = st[j + 1] - st[j]
    t = (s - st[j]) / h
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + t
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    x = h00 * px[j] + h10 * h * tx[j] + h01 * px[j + 1] + h11 * h * tx[j + 1]
    y = h00 * py[j] + h10 * h * ty[j] + h01 * py[j + 1] + h11 * h * ty[j + 1]
    d00 = (6.0 * t2 - 6.0 * t) / h
    d10 = 3.0 * t2 - 4.0 * t + 1.0
    d01 = (-6.0 * t2 + 6.0 * t) / h
    d11 = 3.0 * t2 - 2.0 * t
    dx = d00 * px[j] + d10 * tx[j] + d01 * px[j + 1] + d11 * tx[j + 1]
    dy = d00 * py[j] + d10 * ty[j] + d01 * py[j + 1] + d11 * ty[j + 1]
    e00 = (12.0 * t - 6.0) / (h * h)
    e10 = (6.0 * t - 4.0) / h
    e01 = (-12.0 * t + 6.0) / (h * h)
    e11 = (6.0 * t - 2.0) / h
    ddx = e00 * px[j] + e10 * tx[j] + e01 * px[j + 1] + e11 * tx[j + 1]
    ddy = e00 * py[j] + e10 * ty[j] + e01 * py[j + 1] + e11 * ty[j + 1]
    return x, y, dx, dy, ddx, ddy, j


@numba.njit(cache=True)
def frenet_point(station, px, py, tx, ty, closed, x, y, hint):
    """Closest point of the centerline to ``(x, y)``: ``(station, lateral_offset, index)``.

    Compiled (numba) and callable from other compiled code with the arrays of
    :attr:`Centerline.arrays`. ``hint`` is a vertex index near the answer (the ``index`` returned
    by the previous call); the search walks from it to the locally nearest vertex, so it must be
    close to the answer: after a jump, look the index up again with :meth:`Centerline.nearest_vertex`.
    The returned ``index`` is the vertex interval of the foot point.

    Parameters
    ----------
    station, px, py, tx, ty : numpy.ndarray
        Vertex stations (m), positions (m) and unit tangents (-): :attr:`Centerline.arrays`.
    closed : bool
        Whether the curve is a loop.
    x, y : float
        The point (m).
    hint : int
        A vertex index near the answer.

    Returns
    -------
    station, lateral_offset : float
        Frenet coordinates (m; offset positive to the left).
    index : int
        The vertex interval of the foot point.

    Examples
    --------
    >>> import math
    >>> line = Centerline.from_segments([Straight(10.0), Arc(20.0, math.pi / 2)])
    >>> frenet_point(*line.arrays, 5.0, 2.0, 0)   # 5 m along, 2 m to the left
    (5.0, 2.0, 10)
    """
    n = station.shape[0]
    m = n - 1 if closed else n  # number of distinct vertices (a closed curve repeats vertex 0)
    i = hint
    if i < 0:
        i = 0
    if i > m - 1:
        i = m - 1
    # walk to the locally nearest vertex (1-2 steps at 100-1000 Hz)
    d_i = (px[i] - x) ** 2 + (py[i] - y) ** 2
    for _ in range(n):
        moved = False
        for step in (1, -1):
            k = i + step
            if closed:
                k = k % m
            elif k < 0 or k > m - 1:
                continue
            d_k = (px[k] - x) ** 2 + (py[k] - y) ** 2
            if d_k < d_i:
                i = k
                d_i = d_k
                moved = True
                break
        if not moved:
            break
    # initial station: projection on the better of the two chords next to vertex i
    best_s = station[i]
    best_d = d_i
    for j in (i - 1, i):
        if closed:
            j = j % m
        elif j < 0 or j > n - 2:
            continue
        ax = px[j + 1] - px[j]
        ay = py[j + 1] - py[j]
        c2 = ax * ax + ay * ay
        t = ((x - px[j]) * ax + (y - py[j]) * ay) / c2
        lo = -np.inf if (not closed and j == 0) else 0.0
        hi = np.inf if (not closed and j == n - 2) else 1.0
        if t < lo:
            t = lo
        if t > hi:
            t = hi
        d = (px[j] + t * ax - x) ** 2 + (py[j] + t * ay - y) ** 2
        if d < best_d:
            best_d = d
            best_s = station[j] + t * (station[j + 1] - station[j])
    # Newton on g(s) = (p(s) - q) . p'(s)
    s = best_s
    px_, py_, dx, dy, ddx, ddy, j = _evaluate(station, px, py, tx, ty, closed, s)
    for _ in range(50):
        ex = px_ - x
        ey = py_ - y
        g = ex * dx + ey * dy
        d2 = dx * dx + dy * dy
        gp = d2 + ex * ddx + ey * ddy
        if gp < 0.1 * d2:  # beyond the center of curvature: fall back to a damped gradient step
            gp = d2
        ds = -g / gp
        if ds > 1.0:
            ds = 1.0
        elif ds < -1.0:
            ds = -1.0
        s = _wrap_station(station, s + ds, closed)
        px_, py_, dx, dy, ddx, ddy, j = _evaluate(station, px, py, tx, ty, closed, s)
        if abs(ds) < 1e-10:
            break
    speed = math.sqrt(dx * dx + dy * dy)
    lateral = (dx * (y - py_) - dy * (x - px_)) / speed
    return s, lateral, j


@numba.njit(cache=True)
def _frenet_batch(station, px, py, tx, ty, closed, xq, yq, hints):
    k = xq.shape[0]
    s_out = np.empty(k)
    n_out = np.empty(k)
    for q in range(k):
        s, lat, _ = frenet_point(station, px, py, tx, ty, closed, xq[q], yq[q], hints[q])
        s_out[q] = s
        n_out[q] = lat
    return s_out, n_out


@numba.njit(cache=True)
def _evaluate_batch(station, px, py, tx, ty, closed, s_arr):
    k = s_arr.shape[0]
    out = np.empty((k, 4))
    for q in range(k):
        x, y, dx, dy, _, _, _ = _evaluate(station, px, py, tx, ty, closed, s_arr[q])
        speed = math.sqrt(dx * dx + dy * dy)
        out[q, 0] = x
        out[q, 1] = y
        out[q, 2] = dx / speed
        out[q, 3] = dy / speed
    return out


@numba.njit(cache=True)
def _cartesian_point(station, px, py, tx, ty, closed, s, n):
    """Global ``(x, y)`` (m) of Frenet ``(s, n)``: the curve point plus ``n`` along the unit left normal.

    ``x = x_c(s) - n t_y(s)``, ``y = y_c(s) + n t_x(s)`` with ``(t_x, t_y)`` the unit tangent of the
    Hermite curve (the one home of this equation: :meth:`Centerline.to_cartesian` and
    :meth:`Centerline.to_cartesian_point` both call it).
    """
    x, y, dx, dy, _, _, _ = _evaluate(station, px, py, tx, ty, closed, s)
    speed = math.sqrt(dx * dx + dy * dy)
    return x - n * (dy / speed), y + n * (dx / speed)


@numba.njit(cache=True)
def _cartesian_batch(station, px, py, tx, ty, closed, s_arr, n_arr):
    k = s_arr.shape[0]
    x_out = np.empty(k)
    y_out = np.empty(k)
    for q in range(k):
        x_out[q], y_out[q] = _cartesian_point(station, px, py, tx, ty, closed, s_arr[q], n_arr[q])
    return x_out, y_out


def _interval_heading(vertex_heading, curvature, vertex_station, station):
    """Heading (rad) at ``station`` in the vertex interval that starts at ``vertex_station`` with
    ``vertex_heading`` and has ``curvature`` (1/m): ``h_j + k_j (s - s_j)``, linear in station.

    Floats or arrays alike (the one home of this rule for :meth:`Centerline.heading` and
    :meth:`Centerline.heading_at`).
    """
    return vertex_heading + curvature * (station - vertex_station)


def _readonly(a) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a


# --- the centerline ------------------------------------------------------------------------------


MAX_POINT_TURN_DEG = 90.0
"""Largest change of direction (deg) between consecutive chords of the points given to
:meth:`Centerline.from_points`: chosen. A road sampled densely enough for the spline to follow it
turns by far less from one point to the next (a 10 m radius hairpin sampled every 5 m: 29 deg);
more than a right angle means the points double back (out of order, or a trace that reverses),
which the spline would silently turn into a cusp."""


def _require_no_reversal(x: np.ndarray, y: np.ndarray, closed: bool) -> None:
    dx, dy = np.diff(x), np.diff(y)
    if closed:  # the closing chord meets the first one too
        dx, dy = np.append(dx, dx[0]), np.append(dy, dy[0])
    if dx.size < 2:
        return
    cross = dx[:-1] * dy[1:] - dy[:-1] * dx[1:]
    dot = dx[:-1] * dx[1:] + dy[:-1] * dy[1:]
    turn = np.degrees(np.abs(np.arctan2(cross, dot)))
    bad = np.flatnonzero(turn > MAX_POINT_TURN_DEG)
    if bad.size:
        i = int(bad[0]) + 1
        n = x.size
        raise InputError(f"the centerline doubles back at point {i % n} ({float(x[i % n]):g}, {float(y[i % n]):g}) m: "
                         f"its direction turns by {float(turn[bad[0]]):.0f} deg between points {i - 1} and "
                         f"{(i + 1) % n} (at most {MAX_POINT_TURN_DEG:.0f} deg); give the points in driving "
                         f"order along the road")

class Centerline:
    """An immutable road centerline parameterised by station (arc length, m).

    Build one with :meth:`from_segments` or :meth:`from_points`. Vertex arrays (read-only):
    ``station``, ``x``, ``y``, ``vertex_heading`` (rad, continuous, not wrapped), and
    ``interval_curvature`` (1/m, one per vertex interval, positive turning left).

    Examples
    --------
    >>> import math
    >>> from sharedsteer.road.centerline import Arc, Centerline, Straight
    >>> line = Centerline.from_segments([Straight(10.0), Arc(20.0, math.pi / 2)])
    >>> round(line.length, 6)
    41.415927
    >>> s, n = line.to_frenet(10.0, 5.0)
    >>> round(float(s), 6), round(float(n), 6)
    (10.0, 5.0)
    """

    __slots__ = ("station", "x", "y", "vertex_heading", "interval_curvature", "closed", "segments",
                 "spacing", "_tangent_x", "_tangent_y", "_tree", "_lists")

    def __init__(self, station, x, y, vertex_heading, interval_curvature, *, closed: bool = False,
                 segments: tuple | None = None, spacing: float = DEFAULT_SPACING):
        """Low-level constructor from vertex arrays; prefer :meth:`from_segments` / :meth:`from_points`.

        Parameters
        ----------
        station : array_like, shape (n,)
            Vertex stations (m), strictly increasing; shifted to start at 0.
        x, y : array_like, shape (n,)
            Vertex positions (m, global frame).
        vertex_heading : array_like, shape (n,)
            Tangent heading at each vertex (rad, continuous).
        interval_curvature : array_like, shape (n - 1,)
            Curvature of each vertex interval (1/m, positive turning left).
        closed : bool
            The curve is a loop (the last vertex repeats the first).
        segments : tuple, optional
            The segments it was built from, if any (for export).
        spacing : float
            The vertex spacing it was built with (m).

        Raises
        ------
        InputError
            If there are fewer than 2 vertices, an array has the wrong shape or is not finite,
            or the stations do not increase strictly.
        """
        # lazy: scipy's submodules cost 0.2-2 s each at import (docs/architecture.md)
        from scipy.spatial import cKDTree

        station = np.asarray(station, dtype=float)
        n = station.shape[0]
        if station.ndim != 1 or n < 2:
            raise InputError(f"a centerline needs at least 2 vertices, got {n}")
        for name, arr, size in (("x", x, n), ("y", y, n), ("vertex_heading", vertex_heading, n),
                                ("interval_curvature", interval_curvature, n - 1)):
            if np.shape(arr) != (size,):
                raise InputError(f"centerline {name} must have shape ({size},), got {np.shape(arr)}")
            require_finite(f"centerline {name}", arr)
        require_finite("centerline station", station)
        if np.any(np.diff(station) <= 0):
            i = int(np.flatnonzero(np.diff(station) <= 0)[0])
            raise InputError(f"centerline stations must increase strictly; vertex {i + 1} has "
                             f"{station[i + 1]!r} after {station[i]!r} (duplicate points?)")
        heading = np.asarray(vertex_heading, dtype=float)
        setattr_ = object.__setattr__
        setattr_(self, "station", _readonly(station - station[0]))
        setattr_(self, "x", _readonly(x))
        setattr_(self, "y", _readonly(y))
        setattr_(self, "vertex_heading", _readonly(heading))
        setattr_(self, "interval_curvature", _readonly(interval_curvature))
        setattr_(self, "_tangent_x", _readonly(np.cos(heading)))
        setattr_(self, "_tangent_y", _readonly(np.sin(heading)))
        setattr_(self, "closed", bool(closed))
        setattr_(self, "segments", segments)
        setattr_(self, "spacing", float(spacing))
        m = n - 1 if closed else n
        setattr_(self, "_tree", cKDTree(np.column_stack([self.x[:m], self.y[:m]])))
        # the same numbers as Python floats, for the scalar queries of 100 Hz agents (bisect and
        # float arithmetic instead of numpy calls on one element; identical results)
        setattr_(self, "_lists", (self.station.tolist(), self.vertex_heading.tolist(),
                                  self.interval_curvature.tolist()))

    def __setattr__(self, name, value):
        raise AttributeError(f"Centerline is immutable; cannot set {name!r}")

    def __repr__(self) -> str:
        kind = "closed" if self.closed else "open"
        return f"<Centerline {kind}, length {self.length:.3f} m, {self.station.size} vertices>"

    # --- construction ---------------------------------------------------------------------------

    @classmethod
    def from_segments(cls, segments: Iterable[Segment], *, start_x: float = 0.0, start_y: float = 0.0,
                      start_heading: float = 0.0, spacing: float = DEFAULT_SPACING,
                      closed: bool = False, closure_tolerance: float = 1e-6) -> "Centerline":
        """A centerline from straight and arc segments, with exact vertices and curvature.

        Parameters
        ----------
        segments
            :class:`Straight` and :class:`Arc` items in driving order.
        start_x, start_y : float
            Start position (m, global frame).
        start_heading : float
            Heading at the start (rad, from +X, counter-clockwise).
        spacing : float
            Largest vertex spacing (m); each segment is split into equal intervals.
        closed : bool
            The segments form a loop: the end must meet the start in position and heading
            within ``closure_tolerance`` (m, and rad for the heading); stations then wrap.
        closure_tolerance : float
            See ``closed``; default 1e-6.

        Returns
        -------
        Centerline
            The curve.

        Raises
        ------
        InputError
            If there is no segment, an item is not a segment, a value is out of range, or a
            closed curve does not close.
        """
        segments = tuple(segments)
        if not segments:
            raise InputError("from_segments needs at least one segment, got none")
        for k, seg in enumerate(segments):
            if not isinstance(seg, (Straight, Arc)):
                raise InputError(f"segment {k} must be Straight(length) or Arc(radius, angle), "
                                 f"got {seg!r}")
        require_positive("spacing", spacing, "m")
        for name, v in (("start_x", start_x), ("start_y", start_y), ("start_heading", start_heading)):
            require_finite(name, v)
        xs, ys, hs, ss, ks = [float(start_x)], [float(start_y)], [float(start_heading)], [0.0], []
        x0, y0, h0, s0 = float(start_x), float(start_y), float(start_heading), 0.0
        for seg in segments:
            length = seg.length
            count = max(1, math.ceil(length / spacing - 1e-9))
            tau = np.arange(1, count + 1) * (length / count)
            if isinstance(seg, Straight):
                kappa = 0.0
                px = x0 + tau * math.cos(h0)
                py = y0 + tau * math.sin(h0)
                ph = np.full(count, h0)
            else:
                kappa = seg.curvature
                ph = h0 + kappa * tau
                px = x0 + (np.sin(ph) - math.sin(h0)) / kappa
                py = y0 - (np.cos(ph) - math.cos(h0)) / kappa
            xs.extend(px)
            ys.extend(py)
            hs.extend(ph)
            ss.extend(s0 + tau)
            ks.extend([kappa] * count)
            x0, y0, h0, s0 = float(px[-1]), float(py[-1]), float(ph[-1]), s0 + length
        if closed:
            gap = math.hypot(xs[-1] - xs[0], ys[-1] - ys[0])
            turn = hs[-1] - hs[0]
            winding = round(turn / (2 * math.pi))
            dh = turn - 2 * math.pi * winding
            if gap > closure_tolerance or abs(dh) > closure_tolerance or winding == 0:
                raise InputError(
                    f"closed centerline does not close: the end is {gap:.6g} m from the start and its "
                    f"heading differs by {math.degrees(dh):.6g} deg after {winding} full turn(s); "
                    f"adjust the segments or pass closed=False")
            xs[-1], ys[-1] = xs[0], ys[0]
            hs[-1] = hs[0] + 2 * math.pi * winding
        return cls(np.array(ss), np.array(xs), np.array(ys), np.array(hs), np.array(ks),
                   closed=closed, segments=segments, spacing=spacing)

    @classmethod
    def from_points(cls, x: Sequence[float], y: Sequence[float], *, spacing: float = DEFAULT_SPACING,
                    closed: bool = False) -> "Centerline":
        """A centerline through the given points (m), by an interpolating cubic spline.

        The points are joined by a cubic spline parameterised by chord length (periodic when
        ``closed``), which is then resampled at equal arc-length steps of at most ``spacing`` m.
        The curve passes through every given point; noisy points give a noisy curvature (smooth
        measured data first).

        Parameters
        ----------
        x, y : sequence of float
            The points (m, global frame), in driving order.
        spacing : float
            Largest vertex spacing (m) of the resampled curve.
        closed : bool
            The points form a loop (do not repeat the first point).

        Returns
        -------
        Centerline
            The curve.

        Raises
        ------
        InputError
            If the arrays differ in shape, are too short or not finite, points repeat, or the
            path reverses direction.
        """
        # lazy: scipy's submodules cost 0.2-2 s each at import (docs/architecture.md)
        from scipy.interpolate import CubicSpline

        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or y.shape != x.shape:
            raise InputError(f"from_points needs x and y as 1-D arrays of equal length, got shapes "
                             f"{x.shape} and {y.shape}")
        require_finite("x", x)
        require_finite("y", y)
        require_positive("spacing", spacing, "m")
        if closed and x.size > 1 and (x[0] != x[-1] or y[0] != y[-1]):
            x = np.append(x, x[0])
            y = np.append(y, y[0])
        if x.size < 2 or (closed and x.size < 4):
            raise InputError(f"from_points needs at least {4 if closed else 2} distinct points"
                             f"{' for a closed curve' if closed else ''}, got {x.size}")
        chord = np.hypot(np.diff(x), np.diff(y))
        if np.any(chord == 0):
            i = int(np.flatnonzero(chord == 0)[0])
            raise InputError(f"points {i} and {i + 1} coincide at ({x[i]!r}, {y[i]!r}); "
                             f"remove repeated points")
        _require_no_reversal(x, y, closed)
        u = np.concatenate([[0.0], np.cumsum(chord)])
        if x.size == 2:
            spline = CubicSpline(u, np.column_stack([x, y]), bc_type="natural")
        else:
            spline = CubicSpline(u, np.column_stack([x, y]), bc_type="periodic" if closed else "not-a-knot")
        d1 = spline.derivative(1)
        # arc length per knot interval by 8-point Gauss-Legendre on a fine sub-grid
        gx, gw = np.polynomial.legendre.leggauss(8)
        sub = max(4, math.ceil(u[-1] / spacing / max(1, u.size - 1)))
        fine = np.unique(np.concatenate([np.linspace(u[k], u[k + 1], sub + 1) for k in range(u.size - 1)]))
        a, b = fine[:-1], fine[1:]
        nodes = (0.5 * (b - a))[:, None] * gx[None, :] + (0.5 * (a + b))[:, None]
        speed = np.linalg.norm(d1(nodes.ravel()), axis=1).reshape(nodes.shape)
        arc = np.concatenate([[0.0], np.cumsum(0.5 * (b - a) * (speed @ gw))])
        length = arc[-1]
        count = max(1, math.ceil(length / spacing - 1e-9))
        target = np.linspace(0.0, length, count + 1)
        uq = np.interp(target, arc, fine)
        for _ in range(3):  # Newton on s(u) = target with ds/du = |c'(u)|; exact to ~1e-12 m
            k = np.clip(np.searchsorted(fine, uq, side="right") - 1, 0, fine.size - 2)
            s_now = arc[k] + _segment_arc(d1, fine[k], uq, gx, gw)
            uq = uq - (s_now - target) / np.linalg.norm(d1(uq), axis=1)
        uq[0], uq[-1] = u[0], u[-1]
        pts = spline(uq)
        tang = d1(uq)
        heading = np.unwrap(np.arctan2(tang[:, 1], tang[:, 0]))
        if closed:
            pts[-1] = pts[0]
        # curvature from the heading change, so that heading(s) is continuous with slope curvature(s)
        kappa = np.diff(heading) / np.diff(target)
        return cls(target, pts[:, 0], pts[:, 1], heading, kappa, closed=closed, segments=None,
                   spacing=spacing)

    # --- properties -----------------------------------------------------------------------------

    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return float(self.station[-1])

    @property
    def arrays(self) -> FrenetArrays:
        """The arrays :func:`frenet_point` takes, for callers in compiled (numba) code."""
        return FrenetArrays(self.station, self.x, self.y, self._tangent_x, self._tangent_y, self.closed)

    # --- evaluation -----------------------------------------------------------------------------

    def _eval(self, station):
        s = np.asarray(station, dtype=float)
        require_finite("station", s)
        flat = np.ascontiguousarray(s.ravel())
        out = _evaluate_batch(self.station, self.x, self.y, self._tangent_x, self._tangent_y,
                              self.closed, flat)
        return s.shape, out

    def position(self, station):
        """Point at ``station`` (m): ``(x, y)`` in m, each of the shape of ``station``.

        Parameters
        ----------
        station : float or array_like
            Station (m); a closed centerline wraps it.

        Returns
        -------
        x, y : numpy.ndarray
            Position (m), shaped like ``station``.
        """
        shape, out = self._eval(station)
        return out[:, 0].reshape(shape), out[:, 1].reshape(shape)

    def heading(self, station):
        """Tangent heading (rad, from +X, counter-clockwise, continuous along the curve).

        Interpolated linearly between vertices with slope :meth:`curvature`, so it is exact on
        segment-built centerlines and its derivative is the curvature. It differs from the
        direction of the Hermite curve's tangent (used by :meth:`to_cartesian`) by about
        ``(h k)**3 / 100`` rad (6e-7 rad for ``h = 0.5 m``, ``R = 12 m``).

        Parameters
        ----------
        station : float or array_like
            Station (m); a closed centerline wraps it.

        Returns
        -------
        numpy.ndarray
            Heading (rad), shaped like ``station``.
        """
        s = np.asarray(station, dtype=float)
        require_finite("station", s)
        flat = s.ravel()
        if self.closed:
            flat = flat - self.length * np.floor(flat / self.length)
        idx = self._interval_index(flat)
        heading = _interval_heading(self.vertex_heading[idx], self.interval_curvature[idx], self.station[idx], flat)
        if not self.closed:  # straight continuation beyond the ends
            heading = np.where(flat < 0, self.vertex_heading[0], heading)
            heading = np.where(flat > self.length, self.vertex_heading[-1], heading)
        return heading.reshape(s.shape)

    def curvature(self, station):
        """Curvature (1/m, positive turning left) of the vertex interval holding ``station``.

        Zero beyond the ends of an open centerline.

        Parameters
        ----------
        station : float or array_like
            Station (m); a closed centerline wraps it.

        Returns
        -------
        numpy.ndarray
            Curvature (1/m), shaped like ``station``.
        """
        s = np.asarray(station, dtype=float)
        require_finite("station", s)
        flat = s.ravel()
        k = self.interval_curvature[self._interval_index(flat)]
        if not self.closed:
            k = np.where((flat < 0) | (flat > self.length), 0.0, k)
        return k.reshape(s.shape)

    def _interval_index(self, flat):
        if self.closed:
            flat = flat - self.length * np.floor(flat / self.length)
        return np.clip(np.searchsorted(self.station, flat, side="right") - 1, 0, self.station.size - 2)

    def _interval_index_at(self, s: float) -> int:
        """:meth:`_interval_index` of one float station (bisect on the station list)."""
        stations = self._lists[0]
        if self.closed:
            length = stations[-1]
            s = s - length * math.floor(s / length)
        return min(max(bisect.bisect_right(stations, s) - 1, 0), len(stations) - 2)

    def heading_at(self, station: float) -> float:
        """:meth:`heading` of one station, as a float: the fast path for per-tick queries.

        The same numbers as :meth:`heading` (the same operations on the same floats, without
        numpy's per-call overhead).

        Parameters
        ----------
        station : float
            Station (m); a closed centerline wraps it.

        Returns
        -------
        float
            Heading (rad).

        Raises
        ------
        InputError
            If the station is not finite.
        """
        s = float(station)
        require_finite("station", s)
        stations, headings, curvatures = self._lists
        length = stations[-1]
        if self.closed:
            s = s - length * math.floor(s / length)
        elif s < 0:  # straight continuation beyond the ends
            return headings[0]
        elif s > length:
            return headings[-1]
        j = self._interval_index_at(s)
        return _interval_heading(headings[j], curvatures[j], stations[j], s)

    def curvature_at(self, station: float) -> float:
        """:meth:`curvature` of one station, as a float: the fast path for per-tick queries.

        Parameters
        ----------
        station : float
            Station (m); a closed centerline wraps it.

        Returns
        -------
        float
            Curvature (1/m); zero beyond the ends of an open centerline.

        Raises
        ------
        InputError
            If the station is not finite.
        """
        s = float(station)
        require_finite("station", s)
        stations, _, curvatures = self._lists
        if not self.closed and (s < 0 or s > stations[-1]):
            return 0.0
        return curvatures[self._interval_index_at(s)]

    # --- Frenet conversion ----------------------------------------------------------------------

    def to_cartesian(self, station, lateral_offset):
        """Global ``(x, y)`` (m) of Frenet ``(station, lateral_offset)`` (m, left positive).

        Arrays broadcast; the result has the broadcast shape.

        Parameters
        ----------
        station, lateral_offset : float or array_like
            Frenet coordinates (m).

        Returns
        -------
        x, y : numpy.ndarray
            Global position (m).
        """
        s, n = np.broadcast_arrays(np.asarray(station, dtype=float), np.asarray(lateral_offset, dtype=float))
        require_finite("lateral_offset", n)
        require_finite("station", s)
        x, y = _cartesian_batch(self.station, self.x, self.y, self._tangent_x, self._tangent_y, self.closed,
                                np.ascontiguousarray(s.ravel()), np.ascontiguousarray(n.ravel()))
        return x.reshape(s.shape), y.reshape(s.shape)

    def to_cartesian_point(self, station: float, lateral_offset: float) -> tuple[float, float]:
        """:meth:`to_cartesian` of one point, as floats: the fast path for per-tick queries.

        Parameters
        ----------
        station, lateral_offset : float
            Frenet coordinates (m, offset positive to the left).

        Returns
        -------
        x, y : float
            Global position (m).

        Raises
        ------
        InputError
            If a coordinate is not finite.
        """
        s, n = float(station), float(lateral_offset)
        require_finite("lateral_offset", n)
        require_finite("station", s)
        return _cartesian_point(self.station, self.x, self.y, self._tangent_x, self._tangent_y, self.closed, s, n)

    def to_frenet(self, x, y):
        """Frenet ``(station, lateral_offset)`` (m) of global points ``(x, y)`` (m), vectorised.

        The station is that of the closest point of the curve (see the module docstring for the
        resolution); the lateral offset is positive to the left of the direction of travel.
        Arrays broadcast; the result has the broadcast shape.

        Parameters
        ----------
        x, y : float or array_like
            Global points (m).

        Returns
        -------
        station, lateral_offset : numpy.ndarray
            Frenet coordinates (m).
        """
        xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        require_finite("x", xa)
        require_finite("y", ya)
        shape = xa.shape
        xf = np.ascontiguousarray(xa.ravel())
        yf = np.ascontiguousarray(ya.ravel())
        _, hints = self._tree.query(np.column_stack([xf, yf]))
        s, n = _frenet_batch(self.station, self.x, self.y, self._tangent_x, self._tangent_y,
                             self.closed, xf, yf, np.asarray(hints, dtype=np.int64))
        return s.reshape(shape), n.reshape(shape)

    def nearest_vertex(self, x: float, y: float) -> int:
        """Index of the vertex nearest to the point (global search; a hint for the scalar path).

        Parameters
        ----------
        x, y : float
            The point (m).

        Returns
        -------
        int
            The vertex index.
        """
        return int(self._tree.query([float(x), float(y)])[1])

    def to_frenet_scalar(self, x: float, y: float, hint_index: int = -1):
        """``(station, lateral_offset, index)`` of one point, warm-started at ``hint_index``.

        For 100-1000 Hz loops: pass the ``index`` returned by the previous call; the search
        then walks one or two vertices and runs two or three Newton steps. A negative
        ``hint_index`` (the default) does a global search first. Compiled code can call
        :func:`frenet_point` with :attr:`arrays` directly.

        Parameters
        ----------
        x, y : float
            The point (m).
        hint_index : int
            The ``index`` of the previous call, or negative for a global search.

        Returns
        -------
        station, lateral_offset : float
            Frenet coordinates (m).
        index : int
            The vertex interval of the foot point, the next call's hint.
        """
        if hint_index is None or hint_index < 0:
            hint_index = self.nearest_vertex(x, y)
        s, n, j = frenet_point(self.station, self.x, self.y, self._tangent_x, self._tangent_y,
                               self.closed, float(x), float(y), int(hint_index))
        return float(s), float(n), int(j)

    # --- derived curves -------------------------------------------------------------------------

    def offset(self, lateral_offset: float) -> "Centerline":
        """The parallel curve at ``lateral_offset`` m (left positive), for example a lane center.

        Stations are re-measured along the new curve: each interval of length ``h`` and curvature
        ``k`` becomes ``h (1 - n k)`` long with curvature ``k / (1 - n k)`` (exact for arcs).

        Parameters
        ----------
        lateral_offset : float
            Offset (m, left positive), smaller than the smallest radius on its side.

        Returns
        -------
        Centerline
            The parallel curve.

        Raises
        ------
        InputError
            If the offset crosses a center of curvature.
        """
        n = float(lateral_offset)
        require_finite("lateral_offset", n)
        factor = 1.0 - n * self.interval_curvature
        if np.any(factor <= 0):
            k = float(np.max(np.abs(self.interval_curvature)))
            raise InputError(f"lateral_offset {n} m crosses the center of curvature (smallest radius "
                             f"{1 / k:.3f} m); use an offset below that radius")
        x, y = self.to_cartesian(self.station, np.full(self.station.shape, n))
        station = np.concatenate([[0.0], np.cumsum(np.diff(self.station) * factor)])
        return Centerline(station, x, y, self.vertex_heading, self.interval_curvature / factor,
                          closed=self.closed, segments=None, spacing=self.spacing)


def _segment_arc(d1, u0, u1, gx, gw):
    """Arc length of the spline from u0 to u1 (arrays) by Gauss-Legendre."""
    half = 0.5 * (u1 - u0)
    mid = 0.5 * (u1 + u0)
    nodes = half[:, None] * gx[None, :] + mid[:, None]
    speed = np.linalg.norm(d1(nodes.ravel()), axis=1).reshape(nodes.shape)
    return half * (speed @ gw)


# --- turns ---------------------------------------------------------------------------------------

class Turn(NamedTuple):
    """One turn: a maximal run of same-sign curvature.

    Attributes
    ----------
    start_station, end_station : float
        Where the turn starts and ends (m).
    angle : float
        Total turning angle (rad), positive left.

    Examples
    --------
    >>> Turn(10.0, 41.4, -1.2).direction
    'right'
    """

    start_station: float
    end_station: float
    angle: float  # rad, positive = left

    @property
    def direction(self) -> str:
        return "left" if self.angle > 0 else "right"


def turns(centerline: Centerline, *, min_curvature: float = 1e-3, min_angle: float = math.radians(10.0)):
    """The turns of a centerline, from the sign of its curvature.

    A turn is a maximal run of vertex intervals whose curvature exceeds ``min_curvature``
    (1/m; 1e-3 = radius 1 km) with one sign, turning by at least ``min_angle`` (rad) in total;
    a compound curve (two radii, same direction, nothing straight between) is one turn.

    Parameters
    ----------
    centerline : Centerline
        The curve.
    min_curvature : float
        Curvature threshold (1/m); default 1e-3.
    min_angle : float
        Smallest total angle of a turn (rad); default 10 deg.

    Returns
    -------
    list of Turn
        In station order.

    Examples
    --------
    >>> import math
    >>> line = Centerline.from_segments([Straight(10.0), Arc(20.0, math.pi / 2)])
    >>> [(t.direction, round(t.start_station, 6), round(t.angle, 6)) for t in turns(line)]
    [('left', 10.0, 1.570796)]
    """
    require_positive("min_curvature", min_curvature, "1/m", allow_zero=True)
    require_positive("min_angle", min_angle, "rad", allow_zero=True)
    k = centerline.interval_curvature
    h = np.diff(centerline.station)
    sign = np.where(k > min_curvature, 1, np.where(k < -min_curvature, -1, 0))
    change = np.flatnonzero(np.diff(sign) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [sign.size]])
    runs = [(a, b) for a, b in zip(starts, ends) if sign[a] != 0]
    if centerline.closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == sign.size \
            and sign[0] == sign[-1]:
        # a turn across the start of a loop is one turn
        last = runs.pop()
        first = runs.pop(0)
        runs.append((last[0], first[1] + sign.size))
    out = []
    for a, b in runs:
        idx = np.arange(a, b) % sign.size
        angle = float(np.sum(k[idx] * h[idx]))
        if abs(angle) >= min_angle:
            s0 = float(centerline.station[a % sign.size])
            s1 = float(centerline.station[b % sign.size] if b % sign.size else centerline.station[-1])
            out.append(Turn(s0, s1, angle))
    return out


def count_turns(centerline: Centerline, **options) -> tuple[int, int]:
    """``(left, right)``: the number of left and right turns (see :func:`turns` for options).

    Parameters
    ----------
    centerline : Centerline
        The curve.
    **options
        ``min_curvature``, ``min_angle`` of :func:`turns`.

    Returns
    -------
    left, right : int
        The counts.

    Examples
    --------
    >>> import math
    >>> count_turns(Centerline.from_segments([Arc(20.0, math.pi / 2), Straight(5.0), Arc(20.0, -1.0)]))
    (1, 1)
    """
    ts = turns(centerline, **options)
    left = sum(1 for t in ts if t.angle > 0)
    return left, len(ts) - left
