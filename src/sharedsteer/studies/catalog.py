"""The SQLite catalog of a study directory (``study.sqlite``, schema in ``docs/studies.md``).

One writer, the parent process of the runner; workers never touch the catalog. WAL journal mode
lets ``sharedsteer study status`` read while a study runs. Every change the runner makes for one
trial (its status, its obstacle rows, its survey answers) is one transaction, so an interrupted
study leaves the catalog consistent: a trial is either recorded completely or not at all.
"""

from __future__ import annotations

import json
import sqlite3
import time
import warnings
from contextlib import closing
from pathlib import Path
from typing import Any, Iterable, Mapping

from sharedsteer.errors import InputError
from sharedsteer.studies import logcheck
from sharedsteer.studies.lock import read_holder
from sharedsteer.studies.logcheck import LogFingerprint, verify

CATALOG_NAME = "study.sqlite"
STATUSES = ("pending", "running", "completed", "failed")

OBSTACLE_METRICS = ("rms_lateral_deviation", "approach_distance", "peak_excursion", "excursion_time",
                    "take_over_time", "peak_steering_angle", "peak_driver_setpoint", "peak_driver_torque",
                    "driver_lag", "peak_automation_torque")
"""Per-obstacle metric columns (spec 2.2.5, 3.2.7; SI units: m, s, rad, N m); NULL where a
metric does not apply."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS study (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY,
    participant_index INTEGER NOT NULL,
    group_name TEXT,
    seed INTEGER NOT NULL,
    parameters TEXT NOT NULL DEFAULT '{}'
);
CREATE TABLE IF NOT EXISTS conditions (
    id TEXT PRIMARY KEY,
    scheme TEXT NOT NULL,
    kind TEXT NOT NULL,
    automation_behavior TEXT,
    parameter_overrides TEXT NOT NULL DEFAULT '{}',
    planned_trials INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS trials (
    run_id TEXT PRIMARY KEY,
    participant TEXT,
    trial_order INTEGER NOT NULL,
    kind TEXT NOT NULL,
    scheme TEXT NOT NULL,
    automation_behavior TEXT,
    condition TEXT NOT NULL REFERENCES conditions(id),
    repetition INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    spec TEXT NOT NULL,
    status TEXT NOT NULL DEFAULT 'pending'
        CHECK (status IN ('pending', 'running', 'completed', 'failed')),
    run_status TEXT,
    error TEXT,
    traceback TEXT,
    log TEXT,
    started REAL,
    finished REAL,
    wall_time REAL,
    log_rows INTEGER,
    log_size INTEGER,
    log_sha256 TEXT
);
CREATE TABLE IF NOT EXISTS obstacles (
    run_id TEXT NOT NULL REFERENCES trials(run_id),
    obstacle_index INTEGER NOT NULL,
    hit INTEGER NOT NULL CHECK (hit IN (0, 1)),
    fault TEXT,
    automation_behavior TEXT,
    rms_lateral_deviation REAL,
    approach_distance REAL,
    peak_excursion REAL,
    excursion_time REAL,
    take_over_time REAL,
    peak_steering_angle REAL,
    peak_driver_setpoint REAL,
    peak_driver_torque REAL,
    driver_lag REAL,
    peak_automation_torque REAL,
    extra TEXT,
    PRIMARY KEY (run_id, obstacle_index)
);
CREATE TABLE IF NOT EXISTS survey (
    participant TEXT,
    run_id TEXT NOT NULL REFERENCES trials(run_id),
    item TEXT NOT NULL,
    rating INTEGER CHECK (rating IS NULL OR rating BETWEEN 1 AND 5),
    free_text TEXT,
    PRIMARY KEY (run_id, item)
);
"""


def catalog_path(study_dir: str | Path) -> Path:
    return Path(study_dir) / CATALOG_NAME


def connect(study_dir: str | Path, *, create: bool = False) -> sqlite3.Connection:
    """Open the catalog of ``study_dir`` (WAL mode); create it and its schema with ``create``."""
    path = catalog_path(study_dir)
    if not create and not path.exists():
        raise InputError(f"{study_dir} is not a study directory: it has no {CATALOG_NAME}; "
                         f"run `sharedsteer study run ... --out {study_dir}` first")
    path.parent.mkdir(parents=True, exist_ok=True)
    conn = sqlite3.connect(str(path), timeout=30.0, isolation_level=None)  # explicit transactions
    try:
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute("PRAGMA foreign_keys=ON")
        if create:
            conn.executescript(_SCHEMA)
            _add_missing_columns(conn)
        else:
            _require_catalog_tables(conn, path)
    except sqlite3.DatabaseError as exc:
        conn.close()
        what = "is not an SQLite database" if "not a database" in str(exc) else f"cannot be opened ({exc})"
        raise InputError(f"the study catalog {path} {what}; restore it from a backup, or run the study "
                         f"into a new --out directory") from None
    except InputError:
        conn.close()
        raise
    return conn


