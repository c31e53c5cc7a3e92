"""Track files and the tracks of the two studies.

A track file is JSON (``.json``) or TOML (``.toml``) describing a centerline (by segments or by
points) and the road around it; docs/road.md gives the format. The shipped tracks live in
``sharedsteer/data/tracks/``:

* :func:`chapter2_track` - spec 2.2.2: an 850 m course with 5 left and 4 right turns, an 8 m road
  with a dashed centerline and 6 m shoulders; the ego path is the centerline. The spec gives no
  radii or layout: the file documents the chosen ones.
* :func:`chapter3_road` - spec 3.2.2 and 3.2.6: a 6 km two-way road, two 4 m lanes, driving in the
  right lane, navigated clockwise (Fig. 3.2c), with gentle geometry chosen for 60 km/h.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from sharedsteer.datafile import read_data_file
from sharedsteer.errors import InputError, require_known_keys
from sharedsteer.road.centerline import Arc, Centerline, Straight, count_turns, turns
from sharedsteer.road.opendrive import read_xodr
from sharedsteer.road.road import Road

__all__ = ["chapter2_track", "chapter3_road", "count_turns", "load_track", "parse_track",
           "track_to_dict", "turns", "TRACK_FORMAT"]

TRACK_FORMAT = "sharedsteer-track/1"

_TOP_KEYS = {"format", "name", "description", "notes", "source", "closed", "spacing", "start",
             "segments", "points", "road"}
_ROAD_KEYS = {"lane_widths", "shoulder_width", "ego_lane", "lane_directions"}


def chapter2_track() -> Road:
    """The Chapter 2 course (spec 2.2.2): 850 m, 5 left and 4 right turns, 8 m road, 6 m shoulders.

    The ego path is the centerline (``ego_lane=None``); the obstacles stand on it.

    Returns
    -------
    Road
        The shipped course (one shared, immutable instance).

    Examples
    --------
    >>> road = chapter2_track()
    >>> round(road.centerline.length, 3), road.width, road.shoulder_width, count_turns(road.centerline)
    (850.0, 8.0, 6.0, (5, 4))
    """
    return _shipped("chapter2.json")


def chapter3_road() -> Road:
    """The Chapter 3 road (spec 3.2.2, 3.2.6): a 6 km closed two-way road, two 4 m lanes.

    Lane 0 (right, ``ego_lane``) runs with the station, lane 1 is the oncoming lane. The loop is
    driven clockwise, so the right lane is on the inside of every corner.

    Returns
    -------
    Road
        The shipped road (one shared, immutable instance).

    Examples
    --------
    >>> road = chapter3_road()
    >>> round(road.centerline.length, 1), road.lane_widths, road.ego_lane, road.centerline.closed
    (6000.0, (4.0, 4.0), 0, True)
    """
    return _shipped("chapter3.json")


@lru_cache(maxsize=None)
def _shipped(name: str) -> Road:
    # Roads are immutable, so one shared instance per process is safe.
    ref = resources.files("sharedsteer").joinpath("data", "tracks", name)
    return parse_track(json.loads(ref.read_text(encoding="utf-8")), source=f"shipped track {name}")


def load_track(path: str | Path) -> Road:
    """Read a track file (JSON or TOML, see docs/road.md) into a :class:`Road`; a ``.xodr`` path is
    imported as OpenDRIVE (:func:`sharedsteer.road.opendrive.read_xodr`, one road per file).

    Parameters
    ----------
    path : str or Path
        The file (``.json``, ``.toml`` or ``.xodr``).

    Returns
    -------
    Road
        The road.

    Raises
    ------
    InputError
        One line naming the file, the offending key and the fix.

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> track = {"format": "sharedsteer-track/1", "segments": [{"type": "straight", "length": 100.0}]}
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "straight.json"
    >>> _ = path.write_text(json.dumps(track))
    >>> load_track(path).centerline.length   # m
    100.0
    """
    p = Path(path)
    if p.suffix.lower() == ".xodr":  # an OpenDRIVE road, imported on the fly (road.opendrive)
        return read_xodr(p).road
    data = read_data_file(p, "track file")
    return parse_track(data, source=str(p))


def parse_track(data: Any, *, source: str = "track") -> Road:
    """A :class:`Road` from the parsed content of a track file (a dict).

    Parameters
    ----------
    data : dict
        The file's content (format in docs/road.md).
    source : str
        Name of the file, for messages.

    Returns
    -------
    Road
        The road.

    Raises
    ------
    InputError
        One line naming ``source``, the offending key and the fix.

    Examples
    --------
    >>> road = parse_track({"format": "sharedsteer-track/1",
    ...                     "segments": [{"type": "straight", "length": 100.0}],
    ...                     "road": {"lane_widths": [3.5, 3.5]}})
    >>> road.centerline.length, road.width   # m
    (100.0, 7.0)
    >>> parse_track({"format": "x"}, source="my.json")
    Traceback (most recent call last):
    ...
    sharedsteer.errors.InputError: my.json: 'format' must be 'sharedsteer-track/1', got 'x'
    """
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be an object/table, got {type(data).__name__}")
    fmt = data.get("format")
    if fmt != TRACK_FORMAT:
        raise InputError(f"{source}: 'format' must be {TRACK_FORMAT!r}, got {fmt!r}")
    require_known_keys(source, data, sorted(_TOP_KEYS), word="allowed")
    closed = data.get("closed", False)
    if not isinstance(closed, bool):
        raise InputError(f"{source}: 'closed' must be true or false, got {closed!r}")
    spacing = _number(source, "spacing", data.get("spacing", 0.5), positive=True)
    has_seg, has_pts = "segments" in data, "points" in data
    if has_seg == has_pts:
        raise InputError(f"{source}: give exactly one of 'segments' or 'points', got "
                         f"{'both' if has_seg else 'neither'}")
    if has_seg:
        start = data.get("start", {})
        if not isinstance(start, dict):
            raise InputError(f"{source}: 'start' must be an object with x, y and heading_deg or heading_rad")
        _no_unknown(source, "start", start, {"x", "y", "heading_deg", "heading_rad"})
        heading = _angle(source, "start", start, required=False)
        segments = _segments(source, data["segments"])
        try:
            line = Centerline.from_segments(
                segments, start_x=_number(source, "start.x", start.get("x", 0.0)),
                start_y=_number(source, "start.y", start.get("y", 0.0)), start_heading=heading,
                spacing=spacing, closed=closed, closure_tolerance=1e-6)
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
    else:
        if "start" in data:
            raise InputError(f"{source}: 'start' applies to 'segments' only; points give their own start")
        x, y = _points(source, data["points"])
        try:
            line = Centerline.from_points(x, y, spacing=spacing, closed=closed)
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
    road_cfg = data.get("road", {})
    if not isinstance(road_cfg, dict):
        raise InputError(f"{source}: 'road' must be an object with {', '.join(sorted(_ROAD_KEYS))}")
    _no_unknown(source, "road", road_cfg, _ROAD_KEYS)
    widths = road_cfg.get("lane_widths", [4.0, 4.0])
    if not isinstance(widths, list) or not widths:
        raise InputError(f"{source}: road.lane_widths must be a non-empty list of widths in m, got {widths!r}")
    widths = tuple(_number(source, f"road.lane_widths[{k}]", w, positive=True) for k, w in enumerate(widths))
    ego = road_cfg.get("ego_lane", 0)
    if ego is not None and (isinstance(ego, bool) or not isinstance(ego, int)):
        raise InputError(f"{source}: road.ego_lane must be a lane index (0 = rightmost) or null, got {ego!r}")
    directions = road_cfg.get("lane_directions")
    if directions is not None and not isinstance(directions, list):
        raise InputError(f"{source}: road.lane_directions must be a list of 1 and -1, got {directions!r}")
    name = data.get("name", "")
    description = data.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise InputError(f"{source}: 'name' and 'description' must be text")
    try:
        return Road(line, lane_widths=widths,
                    shoulder_width=_number(source, "road.shoulder_width", road_cfg.get("shoulder_width", 0.0),
                                           nonnegative=True),
                    ego_lane=ego, lane_directions=tuple(directions) if directions is not None else None,
                    name=name, description=description)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None


def track_to_dict(road: Road, *, name: str | None = None) -> dict:
    """The track-file content (a dict for JSON) of a segment-built road; :func:`parse_track` reads it back.

    A road built from points is written as its resampled points.

    Parameters
    ----------
    road : Road
        The road.
    name : str, optional
        The track's name; default the road's.

    Returns
    -------
    dict
        JSON-ready content of a track file.

    Examples
    --------
    >>> road = parse_track({"format": "sharedsteer-track/1", "segments": [{"type": "straight", "length": 100.0}]})
    >>> data = track_to_dict(road, name="straight")
    >>> data["segments"], parse_track(data).centerline.length
    ([{'type': 'straight', 'length': 100.0}], 100.0)
    """
    line = road.centerline
    out: dict[str, Any] = {"format": TRACK_FORMAT, "name": road.name if name is None else name,
                           "description": road.description, "closed": line.closed, "spacing": line.spacing}
    if line.segments is not None:
        out["start"] = {"x": float(line.x[0]), "y": float(line.y[0]),
                        "heading_rad": float(line.vertex_heading[0])}
        out["segments"] = [
            {"type": "straight", "length": s.length} if isinstance(s, Straight)
            else {"type": "arc", "radius": s.radius, "angle_rad": s.angle}
            for s in line.segments]
    else:
        m = line.x.size - 1 if line.closed else line.x.size
        out["points"] = {"x": line.x[:m].tolist(), "y": line.y[:m].tolist()}
    out["road"] = {"lane_widths": list(road.lane_widths), "shoulder_width": road.shoulder_width,
                   "ego_lane": road.ego_lane, "lane_directions": list(road.lane_directions)}
    return out


# --- parsing helpers ---------------------------------------------------------------------------

def _number(source, key, value, *, positive=False, nonnegative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{source}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{source}: {key} must be finite, got {v}")
    if positive and v <= 0:
        raise InputError(f"{source}: {key} must be > 0 (in m), got {v}")
    if nonnegative and v < 0:
        raise InputError(f"{source}: {key} must be >= 0 (in m), got {v}")
    return v


def _no_unknown(source, where, obj, known):
    require_known_keys(f"{source}: {where}", obj, sorted(known), word="allowed")


def _angle(source, where, obj, *, required=True, stem="heading") -> float:
    deg, rad = f"{stem}_deg", f"{stem}_rad"
    if deg in obj and rad in obj:
        raise InputError(f"{source}: {where} gives both {deg} and {rad}; keep one")
    if deg in obj:
        return math.radians(_number(source, f"{where}.{deg}", obj[deg]))
    if rad in obj:
        return _number(source, f"{where}.{rad}", obj[rad])
    if required:
        raise InputError(f"{source}: {where} needs {deg} or {rad} (positive = left turn)")
    return 0.0


def _segments(source, raw):
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{source}: 'segments' must be a non-empty list of "
                         f"{{type: straight, length}} / {{type: arc, radius, angle_deg}} items")
    out = []
    for k, seg in enumerate(raw):
        where = f"segments[{k}]"
        if not isinstance(seg, dict):
            raise InputError(f"{source}: {where} must be an object, got {seg!r}")
        kind = seg.get("type")
        if kind == "straight":
            _no_unknown(source, where, seg, {"type", "length"})
            if "length" not in seg:
                raise InputError(f"{source}: {where} (straight) needs 'length' in m")
            out.append(Straight(_number(source, f"{where}.length", seg["length"], positive=True)))
        elif kind == "arc":
            _no_unknown(source, where, seg, {"type", "radius", "angle_deg", "angle_rad"})
            if "radius" not in seg:
                raise InputError(f"{source}: {where} (arc) needs 'radius' in m")
            radius = _number(source, f"{where}.radius", seg["radius"], positive=True)
            angle = _angle(source, where, seg, stem="angle")
            if angle == 0:
                raise InputError(f"{source}: {where}.angle must be non-zero (positive = left); "
                                 f"use a straight segment instead")
            out.append(Arc(radius, angle))
        else:
            raise InputError(f"{source}: {where}.type must be 'straight' or 'arc', got {kind!r}")
    return out


def _points(source, raw):
    if isinstance(raw, dict):
        _no_unknown(source, "points", raw, {"x", "y"})
        x, y = raw.get("x"), raw.get("y")
        if not isinstance(x, list) or not isinstance(y, list):
            raise InputError(f"{source}: points needs lists 'x' and 'y' (m)")
        if len(x) != len(y):
            raise InputError(f"{source}: points.x has {len(x)} values but points.y has {len(y)}; give one y per x")
        pairs = list(zip(x, y))
    elif isinstance(raw, list):
        pairs = []
        for k, p in enumerate(raw):
            if not isinstance(p, list) or len(p) != 2:
                raise InputError(f"{source}: points[{k}] must be [x, y] in m, got {p!r}")
            pairs.append((p[0], p[1]))
    else:
        raise InputError(f"{source}: 'points' must be {{x: [...], y: [...]}} or a list of [x, y]")
    xs = [_number(source, f"points[{k}].x", px) for k, (px, _) in enumerate(pairs)]
    ys = [_number(source, f"points[{k}].y", py) for k, (_, py) in enumerate(pairs)]
    return xs, ys
