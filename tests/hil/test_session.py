"""Sessions: survey validation, and kill-and-resume with the rig emulator as the wheel."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pandas as pd
import pytest

from sharedsteer.errors import InputError
from sharedsteer.hil.session import SURVEY_ITEMS, check_survey

STUDY = """
name = "pilot"
chapter = 3
design = "within"
participants = 2
scenario = "ch3"
[randomization]
order = "randomized"
[[conditions]]
scheme = "manual"
repetitions = 1
[[conditions]]
scheme = "coupled_low"
repetitions = 2
"""
ANSWERS = {"driving_satisfaction": 4, "trust_in_automation": 3, "awareness_of_automation_actions": 5,
           "perceived_control": 2, "comments": "the wheel felt light"}


def test_survey_answers_are_checked():
    assert check_survey(ANSWERS) == ANSWERS
    with pytest.raises(InputError, match="trust_in_automation.*1 \\(Very Low\\) .. 5"):
        check_survey(dict(ANSWERS, trust_in_automation=6))
    with pytest.raises(InputError, match="unknown survey item"):
        check_survey(dict(ANSWERS, mood=3))
    assert len(SURVEY_ITEMS) == 4


def _status(db):
    try:
        with sqlite3.connect(db) as c:
            return dict(c.execute("SELECT run_id, status FROM trials WHERE participant = 'P01'"))
    except sqlite3.OperationalError:  # the catalog is being created
        return {}


def test_kill_mid_trial_and_resume_at_the_interrupted_trial(tmp_path, udp_port):
    study = tmp_path / "pilot.toml"
    study.write_text(STUDY)
    answers = tmp_path / "answers.json"
    answers.write_text(json.dumps(ANSWERS))
    out = tmp_path / "study"
    port = udp_port
    emu = subprocess.Popen([sys.executable, "-m", "sharedsteer.cli.main", "rig", "emulate", "--port", str(port),
                            "--duration", "120", "--amplitude", "0.1"], stdout=subprocess.DEVNULL)
    cmd = [sys.executable, "-m", "sharedsteer.cli.main", "study", "session", str(study), "--out", str(out), "--wheel", "udp",
           "--rig-port", str(port), "--participant", "P01", "--break-seconds", "0", "--duration", "4",
           "--survey", str(answers), "--storm-misses", "1000000", "--json"]
    try:
        first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        db = out / "study.sqlite"
        deadline = time.monotonic() + 90
        partial = out / "logs" / "P01-T02.parquet.partial"
        # kill in the middle of the second trial, after two of its one-second flushes
        sizes = []
        while True:
            assert time.monotonic() < deadline and first.poll() is None, first.stderr.read() if first.poll() else ""
            if db.exists() and _status(db).get("P01-T02") == "running" and partial.exists():
                size = partial.stat().st_size
                if not sizes or size > sizes[-1]:
                    sizes.append(size)
                if len(sizes) >= 3:
                    break
            time.sleep(0.02)
        time.sleep(0.3)
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=10)
        assert _status(db) == {"P01-T01": "completed", "P01-T02": "running", "P01-T03": "pending"}
        log1 = out / "logs" / "P01-T01.parquet"
        mtime = os.stat(log1).st_mtime_ns

        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        summary = json.loads(r.stdout)
    finally:
        emu.terminate()
        emu.communicate(timeout=10)
    assert summary["skipped"] == ["P01-T01"]
    assert summary["completed"] == ["P01-T02", "P01-T03"]
    assert summary["recovered"] == ["logs/P01-T02.interrupted-1.parquet"]
    assert os.stat(log1).st_mtime_ns == mtime  # the completed trial was not driven again
    assert _status(db) == {"P01-T01": "completed", "P01-T02": "completed", "P01-T03": "completed"}
    # what the killed trial recorded is kept: at least its first two seconds
    kept = pd.read_parquet(out / "logs" / "P01-T02.interrupted-1.parquet")
    assert kept.time.max() >= 1.9
    rerun = pd.read_parquet(out / "logs" / "P01-T02.parquet")
    assert rerun.time.max() == pytest.approx(4.0, abs=0.02) and rerun.time.min() < 0.01
    assert rerun.steering_angle.abs().max() > 0.01  # the emulated driver's arm moved the wheel
    assert not partial.exists()
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT participant, run_id, item, rating, free_text FROM survey ORDER BY item").fetchall()
        assert len(c.execute("SELECT * FROM trials").fetchall()) == 6  # nobody's trials duplicated
    assert {(p, run) for p, run, *_ in rows} == {("P01", "P01-T03")}
    got = {item: (rating if rating is not None else text) for _, _, item, rating, text in rows}
    assert got == ANSWERS
