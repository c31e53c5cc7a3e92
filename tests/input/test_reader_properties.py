"""Property-based tests: the file readers turn any input into a result or an InputError, nothing else.

Each reader gets arbitrary and mutated versions of a valid file (random bytes replaced, inserted
or cut; values replaced by values of other types) and must either succeed or raise
:class:`sharedsteer.errors.InputError` - never a TypeError, a KeyError, a UnicodeDecodeError or a
third-party parser's exception. Examples are few and the deadline off, so the module stays within
a few seconds (docs/reliability.md, "Bad input").
"""

from __future__ import annotations

import json
import math
import sqlite3
from importlib import resources
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from sharedsteer.errors import InputError

FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
                database=None)

# any value a TOML or JSON file can hold, a few levels deep
SCALARS = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12), st.booleans())
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=8)


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` with a few random edits: bytes replaced, inserted or removed, or the file cut."""
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(("replace", "insert", "delete", "cut")))
        i = draw(st.integers(0, max(len(b) - 1, 0)))
        if kind == "replace" and b:
            b[i] = draw(st.integers(0, 255))
        elif kind == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif kind == "delete" and b:
            del b[i:i + draw(st.integers(1, 16))]
        elif kind == "cut":
            del b[i:]
    return bytes(b)


def _only_input_error(fn, *args, **kwargs):
    """Call ``fn``; an InputError must be one line. Any other exception fails the test."""
    try:
        return fn(*args, **kwargs)
    except InputError as exc:
        assert "\n" not in str(exc), str(exc)
        return None


def _builtin(package: str, name: str) -> bytes:
    return resources.files(package).joinpath(name).read_bytes()


# --- scenario and study TOML --------------------------------------------------------------------

SCENARIO = _builtin("sharedsteer.data.scenarios", "ch2.toml")
STUDY = _builtin("sharedsteer.data.studies", "ch3.toml")


@FAST
@given(data=mutated(SCENARIO))
def test_scenario_file_mutations(tmp_path, data):
    from sharedsteer.scenarios.scenario import load_scenario

    p = tmp_path / "s.toml"
    p.write_bytes(data)
    _only_input_error(load_scenario, p)


@FAST
@given(key=st.sampled_from(["speed", "duration", "track", "obstacles", "obstacle_schedule", "lane_offset",
                            "physics_period", "automation", "steering_input", "start_station", "vehicle"]),
       value=VALUES)
@example(key="obstacle_schedule", value={" ": 1, "a\nb": 2})
def test_scenario_values_of_any_type(key, value):
    import tomllib

    from sharedsteer.scenarios.scenario import scenario_from_dict

    data = tomllib.loads(SCENARIO.decode())
    data[key] = value
    s = _only_input_error(scenario_from_dict, data, "s.toml")
    if s is not None and isinstance(value, (int, float)) and key in ("speed", "duration"):
        assert math.isfinite(getattr(s, key)) and getattr(s, key) > 0


@FAST
@given(data=mutated(STUDY))
def test_study_file_mutations(tmp_path, data):
    from sharedsteer.studies.protocol import load_study

    p = tmp_path / "study.toml"
    p.write_bytes(data)
    _only_input_error(load_study, p)


@FAST
@given(path=st.sampled_from([("conditions",), ("participants",), ("chapter",), ("placement",),
                             ("placement", "obstacle_gap"), ("obstacle",), ("obstacle", "trigger"),
                             ("formal", "obstacles_per_trial"), ("fault", "behaviors"), ("fault_obstacle",),
                             ("fault_obstacle", "idle"), ("training", "trials"), ("randomization",),
                             ("session", "carry_state"), ("scenario",)]),
       value=VALUES)
@example(path=("placement",), value={"": 0, "\n": []})  # found by CI: a key with a newline broke the one line
def test_study_values_of_any_type(path, value):
    import tomllib

    from sharedsteer.studies.protocol import study_from_dict

    data = tomllib.loads(STUDY.decode())
    table = data
    for k in path[:-1]:
        table = table[k]
    table[path[-1]] = value
    _only_input_error(study_from_dict, data, "study.toml")


# --- CSV inputs of analyze and interaction -------------------------------------------------------

def _steering_csv() -> bytes:
    t = np.arange(200) * 0.01
    rows = "\n".join(f"{a:.2f},{0.1 * math.sin(a):.6f},{0.05 * math.cos(a):.6f}" for a in t)
    return ("time,steering_angle,automation_setpoint\n" + rows + "\n").encode()


@FAST
@given(data=mutated(_steering_csv()))
def test_interaction_csv_mutations(tmp_path, data):
    from sharedsteer.cli.main import main

    p = tmp_path / "in.csv"
    p.write_bytes(data)
    rc = main(["interaction", "estimate-setpoint", "--input", str(p), "--out", str(tmp_path / "out.csv"),
               "--scheme", "coupled_low"])
    assert rc in (0, 2)


CENTERLINE = b"x,y\n0,0\n20,0\n40,1\n60,3\n80,6\n100,10\n"
TRAJECTORY = b"time,x,y\n" + b"".join(f"{0.1 * i:.1f},{2.0 * i:.1f},0.5\n".encode() for i in range(50))
OBSTACLES = b"x,y,radius\n50,1.5,1\n"


@FAST
@given(which=st.sampled_from(["trajectory", "centerline", "obstacles"]), data=st.data())
def test_analyze_metrics_csv_mutations(tmp_path, which, data):
    from sharedsteer.cli.main import main

    files = {"trajectory": TRAJECTORY, "centerline": CENTERLINE, "obstacles": OBSTACLES}
    files[which] = data.draw(mutated(files[which]))
    for name, content in files.items():
        (tmp_path / f"{name}.csv").write_bytes(content)
    rc = main(["analysis", "metrics", *[a for n in files for a in (f"--{n}", str(tmp_path / f"{n}.csv"))],
               "--json"])
    assert rc in (0, 2)


@FAST
@given(data=st.binary(max_size=300))
def test_read_csv_arbitrary_bytes(tmp_path, data):
    from sharedsteer.cli._common import read_csv

    p = tmp_path / "x.csv"
    p.write_bytes(data)
    df = _only_input_error(read_csv, p, ["time"])
    if df is not None:
        assert np.all(np.isfinite(df["time"].to_numpy())) and np.all(np.diff(df["time"].to_numpy()) > 0)


# --- .tir and DBC --------------------------------------------------------------------------------

TIR = _builtin("sharedsteer.data.tires", "tvd_205_60R15.tir")


@FAST
@given(data=mutated(TIR))
def test_tir_mutations(tmp_path, data):
    from sharedsteer.rackforce.tir import read_tir_params

    p = tmp_path / "t.tir"
    p.write_bytes(data)
    _only_input_error(read_tir_params, p)


DBC = b"""VERSION ""
NS_ :
BS_:
BU_: ECU
BO_ 256 Steering: 8 ECU
 SG_ SteeringWheelAngle : 0|16@1- (0.1,0) [-780|780] "deg" ECU
BO_ 258 Imu: 8 ECU
 SG_ Roll : 0|16@1- (0.0001,0) [-3|3] "rad" ECU
"""
ASC = b"""date Mon Jan 1 00:00:00.000 am 2024
base hex  timestamps absolute
no internal events logged
   0.000000 1  100             Rx   d 8 0A 00 00 00 00 00 00 00
   0.000000 1  102             Rx   d 8 01 00 00 00 00 00 00 00
   0.010000 1  100             Rx   d 8 0B 00 00 00 00 00 00 00
   0.010000 1  102             Rx   d 8 02 00 00 00 00 00 00 00
"""
MAPPING = {"steering_angle": {"signal": "SteeringWheelAngle", "scale": 0.001}, "lateral_slope": {"signal": "Roll"},
           "speed": {"signal": "Roll", "scale": 100.0, "offset": 5.0}}


@FAST
@given(which=st.sampled_from(["dbc", "asc", "mapping"]), data=st.data())
def test_can_input_mutations(tmp_path, which, data):
    pytest.importorskip("can")
    pytest.importorskip("cantools")
    from sharedsteer.rackforce.can_input import read_can_log

    files = {"dbc": DBC, "asc": ASC, "mapping": json.dumps(MAPPING).encode()}
    files[which] = data.draw(mutated(files[which]))
    paths = {}
    for name, content in files.items():
        paths[name] = tmp_path / f"f.{'json' if name == 'mapping' else name}"
        paths[name].write_bytes(content)
    _only_input_error(read_can_log, paths["asc"], paths["dbc"], paths["mapping"], rate_hz=100.0)


@FAST
@given(entry=st.sampled_from(["steering_angle", "speed", "lateral_slope", "rolling_circumference"]), value=VALUES)
def test_can_mapping_values_of_any_type(entry, value):
    from sharedsteer.rackforce.can_input import read_mapping

    m = json.loads(json.dumps(MAPPING))
    m[entry] = value
    _only_input_error(read_mapping, m)


# --- Parquet run logs ----------------------------------------------------------------------------

def _log_bytes(tmp_path: Path, metadata: bytes | None) -> bytes:
    t = pa.table({"time": np.arange(5) * 0.01, "x": np.arange(5.0), "y": np.zeros(5),
                  "station": np.arange(5.0), "lateral_offset": np.zeros(5)})
    if metadata is not None:
        t = t.replace_schema_metadata({b"sharedsteer": metadata})
    p = tmp_path / "base.parquet"
    pq.write_table(t, p)
    return p.read_bytes()


@FAST
@given(metadata=st.one_of(st.binary(max_size=40), VALUES.map(lambda v: json.dumps(v).encode())))
def test_log_metadata_of_any_kind(tmp_path, metadata):
    from sharedsteer.sim.log import read_log, summarize

    p = tmp_path / "m.parquet"
    p.write_bytes(_log_bytes(tmp_path, metadata))
    log = _only_input_error(read_log, p)
    if log is not None:
        assert isinstance(log.metadata, dict)
        assert summarize(log)["samples"] == 5


@FAST
@given(data=st.data())
def test_log_file_mutations(tmp_path, data):
    from sharedsteer.sim.log import read_log, summarize

    p = tmp_path / "m.parquet"
    p.write_bytes(data.draw(mutated(_log_bytes(tmp_path, b'{"scheme": "manual"}'))))
    log = _only_input_error(read_log, p)
    if log is not None:
        _only_input_error(summarize, log)


@FAST
@given(columns=st.lists(st.sampled_from(["time", "x", "y", "station", "lateral_offset", "steering_angle",
                                         "event"]), unique=True, max_size=4),
       rows=st.integers(0, 3))
def test_log_with_any_columns(tmp_path, columns, rows):
    from sharedsteer.sim.log import read_log, summarize

    t = pa.table({c: (["", "go", ""][:rows] if c == "event" else np.arange(rows, dtype=float)) for c in columns}
                 or {"other": np.zeros(rows)})
    t = t.replace_schema_metadata({b"sharedsteer": b"{}"})
    p = tmp_path / "c.parquet"
    pq.write_table(t, p)
    log = _only_input_error(read_log, p)
    if log is not None:
        _only_input_error(summarize, log)


# --- the study catalog ---------------------------------------------------------------------------

@FAST
@given(data=st.binary(max_size=200))
def test_catalog_arbitrary_bytes(tmp_path, data):
    from sharedsteer.studies.catalog import status_counts, trials_frame

    d = tmp_path / "study"
    d.mkdir(exist_ok=True)
    (d / "study.sqlite").write_bytes(b"SQLite format 3\x00" + data if data[:1] == b"S" else data)
    for fn in (status_counts, trials_frame):
        _only_input_error(fn, d)


@FAST
@given(tables=st.lists(st.sampled_from(["study", "trials", "other"]), unique=True, max_size=3))
def test_catalog_with_foreign_tables(tmp_path, tables):
    from sharedsteer.studies.catalog import status_counts

    d = tmp_path / "study"
    d.mkdir(exist_ok=True)
    path = d / "study.sqlite"
    path.unlink(missing_ok=True)
    with sqlite3.connect(path) as conn:
        for name in tables:
            conn.execute(f"CREATE TABLE {name} (a TEXT)")
    # no table has the catalog's columns: always refused, naming the file
    with pytest.raises(InputError, match="not a sharedsteer study catalog"):
        status_counts(d)


def _dyad_csv() -> bytes:
    t = np.arange(300) * 0.01
    r = np.sin(1.3 * t) + 0.5 * np.sin(3.1 * t)
    y = np.sin(1.3 * t - 0.2) + 0.4 * np.sin(3.1 * t - 0.5)
    rows = "".join(f"{a:.2f},{b:.6f},{c:.6f},{2 * (b - c):.6f},{3 * (b - c):.6f}\n" for a, b, c in zip(t, r, y))
    return ("time,r,y,F_1,F_2\n" + rows).encode()


@FAST
@given(data=mutated(_dyad_csv()))
def test_dyad_identify_csv_mutations(tmp_path, data):
    from sharedsteer.cli.main import main

    p = tmp_path / "dyad.csv"
    p.write_bytes(data)
    assert main(["dyad", "identify", "--input", str(p), "--json"]) in (0, 2)
