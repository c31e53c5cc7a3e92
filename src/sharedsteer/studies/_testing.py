"""Fake trial functions for testing the study runner without simulating anything.

They follow the trial contract of ``docs/studies.md`` exactly (a log file at
``logs/<run_id>.parquet``, one row per obstacle, a survey after the fault trial) and derive
every number from the trial's own seed, so any executor must reproduce them bit for bit. They
live in the package, not under ``tests/``, because spawned pool workers and Dask workers import
the trial function by dotted path.

Every call appends its run id to ``calls.txt`` in the study directory (one short ``O_APPEND``
write, atomic on POSIX), which lets tests count how often each trial ran.
"""

from __future__ import annotations

import errno
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path
from unittest import mock

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sharedsteer.scenarios.scenario import ObstacleSchedule
from sharedsteer.sim.log import write_table_atomic
from sharedsteer.sim.recorder import Recorder
from sharedsteer.studies import catalog
from sharedsteer.studies.runner import WATCHDOG_PERIOD_S

CALLS_FILE = "calls.txt"

# hit probability of the fake per (scheme, fault or behavior): enough structure for the
# summary to show differences, nothing more
_HIT_PROBABILITY = {"none": 0.05, "human": 0.3, "automation": 0.2, "intended": 0.05, "manual": 0.3,
                    "idle": 0.5, "adversarial": 0.4}


def _record_call(out_dir: str, run_id: str) -> None:
    fd = os.open(Path(out_dir) / CALLS_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, f"{run_id}\n".encode())
    finally:
        os.close(fd)


def read_calls(out_dir: str | Path) -> list[str]:
    """The run ids the fake trial functions were called with, in call order."""
    p = Path(out_dir) / CALLS_FILE
    return p.read_text().split() if p.exists() else []


def _write_log(out_dir: str, run_id: str, rng: np.random.Generator) -> str:
    rel = f"logs/{run_id}.parquet"
    t = np.arange(0.0, 1.0, 0.1)
    table = pa.table({"time": t, "lateral_offset": rng.normal(0.0, 0.1, t.size)})
    write_table_atomic(table, Path(out_dir) / rel)
    return rel


def fake_trial(trial: dict, out_dir: str) -> dict:
    """A deterministic stand-in for ``sharedsteer.studies.trial.run_trial``."""
    _record_call(out_dir, trial["run_id"])
    return _fake_result(trial, out_dir)


def _fake_result(trial: dict, out_dir: str) -> dict:
    start = time.perf_counter()
    rng = np.random.default_rng(trial["seed"])
    overrides = trial["scenario_overrides"]
    impedance = trial.get("parameter_overrides", {}).get("automation_stiffness")
    rows = []
    if trial["automation_behavior"] is None:  # Chapter 2: the schedule drawn with the trial seed
        schedule = ObstacleSchedule(**overrides["obstacle_schedule"])
        for i, o in enumerate(schedule.draw(rng)):
            fault = "human" if o.hidden_from_human else "automation" if o.hidden_from_automation else "none"
            hit = int(rng.random() < _HIT_PROBABILITY[fault])
            rows.append({"obstacle_index": i, "hit": hit, "fault": fault, "min_clearance": float(rng.uniform(0, 3)),
                         "rms_lateral_deviation": None if hit else float(rng.uniform(1.2, 2.5)),
                         "approach_distance": None if hit else float(rng.uniform(5.0, 30.0))})
    else:
        behavior = trial["automation_behavior"]
        for i, _ in enumerate(overrides.get("obstacles", [])):
            p = _HIT_PROBABILITY[behavior]
            if impedance is not None:  # a sweep: more authority, fewer intended hits, more fault hits
                p = p * (1.0 + 0.05 * float(impedance)) if behavior in ("idle", "adversarial") \
                    else p / (1.0 + 0.1 * float(impedance))
            hit = int(rng.random() < min(p, 1.0))
            analysed = behavior in ("intended", "manual")
            rows.append({"obstacle_index": i, "hit": hit, "automation_behavior": behavior,
                         "peak_excursion": float(rng.uniform(1.0, 4.0)) if analysed else None,
                         "excursion_time": float(rng.uniform(3, 6)) if behavior == "intended" else None,
                         "take_over_time": float(rng.uniform(0.5, 3)) if behavior == "intended" else None,
                         "peak_steering_angle": float(rng.uniform(0.5, 2.0)) if analysed else None,
                         "peak_driver_setpoint": float(rng.uniform(0.2, 2.0)) if analysed else None,
                         "peak_driver_torque": float(rng.uniform(0.5, 6.0)) if analysed else None,
                         "driver_lag": float(rng.uniform(0.1, 0.6)) if analysed else None})
    survey = None
    if trial["kind"] == "fault":  # the survey of 3.2.7 after the last trial of a shared scheme
        survey = {item: int(rng.integers(1, 6)) for item in ("satisfaction", "trust", "awareness", "control")}
    log = _write_log(out_dir, trial["run_id"], rng)
    result = {"run_id": trial["run_id"], "log": log, "status": "terminated", "obstacles": rows, "survey": survey,
              "wall_time": time.perf_counter() - start}
    if trial["participant_seed"] is not None:  # a synthetic participant drawn from its own seed
        drawn = np.random.default_rng(trial["participant_seed"])
        result["participant_parameters"] = {"reaction_time": float(drawn.uniform(0.8, 1.4))}
    return result


