"""OpenDRIVE import and export: every plan-view geometry against an independent reader (pyxodr) and a
numerical integration written here, round trips of both study tracks, errors that name the element."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from sharedsteer.errors import InputError
from sharedsteer.road.centerline import Centerline
from sharedsteer.road.opendrive import parse_xodr, read_xodr, road_to_xodr, write_xodr
from sharedsteer.road.profile import PiecewiseLinear, RoadProfile
from sharedsteer.road.road import Road
from sharedsteer.road.tracks import chapter2_track, chapter3_road, load_track


def _end(kind, p, x, y, h, length, upto=None):
    """Pose at ``upto`` (default the end) of one geometry of ``length`` by quadrature (the test's own
    evaluation of the OpenDRIVE definitions); line, arc, spiral and poly3 only for ``upto``."""
    upto = length if upto is None else upto
    if kind in ("line", "arc", "spiral"):
        if kind == "line":
            k0 = k1 = 0.0
        elif kind == "arc":
            k0 = k1 = p["curvature"]
        else:
            k0, k1 = p["curvStart"], p["curvEnd"]
        theta = lambda s: h + k0 * s + (k1 - k0) * s * s / (2 * length)  # noqa: E731
        ex = x + quad(lambda s: math.cos(theta(s)), 0, upto, epsabs=1e-13, epsrel=1e-13)[0]
        ey = y + quad(lambda s: math.sin(theta(s)), 0, upto, epsabs=1e-13, epsrel=1e-13)[0]
        return ex, ey, theta(upto)
    if kind == "poly3":
        a, b, c, d = (p[n] for n in "abcd")
        dv = lambda u: b + 2 * c * u + 3 * d * u * u  # noqa: E731
        arc = lambda u: quad(lambda t: math.hypot(1.0, dv(t)), 0, u, epsabs=1e-13, epsrel=1e-13)[0]  # noqa: E731
        u = brentq(lambda u: arc(u) - upto, 0.0, upto, xtol=1e-14)
        lu, lv, lh = u, a + b * u + c * u * u + d * u ** 3, math.atan(dv(u))
    else:
        pe = 1.0 if p.get("pRange") == "normalized" else length
        lu = p["aU"] + p["bU"] * pe + p["cU"] * pe ** 2 + p["dU"] * pe ** 3
        lv = p["aV"] + p["bV"] * pe + p["cV"] * pe ** 2 + p["dV"] * pe ** 3
        lh = math.atan2(p["bV"] + 2 * p["cV"] * pe + 3 * p["dV"] * pe ** 2,
                        p["bU"] + 2 * p["cU"] * pe + 3 * p["dU"] * pe ** 2)
    c_, s_ = math.cos(h), math.sin(h)
    return x + c_ * lu - s_ * lv, y + s_ * lu + c_ * lv, h + lh


GEOMETRIES = [  # (kind, attributes, length): every planView type, spirals of both signs, both pRanges
    ("line", {}, 40.0),
    ("spiral", {"curvStart": 0.0, "curvEnd": 0.02}, 30.0),
    ("arc", {"curvature": 0.02}, 50.0),
    ("spiral", {"curvStart": 0.02, "curvEnd": -0.015}, 45.0),
    ("poly3", {"a": 0.0, "b": 0.0, "c": -0.004, "d": 4e-5}, 30.0),
    ("paramPoly3", {"aU": 0.0, "bU": 25.0, "cU": -0.5, "dU": 0.2, "aV": 0.0, "bV": 0.0, "cV": 1.2, "dV": -0.4,
                    "pRange": "normalized"}, 0.0),
    ("paramPoly3", {"aU": 0.0, "bU": 1.0, "cU": 0.0, "dU": 0.0, "aV": 0.0, "bV": 0.0, "cV": 0.002, "dV": -3e-5,
                    "pRange": "arcLength"}, 35.0),
    ("line", {}, 20.0),
]


def _param_poly_length(p):
    f = lambda t: math.hypot(p["bU"] + 2 * p["cU"] * t + 3 * p["dU"] * t * t,  # noqa: E731
                             p["bV"] + 2 * p["cV"] * t + 3 * p["dV"] * t * t)
    return quad(f, 0.0, 1.0, epsabs=1e-13)[0]


def _xodr(extra_lanes="", lateral="", elevation=True, revision=6, width_b=0.0):
    """A one-road file with all geometry types (starts chained by the test's quadrature)."""
    x, y, h, s = 10.0, -5.0, 0.3, 0.0
    rows, poses = [], []
    for kind, p, length in GEOMETRIES:
        if kind == "paramPoly3" and p["pRange"] == "normalized":
            length = _param_poly_length(p)  # s of a normalized paramPoly3: the file gives its length
        attrs = " ".join(f'{k}="{v!r}"' if isinstance(v, float) else f'{k}="{v}"' for k, v in p.items())
        rows.append(f'<geometry s="{s!r}" x="{x!r}" y="{y!r}" hdg="{h!r}" length="{length!r}"><{kind} {attrs}/></geometry>')
        poses.append((kind, p, x, y, h, s, length))
        x, y, h = _end(kind, p, x, y, h, length)
        s += length
    elev = ('<elevationProfile><elevation s="0.0" a="10.0" b="0.02" c="1e-4" d="0.0"/>'
            '<elevation s="120.0" a="13.84" b="0.044" c="-2e-4" d="1e-7"/></elevationProfile>') if elevation else ""
    lat = lateral or ('<lateralProfile><superelevation s="0.0" a="0.01" b="1e-4" c="0.0" d="0.0"/>'
                      '<superelevation s="100.0" a="0.02" b="-5e-5" c="0.0" d="0.0"/></lateralProfile>')
    text = f"""<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="{revision}" name="test"/>
<road name="all geometries" length="{s!r}" id="7" junction="-1">
<type s="0.0" type="rural"/>
<planView>{''.join(rows)}</planView>
{elev}{lat}
<lanes><laneOffset s="0.0" a="0.5" b="0.0" c="0.0" d="0.0"/>
<laneSection s="0.0">
<left><lane id="2" type="shoulder"><width sOffset="0" a="1.5" b="0" c="0" d="0"/></lane>
<lane id="1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></left>
<center><lane id="0" type="none"/></center>
<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="{width_b!r}" c="0" d="0"/></lane>
<lane id="-2" type="driving"><width sOffset="0" a="3.25" b="0" c="0" d="0"/></lane>
<lane id="-3" type="shoulder"><width sOffset="0" a="1.5" b="0" c="0" d="0"/></lane>
<lane id="-4" type="border"><width sOffset="0" a="0.3" b="0" c="0" d="0"/></lane>{extra_lanes}</right>
</laneSection></lanes>
<objects/><signals/>
</road></OpenDRIVE>
"""
    return text, poses, (x, y, h, s)


def test_every_geometry_equals_the_quadrature():
    text, poses, end = _xodr()
    imp = parse_xodr(text, source="all.xodr")
    ref = imp.reference_line
    # each geometry's start (the vertex at its s) and the road's end, from the test's quadrature
    for kind, _p, x, y, h, s, _ in poses:
        i = int(np.argmin(np.abs(imp.s_at_vertex - s)))
        assert math.hypot(ref.x[i] - x, ref.y[i] - y) < 1e-8, kind
        assert abs(ref.vertex_heading[i] - h) < 1e-8, kind
    assert math.hypot(ref.x[-1] - end[0], ref.y[-1] - end[1]) < 1e-8 and abs(ref.vertex_heading[-1] - end[2]) < 1e-8
    # inside each geometry: the pose at a few local s, against the quadrature from the geometry's start
    for kind, p, x, y, h, s, length in poses:
        if kind == "paramPoly3" and p["pRange"] == "normalized":
            continue  # s is proportional to p, not arc length: covered by its end and by pyxodr below
        for frac in (0.31, 0.77):
            if kind == "paramPoly3":
                continue
            i = int(np.argmin(np.abs(imp.s_at_vertex - (s + frac * length))))
            e = _end(kind, p, x, y, h, length, upto=imp.s_at_vertex[i] - s)
            assert math.hypot(ref.x[i] - e[0], ref.y[i] - e[1]) < 1e-7, (kind, frac)


def test_import_against_pyxodr(tmp_path):
    pyxodr = pytest.importorskip("pyxodr", reason="pyxodr is the test oracle: pip install pyxodr")
    from pyxodr.road_objects.network import RoadNetwork

    text, _, _ = _xodr()
    path = tmp_path / "all.xodr"
    path.write_text(text)
    imp = read_xodr(path)
    net = RoadNetwork(str(path), resolution=0.01)
    road = net.get_roads()[0]
    _ = road.reference_line
    pts = np.vstack([np.asarray(c, dtype=float) for c in road.coordinates_sorted_by_distance])
    s, n = imp.reference_line.to_frenet(pts[:, 0], pts[:, 1])
    assert np.max(np.abs(n)) < 1e-3  # every point pyxodr evaluates lies on our reference line, to 1 mm
    assert np.max(np.abs(n)) < 1e-6  # (in fact to a micrometre)
    assert s.min() > -1e-6 and s.max() < imp.reference_line.length + 1e-6
    # lanes: pyxodr's outer boundary of the rightmost driving lane is our right road edge
    sec = road.lane_sections[0]
    lane_m2 = next(la for la in sec.right_lanes if la.id == -2)
    b = np.asarray(lane_m2.boundary_line, dtype=float)[5:-5]
    _, nb = imp.road.centerline.to_frenet(b[:, 0], b[:, 1])
    assert np.max(np.abs(nb - imp.road.edge_offsets[0])) < 1e-3
    # layout: driving lanes -2, -1 | 1 from the right, the ego lane -1, shoulders 1.5 m, border ignored
    assert imp.road.lane_widths == (3.25, 3.5, 3.5) and imp.road.lane_directions == (1, 1, -1)
    assert imp.road.ego_lane == 1 and imp.road.shoulder_width == 1.5
    assert any("lane -4 (border" in t for t in imp.ignored) and any("<objects>" in t for t in imp.ignored)
    # the centerline is the middle of the paved width: laneOffset 0.5 + (3.5 - 6.75)/2 = -1.125 m
    _, n0 = imp.road.centerline.to_frenet(imp.reference_line.x[100:-100], imp.reference_line.y[100:-100])
    assert np.max(np.abs(n0 - 1.125)) < 1e-6
    # elevation: pyxodr's z against our longitudinal slope atan(dz/ds), by finite differences of z
    z = np.asarray(road.z_coordinates, dtype=float)
    ref = np.asarray(road.reference_line, dtype=float)
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref, axis=0).T))])
    slope = np.arctan(np.gradient(z, dist))
    st_ref, _ = imp.reference_line.to_frenet(ref[:, 0], ref[:, 1])
    k = np.arange(20, len(dist) - 20, 50)
    s_file = np.interp(st_ref[k], imp.reference_line.station, imp.s_at_vertex)
    ours = imp.profile.longitudinal_slope(np.interp(s_file, imp.s_at_vertex, imp.road.centerline.station))
    away = np.abs(s_file - 120.0) > 0.5  # the slope steps at the second record
    assert np.max(np.abs(ours[away] - slope[k][away])) < 2e-4


