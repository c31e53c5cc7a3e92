"""A study directory's results read back for analysis: the obstacle rows, runs and survey.

:func:`load_study` is the one reader that the study report (:mod:`sharedsteer.studies.report`),
``study validate`` (:mod:`sharedsteer.studies.validate`) and the power analysis
(:mod:`sharedsteer.studies.power`) share, so all of them see the same obstacle rows: training
trials dropped, Chapter 2 faults counted as in Table 2.3 (a fault of an absent agent is none),
Chapter 3 behaviors filled. Beside it the names of the metrics and conditions they analyse.
"""

from __future__ import annotations

import dataclasses
import json
import math
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sharedsteer.analysis.metrics import CHAPTER3_ANALYSED, CHAPTER3_DESCRIPTIVE
from sharedsteer.errors import InputError, require_columns
from sharedsteer.studies import catalog
from sharedsteer.studies.protocol import AUTOMATION_BEHAVIORS
from sharedsteer.studies.summary import effective_fault

__all__ = ["METRICS", "CH3_DESCRIPTIVE", "CH2_SHARED", "CH2_BASELINE", "CH3_SCHEMES", "FAULTS", "BEHAVIORS", "CH2_METRICS",
           "CH3_METRICS", "StudyData", "load_study", "order_levels", "shared_schemes"]

METRICS: dict[str, tuple[str, str, float]] = {
    # column: (spec name, display unit, factor from the SI column to the display unit)
    "rms_lateral_deviation": ("RMS Lateral Deviation", "m", 1.0),
    "approach_distance": ("Approach Distance", "m", 1.0),
    "peak_excursion": ("Peak Excursion", "m", 1.0),
    "excursion_time": ("Excursion Time", "s", 1.0),
    "take_over_time": ("Take-over Time", "s", 1.0),
    "peak_steering_angle": ("Peak Steering Angle", "deg", 180.0 / math.pi),
    "peak_driver_setpoint": ("Peak Driver Setpoint", "deg", 180.0 / math.pi),
    "peak_driver_torque": ("Peak Driver Torque", "N m", 1.0),
    "driver_lag": ("Driver Lag", "s", 1.0),
    "peak_automation_torque": ("Peak Automation Torque", "N m", 1.0),
}
"""Metric column -> (spec name, display unit, SI-to-display factor). The spec reports angles in
degrees (3.3.2.1-2); the catalog stores radians."""

CH2_SHARED = ("active_safety", "hsc", "autopilot")
"""The spec's three control-sharing conditions (Table 2.2), in its order."""
CH2_BASELINE = ("manual", "automatic")
"""The baseline conditions (Table 2.3). Any other scheme of a Chapter 2 study (e.g.
``adaptive_hsc``, spec 6.3.1) counts as a control-sharing condition, after the spec's three."""
CH3_SCHEMES = ("manual", "coupled_low", "coupled_high", "decoupled")
FAULTS = ("none", "human", "automation")
BEHAVIORS = AUTOMATION_BEHAVIORS  # studies.protocol, the one list of the studies layer
CH2_METRICS = ("rms_lateral_deviation", "approach_distance")
CH3_METRICS = CHAPTER3_ANALYSED
_REQUIRED = ("run_id", "participant", "scheme", "obstacle_index", "hit")
_REQUIRED_BY_CHAPTER = {2: ("fault", *CH2_METRICS), 3: ("automation_behavior", *CH3_METRICS)}
CH3_DESCRIPTIVE = CHAPTER3_DESCRIPTIVE  # analysis.metrics: measured, not analysed (3.2.8)
_OPTIONAL_BY_CHAPTER = {2: (), 3: CH3_DESCRIPTIVE}


def order_levels(present, preferred) -> list:
    """Levels in the spec's order, unknown ones after them in sorted order (missing values dropped).

    >>> order_levels(["b", "hsc", None, "manual", "a"], ("manual", "hsc", "autopilot"))
    ['manual', 'hsc', 'a', 'b']
    """
    present = [p for p in dict.fromkeys(present) if p is not None and p == p]
    return [p for p in preferred if p in present] + sorted(p for p in present if p not in preferred)


def shared_schemes(obs) -> list:
    """The Chapter 2 control-sharing conditions of a study: every scheme but the baselines."""
    return [s for s in order_levels(obs["scheme"], CH2_SHARED) if s not in CH2_BASELINE]


@dataclasses.dataclass(frozen=True)
class StudyData:
    """What a report reads from a study directory.

    Attributes
    ----------
    study_dir : pathlib.Path
    name : str
        Study name (``summary.json`` ``study``).
    chapter : int
        2 (cells by fault type) or 3 (cells by automation behavior).
    summary : dict
        ``summary.json``.
    obstacles : pandas.DataFrame
        One row per obstacle of the formal trials (training rows dropped), metrics in SI units;
        Chapter 2 ``fault`` as summarised (a fault of an absent agent counts as none); Chapter 3
        ``automation_behavior`` filled (``manual`` for Manual Driving, else ``intended``).
    runs : pandas.DataFrame or None
        ``runs.csv`` (log paths), None when absent.
    survey : pandas.DataFrame or None
        Survey answers ``participant, item, rating`` with the participant's ``scheme``, None
        without a catalog or without answers.
    identity : dict
        The catalog's ``study`` table (empty without a catalog).
    """

    study_dir: Path
    name: str
    chapter: int
    summary: dict
    obstacles: Any
    runs: Any
    survey: Any
    identity: dict


