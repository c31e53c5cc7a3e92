"""One trial of a virtual study: scenario + scheme + a synthetic participant -> log and metrics.

:func:`run_trial` is the trial function the study runner calls in its workers
(``sharedsteer.studies.trial:run_trial``). It applies the trial's scenario overrides, turns the
automation behavior of a Chapter 3 fault trial into scenario data (idle: the automation does
not perceive the obstacle; adversarial: the automation's fault setting starts an evasion into
the oncoming lane ``time_available`` before the oncoming obstacle, which it does not perceive),
builds the synthetic participant from its seed, runs the trial,
writes the log, and computes every metric of 2.2.5 / 3.2.7 with ``analysis.metrics`` on the
logged trajectory, exactly as for a human participant's log.
"""

from __future__ import annotations

import dataclasses
import time as _time
from pathlib import Path
from typing import Any

import numpy as np

from sharedsteer.analysis.metrics import CHAPTER3_ANALYSED, CHAPTER3_DESCRIPTIVE, obstacle_metrics
from sharedsteer.driver.synthetic import DriverParams, draw_participant
from sharedsteer.errors import InputError
from sharedsteer.models.steering import TABLE_3_1
from sharedsteer.scenarios.result import RunResult
from sharedsteer.scenarios.run import Run, build_run
from sharedsteer.scenarios.scenario import ObstacleSchedule, ObstacleSpec, Scenario, load_scenario
from sharedsteer.scenarios.world import hit_boundaries
from sharedsteer.schemes.ids import CHAPTER3
from sharedsteer.sim.log import read_log

_PLANNERS: dict = {}


def trial_scenario(trial: dict) -> Scenario:
    """The scenario of a trial: the named scenario with the trial's overrides applied."""
    sc = load_scenario(trial.get("scenario", "ch2"))
    ov = dict(trial.get("scenario_overrides") or {})
    changes: dict[str, Any] = {}
    for key in ("start_station", "duration"):
        if ov.get(key) is not None:
            changes[key] = float(ov[key])
    trigger = ov.get("obstacle_trigger") or {}
    appear = float(trigger.get("time_to_collision", 0.0)) if trigger.get("rule") == "time_to_collision" else 0.0
    behavior = trial.get("automation_behavior")
    if "obstacles" in ov and ov["obstacles"] is not None:
        obstacles = []
        for o in ov["obstacles"]:
            spec = ObstacleSpec(**{**o, "appear_ttc": o.get("appear_ttc") or appear})
            if behavior == "idle":
                # idle automation: the automation fails to activate: it does not perceive it
                spec = dataclasses.replace(spec, hidden_from_automation=True)
            elif behavior == "adversarial":
                # adversarial automation: it swerves into the oncoming lane with no obstacle in
                # its own, when the oncoming obstacle is time_available away (3.2.6)
                spec = dataclasses.replace(spec, hidden_from_automation=True)
                reach = appear if appear > 0 else 1.5
                changes["adversarial_station"] = spec.station - reach * sc.speed
            obstacles.append(spec)
        changes["obstacles"] = tuple(obstacles)
        changes["obstacle_schedule"] = None
    if ov.get("obstacle_schedule"):
        changes["obstacle_schedule"] = ObstacleSchedule(**ov["obstacle_schedule"])
    return dataclasses.replace(sc, **changes)


def _fault_of(spec: ObstacleSpec) -> str:
    if spec.hidden_from_human:
        return "human"
    if spec.hidden_from_automation:
        return "automation"
    return "none"