# the tables and columns every reader of a catalog relies on (a subset of _SCHEMA)
_REQUIRED_COLUMNS = {"study": ("key", "value"),
                     "trials": ("run_id", "participant", "kind", "scheme", "status", "error", "log")}


def _require_catalog_tables(conn: sqlite3.Connection, path: Path) -> None:
    have = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    for table, columns in _REQUIRED_COLUMNS.items():
        if table not in have:
            raise InputError(f"{path} is an SQLite database but not a sharedsteer study catalog: it has no "
                             f"{table} table; give the --out directory of `sharedsteer study run`")
        present = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
        missing = [c for c in columns if c not in present]
        if missing:
            raise InputError(f"{path} is not a sharedsteer study catalog: its {table} table has no column(s) "
                             f"{', '.join(missing)}; give the --out directory of `sharedsteer study run`")


# columns added after the first release; a catalog written before gets them on its next run
_ADDED_COLUMNS = {"trials": (("log_rows", "INTEGER"), ("log_size", "INTEGER"), ("log_sha256", "TEXT")),
                  "obstacles": (("peak_automation_torque", "REAL"),)}


def _add_missing_columns(conn: sqlite3.Connection) -> None:
    for table, columns in _ADDED_COLUMNS.items():
        have = {row[1] for row in conn.execute(f"PRAGMA table_info({table})")}
        for name, kind in columns:
            if name not in have:
                conn.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")


def study_dir_of(conn: sqlite3.Connection) -> Path:
    """The study directory of an open catalog."""
    for _, name, file in conn.execute("PRAGMA database_list"):
        if name == "main" and file:
            return Path(file).parent
    raise ValueError("the catalog connection is not to a file")


class _Transaction:
    def __init__(self, conn: sqlite3.Connection):
        self.conn = conn

    def __enter__(self):
        self.conn.execute("BEGIN IMMEDIATE")
        return self.conn

    def __exit__(self, exc_type, exc, tb):
        self.conn.execute("ROLLBACK" if exc_type else "COMMIT")
        return False


def transaction(conn: sqlite3.Connection) -> _Transaction:
    """``with transaction(conn):`` - one atomic change, rolled back on any exception."""
    return _Transaction(conn)


def read_identity(conn: sqlite3.Connection) -> dict[str, Any]:
    return {k: json.loads(v) for k, v in conn.execute("SELECT key, value FROM study")}


def check_or_write_identity(conn: sqlite3.Connection, identity: Mapping[str, Any], study_dir: str | Path) -> None:
    """Store what the directory holds; refuse to mix a different study into it.

    A rerun with the same identity resumes; any difference (study, seed, participants, the
    definition itself, the ``model`` fingerprint of the code and data that ran the trials)
    would put trials of two plans or two models in one catalog, so it is an error.
    """
    stored = read_identity(conn)
    wanted = json.loads(json.dumps(dict(identity)))
    if stored:
        diff = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
        if "model" in diff:  # checked first: the same study run by other code would pass every other key
            raise InputError(f"{study_dir} holds trials run by other sharedsteer code or data (model "
                             f"{stored.get('model') or 'not recorded, an older version'}; this code is "
                             f"{wanted.get('model')}): resuming would mix the results of two models; use "
                             f"another --out, or resume with the code that started it")
        if diff:
            k = diff[0]
            raise InputError(f"{study_dir} already holds a different study ({k} is {stored.get(k)!r}, "
                             f"this run has {wanted.get(k)!r}); use another --out, or the same options to resume")
        return
    with transaction(conn):
        conn.executemany("INSERT INTO study (key, value) VALUES (?, ?)",
                         [(k, json.dumps(v)) for k, v in wanted.items()])


def condition_id(trial: Mapping[str, Any]) -> str:
    """The condition a trial belongs to: ``scheme``, ``scheme/behavior``, plus sweep overrides;
    training trials form conditions of their own (``coupled_low/intended/training``)."""
    parts = [trial["scheme"]]
    if trial.get("automation_behavior"):
        parts.append(trial["automation_behavior"])
    if trial.get("kind") == "training":
        parts.append("training")
    for k, v in sorted((trial.get("parameter_overrides") or {}).items()):
        parts.append(f"{k}={v}")
    return "/".join(parts)