def failing_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial`, except that every trial with ``trial_index == 2`` raises."""
    if trial["trial_index"] == 2:
        _record_call(out_dir, trial["run_id"])
        raise RuntimeError(f"simulated crash in {trial['run_id']}\nsecond line of the message")
    return fake_trial(trial, out_dir)


def bad_result_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial` whose result for ``trial_index == 1`` breaks the contract (no log)."""
    result = fake_trial(trial, out_dir)
    if trial["trial_index"] == 1:
        result = dict(result, log="logs/missing.parquet")
    return result


def interrupting_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial`, except that the trial with ``trial_index == 5`` of ``P01`` acts as if
    the user pressed Ctrl-C (use it with ``workers=1``)."""
    if trial["trial_index"] == 5 and trial["participant"] == "P01":
        raise KeyboardInterrupt
    return fake_trial(trial, out_dir)


def stateful_trial(trial: dict, out_dir: str, driver_state: dict | None = None) -> dict:
    """:func:`fake_trial` whose participant carries a state from trial to trial.

    The state counts the trials the participant has driven; it lowers the hit probability
    (growing familiarity), so a result depends on the order of the session. Each call appends
    ``run_id:count`` to ``calls.txt``.
    """
    seen = 0 if driver_state is None else int(driver_state["trials_seen"])
    _record_call(out_dir, f"{trial['run_id']}:{seen}")
    result = _fake_result(trial, out_dir)
    rng = np.random.default_rng([trial["seed"], seen])
    for row in result["obstacles"]:
        row["hit"] = int(rng.random() < 0.4 / (1.0 + seen))
    result["driver_state"] = {"trials_seen": seen + 1}
    return result


