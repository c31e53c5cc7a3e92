"""What a synthetic participant perceived and decided, step by step, in one trial of a study.

A study's log holds what the wheel, the vehicle and the agents' outputs did; why a virtual
participant hit an obstacle or fought the automation lies in the driver model's internal state
(the torque it made out, whether it went along, its conviction, grip and arm, the path it
intended). :func:`trace_trial` reruns one trial of a study directory with those recorded at every
driver step, after rerunning the participant's earlier trials of the session when the study
carries participant state (trust, expectancy), so the traced run is the catalogued one; it then
compares the rerun's obstacle rows with the catalog's (``reproduced``). The run itself is the
shipped trial function (:func:`sharedsteer.studies.trial.run_trial`): the recorder only reads the
driver's state after each step.

``sharedsteer study trace DIR RUN_ID`` is the command (``docs/studies.md``, "Tracing a virtual
participant"); the columns are :data:`TRACE_COLUMNS`.
"""

from __future__ import annotations

import json
import math
import tempfile
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sharedsteer.analysis.figures import pyplot
from sharedsteer.errors import InputError
from sharedsteer.sim.log import read_log
from sharedsteer.studies import catalog
from sharedsteer.studies.runner import DEFAULT_TRIAL_FUNCTION, model_fingerprint
from sharedsteer.studies.trial import run_trial

TRACE_COLUMNS = {
    "time": "s, the driver step's time",
    "station": "m along the centerline",
    "lateral_offset": "m from the centerline, left positive",
    "steering_angle": "rad, the wheel the driver feels",
    "external_torque": "N m, the torque the driver makes out as the automation's (+ left)",
    "torque_reacted": "1 once the driver has reacted to a torque episode",
    "following": "1 while the driver goes along with the torque",
    "conviction": "0 going along .. 1 holding firm",
    "yield_level": "0 .. 1, how far the setpoint follows the wheel",
    "trust": "0 .. 1",
    "co_contraction": "0 .. 1",
    "grip": "1 the load-adapted grip .. 0 relaxed",
    "arm_stiffness": "N m/rad, K_H applied (co-contraction included)",
    "arm_damping": "N m s/rad, B_H applied",
    "held_load": "N m, the sustained external torque the arm adapts to",
    "driver_setpoint": "rad, theta_H",
    "intended_offset": "m, the driver's intended path at the vehicle's station",
    "evasions": "number of evasions the driver is committed to (swerve, hold or return)",
    "evasion_side": "+1 left, -1 right, 0 none: the side of the first committed evasion",
    "passing_offset": "m, the offset that evasion passes at (NaN without one)",
    "led_wheel_angle": "rad, the wheel angle the driver predicts the torque leads to",
    "learnt_stiffness": "N m/rad, how stiff the driver has learnt the torque to be",
    "evidence": "largest accumulated evidence of a collision course (commits at 1)",
    "obstacles_in_view": "number of obstacles the driver sees",
    "automation_setpoint": "rad, theta_A, from the rerun's log at the same instant",
    "automation_torque": "N m, the motor's torque at the wheel, from the rerun's log",
}
"""Columns of a trace (one row per driver step) with their units."""

_FROM_LOG = ("automation_setpoint", "automation_torque")


@dataclass(frozen=True)
class TraceResult:
    """A traced trial.

    Attributes
    ----------
    run_id : str
        The trial.
    frame : pandas.DataFrame
        One row per driver step, :data:`TRACE_COLUMNS`.
    obstacles : list of dict
        The rerun's obstacle rows (metrics of 2.2.5 / 3.2.7).
    catalog_obstacles : list of dict
        The study catalog's rows of the trial (empty if it did not complete).
    reproduced : bool
        The rerun's hits and metrics equal the catalog's.
    model_matches : bool
        The study was run by this code (same model fingerprint); if not, the trace is of this
        code's model and need not reproduce the catalogued trial.
    """

    run_id: str
    frame: Any
    obstacles: list
    catalog_obstacles: list
    reproduced: bool
    model_matches: bool