def add_plan(conn: sqlite3.Connection, trials: Iterable[Mapping[str, Any]],
             participants: Iterable[Mapping[str, Any]]) -> None:
    """Insert participants, conditions and trials not yet in the catalog (status pending)."""
    trials = list(trials)
    planned: dict[str, list] = {}
    for t in trials:
        cid = condition_id(t)
        row = planned.setdefault(cid, [cid, t["scheme"], t["kind"], t.get("automation_behavior"),
                                       json.dumps(t.get("parameter_overrides") or {}, sort_keys=True), 0])
        row[5] += 1
    with transaction(conn):
        conn.executemany(
            "INSERT INTO participants (id, participant_index, group_name, seed, parameters) VALUES (?, ?, ?, ?, ?) "
            "ON CONFLICT(id) DO UPDATE SET parameters = excluded.parameters",
            [(p["id"], p["participant_index"], p.get("group"), p["seed"], json.dumps(p.get("parameters") or {}))
             for p in participants])
        conn.executemany(
            "INSERT INTO conditions (id, scheme, kind, automation_behavior, parameter_overrides, planned_trials) "
            "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT(id) DO UPDATE SET planned_trials = excluded.planned_trials",
            list(planned.values()))
        conn.executemany(
            "INSERT OR IGNORE INTO trials (run_id, participant, trial_order, kind, scheme, automation_behavior, "
            "condition, repetition, seed, spec) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            [(t["run_id"], t.get("participant"), t["trial_index"], t["kind"], t["scheme"],
              t.get("automation_behavior"), condition_id(t), t["repetition"], t["seed"],
              json.dumps(t, sort_keys=True)) for t in trials])


def reset_interrupted(conn: sqlite3.Connection) -> int:
    """Put trials left ``running`` by an interrupted study back to ``pending``; return how many."""
    with transaction(conn):
        cur = conn.execute("UPDATE trials SET status = 'pending', started = NULL WHERE status = 'running'")
        return cur.rowcount


def verify_completed(conn: sqlite3.Connection, study_dir: str | Path) -> tuple[set[str], dict[str, str]]:
    """Check the log of every trial marked completed against its recorded fingerprint.

    Returns
    -------
    good : set of str
        Run ids whose log matches (:func:`sharedsteer.studies.logcheck.verify`).
    bad : dict
        ``{run_id: why}`` for the others: missing, truncated, unreadable, corrupted, or the
        log of another run.
    """
    have = {row[1] for row in conn.execute("PRAGMA table_info(trials)")}
    extra = ", log_rows, log_size, log_sha256" if "log_sha256" in have else ", NULL, NULL, NULL"
    good, bad = set(), {}
    for run_id, log, spec, rows, size, sha in conn.execute(
            f"SELECT run_id, log, spec{extra} FROM trials WHERE status = 'completed' ORDER BY run_id"):
        recorded = None if sha is None else LogFingerprint(rows=int(rows), size=int(size), sha256=sha)
        try:
            trial = json.loads(spec)
        except (TypeError, ValueError):
            trial = None
        why = verify(study_dir, log, trial if isinstance(trial, dict) else None, recorded)
        if why is None:
            good.add(run_id)
        else:
            bad[run_id] = why
    return good, bad


def completed_runs(conn: sqlite3.Connection, study_dir: str | Path) -> set[str]:
    """Run ids marked completed whose log passes :func:`verify_completed` (those a rerun skips)."""
    return verify_completed(conn, study_dir)[0]


def invalidate(conn: sqlite3.Connection, bad: Mapping[str, str]) -> None:
    """Put completed trials whose log is bad back to ``pending`` (their obstacle rows and survey
    answers removed, the reason kept in ``error``), in one transaction."""
    with transaction(conn):
        for run_id, why in bad.items():
            conn.execute("DELETE FROM obstacles WHERE run_id = ?", (run_id,))
            conn.execute("DELETE FROM survey WHERE run_id = ?", (run_id,))
            conn.execute("UPDATE trials SET status = 'pending', error = ?, started = NULL, finished = NULL "
                         "WHERE run_id = ? AND status = 'completed'", (f"log failed verification: {why}", run_id))