def terminating_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial`, except that the trial with ``trial_index == 5`` of ``P01`` sends
    SIGTERM to its own process, as a batch system stopping the job would (use ``workers=1``)."""
    if trial["trial_index"] == 5 and trial["participant"] == "P01":
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(1.0)  # the signal handler runs before this returns
    return fake_trial(trial, out_dir)


def full_disk_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial`, except that the log writer of the trial with ``trial_index == 3`` meets
    a full disk: Parquet writing stops after a partial file with ``OSError(ENOSPC)``."""
    if trial["trial_index"] != 3:
        return fake_trial(trial, out_dir)
    real = pq.write_table

    def write_until_full(table, where, **kwargs):
        real(table, where, **kwargs)
        with open(where, "r+b") as f:  # what a full disk leaves: the first bytes only
            f.truncate(64)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(where))

    with mock.patch.object(pq, "write_table", write_until_full):
        return fake_trial(trial, out_dir)


def slow_trial(trial: dict, out_dir: str) -> dict:
    """A trial that runs for 30 s, appending a line every 20 ms to ``heartbeat-<pid>.txt``: a
    worker that outlives its runner shows up as a growing file (and a live pid)."""
    _record_call(out_dir, f"{trial['run_id']}:{os.getpid()}")
    beat = Path(out_dir) / f"heartbeat-{os.getpid()}.txt"
    for i in range(1500):
        with open(beat, "a") as f:
            f.write(f"{trial['run_id']} {i}\n")
        time.sleep(0.02)
    return fake_trial(trial, out_dir)


def recorded_trial(trial: dict, out_dir: str) -> dict:
    """:func:`fake_trial` whose log is written by the real :class:`~sharedsteer.sim.recorder.Recorder`
    (a ``.partial`` stream flushed every recorded second, then the atomic Parquet write), over
    about 0.15 s of wall time: long enough for a kill to land inside a trial or its log write.

    The log is deterministic in the trial's seed (no wall-clock values), so a rerun rewrites it
    bit for bit.
    """
    _record_call(out_dir, trial["run_id"])
    result = _fake_result(trial, out_dir)
    rng = np.random.default_rng([trial["seed"], 7])
    rec = Recorder(Path(out_dir) / result["log"], ["lateral_offset", "steering_angle"],
                   metadata={"run_id": trial["run_id"], "seed": trial["seed"], "scheme": trial["scheme"]},
                   period=0.01, flush_seconds=1.0)
    rec.reset(None)
    for k in range(600):  # 6 s at 100 Hz: six flushed batches
        rec.update(k * 0.01, {"lateral_offset": float(rng.normal(0.0, 0.1)),
                              "steering_angle": float(np.sin(k * 0.01))})
        if k % 100 == 99:
            time.sleep(0.02)
    rec.close("terminated")
    return result


def sigkill_runs(study: str | Path, out_dir: str | Path, *, kills: int, seed: int = 18,
                 trial_function: str = "sharedsteer.studies._testing:recorded_trial", pool_every: int = 3,
                 max_delay_s: float = 0.3, env: dict | None = None) -> list[dict]:
    """Fault injection: run ``sharedsteer study run STUDY --out OUT`` in a subprocess ``kills``
    times, each killed with SIGKILL at a random point (0 to ``max_delay_s`` after it began its
    first or, drawn at random, its second trial), and check after each kill what a crash may
    not do.

    Every ``pool_every``-th runner uses a local pool of two workers, the others run serially.
    The study must run every trial on its own (no sessions), so that a completed trial never
    needs to run again.

    Returns
    -------
    list of dict
        One per kill: ``delay_s`` (after the first trial began), ``killed`` (False when the
        runner had already finished), ``wall_s``, ``completed`` (verified completed trials
        after the kill) and ``violations`` (one line each: a corrupt catalog, a bad log counted
        completed, a completed trial lost or run again; empty when all is well).
    """
    out = Path(out_dir)
    rng = random.Random(seed)
    done: set[str] = set()
    report = []
    for k in range(kills):
        workers = 2 if k % pool_every == 1 else 1
        before = len(read_calls(out))
        t0 = time.monotonic()
        runner = subprocess.Popen(
            [sys.executable, "-m", "sharedsteer.cli.main", "study", "run", str(study), "--out", str(out),
             "--workers", str(workers), "--trial-function", trial_function, "--no-progress"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # the kill point: within the first or second trial this runner begins, at a random delay
        starts = rng.randint(1, 2)
        deadline = time.monotonic() + 120.0
        while len(read_calls(out)) < before + starts and runner.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        delay = rng.uniform(0.0, max_delay_s)
        time.sleep(delay)
        killed = runner.poll() is None
        runner.kill()
        runner.wait()
        if workers > 1:  # let the killed runner's workers notice (their watchdog) before counting calls
            time.sleep(3 * WATCHDOG_PERIOD_S)
        violations = []
        with closing(sqlite3.connect(out / catalog.CATALOG_NAME)) as conn:
            if conn.execute("PRAGMA integrity_check").fetchone() != ("ok",):
                violations.append("the catalog fails SQLite's integrity check")
            good, bad = catalog.verify_completed(conn, out)
        violations += [f"bad log counted completed: {r}: {why}" for r, why in sorted(bad.items())]
        violations += [f"completed trial lost: {r}" for r in sorted(done - good)]
        violations += [f"completed trial run again: {r}" for r in sorted(set(read_calls(out)[before:]) & done)]
        done = good
        report.append({"kill": k, "workers": workers, "after_trial_start": starts, "delay_s": round(delay, 3),
                       "killed": killed,
                       "wall_s": round(time.monotonic() - t0, 2), "completed": len(good), "violations": violations})
    return report


def write_tiny_study(directory: str | Path) -> Path:
    """Write ``tiny.toml`` (and its scenario) into ``directory``: the reduced Chapter 2 study of
    the fault-injection test, two participants driving Manual and Haptic Shared Control four
    times each (16 trials, four obstacles per trial), every trial on its own (no sessions)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / "scen.toml").write_text('name = "s"\ntrack = "chapter2"\n[obstacle_schedule]\ncount = 4\n'
                                 'hidden_from_human = 1\nhidden_from_automation = 1\n')
    study = d / "tiny.toml"
    study.write_text('name = "tiny"\nchapter = 2\ndesign = "within"\nparticipants = 2\nscenario = "scen.toml"\n'
                     '[[conditions]]\nscheme = "manual"\nrepetitions = 4\n'
                     '[[conditions]]\nscheme = "hsc"\nrepetitions = 4\n'
                     '[run.obstacle_schedule]\ncount = 4\nhidden_from_human = 1\nhidden_from_automation = 1\n'
                     '[session]\ncarry_state = false\n')
    return study