def _recorder(rows: list):
    """Wrap a driver's ``act`` so that every step appends a row of its internals to ``rows``."""
    def wrap(driver):
        act = driver.act

        def recorded(obs):
            a = act(obs)
            s = driver.state
            plan = next(iter(s.avoiding.values()), None)
            rows.append({
                "time": obs.time, "station": obs.station, "lateral_offset": obs.lateral_offset,
                "steering_angle": obs.steering_angle, "external_torque": s.felt,
                "torque_reacted": int(s.torque_reacted), "following": int(s.following),
                "conviction": s.conviction, "yield_level": s.yield_level, "trust": s.trust,
                "co_contraction": s.co_contraction, "grip": s.grip, "arm_stiffness": a.arm_stiffness,
                "arm_damping": a.arm_damping, "held_load": s.held_load, "driver_setpoint": a.driver_setpoint,
                "intended_offset": driver.intended_offset(obs.station), "evasions": len(s.avoiding),
                "evasion_side": plan[0] if plan else 0.0, "passing_offset": plan[1] if plan else math.nan,
                "led_wheel_angle": s.led_wheel_angle,
                "learnt_stiffness": driver.felt_automation_stiffness(),
                "evidence": max(s.evidence.values(), default=0.0), "obstacles_in_view": len(obs.obstacles),
            })
            return a

        driver.act = recorded
        return driver

    def observe(run):
        component = run.simulator.diagram.components.get("driver")
        if component is None or not hasattr(component, "make_driver"):
            raise InputError("this trial has no synthetic driver to trace (a baseline run such as Automatic "
                             "Control); trace a participant's trial")
        make = component.make_driver
        component.make_driver = lambda rng: wrap(make(rng))  # a driver built at a later reset
        if component.driver is not None:
            wrap(component.driver)
    return observe