def mark_running(conn: sqlite3.Connection, run_ids: Iterable[str]) -> None:
    now = time.time()
    with transaction(conn):
        conn.executemany("UPDATE trials SET status = 'running', started = ?, error = NULL, traceback = NULL "
                         "WHERE run_id = ?", [(now, r) for r in run_ids])


def mark_pending(conn: sqlite3.Connection, run_ids: Iterable[str]) -> None:
    with transaction(conn):
        conn.executemany("UPDATE trials SET status = 'pending', started = NULL WHERE run_id = ? "
                         "AND status = 'running'", [(r,) for r in run_ids])


_OBSTACLE_KEYS = {"obstacle_index", "hit", "fault", "automation_behavior", *OBSTACLE_METRICS}


def _extra(row: Mapping[str, Any]) -> str | None:
    """Keys of an obstacle row beyond the contract (e.g. a simulator's clearance), as JSON."""
    extra = {k: v for k, v in row.items() if k not in _OBSTACLE_KEYS}
    return json.dumps(extra, sort_keys=True, default=str) if extra else None


def _metric(row: Mapping[str, Any], name: str) -> float | None:
    v = row.get(name)
    return None if v is None else float(v)


def record_completed(conn: sqlite3.Connection, trial: Mapping[str, Any], result: Mapping[str, Any], *,
                     started: float, finished: float, fingerprint=None) -> None:
    """Write a completed trial, its obstacle rows and its survey answers in one transaction.

    ``fingerprint`` (:class:`~sharedsteer.studies.logcheck.LogFingerprint`) is what resume and
    ``study status`` check the log against later; when None it is read from the log now (a log
    that cannot be fingerprinted is recorded without one; verification then checks its structure only).
    """
    run_id = trial["run_id"]
    if fingerprint is None and result.get("log"):
        try:
            fingerprint = logcheck.fingerprint(study_dir_of(conn), str(result["log"]), trial)
        except (logcheck.BadLog, OSError, ValueError):
            fingerprint = None
    with transaction(conn):
        conn.execute("DELETE FROM obstacles WHERE run_id = ?", (run_id,))
        conn.execute("DELETE FROM survey WHERE run_id = ?", (run_id,))
        conn.executemany(
            "INSERT INTO obstacles (run_id, obstacle_index, hit, fault, automation_behavior, "
            + ", ".join(OBSTACLE_METRICS) + ", extra) VALUES (?, ?, ?, ?, ?" + ", ?" * len(OBSTACLE_METRICS) + ", ?)",
            [(run_id, int(o["obstacle_index"]), int(bool(o["hit"])), o.get("fault"),
              o.get("automation_behavior", trial.get("automation_behavior")),
              *(_metric(o, m) for m in OBSTACLE_METRICS), _extra(o)) for o in result.get("obstacles") or []])
        survey = result.get("survey") or {}
        conn.executemany(
            "INSERT INTO survey (participant, run_id, item, rating, free_text) VALUES (?, ?, ?, ?, ?)",
            [(trial.get("participant"), run_id, str(item), None if isinstance(v, str) else int(v),
              v if isinstance(v, str) else None) for item, v in survey.items()])
        drawn = result.get("participant_parameters")
        if drawn and trial.get("participant") is not None:  # what the synthetic participant drew
            row = conn.execute("SELECT parameters FROM participants WHERE id = ?", (trial["participant"],)).fetchone()
            merged = {**json.loads(row[0] if row else "{}"), **drawn}
            conn.execute("UPDATE participants SET parameters = ? WHERE id = ?",
                         (json.dumps(merged, sort_keys=True), trial["participant"]))
        conn.execute(
            "UPDATE trials SET status = 'completed', run_status = ?, error = NULL, traceback = NULL, log = ?, "
            "started = ?, finished = ?, wall_time = ?, log_rows = ?, log_size = ?, log_sha256 = ? WHERE run_id = ?",
            (result.get("status"), result.get("log"), started, finished,
             None if result.get("wall_time") is None else float(result["wall_time"]),
             *((fingerprint.rows, fingerprint.size, fingerprint.sha256) if fingerprint is not None
               else (None, None, None)), run_id))


def record_failed(conn: sqlite3.Connection, run_id: str, error: str, traceback_text: str, *,
                  started: float | None, finished: float) -> None:
    """Mark a trial failed with its one-line error and traceback; its partial rows are removed."""
    with transaction(conn):
        conn.execute("DELETE FROM obstacles WHERE run_id = ?", (run_id,))
        conn.execute("DELETE FROM survey WHERE run_id = ?", (run_id,))
        conn.execute("UPDATE trials SET status = 'failed', error = ?, traceback = ?, started = ?, finished = ?, "
                     "wall_time = ? WHERE run_id = ?",
                     (error, traceback_text, started, finished,
                      None if started is None else finished - started, run_id))


