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
and runs the trial again from its start; completed trials are never rerun.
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

SURVEY_ITEMS = (
    ("driving_satisfaction", "Driving satisfaction"),
    ("trust_in_automation", "Trust in automation"),
    ("awareness_of_automation_actions", "Awareness of automation actions"),
    ("perceived_control", "Perceived control over the vehicle"),
)
"""The four survey items of 3.2.7, rated 1 (Very Low) to 5 (Very High)."""
FREE_TEXT_ITEM = "comments"


def check_survey(answers: dict) -> dict:
    """Validate survey answers: every item an integer 1..5, ``comments`` optional text."""
    out = {}
    for key, label in SURVEY_ITEMS:
        v = answers.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 5:
            raise InputError(f"survey item {key!r} ({label}) must be a whole number 1 (Very Low) .. 5 (Very High), "
                             f"got {v!r}")
        out[key] = v
    unknown = set(answers) - {k for k, _ in SURVEY_ITEMS} - {FREE_TEXT_ITEM}
    if unknown:
        raise InputError(f"unknown survey item(s) {', '.join(sorted(unknown))}")
    text = answers.get(FREE_TEXT_ITEM)
    if text:
        out[FREE_TEXT_ITEM] = str(text)
    return out


def terminal_survey(participant: str) -> dict:
    """Ask the survey on the terminal (the operator reads the items to the participant)."""
    print(f"Survey for {participant}: rate 1 (Very Low) to 5 (Very High)")
    answers: dict[str, Any] = {}
    for key, label in SURVEY_ITEMS:
        while True:
            raw = input(f"  {label}: ").strip()
            if raw in ("1", "2", "3", "4", "5"):
                answers[key] = int(raw)
                break
            print("  please answer 1, 2, 3, 4 or 5")
    answers[FREE_TEXT_ITEM] = input("  Comments (free text, optional): ").strip()
    return check_survey(answers)


@dataclass
class SessionResult:
    """What a session did: the participant, the trials run now, those already done, survey."""

    participant: str
    completed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    recovered: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    survey: dict | None = None


def _identity(d, n: int, seed: int) -> dict:
    from sharedsteer.studies.runner import study_identity

    ident = study_identity(d, n, seed, sessions=True)
    ident["kind"] = "session"
    return ident


def _obstacle_rows(rr, trial: dict, scenario, log_path: Path) -> list[dict]:
    """Per-obstacle metrics of a finished trial, as the virtual trial function computes them."""
    from sharedsteer.analysis.metrics import obstacle_metrics
    from sharedsteer.sim.log import read_log

    comps = rr.components
    world = comps["world"]
    physical = list(world.obstacles)
    if not physical:
        return []
    log = read_log(log_path)
    md = rr.run.metadata
    behavior = trial.get("automation_behavior") or ("manual" if trial["scheme"] == "manual" else "intended")
    m = obstacle_metrics(log.data, comps["road"].centerline, [o.shape for o in physical],
                         automation_behaviour=behavior, vehicle_length=md["vehicle_length"],
                         vehicle_width=md["vehicle_width"], expansion="footprint", lane_offset=scenario.lane_offset)
    rows = []
    for o, r in zip(physical, m["obstacles"]):
        row = {"obstacle_index": o.index, "hit": int(r["hit"]), "world_hit": int(o.index in world.hit_set),
               "min_clearance": float(world.min_clearance[o.index])}
        keys = (("rms_lateral_deviation", "approach_distance") if trial.get("automation_behavior") is None else
                ("peak_excursion", "excursion_time", "take_over_time", "peak_steering_angle", "peak_driver_setpoint",
                 "peak_driver_torque", "driver_lag"))
        for k in keys:
            v = r.get(k)
            row[k] = None if v is None else float(v)
        if trial.get("automation_behavior") is not None:
            row["automation_behavior"] = behavior
        rows.append(row)
    return rows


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
        ``survey(participant) -> answers`` after the last trial (:func:`terminal_survey`);
        None skips the survey.
    duration
        Override of every trial's duration (s), for pilots.
    device_timeout
        Seconds to wait for a UDP rig's first packet before each trial (``--device-timeout``).
    """
    from sharedsteer.hil.runtime import PlannerProcess, build_realtime_run, wait_for_device
    from sharedsteer.scenarios.run import _automation_kind
    from sharedsteer.sim.log import recover
    from sharedsteer.studies import catalog
    from sharedsteer.studies.protocol import expand, load_study, participant_rows
    from sharedsteer.studies.trial import trial_scenario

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
    if participant is None:
        left = [p for p in ids if any(t.run_id not in done for t in trials if t.participant == p)]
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
            kind = _automation_kind(t.scheme, scenario)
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
                if res.safe_reason:
                    catalog.record_failed(conn, t.run_id, f"safe state: {res.safe_reason}", json.dumps(res.timing),
                                          started=started, finished=finished)
                    result.failed.append(t.run_id)
                    log(f"{t.run_id} ended in the safe state ({res.safe_reason}); rerun the session to repeat it")
                    break
                rows = _obstacle_rows(rr, td, scenario, out / rel)
                catalog.record_completed(conn, td, {"status": res.status, "log": str(rel), "obstacles": rows,
                                                    "wall_time": res.wall_time}, started=started, finished=finished)
            result.completed.append(t.run_id)
            log(f"{t.run_id} completed: {res.message}")
        else:
            if survey is not None:
                status(state="survey", participant=participant, message="survey")
                answers = check_survey(survey(participant))
                last = mine[-1]
                with closing(catalog.connect(out)) as conn, catalog.transaction(conn):
                    conn.execute("DELETE FROM survey WHERE run_id = ?", (last.run_id,))
                    conn.executemany(
                        "INSERT INTO survey (participant, run_id, item, rating, free_text) VALUES (?, ?, ?, ?, ?)",
                        [(participant, last.run_id, k, None if isinstance(v, str) else v,
                          v if isinstance(v, str) else None) for k, v in answers.items()])
                result.survey = answers
            status(state="finished", participant=participant, message="session finished: thank you")
    finally:
        for p in planners.values():
            p.close()
    return result
