"""Study sessions with real participants at a device wheel (spec 2.2.1, 3.2.6, 3.2.7).

A session drives one participant through their trials of a study definition
(``studies.protocol``): the anonymous participant IDs (``P01``, ...), training trials, the
randomized or counterbalanced order and the group assignment all come from
:func:`~sharedsteer.studies.protocol.expand` with the study seed, so a session and a virtual
pilot of the same study share the plan. Between trials there is a break (3.2.6: a minute);
after the last trial the survey of 3.2.7 - four five-point items and free text - goes into the
catalog's ``survey`` table.

Crash safety: the recorder flushes every second, so killing the process mid-trial loses at most
one second of that trial; on restart, :func:`run_session` finds the trial the catalog left
``running``, keeps what its partial recording holds as ``logs/<run_id>.interrupted-<k>.parquet``
and runs the trial again from its start; completed trials are never rerun. A trial the operator
stops is recorded failed ("stopped by the operator"), never completed, and the session ends.

The survey survives any payload: answers are kept in ``survey/<participant>.pending.json``
before they are checked (:func:`check_survey`); refused ones are answered with the reason,
shown to the participant, and asked again; a survey not saved (the process died, or a scripted
source could not answer again) is asked again, prefilled, when the session is resumed.
"""

from __future__ import annotations

import json
import time as _time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sharedsteer.errors import InputError
from sharedsteer.hil.runtime import PlannerProcess, build_realtime_run, wait_for_device
from sharedsteer.hil.survey import COMMENT_LIMIT, FREE_TEXT_ITEM, SURVEY_ITEMS, check_survey, terminal_survey
from sharedsteer.scenarios.run import automation_kind
from sharedsteer.sim.log import recover
from sharedsteer.studies import catalog
from sharedsteer.studies.protocol import expand, load_study, participant_rows
from sharedsteer.studies.runner import study_identity
from sharedsteer.studies.trial import obstacle_rows, trial_scenario

__all__ = ["COMMENT_LIMIT", "FREE_TEXT_ITEM", "SURVEY_ITEMS", "SessionResult", "check_survey", "run_session",
           "survey_draft", "terminal_survey"]


def _pending_path(out: Path, participant: str) -> Path:
    return out / "survey" / f"{participant}.pending.json"


def _keep_pending(out: Path, participant: str, raw: Any, problem: str | None) -> None:
    """Keep what the participant sent, before any check, until it is saved in the catalog."""
    path = _pending_path(out, participant)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        text = json.dumps({"participant": participant, "answers": raw, "problem": problem,
                           "received": _time.time()}, default=repr)
    except (ValueError, RecursionError):  # circular or absurdly deep (only a scripted source can send it)
        text = json.dumps({"participant": participant, "answers": None, "problem": problem,
                           "received": _time.time(), "note": f"a {type(raw).__name__} that cannot be stored"})
    if len(text) > 1_000_000:  # bounded: a huge payload is noted, not kept whole
        text = json.dumps({"participant": participant, "answers": None, "problem": problem,
                           "received": _time.time(), "note": f"payload of {len(text)} characters not kept"})
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def survey_draft(out_dir, participant: str) -> dict:
    """The answers kept but not saved for ``participant`` (an interrupted or refused survey), as a
    draft to show again: only the items whose values are valid; {} when there is none."""
    try:
        raw = json.loads(_pending_path(Path(out_dir), participant).read_text(encoding="utf-8")).get("answers")
    except (OSError, ValueError, AttributeError):
        return {}
    if not isinstance(raw, dict):
        return {}
    draft = {k: raw[k] for k, _ in SURVEY_ITEMS
             if isinstance(raw.get(k), int) and not isinstance(raw.get(k), bool) and 1 <= raw[k] <= 5}
    if isinstance(raw.get(FREE_TEXT_ITEM), str):
        draft[FREE_TEXT_ITEM] = raw[FREE_TEXT_ITEM]
    return draft


def _ask_survey(survey, participant: str, out: Path, status, log) -> dict | None:
    """Ask until the answers are valid; every answer is kept on disk before it is checked.

    ``survey(participant, problem)`` returns the answers as given (anything) or None when it
    cannot ask again (a JSON file); ``problem`` is None the first time, then why the previous
    answers were refused. Returns the checked answers, or None (the survey stays pending and is
    asked again when the session is resumed).
    """
    problem = None
    while True:
        raw = survey(participant, problem)
        if raw is None:
            log(f"survey of {participant} not saved ({problem}); it is asked again when the session resumes")
            return None
        _keep_pending(out, participant, raw, None)
        try:
            return check_survey(raw)
        except InputError as exc:
            problem = str(exc)
            _keep_pending(out, participant, raw, problem)
            log(f"survey answers refused: {problem}")
            status(state="survey", participant=participant, message="survey", error=problem,
                   draft=survey_draft(out, participant))


