"""Study summaries: ``summary.json`` with one object per condition cell, ``obstacles.csv`` and
``runs.csv`` (formats in ``docs/studies.md``).

Cells follow the spec's tables. Chapter 2 (Tables 2.2, 2.3): scheme x fault type, fault in
none/human/automation. A fault of an agent that is not in the loop is no fault: an obstacle
hidden from the automation is an ordinary obstacle for Manual Control, one hidden from the human
an ordinary obstacle for Automatic Control (this gives Table 2.3's 264 + 66 and 24 + 6).
Chapter 3 (3.3.1, Fig. 3.8): scheme x automation behavior (intended, idle, adversarial; manual
for Manual Driving). Training trials are never summarised.
"""

from __future__ import annotations

import json
import math
import os
from contextlib import closing
from pathlib import Path
from typing import Any

from sharedsteer.errors import InputError
from sharedsteer.sim.log import fsync_directory, temp_path
from sharedsteer.studies import catalog
from sharedsteer.studies.protocol import AUTOMATION_BEHAVIORS, SCHEMES, SCHEMES_WITHOUT_AUTOMATION, SCHEMES_WITHOUT_HUMAN

FAULTS = ("none", "human", "automation")
"""Chapter 2 fault types (spec 2.2.4)."""

BEHAVIORS = AUTOMATION_BEHAVIORS
"""Chapter 3 automation behaviors (spec 3.2.6): ``studies.protocol.AUTOMATION_BEHAVIORS``."""

CELL_METRICS = {
    2: ("rms_lateral_deviation", "approach_distance"),
    3: ("peak_excursion", "peak_driver_torque", "driver_lag"),
}
"""Means reported per cell (``<metric>_mean``): the spec's headline metrics of each chapter."""


def effective_fault(scheme: str, fault: str | None) -> str:
    """The fault type an obstacle counts under in Tables 2.2-2.3 (see the module docstring).

    >>> effective_fault("manual", "automation"), effective_fault("hsc", "automation")
    ('none', 'automation')
    """
    fault = fault or "none"
    if fault == "automation" and scheme in SCHEMES_WITHOUT_AUTOMATION:
        return "none"
    if fault == "human" and scheme in SCHEMES_WITHOUT_HUMAN:
        return "none"
    return fault


def _mean(values) -> float | None:
    xs = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return sum(xs) / len(xs) if xs else None


def _scheme_rank(scheme: str) -> int:
    return SCHEMES.index(scheme) if scheme in SCHEMES else len(SCHEMES)


def condition_cells(obstacles, chapter: int) -> list[dict[str, Any]]:
    """One object per (scheme, fault) or (scheme, automation_behavior) cell.

    Parameters
    ----------
    obstacles : pandas.DataFrame
        Rows of :func:`sharedsteer.studies.catalog.obstacles_frame` (``scheme``, ``kind``,
        ``hit``, ``fault`` or ``automation_behavior``, and the metric columns).
    chapter : int
        2 or 3.

    Returns
    -------
    list of dict
        Chapter 2: ``{"scheme", "fault", "obstacles", "hits", "rms_lateral_deviation_mean" (m),
        "approach_distance_mean" (m)}``; Chapter 3: ``{"scheme", "automation_behavior",
        "obstacles", "hits", "peak_excursion_mean" (m), "peak_driver_torque_mean" (N m),
        "driver_lag_mean" (s)}``. Means skip missing values (hit obstacles, metrics that do not
        apply) and are None when nothing is left. Sorted by scheme, then fault or behavior.
    """
    if chapter not in CELL_METRICS:
        raise InputError(f"chapter must be 2 or 3, got {chapter!r}")
    rows = obstacles.to_dict("records") if hasattr(obstacles, "to_dict") else list(obstacles)
    rows = [r for r in rows if r.get("kind") != "training"]
    factor, levels = ("fault", FAULTS) if chapter == 2 else ("automation_behavior", BEHAVIORS)
    cells: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        level = effective_fault(r["scheme"], r.get("fault")) if chapter == 2 else (r.get("automation_behavior") or "intended")
        cells.setdefault((r["scheme"], level), []).append(r)
    out = []
    for (scheme, level) in sorted(cells, key=lambda k: (_scheme_rank(k[0]), k[0], levels.index(k[1])
                                                        if k[1] in levels else len(levels))):
        members = cells[(scheme, level)]
        cell = {"scheme": scheme, factor: level, "obstacles": len(members),
                "hits": int(sum(int(bool(m["hit"])) for m in members))}
        for metric in CELL_METRICS[chapter]:
            cell[f"{metric}_mean"] = _mean(m.get(metric) for m in members)
        out.append(cell)
    return out


def hit_table(summary: dict[str, Any]) -> str:
    """The obstacle hits of ``summary`` as a small text table (``hits/obstacles`` per cell)."""
    factor = "fault" if summary["chapter"] == 2 else "automation_behavior"
    levels = FAULTS if summary["chapter"] == 2 else BEHAVIORS
    cells = summary["conditions"]
    used = [lv for lv in levels if any(c[factor] == lv for c in cells)]
    schemes = list(dict.fromkeys(c["scheme"] for c in cells))
    header = ["scheme", *used, "all"]
    lines = [header]
    for s in schemes:
        row = [s]
        hits = n = 0
        for lv in used:
            c = next((c for c in cells if c["scheme"] == s and c[factor] == lv), None)
            row.append("-" if c is None else f"{c['hits']}/{c['obstacles']}")
            if c is not None:
                hits, n = hits + c["hits"], n + c["obstacles"]
        row.append(f"{hits}/{n} ({100.0 * hits / n:.1f}%)" if n else "-")
        lines.append(row)
    widths = [max(len(r[i]) for r in lines) for i in range(len(header))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in lines)


def write_summary(study_dir: str | Path) -> dict[str, Any]:
    """Write ``summary.json``, ``obstacles.csv`` and ``runs.csv`` of a study directory.

    Returns
    -------
    dict
        The content of ``summary.json``: ``study``, ``chapter``, ``seed``, ``participants``,
        ``trials`` (count per status), ``conditions`` (see :func:`condition_cells`).
    """
    study_dir = Path(study_dir)
    with closing(catalog.connect(study_dir)) as conn:
        identity = catalog.read_identity(conn)
    chapter = int(identity.get("chapter", 3))
    obstacles = catalog.obstacles_frame(study_dir)
    runs = catalog.trials_frame(study_dir)
    if chapter == 2 and len(obstacles):
        obstacles.insert(obstacles.columns.get_loc("fault"), "fault_as_run", obstacles["fault"])
        obstacles["fault"] = [effective_fault(s, f) for s, f in zip(obstacles["scheme"], obstacles["fault"])]
    write_csv_atomic(obstacles, study_dir / "obstacles.csv")
    write_csv_atomic(runs, study_dir / "runs.csv")
    summary = {
        "study": identity.get("study"),
        "chapter": chapter,
        "seed": identity.get("seed"),
        "participants": identity.get("participants"),
        "trials": catalog.status_counts(study_dir),
        "conditions": condition_cells(obstacles, chapter),
    }
    write_text_atomic(study_dir / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file, fsync'ed and renamed over it:
    readers never see half a file, a crash leaves the old one."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_directory(path.parent)
    return path


def write_csv_atomic(frame, path: str | Path) -> Path:
    """``frame.to_csv(path, index=False)``, atomically (:func:`write_text_atomic`)."""
    return write_text_atomic(path, frame.to_csv(index=False))