def acting_stiffness(data, default: float) -> float:
    """K_A (N m/rad) that acted in a run: the logged ``automation_stiffness`` while the automation was engaged
    (a sweep's value, not the scheme's Table 3.1 entry), or ``default`` if it never engaged.

    >>> import pandas as pd
    >>> acting_stiffness(pd.DataFrame({"automation_stiffness": [0.0, 12.0, 12.0], "automation_engaged": [0, 1, 1]}), 5.96)
    12.0
    >>> acting_stiffness(pd.DataFrame({"automation_stiffness": [0.0], "automation_engaged": [0]}), 5.96)
    5.96
    """
    # logs of 0.1, before the channel was renamed (issue 17), call it ``torque_kp``
    column = "automation_stiffness" if "automation_stiffness" in data else "torque_kp"
    if column not in data or "automation_engaged" not in data:
        return float(default)
    engaged = data[column][data["automation_engaged"].astype(bool)]
    return float(engaged.median()) if len(engaged) else float(default)


def obstacle_rows(trial: dict, scenario: Scenario, run: Run, result: RunResult) -> list[dict]:
    """The per-obstacle metrics rows of a finished run (2.2.5, 3.2.7), from its log.

    The one home of a run's obstacle rows: the virtual trial (:func:`run_trial`) and a human
    session (:func:`sharedsteer.hil.session.run_session`) both record these, so a participant's
    rows and a synthetic participant's rows of the same trial have the same columns and values.
    The metrics are computed with :func:`~sharedsteer.analysis.metrics.obstacle_metrics` on the
    logged trajectory; hits by the scenario's boundary (3.2.7 for Chapter 3: the circumscribed
    ellipse expanded by the vehicle), the world's exact check beside them as ``world_hit``; the
    driver-setpoint and lag metrics of a Chapter 3 trial use the K_A that acted, read from the log
    (:func:`acting_stiffness`).

    Parameters
    ----------
    trial : dict
        The JSON dict of a :class:`sharedsteer.studies.protocol.Trial` (``scheme`` and
        ``automation_behavior`` are read).
    scenario : Scenario
        The trial's scenario (:func:`trial_scenario`).
    run : Run
        The assembled run (:func:`sharedsteer.scenarios.run.build_run`, or the ``run`` of a
        real-time run): its centerline and vehicle metadata.
    result : RunResult
        What the run returned; its ``log`` is read.

    Returns
    -------
    list of dict
        One row per physical obstacle, in index order: ``obstacle_index``, ``hit`` (0/1),
        ``world_hit`` (0/1), ``min_clearance`` (m), ``obstacle_kind`` (if the obstacle has one),
        and either ``fault``, ``rms_lateral_deviation`` (m), ``approach_distance`` (m) (Chapter 2,
        no automation behavior) or ``automation_behavior`` and the Chapter 3 metrics
        (``peak_excursion`` m, ``excursion_time`` s, ``take_over_time`` s, ``peak_steering_angle``
        rad, ``peak_driver_setpoint`` rad, ``peak_driver_torque`` N m, ``driver_lag`` s,
        ``peak_automation_torque`` N m). [] for a
        run without obstacles.
    """
    physical = list(result.obstacles)
    if not physical:
        return []
    log = read_log(result.log)
    scheme = str(trial["scheme"])
    behavior = trial.get("automation_behavior") or ("manual" if scheme == "manual" else "intended")
    interaction = TABLE_3_1.get(scheme if scheme in CHAPTER3 or scheme == "manual" else "", None) \
        if trial.get("automation_behavior") is not None else None
    if interaction is not None:
        interaction = dataclasses.replace(interaction, automation_stiffness=acting_stiffness(
            log.data, interaction.automation_stiffness))
    # the scenario's definition of a hit (3.2.7 for Chapter 3: the circumscribed ellipse,
    # expanded by the vehicle, against the trajectory); the world's exact check is world_hit
    shapes, expansion = hit_boundaries(scenario, [o.shape for o in physical])
    m = obstacle_metrics(log.data, run.centerline, shapes,
                         automation_behavior=behavior, vehicle_length=run.metadata["vehicle_length"],
                         vehicle_width=run.metadata["vehicle_width"], expansion=expansion,
                         lane_offset=scenario.lane_offset, interaction=interaction)
    rows = []
    for o, r in zip(physical, m["obstacles"]):
        row = {"obstacle_index": o.index, "hit": int(r["hit"]), "world_hit": int(o.index in result.hits),
               "min_clearance": result.clearances[o.index]}
        if o.spec.kind:
            row["obstacle_kind"] = o.spec.kind
        if trial.get("automation_behavior") is None:
            row.update(fault=_fault_of(o.spec), rms_lateral_deviation=r["rms_lateral_deviation"],
                       approach_distance=r["approach_distance"])
        else:
            row["automation_behavior"] = behavior
            for k in CHAPTER3_ANALYSED + CHAPTER3_DESCRIPTIVE:
                row[k] = r[k]
        rows.append(row)
    return rows


