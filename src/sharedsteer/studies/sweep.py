"""Parameter sweeps over the Chapter 3 evasion: hit rate against automation authority
(the fault protection trade-off of spec Fig. 3.1), on the same executors as a study.

For every value of the swept parameter, every automation behavior and every synthetic
participant, one trial (or ``repetitions``) is run with the scheme ``coupled`` and
``parameter_overrides = {parameter: value}``; the value ``decoupled`` runs the ``decoupled``
scheme instead (steer-by-wire, the most automation authority). Obstacles and start stations
come from the Chapter 3 protocol: the in-lane obstacle at 1 s time-to-collision for intended
automation, the fault obstacles at 1.5 s for idle and adversarial automation.

Common random numbers: a participant's seed, start station, obstacle stations and trial seed
depend on the participant, the behavior and the repetition, never on the value, so the lines
of the figure differ by the parameter alone.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sharedsteer.errors import InputError, require_in
from sharedsteer.scenarios.scenario import load_scenario
from sharedsteer.studies import catalog
from sharedsteer.studies.protocol import (MAX_TRIALS, SCHEMES, Trial, derive_seed, load_study, participant_id,
                                          participant_seed, placed_overrides)
from sharedsteer.studies.runner import DEFAULT_TRIAL_FUNCTION, StudyResult, run_trials
from sharedsteer.studies.summary import write_csv_atomic
from sharedsteer.studies.trial import SWEEP_PARAMETERS

DECOUPLED = "decoupled"
COUPLED = "coupled_low"  # the coupled scheme whose impedance the sweep replaces
"""Scheme of the numeric values: a coupled wheel whose automation impedance is the swept value."""
SWEEP_BEHAVIORS = ("intended", "idle", "adversarial")
_STREAM_SWEEP = 11  # random streams of the sweep, apart from those of the protocol
_UNITS = {"automation_stiffness": "N m/rad"}


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    run : StudyResult
        What the runner did (completed, failed, skipped run ids).
    rows : list of dict
        ``sweep.csv`` rows: ``value``, ``behavior``, ``obstacles``, ``hits``, ``hit_rate``.
    csv, figure : Path
        ``sweep.csv`` and ``sweep.png`` in the sweep directory.
    """

    run: StudyResult
    rows: list[dict[str, Any]]
    csv: Path
    figure: Path


def parse_values(text: str | Sequence[Any]) -> tuple[float | str, ...]:
    """Parse the values of a sweep; InputError naming a bad item.

    >>> parse_values("0,2,18.46,decoupled")
    (0.0, 2.0, 18.46, 'decoupled')
    """
    items = [s.strip() for s in text.split(",")] if isinstance(text, str) else [str(v).strip() for v in text]
    out: list[float | str] = []
    for item in items:
        if item == DECOUPLED:
            out.append(DECOUPLED)
            continue
        try:
            v = float(item)
        except ValueError:
            raise InputError(f"sweep value {item!r} is neither a number nor 'decoupled'; "
                             f"give e.g. --values 0,2,6,12,18.46,decoupled") from None
        if not math.isfinite(v) or v < 0:
            raise InputError(f"sweep value {item!r} must be a finite number >= 0")
        out.append(v)
    if not out:
        raise InputError("--values is empty; give e.g. 0,2,6,12,18.46,decoupled")
    if len(set(map(str, out))) != len(out):
        raise InputError(f"--values lists a value twice: {','.join(map(str, out))}")
    return tuple(out)


def parse_behaviors(text: str | Sequence[str]) -> tuple[str, ...]:
    items = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    for b in items:
        if b not in SWEEP_BEHAVIORS:
            raise InputError(f"unknown behavior {b!r}; choose from: {', '.join(SWEEP_BEHAVIORS)}")
    if not items or len(set(items)) != len(items):
        raise InputError(f"--behaviors must list distinct behaviors, got {','.join(items) or '(none)'}")
    return tuple(items)


def value_label(value: float | str) -> str:
    """How a value is written in run ids and in ``sweep.csv``: ``decoupled`` or ``%g``."""
    return DECOUPLED if value == DECOUPLED else f"{float(value):g}"