def test_superelevation_and_elevation_as_slopes():
    text, _, _ = _xodr()
    imp = parse_xodr(text)
    st, s_file = imp.road.centerline.station, imp.s_at_vertex
    theta = np.where(s_file < 100.0, 0.01 + 1e-4 * s_file, 0.02 - 5e-5 * (s_file - 100.0))
    assert np.allclose(imp.profile.lateral_slope(st, 0.0), theta, atol=1e-12)
    dz = np.where(s_file < 120.0, 0.02 + 2e-4 * s_file,
                  0.044 - 4e-4 * (s_file - 120.0) + 3e-7 * (s_file - 120.0) ** 2)
    assert np.allclose(imp.profile.longitudinal_slope(st), np.arctan(dz), atol=1e-12)


@pytest.mark.parametrize("make", [chapter2_track, chapter3_road])
def test_study_tracks_round_trip(make, tmp_path):
    road = make()
    path = tmp_path / "t.xodr"
    write_xodr(road, path)
    back = read_xodr(path).road
    a, b = road.centerline, back.centerline
    assert b.closed == a.closed and b.segments is not None and len(b.segments) == len(a.segments)
    assert np.max(np.hypot(a.x - b.x, a.y - b.y)) < 1e-9 and abs(a.length - b.length) < 1e-9
    assert (back.lane_widths, back.lane_directions, back.ego_lane, back.shoulder_width) == \
        (road.lane_widths, road.lane_directions, road.ego_lane, road.shoulder_width)
    # and an independent reader sees the same road
    pyxodr = pytest.importorskip("pyxodr", reason="pyxodr is the test oracle: pip install pyxodr")  # noqa: F841
    from pyxodr.road_objects.network import RoadNetwork

    r = RoadNetwork(str(path), resolution=0.5).get_roads()[0]
    _ = r.reference_line
    pts = np.vstack([np.asarray(c, dtype=float) for c in r.coordinates_sorted_by_distance])
    _, n = a.to_frenet(pts[:, 0], pts[:, 1])
    assert np.max(np.abs(n)) < 1e-3