def run_trial(trial: dict, out_dir: str, *, driver_state=None, driver_base: DriverParams | None = None,
              observe=None) -> dict:
    """Run one trial; write ``out_dir/logs/<run_id>.parquet``; return its result record.

    Parameters
    ----------
    trial
        The JSON dict of a :class:`sharedsteer.studies.protocol.Trial`.
    out_dir
        The study directory.
    driver_state
        A :class:`~sharedsteer.driver.synthetic.DriverState` carried from the participant's
        previous trial (trust, expectancy), or None for a fresh participant.
    driver_base
        The population's :class:`~sharedsteer.driver.synthetic.DriverParams` around which the
        participant is drawn (default: the documented defaults); calibration scripts pass theirs.
    observe
        Called with the built :class:`~sharedsteer.scenarios.run.Run` before it runs (None: not
        called): how :func:`sharedsteer.studies.trace.trace_trial` records the driver's internals
        without changing the trial.

    Returns
    -------
    dict
        ``run_id``, ``log`` (relative path), ``status``, ``obstacles`` (one metrics row per
        physical obstacle), ``survey`` (None), ``wall_time`` (s), ``driver_state``.
    """
    start = _time.perf_counter()
    run_id = str(trial["run_id"])
    scheme = str(trial["scheme"])
    scenario = trial_scenario(trial)
    overrides = dict(trial.get("parameter_overrides") or {})
    pseed = trial.get("participant_seed")
    base = DriverParams() if driver_base is None else driver_base
    params = draw_participant(np.random.default_rng(int(pseed)), base) if pseed is not None else base
    rel = Path("logs") / f"{run_id}.parquet"
    out = Path(out_dir) / rel
    # one planner per automation configuration and worker (a planner costs ~1 s to build)
    key = (scenario.track, scenario.vehicle, scenario.speed, scheme == "active_safety", scheme == "automatic")
    planner = _PLANNERS.get(key)
    run = build_run(scenario, scheme=scheme, seed=int(trial["seed"]), out=out, driver_params=params,
                    driver_state=driver_state, planner=planner, **_build_overrides(overrides))
    if run.planner is not None:
        _PLANNERS[key] = run.planner  # reuse the compiled NMPC in this worker
    if observe is not None:
        observe(run)
    result = run.run()
    rows = obstacle_rows(trial, scenario, run, result)
    return {"run_id": run_id, "log": str(rel), "status": result.status, "obstacles": rows, "survey": None,
            "wall_time": _time.perf_counter() - start, "driver_state": result.driver_state}


SWEEP_PARAMETERS = ("automation_stiffness",)
"""The parameters :func:`run_trial` lets a sweep change (``parameter_overrides``), in N m/rad."""


def _build_overrides(overrides: dict) -> dict:
    """Sweep parameters that change how the run is assembled (``automation_stiffness``)."""
    known = set(SWEEP_PARAMETERS)
    if "automation_impedance" in overrides:  # its name in 0.1 (issue 17), removed in 0.3
        overrides = {("automation_stiffness" if k == "automation_impedance" else k): v for k, v in overrides.items()}
    unknown = set(overrides) - known
    if unknown:
        raise InputError(f"unknown parameter override(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(known))}")
    return {"automation_stiffness": float(overrides["automation_stiffness"])} if "automation_stiffness" in overrides else {}