def sweep_trials(parameter: str, values: Sequence[float | str], behaviors: Sequence[str], participants: int, *,
                 seed: int = 0, repetitions: int = 1, study: str = "ch3", coupled_scheme: str = COUPLED) -> list[Trial]:
    """The trials of a sweep, one per value, behavior, participant and repetition.

    ``coupled_scheme`` is the scheme the numeric values run with (its impedance replaced by the
    value); ``decoupled`` always runs the decoupled scheme.
    """
    require_in("coupled scheme", coupled_scheme, [s for s in SCHEMES if s != DECOUPLED])
    d = load_study(study)
    if not d.obstacle or not d.placement:
        raise InputError(f"study {d.name!r} has no [obstacle] and [placement]; a sweep needs a Chapter 3 style study")
    scenario = load_scenario(d.scenario)
    trials = []
    for bi, behavior in enumerate(behaviors):
        template = d.obstacle if behavior == "intended" else d.fault_obstacles.get(behavior)
        if template is None:
            raise InputError(f"study {d.name!r} has no [fault_obstacle.{behavior}] for the {behavior} behavior")
        kind = "formal" if behavior == "intended" else "fault"
        for p in range(participants):
            for r in range(1, repetitions + 1):
                keys = (_STREAM_SWEEP, p + 1, bi + 1, r)  # not the value: common random numbers
                overrides = placed_overrides(d, scenario, 1, template, _rng(seed, *keys))
                for v in values:
                    decoupled = v == DECOUPLED
                    trials.append(Trial(
                        study=f"sweep-{parameter}", run_id=f"{value_label(v)}-{behavior}-{participant_id(p)}-R{r:02d}",
                        participant=participant_id(p), participant_index=p,
                        participant_seed=participant_seed(seed, p), group=None, trial_index=r, kind=kind,
                        scheme=DECOUPLED if decoupled else coupled_scheme, repetition=r, scenario=d.scenario,
                        scenario_overrides=overrides, automation_behavior=behavior,
                        seed=derive_seed(seed, *keys), parameter_overrides={} if decoupled else {parameter: float(v)}))
    return trials


def _rng(seed: int, *keys: int):
    return np.random.default_rng(np.random.SeedSequence([int(seed), *keys]))


def sweep_rows(obstacles, trials: Sequence[Trial], values: Sequence[float | str],
               behaviors: Sequence[str]) -> list[dict[str, Any]]:
    """Aggregate obstacle rows into ``sweep.csv`` rows, in the order of values then behaviors.

    ``hit_rate`` is hits / obstacles (None for a cell without obstacles).
    """
    cell_of = {t.run_id: (value_label(DECOUPLED if t.scheme == DECOUPLED else next(iter(t.parameter_overrides.values()))),
                          t.automation_behavior) for t in trials}
    counts: dict[tuple[str, str], list[int]] = {}
    records = obstacles.to_dict("records") if hasattr(obstacles, "to_dict") else list(obstacles)
    for row in records:
        key = cell_of.get(row["run_id"])
        if key is None:
            continue
        c = counts.setdefault(key, [0, 0])
        c[0] += 1
        c[1] += int(bool(row["hit"]))
    out = []
    for v in values:
        for b in behaviors:
            n, hits = counts.get((value_label(v), b), [0, 0])
            out.append({"value": value_label(v), "behavior": b, "obstacles": n, "hits": hits,
                        "hit_rate": hits / n if n else None})
    return out


