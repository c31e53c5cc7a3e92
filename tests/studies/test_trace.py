"""Tracing a virtual participant (``sharedsteer study trace``): the rerun is the catalogued trial.

A reduced Chapter 3 study (one participant per group, seed 0) is run once; a trial late in a
session is traced, which needs the session's earlier trials rerun for the carried state.
"""

from __future__ import annotations

import math

import pandas as pd
import pytest

from sharedsteer.cli.main import main
from sharedsteer.errors import InputError
from sharedsteer.studies.runner import run_study
from sharedsteer.studies.trace import TRACE_COLUMNS, trace_trial

FAKE = "sharedsteer.studies._testing:fake_trial"


@pytest.fixture(scope="module")
def ch3_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("trace_ch3")
    run_study("ch3", out, participants=4, seed=0, workers=2, progress=False)
    return out


def _coupled_low_trial(study_dir, nth):
    runs = pd.read_csv(study_dir / "runs.csv")
    cl = runs[(runs.scheme == "coupled_low") & (runs.kind == "formal")].sort_values("trial_order")
    return cl.run_id.iloc[nth]


def test_a_trial_late_in_a_session_is_reproduced_from_the_carried_state(ch3_dir):
    run_id = _coupled_low_trial(ch3_dir, 2)  # two earlier trials carry trust and expectancy into it
    res = trace_trial(ch3_dir, run_id)
    assert res.model_matches
    assert res.reproduced, (res.obstacles, res.catalog_obstacles)
    assert list(res.frame.columns) == list(TRACE_COLUMNS)
    # the trace and the study's log are one run: the wheel the driver felt is the logged wheel
    log = pd.read_parquet(ch3_dir / "logs" / f"{run_id}.parquet")
    joined = res.frame.merge(log[["time", "steering_angle"]], on="time", suffixes=("", "_log"))
    assert len(joined) > 0.9 * len(res.frame)
    assert (joined.steering_angle == joined.steering_angle_log).all()
    merged = res.frame.merge(log[["time", "automation_setpoint"]], on="time", suffixes=("", "_log"))
    assert merged.automation_setpoint.equals(merged.automation_setpoint_log)
    assert res.frame.automation_setpoint.notna().mean() > 0.9
    # the decisions it records are within their ranges, and a coupled automation was felt
    for col in ("conviction", "yield_level", "grip", "trust", "co_contraction"):
        assert res.frame[col].between(0.0, 1.0).all(), col
    assert res.frame.torque_reacted.max() == 1 and res.frame.external_torque.abs().max() > 1.0


def test_the_trace_without_the_session_before_it_is_another_run(ch3_dir, monkeypatch):
    # the carried state matters: a trial late in a session, run by a fresh participant, is not the
    # catalogued one (so the rerun of the earlier trials is what makes the trace faithful)
    import sharedsteer.studies.trace as trace

    run_id = _coupled_low_trial(ch3_dir, 2)
    real = trace.catalog.read_identity

    def no_sessions(conn):
        return {**real(conn), "sessions": False}

    monkeypatch.setattr(trace.catalog, "read_identity", no_sessions)
    res = trace_trial(ch3_dir, run_id)
    assert not res.reproduced


def test_the_command_writes_the_trace_and_says_it_reproduces(ch3_dir, tmp_path, capsys):
    run_id = _coupled_low_trial(ch3_dir, 0)
    csv, png = tmp_path / "t.csv", tmp_path / "t.png"
    assert main(["study", "trace", str(ch3_dir), run_id, "--out", str(csv), "--figure", str(png)]) == 0
    text = capsys.readouterr().out
    assert "reproduces the catalogued trial" in text
    frame = pd.read_csv(csv)
    assert list(frame.columns) == list(TRACE_COLUMNS) and len(frame) > 100
    assert png.stat().st_size > 10_000
    # an evasion was traced: the driver committed to one, on a side, to a passing offset
    assert frame.evasions.max() >= 1 and set(frame.evasion_side.unique()) <= {-1.0, 0.0, 1.0}
    assert not math.isnan(frame.passing_offset.max())


def test_a_run_id_not_in_the_study_is_an_error_naming_some_that_are(tmp_path):
    run_study("ch2", tmp_path, participants=1, seed=0, workers=1, trial_function=FAKE, progress=False)
    with pytest.raises(InputError, match=r"'P09-T01' is not a trial of .*include P01-T"):
        trace_trial(tmp_path, "P09-T01")
    with pytest.raises(InputError, match="baseline run without a participant"):
        trace_trial(tmp_path, "AUTO-T01")


def test_a_directory_of_real_participants_sessions_is_refused(tmp_path):
    import json
    import sqlite3

    run_study("ch2", tmp_path, participants=1, seed=0, workers=1, trial_function=FAKE, progress=False)
    with sqlite3.connect(tmp_path / "study.sqlite") as conn:  # the identity `study session` writes
        conn.execute("UPDATE study SET value = ? WHERE key = 'kind'", (json.dumps("session"),))
    with pytest.raises(InputError, match="real participants"):
        trace_trial(tmp_path, "P01-T01")
