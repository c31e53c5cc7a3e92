"""What a crash, a second runner, a bad log or a full disk can do to a study directory
(``docs/reliability.md``): the directory lock, workers that die with their runner, atomic and
verified logs, and I/O errors that leave unfinished trials pending."""

from __future__ import annotations

import errno
import json
import os
import socket
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sharedsteer.cli.main import main
from sharedsteer.sim.log import write_table_atomic
from sharedsteer.studies import catalog
from sharedsteer.studies._testing import read_calls
from sharedsteer.studies.lock import LOCK_NAME, StudyLock, StudyLockedError, read_holder
from sharedsteer.studies.runner import StudyIOError, process_alive, run_study

FAKE = "sharedsteer.studies._testing:fake_trial"
RECORDED = "sharedsteer.studies._testing:recorded_trial"
FULL_DISK = "sharedsteer.studies._testing:full_disk_trial"
SLOW = "sharedsteer.studies._testing:slow_trial"
SRC = str(Path(__file__).resolve().parents[2] / "src")


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), "MPLBACKEND": "Agg"}


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# --------------------------------------------------------------------------------------------
# the lock


def test_a_second_runner_refuses_at_once_naming_the_holder(tmp_path, capsys):
    holder = StudyLock(tmp_path).acquire()  # another open file description: as another runner
    try:
        with pytest.raises(StudyLockedError, match=rf"in use by another study runner \(pid {os.getpid()} on "
                                                   rf"{socket.gethostname()}, started 20"):
            run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
        rc = main(["study", "run", "ch2", "--out", str(tmp_path), "--participants", "1", "--workers", "1",
                   "--trial-function", FAKE, "--no-progress"])
        assert rc == 2 and f"pid {os.getpid()}" in _err_line(capsys)
        assert read_calls(tmp_path) == [] and not (tmp_path / "study.sqlite").exists()  # nothing ran
        assert read_holder(tmp_path).pid == os.getpid()
    finally:
        holder.release()
    assert read_holder(tmp_path) is None and (tmp_path / LOCK_NAME).read_text() == ""  # a clean release
    res = run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
    assert len(res.completed) == 15


def test_a_stale_lock_of_a_dead_runner_is_taken_over_with_a_message(tmp_path, capsys):
    dead = _dead_pid()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": dead, "host": socket.gethostname(),
                                                  "started": 1.7e9, "command": "sharedsteer study run"}))
    res = run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
    assert len(res.completed) == 15
    err = capsys.readouterr().err
    assert f"taking over the stale lock of a runner that ended without releasing it (pid {dead} on " in err
    assert "that process is gone" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / LOCK_NAME).read_text() == ""


# --------------------------------------------------------------------------------------------
# workers die with their runner (a real runner process, killed with SIGKILL)