def load_study(study_dir: str | Path) -> StudyData:
    """Read and check a study directory for a report.

    Parameters
    ----------
    study_dir : str or pathlib.Path
        Directory with ``summary.json`` and ``obstacles.csv`` (``docs/studies.md``); ``runs.csv``,
        ``study.sqlite`` and ``logs/`` are used when present.

    Returns
    -------
    StudyData

    Raises
    ------
    InputError
        The directory, ``summary.json`` or ``obstacles.csv`` is missing or unreadable, a
        required column is missing, or the study has no obstacle rows.
    """
    d = Path(study_dir)
    if not d.is_dir():
        raise InputError(f"study directory {d} does not exist; give the --out directory of `sharedsteer study run`")
    sp = d / "summary.json"
    if not sp.exists():
        raise InputError(f"{d} has no summary.json; run `sharedsteer study run` into it, or write it with "
                         "sharedsteer.studies.summary.write_summary(DIR)")
    try:
        summary = json.loads(sp.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{sp} is not valid JSON ({exc}); rewrite it with write_summary(DIR)") from None
    chapter = summary.get("chapter")
    if chapter not in (2, 3):
        raise InputError(f"{sp}: 'chapter' must be 2 or 3, got {chapter!r}")
    op = d / "obstacles.csv"
    if not op.exists():
        raise InputError(f"{d} has no obstacles.csv; rewrite the summaries with "
                         "sharedsteer.studies.summary.write_summary(DIR)")
    try:
        obstacles = pd.read_csv(op)
    except pd.errors.EmptyDataError:
        raise InputError(f"{op} is empty; expected a header and one row per obstacle") from None
    require_columns(str(op), obstacles.columns, [*_REQUIRED, *_REQUIRED_BY_CHAPTER[chapter]])
    if "kind" in obstacles.columns:
        obstacles = obstacles[obstacles["kind"] != "training"]
    if len(obstacles) == 0:
        raise InputError(f"{op} has no obstacle rows: the study has no completed formal trial yet; "
                         f"run (or resume) it with `sharedsteer study run ... --out {d}`")
    obstacles = obstacles.reset_index(drop=True).copy()
    bad = ~obstacles["hit"].isin([0, 1, True, False])
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(f"{op}: column 'hit' must be 0 or 1; data row {i + 1} has {obstacles['hit'].iloc[i]!r}")
    obstacles["hit"] = obstacles["hit"].astype(int)
    obstacles["participant"] = obstacles["participant"].astype("string")
    for m in _REQUIRED_BY_CHAPTER[chapter][1:]:
        obstacles[m] = pd.to_numeric(obstacles[m], errors="coerce")
    for m in _OPTIONAL_BY_CHAPTER[chapter]:  # absent from a summary written before it existed
        obstacles[m] = pd.to_numeric(obstacles[m], errors="coerce") if m in obstacles.columns else np.nan
    if chapter == 2:
        obstacles["fault"] = [effective_fault(s, f if isinstance(f, str) else None)
                              for s, f in zip(obstacles["scheme"], obstacles["fault"])]
    else:
        obstacles["automation_behavior"] = [
            b if isinstance(b, str) and b else ("manual" if s == "manual" else "intended")
            for s, b in zip(obstacles["scheme"], obstacles["automation_behavior"])]
    rp = d / "runs.csv"
    runs = pd.read_csv(rp) if rp.exists() and rp.stat().st_size > 0 else None
    identity, survey = {}, None
    if (d / "study.sqlite").exists():
        with closing(catalog.connect(d)) as conn:
            identity = catalog.read_identity(conn)
        sv = catalog.read_table(d, "survey")
        sv = sv[sv["rating"].notna()] if len(sv) else sv
        if len(sv):
            scheme_of = obstacles.dropna(subset=["participant"]).groupby("participant")["scheme"].first()
            if runs is not None and "participant" in runs.columns:
                scheme_of = runs.dropna(subset=["participant"]).groupby("participant")["scheme"].first()
            scheme_of.index = scheme_of.index.astype(str)  # ids may be numbers in one file, text in another
            sv = sv.assign(participant=sv["participant"].astype(str))
            sv["scheme"] = sv["participant"].map(scheme_of)
            survey = sv.dropna(subset=["scheme"])[["participant", "scheme", "item", "rating"]]
            survey = survey if len(survey) else None
    return StudyData(d, str(summary.get("study") or identity.get("study") or d.name), int(chapter), summary,
                     obstacles, runs, survey, identity)

