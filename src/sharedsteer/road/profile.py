"""Road profiles: lateral and longitudinal slope, crown, and cleats (spec 4.4.1).

Coordinates are the road's Frenet ``(station, lateral_offset)`` (m). Signs (docs/conventions.md):

* lateral slope ``theta`` (rad) > 0: the surface falls towards -y, the right side is lower, so the
  height rises to the left, ``dz/dn = tan(theta)``;
* longitudinal slope ``phi`` (rad) > 0: the road climbs in the direction of increasing station,
  ``dz/ds = tan(phi)`` on the reference line ``n = 0``.

A :class:`RoadProfile` combines three piecewise-linear tables and a set of cleats:

* ``lateral_slope_table``: the bank ``theta_s(s)`` as a function of station; a cross-section at
  station ``s`` is the straight line ``z = n tan(theta_s(s))``;
* ``cross_slope_table``: a slope ``theta_c(n)`` as a function of lateral offset (a crown, a camber),
  added to the bank through the tangents: ``tan(theta) = tan(theta_s(s)) + tan(theta_c(n))``;
* ``longitudinal_slope_table``: the grade ``phi(s)``;
* ``cleats``: :class:`Cleat` strips on top of the surface;
* ``potholes``: :class:`Pothole` rectangular depressions below it.

So ``height_at(s, n) = Z_long(s) + n tan(theta_s(s)) + Z_cross(n) + cleat height - pothole depth`` with
``Z_long(s) = integral_0^s tan(phi)`` and ``Z_cross(n) = integral_0^n tan(theta_c)``, both in closed
form (``integral of tan`` over a linear piece is a difference of ``log cos``); the height is 0 at
``(0, 0)``. Tables hold their end values beyond their ends.

Cleats
------
``Cleat(station, height, length, angle)``: a flat-topped strip ``height`` m tall and ``length`` m
long across the strip (its extent along the normal to its edges). Its leading edge crosses the
reference line ``n = 0`` at ``station``; ``angle`` (rad) is the angle between the strip's edges and
the road's transverse direction, 0 = transverse (perpendicular to travel). A point is on the strip
when ``0 <= (s - station) cos(angle) - n sin(angle) <= length``: with ``angle > 0`` the leading edge
lies further ahead on the left (``s = station + n tan(angle)``). A wheel heading ``psi`` relative to
the road then meets the strip at the impact angle ``psi + angle``, the convention of
:mod:`sharedsteer.models.enveloping`, which takes these cleats as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sharedsteer.datafile import read_data_file
from sharedsteer.errors import InputError, require_finite, require_known_keys, require_positive
from sharedsteer.params import param, validate

__all__ = ["Cleat", "CleatStripParams", "CrownedRoadParams", "PiecewiseLinear", "PROFILE_FORMAT", "Pothole",
           "RoadProfile", "banked_road", "cleat_strip", "crowned_road", "flat_road", "load_profile",
           "parse_profile", "profile_to_dict"]

PROFILE_FORMAT = "sharedsteer-profile/1"
_MAX_SLOPE = math.radians(60.0)  # beyond this tan() grows without bound; no road is this steep


@dataclass(frozen=True)
class PiecewiseLinear:
    """A piecewise-linear table ``values(abscissa)``, holding its end values beyond its ends.

    ``abscissa`` must increase strictly; a single point gives a constant.

    Parameters
    ----------
    abscissa : sequence of float
        The table's abscissae (unit of the caller, m for stations and offsets).
    values : sequence of float
        The values there (rad for the slope tables), one per abscissa.

    Raises
    ------
    InputError
        If the table is empty, not finite, the lengths differ or the abscissae do not increase.

    Examples
    --------
    >>> t = PiecewiseLinear((0.0, 10.0), (0.0, 1.0))
    >>> float(t(5.0)), float(t(20.0))   # interpolated; held beyond the end
    (0.5, 1.0)
    """

    abscissa: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self):
        x = tuple(float(v) for v in np.atleast_1d(np.asarray(self.abscissa, dtype=float)))
        y = tuple(float(v) for v in np.atleast_1d(np.asarray(self.values, dtype=float)))
        if not x or len(x) != len(y):
            raise InputError(f"a table needs as many values as abscissae (at least one), got {len(x)} "
                             f"abscissae and {len(y)} values")
        require_finite("table abscissa", x)
        require_finite("table values", y)
        d = np.diff(x)
        if np.any(d <= 0):
            i = int(np.flatnonzero(d <= 0)[0])
            raise InputError(f"table abscissae must increase strictly; entry {i + 1} is {x[i + 1]!r} "
                             f"after {x[i]!r}")
        object.__setattr__(self, "abscissa", x)
        object.__setattr__(self, "values", y)

    @classmethod
    def constant(cls, value: float) -> "PiecewiseLinear":
        """A table of one point: ``value`` everywhere.

        Parameters
        ----------
        value : float
            The constant.

        Returns
        -------
        PiecewiseLinear
            The table.
        """
        return cls((0.0,), (float(value),))

    def __call__(self, x):
        xa = np.asarray(x, dtype=float)
        return np.interp(xa, self.abscissa, self.values)

    def integral_of_tan(self, x):
        """``integral_0^x tan(values(t)) dt`` (exact for the linear pieces), vectorised.

        Parameters
        ----------
        x : float or array_like
            Upper limit (unit of the abscissa).

        Returns
        -------
        numpy.ndarray
            The integral, shaped like ``x``: a height (m) for a slope table over stations.
        """
        xk = np.asarray(self.abscissa)
        vk = np.asarray(self.values)
        xa = np.asarray(x, dtype=float)
        if xk.size == 1:
            return xa * math.tan(vk[0])
        cum = np.concatenate([[0.0], np.cumsum(_tan_integral(vk[:-1], vk[1:], np.diff(xk)))])

        def primitive(t):
            # from abscissa[0]: linear pieces inside, straight continuation outside
            k = np.clip(np.searchsorted(xk, t, side="right") - 1, 0, xk.size - 2)
            inside_ = (t >= xk[0]) & (t <= xk[-1])
            tt = np.clip(t, xk[0], xk[-1])
            frac = tt - xk[k]
            v_at = vk[k] + (vk[k + 1] - vk[k]) * frac / (xk[k + 1] - xk[k])
            val = cum[k] + _tan_integral(vk[k], v_at, frac)
            below = (t - xk[0]) * math.tan(vk[0])
            above = cum[-1] + (t - xk[-1]) * math.tan(vk[-1])
            return np.where(inside_, val, np.where(t < xk[0], below, above))

        return primitive(xa) - primitive(np.zeros(()))


def _tan_integral(v0, v1, length):
    """integral of tan over a piece where the angle goes linearly from v0 to v1 over ``length``."""
    v0 = np.asarray(v0, dtype=float)
    v1 = np.asarray(v1, dtype=float)
    dv = v1 - v0
    small = np.abs(dv) < 1e-9
    safe = np.where(small, 1.0, dv)
    exact = length * (np.log(np.cos(v0)) - np.log(np.cos(v1))) / safe
    # for tiny dv, the midpoint rule (error O(dv^2))
    return np.where(small, length * np.tan(0.5 * (v0 + v1)), exact)


@dataclass(frozen=True)
class Cleat:
    """A flat-topped strip on the road (see the module docstring for the geometry and angle sign).

    Parameters
    ----------
    station : float
        Station (m) where the leading edge crosses the reference line ``n = 0``.
    height : float
        Height (m) above the surface, > 0.
    length : float
        Extent (m) across the strip (normal to its edges), > 0.
    angle : float
        Angle (rad) of the edges from the road's transverse direction; 0 = transverse.

    Raises
    ------
    InputError
        If a value is not finite, the height or length not > 0, or the angle beyond 1.5 rad.

    Examples
    --------
    >>> Cleat(10.0, 0.02, 0.04).covers([10.02, 10.05], 0.0).tolist()   # on and past the 4 cm strip
    [True, False]
    """

    station: float
    height: float
    length: float
    angle: float = 0.0

    def __post_init__(self):
        require_finite("Cleat.station", self.station)
        require_positive("Cleat.height", self.height, "m")
        require_positive("Cleat.length", self.length, "m")
        require_finite("Cleat.angle", self.angle)
        if abs(self.angle) >= 1.5:
            raise InputError(f"Cleat.angle must be within +-1.5 rad of transverse (0 = transverse to "
                             f"travel), got {self.angle}; a cleat along the road is not a cleat")

    def covers(self, station, lateral_offset):
        """True where ``(station, lateral_offset)`` (m) is on the strip.

        Parameters
        ----------
        station, lateral_offset : float or array_like
            Frenet coordinates (m), broadcastable.

        Returns
        -------
        numpy.ndarray of bool
            The broadcast shape.
        """
        d = ((np.asarray(station, dtype=float) - self.station) * math.cos(self.angle)
             - np.asarray(lateral_offset, dtype=float) * math.sin(self.angle))
        return (d >= 0.0) & (d <= self.length)


@dataclass(frozen=True)
class Pothole:
    """A flat-bottomed rectangular depression in the road.

    Parameters
    ----------
    station : float
        Station (m) of its leading edge.
    depth : float
        Depth (m) below the surface, > 0.
    length : float
        Extent (m) along the road, > 0.
    lateral_offset : float
        Lateral offset (m, left positive) of its middle.
    width : float
        Extent (m) across the road, > 0; ``inf`` (the default) spans the whole road.

    Raises
    ------
    InputError
        If a value is not finite (the width may be ``inf``) or not > 0 where it must be.

    Examples
    --------
    >>> Pothole(5.0, 0.05, 1.0, width=2.0).covers([5.5, 5.5], [0.0, 1.5]).tolist()   # 1.5 m is beside it
    [True, False]
    """

    station: float
    depth: float
    length: float
    lateral_offset: float = 0.0
    width: float = math.inf

    def __post_init__(self):
        require_finite("Pothole.station", self.station)
        require_positive("Pothole.depth", self.depth, "m")
        require_positive("Pothole.length", self.length, "m")
        require_finite("Pothole.lateral_offset", self.lateral_offset)
        if not (isinstance(self.width, (int, float)) and self.width > 0) or math.isnan(self.width):
            raise InputError(f"Pothole.width must be > 0 m (inf spans the road), got {self.width!r}")

    def covers(self, station, lateral_offset):
        """True where ``(station, lateral_offset)`` (m) is in the pothole.

        Parameters
        ----------
        station, lateral_offset : float or array_like
            Frenet coordinates (m), broadcastable.

        Returns
        -------
        numpy.ndarray of bool
            The broadcast shape.
        """
        ds = np.asarray(station, dtype=float) - self.station
        dn = np.abs(np.asarray(lateral_offset, dtype=float) - self.lateral_offset)
        return (ds >= 0.0) & (ds <= self.length) & (dn <= 0.5 * self.width)


@dataclass(frozen=True)
class RoadProfile:
    """Slopes and cleats of a road surface (see the module docstring).

    Parameters
    ----------
    lateral_slope_table : PiecewiseLinear
        Bank ``theta_s`` (rad) over station (m); default flat.
    longitudinal_slope_table : PiecewiseLinear
        Grade ``phi`` (rad) over station (m); default flat.
    cross_slope_table : PiecewiseLinear
        Cross slope ``theta_c`` (rad) over lateral offset (m); default flat.
    cleats : sequence of Cleat
        Strips on the surface, kept sorted by station.
    potholes : sequence of Pothole
        Depressions, kept sorted by station.
    name : str
        Free text.

    Raises
    ------
    InputError
        If a table is not a :class:`PiecewiseLinear`, a slope exceeds 60 deg, or a cleat or
        pothole has the wrong type.

    Examples
    --------
    >>> import math
    >>> p = crowned_road()
    >>> round(math.degrees(float(p.lateral_slope(0.0, -3.0))), 6)  # right of the crown: right side lower
    11.0
    >>> round(math.degrees(float(p.lateral_slope(0.0, 3.0))), 6)
    -11.0
    """

    lateral_slope_table: PiecewiseLinear = field(default_factory=lambda: PiecewiseLinear.constant(0.0))
    longitudinal_slope_table: PiecewiseLinear = field(default_factory=lambda: PiecewiseLinear.constant(0.0))
    cross_slope_table: PiecewiseLinear = field(default_factory=lambda: PiecewiseLinear.constant(0.0))
    cleats: tuple[Cleat, ...] = ()
    potholes: tuple[Pothole, ...] = ()
    name: str = ""

    def __post_init__(self):
        for name in ("lateral_slope_table", "longitudinal_slope_table", "cross_slope_table"):
            t = getattr(self, name)
            if not isinstance(t, PiecewiseLinear):
                raise InputError(f"RoadProfile.{name} must be a PiecewiseLinear table, got {type(t).__name__}")
            worst = max(abs(v) for v in t.values)
            if worst > _MAX_SLOPE:
                raise InputError(f"RoadProfile.{name} has a slope of {math.degrees(worst):.3g} deg; slopes "
                                 f"must be within +-60 deg (values are in rad)")
        cleats = tuple(self.cleats)
        for k, c in enumerate(cleats):
            if not isinstance(c, Cleat):
                raise InputError(f"RoadProfile.cleats[{k}] must be a Cleat, got {type(c).__name__}")
        object.__setattr__(self, "cleats", tuple(sorted(cleats, key=lambda c: c.station)))
        holes = tuple(self.potholes)
        for k, h in enumerate(holes):
            if not isinstance(h, Pothole):
                raise InputError(f"RoadProfile.potholes[{k}] must be a Pothole, got {type(h).__name__}")
        object.__setattr__(self, "potholes", tuple(sorted(holes, key=lambda h: h.station)))

    def lateral_slope(self, station, lateral_offset=0.0):
        """Lateral slope ``theta`` (rad, > 0 right side lower) at ``(station, lateral_offset)`` (m).

        Parameters
        ----------
        station : float or array_like
            Station (m).
        lateral_offset : float or array_like
            Lateral offset (m, left positive), broadcastable with ``station``; default 0.

        Returns
        -------
        numpy.ndarray
            ``theta`` (rad), the broadcast shape.
        """
        s, n = _pair(station, lateral_offset)
        return np.arctan(np.tan(self.lateral_slope_table(s)) + np.tan(self.cross_slope_table(n)))

    def longitudinal_slope(self, station):
        """Longitudinal slope ``phi`` (rad, > 0 uphill with increasing station) at ``station`` (m).

        Parameters
        ----------
        station : float or array_like
            Station (m).

        Returns
        -------
        numpy.ndarray
            ``phi`` (rad), shaped like ``station``.
        """
        s = np.asarray(station, dtype=float)
        require_finite("station", s)
        return self.longitudinal_slope_table(s)

    def cleat_height(self, station, lateral_offset=0.0):
        """Height (m) of the cleats at ``(station, lateral_offset)``: 0 off the strips.

        Parameters
        ----------
        station : float or array_like
            Station (m).
        lateral_offset : float or array_like
            Lateral offset (m, left positive), broadcastable with ``station``; default 0.

        Returns
        -------
        numpy.ndarray
            Height (m), the broadcast shape.
        """
        s, n = _pair(station, lateral_offset)
        out = np.zeros(np.broadcast(s, n).shape)
        for c in self.cleats:
            out = np.maximum(out, np.where(c.covers(s, n), c.height, 0.0))
        return out

    def pothole_depth(self, station, lateral_offset=0.0):
        """Depth (m, positive) of the potholes at ``(station, lateral_offset)``: 0 outside them.

        Parameters
        ----------
        station : float or array_like
            Station (m).
        lateral_offset : float or array_like
            Lateral offset (m, left positive), broadcastable with ``station``; default 0.

        Returns
        -------
        numpy.ndarray
            Depth (m), the broadcast shape.
        """
        s, n = _pair(station, lateral_offset)
        out = np.zeros(np.broadcast(s, n).shape)
        for h in self.potholes:
            out = np.maximum(out, np.where(h.covers(s, n), h.depth, 0.0))
        return out

    def height_at(self, station, lateral_offset):
        """Surface height (m) at ``(station, lateral_offset)`` (m), cleats and potholes included; 0 at (0, 0).

        Parameters
        ----------
        station, lateral_offset : float or array_like
            Frenet coordinates (m), broadcastable.

        Returns
        -------
        numpy.ndarray
            Height (m), the broadcast shape.
        """
        s, n = _pair(station, lateral_offset)
        return (self.longitudinal_slope_table.integral_of_tan(s) + n * np.tan(self.lateral_slope_table(s))
                + self.cross_slope_table.integral_of_tan(n) + self.cleat_height(s, n)
                - self.pothole_depth(s, n))

    def cleat_arrays(self):
        """``(station, height, length, angle)`` float arrays sorted by station (enveloping models).

        Returns
        -------
        station, height, length, angle : numpy.ndarray
            (m, m, m, rad), one entry per cleat.
        """
        rows = np.array([[c.station, c.height, c.length, c.angle] for c in self.cleats], dtype=float).reshape(-1, 4)
        return tuple(np.ascontiguousarray(rows[:, k]) for k in range(4))


def _pair(station, lateral_offset):
    s = np.asarray(station, dtype=float)
    n = np.asarray(lateral_offset, dtype=float)
    require_finite("station", s)
    require_finite("lateral_offset", n)
    return s, n


# --- the Chapter 4 roads -------------------------------------------------------------------------

@dataclass(frozen=True)
class CrownedRoadParams:
    """Experiment 1 of spec 4.4.1: a crowned road, 11 deg on both sides of the crown.

    Examples
    --------
    >>> import math
    >>> p = CrownedRoadParams()
    >>> round(math.degrees(p.slope), 6), p.half_width   # deg, m
    (11.0, 4.0)
    """

    slope: float = param(math.radians(11.0), "rad", "spec 4.4.1 experiment 1 (11 deg each side)", positive=True)
    half_width: float = param(4.0, "m", "chosen: one 4 m lane on each side of the crown; the spec "
                              "gives no width", positive=True)
    crown_width: float = param(1.0, "m", "chosen: a real crown is rounded; the two planes are joined "
                               "over 1 m (less than a 1.6 m wheel track)", positive=True)

    def __post_init__(self):
        validate(self)
        if self.crown_width >= 2 * self.half_width:
            raise InputError(f"crown_width must be below 2 * half_width = {2 * self.half_width} m, "
                             f"got {self.crown_width}")


def crowned_road(params: CrownedRoadParams | None = None) -> RoadProfile:
    """A crowned road: the crown on ``n = 0``, ``+slope`` to its right, ``-slope`` to its left.

    Both sides fall away from the crown: on the right (n < 0) the right side is lower
    (theta > 0), on the left the left side is lower (theta < 0). The planes hold their slope
    beyond ``half_width`` and meet over ``crown_width``.

    Parameters
    ----------
    params : CrownedRoadParams, optional
        Default ``CrownedRoadParams()``.

    Returns
    -------
    RoadProfile
        The profile.

    Examples
    --------
    >>> road = crowned_road()
    >>> float(road.height_at(0.0, 0.0)), round(float(road.height_at(0.0, -3.0)), 4)   # m: it falls away
    (0.0, -0.5342)
    """
    p = params or CrownedRoadParams()
    c = 0.5 * p.crown_width
    table = PiecewiseLinear((-p.half_width, -c, c, p.half_width), (p.slope, p.slope, -p.slope, -p.slope))
    return RoadProfile(cross_slope_table=table, name="crowned road (spec 4.4.1 experiment 1)")


def banked_road(slope: float = math.radians(11.0)) -> RoadProfile:
    """Experiment 2 of spec 4.4.1: a constant lateral slope (rad; default 11 deg, right side lower).

    The spec does not say which side was lower; pass a negative slope for the left side.

    Parameters
    ----------
    slope : float
        Lateral slope ``theta`` (rad), > 0 right side lower.

    Returns
    -------
    RoadProfile
        The profile.

    Examples
    --------
    >>> round(float(banked_road().height_at(0.0, 1.0)), 5)   # tan(11 deg) m, 1 m to the left
    0.19438
    """
    require_finite("slope", slope)
    return RoadProfile(lateral_slope_table=PiecewiseLinear.constant(slope),
                       name="constant lateral slope (spec 4.4.1 experiment 2)")


@dataclass(frozen=True)
class CleatStripParams:
    """Experiment 3 of spec 4.4.1: thirteen transverse metal cleats.

    Raises
    ------
    InputError
        If a value is out of range or the spacing does not exceed the cleat length.

    Examples
    --------
    >>> p = CleatStripParams()
    >>> len(p.heights), p.length, p.spacing   # -, m, m
    (13, 0.04, 5.0)
    """

    heights: tuple[float, ...] = param((0.01,) * 4 + (0.02,) * 5 + (0.03,) * 4, "m",
                                       "spec 4.4.1 experiment 3: four 1 cm, five 2 cm, four 3 cm")
    length: float = param(0.04, "m", "spec 4.4.1 experiment 3 (all 4 cm long)", positive=True)
    angle: float = param(0.0, "rad", "spec 4.4.1 experiment 3 (transverse to the road)")
    first_station: float = param(20.0, "m", "chosen: a 20 m run-in to settle the slalom before the first cleat")
    spacing: float = param(5.0, "m", "chosen: the spec gives none; 5 m is longer than a mid-size SUV's "
                           "~2.9 m wheelbase so each axle meets one cleat at a time, and at 30 km/h leaves "
                           "0.6 s between impacts for the tire transients to decay", positive=True)

    def __post_init__(self):
        validate(self)
        heights = tuple(float(h) for h in self.heights)
        for k, h in enumerate(heights):
            require_positive(f"heights[{k}]", h, "m")
        object.__setattr__(self, "heights", heights)
        if self.spacing <= self.length:
            raise InputError(f"spacing must exceed the cleat length {self.length} m, got {self.spacing}")


def cleat_strip(params: CleatStripParams | None = None) -> RoadProfile:
    """A flat road with the cleats of spec 4.4.1 experiment 3, one every ``spacing`` m.

    Parameters
    ----------
    params : CleatStripParams, optional
        Default ``CleatStripParams()``.

    Returns
    -------
    RoadProfile
        The profile.

    Examples
    --------
    >>> road = cleat_strip()
    >>> len(road.cleats), road.cleats[-1].station, float(road.cleat_height(20.02, 0.0))   # -, m, m
    (13, 80.0, 0.01)
    """
    p = params or CleatStripParams()
    cleats = tuple(Cleat(p.first_station + k * p.spacing, h, p.length, p.angle) for k, h in enumerate(p.heights))
    return RoadProfile(cleats=cleats, name="cleats (spec 4.4.1 experiment 3)")


def flat_road() -> RoadProfile:
    """A flat road without cleats.

    Returns
    -------
    RoadProfile
        The profile, named ``flat``.

    Examples
    --------
    >>> float(flat_road().height_at(3.0, 1.0))
    0.0
    """
    return RoadProfile(name="flat")


# --- profile files -------------------------------------------------------------------------------

_TABLES = {"lateral_slope": ("lateral_slope_table", "station"),
           "longitudinal_slope": ("longitudinal_slope_table", "station"),
           "cross_slope": ("cross_slope_table", "lateral_offset")}


def load_profile(path: str | Path) -> RoadProfile:
    """Read a profile file (JSON or TOML, docs/road.md) into a :class:`RoadProfile`.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    RoadProfile
        The profile.

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "cleats.json"
    >>> _ = path.write_text(json.dumps(profile_to_dict(cleat_strip())))
    >>> len(load_profile(path).cleats)
    13
    """
    p = Path(path)
    data = read_data_file(p, "profile file")
    return parse_profile(data, source=str(p))


def parse_profile(data: Any, *, source: str = "profile") -> RoadProfile:
    """A :class:`RoadProfile` from the parsed content of a profile file (a dict).

    Parameters
    ----------
    data : dict
        The file's content (format in docs/road.md).
    source : str
        Name of the file, for messages.

    Returns
    -------
    RoadProfile
        The profile.

    Raises
    ------
    InputError
        One line naming ``source``, the offending key and the fix.

    Examples
    --------
    >>> parse_profile({"format": "sharedsteer-profile/1",
    ...                "cleats": [{"station": 10.0, "height": 0.02, "length": 0.04}]}).cleats
    (Cleat(station=10.0, height=0.02, length=0.04, angle=0.0),)
    """
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be an object/table, got {type(data).__name__}")
    if data.get("format") != PROFILE_FORMAT:
        raise InputError(f"{source}: 'format' must be {PROFILE_FORMAT!r}, got {data.get('format')!r}")
    known = {"format", "name", "description", "cleats", "potholes", *_TABLES}
    require_known_keys(source, data, sorted(known), word="allowed")
    kwargs: dict[str, Any] = {"name": str(data.get("name", ""))}
    for key, (attr, axis) in _TABLES.items():
        if key not in data:
            continue
        t = data[key]
        if not isinstance(t, dict):
            raise InputError(f"{source}: {key} must be an object with '{axis}' and 'slope_deg' or 'slope_rad'")
        require_known_keys(f"{source}: {key}", t, (axis, "slope_deg", "slope_rad"), word="allowed")
        if ("slope_deg" in t) == ("slope_rad" in t):
            raise InputError(f"{source}: {key} needs exactly one of slope_deg or slope_rad")
        unit = "slope_deg" if "slope_deg" in t else "slope_rad"
        xs = _numbers(source, f"{key}.{axis}", t.get(axis))
        ys = _numbers(source, f"{key}.{unit}", t[unit])
        if len(xs) != len(ys):
            raise InputError(f"{source}: {key}.{axis} has {len(xs)} values but {key}.{unit} has {len(ys)}")
        if unit == "slope_deg":
            ys = [math.radians(v) for v in ys]
        try:
            kwargs[attr] = PiecewiseLinear(tuple(xs), tuple(ys))
        except InputError as exc:
            raise InputError(f"{source}: {key}: {exc}") from None
    cleats = []
    raw = data.get("cleats", [])
    if not isinstance(raw, list):
        raise InputError(f"{source}: cleats must be a list of {{station, height, length, angle_deg}}")
    for k, c in enumerate(raw):
        where = f"cleats[{k}]"
        if not isinstance(c, dict):
            raise InputError(f"{source}: {where} must be an object, got {c!r}")
        require_known_keys(f"{source}: {where}", c, ("station", "height", "length", "angle_deg", "angle_rad"),
                           word="allowed")
        missing = [m for m in ("station", "height", "length") if m not in c]
        if missing:
            raise InputError(f"{source}: {where} needs {', '.join(missing)} (m)")
        if "angle_deg" in c and "angle_rad" in c:
            raise InputError(f"{source}: {where} gives both angle_deg and angle_rad; keep one")
        angle = (math.radians(_number(source, f"{where}.angle_deg", c["angle_deg"])) if "angle_deg" in c
                 else _number(source, f"{where}.angle_rad", c.get("angle_rad", 0.0)))
        vals = [_number(source, f"{where}.{m}", c[m]) for m in ("station", "height", "length")]
        try:
            cleats.append(Cleat(*vals, angle))
        except InputError as exc:
            raise InputError(f"{source}: {where}: {exc}") from None
    kwargs["cleats"] = tuple(cleats)
    holes = []
    raw = data.get("potholes", [])
    if not isinstance(raw, list):
        raise InputError(f"{source}: potholes must be a list of {{station, depth, length, lateral_offset, width}}")
    allowed = ("station", "depth", "length", "lateral_offset", "width")
    for k, h in enumerate(raw):
        where = f"potholes[{k}]"
        if not isinstance(h, dict):
            raise InputError(f"{source}: {where} must be an object, got {h!r}")
        require_known_keys(f"{source}: {where}", h, allowed, word="allowed")
        missing = [m for m in ("station", "depth", "length") if m not in h]
        if missing:
            raise InputError(f"{source}: {where} needs {', '.join(missing)} (m)")
        vals = {m: _number(source, f"{where}.{m}", h[m]) for m in allowed[:4] if m in h}
        if "width" in h:  # null or absent = spans the road
            vals["width"] = math.inf if h["width"] is None else _number(source, f"{where}.width", h["width"])
        try:
            holes.append(Pothole(**vals))
        except InputError as exc:
            raise InputError(f"{source}: {where}: {exc}") from None
    kwargs["potholes"] = tuple(holes)
    try:
        return RoadProfile(**kwargs)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None


def profile_to_dict(profile: RoadProfile) -> dict:
    """The profile-file content (a dict for JSON, angles in rad) that :func:`parse_profile` reads back.

    Parameters
    ----------
    profile : RoadProfile
        The profile.

    Returns
    -------
    dict
        JSON-ready content of a profile file.

    Examples
    --------
    >>> road = cleat_strip()
    >>> parse_profile(profile_to_dict(road)).cleats == road.cleats
    True
    """
    out: dict[str, Any] = {"format": PROFILE_FORMAT, "name": profile.name}
    for key, (attr, axis) in _TABLES.items():
        t = getattr(profile, attr)
        out[key] = {axis: list(t.abscissa), "slope_rad": list(t.values)}
    out["cleats"] = [{"station": c.station, "height": c.height, "length": c.length, "angle_rad": c.angle}
                     for c in profile.cleats]
    out["potholes"] = [{"station": h.station, "depth": h.depth, "length": h.length,
                        "lateral_offset": h.lateral_offset, "width": None if math.isinf(h.width) else h.width}
                       for h in profile.potholes]
    return out


def _numbers(source, key, value) -> list[float]:
    if not isinstance(value, list) or not value:
        raise InputError(f"{source}: {key} must be a non-empty list of numbers, got {value!r}")
    out = []
    for k, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{source}: {key}[{k}] must be a finite number, got {v!r}")
        out.append(float(v))
    return out


def _number(source, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{source}: {key} must be a finite number, got {value!r}")
    return float(value)