def test_pool_workers_die_with_a_killed_runner_and_the_next_run_takes_over(tmp_path, capsys):
    runner = subprocess.Popen(
        [sys.executable, "-m", "sharedsteer.cli.main", "study", "run", "ch2", "--out", str(tmp_path),
         "--participants", "1", "--workers", "2", "--no-sessions", "--trial-function", SLOW, "--no-progress"],
        env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while len(list(tmp_path.glob("heartbeat-*.txt"))) < 2:  # both workers inside a trial
            assert runner.poll() is None, runner.stderr.read().decode()
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.05)
        workers = [int(c.split(":")[1]) for c in read_calls(tmp_path)]
        assert len(workers) == 2 and runner.pid not in workers
        assert read_holder(tmp_path).pid == runner.pid  # the runner process holds the lock, not a worker
        rc = main(["study", "run", "ch2", "--out", str(tmp_path), "--participants", "1", "--workers", "1",
                   "--no-sessions", "--trial-function", FAKE, "--no-progress"])
        assert rc == 2 and f"in use by another study runner (pid {runner.pid} on " in _err_line(capsys)
    finally:
        runner.kill()
        runner.wait()
    deadline = time.monotonic() + 5.0
    while any(process_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(process_alive(w) for w in workers), "a pool worker outlived its runner"
    sizes = [p.stat().st_size for p in sorted(tmp_path.glob("heartbeat-*.txt"))]
    time.sleep(0.3)
    assert [p.stat().st_size for p in sorted(tmp_path.glob("heartbeat-*.txt"))] == sizes  # nobody writes
    # the catalog still says running, but no runner holds the lock: status counts them pending
    assert catalog.status_counts(tmp_path)["running"] == 15
    assert main(["study", "status", str(tmp_path), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["runner"] is None and status["interrupted"] == 15
    assert status["trials"] == {"pending": 15, "running": 0, "completed": 0, "failed": 0, "bad": 0}
    res = run_study("ch2", tmp_path, participants=1, workers=1, sessions=False, trial_function=FAKE, progress=False)
    assert len(res.completed) == 15
    assert f"taking over the stale lock of a runner that ended without releasing it (pid {runner.pid} " \
        in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# atomic logs, verified on resume and by `study status`


def test_an_atomic_write_leaves_the_old_file_or_the_whole_new_one(tmp_path, monkeypatch):
    path = tmp_path / "log.parquet"
    write_table_atomic(pa.table({"x": [1.0, 2.0]}), path)
    real = pq.write_table

    def full(table, where, **kw):
        real(table, where, **kw)
        raise OSError(errno.ENOSPC, "No space left on device", str(where))

    monkeypatch.setattr(pq, "write_table", full)
    with pytest.raises(OSError) as info:
        write_table_atomic(pa.table({"x": [3.0, 4.0, 5.0]}), path)
    assert info.value.errno == errno.ENOSPC
    assert pq.read_table(path).column("x").to_pylist() == [1.0, 2.0]  # the old file, whole
    assert [p.name for p in tmp_path.iterdir()] == ["log.parquet"]  # no temporary left
    monkeypatch.setattr(pq, "write_table", real)
    write_table_atomic(pa.table({"x": [3.0, 4.0, 5.0]}), path)
    assert pq.read_table(path).num_rows == 3


def _flip_byte(path: Path, at: int) -> None:
    data = bytearray(path.read_bytes())
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))


def test_bad_logs_are_reported_by_status_never_counted_completed_and_rerun(tmp_path, capsys):
    opts = dict(participants=1, workers=1, sessions=False, trial_function=RECORDED, progress=False)
    first = run_study("ch2", tmp_path, **opts)
    assert len(first.completed) == 15
    logs = tmp_path / "logs"
    fp = {r: (n, sha) for r, n, sha in catalog.read_table(tmp_path, "trials")[["run_id", "log_rows", "log_sha256"]]
          .itertuples(index=False)}
    assert fp["P01-T01"][0] == 600 and len(fp["P01-T01"][1]) == 64
    # the damage a crash, a full disk or a mistake can do
    data = (logs / "P01-T02.parquet").read_bytes()
    (logs / "P01-T02.parquet").write_bytes(data[: len(data) // 2])                # truncated
    _flip_byte(logs / "P01-T03.parquet", len((logs / "P01-T03.parquet").read_bytes()) // 3)  # corrupted
    (logs / "P01-T04.parquet").write_bytes((logs / "P01-T05.parquet").read_bytes())   # another run's
    (logs / "P01-T06.parquet").unlink()                                               # missing
    write_table_atomic(pq.read_table(logs / "P01-T07.parquet").slice(0, 300), logs / "P01-T07.parquet")  # short
    bad = {"P01-T02": "is not a readable Parquet file", "P01-T03": "", "P01-T04": "says run_id 'P01-T05'",
           "P01-T06": "is missing", "P01-T07": "has 300 rows, the catalog recorded 600"}

    assert main(["study", "status", str(tmp_path), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["trials"] == {"pending": 0, "running": 0, "completed": 10, "failed": 0, "bad": 5}
    reasons = {b["run_id"]: b["reason"] for b in status["bad"]}
    assert sorted(reasons) == sorted(bad)
    for run_id, words in bad.items():
        assert words in reasons[run_id], reasons[run_id]
    assert main(["study", "status", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "10 completed" in text and "5 bad" in text and "bad P01-T07: its log logs/P01-T07.parquet has 300 rows" in text

    calls = len(read_calls(tmp_path))
    again = run_study("ch2", tmp_path, **opts)
    assert sorted(read_calls(tmp_path)[calls:]) == sorted(bad)  # exactly the bad ones ran again
    assert again.completed == tuple(sorted(bad)) and len(again.skipped) == 10
    assert "5 completed trial(s)" in capsys.readouterr().err
    assert again.summary == first.summary
    after = catalog.read_table(tmp_path, "trials")
    assert {r: (n, sha) for r, n, sha in after[["run_id", "log_rows", "log_sha256"]].itertuples(index=False)} == fp
    assert catalog.verified_status(tmp_path)["counts"]["completed"] == 15


def test_a_catalog_without_fingerprints_is_checked_for_structure_and_upgraded(tmp_path):
    run_study("ch2", tmp_path, participants=1, workers=1, sessions=False, trial_function=FAKE, progress=False)
    with sqlite3.connect(tmp_path / "study.sqlite") as conn:  # as written before fingerprints existed
        for col in ("log_rows", "log_size", "log_sha256"):
            conn.execute(f"ALTER TABLE trials DROP COLUMN {col}")
    (tmp_path / "logs" / "P01-T02.parquet").write_bytes(b"not parquet")
    state = catalog.verified_status(tmp_path)
    assert list(state["bad"]) == ["P01-T02"] and state["counts"]["completed"] == 14
    res = run_study("ch2", tmp_path, participants=1, workers=1, sessions=False, trial_function=FAKE, progress=False)
    assert res.completed == ("P01-T02",)
    assert catalog.read_table(tmp_path, "trials").set_index("run_id").loc["P01-T02", "log_rows"] == 10


def test_a_catalog_without_a_later_metric_column_reads_it_as_missing_and_is_upgraded(tmp_path):
    run_study("ch3", tmp_path, participants=4, workers=1, sessions=False, trial_function=FAKE, progress=False)
    with sqlite3.connect(tmp_path / "study.sqlite") as conn:  # as written before the column existed
        conn.execute("ALTER TABLE obstacles DROP COLUMN peak_automation_torque")
    frame = catalog.obstacles_frame(tmp_path)
    assert len(frame) > 0 and frame["peak_automation_torque"].isna().all()
    with closing(catalog.connect(tmp_path, create=True)) as conn:  # the next run adds it back
        assert "peak_automation_torque" in {r[1] for r in conn.execute("PRAGMA table_info(obstacles)")}


# --------------------------------------------------------------------------------------------
# a full disk


@pytest.mark.parametrize("workers", [1, 2])
def test_a_full_disk_stops_the_study_with_one_line_and_leaves_unfinished_trials_pending(tmp_path, capsys, workers):
    rc = main(["study", "run", "ch2", "--out", str(tmp_path), "--participants", "1", "--workers", str(workers),
               "--no-sessions", "--trial-function", FULL_DISK, "--no-progress"])
    err = _err_line(capsys)
    assert rc == 2
    assert "stopped by an I/O error in trial " in err and "No space left on device" in err
    assert "rerun the same command to resume" in err and "Traceback" not in err
    counts = catalog.status_counts(tmp_path)
    assert counts["running"] == 0 and counts["failed"] == 0 and counts["pending"] >= 1
    trials = catalog.read_table(tmp_path, "trials").set_index("run_id")
    full = [r for r in trials.index if json.loads(trials.loc[r, "spec"])["trial_index"] == 3]
    assert all(trials.loc[r, "status"] == "pending" for r in full)  # never completed, never failed
    assert not any((tmp_path / "logs" / f"{r}.parquet").exists() for r in full)
    assert not list((tmp_path / "logs").glob(".*"))  # no temporary left behind
    assert catalog.verified_status(tmp_path)["bad"] == {}
    # once there is space again, the same command resumes and gives the uninterrupted results
    res = run_study("ch2", tmp_path, participants=1, workers=1, sessions=False, trial_function=FAKE, progress=False)
    clean = run_study("ch2", tmp_path / "clean", participants=1, workers=1, sessions=False, trial_function=FAKE,
                      progress=False)
    assert set(full) <= set(res.completed) and res.summary["conditions"] == clean.summary["conditions"]


def test_a_catalog_that_cannot_be_written_is_one_line_too(tmp_path, monkeypatch):
    def full(*args, **kwargs):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(catalog, "record_completed", full)
    with pytest.raises(StudyIOError, match=r"stopped by an I/O error: the catalog .*study.sqlite: "
                                           r"OperationalError: database or disk is full") as info:
        run_study("ch2", tmp_path, participants=1, workers=1, sessions=False, trial_function=FAKE, progress=False)
    assert "\n" not in str(info.value)
    monkeypatch.undo()
    counts = catalog.status_counts(tmp_path)
    assert counts["running"] == 0 and counts["completed"] == 0 and counts["pending"] == 15