def plot_sweep(rows: Sequence[dict[str, Any]], path: str | Path, parameter: str) -> Path:
    """Hit rate against automation authority, one line per behavior (cf. spec Fig. 3.1)."""
    # lazy: matplotlib costs 0.7 s at import; only the figures need it
    import matplotlib

    matplotlib.use("Agg")
    # lazy: matplotlib costs 0.7 s at import; only the figures need it
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(r["value"] for r in rows))
    numeric = [float(v) for v in labels if v != DECOUPLED]
    span = (max(numeric) - min(numeric)) if len(numeric) > 1 else 1.0
    # decoupled is more automation authority than any impedance: put it to the right of them
    x_of = {v: (float(v) if v != DECOUPLED else (max(numeric) if numeric else 0.0) + 0.25 * span) for v in labels}
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for b in dict.fromkeys(r["behavior"] for r in rows):
        pts = [(x_of[r["value"]], 100.0 * r["hit_rate"]) for r in rows if r["behavior"] == b and r["hit_rate"] is not None]
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=f"{b} automation")
    ax.set_xticks([x_of[v] for v in labels], labels)
    unit = _UNITS.get(parameter)
    ax.set_xlabel(f"{parameter.replace('_', ' ')}" + (f" ({unit})" if unit else "") + " - automation authority ->")
    ax.set_ylabel("obstacle hits (%)")
    ax.set_title("Fault protection trade-off (cf. Fig. 3.1)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def run_sweep(parameter: str, values: Sequence[float | str] | str, behaviors: Sequence[str] | str,
              participants: int, out_dir: str | Path, *, seed: int = 0, repetitions: int = 1, study: str = "ch3",
              workers: int | None = None, scheduler: str | None = None,
              trial_function: str = DEFAULT_TRIAL_FUNCTION, progress: bool = True,
              scheduler_timeout: float = 10.0, coupled_scheme: str = COUPLED) -> SweepResult:
    """Run a sweep into ``out_dir`` (catalog, logs, ``sweep.csv``, ``sweep.png``); resumable.

    Parameters
    ----------
    parameter
        The swept scheme parameter, e.g. ``automation_stiffness`` (N m/rad).
    values
        Numbers, or ``decoupled``; a comma-separated string is parsed.
    behaviors
        Any of intended, idle, adversarial.
    participants
        Synthetic participants per value and behavior.
    out_dir, seed, workers, scheduler, trial_function, progress, scheduler_timeout
        As for :func:`sharedsteer.studies.runner.run_study`.
    repetitions
        Trials per participant, value and behavior.
    study
        The study whose obstacles and placement are used (``ch3``).
    coupled_scheme
        The scheme of the numeric values (``coupled``; e.g. ``coupled_low`` for a simulator that
        knows only the Chapter 3 schemes, whose impedance the value then replaces).
    """
    if parameter == "automation_impedance":  # the old name of K_A (issue 17), removed in 0.3
        warnings.warn("the sweep parameter automation_impedance is now called automation_stiffness "
                      "(the old name is removed in 0.3)", FutureWarning, stacklevel=2)
        parameter = "automation_stiffness"
    if not isinstance(parameter, str) or not parameter.isidentifier():
        raise InputError(f"--parameter must be a parameter name such as automation_stiffness, got {parameter!r}")
    if trial_function == DEFAULT_TRIAL_FUNCTION:  # another trial function may know other parameters
        if parameter not in SWEEP_PARAMETERS:
            raise InputError(f"--parameter {parameter!r} is not a parameter the trial function can sweep; "
                             f"choose one of: {', '.join(SWEEP_PARAMETERS)}")
    vals, behs = parse_values(values), parse_behaviors(behaviors)
    for name, v, low in (("participants", participants, 1), ("repetitions", repetitions, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise InputError(f"{name} must be an integer >= {low}, got {v!r}")
    planned = len(vals) * len(behs) * participants * repetitions
    if planned > MAX_TRIALS:
        raise InputError(f"the sweep plans {planned} trials ({len(vals)} values x {len(behs)} behaviors x "
                         f"{participants} participants x {repetitions} repetitions); the limit is {MAX_TRIALS}: "
                         f"give fewer participants, repetitions or values")
    trials = sweep_trials(parameter, vals, behs, participants, seed=seed, repetitions=repetitions, study=study,
                          coupled_scheme=coupled_scheme)
    identity = {"kind": "sweep", "study": f"sweep-{parameter}", "chapter": 3, "parameter": parameter,
                "values": [value_label(v) for v in vals], "behaviors": list(behs), "participants": participants,
                "repetitions": repetitions, "seed": seed, "protocol": study, "coupled_scheme": coupled_scheme}
    written: dict[str, Any] = {}

    def finish(out: Path) -> dict:  # under the study lock, after the trials
        # lazy: pandas costs 0.5 s at import (docs/architecture.md)
        import pandas as pd

        obstacles = catalog.obstacles_frame(out)
        written["rows"] = rows = sweep_rows(obstacles, trials, vals, behs)
        written["csv"] = write_csv_atomic(pd.DataFrame(rows, columns=["value", "behavior", "obstacles", "hits",
                                                                     "hit_rate"]), out / "sweep.csv")
        write_csv_atomic(obstacles, out / "obstacles.csv")
        write_csv_atomic(catalog.trials_frame(out), out / "runs.csv")
        written["figure"] = plot_sweep(rows, out / "sweep.png", parameter)
        return {}

    res = run_trials(trials, out_dir, identity=identity, workers=workers, scheduler=scheduler,
                     trial_function=trial_function, progress=progress, scheduler_timeout=scheduler_timeout,
                     desc=f"sweep {parameter}", summarize=finish)
    rows, csv, figure = written["rows"], written["csv"], written["figure"]
    return SweepResult(run=res, rows=rows, csv=csv, figure=figure)