def test_point_built_road_and_profile_round_trip(tmp_path):
    t = np.linspace(0.0, 300.0, 61)
    line = Centerline.from_points(t, 12.0 * np.sin(t / 40.0))
    road = Road(line, lane_widths=(3.0, 3.5), ego_lane=0, lane_directions=(1, -1), name="wavy")
    prof = RoadProfile(lateral_slope_table=PiecewiseLinear((0.0, 100.0, 250.0), (0.0, 0.05, -0.02)),
                       longitudinal_slope_table=PiecewiseLinear((0.0, 150.0), (0.01, 0.04)))
    path = tmp_path / "wavy.xodr"
    write_xodr(road, path, prof)
    imp = read_xodr(path)
    b = imp.road.centerline
    assert b.x.size == line.x.size and np.max(np.hypot(line.x - b.x, line.y - b.y)) < 1e-9
    assert np.max(np.abs(b.station - line.station)) < 1e-6  # the paramPoly3 is the Hermite curve itself
    for s in (0.0, 100.0, 250.0):
        assert imp.profile.lateral_slope(s, 0.0) == pytest.approx(prof.lateral_slope(s, 0.0), abs=1e-9)
    for s in (0.0, 150.0, 200.0):
        assert imp.profile.longitudinal_slope(s) == pytest.approx(prof.longitudinal_slope(s), abs=1e-6)
    pytest.importorskip("pyxodr", reason="pyxodr is the test oracle: pip install pyxodr")
    from pyxodr.road_objects.network import RoadNetwork

    r = RoadNetwork(str(path), resolution=0.5).get_roads()[0]
    _ = r.reference_line
    pts = np.vstack([np.asarray(c, dtype=float) for c in r.coordinates_sorted_by_distance])
    _, n = line.to_frenet(pts[:, 0], pts[:, 1])
    assert np.max(np.abs(n)) < 1e-3