@dataclass
class SessionResult:
    """What a session did: the participant, the trials run now, those already done, survey."""

    participant: str
    completed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    recovered: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    survey: dict | None = None
    stopped: list = field(default_factory=list)
    survey_pending: bool = False


def _identity(d, n: int, seed: int) -> dict:
    ident = study_identity(d, n, seed, sessions=True)
    ident["kind"] = "session"
    return ident


def run_session(study, out_dir, *, wheel, participant: str | None = None, participants: int | None = None,
                seed: int = 0, include_training: bool = True, break_seconds: float = 60.0, ui=None,
                wait_for_operator: bool = False, survey: Callable[[str], dict] | None = None,
                duration: float | None = None, storm_misses: int = 50, log: Callable[[str], None] = print,
                device_timeout: float = 30.0) -> SessionResult:
    """Run (or resume) one participant's session of ``study`` into ``out_dir``.

    Parameters
    ----------
    study
        Study definition: built-in name (``ch2``, ``ch3``) or TOML path.
    out_dir
        The study directory (logs and ``study.sqlite``); the same directory resumes.
    wheel
        The device wheel (:func:`sharedsteer.hil.runtime.open_wheel`).
    participant
        Anonymous ID (``P03``); None takes the first participant with trials left.
    participants, seed
        Size of the plan and study seed (the definition's participant count by default).
    include_training
        Drive the training trials first (the between design's, 3.2.6).
    break_seconds
        Break between trials (s); with ``wait_for_operator`` the next trial also waits for the
        operator's "next" on the operator page.
    ui
        A :class:`~sharedsteer.hil.server.UiHub` (driver view, operator page) or None.
    survey
        ``survey(participant, problem) -> answers`` after the last trial (:func:`terminal_survey`);
        ``problem`` is None, then why the previous answers were refused (the source shows it and
        asks again, or returns None to leave the survey pending until the session resumes).
        None skips the survey.
    duration
        Override of every trial's duration (s), for pilots.
    device_timeout
        Seconds to wait for a UDP rig's first packet before each trial (``--device-timeout``).
    """
    d = load_study(study)
    n = d.participants if participants is None else int(participants)
    trials = [t for t in expand(d, n, seed, include_training=include_training) if t.participant is not None]
    out = Path(out_dir)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    with closing(catalog.connect(out, create=True)) as conn:
        catalog.check_or_write_identity(conn, _identity(d, n, seed), out)
        catalog.add_plan(conn, [t.to_dict() for t in trials], participant_rows(trials))
        interrupted = [r[0] for r in conn.execute("SELECT run_id FROM trials WHERE status = 'running'")]
        catalog.reset_interrupted(conn)
        done = catalog.completed_runs(conn, out)
    ids = sorted({t.participant for t in trials})
    with closing(catalog.connect(out)) as conn:
        surveyed = {r[0] for r in conn.execute("SELECT DISTINCT participant FROM survey")}
    if participant is None:
        left = [p for p in ids if any(t.run_id not in done for t in trials if t.participant == p)
                or (survey is not None and p not in surveyed)]
        if not left:
            raise InputError(f"every participant of {d.name} in {out} has completed the session; add participants "
                             "with --participants or use another --out")
        participant = left[0]
    elif participant not in ids:
        raise InputError(f"unknown participant {participant!r}; this plan has {ids[0]}..{ids[-1]}")
    mine = sorted((t for t in trials if t.participant == participant), key=lambda t: t.trial_index)
    result = SessionResult(participant=participant)
    for run_id in interrupted:  # keep what the killed trial recorded (all but its last second)
        partial = out / "logs" / f"{run_id}.parquet.partial"
        if partial.exists():
            k = 1
            while (out / "logs" / f"{run_id}.interrupted-{k}.parquet").exists():
                k += 1
            target = out / "logs" / f"{run_id}.interrupted-{k}.parquet"
            try:
                recover(partial, target, extra_metadata={"status": "interrupted"})
                result.recovered.append(str(target.relative_to(out)))
                log(f"{run_id} was interrupted: its recording is kept as {target.relative_to(out)}; it runs again")
            except Exception as exc:  # an empty partial (killed in its first second)
                log(f"{run_id} was interrupted before its first second was written ({type(exc).__name__})")
            partial.unlink()

    planners: dict = {}
    status = (lambda **kw: ui.set_status(**kw)) if ui is not None else (lambda **kw: None)
    first = True
    try:
        for t in mine:
            if t.run_id in done:
                result.skipped.append(t.run_id)
                continue
            td = t.to_dict()
            if duration is not None:
                td["scenario_overrides"] = dict(td["scenario_overrides"], duration=float(duration))
            scenario = trial_scenario(td)
            if not first:
                status(state="break", participant=participant, message=f"break: {break_seconds:.0f} s")
                log(f"break {break_seconds:.0f} s")
                if ui is not None and wait_for_operator:
                    ui.wait_for_action(("next", "start"), timeout=None)
                else:
                    _time.sleep(break_seconds)
            elif ui is not None and wait_for_operator:
                status(state="waiting", participant=participant, message="waiting for the operator to start")
                ui.wait_for_action(("start", "next"), timeout=None)
            first = False
            kind = automation_kind(t.scheme, scenario)
            planner = None
            if kind == "nmpc":
                key = (t.scheme == "active_safety", scenario.track, scenario.speed)
                if key not in planners:
                    planners[key] = PlannerProcess(scenario, t.scheme)
                planner = planners[key]
            rel = Path("logs") / f"{t.run_id}.parquet"
            meta = {"run_id": t.run_id, "participant": participant, "trial_id": t.run_id, "kind": t.kind}
            rr = build_realtime_run(scenario, scheme=t.scheme, wheel=wheel, out=out / rel, seed=t.seed, ui=ui,
                                    planner=planner, storm_misses=storm_misses, trial_metadata=meta)
            with closing(catalog.connect(out)) as conn:
                catalog.mark_running(conn, [t.run_id])
            started = _time.time()
            log(f"{t.run_id} ({t.kind}, {t.scheme}) starts")
            status(state="running", participant=participant, trial=t.run_id, message=f"{t.kind} trial {t.run_id}")
            wait_for_device(wheel, device_timeout)
            res = rr.execute()
            rr.close()
            finished = _time.time()
            with closing(catalog.connect(out)) as conn:
                if res.stopped and not res.safe_reason:
                    # aborted by the operator: never counted completed, driven again on resume
                    catalog.record_failed(conn, t.run_id, "stopped by the operator (aborted, not completed)",
                                          json.dumps(res.timing), started=started, finished=finished)
                    result.stopped.append(t.run_id)
                    log(f"{t.run_id} was stopped by the operator; rerun the session to drive it again")
                    break
                if res.safe_reason:
                    catalog.record_failed(conn, t.run_id, f"safe state: {res.safe_reason}", json.dumps(res.timing),
                                          started=started, finished=finished)
                    result.failed.append(t.run_id)
                    log(f"{t.run_id} ended in the safe state ({res.safe_reason}); rerun the session to repeat it")
                    break
                rows = obstacle_rows(td, scenario, rr.run, res.run)
                catalog.record_completed(conn, td, {"status": res.status, "log": str(rel), "obstacles": rows,
                                                    "wall_time": res.wall_time}, started=started, finished=finished)
            result.completed.append(t.run_id)
            log(f"{t.run_id} completed: {res.message}")
        else:
            answers = None
            if survey is not None and not (participant in surveyed and not result.completed):
                status(state="survey", participant=participant, message="survey",
                       draft=survey_draft(out, participant))
                answers = _ask_survey(survey, participant, out, status, log)
                result.survey_pending = answers is None
            if answers is not None:
                last = mine[-1]
                with closing(catalog.connect(out)) as conn, catalog.transaction(conn):
                    conn.execute("DELETE FROM survey WHERE run_id = ?", (last.run_id,))
                    conn.executemany(
                        "INSERT INTO survey (participant, run_id, item, rating, free_text) VALUES (?, ?, ?, ?, ?)",
                        [(participant, last.run_id, k, None if isinstance(v, str) else v,
                          v if isinstance(v, str) else None) for k, v in answers.items()])
                _pending_path(out, participant).unlink(missing_ok=True)  # saved: nothing pending
                result.survey = answers
            if result.survey_pending:
                status(state="finished", participant=participant,
                       message="session finished; the survey is asked again when the session resumes")
            else:
                status(state="finished", participant=participant, message="session finished: thank you")
    finally:
        for p in planners.values():
            p.close()
    return result