def _same(a: list, b: list) -> bool:
    """Obstacle rows equal in index, hit and every metric both have (NaN equal to NaN or None)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(sorted(a, key=lambda r: r["obstacle_index"]), sorted(b, key=lambda r: r["obstacle_index"])):
        for k in ("obstacle_index", "hit", *catalog.OBSTACLE_METRICS):
            va, vb = ra.get(k), rb.get(k)
            na = va is None or (isinstance(va, float) and math.isnan(va))
            nb = vb is None or (isinstance(vb, float) and math.isnan(vb))
            if na or nb:
                if na != nb:
                    return False
            elif float(va) != float(vb):
                return False
    return True


def trace_trial(study_dir: str | Path, run_id: str) -> TraceResult:
    """Rerun ``run_id`` of a study directory with the synthetic driver's internals recorded.

    Parameters
    ----------
    study_dir
        A directory written by ``sharedsteer study run`` (its ``study.sqlite`` holds every
        trial's specification).
    run_id
        A participant's trial, e.g. ``P05-T03``.

    Returns
    -------
    TraceResult

    Raises
    ------
    InputError
        If the directory has no catalog or holds sessions of real participants, the run id is
        not in it (the message lists a few that are), or the trial has no synthetic driver (a
        baseline run).
    """
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    with closing(catalog.connect(study_dir)) as conn:
        identity = catalog.read_identity(conn)
        if identity.get("kind") == "session":
            raise InputError(f"{study_dir} holds sessions of real participants (sharedsteer study session): "
                             f"there is no synthetic participant to trace; trace a virtual study's trial")
        row = conn.execute("SELECT spec, participant FROM trials WHERE run_id = ?", (str(run_id),)).fetchone()
        if row is None:
            some = [r[0] for r in conn.execute("SELECT run_id FROM trials WHERE participant IS NOT NULL "
                                               "ORDER BY run_id LIMIT 5")]
            raise InputError(f"run {run_id!r} is not a trial of {study_dir}; its trials include "
                             f"{', '.join(some) or 'none'} (sharedsteer study status DIR lists them)")
        trial, participant = json.loads(row[0]), row[1]
        earlier = []
        if identity.get("sessions") and participant is not None:
            earlier = [json.loads(r[0]) for r in conn.execute(
                "SELECT spec FROM trials WHERE participant = ? AND trial_order < ? ORDER BY trial_order",
                (participant, int(trial["trial_index"])))]
        catalogued = [dict(zip(("obstacle_index", "hit", *catalog.OBSTACLE_METRICS), r)) for r in conn.execute(
            "SELECT obstacle_index, hit, " + ", ".join(catalog.OBSTACLE_METRICS)
            + " FROM obstacles WHERE run_id = ? ORDER BY obstacle_index", (str(run_id),))]
    if participant is None:
        raise InputError(f"run {run_id!r} is a baseline run without a participant (no synthetic driver to "
                         f"trace); trace a participant's trial")
    rows: list[dict] = []
    state = None
    with tempfile.TemporaryDirectory(prefix="sharedsteer-trace-") as tmp:
        # the session up to the trial, as the runner ran it (the state a trial returns goes to the next)
        for t in earlier:
            state = run_trial(t, tmp, driver_state=state)["driver_state"]
        result = run_trial(trial, tmp, driver_state=state, observe=_recorder(rows))
        logged = read_log(Path(tmp) / result["log"]).data
    obstacles = result["obstacles"]
    frame = pd.DataFrame(rows, columns=[c for c in TRACE_COLUMNS if c not in _FROM_LOG])
    # the automation's side of the same instants: the log samples every exchange, the driver acts
    # on the same ticks, so the times are the same floats
    frame = pd.merge_asof(frame, logged[["time", *_FROM_LOG]].sort_values("time"), on="time",
                          direction="nearest", tolerance=1e-9)
    return TraceResult(run_id=str(run_id), frame=frame[list(TRACE_COLUMNS)],
                       obstacles=obstacles, catalog_obstacles=catalogued,
                       reproduced=bool(catalogued) and _same(obstacles, catalogued),
                       model_matches=identity.get("model") == model_fingerprint(DEFAULT_TRIAL_FUNCTION))


def trace_figure(trace: TraceResult):
    """Four panels against time: the vehicle's and the intended offset; the wheel, the driver's
    setpoint, the automation's and the wheel the torque leads to; the external torque and the
    conviction (once the driver has reacted to a torque); the arm's
    stiffness with the steps the driver goes along shaded.

    Returns
    -------
    matplotlib.figure.Figure
    """
    f = trace.frame
    fig, axes = pyplot().subplots(4, 1, figsize=(9, 9), sharex=True)
    t = f["time"]
    axes[0].plot(t, f["lateral_offset"], label="vehicle")
    axes[0].plot(t, f["intended_offset"], "--", label="intended path")
    axes[0].set_ylabel("lateral offset (m)")
    axes[1].plot(t, f["steering_angle"], label="wheel")
    axes[1].plot(t, f["driver_setpoint"], label="driver setpoint")
    axes[1].plot(t, f["automation_setpoint"], "-.", lw=0.8, label="automation setpoint")
    axes[1].plot(t, f["led_wheel_angle"], ":", label="where the torque leads")
    axes[1].set_ylabel("angle (rad)")
    axes[2].plot(t, f["external_torque"], label="external torque (N m)")
    ax2 = axes[2].twinx()
    # the conviction decides nothing until the driver has reacted to a torque: drawn from then on
    ax2.plot(t, f["conviction"].where(f["torque_reacted"] > 0), color="0.4", lw=0.8, label="conviction")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("conviction")
    axes[2].set_ylabel("torque (N m)")
    axes[3].plot(t, f["arm_stiffness"], label="K_H")
    axes[3].fill_between(t, 0, f["arm_stiffness"].max() or 1.0, where=f["following"] > 0, color="C2", alpha=0.2,
                         step="mid", label="going along")
    axes[3].set_ylabel("arm stiffness (N m/rad)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{trace.run_id}: the synthetic participant's internals")
    fig.tight_layout()
    return fig