@pytest.mark.parametrize("change,words", [
    ({"width_b": 0.01}, "lane -1 <width sOffset=0>: the width varies along the lane"),
    ({"lateral": '<lateralProfile><shape s="0" t="0" a="0" b="0" c="0" d="0"/></lateralProfile>'},
     "<lateralProfile> holds <shape>"),
    ({"revision": 3}, "OpenDRIVE 1.3 is not supported"),
    ({"extra_lanes": '<lane id="-5" type="driving"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>'},
     "non-driving lane(s) -3 (shoulder), -4 (border) between driving lanes"),
])
def test_unsupported_elements_are_named(change, words):
    text, _, _ = _xodr(**change)
    with pytest.raises(InputError) as exc:
        parse_xodr(text, source="x.xodr")
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_more_errors():
    text, _, _ = _xodr()
    with pytest.raises(InputError, match=r"unsupported geometry type"):
        parse_xodr(text.replace("<line />", "<clothoid/>", 1).replace("<line/>", "<clothoid/>", 1), source="x")
    two = text.replace("</road>", "</road><road id='8' length='1'><planView/></road>", 1)
    with pytest.raises(InputError, match=r"has 2 roads \(ids 7, 8\); choose one with --road"):
        parse_xodr(two, source="x")
    assert parse_xodr(two, road_id="7").road_id == "7"
    gap = text.replace('x="10.0"', 'x="10.5"', 1)
    with pytest.raises(InputError, match=r"geometry 1 .*starts 0.5 m from where geometry 0 ends"):
        parse_xodr(gap, source="x")
    with pytest.raises(InputError, match="not well-formed XML"):
        parse_xodr("<OpenDRIVE>", source="x")
    with pytest.raises(InputError, match="ego lane 3 is not a driving lane"):
        parse_xodr(text, ego_lane=3)


def test_cli_and_a_scenario_naming_the_road(tmp_path, capsys):
    from sharedsteer.cli.main import main
    from sharedsteer.scenarios.run import road_of
    from sharedsteer.scenarios.scenario import Scenario

    text, _, _ = _xodr()
    src = tmp_path / "all.xodr"
    src.write_text(text)
    assert main(["road", "import", str(src), "--out", str(tmp_path / "all.json"),
                 "--profile-out", str(tmp_path / "prof.json"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["lane_widths"] == [3.25, 3.5, 3.5] and d["ego_lane"] == 1 and d["opendrive"] == "1.6"
    track = load_track(tmp_path / "all.json")
    direct = road_of(Scenario(track=str(src)))  # a scenario may name the .xodr itself
    via_file = road_of(Scenario(track=str(tmp_path / "all.json")))
    assert via_file.lane_widths == direct.lane_widths == track.lane_widths
    s = np.linspace(0.0, direct.centerline.length, 400)
    px, py = direct.centerline.position(s)
    _, n = via_file.centerline.to_frenet(px, py)
    assert np.max(np.abs(n)) < 1e-3  # the track file (points) is the imported road to 1 mm
    assert main(["road", "export", "ch2", "--out", str(tmp_path / "ch2.xodr")]) == 0
    assert read_xodr(tmp_path / "ch2.xodr").road.centerline.length == pytest.approx(850.0, abs=1e-6)
    assert main(["road", "import", str(tmp_path / "none.xodr"), "--out", str(tmp_path / "x.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