# --------------------------------------------------------------------------------------------
# queries into pandas


def read_table(study_dir: str | Path, table: str):
    """A whole catalog table as a pandas DataFrame."""
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    tables = ("study", "participants", "conditions", "trials", "obstacles", "survey")
    if table not in tables:
        raise InputError(f"unknown catalog table {table!r}; tables: {', '.join(tables)}")
    with closing(connect(study_dir)) as conn:
        return pd.read_sql_query(f"SELECT * FROM {table}", conn)


def trials_frame(study_dir: str | Path):
    """One row per trial (``spec`` left out), sorted by run id."""
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    with closing(connect(study_dir)) as conn:
        return pd.read_sql_query(
            "SELECT run_id, participant, trial_order, kind, scheme, automation_behavior, condition, repetition, "
            "seed, status, run_status, error, log, started, finished, wall_time FROM trials ORDER BY run_id", conn)


def obstacles_frame(study_dir: str | Path):
    """One row per obstacle of the completed trials, joined with its trial, sorted by run id."""
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    with closing(connect(study_dir)) as conn:
        # a catalog written before a metric column was added reads it as NULL
        have = {row[1] for row in conn.execute("PRAGMA table_info(obstacles)")}
        return pd.read_sql_query(
            "SELECT o.run_id, t.participant, p.group_name AS \"group\", t.trial_order, t.kind, t.scheme, "
            "t.condition, t.repetition, o.obstacle_index, o.fault, "
            "COALESCE(o.automation_behavior, t.automation_behavior) AS automation_behavior, o.hit, "
            + ", ".join(f"o.{m}" if m in have else f"NULL AS {m}" for m in OBSTACLE_METRICS)
            + ", o.extra FROM obstacles o JOIN trials t ON o.run_id = t.run_id "
            "LEFT JOIN participants p ON t.participant = p.id "
            "WHERE t.status = 'completed' ORDER BY o.run_id, o.obstacle_index", conn)


def survey_frame(study_dir: str | Path):
    """Survey answers joined with the participant's group.

    Deprecated (nothing in the package uses it; it goes in the next release): the study report
    reads ``read_table(study_dir, "survey")``.
    """
    warnings.warn("sharedsteer.studies.catalog.survey_frame is deprecated and goes in the next release; "
                  "use read_table(study_dir, 'survey')", DeprecationWarning, stacklevel=2)
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    with closing(connect(study_dir)) as conn:
        return pd.read_sql_query(
            "SELECT s.participant, p.group_name AS \"group\", s.run_id, s.item, s.rating, s.free_text "
            "FROM survey s LEFT JOIN participants p ON s.participant = p.id ORDER BY s.participant, s.item", conn)


def status_counts(study_dir: str | Path) -> dict[str, int]:
    """``{status: number of trials}`` with every status present (0 when none)."""
    with closing(connect(study_dir)) as conn:
        counts = dict(conn.execute("SELECT status, COUNT(*) FROM trials GROUP BY status").fetchall())
    return {s: int(counts.get(s, 0)) for s in STATUSES}


def verified_status(study_dir: str | Path) -> dict[str, Any]:
    """The state of a study directory as ``study status`` reports it: what the catalog says,
    corrected by checking every completed trial's log and the directory's lock.

    Returns
    -------
    dict
        ``counts`` (``{status: n}`` for pending, running, completed, failed, plus ``bad``: marked
        completed but the log fails :func:`verify_completed`; those are not in ``completed``),
        ``bad`` (``{run_id: why}``), ``runner`` (the :class:`~sharedsteer.studies.lock.LockHolder`
        running the study now, or None) and ``interrupted`` (trials left ``running`` by a runner
        that is gone; counted ``pending``, which is what the next run makes of them).
    """
    runner = read_holder(study_dir)
    with closing(connect(study_dir)) as conn:
        _, bad = verify_completed(conn, study_dir)
    counts = status_counts(study_dir)
    counts["completed"] -= len(bad)
    counts["bad"] = len(bad)
    interrupted = 0
    if runner is None and counts["running"]:
        interrupted = counts["running"]
        counts["pending"] += interrupted
        counts["running"] = 0
    return {"counts": counts, "bad": bad, "runner": runner, "interrupted": interrupted}
